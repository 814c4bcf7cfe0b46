"""The claims of Sections 4.1-4.4 as one table: the report of ``boundtrack reproduce`` and
``tests/test_paper_numbers.py`` both read it, so a claim and its tolerance are written once (docs/claims.md).

Each :class:`Claim` says where its expected value comes from (``origin``, one of :data:`ORIGINS`):

* ``paper``: the paper states it; ``source`` names the section, figure, table or equation and ``expected``
  quotes it. Only these are independent evidence that the paper's results are reproduced.
* ``derived``: worked out from the paper's equations (the derivation is in the row). It checks the
  implementation against the paper's model, not the paper's experiments.
* ``fitted``: a number the scenarios are calibrated to. The fixed gains kv = kw = 0.94 (the paper does not give
  them) and the circle's duration of 52.9 s are chosen to reproduce Table I, so matching Table I checks the
  calibration.
* ``prototype``: a value the project's earlier prototype measured, where the paper prints no number. It checks
  that this implementation agrees with that one, not with the paper.

``measure`` is a function of the runs of :data:`boundtrack.spec.PAPER_SCENARIOS` keyed by ``(scenario, plant)``;
the interval ``[low, high]`` counts as reproduced and ``tolerance`` says why it is that wide. Tolerances are as
tight as the source's own precision allows: a number printed as 1.7 is read as 1.7 +- 0.05 (half a unit of its
last digit). The report counts the origins apart (:func:`tally`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from boundtrack.core.law import GainProblem
from boundtrack.core.params import FEASIBILITY_RTOL, PAPER_KV_MIN, PAPER_KW_MIN
from boundtrack.sim.loop import RunResult
from boundtrack.sim.metrics import first_time_at_bound, table1_cost

#: ``(scenario name, plant kind)`` of one run.
RunKey = tuple[str, str]
Runs = Mapping[RunKey, RunResult]

#: Where a claim's expected value comes from, and what matching it shows (in the order the report counts them).
ORIGINS: dict[str, str] = {
    "paper": "stated in the paper (section, figure or equation given): independent evidence",
    "derived": "worked out from the paper's equations: checks the implementation against the paper's model",
    "fitted": "a number the scenarios are calibrated to: matching it checks the calibration",
    "prototype": "measured by the project's earlier prototype, not printed in the paper: checks agreement "
                 "with that implementation",
}

# The bounds and sample time of every paper scenario (Sec. 4.1), the lower gain bounds (Eqs. 23-24).
V_MAX, W_MAX, T0, KV_MIN, KW_MIN = 0.5, 0.45, 0.1, PAPER_KV_MIN, PAPER_KW_MIN
#: Feasibility tolerance of a bound, relative: the solver places a bound's root to 1e-14 in s = 1 - kv, and
#: recomputing Eq. 11 at the logged gains rounds at ~1e-15 m/s; the feasibility tolerance (1e-9) covers both with
#: a wide margin and is far below anything a robot could act on.
BOUND_REL = FEASIBILITY_RTOL
#: Start of the window "after convergence", s: the scenarios' ``[metrics] steady_after`` (the 4.4 approach at
#: Vmax ends at ~8.7 s, the 4.1 one at ~3.4 s).
STEADY_AFTER = 20.0
#: "At the beginning" of Sec. 4.4's saturation: the first second, s.
BEGINNING = 1.0
#: Reference speed and turn rate of the line-circle reference (Sec. 4.1), m/s and rad/s.
VD, WD = 0.3, 0.25
#: Eq. 26's disturbance removes this fraction of Vd from the applied speed.
EQ26_FRACTION = 0.1

# Source: paper, Table I.
PAPER_C1 = 72.165
PAPER_C2 = 61.583
#: Cost of one sample of the circle, 0.5 (Vd^2 + Wd^2) (Table I's sum): the circle's duration is fitted to
#: Table I to one sample (0.1 s), so a cost can be matched to half of this at best.
SAMPLE_COST = 0.5 * (VD**2 + WD**2)
#: How much C1 can move when the fixed gain moves by 0.005 (half of the 0.01 step it is fitted to): the larger
#: side of 0.94 (72.654 at 0.935, 69.837 at 0.945, from 71.234); tests/test_paper_numbers.py re-measures it.
C1_PER_HALF_GAIN_STEP = 1.42
C1_TOL = C1_PER_HALF_GAIN_STEP + 0.5 * SAMPLE_COST
C2_TOL = 0.5 * SAMPLE_COST
RATIO = PAPER_C2 / PAPER_C1
RATIO_TOL = RATIO * (C1_TOL / PAPER_C1 + C2_TOL / PAPER_C2)  # first-order propagation, worst case


def eq26_steady_error(sample_time: float, kv: float = KV_MIN) -> float:
    """Steady tracking error (m) on a straight reference under Eq. 26's disturbance, derived on the Euler model.

    With the applied speed ``V - 0.1 Vd`` (Eq. 26) and Eq. 11 placing the robot at ``pd(n+1) - kv e(n)``, the
    error obeys ``e(n+1) = kv e(n) + 0.1 Vd T0``, whose fixed point is ``0.1 Vd T0 / (1 - kv)``: 0.0375 m at
    T0 = 0.1 s and kv = 0.92 (the robot on the trajectory sits at the lower bound of Eq. 23).
    """
    return EQ26_FRACTION * VD * sample_time / (1.0 - kv)


NLP_SCENARIOS = ("paper-4.1-line-circle", "paper-4.1-square", "paper-4.2-disturbance",
                 "paper-4.3-disturbance-T0-0.05", "paper-4.4-nlp")
LINE_CIRCLE = ("paper-4.1-line-circle", "paper-4.4-nlp")


@dataclass(frozen=True)
class Measure:
    """Our value of one claim, and the supporting numbers shown beside it in the report."""

    value: float
    detail: str = ""


@dataclass(frozen=True)
class Claim:
    """One claim: where it is, where its expected value comes from, how we measure it, what counts as reproduced.

    ``low <= value <= high`` (closed interval, in ``unit``) is "reproduced"; ``shown`` replaces the interval's
    text where a strict inequality reads better (``"> 1"``). ``tolerance`` says why the interval is that wide.
    ``needs`` lists the runs ``measure`` reads. ``origin`` is a key of :data:`ORIGINS`.
    """

    key: str
    claim: str
    source: str
    origin: str
    expected: str
    computed: str
    low: float
    high: float
    tolerance: str
    measure: Callable[[Runs], Measure]
    needs: tuple[RunKey, ...]
    unit: str = ""
    shown: str = ""

    def __post_init__(self) -> None:
        if not self.low <= self.high:
            raise ValueError(f"{self.key}: low {self.low} > high {self.high}")
        if self.origin not in ORIGINS:
            raise ValueError(f"{self.key}: origin must be one of {', '.join(ORIGINS)}, got {self.origin!r}")

    @property
    def fitted(self) -> bool:
        """True for a calibration check (origin ``fitted``)."""
        return self.origin == "fitted"

    @property
    def independent(self) -> bool:
        """True when the expected value comes from the paper itself (origin ``paper``)."""
        return self.origin == "paper"

    @property
    def accepted(self) -> str:
        """The accepted interval as text, with the unit."""
        lo, hi = self.low, self.high
        if self.shown:
            text = self.shown
        elif lo == hi:
            text = f"= {_num(lo)}"
        elif math.isinf(hi):
            text = f">= {_num(lo)}"
        else:
            text = f"[{_num(lo)}, {_num(hi)}]"
        return f"{text} {self.unit}".rstrip()

    def evaluate(self, runs: Runs) -> Outcome:
        """Measure the claim on ``runs``; KeyError if a run of ``needs`` is missing."""
        missing = [k for k in self.needs if k not in runs]
        if missing:
            raise KeyError(f"{self.key}: needs the run(s) {missing}")
        m = self.measure(runs)
        return Outcome(self, float(m.value), m.detail)


@dataclass(frozen=True)
class Outcome:
    """A claim measured: our value and whether it lies in the accepted interval."""

    claim: Claim
    value: float
    detail: str

    @property
    def holds(self) -> bool:
        """True when our value lies in the claim's accepted interval."""
        return bool(self.claim.low <= self.value <= self.claim.high)

    @property
    def ours(self) -> str:
        """Our value as the report prints it."""
        unit = f" {self.claim.unit}" if self.claim.unit else ""
        return f"{_num(self.value)}{unit}" + (f" ({self.detail})" if self.detail else "")

    def as_dict(self) -> dict[str, object]:
        """JSON-ready row of ``claims.json``."""
        c = self.claim
        return {"key": c.key, "claim": c.claim, "source": c.source, "origin": c.origin, "expected": c.expected,
                "computed": c.computed, "value": self.value, "unit": c.unit, "low": c.low, "high": c.high,
                "accepted": c.accepted, "tolerance": c.tolerance, "independent": c.independent,
                "holds": self.holds, "detail": self.detail}

    def row(self) -> dict[str, str]:
        """The claim as the report's table shows it: every cell plain text."""
        c = self.claim
        return {"claim": c.claim, "source": c.source, "expected value from": c.origin, "expected": c.expected,
                "ours": self.ours, "accepted": c.accepted, "why": c.tolerance,
                "reproduced": "yes" if self.holds else "no"}


@dataclass(frozen=True)
class Tally:
    """Claims reproduced, counted per origin: ``counts[origin] = (held, total)``, origins in :data:`ORIGINS` order."""

    counts: Mapping[str, tuple[int, int]]

    @property
    def all_hold(self) -> bool:
        """True when every claim, whatever its origin, holds."""
        return all(held == total for held, total in self.counts.values())

    @property
    def paper(self) -> tuple[int, int]:
        """``(held, total)`` of the claims whose expected value is the paper's (the independent ones)."""
        return self.counts.get("paper", (0, 0))

    @property
    def total(self) -> int:
        """Number of claims counted."""
        return sum(total for _, total in self.counts.values())

    def __str__(self) -> str:
        held, n = self.paper
        words = {"paper": "from the paper (independent)", "derived": "derived from its equations",
                 "fitted": "fitted to it (calibration)", "prototype": "from the project's prototype (not in the paper)"}
        parts = "; ".join(f"{words[o]}: {h}/{t} reproduced" for o, (h, t) in self.counts.items() if t)
        return f"{n} of {self.total} claims take their expected value from the paper, {held} of them reproduced. " \
               f"{parts[0].upper()}{parts[1:]}"


def tally(outcomes: Iterable[Outcome]) -> Tally:
    """Count the outcomes that hold, per origin."""
    outs = list(outcomes)
    counts = {o: (sum(x.holds for x in outs if x.claim.origin == o), sum(x.claim.origin == o for x in outs))
              for o in ORIGINS}
    return Tally(counts)


def evaluate(runs: Runs, claims: Sequence[Claim] | None = None) -> list[Outcome]:
    """Every claim of ``claims`` (default :data:`CLAIMS`) whose runs are all in ``runs``, in table order."""
    return [c.evaluate(runs) for c in (CLAIMS if claims is None else claims) if all(k in runs for k in c.needs)]


def _num(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == int(x) and abs(x) < 1e6:
        return str(int(x))
    return f"{x:.5g}" if abs(x) >= 1e-3 else f"{x:.2g}"


# --- measures ----------------------------------------------------------------------------------------------
def _out_of_bounds(run: RunResult, v: str, w: str) -> np.ndarray:
    return (np.abs(run[v]) > V_MAX * (1 + BOUND_REL)) | (np.abs(run[w]) > W_MAX * (1 + BOUND_REL))


def law_commands(run: RunResult) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 11's ``(V m/s, W rad/s)`` at every sample of an NLP run, at the gains the run logged, before any
    saturation: recomputed by :meth:`GainProblem.commands` from the logged pose and the reference's window.

    Shapes (N,). This is the NLP's solution as the law evaluates it, independent of the solver's own report and
    of the final clamp that keeps the sent command inside the bounds.
    """
    c = run.spec.controller
    if c.kind != "constrained" or c.speed_law != "paper" or c.direction != "forward" or c.observer or c.preview:
        raise ValueError(f"{run.name}: law_commands needs the paper's constrained controller, got {c}")
    x, y, th, kv, kw = (run[k] for k in ("x", "y", "theta", "kv", "kw"))
    v, w = np.empty(len(run)), np.empty(len(run))
    th_prev = None
    for n in range(len(run)):
        p = GainProblem((x[n], y[n], th[n]), run.reference.window(n), run.sample_time, V_MAX, W_MAX,
                        c.kv_min, c.kw_min, c.kv_max, c.kw_max, c.heading_lookahead, th_prev)
        v[n], w[n] = p.commands(float(kv[n]), float(kw[n]))
        th_prev = p.heading(float(kv[n]))
    return v, w


def _no_gains(run: RunResult) -> np.ndarray:
    """Samples of the square where no gains are feasible (its corners: square-corners)."""
    return np.asarray(run["status"] == "infeasible_w") if run.name.startswith("paper-4.1-square") \
        else np.zeros(len(run), dtype=bool)


def _bounds(plant: str) -> Callable[[Runs], Measure]:
    def measure(runs: Runs) -> Measure:
        n_out = n_corner = 0
        vmax = wmax = 0.0
        for name in NLP_SCENARIOS:
            r = runs[(name, plant)]
            v, w = law_commands(r)
            skip = _no_gains(r)
            out = ((v < -V_MAX * BOUND_REL) | (v > V_MAX * (1 + BOUND_REL)) | (np.abs(w) > W_MAX * (1 + BOUND_REL)))
            n_out += int(np.count_nonzero(out & ~skip))
            n_corner += int(np.count_nonzero(skip))
            vmax = max(vmax, float(np.max(np.abs(v[~skip]))))
            wmax = max(wmax, float(np.max(np.abs(w[~skip]))))
        return Measure(n_out, f"law at the chosen gains: max |V| {vmax:.6f} m/s, max |W| {wmax:.6f} rad/s; "
                              f"{n_corner} square-corner samples without feasible gains left out")
    return measure


def _no_saturation(runs: Runs) -> Measure:
    bad = 0
    worst = 0.0
    for n in LINE_CIRCLE:
        r = runs[(n, "arc")]
        infeasible = np.char.startswith(r["status"].astype(str), "infeasible")
        dv, dw = np.abs(r["v"] - r["v_cmd"]), np.abs(r["w"] - r["w_cmd"])
        clamped = (dv > V_MAX * BOUND_REL) | (dw > W_MAX * BOUND_REL)
        bad += int(np.count_nonzero(infeasible | clamped))
        worst = max(worst, float(np.max(dv)), float(np.max(dw)))
    return Measure(bad, f"largest |sent - law output| {worst:.1e}")


def _closed_form(runs: Runs) -> Measure:
    other: set[str] = set()
    bad = 0
    for n in LINE_CIRCLE:
        st = runs[(n, "arc")]["status"]
        odd = ~np.isin(st, ("interior", "v_bound"))
        other |= set(st[odd].tolist())
        bad += int(np.count_nonzero(odd))
    return Measure(bad, "statuses other than interior, v_bound: " + (", ".join(sorted(other)) or "none"))


def _cost(name: str) -> Callable[[Runs], Measure]:
    def measure(runs: Runs) -> Measure:
        r = runs[(name, "arc")]
        return Measure(table1_cost(r["v"], r["w"]))
    return measure


def _ratio(runs: Runs) -> Measure:
    c1 = _cost("paper-4.4-fixed")(runs).value
    c2 = _cost("paper-4.4-nlp")(runs).value
    return Measure(c2 / c1, f"C2 {c2:.3f} / C1 {c1:.3f}: {100 * (1 - c2 / c1):.1f} % less effort")


def _time_at_vmax(runs: Runs) -> Measure:
    return Measure(first_time_at_bound(runs[("paper-4.4-nlp", "arc")], V_MAX), "")


def _kv_start(runs: Runs) -> Measure:
    return Measure(float(runs[("paper-4.4-nlp", "arc")]["kv"][0]))


def _end_of_approach(run: RunResult) -> int:
    return int(round(first_time_at_bound(run, V_MAX) / run.sample_time))


def _kv_rise_during_approach(runs: Runs) -> Measure:
    r = runs[("paper-4.4-nlp", "arc")]
    kv = r["kv"][: _end_of_approach(r) + 1]
    return Measure(max(0.0, float(np.max(np.diff(kv)))), f"kv {kv[0]:.4f} -> {kv[-1]:.4f}")


def _kv_after_approach(runs: Runs) -> Measure:
    r = runs[("paper-4.4-nlp", "arc")]
    k = _end_of_approach(r)
    return Measure(float(np.max(np.abs(r["kv"][k:] - KV_MIN))), f"from t = {k * r.sample_time:.1f} s")


def _fixed_saturates(runs: Runs) -> Measure:
    r = runs[("paper-4.4-fixed", "arc")]
    first = r["t"] < r["t"][0] + BEGINNING
    v, w = np.abs(r["v"][first]) / V_MAX, np.abs(r["w"][first]) / W_MAX
    n = int(np.count_nonzero((v > 1 + BOUND_REL) | (w > 1 + BOUND_REL)))
    return Measure(float(max(np.max(v), np.max(w))), f"{n} of the first {int(np.count_nonzero(first))} samples "
                                                     "beyond a bound")


def _fixed_peak(col: str) -> Callable[[Runs], Measure]:
    def measure(runs: Runs) -> Measure:
        r = runs[("paper-4.4-fixed", "arc")]
        out = int(np.count_nonzero(_out_of_bounds(r, "v", "w")))
        return Measure(float(np.max(np.abs(r[col]))), f"{out} samples beyond the bounds")
    return measure


def _steady_error(keys: Sequence[RunKey]) -> Callable[[Runs], Measure]:
    def measure(runs: Runs) -> Measure:
        e = {k: float(np.max(runs[k]["error"][runs[k]["t"] >= STEADY_AFTER])) for k in keys}
        return Measure(max(e.values()), ", ".join(f"{n[6:]} {p} {v:.4f} m" for (n, p), v in e.items()))
    return measure


def _eq26_line(name: str) -> Callable[[Runs], Measure]:
    def measure(runs: Runs) -> Measure:
        r = runs[(name, "arc")]
        t, e = r["t"], r["error"]
        line = (t >= STEADY_AFTER) & (t < 30.0)
        circle = t >= 40.0
        return Measure(float(np.mean(e[line])), f"on the circle, t >= 40 s: {float(np.mean(e[circle])):.4f} m")
    return measure


def _eq26_ratio(runs: Runs) -> Measure:
    def steady(name: str) -> float:
        r = runs[(name, "arc")]
        return float(np.mean(r["error"][r["t"] >= STEADY_AFTER]))
    e1, e2 = steady("paper-4.2-disturbance"), steady("paper-4.3-disturbance-T0-0.05")
    return Measure(e2 / e1, f"mean error t >= {STEADY_AFTER:g} s: {e1:.4f} m at T0 = 0.1 s, {e2:.4f} m at 0.05 s")


def _square_corners(run: RunResult) -> list[int]:
    """Sample index of each reference corner (heading jump) after the approach (t >= STEADY_AFTER)."""
    th = run.reference.theta
    ks = np.flatnonzero(np.abs(np.diff(th)) > 1.0) + 1
    return [int(k) for k in ks if run["t"][k] >= STEADY_AFTER]


def _square_infeasible(runs: Runs) -> Measure:
    r = runs[("paper-4.1-square", "arc")]
    ks = _square_corners(r)
    hit = [bool(np.any(r["status"][max(0, k - 3):k + 5] == "infeasible_w")
                and np.isclose(np.max(np.abs(r["w"][max(0, k - 3):k + 5])), W_MAX, rtol=BOUND_REL))
           for k in ks]
    return Measure(float(np.mean(hit)), f"{sum(hit)} of {len(ks)} corners")


def _square_between(runs: Runs) -> Measure:
    r = runs[("paper-4.1-square", "arc")]
    t = r["t"]
    worst = max(float(np.max(r["error"][(t >= t[k] - 1.0) & (t < t[k] - 0.1)])) for k in _square_corners(r))
    corner = max(float(np.max(r["error"][k:k + 40])) for k in _square_corners(r))
    return Measure(worst, f"at the corners up to {corner:.3f} m")


_41, _42, _43 = "paper-4.1-line-circle", "paper-4.2-disturbance", "paper-4.3-disturbance-T0-0.05"
_SQ, _44N, _44F = "paper-4.1-square", "paper-4.4-nlp", "paper-4.4-fixed"
_HALF_DIGIT = "the source prints it to {p}: half a unit of its last digit"
_REL = f"{BOUND_REL:.0e}".replace("e-0", "e-")  # 1e-9
_PROTO = "the project's prototype measured {v}; the paper prints no number"
_BOUNDS_QUOTE = ("never exceeded: \"the control actions do not exceed the maximum allowable\" (Sec. 4.1, "
                 "Fig. 8a; likewise Figs. 5a, 10, 13b)")
_BOUNDS_HOW = ("samples of the five NLP scenarios where Eq. 11 at the logged gains (recomputed from the logged "
               "pose and reference, before the final clamp) is outside V in [0, 0.5] m/s or |W| <= 0.45 rad/s; "
               "the square's corner samples, where no gains are feasible, are left out (square-corners)")
_BOUNDS_WHY = (f"none allowed beyond the feasibility tolerance, {_REL} of the bound (the solver places a "
               "bound's root to 1e-14 in 1 - kv). The paper's square (Fig. 8a) stays inside too; ours, whose "
               "heading jumps 90 degrees at each corner, has no feasible gains there and its W is saturated")
_EQ26_DERIVATION = ("Eq. 26 removes 0.1 Vd from the applied V; on the Euler model (Eq. 2) Eq. 11 gives "
                    "e(n+1) = kv e(n) + 0.1 Vd T0, so e -> 0.1 Vd T0 / (1 - kv) with kv at its bound 0.92 (Eq. 23)")
_E01, _E005 = eq26_steady_error(0.1), eq26_steady_error(0.05)
#: The derivation is exact on the Euler model; what is left by t = 20 s is the approach's transient, which decays
#: as kv^n (0.92^160 ~ 1e-6 of the 0.28 m initial error).
_EQ26_TOL = 1e-6
_EQ26_WHY = ("+-1e-6 m: the derivation is exact on the Euler model; this leaves room for the approach's transient, "
             "which decays as kv^n")

CLAIMS: tuple[Claim, ...] = (
    Claim("bounds-arc", "NLP gains: the law's V and W at the chosen gains stay within |V| <= 0.5 m/s and "
          "|W| <= 0.45 rad/s wherever gains exist (arc plant)",
          "Secs. 4.1-4.4, Figs. 5a, 8a, 10, 13b", "paper", _BOUNDS_QUOTE, _BOUNDS_HOW, 0, 0, _BOUNDS_WHY,
          _bounds("arc"), tuple((n, "arc") for n in NLP_SCENARIOS), "samples"),
    Claim("bounds-pioneer", "NLP gains: as bounds-arc, on the pioneer plant (a dynamic model of the paper's robot)",
          "Sec. 4 (the experiments ran on a Pioneer 3AT), Figs. 5a, 8a, 10, 13b", "paper", _BOUNDS_QUOTE,
          "as bounds-arc, on the pioneer plant", 0, 0, _BOUNDS_WHY,
          _bounds("pioneer"), tuple((n, "pioneer") for n in NLP_SCENARIOS), "samples"),
    Claim("no-saturation", "4.1 and 4.4, NLP gains: feasible gains exist at every sample, so nothing is "
          "saturated: the command sent is the law's output",
          "Sec. 4.4, Fig. 13b; Sec. 4.1, Fig. 5a", "paper",
          "no saturation: \"this behavior [saturating the actuators] is avoided when the controller parameters "
          "are chosen through NLP\" (Sec. 4.4)",
          "samples of 4.1 line-circle and 4.4 NLP (arc) with an infeasible status, or whose sent V, W differ from "
          "the law's output (v_cmd, w_cmd) by more than the feasibility tolerance", 0, 0,
          f"none allowed ({_REL} of the bound)", _no_saturation, ((_41, "arc"), (_44N, "arc")), "samples"),
    Claim("closed-form", "4.1 and 4.4: every sample's optimum is on the closed-form path (both gains at their "
          "lower bounds, or kv on the V bound with kw at its lower bound)",
          "none in the paper (Sec. 3.2 poses the NLP, solved there by fmincon)", "prototype",
          "every sample: " + _PROTO.format(v="it at every sample of 4.1 and 4.4"),
          "samples of 4.1 line-circle and 4.4 NLP (arc) with a status other than interior / v_bound", 0, 0,
          "none allowed: a status is exact", _closed_form, ((_41, "arc"), (_44N, "arc")), "samples"),
    Claim("table1-c1", "Table I C1: cost of the original controller (fixed gains kv = kw = 0.94)",
          "Table I", "fitted", f"{PAPER_C1}", "sum of 0.5 V^2 + 0.5 W^2 over the samples of 4.4 fixed (arc)",
          PAPER_C1 - C1_TOL, PAPER_C1 + C1_TOL,
          f"+-{C1_TOL:.2f}: the paper does not give the fixed gains; they are fitted to Table I to 2 decimals, and "
          f"C1 moves by {C1_PER_HALF_GAIN_STEP} per 0.005 of the gain, plus half a sample's cost "
          f"({0.5 * SAMPLE_COST:.3f}) for the fitted duration",
          _cost(_44F), ((_44F, "arc"),)),
    Claim("table1-c2", "Table I C2: cost of the NLP controller",
          "Table I", "fitted", f"{PAPER_C2}", "sum of 0.5 V^2 + 0.5 W^2 over the samples of 4.4 NLP (arc)",
          PAPER_C2 - C2_TOL, PAPER_C2 + C2_TOL,
          f"+-{C2_TOL:.3f}: half the cost of one sample of the circle, whose duration (not given in the paper) "
          "is fitted to Table I to one sample (0.1 s)",
          _cost(_44N), ((_44N, "arc"),)),
    Claim("table1-ratio", "C2/C1: the NLP controller needs less effort than the original",
          "Sec. 4.4, Table I", "fitted", f"{RATIO:.4f} (61.583 / 72.165)", "C2 / C1 of the two rows above",
          RATIO - RATIO_TOL, RATIO + RATIO_TOL,
          f"+-{RATIO_TOL:.3f}: the C1 and C2 tolerances propagated to the ratio",
          _ratio, ((_44N, "arc"), (_44F, "arc"))),
    Claim("v-at-vmax", "4.4, NLP gains: V sits at Vmax from the start for ~8.7 s",
          "Sec. 4.4, Fig. 13b (V at Vmax at the start; no duration given)", "prototype",
          "~8.7 s: " + _PROTO.format(v="8.7 s"),
          "time until V first leaves 0.5 m/s (within 1e-6 relative) in 4.4 NLP (arc)", 8.6, 8.8,
          "+-0.1 s: one sample; the time is a count of samples", _time_at_vmax, ((_44N, "arc"),), "s"),
    Claim("kv-start", "4.4, NLP gains: kv starts at ~0.99", "Fig. 14 (the plot; no number given)", "prototype",
          "~0.99: " + _PROTO.format(v="0.99"),
          "kv of the first sample of 4.4 NLP (arc)", 0.985, 0.995, _HALF_DIGIT.format(p="2 decimals"),
          _kv_start, ((_44N, "arc"),)),
    Claim("kv-falls", "4.4, NLP gains: kv falls while V is at Vmax", "Fig. 14 (the plot; not stated in the text)",
          "prototype", "falls 0.99 -> 0.92: " + _PROTO.format(v="a monotone fall"),
          "largest increase of kv from one sample to the next while V is at Vmax (4.4 NLP, arc)", 0, 1e-12,
          "monotone up to float rounding (1e-12)", _kv_rise_during_approach, ((_44N, "arc"),)),
    Claim("kv-floor", "4.4, NLP gains: kv is at its lower bound 0.92 once V leaves Vmax, and stays there",
          "Sec. 3.2, Eq. 23 and the text after Eq. 24", "paper",
          "0.92: \"The lower limits represent the values of kv and kw when the mobile robot reaches the desired "
          "trajectory\" (Sec. 3.2); Eq. 23: 0.92 < kv < 1",
          "largest |kv - 0.92| from the end of the approach at Vmax to the end", 0, 1e-12,
          "the lower bound is hit exactly; 1e-12 for float rounding", _kv_after_approach, ((_44N, "arc"),)),
    Claim("fixed-saturates", "Original controller (fixed gains): its commands exceed the bounds at the beginning",
          "Sec. 4.4, Fig. 13a", "paper",
          "saturation: \"the values of control actions, when the controller parameters are chosen empirically, "
          "saturate the actuators at the beginning\" (Sec. 4.4)",
          f"max of |V|/Vmax and |W|/Wmax over the first {BEGINNING:g} s of 4.4 fixed (arc)", 1 + BOUND_REL,
          math.inf, f"above 1: beyond a bound by more than the feasibility tolerance ({_REL})",
          _fixed_saturates, ((_44F, "arc"),), shown="> 1"),
    Claim("fixed-v-peak", "Original controller (fixed gains): peak V ~1.7 m/s at the start",
          "Sec. 4.4, Fig. 13a (saturation at the start; no peak value given)", "prototype",
          "~1.7 m/s: " + _PROTO.format(v="1.7 m/s"), "max |V| of 4.4 fixed (arc)", 1.65, 1.75,
          _HALF_DIGIT.format(p="1.7"), _fixed_peak("v"), ((_44F, "arc"),), "m/s"),
    Claim("fixed-w-peak", "Original controller (fixed gains): peak |W| ~0.83 rad/s",
          "Sec. 4.4, Fig. 13a (saturation at the start; no peak value given)", "prototype",
          "~0.83 rad/s: " + _PROTO.format(v="0.83 rad/s"), "max |W| of 4.4 fixed (arc)", 0.825, 0.835,
          _HALF_DIGIT.format(p="0.83"), _fixed_peak("w"), ((_44F, "arc"),), "rad/s"),
    Claim("error-paper", "Tracking error after reaching the trajectory below 0.06 m (4.1 line-circle)",
          "Sec. 4.1, Fig. 4", "paper",
          "< 0.06 m: \"the tracking errors, when the mobile robot reaches the desired trajectory, are less than "
          "0.06 m\" (Sec. 4.1, on the real Pioneer 3AT)",
          f"max error for t >= {STEADY_AFTER:g} s of 4.1 line-circle on the arc and pioneer plants", 0, 0.06,
          "the paper's bound as printed", _steady_error(((_41, "arc"), (_41, "pioneer"))),
          ((_41, "arc"), (_41, "pioneer")), "m"),
    Claim("error-arc", "Tracking error after convergence ~0.01 m on the arc plant",
          "Sec. 4.1, Fig. 4 (the paper gives only < 0.06 m, for the real robot)", "prototype",
          "~0.01 m: " + _PROTO.format(v="0.01 m on the arc plant"),
          f"max error for t >= {STEADY_AFTER:g} s over 4.1 line-circle and 4.4 NLP (arc)", 0.005, 0.015,
          _HALF_DIGIT.format(p="1 significant digit (0.01)"),
          _steady_error(((_41, "arc"), (_44N, "arc"))), ((_41, "arc"), (_44N, "arc")), "m"),
    Claim("error-pioneer", "Tracking error after convergence 0.003-0.010 m on the pioneer plant",
          "Sec. 4.1, Fig. 4 (the paper gives only < 0.06 m, for the real robot)", "prototype",
          "0.003-0.010 m: " + _PROTO.format(v="this range on the pioneer plant"),
          f"max error for t >= {STEADY_AFTER:g} s over 4.1 line-circle and 4.4 NLP (pioneer)", 0.003, 0.010,
          "the prototype's range as it gave it", _steady_error(((_41, "pioneer"), (_44N, "pioneer"))),
          ((_41, "pioneer"), (_44N, "pioneer")), "m"),
    Claim("eq26-t01", f"Eq. 26 disturbance: steady error 0.1 Vd T0 / (1 - kv) = {_E01:.4g} m at T0 = 0.1 s",
          "Sec. 4.2, Eq. 26, Fig. 9 (no value given)", "derived", f"{_E01:.4g} m: {_EQ26_DERIVATION}",
          f"mean error on the straight stretch after convergence ({STEADY_AFTER:g} <= t < 30 s) of 4.2, where the "
          "arc plant is the Euler model the formula is derived on", _E01 - _EQ26_TOL, _E01 + _EQ26_TOL,
          _EQ26_WHY, _eq26_line(_42), ((_42, "arc"),), "m"),
    Claim("eq26-t005", f"Eq. 26 disturbance: steady error {_E005:.4g} m at T0 = 0.05 s",
          "Sec. 4.3, Eq. 26, Fig. 11 (no value given)", "derived", f"{_E005:.4g} m: as eq26-t01 at T0 = 0.05 s",
          "as eq26-t01, on 4.3 (T0 = 0.05 s)", _E005 - _EQ26_TOL, _E005 + _EQ26_TOL,
          _EQ26_WHY, _eq26_line(_43), ((_43, "arc"),), "m"),
    Claim("eq26-halving", "Halving T0 halves the error under the Eq. 26 disturbance",
          "Sec. 4.3, Eq. 26, Figs. 9 vs 11", "derived", "x 0.5: the error of eq26-t01 is proportional to T0",
          f"mean error for t >= {STEADY_AFTER:g} s of 4.3 over that of 4.2 (line and circle)", 0.45, 0.55,
          "0.5 +- 0.05: the factor to one digit (the circle's model error is not in the derivation)",
          _eq26_ratio, ((_42, "arc"), (_43, "arc"))),
    Claim("t0-decreases", "A shorter sample time decreases the error under the Eq. 26 disturbance",
          "Sec. 4.3, Figs. 9 vs 11", "paper",
          "a decrease: \"When comparing Figs. 9 and 11 it is observed that the tracking errors have considerably "
          "decreased\" (Sec. 4.3)",
          f"mean error for t >= {STEADY_AFTER:g} s of 4.3 (T0 = 0.05 s) over that of 4.2 (T0 = 0.1 s)", 0,
          1 - BOUND_REL, "below 1: the paper states a decrease, not its size", _eq26_ratio,
          ((_42, "arc"), (_43, "arc")), shown="< 1"),
    Claim("square-corners", "Square: no gains keep |W| <= Wmax through a 90-degree corner; W saturates there",
          "Sec. 4.1, Figs. 6-8 (the paper's square stays within the bounds, Fig. 8a)", "derived",
          "every corner: the reference turns 90 degrees in one sample, a turn that takes pi/2 / 0.45 = 3.5 s at "
          "Wmax, so Eq. 11's |W| is far above Wmax for any kw in [0.94, 1]",
          f"fraction of the corners after {STEADY_AFTER:g} s with an infeasible_w sample and |W| = Wmax within "
          "0.3 s before to 0.5 s after the heading jump", 1, 1, "every corner", _square_infeasible,
          ((_SQ, "arc"),)),
    Claim("square-between", "Square: between corners the error returns close to zero",
          "Sec. 4.1, Fig. 7", "paper",
          "close to zero: \"the tracking errors remain close to zero after the robot reaches the trajectory\" "
          "(Sec. 4.1)", "max error in the last second before each "
          f"corner after {STEADY_AFTER:g} s (4.1 square, arc)", 0, 0.06,
          "the paper's own bound for the error once on the trajectory (< 0.06 m, Sec. 4.1)", _square_between,
          ((_SQ, "arc"),), "m"),
)

if len({c.key for c in CLAIMS}) != len(CLAIMS):  # pragma: no cover - a typo in the table
    raise RuntimeError("claims: duplicate key")


def cell(text: str) -> str:
    """``text`` made safe for one cell of a Markdown table."""
    return text.replace("|", "\\|")


def table_markdown(claims: Sequence[Claim] = CLAIMS) -> str:
    """The claims table without our values (docs/claims.md holds it verbatim; a test keeps them equal)."""
    lines = ["| key | claim | source | expected value from | expected | ours: how computed | accepted | why |",
             "|---|---|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(cell(x) for x in (f"`{c.key}`", c.claim, c.source, c.origin, c.expected, c.computed,
                                                  c.accepted, c.tolerance)) + " |"
              for c in claims]
    return "\n".join(lines) + "\n"

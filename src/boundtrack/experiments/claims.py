"""The paper's claims of Sections 4.1-4.4 as one table: the report of ``boundtrack reproduce`` and
``tests/test_paper_numbers.py`` both read it, so a claim and its tolerance are written once (docs/claims.md).

Each :class:`Claim` names its source (section, figure, table of the paper, or the project's own prototype
measurement where the paper gives no number), the value printed there, how our value is computed from the runs
(``measure``, a function of the runs of :data:`boundtrack.spec.PAPER_SCENARIOS` keyed by ``(scenario, plant)``),
the interval that counts as reproduced and why it is that wide. Tolerances are as tight as the source's own
precision allows: a number printed as 1.7 is read as 1.7 +- 0.05 (half a unit of its last digit).

``fitted`` marks claims about numbers calibrated to the paper: the fixed gains kv = kw = 0.94 and the
circle's duration 52.9 s were chosen to reproduce Table I, so matching Table I is a check of the
calibration, not independent evidence. The report counts the two kinds apart.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from boundtrack.sim.loop import RunResult
from boundtrack.sim.metrics import first_time_at_bound, table1_cost

#: ``(scenario name, plant kind)`` of one run.
RunKey = tuple[str, str]
Runs = Mapping[RunKey, RunResult]

# Sections 4.1-4.4: the bounds and sample time of every paper scenario; Eq. 23: the lower gain bound of kv.
V_MAX, W_MAX, T0, KV_MIN = 0.5, 0.45, 0.1, 0.92
#: The bounds are on the sent command; 1e-9 relative covers only the float rounding of the limits.
BOUND_REL = 1e-9
#: Start of the window "after convergence", s: the scenarios' ``[metrics] steady_after`` (the 4.4 approach at
#: Vmax ends at ~8.7 s, the 4.1 one at ~3.4 s).
STEADY_AFTER = 20.0
#: Reference speed and turn rate of the line-circle reference (Section 4.1), m/s and rad/s.
VD, WD = 0.3, 0.25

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
    """One claim of the paper: where it is, what it says, how we measure it and what counts as reproduced.

    ``low <= value <= high`` (closed interval, in ``unit``) is "reproduced"; ``tolerance`` says why the interval
    is that wide. ``needs`` lists the runs ``measure`` reads.
    """

    key: str
    claim: str
    source: str
    paper: str
    computed: str
    low: float
    high: float
    tolerance: str
    measure: Callable[[Runs], Measure]
    needs: tuple[RunKey, ...]
    unit: str = ""
    fitted: bool = False

    def __post_init__(self) -> None:
        if not self.low <= self.high:
            raise ValueError(f"{self.key}: low {self.low} > high {self.high}")

    @property
    def accepted(self) -> str:
        """The accepted interval as text, with the unit."""
        lo, hi = self.low, self.high
        text = f"= {_num(lo)}" if lo == hi else f">= {_num(lo)}" if math.isinf(hi) else f"[{_num(lo)}, {_num(hi)}]"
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
        return {"key": c.key, "claim": c.claim, "source": c.source, "paper": c.paper, "computed": c.computed,
                "value": self.value, "unit": c.unit, "low": c.low, "high": c.high, "tolerance": c.tolerance,
                "fitted": c.fitted, "holds": self.holds, "detail": self.detail}


@dataclass(frozen=True)
class Tally:
    """Claims reproduced, counted apart for independent and fitted (calibration) claims."""

    independent: int
    independent_total: int
    fitted: int
    fitted_total: int

    @property
    def all_hold(self) -> bool:
        """True when every claim, fitted or independent, holds."""
        return self.independent == self.independent_total and self.fitted == self.fitted_total

    def __str__(self) -> str:
        return (f"independent: {self.independent}/{self.independent_total} reproduced; "
                f"fitted (calibration): {self.fitted}/{self.fitted_total} match")


def tally(outcomes: Iterable[Outcome]) -> Tally:
    """Count the outcomes that hold, independent and fitted apart."""
    outs = list(outcomes)
    ind = [o for o in outs if not o.claim.fitted]
    fit = [o for o in outs if o.claim.fitted]
    return Tally(sum(o.holds for o in ind), len(ind), sum(o.holds for o in fit), len(fit))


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


def _bounds(plant: str) -> Callable[[Runs], Measure]:
    def measure(runs: Runs) -> Measure:
        rs = [runs[(n, plant)] for n in NLP_SCENARIOS]
        n_out = sum(int(np.count_nonzero(_out_of_bounds(r, "v", "w"))) for r in rs)
        vmax = max(float(np.max(np.abs(r["v"]))) for r in rs)
        wmax = max(float(np.max(np.abs(r["w"]))) for r in rs)
        return Measure(n_out, f"max |V| {vmax:.4f} m/s, max |W| {wmax:.4f} rad/s")
    return measure


def _no_saturation(runs: Runs) -> Measure:
    bad = 0
    other: set[str] = set()
    for n in LINE_CIRCLE:
        r = runs[(n, "arc")]
        odd = ~np.isin(r["status"], ("interior", "v_bound"))
        other |= set(r["status"][odd].tolist())
        bad += int(np.count_nonzero(odd | _out_of_bounds(r, "v_cmd", "w_cmd")))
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


def _fixed_peak(col: str) -> Callable[[Runs], Measure]:
    def measure(runs: Runs) -> Measure:
        r = runs[("paper-4.4-fixed", "arc")]
        out = int(np.count_nonzero(_out_of_bounds(r, "v", "w")))
        return Measure(float(np.max(np.abs(r[col]))), f"{out} samples beyond the bounds")
    return measure


def _steady_error(plant: str) -> Callable[[Runs], Measure]:
    def measure(runs: Runs) -> Measure:
        e = {n: float(np.max(runs[(n, plant)]["error"][runs[(n, plant)]["t"] >= STEADY_AFTER]))
             for n in LINE_CIRCLE}
        return Measure(max(e.values()), ", ".join(f"{n[6:]} {v:.4f} m" for n, v in e.items()))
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

CLAIMS: tuple[Claim, ...] = (
    Claim("bounds-arc", "NLP gains: |V| <= 0.5 m/s and |W| <= 0.45 rad/s at every sample (arc plant)",
          "Secs. 4.1-4.4, Figs. 5a, 8a, 10, 13b", "never exceeded",
          "samples of the five NLP scenarios whose sent V or W exceeds a bound", 0, 0,
          "none allowed; 1e-9 relative slack for the float rounding of the limits",
          _bounds("arc"), tuple((n, "arc") for n in NLP_SCENARIOS), "samples"),
    Claim("bounds-pioneer", "NLP gains: |V| <= 0.5 m/s and |W| <= 0.45 rad/s at every sample (pioneer plant)",
          "Secs. 4.1-4.4 (real Pioneer)", "never exceeded",
          "as bounds-arc, on the pioneer dynamic plant", 0, 0,
          "none allowed; 1e-9 relative slack for the float rounding of the limits",
          _bounds("pioneer"), tuple((n, "pioneer") for n in NLP_SCENARIOS), "samples"),
    Claim("no-saturation", "4.1 and 4.4 need no saturation: every sample's optimal gains are feasible",
          "Secs. 4.1, 4.4 (Figs. 5, 13b)", "no saturation",
          "samples of 4.1 line-circle and 4.4 NLP (arc) with a status other than interior / v_bound, or whose "
          "law output (v_cmd, w_cmd) exceeds a bound", 0, 0,
          "none allowed (the optimum is interior or v_bound at every sample of 4.1 and 4.4)",
          _no_saturation, ((_41, "arc"), (_44N, "arc")), "samples"),
    Claim("table1-c1", "Table I C1: cost of the original controller (fixed gains kv = kw = 0.94)",
          "Table I", f"{PAPER_C1}", "sum of 0.5 V^2 + 0.5 W^2 over the samples of 4.4 fixed (arc)",
          PAPER_C1 - C1_TOL, PAPER_C1 + C1_TOL,
          f"+-{C1_TOL:.2f}: the gains are fitted to 2 decimals and C1 moves by {C1_PER_HALF_GAIN_STEP} per "
          f"0.005 of the gain, plus half a sample's cost ({0.5 * SAMPLE_COST:.3f}) for the fitted duration",
          _cost(_44F), ((_44F, "arc"),), fitted=True),
    Claim("table1-c2", "Table I C2: cost of the NLP controller",
          "Table I", f"{PAPER_C2}", "sum of 0.5 V^2 + 0.5 W^2 over the samples of 4.4 NLP (arc)",
          PAPER_C2 - C2_TOL, PAPER_C2 + C2_TOL,
          f"+-{C2_TOL:.3f}: half the cost of one sample of the circle, whose duration is fitted to Table I "
          "to one sample (0.1 s)",
          _cost(_44N), ((_44N, "arc"),), fitted=True),
    Claim("table1-ratio", "C2/C1: the NLP controller needs less effort than the original",
          "Sec. 4.4, Table I", f"{RATIO:.4f} (61.583 / 72.165)", "C2 / C1 of the two rows above",
          RATIO - RATIO_TOL, RATIO + RATIO_TOL,
          f"+-{RATIO_TOL:.3f}: the C1 and C2 tolerances propagated to the ratio",
          _ratio, ((_44N, "arc"), (_44F, "arc")), fitted=True),
    Claim("v-at-vmax", "4.4, NLP gains: V sits at Vmax from the start for ~8.7 s",
          "Sec. 4.4, Fig. 13b; prototype [measured]", "~8.7 s",
          "time until V first leaves 0.5 m/s (within 1e-6 relative) in 4.4 NLP (arc)", 8.6, 8.8,
          "+-0.1 s: one sample; the time is a count of samples", _time_at_vmax, ((_44N, "arc"),), "s"),
    Claim("kv-start", "4.4, NLP gains: kv starts at ~0.99", "Fig. 14; prototype [measured]", "~0.99",
          "kv of the first sample of 4.4 NLP (arc)", 0.985, 0.995, _HALF_DIGIT.format(p="2 decimals"),
          _kv_start, ((_44N, "arc"),)),
    Claim("kv-falls", "4.4, NLP gains: kv falls while V is at Vmax", "Fig. 14", "falls 0.99 -> 0.92",
          "largest increase of kv from one sample to the next while V is at Vmax (4.4 NLP, arc)", 0, 1e-12,
          "monotone up to float rounding (1e-12)", _kv_rise_during_approach, ((_44N, "arc"),)),
    Claim("kv-floor", "4.4, NLP gains: kv is at its lower bound 0.92 once V leaves Vmax, and stays there",
          "Fig. 14", "0.92", "largest |kv - 0.92| from the end of the approach at Vmax to the end",
          0, 1e-12, "the lower bound is hit exactly; 1e-12 for float rounding",
          _kv_after_approach, ((_44N, "arc"),)),
    Claim("fixed-v-peak", "Original controller (fixed gains) saturates: peak V ~1.7 m/s at the start",
          "Sec. 4.4, Fig. 13a", "~1.7 m/s", "max |V| of 4.4 fixed (arc)", 1.65, 1.75,
          _HALF_DIGIT.format(p="1.7 (read from Fig. 13a)"), _fixed_peak("v"), ((_44F, "arc"),), "m/s"),
    Claim("fixed-w-peak", "Original controller (fixed gains) saturates: peak |W| ~0.83 rad/s",
          "Sec. 4.4, Fig. 13a", "~0.83 rad/s", "max |W| of 4.4 fixed (arc)", 0.825, 0.835,
          _HALF_DIGIT.format(p="0.83 (read from Fig. 13a)"), _fixed_peak("w"), ((_44F, "arc"),), "rad/s"),
    Claim("error-arc", "Tracking error after convergence ~0.01 m on the arc plant (real robot: < 0.06 m)",
          "Sec. 4.1, Fig. 4; prototype [measured]", "< 0.06 m (robot); ~0.01 m (arc)",
          f"max error for t >= {STEADY_AFTER:g} s over 4.1 line-circle and 4.4 NLP (arc)", 0.005, 0.015,
          _HALF_DIGIT.format(p="1 significant digit (0.01)"),
          _steady_error("arc"), ((_41, "arc"), (_44N, "arc")), "m"),
    Claim("error-pioneer", "Tracking error after convergence 0.003-0.010 m on the pioneer plant",
          "Sec. 4.1, Fig. 4; prototype [measured]", "0.003-0.010 m",
          f"max error for t >= {STEADY_AFTER:g} s over 4.1 line-circle and 4.4 NLP (pioneer)", 0.003, 0.010,
          "the prototype's range as printed", _steady_error("pioneer"), ((_41, "pioneer"), (_44N, "pioneer")), "m"),
    Claim("eq26-t01", "Eq. 26 disturbance: steady error 0.1 Vd T0 / (1 - kv) = 0.0375 m at T0 = 0.1 s",
          "Sec. 4.2, Fig. 9", "~0.037 m",
          f"mean error on the straight stretch after convergence ({STEADY_AFTER:g} <= t < 30 s) of 4.2, where the "
          "arc plant is the Euler model the formula is derived on", 0.037, 0.038,
          "0.0375 +- 0.0005: quoted as 0.037, half a unit of its last digit", _eq26_line(_42), ((_42, "arc"),),
          "m"),
    Claim("eq26-t005", "Eq. 26 disturbance: steady error 0.01875 m at T0 = 0.05 s",
          "Sec. 4.3, Fig. 11", "~0.019 m", "as eq26-t01, on 4.3 (T0 = 0.05 s)", 0.01825, 0.01925,
          "0.01875 +- 0.0005: quoted as 0.019, half a unit of its last digit", _eq26_line(_43), ((_43, "arc"),),
          "m"),
    Claim("eq26-halving", "Halving T0 halves the error under the Eq. 26 disturbance",
          "Sec. 4.3, Figs. 9 vs 11", "\"considerably decreased\"; formula: x 0.5",
          f"mean error for t >= {STEADY_AFTER:g} s of 4.3 over that of 4.2 (line and circle)", 0.45, 0.55,
          "0.5 +- 0.05: the formula's factor, to one digit", _eq26_ratio, ((_42, "arc"), (_43, "arc"))),
    Claim("square-corners", "Square: no gains keep |W| <= Wmax through a 90-degree corner; W saturates there",
          "Sec. 4.1, Figs. 6-8", "corners unavoidable (a 90-degree turn takes 3.5 s)",
          f"fraction of the corners after {STEADY_AFTER:g} s with an infeasible_w sample and |W| = Wmax within "
          "0.3 s before to 0.5 s after the heading jump", 1, 1, "every corner", _square_infeasible,
          ((_SQ, "arc"),)),
    Claim("square-between", "Square: between corners the error returns near zero",
          "Sec. 4.1, Fig. 7", "remains close to zero", "max error in the last second before each "
          f"corner after {STEADY_AFTER:g} s (4.1 square, arc)", 0, 0.015,
          "the arc plant's converged band (error-arc: 0.01 +- 0.005)", _square_between, ((_SQ, "arc"),), "m"),
)

if len({c.key for c in CLAIMS}) != len(CLAIMS):  # pragma: no cover - a typo in the table
    raise RuntimeError("claims: duplicate key")


def cell(text: str) -> str:
    """``text`` made safe for one cell of a Markdown table."""
    return text.replace("|", "\\|")


def table_markdown(claims: Sequence[Claim] = CLAIMS) -> str:
    """The claims table without our values (docs/claims.md holds it verbatim; a test keeps them equal)."""
    lines = ["| key | claim | source | paper | ours: how computed | accepted | why | fitted |",
             "|---|---|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(cell(x) for x in (f"`{c.key}`", c.claim, c.source, c.paper, c.computed, c.accepted,
                                                  c.tolerance, "yes" if c.fitted else "no")) + " |"
              for c in claims]
    return "\n".join(lines) + "\n"

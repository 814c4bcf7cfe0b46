"""Gain-solver and closed-loop benchmark, every method side by side in one run.

``main()`` returns a Markdown section:

* time per **single** gain solve (each call timed on its own, once; median and p99 in microseconds) through
  ``solve_gains`` for ``exact`` (numba-compiled kernel, the default install), ``slsqp`` and ``trust-constr``, and
  for the exact kernel's source run interpreted (``exact._solve``, numba's ``.py_func``: what runs if numba cannot
  compile), on the same instances, back to back per instance; per solver path: (a) closed-form path (status
  interior / v_bound), (b) the 1-D search (w_bound; infeasible_w, which searches and finds nothing), (c) all;
* the first ``step`` after constructing a ``ConstrainedController`` against its 10th, in fresh subprocesses
  (the constructor warms the solver up);
* the closed-loop samples/s of scenario 4.4 through ``Controller.step`` (the only call ``simulate`` makes);
* the exact solver's median per speed law and direction (docs/speed-laws.md), on the same instances.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np

from boundtrack.control import ConstrainedController
from boundtrack.core.law import GainProblem
from boundtrack.core.params import Limits
from boundtrack.core.reference import from_segments
from boundtrack.sim import make_plant, simulate
from boundtrack.solvers import exact, solve_gains

N_EXACT = 2000  # instances timed for exact (compiled and interpreted) and slsqp
N_TRUST = 40  # trust-constr costs ~50 ms a call: a subset of the same instances
N_FRESH = 5  # fresh subprocesses for the first-step measurement
BLOCK = 100  # instances per block of the timing loop
COMPILED, INTERPRETED, COLD = "exact", "exact interpreted (py_func)", "exact after an SLSQP call"
SCENARIO_44 = [(0.3, 0.0, 30.0), (0.3, 0.25, 52.9)]


def random_problem(rng: np.random.Generator) -> GainProblem:
    """A random sample near a feasible reference (speed 0.05-0.48 m/s, turn +-0.5 rad/s, error up to ~0.6 m,
    heading error up to 1.2 rad, predict mode, the paper's T0 and bounds). About 70 % need the 1-D search: a
    deliberately hard mix."""
    t0 = 0.1
    speed, th_d, wd = rng.uniform(0.05, 0.48), rng.uniform(-math.pi, math.pi), rng.uniform(-0.5, 0.5)
    p0 = rng.normal(0.0, 1.0, 2)
    p1 = p0 + speed * t0 * np.array([math.cos(th_d), math.sin(th_d)])
    p2 = p1 + speed * t0 * np.array([math.cos(th_d + wd * t0), math.sin(th_d + wd * t0)])
    x, y = p0 - rng.uniform(0.0, 0.6) * rng.normal(0.0, 1.0, 2)
    return GainProblem(pose=(float(x), float(y), th_d + rng.uniform(-1.2, 1.2)),
                       ref=((float(p0[0]), float(p0[1])), (float(p1[0]), float(p1[1])),
                            (float(p2[0]), float(p2[1]))), sample_time=t0, v_max=0.5, w_max=0.45)


def _kernel_args(p: GainProblem) -> tuple:
    off = math.inf
    return (*p.flat, p.sample_time, p.v_max, p.w_max, p.kv_min, p.kw_min, p.kv_max, p.kw_max, exact.PREDICT, 0.0,
            False, exact.LAWS[p.speed_law], p.direction == "reverse", p.backward, p.v_prev, p.w_prev,
            off if p.a_max is None else p.a_max, off if p.alpha_max is None else p.alpha_max,
            off if p.wheel_speed_max is None else p.wheel_speed_max,
            1.0 if p.track_width is None else p.track_width, p.heading_drift)


#: Every robot limit of docs/robot-limits-nlp.md on (a Pioneer 3-DX's track width 0.381 m).
ROBOT_LIMITS = {"a_max": 0.5, "alpha_max": 1.5, "wheel_speed_max": 0.6, "track_width": 0.381}
#: Statuses of the closed-form path (no 1-D search): the V-side limit or nothing active at the optimum.
CLOSED_FORM = ("interior", "v_bound", "accel_v")


def limit_medians(probs: list[GainProblem]) -> list[str]:
    """Markdown rows: median / p99 (µs) of the exact solver with every robot limit on, per path. Each instance
    gets a previous command as in a closed loop: the paper's own answer at that sample, moved inside the limits
    (so the accelerations bind now and then, as they do when tracking)."""
    ps = []
    for p in probs:
        sol = solve_gains(p)
        v_prev = min(max(sol.v, 0.0), 0.6)
        w_prev = max(-0.45, min(0.45, sol.w, 2.0 * (0.6 - v_prev) / 0.381), -2.0 * (0.6 - v_prev) / 0.381)
        ps.append(GainProblem(pose=p.pose, ref=p.ref, sample_time=p.sample_time, v_max=p.v_max, w_max=p.w_max,
                              v_prev=v_prev, w_prev=w_prev, **ROBOT_LIMITS))
    for p in ps[:50]:
        solve_gains(p)
    us = [_once(solve_gains, p) for p in ps]
    status = [solve_gains(p).status for p in ps]
    rows = []
    for label, keep in (("closed-form path (" + " / ".join(CLOSED_FORM) + ")", lambda s: s in CLOSED_FORM),
                        ("1-D search (w_bound / accel_w / wheel)", lambda s: s in ("w_bound", "accel_w", "wheel")),
                        ("fallback (infeasible_*)", lambda s: s.startswith("infeasible")),
                        ("all", lambda s: True)):
        sel = [u for u, s in zip(us, status, strict=True) if keep(s)]
        m, p99 = _stats(sel)
        rows.append(f"| {label} | {len(sel)} | {m:.1f} / {p99:.0f} |")
    return rows


OPTIONS = (("paper", "forward", False), ("paper", "reverse", True), ("projected", "forward", False),
           ("projected", "reverse", False), ("projected", "reverse", True))


def option_medians(probs: list[GainProblem]) -> list[str]:
    """Markdown rows: median / p99 (µs) of the exact solver and its statuses, per speed law and direction (the
    same instances; ``backward``: the sample driven backwards)."""
    rows = []
    for law, direction, backward in OPTIONS:
        ps = [GainProblem(pose=p.pose, ref=p.ref, sample_time=p.sample_time, v_max=p.v_max, w_max=p.w_max,
                          speed_law=law, direction=direction, backward=backward) for p in probs]
        for p in ps[:50]:
            solve_gains(p)
        us = [_once(solve_gains, p) for p in ps]
        counts: dict[str, int] = {}
        for p in ps:
            s = solve_gains(p).status
            counts[s] = counts.get(s, 0) + 1
        m, p99 = _stats(us)
        rows.append(f"| {law} | {direction}{' (backwards)' if backward else ''} | {m:.1f} / {p99:.0f} | "
                    + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + " |")
    return rows


def _once(fn, *args) -> float:
    tic = time.perf_counter()
    fn(*args)
    return (time.perf_counter() - tic) * 1e6


def _stats(us: list[float]) -> tuple[float, float]:
    a = np.asarray([u for u in us if not math.isnan(u)])
    if not a.size:
        return math.nan, math.nan
    return float(np.median(a)), float(np.percentile(a, 99))


_FRESH = """
import json, time
tic = time.perf_counter()
from boundtrack.control import ConstrainedController
from boundtrack.core.params import Limits
from boundtrack.core.reference import from_segments
from boundtrack.sim import make_plant
from boundtrack.solvers import exact
t_import = time.perf_counter() - tic
ref = from_segments((1.5, 2.0), {segments!r}, 0.1)
tic = time.perf_counter()
ctrl = ConstrainedController(Limits(0.5, 0.45), 0.1)
t_ctor = time.perf_counter() - tic
stats = exact._kernel().stats
plant = make_plant("arc", 0.1)
passes = []
for _ in range(2):  # the same 10 samples twice: fresh, then again once everything has run
    ctrl.reset()
    state, steps, status = (0.0, 0.0, 0.0), [], []
    for n in range(10):
        tic = time.perf_counter()
        cmd = ctrl.step(state[:3], ref, n)
        steps.append(time.perf_counter() - tic)
        status.append(cmd.status)
        state = plant.step(state, cmd.v, cmd.w)
    passes.append(steps)
print(json.dumps({{"import": t_import, "ctor": t_ctor, "steps": passes[0], "again": passes[1], "status": status,
                  "cache_hits": sum(stats.cache_hits.values()), "cache_misses": sum(stats.cache_misses.values())}}))
"""


def first_steps() -> list[dict]:
    """First-step timings in ``N_FRESH`` fresh interpreters: import, construction (warm-up included), steps 1-10."""
    code = _FRESH.format(segments=SCENARIO_44)
    out = []
    for _ in range(N_FRESH):
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        out.append(json.loads(res.stdout.strip().splitlines()[-1]))
    return out


def closed_loop_rate(repeat: int = 5) -> tuple[float, int]:
    """Samples/s of scenario 4.4 (NLP gains, arc plant, through ``step``): median of ``repeat`` runs."""
    ref = from_segments((1.5, 2.0), SCENARIO_44, 0.1)
    ctrl = ConstrainedController(Limits(0.5, 0.45), 0.1)
    plant = make_plant("arc", 0.1)
    rates = []
    for _ in range(repeat):
        tic = time.perf_counter()
        run = simulate(ctrl, plant, ref, (0.0, 0.0, 0.0))
        rates.append(len(run) / (time.perf_counter() - tic))
    return float(np.median(rates)), len(run)


def main() -> str:
    assert exact.warmup(), "the default install must run the compiled kernel"
    rng = np.random.default_rng(2024)
    probs = [random_problem(rng) for _ in range(N_EXACT)]
    for p in probs[:50]:  # warm-up of every path (imports, caches)
        solve_gains(p)
        solve_gains(p, "slsqp")
        exact._solve(*_kernel_args(p))
    rows = [{"status": solve_gains(p).status, "trust-constr": math.nan} for p in probs]
    # Blocks of BLOCK instances: in each, every method runs over the block, each call timed on its own, so that
    # machine drift hits all methods alike while each runs with its own code in the CPU caches, as a solver
    # called at every sample of a control loop does. COLD: exact timed right after an SLSQP call instead.
    for start in range(0, N_EXACT, BLOCK):
        block = range(start, min(start + BLOCK, N_EXACT))
        for i in block:
            rows[i][COMPILED] = _once(solve_gains, probs[i])
        for i in block:
            rows[i][INTERPRETED] = _once(exact._solve, *_kernel_args(probs[i]))
        for i in block:
            rows[i]["slsqp"] = _once(solve_gains, probs[i], "slsqp")
            rows[i][COLD] = _once(solve_gains, probs[i])
        for i in block:
            if i < N_TRUST:
                rows[i]["trust-constr"] = _once(solve_gains, probs[i], "trust-constr")
    per_option = option_medians(probs)
    per_limit = limit_medians(probs)
    fresh = first_steps()
    rate, n_samples = closed_loop_rate()
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1

    def cell(sel: list, key: str, digits: int) -> str:
        vals = [r[key] for r in sel if not math.isnan(r[key])]
        if not vals:
            return "n/a"
        m, p99 = _stats(vals)
        extra = f" ({len(vals)})" if key == "trust-constr" else ""
        return f"{m:.{digits}f} / {p99:.{digits}f}{extra}"

    def ratio(sel: list, num: str) -> str:
        a, b = _stats([r[num] for r in sel])[0], _stats([r[COMPILED] for r in sel])[0]
        return "n/a" if math.isnan(a) or math.isnan(b) else f"{a / b:.0f}x"

    def line(label: str, sel: list) -> str:
        return (f"| {label} | {len(sel)} | {cell(sel, COMPILED, 1)} | {cell(sel, COLD, 1)} | {cell(sel, 'slsqp', 0)} | "
                f"{cell(sel, 'trust-constr', 0)} | {cell(sel, INTERPRETED, 0)} | {ratio(sel, 'slsqp')} | "
                f"{ratio(sel, 'trust-constr')} | {ratio(sel, INTERPRETED)} |")

    closed = [r for r in rows if r["status"] in ("interior", "v_bound")]
    wb = [r for r in rows if r["status"] == "w_bound"]
    iw = [r for r in rows if r["status"] == "infeasible_w"]
    e_closed = _stats([r[COMPILED] for r in closed])
    e_all = _stats([r[COMPILED] for r in rows])
    s_all = _stats([r["slsqp"] for r in rows])
    c_closed = _stats([r[COLD] for r in closed])
    c_all = _stats([r[COLD] for r in rows])
    step1 = float(np.median([f["steps"][0] for f in fresh])) * 1e6
    step10 = float(np.median([f["steps"][9] for f in fresh])) * 1e6
    again1 = float(np.median([f["again"][0] for f in fresh])) * 1e6
    first_status, tenth_status = fresh[0]["status"][0], fresh[0]["status"][9]
    ctor = float(np.median([f["ctor"] for f in fresh]))
    imp = float(np.median([f["import"] for f in fresh]))
    hits = sum(f["cache_hits"] for f in fresh)
    out = [
        "## Gain solvers and closed loop (`benchmarks/bench_solvers.py`)",
        "",
        (f"{N_EXACT} random `predict`-mode instances (seed 2024; statuses: "
         + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
         + f"), every method on the same instances in one run, each call timed once on its own (no best-of), in "
         f"blocks of {BLOCK} instances where each method runs over the block in turn; trust-constr on the first "
         f"{N_TRUST}. `{COLD}`: exact timed again right after each SLSQP call, with SLSQP's working set in the "
         f"CPU caches (the cost of a solver called among other work). Times in µs, median / p99, through "
         f"`solve_gains` (the interpreted kernel through `exact._solve` directly); speed-ups are ratios of "
         f"medians against `{COMPILED}`."),
        "",
        (f"| instances | n | {COMPILED} | {COLD} | slsqp | trust-constr (n) | {INTERPRETED} | slsqp / exact | "
         f"trust-constr / exact | interpreted / exact |"),
        "|---|---|---|---|---|---|---|---|---|---|",
        line("closed-form path (interior / v_bound)", closed),
        line("1-D search (w_bound)", wb),
        line("1-D search, nothing feasible (infeasible_w)", iw),
        line("all random instances", rows),
        "",
        (f"First `step` after `ConstrainedController(...)`, {N_FRESH} fresh interpreters (scenario 4.4 from its "
         f"start): import {imp:.2f} s, construction {ctor:.2f} s (the warm-up: numba kernel loaded from its disk "
         f"cache in {hits}/{N_FRESH} runs, then 16 steps of a short reference), then step 1 **{step1:.1f} µs** "
         f"({first_status}), step 10 **{step10:.1f} µs** ({tenth_status}), and step 1 again after those ten "
         f"{again1:.1f} µs (medians)."),
        "",
        (f"Closed loop, scenario 4.4 (NLP gains, exact solver, arc plant, {n_samples} samples, through "
         f"`Controller.step`, median of 5 runs): **{rate:,.0f} samples/s**."),
        "",
        (f"Targets: closed-form path median <= 5 µs ({'met' if e_closed[0] <= 5 else 'missed'}: "
         f"{e_closed[0]:.1f} µs); p99 <= 100 µs over random instances ({'met' if e_all[1] <= 100 else 'missed'}: "
         f"{e_all[1]:.0f} µs); median >= 100x faster than slsqp ({s_all[0] / e_all[0]:.0f}x, "
         f"{'met' if s_all[0] / e_all[0] >= 100 else 'missed'}); first step <= 10th "
         f"({'met' if step1 <= step10 else 'missed'}: {step1:.1f} vs {step10:.1f} µs; compiling or loading the kernel "
         f"is done by the constructor, what remains is cold CPU caches); closed loop through "
         f"`step` >= 50,000 samples/s ({'met' if rate >= 50_000 else 'missed'}). Right after an SLSQP call: "
         f"closed-form median {c_closed[0]:.1f} µs, p99 over all {c_all[1]:.0f} µs, {s_all[0] / c_all[0]:.0f}x "
         f"faster than SLSQP."),
        "",
        "Exact solver per speed law and direction (the same instances; µs, median / p99, through `solve_gains`):",
        "",
        "| speed law | direction | exact | statuses |",
        "|---|---|---|---|",
        *per_option,
        "",
        ("Exact solver with every robot limit on (a_max 0.5 m/s^2, alpha_max 1.5 rad/s^2, wheels 0.6 m/s, track "
         "0.381 m; docs/robot-limits-nlp.md), the same instances, each from a previous command inside the limits "
         "(µs, median / p99, through `solve_gains`; target: closed-form path median <= 5 µs):"),
        "",
        "| instances | n | exact |",
        "|---|---|---|",
        *per_limit,
        "",
    ]
    return "\n".join(out)


if __name__ == "__main__":
    print(main())

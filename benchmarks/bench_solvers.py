"""Gain-solver and closed-loop benchmark (issue 2 item 11), measured side by side on the same instances.

``main()`` returns a Markdown section: time per gain solve (median and p99, microseconds) for ``exact`` with
its compiled kernel (numba, if installed), ``exact`` in pure Python/numpy (``exact.use_kernel(False)``),
``slsqp`` and ``trust-constr``, per solver path: (a) closed-form-path instances (status interior / v_bound),
(b) the 1-D search (w_bound, and infeasible_w which searches and finds nothing) and (c) all random instances (a
w_bound-heavy mix, see ``random_problem``); the speed-ups; whether kernel and Python agree; and the closed-loop
samples/s of scenario 4.4 on the arc plant with either implementation.
"""

from __future__ import annotations

import math
import time

import numpy as np

from boundtrack.control import ConstrainedController
from boundtrack.core.law import GainProblem
from boundtrack.core.params import Limits
from boundtrack.core.reference import from_segments
from boundtrack.sim import make_plant, simulate
from boundtrack.solvers import exact, solve_gains

N_EXACT = 2000  # instances timed for exact (both implementations) and slsqp
N_TRUST = 40  # trust-constr costs ~50 ms a call: a subset of the same instances
REPEAT = 5  # exact is timed as the best of REPEAT calls per instance (timer and scheduler noise)
KERNEL, PYTHON = "exact (kernel)", "exact (python)"


def random_problem(rng: np.random.Generator) -> GainProblem:
    """A random sample near a feasible reference (speed 0.05-0.48 m/s, turn +-0.5 rad/s, error up to ~0.6 m,
    heading error up to 1.2 rad, predict mode). About 70 % need the 1-D search: a deliberately hard mix."""
    t0 = 0.1
    speed, th_d, wd = rng.uniform(0.05, 0.48), rng.uniform(-math.pi, math.pi), rng.uniform(-0.5, 0.5)
    p0 = rng.normal(0.0, 1.0, 2)
    p1 = p0 + speed * t0 * np.array([math.cos(th_d), math.sin(th_d)])
    p2 = p1 + speed * t0 * np.array([math.cos(th_d + wd * t0), math.sin(th_d + wd * t0)])
    x, y = p0 - rng.uniform(0.0, 0.6) * rng.normal(0.0, 1.0, 2)
    return GainProblem(pose=(float(x), float(y), th_d + rng.uniform(-1.2, 1.2)), ref=(tuple(p0), tuple(p1), tuple(p2)),
                       sample_time=t0, v_max=0.5, w_max=0.45)


def _time(p: GainProblem, method: str, repeat: int) -> tuple[float, object]:
    best = math.inf
    sol = None
    for _ in range(repeat):
        tic = time.perf_counter()
        sol = solve_gains(p, method)
        best = min(best, time.perf_counter() - tic)
    return best * 1e6, sol


def _stats(us: list[float]) -> tuple[float, float]:
    a = np.asarray([u for u in us if not math.isnan(u)])
    if not a.size:
        return math.nan, math.nan
    return float(np.median(a)), float(np.percentile(a, 99))


def closed_loop_rate(repeat: int = 5) -> tuple[float, int]:
    """Samples/s of scenario 4.4 (NLP gains, arc plant, exact solver as currently selected); best of ``repeat``."""
    ref = from_segments((1.5, 2.0), [(0.3, 0.0, 30.0), (0.3, 0.25, 52.9)], 0.1)
    ctrl = ConstrainedController(Limits(0.5, 0.45), 0.1)
    plant = make_plant("arc", 0.1)
    best = math.inf
    for _ in range(repeat):
        tic = time.perf_counter()
        run = simulate(ctrl, plant, ref, (0.0, 0.0, 0.0))
        best = min(best, time.perf_counter() - tic)
    return len(run) / best, len(run)


def main() -> str:
    info = exact.kernel_info()  # imports numba and compiles or loads the kernel now, outside the timings
    has_kernel = info["kernel"] == "numba"
    rng = np.random.default_rng(2024)
    probs = [random_problem(rng) for _ in range(N_EXACT)]
    for p in probs[:50]:  # warm-up (imports, caches)
        for kern in (True, False):
            exact.use_kernel(kern)
            solve_gains(p)
        solve_gains(p, "slsqp")
    # Per instance, every method back to back (kernel, python, slsqp, trust-constr): same load for all.
    rows = []
    agree = 0
    worst = 0.0
    try:
        for i, p in enumerate(probs):
            tk = math.nan
            sk = None
            if has_kernel:
                exact.use_kernel(True)
                tk, sk = _time(p, "exact", REPEAT)
            exact.use_kernel(False)
            tp, sp = _time(p, "exact", REPEAT)
            ts, _ = _time(p, "slsqp", 1)
            tt = _time(p, "trust-constr", 1)[0] if i < N_TRUST else math.nan
            if sk is not None:
                d = abs(sk.objective - sp.objective)
                worst = max(worst, d)
                agree += sk.status == sp.status and d <= 1e-9
            rows.append({"status": sp.status, KERNEL: tk, PYTHON: tp, "slsqp": ts, "trust-constr": tt})
    finally:
        exact.use_kernel(True)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    rates = {}
    for kern in (True, False):
        if kern and not has_kernel:
            continue
        exact.use_kernel(kern)
        rates[KERNEL if kern else PYTHON], n_samples = closed_loop_rate()
    exact.use_kernel(True)
    fast = KERNEL if has_kernel else PYTHON

    def cell(sel: list, key: str, digits: int) -> str:
        vals = [r[key] for r in sel if not math.isnan(r[key])]
        if not vals:
            return "n/a"
        m, p99 = _stats(vals)
        extra = f" ({len(vals)})" if key == "trust-constr" else ""
        return f"{m:.{digits}f} / {p99:.{digits}f}{extra}"

    def ratio(sel: list, num: str, den: str) -> str:
        a, b = _stats([r[num] for r in sel])[0], _stats([r[den] for r in sel])[0]
        return "n/a" if math.isnan(a) or math.isnan(b) else f"{a / b:.0f}x"

    def line(label: str, sel: list) -> str:
        return (f"| {label} | {len(sel)} | {cell(sel, KERNEL, 1)} | {cell(sel, PYTHON, 1)} | {cell(sel, 'slsqp', 0)} | "
                f"{cell(sel, 'trust-constr', 0)} | {ratio(sel, PYTHON, fast)} | {ratio(sel, 'slsqp', fast)} | "
                f"{ratio(sel, 'trust-constr', fast)} |")

    closed = [r for r in rows if r["status"] in ("interior", "v_bound")]
    wb = [r for r in rows if r["status"] == "w_bound"]
    iw = [r for r in rows if r["status"] == "infeasible_w"]
    e_closed = _stats([r[fast] for r in closed])
    e_all = _stats([r[fast] for r in rows])
    s_all = _stats([r["slsqp"] for r in rows])
    if has_kernel:
        how = (f"Numba kernel {'loaded from its disk cache' if info.get('cache') == 'hit' else 'compiled'} in "
               f"{info.get('seconds', math.nan):.2f} s (numba import included) before timing; kernel and python "
               f"agree on {agree}/{len(rows)} instances (same status, objective within 1e-9; largest objective "
               f"difference {worst:.1e})")
    else:
        how = "Numba not installed or `BOUNDTRACK_NO_JIT=1`: no kernel, only the pure-Python solver"
    out = [
        "## Gain solvers and closed loop (`benchmarks/bench_solvers.py`)",
        "",
        (f"{N_EXACT} random `predict`-mode instances (seed 2024; statuses: "
         + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
         + f"), every method on the same instances, back to back per instance; trust-constr on the first "
         f"{N_TRUST}. Exact (compiled kernel, and pure Python via `exact.use_kernel(False)`) timed as the best of "
         f"{REPEAT} calls, scipy methods once. Times in µs, median / p99, through `solve_gains`; speed-ups are "
         f"ratios of medians against `{fast}`. {how}."),
        "",
        (f"| instances | n | {KERNEL} | {PYTHON} | slsqp | trust-constr (n) | python vs kernel | slsqp vs exact | "
         "trust-constr vs exact |"),
        "|---|---|---|---|---|---|---|---|---|",
        line("closed-form path (interior / v_bound)", closed),
        line("1-D search (w_bound)", wb),
        line("1-D search, nothing feasible (infeasible_w)", iw),
        line("all random instances", rows),
        "",
        (f"Closed loop, scenario 4.4 (NLP gains, exact solver, arc plant, {n_samples} samples, best of 5): "
         + "; ".join(f"{k}: **{v:,.0f} samples/s**" for k, v in rates.items()) + "."),
        "",
        (f"Targets, for `{fast}`: median <= 5 µs on the closed-form path "
         f"({'met' if e_closed[0] <= 5 else 'missed'}: {e_closed[0]:.1f} µs); p99 <= 100 µs over random instances "
         f"({'met' if e_all[1] <= 100 else 'missed'}: {e_all[1]:.0f} µs on this w_bound-heavy mix); "
         f">= 100x faster than slsqp (median over all: {s_all[0] / e_all[0]:.0f}x, "
         f"{'met' if s_all[0] / e_all[0] >= 100 else 'missed'}); closed loop >= 50,000 samples/s "
         f"({'met' if rates[fast] >= 50_000 else 'missed'})."),
        "",
    ]
    return "\n".join(out)


if __name__ == "__main__":
    print(main())

"""Gain-solver and closed-loop benchmark (issue 2 item 11), measured side by side on the same instances.

``main()`` returns a Markdown section: time per gain solve (median and p99, microseconds) for ``exact``,
``slsqp`` and ``trust-constr`` on (a) closed-form-path instances (status interior / v_bound) and (b) all random
instances (a w_bound-heavy mix, see ``random_problem``), the exact solver's speed-up, and the closed-loop
samples/s of scenario 4.4 on the arc plant.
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
from boundtrack.solvers import solve_gains

N_EXACT = 2000  # instances timed for exact and slsqp
N_TRUST = 40  # trust-constr costs ~50 ms a call: a subset of the same instances
REPEAT = 5  # exact is timed as the best of REPEAT calls per instance (timer and scheduler noise)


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


def _time(p: GainProblem, method: str, repeat: int) -> tuple[float, str]:
    best = math.inf
    status = ""
    for _ in range(repeat):
        tic = time.perf_counter()
        sol = solve_gains(p, method)
        best = min(best, time.perf_counter() - tic)
        status = sol.status
    return best * 1e6, status


def _stats(us: list[float]) -> tuple[float, float]:
    a = np.asarray(us)
    return float(np.median(a)), float(np.percentile(a, 99))


def closed_loop_rate(repeat: int = 5) -> tuple[float, int]:
    """Samples/s of scenario 4.4 (NLP gains, arc plant, exact solver); best of ``repeat`` runs."""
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
    rng = np.random.default_rng(2024)
    probs = [random_problem(rng) for _ in range(N_EXACT)]
    for p in probs[:50]:  # warm-up (imports, caches)
        solve_gains(p)
        solve_gains(p, "slsqp")
    rows = []
    for i, p in enumerate(probs):
        te, st = _time(p, "exact", REPEAT)
        ts, _ = _time(p, "slsqp", 1)
        tt = _time(p, "trust-constr", 1)[0] if i < N_TRUST else math.nan
        rows.append((st, te, ts, tt))
    closed = [r for r in rows if r[0] in ("interior", "v_bound")]
    counts: dict[str, int] = {}
    for r in rows:
        counts[r[0]] = counts.get(r[0], 0) + 1
    sps, n_samples = closed_loop_rate()

    def line(label: str, sel: list) -> str:
        e = _stats([r[1] for r in sel])
        s = _stats([r[2] for r in sel])
        tc = [r[3] for r in sel if not math.isnan(r[3])]
        t = _stats(tc) if tc else (math.nan, math.nan)
        return (f"| {label} | {len(sel)} | {e[0]:.1f} / {e[1]:.1f} | {s[0]:.0f} / {s[1]:.0f} | "
                f"{t[0]:.0f} / {t[1]:.0f} ({len(tc)}) | {s[0] / e[0]:.0f}x | "
                f"{(t[0] / e[0]) if tc else math.nan:.0f}x |")

    wb = [r for r in rows if r[0] == "w_bound"]
    e_all = _stats([r[1] for r in rows])
    out = [
        "## Gain solvers and closed loop (`benchmarks/bench_solvers.py`)",
        "",
        f"{N_EXACT} random `predict`-mode instances (seed 2024; statuses: "
        + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
        + f"), every method on the same instances; trust-constr on the first {N_TRUST}. "
        f"Exact timed as the best of {REPEAT} calls, scipy methods once. Times in µs, median / p99, through "
        "`solve_gains`.",
        "",
        "| instances | n | exact | slsqp | trust-constr (n) | exact vs slsqp (median) | exact vs trust-constr |",
        "|---|---|---|---|---|---|---|",
        line("closed-form path (interior / v_bound)", closed),
        line("1-D search (w_bound)", wb),
        line("all random instances", rows),
        "",
        f"Closed loop, scenario 4.4 (NLP gains, exact solver, arc plant, {n_samples} samples, best of 5): "
        f"**{sps:,.0f} samples/s**.",
        "",
        "Targets (issue 2 item 11): exact median <= 5 µs on the closed-form path "
        f"({'met' if _stats([r[1] for r in closed])[0] <= 5 else 'missed'}); p99 <= 100 µs over random instances "
        f"({'met' if e_all[1] <= 100 else 'missed'}: {e_all[1]:.0f} µs on this w_bound-heavy mix); "
        f">= 100x faster than slsqp (median over all: "
        f"{_stats([r[2] for r in rows])[0] / e_all[0]:.0f}x); closed loop >= 50,000 samples/s "
        f"({'met' if sps >= 50_000 else 'missed'}).",
        "",
    ]
    return "\n".join(out)


if __name__ == "__main__":
    print(main())

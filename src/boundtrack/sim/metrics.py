"""Metrics of a run: Table I cost, errors, convergence and its physical lower bound, statuses."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from boundtrack.control.base import Status
from boundtrack.core.limits import violating_samples, violations
from boundtrack.core.params import PathLimits
from boundtrack.sim.loop import RunResult


def table1_cost(v: np.ndarray, w: np.ndarray) -> float:
    """Table I: ``C = sum_n 0.5 V(n)^2 + sum_n 0.5 W(n)^2`` (a per-sample sum: it doubles when T0 halves)."""
    return float(0.5 * np.sum(np.square(v)) + 0.5 * np.sum(np.square(w)))


def convergence_time(t: np.ndarray, error: np.ndarray, threshold: float) -> float | None:
    """First time (s, from the run's start) after which ``error`` stays below ``threshold`` m; None if never."""
    above = np.flatnonzero(error >= threshold)
    if above.size == 0:
        return 0.0
    k = int(above[-1]) + 1
    return None if k >= t.size else float(t[k] - t[0])


def reach_bound(t: np.ndarray, ref_xy: np.ndarray, start_xy: tuple[float, float], v_max: float) -> float | None:
    """Earliest time (s) at which a robot at ``v_max`` from ``start_xy`` could be on the moving reference.

    ``min t : |pd(t) - p(0)| <= v_max t``, heading ignored, on the sample grid.
    """
    tt = t - t[0]
    dist = np.hypot(ref_xy[:, 0] - start_xy[0], ref_xy[:, 1] - start_xy[1])
    ok = np.flatnonzero(dist <= v_max * tt + 1e-12)
    return None if ok.size == 0 else float(tt[ok[0]])


def summarize(
    run: RunResult, *, v_max: float | None = None, w_max: float | None = None, threshold: float = 0.05,
    steady_after: float | None = None,
) -> dict[str, Any]:
    """The run's summary (docs/outputs.md, ``summary.json``) as a JSON-ready dict.

    ``v_max``, ``w_max`` (m/s, rad/s) default to the run's own ``limits``; with neither, ValueError. When the
    run's limits are a :class:`~boundtrack.core.params.PathLimits`, its robot limits (a_max, alpha_max,
    wheel_speed_max) are checked too: ``violations`` counts the samples whose *sent* command ``v, w`` breaks
    any enabled limit, ``limit_violations`` gives each limit's count and largest excess
    (:func:`boundtrack.core.limits.violations`; the robot starts at rest).
    ``threshold`` (m) defines convergence; ``steady_after`` (s) starts the window of the error after
    convergence (default: the convergence time itself, or half the run when it never converges).
    """
    if v_max is None or w_max is None:
        if run.limits is None:
            raise ValueError("limits: the run carries none; give v_max and w_max")
        v_max = run.limits.v_max if v_max is None else v_max
        w_max = run.limits.w_max if w_max is None else w_max
    robot = run.limits if isinstance(run.limits, PathLimits) else None
    checked = PathLimits(v_max, w_max) if robot is None else PathLimits(
        v_max, w_max, robot.a_max, robot.alpha_max, robot.wheel_speed_max, robot.track_width)
    t = run["t"]
    err = run["error"]
    t0 = run.sample_time
    tc = convergence_time(t, err, threshold)
    start = (float(run["x"][0]), float(run["y"][0]))
    bound = reach_bound(t, np.column_stack((run["x_ref"], run["y_ref"])), start, v_max)
    if steady_after is None:
        steady_after = tc if tc is not None else 0.5 * float(t[-1] - t[0])
    steady = (t - t[0]) >= steady_after
    if not steady.any():
        steady = np.zeros_like(steady)
        steady[-1] = True
    codes, names = run.status_table()
    counts = dict(zip(names, np.bincount(codes, minlength=len(names)).tolist(), strict=True))
    v, w = run["v"], run["w"]
    ex = run["x_ref"] - run["x"]
    ey = run["y_ref"] - run["y"]
    solve = run["solve_time_us"]
    return {
        "samples": len(run),
        "sample_time": t0,
        "duration": float(t[-1] - t[0]),
        "cost": table1_cost(v, w),
        "cost_v": table1_cost(v, np.zeros_like(w)),
        "cost_w": table1_cost(np.zeros_like(v), w),
        "cost_law": table1_cost(run["v_cmd"], run["w_cmd"]),
        "cost_applied": table1_cost(run["v_applied"], run["w_applied"]),
        "max_abs_v": float(np.max(np.abs(v))),
        "max_abs_w": float(np.max(np.abs(w))),
        "max_abs_v_cmd": float(np.max(np.abs(run["v_cmd"]))),
        "max_abs_w_cmd": float(np.max(np.abs(run["w_cmd"]))),
        "max_abs_v_applied": float(np.max(np.abs(run["v_applied"]))),
        "max_abs_w_applied": float(np.max(np.abs(run["w_applied"]))),
        "violations": int(np.sum(violating_samples(v, w, checked, t0))),
        "limit_violations": violations(v, w, checked, t0),
        "iae": float(np.sum(err) * t0),
        "max_error": float(np.max(err)),
        "max_abs_error_x": float(np.max(np.abs(ex))),
        "max_abs_error_y": float(np.max(np.abs(ey))),
        "convergence_threshold": threshold,
        "convergence_time": tc,
        "reach_bound": bound,
        "convergence_ratio": None if (tc is None or not bound) else tc / bound,
        "steady_after": steady_after,
        "error_after_convergence_max": float(np.max(err[steady])),
        "error_after_convergence_mean": float(np.mean(err[steady])),
        "status_counts": {s: int(counts.get(s, 0)) for s in Status.ALL if counts.get(s, 0)},
        "solve_time_us_median": float(np.median(solve)),
        "solve_time_us_p99": float(np.percentile(solve, 99)),
        "solve_time_us_max": float(np.max(solve)),
    }


def first_time_at_bound(run: RunResult, v_max: float, rel: float = 1e-6) -> float:
    """How long (s) V stays at ``v_max`` from the start (Section 4.4: ~8.7 s)."""
    at = np.abs(run["v"] - v_max) <= rel * v_max
    if not at[0]:
        return 0.0
    k = int(np.argmin(at)) if not at.all() else at.size
    return k * run.sample_time if math.isfinite(run.sample_time) else 0.0

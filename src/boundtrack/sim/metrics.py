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


#: |W| below this (rad/s) has no sign for the heading-oscillation count (a robot driving straight).
W_SIGN_DEADBAND = 1e-3


def cross_track(x: np.ndarray, y: np.ndarray, path_xy: np.ndarray, chunk: int = 256) -> np.ndarray:
    """Distance (m) of each point ``(x[i], y[i])`` (shape (N,)) to the polyline ``path_xy`` (M, 2): the lateral
    (cross-track) error, whatever the timing. Computed in chunks of ``chunk`` points (N x M segments)."""
    a = path_xy[:-1]
    d = np.diff(path_xy, axis=0)
    if d.shape[0] == 0:
        return np.hypot(x - path_xy[0, 0], y - path_xy[0, 1])
    dd = np.einsum("ij,ij->i", d, d)
    dd = np.where(dd > 0.0, dd, 1.0)
    out = np.empty(x.shape[0])
    for i in range(0, x.shape[0], chunk):
        px, py = x[i:i + chunk, None], y[i:i + chunk, None]
        t = np.clip(((px - a[:, 0]) * d[:, 0] + (py - a[:, 1]) * d[:, 1]) / dd, 0.0, 1.0)
        out[i:i + chunk] = np.hypot(px - a[:, 0] - t * d[:, 0], py - a[:, 1] - t * d[:, 1]).min(axis=1)
    return out


def sign_changes(w: np.ndarray, deadband: float = W_SIGN_DEADBAND) -> int:
    """How many times ``w`` changes sign, values within ``deadband`` of 0 skipped."""
    sg = np.sign(w[np.abs(w) > deadband])
    return int(np.count_nonzero(sg[1:] != sg[:-1])) if sg.size > 1 else 0


def path_following(t: np.ndarray, x: np.ndarray, y: np.ndarray, v: np.ndarray, w: np.ndarray,
                   path_xy: np.ndarray, sample_time: float, threshold: float) -> dict[str, Any]:
    """The path-following figures of a run, as published comparisons of path followers report them.

    From the logged arrays (shape (N,): time s, robot position m, sent commands m/s and rad/s) and the
    reference's path ``path_xy`` (M, 2) m:

    * ``lateral_rmse`` (m): RMS of the cross-track error (:func:`cross_track`: distance to the path, not to
      the timed point);
    * ``w_sign_changes_per_min``: heading oscillation, sign changes of W (:func:`sign_changes`) per minute;
    * ``control_effort`` (m^2/s^3 + rad^2/s^3): ``sum_n (dV_n^2 + dW_n^2) / T0``, the integral of the squared
      accelerations (``dV_0`` from rest);
    * ``max_jerk`` (m/s^3): the largest ``|V(n) - 2 V(n-1) + V(n-2)| / T0^2`` (from rest);
    * ``time_to_end`` (s): the first time in the run's second half at which the robot is within ``threshold``
      m of the path's last point; None if it never is.
    """
    lat = cross_track(x, y, path_xy)
    minutes = (float(t[-1] - t[0]) + sample_time) / 60.0
    vv = np.concatenate(([0.0, 0.0], v))
    ww = np.concatenate(([0.0], w))
    dv, dw = np.diff(vv[1:]), np.diff(ww)
    jerk = np.abs(vv[2:] - 2.0 * vv[1:-1] + vv[:-2]) / sample_time ** 2
    near = np.hypot(x - path_xy[-1, 0], y - path_xy[-1, 1]) <= threshold
    near[: x.size // 2] = False
    hit = np.flatnonzero(near)
    return {
        "lateral_rmse": float(np.sqrt(np.mean(lat ** 2))),
        "w_sign_changes_per_min": sign_changes(w) / minutes,
        "control_effort": float(np.sum(dv ** 2 + dw ** 2) / sample_time),
        "max_jerk": float(np.max(jerk)),
        "time_to_end": None if hit.size == 0 else float(t[hit[0]] - t[0]),
    }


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
        **path_following(t, run["x"], run["y"], v, w, np.column_stack((run["x_ref"], run["y_ref"])), t0, threshold),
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

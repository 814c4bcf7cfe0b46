"""Metrics of a run: Table I cost, errors, convergence and its physical lower bound, statuses.

The metrics of the logged arrays are written once, in :func:`_fill` (plain Python on floats and arrays, which
numba compiles): :func:`summarize` runs it on a :class:`~boundtrack.sim.loop.RunResult`, and the batched
engine (:mod:`boundtrack.sim.batch`) on each robot's log inside its kernel; :func:`summary_dict` turns its
values into the summary both report. Sums are numpy's pairwise summation (:func:`_pairwise`), so the values are
those of the numpy expressions they replace, bit for bit.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from boundtrack.core.limits import LIMIT_UNITS
from boundtrack.core.params import FEASIBILITY_RTOL, ROBOT_LIMITS, Limits
from boundtrack.core.status import Status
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


def cross_track(x: np.ndarray, y: np.ndarray, path_xy: np.ndarray) -> np.ndarray:
    """Distance (m) of each point ``(x[i], y[i])`` (shape (N,)) to the polyline ``path_xy`` (M, 2): the lateral
    (cross-track) error, whatever the timing.

    Exact, without the N x M distances: a segment of half-length h whose midpoint is r from the point is at least
    r - h from it, so only the segments whose midpoint lies within (distance to the segment of the nearest
    midpoint) + (largest h) can be nearer; a k-d tree of the midpoints finds them. Each candidate's distance is
    the projection clipped to the segment, the minimum over candidates the result.
    """
    from scipy.spatial import cKDTree

    a = np.ascontiguousarray(path_xy[:-1], dtype=np.float64)
    d = np.diff(path_xy, axis=0)
    if d.shape[0] == 0:
        return np.hypot(x - path_xy[0, 0], y - path_xy[0, 1])
    dd = np.einsum("ij,ij->i", d, d)
    dd = np.where(dd > 0.0, dd, 1.0)
    half = 0.5 * np.hypot(d[:, 0], d[:, 1])
    pts = np.column_stack((x, y))

    def dist(i: np.ndarray, j: np.ndarray) -> np.ndarray:  # point i to segment j
        px, py, ax, ay, dx, dy = pts[i, 0], pts[i, 1], a[j, 0], a[j, 1], d[j, 0], d[j, 1]
        t = np.clip(((px - ax) * dx + (py - ay) * dy) / dd[j], 0.0, 1.0)
        return np.hypot(px - ax - t * dx, py - ay - t * dy)

    tree = cKDTree(a + 0.5 * d)
    n = pts.shape[0]
    _, nearest = tree.query(pts)
    bound = dist(np.arange(n), nearest)
    radius = (bound + float(half.max())) * (1.0 + 1e-12) + 1e-12  # round-off: never miss a candidate
    found = tree.query_ball_point(pts, radius, return_sorted=False)
    counts = np.fromiter((len(c) for c in found), dtype=np.intp, count=n)
    owner = np.repeat(np.arange(n), counts)
    seg = np.fromiter((j for c in found for j in c), dtype=np.intp, count=int(counts.sum()))
    out = np.full(n, np.inf)
    np.minimum.at(out, owner, dist(owner, seg))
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


#: The keys of :func:`path_following`, in its order (columns of sweeps and comparisons).
PATH_FOLLOWING: tuple[str, ...] = ("lateral_rmse", "w_sign_changes_per_min", "control_effort", "max_jerk",
                                   "time_to_end")


#: The limits a run is judged against (``LIMIT_UNITS`` order); ``limits`` arrays hold them and the track width.
LIMITS: tuple[str, ...] = tuple(LIMIT_UNITS)
#: What :func:`_fill` computes from a run's logged arrays, in its output's order (then one count per status
#: code). ``convergence_time`` is NaN where the run never converges; ``<limit>_count`` and ``<limit>_excess``
#: (0 when the limit is off) are :func:`boundtrack.core.limits.violations`' ``count`` and ``max_excess``.
METRICS: tuple[str, ...] = (
    "samples", "duration", "cost", "cost_v", "cost_w", "cost_law", "cost_applied", "max_abs_v", "max_abs_w",
    "max_abs_v_cmd", "max_abs_w_cmd", "max_abs_v_applied", "max_abs_w_applied", "violations", "iae", "max_error",
    "max_abs_error_x", "max_abs_error_y", "convergence_time", "steady_after", "error_after_convergence_max",
    "error_after_convergence_mean", *(f"{lim}_{what}" for lim in LIMITS for what in ("count", "excess")),
)
_N_METRICS = len(METRICS)
_M_LIMIT = METRICS.index("v_max_count")
_PW_BLOCK = 128  # numpy's PW_BLOCKSIZE


def _leaf(a, lo, n):
    """numpy's pairwise_sum for ``n <= 128`` values ``a[lo:lo+n]``: eight running sums, then a tree."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


def _pairwise(a, lo, n):
    """``np.sum(a[lo:lo+n])`` bit for bit: numpy's pairwise summation (halves cut at multiples of 8 down to
    blocks of 128), as an explicit post-order walk of its tree."""
    if n <= _PW_BLOCK:
        return _leaf(a, lo, n)
    s_lo = np.empty(64, dtype=np.int64)
    s_n = np.empty(64, dtype=np.int64)
    s_stage = np.zeros(64, dtype=np.int64)  # 0: new, 1: left child running, 2: right child running
    s_left = np.empty(64)
    s_lo[0], s_n[0], s_stage[0] = lo, n, 0
    sp = 1
    val = 0.0
    while sp > 0:
        t = sp - 1
        m = s_n[t]
        if s_stage[t] == 0 and m > _PW_BLOCK:
            half = m // 2
            half -= half % 8
            s_stage[t] = 1
            s_lo[sp], s_n[sp], s_stage[sp] = s_lo[t], half, 0
            sp += 1
            continue
        if s_stage[t] == 0:
            val = _leaf(a, s_lo[t], m)
            sp -= 1
        # deliver val upwards: a left child's value waits for the right child, a right child's completes
        while sp > 0:
            p = sp - 1
            if s_stage[p] == 1:
                half = s_n[p] // 2
                half -= half % 8
                s_left[p] = val
                s_stage[p] = 2
                s_lo[sp], s_n[sp], s_stage[sp] = s_lo[p] + half, s_n[p] - half, 0
                sp += 1
                break
            val = s_left[p] + val
            sp -= 1
    return val


def _sum_sq(a, n, tmp):
    """``np.sum(np.square(a[:n]))``."""
    for k in range(n):
        tmp[k] = a[k] * a[k]
    return _pairwise(tmp, 0, n)


def _max_abs(a, lo, n):
    """``np.max(np.abs(a[lo:n]))``."""
    m = abs(a[lo])
    for k in range(lo + 1, n):
        v = abs(a[k])
        if v > m:
            m = v
    return m


def _demand(j, k, v, w, limits, sample_time):
    """What sample ``k`` of the command ``v, w`` asks of limit ``j`` of :data:`LIMITS`
    (:func:`boundtrack.core.limits.demands`; the robot starts at rest)."""
    if j == 0:
        return abs(v[k])
    if j == 1:
        return abs(w[k])
    if j == 2:
        return abs(v[k] - (v[k - 1] if k > 0 else 0.0)) / sample_time
    if j == 3:
        return abs(w[k] - (w[k - 1] if k > 0 else 0.0)) / sample_time
    return abs(v[k]) + (0.5 * limits[5]) * abs(w[k])


def _fill(n, t, x, y, x_ref, y_ref, v, w, v_cmd, w_cmd, v_app, w_app, err, codes, limits, sample_time, threshold,
          steady_after, tmp, out):
    """The metrics of one run's first ``n`` logged samples into ``out`` (:data:`METRICS`, then one count per
    status code).

    Arrays of shape (>= n,): time ``t`` (s), pose ``x, y`` and reference ``x_ref, y_ref`` (m), the sent command
    ``v, w``, the law's ``v_cmd, w_cmd``, the applied ``v_app, w_app`` (m/s, rad/s), the error ``err`` (m), the
    status ``codes``; ``limits`` (6,): :data:`LIMITS` then the track width (``inf`` when a limit is off);
    ``sample_time`` T0 (s); ``threshold`` (m) of convergence; ``steady_after`` (s; NaN: the convergence time, or
    half the run); ``tmp``: n floats of work space. The definitions are :func:`summarize`'s.
    """
    for j in range(out.shape[0]):
        out[j] = 0.0
    sv, sw = _sum_sq(v, n, tmp), _sum_sq(w, n, tmp)
    out[0] = n
    out[1] = t[n - 1] - t[0]
    out[2] = 0.5 * sv + 0.5 * sw
    out[3] = 0.5 * sv + 0.5 * 0.0
    out[4] = 0.5 * 0.0 + 0.5 * sw
    out[5] = 0.5 * _sum_sq(v_cmd, n, tmp) + 0.5 * _sum_sq(w_cmd, n, tmp)
    out[6] = 0.5 * _sum_sq(v_app, n, tmp) + 0.5 * _sum_sq(w_app, n, tmp)
    out[7], out[8] = _max_abs(v, 0, n), _max_abs(w, 0, n)
    out[9], out[10] = _max_abs(v_cmd, 0, n), _max_abs(w_cmd, 0, n)
    out[11], out[12] = _max_abs(v_app, 0, n), _max_abs(w_app, 0, n)
    # Violations: a sample counts once, whichever enabled limit it breaks by more than FEASIBILITY_RTOL.
    viol = 0
    for k in range(n):
        bad = False
        for j in range(5):
            bound = limits[j]
            if bound < math.inf:
                over = _demand(j, k, v, w, limits, sample_time) - bound
                if over > bound * FEASIBILITY_RTOL:
                    bad = True
                    c = _M_LIMIT + 2 * j
                    if out[c] == 0.0 or over > out[c + 1]:
                        out[c + 1] = over
                    out[c] += 1.0
        if bad:
            viol += 1
    out[13] = viol
    out[14] = _pairwise(err, 0, n) * sample_time
    out[15] = _max_abs(err, 0, n)
    mx, my = 0.0, 0.0
    for k in range(n):
        mx = max(mx, abs(x_ref[k] - x[k]))
        my = max(my, abs(y_ref[k] - y[k]))
    out[16], out[17] = mx, my
    # Convergence: from the first sample after the last one at or above the threshold; NaN: never.
    last = -1
    for k in range(n):
        if err[k] >= threshold:
            last = k
    if last < 0:
        tc = 0.0
    elif last + 1 >= n:
        tc = math.nan
    else:
        tc = t[last + 1] - t[0]
    out[18] = tc
    steady = steady_after
    if math.isnan(steady):
        steady = tc if not math.isnan(tc) else 0.5 * out[1]
    out[19] = steady
    # The steady window: the samples with t - t[0] >= steady_after, else the last one alone.
    m = 0
    e_max = 0.0
    for k in range(n):
        if t[k] - t[0] >= steady:
            e = err[k]
            if m == 0 or e > e_max:
                e_max = e
            tmp[m] = e
            m += 1
    if m == 0:
        e_max = err[n - 1]
        tmp[0] = e_max
        m = 1
    out[20] = e_max
    out[21] = _pairwise(tmp, 0, m) / m
    for k in range(n):
        out[_N_METRICS + codes[k]] += 1.0


@functools.cache
def _register_helpers() -> None:
    """Let numba compile the helpers into :func:`_fill` (once per process; they stay plain functions)."""
    from numba.extending import register_jitable

    for fn in (_leaf, _pairwise, _sum_sq, _max_abs, _demand, _fill):
        register_jitable(fn)


def jitable() -> Callable[..., None]:
    """:func:`_fill` (the metrics' one source) registered with ``numba.extending.register_jitable`` together
    with its helpers, for numba code that computes a run's metrics (:mod:`boundtrack.sim.batch`).
    ImportError without numba."""
    _register_helpers()
    return _fill


@functools.cache
def _compiled_fill() -> Any:
    """:func:`_fill` compiled by numba (once per machine, then from its disk cache), or :func:`_fill` itself
    (interpreted: the same values, slower) with a one-time ``RuntimeWarning`` if numba cannot compile it."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import numba

            _register_helpers()
            # Any-layout arrays: a run's columns are strided views into its log, passed without copies.
            f8, i8 = numba.types.float64, numba.types.int64
            col = numba.types.Array(f8, 1, "A")
            sig = numba.types.void(i8, *(col,) * 12, numba.types.Array(i8, 1, "A"), col, f8, f8, f8, col, col)
            try:
                fill = numba.njit(sig, cache=True, error_model="numpy")(_fill)
            except RuntimeError as exc:  # no writable cache location: compile for this process only
                if "cannot cache" not in str(exc):
                    raise
                fill = numba.njit(sig, error_model="numpy")(_fill)
            if not isinstance(fill, numba.core.dispatcher.Dispatcher):  # NUMBA_DISABLE_JIT=1
                return _fill
            return fill
    except Exception as exc:  # ImportError, a numba typing or lowering error
        warnings.warn(f"boundtrack: numba could not compile the metrics ({type(exc).__name__}: {exc}); they run "
                      "interpreted (same values, slower).", RuntimeWarning, stacklevel=3)
        return _fill


def entry_point() -> Callable[..., None]:
    """The Python function numba compiles for :func:`summarize` (``_fill``; numba's disk cache is keyed by it)."""
    return _fill


def warmup() -> None:
    """Compile the metrics now (or load them from numba's disk cache) rather than at the first summary."""
    _compiled_fill()


def limit_array(limits: Limits) -> np.ndarray:
    """``limits`` as :func:`_fill` takes them: (6,) floats, :data:`LIMITS` then the track width (``inf``: off)."""
    opt = (limits.a_max, limits.alpha_max, limits.wheel_speed_max, limits.track_width)
    return np.array([limits.v_max, limits.w_max, *(math.inf if x is None else x for x in opt)], dtype=float)


def _column(run: RunResult, name: str) -> np.ndarray:
    """A float64 column of ``run`` as it is (a view), converted only if it is another dtype."""
    return np.asarray(run[name], dtype=float)


def run_metrics(run: RunResult, limits: Limits, *, threshold: float = 0.05,
                steady_after: float | None = None) -> tuple[np.ndarray, tuple[str, ...]]:
    """The values of :data:`METRICS` of ``run`` against ``limits`` and its status counts (``(values, names)``:
    ``values[len(METRICS) + c]`` counts status ``names[c]``). See :func:`summarize` for the arguments."""
    codes, names = run.status_table()
    n = len(run)
    out = np.empty(len(METRICS) + len(names))
    _compiled_fill()(n, *(_column(run, c) for c in ("t", "x", "y", "x_ref", "y_ref", "v", "w", "v_cmd", "w_cmd",
                                                     "v_applied", "w_applied", "error")),
                     np.ascontiguousarray(codes, dtype=np.int64), limit_array(limits), float(run.sample_time),
                     float(threshold), math.nan if steady_after is None else float(steady_after), np.empty(n), out)
    return out, names


def summary_dict(values: np.ndarray, names: Sequence[str], *, sample_time: float, threshold: float,
                 limits: Limits, reach: float | None, solve_us: tuple[float, float, float],
                 steady_after: float | None = None, path: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON-ready summary from :func:`_fill`'s ``values`` (status counts by ``names``), the reach
    bound, the path-following figures ``path`` (:func:`path_following`; None: left out) and the solve times
    ``(median, p99, max)`` (microseconds); ``steady_after`` as the caller gave it."""
    m = {k: float(values[j]) for j, k in enumerate(METRICS)}
    counts = {name: int(values[len(METRICS) + c]) for c, name in enumerate(names)}
    tc = None if math.isnan(m["convergence_time"]) else m["convergence_time"]
    arr = limit_array(limits)
    out: dict[str, Any] = {"samples": int(m["samples"]), "sample_time": sample_time}
    for k in ("duration", "cost", "cost_v", "cost_w", "cost_law", "cost_applied", "max_abs_v", "max_abs_w",
              "max_abs_v_cmd", "max_abs_w_cmd", "max_abs_v_applied", "max_abs_w_applied"):
        out[k] = m[k]
    out["violations"] = int(m["violations"])
    out["limit_violations"] = {
        lim: {"count": int(m[f"{lim}_count"]), "max_excess": m[f"{lim}_excess"], "bound": float(arr[j]),
              "unit": LIMIT_UNITS[lim]}
        for j, lim in enumerate(LIMITS) if arr[j] < math.inf}
    out.update({
        "iae": m["iae"], "max_error": m["max_error"], "max_abs_error_x": m["max_abs_error_x"],
        "max_abs_error_y": m["max_abs_error_y"], "convergence_threshold": threshold, "convergence_time": tc,
        "reach_bound": reach, "convergence_ratio": None if (tc is None or not reach) else tc / reach,
        "steady_after": m["steady_after"] if steady_after is None else steady_after,
        "error_after_convergence_max": m["error_after_convergence_max"],
        "error_after_convergence_mean": m["error_after_convergence_mean"],
        "status_counts": {s: counts[s] for s in Status.ALL if counts.get(s, 0)},
        **({} if path is None else path),
        "solve_time_us_median": solve_us[0], "solve_time_us_p99": solve_us[1], "solve_time_us_max": solve_us[2],
    })
    return out


def summarize(
    run: RunResult, *, v_max: float | None = None, w_max: float | None = None, threshold: float = 0.05,
    steady_after: float | None = None,
) -> dict[str, Any]:
    """The run's summary (docs/outputs.md, ``summary.json``) as a JSON-ready dict.

    ``v_max``, ``w_max`` (m/s, rad/s) default to the run's own ``limits``; with neither, ValueError. When the
    run's limits are a :class:`~boundtrack.core.params.Limits`, its robot limits (a_max, alpha_max,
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
    checked = Limits(v_max, w_max) if run.limits is None else Limits.from_limits(
        Limits(v_max, w_max), **{k: getattr(run.limits, k) for k in ROBOT_LIMITS})
    values, names = run_metrics(run, checked, threshold=threshold, steady_after=steady_after)
    t = run["t"]
    start = (float(run["x"][0]), float(run["y"][0]))
    bound = reach_bound(t, np.column_stack((run["x_ref"], run["y_ref"])), start, v_max)
    solve = run["solve_time_us"]
    path = path_following(t, run["x"], run["y"], run["v"], run["w"], np.column_stack((run["x_ref"], run["y_ref"])),
                          run.sample_time, threshold)
    return summary_dict(values, names, sample_time=run.sample_time, threshold=threshold, limits=checked,
                        reach=bound, steady_after=steady_after, path=path,
                        solve_us=(float(np.median(solve)), float(np.percentile(solve, 99)), float(np.max(solve))))


def first_time_at_bound(run: RunResult, v_max: float, rel: float = 1e-6) -> float:
    """How long (s) V stays at ``v_max`` from the start (Section 4.4: ~8.7 s)."""
    at = np.abs(run["v"] - v_max) <= rel * v_max
    if not at[0]:
        return 0.0
    k = int(np.argmin(at)) if not at.all() else at.size
    return k * run.sample_time if math.isfinite(run.sample_time) else 0.0

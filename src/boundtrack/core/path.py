"""Geometric paths to timed references: the path through the points, its curvature, and the time-optimal speed
profile.

A planner or a recording gives points ``(x, y)`` without time. :func:`from_path` turns them into the fastest
:class:`~boundtrack.core.reference.Reference` a differential-drive robot can follow within
:class:`~boundtrack.core.params.Limits`, within ``corner_tolerance`` of the polyline of the points, in four
steps:

1. **The path.** Noise-free points (the default) are the path: the polyline through them, whose corners are
   taken as ``corners`` says. ``"blend"`` rounds each corner by a symmetric clothoid pair (:func:`_blend`:
   curvature linear from 0 to phi / Lc and back, so W never steps) whose midpoint, its farthest point from the
   polyline, lies within the tolerance; a corner turning by more than :data:`MAX_BLEND_TURN` stops instead.
   ``"stop"`` comes to rest at every corner and turns in place (:func:`_turn_in_place`: V = 0, W within w_max,
   alpha_max and the wheels' limit), each side timed alone. Collinear points are no corners. Under
   ``"blend"``, when the spline through the points stays within the tolerance (dense points of a smooth curve),
   the faster of it and the blended polyline is kept. Noisy points, when ``smoothing`` asks for it, are replaced
   by a cubic smoothing spline ``r(u) = (x(u), y(u))`` (:func:`smooth_path`,
   :func:`scipy.interpolate.make_splprep`) with the smoothing condition ``sum_i |r(u_i) - p_i|^2 <= M sigma^2``
   (M points p_i; sigma the standard deviation of the points about the path, m; the chord-length parameters
   u_i follow the points along the path, so only the noise normal to it is left to absorb). With
   ``smoothing = "auto"`` sigma^2 is 1.5 times (``NOISE_MARGIN``) the noise variance estimated by
   :func:`estimate_noise` (the spread of the point-to-point change of each point's distance from the chord of
   its neighbours: a constant curvature cancels in it, a polyline's few corners do not move it). A spline is
   measured by arc length s; every path is resampled on a grid ``s_i``.

2. **Geometry.** On a clothoid piece ``kappa = k0 + c s`` and ``dkappa/ds = c`` (0 on a line); on a spline,
   heading ``theta(s) = atan2(y', x')``, curvature and its derivative along the path::

       kappa = (x' y'' - y' x'') / D^(3/2),   D = x'^2 + y'^2                       (derivatives in u)
       dkappa/ds = [(x' y''' - y' x''') D - 3 (x' y'' - y' x'') (x' x'' + y' y'')] / D^3

3. **Speed profile** (:func:`speed_profile`). With ``x = V^2`` and ``u = dV/dt = (1/2) dx/ds`` (forward motion,
   V >= 0), and ``W = kappa V``, ``dW/dt = kappa' V^2 + kappa dV/dt``, every limit is linear in (x, u)::

       x <= v_max^2,   x <= (w_max / |kappa|)^2,   x <= (wheel_speed_max / (1 + |kappa| b / 2))^2,
       |u| <= a_max,   |kappa' x + kappa u| <= alpha_max.

   On the grid (uniform, split where the heading turns by more than 0.01 rad per step), u is constant on each
   step ``[s_i, s_i+1]`` (``x_i+1 = x_i + 2 ds u_i``, constant acceleration between nodes); the speed limits hold
   at each node, and the angular acceleration at both ends of each step, ``kappa'_i x_i + kappa_i u_i`` and
   ``kappa'_i+1 x_i + (kappa_i+1 + 2 ds kappa'_i+1) u_i`` (collocation). The time-optimal profile is found by
   reachability analysis (TOPP-RA, Pham & Pham, IEEE T-RO 2018) solved in closed form for these few linear
   constraints: a backward pass computes the largest ``X_i`` from which the end can still be reached
   (``x_N-1 <= end_speed^2``), ``X_i = max {x <= cap_i : exists u feasible at i with 0 <= x + 2 ds u <= X_i+1}``,
   which without ``alpha_max`` is the classical ``X_i = min(cap_i, X_i+1 + 2 a_max ds)``; a forward pass from
   ``x_0 = start_speed^2`` then takes the largest feasible u at every node, ``x_i+1 = min(X_i+1, x_i + 2 ds u_max)``
   (the classical ``v_i+1^2 <= v_i^2 + 2 a ds``). The angular-acceleration limit is thereby held exactly where
   it is collocated, not by a conservative bound. Time follows from constant acceleration on each step,
   ``t_i+1 - t_i = 2 ds / (V_i + V_i+1)`` (the integral of ds / V).

4. **Sampling.** The profile is slowed uniformly by the smallest factor ``lambda >= 1`` that makes its duration a
   whole number K of sample times (V and W scale by 1/lambda, accelerations by 1/lambda^2, so every limit still
   holds), and ``s(t)`` is sampled at ``t = t_start + k T0``, k = 0..K. The sampled reference is then checked with
   :meth:`Reference.first_violation` against the very same limits; if a finite difference between samples still
   exceeds a limit (the limits hold exactly at the nodes, the check reads chords and averages between samples),
   lambda is raised by the excess (``value / bound`` for speeds, its square root for accelerations) and the path
   sampled again, so the returned reference always passes the check.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, CubicHermiteSpline, make_splprep

from boundtrack.core.params import Limits, check_finite, check_positive
from boundtrack.core.reference import Reference, from_poses, from_samples

#: Points closer than this (m) to the previous one are dropped as duplicates.
DUPLICATE_EPS = 1e-9
# Grid of the speed profile: ds is at most this fraction of the point spacing and of v_max T0, and the
# number of steps lies in [_MIN_STEPS, _MAX_STEPS].
_GRID_PER_SPACING = 0.5
_GRID_PER_SAMPLE = 0.25
_MIN_STEPS = 200
_MAX_STEPS = 200_000
_MAX_RETIMES = 20
#: Under "blend", the spline through the points is tried only when there are sides between two corners and each
#: is at most this many corner tolerances long (dense points of a smooth curve, not a few waypoints).
_DENSE_SIDES = 4.0
#: ... and every turn between sides is at most this (rad): a smooth curve, not waypoints with corners (a spline
#: through 30-degree corners 0.375 m apart left the first point 0.42 rad off the first side, within 0.1 m).
_DENSE_TURN = math.radians(20.0)
#: The smoothing condition uses NOISE_MARGIN times the estimated noise variance. FITPACK makes the residual equal
#: to s: an s below the points' true noise lets the spline follow the noise (tight curls at the ends of a noisy
#: path), an s above it pulls the curve off by about sqrt(s / (M sigma^2) - 1) sigma. The estimate spreads by
#: 10-25 % on a hundred points; 1.5 keeps clear of the first failure. Measured on Section 4.1's circle, 151
#: points with 1 cm of noise, 12 seeds: the timed reference lies 0.39-0.69 cm (RMS) from the true circle.
NOISE_MARGIN = 1.5
# Largest heading change (rad) between two nodes of the grid: tight curves get a finer grid.
_TURN_PER_STEP = 0.01
# An estimated sigma below this fraction of the spacing is round-off of noise-free points: interpolate.
_ROUND_OFF = 1e-9


@dataclass(frozen=True, eq=False)
class SmoothPath:
    """A smoothing spline of the user's points, measured by arc length.

    ``spline`` maps the spline parameter u in [0, 1] to (x, y) (shape (2,) per u); ``length`` is the arc length (m);
    ``sigma`` the point noise (m) the smoothing allowed; ``spacing`` the median spacing of the points (m).
    :meth:`u_of_s` maps arc length to u.
    """

    spline: BSpline
    length: float
    sigma: float
    spacing: float
    _u_of_s: CubicHermiteSpline
    #: The spline parameter of each (distinct) point, shape (M,): point i lies at u = data_u[i].
    data_u: np.ndarray | None = None

    def u_of_s(self, s: np.ndarray) -> np.ndarray:
        """Spline parameter at arc length ``s`` (m), shape of ``s`` (cubic Hermite on the arc-length table)."""
        return np.asarray(self._u_of_s(np.clip(s, 0.0, self.length)))

    def geometry(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(xy (n, 2) m, theta (n,) rad unwrapped, kappa (n,) 1/m, dkappa/ds (n,) 1/m^2)`` at arc lengths ``s``."""
        u = self.u_of_s(np.asarray(s, dtype=float))
        xy = np.asarray(self.spline(u)).T
        d1, d2, d3 = (np.asarray(self.spline(u, nu=k)) for k in (1, 2, 3))
        xp, yp = d1
        xpp, ypp = d2
        xppp, yppp = d3
        dd = xp * xp + yp * yp
        cross = xp * ypp - yp * xpp
        kappa = cross / dd**1.5
        dkappa = ((xp * yppp - yp * xppp) * dd - 3.0 * cross * (xp * xpp + yp * ypp)) / dd**3
        theta = np.unwrap(np.arctan2(yp, xp))
        return xy, theta, kappa, dkappa


def _clean_points(xy: np.ndarray) -> np.ndarray:
    pts = np.asarray(xy, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"xy: expected shape (M, 2), got {pts.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(pts), axis=1))
    if bad.size:
        raise ValueError(f"xy: NaN or inf at row {bad[0]}")
    keep = np.concatenate(([True], np.hypot(*np.diff(pts, axis=0).T) > DUPLICATE_EPS))
    pts = pts[keep]
    if pts.shape[0] < 2:
        raise ValueError("xy: needs at least 2 distinct points")
    return pts


def estimate_noise(xy: np.ndarray) -> float:
    """Robust standard deviation (m) of points about a smooth path: ``1.4826 MAD(d_i+1 - d_i) / sqrt(5)``.

    ``d_i`` is the signed distance of point i from the chord of points i-1 and i+1, which removes the spacing of
    the points along the path; for independent noise ``n`` of standard deviation sigma normal to the path,
    ``d_i ~= n_i - (n_i-1 + n_i+1) / 2``, so ``d_i+1 - d_i`` has variance ``(2.25 + 2.25 + 0.25 + 0.25) sigma^2``,
    while a smooth path's own share (its curvature's change over three spacings) is negligible and a constant
    curvature cancels exactly. The median absolute deviation ignores the few large values a polyline's corners
    give. Returns 0 for fewer than 4 points.
    """
    pts = np.asarray(xy, dtype=float)
    if pts.shape[0] < 4:
        return 0.0
    chord = pts[2:] - pts[:-2]
    rel = pts[1:-1] - pts[:-2]
    norm = np.maximum(np.hypot(chord[:, 0], chord[:, 1]), DUPLICATE_EPS)
    dd = np.diff((chord[:, 0] * rel[:, 1] - chord[:, 1] * rel[:, 0]) / norm)
    mad = float(np.median(np.abs(dd - np.median(dd))))
    return 1.4826 * mad / math.sqrt(5.0)


def smooth_path(xy: np.ndarray, *, smoothing: float | None = None) -> SmoothPath:
    """Fit the smoothing spline of step 1 (module docstring) to points ``xy (M, 2)`` (m).

    ``smoothing`` is sigma (m), the standard deviation of the points about the path; None estimates it
    (:func:`estimate_noise`, times ``sqrt(NOISE_MARGIN)``); 0 interpolates.
    Consecutive duplicate points are dropped. Fewer than 4 distinct points give a spline of degree M-1.
    """
    pts = _clean_points(xy)
    m = pts.shape[0]
    spacing = float(np.median(np.hypot(*np.diff(pts, axis=0).T)))
    if smoothing is None:
        sigma = math.sqrt(NOISE_MARGIN) * estimate_noise(pts)
    else:
        sigma = check_finite("smoothing", smoothing)
        if sigma < 0:
            raise ValueError(f"smoothing: must be >= 0 m, got {sigma}")
    k = min(3, m - 1)
    target = m * sigma**2 if sigma > _ROUND_OFF * spacing else 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            spline, data_u = make_splprep([pts[:, 0], pts[:, 1]], k=k, s=target)
        except RuntimeWarning:
            # FITPACK could not meet sum = s for a tiny s: interpolation (sum = 0) meets the condition sum <= s.
            spline, data_u = make_splprep([pts[:, 0], pts[:, 1]], k=k, s=0.0)
    u, arc, speed = _arc_length_table(spline, m)
    return SmoothPath(spline=spline, length=float(arc[-1]), sigma=sigma, spacing=spacing,
                      _u_of_s=CubicHermiteSpline(arc, u, 1.0 / speed), data_u=np.asarray(data_u, dtype=float))


def _arc_length_table(spline: BSpline, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(u, s(u), |r'(u)|)`` on a grid of u fine enough that s -> u is accurate by cubic Hermite interpolation.

    Starts with 16 steps per data interval (the knots lie at data points) and halves every step over which the
    heading turns by more than _TURN_PER_STEP or the speed |r'| changes by more than 5 %, so tight turns of the
    spline are resolved; each step's length is integrated by 4-point Gauss-Legendre quadrature.
    """
    u = np.linspace(0.0, 1.0, 16 * (m - 1) + 1)
    for _ in range(30):
        d1 = np.asarray(spline(u, nu=1))
        speed = np.hypot(d1[0], d1[1])
        if np.min(speed) <= 1e-9 * max(float(np.max(speed)), 1e-300):
            raise ValueError("xy: the smoothed path has a cusp (it stops and turns back); split it at the reversal")
        heading = np.unwrap(np.arctan2(d1[1], d1[0]))
        coarse = (np.abs(np.diff(heading)) > _TURN_PER_STEP) | (
            np.maximum(speed[1:], speed[:-1]) > 1.05 * np.minimum(speed[1:], speed[:-1]))
        if not np.any(coarse) or u.size > _MAX_STEPS:
            break
        u = np.sort(np.concatenate((u, 0.5 * (u[:-1] + u[1:])[coarse])))
    nodes, weights = np.polynomial.legendre.leggauss(4)
    du = np.diff(u)
    uq = 0.5 * (u[:-1] + u[1:])[:, None] + 0.5 * du[:, None] * nodes[None, :]
    dq = np.asarray(spline(uq.ravel(), nu=1))
    sq = np.hypot(dq[0], dq[1]).reshape(uq.shape)
    arc = np.concatenate(([0.0], np.cumsum(0.5 * du * (sq @ weights))))
    return u, arc, speed


@dataclass(frozen=True, eq=False)
class SpeedProfile:
    """A time-optimal speed profile on the arc-length grid ``s (N,)`` (m).

    ``v (N,)`` speed at the nodes (m/s), ``a (N-1,)`` constant acceleration on each step (m/s^2), ``t (N,)``
    time at the nodes from 0 (s). ``cap (N,)`` the speed the static limits allow at each node (m/s).
    """

    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    t: np.ndarray
    cap: np.ndarray

    @property
    def duration(self) -> float:
        """Time from the start to the end of the profile, s."""
        return float(self.t[-1])

    def arc_length_at(self, time: np.ndarray) -> np.ndarray:
        """``s(t)`` (m) at times ``time`` (s, from 0), exact for constant acceleration on each step."""
        tq = np.clip(np.asarray(time, dtype=float), 0.0, self.t[-1])
        j = np.clip(np.searchsorted(self.t, tq, side="right") - 1, 0, self.s.size - 2)
        dt = tq - self.t[j]
        s = self.s[j] + self.v[j] * dt + 0.5 * self.a[j] * dt * dt
        return np.clip(s, self.s[j], self.s[j + 1])


def _alpha_bounds(
    c: np.ndarray, d: np.ndarray, alpha: float, cap: np.ndarray
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """``|d x + c u| <= alpha`` as bounds on u: ``(cap, (hi slope, hi intercept, lo slope, lo intercept))``.

    Where ``c != 0``: ``-alpha/|c| - (d/c) x <= u <= alpha/|c| - (d/c) x``; where ``c = 0`` it bounds x alone,
    ``x <= alpha / |d|`` (folded into ``cap``) and leaves u free.
    """
    free = np.abs(c) <= 1e-12
    safe = np.where(free, 1.0, c)
    with np.errstate(over="ignore"):
        q = np.where(free, 0.0, -d / safe)
        p = np.where(free, -np.inf, -alpha / np.abs(safe))
    with np.errstate(divide="ignore", over="ignore"):
        cap = np.minimum(cap, np.where(free & (d != 0), alpha / np.abs(np.where(d != 0, d, 1.0)), np.inf))
    return cap, (q, -p, q, p)


def speed_profile(
    s: np.ndarray, kappa: np.ndarray, dkappa: np.ndarray, limits: Limits, *, start_speed: float = 0.0,
    end_speed: float = 0.0,
) -> SpeedProfile:
    """Time-optimal forward speed along a path of curvature ``kappa(s)`` (1/m), ``dkappa/ds`` (1/m^2) (step 3).

    ``s (N,)`` is a strictly increasing grid of arc lengths (m); the limits hold at its nodes, with constant
    acceleration on each step. Starts at ``start_speed`` and ends at no more than ``end_speed`` (m/s; reached when
    the limits and the path's length allow it). Raises ``ValueError`` if ``start_speed`` is above what the limits
    allow at the start (or too fast to stop within the path).
    """
    s = np.asarray(s, dtype=float)
    kappa = np.asarray(kappa, dtype=float)
    dkappa = np.asarray(dkappa, dtype=float)
    n = s.size
    if n < 2 or kappa.shape != (n,) or dkappa.shape != (n,):
        raise ValueError(f"s, kappa, dkappa: expected three arrays of the same length >= 2, got {s.shape}, "
                         f"{kappa.shape}, {dkappa.shape}")
    ds = np.diff(s)
    if not np.all(ds > 0):
        raise ValueError("s: must be strictly increasing")
    v0 = check_finite("start_speed", start_speed)
    v1 = check_finite("end_speed", end_speed)
    if v0 < 0 or v1 < 0:
        raise ValueError(f"start_speed, end_speed: must be >= 0 m/s (forward motion), got {v0}, {v1}")
    acc = math.inf if limits.a_max is None else limits.a_max
    ak = np.abs(kappa)
    step = np.append(ds, ds[-1])  # the step that leaves each node (the last node's is a stand-in, unused)
    # Static caps on x = V^2 at the nodes: speed, turn rate, wheel speeds.
    cap = np.full(n, limits.v_max**2)
    with np.errstate(divide="ignore", over="ignore"):  # a straight node: no cap (inf)
        cap = np.minimum(cap, np.where(ak > 0, (limits.w_max / ak) ** 2, np.inf))
        if limits.wheel_speed_max is not None and limits.track_width is not None:
            cap = np.minimum(cap, (limits.wheel_speed_max / (1.0 + 0.5 * limits.track_width * ak)) ** 2)
    # Bounds on u at node i, each ``slope * x + intercept``: upper ones ``hi``, lower ones ``lo``, columns
    # |u| <= a_max, and (with alpha_max) |dW/dt| <= alpha_max at both ends of step i (see _alpha_bounds).
    zero = np.zeros(n)
    hi_s, hi_i = [zero], [np.full(n, acc)]
    lo_s, lo_i = [zero, -0.5 / step], [np.full(n, -acc), zero]  # u >= -x / (2 ds): x stays >= 0
    if limits.alpha_max is not None:
        k1 = np.append(kappa[1:], 0.0)
        dk1 = np.append(dkappa[1:], 0.0)
        # Left end: kappa_i x_i, u; right end: x_i+1 = x_i + 2 ds u, so kappa'_i+1 x_i + (kappa_i+1 + 2 ds
        # kappa'_i+1) u (the last node has no step: no right end).
        for c, d in ((kappa, dkappa), (k1 + 2.0 * step * dk1, dk1)):
            cap, (hs_, hc_, ls_, lc_) = _alpha_bounds(c, d, limits.alpha_max, cap)
            hi_s.append(hs_)
            hi_i.append(hc_)
            lo_s.append(ls_)
            lo_i.append(lc_)
    hs, hc = np.column_stack(hi_s), np.column_stack(hi_i)
    ls, lc = np.column_stack(lo_s), np.column_stack(lo_i)
    # Pairs of an upper and a lower bound that cross: hi(x) >= lo(x) caps x where hi falls faster than lo.
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        fall = ls[:, None, :] - hs[:, :, None]
        root = (hc[:, :, None] - lc[:, None, :]) / fall
        root = np.where((fall > 0) & np.isfinite(root), root, np.inf)
    cap = np.maximum(np.minimum(cap, root.reshape(n, -1).min(axis=1)), 0.0)
    cap[-1] = min(cap[-1], v1 * v1)
    # The step to the next node against each lower bound: x (1 + 2 ds slope) <= X_next - 2 ds intercept (the
    # bound u >= -x / (2 ds), column 1, has 1 + 2 ds slope = 0: it never caps x).
    back_gain = np.delete(1.0 + 2.0 * step[:, None] * ls, 1, axis=1)
    back_off = np.delete(-2.0 * step[:, None] * lc, 1, axis=1)

    # Backward pass: X_i, the largest x_i from which the end is still reachable.
    big = cap.tolist()
    gain_l, off_l = back_gain.tolist(), back_off.tolist()
    for i in range(n - 2, -1, -1):
        nxt = big[i + 1]
        x = big[i]
        for g, o in zip(gain_l[i], off_l[i], strict=True):
            if g > 0.0:
                x = min(x, (nxt + o) / g)
        big[i] = max(x, 0.0)
    if v0 * v0 > big[0] * (1.0 + 1e-12):
        raise ValueError(f"start_speed: {v0} m/s is above the {math.sqrt(big[0]):.4g} m/s the limits allow at the "
                         "start of the path")

    # Forward pass: the largest feasible acceleration that keeps the end reachable.
    x_l = [0.0] * n
    x_l[0] = min(v0 * v0, big[0])
    h_l = step.tolist()
    hs_l, hc_l, ls_l, lc_l = hs.tolist(), hc.tolist(), ls.tolist(), lc.tolist()
    for i in range(n - 1):
        x, h = x_l[i], h_l[i]
        u = (big[i + 1] - x) / (2.0 * h)
        for sl, ic in zip(hs_l[i], hc_l[i], strict=True):
            u = min(u, sl * x + ic)
        lo = max(sl * x + ic for sl, ic in zip(ls_l[i], lc_l[i], strict=True))
        u = max(u, lo)  # u >= lo up to round-off whenever x_i <= X_i, which the backward pass ensures
        x_l[i + 1] = min(max(x + 2.0 * h * u, 0.0), big[i + 1])
    xs = np.array(x_l)
    v = np.sqrt(xs)
    a = np.diff(xs) / (2.0 * ds)
    vsum = v[:-1] + v[1:]
    if np.any(vsum <= 0):
        k = int(np.flatnonzero(vsum <= 0)[0])
        raise ValueError(f"path: the limits allow no motion at s = {s[k]:.4g} m")
    t = np.concatenate(([0.0], np.cumsum(2.0 * ds / vsum)))
    return SpeedProfile(s=s, v=v, a=a, t=t, cap=np.sqrt(cap))


def _grid(path: SmoothPath | BlendedPolyline, ds: float) -> np.ndarray:
    """Arc-length nodes every ``ds`` at most, split further until the heading turns by <= _TURN_PER_STEP per step."""
    steps = int(min(max(math.ceil(path.length / ds), _MIN_STEPS), _MAX_STEPS))
    s = np.linspace(0.0, path.length, steps + 1)
    for _ in range(8):
        _, theta, _, _ = path.geometry(s)
        split = np.ceil(np.abs(np.diff(theta)) / _TURN_PER_STEP).astype(int)
        if np.all(split <= 1) or s.size > _MAX_STEPS:
            break
        parts = [s[:-1]]
        for j in range(2, int(split.max()) + 1):
            sel = split >= j
            # Step i is cut into split[i] equal parts; node j-1 of them lies at s_i + (j - 1) ds_i / split[i].
            parts.append((s[:-1] + (j - 1) * np.diff(s) / np.maximum(split, 1))[sel])
        s = np.unique(np.concatenate(parts + [s[-1:]]))
    return s


# --- polylines: corners blended within a tolerance, or stopped at ------------------------------------------
# Gauss-Legendre nodes and weights on [0, 1] for the position along a clothoid (a phase of at most pi/2 per
# piece: 12 nodes integrate cos and sin of it to round-off).
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(12)
_GL_X, _GL_W = 0.5 * (_GL_NODES + 1.0), 0.5 * _GL_WEIGHTS


def _clothoid_end(phi: float) -> tuple[float, float]:
    """``(X1, Y1)``: the end of a clothoid of unit length from curvature 0 that turns by ``phi / 2`` (rad),
    ``int_0^1 (cos, sin)(phi t^2 / 2) dt``, in the frame of its start (scaled by L for length L)."""
    ph = 0.5 * phi * _GL_X**2
    return float(np.sum(_GL_W * np.cos(ph))), float(np.sum(_GL_W * np.sin(ph)))


@dataclass(frozen=True, eq=False)
class BlendedPolyline:
    """A polyline whose corners are rounded by symmetric clothoid pairs, measured by arc length.

    Pieces, in order: straight lines and clothoids (curvature linear in arc length). Piece j starts at arc length
    ``starts[j]`` (m) at ``(x0, y0)[j]`` (m) with heading ``h0[j]`` (rad) and curvature ``k0[j]`` (1/m), and has
    ``dkappa/ds = c[j]`` (1/m^2) over its ``lengths[j]`` (m). A corner turning by phi is two clothoids of length
    Lc each: the curvature ramps from 0 to phi / Lc and back, so the curvature is continuous (W has no step) and
    the blend leaves and rejoins the straights tangentially. ``spacing``: the median segment length (m).
    """

    starts: np.ndarray
    lengths: np.ndarray
    x0: np.ndarray
    y0: np.ndarray
    h0: np.ndarray
    k0: np.ndarray
    c: np.ndarray
    spacing: float

    @property
    def length(self) -> float:
        """Arc length of the whole path, m."""
        return float(self.starts[-1] + self.lengths[-1])

    @property
    def breaks(self) -> np.ndarray:
        """Arc lengths where one piece ends and the next begins (m), shape (pieces - 1,)."""
        return self.starts[1:]

    def geometry(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(xy (n, 2) m, theta (n,) rad unwrapped, kappa (n,) 1/m, dkappa/ds (n,) 1/m^2)`` at arc lengths ``s``."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        j = np.clip(np.searchsorted(self.starts, s, side="right") - 1, 0, self.starts.size - 1)
        loc = np.clip(s - self.starts[j], 0.0, self.lengths[j])
        h0, k0, c = self.h0[j], self.k0[j], self.c[j]
        tau = loc[:, None] * _GL_X[None, :]
        ph = h0[:, None] + k0[:, None] * tau + 0.5 * c[:, None] * tau * tau
        x = self.x0[j] + loc * (np.cos(ph) @ _GL_W)
        y = self.y0[j] + loc * (np.sin(ph) @ _GL_W)
        theta = h0 + k0 * loc + 0.5 * c * loc * loc
        return np.column_stack((x, y)), theta, k0 + c * loc, c.astype(float)


def _headings(pts: np.ndarray) -> np.ndarray:
    """Direction of each segment of the polyline ``pts (M, 2)``, rad, shape (M-1,) (unwrapped)."""
    d = np.diff(pts, axis=0)
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


def _turns(pts: np.ndarray) -> np.ndarray:
    """Signed turn (rad, in (-pi, pi]) at each interior vertex of ``pts``, shape (M-2,)."""
    h = _headings(pts)
    return np.asarray((np.diff(h) + np.pi) % (2 * np.pi) - np.pi)


def _blend(pts: np.ndarray, blend: np.ndarray, tolerance: float) -> BlendedPolyline:
    """The polyline ``pts (M, 2)`` with the interior vertices where ``blend (M-2,)`` is True rounded.

    Each blend is the largest symmetric clothoid pair that stays within ``tolerance`` (m) of the polyline (its
    midpoint, the farthest point, lies ``Lc Y1`` from both segments) and leaves the straights within its share
    of each neighbouring segment (half of a segment blended at both ends, all of it otherwise): the tangent
    length is ``T = Lc (X1 + Y1 tan(phi / 2))`` (:func:`_clothoid_end`).
    """
    seg = np.hypot(*np.diff(pts, axis=0).T)
    head = _headings(pts)
    turn = _turns(pts)
    ends = np.zeros(seg.size)  # blended corners at the ends of each segment
    ends[:-1] += blend
    ends[1:] += blend
    share = seg / np.maximum(ends, 1.0)
    lc = np.zeros(turn.size)
    for i in np.flatnonzero(blend):
        phi = abs(float(turn[i]))
        x1, y1 = _clothoid_end(phi)
        lc[i] = min((1.0 - 1e-3) * tolerance / y1, min(share[i], share[i + 1]) / (x1 + y1 * math.tan(0.5 * phi)))
    tan_len = np.zeros(turn.size)
    for i in np.flatnonzero(blend):
        x1, y1 = _clothoid_end(abs(float(turn[i])))
        tan_len[i] = lc[i] * (x1 + y1 * math.tan(0.5 * abs(float(turn[i]))))
    # Pieces: for segment j, the straight from (vertex j + its tangent length) to (vertex j+1 - its tangent
    # length), then the blend at vertex j+1.
    rows: list[tuple[float, float, float, float, float, float]] = []  # (length, x0, y0, h0, k0, c)
    before = np.concatenate(([0.0], tan_len))  # tangent length used at the start of each segment
    after = np.concatenate((tan_len, [0.0]))   # ... and at its end
    x, y = float(pts[0, 0]), float(pts[0, 1])
    for j in range(seg.size):
        h = float(head[j])
        x, y = float(pts[j, 0] + before[j] * math.cos(h)), float(pts[j, 1] + before[j] * math.sin(h))
        line = float(seg[j] - before[j] - after[j])
        if line > 1e-12:
            rows.append((line, x, y, h, 0.0, 0.0))
        if j < turn.size and lc[j] > 0:
            x, y = float(pts[j + 1, 0] - after[j] * math.cos(h)), float(pts[j + 1, 1] - after[j] * math.sin(h))
            phi, length = float(turn[j]), float(lc[j])
            kp, cc = phi / length, phi / length**2
            rows.append((length, x, y, h, 0.0, cc))
            # The second clothoid starts at the blend's midpoint, heading h + phi/2, at the peak curvature.
            x1, y1 = _clothoid_end(abs(phi))
            sgn = 1.0 if phi > 0 else -1.0
            mx = x + length * (x1 * math.cos(h) - sgn * y1 * math.sin(h))
            my = y + length * (x1 * math.sin(h) + sgn * y1 * math.cos(h))
            rows.append((length, mx, my, h + 0.5 * phi, kp, -cc))
    if not rows:  # every segment is taken by blends that fill it: cannot happen with share <= segment / 2
        raise ValueError("xy: the polyline has no length")
    arr = np.array(rows)
    starts = np.concatenate(([0.0], np.cumsum(arr[:-1, 0])))
    return BlendedPolyline(starts=starts, lengths=arr[:, 0], x0=arr[:, 1], y0=arr[:, 2], h0=arr[:, 3],
                           k0=arr[:, 4], c=arr[:, 5], spacing=float(np.median(seg)))


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each of ``points (N, 2)`` from the polyline ``polyline (M, 2)`` (its nearest segment)."""
    p = np.asarray(points, dtype=float)
    a = np.asarray(polyline, dtype=float)[:-1]
    d = np.diff(np.asarray(polyline, dtype=float), axis=0)
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    out = np.empty(p.shape[0])
    chunk = max(1, 2_000_000 // max(a.shape[0], 1))
    for k in range(0, p.shape[0], chunk):
        q = p[k:k + chunk, None, :] - a[None, :, :]
        t = np.clip(np.einsum("nmj,mj->nm", q, d) / dd, 0.0, 1.0)
        r = q - t[:, :, None] * d[None, :, :]
        out[k:k + chunk] = np.sqrt(np.min(np.einsum("nmj,nmj->nm", r, r), axis=1))
    return out


def _spline_deviation(path: SmoothPath, pts: np.ndarray, s: np.ndarray) -> float:
    """Largest distance (m) of the spline at arc lengths ``s`` from its own stretch of the polyline ``pts``:
    the segment of the data interval it lies in and its two neighbours (an upper bound of the distance from the
    whole polyline)."""
    assert path.data_u is not None
    xy = path.geometry(s)[0]
    i = np.clip(np.searchsorted(path.data_u, path.u_of_s(s), side="right") - 1, 0, pts.shape[0] - 2)
    best = np.full(s.size, np.inf)
    a, d = pts[:-1], np.diff(pts, axis=0)
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    for off in (-1, 0, 1):
        j = np.clip(i + off, 0, pts.shape[0] - 2)
        q = xy - a[j]
        t = np.clip(np.einsum("ij,ij->i", q, d[j]) / dd[j], 0.0, 1.0)
        r = q - t[:, None] * d[j]
        best = np.minimum(best, np.hypot(r[:, 0], r[:, 1]))
    return float(np.max(best))


def _turn_in_place(theta: float, turn: float, limits: Limits, t0: float) -> np.ndarray:
    """Headings (rad) of the samples that turn a robot at rest from ``theta`` by ``turn`` (rad), shape (K,),
    the last one ``theta + turn``.

    The turn rate of step k is ``w_k = min(w_top, alpha_max T0 (k+1), alpha_max T0 (K-k))`` scaled down so that
    ``sum w_k T0 = |turn|``, with K the fewest steps that reach it and ``w_top = min(w_max, 2 wheel_speed_max / b)``
    (the wheels run at +-W b/2 when V = 0): W ramps from 0 and back to 0 within alpha_max.
    """
    goal = abs(turn)
    dw = math.inf if limits.alpha_max is None else limits.alpha_max * t0
    w_top = limits.w_max
    if limits.wheel_speed_max is not None and limits.track_width is not None:  # at V = 0 the wheels run at |W| b/2
        w_top = min(w_top, 2.0 * limits.wheel_speed_max / limits.track_width)
    k = max(1, math.ceil(goal / (w_top * t0) - 1e-12))
    while True:
        j = np.arange(k)
        w = np.minimum(w_top, np.minimum(dw * (j + 1), dw * (k - j)))
        if float(np.sum(w)) * t0 >= goal * (1.0 - 1e-12):
            break
        k += 1
    w *= goal / (float(np.sum(w)) * t0)
    steps = np.cumsum(w * t0)
    steps[-1] = goal
    return theta + math.copysign(1.0, turn) * steps


def _sample(path: SmoothPath | BlendedPolyline, t0: float, limits: Limits, *, start_speed: float,
            end_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Steps 3-4 of the module docstring on one stretch of path: ``(xy (K+1, 2), theta (K+1,))`` every T0 from its
    start (at ``start_speed``) to its end (at no more than ``end_speed``), passing ``first_violation(limits)``."""
    s = _grid(path, min(_GRID_PER_SPACING * path.spacing, _GRID_PER_SAMPLE * limits.v_max * t0))
    if isinstance(path, BlendedPolyline):  # nodes at the joints, where dkappa/ds jumps
        s = np.union1d(s, path.breaks)
        s = s[np.concatenate(([True], np.diff(s) > 1e-12))]
        s[-1] = path.length
    _, _, kappa, dkappa = path.geometry(s)
    profile = speed_profile(s, kappa, dkappa, limits, start_speed=start_speed, end_speed=end_speed)
    duration = profile.duration
    slow = 1.0
    bad = None
    for _ in range(_MAX_RETIMES):
        k = max(1, math.ceil(slow * duration / t0 - 1e-9))
        lam = k * t0 / duration
        sk = profile.arc_length_at(np.arange(k + 1) * t0 / lam)
        sk[-1] = path.length
        rxy, theta, _, _ = path.geometry(sk)
        ref = from_poses(rxy, theta, t0)
        bad = ref.first_violation(limits)
        if bad is None:
            return rxy, theta
        # Speeds scale with 1/lambda, accelerations with 1/lambda^2: slow down by the largest excess.
        excess = max(float(np.max(values, initial=0.0)) / bound if shift == 0 else
                     math.sqrt(float(np.max(values, initial=0.0)) / bound)
                     for _, values, bound, shift in ref.demands(limits))
        slow = lam * max(excess, 1.0 + 1e-6)
    raise RuntimeError(f"from_path: the sampled reference still violates a limit after {_MAX_RETIMES} slow-downs "
                       f"({bad}); please report this path")


#: How :func:`from_path` takes the corners of a polyline.
CORNER_MODES: tuple[str, ...] = ("blend", "stop")
#: Default largest distance (m) of the reference from the polyline of the points.
CORNER_TOLERANCE = 0.05
#: Corners that turn by more than this (rad) stop and turn in place even with ``corners = "blend"``: a blend
#: within the tolerance of a near reversal is a hairpin of huge curvature the robot would crawl through.
MAX_BLEND_TURN = math.radians(170.0)
# A vertex that turns by less than this (rad) is no corner (collinear points up to round-off).
_STRAIGHT = 1e-9


@dataclass(frozen=True, eq=False)
class TimedPath(Reference):
    """The :class:`~boundtrack.core.reference.Reference` of :func:`from_path`, with how it follows the points.

    ``deviation``: the largest distance (m) of its samples from the polyline of the given points (the distinct
    points, in order); ``corner_tolerance`` (m) and ``corners`` as asked; ``stops``: the indices of the points
    (into the distinct points) where it stops and turns in place; ``geometry``: ``"interpolated"`` (a spline
    through the points, within the tolerance), ``"blended"`` (straight segments and clothoid corner blends) or
    ``"smoothed"`` (a smoothing spline of noisy points; the tolerance does not apply to the noise).
    """

    deviation: float = 0.0
    corner_tolerance: float = CORNER_TOLERANCE
    corners: str = "blend"
    stops: tuple[int, ...] = ()
    geometry: str = "interpolated"

    def __reduce__(self) -> tuple[type[Reference], tuple[object, ...]]:
        return (TimedPath, (self.sample_time, self.t, self.xy, self.theta, self.v, self.w, self.end, self.deviation,
                            self.corner_tolerance, self.corners, self.stops, self.geometry))

    def report(self) -> dict[str, object]:
        """How the reference follows the points, for a run's summary (units: m)."""
        return {"geometry": self.geometry, "corners": self.corners, "corner_tolerance": self.corner_tolerance,
                "deviation_max": self.deviation, "stops": len(self.stops)}


def from_path(
    xy: np.ndarray, sample_time: float, limits: Limits, *, start_speed: float = 0.0, end_speed: float = 0.0,
    smoothing: float | str | None = None, start_time: float = 0.0, end: str = "hold", corners: str = "blend",
    corner_tolerance: float = CORNER_TOLERANCE, start_heading: float | None = None,
) -> TimedPath:
    """The fastest timed reference along the points ``xy (M, 2)`` (m) within ``limits`` (module docstring).

    Parameters
    ----------
    xy : points of the path in order of travel, shape (M, 2), m; M >= 2 distinct points.
    sample_time : T0, s.
    limits : speed, turn-rate, and optionally acceleration and wheel-speed limits.
    start_speed, end_speed : m/s along the path (default 0: start and end at rest). The end speed is reached when
        the path is long enough, never exceeded; both are divided by the final slow-down factor lambda (>= 1,
        typically within T0 / duration of 1).
    smoothing : None or 0 (default): the points are the path (noise-free waypoints), followed within
        ``corner_tolerance``. ``"auto"``: noisy points, smoothed with the noise estimated (:func:`estimate_noise`);
        a number: the standard deviation of the points about the path, m.
    start_time : absolute time of the first sample, s.
    end : the reference's end policy (``"hold"`` or ``"error"``, see :class:`Reference`).
    corners : ``"blend"``: each corner is rounded by a clothoid pair that stays within ``corner_tolerance`` of the
        polyline (corners turning by more than :data:`MAX_BLEND_TURN` stop instead); ``"stop"``: the reference
        stops at every corner and turns in place, and lies on the polyline. Under ``"blend"``, when the spline that
        interpolates the points stays within the tolerance (dense points of a smooth curve), the faster of it and
        the blended polyline is taken (blends at every point make the curvature rise and fall between them).
    corner_tolerance : largest distance (m) of the reference from the polyline of the points, > 0.
    start_heading : the robot's heading at the start (rad); if it differs from the path's, the reference first
        turns in place to the path's heading (V = 0, |W| <= w_max, |dW/dt| <= alpha_max). None: the path's.

    Returns
    -------
    TimedPath (a Reference) with one sample every T0 from ``start_time`` to the end of the path (the last sample is
    the path's end, at ``end_speed`` / lambda); ``theta`` is the tangent heading (held while turning in place);
    ``deviation`` the largest distance of its samples from the polyline. It passes
    ``reference.first_violation(limits)``.
    """
    t0 = check_positive("sample_time", sample_time)
    tstart = check_finite("start_time", start_time)
    if corners not in CORNER_MODES:
        raise ValueError(f"corners: expected one of {', '.join(CORNER_MODES)}, got {corners!r}")
    tol = check_positive("corner_tolerance", corner_tolerance)
    pts = _clean_points(xy)
    if isinstance(smoothing, str):
        if smoothing != "auto":
            raise ValueError(f"smoothing: expected a number of m, 'auto' or None, got {smoothing!r}")
        sigma: float | None = None
    else:
        sigma = 0.0 if smoothing is None else check_finite("smoothing", smoothing)
        if sigma < 0:
            raise ValueError(f"smoothing: must be >= 0 m, got {sigma}")
    turn = _turns(pts)
    corner = np.abs(turn) > _STRAIGHT
    stop = corner & ((np.abs(turn) > MAX_BLEND_TURN) if corners == "blend" else True)
    heading = None if start_heading is None else check_finite("start_heading", start_heading)

    def timed(sections: list[SmoothPath | BlendedPolyline]) -> tuple[np.ndarray, np.ndarray]:
        return _join(sections, limits=limits, t0=t0, start_speed=start_speed, end_speed=end_speed, heading=heading)

    stops: tuple[int, ...] = ()
    if sigma is None or sigma > 0:
        smoothed = smooth_path(pts, smoothing=sigma)
        kind = "smoothed" if smoothed.sigma > 0 else "interpolated"
        rxy, theta = timed([smoothed])
    else:
        # Collinear points are no corners: without them, a corner's blend may use the whole of its sides.
        keep = np.concatenate(([0], np.flatnonzero(corner) + 1, [pts.shape[0] - 1]))
        cut = np.flatnonzero(stop[corner]) + 1  # vertices of pts[keep] where the reference stops
        stops = tuple(int(keep[i]) for i in cut)
        bounds = [0, *(int(i) for i in cut), keep.size - 1]
        blend = (corner & ~stop)[corner]
        sections = [_blend(pts[keep][a:b + 1], blend[a:b - 1], tol) for a, b in zip(bounds[:-1], bounds[1:],
                                                                                   strict=True)]
        kind = "blended"
        rxy, theta = timed(list(sections))
        inner = np.hypot(*np.diff(pts[keep], axis=0).T)[1:-1]  # the sides between two corners
        if (corners == "blend" and not stops and inner.size and float(np.max(inner)) <= _DENSE_SIDES * tol
                and float(np.max(np.abs(turn))) <= _DENSE_TURN):
            # Dense points of a smooth curve (sides between corners within a few tolerances: the spline through a
            # few waypoints may keep within the tolerance yet leave the first point at another heading than the
            # first side's): the spline through them may be within the tolerance, and faster
            # than a blend at every point (whose curvature rises and falls between the points). The faster wins.
            try:
                spline = smooth_path(pts, smoothing=0.0)
                s = _grid(spline, min(_GRID_PER_SPACING * spline.spacing, _GRID_PER_SAMPLE * limits.v_max * t0))
                if _spline_deviation(spline, pts, s) <= tol:
                    sxy, sth = timed([spline])
                    if sxy.shape[0] < rxy.shape[0]:
                        rxy, theta, kind = sxy, sth, "interpolated"
            except ValueError:  # the spline has a cusp: keep the blends
                pass
    base = from_poses(rxy, theta, t0, tstart, end=end)
    dev = float(np.max(distance_to_polyline(rxy, pts)))
    out = TimedPath(sample_time=base.sample_time, t=base.t, xy=base.xy, theta=base.theta, v=base.v, w=base.w,
                    end=end, deviation=dev, corner_tolerance=tol, corners=corners, stops=stops, geometry=kind)
    bad = out.first_violation(limits)
    if bad is not None:
        raise RuntimeError(f"from_path: the joined reference violates a limit ({bad}); please report this path")
    return out


def _join(sections: list[SmoothPath | BlendedPolyline], *, limits: Limits, t0: float, start_speed: float,
          end_speed: float, heading: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The samples ``(xy (N, 2), theta (N,))`` every T0 along ``sections`` in turn, each timed from rest to rest
    (the first from ``start_speed``, the last to ``end_speed``), joined by turns in place; a first turn in place
    from the robot's ``heading`` (rad) when it differs from the path's (None: the path's)."""
    xs: list[np.ndarray] = []
    ths: list[np.ndarray] = []
    last = len(sections) - 1
    for k, sec in enumerate(sections):
        h0 = float(sec.geometry(np.zeros(1))[1][0])
        if k == 0 and heading is None:
            heading = h0
        assert heading is not None
        rot = float((h0 - heading + np.pi) % (2 * np.pi) - np.pi)
        if abs(rot) > _STRAIGHT:  # turn in place to the heading of the next stretch
            if k == 0 and start_speed != 0:
                raise ValueError(f"start_speed: must be 0 when the reference first turns in place (start_heading "
                                 f"{heading:.4g} rad, the path starts at {h0:.4g} rad), got {start_speed}")
            spin = _turn_in_place(heading, rot, limits, t0)
            if not xs:  # the first sample: the robot's own heading
                spin = np.concatenate(([heading], spin))
            p = xs[-1][-1] if xs else sec.geometry(np.zeros(1))[0][0]
            xs.append(np.repeat(p[None, :], spin.size, axis=0))
            ths.append(spin)
            heading = float(spin[-1])
        rxy, theta = _sample(sec, t0, limits, start_speed=start_speed if k == 0 else 0.0,
                             end_speed=end_speed if k == last else 0.0)
        theta = theta + 2 * np.pi * round((heading - float(theta[0])) / (2 * np.pi))
        if xs:  # the stretch's first sample is the last one so far (same point, same heading)
            rxy, theta = rxy[1:], theta[1:]
        xs.append(rxy)
        ths.append(theta)
        heading = float(theta[-1])
    return np.concatenate(xs), np.concatenate(ths)


def time_path(xy: np.ndarray, sample_time: float, speed: float) -> Reference:
    """Time an untimed path ``xy (M, 2)`` (m): walked at a constant ``speed`` (m/s, lowered just enough that
    the last sample lands on the path's end), heading along the motion, resampled at ``sample_time`` (s).

    How a bag's nav_msgs/Path is timed when no limits are given (:func:`boundtrack.io.bags.read_reference_bag`;
    with ``limits``, as every run passes them, :func:`from_path` times it instead). Consecutive repeated points
    are dropped.
    """
    xy = np.asarray(xy, dtype=float)
    step = np.hypot(*np.diff(xy, axis=0).T)
    keep = np.concatenate(([True], step > 1e-12))
    xy, step = xy[keep], step[step > 1e-12]
    if xy.shape[0] < 2:
        raise ValueError("path: needs at least two distinct points")
    s = np.concatenate(([0.0], np.cumsum(step)))
    steps = max(1, math.ceil(s[-1] / (speed * sample_time) - 1e-9))
    speed = s[-1] / (steps * sample_time)
    return from_samples(s / speed, xy, sample_time)

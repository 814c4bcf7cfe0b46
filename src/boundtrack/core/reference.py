"""Reference trajectories sampled at the controller's sample time (SPEC §5).

A :class:`Reference` holds, one row per sample n = 0..N-1, the time ``t`` (s), the position ``pd(n)`` (m),
the heading ``theta_d(n)`` (rad) and the feed-forward velocities of Eqs. 13-14 (m/s, rad/s).
Builders: :func:`from_velocities` (Eq. 12), :func:`from_segments`, :func:`square`, :func:`figure_eight`,
:func:`from_samples` (a user's time-stamped path, resampled).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from boundtrack.core.angles import wrap_array
from boundtrack.core.params import check_finite, check_positive

Point = tuple[float, float]


@dataclass(frozen=True, eq=False)
class Reference:
    """A sampled reference. Arrays are time-major: ``t (N,)``, ``xy (N, 2)``, ``theta (N,)``, ``v (N,)``, ``w (N,)``.

    ``v`` and ``w`` are the velocities of Eqs. 13-14 at each sample (the last sample repeats the one before).
    """

    sample_time: float
    t: np.ndarray
    xy: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    w: np.ndarray
    _points: list[Point] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_positive("sample_time", self.sample_time)
        n = self.xy.shape[0]
        if self.xy.ndim != 2 or self.xy.shape[1] != 2:
            raise ValueError(f"xy: expected shape (N, 2), got {self.xy.shape}")
        if n < 2:
            raise ValueError(f"reference: needs at least 2 samples, got {n}")
        for name in ("t", "theta", "v", "w"):
            arr = getattr(self, name)
            if arr.shape != (n,):
                raise ValueError(f"{name}: expected shape ({n},), got {arr.shape}")
        for name in ("t", "xy", "theta", "v", "w"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"{name}: reference contains NaN or inf")
        # pd(n) as plain floats, for point() and window(), which a control loop calls at every sample.
        object.__setattr__(self, "_points", [(x, y) for x, y in self.xy.tolist()])

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])

    def point(self, n: int) -> Point:
        """``pd(n)``; beyond the last sample the last step is extrapolated linearly (SPEC §2)."""
        last = len(self._points) - 1
        if n <= last:
            return self._points[n]
        k = n - last
        x1, y1 = self.xy[last]
        x0, y0 = self.xy[last - 1]
        return float(x1 + k * (x1 - x0)), float(y1 + k * (y1 - y0))

    def window(self, n: int) -> tuple[Point, Point, Point]:
        """``(pd(n), pd(n+1), pd(n+2))``, the three points the law of SPEC §2 needs at sample n."""
        return self.point(n), self.point(n + 1), self.point(n + 2)

    def speeds(self) -> np.ndarray:
        """``|pd(n+1) - pd(n)| / T0`` for n = 0..N-2, m/s: the speed a robot needs to stay on it."""
        return np.hypot(*np.diff(self.xy, axis=0).T) / self.sample_time

    def first_infeasible_time(self, v_max: float) -> float | None:
        """Time (s) of the first sample whose step needs more than ``v_max``, or None if none does."""
        bad = np.flatnonzero(self.speeds() > v_max * (1.0 + 1e-9))
        return None if bad.size == 0 else float(self.t[bad[0]])

    def shifted(self, n: int) -> Reference:
        """The reference from sample n on, time re-based to 0 (used when a plan is replanned)."""
        return _make(self.xy[n:], self.theta[n:], self.sample_time)


def _make(xy: np.ndarray, theta: np.ndarray, sample_time: float, t0: float = 0.0) -> Reference:
    """Assemble a Reference, computing Eqs. 13-14 from positions and headings."""
    xy = np.ascontiguousarray(xy, dtype=float)
    theta = np.ascontiguousarray(theta, dtype=float)
    n = xy.shape[0]
    step = np.diff(xy, axis=0)
    v = np.empty(n)
    w = np.empty(n)
    # Eq. 13: projection of the step on the reference heading; Eq. 14: heading change (wrapped).
    v[:-1] = (step[:, 0] * np.cos(theta[:-1]) + step[:, 1] * np.sin(theta[:-1])) / sample_time
    w[:-1] = wrap_array(np.diff(theta)) / sample_time
    v[-1], w[-1] = v[-2], w[-2]
    t = t0 + sample_time * np.arange(n)
    return Reference(sample_time=float(sample_time), t=t, xy=xy, theta=theta, v=v, w=w)


def from_velocities(
    start: Point, v: Sequence[float] | np.ndarray, w: Sequence[float] | np.ndarray, sample_time: float,
    *, theta0: float = 0.0,
) -> Reference:
    """Integrate Eq. 12 from ``start`` (m) with per-sample ``v`` (m/s) and ``w`` (rad/s), shapes (N-1,).

    Returns N samples; ``theta_d(0) = theta0`` (SPEC §5 choice: 0).
    """
    t0 = check_positive("sample_time", sample_time)
    v = np.asarray(v, dtype=float)
    w = np.asarray(w, dtype=float)
    if v.shape != w.shape or v.ndim != 1 or v.size < 1:
        raise ValueError(f"v, w: expected two 1-D arrays of the same length >= 1, got {v.shape} and {w.shape}")
    theta = np.concatenate(([theta0], theta0 + t0 * np.cumsum(w)))
    xy = np.empty((v.size + 1, 2))
    xy[0] = start
    xy[1:, 0] = start[0] + t0 * np.cumsum(v * np.cos(theta[:-1]))
    xy[1:, 1] = start[1] + t0 * np.cumsum(v * np.sin(theta[:-1]))
    return _make(xy, theta, t0)


def from_segments(
    start: Point, segments: Sequence[tuple[float, float, float]], sample_time: float, *, theta0: float = 0.0
) -> Reference:
    """Reference of piecewise-constant ``(V m/s, W rad/s, duration s)`` segments by Eq. 12 (line, circle, ...)."""
    t0 = check_positive("sample_time", sample_time)
    vs: list[np.ndarray] = []
    ws: list[np.ndarray] = []
    for i, seg in enumerate(segments):
        if len(seg) != 3:
            raise ValueError(f"segments[{i}]: expected [V, W, duration], got {seg!r}")
        vv, ww, dur = (check_finite(f"segments[{i}]", x) for x in seg)
        if dur <= 0:
            raise ValueError(f"segments[{i}]: duration must be > 0, got {dur}")
        k = int(round(dur / t0))
        vs.append(np.full(k, vv))
        ws.append(np.full(k, ww))
    if not vs:
        raise ValueError("segments: at least one segment is needed")
    return from_velocities(start, np.concatenate(vs), np.concatenate(ws), t0, theta0=theta0)


def square(
    start: Point, side: float, speed: float, sample_time: float, *, laps: float = 2.0, ccw: bool = True
) -> Reference:
    """A square of ``side`` m walked at ``speed`` m/s from corner ``start``, heading jumping 90 deg at corners.

    Positions lie exactly on the square (a corner falls inside a sample step); ``theta_d`` is the direction
    of the side being walked, so it jumps by pi/2 at each corner (Section 4.1).
    """
    t0 = check_positive("sample_time", sample_time)
    side = check_positive("side", side)
    speed = check_positive("speed", speed)
    n = int(math.floor(laps * 4 * side / (speed * t0) + 1e-9)) + 1
    s = speed * t0 * np.arange(n)
    k = np.floor(s / side + 1e-12).astype(int)
    frac = s - k * side
    sign = 1.0 if ccw else -1.0
    heading = sign * (np.pi / 2) * (k % 4)
    corners = np.array([[0.0, 0.0], [side, 0.0], [side, sign * side], [0.0, sign * side]])
    base = corners[k % 4]
    xy = np.column_stack((start[0] + base[:, 0] + frac * np.cos(heading),
                          start[1] + base[:, 1] + frac * np.sin(heading)))
    return _make(xy, heading, t0)


def figure_eight(
    center: Point, size: float, speed: float, sample_time: float, *, laps: float = 1.0
) -> Reference:
    """Lemniscate of Gerono ``x = a sin(u), y = (a/2) sin(2u)`` with peak speed ``speed`` (m/s), a = ``size`` m."""
    t0 = check_positive("sample_time", sample_time)
    a = check_positive("size", size)
    speed = check_positive("speed", speed)
    omega = speed / (a * math.sqrt(2.0))  # peak of a*omega*sqrt(cos^2 u + cos^2 2u) is a*omega*sqrt(2)
    n = int(round(laps * 2 * math.pi / omega / t0)) + 1
    u = omega * t0 * np.arange(n)
    xy = np.column_stack((center[0] + a * np.sin(u), center[1] + 0.5 * a * np.sin(2 * u)))
    theta = np.arctan2(a * np.cos(2 * u), a * np.cos(u))
    return _make(xy, theta, t0)


def from_samples(
    t: np.ndarray, xy: np.ndarray, sample_time: float, *, theta: np.ndarray | None = None
) -> Reference:
    """Resample a user's path ``(t (M,), xy (M, 2)[, theta (M,)])`` at ``sample_time`` by linear interpolation.

    ``t`` must be strictly increasing. Without ``theta`` the heading is the direction of motion between
    consecutive resampled points (held over stops). Time is re-based so the reference starts at t = 0.
    """
    t0 = check_positive("sample_time", sample_time)
    t = np.asarray(t, dtype=float)
    xy = np.asarray(xy, dtype=float)
    if t.ndim != 1 or xy.shape != (t.size, 2):
        raise ValueError(f"t, xy: expected shapes (M,) and (M, 2), got {t.shape} and {xy.shape}")
    if t.size < 2:
        raise ValueError(f"t: need at least 2 samples, got {t.size}")
    for name, arr in (("t", t), ("x,y", xy)):
        bad = np.flatnonzero(~np.all(np.isfinite(arr.reshape(t.size, -1)), axis=1))
        if bad.size:
            raise ValueError(f"{name}: NaN or inf at row {bad[0]}")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        raise ValueError(f"t: must be strictly increasing; t[{bad[0] + 1}] = {t[bad[0] + 1]} <= {t[bad[0]]}")
    n = int(math.floor((t[-1] - t[0]) / t0 + 1e-9)) + 1
    if n < 2:
        raise ValueError(f"t: spans {t[-1] - t[0]} s, shorter than one sample time ({t0} s)")
    tq = t[0] + t0 * np.arange(n)
    rx = np.interp(tq, t, xy[:, 0])
    ry = np.interp(tq, t, xy[:, 1])
    rxy = np.column_stack((rx, ry))
    if theta is not None:
        theta = np.asarray(theta, dtype=float)
        if theta.shape != t.shape or not np.all(np.isfinite(theta)):
            raise ValueError("theta: must be finite, one value per row")
        th = np.interp(tq, t, np.unwrap(theta))
    else:
        th = _heading_of_motion(rxy)
    return _make(rxy, th, t0)


def _heading_of_motion(xy: np.ndarray) -> np.ndarray:
    """Direction of the step from each point to the next (rad), held where the path stops (< 1e-12 m)."""
    step = np.diff(xy, axis=0)
    moving = np.hypot(step[:, 0], step[:, 1]) > 1e-12
    th = np.zeros(xy.shape[0])
    if not np.any(moving):
        return th
    raw = np.arctan2(step[:, 1], step[:, 0])
    idx = np.where(moving, np.arange(step.shape[0]), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.argmax(moving))
    idx[idx < 0] = first
    th[:-1] = raw[idx]
    th[-1] = th[-2]
    return np.unwrap(th)

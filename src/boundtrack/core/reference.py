"""Reference trajectories sampled at the controller's sample time.

A :class:`Reference` holds, one row per sample n = 0..N-1, the absolute time ``t`` (s), the position ``pd(n)``
(m), the heading ``theta_d(n)`` (rad) and the feed-forward velocities of Eqs. 13-14 (m/s, rad/s), with a
documented behaviour past its last sample (``end``) and a check of what it asks of a robot
(:meth:`Reference.first_violation`).
Builders: :func:`from_velocities` (Eq. 12), :func:`from_segments`, :func:`square`, :func:`figure_eight`,
:func:`from_samples` (a user's time-stamped path, resampled); :func:`boundtrack.core.path.from_path` times a
geometric path.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from boundtrack.core.angles import wrap_array
from boundtrack.core.params import FEASIBILITY_RTOL, Limits, check_finite, check_positive

Point = tuple[float, float]

#: What a reference does past its last sample: ``hold`` its last point with zero feed-forward, or ``error``.
END_POLICIES: tuple[str, ...] = ("hold", "error")


class ReferenceState(NamedTuple):
    """The reference at one sample: position (m), heading (rad) and feed-forward ``v`` (m/s), ``w`` (rad/s)."""

    x: float
    y: float
    theta: float
    v: float
    w: float


@dataclass(frozen=True)
class LimitViolation:
    """The first sample at which a reference asks more than a limit allows (:meth:`Reference.first_violation`).

    ``limit`` is the field of :class:`~boundtrack.core.params.Limits` (``v_max``, ``w_max``, ``a_max``,
    ``alpha_max`` or ``wheel_speed_max``); ``value`` is what the reference needs there, ``bound`` the limit
    (units of the limit); ``time`` the absolute time (s) of ``sample``.
    """

    time: float
    sample: int
    limit: str
    value: float
    bound: float

    @property
    def quantity(self) -> str:
        """What exceeds the limit, as the message names it (e.g. ``|W|``)."""
        return _QUANTITIES[self.limit][0]

    @property
    def unit(self) -> str:
        """The unit of the value and of the limit (e.g. ``rad/s``)."""
        return _QUANTITIES[self.limit][1]

    def __str__(self) -> str:
        return (f"reference: needs {self.quantity} = {self.value:.4g} {self.unit} at t = {self.time:.4g} s, "
                f"above {self.limit} = {self.bound:g} {self.unit}")


_QUANTITIES: dict[str, tuple[str, str]] = {
    "v_max": ("|V|", "m/s"),
    "w_max": ("|W|", "rad/s"),
    "wheel_speed_max": ("wheel speed |V| + |W| b/2", "m/s"),
    "a_max": ("|dV/dt|", "m/s^2"),
    "alpha_max": ("|dW/dt|", "rad/s^2"),
}


@dataclass(frozen=True, eq=False)
class Reference:
    """A sampled reference. Arrays are time-major: ``t (N,)``, ``xy (N, 2)``, ``theta (N,)``, ``v (N,)``, ``w (N,)``.

    ``t`` is absolute time (s): ``t[n] = t[0] + n T0`` with ``t[0]`` the time of the first sample (a CSV starting
    at 12.5 s keeps ``t[0] = 12.5``). ``v`` and ``w`` are the velocities of Eqs. 13-14 at each sample (the last
    sample repeats the one before).

    ``end`` says what the reference is when a client steps past its last sample N-1 (:meth:`point`,
    :meth:`state`, and :meth:`window` at n > N-1):

    - ``"hold"`` (default): the last point and heading are held with zero feed-forward, ``pd(n) = pd(N-1)``,
      ``v = w = 0``: the reference stops there and so does a robot that tracks it;
    - ``"error"``: ``ValueError`` naming the sample (a client that must never run past its plan).

    The law's look-ahead at the last two samples, ``pd(N)`` and ``pd(N+1)`` in ``window(N-2)`` and
    ``window(N-1)``, is not a step past the end: it continues the last step (the law's look-ahead
    needs pd(n+2)), as it always did, so a run of N samples is the same under both policies.
    """

    sample_time: float
    t: np.ndarray
    xy: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    w: np.ndarray
    end: str = "hold"
    _flat: memoryview = field(init=False, repr=False, compare=False)
    _last: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_positive("sample_time", self.sample_time)
        if self.end not in END_POLICIES:
            raise ValueError(f"end: expected one of {', '.join(END_POLICIES)}, got {self.end!r}")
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
        grid = self.t[0] + self.sample_time * np.arange(n)
        if not np.allclose(self.t, grid, rtol=0.0, atol=1e-9 * max(1.0, float(np.max(np.abs(grid))))):
            raise ValueError(f"t: expected one sample every sample_time = {self.sample_time} s from t[0] = {self.t[0]}")
        # pd(n) for point() and window(), which a control loop calls at every sample: a flat float64 view of xy
        # (x0, y0, x1, y1, ...) whose items index as Python floats. No second copy of the points (a list of
        # tuples took ~110 MB and ~2 s for 10^6 samples); a non-contiguous xy is copied once here.
        flat = np.ascontiguousarray(self.xy, dtype=np.float64).reshape(-1)
        object.__setattr__(self, "_flat", flat.data)  # a memoryview, format "d"
        object.__setattr__(self, "_last", n - 1)

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def __reduce__(self) -> tuple[type[Reference], tuple[object, ...]]:
        # Pickled (to worker processes) by its fields; the point view is rebuilt on arrival.
        return (Reference, (self.sample_time, self.t, self.xy, self.theta, self.v, self.w, self.end))

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])

    def with_end(self, end: str) -> Reference:
        """The same samples with another end policy (``"hold"`` or ``"error"``)."""
        return dataclasses.replace(self, end=end)

    def _index(self, n: int) -> int:
        """Row of sample ``n`` under the end policy (raises for n < 0, and past the end with ``error``)."""
        n = int(n)
        if n < 0:
            raise ValueError(f"n: sample index must be >= 0, got {n}")
        last = len(self) - 1
        if n <= last:
            return n
        if self.end == "error":
            raise ValueError(f"reference: sample {n} (t = {self.t[0] + n * self.sample_time:.4g} s) is past the last "
                             f"sample {last} (t = {self.t[-1]:.4g} s) and the reference's end policy is 'error'")
        return last

    def point(self, n: int) -> Point:
        """``pd(n)`` (m); past the last sample the end policy applies (held, or ``ValueError``)."""
        if type(n) is int and 0 <= n <= self._last:  # the hot path (a numpy integer takes the one below)
            i = 2 * n
            return self._flat[i], self._flat[i + 1]
        k = 2 * self._index(n)
        return self._flat[k], self._flat[k + 1]

    def window(self, n: int) -> tuple[Point, Point, Point]:
        """``(pd(n), pd(n+1), pd(n+2))``, the three points the law of Eq. 11 needs at sample n.

        For a sample n of the reference (n <= N-1) the look-ahead past the last sample follows the last step,
        ``pd(N) = 2 pd(N-1) - pd(N-2)`` (the law's prediction needs a direction at the last two samples).
        Stepping past the end (n > N-1) follows the end policy: ``hold`` gives the last point three times (zero
        feed-forward), ``error`` raises ``ValueError``.
        """
        if type(n) is int and 0 <= n <= self._last - 2:  # the hot path: three stored points
            f, i = self._flat, 2 * n
            return (f[i], f[i + 1]), (f[i + 2], f[i + 3]), (f[i + 4], f[i + 5])
        if int(n) > self._last:
            p = self.point(n)
            return p, p, p
        return self.point(n), self._ahead(n + 1), self._ahead(n + 2)

    def _ahead(self, k: int) -> Point:
        """``pd(k)`` for the law's look-ahead: past the last sample, the last step extrapolated."""
        last = self._last
        if k <= last:
            return self._flat[2 * int(k)], self._flat[2 * int(k) + 1]
        j = k - last
        x1, y1 = self.xy[last]
        x0, y0 = self.xy[last - 1]
        return float(x1 + j * (x1 - x0)), float(y1 + j * (y1 - y0))

    def state(self, n: int) -> ReferenceState:
        """Position, heading and feed-forward (Eqs. 12-14) at sample n; past the end held with ``v = w = 0``."""
        k = self._index(n)
        x, y = self.xy[k]
        if n > len(self) - 1:
            return ReferenceState(float(x), float(y), float(self.theta[k]), 0.0, 0.0)
        return ReferenceState(float(x), float(y), float(self.theta[k]), float(self.v[k]), float(self.w[k]))

    def speeds(self) -> np.ndarray:
        """``|pd(n+1) - pd(n)| / T0`` for n = 0..N-2, m/s: the speed a robot needs to stay on it."""
        return np.hypot(*np.diff(self.xy, axis=0).T) / self.sample_time

    def first_violation(self, limits: Limits) -> LimitViolation | None:
        """The earliest sample at which the reference asks more than ``limits`` allow, or None.

        What a robot needs to follow the samples, n = 0..N-2 (the last sample repeats the one before):

        - speed ``V(n) = |pd(n+1) - pd(n)| / T0`` against ``v_max``;
        - turn rate ``W(n) = wrap(theta_d(n+1) - theta_d(n)) / T0`` (Eq. 14) against ``w_max``;
        - wheel speeds ``V(n) + |W(n)| b/2`` against ``wheel_speed_max`` (when given);
        - accelerations ``(v(n+1) - v(n)) / T0`` and ``(w(n+1) - w(n)) / T0`` of the feed-forward of
          Eqs. 13-14 against ``a_max`` and ``alpha_max`` (when given), reported at sample n+1.

        A value counts as a violation when it exceeds the limit by more than ``FEASIBILITY_RTOL`` relative (round-off).
        Ties at one sample are reported in the order above.
        """
        first: LimitViolation | None = None
        for name, values, bound, shift in self.demands(limits):
            k = _first_over(values, bound)
            if k is not None and (first is None or k + shift < first.sample):
                first = LimitViolation(time=float(self.t[k + shift]), sample=k + shift, limit=name,
                                       value=float(values[k]), bound=float(bound))
        return first

    def violations(self, limits: Limits) -> dict[str, dict[str, float | int | str]]:
        """Every limit of ``limits`` the reference asks more of (as :meth:`first_violation` checks them), in the
        order of :meth:`demands`: ``{limit: {"count", "first_time", "max_value", "bound", "unit"}}`` (samples
        over the limit, the absolute time of the first one in s, the largest value asked, the limit, the unit of
        both); empty when the reference is within every limit."""
        out: dict[str, dict[str, float | int | str]] = {}
        for name, values, bound, shift in self.demands(limits):
            bad = np.flatnonzero(values > bound * (1.0 + FEASIBILITY_RTOL))
            if bad.size:
                out[name] = {"count": int(bad.size), "first_time": float(self.t[bad[0] + shift]),
                             "max_value": float(np.max(values)), "bound": float(bound), "unit": _QUANTITIES[name][1]}
        return out

    def first_infeasible_time(self, v_max: float) -> float | None:
        """Deprecated since 0.2.0 (removed in 0.3.0): use :meth:`first_violation`, which checks the turn rate,
        accelerations and wheel speeds too.

        The time (s) of the first sample whose step needs more than ``v_max`` (m/s), or None: the speed check
        of ``first_violation(Limits(v_max, w_max))`` alone, as in 0.1.0. Warns ``DeprecationWarning``.
        """
        warnings.warn("Reference.first_infeasible_time(v_max) is deprecated since boundtrack 0.2.0 and will be "
                      "removed in 0.3.0; use Reference.first_violation(Limits(v_max, w_max)), which returns "
                      "the limit, sample and time (None if the reference is feasible)",
                      DeprecationWarning, stacklevel=2)
        k = _first_over(self.speeds(), float(v_max))
        return None if k is None else float(self.t[k])

    def demands(self, limits: Limits) -> list[tuple[str, np.ndarray, float, int]]:
        """What the reference asks for each enabled limit of ``limits`` (see :meth:`first_violation`).

        One ``(limit, values, bound, offset)`` per limit: ``values[k]`` belongs to sample ``k + offset``;
        speeds and turn rates have N-1 values (offset 0), accelerations N-2 (offset 1).
        """
        t0 = self.sample_time
        speed = self.speeds()
        turn = np.abs(self.w[:-1])
        out: list[tuple[str, np.ndarray, float, int]] = [("v_max", speed, limits.v_max, 0),
                                                         ("w_max", turn, limits.w_max, 0)]
        if limits.wheel_speed_max is not None and limits.track_width is not None:
            out.append(("wheel_speed_max", speed + 0.5 * limits.track_width * turn, limits.wheel_speed_max, 0))
        if limits.a_max is not None:
            out.append(("a_max", np.abs(np.diff(self.v[:-1])) / t0, limits.a_max, 1))
        if limits.alpha_max is not None:
            out.append(("alpha_max", np.abs(np.diff(self.w[:-1])) / t0, limits.alpha_max, 1))
        return out

    def shifted(self, n: int) -> Reference:
        """The reference from sample n on, keeping its absolute time (used when a plan is replanned)."""
        return from_poses(self.xy[n:], self.theta[n:], self.sample_time, float(self.t[n]), end=self.end)


def _first_over(values: np.ndarray, bound: float) -> int | None:
    """Index of the first of ``values`` above ``bound`` by more than the round-off slack, or None."""
    bad = np.flatnonzero(values > bound * (1.0 + FEASIBILITY_RTOL))
    return None if bad.size == 0 else int(bad[0])


def from_poses(xy: np.ndarray, theta: np.ndarray, sample_time: float, t0: float = 0.0, *,
               end: str = "hold") -> Reference:
    """The reference through the sampled poses ``xy`` (m, shape (N, 2)) and ``theta`` (rad, shape (N,)), one
    every ``sample_time`` s from the absolute time ``t0`` (s); its V and W from Eqs. 13-14 (the step projected
    on the heading, the wrapped heading change, over T0). No resampling and no check of the limits."""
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
    return Reference(sample_time=float(sample_time), t=t, xy=xy, theta=theta, v=v, w=w, end=end)


def from_velocities(
    start: Point, v: Sequence[float] | np.ndarray, w: Sequence[float] | np.ndarray, sample_time: float,
    *, theta0: float = 0.0,
) -> Reference:
    """Integrate Eq. 12 from ``start`` (m) with per-sample ``v`` (m/s) and ``w`` (rad/s), shapes (N-1,).

    Returns N samples; ``theta_d(0) = theta0`` (the paper gives none; its scenarios use 0).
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
    return from_poses(xy, theta, t0)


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
    return from_poses(xy, heading, t0)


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
    return from_poses(xy, theta, t0)


def random_smooth(
    rng: np.random.Generator, limits: Limits, sample_time: float, duration: float, *,
    start: tuple[float, float] = (0.0, 0.0), theta0: float = 0.0,
) -> Reference:
    """A random smooth reference by Eq. 12 whose velocities stay well inside ``limits``.

    ``v(t)`` moves between 0.1 m/s and ``U(0.3, 0.8) v_max`` and ``w(t)`` between ``-+U(0.3, 0.7) w_max``,
    each a normalised sum of three sinusoids with periods 10-100 s and random phases, so the reference is
    smooth and always leaves the tracker some margin under the bounds. ``duration`` in s; ``rng`` is the
    caller's generator (drawn from in a fixed order, so a seed fixes the reference).
    """
    n = int(round(duration / sample_time))
    t = sample_time * np.arange(n)

    def smooth() -> np.ndarray:
        freq = rng.uniform(0.01, 0.1, 3)
        phase = rng.uniform(0.0, 2 * np.pi, 3)
        amp = rng.uniform(0.3, 1.0, 3)
        s = np.sum(amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t[None, :] + phase[:, None]), axis=0)
        return s / np.max(np.abs(s))

    v_hi = rng.uniform(0.3, 0.8) * limits.v_max
    v_lo = min(0.1, 0.5 * v_hi)
    v = v_lo + (v_hi - v_lo) * 0.5 * (1.0 + smooth())
    w = rng.uniform(0.3, 0.7) * limits.w_max * smooth()
    return from_velocities(start, v, w, sample_time, theta0=theta0)


def from_samples(
    t: np.ndarray, xy: np.ndarray, sample_time: float, *, theta: np.ndarray | None = None
) -> Reference:
    """Resample a user's path ``(t (M,), xy (M, 2)[, theta (M,)])`` at ``sample_time`` by linear interpolation.

    ``t`` must be strictly increasing. Without ``theta`` the heading is the direction of motion between
    consecutive resampled points (held over stops). The reference keeps the absolute time of the first
    sample: ``t[0]`` of the result is ``t[0]`` of the input.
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
        th = heading_of_motion(rxy)
    return from_poses(rxy, th, t0, float(t[0]))


def heading_of_motion(xy: np.ndarray) -> np.ndarray:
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

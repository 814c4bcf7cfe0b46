"""The robot limits beyond |V| and |W| as numerics: what a command sequence asks, and the three projections that
bring one command inside them (docs/limits.md).

A differential-drive robot with track width ``b`` has wheel speeds ``V +- W b/2``; with ``h = b/2`` the wheel
limit ``|V +- W h| <= u`` is the *diamond* ``|V| + h |W| <= u`` of the (V, W) plane. The acceleration limits
``|V(n) - V(n-1)| <= a_max T0``, ``|W(n) - W(n-1)| <= alpha_max T0`` are a *box* around the previous command.
Before sample 0 the previous command is :data:`AT_REST` (every plant starts at rest).

The functions here work on floats (one command, inside the closed loop) or on arrays (a whole run, for the
metrics); none has state, and none imports anything above ``core``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from boundtrack.core.params import FEASIBILITY_RTOL, Limits

#: The command before sample 0: the robot starts at rest, ``(V m/s, W rad/s)``.
AT_REST: tuple[float, float] = (0.0, 0.0)

#: The limits a command sequence is checked against, in report order, with their units.
LIMIT_UNITS: dict[str, str] = {"v_max": "m/s", "w_max": "rad/s", "a_max": "m/s^2", "alpha_max": "rad/s^2",
                               "wheel_speed_max": "m/s"}


def rate_limit(prev_v: float, prev_w: float, v: float, w: float, dv: float, dw: float) -> tuple[float, float]:
    """``(v, w)`` clipped per axis to ``[prev_v - dv, prev_v + dv] x [prev_w - dw, prev_w + dw]``.

    ``dv = a_max T0`` (m/s), ``dw = alpha_max T0`` (rad/s); ``math.inf`` disables an axis.
    """
    return min(max(v, prev_v - dv), prev_v + dv), min(max(w, prev_w - dw), prev_w + dw)


def wheel_scale(v: float, w: float, u: float, half_track: float) -> tuple[float, float]:
    """``(v, w)`` divided by ``max(1, (|v| + |w| h) / u)``: both wheels scaled by one factor, so the curvature
    ``w / v`` is kept and the faster wheel ends at ``u`` m/s (``h = half_track``, m)."""
    f = (abs(v) + abs(w) * half_track) / u
    if f <= 1.0:
        return v, w
    return v / f, w / f


def pull_inside_wheels(prev_v: float, prev_w: float, v: float, w: float, u: float, half_track: float
                       ) -> tuple[float, float]:
    """The point of the segment from ``(prev_v, prev_w)`` (inside the wheel diamond) to ``(v, w)`` farthest
    along it that is still inside ``|V| + h|W| <= u``; ``(v, w)`` itself when it is inside.

    The segment lies in any box that holds both ends, so a command already inside the acceleration box around
    the previous one stays inside it: this keeps every limit at once where scaling towards the origin
    (:func:`wheel_scale`) would break the deceleration limit.
    """
    g1 = abs(v) + abs(w) * half_track
    if g1 <= u:
        return v, w
    # The diamond's four faces s1 V + s2 h W <= u; the segment leaves through the first face it crosses.
    s = 1.0
    for s1 in (1.0, -1.0):
        for s2 in (1.0, -1.0):
            f1 = s1 * v + s2 * half_track * w
            if f1 > u:
                f0 = s1 * prev_v + s2 * half_track * prev_w
                # f0 <= u < f1, but round-off may put a previous command on the face itself: then stay there.
                s = min(s, max(0.0, (u - f0) / (f1 - f0))) if f1 > f0 else 0.0
    return prev_v + s * (v - prev_v), prev_w + s * (w - prev_w)


@dataclass(frozen=True, slots=True)
class SampleSteps:
    """What the robot limits of a :class:`~boundtrack.core.params.Limits` allow in one sample (derived from
    it by :meth:`of`; not a limit of its own).

    ``dv = a_max T0`` (m/s) and ``dw = alpha_max T0`` (rad/s) per sample (``inf`` when not given); the wheel
    limit ``u`` (m/s) with ``half_track = b/2`` (m) (``u = inf`` when not given).
    """

    dv: float
    dw: float
    u: float
    half_track: float

    @classmethod
    def of(cls, limits: Limits, sample_time: float) -> SampleSteps:
        """The steps of ``limits`` at T0 = ``sample_time`` s."""
        inf = math.inf
        return cls(inf if limits.a_max is None else limits.a_max * sample_time,
                   inf if limits.alpha_max is None else limits.alpha_max * sample_time,
                   inf if limits.wheel_speed_max is None else limits.wheel_speed_max,
                   0.0 if limits.track_width is None else 0.5 * limits.track_width)

    @property
    def any(self) -> bool:
        """Whether any of the three limits is enabled."""
        return math.isfinite(self.dv) or math.isfinite(self.dw) or math.isfinite(self.u)


def demands(v: np.ndarray, w: np.ndarray, limits: Limits, sample_time: float,
            prev: tuple[float, float] = AT_REST) -> dict[str, tuple[np.ndarray, float]]:
    """What the command sequence ``v, w`` (shape (N,), m/s and rad/s) asks of every enabled limit.

    ``{limit: (values (N,), bound)}`` in :data:`LIMIT_UNITS` order: ``|V|``, ``|W|``, ``|V(n) - V(n-1)| / T0``,
    ``|W(n) - W(n-1)| / T0`` (with ``prev`` before sample 0: the robot starts at rest), ``|V| + |W| b/2``.
    """
    v = np.asarray(v, dtype=float)
    w = np.asarray(w, dtype=float)
    out: dict[str, tuple[np.ndarray, float]] = {"v_max": (np.abs(v), limits.v_max), "w_max": (np.abs(w), limits.w_max)}
    if limits.a_max is not None:
        out["a_max"] = (np.abs(np.diff(v, prepend=prev[0])) / sample_time, limits.a_max)
    if limits.alpha_max is not None:
        out["alpha_max"] = (np.abs(np.diff(w, prepend=prev[1])) / sample_time, limits.alpha_max)
    if limits.wheel_speed_max is not None and limits.track_width is not None:
        out["wheel_speed_max"] = (np.abs(v) + 0.5 * limits.track_width * np.abs(w), limits.wheel_speed_max)
    return out


def violations(v: np.ndarray, w: np.ndarray, limits: Limits, sample_time: float,
               prev: tuple[float, float] = AT_REST) -> dict[str, dict[str, float | int | str]]:
    """Per enabled limit: ``{"count", "max_excess", "bound", "unit"}`` for the command sequence ``v, w``.

    ``count``: samples whose value (:func:`demands`) exceeds the bound by more than :data:`FEASIBILITY_RTOL`
    relative; ``max_excess``: the largest ``value - bound`` among them (in the limit's unit; 0 when none).
    """
    out: dict[str, dict[str, float | int | str]] = {}
    for name, (values, bound) in demands(v, w, limits, sample_time, prev).items():
        over = values - bound
        bad = over > bound * FEASIBILITY_RTOL
        out[name] = {"count": int(np.sum(bad)), "max_excess": float(np.max(over[bad])) if bad.any() else 0.0,
                     "bound": float(bound), "unit": LIMIT_UNITS[name]}
    return out


def violating_samples(v: np.ndarray, w: np.ndarray, limits: Limits, sample_time: float,
                      prev: tuple[float, float] = AT_REST) -> np.ndarray:
    """Boolean mask (N,) of the samples whose command violates any enabled limit (see :func:`violations`)."""
    bad = np.zeros(np.shape(v), dtype=bool)
    for values, bound in demands(v, w, limits, sample_time, prev).values():
        bad |= values - bound > bound * FEASIBILITY_RTOL
    return bad

"""Pieces shared by the baseline trackers: input checks, robot-frame errors, and the two ways of enforcing limits.

Not public: the baselines' modules re-export what a user needs.
"""

from __future__ import annotations

import math

import numpy as np

from boundtrack.control.base import Command, Pose, Status, check_pose, check_reference  # noqa: F401  (re-exported)
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference

#: How limits are enforced on a law's output (see :func:`enforce`).
LIMIT_MODES: tuple[str, ...] = ("clip", "scale")

NAN = float("nan")

#: A solution of the MPC or the NMPC may sit this far (absolute, m/s or rad/s) outside a bound before the
#: projection onto the bounds counts as a clip (OSQP's polished solutions and IPOPT's land on active bounds
#: to ~1e-9).
PROJECTION_TOL = 1e-6


def check_limit_mode(mode: str) -> str:
    if mode not in LIMIT_MODES:
        raise ValueError(f"limit_mode: expected one of {', '.join(LIMIT_MODES)}, got {mode!r}")
    return mode


def reference_state(reference: Reference, n: int) -> tuple[float, float, float, float, float]:
    """``(x_d m, y_d m, theta_d rad, v_d m/s, w_d rad/s)`` at sample n (Eqs. 12-14).

    Past the last sample the position is extrapolated linearly (:meth:`Reference.point`) and the heading and
    velocities are held, which is the same straight-line continuation.
    """
    k = min(n, len(reference) - 1)
    xd, yd = reference.point(n)
    return xd, yd, float(reference.theta[k]), float(reference.v[k]), float(reference.w[k])


def robot_frame_error(x: float, y: float, th: float, xd: float, yd: float, thd: float
                      ) -> tuple[float, float, float]:
    """Kanayama's error posture ``(e_x m, e_y m, e_th rad)``: reference minus robot, in the robot frame.

    ``e_x`` is along the robot's heading, ``e_y`` to its left; ``e_th = wrap(theta_d - theta)``.
    """
    dx, dy = xd - x, yd - y
    c, s = math.cos(th), math.sin(th)
    eth = (thd - th + math.pi) % (2.0 * math.pi) - math.pi
    return c * dx + s * dy, -s * dx + c * dy, eth


def enforce(v: float, w: float, limits: Limits | None, mode: str) -> Command:
    """Turn a law's output ``(v m/s, w rad/s)`` into the command sent, inside ``limits``.

    ``clip``: each axis saturated independently (what a motor driver does; bends the path).
    ``scale``: both divided by ``max(1, |v|/v_max, |w|/w_max)`` (keeps the curvature ``w / v``, slows down).
    Status ``free`` when the law was already inside, else ``clipped`` / ``scaled``. Gains are NaN.
    """
    if limits is None or (abs(v) <= limits.v_max and abs(w) <= limits.w_max):
        return Command(v, w, v, w, NAN, NAN, Status.FREE)
    if mode == "scale":
        f = max(abs(v) / limits.v_max, abs(w) / limits.w_max)
        vs, ws = v / f, w / f
        # Division can land one ulp outside; the bound must hold exactly.
        vs = min(max(vs, -limits.v_max), limits.v_max)
        ws = min(max(ws, -limits.w_max), limits.w_max)
        return Command(vs, ws, v, w, NAN, NAN, Status.SCALED)
    vc = min(max(v, -limits.v_max), limits.v_max)
    wc = min(max(w, -limits.w_max), limits.w_max)
    return Command(vc, wc, v, w, NAN, NAN, Status.CLIPPED)


class PathLength:
    """Cumulative path length of a reference's samples, cached for the last reference seen (m).

    ``between(n0, n1)``: the path length from sample n0 to n1, the last step extended past the end (as
    :meth:`Reference.point` extrapolates). ``to_end(n)``: from sample n to the last one (0 past it).
    """

    def __init__(self) -> None:
        self._ref: Reference | None = None
        self._cum = np.zeros(1)

    def cum(self, reference: Reference) -> np.ndarray:
        """The cumulative length (N,) m of ``reference`` (computed once per reference)."""
        if self._ref is not reference:
            steps = np.hypot(*np.diff(reference.xy, axis=0).T)
            self._cum = np.concatenate(([0.0], np.cumsum(steps)))
            self._ref = reference
        return self._cum

    def at(self, reference: Reference, k: int) -> float:
        """Length from sample 0 to sample ``k`` (m), extrapolated past the end by the last step."""
        cum = self.cum(reference)
        last = cum.size - 1
        if k <= last:
            return float(cum[k])
        step = float(cum[-1] - cum[-2]) if last >= 1 else 0.0
        return float(cum[-1]) + (k - last) * step

    def between(self, reference: Reference, n0: int, n1: int) -> float:
        """Reference path length from sample n0 to n1 (m)."""
        return self.at(reference, n1) - self.at(reference, n0)

    def to_end(self, reference: Reference, n: int) -> float:
        """Path length left from sample ``n`` to the reference's last sample (m, >= 0)."""
        cum = self.cum(reference)
        return max(0.0, float(cum[-1]) - self.at(reference, n))


def carrot_index(reference: Reference, n: int, x: float, y: float, distance: float, span: int) -> int:
    """The first sample ``m`` in ``n .. n + span`` whose point is at least ``distance`` m from ``(x, y)``
    (Nav2's look-ahead point on the pruned path: the path starts at the timed point pd(n)); the last of those
    samples when none is that far. Past the reference's end the points are extrapolated.
    """
    last = len(reference) - 1
    stop = n + max(1, span)
    d2 = distance * distance
    m = n
    while m < stop:
        px, py = reference.point(m) if m > last else (reference.xy[m, 0], reference.xy[m, 1])
        if (px - x) ** 2 + (py - y) ** 2 >= d2:
            return m
        m += 1
    return stop


def timed_speed(v_ref: float, along: float, gain: float, v_max: float) -> float:
    """The forward speed that keeps up with a timed reference: ``clip(v_r + gain e_x, 0, v_max)`` (m/s), with
    ``e_x`` (m) the reference point ahead of the robot along its heading. A path follower's "desired speed"
    (Nav2's ``max_linear_vel`` / ``v_linear_max``) replaced by what the timed reference asks [choice]."""
    return min(max(v_ref + gain * along, 0.0), v_max)

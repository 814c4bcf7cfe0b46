"""Pieces shared by the baseline trackers: input checks, robot-frame errors, and the two ways of enforcing limits.

Not public: the baselines' modules re-export what a user needs.
"""

from __future__ import annotations

import math

from boundtrack.control.base import Command, Pose, Status, check_pose, check_reference  # noqa: F401  (re-exported)
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference

#: How limits are enforced on a law's output (see :func:`enforce`).
LIMIT_MODES: tuple[str, ...] = ("clip", "scale")

NAN = float("nan")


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

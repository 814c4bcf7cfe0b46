"""Regulated Pure Pursuit (Macenski et al. 2023; Nav2's ``nav2_regulated_pure_pursuit_controller``) on a timed
reference, with its dynamic-window variant for the acceleration limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

from boundtrack.baselines._common import (
    NAN,
    PathLength,
    carrot_index,
    check_pose,
    check_reference,
    reference_state,
    robot_frame_error,
    timed_speed,
)
from boundtrack.control.base import Command, Pose, SampleOrder, Status
from boundtrack.core.limits import AT_REST
from boundtrack.core.params import Limits, check_finite, check_positive
from boundtrack.core.reference import Reference

#: Below this squared chord (m^2) to the carrot the curvature is 0 (Nav2's threshold).
CARROT_EPS2 = 1e-3
#: |kappa| below this (1/m) is a straight line for the dynamic window (Nav2's threshold).
STRAIGHT_KAPPA = 1e-3
#: How many samples past pd(n) the carrot is searched for.
CARROT_SPAN = 200


@dataclass(frozen=True, slots=True)
class RPPParams:
    """Regulated Pure Pursuit's options; defaults are Nav2's (``nav2_regulated_pure_pursuit_controller``).

    Look-ahead: ``lookahead_dist`` (m) fixed, or, with ``velocity_scaled``, ``|v| lookahead_time`` (s) clamped
    to ``[min_lookahead_dist, max_lookahead_dist]`` (m). Curvature regulation: below the turning radius
    ``min_radius`` (m) the speed is scaled by ``radius / min_radius``, not below ``min_speed`` (m/s). Approach
    regulation: within ``approach_dist`` (m) of the reference's end the speed is scaled by the distance to it
    over ``approach_dist``, not below ``min_approach_speed`` (m/s). Rotate to heading: when the carrot is more
    than ``rotate_min_angle`` (rad) off the heading, turn in place at ``rotate_speed`` (rad/s), slowed so as to
    stop on the heading with ``max_angular_accel``. ``dynamic_window``: choose (v, w) on the line w = kappa v
    inside the window the accelerations ``max_linear_accel`` (m/s^2), ``max_angular_accel`` (rad/s^2) allow
    (the robot's own a_max, alpha_max when given). ``speed_gain`` (1/s): the timed reference's along-track
    correction of the desired speed (:func:`~boundtrack.baselines._common.timed_speed`) [choice].
    """

    lookahead_dist: float = 0.6
    min_lookahead_dist: float = 0.3
    max_lookahead_dist: float = 0.9
    lookahead_time: float = 1.5
    velocity_scaled: bool = True
    min_radius: float = 0.9
    min_speed: float = 0.25
    approach_dist: float = 0.6
    min_approach_speed: float = 0.05
    rotate_to_heading: bool = True
    rotate_min_angle: float = 0.785
    rotate_speed: float = 1.8
    max_linear_accel: float = 2.5
    max_angular_accel: float = 3.2
    dynamic_window: bool = False
    speed_gain: float = 1.0

    def __post_init__(self) -> None:
        for name in ("lookahead_dist", "min_lookahead_dist", "max_lookahead_dist", "lookahead_time", "min_radius",
                     "approach_dist", "rotate_min_angle", "rotate_speed", "max_linear_accel", "max_angular_accel"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("min_speed", "min_approach_speed", "speed_gain"):
            value = check_finite(name, getattr(self, name))
            if value < 0:
                raise ValueError(f"{name}: must be >= 0, got {value}")
        if self.min_lookahead_dist > self.max_lookahead_dist:
            raise ValueError(f"min_lookahead_dist: {self.min_lookahead_dist} > max_lookahead_dist "
                             f"{self.max_lookahead_dist}")


def curvature_regulated(v: float, kappa: float, min_radius: float) -> float:
    """Nav2's curvature heuristic: ``v`` scaled by ``R / min_radius`` when the radius ``R = 1/|kappa|`` is below
    ``min_radius`` (m), i.e. ``v (1 - |R - r_min| / r_min)``; ``v`` otherwise (Macenski et al. 2023, Eq. 4)."""
    if kappa == 0.0:
        return v
    radius = abs(1.0 / kappa)
    return v * radius / min_radius if radius < min_radius else v


def approach_regulated(v: float, remaining: float, distance_to_end: float, approach_dist: float,
                       min_speed: float) -> float:
    """Nav2's approach heuristic: within ``approach_dist`` (m) of path left (``remaining``), ``v`` scaled by the
    straight distance to the end over ``approach_dist``, but not below ``min_speed`` (and never above ``v``)."""
    if remaining >= approach_dist:
        return v
    return min(v, max(v * distance_to_end / approach_dist, min_speed))


def dynamic_window_command(kappa: float, v_reg: float, prev: tuple[float, float], v_max: float, w_max: float,
                           dv: float, dw: float) -> tuple[float, float]:
    """The command on the line ``w = kappa v`` with the largest ``v`` inside the window
    ``[0, v_reg] x [-w_max, w_max]`` intersected with ``prev +- (dv, dw)`` (m/s, rad/s per sample); when the line
    misses the window, the window's corner nearest to it (the largest v among equals). Nav2's dynamic-window
    pure pursuit (forward only); ``dv = dw = inf`` gives ``v = min(v_reg, w_max / |kappa|)``."""
    pv, pw = prev
    v_lo, v_hi = max(pv - dv, 0.0), min(pv + dv, v_max)
    w_lo, w_hi = max(pw - dw, -w_max), min(pw + dw, w_max)
    v_hi = min(v_hi, max(v_reg, 0.0))
    if v_lo > v_hi:  # the regulation asks less than the deceleration allows: the nearest edge
        v_hi = v_lo
    if abs(kappa) < STRAIGHT_KAPPA:
        return v_hi, min(max(0.0, w_lo), w_hi)
    # v range where kappa v is inside [w_lo, w_hi]
    a, b = sorted((w_lo / kappa, w_hi / kappa))
    lo, hi = max(v_lo, a), min(v_hi, b)
    if lo <= hi:
        # hi may be w_hi / kappa, whose product with kappa rounds an ulp past w_hi: kept inside the window the
        # division chose it for (a rounding guard, not a clip: the exact product is inside).
        return hi, min(max(kappa * hi, w_lo), w_hi)
    corners = [(v, w) for v in (v_lo, v_hi) for w in (w_lo, w_hi)]
    return min(corners, key=lambda c: (abs(c[1] - kappa * c[0]), -c[0]))


class RPPController:
    """Regulated Pure Pursuit of the reference's path from the timed point pd(n), its speed kept with it.

    Each sample (Macenski et al. 2023, Nav2's documented algorithm, re-implemented):

    1. look-ahead ``L = clip(|v_prev| lookahead_time, L_min, L_max)`` (``velocity_scaled``) or ``lookahead_dist``;
       the carrot is the first reference sample from pd(n) on at least L from the robot
       (:func:`~boundtrack.baselines._common.carrot_index`); its curvature ``kappa = 2 y_c / |c|^2`` in the
       robot frame;
    2. if the carrot's bearing exceeds ``rotate_min_angle``: rotate in place, ``w = +-rotate_speed`` within the
       angular acceleration of one sample and ``sqrt(2 alpha |bearing|)`` (so as to stop on it), ``v = 0``;
    3. else the desired speed is what the timed reference asks (:func:`~boundtrack.baselines._common.timed_speed`,
       in place of Nav2's constant ``max_linear_vel``), regulated by curvature
       (:func:`curvature_regulated`, floored at ``min_speed``) and by the approach to the end
       (:func:`approach_regulated`); then (v, w) on ``w = kappa v`` by :func:`dynamic_window_command`, with the
       accelerations when ``dynamic_window`` and with |v| <= v_max, |w| <= w_max always.

    The limits are held by that regulation rule (a command on the pursued arc, slowed until |w| fits), not by a
    clip; status ``clipped`` when the bounds (not the heuristics) changed the command, else ``free``.
    ``v_cmd, w_cmd`` are the regulated speed and ``kappa`` times it; ``kv``/``kw`` are NaN.

    Source: S. Macenski, S. Singh, F. Martin, J. Gines, "Regulated pure pursuit for robot path tracking",
    Autonomous Robots 47 (2023) 685-694; Nav2 ``nav2_regulated_pure_pursuit_controller`` documentation and its
    dynamic-window variant (Ohnishi et al., "Dynamic window pure pursuit", in Nav2). The timed desired speed is
    our addition [choice]: Nav2 follows a path at a set speed, the comparison's references are timed.

    Parameters
    ----------
    limits : bounds |v| <= v_max (m/s), |w| <= w_max (rad/s); a_max, alpha_max set in them replace the
        params' accelerations.
    sample_time : T0, s.
    params : :class:`RPPParams`.
    """

    def __init__(self, limits: Limits, sample_time: float, *, params: RPPParams = RPPParams(),
                 name: str = "rpp") -> None:
        self.limits = limits
        self.sample_time = check_positive("sample_time", sample_time)
        self._order = SampleOrder()
        self.params = params
        self.name = name
        a = params.max_linear_accel if limits.a_max is None else limits.a_max
        alpha = params.max_angular_accel if limits.alpha_max is None else limits.alpha_max
        self._alpha = alpha
        self._dv = a * self.sample_time if params.dynamic_window else math.inf
        self._dw = alpha * self.sample_time if params.dynamic_window else math.inf
        self._length = PathLength()
        self._prev = AT_REST

    def reset(self) -> None:
        """Back at rest; forget the cached path length."""
        self._order.reset()
        self._prev = AT_REST
        self._length = PathLength()

    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """Command for sample ``n`` with the robot at ``pose`` (x m, y m, theta rad)."""
        self._order.check(reference, n)
        check_reference(reference, self.sample_time)
        x, y, th = check_pose(pose)
        n = int(n)
        p, lim, t0 = self.params, self.limits, self.sample_time
        pv, pw = self._prev
        dist = (min(max(abs(pv) * p.lookahead_time, p.min_lookahead_dist), p.max_lookahead_dist)
                if p.velocity_scaled else p.lookahead_dist)
        m = carrot_index(reference, n, x, y, dist, CARROT_SPAN)
        cx_w, cy_w = reference.point(m)
        c, s = math.cos(th), math.sin(th)
        dx, dy = cx_w - x, cy_w - y
        cx, cy = c * dx + s * dy, -s * dx + c * dy
        chord2 = cx * cx + cy * cy
        kappa = 2.0 * cy / chord2 if chord2 > CARROT_EPS2 else 0.0
        bearing = math.atan2(cy, cx)
        if p.rotate_to_heading and abs(bearing) > p.rotate_min_angle:
            sign = 1.0 if bearing > 0 else -1.0
            w_law = sign * p.rotate_speed
            w_law = min(max(w_law, pw - self._alpha * t0), pw + self._alpha * t0)
            stop = math.sqrt(2.0 * self._alpha * abs(bearing))
            if abs(w_law) > stop:
                w_law = sign * stop
            v_law = 0.0
            v = min(max(v_law, pv - self._dv), pv + self._dv, lim.v_max)
            w = min(max(w_law, pw - self._dw, -lim.w_max), pw + self._dw, lim.w_max)
        else:
            xd, yd, thd, vr, _ = reference_state(reference, n)
            ex, _, _ = robot_frame_error(x, y, th, xd, yd, thd)
            v_des = timed_speed(vr, ex, p.speed_gain, lim.v_max)
            v_reg = max(curvature_regulated(v_des, kappa, p.min_radius), min(p.min_speed, v_des))
            last = len(reference) - 1
            end_x, end_y = reference.xy[last]
            v_reg = approach_regulated(v_reg, self._length.to_end(reference, n), math.hypot(end_x - x, end_y - y),
                                       p.approach_dist, p.min_approach_speed)
            v_law, w_law = v_reg, kappa * v_reg
            v, w = dynamic_window_command(kappa, v_reg, (pv, pw), lim.v_max, lim.w_max, self._dv, self._dw)
        self._prev = (v, w)
        moved = abs(v - v_law) > 1e-12 or abs(w - w_law) > 1e-12
        return Command(v, w, v_law, w_law, NAN, NAN, Status.CLIPPED if moved else Status.FREE)

"""The Graceful controller (Park & Kuipers 2011; Nav2's ``nav2_graceful_controller``) on a timed reference."""

from __future__ import annotations

import math
from dataclasses import dataclass

from boundtrack.baselines._common import (
    NAN,
    carrot_index,
    check_pose,
    check_reference,
    reference_state,
    robot_frame_error,
    timed_speed,
)
from boundtrack.control.base import Command, Pose, SampleOrder, Status
from boundtrack.core.params import Limits, check_finite, check_positive
from boundtrack.core.reference import Reference

#: How many samples past pd(n) the motion target is searched for.
TARGET_SPAN = 200
#: Below this distance (m) to the target the law is singular: drive straight at the slowed speed.
R_EPS = 1e-9


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class GracefulParams:
    """The Graceful controller's options; defaults are Nav2's (``nav2_graceful_controller``).

    ``k_phi``, ``k_delta`` (dimensionless): the gains of the control law (:func:`graceful_curvature`);
    ``beta`` (m^lambda), ``lambda_`` (dimensionless): the curvature-dependent speed
    ``v = v_max / (1 + beta |kappa|^lambda)``; ``v_linear_min`` (m/s): the speed's floor;
    ``slowdown_radius`` (m): ``v <= v_max r / slowdown_radius`` near the target; ``deceleration_max`` (m/s^2):
    ``v <= sqrt(2 r decel)``; ``min_lookahead``, ``max_lookahead`` (m): the motion target's distance;
    ``initial_rotation`` with ``initial_rotation_tolerance`` (rad), ``rotation_scaling_factor``,
    ``v_angular_min_in_place`` (rad/s): the in-place turn towards the target at the start of a run.
    ``speed_gain`` (1/s): the timed reference's along-track correction of ``v_max`` [choice].
    """

    k_phi: float = 2.0
    k_delta: float = 1.0
    beta: float = 0.4
    lambda_: float = 2.0
    v_linear_min: float = 0.1
    slowdown_radius: float = 1.5
    deceleration_max: float = 2.5
    min_lookahead: float = 0.25
    max_lookahead: float = 1.0
    initial_rotation: bool = True
    initial_rotation_tolerance: float = 0.75
    rotation_scaling_factor: float = 0.5
    v_angular_min_in_place: float = 0.25
    speed_gain: float = 1.0

    def __post_init__(self) -> None:
        for name in ("k_phi", "k_delta", "lambda_", "slowdown_radius", "deceleration_max", "min_lookahead",
                     "max_lookahead", "initial_rotation_tolerance", "rotation_scaling_factor"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("beta", "v_linear_min", "v_angular_min_in_place", "speed_gain"):
            value = check_finite(name, getattr(self, name))
            if value < 0:
                raise ValueError(f"{name}: must be >= 0, got {value}")
        if self.min_lookahead > self.max_lookahead:
            raise ValueError(f"min_lookahead: {self.min_lookahead} > max_lookahead {self.max_lookahead}")


def ego_polar(x: float, y: float, th: float, tx: float, ty: float, tth: float) -> tuple[float, float, float]:
    """Park & Kuipers' egocentric polar coordinates ``(r m, phi rad, delta rad)`` of the target pose
    ``(tx, ty, tth)`` seen from the robot ``(x, y, th)``: ``r`` the distance, ``phi`` the target's orientation
    and ``delta`` the robot's, both relative to the line of sight from the robot to the target."""
    dx, dy = tx - x, ty - y
    los = math.atan2(-dy, dx)
    return math.hypot(dx, dy), _wrap(tth + los), _wrap(th + los)


def graceful_curvature(r: float, phi: float, delta: float, k_phi: float, k_delta: float) -> float:
    """Park & Kuipers 2011, Eq. 13: the curvature (1/m) of the smooth path to the target::

        kappa = -1/r [ k_delta (delta - atan(-k_phi phi)) + (1 + k_phi / (1 + (k_phi phi)^2)) sin(delta) ]
    """
    prop = k_delta * (delta - math.atan(-k_phi * phi))
    feedback = (1.0 + k_phi / (1.0 + (k_phi * phi) ** 2)) * math.sin(delta)
    return -(prop + feedback) / r


def graceful_speed(kappa: float, r: float, v_max: float, p: GracefulParams) -> float:
    """The curvature-dependent speed (Park & Kuipers 2011, Eq. 16), slowed near the target and within the
    deceleration, clamped to ``[v_linear_min, v_max]`` (m/s)::

        v = min(v_max / (1 + beta |kappa|^lambda), v_max r / slowdown_radius, sqrt(2 r decel_max))
    """
    v = v_max / (1.0 + p.beta * abs(kappa) ** p.lambda_)
    v = min(v, v_max * r / p.slowdown_radius, math.sqrt(2.0 * r * p.deceleration_max))
    return min(max(v, min(p.v_linear_min, v_max)), v_max)


def graceful_limit(kappa: float, v: float, w_max: float) -> tuple[float, float]:
    """Nav2's explicit limit rule: ``w = kappa v`` clamped to ``[-w_max, w_max]``, then ``v = w / kappa`` so the
    command stays on the curve (``v`` unchanged when ``kappa = 0``)."""
    w = min(max(kappa * v, -w_max), w_max)
    return (w / kappa if kappa != 0.0 else v), w


class GracefulController:
    """Park & Kuipers' smooth control law towards a motion target on the reference, speed from its curvature.

    Each sample: the motion target is the first reference sample from pd(n) on at least ``max_lookahead`` m
    from the robot (Nav2 takes the path pose at ``max_lookahead``), with the reference's heading there; its
    egocentric polar coordinates (:func:`ego_polar`) give the curvature (:func:`graceful_curvature`) and the
    speed (:func:`graceful_speed`) with ``v_max`` what the timed reference asks
    (:func:`~boundtrack.baselines._common.timed_speed`, in place of Nav2's constant ``v_linear_max``); the
    limits are held by the explicit rule :func:`graceful_limit`. At the start of a run, while the target is more
    than ``initial_rotation_tolerance`` off the heading, the robot first turns in place at
    ``rotation_scaling_factor * bearing * w_max`` (at least ``v_angular_min_in_place``, at most ``w_max``).
    ``v_cmd, w_cmd``: the law before the limit rule; ``kv``/``kw`` NaN; status ``clipped`` when the rule moved it.

    Source: J. J. Park, B. Kuipers, "A smooth control law for graceful motion of differential wheeled mobile
    robots in 2D environment", IEEE ICRA 2011, pp. 4896-4902; Nav2 ``nav2_graceful_controller`` documentation
    (parameters and their defaults). The timed speed is our addition [choice].

    Parameters
    ----------
    limits : bounds |v| <= v_max (m/s), |w| <= w_max (rad/s).
    sample_time : T0, s.
    params : :class:`GracefulParams`.
    """

    def __init__(self, limits: Limits, sample_time: float, *, params: GracefulParams = GracefulParams(),
                 name: str = "graceful") -> None:
        self.limits = limits
        self.sample_time = check_positive("sample_time", sample_time)
        self._order = SampleOrder()
        self.params = params
        self.name = name
        self._rotating = params.initial_rotation

    def reset(self) -> None:
        """A new run starts with the initial rotation again."""
        self._order.reset()
        self._rotating = self.params.initial_rotation

    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """Command for sample ``n`` with the robot at ``pose`` (x m, y m, theta rad)."""
        self._order.check(reference, n)
        check_reference(reference, self.sample_time)
        x, y, th = check_pose(pose)
        n = int(n)
        p, lim = self.params, self.limits
        m = carrot_index(reference, n, x, y, p.max_lookahead, TARGET_SPAN)
        tx, ty = reference.point(m)
        tth = float(reference.theta[min(m, len(reference) - 1)])
        r, phi, delta = ego_polar(x, y, th, tx, ty, tth)
        if self._rotating:
            bearing = -delta
            if abs(bearing) < p.initial_rotation_tolerance:
                self._rotating = False
            else:
                w_law = p.rotation_scaling_factor * bearing * lim.w_max
                w_law = math.copysign(max(abs(w_law), p.v_angular_min_in_place), bearing)
                w = min(max(w_law, -lim.w_max), lim.w_max)
                return Command(0.0, w, 0.0, w_law, NAN, NAN, Status.CLIPPED if w != w_law else Status.FREE)
        xd, yd, thd, vr, _ = reference_state(reference, n)
        ex, _, _ = robot_frame_error(x, y, th, xd, yd, thd)
        v_top = timed_speed(vr, ex, p.speed_gain, lim.v_max)
        if r < R_EPS:
            return Command(0.0, 0.0, 0.0, 0.0, NAN, NAN, Status.FREE)
        kappa = graceful_curvature(r, phi, delta, p.k_phi, p.k_delta)
        v_law = graceful_speed(kappa, r, v_top, p)
        w_law = kappa * v_law
        v, w = graceful_limit(kappa, v_law, lim.w_max)
        v = min(v, lim.v_max)
        status = Status.CLIPPED if (v != v_law or w != w_law) else Status.FREE
        return Command(v, w, v_law, w_law, NAN, NAN, status)

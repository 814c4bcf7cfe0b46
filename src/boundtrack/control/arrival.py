"""What the constrained controller does after its reference ends: drive to the last point and stop there.

Past the last sample N-1 a reference with ``end = "hold"`` is one standing point with zero feed-forward. The
tracking law of Eq. 11 is not made for that: with ``d = pd(n+1) - pd(n) = 0`` it has ``Delta = (1 - kv) e``, so
its speed and its turn towards the point both scale with ``1 - kv``. A robot that reaches the end at the
reference's speed passes the point (the law's look-ahead at the last sample continues the last step), the
point is then behind it, and the turn back asks more than ``w_max`` at every ``kv < 1``: the gain NLP answers with
``kv -> 1``, i.e. ``V = W = 0`` wherever the robot happens to be, after the paper's speed law (which drives
forwards whatever the heading) has carried it away from the point while it turned. No smooth time-invariant
feedback of a unicycle's pose can bring it to rest at a point anyway (Brockett's condition), so stopping is a
decision with a hysteresis, not a law's equilibrium.

:class:`Arrival` makes that decision. From the first sample past the end it sends, sample by sample:

* ``approach`` — towards the last point ``g``: with ``e = g - p``, ``d = |e|`` and ``alpha`` the bearing of
  ``e`` from the heading (from the robot's back while it drives backwards, ``direction = "reverse"``)::

      V = min(K_V d cos(alpha), d cos(alpha) / T0, v_brake(d cos(alpha)), v_max)   (0 where cos(alpha) <= 0)
      W = sign(alpha) min(K_W |alpha|, |alpha| / T0, w_brake(|alpha|), w_max)

  where ``v_brake(s)`` is the largest speed from which braking at ``a_max`` stops within ``s`` (the robot
  stops at the point, not past it) and ``w_brake`` the same for the heading at ``alpha_max``. A point behind
  a forward-only robot makes it brake and turn in place. ``K_W > K_V`` makes the pair converge (the polar
  form of the unicycle: ``alpha' = -K_W alpha + K_V sin(alpha) cos(alpha)``).
* the rest point is captured when the point where the robot would come to rest, braking at ``a_max`` from its
  last command along its heading, is within ``goal_tolerance`` of ``g`` (less a tenth of the braking distance,
  for velocity errors; without ``a_max`` the robot stops where it is): from then on it brakes to
  ``V = W = 0`` (and, with ``goal_heading``, first turns in place to the reference's last heading until
  within ``heading_tolerance``);
* ``arrived`` — ``V = W = 0`` exactly, for as long as the robot stays within ``restart_tolerance`` of ``g``
  (noise and drift never restart it); pushed beyond it, the robot approaches again.

Every command is inside the controller's limits: ``|V| <= v_max``, ``|W| <= w_max``, ``V >= 0`` for a
forward-only controller, and with robot limits ``|V - V(n-1)| <= a_max T0``, ``|W - W(n-1)| <= alpha_max T0``
and ``|V| + |W| b / 2 <= wheel_speed_max`` from the command sent at n-1 (:func:`limit_command`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from boundtrack.control.base import Status
from boundtrack.core.angles import TWO_PI
from boundtrack.core.law import choose_backward
from boundtrack.core.limits import SampleSteps, pull_inside_wheels, rate_limit
from boundtrack.core.params import GOAL_TOLERANCE, HEADING_TOLERANCE, RESTART_TOLERANCE, Limits, check_positive

#: Gains of the approach (1/s): speed per metre of distance, turn rate per radian of bearing (K_W > K_V).
K_V = 1.0
K_W = 3.0


APPROACH, ARRIVED, TURN = Status.APPROACH, Status.ARRIVED, Status.TURN

_PI = math.pi


def _wrap(a: float) -> float:
    return (a + _PI) % TWO_PI - _PI


@dataclass(frozen=True, slots=True)
class ArrivalSettings:
    """When the controller counts as arrived at the end of its reference.

    ``goal_tolerance`` (m): it stops once it can come to rest this close to the last point;
    ``restart_tolerance`` (m, > goal_tolerance): it stays stopped until pushed further than this from it;
    ``goal_heading``: also turn in place to the reference's last heading, to within ``heading_tolerance`` (rad).
    """

    goal_tolerance: float = GOAL_TOLERANCE
    restart_tolerance: float = RESTART_TOLERANCE
    goal_heading: bool = False
    heading_tolerance: float = HEADING_TOLERANCE

    def __post_init__(self) -> None:
        for name in ("goal_tolerance", "restart_tolerance", "heading_tolerance"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        if self.restart_tolerance <= self.goal_tolerance:
            raise ValueError(f"restart_tolerance: must be > goal_tolerance ({self.goal_tolerance} m), "
                             f"got {self.restart_tolerance} m")
        if self.heading_tolerance >= _PI:
            raise ValueError(f"heading_tolerance: must be < pi rad, got {self.heading_tolerance}")
        object.__setattr__(self, "goal_heading", bool(self.goal_heading))


def braking_speed(distance: float, rate: float | None, sample_time: float) -> float:
    """The largest speed (m/s or rad/s) from which braking by ``rate T0`` per sample (``rate`` in m/s^2 or
    rad/s^2; None or ``inf``: no limit, infinite) stops within ``distance`` (m or rad, >= 0).

    Braking from v at ``a = rate`` covers ``T0 (v + (v - a T0) + ...) <= v^2 / (2 a) + v T0 / 2``; the speed
    returned makes that equal to ``distance``.
    """
    return _braking(distance, math.inf if rate is None else rate, sample_time)


def _braking(distance: float, rate: float, sample_time: float) -> float:
    if rate == math.inf:
        return math.inf
    h = 0.5 * sample_time
    return rate * (math.sqrt(h * h + 2.0 * distance / rate) - h)


def stopping_distance(speed: float, rate: float | None, sample_time: float) -> float:
    """How far (m or rad) the robot goes after a command of ``|speed|`` (already applied) while the next ones
    brake by ``rate T0`` per sample to 0: ``T0 sum_j max(|speed| - j rate T0, 0)``, j >= 1 (exact on the Euler
    model for the ramp :func:`limit_command` sends); 0 without a rate limit (None or ``inf``)."""
    return _stopping(speed, math.inf if rate is None else rate, sample_time)


def _stopping(speed: float, rate: float, sample_time: float) -> float:
    s = abs(speed)
    if rate == math.inf or s == 0.0:
        return 0.0
    dv = rate * sample_time
    k = math.floor(s / dv)  # the next commands s - dv, ..., s - k dv are >= 0; then 0
    return sample_time * (k * s - 0.5 * k * (k + 1) * dv)


def clamp_command(v: float, w: float, v_prev: float, w_prev: float, v_max: float, w_max: float, dv: float,
                  dw: float, u: float, half_track: float, v_low: float) -> tuple[float, float]:
    """:func:`limit_command` on floats: the rate box ``dv, dw`` (m/s, rad/s per sample) and the wheel limit ``u``
    (m/s, half track m) ``inf`` when off (then they change nothing)."""
    v = min(max(v, v_low), v_max)
    w = min(max(w, -w_max), w_max)
    v, w = rate_limit(v_prev, w_prev, v, w, dv, dw)
    return pull_inside_wheels(v_prev, w_prev, v, w, u, half_track)


def limit_command(v: float, w: float, v_prev: float, w_prev: float, limits: Limits,
                  robot: SampleSteps | None, v_low: float) -> tuple[float, float]:
    """``(v, w)`` moved into the limits: ``v in [v_low, v_max]``, ``|w| <= w_max``; with ``robot`` the rate
    box around ``(v_prev, w_prev)`` (a_max, alpha_max) and then the wheel diamond, pulled back along the
    segment from ``(v_prev, w_prev)`` (:func:`boundtrack.core.limits.pull_inside_wheels`), which keeps the box.
    ``(0, 0)`` asked for is sent as ``0.0`` exactly once the box contains it."""
    st = _NO_STEPS if robot is None else robot
    return clamp_command(v, w, v_prev, w_prev, limits.v_max, limits.w_max, st.dv, st.dw, st.u, st.half_track,
                         v_low)


_NO_STEPS = SampleSteps(math.inf, math.inf, math.inf, 0.0)


def turn_command(heading: float, target: float, v_prev: float, w_prev: float, v_max: float, w_max: float,
                 dv: float, dw: float, u: float, half_track: float, sample_time: float, reverse: bool
                 ) -> tuple[float, float, float]:
    """:func:`turn_in_place` on floats (the robot limits as in :func:`clamp_command`)."""
    w_want = _wrap(target - heading) / sample_time
    v, w = clamp_command(0.0, w_want, v_prev, w_prev, v_max, w_max, dv, dw, u, half_track,
                         -v_max if reverse else 0.0)
    return v, w, w_want


def turn_in_place(heading: float, target: float, v_prev: float, w_prev: float, limits: Limits,
                  robot: SampleSteps | None, sample_time: float, *, reverse: bool) -> tuple[float, float, float]:
    """``(v, w, w_want)``: the command that turns a robot at ``heading`` (rad) in place towards ``target``
    (rad) in one sample, ``V = 0`` and ``W = wrap(target - heading) / T0`` (``w_want``, rad/s), moved into
    every limit by :func:`limit_command` from the command ``(v_prev, w_prev)`` sent at n-1 (``reverse``: V
    may be negative while braking). ``v`` is ``0.0`` exactly once the rate box holds it."""
    st = _NO_STEPS if robot is None else robot
    return turn_command(heading, target, v_prev, w_prev, limits.v_max, limits.w_max, st.dv, st.dw, st.u,
                        st.half_track, sample_time, reverse)


def _turn_rate(alpha: float, alpha_max: float, sample_time: float) -> float:
    """The turn rate (rad/s) towards a heading ``alpha`` rad away, braked to stop on it (``alpha_max`` inf:
    no limit)."""
    mag = abs(alpha)
    return math.copysign(min(K_W * mag, mag / sample_time, _braking(mag, alpha_max, sample_time)), alpha)


#: The arrival's state, three floats: captured (0/1), arrived (0/1), the driving direction of the previous
#: approach sample (-1: none yet, 0: forwards, 1: backwards).
ARRIVAL_RESET = (0.0, 0.0, -1.0)


def arrive(x: float, y: float, th: float, gx: float, gy: float, gth: float, v_prev: float, w_prev: float,
           captured: float, arrived: float, backward_prev: float, goal_tolerance: float, restart_tolerance: float,
           goal_heading: bool, heading_tolerance: float, v_max: float, w_max: float, a_max: float,
           alpha_max: float, dv: float, dw: float, u: float, half_track: float, sample_time: float, reverse: bool
           ) -> tuple[float, float, float, float, bool, float, float, float]:
    """One sample of the arrival (module docstring) on floats: the robot at ``(x, y, th)`` (m, m, rad), the
    last point and heading ``(gx, gy, gth)``, the command sent at n-1 ``(v_prev, w_prev)``, the state
    (:data:`ARRIVAL_RESET` at the start), the settings, the bounds, the robot limits (``inf`` when off: ``a_max``
    m/s^2, ``alpha_max`` rad/s^2, their steps ``dv, dw`` per sample, the wheel limit ``u`` m/s with the half
    track m), T0 s and whether V may be negative.

    Returns ``(v, w, v_want, w_want, at_rest, captured, arrived, backward_prev)``: the command, the one asked
    before the limits, whether it is the rest (status ``arrived``, else ``approach``), and the new state.
    """
    ex, ey = gx - x, gy - y
    d = float(np.hypot(ex, ey))  # the C library's hypot, as compiled code has it (math.hypot rounds otherwise)
    if d > restart_tolerance:
        captured = arrived = 0.0
    if arrived != 0.0:
        return 0.0, 0.0, 0.0, 0.0, True, captured, arrived, backward_prev
    if captured == 0.0:
        reach = _stopping(v_prev, a_max, sample_time)
        sx = x + math.copysign(reach, v_prev) * math.cos(th)
        sy = y + math.copysign(reach, v_prev) * math.sin(th)
        # A tenth of the braking distance spare: the robot still stops inside with 10 % velocity error.
        captured = 1.0 if float(np.hypot(gx - sx, gy - sy)) + 0.1 * reach <= goal_tolerance else 0.0
    if captured != 0.0:
        v_want = 0.0
        off = _wrap(gth - th) if goal_heading else 0.0
        w_want = _turn_rate(off, alpha_max, sample_time) if abs(off) > heading_tolerance else 0.0
    else:
        backward = False
        if reverse:
            if backward_prev < 0.0:
                backward = choose_backward(x, y, th, gx, gy, gx, gy, 1.0, None)
            else:
                backward = choose_backward(x, y, th, gx, gy, gx, gy, 1.0, backward_prev > 0.0)
            backward_prev = 1.0 if backward else 0.0
        alpha = _wrap(math.atan2(ey, ex) - th - (_PI if backward else 0.0))
        along = d * math.cos(alpha)
        speed = 0.0 if along <= 0.0 else min(K_V * along, along / sample_time, _braking(along, a_max, sample_time))
        v_want = -speed if backward else speed
        w_want = _turn_rate(alpha, alpha_max, sample_time)
    v, w = clamp_command(v_want, w_want, v_prev, w_prev, v_max, w_max, dv, dw, u, half_track,
                         -v_max if reverse else 0.0)
    if captured != 0.0 and v == 0.0 and w == 0.0 and w_want == 0.0:
        return 0.0, 0.0, v_want, w_want, True, captured, 1.0, backward_prev
    return v, w, v_want, w_want, False, captured, arrived, backward_prev


class Arrival:
    """The state of the arrival at one reference's last point (see the module docstring): :func:`arrive`
    with its state kept between samples.

    ``limits``: the bounds of the commands; ``robot``: the robot limits (a_max, alpha_max, wheel speeds) or
    None; ``reverse``: the robot may drive backwards (``direction = "reverse"``).
    """

    def __init__(self, settings: ArrivalSettings, limits: Limits, robot: Limits | None,
                 sample_time: float, *, reverse: bool) -> None:
        self.settings = settings
        self.limits = limits
        self.robot = robot
        steps = _NO_STEPS if robot is None else SampleSteps.of(robot, sample_time)
        inf = math.inf
        a_max = inf if robot is None or robot.a_max is None else robot.a_max
        alpha_max = inf if robot is None or robot.alpha_max is None else robot.alpha_max
        self._fixed: tuple[Any, ...] = (settings.goal_tolerance, settings.restart_tolerance, settings.goal_heading,
                       settings.heading_tolerance, limits.v_max, limits.w_max, a_max, alpha_max, steps.dv,
                       steps.dw, steps.u, steps.half_track, sample_time, reverse)
        self.sample_time = sample_time
        self.reverse = reverse
        self.reset()

    def reset(self) -> None:
        """Forget the arrival (a new reference, or a new run)."""
        self._state = ARRIVAL_RESET

    @property
    def captured(self) -> bool:
        """The rest point is within the goal tolerance: braking to rest."""
        return self._state[0] != 0.0

    @property
    def arrived(self) -> bool:
        """At rest: V = W = 0 sent."""
        return self._state[1] != 0.0

    def step(self, pose: tuple[float, float, float], goal: tuple[float, float, float], v_prev: float,
             w_prev: float) -> tuple[float, float, float, float, str]:
        """``(v, w, v_want, w_want, status)`` at ``pose`` (m, m, rad) for the last point and heading ``goal``,
        the command sent at n-1 being ``(v_prev, w_prev)``; ``v_want, w_want`` are before the limits."""
        v, w, v_want, w_want, rest, *state = arrive(*pose, *goal, v_prev, w_prev, *self._state, *self._fixed)
        self._state = (state[0], state[1], state[2])
        return v, w, v_want, w_want, ARRIVED if rest else APPROACH


#: The arrival's numerics on floats, which numba compiles into the batched engine
#: (:func:`boundtrack.control.sample.jitable`).
JITABLE = (arrive, turn_command, clamp_command, _braking, _stopping, _turn_rate, _wrap)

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

from boundtrack.control.base import Status
from boundtrack.core.angles import TWO_PI
from boundtrack.core.law import choose_backward
from boundtrack.core.limits import SampleSteps, pull_inside_wheels, rate_limit
from boundtrack.core.params import Limits, check_positive

#: Gains of the approach (1/s): speed per metre of distance, turn rate per radian of bearing (K_W > K_V).
K_V = 1.0
K_W = 3.0

#: Defaults of the arrival options (m, m, rad).
GOAL_TOLERANCE = 0.05
RESTART_TOLERANCE = 0.15
HEADING_TOLERANCE = 0.05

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
    rad/s^2; None: no limit, infinite) stops within ``distance`` (m or rad, >= 0).

    Braking from v at ``a = rate`` covers ``T0 (v + (v - a T0) + ...) <= v^2 / (2 a) + v T0 / 2``; the speed
    returned makes that equal to ``distance``.
    """
    if rate is None:
        return math.inf
    h = 0.5 * sample_time
    return rate * (math.sqrt(h * h + 2.0 * distance / rate) - h)


def stopping_distance(speed: float, rate: float | None, sample_time: float) -> float:
    """How far (m or rad) the robot goes after a command of ``|speed|`` (already applied) while the next ones
    brake by ``rate T0`` per sample to 0: ``T0 sum_j max(|speed| - j rate T0, 0)``, j >= 1 (exact on the Euler
    model for the ramp :func:`limit_command` sends); 0 without a rate limit."""
    s = abs(speed)
    if rate is None or s == 0.0:
        return 0.0
    dv = rate * sample_time
    k = math.floor(s / dv)  # the next commands s - dv, ..., s - k dv are >= 0; then 0
    return sample_time * (k * s - 0.5 * k * (k + 1) * dv)


def limit_command(v: float, w: float, v_prev: float, w_prev: float, limits: Limits,
                  robot: SampleSteps | None, v_low: float) -> tuple[float, float]:
    """``(v, w)`` moved into the limits: ``v in [v_low, v_max]``, ``|w| <= w_max``; with ``robot`` the rate
    box around ``(v_prev, w_prev)`` (a_max, alpha_max) and then the wheel diamond, pulled back along the
    segment from ``(v_prev, w_prev)`` (:func:`boundtrack.core.limits.pull_inside_wheels`), which keeps the box.
    ``(0, 0)`` asked for is sent as ``0.0`` exactly once the box contains it."""
    v = min(max(v, v_low), limits.v_max)
    w = min(max(w, -limits.w_max), limits.w_max)
    if robot is None:
        return v, w
    v, w = rate_limit(v_prev, w_prev, v, w, robot.dv, robot.dw)
    return pull_inside_wheels(v_prev, w_prev, v, w, robot.u, robot.half_track)


def turn_in_place(heading: float, target: float, v_prev: float, w_prev: float, limits: Limits,
                  robot: SampleSteps | None, sample_time: float, *, reverse: bool) -> tuple[float, float, float]:
    """``(v, w, w_want)``: the command that turns a robot at ``heading`` (rad) in place towards ``target``
    (rad) in one sample, ``V = 0`` and ``W = wrap(target - heading) / T0`` (``w_want``, rad/s), moved into
    every limit by :func:`limit_command` from the command ``(v_prev, w_prev)`` sent at n-1 (``reverse``: V
    may be negative while braking). ``v`` is ``0.0`` exactly once the rate box holds it."""
    w_want = _wrap(target - heading) / sample_time
    v, w = limit_command(0.0, w_want, v_prev, w_prev, limits, robot, -limits.v_max if reverse else 0.0)
    return v, w, w_want


class Arrival:
    """The state of the arrival at one reference's last point (see the module docstring).

    ``limits``: the bounds of the commands; ``robot``: the robot limits (a_max, alpha_max, wheel speeds) or
    None; ``reverse``: the robot may drive backwards (``direction = "reverse"``).
    """

    def __init__(self, settings: ArrivalSettings, limits: Limits, robot: Limits | None,
                 sample_time: float, *, reverse: bool) -> None:
        self.settings = settings
        self.limits = limits
        self.robot = robot
        self._steps = None if robot is None else SampleSteps.of(robot, sample_time)
        self.sample_time = sample_time
        self.reverse = reverse
        self.reset()

    def reset(self) -> None:
        """Forget the arrival (a new reference, or a new run)."""
        self.captured = False  # the rest point is within the goal tolerance: braking to rest
        self.arrived = False  # at rest: V = W = 0 sent
        self._backward: bool | None = None

    def step(self, pose: tuple[float, float, float], goal: tuple[float, float, float], v_prev: float,
             w_prev: float) -> tuple[float, float, float, float, str]:
        """``(v, w, v_want, w_want, status)`` at ``pose`` (m, m, rad) for the last point and heading ``goal``,
        the command sent at n-1 being ``(v_prev, w_prev)``; ``v_want, w_want`` are before the limits."""
        st, t0, lim = self.settings, self.sample_time, self.limits
        x, y, th = pose
        gx, gy, gth = goal
        ex, ey = gx - x, gy - y
        d = math.hypot(ex, ey)
        if d > st.restart_tolerance:
            self.captured = self.arrived = False
        if self.arrived:
            return 0.0, 0.0, 0.0, 0.0, ARRIVED
        robot = self.robot
        a_max = None if robot is None else robot.a_max
        alpha_max = None if robot is None else robot.alpha_max
        if not self.captured:
            reach = stopping_distance(v_prev, a_max, t0)
            sx = x + math.copysign(reach, v_prev) * math.cos(th)
            sy = y + math.copysign(reach, v_prev) * math.sin(th)
            # A tenth of the braking distance spare: the robot still stops inside with 10 % velocity error.
            self.captured = math.hypot(gx - sx, gy - sy) + 0.1 * reach <= st.goal_tolerance
        if self.captured:
            v_want = 0.0
            off = _wrap(gth - th) if st.goal_heading else 0.0
            w_want = self._turn(off, alpha_max) if abs(off) > st.heading_tolerance else 0.0
        else:
            backward = False
            if self.reverse:
                backward = choose_backward(x, y, th, gx, gy, gx, gy, 1.0, self._backward)
                self._backward = backward
            alpha = _wrap(math.atan2(ey, ex) - th - (_PI if backward else 0.0))
            along = d * math.cos(alpha)
            speed = 0.0 if along <= 0.0 else min(K_V * along, along / t0, braking_speed(along, a_max, t0))
            v_want = -speed if backward else speed
            w_want = self._turn(alpha, alpha_max)
        v_low = -lim.v_max if self.reverse else 0.0
        v, w = limit_command(v_want, w_want, v_prev, w_prev, lim, self._steps, v_low)
        if self.captured and v == 0.0 and w == 0.0 and w_want == 0.0:
            self.arrived = True
            return 0.0, 0.0, v_want, w_want, ARRIVED
        return v, w, v_want, w_want, APPROACH

    def _turn(self, alpha: float, alpha_max: float | None) -> float:
        """The turn rate (rad/s) towards a heading ``alpha`` rad away, braked to stop on it."""
        mag = abs(alpha)
        return math.copysign(min(K_W * mag, mag / self.sample_time, braking_speed(mag, alpha_max,
                                                                                  self.sample_time)), alpha)

"""Plants: the robot being controlled in simulation.

Each plant maps a state and the velocities *applied* over one sample (zero-order hold) to the next state.
A state is a tuple of floats whose first three entries are the pose ``(x m, y m, theta rad)``; the Pioneer
model adds its measured velocities ``(u m/s, omega rad/s)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from boundtrack.core.limits import AT_REST, SampleSteps, pull_inside_wheels, rate_limit, wheel_scale
from boundtrack.core.params import Limits, check_positive
from boundtrack.core.unicycle import ARC_EPS as ARC_EPS  # re-exported: the plants' steps are the model's
from boundtrack.core.unicycle import arc_step, euler_step

State = tuple[float, ...]

# The plants' steps on plain floats: the methods below call them, and so does the batched engine
# (boundtrack.sim.batch, which compiles them with numba): one implementation of each. The unicycle's two are the
# model's own (boundtrack.core.unicycle), which the controller's floor planning predicts with too.


#: The Pioneer model's RK4 step (s) unless given.
PIONEER_INNER_STEP = 0.005


def pioneer_steps(sample_time: float, inner_step: float) -> int:
    """The RK4 steps of one sample of :class:`PioneerPlant`: ``T0 / inner_step`` rounded (at least 1)."""
    return max(1, int(round(sample_time / inner_step)))


def pioneer_rates(th: float, u: float, om: float, v: float, w: float, t1: float, t2: float, t3: float,
                  t4: float, t5: float, t6: float) -> tuple[float, float, float, float, float]:
    """The Pioneer model's state derivative (:class:`PioneerPlant`'s equations) at ``(th, u, om)``."""
    return (u * math.cos(th), u * math.sin(th), om,
            (t3 / t1) * om * om - (t4 / t1) * u + v / t1,
            -(t5 / t2) * u * om - (t6 / t2) * om + w / t2)


def pioneer_step(x: float, y: float, th: float, u: float, om: float, v: float, w: float, t1: float, t2: float,
                 t3: float, t4: float, t5: float, t6: float, k: int, h: float
                 ) -> tuple[float, float, float, float, float]:
    """:class:`PioneerPlant`'s model over one sample: ``k`` RK4 steps of ``h`` s (``k h = T0``) from the state
    ``(x, y, th, u, om)`` with the references ``v`` (m/s), ``w`` (rad/s); ``t1..t6`` its parameters."""
    for _ in range(k):
        a = pioneer_rates(th, u, om, v, w, t1, t2, t3, t4, t5, t6)
        b = pioneer_rates(th + 0.5 * h * a[2], u + 0.5 * h * a[3], om + 0.5 * h * a[4], v, w, t1, t2, t3, t4, t5,
                           t6)
        c = pioneer_rates(th + 0.5 * h * b[2], u + 0.5 * h * b[3], om + 0.5 * h * b[4], v, w, t1, t2, t3, t4, t5,
                           t6)
        d = pioneer_rates(th + h * c[2], u + h * c[3], om + h * c[4], v, w, t1, t2, t3, t4, t5, t6)
        x += h / 6 * (a[0] + 2 * b[0] + 2 * c[0] + d[0])
        y += h / 6 * (a[1] + 2 * b[1] + 2 * c[1] + d[1])
        th += h / 6 * (a[2] + 2 * b[2] + 2 * c[2] + d[2])
        u += h / 6 * (a[3] + 2 * b[3] + 2 * c[3] + d[3])
        om += h / 6 * (a[4] + 2 * b[4] + 2 * c[4] + d[4])
    return x, y, th, u, om


def actuate(pv: float, pw: float, v: float, w: float, dv: float, dw: float, u: float,
            half_track: float) -> tuple[float, float]:
    """:class:`ActuatorPlant`'s steps 1-3 on floats: the command applied when ``(v, w)`` is sent after
    ``(pv, pw)`` was applied (m/s, rad/s), with the per-sample steps ``dv, dw`` and the wheel limit ``u`` (m/s;
    ``inf`` when off) at half track ``half_track`` (m)."""
    if math.isfinite(u):
        v, w = wheel_scale(v, w, u, half_track)
    v, w = rate_limit(pv, pw, v, w, dv, dw)
    if math.isfinite(u):
        v, w = pull_inside_wheels(pv, pw, v, w, u, half_track)
    return v, w


class Plant(Protocol):
    """What the simulator integrates. ``step(state, v, w)`` advances one sample of ``sample_time`` s."""

    @property
    def name(self) -> str:
        """The plant's name, as in ``make_plant``."""
        ...

    @property
    def sample_time(self) -> float:
        """T0, s."""
        ...

    def initial(self, pose: tuple[float, float, float]) -> State:
        """The state of the plant at rest at ``pose`` (x m, y m, theta rad)."""
        ...

    def step(self, state: State, v: float, w: float) -> State:
        """The state one sample later, with ``v`` (m/s) and ``w`` (rad/s) applied over the sample."""
        ...


@dataclass(frozen=True, slots=True)
class EulerPlant:
    """Eq. 2 exactly: the controller's own model (zero model error)."""

    sample_time: float
    name: str = "euler"

    def initial(self, pose: tuple[float, float, float]) -> State:
        """The state ``(x, y, theta)`` at ``pose`` (m, m, rad)."""
        return (float(pose[0]), float(pose[1]), float(pose[2]))

    def step(self, state: State, v: float, w: float) -> State:
        """Eq. 2: ``x + T0 v cos(theta)``, ``y + T0 v sin(theta)``, ``theta + T0 w``."""
        return euler_step(state[0], state[1], state[2], self.sample_time, v, w)


@dataclass(frozen=True, slots=True)
class ArcPlant:
    """Exact integration of Eq. 1 under zero-order hold: a circular arc (straight line if |W T0| < 1e-9)."""

    sample_time: float
    name: str = "arc"

    def initial(self, pose: tuple[float, float, float]) -> State:
        """The state ``(x, y, theta)`` at ``pose`` (m, m, rad)."""
        return (float(pose[0]), float(pose[1]), float(pose[2]))

    def step(self, state: State, v: float, w: float) -> State:
        """The arc driven at constant ``v`` (m/s), ``w`` (rad/s) for one sample (chord along the mid-heading)."""
        return arc_step(state[0], state[1], state[2], self.sample_time, v, w)


#: Identified parameters theta1..theta6 of the Pioneer 3-DX (De La Cruz & Carelli; Martins et al.).
PIONEER_PARAMS: dict[str, tuple[float, float, float, float, float, float]] = {
    "p3dx-laser": (0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768),
    "p3dx": (0.5338, 0.2168, -0.0134, 0.9560, -0.0843, 1.0590),
}


@dataclass(frozen=True, slots=True)
class PioneerPlant:
    """Velocity-input dynamic model of De La Cruz & Carelli / Martins et al.::

        xdot = u cos th, ydot = u sin th, thdot = omega
        udot = (t3/t1) omega^2 - (t4/t1) u + u_ref / t1
        omegadot = -(t5/t2) u omega - (t6/t2) omega + omega_ref / t2

    The inputs are the references sent to the on-board PID; integrated by RK4 with ``inner_step`` s.
    State ``(x, y, theta, u, omega)``; the robot starts at rest.
    """

    sample_time: float
    params: tuple[float, float, float, float, float, float] = PIONEER_PARAMS["p3dx-laser"]
    inner_step: float = PIONEER_INNER_STEP
    name: str = "pioneer"

    def __post_init__(self) -> None:
        check_positive("sample_time", self.sample_time)
        check_positive("inner_step", self.inner_step)
        if self.params[0] == 0 or self.params[1] == 0:
            raise ValueError("params: theta1 and theta2 must be non-zero")

    def initial(self, pose: tuple[float, float, float]) -> State:
        """The state ``(x, y, theta, u, omega)`` at rest at ``pose`` (m, m, rad; u = omega = 0)."""
        return (float(pose[0]), float(pose[1]), float(pose[2]), 0.0, 0.0)

    def step(self, state: State, v: float, w: float) -> State:
        """One sample of the dynamic model with ``v`` (m/s), ``w`` (rad/s) as the PID's references (RK4)."""
        k = pioneer_steps(self.sample_time, self.inner_step)
        x, y, th, u, om = state
        return pioneer_step(x, y, th, u, om, v, w, *self.params, k, self.sample_time / k)


def clip_command(v: float, w: float, v_max: float, w_max: float) -> tuple[float, float]:
    """``(v, w)`` clipped to ``[-v_max, v_max]`` m/s and ``[-w_max, w_max]`` rad/s (``inf``: no clipping)."""
    return min(max(v, -v_max), v_max), min(max(w, -w_max), w_max)


@dataclass(frozen=True, slots=True)
class ActuatorLimits:
    """What the plant's hardware applies, clipped: |V| <= v_max (m/s), |W| <= w_max (rad/s); ``math.inf``
    leaves an axis unclipped (Pioneer 3-AT hardware: 0.7 m/s, 2.44 rad/s).

    Not a limit the controller is given (that is :class:`~boundtrack.core.params.Limits`): the plant's own
    saturation, which a controller's commands may exceed.
    """

    v_max: float = 0.7
    w_max: float = 2.44

    def __post_init__(self) -> None:
        for name in ("v_max", "w_max"):
            v = getattr(self, name)
            if not float(v) > 0.0:  # NaN fails too
                raise ValueError(f"actuator {name}: must be > 0 (inf: no clipping), got {v!r}")
            object.__setattr__(self, name, float(v))

    def apply(self, v: float, w: float) -> tuple[float, float]:
        """``(v, w)`` clipped to ``[-v_max, v_max]`` m/s and ``[-w_max, w_max]`` rad/s."""
        return clip_command(v, w, self.v_max, self.w_max)


@runtime_checkable
class ActuatedPlant(Plant, Protocol):
    """A plant that may apply another command than the one sent; ``applied(state)`` is the command it applied
    over the sample that led to ``state`` (the loop logs it as ``v_applied, w_applied``)."""

    def applied(self, state: State) -> tuple[float, float]:
        """``(V m/s, W rad/s)`` applied over the last sample."""
        ...


@dataclass(frozen=True, slots=True)
class ActuatorPlant:
    """``base`` driven through the actuators of a real differential drive, which hold the robot limits whatever
    the controller sends (docs/limits.md). From the command ``(v, w)`` sent at sample n:

    1. **wheel speeds**: both wheels scaled by one factor so that ``|V +- W b/2| <= wheel_speed_max``
       (:func:`~boundtrack.core.limits.wheel_scale`: the curvature is kept, as motor drivers do);
    2. **accelerations**: each axis ramped from the command applied at n-1, ``|dV| <= a_max T0``,
       ``|dW| <= alpha_max T0`` (:func:`~boundtrack.core.limits.rate_limit`; the robot starts at rest);
    3. if the ramp left the wheel limit (a turn-rate step while braking), the command is pulled back towards
       the previous one onto it (:func:`~boundtrack.core.limits.pull_inside_wheels`), so all hold at once.

    Limits not given in ``limits`` are not enforced. State: ``base``'s state followed by the applied
    ``(V, W)``, so the step stays a pure function of the state; :meth:`applied` reads it.
    """

    base: EulerPlant | ArcPlant | PioneerPlant
    limits: Limits
    name: str = "actuator"
    _steps: SampleSteps = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_steps", SampleSteps.of(self.limits, self.base.sample_time))

    @property
    def sample_time(self) -> float:
        """T0, s (the base plant's)."""
        return self.base.sample_time

    def initial(self, pose: tuple[float, float, float]) -> State:
        """The base plant's state at rest at ``pose``, then the applied command :data:`AT_REST`."""
        return (*self.base.initial(pose), *AT_REST)

    def applied(self, state: State) -> tuple[float, float]:
        """The command ``(V m/s, W rad/s)`` applied over the sample that led to ``state``."""
        return state[-2], state[-1]

    def actuate(self, state: State, v: float, w: float) -> tuple[float, float]:
        """The command applied when ``(v, w)`` is sent in ``state`` (steps 1-3 of the class doc)."""
        lim = self._steps
        return actuate(state[-2], state[-1], v, w, lim.dv, lim.dw, lim.u, lim.half_track)

    def step(self, state: State, v: float, w: float) -> State:
        """One sample of the base plant with the command :meth:`actuate` applies when ``v, w`` is sent."""
        va, wa = self.actuate(state, v, w)
        return (*self.base.step(state[:-2], va, wa), va, wa)


PLANTS: tuple[str, ...] = ("euler", "arc", "pioneer", "pioneer-p3dx")


def make_plant(name: str, sample_time: float) -> EulerPlant | ArcPlant | PioneerPlant:
    """Plant by name: ``euler``, ``arc`` (default), ``pioneer`` (3-DX with laser), ``pioneer-p3dx``."""
    check_positive("sample_time", sample_time)
    if name == "euler":
        return EulerPlant(sample_time)
    if name == "arc":
        return ArcPlant(sample_time)
    if name == "pioneer":
        return PioneerPlant(sample_time, PIONEER_PARAMS["p3dx-laser"])
    if name == "pioneer-p3dx":
        return PioneerPlant(sample_time, PIONEER_PARAMS["p3dx"], name="pioneer-p3dx")
    raise ValueError(f"plant: expected one of {', '.join(PLANTS)}, got {name!r}")

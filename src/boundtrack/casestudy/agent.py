"""The moving agent: a person on a random, wall-avoiding walk (Section 4.5; docs/casestudy.md).

Speed is drawn in ``[speed_min, speed_max]`` m/s (0.2-0.6, slower than the robot's 1 m/s) and the heading
changes every ``turn_interval`` s on average (about 1 s) by a Gaussian turn. A step that would bring the person
closer than ``wall_clearance`` to a wall, out of the arena or through a wall is replaced by the first of a few
random headings that is free; if none is, the person stands still for that sample. All draws come from the
generator passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from boundtrack.casestudy.world import World
from boundtrack.core.params import check_positive


@dataclass(frozen=True, slots=True)
class AgentConfig:
    """Walk parameters: speeds m/s, ``turn_interval`` s, ``turn_sigma`` rad, ``wall_clearance`` m."""

    speed_min: float = 0.2
    speed_max: float = 0.6
    turn_interval: float = 1.0
    turn_sigma: float = 0.8
    wall_clearance: float = 0.6
    retries: int = 24

    def __post_init__(self) -> None:
        check_positive("speed_min", self.speed_min)
        check_positive("speed_max", self.speed_max)
        if self.speed_min > self.speed_max:
            raise ValueError(f"speed_min: {self.speed_min} is above speed_max {self.speed_max}")
        check_positive("turn_interval", self.turn_interval)
        check_positive("turn_sigma", self.turn_sigma)
        check_positive("wall_clearance", self.wall_clearance)


@dataclass(frozen=True, slots=True)
class AgentState:
    """Position ``(x, y)`` m, walking ``heading`` rad, ``speed`` m/s, and ``timer`` s to the next turn."""

    x: float
    y: float
    heading: float
    speed: float
    timer: float


def _free(world: World, p0: np.ndarray, p1: np.ndarray, clearance: float) -> bool:
    return (world.in_arena(p1, clearance) and world.clearance(p1)[0] >= clearance
            and not world.crosses(p0, p1))


def start_agent(world: World, cfg: AgentConfig, rng: np.random.Generator, *,
                min_distance: float = 3.5, max_distance: float = 7.0, max_bearing: float = math.radians(60)
                ) -> AgentState:
    """Initial state: the world's ``agent_start`` if given, else a free point drawn in front of the robot.

    A drawn start lies ``min_distance..max_distance`` m from the robot start, within ``max_bearing`` rad of
    its heading and in line of sight (so the laser can see the person from the first scan) **[choice]**.
    """
    heading = float(rng.uniform(-math.pi, math.pi))
    speed = float(rng.uniform(cfg.speed_min, cfg.speed_max))
    timer = float(rng.exponential(cfg.turn_interval))
    if world.agent_start is not None:
        return AgentState(world.agent_start[0], world.agent_start[1], heading, speed, timer)
    rx, ry, rth = world.robot_start
    r0 = np.array([rx, ry])
    for _ in range(2000):
        d = rng.uniform(min_distance, max_distance)
        b = rth + rng.uniform(-max_bearing, max_bearing)
        p = r0 + d * np.array([math.cos(b), math.sin(b)])
        if world.in_arena(p, cfg.wall_clearance) and world.clearance(p)[0] >= cfg.wall_clearance \
                and world.visible(r0, p):
            return AgentState(float(p[0]), float(p[1]), heading, speed, timer)
    raise ValueError(f"agent_start: no free start found in front of the robot in world {world.name!r}; "
                     "give agent_start in the world file")


def step_agent(state: AgentState, world: World, cfg: AgentConfig, dt: float, rng: np.random.Generator
               ) -> AgentState:
    """Advance the walk by ``dt`` s (a pure function: the new state is returned)."""
    heading, speed, timer = state.heading, state.speed, state.timer - dt
    if timer <= 0.0:
        heading = heading + float(rng.normal(0.0, cfg.turn_sigma))
        speed = float(rng.uniform(cfg.speed_min, cfg.speed_max))
        timer = float(rng.exponential(cfg.turn_interval)) + 0.2
    p0 = np.array([state.x, state.y])
    # Look ahead one second so the person turns before reaching a wall, not at it.
    look = max(speed, 0.3) * 1.0
    for k in range(cfg.retries + 1):
        if k:
            heading = float(rng.uniform(-math.pi, math.pi))
        u = np.array([math.cos(heading), math.sin(heading)])
        p1 = p0 + speed * dt * u
        if _free(world, p0, p1, cfg.wall_clearance) and _free(world, p0, p0 + look * u, cfg.wall_clearance):
            return AgentState(float(p1[0]), float(p1[1]), math.remainder(heading, 2 * math.pi), speed, timer)
    return AgentState(state.x, state.y, heading, speed, timer)

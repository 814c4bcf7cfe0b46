"""2-D worlds made of wall segments, and the geometric queries the case study needs (Section 4.5).

A wall is a segment ``[x1, y1, x2, y2]`` in metres, world frame. A :class:`World` holds ``walls (M, 4)``,
the robot's start pose ``(x, y, theta)`` (default ``(-9, 2, 0)``, Section 4.5), an optional agent start
``(x, y)`` and the rectangular ``arena`` ``(xmin, xmax, ymin, ymax)`` the agent walks inside.

Built-ins (all **[choice]**, drawn to look like the paper's Figs. 16-17):

- ``free``: no walls (Fig. 16); the arena is a 24 m x 16 m box around the start.
- ``room``: a 14 m x 10 m room with four corners, a partition stub, a cabinet and a free-standing panel 2.5 m
  long and 10 cm thick (Fig. 17's "walls and line-shaped objects").
- ``corridor``: two 8 m x 8 m rooms joined by a 6 m corridor 2 m wide with a door at each end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from boundtrack.core.params import check_finite

#: Default robot start of Section 4.5, ``(x m, y m, theta rad)``.
DEFAULT_START = (-9.0, 2.0, 0.0)
#: Walls shorter than this (m) are degenerate.
MIN_WALL_LENGTH = 1e-6
#: Pioneer 3-AT half-diagonal (m): the robot's radius for clearance checks (0.508 m x 0.497 m body).
ROBOT_RADIUS = 0.35


@dataclass(frozen=True, eq=False)
class World:
    """Walls and starts of one case-study world.

    Parameters
    ----------
    name : label used in outputs.
    walls : array, shape (M, 2*2) — ``[x1, y1, x2, y2]`` per wall, m. M may be 0.
    robot_start : ``(x, y, theta)`` m, m, rad.
    agent_start : ``(x, y)`` m, or None to draw one per episode (see :func:`boundtrack.casestudy.agent`).
    arena : ``(xmin, xmax, ymin, ymax)`` m: the agent stays inside it; defaults to the bounding box of the
        walls and the robot start (at least 2 m each way), or a 24 m x 16 m box ahead of the robot start when
        there are no walls.
    """

    name: str
    walls: np.ndarray
    robot_start: tuple[float, float, float] = DEFAULT_START
    agent_start: tuple[float, float] | None = None
    arena: tuple[float, float, float, float] | None = field(default=None)

    def __post_init__(self) -> None:
        walls = np.asarray(self.walls, dtype=float).reshape(-1, 4) if np.size(self.walls) else np.zeros((0, 4))
        if not np.all(np.isfinite(walls)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(walls), axis=1))[0])
            raise ValueError(f"walls[{bad}]: coordinates must be finite, got {walls[bad].tolist()}")
        length = np.hypot(walls[:, 2] - walls[:, 0], walls[:, 3] - walls[:, 1])
        short = np.flatnonzero(length < MIN_WALL_LENGTH)
        if short.size:
            raise ValueError(f"walls[{int(short[0])}]: zero-length (degenerate) wall {walls[short[0]].tolist()}")
        walls.setflags(write=False)
        object.__setattr__(self, "walls", walls)
        rs = tuple(check_finite(f"robot_start[{i}]", v) for i, v in enumerate(self.robot_start))
        if len(rs) != 3:
            raise ValueError(f"robot_start: expected [x, y, theta], got {list(self.robot_start)}")
        object.__setattr__(self, "robot_start", rs)
        if self.agent_start is not None:
            a = tuple(check_finite(f"agent_start[{i}]", v) for i, v in enumerate(self.agent_start))
            if len(a) != 2:
                raise ValueError(f"agent_start: expected [x, y], got {list(self.agent_start)}")
            object.__setattr__(self, "agent_start", a)
        if distance_to_segments(np.array([rs[:2]]), walls)[0] < ROBOT_RADIUS:
            raise ValueError(f"robot_start: {list(rs)} is closer than {ROBOT_RADIUS} m to a wall")
        if self.arena is None:
            if walls.shape[0]:
                xs = np.concatenate((walls[:, 0], walls[:, 2], [rs[0]]))
                ys = np.concatenate((walls[:, 1], walls[:, 3], [rs[1]]))
                pad_x, pad_y = max(0.0, 1.0 - np.ptp(xs) / 2), max(0.0, 1.0 - np.ptp(ys) / 2)
                box = (float(xs.min() - pad_x), float(xs.max() + pad_x), float(ys.min() - pad_y),
                       float(ys.max() + pad_y))
            else:
                x0, y0 = rs[0], rs[1]
                box = (x0 - 3.0, x0 + 21.0, y0 - 8.0, y0 + 8.0)
            object.__setattr__(self, "arena", box)
        ar = tuple(check_finite(f"arena[{i}]", v) for i, v in enumerate(self.arena))  # type: ignore[arg-type]
        if len(ar) != 4 or ar[0] >= ar[1] or ar[2] >= ar[3]:
            raise ValueError(f"arena: expected [xmin, xmax, ymin, ymax] with min < max, got {list(ar)}")
        object.__setattr__(self, "arena", ar)
        if self.agent_start is not None and not self.in_arena(np.array(self.agent_start)):
            raise ValueError(f"agent_start: {list(self.agent_start)} is outside the arena {list(ar)} "
                             "(xmin, xmax, ymin, ymax) the agent walks in")

    # --- geometric queries -------------------------------------------------------------------------------

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Least distance (m) from each point, shape (K, 2) or (2,), to any wall; +inf without walls."""
        return distance_to_segments(np.atleast_2d(np.asarray(points, dtype=float)), self.walls)

    def crosses(self, p0: np.ndarray, p1: np.ndarray) -> bool:
        """True if the straight move from ``p0`` to ``p1`` (m, shape (2,)) crosses any wall."""
        return bool(np.any(segments_intersect(np.asarray(p0, float), np.asarray(p1, float), self.walls)))

    def in_arena(self, p: np.ndarray, margin: float = 0.0) -> bool:
        """True if ``p`` (shape (2,)) lies inside the arena shrunk by ``margin`` m."""
        xmin, xmax, ymin, ymax = self.arena  # type: ignore[misc]
        return bool(xmin + margin <= p[0] <= xmax - margin and ymin + margin <= p[1] <= ymax - margin)

    def visible(self, p0: np.ndarray, p1: np.ndarray) -> bool:
        """True if no wall cuts the line of sight from ``p0`` to ``p1``."""
        return not self.crosses(p0, p1)


def distance_to_segments(points: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Least Euclidean distance from each of ``points (K, 2)`` to the segments ``segs (M, 4)``, shape (K,)."""
    if segs.shape[0] == 0:
        return np.full(points.shape[0], np.inf)
    a = segs[None, :, 0:2]
    ab = segs[None, :, 2:4] - segs[None, :, 0:2]
    ap = points[:, None, :] - a
    t = np.clip(np.sum(ap * ab, axis=2) / np.sum(ab * ab, axis=2), 0.0, 1.0)
    d = ap - t[..., None] * ab
    return np.sqrt(np.min(np.sum(d * d, axis=2), axis=1))


def segments_intersect(p0: np.ndarray, p1: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Whether segment ``p0 -> p1`` (shape (2,)) intersects each of ``segs (M, 4)``: bool array (M,)."""
    if segs.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    r = p1 - p0
    q = segs[:, 0:2]
    s = segs[:, 2:4] - q
    denom = r[0] * s[:, 1] - r[1] * s[:, 0]
    qp = q - p0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[:, 0] * s[:, 1] - qp[:, 1] * s[:, 0]) / denom
        u = (qp[:, 0] * r[1] - qp[:, 1] * r[0]) / denom
    ok = np.abs(denom) > 1e-15
    return ok & (t >= 0.0) & (t <= 1.0) & (u >= 0.0) & (u <= 1.0)


def _box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    """The four walls of an axis-aligned rectangle."""
    return [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]


def builtin(name: str) -> World:
    """One of the built-in worlds ``free``, ``room``, ``corridor`` (see the module docstring)."""
    if name == "free":
        return World("free", np.zeros((0, 4)))
    if name == "room":
        walls = _box(-11.0, -3.0, 3.0, 7.0)
        # Objects have a thickness: a zero-thickness wall seen edge-on and then from the side would look to
        # scan differencing like something that moved in.
        stub = _box(-4.05, 4.8, -3.95, 7.0)  # a partition stub from the top wall (two convex corners):
        walls += [stub[0], stub[1], stub[3]]  # its end and two faces (its top is the room's wall)
        walls += _box(-1.5, -3.0, 0.3, -2.0)  # a cabinet against the bottom wall
        walls += _box(0.95, 2.0, 1.05, 4.5)  # a free-standing panel, 10 cm thick (a line-shaped object)
        return World("room", np.array(walls))
    if name == "corridor":
        walls = [[-12.0, -2.0, -4.0, -2.0], [-12.0, 6.0, -4.0, 6.0], [-12.0, -2.0, -12.0, 6.0],
                 [-4.0, -2.0, -4.0, 1.0], [-4.0, 3.0, -4.0, 6.0],  # room A, door at y in [1, 3]
                 [-4.0, 1.0, 2.0, 1.0], [-4.0, 3.0, 2.0, 3.0],  # the corridor, 2 m wide
                 [2.0, -2.0, 2.0, 1.0], [2.0, 3.0, 2.0, 6.0],  # room B's door
                 [2.0, -2.0, 10.0, -2.0], [2.0, 6.0, 10.0, 6.0], [10.0, -2.0, 10.0, 6.0]]
        return World("corridor", np.array(walls))
    raise ValueError(f"world: unknown built-in {name!r}; expected one of {', '.join(BUILTINS)} or a .toml file")


BUILTINS = ("free", "room", "corridor")


def footprint_ok(world: World, xy: np.ndarray, radius: float = ROBOT_RADIUS) -> bool:
    """True if a disc of ``radius`` m at ``xy`` touches no wall."""
    return bool(world.clearance(xy)[0] >= radius - 1e-12)


def bearing(p_from: np.ndarray, p_to: np.ndarray) -> float:
    """World-frame direction (rad) from one point to another."""
    return math.atan2(float(p_to[1] - p_from[1]), float(p_to[0] - p_from[0]))

"""A SICK LMS200-like range laser: a vectorised ray caster against walls and a person (Section 4.5).

Beams are spread over ``fov`` rad centred on the robot heading (bearing ``-fov/2 .. +fov/2`` in the robot
frame, counter-clockwise positive). A beam returns the distance to the first wall or person leg it hits,
plus Gaussian range noise; beams that hit nothing within ``max_range``, that hit closer than ``min_range``, or
that drop out (probability ``dropout``) report ``max_range`` and ``valid = False``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from boundtrack.core.params import check_finite, check_positive


@dataclass(frozen=True, slots=True)
class LaserConfig:
    """Laser parameters (Section 4.5).

    fov : field of view, rad (pi: 180 deg).
    beams : number of beams, 181 (1 deg) or 361 (0.5 deg, the default **[choice]**: at 1 deg a person 5 m away
        returns only 3-4 beams, too few to tell from noise).
    max_range, min_range : m (8 m, 0.2 m).
    sigma : range noise standard deviation, m (0.01).
    dropout : probability that a beam returns nothing (reported as max range), in [0, 1).
    """

    fov: float = math.pi
    beams: int = 361
    max_range: float = 8.0
    min_range: float = 0.2
    sigma: float = 0.01
    dropout: float = 0.0

    def __post_init__(self) -> None:
        check_positive("fov", self.fov)
        if int(self.beams) != self.beams or self.beams < 3:
            raise ValueError(f"beams: expected an integer >= 3, got {self.beams}")
        check_positive("max_range", self.max_range)
        check_positive("min_range", self.min_range)
        if self.min_range >= self.max_range:
            raise ValueError(f"min_range: {self.min_range} must be below max_range {self.max_range}")
        if check_finite("sigma", self.sigma) < 0:
            raise ValueError(f"sigma: must be >= 0, got {self.sigma}")
        if not 0.0 <= check_finite("dropout", self.dropout) < 1.0:
            raise ValueError(f"dropout: must lie in [0, 1), got {self.dropout}")

    @property
    def angles(self) -> np.ndarray:
        """Beam bearings in the robot frame, rad, shape (beams,)."""
        return np.linspace(-0.5 * self.fov, 0.5 * self.fov, int(self.beams))

    @property
    def resolution(self) -> float:
        """Angle between neighbouring beams, rad."""
        return self.fov / (int(self.beams) - 1)


@dataclass(frozen=True, slots=True)
class Scan:
    """One scan taken at ``pose`` (x m, y m, theta rad, the true pose of the sensor).

    ``ranges (B,)`` m (max range where ``valid`` is False), ``angles (B,)`` rad in the robot frame,
    ``valid (B,)`` bool (a real return), ``on_person (B,)`` bool (ground truth: the beam hit the person).
    """

    ranges: np.ndarray
    angles: np.ndarray
    valid: np.ndarray
    on_person: np.ndarray

    def points_robot(self) -> np.ndarray:
        """Valid returns in the robot frame, m, shape (K, 2)."""
        r, a = self.ranges[self.valid], self.angles[self.valid]
        return np.column_stack((r * np.cos(a), r * np.sin(a)))

    def points_world(self, pose: tuple[float, float, float]) -> np.ndarray:
        """Valid returns in the world frame seen from ``pose`` (x, y, theta), m, shape (K, 2)."""
        return robot_to_world(self.points_robot(), pose)


@dataclass(frozen=True, slots=True)
class Person:
    """A walking person as the laser sees it: two legs (discs) or one disc.

    centre : (x, y) m; heading : rad (walking direction); legs: True for two legs of radius ``leg_radius``
    spaced ``leg_spacing`` m apart across the walking direction, False for one disc of ``body_radius`` m.
    """

    centre: tuple[float, float]
    heading: float = 0.0
    legs: bool = True
    leg_radius: float = 0.07
    leg_spacing: float = 0.3
    body_radius: float = 0.2

    def discs(self) -> np.ndarray:
        """Discs ``[cx, cy, r]``, shape (D, 3)."""
        cx, cy = self.centre
        if not self.legs:
            return np.array([[cx, cy, self.body_radius]])
        nx, ny = -math.sin(self.heading), math.cos(self.heading)
        h = 0.5 * self.leg_spacing
        return np.array([[cx + h * nx, cy + h * ny, self.leg_radius], [cx - h * nx, cy - h * ny, self.leg_radius]])


def robot_to_world(pts: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    """Points ``(K, 2)`` from the robot frame at ``pose`` into the world frame."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack((pose[0] + c * pts[:, 0] - s * pts[:, 1], pose[1] + s * pts[:, 0] + c * pts[:, 1]))


def world_to_robot(pts: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    """Points ``(K, 2)`` from the world frame into the robot frame at ``pose``."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy = pts[:, 0] - pose[0], pts[:, 1] - pose[1]
    return np.column_stack((c * dx + s * dy, -s * dx + c * dy))


def cast(origin: tuple[float, float], directions: np.ndarray, walls: np.ndarray, discs: np.ndarray,
         max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact first-hit distances of rays from ``origin`` with world directions ``directions (B,)`` rad.

    Returns ``(dist (B,), hit_disc (B,) bool)``; ``dist = inf`` where nothing is hit within ``max_range``.
    Vectorised over beams x walls and beams x discs.
    """
    ox, oy = origin
    dx, dy = np.cos(directions), np.sin(directions)
    best = np.full(directions.shape, np.inf)
    if walls.shape[0]:
        qx, qy = walls[:, 0] - ox, walls[:, 1] - oy
        sx, sy = walls[:, 2] - walls[:, 0], walls[:, 3] - walls[:, 1]
        denom = dx[:, None] * sy[None, :] - dy[:, None] * sx[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (qx[None, :] * sy[None, :] - qy[None, :] * sx[None, :]) / denom
            u = (qx[None, :] * dy[:, None] - qy[None, :] * dx[:, None]) / denom
        ok = (np.abs(denom) > 1e-12) & (t > 0.0) & (u >= 0.0) & (u <= 1.0)
        best = np.min(np.where(ok, t, np.inf), axis=1)
    hit_disc = np.zeros(directions.shape, dtype=bool)
    if discs.shape[0]:
        cx, cy, rr = discs[:, 0] - ox, discs[:, 1] - oy, discs[:, 2]
        b = dx[:, None] * cx[None, :] + dy[:, None] * cy[None, :]  # projection of the centre on the ray
        c = cx * cx + cy * cy - rr * rr
        disc = b * b - c[None, :]
        with np.errstate(invalid="ignore"):
            t = b - np.sqrt(np.where(disc >= 0.0, disc, np.nan))
        t = np.where((disc >= 0.0) & (t > 0.0), t, np.inf)
        td = np.min(t, axis=1)
        hit_disc = td < best
        best = np.minimum(best, td)
    best[best > max_range] = np.inf
    return best, hit_disc


def take_scan(pose: tuple[float, float, float], walls: np.ndarray, person: Person | None, cfg: LaserConfig,
              rng: np.random.Generator) -> Scan:
    """Simulate one scan from the sensor at ``pose`` (x, y, theta) in a world of ``walls (M, 4)``.

    The random draws (noise, then dropouts) always use the same number of variates, so two runs with the
    same generator state give identical scans.
    """
    angles = cfg.angles
    discs = person.discs() if person is not None else np.zeros((0, 3))
    dist, on_person = cast((pose[0], pose[1]), angles + pose[2], walls, discs, cfg.max_range)
    noise = rng.standard_normal(angles.size) * cfg.sigma
    drop = rng.random(angles.size) < cfg.dropout
    valid = np.isfinite(dist) & ~drop
    ranges = np.where(valid, dist + noise, cfg.max_range)
    valid &= (ranges >= cfg.min_range) & (ranges < cfg.max_range)
    ranges = np.where(valid, ranges, cfg.max_range)
    return Scan(ranges=ranges, angles=angles, valid=valid, on_person=on_person & valid)

"""Monte-Carlo planner of circle-shaped trajectories, replanned at every sample (Section 4.5, ref. [14]).

At each sample, in the frame of the estimated robot pose:

1. Draw ``candidates`` goal points: most in a ring around the agent's predicted position (its neighbourhood,
   ``goal_ring`` m), the rest (``explore_fraction``) in a fan ahead of the robot, so that a path exists
   when every direct arc is blocked.
2. For each goal ``g = (gx, gy)`` the unique circular arc tangent to the heading through it has curvature
   ``kappa = 2 gy / (gx^2 + gy^2)``, turn ``phi = 2 atan2(gy, gx)`` and length ``phi / kappa`` (``gx`` in the
   straight-line limit ``|kappa| < 1e-9``); arcs turning more than ``max_turn`` are dropped.
3. Its speed is the largest allowed: ``v = min(0.9 Vmax, 0.9 Wmax / |kappa|, v_prev + accel T0)`` — so
   ``|kappa| v <= Wmax`` and the tracker keeps a 10 % margin on both bounds. **[choice]** drawing speeds at
   random and keeping the fastest is the same minimum-time choice; the acceleration ramp (``accel``) is
   what makes the robot "drive faster as it approaches", as the paper observes.
4. Arcs passing within ``robot_radius + margin`` of an obstacle point (laser returns and mapped corners,
   the agent's own returns excluded) are rejected; if the robot is already that close, arcs that close in
   further or do not gain clearance as they go are rejected.
5. Cost = arc time ``L / v`` + time still to go from the goal to the agent's position predicted at arrival
   (``|goal - agent| / (0.9 Vmax)``) + ``w_clear * max(0, clear_soft - clearance)`` + ``w_smooth`` times the
   change of curvature from the previous plan. The cheapest wins.

If no arc is free, the plan is an in-place rotation toward the agent (a reference of tiny steps in turning
directions) — away from the nearest obstacle if the robot is already inside the margin, and a quarter
turn further if it already faces the agent, so that it does not face into a wall for ever — and if there
is no agent estimate yet, the robot holds still.

:func:`guard_speed` is the last safety check on the tracker's command: the tracker follows the arc only
approximately, so the command's own motion over the sample is checked against the same obstacles and its
speed cut (down to a turn in place) where it would bring the footprint within ``guard_margin`` of one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from boundtrack.core.angles import wrap
from boundtrack.core.params import Limits, check_positive
from boundtrack.core.reference import Reference, from_poses

#: Below this |kappa| (1/m) an arc is a straight line.
KAPPA_EPS = 1e-9


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    """Planner parameters (m, s, rad); ``speed_fraction`` <= 0.9 keeps the tracker's V bound feasible."""

    candidates: int = 160
    explore_fraction: float = 0.3
    goal_ring: tuple[float, float] = (0.3, 0.8)
    explore_range: tuple[float, float] = (0.6, 4.0)
    speed_fraction: float = 0.9
    accel: float = 0.6
    robot_radius: float = 0.35
    margin: float = 0.1
    max_turn: float = math.pi
    check_step: float = 0.12
    check_length: float = 6.0
    agent_exclusion: float = 0.4
    w_clear: float = 2.0
    w_smooth: float = 0.3
    clear_soft: float = 0.8
    max_prediction: float = 2.0
    horizon_samples: int = 40
    escape_slope: float = 0.5
    facing_tol: float = 0.3
    guard_margin: float = 0.03

    def __post_init__(self) -> None:
        if int(self.candidates) < 1:
            raise ValueError(f"candidates: must be >= 1, got {self.candidates}")
        if not 0.0 < self.speed_fraction <= 0.9:
            raise ValueError("speed_fraction: must lie in (0, 0.9] (a margin that keeps the V bound feasible), "
                             f"got {self.speed_fraction}")
        if not 0.0 <= self.explore_fraction < 1.0:
            raise ValueError(f"explore_fraction: must lie in [0, 1), got {self.explore_fraction}")
        check_positive("accel", self.accel)
        check_positive("robot_radius", self.robot_radius)
        check_positive("check_step", self.check_step)


@dataclass(frozen=True, eq=False)
class Plan:
    """The chosen trajectory: ``kind`` (``arc``/``rotate``/``hold``), ``kappa`` 1/m, ``speed`` m/s,
    ``length`` m, ``goal`` world (x, y) m, ``cost`` s, ``clearance`` m, and the reference samples
    ``xy (N, 2)`` and ``theta (N,)`` starting at the robot pose; ``feasible`` candidates found."""

    kind: str
    kappa: float
    speed: float
    length: float
    goal: tuple[float, float]
    cost: float
    clearance: float
    xy: np.ndarray
    theta: np.ndarray
    feasible: int

    def reference(self, sample_time: float) -> Reference:
        """The plan as a :class:`~boundtrack.core.reference.Reference` (Eqs. 13-14 computed from it)."""
        return from_poses(self.xy, self.theta, sample_time)


def arc_geometry(gx: np.ndarray, gy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Curvature (1/m), turn (rad) and length (m) of the arcs tangent to +x at the origin through (gx, gy)."""
    q = gx * gx + gy * gy
    kappa = 2.0 * gy / q
    phi = 2.0 * np.arctan2(gy, gx)
    straight = np.abs(kappa) < KAPPA_EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        length = np.where(straight, gx, phi / np.where(straight, 1.0, kappa))
    return kappa, phi, length


def arc_points(kappa: float | np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points ``(x, y)`` and tangent heading at arc lengths ``s`` along arcs of curvature ``kappa`` (robot
    frame; broadcasting). Straight-line limit (second-order) for ``|kappa s| < 1e-9`` or ``|kappa| < 1e-9``
    (both: the division by kappa is only taken where neither holds)."""
    ks = kappa * s
    flat = np.abs(kappa) < KAPPA_EPS
    small = (np.abs(ks) < KAPPA_EPS) | flat
    kk = np.where(flat, 1.0, kappa)
    x = np.where(small, s, np.sin(ks) / kk)
    y = np.where(small, 0.5 * kappa * s * s, (1.0 - np.cos(ks)) / kk)
    return x, y, ks


def _to_world(pose: tuple[float, float, float], x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pose[0] + c * x - s * y, pose[1] + s * x + c * y


def hold_plan(pose: tuple[float, float, float]) -> Plan:
    """Stand still: a reference that stays at the pose."""
    xy = np.tile([pose[0], pose[1]], (3, 1))
    return Plan("hold", 0.0, 0.0, 0.0, (pose[0], pose[1]), math.inf, math.nan, xy, np.full(3, pose[2]), 0)


def rotate_plan(pose: tuple[float, float, float], target_bearing: float, limits: Limits, sample_time: float,
                feasible: int = 0) -> Plan:
    """Turn in place toward ``target_bearing`` (world, rad): reference points 1 mm apart in directions
    turning by at most ``0.9 Wmax T0`` per sample, so the tracker turns with |V| ~ 5 mm/s."""
    err = wrap(target_bearing - pose[2])
    step = math.copysign(min(abs(err), 0.9 * limits.w_max * sample_time), err if err != 0 else 1.0)
    k = np.arange(1, 4)
    dirs = pose[2] + step * k
    eps = 1e-3
    xy = np.vstack(([pose[0], pose[1]], np.column_stack((pose[0] + eps * np.cumsum(np.cos(dirs)),
                                                          pose[1] + eps * np.cumsum(np.sin(dirs))))))
    theta = np.concatenate(([pose[2]], dirs))
    return Plan("rotate", math.inf, 0.0, 0.0, (pose[0], pose[1]), math.inf, math.nan, xy, theta, feasible)


def plan(pose: tuple[float, float, float], agent: tuple[float, float] | None, agent_velocity: tuple[float, float],
         obstacles: np.ndarray, limits: Limits, sample_time: float, v_prev: float, rng: np.random.Generator,
         cfg: PlannerConfig = PlannerConfig(), *, previous: Plan | None = None) -> Plan:
    """Choose this sample's arc. ``pose`` estimated (x, y, theta); ``agent`` its estimate (world m) or None;
    ``obstacles (P, 2)`` world points; ``v_prev`` the speed planned at the previous sample (m/s);
    ``previous`` the last plan (its goal is a candidate again, and a change of curvature costs
    ``w_smooth`` s per 1/m, so the plan does not jump between equally good random goals)."""
    if agent is None or not (math.isfinite(agent[0]) and math.isfinite(agent[1])):
        return hold_plan(pose)
    ax, ay = agent
    vax, vay = agent_velocity
    vref = cfg.speed_fraction * limits.v_max
    n = int(cfg.candidates)
    n_exp = round(cfg.explore_fraction * n)
    n_near = n - n_exp
    dist = math.hypot(ax - pose[0], ay - pose[1])
    tg = min(dist / vref, cfg.max_prediction)
    cx, cy = ax + vax * tg, ay + vay * tg
    # Goals in the agent's neighbourhood, on the robot's side of it (+-100 deg about the agent->robot line).
    toward = math.atan2(pose[1] - cy, pose[0] - cx)
    ang = toward + rng.uniform(-1.75, 1.75, n_near)
    rad = rng.uniform(cfg.goal_ring[0], cfg.goal_ring[1], n_near)
    keep_x, keep_y = ([previous.goal[0]], [previous.goal[1]]) if previous is not None and previous.kind == "arc" \
        else ([], [])
    gxw = np.concatenate(([cx], keep_x, cx + rad * np.cos(ang)))
    gyw = np.concatenate(([cy], keep_y, cy + rad * np.sin(ang)))
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dxw, dyw = gxw - pose[0], gyw - pose[1]
    gx, gy = c * dxw + s * dyw, -s * dxw + c * dyw
    # Exploration goals in a fan ahead (robot frame).
    eb = rng.uniform(-0.5 * math.pi, 0.5 * math.pi, n_exp)
    er = rng.uniform(cfg.explore_range[0], cfg.explore_range[1], n_exp)
    gx = np.concatenate((gx, er * np.cos(eb)))
    gy = np.concatenate((gy, er * np.sin(eb)))
    kappa, phi, length = arc_geometry(gx, gy)
    ok = (np.abs(phi) <= cfg.max_turn) & (length > 1e-3)
    speed = np.minimum(vref, v_prev + cfg.accel * sample_time)
    speed = np.minimum(speed, cfg.speed_fraction * limits.w_max / np.maximum(np.abs(kappa), 1e-12))
    speed = np.maximum(speed, 0.05)
    # Clearance along each arc (up to check_length), against obstacle points minus the agent's own.
    obs = obstacles
    if obs.shape[0]:
        keep = np.hypot(obs[:, 0] - ax, obs[:, 1] - ay) > cfg.agent_exclusion
        obs = obs[keep]
    clear = np.full(gx.shape, np.inf)
    clear_ok = np.ones(gx.shape, dtype=bool)
    idx = np.flatnonzero(ok)
    need = cfg.robot_radius + cfg.margin
    if obs.shape[0] and idx.size:
        tree = cKDTree(obs)
        m = math.ceil(cfg.check_length / cfg.check_step)
        frac = np.arange(1, m + 1) / m
        lc = np.minimum(length[idx], cfg.check_length)
        ss = lc[:, None] * frac[None, :]
        x, y, _ = arc_points(kappa[idx][:, None], ss)
        wx, wy = _to_world(pose, x, y)
        dq, _ = tree.query(np.column_stack((wx.ravel(), wy.ravel())), distance_upper_bound=cfg.clear_soft + 0.5)
        dq = dq.reshape(idx.size, m)
        clear[idx] = np.min(dq, axis=1)
        c0 = float(tree.query(np.array(pose[:2]))[0])
        if c0 < need:
            # Already inside the margin (a person stepped close, the estimate moved): every arc starts too
            # close, so demand only that an arc does not close in and gains clearance as it goes
            # (``escape_slope`` m per m of arc) — the robot backs off the wall instead of turning in place
            # against it for ever.
            ramp = np.minimum(need, c0 - 0.01 + cfg.escape_slope * ss)
            clear_ok[idx] = np.all(dq >= ramp, axis=1)
        else:
            clear_ok[idx] = clear[idx] >= need
    safe = ok & clear_ok
    feasible = int(np.count_nonzero(safe))
    if feasible == 0:
        if obs.shape[0]:
            c0, k0 = cKDTree(obs).query(np.array(pose[:2]))
            if c0 < need:  # inside the margin: face away from the nearest obstacle, not into it
                return rotate_plan(pose, math.atan2(pose[1] - obs[k0, 1], pose[0] - obs[k0, 0]), limits,
                                   sample_time)
        target = math.atan2(ay - pose[1], ax - pose[0])
        if abs(wrap(target - pose[2])) < cfg.facing_tol:
            # Already facing the agent and still no free arc (a wall between, the way round elsewhere):
            # turning toward it again would stand still for ever; turn a quarter to open other arcs.
            target = pose[2] + 0.5 * math.pi
        return rotate_plan(pose, target, limits, sample_time)
    t_arc = length / speed
    # Where the agent will be when the robot arrives, and the time still needed to get there from the goal.
    ta = np.minimum(t_arc, cfg.max_prediction)
    pax, pay = ax + vax * ta, ay + vay * ta
    gwx, gwy = _to_world(pose, gx, gy)
    togo = np.maximum(np.hypot(gwx - pax, gwy - pay) - cfg.goal_ring[0], 0.0) / vref
    cost = t_arc + togo + cfg.w_clear * np.maximum(0.0, cfg.clear_soft - np.minimum(clear, 1e3))
    if previous is not None and previous.kind == "arc":
        cost = cost + cfg.w_smooth * np.abs(kappa - previous.kappa)
    cost = np.where(safe, cost, np.inf)
    b = int(np.argmin(cost))
    k, v, L = float(kappa[b]), float(speed[b]), float(length[b])
    nsteps = int(min(max(math.ceil(L / (v * sample_time)), 2), cfg.horizon_samples))
    sgrid = v * sample_time * np.arange(nsteps + 1)
    x, y, th = arc_points(k, sgrid)
    wx, wy = _to_world(pose, x, y)
    return Plan("arc", k, v, L, (float(gwx[b]), float(gwy[b])), float(cost[b]), float(clear[b]),
                np.column_stack((wx, wy)), pose[2] + th, feasible)


def guard_speed(pose: tuple[float, float, float], v: float, w: float, obstacles: np.ndarray, sample_time: float,
                cfg: PlannerConfig = PlannerConfig()) -> float:
    """The largest of ``v, v/2, v/4, 0`` (m/s) whose motion over one sample with turn rate ``w`` keeps the
    robot's disc (``robot_radius + guard_margin``) off every obstacle point, or, if the robot is already
    closer than that, does not bring it any closer. ``0`` (a turn in place) is always allowed: the footprint
    is a disc about the centre."""
    if v == 0.0 or obstacles.shape[0] == 0:
        return v
    tree = cKDTree(obstacles)
    need = cfg.robot_radius + cfg.guard_margin
    c0 = float(tree.query(np.array(pose[:2]))[0])
    floor = min(need, c0 - 1e-3)
    s_unit = np.linspace(0.2, 1.0, 5)
    for f in (1.0, 0.5, 0.25):
        s = f * v * sample_time * s_unit
        x, y, _ = arc_points(w / (f * v), s)
        wx, wy = _to_world(pose, x, y)
        d, _ = tree.query(np.column_stack((wx, wy)))
        if np.all(d >= floor):
            return f * v
    return 0.0

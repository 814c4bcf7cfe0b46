"""One reaching episode of Section 4.5: sense, localize, detect, plan, track, at T0 = 0.2 s.

Each sample n (time ``t = n T0``):

1. **sense** — the laser scans from the true pose (the person drawn unless hidden by a fault);
2. **localize** — EKF-SLAM updates the odometry-predicted estimate with the scan's lines and corners
   (``use_slam=False``: odometry alone);
3. **detect** — scan differencing against past scans, ego-motion compensated with the estimated poses
   (localizing first gives detection the corrected pose **[choice]**);
4. **plan** — the Monte-Carlo arc planner from the estimated pose to the agent's estimate;
5. **track** — :class:`boundtrack.control.ConstrainedController` (``Limits(1.0, 2.5)``) follows the new plan
   from the estimated pose, so ``|v| <= 1``, ``|w| <= 2.5`` at every sample; a last safety check
   (:func:`boundtrack.casestudy.planner.guard_speed`) cuts the speed of a command whose own motion would
   bring the footprint within 3 cm of a laser return or mapped corner (turning in place is always allowed);
6. the true robot moves (exact arc under zero-order hold, :class:`boundtrack.sim.plants.ArcPlant`; a move
   that would bring the footprint into a wall is blocked — only its turn happens — and counted as a
   contact), the encoders report the sent motion with noise (and slip, as a fault), the filter predicts,
   the agent walks.

The episode ends when the *true* robot-agent distance is within ``reach_radius`` (1 m; the experimenter's
criterion of Fig. 18) or at ``time_limit``. Row n of every array is sample n (docs/design.md).
Random streams: the generator passed in is split (``Generator.spawn``) into independent streams for the
agent, the laser, the odometry, the planner and the faults, so e.g. the agent walks the same path with and
without SLAM for one seed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from boundtrack.casestudy.agent import AgentConfig, start_agent, step_agent
from boundtrack.casestudy.detection import DetectorConfig, DetectorState, detect
from boundtrack.casestudy.features import FeatureConfig, extract
from boundtrack.casestudy.laser import LaserConfig, Person, robot_to_world, take_scan
from boundtrack.casestudy.planner import Plan, PlannerConfig, guard_speed, plan, rotate_plan
from boundtrack.casestudy.slam import (
    LINE,
    SlamConfig,
    SlamState,
    associate,
    initial_state,
    odometry_cov,
    predict,
)
from boundtrack.casestudy.world import ROBOT_RADIUS, World
from boundtrack.control import ConstrainedController
from boundtrack.control.base import Controller
from boundtrack.core.angles import wrap
from boundtrack.core.params import Limits, check_finite, check_positive
from boundtrack.sim.plants import ArcPlant

STAGES = ("scan", "slam", "detection", "planning", "control")


@dataclass(frozen=True, slots=True)
class FaultConfig:
    """Injected faults (``--faults``).

    dropout : extra probability that a beam returns nothing.
    hide_start, hide_duration : s; the person is invisible to the laser in that window (None: never).
    slip_rate : probability per sample that a wheel-slip event starts; during ``slip_duration`` s the robot
        moves only ``slip_factor`` of the commanded distance while the encoders report all of it.
    """

    dropout: float = 0.0
    hide_start: float | None = None
    hide_duration: float = 2.0
    slip_rate: float = 0.0
    slip_duration: float = 1.0
    slip_factor: float = 0.6

    @staticmethod
    def standard() -> FaultConfig:
        """The fault set of ``--faults``: 5 % dropouts, agent hidden for 2 s from t = 2 s, odometry slip."""
        return FaultConfig(dropout=0.05, hide_start=2.0, hide_duration=2.0, slip_rate=0.03)


@dataclass(frozen=True, slots=True)
class EpisodeConfig:
    """Everything that defines an episode besides the world and the seed. T0 = 0.2 s, Limits(1, 2.5)."""

    sample_time: float = 0.2
    limits: Limits = Limits(1.0, 2.5)
    reach_radius: float = 1.0
    time_limit: float = 60.0
    use_slam: bool = True
    laser: LaserConfig = LaserConfig()
    agent: AgentConfig = AgentConfig()
    detector: DetectorConfig = DetectorConfig()
    features: FeatureConfig = FeatureConfig()
    slam: SlamConfig = SlamConfig()
    planner: PlannerConfig = PlannerConfig()
    faults: FaultConfig = FaultConfig()
    person_legs: bool = True
    memory_scans: int = 10
    search_after: float = 2.0
    #: Builds the tracker from (limits, sample_time); the CLI passes a controller spec's ``build``.
    controller: Callable[[Limits, float], Controller] = ConstrainedController
    start_sd: tuple[float, float, float] = (1e-4, 1e-4, 1e-4)

    def __post_init__(self) -> None:
        check_positive("sample_time", self.sample_time)
        check_positive("reach_radius", self.reach_radius)
        check_positive("time_limit", self.time_limit)
        check_finite("dropout", self.faults.dropout)
        if not 0.0 <= self.faults.dropout < 1.0:
            raise ValueError(f"dropout: must lie in [0, 1), got {self.faults.dropout}")
        if len(self.start_sd) != 3 or not all(math.isfinite(v) and v > 0 for v in self.start_sd):
            raise ValueError(f"start_sd: expected three positive numbers (m, m, rad), got {self.start_sd}")


@dataclass(frozen=True, eq=False)
class EpisodeResult:
    """Arrays of one episode, one row per sample (N rows), plus the map and a summary.

    t (N,) s; pose, pose_est (N, 3) true and estimated (x m, y m, theta rad); pose_cov (N, 3, 3);
    agent, agent_est (N, 2) m (agent_est NaN before the first detection); det_xy (N, 2) the measurement
    (NaN if none); detected, in_field, hidden (N,) bool; v, w (N,) commands sent, m/s rad/s; v_cmd, w_cmd the
    law's output; kv, kw (N,); status (N,) str; distance (N,) true robot-agent distance m; clearance (N,) m;
    plan_kind (N,) str; plan_speed (N,) m/s; timings (N, 5) s per stage in :data:`STAGES` order;
    ranges, valid (N, B) the raw scans; plans: list of (K, 2) reference points per sample; map_mu,
    map_kinds: the final SLAM features; line_extents: per line feature, two world endpoints (2, 2) of what was
    seen (NaN if never); nees (N,) pose NEES; summary: dict of the scalar results.
    """

    world: World
    config: EpisodeConfig
    arrays: dict[str, np.ndarray]
    plans: list[np.ndarray]
    map_mu: np.ndarray
    map_kinds: tuple[str, ...]
    line_extents: np.ndarray
    summary: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = object.__getattribute__(self, "arrays")
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)


def _in_world_bounds(world: World, xy: np.ndarray) -> bool:
    return bool(world.clearance(xy)[0] >= ROBOT_RADIUS)


def run_episode(world: World, rng: np.random.Generator, config: EpisodeConfig = EpisodeConfig()) -> EpisodeResult:
    """Run one episode in ``world`` with the random streams spawned from ``rng``. Pure: no I/O."""
    cfg = config
    t0 = cfg.sample_time
    # A sixth stream for the start error leaves the first five (and so the agent's walk) as they were.
    r_agent, r_laser, r_odo, r_plan, r_fault, r_start = rng.spawn(6)
    laser = LaserConfig(fov=cfg.laser.fov, beams=cfg.laser.beams, max_range=cfg.laser.max_range,
                        min_range=cfg.laser.min_range, sigma=cfg.laser.sigma,
                        dropout=1.0 - (1.0 - cfg.laser.dropout) * (1.0 - cfg.faults.dropout))
    controller = cfg.controller(cfg.limits, t0)
    plant = ArcPlant(t0)
    state = plant.initial(world.robot_start)
    agent = start_agent(world, cfg.agent, r_agent)
    # The robot is placed at the start pose to within start_sd: the filter starts from a draw of that error
    # with that covariance (a consistent prior, as the Monte-Carlo NEES test requires).
    err0 = r_start.standard_normal(3) * np.asarray(cfg.start_sd)
    start_est = tuple(float(p + e) for p, e in zip(world.robot_start, err0, strict=True))
    slam: SlamState = initial_state((start_est[0], start_est[1], wrap(start_est[2])), cfg.start_sd)
    det_state = DetectorState()
    slip_left = 0.0
    v_plan_prev = 0.0
    prev_plan: Plan | None = None
    memory: list[np.ndarray] = []
    n_max = round(cfg.time_limit / t0) + 1
    line_ext: dict[int, list[np.ndarray]] = {}
    cols: dict[str, list[Any]] = {k: [] for k in (
        "t", "pose", "pose_est", "pose_cov", "agent", "agent_est", "det_xy", "detected", "in_field", "hidden",
        "v", "w", "v_cmd", "w_cmd", "kv", "kw", "status", "distance", "clearance", "plan_kind", "plan_speed",
        "timings", "ranges", "valid", "source", "contact", "guard")}
    plans: list[np.ndarray] = []
    reached = False
    last_track_time = -math.inf
    for n in range(n_max):
        t = n * t0
        pose = (state[0], state[1], wrap(state[2]))  # logged and sensed with the heading wrapped
        hidden = cfg.faults.hide_start is not None and \
            cfg.faults.hide_start <= t < cfg.faults.hide_start + cfg.faults.hide_duration
        person = None if hidden else Person((agent.x, agent.y), agent.heading, legs=cfg.person_legs)
        tm = [0.0] * 5
        c0 = time.perf_counter()
        scan = take_scan(pose, world.walls, person, laser, r_laser)
        c1 = time.perf_counter()
        tm[0] = c1 - c0
        if cfg.use_slam:
            lines, corners = extract(scan, cfg.features)
            slam, info = associate(slam, lines, corners, cfg.slam)
            est = slam.pose
            for li, j in enumerate(info.line_matches):
                if j >= 0:
                    line_ext.setdefault(j, []).append(robot_to_world(lines[li].ends, est))
        est = slam.pose
        c2 = time.perf_counter()
        tm[1] = c2 - c1
        det_state, det = detect(det_state, scan, est, t, laser, cfg.detector)
        c3 = time.perf_counter()
        tm[2] = c3 - c2
        dist = math.hypot(agent.x - pose[0], agent.y - pose[1])
        pts = scan.points_world(est)
        memory = (memory + [pts[::2]])[-cfg.memory_scans:]
        est_xy = det.estimate if math.isfinite(det.estimate[0]) else None
        if det.detected:
            last_track_time = t
        obstacles = np.vstack(memory + [slam.mu[3:].reshape(-1, 2)[[k != LINE for k in slam.kinds]]])
        if est_xy is None and t >= cfg.search_after:
            pl: Plan = rotate_plan(est, est[2] + math.pi / 2, cfg.limits, t0)
        else:
            pl = plan(est, est_xy, det.velocity, obstacles, cfg.limits, t0, v_plan_prev, r_plan, cfg.planner,
                      previous=prev_plan)
        prev_plan = pl
        v_plan_prev = pl.speed
        c4 = time.perf_counter()
        tm[3] = c4 - c3
        cmd = controller.step(est, pl.reference(t0), 0)
        v_send = guard_speed(est, cmd.v, cmd.w, obstacles, t0, cfg.planner)
        c5 = time.perf_counter()
        tm[4] = c5 - c4
        # --- log row n -------------------------------------------------------------------------------------
        cols["t"].append(t)
        cols["pose"].append(pose)
        cols["pose_est"].append(est)
        cols["pose_cov"].append(slam.P[:3, :3].copy())
        cols["agent"].append((agent.x, agent.y))
        cols["agent_est"].append(det.estimate)
        cols["det_xy"].append(det.xy)
        cols["detected"].append(det.detected)
        cols["in_field"].append(int(np.count_nonzero(scan.on_person)) >= cfg.detector.min_points)
        cols["hidden"].append(hidden)
        cols["source"].append(det.source)
        cols["distance"].append(dist)
        cols["clearance"].append(float(world.clearance(np.array(pose[:2]))[0]))
        cols["plan_kind"].append(pl.kind)
        cols["plan_speed"].append(pl.speed)
        cols["timings"].append(tm)
        cols["ranges"].append(scan.ranges)
        cols["valid"].append(scan.valid)
        plans.append(pl.xy)
        if dist <= cfg.reach_radius:
            reached = True
            # The system stops: no command is sent at the last sample.
            for k, val in (("v", 0.0), ("w", 0.0), ("v_cmd", 0.0), ("w_cmd", 0.0), ("kv", math.nan),
                           ("kw", math.nan), ("status", "stopped"), ("contact", False), ("guard", False)):
                cols[k].append(val)
            break
        for k, val in (("v", v_send), ("w", cmd.w), ("v_cmd", cmd.v_cmd), ("w_cmd", cmd.w_cmd), ("kv", cmd.kv),
                       ("kw", cmd.kw), ("status", cmd.status), ("guard", v_send != cmd.v)):
            cols[k].append(val)
        # --- the world moves --------------------------------------------------------------------------------
        if slip_left <= 0.0 and cfg.faults.slip_rate > 0.0 and r_fault.random() < cfg.faults.slip_rate:
            slip_left = cfg.faults.slip_duration
        factor = cfg.faults.slip_factor if slip_left > 0.0 else 1.0
        slip_left -= t0
        new = plant.step(state, factor * v_send, factor * cmd.w)
        contact = world.crosses(np.array(pose[:2]), np.array(new[:2])) or not _in_world_bounds(world, np.array(new[:2]))
        cols["contact"].append(bool(contact))
        # A move into a wall is blocked; the disc footprint can still turn about its centre.
        state = new if not contact else (state[0], state[1], new[2])
        # Encoders: the commanded motion (what the wheels turned), with noise of the filter's own model.
        ds, dth = v_send * t0, cmd.w * t0
        sd = np.sqrt(np.diag(odometry_cov(ds, dth, cfg.slam.odometry)))
        noise = r_odo.standard_normal(2) * sd
        slam = predict(slam, ds + noise[0], dth + noise[1], cfg.slam)
        agent = step_agent(agent, world, cfg.agent, t0, r_agent)
    _ = last_track_time
    arrays = {k: np.array(v) for k, v in cols.items()}
    ext = np.full((slam.n_features, 2, 2), np.nan)
    for j, segs in line_ext.items():
        ext[j] = _extent(slam, j, np.concatenate(segs))
    res = EpisodeResult(world, cfg, arrays, plans, slam.mu[3:].copy(), slam.kinds, ext)
    object.__setattr__(res, "summary", episode_summary(res, reached))
    return res


def _extent(slam: SlamState, j: int, pts: np.ndarray) -> np.ndarray:
    """The two extreme points (2, 2) of ``pts`` projected on line feature ``j`` of the final map."""
    rho, alpha = slam.feature(j)
    nrm = np.array([math.cos(alpha), math.sin(alpha)])
    d = np.array([-nrm[1], nrm[0]])
    s = pts @ d
    base = rho * nrm
    return np.array([base + s.min() * d, base + s.max() * d])


def pose_errors(res: EpisodeResult) -> np.ndarray:
    """Estimate errors ``true - estimate`` (N, 3), heading wrapped."""
    e = res.arrays["pose"] - res.arrays["pose_est"]
    e[:, 2] = np.array([wrap(a) for a in e[:, 2]])
    return e


def agent_in_estimate_frame(res: EpisodeResult) -> np.ndarray:
    """Where the true agent is, expressed through the estimated robot pose (N, 2): ``est (+) (true (-) agent)``.

    This is the position a perfect detector would report given the robot's own pose estimate.
    """
    a = res.arrays
    p, q, g = a["pose"], a["pose_est"], a["agent"]
    dx, dy = g[:, 0] - p[:, 0], g[:, 1] - p[:, 1]
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    rx, ry = c * dx + s * dy, -s * dx + c * dy
    c2, s2 = np.cos(q[:, 2]), np.sin(q[:, 2])
    return np.column_stack((q[:, 0] + c2 * rx - s2 * ry, q[:, 1] + s2 * rx + c2 * ry))


def nees(res: EpisodeResult) -> np.ndarray:
    """Pose NEES ``e^T P^-1 e`` per sample (N,), 3 dof."""
    e = pose_errors(res)
    P = res.arrays["pose_cov"]
    return np.einsum("ni,ni->n", e, np.linalg.solve(P, e[..., None])[..., 0])


def episode_summary(res: EpisodeResult, reached: bool) -> dict[str, Any]:
    """The scalar results of an episode (see docs/casestudy.md for each field)."""
    a = res.arrays
    t = a["t"]
    e = pose_errors(res)
    det = a["detected"]
    xy = a["det_xy"]
    # A detection is judged in the robot's frame: the true agent is moved through the robot's estimated
    # pose, so that localization drift (which moves detection and robot together) is not counted as a
    # detection error. The world-frame judgement is reported as well.
    rel = agent_in_estimate_frame(res)
    good = det & (np.hypot(xy[:, 0] - rel[:, 0], xy[:, 1] - rel[:, 1]) <= 0.5)
    good_world = det & (np.hypot(xy[:, 0] - a["agent"][:, 0], xy[:, 1] - a["agent"][:, 1]) <= 0.5)
    in_field = a["in_field"]
    tm = a["timings"]
    total = tm.sum(axis=1)
    statuses, counts = np.unique(a["status"], return_counts=True)
    nn = nees(res)
    return {
        "world": res.world.name,
        "slam": res.config.use_slam,
        "reached": bool(reached),
        "time_to_reach": float(t[-1]) if reached else None,
        "duration": float(t[-1]),
        "samples": int(t.size),
        "initial_distance": float(a["distance"][0]),
        "final_distance": float(a["distance"][-1]),
        "min_clearance": float(np.min(a["clearance"])),
        "contacts": int(np.count_nonzero(a["contact"])),
        "guarded": int(np.count_nonzero(a["guard"])),
        "max_abs_v": float(np.max(np.abs(a["v"]))),
        "max_abs_w": float(np.max(np.abs(a["w"]))),
        "position_rmse": float(math.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2))),
        "heading_rmse": float(math.sqrt(np.mean(e[:, 2] ** 2))),
        "heading_rmse_deg": float(math.degrees(math.sqrt(np.mean(e[:, 2] ** 2)))),
        "final_position_error": float(math.hypot(e[-1, 0], e[-1, 1])),
        "nees_mean": float(np.mean(nn)),
        "nees_below_7.81": float(np.mean(nn <= 7.815)),
        "detections": int(np.count_nonzero(det)),
        "true_detections": int(np.count_nonzero(good)),
        "false_detections": int(np.count_nonzero(det & ~good)),
        "missed_detections": int(np.count_nonzero(in_field & ~det)),
        "in_field_samples": int(np.count_nonzero(in_field)),
        "detected_in_field": int(np.count_nonzero(in_field & good)),
        "precision": float(np.count_nonzero(good) / max(int(np.count_nonzero(det)), 1)),
        "recall": float(np.count_nonzero(in_field & good) / max(int(np.count_nonzero(in_field)), 1)),
        "precision_world": float(np.count_nonzero(good_world) / max(int(np.count_nonzero(det)), 1)),
        "map_features": len(res.map_kinds),
        "map_lines": int(sum(k == LINE for k in res.map_kinds)),
        "map_corners": int(sum(k != LINE for k in res.map_kinds)),
        "status_counts": {str(s): int(c) for s, c in zip(statuses, counts, strict=True)},
        "step_ms_median": float(1e3 * np.median(total)),
        "step_ms_p99": float(1e3 * np.percentile(total, 99)),
        "stage_ms_mean": {s: float(1e3 * tm[:, i].mean()) for i, s in enumerate(STAGES)},
    }

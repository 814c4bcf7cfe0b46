"""Detection of the moving agent by scan differencing, and its constant-velocity track (Section 4.5).

1. **Ego-motion compensation**: each stored past scan (its returns, and its no-return beams as free space up
   to max range) is moved into the current robot frame with the estimated pose increment.
2. **Differencing**: a current beam is *dynamic* where its range is shorter, by more than
   ``max(min_diff, 3 sigma)``, than what a past scan saw at that bearing — the smaller of the two compensated
   past points on either side of the bearing, so depth edges are not mistaken for motion, and farther than
   ``point_gap`` from every past return (grazing surfaces). Bearings no past beam covered are unknown.
   **[choice]** the current scan is compared with the scans
   ``lags`` samples back (1, 3 and 5: 0.2-1 s), a beam being dynamic if it is for any of them: at 0.2-0.6 m/s a
   person moves only 4-12 cm in one 0.2 s sample, less than the threshold.
3. **Clustering** of dynamic points (gap < ``cluster_gap``), kept when person-sized (3-40 points, 0.1-0.8 m)
   and isolated: the scan segment they belong to is itself no longer than ``max_size`` (a piece of a wall is
   not a person, even when differencing flags it); returns from surfaces seen at grazing incidence
   (< ``min_incidence``) are never dynamic.
4. **Matching**: with several clusters, the one nearest the track's prediction (within ``match_gate``).
5. **Track confirmation** **[choice]**: when no dynamic cluster matches but the track is fresh, an isolated
   person-sized scan segment within ``confirm_gate`` of the prediction is taken as the detection (a person
   walking straight away from the laser makes no range *decrease* at all).
6. **Prediction on misses**: constant velocity (a Kalman CV track, :class:`Track`), for at most
   ``max_predict`` s.

The detection is the cluster's centroid in the world frame, pushed ``centroid_offset`` m away from the robot
(the laser sees only the near side of a body).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from boundtrack.casestudy.laser import LaserConfig, Scan, robot_to_world


@dataclass(frozen=True, slots=True)
class DetectorConfig:
    """Thresholds of the detector (m, s, counts); see the module docstring."""

    min_diff: float = 0.15
    sigma: float = 0.01
    lags: tuple[int, ...] = (1, 3, 5)
    cluster_gap: float = 0.2
    min_points: int = 3
    max_points: int = 40
    min_size: float = 0.1
    max_size: float = 0.8
    far_margin: float = 0.3
    match_gate: float = 1.5
    confirm: bool = True
    confirm_gate: float = 0.6
    confirm_window: float = 2.0
    max_predict: float = 3.0
    centroid_offset: float = 0.07
    meas_sd: float = 0.08
    accel_psd: float = 0.3
    point_gap: float = 0.15
    min_incidence: float = math.radians(12.0)

    def __post_init__(self) -> None:
        if not self.lags or min(self.lags) < 1:
            raise ValueError(f"lags: expected positive sample lags, got {self.lags}")
        for name in ("min_diff", "cluster_gap", "max_size", "match_gate", "max_predict"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)}")


@dataclass(frozen=True, eq=False)
class Track:
    """Constant-velocity Kalman track of the agent: state ``s = (x, y, vx, vy)`` (m, m/s) at time ``t`` (s),
    covariance ``P (4, 4)``, and the number of detections so far.

    Process noise: white acceleration of spectral density ``q`` (m^2/s^3) per axis; measurement noise
    ``r`` (m) per axis. **[choice]** a Kalman filter rather than differences of successive detections: a
    centroid is ~0.1 m noisy, so a 0.2 s difference would give a 0.5 m/s-noisy velocity.
    """

    s: np.ndarray
    P: np.ndarray
    t: float
    hits: int

    @property
    def x(self) -> float:
        """Estimated x position of the agent at time ``t``, m."""
        return float(self.s[0])

    @property
    def y(self) -> float:
        """Estimated y position of the agent at time ``t``, m."""
        return float(self.s[1])

    @property
    def velocity(self) -> tuple[float, float]:
        """Estimated velocity ``(vx, vy)`` of the agent, m/s."""
        return float(self.s[2]), float(self.s[3])

    def predict(self, t: float, max_predict: float) -> tuple[float, float]:
        """Constant-velocity prediction of the position at time ``t`` (held after ``max_predict`` s)."""
        dt = min(max(t - self.t, 0.0), max_predict)
        return float(self.s[0] + self.s[2] * dt), float(self.s[1] + self.s[3] * dt)


def track_start(z: np.ndarray, t: float, r: float, v_sd: float = 0.6) -> Track:
    """A new track at measurement ``z (2,)``, velocity unknown (``v_sd`` m/s)."""
    return Track(np.array([z[0], z[1], 0.0, 0.0]), np.diag([r * r, r * r, v_sd * v_sd, v_sd * v_sd]), t, 1)


def track_update(tr: Track, z: np.ndarray, t: float, q: float, r: float, v_max: float = 1.0) -> Track:
    """Predict ``tr`` to time ``t`` and update it with the position measurement ``z (2,)``."""
    dt = max(t - tr.t, 0.0)
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    q1 = np.array([[dt ** 3 / 3.0, dt ** 2 / 2.0], [dt ** 2 / 2.0, dt]]) * q
    Q = np.zeros((4, 4))
    Q[np.ix_([0, 2], [0, 2])] = q1
    Q[np.ix_([1, 3], [1, 3])] = q1
    s = F @ tr.s
    P = F @ tr.P @ F.T + Q
    H = np.zeros((2, 4))
    H[0, 0] = H[1, 1] = 1.0
    S = H @ P @ H.T + r * r * np.eye(2)
    K = np.linalg.solve(S, H @ P).T
    s = s + K @ (z - H @ s)
    IKH = np.eye(4) - K @ H
    P = IKH @ P @ IKH.T + r * r * K @ K.T
    sp = math.hypot(s[2], s[3])
    if sp > v_max:  # a walking person: cap what noise can make of the velocity
        s[2:] *= v_max / sp
    return Track(s, P, t, tr.hits + 1)


@dataclass(frozen=True, slots=True)
class DetectorState:
    """Past scans ``(ranges, valid, pose estimate)``, newest last, and the track (None before the first hit)."""

    history: tuple[tuple[np.ndarray, np.ndarray, tuple[float, float, float]], ...] = ()
    track: Track | None = None


@dataclass(frozen=True, slots=True)
class Detection:
    """Outcome at one sample: ``detected`` (a measurement was made), ``xy`` (it, world m, NaN if none),
    ``estimate`` (measurement or prediction, NaN before any), ``velocity`` m/s, ``source``
    (``difference``/``confirm``/``predict``/``none``), ``clusters`` (person-sized dynamic clusters),
    ``dynamic`` (bool per beam)."""

    detected: bool
    xy: tuple[float, float]
    estimate: tuple[float, float]
    velocity: tuple[float, float]
    source: str
    clusters: int
    dynamic: np.ndarray = field(repr=False)


def dynamic_beams(past_ranges: np.ndarray, past_valid: np.ndarray, past_pose: tuple[float, float, float],
                  scan: Scan, pose: tuple[float, float, float], laser: LaserConfig, cfg: DetectorConfig
                  ) -> np.ndarray:
    """Bool (B,): current beams shorter than the ego-motion-compensated past scan at that bearing."""
    a = scan.angles
    r_past = np.where(past_valid, past_ranges, laser.max_range)  # no return = free up to max range
    pts = np.column_stack((r_past * np.cos(a), r_past * np.sin(a)))
    w = robot_to_world(pts, past_pose)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy = w[:, 0] - pose[0], w[:, 1] - pose[1]
    px, py = c * dx + s * dy, -s * dx + c * dy
    b = np.arctan2(py, px)
    r = np.hypot(px, py)
    order = np.argsort(b)
    b, r = b[order], r[order]
    k = np.searchsorted(b, a)
    lo, hi = np.clip(k - 1, 0, b.size - 1), np.clip(k, 0, b.size - 1)
    # Both neighbours must exist and be close in bearing, else the bearing is unknown.
    res = laser.resolution
    known = (k > 0) & (k < b.size) & (np.abs(b[hi] - b[lo]) < 3.0 * res)
    ref = np.minimum(r[lo], r[hi])
    thr = max(cfg.min_diff, 3.0 * cfg.sigma)
    dyn = known & scan.valid & (scan.ranges < ref - thr) & (scan.ranges < laser.max_range - cfg.far_margin)
    cand = np.flatnonzero(dyn)
    if cand.size:
        # A point within point_gap of a past return is a static surface seen at a grazing angle (where
        # small pose errors move the range a lot), not something that moved in.
        past = np.column_stack((px, py))[past_valid]
        if past.shape[0]:
            cx = scan.ranges[cand] * np.cos(a[cand])
            cy = scan.ranges[cand] * np.sin(a[cand])
            d2 = (cx[:, None] - past[None, :, 0]) ** 2 + (cy[:, None] - past[None, :, 1]) ** 2
            dyn[cand[np.min(d2, axis=1) < cfg.point_gap ** 2]] = False
    return dyn


def clusters(points: np.ndarray, cfg: DetectorConfig) -> list[np.ndarray]:
    """Split ordered points ``(K, 2)`` where consecutive ones are farther than ``cluster_gap``; keep the
    person-sized groups (``min_points..max_points`` points, extent ``min_size..max_size`` m)."""
    if points.shape[0] == 0:
        return []
    gap = np.hypot(*np.diff(points, axis=0).T)
    out = []
    for g in np.split(points, np.flatnonzero(gap > cfg.cluster_gap) + 1):
        if not cfg.min_points <= g.shape[0] <= cfg.max_points:
            continue
        ext = float(np.max(np.hypot(g[:, 0] - g[:, None, 0], g[:, 1] - g[:, None, 1])))
        if cfg.min_size <= ext <= cfg.max_size:
            out.append(g)
    return out


def _isolated(scan: Scan, cfg: DetectorConfig) -> np.ndarray:
    """Bool (B,): beams whose whole scan segment (consecutive returns closer than ``cluster_gap``) is at most
    ``max_size`` long. A person is an isolated small segment; a piece of a longer surface is a wall that only
    looks new (seen edge-on before, say), whatever the differencing says."""
    out = np.zeros(scan.ranges.shape, dtype=bool)
    idx = np.flatnonzero(scan.valid)
    if idx.size == 0:
        return out
    r, a = scan.ranges[idx], scan.angles[idx]
    pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
    gap = np.hypot(*np.diff(pts, axis=0).T)
    for seg in np.split(np.arange(idx.size), np.flatnonzero(gap > cfg.cluster_gap) + 1):
        p = pts[seg]
        if float(np.hypot(*(p.max(axis=0) - p.min(axis=0)))) <= cfg.max_size:
            out[idx[seg]] = True
    return out


def _grazing(scan: Scan, cfg: DetectorConfig) -> np.ndarray:
    """Bool (B,): returns from a surface seen at less than ``min_incidence`` (the local surface, from the two
    neighbouring returns when both are within ``cluster_gap``, nearly along the beam). There a pose error of
    a centimetre moves the range by decimetres, and a face seen edge-on one scan earlier appears from nowhere."""
    out = np.zeros(scan.ranges.shape, dtype=bool)
    r, a = scan.ranges, scan.angles
    x, y = r * np.cos(a), r * np.sin(a)
    tx, ty = x[2:] - x[:-2], y[2:] - y[:-2]
    ok = scan.valid[2:] & scan.valid[:-2] & scan.valid[1:-1]
    near = (np.hypot(x[2:] - x[1:-1], y[2:] - y[1:-1]) < cfg.cluster_gap) & \
        (np.hypot(x[:-2] - x[1:-1], y[:-2] - y[1:-1]) < cfg.cluster_gap)
    tn = np.maximum(np.hypot(tx, ty), 1e-12)
    sin_inc = np.abs(np.cos(a[1:-1]) * ty - np.sin(a[1:-1]) * tx) / tn  # |beam x tangent|
    out[1:-1] = ok & near & (sin_inc < math.sin(cfg.min_incidence))
    return out


def _centre(group_robot: np.ndarray, pose: tuple[float, float, float], cfg: DetectorConfig) -> np.ndarray:
    m = group_robot.mean(axis=0)
    m = m + cfg.centroid_offset * m / max(float(np.hypot(*m)), 1e-9)
    return robot_to_world(m[None, :], pose)[0]


def _segments(scan: Scan, cfg: DetectorConfig) -> list[np.ndarray]:
    """Isolated person-sized segments of the whole scan (robot frame), for track confirmation."""
    pts = scan.points_robot()
    return clusters(pts, DetectorConfig(cluster_gap=cfg.cluster_gap, min_points=2, max_points=cfg.max_points,
                                        min_size=0.05, max_size=cfg.max_size))


def detect(state: DetectorState, scan: Scan, pose: tuple[float, float, float], t: float, laser: LaserConfig,
           cfg: DetectorConfig = DetectorConfig()) -> tuple[DetectorState, Detection]:
    """One detector step with the scan taken at time ``t`` s from the estimated ``pose``."""
    dyn = np.zeros(scan.ranges.shape, dtype=bool)
    # Until the history is long enough, the oldest scan stands in for the missing lags.
    for lag in sorted({min(lag, len(state.history)) for lag in cfg.lags} - {0}):
        pr, pv, pp = state.history[-lag]
        dyn |= dynamic_beams(pr, pv, pp, scan, pose, laser, cfg)
    dyn &= _isolated(scan, cfg) & ~_grazing(scan, cfg)
    a, r = scan.angles[dyn], scan.ranges[dyn]
    groups = clusters(np.column_stack((r * np.cos(a), r * np.sin(a))), cfg)
    cands = [_centre(g, pose, cfg) for g in groups]
    track = state.track
    pred = track.predict(t, cfg.max_predict) if track is not None else None
    fresh = track is not None and t - track.t <= cfg.max_predict
    z: np.ndarray | None = None
    source = "none"
    if cands:
        if fresh and pred is not None:
            d = [math.hypot(c[0] - pred[0], c[1] - pred[1]) for c in cands]
            i = int(np.argmin(d))
            if d[i] <= cfg.match_gate + 0.6 * (t - track.t):  # type: ignore[union-attr]
                z, source = cands[i], "difference"
        else:
            i = int(np.argmax([g.shape[0] for g in groups]))
            z, source = cands[i], "difference"
    if z is None and cfg.confirm and fresh and pred is not None and t - track.t <= cfg.confirm_window:  # type: ignore[union-attr]
        segs = [_centre(g, pose, cfg) for g in _segments(scan, cfg)]
        if segs:
            d = [math.hypot(c[0] - pred[0], c[1] - pred[1]) for c in segs]
            i = int(np.argmin(d))
            if d[i] <= cfg.confirm_gate:
                z, source = segs[i], "confirm"
    history = (state.history + ((scan.ranges, scan.valid, pose),))[-max(cfg.lags):]
    if z is not None:
        if track is None or not fresh:
            new = track_start(z, t, cfg.meas_sd)
        else:
            new = track_update(track, z, t, cfg.accel_psd, cfg.meas_sd)
        xy = (float(z[0]), float(z[1]))
        return DetectorState(history, new), Detection(True, xy, xy, new.velocity, source, len(groups), dyn)
    nan2 = (math.nan, math.nan)
    if track is None:
        return DetectorState(history, None), Detection(False, nan2, nan2, (0.0, 0.0), "none", len(groups), dyn)
    est = track.predict(t, cfg.max_predict)
    return (DetectorState(history, track),
            Detection(False, nan2, (float(est[0]), float(est[1])), track.velocity, "predict", len(groups), dyn))

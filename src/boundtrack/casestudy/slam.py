"""EKF-SLAM with wall (line) and corner features (SPEC §6), as pure functions on an immutable state.

State ``mu = [x, y, th, f_1 (2), f_2 (2), ...]`` with covariance ``P``; a feature is a global line
``(rho, alpha)`` with ``x cos(alpha) + y sin(alpha) = rho`` or a corner point ``(xc, yc)`` tagged convex /
concave. Every function takes a :class:`SlamState` and returns a new one (nothing is mutated).

- Prediction (:func:`predict`): odometry increments ``(ds m, dth rad)`` through Eq. 2 written with the
  mid-sample heading, ``x += ds cos(th + dth/2)`` **[choice]** (second-order in ``dth``: the Euler form of Eq. 2
  is off by ``ds dth / 2`` sideways, ~3 cm per sample at the case study's turn rates); noise ``Q`` grows with
  ``|ds|`` and ``|dth|`` (:func:`odometry_cov`).
- Line observation (:func:`observe_line`): ``rho_r = rho - (x cos alpha + y sin alpha)``,
  ``alpha_r = wrap(alpha - th)``, flipped (``-rho_r``, ``alpha_r + pi``) when ``rho_r < 0``.
- Corner observation (:func:`observe_corner`): range and bearing.
- Update (:func:`update`): Joseph form ``P = (I-KH) P (I-KH)^T + K R K^T``, one feature at a time.
- Association (:func:`associate`): nearest neighbour by Mahalanobis distance with a chi-square gate
  (5.99, 2 dof, 95 %); an observation farther than ``new_gate`` from every feature of its kind and well
  observed is added by :func:`augment`; anything in between is discarded as ambiguous.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from boundtrack.casestudy.features import CornerObs, LineObs
from boundtrack.core.angles import wrap

LINE, CONVEX, CONCAVE = "line", "convex", "concave"


@dataclass(frozen=True, slots=True)
class OdometryNoise:
    """Odometry noise model, standard deviations per sample.

    ``sd_ds = k_ds |ds| + c_ds`` (m) and ``sd_dth = k_dth |dth| + k_dth_ds |ds| + c_dth`` (rad).
    The same model drives the simulated encoders and the filter's ``Q`` (so the filter is consistent).
    """

    k_ds: float = 0.02
    c_ds: float = 0.002
    k_dth: float = 0.02
    k_dth_ds: float = 0.01
    c_dth: float = 0.002

    def __post_init__(self) -> None:
        for name in ("k_ds", "c_ds", "k_dth", "k_dth_ds", "c_dth"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"{name}: must be finite and >= 0, got {v}")


@dataclass(frozen=True, slots=True)
class SlamConfig:
    """Filter settings: ``gate`` (chi-square, 2 dof, 95 %), ``new_gate`` (min distance to add a feature),
    the odometry noise, the minimum points/length of a line to be added, and whether corners are used."""

    gate: float = 5.99
    new_gate: float = 30.0
    odometry: OdometryNoise = OdometryNoise()
    q_inflation: float = 1.0
    new_line_points: int = 12
    new_line_length: float = 1.0
    use_corners: bool = True
    max_features: int = 60


@dataclass(frozen=True, eq=False)
class SlamState:
    """``mu (3 + 2F,)``, ``P (3 + 2F, 3 + 2F)``, ``kinds`` (F,) of ``line``/``convex``/``concave``."""

    mu: np.ndarray
    P: np.ndarray
    kinds: tuple[str, ...] = ()

    @property
    def pose(self) -> tuple[float, float, float]:
        return float(self.mu[0]), float(self.mu[1]), float(self.mu[2])

    @property
    def n_features(self) -> int:
        return len(self.kinds)

    def feature(self, j: int) -> np.ndarray:
        return self.mu[3 + 2 * j: 5 + 2 * j]


def initial_state(pose: tuple[float, float, float], sd: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)
                  ) -> SlamState:
    """The filter at the start: the robot's known start pose with a tiny covariance, and no features."""
    return SlamState(np.array(pose, dtype=float), np.diag(np.square(sd)))


# --- motion ------------------------------------------------------------------------------------------------

def motion(pose: np.ndarray, ds: float, dth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose after odometry ``(ds, dth)``, with Jacobians ``F = d/d pose (3, 3)`` and ``G = d/d(ds, dth) (3, 2)``."""
    x, y, th = pose
    h = th + 0.5 * dth
    c, s = math.cos(h), math.sin(h)
    new = np.array([x + ds * c, y + ds * s, th + dth])
    F = np.array([[1.0, 0.0, -ds * s], [0.0, 1.0, ds * c], [0.0, 0.0, 1.0]])
    G = np.array([[c, -0.5 * ds * s], [s, 0.5 * ds * c], [0.0, 1.0]])
    return new, F, G


def odometry_cov(ds: float, dth: float, noise: OdometryNoise) -> np.ndarray:
    """``Q (2, 2)`` of the increments (m^2, rad^2), growing with |ds| (|V|) and |dth| (|W|)."""
    sd_s = noise.k_ds * abs(ds) + noise.c_ds
    sd_t = noise.k_dth * abs(dth) + noise.k_dth_ds * abs(ds) + noise.c_dth
    return np.diag([sd_s * sd_s, sd_t * sd_t])


def predict(state: SlamState, ds: float, dth: float, cfg: SlamConfig) -> SlamState:
    """EKF prediction with odometry ``(ds m, dth rad)``; features are static."""
    mu = state.mu.copy()
    P = state.P.copy()
    new, F, G = motion(mu[:3], ds, dth)
    mu[:3] = new
    mu[2] = wrap(mu[2])
    Q = cfg.q_inflation * odometry_cov(ds, dth, cfg.odometry)
    P[:3, :3] = F @ state.P[:3, :3] @ F.T + G @ Q @ G.T
    P[:3, 3:] = F @ state.P[:3, 3:]
    P[3:, :3] = P[:3, 3:].T
    return SlamState(mu, P, state.kinds)


# --- observation models ------------------------------------------------------------------------------------

def observe_line(pose: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Predicted ``(rho_r, alpha_r)`` of global ``line = (rho, alpha)`` from ``pose``, ``Hr (2, 3)``, ``Hf (2, 2)``."""
    x, y, th = pose
    rho, alpha = line
    c, s = math.cos(alpha), math.sin(alpha)
    rr = rho - (x * c + y * s)
    ar = wrap(alpha - th)
    Hr = np.array([[-c, -s, 0.0], [0.0, 0.0, -1.0]])
    Hf = np.array([[1.0, x * s - y * c], [0.0, 1.0]])
    if rr < 0.0:  # the robot is on the other side of the origin's normal: flip to keep rho_r >= 0
        rr, ar = -rr, wrap(ar + math.pi)
        Hr[0] *= -1.0
        Hf[0] *= -1.0
    return np.array([rr, ar]), Hr, Hf


def observe_corner(pose: np.ndarray, corner: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Predicted ``(range, bearing)`` of ``corner = (xc, yc)`` from ``pose``, ``Hr (2, 3)``, ``Hf (2, 2)``."""
    dx, dy = corner[0] - pose[0], corner[1] - pose[1]
    q = dx * dx + dy * dy
    r = math.sqrt(q)
    z = np.array([r, wrap(math.atan2(dy, dx) - pose[2])])
    Hf = np.array([[dx / r, dy / r], [-dy / q, dx / q]])
    Hr = np.array([[-dx / r, -dy / r, 0.0], [dy / q, -dx / q, -1.0]])
    return z, Hr, Hf


def inverse_line(pose: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Global line from a robot-frame observation ``z = (rho_r, alpha_r)``, with ``Gr (2, 3)``, ``Gz (2, 2)``."""
    x, y, th = pose
    alpha = wrap(z[1] + th)
    c, s = math.cos(alpha), math.sin(alpha)
    rho = z[0] + x * c + y * s
    dra = -x * s + y * c  # d rho / d alpha
    Gr = np.array([[c, s, dra], [0.0, 0.0, 1.0]])
    Gz = np.array([[1.0, dra], [0.0, 1.0]])
    if rho < 0.0:
        rho, alpha = -rho, wrap(alpha + math.pi)
        Gr[0] *= -1.0
        Gz[0] *= -1.0
    return np.array([rho, alpha]), Gr, Gz


def inverse_corner(pose: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Global corner from ``z = (range, bearing)``, with ``Gr (2, 3)`` and ``Gz (2, 2)``."""
    x, y, th = pose
    a = th + z[1]
    c, s = math.cos(a), math.sin(a)
    f = np.array([x + z[0] * c, y + z[0] * s])
    Gr = np.array([[1.0, 0.0, -z[0] * s], [0.0, 1.0, z[0] * c]])
    Gz = np.array([[c, -z[0] * s], [s, z[0] * c]])
    return f, Gr, Gz


def _observe(state: SlamState, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    f = state.feature(j)
    return observe_line(state.mu[:3], f) if state.kinds[j] == LINE else observe_corner(state.mu[:3], f)


def innovation(state: SlamState, j: int, z: np.ndarray, R: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(nu (2,), S (2, 2), Hr, Hf)`` of observation ``z`` of feature ``j``; the angle part is wrapped."""
    zh, Hr, Hf = _observe(state, j)
    nu = np.array([z[0] - zh[0], wrap(z[1] - zh[1])])
    k = 3 + 2 * j
    P = state.P
    S = (Hr @ P[:3, :3] @ Hr.T + Hr @ P[:3, k:k + 2] @ Hf.T + Hf @ P[k:k + 2, :3] @ Hr.T
         + Hf @ P[k:k + 2, k:k + 2] @ Hf.T + R)
    return nu, S, Hr, Hf


def update(state: SlamState, j: int, z: np.ndarray, R: np.ndarray) -> SlamState:
    """Joseph-form EKF update with observation ``z (2,)``, covariance ``R (2, 2)``, of feature ``j``."""
    nu, S, Hr, Hf = innovation(state, j, z, R)
    n = state.mu.size
    k = 3 + 2 * j
    H = np.zeros((2, n))
    H[:, :3], H[:, k:k + 2] = Hr, Hf
    PHt = state.P @ H.T
    K = np.linalg.solve(S, PHt.T).T  # S symmetric: K = P H^T S^-1
    mu = state.mu + K @ nu
    mu[2] = wrap(mu[2])
    IKH = np.eye(n) - K @ H
    P = IKH @ state.P @ IKH.T + K @ R @ K.T
    P = 0.5 * (P + P.T)
    return SlamState(mu, P, state.kinds)


def augment(state: SlamState, z: np.ndarray, R: np.ndarray, kind: str) -> SlamState:
    """Add a feature observed as ``z`` with covariance ``R``: ``P`` grows by ``[Gr P_r., Gr Prr Gr^T + Gz R Gz^T]``."""
    pose = state.mu[:3]
    f, Gr, Gz = inverse_line(pose, z) if kind == LINE else inverse_corner(pose, z)
    n = state.mu.size
    P = np.zeros((n + 2, n + 2))
    P[:n, :n] = state.P
    cross = Gr @ state.P[:3, :]
    P[n:, :n] = cross
    P[:n, n:] = cross.T
    P[n:, n:] = Gr @ state.P[:3, :3] @ Gr.T + Gz @ R @ Gz.T
    return SlamState(np.concatenate((state.mu, f)), P, state.kinds + (kind,))


def nearest(state: SlamState, z: np.ndarray, R: np.ndarray, kind: str) -> tuple[int, float]:
    """Index and squared Mahalanobis distance of the nearest feature of ``kind`` (-1, inf if none)."""
    best, best_d = -1, math.inf
    for j, kj in enumerate(state.kinds):
        if kj != kind:
            continue
        # A cheap Euclidean pre-gate for corners, 2 m.
        if kind != LINE and np.hypot(*(inverse_corner(state.mu[:3], z)[0] - state.feature(j))) > 2.0:
            continue
        nu, S, _, _ = innovation(state, j, z, R)
        d = float(nu @ np.linalg.solve(S, nu))
        if d < best_d:
            best, best_d = j, d
    return best, best_d


@dataclass(frozen=True, slots=True)
class SlamInfo:
    """What one :func:`slam_update` did: updates made, features added, observations discarded, and the
    feature index each line observation went to (-1 if none), for map bookkeeping."""

    updates: int
    added: int
    discarded: int
    line_matches: tuple[int, ...]


def associate(state: SlamState, lines: list[LineObs], corners: list[CornerObs], cfg: SlamConfig
              ) -> tuple[SlamState, SlamInfo]:
    """Sequential gated nearest-neighbour updates and augmentation with one scan's features."""
    updates = added = discarded = 0
    matches: list[int] = []
    obs: list[tuple[np.ndarray, np.ndarray, str, bool, int]] = []
    for i, ln in enumerate(lines):
        well = ln.n >= cfg.new_line_points and ln.length >= cfg.new_line_length
        obs.append((ln.z, ln.R, LINE, well, i))
    if cfg.use_corners:
        for c in corners:
            obs.append((c.z, c.R, CONVEX if c.convex else CONCAVE, True, -1))
    line_match = [-1] * len(lines)
    for z, R, kind, well, li in obs:
        j, d = nearest(state, z, R, kind)
        if j >= 0 and d <= cfg.gate:
            state = update(state, j, z, R)
            updates += 1
            if li >= 0:
                line_match[li] = j
        elif d > cfg.new_gate and well and state.n_features < cfg.max_features:
            state = augment(state, z, R, kind)
            added += 1
            if li >= 0:
                line_match[li] = state.n_features - 1
        else:
            discarded += 1
    matches = line_match
    return state, SlamInfo(updates, added, discarded, tuple(matches))

"""EKF-SLAM with wall (line) and corner features (Section 4.5), as pure functions on an immutable state.

State ``mu = [x, y, th, f_1 (2), f_2 (2), ...]`` with covariance ``P``; a feature is a global line
``(rho, alpha)`` with ``x cos(alpha) + y sin(alpha) = rho`` or a corner point ``(xc, yc)`` tagged convex /
concave. Every function takes a :class:`SlamState` and returns a new one (nothing is mutated).

- Prediction (:func:`predict`): odometry increments ``(ds m, dth rad)`` through Eq. 2 integrated exactly
  over the sample, the chord ``ds sinc(dth/2)`` along the mid-sample heading, ``x += ds sinc(dth/2)
  cos(th + dth/2)`` **[choice]** (the Euler form of Eq. 2 is off by ``ds dth / 2`` sideways, ~3 cm per sample
  at the case study's turn rates); noise ``Q`` grows with ``|ds|`` and ``|dth|`` (:func:`odometry_cov`).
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
    the odometry noise, the minimum points/length of a line to be added, and whether corners are used.

    ``joint``: when no observation passes the individual gate, test the nearest-neighbour pairings jointly
    (joint compatibility at ``joint_level``) and re-try under the wheel-slip hypothesis, the last odometry
    increment scaled by an unknown factor of standard deviation ``slip_sd`` (0: no slip hypothesis), which
    is also tried when some pairings fit but others are beyond ``slip_trigger`` (chi-square 2 dof, 99.9 %);
    see :func:`associate`."""

    gate: float = 5.99
    new_gate: float = 30.0
    odometry: OdometryNoise = OdometryNoise()
    q_inflation: float = 1.0
    new_line_points: int = 12
    new_line_length: float = 1.0
    use_corners: bool = True
    max_features: int = 60
    joint: bool = True
    joint_level: float = 0.95
    slip_sd: float = 0.3
    slip_trigger: float = 13.8


@dataclass(frozen=True, eq=False)
class SlamState:
    """``mu (3 + 2F,)``, ``P (3 + 2F, 3 + 2F)``, ``kinds`` (F,) of ``line``/``convex``/``concave``, and the
    last odometry increment."""

    mu: np.ndarray
    P: np.ndarray
    kinds: tuple[str, ...] = ()
    #: The odometry increment ``(ds m, dth rad)`` of the last prediction (the slip hypothesis scales it).
    odometry: tuple[float, float] = (0.0, 0.0)

    @property
    def pose(self) -> tuple[float, float, float]:
        """The robot pose estimate ``(x m, y m, theta rad)``, the first three entries of ``mu``."""
        return float(self.mu[0]), float(self.mu[1]), float(self.mu[2])

    @property
    def n_features(self) -> int:
        """Number of mapped features F."""
        return len(self.kinds)

    def feature(self, j: int) -> np.ndarray:
        """Estimate of feature ``j``, shape (2,): ``(rho m, alpha rad)`` of a line or ``(xc, yc)`` m of a corner
        (a view into ``mu``)."""
        return self.mu[3 + 2 * j: 5 + 2 * j]


def initial_state(pose: tuple[float, float, float], sd: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)
                  ) -> SlamState:
    """The filter at the start: the estimate ``pose`` with covariance ``diag(sd^2)`` (m, m, rad), no features.

    For the filter to be consistent the estimate's error must be a draw from that covariance (the episode
    draws it, :attr:`EpisodeConfig.start_sd`); starting exactly at the truth with a non-zero ``sd`` makes
    the filter pessimistic for the rest of the run, since every feature mapped from the start carries it."""
    return SlamState(np.array(pose, dtype=float), np.diag(np.square(sd)))


# --- motion ------------------------------------------------------------------------------------------------

def _chord(dth: float) -> tuple[float, float]:
    """``sinc(dth/2) = sin(dth/2) / (dth/2)`` and its derivative with respect to ``dth`` (series near 0)."""
    h = 0.5 * dth
    if abs(h) < 1e-4:
        return 1.0 - h * h / 6.0, -h / 6.0  # d/d dth = 0.5 d/dh (1 - h^2/6)
    sh, ch = math.sin(h), math.cos(h)
    return sh / h, 0.5 * (h * ch - sh) / (h * h)


def motion(pose: np.ndarray, ds: float, dth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose after odometry ``(ds, dth)``, with Jacobians ``F = d/d pose (3, 3)`` and ``G = d/d(ds, dth) (3, 2)``.

    The wheels turn through an arc of length ``ds`` and turn ``dth`` (constant velocities over the sample):
    the robot moves by the chord ``c = ds sinc(dth/2)`` along the mid-sample heading ``th + dth/2`` — Eq. 2
    integrated exactly under zero-order hold **[choice]**. (Euler's ``ds`` along ``th`` is ``ds dth / 2`` off
    sideways; ``ds`` along the mid-heading is ``ds dth^2 / 24`` too long, 2 mm per sample when turning at
    2.5 rad/s, a bias along the track that the filter's Q does not cover.)
    """
    x, y, th = pose
    h = th + 0.5 * dth
    c, s = math.cos(h), math.sin(h)
    k, dk = _chord(dth)
    chord = ds * k
    new = np.array([x + chord * c, y + chord * s, th + dth])
    F = np.array([[1.0, 0.0, -chord * s], [0.0, 1.0, chord * c], [0.0, 0.0, 1.0]])
    G = np.array([[k * c, ds * dk * c - 0.5 * chord * s], [k * s, ds * dk * s + 0.5 * chord * c], [0.0, 1.0]])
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
    return SlamState(mu, P, state.kinds, (float(ds), float(dth)))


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
    return SlamState(mu, P, state.kinds, state.odometry)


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
    return SlamState(np.concatenate((state.mu, f)), P, state.kinds + (kind,), state.odometry)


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
    """What one :func:`associate` did: updates made, features added, observations discarded, the feature
    index each line observation went to (-1 if none), for map bookkeeping, and how the updates were found
    (``individual``, ``joint``, ``slip``, or ``none``)."""

    updates: int
    added: int
    discarded: int
    line_matches: tuple[int, ...]
    mode: str = "individual"


_Obs = tuple[np.ndarray, np.ndarray, str, bool, int]


def _ambiguous(state: SlamState, z: np.ndarray, R: np.ndarray, kind: str, j: int, gate: float) -> bool:
    """True if a feature of ``kind`` other than ``j`` is also within ``gate`` of observation ``z`` (two faces
    of a 10 cm-thick object under a widened covariance, say)."""
    for k, kk in enumerate(state.kinds):
        if kk == kind and k != j:
            if kind != LINE and np.hypot(*(inverse_corner(state.mu[:3], z)[0] - state.feature(k))) > 2.0:
                continue
            nu, S, _, _ = innovation(state, k, z, R)
            if float(nu @ np.linalg.solve(S, nu)) <= gate:
                return True
    return False


def _gated_updates(state: SlamState, obs: list[_Obs], cfg: SlamConfig, unique: bool = False
                   ) -> tuple[SlamState, dict[int, int], dict[int, tuple[int, float]]]:
    """Sequential gated nearest-neighbour updates, best first, each pairing re-checked against the updated
    state just before its update, and the leftovers re-checked once after all the updates (an update that
    corrects the pose can bring them inside the gate). Returns the state, ``{obs: feature}`` of the updates
    and ``{obs: (nearest feature, distance)}`` of the observations left over. ``unique``: a pairing is
    made only if no other feature is inside the gate too (used under the widened slip covariance)."""
    nn = {i: nearest(state, o[0], o[1], o[2]) for i, o in enumerate(obs)}
    matched: dict[int, int] = {}
    for _ in range(2):
        for i in sorted(nn, key=lambda k: nn[k][1]):
            if i in matched or not nn[i][1] <= cfg.gate:
                continue
            j, d = nearest(state, obs[i][0], obs[i][1], obs[i][2]) if matched else nn[i]
            nn[i] = (j, d)
            if j >= 0 and d <= cfg.gate and not (unique and _ambiguous(state, obs[i][0], obs[i][1], obs[i][2], j,
                                                                       cfg.gate)):
                state = update(state, j, obs[i][0], obs[i][1])
                matched[i] = j
        if not matched:
            break
        left = [i for i in nn if i not in matched]
        nn = {i: nearest(state, obs[i][0], obs[i][1], obs[i][2]) for i in left}
        if not any(d <= cfg.gate for _, d in nn.values()):
            break
        nn.update({i: (j, 0.0) for i, j in matched.items()})  # keep the bookkeeping of the matched ones
    return state, matched, {i: v for i, v in nn.items() if i not in matched}


def joint_nis(state: SlamState, pairs: list[tuple[np.ndarray, np.ndarray, int]]) -> float:
    """Joint squared Mahalanobis distance of several pairings ``(z, R, feature)``: the stacked innovation
    against ``H P H^T + blockdiag(R)``, which keeps the correlation a common pose error puts between them."""
    n = state.mu.size
    k = len(pairs)
    H = np.zeros((2 * k, n))
    nu = np.zeros(2 * k)
    Rb = np.zeros((2 * k, 2 * k))
    for a, (z, R, j) in enumerate(pairs):
        zh, Hr, Hf = _observe(state, j)
        nu[2 * a:2 * a + 2] = (z[0] - zh[0], wrap(z[1] - zh[1]))
        H[2 * a:2 * a + 2, :3] = Hr
        H[2 * a:2 * a + 2, 3 + 2 * j:5 + 2 * j] = Hf
        Rb[2 * a:2 * a + 2, 2 * a:2 * a + 2] = R
    S = H @ state.P @ H.T + Rb
    return float(nu @ np.linalg.solve(S, nu))


def _joint_updates(state: SlamState, obs: list[_Obs], left: dict[int, tuple[int, float]], cfg: SlamConfig,
                   unique: bool = False) -> tuple[SlamState, dict[int, int]]:
    """Joint compatibility of the nearest-neighbour pairings within ``new_gate`` (Neira & Tardos's test,
    greedy: the worst pairing is dropped until the rest pass ``chi2(2k, joint_level)``); at least two
    pairings are needed, since one pairing far outside its own gate is as likely a wrong one. The accepted
    pairings update the state sequentially."""
    from scipy.stats import chi2  # local: only needed on this rare path

    cand = sorted((d, i, j) for i, (j, d) in left.items() if j >= 0 and d <= cfg.new_gate
                  and not (unique and _ambiguous(state, obs[i][0], obs[i][1], obs[i][2], j, max(d, cfg.gate))))
    best: dict[int, tuple[float, int]] = {}
    for d, i, j in cand:  # one observation per feature: the nearest
        if j not in best:
            best[j] = (d, i)
    pairs = sorted((d, i, j) for j, (d, i) in best.items())
    while len(pairs) >= 2:
        nis = joint_nis(state, [(obs[i][0], obs[i][1], j) for _, i, j in pairs])
        if nis <= chi2.ppf(cfg.joint_level, 2 * len(pairs)):
            matched = {}
            for _, i, j in pairs:
                state = update(state, j, obs[i][0], obs[i][1])
                matched[i] = j
            return state, matched
        pairs = pairs[:-1]
    return state, {}


def slip_hypothesis(state: SlamState, sd: float) -> SlamState:
    """``state`` with the pose covariance widened for an unmodelled wheel slip in the last prediction: each
    of the increments ``ds``, ``dth`` may have been off by a fraction of itself (standard deviation ``sd``,
    independently: a skid-steer robot slips wheel by wheel, which changes both), so the pose gets
    ``G diag((sd ds)^2, (sd dth)^2) G^T`` more (G at the mean), as a larger process noise would give it."""
    ds, dth = state.odometry
    pre = state.mu[:3].copy()
    pre[2] -= dth  # G is evaluated at the pose before the increment
    _, _, G = motion(pre, ds, dth)
    P = state.P.copy()
    P[:3, :3] += G @ np.diag([(sd * ds) ** 2, (sd * dth) ** 2]) @ G.T
    return SlamState(state.mu.copy(), P, state.kinds, state.odometry)


def slip_plausible(before: SlamState, after: SlamState, noise: OdometryNoise, track: float = 0.4) -> bool:
    """Whether the correction from ``before`` to ``after`` is a wheel slip. A slipping wheel moves the
    robot *less* than the encoders report, so the correction must go back along the last increment (to
    within three odometry standard deviations the other way) by at most the increment itself; and as one
    wheel of a skid-steer robot (wheels ``track`` m apart) losing ``d`` of travel costs ``d / 2`` of distance
    and turns the robot by ``d / track``, the heading correction may be up to ``|dth|`` (both wheels) plus
    ``2 back / track`` either way. A correction forward is a wrong pairing (a new wall 10 cm from a mapped
    one, say), not a slip."""
    ds, dth = before.odometry
    sd = np.sqrt(np.diag(odometry_cov(ds, dth, noise)))
    h = before.mu[2] - 0.5 * dth
    back = -float((after.mu[0] - before.mu[0]) * math.cos(h) + (after.mu[1] - before.mu[1]) * math.sin(h))
    back *= math.copysign(1.0, ds)  # > 0: the robot went less far than reported
    turn = abs(wrap(after.mu[2] - before.mu[2]))
    ok_s = -3.0 * sd[0] <= back <= abs(ds) + 3.0 * sd[0]
    ok_t = turn <= abs(dth) + 2.0 * max(back, 0.0) / track + 3.0 * sd[1]
    return bool(ok_s and ok_t)


def associate(state: SlamState, lines: list[LineObs], corners: list[CornerObs], cfg: SlamConfig
              ) -> tuple[SlamState, SlamInfo]:
    """Gated nearest-neighbour updates and augmentation with one scan's features.

    1. Nearest neighbour by Mahalanobis distance with the chi-square gate (5.99): sequential Joseph updates,
       best pairing first, each re-checked against the updated state (:func:`_gated_updates`).
    2. If nothing passed the gate but observations lie near features (within ``new_gate``), the pose, not
       the pairings, is the likely culprit — the individual gate rejects every pairing at once when a
       common pose error is 2-3 sigma (a 95 % gate does that 5 % of the time per pairing, and the pairings
       share the pose). The pairings are then tested jointly (:func:`_joint_updates`), and failing that,
       once more under the slip hypothesis (:func:`slip_hypothesis`): the filter has no model of wheel slip,
       so when the innovations say the robot did not move as the encoders report, the odometry increment
       itself is doubted; the widened covariance is kept only if two or more pairings are then jointly
       compatible. The slip hypothesis is also tried when some pairings passed but others are far outside
       the gate (beyond ``slip_trigger``), and kept if it matches more of the scan. Under the widened
       covariance a pairing is made only if it is unambiguous (the two faces of a thin panel are 10 cm
       apart: a slip-sized doubt must not choose between them), and the result is kept only if it is a
       slip, a correction back along the last increment (:func:`slip_plausible`).
    3. Observations farther than ``new_gate`` from every feature of their kind, and well observed, are added
       (:func:`augment`) — but not from a scan that matched nothing while some of it was near the map:
       the pose is then doubtful and a new feature would duplicate an old one. Everything else is discarded.
    """
    obs: list[_Obs] = []
    for i, ln in enumerate(lines):
        well = ln.n >= cfg.new_line_points and ln.length >= cfg.new_line_length
        obs.append((ln.z, ln.R, LINE, well, i))
    if cfg.use_corners:
        for c in corners:
            obs.append((c.z, c.R, CONVEX if c.convex else CONCAVE, True, -1))
    new, matched, left = _gated_updates(state, obs, cfg)
    mode = "individual" if matched else "none"
    doubtful = False
    moved = state.odometry != (0.0, 0.0)
    if matched and cfg.joint and cfg.slip_sd > 0.0 and moved \
            and any(j >= 0 and d > cfg.slip_trigger for j, d in left.values()):
        # Some pairings fit, others are far off: a slip along the motion shifts walls across it and leaves
        # walls along it alone. The slip hypothesis wins if it explains more of the scan.
        cand, m2, l2 = _gated_updates(slip_hypothesis(state, cfg.slip_sd), obs, cfg, unique=True)
        if len(m2) > len(matched) and slip_plausible(state, cand, cfg.odometry):
            new, matched, left, mode = cand, m2, l2, "slip"
    if not matched and cfg.joint and any(d <= cfg.new_gate for _, d in left.values()):
        doubtful = True
        new, matched = _joint_updates(state, obs, left, cfg)
        mode = "joint" if matched else mode
    if not matched and cfg.joint and cfg.slip_sd > 0.0 and moved and any(j >= 0 for j, _ in left.values()):
        wide = slip_hypothesis(state, cfg.slip_sd)
        nn_wide = {i: nearest(wide, o[0], o[1], o[2]) for i, o in enumerate(obs)}
        doubtful = doubtful or any(d <= cfg.new_gate for _, d in nn_wide.values())
        cand, m2 = _joint_updates(wide, obs, nn_wide, cfg, unique=True)
        if m2 and slip_plausible(state, cand, cfg.odometry):
            new, matched, mode = cand, m2, "slip"
    if mode in ("joint", "slip"):  # the leftovers, one by one against the corrected pose
        left = {}
        for i in range(len(obs)):
            if i in matched:
                continue
            j, d = nearest(new, obs[i][0], obs[i][1], obs[i][2])
            if j >= 0 and d <= cfg.gate and j not in matched.values():
                new = update(new, j, obs[i][0], obs[i][1])
                matched[i] = j
            else:
                left[i] = (j, d)
    state = new
    doubtful = doubtful and not matched
    added = 0
    line_match = [-1] * len(lines)
    for i, j in matched.items():
        if obs[i][4] >= 0:
            line_match[obs[i][4]] = j
    for i in sorted(left):
        z, R, kind, well, li = obs[i]
        if not (well and not doubtful and state.n_features < cfg.max_features):
            continue
        j, d = nearest(state, z, R, kind) if added else left[i]  # features added from this scan
        if d > cfg.new_gate:
            state = augment(state, z, R, kind)
            added += 1
            if li >= 0:
                line_match[li] = state.n_features - 1
    return state, SlamInfo(len(matched), added, len(obs) - len(matched) - added, tuple(line_match), mode)

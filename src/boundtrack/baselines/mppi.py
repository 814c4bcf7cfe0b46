"""Model Predictive Path Integral control as Nav2's ``nav2_mppi_controller`` does it: the rollouts and critics
in one numba kernel, the update in numpy."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from boundtrack.baselines._common import NAN, PathLength, check_pose, check_reference
from boundtrack.control.base import Command, Pose, SampleOrder, Status
from boundtrack.core.limits import AT_REST
from boundtrack.core.params import Limits, check_positive
from boundtrack.core.reference import Reference

#: Nav2's 9-point quadratic Savitzky-Golay smoothing coefficients (window 9, degree 2), before the /231.
SG_COEFFS = np.array([-21.0, 14.0, 39.0, 54.0, 59.0, 54.0, 39.0, 14.0, -21.0]) / 231.0
#: Nav2 smooths only sequences of at least this many points.
SG_MIN_POINTS = 20
#: Nav2's ratio of its default reverse speed to its forward one (vx_min -0.35 m/s, vx_max 0.5 m/s).
REVERSE_RATIO = 0.7


#: Nav2's PathAlignCritic scores only once the rollouts reach this many path points (its offset_from_furthest).
ALIGN_MIN_REACHED = 20
#: Below this |half-turn| (rad) a rollout step rotates its heading by the Taylor series of cos and sin.
ROTATION_TAYLOR = 0.1
#: Columns of :func:`rollout_kernel`'s per-rollout sums.
SUMS = ("track", "over", "back", "gamma_v", "gamma_w", "align", "goal", "reached", "x_end", "y_end")


def rollout_kernel(u: np.ndarray, noise: np.ndarray, x0: float, y0: float, th0: float, pv: float, pw: float,
                   dv0: float, dw0: float, dv: float, dw: float, dt: float, rx: np.ndarray, ry: np.ndarray,
                   bounds: np.ndarray, path: np.ndarray, step: int, goal: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every rollout of the sampled controls ``u + noise`` and what each critic needs of it, in one pass.

    ``u`` (T, 2): the mean sequence (v m/s, w rad/s); ``noise`` (2, B, T). Each control is clipped to the
    acceleration step from the one before (``dv0, dw0`` for the first, from the last sent command ``pv, pw``;
    ``dv, dw`` after; ``inf`` for none), then integrated on the unicycle over ``dt`` s along the mid-heading
    (the heading's cos and sin carried by rotations: no trigonometry per point below
    :data:`ROTATION_TAYLOR`). ``rx, ry`` (T,): the timed reference at each point's time; ``bounds``:
    ``(v_lo, v_hi, w_max, wheel_speed_max, half_track)``; ``path`` (K, 2): the path points ahead; ``step``:
    the path-align critic's stride; ``goal`` (2,): the reference's end.

    Returns the applied ``v, w`` (B, T) and per rollout (B, :data:`SUMS`): the summed distance to the timed
    reference (m), the summed excess over the bounds and the wheel limit (m/s + rad/s), the summed reverse
    speed (m/s), the control cost's sums ``sum_t (v_t - u_t) u_t`` for v and for w, the path-align distance
    (Nav2's PathAlignCritic: the mean over every ``step``-th point after the first of the distance to the
    path point nearest in arc length, matched forwards; m), the summed distance to ``goal`` (m), the index of
    the path point nearest to the last point, and the last point (m). Plain loops: compiled by numba
    (:func:`_compiled`)."""
    nb, nt = noise.shape[1], noise.shape[2]
    v = np.empty((nb, nt))
    w = np.empty((nb, nt))
    sums = np.zeros((nb, 10))
    v_lo, v_hi, w_max, u_max, h = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4]
    k_path = path.shape[0]
    cum = np.zeros(k_path)  # arc length along the path to each of its points
    for k in range(1, k_path):
        cum[k] = cum[k - 1] + math.sqrt((path[k, 0] - path[k - 1, 0]) ** 2 + (path[k, 1] - path[k - 1, 1]) ** 2)
    gx, gy = goal[0], goal[1]
    for b in range(nb):
        lv, lw = pv, pw
        xx, yy = x0, y0
        c, s = math.cos(th0), math.sin(th0)
        track = over = back = gam_v = gam_w = to_goal = 0.0
        along = align = 0.0
        below = 0
        n_align = 0
        px, py = 0.0, 0.0
        for j in range(nt):
            sv = dv0 if j == 0 else dv
            sw = dw0 if j == 0 else dw
            uv, uw = u[j, 0], u[j, 1]
            vv = min(max(uv + noise[0, b, j], lv - sv), lv + sv)
            ww = min(max(uw + noise[1, b, j], lw - sw), lw + sw)
            half = 0.5 * ww * dt
            if abs(half) < ROTATION_TAYLOR:
                h2 = half * half
                # products, not quotients: a division per term would be on the loop's critical path
                ch = 1.0 - h2 * 0.5 * (1.0 - h2 * (1 / 12) * (1.0 - h2 * (1 / 30) * (1.0 - h2 * (1 / 56))))
                sh = half * (1.0 - h2 * (1 / 6) * (1.0 - h2 * (1 / 20) * (1.0 - h2 * (1 / 42) * (1.0 - h2 * (1 / 72)))))
            else:
                ch, sh = math.cos(half), math.sin(half)
            cm, sm = c * ch - s * sh, s * ch + c * sh  # the mid-heading
            xx += vv * cm * dt
            yy += vv * sm * dt
            c, s = cm * ch - sm * sh, sm * ch + cm * sh  # the new heading
            v[b, j], w[b, j] = vv, ww
            lv, lw = vv, ww
            track += math.sqrt((xx - rx[j]) ** 2 + (yy - ry[j]) ** 2)
            aw = abs(ww)
            over += max(vv - v_hi, 0.0) + max(v_lo - vv, 0.0) + max(aw - w_max, 0.0)
            over += max(abs(vv) + h * aw - u_max, 0.0)
            back += max(-vv, 0.0)
            gam_v += (vv - uv) * uv
            gam_w += (ww - uw) * uw
            to_goal += math.sqrt((xx - gx) ** 2 + (yy - gy) ** 2)
            if j % step == 0:
                if j > 0:
                    along += math.sqrt((xx - px) ** 2 + (yy - py) ** 2)
                    while below + 1 < k_path and cum[below + 1] <= along:
                        below += 1  # the last path point at most `along` in: the walk only goes forwards
                    m = below
                    if below + 1 < k_path and not along - cum[below] < cum[below + 1] - along:
                        m = below + 1  # Nav2's rule: the point before only when strictly nearer
                    align += math.sqrt((xx - path[m, 0]) ** 2 + (yy - path[m, 1]) ** 2)
                    n_align += 1
                px, py = xx, yy
        best, arg = np.inf, 0
        for k in range(k_path):
            d = (xx - path[k, 0]) ** 2 + (yy - path[k, 1]) ** 2
            if d < best:
                best, arg = d, k
        sums[b, 0], sums[b, 1], sums[b, 2], sums[b, 3], sums[b, 4] = track, over, back, gam_v, gam_w
        sums[b, 5] = align / n_align if n_align else 0.0
        sums[b, 6], sums[b, 7], sums[b, 8], sums[b, 9] = to_goal, arg, xx, yy
    return v, w, sums


_COMPILED: dict[str, Any] = {}


def _compiled(name: str) -> Any:
    """The numba-compiled kernel ``name`` (compiled on first use, cached on disk by numba)."""
    if name not in _COMPILED:
        import numba

        _COMPILED[name] = numba.njit(cache=True)(globals()[name])
    return _COMPILED[name]


@dataclass(frozen=True, slots=True)
class MPPIParams:
    """MPPI's options; defaults are Nav2's (``nav2_mppi_controller`` README's configuration).

    Sampling: ``batch_size`` sequences of ``time_steps`` controls ``model_dt`` s apart, perturbed by Gaussian
    noise of ``vx_std`` (m/s) and ``wz_std`` (rad/s), drawn once per run unless ``regenerate_noises``;
    ``iteration_count`` updates per sample. Update: softmax of ``-cost / temperature`` with the control cost
    ``gamma / std^2 sum_t u_t eps_t``. Accelerations ``ax_max`` (m/s^2), ``az_max`` (rad/s^2) (the robot's
    a_max, alpha_max when given). ``reverse``: speeds down to ``-0.7 v_max`` (Nav2's vx_min / vx_max), else
    ``v >= 0``. Critic weights (power 1): ``constraint_weight`` (commands out of bounds),
    ``goal_weight`` within ``goal_threshold`` m of the reference's end, ``path_align_weight``
    (Nav2's PathAlignCritic: mean
    distance of every ``point_step``-th point to the path point nearest in arc length along the path, once
    the rollouts reach :data:`ALIGN_MIN_REACHED` path points), ``path_follow_weight`` (the end point to the path point
    ``follow_offset`` samples beyond the furthest reached), ``prefer_forward_weight`` (reverse speed), and our
    time-indexed ``tracking_weight`` (mean distance of each point to the reference at its own time) [choice].
    ``seed``: the noise generator's (``numpy.random.default_rng``).
    """

    batch_size: int = 2000
    time_steps: int = 56
    model_dt: float = 0.05
    iteration_count: int = 1
    temperature: float = 0.3
    gamma: float = 0.015
    vx_std: float = 0.2
    wz_std: float = 0.4
    ax_max: float = 3.0
    az_max: float = 3.5
    reverse: bool = True
    regenerate_noises: bool = False
    constraint_weight: float = 4.0
    goal_weight: float = 5.0
    goal_threshold: float = 1.4
    path_align_weight: float = 14.0
    path_follow_weight: float = 5.0
    follow_offset: int = 5
    prefer_forward_weight: float = 5.0
    tracking_weight: float = 10.0
    point_step: int = 4
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("batch_size", "time_steps", "iteration_count", "follow_offset", "point_step"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.time_steps < 2:
            raise ValueError(f"time_steps: must be >= 2, got {self.time_steps}")
        for name in ("model_dt", "temperature", "vx_std", "wz_std", "ax_max", "az_max", "goal_threshold"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("gamma", "constraint_weight", "goal_weight", "path_align_weight", "path_follow_weight",
                     "prefer_forward_weight", "tracking_weight"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name}: must be finite and >= 0, got {value}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed: must be an integer >= 0, got {self.seed!r}")


def softmax_weights(costs: np.ndarray, temperature: float) -> np.ndarray:
    """MPPI's weights of the sampled sequences: ``exp(-(c - min c) / temperature)``, normalised to sum 1.

    ``costs`` (B,); returns (B,). Subtracting the minimum changes nothing but keeps ``exp`` from underflowing.
    """
    e = np.exp(-(costs - costs.min()) / temperature)
    return np.asarray(e / e.sum())


def savitzky_golay(sequence: np.ndarray, history: np.ndarray) -> np.ndarray:
    """Nav2's smoothing of a control sequence: the 9-point quadratic Savitzky-Golay filter (:data:`SG_COEFFS`)
    at every point, padded on the left by the last 4 sent commands ``history`` (4, ...) (oldest first) and on
    the right by the sequence's last point. ``sequence`` (T, ...) with T >= :data:`SG_MIN_POINTS` + 1 (else
    returned unchanged, as Nav2 does). Returns the smoothed (T, ...) array; its last point is kept as it is.
    """
    t = sequence.shape[0]
    if t - 1 < SG_MIN_POINTS:
        return sequence.copy()
    padded = np.concatenate((history, sequence, np.repeat(sequence[-1:], 4, axis=0)), axis=0)
    out = sequence.copy()
    acc = np.zeros_like(sequence[:t - 1])
    for k, c in enumerate(SG_COEFFS):
        acc += c * padded[k:k + t - 1]
    out[:t - 1] = acc
    return out


class MPPIController:
    """Nav2's MPPI on a timed reference: sampled control sequences, critics, softmax update, smoothing, clip.

    Per sample (Williams et al. 2016/2017 as Nav2 implements it; re-implemented from its documentation):

    1. the optimal sequence of the previous sample, shifted by T0 (linear interpolation, last value held), is
       perturbed by ``batch_size`` noise sequences (vx_std, wz_std);
    2. each is rolled out from the robot's pose on the unicycle (mid-heading integration at ``model_dt``)
       within the acceleration limits from the last sent command (as Nav2's motion model), speeds left
       unclipped as Nav2 leaves them (the constraint critic penalises them);
    3. the critics (see :class:`MPPIParams`) score every rollout; to the score Nav2's control cost is added;
    4. the new sequence is the softmax-weighted mean (:func:`softmax_weights`) of the rolled-out controls,
       smoothed by :func:`savitzky_golay`, then **clipped** to the bounds and the accelerations (Nav2's
       ``applyControlSequenceConstraints``): the bounds are held by that clip after the optimisation;
    5. its first control is sent.

    Deterministic under ``params.seed`` (one ``numpy.random.Generator``, reseeded by :meth:`reset`).
    ``v_cmd, w_cmd``: the smoothed mean before the clip; status ``clipped`` when the clip moved it.

    Source: G. Williams, P. Drews, B. Goldfain, J. M. Rehg, E. A. Theodorou, "Aggressive driving with model
    predictive path integral control", IEEE ICRA 2016, and "Information theoretic MPC for model-based
    reinforcement learning", ICRA 2017; S. Macenski, A. Budyakov, Nav2 ``nav2_mppi_controller`` documentation
    (parameters, critics, defaults) and its PathAlignCritic's matching rule (read in its source, written here
    anew). The time-indexed tracking critic is our addition for timed references.

    Parameters
    ----------
    limits : bounds |v| <= v_max (m/s), |w| <= w_max (rad/s); the robot limits set in them: a_max, alpha_max
        replace ax_max, az_max, wheel speeds join the constraint critic.
    sample_time : T0, s.
    params : :class:`MPPIParams`.
    """

    def __init__(self, limits: Limits, sample_time: float, *, params: MPPIParams = MPPIParams(),
                 name: str = "mppi") -> None:
        self.limits = limits
        self.sample_time = check_positive("sample_time", sample_time)
        self._order = SampleOrder()
        self.params = params
        self.name = name
        p = params
        self._ax = p.ax_max if limits.a_max is None else limits.a_max
        self._az = p.az_max if limits.alpha_max is None else limits.alpha_max
        self._wheel = (math.inf if limits.wheel_speed_max is None else limits.wheel_speed_max,
                       0.0 if limits.track_width is None else 0.5 * limits.track_width)
        self._v_lo = -REVERSE_RATIO * limits.v_max if p.reverse else 0.0
        self._t = (np.arange(p.time_steps) + 1) * p.model_dt  # time of each rollout point after now, s
        self._length = PathLength()
        self.reset()

    def reset(self) -> None:
        """Back at rest, zero sequence, the noise generator reseeded (and the noises redrawn)."""
        self._order.reset()
        p = self.params
        self._rng = np.random.default_rng(p.seed)
        self._u = np.zeros((p.time_steps, 2))
        self._history = np.zeros((4, 2))
        self._prev = AT_REST
        self._noise = self._draw()

    def _draw(self) -> np.ndarray:
        p = self.params
        eps = self._rng.standard_normal((2, p.batch_size, p.time_steps))
        eps[0] *= p.vx_std
        eps[1] *= p.wz_std
        return eps

    def _path(self, reference: Reference, n: int) -> np.ndarray:
        """The path points the path critics see (K, 2): the reference from sample ``n``, as far as twice the
        rollouts reach in time plus the follow offset."""
        p = self.params
        span = int(math.ceil(p.time_steps * p.model_dt / self.sample_time)) + p.follow_offset + 1
        return np.ascontiguousarray(reference.xy[n:min(n + 2 * span, len(reference) - 1) + 1])

    def _scores(self, pose: tuple[float, float, float], reference: Reference,
                n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`rollout_kernel` on the sampled sequences (Nav2's motion model: the first step one control
        period T0 after the last command, the rest ``model_dt`` apart; the timed reference at each point's
        time), and the critics' total score with the control cost (see :class:`MPPIParams`). Returns the
        applied ``v, w`` (B, T) and the scores (B,)."""
        p, lim = self.params, self.limits
        dt, t0 = p.model_dt, self.sample_time
        ref = reference.xy
        last = len(reference) - 1
        f = n + self._t / t0
        i0 = np.minimum(np.floor(f).astype(np.intp), max(last - 1, 0))
        i1 = np.minimum(i0 + 1, last)
        a = f - i0  # past the end: extrapolated along the last step
        rx = ref[i0, 0] + a * (ref[i1, 0] - ref[i0, 0])
        ry = ref[i0, 1] + a * (ref[i1, 1] - ref[i0, 1])
        u_max, h = self._wheel
        bounds = np.array([self._v_lo, lim.v_max, lim.w_max, u_max, h])
        pv, pw = self._prev
        path = self._path(reference, n)
        v, w, sums = _compiled("rollout_kernel")(
            self._u, self._noise, pose[0], pose[1], pose[2], pv, pw, self._ax * t0, self._az * t0,
            self._ax * dt, self._az * dt, dt, rx, ry, bounds, path, p.point_step, np.ascontiguousarray(ref[last]))
        cost = (p.tracking_weight / p.time_steps) * sums[:, 0]
        cost += (p.constraint_weight * dt) * sums[:, 1] + (p.prefer_forward_weight * dt) * sums[:, 2]
        if p.gamma > 0:
            cost += (p.gamma / p.vx_std ** 2) * sums[:, 3] + (p.gamma / p.wz_std ** 2) * sums[:, 4]
        gx, gy = ref[last]
        to_goal = math.hypot(gx - pose[0], gy - pose[1])
        near_goal = to_goal < p.goal_threshold and self._length.to_end(reference, n) < p.goal_threshold
        if near_goal and p.goal_weight > 0:
            cost += (p.goal_weight / p.time_steps) * sums[:, 6]
        if not near_goal:
            furthest = int(sums[:, 7].max())
            if p.path_align_weight > 0 and to_goal > 0.5 and furthest >= ALIGN_MIN_REACHED:
                cost += p.path_align_weight * sums[:, 5]
            if p.path_follow_weight > 0:
                k = min(furthest + p.follow_offset, path.shape[0] - 1)
                cost += p.path_follow_weight * np.hypot(sums[:, 8] - path[k, 0], sums[:, 9] - path[k, 1])
        return v, w, cost

    def _constrain(self, u: np.ndarray) -> np.ndarray:
        """Nav2's ``applyControlSequenceConstraints``: each control clipped to the bounds, then to the
        accelerations from the one before (the first from the last sent command, one control period back)."""
        p, lim = self.params, self.limits
        out = u.copy()
        np.clip(out[:, 0], self._v_lo, lim.v_max, out=out[:, 0])
        np.clip(out[:, 1], -lim.w_max, lim.w_max, out=out[:, 1])
        lv, lw = self._prev
        for j in range(out.shape[0]):
            dt = self.sample_time if j == 0 else p.model_dt
            out[j, 0] = min(max(out[j, 0], lv - self._ax * dt), lv + self._ax * dt)
            out[j, 1] = min(max(out[j, 1], lw - self._az * dt), lw + self._az * dt)
            lv, lw = out[j, 0], out[j, 1]
        return out

    def _shift(self) -> None:
        """The sequence moved on by one control period T0 (linear interpolation, the last value held)."""
        p = self.params
        t = np.arange(p.time_steps) * p.model_dt
        for a in range(2):
            self._u[:, a] = np.interp(t + self.sample_time, t, self._u[:, a])

    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """Command for sample ``n`` with the robot at ``pose`` (x m, y m, theta rad)."""
        self._order.check(reference, n)
        check_reference(reference, self.sample_time)
        x0, y0, th0 = check_pose(pose)
        n = int(n)
        p = self.params
        start = (x0, y0, th0)
        for _ in range(p.iteration_count):
            if p.regenerate_noises:
                self._noise = self._draw()
            v, w, cost = self._scores(start, reference, n)
            weights = softmax_weights(cost, p.temperature)
            mean = np.column_stack((weights @ v, weights @ w))
            smoothed = savitzky_golay(mean, self._history)
            self._u = self._constrain(smoothed)
        v_law, w_law = float(smoothed[0, 0]), float(smoothed[0, 1])
        v_cmd, w_cmd = float(self._u[0, 0]), float(self._u[0, 1])
        self._history = np.vstack((self._history[1:], self._u[:1]))
        self._prev = (v_cmd, w_cmd)
        self._shift()
        moved = abs(v_cmd - v_law) > 1e-12 or abs(w_cmd - w_law) > 1e-12
        return Command(v_cmd, w_cmd, v_law, w_law, NAN, NAN, Status.CLIPPED if moved else Status.FREE)

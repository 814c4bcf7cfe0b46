"""Independent judges of the exact gain solver: feasible competitor points from SLSQP and from a brute-force grid.

Written from the formulas of Eqs. 11, 20-25 and docs/design.md (the law is :func:`conftest.law_terms`), never
from the solver's code.

Feasibility of a competitor point is decided with **no tolerance**: a point ``(kv, kw)`` counts only if it lies in
the gain box and the law evaluated in float64 at that point gives ``V <= v_max`` and ``|W| <= w_max``. A raw
SLSQP point usually violates a constraint by 1e-16..1e-10 (SLSQP meets them to its own tolerance); counted as it
is, such a point could "beat" the optimum by slope x violation, which is up to ~1e-10 in the objective where
``|V'(kv)|`` or ``|b|`` is small. So every competitor is *made* exactly feasible first:

* ``kv`` is clipped into the box and then into the V-feasible interval (a quadratic in ``s = 1 - kv``, whose
  float roots are nudged inwards, one ulp at a time, until the law says ``V <= v_max``);
* ``kw`` is the smallest value that satisfies the W bound at that ``kv`` (``W`` is affine in ``kw``), nudged up
  one ulp at a time until the law says ``|W| <= w_max``.

That point is feasible and at least as good as the competitor's own point (if that was feasible), so the judge
is strict with the exact solver. The brute-force grid is the same construction on a dense grid of ``kv``.
"""

from __future__ import annotations

import math

import numpy as np

from boundtrack.core.law import GainProblem
from conftest import law_terms

#: Statuses of the solver (docs/design.md) with the paper's options.
STATUSES = ("interior", "v_bound", "w_bound", "infeasible_w", "infeasible_v")
#: Statuses with the speed-law and direction options (docs/speed-laws.md): ``stop`` is forward + projected.
OPTION_STATUSES = STATUSES + ("stop",)
#: Statuses with the robot limits too (docs/robot-limits-nlp.md): the active acceleration or wheel limit.
LIMIT_STATUSES = OPTION_STATUSES + ("accel_v", "accel_w", "wheel")


def v_limits(p: GainProblem) -> tuple[float, float]:
    """``[V_lo, V_hi]`` (m/s) from the formulas of docs/robot-limits-nlp.md: the direction's range,
    ``v_prev -+ a_max T0``, ``[-u, u]``."""
    lo, hi = (0.0 if p.direction == "forward" else -p.v_max), p.v_max
    if p.a_max is not None:
        lo, hi = max(lo, p.v_prev - p.a_max * p.sample_time), min(hi, p.v_prev + p.a_max * p.sample_time)
    if p.wheel_speed_max is not None:
        lo, hi = max(lo, -p.wheel_speed_max), min(hi, p.wheel_speed_max)
    return lo, hi


def w_limits(p: GainProblem, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[W_lo, W_hi]`` (rad/s) at speed ``v`` (m/s): ``|W| <= w_max``, ``w_prev -+ alpha_max T0`` and the wheels
    ``|V +- W b/2| <= u`` (``|W| <= 2 (u - |V|) / b``)."""
    v = np.asarray(v, dtype=float)
    lo, hi = np.full(v.shape, -p.w_max), np.full(v.shape, p.w_max)
    if p.alpha_max is not None:
        lo = np.maximum(lo, p.w_prev - p.alpha_max * p.sample_time)
        hi = np.minimum(hi, p.w_prev + p.alpha_max * p.sample_time)
    if p.wheel_speed_max is not None:
        wb = 2.0 * (p.wheel_speed_max - np.abs(v)) / p.track_width
        lo, hi = np.maximum(lo, -wb), np.minimum(hi, wb)
    return lo, hi


def inside_limits(p: GainProblem, v: float, w: float, tol: float = 0.0) -> bool:
    """Whether the command ``(v, w)`` satisfies every enabled limit of ``p`` within ``tol`` (each written out)."""
    lo = 0.0 if p.direction == "forward" else -p.v_max
    ok = lo - tol <= v <= p.v_max + tol and abs(w) <= p.w_max + tol
    if p.a_max is not None:
        ok = ok and abs(v - p.v_prev) <= p.a_max * p.sample_time + tol
    if p.alpha_max is not None:
        ok = ok and abs(w - p.w_prev) <= p.alpha_max * p.sample_time + tol
    if p.wheel_speed_max is not None:
        half = 0.5 * p.track_width
        ok = ok and abs(v + w * half) <= p.wheel_speed_max + tol and abs(v - w * half) <= p.wheel_speed_max + tol
    return bool(ok)


def _v_ok(p: GainProblem, kv: np.ndarray) -> np.ndarray:
    v = law_terms(p, kv)[2] / p.sample_time
    lo, hi = v_limits(p)
    return (v <= hi) & (v >= lo)


def _circle_roots(e: np.ndarray, d: np.ndarray, rho: float) -> tuple[float, float] | None:
    """The s with ``|d + s e| = rho`` (sorted), None if none; ``(-inf, inf)`` if ``e = 0`` and ``|d| < rho``."""
    aa, bb, cc = float(e @ e), float(d @ e), float(d @ d) - rho * rho
    if aa == 0.0:
        return (-math.inf, math.inf) if cc < 0.0 else None
    disc = bb * bb - aa * cc
    if disc < 0.0:
        return None
    r = math.sqrt(disc)
    return (-bb - r) / aa, (-bb + r) / aa


def v_intervals_kv(p: GainProblem) -> list[tuple[float, float]]:
    """The ``kv`` intervals where ``V`` is inside every V-side limit (within the box), exactly feasible at their
    ends. Paper law: ``|d + s e|`` between ``T0 max(V_lo, 0)`` and ``T0 V_hi`` (forward; ``-V_hi``, ``-V_lo``
    backwards): the outer circle's s-interval minus the inner circle's, up to two intervals. Projected law
    (Eq. 7): ``T0 V = d.u + s e.u`` is affine in s, one interval."""
    (x0, y0), (x1, y1), _ = p.ref
    x, y, th = p.pose
    e = np.array([x0 - x, y0 - y])
    d = np.array([x1 - x0, y1 - y0])
    t0 = p.sample_time
    vlo, vhi = v_limits(p)
    s_lo, s_hi = 1.0 - p.kv_max, 1.0 - p.kv_min
    if p.speed_law == "projected":
        u = np.array([math.cos(th), math.sin(th)])
        du, eu = float(d @ u), float(e @ u)
        r_lo, r_hi = t0 * vlo, t0 * vhi
        if eu == 0.0:
            lo, hi = (s_lo, s_hi) if r_lo <= du <= r_hi else (1.0, 0.0)
        else:
            roots = sorted(((r_lo - du) / eu, (r_hi - du) / eu))
            lo, hi = max(roots[0], s_lo), min(roots[1], s_hi)
        return _keep(_nudged(p, lo, hi))
    rho_lo, rho_hi = (max(-vhi, 0.0) * t0, -vlo * t0) if p.backward else (max(vlo, 0.0) * t0, vhi * t0)
    if rho_hi < 0.0:
        return []
    outer = _circle_roots(e, d, rho_hi)
    if outer is None:
        return []
    lo, hi = max(outer[0], s_lo), min(outer[1], s_hi)
    inner = _circle_roots(e, d, rho_lo) if rho_lo > 0.0 else None
    if inner is None:
        return _keep(_nudged(p, lo, hi))
    return _keep(_nudged(p, lo, min(hi, inner[0]))) + _keep(_nudged(p, max(lo, inner[1]), hi))


def _keep(iv: tuple[float, float] | None) -> list[tuple[float, float]]:
    return [] if iv is None else [iv]


def v_interval_kv(p: GainProblem) -> tuple[float, float] | None:
    """The V-feasible kv interval when there is one (the paper's bounds); the hull of them otherwise."""
    ivs = v_intervals_kv(p)
    if not ivs:
        return None
    return min(i[0] for i in ivs), max(i[1] for i in ivs)


def _nudged(p: GainProblem, lo: float, hi: float) -> tuple[float, float] | None:
    """The s interval ``[lo, hi]`` as a kv interval, its ends nudged inwards until the law says V is in bounds."""
    if lo > hi + 1e-9:
        return None
    k_lo, k_hi = max(1.0 - hi, p.kv_min), min(1.0 - lo, p.kv_max)
    for _ in range(200):  # nudge the rounded roots inwards until the law itself says V is inside its limits
        ok = _v_ok(p, np.array([k_lo, k_hi]))
        if ok.all() or k_lo > k_hi:
            break
        if not ok[0]:
            k_lo = math.nextafter(k_lo, math.inf)
        if not ok[1]:
            k_hi = math.nextafter(k_hi, -math.inf)
    if k_lo > k_hi or not _v_ok(p, np.array([k_lo, k_hi])).all():
        return None
    return k_lo, k_hi


def best_kw(p: GainProblem, kv: np.ndarray) -> np.ndarray:
    """The smallest ``kw`` in the box with ``W(kv, kw)`` inside every W-side limit exactly (float64 law), NaN
    where there is none or where ``V(kv)`` is outside its limits. ``kv (M,)`` -> ``(M,)``.

    W is affine in ``q = 1 - kw``: the feasible q form the interval where ``T0 W_lo <= a + q b <= T0 W_hi``;
    the largest q (smallest kw) is taken, then kw nudged up until the law says W is inside."""
    kv = np.asarray(kv, dtype=float)
    a, b, r = law_terms(p, kv)
    t0 = p.sample_time
    v = r / t0
    w_lo, w_hi = w_limits(p, v)
    c_lo, c_hi = t0 * w_lo, t0 * w_hi
    q_lo, q_hi = 1.0 - p.kw_max, 1.0 - p.kw_min
    with np.errstate(divide="ignore", invalid="ignore"):
        e1, e2 = (c_lo - a) / b, (c_hi - a) / b
    lo = np.maximum(np.minimum(e1, e2), q_lo)
    hi = np.minimum(np.maximum(e1, e2), q_hi)
    zero = b == 0.0
    hi = np.where(zero, q_hi, hi)
    ok = np.where(zero, (c_lo <= a) & (a <= c_hi), lo <= hi + 1e-12) & (w_lo <= w_hi)
    kw = np.maximum(1.0 - hi, p.kw_min)

    def w_in(kw: np.ndarray) -> np.ndarray:
        w = (a + (1.0 - kw) * b) / t0
        return (w >= w_lo) & (w <= w_hi)

    for _ in range(64):  # nudge kw up (q down: inwards from the upper end of the q interval) until feasible
        bad = ok & ~w_in(kw)
        if not bad.any():
            break
        kw = np.where(bad, np.nextafter(kw, np.inf), kw)
    feas = ok & w_in(kw) & (kw <= p.kw_max) & _v_ok(p, kv)
    return np.where(feas, kw, np.nan)


def _best(kv: np.ndarray, kw: np.ndarray) -> tuple[float, float, float] | None:
    f = kv * kv + kw * kw
    if not np.isfinite(f).any():
        return None
    i = int(np.nanargmin(f))
    return float(f[i]), float(kv[i]), float(kw[i])


def grid_competitor(p: GainProblem, n: int = 20001) -> tuple[float, float, float] | None:
    """Best exactly feasible ``(kv^2 + kw^2, kv, kw)`` over ``n`` grid values of kv (plus the V interval's ends),
    each with its best kw; None if none is feasible. Spacing 4e-6 in kv for the default box: finer than the
    ~1e-3 windows of ``predict`` mode."""
    kv = np.linspace(p.kv_min, p.kv_max, n)
    for iv in v_intervals_kv(p):
        kv = np.concatenate((kv, iv))
    return _best(kv, best_kw(p, kv))


def point_competitor(p: GainProblem, kv: float) -> tuple[float, float, float] | None:
    """A competitor's ``kv`` made exactly feasible (box, then the nearest V interval) with its best kw; None if
    infeasible."""
    ivs = v_intervals_kv(p)
    if not ivs or not math.isfinite(kv):
        return None
    k = min((min(max(kv, lo), hi) for lo, hi in ivs), key=lambda c: abs(c - kv))
    return _best(np.array([k]), best_kw(p, np.array([k])))


def random_instance(rng: np.random.Generator, options: bool = False, limits: bool = False) -> GainProblem:
    """A random sample of the gain problem, every status and heading mode represented.

    Reference speed 0-1.3 x v_max (so some are too fast), turn rate up to +-3 rad/s, position error up to ~1 m,
    heading error up to +-pi; T0, limits and gain boxes mostly the paper's (0.1 s, 0.5 m/s, 0.45 rad/s,
    [0.92, 1] x [0.94, 1]), sometimes other values. ``options``: also draw the speed law, the direction and
    (reverse) the sample's driving direction, uniformly (the draws of the paper's instances are unchanged).
    ``limits``: also draw the robot limits (each on with probability 0.6: ``a_max T0`` 0.02-0.6 x v_max,
    ``alpha_max T0`` 0.02-0.8 x w_max, a wheel limit 0.3-1.2 x v_max with a track width 0.1-0.8 m) and a previous
    command inside them (drawn after everything else, so the other draws are unchanged).
    """
    u = rng.uniform
    t0 = 0.1 if u() < 0.7 else float(rng.choice([0.01, 0.05, 0.2, 1.0]))
    v_max, w_max = (0.5, 0.45) if u() < 0.7 else (u(0.1, 2.0), u(0.1, 3.0))
    if u() < 0.8:
        gains = (0.92, 0.94, 1.0, 1.0)
    else:
        kv_min, kw_min = u(0.0, 1.0), u(0.0, 1.0)
        gains = (kv_min, kw_min, u(kv_min, 1.0), u(kw_min, 1.0))
    mode = str(rng.choice(["predict", "predict", "predict", "previous", "same"]))
    speed = v_max * u(0.0, 1.3 if u() < 0.2 else 1.0)
    th_d = u(-math.pi, math.pi)
    wd = u(-0.5, 0.5) if u() < 0.7 else u(-3.0, 3.0)
    p0 = rng.normal(0.0, 1.0, 2)
    p1 = p0 + speed * t0 * np.array([math.cos(th_d), math.sin(th_d)])
    th2 = th_d + wd * t0
    p2 = p1 + speed * t0 * np.array([math.cos(th2), math.sin(th2)])
    err = u(0.0, 0.6 if u() < 0.7 else 1.5) * rng.normal(0.0, 1.0, 2)
    x, y = p0 - err
    th = th_d + (u(-1.2, 1.2) if u() < 0.7 else u(-math.pi, math.pi))
    prev = None
    if mode == "previous" and u() < 0.9:
        prev = th + u(-0.3, 0.3)
    extra = {}
    if options:
        direction = str(rng.choice(["forward", "reverse"]))
        extra = {"speed_law": str(rng.choice(["paper", "projected"])), "direction": direction,
                 "backward": direction == "reverse" and u() < 0.5,
                 "heading_drift": u(-0.05, 0.05) if u() < 0.5 else 0.0}
    if limits:
        extra.update(random_limits(rng, t0, v_max, w_max, extra.get("direction", "forward")))
    return GainProblem(pose=(float(x), float(y), float(th)), ref=(tuple(p0), tuple(p1), tuple(p2)),
                       sample_time=t0, v_max=v_max, w_max=w_max, kv_min=gains[0], kw_min=gains[1],
                       kv_max=gains[2], kw_max=gains[3], heading_lookahead=mode, th_ez_prev=prev, **extra)


def random_limits(rng: np.random.Generator, t0: float, v_max: float, w_max: float, direction: str) -> dict:
    """Random robot limits (see :func:`random_instance`) and a previous command inside them, as GainProblem
    keywords."""
    u = rng.uniform
    out: dict = {}
    if u() < 0.6:
        out["a_max"] = u(0.02, 0.6) * v_max / t0
    if u() < 0.6:
        out["alpha_max"] = u(0.02, 0.8) * w_max / t0
    if u() < 0.6:
        out["wheel_speed_max"], out["track_width"] = u(0.3, 1.2) * v_max, u(0.1, 0.8)
    v_lo = 0.0 if direction == "forward" else -v_max
    v_prev, w_prev = u(v_lo, v_max), u(-w_max, w_max)
    if "wheel_speed_max" in out:  # pull it inside the wheel diamond |V| + |W| b/2 <= u
        f = (abs(v_prev) + 0.5 * out["track_width"] * abs(w_prev)) / out["wheel_speed_max"]
        if f > 1.0:
            v_prev, w_prev = v_prev / f, w_prev / f
    if u() < 0.1:
        v_prev, w_prev = 0.0, 0.0  # at rest (n = 0)
    out["v_prev"], out["w_prev"] = v_prev, w_prev
    return out

"""Exact solver of the gain NLP of Section 3.2 (SPEC §3), exploiting its structure.

With ``s = 1 - kv`` and ``q = 1 - kw`` the problem is: maximise-ish ``-( (1-s)^2 + (1-q)^2 )`` subject to

* ``|d + s e|^2 <= (T0 v_max)^2`` — a quadratic in s, so the V-feasible s form one interval, in closed form;
* ``|a(s) + q b(s)| <= c = T0 w_max`` — affine in q for fixed s, so the best q, ``q*(s)``, is explicit.

The objective decreases in both s and q, so if ``q*`` at the largest V-feasible s equals its upper end, that
pair is the global optimum (closed-form path: statuses ``interior`` and ``v_bound``). Otherwise the problem is
one-dimensional in s over the V interval: non-smooth, possibly a union of narrow windows. The search samples s,
refines adaptively until ``a`` and ``a + q b`` move less than c/2 between neighbours (so no window is crossed
unseen), finds the window edges by safeguarded secant/bisection, probes near-tangent windows, and polishes the
minimum of ``g(s) = (1-s)^2 + (1-q*(s))^2`` in each window by golden section.
"""

from __future__ import annotations

import math

import numpy as np

from boundtrack.core.law import angular_terms, angular_terms_array

INTERIOR, V_BOUND, W_BOUND, INFEASIBLE_W, INFEASIBLE_V = "interior", "v_bound", "w_bound", "infeasible_w", "infeasible_v"

_GRID = 33  # first sampling of the 1-D search
_REFINE_ROUNDS = 12  # each halves the cells where a or a + q b still moves more than c/2
_ROOT_TOL = 1e-14
_GOLD = 0.3819660112501051


def v_interval(ex: float, ey: float, dx: float, dy: float, rmax: float, s_lo: float, s_hi: float) -> tuple[float, float] | None:
    """The s in [s_lo, s_hi] with ``|d + s e| <= rmax`` (closed form), or None if there is none."""
    a2 = ex * ex + ey * ey
    b1 = dx * ex + dy * ey
    c0 = dx * dx + dy * dy - rmax * rmax
    if a2 <= 1e-300:
        return (s_lo, s_hi) if c0 <= 0.0 else None
    disc = b1 * b1 - a2 * c0
    if disc < 0.0:
        return None
    qq = -(b1 + math.copysign(math.sqrt(disc), b1))
    if qq == 0.0:
        r1 = r2 = 0.0
    else:
        r1, r2 = qq / a2, c0 / qq
    lo, hi = (r1, r2) if r1 <= r2 else (r2, r1)
    lo, hi = max(lo, s_lo), min(hi, s_hi)
    return (lo, hi) if lo <= hi else None


def best_q(a: float, b: float, c: float, q_lo: float, q_hi: float) -> float | None:
    """Largest q in [q_lo, q_hi] with ``|a + q b| <= c``, or None if no q satisfies it."""
    if b == 0.0:
        return q_hi if abs(a) <= c else None
    if b > 0.0:
        lo, hi = (-c - a) / b, (c - a) / b
    else:
        lo, hi = (c - a) / b, (-c - a) / b
    lo = max(lo, q_lo)
    hi = min(hi, q_hi)
    return hi if lo <= hi else None


def least_w_q(a: float, b: float, q_lo: float, q_hi: float) -> float:
    """The q in [q_lo, q_hi] that minimises ``|a + q b|`` (the fallback of infeasible samples)."""
    if b == 0.0:
        return q_hi
    return min(max(-a / b, q_lo), q_hi)


class _Problem:
    """Plain-float view of one instance for the 1-D search."""

    __slots__ = ("args", "mode", "th_prev", "c", "q_lo", "q_hi")

    def __init__(self, args: tuple[float, ...], mode: str, th_prev: float, c: float, q_lo: float, q_hi: float):
        self.args, self.mode, self.th_prev, self.c, self.q_lo, self.q_hi = args, mode, th_prev, c, q_lo, q_hi

    def margin(self, s: float) -> float:
        """``c - min_q |a + q b|``: >= 0 where some q satisfies the W bound at s."""
        a, b, _, _ = angular_terms(s, *self.args, self.mode, self.th_prev)
        e0, e1 = a + self.q_lo * b, a + self.q_hi * b
        lo, hi = (e0, e1) if e0 <= e1 else (e1, e0)
        dist = lo if lo > 0.0 else (-hi if hi < 0.0 else 0.0)
        return self.c - dist

    def cost(self, s: float) -> float:
        """``g(s) = (1-s)^2 + (1-q*(s))^2``, inf where the W bound cannot hold."""
        a, b, _, _ = angular_terms(s, *self.args, self.mode, self.th_prev)
        q = best_q(a, b, self.c, self.q_lo, self.q_hi)
        return math.inf if q is None else (1.0 - s) ** 2 + (1.0 - q) ** 2

    def q_of(self, s: float) -> float | None:
        a, b, _, _ = angular_terms(s, *self.args, self.mode, self.th_prev)
        return best_q(a, b, self.c, self.q_lo, self.q_hi)

    def sample(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return angular_terms_array(s, *self.args, self.mode, self.th_prev)


def _edge(p: _Problem, s_in: float, s_out: float) -> float:
    """Feasible point nearest the boundary between feasible ``s_in`` and infeasible ``s_out`` (secant + bisection)."""
    f_in, f_out = p.margin(s_in), p.margin(s_out)
    for _ in range(60):
        if abs(s_out - s_in) <= _ROOT_TOL * max(1.0, abs(s_in)):
            break
        # Illinois-style secant step, guarded to stay inside the bracket; bisection otherwise.
        t = s_in + (s_out - s_in) * f_in / (f_in - f_out) if f_in != f_out else 0.5 * (s_in + s_out)
        lo, hi = min(s_in, s_out), max(s_in, s_out)
        if not lo + 0.01 * (hi - lo) < t < hi - 0.01 * (hi - lo):
            t = 0.5 * (s_in + s_out)
        ft = p.margin(t)
        if ft >= 0.0:
            s_in, f_in = t, ft
            f_out *= 0.5
        else:
            s_out, f_out = t, ft
            f_in *= 0.5
    return s_in


def _golden_max(f, lo: float, hi: float, iters: int) -> tuple[float, float]:
    """Golden-section search for a maximum of ``f`` on [lo, hi]; returns (s, f(s)) of the best point seen."""
    x1 = lo + _GOLD * (hi - lo)
    x2 = hi - _GOLD * (hi - lo)
    f1, f2 = f(x1), f(x2)
    best = (x1, f1) if f1 >= f2 else (x2, f2)
    for _ in range(iters):
        if f1 >= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = lo + _GOLD * (hi - lo)
            f1 = f(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = hi - _GOLD * (hi - lo)
            f2 = f(x2)
        if f1 > best[1]:
            best = (x1, f1)
        if f2 > best[1]:
            best = (x2, f2)
    return best


def _samples(p: _Problem, s_lo: float, s_hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample s on [s_lo, s_hi], refined where the W endpoints move more than c/2 between neighbours."""
    s = np.linspace(s_lo, s_hi, _GRID)
    a, b = p.sample(s)
    tol = 0.5 * p.c
    for _ in range(_REFINE_ROUNDS):
        e0 = a + p.q_lo * b
        e1 = a + p.q_hi * b
        jump = (np.abs(np.diff(e0)) > tol) | (np.abs(np.diff(e1)) > tol)
        jump &= np.diff(s) > 1e-12
        if not jump.any():
            break
        idx = np.flatnonzero(jump)
        mid = 0.5 * (s[idx] + s[idx + 1])
        am, bm = p.sample(mid)
        s = np.insert(s, idx + 1, mid)
        a = np.insert(a, idx + 1, am)
        b = np.insert(b, idx + 1, bm)
    return s, a, b


def search(p: _Problem, s_lo: float, s_hi: float) -> tuple[float, float] | None:
    """Global minimum of ``g(s)`` over the W-feasible part of [s_lo, s_hi]; returns (s, q) or None."""
    s, a, b = _samples(p, s_lo, s_hi)
    c, q_lo, q_hi = p.c, p.q_lo, p.q_hi
    e0 = a + q_lo * b
    e1 = a + q_hi * b
    lo = np.minimum(e0, e1)
    hi = np.maximum(e0, e1)
    margin = c - np.where(lo > 0.0, lo, np.where(hi < 0.0, -hi, 0.0))
    feas = margin >= 0.0
    # Windows [start, end] of feasible s, as (left edge, right edge, sample indices inside).
    windows: list[tuple[float, float]] = []
    n = s.size
    i = 0
    while i < n:
        if not feas[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and feas[j + 1]:
            j += 1
        left = s[i] if i == 0 else _edge(p, float(s[i]), float(s[i - 1]))
        right = s[j] if j == n - 1 else _edge(p, float(s[j]), float(s[j + 1]))
        windows.append((float(left), float(right)))
        i = j + 1
    # Near-tangent windows: an infeasible local maximum of the margin that comes within c of zero.
    for k in range(n):
        if feas[k] or margin[k] < -c:
            continue
        left_ok = k == 0 or margin[k] >= margin[k - 1]
        right_ok = k == n - 1 or margin[k] >= margin[k + 1]
        if not (left_ok and right_ok):
            continue
        lo_s, hi_s = float(s[max(k - 1, 0)]), float(s[min(k + 1, n - 1)])
        if hi_s <= lo_s:
            continue
        sm, fm = _golden_max(p.margin, lo_s, hi_s, 40)
        if fm >= 0.0:
            windows.append((_edge(p, sm, lo_s) if p.margin(lo_s) < 0 else lo_s,
                            _edge(p, sm, hi_s) if p.margin(hi_s) < 0 else hi_s))
    if not windows:
        return None
    neg_cost = lambda x: -p.cost(x)  # noqa: E731
    best_s, best_g = math.nan, math.inf
    for left, right in windows:
        # Candidates: both edges, the samples inside, then a golden polish around the best one.
        inside = s[(s > left) & (s < right)]
        cand = np.concatenate(([left], inside, [right]))
        costs = np.array([p.cost(float(x)) for x in cand]) if cand.size <= 8 else _costs(p, cand)
        k = int(np.argmin(costs))
        if costs[k] < best_g:
            best_s, best_g = float(cand[k]), float(costs[k])
        lo_s, hi_s = float(cand[max(k - 1, 0)]), float(cand[min(k + 1, cand.size - 1)])
        if hi_s > lo_s:
            sm, gm = _golden_max(neg_cost, lo_s, hi_s, 30)
            if -gm < best_g:
                best_s, best_g = sm, -gm
    if not math.isfinite(best_g):
        return None
    q = p.q_of(best_s)
    return None if q is None else (best_s, q)


def _costs(p: _Problem, s: np.ndarray) -> np.ndarray:
    """Vectorised ``g(s)``."""
    a, b = p.sample(s)
    c, q_lo, q_hi = p.c, p.q_lo, p.q_hi
    with np.errstate(divide="ignore", invalid="ignore"):
        sg = np.sign(b)
        ab = np.abs(b)
        up = np.where(ab > 0, (c - a * sg) / ab, np.where(np.abs(a) <= c, np.inf, -np.inf))
        dn = np.where(ab > 0, (-c - a * sg) / ab, np.where(np.abs(a) <= c, -np.inf, np.inf))
    qs = np.minimum(up, q_hi)
    ok = np.maximum(dn, q_lo) <= qs
    return np.where(ok, (1.0 - s) ** 2 + (1.0 - qs) ** 2, np.inf)


def solve(
    x: float, y: float, th: float, x0: float, y0: float, x1: float, y1: float, x2: float, y2: float,
    sample_time: float, v_max: float, w_max: float,
    kv_min: float, kw_min: float, kv_max: float, kw_max: float,
    mode: str, th_prev: float | None, keep_curvature: bool = False,
) -> tuple[float, float, float, float, float, float, str, float]:
    """Solve one sample. Returns ``(kv, kw, v, w, v_cmd, w_cmd, status, th_ez)``.

    ``v, w`` are always inside ``[-v_max, v_max] x [-w_max, w_max]``; ``v_cmd, w_cmd`` are the law's output
    for the chosen gains before saturation. Inputs are trusted (plain finite floats, validated by callers).
    """
    s_lo, s_hi = 1.0 - kv_max, 1.0 - kv_min
    q_lo, q_hi = 1.0 - kw_max, 1.0 - kw_min
    ex, ey = x0 - x, y0 - y
    dx, dy = x1 - x0, y1 - y0
    c = sample_time * w_max
    if mode == "previous" and th_prev is None:
        mode = "same"  # at n = 0, th_ez_prev := th_ez, which is the pure P law (SPEC §2)
    tp = 0.0 if th_prev is None else th_prev
    args = (x, y, th, x0, y0, x1, y1, x2, y2)
    iv = v_interval(ex, ey, dx, dy, sample_time * v_max, s_lo, s_hi)
    if iv is None:
        # Reference too fast: take the s that needs the least speed, and saturate V.
        a2 = ex * ex + ey * ey
        s = s_hi if a2 <= 1e-300 else min(max(-(dx * ex + dy * ey) / a2, s_lo), s_hi)
        a, b, r, tez = angular_terms(s, *args, mode, tp)
        q = best_q(a, b, c, q_lo, q_hi)
        if q is None:
            q = least_w_q(a, b, q_lo, q_hi)
        status = INFEASIBLE_V
    else:
        s = iv[1]
        a, b, r, tez = angular_terms(s, *args, mode, tp)
        q = best_q(a, b, c, q_lo, q_hi)
        if q is not None and q == q_hi:
            status = INTERIOR if s == s_hi else V_BOUND
        else:
            found = search(_Problem(args, mode, tp, c, q_lo, q_hi), iv[0], iv[1])
            if found is None:
                q = least_w_q(a, b, q_lo, q_hi)
                status = INFEASIBLE_W
            else:
                s, q = found
                a, b, r, tez = angular_terms(s, *args, mode, tp)
                status = W_BOUND
    v_cmd = r / sample_time
    w_cmd = (a + q * b) / sample_time
    v = min(v_cmd, v_max)
    w = min(max(w_cmd, -w_max), w_max)
    if keep_curvature and w != w_cmd and w_cmd != 0.0:
        v *= w / w_cmd  # same factor on V keeps the path's curvature
    return 1.0 - s, 1.0 - q, v, w, v_cmd, w_cmd, status, tez

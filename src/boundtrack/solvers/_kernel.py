"""Optional compiled kernel of the exact gain solver (:mod:`boundtrack.solvers.exact`), for numba.

The same algorithm as :func:`exact.solve` / :func:`exact.search`, step for step and in the same order (closed
form; grid of ``_GRID`` samples refined where ``a + q b`` moves more than c/2 between neighbours except at
+-pi wrap jumps; window edges and kw_min-kink roots by Illinois; hidden-piece probes; smooth-minimum polish;
the rigorous right-to-left lower-bound pruning; the tolerant ``best_q``; the infeasible fallbacks and the final
clamping), written on plain floats, ``math`` and preallocated numpy arrays so that ``numba.njit`` compiles it.
Modes and statuses are small ints; "absent" results are flagged (a bool or NaN) instead of ``None``.

This module is imported only by :func:`boundtrack.solvers.exact._build_kernel`, which decides whether it is
wanted (numba installed, ``BOUNDTRACK_NO_JIT`` unset). :func:`compile_kernel` returns the compiled entry point.
Without compilation the functions here still run as (slow) plain Python, which is how they can be debugged.
"""

from __future__ import annotations

import math
from types import FunctionType

import numpy as np

PREDICT, PREVIOUS, SAME = 0, 1, 2
MODES = {"predict": PREDICT, "previous": PREVIOUS, "same": SAME}
# Status codes, in the order of exact.STATUSES.
INTERIOR, V_BOUND, W_BOUND, INFEASIBLE_W, INFEASIBLE_V = 0, 1, 2, 3, 4

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_DELTA_EPS = 1e-12  # boundtrack.core.law.DELTA_EPS
_GRID = 65  # exact._GRID
_REFINE_ROUNDS = 12  # exact._REFINE_ROUNDS
_ROOT_TOL = 1e-14  # exact._ROOT_TOL
_GOLD = 0.3819660112501051  # exact._GOLD

# What a scalar evaluation returns (the three functions of exact._Problem).
F_MARGIN, F_MHI, F_COST = 0, 1, 2

# Cell flags of the search.
_KINK, _DOWN, _UP = 1, 2, 4


def _wrap_pi(v):
    """``v % 2pi - pi`` (Python's float modulo) for ``v = angle + pi``, without fmod in the usual range.

    Bit-identical to ``(v % _TWO_PI) - _PI``: for v in [2pi, 4pi) the remainder v - 2pi is exact (Sterbenz),
    and for v in [-2pi, 0) Python's modulo is the rounded sum v + 2pi, as here.
    """
    if v >= 0.0:
        if v < _TWO_PI:
            m = v
        elif v < 2.0 * _TWO_PI:
            m = v - _TWO_PI
        else:
            m = v % _TWO_PI
    elif v >= -_TWO_PI:
        m = v + _TWO_PI
    else:
        m = v % _TWO_PI
    return m - _PI


def _far(ux, uy):
    """``math.hypot(ux, uy) >= _DELTA_EPS``, deciding by the sum of squares away from the threshold."""
    q = ux * ux + uy * uy
    if q > 1.000001e-24:
        return True
    if q < 0.999999e-24:
        return False
    return math.hypot(ux, uy) >= _DELTA_EPS


def terms(s, P, mode):
    """``(a, b, r, th_ez)`` at ``s``: :func:`boundtrack.core.law.angular_terms` with an int mode, on the packed
    instance ``P = (x, y, th, x0, y0, x1, y1, x2, y2, th_prev, c, q_lo, q_hi, cos th, sin th)``."""
    x, y, th, x0, y0, x1, y1, x2, y2, th_prev = P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9]
    dx = (x1 - x0) + s * (x0 - x)
    dy = (y1 - y0) + s * (y0 - y)
    r = math.hypot(dx, dy)
    tez = math.atan2(dy, dx) if r >= _DELTA_EPS else th
    if mode == PREDICT:
        px = x + r * P[13]
        py = y + r * P[14]
        ux = (x2 - x1) + s * (x1 - px)
        uy = (y2 - y1) + s * (y1 - py)
        tez1 = math.atan2(uy, ux) if _far(ux, uy) else tez
        a = _wrap_pi(tez1 - tez + _PI)
        b = _wrap_pi(tez - th + _PI)
    elif mode == PREVIOUS:
        a = _wrap_pi(tez - th_prev + _PI)
        b = _wrap_pi(th_prev - th + _PI)
    else:
        a = 0.0
        b = _wrap_pi(tez - th + _PI)
    return a, b, r, tez


def v_interval(ex, ey, dx, dy, rmax, s_lo, s_hi):
    """exact.v_interval: ``(ok, lo, hi)``."""
    a2 = ex * ex + ey * ey
    b1 = dx * ex + dy * ey
    c0 = dx * dx + dy * dy - rmax * rmax
    if a2 <= 1e-300:
        return c0 <= 0.0, s_lo, s_hi
    disc = b1 * b1 - a2 * c0
    if disc < 0.0:
        return False, s_lo, s_hi
    qq = -(b1 + math.copysign(math.sqrt(disc), b1))
    if qq == 0.0:
        r1 = 0.0
        r2 = 0.0
    else:
        r1 = qq / a2
        r2 = c0 / qq
    if r1 <= r2:
        lo, hi = r1, r2
    else:
        lo, hi = r2, r1
    lo = max(lo, s_lo)
    hi = min(hi, s_hi)
    return lo <= hi, lo, hi


def best_q(a, b, c, q_lo, q_hi):
    """exact.best_q: ``(ok, q)``."""
    if b == 0.0:
        return abs(a) <= c, q_hi
    if b > 0.0:
        lo = (-c - a) / b
        hi = (c - a) / b
    else:
        lo = (c - a) / b
        hi = (-c - a) / b
    lo = max(lo, q_lo)
    hi = min(hi, q_hi)
    return lo <= hi + 1e-12, (hi if hi >= q_lo else q_lo)


def least_w_q(a, b, q_lo, q_hi):
    """exact.least_w_q."""
    if b == 0.0:
        return q_hi
    return min(max(-a / b, q_lo), q_hi)


def _margin_ab(a, b, c, q_lo, q_hi):
    e0 = a + q_lo * b
    e1 = a + q_hi * b
    if e0 <= e1:
        lo, hi = e0, e1
    else:
        lo, hi = e1, e0
    dist = lo if lo > 0.0 else (-hi if hi < 0.0 else 0.0)
    return c - dist


def _cost_ab(s, a, b, c, q_lo, q_hi):
    ok, q = best_q(a, b, c, q_lo, q_hi)
    return (1.0 - s) ** 2 + (1.0 - q) ** 2 if ok else math.inf


def feval(which, s, P, mode):
    """``exact._Problem.margin`` / ``margin_hi`` / ``cost`` at ``s`` (``which`` = F_MARGIN / F_MHI / F_COST)."""
    a, b, _, _ = terms(s, P, mode)
    c, q_lo, q_hi = P[10], P[11], P[12]
    if which == F_COST:
        return _cost_ab(s, a, b, c, q_lo, q_hi)
    if which == F_MARGIN:
        return _margin_ab(a, b, c, q_lo, q_hi)
    return c - abs(a + q_hi * b)


def root(which, P, mode, s_in, f_in, s_out, f_out):
    """exact._root on ``feval(which)``."""
    side = 0
    for _ in range(80):
        w = s_out - s_in
        if abs(w) <= _ROOT_TOL:
            break
        t = s_in - f_in * w / (f_out - f_in) if f_out != f_in else s_in + 0.5 * w
        if not 0.0 < (t - s_in) / w < 1.0:
            t = s_in + 0.5 * w
        ft = feval(which, t, P, mode)
        if ft >= 0.0:
            s_in, f_in = t, ft
            if side == 1:
                f_out *= 0.5
            side = 1
        else:
            s_out, f_out = t, ft
            if side == -1:
                f_in *= 0.5
            side = -1
    return s_in


def _vertex(x0, f0, x1, f1, x2, f2):
    """exact._vertex, NaN for None."""
    if not x0 < x1 < x2:
        return math.nan
    d1 = (f1 - f0) / (x1 - x0)
    d2 = (f2 - f1) / (x2 - x1)
    curv = (d2 - d1) / (x2 - x0)
    if not curv > 0.0:
        return math.nan
    return 0.5 * (x0 + x1) - d1 / (2.0 * curv)


def polish_min(which, sign, P, mode, x0, f0, x1, f1, x2, f2, xtol, stop):
    """exact._polish_min on ``sign * feval(which)`` (sign -1 for the probes of hidden pieces)."""
    for _ in range(40):
        if x2 - x0 <= xtol or f1 <= stop:
            break
        ends = math.isfinite(f0) and math.isfinite(f2)
        xv = _vertex(x0, f0, x1, f1, x2, f2) if ends else math.nan
        none = math.isnan(xv)
        if none or not x0 < xv < x2 or abs(xv - x1) < 0.5 * xtol:
            if not none and abs(xv - x1) < 0.5 * xtol and ends:
                break
            xv = x1 + _GOLD * (x2 - x1) if x2 - x1 > x1 - x0 else x1 - _GOLD * (x1 - x0)
        fv = sign * feval(which, xv, P, mode)
        if fv < f1:
            if xv < x1:
                x2, f2 = x1, f1
            else:
                x0, f0 = x1, f1
            x1, f1 = xv, fv
        elif xv < x1:
            x0, f0 = xv, fv
        else:
            x2, f2 = xv, fv
    return x1, f1


def hidden_piece(which, P, mode, s, val, k, want_left):
    """exact._hidden_pieces for one cell ``k``: ``(found, left, right)`` (left only if ``want_left``)."""
    lo_s = s[k - 1]
    hi_s = s[k + 1]
    sm, fm = polish_min(which, -1.0, P, mode, lo_s, -val[k - 1], s[k], -val[k], hi_s, -val[k + 1], 1e-13, 0.0)
    fm = -fm
    if not fm >= 0.0:
        return False, lo_s, hi_s
    left = lo_s
    if want_left and val[k - 1] < 0.0:
        left = root(which, P, mode, sm, fm, lo_s, val[k - 1])
    right = root(which, P, mode, sm, fm, hi_s, val[k + 1]) if val[k + 1] < 0.0 else hi_s
    return True, left, right


def samples(P, mode, s_lo, s_hi):
    """exact._samples: ``(s, a, b)``, refined where the W endpoints move more than c/2."""
    n = _GRID
    s = np.empty(n)
    a = np.empty(n)
    b = np.empty(n)
    width = s_hi - s_lo
    for i in range(n):
        s[i] = s_lo + width * (i / (_GRID - 1.0))
        ai, bi, _, _ = terms(s[i], P, mode)
        a[i] = ai
        b[i] = bi
    tol = 0.5 * P[10]
    q_lo, q_hi = P[11], P[12]
    flag = np.zeros(n - 1, dtype=np.bool_)
    for rnd in range(_REFINE_ROUNDS):
        n = s.shape[0]
        if flag.shape[0] < n - 1:
            flag = np.zeros(n - 1, dtype=np.bool_)
        moved = False
        count = 0
        for i in range(n - 1):
            da = a[i + 1] - a[i]
            db = b[i + 1] - b[i]
            move = max(abs(da + q_lo * db), abs(da + q_hi * db))
            f = False
            if move > tol:
                moved = True
                # A jump by ~2pi is the wrap at +-pi (a true discontinuity): the root tasks bracket it.
                f = abs(da) < _PI and abs(db) < _PI and (rnd == 0 or s[i + 1] - s[i] > 1e-12)
                if f:
                    count += 1
            flag[i] = f
        if not moved or count == 0:
            break
        m = n + count
        s2 = np.empty(m)
        a2 = np.empty(m)
        b2 = np.empty(m)
        j = 0
        for i in range(n):
            s2[j] = s[i]
            a2[j] = a[i]
            b2[j] = b[i]
            j += 1
            if i < n - 1 and flag[i]:
                mid = 0.5 * (s[i] + s[i + 1])
                am, bm, _, _ = terms(mid, P, mode)
                s2[j] = mid
                a2[j] = am
                b2[j] = bm
                j += 1
        s, a, b = s2, a2, b2
    return s, a, b


def _edge_root(i, P, mode, s, margin, mhi, cell, roots):
    """The exact boundary point in edge cell i (kink first, then window edge), computed once."""
    if math.isnan(roots[i]):
        if cell[i] & _KINK:
            roots[i] = root(F_MHI, P, mode, s[i], mhi[i], s[i + 1], mhi[i + 1])
        elif cell[i] & _DOWN:
            roots[i] = root(F_MARGIN, P, mode, s[i], margin[i], s[i + 1], margin[i + 1])
        else:
            roots[i] = root(F_MARGIN, P, mode, s[i + 1], margin[i + 1], s[i], margin[i])
    return roots[i]


def _order_right_to_left(right, nt):
    """Indices of ``right[:nt]`` by decreasing value, ties in index order (Python's stable sort on -right).

    Insertion sort for the usual handful of tasks, a bottom-up merge sort beyond (both stable).
    """
    order = np.empty(nt, dtype=np.int64)
    if nt <= 24:
        for j in range(nt):
            v = right[j]
            m = j
            while m > 0 and right[order[m - 1]] < v:
                order[m] = order[m - 1]
                m -= 1
            order[m] = j
        return order
    for j in range(nt):
        order[j] = j
    buf = np.empty(nt, dtype=np.int64)
    width = 1
    while width < nt:
        lo = 0
        while lo < nt:
            mid = min(lo + width, nt)
            hi = min(lo + 2 * width, nt)
            i, j, k = lo, mid, lo
            while i < mid and j < hi:
                if right[order[j]] > right[order[i]]:  # strictly: equal keys keep the left run first
                    buf[k] = order[j]
                    j += 1
                else:
                    buf[k] = order[i]
                    i += 1
                k += 1
            while i < mid:
                buf[k] = order[i]
                i += 1
                k += 1
            while j < hi:
                buf[k] = order[j]
                j += 1
                k += 1
            lo = hi
        order, buf = buf, order
        width *= 2
    return order


def _values(s, a, b, c, q_lo, q_hi):
    """Sampled ``margin``, ``margin_hi``, ``g``, and the index of the first smallest g (np.argmin)."""
    n = s.shape[0]
    margin = np.empty(n)
    mhi = np.empty(n)
    g = np.empty(n)
    kbest = 0
    for i in range(n):
        ai, bi = a[i], b[i]
        margin[i] = _margin_ab(ai, bi, c, q_lo, q_hi)
        mhi[i] = c - abs(ai + q_hi * bi)
        g[i] = _cost_ab(s[i], ai, bi, c, q_lo, q_hi)
        if g[i] < g[kbest]:
            kbest = i
    return margin, mhi, g, kbest


def _tasks(s, margin, mhi, g, c):
    """The tasks of exact.search in the order it lists them (kinks, down edges, up edges, hidden kink pieces,
    hidden windows, smooth minima): ``(right end, kind, index)`` arrays, their count, and the edge-cell flags."""
    n = s.shape[0]
    cap = 6 * n
    t_right = np.empty(cap)
    t_kind = np.empty(cap, dtype=np.int64)
    t_idx = np.empty(cap, dtype=np.int64)
    cell = np.zeros(n, dtype=np.int64)
    nt = 0
    for kind in range(3):
        flag = _KINK if kind == 0 else (_DOWN if kind == 1 else _UP)
        for i in range(n - 1):
            if kind == 0:
                hit = mhi[i] >= 0.0 and not mhi[i + 1] >= 0.0
            elif kind == 1:
                hit = margin[i] >= 0.0 and not margin[i + 1] >= 0.0
            else:
                hit = margin[i + 1] >= 0.0 and not margin[i] >= 0.0
            if hit:
                cell[i] |= flag
                t_right[nt] = s[i + 1]
                t_kind[nt] = kind
                t_idx[nt] = i
                nt += 1
    for kind in range(3, 6):
        v = mhi if kind == 3 else margin
        for k in range(1, n - 1):
            if kind == 5:
                gk = g[k]
                hit = math.isfinite(gk) and gk <= g[k - 1] and gk <= g[k + 1]
            else:
                vk = v[k]
                hit = vk >= v[k - 1] and vk >= v[k + 1] and vk < 0.0 and vk >= -c
            if hit:
                t_right[nt] = s[k + 1]
                t_kind[nt] = kind
                t_idx[nt] = k
                nt += 1
    return t_right, t_kind, t_idx, nt, cell


def _smooth(k, P, mode, s, margin, mhi, g, cell, roots):
    """A smooth-minimum task at sample k: ``(done, s, g)`` of the polished minimum (done False: skipped)."""
    if not s[k - 1] < s[k] < s[k + 1]:
        return False, 0.0, 0.0
    left_edge_cell = cell[k - 1] != 0
    this_edge_cell = cell[k] != 0
    if left_edge_cell and this_edge_cell:
        return False, 0.0, 0.0
    if left_edge_cell:
        # The sampled minimum sits beside a kink or window edge, which its root task solves exactly;
        # polish only the smooth side, bracketed by that root.
        xr = _edge_root(k - 1, P, mode, s, margin, mhi, cell, roots)
        gr = feval(F_COST, xr, P, mode)
        if not (xr < s[k] and math.isfinite(gr) and gr >= g[k]):
            return False, 0.0, 0.0
        xm, gm = polish_min(F_COST, 1.0, P, mode, xr, gr, s[k], g[k], s[k + 1], g[k + 1], 1e-10, -math.inf)
    elif this_edge_cell:
        xr = _edge_root(k, P, mode, s, margin, mhi, cell, roots)
        gr = feval(F_COST, xr, P, mode)
        if not (xr > s[k] and math.isfinite(gr) and gr >= g[k]):
            return False, 0.0, 0.0
        xm, gm = polish_min(F_COST, 1.0, P, mode, s[k - 1], g[k - 1], s[k], g[k], xr, gr, 1e-10, -math.inf)
    else:
        # A smooth local minimum: polish from the sampled minimum and its neighbours.
        xm, gm = polish_min(F_COST, 1.0, P, mode, s[k - 1], g[k - 1], s[k], g[k], s[k + 1], g[k + 1], 1e-10,
                            -math.inf)
    return True, xm, gm


def search(P, mode, s_lo, s_hi):
    """exact.search: ``(found, s, q)``, the global minimum of g(s) over the W-feasible part of [s_lo, s_hi]."""
    s, a, b = samples(P, mode, s_lo, s_hi)
    c, q_lo, q_hi = P[10], P[11], P[12]
    margin, mhi, g, kbest = _values(s, a, b, c, q_lo, q_hi)
    best_s = s[kbest]
    best_g = g[kbest]
    t_right, t_kind, t_idx, nt, cell = _tasks(s, margin, mhi, g, c)
    if nt == 0 and not math.isfinite(best_g):
        return False, 0.0, 0.0
    # Right to left (stably), skipping a task once no point of its cell can beat the best found (the rigorous
    # bound g >= (1 - right end)^2 + (1 - q_hi)^2).
    order = _order_right_to_left(t_right, nt)
    roots = np.full(s.shape[0], math.nan)
    floor_q = (1.0 - q_hi) ** 2
    for j in range(nt):
        t = order[j]
        kind = t_kind[t]
        i = t_idx[t]
        if (1.0 - t_right[t]) ** 2 + floor_q >= best_g:
            continue
        x_a = math.nan
        x_b = math.nan
        if kind == 0 or kind == 2:
            x_a = _edge_root(i, P, mode, s, margin, mhi, cell, roots)
        elif kind == 1:
            if cell[i] & _KINK:  # a kink cell's cached root is the kink's: this one is the window edge
                x_a = root(F_MARGIN, P, mode, s[i], margin[i], s[i + 1], margin[i + 1])
            else:
                x_a = _edge_root(i, P, mode, s, margin, mhi, cell, roots)
        elif kind == 3:
            found, _, right_edge = hidden_piece(F_MHI, P, mode, s, mhi, i, False)
            if found:
                x_a = right_edge
        elif kind == 4:
            found, left_edge, right_edge = hidden_piece(F_MARGIN, P, mode, s, margin, i, True)
            if found:
                x_a = left_edge
                x_b = right_edge
        else:
            done, xm, gm = _smooth(i, P, mode, s, margin, mhi, g, cell, roots)
            if done and gm < best_g:
                best_s, best_g = xm, gm
            continue
        if not math.isnan(x_a):
            gx = feval(F_COST, x_a, P, mode)
            if gx < best_g:
                best_s, best_g = x_a, gx
        if not math.isnan(x_b):
            gx = feval(F_COST, x_b, P, mode)
            if gx < best_g:
                best_s, best_g = x_b, gx
    if not math.isfinite(best_g):
        return False, 0.0, 0.0
    a_b, b_b, _, _ = terms(best_s, P, mode)
    ok, q = best_q(a_b, b_b, c, q_lo, q_hi)
    return ok, best_s, q


def solve(x, y, th, x0, y0, x1, y1, x2, y2, sample_time, v_max, w_max, kv_min, kw_min, kv_max, kw_max,
          mode, th_prev, keep_curvature):
    """exact.solve with an int ``mode`` (already ``SAME`` for ``previous`` at n = 0) and a float ``th_prev``.

    Returns ``(kv, kw, v, w, v_cmd, w_cmd, status code, th_ez)``.
    """
    s_lo, s_hi = 1.0 - kv_max, 1.0 - kv_min
    q_lo, q_hi = 1.0 - kw_max, 1.0 - kw_min
    ex, ey = x0 - x, y0 - y
    dx, dy = x1 - x0, y1 - y0
    c = sample_time * w_max
    P = (x, y, th, x0, y0, x1, y1, x2, y2, th_prev, c, q_lo, q_hi, math.cos(th), math.sin(th))
    ok, iv_lo, iv_hi = v_interval(ex, ey, dx, dy, sample_time * v_max, s_lo, s_hi)
    if not ok:
        # Reference too fast: take the s that needs the least speed, and saturate V.
        a2 = ex * ex + ey * ey
        s = s_hi if a2 <= 1e-300 else min(max(-(dx * ex + dy * ey) / a2, s_lo), s_hi)
        a, b, r, tez = terms(s, P, mode)
        okq, q = best_q(a, b, c, q_lo, q_hi)
        if not okq:
            q = least_w_q(a, b, q_lo, q_hi)
        status = INFEASIBLE_V
    else:
        s = iv_hi
        a, b, r, tez = terms(s, P, mode)
        okq, q = best_q(a, b, c, q_lo, q_hi)
        if okq and q == q_hi:
            status = INTERIOR if s == s_hi else V_BOUND
        else:
            found, s_f, q_f = search(P, mode, iv_lo, iv_hi)
            if not found:
                q = least_w_q(a, b, q_lo, q_hi)
                status = INFEASIBLE_W
            else:
                s, q = s_f, q_f
                a, b, r, tez = terms(s, P, mode)
                status = W_BOUND
    v_cmd = r / sample_time
    w_cmd = (a + q * b) / sample_time
    v = min(v_cmd, v_max)
    w = min(max(w_cmd, -w_max), w_max)
    if keep_curvature and w != w_cmd and w_cmd != 0.0:
        v *= w / w_cmd  # same factor on V keeps the path's curvature
    return 1.0 - s, 1.0 - q, v, w, v_cmd, w_cmd, status, tez


_HELPERS = ("_wrap_pi", "_far", "terms", "v_interval", "best_q", "least_w_q", "_margin_ab", "_cost_ab", "feval",
            "root", "_vertex", "polish_min", "hidden_piece", "samples", "_edge_root", "_order_right_to_left",
            "_values", "_tasks", "_smooth", "search")


def compile_kernel():
    """Compile this module's functions with numba and return the compiled :func:`solve`.

    The entry point is compiled eagerly for its one signature (float64 arguments, int64 mode, boolean) and
    cached on disk; its callees are compiled into it. They are compiled from copies bound to a private
    namespace, so the plain-Python functions of this module stay as they are. Raises ImportError without
    numba; the caller handles warnings and failures.
    """
    import numba
    from numba import types

    g = globals()
    ns = dict(g)
    for name in (*_HELPERS, "solve"):
        f = g[name]
        ns[name] = FunctionType(f.__code__, ns, f.__name__, f.__defaults__)
    for name in _HELPERS:
        # Resolved through the namespace when the entry point is compiled.
        ns[name] = numba.njit(error_model="numpy")(ns[name])
    sig = (types.float64,) * 16 + (types.int64, types.float64, types.boolean)
    try:
        return numba.njit(sig, cache=True, error_model="numpy")(ns["solve"])
    except RuntimeError:  # no writable cache location: compile without the disk cache
        return numba.njit(sig, error_model="numpy")(ns["solve"])

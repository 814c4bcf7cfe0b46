"""Exact solver of the gain NLP of Section 3.2 (SPEC §3), exploiting its structure.

With ``s = 1 - kv`` and ``q = 1 - kw`` the problem is: maximise-ish ``-( (1-s)^2 + (1-q)^2 )`` subject to

* ``|d + s e|^2 <= (T0 v_max)^2`` — a quadratic in s, so the V-feasible s form one interval, in closed form;
* ``|a(s) + q b(s)| <= c = T0 w_max`` — affine in q for fixed s, so the best q, ``q*(s)``, is explicit.

The objective decreases in both s and q, so if ``q*`` at the largest V-feasible s equals its upper end, that
pair is the global optimum (closed-form path: statuses ``interior`` and ``v_bound``). Otherwise the problem is
one-dimensional in s over the V interval: non-smooth, possibly a union of narrow windows. :func:`search`
samples s in one vectorised call, refines adaptively until ``a + q b`` moves less than c/2 between neighbours
for q at both ends of its interval (so no window is crossed unseen), and then visits, right to left, every
cell that can hold the optimum: window edges and the ends of the pieces where kw = kw_min is feasible
(Illinois root finding to 1e-14), windows hidden inside a cell (probed from sampled near-feasible maxima), and
smooth local minima of ``g(s) = (1-s)^2 + (1-q*(s))^2`` (safeguarded parabolic steps). A cell is skipped when
no point in it can beat the best found, by the rigorous bound ``g >= (1 - s_right)^2 + (1 - q_hi)^2``.

Compiled kernel: when numba is installed, :func:`solve` runs the same algorithm compiled
(:mod:`boundtrack.solvers._kernel`, cached on disk, compiled or loaded at the first call); otherwise, or with
the environment variable ``BOUNDTRACK_NO_JIT=1``, or after ``use_kernel(False)``, it runs the pure-Python
implementation below. ``KERNEL`` tells which one runs: ``"numba"`` or ``"python"``.
"""

from __future__ import annotations

import math
import os
import time
import warnings

import numpy as np

from boundtrack.core.law import angular_terms, angular_terms_array

INTERIOR, V_BOUND, W_BOUND = "interior", "v_bound", "w_bound"
INFEASIBLE_W, INFEASIBLE_V = "infeasible_w", "infeasible_v"
#: Status names by the kernel's status codes.
STATUSES: tuple[str, ...] = (INTERIOR, V_BOUND, W_BOUND, INFEASIBLE_W, INFEASIBLE_V)

_GRID = 65  # first sampling of the 1-D search (one vectorised evaluation)
_UNIT = np.linspace(0.0, 1.0, _GRID)
_REFINE_ROUNDS = 12  # each halves the cells where a or a + q b still moves more than c/2
_ROOT_TOL = 1e-14
_GOLD = 0.3819660112501051


def v_interval(
    ex: float, ey: float, dx: float, dy: float, rmax: float, s_lo: float, s_hi: float
) -> tuple[float, float] | None:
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
    # The slack absorbs the rounding of the divisions at a boundary point found by root finding on
    # |a + q b| <= c itself; the command sent is clamped into the bounds in any case.
    return (hi if hi >= q_lo else q_lo) if lo <= hi + 1e-12 else None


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

    def margin_hi(self, s: float) -> float:
        """``c - |a + q_hi b|``: >= 0 where the smallest gain kw = kw_min satisfies the W bound at s."""
        a, b, _, _ = angular_terms(s, *self.args, self.mode, self.th_prev)
        return self.c - abs(a + self.q_hi * b)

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


def _root(f, s_in: float, f_in: float, s_out: float, f_out: float) -> float:
    """Feasible point within ~1e-13 of the boundary between ``f(s_in) >= 0`` and ``f(s_out) < 0``.

    Illinois (regula falsi that halves the stale end's value), bisection when a step leaves the bracket; the
    returned end is always one where ``f >= 0``. ``f_in``, ``f_out`` are the known values at the ends.
    """
    side = 0
    for _ in range(80):
        w = s_out - s_in
        if abs(w) <= _ROOT_TOL:
            break
        t = s_in - f_in * w / (f_out - f_in) if f_out != f_in else s_in + 0.5 * w
        if not 0.0 < (t - s_in) / w < 1.0:
            t = s_in + 0.5 * w
        ft = f(t)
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


def _polish_min(f, x0: float, f0: float, x1: float, f1: float, x2: float, f2: float, *, xtol: float = 1e-10,
                stop: float = -math.inf) -> tuple[float, float]:
    """Minimise ``f`` from a bracket ``x0 < x1 < x2`` with ``f1 <= f0, f2`` (values known).

    Safeguarded parabolic steps (golden steps where the vertex is unusable), as Brent's method; ends when a
    step is below ``xtol``, the bracket is, or ``f <= stop``. Returns the best (x, f(x)) seen.
    """
    for _ in range(40):
        if x2 - x0 <= xtol or f1 <= stop:
            break
        xv = _vertex(x0, f0, x1, f1, x2, f2) if math.isfinite(f0) and math.isfinite(f2) else None
        if xv is None or not x0 < xv < x2 or abs(xv - x1) < 0.5 * xtol:
            if xv is not None and abs(xv - x1) < 0.5 * xtol and math.isfinite(f0) and math.isfinite(f2):
                break  # converged: the parabola's vertex is where we already are
            xv = x1 + _GOLD * (x2 - x1) if x2 - x1 > x1 - x0 else x1 - _GOLD * (x1 - x0)
        fv = f(xv)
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


def _vertex(x0: float, f0: float, x1: float, f1: float, x2: float, f2: float) -> float | None:
    """Abscissa of the vertex of the parabola through three points, or None if it opens downwards."""
    if not x0 < x1 < x2:
        return None
    d1 = (f1 - f0) / (x1 - x0)
    d2 = (f2 - f1) / (x2 - x1)
    curv = (d2 - d1) / (x2 - x0)
    if not curv > 0.0:
        return None
    return 0.5 * (x0 + x1) - d1 / (2.0 * curv)


def _samples(p: _Problem, s_lo: float, s_hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample s on [s_lo, s_hi], refined where the W endpoints move more than c/2 between neighbours."""
    s = s_lo + (s_hi - s_lo) * _UNIT
    a, b = p.sample(s)
    tol = 0.5 * p.c
    q_lo, q_hi = p.q_lo, p.q_hi
    for rnd in range(_REFINE_ROUNDS):
        da = np.diff(a)
        db = np.diff(b)
        move = np.abs(da + q_lo * db)
        np.maximum(move, np.abs(da + q_hi * db), out=move)
        jump = move > tol
        if not jump.any():
            break
        # A jump of a or b by ~2pi is the wrap at +-pi, a true discontinuity that refinement cannot
        # resolve: the root tasks bracket it instead.
        jump &= (np.abs(da) < np.pi) & (np.abs(db) < np.pi)
        if rnd:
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


def _hidden_pieces(f, s: list[float], val: list[float], cells: list[int]) -> list[tuple[float, float]]:
    """Pieces where ``f >= 0`` hidden inside cells around infeasible sampled local maxima of ``f``.

    ``cells`` are interior sample indices k of such maxima; each probe maximises f on [s[k-1], s[k+1]] and,
    if it reaches f >= 0, returns the piece's (left, right) feasible edges.
    """
    out: list[tuple[float, float]] = []
    neg = lambda x: -f(x)  # noqa: E731
    for k in cells:
        lo_s, hi_s = s[k - 1], s[k + 1]
        sm, fm = _polish_min(neg, lo_s, -val[k - 1], s[k], -val[k], hi_s, -val[k + 1], xtol=1e-13, stop=0.0)
        fm = -fm
        if fm >= 0.0:
            left = _root(f, sm, fm, lo_s, val[k - 1]) if val[k - 1] < 0.0 else lo_s
            right = _root(f, sm, fm, hi_s, val[k + 1]) if val[k + 1] < 0.0 else hi_s
            out.append((left, right))
    return out


def _near_maxima(val: np.ndarray, reach: float) -> list[int]:
    """Interior indices of sampled local maxima of ``val`` with ``-reach <= val < 0``.

    (At the ends of the interval the sampled end value is already the edge of the search.)"""
    mid = val[1:-1]
    hit = (mid >= val[:-2]) & (mid >= val[2:]) & (mid < 0.0) & (mid >= -reach)
    return (np.flatnonzero(hit) + 1).tolist()


def search(p: _Problem, s_lo: float, s_hi: float) -> tuple[float, float] | None:
    """Global minimum of ``g(s)`` over the W-feasible part of [s_lo, s_hi]; returns (s, q) or None.

    The minimum of ``g`` is at one of: an edge of a feasible window; the right end of a piece of the set
    where ``q = q_hi`` (kw = kw_min) is feasible (there g = (1-s)^2 + const decreases in s); or a smooth
    local minimum where the W bound is active with q < q_hi. All three kinds are located and compared with
    the best sample. Samples come from one vectorised evaluation; the few refinements are scalar.
    """
    s_a, a, b = _samples(p, s_lo, s_hi)
    c, q_lo, q_hi = p.c, p.q_lo, p.q_hi
    e0 = a + q_lo * b
    e1 = a + q_hi * b
    margin_a = c - np.where(np.minimum(e0, e1) > 0.0, np.minimum(e0, e1),
                            np.where(np.maximum(e0, e1) < 0.0, -np.maximum(e0, e1), 0.0))
    mhi_a = c - np.abs(e1)
    g_a = _costs_ab(s_a, a, b, c, q_lo, q_hi)
    k = int(np.argmin(g_a))
    best_s, best_g = float(s_a[k]), float(g_a[k])
    feas = margin_a >= 0.0
    hf = mhi_a >= 0.0
    # Cells where something happens: feasibility changes, kw_min stops being feasible, hidden pieces.
    up = np.flatnonzero(~feas[:-1] & feas[1:]).tolist()
    down = np.flatnonzero(feas[:-1] & ~feas[1:]).tolist()
    kink = np.flatnonzero(hf[:-1] & ~hf[1:]).tolist()
    hid_w = _near_maxima(margin_a, c)
    hid_h = _near_maxima(mhi_a, c)
    gmin = (np.isfinite(g_a) & np.concatenate(([True], g_a[1:] <= g_a[:-1]))
            & np.concatenate((g_a[:-1] <= g_a[1:], [True])))
    smooth = np.flatnonzero(gmin[1:-1]).tolist()
    if not (up or down or kink or hid_w or hid_h or smooth) and not math.isfinite(best_g):
        return None
    s = s_a.tolist()
    margin = margin_a.tolist()
    mhi = mhi_a.tolist()
    g = g_a.tolist()
    cost, fw, fh = p.cost, p.margin, p.margin_hi
    # Every task lives in a cell [s[i], s[i+1]] (or [s[k-1], s[k+1]]), where no point can cost less than
    # (1 - right end)^2 + (1 - q_hi)^2: tasks are done right to left and skipped once that bound cannot
    # beat the best point found (rigorous pruning; the optimum is usually the rightmost kink).
    tasks: list[tuple[float, int, int]] = []
    tasks += [(s[i + 1], 0, i) for i in kink]
    tasks += [(s[i + 1], 1, i) for i in down]
    tasks += [(s[i + 1], 2, i) for i in up]
    tasks += [(s[k + 1], 3, k) for k in hid_h]
    tasks += [(s[k + 1], 4, k) for k in hid_w]
    tasks += [(s[j + 2], 5, j + 1) for j in smooth]
    tasks.sort(key=lambda t: -t[0])
    kink_set, down_set = set(kink), set(down)
    edge_cells = kink_set | down_set | set(up)
    roots: dict[int, float] = {}

    def edge_root(i: int) -> float:
        """The exact boundary point in edge cell i (kink first, then window edge), computed once."""
        if i not in roots:
            if i in kink_set:
                roots[i] = _root(fh, s[i], mhi[i], s[i + 1], mhi[i + 1])
            elif i in down_set:
                roots[i] = _root(fw, s[i], margin[i], s[i + 1], margin[i + 1])
            else:
                roots[i] = _root(fw, s[i + 1], margin[i + 1], s[i], margin[i])
        return roots[i]

    floor_q = (1.0 - q_hi) ** 2
    for right, kind, i in tasks:
        if (1.0 - right) ** 2 + floor_q >= best_g:
            continue
        if kind == 0:
            xs = [_root(fh, s[i], mhi[i], s[i + 1], mhi[i + 1])]
            roots.setdefault(i, xs[0])
        elif kind == 1:
            xs = [_root(fw, s[i], margin[i], s[i + 1], margin[i + 1])]
            if i not in kink_set:
                roots.setdefault(i, xs[0])
        elif kind == 2:
            xs = [_root(fw, s[i + 1], margin[i + 1], s[i], margin[i])]
            if i not in kink_set:
                roots.setdefault(i, xs[0])
        elif kind == 3:
            xs = [r for _, r in _hidden_pieces(fh, s, mhi, [i])]
        elif kind == 4:
            xs = [x for piece in _hidden_pieces(fw, s, margin, [i]) for x in piece]
        else:
            k = i
            if not s[k - 1] < s[k] < s[k + 1]:
                continue
            if k - 1 in edge_cells or k in edge_cells:
                # The sampled minimum sits beside a kink or window edge, which its root task solves
                # exactly; polish only the smooth side, bracketed by that root.
                if k - 1 in edge_cells and k in edge_cells:
                    continue
                if k - 1 in edge_cells:
                    xr = edge_root(k - 1)
                    gr = cost(xr)
                    if not (xr < s[k] and math.isfinite(gr) and gr >= g[k]):
                        continue
                    xm, gm = _polish_min(cost, xr, gr, s[k], g[k], s[k + 1], g[k + 1])
                else:
                    xr = edge_root(k)
                    gr = cost(xr)
                    if not (xr > s[k] and math.isfinite(gr) and gr >= g[k]):
                        continue
                    xm, gm = _polish_min(cost, s[k - 1], g[k - 1], s[k], g[k], xr, gr)
                if gm < best_g:
                    best_s, best_g = xm, gm
                continue
            # A smooth local minimum: polish from the sampled minimum and its neighbours.
            xm, gm = _polish_min(cost, s[k - 1], g[k - 1], s[k], g[k], s[k + 1], g[k + 1])
            if gm < best_g:
                best_s, best_g = xm, gm
            continue
        for x in xs:
            gx = cost(x)
            if gx < best_g:
                best_s, best_g = x, gx
    if not math.isfinite(best_g):
        return None
    q = p.q_of(best_s)
    return None if q is None else (best_s, q)


def _costs_ab(s: np.ndarray, a: np.ndarray, b: np.ndarray, c: float, q_lo: float, q_hi: float) -> np.ndarray:
    """Vectorised ``g(s)`` from sampled ``a(s), b(s)``; inf where no q satisfies the W bound (as best_q)."""
    ab = np.abs(b)
    asg = a * np.sign(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        qs = np.minimum((c - asg) / ab, q_hi)
        ok = np.maximum((-c - asg) / ab, q_lo) <= qs + 1e-12
    if not ab.all():  # b == 0: W = a / T0 whatever q
        zero = ab == 0.0
        qs[zero] = q_hi
        ok[zero] = np.abs(a[zero]) <= c
    g = (1.0 - s) ** 2 + (1.0 - np.maximum(qs, q_lo)) ** 2
    g[~ok] = np.inf
    return g


# ---------------------------------------------------------------------------------------------------------
# Kernel selection. ``_fast`` is the compiled solve, None (pure Python), or _PENDING (not resolved yet: numba
# is imported, and the kernel compiled or loaded from its cache, at the first call, not at import).

_PENDING = object()
_fast: object = _PENDING
_compiled: object = _PENDING  # the compiled kernel once built (or None if unavailable), kept across use_kernel
_MODES = {"predict": 0, "previous": 1, "same": 2}
_LOAD: dict[str, object] = {}  # how the kernel was obtained: seconds, disk-cache hit or miss (kernel_info)


def _build_kernel():
    """The compiled kernel, or None if numba is absent, disabled by ``BOUNDTRACK_NO_JIT=1``, or fails."""
    global _compiled
    if _compiled is _PENDING:
        _compiled = None
        if os.environ.get("BOUNDTRACK_NO_JIT", "").strip() not in ("", "0"):
            return None
        tic = time.perf_counter()
        try:
            # numba may warn on import, compilation or caching (the test suite turns warnings into errors).
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                from boundtrack.solvers import _kernel

                fn = _kernel.compile_kernel()
                fn(0.0, 0.0, 0.0, 0.0, 0.0, 0.03, 0.0, 0.06, 0.0, 0.1, 0.5, 0.45, 0.92, 0.94, 1.0, 1.0, 0, 0.0,
                   False)
        except Exception:  # ImportError (no numba) or any failure to compile: the pure-Python path
            return None
        _compiled = fn
        stats = getattr(fn, "stats", None)
        _LOAD["seconds"] = time.perf_counter() - tic
        _LOAD["cache"] = ("hit" if stats.cache_hits else "miss") if stats is not None and stats.cache_path else "off"
    return _compiled


def use_kernel(enabled: bool = True) -> str:
    """Choose the compiled kernel (if available) or force the pure-Python solver; returns ``KERNEL``."""
    global _fast
    _fast = _build_kernel() if enabled else None
    return "python" if _fast is None else "numba"


def kernel_info() -> dict[str, object]:
    """``{"kernel": KERNEL, "seconds": time to import numba and compile or load the kernel, "cache": "hit" |
    "miss" | "off"}`` (the last two only once the kernel was built in this process)."""
    if _fast is _PENDING:
        use_kernel(True)
    return {"kernel": "python" if _fast is None else "numba", **_LOAD}


def __getattr__(name: str) -> str:
    if name == "KERNEL":  # resolved on access: compiling (or loading) the kernel is deferred to first use
        if _fast is _PENDING:
            use_kernel(True)
        return "python" if _fast is None else "numba"
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def solve(
    x: float, y: float, th: float, x0: float, y0: float, x1: float, y1: float, x2: float, y2: float,
    sample_time: float, v_max: float, w_max: float,
    kv_min: float, kw_min: float, kv_max: float, kw_max: float,
    mode: str, th_prev: float | None, keep_curvature: bool = False,
) -> tuple[float, float, float, float, float, float, str, float]:
    """Solve one sample. Returns ``(kv, kw, v, w, v_cmd, w_cmd, status, th_ez)``.

    ``v, w`` are always inside ``[-v_max, v_max] x [-w_max, w_max]``; ``v_cmd, w_cmd`` are the law's output
    for the chosen gains before saturation. Inputs are trusted (plain finite floats, validated by callers).
    Runs the compiled kernel when available (see ``KERNEL``), else :func:`solve_python`; same answers.
    """
    fn = _fast
    if fn is _PENDING:
        use_kernel(True)
        fn = _fast
    if fn is None:
        return solve_python(x, y, th, x0, y0, x1, y1, x2, y2, sample_time, v_max, w_max, kv_min, kw_min,
                            kv_max, kw_max, mode, th_prev, keep_curvature)
    if th_prev is None:
        m = 2 if mode == "previous" else _MODES.get(mode, 2)  # n = 0: th_ez_prev := th_ez, the P law (SPEC §2)
        tp = 0.0
    else:
        m = _MODES.get(mode, 2)  # (like angular_terms, anything else is "same")
        tp = th_prev
    kv, kw, v, w, v_cmd, w_cmd, code, tez = fn(  # type: ignore[operator]
        x, y, th, x0, y0, x1, y1, x2, y2, sample_time, v_max, w_max, kv_min, kw_min, kv_max, kw_max, m, tp,
        bool(keep_curvature))
    return kv, kw, v, w, v_cmd, w_cmd, STATUSES[code], tez


def solve_python(
    x: float, y: float, th: float, x0: float, y0: float, x1: float, y1: float, x2: float, y2: float,
    sample_time: float, v_max: float, w_max: float,
    kv_min: float, kw_min: float, kv_max: float, kw_max: float,
    mode: str, th_prev: float | None, keep_curvature: bool = False,
) -> tuple[float, float, float, float, float, float, str, float]:
    """:func:`solve` in pure Python and numpy (the reference implementation of the compiled kernel)."""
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

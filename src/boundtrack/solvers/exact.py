"""Exact solver of the gain NLP of Section 3.2 (Eqs. 20-25): the global optimum, by the problem's structure.

The problem
-----------
With ``s = 1 - kv`` and ``q = 1 - kw`` (Eqs. 10-11, 23-25)::

    minimise  g = (1 - s)^2 + (1 - q)^2
    s.t.      |d + s e| <= T0 v_max              (V bound; e = pd(n) - p(n), d = pd(n+1) - pd(n))
              |a(s) + q b(s)| <= c = T0 w_max    (W bound; a, b: :mod:`boundtrack.core.law`)
              s in [1 - kv_max, 1 - kv_min],  q in [1 - kw_max, 1 - kw_min] = [q_lo, q_hi]

* The V bound is a quadratic in s: the V-feasible s form one interval ``[s_a, s_b]``, in closed form. With the
  projected speed law (Eq. 7, ``T0 V = Delta . (cos th, sin th)``) V is affine in s and the interval is linear
  (:func:`_v_interval_lin`); with ``direction="forward"`` it also holds V >= 0, and where no s gives V >= 0
  (the reference behind the robot) the fallback sends V = 0 and turns (status ``stop``). docs/speed-laws.md.
* For fixed s the W bound is affine in q, so the best q, ``q*(s)``, is explicit (the largest feasible q).
* g falls in both s and q. If ``q*(s_b) = q_hi``, ``(s_b, q_hi)`` is the global optimum: the **closed-form
  path** (status ``interior`` if ``s_b`` is the box's end, else ``v_bound``). A reference faster than
  ``v_max`` has no V-feasible s (``infeasible_v``).
* Otherwise the problem is one-dimensional: minimise ``g(s) = (1 - s)^2 + (1 - q*(s))^2`` over the W-feasible
  part of ``[s_a, s_b]`` (status ``w_bound``; ``infeasible_w`` if that part is empty).

Robot limits (docs/robot-limits-nlp.md): acceleration from the previous command and wheel speeds. The V-side
limits make V's window ``[V_lo, V_hi]``: intervals of s (two for the paper law when a deceleration limit makes
``|Delta|`` bounded below), each solved as above, right first. The W-side limits make ``|a + q b| <= c`` the
window ``lo(s) <= a + q b <= hi(s)`` (:func:`_window`; s-dependent through ``|V(s)|`` with the wheel limit)
everywhere below. Statuses ``accel_v``, ``accel_w``, ``wheel`` name the active limit; the fallback is projected
onto the feasible polygon, which holds the previous command (:func:`project`). All off: the paper's answers.

The 1-D search (:func:`_search`)
--------------------------------
``g`` is piecewise smooth. Its breakpoints are the **edges of the feasible windows** (``c - min_q |a + q b|``
changes sign), the **kinks** where ``kw = kw_min`` stops being feasible (``c - |a + q_hi b|`` changes sign; on
the side where it is feasible ``g = (1-s)^2 + const`` falls in s), and the **wrap jumps** where ``a`` or ``b``
(wrapped angles) jump by 2 pi. Between breakpoints g is smooth. The search

1. samples s (65 points), then halves every cell where ``a + q b`` moves by more than ``c / 2`` for q at either
   end of its interval, the movement of a and b measured modulo 2 pi (so cells that hold a wrap jump are
   refined like any other), down to cells of 1e-12: no window is crossed unseen;
2. sweeps the cells **from right to left** and stops at the first cell where no point can beat the best found,
   by the rigorous bound ``g >= (1 - s_right)^2 + (1 - q_hi)^2`` (the optimum is usually in the rightmost cells);
3. in a cell that holds breakpoints, locates each: a wrap jump by bisection, a window edge or a kink by Illinois
   root finding (regula falsi that halves the stale end), to 1e-14 in s, with a point on each side;
4. splits the swept points (samples and breakpoint sides) into smooth pieces at the breakpoints and polishes
   every local minimum of each piece: a sampled minimum inside a piece from its neighbours, and a minimum at
   a piece's end (a window edge, a kink, a wrap jump, the end of the interval) when the slope there points
   into the piece, from the end, a point 1e-6 of the way in, and the neighbour. The polish is Brent's method
   (safeguarded parabolic interpolation: parabolic steps while they shrink the bracket fast enough,
   golden-section steps otherwise), run until the bracket is 1e-10 wide in s, where g is flat to O(1e-18);
5. probes windows hidden inside a cell (a sampled local maximum of the margin within ``c`` of feasibility) by
   maximising the margin there, and minimises g over any window found.

Every breakpoint and sample is itself a candidate. Step 4 handles the minima just inside a window's edge: a
sampled minimum at a piece's end is never taken as the answer without looking inside the last cell.

Infeasible samples: no gains satisfy the W bound (a 90-degree corner) -> the smallest V-feasible kv and the kw
that minimises |W|, then W saturated (``infeasible_w``); the reference is too fast -> the kv that needs the
least speed, V saturated (``infeasible_v``). The command sent never leaves the bounds.

One source, compiled or interpreted
-----------------------------------
The algorithm is written once, in this module, on plain floats, ``math`` and preallocated numpy arrays, so
that numba compiles it (``numba.njit``, ``cache=True``: compiled once per machine, loaded from numba's disk
cache afterwards). The helpers are plain Python functions registered with ``numba.extending.register_jitable``:
numba compiles them into the entry point, and they stay callable from Python. The compiled entry point is built
at the first solve (or by :func:`warmup`); its ``.py_func`` is :func:`_solve`, the same source run by the
interpreter, which is what tests and debuggers step through. If numba cannot compile the kernel, the solver runs
``.py_func`` (same answers, 20-100x slower) and says so once with a ``RuntimeWarning``; :func:`compiled` tells
which path runs. See ``docs/solver.md`` for the rationale.
"""

from __future__ import annotations

import functools
import hashlib
import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.core import status as status_module
from boundtrack.core.law import GainProblem
from boundtrack.core.params import GOAL_TOLERANCE, HEADING_TOLERANCE, PAPER_KV_MIN, PAPER_KW_MIN, RESTART_TOLERANCE
from boundtrack.core.status import Status
from boundtrack.solvers.result import GainSolution

INTERIOR, V_BOUND, W_BOUND = Status.INTERIOR, Status.V_BOUND, Status.W_BOUND
INFEASIBLE_W, INFEASIBLE_V, STOP = Status.INFEASIBLE_W, Status.INFEASIBLE_V, Status.STOP
ACCEL_V, ACCEL_W, WHEEL = Status.ACCEL_V, Status.ACCEL_W, Status.WHEEL
#: Status names by the kernel's status codes (:attr:`boundtrack.core.status.Status.SOLVER`). ``stop``: forward
#: driving with the projected law and the reference behind the robot (no gain gives V >= 0): V = 0 is sent and
#: the robot turns. ``accel_v``, ``accel_w``, ``wheel``: the robot limit that is active at the optimum
#: (docs/robot-limits-nlp.md).
STATUSES: tuple[str, ...] = Status.SOLVER
(_S_INTERIOR, _S_V_BOUND, _S_W_BOUND, _S_INFEASIBLE_W, _S_INFEASIBLE_V, _S_STOP, _S_ACCEL_V, _S_ACCEL_W,
 _S_WHEEL) = (STATUSES.index(s) for s in (INTERIOR, V_BOUND, W_BOUND, INFEASIBLE_W, INFEASIBLE_V, STOP, ACCEL_V,
                                          ACCEL_W, WHEEL))

#: Heading look-ahead modes (how Eq. 11's th_ez(n+1) is formed) as the kernel's int codes.
PREDICT, PREVIOUS, SAME = 0, 1, 2
MODES: dict[str, int] = {"predict": PREDICT, "previous": PREVIOUS, "same": SAME}
#: Speed laws as the kernel's int codes (core/law.py, docs/speed-laws.md).
PAPER, PROJECTED = 0, 1
LAWS: dict[str, int] = {"paper": PAPER, "projected": PROJECTED}
#: Driving directions as the kernel's int codes.
FORWARD, REVERSE = 0, 1
DIRECTION_CODES: dict[str, int] = {"forward": FORWARD, "reverse": REVERSE}

#: The constrained controller's settings record (one value, built once per controller or robot by
#: :func:`settings`): the settings fields of :class:`~boundtrack.core.law.GainProblem` of the same names, coded
#: for numba, and ``keep_curvature``, which the kernel reads; then the controller's :data:`CONTROLLER_SETTINGS`
#: (the drift observer's gain, the arrival), which :mod:`boundtrack.control.sample` reads. A robot limit that
#: is off is ``inf`` (``track_width``: 1.0).
SETTINGS = np.dtype([
    ("sample_time", "f8"), ("v_max", "f8"), ("w_max", "f8"), ("kv_min", "f8"), ("kw_min", "f8"),
    ("kv_max", "f8"), ("kw_max", "f8"), ("heading_lookahead", "i8"), ("speed_law", "i8"), ("direction", "i8"),
    ("keep_curvature", "?"), ("a_max", "f8"), ("alpha_max", "f8"), ("wheel_speed_max", "f8"),
    ("track_width", "f8"), ("observer", "f8"), ("goal_tolerance", "f8"), ("restart_tolerance", "f8"),
    ("goal_heading", "?"), ("heading_tolerance", "f8"), ("plan", "f8"),
])
#: The settings of the controller around the gain problem (not of :class:`~boundtrack.core.law.GainProblem`).
CONTROLLER_SETTINGS: tuple[str, ...] = ("keep_curvature", "observer", "goal_tolerance", "restart_tolerance",
                                        "goal_heading", "heading_tolerance", "plan")
#: Each setting's value when not given (the paper's controller; the bounds and T0 have none).
SETTING_DEFAULTS: dict[str, Any] = {
    "kv_min": PAPER_KV_MIN, "kw_min": PAPER_KW_MIN, "kv_max": 1.0, "kw_max": 1.0, "heading_lookahead": "predict",
    "speed_law": "paper", "direction": "forward", "keep_curvature": False, "a_max": None, "alpha_max": None,
    "wheel_speed_max": None, "track_width": None, "observer": 0.0, "goal_tolerance": GOAL_TOLERANCE,
    "restart_tolerance": RESTART_TOLERANCE, "goal_heading": False, "heading_tolerance": HEADING_TOLERANCE,
    "plan": 0.0,
}
#: The settings' names, in the record's order.
SETTING_NAMES: tuple[str, ...] = tuple(SETTINGS.names or ())
_CODES: dict[str, dict[str, int]] = {"heading_lookahead": MODES, "speed_law": LAWS, "direction": DIRECTION_CODES}
_OFF: dict[str, float] = {"a_max": math.inf, "alpha_max": math.inf, "wheel_speed_max": math.inf,
                          "track_width": 1.0}

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_DELTA_EPS = 1e-12  # boundtrack.core.law.DELTA_EPS: below this |Delta| the heading keeps th
_Q_ULPS = 8.0 * 2.220446049250313e-16  # _best_q's slack: 8 ulps of the window edge and a
_GRID = 65  # first sampling of the 1-D search
_REFINE_ROUNDS = 48  # each halves the cells where a + q b still moves more than c/2
_MIN_CELL = 1e-12  # cells are not refined below this width in s
_ROOT_TOL = 1e-14  # breakpoints are located to this width in s
_POLISH_TOL = 1e-10  # smooth minima are polished to this bracket width in s
# With the wheel limit the W window's edge switches between a fixed limit and the wheel limit, whose edge moves
# with |V(s)|: g has kinks there that the search does not locate, and a minimum at one is polished to this.
_KINK_TOL = 1e-14
_END_STEP = 1e-6  # fraction of the way into a piece where its end's slope is probed
_GOLD = 0.3819660112501051  # (3 - sqrt 5) / 2

# What a scalar evaluation returns.
_F_MARGIN, _F_MHI, _F_COST = 0, 1, 2


# ---------------------------------------------------------------------------------------------------------
# The law (Eqs. 10-11) on the packed instance
# P = (x, y, th, x0, y0, x1, y1, x2, y2, th_prev, c, q_lo, q_hi, cos th, sin th, law, backward): the last two
# are 0.0 / 1.0 flags (law: PROJECTED; backward: the heading target is th_ez + pi); then the robot limits'
# entries (17-23) and the heading drift (24), subtracted from a.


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


def _terms(s, P, mode):
    """``(a, b, r, th_ez)`` at ``s``, ``r = T0 V`` signed: :func:`boundtrack.core.law.angular_terms`, bit for
    bit, with an int mode and the law and direction flags in ``P``."""
    x, y, th, x0, y0, x1, y1, x2, y2, th_prev = P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9]
    back = P[16] != 0.0
    dx = (x1 - x0) + s * (x0 - x)
    dy = (y1 - y0) + s * (y0 - y)
    h = math.hypot(dx, dy)
    if h >= _DELTA_EPS:
        tez = math.atan2(dy, dx)
    elif back:
        tez = th + _PI
    else:
        tez = th
    if P[15] == 0.0:
        r = -h if back else h
    else:
        r = dx * P[13] + dy * P[14]
    tgt = tez + _PI if back else tez
    if mode == PREDICT:
        px = x + r * P[13]
        py = y + r * P[14]
        ux = (x2 - x1) + s * (x1 - px)
        uy = (y2 - y1) + s * (y1 - py)
        tez1 = math.atan2(uy, ux) if _far(ux, uy) else tez
        a = _wrap_pi(tez1 - tez + _PI) - P[24]
        b = _wrap_pi(tgt - th + _PI)
    elif mode == PREVIOUS:
        a = _wrap_pi(tez - th_prev + _PI) - P[24]
        b = _wrap_pi((th_prev + _PI if back else th_prev) - th + _PI)
    else:
        a = 0.0 - P[24]
        b = _wrap_pi(tgt - th + _PI)
    return a, b, r, tez


def _v_interval(ex, ey, dx, dy, rmax, s_lo, s_hi):
    """The s in [s_lo, s_hi] with ``|d + s e| <= rmax`` (closed form): ``(nonempty, lo, hi)``."""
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


def _v_interval_lin(du, eu, r_lo, r_hi, s_lo, s_hi):
    """The s in [s_lo, s_hi] with ``r_lo <= du + s eu <= r_hi`` (the projected law, V affine in s):
    ``(nonempty, lo, hi)``."""
    if eu == 0.0:
        return r_lo <= du <= r_hi, s_lo, s_hi
    if eu > 0.0:
        lo = (r_lo - du) / eu
        hi = (r_hi - du) / eu
    else:
        lo = (r_hi - du) / eu
        hi = (r_lo - du) / eu
    lo = max(lo, s_lo)
    hi = min(hi, s_hi)
    return lo <= hi, lo, hi


def _window(r, P):
    """The W window ``[lo, hi]`` of ``a + q b = T0 W`` (rad) where ``T0 V = r``: the bound ``T0 w_max`` and the
    angular acceleration limit (fixed parts ``P[17], P[18]``) and, if on (``P[19]``), the wheel limit
    ``|T0 W| <= (2 / b) (T0 u - |r|)`` (``P[21] = 2 / b``, ``P[20] = T0 u``). Without the optional limits it is
    ``[-c, c]`` exactly."""
    lo, hi = P[17], P[18]
    if P[19] != 0.0:
        wb = P[21] * (P[20] - abs(r))
        if -wb > lo:
            lo = -wb
        if wb < hi:
            hi = wb
    return lo, hi


def _best_q(a, b, lo, hi, q_lo, q_hi):
    """Largest q in [q_lo, q_hi] with ``lo <= a + q b <= hi``: ``(exists, q)``.

    The slack absorbs the rounding of ``(edge - a) / b`` at a window edge found by root finding on the margin
    itself: a few ulps of ``|edge| + |a|`` over ``|b|``, so that ``a + q b`` is then outside the window by at
    most ``8 eps (|edge| + |a|)``, rounding level in W (a fixed slack in q would be ``slack |b| / T0`` in W:
    1e-8 rad/s at T0 = 1e-4 s). The command sent is projected into the limits in any case. With
    ``[lo, hi] = [-c, c]`` this is the paper's ``|a + q b| <= c`` up to that rounding.
    """
    if b == 0.0:
        return lo <= a <= hi, q_hi
    slack = _Q_ULPS * (max(abs(lo), abs(hi)) + abs(a)) / abs(b)
    if b > 0.0:
        lo = (lo - a) / b
        hi = (hi - a) / b
    else:
        lo, hi = (hi - a) / b, (lo - a) / b
    lo = max(lo, q_lo)
    hi = min(hi, q_hi)
    return lo <= hi + slack, (hi if hi >= q_lo else q_lo)


def _least_w_q(a, b, lo, hi, q_lo, q_hi):
    """The q in [q_lo, q_hi] that brings ``a + q b`` nearest to the middle of the window ``[lo, hi]`` (the
    fallback of infeasible samples; ``|a + q b|`` minimised for the paper's ``[-c, c]``, bit for bit)."""
    if b == 0.0:
        return q_hi
    m = 0.5 * (lo + hi)
    t = -a / b if m == 0.0 else (m - a) / b
    return min(max(t, q_lo), q_hi)


def _margin_ab(a, b, lo, hi, q_lo, q_hi):
    """``h - dist(m, {a + q b : q in [q_lo, q_hi]})`` with ``m, h`` the middle and half-width of ``[lo, hi]``:
    >= 0 where some q puts ``a + q b`` in the window, continuous in its inputs (``c - min_q |a + q b|`` for
    ``[-c, c]``, bit for bit)."""
    m = 0.5 * (lo + hi)
    h = 0.5 * (hi - lo)
    e0 = a + q_lo * b
    e1 = a + q_hi * b
    if e0 <= e1:
        el, eh = e0, e1
    else:
        el, eh = e1, e0
    dist = el - m if el > m else (m - eh if eh < m else 0.0)
    return h - dist


def _mhi_ab(a, b, lo, hi, q_hi):
    """The kw_min margin ``h - |a + q_hi b - m|``: >= 0 where kw = kw_min keeps ``a + q b`` in the window."""
    return 0.5 * (hi - lo) - abs(a + q_hi * b - 0.5 * (lo + hi))


def _cost_ab(s, a, b, lo, hi, q_lo, q_hi):
    """``g(s) = (1-s)^2 + (1-q*(s))^2``, inf where the W limits cannot hold."""
    ok, q = _best_q(a, b, lo, hi, q_lo, q_hi)
    return (1.0 - s) ** 2 + (1.0 - q) ** 2 if ok else math.inf


def _feval(which, s, P, mode):
    """The margin (``_F_MARGIN``), the kw_min margin (``_F_MHI``) or g (``_F_COST``) at s."""
    a, b, r, _ = _terms(s, P, mode)
    lo, hi = _window(r, P)
    q_lo, q_hi = P[11], P[12]
    if which == _F_COST:
        return _cost_ab(s, a, b, lo, hi, q_lo, q_hi)
    if which == _F_MARGIN:
        return _margin_ab(a, b, lo, hi, q_lo, q_hi)
    return _mhi_ab(a, b, lo, hi, q_hi)


def _values_at(s, P, mode):
    """``(a, b, margin, margin_hi, g)`` at s, from one evaluation of the law."""
    a, b, r, _ = _terms(s, P, mode)
    lo, hi = _window(r, P)
    q_lo, q_hi = P[11], P[12]
    return (a, b, _margin_ab(a, b, lo, hi, q_lo, q_hi), _mhi_ab(a, b, lo, hi, q_hi),
            _cost_ab(s, a, b, lo, hi, q_lo, q_hi))


# ---------------------------------------------------------------------------------------------------------
# One-dimensional tools


def _root(which, P, mode, s_in, f_in, s_out, f_out):
    """``(x_in, x_out)`` within 1e-14 of the sign change of ``_feval(which)``, ``f(x_in) >= 0 > f(x_out)``.

    Illinois (regula falsi that halves the stale end's value), bisection when a step leaves the bracket.
    ``f_in >= 0 > f_out`` are the known values at the ends.
    """
    side = 0
    for _ in range(100):
        w = s_out - s_in
        if abs(w) <= _ROOT_TOL:
            break
        t = s_in - f_in * w / (f_out - f_in) if f_out != f_in else s_in + 0.5 * w
        if not 0.0 < (t - s_in) / w < 1.0:
            t = s_in + 0.5 * w
        ft = _feval(which, t, P, mode)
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
    return s_in, s_out


def _jump(angle_b, P, mode, s_l, v_l, s_r):
    """``(lo, hi)`` within 1e-14 of the wrap jump of a (or b if ``angle_b``) in ``[s_l, s_r]``, by bisection.

    The angle is near +-pi on both sides of the jump (cells are refined until it moves little): a side is
    told by the angle's sign, ``v_l`` being the value at ``s_l``.
    """
    left_pos = v_l >= 0.0
    for _ in range(200):
        if s_r - s_l <= _ROOT_TOL:
            break
        mid = 0.5 * (s_l + s_r)
        if mid <= s_l or mid >= s_r:
            break
        a, b, _, _ = _terms(mid, P, mode)
        v = b if angle_b else a
        if (v >= 0.0) == left_pos:
            s_l = mid
        else:
            s_r = mid
    return s_l, s_r


def _polish(which, sign, P, mode, x0, f0, x1, f1, x2, f2, xtol, stop):
    """Minimise ``sign * _feval(which)`` from a bracket ``x0 < x1 < x2`` with ``f1 <= f0, f2`` (values known).

    Brent's method: parabolic interpolation through the three best points when its step falls inside the
    bracket and is less than half the step before last, a golden-section step into the larger part otherwise,
    never a step shorter than ``tol = xtol / 4``; it stops when the bracket around the best point is ~``xtol``
    wide (or ``f <= stop``). The first parabola is the one through the given bracket. Returns the best ``(x, f)``.
    """
    a, b = x0, x2
    x, fx = x1, f1
    if f0 <= f2:
        w, fw, v, fv = x0, f0, x2, f2
    else:
        w, fw, v, fv = x2, f2, x0, f0
    step = b - a  # the step before last
    last = b - a
    for _ in range(100):
        if fx <= stop:
            break
        xm = 0.5 * (a + b)
        tol = 0.25 * xtol + 4.440892098500626e-16 * abs(x)
        if abs(x - xm) <= 2.0 * tol - 0.5 * (b - a):
            break
        golden = True
        if abs(step) > tol and math.isfinite(fw) and math.isfinite(fv):
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            pp = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                pp = -pp
            q = abs(q)
            if q > 0.0 and abs(pp) < abs(0.5 * q * step) and pp > q * (a - x) and pp < q * (b - x):
                step = last
                last = pp / q
                u = x + last
                if u - a < 2.0 * tol or b - u < 2.0 * tol:
                    last = tol if xm >= x else -tol
                golden = False
        if golden:
            step = (a - x) if x >= xm else (b - x)
            last = _GOLD * step
        u = x + (last if abs(last) >= tol else (tol if last > 0.0 else -tol))
        fu = sign * _feval(which, u, P, mode)
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    return x, fx


def _ptol(P):
    """The polish's bracket width: ``_POLISH_TOL``, or ``_KINK_TOL`` with the wheel limit (kinks of g)."""
    return _POLISH_TOL if P[19] == 0.0 else _KINK_TOL


def _end_min(P, mode, xe, ge, xn, gn):
    """Least g on the piece between its end ``xe`` and the neighbour ``xn`` (``ge <= gn``, both finite).

    Probes the slope at the end, a fraction ``_END_STEP`` of the way in; if g falls into the piece, polishes
    from the bracket (end, probe, neighbour). Returns ``(x, g)``.
    """
    t = xe + _END_STEP * (xn - xe)
    if t == xe or t == xn:
        return xe, ge
    gt = _feval(_F_COST, t, P, mode)
    if not gt < ge:
        return xe, ge
    if xe < xn:
        return _polish(_F_COST, 1.0, P, mode, xe, ge, t, gt, xn, gn, _ptol(P), -math.inf)
    return _polish(_F_COST, 1.0, P, mode, xn, gn, t, gt, xe, ge, _ptol(P), -math.inf)


def _window_min(P, mode, wl, sm, wr):
    """Least g over a window ``[wl, wr]`` found inside a cell, ``sm`` a feasible point inside. Returns (x, g)."""
    gl = _feval(_F_COST, wl, P, mode)
    gm = _feval(_F_COST, sm, P, mode)
    gr = _feval(_F_COST, wr, P, mode)
    bx, bg = wr, gr
    if gl < bg:
        bx, bg = wl, gl
    if gm < bg:
        bx, bg = sm, gm
    if not math.isfinite(bg):
        return bx, bg
    if wl < sm < wr and gm <= gl and gm <= gr:
        xm, fm = _polish(_F_COST, 1.0, P, mode, wl, gl, sm, gm, wr, gr, _ptol(P), -math.inf)
    elif gr <= gl and math.isfinite(gm) and sm < wr:
        xm, fm = _end_min(P, mode, wr, gr, sm, gm)
    elif math.isfinite(gm) and wl < sm:
        xm, fm = _end_min(P, mode, wl, gl, sm, gm)
    else:
        return bx, bg
    if fm < bg:
        return xm, fm
    return bx, bg


def _hidden(which, P, mode, s, val, k):
    """A piece where ``_feval(which) >= 0`` hidden inside ``[s[k-1], s[k+1]]`` around the infeasible sampled
    local maximum ``val[k]``: ``(found, left edge, peak, right edge)``."""
    lo_s = s[k - 1]
    hi_s = s[k + 1]
    sm, fm = _polish(which, -1.0, P, mode, lo_s, -val[k - 1], s[k], -val[k], hi_s, -val[k + 1], 1e-13, 0.0)
    fm = -fm
    if not fm >= 0.0:
        return False, lo_s, sm, hi_s
    left = lo_s
    if val[k - 1] < 0.0:
        left = _root(which, P, mode, sm, fm, lo_s, val[k - 1])[0]
    right = hi_s
    if val[k + 1] < 0.0:
        right = _root(which, P, mode, sm, fm, hi_s, val[k + 1])[0]
    return True, left, sm, right


# ---------------------------------------------------------------------------------------------------------
# The 1-D search


def _samples(P, mode, s_lo, s_hi):
    """``(s, a, b, r)`` on [s_lo, s_hi], refined where a + q b moves more than tol (mod 2pi) between
    neighbours relative to the window's edges: ``tol = c/2`` for the paper's bounds, the window's half-width
    (at least c/8) with the angular acceleration limit; the wheel limit adds the edges' movement
    ``(2/b) |d|r||``."""
    n = _GRID
    s = np.empty(n)
    a = np.empty(n)
    b = np.empty(n)
    r = np.empty(n)
    width = s_hi - s_lo
    for i in range(n):
        s[i] = s_lo + width * (i / (_GRID - 1.0))
        ai, bi, ri, _ = _terms(s[i], P, mode)
        a[i] = ai
        b[i] = bi
        r[i] = ri
    tol = 0.5 * max(min(P[10], 0.5 * (P[18] - P[17])), 0.125 * P[10])
    wheel = P[19] != 0.0
    kk = P[21]
    q_lo, q_hi = P[11], P[12]
    flag = np.zeros(n - 1, dtype=np.bool_)
    for _ in range(_REFINE_ROUNDS):
        n = s.shape[0]
        if flag.shape[0] < n - 1:
            flag = np.zeros(n - 1, dtype=np.bool_)
        count = 0
        for i in range(n - 1):
            # Movement modulo 2pi (a, b lie in [-pi, pi), so one turn at most is removed): a wrap jump of a or b
            # is a breakpoint that the sweep locates, not motion.
            da = a[i + 1] - a[i]
            if da > _PI:
                da -= _TWO_PI
            elif da < -_PI:
                da += _TWO_PI
            db = b[i + 1] - b[i]
            if db > _PI:
                db -= _TWO_PI
            elif db < -_PI:
                db += _TWO_PI
            mv = max(abs(da + q_lo * db), abs(da + q_hi * db))
            if wheel:
                mv += kk * abs(abs(r[i + 1]) - abs(r[i]))
            f = mv > tol and s[i + 1] - s[i] > _MIN_CELL
            flag[i] = f
            if f:
                count += 1
        if count == 0:
            break
        m = n + count
        s2 = np.empty(m)
        a2 = np.empty(m)
        b2 = np.empty(m)
        r2 = np.empty(m)
        j = 0
        for i in range(n):
            s2[j] = s[i]
            a2[j] = a[i]
            b2[j] = b[i]
            r2[j] = r[i]
            j += 1
            if i < n - 1 and flag[i]:
                mid = 0.5 * (s[i] + s[i + 1])
                am, bm, rm, _ = _terms(mid, P, mode)
                s2[j] = mid
                a2[j] = am
                b2[j] = bm
                r2[j] = rm
                j += 1
        s, a, b, r = s2, a2, b2, r2
    return s, a, b, r


def _cell_points(i, P, mode, s, a, b, margin, mhi, xs, gs, bk, scratch):
    """Breakpoints inside cell ``[s[i], s[i+1]]``, right to left, into ``xs, gs, bk``; returns their count.

    Each breakpoint gives its two sides (``bk`` True on the second: the pieces do not connect across it):
    wrap jumps of a and b first (bisection), then, in each continuous part, the window edge and the kink
    (Illinois). g is +inf on the infeasible side of a window edge. ``scratch``: 12 floats of work space.
    """
    j_lo, j_hi = scratch[0:2], scratch[2:4]
    pr, pl, gr_, gl_ = scratch[4:6], scratch[6:8], scratch[8:10], scratch[10:12]
    # Wrap jumps, as up to two (lo, hi) pairs sorted right to left.
    nj = 0
    if abs(a[i + 1] - a[i]) > _PI:
        j_lo[nj], j_hi[nj] = _jump(False, P, mode, s[i], a[i], s[i + 1])
        nj += 1
    if abs(b[i + 1] - b[i]) > _PI:
        j_lo[nj], j_hi[nj] = _jump(True, P, mode, s[i], b[i], s[i + 1])
        nj += 1
    if nj == 2 and j_hi[1] > j_hi[0]:
        j_lo[0], j_lo[1] = j_lo[1], j_lo[0]
        j_hi[0], j_hi[1] = j_hi[1], j_hi[0]
    k = 0
    # Continuous parts [u, v], right to left: v starts at s[i+1] and each jump ends one part.
    v = s[i + 1]
    mv, hv = margin[i + 1], mhi[i + 1]
    for part in range(nj + 1):
        if part < nj:
            u = j_hi[part]
            _, _, mu, hu, _ = _values_at(u, P, mode)
        else:
            u = s[i]
            mu, hu = margin[i], mhi[i]
        if not u < v:  # two jumps at the same place: nothing between them
            mu, hu = mv, hv
        # Window edge and kink of this part, each as (right side, left side, g right, g left).
        n_pairs = 0
        if (mu >= 0.0) != (mv >= 0.0):
            if mv >= 0.0:
                x_in, x_out = _root(_F_MARGIN, P, mode, v, mv, u, mu)
                pr[n_pairs], pl[n_pairs] = x_in, x_out
                gr_[n_pairs], gl_[n_pairs] = _feval(_F_COST, x_in, P, mode), math.inf
            else:
                x_in, x_out = _root(_F_MARGIN, P, mode, u, mu, v, mv)
                pr[n_pairs], pl[n_pairs] = x_out, x_in
                gr_[n_pairs], gl_[n_pairs] = math.inf, _feval(_F_COST, x_in, P, mode)
            n_pairs += 1
        if (hu >= 0.0) != (hv >= 0.0):
            if hv >= 0.0:
                x_in, x_out = _root(_F_MHI, P, mode, v, hv, u, hu)
                pr[n_pairs], pl[n_pairs] = x_in, x_out
            else:
                x_in, x_out = _root(_F_MHI, P, mode, u, hu, v, hv)
                pr[n_pairs], pl[n_pairs] = x_out, x_in
            gr_[n_pairs] = _feval(_F_COST, pr[n_pairs], P, mode)
            gl_[n_pairs] = _feval(_F_COST, pl[n_pairs], P, mode)
            n_pairs += 1
        first = 0
        if n_pairs == 2 and pr[1] > pr[0]:
            first = 1
        for t in range(n_pairs):
            w = first if t == 0 else 1 - first
            xs[k], gs[k], bk[k] = pr[w], gr_[w], False
            xs[k + 1], gs[k + 1], bk[k + 1] = pl[w], gl_[w], True
            k += 2
        if part < nj:
            # The jump's two sides: the right one closes this part, the left one opens the next.
            xs[k], gs[k], bk[k] = u, _feval(_F_COST, u, P, mode), False
            lo = j_lo[part]
            ml = _values_at(lo, P, mode)
            xs[k + 1], gs[k + 1], bk[k + 1] = lo, ml[4], True
            k += 2
            v = lo
            mv, hv = ml[2], ml[3]
    return k


def _decide(j, m, ps, pg, brk, P, mode, fq, best_s, best_g):
    """Polish point ``j`` of the swept list if it is a local minimum of its piece; returns the best (s, g).

    ``ps, pg`` run right to left; ``brk[j]`` says the piece breaks between points j-1 and j; the list has
    ``m`` points (j + 1 < m: the left neighbour is known; else j is the left end of what was swept).
    """
    gj = pg[j]
    if not math.isfinite(gj):
        return best_s, best_g
    has_r = j > 0 and not brk[j] and math.isfinite(pg[j - 1])
    has_l = j + 1 < m and not brk[j + 1] and math.isfinite(pg[j + 1])
    if has_r and has_l:
        if not (gj <= pg[j - 1] and gj <= pg[j + 1]):
            return best_s, best_g
        if (1.0 - ps[j - 1]) ** 2 + fq >= best_g or not ps[j + 1] < ps[j] < ps[j - 1]:
            return best_s, best_g
        xm, gm = _polish(_F_COST, 1.0, P, mode, ps[j + 1], pg[j + 1], ps[j], gj, ps[j - 1], pg[j - 1],
                         _ptol(P), -math.inf)
    elif has_r:
        if not gj <= pg[j - 1] or (1.0 - ps[j - 1]) ** 2 + fq >= best_g:
            return best_s, best_g
        xm, gm = _end_min(P, mode, ps[j], gj, ps[j - 1], pg[j - 1])
    elif has_l:
        if not gj <= pg[j + 1] or (1.0 - ps[j]) ** 2 + fq >= best_g:
            return best_s, best_g
        xm, gm = _end_min(P, mode, ps[j], gj, ps[j + 1], pg[j + 1])
    else:
        return best_s, best_g
    if gm < best_g:
        return xm, gm
    return best_s, best_g


def _search(P, mode, s_lo, s_hi):
    """Global minimum of g(s) over the W-feasible part of [s_lo, s_hi]: ``(found, s, q)`` (see module doc)."""
    s, a, b, r = _samples(P, mode, s_lo, s_hi)
    n = s.shape[0]
    c, q_lo, q_hi = P[10], P[11], P[12]
    margin = np.empty(n)
    mhi = np.empty(n)
    g = np.empty(n)
    best_s = s[n - 1]
    best_g = math.inf
    for i in range(n):
        ai, bi = a[i], b[i]
        lo, hi = _window(r[i], P)
        margin[i] = _margin_ab(ai, bi, lo, hi, q_lo, q_hi)
        mhi[i] = _mhi_ab(ai, bi, lo, hi, q_hi)
        g[i] = _cost_ab(s[i], ai, bi, lo, hi, q_lo, q_hi)
        if g[i] < best_g:
            best_s, best_g = s[i], g[i]
    fq = (1.0 - q_hi) ** 2
    # Cells that hold a breakpoint: a wrap jump, a window edge or a kink.
    event = np.zeros(n, dtype=np.bool_)
    n_events = 0
    for i in range(n - 1):
        if (abs(a[i + 1] - a[i]) > _PI or abs(b[i + 1] - b[i]) > _PI
                or (margin[i] >= 0.0) != (margin[i + 1] >= 0.0) or (mhi[i] >= 0.0) != (mhi[i + 1] >= 0.0)):
            event[i] = True
            n_events += 1
    # The swept points, right to left: samples and the two sides of every breakpoint located (<= 16 a cell).
    cap = n + 16 * n_events + 1
    ps = np.empty(cap)
    pg = np.empty(cap)
    brk = np.zeros(cap, dtype=np.bool_)
    xs = np.empty(16)
    gs = np.empty(16)
    bk = np.zeros(16, dtype=np.bool_)
    scratch = np.empty(12)
    ps[0], pg[0] = s[n - 1], g[n - 1]
    m = 1
    for i in range(n - 2, -1, -1):
        # Nothing left of s[i+1] can cost less than this: the rest of the sweep is pruned.
        if (1.0 - s[i + 1]) ** 2 + fq >= best_g:
            break
        k = _cell_points(i, P, mode, s, a, b, margin, mhi, xs, gs, bk, scratch) if event[i] else 0
        for t in range(k + 1):
            if t < k:
                ps[m], pg[m], brk[m] = xs[t], gs[t], bk[t]
            else:
                ps[m], pg[m], brk[m] = s[i], g[i], False
            if pg[m] < best_g:
                best_s, best_g = ps[m], pg[m]
            m += 1
            # Point m-2 now has both neighbours: polish it if it is a local minimum of its piece (this cheap
            # test first, since most swept points are not, and a call with arrays costs ~0.1 us).
            j = m - 2
            gj = pg[j]
            if gj < math.inf:
                r_ok = j > 0 and not brk[j] and pg[j - 1] < math.inf
                l_ok = not brk[j + 1] and pg[j + 1] < math.inf
                if (r_ok or l_ok) and (not r_ok or gj <= pg[j - 1]) and (not l_ok or gj <= pg[j + 1]):
                    best_s, best_g = _decide(j, m, ps, pg, brk, P, mode, fq, best_s, best_g)
        if i >= 1 and (1.0 - s[i + 1]) ** 2 + fq < best_g:
            # Windows hidden in [s[i-1], s[i+1]], around an infeasible sampled maximum of a margin.
            for which in range(2):
                val = margin if which == 0 else mhi
                vk = val[i]
                if vk < 0.0 and vk >= -c and vk >= val[i - 1] and vk >= val[i + 1]:
                    found, wl, sm, wr = _hidden(_F_MARGIN if which == 0 else _F_MHI, P, mode, s, val, i)
                    if found:
                        if which == 0:
                            xm, gm = _window_min(P, mode, wl, sm, wr)
                        else:  # kw_min feasible on [wl, wr]: g = (1-s)^2 + const falls in s, least at wr
                            xm, gm = wr, _feval(_F_COST, wr, P, mode)
                        if gm < best_g:
                            best_s, best_g = xm, gm
    best_s, best_g = _decide(m - 1, m, ps, pg, brk, P, mode, fq, best_s, best_g)
    if not math.isfinite(best_g):
        return False, 0.0, 0.0
    a_b, b_b, r_b, _ = _terms(best_s, P, mode)
    lo, hi = _window(r_b, P)
    ok, q = _best_q(a_b, b_b, lo, hi, q_lo, q_hi)
    return ok, best_s, q


def _v_inner(ex, ey, dx, dy, rho):
    """The open s-interval (unclamped) where ``|d + s e| < rho``, ``rho > 0``: ``(nonempty, lo, hi)``."""
    a2 = ex * ex + ey * ey
    b1 = dx * ex + dy * ey
    c0 = dx * dx + dy * dy - rho * rho
    if a2 <= 1e-300:
        return c0 < 0.0, -math.inf, math.inf
    disc = b1 * b1 - a2 * c0
    if disc <= 0.0:
        return False, 0.0, 0.0
    qq = -(b1 + math.copysign(math.sqrt(disc), b1))
    if qq == 0.0:
        return False, 0.0, 0.0
    r1 = qq / a2
    r2 = c0 / qq
    return True, min(r1, r2), max(r1, r2)


def _v_status(src):
    """The status of a V-side limit by its source code (0 the bound, 1 the acceleration, 2 the wheels)."""
    return _S_V_BOUND if src == 0 else (_S_ACCEL_V if src == 1 else _S_WHEEL)


def _w_active(a, b, q, r, P):
    """The status naming the W-side limit active at ``(s, q)`` (``T0 V = r``): the source of the window's edge
    nearer to ``a + q b`` (``w_bound``, ``accel_w`` or ``wheel``; ties to the paper's bound, then the
    acceleration)."""
    lo, hi, slo, shi = P[17], P[18], P[22], P[23]
    if P[19] != 0.0:
        wb = P[21] * (P[20] - abs(r))
        if -wb > lo:
            lo, slo = -wb, 2.0
        if wb < hi:
            hi, shi = wb, 2.0
    e = a + q * b
    src = shi if abs(e - hi) <= abs(e - lo) else slo
    return _S_W_BOUND if src == 0.0 else (_S_ACCEL_W if src == 1.0 else _S_WHEEL)


def project(v, w, vl, vh, wl, wh, u, half, sv, sw, v_prev, w_prev):
    """The point of the feasible polygon ``{vl <= V <= vh, wl <= W <= wh, |V| + half |W| <= u}`` nearest to
    ``(v, w)`` in the metric ``(dV / sv)^2 + (dW / sw)^2``; ``u = inf``: no wheel limit (then it is the
    per-axis clip, the paper's saturation). The polygon holds the previous command ``(v_prev, w_prev)``; if
    rounding leaves none of it, that command is returned, clipped into the box."""
    vc = min(max(v, vl), vh)
    wc = min(max(w, wl), wh)
    if not u < math.inf or abs(vc) + half * abs(wc) <= u:
        return vc, wc  # the box's projection is inside the wheel diamond: it is the polygon's
    # Otherwise the wheel limit is active: the nearest point lies on one face s1 V + s2 half W = u of the
    # diamond (in its quadrant s1 V >= 0, s2 W >= 0), within the box. W = s2 (u - s1 V) / half on that face.
    iv = 1.0 / (sv * sv)
    iw = 1.0 / (sw * sw)
    best = math.inf
    bv = min(max(v_prev, vl), vh)
    bw = min(max(w_prev, wl), wh)
    for f in range(4):
        s1 = 1.0 if f < 2 else -1.0
        s2 = 1.0 if f % 2 == 0 else -1.0
        if s1 > 0.0:
            t0, t1 = max(vl, 0.0), min(vh, u)
        else:
            t0, t1 = max(vl, -u), min(vh, 0.0)
        va = s1 * (u - s2 * half * wl)
        vb = s1 * (u - s2 * half * wh)
        t0 = max(t0, min(va, vb))
        t1 = min(t1, max(va, vb))
        if not t0 <= t1:
            continue
        k = -s1 * s2 / half
        w0 = s2 * u / half
        vs = (v * iv + k * (w - w0) * iw) / (iv + k * k * iw)
        vs = min(max(vs, t0), t1)
        ws = min(max(s2 * (u - s1 * vs) / half, wl), wh)
        dd = (vs - v) * (vs - v) * iv + (ws - w) * (ws - w) * iw
        if dd < best:
            best, bv, bw = dd, vs, ws
    return bv, bw


def _limit_windows(sample_time, v_max, w_max, reverse, v_prev, w_prev, a_max, alpha_max, wheel_u):
    """The V window ``[vl, vh]`` (m/s) and the fixed part of the W window ``[wl, wh]`` (rad/s) that every limit
    allows: the bounds (V >= 0 unless ``reverse``), the accelerations around the previous command ``(v_prev,
    w_prev)`` and, for V, the wheel speed ``|V| <= wheel_u`` (W's wheel part moves with |V|: :func:`wheel_w`).
    Each end comes with the code of the limit that sets it (0 the bound, 1 the acceleration, 2 the wheels; an
    exact tie keeps the lower code; W's as floats). Off limits are ``inf``.
    Returns ``(vl, vh, svl, svh, wl, wh, swl, swh)``."""
    vl, vh, svl, svh = (-v_max if reverse else 0.0), v_max, 0, 0
    wl, wh, swl, swh = -w_max, w_max, 0.0, 0.0
    if a_max < math.inf:
        t = v_prev - a_max * sample_time
        if t > vl:
            vl, svl = t, 1
        t = v_prev + a_max * sample_time
        if t < vh:
            vh, svh = t, 1
    if alpha_max < math.inf:
        t = w_prev - alpha_max * sample_time
        if t > wl:
            wl, swl = t, 1.0
        t = w_prev + alpha_max * sample_time
        if t < wh:
            wh, swh = t, 1.0
    if wheel_u < math.inf:
        if -wheel_u > vl:
            vl, svl = -wheel_u, 2
        if wheel_u < vh:
            vh, svh = wheel_u, 2
    return vl, vh, svl, svh, wl, wh, swl, swh


def _solve(x, y, th, x0, y0, x1, y1, x2, y2, th_prev, backward, v_prev, w_prev, heading_drift, cfg):
    """The kernel: one sample of the problem whose settings are the record ``cfg`` (:data:`SETTINGS`).

    The robot's pose and the reference window ``pd(n), pd(n+1), pd(n+2)`` (m, rad) as plain floats;
    ``th_prev``: th_ez of the previous sample (rad), NaN at the first one (the ``previous`` look-ahead then
    takes th_ez_prev := th_ez, the pure P law); ``backward``: this sample drives backwards; ``(v_prev,
    w_prev)``: the command sent at n - 1 (m/s, rad/s, inside the limits); ``heading_drift`` (rad per sample,
    0: the paper's model) is subtracted from ``a``.
    Returns ``(kv, kw, v, w, v_cmd, w_cmd, status code, th_ez)``. Inputs are trusted."""
    sample_time, v_max, w_max = float(cfg["sample_time"]), float(cfg["v_max"]), float(cfg["w_max"])
    kv_min, kw_min, kv_max, kw_max = (float(cfg["kv_min"]), float(cfg["kw_min"]), float(cfg["kv_max"]),
                                      float(cfg["kw_max"]))
    mode, law = int(cfg["heading_lookahead"]), int(cfg["speed_law"])
    reverse, keep_curvature = int(cfg["direction"]) == REVERSE, bool(cfg["keep_curvature"])
    a_max, alpha_max = float(cfg["a_max"]), float(cfg["alpha_max"])
    wheel_u, track = float(cfg["wheel_speed_max"]), float(cfg["track_width"])
    if th_prev != th_prev:  # the first sample
        th_prev = 0.0
        if mode == PREVIOUS:
            mode = SAME
    s_lo, s_hi = 1.0 - kv_max, 1.0 - kv_min
    q_lo, q_hi = 1.0 - kw_max, 1.0 - kw_min
    ex, ey = x0 - x, y0 - y
    dx, dy = x1 - x0, y1 - y0
    c = sample_time * w_max
    cth, sth = math.cos(th), math.sin(th)
    wheel = wheel_u < math.inf
    limited = wheel or a_max < math.inf or alpha_max < math.inf
    vl, vh, svl, svh, wl, wh, swl, swh = _limit_windows(sample_time, v_max, w_max, reverse, v_prev, w_prev, a_max,
                                                        alpha_max, wheel_u)
    half = 0.5 * track
    P = (x, y, th, x0, y0, x1, y1, x2, y2, th_prev, c, q_lo, q_hi, cth, sth, float(law), 1.0 if backward else 0.0,
         sample_time * wl, sample_time * wh, 1.0 if wheel else 0.0, sample_time * wheel_u if wheel else 0.0,
         2.0 / track if wheel else 0.0, swl, swh, heading_drift)
    # The V-feasible s: r = T0 V in [r_lo, r_hi]. Paper law: |Delta| in [rho_lo, rho_hi], an interval from the
    # outer circle minus, when rho_lo > 0 (a deceleration limit), the open interval of the inner one: up to two
    # intervals, [a_r, b_r] (right) and [a_l, b_l] (left). Projected law (Eq. 7): r = du + s eu, one interval.
    # src_*: the limit that sets an interval's right end (if it is not the box's end s_hi).
    r_lo = sample_time * vl
    r_hi = sample_time * vh
    du = dx * cth + dy * sth
    eu = ex * cth + ey * sth
    ok_l, a_l, b_l, src_l = False, 0.0, 0.0, 0
    rho_lo, rho_hi = 0.0, 0.0
    if law == PAPER:
        if backward:
            rho_hi, src_r, rho_lo, src_in = -r_lo, svl, -r_hi, svh
        else:
            rho_hi, src_r, rho_lo, src_in = r_hi, svh, r_lo, svl
        if rho_hi < 0.0:
            ok, a_r, b_r = False, s_lo, s_hi
        else:
            ok, a_r, b_r = _v_interval(ex, ey, dx, dy, rho_hi, s_lo, s_hi)
        if ok and rho_lo > 0.0:
            okin, c_in, d_in = _v_inner(ex, ey, dx, dy, rho_lo)
            if okin:
                b_l = min(b_r, c_in)
                ok_l, a_l = a_r <= b_l, a_r
                src_l = src_in if c_in < b_r else src_r
                a_r = max(a_r, d_in)
                ok = a_r <= b_r
                if not ok and ok_l:  # only the left interval: it is the rightmost
                    ok, a_r, b_r, src_r, ok_l = True, a_l, b_l, src_l, False
    else:
        ok, a_r, b_r = _v_interval_lin(du, eu, r_lo, r_hi, s_lo, s_hi)
        src_r = svh if eu > 0.0 else svl
    if not ok:
        status = _S_INFEASIBLE_V
        if law == PAPER:
            # Reference too fast: take the s that needs the least speed. Too slow for the deceleration limit
            # (every |Delta| below rho_lo): the end of the box that needs the most.
            a2 = ex * ex + ey * ey
            s = s_hi if a2 <= 1e-300 else min(max(-(dx * ex + dy * ey) / a2, s_lo), s_hi)
            if rho_lo > 0.0 and rho_hi >= 0.0 and math.hypot(dx + s * ex, dy + s * ey) <= rho_hi:
                h_lo = math.hypot(dx + s_lo * ex, dy + s_lo * ey)
                h_hi = math.hypot(dx + s_hi * ex, dy + s_hi * ey)
                s = s_hi if h_hi >= h_lo else s_lo
        else:
            # du + s eu lies outside [r_lo, r_hi] over the whole box: take the end nearest to it.
            at_lo = du + s_lo * eu
            at_hi = du + s_hi * eu
            if max(at_lo, at_hi) < r_lo:  # below: behind the robot (forward: stop), too fast backwards, or
                s = s_hi if at_hi >= at_lo else s_lo  # a deceleration faster than a_max
                if not reverse and max(at_lo, at_hi) < 0.0:
                    status = _S_STOP
            else:  # above: too fast forwards
                s = s_hi if at_hi <= at_lo else s_lo
        a, b, r, tez = _terms(s, P, mode)
        w_lo, w_hi = _window(r, P)
        okq, q = _best_q(a, b, w_lo, w_hi, q_lo, q_hi)
        if not okq:
            q = _least_w_q(a, b, w_lo, w_hi, q_lo, q_hi)
    else:
        # Each V interval, right first: the closed form at its right end, else the 1-D search over it. g falls
        # in s, so the left interval is tried only if it could beat what the right one gave.
        s, q, a, b, r, tez, status = b_r, q_hi, 0.0, 0.0, 0.0, 0.0, _S_INFEASIBLE_W
        best_g = math.inf
        for k in range(2):
            if k == 0:
                i_lo, i_hi, i_src = a_r, b_r, src_r
            else:
                if not ok_l or (1.0 - b_l) ** 2 + (1.0 - q_hi) ** 2 >= best_g:
                    break
                i_lo, i_hi, i_src = a_l, b_l, src_l
            s_c = i_hi
            a_c, b_c, r_c, tez_c = _terms(s_c, P, mode)
            w_lo, w_hi = _window(r_c, P)
            okq, q_c = _best_q(a_c, b_c, w_lo, w_hi, q_lo, q_hi)
            if okq and q_c == q_hi:
                st_c = _S_INTERIOR if s_c == s_hi else _v_status(i_src)
            else:
                found, s_f, q_f = _search(P, mode, i_lo, i_hi)
                if not found:
                    continue
                s_c, q_c = s_f, q_f
                a_c, b_c, r_c, tez_c = _terms(s_c, P, mode)
                st_c = _w_active(a_c, b_c, q_c, r_c, P)
            g_c = (1.0 - s_c) ** 2 + (1.0 - q_c) ** 2
            if g_c < best_g:
                best_g = g_c
                s, q, a, b, r, tez, status = s_c, q_c, a_c, b_c, r_c, tez_c, st_c
        if status == _S_INFEASIBLE_W:
            # No gains satisfy every W-side limit: the smallest V-feasible kv (of the right interval) and the
            # kw that brings W nearest to its window; the command is then projected into every limit.
            s = b_r
            a, b, r, tez = _terms(s, P, mode)
            w_lo, w_hi = _window(r, P)
            q = _least_w_q(a, b, w_lo, w_hi, q_lo, q_hi)
    v_cmd = r / sample_time
    w_cmd = (a + q * b) / sample_time
    if not limited:
        v = min(max(v_cmd, -v_max if reverse else 0.0), v_max)
        w = min(max(w_cmd, -w_max), w_max)
        if keep_curvature and w != w_cmd and w_cmd != 0.0:
            v *= w / w_cmd  # same factor on V keeps the path's curvature
    else:
        v1, w1 = v_cmd, w_cmd
        if keep_curvature:
            w1 = min(max(w_cmd, wl), wh)
            if w1 != w_cmd and w_cmd != 0.0:
                v1 = min(max(v_cmd, vl), vh) * (w1 / w_cmd)
        # Every limit at once: the command nearest to the law's in the feasible polygon (docs/robot-limits-nlp.md).
        v, w = project(v1, w1, vl, vh, wl, wh, wheel_u, half, v_max, w_max, v_prev, w_prev)
    # float(): the interpreted path would otherwise return numpy scalars taken from the sample arrays.
    return float(1.0 - s), float(1.0 - q), float(v), float(w), float(v_cmd), float(w_cmd), status, float(tez)


def _solve_one(x, y, th, x0, y0, x1, y1, x2, y2, th_prev, backward, v_prev, w_prev, heading_drift, cfg):
    """The compiled entry point: :func:`_solve` with the settings record given as a (1,) array (numba unboxes
    an array faster than a record scalar)."""
    return _solve(x, y, th, x0, y0, x1, y1, x2, y2, th_prev, backward, v_prev, w_prev, heading_drift, cfg[0])


def entry_point() -> Callable[..., tuple[Any, ...]]:
    """The Python function numba compiles as the kernel (``_solve_one``; numba's disk cache is keyed by it)."""
    return _solve_one


#: The helpers numba compiles into the entry point (registered with ``register_jitable``).
_JITABLE = (_ptol, _wrap_pi, _far, _terms, _window, _v_interval, _v_interval_lin, _v_inner, _v_status, _w_active,
            project, _best_q, _least_w_q, _margin_ab, _mhi_ab, _cost_ab, _feval, _values_at, _root, _jump, _polish,
            _end_min, _window_min, _hidden, _samples, _cell_points, _decide, _search, _limit_windows)


def _encode(name: str, value: Any) -> Any:
    """One setting's value (or one per record) as the record stores it."""
    table = _CODES.get(name)
    if table is not None:
        vals = [value] if isinstance(value, str) else list(np.ravel(np.asarray(value, dtype=object)))
        bad = next((v for v in vals if v not in table), None)
        if bad is not None:
            raise ValueError(f"{name}: expected one of {', '.join(table)}, got {bad!r}")
        return np.array([table[v] for v in vals], dtype=np.int64)
    if name in _OFF:
        return np.array([_OFF[name] if v is None else v for v in np.ravel(np.asarray(value, dtype=object))],
                        dtype=float)
    return value


def settings(n: int = 1, **values: Any) -> np.ndarray:
    """The settings records of ``n`` problems (:data:`SETTINGS`, shape (n,)), from the settings by name: each
    one value for all or one per record; a setting not given takes :data:`SETTING_DEFAULTS` (the paper's).

    Names and units are :class:`~boundtrack.core.law.GainProblem`'s (``sample_time`` s, ``v_max`` m/s, ``w_max``
    rad/s, gains, ``heading_lookahead``, ``speed_law``, ``direction``, the robot limits or None) and
    ``keep_curvature``. Values are not range-checked here (GainProblem and the batched fleet check them);
    ValueError names an unknown setting or code.
    """
    unknown = sorted(set(values) - set(SETTING_NAMES))
    if unknown:
        raise ValueError(f"{unknown[0]}: not a setting of the exact solver (settings: {', '.join(SETTING_NAMES)})")
    out = np.zeros(n, dtype=SETTINGS)
    for name in SETTING_NAMES:
        if name in values:
            value = values[name]
        elif name in SETTING_DEFAULTS:
            value = SETTING_DEFAULTS[name]
        else:
            raise ValueError(f"{name}: required")
        try:
            out[name] = _encode(name, value)
        except (ValueError, TypeError) as exc:
            if str(exc).startswith(f"{name}:"):
                raise
            raise ValueError(f"{name}: expected one value or {n}, got {np.shape(value)}") from None
    return out


def settings_of(problem: GainProblem, *, keep_curvature: bool = False) -> np.ndarray:
    """``problem``'s settings as the kernel's record, shape (1,)."""
    return settings(1, keep_curvature=keep_curvature,
                    **{name: getattr(problem, name) for name in SETTING_NAMES if name not in CONTROLLER_SETTINGS})


def _off(limit: float | None) -> float:
    return math.inf if limit is None else limit


def windows(problem: GainProblem) -> tuple[float, float, float, float]:
    """``(V_lo, V_hi, W_lo, W_hi)``: the V every limit of ``problem`` allows (m/s; the direction's range,
    ``v_prev -+ a_max T0``, ``[-u, u]``) and the W its bounds and angular acceleration allow (rad/s; the wheel
    limit's part moves with V: :func:`wheel_w`). The kernel's own windows."""
    p = problem
    vl, vh, _, _, wl, wh, _, _ = _limit_windows(p.sample_time, p.v_max, p.w_max, p.direction == "reverse",
                                                p.v_prev, p.w_prev, _off(p.a_max), _off(p.alpha_max),
                                                _off(p.wheel_speed_max))
    return vl, vh, wl, wh


def wheel_w(problem: GainProblem, v: float) -> float:
    """The largest ``|W|`` (rad/s) the wheel-speed limit allows at speed ``v`` (m/s): ``2 (u - |v|) / b``
    (negative when ``|v| > u``); ``inf`` without the limit."""
    u, b = problem.wheel_speed_max, problem.track_width
    return math.inf if u is None or b is None else 2.0 * (u - abs(v)) / b


#: A w_bound instance solved once when the kernel is built (compiles every branch's callees, checks it runs):
#: the per-sample arguments and the paper's settings.
_WARM_ARGS = (-2.8765195519860645, -2.9697451936338677, -1.457046829717547, -2.87548435217006,
              -2.9685958236213854, -2.878635856795259, -2.9801146124245523, -2.8817528689466183,
              -2.991642782797291, math.nan, False, 0.0, 0.0, 0.0)
_WARM_SETTINGS = settings(sample_time=0.1, v_max=0.5, w_max=0.45)
#: The same instance with every robot limit on (a Pioneer 3-DX's track width), from a previous command.
_WARM_LIMITED = (*_WARM_ARGS[:11], 0.2, 0.1, 0.01)
_WARM_LIMITED_SETTINGS = settings(sample_time=0.1, v_max=0.5, w_max=0.45, a_max=0.5, alpha_max=1.5,
                                  wheel_speed_max=0.6, track_width=0.381)


@functools.cache
def _register_helpers() -> None:
    """Let numba compile the helpers into the entry point (once per process; they stay plain functions)."""
    from numba.extending import register_jitable

    for fn in (*_JITABLE, _solve):  # _solve too: other numba code calls the kernel (:func:`jitable`)
        register_jitable(fn)


def jitable() -> Callable[..., tuple[Any, ...]]:
    """:func:`_solve` (the kernel's one source), registered with ``numba.extending.register_jitable``
    together with its helpers, for numba code that calls it per sample (:mod:`boundtrack.sim.batch`).

    Its arguments are the per-sample values and one :data:`SETTINGS` record; its results are those of
    :func:`sampler`'s function. ImportError without numba.
    """
    _register_helpers()
    return _solve


def _source_stamp() -> int:
    """A 60-bit hash of the sources the kernel is compiled from: this module and the status table whose codes
    it returns (numba's disk cache notices edits to this file only)."""
    h = hashlib.sha256()
    for path in (__file__, status_module.__file__):
        h.update(Path(str(path)).read_bytes())
    return int(h.hexdigest()[:15], 16)


_STAMP = _source_stamp()


def _stamp() -> int:
    """:data:`_STAMP` as compiled: a cached build that returns another one was built from other sources."""
    return _STAMP


@functools.cache
def _kernel() -> Callable[..., tuple[Any, ...]]:
    """The compiled entry point (built or loaded from numba's disk cache once per process), or
    :func:`_solve_one` itself (numba's ``.py_func``) if numba cannot compile it, with a one-time
    ``RuntimeWarning``."""
    try:
        # numba may warn on import, compilation or caching (the test suite turns warnings into errors).
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import numba

            _register_helpers()
            f8, b1 = numba.types.float64, numba.types.boolean
            sig = (f8,) * 10 + (b1, f8, f8, f8, numba.types.Array(numba.from_dtype(SETTINGS), 1, "C"))

            def build(fn: Any, signature: Any) -> Any:
                try:
                    return numba.njit(signature, cache=True, error_model="numpy")(fn)
                except RuntimeError as exc:  # no writable cache location: compile for this process only
                    if "cannot cache" not in str(exc):
                        raise
                    return numba.njit(signature, error_model="numpy")(fn)

            kernel, stamp = build(_solve_one, sig), build(_stamp, numba.types.int64())
            if not isinstance(kernel, numba.core.dispatcher.Dispatcher):  # NUMBA_DISABLE_JIT=1
                raise RuntimeError("numba's JIT is disabled (NUMBA_DISABLE_JIT)")
            if stamp() != _STAMP:  # stale: cached from another status table
                for dispatcher in (kernel, stamp):
                    cache = getattr(dispatcher, "_cache", None)
                    if cache is not None:
                        cache.flush()
                kernel = build(_solve_one, sig)
                build(_stamp, numba.types.int64())
            kernel(*_WARM_ARGS, _WARM_SETTINGS)
            kernel(*_WARM_LIMITED, _WARM_LIMITED_SETTINGS)
    except Exception as exc:  # ImportError, a numba typing or lowering error, no usable compiler
        warnings.warn(
            f"boundtrack: numba could not compile the exact gain solver ({type(exc).__name__}: {exc}); "
            "it runs interpreted (same answers, 20-100x slower). boundtrack.solvers.exact.compiled() is False.",
            RuntimeWarning, stacklevel=3)
        return _solve_one
    return kernel


def kernel() -> Callable[..., tuple[Any, ...]]:
    """The compiled entry point (built or loaded once per process; the interpreted one without numba):
    ``kernel(x, y, th, x0, y0, x1, y1, x2, y2, th_prev, backward, v_prev, w_prev, heading_drift, cfg)`` with
    ``th_prev`` NaN at the first sample and ``cfg`` a (1,) :data:`SETTINGS` array; returns what
    :func:`sampler`'s function returns."""
    return _kernel()


def compiled() -> bool:
    """True if :func:`solve` runs the numba-compiled kernel, False if it runs the interpreted ``.py_func``.

    Builds the kernel (compiles it, or loads it from numba's disk cache) if that has not happened yet.
    """
    return _kernel() is not _solve_one


def warmup() -> bool:
    """Build the kernel now (compile or load it, and solve one instance) rather than at the first solve.

    Cheap after the first call in a process. Returns :func:`compiled`.
    """
    return compiled()


def sampler(problem: GainProblem, *, keep_curvature: bool = False) -> Callable[..., tuple[Any, ...]]:
    """The kernel bound to ``problem``'s settings (its :data:`SETTINGS` record, built once), for a control loop
    that solves one sample at a time without building a problem per sample.

    Returns ``solve_sample(x, y, th, x0, y0, x1, y1, x2, y2, th_prev, backward, v_prev, w_prev, heading_drift)``
    (pose, the window ``pd(n), pd(n+1), pd(n+2)`` as plain floats, ``th_ez`` of the previous sample or None at
    n = 0, this sample's direction, the command sent at n - 1, the heading drift), which returns
    ``(kv, kw, v, w, v_cmd, w_cmd, status code, th_ez)``; the code indexes :data:`STATUSES`. Inputs are trusted
    (finite floats; the previous command inside the limits). :func:`solve` is this on the problem's own sample.
    """
    kernel = _kernel()
    cfg = settings_of(problem, keep_curvature=keep_curvature)
    nan = math.nan

    def solve_sample(x: float, y: float, th: float, x0: float, y0: float, x1: float, y1: float, x2: float,
                     y2: float, th_prev: float | None, backward: bool, v_prev: float,
                     w_prev: float, heading_drift: float = 0.0) -> tuple[Any, ...]:
        return kernel(x, y, th, x0, y0, x1, y1, x2, y2, nan if th_prev is None else th_prev, backward, v_prev,
                      w_prev, heading_drift, cfg)

    return solve_sample


def solve(problem: GainProblem, *, keep_curvature: bool = False) -> GainSolution:
    """The globally optimal gains of one sample (Section 3.2), and the commands they give.

    Parameters
    ----------
    problem : the sample's NLP (pose, reference window, T0, bounds, gain box, heading look-ahead).
    keep_curvature : on an ``infeasible_w`` sample, scale V by the factor W was saturated by.

    Returns
    -------
    GainSolution : ``v, w`` always inside ``[v_lo, v_max] x [-w_max, w_max]`` (``problem.v_range``: V >= 0
    forward) and the robot limits; ``v_cmd, w_cmd`` the law's output for the chosen gains before saturation; the
    status (:data:`STATUSES`); ``th_ez`` (rad) at the chosen kv.
    """
    p = problem
    (x0, y0), (x1, y1), (x2, y2) = p.ref
    kv, kw, v, w, v_cmd, w_cmd, code, tez = sampler(p, keep_curvature=keep_curvature)(
        *p.pose, x0, y0, x1, y1, x2, y2, p.th_ez_prev, p.backward, p.v_prev, p.w_prev, p.heading_drift)
    return GainSolution(kv, kw, v, w, v_cmd, w_cmd, STATUSES[code], tez, "exact")

"""``solve_gains``: one entry point, one result type, three methods (the NLP of Section 3.2).

* ``exact`` (default): :mod:`boundtrack.solvers.exact`, the global optimum by the problem's structure.
* ``slsqp``: scipy's SLSQP, nearest to fmincon's sqp/active-set, started at (kv_max, kw_max).
* ``trust-constr``: scipy's trust-constr, nearest to fmincon's interior-point.

The scipy methods are references for cross-checking; their result is classified and, like every method's,
its sent command is saturated into the bounds.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from boundtrack.core.law import GainProblem
from boundtrack.core.params import FEASIBILITY_RTOL
from boundtrack.solvers import exact
from boundtrack.solvers.result import GainSolution

METHODS: tuple[str, ...] = ("exact", "slsqp", "trust-constr")

_FEAS_TOL = 1e-7


def solve_gains(problem: GainProblem, method: str = "exact", *, keep_curvature: bool = False) -> GainSolution:
    """Choose ``(kv, kw)`` for one sample by ``method`` (``exact``, ``slsqp`` or ``trust-constr``).

    ``keep_curvature``: on an infeasible sample, scale V by the same factor as the saturated W.
    """
    if method == "exact":
        return exact.solve(problem, keep_curvature=keep_curvature)
    if method in ("slsqp", "trust-constr"):
        return _scipy(problem, method)
    raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")


def _scipy(p: GainProblem, method: str) -> GainSolution:
    from scipy.optimize import Bounds, NonlinearConstraint, minimize

    def vw(z: np.ndarray) -> np.ndarray:
        v, w = p.commands(float(z[0]), float(z[1]))
        return np.array([v, w])

    t0 = p.sample_time
    v_lo, v_hi = p.v_range
    # The robot limits (docs/robot-limits-nlp.md) as smooth constraints: V and W inside the solver's windows
    # (bounds, accelerations, |V| <= u), and the wheel diamond as its four faces V +- W b/2 in [-u, u].
    vl, vh, wl, wh = exact.windows(p)
    u = p.wheel_speed_max
    half = 0.5 * p.track_width if p.track_width is not None else 0.0
    x0 = np.array([p.kv_max, p.kw_max])
    bounds = Bounds([p.kv_min, p.kw_min], [p.kv_max, p.kw_max])
    fun = lambda z: float(z @ z)  # noqa: E731
    jac = lambda z: 2.0 * z  # noqa: E731

    def ineq(z: np.ndarray) -> np.ndarray:
        v, w = vw(z)
        g = [vh - v, v - vl, wh - w, w - wl]
        if u is not None:
            g += [u - v - half * w, u - v + half * w, u + v - half * w, u + v + half * w]
        return np.array(g)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if method == "slsqp":
            res = minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds,
                           constraints=[{"type": "ineq", "fun": ineq}], options={"ftol": 1e-12, "maxiter": 200})
        else:
            if u is None:
                nlc = NonlinearConstraint(vw, [vl, wl], [vh, wh])
            else:
                def vw4(z: np.ndarray) -> np.ndarray:
                    v, w = vw(z)
                    return np.array([v, w, v - half * w, v + half * w])
                nlc = NonlinearConstraint(vw4, [vl, wl, -u, -u], [vh, wh, u, u])
            res = minimize(fun, x0, jac=jac, method="trust-constr", bounds=bounds, constraints=[nlc],
                           options={"gtol": 1e-10, "xtol": 1e-12, "maxiter": 500})
    kv, kw = float(res.x[0]), float(res.x[1])
    v_cmd, w_cmd = p.commands(kv, kw)
    th_ez = p.heading(kv)
    tol_v, tol_w = p.v_max * _FEAS_TOL, p.w_max * _FEAS_TOL
    v_ok = vl - tol_v <= v_cmd <= vh + tol_v
    wb = exact.wheel_w(p, v_cmd)
    w_lo, w_hi = max(wl, -wb), min(wh, wb)
    w_ok = w_lo - tol_w <= w_cmd <= w_hi + tol_w
    tol = FEASIBILITY_RTOL  # the gains lie in [0, 1]: relative and absolute slack are one
    in_box = p.kv_min - tol <= kv <= p.kv_max + tol and p.kw_min - tol <= kw <= p.kw_max + tol
    if not v_ok:
        status = exact.STOP if (v_cmd < min(0.0, vl) and p.direction == "forward") else exact.INFEASIBLE_V
    elif not (w_ok and in_box):
        status = exact.INFEASIBLE_W
    elif math.isclose(kv, p.kv_min, abs_tol=1e-7) and math.isclose(kw, p.kw_min, abs_tol=1e-7):
        status = exact.INTERIOR
    elif math.isclose(kw, p.kw_min, abs_tol=1e-7):
        status = _active(v_cmd, [(v_hi, exact.V_BOUND), (v_lo, exact.V_BOUND)]
                         + ([(p.v_prev + p.a_max * t0, exact.ACCEL_V), (p.v_prev - p.a_max * t0, exact.ACCEL_V)]
                            if p.a_max is not None else [])
                         + ([(u, exact.WHEEL), (-u, exact.WHEEL)] if u is not None else []))
    else:
        status = _active(w_cmd, [(p.w_max, exact.W_BOUND), (-p.w_max, exact.W_BOUND)]
                         + ([(p.w_prev + p.alpha_max * t0, exact.ACCEL_W),
                             (p.w_prev - p.alpha_max * t0, exact.ACCEL_W)] if p.alpha_max is not None else [])
                         + ([(wb, exact.WHEEL), (-wb, exact.WHEEL)] if u is not None else []))
    if p.limited:
        v, w = exact.project(v_cmd, w_cmd, vl, vh, wl, wh, math.inf if u is None else u, half, p.v_max,
                              p.w_max, p.v_prev, p.w_prev)
    else:
        v = min(max(v_cmd, v_lo), v_hi)
        w = min(max(w_cmd, -p.w_max), p.w_max)
    return GainSolution(kv, kw, v, w, v_cmd, w_cmd, status, th_ez, method)


def _active(x: float, edges: list[tuple[float, str]]) -> str:
    """The status of the limit whose value is nearest to ``x`` (the first of equals: bounds before
    accelerations before wheels)."""
    return min(edges, key=lambda e: abs(x - e[0]))[1]

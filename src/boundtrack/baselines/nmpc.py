"""Nonlinear MPC on the exact unicycle, the IAE's own integrand as its cost, every limit a hard constraint.

CasADi (with its IPOPT) is an optional dependency (``pip install 'boundtrack[optimal]'``), imported when a
controller is built. The solver is built once per problem structure and cached in the process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from boundtrack.baselines._common import PROJECTION_TOL, check_pose, check_reference
from boundtrack.control.base import Command, Pose, SampleOrder, Status
from boundtrack.core.limits import AT_REST, SampleSteps, pull_inside_wheels
from boundtrack.core.params import Limits, check_positive
from boundtrack.core.reference import Reference

#: Below this |w T0 / 2| the exact model's sin(z)/z is its Taylor series (error < z^8 / 9! there).
SINC_TAYLOR = 0.5
#: IPOPT's return statuses whose solution is used.
USABLE = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level", "Maximum_Iterations_Exceeded",
                    "Feasible_Point_Found"})

_SOLVERS: dict[tuple[Any, ...], Any] = {}


def _import_casadi() -> Any:
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError("the NMPC baseline needs casadi: pip install 'boundtrack[optimal]'") from exc
    return casadi


@dataclass(frozen=True, slots=True)
class NMPCParams:
    """Horizon, cost and solver settings of the nonlinear MPC.

    ``horizon`` H (samples, >= 1; 30 = 3 s at T0 = 0.1 s); ``smoothing`` epsilon (m) of the smoothed
    absolute error ``sqrt(e^2 + eps^2)``; ``r_v`` (m s / (m/s)^2) and ``r_w`` (m s / (rad/s)^2): the small
    weights per sample on the squared change of V and W, beside the cost's m s of IAE; IPOPT's ``max_iter``
    per sample and ``tol``.
    """

    horizon: int = 30
    smoothing: float = 0.005
    r_v: float = 0.01
    r_w: float = 0.001
    max_iter: int = 30
    tol: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("horizon", "max_iter"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
            object.__setattr__(self, name, int(value))
        for name in ("smoothing", "tol"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("r_v", "r_w"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name}: must be finite and >= 0, got {value}")


def exact_step(x: Any, y: Any, th: Any, v: Any, w: Any, t0: float, sin: Any, cos: Any, fabs: Any,
               if_else: Any) -> tuple[Any, Any, Any]:
    """One sample of the exact unicycle (Eq. 1 under zero-order hold: the arc, chord along the mid-heading),
    written with the given math functions so CasADi can differentiate it; ``sin(z)/z`` as its Taylor series
    below :data:`SINC_TAYLOR` (no 0/0 at w = 0)."""
    z = 0.5 * w * t0
    z2 = z * z
    taylor = 1.0 - z2 / 6.0 + z2 * z2 / 120.0 - z2 * z2 * z2 / 5040.0
    small = fabs(z) < SINC_TAYLOR
    zs = if_else(small, 1.0, z)
    sinc = if_else(small, taylor, sin(zs) / zs)
    c = v * t0 * sinc
    mid = th + z
    return x + c * cos(mid), y + c * sin(mid), th + 2.0 * z


def _build(h: int, t0: float, accel: bool, wheels: bool, half_track: float, max_iter: int, tol: float) -> Any:
    ca = _import_casadi()
    u = ca.SX.sym("u", 2 * h)  # v_0, w_0, v_1, ...
    s = ca.SX.sym("s", 3 * h)  # x_1, y_1, th_1, x_2, ...
    p = ca.SX.sym("p", 3 + 2 + 2 * h + 3)  # pose, previous command, reference points, r_v, r_w, eps
    x, y, th = p[0], p[1], p[2]
    pv, pw = p[3], p[4]
    r_v, r_w, eps = p[5 + 2 * h], p[6 + 2 * h], p[7 + 2 * h]
    g = []
    cost = 0
    for k in range(h):
        v, w = u[2 * k], u[2 * k + 1]
        nx, ny, nth = exact_step(x, y, th, v, w, t0, ca.sin, ca.cos, ca.fabs, ca.if_else)
        g += [s[3 * k] - nx, s[3 * k + 1] - ny, s[3 * k + 2] - nth]
        x, y, th = s[3 * k], s[3 * k + 1], s[3 * k + 2]
        ex, ey = x - p[5 + 2 * k], y - p[6 + 2 * k]
        cost += t0 * ca.sqrt(ex * ex + ey * ey + eps * eps)
        dv, dw = v - pv, w - pw
        cost += r_v * dv * dv + r_w * dw * dw
        if accel:
            g += [dv, dw]
        if wheels:
            g += [v + half_track * w, v - half_track * w]
        pv, pw = v, w
    nlp = {"x": ca.vertcat(u, s), "p": p, "f": cost, "g": ca.vertcat(*g)}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": max_iter,
            "ipopt.tol": tol, "ipopt.acceptable_tol": 1e-4, "ipopt.warm_start_init_point": "yes",
            "ipopt.mu_init": 1e-5, "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
            "ipopt.bound_relax_factor": 0.0, "expand": True}
    return ca.nlpsol("nmpc", "ipopt", nlp, opts)


class NMPCController:
    """Nonlinear MPC: the command sequence over H samples that minimises the predicted IAE, within every limit.

    Multiple shooting on the exact unicycle (:func:`exact_step`; the comparison's ``arc`` plant is that model)::

        minimise   sum_{k=1..H} T0 sqrt(|p_k - pd(n+k)|^2 + eps^2)  +  sum_{k=0..H-1} r_v dV_k^2 + r_w dW_k^2
        s.t.       s_{k+1} = f(s_k, u_k),  s_0 = the measured pose,
                   |V_k| <= v_max, |W_k| <= w_max,                                  (hard bounds)
                   |dV_k| <= a_max T0, |dW_k| <= alpha_max T0, |V_k +- W_k b/2| <= wheel_speed_max  (when given)

    with ``dV_k = V_k - V_{k-1}`` (``V_{-1}``: the command sent at the previous sample; at rest after
    :meth:`reset`). The cost is the IAE's own integrand (a smoothed |e|) plus small weights on the change of the
    command. Solved by IPOPT (exact Hessian, CasADi's SX expanded), warm-started from the previous solution
    shifted by one sample (primal and multipliers); the first solve starts from the reference's velocities
    rolled out from the pose. The first command is sent, projected onto the limits (status ``clipped`` when that
    moved it by more than :data:`PROJECTION_TOL` or no usable solution came back: then the previous solution's
    next command is used, or the reference's velocities clipped; :attr:`failures` counts those).

    Source: the textbook NMPC of J. B. Rawlings, D. Q. Mayne, M. M. Diehl, "Model Predictive Control: Theory,
    Computation, and Design", 2nd ed., Nob Hill 2017 (ch. 8, multiple shooting); solver A. Wächter,
    L. T. Biegler, "On the implementation of an interior-point filter line-search algorithm", Math. Prog. 106
    (2006), through J. A. E. Andersson et al., "CasADi", Math. Prog. Comp. 11 (2019).

    Parameters
    ----------
    limits : the bounds |v| <= v_max (m/s), |w| <= w_max (rad/s) and the robot limits set in them (a_max,
        alpha_max, wheel_speed_max with track_width), every one a hard constraint.
    sample_time : T0, s.
    params : :class:`NMPCParams`.
    """

    def __init__(self, limits: Limits, sample_time: float, *, params: NMPCParams = NMPCParams(),
                 name: str = "nmpc") -> None:
        self.limits = limits
        self.sample_time = check_positive("sample_time", sample_time)
        self._order = SampleOrder()
        self.params = params
        self.name = name
        self._steps = SampleSteps.of(limits, self.sample_time)
        st = self._steps
        accel = math.isfinite(st.dv) or math.isfinite(st.dw)
        wheels = math.isfinite(st.u)
        h = params.horizon
        key = (h, self.sample_time, accel, wheels, st.half_track, params.max_iter, params.tol)
        if key not in _SOLVERS:
            _SOLVERS[key] = _build(h, self.sample_time, accel, wheels, st.half_track, params.max_iter, params.tol)
        self._solver = _SOLVERS[key]
        lbu = np.tile([-limits.v_max, -limits.w_max], h)
        self._lbx = np.concatenate((lbu, np.full(3 * h, -np.inf)))
        self._ubx = -self._lbx
        lg, ug = [], []
        for _ in range(h):
            lg += [0.0, 0.0, 0.0]
            ug += [0.0, 0.0, 0.0]
            if accel:
                lg += [-st.dv, -st.dw]
                ug += [st.dv, st.dw]
            if wheels:
                lg += [-st.u, -st.u]
                ug += [st.u, st.u]
        self._lbg = np.nan_to_num(np.asarray(lg), neginf=-1e20)
        self._ubg = np.nan_to_num(np.asarray(ug), posinf=1e20)
        self._per = 3 + (2 if accel else 0) + (2 if wheels else 0)
        self.reset()

    def reset(self) -> None:
        """Forget the warm start and the failure count; back at rest."""
        self._order.reset()
        self._prev = AT_REST
        self._z: np.ndarray | None = None
        self._lam_x: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self.failures = 0

    def _guesses(self, pose: tuple[float, float, float], reference: Reference, n: int) -> list[np.ndarray]:
        """Starting points of the first solve (a local solver needs one near the right basin): the reference's
        velocities; turning in place towards the reference point half a horizon ahead, then driving to it;
        and backing towards it. Each as controls rolled out on the exact model from ``pose``."""
        h, lim, t0 = self.params.horizon, self.limits, self.sample_time
        last = len(reference) - 1
        k = np.minimum(np.arange(n, n + h), last)
        x, y, th = pose
        gx, gy = reference.point(n + h // 2)
        bearing = (math.atan2(gy - y, gx - x) - th + math.pi) % (2.0 * math.pi) - math.pi
        turn = min(h, int(math.ceil(abs(bearing) / (lim.w_max * t0))))
        w_turn = math.copysign(min(lim.w_max, abs(bearing) / max(turn * t0, t0)), bearing)
        seqs = [(np.clip(reference.v[k], -lim.v_max, lim.v_max), np.clip(reference.w[k], -lim.w_max, lim.w_max)),
                (np.where(np.arange(h) < turn, 0.0, lim.v_max), np.where(np.arange(h) < turn, w_turn, 0.0))]
        back = (bearing - math.copysign(math.pi, bearing)) if abs(bearing) > 0.5 * math.pi else 0.0
        seqs.append((np.full(h, -lim.v_max), np.full(h, max(-lim.w_max, min(lim.w_max, back / (h * t0))))))
        out = []
        for vs, ws in seqs:
            st = np.empty(3 * h)
            px, py, pth = pose
            for j in range(h):
                px, py, pth = exact_step(px, py, pth, float(vs[j]), float(ws[j]), t0, math.sin, math.cos, abs,
                                         lambda c, a, b: a if c else b)
                st[3 * j:3 * j + 3] = (px, py, pth)
            out.append(np.concatenate((np.column_stack((vs, ws)).ravel(), st)))
        return out

    def _shifted(self, z: np.ndarray, per: int) -> np.ndarray:
        """``z`` (controls then states, or their multipliers with ``per`` rows a sample) moved one sample on."""
        h = self.params.horizon
        out = z.copy()
        if per == 0:  # primal / bound multipliers: controls (2 a sample) then states (3 a sample)
            u, s = out[:2 * h], out[2 * h:]
            u[:-2], s[:-3] = z[2:2 * h], z[2 * h + 3:]
            return out
        out[:-per] = z[per:]
        return out

    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """Command for sample ``n`` with the robot at ``pose`` (x m, y m, theta rad)."""
        self._order.check(reference, n)
        check_reference(reference, self.sample_time)
        x, y, th = check_pose(pose)
        n = int(n)
        p, lim, h = self.params, self.limits, self.params.horizon
        pts = np.array([reference.point(n + k) for k in range(1, h + 1)], dtype=float).ravel()
        par = np.concatenate(([x, y, th], self._prev, pts, [p.r_v, p.r_w, p.smoothing]))
        solver, bounds = self._solver, {"p": par, "lbx": self._lbx, "ubx": self._ubx, "lbg": self._lbg,
                                         "ubg": self._ubg}
        if self._z is None or self._lam_x is None or self._lam_g is None:
            best = None
            for z0 in self._guesses((x, y, th), reference, n):
                one = solver(x0=z0, **bounds)
                status = solver.stats().get("return_status", "")
                if status in USABLE and (best is None or float(one["f"]) < float(best[0]["f"])):
                    best = (one, status)
            sol, status = best if best is not None else (one, status)
        else:
            z0 = self._shifted(self._z, 0)
            # A pose whose heading was wrapped (a robot's odometry) keeps the warm start's headings beside it.
            z0[2 * h + 2::3] -= 2.0 * math.pi * round((float(z0[2 * h + 2]) - th) / (2.0 * math.pi))
            sol = solver(x0=z0, lam_x0=self._shifted(self._lam_x, 0), lam_g0=self._shifted(self._lam_g, self._per),
                         **bounds)
            status = solver.stats().get("return_status", "")
        z = np.asarray(sol["x"]).ravel()
        ok = status in USABLE and bool(np.all(np.isfinite(z)))
        if ok:
            self._z = z
            self._lam_x = np.asarray(sol["lam_x"]).ravel()
            self._lam_g = np.asarray(sol["lam_g"]).ravel()
            v_law, w_law = float(z[0]), float(z[1])
        else:
            self.failures += 1
            if self._z is not None:
                v_law, w_law = float(self._z[2]), float(self._z[3])
                self._z = self._shifted(self._z, 0)
            else:
                k = min(n, len(reference) - 1)
                v_law, w_law = float(reference.v[k]), float(reference.w[k])
        st = self._steps
        pv, pw = self._prev
        v = min(max(v_law, -lim.v_max, pv - st.dv), lim.v_max, pv + st.dv)
        w = min(max(w_law, -lim.w_max, pw - st.dw), lim.w_max, pw + st.dw)
        if math.isfinite(st.u):
            v, w = pull_inside_wheels(pv, pw, v, w, st.u, st.half_track)
        self._prev = (v, w)
        moved = abs(v - v_law) > PROJECTION_TOL or abs(w - w_law) > PROJECTION_TOL
        return Command(v, w, v_law, w_law, math.nan, math.nan,
                       Status.CLIPPED if (moved or not ok) else Status.FREE)

"""Linear tracking-error MPC after Klančar & Škrjanc (2007), with the velocity limits as hard QP constraints.

osqp is an optional dependency (``pip install 'boundtrack[mpc]'``), imported when a controller is built.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from boundtrack.baselines._common import NAN, PROJECTION_TOL, check_pose, check_reference, robot_frame_error
from boundtrack.control.base import Command, Pose, SampleOrder, Status
from boundtrack.core.limits import AT_REST, SampleSteps, pull_inside_wheels
from boundtrack.core.params import ROBOT_LIMITS, Limits, check_positive
from boundtrack.core.reference import Reference


def _import_osqp() -> Any:
    try:
        import osqp
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError("the MPC baseline needs osqp: pip install 'boundtrack[mpc]'") from exc
    return osqp


@dataclass(frozen=True, slots=True)
class MPCParams:
    """Horizon and weights of the tracking-error MPC.

    ``horizon`` H (samples, >= 1); state weights ``q_x, q_y`` (1/m^2) and ``q_th`` (1/rad^2) on the predicted
    error posture ``e_1..e_H``; input weights ``r_v`` (s^2/m^2), ``r_w`` (s^2/rad^2) on the feedback
    ``u_0..u_{H-1}``; ``terminal`` multiplies the weight of ``e_H``. OSQP tolerances ``eps`` (absolute and
    relative) and ``max_iter``.
    """

    horizon: int = 10
    q_x: float = 1.0
    q_y: float = 1.0
    q_th: float = 0.1
    r_v: float = 0.1
    r_w: float = 0.1
    terminal: float = 1.0
    eps: float = 1e-5
    max_iter: int = 4000

    def __post_init__(self) -> None:
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"horizon: must be an integer >= 1, got {self.horizon!r}")
        object.__setattr__(self, "horizon", int(self.horizon))
        for name in ("q_x", "q_y", "q_th", "r_v", "r_w", "terminal", "eps"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ValueError(f"max_iter: must be an integer >= 1, got {self.max_iter!r}")


class MPCController:
    """Feed-forward plus a QP feedback on the linearized tracking-error dynamics, limits as hard constraints.

    Error posture ``e = (e_x, e_y, e_th)`` of the reference in the robot frame (as Kanayama's). Following
    Klančar & Škrjanc, the command is the feed-forward minus a feedback ``u = (u_1, u_2)``::

        v = v_r cos(e_th) - u_1,     w = w_r - u_2

    which makes the error dynamics, linearized about ``e = 0, u = 0`` and discretized by Euler with T0::

        e(k+1) = A(k) e(k) + B u(k),  A(k) = [[1, T0 w_r(k), 0], [-T0 w_r(k), 1, T0 v_r(k)], [0, 0, 1]],
                                      B = [[T0, 0], [0, 0], [0, T0]]

    with the reference's velocities ``v_r(k), w_r(k)`` (Eqs. 13-14) along the horizon. At each sample the QP::

        minimise  sum_{k=1..H} e_k' Q e_k (x terminal at k = H) + sum_{k=0..H-1} u_k' R u_k
        s.t.      e_{k+1} = A(k) e_k + B u_k,   e_0 = the measured error
                  |v_r(k) c_k - u_1,k| <= v_max,   |w_r(k) - u_2,k| <= w_max      (k = 0..H-1)

    bounds the **total** command (feed-forward plus feedback). ``c_0 = cos(e_th,0)``, so at k = 0 the bound is
    exactly on the command sent; for k >= 1 ``c_k = 1`` (the linearization point).

    With robot limits in ``limits`` (docs/limits.md), the same total commands ``v_k, w_k`` are also constrained,
    all linear in ``u``: ``|v_k - v_{k-1}| <= a_max T0`` and ``|w_k - w_{k-1}| <= alpha_max T0`` from the command
    sent at the previous sample (``v_{-1}, w_{-1}``; at rest after :meth:`reset`), and the wheel speeds
    ``|v_k +- w_k b/2| <= wheel_speed_max`` (two rows each: the polytope of the wheel limit). The QP stays
    feasible: holding the previous command over the horizon satisfies every row. Sparse formulation (states
    and inputs as variables): the cost matrix is constant, only the dynamics' entries and the bounds change,
    updated in place; OSQP is warm-started from the previous solution shifted by one sample.

    The sent command is projected onto the bounds (OSQP's tolerance can leave it ~eps outside: clipped per axis
    to the bounds and the acceleration box, then pulled towards the previous command onto the wheel limit,
    :func:`~boundtrack.core.limits.pull_inside_wheels`), so every limit holds exactly; status
    ``free``, or ``clipped`` when the projection moved it by more than ``PROJECTION_TOL`` or the QP failed. On
    a failure (OSQP status other than solved / solved inaccurate, or a non-finite solution) the feed-forward
    is clipped to the bounds and :attr:`failures` counts it.

    Source: G. Klančar, I. Škrjanc, "Tracking-error model-based predictive control for mobile robots in real
    time", Robotics and Autonomous Systems 55 (2007) 460-469 (ref. [3] of the paper); their controller has no
    constraints and an explicit solution, adding the input bounds as hard QP constraints is the standard
    extension [choice]. Solver: B. Stellato et al., "OSQP: an operator splitting solver for quadratic
    programs", Math. Prog. Comp. 12 (2020).

    Parameters
    ----------
    limits : the bounds |v| <= v_max (m/s), |w| <= w_max (rad/s) and the robot limits set in them (a_max,
        alpha_max, wheel_speed_max with track_width; those not set add no constraint).
    sample_time : T0, s.
    params : :class:`MPCParams`.
    robot : deprecated: robot limits in place of those of ``limits`` (its v_max, w_max are ignored).
    """

    def __init__(self, limits: Limits, sample_time: float, *, params: MPCParams = MPCParams(),
                 name: str = "mpc", robot: Limits | None = None) -> None:
        if not isinstance(limits, Limits):
            raise ValueError(f"limits: the MPC needs Limits(v_max, w_max, ...), got {limits!r}")
        if robot is not None:
            warnings.warn("MPCController(robot=...) is deprecated: give the robot limits in limits",
                          DeprecationWarning, stacklevel=2)
            limits = Limits.from_limits(limits, **{k: getattr(robot, k) for k in ROBOT_LIMITS})
        self._osqp = _import_osqp()
        self.limits = limits
        self.sample_time = check_positive("sample_time", sample_time)
        self._order = SampleOrder()
        self.params = params
        self.name = name
        self.failures = 0
        #: ``limits`` when it sets a robot limit (held in the QP), else None.
        self.robot = limits if limits.has_robot_limits else None
        self._steps = SampleSteps.of(limits, self.sample_time)
        self._prev = AT_REST
        self._build()

    # --- QP structure -------------------------------------------------------------------------------------
    def _build(self) -> None:
        import scipy.sparse as sp

        h, t0, p = self.params.horizon, self.sample_time, self.params
        ne, nu = 3 * h, 2 * h
        nz = ne + nu
        self._h, self._ne = h, ne

        qd = np.tile([p.q_x, p.q_y, p.q_th], h)
        qd[-3:] *= p.terminal
        rd = np.tile([p.r_v, p.r_w], h)
        # OSQP minimises 0.5 z'Pz + q'z, so P = 2 diag(Q, R).
        self._P = sp.diags(2.0 * np.concatenate((qd, rd))).tocsc()
        self._q = np.zeros(nz)

        # Constraint rows: 3H dynamics equalities e_{k+1} - A(k) e_k - B u_k = (A(0) e_0 if k == 0), then
        # 2H box rows on u. Entries of A(k) that depend on the reference get a placeholder and their position
        # in the CSC data array is found by tagging every entry with its COO index.
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []
        varying: dict[tuple[str, int], int] = {}

        def add(r: int, c: int, v: float, tag: tuple[str, int] | None = None) -> None:
            if tag is not None:
                varying[tag] = len(vals)
            rows.append(r)
            cols.append(c)
            vals.append(v)

        for k in range(h):
            r0 = 3 * k  # rows of e_{k+1}
            for i in range(3):
                add(r0 + i, r0 + i, 1.0)  # e_{k+1}
            if k >= 1:
                c0 = 3 * (k - 1)  # columns of e_k
                for i in range(3):
                    add(r0 + i, c0 + i, -1.0)
                add(r0 + 0, c0 + 1, 1.0, ("wx", k))  # -T0 w_r(k) on e_y in the e_x row
                add(r0 + 1, c0 + 0, 1.0, ("wy", k))  # +T0 w_r(k) on e_x in the e_y row
                add(r0 + 1, c0 + 2, 1.0, ("v", k))  # -T0 v_r(k) on e_th in the e_y row
            cu = ne + 2 * k
            add(r0 + 0, cu + 0, -t0)
            add(r0 + 2, cu + 1, -t0)
        for j in range(nu):
            add(ne + j, ne + j, 1.0)
        # Robot limits: rate rows u_{k} - u_{k-1} (k >= 1; k = 0 tightens the box rows), then wheel rows
        # u1_k +- h u2_k. Their bounds are set per sample in step().
        st = self._steps
        r = ne + nu
        first = []
        for axis, step in enumerate((st.dv, st.dw)):
            first.append(r)
            if math.isfinite(step):
                for k in range(1, h):
                    add(r, ne + 2 * k + axis, 1.0)
                    add(r, ne + 2 * (k - 1) + axis, -1.0)
                    r += 1
        self._rows_dv, self._rows_dw = first
        self._rows_wheel = r
        if math.isfinite(st.u):
            for k in range(h):
                for sign in (1.0, -1.0):
                    add(r, ne + 2 * k, 1.0)
                    add(r, ne + 2 * k + 1, sign * st.half_track)
                    r += 1
        n_rows = r

        coo = sp.coo_matrix((np.arange(1, len(vals) + 1, dtype=float), (rows, cols)), shape=(n_rows, nz))
        order = coo.tocsc()
        order.sort_indices()
        perm = order.data.astype(int) - 1  # CSC slot -> COO index
        slot = np.empty_like(perm)
        slot[perm] = np.arange(perm.size)  # COO index -> CSC slot
        self._A = sp.csc_matrix((np.asarray(vals)[perm], order.indices.copy(), order.indptr.copy()),
                                shape=order.shape)
        ks = np.arange(1, h)
        self._slot_wx = np.array([slot[varying[("wx", int(k))]] for k in ks], dtype=np.intp)
        self._slot_wy = np.array([slot[varying[("wy", int(k))]] for k in ks], dtype=np.intp)
        self._slot_v = np.array([slot[varying[("v", int(k))]] for k in ks], dtype=np.intp)
        self._Ax = self._A.data.copy()
        self._l = np.zeros(n_rows)
        self._u = np.zeros(n_rows)
        self._solver: Any = None
        self._solve_kwargs: dict[str, bool] = {}
        self._z_prev: np.ndarray | None = None

    def _setup(self) -> None:
        osqp = self._osqp
        # osqp 1.x renamed the settings (polish -> polishing, warm_start -> warm_starting) and warns unless
        # solve() is told whether to raise; 0.6.x has neither.
        modern = int(str(getattr(osqp, "__version__", "0")).split(".")[0]) >= 1
        names = ("polishing", "warm_starting") if modern else ("polish", "warm_start")
        self._solve_kwargs = {"raise_error": False} if modern else {}
        self._solver = osqp.OSQP()
        self._solver.setup(self._P, self._q, self._A, self._l, self._u, verbose=False,
                           eps_abs=self.params.eps, eps_rel=self.params.eps, max_iter=self.params.max_iter,
                           **{names[0]: True, names[1]: True})

    def reset(self) -> None:
        """Forget the warm start, the failure count and the previous command (back at rest) before a new run."""
        self._order.reset()
        self._solver = None
        self._z_prev = None
        self.failures = 0
        self._prev = AT_REST

    # --- one sample ---------------------------------------------------------------------------------------
    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """Command for sample ``n`` with the robot at ``pose`` (x m, y m, theta rad)."""
        self._order.check(reference, n)
        check_reference(reference, self.sample_time)
        x, y, th = check_pose(pose)
        n = int(n)
        h, ne, t0 = self._h, self._ne, self.sample_time
        lim = self.limits
        last = len(reference) - 1
        k = np.minimum(np.arange(n, n + h), last)
        vr = reference.v[k]
        wr = reference.w[k]
        xd, yd = reference.point(n)
        ex, ey, eth = robot_frame_error(x, y, th, xd, yd, float(reference.theta[k[0]]))

        ax = self._Ax
        ax[self._slot_wx] = -t0 * wr[1:]
        ax[self._slot_wy] = t0 * wr[1:]
        ax[self._slot_v] = -t0 * vr[1:]
        # e_1 - B u_0 = A(0) e_0
        w0, v0 = float(wr[0]), float(vr[0])
        lo, u = self._l, self._u
        lo[0] = u[0] = ex + t0 * w0 * ey
        lo[1] = u[1] = -t0 * w0 * ex + ey + t0 * v0 * eth
        lo[2] = u[2] = eth
        vff = vr.copy()
        vff[0] = v0 * math.cos(eth)
        # v = vff - u1 in [-v_max, v_max]  <=>  u1 in [vff - v_max, vff + v_max]; likewise u2 with w_r.
        lo[ne:ne + 2 * h:2] = vff - lim.v_max
        u[ne:ne + 2 * h:2] = vff + lim.v_max
        lo[ne + 1:ne + 2 * h:2] = wr - lim.w_max
        u[ne + 1:ne + 2 * h:2] = wr + lim.w_max
        st = self._steps
        pv, pw = self._prev
        if math.isfinite(st.dv):
            # v_0 in [pv - dv, pv + dv]  <=>  u1_0 in [vff_0 - pv - dv, vff_0 - pv + dv]; rows k >= 1: u1_k - u1_{k-1}.
            lo[ne] = max(lo[ne], vff[0] - pv - st.dv)
            u[ne] = min(u[ne], vff[0] - pv + st.dv)
            r = self._rows_dv
            dff = np.diff(vff)
            lo[r:r + h - 1] = dff - st.dv
            u[r:r + h - 1] = dff + st.dv
        if math.isfinite(st.dw):
            lo[ne + 1] = max(lo[ne + 1], w0 - pw - st.dw)
            u[ne + 1] = min(u[ne + 1], w0 - pw + st.dw)
            r = self._rows_dw
            dff = np.diff(wr)
            lo[r:r + h - 1] = dff - st.dw
            u[r:r + h - 1] = dff + st.dw
        if math.isfinite(st.u):
            # v_k +- h w_k in [-U, U]  <=>  u1_k +- h u2_k in [vff_k +- h w_r(k) - U, vff_k +- h w_r(k) + U].
            r = self._rows_wheel
            for j, sign in enumerate((1.0, -1.0)):
                c = vff + sign * st.half_track * wr
                lo[r + j:r + 2 * h:2] = c - st.u
                u[r + j:r + 2 * h:2] = c + st.u

        fresh = self._solver is None
        if fresh:
            self._setup()
        assert self._solver is not None
        self._solver.update(Ax=ax, l=lo, u=u)
        if not fresh and self._z_prev is not None:
            self._solver.warm_start(x=self._z_prev)
        res = self._solver.solve(**self._solve_kwargs)
        z = res.x
        ok = res.info.status_val in (1, 2) and z is not None and np.all(np.isfinite(z))  # solved (inaccurate)
        if ok:
            v_law = vff[0] - float(z[ne])
            w_law = w0 - float(z[ne + 1])
            # Shift the solution one sample for the next warm start (last block repeated).
            zs = np.empty_like(z)
            zs[:ne - 3], zs[ne - 3:ne] = z[3:ne], z[ne - 3:ne]
            zs[ne:-2], zs[-2:] = z[ne + 2:], z[-2:]
            self._z_prev = zs
        else:
            self.failures += 1
            self._z_prev = None
            v_law, w_law = float(vff[0]), w0
        v = min(max(v_law, -lim.v_max, pv - st.dv), lim.v_max, pv + st.dv)
        w = min(max(w_law, -lim.w_max, pw - st.dw), lim.w_max, pw + st.dw)
        if math.isfinite(st.u):
            v, w = pull_inside_wheels(pv, pw, v, w, st.u, st.half_track)
        self._prev = (v, w)
        moved = abs(v - v_law) > PROJECTION_TOL or abs(w - w_law) > PROJECTION_TOL
        status = Status.CLIPPED if (moved or not ok) else Status.FREE
        return Command(v, w, v_law, w_law, NAN, NAN, status)

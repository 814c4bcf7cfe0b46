"""The paper's tracker with constrained gains (Section 3.2) and the original fixed-gain law (refs [1], [6])."""

from __future__ import annotations

from boundtrack.control.base import Command, Pose, Status, check_pose, check_reference
from boundtrack.core.law import LOOKAHEADS, GainProblem, angular_terms
from boundtrack.core.params import GainBounds, Limits, check_positive
from boundtrack.core.reference import Reference
from boundtrack.solvers import METHODS, exact, solve_gains

#: Fixed gains of the original controller that reproduce Table I best (SPEC §2; the paper gives none).
PAPER_FIXED_GAIN = 0.94


class _LawController:
    """What both forms of the law share: the previous th_ez (for ``previous``) and the checked ``step``."""

    sample_time: float
    _th_prev: float | None = None

    def reset(self) -> None:
        """Forget the previous ``th_ez`` (used by the ``previous`` look-ahead) before a new run."""
        self._th_prev = None

    def step(self, pose: Pose, reference: Reference, n: int = 0) -> Command:
        """Command for sample ``n`` of ``reference`` with the robot at ``pose`` (x m, y m, theta rad)."""
        check_reference(reference, self.sample_time)
        x, y, th = check_pose(pose)
        (x0, y0), (x1, y1), (x2, y2) = reference.window(n)
        return self.step_raw(x, y, th, x0, y0, x1, y1, x2, y2)

    def step_raw(self, x: float, y: float, th: float, x0: float, y0: float, x1: float, y1: float,
                 x2: float, y2: float) -> Command:
        """:meth:`step` on plain floats already checked: the pose and the reference points n, n+1, n+2 (m)."""
        raise NotImplementedError


class ConstrainedController(_LawController):
    """Eq. 11 with ``(kv, kw)`` re-chosen at every sample by the NLP of Section 3.2 (SPEC §3).

    ``step`` sends a command inside the bounds at every sample, whatever the state.

    Parameters
    ----------
    limits : the bounds |V| <= v_max (m/s), |W| <= w_max (rad/s).
    sample_time : T0, s.
    gains : the gain intervals of Eqs. 23-24.
    heading_lookahead : ``predict`` (default), ``previous`` or ``same`` (SPEC §2).
    method : ``exact`` (default), ``slsqp`` or ``trust-constr``.
    keep_curvature : on an infeasible sample, scale V by W's saturation factor (keeps the curvature).
    """

    def __init__(
        self, limits: Limits, sample_time: float, *, gains: GainBounds = GainBounds(),
        heading_lookahead: str = "predict", method: str = "exact", keep_curvature: bool = False,
        name: str = "boundtrack",
    ) -> None:
        if heading_lookahead not in LOOKAHEADS:
            raise ValueError(f"heading_lookahead: expected one of {', '.join(LOOKAHEADS)}, got {heading_lookahead!r}")
        if method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        self.limits = limits
        self.sample_time = check_positive("sample_time", sample_time)
        self.gains = gains
        self.heading_lookahead = heading_lookahead
        self.method = method
        self.keep_curvature = keep_curvature
        self.name = name
        self._th_prev = None

    def step_raw(self, x: float, y: float, th: float, x0: float, y0: float, x1: float, y1: float,
                 x2: float, y2: float) -> Command:
        """:meth:`step` on plain floats already checked (the simulator's hot path)."""
        lim, g = self.limits, self.gains
        if self.method == "exact":
            kv, kw, v, w, v_cmd, w_cmd, status, tez = exact.solve(
                x, y, th, x0, y0, x1, y1, x2, y2, self.sample_time, lim.v_max, lim.w_max,
                g.kv_min, g.kw_min, g.kv_max, g.kw_max, self.heading_lookahead, self._th_prev,
                self.keep_curvature)
        else:
            sol = solve_gains(GainProblem(
                pose=(x, y, th), ref=((x0, y0), (x1, y1), (x2, y2)), sample_time=self.sample_time,
                v_max=lim.v_max, w_max=lim.w_max, kv_min=g.kv_min, kw_min=g.kw_min, kv_max=g.kv_max,
                kw_max=g.kw_max, heading_lookahead=self.heading_lookahead, th_ez_prev=self._th_prev),
                self.method)
            kv, kw, v, w, v_cmd, w_cmd, status, tez = (sol.kv, sol.kw, sol.v, sol.w, sol.v_cmd, sol.w_cmd,
                                                       sol.status, sol.th_ez)
        self._th_prev = tez
        return Command(v, w, v_cmd, w_cmd, kv, kw, status)


class FixedGainController(_LawController):
    """The original controller of refs [1], [6] (Section 4.4): Eq. 11 with fixed ``kv``, ``kw``.

    The paper does not give its gains; ``kv = kw = 0.94`` reproduces Table I best (SPEC §2). With
    ``limits=None`` the law's output is sent as is (status ``fixed``); with limits, it is clipped per axis
    (status ``clipped`` where it had to be) — the fixed-gain controller "with the actuators' clipping".
    """

    def __init__(
        self, sample_time: float, *, kv: float = PAPER_FIXED_GAIN, kw: float = PAPER_FIXED_GAIN,
        limits: Limits | None = None,
        heading_lookahead: str = "predict", name: str = "fixed-gain",
    ) -> None:
        if heading_lookahead not in LOOKAHEADS:
            raise ValueError(f"heading_lookahead: expected one of {', '.join(LOOKAHEADS)}, got {heading_lookahead!r}")
        GainBounds(kv_min=kv, kw_min=kw)  # validates 0 <= k <= 1
        self.sample_time = check_positive("sample_time", sample_time)
        self.kv, self.kw = float(kv), float(kw)
        self.limits = limits
        self.heading_lookahead = heading_lookahead
        self.name = name
        self._th_prev = None

    def step_raw(self, x: float, y: float, th: float, x0: float, y0: float, x1: float, y1: float,
                 x2: float, y2: float) -> Command:
        """:meth:`step` on plain floats already checked (the simulator's hot path)."""
        mode = self.heading_lookahead
        if mode == "previous" and self._th_prev is None:
            mode = "same"
        s = 1.0 - self.kv
        a, b, r, tez = angular_terms(s, x, y, th, x0, y0, x1, y1, x2, y2, mode,
                                     0.0 if self._th_prev is None else self._th_prev)
        self._th_prev = tez
        v_cmd = r / self.sample_time
        w_cmd = (a + (1.0 - self.kw) * b) / self.sample_time
        if self.limits is None:
            return Command(v_cmd, w_cmd, v_cmd, w_cmd, self.kv, self.kw, Status.FIXED)
        v = min(max(v_cmd, -self.limits.v_max), self.limits.v_max)
        w = min(max(w_cmd, -self.limits.w_max), self.limits.w_max)
        status = Status.CLIPPED if (v != v_cmd or w != w_cmd) else Status.FIXED
        return Command(v, w, v_cmd, w_cmd, self.kv, self.kw, status)

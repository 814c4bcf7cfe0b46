"""The paper's tracker with constrained gains (Section 3.2) and the original fixed-gain law (refs [1], [6])."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from boundtrack.control import sample
from boundtrack.control.arrival import ArrivalSettings
from boundtrack.control.base import Command, Pose, SampleOrder, Status, check_pose, check_reference
from boundtrack.control.observer import DriftObserver
from boundtrack.control.presets import preset as preset_options
from boundtrack.control.preview import PreviewCache
from boundtrack.control.sample import CODES, STILL_STEP
from boundtrack.core.law import DIRECTIONS, LOOKAHEADS, SPEED_LAWS, GainProblem, angular_terms
from boundtrack.core.params import (
    DEFAULT_GAINS,
    GOAL_TOLERANCE,
    HEADING_TOLERANCE,
    PAPER_FIXED_GAIN,
    RESTART_TOLERANCE,
    GainBounds,
    Limits,
    check_finite,
    check_positive,
)
from boundtrack.core.preview import MARGIN_MAX
from boundtrack.core.reference import Reference, from_velocities
from boundtrack.solvers import METHODS, exact, solve_gains

__all__ = ["PAPER_FIXED_GAIN", "ConstrainedController", "FixedGainController", "turns_in_place"]

def turns_in_place(reference: Reference) -> np.ndarray:
    """The samples n (< N-1) where ``reference`` turns in place: ``|x(n+1) - x(n)|, |y(n+1) - y(n)| <=``
    :data:`STILL_STEP` and ``theta_d(n+1) != theta_d(n)``, as :meth:`ConstrainedController.step` tests them
    (indices, shape (K,))."""
    step = np.abs(np.diff(reference.xy, axis=0))
    still = (step[:, 0] <= STILL_STEP) & (step[:, 1] <= STILL_STEP) & (np.diff(reference.theta) != 0.0)
    return np.flatnonzero(still)


def _check_lookahead(heading_lookahead: str) -> str:
    if heading_lookahead not in LOOKAHEADS:
        raise ValueError(f"heading_lookahead: expected one of {', '.join(LOOKAHEADS)}, got {heading_lookahead!r}")
    return heading_lookahead


class ConstrainedController:
    """Eq. 11 with ``(kv, kw)`` re-chosen at every sample by the NLP of Section 3.2.

    ``step`` sends a command inside the bounds at every sample, whatever the state. The constructor calls
    :meth:`warmup`, so the first ``step`` of a control loop does not compile or load the solver.

    The options are the ``constrained`` controller kind's of the run specification, by the same names;
    :meth:`tuned` and :meth:`from_preset` build the named settings of :data:`boundtrack.control.presets.PRESETS`.

    Parameters
    ----------
    limits : :class:`~boundtrack.core.params.Limits`: the bounds |V| <= v_max (m/s), |W| <= w_max (rad/s),
        and the robot limits set in them, held inside the per-sample NLP (``docs/robot-limits-nlp.md``):
        ``|V(n) - V(n-1)| <= a_max T0``, ``|W(n) - W(n-1)| <= alpha_max T0`` from the command sent at n-1 (the
        robot starts at rest, ``(0, 0)``; :meth:`reset` restores that) and the wheel speeds
        ``|V +- W track_width/2| <= wheel_speed_max``.
    sample_time : T0, s.
    gains : the gain intervals of Eqs. 23-24.
    heading_lookahead : ``predict`` (default), ``previous`` or ``same``: how Eq. 11's th_ez(n+1) is formed
        (docs/design.md).
    method : ``exact`` (default), ``slsqp`` or ``trust-constr``.
    keep_curvature : on an infeasible sample, scale V by W's saturation factor (keeps the curvature).
    speed_law : ``paper`` (default; Eq. 11, V = |Delta|/T0) or ``projected`` (Eq. 7, V = Delta . (cos th,
        sin th)/T0: slows down when the heading is wrong). See ``docs/speed-laws.md``.
    direction : ``forward`` (default; V in [0, v_max]) or ``reverse`` (V in [-v_max, v_max]: the robot drives
        backwards while the reference direction is behind it, with a hysteresis,
        :func:`boundtrack.core.law.choose_backward`).
    observer : gain in [0, 1) of the drift observer (beyond the paper; 0, the default, is off): the law aims
        past the drift its Euler model did not predict, :class:`boundtrack.control.observer.DriftObserver`.
    preview : None (default, off) or a margin in (0, 2]: track the reference averaged over time around its
        corners, whose turns then ask at most ``preview * w_max`` (beyond the paper;
        :func:`boundtrack.core.preview.corner_preview`), so the robot starts turning before a corner.
    plan : a window in s (beyond the paper; 0, the default, is off): while the robot is more than
        :data:`~boundtrack.control.sample.PLAN_ERROR` (2 cm) from the reference, the floor ``kv_min`` of the
        sample is the one, of the configured floor and :data:`~boundtrack.control.sample.PLAN_FLOORS`, whose
        rollout of this controller over the window on the exact unicycle has the smallest IAE
        (:func:`boundtrack.control.sample.plan_floor`; ``docs/plan.md``). Needs ``method="exact"``.
    kv_min, kw_min, kv_max, kw_max : the bounds of the gain intervals one by one (each overrides ``gains``).
    goal_tolerance, restart_tolerance, goal_heading, heading_tolerance : the arrival at the end of the
        reference (m, m, bool, rad; defaults 0.05, 0.15, False, 0.05): past its last sample the controller
        drives to the last point and sends ``V = W = 0`` exactly once at rest within ``goal_tolerance`` of it
        (status ``arrived``), until pushed further than ``restart_tolerance`` away; with ``goal_heading`` it
        first turns in place to the last heading. :mod:`boundtrack.control.arrival`. Where the reference
        turns in place (``pd(n+1) = pd(n)``, its heading changing: a ``from_path`` stop) and the robot is within
        ``restart_tolerance`` of the point, it sends ``V = 0`` and turns to the reference's heading (status
        ``turn``, no NLP), since Eq. 11 steers by positions only.
    """

    def __init__(
        self, limits: Limits, sample_time: float, *, gains: GainBounds | None = None,
        heading_lookahead: str = "predict", method: str = "exact", keep_curvature: bool = False,
        speed_law: str = "paper", direction: str = "forward", observer: float = 0.0, preview: float | None = None,
        kv_min: float | None = None, kw_min: float | None = None, kv_max: float | None = None,
        kw_max: float | None = None, goal_tolerance: float = GOAL_TOLERANCE,
        restart_tolerance: float = RESTART_TOLERANCE, goal_heading: bool = False,
        heading_tolerance: float = HEADING_TOLERANCE, plan: float = 0.0, name: str = "boundtrack",
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if speed_law not in SPEED_LAWS:
            raise ValueError(f"speed_law: expected one of {', '.join(SPEED_LAWS)}, got {speed_law!r}")
        if direction not in DIRECTIONS:
            raise ValueError(f"direction: expected one of {', '.join(DIRECTIONS)}, got {direction!r}")
        if not isinstance(limits, Limits):
            raise TypeError(f"limits: expected boundtrack.Limits(v_max, w_max, ...), got {limits!r}")
        self.limits = limits
        #: ``limits`` when it sets a robot limit (held in the NLP), or None (the paper's |V|, |W| bounds only).
        self.robot_limits = limits if limits.has_robot_limits else None
        self.sample_time = check_positive("sample_time", sample_time)
        self._order = SampleOrder()
        g = DEFAULT_GAINS if gains is None else gains
        gains = GainBounds(*(g_ if k is None else k for k, g_ in zip(
            (kv_min, kw_min, kv_max, kw_max), (g.kv_min, g.kw_min, g.kv_max, g.kw_max), strict=True)))
        self.gains = gains
        if preview is not None and not 0.0 < check_finite("preview", preview) <= MARGIN_MAX:
            raise ValueError(f"preview: must lie in (0, {MARGIN_MAX:g}] or be None, got {preview!r}")
        #: The corner preview's margin (a multiple of w_max), or None (off).
        self.preview = None if preview is None else float(preview)
        self._preview = None if self.preview is None else PreviewCache(limits.w_max, margin=self.preview)
        self.arrival = ArrivalSettings(goal_tolerance, restart_tolerance, goal_heading, heading_tolerance)
        self.heading_lookahead = _check_lookahead(heading_lookahead)
        self.method = method
        self.keep_curvature = bool(keep_curvature)
        self.speed_law = speed_law
        self.direction = direction
        self.name = name
        #: The drift observer's gain in [0, 1) (0: off).
        self.observer = DriftObserver(observer, self.sample_time).gain  # validated there
        if not 0.0 <= check_finite("plan", plan):
            raise ValueError(f"plan: must be >= 0 s (0: off), got {plan!r}")
        if plan > 0.0 and method != "exact":
            raise ValueError(f"plan: needs method 'exact' (the rollouts run its kernel), got method {method!r}")
        #: The window of the floor planning, s (0: off; :func:`boundtrack.control.sample.plan_floor`).
        self.plan = float(plan)
        rl = self.robot_limits
        # The sample's NLP with this controller's settings, validated once.
        self._problem = GainProblem(
            pose=(0.0, 0.0, 0.0), ref=((0.0, 0.0), (0.0, 0.0), (0.0, 0.0)), sample_time=self.sample_time,
            v_max=limits.v_max, w_max=limits.w_max, kv_min=gains.kv_min, kw_min=gains.kw_min, kv_max=gains.kv_max,
            kw_max=gains.kw_max, heading_lookahead=self.heading_lookahead, speed_law=speed_law, direction=direction,
            a_max=None if rl is None else rl.a_max, alpha_max=None if rl is None else rl.alpha_max,
            wheel_speed_max=None if rl is None else rl.wheel_speed_max,
            track_width=None if rl is None else rl.track_width)
        #: The settings record (:data:`boundtrack.solvers.exact.SETTINGS`, shape (1,)), built once.
        self.settings = exact.settings_of(self._problem, keep_curvature=self.keep_curvature)
        for key, value in (("observer", self.observer), ("goal_tolerance", self.arrival.goal_tolerance),
                           ("restart_tolerance", self.arrival.restart_tolerance),
                           ("goal_heading", self.arrival.goal_heading),
                           ("heading_tolerance", self.arrival.heading_tolerance), ("plan", self.plan)):
            self.settings[key] = value
        self._options = tuple(float(v) for v in sample.options(self.settings[0]))
        # The gain problem's solver, in the signature sample.step calls: the exact kernel, or a reference one.
        self._solver: Any = exact.kernel() if method == "exact" else _reference_solver(self._problem, method,
                                                                                     self.keep_curvature)
        self._state = sample.new_state()  # what a sample carries to the next (control.sample)
        self._reference: Reference | None = None  # the reference the state's arrival belongs to
        self._end = 0  # its last sample, N-1
        self._goal = (0.0, 0.0, 0.0)  # its last point and heading
        self.warmup()

    def reset(self) -> None:
        """Forget the previous sample's heading, driving direction, command, drift and arrival (the robot is at
        rest again)."""
        self._order.reset()
        sample.reset(self._state)
        self._reference = None

    @property
    def drift(self) -> tuple[float, float, float]:
        """The drift observer's estimate ``(bx m, by m, bth rad)`` per sample (zeros when it is off)."""
        st = self._state
        return float(st[sample.BX]), float(st[sample.BY]), float(st[sample.BTH])

    @classmethod
    def from_preset(cls, name: str, limits: Limits, sample_time: float,
                    **options: Any) -> ConstrainedController:
        """The controller with the settings of preset ``name`` (``"paper"`` or ``"tuned"``,
        :data:`boundtrack.control.presets.PRESETS`); ``options`` (any constructor option) override them."""
        return cls(limits, sample_time, **{**preset_options(name), **options})

    @classmethod
    def tuned(cls, limits: Limits, sample_time: float, **options: Any) -> ConstrainedController:
        """The tuned settings of the latest full comparison (preset ``"tuned"``: ``kv_min = 0.913,
        kw_min = 0.8474, preview = 0.8919, speed_law = "projected", direction = "reverse",
        observer = 0.1716, plan = 5.0``; docs/results.md); ``options`` override them."""
        return cls.from_preset("tuned", limits, sample_time, **options)

    def warmup(self) -> None:
        """Build the exact solver's compiled kernel (compile it, or load it from numba's disk cache: ~0.5 s the
        first time in a process, nothing afterwards) and run ``step`` on a few samples of a short reference, so
        that every call on the path of ``step`` has run before the first sample of a control loop.

        Called by the constructor; the controller's state is unchanged.
        """
        if self.method == "exact":
            exact.warmup()
        t0, lim = self.sample_time, self.limits
        ref = from_velocities((0.0, 0.0), [0.5 * lim.v_max] * 4, [0.5 * lim.w_max] * 4, t0)
        saved = (self._state.copy(), self._preview, self._reference, self._end, self._goal, self._order.state())
        self._preview = None  # the warm-up's reference is not previewed (and not kept)
        poses = ((0.0, 0.0, 0.0), (-0.1, 0.05, 0.3), (0.02, -0.02, -1.0), (0.0, 0.0, 3.0), (0.3, 0.1, 2.0))
        for _ in range(1 if self.method != "exact" else 4):  # the interpreter specialises hot code after ~8 calls
            self.reset()
            for n, pose in enumerate(poses):  # the last one past the end: the arrival
                self.step(pose, ref, n)
        state, self._preview, self._reference, self._end, self._goal, order = saved
        self._state[:] = state
        self._order.restore(order)

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """Command for sample ``n`` of ``reference`` with the robot at ``pose`` (x m, y m, theta rad).

        Up to the last sample N-1, Eq. 11 with the gains of the NLP (where the reference turns in place at the
        robot's point, ``V = 0`` and W towards its heading: status ``turn``, ``kv, kw`` NaN); past it
        (``n > N-1``, a reference whose ``end`` is ``hold``), the arrival at the last point
        (:mod:`boundtrack.control.arrival`; ``kv, kw`` NaN). :func:`boundtrack.control.sample.step` is the sample.
        """
        self._order.check(reference, n)
        check_reference(reference, self.sample_time)
        x, y, th = check_pose(pose)
        if reference is not self._reference:  # a new reference: a new arrival
            end = len(reference) - 1
            self._reference, self._end = reference, end
            self._goal = (float(reference.xy[end, 0]), float(reference.xy[end, 1]), float(reference.theta[end]))
            sample.reset_arrival(self._state)
        if n > self._end:
            reference.point(n)  # raises under the 'error' end policy
            x0 = y0 = x1 = y1 = x2 = y2 = 0.0  # not read past the end
        else:
            if self._preview is not None:
                reference = self._preview.previewed(reference)
            (x0, y0), (x1, y1), (x2, y2) = reference.window(n)
        v, w, v_cmd, w_cmd, kv, kw, code = sample.step(self._state, self._options, x, y, th, n, self._end, x0, y0,
                                                       x1, y1, x2, y2, reference.theta, self._goal, self._solver,
                                                       self.settings, reference.xy)
        return Command(v, w, v_cmd, w_cmd, kv, kw, CODES[code])


def _reference_solver(problem: GainProblem, method: str, keep_curvature: bool) -> Callable[..., tuple[Any, ...]]:
    """A scipy reference solver (``method``) of ``problem``'s settings in the exact kernel's signature."""

    def solve(x: float, y: float, th: float, x0: float, y0: float, x1: float, y1: float, x2: float, y2: float,
              th_prev: float, backward: bool, v_prev: float, w_prev: float, drift: float,
              cfg: Any) -> tuple[Any, ...]:
        p = problem.at_sample((x, y, th), ((x0, y0), (x1, y1), (x2, y2)), None if math.isnan(th_prev) else th_prev,
                              backward, float(v_prev), float(w_prev), drift)
        sol = solve_gains(p, method, keep_curvature=keep_curvature)
        return sol.kv, sol.kw, sol.v, sol.w, sol.v_cmd, sol.w_cmd, CODES.index(sol.status), sol.th_ez

    return solve


class FixedGainController:
    """The original controller of refs [1], [6] (Section 4.4): Eq. 11 with fixed ``kv``, ``kw``.

    The paper does not give its gains; ``kv = kw = 0.94`` reproduces Table I best (to 2 decimals). With
    ``limits=None`` the law's output is sent as is (status ``fixed``); with limits, it is clipped per axis
    (status ``clipped`` where it had to be) — the fixed-gain controller "with the actuators' clipping".
    """

    def __init__(
        self, limits: Limits | None | float = None, sample_time: float | None = None, /, *,
        kv: float = PAPER_FIXED_GAIN, kw: float = PAPER_FIXED_GAIN, heading_lookahead: str = "predict",
        name: str = "fixed-gain", **old: Any,
    ) -> None:
        """``(limits, sample_time)`` as every controller (``limits`` None: the law's output is sent as it is).
        The former ``FixedGainController(sample_time, limits=...)`` still works, with a ``DeprecationWarning``."""
        if sample_time is None and isinstance(limits, (int, float)) and not isinstance(limits, bool):
            warnings.warn("FixedGainController(sample_time, limits=...) is deprecated: pass (limits, sample_time) "
                          "as to every controller", DeprecationWarning, stacklevel=2)
            limits, sample_time = old.pop("limits", None), float(limits)
        else:  # by name
            limits, sample_time = old.pop("limits", limits), old.pop("sample_time", sample_time)
        if old:
            raise TypeError(f"FixedGainController: unexpected keyword {sorted(old)[0]!r}")
        if sample_time is None:
            raise TypeError("FixedGainController: missing sample_time (s)")
        if isinstance(limits, (int, float)):
            raise TypeError(f"limits: expected Limits(v_max, w_max) or None, got {limits!r}")
        GainBounds(kv_min=kv, kw_min=kw)  # validates 0 <= k <= 1
        self.sample_time = check_positive("sample_time", sample_time)
        self._order = SampleOrder()
        self.kv, self.kw = float(kv), float(kw)
        self.limits = limits
        self.heading_lookahead = _check_lookahead(heading_lookahead)
        self.name = name
        self._th_prev: float | None = None

    def reset(self) -> None:
        """Forget the previous sample's heading (before a new run)."""
        self._order.reset()
        self._th_prev = None

    def warmup(self) -> None:
        """Nothing to build ahead of the first sample."""

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """Command for sample ``n`` of ``reference`` with the robot at ``pose`` (x m, y m, theta rad)."""
        self._order.check(reference, n)
        check_reference(reference, self.sample_time)
        x, y, th = check_pose(pose)
        (x0, y0), (x1, y1), (x2, y2) = reference.window(n)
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

"""The run specification: one frozen, validated model per axis, each ``kind`` with its own options.

A :class:`RunSpec` is everything one closed-loop run needs, as plain data (it round-trips through TOML and
JSON). Each axis is a discriminated union on ``kind``: an option that does not belong to the chosen kind is an
error naming it (``controller.kv: not an option of controller kind 'constrained'``), never silently ignored.
Every kind's model also *builds* the numeric object it describes (:meth:`build`), so the model is the one
registry entry of its kind: the TOML loader, ``run``, ``reproduce`` and ``compare`` all go through it.

Defaults live with the numerics they configure (``GainBounds``, ``KanayamaGains``, ``MPCParams``, ...); the
models read them from there, so each default is written once.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from boundtrack.baselines.graceful import GracefulController, GracefulParams
from boundtrack.baselines.kanayama import KanayamaController, KanayamaGains
from boundtrack.baselines.mpc import MPCController, MPCParams
from boundtrack.baselines.mppi import MPPIController, MPPIParams
from boundtrack.baselines.nmpc import NMPCController, NMPCParams
from boundtrack.baselines.pure_pursuit import PurePursuitController, PurePursuitParams
from boundtrack.baselines.rpp import RPPController, RPPParams
from boundtrack.baselines.smoother import VelocitySmoother
from boundtrack.control import ConstrainedController, FixedGainController
from boundtrack.control.arrival import GOAL_TOLERANCE, HEADING_TOLERANCE, RESTART_TOLERANCE
from boundtrack.control.base import Controller
from boundtrack.control.presets import PRESETS
from boundtrack.control.tracker import PAPER_FIXED_GAIN
from boundtrack.core import reference as refs
from boundtrack.core.law import DIRECTIONS, LOOKAHEADS, SPEED_LAWS
from boundtrack.core.params import DEFAULT_GAINS, GainBounds, Limits
from boundtrack.core.preview import MARGIN_MAX
from boundtrack.core.reference import Reference
from boundtrack.sim.disturbance import Disturbance, GaussianNoise, ProportionalToReference, WheelSlip
from boundtrack.sim.plants import ActuatorLimits, ActuatorPlant, Plant, make_plant
from boundtrack.solvers import METHODS

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Unit = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
Point2 = tuple[Finite, Finite]
Pose3 = tuple[Finite, Finite, Finite]


class Model(BaseModel):
    """Frozen, strict about unknown keys; numbers must be finite."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, validate_default=True)


class Kind(Model):
    """One option of an axis: ``kind`` names it; subclasses add its options."""

    #: The axis this kind belongs to (``reference``, ``controller``, ...), for messages.
    axis: ClassVar[str] = ""

    @classmethod
    def kind_name(cls) -> str:
        """The value of ``kind`` that selects this model (its default, when several do)."""
        return str(cls.model_fields["kind"].default)

    @classmethod
    def kind_names(cls) -> tuple[str, ...]:
        """Every value of ``kind`` that selects this model."""
        return tuple(cls.model_fields["kind"].annotation.__args__)  # type: ignore[union-attr]

    @classmethod
    def options(cls) -> list[str]:
        """This kind's options (every field but ``kind``)."""
        return [k for k in cls.model_fields if k != "kind"]


# --- limits and metrics ----------------------------------------------------------------------------------
class LimitsSpec(Model):
    """The hard bounds of the commands: ``|V| <= v_max`` (m/s), ``|W| <= w_max`` (rad/s) (Eqs. 23-25).

    Optional robot limits: ``|dV/dt| <= a_max`` (m/s^2), ``|dW/dt| <= alpha_max`` (rad/s^2), wheel speeds
    ``|V +- W track_width/2| <= wheel_speed_max`` (m/s, m) (docs/limits.md). They time a ``path`` reference,
    are checked on every reference, are held by the MPC's QP and by the baselines' ``smoother``, are enforced
    by the ``actuator`` plant, and every run counts their violations by the sent commands (summary.json).
    """

    v_max: Positive = 0.5
    w_max: Positive = 0.45
    a_max: Positive | None = None
    alpha_max: Positive | None = None
    wheel_speed_max: Positive | None = None
    track_width: Positive | None = None

    @model_validator(mode="after")
    def _pairs(self) -> LimitsSpec:
        self.build()  # raises ValueError naming the missing one of wheel_speed_max / track_width
        return self

    def build(self) -> Limits:
        """The numeric :class:`~boundtrack.core.params.Limits`: the bounds and the robot limits that are set."""
        return Limits(self.v_max, self.w_max, self.a_max, self.alpha_max, self.wheel_speed_max, self.track_width)

    def robot_limits_given(self) -> list[str]:
        """The optional robot limits that are set."""
        return [k for k in ("a_max", "alpha_max", "wheel_speed_max", "track_width") if getattr(self, k) is not None]


class MetricsSpec(Model):
    """How a run is summarised (docs/outputs.md): convergence threshold (m); start of the steady window (s)."""

    convergence_threshold: Positive = 0.05
    steady_after: NonNegative | None = None


# --- references ------------------------------------------------------------------------------------------
class BuildContext(Model):
    """What a reference builder needs besides its own options."""

    sample_time: Positive
    limits: LimitsSpec
    start_heading: Finite | None = None  # the robot's start heading (rad); None: it starts on the reference


class SegmentsReference(Kind):
    """Eq. 12 driven by piecewise-constant ``(V m/s, W rad/s, duration s)`` segments from ``start``."""

    axis: ClassVar[str] = "reference"
    kind: Literal["segments"] = "segments"
    segments: Annotated[list[tuple[Finite, Finite, Positive]], Field(min_length=1)]
    start: Point2 = (0.0, 0.0)
    theta0: Finite = 0.0

    def build(self, ctx: BuildContext) -> Reference:
        """The sampled reference at ``ctx.sample_time``."""
        return refs.from_segments(self.start, [(v, w, d) for v, w, d in self.segments], ctx.sample_time,
                                  theta0=self.theta0)


class SquareReference(Kind):
    """A square of ``side`` m at ``speed`` m/s from ``start``, ``laps`` times (Sec. 4.1, Figs. 6-7)."""

    axis: ClassVar[str] = "reference"
    kind: Literal["square"] = "square"
    start: Point2 = (0.0, 0.0)
    side: Positive = 4.0
    speed: Positive = 0.3
    laps: Positive = 2.0
    ccw: bool = True

    def build(self, ctx: BuildContext) -> Reference:
        """The sampled reference at ``ctx.sample_time``."""
        return refs.square(self.start, self.side, self.speed, ctx.sample_time, laps=self.laps, ccw=self.ccw)


class FigureEightReference(Kind):
    """A lemniscate of ``size`` m around ``center`` at ``speed`` m/s, ``laps`` times."""

    axis: ClassVar[str] = "reference"
    kind: Literal["figure-eight"] = "figure-eight"
    center: Point2 = (0.0, 0.0)
    size: Positive = 2.0
    speed: Positive = 0.3
    laps: Positive = 1.0

    def build(self, ctx: BuildContext) -> Reference:
        """The sampled reference at ``ctx.sample_time``."""
        return refs.figure_eight(self.center, self.size, self.speed, ctx.sample_time, laps=self.laps)


class CsvReference(Kind):
    """A user's time-stamped path: CSV with columns ``t,x,y[,theta]`` (s, m, m, rad), resampled at T0.

    ``path`` is made absolute when a scenario file is loaded (relative to the file), so a resolved spec
    names the same file wherever it is rerun from.
    """

    axis: ClassVar[str] = "reference"
    kind: Literal["csv"] = "csv"
    path: Annotated[str, Field(min_length=1)]

    def build(self, ctx: BuildContext) -> Reference:
        """The sampled reference at ``ctx.sample_time``."""
        from boundtrack.io.reference_csv import read_reference_csv

        return read_reference_csv(Path(self.path), ctx.sample_time)


class PathReference(Kind):
    """A geometric path: CSV with columns ``x,y`` (m), no time, timed as the fastest reference within every limit
    of ``[limits]`` (:func:`boundtrack.core.path.from_path`; docs/paths.md). It stays within ``corner_tolerance``
    (m) of the polyline of the points: ``corners = "blend"`` rounds each corner inside it, ``"stop"`` stops at
    each corner and turns in place. ``smoothing``: none (the points are the path), ``"auto"`` or the noise's
    standard deviation in m (noisy points). A robot that starts with another heading turns in place first."""

    axis: ClassVar[str] = "reference"
    kind: Literal["path"] = "path"
    path: Annotated[str, Field(min_length=1)]
    corners: Literal["blend", "stop"] = "blend"
    corner_tolerance: Positive = 0.05
    smoothing: Literal["auto"] | Finite | None = None

    @field_validator("smoothing")
    @classmethod
    def _smoothing(cls, v: str | float | None) -> str | float | None:
        if isinstance(v, float) and v < 0:
            raise ValueError("must be >= 0 m (the points' noise), 'auto' or absent")
        return v

    def build(self, ctx: BuildContext) -> Reference:
        """The timed reference at ``ctx.sample_time``."""
        from boundtrack.core.path import from_path
        from boundtrack.io.reference_csv import read_path_csv

        xy = read_path_csv(Path(self.path))
        try:
            return from_path(xy, ctx.sample_time, ctx.limits.build(), corners=self.corners,
                             corner_tolerance=self.corner_tolerance, smoothing=self.smoothing,
                             start_heading=ctx.start_heading)
        except ValueError as exc:
            raise ValueError(f"{self.path}: {exc}") from None


class BagReference(Kind):
    """A reference recorded in a ROS 2 bag (extra ``bags``): ``topic`` of nav_msgs/Odometry or
    geometry_msgs/PoseStamped (timed by header.stamp, resampled at T0) or nav_msgs/Path (untimed; timed by
    :func:`boundtrack.core.path.from_path` within ``[limits]``). ``topic`` None: the bag's only reference
    topic. See docs/ros2.md."""

    axis: ClassVar[str] = "reference"
    kind: Literal["bag"] = "bag"
    path: Annotated[str, Field(min_length=1)]
    topic: str | None = None

    def build(self, ctx: BuildContext) -> Reference:
        """The sampled reference at ``ctx.sample_time``."""
        from boundtrack.io.bags import read_reference_bag  # optional extra: imported when used

        return read_reference_bag(Path(self.path), self.topic, ctx.sample_time, limits=ctx.limits.build())


class RandomReference(Kind):
    """A seeded random smooth reference (:func:`boundtrack.core.reference.random_smooth`).

    The generator is ``default_rng(SeedSequence(seed, spawn_key=(index,)))``, i.e. child ``index`` of
    ``SeedSequence(seed).spawn(...)``. From it are drawn, in order: the distance ``U(0.2, 1)`` m and bearing
    ``U(-pi, pi)`` of the first point from the origin, the initial heading ``U(-pi, pi)``, then the
    velocities. The velocities stay inside the run's limits with margin.
    """

    axis: ClassVar[str] = "reference"
    kind: Literal["random"] = "random"
    seed: Annotated[int, Field(ge=0)]
    index: Annotated[int, Field(ge=0)] = 0
    duration: Positive = 60.0

    def build(self, ctx: BuildContext) -> Reference:
        """The sampled reference at ``ctx.sample_time``."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(self.index,)))
        dist = rng.uniform(0.2, 1.0)
        bearing = rng.uniform(-np.pi, np.pi)
        theta0 = float(rng.uniform(-np.pi, np.pi))
        return refs.random_smooth(rng, ctx.limits.build().bounds(), ctx.sample_time, self.duration,
                                  start=(dist * math.cos(bearing), dist * math.sin(bearing)), theta0=theta0)


ReferenceSpec = Annotated[
    SegmentsReference | SquareReference | FigureEightReference | CsvReference | PathReference | BagReference
    | RandomReference,
    Field(discriminator="kind"),
]


# --- controllers -----------------------------------------------------------------------------------------
Lookahead = Literal["predict", "previous", "same"]
Method = Literal["exact", "slsqp", "trust-constr"]
assert set(Lookahead.__args__) == set(LOOKAHEADS) and set(Method.__args__) == set(METHODS)  # type: ignore[attr-defined]
SpeedLawName = Literal["paper", "projected"]
DirectionName = Literal["forward", "reverse"]
assert set(SpeedLawName.__args__) == set(SPEED_LAWS) and set(DirectionName.__args__) == set(DIRECTIONS)  # type: ignore[attr-defined]


class ConstrainedSpec(Kind):
    """The paper's controller: Eq. 11 with (kv, kw) re-chosen every sample by the NLP of Sec. 3.2.

    ``kv_min..kv_max``, ``kw_min..kw_max``: the gain intervals of Eqs. 23-24 (paper: 0.92, 0.94, 1, 1).
    ``method``: the NLP solver; ``heading_lookahead``: how Eq. 11's th_ez(n+1) is formed (docs/design.md);
    ``keep_curvature``: on an infeasible sample, scale V with the saturated W.
    ``preview`` (beyond the paper; None: off; at most 2): track the reference averaged over time around its
    corners, with turns at ``preview * w_max`` (:func:`boundtrack.core.preview.corner_preview`), so the robot
    starts turning before a corner instead of looping after it.
    ``speed_law`` (beyond the paper): ``paper`` (Eq. 11, V = |Delta|/T0) or ``projected`` (Eq. 7,
    V = Delta . (cos th, sin th)/T0, slower while the heading is wrong); ``direction``: ``forward``
    (V in [0, v_max]) or ``reverse`` (V in [-v_max, v_max], backwards while the reference is behind the robot).
    See ``docs/speed-laws.md``.
    ``observer`` (beyond the paper; 0: off): gain in [0, 1) of the drift observer, the law's integral action
    (:class:`boundtrack.control.observer.DriftObserver`).
    ``plan`` (beyond the paper; s, 0: off): while the robot is more than 2 cm from the reference, choose the
    floor ``kv_min`` at every sample among the configured one, 0.7 and 0.5 by a rollout of the law over this
    window (:func:`boundtrack.control.sample.plan_floor`; docs/plan.md).
    ``goal_tolerance`` (m), ``restart_tolerance`` (m), ``goal_heading``, ``heading_tolerance`` (rad): the
    arrival past the reference's last sample (:mod:`boundtrack.control.arrival`): at rest, ``V = W = 0``,
    within ``goal_tolerance`` of the last point until pushed beyond ``restart_tolerance``; with
    ``goal_heading``, turned in place to the last heading first.
    ``preset``: ``paper`` or ``tuned`` (:data:`boundtrack.control.presets.PRESETS`) fills in the options it
    names that the section does not set (the section's own values win); None: none.
    """

    axis: ClassVar[str] = "controller"
    kind: Literal["constrained"] = "constrained"
    kv_min: Unit = DEFAULT_GAINS.kv_min
    kw_min: Unit = DEFAULT_GAINS.kw_min
    kv_max: Unit = DEFAULT_GAINS.kv_max
    kw_max: Unit = DEFAULT_GAINS.kw_max
    method: Method = "exact"
    heading_lookahead: Lookahead = "predict"
    keep_curvature: bool = False
    preview: Annotated[float, Field(gt=0.0, le=MARGIN_MAX)] | None = None
    speed_law: SpeedLawName = "paper"
    direction: DirectionName = "forward"
    observer: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    plan: Annotated[float, Field(ge=0.0, le=60.0)] = 0.0
    goal_tolerance: Positive = GOAL_TOLERANCE
    restart_tolerance: Positive = RESTART_TOLERANCE
    goal_heading: bool = False
    heading_tolerance: Annotated[float, Field(gt=0.0, lt=math.pi)] = HEADING_TOLERANCE
    preset: Literal["paper", "tuned"] | None = None

    #: The options a preset sets (every preset sets the same ones).
    PRESET_OPTIONS: ClassVar[frozenset[str]] = frozenset(k for p in PRESETS.values() for k in p)

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("preset"), str) and data["preset"] in PRESETS:
            data = {**PRESETS[data["preset"]], **data}
        return data

    @model_validator(mode="after")
    def _ordered(self) -> ConstrainedSpec:
        if self.restart_tolerance <= self.goal_tolerance:
            raise ValueError(f"restart_tolerance: must be > goal_tolerance ({self.goal_tolerance} m), got "
                             f"{self.restart_tolerance}")
        self.gains()  # raises ValueError naming the inverted bound
        if self.plan > 0.0 and self.method != "exact":
            raise ValueError(f"plan: needs method 'exact' (the rollouts run its kernel), got method {self.method!r}")
        return self

    def gains(self) -> GainBounds:
        """The gain intervals as :class:`~boundtrack.core.params.GainBounds`."""
        return GainBounds(self.kv_min, self.kw_min, self.kv_max, self.kw_max)

    def build(self, limits: Limits, sample_time: float, name: str = "boundtrack") -> Controller:
        """The controller for ``limits`` (bounds and robot limits) at T0 = ``sample_time`` s; the robot limits
        are held in the NLP too."""
        options = self.model_dump(exclude={"kind", "preset"})  # the constructor's options, by the same names
        return ConstrainedController(limits, sample_time, name=name, **options)


LimitMode = Literal["clip", "scale"]


def _smoothed(ctl: Controller, smoother: bool, limits: Limits) -> Controller:
    """``ctl`` followed by the velocity smoother (clip, rate-limit, wheel scaling) when ``smoother``."""
    if not smoother:
        return ctl
    return VelocitySmoother(ctl, limits)


class FixedSpec(Kind):
    """The original law of refs [1], [6] with fixed gains (Sec. 4.4); ``limit_mode``: ``none`` sends the law's
    output as is (the paper's Fig. 13a), ``clip`` saturates each axis at the bounds. ``smoother``: then pass the
    command through the velocity smoother (clip, rate-limit to a_max/alpha_max, scale to wheel_speed_max;
    docs/limits.md), as a Nav2 velocity_smoother after the controller."""

    axis: ClassVar[str] = "controller"
    kind: Literal["fixed"] = "fixed"
    kv: Unit = PAPER_FIXED_GAIN
    kw: Unit = PAPER_FIXED_GAIN
    heading_lookahead: Lookahead = "predict"
    limit_mode: Literal["none", "clip"] = "none"
    smoother: bool = False

    def build(self, limits: Limits, sample_time: float, name: str = "fixed-gain") -> Controller:
        """The controller for ``limits`` (bounds and robot limits) at T0 = ``sample_time`` s; the robot limits
        are its smoother's."""
        ctl = FixedGainController(limits if self.limit_mode == "clip" else None, sample_time, kv=self.kv,
                                  kw=self.kw, heading_lookahead=self.heading_lookahead, name=name)
        return _smoothed(ctl, self.smoother, limits)


_KG, _MP, _PP = KanayamaGains(), MPCParams(), PurePursuitParams()


class KanayamaSpec(Kind):
    """Kanayama et al. 1990; ``limit_mode``: ``clip`` each axis or ``scale`` both by one factor; ``smoother``:
    then the velocity smoother (as :class:`FixedSpec`)."""

    axis: ClassVar[str] = "controller"
    kind: Literal["kanayama"] = "kanayama"
    kx: Positive = _KG.kx
    ky: Positive = _KG.ky
    kth: Positive = _KG.kth
    limit_mode: LimitMode = "clip"
    smoother: bool = False

    def build(self, limits: Limits, sample_time: float, name: str = "kanayama") -> Controller:
        """The controller for ``limits`` (bounds and robot limits) at T0 = ``sample_time`` s; the robot limits
        are its smoother's."""
        ctl = KanayamaController(limits, sample_time, gains=KanayamaGains(self.kx, self.ky, self.kth),
                                 limit_mode=self.limit_mode, name=name)
        return _smoothed(ctl, self.smoother, limits)


class MPCSpec(Kind):
    """Linear tracking-error MPC (Klancar & Skrjanc 2007), the limits as hard QP constraints (OSQP), the robot
    limits of ``[limits]`` (a_max, alpha_max, wheel_speed_max) included when given."""

    axis: ClassVar[str] = "controller"
    kind: Literal["mpc"] = "mpc"
    horizon: Annotated[int, Field(ge=1)] = _MP.horizon
    q_x: NonNegative = _MP.q_x
    q_y: NonNegative = _MP.q_y
    q_th: NonNegative = _MP.q_th
    r_v: Positive = _MP.r_v
    r_w: Positive = _MP.r_w
    terminal: NonNegative = _MP.terminal
    eps: Positive = _MP.eps
    max_iter: Annotated[int, Field(ge=1)] = _MP.max_iter

    def build(self, limits: Limits, sample_time: float, name: str = "mpc") -> Controller:
        """The controller for ``limits`` (bounds and robot limits) at T0 = ``sample_time`` s; its QP holds
        the robot limits too."""
        params = MPCParams(**self.model_dump(exclude={"kind"}))
        return MPCController(limits, sample_time, params=params, name=name)


class PurePursuitSpec(Kind):
    """Pure pursuit (Coulter 1992) on the timed reference; ``limit_mode``: ``scale`` or ``clip``; ``smoother``:
    then the velocity smoother (as :class:`FixedSpec`)."""

    axis: ClassVar[str] = "controller"
    kind: Literal["pure-pursuit"] = "pure-pursuit"
    lookahead_time: Positive = _PP.lookahead_time
    speed_gain: Positive = _PP.speed_gain
    limit_mode: LimitMode = "scale"
    smoother: bool = False

    def build(self, limits: Limits, sample_time: float, name: str = "pure-pursuit") -> Controller:
        """The controller for ``limits`` (bounds and robot limits) at T0 = ``sample_time`` s; the robot limits
        are its smoother's."""
        params = PurePursuitParams(self.lookahead_time, self.speed_gain)
        ctl = PurePursuitController(limits, sample_time, params=params, limit_mode=self.limit_mode, name=name)
        return _smoothed(ctl, self.smoother, limits)


_NM, _MI, _RP, _GR = NMPCParams(), MPPIParams(), RPPParams(), GracefulParams()
PositiveInt = Annotated[int, Field(ge=1)]


class NMPCSpec(Kind):
    """Nonlinear MPC on the exact unicycle, cost the IAE's integrand (a smoothed |e|) plus small weights on the
    command's change, every limit of ``[limits]`` a hard constraint (CasADi / IPOPT, extra ``optimal``)."""

    axis: ClassVar[str] = "controller"
    kind: Literal["nmpc"] = "nmpc"
    horizon: PositiveInt = _NM.horizon
    smoothing: Positive = _NM.smoothing
    r_v: NonNegative = _NM.r_v
    r_w: NonNegative = _NM.r_w
    max_iter: PositiveInt = _NM.max_iter
    tol: Positive = _NM.tol

    def build(self, limits: Limits, sample_time: float, name: str = "nmpc") -> Controller:
        """The controller for ``limits`` (bounds and robot limits) at T0 = ``sample_time`` s; the robot limits
        are hard constraints too."""
        return NMPCController(limits, sample_time, params=NMPCParams(**self.model_dump(exclude={"kind"})),
                              name=name)


class MPPISpec(Kind):
    """MPPI as in Nav2's ``nav2_mppi_controller`` (sampled sequences, critics, softmax, Savitzky-Golay, clip
    after the optimisation), Nav2's defaults; ``seed`` seeds its noise; ``smoother``: then the velocity
    smoother (as :class:`FixedSpec`)."""

    axis: ClassVar[str] = "controller"
    kind: Literal["mppi"] = "mppi"
    batch_size: PositiveInt = _MI.batch_size
    time_steps: Annotated[int, Field(ge=2)] = _MI.time_steps
    model_dt: Positive = _MI.model_dt
    iteration_count: PositiveInt = _MI.iteration_count
    temperature: Positive = _MI.temperature
    gamma: NonNegative = _MI.gamma
    vx_std: Positive = _MI.vx_std
    wz_std: Positive = _MI.wz_std
    ax_max: Positive = _MI.ax_max
    az_max: Positive = _MI.az_max
    reverse: bool = _MI.reverse
    regenerate_noises: bool = _MI.regenerate_noises
    constraint_weight: NonNegative = _MI.constraint_weight
    goal_weight: NonNegative = _MI.goal_weight
    goal_threshold: Positive = _MI.goal_threshold
    path_align_weight: NonNegative = _MI.path_align_weight
    path_follow_weight: NonNegative = _MI.path_follow_weight
    follow_offset: PositiveInt = _MI.follow_offset
    prefer_forward_weight: NonNegative = _MI.prefer_forward_weight
    tracking_weight: NonNegative = _MI.tracking_weight
    point_step: PositiveInt = _MI.point_step
    seed: Annotated[int, Field(ge=0)] = _MI.seed
    smoother: bool = False

    def build(self, limits: Limits, sample_time: float, name: str = "mppi") -> Controller:
        """The controller for ``limits`` (bounds and robot limits) at T0 = ``sample_time`` s; the robot limits
        give its accelerations and its smoother's limits."""
        params = MPPIParams(**self.model_dump(exclude={"kind", "smoother"}))
        ctl = MPPIController(limits, sample_time, params=params, name=name)
        return _smoothed(ctl, self.smoother, limits)


class RPPSpec(Kind):
    """Regulated Pure Pursuit as in Nav2 (velocity-scaled look-ahead, curvature and approach regulation, rotate
    to heading; ``dynamic_window``: its acceleration-limited variant), on the timed reference; ``smoother``:
    then the velocity smoother (as :class:`FixedSpec`)."""

    axis: ClassVar[str] = "controller"
    kind: Literal["rpp"] = "rpp"
    lookahead_dist: Positive = _RP.lookahead_dist
    min_lookahead_dist: Positive = _RP.min_lookahead_dist
    max_lookahead_dist: Positive = _RP.max_lookahead_dist
    lookahead_time: Positive = _RP.lookahead_time
    velocity_scaled: bool = _RP.velocity_scaled
    min_radius: Positive = _RP.min_radius
    min_speed: NonNegative = _RP.min_speed
    approach_dist: Positive = _RP.approach_dist
    min_approach_speed: NonNegative = _RP.min_approach_speed
    rotate_to_heading: bool = _RP.rotate_to_heading
    rotate_min_angle: Positive = _RP.rotate_min_angle
    rotate_speed: Positive = _RP.rotate_speed
    max_linear_accel: Positive = _RP.max_linear_accel
    max_angular_accel: Positive = _RP.max_angular_accel
    dynamic_window: bool = _RP.dynamic_window
    speed_gain: NonNegative = _RP.speed_gain
    smoother: bool = False

    @model_validator(mode="after")
    def _ordered(self) -> RPPSpec:
        self.params()  # raises ValueError naming the inverted look-ahead bound
        return self

    def params(self) -> RPPParams:
        """The numeric :class:`~boundtrack.baselines.rpp.RPPParams`."""
        return RPPParams(**self.model_dump(exclude={"kind", "smoother"}))

    def build(self, limits: Limits, sample_time: float, name: str = "rpp") -> Controller:
        """The controller for ``limits`` (bounds and robot limits) at T0 = ``sample_time`` s; the robot limits
        give its accelerations and its smoother's limits."""
        ctl = RPPController(limits, sample_time, params=self.params(), name=name)
        return _smoothed(ctl, self.smoother, limits)


class GracefulSpec(Kind):
    """Nav2's Graceful controller (Park & Kuipers 2011 smooth control law, speed
    ``v_max / (1 + beta |kappa|^lambda_)``, its explicit limit rule) on the timed reference; ``smoother``: then
    the velocity smoother (as :class:`FixedSpec`)."""

    axis: ClassVar[str] = "controller"
    kind: Literal["graceful"] = "graceful"
    k_phi: Positive = _GR.k_phi
    k_delta: Positive = _GR.k_delta
    beta: NonNegative = _GR.beta
    lambda_: Positive = _GR.lambda_
    v_linear_min: NonNegative = _GR.v_linear_min
    slowdown_radius: Positive = _GR.slowdown_radius
    deceleration_max: Positive = _GR.deceleration_max
    min_lookahead: Positive = _GR.min_lookahead
    max_lookahead: Positive = _GR.max_lookahead
    initial_rotation: bool = _GR.initial_rotation
    initial_rotation_tolerance: Positive = _GR.initial_rotation_tolerance
    rotation_scaling_factor: Positive = _GR.rotation_scaling_factor
    v_angular_min_in_place: NonNegative = _GR.v_angular_min_in_place
    speed_gain: NonNegative = _GR.speed_gain
    smoother: bool = False

    @model_validator(mode="after")
    def _ordered(self) -> GracefulSpec:
        self.params()  # raises ValueError naming the inverted look-ahead bound
        return self

    def params(self) -> GracefulParams:
        """The numeric :class:`~boundtrack.baselines.graceful.GracefulParams`."""
        return GracefulParams(**self.model_dump(exclude={"kind", "smoother"}))

    def build(self, limits: Limits, sample_time: float, name: str = "graceful") -> Controller:
        """The controller for ``limits`` (bounds and robot limits) at T0 = ``sample_time`` s; the robot limits
        are its smoother's."""
        ctl = GracefulController(limits, sample_time, params=self.params(), name=name)
        return _smoothed(ctl, self.smoother, limits)


ControllerSpec = Annotated[
    ConstrainedSpec | FixedSpec | KanayamaSpec | MPCSpec | PurePursuitSpec | NMPCSpec | MPPISpec | RPPSpec
    | GracefulSpec,
    Field(discriminator="kind"),
]


# --- plants and disturbances -----------------------------------------------------------------------------
BasePlantKind = Literal["euler", "arc", "pioneer", "pioneer-p3dx"]


class _PlantKind(Kind):
    """What every plant kind has: optional actuator clipping of what is applied (m/s, rad/s)."""

    axis: ClassVar[str] = "plant"
    actuator_v_max: Positive | None = None
    actuator_w_max: Positive | None = None

    def actuator(self) -> ActuatorLimits | None:
        """The actuator clipping of what the plant applies, or None."""
        if self.actuator_v_max is None and self.actuator_w_max is None:
            return None
        return ActuatorLimits(self.actuator_v_max if self.actuator_v_max is not None else math.inf,
                              self.actuator_w_max if self.actuator_w_max is not None else math.inf)


class ModelPlantSpec(_PlantKind):
    """The simulated robot: ``euler`` (Eq. 2), ``arc`` (exact Eq. 1), ``pioneer`` (3-DX with laser),
    ``pioneer-p3dx``; optional actuator clipping of what is applied (m/s, rad/s)."""

    kind: BasePlantKind = "arc"

    def build(self, sample_time: float, limits: LimitsSpec | None = None) -> Plant:
        """The plant at T0 = ``sample_time`` s (``limits`` is not used by these kinds)."""
        return make_plant(self.kind, sample_time)


class ActuatorPlantSpec(_PlantKind):
    """``base`` driven through actuators that enforce the robot limits of ``[limits]`` whatever the controller
    sends: wheel speeds scaled to ``wheel_speed_max`` (curvature kept), accelerations ramped to ``a_max``,
    ``alpha_max`` from the command applied before (:class:`~boundtrack.sim.plants.ActuatorPlant`;
    docs/limits.md). ``v_applied, w_applied`` of timeseries.csv log what it applied."""

    kind: Literal["actuator"] = "actuator"
    base: BasePlantKind = "arc"

    def build(self, sample_time: float, limits: LimitsSpec | None = None) -> Plant:
        """The plant at T0 = ``sample_time`` s enforcing the robot limits of ``limits``."""
        if limits is None or not limits.robot_limits_given():
            raise ValueError("plant.kind: 'actuator' enforces [limits] a_max, alpha_max, wheel_speed_max; "
                             "none is set")
        return ActuatorPlant(make_plant(self.base, sample_time), limits.build())


PlantSpec = Annotated[ModelPlantSpec | ActuatorPlantSpec, Field(discriminator="kind")]


class NoDisturbance(Kind):
    """No disturbance."""

    axis: ClassVar[str] = "disturbance"
    kind: Literal["none"] = "none"

    def build(self, rng: np.random.Generator) -> Disturbance | None:
        """The disturbance (None for none); ``rng`` is the run's generator."""
        return None


class Eq26Disturbance(Kind):
    """Eq. 26: the plant applies ``V - factor Vd``, ``W - factor Wd`` (Sec. 4.2)."""

    axis: ClassVar[str] = "disturbance"
    kind: Literal["eq26"] = "eq26"
    factor: Finite = 0.1

    def build(self, rng: np.random.Generator) -> Disturbance | None:
        """The disturbance (None for none); ``rng`` is the run's generator."""
        return ProportionalToReference(self.factor)


class GaussianDisturbance(Kind):
    """Additive white noise ``N(bias, sigma^2)`` on V (m/s) and W (rad/s), from the run's seeded generator."""

    axis: ClassVar[str] = "disturbance"
    kind: Literal["gaussian"] = "gaussian"
    sigma_v: NonNegative = 0.02
    sigma_w: NonNegative = 0.02
    bias_v: Finite = 0.0
    bias_w: Finite = 0.0

    def build(self, rng: np.random.Generator) -> Disturbance | None:
        """The disturbance (None for none); ``rng`` is the run's generator."""
        return GaussianNoise(self.sigma_v, self.sigma_w, rng, self.bias_v, self.bias_w)


class SlipDisturbance(Kind):
    """Multiplicative slip: the plant applies ``(1 - slip_v) V``, ``(1 - slip_w) W``."""

    axis: ClassVar[str] = "disturbance"
    kind: Literal["slip"] = "slip"
    slip_v: Finite = 0.05
    slip_w: Finite = 0.05

    def build(self, rng: np.random.Generator) -> Disturbance | None:
        """The disturbance (None for none); ``rng`` is the run's generator."""
        return WheelSlip(self.slip_v, self.slip_w)


DisturbanceSpec = Annotated[
    NoDisturbance | Eq26Disturbance | GaussianDisturbance | SlipDisturbance, Field(discriminator="kind")
]

#: The default kind of each axis whose section may omit ``kind``.
DEFAULT_KINDS: dict[str, str] = {"reference": "segments", "controller": "constrained", "disturbance": "none",
                                 "plant": "arc"}


# --- the run ---------------------------------------------------------------------------------------------
class RunOptions(Model):
    """How long the run goes on: ``hold_after`` (s) past the reference's last sample, the reference holding its
    last point (0: the run ends at the last sample). Shows what a robot does after the end (the controller's
    arrival). ``strict_reference``: refuse a reference that asks more than ``[limits]`` allow, rather than track
    it with bounded commands."""

    hold_after: NonNegative = 0.0
    strict_reference: bool = False

    def steps(self, reference: Reference) -> int:
        """The run's number of samples: the reference's, plus ``hold_after`` s of held last point."""
        return len(reference) + int(round(self.hold_after / reference.sample_time))


class RunSpec(Model):
    """Everything one run needs (see docs/spec.md).

    ``start``: the robot's pose ``(x m, y m, theta rad)`` at n = 0, or ``"reference"``: on the reference's first
    point, with its heading. ``seed`` seeds the run's one random generator (``numpy.random.default_rng``).
    ``sample_time``: T0 in s. A reference that asks more than ``[limits]`` allow is tracked with bounded commands
    (the controller's job), with its violations in the run's summary (``[run] strict_reference`` refuses it
    instead); ``allow_infeasible_reference``: track it without the command line's warning (a reference known to
    ask too much, like Section 4.1's square). ``run``: how long the run goes on past the reference's end, and
    whether it refuses a reference that asks too much (:class:`RunOptions`)."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[^/\\]+$")] = "run"
    description: str = ""
    sample_time: Positive = 0.1
    start: Pose3 | Literal["reference"] = (0.0, 0.0, 0.0)
    seed: Annotated[int, Field(ge=0)] = 0
    limits: LimitsSpec = LimitsSpec()
    reference: ReferenceSpec
    controller: ControllerSpec = ConstrainedSpec()
    plant: PlantSpec = ModelPlantSpec()
    disturbance: DisturbanceSpec = NoDisturbance()
    metrics: MetricsSpec = MetricsSpec()
    run: RunOptions = RunOptions()
    allow_infeasible_reference: bool = False

    @model_validator(mode="before")
    @classmethod
    def _default_kinds(cls, data: Any) -> Any:
        if isinstance(data, dict):
            data = dict(data)
            for axis, kind in DEFAULT_KINDS.items():
                sec = data.get(axis)
                if isinstance(sec, dict) and "kind" not in sec:
                    data[axis] = {"kind": kind, **sec}
        return data

    @model_validator(mode="after")
    def _actuator_needs_limits(self) -> RunSpec:
        if self.plant.kind == "actuator" and not self.limits.robot_limits_given():
            raise ValueError("plant.kind: 'actuator' enforces [limits] a_max, alpha_max, wheel_speed_max; "
                             "none is set")
        return self

    @model_validator(mode="after")
    def _strict_or_allowed(self) -> RunSpec:
        if self.run.strict_reference and self.allow_infeasible_reference:
            raise ValueError("run.strict_reference: refuses what allow_infeasible_reference accepts; give one of them")
        return self

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if v.strip() in ("", ".", ".."):
            raise ValueError("expected a run name (a folder name)")
        return v

    # -- builders ---------------------------------------------------------------------------------------
    def context(self) -> BuildContext:
        """What the reference builders need: T0 and the limits."""
        heading = None if self.start == "reference" else float(self.start[2])
        return BuildContext(sample_time=self.sample_time, limits=self.limits, start_heading=heading)

    def build_reference(self) -> Reference:
        """The sampled reference. One that asks more than the limits allow (speed, turn rate and the optional
        robot limits: :meth:`Reference.first_violation`) is returned all the same, to be tracked with bounded
        commands (:meth:`Reference.violations` says by how much), unless ``[run] strict_reference`` refuses it."""
        ref = self.reference.build(self.context())
        if self.run.strict_reference:
            bad = ref.first_violation(self.limits.build())
            if bad is not None:
                raise ValueError(f"{bad} (refused: run.strict_reference)")
        return ref

    def build_controller(self, name: str | None = None) -> Controller:
        """The controller, called ``name`` (default: its kind's usual name)."""
        c = self.controller
        if name is None:
            return c.build(self.limits.build(), self.sample_time)
        return c.build(self.limits.build(), self.sample_time, name)

    def build_plant(self) -> Plant:
        """The plant at this spec's T0 (an ``actuator`` plant enforces the robot limits of ``[limits]``)."""
        return self.plant.build(self.sample_time, self.limits)

    def rng(self) -> np.random.Generator:
        """The run's one random generator, seeded here at the edge."""
        return np.random.default_rng(self.seed)

    def resolved_start(self, reference: Reference) -> tuple[float, float, float]:
        """The robot's start pose (x m, y m, theta rad); ``"reference"``: its first point and heading."""
        if self.start != "reference":
            return (float(self.start[0]), float(self.start[1]), float(self.start[2]))
        return float(reference.xy[0, 0]), float(reference.xy[0, 1]), float(reference.theta[0])


#: The axes whose sections are tagged unions, with their member models, in documentation order.
AXES: dict[str, tuple[type[Kind], ...]] = {
    "reference": (SegmentsReference, SquareReference, FigureEightReference, CsvReference, PathReference,
                  BagReference, RandomReference),
    "controller": (ConstrainedSpec, FixedSpec, KanayamaSpec, MPCSpec, PurePursuitSpec, NMPCSpec, MPPISpec, RPPSpec,
                   GracefulSpec),
    "disturbance": (NoDisturbance, Eq26Disturbance, GaussianDisturbance, SlipDisturbance),
    "plant": (ModelPlantSpec, ActuatorPlantSpec),
}


def kinds(axis: str) -> tuple[str, ...]:
    """The kind names of ``axis`` (``reference``, ``controller``, ``disturbance``, ``plant``)."""
    return tuple(k for m in AXES[axis] for k in m.kind_names())


def kind_model(axis: str, kind: str) -> type[Kind]:
    """The model of ``kind`` on ``axis``; ValueError naming the axis otherwise."""
    for m in AXES[axis]:
        if kind in m.kind_names():
            return m
    raise ValueError(f"{axis}.kind: expected one of {', '.join(kinds(axis))}, got {kind!r}")

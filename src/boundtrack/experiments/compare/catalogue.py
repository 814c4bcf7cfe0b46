"""What the comparison runs: its scenarios (run specifications with a group) and its line-up of controllers.

Scenarios (:func:`scenario_catalogue`): the paper's six (Sections 4.1-4.4); ``figure-eight``; two starts 3 m from the
reference with the heading reversed; ``random-01..`` seeded random smooth references that respect the limits
(reference kind ``random``); the ``limits`` group (:func:`limited_scenarios`): a Pioneer 3-DX's acceleration
and wheel-speed limits on the ``actuator`` plant, and Section 4.4 with acceleration and wheel-speed
limits; and any scenario file or reference CSV a user names. ``paper-4.2-disturbance`` is
``paper-4.1-line-circle`` with Eq. 26, and ``paper-4.4-fixed`` is ``paper-4.4-nlp`` run by the fixed-gain
controller; since the disturbance and the controller are axes of the comparison here, each is skipped when its
twin is selected too (noted in the report).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from boundtrack.control.base import Controller
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference
from boundtrack.spec import (
    PAPER_SCENARIOS,
    ConstrainedSpec,
    ControllerSpec,
    FixedSpec,
    GracefulSpec,
    KanayamaSpec,
    MPCSpec,
    MPPISpec,
    NMPCSpec,
    PurePursuitSpec,
    RPPSpec,
    RunSpec,
    load_spec,
    spec_from_dict,
    with_changes,
)

#: Root seed of the evaluation set's random references (numpy SeedSequence entropy).
EVAL_SEED = 20_240_401
#: Root seed of the tuning set and of the random search: different from EVAL_SEED, so the sets are disjoint.
TUNING_SEED = 19_900_513
#: Random references in the evaluation set (``--quick``: QUICK_RANDOM_COUNT) and in the tuning set.
RANDOM_COUNT = 10
QUICK_RANDOM_COUNT = 2
TUNING_RANDOM_COUNT = 4
#: The tuning set's polygon with corners (:func:`corner_scenario`): sides, their length (m) and the speed range.
CORNER_SIDES = 8
CORNER_SIDE_RANGE: tuple[float, float] = (1.5, 3.5)
CORNER_SPEED_RANGE: tuple[float, float] = (0.2, 0.4)
#: The range of its turns at the corners (deg), each to the left or the right.
CORNER_TURN_RANGE: tuple[float, float] = (45.0, 150.0)

GROUPS: tuple[str, ...] = ("paper", "extra", "far", "random", "limits", "user")

#: A Pioneer 3-DX's limits (docs/limits.md, with their sources): |V| <= 0.75 m/s (its usual operating speed;
#: top speed 1.2 m/s), |W| <= 300 deg/s, translational acceleration 300 mm/s^2 and rotational 100 deg/s^2 (the
#: controller's FLASH defaults), each wheel at most its 1.2 m/s top speed, wheels 0.33 m apart.
P3DX_LIMITS: dict[str, float] = {"v_max": 0.75, "w_max": 5.236, "a_max": 0.3, "alpha_max": 1.745,
                                 "wheel_speed_max": 1.2, "track_width": 0.33}
#: Acceleration and wheel-speed limits for Section 4.4 (a = 0.5 m/s^2, alpha = 1.5 rad/s^2, wheels 0.6 m/s) on the
#: paper's bounds, with the Pioneer's track width.
SEC44_ROBOT_LIMITS: dict[str, float] = {"v_max": 0.5, "w_max": 0.45, "a_max": 0.5, "alpha_max": 1.5,
                                   "wheel_speed_max": 0.6, "track_width": 0.33}

#: What ``--quick`` runs when no scenario is named: one short random reference (30 s in quick mode).
QUICK_SCENARIOS: tuple[str, ...] = ("random-01",)

#: The scenarios whose paths are drawn side by side (``figures/paths-square-reversed.png``): the square of
#: Sec. 4.1 and a reversed start (robot 3 m behind pd(0), facing away from it).
HIGHLIGHTS: tuple[str, ...] = ("paper-4.1-square", "far-figure-eight")


#: The controllers of the comparison, by the name the report uses, in report order.
LINEUP: dict[str, ControllerSpec] = {
    "boundtrack-paper": ConstrainedSpec(),
    # Tuned over its options with the floor planning on (a 5 s window) in every candidate.
    "boundtrack": ConstrainedSpec(plan=5.0),
    "fixed-clipped": FixedSpec(limit_mode="clip"),
    "kanayama-clip": KanayamaSpec(limit_mode="clip"),
    "kanayama-scale": KanayamaSpec(limit_mode="scale"),
    "mpc": MPCSpec(),
    "nmpc": NMPCSpec(),
    "mppi": MPPISpec(),
    "pure-pursuit": PurePursuitSpec(),
    "rpp": RPPSpec(),
    "graceful": GracefulSpec(),
    "fixed": FixedSpec(limit_mode="none"),
}
CONTROLLERS: tuple[str, ...] = tuple(LINEUP)
#: What ``--quick`` changes in the costliest controllers, to keep a quick comparison quick (said in
#: comparison.md and tuning.json): MPPI with 500 sampled sequences instead of Nav2's 2000.
QUICK_OPTIONS: dict[str, dict[str, Any]] = {"mppi": {"batch_size": 500}}

DESCRIPTIONS: dict[str, str] = {
    "boundtrack-paper": "Eq. 11 with gains chosen each sample by the NLP of Sec. 3.2, the paper's settings",
    "boundtrack": ("the same NLP tracker with the floor planning (5 s rollouts), its options (gain intervals, "
                   "corner preview, speed law, direction, observer) tuned like every baseline"),
    "fixed-clipped": "the paper's original fixed-gain law (refs [1], [6]), commands clipped per axis",
    "kanayama-clip": "Kanayama et al. 1990, commands clipped per axis",
    "kanayama-scale": "Kanayama et al. 1990, v and w scaled by one factor (curvature kept)",
    "mpc": "linear tracking-error MPC after Klancar & Skrjanc 2007, limits as hard QP constraints (OSQP)",
    "nmpc": ("nonlinear MPC on the exact unicycle, cost the IAE's integrand, every limit a hard constraint "
             "(CasADi / IPOPT, warm-started)"),
    "mppi": ("MPPI as in Nav2's nav2_mppi_controller (2000 sampled sequences, critics, softmax, Savitzky-Golay, "
             "clip after the optimisation) with a time-indexed tracking critic"),
    "pure-pursuit": "pure pursuit (Coulter 1992) on the timed reference, v and w scaled to the limits",
    "rpp": ("Regulated Pure Pursuit as in Nav2 (curvature and approach regulation, rotate to heading, dynamic "
            "window with robot limits), its speed kept with the timed reference"),
    "graceful": ("Nav2's Graceful controller (Park & Kuipers 2011 smooth law, curvature-dependent speed, its "
                 "explicit limit rule), its speed kept with the timed reference"),
    "fixed": "the paper's original fixed-gain law, unclipped (sends what the law says, Sec. 4.4)",
}


def make_controller(name: str, limits: Limits, sample_time: float, **params: Any) -> Controller:
    """The line-up's controller ``name`` with some of its options changed by ``params``, for ``limits`` and
    T0 = ``sample_time`` s; an option the controller's kind does not have is a ``ValueError`` naming it."""
    if name not in LINEUP:
        raise ValueError(f"controller: expected one of {', '.join(CONTROLLERS)}, got {name!r}")
    base = LINEUP[name]
    try:
        spec = type(base).model_validate({**base.model_dump(), **params})
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        if err["type"] == "extra_forbidden":
            raise ValueError(f"{name}: unknown parameter {loc}; accepted: {', '.join(base.options())}") from None
        raise ValueError(f"{name}.{loc}: {err['msg']}") from None
    return spec.build(limits, sample_time, name)


@dataclass(frozen=True, eq=False)
class Scenario:
    """One piece of work for every controller: a run specification (its reference, start, T0 and limits;
    controller, plant and disturbance are the comparison's axes) and the group it is reported in.

    ``same_as`` names a scenario with identical work (skipped when both are selected).
    """

    spec: RunSpec
    group: str
    same_as: str | None = None

    @property
    def name(self) -> str:
        """The scenario's name (the spec's)."""
        return self.spec.name

    @property
    def description(self) -> str:
        """What the scenario is (the spec's description)."""
        return self.spec.description

    @cached_property
    def reference(self) -> Reference:
        """The sampled reference (built once)."""
        return self.spec.build_reference()

    @property
    def start(self) -> tuple[float, float, float]:
        """The robot's start pose (x m, y m, theta rad)."""
        return self.spec.resolved_start(self.reference)

    @property
    def limits(self) -> Limits:
        """The bounds the controllers must hold."""
        return self.spec.limits.build()

    @property
    def robot_limits(self) -> bool:
        """Whether the scenario has robot limits (acceleration, wheel speeds) besides |V|, |W|."""
        return bool(self.spec.limits.robot_limits_given())

    def work_key(self) -> str:
        """What makes two scenarios the same work: reference, start, T0, limits."""
        s = self.spec
        return repr((s.reference.model_dump(), s.start, s.sample_time, s.limits.model_dump()))


def random_scenarios(prefix: str, group: str, seed: int, count: int, duration: float) -> list[Scenario]:
    """``count`` random references (kind ``random``, child i of ``SeedSequence(seed)``); robot at (0, 0, 0)."""
    out = []
    for i in range(count):
        spec = spec_from_dict({
            "name": f"{prefix}-{i + 1:02d}",
            "description": f"random smooth reference {i + 1} (SeedSequence({seed}) child {i}), {duration:g} s",
            "reference": {"kind": "random", "seed": seed, "index": i, "duration": duration},
            "start": [0.0, 0.0, 0.0]})
        out.append(Scenario(spec, group))
    return out


def corner_scenario(name: str, group: str, seed: int) -> Scenario:
    """A random polygon with sharp corners on the paper's bounds, robot at (0, 0, 0) on its first point.

    :data:`CORNER_SIDES` straight sides of length U(:data:`CORNER_SIDE_RANGE`) m at one speed
    U(:data:`CORNER_SPEED_RANGE`) m/s; between them the heading jumps by U(:data:`CORNER_TURN_RANGE`) deg to the
    left or the right within one sample (like the square's corners, Sec. 4.1, which ask far more than Wmax).
    Drawn from ``default_rng(SeedSequence([seed, 1]))``. A reference of kind ``segments``: the turns are
    one-sample segments with V = 0.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    t0 = 0.1
    speed = round(float(rng.uniform(*CORNER_SPEED_RANGE)), 3)
    segments: list[list[float]] = []
    for i in range(CORNER_SIDES):
        side = float(rng.uniform(*CORNER_SIDE_RANGE))
        segments.append([speed, 0.0, round(side / speed, 1)])
        if i < CORNER_SIDES - 1:
            turn = math.radians(float(rng.uniform(*CORNER_TURN_RANGE))) * float(rng.choice((-1.0, 1.0)))
            segments.append([0.0, turn / t0, t0])
    spec = spec_from_dict({
        "name": name,
        "description": (f"random polygon (SeedSequence([{seed}, 1])): {CORNER_SIDES} sides at {speed:g} m/s, "
                        "heading jumps at the corners"),
        "sample_time": t0, "start": [0.0, 0.0, 0.0], "allow_infeasible_reference": True,
        "limits": {"v_max": 0.5, "w_max": 0.45},
        "reference": {"kind": "segments", "segments": segments, "start": [0.0, 0.0], "theta0": 0.0}})
    return Scenario(spec, group)


def far(name: str, base: Scenario, offset: tuple[float, float], text: str, group: str = "far") -> Scenario:
    """``base``'s reference with the robot 3 m from pd(0) (``offset`` in the reference's frame at n = 0),
    heading reversed."""
    ref = base.reference
    th = float(ref.theta[0])
    ox, oy = offset
    x0, y0 = (float(v) for v in ref.xy[0])
    start = [x0 + math.cos(th) * ox - math.sin(th) * oy, y0 + math.sin(th) * ox + math.cos(th) * oy, th + math.pi]
    return Scenario(with_changes(base.spec, {("name",): name, ("description",): text, ("start",): start}), group)


def packaged_scenarios() -> list[Scenario]:
    """The paper's six and the figure-eight from the packaged scenario files, twins marked."""
    out: list[Scenario] = []
    seen: dict[str, str] = {}
    for name in (*PAPER_SCENARIOS, "figure-eight"):
        sc = Scenario(load_spec(name), "paper" if name in PAPER_SCENARIOS else "extra")
        key = sc.work_key()
        out.append(Scenario(sc.spec, sc.group, same_as=seen.get(key)))
        seen.setdefault(key, name)
    return out


def limited(name: str, base: Scenario, limits: Mapping[str, float], text: str,
            changes: Mapping[tuple[str, ...], Any] | None = None) -> Scenario:
    """``base`` with the robot ``limits`` in ``[limits]`` and the ``actuator`` plant (group ``limits``); an
    infeasible reference is run anyway (every controller has to live with it)."""
    spec = with_changes(base.spec, {("name",): name, ("description",): text, ("limits",): dict(limits),
                                    ("plant",): {"kind": "actuator", "base": "arc"},
                                    ("allow_infeasible_reference",): True, **dict(changes or {})})
    return Scenario(spec, "limits")


def limited_scenarios(by_name: Mapping[str, Scenario]) -> list[Scenario]:
    """The ``limits`` group: a Pioneer 3-DX's limits (:data:`P3DX_LIMITS`) on the square (its corners need a
    turn the accelerations cannot give), a figure-eight at up to 0.6 m/s (feasible: the robot starts at rest
    0.5 m off it), the same from 3 m behind with the heading reversed; and Section 4.4 with
    :data:`SEC44_ROBOT_LIMITS`. Baselines run with the velocity smoother and the MPC with the limits in its QP
    (:func:`boundtrack.experiments.compare.runs.run_spec`). Short enough to run with ``--quick`` as well."""
    eight = limited("p3dx-figure-eight", by_name["figure-eight"], P3DX_LIMITS,
                    "figure-eight at up to 0.6 m/s, two laps, Pioneer 3-DX limits, robot 0.5 m off the start",
                    {("reference", "speed"): 0.6, ("reference", "laps"): 2.0})
    return [
        limited("p3dx-square", by_name["paper-4.1-square"], P3DX_LIMITS,
                "square of Sec. 4.1 with a Pioneer 3-DX's acceleration and wheel-speed limits"),
        eight,
        far("p3dx-far-figure-eight", eight, (-3.0, 0.0),
            "p3dx-figure-eight, robot 3 m behind its start, heading reversed", group="limits"),
        limited("limits-4.4-nlp", by_name["paper-4.4-nlp"], SEC44_ROBOT_LIMITS,
                "Sec. 4.4 with a = 0.5 m/s^2, alpha = 1.5 rad/s^2, wheels 0.6 m/s"),
    ]


def scenario_catalogue(*, quick: bool = False, seed: int = EVAL_SEED) -> dict[str, Scenario]:
    """Every scenario of the evaluation set, by name, in report order (see the module doc).

    ``quick`` only shortens the random set (:data:`QUICK_RANDOM_COUNT` references of 30 s instead of
    :data:`RANDOM_COUNT` of 60 s).
    """
    scen = packaged_scenarios()
    by_name = {s.name: s for s in scen}
    scen += [
        far("far-line-circle", by_name["paper-4.1-line-circle"], (0.0, -3.0),
            "line-circle of Sec. 4.1, robot 3 m to its right, heading reversed"),
        far("far-figure-eight", by_name["figure-eight"], (-3.0, 0.0),
            "figure-eight, robot 3 m behind its start, heading reversed"),
    ]
    count, duration = (QUICK_RANDOM_COUNT, 30.0) if quick else (RANDOM_COUNT, 60.0)
    scen += random_scenarios("random", "random", seed, count, duration)
    scen += limited_scenarios(by_name)
    return {s.name: s for s in scen}


def tuning_scenarios(*, quick: bool = False, seed: int = TUNING_SEED) -> list[Scenario]:
    """The tuning set, disjoint from the evaluation set: random references of another root seed, one of them
    started 3 m away with the heading reversed (so tuned gains also have to cope with large errors), and a
    random polygon with sharp corners (:func:`corner_scenario`; so what a controller does at an infeasible
    corner counts: the random references never ask more than the bounds). ``quick``: two random references
    of 30 s instead of :data:`TUNING_RANDOM_COUNT` of 60 s."""
    count, duration = (2, 30.0) if quick else (TUNING_RANDOM_COUNT, 60.0)
    scen = random_scenarios("tune-random", "tuning", seed, count, duration)
    scen.append(far("tune-far", scen[0], (0.0, 3.0), "tuning reference 1, robot 3 m to the left, reversed",
                    group="tuning"))
    scen.append(corner_scenario("tune-corners", "tuning", seed))
    return scen


def user_scenario(item: str) -> Scenario:
    """A user's scenario TOML (or run summary.json), or a reference CSV (robot on its first point)."""
    path = Path(item).expanduser()
    if path.suffix.lower() == ".csv":
        if not path.is_file():
            raise ValueError(f"{path}: {'is a directory' if path.is_dir() else 'no such file'}, expected a "
                             "reference CSV (t,x,y[,theta])")
        spec = spec_from_dict({"name": path.stem, "description": f"reference CSV {path}", "start": "reference",
                               "reference": {"kind": "csv", "path": str(path.resolve())}}, source=str(path))
    else:
        spec = load_spec(path)
    return Scenario(spec, "user")


def _is_file_item(item: str) -> bool:
    return item.lower().endswith((".toml", ".csv", ".json")) or "/" in item


def resolve_scenario_names(names: Sequence[str] | None, catalogue: Mapping[str, Scenario]) -> set[str]:
    """Names selected by ``names`` (scenario names, groups of :data:`GROUPS`, or ``all``; empty: all).

    File items (``.toml``, ``.csv``, ``.json``) are ignored here (see :func:`select_scenarios`). Raises
    ``ValueError`` naming the unknown entries.
    """
    if not names:
        return set(catalogue)
    wanted: set[str] = set()
    unknown = []
    for n in names:
        if _is_file_item(n):
            continue
        if n == "all":
            wanted |= set(catalogue)
        elif n in GROUPS:
            wanted |= {s.name for s in catalogue.values() if s.group == n}
        elif n in catalogue:
            wanted.add(n)
        else:
            unknown.append(n)
    if unknown:
        raise ValueError(f"scenarios: unknown {', '.join(map(repr, unknown))}; choose from "
                         f"{', '.join((*GROUPS, 'all', *catalogue))}, or give a .toml scenario or a .csv reference")
    return wanted


def select_scenarios(names: Sequence[str] | None, catalogue: Mapping[str, Scenario]
                     ) -> tuple[list[Scenario], list[tuple[str, str]]]:
    """The selected scenarios in catalogue order with twins removed (see the module doc), then the user's
    files in the order given; and the ``(skipped, twin)`` pairs."""
    wanted = resolve_scenario_names(names, catalogue)
    keep: list[Scenario] = []
    skipped = []
    for s in catalogue.values():
        if s.name not in wanted:
            continue
        if s.same_as and s.same_as in wanted:
            skipped.append((s.name, s.same_as))
        else:
            keep.append(s)
    taken = {s.name for s in keep}
    for item in names or ():
        if _is_file_item(item):
            sc = user_scenario(item)
            if sc.name in taken:
                raise ValueError(f"scenarios: {item}: a scenario named {sc.name!r} is already selected")
            taken.add(sc.name)
            keep.append(sc)
    return keep, skipped

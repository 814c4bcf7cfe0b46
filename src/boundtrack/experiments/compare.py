"""The comparison campaign of issue 4: boundtrack against the controllers people use instead, in one run.

Every selected controller runs on every selected scenario x plant x disturbance, with the same reference,
start, sample time and limits. Baselines are first tuned on a *separate* set of references (other seeds), by
a documented random search (:func:`tune`); boundtrack and the unclipped original keep the paper's values.

Outputs in ``DIR`` (written in a staging folder that replaces ``DIR`` whole when complete):

* ``comparison.csv`` - one row per scenario x controller x plant x disturbance (:data:`ROW_COLUMNS`);
* ``comparison.md`` - the tables and a plain-words verdict on each target of issue 4;
* ``tuning.json`` - the search, its seed, budget, tuning set, every candidate's objective, the chosen values;
* ``figures/`` - ``paths-<scenario>.png`` (all controllers on one plot), ``iae-<plant>-<disturbance>.png``,
  ``compute.png``.

Scenarios (:func:`scenario_catalogue`): the paper's six (SPEC §5); ``figure-eight``; two starts 3 m from the
reference with the heading reversed; ``random-01..`` seeded random smooth references that respect the limits
(:func:`random_smooth_reference`). ``paper-4.2-disturbance`` is ``paper-4.1-line-circle`` with Eq. 26, and
``paper-4.4-fixed`` is ``paper-4.4-nlp`` run by the fixed-gain controller; since the disturbance and the
controller are axes of the comparison here, each is skipped when its twin is selected too (noted in the report).
"""

from __future__ import annotations

import math
import platform
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from boundtrack.baselines import CONTROLLERS, make_controller
from boundtrack.baselines.registry import DESCRIPTIONS
from boundtrack.control.base import Pose, Status
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference, from_velocities
from boundtrack.io.atomic import staged_dir, write_json, write_text
from boundtrack.io.tables import write_rows
from boundtrack.sim import PLANTS, make_plant, simulate
from boundtrack.sim.disturbance import ProportionalToReference
from boundtrack.sim.metrics import summarize

T = TypeVar("T")
Progress = Callable[[Iterable[T], str], Iterable[T]]

#: Root seed of the evaluation set's random references (numpy SeedSequence entropy).
EVAL_SEED = 20_240_401
#: Root seed of the tuning set and of the random search: different from EVAL_SEED, so the sets are disjoint.
TUNING_SEED = 19_900_513
#: Random references in the evaluation set (``--quick``: QUICK_RANDOM_COUNT) and in the tuning set.
RANDOM_COUNT = 10
QUICK_RANDOM_COUNT = 2
TUNING_RANDOM_COUNT = 4
#: Candidates per tuned controller (the default point included); ``--quick`` uses QUICK_TUNING_BUDGET.
TUNING_BUDGET = 40
QUICK_TUNING_BUDGET = 4
#: Convergence threshold of the error (m) for convergence_time / convergence_ratio (SPEC §4).
THRESHOLD = 0.05
#: Penalty (m of mean error per unit fraction of out-of-bound samples) in the tuning objective.
VIOLATION_PENALTY = 1.0
#: Relative tolerance of the IAE target: boundtrack within 10 % of the best zero-violation controller.
IAE_TOLERANCE = 0.10
#: Required ratio of the MPC's median compute per sample to boundtrack's.
COMPUTE_RATIO_TARGET = 100.0

DISTURBANCES: tuple[str, ...] = ("none", "eq26")
DEFAULT_PLANTS: tuple[str, ...] = ("arc", "pioneer")
GROUPS: tuple[str, ...] = ("paper", "extra", "far", "random")
#: Statuses meaning the sent command differs from the law's output because of the bounds.
SATURATING: frozenset[str] = frozenset({Status.CLIPPED, Status.SCALED, Status.INFEASIBLE_W, Status.INFEASIBLE_V})

#: Columns of comparison.csv, in order.
ROW_COLUMNS: tuple[str, ...] = (
    "scenario", "group", "controller", "plant", "disturbance", "samples", "iae", "error_after_convergence_max",
    "convergence_time", "reach_bound", "convergence_ratio", "cost", "violations", "saturated", "max_abs_v",
    "max_abs_w", "compute_median_us", "compute_p99_us",
)

_PAPER_LIMITS = Limits(0.5, 0.45)


@dataclass(frozen=True, eq=False)
class CompareScenario:
    """One piece of work for every controller: a reference, the robot's start pose and the limits.

    ``group`` is one of :data:`GROUPS`; ``same_as`` names a scenario with identical work (skipped when both
    are selected); ``paper_disturbance`` is the disturbance the paper used with it (information only: the
    disturbance is an axis of the comparison).
    """

    name: str
    group: str
    description: str
    reference: Reference
    start: Pose
    limits: Limits
    same_as: str | None = None
    paper_disturbance: str = "none"


# --- scenarios ---------------------------------------------------------------------------------------------
def random_smooth_reference(
    rng: np.random.Generator, limits: Limits, sample_time: float, duration: float, *,
    start: tuple[float, float] = (0.0, 0.0), theta0: float = 0.0,
) -> Reference:
    """A random smooth reference by Eq. 12 whose velocities stay well inside ``limits``.

    ``v(t)`` moves between 0.1 m/s and ``U(0.3, 0.8) v_max`` and ``w(t)`` between ``-+U(0.3, 0.7) w_max``,
    each a normalised sum of three sinusoids with periods 10-100 s and random phases, so the reference is
    smooth and always leaves the tracker some margin under the bounds. ``duration`` in s.
    """
    n = int(round(duration / sample_time))
    t = sample_time * np.arange(n)

    def smooth() -> np.ndarray:
        freq = rng.uniform(0.01, 0.1, 3)
        phase = rng.uniform(0.0, 2 * np.pi, 3)
        amp = rng.uniform(0.3, 1.0, 3)
        s = np.sum(amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t[None, :] + phase[:, None]), axis=0)
        return s / np.max(np.abs(s))

    v_hi = rng.uniform(0.3, 0.8) * limits.v_max
    v_lo = min(0.1, 0.5 * v_hi)
    v = v_lo + (v_hi - v_lo) * 0.5 * (1.0 + smooth())
    w = rng.uniform(0.3, 0.7) * limits.w_max * smooth()
    return from_velocities(start, v, w, sample_time, theta0=theta0)


def _random_scenarios(prefix: str, group: str, seed: int, count: int, duration: float) -> list[CompareScenario]:
    """``count`` random references, each from its own child of ``SeedSequence(seed)``; robot at (0, 0, 0)."""
    out = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(count)):
        rng = np.random.default_rng(child)
        dist = rng.uniform(0.2, 1.0)
        bearing = rng.uniform(-np.pi, np.pi)
        theta0 = float(rng.uniform(-np.pi, np.pi))
        ref = random_smooth_reference(rng, _PAPER_LIMITS, 0.1, duration,
                                      start=(dist * math.cos(bearing), dist * math.sin(bearing)), theta0=theta0)
        out.append(CompareScenario(
            f"{prefix}-{i + 1:02d}", group,
            f"random smooth reference {i + 1} (SeedSequence({seed}) child {i}), {duration:g} s, start "
            f"{dist:.2f} m away", ref, (0.0, 0.0, 0.0), _PAPER_LIMITS))
    return out


def _far(name: str, ref: Reference, offset: tuple[float, float], text: str) -> CompareScenario:
    """Robot 3 m from pd(0) (``offset`` in the reference's frame at n = 0), heading reversed."""
    th = float(ref.theta[0])
    ox, oy = offset
    x0, y0 = ref.xy[0]
    start = (float(x0 + math.cos(th) * ox - math.sin(th) * oy), float(y0 + math.sin(th) * ox + math.cos(th) * oy),
             th + math.pi)
    return CompareScenario(name, "far", text, ref, start, _PAPER_LIMITS)


def _packaged_scenarios() -> list[CompareScenario]:
    """The paper's six and the figure-eight from the packaged scenario files (SPEC §5).

    A scenario whose reference, start, T0 and limits equal an earlier one's gets ``same_as`` set to it.
    """
    from boundtrack.io.scenarios import PAPER_SCENARIOS, load_scenario

    out: list[CompareScenario] = []
    seen: dict[str, str] = {}
    for name in (*PAPER_SCENARIOS, "figure-eight"):
        sc = load_scenario(name)
        key = repr((sorted(sc.reference.items()), sc.start, sc.sample_time, sc.limits))
        out.append(CompareScenario(
            name, "paper" if name in PAPER_SCENARIOS else "extra", sc.description, sc.build_reference(),
            tuple(float(x) for x in sc.start), sc.limits, same_as=seen.get(key),
            paper_disturbance=str(sc.disturbance.get("kind", "none"))))
        seen.setdefault(key, name)
    return out


def scenario_catalogue(*, quick: bool = False, seed: int = EVAL_SEED) -> dict[str, CompareScenario]:
    """Every scenario of the evaluation set, by name, in report order.

    The paper's six and ``figure-eight`` come from the packaged scenario files; ``far-*`` start the robot 3 m
    from the line-circle and figure-eight references with the heading reversed; ``random-NN`` are
    :func:`random_smooth_reference` draws from ``SeedSequence(seed)``. ``quick`` only shortens the random set
    (:data:`QUICK_RANDOM_COUNT` references of 30 s instead of :data:`RANDOM_COUNT` of 60 s).
    """
    scen = _packaged_scenarios()
    by_name = {s.name: s for s in scen}
    lc = by_name["paper-4.1-line-circle"].reference
    f8 = by_name["figure-eight"].reference
    scen += [
        _far("far-line-circle", lc, (0.0, -3.0), "line-circle of Sec. 4.1, robot 3 m to its right, heading reversed"),
        _far("far-figure-eight", f8, (-3.0, 0.0), "figure-eight, robot 3 m behind its start, heading reversed"),
    ]
    count, duration = (QUICK_RANDOM_COUNT, 30.0) if quick else (RANDOM_COUNT, 60.0)
    scen += _random_scenarios("random", "random", seed, count, duration)
    return {s.name: s for s in scen}


def tuning_scenarios(*, quick: bool = False, seed: int = TUNING_SEED) -> list[CompareScenario]:
    """The tuning set, disjoint from the evaluation set: random references of another root seed, plus one of
    them started 3 m away with the heading reversed (so tuned gains also have to cope with large errors)."""
    count, duration = (2, 30.0) if quick else (TUNING_RANDOM_COUNT, 60.0)
    scen = _random_scenarios("tune-random", "tuning", seed, count, duration)
    first = scen[0]
    far = _far("tune-far", first.reference, (0.0, 3.0), "tuning reference 1, robot 3 m to the left, reversed")
    return [*scen, CompareScenario(far.name, "tuning", far.description, far.reference, far.start, far.limits)]


def resolve_scenario_names(names: Sequence[str] | None, catalogue: Mapping[str, CompareScenario]) -> set[str]:
    """Names selected by ``names`` (scenario names, groups of :data:`GROUPS`, or ``all``; empty: all).

    Raises ``ValueError`` naming the unknown entries.
    """
    if not names:
        return set(catalogue)
    wanted: set[str] = set()
    unknown = []
    for n in names:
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
                         f"{', '.join((*GROUPS, 'all', *catalogue))}")
    return wanted


def select_scenarios(names: Sequence[str] | None, catalogue: Mapping[str, CompareScenario]
                     ) -> tuple[list[CompareScenario], list[tuple[str, str]]]:
    """The selected scenarios in catalogue order with twins removed (see the module doc), and the
    ``(skipped, twin)`` pairs."""
    wanted = resolve_scenario_names(names, catalogue)
    keep, skipped = [], []
    for s in catalogue.values():
        if s.name not in wanted:
            continue
        if s.same_as and s.same_as in wanted:
            skipped.append((s.name, s.same_as))
        else:
            keep.append(s)
    return keep, skipped


# --- running -----------------------------------------------------------------------------------------------
def _disturbance(name: str) -> ProportionalToReference | None:
    return ProportionalToReference() if name == "eq26" else None


def run_one(scenario: CompareScenario, controller: str, plant: str, disturbance: str,
            params: Mapping[str, Any] | None = None) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
    """Run one controller on one scenario; returns ``(row, path (N, 2) m, compute per sample (N,) us)``.

    ``row`` has the :data:`ROW_COLUMNS`. ``violations`` counts samples whose *sent* command is outside the
    bounds (relative tolerance 1e-9); ``saturated`` the samples whose status is in :data:`SATURATING`.
    """
    t0 = scenario.reference.sample_time
    ctl = make_controller(controller, scenario.limits, t0, **dict(params or {}))
    run = simulate(ctl, make_plant(plant, t0), scenario.reference, scenario.start,
                   disturbance=_disturbance(disturbance), name=f"{scenario.name}/{controller}/{plant}/{disturbance}")
    lim = scenario.limits
    s = summarize(run, v_max=lim.v_max, w_max=lim.w_max, threshold=THRESHOLD)
    row = {
        "scenario": scenario.name, "group": scenario.group, "controller": controller, "plant": plant,
        "disturbance": disturbance, "samples": s["samples"], "iae": s["iae"],
        "error_after_convergence_max": s["error_after_convergence_max"],
        "convergence_time": s["convergence_time"], "reach_bound": s["reach_bound"],
        "convergence_ratio": s["convergence_ratio"], "cost": s["cost"], "violations": s["violations"],
        "saturated": int(np.isin(run["status"], sorted(SATURATING)).sum()),
        "max_abs_v": s["max_abs_v"], "max_abs_w": s["max_abs_w"],
        "compute_median_us": s["solve_time_us_median"], "compute_p99_us": s["solve_time_us_p99"],
    }
    return row, np.column_stack((run["x"], run["y"])), run["solve_time_us"]


# --- tuning ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class SearchParam:
    """One tuned parameter: drawn uniformly in ``[low, high]``, or log-uniformly if ``log``."""

    name: str
    low: float
    high: float
    log: bool = True

    def draw(self, rng: np.random.Generator) -> float:
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return float(rng.uniform(self.low, self.high))


#: The search box of each tuned controller. Candidate 0 is always the controller's default point.
#: MPC: r_v stays at its default 0.1 (only the weights' ratios matter); horizon fixed at 10 samples (1 s).
SEARCH_SPACES: dict[str, tuple[SearchParam, ...]] = {
    "fixed-clipped": (SearchParam("kv", 0.5, 0.99, log=False), SearchParam("kw", 0.5, 0.99, log=False)),
    "kanayama-clip": (SearchParam("kx", 0.1, 5.0), SearchParam("ky", 0.5, 50.0), SearchParam("kth", 0.3, 20.0)),
    "kanayama-scale": (SearchParam("kx", 0.1, 5.0), SearchParam("ky", 0.5, 50.0), SearchParam("kth", 0.3, 20.0)),
    "mpc": (SearchParam("q_x", 0.1, 100.0), SearchParam("q_y", 0.1, 100.0), SearchParam("q_th", 0.01, 10.0),
            SearchParam("r_w", 0.001, 1.0)),
    "pure-pursuit": (SearchParam("lookahead_time", 0.2, 3.0), SearchParam("speed_gain", 0.2, 2.0, log=False)),
}

TUNING_PROCEDURE = (
    "Random search, per tuned controller: candidate 0 is the controller's default parameters, the others are "
    "drawn from the search box (log-uniform for gains and weights, uniform for kv/kw and speed_gain; values "
    "rounded to 4 significant digits) by numpy.random.default_rng(SeedSequence(tuning_seed).spawn(5)[i]), i the "
    "controller's index in the search table. Each candidate runs on every tuning scenario (random references "
    "of a root seed different from the evaluation set's, plus one of them started 3 m away with the heading "
    "reversed) on the arc and pioneer plants without disturbance. Objective = mean over those runs of "
    "(IAE / duration), i.e. the mean position error in m, plus 1.0 x the fraction of samples whose sent "
    "command is out of bounds. The candidate with the lowest objective is kept. boundtrack and the unclipped "
    "'fixed' controller are not tuned: they keep the paper's values (gain bounds 0.92/0.94; kv = kw = 0.94)."
)


def _round4(x: float) -> float:
    return float(f"{x:.4g}")


def tune(controller: str, scenarios: Sequence[CompareScenario], *, budget: int, seed: int = TUNING_SEED,
         plants: Sequence[str] = DEFAULT_PLANTS, progress: Progress | None = None) -> dict[str, Any]:
    """Random search of :data:`SEARCH_SPACES` [``controller``] (see :data:`TUNING_PROCEDURE`).

    Returns ``{"params", "objective", "default_objective", "candidates": [{"params", "objective"}...]}``.
    """
    space = SEARCH_SPACES[controller]
    index = list(SEARCH_SPACES).index(controller)
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(len(SEARCH_SPACES))[index])
    candidates: list[dict[str, float]] = [{}]
    for _ in range(max(0, budget - 1)):
        candidates.append({p.name: _round4(p.draw(rng)) for p in space})
    wrap = progress or (lambda it, label: it)
    results = []
    for cand in wrap(candidates, f"tuning {controller}"):
        terms = []
        for sc in scenarios:
            for plant in plants:
                row, _, _ = run_one(sc, controller, plant, "none", cand)
                mean_err = row["iae"] / (row["samples"] * sc.reference.sample_time)
                terms.append(mean_err + VIOLATION_PENALTY * row["violations"] / row["samples"])
        obj = float(np.mean(terms))
        results.append({"params": cand, "objective": obj if math.isfinite(obj) else None})
    finite = [r for r in results if r["objective"] is not None]
    best = min(finite, key=lambda r: r["objective"]) if finite else results[0]
    return {"params": best["params"], "objective": best["objective"],
            "default_objective": results[0]["objective"], "candidates": results}


# --- campaign ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CompareSettings:
    """What to run. Empty/None ``scenarios`` means all; names or groups (:data:`GROUPS`, ``all``) accepted.

    ``tuning_budget`` candidates per tuned baseline (None: :data:`TUNING_BUDGET`, or
    :data:`QUICK_TUNING_BUDGET` with ``quick``; 0 or 1: keep the defaults without searching). ``tuned`` gives
    parameters directly (skips the search for those controllers). ``figures`` writes the PNG figures.
    """

    scenarios: tuple[str, ...] | None = None
    controllers: tuple[str, ...] = CONTROLLERS
    plants: tuple[str, ...] = DEFAULT_PLANTS
    disturbances: tuple[str, ...] = DISTURBANCES
    quick: bool = False
    tuning_budget: int | None = None
    seed: int = EVAL_SEED
    tuning_seed: int = TUNING_SEED
    tuned: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    figures: bool = True

    def __post_init__(self) -> None:
        for name, values, allowed in (("controllers", self.controllers, CONTROLLERS),
                                      ("plants", self.plants, PLANTS),
                                      ("disturbances", self.disturbances, DISTURBANCES)):
            if not values:
                raise ValueError(f"{name}: at least one is needed")
            bad = [v for v in values if v not in allowed]
            if bad:
                raise ValueError(f"{name}: unknown {', '.join(map(repr, bad))}; choose from {', '.join(allowed)}")
            if len(set(values)) != len(values):
                raise ValueError(f"{name}: duplicates in {list(values)}")
        if self.tuning_budget is not None and (int(self.tuning_budget) != self.tuning_budget
                                               or self.tuning_budget < 0):
            raise ValueError(f"tuning_budget: must be an integer >= 0, got {self.tuning_budget!r}")
        bad = sorted(set(self.tuned) - set(self.controllers))
        if bad:
            raise ValueError(f"tuned: parameters given for controllers not selected: {', '.join(bad)}")


@dataclass(frozen=True, eq=False)
class CompareOutcome:
    """What :func:`run_compare` wrote: the rows of comparison.csv, tuning.json's content, the verdict."""

    out_dir: Path
    rows: list[dict[str, Any]]
    tuning: dict[str, Any]
    verdict: dict[str, Any]


def _machine() -> dict[str, Any]:
    import os

    import scipy

    info: dict[str, Any] = {"platform": platform.platform(), "processor": platform.processor() or "unknown",
                            "cpu_count": os.cpu_count(), "python": platform.python_version(),
                            "numpy": np.__version__, "scipy": scipy.__version__}
    try:
        import osqp

        info["osqp"] = getattr(osqp, "__version__", "unknown")
    except ImportError:
        info["osqp"] = None
    return info


def run_compare(out_dir: str | Path, settings: CompareSettings = CompareSettings(), *,
                progress: Progress | None = None) -> CompareOutcome:
    """Tune, run every combination, write the outputs into ``out_dir`` (replaced whole). See the module doc.

    ``progress(iterable, label)`` may wrap the loops (a progress bar); it must yield the same items.
    """
    wrap: Progress = progress or (lambda it, label: it)
    catalogue = scenario_catalogue(quick=settings.quick, seed=settings.seed)
    scenarios, skipped = select_scenarios(settings.scenarios, catalogue)
    budget = settings.tuning_budget
    if budget is None:
        budget = QUICK_TUNING_BUDGET if settings.quick else TUNING_BUDGET
    tuning_set = tuning_scenarios(quick=settings.quick, seed=settings.tuning_seed)

    tuning: dict[str, Any] = {
        "procedure": TUNING_PROCEDURE, "tuning_seed": settings.tuning_seed, "evaluation_seed": settings.seed,
        "budget": budget, "plants": list(DEFAULT_PLANTS), "violation_penalty": VIOLATION_PENALTY,
        "tuning_scenarios": [{"name": s.name, "description": s.description} for s in tuning_set],
        "search_spaces": {k: [{"name": p.name, "low": p.low, "high": p.high, "log": p.log} for p in v]
                          for k, v in SEARCH_SPACES.items()},
        "controllers": {},
    }
    params: dict[str, dict[str, Any]] = {}
    for name in settings.controllers:
        if name in settings.tuned:
            params[name] = dict(settings.tuned[name])
            tuning["controllers"][name] = {"tuned": False, "source": "given", "params": params[name]}
        elif name in SEARCH_SPACES and budget > 1:
            res = tune(name, tuning_set, budget=budget, seed=settings.tuning_seed, progress=wrap)
            params[name] = dict(res["params"])
            tuning["controllers"][name] = {"tuned": True, "source": "random search", **res}
        else:
            params[name] = {}
            why = "paper's values (not tuned)" if name not in SEARCH_SPACES else "defaults (search disabled)"
            tuning["controllers"][name] = {"tuned": False, "source": why, "params": {}}

    tasks = [(sc, plant, dist, ctl) for sc in scenarios for plant in settings.plants
             for dist in settings.disturbances for ctl in settings.controllers]
    rows: list[dict[str, Any]] = []
    paths: dict[str, dict[str, np.ndarray]] = defaultdict(dict)
    times: dict[str, list[np.ndarray]] = defaultdict(list)
    first_plant, first_dist = settings.plants[0], settings.disturbances[0]
    for sc, plant, dist, ctl in wrap(tasks, "compare"):
        row, path, us = run_one(sc, ctl, plant, dist, params[ctl])
        rows.append(row)
        times[ctl].append(us)
        if plant == first_plant and dist == first_dist:
            paths[sc.name][ctl] = path

    pooled = {c: np.concatenate(times[c]) for c in settings.controllers}
    compute = {c: {"median_us": float(np.median(v)), "p99_us": float(np.percentile(v, 99))}
               for c, v in pooled.items()}
    verdict = evaluate_targets(rows, compute)
    machine = _machine()
    tuning["machine"] = machine
    md = render_markdown(rows, verdict, tuning, settings, scenarios, skipped, compute, machine)

    with staged_dir(out_dir) as tmp:
        write_rows(tmp / "comparison.csv", [{k: r[k] for k in ROW_COLUMNS} for r in rows])
        write_text(tmp / "comparison.md", md)
        write_json(tmp / "tuning.json", tuning)
        if settings.figures:
            _write_figures(tmp / "figures", rows, scenarios, paths, compute, settings)
    return CompareOutcome(Path(out_dir), rows, tuning, verdict)


def _write_figures(folder: Path, rows: list[dict[str, Any]], scenarios: Sequence[CompareScenario],
                   paths: Mapping[str, Mapping[str, np.ndarray]], compute: Mapping[str, Mapping[str, float]],
                   settings: CompareSettings) -> None:
    from boundtrack.plot.compare import bars_figure, compute_figure, paths_figure

    folder.mkdir(parents=True, exist_ok=True)
    p0, d0 = settings.plants[0], settings.disturbances[0]
    for sc in scenarios:
        fig = paths_figure(sc.reference.xy, paths[sc.name], start=sc.start,
                           title=f"{sc.name} ({p0} plant, disturbance {d0})")
        fig.savefig(folder / f"paths-{sc.name}.png", dpi=110)
    names = [s.name for s in scenarios]
    for plant in settings.plants:
        for dist in settings.disturbances:
            iae = {(r["scenario"], r["controller"]): r["iae"] for r in rows
                   if r["plant"] == plant and r["disturbance"] == dist}
            series = {c: [iae.get((s, c), math.nan) for s in names] for c in settings.controllers}
            fig = bars_figure(names, series, ylabel="IAE (m s)", log=True,
                              title=f"IAE, {plant} plant, disturbance {dist}")
            fig.savefig(folder / f"iae-{plant}-{dist}.png", dpi=110)
    ctl = list(settings.controllers)
    fig = compute_figure(ctl, [compute[c]["median_us"] for c in ctl], [compute[c]["p99_us"] for c in ctl],
                         title="compute per sample, all runs pooled")
    fig.savefig(folder / "compute.png", dpi=110)


# --- verdict and report ------------------------------------------------------------------------------------
def evaluate_targets(rows: Sequence[Mapping[str, Any]], compute: Mapping[str, Mapping[str, float]]) -> dict[str, Any]:
    """Check the three targets of issue 4 on the rows; returns a JSON-ready dict (``None`` when not checkable).

    1. boundtrack sends zero out-of-bound commands in every row;
    2. in each scenario x plant x disturbance group, boundtrack's IAE is the best, or within
       :data:`IAE_TOLERANCE` of the best, among the controllers with zero violations in that group;
    3. the MPC's pooled median compute per sample is >= :data:`COMPUTE_RATIO_TARGET` x boundtrack's.
    """
    out: dict[str, Any] = {}
    bt = [r for r in rows if r["controller"] == "boundtrack"]
    if bt:
        v = int(sum(r["violations"] for r in bt))
        out["violations"] = {"boundtrack_total": v, "runs": len(bt), "met": v == 0}
    groups: dict[tuple[str, str, str], list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["scenario"], r["plant"], r["disturbance"])].append(r)
    wins: dict[str, int] = defaultdict(int)
    ratio: dict[str, list[float]] = defaultdict(list)
    lost = []
    within = best = total = 0
    for key, grp in groups.items():
        clean = [r for r in grp if r["violations"] == 0]
        if not clean:
            continue
        top = min(clean, key=lambda r: r["iae"])
        wins[top["controller"]] += 1
        for r in clean:
            ratio[r["controller"]].append(r["iae"] / top["iae"] if top["iae"] > 0 else 1.0)
        b = next((r for r in clean if r["controller"] == "boundtrack"), None)
        if b is None:
            continue
        total += 1
        if b is top:
            best += 1
        if b["iae"] <= (1.0 + IAE_TOLERANCE) * top["iae"]:
            within += 1
        else:
            lost.append({"scenario": key[0], "plant": key[1], "disturbance": key[2], "winner": top["controller"],
                         "winner_iae": top["iae"], "boundtrack_iae": b["iae"], "ratio": b["iae"] / top["iae"]})
    if total:
        out["iae"] = {"groups": total, "boundtrack_best": best, "boundtrack_within_10pct": within,
                      "met": within == total, "lost": sorted(lost, key=lambda d: -d["ratio"]),
                      "wins": dict(wins),
                      "geomean_ratio_to_best": {c: float(np.exp(np.mean(np.log(v)))) for c, v in ratio.items()}}
    if "boundtrack" in compute and "mpc" in compute:
        r = compute["mpc"]["median_us"] / compute["boundtrack"]["median_us"]
        out["compute"] = {"boundtrack_median_us": compute["boundtrack"]["median_us"],
                          "mpc_median_us": compute["mpc"]["median_us"], "ratio": r,
                          "met": r >= COMPUTE_RATIO_TARGET}
    return out


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "n/a"
        return f"{v:.{digits}g}"
    return str(v)


def render_markdown(rows: Sequence[Mapping[str, Any]], verdict: Mapping[str, Any], tuning: Mapping[str, Any],
                    settings: CompareSettings, scenarios: Sequence[CompareScenario],
                    skipped: Sequence[tuple[str, str]], compute: Mapping[str, Mapping[str, float]],
                    machine: Mapping[str, Any]) -> str:
    """The comparison.md report: verdict in plain words, summary, IAE matrices, every row."""
    ctl = list(settings.controllers)
    lines = ["# boundtrack compare", ""]
    lines.append(f"Machine: {machine['platform']}, {machine['cpu_count']} cores ({machine['processor']}); "
                 f"Python {machine['python']}, numpy {machine['numpy']}, scipy {machine['scipy']}, "
                 f"osqp {machine['osqp']}.")
    lines.append(f"Runs: {len(scenarios)} scenarios x {len(settings.plants)} plants ({', '.join(settings.plants)}) "
                 f"x {len(settings.disturbances)} disturbances ({', '.join(settings.disturbances)}) x "
                 f"{len(ctl)} controllers = {len(rows)} rows. Tuning budget {tuning['budget']} candidates per "
                 f"baseline{' (quick mode)' if settings.quick else ''}.")
    for name, twin in skipped:
        lines.append(f"`{name}` is the same work as `{twin}` here (its disturbance / controller is an axis of "
                     f"the comparison), so its rows are those of `{twin}`.")
    lines += ["", "## Verdict", ""]
    v = verdict.get("violations")
    if v is not None:
        lines.append(f"- **Out-of-bound commands**: boundtrack sent {v['boundtrack_total']} out-of-bound commands "
                     f"in {v['runs']} runs - target {'met' if v['met'] else 'NOT met'}.")
    others = defaultdict(int)
    for r in rows:
        if r["controller"] != "boundtrack" and r["violations"]:
            others[r["controller"]] += r["violations"]
    for c, n in others.items():
        lines.append(f"  - `{c}` sent {n} out-of-bound commands in total; it is excluded from the IAE "
                     f"comparison of the groups where it did.")
    iae = verdict.get("iae")
    if iae is not None:
        lines.append(f"- **IAE**: boundtrack is the best in {iae['boundtrack_best']} of {iae['groups']} "
                     f"scenario x plant x disturbance groups and within 10 % of the best zero-violation controller "
                     f"in {iae['boundtrack_within_10pct']} - target {'met' if iae['met'] else 'NOT met'}.")
        if iae["lost"]:
            by_winner: dict[str, list[str]] = defaultdict(list)
            for d in iae["lost"]:
                by_winner[d["winner"]].append(f"{d['scenario']}/{d['plant']}/{d['disturbance']} "
                                              f"(x{d['ratio']:.2f})")
            for w, where in by_winner.items():
                lines.append(f"  - **`{w}` wins by more than 10 %** (boundtrack's IAE / the winner's) on: "
                             f"{'; '.join(where)}.")
        lines.append("  - Groups won (lowest IAE among zero-violation controllers): "
                     + ", ".join(f"`{c}` {n}" for c, n in sorted(iae["wins"].items(), key=lambda x: -x[1])) + ".")
    cp = verdict.get("compute")
    if cp is not None:
        lines.append(f"- **Compute**: median per sample boundtrack {cp['boundtrack_median_us']:.3g} us, MPC "
                     f"{cp['mpc_median_us']:.3g} us: ratio {cp['ratio']:.1f}x - target (>= "
                     f"{COMPUTE_RATIO_TARGET:.0f}x) {'met' if cp['met'] else 'NOT met'}.")
        if not cp["met"]:
            lines.append("  - The MPC is a Python loop around OSQP's compiled solver (sparse QP of "
                         "5 x horizon variables, warm-started, polished); the gap to 100x is what it is on this "
                         "machine.")
    lines += ["", "## Controllers and tuned values", "", "| controller | what | parameters | tuned |",
              "|---|---|---|---|"]
    for c in ctl:
        t = tuning["controllers"][c]
        p = ", ".join(f"{k} = {_fmt(x)}" for k, x in t.get("params", {}).items()) or "defaults"
        lines.append(f"| `{c}` | {DESCRIPTIONS[c]} | {p} | {t['source']} |")
    lines += ["", "## Summary per controller (all rows)", "",
              "| controller | IAE / best (geo-mean) | groups won | violations | saturated samples | "
              "compute median (us) | compute p99 (us) |", "|---|---|---|---|---|---|---|"]
    geo = iae["geomean_ratio_to_best"] if iae else {}
    wins = iae["wins"] if iae else {}
    for c in ctl:
        rs = [r for r in rows if r["controller"] == c]
        lines.append(f"| `{c}` | {_fmt(geo.get(c), 3)} | {wins.get(c, 0)} | {sum(r['violations'] for r in rs)} | "
                     f"{sum(r['saturated'] for r in rs)} | {_fmt(compute[c]['median_us'], 3)} | "
                     f"{_fmt(compute[c]['p99_us'], 3)} |")
    for plant in settings.plants:
        for dist in settings.disturbances:
            lines += ["", f"## IAE (m s), {plant} plant, disturbance {dist}", "",
                      "Best zero-violation value in bold; values of runs with out-of-bound commands in italics.", "",
                      "| scenario | " + " | ".join(f"`{c}`" for c in ctl) + " |", "|---" * (len(ctl) + 1) + "|"]
            for sc in scenarios:
                grp = {r["controller"]: r for r in rows if r["scenario"] == sc.name and r["plant"] == plant
                       and r["disturbance"] == dist}
                clean = [r for r in grp.values() if r["violations"] == 0]
                top = min(clean, key=lambda r: r["iae"])["controller"] if clean else None
                cells = []
                for c in ctl:
                    r = grp.get(c)
                    if r is None:
                        cells.append("")
                        continue
                    s = f"{r['iae']:.3f}"
                    cells.append(f"**{s}**" if c == top else (f"*{s}*" if r["violations"] else s))
                lines.append(f"| {sc.name} | " + " | ".join(cells) + " |")
    lines += ["", "## Every run", "", "| " + " | ".join(ROW_COLUMNS) + " |", "|---" * len(ROW_COLUMNS) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[k]) for k in ROW_COLUMNS) + " |")
    lines += ["", "## Scenarios", ""]
    for sc in scenarios:
        lines.append(f"- `{sc.name}` ({sc.group}): {sc.description}; start {tuple(round(x, 3) for x in sc.start)}, "
                     f"T0 = {sc.reference.sample_time} s, v_max = {sc.limits.v_max} m/s, w_max = "
                     f"{sc.limits.w_max} rad/s.")
    return "\n".join(lines) + "\n"

"""The comparison campaign: tune, run every controller on every scenario x plant x disturbance, write it all.

Every run (and every tuning candidate) is a task of the :mod:`~boundtrack.experiments.executor`: local
worker processes or a Dask cluster, each finished one kept in ``DIR/tasks/`` as it finishes, so the same
command run again resumes (and refuses a folder holding tasks of other settings). Outputs in ``DIR``, each
file replaced atomically once everything has run:

* ``comparison.csv`` - one row per scenario x controller x plant x disturbance (:data:`ROW_COLUMNS`), with the
  open-loop optimum of the row's group beside it (:mod:`~boundtrack.experiments.compare.optimum`);
* ``comparison.md`` - the tables and a plain-words verdict on each target;
* ``tuning.json`` - the search, its seed, budget, tuning set, every candidate's objective, the chosen values;
* ``figures/`` - ``paths-<scenario>.png`` (all controllers on one plot), ``paths-square-reversed.png`` (the
  square and a reversed start side by side), ``ratio-optimal.png`` (IAE / optimum per controller, one point
  per group), ``iae-<plant>-<disturbance>.png``, ``compute.png``;
* ``optimal-cache/`` - the solved optima (:class:`~boundtrack.io.optimal_cache.OptimalCache`; another folder
  with ``optimal_cache=``), kept across ``restart`` and reused by any campaign with the same problems.
"""

from __future__ import annotations

import math
import platform
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.experiments.compare.catalogue import (
    CONTROLLERS,
    EVAL_SEED,
    HIGHLIGHTS,
    QUICK_OPTIONS,
    QUICK_SCENARIOS,
    TUNING_SEED,
    Scenario,
    scenario_catalogue,
    select_scenarios,
    tuning_scenarios,
)
from boundtrack.experiments.compare.optimum import (
    DISABLED,
    NOT_INSTALLED,
    NOT_REQUESTED,
    OPTIMAL_OPTIONS,
    OPTIMUM_KEYS,
    attach_optimum,
    optimal_missing,
    optimal_task,
)
from boundtrack.experiments.compare.report import evaluate_targets, path_summary, render_markdown
from boundtrack.experiments.compare.runs import DISTURBANCES, OPTIMAL_COLUMNS, ROW_COLUMNS, run_spec, run_task
from boundtrack.experiments.compare.tuning import (
    KEEP_EVERY,
    QUICK_TUNING_BUDGET,
    SEARCH_SPACES,
    TUNING_BUDGET,
    TUNING_PLANTS,
    TUNING_PROCEDURE,
    VIOLATION_PENALTY,
    candidates,
    rungs,
    search,
)
from boundtrack.experiments.executor import (
    Executor,
    ProgressCallback,
    Task,
    TaskStore,
    Throughput,
    borrowed,
    missing_keys,
)
from boundtrack.io.atomic import staged_dir, write_json, write_text
from boundtrack.io.tables import write_rows
from boundtrack.optimal import KINEMATIC_TWIN
from boundtrack.report import Section, Table, compare_sections, write_html_report
from boundtrack.sim.plants import PLANTS
from boundtrack.spec import spec_to_json

DEFAULT_PLANTS: tuple[str, ...] = ("arc", "pioneer")


@dataclass(frozen=True)
class CompareSettings:
    """What to run. Empty/None ``scenarios`` means all; names or groups (:data:`GROUPS`, ``all``) accepted.

    ``tuning_budget`` candidates per tuned baseline (None: :data:`TUNING_BUDGET`, or
    :data:`QUICK_TUNING_BUDGET` with ``quick``; 0 or 1: keep the defaults without searching). ``tuned`` gives
    parameters directly (skips the search for those controllers). ``figures`` writes the PNG figures.
    ``optimal``: solve the open-loop optimum of every group (needs the ``optimal`` extra; False leaves its
    columns empty with status ``disabled``); ``optimal_options``: its solver settings (keys of
    :data:`OPTIMAL_OPTIONS`, passed to :func:`boundtrack.optimal.optimal_for_scenario`);
    ``optimal_plants``: the plants whose groups get the optimum (None: every plant; the others' rows get status
    ``not-requested``: the optimum of the dynamic Pioneer model costs minutes per group).
    With ``quick`` and no ``scenarios``: :data:`QUICK_SCENARIOS`.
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
    optimal: bool = True
    optimal_options: Mapping[str, Any] = field(default_factory=lambda: dict(OPTIMAL_OPTIONS))
    optimal_plants: tuple[str, ...] | None = None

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
        if self.optimal_plants is not None:
            bad = [v for v in self.optimal_plants if v not in self.plants]
            if bad or not self.optimal_plants:
                raise ValueError(f"optimal_plants: expected some of the compared plants ({', '.join(self.plants)}), "
                                 f"got {list(self.optimal_plants)}")
        if self.tuning_budget is not None and (int(self.tuning_budget) != self.tuning_budget
                                               or self.tuning_budget < 0):
            raise ValueError(f"tuning_budget: must be an integer >= 0, got {self.tuning_budget!r}")
        bad = sorted(set(self.optimal_options) - set(OPTIMAL_OPTIONS))
        if bad:
            raise ValueError(f"optimal_options: unknown {', '.join(bad)}; accepted: {', '.join(OPTIMAL_OPTIONS)}")
        bad = sorted(set(self.tuned) - set(self.controllers))
        if bad:
            raise ValueError(f"tuned: parameters given for controllers not selected: {', '.join(bad)}")


@dataclass(frozen=True, eq=False)
class CompareOutcome:
    """What :func:`run_compare` wrote: the rows of comparison.csv, tuning.json's content, the verdict, and
    the executor's throughput of each stage (tuning, if any; the comparison; the optimum, if solved), why
    the optimum is missing (None when it was solved), and notes (optimal-cache entries found but not used)."""

    out_dir: Path
    rows: list[dict[str, Any]]
    tuning: dict[str, Any]
    verdict: dict[str, Any]
    throughput: list[Throughput] = field(default_factory=list)
    optimal_missing: str | None = None
    notes: list[str] = field(default_factory=list)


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


def check_lineup(settings: CompareSettings, scenario: Scenario) -> None:
    """Build every controller of the line-up once, before any work: an optional dependency that is missing
    (the MPC's osqp) is an ImportError naming the controller and the extra to install, not a failure after
    minutes of tuning."""
    for name in settings.controllers:
        try:
            run_spec(scenario, name, settings.plants[0], settings.disturbances[0]).build_controller(name)
        except ImportError as exc:
            others = ",".join(c for c in settings.controllers if c != name)
            raise ImportError(f"--controllers {name}: {exc}" + (f" (or leave it out: --controllers {others})"
                                                                if others else "")) from None


def definition(settings: CompareSettings, scenarios: Sequence[Scenario], tuning_set: Sequence[Scenario],
               budget: int) -> dict[str, Any]:
    """What the comparison's results depend on (the task store's key): everything but ``figures`` and
    ``optimal`` (switching the optimum on later resumes: only its tasks are computed)."""
    return {
        "kind": "compare", "controllers": list(settings.controllers), "plants": list(settings.plants),
        "disturbances": list(settings.disturbances), "budget": budget, "seed": settings.seed,
        "tuning_seed": settings.tuning_seed, "tuned": {k: dict(v) for k, v in settings.tuned.items()},
        "scenarios": [{"group": s.group, "spec": spec_to_json(s.spec)} for s in scenarios],
        "tuning_scenarios": [spec_to_json(s.spec) for s in tuning_set], "optimal": dict(settings.optimal_options),
    }


@dataclass
class _Stage:
    """What the stages of :func:`run_compare` share: the executor, the task store, the progress callback, and
    the throughput of each executor run, in order."""

    ex: Executor
    store: TaskStore
    progress: ProgressCallback | None
    throughput: list[Throughput] = field(default_factory=list)

    def run(self, tasks: list[Task], label: str, **kw: Any) -> Any:
        res = self.ex.run(tasks, store=self.store, label=label, progress=self.progress, **kw)
        self.throughput.append(res.throughput)
        return res


def _tuning_record(settings: CompareSettings, tuning_set: Sequence[Scenario], budget: int) -> dict[str, Any]:
    """tuning.json's procedure, search spaces and tuning set (each controller's choice is added by :func:`_tune`)."""
    return {
        "procedure": TUNING_PROCEDURE, "tuning_seed": settings.tuning_seed, "evaluation_seed": settings.seed,
        "budget": budget, "plants": list(TUNING_PLANTS), "violation_penalty": VIOLATION_PENALTY,
        "tuning_scenarios": [{"name": s.name, "description": s.description} for s in tuning_set],
        "rungs": [[s.name for s in part] for part in rungs(tuning_set)], "keep_every": KEEP_EVERY,
        "search_spaces": {k: [{"name": p.name, "choices": list(p.choices)} if p.choices else
                              {"name": p.name, "low": p.low, "high": p.high, "log": p.log} for p in v]
                          for k, v in SEARCH_SPACES.items()},
        "controllers": {},
    }


def _tune(stage: _Stage, settings: CompareSettings, tuning_set: Sequence[Scenario], budget: int,
          fixed: Mapping[str, Mapping[str, Any]], tuning: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Stage 1: the random search of every controller with a search space (one budget, one tuning set), or its
    given or default options; each controller's options, recorded in ``tuning["controllers"]``."""
    searched = {name: candidates(name, budget, settings.tuning_seed, fixed.get(name))
                for name in settings.controllers
                if name not in settings.tuned and name in SEARCH_SPACES and budget > 1}

    def run(tasks: list[Task], label: str, runs: int) -> list[Any]:
        res = stage.run(tasks, label, weigh=lambda r: (runs, r["samples"]),
                        check=lambda _, r: missing_keys(r, ("objective", "samples", "terms")))
        return list(res.results)

    chosen = search(searched, tuning_set, TUNING_PLANTS, run) if searched else {}
    params: dict[str, dict[str, Any]] = {}
    for name in settings.controllers:
        if name in settings.tuned:
            params[name] = {**fixed.get(name, {}), **dict(settings.tuned[name])}
            tuning["controllers"][name] = {"tuned": False, "source": "given", "params": params[name]}
        elif name in chosen:
            params[name] = dict(chosen[name]["params"])
            tuning["controllers"][name] = {"tuned": True, "source": "random search", **chosen[name]}
        else:
            params[name] = dict(fixed.get(name, {}))
            why = "paper's values (not tuned)" if name not in SEARCH_SPACES else "defaults (search disabled)"
            tuning["controllers"][name] = {"tuned": False, "source": why, "params": params[name]}
    return params


def _combos(settings: CompareSettings, scenarios: Sequence[Scenario]) -> list[tuple[Scenario, str, str, str]]:
    """Every (scenario, plant, disturbance, controller) of the comparison, in the order of comparison.csv."""
    return [(sc, plant, dist, ctl) for sc in scenarios for plant in settings.plants
            for dist in settings.disturbances for ctl in settings.controllers]


def _run_all(stage: _Stage, settings: CompareSettings, scenarios: Sequence[Scenario],
             params: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Stage 2: every combination with its controller's options (the robot's path kept for the first plant and
    disturbance, for the figures); :func:`run_task`'s results in :func:`_combos` order."""
    first_plant, first_dist = settings.plants[0], settings.disturbances[0]
    tasks = [Task(f"run-{i:05d}", run_task, (sc, ctl, plant, dist, params[ctl],
                                             plant == first_plant and dist == first_dist))
             for i, (sc, plant, dist, ctl) in enumerate(_combos(settings, scenarios))]
    res = stage.run(tasks, "compare", weigh=lambda r: (1, r["row"]["samples"]), check=_check_run)
    return list(res.results)


def _optima(stage: _Stage, settings: CompareSettings, scenarios: Sequence[Scenario], cache: str
            ) -> tuple[dict[tuple[str, str, str], dict[str, Any]], list[str]]:
    """Stage 3: the open-loop optimum of every group on the plants asked for; ``(optima by (scenario, plant,
    disturbance), the notes of rejected cache entries)``."""
    first_plant, first_dist = settings.plants[0], settings.disturbances[0]
    solved_plants = settings.plants if settings.optimal_plants is None else settings.optimal_plants
    every = [(sc, plant, dist) for sc in scenarios for plant in settings.plants for dist in settings.disturbances]
    # Task names index every group, so a resume with other optimal_plants finds the same tasks.
    numbered = [(i, g) for i, g in enumerate(every) if g[1] in solved_plants]
    # The dynamic plants' groups start from their kinematic twin's optimum (read from the cache): last.
    numbered.sort(key=lambda ig: ig[1][1] in KINEMATIC_TWIN)
    groups = [g for _, g in numbered]
    opt_tasks = [Task(f"optimum-{i:04d}", optimal_task,
                      (sc, plant, dist, cache, plant == first_plant and dist == first_dist,
                       dict(settings.optimal_options)))
                 for i, (sc, plant, dist) in numbered]
    opt = stage.run(opt_tasks, "optimum", weigh=lambda r: (1, 0), check=lambda _, r: missing_keys(r, OPTIMUM_KEYS))
    optima = {(sc.name, plant, dist): one for (sc, plant, dist), one in zip(groups, opt.results, strict=True)}
    notes = [line for i in sorted(opt.computed) for line in opt.results[i].get("cache_rejected", ())]
    return optima, notes


def _write_outputs(out: Path, settings: CompareSettings, scenarios: Sequence[Scenario],
                   skipped: Sequence[tuple[str, str]],
                   results: Sequence[Mapping[str, Any]], optima: Mapping[tuple[str, str, str], dict[str, Any]],
                   missing: str | None, tuning: dict[str, Any]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Stage 4: rows with their optimum, the compute figures, the verdict, and every output file;
    ``(rows, verdict)``."""
    rows: list[dict[str, Any]] = []
    paths: dict[str, dict[str, np.ndarray]] = defaultdict(dict)
    times: dict[str, list[np.ndarray]] = defaultdict(list)
    for (sc, _plant, _dist, ctl), one in zip(_combos(settings, scenarios), results, strict=True):
        rows.append(one["row"])
        times[ctl].append(np.asarray(one["compute_us"], dtype=float))
        if one["path"] is not None:
            paths[sc.name][ctl] = np.asarray(one["path"], dtype=float).reshape(-1, 2)

    attach_optimum(rows, optima, DISABLED if not settings.optimal else NOT_INSTALLED if missing else NOT_REQUESTED)
    for (name, _plant, _dist), one in optima.items():
        if one["path"] is not None:
            paths[name]["optimum"] = np.asarray(one["path"], dtype=float).reshape(-1, 2)

    pooled = {c: np.concatenate(times[c]) for c in settings.controllers}
    compute = {c: {"median_us": float(np.median(v)), "p99_us": float(np.percentile(v, 99))}
               for c, v in pooled.items()}
    verdict = evaluate_targets(rows, compute, optima=optima, optimal_missing=missing)
    machine = _machine()
    tuning["machine"] = machine
    md = render_markdown(rows, verdict, tuning, settings, scenarios, skipped, compute, machine)

    write_rows(out / "comparison.csv", [{k: r[k] for k in ROW_COLUMNS} for r in rows])
    write_text(out / "comparison.md", md)
    write_json(out / "tuning.json", tuning)
    if settings.figures:
        with staged_dir(out / "figures") as tmp:
            _write_figures(tmp, rows, scenarios, paths, compute, settings)
    sections = compare_sections(out, rows, verdict, compute, scenarios, paths)
    after_compute = sum(isinstance(v, Mapping) for v in verdict.values()) + 1  # the verdict's, then compute's
    sections.insert(after_compute, Section("Path following (medians per controller)",
                                           tables=[Table(path_summary(rows, settings.controllers))]))
    write_html_report(out / "report.html", "boundtrack compare", sections)
    return rows, verdict


def run_compare(out_dir: str | Path, settings: CompareSettings = CompareSettings(), *,
                executor: Executor | None = None, progress: ProgressCallback | None = None,
                restart: bool = False, optimal_cache: str | Path | None = None) -> CompareOutcome:
    """Tune, run every combination, solve every group's optimum, write the outputs into ``out_dir``. See the
    module doc.

    The stages, in order, on one executor and one task store: :func:`_tune`, :func:`_run_all`, :func:`_optima`
    (when the optimum is on and installed), :func:`_write_outputs`.

    ``executor``: where the tasks run (default: a local pool of ``os.cpu_count()`` workers, closed at the
    end); ``progress``: the executor's progress callback; ``restart``: discard the tasks kept in
    ``out_dir/tasks`` first; ``optimal_cache``: folder of the optima's cache (default ``out_dir/optimal-cache``;
    on a Dask cluster, a folder every worker can reach, or each worker keeps its own).
    """
    catalogue = scenario_catalogue(quick=settings.quick, seed=settings.seed)
    names = settings.scenarios or (QUICK_SCENARIOS if settings.quick else None)
    scenarios, skipped = select_scenarios(names, catalogue)
    missing = optimal_missing() if settings.optimal else "the optimum was switched off (--no-optimal)"
    budget = settings.tuning_budget
    if budget is None:
        budget = QUICK_TUNING_BUDGET if settings.quick else TUNING_BUDGET
    tuning_set = tuning_scenarios(quick=settings.quick, seed=settings.tuning_seed)
    for sc in (*scenarios, *tuning_set):
        _ = sc.reference  # built here and shipped with the tasks: a cluster's workers need no reference file

    tuning = _tuning_record(settings, tuning_set, budget)
    fixed = {k: dict(v) for k, v in QUICK_OPTIONS.items() if k in settings.controllers} if settings.quick else {}
    if fixed:
        tuning["quick_options"] = fixed
    check_lineup(settings, scenarios[0])
    store = TaskStore(Path(out_dir) / "tasks", definition(settings, scenarios, tuning_set, budget), restart=restart)
    optima: dict[tuple[str, str, str], dict[str, Any]] = {}
    notes: list[str] = []
    with borrowed(executor) as ex:
        stage = _Stage(ex, store, progress)
        params = _tune(stage, settings, tuning_set, budget, fixed, tuning)
        results = _run_all(stage, settings, scenarios, params)
        if missing is None:
            cache = str(Path(optimal_cache) if optimal_cache is not None else Path(out_dir) / "optimal-cache")
            optima, notes = _optima(stage, settings, scenarios, cache)
    rows, verdict = _write_outputs(Path(out_dir), settings, scenarios, skipped, results, optima, missing, tuning)
    return CompareOutcome(Path(out_dir), rows, tuning, verdict, stage.throughput, missing, notes)


def _check_run(task: Task, result: Any) -> str | None:
    """Why a stored result is not a comparison run's (:func:`run_task`: its row, compute times and path)."""
    return missing_keys(result, ("row", "compute_us", "path")) or missing_keys(
        result["row"], [c for c in ROW_COLUMNS if c not in OPTIMAL_COLUMNS], "row")


def _write_figures(folder: Path, rows: list[dict[str, Any]], scenarios: Sequence[Scenario],
                   paths: Mapping[str, Mapping[str, np.ndarray]], compute: Mapping[str, Mapping[str, float]],
                   settings: CompareSettings) -> None:
    from boundtrack.plot import save
    from boundtrack.plot.compare import (
        figure_bars,
        figure_compute,
        figure_path_panels,
        figure_paths,
        figure_ratio_strip,
    )

    p0, d0 = settings.plants[0], settings.disturbances[0]
    for sc in scenarios:
        fig = figure_paths(sc.reference.xy, paths[sc.name], start=sc.start,
                           title=f"{sc.name} ({p0} plant, disturbance {d0})")
        save(fig, folder / f"paths-{sc.name}.png")
    shown = [sc for name in HIGHLIGHTS for sc in scenarios if sc.name == name]
    if shown:
        fig = figure_path_panels([(sc.reference.xy, paths[sc.name], sc.start, f"{sc.name} ({p0}, {d0})")
                                  for sc in shown])
        save(fig, folder / "paths-square-reversed.png")
    ratios = {c: [r["iae_ratio_optimal"] for r in rows if r["controller"] == c and not r["violations"]
                  and r["iae_ratio_optimal"] is not None] for c in settings.controllers}
    if any(ratios.values()):
        fig = figure_ratio_strip({c: v for c, v in ratios.items() if v},
                                 title="IAE / optimum, one point per group (optimum: non-causal bound); "
                                       "bar: geo-mean")
        save(fig, folder / "ratio-optimal.png")
    names = [s.name for s in scenarios]
    for plant in settings.plants:
        for dist in settings.disturbances:
            iae = {(r["scenario"], r["controller"]): r["iae"] for r in rows
                   if r["plant"] == plant and r["disturbance"] == dist}
            series = {c: [iae.get((s, c), math.nan) for s in names] for c in settings.controllers}
            fig = figure_bars(names, series, ylabel="IAE (m s)", log=True,
                              title=f"IAE, {plant} plant, disturbance {dist}")
            save(fig, folder / f"iae-{plant}-{dist}.png")
    ctl = list(settings.controllers)
    fig = figure_compute(ctl, [compute[c]["median_us"] for c in ctl], [compute[c]["p99_us"] for c in ctl],
                         title="compute per sample, all runs pooled")
    save(fig, folder / "compute.png")

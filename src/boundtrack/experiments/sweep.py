"""Sweeps: many runs over a grid, or a seeded random sample, of any fields of the run specification.

A sweep is scenarios x settings x seeds:

* **scenarios**: shipped names, the comparison's names and groups (:func:`scenario_catalogue`: ``paper``,
  ``extra``, ``far``, ``random``, ``all``), scenario TOML files or reference CSVs; ``fixed`` changes
  (``--set``) apply to every one of them;
* **settings**: the grid of the varied fields (:class:`Vary`: ``a,b,c`` a list, ``a:b:n`` n values from a to
  b), or ``sample`` points drawn from the grid's box (uniform on each ``a:b`` interval, whole numbers if a and
  b are; uniform choice from a list); every point is validated through the run specification before any
  work. A scenario selected through a group whose kind has no such option (``controller.kv_min`` on the
  fixed-gain controller) is left out with a note; one named explicitly is an error;
* **seeds**: ``seeds = K`` repetitions, run seed ``k`` drawn from child ``k`` of ``SeedSequence(seed)``'s
  second child (so the same K seeds for every scenario and setting: common random numbers); without
  ``seeds``, each scenario's own seed. The random sample is drawn from the first child.

Runs are numbered scenario-major (then setting, then seed) and cut into chunks of consecutive runs; a chunk
is one task of the :mod:`~boundtrack.experiments.executor` (:func:`run_chunk`: the runs of a chunk that the
batched engine, :mod:`boundtrack.sim.batch`, can run go through it together). Outputs in ``DIR``:
``sweep.csv`` and ``sweep.parquet`` (one row per run: ``run``, ``scenario``, ``point``, ``seed``, the varied
fields by dotted name, then :data:`METRICS`), ``best.md`` (:func:`best_settings`), ``figures/``
(:data:`FIGURE_METRICS` against one varied field, or heatmaps over two), and ``tasks/`` (the executor's store:
a rerun resumes).
"""

from __future__ import annotations

import dataclasses
import io
import itertools
import json
import math
import re
import tomllib
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.core.reference import Reference
from boundtrack.experiments.batched import batchable
from boundtrack.experiments.compare.catalogue import (
    GROUPS,
    resolve_scenario_names,
    scenario_catalogue,
    user_scenario,
)
from boundtrack.experiments.executor import (
    Executor,
    ProgressCallback,
    Task,
    TaskStore,
    Throughput,
    borrowed,
    missing_keys,
    seed_value,
    spawn_seeds,
)
from boundtrack.experiments.run import execute_many
from boundtrack.io.atomic import staged_dir, write_bytes, write_text
from boundtrack.io.tables import format_value, write_rows
from boundtrack.sim.metrics import PATH_FOLLOWING
from boundtrack.spec import AXES, RunSpec, kind_model, load_spec, scenario_names, spec_to_json, with_changes

#: The scalar metrics of a run kept in a sweep's rows (:func:`boundtrack.sim.metrics.summarize`), in order.
METRICS: tuple[str, ...] = (
    "samples", "duration", "iae", "cost", "cost_v", "cost_w", "cost_law", "cost_applied", "violations",
    "max_abs_v", "max_abs_w", "max_abs_v_cmd", "max_abs_w_cmd", "max_abs_v_applied", "max_abs_w_applied",
    "max_error", "max_abs_error_x", "max_abs_error_y", "convergence_time", "reach_bound", "convergence_ratio",
    "error_after_convergence_max", "error_after_convergence_mean", "solve_time_us_median", "solve_time_us_p99",
    "solve_time_us_max", *PATH_FOLLOWING,
)
#: Scalars of the summary that are settings, not results (they are in the run's specification).
SETTINGS_IN_SUMMARY: frozenset[str] = frozenset({"sample_time", "convergence_threshold", "steady_after"})
#: Metrics that are wall-clock measurements: the only columns that differ between two runs of one sweep.
WALL_CLOCK: tuple[str, ...] = ("solve_time_us_median", "solve_time_us_p99", "solve_time_us_max")
#: Metrics drawn in figures/ (besides the ranking metric).
FIGURE_METRICS: tuple[str, ...] = ("iae", "cost", "error_after_convergence_max")
#: Runs per task: about TARGET_TASKS tasks, at most MAX_CHUNK runs each (from the number of runs alone, so a
#: resume cuts the same chunks).
TARGET_TASKS, MAX_CHUNK = 50, 50
FIXED_COLUMNS: tuple[str, ...] = ("run", "scenario", "point", "seed")
#: Sections whose ``kind`` picks a model: setting ``<axis>.kind`` replaces the whole section.
_TAGGED = frozenset(AXES)
_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")
_WHOLE = re.compile(r"^[+-]?\d+$")


def parse_value(text: str) -> Any:
    """One value in TOML syntax (numbers, true/false, "strings", [arrays]); else the text itself."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def spec_path(name: str, option: str) -> tuple[str, ...]:
    """``controller.kv_min`` -> ``("controller", "kv_min")``; ValueError naming ``option`` if malformed."""
    path = tuple(p.strip() for p in name.split("."))
    if not name.strip() or any(not p for p in path):
        raise ValueError(f"{option}: expected a dotted field name (e.g. controller.kv_min), got {name!r}")
    return path


def change(path: tuple[str, ...], value: Any) -> tuple[tuple[str, ...], Any]:
    """The change setting ``path`` to ``value``: ``<axis>.kind`` of a tagged section replaces the section."""
    if len(path) == 2 and path[0] in _TAGGED and path[1] == "kind":
        return (path[0],), {"kind": value}
    return path, value


def _get(spec: RunSpec, path: tuple[str, ...]) -> Any:
    node: Any = spec
    for key in path:
        node = getattr(node, key)
    return list(node) if isinstance(node, tuple) else node


@dataclass(frozen=True)
class Vary:
    """One varied field: its dotted ``path`` and its grid ``values``; ``box``: the ``(a, b)`` interval when
    given as ``a:b:n`` (a random sample draws from it), ``whole``: a and b are whole numbers."""

    path: tuple[str, ...]
    values: tuple[Any, ...]
    box: tuple[float, float] | None = None
    whole: bool = False

    @property
    def name(self) -> str:
        """The varied field's dotted name (e.g. ``controller.kv_min``)."""
        return ".".join(self.path)

    @classmethod
    def parse(cls, text: str) -> Vary:
        """``FIELD=a,b,c`` (values in TOML syntax; bare words are strings) or ``FIELD=a:b:n`` (n values from
        a to b, ``numpy.linspace``; whole numbers stay whole). ValueError naming ``--vary`` otherwise."""
        key, sep, vals = text.partition("=")
        if not sep or not key.strip() or not vals.strip():
            raise ValueError(f"--vary: expected FIELD=VALUES (a,b,c or a:b:n, e.g. controller.kv_min=0.5:0.95:10), "
                             f"got {text!r}")
        name, vals = key.strip(), vals.strip()
        path = spec_path(name, "--vary")
        if ":" in vals and not vals.startswith(('"', "'", "[")):
            parts = [p.strip() for p in vals.split(":")]
            if len(parts) != 3 or not all(_NUMBER.match(p) for p in parts[:2]) or not _WHOLE.match(parts[2]) \
                    or int(parts[2]) < 1:
                raise ValueError(f"--vary {name}: expected a:b:n (two numbers and a count n >= 1), got {vals!r}")
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if not (math.isfinite(a) and math.isfinite(b)):
                raise ValueError(f"--vary {name}: the ends of a:b:n must be finite, got {vals!r}")
            grid = np.linspace(a, b, n).tolist() if n > 1 else [a]
            whole = bool(_WHOLE.match(parts[0]) and _WHOLE.match(parts[1]))
            if whole and all(float(v).is_integer() for v in grid):
                grid = [int(v) for v in grid]
            return cls(path, tuple(grid), (a, b), whole)
        try:
            items = tomllib.loads(f"v = [{vals}]")["v"]
        except tomllib.TOMLDecodeError:
            items = [parse_value(p.strip()) for p in vals.split(",")]
        if any(isinstance(v, str) and not v for v in items) or not items:
            raise ValueError(f"--vary {name}: empty value in {vals!r}")
        return cls(path, tuple(items))

    def draw(self, rng: np.random.Generator) -> Any:
        """One value for a random sample: uniform on the box (whole numbers if ``whole``), else a choice."""
        if self.box is not None:
            a, b = min(self.box), max(self.box)
            return int(rng.integers(int(a), int(b), endpoint=True)) if self.whole else float(rng.uniform(a, b))
        return self.values[int(rng.integers(len(self.values)))]


@dataclass(frozen=True)
class SweepSettings:
    """What to sweep (see the module doc). ``fixed``: ``(path, value)`` changes applied to every scenario
    (``--set``); ``metric``: the one the best settings are ranked by (lower is better); ``chunk``: runs per
    task (None: from the number of runs); ``batched``: run what it can on the batched engine (same results;
    not part of the sweep's definition, so a sweep resumes either way)."""

    scenarios: tuple[str, ...]
    vary: tuple[Vary, ...] = ()
    fixed: tuple[tuple[tuple[str, ...], Any], ...] = ()
    seeds: int | None = None
    sample: int | None = None
    seed: int = 0
    metric: str = "iae"
    chunk: int | None = None
    figures: bool = True
    batched: bool = True

    def __post_init__(self) -> None:
        if not self.scenarios:
            raise ValueError("--scenarios: give at least one scenario, group or file")
        names = [v.name for v in self.vary]
        for n in names:
            if names.count(n) > 1:
                raise ValueError(f"--vary {n}: given twice")
        for opt, v in (("--seeds", self.seeds), ("--sample", self.sample), ("--chunk", self.chunk)):
            if v is not None and (isinstance(v, bool) or int(v) != v or v < 1):
                raise ValueError(f"{opt}: expected an integer >= 1, got {v!r}")
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"--seed: expected an integer >= 0, got {self.seed!r}")
        if self.sample is not None and not self.vary:
            raise ValueError("--sample: needs at least one --vary field to draw from")
        if self.seeds is not None and "seed" in names:
            raise ValueError("--vary seed: give either --vary seed=... or --seeds K, not both")
        if self.metric not in METRICS:
            raise ValueError(f"--metric: expected one of {', '.join(METRICS)}, got {self.metric!r}")


@dataclass(frozen=True, eq=False)
class PlannedRun:
    """One run of the sweep: its index, scenario, setting (``point``), seed, the varied fields' validated
    values, its full specification, and the index of its reference in :attr:`SweepPlan.references`."""

    index: int
    scenario: str
    point: int
    seed: int
    values: tuple[Any, ...]
    spec: RunSpec
    reference: int


@dataclass(frozen=True, eq=False)
class SweepPlan:
    """Every run of a sweep, validated, with the distinct references built once, and the sweep's definition
    (what the task store hashes)."""

    settings: SweepSettings
    scenarios: list[str]
    fields: list[str]
    points: int
    runs: list[PlannedRun]
    references: list[Reference]
    chunk: int
    skipped: list[tuple[str, str]]
    definition: dict[str, Any]
    warnings: list[str] = field(default_factory=list)

    @property
    def batched(self) -> bool:
        """True if some run goes through the batched engine (:func:`run_chunk`'s rule)."""
        return self.settings.batched and any(batchable(r.spec) for r in self.runs)

    def tasks(self) -> list[Task]:
        """Chunks of consecutive runs, one :class:`Task` of :func:`run_chunk` each."""
        out = []
        for c, lo in enumerate(range(0, len(self.runs), self.chunk)):
            part = self.runs[lo: lo + self.chunk]
            out.append(Task(f"chunk-{c:05d}", run_chunk, ([r.spec for r in part],
                                                          [self.references[r.reference] for r in part],
                                                          self.settings.batched)))
        return out

    def rows(self, results: Sequence[Sequence[Mapping[str, Any]]]) -> list[dict[str, Any]]:
        """One row per run (see the module doc) from the tasks' results, in run order."""
        metrics = [m for chunk in results for m in chunk]
        if len(metrics) != len(self.runs):
            raise RuntimeError(f"sweep: {len(metrics)} results for {len(self.runs)} runs")
        rows = []
        for run, m in zip(self.runs, metrics, strict=True):
            row: dict[str, Any] = {"run": run.index, "scenario": run.scenario, "point": run.point, "seed": run.seed}
            row.update(zip(self.fields, run.values, strict=True))
            row.update({k: m[k] for k in METRICS})
            rows.append(row)
        return rows


def select(names: Sequence[str]) -> list[tuple[RunSpec, bool]]:
    """The scenarios named (catalogue order, then files in the order given), each with ``True`` if it was
    named explicitly (not only through a group)."""
    catalogue = scenario_catalogue()
    shipped = set(scenario_names())
    files = [n for n in names if n.lower().endswith((".toml", ".csv", ".json")) or "/" in n]
    extra = [n for n in names if n in shipped and n not in catalogue]
    rest = [n for n in names if n not in files and n not in extra]
    try:
        wanted = resolve_scenario_names(rest, catalogue) if rest else set()
    except ValueError as exc:
        raise ValueError(f"--{exc}") from None
    explicit = set(names)
    out = [(s.spec, s.name in explicit) for s in catalogue.values() if s.name in wanted]
    out += [(load_spec(n), True) for n in extra]
    out += [(user_scenario(f).spec, True) for f in files]
    seen: set[str] = set()
    for spec, _ in out:
        if spec.name in seen:
            raise ValueError(f"--scenarios: a scenario named {spec.name!r} is selected twice")
        seen.add(spec.name)
    return out


def _inapplicable(spec: RunSpec, path: tuple[str, ...], varied_kinds: set[str]) -> str | None:
    """Why ``path`` is not an option of ``spec``'s kind on its axis (while another kind has it), else None."""
    if len(path) != 2 or path[0] not in AXES or path[1] == "kind" or path[0] in varied_kinds:
        return None
    kind = getattr(spec, path[0]).kind
    if path[1] in kind_model(path[0], kind).options():
        return None
    if not any(path[1] in m.options() for m in AXES[path[0]]):
        return None  # an unknown option: with_changes names it
    return f"{path[0]} kind {kind!r} has no option {path[1]}"


def plan_sweep(settings: SweepSettings) -> SweepPlan:
    """Validate every run of ``settings`` and build each distinct reference once; ValueError (one line,
    naming ``--vary``, ``--set`` or ``--scenarios``) before any work."""
    vary = settings.vary
    fields = [v.name for v in vary]
    fixed = dict(change(p, v) for p, v in settings.fixed)
    fixed_options = {change(p, v)[0]: f"--set {'.'.join(change(p, v)[0])}" for p, v in settings.fixed}
    draws_seq, seeds_seq = spawn_seeds(settings.seed, 2)
    if settings.sample is not None:
        rng = np.random.default_rng(draws_seq)
        points = [tuple(v.draw(rng) for v in vary) for _ in range(settings.sample)]
    else:
        points = list(itertools.product(*(v.values for v in vary)))
    varied_kinds = {v.path[0] for v in vary if len(v.path) == 2 and v.path[1] == "kind"}
    seeds = None if settings.seeds is None else [seed_value(s) for s in seeds_seq.spawn(settings.seeds)]

    kept: list[RunSpec] = []
    skipped: list[tuple[str, str]] = []
    for spec, explicit in select(settings.scenarios):
        if fixed:
            spec = with_changes(spec, fixed, options=fixed_options, source=spec.name)
        why = next((f"--vary {v.name}: {w}" for v in vary if (w := _inapplicable(spec, v.path, varied_kinds))), None)
        if why is None:
            kept.append(spec)
        elif explicit:
            raise ValueError(f"{why} (scenario {spec.name})")
        else:
            skipped.append((spec.name, why))
    if not kept:
        raise ValueError(f"--scenarios: none of the selected scenarios has every varied field ({skipped[0][1]})")

    runs: list[PlannedRun] = []
    references: list[Reference] = []
    ref_index: dict[str, int] = {}
    # describe() adds ".kind" to errors about a section's kind: name the section, not the kind field
    # (longest paths first: describe() names the first option whose path starts the error's)
    options = {change(v.path, None)[0]: f"--vary {'.'.join(change(v.path, None)[0])}"
               for v in sorted(vary, key=lambda v: -len(change(v.path, None)[0]))}
    built: dict[str, Reference] = {}

    def reference_of(s: RunSpec) -> str:
        """The key of ``s``'s reference, built once per distinct reference."""
        key = json.dumps([s.reference.model_dump(mode="json"), s.sample_time, s.limits.model_dump(),
                          s.allow_infeasible_reference, s.run.strict_reference, s.context().start_heading])
        if key not in built:
            built[key] = s.build_reference()
        return key

    for spec in kept:
        own: str | None = None  # why the scenario's own reference fails, if it does (a bad CSV, say)
        try:
            reference_of(spec)
        except ValueError as exc:
            own = str(exc)
        for p, point in enumerate(points):
            changes = dict(change(v.path, x) for v, x in zip(vary, point, strict=True))
            try:
                s = with_changes(spec, changes, options=options, source=spec.name) if changes else spec
                key = reference_of(s)
                if key not in ref_index:
                    references.append(built[key])
                    ref_index[key] = len(references) - 1
            except ValueError as exc:
                msg = str(exc)
                if msg == own:  # the same problem without the varied values: the scenario's, not theirs
                    raise ValueError(f"--scenarios {spec.name}: {msg}") from None
                if not msg.startswith("--"):
                    at = ", ".join(f"{n}={x!r}" for n, x in zip(fields, point, strict=True))
                    msg = f"--vary {at}: {msg}"
                raise ValueError(msg) from None
            values = tuple(_get(s, v.path) for v in vary)
            for seed in (seeds if seeds is not None else [s.seed]):
                run_spec = s if seed == s.seed else s.model_copy(update={"seed": seed})
                runs.append(PlannedRun(len(runs), s.name, p, seed, values, run_spec, ref_index[key]))

    chunk = settings.chunk or max(1, min(MAX_CHUNK, len(runs) // TARGET_TASKS))
    definition = {
        "kind": "sweep", "scenarios": [spec_to_json(s) for s in kept],
        "vary": [{"field": v.name, "values": list(v.values), "box": v.box, "whole": v.whole} for v in vary],
        "sample": settings.sample, "seed": settings.seed, "seeds": settings.seeds, "run_seeds": seeds,
        "chunk": chunk,
    }
    warnings = []
    if settings.seeds is not None and settings.seeds > 1:
        fixed_runs = [s.name for s in kept if not draws_from_seed(s)]
        if fixed_runs:
            warnings.append(f"--seeds {settings.seeds}: {', '.join(fixed_runs[:5])}"
                            f"{f' and {len(fixed_runs) - 5} more' if len(fixed_runs) > 5 else ''} draw nothing "
                            "from the run's seed (no random disturbance, e.g. --set disturbance.kind=gaussian): "
                            f"their {settings.seeds} seeds give identical rows")
    return SweepPlan(settings, [s.name for s in kept], fields, len(points), runs, references, chunk, skipped,
                     definition, warnings)


def draws_from_seed(spec: RunSpec) -> bool:
    """True if ``spec``'s runs depend on its ``seed``: the run's generator (``spec.rng()``, whose only user is
    the disturbance) is held by the disturbance it builds. A disturbance of unknown make counts as random."""
    rng = spec.rng()
    dist = spec.disturbance.build(rng)
    if dist is None:
        return False
    if not dataclasses.is_dataclass(dist):
        return True
    return any(getattr(dist, f.name) is rng for f in dataclasses.fields(dist))


def check_chunk(task: Task, result: Any) -> str | None:
    """Why a stored result is not that of the chunk ``task`` (one :data:`METRICS` mapping per run), or None."""
    n = len(task.args[0])
    if not isinstance(result, list) or len(result) != n:
        return f"expected the metrics of {n} runs, got {len(result) if isinstance(result, list) else 'no list'}"
    return next((why for i, m in enumerate(result) if (why := missing_keys(m, METRICS, f"run {i}"))), None)


def run_chunk(specs: Sequence[RunSpec], references: Sequence[Reference],
              batched: bool = True) -> list[dict[str, Any]]:
    """The task of a sweep: run each spec on its (pre-built) reference; return each run's :data:`METRICS`.

    ``batched``: the specs the batched engine can run (:func:`~boundtrack.experiments.batched.unbatchable`)
    run together in one call of it, on one thread (the executor's processes are the parallelism); the same
    metrics bit for bit, except the wall-clock ``solve_time_us_*`` (the batch's time per robot-sample). The
    others, or all with ``batched=False`` or without numba, run one by one through the scalar loop.
    """
    return [{k: s[k] for k in METRICS} for s in execute_many(specs, references, batched=batched, threads=1)]


# --- the best settings -----------------------------------------------------------------------------------
def _number(v: Any) -> float:
    return math.inf if v is None else float(v)


def best_settings(rows: Sequence[Mapping[str, Any]], fields: Sequence[str], metric: str,
                  top: int = 5) -> dict[str, Any]:
    """The best settings by the median of ``metric`` over seeds (lower is better; None counts as +inf).

    ``per_scenario``: each scenario's best setting, among those whose runs sent no out-of-bound command if
    any did not (``clean``). ``overall``: the ``top`` settings by the geometric mean over scenarios of
    (median / that scenario's best median), settings with violations ranked after the others.
    """
    groups: dict[tuple[str, int], list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["scenario"], r["point"])].append(r)
    stats: dict[tuple[str, int], dict[str, Any]] = {}
    for key, rs in groups.items():
        vals = np.array([_number(r[metric]) for r in rs])
        stats[key] = {"scenario": key[0], "point": key[1], "settings": {f: rs[0][f] for f in fields},
                      "median": float(np.median(vals)), "min": float(vals.min()), "max": float(vals.max()),
                      "runs": len(rs), "violations": int(sum(r["violations"] for r in rs))}
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    per_scenario, best_median = [], {}
    for sc in scenarios:
        cands = [s for (name, _), s in stats.items() if name == sc]
        clean = [s for s in cands if s["violations"] == 0]
        pick = min(clean or cands, key=lambda s: (s["median"], s["point"]))
        best_median[sc] = pick["median"]
        per_scenario.append({**pick, "clean": bool(clean)})
    points = sorted({p for _, p in stats})
    overall = []
    for p in points:
        logs, viol = [], 0
        for sc in scenarios:
            s = stats.get((sc, p))
            if s is None:
                continue
            b, m = best_median[sc], s["median"]
            ratio = (1.0 if m == b else (m / b if b > 0 else math.inf))
            logs.append(math.log(ratio) if ratio > 0 else -math.inf)
            viol += s["violations"]
        geo = math.exp(sum(logs) / len(logs)) if logs else math.nan
        first = next(s for (name, q), s in stats.items() if q == p)
        overall.append({"point": p, "settings": first["settings"], "geomean_ratio": geo, "violations": viol})
    overall.sort(key=lambda o: (o["violations"] > 0, o["geomean_ratio"], o["point"]))
    return {"metric": metric, "per_scenario": per_scenario, "overall": overall[:top]}


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def best_markdown(best: Mapping[str, Any], plan: SweepPlan) -> str:
    """``best.md``: the overall ranking and each scenario's best setting."""
    metric, fields = best["metric"], plan.fields
    k = plan.settings.seeds or 1
    lines = [f"# Sweep: the best settings by the median `{metric}` over seeds", "",
             f"{len(plan.runs)} runs: {len(plan.scenarios)} scenarios x {plan.points} settings x {k} seed(s); "
             f"varied: {', '.join(f'`{f}`' for f in fields) or 'nothing'}"
             + (f" (random sample of {plan.settings.sample} points, seed {plan.settings.seed})"
                if plan.settings.sample else "") + ". Lower is better; settings whose runs sent out-of-bound "
             "commands are ranked after the others.", ""]
    if plan.skipped:
        lines += ["Left out: " + "; ".join(f"`{n}` ({w})" for n, w in plan.skipped) + ".", ""]
    head = [*fields] if fields else ["(setting)"]
    lines += ["## Overall: geometric mean over scenarios of median / the scenario's best", "",
              "| rank | " + " | ".join(f"`{f}`" for f in head) + " | geo-mean ratio | violations |",
              "|---" * (len(head) + 3) + "|"]
    for i, o in enumerate(best["overall"], 1):
        cells = [_fmt(o["settings"][f]) for f in fields] or [str(o["point"])]
        lines.append(f"| {i} | " + " | ".join(cells) + f" | {o['geomean_ratio']:.4g} | {o['violations']} |")
    lines += ["", "## Per scenario", "",
              "| scenario | " + " | ".join(f"`{f}`" for f in head) + f" | median {metric} | min | max | violations |",
              "|---" * (len(head) + 5) + "|"]
    for s in best["per_scenario"]:
        cells = [_fmt(s["settings"][f]) for f in fields] or [str(s["point"])]
        flag = "" if s["clean"] else " (every setting violated the bounds)"
        lines.append(f"| {s['scenario']}{flag} | " + " | ".join(cells)
                     + f" | {s['median']:.4g} | {s['min']:.4g} | {s['max']:.4g} | {s['violations']} |")
    return "\n".join(lines) + "\n"


# --- outputs ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SweepOutcome:
    """What :func:`run_sweep` did: the rows of sweep.csv, the best settings, the executor's throughput, the
    files written (names relative to ``out_dir``) and notes (scenarios left out, files skipped)."""

    out_dir: Path
    plan: SweepPlan
    rows: list[dict[str, Any]]
    best: dict[str, Any]
    throughput: Throughput
    files: list[str]
    notes: list[str] = field(default_factory=list)


def parquet_bytes(rows: Sequence[Mapping[str, Any]]) -> bytes:
    """The rows as a Parquet file (pyarrow; ImportError with the extra to install if it is missing)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ImportError("sweep.parquet needs pyarrow: pip install 'boundtrack[parquet]'") from None
    def column(values: list[Any]) -> Any:
        try:
            return pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, OverflowError):  # mixed kinds: as in the CSV
            return pa.array([None if v is None else format_value(v) for v in values], type=pa.string())

    names = list(rows[0])
    table = pa.table({n: column([r[n] for r in rows]) for n in names})
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


def _figures(folder: Path, plan: SweepPlan, rows: Sequence[Mapping[str, Any]], metric: str) -> list[str]:
    from boundtrack.plot import sweep as plots

    fields = plan.fields
    if len(fields) not in (1, 2):
        return []
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    by: dict[tuple[str, int], list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        by[(r["scenario"], r["point"])].append(r)
    first = {p: rs[0] for (_, p), rs in by.items()}
    points = sorted(first)
    for m in dict.fromkeys((metric, *FIGURE_METRICS)):
        values = {sc: [[_number(r[m]) for r in by.get((sc, p), [])] for p in points] for sc in plan.scenarios}
        if len(fields) == 1:
            x = [first[p][fields[0]] for p in points]
            fig = plots.lines_figure(x, values, xlabel=fields[0], ylabel=m, title=f"{m} against {fields[0]}")
        else:
            x = [first[p][fields[0]] for p in points]
            y = [first[p][fields[1]] for p in points]
            med = {sc: [float(np.median(v)) if v else math.nan for v in vs] for sc, vs in values.items()}
            grid = plan.settings.sample is None
            fig = plots.map_figure(x, y, med, xlabel=fields[0], ylabel=fields[1], label=f"median {m}",
                                   grid=grid, title=f"median {m} over seeds")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        write_bytes(folder / f"{m}.png", buf.getvalue())
        written.append(f"figures/{m}.png")
    return written


def run_sweep(out_dir: str | Path, settings: SweepSettings, *, executor: Executor | None = None,
              progress: ProgressCallback | None = None, restart: bool = False,
              warn: Callable[[str], None] | None = None,
              prepare: Callable[[SweepPlan], None] | None = None) -> SweepOutcome:
    """Plan (validate everything), run the missing tasks, write the outputs into ``out_dir``.

    ``warn``: called with each of the plan's warnings (:attr:`SweepPlan.warnings`, e.g. ``--seeds`` on
    scenarios that draw nothing from the seed) before any task runs; they are also in the outcome's notes.
    ``prepare``: called with the plan after that, before any task runs (the CLI builds the kernels the plan
    uses there, so a first run's compile happens once, is said, and is not repeated in every worker).

    Finished tasks are kept in ``out_dir/tasks`` as they arrive; a rerun with the same settings computes only
    the missing ones, with other settings it is refused (``restart`` discards them). ``executor``: where the
    tasks run (default: a local pool of ``os.cpu_count()`` workers, closed at the end).
    """
    plan = plan_sweep(settings)
    if warn is not None:
        for w in plan.warnings:
            warn(w)
    if prepare is not None:
        prepare(plan)
    out = Path(out_dir)
    store = TaskStore(out / "tasks", plan.definition, restart=restart)
    with borrowed(executor) as ex:
        res = ex.run(plan.tasks(), store=store, label="sweep", progress=progress,
                     weigh=lambda r: (len(r), sum(int(m["samples"]) for m in r)), check=check_chunk)
    rows = plan.rows(res.results)
    best = best_settings(rows, plan.fields, settings.metric)
    notes = [f"left out {name}: {why}" for name, why in plan.skipped] + plan.warnings
    files = ["sweep.csv"]
    write_rows(out / "sweep.csv", rows)
    try:
        data = parquet_bytes(rows)
    except ImportError as exc:
        notes.append(f"sweep.parquet not written: {exc}")
    else:
        write_bytes(out / "sweep.parquet", data)
        files.append("sweep.parquet")
    write_text(out / "best.md", best_markdown(best, plan))
    files.append("best.md")
    if settings.figures:
        if len(plan.fields) in (1, 2):
            with staged_dir(out / "figures") as tmp:
                files += _figures(tmp, plan, rows, settings.metric)
        else:
            notes.append(f"no figures: they are drawn for one or two varied fields, not {len(plan.fields)}")
    return SweepOutcome(out, plan, rows, best, res.throughput, files, notes)


__all__ = ["METRICS", "WALL_CLOCK", "FIGURE_METRICS", "GROUPS", "Vary", "SweepSettings", "SweepPlan",
           "PlannedRun", "SweepOutcome", "plan_sweep", "run_chunk", "best_settings", "best_markdown", "run_sweep",
           "select", "parquet_bytes", "parse_value", "spec_path", "change", "check_chunk", "draws_from_seed"]

"""Fair tuning: the same random search, tuning set and budget for every tuned controller.

Each controller's search draws from its own generator, derived from the tuning seed and the controller's
*name* (:func:`search_rng`), so adding or removing a controller never reseeds the others.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from boundtrack.experiments.compare.catalogue import TUNING_SEED, Scenario
from boundtrack.experiments.compare.runs import run_one
from boundtrack.experiments.executor import Executor, ProgressCallback, Task

#: Candidates per tuned controller (the default point included); ``--quick`` uses QUICK_TUNING_BUDGET.
TUNING_BUDGET = 40
QUICK_TUNING_BUDGET = 4
#: Penalty (m of mean error per unit fraction of out-of-bound samples) in the tuning objective.
VIOLATION_PENALTY = 1.0
#: Floor of one run's term in the objective's geometric mean (m): a run exactly on the reference counts as this.
MIN_TERM = 1e-9
#: Plants the tuning runs on.
TUNING_PLANTS: tuple[str, ...] = ("arc", "pioneer")
#: Successive halving: the tuning set is split into this many rungs (:func:`rungs`; the fall-back split) ...
RUNGS = 3
#: ... and after each rung but the last, the best 1 / KEEP_EVERY of the candidates still in go on (rounded up).
KEEP_EVERY = 3


@dataclass(frozen=True, slots=True)
class SearchParam:
    """One tuned parameter: drawn uniformly in ``[low, high]``, or log-uniformly if ``log``; or, if ``choices``
    is given, one of those values with equal probability (``low``, ``high`` unused)."""

    name: str
    low: float = 0.0
    high: float = 0.0
    log: bool = True
    choices: tuple[str, ...] = ()
    integer: bool = False

    def draw(self, rng: np.random.Generator) -> float | int | str:
        """One value in ``[low, high]`` from ``rng`` (log-uniform if ``log``, else uniform; rounded to the
        nearest integer if ``integer``), or one of ``choices``."""
        if self.choices:
            return self.choices[int(rng.integers(len(self.choices)))]
        if self.log:
            x = float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        else:
            x = float(rng.uniform(self.low, self.high))
        return int(round(x)) if self.integer else x


#: The search box of each tuned controller. Candidate 0 is always the controller's default point.
#: MPC: r_v stays at its default 0.1 (only the weights' ratios matter). The horizons of the MPC and the NMPC
#: are searched (samples: 0.5-4 s at T0 = 0.1 s), so neither is held to a shorter view than boundtrack's
#: corner preview.
SEARCH_SPACES: dict[str, tuple[SearchParam, ...]] = {
    "boundtrack": (SearchParam("kv_min", 0.5, 0.97, log=False), SearchParam("kw_min", 0.5, 0.97, log=False),
                   SearchParam("preview", 0.5, 2.0, log=False),
                   SearchParam("speed_law", choices=("paper", "projected")),
                   SearchParam("direction", choices=("forward", "reverse")),
                   SearchParam("observer", 0.0, 0.8, log=False)),
    "fixed-clipped": (SearchParam("kv", 0.5, 0.99, log=False), SearchParam("kw", 0.5, 0.99, log=False)),
    "kanayama-clip": (SearchParam("kx", 0.1, 5.0), SearchParam("ky", 0.5, 50.0), SearchParam("kth", 0.3, 20.0)),
    "kanayama-scale": (SearchParam("kx", 0.1, 5.0), SearchParam("ky", 0.5, 50.0), SearchParam("kth", 0.3, 20.0)),
    "mpc": (SearchParam("q_x", 0.1, 100.0), SearchParam("q_y", 0.1, 100.0), SearchParam("q_th", 0.01, 10.0),
            SearchParam("r_w", 0.001, 1.0), SearchParam("horizon", 5, 40, integer=True)),
    "nmpc": (SearchParam("horizon", 10, 40, integer=True), SearchParam("smoothing", 0.001, 0.05),
             SearchParam("r_v", 1e-4, 0.1), SearchParam("r_w", 1e-5, 0.01)),
    "mppi": (SearchParam("temperature", 0.05, 1.0), SearchParam("vx_std", 0.05, 0.4),
             SearchParam("wz_std", 0.1, 0.8), SearchParam("tracking_weight", 1.0, 50.0),
             SearchParam("path_align_weight", 0.0, 20.0, log=False)),
    "pure-pursuit": (SearchParam("lookahead_time", 0.2, 3.0), SearchParam("speed_gain", 0.2, 2.0, log=False)),
    "rpp": (SearchParam("lookahead_time", 0.3, 3.0), SearchParam("min_lookahead_dist", 0.1, 0.6),
            SearchParam("max_lookahead_dist", 0.6, 2.0), SearchParam("min_radius", 0.1, 1.5),
            SearchParam("approach_dist", 0.05, 1.0), SearchParam("speed_gain", 0.2, 3.0)),
    "graceful": (SearchParam("k_phi", 0.5, 5.0), SearchParam("k_delta", 0.3, 5.0), SearchParam("beta", 0.01, 2.0),
                 SearchParam("lambda_", 1.0, 3.0, log=False), SearchParam("max_lookahead", 0.3, 2.0),
                 SearchParam("slowdown_radius", 0.1, 2.0), SearchParam("speed_gain", 0.2, 3.0)),
}

TUNING_PROCEDURE = (
    "Random search, per tuned controller: candidate 0 is the controller's default parameters, the others are "
    "drawn from the search box (log-uniform for gains and weights, uniform for kv/kw and speed_gain; values "
    "rounded to 4 significant digits; horizons rounded to whole samples) by "
    "numpy.random.default_rng(SeedSequence([tuning_seed, crc32(name)])), "
    "name the controller's name in the line-up. Each candidate runs on every tuning scenario (random "
    "references of a root seed different from the evaluation set's, one of them started 3 m away with the "
    "heading reversed, and a random polygon with sharp corners) on the arc and pioneer plants without "
    "disturbance. Objective = geometric mean over those runs of (IAE / duration, i.e. the mean position error "
    "in m, plus 1.0 x the fraction of samples whose sent command is out of bounds): like the comparison's "
    "IAE / best, every run counts by its ratio, so no scenario dominates by its scale. The candidate with the "
    "lowest objective is kept. boundtrack is tuned the same way "
    "over its options (gain intervals, corner preview, speed law paper/projected, direction forward/reverse, "
    "drift observer gain; candidate 0: the paper's settings), with the floor planning on (plan = 5 s) in "
    "every candidate; controllers without a search space keep their defaults ('boundtrack-paper': the "
    "paper's controller as published; the unclipped 'fixed': kv = kw = 0.94). "
    "The Nav2 controllers' candidate 0 is Nav2's defaults. With --quick the options of quick_options (MPPI's "
    "smaller batch) are fixed in every candidate. Successive halving spends the runs on the promising "
    "candidates, the same way for every controller: the tuning set is split into 3 growing rungs (the far "
    "start; the corners and the second random reference; the other random references), every candidate runs "
    "the first rung, and after each rung the best third of the candidates still in (rounded up; candidate 0 "
    "always, so the defaults are scored on the whole set) run the next one, scored by the objective over all "
    "their runs so far; the candidate kept is the best of those that ran every rung."
)


def search_rng(controller: str, seed: int = TUNING_SEED) -> np.random.Generator:
    """The search's generator for ``controller``: from the tuning seed and a checksum of the name."""
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(controller.encode())]))


def _round4(x: float) -> float:
    return float(f"{x:.4g}")


def _rounded(value: float | int | str) -> float | int | str:
    return value if isinstance(value, (str, int)) else _round4(value)


def candidates(controller: str, budget: int, seed: int = TUNING_SEED,
               fixed: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """Candidate 0 (``{}``: the defaults) and ``budget - 1`` draws from :data:`SEARCH_SPACES` (numbers
    rounded to 4 significant digits, integers and choices as they are); ``fixed`` options are added to every
    candidate (``--quick``'s :data:`~boundtrack.experiments.compare.catalogue.QUICK_OPTIONS`)."""
    space = SEARCH_SPACES[controller]
    rng = search_rng(controller, seed)
    out: list[dict[str, Any]] = [{}]
    for _ in range(max(0, budget - 1)):
        out.append({p.name: _rounded(p.draw(rng)) for p in space})
    return [{**dict(fixed or {}), **c} for c in out]


def evaluate(controller: str, scenarios: Sequence[Scenario], plants: Sequence[str],
             candidate: Mapping[str, Any]) -> dict[str, Any]:
    """One candidate's objective (:data:`TUNING_PROCEDURE`): the task of the search. Returns
    ``{"objective": float or None (not finite), "samples": int, "terms": [float, ...]}`` (one term per run,
    scenario-major, in m; NaN where not finite): :func:`combined` scores several such results as one."""
    terms = []
    samples = 0
    for sc in scenarios:
        for plant in plants:
            row = run_one(sc, controller, plant, "none", candidate).row
            mean_err = row["iae"] / (row["samples"] * sc.reference.sample_time)
            terms.append(mean_err + VIOLATION_PENALTY * row["violations"] / row["samples"])
            samples += int(row["samples"])
    clean = [float(t) if math.isfinite(t) else math.nan for t in terms]
    return {"objective": _geomean(clean), "samples": samples, "terms": clean}


def _geomean(terms: Sequence[float]) -> float | None:
    # Geometric: a run's error counts by its ratio (the corners' errors are ~5x the smooth references').
    if not terms or not np.all(np.isfinite(terms)):
        return None
    obj = float(np.exp(np.mean(np.log(np.maximum(terms, MIN_TERM)))))
    return obj if math.isfinite(obj) else None


def combined(results: Sequence[Mapping[str, Any]]) -> float | None:
    """The objective over the runs of several :func:`evaluate` results (one candidate's rungs so far): the
    geometric mean of all their terms; None if any is not finite."""
    return _geomean([float(t) for r in results for t in r["terms"]])


def rungs(scenarios: Sequence[Scenario]) -> list[tuple[Scenario, ...]]:
    """The tuning set in :data:`RUNGS` growing parts: the far start alone (a 3 m reversed start and then the
    tracking of a random reference: the hardest single test), then the corners and the second random
    reference, then the other random references. A set without those names is split into consecutive parts
    as equal as possible."""
    by = {s.name: s for s in scenarios}
    randoms = [s for s in scenarios if s.name.startswith("tune-random-")]
    if "tune-far" in by and "tune-corners" in by and len(randoms) >= 2 and len(scenarios) == len(randoms) + 2:
        parts = [(by["tune-far"],), (by["tune-corners"], randoms[1]), (randoms[0], *randoms[2:])]
    else:
        split = np.array_split(np.arange(len(scenarios)), min(RUNGS, len(scenarios)))
        parts = [tuple(scenarios[i] for i in part) for part in split]
    return [part for part in parts if part]


def survivors(objectives: Mapping[int, float | None]) -> list[int]:
    """The candidates (indices) that run the next rung: the best 1 / :data:`KEEP_EVERY` of ``objectives``
    (rounded up; ties by index; None, not finite, never), and candidate 0 always. Sorted."""
    finite = sorted((o, j) for j, o in objectives.items() if o is not None)
    keep = {j for _, j in finite[:math.ceil(len(objectives) / KEEP_EVERY)]}
    return sorted(keep | ({0} & set(objectives)))


RunTasks = Callable[[list[Task], str, int], list[Any]]


def search(searched: Mapping[str, Sequence[Mapping[str, Any]]], scenarios: Sequence[Scenario],
           plants: Sequence[str], run: RunTasks) -> dict[str, dict[str, Any]]:
    """Successive halving (:data:`TUNING_PROCEDURE`) of every controller of ``searched`` (name: its
    candidates, :func:`candidates`) at once: each rung of :func:`rungs` is one call ``run(tasks, label,
    runs_per_task)`` that returns :func:`evaluate`'s results in task order (an executor's run), the tasks of
    every controller together. Tasks are keyed ``tune-<controller>-<j>-<rung>``. Returns each controller's
    :func:`choose` result, with every candidate's ``runs`` (how many it ran)."""
    parts = rungs(scenarios)
    alive = {name: list(range(len(cands))) for name, cands in searched.items()}
    done: dict[str, dict[int, list[dict[str, Any]]]] = {name: {j: [] for j in js} for name, js in alive.items()}
    for k, part in enumerate(parts):
        tasks = [Task(f"tune-{name}-{j:03d}-{k + 1}", evaluate, (name, part, tuple(plants), searched[name][j]))
                 for name, js in alive.items() for j in js]
        results = iter(run(tasks, f"tuning {k + 1}/{len(parts)}" if len(parts) > 1 else "tuning",
                           len(part) * len(plants)))
        for name, js in alive.items():
            for j in js:
                done[name][j].append(next(results))
        if k + 1 < len(parts):
            alive = {name: survivors({j: combined(done[name][j]) for j in js}) for name, js in alive.items()}
    out = {}
    for name, cands in searched.items():
        full = set(alive[name])
        res = choose(cands, [combined(done[name][j]) if j in full else None for j in range(len(cands))])
        for j, c in enumerate(res["candidates"]):
            c["runs"] = sum(len(r["terms"]) for r in done[name][j])
            if j not in full:
                c["objective_so_far"] = combined(done[name][j])
        out[name] = res
    return out


def choose(cands: Sequence[Mapping[str, Any]], objectives: Sequence[float | None]) -> dict[str, Any]:
    """The candidate with the lowest objective (candidate 0 if none is finite).

    Returns ``{"params", "objective", "default_objective", "candidates": [{"params", "objective"}...]}``.
    """
    results: list[dict[str, Any]] = [{"params": dict(c), "objective": o}
                                     for c, o in zip(cands, objectives, strict=True)]
    finite = [r for r in results if r["objective"] is not None]
    best = min(finite, key=lambda r: float(r["objective"])) if finite else results[0]
    return {"params": best["params"], "objective": best["objective"],
            "default_objective": results[0]["objective"], "candidates": results}


def tune(controller: str, scenarios: Sequence[Scenario], *, budget: int, seed: int = TUNING_SEED,
         plants: Sequence[str] = TUNING_PLANTS, executor: Executor | None = None,
         progress: ProgressCallback | None = None) -> dict[str, Any]:
    """Random search of :data:`SEARCH_SPACES` [``controller``] by successive halving (see
    :data:`TUNING_PROCEDURE` and :func:`search`), its tasks run by ``executor`` (default: in this process);
    see :func:`choose` for the result."""
    ex = executor if executor is not None else Executor(workers=0)

    def run(tasks: list[Task], label: str, _runs: int) -> list[Any]:
        return list(ex.run(tasks, label=f"{label} {controller}", progress=progress).results)

    return search({controller: candidates(controller, budget, seed)}, scenarios, plants, run)[controller]

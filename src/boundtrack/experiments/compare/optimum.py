"""The limit beside every row of the comparison: the open-loop optimum of each scenario x plant x disturbance.

For every group of the comparison (one scenario, one plant, one disturbance) the optimum is
:func:`boundtrack.optimal.optimal_for_scenario` on the scenario's reference, start, T0 and bounds, **on the
same plant model and under the same disturbance** as the group's runs: the ``pioneer`` groups are solved on the
Pioneer's dynamic model, the ``eq26`` groups with Eq. 26 applied to the commands (known in advance, as the
whole reference is), and the ``limits`` groups with the scenario's robot limits held on the applied commands
(what the ``actuator`` plant enforces on every controller). So every causal controller's run of that group is
a feasible point of the problem, and its IAE is >= the optimum (up to IPOPT being local: see :func:`bound_misses`).

Each problem is one task of the campaign's executor (so it runs in parallel and resumes from ``DIR/tasks``),
looked up first in an :class:`~boundtrack.io.optimal_cache.OptimalCache`. A failed solve is a result too:
its status is ``failed: <IPOPT status>`` and its row's ``iae_optimal`` / ``iae_ratio_optimal`` are empty.
Without the ``optimal`` extra (casadi) nothing is solved and every row says ``not-installed``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from boundtrack.experiments.compare.catalogue import Scenario
from boundtrack.experiments.compare.runs import OPTIMAL_COLUMNS, run_spec
from boundtrack.io.optimal_cache import OptimalCache
from boundtrack.optimal import optimal_for_scenario

#: Solver settings of every optimum of the comparison (part of the campaign's definition and of every cache
#: key). Two of :data:`~boundtrack.optimal.STARTS` and no basin hops, where :func:`optimal_for_scenario`'s
#: defaults try seven and two: on the 84 groups of the default comparison (a cold run with every start and
#: two hops) the best of ``boundtrack`` and ``boundtrack-reversed`` is within 2.2e-7 (relative) of the best
#: of them all on every arc group, and the Pioneer's start from its arc twin within 1.3e-7 of itself plus two
#: hops, at a quarter of the cost (docs/optimal.md).
OPTIMAL_OPTIONS: dict[str, Any] = {"starts": ["boundtrack", "boundtrack-reversed"], "hops": 0, "seed": 0,
                                   "max_iter": 3000, "tol": 1e-10}
#: ``optimal_status`` when casadi is not installed, and when the optimum was switched off (``--no-optimal``).
NOT_INSTALLED = "not-installed"
DISABLED = "disabled"
#: ``optimal_status`` of the rows of a plant left out of ``optimal_plants`` (``--optimal-plants``).
NOT_REQUESTED = "not-requested"
INSTALL_HINT = ("the open-loop optimum needs CasADi with IPOPT: pip install 'boundtrack[optimal]'; "
                "iae_optimal and iae_ratio_optimal are left empty")
#: Keys of :func:`optimal_task`'s result.
OPTIMUM_KEYS: tuple[str, ...] = ("iae", "status", "success", "message", "seconds", "cached", "path")
#: Relative tolerance of the bound check: a zero-violation run below optimum x (1 - BOUND_RTOL) is reported.
BOUND_RTOL = 1e-6


def optimal_missing() -> str | None:
    """None when the optimum can be solved here (casadi imports), else the one-line reason
    (:data:`INSTALL_HINT`)."""
    try:
        importlib.import_module("casadi")
    except ImportError:
        return INSTALL_HINT
    return None


class _Recording:
    """A cache wrapper that remembers whether the first ``get`` (the group's own problem) was a hit; later ones
    are a dynamic plant's look-up of its kinematic twin, which do not make the group's optimum cached."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.hit, self._asked = inner, False, False

    def get(self, key: str) -> Any:
        found = self.inner.get(key)
        if not self._asked:
            self.hit, self._asked = found is not None, True
        return found

    def put(self, key: str, result: Any) -> None:
        self.inner.put(key, result)


def optimal_task(scenario: Scenario, plant: str, disturbance: str, cache_dir: str | None,
                 keep_path: bool = False, options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The optimum of one group as a task of the executor, JSON-ready.

    Returns ``{"iae" (m s, NaN unless solved), "status", "success", "message", "seconds" (s of solving, 0 on
    a cache hit), "cached", "path" ((N+1, 2) m of the optimal commands replayed, or None unless ``keep_path``
    and solved), "cache_rejected" (a line per cache entry found but not used: damaged or edited)}``.
    ``cache_dir``: the folder of the :class:`~boundtrack.io.optimal_cache.OptimalCache`
    (None: no cache); ``options``: the solver settings (default :data:`OPTIMAL_OPTIONS`). Never raises for a
    solver failure; a missing casadi gives :data:`NOT_INSTALLED`.
    """
    spec = run_spec(scenario, "boundtrack-paper", plant, disturbance)
    dist = spec.disturbance.build(spec.rng())
    store = OptimalCache(cache_dir) if cache_dir else None
    cache = _Recording(store) if store is not None else None
    try:
        res = optimal_for_scenario(scenario, plant, disturbance=dist, cache=cache,
                                   limits=spec.limits.build() if scenario.robot_limits else None,
                                   **dict(OPTIMAL_OPTIONS if options is None else options))
    except ImportError:
        return {"iae": math.nan, "status": NOT_INSTALLED, "success": False, "message": INSTALL_HINT,
                "seconds": 0.0, "cached": False, "path": None, "cache_rejected": []}
    except ValueError as exc:  # e.g. a disturbance the open-loop optimum cannot know in advance
        return {"iae": math.nan, "status": "unsupported", "success": False, "message": str(exc),
                "seconds": 0.0, "cached": False, "path": None, "cache_rejected": []}
    hit = bool(cache is not None and cache.hit)
    return {"iae": res.iae if res.success else math.nan,
            "status": res.status if res.success else f"failed: {res.status}",
            "success": bool(res.success), "message": res.message, "seconds": 0.0 if hit else res.solve_seconds,
            "cached": hit, "path": res.states[:, :2] if keep_path and res.success else None,
            "cache_rejected": list(store.rejected) if store is not None else []}


def attach_optimum(rows: Sequence[dict[str, Any]], optima: Mapping[tuple[str, str, str], Mapping[str, Any]],
                   default_status: str) -> None:
    """Fill :data:`OPTIMAL_COLUMNS` of every row in place from ``optima[(scenario, plant, disturbance)]``.

    ``iae_ratio_optimal`` = ``iae / iae_optimal``; both are None (empty cells) where the optimum is not a
    success or is 0 (a ratio to 0 is undefined). Rows of a group without an entry get ``default_status``.
    """
    for r in rows:
        r.update(dict.fromkeys(OPTIMAL_COLUMNS))
        opt = optima.get((r["scenario"], r["plant"], r["disturbance"]))
        if opt is None:
            r["optimal_status"] = default_status
            continue
        ok = bool(opt["success"]) and math.isfinite(opt["iae"])
        r["iae_optimal"] = float(opt["iae"]) if ok else None
        r["iae_ratio_optimal"] = float(r["iae"]) / float(opt["iae"]) if ok and opt["iae"] > 0 else None
        r["optimal_status"] = str(opt["status"])


def geomean(values: Sequence[float]) -> float | None:
    """Geometric mean of positive finite values; None when there are none."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x) and x > 0], dtype=float)
    return float(np.exp(np.mean(np.log(v)))) if v.size else None


def bound_misses(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Zero-violation rows whose IAE is below their group's optimum by more than :data:`BOUND_RTOL`.

    They cannot exist for the true optimum; where one does, IPOPT returned a local optimum worse than that
    controller's run (the optimum is an upper estimate). Rows of controllers that send out-of-bound commands
    are not counted: the bound does not apply to them.
    """
    out = []
    for r in rows:
        opt = r.get("iae_optimal")
        if opt is None or r["violations"]:
            continue
        if r["iae"] < opt * (1.0 - BOUND_RTOL):
            out.append({"scenario": r["scenario"], "plant": r["plant"], "disturbance": r["disturbance"],
                        "controller": r["controller"], "iae": r["iae"], "iae_optimal": opt})
    return out

"""One run of the comparison: a controller of the line-up on a scenario, plant and disturbance."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from boundtrack.control.base import Status
from boundtrack.experiments.compare.catalogue import LINEUP, Scenario
from boundtrack.experiments.run import execute
from boundtrack.sim.metrics import PATH_FOLLOWING
from boundtrack.spec import RunSpec, with_changes

#: Convergence threshold of the error (m) for convergence_time / convergence_ratio.
THRESHOLD = 0.05
DISTURBANCES: tuple[str, ...] = ("none", "eq26")
#: Statuses meaning the sent command differs from the law's output because of the bounds.
SATURATING: frozenset[str] = frozenset({Status.CLIPPED, Status.SCALED, Status.INFEASIBLE_W, Status.INFEASIBLE_V,
                                       Status.STOP})

#: Columns the open-loop optimum of the row's group adds (:mod:`~boundtrack.experiments.compare.optimum`).
OPTIMAL_COLUMNS: tuple[str, ...] = ("iae_optimal", "iae_ratio_optimal", "optimal_status")
#: The path-following figures of each row (:func:`boundtrack.sim.metrics.path_following`).
PATH_COLUMNS: tuple[str, ...] = PATH_FOLLOWING
#: Columns of comparison.csv, in order (:func:`run_one` fills all but :data:`OPTIMAL_COLUMNS`).
ROW_COLUMNS: tuple[str, ...] = (
    "scenario", "group", "controller", "plant", "disturbance", "samples", "iae", "error_after_convergence_max",
    "convergence_time", "reach_bound", "convergence_ratio", "cost", "violations", "saturated", "max_abs_v",
    "max_abs_w", *PATH_COLUMNS, "compute_median_us", "compute_p99_us", *OPTIMAL_COLUMNS,
)


@dataclass(frozen=True, eq=False)
class CompareRun:
    """One row of comparison.csv (:data:`ROW_COLUMNS`), the robot's path (N, 2) m, the controller's compute
    per sample (N,) us, and the run's full specification."""

    row: dict[str, Any]
    path: np.ndarray
    compute_us: np.ndarray
    spec: RunSpec


def run_spec(scenario: Scenario, controller: str, plant: str, disturbance: str,
             params: Mapping[str, Any] | None = None) -> RunSpec:
    """The full specification of one comparison run: the scenario with the line-up's ``controller`` (its
    options updated by ``params``), ``plant`` and ``disturbance`` kinds.

    A scenario with robot limits (acceleration, wheel speeds) keeps its ``actuator`` plant, around ``plant``;
    and there the baselines that bound their own commands (``limit_mode`` clip or scale; MPPI, RPP and Graceful,
    whose bounds are a clip or a regulation rule) run with the velocity smoother after them (``smoother =
    true``), the pipeline people use, RPP in its dynamic-window variant (``dynamic_window = true``); the MPC
    and the NMPC hold the limits in their optimisation.
    """
    ctl = {**LINEUP[controller].model_dump(), **dict(params or {})}
    if scenario.robot_limits and "smoother" in ctl and ctl.get("limit_mode", "regulated") in ("clip", "scale",
                                                                                              "regulated"):
        ctl["smoother"] = True
    if scenario.robot_limits and "dynamic_window" in ctl:
        ctl["dynamic_window"] = True
    plant_spec: dict[str, Any] = {"kind": plant}
    if scenario.spec.plant.kind == "actuator":
        plant_spec = {"kind": "actuator", "base": plant}
    # One convergence threshold for every row (a scenario's own metrics settings are for its own runs).
    return with_changes(scenario.spec, {("controller",): ctl, ("plant",): plant_spec,
                                        ("disturbance",): {"kind": disturbance},
                                        ("metrics",): {"convergence_threshold": THRESHOLD, "steady_after": None}},
                        source=f"{scenario.name}/{controller}")


def run_one(scenario: Scenario, controller: str, plant: str, disturbance: str,
            params: Mapping[str, Any] | None = None) -> CompareRun:
    """Run one controller of :data:`LINEUP` on one scenario (the scenario's reference built once).

    ``violations`` counts samples whose *sent* command is outside the bounds, or breaks a robot limit of the
    scenario (relative tolerance 1e-9; :func:`boundtrack.core.limits.violations`);
    ``saturated`` the samples whose status is in :data:`SATURATING`. Every controller is timed through the
    same :meth:`Controller.step` call. The run is :func:`boundtrack.experiments.run.execute` of :func:`run_spec`
    on the scenario's reference, built once.
    """
    spec = run_spec(scenario, controller, plant, disturbance, params)
    run, s = execute(spec, reference=scenario.reference)  # the one way a specification is run
    row = {
        "scenario": scenario.name, "group": scenario.group, "controller": controller, "plant": plant,
        "disturbance": disturbance, "samples": s["samples"], "iae": s["iae"],
        "error_after_convergence_max": s["error_after_convergence_max"],
        "convergence_time": s["convergence_time"], "reach_bound": s["reach_bound"],
        "convergence_ratio": s["convergence_ratio"], "cost": s["cost"], "violations": s["violations"],
        "saturated": int(np.isin(run["status"], sorted(SATURATING)).sum()),
        "max_abs_v": s["max_abs_v"], "max_abs_w": s["max_abs_w"], **{k: s[k] for k in PATH_COLUMNS},
        "compute_median_us": s["solve_time_us_median"], "compute_p99_us": s["solve_time_us_p99"],
    }
    return CompareRun(row, np.column_stack((run["x"], run["y"])), run["solve_time_us"], spec)


def run_task(scenario: Scenario, controller: str, plant: str, disturbance: str,
             params: Mapping[str, Any] | None = None, keep_path: bool = False) -> dict[str, Any]:
    """:func:`run_one` as a task of the executor: ``{"row", "path" ((N, 2) m, or None unless ``keep_path``),
    "compute_us" (N,)}``, JSON-ready."""
    one = run_one(scenario, controller, plant, disturbance, params)
    return {"row": one.row, "path": one.path if keep_path else None, "compute_us": one.compute_us}

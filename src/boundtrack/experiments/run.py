"""One run from its specification, and its folder: ``timeseries.csv``, ``summary.json`` and figures
(docs/outputs.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from boundtrack._version import __version__
from boundtrack.core.reference import Reference
from boundtrack.io.atomic import staged_dir, write_json
from boundtrack.io.tables import write_columns
from boundtrack.sim.loop import COLUMNS, RunResult, simulate
from boundtrack.sim.metrics import summarize
from boundtrack.spec import RunSpec, spec_to_json


def execute(spec: RunSpec, *, reference: Reference | None = None) -> tuple[RunResult, dict[str, Any]]:
    """Simulate ``spec``; return the run and its summary (SPEC §4 metrics, and the full resolved spec).

    ``reference``: ``spec.build_reference()`` built already (a sweep builds each distinct one once).
    Deterministic: the only randomness is the run's generator, ``default_rng(spec.seed)``.
    """
    if reference is None:
        reference = spec.build_reference()
    run = simulate(spec.build_controller(), spec.build_plant(), reference, spec.resolved_start(reference),
                   disturbance=spec.disturbance.build(spec.rng()), actuator=spec.plant.actuator(), name=spec.name,
                   limits=spec.limits.build(), spec=spec)
    m = spec.metrics
    metrics = summarize(run, threshold=m.convergence_threshold, steady_after=m.steady_after)
    summary = {"name": spec.name, "description": spec.description, "boundtrack_version": __version__,
               "spec": spec_to_json(spec), **metrics}
    return run, summary


def write_run(out_dir: str | Path, run: RunResult, summary: dict[str, Any], *, figures: bool = True) -> Path:
    """Write ``out_dir/<run name>/`` whole or not at all; return its path."""
    final = Path(out_dir) / run.name
    with staged_dir(final) as tmp:
        write_columns(tmp / "timeseries.csv", {c: run[c] for c in COLUMNS})
        write_json(tmp / "summary.json", summary)
        if figures:
            from boundtrack.plot import runs as plots

            lim = run.limits
            plots.save(plots.figure_path(run, f"{run.name}: path"), str(tmp / "path.png"))
            plots.save(plots.figure_errors(run), str(tmp / "errors.png"))
            if lim is not None:
                plots.save(plots.figure_commands(run, lim.v_max, lim.w_max), str(tmp / "commands.png"))
            plots.save(plots.figure_gains(run), str(tmp / "gains.png"))
    return final

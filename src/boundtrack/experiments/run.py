"""One scenario run, and its folder: ``timeseries.csv``, ``summary.json`` and figures (README, "Output files")."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from boundtrack._version import __version__
from boundtrack.io.atomic import staged_dir, write_json
from boundtrack.io.scenarios import Scenario
from boundtrack.io.tables import write_table
from boundtrack.sim.loop import COLUMNS, RunResult, simulate
from boundtrack.sim.metrics import summarize


def execute(scn: Scenario, *, progress: Callable[[int, int], None] | None = None
            ) -> tuple[RunResult, dict[str, Any]]:
    """Simulate ``scn``; return the run and its summary (SPEC §4 metrics plus the settings used).

    ``progress(done, total)`` is passed to :func:`boundtrack.sim.loop.simulate` (called every ~1 % of the
    samples).
    """
    reference = scn.build_reference()
    run = simulate(scn.build_controller(), scn.build_plant(), reference, scn.start,
                   disturbance=scn.build_disturbance(), actuator=scn.build_actuator(), name=scn.name,
                   progress=progress)
    m = scn.metrics
    summary = summarize(run, v_max=scn.limits.v_max, w_max=scn.limits.w_max,
                        threshold=m.get("convergence_threshold", 0.05), steady_after=m.get("steady_after"))
    summary = {
        "name": scn.name,
        "description": scn.description,
        "boundtrack_version": __version__,
        "settings": {
            "sample_time": scn.sample_time, "start": list(scn.start),
            "limits": {"v_max": scn.limits.v_max, "w_max": scn.limits.w_max},
            "reference": {k: (list(v) if isinstance(v, tuple) else v) for k, v in scn.reference.items()},
            "controller": scn.controller, "plant": scn.plant, "disturbance": scn.disturbance, "seed": scn.seed,
        },
        **summary,
    }
    return run, summary


def write_run(out_dir: str | Path, run: RunResult, summary: dict[str, Any], scn: Scenario, *,
              figures: bool = True, fmt: str = "csv") -> Path:
    """Write ``out_dir/<run name>/`` whole or not at all; return its path.

    The time series is ``timeseries.csv`` or, with ``fmt="parquet"``, ``timeseries.parquet`` (docs/outputs.md).
    Figures of long runs draw at most :data:`boundtrack.plot.MAX_POINTS` points per line; the table has every
    sample.
    """
    final = Path(out_dir) / run.name
    with staged_dir(final) as tmp:
        write_table(tmp / "timeseries", {c: run[c] for c in COLUMNS}, fmt)
        write_json(tmp / "summary.json", summary)
        if figures:
            from boundtrack.plot import runs as plots
            from boundtrack.plot import save

            save(plots.figure_path(run, f"{run.name}: path"), tmp / "path.png")
            save(plots.figure_errors(run), tmp / "errors.png")
            save(plots.figure_commands(run, scn.limits.v_max, scn.limits.w_max), tmp / "commands.png")
            save(plots.figure_gains(run), tmp / "gains.png")
    return final

"""One run from its specification, and its folder: ``timeseries.csv``, ``summary.json`` and figures
(docs/outputs.md)."""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from boundtrack._version import __version__
from boundtrack.core.path import TimedPath
from boundtrack.core.reference import Reference
from boundtrack.io.atomic import staged_dir, write_json
from boundtrack.io.tables import Coded, write_table
from boundtrack.sim.loop import COLUMNS, RunResult, simulate
from boundtrack.sim.metrics import summarize
from boundtrack.spec import RunSpec, spec_to_json


def _return_free_heap() -> None:
    """Give the C heap's free pages back to the system (glibc's ``malloc_trim``; nothing elsewhere).

    numpy's temporaries of building a long reference come from the heap once glibc has raised its mmap
    threshold, and stay in the process's resident memory after they are freed; trimming before a long run
    keeps them out of its peak (measured for a 10^6-row CSV, benchmarks/bench_long.py: 83 MB before the loop,
    52 MB before writing).
    """
    try:
        trim = ctypes.CDLL(None).malloc_trim  # the symbols already loaded: glibc's, on Linux
    except (OSError, AttributeError):
        return
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    trim(0)


def execute(spec: RunSpec, *, reference: Reference | None = None,
            progress: Callable[[int, int], None] | None = None) -> tuple[RunResult, dict[str, Any]]:
    """Simulate ``spec``; return the run and its summary (the metrics of docs/outputs.md, the full resolved spec,
    what the reference asks beyond the limits as ``reference_violations`` (:meth:`Reference.violations`), and for a
    path how it follows the points as ``path`` (:meth:`TimedPath.report`)).

    The run has the reference's samples, and ``spec.run.hold_after`` s more past its end (the reference holding
    its last point: what the controller does after the end); its metrics cover every sample.

    ``reference``: ``spec.build_reference()`` built already (a sweep builds each distinct one once).
    Deterministic: the only randomness is the run's generator, ``default_rng(spec.seed)``.
    ``progress(done, total)`` is passed to :func:`boundtrack.sim.loop.simulate` (called every ~1 % of the
    samples).
    """
    if reference is None:
        reference = spec.build_reference()
    _return_free_heap()  # the reference's temporaries (~80 MB for 10^6 samples) before the log is allocated
    run = simulate(spec.build_controller(), spec.build_plant(), reference, spec.resolved_start(reference),
                   disturbance=spec.disturbance.build(spec.rng()), actuator=spec.plant.actuator(), name=spec.name,
                   steps=spec.run.steps(reference), limits=spec.limits.build(), spec=spec, progress=progress)
    m = spec.metrics
    metrics = summarize(run, threshold=m.convergence_threshold, steady_after=m.steady_after)
    summary = {"name": spec.name, "description": spec.description, "boundtrack_version": __version__,
               "spec": spec_to_json(spec), **metrics,
               "reference_violations": reference.violations(spec.limits.build())}
    if isinstance(reference, TimedPath):
        summary["path"] = reference.report()
    return run, summary


def execute_many(specs: Sequence[RunSpec], references: Sequence[Reference], *, batched: bool = True,
                 threads: int | None = 1) -> list[dict[str, Any]]:
    """The summaries of :func:`execute` for many specs, each on its built reference, in order.

    ``batched``: the specs the batched engine can run (:func:`boundtrack.experiments.batched.unbatchable`) run
    together in one compiled call on ``threads`` numba threads; their summaries hold the same metrics bit for
    bit, except the wall-clock ``solve_time_us_*`` (the batch's time per robot-sample), and not what only
    :func:`execute` adds (name, description, version, spec, ``reference_violations``, ``path``). The others,
    or all with ``batched=False`` or without numba, run one by one through :func:`execute`.
    """
    from boundtrack.experiments.batched import batchable, execute_batch
    from boundtrack.sim.batch import available

    out: list[dict[str, Any] | None] = [None] * len(specs)
    together = [i for i, spec in enumerate(specs) if batchable(spec)] if batched else []
    if together and available():
        got = execute_batch([specs[i] for i in together], [references[i] for i in together], threads=threads)
        for i, summary in zip(together, got, strict=True):
            out[i] = summary
    for i, (spec, ref) in enumerate(zip(specs, references, strict=True)):
        if out[i] is None:
            out[i] = execute(spec, reference=ref)[1]
    return [s for s in out if s is not None]


def write_run(out_dir: str | Path, run: RunResult, summary: dict[str, Any], *, figures: bool = True,
              fmt: str = "csv") -> Path:
    """Write ``out_dir/<run name>/`` whole or not at all (it replaces an earlier one whole); return its path."""
    final = Path(out_dir) / run.name
    with staged_dir(final) as tmp:
        write_run_files(tmp, run, summary, figures=figures, fmt=fmt)
    return final


def timeseries_columns(run: RunResult) -> dict[str, Any]:
    """The columns of ``timeseries.csv`` / ``.parquet`` in :data:`COLUMNS` order, without copies: the run's own
    arrays, and ``status`` as :class:`boundtrack.io.tables.Coded` (its codes and names, never one string per row)."""
    cols: dict[str, Any] = {c: run[c] for c in COLUMNS if c != "status"}
    cols["status"] = Coded(*run.status_table())
    return {c: cols[c] for c in COLUMNS}


def write_run_files(folder: Path, run: RunResult, summary: dict[str, Any], *, figures: bool = True,
                    fmt: str = "csv") -> None:
    """Write a run's files into ``folder`` (a staging folder of :func:`boundtrack.io.atomic.staged_dir`).

    The time series is ``timeseries.csv`` or, with ``fmt="parquet"``, ``timeseries.parquet`` (docs/outputs.md).
    Figures of long runs draw at most :data:`boundtrack.plot.MAX_POINTS` points per line; the table has every
    sample.
    """
    _return_free_heap()  # the summary's temporaries: pyarrow and matplotlib allocate outside glibc's heap
    write_table(folder / "timeseries", timeseries_columns(run), fmt)
    write_json(folder / "summary.json", summary)
    if figures:
        from boundtrack.plot import runs as plots
        from boundtrack.plot import save

        lim = run.limits
        save(plots.figure_path(run, f"{run.name}: path"), folder / "path.png")
        save(plots.figure_errors(run), folder / "errors.png")
        if lim is not None:
            save(plots.figure_commands(run, lim.v_max, lim.w_max), folder / "commands.png")
        save(plots.figure_gains(run), folder / "gains.png")

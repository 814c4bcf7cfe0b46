"""Long inputs: ``boundtrack run --reference`` on a 10^6-row reference CSV.

Builds the CSV in a temporary folder (a figure-eight of :func:`boundtrack.core.reference.figure_eight` at
0.3 m/s, T0 = 0.1 s: 10^6 samples, 27.8 h of reference), then runs the CLI in a fresh subprocess three times
(CSV without figures, CSV with figures, Parquet without figures) and reports each one's wall time, the peak
resident memory of that child (``os.wait4``'s rusage, so each run is measured alone), the size of the time
series and whether the progress bar was shown. Targets: <= 20 s and <= 500 MB on the 2-core machine.
``python benchmarks/bench_long.py [ROWS]``.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from boundtrack.core.reference import figure_eight
from boundtrack.io.tables import write_columns

ROWS = 1_000_000
TARGET_S, TARGET_MB = 20.0, 500.0


def make_reference(path: Path, rows: int = ROWS) -> Path:
    """A feasible reference CSV (t, x, y) of ``rows`` samples at T0 = 0.1 s."""
    t0, speed, size = 0.1, 0.3, 20.0
    omega = speed / (size * np.sqrt(2.0))
    laps = (rows - 1) * t0 * omega / (2 * np.pi)
    ref = figure_eight((0.0, 0.0), size, speed, t0, laps=laps)
    write_columns(path, {"t": ref.t, "x": ref.xy[:, 0], "y": ref.xy[:, 1]})
    return path


def run_cli(args: list[str], logs: Path) -> dict[str, object]:
    """Run ``python -m boundtrack ARGS``; wall time (s), peak RSS of that child alone (MB), exit code, stderr."""
    with open(logs / "stdout", "w+") as out, open(logs / "stderr", "w+") as err:
        tic = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "boundtrack", *args], stdout=out, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)  # this child's own rusage (ru_maxrss in KiB on Linux)
        wall = time.perf_counter() - tic
        proc.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "peak_mb": usage.ru_maxrss / 1024.0,
                "rc": proc.returncode, "stderr": err.read()}


def measure(rows: int = ROWS) -> list[dict[str, object]]:
    results = []
    with tempfile.TemporaryDirectory(prefix="bt-long-") as tmp:
        d = Path(tmp)
        ref = make_reference(d / "long.csv", rows)
        mb_in = ref.stat().st_size / 1e6
        for label, extra, table in (("CSV, no figures", ["--no-figures"], "timeseries.csv"),
                                    ("CSV, with figures", [], "timeseries.csv"),
                                    ("Parquet, no figures", ["--no-figures", "--format", "parquet"],
                                     "timeseries.parquet")):
            out = d / f"out-{len(results)}"
            r = run_cli(["run", "--reference", str(ref), "--out", str(out), *extra], d)
            folder = out / "long"
            r.update(label=label, input_mb=mb_in,
                     table_mb=(folder / table).stat().st_size / 1e6 if (folder / table).is_file() else float("nan"),
                     progress="run long [" in r["stderr"])
            results.append(r)
    return results


def main(rows: int = ROWS) -> str:
    res = measure(rows)
    load = os.getloadavg()
    lines = [
        "## Long inputs: a 10^6-row reference CSV through `boundtrack run`",
        "",
        f"{platform.machine()}, {os.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} "
        f"(1 / 5 / 15 min) at the end; {rows} rows; each run a fresh process, its peak RSS from os.wait4.",
        "",
        "| run | wall (s) | CPU (s) | peak RSS (MB) | input CSV (MB) | time series (MB) | progress bar | exit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in res:
        lines.append(f"| {r['label']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['peak_mb']:.0f} "
                     f"| {r['input_mb']:.0f} | {r['table_mb']:.0f} | {'yes' if r['progress'] else 'no'} | {r['rc']} |")
    lines += ["", f"Targets: <= {TARGET_S:g} s and <= {TARGET_MB:g} MB per run. CPU is the child's user + "
              "system time: on a loaded machine it is the better guide to what an idle one would take."]
    text = "\n".join(lines) + "\n"
    sys.stdout.write(text)
    for r in res:
        if r["rc"] != 0:
            sys.stderr.write(f"{r['label']}: exit {r['rc']}: {str(r['stderr'])[-500:]}\n")
    return text


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else ROWS)

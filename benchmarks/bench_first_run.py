"""The first run on a machine: ``boundtrack run paper-4.4-nlp`` with numba's cache empty (cold), then again (warm).

Each run is a fresh subprocess of this interpreter's ``boundtrack`` with ``NUMBA_CACHE_DIR`` set to a new temporary
folder: numba then neither reads nor writes the cache beside the installed sources, exactly as on a machine that
has never compiled the kernel; the second run finds the kernel there. Reports the wall time of each run, the line
the command prints while it compiles (and when it appears), the CPU time of each run (about the wall time of a
quiet machine: the compile is single-threaded), and the load average around. Targets: cold <= 30 s on
a quiet 2-core machine (aim <= 10 s), and the user told why it waits. ``python benchmarks/bench_first_run.py``.
"""

from __future__ import annotations

import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S, AIM_S = 30.0, 10.0
COMMAND = ["run", "paper-4.4-nlp", "--no-figures"]


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("boundtrack")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "boundtrack.cli.main"]


def run_once(cache: Path, out: Path) -> dict[str, object]:
    """One ``boundtrack run`` with numba's cache in ``cache``: wall s, the first stderr line and when it came."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MPLBACKEND="Agg")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.Popen([*_cli(), *COMMAND, "--out", str(out)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, bufsize=0)
    assert proc.stderr is not None
    first = proc.stderr.read(1)  # unbuffered: one byte; the compile line is flushed before the compile starts
    said_at = time.perf_counter() - start if first else None
    _, rest = proc.communicate()
    wall = time.perf_counter() - start
    err = (first + rest).decode(errors="replace").strip()
    if proc.returncode != 0:
        raise SystemExit(f"bench_first_run: boundtrack exited {proc.returncode}: {err}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the child is reaped: its CPU time is counted
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "stderr": err, "said_after_s": said_at}


def main() -> str:
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bt-first-run-") as tmp:
        cache, out = Path(tmp) / "numba-cache", Path(tmp) / "out"
        cache.mkdir()
        cold = run_once(cache, out)
        warm = run_once(cache, out)
    load1 = os.getloadavg()[0]
    rows = []
    for name, r in (("cold (empty numba cache)", cold), ("warm (cached)", warm)):
        said = r["stderr"] or "(nothing)"
        at = "" if r["said_after_s"] is None else f" (after {r['said_after_s']:.1f} s)"
        rows.append(f"| {name} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {said}{at} |")
    verdict = "met" if float(cold["wall_s"]) <= TARGET_S else "NOT met"  # type: ignore[arg-type]
    return "\n".join([
        "## First run: the solver's compile (`benchmarks/bench_first_run.py`)",
        "",
        f"Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPUs; load average {load0:.1f} "
        f"before, {load1:.1f} after (shared machine). `boundtrack {' '.join(COMMAND)}` in a fresh process, "
        "NUMBA_CACHE_DIR a new empty folder (cold), then the same folder (warm).",
        "",
        "| run | wall s | CPU s | stderr |",
        "|---|---|---|---|",
        *rows,
        "",
        f"Target: cold <= {TARGET_S:.0f} s on a quiet 2-core machine ({verdict} here in wall time), aim <= "
        f"{AIM_S:.0f} s. The compile is single-threaded, so the CPU time (user + system of the child) is about the "
        "wall time a quiet machine would take. The compile is said once, with its time, and only on a cache miss.",
    ])


if __name__ == "__main__":
    print(main())

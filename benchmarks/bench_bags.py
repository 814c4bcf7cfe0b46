"""Benchmark of ``boundtrack export``: a 10^4-sample case-study run with its scans to a ROS 2 bag.

A real episode (room, seed 0) is repeated end to end to 10^4 samples (t = 0.2 n s), written as a run folder
by :func:`boundtrack.experiments.reach.write_episode_data`, then exported to MCAP and to sqlite3 with the
CLI's progress bar on stderr. Target: <= 10 s. ``python benchmarks/bench_bags.py``.
"""

from __future__ import annotations

import dataclasses
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from boundtrack.casestudy import EpisodeConfig, builtin, run_episode
from boundtrack.cli.export import write_bag
from boundtrack.experiments.reach import write_episode_data

SAMPLES = 10_000


def long_run(folder: Path, samples: int = SAMPLES) -> Path:
    """Write a case-study run folder of ``samples`` samples (a real episode, repeated) into ``folder``."""
    res = run_episode(builtin("room"), np.random.default_rng(0), EpisodeConfig(time_limit=30.0))
    n = res.arrays["t"].size
    idx = np.arange(samples) % n
    arrays = {k: v[idx] for k, v in res.arrays.items()}
    arrays["t"] = res.config.sample_time * np.arange(samples)
    folder.mkdir(parents=True, exist_ok=True)
    write_episode_data(folder, dataclasses.replace(res, arrays=arrays), seed=0)
    return folder


def measure(samples: int = SAMPLES) -> dict[str, tuple[float, int]]:
    """Wall time (s) and size (bytes) of the export per storage."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        run = long_run(Path(tmp) / "run", samples)
        for storage, name in (("mcap", "run.mcap"), ("sqlite3", "run_sqlite3")):
            target = Path(tmp) / name
            tic = time.perf_counter()
            write_bag(run, target, storage=storage)
            el = time.perf_counter() - tic
            size = target.stat().st_size if target.is_file() else sum(p.stat().st_size for p in target.iterdir())
            out[storage] = (el, size)
    return out


def markdown(results: dict[str, tuple[float, int]], samples: int = SAMPLES) -> str:
    lines = ["## ROS 2 bag export (case study, with scans)", "",
             f"Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}; {samples} samples "
             "of 361 beams; 7 topics (/tf, /odom, /cmd_vel, /estimate, /scan, /person, /map_markers).", "",
             "| storage | export s | MB |", "|---|---|---|"]
    for storage, (el, size) in results.items():
        lines.append(f"| {storage} | {el:.2f} | {size / 1e6:.1f} |")
    lines += ["", "Target: <= 10 s for 10^4 samples with scans, progress shown."]
    return "\n".join(lines) + "\n"


def main() -> str:
    """Run the benchmark, print its Markdown section and return it."""
    text = markdown(measure())
    print(text)
    return text


if __name__ == "__main__":
    main()
    sys.exit(0)

"""Benchmark of the case study's per-sample pipeline: scan, SLAM, detection, planning,
control. Runs seeded episodes in each built-in world and reports the median and p99 of the whole sample
and each stage's share of the time, as a Markdown section. ``python benchmarks/bench_reach.py``.
"""

from __future__ import annotations

import platform
import sys

import numpy as np

from boundtrack.casestudy import STAGES, EpisodeConfig, builtin, run_episode
from boundtrack.casestudy.campaign import episode_rngs


def measure(worlds: tuple[str, ...] = ("free", "room", "corridor"), episodes: int = 10, seed: int = 99
            ) -> dict[str, np.ndarray]:
    """Per-sample stage timings (s), shape (samples, 5), per world."""
    out = {}
    for w in worlds:
        rows = [run_episode(builtin(w), rng, EpisodeConfig()).arrays["timings"] for rng in episode_rngs(seed, episodes)]
        out[w] = np.vstack(rows)
    return out


def markdown(timings: dict[str, np.ndarray]) -> str:
    lines = ["## Case study pipeline (per 0.2 s sample)", "",
             (f"Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}; "
             "one core, seeded episodes (10 per world)."), "",
             "| world | samples | median ms | p99 ms | " + " | ".join(f"{s} %" for s in STAGES) + " |",
             "|---|---|---|---|" + "---|" * len(STAGES)]
    allt = []
    for w, tm in timings.items():
        total = tm.sum(axis=1)
        allt.append(tm)
        share = 100 * tm.sum(axis=0) / total.sum()
        lines.append(f"| {w} | {tm.shape[0]} | {1e3 * np.median(total):.2f} | {1e3 * np.percentile(total, 99):.2f} | "
                     + " | ".join(f"{v:.0f}" for v in share) + " |")
    tm = np.vstack(allt)
    total = tm.sum(axis=1)
    share = 100 * tm.sum(axis=0) / total.sum()
    lines.append(f"| **all** | {tm.shape[0]} | {1e3 * np.median(total):.2f} | {1e3 * np.percentile(total, 99):.2f} | "
                 + " | ".join(f"{v:.0f}" for v in share) + " |")
    lines += ["", "Targets: median <= 20 ms, p99 <= 100 ms."]
    return "\n".join(lines) + "\n"


def main() -> str:
    """Run the benchmark, print its Markdown section and return it."""
    text = markdown(measure())
    sys.stdout.write(text)
    return text


if __name__ == "__main__":
    main()

"""Compute per sample of every controller of ``boundtrack compare`` (issue 4), side by side in one run.

``main()`` prints (and returns) a Markdown section: median and p99 wall time per control sample
(microseconds) of each controller, pooled over the same closed-loop runs (arc plant, default parameters),
and the ratio of each median to boundtrack's. All controllers are timed through ``Controller.step``, the only
call the simulator makes (reference look-up and input checks included). Runs are interleaved controller by
controller within each scenario so that machine drift hits all of them alike.
"""

from __future__ import annotations

import os
import platform

import numpy as np

from boundtrack.experiments.compare import CONTROLLERS, make_controller, scenario_catalogue
from boundtrack.sim import make_plant, simulate

SCENARIOS = ("paper-4.1-square", "paper-4.4-nlp", "figure-eight", "far-figure-eight", "random-01", "random-02")
ROUNDS = 3  # every scenario x controller is run ROUNDS times; per sample, the fastest round is kept


def measure() -> dict[str, np.ndarray]:
    """Per-sample compute (us) of each controller, pooled over SCENARIOS."""
    cat = scenario_catalogue()
    pooled: dict[str, list[np.ndarray]] = {c: [] for c in CONTROLLERS}
    for name in SCENARIOS:
        sc = cat[name]
        t0 = sc.reference.sample_time
        best: dict[str, np.ndarray] = {}
        for _ in range(ROUNDS):
            for key in pooled:
                ctl = make_controller(key, sc.limits, t0)
                us = simulate(ctl, make_plant("arc", t0), sc.reference, sc.start)["solve_time_us"]
                best[key] = us if key not in best else np.minimum(best[key], us)
        for key, us in best.items():
            pooled[key].append(us)
    return {k: np.concatenate(v) for k, v in pooled.items()}


def main() -> str:
    times = measure()
    ref = float(np.median(times["boundtrack"]))
    lines = [
        "## Compute per control sample, all controllers side by side",
        "",
        f"{platform.machine()}, {os.cpu_count()} cores; scenarios {', '.join(SCENARIOS)} on the arc plant, "
        f"best of {ROUNDS} rounds per sample, {times['boundtrack'].size} samples per controller.",
        "",
        "| controller | median (us) | p99 (us) | median / boundtrack's |",
        "|---|---|---|---|",
    ]
    for key, us in times.items():
        med = float(np.median(us))
        lines.append(f"| `{key}` | {med:.3g} | {float(np.percentile(us, 99)):.3g} | {med / ref:.2f} |")
    mpc = float(np.median(times["mpc"]))
    lines += ["", f"MPC / boundtrack median: {mpc / ref:.1f}x through `step`; target >= 100x.", ""]
    text = "\n".join(lines)
    print(text)
    return text


if __name__ == "__main__":
    main()

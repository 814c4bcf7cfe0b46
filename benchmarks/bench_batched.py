"""The batched closed loop: robot-samples/s for N = 1 .. 10^5 robots, the scalar loop's rate
beside it, and a 10^4-run ``boundtrack sweep`` end to end on 2 local workers.

Scenario ``paper-4.4-nlp`` (830 samples, constrained controller, exact solver, arc plant). The robots start
within 2 cm / 0.02 rad of the paper's start, so the solver stays on its closed-form path (the JSON gives the
share of samples that were: statuses ``interior`` and ``v_bound``). Metrics-only mode (no N x L logs), all of
numba's threads, the best of a few repeats (one for 10^5). Writes ``benchmarks/results/batched.json`` and
``batched.png`` (cost per robot-sample against N) and returns a Markdown section.

``python benchmarks/bench_batched.py [--max-robots N] [--sweep-runs N]`` (``make bench-batched``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.core.preview import corner_preview
from boundtrack.sim import batch
from boundtrack.sim.loop import simulate
from boundtrack.spec import load_spec

SCENARIO = "paper-4.4-nlp"
OUT = Path(__file__).resolve().parent / "results"


def batched_rates(max_robots: int) -> list[dict[str, Any]]:
    spec = load_spec(SCENARIO)
    ref = spec.build_reference()
    start = np.array(spec.resolved_start(ref))
    lim, c = spec.limits, spec.controller
    rows = []
    n = 1
    while n <= max_robots:
        rng = np.random.default_rng(n)
        starts = start + rng.uniform(-0.02, 0.02, (n, 3))
        fleet = batch.Fleet.build(np.zeros(n, dtype=np.int64), starts, limits=(lim.v_max, lim.w_max),
                                  gains=(c.kv_min, c.kw_min, c.kv_max, c.kw_max), plant=spec.plant.kind)
        best, cpu = math.inf, math.inf
        for _ in range(1 if n >= 100_000 else (3 if n >= 10_000 else 7)):
            c0 = time.process_time()  # CPU of every thread of this process: what the load does not inflate
            res = batch.simulate_batch(fleet, [ref])
            best, cpu = min(best, res.wall_s), min(cpu, time.process_time() - c0)
        samples = res.robot_samples
        closed = float(np.sum(res.metrics["status_interior"]) + np.sum(res.metrics["status_v_bound"])) / samples
        rows.append({"robots": n, "robot_samples": samples, "wall_s": best, "robot_samples_per_s": samples / best,
                     "ns_per_robot_sample": 1e9 * best / samples, "cpu_ns_per_robot_sample": 1e9 * cpu / samples,
                     "closed_form_share": closed})
        n *= 10
    return rows


#: Controller settings timed at 10^4 robots besides the paper's: the tuned controller of the README
#: (``tuning.json``: gains, projected speed law, reversing, observer, corner preview) and the robot limits of a
#: Pioneer 3-DX. ``preview``: the corner preview's margin (the robots' controllers track the previewed reference).
_ROBOT = {"a_max": 0.5, "alpha_max": 1.5, "wheel_speed_max": 0.6, "track_width": 0.381}
_TUNED = {"gains": (0.913, 0.8474, 1.0, 1.0), "speed_law": "projected", "direction": "reverse",
          "observer": 0.1716, "preview": 0.8919}
SETTINGS: dict[str, dict[str, Any]] = {
    "paper": {},
    "paper + robot limits (a 0.5, alpha 1.5, wheels 0.6)": _ROBOT,
    "tuned (README)": _TUNED,
    "tuned + robot limits": {**_TUNED, **_ROBOT},
}


def settings_rates(n: int) -> list[dict[str, Any]]:
    """Robot-samples/s at ``n`` robots for each of :data:`SETTINGS` (best of 3)."""
    spec = load_spec(SCENARIO)
    ref = spec.build_reference()
    start = np.array(spec.resolved_start(ref))
    rng = np.random.default_rng(n)
    starts = start + rng.uniform(-0.02, 0.02, (n, 3))
    rows = []
    for label, given in SETTINGS.items():
        options = dict(given)
        refs = [ref]
        margin = options.pop("preview", None)
        if margin is not None:
            refs.append(corner_preview(ref, spec.limits.w_max, margin=margin))
            options["control_reference"] = np.ones(n, dtype=np.int64)
        fleet = batch.Fleet.build(np.zeros(n, dtype=np.int64), starts, plant=spec.plant.kind,
                                  limits=(spec.limits.v_max, spec.limits.w_max), **options)
        best, cpu = math.inf, math.inf
        for _ in range(3):
            c0 = time.process_time()
            res = batch.simulate_batch(fleet, refs)
            best, cpu = min(best, res.wall_s), min(cpu, time.process_time() - c0)
        rows.append({"settings": label, "robots": n, "robot_samples_per_s": res.robot_samples / best,
                     "ns_per_robot_sample": 1e9 * best / res.robot_samples,
                     "cpu_ns_per_robot_sample": 1e9 * cpu / res.robot_samples})
    return rows


def scalar_rate(runs: int = 5) -> dict[str, float]:
    """The scalar loop alone (``simulate``; the controller built once, no summary), best of ``runs``."""
    spec = load_spec(SCENARIO)
    ref = spec.build_reference()
    ctl, plant, start = spec.build_controller(), spec.build_plant(), spec.resolved_start(ref)
    best, cpu = math.inf, math.inf
    for _ in range(runs):
        t, c0 = time.perf_counter(), time.process_time()
        run = simulate(ctl, plant, ref, start)
        best, cpu = min(best, time.perf_counter() - t), min(cpu, time.process_time() - c0)
    return {"samples": len(run), "wall_s": best, "samples_per_s": len(run) / best,
            "cpu_ns_per_sample": 1e9 * cpu / len(run)}


def sweep_wall(runs: int) -> dict[str, Any]:
    side = round(math.sqrt(runs))
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "boundtrack", "sweep", "--scenarios", SCENARIO,
               "--vary", f"controller.kv_min=0.5:0.99:{side}", "--vary", f"controller.kw_min=0.5:0.99:{side}",
               "--workers", "2", "--out", str(Path(tmp) / "sweep")]
        t = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t
    if done.returncode:
        raise RuntimeError(f"boundtrack sweep failed ({done.returncode}): {done.stderr[-2000:]}")
    return {"runs": side * side, "wall_s": wall, "command": " ".join(cmd[3:]).replace(str(tmp), "TMP"),
            "output_tail": done.stdout.strip().splitlines()[-6:]}


def figure(rows: list[dict[str, Any]], scalar: dict[str, float], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    n = [r["robots"] for r in rows]
    ax.loglog(n, [r["ns_per_robot_sample"] for r in rows], "o-", label="batched, wall")
    ax.loglog(n, [r["cpu_ns_per_robot_sample"] for r in rows], "s--", label="batched, CPU (all threads)")
    ax.axhline(1e9 / scalar["samples_per_s"], color="gray", ls="--", label="scalar loop, wall (one robot)")
    ax.set_xlabel("robots N")
    ax.set_ylabel("ns per robot-sample")
    ax.set_title(f"{SCENARIO}: batched closed loop, {os.cpu_count()} cores (shared)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(max_robots: int = 100_000, sweep_runs: int = 10_000) -> str:
    batch.available()  # compile or load the engine before any timing
    load = os.getloadavg()
    rows = batched_rates(max_robots)
    per_settings = settings_rates(min(max_robots, 10_000))
    scalar = scalar_rate()
    sweep = sweep_wall(sweep_runs) if sweep_runs else None
    load_after = os.getloadavg()
    OUT.mkdir(exist_ok=True)
    data = {"scenario": SCENARIO, "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "load_average_before_after": [load[0], load_after[0]], "batched": rows, "settings": per_settings,
            "scalar": scalar, "sweep": sweep}
    (OUT / "batched.json").write_text(json.dumps(data, indent=1) + "\n")
    figure(rows, scalar, OUT / "batched.png")
    lines = [
        "## Batched closed loop",
        "",
        f"{data['machine']}, load average {load[0]:.1f} before, {load_after[0]:.1f} after (shared with other "
        f"sessions). Scenario {SCENARIO}, robots within 2 cm / 0.02 rad of the paper's start, metrics only, all "
        "numba threads; figure `benchmarks/results/batched.png`, data `batched.json`.",
        "",
        "| robots | robot-samples/s | wall ns per robot-sample | CPU ns per robot-sample | closed-form share |",
        "|---|---|---|---|---|",
        *(f"| {r['robots']:,} | {r['robot_samples_per_s']:,.0f} | {r['ns_per_robot_sample']:.0f} | "
          f"{r['cpu_ns_per_robot_sample']:.0f} | {r['closed_form_share']:.3f} |" for r in rows),
        f"| scalar loop (1 robot) | {scalar['samples_per_s']:,.0f} | {1e9 / scalar['samples_per_s']:.0f} | "
        f"{scalar['cpu_ns_per_sample']:.0f} | |",
        "",
        "Target: >= 5,000,000 robot-samples/s, flat cost from 10^3 robots.",
        "",
        "| settings | robots | robot-samples/s | wall ns per robot-sample | CPU ns per robot-sample |",
        "|---|---|---|---|---|",
        *(f"| {r['settings']} | {r['robots']:,} | {r['robot_samples_per_s']:,.0f} | {r['ns_per_robot_sample']:.0f} | "
          f"{r['cpu_ns_per_robot_sample']:.0f} |" for r in per_settings),
    ]
    if sweep is not None:
        lines += ["", f"`boundtrack {sweep['command']}`: {sweep['runs']:,} runs in **{sweep['wall_s']:.1f} s** end "
                      "to end (process start, planning, 2 workers, outputs; target <= 60 s)."]
    text = "\n".join(lines) + "\n"
    print(text)
    return text


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-robots", type=int, default=100_000, help="largest N (powers of ten from 1)")
    ap.add_argument("--sweep-runs", type=int, default=10_000, help="runs of the sweep (a square grid; 0: skip)")
    a = ap.parse_args()
    sys.exit(0 if main(a.max_robots, a.sweep_runs) else 1)

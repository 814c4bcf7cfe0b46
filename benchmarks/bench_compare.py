"""Compute per sample of every controller of ``boundtrack compare``, side by side in one run.

``main()`` prints (and returns) two Markdown sections:

1. median and p99 wall time per control sample (microseconds) of each controller, pooled over the same
   closed-loop runs (arc plant, default parameters), and the ratio of each median to boundtrack's;
2. **tuned boundtrack against the MPC** (target ``<= 1/20``): median and p95 latency of single
   timed ``Controller.step`` calls (``time.perf_counter_ns`` around each call, nothing else inside the timed
   region), in a closed loop driven here on the arc plant, both controllers stepped alternately on the same
   scenarios, and the ratio boundtrack / MPC. Parameters from ``--tuning DIR/tuning.json`` of a ``boundtrack
   compare`` run (default: the line-up's defaults, which the JSON says). Written to ``--json`` (default
   ``results/bench_compare.json``).

All controllers are timed through ``Controller.step``, the only call the simulator makes (reference look-up
and input checks included). Runs are interleaved controller by controller within each scenario so that
machine drift hits all of them alike.

Usage: ``python benchmarks/bench_compare.py [--tuning FILE] [--json FILE] [--rounds N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.experiments.compare import CONTROLLERS, make_controller, scenario_catalogue
from boundtrack.io.atomic import write_json
from boundtrack.sim import make_plant, simulate

ROOT = Path(__file__).resolve().parent.parent
#: The two controllers of the latency benchmark (tuned boundtrack / MPC, both through ``step``).
PAIR = ("boundtrack", "mpc")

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


def step_latencies(params: dict[str, dict[str, Any]], rounds: int) -> dict[str, np.ndarray]:
    """Nanoseconds of every single ``step`` call of each controller of :data:`PAIR`, over SCENARIOS x rounds.

    The loop is driven here, as a robot's would be: for each scenario, each controller in turn runs the whole
    closed loop, every ``step`` timed alone (perf_counter_ns before and after), its plant advanced untimed.
    (Alternating the two controllers sample by sample would time boundtrack's step right after an OSQP solve
    has pushed its code and data out of the CPU caches: a cost of sharing a core, not of the controller.)
    """
    cat = scenario_catalogue()
    out: dict[str, list[int]] = {c: [] for c in PAIR}
    for _ in range(rounds):
        for name in SCENARIOS:
            sc = cat[name]
            ref, t0 = sc.reference, sc.reference.sample_time
            for c in PAIR:
                ctl = make_controller(c, sc.limits, t0, **params.get(c, {}))
                plant = make_plant("arc", t0)
                state = plant.initial(sc.start)
                ctl.reset()
                times = out[c]
                for n in range(len(ref)):
                    pose = (float(state[0]), float(state[1]), float(state[2]))
                    tic = time.perf_counter_ns()
                    cmd = ctl.step(pose, ref, n)
                    times.append(time.perf_counter_ns() - tic)
                    state = plant.step(state, cmd.v, cmd.w)
    return {c: np.asarray(v, dtype=np.int64) for c, v in out.items()}


def tuned_params(path: str | None) -> tuple[dict[str, dict[str, Any]], str]:
    """Parameters of :data:`PAIR` from a compare run's tuning.json, and where they came from."""
    if not path:
        return {c: {} for c in PAIR}, "the line-up's defaults (no --tuning given)"
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    return {c: dict(data["controllers"].get(c, {}).get("params", {})) for c in PAIR}, f"tuned values of {path}"


def latency_section(tuning: str | None, json_path: str | Path, rounds: int) -> str:
    """Section 2 of the module doc; writes its numbers to ``json_path``."""
    params, source = tuned_params(tuning)
    ns = step_latencies(params, rounds)
    stats = {c: {"calls": int(v.size), "median_us": float(np.median(v)) / 1e3,
                 "p95_us": float(np.percentile(v, 95)) / 1e3, "params": params[c]} for c, v in ns.items()}
    ratio_med = stats["boundtrack"]["median_us"] / stats["mpc"]["median_us"]
    ratio_p95 = stats["boundtrack"]["p95_us"] / stats["mpc"]["p95_us"]
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    record = {"benchmark": "step latency, tuned boundtrack vs mpc", "scenarios": list(SCENARIOS), "plant": "arc",
              "rounds": rounds, "params_source": source, "controllers": stats,
              "ratio_boundtrack_over_mpc": {"median": ratio_med, "p95": ratio_p95}, "target": "<= 1/20",
              "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                          "python": platform.python_version(), "loadavg": load}}
    Path(json_path).parent.mkdir(parents=True, exist_ok=True)
    write_json(Path(json_path), record)
    lines = [
        "## Compute per sample: tuned boundtrack vs MPC, single timed `step` calls",
        "",
        f"{platform.machine()}, {os.cpu_count()} cores, load average {load}; arc plant, scenarios "
        f"{', '.join(SCENARIOS)}, {rounds} round(s); parameters: {source}. Each controller runs each scenario's "
        "closed loop in turn, in one process; each call timed alone (`perf_counter_ns` around `step`).",
        "",
        "| controller | calls | median (us) | p95 (us) |",
        "|---|---|---|---|",
    ]
    for c, v in stats.items():
        lines.append(f"| `{c}` | {v['calls']} | {v['median_us']:.3g} | {v['p95_us']:.3g} |")
    lines += ["", f"boundtrack / MPC: median {ratio_med:.4f} (1/{1 / ratio_med:.1f}), p95 {ratio_p95:.4f} "
                  f"(1/{1 / ratio_p95:.1f}); target <= 1/20. Written to `{json_path}`.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tuning", metavar="FILE", default=os.environ.get("BOUNDTRACK_TUNING"),
                    help="tuning.json of a boundtrack compare run (tuned parameters; default: $BOUNDTRACK_TUNING)")
    ap.add_argument("--json", default=str(ROOT / "results" / "bench_compare.json"), metavar="FILE",
                    help="where the latency numbers are written (default: results/bench_compare.json)")
    ap.add_argument("--rounds", type=int, default=1, metavar="N", help="rounds of the latency benchmark")
    args = ap.parse_args(argv if argv is not None else [])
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
    text = "\n".join(lines) + "\n" + latency_section(args.tuning, args.json, args.rounds)
    print(text)
    return text


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])

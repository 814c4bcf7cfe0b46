"""Sweeps on the executor: 2 local workers against 1 on a 200-run sweep, and a 10^4-run sweep.

``main()`` prints (and returns) a Markdown section. Both sweeps run ``paper-4.4-nlp`` (830 samples per run,
constrained controller, exact solver, arc plant):

* 200 runs: ``controller.kv_min`` over 20 values x 10 seeds with a Gaussian disturbance, in the default
  chunks (``TARGET_TASKS`` tasks: 4 runs per task for 200 runs), through :meth:`Executor.run` on 1 and on 2
  local worker processes.
  *End to end* includes starting the pool (each spawned worker imports boundtrack and loads the compiled
  kernel); *warm* is a second identical batch on the same pool.
* 10^4 runs: ``controller.kv_min`` x ``controller.kw_min``, 100 x 100, through :func:`run_sweep` on 2 local
  workers (planning and validating every run, 200 tasks of 50 runs, sweep.csv, sweep.parquet, best.md and
  the heatmaps included).

``python benchmarks/bench_sweep.py [--big N]`` runs it alone (``--big``: runs of the large sweep, a square).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import platform
import sys
import tempfile
import time
from typing import Any

from boundtrack.experiments.executor import Executor
from boundtrack.experiments.sweep import SweepSettings, Vary, plan_sweep, run_sweep

SCENARIO = "paper-4.4-nlp"


def small_plan():
    return plan_sweep(SweepSettings(scenarios=(SCENARIO,), vary=(Vary.parse("controller.kv_min=0.5:0.98:20"),),
                                    fixed=((("disturbance", "kind"), "gaussian"),), seeds=10))


def _cpu_s(pids: list[int]) -> float:
    """CPU seconds (user + system) used so far by the processes ``pids`` (Linux ``/proc``; NaN elsewhere)."""
    total = 0.0
    for pid in pids:
        try:
            fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
        except OSError:
            return math.nan
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def _workers() -> list[int]:
    return [p.pid for p in multiprocessing.active_children()]


def time_workers(workers: int) -> dict[str, float]:
    """The 200-run sweep on ``workers`` local processes: end-to-end and warm wall time (s), and the CPU
    seconds the workers used during the warm batch."""
    plan = small_plan()
    assert len(plan.runs) == 200
    with Executor(workers=workers) as ex:
        t = time.perf_counter()
        ex.run(plan.tasks())
        cold = time.perf_counter() - t
        pids = _workers()
        c0, t = _cpu_s(pids), time.perf_counter()
        ex.run(plan.tasks())
        warm, cpu = time.perf_counter() - t, _cpu_s(pids) - c0
    return {"cold": cold, "warm": warm, "cpu": cpu, "processes": len(pids)}


def time_big(side: int) -> dict[str, Any]:
    """A side x side sweep on 2 local workers: planning s, whole sweep s, runs, worker CPU s, throughput."""
    settings = SweepSettings(scenarios=(SCENARIO,), vary=(Vary.parse(f"controller.kv_min=0.5:0.99:{side}"),
                                                          Vary.parse(f"controller.kw_min=0.5:0.99:{side}")))
    t = time.perf_counter()
    plan_sweep(settings)
    planning = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp, Executor(workers=2) as ex:
        ex.run(small_plan().tasks()[:8])  # start the two workers, so their CPU can be read
        pids = _workers()
        c0, m0, t = _cpu_s(pids), time.process_time(), time.perf_counter()
        out = run_sweep(tmp, settings, executor=ex)
        whole, cpu, main_cpu = time.perf_counter() - t, _cpu_s(pids) - c0, time.process_time() - m0
    return {"planning": planning, "whole": whole, "runs": len(out.rows), "cpu": cpu, "main_cpu": main_cpu,
            "tp": out.throughput}


def _autogroup() -> str:
    try:
        return "on" if open("/proc/sys/kernel/sched_autogroup_enabled").read().strip() == "1" else "off"
    except OSError:
        return "unknown"


def main(big: int = 10_000) -> str:
    load = os.getloadavg()
    one, two = time_workers(1), time_workers(2)
    side = round(math.sqrt(big))
    b = time_big(side)
    load_after = os.getloadavg()
    tp = b["tp"]
    per_run = b["cpu"] / b["runs"]
    lines = [
        "## Sweeps on the executor",
        "",
        f"{platform.machine()}, {os.cpu_count()} cores; load average {load[0]:.1f} before, {load_after[0]:.1f} "
        f"after; the kernel's autogroup scheduling is {_autogroup()} (with it on, all the processes of one "
        "terminal session share one fair share of the cores: on a machine kept busy by other sessions, a second "
        "worker process adds little CPU, and the *cores used* column shows what the session got). Scenario "
        f"{SCENARIO} (830 samples per run), local worker processes (spawn).",
        "",
        f"| 200-run sweep ({small_plan().chunk} runs per task) | 1 worker | 2 workers | speed-up | target |",
        "|---|---|---|---|---|",
        f"| end to end, pool start included (s) | {one['cold']:.2f} | {two['cold']:.2f} | "
        f"{one['cold'] / two['cold']:.2f}x | >= 1.8x |",
        f"| warm: second batch on the same pool (s) | {one['warm']:.2f} | {two['warm']:.2f} | "
        f"{one['warm'] / two['warm']:.2f}x | >= 1.8x |",
        f"| warm: CPU s of the workers / cores used | {one['cpu']:.2f} / {one['cpu'] / one['warm']:.2f} | "
        f"{two['cpu']:.2f} / {two['cpu'] / two['warm']:.2f} | | |",
        "",
        f"{b['runs']}-run sweep ({side} x {side} grid of kv_min x kw_min), 2 workers, {tp.tasks} tasks of "
        f"{math.ceil(b['runs'] / tp.tasks)} runs: **{b['whole']:.1f} s** in all (target <= 60 s), planning and "
        f"validating every run {b['planning']:.1f} s of it; executor {tp.runs_per_s:,.0f} runs/s, "
        f"{tp.samples_per_s:,.0f} samples/s. The workers used {b['cpu']:.1f} CPU s ({per_run * 1e3:.1f} ms per "
        f"run, {b['cpu'] / b['whole']:.2f} cores on average) and the parent {b['main_cpu']:.1f} CPU s (planning, "
        f"results, files): with both cores free, about {b['cpu'] / 2 + b['main_cpu']:.0f} s (an estimate: "
        "workers' CPU / 2 + the parent's).",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    return text


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", type=int, default=10_000, help="runs of the large sweep (a square grid)")
    sys.exit(0 if main(ap.parse_args().big) else 1)

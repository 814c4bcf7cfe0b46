"""Compute per sample of every controller of ``boundtrack compare``, each in its own closed loop, side by side.

``main()`` prints (and returns) two Markdown sections:

1. median and p99 latency (microseconds) of single timed ``Controller.step`` calls of **every** controller of
   the line-up (the NMPC and MPPI peers included), default parameters, each running the whole closed loop of
   each scenario in turn on the arc plant (``time.perf_counter_ns`` around each ``step``, nothing else inside
   the timed region; the plant advanced untimed), and the ratio of each median to boundtrack's. The cheap
   controllers run :data:`ROUNDS` rounds, the predictive peers (:data:`HEAVY`) one;
2. **tuned boundtrack against the predictive peers** (the MPC, the NMPC, MPPI): the same latencies with the
   parameters of ``--tuning DIR/tuning.json`` of a ``boundtrack compare`` run, and the ratios boundtrack / peer
   with their targets (MPC <= 1/20, NMPC <= 1/100, MPPI <= 1/50). Without ``--tuning`` the defaults of
   section 1 are reused (the JSON says so). Written to ``--json`` (default ``results/bench_compare.json``).

All controllers are timed through ``Controller.step``, the only call the simulator makes (reference look-up
and input checks included). Each controller runs its own loop (alternating controllers sample by sample
would time one right after another has pushed its code and data out of the CPU caches: a cost of sharing a
core, not of the controller). The first ``step`` of a run (a solver's setup, a cold warm start) is timed too.

Usage: ``python benchmarks/bench_compare.py [--tuning FILE] [--json FILE] [--rounds N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.experiments.compare import CONTROLLERS, make_controller, scenario_catalogue
from boundtrack.io.atomic import write_json
from boundtrack.sim import make_plant

ROOT = Path(__file__).resolve().parent.parent
#: The predictive peers of the latency section, with the target of boundtrack's median over theirs.
PEERS: dict[str, float] = {"mpc": 1 / 20, "nmpc": 1 / 100, "mppi": 1 / 50}
#: Controllers whose step costs milliseconds: one round only (a benchmark stays within ~2 minutes).
HEAVY = ("nmpc", "mppi")

SCENARIOS = ("paper-4.1-square", "paper-4.4-nlp", "figure-eight", "far-figure-eight", "random-01", "random-02")
ROUNDS = 3


def step_latencies(controllers: Sequence[str], params: Mapping[str, Mapping[str, Any]], rounds: int
                   ) -> dict[str, np.ndarray]:
    """Nanoseconds of every single ``step`` call of each controller, over SCENARIOS x rounds (one round for
    :data:`HEAVY`), each controller running each scenario's whole closed loop on the arc plant in turn."""
    cat = scenario_catalogue()
    out: dict[str, list[int]] = {c: [] for c in controllers}
    for r in range(rounds):
        for name in SCENARIOS:
            sc = cat[name]
            ref, t0 = sc.reference, sc.reference.sample_time
            for c in controllers:
                if r > 0 and c in HEAVY:
                    continue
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


def stats(ns: Mapping[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Calls, median and p99 (us) of each controller's latencies."""
    return {c: {"calls": int(v.size), "median_us": float(np.median(v)) / 1e3,
                "p99_us": float(np.percentile(v, 99)) / 1e3} for c, v in ns.items()}


def tuned_params(path: str | None) -> tuple[dict[str, dict[str, Any]], str]:
    """Parameters of boundtrack and the peers from a compare run's tuning.json, and where they came from."""
    names = ("boundtrack", *PEERS)
    if not path:
        return {c: {} for c in names}, "the line-up's defaults (no --tuning given)"
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    return {c: dict(data["controllers"].get(c, {}).get("params", {})) for c in names}, f"tuned values of {path}"


def _load() -> Any:
    return os.getloadavg() if hasattr(os, "getloadavg") else None


def latency_section(tuning: str | None, json_path: str | Path, rounds: int,
                    defaults: Mapping[str, Mapping[str, float]]) -> str:
    """Section 2 of the module doc; writes its numbers to ``json_path``. ``defaults``: section 1's stats,
    reused when no tuning file is given."""
    params, source = tuned_params(tuning)
    names = ("boundtrack", *PEERS)
    st = stats(step_latencies(names, params, rounds)) if tuning else {c: dict(defaults[c]) for c in names}
    for c in names:
        st[c]["params"] = params[c]  # type: ignore[assignment]
    ratios = {p: {"median": st["boundtrack"]["median_us"] / st[p]["median_us"],
                  "p99": st["boundtrack"]["p99_us"] / st[p]["p99_us"], "target": target,
                  "met": st["boundtrack"]["median_us"] / st[p]["median_us"] <= target}
              for p, target in PEERS.items()}
    load = _load()
    record = {"benchmark": "step latency, tuned boundtrack vs the predictive peers", "scenarios": list(SCENARIOS),
              "plant": "arc", "rounds": rounds, "heavy_rounds": 1, "params_source": source, "controllers": st,
              "ratio_boundtrack_over_peer": ratios,
              "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                          "python": platform.python_version(), "loadavg": load}}
    Path(json_path).parent.mkdir(parents=True, exist_ok=True)
    write_json(Path(json_path), record)
    lines = [
        "## Compute per sample: tuned boundtrack vs the predictive peers, single timed `step` calls",
        "",
        f"{platform.machine()}, {os.cpu_count()} cores, load average {load}; arc plant, scenarios "
        f"{', '.join(SCENARIOS)}; parameters: {source}. Each controller runs each scenario's closed loop in "
        "turn, in one process; each call timed alone (`perf_counter_ns` around `step`).",
        "",
        "| controller | calls | median (us) | p99 (us) | boundtrack / it (median) | target |",
        "|---|---|---|---|---|---|",
    ]
    for c in names:
        v = st[c]
        if c == "boundtrack":
            lines.append(f"| `{c}` | {v['calls']} | {v['median_us']:.3g} | {v['p99_us']:.3g} | | |")
            continue
        r = ratios[c]
        lines.append(f"| `{c}` | {v['calls']} | {v['median_us']:.3g} | {v['p99_us']:.3g} | "
                     f"1/{1 / r['median']:.0f} | <= 1/{1 / r['target']:.0f} {'met' if r['met'] else 'NOT met'} |")
    lines += ["", f"Written to `{json_path}`.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tuning", metavar="FILE", default=os.environ.get("BOUNDTRACK_TUNING"),
                    help="tuning.json of a boundtrack compare run (tuned parameters; default: $BOUNDTRACK_TUNING)")
    ap.add_argument("--json", default=str(ROOT / "results" / "bench_compare.json"), metavar="FILE",
                    help="where the latency numbers are written (default: results/bench_compare.json)")
    ap.add_argument("--rounds", type=int, default=ROUNDS, metavar="N",
                    help=f"rounds of the cheap controllers (default {ROUNDS}; the NMPC and MPPI run one)")
    args = ap.parse_args(argv if argv is not None else [])
    st = stats(step_latencies(CONTROLLERS, {}, args.rounds))
    ref = st["boundtrack"]["median_us"]
    lines = [
        "## Compute per control sample, every controller in its own closed loop",
        "",
        f"{platform.machine()}, {os.cpu_count()} cores, load average {_load()}; scenarios {', '.join(SCENARIOS)} "
        f"on the arc plant, default parameters, {args.rounds} round(s) ({', '.join(HEAVY)}: one); single timed "
        "`step` calls.",
        "",
        "| controller | calls | median (us) | p99 (us) | median / boundtrack's |",
        "|---|---|---|---|---|",
    ]
    for key, v in st.items():
        lines.append(f"| `{key}` | {v['calls']} | {v['median_us']:.3g} | {v['p99_us']:.3g} | "
                     f"{v['median_us'] / ref:.3g} |")
    lines.append("")
    text = "\n".join(lines) + "\n" + latency_section(args.tuning, args.json, args.rounds, st)
    print(text)
    return text


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])

"""How far every controller of ``boundtrack compare`` is from the limit.

For each scenario of :func:`boundtrack.experiments.compare.scenario_catalogue` (twins removed, as the comparison
does), on the ``arc`` plant without disturbance: the open-loop optimum (:func:`boundtrack.optimal.optimal_for_scenario`,
cached in ``--cache``), and the IAE of one closed-loop run of each controller (:func:`compare.run_one`) with its
default parameters, or with the tuned ones (``--params tuned`` runs the comparison's random search, ``--tuning
FILE`` reads a ``tuning.json`` of ``boundtrack compare``). Prints the IAE / optimum of every controller per
scenario, their geometric means, and the time of each optimum (seconds, all warm starts; 0 on a cache hit).

``--extra-starts`` also warm-starts IPOPT from every controller's closed-loop run (a tighter upper estimate
of the optimum; those solves are not cached). ``fixed`` is left out: it sends out-of-bound commands, so the
optimum under the bounds is no bound for it.

Usage: ``python benchmarks/bench_optimal.py [--quick] [--scenarios NAME ...] [--params default|tuned]
[--tuning FILE] [--extra-starts] [--cache DIR | --no-cache]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.experiments.compare import (
    CONTROLLERS,
    TUNING_BUDGET,
    Scenario,
    make_controller,
    run_one,
    scenario_catalogue,
    select_scenarios,
    tune,
    tuning_scenarios,
)
from boundtrack.io.optimal_cache import OptimalCache
from boundtrack.optimal import STARTS, OptimalResult, optimal_for_scenario, optimal_tracking
from boundtrack.sim import make_plant, simulate

ROOT = Path(__file__).resolve().parent.parent
PLANT = "arc"
HOPS = 2
#: The controllers compared with the optimum (``fixed`` violates the bounds, see the module doc).
COMPARED = tuple(c for c in CONTROLLERS if c != "fixed")


def controller_params(mode: str, tuning_file: str | None, quick: bool) -> dict[str, dict[str, Any]]:
    """Parameters per controller: ``{}`` (defaults), a tuning.json's chosen values, or a fresh search."""
    if tuning_file:
        data = json.loads(Path(tuning_file).read_text(encoding="utf-8"))
        return {c: dict(data["controllers"].get(c, {}).get("params", {})) for c in COMPARED}
    if mode == "default":
        return {c: {} for c in COMPARED}
    tset = tuning_scenarios(quick=quick)
    from boundtrack.experiments.compare.tuning import QUICK_TUNING_BUDGET

    budget = QUICK_TUNING_BUDGET if quick else TUNING_BUDGET
    from boundtrack.experiments.compare import SEARCH_SPACES

    return {c: (dict(tune(c, tset, budget=budget)["params"]) if c in SEARCH_SPACES else {}) for c in COMPARED}


def _extra_starts(sc: Scenario, params: dict[str, dict[str, Any]]) -> dict[str, tuple[np.ndarray, ...]]:
    t0 = sc.reference.sample_time
    out = {}
    for c in COMPARED:
        run = simulate(make_controller(c, sc.limits, t0, **params[c]), make_plant(PLANT, t0), sc.reference, sc.start)
        out[c] = (run["v"], run["w"])
    return out


def measure(*, scenarios: list[str] | None = None, quick: bool = False, params_mode: str = "default",
            tuning_file: str | None = None, extra_starts: bool = False, cache_dir: str | None = None
            ) -> dict[str, Any]:
    """Optimum and controllers' IAE per scenario; see the module doc."""
    cat = scenario_catalogue(quick=quick)
    chosen, skipped = select_scenarios(scenarios, cat)
    params = controller_params(params_mode, tuning_file, quick)
    cache = OptimalCache(cache_dir) if cache_dir else None
    rows = []
    for sc in chosen:
        tic = time.perf_counter()
        opt: OptimalResult = optimal_for_scenario(sc, PLANT, cache=cache, hops=HOPS)
        if extra_starts:
            more = optimal_tracking(sc.reference, sc.start, PLANT, sc.limits, starts=(), hops=0,
                                    warm_start=_extra_starts(sc, params))
            best = more if more.success and (not opt.success or more.iae < opt.iae) else opt
            opt = dataclasses.replace(best, attempts=opt.attempts + more.attempts,
                                      solve_seconds=opt.solve_seconds + more.solve_seconds)
        seconds = time.perf_counter() - tic
        iae = {c: run_one(sc, c, PLANT, "none", params[c]).row["iae"] for c in COMPARED}
        rows.append({"scenario": sc.name, "samples": len(sc.reference), "optimum": opt, "seconds": seconds,
                     "iae": iae})
    return {"rows": rows, "skipped": skipped, "params": params}


def render(res: dict[str, Any], *, params_mode: str, extra_starts: bool) -> str:
    rows = res["rows"]
    ok = [r for r in rows if r["optimum"].success]
    lines = [
        "## Distance to the limit: IAE / open-loop optimum",
        "",
        f"{platform.machine()}, {os.cpu_count()} cores (shared with other jobs: times are indicative only); "
        f"plant `{PLANT}`, no disturbance; controllers with {params_mode} parameters; optimum by CasADi + IPOPT "
        f"from the warm starts {', '.join(STARTS)} and {HOPS} basin hops"
        f"{', and from every controller' if extra_starts else ''} "
        f"(an upper estimate of the true optimum, non-causal: a bound, not a controller).",
        "",
        "IAE / optimum per controller; `solve s` is the optimum's own solve time (also when read from the cache),",
        "`run s` the time it took in this run (~0 on a cache hit).",
        "",
        "| scenario | N | optimum IAE (m s) | from | solve s | run s | " + " | ".join(f"`{c}`" for c in COMPARED)
        + " |",
        "|---" * (6 + len(COMPARED)) + "|",
    ]
    for r in rows:
        o = r["optimum"]
        cells = [f"{r['iae'][c] / o.iae:.2f}" if o.success and o.iae > 0 else "n/a" for c in COMPARED]
        head = f"{o.iae:.4g}" if o.success else f"FAILED ({o.status})"
        lines.append(f"| {r['scenario']} | {r['samples']} | {head} | {o.start} | {o.solve_seconds:.1f} | "
                     f"{r['seconds']:.1f} | "
                     + " | ".join(cells) + " |")
    geo = {c: float(np.exp(np.mean([math.log(r["iae"][c] / r["optimum"].iae) for r in ok]))) if ok else math.nan
           for c in COMPARED}
    lines += ["", "Geometric mean of IAE / optimum over the " + f"{len(ok)} solved scenarios:", ""]
    lines += [f"- `{c}`: {geo[c]:.2f}" for c in sorted(COMPARED, key=lambda c: geo[c])]
    failed = [r for r in rows if not r["optimum"].success]
    for r in failed:
        lines.append(f"- optimum FAILED on `{r['scenario']}`: {r['optimum'].message}")
    for name, twin in res["skipped"]:
        lines.append(f"- `{name}` is the same problem as `{twin}` here (skipped).")
    solve = sum(r["optimum"].solve_seconds for r in rows)
    total = sum(r["seconds"] for r in rows)
    lines += ["", f"Optimum solve time: {solve:.0f} s in total, {solve / max(1, len(rows)):.1f} s per scenario "
                  f"(this run: {total:.0f} s with the cache).", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--scenarios", nargs="*")
    ap.add_argument("--params", choices=("default", "tuned"), default="default")
    ap.add_argument("--tuning", help="tuning.json of a `boundtrack compare` run (its chosen parameters)")
    ap.add_argument("--extra-starts", action="store_true")
    ap.add_argument("--cache", default=str(ROOT / "results" / "optimal-cache"))
    ap.add_argument("--no-cache", action="store_true")
    a = ap.parse_args(argv if argv is not None else [])
    res = measure(scenarios=a.scenarios, quick=a.quick, params_mode=a.params, tuning_file=a.tuning,
                  extra_starts=a.extra_starts, cache_dir=None if a.no_cache else a.cache)
    text = render(res, params_mode="tuned" if (a.tuning or a.params == "tuned") else "default",
                  extra_starts=a.extra_starts)
    print(text)
    return text


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])

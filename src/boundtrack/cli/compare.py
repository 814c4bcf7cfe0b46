"""``boundtrack compare``: boundtrack against NMPC, MPPI, RPP, Graceful, MPC, Kanayama, pure pursuit and fixed gains."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from boundtrack.cli.parallel import add_options, print_throughput, run_with_executor


def _split(values: list[str] | None) -> tuple[str, ...] | None:
    """Accept both ``--x a b`` and ``--x a,b``."""
    if values is None:
        return None
    out = tuple(p.strip() for v in values for p in v.split(",") if p.strip())
    return out or None


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``compare`` subcommand to ``subparsers`` (from ``ArgumentParser.add_subparsers``)."""
    from boundtrack.experiments.compare import CONTROLLERS, DEFAULT_PLANTS, GROUPS, TUNING_BUDGET
    from boundtrack.sim.plants import PLANTS

    sp = subparsers.add_parser(
        "compare", help="compare boundtrack with NMPC, MPPI, RPP, Graceful, MPC, Kanayama, pure pursuit, fixed gains",
        description="Tune the baselines on a separate tuning set, then run every controller on every scenario "
                    "x plant x disturbance and write DIR/comparison.csv, comparison.md (tables and verdict), "
                    "tuning.json and figures/, with the open-loop optimum of every group beside its rows "
                    "(needs the optional extra: pip install 'boundtrack[optimal]'). Every run is a task on local "
                    "worker processes (or a Dask cluster), kept in DIR/tasks/ as it finishes: the same command "
                    "resumes.",
        epilog="Examples: boundtrack compare --quick | boundtrack compare --scenarios paper far "
               "--controllers boundtrack mpc --plant arc --disturbance none")
    sp.add_argument("--scenarios", nargs="+", metavar="NAME",
                    help=f"scenario names or groups ({', '.join(GROUPS)}, all), scenario .toml files or "
                         "reference .csv files (t,x,y[,theta]; the robot starts on the first point); default: all")
    sp.add_argument("--controllers", nargs="+", metavar="NAME",
                    help=f"controllers among {', '.join(CONTROLLERS)}; default: all")
    sp.add_argument("--plant", nargs="+", metavar="PLANT",
                    help=f"plants ({', '.join(PLANTS)}; the limits group wraps each in the actuator plant); "
                         f"default: {' '.join(DEFAULT_PLANTS)}")
    sp.add_argument("--disturbance", default="both", metavar="none|eq26|both",
                    help="without, with the Eq. 26 disturbance, or both (default: both)")
    sp.add_argument("--quick", action="store_true",
                    help="small run for CI: short random references (random-01 unless --scenarios), tuning "
                         "budget 4")
    sp.add_argument("--tuning-budget", type=int, metavar="N",
                    help=f"candidates per tuned baseline, searched by successive halving (default {TUNING_BUDGET}; 0 "
                         "keeps the defaults)")
    sp.add_argument("--seed", type=int, metavar="SEED", help="root seed of the evaluation's random references")
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sp.add_argument("--no-optimal", action="store_true",
                    help="skip the open-loop optimum (its columns are left empty, status 'disabled')")
    sp.add_argument("--optimal-plants", nargs="+", metavar="PLANT",
                    help="solve the optimum only for these plants' groups (default: every plant; the others' "
                         "rows get status 'not-requested')")
    sp.add_argument("--optimal-cache", metavar="DIR",
                    help="folder of the solved optima, reused across runs (default: OUT/optimal-cache)")
    sp.add_argument("--out", default="results/compare", metavar="DIR",
                    help="output folder (default: results/compare)")
    add_options(sp)
    sp.set_defaults(func=handle)
    return sp


def settings_from_args(args: argparse.Namespace) -> Any:
    """Validated :class:`~boundtrack.experiments.compare.CompareSettings`; ValueError names the option."""
    from boundtrack.experiments.compare import (
        CONTROLLERS,
        DEFAULT_PLANTS,
        DISTURBANCES,
        EVAL_SEED,
        CompareSettings,
        resolve_scenario_names,
        scenario_catalogue,
    )

    dist = {"none": ("none",), "eq26": ("eq26",), "both": DISTURBANCES}.get(args.disturbance)
    if dist is None:
        raise ValueError(f"--disturbance: expected none, eq26 or both, got {args.disturbance!r}")
    if args.tuning_budget is not None and args.tuning_budget < 0:
        raise ValueError(f"--tuning-budget: must be >= 0, got {args.tuning_budget}")
    scenarios = _split(args.scenarios)
    seed = EVAL_SEED if args.seed is None else args.seed
    if scenarios:
        try:
            resolve_scenario_names(scenarios, scenario_catalogue(quick=args.quick, seed=seed))
        except ValueError as exc:
            raise ValueError(f"--{exc}") from None
    try:
        return CompareSettings(scenarios=scenarios, disturbances=dist, quick=args.quick,
                               tuning_budget=args.tuning_budget, seed=seed, figures=not args.no_figures,
                               optimal=not args.no_optimal,
                               optimal_plants=None if args.optimal_plants is None else tuple(args.optimal_plants),
                               controllers=_split(args.controllers) or CONTROLLERS,
                               plants=_split(args.plant) or DEFAULT_PLANTS)
    except ValueError as exc:
        msg = str(exc)
        for field, option in (("controllers", "--controllers"), ("plants", "--plant"),
                              ("optimal_plants", "--optimal-plants")):
            if msg.startswith(field + ":"):
                raise ValueError(option + msg[len(field):]) from None
        raise


def handle(args: argparse.Namespace) -> int:
    """Run the comparison; print where the outputs are and the verdict of each target. Exit code 0."""
    import sys

    from boundtrack.cli.paths import check_out_dir
    from boundtrack.experiments.compare import optimal_missing, run_compare

    settings = settings_from_args(args)
    resumable = (Path(args.out) / "tasks").is_dir()  # an interrupted run's finished tasks, kept to resume
    check_out_dir("--out", args.out, marker=None if resumable else "comparison.csv")
    if args.optimal_cache is not None:
        check_out_dir("--optimal-cache", args.optimal_cache)
    missing = optimal_missing() if settings.optimal else None
    if missing is not None:
        print(f"boundtrack: note: {missing}", file=sys.stderr)
    out = run_with_executor(args, lambda **ex: run_compare(args.out, settings, optimal_cache=args.optimal_cache,
                                                           **ex))
    v = out.verdict
    print(f"{out.out_dir}: {len(out.rows)} runs -> comparison.csv, comparison.md, tuning.json"
          + ("" if args.no_figures else ", figures/"))
    for tp in out.throughput:
        print_throughput(tp)
    for note in out.notes:
        print(f"boundtrack: note: {note}", file=sys.stderr)
    if "violations" in v:
        print(f"  boundtrack out-of-bound commands: {v['violations']['boundtrack_total']} "
              f"[{'ok' if v['violations']['met'] else 'NO'}]")
    if "iae" in v:
        i = v["iae"]
        print(f"  boundtrack IAE best in {i['boundtrack_best']}/{i['groups']}, within 10 % in "
              f"{i['boundtrack_within_10pct']}/{i['groups']} [{'ok' if i['met'] else 'NO'}]")
    op = v.get("optimal")
    if op is not None and not op.get("missing"):
        ratio = op["geomean_ratio"].get("boundtrack")
        print(f"  optimum (non-causal bound): solved {op['solved']}/{op['groups']} groups, "
              f"{len(op['failed'])} failed [{'ok' if not op['failed'] else 'NO'}]"
              + ("" if ratio is None else f"; boundtrack IAE / optimum {ratio:.3g} (geo-mean)"))
    if "compute" in v:
        c = v["compute"]
        print(f"  compute per sample: boundtrack {c['boundtrack_median_us']:.3g} us, mpc {c['mpc_median_us']:.3g} us, "
              f"ratio {c['ratio']:.1f}x [{'ok' if c['met'] else 'NO'}]")
    return 0

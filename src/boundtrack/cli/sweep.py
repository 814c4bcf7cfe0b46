"""``boundtrack sweep``: a grid or a seeded random sample over any fields of the run specification."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from boundtrack.cli.parallel import add_options, print_throughput, run_with_executor


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to ``subparsers`` (from ``ArgumentParser.add_subparsers``)."""
    from boundtrack.control.presets import PRESETS
    from boundtrack.experiments.sweep import GROUPS, METRICS

    sp = subparsers.add_parser(
        "sweep", help="run a grid or a random sample over any fields of the run specification",
        description="Run every scenario at every setting of the varied fields (a grid, or --sample N random "
                    "points of its box), --seeds K times each, on local worker processes or a Dask cluster. "
                    "Writes DIR/sweep.csv and sweep.parquet (one row per run: settings and metrics), best.md "
                    "(the best settings) and figures/ (one varied field: metric against it; two: maps). "
                    "Finished tasks are kept in DIR/tasks/ as they finish: the same command resumes.",
        epilog="Examples: boundtrack sweep --vary controller.kv_min=0.5:0.95:10 --scenarios paper-4.4-nlp | "
               "boundtrack sweep --vary sample_time=0.05,0.1,0.2 --vary controller.kv_min=0.5:0.95:10 "
               "--scenarios paper random --seeds 20 --out results/sweep | "
               "boundtrack sweep --vary limits.w_max=0.3:0.9:7 --set disturbance.kind=gaussian --seeds 10 "
               "--scenarios figure-eight --scheduler tcp://host:8786")
    sp.add_argument("--vary", action="append", metavar="FIELD=VALUES", default=[],
                    help="a field of the run specification by its dotted name and its values: a,b,c (TOML "
                         "syntax; bare words are strings) or a:b:n (n values from a to b); repeatable: the "
                         "grid is every combination")
    sp.add_argument("--set", action="append", metavar="FIELD=VALUE", default=[],
                    help="set a field for every run (TOML syntax; e.g. --set plant.kind=pioneer); repeatable")
    sp.add_argument("--preset", choices=tuple(PRESETS),
                    help="the constrained controller's named settings for every run (controller.preset; tuned: "
                         "the latest full comparison's); --set and --vary of its options win")
    sp.add_argument("--scenarios", nargs="+", metavar="NAME", required=True,
                    help=f"shipped scenario names, comparison groups ({', '.join(GROUPS)}, all) or names, "
                         "scenario .toml files or reference .csv files")
    sp.add_argument("--seeds", type=int, metavar="K",
                    help="K repetitions of each setting, run seeds spawned from --seed (default: the "
                         "scenario's own seed, once)")
    sp.add_argument("--sample", type=int, metavar="N", help="N random points of the grid's box instead of the grid")
    sp.add_argument("--seed", type=int, default=0, metavar="SEED",
                    help="root seed of --sample and --seeds (default 0)")
    sp.add_argument("--metric", default="iae", choices=METRICS, metavar="NAME",
                    help="the metric the best settings are ranked by, lower is better (default iae)")
    sp.add_argument("--chunk", type=int, metavar="N", help="runs per task (default: about 200 tasks, <= 50 runs each)")
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sp.add_argument("--no-batch", action="store_true",
                    help="run every run through the scalar loop, not the batched engine (same results)")
    sp.add_argument("--out", default="results/sweep", metavar="DIR", help="output folder (default: results/sweep)")
    add_options(sp)
    sp.set_defaults(func=handle)
    return sp


def settings_from_args(args: argparse.Namespace) -> Any:
    """Validated :class:`~boundtrack.experiments.sweep.SweepSettings`; ValueError names the option."""
    from boundtrack.experiments.sweep import SweepSettings, Vary, parse_value, spec_path

    vary = tuple(Vary.parse(v) for v in args.vary)
    fixed: list[tuple[tuple[str, ...], Any]] = [] if args.preset is None else [(("controller", "preset"), args.preset)]
    for item in args.set:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set: expected FIELD=VALUE (e.g. plant.kind=pioneer), got {item!r}")
        fixed.append((spec_path(key.strip(), "--set"), parse_value(text.strip())))
    scenarios = tuple(p.strip() for s in args.scenarios for p in s.split(",") if p.strip())
    return SweepSettings(scenarios=scenarios, vary=vary, fixed=tuple(fixed), seeds=args.seeds, sample=args.sample,
                         seed=args.seed, metric=args.metric, chunk=args.chunk, figures=not args.no_figures,
                         batched=not args.no_batch)


def _warn(text: str) -> None:
    print(f"boundtrack: warning: {text}", file=sys.stderr)


def _prepare(plan: Any) -> None:
    """Build (or load) the kernels the sweep uses before its workers start; a first run says it compiles."""
    from boundtrack.cli.firstrun import prepare_solver

    prepare_solver(batched=plan.batched)


def handle(args: argparse.Namespace) -> int:
    """Run the sweep; print where the outputs are, the throughput and the best settings. Exit code 0."""
    from boundtrack.cli.paths import check_out_dir
    from boundtrack.experiments.sweep import run_sweep

    settings = settings_from_args(args)
    check_out_dir("--out", args.out)
    out = run_with_executor(args, lambda **ex: run_sweep(args.out, settings, warn=_warn, prepare=_prepare,
                                                         **ex))  # validates first
    plan = out.plan
    print(f"{out.out_dir}: {len(out.rows)} runs ({len(plan.scenarios)} scenarios x {plan.points} settings x "
          f"{settings.seeds or 1} seed(s)) -> {', '.join(out.files)}")
    print_throughput(out.throughput)
    for note in out.notes:
        if note not in plan.warnings:  # those were said on stderr before the work
            print(f"  note: {note}")
    fields = plan.fields
    print(f"  best by median {out.best['metric']} over seeds:")
    for s in out.best["per_scenario"]:
        at = ", ".join(f"{f}={s['settings'][f]!r}" for f in fields) or "(no varied field)"
        print(f"    {s['scenario']}: {at} -> {s['median']:.4g} (min {s['min']:.4g}, max {s['max']:.4g}, "
              f"violations {s['violations']})")
    if fields and out.best["overall"]:
        o = out.best["overall"][0]
        at = ", ".join(f"{f}={o['settings'][f]!r}" for f in fields)
        print(f"    all scenarios: {at} (geometric mean of median / best {o['geomean_ratio']:.4g})")
    return 0

"""The ``boundtrack`` command: ``run``, ``scenarios``, ``reproduce``, ``compare``, ``reach``, ``reach-campaign``.

Every handler returns an exit code. Bad input raises ``ValueError`` (or ``OSError``) with a message naming
the field; :func:`main` prints it as one line on stderr and exits 2 — never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path

from boundtrack._version import __version__
from boundtrack.cli.progress import progress, progress_callback

EPILOG = "Documentation: README.md. Every command writes its results atomically under --out."

#: Runs of at least this many samples show a progress bar (simulate reports, the CLI draws).
LONG_RUN = 10_000


def _floats(text: str, n: int, name: str) -> tuple[float, ...]:
    parts = text.split(",")
    if len(parts) != n:
        raise ValueError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    try:
        return tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{name}: expected {n} comma-separated numbers, got {text!r}") from None


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from boundtrack.io.scenarios import load_scenario, scenario_names

    for name in scenario_names():
        print(f"{name:32s} {load_scenario(name).description}")
    return 0


def _scenario_from_args(args: argparse.Namespace):
    from boundtrack.io.scenarios import load_scenario, scenario_from_dict

    if args.reference is not None:
        if args.scenario is not None:
            raise ValueError("run: give either SCENARIO|FILE.toml or --reference FILE.csv, not both")
        path = Path(args.reference)
        scn = scenario_from_dict({"name": args.name or path.stem, "reference": {"kind": "csv", "path": str(path)}},
                                 source="--reference")
        if args.start is None:
            # Default start: on the reference's first point with its heading.
            ref = scn.replace(sample_time=args.sample_time or scn.sample_time,
                              allow_infeasible_reference=True).build_reference()
            scn = scn.replace(start=(float(ref.xy[0, 0]), float(ref.xy[0, 1]), float(ref.theta[0])))
    elif args.scenario is not None:
        scn = load_scenario(args.scenario)
        if args.name:
            scn = scn.replace(name=args.name)
    else:
        raise ValueError("run: give a scenario name, a scenario .toml file, or --reference FILE.csv "
                         "(see 'boundtrack scenarios')")
    if args.start is not None:
        scn = scn.replace(start=_floats(args.start, 3, "--start"))
    if args.sample_time is not None:
        scn = scn.replace(sample_time=args.sample_time)
    if args.v_max is not None or args.w_max is not None:
        from boundtrack.core.params import Limits

        scn = scn.replace(limits=Limits(args.v_max if args.v_max is not None else scn.limits.v_max,
                                        args.w_max if args.w_max is not None else scn.limits.w_max))
    if args.controller is not None:
        scn = scn.replace(controller={"kind": args.controller})
    scn = scn.with_section("controller", method=args.method, heading_lookahead=args.heading_lookahead,
                           kv_min=args.kv_min, kw_min=args.kw_min, kv_max=args.kv_max, kw_max=args.kw_max,
                           kv=args.kv, kw=args.kw, keep_curvature=True if args.keep_curvature else None)
    if args.plant is not None:
        scn = scn.with_section("plant", kind=args.plant)
    if args.actuator_limits is not None:
        av, aw = _floats(args.actuator_limits, 2, "--actuator-limits")
        scn = scn.with_section("plant", actuator_v_max=av, actuator_w_max=aw)
    if args.disturbance is not None:
        scn = scn.replace(disturbance={"kind": args.disturbance})
    if args.seed is not None:
        scn = scn.replace(seed=args.seed)
    if args.allow_infeasible_reference:
        scn = scn.replace(allow_infeasible_reference=True)
    return scn


def _cmd_run(args: argparse.Namespace) -> int:
    from boundtrack.experiments.run import execute, write_run

    if args.format == "parquet":
        from boundtrack.io.tables import require_pyarrow

        require_pyarrow()  # before any work
    scn = _scenario_from_args(args)
    run, summary = execute(scn, progress=progress_callback(f"run {scn.name}", min_total=LONG_RUN))
    folder = write_run(args.out, run, summary, scn, figures=not args.no_figures, fmt=args.format)
    print(f"{folder}: {summary['samples']} samples, cost {summary['cost']:.3f}, "
          f"max |V| {summary['max_abs_v']:.3f} m/s, "
          f"max |W| {summary['max_abs_w']:.3f} rad/s, "
          f"error after convergence {summary['error_after_convergence_max']:.4f} m, "
          f"statuses {summary['status_counts']}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from boundtrack.experiments.reproduce import reproduce

    report, claims = reproduce(args.out, progress=progress, figures=not args.no_figures)
    ok = sum(c.holds for c in claims)
    print(f"{report}: {ok}/{len(claims)} of the paper's claims reproduced")
    for c in claims:
        print(f"  [{'ok' if c.holds else 'NO'}] {c.claim}: {c.ours} (paper: {c.paper})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="boundtrack",
        description="Trajectory tracking for unicycle robots with hard velocity limits (Serrano et al., Robotica): "
                    "the linear-algebra controller whose gains are re-chosen at every sample so |V| <= Vmax and "
                    "|W| <= Wmax.",
        epilog=EPILOG)
    ap.add_argument("--version", action="version", version=f"boundtrack {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    sp = sub.add_parser("scenarios", help="list the scenarios shipped with boundtrack",
                        description="List the shipped scenarios (name and description).")
    sp.set_defaults(func=_cmd_scenarios)

    sp = sub.add_parser(
        "run", help="run one scenario (shipped name, TOML file, or a reference CSV)",
        description="Run one scenario and write OUT/<name>/timeseries.csv, summary.json and figures. "
                    "Options override the scenario's settings.",
        epilog="Examples: boundtrack run paper-4.4-nlp | boundtrack run my.toml --plant pioneer | "
               "boundtrack run --reference path.csv --start 0,0,0 --v-max 0.7")
    sp.add_argument("scenario", nargs="?", metavar="SCENARIO|FILE.toml",
                    help="a name from 'boundtrack scenarios' or a TOML file")
    sp.add_argument("--reference", metavar="FILE.csv",
                    help="a reference path: CSV with columns t,x,y[,theta] (s, m, m, rad)")
    sp.add_argument("--name", help="run name (folder under --out); default: the scenario's or the CSV's stem")
    sp.add_argument("--start", metavar="X,Y,THETA", help="robot start pose (m, m, rad); default: the scenario's, "
                    "or the CSV's first point and heading")
    sp.add_argument("--out", default="results", metavar="DIR", help="output folder (default: results)")
    sp.add_argument("--controller", choices=("constrained", "fixed"),
                    help="NLP gains (default) or the original fixed gains")
    sp.add_argument("--method", choices=("exact", "slsqp", "trust-constr"), help="gain solver (default: exact)")
    sp.add_argument("--heading-lookahead", choices=("predict", "previous", "same"),
                    help="how th_ez(n+1) is formed (SPEC §2; default: predict)")
    sp.add_argument("--plant", choices=("euler", "arc", "pioneer", "pioneer-p3dx"), help="plant (default: arc)")
    sp.add_argument("--actuator-limits", metavar="V,W", help="clip what the plant applies at |V| <= V, |W| <= W")
    sp.add_argument("--sample-time", type=float, metavar="T0", help="sample time T0 in s")
    sp.add_argument("--v-max", type=float, help="bound on |V|, m/s")
    sp.add_argument("--w-max", type=float, help="bound on |W|, rad/s")
    sp.add_argument("--kv-min", type=float, help="lower bound of kv (default 0.92)")
    sp.add_argument("--kw-min", type=float, help="lower bound of kw (default 0.94)")
    sp.add_argument("--kv-max", type=float, help="upper bound of kv (default 1)")
    sp.add_argument("--kw-max", type=float, help="upper bound of kw (default 1)")
    sp.add_argument("--kv", type=float, help="fixed-gain controller: kv (default 0.94)")
    sp.add_argument("--kw", type=float, help="fixed-gain controller: kw (default 0.94)")
    sp.add_argument("--keep-curvature", action="store_true", help="on infeasible samples scale V with the saturated W")
    sp.add_argument("--disturbance", choices=("none", "eq26", "gaussian", "slip"),
                    help="disturbance on the applied velocities")
    sp.add_argument("--seed", type=int, help="seed of the run's random generator (gaussian disturbance)")
    sp.add_argument("--allow-infeasible-reference", action="store_true",
                    help="run a reference faster than v_max anyway (samples get status infeasible_v)")
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    from boundtrack.io.tables import TABLE_FORMATS

    sp.add_argument("--format", choices=TABLE_FORMATS, default="csv",
                    help="time series as timeseries.csv (default) or timeseries.parquet (needs pyarrow: "
                         "pip install 'boundtrack[parquet]')")
    sp.set_defaults(func=_cmd_run)

    sp = sub.add_parser("reproduce", help="reproduce every experiment of Sections 4.1-4.4 with figures and a report",
                        description="Run the six paper scenarios on the arc and pioneer plants, draw Figs. 12-14 "
                                    "and write OUT/report.md, which puts each claim of the paper beside our number.")
    sp.add_argument("--out", default="results", metavar="DIR", help="output folder (default: results)")
    sp.add_argument("--no-figures", action="store_true", help="skip the figures (faster)")
    sp.set_defaults(func=_cmd_reproduce)

    for module in ("boundtrack.cli.compare", "boundtrack.cli.reach"):
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            continue
        mod.register(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except (ValueError, OSError) as exc:
        print(f"boundtrack: error: {exc}", file=sys.stderr)
        return 2
    except ImportError as exc:
        print(f"boundtrack: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("boundtrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())

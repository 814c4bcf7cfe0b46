"""The ``boundtrack`` command: ``run``, ``scenarios``, ``reproduce``, ``compare``, ``reach``, ``reach-campaign``.

Every handler returns an exit code. Bad input raises ``ValueError`` (or ``OSError``) with a message naming
the field; :func:`main` prints it as one line on stderr and exits 2 — never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from boundtrack._version import __version__
from boundtrack.cli.interrupt import Terminated, stop_on_signals
from boundtrack.cli.paths import check_input_file, check_out_dir
from boundtrack.cli.progress import progress, progress_callback

EPILOG = ("Documentation: README.md and docs/ (make docs builds the site). Every command stages its output beside "
          "--out and renames it into place when complete (docs/claims.md). Exit codes: 0 done, 1 a paper claim not "
          "reproduced, 2 bad input, 130 interrupted (SIGINT), 143 terminated (SIGTERM).")

#: Runs of at least this many samples show a progress bar (simulate reports, the CLI draws).
LONG_RUN = 10_000
#: The limits a kink in a timed CSV's points breaks: its heading turns within one sample.
TURN_LIMITS = ("w_max", "alpha_max", "wheel_speed_max")
#: Added to what is said of a timed CSV that turns faster than the limits allow.
TIMED_CORNERS_HINT = ("; a path with corners is better given untimed, as --path FILE.csv (columns x,y), which "
                      "times it within the limits and blends or stops at its corners")


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that reads a value starting with ``-`` and a digit (``--start -1,0,0``,
    ``--accel-max -.5,1``) as a value: argparse's own test takes only a single negative number, so a negative
    comma-separated list was read as an unknown option. No option of boundtrack starts with a digit."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")


_CHOICE = re.compile(r"^argument (?P<opt>[^:]+): invalid choice: (?P<got>.+?) \(choose from (?P<allowed>.*)\)$")


class OneLineParser(_Parser):
    """An ``ArgumentParser`` whose errors are one line on stderr, naming the option (and, for a choice, every
    allowed value), exit code 2, instead of the usage block; negative values as :class:`_Parser`. Subcommands'
    parsers are of this class too (``add_subparsers`` uses the parent's class)."""

    def error(self, message: str) -> NoReturn:
        """Print ``boundtrack: error: OPTION: problem (see PROG --help)`` and exit 2."""
        m = _CHOICE.match(message)
        if m:
            allowed = ", ".join(a.strip().strip("'") for a in m["allowed"].split(","))
            message = f"{m['opt']}: invalid choice {m['got']}; expected one of {allowed}"
        else:
            message = message.removeprefix("argument ")
        self.exit(2, f"boundtrack: error: {message} (see {self.prog} --help)\n")


def parse_floats(text: str, n: int, name: str) -> tuple[float, ...]:
    """``text`` as ``n`` comma-separated numbers (``-1,0,0.5``), or a one-line ``ValueError`` naming the option
    ``name``."""
    parts = text.split(",")
    if len(parts) != n:
        raise ValueError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    try:
        return tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{name}: expected {n} comma-separated numbers, got {text!r}") from None


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from boundtrack.spec import load_spec, scenario_names

    for name in scenario_names():
        print(f"{name:32s} {load_spec(name).description}")
    return 0


def _cmd_spec(args: argparse.Namespace) -> int:
    import json

    from boundtrack.spec import json_schema, load_spec, spec_to_json

    if args.schema:
        if args.scenario is not None:  # the schema is one for every run: a name here is a mistake
            raise ValueError(f"--schema: takes no SCENARIO|FILE, got {args.scenario!r}")
        print(json.dumps(json_schema(), indent=2))
        return 0
    if args.scenario is None:
        raise ValueError("spec: give SCENARIO|FILE (or --schema)")
    print(json.dumps(spec_to_json(load_spec(args.scenario)), indent=2))
    return 0


#: Options of ``run`` that set one field of the run specification: option -> (spec path, how to convert).
RUN_OPTIONS: dict[str, tuple[tuple[str, ...], str]] = {
    "--name": (("name",), "str"),
    "--sample-time": (("sample_time",), "float"),
    "--start": (("start",), "pose"),
    "--seed": (("seed",), "int"),
    "--v-max": (("limits", "v_max"), "float"),
    "--w-max": (("limits", "w_max"), "float"),
    "--wheel-speed-max": (("limits", "wheel_speed_max"), "float"),
    "--track-width": (("limits", "track_width"), "float"),
    "--controller": (("controller",), "kind"),
    "--method": (("controller", "method"), "str"),
    "--heading-lookahead": (("controller", "heading_lookahead"), "str"),
    "--kv-min": (("controller", "kv_min"), "float"),
    "--kw-min": (("controller", "kw_min"), "float"),
    "--kv-max": (("controller", "kv_max"), "float"),
    "--kw-max": (("controller", "kw_max"), "float"),
    "--kv": (("controller", "kv"), "float"),
    "--kw": (("controller", "kw"), "float"),
    "--keep-curvature": (("controller", "keep_curvature"), "flag"),
    "--preset": (("controller", "preset"), "str"),
    "--hold-after": (("run", "hold_after"), "float"),
    "--forward-only": (("controller", "direction"), "const:forward"),
    "--reverse": (("controller", "direction"), "const:reverse"),
    "--plant": (("plant", "kind"), "str"),
    "--disturbance": (("disturbance",), "kind"),
    "--allow-infeasible-reference": (("allow_infeasible_reference",), "flag"),
    "--strict-reference": (("run", "strict_reference"), "flag"),
    "--corners": (("reference", "corners"), "str"),
    "--corner-tolerance": (("reference", "corner_tolerance"), "float"),
    "--smoothing": (("reference", "smoothing"), "smoothing"),
}


def _toml_value(text: str) -> object:
    """A ``--set`` value: TOML syntax (numbers, true/false, [lists], "strings"), else the text itself."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _one_source(args: argparse.Namespace) -> None:
    """Refuse more than one of the run's sources (a scenario, a reference CSV or bag, a path)."""
    given = [opt for opt, v in (("SCENARIO", args.scenario), ("--reference", args.reference),
                                ("--reference-bag", args.reference_bag), ("--path", args.path)) if v is not None]
    if len(given) > 1:
        raise ValueError(f"run: give one of SCENARIO|FILE.toml, --reference FILE.csv, --reference-bag BAG or "
                         f"--path FILE.csv, not {' and '.join(given)}")


def _spec_from_args(args: argparse.Namespace):
    """The run specification: the scenario (or a CSV reference), then every option given, validated once."""
    from boundtrack.spec import load_spec, spec_from_dict, with_changes

    _one_source(args)
    if args.topic is not None and args.reference_bag is None:
        raise ValueError("--topic: only with --reference-bag BAG")
    if args.path is not None:
        path = Path(args.path).expanduser()
        spec = spec_from_dict({"name": path.stem or "run", "start": "reference",
                               "reference": {"kind": "path", "path": str(path.resolve())}}, source="--path")
    elif args.reference is not None or args.reference_bag is not None:
        if args.reference_bag is not None:
            from boundtrack.io.bags import reference_bag_section

            path = Path(args.reference_bag).expanduser()
            section, desc = reference_bag_section(path, args.topic)
            spec = spec_from_dict({"name": path.stem or "run", "description": desc, "start": "reference",
                                   "reference": {**section, "path": str(path.resolve())}}, source="--reference-bag")
        else:
            path = Path(args.reference).expanduser()
            spec = spec_from_dict({"name": path.stem or "run", "start": "reference",
                                   "reference": {"kind": "csv", "path": str(path.resolve())}}, source="--reference")
    elif args.scenario is not None:
        spec = load_spec(args.scenario)
    else:
        raise ValueError("run: give a scenario name, a scenario .toml file, a run's summary.json, or "
                         "--reference FILE.csv (see 'boundtrack scenarios')")
    changes: dict[tuple[str, ...], object] = {}
    options: dict[tuple[str, ...], str] = {}
    for opt, (path_, conv) in RUN_OPTIONS.items():
        value = getattr(args, opt[2:].replace("-", "_"))
        if value is None or value is False:
            continue
        if conv == "pose":
            value = list(parse_floats(value, 3, opt))
        elif conv == "kind":
            value = {"kind": value}
        elif conv == "flag":
            value = True
        elif conv == "smoothing" and value != "auto":
            try:
                value = float(value)
            except ValueError:
                raise ValueError(f"{opt}: expected auto or a standard deviation in m, got {value!r}") from None
        elif conv.startswith("const:"):
            value = conv[len("const:"):]
        changes[path_] = value
        options[path_] = opt
    if args.accel_max is not None:
        am, alm = parse_floats(args.accel_max, 2, "--accel-max")
        changes[("limits", "a_max")], changes[("limits", "alpha_max")] = am, alm
        options[("limits", "a_max")] = options[("limits", "alpha_max")] = "--accel-max"
    if args.actuator_limits is not None:
        av, aw = parse_floats(args.actuator_limits, 2, "--actuator-limits")
        changes[("plant", "actuator_v_max")], changes[("plant", "actuator_w_max")] = av, aw
        options[("plant", "actuator_v_max")] = options[("plant", "actuator_w_max")] = "--actuator-limits"
    for item in args.set or ():
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set: expected FIELD=VALUE (e.g. controller.kv_min=0.9), got {item!r}")
        path_ = tuple(p.strip() for p in key.split("."))
        changes[path_] = _toml_value(text.strip())
        options[path_] = f"--set {key.strip()}"
    return with_changes(spec, changes, options=options) if changes else spec


def _is_file_argument(scenario: str) -> bool:
    """True if SCENARIO names a file rather than a shipped scenario (as :func:`load_spec` decides)."""
    from boundtrack.spec import scenario_names

    return scenario not in scenario_names() and (scenario.lower().endswith((".toml", ".json"))
                                                 or Path(scenario).exists())


def _cmd_run(args: argparse.Namespace) -> int:
    from boundtrack.cli.firstrun import prepare_solver
    from boundtrack.experiments.run import execute, write_run_files
    from boundtrack.io.atomic import staged_dir
    from boundtrack.spec.models import ConstrainedSpec

    _one_source(args)
    if args.reference is not None:
        check_input_file("--reference", args.reference)
    elif args.path is not None:
        check_input_file("--path", args.path)
    elif args.reference_bag is not None:
        pass  # a bag may be a folder: io.bags checks it, naming --reference-bag
    elif args.scenario is not None and _is_file_argument(args.scenario):
        check_input_file("SCENARIO", args.scenario)
    check_out_dir("--out", args.out)
    if args.format == "parquet":
        from boundtrack.io.tables import require_pyarrow

        require_pyarrow()  # before any work
    if args.bag is not None:
        from boundtrack.cli.export import check_bag, write_bag

        check_bag(args.bag)  # before any work
    spec = _spec_from_args(args)
    source = next((opt for opt, v in (("--reference", args.reference), ("--reference-bag", args.reference_bag),
                                      ("--path", args.path)) if v is not None), None)
    # Read the user's file before any work, and name the option in its errors; built once: the run uses it.
    try:
        reference = spec.build_reference()
    except ValueError as exc:
        msg = str(exc)
        if source is not None and not msg.startswith(source):
            msg = f"{source}: {msg}"
        turns = any(f"above {lim} =" in msg for lim in TURN_LIMITS)
        raise ValueError(msg + (TIMED_CORNERS_HINT if source == "--reference" and turns else "")) from None
    folder = check_out_dir("--out", Path(args.out) / spec.name, marker="summary.json", inside=True)
    if not spec.allow_infeasible_reference:
        asked = reference.violations(spec.limits.build())
        bad = reference.first_violation(spec.limits.build())
        if bad is not None:
            count = sum(int(v["count"]) for v in asked.values())
            hint = TIMED_CORNERS_HINT if source == "--reference" and set(asked) & set(TURN_LIMITS) else ""
            print(f"boundtrack: warning: {bad} ({count} sample(s) over a limit in all): tracked with bounded "
                  f"commands; what it asks of each limit is in summary.json, reference_violations "
                  f"(--strict-reference refuses such a reference){hint}", file=sys.stderr)
    if isinstance(spec.controller, ConstrainedSpec) and spec.controller.method == "exact":
        prepare_solver()  # the exact solver's kernel: compiled once per machine, and the user is told so
    with staged_dir(folder) as tmp:
        run, summary = execute(spec, reference=reference,
                               progress=progress_callback(f"run {spec.name}", min_total=LONG_RUN))
        write_run_files(tmp, run, summary, figures=not args.no_figures, fmt=args.format)
    print(f"{folder}: {summary['samples']} samples, cost {summary['cost']:.3f}, "
          f"max |V| {summary['max_abs_v']:.3f} m/s, "
          f"max |W| {summary['max_abs_w']:.3f} rad/s, "
          f"error after convergence {summary['error_after_convergence_max']:.4f} m, "
          f"statuses {summary['status_counts']}")
    if args.bag is not None:
        write_bag(folder, args.bag)
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    """Exit 0 when every claim of the table holds, 1 when any fails (listed on stderr)."""
    from boundtrack.experiments.claims import tally
    from boundtrack.experiments.reproduce import reproduce

    check_out_dir("--out", args.out, marker="claims.json")
    report, claims = reproduce(args.out, progress=progress, figures=not args.no_figures)
    print(f"{report}: {tally(claims)}")
    for c in claims:
        print(f"  [{'ok' if c.holds else 'NO'}] {c.claim.key} ({c.claim.origin}): {c.ours}; accepted "
              f"{c.claim.accepted}")
    failed = [c.claim.key for c in claims if not c.holds]
    if failed:
        print(f"boundtrack: {len(failed)} claim(s) not reproduced: {', '.join(failed)} (see {report})",
              file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``boundtrack`` argument parser with every subcommand registered (the source of ``--help``)."""
    from boundtrack.control.presets import PRESETS
    from boundtrack.control.tracker import PAPER_FIXED_GAIN
    from boundtrack.core.law import LOOKAHEADS
    from boundtrack.core.params import DEFAULT_GAINS as g
    from boundtrack.solvers import METHODS
    from boundtrack.spec import kinds

    ap = OneLineParser(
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

    sp = sub.add_parser("spec", help="print a scenario's full run specification, or the JSON schema of one",
                        description="Print the fully resolved run specification of SCENARIO|FILE as JSON (every "
                                    "option, defaults included), or with --schema the JSON Schema of a run "
                                    "specification (docs/spec.schema.json).")
    sp.add_argument("scenario", nargs="?", metavar="SCENARIO|FILE", help="a shipped name, a .toml or a .json")
    sp.add_argument("--schema", action="store_true", help="print the JSON Schema instead")
    sp.set_defaults(func=_cmd_spec)

    sp = sub.add_parser(
        "run", help="run one scenario (shipped name, TOML file, a run's summary.json, or a reference CSV)",
        description="Run one scenario and write OUT/<name>/timeseries.csv, summary.json (metrics and the full "
                    "resolved run specification) and figures. Options override the scenario's settings; an "
                    "option that does not apply to the chosen kind (e.g. --kv with the constrained controller) "
                    "is an error.",
        epilog="Examples: boundtrack run paper-4.4-nlp | boundtrack run my.toml --plant pioneer | "
               "boundtrack run --reference path.csv --start 0,0,0 --v-max 0.7 | "
               "boundtrack run results/paper-4.4-nlp/summary.json (rerun) | "
               "boundtrack run paper-4.1-square --set controller.kv_min=0.9")
    sp.add_argument("scenario", nargs="?", metavar="SCENARIO|FILE.toml",
                    help="a name from 'boundtrack scenarios', a TOML file, or a run's summary.json")
    sp.add_argument("--reference", metavar="FILE.csv",
                    help="a reference path: CSV with columns t,x,y[,theta] (s, m, m, rad)")
    sp.add_argument("--reference-bag", metavar="BAG",
                    help="a reference recorded in a ROS 2 bag: Odometry/PoseStamped (timed) or Path (walked at "
                         "0.8 v_max); see docs/ros2.md")
    sp.add_argument("--topic", metavar="TOPIC", help="the --reference-bag topic (default: its only reference topic)")
    sp.add_argument("--bag", metavar="FILE",
                    help="also write the run as a ROS 2 bag (FILE.mcap, FILE.db3 or a rosbag2 folder; docs/ros2.md)")
    sp.add_argument("--path", metavar="FILE.csv",
                    help="a geometric path: CSV with columns x,y (m), no time, timed as the fastest reference within "
                         "the limits, within --corner-tolerance of the polyline (docs/paths.md)")
    sp.add_argument("--name", help="run name (folder under --out); default: the scenario's or the CSV's stem")
    sp.add_argument("--start", metavar="X,Y,THETA", help="robot start pose (m, m, rad); default: the scenario's, "
                    "or the CSV's first point and heading")
    sp.add_argument("--out", default="results", metavar="DIR", help="output folder (default: results)")
    sp.add_argument("--controller", choices=kinds("controller"),
                    help="controller kind (default: constrained, the paper's NLP gains; fixed: the original "
                         "fixed gains; kanayama, mpc, pure-pursuit, nmpc, mppi, rpp, graceful: baselines)")
    sp.add_argument("--method", choices=METHODS, help="gain solver of the constrained controller (default: exact)")
    sp.add_argument("--heading-lookahead", choices=LOOKAHEADS,
                    help="how Eq. 11's th_ez(n+1) is formed (default: predict; docs/design.md)")
    sp.add_argument("--plant", choices=kinds("plant"), help="plant (default: arc)")
    sp.add_argument("--actuator-limits", metavar="V,W", help="clip what the plant applies at |V| <= V, |W| <= W")
    sp.add_argument("--sample-time", type=float, metavar="T0", help="sample time T0 in s")
    sp.add_argument("--v-max", type=float, help="bound on |V|, m/s")
    sp.add_argument("--w-max", type=float, help="bound on |W|, rad/s")
    sp.add_argument("--accel-max", metavar="A,ALPHA",
                    help="bounds on |dV/dt| (m/s^2) and |dW/dt| (rad/s^2): held in the constrained controller's "
                         "NLP, the MPC's QP and the smoother, time --path, enforced by an actuator plant "
                         "(--set plant.kind=actuator), violations counted in summary.json")
    sp.add_argument("--wheel-speed-max", type=float, metavar="U",
                    help="bound on the wheel speeds |V +- W B/2| (m/s), with --track-width (as --accel-max)")
    sp.add_argument("--track-width", type=float, metavar="B", help="distance between the wheels (m)")
    sp.add_argument("--kv-min", type=float, help=f"lower bound of kv (default {g.kv_min:g})")
    sp.add_argument("--kw-min", type=float, help=f"lower bound of kw (default {g.kw_min:g})")
    sp.add_argument("--kv-max", type=float, help=f"upper bound of kv (default {g.kv_max:g})")
    sp.add_argument("--kw-max", type=float, help=f"upper bound of kw (default {g.kw_max:g})")
    sp.add_argument("--kv", type=float, help=f"fixed-gain controller: kv (default {PAPER_FIXED_GAIN:g})")
    sp.add_argument("--kw", type=float, help=f"fixed-gain controller: kw (default {PAPER_FIXED_GAIN:g})")
    sp.add_argument("--keep-curvature", action="store_true", help="on infeasible samples scale V with the saturated W")
    sp.add_argument("--preset", choices=tuple(PRESETS),
                    help="constrained controller: named settings (controller.preset; tuned: the latest full "
                         "comparison's, docs/results.md); options given beside it win")
    sp.add_argument("--hold-after", type=float, metavar="S",
                    help="go on S seconds past the reference's end, holding its last point (run.hold_after): "
                         "shows the controller's arrival there (default 0)")
    drive = sp.add_mutually_exclusive_group()
    drive.add_argument("--forward-only", action="store_true",
                       help="constrained controller: V in [0, v_max] (controller.direction = forward, the default)")
    drive.add_argument("--reverse", action="store_true",
                       help="constrained controller: allow V in [-v_max, v_max], driving backwards while the "
                            "reference is behind the robot (controller.direction = reverse; docs/speed-laws.md)")
    sp.add_argument("--disturbance", choices=kinds("disturbance"),
                    help="disturbance on the applied velocities (default: none)")
    sp.add_argument("--seed", type=int, help="seed of the run's random generator (gaussian disturbance)")
    sp.add_argument("--allow-infeasible-reference", action="store_true",
                    help="no warning for a reference that asks more than the limits (it is tracked with bounded "
                         "commands either way; samples get status infeasible_v)")
    sp.add_argument("--strict-reference", action="store_true",
                    help="refuse a reference that asks more than the limits (exit 2) instead of tracking it with "
                         "bounded commands and a warning")
    sp.add_argument("--corners", choices=("blend", "stop"),
                    help="--path: round each corner within --corner-tolerance (blend, the default), or stop at each "
                         "corner and turn in place (stop)")
    sp.add_argument("--corner-tolerance", type=float, metavar="M",
                    help="--path: largest distance of the reference from the polyline of the points, m (0.05)")
    sp.add_argument("--smoothing", metavar="auto|SIGMA",
                    help="--path: the points are noisy; smooth them with a spline, noise estimated (auto) or its "
                         "standard deviation SIGMA in m (default: no smoothing, the points are the path)")
    sp.add_argument("--set", action="append", metavar="FIELD=VALUE",
                    help="set any field of the run specification by its dotted name, value in TOML syntax "
                         "(repeatable; e.g. --set controller.kv_min=0.9 --set metrics.steady_after=20)")
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    from boundtrack.io.tables import TABLE_FORMATS

    sp.add_argument("--format", choices=TABLE_FORMATS, default="csv",
                    help="time series as timeseries.csv (default) or timeseries.parquet (needs pyarrow: "
                         "pip install 'boundtrack[parquet]')")
    sp.set_defaults(func=_cmd_run)

    sp = sub.add_parser("reproduce", help="reproduce every experiment of Sections 4.1-4.4 with figures and a report",
                        description="Run the six paper scenarios on the arc and pioneer plants, draw Figs. 12-14 "
                                    "and write OUT/report.md, which puts each claim of the paper beside our number. "
                                    "Exit code 1 if a claim is not reproduced.")
    sp.add_argument("--out", default="results/reproduce", metavar="DIR",
                    help="output folder, replaced whole when complete (default: results/reproduce)")
    sp.add_argument("--no-figures", action="store_true", help="skip the figures (faster)")
    sp.set_defaults(func=_cmd_reproduce)

    for module in ("boundtrack.cli.compare", "boundtrack.cli.reach", "boundtrack.cli.export", "boundtrack.cli.sweep",
                   "boundtrack.cli.ros2"):
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            continue
        mod.register(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; exit codes: 0 done, 1 claims not reproduced (``reproduce``), 2 bad input, 3 missing
    optional dependency, 130 SIGINT (Ctrl-C), 143 SIGTERM. An interrupted command leaves its previous output
    intact and no temporary folder (boundtrack.cli.interrupt).

    The signal handlers come first, before the parser imports numpy, scipy and numba: a signal in the first
    instant is one line and the exit code too, never a traceback or a silent -15."""
    try:
        with stop_on_signals() as done:
            try:
                parser = build_parser()
                args = parser.parse_args(argv)
                if not getattr(args, "func", None):
                    parser.print_help()
                    return 2
                return int(args.func(args))
            finally:
                done()
    except ValueError as exc:
        print(f"boundtrack: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # never a raw "[Errno 17] ...": the file and the reason, on one line
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"boundtrack: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except ImportError as exc:
        print(f"boundtrack: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("boundtrack: interrupted (SIGINT); previous outputs kept", file=sys.stderr)
        return 130
    except Terminated:
        print("boundtrack: terminated (SIGTERM); previous outputs kept", file=sys.stderr)
        return 143


if __name__ == "__main__":
    raise SystemExit(main())

"""``boundtrack ros2 node`` and ``boundtrack ros2 sim``: the live ROS 2 node on Cyclone DDS (docs/ros2.md).

The parameter file is Nav2's form, ``boundtrack: ros__parameters: {...}``: ``sample_time``, ``controller`` and
``limits`` are the run specification's (validated by its models, the same one-line errors as a scenario
file); every other key is a :class:`~boundtrack.integrations.ros2.node.NodeOptions` field.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from boundtrack.cli.paths import check_input_file

#: The parameters that are the run specification's, as in a scenario file.
SPEC_KEYS = ("sample_time", "controller", "limits")
#: The node names a parameter file may use for boundtrack's section (ROS 2's wildcard included).
NODE_NAMES = ("boundtrack", "/**")
# A reference is not a node parameter (plans arrive on /plan); the run specification needs one to validate.
_NO_REFERENCE = {"kind": "segments", "segments": [[0.0, 0.0, 1.0]]}


def _nested(params: Mapping[str, Any], where: str) -> dict[str, Any]:
    """ROS 2's dotted parameter names (``limits.v_max: 0.5``) as nested tables, beside nested ones."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        if not isinstance(key, str):
            raise ValueError(f"{where}: parameter names must be strings, got {key!r}")
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"{where}: {key}: {p} is both a value and a table")
        if isinstance(value, Mapping):
            value = _nested(value, where)
            if isinstance(node.get(parts[-1]), dict):
                node[parts[-1]].update(value)
                continue
        node[parts[-1]] = value
    return out


def load_params(path: str | Path | None) -> tuple[Any, Any]:
    """``(RunSpec, NodeOptions)`` of a Nav2-style parameter file (None: the run specification's defaults).

    ValueError (one line naming the file and the parameter) for a bad file.
    """
    from boundtrack.integrations.ros2.node import NodeOptions
    from boundtrack.spec import spec_from_dict

    if path is None:
        return spec_from_dict({"reference": _NO_REFERENCE}), NodeOptions()
    import yaml

    file = check_input_file("--params", path)
    where = str(path)
    try:
        data = yaml.safe_load(file.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"{where}: not UTF-8 text, expected a ROS 2 parameter file (YAML)") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{where}: malformed YAML: {' '.join(str(exc).split())}") from None
    section = None
    if isinstance(data, Mapping):
        section = next((data[k] for k in NODE_NAMES if k in data), None)
    if not isinstance(section, Mapping) or not isinstance(section.get("ros__parameters"), Mapping):
        raise ValueError(f"{where}: expected 'boundtrack:' (or '/**:') with 'ros__parameters:' under it, "
                         "as in a Nav2 parameter file")
    others = sorted(str(k) for k in section if k != "ros__parameters")
    if others:
        raise ValueError(f"{where}: boundtrack.{others[0]}: expected only ros__parameters")
    params = _nested(section["ros__parameters"], where)
    spec_part = {k: params.pop(k) for k in SPEC_KEYS if k in params}
    unknown = sorted(set(params) - set(NodeOptions.names()))
    if unknown:
        raise ValueError(f"{where}: {unknown[0]}: not a parameter of the node (parameters: "
                         f"{', '.join((*SPEC_KEYS, *NodeOptions.names()))})")
    spec = spec_from_dict({**spec_part, "reference": _NO_REFERENCE}, source=where)
    try:
        options = NodeOptions(**params)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    return spec, options


@contextmanager
def _stop_on_signals(stop: Any) -> Iterator[None]:
    """SIGINT and SIGTERM call ``stop()`` (the loop then ends and the robot gets its last zero command)."""
    previous = {s: signal.signal(s, lambda signum, frame: stop()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


def _domain(args: argparse.Namespace) -> int:
    from boundtrack.integrations.ros2.dds import domain_id_from_env

    return domain_id_from_env(args.domain_id)


def _cmd_node(args: argparse.Namespace) -> int:
    spec, options = load_params(args.params)
    domain = _domain(args)
    from boundtrack.cli.firstrun import prepare_solver
    from boundtrack.integrations.ros2.node import TrackingNode
    from boundtrack.spec.models import ConstrainedSpec

    if isinstance(spec.controller, ConstrainedSpec) and spec.controller.method == "exact":
        prepare_solver()  # compiled once per machine (the user is told), before the node is ready
    controller = spec.build_controller()
    node = TrackingNode(controller, spec.limits.build(), spec.sample_time, options, domain_id=domain)
    cmd = "TwistStamped" if options.cmd_vel_stamped else "Twist"
    with _stop_on_signals(node.stop):
        print(f"boundtrack ros2 node: ready on domain {domain}: {options.odom_topic}, {options.plan_topic} -> "
              f"{options.cmd_vel_topic} ({cmd}) every {spec.sample_time:g} s, {options.reference_topic}, "
              f"{options.status_topic}; controller {spec.controller.kind}, v_max {spec.limits.v_max:g} m/s, "
              f"w_max {spec.limits.w_max:g} rad/s", file=sys.stderr, flush=True)
        try:
            node.spin()
        finally:
            node.close()
    print(f"boundtrack ros2 node: stopped after {node.ticks} commands; last command zero", file=sys.stderr)
    return 0


def _cmd_sim(args: argparse.Namespace) -> int:
    import math

    from boundtrack.cli.main import parse_floats
    from boundtrack.sim.plants import make_plant

    for opt, value, low in (("--cmd-timeout", args.cmd_timeout, 0.0), ("--plan-delay", args.plan_delay, None)):
        if not math.isfinite(value) or (value <= low if low is not None else value < 0.0):
            raise ValueError(f"{opt}: expected seconds {'> 0' if low is not None else '>= 0'}, got {value:g}")
    spec, options = load_params(args.params)
    reference = None
    start: tuple[float, ...] = (0.0, 0.0, 0.0)
    if args.scenario is not None:  # the robot of the scenario: its T0, plant and start, and its reference
        from boundtrack.spec import load_spec

        spec = load_spec(args.scenario)
        reference = spec.reference.build(spec.context())
        start = spec.resolved_start(reference)
        plant = spec.build_plant() if args.plant is None else make_plant(args.plant, spec.sample_time)
    else:
        plant = make_plant(args.plant or "arc", spec.sample_time)
    if args.start is not None:
        start = parse_floats(args.start, 3, "--start")
    domain = _domain(args)
    from boundtrack.integrations.ros2.sim import SimRobot

    robot = SimRobot(plant, (start[0], start[1], start[2]), options, domain_id=domain,
                     cmd_timeout=args.cmd_timeout)
    sent = [reference is None or args.no_plan]
    matched_at: list[int] = []

    def on_step(r: SimRobot) -> None:
        if sent[0]:
            return
        if not matched_at and r.plan_writer.get_matched_subscriptions():
            matched_at.append(r.steps)
        # the plan waits for a reader and a few odometry messages, so the node tracks from its first sample
        if matched_at and r.steps - matched_at[0] >= round(args.plan_delay / r.sample_time):
            assert reference is not None
            r.publish_plan(reference)
            sent[0] = True
            print(f"boundtrack ros2 sim: published {options.plan_topic} ({len(reference)} poses)",
                  file=sys.stderr, flush=True)

    with _stop_on_signals(robot.stop):
        print(f"boundtrack ros2 sim: ready on domain {domain}: {plant.name} plant at {start}, "
              f"{options.cmd_vel_topic} -> {options.odom_topic} every {plant.sample_time:g} s",
              file=sys.stderr, flush=True)
        try:
            robot.spin(on_step)
        finally:
            robot.close()
    print(f"boundtrack ros2 sim: stopped after {robot.steps} steps", file=sys.stderr)
    return 0


def example_params() -> str:
    """The shipped example parameter file (``boundtrack/integrations/ros2/boundtrack.yaml``): every default."""
    from importlib import resources

    return resources.files("boundtrack.integrations.ros2").joinpath("boundtrack.yaml").read_text(encoding="utf-8")


def _cmd_params(args: argparse.Namespace) -> int:
    sys.stdout.write(example_params())
    return 0


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``ros2`` subcommand (``node``, ``sim``) to ``subparsers``."""
    sp = subparsers.add_parser(
        "ros2", help="a live ROS 2 node (and a simulated robot) on Cyclone DDS, no ROS install needed",
        description="Run boundtrack's controller as a ROS 2 node over Cyclone DDS in ROS 2's wire format "
                    "(rmw_cyclonedds_cpp): it subscribes /odom and /plan and publishes /cmd_vel. Needs the 'ros2' "
                    "extra (pip install 'boundtrack[ros2]'); see docs/ros2.md.")
    sub = sp.add_subparsers(dest="ros2_command", metavar="COMMAND")

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--params", metavar="FILE.yaml",
                       help="Nav2-style parameter file (boundtrack: ros__parameters: sample_time, controller, "
                            "limits, odom_timeout, cmd_vel_stamped, frame_id, topics, node_name, ros_distro; "
                            "boundtrack ros2 params prints them all); default: the run specification's defaults "
                            "(the paper's bounds and T0)")
        p.add_argument("--domain-id", type=int, metavar="N",
                       help="DDS domain id 0..232 (default: $ROS_DOMAIN_ID, else 0)")

    p = sub.add_parser("node", help="track /plan from /odom, publish /cmd_vel every T0",
                       description="Subscribe /odom (nav_msgs/Odometry) and /plan (nav_msgs/Path: stamped poses "
                                   "are a trajectory, unstamped a path timed within the limits); publish /cmd_vel "
                                   "every T0, /boundtrack/reference (PoseStamped) and /boundtrack/status "
                                   "(std_msgs/String, JSON). Zero command without a plan, with odometry older than "
                                   "odom_timeout, and last on SIGINT/SIGTERM (exit 0). Listed in ROS 2's node graph "
                                   "(ros2 node list) as node_name.",
                       epilog="Example: boundtrack ros2 node --params boundtrack.yaml --domain-id 7")
    common(p)
    p.set_defaults(func=_cmd_node)

    p = sub.add_parser("sim", help="a simulated robot: /cmd_vel in, /odom out (optionally a scenario's /plan)",
                       description="One of boundtrack's plants as a ROS 2 robot: every T0 it applies the latest "
                                   "/cmd_vel (zero after --cmd-timeout) and publishes /odom. With --scenario it "
                                   "starts at the scenario's start pose with its plant and T0 and publishes the "
                                   "scenario's reference as a stamped /plan once a node listens.",
                       epilog="Example: boundtrack ros2 sim --scenario paper-4.4-nlp (beside boundtrack ros2 node)")
    common(p)
    p.add_argument("--scenario", metavar="SCENARIO|FILE.toml",
                   help="start pose, plant, T0 and the /plan to publish from a scenario")
    from boundtrack.sim.plants import PLANTS

    p.add_argument("--plant", choices=PLANTS, help="the plant (default: the scenario's, else arc)")
    p.add_argument("--start", metavar="X,Y,THETA", help="start pose (m, m, rad; default: the scenario's, else 0,0,0)")
    p.add_argument("--no-plan", action="store_true", help="with --scenario: do not publish its /plan")
    p.add_argument("--plan-delay", type=float, default=1.0, metavar="S",
                   help="seconds between a /plan reader matching and the plan's publication (default 1)")
    p.add_argument("--cmd-timeout", type=float, default=0.5, metavar="S",
                   help="a /cmd_vel older than this is treated as zero, s (default 0.5)")
    p.set_defaults(func=_cmd_sim)

    p = sub.add_parser("params", help="print the example parameter file (every default, commented)",
                       description="Print the node's parameter file with every default and a comment on each "
                                   "(boundtrack ros2 params > boundtrack.yaml).")
    p.set_defaults(func=_cmd_params)

    def usage(args: argparse.Namespace) -> int:
        sp.print_help(sys.stderr)
        return 2

    sp.set_defaults(func=usage)
    return sp

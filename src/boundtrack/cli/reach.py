"""``boundtrack reach`` and ``boundtrack reach-campaign``: the case study of Section 4.5."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from boundtrack.cli.parallel import add_options, run_with_executor

WORLD_HELP = "a built-in world (free, room, corridor) or a world TOML file (default: free)"


def register(subparsers: Any) -> None:
    """Add the ``reach`` and ``reach-campaign`` subcommands to an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "reach", help="reach a walking person: laser, detection, EKF-SLAM, arc planner, constrained tracker",
        description="Run one episode of the paper's case study (Section 4.5): the robot starts at (-9, 2, 0), "
                    "detects a walking person by scan differencing, localizes with EKF-SLAM (walls and "
                    "corners), replans a circular arc every 0.2 s and tracks it with |V| <= 1 m/s, "
                    "|W| <= 2.5 rad/s until it is within 1 m of the person. Writes DIR/NAME/timeseries.csv, "
                    "summary.json, figures (Figs. 16-17 style) and, with --animate, run.gif.")
    p.add_argument("--world", default="free", metavar="NAME|FILE.toml", help=WORLD_HELP)
    p.add_argument("--seed", type=int, default=0, help="random seed of the episode (default 0)")
    p.add_argument("--name", default=None, help="output folder name (default reach-WORLD-seedN)")
    p.add_argument("--out", default="results", metavar="DIR", help="output directory (default results)")
    p.add_argument("--no-slam", action="store_true", help="localize on odometry alone (no EKF-SLAM)")
    p.add_argument("--faults", action="store_true",
                   help="inject faults: 5%% beam dropouts, the person hidden for 2 s, odometry slip")
    p.add_argument("--time-limit", type=float, default=60.0, metavar="S", help="episode time limit, s (60)")
    p.add_argument("--animate", action="store_true", help="also write an animated GIF of the run")
    p.add_argument("--bag", metavar="FILE",
                   help="also write the episode as a ROS 2 bag (scans, estimate, person, map; docs/ros2.md)")
    p.set_defaults(func=cmd_reach)

    c = subparsers.add_parser(
        "reach-campaign", help="run N seeded reaching episodes and their statistics (Fig. 18)",
        description="Run N episodes of the case study, seeded from one SeedSequence, with a progress bar. "
                    "Writes DIR/episodes.csv (one row per episode), DIR/summary.json (success rate, time "
                    "to reach median and p90, worst clearance, max |v| and |w|, detection precision and "
                    "recall) and DIR/distance.png (distance to the agent against time, Fig. 18).")
    c.add_argument("--world", default="free", metavar="NAME|FILE.toml", help=WORLD_HELP)
    c.add_argument("--episodes", type=int, required=True, metavar="N", help="number of episodes (>= 1)")
    c.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    c.add_argument("--out", default="results/reach-campaign", metavar="DIR",
                   help="output directory (default results/reach-campaign)")
    c.add_argument("--no-slam", action="store_true", help="localize on odometry alone (no EKF-SLAM)")
    c.add_argument("--faults", action="store_true",
                   help="inject faults: 5%% beam dropouts, the person hidden for 2 s, odometry slip")
    c.add_argument("--time-limit", type=float, default=60.0, metavar="S", help="episode time limit, s (60)")
    add_options(c)
    c.set_defaults(func=cmd_campaign)


def _positive_time(v: float) -> float:
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"--time-limit: must be a positive number of seconds, got {v}")
    return v


def cmd_reach(args: argparse.Namespace) -> int:
    """Handler of ``reach``; raises ValueError on bad input (main prints ``boundtrack: error: ...``)."""
    from boundtrack.cli.paths import check_out_dir, load_world_option
    from boundtrack.experiments.reach import default_name, run_reach

    time_limit = _positive_time(args.time_limit)
    check_out_dir("--out", args.out)
    if args.bag is not None:
        from boundtrack.cli.export import check_bag, write_bag

        check_bag(args.bag)  # before any work
    world = load_world_option("--world", args.world)
    if args.name is not None and (not args.name or "/" in args.name or args.name in (".", "..")):
        raise ValueError(f"--name: expected a plain folder name, got {args.name!r}")
    check_out_dir("--out", Path(args.out) / (args.name or default_name(world, args.seed)), marker="summary.json",
                  inside=True)
    folder, res = run_reach(world, args.out, seed=args.seed, name=args.name, use_slam=not args.no_slam,
                            animate=args.animate, faults=args.faults, time_limit=time_limit)
    s = res.summary
    brief = {k: s[k] for k in ("reached", "time_to_reach", "min_clearance", "max_abs_v", "max_abs_w",
                               "position_rmse", "heading_rmse_deg", "detections", "missed_detections")}
    sys.stdout.write(f"{folder}\n{json.dumps(brief)}\n")
    if args.bag is not None:
        write_bag(folder, args.bag)
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    """Handler of ``reach-campaign``."""
    if args.episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {args.episodes}")
    from boundtrack.cli.paths import check_out_dir, load_world_option
    from boundtrack.experiments.reach import run_campaign

    time_limit = _positive_time(args.time_limit)
    resumable = (Path(args.out) / "tasks").is_dir()  # an interrupted campaign's finished episodes
    check_out_dir("--out", args.out, marker=None if resumable else "episodes.csv")
    world = load_world_option("--world", args.world)
    folder, result, throughput = run_with_executor(args, lambda **ex: run_campaign(
        world, args.out, episodes=args.episodes, seed=args.seed, use_slam=not args.no_slam, faults=args.faults,
        time_limit=time_limit, **ex))
    a = result.aggregate
    brief = {k: a[k] for k in ("success_rate", "time_to_reach_median", "time_to_reach_p90", "worst_clearance",
                               "max_abs_v", "max_abs_w", "precision", "recall")}
    sys.stdout.write(f"{folder}\n{json.dumps(brief)}\n  {throughput.text()}\n")
    return 0

"""``boundtrack export``: a run folder as a ROS 2 bag; ``--bag`` of ``run`` and ``reach``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sized
from pathlib import Path
from typing import Any

from boundtrack.cli.progress import progress


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``export`` subcommand to ``subparsers`` (from ``ArgumentParser.add_subparsers``)."""
    from boundtrack.io.bags import STORAGES  # rosbags itself is imported only when a bag is written
    sp = subparsers.add_parser(
        "export", help="write a run folder as a ROS 2 bag (MCAP or sqlite3) for Foxglove, rviz, ros2 bag play",
        description="Read RUN_DIR (written by 'boundtrack run' or 'boundtrack reach') and write a rosbag2 at FILE: "
                    "/tf, /odom, /cmd_vel, /reference, /reference_pose; for the case study /estimate, /scan, "
                    "/person and /map_markers. Stamps are the run's clock. FILE ending in .mcap or .db3 is one "
                    "storage file, any other name a rosbag2 folder. Needs the 'bags' extra (pip install "
                    "'boundtrack[bags]'); see docs/ros2.md.",
        epilog="Examples: boundtrack export results/paper-4.4-nlp --to nlp.mcap | "
               "boundtrack export results/reach-room-seed0 --to reach_bag --storage sqlite3")
    sp.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (timeseries.csv, summary.json)")
    sp.add_argument("--to", required=True, metavar="FILE", help="the bag to write (replaced whole if it is a bag)")
    sp.add_argument("--storage", choices=STORAGES,
                    help="rosbag2 storage (default: mcap, or as FILE's .mcap/.db3 suffix says)")
    sp.set_defaults(func=handle)
    return sp


def check_bag(to: str | Path) -> Path:
    """Check a ``--bag FILE`` target before a run starts (extra installed, writable, not something other than
    a bag); ValueError/ImportError name ``--bag``."""
    from boundtrack.io.bags import check_target

    return check_target(to, option="--bag")[0]


def write_bag(folder: str | Path, to: str | Path, *, storage: str | None = None) -> int:
    """Export the run folder ``folder`` to the bag ``to`` with a progress bar; print one line; return 0."""
    from boundtrack.io.bags import export_run

    res = export_run(folder, to, storage=storage,
                     wrap_iter=lambda it: progress(it, f"bag {Path(to).name}",
                                                   total=len(it) if isinstance(it, Sized) else None))
    topics = ", ".join(f"{t} {n}" for t, (_, n) in res.topics.items())
    sys.stdout.write(f"{res.path}: {res.storage} bag of {res.samples} samples ({res.kind}): {topics}\n")
    for note in res.notes:
        sys.stdout.write(f"  note: {note}\n")
    return 0


def handle(args: argparse.Namespace) -> int:
    """Handler of ``export``; ValueError names RUN_DIR or --to (main prints it, exit 2)."""
    return write_bag(args.run_dir, args.to, storage=args.storage)

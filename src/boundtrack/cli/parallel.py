"""The options every campaign command shares: where its tasks run (``--workers``, ``--scheduler``), and
``--restart``; see docs/sweeps.md."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")


def add_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--workers``, ``--scheduler`` and ``--restart`` to a subcommand's parser."""
    from boundtrack.experiments.executor import SCHEDULER_ENV

    parser.add_argument("--workers", type=int, metavar="N",
                        help="local worker processes (default: the machine's cores; 0: in this process)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the tasks on a Dask cluster: its scheduler's address, e.g. tcp://host:8786 "
                             f"(default: ${SCHEDULER_ENV} if set; 'local': this machine); needs boundtrack[dask]")
    parser.add_argument("--restart", action="store_true",
                        help="discard the finished tasks kept in DIR/tasks (by default a rerun resumes)")


def executor_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~boundtrack.experiments.executor.Executor` of the options; ValueError names the option."""
    from boundtrack.experiments.executor import Executor

    try:
        return Executor(workers=args.workers, scheduler=args.scheduler)
    except ValueError as exc:
        raise ValueError(f"--{exc}") from None


def run_with_executor(args: argparse.Namespace, job: Callable[..., T]) -> T:
    """``job(executor=..., progress=..., restart=...)`` on the executor of the options, with one progress bar
    per stage on stderr; the executor and the bars are closed whatever happens."""
    from boundtrack.cli.progress import TaskBars

    executor = executor_from_args(args)  # starts nothing yet
    bars = TaskBars()
    try:
        with executor:
            out = job(executor=executor, progress=bars, restart=args.restart)
    except BaseException:
        bars.close(summary=False)  # the command's error or interruption is its one line
        raise
    bars.close()
    return out


def print_throughput(throughput: Any) -> None:
    """The executor's summary of a run (tasks/s, runs/s, samples/s), one line."""
    print(f"  {throughput.text()}")

"""A small progress bar on stderr (no dependency): ``for x in progress(items, "running"): ...``."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator, Sized
from typing import TypeVar

T = TypeVar("T")

_WIDTH = 28


def progress(items: Iterable[T], label: str, *, total: int | None = None, enabled: bool = True) -> Iterator[T]:
    """Yield ``items`` while drawing ``label [#####.....] k/N elapsed, eta`` on stderr.

    On a terminal the bar is redrawn in place; elsewhere (CI, a pipe) a line is printed at every tenth of the
    work so logs stay short.
    """
    if total is None and isinstance(items, Sized):
        total = len(items)
    stream = sys.stderr
    tty = stream.isatty()
    start = time.perf_counter()
    step = max(1, total // 10) if total else 10

    def line(k: int) -> str:
        el = time.perf_counter() - start
        if not total:
            return f"{label} {k} done {el:5.1f}s"
        fill = int(_WIDTH * k / total)
        eta = el / k * (total - k) if k else 0.0
        return f"{label} [{'#' * fill}{'.' * (_WIDTH - fill)}] {k}/{total} {el:5.1f}s eta {eta:5.1f}s"

    k = 0
    if enabled and tty:
        stream.write("\r" + line(0))
        stream.flush()
    for item in items:
        yield item
        k += 1
        if not enabled:
            continue
        if tty:
            stream.write("\r" + line(k))
            stream.flush()
        elif k % step == 0 or k == total:
            stream.write(line(k) + "\n")
            stream.flush()
    if enabled:
        if tty:
            stream.write("\n")
        elif total is None or k != total:
            stream.write(line(k) + "\n")
        stream.flush()

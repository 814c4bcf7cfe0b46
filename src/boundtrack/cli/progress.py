"""A small progress bar on stderr (no dependency): ``for x in progress(items, "running"): ...``."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator, Sized
from typing import TypeVar

T = TypeVar("T")


def progress(items: Iterable[T], label: str, *, total: int | None = None, enabled: bool = True) -> Iterator[T]:
    """Yield ``items`` while drawing ``label [#####.....] k/N elapsed`` on stderr.

    On a non-terminal stderr (CI, a pipe) it prints one line per item instead of redrawing.
    """
    if total is None and isinstance(items, Sized):
        total = len(items)
    stream = sys.stderr
    tty = enabled and stream.isatty()
    start = time.perf_counter()
    k = 0

    def draw(final: bool = False) -> None:
        if not enabled:
            return
        el = time.perf_counter() - start
        if total:
            width = 28
            fill = int(width * k / total)
            bar = "#" * fill + "." * (width - fill)
            text = f"{label} [{bar}] {k}/{total} {el:5.1f}s"
        else:
            text = f"{label} {k} {el:5.1f}s"
        if tty:
            stream.write("\r" + text + ("\n" if final else ""))
        elif final or k:
            stream.write(text + "\n")
        stream.flush()

    for item in items:
        yield item
        k += 1
        if tty or (total and k < total):
            draw()
    draw(final=True)

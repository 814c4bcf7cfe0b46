"""A small progress bar on stderr (no dependency): ``for x in progress(items, "running"): ...``, or a
``progress(done, total)`` callback for code that reports its own progress (:func:`progress_callback`)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sized
from typing import TypeVar

T = TypeVar("T")

_WIDTH = 28


class Bar:
    """``label [#####.....] k/N elapsed, eta`` on stderr: redrawn in place on a terminal; elsewhere (CI, a
    pipe) a line at every tenth of the work so logs stay short."""

    def __init__(self, label: str, total: int | None, *, enabled: bool = True) -> None:
        self.label, self.total, self.enabled = label, total, enabled
        self.stream = sys.stderr
        self.tty = self.stream.isatty()
        self.start = time.perf_counter()
        self.step = max(1, total // 10) if total else 10
        self.k = 0
        self._logged = 0
        if enabled and self.tty:
            self._write("\r" + self.line(0))

    def line(self, k: int) -> str:
        """The bar's text for ``done`` items."""
        el = time.perf_counter() - self.start
        if not self.total:
            return f"{self.label} {k} done {el:5.1f}s"
        fill = int(_WIDTH * k / self.total)
        eta = el / k * (self.total - k) if k else 0.0
        return f"{self.label} [{'#' * fill}{'.' * (_WIDTH - fill)}] {k}/{self.total} {el:5.1f}s eta {eta:5.1f}s"

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def update(self, k: int) -> None:
        """``k`` of ``total`` done."""
        self.k = k
        if not self.enabled:
            return
        if self.tty:
            self._write("\r" + self.line(k))
        elif k // self.step > self._logged // self.step or k == self.total:
            self._logged = k
            self._write(self.line(k) + "\n")

    def close(self) -> None:
        """End the bar: its last line, then a newline (on a terminal)."""
        if not self.enabled:
            return
        if self.tty:
            self._write("\n")
        elif self.total is None or self.k != self.total:
            self._write(self.line(self.k) + "\n")


def progress(items: Iterable[T], label: str, *, total: int | None = None, enabled: bool = True) -> Iterator[T]:
    """Yield ``items`` while drawing a :class:`Bar` on stderr."""
    if total is None and isinstance(items, Sized):
        total = len(items)
    bar = Bar(label, total, enabled=enabled)
    k = 0
    for item in items:
        yield item
        k += 1
        bar.update(k)
    bar.close()


def progress_callback(label: str, *, min_total: int = 0) -> Callable[[int, int], None]:
    """A ``progress(done, total)`` callback (e.g. for :func:`boundtrack.sim.loop.simulate`) drawing a
    :class:`Bar`, silent when ``total < min_total``; the bar closes when ``done == total``."""
    bars: list[Bar] = []

    def report(done: int, total: int) -> None:
        if not bars:
            bars.append(Bar(label, total, enabled=total >= min_total))
        bars[0].update(done)
        if done >= total:
            bars.pop().close()

    return report

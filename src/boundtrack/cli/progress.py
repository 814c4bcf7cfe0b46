"""A small progress bar on stderr (no dependency): ``for x in progress(items, "running"): ...``, a
``progress(done, total)`` callback for code that reports its own progress (:func:`progress_callback`), or
:class:`TaskBars` as the executor's progress callback (one bar per label, over all workers)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sized
from typing import Any, TextIO, TypeVar

T = TypeVar("T")

_WIDTH = 28


class ProgressBar:
    """``label [#####.....] k/N elapsed, eta`` on ``stream`` (default stderr).

    On a terminal (``stream.isatty()``) the bar is redrawn in place; elsewhere (CI, a pipe, a log file) nothing
    is written until :meth:`close`, which writes one summary line (``label: k/N in T s``), so a log holds one
    line per bar. ``start``: items already done before this session (e.g. resumed tasks); the ETA is from the
    rate of the others.
    """

    def __init__(self, label: str, total: int | None = None, *, start: int = 0, enabled: bool = True,
                 stream: TextIO | None = None) -> None:
        self.label, self.total, self.start, self.enabled = label, total, start, enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = _isatty(self.stream)
        self.t0 = time.perf_counter()
        self.k = start
        self._first: tuple[float, int] | None = None  # (elapsed s, k) at the first item done here
        if enabled and self.tty:
            self._write("\r" + self.line(start))

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def line(self, k: int) -> str:
        """The bar's text for ``k`` items done."""
        el = time.perf_counter() - self.t0
        if not self.total:
            return f"{self.label} {k} done {el:5.1f}s"
        fill = int(_WIDTH * k / self.total)
        if self._first is not None and k > self._first[1]:  # the rate since the first item: start-up excluded
            t1, k1 = self._first
            eta = (el - t1) / (k - k1) * (self.total - k)
        else:
            new = k - self.start
            eta = el / new * (self.total - k) if new > 0 else 0.0
        return f"{self.label} [{'#' * fill}{'.' * (_WIDTH - fill)}] {k}/{self.total} {el:5.1f}s eta {eta:5.1f}s"

    def update(self, k: int) -> None:
        """``k`` items are done."""
        if self._first is None and k > self.start:
            self._first = (time.perf_counter() - self.t0, k)
        self.k = k
        if not self.enabled:
            return
        if self.tty:
            self._write("\r" + self.line(k))

    def summary(self) -> str:
        """The closing line off a terminal: ``label: k/N in T s`` (``k resumed`` when some were)."""
        el = time.perf_counter() - self.t0
        of = f"{self.k}/{self.total}" if self.total else f"{self.k}"
        return f"{self.label}: {of} done in {el:.1f} s" + (f" ({self.start} resumed)" if self.start else "")

    def note(self, text: str) -> None:
        """A line of its own (e.g. a warning) while the bar is shown: the bar is redrawn below it."""
        if self.tty and self.enabled:
            self._write("\r\x1b[K" + text + "\n" + self.line(self.k))
        else:
            self._write(text + "\n")

    def close(self, *, summary: bool = True) -> None:
        """End the bar: a newline after it on a terminal, its one summary line elsewhere (none with
        ``summary=False``: an interrupted command says so in its own line)."""
        if not self.enabled:
            return
        if self.tty:
            self._write("\n")
        elif summary:
            self._write(self.summary() + "\n")
        self.enabled = False


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def progress(items: Iterable[T], label: str, *, total: int | None = None, enabled: bool = True) -> Iterator[T]:
    """Yield ``items`` while drawing a :class:`ProgressBar` on stderr."""
    if total is None and isinstance(items, Sized):
        total = len(items)
    bar = ProgressBar(label, total, enabled=enabled)
    k = 0
    for item in items:
        yield item
        k += 1
        bar.update(k)
    bar.close()


def progress_callback(label: str, *, min_total: int = 0) -> Callable[[int, int], None]:
    """A ``progress(done, total)`` callback (e.g. for :func:`boundtrack.sim.loop.simulate`) drawing a
    :class:`ProgressBar`, silent when ``total < min_total``; the bar closes when ``done == total``."""
    bars: list[ProgressBar] = []

    def report(done: int, total: int) -> None:
        if not bars:
            bars.append(ProgressBar(label, total, enabled=total >= min_total))
        bars[0].update(done)
        if done >= total:
            bars.pop().close()

    return report


#: Discarded task files named one by one, then counted (an old store can hold hundreds).
MAX_NOTES = 10


class TaskBars:
    """The executor's progress callback (:class:`boundtrack.experiments.executor.TaskProgress`): one
    :class:`ProgressBar` per label, aggregated over all workers; a new label closes the previous bar. Each
    stored task file the executor discarded is one ``boundtrack: note:`` line on the bar's stream (the first
    :data:`MAX_NOTES`, then how many more)."""

    def __init__(self, *, enabled: bool = True, stream: TextIO | None = None) -> None:
        self.enabled = enabled
        self.stream = stream
        self._bar: ProgressBar | None = None
        self._label: str | None = None
        self._noted: set[str] = set()

    def __call__(self, p: Any) -> None:
        """Draw the progress ``p`` (label, done, total, resumed, discarded) of the executor."""
        if p.label != self._label or self._bar is None:
            self.close()
            self._label = p.label
            self._bar = ProgressBar(p.label, p.total, start=p.resumed, enabled=self.enabled, stream=self.stream)
        new = [d for d in getattr(p, "discarded", ()) if d not in self._noted]
        if new:
            self._noted.update(new)
            for d in new[:MAX_NOTES]:
                self._bar.note(f"boundtrack: note: {d}")
            if len(new) > MAX_NOTES:
                self._bar.note(f"boundtrack: note: and {len(new) - MAX_NOTES} more task files of {p.label} "
                               "discarded (computed again)")
        self._bar.update(p.done)
        if p.done == p.total:
            self.close()

    def close(self, *, summary: bool = True) -> None:
        """End the current bar, if any (see :meth:`ProgressBar.close`)."""
        if self._bar is not None:
            self._bar.close(summary=summary)
            self._bar = None
            self._label = None

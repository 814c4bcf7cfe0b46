"""Ctrl-C and SIGTERM stop a command promptly and cleanly (docs/claims.md, "Outputs").

SIGINT raises ``KeyboardInterrupt`` and SIGTERM raises :class:`Terminated` in the main thread, so every
``staged_dir`` on the way up removes its temporary folder and the previous output stays as it was; ``main`` turns
them into exit codes 130 and 143.

Python runs a signal handler between two bytecodes of the main thread, and that may be inside a finaliser (a
weakref callback, ``__del__``), where an exception is dropped (``sys.unraisablehook``) and the command would go
on. So once a signal has come, it is sent again to the main thread every :data:`RESEND_EVERY` seconds until the
command acknowledges that the exception reached it, and the dropped copies are not reported.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any

#: Seconds between two re-sends of a signal whose exception has not reached the command yet.
RESEND_EVERY = 0.5


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that staged outputs are cleaned up as for Ctrl-C (exit 143).

    A ``BaseException``, like ``KeyboardInterrupt``, so ``except Exception`` in library code does not swallow it.
    """


@contextlib.contextmanager
def stop_on_signals() -> Iterator[Callable[[], None]]:
    """Install the SIGINT and SIGTERM handlers for the duration of a command; yield ``done()``.

    Call ``done()`` when the command has returned or its exception has reached the top: from then on signals are
    not raised again. Only the main thread can install handlers; elsewhere (and for a signal the caller's
    environment ignores) nothing changes. The previous handlers are restored on exit.
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return
    done = threading.Event()
    first: list[int] = []
    resender: list[threading.Thread] = []
    exceptions: dict[int, type[BaseException]] = {signal.SIGINT: KeyboardInterrupt, signal.SIGTERM: Terminated}

    def resend() -> None:
        main_id = threading.main_thread().ident
        while not done.wait(RESEND_EVERY):
            if main_id is not None:
                signal.pthread_kill(main_id, first[0])

    def handler(signum: int, frame: FrameType | None) -> None:
        if done.is_set():
            return
        if not first:
            first.append(signum)
            if hasattr(signal, "pthread_kill"):
                resender.append(threading.Thread(target=resend, name="boundtrack-signal-resend", daemon=True))
                resender[0].start()
        raise exceptions[signum]()

    unraisable = sys.unraisablehook

    def quiet(info: Any) -> None:  # a copy dropped in a finaliser: it will be sent again, say nothing
        if not (first and isinstance(info.exc_value, tuple(exceptions.values()))):
            unraisable(info)

    previous: dict[int, object] = {}
    current = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}
    try:  # installed inside the try: a signal right after the first handler still restores both
        for sig, default in current.items():
            if signal.getsignal(sig) is default:  # leave alone a signal the caller ignores or handles itself
                previous[sig] = default  # first: a signal as soon as the handler is in still finds it here
                signal.signal(sig, handler)
        sys.unraisablehook = quiet
        yield done.set
    finally:
        done.set()
        if resender:  # a copy it is sending now lands while our handler (which ignores it) is still in
            resender[0].join()
        sys.unraisablehook = unraisable
        for signum, old in previous.items():
            signal.signal(signum, old)  # type: ignore[arg-type]

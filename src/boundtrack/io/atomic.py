"""Write files and folders so that a reader never sees half of one (temporary name, then rename)."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any


def _umask() -> int:
    old = os.umask(0)
    os.umask(old)
    return old


#: The one missing parent an output may have: ``results/`` in the current folder, home of every default output.
RESULTS = Path("results")


def check_output_parent(option: str, path: str | Path) -> Path:
    """``path``'s parent folder, which must exist (an output is never written into folders made up from a
    typo), be a folder and be writable; ValueError naming ``option`` otherwise. The one exception is
    :data:`RESULTS` (``results/``, relative to the current folder), created with the output: the default
    ``--out`` of every command lies in it."""
    p = Path(path)
    parent = p.parent
    if not parent.exists():
        if parent == RESULTS:
            return parent
        raise ValueError(f"{option}: cannot create {p}: {parent} does not exist (output folders are not made up "
                         "from a path: create it first)")
    if not parent.is_dir():
        raise ValueError(f"{option}: cannot create {p}: {parent} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{option}: cannot create {p}: permission denied in {parent}")
    return parent


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and an atomic rename."""
    with open_atomic(path, "w") as fh:
        fh.write(text)



def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary sibling and an atomic rename (:func:`open_atomic`); on any
    error (Ctrl-C included) the temporary file is removed and ``path`` is left as it was."""
    with open_atomic(path, "wb") as fh:
        fh.write(data)


@contextlib.contextmanager
def open_atomic(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """A file object (``mode`` "w": UTF-8 text, "wb": bytes) on a temporary sibling of ``path``, renamed to
    ``path`` when the block ends without error and removed otherwise: for files written in pieces."""
    if mode not in ("w", "wb"):
        raise ValueError(f"mode: expected 'w' or 'wb', got {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp: str | None = None
    try:
        with _signals_held():  # a signal right after mkstemp still finds the name to remove
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with (os.fdopen(fd, "wb") if mode == "wb" else os.fdopen(fd, "w", encoding="utf-8", newline="")) as fh:
            yield fh
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        raise


def write_json(path: str | Path, data: Any) -> None:
    """Write ``data`` as indented JSON (NaN/inf become null) atomically."""
    write_text(path, json.dumps(json_ready(data), indent=2, allow_nan=False) + "\n")


def json_ready(obj: Any) -> Any:
    """``obj`` as :func:`write_json` stores it: NaN/inf as None, numpy scalars as Python numbers, tuples as
    lists, keys as strings (so a digest of it equals the digest of what is read back)."""
    return _clean(obj)


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if obj == obj and obj not in (float("inf"), float("-inf")) else None
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalar
        return _clean(obj.item())
    return obj


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Defer SIGINT and SIGTERM while a few renames or a clean-up run, so that an interruption cannot leave them
    half done; a signal that came meanwhile is raised again when the block ends. Main thread only (the only one
    Python runs signal handlers in); elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def defer(signum: int, frame: object) -> None:
        pending.append(signum)

    held = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    held = {s: h for s, h in held.items() if h is not None}  # None: a handler not installed from Python
    for s in held:
        signal.signal(s, defer)
    try:
        yield
    finally:
        for s, h in held.items():
            signal.signal(s, h)
        for signum in dict.fromkeys(pending):
            signal.raise_signal(signum)


@contextlib.contextmanager
def staged_dir(final: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling folder; on success it replaces ``final`` whole, on error it is removed.

    So a run that fails or is interrupted half-way (an exception, ``KeyboardInterrupt``, or SIGTERM turned into an
    exception by the CLI) leaves no half-written folder and no temporary one, and a previous good ``final`` stays
    intact until the new one is complete. The swap (two renames) and the clean-up run with SIGINT and SIGTERM
    deferred, so a signal cannot cut them short; only a hard kill between the two renames can leave the previous
    folder under a ``.<name>.old-<pid>`` name.
    """
    final = Path(final)
    created = [p for p in (final.parent, *final.parent.parents) if not p.exists()]
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp: Path | None = None
    try:
        # Every step from the folder's creation to the swap is inside this try, and the steps between two
        # statements run with the signals held: no instant at which an interruption leaves the folder behind.
        with _signals_held():
            tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".partial", dir=final.parent))
            os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700
        yield tmp
        with _signals_held():
            _swap(tmp, final)
            tmp = None
    except BaseException:
        with _signals_held():
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            for p in created:  # innermost first: the folders made for the output, if still empty
                try:
                    p.rmdir()
                except OSError:
                    break
        raise


def _swap(tmp: Path, final: Path) -> None:
    """Replace ``final`` by ``tmp`` (two renames; the previous folder is put back if the second fails)."""
    old = None
    try:
        if final.exists():
            old = final.with_name(f".{final.name}.old-{os.getpid()}")
            os.replace(final, old)
        os.replace(tmp, final)
    except BaseException:
        if old is not None and not final.exists():
            os.replace(old, final)  # put the previous folder back
            old = None
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

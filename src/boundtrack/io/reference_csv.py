"""A user's reference path from CSV: columns ``t,x,y`` (s, m, m) and optionally ``theta`` (rad).

The file is parsed once per content: the samples are cached by (resolved path, modification time, size), so
the CLI, which builds the reference for its default start and again for the run, reads a 10^6-row file once.
Numbers are parsed by numpy's C reader; any file it refuses is read again cell by cell to name the row and
column of the first problem.
"""

from __future__ import annotations

import csv
import functools
import io
import math
from pathlib import Path

import numpy as np

from boundtrack.core.reference import Reference, from_samples

REQUIRED = ("t", "x", "y")

Samples = tuple[np.ndarray, np.ndarray, np.ndarray | None]  # t (M,), xy (M, 2), theta (M,) or None


def read_reference_csv(path: str | Path, sample_time: float) -> Reference:
    """Read ``path`` and resample it at ``sample_time`` s (:func:`boundtrack.core.reference.from_samples`).

    Raises ``ValueError`` with the file, row and column of the first problem: missing or unreadable file,
    binary content, empty file, missing columns, a non-numeric or non-finite cell, non-increasing time.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    st = path.stat()
    t, xy, theta = _samples(str(path.resolve()), st.st_mtime_ns, st.st_size)
    try:
        return from_samples(t, xy, sample_time, theta=theta)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


@functools.lru_cache(maxsize=2)
def _samples(resolved: str, mtime_ns: int, size: int) -> Samples:
    """The file's samples (read-only arrays), parsed once per (path, mtime, size); errors are not cached."""
    out = _parse(Path(resolved))
    for a in out:
        if a is not None:
            a.setflags(write=False)
    return out


def _parse(path: Path) -> Samples:
    raw = path.read_bytes()
    if b"\x00" in raw:
        raise ValueError(f"{path}: binary file, expected CSV text with columns t,x,y[,theta]")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text, expected CSV with columns t,x,y[,theta]") from None
    del raw
    # The header is the first line that is neither blank nor a comment.
    pos = 0
    while pos < len(text):
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end + 1
        line = text[pos:end]
        if line.strip() and not line.lstrip().startswith("#"):
            break
        pos = end
    else:
        raise ValueError(f"{path}: empty file, expected a header t,x,y[,theta] and rows")
    header = [h.strip().lower() for h in next(csv.reader([text[pos:end]]))]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; header is {','.join(header)}")
    cols = {c: header.index(c) for c in (*REQUIRED, "theta") if c in header}
    fast = _parse_numbers(text[end:], len(header))
    if fast is not None:
        data = {c: fast[:, i] for c, i in cols.items()}
        if len(data["t"]) >= 2 and all(np.isfinite(v).all() for v in data.values()) \
                and np.all(np.diff(data["t"]) > 0):
            return _result(data)
    return _result(_parse_cells(path, text, header, cols))


def _parse_numbers(body: str, width: int) -> np.ndarray | None:
    """Every row of ``body`` as floats, shape (M, width), by numpy's C reader; None if it refuses the text
    (then the cell-by-cell reader finds and names the problem)."""
    if not body.strip():
        return None  # no rows: the cell-by-cell reader says so
    try:
        arr = np.loadtxt(io.StringIO(body), delimiter=",", comments=None, dtype=np.float64, ndmin=2,
                         quotechar='"')
    except ValueError:
        return None
    if arr.shape[0] == 0 or arr.shape[1] != width:
        return None
    return arr


def _parse_cells(path: Path, text: str, header: list[str], cols: dict[str, int]) -> dict[str, np.ndarray]:
    """The reference reader of record: cell by cell with the csv module, naming the first bad row and column."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    reader = csv.reader(lines)
    next(reader)
    data: dict[str, list[float]] = {c: [] for c in cols}
    for lineno, row in enumerate(reader, start=2):
        if len(row) < len(header):
            raise ValueError(f"{path}: row {lineno}: expected {len(header)} fields, got {len(row)}")
        for c, i in cols.items():
            cell = row[i].strip()
            try:
                val = float(cell)
            except ValueError:
                raise ValueError(f"{path}: row {lineno}, column {c}: not a number: {cell!r}") from None
            if not math.isfinite(val):
                raise ValueError(f"{path}: row {lineno}, column {c}: must be finite, got {cell}")
            data[c].append(val)
    if len(data["t"]) < 2:
        raise ValueError(f"{path}: needs at least 2 data rows, got {len(data['t'])}")
    t = np.array(data["t"])
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{path}: column t must be strictly increasing: row {k + 3} has t = {t[k + 1]} "
                         f"after t = {t[k]}")
    return {c: np.array(v) for c, v in data.items()}


def _result(data: dict[str, np.ndarray]) -> Samples:
    t = np.ascontiguousarray(data["t"], dtype=np.float64)
    xy = np.column_stack((data["x"], data["y"])).astype(np.float64)
    theta = np.ascontiguousarray(data["theta"], dtype=np.float64) if "theta" in data else None
    return t, xy, theta

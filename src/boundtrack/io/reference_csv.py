"""A user's reference path from CSV: columns ``t,x,y`` (s, m, m) and optionally ``theta`` (rad).

The file is parsed once per content: the samples are cached by (resolved path, modification time, size), so
the CLI, which builds the reference for its default start and again for the run, reads a 10^6-row file once.
Numbers are parsed by numpy's C reader straight from the file (the text is never held whole); any file it
refuses is read again cell by cell to name the row and column of the first problem.
"""

from __future__ import annotations

import codecs
import csv
import functools
import math
import warnings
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
    _check_text(path)
    header_row, header = -1, []
    with open(path, encoding="utf-8-sig") as fh:  # universal newlines, as numpy's reader below
        for row, line in enumerate(fh):
            if line.strip() and not line.lstrip().startswith("#"):
                header_row, header = row, [h.strip().lower() for h in next(csv.reader([line]))]
                break
    if header_row < 0:
        raise ValueError(f"{path}: empty file, expected a header t,x,y[,theta] and rows")
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; header is {','.join(header)}")
    cols = {c: header.index(c) for c in (*REQUIRED, "theta") if c in header}
    fast = _parse_numbers(path, header_row + 1, len(header))
    if fast is not None:
        data = {c: fast[:, i] for c, i in cols.items()}
        if len(data["t"]) >= 2 and all(np.isfinite(v).all() for v in data.values()) \
                and np.all(np.diff(data["t"]) > 0):
            return _result(data)
        del fast, data
    return _result(_parse_cells(path, path.read_text(encoding="utf-8-sig"), header, cols))


def _check_text(path: Path) -> None:
    """Check that ``path`` is UTF-8 text without NUL bytes, reading it in 1 MB pieces (never whole)."""
    decoder = codecs.getincrementaldecoder("utf-8")()
    with open(path, "rb") as fh:
        while True:
            chunk = fh.read(1 << 20)
            if b"\x00" in chunk:
                raise ValueError(f"{path}: binary file, expected CSV text with columns t,x,y[,theta]")
            try:
                decoder.decode(chunk, final=not chunk)
            except UnicodeDecodeError:
                raise ValueError(f"{path}: not UTF-8 text, expected CSV with columns t,x,y[,theta]") from None
            if not chunk:
                return


def _parse_numbers(path: Path, skip: int, width: int) -> np.ndarray | None:
    """Every row after the first ``skip`` lines as floats, shape (M, width), by numpy's C reader straight from
    the file; None if it refuses the text (then the cell-by-cell reader finds and names the problem)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": the cell-by-cell reader says so
            arr = np.loadtxt(path, delimiter=",", comments=None, skiprows=skip, dtype=np.float64, ndmin=2,
                             quotechar='"', encoding="utf-8-sig")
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

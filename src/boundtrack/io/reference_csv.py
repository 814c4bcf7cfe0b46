"""Users' paths from CSV: a timed reference (``t,x,y[,theta]``: s, m, m, rad) or a geometric path (``x,y``: m).

A reference file is parsed once per content: its samples are cached by (resolved path, modification time,
size), so a 10^6-row file read for the default start and again for the run is parsed once. Numbers are parsed
by numpy's C reader straight from the file; a file it refuses is read again cell by cell (:func:`_read_columns`,
the reader of record) to name the row and column of the first problem.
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
PATH_COLUMNS = ("x", "y")


def _read_columns(path: Path, required: tuple[str, ...], optional: tuple[str, ...], expected: str
                  ) -> dict[str, np.ndarray]:
    """The numeric columns ``required`` (and those of ``optional`` present) of the CSV file ``path``.

    ``expected`` describes the columns for the messages. Raises ``ValueError`` with the file, row and column of
    the first problem: missing or unreadable file, binary content, empty file, missing columns, a short row,
    a non-numeric or non-finite cell, fewer than 2 data rows. Blank lines and ``#`` comments are skipped.
    """
    if path.is_dir():
        raise ValueError(f"{path} is a directory, expected a CSV file")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    raw = path.read_bytes()
    if b"\x00" in raw:
        raise ValueError(f"{path}: binary file, expected CSV text with columns {expected}")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text, expected CSV with columns {expected}") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"{path}: empty file, expected a header {expected} and rows")
    reader = csv.reader(lines)
    header = [h.strip().lower() for h in next(reader)]
    missing = [c for c in required if c not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; header is {','.join(header)}")
    cols = {c: header.index(c) for c in (*required, *optional) if c in header}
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
    rows = len(data[required[0]])
    if rows < 2:
        raise ValueError(f"{path}: needs at least 2 data rows, got {rows}")
    return {c: np.array(v) for c, v in data.items()}


def read_reference_csv(path: str | Path, sample_time: float) -> Reference:
    """Read ``path`` and resample it at ``sample_time`` s (:func:`boundtrack.core.reference.from_samples`).

    The reference keeps the file's absolute time (``t[0]`` of the result is the first row's t). Raises
    ``ValueError`` with the file, row and column of the first problem (see ``_read_columns``) or non-increasing
    time.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a directory, expected a CSV file")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    st = path.stat()
    t, xy, theta = _samples(str(path.resolve()), st.st_mtime_ns, st.st_size)
    try:
        return from_samples(t, xy, sample_time, theta=theta)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


Samples = tuple[np.ndarray, np.ndarray, "np.ndarray | None"]  # t (M,), xy (M, 2), theta (M,) or None


@functools.lru_cache(maxsize=2)
def _samples(resolved: str, mtime_ns: int, size: int) -> Samples:
    """The file's samples (read-only arrays), parsed once per (path, mtime, size); errors are not cached."""
    out = _parse(Path(resolved))
    for a in out:
        if a is not None:
            a.setflags(write=False)
    return out


def _parse(path: Path) -> Samples:
    """``(t, xy, theta or None)`` of a reference file: numpy's reader, else the cell-by-cell one; time checked."""
    data = _fast_columns(path) or _read_columns(path, REQUIRED, ("theta",), "t,x,y[,theta]")
    t = data["t"]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{path}: column t must be strictly increasing: row {k + 3} has t = {t[k + 1]} "
                         f"after t = {t[k]}")
    return _result(data)


def _result(data: dict[str, np.ndarray]) -> Samples:
    return (np.ascontiguousarray(data["t"], dtype=np.float64),
            np.column_stack((data["x"], data["y"])).astype(np.float64),
            np.ascontiguousarray(data["theta"], dtype=np.float64) if "theta" in data else None)


def _fast_columns(path: Path) -> dict[str, np.ndarray] | None:
    """The columns by numpy's C reader straight from the file, or None if anything is off (the cell-by-cell
    reader then finds and names the problem). Checks for text first, reading 1 MB at a time."""
    decoder = codecs.getincrementaldecoder("utf-8")()
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            if b"\x00" in chunk:
                return None
            try:
                decoder.decode(chunk)
            except UnicodeDecodeError:
                return None
    header_row, header = -1, []
    with open(path, encoding="utf-8-sig") as fh:
        for row, line in enumerate(fh):
            if line.strip() and not line.lstrip().startswith("#"):
                header_row, header = row, [h.strip().lower() for h in next(csv.reader([line]))]
                break
    if header_row < 0 or any(c not in header for c in REQUIRED):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": the cell-by-cell reader says so
            arr = np.loadtxt(path, delimiter=",", comments=None, skiprows=header_row + 1, dtype=np.float64,
                             ndmin=2, quotechar='"', encoding="utf-8-sig")
    except ValueError:
        return None
    if arr.shape[0] < 2 or arr.shape[1] != len(header) or not np.isfinite(arr).all():
        return None
    return {c: arr[:, header.index(c)] for c in (*REQUIRED, "theta") if c in header}


def read_path_csv(path: str | Path) -> np.ndarray:
    """The points ``(N, 2)`` (m) of a geometric path: a CSV with a header and columns ``x, y``, no time.

    Same checks as :func:`read_reference_csv`; a ``t`` column is refused (a timed path is a reference: read it
    with :func:`read_reference_csv`, ``--reference`` on the command line).
    """
    path = Path(path)
    data = _read_columns(path, PATH_COLUMNS, ("t",), "x,y")
    if "t" in data:
        raise ValueError(f"{path}: has a column t; a path has columns x,y and no time (a timed path is a reference: "
                         "use --reference)")
    return np.column_stack((data["x"], data["y"]))

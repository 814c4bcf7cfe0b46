"""Users' paths from CSV: a timed reference (``t,x,y[,theta]``: s, m, m, rad) or a geometric path (``x,y``: m)."""

from __future__ import annotations

import csv
import math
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
    data = _read_columns(path, REQUIRED, ("theta",), "t,x,y[,theta]")
    t = data["t"]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{path}: column t must be strictly increasing: row {k + 3} has t = {t[k + 1]} "
                         f"after t = {t[k]}")
    xy = np.column_stack((data["x"], data["y"]))
    try:
        return from_samples(t, xy, sample_time, theta=data.get("theta"))
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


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

"""CSV tables whose floats round-trip exactly (``repr`` of a Python float is the shortest exact form)."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from boundtrack.io.atomic import write_text


def format_value(v: object) -> str:
    """Text for one cell: floats by ``repr`` (exact round trip), NaN as ``nan``, bools as true/false."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return "" if v is None else str(v)


def write_columns(path: str | Path, columns: Mapping[str, Sequence[object] | np.ndarray]) -> None:
    """Write a column-major table (every column the same length) as CSV, atomically."""
    names = list(columns)
    cols = [columns[n].tolist() if isinstance(columns[n], np.ndarray) else list(columns[n]) for n in names]
    lengths = {len(c) for c in cols}
    if len(lengths) > 1:
        raise ValueError(f"columns have different lengths: {dict(zip(names, map(len, cols), strict=True))}")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for row in zip(*cols, strict=True):
        w.writerow([format_value(v) for v in row])
    write_text(path, buf.getvalue())


def write_rows(path: str | Path, rows: Sequence[Mapping[str, object]]) -> None:
    """Write a list of dicts (same keys, in the first row's order) as CSV, atomically."""
    if not rows:
        raise ValueError("write_rows: no rows")
    names = list(rows[0])
    write_columns(path, {n: [r.get(n) for r in rows] for n in names})


def read_columns(path: str | Path, *, option: str = "file") -> dict[str, list[str]]:
    """Read a CSV table written by :func:`write_columns` back as ``{column: [cell text, ...]}``.

    Cells stay text: ``float(cell)`` gives back every float bit for bit (they were written by ``repr``).
    Raises ``ValueError`` naming ``option`` and the path on a missing, non-UTF-8, empty or ragged file.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{option}: {path}: no such file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{option}: {path}: not UTF-8 text, expected a CSV table") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or not rows[0]:
        raise ValueError(f"{option}: {path}: empty file, expected a CSV header and rows")
    names = rows[0]
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(names):
            raise ValueError(f"{option}: {path}: row {lineno}: expected {len(names)} fields, got {len(row)}")
    return {n: [r[i] for r in rows[1:]] for i, n in enumerate(names)}

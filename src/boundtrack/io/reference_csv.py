"""A user's reference path from CSV: columns ``t,x,y`` (s, m, m) and optionally ``theta`` (rad)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from boundtrack.core.reference import Reference, from_samples

REQUIRED = ("t", "x", "y")


def read_reference_csv(path: str | Path, sample_time: float) -> Reference:
    """Read ``path`` and resample it at ``sample_time`` s (:func:`boundtrack.core.reference.from_samples`).

    Raises ``ValueError`` with the file, row and column of the first problem: missing or unreadable file,
    binary content, empty file, missing columns, a non-numeric or non-finite cell, non-increasing time.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a directory, expected a CSV file")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    raw = path.read_bytes()
    if b"\x00" in raw:
        raise ValueError(f"{path}: binary file, expected CSV text with columns t,x,y[,theta]")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text, expected CSV with columns t,x,y[,theta]") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"{path}: empty file, expected a header t,x,y[,theta] and rows")
    reader = csv.reader(lines)
    header = [h.strip().lower() for h in next(reader)]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; header is {','.join(header)}")
    cols = {c: header.index(c) for c in (*REQUIRED, "theta") if c in header}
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
    xy = np.column_stack((data["x"], data["y"]))
    theta = np.array(data["theta"]) if "theta" in data else None
    try:
        return from_samples(t, xy, sample_time, theta=theta)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None

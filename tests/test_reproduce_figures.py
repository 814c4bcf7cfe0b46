"""``reproduce`` draws its figures in worker processes (issue 8 item 5): the files are the same as when they
are drawn in the calling process."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from boundtrack.experiments.reproduce import reproduce
from boundtrack.sim.loop import COLUMNS

TIMING = "solve_time_us"  # wall time of each solve: the one thing that differs between two runs


def _files(root: Path) -> dict[str, Path]:
    return {str(p.relative_to(root)): p for p in sorted(root.rglob("*")) if p.is_file()}


def _table(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return [{k: v for k, v in row.items() if k != TIMING} for row in csv.DictReader(fh)]


@pytest.mark.slow
def test_figures_drawn_by_workers_equal_figures_drawn_here(tmp_path: Path) -> None:
    _, claims1 = reproduce(tmp_path / "one", plants=("arc",), workers=1)
    _, claims2 = reproduce(tmp_path / "two", plants=("arc",), workers=2)
    one, two = _files(tmp_path / "one"), _files(tmp_path / "two")
    assert sorted(one) == sorted(two)
    pngs = [k for k in one if k.endswith(".png")]
    assert len(pngs) == 6 * 4 + 4  # four figures per run, Figs. 12, 13, 14 and 9 vs 11
    for name in pngs:
        assert one[name].read_bytes() == two[name].read_bytes(), name
    for name in (k for k in one if k.endswith("timeseries.csv")):
        assert tuple(_table(one[name])[0]) == tuple(c for c in COLUMNS if c != TIMING)
        assert _table(one[name]) == _table(two[name]), name
    for name in (k for k in one if k.endswith("summary.json")):
        s1, s2 = (json.loads(p.read_text()) for p in (one[name], two[name]))
        assert {k: v for k, v in s1.items() if TIMING not in k} == {k: v for k, v in s2.items() if TIMING not in k}
    assert one["report.md"].read_text() == two["report.md"].read_text()
    assert [c.__dict__ for c in claims1] == [c.__dict__ for c in claims2]

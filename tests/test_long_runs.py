"""Long runs: progress reported by the loop through a callback (it never prints), shown by
the CLI above 10^4 samples, and the time series as CSV or Parquet with the same values."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from boundtrack.cli.main import LONG_RUN, main
from boundtrack.sim.loop import COLUMNS, simulate
from boundtrack.spec import load_spec


def test_simulate_reports_progress_every_percent_and_prints_nothing(capsys) -> None:
    scn = load_spec("paper-4.4-nlp")
    ref = scn.build_reference()
    calls: list[tuple[int, int]] = []
    with_cb = simulate(scn.build_controller(), scn.build_plant(), ref, scn.resolved_start(ref),
                       progress=lambda done, total: calls.append((done, total)))
    plain = simulate(scn.build_controller(), scn.build_plant(), ref, scn.resolved_start(ref))
    n = len(ref)
    assert capsys.readouterr() == ("", "")
    every = n // 100
    assert calls == [(k, n) for k in range(every, n + 1, every)] + ([(n, n)] if n % every else [])
    for c in COLUMNS:
        if c != "solve_time_us":
            np.testing.assert_array_equal(with_cb[c], plain[c])


def _reference(path: Path, rows: int) -> Path:
    t = 0.1 * np.arange(rows)
    with open(path, "w") as fh:
        fh.write("t,x,y\n" + "".join(f"{a!r},{0.2 * a!r},{float(np.sin(0.01 * a))!r}\n" for a in t.tolist()))
    return path


def test_cli_long_run_shows_progress_and_writes_parquet_equal_to_csv(tmp_path: Path, capsys) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    ref = _reference(tmp_path / "long.csv", LONG_RUN + 500)
    rc = main(["run", "--reference", str(ref), "--out", str(tmp_path / "csv"), "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 0, err
    # stderr is not a terminal here: no bar while it runs, one summary line at the end
    assert err.startswith(f"run long: {LONG_RUN + 500}/{LONG_RUN + 500} done in ") and err.count("\n") == 1, err
    rc = main(["run", "--reference", str(ref), "--out", str(tmp_path / "pq"), "--no-figures", "--format", "parquet"])
    assert rc == 0
    assert sorted(p.name for p in (tmp_path / "pq" / "long").iterdir()) == ["summary.json", "timeseries.parquet"]
    table = pq.read_table(tmp_path / "pq" / "long" / "timeseries.parquet")
    with open(tmp_path / "csv" / "long" / "timeseries.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert table.column_names == list(COLUMNS) and table.num_rows == len(rows) == LONG_RUN + 500
    for c in COLUMNS:
        col = table.column(c).to_pylist()
        if c == "status":
            assert col == [r[c] for r in rows]
        elif c != "solve_time_us":  # wall time, different in each run
            assert col == [float(r[c]) for r in rows], c


def test_cli_short_run_shows_no_progress(tmp_path: Path, capsys) -> None:
    rc = main(["run", "paper-4.4-nlp", "--out", str(tmp_path), "--no-figures"])
    assert rc == 0
    assert "[" not in capsys.readouterr().err


def test_parquet_without_pyarrow_fails_before_any_work(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setitem(__import__("sys").modules, "pyarrow", None)
    monkeypatch.setitem(__import__("sys").modules, "pyarrow.parquet", None)
    rc = main(["run", "paper-4.4-nlp", "--out", str(tmp_path / "o"), "--format", "parquet"])
    err = capsys.readouterr().err
    assert rc == 3 and "pip install 'boundtrack[parquet]'" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()

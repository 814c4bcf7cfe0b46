"""Long runs' memory layout: the loop's coded statuses, the reference's point view and the
time-series writers, each checked against an independent computation (the controller and plant stepped by
hand, the reference's own arrays, the standard library's csv reader with ``float()``, pyarrow's reader)."""

from __future__ import annotations

import csv
import pickle
from collections import Counter
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from boundtrack.core.reference import from_velocities
from boundtrack.experiments.run import execute, timeseries_columns, write_run_files
from boundtrack.io import tables
from boundtrack.io.tables import Coded, write_columns, write_table
from boundtrack.sim.loop import COLUMNS, RunColumns, RunResult, simulate
from boundtrack.sim.metrics import summarize
from boundtrack.spec import load_spec

# The whole float64 line: subnormals (5e-324), -0.0, 1.7976931348623157e308, NaN, infinities.
FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
EDGES = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348623157e308,
         -1.7976931348623157e308, 1e-300, 1e300, 0.1, 1 / 3, 2.0**53 + 2, float("nan"), float("inf"), float("-inf")]


def _bits(a: np.ndarray) -> np.ndarray:
    """float64 bit patterns, every NaN one pattern (text keeps no NaN payload)."""
    a = np.asarray(a, dtype=np.float64)
    return np.where(np.isnan(a), np.float64("nan"), a).view(np.int64)


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def _write_and_check(path: Path, before: np.ndarray, after: np.ndarray, codes: np.ndarray, chunk: int) -> None:
    """Write the layout of timeseries.csv (floats, a coded text column, floats) and read it back independently."""
    names = ["interior", 'odd, "quoted"', "w_bound"]
    with mock.patch.object(tables, "CHUNK_ROWS", chunk):  # several blocks of rows
        write_columns(path, {"a": before, "b": -before, "status": Coded(codes, names), "c": after})
    header, rows = _read_csv(path)
    assert header == ["a", "b", "status", "c"] and len(rows) == before.size
    for j, expected in ((0, before), (1, -before), (3, after)):
        np.testing.assert_array_equal(_bits(np.array([float(r[j]) for r in rows])), _bits(expected))
    assert [r[2] for r in rows] == [names[k] for k in codes.tolist()]


@given(data=st.data(), n=st.integers(0, 60), chunk=st.integers(1, 7))
def test_csv_with_a_coded_column_round_trips_every_float_bit_for_bit(tmp_path_factory, data, n, chunk) -> None:
    before = np.array(data.draw(st.lists(FLOATS, min_size=n, max_size=n)), dtype=np.float64)
    after = np.array(data.draw(st.lists(FLOATS, min_size=n, max_size=n)), dtype=np.float64)
    codes = np.array(data.draw(st.lists(st.integers(0, 2), min_size=n, max_size=n)), dtype=np.uint8)
    _write_and_check(tmp_path_factory.mktemp("csv") / "t.csv", before, after, codes, chunk)


def test_csv_round_trips_the_edges_of_the_float64_line(tmp_path: Path) -> None:
    edges = np.array(EDGES)
    _write_and_check(tmp_path / "t.csv", edges, edges[::-1].copy(), np.arange(edges.size) % 3, 5)


def test_coded_column_rejects_codes_without_a_name(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"codes: must lie in 0\.\.1"):
        Coded(np.array([0, 2]), ["a", "b"])
    with pytest.raises(ValueError, match="codes: expected a 1-D integer array"):
        Coded(np.array([0.5]), ["a"])


def _by_hand(scenario: str) -> tuple[list[str], np.ndarray]:
    """The statuses and poses of a scenario's run, stepping its controller and plant directly (no log)."""
    spec = load_spec(scenario)
    ref = spec.build_reference()
    ctrl, plant = spec.build_controller(), spec.build_plant()
    dist, act = spec.disturbance.build(spec.rng()), spec.plant.actuator()
    ctrl.reset()
    state = plant.initial(spec.resolved_start(ref))
    statuses, poses = [], []
    for n in range(len(ref)):
        pose = (state[0], state[1], state[2])
        cmd = ctrl.step(pose, ref, n)
        va, wa = cmd.v, cmd.w
        if dist is not None:
            va, wa = dist.apply(n, va, wa, ref)
        if act is not None:
            va, wa = act.apply(va, wa)
        statuses.append(cmd.status)
        poses.append(pose)
        state = plant.step(state, va, wa)
    return statuses, np.array(poses)


@pytest.mark.parametrize("scenario", ["paper-4.1-square", "paper-4.4-fixed"])
def test_coded_statuses_decode_to_the_names_the_controller_returned(scenario: str) -> None:
    statuses, poses = _by_hand(scenario)
    run, summary = execute(load_spec(scenario))
    assert isinstance(run.columns, RunColumns) and list(run.columns) == list(COLUMNS)
    st_col = run["status"]
    assert st_col.tolist() == statuses
    assert st_col.dtype == np.array(statuses, dtype=str).dtype  # '<U…' of the longest name, as before
    codes, names = run.status_table()
    assert codes.dtype == np.uint8 and [names[k] for k in codes.tolist()] == statuses
    assert summary["status_counts"] == dict(Counter(statuses))
    np.testing.assert_array_equal(np.column_stack((run["x"], run["y"], run["theta"])), poses)
    if scenario == "paper-4.1-square":
        assert len(names) == 4  # interior, v_bound, w_bound, infeasible_w: the codes are exercised


def test_a_run_built_from_plain_string_columns_has_the_same_status_table() -> None:
    run = simulate(*_controller_plant("paper-4.1-square"))
    plain = RunResult(name="p", sample_time=run.sample_time, columns={c: run[c] for c in COLUMNS},
                      reference=run.reference, limits=run.limits)
    codes, names = plain.status_table()
    assert [names[k] for k in codes.tolist()] == run["status"].tolist()
    a, b = summarize(run), summarize(plain)
    assert a["status_counts"] == b["status_counts"]


def _controller_plant(scenario: str):
    spec = load_spec(scenario)
    ref = spec.build_reference()
    return spec.build_controller(), spec.build_plant(), ref, spec.resolved_start(ref)


def test_reference_columns_are_the_references_own_samples_and_past_the_end_held() -> None:
    ctrl, plant, ref, start = _controller_plant("paper-4.4-nlp")
    run = simulate(ctrl, plant, ref, start, steps=len(ref) + 7)
    k = np.minimum(np.arange(len(ref) + 7), len(ref) - 1)
    np.testing.assert_array_equal(run["x_ref"], ref.xy[k, 0])
    np.testing.assert_array_equal(run["y_ref"], ref.xy[k, 1])
    np.testing.assert_array_equal(run["theta_ref"], ref.theta[k])
    np.testing.assert_array_equal(run["error"], np.hypot(ref.xy[k, 0] - run["x"], ref.xy[k, 1] - run["y"]))
    with pytest.raises(ValueError, match="past the last sample"):  # end policy 'error': refused before any work
        simulate(ctrl, plant, ref.with_end("error"), start, steps=len(ref) + 1,
                 progress=lambda done, total: pytest.fail("the loop ran"))


@given(v=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=12), w=st.floats(-1.0, 1.0),
       x0=st.floats(-1e3, 1e3), y0=st.floats(-1e3, 1e3))
def test_reference_points_and_windows_are_its_xy_samples(v, w, x0, y0) -> None:
    ref = from_velocities((x0, y0), v, [w] * len(v), 0.1)
    xy, last = ref.xy, len(ref) - 1

    def expected(k: int) -> tuple[float, float]:  # past the end the law's look-ahead continues the last step
        if k <= last:
            return float(xy[k, 0]), float(xy[k, 1])
        j = k - last
        return (float(xy[last, 0] + j * (xy[last, 0] - xy[last - 1, 0])),
                float(xy[last, 1] + j * (xy[last, 1] - xy[last - 1, 1])))

    copy = pickle.loads(pickle.dumps(ref))  # worker processes get it pickled
    for r in (ref, copy):
        for n in range(last + 1):
            assert r.point(np.int64(n)) == r.point(n) == expected(n)
            assert r.window(n) == (expected(n), expected(n + 1), expected(n + 2))
            assert all(type(c) is float for p in r.window(n) for c in p)
        assert r.point(last + 5) == expected(last) and r.window(last + 1) == (expected(last),) * 3
        with pytest.raises(ValueError, match="sample index must be >= 0"):
            r.point(-1)


def test_long_run_writes_the_same_bytes_as_the_string_path_and_parquet_the_same_values(tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    spec = load_spec("figure-eight")
    ref = from_velocities((0.0, 0.0), np.full(20_000 - 1, 0.25), 0.05 * np.sin(0.002 * np.arange(20_000 - 1)),
                          spec.sample_time)
    run, summary = execute(spec, reference=ref)
    assert len(run) == 20_000
    # The old write path: every column as the run exposes it (statuses decoded to strings).
    old = write_table(tmp_path / "old", {c: run[c] for c in COLUMNS}, "csv")
    for fmt in ("csv", "parquet"):
        (tmp_path / fmt).mkdir()
        write_run_files(tmp_path / fmt, run, summary, figures=False, fmt=fmt)
    new = tmp_path / "csv" / "timeseries.csv"
    assert new.read_bytes() == old.read_bytes()
    header, rows = _read_csv(new)
    table = pq.read_table(tmp_path / "parquet" / "timeseries.parquet")
    assert header == table.column_names == list(COLUMNS) and len(rows) == table.num_rows == 20_000
    for j, c in enumerate(COLUMNS):
        if c == "status":
            assert [r[j] for r in rows] == table.column(c).to_pylist() == run[c].tolist()
        else:
            np.testing.assert_array_equal(_bits(np.array([float(r[j]) for r in rows])), _bits(run[c]))
            np.testing.assert_array_equal(_bits(table.column(c).to_numpy()), _bits(run[c]))
    coded = timeseries_columns(run)["status"]  # what the writers got: codes, not one string per row
    assert isinstance(coded, Coded) and coded.codes is run.status_table()[0]

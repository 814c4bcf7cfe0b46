"""Tables written by boundtrack read back exactly: CSV through the standard library's csv reader and
``float()`` (an independent parser), Parquet through pyarrow."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from boundtrack.io import tables
from boundtrack.io.tables import write_columns, write_parquet, write_rows, write_table


def _read(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def _bits(a: np.ndarray) -> np.ndarray:
    """float64 bit patterns, every NaN mapped to one pattern (NaN payloads are not kept by text)."""
    a = np.asarray(a, dtype=np.float64)
    return np.where(np.isnan(a), np.float64("nan"), a).view(np.int64)


def _digits(text: str) -> str:
    """Significant digits of a float's text: no sign, exponent, point, or leading and trailing zeros."""
    mant = text.lstrip("-").lower().split("e")[0]
    return mant.replace(".", "").strip("0") or "0"


# st.floats() draws from the whole float64 line: subnormals (5e-324), -0.0, 1.7976931348623157e308, NaN, inf.
FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


@given(data=st.data(), n=st.integers(0, 40), k=st.integers(1, 4), chunk=st.integers(1, 9))
def test_csv_round_trips_every_float64_bit_for_bit(tmp_path_factory, data, n, k, chunk) -> None:
    cols = {f"f{j}": np.array(data.draw(st.lists(FLOATS, min_size=n, max_size=n)), dtype=np.float64)
            for j in range(k)}
    cols["status"] = np.array(data.draw(st.lists(st.sampled_from(["interior", "v_bound", 'odd, "quoted"']),
                                                 min_size=n, max_size=n)), dtype=str)
    cols["count"] = np.array(data.draw(st.lists(st.integers(-2**63, 2**63 - 1), min_size=n, max_size=n)),
                             dtype=np.int64)
    cols["last"] = np.array(data.draw(st.lists(FLOATS, min_size=n, max_size=n)), dtype=np.float64)
    path = tmp_path_factory.mktemp("csv") / "t.csv"
    with mock.patch.object(tables, "CHUNK_ROWS", chunk):  # rows formatted in several blocks
        write_columns(path, cols)
    header, rows = _read(path)
    assert header == list(cols) and len(rows) == n
    for j, name in enumerate(header):
        cells = [r[j] for r in rows]
        if name == "status":
            assert cells == cols[name].tolist()
        elif name == "count":
            assert [int(c) for c in cells] == cols[name].tolist()
        else:
            np.testing.assert_array_equal(_bits(np.array([float(c) for c in cells])), _bits(cols[name]))
            # shortest round trip: the significant digits of Python's repr (shortest by its definition);
            # only the notation may differ (6.103515625e-05 is written 0.00006103515625)
            assert [_digits(c) for c in cells] == [_digits(repr(float(c))) for c in cells]


@pytest.mark.parametrize("value, text", [
    (0.1, "0.1"), (-0.0, "-0.0"), (5e-324, "5e-324"), (1.7976931348623157e308, "1.7976931348623157e+308"),
    (2.0**-1022, "2.2250738585072014e-308"), (1e16, "1e+16"), (123456789.0, "123456789.0"),
    (math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf"),
])
def test_float_cells_are_shortest_round_trip_text(tmp_path: Path, value: float, text: str) -> None:
    # Expected texts: the shortest decimal that rounds to the double (IEEE 754; Python's repr gives the same
    # digits). The float is written alone, in a block with others and as a list cell.
    write_columns(tmp_path / "a.csv", {"v": np.array([value]), "w": np.array([1.5])})
    write_rows(tmp_path / "b.csv", [{"v": value, "name": None}])
    assert (tmp_path / "a.csv").read_text() == f"v,w\n{text},1.5\n"
    assert (tmp_path / "b.csv").read_text() == f"v,name\n{text},\n"


def test_rows_of_mixed_python_values_keep_their_type(tmp_path: Path) -> None:
    rows = [{"seed": 3, "slam": True, "time": 1.25, "name": "a,b", "note": None},
            {"seed": 4, "slam": False, "time": None, "name": 'say "hi"\nbye', "note": 2}]
    write_rows(tmp_path / "r.csv", rows)
    header, got = _read(tmp_path / "r.csv")
    assert header == ["seed", "slam", "time", "name", "note"]
    assert got == [["3", "true", "1.25", "a,b", ""], ["4", "false", "", 'say "hi"\nbye', "2"]]


def test_long_table_is_whole(tmp_path: Path) -> None:
    # 3 chunks of rows and a partial one: every row, in order.
    n = 2 * tables.CHUNK_ROWS + 123
    t = 0.1 * np.arange(n)
    write_columns(tmp_path / "l.csv", {"t": t, "sq": t * t, "k": np.arange(n), "ok": np.arange(n) % 3 == 0})
    data = np.loadtxt(tmp_path / "l.csv", delimiter=",", skiprows=1, converters={3: lambda s: s == "true"})
    assert data.shape == (n, 4)
    np.testing.assert_array_equal(data[:, 0], t)
    np.testing.assert_array_equal(data[:, 1], t * t)
    np.testing.assert_array_equal(data[:, 2], np.arange(n))
    np.testing.assert_array_equal(data[:, 3], np.arange(n) % 3 == 0)


def test_failed_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    class Boom:
        def __str__(self) -> str:
            raise RuntimeError("cannot format")

    path = tmp_path / "t.csv"
    path.write_text("previous\n")
    cells = [1] * (tables.CHUNK_ROWS + 5) + [Boom()]  # fails in the second block of rows
    with pytest.raises(RuntimeError, match="cannot format"):
        write_columns(path, {"x": np.arange(len(cells), dtype=float), "o": cells})
    assert path.read_text() == "previous\n"
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]


def test_bad_tables_are_one_line_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="different lengths"):
        write_columns(tmp_path / "x.csv", {"a": [1.0, 2.0], "b": [1.0]})
    with pytest.raises(ValueError, match="column 'a'.*1-D"):
        write_columns(tmp_path / "x.csv", {"a": np.zeros((2, 2))})
    with pytest.raises(ValueError, match="format: expected one of csv, parquet"):
        write_table(tmp_path / "x", {"a": [1.0]}, "xlsx")
    assert not (tmp_path / "x.csv").exists()


@given(data=st.data(), n=st.integers(0, 30), group=st.integers(1, 8))
def test_parquet_round_trips_every_column_exactly(tmp_path_factory, data, n, group) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    cols = {"x": np.array(data.draw(st.lists(FLOATS, min_size=n, max_size=n)), dtype=np.float64),
            "status": np.array(data.draw(st.lists(st.sampled_from(["interior", "w_bound"]), min_size=n,
                                                  max_size=n)), dtype=str),
            "k": np.arange(n), "flag": np.arange(n) % 2 == 0}
    cols["note"] = [None if k % 3 else f"n{k}" for k in range(n)]  # an object column: one type for all groups
    with mock.patch.object(tables, "PARQUET_ROWS", group):  # several row groups
        path = write_table(tmp_path_factory.mktemp("pq") / "t", cols, "parquet")
    assert path.suffix == ".parquet"
    back = pq.read_table(path)
    assert back.column_names == list(cols)
    np.testing.assert_array_equal(_bits(back.column("x").to_numpy()), _bits(cols["x"]))
    assert back.column("status").to_pylist() == cols["status"].tolist()
    assert back.column("k").to_pylist() == list(range(n))
    assert back.column("flag").to_pylist() == (np.arange(n) % 2 == 0).tolist()
    assert back.column("note").to_pylist() == cols["note"]
    assert pq.ParquetFile(path).metadata.num_row_groups == max(1, -(-n // group))


def test_parquet_without_pyarrow_says_how_to_install(tmp_path: Path) -> None:
    with mock.patch.dict("sys.modules", {"pyarrow": None, "pyarrow.parquet": None}):
        with pytest.raises(ImportError, match=r"pip install 'boundtrack\[parquet\]'"):
            write_parquet(tmp_path / "t.parquet", {"a": [1.0]})
    assert not (tmp_path / "t.parquet").exists()


def test_csv_text_is_read_by_numpy_too() -> None:
    # The same text through numpy's own parser (a third reader): identical floats.
    buf = io.BytesIO()
    for chunk in tables._csv_chunks(["a", "b"], [np.array([0.1, -0.0, 5e-324]), np.array([1e300, 2.5, 3.0])], 3):
        buf.write(chunk)
    got = np.loadtxt(io.StringIO(buf.getvalue().decode()), delimiter=",", skiprows=1)
    np.testing.assert_array_equal(_bits(got), _bits(np.array([[0.1, 1e300], [-0.0, 2.5], [5e-324, 3.0]])))

"""The reference CSV reader: numpy's fast reader and the cell-by-cell reader agree, and a file is parsed
once per content (the CLI used to parse the user's CSV twice)."""

from __future__ import annotations

import os
from pathlib import Path
from unittest import mock

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from boundtrack.cli.main import main
from boundtrack.io import reference_csv
from boundtrack.io.reference_csv import read_reference_csv

FINITE = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)


@given(data=st.data(), n=st.integers(2, 30), theta=st.booleans(), extra=st.booleans(), crlf=st.booleans(),
       blank=st.booleans(), quoted=st.booleans())
def test_fast_and_cell_by_cell_readers_agree_with_what_was_written(tmp_path_factory, data, n, theta, extra,
                                                                    crlf, blank, quoted) -> None:
    t = np.cumsum(data.draw(st.lists(st.floats(1e-3, 10.0), min_size=n, max_size=n)))
    x = data.draw(st.lists(FINITE, min_size=n, max_size=n))
    y = data.draw(st.lists(FINITE, min_size=n, max_size=n))
    th = data.draw(st.lists(FINITE, min_size=n, max_size=n))
    q = '"' if quoted else ""
    header = ["x", "t", "y"] + (["theta"] if theta else []) + (["speed"] if extra else [])
    lines = ["# a comment before the header", "", ",".join(header)]
    for k in range(n):
        cells = [repr(x[k]), f"{q}{float(t[k])!r}{q}", repr(y[k])] + ([repr(th[k])] if theta else []) \
            + (["1.5"] if extra else [])
        lines.append(" , ".join(cells) if k % 2 and not quoted else ",".join(cells))
        if blank and k == n // 2:
            lines.append("   ")
    path = tmp_path_factory.mktemp("ref") / "r.csv"
    path.write_bytes(("\r\n" if crlf else "\n").join(lines).encode() + b"\n")
    slow = reference_csv._result(reference_csv._read_columns(path, ("t", "x", "y"), ("theta",), "t,x,y[,theta]"))
    fast = reference_csv._parse(path)  # numpy's reader where it takes the file, else the cell-by-cell one
    for a, b, want in zip(fast, slow, (t, np.column_stack((x, y)), np.array(th) if theta else None), strict=True):
        if want is None:
            assert a is None and b is None
        else:
            np.testing.assert_array_equal(a, want)
            np.testing.assert_array_equal(b, want)


def test_a_file_is_parsed_once_until_it_changes(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    path.write_text("t,x,y\n0,0,0\n1,0.1,0\n2,0.2,0\n")
    with mock.patch.object(reference_csv, "_parse", wraps=reference_csv._parse) as spy:
        a = read_reference_csv(path, 0.1)
        b = read_reference_csv(path, 0.5)
        assert spy.call_count == 1
        np.testing.assert_array_equal(a.xy[::5], b.xy)  # the same samples resampled at 0.1 s and 0.5 s
        path.write_text("t,x,y\n0,0,0\n1,0.2,0\n2,0.4,0\n")  # new content (and size)
        st = path.stat()
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
        c = read_reference_csv(path, 0.5)
        assert spy.call_count == 2
    np.testing.assert_allclose(c.xy[:, 0], [0.0, 0.1, 0.2, 0.3, 0.4], atol=1e-15)
    c.xy[0, 0] = 99.0  # a caller changing its reference does not change what the next read returns
    assert read_reference_csv(path, 0.5).xy[0, 0] == 0.0


def test_cli_run_parses_the_users_csv_once(tmp_path: Path, capsys) -> None:
    path = tmp_path / "path.csv"
    path.write_text("t,x,y\n" + "".join(f"{0.5 * k},{0.1 * k},0\n" for k in range(20)))
    with mock.patch.object(reference_csv, "_parse", wraps=reference_csv._parse) as spy:
        rc = main(["run", "--reference", str(path), "--out", str(tmp_path / "o"), "--no-figures"])
    assert rc == 0, capsys.readouterr().err
    assert spy.call_count == 1

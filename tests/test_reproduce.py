"""``boundtrack reproduce`` end to end: the claims table beside our numbers, the counts, and the exit code."""

from __future__ import annotations

import json
from pathlib import Path

from boundtrack.cli.main import main
from boundtrack.experiments import claims as cl
from boundtrack.spec import PAPER_SCENARIOS


def test_reproduce_writes_report_and_every_claim_holds(tmp_path: Path, capsys) -> None:
    out = tmp_path / "r"
    rc = main(["reproduce", "--out", str(out)])
    stdout, err = capsys.readouterr()
    assert rc == 0, err
    claims = json.loads((out / "claims.json").read_text())
    assert [c["key"] for c in claims] == [c.key for c in cl.CLAIMS]
    assert [c["key"] for c in claims if not c["holds"]] == []
    assert {c["key"] for c in claims if c["origin"] == "fitted"} == {"table1-c1", "table1-c2", "table1-ratio"}
    assert {c["key"] for c in claims if c["independent"]} == {c.key for c in cl.CLAIMS if c.origin == "paper"}
    report = (out / "report.md").read_text()
    n, k = len(cl.CLAIMS), sum(c.origin == "paper" for c in cl.CLAIMS)
    counts = f"{k} of {n} claims take their expected value from the paper, {k} of them reproduced."
    assert counts in report and counts in stdout
    assert f"From the paper (independent): {k}/{k} reproduced" in report
    for fig in ("fig12_paths.png", "fig13_commands.png", "fig14_gains.png", "fig9_11_T0_effect.png"):
        assert (out / fig).stat().st_size > 10_000
        assert fig in report
    for name in PAPER_SCENARIOS:
        for suffix in ("", "-pioneer"):
            assert (out / f"{name}{suffix}" / "timeseries.csv").is_file()
    assert "reproduce" in err  # the progress bar went to stderr, the verdicts to stdout
    assert not [p for p in tmp_path.iterdir() if p.name != "r"]  # no staging folder left


def test_a_failing_claim_is_reported_and_exits_1_and_a_rerun_replaces_the_folder(tmp_path: Path, capsys,
                                                                                 monkeypatch) -> None:
    out = tmp_path / "r"
    out.mkdir()
    (out / "claims.json").write_text("[]\n")  # an earlier output of reproduce ...
    (out / "stale-run").mkdir()  # ... with a folder this run does not write: it must not survive the re-run
    # A claim no run can meet (C1 above 1000), appended to the real table: the report must say it failed.
    c1 = next(c for c in cl.CLAIMS if c.key == "table1-c1")
    impossible = cl.Claim("impossible", "C1 above 1000", "Table I", "paper", "> 1000", "Table I C1", 1000.0,
                          float("inf"), "none", c1.measure, c1.needs)
    monkeypatch.setattr(cl, "CLAIMS", (*cl.CLAIMS, impossible))
    rc = main(["reproduce", "--out", str(out), "--no-figures"])
    stdout, err = capsys.readouterr()
    assert rc == 1
    assert "1 claim(s) not reproduced: impossible" in err
    report = (out / "report.md").read_text()
    n, k = len(cl.CLAIMS), sum(c.origin == "paper" for c in cl.CLAIMS)
    assert f"{k} of {n} claims take their expected value from the paper, {k - 1} of them reproduced." in report
    assert "Not reproduced: `impossible`" in report and "| **no** |" in report
    assert [c["holds"] for c in json.loads((out / "claims.json").read_text()) if c["key"] == "impossible"] == [False]
    assert not (out / "stale-run").exists()
    assert "[NO] impossible" in stdout

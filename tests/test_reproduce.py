"""``boundtrack reproduce`` end to end: every claim of the paper's Sections 4.1-4.4 beside our numbers."""

from __future__ import annotations

import json
from pathlib import Path

from boundtrack.cli.main import main
from boundtrack.spec import PAPER_SCENARIOS


def test_reproduce_writes_report_and_every_claim_holds(tmp_path: Path, capsys) -> None:
    rc = main(["reproduce", "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    claims = json.loads((tmp_path / "claims.json").read_text())
    failed = [c["claim"] for c in claims if not c["holds"]]
    assert failed == []
    # Table I C1, C2 and the ratio are among the claims (Source: paper, Table I).
    names = " ".join(c["claim"] for c in claims)
    assert "Table I C1" in names and "Table I C2" in names and "C2/C1" in names
    report = (tmp_path / "report.md").read_text()
    for fig in ("fig12_paths.png", "fig13_commands.png", "fig14_gains.png", "fig9_11_T0_effect.png"):
        assert (tmp_path / fig).stat().st_size > 10_000
        assert fig in report
    for name in PAPER_SCENARIOS:
        for suffix in ("", "-pioneer"):
            assert (tmp_path / f"{name}{suffix}" / "timeseries.csv").is_file()
    # The progress bar went to stderr, the verdicts to stdout.
    assert "reproduce" in err and "claims reproduced" in out

"""The ``reach`` and ``reach-campaign`` commands through ``boundtrack.cli.main.main``."""

from __future__ import annotations

import csv
import json

import pytest

from boundtrack.cli.main import main
from boundtrack.experiments.reach import TIMESERIES_COLUMNS


def test_reach_writes_timeseries_summary_figures_and_gif(tmp_path, capsys):
    world = tmp_path / "box.toml"
    world.write_text("walls = [[-12, -3, 0, -3], [0, -3, 0, 7], [0, 7, -12, 7], [-12, 7, -12, -3]]\n"
                     "agent_start = [-5.5, 1.5]\n")
    rc = main(["reach", "--world", str(world), "--seed", "1", "--name", "run1", "--out", str(tmp_path),
               "--animate", "--time-limit", "20"])
    assert rc == 0
    d = tmp_path / "run1"
    for f in ("timeseries.csv", "summary.json", "figure.png", "scene.png", "controls.png", "run.gif"):
        assert (d / f).stat().st_size > 0, f
    rows = list(csv.DictReader((d / "timeseries.csv").read_text().splitlines()))
    assert tuple(rows[0]) == TIMESERIES_COLUMNS
    s = json.loads((d / "summary.json").read_text())
    for k in ("reached", "time_to_reach", "min_clearance", "max_abs_v", "max_abs_w", "position_rmse",
              "heading_rmse", "detections", "missed_detections"):
        assert k in s
    assert s["max_abs_v"] <= 1.0 and s["max_abs_w"] <= 2.5
    assert all(abs(float(r["v"])) <= 1.0 and abs(float(r["w"])) <= 2.5 for r in rows)
    assert (s["time_to_reach"] is None) == (not s["reached"])
    assert not any(p.name.endswith(".partial") for p in tmp_path.iterdir())


def test_reach_campaign_writes_episodes_summary_and_plot(tmp_path, capsys):
    rc = main(["reach-campaign", "--world", "free", "--episodes", "2", "--seed", "4", "--out", str(tmp_path),
               "--time-limit", "15", "--no-slam"])
    assert rc == 0
    rows = list(csv.DictReader((tmp_path / "episodes.csv").read_text().splitlines()))
    assert len(rows) == 2 and rows[0]["slam"] == "false"
    s = json.loads((tmp_path / "summary.json").read_text())
    for k in ("success_rate", "time_to_reach_median", "time_to_reach_p90", "worst_clearance", "max_abs_v",
              "max_abs_w"):
        assert k in s
    assert (tmp_path / "distance.png").stat().st_size > 0
    assert "reach free" in capsys.readouterr().err  # the progress bar


@pytest.mark.parametrize("argv, message", [
    (["reach", "--world", "atlantis"], "unknown world"),
    (["reach-campaign", "--episodes", "0"], "--episodes"),
    (["reach-campaign", "--episodes", "-3"], "--episodes"),
    (["reach", "--time-limit", "0"], "--time-limit"),
])
def test_bad_input_is_one_line_error(argv, message, capsys, tmp_path):
    rc = main(argv + ["--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc != 0
    assert err.startswith("boundtrack: error:") and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_bad_world_file_is_one_line_error(tmp_path, capsys):
    f = tmp_path / "w.toml"
    f.write_text("walls = [[1, 1, 1, 1]]\n")
    assert main(["reach", "--world", str(f), "--out", str(tmp_path)]) != 0
    err = capsys.readouterr().err
    assert "walls[0]" in err and "degenerate" in err

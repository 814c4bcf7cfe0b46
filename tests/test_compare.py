"""The comparison campaign (issue 4): scenarios, tuning, outputs end to end, and the CLI's errors."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from boundtrack.cli.main import main
from boundtrack.core.params import Limits
from boundtrack.core.reference import random_smooth
from boundtrack.experiments.compare import (
    ROW_COLUMNS,
    CompareSettings,
    evaluate_targets,
    run_compare,
    scenario_catalogue,
    select_scenarios,
    tuning_scenarios,
)


def test_catalogue_has_the_issue_s_scenarios():
    cat = scenario_catalogue()
    names = list(cat)
    assert sum(n.startswith("paper-") for n in names) == 6
    assert "figure-eight" in names
    assert sum(s.group == "random" for s in cat.values()) >= 10
    for name in ("far-line-circle", "far-figure-eight"):
        sc = cat[name]
        # 3 m from pd(0), heading reversed with respect to the reference's
        assert np.hypot(*(np.array(sc.start[:2]) - sc.reference.xy[0])) == pytest.approx(3.0)
        assert np.cos(sc.start[2] - sc.reference.theta[0]) == pytest.approx(-1.0)


def test_twins_are_run_once():
    keep, skipped = select_scenarios(["paper"], scenario_catalogue(quick=True))
    assert [s.name for s in keep] == ["paper-4.1-line-circle", "paper-4.1-square", "paper-4.3-disturbance-T0-0.05",
                                      "paper-4.4-nlp"]
    assert dict(skipped) == {"paper-4.2-disturbance": "paper-4.1-line-circle", "paper-4.4-fixed": "paper-4.4-nlp"}
    alone, none = select_scenarios(["paper-4.2-disturbance"], scenario_catalogue(quick=True))
    assert [s.name for s in alone] == ["paper-4.2-disturbance"] and none == []


def test_random_references_are_smooth_seeded_and_within_the_limits():
    lim = Limits(0.5, 0.45)
    a = random_smooth(np.random.default_rng(np.random.SeedSequence(3)), lim, 0.1, 60.0)
    b = random_smooth(np.random.default_rng(np.random.SeedSequence(3)), lim, 0.1, 60.0)
    np.testing.assert_array_equal(a.xy, b.xy)  # same seed, same reference
    assert np.max(np.abs(a.v)) <= 0.8 * lim.v_max + 1e-12 and np.min(a.v) > 0
    assert np.max(np.abs(a.w)) <= 0.7 * lim.w_max + 1e-12
    assert np.max(np.abs(np.diff(a.w))) < 0.02  # smooth: |dw| per 0.1 s sample stays small (rad/s)


def test_tuning_set_is_disjoint_from_the_evaluation_set():
    evals = [s.reference.xy for s in scenario_catalogue().values()]
    for t in tuning_scenarios():
        assert not any(x.shape == t.reference.xy.shape and np.allclose(x, t.reference.xy) for x in evals)


def test_evaluate_targets_names_where_a_baseline_wins():
    def row(c, iae, viol=0):
        return {"scenario": "s", "plant": "arc", "disturbance": "none", "controller": c, "iae": iae,
                "violations": viol}

    rows = [row("boundtrack", 2.0), row("mpc", 1.0), row("fixed", 0.5, viol=3)]
    v = evaluate_targets(rows, {"boundtrack": {"median_us": 5.0}, "mpc": {"median_us": 600.0}})
    assert v["violations"]["met"]
    assert not v["iae"]["met"] and v["iae"]["lost"][0]["winner"] == "mpc"  # fixed is excluded: it violated
    assert v["compute"]["ratio"] == pytest.approx(120.0) and v["compute"]["met"]


def test_compare_runs_end_to_end_from_the_cli(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", "--quick", "--scenarios", "random-01", "--controllers", "boundtrack-paper,boundtrack,mpc",
                 "kanayama-clip", "--plant", "arc", "--disturbance", "both", "--tuning-budget", "2",
                 "--out", str(out)])
    assert code == 0
    with open(out / "comparison.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == ROW_COLUMNS
    assert len(rows) == 1 * 4 * 1 * 2  # scenario x controller x plant x disturbance
    assert {r["disturbance"] for r in rows} == {"none", "eq26"}
    bt = [r for r in rows if r["controller"] == "boundtrack"]
    assert all(int(r["violations"]) == 0 for r in bt)
    assert all(float(r["compute_median_us"]) > 0 for r in rows)
    tuning = json.loads((out / "tuning.json").read_text())
    assert tuning["controllers"]["kanayama-clip"]["tuned"] is True
    assert len(tuning["controllers"]["mpc"]["candidates"]) == 2
    assert tuning["controllers"]["boundtrack-paper"]["tuned"] is False  # the paper's controller, as published
    # boundtrack is tuned by the same search and budget as the baselines; candidate 0 is the paper's setting.
    assert tuning["controllers"]["boundtrack"]["tuned"] is True
    assert tuning["controllers"]["boundtrack"]["candidates"][0]["params"] == {}
    assert len(tuning["controllers"]["boundtrack"]["candidates"]) == 2
    md = (out / "comparison.md").read_text()
    assert "## Verdict" in md and "cores" in md and "kanayama-clip" in md
    for f in ("paths-random-01.png", "iae-arc-none.png", "iae-arc-eq26.png", "compute.png"):
        assert (out / "figures" / f).stat().st_size > 1000
    assert "boundtrack out-of-bound commands: 0" in capsys.readouterr().out


def test_same_settings_give_the_same_rows(tmp_path):
    s = CompareSettings(scenarios=("random-02",), controllers=("boundtrack", "kanayama-scale"), plants=("arc",),
                        disturbances=("none",), quick=True, tuning_budget=0, figures=False)
    a = run_compare(tmp_path / "a", s)
    b = run_compare(tmp_path / "b", s)
    drop = {"compute_median_us", "compute_p99_us"}  # wall-clock: the only thing allowed to differ
    assert [{k: v for k, v in r.items() if k not in drop} for r in a.rows] == \
           [{k: v for k, v in r.items() if k not in drop} for r in b.rows]


@pytest.mark.parametrize("argv, option", [
    (["--disturbance", "wind"], "--disturbance"),
    (["--scenarios", "paper-9.9"], "--scenarios"),
    (["--controllers", "lqr"], "--controllers"),
    (["--plant", "tank"], "--plant"),
    (["--tuning-budget", "-1"], "--tuning-budget"),
])
def test_cli_bad_input_is_one_clear_line_naming_the_option(tmp_path, capsys, argv, option):
    code = main(["compare", "--quick", "--out", str(tmp_path / "x"), *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("boundtrack: error: " + option) and "Traceback" not in err
    assert not (tmp_path / "x").exists()

"""The comparison campaign: scenarios, tuning, the open-loop optimum beside every row, users'
own scenario files, outputs end to end, and the CLI's errors."""

from __future__ import annotations

import csv
import json
import math
import sys

import numpy as np
import pytest

from boundtrack.cli.main import main
from boundtrack.core.params import Limits
from boundtrack.core.reference import random_smooth
from boundtrack.experiments.compare import (
    HIGHLIGHTS,
    OPTIMAL_COLUMNS,
    ROW_COLUMNS,
    CompareSettings,
    evaluate_targets,
    run_compare,
    scenario_catalogue,
    select_scenarios,
    tuning_scenarios,
)
from boundtrack.experiments.compare.report import wins_target


def test_catalogue_has_the_documented_scenarios():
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



def test_a_small_run_is_judged_against_the_same_share_of_wins_as_a_full_run():
    # 15 wins of a full run's 68 groups; a quick run of 4 groups needs ceil(15 * 4 / 68) = 1, and says so.
    assert [wins_target(g) for g in (1, 4, 5, 68, 84)] == [1, 1, 2, 15, 15]

    def row(sc, c, iae):
        return {"scenario": sc, "plant": "arc", "disturbance": "none", "controller": c, "iae": iae, "violations": 0}

    # boundtrack best in 1 of 4 groups, geometric mean of IAE / best (1 * 1.05^3)^(1/4) ~ 1.04 <= 1.3, below
    # kanayama-clip's (1.3^(1/4) ~ 1.07): the quick run meets its target and its scaled wins aim.
    rows = [r for i in range(4) for r in (row(f"s{i}", "boundtrack", 1.0 if i == 0 else 1.05),
                                          row(f"s{i}", "kanayama-clip", 1.3 if i == 0 else 1.0))]
    v = evaluate_targets(rows, {})["iae"]
    assert v["groups"] == 4 and v["boundtrack_best"] == 1 and v["wins_target"] == 1 and v["met"] and v["wins_met"]
    assert v["wins_aim"] == "best in >= 1 of 4 groups: a full run's 15 of 68, scaled to this run's 4"
    assert "ssue" not in v["target"]
    # Best in none of the 4: the IAE target can still be met, the wins aim is not, and the verdict says both.
    rows = [r for i in range(4) for r in (row(f"s{i}", "boundtrack", 1.05), row(f"s{i}", "kanayama-clip",
                                                                                  1.0 if i else 1.9))]
    v = evaluate_targets(rows, {})["iae"]
    assert v["boundtrack_best"] == 1 and v["met"]  # within 1.9: boundtrack is best of s0
    rows = [r for i in range(4) for r in (row(f"s{i}", "boundtrack", 1.05), row(f"s{i}", "kanayama-clip", 1.0))]
    v = evaluate_targets(rows, {})["iae"]
    assert v["boundtrack_best"] == 0 and not v["wins_met"]
    assert not v["met"]  # kanayama-clip's geometric mean (1.0) is below boundtrack's (1.05)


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
                        disturbances=("none",), quick=True, tuning_budget=0, figures=False, optimal=False)
    a = run_compare(tmp_path / "a", s)
    b = run_compare(tmp_path / "b", s)
    drop = {"compute_median_us", "compute_p99_us"}  # wall-clock: the only thing allowed to differ
    assert [{k: v for k, v in r.items() if k not in drop} for r in a.rows] == \
           [{k: v for k, v in r.items() if k not in drop} for r in b.rows]
    # Switched off, the optimum's columns are there, empty, and say why.
    assert all(r["optimal_status"] == "disabled" and r["iae_optimal"] is None for r in a.rows)
    assert "switched off" in (tmp_path / "a" / "comparison.md").read_text()


@pytest.mark.parametrize("argv, option", [
    (["--disturbance", "wind"], "--disturbance"),
    (["--scenarios", "paper-9.9"], "--scenarios"),
    (["--controllers", "lqr"], "--controllers"),
    (["--plant", "tank"], "--plant"),
    (["--tuning-budget", "-1"], "--tuning-budget"),
    (["--optimal-plants", "tank"], "--optimal-plants"),
])
def test_cli_bad_input_is_one_clear_line_naming_the_option(tmp_path, capsys, argv, option):
    code = main(["compare", "--quick", "--out", str(tmp_path / "x"), *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("boundtrack: error: " + option) and "Traceback" not in err
    assert not (tmp_path / "x").exists()


# --- the open-loop optimum beside every row ------------------------------------------------
def read_rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def hand_rollout_iae(reference, plant, start, v, w):
    """IAE = T0 sum_n |pd(n) - p(n)| of open-loop commands, rolled out here through the plant's own step
    (independently of the optimal package's replay and of the comparison's metric code)."""
    from boundtrack.sim import make_plant

    p = make_plant(plant, reference.sample_time)
    state = p.initial(start)
    total = 0.0
    for n in range(len(reference)):
        total += math.hypot(reference.xy[n, 0] - state[0], reference.xy[n, 1] - state[1])
        state = p.step(state, float(v[n]), float(w[n]))
    return reference.sample_time * total


def test_quick_compare_runs_the_tuned_row_and_the_optimum_which_bounds_every_controller(tmp_path, capsys):
    pytest.importorskip("casadi")
    from boundtrack.io.optimal_cache import OptimalCache
    from boundtrack.optimal import SOLVED

    out = tmp_path / "quick"
    code = main(["compare", "--quick", "--plant", "arc", "--disturbance", "none", "--controllers",
                 "boundtrack-paper,boundtrack,kanayama-scale,mpc,pure-pursuit,fixed", "--out", str(out)])
    assert code == 0
    rows = read_rows(out / "comparison.csv")
    assert tuple(rows[0]) == ROW_COLUMNS and ROW_COLUMNS[-3:] == OPTIMAL_COLUMNS
    assert {r["scenario"] for r in rows} == {"random-01"}  # --quick alone: one short scenario
    tuning = json.loads((out / "tuning.json").read_text())
    assert tuning["controllers"]["boundtrack"]["tuned"] is True  # the tuned row, by the same search
    assert {r["optimal_status"] for r in rows} <= SOLVED
    opt = {float(r["iae_optimal"]) for r in rows}
    assert len(opt) == 1  # one optimum per group, the same on every row of it
    iae_opt = opt.pop()
    for r in rows:
        assert float(r["iae_ratio_optimal"]) == pytest.approx(float(r["iae"]) / iae_opt, rel=1e-12)
        if int(r["violations"]) == 0:  # the bound must bound every controller that keeps the bounds
            assert iae_opt <= float(r["iae"]) * (1 + 1e-6), r["controller"]
    # The number is the IAE of feasible commands: the cached solution, rolled out here, gives it again.
    sc = scenario_catalogue(quick=True)["random-01"]
    (entry,) = [p.name for p in (out / "optimal-cache").iterdir()]
    res = OptimalCache(out / "optimal-cache").get(entry)
    assert np.all(np.abs(res.v) <= sc.limits.v_max) and np.all(np.abs(res.w) <= sc.limits.w_max)
    assert hand_rollout_iae(sc.reference, "arc", sc.start, res.v, res.w) == pytest.approx(iae_opt, rel=1e-9)
    md = (out / "comparison.md").read_text()
    assert "non-causal" in md and "not a controller" in md and "## The limit" in md
    assert "solved in 1 of 1 groups" in md
    assert (out / "figures" / "ratio-optimal.png").stat().st_size > 1000
    assert "optimum (non-causal bound): solved 1/1 groups, 0 failed" in capsys.readouterr().out

    # Run again into the same folder: everything resumes from DIR/tasks, nothing is solved again.
    assert main(["compare", "--quick", "--plant", "arc", "--disturbance", "none", "--controllers",
                 "boundtrack-paper,boundtrack,kanayama-scale,mpc,pure-pursuit,fixed", "--out", str(out)]) == 0
    assert "optimum: 1 tasks (1 resumed, 0 computed" in capsys.readouterr().out
    assert read_rows(out / "comparison.csv") == rows  # every task loaded from the store: the same rows


def test_a_failed_optimum_is_reported_and_its_ratio_left_empty(tmp_path):
    pytest.importorskip("casadi")
    # One IPOPT iteration cannot solve the problem: IPOPT says Maximum_Iterations_Exceeded.
    s = CompareSettings(scenarios=("random-02",), controllers=("boundtrack", "kanayama-scale"), plants=("arc",),
                        disturbances=("none",), quick=True, tuning_budget=0, figures=False,
                        optimal_options={"max_iter": 1, "hops": 0, "starts": ["boundtrack"]})
    out = run_compare(tmp_path / "f", s, optimal_cache=tmp_path / "cache")
    assert len(out.rows) == 2
    for r in out.rows:
        assert r["optimal_status"] == "failed: Maximum_Iterations_Exceeded"
        assert r["iae_optimal"] is None and r["iae_ratio_optimal"] is None
    op = out.verdict["optimal"]
    assert op["solved"] == 0 and len(op["failed"]) == 1 and op["geomean_ratio"] == {}
    rows = read_rows(tmp_path / "f" / "comparison.csv")
    assert all(r["iae_ratio_optimal"] == "" and r["optimal_status"].startswith("failed") for r in rows)
    md = (tmp_path / "f" / "comparison.md").read_text()
    assert "1 failed" in md and "**failed**: random-02/arc/none: failed: Maximum_Iterations_Exceeded" in md
    assert any((tmp_path / "cache").iterdir())  # the given cache folder was used


def test_optimal_plants_solves_only_those_plants_groups_and_says_so_for_the_others(tmp_path):
    pytest.importorskip("casadi")
    s = CompareSettings(scenarios=("random-02",), controllers=("boundtrack",), plants=("arc", "pioneer"),
                        disturbances=("none",), quick=True, tuning_budget=0, figures=False,
                        optimal_options={"max_iter": 1, "hops": 0, "starts": ["boundtrack"]}, optimal_plants=("arc",))
    out = run_compare(tmp_path / "p", s)
    status = {r["plant"]: r["optimal_status"] for r in out.rows}
    assert status["pioneer"] == "not-requested"
    assert status["arc"] == "failed: Maximum_Iterations_Exceeded"  # attempted (one iteration cannot solve it)
    op = out.verdict["optimal"]
    assert op["solved"] == 0 and len(op["failed"]) == 1  # one group attempted: the pioneer's was not
    with pytest.raises(ValueError, match="optimal_plants"):
        CompareSettings(plants=("arc",), optimal_plants=("pioneer",))


def test_without_the_optimal_extra_compare_says_how_to_install_it_once(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)  # what an install without the extra looks like to import
    out = tmp_path / "noextra"
    code = main(["compare", "--quick", "--plant", "arc", "--disturbance", "none", "--controllers", "boundtrack",
                 "--tuning-budget", "0", "--no-figures", "--workers", "0", "--out", str(out)])
    assert code == 0
    err = capsys.readouterr().err
    assert err.count("pip install 'boundtrack[optimal]'") == 1 and "Traceback" not in err
    rows = read_rows(out / "comparison.csv")
    assert rows and all(r["optimal_status"] == "not-installed" and r["iae_optimal"] == "" for r in rows)
    md = (out / "comparison.md").read_text()
    assert "not computed" in md and "boundtrack[optimal]" in md


def test_evaluate_targets_geomean_of_the_ratio_to_the_optimum():
    def row(s, c, iae, opt, plant="arc", dist="none", viol=0):
        return {"scenario": s, "plant": plant, "disturbance": dist, "controller": c, "iae": iae, "violations": viol,
                "iae_optimal": opt, "iae_ratio_optimal": iae / opt}

    rows = [row("a", "boundtrack", 2.0, 1.0), row("a", "mpc", 4.0, 1.0), row("a", "fixed", 0.5, 1.0, viol=2),
            row("b", "boundtrack", 8.0, 1.0), row("b", "mpc", 1.0, 1.0),
            row("b", "boundtrack", 9.0, 3.0, plant="pioneer"), row("b", "mpc", 0.5, 1.0, plant="pioneer")]
    optima = {k: {"success": True, "status": "Solve_Succeeded", "message": "", "iae": 1.0}
              for k in {(r["scenario"], r["plant"], r["disturbance"]) for r in rows}}
    op = evaluate_targets(rows, {}, optima=optima)["optimal"]
    assert op["geomean_ratio_target_group"]["boundtrack"] == pytest.approx(4.0)  # sqrt(2 * 8), arc only
    assert op["geomean_ratio"]["boundtrack"] == pytest.approx((2 * 8 * 3) ** (1 / 3))
    assert "fixed" not in op["geomean_ratio"]  # out-of-bound commands: no bound for it
    assert op["target"]["met"] is False and op["target"]["limit"] == 2.4
    # mpc's pioneer run is below its group's optimum: a local optimum of IPOPT, reported, never hidden.
    assert [(m["controller"], m["plant"]) for m in op["bound_misses"]] == [("mpc", "pioneer")]


# --- users' own scenarios through the CLI --------------------------------------------------
def test_user_scenario_files_and_reference_csvs_run_through_every_controller(tmp_path):
    pytest.importorskip("casadi")
    from boundtrack.optimal import SOLVED

    t = np.arange(0.0, 15.0 + 1e-9, 0.1)
    x, y = 2.0 * np.sin(0.15 * t), 2.0 * (1 - np.cos(0.15 * t))  # a circle of radius 2 m at 0.3 m/s
    lap = tmp_path / "lap.csv"
    cells = zip(t.tolist(), x.tolist(), y.tolist(), strict=True)
    lap.write_text("t,x,y\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in cells))
    d0 = 2.0  # the scenario's own start is 2 m from pd(0) = (0, 0)
    (tmp_path / "mine.toml").write_text(
        'name = "my-lap"\ndescription = "my own recording"\nsample_time = 0.1\n'
        f"start = [0.0, {-d0}, 3.14159]\n"
        '[limits]\nv_max = 0.5\nw_max = 0.45\n[reference]\nkind = "csv"\npath = "lap.csv"\n')
    bare = tmp_path / "bare-lap.csv"
    bare.write_text(lap.read_text())
    ctl = ("boundtrack-paper", "boundtrack", "kanayama-scale", "mpc", "pure-pursuit")
    out = tmp_path / "user"
    code = main(["compare", "--scenarios", str(tmp_path / "mine.toml"), str(bare), "--controllers", ",".join(ctl),
                 "--plant", "arc", "--disturbance", "none", "--tuning-budget", "0", "--no-figures",
                 "--out", str(out)])
    assert code == 0
    rows = read_rows(out / "comparison.csv")
    assert {(r["scenario"], r["controller"]) for r in rows} == {(s, c) for s in ("my-lap", "bare-lap") for c in ctl}
    assert len(rows) == 2 * len(ctl) and {r["group"] for r in rows} == {"user"}
    assert {int(r["samples"]) for r in rows} == {len(t)}  # the CSV's 151 samples at T0 = 0.1 s
    # Hand bound: the robot and pd(n) approach each other by at most (v_max + 0.3 m/s) T0 per sample, so
    # e(n) >= d0 - 0.08 n m; the IAE from the TOML's start is at least T0 * sum of that.
    floor = 0.1 * sum(max(0.0, d0 - 0.08 * n) for n in range(len(t)))
    mine = [r for r in rows if r["scenario"] == "my-lap"]
    bare_rows = [r for r in rows if r["scenario"] == "bare-lap"]
    assert all(float(r["iae"]) >= floor for r in mine)
    # The bare CSV starts the robot on pd(0), facing along the path: far below that floor.
    assert all(float(r["iae"]) < 0.2 * floor for r in bare_rows)
    assert {r["optimal_status"] for r in rows} <= SOLVED
    assert all(float(r["iae_optimal"]) >= floor for r in mine)  # the optimum starts there too
    assert all(float(r["iae_optimal"]) <= float(r["iae"]) * (1 + 1e-6) for r in rows)


def test_the_figures_show_the_square_and_a_start_facing_away():
    cat = scenario_catalogue(quick=True)
    assert HIGHLIGHTS[0] == "paper-4.1-square"
    sc = cat[HIGHLIGHTS[1]]
    bearing = np.arctan2(*(sc.reference.xy[0] - np.asarray(sc.start[:2]))[::-1])
    assert np.cos(sc.start[2] - bearing) == pytest.approx(-1.0)  # pd(0) is straight behind the robot


def test_ratio_strip_marks_each_controller_s_geometric_mean():
    from boundtrack.plot._figure import new_figure
    from boundtrack.plot.compare import draw_ratio_strip

    fig, ax = new_figure((6.0, 4.0))
    draw_ratio_strip(ax, {"a": [1.0, 4.0, float("nan")], "b": [2.0, 8.0, 32.0]})
    bars = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2 and ln.get_linewidth() == 1.5]
    # geometric means by hand: sqrt(1 * 4) = 2 (NaN left out), cbrt(2 * 8 * 32) = 8
    assert [float(b.get_ydata()[0]) for b in bars] == pytest.approx([2.0, 8.0])
    assert [len(c.get_offsets()) for c in ax.collections] == [2, 3]  # one point per group
    assert ax.get_yscale() == "log"


def test_tuning_set_has_corners_so_the_corner_preview_is_judged():
    # The random references never turn faster than Wmax, so without tune-corners every preview value scored the
    # same and the search picked one at random (0.48 in the 2026-12-15 run: 0.50 m off the square's corners).
    tuning = tuning_scenarios(quick=True)
    corners = [s for s in tuning if s.name == "tune-corners"]
    assert len(corners) == 1
    ref = corners[0].reference
    turn = np.abs(np.diff(np.unwrap(ref.theta))) / ref.sample_time
    assert turn.max() > 10 * corners[0].limits.w_max  # heading jumps, like the square's corners
    square = scenario_catalogue()["paper-4.1-square"].reference
    assert ref.xy.shape != square.xy.shape or not np.allclose(ref.xy, square.xy)
    from boundtrack.experiments.compare.tuning import evaluate as objective

    wide, tight = (objective("boundtrack", corners, ("arc",), {"preview": p})["objective"] for p in (0.5, 1.0))
    assert tight < wide


def test_tuning_objective_is_the_geometric_mean_of_the_runs_mean_errors():
    from boundtrack.experiments.compare.tuning import evaluate as objective

    a, b = tuning_scenarios(quick=True)[0], tuning_scenarios(quick=True)[-1]  # a smooth one, the polygon
    one = [objective("kanayama-clip", [s], ("arc",), {})["objective"] for s in (a, b)]
    both = objective("kanayama-clip", [a, b], ("arc",), {})["objective"]
    assert one[1] > 2 * one[0]  # the corners' error is larger: an arithmetic mean would be dominated by it
    assert both == pytest.approx(math.sqrt(one[0] * one[1]), rel=1e-12)


# --- a cache never trusted blindly ------------------------------------------------------------------------
#: Two controllers x two disturbances on one short reference, 2 tuning candidates each, no optimum: 4 tuning
#: and 4 run tasks, every run's numbers different from the others'.
TAMPER_ARGS = ["compare", "--quick", "--scenarios", "random-01", "--controllers", "boundtrack,kanayama-clip",
               "--plant", "arc", "--tuning-budget", "2", "--no-optimal", "--no-figures", "--workers", "0"]
#: Wall-clock columns: the only ones that differ between two runs.
CLOCK = ("compute_median_us", "compute_p99_us")


def _rows(path):
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k not in CLOCK} for r in csv.DictReader(fh)]


def _edit(change):
    def edit(path, folder):
        data = json.loads(path.read_text())
        change(data["result"])
        path.write_text(json.dumps(data))
    return edit


COMPARE_TAMPERS = {
    "value-changed": ("run-00000", _edit(lambda r: r["row"].update(iae=99.5)), "does not match its digest"),
    "nan": ("run-00000", _edit(lambda r: r["row"].update(iae=math.nan)), "does not match its digest"),
    "empty-object": ("run-00000", lambda p, f: p.write_text("{}"), "not a task file"),
    "key-removed": ("run-00000", _edit(lambda r: r["row"].pop("iae")), "does not match its digest"),
    "truncated": ("run-00000", lambda p, f: p.write_text(p.read_text()[:40]), "not valid JSON"),
    "swapped": ("run-00000", lambda p, f: p.write_text((f / "run-00003.json").read_text()),
                "holds the result of task 'run-00003'"),
    "tuning-objective-changed": ("tune-boundtrack-001-1", _edit(lambda r: r.update(objective=1e-9)),
                                 "does not match its digest"),
}


@pytest.fixture(scope="module")
def clean_compare(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean") / "compare"
    assert main([*TAMPER_ARGS, "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("how", sorted(COMPARE_TAMPERS))
def test_a_damaged_or_tampered_compare_task_is_recomputed_never_used(tmp_path, clean_compare, capsys, how):
    import shutil

    key, edit, why = COMPARE_TAMPERS[how]
    out = tmp_path / "compare"
    shutil.copytree(clean_compare, out)
    target = out / "tasks" / f"{key}.json"
    edit(target, out / "tasks")
    capsys.readouterr()
    assert main([*TAMPER_ARGS, "--out", str(out)]) == 0
    cap = capsys.readouterr()
    notes = [ln for ln in cap.err.splitlines() if "tasks/" in ln]
    assert len(notes) == 1 and notes[0].startswith(f"boundtrack: note: {target}: ") and why in notes[0], cap.err
    assert "1 task file(s) discarded, 1 computed" in cap.out, cap.out
    assert _rows(out / "comparison.csv") == _rows(clean_compare / "comparison.csv")
    tuning = json.loads((out / "tuning.json").read_text())["controllers"]
    assert tuning == json.loads((clean_compare / "tuning.json").read_text())["controllers"]


def test_a_missing_optional_dependency_of_the_line_up_is_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    # The MPC needs osqp (the 'mpc' extra): without it the command stops at once, naming the controller and the
    # extra, instead of failing after the tuning.
    monkeypatch.setitem(sys.modules, "osqp", None)  # import osqp -> ImportError, as on the base install
    out = tmp_path / "compare"
    assert main(["compare", "--quick", "--out", str(out)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("boundtrack: error: --controllers mpc: ") and \
        "pip install 'boundtrack[mpc]'" in err[0] and "--controllers boundtrack-paper," in err[0], err
    assert not out.exists()


# --- successive halving ---------------------------------------------------------------------------------------
def test_the_tuning_set_is_split_into_growing_rungs_the_far_start_first():
    from boundtrack.experiments.compare.tuning import rungs

    full = [[s.name for s in part] for part in rungs(tuning_scenarios())]
    assert full == [["tune-far"], ["tune-corners", "tune-random-02"],
                    ["tune-random-01", "tune-random-03", "tune-random-04"]]
    quick = [[s.name for s in part] for part in rungs(tuning_scenarios(quick=True))]
    assert quick == [["tune-far"], ["tune-corners", "tune-random-02"], ["tune-random-01"]]
    # any other set: consecutive parts, as equal as possible, every scenario once
    other = tuning_scenarios()[:4]
    assert [[s.name for s in part] for part in rungs(other)] == [
        ["tune-random-01", "tune-random-02"], ["tune-random-03"], ["tune-random-04"]]


def test_survivors_are_the_best_third_rounded_up_and_the_defaults():
    from boundtrack.experiments.compare.tuning import survivors

    objs = {0: 5.0, 1: 1.0, 2: None, 3: 2.0, 4: 0.5, 5: 3.0, 6: 4.0}
    assert survivors(objs) == [0, 1, 3, 4]  # ceil(7 / 3) = 3 best: 4, 1, 3; and 0
    assert survivors({0: 0.1, 1: 0.2, 2: 0.3}) == [0]
    assert survivors({0: None, 1: None}) == [0]
    assert survivors({3: 1.0, 7: 1.0}) == [3]  # a tie goes to the lower index


def test_halving_keeps_the_best_of_the_candidates_that_ran_every_rung():
    # A fake task runner with known terms per (candidate, rung): the objective so far is the geometric mean of
    # every term a candidate ran, and only those that ran all rungs can be chosen.
    from boundtrack.experiments.compare.tuning import search

    # candidate j's term on every run of rung k: j=1 best early, j=2 best over all, j=3 late.
    terms = {0: (1.0, 1.0, 1.0), 1: (0.1, 10.0, 10.0), 2: (0.2, 0.01, 0.01), 3: (5.0, 0.0001, 0.0001),
             4: (3.0, 3.0, 3.0), 5: (0.3, 1.0, 0.001)}
    calls = []

    def run(tasks, label, runs):
        calls.append((label, runs, [t.key for t in tasks]))
        out = []
        for t in tasks:
            j, k = int(t.key.split("-")[-2]), int(t.key.split("-")[-1]) - 1
            out.append({"objective": terms[j][k], "samples": 10, "terms": [terms[j][k]] * runs})
        return out

    res = search({"x": [{"a": j} for j in range(6)]}, tuning_scenarios(), ("arc",), run)["x"]
    assert [c[0] for c in calls] == ["tuning 1/3", "tuning 2/3", "tuning 3/3"]
    assert [c[1] for c in calls] == [1, 2, 3]  # growing rungs: 1, 2, 3 scenarios x 1 plant
    assert calls[0][2] == [f"tune-x-{j:03d}-1" for j in range(6)]
    # after rung 1: the best ceil(6 / 3) = 2 of (1.0, 0.1, 0.2, 5.0, 3.0, 0.3): 1 and 2, and 0
    assert calls[1][2] == ["tune-x-000-2", "tune-x-001-2", "tune-x-002-2"]
    # after rung 2, geo-means over 3 runs: 0 -> 1, 1 -> (0.1 x 10^2)^(1/3) = 2.15, 2 -> (0.2 x 0.01^2)^(1/3)
    # = 0.027: ceil(3 / 3) = 1 best, candidate 2, and 0
    assert calls[2][2] == ["tune-x-000-3", "tune-x-002-3"]
    assert res["params"] == {"a": 2}
    assert res["objective"] == pytest.approx((0.2 * 0.01 ** 2 * 0.01 ** 3) ** (1 / 6), rel=1e-12)
    assert res["default_objective"] == pytest.approx(1.0)
    assert [c["runs"] for c in res["candidates"]] == [6, 3, 6, 1, 1, 1]
    # candidate 3 would have won over every rung: halving dropped it after the first, as it is designed to
    assert res["candidates"][3]["objective"] is None
    assert res["candidates"][3]["objective_so_far"] == pytest.approx(5.0)

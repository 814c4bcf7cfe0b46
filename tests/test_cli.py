"""The command line: runs, outputs, and every bad input (one-line error, exit 2, no folder)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from boundtrack.cli.main import main
from boundtrack.sim.loop import COLUMNS


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _write_csv(path: Path, rows: list[str]) -> Path:
    path.write_text("\n".join(rows) + "\n")
    return path


def test_run_scenario_writes_round_trip_csv_summary_and_figures(tmp_path: Path, capsys) -> None:
    rc, out, err = _run(["run", "paper-4.4-nlp", "--out", str(tmp_path)], capsys)
    assert rc == 0, err
    folder = tmp_path / "paper-4.4-nlp"
    assert sorted(p.name for p in folder.iterdir()) == [
        "commands.png", "errors.png", "gains.png", "path.png", "summary.json", "timeseries.csv"]
    with open(folder / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(COLUMNS)
    summary = json.loads((folder / "summary.json").read_text())
    # The CSV's floats parse back to exactly the numbers the summary was computed from.
    v = np.array([float(r["v"]) for r in rows])
    w = np.array([float(r["w"]) for r in rows])
    assert 0.5 * np.sum(v**2) + 0.5 * np.sum(w**2) == summary["cost"]
    assert max(abs(v)) <= 0.5 and max(abs(w)) <= 0.45
    # Statuses checked against independent facts, not a count copied from a run: every sample of 4.4 is
    # interior or v_bound (no bound needs the 1-D search there); a sample is v_bound exactly where the V bound
    # is active (V = Vmax); Fig. 13b, V sits at Vmax for the first ~8.7 s, i.e. 87 +- 1 samples at T0 = 0.1 s;
    # 30 s + 52.9 s at 0.1 s is 830 samples.
    counts = summary["status_counts"]
    assert set(counts) <= {"interior", "v_bound"} and sum(counts.values()) == len(rows) == 830
    assert counts["v_bound"] == int(np.count_nonzero(np.isclose(v, 0.5, rtol=1e-9, atol=0)))
    assert abs(counts["v_bound"] - 87) <= 1
    assert "paper-4.4-nlp" in out


def test_run_user_csv_reference_and_options(tmp_path: Path, capsys) -> None:
    t = np.arange(0, 20.01, 0.5)
    rows = ["t,x,y"] + [f"{ti},{0.2 * ti},{math.sin(0.1 * ti)}" for ti in t]
    ref = _write_csv(tmp_path / "path.csv", rows)
    rc, out, err = _run(["run", "--reference", str(ref), "--name", "mine", "--start", "0,-0.5,0", "--plant", "pioneer",
                         "--heading-lookahead", "previous", "--v-max", "0.4", "--w-max", "0.6", "--no-figures",
                         "--out", str(tmp_path / "o")], capsys)
    assert rc == 0, err
    summary = json.loads((tmp_path / "o" / "mine" / "summary.json").read_text())
    assert summary["spec"]["plant"]["kind"] == "pioneer"
    assert summary["spec"]["controller"]["heading_lookahead"] == "previous"
    assert summary["max_abs_v"] <= 0.4 and summary["max_abs_w"] <= 0.6
    assert summary["samples"] == 201  # 20 s resampled at T0 = 0.1 s


def test_user_toml_with_same_schema(tmp_path: Path, capsys) -> None:
    toml = tmp_path / "mine.toml"
    toml.write_text('name = "circle"\nsample_time = 0.1\nstart = [0.0, -1.0, 0.0]\n[reference]\nkind = "segments"\n'
                    'start = [0.0, 0.0]\nsegments = [[0.3, 0.2, 20.0]]\n[plant]\nkind = "euler"\n')
    rc, _, err = _run(["run", str(toml), "--out", str(tmp_path), "--no-figures"], capsys)
    assert rc == 0, err
    assert json.loads((tmp_path / "circle" / "summary.json").read_text())["spec"]["plant"]["kind"] == "euler"


def test_infeasible_reference_is_tracked_with_one_warning_or_refused_when_strict(tmp_path: Path, capsys) -> None:
    # 1.4 m/s from t = 2 s: above v_max = 0.5. Tracked with bounded commands, one warning line, and what the
    # reference asks recorded in summary.json; --strict-reference refuses it (exit 2, nothing written).
    ref = _write_csv(tmp_path / "fast.csv", ["t,x,y", "0,0,0", "1,0.3,0", "2,0.6,0", "3,2.0,0"])
    rc, _, err = _run(["run", "--reference", str(ref), "--out", str(tmp_path / "s"), "--strict-reference"], capsys)
    assert rc == 2 and err.count("\n") == 1 and "t = 2 s" in err and "v_max" in err and "strict_reference" in err
    assert "--path" not in err  # it goes too fast, it does not turn too fast: no corner to point to --path for
    assert not (tmp_path / "s").exists()
    rc, _, err = _run(["run", "--reference", str(ref), "--out", str(tmp_path / "o"), "--no-figures"], capsys)
    assert rc == 0, err
    warning = err.splitlines()
    assert len(warning) == 1 and warning[0].startswith("boundtrack: warning: reference: needs |V| = 1.4 m/s at t = 2 s")
    assert "--strict-reference" in warning[0] and "--path" not in warning[0]
    with open(tmp_path / "o" / "fast" / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert any(r["status"] == "infeasible_v" for r in rows)
    assert all(abs(float(r["v"])) <= 0.5 for r in rows)
    # Source: the CSV resampled at T0 = 0.1 s: the step from (0.6, 0) to (2.0, 0) over t = 2-3 s is 1.4 m/s for
    # its 10 samples (20-29).
    got = json.loads((tmp_path / "o" / "fast" / "summary.json").read_text())["reference_violations"]
    assert set(got) == {"v_max"}
    assert got["v_max"]["count"] == 10 and got["v_max"]["first_time"] == pytest.approx(2.0)
    assert got["v_max"]["max_value"] == pytest.approx(1.4) and got["v_max"]["bound"] == 0.5
    # Declared as known (allow_infeasible_reference): no warning; the violations are recorded all the same.
    rc, _, err = _run(["run", "--reference", str(ref), "--out", str(tmp_path / "a"), "--no-figures",
                       "--allow-infeasible-reference"], capsys)
    assert rc == 0 and err == "", err
    assert json.loads((tmp_path / "a" / "fast" / "summary.json").read_text())["reference_violations"] == got


def test_csv_with_a_kink_runs_and_points_to_path(tmp_path: Path, capsys) -> None:
    # The heading turns by atan(0.1 / 0.3) = 0.32 rad within one sample at t = 1 s: |W| = 3.2 rad/s > 0.45.
    ref = _write_csv(tmp_path / "my_path.csv", ["t,x,y", "0.0,0.0,0.0", "1.0,0.3,0.0", "2.0,0.6,0.1"])
    rc, _, err = _run(["run", "--reference", str(ref), "--out", str(tmp_path / "o"), "--no-figures"], capsys)
    assert rc == 0, err
    assert err.count("\n") == 1 and "|W|" in err and "--path FILE.csv" in err
    rc, _, err = _run(["run", "--reference", str(ref), "--out", str(tmp_path / "s"), "--strict-reference"], capsys)
    assert rc == 2 and err.count("\n") == 1 and "strict_reference" in err and "--path FILE.csv" in err, err
    rc, _, err = _run(["run", "--reference", str(ref), "--start", "0,-0.5,0", "--sample-time", "0.05",
                       "--v-max", "0.7", "--out", str(tmp_path / "o"), "--no-figures"], capsys)
    assert rc == 0, err


@pytest.mark.parametrize(("argv", "field", "value"), [
    (["--start", "-1,0,0"], ("start",), [-1.0, 0.0, 0.0]),
    (["--start", "-1.5,-2,-.5"], ("start",), [-1.5, -2.0, -0.5]),
    (["--start=-1,0,0"], ("start",), [-1.0, 0.0, 0.0]),
    (["--set", "reference.start=[-1.5, 2]"], ("reference", "start"), [-1.5, 2.0]),
])
def test_negative_numbers_are_option_values(argv: list[str], field: tuple[str, ...], value: object,
                                            tmp_path: Path, capsys) -> None:
    from boundtrack.cli.main import _spec_from_args, build_parser

    args = build_parser().parse_args(["run", "paper-4.4-nlp", *argv])
    spec = json.loads(_spec_from_args(args).model_dump_json())
    for key in field:
        spec = spec[key]
    assert spec == value


def test_negative_option_values_reach_the_checks(tmp_path: Path, capsys) -> None:
    # A negative list is a value (not an unknown option), so the option's own check names it.
    rc, _, err = _run(["run", "paper-4.4-nlp", "--accel-max", "-0.5,1.5", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "--accel-max: must be > 0, got -0.5" in err, err
    rc, _, err = _run(["run", "paper-4.4-nlp", "--actuator-limits", "-1,-1", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "--actuator-limits" in err and "expected one argument" not in err, err


BAD_CSV = {
    "empty": ([], "empty file"),
    "header-only": (["t,x,y"], "at least 2 data rows"),
    "missing-column": (["t,x", "0,0", "1,1"], "missing column(s) y"),
    "text-cell": (["t,x,y", "0,0,0", "1,abc,0"], "row 3, column x: not a number"),
    "nan": (["t,x,y", "0,0,0", "1,nan,0"], "row 3, column x: must be finite"),
    "non-increasing": (["t,x,y", "0,0,0", "1,0.1,0", "1,0.2,0"], "strictly increasing"),
    "short-row": (["t,x,y", "0,0,0", "1,0.1"], "row 3: expected 3 fields"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_bad_csv_is_a_one_line_error(case: str, tmp_path: Path, capsys) -> None:
    rows, message = BAD_CSV[case]
    path = tmp_path / f"{case}.csv"
    path.write_text("\n".join(rows) + ("\n" if rows else ""))
    rc, _, err = _run(["run", "--reference", str(path), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2
    assert message in err and err.startswith("boundtrack: error: ") and err.count("\n") == 1
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_binary_and_missing_files(tmp_path: Path, capsys) -> None:
    b = tmp_path / "b.csv"
    b.write_bytes(b"\x89PNG\x00\x01\x02")
    rc, _, err = _run(["run", "--reference", str(b)], capsys)
    assert rc == 2 and "binary file" in err
    rc, _, err = _run(["run", "--reference", str(tmp_path / "none.csv")], capsys)
    assert rc == 2 and "no such file" in err
    rc, _, err = _run(["run", str(tmp_path / "none.toml")], capsys)
    assert rc == 2 and "no such file" in err


def test_unknown_scenario_lists_known_ones(capsys) -> None:
    rc, _, err = _run(["run", "paper-9.9"], capsys)
    assert rc == 2 and "unknown scenario 'paper-9.9'" in err and "paper-4.4-nlp" in err


@pytest.mark.parametrize(("text", "message"), [
    ("name = \n", "malformed TOML"),
    ('colour = "red"\n[reference]\nkind = "square"\n', "colour: unknown key"),
    ('[reference]\nkind = "square"\nwibble = 1\n', "reference.wibble: not an option of reference kind 'square'"),
    ('[reference]\nkind = "square"\n[controller]\nmethod = "newton"\n', "controller.method: expected one of"),
    ('[reference]\nkind = "spiral"\n', "reference.kind: expected one of"),
    ('sample_time = -0.1\n[reference]\nkind = "square"\n', "sample_time: must be > 0"),
    ('[limits]\nv_max = 0\n[reference]\nkind = "square"\n', "v_max: must be > 0"),
    ('[reference]\nkind = "square"\n[controller]\nkv_min = 0.99\nkv_max = 0.95\n', "inverted gain bounds"),
    ('sample_time = 0.1\n', "missing section [reference]"),
])
def test_bad_toml(text: str, message: str, tmp_path: Path, capsys) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    rc, _, err = _run(["run", str(path), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2, err
    assert message in err and str(path) in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["--sample-time", "0"], "--sample-time: must be > 0"),
    (["--v-max", "-1"], "--v-max: must be > 0"),
    (["--w-max", "0"], "--w-max: must be > 0"),
    (["--kv-min", "0.99", "--kv-max", "0.95"], "inverted gain bounds"),
    (["--start", "1,2"], "--start: expected 3 comma-separated numbers"),
    (["--start", "1,2,nan"], "start[2]: must be finite"),
])
def test_bad_options(argv: list[str], message: str, tmp_path: Path, capsys) -> None:
    rc, _, err = _run(["run", "paper-4.1-line-circle", "--out", str(tmp_path / "o"), *argv], capsys)
    assert rc == 2 and message in err, err
    assert not (tmp_path / "o").exists()


def test_failed_rerun_keeps_previous_good_folder(tmp_path: Path, capsys) -> None:
    good = tmp_path / "paper-4.1-line-circle"
    assert _run(["run", "paper-4.1-line-circle", "--out", str(tmp_path), "--no-figures"], capsys)[0] == 0
    before = (good / "summary.json").read_bytes()
    rc, _, _ = _run(["run", "paper-4.1-line-circle", "--out", str(tmp_path), "--kv-min", "2"], capsys)
    assert rc == 2
    assert (good / "summary.json").read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["paper-4.1-line-circle"]


def test_scenarios_lists_six_paper_scenarios(capsys) -> None:
    rc, out, _ = _run(["scenarios"], capsys)
    names = {line.split()[0] for line in out.splitlines()}
    assert rc == 0
    assert {"paper-4.1-line-circle", "paper-4.1-square", "paper-4.2-disturbance", "paper-4.3-disturbance-T0-0.05",
            "paper-4.4-nlp", "paper-4.4-fixed"} <= names


def test_help_and_no_command(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert "reproduce" in capsys.readouterr().out
    assert main([]) == 2


# --- every message one line -------------------------------------------------------------------------------
@pytest.mark.parametrize(("argv", "message"), [
    (["sweep", "--scenarios", "paper-4.4-nlp", "--metric", "nonsense"],
     "--metric: invalid choice 'nonsense'; expected one of samples, duration, iae, cost,"),
    (["export", "RUN", "--to", "x.mcap", "--storage", "bogus"],
     "--storage: invalid choice 'bogus'; expected one of mcap, sqlite3 (see boundtrack export --help)"),
    (["frob"], "COMMAND: invalid choice 'frob'; expected one of scenarios, spec, run,"),
    (["run", "--seed", "x"], "--seed: invalid int value: 'x'"),
    (["run", "--plant", "tank"], "--plant: invalid choice 'tank'; expected one of euler, arc,"),
    (["sweep"], "the following arguments are required: --scenarios"),
    (["run", "--bogus"], "unrecognized arguments: --bogus"),
])
def test_argparse_errors_are_one_line_naming_the_option(argv: list[str], message: str, capsys) -> None:
    # argparse's own errors used to print the whole usage block before the message.
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and "usage:" not in err, err
    assert err.startswith(f"boundtrack: error: {message}"), err


@pytest.mark.parametrize("argv", [["run", "paper-4.4-nlp"], ["sweep", "--scenarios", "paper-4.4-nlp"]])
def test_a_bad_kind_names_the_kind_field_once(argv: list[str], tmp_path: Path, capsys) -> None:
    rc, _, err = _run([*argv, "--set", "plant.kind=nonsense", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and err.startswith("boundtrack: error: --set plant.kind: expected one of euler, arc,"), err
    assert "kind.kind" not in err and err.count("\n") == 1


def test_a_bad_scenario_csv_in_a_sweep_is_the_file_s_fault(tmp_path: Path, capsys) -> None:
    # It used to be blamed on the first varied value ("--vary controller.kv_min=0.5: ...").
    bad = _write_csv(tmp_path / "bad.csv", ["t,x,y", "0,0,0", "1,abc,0"])
    rc, _, err = _run(["sweep", "--scenarios", str(bad), "--vary", "controller.kv_min=0.5,0.9",
                       "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and err == f"boundtrack: error: --scenarios bad: {bad}: row 3, column x: not a number: 'abc'\n"
    # A reference that only the varied values make infeasible is still theirs.
    fast = _write_csv(tmp_path / "fast.csv", ["t,x,y", "0,0,0", "1,0.3,0", "2,0.6,0"])
    rc, _, err = _run(["sweep", "--scenarios", str(fast), "--vary", "limits.v_max=0.5,0.2", "--set",
                       "run.strict_reference=true", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and err.startswith("boundtrack: error: --vary limits.v_max=0.2: reference: needs |V|"), err
    assert not (tmp_path / "o").exists()


def test_a_folder_that_is_not_a_bag_is_one_line_naming_it(tmp_path: Path, capsys) -> None:
    pytest.importorskip("rosbags")
    folder = tmp_path / "notabag"
    folder.mkdir()
    rc, _, err = _run(["run", "--reference-bag", str(folder), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and err == (f"boundtrack: error: --reference-bag: {folder}: not a ROS 2 bag (a rosbag2 folder "
                               "holds a metadata.yaml)\n"), err
    (folder / "metadata.yaml").write_text("hello\n")  # a metadata.yaml that is not rosbag2's: no decoder words
    rc, _, err = _run(["run", "--reference-bag", str(folder), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and err == (f"boundtrack: error: --reference-bag: {folder}: not a ROS 2 bag, or a damaged or "
                               "truncated one (its metadata.yaml is not rosbag2 metadata)\n"), err


def test_seeds_on_a_scenario_without_randomness_is_a_warning(tmp_path: Path, capsys) -> None:
    # Every row would be the same run: said once, before the work, on stderr; the sweep still runs.
    base = ["sweep", "--scenarios", "paper-4.4-nlp", "--seeds", "2", "--workers", "0", "--no-figures"]
    rc, out, err = _run([*base, "--out", str(tmp_path / "a")], capsys)
    warn = [ln for ln in err.splitlines() if "warning" in ln]
    assert rc == 0 and warn == ["boundtrack: warning: --seeds 2: paper-4.4-nlp draw nothing from the run's seed "
                                "(no random disturbance, e.g. --set disturbance.kind=gaussian): their 2 seeds give "
                                "identical rows"], err
    with open(tmp_path / "a" / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["iae"] == rows[1]["iae"] and rows[0]["seed"] != rows[1]["seed"]  # what the warning says
    rc, out, err = _run([*base, "--set", "disturbance.kind=gaussian", "--out", str(tmp_path / "b")], capsys)
    assert rc == 0 and "warning" not in err, err


def test_progress_lines_only_on_a_terminal_and_one_summary_elsewhere() -> None:
    import io

    from boundtrack.cli.progress import ProgressBar, TaskBars
    from boundtrack.experiments.executor import TaskProgress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    log, tty = io.StringIO(), Terminal()
    for stream in (log, tty):
        bar = ProgressBar("work", 50, stream=stream)
        for k in range(1, 51):
            bar.update(k)
        bar.close()
    assert log.getvalue().count("\n") == 1 and log.getvalue().startswith("work: 50/50 done in ")
    assert tty.getvalue().count("\r") == 51 and tty.getvalue().endswith("\n")  # redrawn in place
    # Interrupted: no summary off a terminal (the command's own line says so).
    log = io.StringIO()
    bar = ProgressBar("work", 50, stream=log)
    bar.update(3)
    bar.close(summary=False)
    assert log.getvalue() == ""
    # The executor's bars name each discarded task file in a line of its own.
    log = io.StringIO()
    bars = TaskBars(stream=log)
    bars(TaskProgress("sweep", 1, 2, 1, 0.0, ("DIR/tasks/chunk-00001.json: bad; computing the task again",)))
    bars(TaskProgress("sweep", 2, 2, 1, 0.1, ("DIR/tasks/chunk-00001.json: bad; computing the task again",)))
    lines = log.getvalue().splitlines()
    assert lines[0] == "boundtrack: note: DIR/tasks/chunk-00001.json: bad; computing the task again"
    assert len(lines) == 2 and lines[1].startswith("sweep: 2/2 done in ") and lines[1].endswith("(1 resumed)")

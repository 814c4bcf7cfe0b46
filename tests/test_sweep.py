"""``boundtrack sweep``: grids and samples over any field, resume after Ctrl-C, outputs, errors."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from boundtrack.cli.main import main
from boundtrack.experiments.executor import Executor, task_digest
from boundtrack.experiments.run import execute
from boundtrack.experiments.sweep import (
    METRICS,
    SETTINGS_IN_SUMMARY,
    WALL_CLOCK,
    SweepSettings,
    Vary,
    best_settings,
    plan_sweep,
    run_sweep,
)
from boundtrack.spec import load_spec, with_changes
from conftest import default_signals

#: 2 scenarios x 3 settings x 4 seeds = 24 runs of ~830-1070 samples, one run per task.
ARGS = ["--vary", "controller.kv_min=0.6:0.9:3", "--scenarios", "paper-4.1-square", "paper-4.4-nlp",
        "--set", "disturbance.kind=gaussian", "--seeds", "4", "--chunk", "1"]


def _csv(path):
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k not in WALL_CLOCK} for r in csv.DictReader(fh)]


def _task_files(folder):
    return {p.name: p.stat().st_ino for p in (folder / "tasks").glob("chunk-*.json")}


def test_vary_values_lists_ranges_and_whole_numbers():
    v = Vary.parse("controller.kv_min=0.5:0.95:10")
    assert v.path == ("controller", "kv_min") and v.box == (0.5, 0.95)
    np.testing.assert_allclose(v.values, [0.5 + 0.05 * k for k in range(10)], rtol=0, atol=1e-15)
    assert Vary.parse("controller.horizon=5:20:4").values == (5, 10, 15, 20)
    assert Vary.parse("sample_time=0.05,0.1,0.2").values == (0.05, 0.1, 0.2)
    assert Vary.parse("plant.kind=arc,pioneer").values == ("arc", "pioneer")
    assert Vary.parse("start=[0,0,0],[1,0,3.14]").values == ([0, 0, 0], [1, 0, 3.14])
    assert Vary.parse("controller.keep_curvature=true,false").values == (True, False)


def test_every_run_is_the_spec_with_the_varied_fields_and_spawned_seeds():
    plan = plan_sweep(SweepSettings(scenarios=("paper-4.4-nlp",), vary=(Vary.parse("limits.w_max=0.3,0.6"),
                                                                        Vary.parse("plant.kind=arc,euler")),
                                    seeds=2, seed=5))
    assert len(plan.runs) == 1 * 4 * 2 and plan.points == 4
    # run seeds: child k of the second child of SeedSequence(5) (the first child draws --sample points)
    expected = [int(np.random.SeedSequence(5, spawn_key=(1, k)).generate_state(1, np.uint64)[0]) >> 1
                for k in range(2)]
    base = load_spec("paper-4.4-nlp")
    for r in plan.runs:
        assert r.seed == expected[r.index % 2]
        w, plant = r.values
        assert r.spec == with_changes(base, {("limits", "w_max"): w, ("plant", "kind"): plant, ("seed",): r.seed})
    assert [r.values for r in plan.runs[::2]] == [(0.3, "arc"), (0.3, "euler"), (0.6, "arc"), (0.6, "euler")]


def test_a_random_sample_is_seeded_and_inside_the_box():
    def points(seed):
        plan = plan_sweep(SweepSettings(scenarios=("paper-4.4-nlp",), sample=6, seed=seed,
                                        vary=(Vary.parse("controller.kv_min=0.5:0.9:3"),
                                              Vary.parse("controller.kind=constrained"))))
        return [r.values for r in plan.runs]

    a = points(1)
    assert a == points(1) and a != points(2)
    assert len(a) == 6 and all(0.5 <= kv <= 0.9 and kind == "constrained" for kv, kind in a)
    assert len({kv for kv, _ in a}) == 6  # uniform on the box, not the 3 grid values


def test_a_group_leaves_out_scenarios_without_the_field_and_a_name_is_an_error():
    plan = plan_sweep(SweepSettings(scenarios=("paper",), vary=(Vary.parse("controller.kv_min=0.9"),)))
    assert "paper-4.4-fixed" not in plan.scenarios and "paper-4.4-nlp" in plan.scenarios
    assert [n for n, _ in plan.skipped] == ["paper-4.4-fixed"]
    with pytest.raises(ValueError, match=r"^--vary controller.kv_min: controller kind 'fixed' has no option"):
        plan_sweep(SweepSettings(scenarios=("paper-4.4-fixed",), vary=(Vary.parse("controller.kv_min=0.9"),)))


def test_the_metrics_are_the_summary_s_scalars():
    _, summary = execute(load_spec("paper-4.4-nlp"))
    scalars = {k for k, v in summary.items() if isinstance(v, (int, float)) or v is None}
    assert set(METRICS) | SETTINGS_IN_SUMMARY == scalars


def test_best_settings_by_median_and_geometric_mean():
    def row(sc, point, kv, iae, viol=0):
        return {"scenario": sc, "point": point, "kv": kv, "iae": iae, "violations": viol}

    rows = [row("a", 0, 0.5, 2.0), row("a", 0, 0.5, 4.0), row("a", 0, 0.5, 9.0),  # median 4
            row("a", 1, 0.9, 3.0), row("a", 1, 0.9, 5.0), row("a", 1, 0.9, 1.0),  # median 3: best of a
            row("a", 2, 0.7, 0.1, viol=2),                                         # lower, but out of bounds
            row("b", 0, 0.5, 1.0), row("b", 1, 0.9, 2.0), row("b", 2, 0.7, 1.5)]
    best = best_settings(rows, ["kv"], "iae")
    per = {s["scenario"]: s for s in best["per_scenario"]}
    assert per["a"]["settings"] == {"kv": 0.9} and per["a"]["median"] == 3.0
    assert (per["a"]["min"], per["a"]["max"]) == (1.0, 5.0)
    assert per["b"]["settings"] == {"kv": 0.5}
    # geometric means of median / best: kv 0.5: sqrt(4/3 * 1/1); kv 0.9: sqrt(1 * 2/1); kv 0.7 violated
    ranked = [(o["settings"]["kv"], o["geomean_ratio"]) for o in best["overall"]]
    assert ranked[0][0] == 0.5 and ranked[0][1] == pytest.approx(math.sqrt(4 / 3))
    assert ranked[1][0] == 0.9 and ranked[1][1] == pytest.approx(math.sqrt(2.0))
    assert ranked[2][0] == 0.7 and best["overall"][2]["violations"] == 2


def test_interrupted_sweep_resumes_only_the_missing_tasks(tmp_path):
    out = tmp_path / "cut"
    cmd = [sys.executable, "-m", "boundtrack", "sweep", *ARGS, "--workers", "1", "--no-figures", "--out", str(out)]
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=default_signals)
    deadline = time.monotonic() + 120
    while len(_task_files(out) if (out / "tasks").is_dir() else ()) < 3:
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "boundtrack: interrupted" in err and "Traceback" not in err
    kept = _task_files(out)
    assert 3 <= len(kept) < 24
    assert not [p for p in out.rglob("*") if p.name.endswith((".tmp", ".partial"))]
    assert not (out / "sweep.csv").exists()

    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    m = re.search(r"sweep: 24 tasks \((\d+) resumed, (\d+) computed", done.stdout)
    assert m and (int(m[1]), int(m[2])) == (len(kept), 24 - len(kept))
    after = _task_files(out)
    assert len(after) == 24 and all(after[k] == ino for k, ino in kept.items())  # finished files untouched

    whole = tmp_path / "whole"
    assert main(["sweep", *ARGS, "--workers", "0", "--no-figures", "--out", str(whole)]) == 0
    assert _csv(out / "sweep.csv") == _csv(whole / "sweep.csv")


def test_outputs_csv_parquet_best_and_figures(tmp_path, capsys):
    out = tmp_path / "grid"
    assert main(["sweep", "--vary", "sample_time=0.1,0.2", "--vary", "controller.kv_min=0.7,0.9",
                 "--scenarios", "paper-4.4-nlp", "figure-eight", "--workers", "0", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "best by median iae" in text and "paper-4.4-nlp: sample_time=" in text and "samples/s" in text
    rows = _csv(out / "sweep.csv")
    assert len(rows) == 2 * 4
    assert list(rows[0])[:6] == ["run", "scenario", "point", "seed", "sample_time", "controller.kv_min"]
    assert {(r["sample_time"], r["controller.kv_min"]) for r in rows} == {("0.1", "0.7"), ("0.1", "0.9"),
                                                                          ("0.2", "0.7"), ("0.2", "0.9")}
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(out / "sweep.parquet").to_pylist()
    assert [r["iae"] for r in table] == [float(r["iae"]) for r in rows]
    assert "## Per scenario" in (out / "best.md").read_text()
    for m in ("iae", "cost", "error_after_convergence_max"):
        assert (out / "figures" / f"{m}.png").stat().st_size > 5000

    line = tmp_path / "line"
    assert main(["sweep", "--vary", "controller.kv_min=0.6,0.9", "--scenarios", "paper-4.4-nlp",
                 "--metric", "cost", "--workers", "0", "--out", str(line)]) == 0
    assert sorted(p.name for p in (line / "figures").iterdir()) == \
        ["cost.png", "error_after_convergence_max.png", "iae.png"]


def test_other_settings_refuse_to_resume(tmp_path, capsys):
    out = str(tmp_path / "s")
    base = ["sweep", "--scenarios", "paper-4.4-nlp", "--workers", "0", "--no-figures", "--out", out]
    assert main([*base, "--vary", "controller.kv_min=0.8"]) == 0
    capsys.readouterr()
    assert main([*base, "--vary", "controller.kv_min=0.9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "other settings" in err[0] and "--restart" in err[0]
    assert main([*base, "--vary", "controller.kv_min=0.9", "--restart"]) == 0
    assert _csv(tmp_path / "s" / "sweep.csv")[0]["controller.kv_min"] == "0.9"


@pytest.mark.parametrize("vary, message", [
    ("controller.kv_mn=0.5,0.9", "--vary controller.kv_mn: not an option of controller kind 'constrained'"),
    ("kv_min=0.5", "--vary kv_min: unknown key"),
    ("controller.kv_min", "--vary: expected FIELD=VALUES"),
    ("controller.kv_min=0.5:0.9", "--vary controller.kv_min: expected a:b:n"),
    ("controller.kv_min=0.5:0.9:0", "--vary controller.kv_min: expected a:b:n"),
    ("controller.kv_min=1.5", "--vary controller.kv_min: must be <= 1, got 1.5"),
    ("controller.kind=lqr", "--vary controller.kind: expected one of constrained"),
    ("sample_time=0,0.1", "--vary sample_time: must be > 0"),
    # A reference that asks more than the limits is tracked with bounded commands; [run] strict_reference refuses it.
    ("limits.v_max=0.1 --set run.strict_reference=true", "--vary limits.v_max=0.1: reference: needs |V| = 0.3 m/s"),
])
def test_bad_vary_is_one_line_and_exit_2_before_any_work(tmp_path, capsys, vary, message):
    out = tmp_path / "x"
    vary, *more = vary.split(" ")
    code = main(["sweep", "--vary", vary, *more, "--scenarios", "paper-4.4-nlp", "--workers", "0", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert err.startswith(f"boundtrack: error: {message}"), err
    assert not out.exists()


def test_bad_options_name_themselves(tmp_path, capsys):
    for argv, message in ((["--seeds", "0"], "--seeds"), (["--sample", "3"], "--sample: needs"),
                          (["--workers", "-2"], "--workers"), (["--scenarios", "nowhere"], "--scenarios"),
                          (["--set", "plant.kind=tank"], "--set plant.kind")):
        args = ["sweep", "--scenarios", "paper-4.4-nlp", "--out", str(tmp_path / "x"), *argv]
        assert main(args) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"boundtrack: error: {message}") and len(err.strip().splitlines()) == 1, err


def test_run_sweep_from_python_matches_execute(tmp_path):
    settings = SweepSettings(scenarios=("paper-4.1-line-circle",), vary=(Vary.parse("controller.kw_min=0.5,0.94"),),
                             figures=False)
    with Executor(workers=0) as ex:
        out = run_sweep(tmp_path / "p", settings, executor=ex)
    for row in out.rows:
        _, s = execute(with_changes(load_spec("paper-4.1-line-circle"), {("controller", "kw_min"):
                                                                         row["controller.kw_min"]}))
        assert {k: row[k] for k in METRICS if k not in WALL_CLOCK} == \
            {k: s[k] for k in METRICS if k not in WALL_CLOCK}


def test_prepare_sees_the_plan_before_any_task_and_knows_if_it_is_batched(tmp_path):
    """``run_sweep(prepare=...)`` gets the validated plan before the first task runs (the CLI compiles the
    kernels there, once); ``plan.batched`` is whether a run goes through the batched engine."""
    seen: list[tuple[bool, list[str]]] = []
    for batched in (True, False):
        out = tmp_path / str(batched)

        def prepare(plan, out=out) -> None:
            seen.append((plan.batched, sorted(p.name for p in out.rglob("*.json"))))

        settings = SweepSettings(scenarios=("paper-4.1-line-circle",), vary=(Vary.parse("controller.kw_min=0.5"),),
                                 figures=False, batched=batched)
        with Executor(workers=0) as ex:
            run_sweep(out, settings, executor=ex, prepare=prepare)
        assert list((out / "tasks").glob("*.json"))  # the tasks ran after it
    assert seen == [(True, []), (False, [])]


def test_parquet_keeps_types_and_writes_mixed_columns_as_text():
    pa = pytest.importorskip("pyarrow")
    import io

    import pyarrow.parquet as pq

    from boundtrack.experiments.sweep import parquet_bytes

    rows = [{"run": 0, "start": "reference", "iae": 1.5, "convergence_time": None},
            {"run": 1, "start": [0.0, 1.0, 0.5], "iae": 0.1 + 0.2, "convergence_time": 3.0}]
    table = pq.read_table(io.BytesIO(parquet_bytes(rows)))
    assert table.schema.field("iae").type == pa.float64() and table.schema.field("run").type == pa.int64()
    assert table.column("iae").to_pylist() == [1.5, 0.1 + 0.2]  # exact
    assert table.column("convergence_time").to_pylist() == [None, 3.0]
    assert table.column("start").to_pylist() == ["reference", "[0.0, 1.0, 0.5]"]


# --- a cache never trusted blindly ------------------------------------------------------------------------
#: 1 scenario x 2 settings x 2 seeds with the Gaussian disturbance, one run per task: 4 tasks whose results all
#: differ (each run has its own seed), so a file swapped between two tasks is a wrong value, not the same one.
TAMPER_ARGS = ["sweep", "--vary", "controller.kv_min=0.6,0.9", "--scenarios", "paper-4.4-nlp", "--set",
               "disturbance.kind=gaussian", "--seeds", "2", "--chunk", "1", "--workers", "0", "--no-figures"]


def _edit_result(change):
    """Rewrite a task file's result through ``change(result)``, keeping its (now stale) digest."""
    def edit(path, folder):
        data = json.loads(path.read_text())
        change(data["result"])
        path.write_text(json.dumps(data))
    return edit


def _forged(change):
    """Change the result and compute a matching digest: only the shape check can catch it."""
    def edit(path, folder):
        data = json.loads(path.read_text())
        change(data["result"])
        data["digest"] = task_digest(data["definition"], data["key"], data["result"])
        path.write_text(json.dumps(data))
    return edit


def _swap(path, folder):
    other = folder / "chunk-00001.json"
    path.write_text(other.read_text())


TAMPERS = {
    "value-changed": (_edit_result(lambda r: r[0].update(iae=99.5)), "does not match its digest"),
    "nan": (_edit_result(lambda r: r[0].update(iae=math.nan)), "does not match its digest"),
    "empty-object": (lambda p, f: p.write_text("{}"), "not a task file"),
    "key-removed": (_edit_result(lambda r: r[0].pop("iae")), "does not match its digest"),
    "key-removed-digest-forged": (_forged(lambda r: r[0].pop("iae")), "unexpected result (run 0: no iae)"),
    "runs-missing-digest-forged": (_forged(lambda r: r.clear()), "expected the metrics of 1 runs, got 0"),
    "truncated": (lambda p, f: p.write_text(p.read_text()[: len(p.read_text()) // 2]), "not valid JSON"),
    "swapped": (_swap, "holds the result of task 'chunk-00001', not of 'chunk-00000'"),
    "bare-result": (lambda p, f: p.write_text(json.dumps(json.loads(p.read_text())["result"])), "not a task file"),
    "binary": (lambda p, f: p.write_bytes(b"\xff\xfe\x00garbage"), "cannot be read"),
}


@pytest.fixture(scope="module")
def clean_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean") / "sweep"
    assert main([*TAMPER_ARGS, "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("how", sorted(TAMPERS))
def test_a_damaged_or_tampered_task_file_is_recomputed_never_used(tmp_path, clean_sweep, capsys, how):
    import shutil

    edit, why = TAMPERS[how]
    out = tmp_path / "sweep"
    shutil.copytree(clean_sweep, out)
    target = out / "tasks" / "chunk-00000.json"
    edit(target, out / "tasks")
    (out / "sweep.csv").unlink()
    capsys.readouterr()
    assert main([*TAMPER_ARGS, "--out", str(out)]) == 0
    cap = capsys.readouterr()
    notes = [ln for ln in cap.err.splitlines() if "chunk-" in ln]
    assert notes == [f"boundtrack: note: {target}: {notes[0].split(': ', 3)[3]}"] if notes else False, cap.err
    assert why in notes[0] and notes[0].endswith("computing the task again"), notes[0]
    assert "sweep: 4 tasks (3 resumed, 1 task file(s) discarded, 1 computed" in cap.out, cap.out
    assert _csv(out / "sweep.csv") == _csv(clean_sweep / "sweep.csv")  # the clean run's values, every one
    def result(path):
        data = json.loads(path.read_text())
        assert data["digest"] == task_digest(data["definition"], data["key"], data["result"])
        return [{k: v for k, v in m.items() if k not in WALL_CLOCK} for m in data["result"]]
    assert result(target) == result(clean_sweep / "tasks" / target.name)  # rewritten with a true digest

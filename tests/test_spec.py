"""The run specification: each kind's own options, errors naming the field or option, reruns bit for bit."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from boundtrack.cli.main import main
from boundtrack.core.params import DEFAULT_GAINS
from boundtrack.sim.loop import COLUMNS
from boundtrack.spec import AXES, RunSpec, json_schema, load_spec, scenario_names, spec_from_dict, spec_to_json

BASE = {"reference": {"kind": "square"}}
SCHEMA = Path(__file__).resolve().parents[1] / "docs" / "spec.schema.json"

# (axis, kind, option of another kind of that axis that this kind does not have)
FOREIGN = [(axis, m.kind_name(), opt) for axis, models in AXES.items() for m in models
           for other in models for opt in other.options() if opt not in m.options()]


@pytest.mark.parametrize(("axis", "kind", "option"), FOREIGN)
def test_an_option_of_another_kind_is_an_error_naming_it(axis: str, kind: str, option: str) -> None:
    required = {"segments": [[0.3, 0.0, 5.0]], "path": "x.csv", "seed": 1}
    model = next(m for m in AXES[axis] if m.kind_name() == kind)
    section = {"kind": kind, option: 1.0,
               **{k: required[k] for k, f in model.model_fields.items() if f.is_required()}}
    data = {**BASE, axis: section}
    with pytest.raises(ValueError, match=rf"^f\.toml: {axis}\.{option}: not an option of {axis} kind '{kind}'"):
        spec_from_dict(data, source="f.toml")


def test_unknown_top_level_and_section_keys_are_named() -> None:
    with pytest.raises(ValueError, match=r"^s: wibble: unknown key \(known: name, "):
        spec_from_dict({**BASE, "wibble": 1}, source="s")
    with pytest.raises(ValueError, match=r"^s: limits\.a: unknown key \(known: v_max, w_max, a_max"):
        spec_from_dict({**BASE, "limits": {"a": 1}}, source="s")
    with pytest.raises(ValueError, match=r"^s: controller\.kind: expected one of constrained, fixed, kanayama"):
        spec_from_dict({**BASE, "controller": {"kind": "lqr"}}, source="s")


def test_gain_defaults_come_from_the_one_place() -> None:
    c = RunSpec.model_validate(BASE).controller
    assert (c.kv_min, c.kw_min, c.kv_max, c.kw_max) == (DEFAULT_GAINS.kv_min, DEFAULT_GAINS.kw_min,
                                                          DEFAULT_GAINS.kv_max, DEFAULT_GAINS.kw_max)
    assert (DEFAULT_GAINS.kv_min, DEFAULT_GAINS.kw_min) == (0.92, 0.94)  # Source: paper, Eqs. 23-24


@pytest.mark.parametrize("name", scenario_names())
def test_every_shipped_scenario_round_trips_through_json(name: str) -> None:
    spec = load_spec(name)
    again = spec_from_dict(json.loads(json.dumps(spec_to_json(spec))))
    assert again == spec


finite = st.floats(-50, 50, allow_nan=False)
positive = st.floats(0.01, 5.0)


@given(t0=st.floats(0.01, 0.5), vmax=positive, wmax=positive, kv=st.floats(0.0, 1.0), seed=st.integers(0, 2**32),
       start=st.tuples(finite, finite, finite), kind=st.sampled_from(["constrained", "fixed", "kanayama"]))
def test_valid_specs_round_trip_and_keep_their_values(t0, vmax, wmax, kv, seed, start, kind) -> None:
    ctl = {"kind": kind, **({"kv_min": kv} if kind == "constrained" else {"kv": kv} if kind == "fixed" else {})}
    spec = spec_from_dict({**BASE, "sample_time": t0, "seed": seed, "start": list(start),
                           "limits": {"v_max": vmax, "w_max": wmax}, "controller": ctl})
    again = spec_from_dict(json.loads(json.dumps(spec_to_json(spec))))
    assert again == spec
    assert (again.sample_time, again.seed, again.start) == (t0, seed, start)
    assert again.limits.v_max == vmax and again.controller.kind == kind


def _run(argv: list[str], capsys) -> tuple[int, str]:
    rc = main(argv)
    return rc, capsys.readouterr().err


def test_cli_option_of_another_kind_is_refused(tmp_path: Path, capsys) -> None:
    rc, err = _run(["run", "paper-4.4-nlp", "--kv", "0.5", "--out", str(tmp_path)], capsys)
    assert rc == 2
    assert err.startswith("boundtrack: error: --kv: not an option of controller kind 'constrained'")
    assert err.count("\n") == 1 and not any(tmp_path.iterdir())
    rc, err = _run(["run", "paper-4.4-nlp", "--set", "reference.side=3", "--out", str(tmp_path)], capsys)
    assert rc == 2 and "--set reference.side: not an option of reference kind 'segments'" in err


def test_error_names_the_option_that_set_the_field(tmp_path: Path, capsys) -> None:
    # With --controller and --set controller.<option> both given, a bad option value is the --set's fault.
    rc, err = _run(["run", "paper-4.4-nlp", "--controller", "nmpc", "--set", "controller.horizon=abc",
                    "--out", str(tmp_path)], capsys)
    assert rc == 2 and err == "boundtrack: error: --set controller.horizon: expected an integer, got 'abc'\n"
    rc, err = _run(["run", "paper-4.4-nlp", "--controller", "mppi", "--set", "controller.batch_size=-3",
                    "--out", str(tmp_path)], capsys)
    assert rc == 2 and err.startswith("boundtrack: error: --set controller.batch_size: must be >= 1")
    rc, err = _run(["run", "paper-4.4-nlp", "--controller", "nmpc", "--set", "controller.nosuch=1",
                    "--out", str(tmp_path)], capsys)
    assert rc == 2 and err.startswith("boundtrack: error: --set controller.nosuch: not an option of controller")
    assert not any(tmp_path.iterdir())


def test_toml_option_of_another_kind_is_refused(tmp_path: Path, capsys) -> None:
    f = tmp_path / "s.toml"
    f.write_text('[reference]\nkind = "segments"\nsegments = [[0.3, 0.0, 5.0]]\nside = 4\n')
    rc, err = _run(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "reference.side: not an option of reference kind 'segments'" in err
    f.write_text('[reference]\nkind = "square"\n[controller]\nkind = "constrained"\nkv = 0.5\n')
    rc, err = _run(["run", str(f), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "controller.kv: not an option of controller kind 'constrained'" in err


def _columns(folder: Path) -> dict[str, list[str]]:
    with (folder / "timeseries.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    return {c: [r[c] for r in rows] for c in COLUMNS if c != "solve_time_us"}


def test_summary_json_reruns_a_seeded_run_bit_for_bit(tmp_path: Path, capsys) -> None:
    f = tmp_path / "noisy.toml"
    f.write_text('name = "noisy"\nseed = 7\n[reference]\nkind = "figure-eight"\nlaps = 0.3\n'
                 '[disturbance]\nkind = "gaussian"\nsigma_v = 0.05\n')
    assert main(["run", str(f), "--out", str(tmp_path / "a"), "--no-figures"]) == 0
    summary = tmp_path / "a" / "noisy" / "summary.json"
    assert json.loads(summary.read_text())["spec"]["seed"] == 7
    assert main(["run", str(summary), "--out", str(tmp_path / "b"), "--no-figures"]) == 0
    assert main(["run", str(f), "--seed", "8", "--out", str(tmp_path / "c"), "--no-figures"]) == 0
    a, b, c = (_columns(tmp_path / d / "noisy") for d in "abc")
    assert a == b  # every logged value, to the last digit (the wall-clock column excepted)
    assert a["x"] != c["x"]  # and the seed matters


def test_spec_command_prints_the_resolved_spec_and_the_schema(capsys) -> None:
    assert main(["spec", "paper-4.4-fixed"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["controller"] == {"kind": "fixed", "kv": 0.94, "kw": 0.94, "heading_lookahead": "predict",
                                  "limit_mode": "none", "smoother": False}
    assert main(["spec", "--schema"]) == 0
    assert json.loads(capsys.readouterr().out)["title"] == "boundtrack run specification"
    assert main(["spec", "--schema", "paper-4.4-fixed"]) == 2  # one schema for every run: a name is a mistake
    out = capsys.readouterr()
    assert out.out == "" and out.err == "boundtrack: error: --schema: takes no SCENARIO|FILE, got 'paper-4.4-fixed'\n"


def test_the_documented_schema_is_the_generated_one() -> None:
    # docs/spec.schema.json is regenerated by `boundtrack spec --schema > docs/spec.schema.json`.
    assert json.loads(SCHEMA.read_text()) == json_schema()


def test_docs_list_every_kind_and_option_with_its_default() -> None:
    text = (Path(__file__).resolve().parents[1] / "docs" / "spec.md").read_text()
    rows = {tuple(c.strip().strip("`") for c in line.strip("|").split("|")[:3])
            for line in text.splitlines() if line.startswith("| `[")}
    for axis, models in AXES.items():
        for m in models:
            for opt in m.options() or ["(none)"]:
                kind = ", ".join(m.kind_names())
                assert (f"[{axis}]", kind, opt) in rows, (axis, kind, opt)

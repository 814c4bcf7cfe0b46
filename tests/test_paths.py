"""Paths are checked before any work: every file error is one line on stderr that names the
option and the path, exit 2, and no output folder is created."""

from __future__ import annotations

from pathlib import Path

import pytest

from boundtrack.cli.main import main

WALLED = "walls = [[-12, -4, 4, -4], [4, -4, 4, 8], [4, 8, -12, 8], [-12, 8, -12, -4]]\n"


def _fails(argv: list[str], capsys, *needles: str) -> str:
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2, (rc, err)
    assert err.startswith("boundtrack: error: ") and err.count("\n") == 1, err  # one line, no progress bar
    assert "Traceback" not in err and "[Errno" not in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


@pytest.mark.parametrize("argv", [
    ["run", "paper-4.4-nlp", "--no-figures"],
    ["reproduce", "--no-figures"],
    ["compare", "--quick", "--no-figures"],
    ["reach", "--time-limit", "1"],
    ["reach-campaign", "--episodes", "1", "--time-limit", "1"],
])
def test_out_below_a_file_fails_at_once(argv: list[str], tmp_path: Path, capsys) -> None:
    # Before the fix compare computed everything and then failed with "[Errno 17] File exists". The error now
    # comes before any work: one line, no progress bar on stderr (asserted in _fails), nothing created.
    f = tmp_path / "some-file"
    f.write_text("keep\n")
    _fails([*argv, "--out", str(f / "x")], capsys, "--out", f"cannot create {f / 'x'}", f"{f} is a file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["some-file"] and f.read_text() == "keep\n"


@pytest.mark.parametrize("argv", [["reproduce"], ["compare", "--quick"], ["reach-campaign", "--episodes", "1"]])
def test_out_that_is_a_file_is_refused(argv: list[str], tmp_path: Path, capsys) -> None:
    f = tmp_path / "results"
    f.write_text("keep\n")
    _fails([*argv, "--out", str(f)], capsys, f"--out: {f} is a file, expected a folder")
    assert f.read_text() == "keep\n"


@pytest.mark.parametrize(("argv", "marker"), [
    (["reproduce"], "claims.json"), (["compare", "--quick"], "comparison.csv"),
    (["reach-campaign", "--episodes", "1"], "episodes.csv"),
])
def test_a_foreign_folder_is_not_replaced(argv: list[str], marker: str, tmp_path: Path, capsys) -> None:
    # These commands replace --out whole; a non-empty folder they did not write is refused, never deleted.
    d = tmp_path / "mine"
    d.mkdir()
    (d / "thesis.tex").write_text("precious\n")
    _fails([*argv, "--out", str(d)], capsys, f"--out: {d} is not empty and has no {marker}")
    assert (d / "thesis.tex").read_text() == "precious\n" and len(list(tmp_path.iterdir())) == 1


def test_run_into_a_foreign_folder_of_the_same_name_is_refused(tmp_path: Path, capsys) -> None:
    (tmp_path / "paper-4.4-nlp").mkdir()
    (tmp_path / "paper-4.4-nlp" / "notes.txt").write_text("mine\n")
    _fails(["run", "paper-4.4-nlp", "--out", str(tmp_path)], capsys, "has no summary.json")
    assert (tmp_path / "paper-4.4-nlp" / "notes.txt").read_text() == "mine\n"


def test_a_directory_given_as_the_csv_says_so(tmp_path: Path, capsys) -> None:
    (tmp_path / "path.csv").mkdir()
    _fails(["run", "--reference", str(tmp_path / "path.csv"), "--out", str(tmp_path / "o")], capsys,
           f"--reference: {tmp_path / 'path.csv'} is a directory, expected a file")
    assert not (tmp_path / "o").exists()


def test_missing_csv_and_scenario_files_name_the_option(tmp_path: Path, capsys) -> None:
    _fails(["run", "--reference", str(tmp_path / "none.csv"), "--out", str(tmp_path / "o")], capsys,
           f"--reference: {tmp_path / 'none.csv'}: no such file")
    (tmp_path / "dir.toml").mkdir()
    _fails(["run", str(tmp_path / "dir.toml"), "--out", str(tmp_path / "o")], capsys,
           f"SCENARIO: {tmp_path / 'dir.toml'} is a directory")
    assert not (tmp_path / "o").exists()


def test_bad_csv_content_names_the_option_and_the_file(tmp_path: Path, capsys) -> None:
    f = tmp_path / "p.csv"
    f.write_text("t,x,y\n0,0,0\n1,abc,0\n")
    _fails(["run", "--reference", str(f), "--out", str(tmp_path / "o")], capsys,
           f"--reference: {f}: row 3, column x: not a number")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", [["reach"], ["reach-campaign", "--episodes", "1"]])
def test_world_file_errors_name_the_option_and_the_file(command: list[str], tmp_path: Path, capsys) -> None:
    out = tmp_path / "o"
    bad_bytes = tmp_path / "latin1.toml"
    bad_bytes.write_bytes(WALLED.encode() + "# caf\xe9\n".encode("latin-1"))
    _fails([*command, "--world", str(bad_bytes), "--out", str(out)], capsys, f"--world: {bad_bytes}: not UTF-8")
    (tmp_path / "w.toml").mkdir()
    _fails([*command, "--world", str(tmp_path / "w.toml"), "--out", str(out)], capsys,
           f"--world: {tmp_path / 'w.toml'} is a directory")
    _fails([*command, "--world", str(tmp_path / "none.toml"), "--out", str(out)], capsys,
           f"--world: {tmp_path / 'none.toml'}: no such file")
    assert not out.exists()


def test_world_with_the_agent_outside_the_arena_is_refused(tmp_path: Path, capsys) -> None:
    # Before the fix this ran and exited 0: the agent started outside the box it is meant to walk in.
    f = tmp_path / "far.toml"
    f.write_text(WALLED + "agent_start = [30, 2]\n")
    _fails(["reach", "--world", str(f), "--out", str(tmp_path / "o")], capsys,
           f"--world: {f}: agent_start: [30.0, 2.0] is outside the arena [-12.0, 4.0, -4.0, 8.0]")
    assert not (tmp_path / "o").exists()


#: Every output option of every command, with the arguments it needs; ``{gone}`` is a folder that does not exist.
OUTPUTS = [
    (["run", "paper-4.4-nlp", "--no-figures", "--out", "{gone}/x"], "--out", None),
    (["run", "paper-4.4-nlp", "--no-figures", "--out", "{tmp}/o", "--bag", "{gone}/x.mcap"], "--bag", "rosbags"),
    (["reproduce", "--no-figures", "--out", "{gone}/x"], "--out", None),
    (["compare", "--quick", "--no-figures", "--out", "{gone}/x"], "--out", None),
    (["compare", "--quick", "--no-figures", "--out", "{tmp}/o", "--optimal-cache", "{gone}/x"], "--optimal-cache",
     None),
    (["sweep", "--scenarios", "paper-4.4-nlp", "--out", "{gone}/x"], "--out", None),
    (["reach", "--time-limit", "1", "--out", "{gone}/x"], "--out", None),
    (["reach", "--time-limit", "1", "--out", "{tmp}/o", "--bag", "{gone}/x.mcap"], "--bag", "rosbags"),
    (["reach-campaign", "--episodes", "1", "--out", "{gone}/x"], "--out", None),
    (["export", "{tmp}", "--to", "{gone}/x.mcap"], "--to", "rosbags"),
    (["export", "{tmp}", "--to", "{gone}/x_bag"], "--to", "rosbags"),
]


@pytest.mark.parametrize(("argv", "option", "extra"), OUTPUTS, ids=[" ".join(a[:1] + [o]) + f"-{i}"
                                                                   for i, (a, o, _) in enumerate(OUTPUTS)])
def test_a_missing_parent_folder_is_an_error_never_created(argv: list[str], option: str, extra: str | None,
                                                          tmp_path: Path, capsys) -> None:
    # `export --to /missing/dir/x.mcap` used to create /missing/dir. An output's folder may be created, its
    # parent must exist: a typo in a path never makes a tree of folders.
    if extra is not None:
        pytest.importorskip(extra)
    gone = tmp_path / "missing" / "dir"
    args = [a.replace("{gone}", str(gone)).replace("{tmp}", str(tmp_path)) for a in argv]
    _fails(args, capsys, f"{option}: cannot create {gone}/x", f"{gone} does not exist")
    assert not (tmp_path / "missing").exists() and not (tmp_path / "o").exists()


def test_the_default_results_folder_is_created(tmp_path: Path, capsys, monkeypatch) -> None:
    # The one exception: results/ in the current folder, home of every default --out.
    monkeypatch.chdir(tmp_path)
    assert main(["run", "paper-4.4-nlp", "--no-figures"]) == 0
    assert (tmp_path / "results" / "paper-4.4-nlp" / "summary.json").is_file()
    assert main(["sweep", "--scenarios", "paper-4.4-nlp", "--workers", "0", "--no-figures"]) == 0
    assert (tmp_path / "results" / "sweep" / "sweep.csv").is_file()
    capsys.readouterr()

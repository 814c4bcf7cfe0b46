"""Ctrl-C and SIGTERM on a real ``boundtrack`` subprocess: a command interrupted while it works
stops promptly with exit code 130 (SIGINT) or 143 (SIGTERM), leaves no temporary folder, and its previous output
is byte for byte what it was."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from boundtrack.cli.interrupt import Terminated, stop_on_signals
from boundtrack.cli.main import main
from boundtrack.io.atomic import staged_dir
from conftest import default_signals

#: A liveness bound, not a timing measurement: a stopped command is done in well under a second; the margin is
#: for a loaded CI machine (2 cores shared by many jobs).
STOP_WITHIN = 15.0
#: Longest wait for the command to reach the point where it is interrupted (it imports numpy, numba, ...).
START_WITHIN = 180.0
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


_default_signals = default_signals


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def staging(final: Path) -> list[Path]:
    return sorted(final.parent.glob(f".{final.name}.*"))


def signal_when(argv: list[str], sig: int, ready: Callable[[], bool]) -> tuple[int, str]:
    """Start ``boundtrack argv``, wait until ``ready()``, send ``sig``; return the exit code and stderr once it
    has stopped."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "boundtrack", *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=env, preexec_fn=_default_signals, text=True)
    try:
        deadline = time.monotonic() + START_WITHIN
        while not ready():
            assert proc.poll() is None, f"ended before it could be interrupted: {proc.communicate()[1]}"
            assert time.monotonic() < deadline, "never got to the point of the interruption"
            time.sleep(0.01)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=STOP_WITHIN)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, err


def interrupt(argv: list[str], final: Path, sig: int, ready: Callable[[Path], bool]) -> tuple[int, str]:
    """:func:`signal_when` its staging folder for ``final`` exists and ``ready(staging)``."""

    def staged() -> bool:
        tmp = [p for p in staging(final) if p.name.endswith(".partial")]
        return bool(tmp) and ready(tmp[0])

    return signal_when(argv, sig, staged)


def check_stopped(rc: int, err: str, sig: int, final: Path, before: dict[str, bytes]) -> None:
    assert rc == CODES[sig], err
    assert ("SIGINT" if sig == signal.SIGINT else "SIGTERM") in err.splitlines()[-1]
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert staging(final) == []  # no .partial, no .old-<pid>
    assert snapshot(final) == before


def test_staged_dir_replaces_whole_or_leaves_the_old_folder(tmp_path: Path) -> None:
    final = tmp_path / "out"
    final.mkdir()
    (final / "old.txt").write_text("old\n")
    with pytest.raises(KeyboardInterrupt), staged_dir(final) as tmp:
        (tmp / "new.txt").write_text("half\n")
        raise KeyboardInterrupt
    assert snapshot(final) == {"old.txt": b"old\n"} and staging(final) == []
    with staged_dir(final) as tmp:
        (tmp / "new.txt").write_text("new\n")
    assert snapshot(final) == {"new.txt": b"new\n"} and staging(final) == []


def test_a_signal_dropped_by_a_finaliser_is_sent_again(capsys) -> None:
    # Python may run the handler inside a finaliser, where the exception is dropped; the signal is sent again
    # until the exception reaches the command, and the dropped copy is not reported.
    class Finaliser:
        def __del__(self) -> None:
            os.kill(os.getpid(), signal.SIGTERM)
            t = time.monotonic()
            while time.monotonic() - t < 0.2:  # the handler runs here and its exception is dropped
                pass

    reached = False
    with stop_on_signals() as done, pytest.raises(Terminated):
        try:
            obj = Finaliser()
            del obj
            reached = True
            deadline = time.monotonic() + STOP_WITHIN
            while time.monotonic() < deadline:  # the re-sent signal raises here
                pass
        finally:
            done()
    assert reached and "Exception ignored" not in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # restored


@pytest.fixture(scope="module")
def old_reproduce(tmp_path_factory) -> tuple[Path, dict[str, bytes]]:
    """A previous, complete ``reproduce`` output (without figures, to keep the test short)."""
    out = tmp_path_factory.mktemp("reproduce") / "results"
    assert main(["reproduce", "--out", str(out), "--no-figures"]) == 0
    return out, snapshot(out)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_reproduce_keeps_the_previous_results(sig: int, old_reproduce, capsys) -> None:
    out, before = old_reproduce
    # Interrupted once the first new run folder is written inside the staging folder: the situation that used to
    # leave one new run folder beside the old report.md.
    rc, err = interrupt(["reproduce", "--out", str(out)], out, sig,
                        ready=lambda tmp: any(p.is_dir() and not p.name.startswith(".") for p in tmp.iterdir()))
    check_stopped(rc, err, sig, out, before)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_run_keeps_the_previous_run_folder(sig: int, tmp_path: Path, capsys) -> None:
    short, long = tmp_path / "short.csv", tmp_path / "long.csv"
    short.write_text("t,x,y\n0,0,0\n10,3,0\n")
    long.write_text("t,x,y\n0,0,0\n20000,6000,0\n")  # 200,001 samples at T0 = 0.1 s: seconds of work
    out = tmp_path / "results"
    assert main(["run", "--reference", str(short), "--name", "job", "--out", str(out), "--no-figures"]) == 0
    before = snapshot(out / "job")
    rc, err = interrupt(["run", "--reference", str(long), "--name", "job", "--out", str(out), "--no-figures"],
                        out / "job", sig, ready=lambda tmp: True)
    check_stopped(rc, err, sig, out / "job", before)
    assert sorted(p.name for p in out.iterdir()) == ["job"]


@pytest.fixture(scope="module")
def old_compare(tmp_path_factory) -> tuple[Path, dict[str, bytes]]:
    """A previous, complete (small) ``compare`` output."""
    out = tmp_path_factory.mktemp("compare") / "compare"
    assert main(["compare", "--quick", "--no-figures", "--scenarios", "paper-4.1-line-circle", "--controllers",
                 "boundtrack", "--plant", "arc", "--disturbance", "none", "--out", str(out)]) == 0
    return out, snapshot(out)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_compare_keeps_the_previous_comparison(sig: int, old_compare, capsys) -> None:
    # compare keeps each finished task in DIR/tasks as it finishes (so a rerun resumes); its results are
    # replaced, each file atomically, only at the end. Interrupted after its first new task: the previous
    # results stay as they were, and no temporary file is left anywhere in the folder.
    out, before = old_compare
    results = {k: v for k, v in before.items() if not k.startswith("tasks/")}
    started = time.time_ns()

    def new_tasks() -> bool:
        # Two finished tasks: the worker pool is up (a signal while it is still spawning is a known race that
        # can make a half-started worker print a traceback; the outputs are right either way).
        try:
            return sum(p.stat().st_mtime_ns >= started for p in (out / "tasks").glob("*.json")) >= 2
        except FileNotFoundError:  # a task file replaced while we look
            return False

    rc, err = signal_when(["compare", "--quick", "--restart", "--workers", "1", "--out", str(out)], sig, new_tasks)
    assert rc == CODES[sig], err
    assert "Traceback" not in err, err
    now = snapshot(out)
    assert {k: v for k, v in now.items() if not k.startswith("tasks/")} == results
    assert not [k for k in now if ".partial" in k or k.endswith(".tmp")] and staging(out) == []


def _catches_sigterm(pid: int) -> bool:
    """True once the process has a SIGTERM handler (the ``SigCgt`` mask of /proc/PID/status): the command's own
    handlers are in, and it is still importing numpy, scipy, numba (they come after)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    caught = int(next(ln.split()[1] for ln in text.splitlines() if ln.startswith("SigCgt:")), 16)
    return bool(caught & (1 << (signal.SIGTERM - 1)))


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="reads the signal mask in /proc")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_in_the_first_instant_is_one_line_and_the_exit_code(sig: int, tmp_path: Path) -> None:
    # Sent the moment the handlers are in: before the parser, numpy or any scenario is loaded. It used to be a
    # KeyboardInterrupt traceback (SIGINT) or a silent -15 (SIGTERM).
    out = tmp_path / "sweep"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "boundtrack", "sweep", "--scenarios", "paper-4.4-nlp",
                             "--workers", "0", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env, preexec_fn=_default_signals, text=True)
    try:
        deadline = time.monotonic() + START_WITHIN
        while not _catches_sigterm(proc.pid):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
        proc.send_signal(sig)
        stdout, err = proc.communicate(timeout=STOP_WITHIN)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == CODES[sig], err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("boundtrack: ") and \
        ("SIGINT" if sig == signal.SIGINT else "SIGTERM") in lines[0], err
    assert stdout == "" and not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("when", ["pool-starting", "mid-run"])
def test_ctrl_c_to_the_whole_process_group_during_a_sweep_is_one_line(when: str, tmp_path: Path) -> None:
    # A terminal's Ctrl-C reaches the parent and its worker processes at once; a worker that is still starting
    # (importing) used to print a part of its KeyboardInterrupt traceback into the user's terminal.
    out = tmp_path / "sweep"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    argv = ["sweep", "--vary", "controller.kv_min=0.5:0.95:6", "--scenarios", "paper-4.4-nlp", "paper-4.1-square",
            "--seeds", "4", "--set", "disturbance.kind=gaussian", "--chunk", "1", "--workers", "2", "--no-figures",
            "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "boundtrack", *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=env, preexec_fn=_default_signals, text=True,
                            start_new_session=True)

    def ready() -> bool:
        tasks = out / "tasks"
        if when == "pool-starting":
            return (tasks / "definition.json").is_file()
        return len(list(tasks.glob("chunk-*.json"))) >= 2 if tasks.is_dir() else False

    try:
        deadline = time.monotonic() + START_WITHIN
        while not ready():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=STOP_WITHIN)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["boundtrack: interrupted (SIGINT); previous outputs kept"], err
    assert not (out / "sweep.csv").exists()
    assert not [p for p in out.rglob("*") if p.name.endswith((".tmp", ".partial"))]


def test_the_command_s_module_loads_no_heavy_library_so_its_handlers_come_first() -> None:
    # main() installs the handlers on its first line; everything imported before that must be light, or a
    # signal during those imports is Python's default (a traceback, or a silent -15).
    code = ("import sys, boundtrack.cli.main; "
            "print(sorted(m for m in ('numpy', 'scipy', 'numba', 'pydantic', 'matplotlib') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=START_WITHIN)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stdout + done.stderr

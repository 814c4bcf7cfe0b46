"""The first run on a machine: the solver's compile is announced once, only when numba's cache lacks the kernel."""

from __future__ import annotations

import importlib.util
import io
import sys
import warnings
from pathlib import Path

import pytest

from boundtrack.cli import firstrun

numba = pytest.importorskip("numba")


def _module(tmp_path: Path, name: str):
    src = tmp_path / f"{name}.py"
    src.write_text("def twice(x):\n    return 2.0 * x\n")
    spec = importlib.util.spec_from_file_location(name, src)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_cached_reads_numbas_own_index(tmp_path: Path, monkeypatch) -> None:
    # A function numba has never compiled here is not cached; once compiled with cache=True it is, for the same
    # cache folder, and not for another (a fresh machine).
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "cache"))
    mod = _module(tmp_path, "bt_firstrun_probe")
    try:
        assert firstrun.cached(mod.twice) is False
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert numba.njit("float64(float64)", cache=True)(mod.twice)(2.0) == 4.0
        assert firstrun.cached(mod.twice) is True
        monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "elsewhere"))
        assert firstrun.cached(mod.twice) is False
    finally:
        del sys.modules["bt_firstrun_probe"]


def test_cached_is_unknown_for_what_numba_cannot_cache() -> None:
    assert firstrun.cached(len) is None  # a builtin has no source: numba cannot say


@pytest.mark.parametrize("hit, said", [(True, ""), (False, firstrun.COMPILING)])
def test_the_compile_is_said_once_and_only_on_a_cache_miss(monkeypatch, hit: bool, said: str) -> None:
    monkeypatch.setattr(firstrun, "cached", lambda fn: hit)
    out = io.StringIO()
    firstrun.prepare_solver(out)
    text = out.getvalue()
    if not said:
        assert text == ""
    else:  # one line: what happens, then the seconds it took
        assert text.startswith(said) and text.count("\n") == 1 and text.rstrip().endswith(" s")


@pytest.mark.parametrize("batched", [False, True])
def test_the_batched_engine_is_built_and_said_only_when_the_run_uses_it(monkeypatch, batched: bool) -> None:
    from boundtrack.sim import batch

    built: list[str] = []
    monkeypatch.setattr(firstrun, "cached", lambda fn: fn is not batch.entry_point())  # only the engine is new
    monkeypatch.setattr(batch, "available", lambda: built.append("batch") or True)
    out = io.StringIO()
    firstrun.prepare_solver(out, batched=batched)
    assert built == (["batch"] if batched else [])
    assert out.getvalue().startswith(firstrun.COMPILING) is batched

"""The plot layer: no side effect on import, every figure built by the object API with the Axes and lines it
promises, from real runs, and long lines decimated for drawing only."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from matplotlib.figure import Figure
from PIL import Image

from boundtrack.casestudy import EpisodeConfig, builtin, run_episode
from boundtrack.plot import MAX_POINTS, decimate, save
from boundtrack.plot import casestudy as pcs
from boundtrack.plot import compare as pcmp
from boundtrack.plot import runs as pruns
from boundtrack.sim.loop import RunResult, simulate
from boundtrack.spec import load_spec, with_changes

IMPORT_CHECK = """
import importlib, json, pkgutil, sys
import matplotlib
before = dict(matplotlib.rcParams)
import boundtrack.plot
names = sorted(m.name for m in pkgutil.walk_packages(boundtrack.plot.__path__, "boundtrack.plot."))
for name in names:
    importlib.import_module(name)
after = dict(matplotlib.rcParams)
print(json.dumps({"modules": names, "backend": matplotlib.get_backend(),
                  "changed": sorted(k for k in before if before[k] != after[k]),
                  "pyplot": "matplotlib.pyplot" in sys.modules}))
"""


def test_importing_every_plot_module_changes_no_backend_and_no_rcparam() -> None:
    # A fresh interpreter whose user chose the SVG backend: importing the plot layer must keep it (the old
    # module called matplotlib.use("Agg") on import) and touch no rcParam, nor import pyplot.
    env = dict(os.environ, MPLBACKEND="svg")
    out = subprocess.run([sys.executable, "-c", IMPORT_CHECK], env=env, capture_output=True, text=True,
                         check=True, timeout=120)
    res = json.loads(out.stdout)
    assert {"boundtrack.plot.runs", "boundtrack.plot.compare", "boundtrack.plot.casestudy"} <= set(res["modules"])
    assert res["backend"] == "svg"
    assert res["changed"] == []
    assert res["pyplot"] is False


def _lines_per_axes(fig: Figure) -> list[int]:
    return [len(ax.get_lines()) for ax in fig.axes]


@pytest.fixture(scope="module")
def runs() -> dict[str, RunResult]:
    """Short real runs of Section 4.4's start (120 samples): NLP gains, and fixed gains clipped to the bounds."""
    out = {}
    for key, ctl in (("nlp", None), ("clipped", {"kind": "fixed", "limit_mode": "clip"})):
        scn = load_spec("paper-4.4-nlp")
        if ctl is not None:
            scn = with_changes(scn, {("controller",): ctl})
        ref = scn.build_reference()
        out[key] = simulate(scn.build_controller(), scn.build_plant(), ref, scn.resolved_start(ref),
                            steps=120, name=key, limits=scn.limits.build())
    return out


def test_run_figures_have_the_axes_and_lines_they_promise(runs, tmp_path) -> None:
    nlp, clipped = runs["nlp"], runs["clipped"]
    # Section 4.4 starts 2.5 m off the reference: fixed gains ask V ~1.7 m/s, |W| ~0.83 rad/s (Fig. 13a), so
    # the clipped run sends less than the law's output; the NLP run sends its law's output.
    assert np.abs(clipped["v_cmd"]).max() > 0.5 and np.abs(clipped["w_cmd"]).max() > 0.45
    assert np.allclose(nlp["v"], nlp["v_cmd"]) and np.allclose(nlp["w"], nlp["w_cmd"])
    cases = {
        "path": (pruns.figure_path(nlp), [2]),  # reference, robot
        "errors": (pruns.figure_errors(nlp), [2, 2, 2]),  # error and zero line, x / y / theta
        "commands": (pruns.figure_commands(nlp, 0.5, 0.45), [3, 3]),  # sent, +-bound
        "commands-clipped": (pruns.figure_commands(clipped, 0.5, 0.45), [4, 4]),  # sent, law output, +-bound
        "gains": (pruns.figure_gains(nlp), [2]),  # kv, kw
        "paths-compared": (pruns.figure_paths_compared([clipped, nlp], ["a", "b"], "t"), [3]),
        "commands-compared": (pruns.figure_commands_compared([clipped, nlp], ["a", "b"], 0.5, 0.45, "t"),
                              [3, 3, 3, 3]),
        "errors-compared": (pruns.figure_errors_compared([clipped, nlp], ["a", "b"], "t"), [2]),
    }
    for name, (fig, lines) in cases.items():
        assert isinstance(fig, Figure), name
        assert _lines_per_axes(fig) == lines, name
    fig = cases["path"][0]
    assert len(fig.axes[0].patches) == 8  # robot glyphs
    # The robot's line holds every sample of a short run.
    x, y = fig.axes[0].get_lines()[1].get_data()
    np.testing.assert_array_equal(x, nlp["x"])
    np.testing.assert_array_equal(y, nlp["y"])
    png = save(fig, tmp_path / "path.png", dpi=50)
    with Image.open(png) as im:
        assert im.size == (round(6.4 * 50), round(5.4 * 50))


def test_comparison_figures(runs) -> None:
    nlp, clipped = runs["nlp"], runs["clipped"]
    ref = np.column_stack((nlp["x_ref"], nlp["y_ref"]))
    paths = {"boundtrack": np.column_stack((nlp["x"], nlp["y"])),
             "fixed-clipped": np.column_stack((clipped["x"], clipped["y"]))}
    fig = pcmp.figure_paths(ref, paths, start=(1.5, 2.0, 0.0), title="t")
    assert isinstance(fig, Figure) and _lines_per_axes(fig) == [3]
    fig = pcmp.figure_bars(["s1", "s2", "s3"], {"a": [1.0, 2.0, np.nan], "b": [3.0, 1.0, 2.0]}, ylabel="IAE",
                           log=True)
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    assert [len(c) for c in fig.axes[0].containers] == [3, 3]
    fig = pcmp.figure_compute(["a", "b"], [1.0, 10.0], [2.0, 30.0])
    assert isinstance(fig, Figure) and len(fig.axes) == 1 and len(fig.axes[0].patches) == 2


def test_case_study_figures_and_animation(tmp_path) -> None:
    res = run_episode(builtin("free"), np.random.default_rng(3), EpisodeConfig(time_limit=3.0))
    n = res.arrays["t"].size
    fig = pcs.figure_episode(res)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    # controls: V and W steps, +-Vmax and +-Wmax dashed
    assert len(fig.axes[1].get_lines()) == 6
    assert len(pcs.figure_scene(res).axes) == 1 and len(pcs.figure_controls(res).get_axes()) == 1
    traces = [(res.arrays["t"], res.arrays["distance"])] * 3
    fig = pcs.figure_distances(traces, title="t")
    assert _lines_per_axes(fig) == [4]  # three episodes and the 1 m neighbourhood
    anim = pcs.animation_episode(res, max_frames=7)
    gif = save(anim, tmp_path / "run.gif", dpi=40, fps=5)
    with Image.open(gif) as im:
        assert im.n_frames == min(n, 7)


def test_long_runs_are_decimated_for_drawing_only(runs) -> None:
    # A 2 * 10^5-sample run (the columns of a real run, repeated) with one spike of W: the figure's lines
    # have at most MAX_POINTS points and keep the spike; the run itself is untouched.
    base = runs["nlp"]
    reps = 200_000 // len(base) + 1
    cols = {k: np.tile(v, reps)[:200_000] for k, v in base.columns.items()}
    cols["t"] = 0.1 * np.arange(200_000)
    cols["w"] = cols["w"].copy()
    cols["w"][123_457] = 0.449
    long = RunResult(name="long", sample_time=0.1, columns=cols, reference=base.reference)
    fig = pruns.figure_commands(long, 0.5, 0.45)
    w_line = fig.axes[1].get_lines()[0]
    t, w = w_line.get_data()
    assert len(t) <= MAX_POINTS
    assert w.max() == 0.449 and 123_457 * 0.1 in t
    assert len(long) == 200_000 and long["w"][123_457] == 0.449
    fig = pruns.figure_path(long)
    assert all(len(line.get_xdata()) <= MAX_POINTS for line in fig.axes[0].get_lines())


@given(n=st.integers(1, 30_000), max_points=st.integers(11, 2_000), k=st.integers(1, 3), seed=st.integers(0, 2**32 - 1),
       nan_frac=st.sampled_from([0.0, 0.001, 0.3]))
def test_decimate_keeps_ends_extremes_and_gaps(n, max_points, k, seed, nan_frac) -> None:
    rng = np.random.default_rng(seed)
    series = [np.cumsum(rng.standard_normal(n)) for _ in range(k)]
    for s in series:
        s[rng.random(n) < nan_frac] = np.nan
    idx = decimate(n, *series, max_points=max_points)
    with pytest.raises(ValueError, match="max_points"):
        decimate(n, *series, max_points=1 + 3 * k)
    if n <= max_points:
        np.testing.assert_array_equal(idx, np.arange(n))
        return
    assert len(idx) <= max_points
    assert np.all(np.diff(idx) > 0) and idx[0] == 0 and idx[-1] == n - 1
    for s in series:
        kept = s[idx]
        if np.isfinite(s).any():
            assert np.nanmin(kept) == np.nanmin(s) and np.nanmax(kept) == np.nanmax(s)
        assert np.isnan(kept).any() == np.isnan(s).any()


def test_every_controller_of_the_comparison_has_its_own_colour() -> None:
    # Beyond the ten colours of the cycle, controllers without an entry took the cycle's and shared them
    # (the NMPC was drawn in the paper's controller's pink).
    from boundtrack.experiments.compare import CONTROLLERS
    from boundtrack.plot.palette import CONTROLLER_COLORS, color

    names = [*CONTROLLERS, "optimum"]
    assert set(names) <= set(CONTROLLER_COLORS)
    colours = [color(name, i).lower() for i, name in enumerate(names)]
    assert len(set(colours)) == len(names)

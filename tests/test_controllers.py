"""Controllers: the sent command is inside the bounds for any finite state (SPEC §3), fixed gains as refs [1], [6]."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boundtrack.control import Command, ConstrainedController, Controller, FixedGainController
from boundtrack.core.law import GainProblem
from boundtrack.core.params import GainBounds, Limits
from boundtrack.core.reference import from_segments, square
from boundtrack.sim import ArcPlant, EulerPlant, simulate
from boundtrack.solvers import solve_gains
from conftest import examples

REFS = {
    "line-circle": from_segments((0.2, 0.2), [(0.3, 0.0, 5.0), (0.3, 0.25, 5.0)], 0.1),
    "reversed": from_segments((0.0, 0.0), [(0.3, 0.0, 3.0), (-0.3, 0.0, 3.0)], 0.1),
    "square": square((1.0, 1.0), 1.0, 0.3, 0.1, laps=1),
}


@settings(max_examples=examples(150))
@given(
    st.sampled_from(sorted(REFS)), st.integers(0, 120),
    st.one_of(st.floats(-1e3, 1e3), st.just(0.0)), st.one_of(st.floats(-1e3, 1e3), st.just(0.0)),
    st.floats(-20, 20), st.sampled_from(["predict", "previous", "same"]), st.booleans(),
    st.sampled_from([(0.5, 0.45), (1e-3, 1e-3), (1e3, 1e3), (0.05, 3.0)]),
    st.integers(0, 3),
)
def test_step_sent_command_inside_bounds(name, n, dx, dy, th, mode, keep_curvature, lims, warm):
    ref = REFS[name]
    n = min(n, len(ref) - 1)
    lim = Limits(*lims)
    c = ConstrainedController(lim, 0.1, heading_lookahead=mode, keep_curvature=keep_curvature)
    x0, y0 = ref.point(n)
    pose = (x0 + dx, y0 + dy, th)
    for k in range(warm + 1):  # a few samples so "previous" has a th_ez_prev
        cmd = c.step(pose, ref, n + k)
        assert isinstance(cmd, Command)
        assert abs(cmd.v) <= lim.v_max and abs(cmd.w) <= lim.w_max
        assert 0.0 <= cmd.v
        if cmd.status in ("interior", "v_bound", "w_bound"):
            assert cmd.v_cmd <= lim.v_max * (1 + 1e-9) + 1e-13 * (1 + abs(dx) + abs(dy)) / 0.1
            assert abs(cmd.w_cmd) <= lim.w_max * (1 + 1e-9) + 1e-12
        else:
            assert cmd.status in ("infeasible_w", "infeasible_v")


def test_step_matches_solve_gains_and_carries_previous_heading():
    ref = REFS["line-circle"]
    c = ConstrainedController(Limits(0.5, 0.45), 0.1, heading_lookahead="previous")
    prev = None
    pose = (0.0, 0.0, 0.3)
    for n in range(5):
        cmd = c.step(pose, ref, n)
        sol = solve_gains(GainProblem(pose=pose, ref=ref.window(n), sample_time=0.1, v_max=0.5, w_max=0.45,
                                      heading_lookahead="previous", th_ez_prev=prev))
        assert (cmd.kv, cmd.kw, cmd.v, cmd.w, cmd.status) == (sol.kv, sol.kw, sol.v, sol.w, sol.status)
        prev = sol.th_ez
        pose = (pose[0] + 0.02, pose[1] + 0.01, pose[2] - 0.05)
    c.reset()
    first = c.step((0.0, 0.0, 0.3), ref, 0)
    assert first == ConstrainedController(Limits(0.5, 0.45), 0.1, heading_lookahead="previous").step(
        (0.0, 0.0, 0.3), ref, 0)


@pytest.mark.parametrize("method", ["slsqp"])
def test_scipy_method_controller_holds_bounds(method):
    ref = REFS["square"]
    c = ConstrainedController(Limits(0.5, 0.45), 0.1, method=method)
    run = simulate(c, ArcPlant(0.1), ref, (0.0, 0.0, 0.0), steps=60)
    assert np.all(np.abs(run["v"]) <= 0.5) and np.all(np.abs(run["w"]) <= 0.45)


def test_controller_rejects_bad_input():
    with pytest.raises(ValueError, match="heading_lookahead"):
        ConstrainedController(Limits(0.5, 0.45), 0.1, heading_lookahead="x")
    with pytest.raises(ValueError, match="method"):
        ConstrainedController(Limits(0.5, 0.45), 0.1, method="fmincon")
    with pytest.raises(ValueError, match="sample_time"):
        ConstrainedController(Limits(0.5, 0.45), 0.0)
    c = ConstrainedController(Limits(0.5, 0.45), 0.1)
    with pytest.raises(ValueError, match="pose"):
        c.step((math.nan, 0.0, 0.0), REFS["square"], 0)
    with pytest.raises(ValueError, match="sample_time"):
        c.step((0.0, 0.0, 0.0), from_segments((0, 0), [(0.3, 0, 1)], 0.05), 0)
    with pytest.raises(ValueError, match="kv_min"):
        GainBounds(kv_min=0.99, kv_max=0.9)
    with pytest.raises(ValueError, match="v_max"):
        Limits(0.0, 0.45)


def test_fixed_gain_controller_is_the_law_with_fixed_gains():
    ref = REFS["line-circle"]
    f = FixedGainController(0.1)
    assert isinstance(f, Controller)
    pose = (0.0, 0.0, 0.2)
    cmd = f.step(pose, ref, 3)
    v, w = GainProblem(pose=pose, ref=ref.window(3), sample_time=0.1, v_max=1, w_max=1).commands(0.94, 0.94)
    assert (cmd.v, cmd.w, cmd.status) == (pytest.approx(v, rel=1e-15), pytest.approx(w, rel=1e-12), "fixed")
    clipped = FixedGainController(0.1, limits=Limits(0.1, 0.05)).step((-3.0, 0.0, 1.0), ref, 0)
    assert clipped.status == "clipped" and clipped.v == 0.1 and abs(clipped.w) == 0.05
    assert clipped.v_cmd > 0.1


def test_same_mode_leaves_large_error_on_the_circle():
    """SPEC §2: the pure P law (a = 0) leaves a 0.16-0.20 m error on the circle (Euler plant, no bound active)."""
    ref = from_segments((0.2, 0.2), [(0.3, 0.25, 60.0)], 0.1)
    run = simulate(FixedGainController(0.1, heading_lookahead="same", kv=0.92, kw=0.94), EulerPlant(0.1), ref,
                   (0.2, 0.2, 0.0))
    steady = run["error"][run["t"] > 30]
    assert 0.16 <= steady.mean() <= 0.20, steady.mean()
    run_p = simulate(FixedGainController(0.1, kv=0.92, kw=0.94), EulerPlant(0.1), ref, (0.2, 0.2, 0.0))
    assert run_p["error"][run_p["t"] > 30].max() < 1e-6  # predict: exact on its own model

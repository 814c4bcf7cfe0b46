"""Controllers: the sent command is inside the bounds for any finite state, fixed gains as refs [1], [6]."""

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
from boundtrack.experiments.compare import LINEUP, make_controller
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
        if n + k > len(ref) - 1:  # past the end: the arrival at the last point
            assert cmd.status in ("approach", "arrived")
        elif cmd.status in ("interior", "v_bound", "w_bound"):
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
    f = FixedGainController(None, 0.1)
    assert isinstance(f, Controller)
    pose = (0.0, 0.0, 0.2)
    cmd = f.step(pose, ref, 3)
    v, w = GainProblem(pose=pose, ref=ref.window(3), sample_time=0.1, v_max=1, w_max=1).commands(0.94, 0.94)
    assert (cmd.v, cmd.w, cmd.status) == (pytest.approx(v, rel=1e-15), pytest.approx(w, rel=1e-12), "fixed")
    clipped = FixedGainController(Limits(0.1, 0.05), 0.1).step((-3.0, 0.0, 1.0), ref, 0)
    assert clipped.status == "clipped" and clipped.v == 0.1 and abs(clipped.w) == 0.05
    assert clipped.v_cmd > 0.1


def test_same_mode_leaves_large_error_on_the_circle():
    """The pure P law (a = 0) leaves a 0.16-0.20 m error on the circle (Euler plant, no bound active).

    Source: an independent prototype's measurement (docs/design.md)."""
    ref = from_segments((0.2, 0.2), [(0.3, 0.25, 60.0)], 0.1)
    run = simulate(FixedGainController(None, 0.1, heading_lookahead="same", kv=0.92, kw=0.94), EulerPlant(0.1), ref,
                   (0.2, 0.2, 0.0))
    steady = run["error"][run["t"] > 30]
    assert 0.16 <= steady.mean() <= 0.20, steady.mean()
    run_p = simulate(FixedGainController(None, 0.1, kv=0.92, kw=0.94), EulerPlant(0.1), ref, (0.2, 0.2, 0.0))
    assert run_p["error"][run_p["t"] > 30].max() < 1e-6  # predict: exact on its own model


@pytest.mark.parametrize("make", [lambda p: np.array(p), lambda p: np.array(p).reshape(3, 1),
                                  lambda p: np.array(p, dtype=np.float32), list, lambda p: tuple(np.array(p))])
def test_step_accepts_a_pose_as_a_sequence_or_an_array_of_shape_3_or_3x1(make):
    """ir-sim returns (3, 1) states; every accepted form gives the command of the tuple of floats."""
    ref = REFS["line-circle"]
    pose = (0.25, 0.125, 0.5)  # exact in float32 too
    want = ConstrainedController(Limits(0.5, 0.45), 0.1).step(pose, ref, 4)
    assert ConstrainedController(Limits(0.5, 0.45), 0.1).step(make(pose), ref, 4) == want
    assert FixedGainController(None, 0.1).step(make(pose), ref, 4) == FixedGainController(None, 0.1).step(pose, ref, 4)


@pytest.mark.parametrize("bad", [np.zeros((1, 3)), np.zeros(4), np.zeros((3, 2)), np.zeros((3, 1, 1)), np.zeros(()),
                                 np.array(["a", "b", "c"]), np.array([1.0, np.nan, 0.0]), (1.0, 2.0), "xyz", None,
                                 [[1.0], [2.0], [3.0]], (0.0, math.inf, 0.0)])
def test_step_refuses_any_other_pose_with_one_line_naming_pose(bad):
    c = ConstrainedController(Limits(0.5, 0.45), 0.1)
    with pytest.raises(ValueError, match=r"^pose: ") as info:
        c.step(bad, REFS["square"], 0)
    assert "\n" not in str(info.value)


def test_constructor_warms_the_solver_up_so_step_builds_nothing():
    """The kernel is built (compiled or loaded) by the constructor, not by the first step; the controller's own
    state is untouched by the warm-up (its first step equals a fresh solve of sample 0)."""
    from boundtrack.solvers import exact

    exact._kernel.cache_clear()
    c = ConstrainedController(Limits(0.5, 0.45), 0.1, heading_lookahead="previous")
    built = exact._kernel.cache_info()
    assert built.currsize == 1
    pose = (0.0, 0.0, 0.3)
    cmd = c.step(pose, REFS["line-circle"], 0)
    assert exact._kernel.cache_info().misses == built.misses  # nothing built by step
    sol = solve_gains(GainProblem(pose=pose, ref=REFS["line-circle"].window(0), sample_time=0.1, v_max=0.5,
                                  w_max=0.45, heading_lookahead="previous"))
    assert (cmd.kv, cmd.kw, cmd.v, cmd.w, cmd.status) == (sol.kv, sol.kw, sol.v, sol.w, sol.status)


def test_simulate_calls_only_the_protocol_and_logs_the_references_own_points():
    """A controller with nothing but the protocol runs in simulate; past the reference's end, x_ref, y_ref are
    Reference.point's (today: the last step extrapolated), not a copy of that policy in the loop."""

    class ProtocolOnly:
        name, sample_time, limits = "protocol-only", 0.1, Limits(0.5, 0.45)

        def __init__(self) -> None:
            self.inner = ConstrainedController(Limits(0.5, 0.45), 0.1)
            self.calls = 0

        def reset(self) -> None:
            self.inner.reset()

        def warmup(self) -> None:
            pass

        def step(self, pose, reference, n):
            self.calls += 1
            return self.inner.step(pose, reference, n)

    ref = REFS["reversed"]
    ctl = ProtocolOnly()
    run = simulate(ctl, ArcPlant(0.1), ref, (0.0, 0.0, 0.0), steps=len(ref) + 5)
    direct = simulate(ConstrainedController(Limits(0.5, 0.45), 0.1), ArcPlant(0.1), ref, (0.0, 0.0, 0.0),
                      steps=len(ref) + 5)
    assert ctl.calls == len(ref) + 5
    for col in ("x", "y", "theta", "v", "w", "kv", "kw"):
        np.testing.assert_array_equal(run[col], direct[col])
    pts = np.array([ref.point(n) for n in range(len(ref) + 5)])
    np.testing.assert_array_equal(np.column_stack((run["x_ref"], run["y_ref"])), pts)
    assert not hasattr(ConstrainedController, "step_raw") and not hasattr(FixedGainController, "step_raw")


def test_constrained_controller_takes_every_option_of_the_constrained_kind_by_its_name():
    import inspect

    from boundtrack.spec import ConstrainedSpec

    params = inspect.signature(ConstrainedController.__init__).parameters
    options = set(ConstrainedSpec.options()) - {"preset"}  # a preset is ConstrainedController.from_preset
    assert options <= set(params), options - set(params)
    assert all(params[o].kind is inspect.Parameter.KEYWORD_ONLY for o in options)
    # and the spec builds it with them: every non-default value arrives
    spec = ConstrainedSpec(kv_min=0.8, kw_min=0.7, kv_max=0.99, kw_max=0.98, heading_lookahead="previous",
                           keep_curvature=True, preview=0.6, speed_law="projected", direction="reverse",
                           observer=0.2, goal_tolerance=0.03, restart_tolerance=0.2, goal_heading=True,
                           heading_tolerance=0.1)
    ctl = spec.build(Limits(0.5, 0.45), 0.1)
    assert isinstance(ctl, ConstrainedController)
    assert ctl.gains == GainBounds(0.8, 0.7, 0.99, 0.98)
    assert (ctl.heading_lookahead, ctl.keep_curvature, ctl.preview, ctl.speed_law, ctl.direction,
            ctl.observer) == ("previous", True, 0.6, "projected", "reverse", 0.2)
    a = ctl.arrival
    assert (a.goal_tolerance, a.restart_tolerance, a.goal_heading, a.heading_tolerance) == (0.03, 0.2, True, 0.1)


def test_simulate_names_what_a_controller_lacks_of_the_protocol():
    class Partial:
        name, sample_time = "partial", 0.1

        def reset(self) -> None:
            pass

        def step(self, pose, reference, n):
            raise AssertionError("never called")

    with pytest.raises(TypeError, match=r"^controller: Partial is not a boundtrack Controller \(it has no limits, "
                                        r"warmup; see boundtrack.Controller\)$"):
        simulate(Partial(), ArcPlant(0.1), REFS["square"], (0.0, 0.0, 0.0))


@pytest.mark.parametrize("name", sorted(LINEUP))
def test_every_controller_requires_n_and_refuses_a_new_run_without_reset(name):
    """``step`` has no default sample index; a sample before the previous one on the same reference (a second
    run without ``reset()``) is refused in one line; repeats and skips (a real-time loop's) are accepted, and
    after ``reset()`` or on another reference any sample may come."""
    if name in ("nmpc",):
        pytest.importorskip("casadi")
    ref = REFS["line-circle"]
    ctl = make_controller(name, Limits(0.5, 0.45), 0.1)
    assert isinstance(ctl, Controller)
    ctl.warmup()
    with pytest.raises(TypeError, match="missing 1 required positional argument: 'n'"):
        ctl.step((0.0, 0.0, 0.0), ref)  # type: ignore[call-arg]
    pose = (0.0, 0.0, 0.0)
    for n in (0, 1, 1, 5, 6):  # a repeat and a skip
        ctl.step(pose, ref, n)
    stateless = name.startswith(("kanayama", "pure-pursuit"))
    if stateless:
        ctl.step(pose, ref, 2)  # nothing carried from sample to sample: any order
    else:
        with pytest.raises(ValueError, match=r"^n: sample 2 after sample 6 of the same reference: call reset\(\) "
                                             r"before a new run$"):
            ctl.step(pose, ref, 2)
    ctl.step(pose, REFS["square"], 0)  # another reference
    ctl.reset()
    ctl.step(pose, REFS["square"], 0)
    ctl.step(pose, ref, 0)


def test_every_controller_is_built_from_limits_then_sample_time():
    import inspect

    from boundtrack.baselines import (
        GracefulController,
        KanayamaController,
        MPCController,
        MPPIController,
        NMPCController,
        PurePursuitController,
        RPPController,
    )

    for cls in (ConstrainedController, FixedGainController, KanayamaController, MPCController, NMPCController,
                MPPIController, PurePursuitController, RPPController, GracefulController):
        assert list(inspect.signature(cls.__init__).parameters)[1:3] == ["limits", "sample_time"], cls
        rest = [p for p in inspect.signature(cls.__init__).parameters.values()][3:]
        assert all(p.kind in (p.KEYWORD_ONLY, p.VAR_KEYWORD) for p in rest), cls  # the options by name only
    assert FixedGainController(limits=Limits(0.5, 0.45), sample_time=0.1).limits == Limits(0.5, 0.45)


def test_the_former_fixed_gain_signature_still_works_with_a_warning():
    ref = REFS["line-circle"]
    with pytest.warns(DeprecationWarning, match=r"pass \(limits, sample_time\)"):
        old = FixedGainController(0.1, limits=Limits(0.1, 0.05), kv=0.9)
    new = FixedGainController(Limits(0.1, 0.05), 0.1, kv=0.9)
    assert old.step((-3.0, 0.0, 1.0), ref, 0) == new.step((-3.0, 0.0, 1.0), ref, 0)
    with pytest.raises(TypeError, match="missing sample_time"):
        FixedGainController(Limits(0.5, 0.45))


def test_constrained_controller_names_limits_that_are_not_a_limits():
    with pytest.raises(TypeError, match=r"limits: expected boundtrack.Limits"):
        ConstrainedController((0.5, 0.45), 0.1)

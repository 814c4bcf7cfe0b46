"""Baseline trackers: protocol, tracking of a feasible circle, bounds, the MPC's constraints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from boundtrack.baselines import (
    KanayamaController,
    KanayamaGains,
    MPCController,
    MPCParams,
    PurePursuitController,
    PurePursuitParams,
)
from boundtrack.baselines._common import enforce, robot_frame_error
from boundtrack.control.base import Controller, Status
from boundtrack.core.params import Limits
from boundtrack.core.reference import from_segments, square
from boundtrack.experiments.compare import CONTROLLERS, make_controller
from boundtrack.sim import make_plant, simulate
from conftest import examples

T0 = 0.1
PAPER = Limits(0.5, 0.45)
WIDE = Limits(5.0, 5.0)  # never reached on the circle below: the limits stay inactive
BASELINES = ("kanayama-clip", "kanayama-scale", "mpc", "pure-pursuit", "fixed-clipped")


def circle():
    # Feasible circle: 0.3 m/s, 0.15 rad/s (R = 2 m), 60 s, well inside the paper's limits (Section 4.1).
    return from_segments((0.0, 0.0), [(0.3, 0.15, 60.0)], T0)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_registered_controller_meets_the_protocol(name):
    ctl = make_controller(name, PAPER, T0)
    assert isinstance(ctl, Controller)
    assert ctl.name == name and ctl.sample_time == T0
    cmd = ctl.step((0.0, 0.0, 0.0), circle(), 0)
    assert math.isfinite(cmd.v) and math.isfinite(cmd.w)


@pytest.mark.parametrize("name", BASELINES)
@pytest.mark.parametrize("plant, tol", [("euler", 3e-3), ("arc", 1e-2)])
def test_baseline_tracks_a_feasible_circle_to_near_zero_error(name, plant, tol):
    # Start 7 cm off with a small heading error; limits wide, so this tests the law itself.
    # Tolerances, 40-55 s (pure pursuit's look-ahead runs past the reference's end in the last second): on the
    # Euler plant (the reference's own model) the error vanishes but for pure pursuit, whose arc is tangent to
    # the chord of the reference polygon (2.3 mm measured); on the arc plant the polygon and the arcs differ
    # by a few mm (3-7 mm measured).
    ref = circle()
    run = simulate(make_controller(name, WIDE, T0), make_plant(plant, T0), ref, (0.05, -0.05, 0.05))
    late = (run["t"] >= 40.0) & (run["t"] <= 55.0)
    assert run["error"][0] > 0.07
    assert float(np.max(run["error"][late])) < tol
    if name != "fixed-clipped":
        assert set(run["status"].tolist()) == {Status.FREE}
    assert np.all(np.isnan(run["kv"])) or name == "fixed-clipped"


@pytest.mark.parametrize("name", BASELINES)
def test_baselines_never_send_a_command_outside_the_bounds(name):
    # The square's 90-degree corners and a far, reversed start force every baseline to saturate.
    ref = square((1.0, 1.0), 4.0, 0.3, T0, laps=1.0)
    run = simulate(make_controller(name, PAPER, T0), make_plant("arc", T0), ref, (4.0, -2.0, math.pi))
    assert np.max(np.abs(run["v"])) <= PAPER.v_max
    assert np.max(np.abs(run["w"])) <= PAPER.w_max
    saturating = {Status.CLIPPED, Status.SCALED}
    if name != "mpc":  # the MPC's constraints are inside the QP: it needs no clipping
        assert saturating & set(run["status"].tolist())


def test_clip_and_scale_enforce_the_limits_as_documented():
    lim = Limits(0.5, 0.45)
    c = enforce(1.0, 0.3, lim, "clip")
    assert (c.v, c.w, c.status) == (0.5, 0.3, Status.CLIPPED)
    s = enforce(1.0, 0.3, lim, "scale")
    assert s.status == Status.SCALED and s.v == pytest.approx(0.5) and s.w == pytest.approx(0.15)
    assert s.w / s.v == pytest.approx(0.3 / 1.0)  # curvature kept
    f = enforce(0.2, -0.1, lim, "scale")
    assert (f.v, f.w, f.status) == (0.2, -0.1, Status.FREE)
    assert math.isnan(f.kv) and math.isnan(f.kw)


def test_kanayama_law_matches_the_1990_formula():
    # Source: Kanayama et al. 1990, v = v_r cos e_th + kx e_x, w = w_r + v_r (ky e_y + kth sin e_th).
    ref = circle()
    g = KanayamaGains(kx=2.0, ky=3.0, kth=4.0)
    ctl = KanayamaController(None, T0, gains=g)
    pose = (0.1, -0.2, 0.3)
    ex, ey, eth = robot_frame_error(*pose, float(ref.xy[5, 0]), float(ref.xy[5, 1]), float(ref.theta[5]))
    cmd = ctl.step(pose, ref, 5)
    vr, wr = float(ref.v[5]), float(ref.w[5])
    assert cmd.v == pytest.approx(vr * math.cos(eth) + 2.0 * ex, rel=1e-12)
    assert cmd.w == pytest.approx(wr + vr * (3.0 * ey + 4.0 * math.sin(eth)), rel=1e-12)
    # robot-frame error: a point 1 m ahead of a robot heading +y is e_x = 1, e_y = 0
    assert robot_frame_error(0.0, 0.0, math.pi / 2, 0.0, 1.0, math.pi / 2) == pytest.approx((1.0, 0.0, 0.0))


def test_pure_pursuit_on_the_circle_reproduces_the_reference_velocities():
    # Robot on a vertex of the reference polygon (Eq. 12), heading along the tangent of the polygon's
    # circumcircle (chord direction minus half a turn): the pursued arc is the reference's own circle.
    ref = circle()
    ctl = PurePursuitController(WIDE, T0, params=PurePursuitParams(lookahead_time=1.0))
    n = 50
    cmd = ctl.step((float(ref.xy[n, 0]), float(ref.xy[n, 1]), float(ref.theta[n]) - 0.5 * 0.15 * T0), ref, n)
    assert cmd.v == pytest.approx(0.3, rel=1e-3)
    assert cmd.w == pytest.approx(0.15, rel=1e-3)


def test_unknown_parameters_and_names_are_refused_with_their_name():
    with pytest.raises(ValueError, match="kanayama-clip: unknown parameter.*kz"):
        make_controller("kanayama-clip", PAPER, T0, kz=1.0)
    with pytest.raises(ValueError, match="controller: expected one of"):
        make_controller("lqr", PAPER, T0)
    with pytest.raises(ValueError, match="horizon"):
        MPCParams(horizon=0)
    with pytest.raises(ValueError, match="kx"):
        KanayamaGains(kx=-1.0)
    with pytest.raises(ValueError, match="lookahead_time"):
        PurePursuitParams(lookahead_time=0.0)
    with pytest.raises(ValueError, match="limit_mode"):
        KanayamaController(PAPER, T0, limit_mode="wrap")
    with pytest.raises(ValueError, match="reference.sample_time"):
        make_controller("mpc", PAPER, 0.05).step((0.0, 0.0, 0.0), circle(), 0)


def test_mpc_is_deterministic_after_reset():
    ref = circle()
    ctl = MPCController(PAPER, T0)
    a = [ctl.step((0.3, -0.4, 1.0), ref, n) for n in range(5)]
    ctl.reset()
    b = [ctl.step((0.3, -0.4, 1.0), ref, n) for n in range(5)]
    assert [(c.v, c.w) for c in a] == [(c.v, c.w) for c in b]


@settings(max_examples=examples(60), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(x=st.floats(-5, 5), y=st.floats(-5, 5), th=st.floats(-10, 10), n=st.integers(0, 599),
       v_max=st.floats(0.05, 2.0), w_max=st.floats(0.05, 3.0), horizon=st.integers(1, 15))
def test_mpc_commands_never_leave_the_bounds(x, y, th, n, v_max, w_max, horizon):
    # Property (STYLE habit 9): whatever the state, the reference sample and the bounds, the sent command is
    # inside them - also when the reference itself is faster than the bounds (then the box is still feasible).
    lim = Limits(v_max, w_max)
    ctl = MPCController(lim, T0, params=MPCParams(horizon=horizon))
    cmd = ctl.step((x, y, th), circle(), n)
    assert abs(cmd.v) <= v_max and abs(cmd.w) <= w_max
    assert cmd.status in (Status.FREE, Status.CLIPPED)
    if cmd.status == Status.FREE:  # the QP itself (not a clip) kept the command inside, to solver accuracy
        assert abs(cmd.v_cmd) <= v_max + 1e-6 and abs(cmd.w_cmd) <= w_max + 1e-6


def test_mpc_bound_is_on_the_total_command_not_the_feedback():
    # Reference at 0.45 m/s with the robot 1 m behind: feed-forward + feedback wants > v_max; the QP must
    # stop at v_max exactly (an active constraint, no clip needed).
    ref = from_segments((1.0, 0.0), [(0.45, 0.0, 20.0)], T0)
    ctl = MPCController(PAPER, T0, params=MPCParams(q_x=10.0))
    cmd = ctl.step((0.0, 0.0, 0.0), ref, 0)
    assert cmd.v == pytest.approx(PAPER.v_max, abs=1e-6)
    assert cmd.status == Status.FREE

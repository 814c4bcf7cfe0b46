"""The comparison's peers: NMPC, MPPI, Regulated Pure Pursuit, Graceful - known answers, bounds, determinism."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from boundtrack.baselines import (
    GracefulController,
    GracefulParams,
    MPPIController,
    MPPIParams,
    NMPCController,
    NMPCParams,
    RPPController,
    RPPParams,
)
from boundtrack.baselines.graceful import ego_polar, graceful_curvature, graceful_limit, graceful_speed
from boundtrack.baselines.mppi import SG_COEFFS, savitzky_golay, softmax_weights
from boundtrack.baselines.rpp import approach_regulated, curvature_regulated, dynamic_window_command
from boundtrack.cli.main import main
from boundtrack.control.base import Status
from boundtrack.core.params import Limits
from boundtrack.core.reference import from_segments
from boundtrack.experiments.compare import CONTROLLERS
from boundtrack.experiments.compare.runs import PATH_COLUMNS, ROW_COLUMNS
from boundtrack.experiments.compare.tuning import candidates
from boundtrack.sim import make_plant, simulate
from boundtrack.sim.metrics import cross_track, path_following, sign_changes
from conftest import examples

T0 = 0.1
PAPER = Limits(0.5, 0.45)
#: A small MPPI for the property tests (the algorithm is the same at any batch size).
SMALL_MPPI = MPPIParams(batch_size=64, time_steps=24)


def line(speed: float = 0.3, duration: float = 20.0):
    """A straight reference along +x from the origin at ``speed`` m/s."""
    return from_segments((0.0, 0.0), [(speed, 0.0, duration)], T0)


def circle():
    return from_segments((0.0, 0.0), [(0.3, 0.15, 60.0)], T0)


# --- straight line from rest: the known answers ------------------------------------------------------------
def test_nmpc_on_a_straight_line_from_rest_sends_the_reference_speed_and_no_turn():
    # Robot on pd(0), heading along the line, at rest; no acceleration limit and no control weights:
    # V = 0.3 m/s from the first sample keeps p(n) = pd(n), the cost's minimum (to IPOPT's tolerance). With the
    # default weights on the command's change the jump from rest costs 0.01 x 0.3^2, so it starts a little
    # softer and is back on the line within a few samples.
    pytest.importorskip("casadi")
    ref = line()
    exact = NMPCParams(horizon=15, r_v=0.0, r_w=0.0)
    run = simulate(NMPCController(PAPER, T0, params=exact), make_plant("arc", T0), ref, (0.0, 0.0, 0.0))
    assert float(np.max(run["error"][:150])) < 1e-4
    assert float(np.max(np.abs(run["w"][:150]))) < 1e-4
    assert abs(float(run["v"][0]) - 0.3) < 1e-4
    soft = simulate(NMPCController(PAPER, T0, params=NMPCParams(horizon=15)), make_plant("arc", T0), ref,
                    (0.0, 0.0, 0.0))
    assert float(np.max(soft["error"][10:150])) < 1e-4 and float(np.max(soft["error"])) < 5e-3


def test_rpp_on_a_straight_line_from_rest_rides_it_exactly_until_the_approach():
    # On the line the carrot is dead ahead: kappa = 0, W = 0; the timed speed is v_r + k e_x = 0.3 m/s with
    # e_x = 0, so the robot stays on pd(n) (error 0 to round-off) until the approach regulation, within
    # approach_dist = 0.6 m of the end (the last 2 s at 0.3 m/s), slows it.
    ref = line()
    run = simulate(RPPController(PAPER, T0), make_plant("arc", T0), ref, (0.0, 0.0, 0.0))
    before = run["t"] < 20.0 - 0.6 / 0.3 - 0.2
    assert float(np.max(run["error"][before])) < 1e-9
    assert float(np.max(np.abs(run["w"]))) == 0.0
    assert float(run["v"][-1]) < 0.3  # slowed on the approach


def test_graceful_on_a_straight_line_lags_by_its_slowdown_rule():
    # On the line phi = delta = 0, so kappa = 0 and W = 0. The speed is v_top r / slowdown_radius with the
    # target r ~ max_lookahead = 1 m ahead and v_top = v_r + k e_x: the steady state v = v_r needs
    # e_x = v_r (slowdown_radius / r - 1) / k = 0.3 (1.5 - 1) / 1 = 0.15 m behind pd(n) (r is 1 m plus at
    # most one sample of 3 cm, so e_x in [0.15 - 0.01, 0.15]).
    ref = line(duration=40.0)
    run = simulate(GracefulController(PAPER, T0), make_plant("arc", T0), ref, (0.0, 0.0, 0.0))
    late = (run["t"] > 20.0) & (run["t"] < 30.0)
    lag = run["error"][late]
    assert float(np.max(np.abs(run["w"]))) == 0.0
    assert 0.135 < float(np.min(lag)) and float(np.max(lag)) < 0.151
    assert float(np.max(np.abs(run["v"][late] - 0.3))) < 1e-3


def test_mppi_on_a_straight_line_from_rest_keeps_to_it():
    # Sampling makes MPPI's commands noisy; on a straight line at 0.3 m/s, started on it, the lateral error
    # stays within 2 cm and the mean speed once started is the reference's within 2 % (Nav2's defaults).
    ref = line()
    run = simulate(MPPIController(PAPER, T0), make_plant("arc", T0), ref, (0.0, 0.0, 0.0))
    assert float(np.max(np.abs(run["y"]))) < 0.02
    assert abs(float(np.mean(run["v"][20:150])) - 0.3) < 0.006


# --- MPPI's softmax and Savitzky-Golay filter against hand computations ------------------------------------
def test_mppi_softmax_against_the_hand_computation():
    # exp(-c / lambda) normalised; costs (1, 2, 3), lambda = 1: 1 / (1 + e^-1 + e^-2) = 0.66524, ...
    w = softmax_weights(np.array([1.0, 2.0, 3.0]), 1.0)
    assert w == pytest.approx([0.6652409558, 0.2447284711, 0.0900305732], rel=1e-9)
    # A constant added to every cost changes nothing (the minimum is subtracted); lambda -> 0 picks the best.
    assert softmax_weights(np.array([1001.0, 1002.0, 1003.0]), 1.0) == pytest.approx(w, rel=1e-12)
    assert softmax_weights(np.array([3.0, 1.0, 2.0]), 1e-3) == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)


def test_savitzky_golay_against_the_hand_computation():
    # The 9-point quadratic coefficients (-21, 14, 39, 54, 59, 54, 39, 14, -21) / 231 sum to 1.
    assert SG_COEFFS.sum() == pytest.approx(1.0, abs=1e-15)
    # An impulse at the sequence's first point, zero history: point i gets the coefficient of offset -i.
    seq = np.zeros((25, 2))
    seq[0] = 1.0
    out = savitzky_golay(seq, np.zeros((4, 2)))
    assert out[:6, 0] == pytest.approx([59 / 231, 54 / 231, 39 / 231, 14 / 231, -21 / 231, 0.0], abs=1e-15)
    # A quadratic is reproduced exactly wherever the window lies inside it (history = its values before 0).
    t = np.arange(25.0)
    q = np.column_stack((t ** 2, 3.0 - 2.0 * t))
    hist = np.column_stack((np.arange(-4.0, 0.0) ** 2, 3.0 - 2.0 * np.arange(-4.0, 0.0)))
    assert savitzky_golay(q, hist)[:20] == pytest.approx(q[:20], abs=1e-9)
    # Its last point is kept; shorter than 21 points, nothing is smoothed (as Nav2).
    assert savitzky_golay(q, hist)[-1] == pytest.approx(q[-1])
    assert np.array_equal(savitzky_golay(q[:20], hist), q[:20])


def test_mppi_is_deterministic_under_its_seed():
    ref = circle()
    a = simulate(MPPIController(PAPER, T0, params=SMALL_MPPI), make_plant("arc", T0), ref, (0.3, -0.2, 0.1))
    b = simulate(MPPIController(PAPER, T0, params=SMALL_MPPI), make_plant("arc", T0), ref, (0.3, -0.2, 0.1))
    assert np.array_equal(a["v"], b["v"]) and np.array_equal(a["w"], b["w"])
    other = MPPIParams(batch_size=64, time_steps=24, seed=1)
    c = simulate(MPPIController(PAPER, T0, params=other), make_plant("arc", T0), ref, (0.3, -0.2, 0.1))
    assert not np.array_equal(a["v"], c["v"])
    # reset() restores the seed: the same controller run twice gives the same commands.
    ctl = MPPIController(PAPER, T0, params=SMALL_MPPI)
    first = [ctl.step((0.3, -0.2, 0.1), ref, n).v for n in range(5)]
    ctl.reset()
    assert [ctl.step((0.3, -0.2, 0.1), ref, n).v for n in range(5)] == first


def _kernel_args(u, noise, pose=(0.0, 0.0, 0.0), path=None, step=4, goal=(10.0, 0.0)):
    """rollout_kernel's arguments: no acceleration limit, no reference (rx = ry = 0), bounds never binding."""
    nt = u.shape[0]
    path = np.column_stack((np.linspace(0.0, 3.0, 31), np.zeros(31))) if path is None else path
    return (u, noise, *pose, 0.0, 0.0, math.inf, math.inf, math.inf, math.inf, 0.05, np.zeros(nt), np.zeros(nt),
            np.array([-10.0, 10.0, 10.0, math.inf, 0.0]), path, step, np.asarray(goal, dtype=float))


@given(seed=st.integers(0, 2**32 - 1), spin=st.floats(0.0, 8.0))
@settings(max_examples=25, deadline=None)
def test_mppi_rollouts_carry_the_heading_by_rotations_exactly(seed, spin):
    # The kernel turns the heading's cos and sin by a rotation per step (no trigonometry per point); against
    # the plain mid-heading integration with cos and sin of every heading, up to rounding, also where the
    # half-turn is beyond the Taylor branch (|w| up to 8 rad/s: 0.2 rad at dt = 0.05 s).
    from boundtrack.baselines.mppi import _compiled

    rng = np.random.default_rng(seed)
    nt, nb = 56, 8
    u = np.column_stack((rng.uniform(-0.5, 0.5, nt), rng.uniform(-spin, spin, nt)))
    noise = np.zeros((2, nb, nt))
    noise[1] = rng.uniform(-1.0, 1.0, (nb, nt))
    pose = (0.3, -0.2, float(rng.uniform(-7, 7)))
    v, w, sums = _compiled("rollout_kernel")(*_kernel_args(u, noise, pose))
    for b in range(nb):
        x, y, th = pose
        for j in range(nt):
            mid = th + 0.5 * w[b, j] * 0.05
            x, y, th = x + v[b, j] * math.cos(mid) * 0.05, y + v[b, j] * math.sin(mid) * 0.05, th + w[b, j] * 0.05
        assert sums[b, 8] == pytest.approx(x, abs=1e-12) and sums[b, 9] == pytest.approx(y, abs=1e-12)
    assert np.array_equal(w, u[None, :, 1] + noise[1]) and np.array_equal(v, np.broadcast_to(u[:, 0], v.shape))


def test_mppi_path_align_matches_by_arc_length_as_nav2():
    # A straight rollout at 1.2 m/s along y = 0.2, path points every 0.1 m on y = 0 from the origin: every 4th
    # point (0.24 m of rollout apart) is matched to the path point nearest in arc length (the earlier one only
    # when strictly nearer), not to the nearest point. By hand: rollout x = 0.06 + 0.24 p, along = 0.24 p.
    from boundtrack.baselines.mppi import _compiled

    nt = 56
    u = np.column_stack((np.full(nt, 1.2), np.zeros(nt)))
    v, w, sums = _compiled("rollout_kernel")(*_kernel_args(u, np.zeros((2, 1, nt)), (0.0, 0.2, 0.0)))
    cum = np.arange(31) * 0.1
    dists = []
    for p in range(1, 14):  # strided points j = 4, 8, ..., 52
        along = 0.24 * p
        k = int(np.searchsorted(cum, along))  # first path point at or beyond `along`
        k = k - 1 if k > 0 and (k == len(cum) or along - cum[k - 1] < cum[k] - along) else min(k, len(cum) - 1)
        dists.append(math.hypot(0.06 + 0.24 * p - cum[k], 0.2))
    assert sums[0, 5] == pytest.approx(np.mean(dists), rel=1e-12)
    # nearest-point matching would give 0.2 + the rounding of x to the 0.1 m grid: a different number
    nearest = np.mean([math.hypot((0.06 + 0.24 * p) - round((0.06 + 0.24 * p) * 10) / 10, 0.2) for p in range(1, 14)])
    assert abs(sums[0, 5] - nearest) > 1e-3
    # the last point (x = 0.06 x 56 = 3.36 m) is nearest to the path's end, index 30; summed distance to the goal
    assert sums[0, 7] == 30 and sums[0, 8] == pytest.approx(3.36, rel=1e-12)
    assert sums[0, 6] == pytest.approx(sum(math.hypot(10.0 - 0.06 * (j + 1), 0.2) for j in range(nt)), rel=1e-12)


# --- RPP's regulated speed and Graceful's law against their formulas ---------------------------------------
def test_rpp_regulated_speed_against_its_formula():
    # Curvature heuristic: R = 1/|kappa| = 0.5 m below r_min = 0.9 m -> v R / r_min; above it, v unchanged.
    assert curvature_regulated(0.5, 2.0, 0.9) == pytest.approx(0.5 * 0.5 / 0.9)
    assert curvature_regulated(0.5, -2.0, 0.9) == pytest.approx(0.5 * 0.5 / 0.9)
    assert curvature_regulated(0.5, 1.0, 0.9) == 0.5 and curvature_regulated(0.5, 0.0, 0.9) == 0.5
    # Approach: 0.3 m left of the 0.6 m zone, 0.3 m to the end -> v 0.3 / 0.6; floored at the minimum speed.
    assert approach_regulated(0.5, 0.3, 0.3, 0.6, 0.05) == pytest.approx(0.25)
    assert approach_regulated(0.5, 0.01, 0.01, 0.6, 0.05) == pytest.approx(0.05)
    assert approach_regulated(0.5, 0.7, 0.7, 0.6, 0.05) == 0.5
    assert approach_regulated(0.02, 0.01, 0.01, 0.6, 0.05) == 0.02  # never faster than asked


def test_rpp_dynamic_window_picks_the_fastest_command_on_the_arc():
    inf = math.inf
    # No acceleration limit: v = min(v_reg, w_max / |kappa|) on w = kappa v.
    assert dynamic_window_command(2.0, 0.5, (0.0, 0.0), 0.5, 0.45, inf, inf) == pytest.approx((0.225, 0.45))
    assert dynamic_window_command(0.5, 0.5, (0.0, 0.0), 0.5, 0.45, inf, inf) == pytest.approx((0.5, 0.25))
    # Straight: the fastest v of the window, W = 0.
    assert dynamic_window_command(0.0, 0.4, (0.1, 0.0), 0.5, 0.45, 0.05, 0.1) == pytest.approx((0.15, 0.0))
    # Accelerations bind: from (0.1, 0) with dv = 0.05, dw = 0.1 and kappa = 1: v <= 0.15, w <= 0.1 -> (0.1, 0.1).
    assert dynamic_window_command(1.0, 0.5, (0.1, 0.0), 0.5, 0.45, 0.05, 0.1) == pytest.approx((0.1, 0.1))
    # The line misses the window (kappa = 5 from (0.3, 0): w <= 0.1 needs v <= 0.02 < 0.25): nearest corner.
    assert dynamic_window_command(5.0, 0.5, (0.3, 0.0), 0.5, 0.45, 0.05, 0.1) == pytest.approx((0.25, 0.1))


def test_graceful_law_against_its_formula():
    # Park & Kuipers Eq. 13 by hand: r = 1, phi = 0.3, delta = -0.2, k_phi = 2, k_delta = 1:
    # -(1 (-0.2 - atan(-0.6)) + (1 + 2 / 1.36) sin(-0.2)) = -(0.3404195 - 0.4908301) = 0.1504106 1/m.
    assert graceful_curvature(1.0, 0.3, -0.2, 2.0, 1.0) == pytest.approx(0.1504106111, rel=1e-9)
    assert graceful_curvature(2.0, 0.3, -0.2, 2.0, 1.0) == pytest.approx(0.1504106111 / 2, rel=1e-9)
    # Speed (Eq. 16): v_max / (1 + beta |kappa|^lambda), with beta = 0.4, lambda = 2, kappa = 1: 0.5 / 1.4; the
    # target 3 m away so neither the slowdown (3 / 1.5 > 1) nor the deceleration (sqrt(15) m/s) binds.
    p = GracefulParams()
    assert graceful_speed(1.0, 3.0, 0.5, p) == pytest.approx(0.5 / 1.4)
    assert graceful_speed(0.0, 0.3, 0.5, p) == pytest.approx(0.5 * 0.3 / 1.5)  # slowdown near the target
    assert graceful_speed(50.0, 3.0, 0.5, p) == pytest.approx(0.1)  # floored at v_linear_min
    # The explicit limit rule: w clamped to w_max, v = w / kappa (the curve kept).
    assert graceful_limit(2.0, 0.5, 0.45) == pytest.approx((0.225, 0.45))
    assert graceful_limit(0.5, 0.5, 0.45) == pytest.approx((0.5, 0.25))
    # Ego-polar coordinates: a target 1 m straight ahead with the robot's heading has r = 1, phi = delta = 0.
    assert ego_polar(0.0, 0.0, 0.3, math.cos(0.3), math.sin(0.3), 0.3) == pytest.approx((1.0, 0.0, 0.0), abs=1e-12)


# --- bounds under any state --------------------------------------------------------------------------------
STATE = dict(x=st.floats(-4, 4), y=st.floats(-4, 4), th=st.floats(-7, 7), n=st.integers(0, 599),
             v_max=st.floats(0.05, 2.0), w_max=st.floats(0.05, 3.0))


@pytest.mark.parametrize("make", [
    lambda lim: RPPController(lim, T0),
    lambda lim: RPPController(lim, T0, params=RPPParams(dynamic_window=True)),
    lambda lim: GracefulController(lim, T0),
    lambda lim: MPPIController(lim, T0, params=SMALL_MPPI),
], ids=["rpp", "rpp-dynamic-window", "graceful", "mppi"])
@settings(max_examples=examples(40), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(**STATE)
@example(x=0.0, y=0.0, th=0.0, n=0, v_max=0.05, w_max=0.05)
# Found by the derandomized run: kappa (w_max / kappa) rounded an ulp past w_max in RPP's window.
@example(x=0.0, y=0.0, th=1.5625, n=590, v_max=1.0, w_max=0.05078125)
@example(x=0.0, y=1.0, th=4.0, n=0, v_max=1.0, w_max=0.0546875)
def test_regulated_and_clipped_peers_never_leave_the_bounds(make, x, y, th, n, v_max, w_max):
    # Whatever the state, two samples in a row: |V| <= v_max, |W| <= w_max exactly (RPP and Graceful by their
    # regulation rule, MPPI by its clip after the optimisation).
    lim = Limits(v_max, w_max)
    ctl = make(lim)
    for k in (n, n + 1):
        cmd = ctl.step((x, y, th), circle(), k)
        assert abs(cmd.v) <= v_max and abs(cmd.w) <= w_max
        assert cmd.status in (Status.FREE, Status.CLIPPED)


@settings(max_examples=examples(25), deadline=None)
@given(**STATE)
@example(x=-4.0, y=4.0, th=3.0, n=0, v_max=2.0, w_max=3.0)
def test_nmpc_holds_every_limit_as_a_hard_constraint(x, y, th, n, v_max, w_max):
    # With the robot limits too (accelerations from rest, wheel speeds): the first two commands are inside
    # every one of them.
    pytest.importorskip("casadi")
    limits = Limits(v_max, w_max, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.6, track_width=0.33)
    ctl = NMPCController(limits, T0, params=NMPCParams(horizon=10, max_iter=15))
    prev = (0.0, 0.0)
    for k in (n, n + 1):
        cmd = ctl.step((x, y, th), circle(), k)
        assert abs(cmd.v) <= v_max and abs(cmd.w) <= w_max
        assert abs(cmd.v - prev[0]) <= 0.5 * T0 * (1 + 1e-12) and abs(cmd.w - prev[1]) <= 1.5 * T0 * (1 + 1e-12)
        assert abs(cmd.v) + 0.165 * abs(cmd.w) <= 0.6 * (1 + 1e-12)
        prev = (cmd.v, cmd.w)


# --- the path-following figures ----------------------------------------------------------------------------
def test_path_following_figures_by_hand():
    # A robot 0.1 m left of an x-axis path, every point: lateral RMSE 0.1 m. W = +,+,-,0,- changes sign once
    # (+ to -; the 0 is inside the dead band). V = 0, 0.1, 0.1, 0.3 from rest: dV = (0, 0.1, 0, 0.2), and
    # dW = (0.2, -0.2, -0.1, 0.1): effort (0.05 + 0.10) / T0 = 1.5; V's second differences 0, 0.1, -0.1, 0.2
    # -> max jerk 0.2 / T0^2 = 20 m/s^3.
    t = np.arange(4) * T0
    x = np.array([0.0, 0.5, 1.0, 2.0])
    y = np.full(4, 0.1)
    v = np.array([0.0, 0.1, 0.1, 0.3])
    w = np.array([0.2, 0.0, -0.1, 0.0])
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert cross_track(x, y, path) == pytest.approx(np.full(4, 0.1))
    assert sign_changes(np.array([0.2, 0.1, -0.3, 0.0, -0.1])) == 1
    f = path_following(t, x, y, v, w, path, T0, threshold=0.15)
    assert f["lateral_rmse"] == pytest.approx(0.1)
    assert f["w_sign_changes_per_min"] == pytest.approx(1 / (0.4 / 60.0))
    assert f["control_effort"] == pytest.approx(1.5)
    assert f["max_jerk"] == pytest.approx(0.2 / T0 ** 2)
    assert f["time_to_end"] == pytest.approx(3 * T0)  # within 0.15 m of (2, 0) at the last sample only


coords = st.floats(-20.0, 20.0, allow_nan=False)


@settings(max_examples=examples(200))
@given(path=st.lists(st.tuples(coords, coords), min_size=1, max_size=60),
       points=st.lists(st.tuples(coords, coords), min_size=1, max_size=40))
def test_cross_track_is_the_distance_to_the_nearest_segment(path, points):
    """The k-d tree search of :func:`cross_track` returns, for every point, the minimum over *all* segments of
    the distance to the segment (projection clipped to it), bit for bit: checked against every segment here
    (repeated vertices and a single-point path included)."""
    poly = np.array(path, dtype=float)
    pts = np.array(points, dtype=float)
    if poly.shape[0] == 1:
        want = np.hypot(pts[:, 0] - poly[0, 0], pts[:, 1] - poly[0, 1])
    else:
        a, d = poly[:-1], np.diff(poly, axis=0)
        dd = np.einsum("ij,ij->i", d, d)
        dd = np.where(dd > 0.0, dd, 1.0)
        px, py = pts[:, :1], pts[:, 1:]
        t = np.clip(((px - a[:, 0]) * d[:, 0] + (py - a[:, 1]) * d[:, 1]) / dd, 0.0, 1.0)
        want = np.hypot(px - a[:, 0] - t * d[:, 0], py - a[:, 1] - t * d[:, 1]).min(axis=1)
    np.testing.assert_array_equal(cross_track(pts[:, 0], pts[:, 1], poly), want)


def test_tuning_searches_integer_horizons_of_both_mpcs():
    for name in ("mpc", "nmpc"):
        cands = candidates(name, 12)
        assert cands[0] == {}
        horizons = [c["horizon"] for c in cands[1:]]
        assert all(isinstance(h, int) for h in horizons) and len(set(horizons)) > 3


def test_quick_compare_runs_every_controller(tmp_path, capsys):
    # Every controller of the line-up on the quick scenario (MPPI with the labelled quick batch size).
    out = tmp_path / "all"
    code = main(["compare", "--quick", "--plant", "arc", "--disturbance", "none", "--tuning-budget", "0",
                 "--no-optimal", "--no-figures", "--out", str(out)])
    assert code == 0
    with open(out / "comparison.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == ROW_COLUMNS and {r["controller"] for r in rows} == set(CONTROLLERS)
    by = {r["controller"]: r for r in rows}
    for c in ("boundtrack", "nmpc", "mppi", "rpp", "graceful"):
        assert int(by[c]["violations"]) == 0
        assert all(by[c][k] != "" for k in PATH_COLUMNS if k != "time_to_end")
    md = (out / "comparison.md").read_text()
    assert "Quick mode runs `mppi` reduced: batch_size = 500" in md and "## Path following" in md


def test_nmpc_does_not_care_whether_the_heading_is_wrapped():
    # A robot's odometry wraps theta to (-pi, pi]; the plant here does not. Same poses, headings 2 pi apart:
    # the same commands (the warm start follows the measured heading).
    pytest.importorskip("casadi")
    ref = circle()
    a = NMPCController(PAPER, T0, params=NMPCParams(horizon=10))
    b = NMPCController(PAPER, T0, params=NMPCParams(horizon=10))
    plant = make_plant("arc", T0)
    state = plant.initial((0.2, -0.1, 0.3))
    for n in range(6):
        ca = a.step(state, ref, n)
        cb = b.step((state[0], state[1], state[2] + (2.0 * math.pi if n % 2 else 0.0)), ref, n)
        assert (cb.v, cb.w) == pytest.approx((ca.v, ca.w), abs=1e-5)
        state = plant.step(state, ca.v, ca.w)

"""The constrained controller on a reference that turns in place (status ``turn``, ConstrainedController._turn).

A ``from_path(..., corners="stop")`` reference comes to rest at every corner and turns there, ``pd(n+1) = pd(n)``
with ``theta_d`` changing. Eq. 11 steers by positions only, so without the turn the robot held still through it
and lagged 1.1 m behind after each corner of the 2 m square (docs/paths.md). With it, the robot on the point sends
``V = 0`` exactly and ``W = wrap(theta_d(n+1) - theta) / T0`` inside every limit. The reference's turn is itself
inside every limit (its turn rate ramps within alpha_max, core/path.py), so a robot that starts on it follows
it sample for sample: on the arc plant (exact for constant V, W) the error is round-off, bounded here by 1e-9 m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boundtrack import Limits, from_path
from boundtrack.control import ConstrainedController, Status
from boundtrack.control.arrival import turn_in_place
from boundtrack.control.tracker import turns_in_place
from boundtrack.core.limits import SampleSteps, violations
from boundtrack.experiments.batched import fleet
from boundtrack.sim import ArcPlant, EulerPlant, simulate
from boundtrack.spec import load_spec
from conftest import examples

T0 = 0.1
SQUARE = np.array([[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]], float)
#: The robot limits of docs/paths.md's example.
ROBOT = Limits(v_max=0.5, w_max=0.45, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.6, track_width=0.33)
#: Round-off bound of the error (m) of a robot that starts on a feasible reference, on the arc plant.
ROUND_OFF = 1e-9


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _track(ref, limits: Limits, start: tuple[float, float, float], plant=ArcPlant, **options):
    ctl = ConstrainedController(limits, T0, **options)
    return simulate(ctl, plant(T0), ref, start)


def _turning(ref) -> np.ndarray:
    """Samples n < N-1 where the reference stays at its point and its heading changes (n to n+1)."""
    still = np.all(np.abs(np.diff(ref.xy, axis=0)) <= 1e-9, axis=1) & (np.diff(ref.theta) != 0.0)
    return np.flatnonzero(still)


def _assert_inside(run, limits: Limits) -> None:
    bad = {k: r for k, r in violations(run["v"], run["w"], limits, T0).items() if r["count"]}
    assert bad == {}


@pytest.mark.parametrize("start_heading", [None, -1.5, 3.0])
def test_square_with_stops_is_tracked_through_every_turn(start_heading):
    # Before the turn in place the error reached 1.1 m here (0.66 m after convergence); blended, 3.3 mm.
    ref = from_path(SQUARE, T0, ROBOT, corners="stop", start_heading=start_heading)
    th0 = float(ref.theta[0])
    run = _track(ref, ROBOT, (0.0, 0.0, th0))
    turning = _turning(ref)
    assert turning.size > 0
    status = np.asarray(run["status"])
    assert set(status[turning]) == {Status.TURN}  # every turning sample, and only those:
    assert np.flatnonzero(status == Status.TURN).tolist() == turning.tolist()
    assert np.all(run["v"][turning] == 0.0)  # exactly
    assert float(np.max(run["error"])) <= ROUND_OFF
    # The heading follows the reference's through the turns, to round-off.
    assert float(np.max(np.abs(_wrap(run["theta"] - ref.theta)))) <= ROUND_OFF
    _assert_inside(run, ROBOT)


def test_square_with_stops_on_the_euler_plant():
    # Euler is exact at V = 0 and along the straight sides: the same round-off bound.
    ref = from_path(SQUARE, T0, ROBOT, corners="stop")
    run = _track(ref, ROBOT, (0.0, 0.0, 0.0), plant=EulerPlant)
    assert float(np.max(run["error"])) <= ROUND_OFF
    assert np.all(run["v"][_turning(ref)] == 0.0)
    _assert_inside(run, ROBOT)


def test_a_robot_away_from_the_point_is_driven_there_by_eq11_first():
    # 0.3 m from the start point (> restart_tolerance 0.15 m): no turn in place until it is within it.
    ref = from_path(SQUARE, T0, ROBOT, corners="stop", start_heading=-1.5)
    ctl = ConstrainedController(ROBOT, T0)
    cmd = ctl.step((-0.3, 0.0, -1.5), ref, 0)
    assert cmd.status != Status.TURN and not math.isnan(cmd.kv)
    cmd = ctl.step((0.1, 0.0, -1.5), ref, 1)
    assert cmd.status == Status.TURN and math.isnan(cmd.kv) and math.isnan(cmd.kw)


@pytest.mark.parametrize("plant", [ArcPlant, EulerPlant])
def test_a_robot_started_off_the_reference_stays_within_the_restart_tolerance(plant):
    # 3.6 cm and 0.3 rad off at the start: it enters every turn within restart_tolerance (0.15 m) of the point
    # and holds its position through it (V = 0), so the error never exceeds it. Before the turn in place the
    # robot met the third corner 0.12 m off, Eq. 11 spiralled about the standing point and the error reached 2.6 m.
    ref = from_path(SQUARE, T0, ROBOT, corners="stop")
    run = _track(ref, ROBOT, (0.03, -0.02, 0.3), plant=plant)
    turning = _turning(ref)
    assert set(np.asarray(run["status"])[turning]) == {Status.TURN}
    # A robot that meets the turn still moving brakes at a_max to V = 0 exactly, and stays there.
    v = run["v"]
    for n in turning:
        assert v[n] == 0.0 or (n > 0 and abs(v[n]) == pytest.approx(abs(v[n - 1]) - ROBOT.a_max * T0))
    assert np.all(v[turning[np.diff(turning, append=-1) != 1]] == 0.0)  # the last sample of each turn
    assert float(np.max(run["error"])) < 0.15
    _assert_inside(run, ROBOT)


def test_turn_in_place_brakes_a_moving_robot_inside_the_limits():
    steps = SampleSteps.of(ROBOT, T0)
    # Still moving at 0.2 m/s: V can only drop by a_max T0 = 0.05 m/s; W is asked for 1 rad in one sample.
    v, w, w_want = turn_in_place(0.0, 1.0, 0.2, 0.0, ROBOT, steps, T0, reverse=False)
    assert w_want == pytest.approx(1.0 / T0)
    assert v == pytest.approx(0.15) and w == pytest.approx(0.15)  # alpha_max T0 = 0.15 rad/s
    # At rest: V = 0 exactly; the angle wraps (2 pi - 0.5 rad is -0.5: W turns clockwise, by alpha_max T0).
    v, w, w_want = turn_in_place(0.0, 2 * math.pi - 0.5, 0.0, 0.0, ROBOT, steps, T0, reverse=False)
    assert v == 0.0 and w_want == pytest.approx(-0.5 / T0) and w == pytest.approx(-0.15)
    # Turning at w_max already, asked for more: W stays at w_max.
    v, w, _ = turn_in_place(0.0, 1.0, 0.0, ROBOT.w_max, ROBOT, steps, T0, reverse=False)
    assert v == 0.0 and w == ROBOT.w_max
    # The wheels: |W| b / 2 <= u when V = 0.
    slow = Limits(1.0, 5.0, wheel_speed_max=0.3, track_width=0.5)
    v, w, _ = turn_in_place(0.0, 1.0, 0.0, 0.0, slow, SampleSteps.of(slow, T0), T0, reverse=False)
    assert v == 0.0 and w == pytest.approx(0.3 / 0.25)


legs_st = st.lists(st.tuples(st.floats(0.3, 3.0), st.floats(math.radians(30), math.radians(170)), st.booleans()),
                   min_size=1, max_size=4)


@settings(max_examples=examples(15))
@given(legs=legs_st, lim=st.sampled_from([ROBOT, Limits(0.5, 0.45), Limits(1.0, 2.0, a_max=1.0, alpha_max=3.0),
                                          Limits(1.0, 2.0, a_max=1.0, wheel_speed_max=0.3, track_width=0.5)]),
       start_heading=st.one_of(st.none(), st.floats(-3.1, 3.1)))
def test_random_polylines_with_stops_are_tracked_inside_every_limit(legs, lim, start_heading):
    heading, pts = 0.0, [np.zeros(2), np.array([1.0, 0.0])]
    for length, turn, left in legs:
        heading += turn if left else -turn
        pts.append(pts[-1] + length * np.array([math.cos(heading), math.sin(heading)]))
    ref = from_path(np.array(pts), T0, lim, corners="stop", start_heading=start_heading)
    run = _track(ref, lim, (0.0, 0.0, float(ref.theta[0])))
    turning = _turning(ref)
    assert np.all(run["v"][turning] == 0.0)
    assert set(np.asarray(run["status"])[turning]) <= {Status.TURN}
    assert float(np.max(run["error"])) <= 1e-6
    _assert_inside(run, lim)


@pytest.mark.parametrize("name", ["paper-4.4-nlp", "paper-4.1-square", "figure-eight"])
def test_the_scenarios_never_turn_in_place_and_stop_corners_run_batched_too(name):
    # The scenarios' references always move between samples: the turn never acts there (their runs are as
    # before, bit for bit). A stop-and-turn reference runs on the batched engine as on the scalar loop.
    from boundtrack.experiments.batched import execute_batch
    from boundtrack.experiments.run import execute
    from boundtrack.sim import batch

    spec = load_spec(name)
    assert turns_in_place(spec.build_reference()).size == 0
    stop = from_path(SQUARE, spec.sample_time, spec.limits.build(), corners="stop")
    assert turns_in_place(stop).tolist() == _turning(stop).tolist() != []
    if name == "paper-4.4-nlp" and batch.available():
        fleet([spec], [stop])  # accepted
        _, scalar = execute(spec, reference=stop)
        got = execute_batch([spec], [stop])[0]
        assert scalar["status_counts"]["turn"] > 0 and got["status_counts"] == scalar["status_counts"]
        assert got["iae"] == scalar["iae"] and got["max_error"] == scalar["max_error"]

"""The floor planning (``plan``): its choice against independent rollouts, the bounds it keeps, its errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boundtrack.control import sample
from boundtrack.control.tracker import ConstrainedController
from boundtrack.core.params import Limits
from boundtrack.core.reference import from_segments
from boundtrack.experiments.compare.catalogue import scenario_catalogue
from boundtrack.experiments.compare.runs import run_one
from boundtrack.sim.loop import simulate
from boundtrack.sim.plants import ArcPlant, PioneerPlant

T0 = 0.1
LIMITS = Limits(0.5, 0.45)
#: An arc, a straight, a turn the other way: a reference whose good floor depends on where the robot starts.
REF = from_segments((0.0, 0.0), [(0.3, 0.2, 4.0), (0.35, 0.0, 3.0), (0.3, -0.3, 5.0)], T0)
#: The tuned options of the comparison's boundtrack row but the planning (tuning.json).
TUNED = {"kv_min": 0.913, "kw_min": 0.8474, "speed_law": "projected", "direction": "reverse", "observer": 0.1716}

pose = st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))


def _window_errors(start, floor, horizon, options):
    """The sum of |pd(k) - p(k)|, k = 0..horizon-1, of the controller with floor ``kv_min`` (no planning) from
    ``start`` on the exact unicycle: what the planner's rollout of that floor should find, run by ``simulate``."""
    ctl = ConstrainedController(LIMITS, T0, **{**options, "kv_min": floor})
    run = simulate(ctl, ArcPlant(T0), REF, start, steps=horizon)
    return sum(run["error"].tolist())  # in order, as the planner adds them (equal floors tie bit for bit)


@settings(max_examples=40, deadline=None)
@given(start=pose, horizon=st.integers(5, 40), options=st.sampled_from([{}, TUNED]))
def test_the_first_choice_is_the_floor_whose_closed_loop_has_the_least_error(start, horizon, options):
    # At the first sample the controller's state is the reset one, so each floor's rollout is that floor's own
    # closed loop from the start: the choice is their argmin (ties: the configured floor, then the ladder).
    ctl = ConstrainedController(LIMITS, T0, **options, plan=horizon * T0)
    kv0 = ctl.gains.kv_min
    floors = (kv0, *sample.PLAN_FLOORS)
    sums = [_window_errors(start, f, horizon, options) for f in floors]
    x, y, th = start
    got = sample.plan_floor(list(ctl._state), ctl._options, x, y, th, 0, len(REF) - 1, REF.xy, REF.theta,
                            (0.0, 0.0, 0.0), ctl._solver, ctl.settings)
    want = floors[int(np.argmin(sums))]  # argmin: the first of equal sums
    assert got == want, (sums, got)
    assert ctl.settings["kv_min"][0] == kv0  # the rollouts leave the settings as they were


def test_a_far_start_plans_a_lower_floor_than_the_configured_one():
    # Not vacuous: from 1.1 m off, a lower floor converges faster over a 3 s window (sums 15.05, 12.40, 12.65 m
    # for kv_min 0.92, 0.7, 0.5 by the closed loops above), and the planner picks 0.7.
    ctl = ConstrainedController(LIMITS, T0, plan=3.0)
    sums = [_window_errors((0.8, -0.8, 2.0), f, 30, {}) for f in (0.92, *sample.PLAN_FLOORS)]
    assert int(np.argmin(sums)) == 1
    got = sample.plan_floor(list(ctl._state), ctl._options, 0.8, -0.8, 2.0, 0, len(REF) - 1, REF.xy, REF.theta,
                            (0.0, 0.0, 0.0), ctl._solver, ctl.settings)
    assert got == 0.7
    # The choice holds in the controller's state until the next planning sample; reset forgets it.
    ctl.step((0.8, -0.8, 2.0), REF, 0)
    assert ctl._state[sample.PLAN_KV] == 0.7
    ctl.reset()
    assert math.isnan(ctl._state[sample.PLAN_KV])
    # And the planned run, re-choosing at every sample, converges faster than the configured floor's.
    planned = simulate(ConstrainedController(LIMITS, T0, plan=3.0), ArcPlant(T0), REF, (0.8, -0.8, 2.0), steps=30)
    assert float(np.sum(planned["error"])) < 0.95 * sums[0]


@settings(max_examples=30, deadline=None)
@given(start=pose, plan=st.sampled_from([1.0, 3.0, 5.0]), options=st.sampled_from([{}, TUNED]),
       pioneer=st.booleans())
def test_planned_commands_stay_inside_the_bounds_and_the_settings_are_restored(start, plan, options, pioneer):
    ctl = ConstrainedController(LIMITS, T0, **options, plan=plan)
    kv0 = ctl.gains.kv_min
    plant = PioneerPlant(T0) if pioneer else ArcPlant(T0)
    run = simulate(ctl, plant, REF, start)
    v_lo = -LIMITS.v_max if ctl.direction == "reverse" else 0.0
    assert np.all(run["v"] >= v_lo) and np.all(run["v"] <= LIMITS.v_max)
    assert np.all(np.abs(run["w"]) <= LIMITS.w_max)
    assert ctl.settings["kv_min"][0] == kv0
    # Where it planned, kv is at least the chosen floor: one of the ladder's (the NLP keeps kv >= kv_min).
    kv = run["kv"][np.isfinite(run["kv"])]
    assert np.all(kv >= min(sample.PLAN_FLOORS) - 1e-12)


def test_planning_leaves_a_robot_on_the_reference_alone():
    # Within PLAN_ERROR of the reference from the first sample: the planning never runs, so the run is the one
    # without it, bit for bit.
    start = (0.005, -0.004, 0.0)  # 6 mm from the first point (0, 0), along its heading
    a = simulate(ConstrainedController(LIMITS, T0, **TUNED), ArcPlant(T0), REF, start)
    b = simulate(ConstrainedController(LIMITS, T0, **TUNED, plan=5.0), ArcPlant(T0), REF, start)
    assert float(np.max(a["error"])) < sample.PLAN_ERROR
    for c in ("x", "y", "theta", "v", "w", "kv", "kw"):
        assert np.array_equal(a[c], b[c], equal_nan=True), c


def test_planning_shortens_the_convergence_where_docs_measure_it():
    # docs/results.md: on random-02 (arc, no disturbance) the tuned options' IAE is 0.391 m s without the
    # planning and 0.211 with a 5 s window (measured 2026-12-21); 5 % tolerance.
    scn = scenario_catalogue()["random-02"]
    off = run_one(scn, "boundtrack", "arc", "none", {**TUNED, "preview": 0.8919, "plan": 0.0}).row
    on = run_one(scn, "boundtrack", "arc", "none", {**TUNED, "preview": 0.8919, "plan": 5.0}).row
    assert off["iae"] == pytest.approx(0.391, rel=0.05)
    assert on["iae"] == pytest.approx(0.211, rel=0.05)
    assert on["violations"] == off["violations"] == 0


def test_bad_plan_values_are_refused_with_their_name():
    with pytest.raises(ValueError, match=r"^plan: must be >= 0 s"):
        ConstrainedController(LIMITS, T0, plan=-1.0)
    with pytest.raises(ValueError, match=r"^plan: needs method 'exact'"):
        ConstrainedController(LIMITS, T0, plan=2.0, method="slsqp")
    with pytest.raises(ValueError, match=r"^plan: "):
        ConstrainedController(LIMITS, T0, plan=math.nan)

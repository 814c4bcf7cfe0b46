"""References of Secs. 4.1-4.4: Eq. 12 builders, the square, the figure-eight, resampling; and a reference a client can
trust: absolute time, the end-of-trajectory policy, the feasibility check of every limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from boundtrack.core.params import Limits
from boundtrack.core.reference import figure_eight, from_samples, from_segments, from_velocities
from boundtrack.io.reference_csv import read_reference_csv


def test_line_circle_eq12_and_feedforward(ref_41):
    # Source: docs/design.md (durations fitted to Table I) - 30 s line + 52.9 s circle at 0.3 m/s, T0 0.1 ->
    # 300 + 529 steps + 1 sample.
    assert len(ref_41) == 830
    assert ref_41.point(0) == (0.2, 0.2)
    assert np.allclose(ref_41.xy[300], (0.2 + 0.3 * 30, 0.2), atol=1e-9)  # straight along x for 30 s
    assert np.allclose(ref_41.v, 0.3, atol=1e-12)  # Eq. 13
    assert np.allclose(ref_41.w[:300], 0.0) and np.allclose(ref_41.w[300:-1], 0.25, atol=1e-9)  # Eq. 14
    assert np.allclose(ref_41.speeds(), 0.3, atol=1e-12)
    assert ref_41.first_violation(Limits(0.5, 0.45)) is None
    bad = ref_41.first_violation(Limits(0.29, 0.45))
    assert (bad.limit, bad.sample, bad.time) == ("v_max", 0, 0.0)


def test_from_velocities_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="v, w"):
        from_velocities((0, 0), [0.1, 0.2], [0.0], 0.1)
    with pytest.raises(ValueError, match="sample_time"):
        from_segments((0, 0), [(0.3, 0, 1)], 0.0)
    with pytest.raises(ValueError, match="segments"):
        from_segments((0, 0), [(0.3, 0, -1)], 0.1)


def test_first_violation_names_first_fast_sample():
    ref = from_segments((0, 0), [(0.3, 0, 2.0), (0.8, 0, 1.0)], 0.1)
    bad = ref.first_violation(Limits(0.5, 0.45))
    assert bad.time == pytest.approx(2.0) and bad.limit == "v_max" and bad.value == pytest.approx(0.8)
    assert str(bad) == "reference: needs |V| = 0.8 m/s at t = 2 s, above v_max = 0.5 m/s"



def test_first_infeasible_time_of_0_1_0_still_works_and_warns():
    # 0.1.0's API: the time of the first step faster than v_max (speed only), now a deprecated alias of the
    # speed check of first_violation. The reference is 0.3 m/s for 2 s, then 0.8 m/s (step 20 at t = 2 s).
    ref = from_segments((0, 0), [(0.3, 0, 2.0), (0.8, 0, 1.0)], 0.1)
    with pytest.warns(DeprecationWarning, match=r"deprecated since boundtrack 0\.2\.0.*first_violation"):
        t = ref.first_infeasible_time(0.5)
    assert t == pytest.approx(2.0) == ref.first_violation(Limits(0.5, 0.45)).time
    with pytest.warns(DeprecationWarning):
        assert ref.first_infeasible_time(0.8) is None  # exactly at the limit: feasible (1e-9 round-off slack)
    with pytest.warns(DeprecationWarning):
        # The turn rate is not checked, as in 0.1.0: the line-circle's 0.25 rad/s passes any v_max >= 0.3.
        assert from_segments((0, 0), [(0.3, 0, 1.0), (0.3, 0.25, 1.0)], 0.1).first_infeasible_time(0.3) is None

# Source of the numbers below: the line-circle of Section 4.1, V = 0.3 m/s, W jumps 0 -> 0.25 rad/s at t = 30 s
# (sample 300): dW/dt = 0.25 / 0.1 = 2.5 rad/s^2 there, wheels V + W b/2 = 0.3 + 0.25 * 0.2 = 0.35 m/s (b = 0.4).
@pytest.mark.parametrize("limits, message", [
    (Limits(0.5, 0.2), "reference: needs |W| = 0.25 rad/s at t = 30 s, above w_max = 0.2 rad/s"),
    (Limits(0.5, 0.45, alpha_max=1.0),
     "reference: needs |dW/dt| = 2.5 rad/s^2 at t = 30 s, above alpha_max = 1 rad/s^2"),
    (Limits(0.5, 0.45, wheel_speed_max=0.33, track_width=0.4),
     "reference: needs wheel speed |V| + |W| b/2 = 0.35 m/s at t = 30 s, above wheel_speed_max = 0.33 m/s"),
])
def test_first_violation_covers_w_wheels_and_accelerations(ref_41, limits, message):
    bad = ref_41.first_violation(limits)
    assert str(bad) == message
    assert bad.sample == 300 and ref_41.t[bad.sample] == pytest.approx(30.0)
    # A limit just above what the reference needs passes.
    assert ref_41.first_violation(Limits(0.5, 0.26, alpha_max=2.6, wheel_speed_max=0.36, track_width=0.4)) is None


def test_first_violation_linear_acceleration_and_earliest_limit():
    # 0.3 -> 0.5 m/s at t = 2 s: dV/dt = 0.2 / 0.1 = 2 m/s^2 at sample 20; the W limit (0.25 rad/s from
    # t = 3 s) fails later, so the acceleration is reported.
    ref = from_segments((0, 0), [(0.3, 0, 2.0), (0.5, 0, 1.0), (0.5, 0.25, 1.0)], 0.1)
    bad = ref.first_violation(Limits(0.5, 0.2, a_max=1.0))
    assert str(bad) == "reference: needs |dV/dt| = 2 m/s^2 at t = 2 s, above a_max = 1 m/s^2"
    assert ref.first_violation(Limits(0.5, 0.2)).limit == "w_max"
    assert ref.first_violation(Limits(0.5, 0.45, a_max=2.0 + 1e-6)) is None


def test_build_reference_tracks_or_refuses_when_strict(tmp_path):
    from boundtrack.spec import spec_from_dict, with_changes

    scn = spec_from_dict({"limits": {"v_max": 0.5, "w_max": 0.2},
                              "reference": {"kind": "segments", "segments": [[0.3, 0.0, 3.0], [0.3, 0.25, 2.0]]}})
    ref = scn.build_reference()  # asks more than w_max: tracked with bounded commands, not refused
    # Source: W = 0.25 rad/s on the 20 samples of the second segment (30-49) against w_max = 0.2.
    assert ref.violations(Limits(0.5, 0.2)) == {"w_max": {"count": 20, "first_time": pytest.approx(3.0),
                                                              "max_value": pytest.approx(0.25), "bound": 0.2,
                                                              "unit": "rad/s"}}
    assert ref.violations(Limits(0.5, 0.45)) == {}
    with pytest.raises(ValueError, match=r"^reference: needs \|W\| = 0.25 rad/s at t = 3 s, above w_max = 0.2 rad/s "
                                         r"\(refused: run.strict_reference\)"):
        with_changes(scn, {("run", "strict_reference"): True}).build_reference()
    with pytest.raises(ValueError, match="run.strict_reference: refuses what allow_infeasible_reference accepts"):
        with_changes(scn, {("run", "strict_reference"): True, ("allow_infeasible_reference",): True})


def test_square_on_its_sides_with_heading_jumps(ref_square):
    xy = ref_square.xy - (1.0, 1.0)
    on_side = (np.isclose(xy[:, 0], 0, atol=1e-9) | np.isclose(xy[:, 0], 4, atol=1e-9)
               | np.isclose(xy[:, 1], 0, atol=1e-9) | np.isclose(xy[:, 1], 4, atol=1e-9))
    assert on_side.all()
    assert xy.min() >= -1e-9 and xy.max() <= 4 + 1e-9
    jumps = np.diff(ref_square.theta)
    assert np.sum(np.isclose(jumps, math.pi / 2)) + np.sum(np.isclose(jumps, -3 * math.pi / 2)) == 7
    assert ref_square.duration == pytest.approx(2 * 16 / 0.3, abs=0.1)
    assert np.all(ref_square.speeds() <= 0.3 + 1e-12)


def test_figure_eight_peak_speed():
    ref = figure_eight((0, 0), 2.0, 0.4, 0.1)
    assert ref.speeds().max() == pytest.approx(0.4, rel=1e-3)
    assert ref.speeds().max() <= 0.4 + 1e-12


def test_from_samples_resamples_and_validates():
    t = np.array([0.0, 1.0, 2.5])
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.5]])
    ref = from_samples(t, xy, 0.5)
    assert len(ref) == 6
    assert np.allclose(ref.xy[2], (1.0, 0.0)) and np.allclose(ref.xy[-1], (1.0, 1.5))
    assert ref.theta[0] == pytest.approx(0.0) and ref.theta[3] == pytest.approx(math.pi / 2)
    with pytest.raises(ValueError, match="strictly increasing"):
        from_samples(np.array([0.0, 1.0, 1.0]), xy, 0.5)
    with pytest.raises(ValueError, match="NaN"):
        from_samples(t, np.array([[0.0, 0.0], [np.nan, 0.0], [1.0, 1.0]]), 0.5)


def test_end_hold_keeps_the_last_point_with_zero_feed_forward(ref_41):
    last = len(ref_41) - 1
    assert ref_41.end == "hold"
    p = ref_41.point(last)
    for k in (1, 2, 10):
        assert ref_41.point(last + k) == p
    assert ref_41.window(last + 1) == (p, p, p)
    # The law's look-ahead at the last samples continues the last step (docs/design.md): pd(N) = 2 pd(N-1) - pd(N-2).
    p0, p1 = np.array(ref_41.point(last - 1)), np.array(p)
    w = ref_41.window(last)
    assert w[0] == p and np.allclose(w[1], 2 * p1 - p0) and np.allclose(w[2], 3 * p1 - 2 * p0)
    assert ref_41.window(last - 1)[1] == p
    st = ref_41.state(last + 3)
    assert (st.x, st.y, st.theta, st.v, st.w) == (*p, ref_41.theta[last], 0.0, 0.0)
    inside = ref_41.state(10)
    assert (inside.v, inside.w) == (ref_41.v[10], ref_41.w[10])
    with pytest.raises(ValueError, match="n: sample index must be >= 0"):
        ref_41.point(-1)


def test_end_error_raises_naming_the_sample(ref_41):
    ref = ref_41.with_end("error")
    last = len(ref) - 1
    assert ref.window(last) == ref_41.window(last)  # every sample of a run, look-ahead included
    with pytest.raises(ValueError, match=rf"reference: sample {last + 1} \(t = 83 s\) is past the last sample "
                                         rf"{last} \(t = 82.9 s\) and the reference's end policy is 'error'"):
        ref.window(last + 1)
    with pytest.raises(ValueError, match=rf"reference: sample {last + 3} "):
        ref.point(last + 3)
    with pytest.raises(ValueError, match="end: expected one of hold, error"):
        ref_41.with_end("extrapolate")


def test_absolute_time_of_the_first_sample_is_kept(tmp_path):
    # A CSV starting at t = 12.5 s: the reference, and a run on it, are logged from 12.5 s.
    rows = ["t,x,y"] + [f"{12.5 + 0.5 * k},{0.1 * k},0" for k in range(11)]
    (tmp_path / "late.csv").write_text("\n".join(rows) + "\n")
    ref = read_reference_csv(tmp_path / "late.csv", 0.1)
    assert ref.t[0] == 12.5 and ref.t[-1] == pytest.approx(17.5) and ref.duration == pytest.approx(5.0)
    assert from_samples(np.array([-3.0, -1.0]), np.array([[0.0, 0.0], [0.2, 0.0]]), 0.5).t.tolist() == [
        -3.0, -2.5, -2.0, -1.5, -1.0]
    later = ref.shifted(20)
    assert later.t[0] == pytest.approx(14.5) and np.allclose(later.xy, ref.xy[20:])

    from boundtrack.control import ConstrainedController
    from boundtrack.sim import make_plant, simulate

    run = simulate(ConstrainedController(Limits(0.5, 0.45), 0.1), make_plant("arc", 0.1), ref, (0.0, 0.0, 0.0))
    assert run["t"][0] == 12.5 and run["t"][-1] == pytest.approx(17.5)


def test_reference_time_grid_is_checked(ref_41):
    import dataclasses

    t = ref_41.t.copy()
    t[5] += 0.01
    with pytest.raises(ValueError, match="t: expected one sample every sample_time"):
        dataclasses.replace(ref_41, t=t)

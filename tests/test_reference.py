"""References of SPEC §5: Eq. 12 builders, the square, the figure-eight, resampling, extrapolation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from boundtrack.core.reference import figure_eight, from_samples, from_segments, from_velocities


def test_line_circle_eq12_and_feedforward(ref_41):
    # Source: SPEC §5 - 30 s line + 52.9 s circle at 0.3 m/s, T0 0.1 -> 300 + 529 steps + 1 sample.
    assert len(ref_41) == 830
    assert ref_41.point(0) == (0.2, 0.2)
    assert np.allclose(ref_41.xy[300], (0.2 + 0.3 * 30, 0.2), atol=1e-9)  # straight along x for 30 s
    assert np.allclose(ref_41.v, 0.3, atol=1e-12)  # Eq. 13
    assert np.allclose(ref_41.w[:300], 0.0) and np.allclose(ref_41.w[300:-1], 0.25, atol=1e-9)  # Eq. 14
    assert np.allclose(ref_41.speeds(), 0.3, atol=1e-12)
    assert ref_41.first_infeasible_time(0.5) is None
    assert ref_41.first_infeasible_time(0.29) == 0.0


def test_from_velocities_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="v, w"):
        from_velocities((0, 0), [0.1, 0.2], [0.0], 0.1)
    with pytest.raises(ValueError, match="sample_time"):
        from_segments((0, 0), [(0.3, 0, 1)], 0.0)
    with pytest.raises(ValueError, match="segments"):
        from_segments((0, 0), [(0.3, 0, -1)], 0.1)


def test_first_infeasible_time_names_first_fast_sample():
    ref = from_segments((0, 0), [(0.3, 0, 2.0), (0.8, 0, 1.0)], 0.1)
    assert ref.first_infeasible_time(0.5) == pytest.approx(2.0)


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


def test_point_extrapolates_past_the_end(ref_41):
    last = len(ref_41) - 1
    p1, p0 = np.array(ref_41.point(last)), np.array(ref_41.point(last - 1))
    assert np.allclose(ref_41.point(last + 1), 2 * p1 - p0)  # pd(n+2) = 2 pd(n+1) - pd(n) (SPEC §2)
    assert np.allclose(ref_41.point(last + 3), p1 + 3 * (p1 - p0))
    w = ref_41.window(last)
    assert w[0] == ref_41.point(last)

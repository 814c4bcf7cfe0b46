"""Paths to timed references: from_path's limits, time-optimality, corners within a tolerance, smoothing, and
``--path``.

The limits of a timed reference are measured here from its samples by the test's own code (``_measure``), and
the time-optimal durations come from analytic profiles of the ideal geometry, never from boundtrack's profile.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from boundtrack import Limits, from_path, from_samples
from boundtrack.cli.main import main
from boundtrack.core.path import estimate_noise, smooth_path, speed_profile
from conftest import examples

T0 = 0.1
# Relative slack for limits measured on samples: float round-off only (the reference is built to pass them).
RTOL = 1e-9


def _measure(xy: np.ndarray, theta: np.ndarray, t0: float, track_width: float = 0.0) -> dict[str, np.ndarray]:
    """What a robot needs to follow samples (xy (N, 2), theta (N,)) every t0 s, from the samples alone.

    V = |step| / T0; W = wrapped heading change / T0 (Eq. 14); the feed-forward speed is the step projected on
    the heading (Eq. 13); accelerations are their changes per sample; wheels V + |W| b/2.
    """
    step = np.diff(xy, axis=0)
    speed = np.hypot(step[:, 0], step[:, 1]) / t0
    turn = (np.diff(theta) + np.pi) % (2 * np.pi) - np.pi
    w = turn / t0
    v_ff = (step[:, 0] * np.cos(theta[:-1]) + step[:, 1] * np.sin(theta[:-1])) / t0
    return {"v": speed, "w": np.abs(w), "a": np.abs(np.diff(v_ff)) / t0, "alpha": np.abs(np.diff(w)) / t0,
            "wheel": speed + 0.5 * track_width * np.abs(w)}


def _assert_within(ref, lim: Limits) -> None:
    m = _measure(ref.xy, ref.theta, ref.sample_time, lim.track_width or 0.0)
    assert m["v"].max() <= lim.v_max * (1 + RTOL)
    assert m["w"].max() <= lim.w_max * (1 + RTOL)
    if lim.a_max is not None and m["a"].size:
        assert m["a"].max() <= lim.a_max * (1 + RTOL)
    if lim.alpha_max is not None and m["alpha"].size:
        assert m["alpha"].max() <= lim.alpha_max * (1 + RTOL)
    if lim.wheel_speed_max is not None:
        assert m["wheel"].max() <= lim.wheel_speed_max * (1 + RTOL)


# --- a 90 degree corner: straight, quarter circle, straight ------------------------------------------------
R, LEG = 0.5, 2.0


def _corner(h: float = 0.02) -> np.ndarray:
    """Points every ~h m on a 2 m straight along x, a quarter circle of radius R, and a 2 m straight along y."""
    a = np.arange(0.0, LEG, h)
    th = np.arange(0.0, math.pi / 2, h / R)
    b = np.arange(0.0, LEG + 1e-9, h)
    return np.vstack((np.column_stack((a, np.zeros_like(a))),
                      np.column_stack((LEG + R * np.sin(th), R - R * np.cos(th))),
                      np.column_stack((np.full_like(b, LEG + R), R + b))))


def _distance_to_corner(p: np.ndarray) -> np.ndarray:
    """Distance (m) of points p (N, 2) from the ideal straight-arc-straight curve."""
    d1 = np.hypot(np.clip(p[:, 0], 0, LEG) - p[:, 0], p[:, 1])
    d3 = np.hypot(p[:, 0] - (LEG + R), np.clip(p[:, 1], R, R + LEG) - p[:, 1])
    ang = np.arctan2(p[:, 0] - LEG, R - p[:, 1])  # angle from the arc's centre (LEG, R), 0 at the arc's start
    on_arc = (ang >= 0) & (ang <= math.pi / 2)
    d2 = np.where(on_arc, np.abs(np.hypot(p[:, 0] - LEG, p[:, 1] - R) - R), np.inf)
    return np.minimum(np.minimum(d1, d3), d2)


def _optimal_duration(lengths: list[float], caps: list[float], a_max: float, n: int = 400_000) -> float:
    """Time-optimal duration from rest to rest over segments of constant speed caps, |dV/dt| <= a_max.

    The optimal speed is the lowest of the envelopes sqrt(c_j^2 + 2 a |s - segment j|) over the segments (a point
    mass with piecewise-constant speed caps), integrated as T = int ds / v by the midpoint rule on n cells.
    """
    edges = np.concatenate(([0.0], np.cumsum(lengths)))
    total = edges[-1]
    s = (np.arange(n) + 0.5) * total / n
    v = np.minimum(np.sqrt(2 * a_max * s), np.sqrt(2 * a_max * (total - s)))
    for j, cap in enumerate(caps):
        dist = np.maximum(np.maximum(edges[j] - s, s - edges[j + 1]), 0.0)
        v = np.minimum(v, np.sqrt(cap**2 + 2 * a_max * dist))
    return float(np.sum(total / n / v))


def test_corner_within_limits_and_no_slower_than_the_time_optimal_profile():
    lim = Limits(v_max=0.5, w_max=0.45, a_max=0.5)
    ref = from_path(_corner(), T0, lim)
    _assert_within(ref, lim)
    # Source: analytic profile of the ideal corner; on the arc |W| = V / R <= w_max caps V at w_max R = 0.225 m/s.
    best = _optimal_duration([LEG, math.pi / 2 * R, LEG], [0.5, lim.w_max * R, 0.5], lim.a_max)
    assert 12.7 < best < 12.9  # hand check: 2 x 1 s ramps, 2 x 0.55 s to/from 0.225 m/s, 3.49 s arc, 6.2 s cruise
    assert ref.duration <= 1.05 * best
    # ... and it is the user's corner, not a shortcut: every sample within 2 mm of the ideal curve.
    assert _distance_to_corner(ref.xy).max() < 2e-3
    assert np.allclose(ref.xy[0], (0.0, 0.0), atol=1e-9) and np.allclose(ref.xy[-1], (LEG + R, R + LEG), atol=1e-9)


def test_corner_with_every_limit_enabled():
    lim = Limits(v_max=0.5, w_max=0.45, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.6, track_width=0.33)
    ref = from_path(_corner(), T0, lim)
    _assert_within(ref, lim)
    assert ref.first_violation(lim) is None
    # More limits cannot make it faster than the profile without alpha and wheel limits (same analytic bound).
    assert ref.duration >= _optimal_duration([LEG, math.pi / 2 * R, LEG], [0.5, lim.w_max * R, 0.5], 0.5) - T0


def test_straight_line_is_the_trapezoid_profile():
    # Source: accelerate at a to v_max, cruise, brake: T = L / v_max + v_max / a = 3/0.5 + 0.5/0.5 = 7 s.
    xy = np.column_stack((np.linspace(0.0, 3.0, 31), np.zeros(31)))
    ref = from_path(xy, T0, Limits(v_max=0.5, w_max=0.45, a_max=0.5))
    assert 7.0 - 1e-9 <= ref.duration <= 7.0 + T0 + 1e-9  # whole samples: at most one more
    assert np.allclose(ref.theta, 0.0) and np.allclose(ref.w, 0.0)


def test_start_and_end_speeds_and_absolute_start_time():
    xy = np.column_stack((np.linspace(0.0, 3.0, 31), np.zeros(31)))
    lim = Limits(v_max=0.5, w_max=0.45, a_max=0.5)
    ref = from_path(xy, T0, lim, start_speed=0.3, end_speed=0.3, start_time=12.5)
    assert ref.t[0] == 12.5 and ref.t[1] == pytest.approx(12.6)
    v = ref.speeds()
    # The first and last steps average a speed ramping at most a T0 = 0.05 m/s from 0.3 m/s.
    assert 0.29 <= v[0] <= 0.36 and 0.29 <= v[-1] <= 0.36
    rest = from_path(xy, T0, lim)
    assert v[0] > rest.speeds()[0] and ref.duration < rest.duration
    with pytest.raises(ValueError, match="start_speed"):
        from_path(xy, T0, lim, start_speed=0.8)


# --- coarse and noisy waypoints ----------------------------------------------------------------------------
RC = 1.2  # Section 4.1's circle: 0.3 m/s at 0.25 rad/s


def _circle_waypoints(every: float = 0.2, duration: float = 30.0) -> np.ndarray:
    t = np.arange(0.0, duration + 1e-9, every)
    return np.column_stack((RC * np.sin(0.3 * t / RC), RC - RC * np.cos(0.3 * t / RC)))


def _total_variation(w: np.ndarray) -> float:
    return float(np.abs(np.diff(w[:-1])).sum())


def test_coarse_waypoints_give_a_smooth_turn_rate():
    xy = _circle_waypoints()  # one point every 0.2 s of the circle at 0.3 m/s: 6 cm apart
    # Today's resampling of the same points (timed): a polyline, W alternates between 0 and 0.5 rad/s.
    polyline = from_samples(np.arange(xy.shape[0]) * 0.2, xy, T0)
    assert _total_variation(polyline.w) > 100
    lim = Limits(v_max=0.3, w_max=0.45, a_max=0.5)
    ref = from_path(xy, T0, lim)
    _assert_within(ref, lim)
    # The spline through the points: within the tolerance (the chords' sagitta, 0.4 mm) and faster than a blend at
    # every point.
    assert ref.geometry == "interpolated" and ref.deviation <= 1e-3
    # W = kappa V with kappa = 1/RC: it rises once to 0.25 rad/s and falls once, so TV <= 2 v_max / RC, and
    # |dW/dt| = kappa |dV/dt| <= a_max / RC (1 % for the chord of a sample against the arc).
    assert _total_variation(ref.w) <= 2 * lim.v_max / RC * 1.01
    assert np.abs(np.diff(ref.w[:-1])).max() / T0 <= lim.a_max / RC * 1.01
    assert np.abs(np.hypot(ref.xy[:, 0], ref.xy[:, 1] - RC) - RC).max() < 1e-4  # on the circle


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_noisy_waypoints_are_smoothed(seed):
    sigma = 0.01
    rng = np.random.default_rng(seed)
    xy = _circle_waypoints() + rng.normal(0.0, sigma, (151, 2))
    assert estimate_noise(xy) == pytest.approx(sigma, rel=0.25)  # 151 points: MAD's spread ~ 10 %
    lim = Limits(v_max=0.3, w_max=0.45, a_max=0.5)
    ref = from_path(xy, T0, lim, smoothing="auto")  # smoothing is asked for: by default points are the path
    assert ref.geometry == "smoothed"
    _assert_within(ref, lim)
    # The points' radial deviation has RMS sigma (the normal part of isotropic noise); the smoothed reference is
    # closer to the true circle (measured 0.56, 0.39, 0.52 sigma for seeds 1-3).
    dev = np.hypot(ref.xy[:, 0], ref.xy[:, 1] - RC) - RC
    assert np.sqrt(np.mean(dev**2)) < 0.8 * sigma
    # W's total variation: 0.5 rad/s on the exact circle; a few gentle waves of curvature add to it (measured
    # 0.98-1.96 over 12 seeds), against > 100 for the polyline and the interpolated noise below.
    assert _total_variation(ref.w) < 5 * 2 * lim.v_max / RC
    # Following the noisy points instead (smoothing = 0) turns at every point: the smoothing is what removes it.
    raw = from_path(xy, T0, lim, smoothing=0.0)
    assert from_path(xy, T0, lim).geometry == raw.geometry != "smoothed"  # the default: no smoothing
    assert _total_variation(raw.w) > 3 * _total_variation(ref.w)
    raw_dev = np.hypot(raw.xy[:, 0], raw.xy[:, 1] - RC) - RC
    assert np.sqrt(np.mean(dev**2)) < 0.8 * np.sqrt(np.mean(raw_dev**2))


def test_polyline_corner_is_followed_as_a_curve():
    # A planner's L-shaped polyline: the spline goes through the points and turns the corner as a tight curve.
    xy = np.vstack((np.column_stack((np.arange(0, 2, 0.05), np.zeros(40))),
                    np.column_stack((np.full(41, 2.0), np.arange(0, 2.001, 0.05)))))
    lim = Limits(v_max=0.5, w_max=0.45, a_max=0.5, alpha_max=1.5)
    ref = from_path(xy, T0, lim)
    _assert_within(ref, lim)
    assert np.unwrap(ref.theta)[-1] - ref.theta[0] == pytest.approx(math.pi / 2, abs=1e-3)
    assert smooth_path(xy).sigma == 0.0  # no noise to estimate: interpolated


# --- polylines: corners within a tolerance, or stopped at ----------------------------------------------------
def _polyline_distance(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance (m) of points p (N, 2) from the polyline poly (M, 2): the nearest point of its nearest segment."""
    best = np.full(p.shape[0], np.inf)
    for a, b in zip(poly[:-1], poly[1:], strict=True):
        d = b - a
        t = np.clip(((p - a) @ d) / (d @ d), 0.0, 1.0)
        best = np.minimum(best, np.hypot(*(p - a - t[:, None] * d).T))
    return best


SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [0.0, 0.0]])
ROBOT = Limits(v_max=0.5, w_max=0.45, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.6, track_width=0.33)


@pytest.mark.parametrize("corners, within", [("blend", 0.05), ("stop", 0.01)])
def test_square_of_five_corners_keeps_its_shape(corners, within):
    # A 2 m square given as its 5 corners: a spline through them strayed 0.567 m outside it and started at -45 deg.
    ref = from_path(SQUARE, T0, ROBOT, corners=corners)
    _assert_within(ref, ROBOT)
    dist = _polyline_distance(ref.xy, SQUARE)
    assert dist.max() <= within
    assert ref.deviation == pytest.approx(dist.max(), abs=1e-12) and ref.corner_tolerance == 0.05
    assert ref.theta[0] == pytest.approx(0.0, abs=1e-12)  # the first side's direction
    assert np.allclose(ref.xy[0], SQUARE[0]) and np.allclose(ref.xy[-1], SQUARE[-1])
    # It goes round the corners, not across: every corner is passed within the blend's reach of it.
    for corner in SQUARE[1:4]:
        assert np.hypot(*(ref.xy - corner).T).min() <= within / math.cos(math.pi / 4) + 1e-9
    if corners == "stop":
        assert ref.stops == (1, 2, 3)
        for k in (1, 2, 3):  # at each corner: at rest, turning in place by a quarter turn
            at = np.flatnonzero(np.hypot(*(ref.xy - SQUARE[k]).T) < 1e-12)
            assert at.size > 2 and np.all(ref.v[at[:-1]] == 0.0)
            assert np.unwrap(ref.theta)[at[-1]] - np.unwrap(ref.theta)[at[0]] == pytest.approx(math.pi / 2)


def test_collinear_points_are_no_corners():
    # The square's sides given as points every 5 cm: the same corners, and blends as large as with 5 points
    # (a blend may not reach past the next point it turns at, and collinear points do not turn).
    dense = np.vstack([np.linspace(a, b, 41)[:-1] for a, b in zip(SQUARE[:-1], SQUARE[1:], strict=True)]
                      + [SQUARE[-1:]])
    ref = from_path(dense, T0, ROBOT)
    few = from_path(SQUARE, T0, ROBOT)
    assert ref.geometry == "blended" and ref.deviation == pytest.approx(few.deviation, abs=1e-6)
    assert ref.duration == pytest.approx(few.duration, abs=2 * T0)
    stop = from_path(dense, T0, ROBOT, corners="stop")
    assert stop.stops == (40, 80, 120)  # indices of the corners among the given points


def test_start_heading_turns_in_place_first():
    ref = from_path(SQUARE, T0, ROBOT, start_heading=-math.pi / 2)
    _assert_within(ref, ROBOT)
    assert ref.theta[0] == -math.pi / 2
    spin = np.flatnonzero(np.hypot(*(ref.xy[:len(ref) // 2] - SQUARE[0]).T) < 1e-12)  # (the square ends there too)
    assert spin.size >= 2 and np.all(np.diff(spin) == 1) and spin[0] == 0  # the first samples stay at the start
    assert ref.theta[spin[-1]] == pytest.approx(0.0, abs=1e-12)  # ... until the heading is the path's
    # A quarter turn at |W| <= 0.45 rad/s takes at least pi / 2 / 0.45 = 3.5 s.
    assert spin[-1] * T0 >= math.pi / 2 / ROBOT.w_max - 1e-9
    with pytest.raises(ValueError, match="start_speed: must be 0 when the reference first turns in place"):
        from_path(SQUARE, T0, ROBOT, start_heading=1.0, start_speed=0.1)


def test_timed_path_pickles_with_its_report():
    import pickle

    ref = from_path(SQUARE, T0, ROBOT, corners="stop")
    back = pickle.loads(pickle.dumps(ref))
    assert back.report() == ref.report() == {"geometry": "blended", "corners": "stop", "corner_tolerance": 0.05,
                                             "deviation_max": ref.deviation, "stops": 3}
    assert np.array_equal(back.xy, ref.xy)


polyline_st = st.lists(st.tuples(st.floats(0.3, 3.0), st.floats(math.radians(30), math.radians(150)),
                                 st.booleans()), min_size=1, max_size=6)


@settings(max_examples=examples(100))
@given(legs=polyline_st, lim=st.sampled_from([Limits(0.5, 0.45), ROBOT,
                                               Limits(1.0, 2.0, a_max=1.0, alpha_max=3.0),
                                               # turning in place is held by the wheels: |W| <= 2 u / b = 1.2 rad/s
                                               Limits(1.0, 2.0, a_max=1.0, wheel_speed_max=0.3, track_width=0.5)]),
       t0=st.sampled_from([0.05, 0.1, 0.2]), corners=st.sampled_from(["blend", "stop"]),
       tol=st.sampled_from([0.05, 0.02, 0.1]))
# Found by exploration: the spline through these 3 points kept within 0.1 m but left at 0.34 rad, not along x.
@example(legs=[(0.375, 0.5625, False)], lim=Limits(0.5, 0.45), t0=0.05, corners="blend", tol=0.1)
# ... and these 4 (two 32-43 degree turns 0.375 m apart): the spline left at 0.42 rad.
@example(legs=[(0.375, 0.5625, False), (0.5, 0.75, False)], lim=Limits(0.5, 0.45), t0=0.05, corners="blend",
         tol=0.1)
def test_random_polylines_stay_within_the_tolerance(legs, lim, t0, corners, tol):
    # A polyline from (0, 0) along x, then legs of 0.3-3 m each after a turn of 30-150 deg either way.
    heading, pts = 0.0, [np.zeros(2), np.array([1.0, 0.0])]
    for length, turn, left in legs:
        heading += turn if left else -turn
        pts.append(pts[-1] + length * np.array([math.cos(heading), math.sin(heading)]))
    poly = np.array(pts)
    ref = from_path(poly, t0, lim, corners=corners, corner_tolerance=tol)
    _assert_within(ref, lim)
    dist = _polyline_distance(ref.xy, poly)
    assert dist.max() <= (tol if corners == "blend" else 0.01)
    assert ref.deviation == pytest.approx(dist.max(), abs=1e-12)
    assert np.allclose(ref.xy[0], poly[0], atol=1e-9) and np.allclose(ref.xy[-1], poly[-1], atol=1e-9)
    assert ref.theta[0] == pytest.approx(0.0, abs=1e-12)


# --- properties ---------------------------------------------------------------------------------------------
limits_st = st.builds(
    Limits,
    v_max=st.floats(0.1, 2.0), w_max=st.floats(0.1, 3.0),
    a_max=st.none() | st.floats(0.05, 3.0), alpha_max=st.none() | st.floats(0.1, 10.0),
).flatmap(lambda lim: st.one_of(
    st.just(lim),
    st.tuples(st.floats(0.1, 2.0), st.floats(0.1, 0.8)).map(
        lambda uw: Limits(lim.v_max, lim.w_max, lim.a_max, lim.alpha_max, uw[0], uw[1]))))


@given(
    legs=st.lists(st.tuples(st.floats(0.3, 2.0), st.floats(-2.0, 2.0)), min_size=2, max_size=6),
    lim=limits_st, t0=st.sampled_from([0.05, 0.1, 0.2]), start_time=st.floats(-100, 100),
)
def test_random_smooth_paths_respect_every_limit(legs, lim, t0, start_time):
    # Control points of a random walk, legs of 0.3-2 m turning by at most 2 rad (115 deg: no turn back, which
    # would be a cusp, refused with a ValueError); the path is the interpolating spline through them, given as
    # points every ~5 cm.
    heading = np.cumsum([turn for _, turn in legs])
    steps = np.array([(d * math.cos(h), d * math.sin(h)) for (d, _), h in zip(legs, heading, strict=True)])
    ctrl = np.vstack(([0.0, 0.0], np.cumsum(steps, axis=0)))
    path = smooth_path(ctrl, smoothing=0.0)
    xy = path.geometry(np.linspace(0.0, path.length, max(int(path.length / 0.05), 4)))[0]
    ref = from_path(xy, t0, lim, start_time=start_time)
    _assert_within(ref, lim)
    assert ref.t[0] == start_time
    near = 1e-6 + 5 * smooth_path(xy).sigma  # the smoothing spline's ends move by about its sigma
    assert np.allclose(ref.xy[0], xy[0], atol=near) and np.allclose(ref.xy[-1], xy[-1], atol=near)


@given(kappa0=st.floats(-3, 3), slope=st.floats(-5, 5), lim=limits_st)
def test_speed_profile_holds_every_limit_at_the_nodes(kappa0, slope, lim):
    # A clothoid-like curvature kappa(s) = kappa0 + slope sin(s); the limits are checked at the nodes, where the
    # profile is built to hold them: x = V^2, u = dV/dt constant on each step.
    s = np.linspace(0.0, 4.0, 801)
    kappa = kappa0 + slope * np.sin(s)
    dkappa = slope * np.cos(s)
    prof = speed_profile(s, kappa, dkappa, lim)
    v, u = prof.v, prof.a
    tol = 1e-9
    assert v[0] == 0.0 and v[-1] == 0.0
    assert np.all(v <= lim.v_max * (1 + tol))
    assert np.all(np.abs(kappa) * v <= lim.w_max * (1 + tol))
    if lim.a_max is not None:
        assert np.all(np.abs(u) <= lim.a_max * (1 + tol))
    if lim.alpha_max is not None:
        for j in (0, 1):  # both ends of each step
            dw = dkappa[j:len(u) + j] * v[j:len(u) + j] ** 2 + kappa[j:len(u) + j] * u
            assert np.all(np.abs(dw) <= lim.alpha_max * (1 + 1e-7) + 1e-12)
    if lim.wheel_speed_max is not None:
        assert np.all(v * (1 + np.abs(kappa) * lim.track_width / 2) <= lim.wheel_speed_max * (1 + tol))
    # Dropping the angular-acceleration limit can only make it faster.
    free = speed_profile(s, kappa, dkappa, Limits(lim.v_max, lim.w_max, lim.a_max, None, lim.wheel_speed_max,
                                                      lim.track_width))
    assert free.duration <= prof.duration * (1 + 1e-9)


def test_bad_paths_and_limits_are_refused_with_the_field():
    lim = Limits(0.5, 0.45)
    with pytest.raises(ValueError, match="xy: needs at least 2 distinct points"):
        from_path(np.array([[1.0, 1.0], [1.0, 1.0]]), T0, lim)
    with pytest.raises(ValueError, match=r"xy: NaN or inf at row 1"):
        from_path(np.array([[0.0, 0.0], [np.nan, 1.0], [2.0, 0.0]]), T0, lim)
    with pytest.raises(ValueError, match=r"xy: expected shape \(M, 2\)"):
        from_path(np.zeros((4, 3)), T0, lim)
    with pytest.raises(ValueError, match="sample_time"):
        from_path(_corner(), 0.0, lim)
    with pytest.raises(ValueError, match="smoothing: must be >= 0"):
        from_path(_corner(), T0, lim, smoothing=-1.0)
    with pytest.raises(ValueError, match="track_width: required with wheel_speed_max"):
        Limits(0.5, 0.45, wheel_speed_max=0.6)
    with pytest.raises(ValueError, match="a_max: must be > 0"):
        Limits(0.5, 0.45, a_max=-1.0)
    with pytest.raises(ValueError, match="end: expected one of hold, error"):
        from_path(_corner(), T0, lim, end="loop")


# --- the command line ---------------------------------------------------------------------------------------
def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_cli_path_runs_a_timed_corner(tmp_path: Path, capsys):
    rows = "\n".join(f"{float(x)!r},{float(y)!r}" for x, y in _corner(0.05))
    f = _write(tmp_path / "corner.csv", "# a 90 degree corner\nx,y\n" + rows + "\n")
    rc, out, err = _run(["run", "--path", str(f), "--accel-max", "0.5,1.5", "--wheel-speed-max", "0.6",
                         "--track-width", "0.33", "--no-figures", "--out", str(tmp_path / "o")], capsys)
    assert rc == 0, err
    folder = tmp_path / "o" / "corner"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["spec"]["reference"] == {"kind": "path", "path": str(f), "corners": "blend",
                                            "corner_tolerance": 0.05, "smoothing": None}
    assert summary["spec"]["limits"] == {"v_max": 0.5, "w_max": 0.45, "a_max": 0.5, "alpha_max": 1.5,
                                         "wheel_speed_max": 0.6, "track_width": 0.33}
    with open(folder / "timeseries.csv") as fh:
        data = list(csv.DictReader(fh))
    ref_xy = np.array([[float(r["x_ref"]), float(r["y_ref"])] for r in data])
    theta = np.array([float(r["theta_ref"]) for r in data])
    # The logged reference respects the timing limits (measured from the log by this test's own code).
    m = _measure(ref_xy, theta, T0, 0.33)
    assert m["v"].max() <= 0.5 * (1 + RTOL) and m["w"].max() <= 0.45 * (1 + RTOL)
    assert m["a"].max() <= 0.5 * (1 + RTOL) and m["alpha"].max() <= 1.5 * (1 + RTOL)
    assert m["wheel"].max() <= 0.6 * (1 + RTOL)
    assert _distance_to_corner(ref_xy).max() < 2e-3
    assert float(data[0]["x"]) == 0.0 and float(data[0]["y"]) == 0.0  # default start: the path's first point


@pytest.mark.parametrize("content, argv, message", [
    (None, [], "--path: {f}: no such file"),
    ("", [], "--path: {f}: empty file"),
    ("0,0\n1,0\n2,1\n", [], "--path: {f}: missing column(s) x, y"),
    ("t,x,y\n0,0,0\n1,1,0\n", [], "--path: {f}: has a column t"),
    ("x,y\n0,0\n1,abc\n", [], "--path: {f}: row 3, column y: not a number: 'abc'"),
    ("x,y\n0,0\n1,inf\n", [], "--path: {f}: row 3, column y: must be finite"),
    ("x,y\n0,0\n", [], "--path: {f}: needs at least 2 data rows, got 1"),
    ("x,y\n0,0\n1\n", [], "--path: {f}: row 3: expected 2 fields, got 1"),
    ("x,y\n0,0\n0,0\n", [], "--path: {f}: xy: needs at least 2 distinct points"),
    ("x,y\n0,0\n1,0\n2,1\n", ["--accel-max", "0.5"], "--accel-max: expected 2 comma-separated numbers"),
    ("x,y\n0,0\n1,0\n2,1\n", ["--accel-max", "0.5,-1"], "--accel-max: must be > 0, got -1.0"),
    ("x,y\n0,0\n1,0\n2,1\n", ["--wheel-speed-max", "0.6"], "--wheel-speed-max: track_width: required with "
                                                          "wheel_speed_max"),
    ("x,y\n0,0\n1,0\n2,1\n", ["--reference", "r.csv"], "run: give one of SCENARIO|FILE.toml, --reference"),
    ("x,y\n0,0\n1,0\n2,1\n", ["--corner-tolerance", "0"], "--corner-tolerance: must be > 0"),
    ("x,y\n0,0\n1,0\n2,1\n", ["--smoothing", "lots"], "--smoothing: expected auto or a standard deviation in m"),
    ("x,y\n0,0\n1,0\n2,1\n", ["--smoothing", "-0.1"], "--smoothing: must be >= 0 m"),
])
def test_cli_path_bad_inputs(tmp_path: Path, capsys, content, argv, message):
    f = tmp_path / "p.csv"
    if content is not None:
        f.write_text(content)
    out_dir = tmp_path / "o"
    rc, out, err = _run(["run", "--path", str(f), "--out", str(out_dir), "--no-figures", *argv], capsys)
    assert rc == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("boundtrack: error: " + message.format(f=f)), err
    assert not out_dir.exists()


def test_cli_reference_over_the_accel_limits_is_tracked(tmp_path: Path, capsys):
    # paper-4.4-nlp's W steps from 0 to 0.25 rad/s in one sample at t = 30 s: 2.5 rad/s^2 > alpha_max = 1.5.
    rc, _, err = _run(["run", "paper-4.4-nlp", "--accel-max", "0.5,1.5", "--no-figures", "--out", str(tmp_path / "o")],
                      capsys)
    assert rc == 0, err
    assert err.count("\n") == 1 and err.startswith("boundtrack: warning: reference: needs |dW/dt| = 2.5 rad/s^2 at "
                                                    "t = 30 s, above alpha_max = 1.5 rad/s^2"), err
    summary = json.loads((tmp_path / "o" / "paper-4.4-nlp" / "summary.json").read_text())
    assert summary["reference_violations"] == {"alpha_max": {"count": 1, "first_time": pytest.approx(30.0),
                                                             "max_value": pytest.approx(2.5), "bound": 1.5,
                                                             "unit": "rad/s^2"}}
    assert summary["limit_violations"]["alpha_max"]["count"] == 0  # the commands stay inside every limit
    rc, _, err = _run(["run", "paper-4.4-nlp", "--accel-max", "0.5,1.5", "--strict-reference",
                       "--out", str(tmp_path / "s")], capsys)
    assert rc == 2 and err.startswith("boundtrack: error: reference: needs |dW/dt|") and "alpha_max" in err, err
    assert not (tmp_path / "s").exists()


def test_cli_path_square_keeps_its_corners_and_reports_the_deviation(tmp_path: Path, capsys):
    f = _write(tmp_path / "square.csv", "x,y\n" + "\n".join(f"{x},{y}" for x, y in SQUARE) + "\n")
    for corners, within in (("blend", 0.05), ("stop", 0.01)):
        rc, _, err = _run(["run", "--path", str(f), "--corners", corners, "--accel-max", "0.5,1.5", "--no-figures",
                           "--name", corners, "--out", str(tmp_path / "o")], capsys)
        assert rc == 0 and err == "", err
        folder = tmp_path / "o" / corners
        summary = json.loads((folder / "summary.json").read_text())
        with open(folder / "timeseries.csv") as fh:
            data = list(csv.DictReader(fh))
        ref_xy = np.array([[float(r["x_ref"]), float(r["y_ref"])] for r in data])
        dist = _polyline_distance(ref_xy, SQUARE)
        assert dist.max() <= within
        assert summary["path"]["deviation_max"] == pytest.approx(dist.max(), abs=1e-9)
        assert summary["path"]["corners"] == corners and summary["path"]["corner_tolerance"] == 0.05
        assert summary["path"]["stops"] == (3 if corners == "stop" else 0)
        assert summary["reference_violations"] == {}
        assert float(data[0]["theta"]) == 0.0 and float(data[0]["theta_ref"]) == 0.0  # the first side's heading
    # A robot that starts facing another way: the reference first turns in place, at the start point.
    rc, _, err = _run(["run", "--path", str(f), "--start", "0,0,-1.5", "--no-figures", "--name", "turn",
                       "--out", str(tmp_path / "o")], capsys)
    assert rc == 0 and err == "", err
    with open(tmp_path / "o" / "turn" / "timeseries.csv") as fh:
        data = list(csv.DictReader(fh))
    assert float(data[0]["theta_ref"]) == -1.5 and float(data[0]["x_ref"]) == 0.0 == float(data[5]["x_ref"])
    rc, _, err = _run(["run", "paper-4.4-nlp", "--corners", "stop", "--out", str(tmp_path / "x")], capsys)
    assert rc == 2 and "--corners" in err, err


def test_scenario_toml_with_a_path_reference(tmp_path: Path, capsys):
    xy = _circle_waypoints()
    _write(tmp_path / "pts.csv", "x,y\n" + "\n".join(f"{float(x)!r},{float(y)!r}" for x, y in xy) + "\n")
    toml = _write(tmp_path / "p.toml", 'name = "p"\nstart = [0.0, 0.0, 0.0]\n[limits]\nv_max = 0.3\nw_max = 0.45\n'
                  'a_max = 0.5\n[reference]\nkind = "path"\npath = "pts.csv"\n')
    rc, _, err = _run(["run", str(toml), "--no-figures", "--out", str(tmp_path / "o")], capsys)
    assert rc == 0, err
    bad = _write(tmp_path / "bad.toml", '[limits]\na_max = 0.5\n[reference]\nkind = "segments"\n'
                 'segments = [[0.3, 0.0, 5.0]]\n')
    rc, _, err = _run(["run", str(bad), "--no-figures", "--out", str(tmp_path / "o2")], capsys)
    assert rc == 0, err  # robot limits apply to every reference kind (docs/limits.md)


def test_time_path_walks_the_points_at_the_speed_that_lands_on_the_end():
    # 1 m at 0.3 m/s, T0 = 0.1 s: ceil(1 / 0.03) = 34 steps, so the speed is lowered to 1 / 3.4 m/s and the
    # last sample is the path's end; the repeated point is dropped.
    from boundtrack.core.path import time_path

    ref = time_path(np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.0], [1.0, 0.0]]), 0.1, 0.3)
    assert len(ref) == 35
    np.testing.assert_allclose(ref.xy[-1], (1.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(np.diff(ref.xy[:, 0]), 1.0 / 34, rtol=1e-9)
    np.testing.assert_allclose(ref.theta, 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="two distinct points"):
        time_path(np.array([[1.0, 2.0], [1.0, 2.0]]), 0.1, 0.3)

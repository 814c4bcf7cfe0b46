"""The planner's arcs: tangent to the heading, through the goal, within the bounds, collision-free."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boundtrack.casestudy.planner import PlannerConfig, arc_geometry, arc_points, plan
from boundtrack.casestudy.world import builtin, distance_to_segments
from boundtrack.core.params import Limits
from conftest import examples

LIM = Limits(1.0, 2.5)


@given(gx=st.floats(0.2, 6.0), gy=st.floats(-5.0, 5.0))
@settings(max_examples=examples(80))
def test_arc_passes_through_goal_tangent_to_heading(gx, gy):
    kappa, _, length = arc_geometry(np.array([gx]), np.array([gy]))
    x, y, th = arc_points(kappa[0], np.array([0.0, 1e-7, length[0]]))
    assert x[-1] == pytest.approx(gx, abs=1e-6) and y[-1] == pytest.approx(gy, abs=1e-6)
    # Tangent at the start: the first tiny step is along +x (the robot's heading).
    assert abs(math.atan2(y[1] - y[0], x[1] - x[0])) < 1e-5
    assert th[0] == 0.0


def test_straight_line_limit_is_continuous():
    k, _, L = arc_geometry(np.array([3.0, 3.0]), np.array([0.0, 1e-12]))
    x0, y0, _ = arc_points(k[0], np.linspace(0, L[0], 5))
    x1, y1, _ = arc_points(k[1], np.linspace(0, L[1], 5))
    np.testing.assert_allclose(x0, x1, atol=1e-9)
    np.testing.assert_allclose(y0, y1, atol=1e-9)
    assert L[0] == 3.0


@pytest.mark.parametrize("seed", range(5))
def test_plan_in_room_is_tangent_feasible_and_clear_of_walls(seed):
    w = builtin("room")
    rng = np.random.default_rng(seed)
    pose = (-3.0, 1.0, 0.3)
    # Obstacles: densely sampled walls (what the laser and the map give the planner).
    t = np.linspace(0, 1, 200)
    obs = np.vstack([np.column_stack((x1 + t * (x2 - x1), y1 + t * (y2 - y1))) for x1, y1, x2, y2 in w.walls])
    agent = (2.0, 3.2)  # behind the free-standing panel at x = 1
    cfg = PlannerConfig()
    p = plan(pose, agent, (0.0, 0.0), obs, LIM, 0.2, 0.9, rng, cfg)
    assert p.kind == "arc"
    assert p.speed <= cfg.speed_fraction * LIM.v_max + 1e-12
    assert abs(p.kappa) * p.speed <= LIM.w_max + 1e-9
    assert p.theta[0] == pytest.approx(pose[2])
    steps = np.diff(p.xy, axis=0)
    heading_err = abs(math.remainder(math.atan2(steps[0, 1], steps[0, 0]) - pose[2], 2 * math.pi))
    assert heading_err < 0.5 * abs(p.kappa) * p.speed * 0.2 + 1e-9
    # Collision-free: the whole arc to the goal keeps the robot radius + margin from every wall.
    k = p.kappa
    L = min(p.length, cfg.check_length)
    x, y, _ = arc_points(k, np.linspace(0, L, 200))
    c, s = math.cos(pose[2]), math.sin(pose[2])
    wx, wy = pose[0] + c * x - s * y, pose[1] + s * x + c * y
    assert np.min(distance_to_segments(np.column_stack((wx, wy)), w.walls)) >= cfg.robot_radius + cfg.margin - 0.01


def test_blocked_robot_rotates_and_no_agent_holds():
    pose = (0.0, 0.0, 0.0)
    wall = np.column_stack((np.full(100, 0.5), np.linspace(-3, 3, 100)))
    wall = np.vstack((wall, np.column_stack((np.linspace(-3, 0.5, 100), np.full(100, 0.5))),
                      np.column_stack((np.linspace(-3, 0.5, 100), np.full(100, -0.5)))))
    p = plan(pose, (3.0, 0.0), (0.0, 0.0), wall, LIM, 0.2, 0.0, np.random.default_rng(0))
    assert p.kind == "rotate" and p.feasible == 0
    # It already faces the person behind the wall: it turns (a quarter) instead of standing still.
    assert p.theta[-1] - p.theta[0] == pytest.approx(3 * 0.9 * LIM.w_max * 0.2)
    assert plan(pose, None, (0.0, 0.0), wall, LIM, 0.2, 0.0, np.random.default_rng(0)).kind == "hold"


def test_speed_fraction_above_090_is_rejected():
    with pytest.raises(ValueError, match="speed_fraction"):
        PlannerConfig(speed_fraction=0.95)


def test_guard_cuts_a_command_into_a_wall_but_allows_turning_and_backing_off():
    from boundtrack.casestudy.planner import guard_speed

    wall = np.column_stack((np.full(200, 0.5), np.linspace(-3, 3, 200)))  # 0.5 m ahead; disc + 3 cm: 0.38
    pose = (0.0, 0.0, 0.0)
    assert guard_speed(pose, 0.9, 0.0, wall, 0.2) == 0.45  # 0.18 m would leave 0.32 m; 0.09 m leaves 0.41
    assert guard_speed(pose, 0.3, 0.0, wall, 0.2) == 0.3  # 6 cm: still clear
    assert guard_speed(pose, -0.5, 1.0, wall, 0.2) == -0.5  # away from the wall
    close = (0.15, 0.0, 0.0)  # 0.35 m from the wall, inside the margin
    assert guard_speed(close, 0.5, 0.0, wall, 0.2) == 0.0 and guard_speed(close, -0.5, 0.0, wall, 0.2) == -0.5


def test_planner_backs_off_when_already_inside_the_margin():
    # 0.40 m from a wall ahead (inside radius + margin = 0.45), the person beyond it: no arc is free, and
    # the robot turns away from the wall, not into it; once turned, an arc that gains clearance is taken.
    wall = np.column_stack((np.full(200, 0.4), np.linspace(-3, 3, 200)))
    p = plan((0.0, 0.0, 0.0), (3.0, 0.0), (0.0, 0.0), wall, LIM, 0.2, 0.3, np.random.default_rng(0))
    assert p.kind == "rotate" and abs(p.theta[-1]) > abs(p.theta[0])
    q = plan((0.0, 0.0, 2.5), (3.0, 0.0), (0.0, 0.0), wall, LIM, 0.2, 0.3, np.random.default_rng(0))
    assert q.kind == "arc"
    d = np.min(np.hypot(q.xy[:, None, 0] - wall[None, :, 0], q.xy[:, None, 1] - wall[None, :, 1]), axis=1)
    assert np.all(d >= 0.4 - 0.011)


def test_arc_of_a_tiny_curvature_is_the_straight_line():
    # Regression (found by hypothesis): kappa below the straight-line threshold but kappa * s above it.
    kappa, _, length = arc_geometry(np.array([2.0]), np.array([1e-9]))
    x, y, _ = arc_points(kappa[0], np.array([length[0]]))
    assert x[-1] == pytest.approx(2.0, abs=1e-12) and y[-1] == pytest.approx(1e-9, abs=1e-12)

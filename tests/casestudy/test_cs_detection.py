"""Scan-differencing detection on scripted motion."""

from __future__ import annotations

import math

import numpy as np

from boundtrack.casestudy.detection import DetectorConfig, DetectorState, detect
from boundtrack.casestudy.laser import LaserConfig, Person, Scan, cast, take_scan
from boundtrack.casestudy.world import builtin

LASER = LaserConfig()


def _run(world, robot_path, person_path, seed=0):
    rng = np.random.default_rng(seed)
    st = DetectorState()
    out = []
    for k, (pose, p) in enumerate(zip(robot_path, person_path, strict=True)):
        person = None if p is None else Person(p[:2], p[2])
        scan = take_scan(pose, world.walls, person, LASER, rng)
        st, det = detect(st, scan, pose, 0.2 * k, LASER, DetectorConfig())
        out.append(det)
    return out


def test_person_walking_across_a_room_is_detected_and_static_walls_are_not():
    w = builtin("room")
    n = 30
    robot = [(-9.0, 2.0, 0.0)] * n
    person = [(-5.0, 0.0 + 0.1 * k, math.pi / 2) for k in range(n)]  # 0.5 m/s across the laser's view
    dets = _run(w, robot, person)
    hits = [d for d in dets[5:] if d.detected]
    assert len(hits) >= 0.9 * (n - 5)
    for k, d in enumerate(dets):
        if d.detected:
            assert math.hypot(d.xy[0] - person[k][0], d.xy[1] - person[k][1]) < 0.3


def test_moving_robot_in_a_static_room_detects_nothing():
    # Ego-motion compensation: the robot drives and turns, nothing moves.
    w = builtin("room")
    robot = [(-9.0 + 0.15 * k, 2.0 + 0.02 * k, 0.05 * k) for k in range(40)]
    dets = _run(w, robot, [None] * 40)
    assert not any(d.detected for d in dets)


def test_missed_detections_are_predicted_with_constant_velocity():
    w = builtin("free")
    n = 25
    robot = [(-9.0, 2.0, 0.0)] * n
    person = [(-5.0, 0.0 + 0.1 * k, math.pi / 2) if k < 18 else None for k in range(n)]  # hidden at k >= 18
    dets = _run(w, robot, person)
    assert dets[17].detected
    for k in range(18, n):
        d = dets[k]
        assert not d.detected and d.source == "predict"
        # Constant velocity: about 0.5 m/s along +y from the last detection.
        expected = 0.5 * 0.2 * (k - 17)
        assert abs((d.estimate[1] - dets[17].xy[1]) - expected) < 0.5 * expected + 0.05
        assert abs(d.estimate[0] - dets[17].xy[0]) < 0.1 + 0.05 * (k - 17)


def test_two_movers_match_the_tracked_one():
    w = builtin("free")
    rng = np.random.default_rng(5)
    st = DetectorState()
    pose = (-9.0, 2.0, 0.0)
    cfg = DetectorConfig()
    for k in range(25):
        target = (-5.0, -1.0 + 0.1 * k)
        other = (-4.0, 4.5 - 0.1 * k) if k >= 12 else None
        discs = Person(target, math.pi / 2).discs()
        if other is not None:
            discs = np.vstack((discs, Person(other, -math.pi / 2).discs()))
        dist, on = cast(pose[:2], LASER.angles + pose[2], w.walls, discs, LASER.max_range)
        valid = np.isfinite(dist)
        ranges = np.where(valid, dist + rng.normal(0, 0.01, dist.size), LASER.max_range)
        scan = Scan(ranges, LASER.angles, valid, on)
        st, det = detect(st, scan, pose, 0.2 * k, LASER, cfg)
        if k >= 13 and det.detected:
            assert math.hypot(det.xy[0] - target[0], det.xy[1] - target[1]) < 0.4

"""boundtrack's constrained tracker driving ir-sim's real diff-drive robot.

The robot is ir-sim's own (its kinematics, its velocity limits and its acceleration window
``velocity +- acce * step_time`` applied to every command; the tracker holds ``acce`` too), headless (no
figure, no window). It starts off a lemniscate of Gerono and tracks it for 30 s. The error is measured
against the lemniscate's formula, ``x = a sin(u), y = (a/2) sin(2u), u = speed t / (a sqrt 2)`` (the peak
speed is ``speed``), not against boundtrack's sampled reference.
"""

from __future__ import annotations

import math
import os
from math import inf
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

if os.environ.get("CI"):
    import irsim  # the test extra installs ir-sim: under CI its absence is a failure, not a skip
else:
    irsim = pytest.importorskip("irsim", reason="ir-sim is not installed (pip install 'boundtrack[irsim]')")

from boundtrack.core.params import Limits  # noqa: E402
from boundtrack.core.reference import figure_eight  # noqa: E402
from boundtrack.integrations.irsim import (  # noqa: E402
    BEHAVIOR,
    BoundtrackBehavior,
    IrsimTracker,
    limits_from_robot,
    pose_from_state,
    reference_from_config,
    register_behavior,
)

T0 = 0.1  # ir-sim's step_time, s
V_MAX, W_MAX = 0.5, 0.45  # the robot's vel_max in the world file (m/s, rad/s)
ACCE = (0.5, 1.5)  # ir-sim's acceleration limits in the world file (m/s^2, rad/s^2)
SIZE, SPEED = 2.0, 0.3  # lemniscate half-width (m) and peak speed (m/s)
START = (0.3, -0.2, 1.2)  # 0.36 m and 0.41 rad off the lemniscate's start (0, 0, pi/4)
STEPS = 300  # 30 s


def world_yaml(path: Path, behavior: str = "") -> Path:
    path.write_text(f"""\
world:
  height: 10
  width: 10
  step_time: {T0}
  offset: [-5, -5]
  collision_mode: unobstructed
robot:
  - kinematics: {{name: diff}}
    shape: {{name: circle, radius: 0.2}}
    state: [{START[0]}, {START[1]}, {START[2]}]
    vel_min: [-{V_MAX}, -{W_MAX}]
    vel_max: [{V_MAX}, {W_MAX}]
    acce: [{ACCE[0]}, {ACCE[1]}]
{behavior}""")
    return path


BEHAVIOR_YAML = f"""\
    behavior:
      name: {BEHAVIOR}
      reference: {{kind: figure_eight, center: [0, 0], size: {SIZE}, speed: {SPEED}}}
"""


def lemniscate(t: float) -> tuple[float, float]:
    u = SPEED * t / (SIZE * math.sqrt(2.0))
    return SIZE * math.sin(u), 0.5 * SIZE * math.sin(2.0 * u)


def drive(env: Any, tracker: IrsimTracker | None) -> dict[str, np.ndarray]:
    """Step ``env`` STEPS times: with ``tracker`` in our loop, or (None) by the robot's YAML behavior."""
    robot = env.robot
    sent, applied, states = [], [], [robot.state[:3, 0].copy()]
    for n in range(STEPS):
        if tracker is None:
            env.step()
            beh = robot.obj_behavior._invoke_func
            sent.append((beh.tracker.last.v, beh.tracker.last.w))
        else:
            action = tracker.action(robot.state, n)
            assert action.shape == (2, 1)
            env.step(action)
            sent.append(tuple(action[:, 0]))
        applied.append(robot.velocity[:, 0].copy())
        states.append(robot.state[:3, 0].copy())
    env.end(0)
    return {"sent": np.array(sent), "applied": np.array(applied), "states": np.array(states)}


@pytest.fixture
def adapter_run(tmp_path: Path) -> dict[str, np.ndarray]:
    env = irsim.make(str(world_yaml(tmp_path / "world.yaml")), headless=True, log_level="ERROR")
    ref = figure_eight((0.0, 0.0), SIZE, SPEED, env.step_time, laps=1)
    return drive(env, IrsimTracker.for_robot(env.robot, ref))


def lagged(run: dict[str, np.ndarray]) -> int:
    """Samples where ir-sim applied something else than the command sent (its acceleration window clipped it)."""
    return int(np.sum(np.any(np.abs(run["sent"] - run["applied"]) > 1e-9, axis=1)))


def test_tracks_a_lemniscate_inside_the_bounds_and_irsims_acceleration_limits(adapter_run) -> None:
    sent, applied, states = adapter_run["sent"], adapter_run["applied"], adapter_run["states"]
    # Every command sent is inside |V| <= 0.5 m/s, |W| <= 0.45 rad/s (1e-9 relative: floating point).
    violations = int(np.sum((np.abs(sent[:, 0]) > V_MAX * (1 + 1e-9)) | (np.abs(sent[:, 1]) > W_MAX * (1 + 1e-9))))
    assert violations == 0
    # The robot's acce reached the controller: every command changes by at most acce * T0 from the one before
    # (from rest), so ir-sim's window velocity +- acce * T0 never had to change one.
    steps = np.abs(np.diff(np.vstack(([0.0, 0.0], sent)), axis=0))
    assert np.all(steps <= np.array(ACCE) * T0 * (1 + 1e-9))
    assert lagged(adapter_run) == 0
    np.testing.assert_allclose(applied, sent, rtol=0, atol=1e-12)
    # The error against the lemniscate's formula: 36 cm at the start, < 5 cm after 30 s (the tracker is
    # deadbeat-like on ir-sim's Euler kinematics, the same model as Eq. 12, once the start is over).
    err = [math.hypot(*(states[n, :2] - lemniscate(n * T0))) for n in range(STEPS + 1)]
    assert err[0] > 0.3
    assert err[-1] < 0.05


def test_without_the_robots_acce_irsim_clips_the_commands(adapter_run, tmp_path: Path) -> None:
    # The same run with the bounds only (what the integration did before it read acce): the first commands
    # jump from rest faster than acce allows, and ir-sim's window changes them.
    env = irsim.make(str(world_yaml(tmp_path / "world.yaml")), headless=True, log_level="ERROR")
    ref = figure_eight((0.0, 0.0), SIZE, SPEED, env.step_time, laps=1)
    bounds_only = drive(env, IrsimTracker(ref, Limits(V_MAX, W_MAX)))
    assert lagged(bounds_only) >= 1 and lagged(adapter_run) == 0


def test_limits_come_from_the_robot(tmp_path: Path) -> None:
    env = irsim.make(str(world_yaml(tmp_path / "world.yaml")), headless=True, log_level="ERROR")
    assert limits_from_robot(env.robot) == Limits(V_MAX, W_MAX, a_max=ACCE[0], alpha_max=ACCE[1])
    env.end(0)
    # No acce in the world file: ir-sim's default is unbounded, so only |V|, |W| are limited.
    (tmp_path / "free.yaml").write_text(world_yaml(tmp_path / "w2.yaml").read_text().replace(
        f"    acce: [{ACCE[0]}, {ACCE[1]}]\n", ""))
    env = irsim.make(str(tmp_path / "free.yaml"), headless=True, log_level="ERROR")
    assert limits_from_robot(env.robot) == Limits(V_MAX, W_MAX)
    # Backwards needs a negative linear minimum, and is bounded by it.
    robot = SimpleNamespace(vel_min=[-0.3, -0.45], vel_max=[0.5, 0.45], info=SimpleNamespace(acce=[[inf], [inf]]))
    assert limits_from_robot(robot, "reverse") == Limits(0.3, 0.45)
    robot.vel_min = [0.0, -0.45]
    with pytest.raises(ValueError, match=r"robot\.vel_min: direction 'reverse' drives backwards"):
        limits_from_robot(robot, "reverse")
    robot.info.acce = [[0.0], [1.0]]
    with pytest.raises(ValueError, match=r"robot\.acce: expected \[linear, angular\] > 0"):
        limits_from_robot(robot)
    env.end(0)


def test_the_yaml_behavior_drives_the_robot_like_the_adapter(adapter_run, tmp_path: Path) -> None:
    register_behavior()  # idempotent: the import already registered it
    env = irsim.make(str(world_yaml(tmp_path / "world.yaml", BEHAVIOR_YAML)), headless=True, log_level="ERROR")
    assert isinstance(env.robot.obj_behavior._invoke_func, BoundtrackBehavior)
    yaml_run = drive(env, None)
    # Same robot, same reference, same controller: the same run, bit for bit.
    np.testing.assert_array_equal(yaml_run["states"], adapter_run["states"])
    np.testing.assert_array_equal(yaml_run["sent"], adapter_run["sent"])


def test_a_bad_behavior_option_is_one_clear_error(tmp_path: Path) -> None:
    bad = BEHAVIOR_YAML.replace("kind: figure_eight", "kind: spiral")
    env = irsim.make(str(world_yaml(tmp_path / "world.yaml", bad)), headless=True, log_level="ERROR")
    with pytest.raises(ValueError, match=r"behavior\.reference\.kind: expected one of figure_eight"):
        env.step()
    env.end(0)


@pytest.mark.parametrize(("spec", "message"), [
    ({"kind": "figure_eight", "center": [0, 0], "size": 2.0}, r"reference\.speed: required"),
    ({"kind": "square", "start": [0, 0], "side": 2, "speed": 0.3, "radius": 1}, r"reference\.radius: not an option"),
    ({"kind": "segments", "start": [0, 0, 0], "segments": [[0.3, 0, 10]]}, r"reference\.start: expected \[x, y\]"),
    ({"kind": "figure_eight", "center": [0, 0], "size": -1.0, "speed": 0.3}, r"reference: size: must be > 0"),
])
def test_reference_options_are_checked(spec: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        reference_from_config(spec, T0)


def test_samples_reference_from_yaml_lists() -> None:
    ref = reference_from_config({"kind": "samples", "t": [0, 1, 2], "xy": [[0, 0], [0.2, 0], [0.4, 0.1]]}, T0)
    assert len(ref) == 21 and ref.sample_time == T0
    np.testing.assert_allclose(ref.xy[10], [0.2, 0.0])  # t = 1 s falls on the second point


def test_state_shapes() -> None:
    assert pose_from_state(np.array([[1.0], [2.0], [0.5]])) == (1.0, 2.0, 0.5)  # ir-sim's (3, 1)
    assert pose_from_state(np.array([1.0, 2.0, 0.5])) == (1.0, 2.0, 0.5)
    assert pose_from_state(np.array([[1.0], [2.0], [0.5], [0.1]])) == (1.0, 2.0, 0.5)  # (4, 1): extra rows
    for bad in (np.zeros((2, 1)), np.zeros((1, 3)), np.zeros((3, 2))):
        with pytest.raises(ValueError, match=r"state: expected ir-sim's state of shape \(3, 1\)"):
            pose_from_state(bad)


def test_yaml_speed_law_and_direction_reach_the_controller(tmp_path: Path) -> None:
    options = BEHAVIOR_YAML + "      speed_law: projected\n      direction: reverse\n"
    env = irsim.make(str(world_yaml(tmp_path / "world.yaml", options)), headless=True, log_level="ERROR")
    env.step()
    ctrl = env.robot.obj_behavior._invoke_func.tracker.controller
    assert (ctrl.speed_law, ctrl.direction) == ("projected", "reverse")
    # vel_min = -vel_max here, so reversing keeps v_max, and acce is held as in the forward runs.
    assert ctrl.limits == Limits(V_MAX, W_MAX, a_max=ACCE[0], alpha_max=ACCE[1])
    env.end(0)

"""boundtrack's constrained tracker driving ir-sim's real diff-drive robot.

The robot is ir-sim's own (its kinematics, its velocity limits and its acceleration window
``velocity +- acce * step_time`` applied to every command), headless (no figure, no window). It starts off
a lemniscate of Gerono and tracks it for 30 s. The error is measured against the lemniscate's formula,
``x = a sin(u), y = (a/2) sin(2u), u = speed t / (a sqrt 2)`` (the peak speed is ``speed``), not against
boundtrack's sampled reference.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

if os.environ.get("CI"):
    import irsim  # the test extra installs ir-sim: under CI its absence is a failure, not a skip
else:
    irsim = pytest.importorskip("irsim", reason="ir-sim is not installed (pip install 'boundtrack[irsim]')")

from boundtrack.core.reference import figure_eight  # noqa: E402
from boundtrack.integrations.irsim import (  # noqa: E402
    BEHAVIOR,
    BoundtrackBehavior,
    IrsimTracker,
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


def test_tracks_a_lemniscate_inside_the_bounds_with_irsims_acceleration_limits(adapter_run) -> None:
    sent, applied, states = adapter_run["sent"], adapter_run["applied"], adapter_run["states"]
    # Every command sent is inside |V| <= 0.5 m/s, |W| <= 0.45 rad/s (1e-9 relative: floating point).
    violations = int(np.sum((np.abs(sent[:, 0]) > V_MAX * (1 + 1e-9)) | (np.abs(sent[:, 1]) > W_MAX * (1 + 1e-9))))
    assert violations == 0
    # ir-sim's acceleration window was on and did bite: the robot's velocity changed by at most acce * T0 per
    # step, and on some samples it differed from the command (the command lagged).
    steps = np.abs(np.diff(np.vstack(([0.0, 0.0], applied)), axis=0))
    assert np.all(steps <= np.array(ACCE) * T0 + 1e-12)
    lagged = int(np.sum(np.any(np.abs(sent - applied) > 1e-9, axis=1)))
    assert lagged >= 1
    # The error against the lemniscate's formula: 36 cm at the start, < 5 cm after 30 s (measured ~3e-9 m: the
    # tracker is deadbeat-like on ir-sim's Euler kinematics, the same model as Eq. 12).
    err = [math.hypot(*(states[n, :2] - lemniscate(n * T0))) for n in range(STEPS + 1)]
    assert err[0] > 0.3
    assert err[-1] < 0.05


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

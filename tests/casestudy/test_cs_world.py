"""Worlds: built-ins, the TOML loader and its errors."""

from __future__ import annotations

import numpy as np
import pytest

from boundtrack.casestudy.world import BUILTINS, ROBOT_RADIUS, World, builtin, segments_intersect
from boundtrack.io.worlds import load_world, world_to_toml


@pytest.mark.parametrize("name", BUILTINS)
def test_builtins_load_and_round_trip_through_toml(name, tmp_path):
    w = load_world(name)
    assert w.robot_start == (-9.0, 2.0, 0.0)
    f = tmp_path / f"{name}.toml"
    f.write_text(world_to_toml(w))
    back = load_world(f)
    np.testing.assert_array_equal(back.walls, w.walls)
    assert back.robot_start == w.robot_start and back.arena == w.arena


def test_user_world_with_starts(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("walls = [[-12, -4, 4, -4], [4, -4, 4, 8], [4, 8, -12, 8], [-12, 8, -12, -4]]\n"
                 "robot_start = [-10, 0, 0.5]\nagent_start = [-5, 2]\n")
    w = load_world(f)
    assert w.name == "mine" and w.robot_start == (-10.0, 0.0, 0.5) and w.agent_start == (-5.0, 2.0)
    assert w.walls.shape == (4, 4)


@pytest.mark.parametrize("text, field", [
    ("walls = []\nrobot_strat = [0, 0, 0]\n", "robot_strat"),
    ("walls = [[0, 0, 0, 0]]\n", "walls[0]"),
    ("walls = [[0, 0, nan, 1]]\n", "walls[0]"),
    ("walls = [[0, 0, 1]]\n", "walls[0]"),
    ("walls = [[0, 0, 1, 'a']]\n", "walls[0][3]"),
    ("walls = [[0, 0\n", "not valid TOML"),
    ("robot_start = [0, 0, 0]\n", "walls: missing"),
    ("walls = []\nrobot_start = [0, 0]\n", "robot_start"),
    ("walls = [[-9, 1.9, -9, 2.1]]\n", "robot_start"),
    # The default arena of a walled world is the walls' box: a start outside it is refused, not run.
    ("walls = [[-12, -4, 4, -4], [4, -4, 4, 8]]\nagent_start = [20, 2]\n", "agent_start: [20.0, 2.0] is outside"),
    ("walls = []\narena = [-10, 0, -5, 5]\nagent_start = [3, 0]\n", "agent_start: [3.0, 0.0] is outside"),
])
def test_bad_world_files_name_the_field(tmp_path, text, field):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        load_world(f)


def test_unknown_world_and_missing_file():
    with pytest.raises(ValueError, match="unknown world"):
        load_world("kitchen")
    with pytest.raises(ValueError, match="/nonexistent/world.toml: no such file"):
        load_world("/nonexistent/world.toml")


def test_segment_intersection_and_clearance():
    walls = np.array([[0.0, -1.0, 0.0, 1.0]])
    assert segments_intersect(np.array([-1.0, 0.0]), np.array([1.0, 0.0]), walls)[0]
    assert not segments_intersect(np.array([-1.0, 2.0]), np.array([1.0, 2.0]), walls)[0]
    w = World("t", walls, robot_start=(-1.0, 0.0, 0.0))
    assert w.clearance(np.array([[-0.5, 0.0], [0.0, 3.0]])) == pytest.approx([0.5, 2.0])
    assert ROBOT_RADIUS == 0.35
    assert builtin("free").walls.shape == (0, 4)

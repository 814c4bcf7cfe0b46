"""Case-study worlds from TOML files or built-in names.

A world file::

    # metres; walls are segments [x1, y1, x2, y2]
    walls = [[-11, -3, 3, -3], [3, -3, 3, 7]]
    robot_start = [-9, 2, 0]      # optional: x m, y m, theta rad (default (-9, 2, 0), Section 4.5)
    agent_start = [-4, 2]         # optional: x m, y m (default: drawn per episode in front of the robot)
    arena = [-11, 3, -3, 7]       # optional: xmin, xmax, ymin, ymax the agent stays in (default: walls' box)

Unknown keys, malformed TOML, wrong shapes, NaN and zero-length walls raise ``ValueError`` naming the field.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.casestudy.world import BUILTINS, World, builtin

KEYS = ("walls", "robot_start", "agent_start", "arena", "name")


def _numbers(field: str, value: Any, length: int) -> list[float]:
    if not isinstance(value, list) or len(value) != length:
        raise ValueError(f"{field}: expected a list of {length} numbers, got {value!r}")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{field}[{i}]: expected a number, got {v!r}")
        out.append(float(v))
    return out


def world_from_dict(data: dict[str, Any], name: str) -> World:
    """Validate a parsed world table and build the :class:`World`."""
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown key in world {name!r} (allowed: {', '.join(KEYS)})")
    if "walls" not in data:
        raise ValueError(f"walls: missing in world {name!r} (use walls = [] for open space)")
    walls_in = data["walls"]
    if not isinstance(walls_in, list):
        raise ValueError(f"walls: expected a list of [x1, y1, x2, y2], got {walls_in!r}")
    walls = [_numbers(f"walls[{i}]", w, 4) for i, w in enumerate(walls_in)]
    kwargs: dict[str, Any] = {}
    if "robot_start" in data:
        kwargs["robot_start"] = tuple(_numbers("robot_start", data["robot_start"], 3))
    if "agent_start" in data:
        kwargs["agent_start"] = tuple(_numbers("agent_start", data["agent_start"], 2))
    if "arena" in data:
        kwargs["arena"] = tuple(_numbers("arena", data["arena"], 4))
    wname = data.get("name", name)
    if not isinstance(wname, str) or not wname:
        raise ValueError(f"name: expected a non-empty string, got {wname!r}")
    world = World(wname, np.array(walls, dtype=float).reshape(-1, 4), **kwargs)
    if world.agent_start is not None:
        a = np.array(world.agent_start)
        if world.clearance(a)[0] < 0.3:
            raise ValueError(f"agent_start: {list(world.agent_start)} is within 0.3 m of a wall")
    return world


def load_world(spec: str | Path) -> World:
    """A built-in world by name (``free``, ``room``, ``corridor``) or a world TOML file by path."""
    s = str(spec)
    if s in BUILTINS:
        return builtin(s)
    path = Path(s)
    if path.suffix.lower() != ".toml":
        raise ValueError(f"world: unknown world {s!r}; expected one of {', '.join(BUILTINS)} or a .toml file")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"world: {s}: no such file") from None
    except IsADirectoryError:
        raise ValueError(f"world: {s} is a directory, expected a TOML file") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"world: {s}: not UTF-8 text (byte {exc.start}), expected a TOML world") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"world: {s} is not valid TOML: {exc}") from None
    try:
        return world_from_dict(data, path.stem)
    except ValueError as exc:
        raise ValueError(f"world: {s}: {exc}") from None


def world_to_toml(world: World) -> str:
    """TOML text that :func:`load_world` reads back into the same world."""
    lines = [f'name = "{world.name}"', "walls = ["]
    lines += [f"  [{', '.join(repr(float(v)) for v in w)}]," for w in world.walls]
    lines.append("]")
    lines.append(f"robot_start = [{', '.join(repr(float(v)) for v in world.robot_start)}]")
    if world.agent_start is not None:
        lines.append(f"agent_start = [{', '.join(repr(float(v)) for v in world.agent_start)}]")
    lines.append(f"arena = [{', '.join(repr(float(v)) for v in world.arena)}]")  # type: ignore[union-attr]
    return "\n".join(lines) + "\n"

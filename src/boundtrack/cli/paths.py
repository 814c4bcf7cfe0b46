"""The paths a command reads and writes, checked before any work (docs/claims.md, "Outputs").

Every problem is a ``ValueError`` whose one-line message names the option and the path; :func:`boundtrack.cli.main.
main` prints it and exits 2. Each command calls these first, so a bad ``--out`` fails at once, not after the
computing, and nothing is created.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from boundtrack.io.atomic import check_output_parent


def check_input_file(option: str, path: str | Path) -> Path:
    """``path`` as a readable regular file, or ValueError naming ``option``: missing, a folder, unreadable."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{option}: {p} is a directory, expected a file")
    if not p.exists():
        raise ValueError(f"{option}: {p}: no such file")
    if not p.is_file():
        raise ValueError(f"{option}: {p} is not a regular file")
    if not os.access(p, os.R_OK):
        raise ValueError(f"{option}: {p}: permission denied")
    return p


def _nearest_existing(p: Path) -> Path:
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_out_dir(option: str, path: str | Path, *, marker: str | None = None, inside: bool = False) -> Path:
    """``path`` as an output folder that can be created (or replaced) where it is, or ValueError.

    The folder must be a folder or not exist yet, and its parent must exist (a missing parent is an error,
    never created: :func:`boundtrack.io.atomic.check_output_parent`; the one exception is ``results/``, the
    home of the defaults) and be writable (the command stages its output beside the target). ``inside``:
    ``path`` is a folder inside an output folder checked already (``--out DIR`` of ``run``: ``DIR/<name>``),
    whose parent may still be missing. With ``marker`` (a file the command writes, e.g. ``claims.json``) the
    folder is one the command replaces whole: an existing non-empty folder without the marker is refused, so
    a typo in ``--out`` never deletes unrelated files.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{option}: {p} is a file, expected a folder")
    if inside and not p.parent.exists():
        above = _nearest_existing(p.parent)
        if not above.is_dir():
            raise ValueError(f"{option}: cannot create {p}: {above} is a file")
    else:
        check_output_parent(option, p)
    if marker is not None and p.is_dir() and any(p.iterdir()) and not (p / marker).is_file():
        raise ValueError(f"{option}: {p} is not empty and has no {marker}, so it is not an earlier output of this "
                         "command; it would be replaced whole: give a new or empty folder")
    return p


def load_world_option(option: str, spec: str) -> Any:
    """The world of ``--world``: a built-in name, or a TOML file checked first; errors name the option."""
    from boundtrack.casestudy.world import BUILTINS
    from boundtrack.io.worlds import load_world

    if spec not in BUILTINS and Path(spec).suffix.lower() == ".toml":
        check_input_file(option, spec)
    try:
        return load_world(spec)
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(f"{option}: {msg.removeprefix('world: ')}") from None

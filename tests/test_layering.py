"""No module of boundtrack reaches into another's private names.

A name that starts with one underscore is its module's own: another module that needs it means the name is
part of an interface and must be public (and documented). The layering itself (numerics never import I/O, the
CLI or the campaigns; each layer only the ones below) is import-linter's contracts in pyproject.toml, run by
``make test``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "boundtrack"


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def reach_ins(source: str) -> list[tuple[int, str]]:
    """``(line, what)`` of each use in ``source`` of a private name of a boundtrack module: ``from boundtrack.m
    import _x``, or ``m._x`` where ``m`` is a boundtrack module imported by the file."""
    tree = ast.parse(source)
    modules: set[str] = set()
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("boundtrack"):
            for alias in node.names:
                if _private(alias.name):
                    found.append((node.lineno, f"from {node.module} import {alias.name}"))
                modules.add(alias.asname or alias.name)  # a module or a name: only modules have attributes used so
        elif isinstance(node, ast.Import):
            modules.update((a.asname or a.name).split(".")[0] for a in node.names if a.name.startswith("boundtrack"))
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and _private(node.attr) and isinstance(node.value, ast.Name)
                and node.value.id in modules):
            found.append((node.lineno, f"{node.value.id}.{node.attr}"))
    return sorted(found)


def test_the_check_finds_each_kind_of_reach_in() -> None:
    source = ("from boundtrack.core.reference import Reference, _make\n"
              "from boundtrack.solvers import exact\n"
              "import boundtrack.sim.batch as batch\n"
              "x = exact._limit_windows(1)\ny = batch._kernel()\nz = exact.solve(1)\nw = self._own\n")
    assert reach_ins(source) == [(1, "from boundtrack.core.reference import _make"), (4, "exact._limit_windows"),
                                 (5, "batch._kernel")]


@pytest.mark.parametrize("path", sorted(SRC.rglob("*.py")), ids=lambda p: str(p.relative_to(SRC)))
def test_no_module_uses_another_modules_private_names(path: Path) -> None:
    assert reach_ins(path.read_text(encoding="utf-8")) == []

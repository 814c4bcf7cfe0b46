"""Every public name has a docstring: the API reference (``make docs``) is generated from them.

Public means: the names of ``boundtrack.__all__``; every module whose dotted path has no part starting with an
underscore; in such a module, the names of its ``__all__`` or else every function and class it defines whose name
does not start with an underscore; and the public methods and properties of those classes.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import pkgutil
from types import ModuleType

import pytest

import boundtrack


def _public_modules() -> list[ModuleType]:
    names = [m.name for m in pkgutil.walk_packages(boundtrack.__path__, "boundtrack.")]
    return [boundtrack] + [importlib.import_module(n) for n in sorted(names)
                           if not any(part.startswith("_") for part in n.split("."))]


def _own_doc(obj: object) -> str | None:
    """The docstring written for ``obj`` itself (not inherited, not the one dataclasses invent)."""
    if inspect.isclass(obj):
        doc = obj.__dict__.get("__doc__")
        # dataclasses set "Name(field: type, ...)" when the class has no docstring.
        if doc and doc.startswith(f"{obj.__name__}("):
            return None
        return doc
    return getattr(obj, "__doc__", None)


def _members(cls: type) -> list[tuple[str, object]]:
    """Public methods and properties of ``cls``, also those it inherits from boundtrack's own (private) bases."""
    out = []
    seen: set[str] = set()
    for klass in cls.__mro__:
        if not klass.__module__.startswith("boundtrack"):
            continue
        for name, attr in vars(klass).items():
            if name.startswith("_") or name in seen:
                continue
            seen.add(name)
            out.append((name, attr))
    return [(name, fn) for name, attr in out if (fn := _function_of(attr)) is not None]


def _function_of(attr: object) -> object | None:
    if isinstance(attr, property):
        return attr.fget
    if isinstance(attr, (staticmethod, classmethod)):
        return attr.__func__
    return attr if inspect.isfunction(attr) else None


@functools.cache
def _public_objects() -> dict[str, object]:
    found: dict[str, object] = {}
    for mod in _public_modules():
        found[mod.__name__] = mod
        exported = getattr(mod, "__all__", None)
        if exported is not None:
            names = [n for n in exported if not n.startswith("__")]
        else:
            names = [n for n, o in vars(mod).items() if not n.startswith("_")
                     and (inspect.isfunction(o) or inspect.isclass(o)) and o.__module__ == mod.__name__]
        for name in names:
            obj = getattr(mod, name)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue  # constants and type aliases: documented where they are used
            # Keyed by where the object is defined, so a name exported by several modules is checked once.
            found[f"{obj.__module__}.{obj.__qualname__}"] = obj
            if inspect.isclass(obj):
                for _, member in _members(obj):
                    found[f"{member.__module__}.{member.__qualname__}"] = member
    return found


def test_the_walk_sees_the_public_api() -> None:
    """The walk must reach the names users import, or an empty walk would pass the test below."""
    objects = _public_objects()
    for name in boundtrack.__all__:
        obj = getattr(boundtrack, name)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert f"{obj.__module__}.{obj.__qualname__}" in objects, name
    assert "boundtrack.control.base.Controller.step" in objects
    assert "boundtrack.control.tracker.ConstrainedController.step" in objects
    assert "boundtrack.solvers.exact" in objects and "boundtrack.solvers._kernel" not in objects
    assert len(objects) > 150


def test_dataclass_without_docstring_is_caught() -> None:
    """The dataclass rule of ``_own_doc``: an invented signature is not a docstring, a written one is."""
    from dataclasses import dataclass

    @dataclass
    class Undocumented:
        x: float

    @dataclass
    class Documented:
        """Says what it is."""

        x: float

    assert _own_doc(Undocumented) is None
    assert _own_doc(Documented) == "Says what it is."


@pytest.mark.parametrize("name", sorted(_public_objects()))
def test_public_name_has_a_docstring(name: str) -> None:
    doc = _own_doc(_public_objects()[name])
    assert doc is not None and doc.strip(), f"{name} has no docstring"

"""One-line messages from pydantic's validation errors, naming the field (and the CLI option, if given)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ValidationError

from boundtrack.spec.models import AXES, RunSpec, kind_model, kinds

#: Where the errors are about: a dotted spec path, e.g. ``controller.kv``.
Path = tuple[str, ...]


def _split_tag(loc: tuple[Any, ...]) -> tuple[list[str], str | None]:
    """``('controller', 'constrained', 'kv')`` -> (['controller', 'kv'], 'constrained')."""
    parts: list[str] = []
    for p in loc:
        if isinstance(p, int):
            parts.append(f"[{p}]")
        elif p.isidentifier() or p.replace("-", "_").replace(".", "_").isidentifier():
            parts.append(p)
        # else: a union member's name (e.g. 'tuple[float, float, float]'), not a field
    if len(parts) >= 2 and parts[0] in AXES and parts[1] in kinds(parts[0]):
        return [parts[0], *parts[2:]], parts[1]
    return parts, None


def _known(model: type[BaseModel], path: list[str]) -> list[str]:
    """The keys allowed at ``path`` (a section of :class:`RunSpec`)."""
    if not path:
        return list(model.model_fields)
    field = model.model_fields.get(path[0])
    sub = getattr(field, "annotation", None) if field is not None else None
    if isinstance(sub, type) and issubclass(sub, BaseModel):
        return _known(sub, path[1:])
    return []


def describe(exc: ValidationError, *, options: Mapping[Path, str] | None = None) -> str:
    """The first error of ``exc`` as one line: ``field: problem``.

    ``options`` maps spec paths to the CLI options that set them (``("controller", "kv") -> "--kv"``), so an
    error about a value given on the command line names the option.
    """
    err = exc.errors()[0]
    path, tag = _split_tag(err["loc"])
    where = ".".join(path).replace(".[", "[") or "spec"
    msg0 = str(err["msg"]).removeprefix("Value error, ")
    if not path and err["type"] == "value_error":  # a check across sections names its own field first
        head = msg0.split(":", 1)[0]
        for p, opt in (options or {}).items():
            if head == ".".join(p):
                return f"{opt}: {msg0.split(':', 1)[1].strip()}"
        return msg0
    if options:
        # The most specific option wins: `--set controller.horizon=abc` beside `--controller nmpc`.
        given = sorted(options.items(), key=lambda item: -len(item[0]))
        for p, opt in given:
            if tuple(path[: len(p)]) == p:
                where = opt if tuple(path) == p else f"{opt}: {where}"
                break
        else:
            for p, opt in given:
                if tuple(p[: len(path)]) == tuple(path):  # a check of a whole section an option is part of
                    where = opt
                    break
    kind = err["type"]
    if kind == "extra_forbidden":
        if tag is not None:
            model = kind_model(path[0], tag)
            return (f"{where}: not an option of {path[0]} kind {tag!r} "
                    f"(its options: {', '.join(model.options()) or 'none'})")
        known = _known(RunSpec, path[:-1])
        return f"{where}: unknown key" + (f" (known: {', '.join(known)})" if known else "")
    if kind == "union_tag_invalid":  # the tag is the section's kind field: name it once (--set plant.kind)
        where = where if where.endswith("kind") else f"{where}.kind"
        return f"{where}: expected one of {', '.join(kinds(path[0]))}, got {err['ctx']['tag']!r}"
    if kind == "union_tag_not_found":
        return f"{where}: missing 'kind' (one of {', '.join(kinds(path[0]))})"
    if kind == "missing":
        return f"{where}: missing section [{where}]" if len(path) == 1 and path[0] in AXES else f"{where}: missing"
    ctx = err.get("ctx") or {}
    got = err.get("input")
    bounds = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
    plain = {"finite_number": "must be finite", "float_parsing": "expected a number", "float_type": "expected a number",
             "int_parsing": "expected an integer", "int_type": "expected an integer",
             "int_from_float": "expected an integer", "bool_type": "expected true or false",
             "bool_parsing": "expected true or false", "string_type": "expected a string",
             "too_short": "too few items", "too_long": "too many items"}
    if kind in bounds:
        limit = next(iter(ctx.values()), "")
        return f"{where}: must be {bounds[kind]} {limit:g}, got {got!r}" if isinstance(limit, (int, float)) \
            else f"{where}: must be {bounds[kind]} {limit}, got {got!r}"
    if kind in plain:
        return f"{where}: {plain[kind]}, got {got!r}"
    if kind == "literal_error":
        return f"{where}: expected one of {ctx.get('expected', '').replace(' or ', ', ')}, got {got!r}"
    msg = str(err["msg"])
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if isinstance(got, dict):
        return f"{where}: {msg}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"{where}: expected a table, got {got!r}"
    return f"{where}: {msg[:1].lower()}{msg[1:]}, got {got!r}"

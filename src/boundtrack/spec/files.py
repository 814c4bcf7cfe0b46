"""Run specifications from files: shipped scenarios by name, TOML scenario files, and the JSON of a run.

``load_spec`` accepts a shipped scenario name (``boundtrack scenarios``), a ``.toml`` scenario file, a ``.json``
spec, or a run's ``summary.json`` (whose ``spec`` entry is the fully resolved spec of that run), so
``boundtrack run results/x/summary.json`` reruns a run bit for bit. Relative paths inside a file (a CSV
reference) are resolved against the file's folder and stored absolute.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from boundtrack.spec.errors import Path as SpecPath
from boundtrack.spec.errors import describe
from boundtrack.spec.models import ConstrainedSpec, RunSpec

#: The six experiments of Sections 4.1-4.4, in report order.
PAPER_SCENARIOS: tuple[str, ...] = (
    "paper-4.1-line-circle", "paper-4.1-square", "paper-4.2-disturbance", "paper-4.3-disturbance-T0-0.05",
    "paper-4.4-nlp", "paper-4.4-fixed",
)


def spec_from_dict(data: Mapping[str, Any], *, source: str = "spec", base_dir: Path | None = None,
                   options: Mapping[SpecPath, str] | None = None) -> RunSpec:
    """Validate a parsed table into a :class:`RunSpec`; ``ValueError`` (one line, prefixed ``source: ``).

    ``options``: spec paths set from the command line, to name the option in errors (see
    :func:`boundtrack.spec.errors.describe`).
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{source}: expected a table, got {type(data).__name__}")
    data = dict(data)
    ref = data.get("reference")
    if base_dir is not None and isinstance(ref, Mapping) and ref.get("kind") in ("csv", "path", "bag") \
            and isinstance(ref.get("path"), str):
        p = Path(ref["path"]).expanduser()
        data["reference"] = {**ref, "path": str(p if p.is_absolute() else (base_dir / p).resolve())}
    try:
        return RunSpec.model_validate(data)
    except ValidationError as exc:
        msg = describe(exc, options=options)
        raise ValueError(msg if options and msg.startswith("--") or msg.startswith(f"{source}:")
                         else f"{source}: {msg}") from None


def with_changes(spec: RunSpec, changes: Mapping[SpecPath, Any], *, options: Mapping[SpecPath, str] | None = None,
                 source: str = "spec") -> RunSpec:
    """A copy of ``spec`` with the values at ``changes``' paths set (validated again).

    A path ``("controller",)`` replaces the whole section (e.g. ``{"kind": "fixed"}``); longer paths set one
    key. An option that does not apply to the section's kind is an error naming it (or its CLI option).
    """
    data = spec.model_dump(mode="python", exclude_unset=False)
    if ("controller", "preset") in changes and data["controller"].get("kind") == "constrained":
        # A preset given now replaces the options it sets (the options changed with it still win).
        data["controller"] = {k: v for k, v in data["controller"].items() if k not in ConstrainedSpec.PRESET_OPTIONS}
    for path, value in sorted(changes.items(), key=lambda kv: len(kv[0])):
        node = data
        for key in path[:-1]:
            node = node.setdefault(key, {})
        node[path[-1]] = value
    return spec_from_dict(data, source=source, options=options)


def _packaged() -> dict[str, Any]:
    folder = resources.files("boundtrack.spec").joinpath("scenarios")
    return {p.name[:-5]: p for p in folder.iterdir() if p.name.endswith(".toml")}


def scenario_names() -> list[str]:
    """Names of the scenarios shipped with the package, sorted."""
    return sorted(_packaged())


def _read_text(path: Path, what: str) -> str:
    if path.is_dir():
        raise ValueError(f"{path}: is a directory, expected {what}")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text, expected {what}") from None


def load_spec(name_or_path: str | Path) -> RunSpec:
    """A shipped scenario by name, a TOML scenario file, a JSON spec, or a run's ``summary.json``."""
    key = str(name_or_path)
    packaged = _packaged()
    if key in packaged:
        data = tomllib.loads(packaged[key].read_text(encoding="utf-8"))
        return spec_from_dict(data, source=f"scenario {key}")
    path = Path(key).expanduser()
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json") and not path.exists():
        raise ValueError(f"scenario: unknown scenario {key!r}; known: {', '.join(scenario_names())} "
                         "(or give the path of a .toml scenario or a run's summary.json)")
    if suffix == ".json":
        text = _read_text(path, "a JSON run specification or a run's summary.json")
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: malformed JSON: {exc}") from None
        if isinstance(data, dict) and "spec" in data and "reference" not in data:
            data = data["spec"]
        return spec_from_dict(data, source=str(path), base_dir=path.parent)
    text = _read_text(path, "a TOML scenario")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: malformed TOML: {exc}") from None
    return spec_from_dict(data, source=str(path), base_dir=path.parent)


def spec_to_json(spec: RunSpec) -> dict[str, Any]:
    """The JSON form of ``spec`` (every option, defaults included): what ``summary.json`` stores."""
    return spec.model_dump(mode="json")


def json_schema() -> dict[str, Any]:
    """The JSON Schema of a run specification (as written to docs/spec.schema.json)."""
    schema = RunSpec.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "boundtrack run specification"
    return schema

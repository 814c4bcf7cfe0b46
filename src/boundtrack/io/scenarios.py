"""Scenario files: one TOML per experiment (schema in the README, "Scenario files").

A :class:`Scenario` is plain validated data; ``build_*`` turn it into the numeric objects of the lower
layers. Unknown keys are rejected with the dotted name of the key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.control import ConstrainedController, FixedGainController
from boundtrack.control.base import Controller
from boundtrack.core import reference as refs
from boundtrack.core.law import LOOKAHEADS
from boundtrack.core.params import GainBounds, Limits, PathLimits, check_finite, check_positive
from boundtrack.core.path import from_path
from boundtrack.core.reference import Reference
from boundtrack.io.reference_csv import read_path_csv, read_reference_csv
from boundtrack.sim.disturbance import Disturbance, GaussianNoise, ProportionalToReference, WheelSlip
from boundtrack.sim.plants import PLANTS, ActuatorLimits, make_plant
from boundtrack.solvers import METHODS

REFERENCE_KINDS = ("segments", "square", "figure-eight", "csv", "path")
#: Keys of ``[reference] kind = "path"`` that time the path with :func:`boundtrack.core.path.from_path`.
PATH_LIMIT_KEYS = ("a_max", "alpha_max", "wheel_speed_max", "track_width")
CONTROLLER_KINDS = ("constrained", "fixed")
DISTURBANCE_KINDS = ("none", "eq26", "gaussian", "slip")

_TOP = {"name", "description", "sample_time", "start", "limits", "reference", "controller", "plant",
        "disturbance", "metrics", "allow_infeasible_reference"}
_SECTIONS: dict[str, set[str]] = {
    "limits": {"v_max", "w_max"},
    "reference": {"kind", "start", "theta0", "segments", "side", "speed", "laps", "ccw", "center", "size", "path",
                  *PATH_LIMIT_KEYS},
    "controller": {"kind", "method", "heading_lookahead", "kv_min", "kw_min", "kv_max", "kw_max", "kv", "kw",
                   "keep_curvature", "clip"},
    "plant": {"kind", "actuator_v_max", "actuator_w_max"},
    "disturbance": {"kind", "factor", "sigma_v", "sigma_w", "bias_v", "bias_w", "slip_v", "slip_w"},
    "metrics": {"convergence_threshold", "steady_after"},
}


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs. Sections are kept as validated dicts; see the README for the keys."""

    name: str
    sample_time: float
    start: tuple[float, float, float]
    limits: Limits
    reference: dict[str, Any]
    controller: dict[str, Any] = field(default_factory=lambda: {"kind": "constrained"})
    plant: dict[str, Any] = field(default_factory=lambda: {"kind": "arc"})
    disturbance: dict[str, Any] = field(default_factory=lambda: {"kind": "none"})
    metrics: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    allow_infeasible_reference: bool = False
    seed: int = 0
    base_dir: Path | None = None

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (and validated again)."""
        return _validated(dataclasses.replace(self, **changes))

    def with_section(self, section: str, **changes: Any) -> Scenario:
        """A copy with keys of one section (``controller``, ``plant``, ...) changed; None values are dropped."""
        new = dict(getattr(self, section))
        new.update({k: v for k, v in changes.items() if v is not None})
        return self.replace(**{section: new})

    # -- builders -------------------------------------------------------------------------------------
    def path_limits(self) -> PathLimits:
        """The limits a reference is checked against: ``[limits]`` and, for ``kind = "path"``, its timing limits."""
        r = self.reference
        extra = {k: r[k] for k in PATH_LIMIT_KEYS if k in r} if r["kind"] == "path" else {}
        return PathLimits.from_limits(self.limits, **extra)

    def build_reference(self) -> Reference:
        """The sampled reference, refused if it needs more than :meth:`path_limits` allow (speed, turn rate, and
        for a path its accelerations and wheel speeds) unless ``allow_infeasible_reference``."""
        r = self.reference
        t0 = self.sample_time
        kind = r["kind"]
        if kind == "segments":
            ref = refs.from_segments(_point(r.get("start", (0.0, 0.0)), "reference.start"),
                                     [tuple(s) for s in r["segments"]], t0, theta0=r.get("theta0", 0.0))
        elif kind == "square":
            ref = refs.square(_point(r.get("start", (0.0, 0.0)), "reference.start"), r.get("side", 4.0),
                              r.get("speed", 0.3), t0, laps=r.get("laps", 2.0), ccw=r.get("ccw", True))
        elif kind == "figure-eight":
            ref = refs.figure_eight(_point(r.get("center", (0.0, 0.0)), "reference.center"), r.get("size", 2.0),
                                    r.get("speed", 0.3), t0, laps=r.get("laps", 1.0))
        else:
            path = Path(r["path"])
            if not path.is_absolute() and self.base_dir is not None:
                path = self.base_dir / path
            if kind == "csv":
                ref = read_reference_csv(path, t0)
            else:
                xy = read_path_csv(path)
                try:
                    ref = from_path(xy, t0, self.path_limits())
                except ValueError as exc:
                    raise ValueError(f"{path}: {exc}") from None
        if not self.allow_infeasible_reference:
            bad = ref.first_violation(self.path_limits())
            if bad is not None:
                raise ValueError(f"{bad} (use --allow-infeasible-reference to run it anyway)")
        return ref

    def build_controller(self) -> Controller:
        c = self.controller
        if c["kind"] == "fixed":
            return FixedGainController(self.sample_time, kv=c.get("kv", 0.94), kw=c.get("kw", 0.94),
                                       limits=self.limits if c.get("clip", False) else None,
                                       heading_lookahead=c.get("heading_lookahead", "predict"))
        gains = GainBounds(kv_min=c.get("kv_min", 0.92), kw_min=c.get("kw_min", 0.94),
                           kv_max=c.get("kv_max", 1.0), kw_max=c.get("kw_max", 1.0))
        return ConstrainedController(self.limits, self.sample_time, gains=gains,
                                     heading_lookahead=c.get("heading_lookahead", "predict"),
                                     method=c.get("method", "exact"), keep_curvature=c.get("keep_curvature", False))

    def build_plant(self) -> Any:
        return make_plant(self.plant.get("kind", "arc"), self.sample_time)

    def build_actuator(self) -> ActuatorLimits | None:
        p = self.plant
        if "actuator_v_max" not in p and "actuator_w_max" not in p:
            return None
        return ActuatorLimits(p.get("actuator_v_max", math.inf), p.get("actuator_w_max", math.inf))

    def build_disturbance(self) -> Disturbance | None:
        d = self.disturbance
        kind = d.get("kind", "none")
        if kind == "none":
            return None
        if kind == "eq26":
            return ProportionalToReference(d.get("factor", 0.1))
        if kind == "slip":
            return WheelSlip(d.get("slip_v", 0.05), d.get("slip_w", 0.05))
        rng = np.random.default_rng(self.seed)  # the run's one generator, seeded here at the edge
        return GaussianNoise(d.get("sigma_v", 0.02), d.get("sigma_w", 0.02), rng, d.get("bias_v", 0.0),
                             d.get("bias_w", 0.0))


def _point(p: Any, name: str) -> tuple[float, float]:
    return float(p[0]), float(p[1])


def _expect(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(msg)


def _num_list(value: Any, n: int, name: str) -> tuple[float, ...]:
    _expect(isinstance(value, (list, tuple)) and len(value) == n,
            f"{name}: expected a list of {n} numbers, got {value!r}")
    return tuple(check_finite(f"{name}[{i}]", _number(v, f"{name}[{i}]")) for i, v in enumerate(value))


def _number(v: Any, name: str) -> float:
    _expect(isinstance(v, (int, float)) and not isinstance(v, bool), f"{name}: expected a number, got {v!r}")
    return float(v)


def _kind(section: dict[str, Any], name: str, default: str, choices: tuple[str, ...]) -> dict[str, Any]:
    """A copy of ``section`` with its ``kind`` checked against ``choices`` (default filled in)."""
    out = dict(section)
    kind = out.get("kind", default)
    _expect(kind in choices, f"{name}.kind: expected one of {', '.join(choices)}, got {kind!r}")
    out["kind"] = kind
    return out


def _validated(s: Scenario) -> Scenario:
    """Check every section's keys and values; return the scenario with normalised values."""
    name = s.name
    _expect(isinstance(name, str) and name.strip() != "" and "/" not in name and name not in (".", ".."),
            f"name: expected a non-empty run name without '/', got {name!r}")
    check_positive("sample_time", _number(s.sample_time, "sample_time"))
    start = _num_list(s.start, 3, "start")
    for section, allowed in _SECTIONS.items():
        sec = getattr(s, section) if section != "limits" else {}
        _expect(isinstance(sec, dict), f"{section}: expected a table")
        for key in sec:
            _expect(key in allowed, f"{section}.{key}: unknown key (known: {', '.join(sorted(allowed))})")
    r = _kind(s.reference, "reference", "segments", REFERENCE_KINDS)
    kind = r["kind"]
    for key in ("start", "center"):
        if key in r:
            r[key] = _num_list(r[key], 2, f"reference.{key}")
    for key in ("theta0", "side", "speed", "laps", "size"):
        if key in r:
            r[key] = check_finite(f"reference.{key}", _number(r[key], f"reference.{key}"))
    if kind == "segments":
        segs = r.get("segments")
        _expect(isinstance(segs, list) and len(segs) > 0, "reference.segments: expected a list of [V, W, duration]")
        r["segments"] = [_num_list(seg, 3, f"reference.segments[{i}]") for i, seg in enumerate(segs)]
    if kind == "csv":
        _expect(isinstance(r.get("path"), str), "reference.path: expected the path of a CSV file (t,x,y[,theta])")
    if kind == "path":
        _expect(isinstance(r.get("path"), str), "reference.path: expected the path of a CSV file (x,y)")
    for key in PATH_LIMIT_KEYS:
        if key in r:
            _expect(kind == "path", f"reference.{key}: only for kind = \"path\" (it times the path)")
            r[key] = check_positive(f"reference.{key}", _number(r[key], f"reference.{key}"))
    if kind == "path":
        try:
            PathLimits.from_limits(s.limits, **{k: r[k] for k in PATH_LIMIT_KEYS if k in r})
        except ValueError as exc:
            raise ValueError(f"reference.{exc}") from None
    c = _kind(s.controller, "controller", "constrained", CONTROLLER_KINDS)
    if "method" in c:
        _expect(c["method"] in METHODS, f"controller.method: expected one of {', '.join(METHODS)}, got {c['method']!r}")
    if "heading_lookahead" in c:
        _expect(c["heading_lookahead"] in LOOKAHEADS,
                f"controller.heading_lookahead: expected one of {', '.join(LOOKAHEADS)}, "
                f"got {c['heading_lookahead']!r}")
    for key in ("kv_min", "kw_min", "kv_max", "kw_max", "kv", "kw"):
        if key in c:
            c[key] = _number(c[key], f"controller.{key}")
    GainBounds(kv_min=c.get("kv_min", 0.92), kw_min=c.get("kw_min", 0.94), kv_max=c.get("kv_max", 1.0),
               kw_max=c.get("kw_max", 1.0))
    p = _kind(s.plant, "plant", "arc", PLANTS)
    for key in ("actuator_v_max", "actuator_w_max"):
        if key in p:
            p[key] = check_positive(f"plant.{key}", _number(p[key], f"plant.{key}"))
    d = _kind(s.disturbance, "disturbance", "none", DISTURBANCE_KINDS)
    for key in ("factor", "sigma_v", "sigma_w", "bias_v", "bias_w", "slip_v", "slip_w"):
        if key in d:
            d[key] = check_finite(f"disturbance.{key}", _number(d[key], f"disturbance.{key}"))
    m = dict(s.metrics)
    if "convergence_threshold" in m:
        key = "metrics.convergence_threshold"
        m["convergence_threshold"] = check_positive(key, _number(m["convergence_threshold"], key))
    if "steady_after" in m:
        m["steady_after"] = _number(m["steady_after"], "metrics.steady_after")
    return dataclasses.replace(s, start=start, reference=r, controller=c, plant=p, disturbance=d, metrics=m,
                               sample_time=float(s.sample_time))


def scenario_from_dict(data: dict[str, Any], *, source: str = "scenario", base_dir: Path | None = None) -> Scenario:
    """Validate a parsed TOML table into a :class:`Scenario`; errors are prefixed with ``source``."""
    try:
        for key in data:
            _expect(key in _TOP, f"{key}: unknown key (known: {', '.join(sorted(_TOP))})")
        _expect("reference" in data, "reference: missing section [reference]")
        lim = data.get("limits", {})
        _expect(isinstance(lim, dict), "limits: expected a table")
        for key in lim:
            _expect(key in _SECTIONS["limits"], f"limits.{key}: unknown key (known: v_max, w_max)")
        limits = Limits(_number(lim.get("v_max", 0.5), "limits.v_max"), _number(lim.get("w_max", 0.45), "limits.w_max"))
        aif = data.get("allow_infeasible_reference", False)
        _expect(isinstance(aif, bool), "allow_infeasible_reference: expected true or false")
        desc = data.get("description", "")
        _expect(isinstance(desc, str), "description: expected a string")
        scn = Scenario(
            name=data.get("name", "run"), sample_time=data.get("sample_time", 0.1),
            start=data.get("start", [0.0, 0.0, 0.0]), limits=limits, reference=data["reference"],
            controller=data.get("controller", {"kind": "constrained"}), plant=data.get("plant", {"kind": "arc"}),
            disturbance=data.get("disturbance", {"kind": "none"}), metrics=data.get("metrics", {}),
            description=desc, allow_infeasible_reference=aif, base_dir=base_dir,
        )
        return _validated(scn)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def _packaged() -> dict[str, Any]:
    return {p.name[:-5]: p for p in resources.files("boundtrack.io").joinpath("scenarios").iterdir()
            if p.name.endswith(".toml")}


def scenario_names() -> list[str]:
    """Names of the scenarios shipped with the package, sorted."""
    return sorted(_packaged())


PAPER_SCENARIOS: tuple[str, ...] = (
    "paper-4.1-line-circle", "paper-4.1-square", "paper-4.2-disturbance", "paper-4.3-disturbance-T0-0.05",
    "paper-4.4-nlp", "paper-4.4-fixed",
)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name, or a user's TOML file by path (same schema)."""
    key = str(name_or_path)
    packaged = _packaged()
    if key in packaged:
        text = packaged[key].read_text(encoding="utf-8")
        source, base = f"scenario {key}", None
    else:
        path = Path(key)
        if path.suffix.lower() != ".toml" and not path.exists():
            raise ValueError(f"scenario: unknown scenario {key!r}; known: {', '.join(scenario_names())} "
                             "(or give the path of a .toml file)")
        if not path.is_file():
            raise ValueError(f"{path}: no such file")
        raw = path.read_bytes()
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ValueError(f"{path}: not UTF-8 text, expected a TOML scenario") from None
        source, base = str(path), path.parent
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: malformed TOML: {exc}") from None
    return scenario_from_dict(data, source=source, base_dir=base)

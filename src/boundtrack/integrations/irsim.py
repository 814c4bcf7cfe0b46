"""boundtrack's constrained tracker as the controller of an `ir-sim <https://github.com/hanruihua/ir-sim>`_
differential-drive robot. Needs the optional extra ``boundtrack[irsim]`` (PyPI ``ir-sim``).

Two ways in, both driving the robot with :class:`~boundtrack.control.tracker.ConstrainedController` (Eq. 11
with the gains of Section 3.2 re-chosen each sample, so ``|V| <= v_max`` and ``|W| <= w_max`` at every
sample):

* :class:`IrsimTracker` in your own loop: ``env.step(tracker.action(env.robot.state, n))``. It takes ir-sim's
  state, an array of shape (3, 1) ``[x m, y m, theta rad]``, and returns ir-sim's diff-drive action, shape
  (2, 1) ``[V m/s, W rad/s]``.
* the ir-sim behavior ``boundtrack`` (``("diff", "boundtrack")`` in ir-sim's class-behavior registry),
  selectable from a world YAML::

      robot:
        - kinematics: {name: diff}
          vel_max: [0.5, 0.45]
          vel_min: [-0.5, -0.45]
          acce: [0.5, 1.5]
          behavior:
            name: boundtrack
            reference: {kind: figure_eight, center: [0, 0], size: 2.0, speed: 0.3}

  Importing this module registers it (as does ``env.load_behavior("boundtrack.integrations.irsim")``).

The limits are read from the robot (:func:`limits_from_robot`): ``v_max = vel_max[0]``, ``w_max =
min(vel_max[1], -vel_min[1])``, and a finite ``acce = [a, alpha]`` becomes the controller's robot limits
``a_max = a`` (m/s^2), ``alpha_max = alpha`` (rad/s^2), held inside the per-sample NLP from the command sent
before (docs/robot-limits-nlp.md). ir-sim applies the window ``velocity +- acce * step_time`` to what it
receives; since every command already lies in it, ir-sim applies the command unchanged (the robot starts at
rest, as the controller assumes). Sample ``n`` is the world's step count, so the reference's sample 0 is the
world's start.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

import numpy as np

from boundtrack.control.base import Command
from boundtrack.control.tracker import ConstrainedController
from boundtrack.core.params import GainBounds, Limits
from boundtrack.core.reference import Reference, figure_eight, from_samples, from_segments, square

#: Name of the ir-sim behavior, and the kinematics it is registered for.
BEHAVIOR = "boundtrack"
KINEMATICS = "diff"
INSTALL_HINT = "ir-sim is not installed: pip install 'boundtrack[irsim]'"


def _irsim_registry() -> ModuleType:
    try:
        from irsim.lib.behavior import behavior_registry
    except ImportError as exc:
        raise ImportError(INSTALL_HINT) from exc
    return behavior_registry


def pose_from_state(state: Any) -> tuple[float, float, float]:
    """``(x, y, theta)`` from ir-sim's state: shape (k, 1) with k >= 3 (a diff robot's is (3, 1)), or (k,)."""
    arr = np.asarray(state, dtype=float)
    if arr.ndim == 2 and arr.shape[0] >= 3 and arr.shape[1] == 1:
        x, y, th = arr[:3, 0]
    elif arr.ndim == 1 and arr.shape[0] >= 3:
        x, y, th = arr[:3]
    else:
        raise ValueError(f"state: expected ir-sim's state of shape (3, 1), got shape {arr.shape}")
    return float(x), float(y), float(th)


def _robot_acce(robot: Any) -> tuple[float | None, float | None]:
    """ir-sim's acceleration limits ``[a, alpha]`` of a diff robot (m/s^2, rad/s^2); None where unbounded."""
    info = getattr(robot, "info", None)
    raw = getattr(info, "acce", None) if info is not None else None
    if raw is None:
        raw = getattr(robot, "acce", None)
    if raw is None:
        return None, None
    acce = np.asarray(raw, dtype=float).ravel()
    if acce.size < 2 or np.isnan(acce[:2]).any() or (acce[:2] <= 0.0).any():
        raise ValueError(f"robot.acce: expected [linear, angular] > 0 (m/s^2, rad/s^2), got {acce.tolist()}")
    a, alpha = (None if math.isinf(x) else float(x) for x in acce[:2])
    return a, alpha


def limits_from_robot(robot: Any, direction: str = "forward") -> Limits:
    """The limits of an ir-sim diff robot, for :class:`ConstrainedController`.

    ``v_max = vel_max[0]``, ``w_max = min(vel_max[1], -vel_min[1])`` (m/s, rad/s). A finite ``acce = [a,
    alpha]`` (ir-sim's acceleration limits; unbounded by default) adds ``a_max = a`` and ``alpha_max = alpha``
    (a :class:`~boundtrack.core.params.Limits`), so no command leaves ir-sim's window
    ``velocity +- acce * step_time``. The paper's law drives forward (V = |Delta| / T0 >= 0), so ``vel_min[0]``
    must allow V = 0; with ``direction="reverse"`` (V in [-v_max, v_max]) ``v_max`` is also at most
    ``-vel_min[0]``, which must then be < 0.
    """
    vmin = np.asarray(robot.vel_min, dtype=float).ravel()
    vmax = np.asarray(robot.vel_max, dtype=float).ravel()
    if vmin.size < 2 or vmax.size < 2:
        raise ValueError(f"robot.vel_max: expected [linear, angular], got {vmax.tolist()}")
    if vmin[0] > 0.0:
        raise ValueError(f"robot.vel_min: the linear minimum must be <= 0 (the law stops at V = 0), got {vmin[0]}")
    v_max = float(vmax[0])
    if direction == "reverse":
        if vmin[0] >= 0.0:
            raise ValueError(f"robot.vel_min: direction 'reverse' drives backwards, so the linear minimum must be "
                             f"< 0, got {vmin[0]}")
        v_max = min(v_max, float(-vmin[0]))
    w_max = float(min(vmax[1], -vmin[1]))
    a_max, alpha_max = _robot_acce(robot)
    if a_max is None and alpha_max is None:
        return Limits(v_max=v_max, w_max=w_max)
    return Limits(v_max, w_max, a_max=a_max, alpha_max=alpha_max)


class IrsimTracker:
    """The constrained controller with ir-sim's shapes: (3, 1) state in, (2, 1) ``[V, W]`` action out.

    Parameters
    ----------
    reference : the trajectory to track, sampled at ir-sim's ``step_time``.
    limits : ``|V| <= v_max`` (m/s), ``|W| <= w_max`` (rad/s), and a
        :class:`~boundtrack.core.params.Limits`'s acceleration limits; see :meth:`for_robot` to read them
        from ir-sim.
    controller : a ready controller (its sample time must be the reference's); by default a
        :class:`ConstrainedController` built from ``limits`` and ``options`` (``gains``, ``heading_lookahead``,
        ``keep_curvature``, ``speed_law``, ``direction``, ``observer``).

    ``last`` is the :class:`~boundtrack.control.base.Command` of the latest :meth:`action` (gains, status,
    the law's output before saturation), or None.
    """

    def __init__(self, reference: Reference, limits: Limits, *,
                 controller: ConstrainedController | None = None, **options: Any) -> None:
        if controller is not None and options:
            raise ValueError(f"options: give either a controller or options for one, not both ({', '.join(options)})")
        self.reference = reference
        self.limits = limits
        self.controller = controller or ConstrainedController(limits, reference.sample_time, **options)
        self.last: Command | None = None

    @classmethod
    def for_robot(cls, robot: Any, reference: Reference, **options: Any) -> IrsimTracker:
        """A tracker with the limits of an ir-sim robot (:func:`limits_from_robot`: bounds and ``acce``)."""
        direction = str(options.get("direction", "forward"))
        return cls(reference, limits_from_robot(robot, direction), **options)

    def reset(self) -> None:
        """Forget the controller's state before a new run."""
        self.controller.reset()
        self.last = None

    def action(self, state: Any, n: int) -> np.ndarray:
        """ir-sim's action ``[[V], [W]]`` (m/s, rad/s), shape (2, 1), for the robot at ``state`` at sample ``n``."""
        cmd = self.controller.step(pose_from_state(state), self.reference, int(n))
        self.last = cmd
        return np.array([[cmd.v], [cmd.w]])


# --- the YAML behavior ---------------------------------------------------------------------------------------
#: Reference kinds a world YAML can name: builder, its positional fields before sample_time, optional fields.
REFERENCE_KINDS: dict[str, tuple[Callable[..., Reference], tuple[str, ...], tuple[str, ...]]] = {
    "figure_eight": (figure_eight, ("center", "size", "speed"), ("laps",)),
    "square": (square, ("start", "side", "speed"), ("laps", "ccw")),
    "segments": (from_segments, ("start", "segments"), ("theta0",)),
    "samples": (from_samples, ("t", "xy"), ("theta",)),
}
_POINT_FIELDS = frozenset({"center", "start"})
_ARRAY_FIELDS = frozenset({"t", "xy", "theta"})
_BEHAVIOR_KEYS = frozenset({"name", "target_roles", "reference", "heading_lookahead", "gains", "keep_curvature",
                            "speed_law", "direction"})


def reference_from_config(spec: Any, sample_time: float, *, where: str = "behavior.reference") -> Reference:
    """The reference a world YAML describes (``kind`` one of :data:`REFERENCE_KINDS`), at ``sample_time``.

    Raises ``ValueError`` naming ``where.<field>`` for a missing, unknown or bad field.
    """
    if not isinstance(spec, Mapping):
        raise ValueError(f"{where}: expected a mapping with a 'kind', got {spec!r}")
    kind = spec.get("kind")
    if kind not in REFERENCE_KINDS:
        raise ValueError(f"{where}.kind: expected one of {', '.join(REFERENCE_KINDS)}, got {kind!r}")
    builder, required, optional = REFERENCE_KINDS[kind]
    unknown = sorted(set(spec) - {"kind", *required, *optional})
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: not an option of kind {kind!r} (options: "
                         f"{', '.join((*required, *optional))})")
    missing = [k for k in required if k not in spec]
    if missing:
        raise ValueError(f"{where}.{missing[0]}: required for kind {kind!r}")

    def value(key: str) -> Any:
        v = spec[key]
        if key in _POINT_FIELDS:
            if not (isinstance(v, (list, tuple)) and len(v) == 2):
                raise ValueError(f"{where}.{key}: expected [x, y] in m, got {v!r}")
            return float(v[0]), float(v[1])
        if key in _ARRAY_FIELDS:
            return np.asarray(v, dtype=float)
        return v

    try:
        return builder(*(value(k) for k in required), sample_time, **{k: value(k) for k in optional if k in spec})
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from None


class BoundtrackBehavior:
    """ir-sim's class behavior ``boundtrack`` for ``diff`` robots (see the module doc for the YAML keys).

    ir-sim builds it once per robot as ``BoundtrackBehavior(object_info, **behavior)`` and calls it every
    step. The reference and the tracker are built at the first call, when the world's step time is known;
    a bad option raises ``ValueError`` from that first ``env.step()`` naming ``behavior.<field>``.
    YAML keys: ``reference`` (required), ``heading_lookahead``, ``gains`` (``kv_min``, ``kw_min``, ``kv_max``,
    ``kw_max``), ``keep_curvature``, ``speed_law`` (``paper``, ``projected``), ``direction`` (``forward``,
    ``reverse``).
    """

    def __init__(self, object_info: Any = None, **config: Any) -> None:
        self.config = dict(config)
        self.tracker: IrsimTracker | None = None

    def _build(self, ego_object: Any) -> IrsimTracker:
        unknown = sorted(set(self.config) - _BEHAVIOR_KEYS)
        if unknown:
            raise ValueError(f"behavior.{unknown[0]}: not an option of the boundtrack behavior (options: "
                             f"{', '.join(sorted(_BEHAVIOR_KEYS - {'name', 'target_roles'}))})")
        if "reference" not in self.config:
            raise ValueError("behavior.reference: required by the boundtrack behavior")
        ref = reference_from_config(self.config["reference"], float(ego_object._world_param.step_time))
        options: dict[str, Any] = {}
        for key in ("heading_lookahead", "speed_law", "direction"):
            if key in self.config:
                options[key] = str(self.config[key])
        if "keep_curvature" in self.config:
            options["keep_curvature"] = bool(self.config["keep_curvature"])
        gains = self.config.get("gains")
        if gains is not None:
            if not isinstance(gains, Mapping):
                raise ValueError(f"behavior.gains: expected a mapping of kv_min, kw_min, kv_max, kw_max, got {gains!r}")
            try:
                options["gains"] = GainBounds(**gains)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"behavior.gains: {exc}") from None
        try:
            return IrsimTracker.for_robot(ego_object, ref, **options)
        except ValueError as exc:
            raise ValueError(f"behavior: {exc}") from None

    def __call__(self, ego_object: Any, external_objects: Any = None, **kwargs: Any) -> np.ndarray:
        if self.tracker is None:
            self.tracker = self._build(ego_object)
        return self.tracker.action(ego_object.state, int(ego_object._world_param.count))


def register_behavior() -> None:
    """Register :class:`BoundtrackBehavior` as ir-sim's ``("diff", "boundtrack")`` class behavior (idempotent).

    Raises ``ImportError`` without ir-sim, ``ValueError`` if another behavior holds the name.
    """
    reg = _irsim_registry()
    key = (KINEMATICS, BEHAVIOR)
    held = reg.behaviors_class_map.get(key)
    if held is None:
        reg.register_behavior_class(KINEMATICS, BEHAVIOR)(BoundtrackBehavior)
    elif (getattr(held, "__module__", None), getattr(held, "__qualname__", None)) != (__name__, "BoundtrackBehavior"):
        raise ValueError(f"ir-sim behavior {key}: already registered by {held!r}")


if importlib.util.find_spec("irsim") is not None:  # importing the integration makes the YAML name available
    register_behavior()

"""The optimum of one comparison scenario, through a cache the caller gives (no I/O here, no global state).

:func:`optimal_for_scenario` is what the comparison calls per scenario x plant x disturbance. The cache is any
object with ``get(key) -> OptimalResult | None`` and ``put(key, result)`` (:class:`ResultCache`), e.g.
:class:`boundtrack.io.optimal_cache.OptimalCache`; :func:`cache_key` names a problem by a hash of everything
that determines its solution.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from boundtrack._version import __version__
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference
from boundtrack.optimal._nlp import FORMULATION_VERSION, STARTS, OptimalResult, optimal_tracking, robot_limits_of
from boundtrack.sim.disturbance import Disturbance


class ScenarioLike(Protocol):
    """What :func:`optimal_for_scenario` needs of a scenario (e.g. the comparison's ``Scenario``)."""

    @property
    def reference(self) -> Reference:
        """The sampled reference."""
        ...

    @property
    def start(self) -> tuple[float, float, float]:
        """The robot's start pose (x m, y m, theta rad)."""
        ...

    @property
    def limits(self) -> Limits:
        """The bounds the commands must hold."""
        ...


class ResultCache(Protocol):
    """A store of solved problems by :func:`cache_key`; ``get`` returns None on a miss."""

    def get(self, key: str) -> OptimalResult | None:
        """The result stored under ``key``, or None."""
        ...

    def put(self, key: str, result: OptimalResult) -> None:
        """Store ``result`` under ``key``."""
        ...


def cache_key(reference: Reference, start: Sequence[float], plant_name: str, limits: Limits, *,
              disturbance: Disturbance | None = None, options: Mapping[str, Any] | None = None) -> str:
    """SHA-256 (hex) of everything that fixes the solution of :func:`optimal_tracking`.

    Hashed: the reference's arrays (``t, xy, theta, v, w`` as float64 bytes) and T0, the start pose, the
    plant, the limits (with the robot limits of a Limits), the disturbance's ``repr`` (its type and every
    field), the solver options (``starts``, ``max_iter``, ``tol``, ...; JSON, keys sorted),
    :data:`~boundtrack.optimal.FORMULATION_VERSION` and the package version. Floats enter by their exact hex
    form, so equal keys mean bit-identical problems.
    """
    h = hashlib.sha256()
    for name in ("t", "xy", "theta", "v", "w"):
        arr = np.ascontiguousarray(getattr(reference, name), dtype=np.float64)
        h.update(name.encode() + str(arr.shape).encode() + arr.tobytes())
    head = {
        "sample_time": float(reference.sample_time).hex(), "start": [float(x).hex() for x in start],
        "plant": plant_name, "limits": _limits_key(limits),
        "disturbance": repr(disturbance), "options": _jsonable(dict(options or {})),
        "formulation": FORMULATION_VERSION, "boundtrack": __version__,
    }
    h.update(json.dumps(head, sort_keys=True).encode())
    return h.hexdigest()


def _limits_key(limits: Limits) -> list[Any]:
    """``[v_max, w_max]`` in hex, then, for robot limits, ``{name: hex}`` of those set (so a problem without
    them keeps the key it always had)."""
    out: list[Any] = [float(limits.v_max).hex(), float(limits.w_max).hex()]
    robot = robot_limits_of(limits)
    if robot is not None:
        out.append({k: float(getattr(robot, k)).hex() for k in ("a_max", "alpha_max", "wheel_speed_max", "track_width")
                    if getattr(robot, k) is not None})
    return out


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj.hex()
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    raise ValueError(f"options: {obj!r} cannot be part of a cache key (use numbers, strings, lists, dicts)")


#: Dynamic plants whose optimum starts from the optimum of the same problem on a kinematic plant (see
#: :func:`optimal_for_scenario`).
KINEMATIC_TWIN: dict[str, str] = {"pioneer": "arc", "pioneer-p3dx": "arc"}


def optimal_for_scenario(scenario: ScenarioLike, plant: str = "arc", *, disturbance: Disturbance | None = None,
                         cache: ResultCache | None = None, starts: Sequence[str] = STARTS, hops: int = 2,
                         seed: int = 0, max_iter: int = 3000, tol: float = 1e-10,
                         ipopt_options: Mapping[str, Any] | None = None,
                         limits: Limits | None = None, kinematic_start: bool = True) -> OptimalResult:
    """:func:`optimal_tracking` on ``scenario``'s reference, start and limits, looked up in ``cache`` first.

    ``limits``: instead of ``scenario.limits``, e.g. a :class:`~boundtrack.core.params.Limits` with the
    robot limits the scenario's runs hold (acceleration, wheel speeds; the comparison passes them).
    A miss is solved and stored (successful or not: a failure is a result too, with ``success=False``, and is
    reported from the cache the same way). No ``warm_start`` here: the key covers only the named ``starts``.

    ``kinematic_start``: on a plant of :data:`KINEMATIC_TWIN` (the Pioneer's dynamic models), solve the same
    problem on its kinematic twin first (through ``cache``, with these ``starts``), then the dynamic problem
    from that one solution and ``hops`` basin hops, instead of from every start: an IPOPT iteration on the
    dynamic model costs several times more, and the kinematic optimum lies in the basin the starts find
    (docs/optimal.md has the measurements). If the twin's solve fails, the ``starts`` are used.
    """
    twin = KINEMATIC_TWIN.get(plant) if kinematic_start else None
    options = {"starts": list(starts), "hops": hops, "seed": seed, "max_iter": max_iter, "tol": tol,
               "ipopt": dict(ipopt_options or {}), **({"kinematic_start": twin} if twin else {})}
    lim = scenario.limits if limits is None else limits
    key = None
    if cache is not None:
        key = cache_key(scenario.reference, scenario.start, plant, lim, disturbance=disturbance,
                        options=options)
        hit = cache.get(key)
        if hit is not None:
            return hit
    warm: dict[str, tuple[Any, Any]] = {}
    if twin:
        kin = optimal_for_scenario(scenario, twin, disturbance=disturbance, cache=cache, starts=starts, hops=hops,
                                   seed=seed, max_iter=max_iter, tol=tol, ipopt_options=ipopt_options,
                                   limits=limits)
        if kin.success:
            warm = {"kinematic": (kin.v, kin.w)}
    result = optimal_tracking(scenario.reference, scenario.start, plant, lim, disturbance=disturbance,
                              starts=() if warm else starts, warm_start=warm, hops=hops, seed=seed,
                              max_iter=max_iter, tol=tol, ipopt_options=ipopt_options)
    if cache is not None and key is not None:
        cache.put(key, result)
    return result

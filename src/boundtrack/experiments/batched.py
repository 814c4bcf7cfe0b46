"""Run specifications on the batched engine (:mod:`boundtrack.sim.batch`) where it can run them.

:func:`unbatchable` says why a :class:`~boundtrack.spec.RunSpec` cannot run batched (None: it can);
:func:`execute_batch` runs many specs at once and returns what :func:`boundtrack.experiments.run.execute`'s
summaries hold, bit for bit, except the wall-clock ``solve_time_us_*`` (the batch's time per robot-sample).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from pydantic import BaseModel

from boundtrack.control.preview import PreviewCache
from boundtrack.core.reference import Reference
from boundtrack.sim import batch
from boundtrack.solvers.exact import SETTING_NAMES
from boundtrack.spec import ActuatorPlantSpec, ConstrainedSpec, RunSpec

#: Options of each section the engine knows: the controller's are its solver settings record's
#: (:data:`boundtrack.solvers.exact.SETTINGS`), the preview and the observer; any other option (one added
#: later) must keep its default.
_KNOWN: dict[str, frozenset[str]] = {
    # A preset is its values.
    "controller": frozenset({"kind", "method", "preview", "preset", *SETTING_NAMES}),
    "plant": frozenset({"kind", "base", "actuator_v_max", "actuator_w_max"}),
    "disturbance": frozenset({"kind", "factor", "slip_v", "slip_w"}),
    "metrics": frozenset({"convergence_threshold", "steady_after"}),
    "run": frozenset({"hold_after"}),
}


def _unknown_option(section: str, model: BaseModel) -> str | None:
    """The first option of ``model`` the engine does not know that is not at its default, else None."""
    for name, info in type(model).model_fields.items():
        if name not in _KNOWN[section] and getattr(model, name) != info.default:
            return f"{section}.{name} = {getattr(model, name)!r} is not supported by the batched engine"
    return None


def _robot_plant(spec: RunSpec) -> str:
    """The plant kind of the robot itself (an ``actuator`` plant's ``base``)."""
    return spec.plant.base if isinstance(spec.plant, ActuatorPlantSpec) else spec.plant.kind


def unbatchable(spec: RunSpec) -> str | None:
    """Why ``spec`` cannot run on the batched engine, in words; None if it can.

    Batchable: the constrained controller with the exact solver and any of its options (gains, look-ahead,
    speed law, direction, preview, observer, robot limits, arrival), on every plant (``euler``, ``arc``, the
    Pioneer models, each inside the ``actuator`` plant or not), with no
    disturbance, ``eq26`` or ``slip`` (not ``gaussian``: its random stream is the scalar loop's), with or without
    actuator clipping, on any reference (turns in place included), held past its end or not
    (``run.hold_after``); not ``run.strict_reference``.
    """
    c = spec.controller
    if c.kind != "constrained":
        return f"controller kind {c.kind!r} (only constrained)"
    if c.method != "exact":
        return f"controller.method {c.method!r} (only exact)"
    base = _robot_plant(spec)
    if base not in batch.PLANTS:
        return f"plant kind {base!r} (only {', '.join(batch.PLANTS)}, or one of them inside the actuators)"
    if spec.disturbance.kind not in batch.DISTURBANCES:
        return f"disturbance kind {spec.disturbance.kind!r} (only {', '.join(batch.DISTURBANCES)})"
    for section in _KNOWN:
        why = _unknown_option(section, getattr(spec, section))
        if why is not None:
            return why
    return None


def batchable(spec: RunSpec) -> bool:
    """True if ``spec`` can run on the batched engine (:func:`unbatchable` says why not)."""
    return unbatchable(spec) is None


def _held(reference: Reference, hold: int) -> Reference:
    """``reference`` followed by ``hold`` samples of its last point, heading and feed-forward (what
    :func:`~boundtrack.sim.loop.simulate` logs and the disturbance sees past the end of a held reference)."""
    n = len(reference)
    k = np.minimum(np.arange(n + hold), n - 1)
    t = reference.t[0] + reference.sample_time * np.arange(n + hold)
    return Reference(reference.sample_time, t, reference.xy[k], reference.theta[k], reference.v[k],
                     reference.w[k])


def fleet(specs: Sequence[RunSpec], references: Sequence[Reference]) -> tuple[batch.Fleet, list[Reference]]:
    """The batchable ``specs`` (each with its built reference) as a :class:`~boundtrack.sim.batch.Fleet` and
    its distinct references. ValueError naming the first spec that is not batchable."""
    distinct: list[Reference] = []
    index: dict[int, int] = {}
    cols: dict[str, list[Any]] = {k: [] for k in (
        "reference", "control_reference", "start", "plant", "actuated", "disturbance", "disturbance_params", "actuator",
        "threshold", "steady_after", *SETTING_NAMES)}
    previewed: dict[tuple[int, float, float], int] = {}
    held: dict[tuple[int, int], int] = {}
    for spec, ref in zip(specs, references, strict=True):
        why = unbatchable(spec)
        if why is not None:
            raise ValueError(f"{spec.name}: not batchable: {why}")
        if id(ref) not in index:
            index[id(ref)] = len(distinct)
            distinct.append(ref)
        c, d, p = spec.controller, spec.disturbance, spec.plant
        assert isinstance(c, ConstrainedSpec)  # unbatchable() said so
        hold = spec.run.steps(ref) - len(ref)
        if hold == 0:
            cols["reference"].append(index[id(ref)])
        else:  # the robot's reference with its last point held: what simulate logs past the end
            key_h = (id(ref), hold)
            if key_h not in held:
                held[key_h] = len(distinct)
                distinct.append(_held(ref, hold))
            cols["reference"].append(held[key_h])
        if c.preview is None:
            cols["control_reference"].append(index[id(ref)])
        else:  # the reference the controller's preview tracks, built once per reference, w_max and margin
            key = (id(ref), spec.limits.w_max, c.preview)
            if key not in previewed:
                previewed[key] = len(distinct)
                distinct.append(PreviewCache(spec.limits.w_max, margin=c.preview).previewed(ref))
            cols["control_reference"].append(previewed[key])
        cols["start"].append(spec.resolved_start(ref))
        # The solver's settings by their names: the controller's options, the limits and T0.
        for name in SETTING_NAMES:
            if name in cols:
                owner = c if name in type(c).model_fields else spec.limits if name in type(spec.limits).model_fields \
                    else spec
                cols[name].append(getattr(owner, name))
        cols["plant"].append(_robot_plant(spec))
        cols["actuated"].append(p.kind == "actuator")
        cols["disturbance"].append(d.kind)
        cols["disturbance_params"].append({"eq26": (getattr(d, "factor", 0.0), 0.0),
                                           "slip": (getattr(d, "slip_v", 0.0), getattr(d, "slip_w", 0.0))}
                                          .get(d.kind, (0.0, 0.0)))
        act = p.actuator()
        cols["actuator"].append((math.inf, math.inf) if act is None else (act.v_max, act.w_max))
        cols["threshold"].append(spec.metrics.convergence_threshold)
        cols["steady_after"].append(math.nan if spec.metrics.steady_after is None else spec.metrics.steady_after)
    if not specs:
        return batch.Fleet.build([], np.zeros((0, 3))), distinct
    return batch.Fleet.build(**cols), distinct


def execute_batch(specs: Sequence[RunSpec], references: Sequence[Reference], *,
                  threads: int | None = None) -> list[dict[str, Any]]:
    """The metrics of :func:`~boundtrack.experiments.run.execute`'s summary for each spec (batchable ones only,
    each with its built reference), from one batched call; ``threads``: numba threads (None: all cores)."""
    if not specs:
        return []
    robots, refs = fleet(specs, references)
    res = batch.simulate_batch(robots, refs, threads=threads, logs=True)  # the path-following figures need them
    return [res.summary(i) for i in range(len(specs))]

"""boundtrack: trajectory tracking of wheeled mobile robots with hard velocity limits.

Implements Serrano, Scaglia, Auat Cheein, Mut, Ortiz, "Trajectory-tracking controller design with
constraints in the control signals: a case study in mobile robots" (Robotica): the linear-algebra tracking
law of Eq. 11 whose gains are re-chosen at every sample by the NLP of Section 3.2, solved exactly.

Public API::

    prob = boundtrack.GainProblem(pose=(x, y, th), ref=(pd0, pd1, pd2), sample_time=0.1, v_max=0.5, w_max=0.45)
    v, w = prob.commands(kv, kw)
    sol = boundtrack.solve_gains(prob)            # method="exact" | "slsqp" | "trust-constr"
    ctrl = boundtrack.ConstrainedController(boundtrack.Limits(0.5, 0.45), 0.1)
    ctrl = boundtrack.ConstrainedController.tuned(boundtrack.Limits(0.5, 0.45), 0.1)  # preset "tuned"
    cmd = ctrl.step((x, y, th), reference, n)      # cmd.v, cmd.w always inside the bounds; past the
                                                   # reference's end: at rest at its last point ("arrived")
    ref = boundtrack.from_path(xy, 0.1, boundtrack.PathLimits(0.5, 0.45, a_max=0.5))  # points -> fastest reference
"""

from typing import TYPE_CHECKING, Any

from boundtrack._version import __version__

# The public names are imported on first use (PEP 562), so ``import boundtrack`` (and the ``boundtrack``
# command, which must install its signal handlers before numpy, scipy and numba load) costs no heavy import.
_EXPORTS: dict[str, str] = {
    "PRESETS": "boundtrack.control",
    "ArrivalSettings": "boundtrack.control",
    "Command": "boundtrack.control",
    "ConstrainedController": "boundtrack.control",
    "Controller": "boundtrack.control",
    "FixedGainController": "boundtrack.control",
    "Status": "boundtrack.control",
    "GainProblem": "boundtrack.core.law",
    "GainBounds": "boundtrack.core.params",
    "Limits": "boundtrack.core.params",
    "PathLimits": "boundtrack.core.params",
    "from_path": "boundtrack.core.path",
    "LimitViolation": "boundtrack.core.reference",
    "Reference": "boundtrack.core.reference",
    "figure_eight": "boundtrack.core.reference",
    "from_samples": "boundtrack.core.reference",
    "from_segments": "boundtrack.core.reference",
    "from_velocities": "boundtrack.core.reference",
    "square": "boundtrack.core.reference",
    "ActuatorLimits": "boundtrack.sim",
    "RunResult": "boundtrack.sim",
    "make_plant": "boundtrack.sim",
    "simulate": "boundtrack.sim",
    "GaussianNoise": "boundtrack.sim.disturbance",
    "ProportionalToReference": "boundtrack.sim.disturbance",
    "WheelSlip": "boundtrack.sim.disturbance",
    "summarize": "boundtrack.sim.metrics",
    "GainSolution": "boundtrack.solvers",
    "solve_gains": "boundtrack.solvers",
}

if TYPE_CHECKING:
    from boundtrack.control import (
        PRESETS,
        ArrivalSettings,
        Command,
        ConstrainedController,
        Controller,
        FixedGainController,
        Status,
    )
    from boundtrack.core.law import GainProblem
    from boundtrack.core.params import GainBounds, Limits, PathLimits
    from boundtrack.core.path import from_path
    from boundtrack.core.reference import (
        LimitViolation,
        Reference,
        figure_eight,
        from_samples,
        from_segments,
        from_velocities,
        square,
    )
    from boundtrack.sim import ActuatorLimits, RunResult, make_plant, simulate
    from boundtrack.sim.disturbance import GaussianNoise, ProportionalToReference, WheelSlip
    from boundtrack.sim.metrics import summarize
    from boundtrack.solvers import GainSolution, solve_gains


def __getattr__(name: str) -> Any:
    """A public name, or a subpackage, imported on first use."""
    import importlib

    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})


__all__ = [
    "__version__", "GainProblem", "GainSolution", "solve_gains", "Limits", "GainBounds",
    "Command", "Controller", "ConstrainedController", "FixedGainController", "Status", "PRESETS",
    "ArrivalSettings",
    "Reference", "from_segments", "from_velocities", "from_samples", "square", "figure_eight",
    "from_path", "PathLimits", "LimitViolation",
    "simulate", "RunResult", "make_plant", "ActuatorLimits", "ProportionalToReference", "GaussianNoise",
    "WheelSlip", "summarize",
]

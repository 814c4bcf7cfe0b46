"""The controller protocol every tracker in boundtrack implements, and the command it returns."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

if TYPE_CHECKING:
    from boundtrack.core.reference import Reference

Pose = tuple[float, float, float]


class Status:
    """Per-sample status of the gain selection (SPEC §3); baselines use ``clipped``/``scaled``/``free``."""

    INTERIOR = "interior"  # both gains at their lower bounds
    V_BOUND = "v_bound"  # the V bound is active
    W_BOUND = "w_bound"  # the W bound is active: the 1-D search was needed
    INFEASIBLE_W = "infeasible_w"  # no gains satisfy |W| <= w_max: fallback, W saturated
    INFEASIBLE_V = "infeasible_v"  # the reference itself is faster than v_max
    FIXED = "fixed"  # the original fixed-gain controller
    CLIPPED = "clipped"  # a baseline's command was clipped to the bounds
    SCALED = "scaled"  # a baseline's command was scaled to the bounds
    FREE = "free"  # a baseline's command was inside the bounds as computed

    ALL = (INTERIOR, V_BOUND, W_BOUND, INFEASIBLE_W, INFEASIBLE_V, FIXED, CLIPPED, SCALED, FREE)


@dataclass(frozen=True, slots=True)
class Command:
    """What a controller decides at one sample.

    ``v, w`` (m/s, rad/s) are what is sent to the robot; ``v_cmd, w_cmd`` the law's output before any
    saturation; ``kv, kw`` the gains used (NaN for controllers without them); ``status`` one of
    :class:`Status`.
    """

    v: float
    w: float
    v_cmd: float
    w_cmd: float
    kv: float
    kw: float
    status: str


@runtime_checkable
class Controller(Protocol):
    """A tracker called once per sample.

    ``step(pose, reference, n)`` gets the robot pose ``(x m, y m, theta rad)`` at sample n and the reference
    (whose sample time must equal the controller's); it returns the :class:`Command` for that sample.
    ``reset()`` forgets internal state (previous heading, warm starts) before a new run.
    """

    name: str
    sample_time: float

    def reset(self) -> None:
        """Forget the internal state (previous heading, warm starts) before a new run."""
        ...

    def step(self, pose: Pose, reference: Reference, n: int = 0) -> Command:
        """The command for sample ``n`` of ``reference`` with the robot at ``pose`` (x m, y m, theta rad)."""
        ...


def check_pose(pose: Pose) -> tuple[float, float, float]:
    """``pose`` as three finite floats, or ``ValueError``."""
    try:
        x, y, th = (float(p) for p in pose)
    except (TypeError, ValueError):
        raise ValueError(f"pose: expected (x, y, theta), got {pose!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
        raise ValueError(f"pose: must be finite, got {pose!r}")
    return x, y, th


def check_reference(reference: Reference, sample_time: float) -> None:
    """Refuse a reference sampled at another T0 than the controller's (the laws are discrete-time)."""
    if abs(reference.sample_time - sample_time) > 1e-12 * sample_time:
        raise ValueError(
            f"reference.sample_time: {reference.sample_time} s differs from the controller's {sample_time} s"
        )

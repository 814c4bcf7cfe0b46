"""Validated parameter objects shared by every layer.

Each raises :class:`ValueError` naming the field when a value is not finite or out of range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The paper's lower gain bounds (Eqs. 23-24): ``0.92 < kv < 1``, ``0.94 < kw < 1``.
PAPER_KV_MIN, PAPER_KW_MIN = 0.92, 0.94
#: Fixed gains of the original controller (refs [1], [6]) that reproduce Table I best (the paper gives none).
PAPER_FIXED_GAIN = 0.94
#: A command or a demand is feasible when it exceeds its bound by at most this relative amount: the float
#: rounding of the limits, nothing more. The one tolerance every feasibility check uses (the solver's inputs,
#: the violation counts, a reference's check against the limits).
FEASIBILITY_RTOL = 1e-9

#: Defaults of the constrained controller's arrival options (m, m, rad; control/arrival.py).
GOAL_TOLERANCE = 0.05
RESTART_TOLERANCE = 0.15
HEADING_TOLERANCE = 0.05


def check_finite(name: str, value: float) -> float:
    """Return ``value`` as float, or raise ``ValueError`` naming ``name`` if it is NaN/inf/not a number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {v}")
    return v


def check_positive(name: str, value: float) -> float:
    """Return ``value`` as float, or raise ``ValueError`` unless it is finite and > 0."""
    v = check_finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name}: must be > 0, got {v}")
    return v


def _optional_positive(name: str, value: float | None) -> float | None:
    return None if value is None else check_positive(name, value)


@dataclass(frozen=True, slots=True)
class Limits:
    """What a command may do: the hard bounds ``|V| <= v_max`` (m/s), ``|W| <= w_max`` (rad/s) (Eqs. 23-25),
    and the optional robot limits of a differential drive (docs/limits.md).

    ``|dV/dt| <= a_max`` (m/s^2), ``|dW/dt| <= alpha_max`` (rad/s^2) and the wheel speeds
    ``|V +- W b/2| <= wheel_speed_max`` (m/s) with ``b = track_width`` (m); ``None`` disables an optional
    limit; ``wheel_speed_max`` and ``track_width`` go together. Every controller takes one as its first
    argument and holds what it says (the constrained tracker inside its per-sample NLP); a path is timed
    against it (:func:`boundtrack.core.path.from_path`) and a reference checked against it
    (:meth:`Reference.first_violation`). The run specification's ``[limits]`` builds one.
    """

    v_max: float
    w_max: float
    a_max: float | None = None
    alpha_max: float | None = None
    wheel_speed_max: float | None = None
    track_width: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "v_max", check_positive("v_max", self.v_max))
        object.__setattr__(self, "w_max", check_positive("w_max", self.w_max))
        for name in ROBOT_LIMITS:
            object.__setattr__(self, name, _optional_positive(name, getattr(self, name)))
        if (self.wheel_speed_max is None) != (self.track_width is None):
            given, missing = (("wheel_speed_max", "track_width") if self.track_width is None
                              else ("track_width", "wheel_speed_max"))
            raise ValueError(f"{missing}: required with {given} (wheel speeds are V +- W track_width/2)")

    @property
    def has_robot_limits(self) -> bool:
        """Whether an acceleration or wheel-speed limit is set (beyond the |V|, |W| bounds)."""
        return self.a_max is not None or self.alpha_max is not None or self.wheel_speed_max is not None

    def bounds(self) -> Limits:
        """The |V|, |W| bounds alone (the robot limits off)."""
        return self if not self.has_robot_limits else Limits(self.v_max, self.w_max)

    @classmethod
    def from_limits(cls, limits: Limits, **optional: float | None) -> Limits:
        """The bounds of ``limits`` (v_max, w_max) with the optional robot limits given by keyword."""
        return cls(limits.v_max, limits.w_max, **optional)


#: The optional robot limits of :class:`Limits`, by field name.
ROBOT_LIMITS: tuple[str, ...] = ("a_max", "alpha_max", "wheel_speed_max", "track_width")

#: The former name of :class:`Limits` with robot limits (one class holds both now).
PathLimits = Limits


@dataclass(frozen=True, slots=True)
class GainBounds:
    """Closed intervals for the gains, Eqs. 23-24: ``kv in [kv_min, kv_max]``, ``kw in [kw_min, kw_max]``.

    The paper writes open intervals ``0.92 < kv < 1`` and ``0.94 < kw < 1``; they are closed here, so a
    gain may sit on its bound.
    """

    kv_min: float = PAPER_KV_MIN
    kw_min: float = PAPER_KW_MIN
    kv_max: float = 1.0
    kw_max: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kv_min", "kw_min", "kv_max", "kw_max"):
            v = check_finite(name, getattr(self, name))
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name}: must lie in [0, 1], got {v}")
            object.__setattr__(self, name, v)
        if self.kv_min > self.kv_max:
            raise ValueError(f"kv_min: {self.kv_min} is above kv_max {self.kv_max} (inverted gain bounds)")
        if self.kw_min > self.kw_max:
            raise ValueError(f"kw_min: {self.kw_min} is above kw_max {self.kw_max} (inverted gain bounds)")


#: The paper's gain intervals (Eqs. 23-24): the one place their values are written.
DEFAULT_GAINS = GainBounds()

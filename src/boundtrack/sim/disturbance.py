"""Disturbances on the applied velocities: Eq. 26 of Section 4.2, noise, bias, wheel slip."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from boundtrack.core.params import check_finite
from boundtrack.core.reference import Reference


class Disturbance(Protocol):
    """``apply(n, v, w, reference)`` returns the velocities the plant actually applies at sample n."""

    @property
    def name(self) -> str:
        """The disturbance's kind."""
        ...

    def apply(self, n: int, v: float, w: float, reference: Reference) -> tuple[float, float]:
        """The velocities (m/s, rad/s) applied at sample ``n`` when the controller sends ``v``, ``w``."""
        ...


def eq26_step(v: float, w: float, factor: float, vd: float, wd: float) -> tuple[float, float]:
    """Eq. 26 on one sample: ``(v - factor vd, w - factor wd)`` (m/s, rad/s; ``vd, wd`` the reference's)."""
    return v - factor * vd, w - factor * wd


def slip_step(v: float, w: float, slip_v: float, slip_w: float) -> tuple[float, float]:
    """Wheel slip on one sample: ``((1 - slip_v) v, (1 - slip_w) w)``."""
    return (1.0 - slip_v) * v, (1.0 - slip_w) * w


@dataclass(frozen=True, slots=True)
class ProportionalToReference:
    """Eq. 26: the plant applies ``V - k Vd``, ``W - k Wd`` with Vd, Wd of Eqs. 13-14 at that sample (k = 0.1)."""

    factor: float = 0.1
    name: str = "eq26"

    def __post_init__(self) -> None:
        check_finite("disturbance factor", self.factor)

    def apply(self, n: int, v: float, w: float, reference: Reference) -> tuple[float, float]:
        """``v - factor Vd(n)``, ``w - factor Wd(n)`` (Eq. 26; the last sample's Vd, Wd past the end)."""
        k = min(n, len(reference) - 1)
        return eq26_step(v, w, self.factor, float(reference.v[k]), float(reference.w[k]))


@dataclass(slots=True)
class GaussianNoise:
    """Additive white noise ``N(bias, sigma^2)`` on V (m/s) and W (rad/s), from an explicit generator."""

    sigma_v: float
    sigma_w: float
    rng: np.random.Generator
    bias_v: float = 0.0
    bias_w: float = 0.0
    name: str = field(default="gaussian")

    def apply(self, n: int, v: float, w: float, reference: Reference) -> tuple[float, float]:
        """``v + bias_v + sigma_v N(0, 1)``, ``w + bias_w + sigma_w N(0, 1)``; draws two normals from ``rng``."""
        dv, dw = self.rng.normal(0.0, 1.0, 2)
        return v + self.bias_v + self.sigma_v * float(dv), w + self.bias_w + self.sigma_w * float(dw)


@dataclass(frozen=True, slots=True)
class WheelSlip:
    """Multiplicative slip: the plant applies ``(1 - slip_v) V`` and ``(1 - slip_w) W``."""

    slip_v: float = 0.05
    slip_w: float = 0.05
    name: str = "slip"

    def apply(self, n: int, v: float, w: float, reference: Reference) -> tuple[float, float]:
        """``(1 - slip_v) v``, ``(1 - slip_w) w``."""
        return slip_step(v, w, self.slip_v, self.slip_w)

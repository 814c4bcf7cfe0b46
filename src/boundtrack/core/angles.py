"""Angle conventions: every angle *difference* is wrapped to [-pi, pi); W itself never is."""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap(a: float) -> float:
    """Wrap an angle difference to [-pi, pi), rad: ``((a + pi) mod 2pi) - pi``."""
    return (a + math.pi) % TWO_PI - math.pi


def wrap_array(a: np.ndarray) -> np.ndarray:
    """Vectorised :func:`wrap`, same shape as ``a``."""
    return np.mod(np.asarray(a, dtype=float) + np.pi, TWO_PI) - np.pi

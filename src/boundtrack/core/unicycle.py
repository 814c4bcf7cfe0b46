"""The unicycle of Eq. 1 over one sample on plain floats: Euler (Eq. 2) and exact (a circular arc under a
zero-order hold). The simulated plants (:mod:`boundtrack.sim.plants`) step with them, and the controller's floor
planning (:func:`boundtrack.control.sample.plan_floor`) predicts with :func:`arc_step`; numba compiles them
unchanged for the batched engine."""

from __future__ import annotations

import math

#: Below this |W T0| (rad) the arc is integrated as a straight line (the arc formula's 0/0 limit).
ARC_EPS = 1e-9


def euler_step(x: float, y: float, th: float, t0: float, v: float, w: float) -> tuple[float, float, float]:
    """Eq. 2 over one sample of ``t0`` s: ``x + t0 v cos(theta)``, ``y + t0 v sin(theta)``, ``theta + t0 w``."""
    return (x + t0 * v * math.cos(th), y + t0 * v * math.sin(th), th + t0 * w)


def arc_step(x: float, y: float, th: float, t0: float, v: float, w: float) -> tuple[float, float, float]:
    """The arc driven at constant ``v`` (m/s), ``w`` (rad/s) for ``t0`` s (chord along the mid-heading)."""
    dth = w * t0
    if abs(dth) < ARC_EPS:
        # Straight-line limit; the second-order term keeps the two branches continuous.
        c = v * t0
        return (x + c * math.cos(th + 0.5 * dth), y + c * math.sin(th + 0.5 * dth), th + dth)
    # Chord of the arc, 2 (v/w) sin(dth/2), along the mid-heading: the same as
    # rho (sin th1 - sin th), -rho (cos th1 - cos th) but without their cancellation for small dth.
    half = 0.5 * dth
    c = v * t0 * math.sin(half) / half
    return (x + c * math.cos(th + half), y + c * math.sin(th + half), th + dth)

"""The per-sample statuses every controller reports, in one table.

The exact gain solver returns its status as a small integer code: the index into :attr:`Status.SOLVER`.
"""

from __future__ import annotations


class Status:
    """Per-sample status of the gain selection; baselines use ``clipped``/``scaled``/``free``."""

    INTERIOR = "interior"  # both gains at their lower bounds
    V_BOUND = "v_bound"  # the V bound is active
    W_BOUND = "w_bound"  # the W bound is active: the 1-D search was needed
    INFEASIBLE_W = "infeasible_w"  # no gains satisfy |W| <= w_max: fallback, W saturated
    INFEASIBLE_V = "infeasible_v"  # the reference itself is faster than v_max
    STOP = "stop"  # forward-only projected law, reference behind the robot: V = 0 sent, the robot turns
    ACCEL_V = "accel_v"  # the linear acceleration limit is active (robot limits, docs/robot-limits-nlp.md)
    ACCEL_W = "accel_w"  # the angular acceleration limit is active
    WHEEL = "wheel"  # a wheel-speed limit is active
    TURN = "turn"  # the reference turns in place at the robot's point: V = 0, W to its heading, no NLP
    APPROACH = "approach"  # past the reference's end: driving to its last point (control/arrival.py)
    ARRIVED = "arrived"  # past the reference's end, at rest at its last point: V = W = 0 sent
    FIXED = "fixed"  # the original fixed-gain controller
    CLIPPED = "clipped"  # a baseline's command was clipped to the bounds
    SCALED = "scaled"  # a baseline's command was scaled to the bounds
    FREE = "free"  # a baseline's command was inside the bounds as computed

    #: The exact solver's statuses, by its status codes.
    SOLVER = (INTERIOR, V_BOUND, W_BOUND, INFEASIBLE_W, INFEASIBLE_V, STOP, ACCEL_V, ACCEL_W, WHEEL)
    #: Every status, in report order.
    ALL = (*SOLVER, TURN, APPROACH, ARRIVED, FIXED, CLIPPED, SCALED, FREE)


__all__ = ["Status"]

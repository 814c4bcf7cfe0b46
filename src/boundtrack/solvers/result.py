"""The result type every gain-solving method returns (the NLP of Section 3.2)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class GainSolution:
    """Gains chosen at one sample and the commands they give.

    ``kv, kw``: the gains. ``v, w`` (m/s, rad/s): what is sent, always inside the bounds. ``v_cmd, w_cmd``: the
    law's output for ``kv, kw`` before saturation (Eq. 11). ``status``: ``interior | v_bound | w_bound |
    infeasible_w | infeasible_v | stop``. ``th_ez``: the heading of Eq. 10 at ``kv`` (rad). ``method``: the solver.
    """

    kv: float
    kw: float
    v: float
    w: float
    v_cmd: float
    w_cmd: float
    status: str
    th_ez: float
    method: str

    @property
    def objective(self) -> float:
        """Eq. 25: ``kv^2 + kw^2``."""
        return self.kv * self.kv + self.kw * self.kw

"""Build any tracker of the comparison by name, with keyword parameters checked against its own list."""

from __future__ import annotations

from typing import Any

from boundtrack.baselines.kanayama import KanayamaController, KanayamaGains
from boundtrack.baselines.mpc import MPCController, MPCParams
from boundtrack.baselines.pure_pursuit import PurePursuitController, PurePursuitParams
from boundtrack.control.base import Controller
from boundtrack.control.tracker import ConstrainedController, FixedGainController
from boundtrack.core.params import GainBounds, Limits

#: Names accepted by :func:`make_controller`, in the order the comparison reports them.
CONTROLLERS: tuple[str, ...] = (
    "boundtrack", "fixed-clipped", "kanayama-clip", "kanayama-scale", "mpc", "pure-pursuit", "fixed",
)

#: Keyword parameters each controller accepts (units in the classes' docstrings).
PARAMETERS: dict[str, tuple[str, ...]] = {
    "boundtrack": ("kv_min", "kw_min", "heading_lookahead", "method", "keep_curvature"),
    "fixed-clipped": ("kv", "kw", "heading_lookahead"),
    "fixed": ("kv", "kw", "heading_lookahead"),
    "kanayama-clip": ("kx", "ky", "kth"),
    "kanayama-scale": ("kx", "ky", "kth"),
    "mpc": ("horizon", "q_x", "q_y", "q_th", "r_v", "r_w", "terminal", "eps", "max_iter"),
    "pure-pursuit": ("lookahead_time", "speed_gain", "limit_mode"),
}

DESCRIPTIONS: dict[str, str] = {
    "boundtrack": "Eq. 11 with gains chosen each sample by the NLP of Sec. 3.2 (this paper)",
    "fixed-clipped": "the paper's original fixed-gain law (refs [1], [6]), commands clipped per axis",
    "kanayama-clip": "Kanayama et al. 1990, commands clipped per axis",
    "kanayama-scale": "Kanayama et al. 1990, v and w scaled by one factor (curvature kept)",
    "mpc": "linear tracking-error MPC after Klancar & Skrjanc 2007, limits as hard QP constraints (OSQP)",
    "pure-pursuit": "pure pursuit (Coulter 1992) on the timed reference, v and w scaled to the limits",
    "fixed": "the paper's original fixed-gain law, unclipped (sends what the law says, Sec. 4.4)",
}


def make_controller(name: str, limits: Limits, sample_time: float, **params: Any) -> Controller:
    """The controller called ``name`` (one of :data:`CONTROLLERS`) for ``limits`` and T0 = ``sample_time`` s.

    ``params`` are that controller's keyword parameters (:data:`PARAMETERS`); an unknown one raises
    ``ValueError`` naming it. ``fixed`` ignores ``limits`` by design (it is the unconstrained original).
    """
    if name not in PARAMETERS:
        raise ValueError(f"controller: expected one of {', '.join(CONTROLLERS)}, got {name!r}")
    unknown = sorted(set(params) - set(PARAMETERS[name]))
    if unknown:
        raise ValueError(f"{name}: unknown parameter(s) {', '.join(unknown)}; accepted: "
                         f"{', '.join(PARAMETERS[name])}")
    if name == "boundtrack":
        g = {k: params.pop(k) for k in ("kv_min", "kw_min") if k in params}
        return ConstrainedController(limits, sample_time, gains=GainBounds(**g), name=name, **params)
    if name in ("fixed-clipped", "fixed"):
        return FixedGainController(sample_time, limits=limits if name == "fixed-clipped" else None, name=name,
                                   **params)
    if name.startswith("kanayama-"):
        return KanayamaController(limits, sample_time, gains=KanayamaGains(**params),
                                  limit_mode=name.removeprefix("kanayama-"), name=name)
    if name == "mpc":
        return MPCController(limits, sample_time, params=MPCParams(**params), name=name)
    mode = params.pop("limit_mode", "scale")
    return PurePursuitController(limits, sample_time, params=PurePursuitParams(**params), limit_mode=mode,
                                 name=name)

"""Baseline trackers people use instead of boundtrack's, behind the same :class:`~boundtrack.control.Controller`.

* :class:`KanayamaController` - Kanayama et al. 1990, limits clipped per axis or scaled (curvature kept).
* :class:`MPCController` - linear tracking-error MPC after Klančar & Škrjanc 2007, limits as hard QP
  constraints (OSQP, optional extra ``boundtrack[mpc]``).
* :class:`PurePursuitController` - pure pursuit (Coulter 1992) on the timed reference, limits applied.
* :class:`NMPCController` - nonlinear MPC on the exact unicycle, the IAE's integrand as cost, every limit a hard
  constraint (CasADi / IPOPT, optional extra ``boundtrack[optimal]``).
* :class:`MPPIController` - MPPI as in Nav2's ``nav2_mppi_controller`` (sampled sequences, critics, softmax,
  Savitzky-Golay smoothing, clip after the optimisation), numpy with numba kernels.
* :class:`RPPController` - Regulated Pure Pursuit as in Nav2 (and its dynamic-window variant).
* :class:`GracefulController` - Nav2's Graceful controller (Park & Kuipers 2011).
* :class:`VelocitySmoother` - the clip, rate-limit, wheel-scaling stage people put after a controller (Nav2's
  velocity smoother), for any of them (docs/limits.md).

Configured by name and options through the run specification (:mod:`boundtrack.spec`: controller kinds
``kanayama``, ``mpc``, ``pure-pursuit``, ``nmpc``, ``mppi``, ``rpp``, ``graceful``).
"""

from boundtrack.baselines.graceful import GracefulController, GracefulParams
from boundtrack.baselines.kanayama import KanayamaController, KanayamaGains
from boundtrack.baselines.mpc import MPCController, MPCParams
from boundtrack.baselines.mppi import MPPIController, MPPIParams
from boundtrack.baselines.nmpc import NMPCController, NMPCParams
from boundtrack.baselines.pure_pursuit import PurePursuitController, PurePursuitParams
from boundtrack.baselines.rpp import RPPController, RPPParams
from boundtrack.baselines.smoother import VelocitySmoother, smooth

__all__ = [
    "GracefulController", "GracefulParams", "KanayamaController", "KanayamaGains", "MPCController", "MPCParams",
    "MPPIController", "MPPIParams", "NMPCController", "NMPCParams", "PurePursuitController", "PurePursuitParams",
    "RPPController", "RPPParams", "VelocitySmoother", "smooth",
]

"""Solvers of the per-sample gain problem (SPEC §3): ``exact`` (structure-exploiting, numba-compiled) and the
scipy references. ``solve_gains(problem, method)`` returns a :class:`GainSolution`."""

from boundtrack.solvers.api import METHODS, solve_gains
from boundtrack.solvers.result import GainSolution

__all__ = ["METHODS", "GainSolution", "solve_gains"]

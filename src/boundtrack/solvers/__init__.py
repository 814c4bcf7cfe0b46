"""Solvers of the per-sample gain problem (SPEC §3): ``exact`` (structure-exploiting) and scipy references."""

from boundtrack.solvers.api import METHODS, GainSolution, solve_gains

__all__ = ["METHODS", "GainSolution", "solve_gains"]

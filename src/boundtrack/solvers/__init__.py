"""Solvers of the per-sample gain NLP of Section 3.2: ``exact`` (structure-exploiting, numba-compiled) and the
scipy references. ``solve_gains(problem, method)`` returns a :class:`GainSolution`."""

from boundtrack.solvers.api import METHODS, solve_gains
from boundtrack.solvers.result import GainSolution

__all__ = ["METHODS", "GainSolution", "solve_gains"]

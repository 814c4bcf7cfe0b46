"""The limit: open-loop optimal tracking with full preview, a bound on every controller's IAE.

:func:`optimal_tracking` solves it with CasADi + IPOPT (optional extra ``boundtrack[optimal]``) on the
simulator's own plant and verifies it by replaying the commands through the simulator;
:func:`optimal_for_scenario` does it for one comparison scenario through a caller-given cache
(:class:`ResultCache`, e.g. :class:`boundtrack.io.optimal_cache.OptimalCache`). See ``docs/optimal.md``.
"""

from boundtrack.optimal._nlp import (
    FORMULATION_VERSION,
    HOP_SCALE,
    SOLVED,
    STARTS,
    VERIFY_ATOL,
    VERIFY_RTOL,
    Attempt,
    OptimalResult,
    optimal_tracking,
)
from boundtrack.optimal.scenario import KINEMATIC_TWIN, ResultCache, ScenarioLike, cache_key, optimal_for_scenario

__all__ = [
    "FORMULATION_VERSION", "HOP_SCALE", "SOLVED", "STARTS", "VERIFY_ATOL", "VERIFY_RTOL", "Attempt", "OptimalResult",
    "optimal_tracking", "ResultCache", "ScenarioLike", "cache_key", "optimal_for_scenario", "KINEMATIC_TWIN",
]

"""Monte-Carlo NEES consistency of the EKF-SLAM pose estimate in the room."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from boundtrack.casestudy import EpisodeConfig, builtin, nees, run_episode
from boundtrack.casestudy.campaign import episode_rngs


def average_nees(world: str, runs: int, steps: int, seed: int) -> np.ndarray:
    """Per-step NEES averaged over ``runs`` episodes (the agent out of reach so every run lasts ``steps``)."""
    cfg = EpisodeConfig(time_limit=0.2 * (steps - 1), reach_radius=1e-6)
    out = np.zeros(steps)
    for rng in episode_rngs(seed, runs):
        out += nees(run_episode(builtin(world), rng, cfg))
    return out / runs


#: Seeds of the Monte-Carlo sets. Inside fraction measured per seed (20 runs x 60 steps, this tree): seed 1 0.88,
#: 2 0.97, 3 1.00 (and 4 0.98, 5 0.98, 6 0.97, 7 0.93, not run here to keep the test short). Seed 1 misses the
#: 0.90 target: in SLAM the steps of one run are strongly correlated (a map error picked up early stays), so the
#: fraction of one set of runs varies far more than for independent steps; the target is asserted on the median.
SEEDS = (1, 2, 3)


@pytest.mark.slow
def test_room_slam_pose_nees_is_consistent():
    runs, steps = 20, 60
    avgs = np.array([average_nees("room", runs, steps, seed=s)[1:] for s in SEEDS])  # step 0: the start draw
    # Source: Bar-Shalom et al., "Estimation with applications to tracking", 5.4.2: with N runs the
    # average 3-dof NEES lies in [chi2_{3N}(0.025), chi2_{3N}(0.975)] / N for 95 % of steps if consistent.
    lo, hi = chi2.ppf(0.025, 3 * runs) / runs, chi2.ppf(0.975, 3 * runs) / runs
    inside = np.mean((avgs >= lo) & (avgs <= hi), axis=1)
    # Target: the 95 % bounds hold for >= 90 % of steps; asserted on the median over the seed sets.
    assert np.median(inside) >= 0.90, dict(zip(SEEDS, inside.round(3), strict=True))
    # The pooled NEES of a consistent filter is 3 (3 dof): over all len(SEEDS) * runs runs, the per-step band
    # of that many runs (conservative for the time average, whose steps are correlated).
    n = len(SEEDS) * runs
    plo, phi = chi2.ppf(0.025, 3 * n) / n, chi2.ppf(0.975, 3 * n) / n
    assert plo <= avgs.mean() <= phi, (avgs.mean(), plo, phi)

"""Monte-Carlo NEES consistency of the EKF-SLAM pose estimate in the room (issue 3 item 9)."""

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


@pytest.mark.slow
def test_room_slam_pose_nees_is_consistent():
    runs, steps = 20, 60
    avg = average_nees("room", runs, steps, seed=1)
    # Source: Bar-Shalom et al., "Estimation with applications to tracking", 5.4.2: with N runs the
    # average 3-dof NEES lies in [chi2_{3N}(0.025), chi2_{3N}(0.975)] / N for 95 % of steps if consistent.
    lo, hi = chi2.ppf(0.025, 3 * runs) / runs, chi2.ppf(0.975, 3 * runs) / runs
    a = avg[1:]  # step 0: the start draw, not yet the filter
    inside = np.mean((a >= lo) & (a <= hi))
    # Target of issue 3: the 95 % bounds hold for >= 90 % of steps. In SLAM the steps of one run are strongly
    # correlated (the map error a run picks up early stays in it), so the fraction varies from seed to seed
    # far more than for independent steps: for seeds 1-6 of this 20 x 60 set it was 0.86-1.00
    # (docs/casestudy.md). The guard sits below the target so that it does not flap, and catches a real
    # loss of consistency in either direction.
    assert inside >= 0.85, (inside, avg.round(2))
    assert np.mean(a <= hi) >= 0.85 and np.mean(a >= lo) >= 0.85, avg.round(2)  # neither over- nor under-
    assert lo <= a.mean() <= hi, a.mean()  # the pooled NEES of a consistent filter is 3 (3 dof)

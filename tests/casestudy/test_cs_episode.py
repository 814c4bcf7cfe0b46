"""End-to-end episodes: each world, determinism under a seed, bounds at every sample, faults, no-SLAM."""

from __future__ import annotations

import numpy as np
import pytest

from boundtrack.casestudy import EpisodeConfig, FaultConfig, builtin, run_campaign, run_episode
from boundtrack.casestudy.campaign import episode_rngs
from boundtrack.casestudy.world import BUILTINS


@pytest.mark.parametrize("world", BUILTINS)
def test_short_episode_reaches_within_bounds_without_wall_contact(world):
    res = run_episode(builtin(world), np.random.default_rng(7), EpisodeConfig(time_limit=30.0))
    s = res.summary
    a = res.arrays
    assert s["reached"] and s["time_to_reach"] <= 30.0
    assert a["distance"][-1] <= 1.0 and np.all(a["distance"][:-1] > 1.0)
    assert np.all(np.abs(a["v"]) <= 1.0) and np.all(np.abs(a["w"]) <= 2.5)
    assert np.all(a["plan_speed"] <= 0.9 + 1e-12)
    assert s["contacts"] == 0 and s["min_clearance"] >= 0.35
    assert set(a["status"]) <= {"interior", "v_bound", "w_bound", "infeasible_w", "infeasible_v", "stopped"}
    assert s["position_rmse"] < 0.2
    if world != "free":
        assert s["map_lines"] >= 3  # walls were mapped


def test_same_seed_gives_identical_arrays_and_different_seeds_do_not():
    w = builtin("room")
    cfg = EpisodeConfig(time_limit=8.0)
    r1 = run_episode(w, np.random.default_rng(11), cfg)
    r2 = run_episode(w, np.random.default_rng(11), cfg)
    r3 = run_episode(w, np.random.default_rng(12), cfg)
    for k in ("pose", "pose_est", "agent", "agent_est", "v", "w", "kv", "kw", "ranges"):
        np.testing.assert_array_equal(r1.arrays[k], r2.arrays[k])
    assert list(r1.arrays["status"]) == list(r2.arrays["status"])
    assert not np.array_equal(r1.arrays["agent"][:5], r3.arrays["agent"][:5])


def test_agent_walk_does_not_depend_on_the_robot():
    # The agent draws from its own stream: with and without SLAM, same seed, the person walks the same path.
    w = builtin("corridor")
    a = run_episode(w, np.random.default_rng(3), EpisodeConfig(time_limit=4.0, reach_radius=0.01))
    b = run_episode(w, np.random.default_rng(3), EpisodeConfig(time_limit=4.0, reach_radius=0.01, use_slam=False))
    np.testing.assert_array_equal(a.arrays["agent"], b.arrays["agent"])
    assert b.summary["map_features"] == 0


def test_faults_hide_the_agent_and_still_reach():
    cfg = EpisodeConfig(faults=FaultConfig.standard(), time_limit=40.0)
    res = run_episode(builtin("room"), np.random.default_rng(5), cfg)
    a = res.arrays
    hidden = a["hidden"]
    assert hidden.any() and not np.any(a["detected"][hidden] & (a["source"][hidden] == "difference"))
    assert np.all(np.abs(a["v"]) <= 1.0) and np.all(np.abs(a["w"]) <= 2.5)
    assert res.summary["reached"]


def test_campaign_is_reproducible_and_aggregates():
    w = builtin("free")
    c1 = run_campaign(w, 3, seed=9, config=EpisodeConfig(time_limit=20.0))
    c2 = run_campaign(w, 3, seed=9, config=EpisodeConfig(time_limit=20.0))
    timing = {"step_ms_median", "step_ms_p99"}  # wall-clock, the only fields allowed to differ
    assert [{k: v for k, v in e.items() if k not in timing} for e in c1.episodes] == \
        [{k: v for k, v in e.items() if k not in timing} for e in c2.episodes]
    agg = c1.aggregate
    # The aggregate agrees with the episode rows it summarises (counted here independently of campaign.aggregate).
    reached = [e for e in c1.episodes if e["reached"]]
    assert agg["episodes"] == 3 and agg["success_rate"] == len(reached) / 3
    assert agg["time_to_reach_median"] == pytest.approx(float(np.median([e["time_to_reach"] for e in reached])))
    assert agg["max_abs_v"] <= 1.0 and agg["max_abs_w"] <= 2.5
    with pytest.raises(ValueError, match="episodes"):
        episode_rngs(0, 0)

"""N seeded episodes and their aggregate statistics (``reach-campaign``).

Episode ``i`` runs on ``numpy.random.default_rng(SeedSequence(seed).spawn(N)[i])``, so any episode can be
re-run alone from ``(seed, i)`` and the campaign is identical run to run, and whatever runs the episodes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from boundtrack.casestudy.episode import EpisodeConfig, EpisodeResult, run_episode
from boundtrack.casestudy.world import World


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """Per-episode summaries (with ``episode`` and ``seed`` fields), distance traces ``(t (N,), d (N,))`` per
    episode, and the aggregate dict of :func:`aggregate`."""

    episodes: list[dict[str, Any]]
    traces: list[tuple[np.ndarray, np.ndarray]]
    aggregate: dict[str, Any]


def episode_seeds(seed: int, n: int) -> list[np.random.SeedSequence]:
    """The ``n`` seed sequences of a campaign with ``seed``: child ``i`` of ``SeedSequence(seed)`` is
    episode ``i``'s (the same child whatever ``n``)."""
    if int(n) < 1:
        raise ValueError(f"episodes: must be >= 1, got {n}")
    return np.random.SeedSequence(int(seed)).spawn(int(n))


def episode_rngs(seed: int, n: int) -> list[np.random.Generator]:
    """The ``n`` independent generators of a campaign with ``seed``."""
    return [np.random.default_rng(s) for s in episode_seeds(seed, n)]


def episode_record(index: int, seed: int, res: EpisodeResult) -> tuple[dict[str, Any], tuple[np.ndarray, np.ndarray]]:
    """Episode ``index``'s row (``episode``, ``seed`` and its scalar summary) and its distance trace
    ``(t (N,) s, d (N,) m)``."""
    row = {"episode": int(index), "seed": int(seed),
           **{k: v for k, v in res.summary.items() if not isinstance(v, dict)}}
    return row, (res.arrays["t"], res.arrays["distance"])


def iter_episodes(world: World, n: int, seed: int, config: EpisodeConfig = EpisodeConfig()
                  ) -> Iterator[EpisodeResult]:
    """Lazily run the ``n`` episodes (so a caller can show progress)."""
    for rng in episode_rngs(seed, n):
        yield run_episode(world, rng, config)


def run_campaign(world: World, n: int, seed: int = 0, config: EpisodeConfig = EpisodeConfig(), *,
                 wrap_iter: Callable[[Iterable[EpisodeResult]], Iterable[EpisodeResult]] | None = None
                 ) -> CampaignResult:
    """Run ``n`` episodes one after another; ``wrap_iter`` may wrap the episode iterator (e.g. a progress
    bar). (``boundtrack.experiments.reach.run_campaign`` runs them on worker processes or a cluster.)"""
    it: Iterable[EpisodeResult] = iter_episodes(world, n, seed, config)
    if wrap_iter is not None:
        it = wrap_iter(it)
    eps, traces = [], []
    for i, res in enumerate(it):
        row, trace = episode_record(i, seed, res)
        eps.append(row)
        traces.append(trace)
    return CampaignResult(eps, traces, aggregate(eps))


def aggregate(eps: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate, time to reach (median, p90, over reached episodes), worst clearance, max |v|, |w|,
    detection precision/recall pooled over samples, mean position/heading RMSE."""
    n = len(eps)
    reached = [e for e in eps if e["reached"]]
    ttr = np.array([e["time_to_reach"] for e in reached], dtype=float)
    det = sum(e["detections"] for e in eps)
    inf = sum(e["in_field_samples"] for e in eps)
    return {
        "episodes": n,
        "reached": len(reached),
        "success_rate": len(reached) / n if n else math.nan,
        "time_to_reach_median": float(np.median(ttr)) if ttr.size else None,
        "time_to_reach_p90": float(np.percentile(ttr, 90)) if ttr.size else None,
        "worst_clearance": float(min(e["min_clearance"] for e in eps)),
        "contacts": int(sum(e["contacts"] for e in eps)),
        "max_abs_v": float(max(e["max_abs_v"] for e in eps)),
        "max_abs_w": float(max(e["max_abs_w"] for e in eps)),
        "precision": sum(e["true_detections"] for e in eps) / max(det, 1),
        "recall": sum(e["detected_in_field"] for e in eps) / max(inf, 1),
        "position_rmse_mean": float(np.mean([e["position_rmse"] for e in eps])),
        "heading_rmse_deg_mean": float(np.mean([e["heading_rmse_deg"] for e in eps])),
        "position_rmse_max": float(np.max([e["position_rmse"] for e in eps])),
        "step_ms_median": float(np.median([e["step_ms_median"] for e in eps])),
        "failed_episodes": [int(e["episode"]) for e in eps if not e["reached"]],
    }

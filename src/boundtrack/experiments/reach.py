"""Run the case study and write its outputs: one episode, or a seeded campaign.

``run_reach`` writes ``DIR/<name>/timeseries.csv``, ``summary.json``, ``episode.npz`` (scans, pose
covariance), ``map.json`` (the SLAM map), ``scene.png`` (Figs. 16a/17a),
``controls.png`` (Figs. 16b/17b), ``figure.png`` (both) and, with ``animate``, ``run.gif``; ``run_campaign``
runs its episodes as tasks of the executor (local workers or Dask, kept in ``DIR/tasks/``) and writes
``DIR/episodes.csv``, ``DIR/summary.json`` and ``DIR/distance.png`` (Fig. 18). An episode folder is
built in a staging folder and moved into place whole, so a failed run leaves no half-written folder; the
campaign's files are each written atomically (its folder may hold other things).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.casestudy import campaign as cs_campaign
from boundtrack.casestudy.episode import EpisodeConfig, EpisodeResult, FaultConfig, run_episode
from boundtrack.casestudy.slam import LINE
from boundtrack.casestudy.world import World
from boundtrack.experiments.executor import Executor, ProgressCallback, Task, TaskStore, Throughput, borrowed
from boundtrack.io.atomic import open_atomic, staged_dir, write_json
from boundtrack.io.tables import write_columns, write_rows
from boundtrack.report import campaign_sections, write_html_report
from boundtrack.spec import ConstrainedSpec

#: Columns of timeseries.csv, in order (see docs/casestudy.md).
TIMESERIES_COLUMNS = (
    "t", "x", "y", "theta", "x_est", "y_est", "theta_est", "agent_x", "agent_y", "agent_x_est", "agent_y_est",
    "detected", "det_x", "det_y", "in_field", "detection_source", "v", "w", "v_cmd", "w_cmd", "kv", "kw",
    "status", "distance", "clearance", "plan_kind", "plan_speed", "sd_x", "sd_y", "sd_theta",
    "t_scan_ms", "t_slam_ms", "t_detection_ms", "t_planning_ms", "t_control_ms",
)


def make_config(*, use_slam: bool = True, faults: bool = False, time_limit: float = 60.0,
                controller: ConstrainedSpec = ConstrainedSpec()) -> EpisodeConfig:
    """The episode configuration of the CLI: defaults, optionally without SLAM and with the fault set; the
    tracker from its run-specification model (the paper's constrained controller by default)."""
    return EpisodeConfig(use_slam=use_slam, time_limit=time_limit, controller=controller.build,
                         faults=FaultConfig.standard() if faults else FaultConfig())


def timeseries(res: EpisodeResult) -> dict[str, np.ndarray]:
    """The columns of timeseries.csv (one row per sample)."""
    a = res.arrays
    cov = a["pose_cov"]
    tm = 1e3 * a["timings"]
    cols = {
        "t": a["t"], "x": a["pose"][:, 0], "y": a["pose"][:, 1], "theta": a["pose"][:, 2],
        "x_est": a["pose_est"][:, 0], "y_est": a["pose_est"][:, 1], "theta_est": a["pose_est"][:, 2],
        "agent_x": a["agent"][:, 0], "agent_y": a["agent"][:, 1],
        "agent_x_est": a["agent_est"][:, 0], "agent_y_est": a["agent_est"][:, 1],
        "detected": a["detected"], "det_x": a["det_xy"][:, 0], "det_y": a["det_xy"][:, 1],
        "in_field": a["in_field"], "detection_source": a["source"],
        "v": a["v"], "w": a["w"], "v_cmd": a["v_cmd"], "w_cmd": a["w_cmd"], "kv": a["kv"], "kw": a["kw"],
        "status": a["status"], "distance": a["distance"], "clearance": a["clearance"],
        "plan_kind": a["plan_kind"], "plan_speed": a["plan_speed"],
        "sd_x": np.sqrt(cov[:, 0, 0]), "sd_y": np.sqrt(cov[:, 1, 1]), "sd_theta": np.sqrt(cov[:, 2, 2]),
        "t_scan_ms": tm[:, 0], "t_slam_ms": tm[:, 1], "t_detection_ms": tm[:, 2], "t_planning_ms": tm[:, 3],
        "t_control_ms": tm[:, 4],
    }
    assert tuple(cols) == TIMESERIES_COLUMNS
    return cols


def slam_map(res: EpisodeResult) -> dict[str, object]:
    """The final EKF-SLAM map as JSON-ready data (``map.json``), world frame, m and rad.

    ``features``: one entry per feature j in the filter's order: ``{"id": j, "kind": "line", "rho", "alpha",
    "ends": [[x, y], [x, y]] or None}`` (the line ``x cos(alpha) + y sin(alpha) = rho`` and the extreme
    points seen on it) or ``{"id": j, "kind": "convex"|"concave", "x", "y"}`` (a corner).
    """
    feats: list[dict[str, object]] = []
    for j, kind in enumerate(res.map_kinds):
        a, b = (float(v) for v in res.map_mu[2 * j: 2 * j + 2])
        if kind == LINE:
            ends = res.line_extents[j]
            feats.append({"id": j, "kind": kind, "rho": a, "alpha": b,
                          "ends": ends.tolist() if np.all(np.isfinite(ends)) else None})
        else:
            feats.append({"id": j, "kind": kind, "x": a, "y": b})
    return {"features": feats}


def write_episode_data(folder: Path, res: EpisodeResult, seed: int) -> None:
    """Write the data files of an episode into ``folder``: ``timeseries.csv``, ``summary.json``,
    ``episode.npz`` (the raw scans and the pose covariance, float64, what ``boundtrack export`` puts on
    ``/scan`` and ``/estimate``) and ``map.json`` (:func:`slam_map`)."""
    write_columns(folder / "timeseries.csv", timeseries(res))
    summary = dict(res.summary, seed=int(seed), limits={"v_max": res.config.limits.v_max,
                                                          "w_max": res.config.limits.w_max},
                   sample_time=res.config.sample_time, reach_radius=res.config.reach_radius)
    write_json(folder / "summary.json", summary)
    las = res.config.laser
    # t (N,) s; ranges (N, B) m; valid (N, B); angles (B,) rad in the robot frame; range limits m;
    # pose_cov (N, 3, 3) of (x, y, theta).
    np.savez(folder / "episode.npz", t=res.arrays["t"], ranges=res.arrays["ranges"], valid=res.arrays["valid"],
             angles=las.angles, range_min=las.min_range, range_max=las.max_range, pose_cov=res.arrays["pose_cov"])
    write_json(folder / "map.json", slam_map(res))


def _write_episode(folder: Path, res: EpisodeResult, seed: int, animate: bool) -> None:
    from boundtrack.plot import casestudy as plot  # plotting only where files are written
    from boundtrack.plot import save

    write_episode_data(folder, res, seed)
    save(plot.figure_episode(res), folder / "figure.png", dpi=130)
    save(plot.figure_scene(res), folder / "scene.png", dpi=130)
    save(plot.figure_controls(res), folder / "controls.png", dpi=130)
    if animate:
        save(plot.animation_episode(res), folder / "run.gif", fps=5)


def run_reach(world: World, out: str | Path, *, seed: int = 0, name: str | None = None, use_slam: bool = True,
              animate: bool = False, faults: bool = False, time_limit: float = 60.0) -> tuple[Path, EpisodeResult]:
    """Run one episode (generator ``default_rng(seed)``) and write ``out/<name>/``. Returns the folder."""
    if name is not None and (not name or "/" in name or name in (".", "..")):
        raise ValueError(f"name: expected a plain folder name, got {name!r}")
    final = Path(out) / (name or default_name(world, seed))
    with staged_dir(final) as tmp:  # staged from the start: an interrupted run leaves the old folder as it was
        res = run_episode(world, np.random.default_rng(int(seed)), make_config(use_slam=use_slam, faults=faults,
                                                                                time_limit=time_limit))
        _write_episode(tmp, res, seed, animate)
    return final, res


def default_name(world: World, seed: int) -> str:
    """The folder name of an episode when none is given: ``reach-<world>-seed<seed>``."""
    return f"reach-{world.name}-seed{seed}"


def _episode_task(world: World, seq: np.random.SeedSequence, index: int, seed: int,
                  config: EpisodeConfig) -> dict[str, Any]:
    """One episode of a campaign, the executor's task: its row and distance trace, JSON-ready."""
    row, (t, d) = cs_campaign.episode_record(index, seed, run_episode(world, np.random.default_rng(seq), config))
    return {"row": row, "t": t, "distance": d}


def world_json(world: World) -> dict[str, Any]:
    """The world's content (what a campaign's results depend on)."""
    return {"name": world.name, "walls": world.walls.tolist(), "robot_start": list(world.robot_start),
            "agent_start": None if world.agent_start is None else list(world.agent_start),
            "arena": list(world.arena or ())}


def run_campaign(world: World, out: str | Path, *, episodes: int, seed: int = 0, use_slam: bool = True,
                 faults: bool = False, time_limit: float = 60.0, executor: Executor | None = None,
                 progress: ProgressCallback | None = None, restart: bool = False
                 ) -> tuple[Path, cs_campaign.CampaignResult, Throughput]:
    """Run ``episodes`` seeded episodes and write ``out/episodes.csv``, ``summary.json``, ``distance.png``.

    Episode ``i`` is a task on ``default_rng(SeedSequence(seed).spawn(episodes)[i])``, as in
    :func:`boundtrack.casestudy.campaign.run_campaign`; finished episodes are kept in ``out/tasks/`` (a rerun
    resumes; ``restart`` discards them). ``executor``: default a local pool of ``os.cpu_count()`` workers.
    """
    if isinstance(episodes, bool) or int(episodes) != episodes or episodes < 1:
        raise ValueError(f"episodes: must be a positive integer, got {episodes!r}")
    from boundtrack.plot import casestudy as plot

    cfg = make_config(use_slam=use_slam, faults=faults, time_limit=time_limit)
    final = Path(out)
    definition = {"kind": "reach-campaign", "world": world_json(world), "episodes": int(episodes),
                  "seed": int(seed), "slam": use_slam, "faults": faults, "time_limit": float(time_limit)}
    store = TaskStore(final / "tasks", definition, restart=restart)
    seqs = cs_campaign.episode_seeds(int(seed), int(episodes))
    tasks = [Task(f"episode-{i:05d}", _episode_task, (world, seqs[i], i, int(seed), cfg)) for i in range(len(seqs))]
    with borrowed(executor) as ex:
        res = ex.run(tasks, store=store, label=f"reach {world.name}", progress=progress,
                     weigh=lambda r: (1, r["row"]["samples"]))
    eps = [r["row"] for r in res.results]
    traces = [(np.asarray(r["t"], dtype=float), np.asarray(r["distance"], dtype=float)) for r in res.results]
    result = cs_campaign.CampaignResult(eps, traces, cs_campaign.aggregate(eps))
    agg: dict[str, Any] = dict(result.aggregate, world=world.name, seed=int(seed), slam=use_slam, faults=faults,
               limits={"v_max": cfg.limits.v_max, "w_max": cfg.limits.w_max})
    # The campaign folder may hold other results: each file is replaced atomically, the folder is kept.
    write_rows(final / "episodes.csv", result.episodes)
    write_json(final / "summary.json", agg)
    fig = plot.figure_distances(result.traces, title=f"{world.name}: {int(episodes)} episodes, "
                                                     f"success {100 * agg['success_rate']:.0f} %")
    with open_atomic(final / "distance.png", "wb") as fh:  # rendered to a temporary sibling, then renamed
        fig.savefig(fh, format="png", dpi=130)
    write_html_report(final / "report.html", f"boundtrack reach-campaign: {world.name}, {int(episodes)} episodes",
                      campaign_sections(final, result.episodes, agg, result.traces))
    return final, dataclasses.replace(result, aggregate=agg), res.throughput

"""Run the case study and write its outputs: one episode, or a seeded campaign.

``run_reach`` writes ``DIR/<name>/timeseries.csv``, ``summary.json``, ``episode.npz`` (scans, pose
covariance), ``map.json`` (the SLAM map), ``scene.png`` (Figs. 16a/17a),
``controls.png`` (Figs. 16b/17b), ``figure.png`` (both) and, with ``animate``, ``run.gif``; ``run_campaign``
writes ``DIR/episodes.csv``, ``DIR/summary.json`` and ``DIR/distance.png`` (Fig. 18). An episode folder is
built in a staging folder and moved into place whole, so a failed or interrupted run leaves no half-written
folder and the previous one intact; the campaign's folder is staged and replaced whole the same way.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from boundtrack.casestudy import campaign as cs_campaign
from boundtrack.casestudy.episode import EpisodeConfig, EpisodeResult, FaultConfig, run_episode
from boundtrack.casestudy.slam import LINE
from boundtrack.casestudy.world import World
from boundtrack.io.atomic import staged_dir, write_json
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
    """The columns of timeseries.csv (one row per sample, SPEC §7)."""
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


def run_campaign(world: World, out: str | Path, *, episodes: int, seed: int = 0, use_slam: bool = True,
                 faults: bool = False, time_limit: float = 60.0,
                 wrap_iter: Callable[[Iterable[EpisodeResult]], Iterable[EpisodeResult]] | None = None
                 ) -> tuple[Path, cs_campaign.CampaignResult]:
    """Run ``episodes`` seeded episodes and write ``out/episodes.csv``, ``summary.json``, ``distance.png``."""
    if isinstance(episodes, bool) or int(episodes) != episodes or episodes < 1:
        raise ValueError(f"episodes: must be a positive integer, got {episodes!r}")
    from boundtrack.plot import casestudy as plot
    from boundtrack.plot import save

    cfg = make_config(use_slam=use_slam, faults=faults, time_limit=time_limit)
    final = Path(out)
    with staged_dir(final) as tmp:  # the campaign folder is replaced whole, once every file is written
        result = cs_campaign.run_campaign(world, int(episodes), int(seed), cfg, wrap_iter=wrap_iter)
        agg = dict(result.aggregate, world=world.name, seed=int(seed), slam=use_slam, faults=faults,
                   limits={"v_max": cfg.limits.v_max, "w_max": cfg.limits.w_max})
        write_rows(tmp / "episodes.csv", result.episodes)
        write_json(tmp / "summary.json", agg)
        fig = plot.figure_distances(result.traces, title=f"{world.name}: {int(episodes)} episodes, "
                                                         f"success {100 * agg['success_rate']:.0f} %")
        save(fig, tmp / "distance.png", dpi=130)
        write_html_report(tmp / "report.html", f"boundtrack reach-campaign: {world.name}, {int(episodes)} episodes",
                          campaign_sections(tmp, result.episodes, agg, result.traces))
    return final, dataclasses.replace(result, aggregate=agg)

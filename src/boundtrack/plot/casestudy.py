"""Figures of the case study in the style of the paper's Figs. 16-18, and the run animation.

``draw_*`` draw on the Axes they are given and return their artists; ``figure_*`` build a whole
:class:`~matplotlib.figure.Figure` (object API, no pyplot); :func:`animation_episode` builds the run's animation
on a Figure with its own Agg canvas. Nothing here writes files (the experiment layer saves with
:func:`boundtrack.plot.save`). Colours follow the paper: raw laser points red, robot positions yellow
squares (grey when SLAM estimates them, as Fig. 17), agent detections blue circles, sensed area grey, walls
black; V blue and W green with their bounds dashed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.animation import FuncAnimation
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from boundtrack.casestudy.episode import EpisodeResult
from boundtrack.casestudy.slam import LINE
from boundtrack.plot._figure import new_figure


def _scan_xy(res: EpisodeResult, n: int, valid_only: bool) -> np.ndarray:
    """Beam end points of scan n in the world frame from the estimated pose (valid returns, or all)."""
    x, y, th = res.arrays["pose_est"][n]
    cfg = res.config.laser
    a = np.linspace(-0.5 * cfg.fov, 0.5 * cfg.fov, res.arrays["ranges"].shape[1]) + th
    r = res.arrays["ranges"][n]
    m = res.arrays["valid"][n] if valid_only else np.ones(r.shape, dtype=bool)
    return np.column_stack((x + r[m] * np.cos(a[m]), y + r[m] * np.sin(a[m])))


def draw_walls(ax: Axes, walls: np.ndarray, **kw: Any) -> LineCollection:
    """The world's walls as black segments."""
    lc = LineCollection(list(walls.reshape(-1, 2, 2)), colors=kw.pop("color", "k"), linewidths=kw.pop("lw", 2.0),
                        label=kw.pop("label", "walls"), **kw)
    ax.add_collection(lc)
    return lc


def draw_map(ax: Axes, res: EpisodeResult) -> dict[str, Any]:
    """The SLAM map: line features over the extent they were seen, corner features as diamonds."""
    out: dict[str, Any] = {}
    segs = [res.line_extents[j] for j, k in enumerate(res.map_kinds)
            if k == LINE and np.all(np.isfinite(res.line_extents[j]))]
    if segs:
        out["lines"] = ax.add_collection(LineCollection(segs, colors="tab:orange", linewidths=3.0,
                                                        alpha=0.8, label="SLAM walls"))
    pts = np.array([res.map_mu[2 * j: 2 * j + 2] for j, k in enumerate(res.map_kinds) if k != LINE])
    if pts.size:
        out["corners"] = ax.plot(pts[:, 0], pts[:, 1], "D", color="tab:orange", mfc="none", ms=7,
                                 label="SLAM corners")[0]
    return out


def draw_scene(ax: Axes, res: EpisodeResult, *, every: int = 2, area_every: int = 3) -> dict[str, Any]:
    """Figs. 16a / 17a: sensed area (grey), walls, raw laser points, robot positions, detections, map."""
    a = res.arrays
    n = a["t"].size
    polys = []
    for k in range(0, n, area_every):
        ends = _scan_xy(res, k, valid_only=False)
        polys.append(np.vstack((a["pose_est"][k, :2], ends)))
    art: dict[str, Any] = {}
    art["area"] = ax.add_collection(PolyCollection(polys, facecolors="0.85", edgecolors="none", zorder=0,
                                                   label="sensed area"))
    if res.world.walls.shape[0]:
        art["walls"] = draw_walls(ax, res.world.walls, zorder=3)
    raw = np.vstack([_scan_xy(res, k, valid_only=True) for k in range(0, n, every)])
    art["laser"] = ax.plot(raw[:, 0], raw[:, 1], ".", color="red", ms=1.5, zorder=2, label="raw laser data")[0]
    art.update(draw_map(ax, res))
    slam = res.config.use_slam
    art["robot"] = ax.plot(a["pose_est"][:, 0], a["pose_est"][:, 1], "s", ms=4,
                           mfc="0.45" if slam else "gold", mec="k", mew=0.4, zorder=4,
                           label="robot (SLAM estimate)" if slam else "robot (odometry)")[0]
    art["true"] = ax.plot(a["pose"][:, 0], a["pose"][:, 1], "-", color="k", lw=0.7, zorder=4,
                          label="robot (true)")[0]
    d = a["det_xy"][a["detected"]]
    art["detections"] = ax.plot(d[:, 0], d[:, 1], "o", mfc="none", mec="blue", ms=5, zorder=5,
                                label="agent detections")[0]
    art["agent"] = ax.plot(a["agent"][:, 0], a["agent"][:, 1], "--", color="tab:blue", lw=0.8, zorder=5,
                           label="agent (true)")[0]
    end = a["pose"][-1]
    art["reach"] = ax.add_patch(Circle((a["agent"][-1, 0], a["agent"][-1, 1]), res.config.reach_radius,
                                       fill=False, ls=":", ec="blue", zorder=5))
    ax.plot([end[0]], [end[1]], "*", color="k", ms=9, zorder=6)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    s = res.summary
    ttr = f"reached in {s['time_to_reach']:.1f} s" if s["reached"] else "not reached"
    ax.set_title(f"{res.world.name}: {ttr}")
    ax.legend(loc="best", fontsize=6, markerscale=1.5)
    ax.autoscale_view()
    return art


def draw_controls(ax: Axes, res: EpisodeResult) -> dict[str, Any]:
    """Figs. 16b / 17b: V (blue) and W (green) commanded at each sample, with ±Vmax, ±Wmax dashed."""
    a = res.arrays
    lim = res.config.limits
    art = {
        "v": ax.step(a["t"], a["v"], where="post", color="blue", label="V [m/s]")[0],
        "w": ax.step(a["t"], a["w"], where="post", color="green", label="W [rad/s]")[0],
    }
    for val, c in ((lim.v_max, "blue"), (lim.w_max, "green")):
        ax.axhline(val, color=c, ls="--", lw=0.8)
        ax.axhline(-val, color=c, ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("command")
    ax.set_ylim(-1.1 * lim.w_max, 1.1 * lim.w_max)
    ax.legend(loc="lower right", fontsize=7)
    ax.grid(alpha=0.3)
    return art


def draw_distances(ax: Axes, traces: list[tuple[np.ndarray, np.ndarray]], reach_radius: float = 1.0
                   ) -> list[Any]:
    """Fig. 18: distance robot-agent against time, one line per episode, and the 1 m neighbourhood."""
    lines = [ax.plot(t, d, lw=0.8, alpha=0.7)[0] for t, d in traces]
    ax.axhline(reach_radius, color="k", ls="--", lw=0.8, label=f"{reach_radius:g} m")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance to the agent [m]")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)
    return lines


def figure_episode(res: EpisodeResult) -> Figure:
    """Two Axes: the scene (left, :func:`draw_scene`) and the control signals (right, :func:`draw_controls`)."""
    fig, (a1, a2) = new_figure((12.0, 5.0), 1, 2, gridspec_kw={"width_ratios": [1.4, 1.0]}, wspace=0.2)
    draw_scene(a1, res)
    draw_controls(a2, res)
    return fig


def figure_scene(res: EpisodeResult) -> Figure:
    """One Axes: the scene of Figs. 16a / 17a (:func:`draw_scene`)."""
    fig, ax = new_figure((7.0, 5.0))
    draw_scene(ax, res)
    return fig


def figure_controls(res: EpisodeResult) -> Figure:
    """One Axes: V and W of Figs. 16b / 17b (:func:`draw_controls`)."""
    fig, ax = new_figure((7.0, 5.0), top=0.2)
    draw_controls(ax, res)
    return fig


def figure_distances(traces: list[tuple[np.ndarray, np.ndarray]], title: str = "") -> Figure:
    """One Axes: distance to the agent of every episode of a campaign (Fig. 18, :func:`draw_distances`)."""
    fig, ax = new_figure((7.0, 4.0))
    draw_distances(ax, traces)
    ax.set_title(title)
    return fig


def animation_episode(res: EpisodeResult, *, max_frames: int = 150) -> FuncAnimation:
    """An animation of the run (robot footprint, scan, plan, agent): a ``FuncAnimation`` on a Figure with its
    own Agg canvas (no pyplot), at most ``max_frames`` frames; save it with :func:`boundtrack.plot.save`."""
    a = res.arrays
    n = a["t"].size
    frames = np.unique(np.linspace(0, n - 1, min(n, max_frames)).astype(int))
    fig, ax = new_figure((7.0, 5.0), bottom=0.4, top=0.2)
    FigureCanvasAgg(fig)  # the canvas the animation writer grabs frames from
    if res.world.walls.shape[0]:
        draw_walls(ax, res.world.walls)
    allxy = np.vstack((a["pose"][:, :2], a["agent"]))
    lo, hi = allxy.min(axis=0) - 2.0, allxy.max(axis=0) + 2.0
    if res.world.walls.shape[0]:
        w = res.world.walls.reshape(-1, 2)
        lo, hi = np.minimum(lo, w.min(axis=0) - 0.5), np.maximum(hi, w.max(axis=0) + 0.5)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    scan_pts, = ax.plot([], [], ".", color="red", ms=2)
    path, = ax.plot([], [], "-", color="k", lw=0.8)
    plan_ln, = ax.plot([], [], "-", color="tab:purple", lw=1.5)
    agent_pt, = ax.plot([], [], "o", color="tab:blue", ms=8)
    det_pt, = ax.plot([], [], "o", mfc="none", mec="blue", ms=12)
    body = Polygon(np.zeros((4, 2)), closed=True, fc="gold", ec="k")
    ax.add_patch(body)
    txt = ax.text(0.02, 0.96, "", transform=ax.transAxes, fontsize=8, va="top")
    half = np.array([[0.254, 0.2485], [0.254, -0.2485], [-0.254, -0.2485], [-0.254, 0.2485]])

    def draw(k: int) -> tuple[Any, ...]:
        x, y, th = a["pose"][k]
        c, s = math.cos(th), math.sin(th)
        body.set_xy(np.column_stack((x + c * half[:, 0] - s * half[:, 1], y + s * half[:, 0] + c * half[:, 1])))
        p = _scan_xy(res, k, valid_only=True)
        scan_pts.set_data(p[:, 0], p[:, 1])
        path.set_data(a["pose"][: k + 1, 0], a["pose"][: k + 1, 1])
        pl = res.plans[k]
        plan_ln.set_data(pl[:, 0], pl[:, 1])
        agent_pt.set_data([a["agent"][k, 0]], [a["agent"][k, 1]])
        dx = a["agent_est"][k]
        det_pt.set_data([dx[0]], [dx[1]])
        txt.set_text(f"t = {a['t'][k]:.1f} s  d = {a['distance'][k]:.2f} m  V = {a['v'][k]:.2f}  "
                     f"W = {a['w'][k]:.2f}  [{a['status'][k]}]")
        return body, scan_pts, path, plan_ln, agent_pt, det_pt, txt

    return FuncAnimation(fig, draw, frames=frames, blit=False)

"""Figures of one run in the style of the paper's Figs. 3-5, and the comparisons of Figs. 12-14.

Each ``draw_*`` takes Axes and a :class:`~boundtrack.sim.loop.RunResult` and returns the artists it drew;
``figure_*`` builds a whole :class:`~matplotlib.figure.Figure` (object API, no pyplot). Lines of long runs are
decimated for drawing (:func:`boundtrack.plot.decimate`, at most :data:`boundtrack.plot.MAX_POINTS` points
each, min and max of every bucket kept). Nothing here writes files: :func:`boundtrack.plot.save` does.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from boundtrack.plot._figure import decimate, new_figure
from boundtrack.plot.palette import RUN_REFERENCE_COLOR
from boundtrack.sim.loop import RunResult

REF_STYLE: dict[str, Any] = {"color": RUN_REFERENCE_COLOR, "linestyle": ":", "linewidth": 1.6, "label": "reference"}
COLORS = ("tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink")


def _glyph(x: float, y: float, th: float, size: float) -> np.ndarray:
    """Triangle outline of a robot at pose (x, y, th), ``size`` m long."""
    pts = np.array([[1.0, 0.0], [-0.6, 0.5], [-0.6, -0.5]]) * size
    c, s = np.cos(th), np.sin(th)
    return pts @ np.array([[c, s], [-s, c]]) + (x, y)


def _line(ax: Axes, t: np.ndarray, y: np.ndarray, **kw: Any) -> list[Line2D]:
    """``ax.plot(t, y)`` of the decimated samples (all of them up to MAX_POINTS)."""
    k = decimate(len(t), y)
    return ax.plot(t[k], y[k], **kw)


def draw_path(ax: Axes, run: RunResult, *, color: str = "tab:blue", label: str | None = "robot",
              glyphs: int = 8, reference: bool = True) -> list[Artist]:
    """Robot path (solid) and reference (red dotted), with robot glyphs and their time stamps (Fig. 3)."""
    art: list[Artist] = []
    n = len(run)
    if reference:
        k = decimate(n, run["x_ref"], run["y_ref"])
        art += ax.plot(run["x_ref"][k], run["y_ref"][k], **REF_STYLE)
    k = decimate(n, run["x"], run["y"])
    art += ax.plot(run["x"][k], run["y"][k], color=color, linewidth=1.4, label=label)
    span = max(np.ptp(run["x"]), np.ptp(run["y"]), 1e-3)
    for k in np.linspace(0, n - 1, glyphs).astype(int) if glyphs else []:
        poly = Polygon(_glyph(run["x"][k], run["y"][k], run["theta"][k], 0.035 * span), closed=True,
                       facecolor=color, edgecolor="black", linewidth=0.5, alpha=0.8)
        ax.add_patch(poly)
        art.append(poly)
        art.append(ax.annotate(f"{run['t'][k]:.0f} s", (run["x"][k], run["y"][k]), textcoords="offset points",
                               xytext=(6, 6), fontsize=7, color=color))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    return art


def draw_errors(axes: Sequence[Axes], run: RunResult, *, color: str = "tab:blue",
                label: str | None = None) -> list[Artist]:
    """Tracking errors in x, y (m) and theta (rad, wrapped) against time on three Axes (Figs. 4, 7, 9, 11)."""
    t = run["t"]
    th_err = np.mod(run["theta_ref"] - run["theta"] + np.pi, 2 * np.pi) - np.pi
    series = (run["x_ref"] - run["x"], run["y_ref"] - run["y"], th_err)
    names = ("x error [m]", "y error [m]", "θ error [rad]")
    art: list[Artist] = []
    for ax, e, nm in zip(axes, series, names, strict=True):
        art += _line(ax, t, e, color=color, linewidth=1.2, label=label)
        art.append(ax.axhline(0.0, color="black", linewidth=0.5))
        ax.set_ylabel(nm)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return art


def draw_commands(ax_v: Axes, ax_w: Axes, run: RunResult, v_max: float, w_max: float, *,
                  color: str = "tab:blue", show_law: bool = False) -> list[Artist]:
    """V and W sent (and optionally the law's output) with the bounds dashed (Figs. 5a, 8a, 10, 13)."""
    t = run["t"]
    art: list[Artist] = []
    for ax, key, bound, unit in ((ax_v, "v", v_max, "V [m/s]"), (ax_w, "w", w_max, "W [rad/s]")):
        art += _line(ax, t, run[key], color=color, linewidth=1.3, label="sent")
        if show_law and not np.allclose(run[key], run[key + "_cmd"]):
            art += _line(ax, t, run[key + "_cmd"], color="gray", linewidth=0.9, linestyle="--", label="law output")
        for b in (bound, -bound):
            art.append(ax.axhline(b, color="black", linestyle="--", linewidth=0.9))
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
    ax_w.set_xlabel("t [s]")
    return art


def draw_gains(ax: Axes, run: RunResult) -> list[Artist]:
    """kv and kw chosen at each sample (Figs. 5b, 8b, 14)."""
    art: list[Artist] = [*_line(ax, run["t"], run["kv"], color="tab:blue", label="kv")]
    art += _line(ax, run["t"], run["kw"], color="tab:green", label="kw")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("gain")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    return art


def draw_error_norms(ax: Axes, runs: Sequence[RunResult], labels: Sequence[str]) -> list[Artist]:
    """Position error |e| (m, log scale) of several runs against time (the T0 effect of Sections 4.2-4.3)."""
    art: list[Artist] = []
    for i, (run, lab) in enumerate(zip(runs, labels, strict=True)):
        art += _line(ax, run["t"], run["error"], color=COLORS[i % len(COLORS)], label=lab)
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|e| [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return art


def figure_path(run: RunResult, title: str = "") -> Figure:
    """One Axes: the path and the reference (:func:`draw_path`)."""
    fig, ax = new_figure((6.4, 5.4))
    draw_path(ax, run)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or f"{run.name}: path")
    return fig


def figure_errors(run: RunResult, title: str = "") -> Figure:
    """Three Axes sharing t: the x, y and heading errors (:func:`draw_errors`)."""
    fig, axes = new_figure((6.4, 6.0), 3, 1, sharex=True, left=0.85, hspace=0.12)
    draw_errors(axes, run)
    axes[0].set_title(title or f"{run.name}: tracking errors")
    return fig


def figure_commands(run: RunResult, v_max: float, w_max: float, title: str = "") -> Figure:
    """Two Axes sharing t: V and W with their bounds (:func:`draw_commands`)."""
    fig, axes = new_figure((6.4, 4.8), 2, 1, sharex=True, left=0.85, hspace=0.12)
    draw_commands(axes[0], axes[1], run, v_max, w_max, show_law=True)
    axes[0].set_title(title or f"{run.name}: control actions and bounds")
    axes[0].legend(loc="best", fontsize=8)
    return fig


def figure_gains(run: RunResult, title: str = "") -> Figure:
    """One Axes: kv and kw (:func:`draw_gains`)."""
    fig, ax = new_figure((6.4, 3.2))
    draw_gains(ax, run)
    ax.set_title(title or f"{run.name}: controller parameters")
    return fig


def figure_paths_compared(runs: Sequence[RunResult], labels: Sequence[str], title: str) -> Figure:
    """Several runs on one reference, one Axes (Fig. 12)."""
    fig, ax = new_figure((6.4, 5.4))
    for i, (run, lab) in enumerate(zip(runs, labels, strict=True)):
        draw_path(ax, run, color=COLORS[i % len(COLORS)], label=lab, glyphs=0, reference=(i == 0))
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    return fig


def figure_commands_compared(runs: Sequence[RunResult], labels: Sequence[str], v_max: float, w_max: float,
                             title: str) -> Figure:
    """Control actions of several runs in columns (2 x len(runs) Axes), bounds dashed (Fig. 13 a, b)."""
    fig, axes = new_figure((4.2 * len(runs), 4.8), 2, len(runs), sharex=True, squeeze=False, left=0.85,
                           top=0.7, hspace=0.12, wspace=0.3)
    for i, (run, lab) in enumerate(zip(runs, labels, strict=True)):
        draw_commands(axes[0, i], axes[1, i], run, v_max, w_max, color=COLORS[i % len(COLORS)])
        axes[0, i].set_title(f"({chr(97 + i)}) {lab}")
    fig.suptitle(title)
    return fig


def figure_errors_compared(runs: Sequence[RunResult], labels: Sequence[str], title: str) -> Figure:
    """Position error |e| of several runs against time, one Axes (:func:`draw_error_norms`)."""
    fig, ax = new_figure((6.4, 3.6))
    draw_error_norms(ax, runs, labels)
    ax.set_title(title)
    return fig

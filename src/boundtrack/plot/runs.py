"""Figures of one run in the style of the paper's Figs. 3-5, and the comparisons of Figs. 12-14.

Each ``draw_*`` takes Axes and a :class:`~boundtrack.sim.loop.RunResult` and returns the artists it drew;
``figure_*`` builds a whole Figure. Nothing here saves files or calls ``show()``.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")  # figures are files here; never open a window

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from boundtrack.sim.loop import RunResult  # noqa: E402

REF_STYLE = {"color": "tab:red", "linestyle": ":", "linewidth": 1.6, "label": "reference"}
COLORS = ("tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink")


def _glyph(x: float, y: float, th: float, size: float) -> np.ndarray:
    """Triangle outline of a robot at pose (x, y, th), ``size`` m long."""
    pts = np.array([[1.0, 0.0], [-0.6, 0.5], [-0.6, -0.5]]) * size
    c, s = np.cos(th), np.sin(th)
    return pts @ np.array([[c, s], [-s, c]]) + (x, y)


def draw_path(ax: Axes, run: RunResult, *, color: str = "tab:blue", label: str | None = "robot",
              glyphs: int = 8, reference: bool = True) -> list:
    """Robot path (solid) and reference (red dotted), with robot glyphs and their time stamps (Fig. 3)."""
    art: list = []
    if reference:
        art += ax.plot(run["x_ref"], run["y_ref"], **REF_STYLE)
    art += ax.plot(run["x"], run["y"], color=color, linewidth=1.4, label=label)
    span = max(np.ptp(run["x"]), np.ptp(run["y"]), 1e-3)
    n = len(run)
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


def draw_errors(axes: Sequence[Axes], run: RunResult, *, color: str = "tab:blue", label: str | None = None) -> list:
    """Tracking errors in x, y (m) and theta (rad, wrapped) against time (Figs. 4, 7, 9, 11)."""
    t = run["t"]
    th_err = np.mod(run["theta_ref"] - run["theta"] + np.pi, 2 * np.pi) - np.pi
    series = (run["x_ref"] - run["x"], run["y_ref"] - run["y"], th_err)
    names = ("x error [m]", "y error [m]", "θ error [rad]")
    art: list = []
    for ax, e, nm in zip(axes, series, names, strict=True):
        art += ax.plot(t, e, color=color, linewidth=1.2, label=label)
        ax.axhline(0.0, color="black", linewidth=0.5)
        ax.set_ylabel(nm)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return art


def draw_commands(ax_v: Axes, ax_w: Axes, run: RunResult, v_max: float, w_max: float, *,
                  color: str = "tab:blue", show_law: bool = False) -> list:
    """V and W sent (and optionally the law's output) with the bounds dashed (Figs. 5a, 8a, 10, 13)."""
    t = run["t"]
    art: list = []
    for ax, key, bound, unit in ((ax_v, "v", v_max, "V [m/s]"), (ax_w, "w", w_max, "W [rad/s]")):
        art += ax.plot(t, run[key], color=color, linewidth=1.3, label="sent")
        if show_law and not np.allclose(run[key], run[key + "_cmd"]):
            art += ax.plot(t, run[key + "_cmd"], color="gray", linewidth=0.9, linestyle="--", label="law output")
        for b in (bound, -bound):
            art.append(ax.axhline(b, color="black", linestyle="--", linewidth=0.9))
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
    ax_w.set_xlabel("t [s]")
    return art


def draw_gains(ax: Axes, run: RunResult) -> list:
    """kv and kw chosen at each sample (Figs. 5b, 8b, 14)."""
    art = ax.plot(run["t"], run["kv"], color="tab:blue", label="kv")
    art += ax.plot(run["t"], run["kw"], color="tab:green", label="kw")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("gain")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    return art


def figure_path(run: RunResult, title: str = "") -> Figure:
    """A figure of the path (Fig. 3 style): reference dotted, robot with pose glyphs and time stamps."""
    fig, ax = plt.subplots(figsize=(6.4, 5.4), layout="constrained")
    draw_path(ax, run)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or f"{run.name}: path")
    return fig


def figure_errors(run: RunResult, title: str = "") -> Figure:
    """A figure of the x, y (m) and theta (rad) tracking errors against time, one axis each."""
    fig, axes = plt.subplots(3, 1, figsize=(6.4, 6.0), sharex=True, layout="constrained")
    draw_errors(axes, run)
    axes[0].set_title(title or f"{run.name}: tracking errors")
    return fig


def figure_commands(run: RunResult, v_max: float, w_max: float, title: str = "") -> Figure:
    """A figure of V (m/s) and W (rad/s) against time, the bounds ``v_max``, ``w_max`` dashed."""
    fig, axes = plt.subplots(2, 1, figsize=(6.4, 4.8), sharex=True, layout="constrained")
    draw_commands(axes[0], axes[1], run, v_max, w_max, show_law=True)
    axes[0].set_title(title or f"{run.name}: control actions and bounds")
    axes[0].legend(loc="best", fontsize=8)
    return fig


def figure_gains(run: RunResult, title: str = "") -> Figure:
    """A figure of the gains kv, kw against time (Fig. 14 style)."""
    fig, ax = plt.subplots(figsize=(6.4, 3.2), layout="constrained")
    draw_gains(ax, run)
    ax.set_title(title or f"{run.name}: controller parameters")
    return fig


def figure_paths_compared(runs: Sequence[RunResult], labels: Sequence[str], title: str) -> Figure:
    """Several runs on one reference (Fig. 12)."""
    fig, ax = plt.subplots(figsize=(6.4, 5.4), layout="constrained")
    for i, (run, lab) in enumerate(zip(runs, labels, strict=True)):
        draw_path(ax, run, color=COLORS[i % len(COLORS)], label=lab, glyphs=0, reference=(i == 0))
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    return fig


def figure_commands_compared(runs: Sequence[RunResult], labels: Sequence[str], v_max: float, w_max: float,
                             title: str) -> Figure:
    """Control actions of several runs in columns, bounds dashed (Fig. 13 a, b)."""
    fig, axes = plt.subplots(2, len(runs), figsize=(4.2 * len(runs), 4.8), sharex=True, squeeze=False,
                             layout="constrained")
    for i, (run, lab) in enumerate(zip(runs, labels, strict=True)):
        draw_commands(axes[0, i], axes[1, i], run, v_max, w_max, color=COLORS[i % len(COLORS)])
        axes[0, i].set_title(f"({chr(97 + i)}) {lab}")
    fig.suptitle(title)
    return fig


def figure_errors_compared(runs: Sequence[RunResult], labels: Sequence[str], title: str) -> Figure:
    """Position error |e| of several runs against time (the T0 effect of Sections 4.2-4.3)."""
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    for i, (run, lab) in enumerate(zip(runs, labels, strict=True)):
        ax.plot(run["t"], run["error"], color=COLORS[i % len(COLORS)], label=lab)
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|e| [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    return fig


def save(fig: Figure, path: str) -> None:
    """Save ``fig`` as PNG at ``path`` and release it."""
    fig.savefig(path, dpi=110)
    plt.close(fig)

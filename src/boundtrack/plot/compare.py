"""Figures of the controller comparison (``boundtrack compare``): paths, IAE bars, compute bars, and the IAE
ratio of every controller to the open-loop optimum.

The ``draw_*`` functions draw on a given :class:`~matplotlib.axes.Axes` and return their artists; the
``figure_*`` functions build a stand-alone :class:`~matplotlib.figure.Figure` (object API: no pyplot state, no
backend needed) for the experiment layer to save with :func:`boundtrack.plot.save`. Paths are decimated for
drawing (:func:`boundtrack.plot.decimate`). Nothing here writes files or shows windows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.container import Container
from matplotlib.figure import Figure

from boundtrack.plot._figure import decimate, new_figure
from boundtrack.plot.palette import CONTROLLER_COLORS, REFERENCE_COLOR, color

#: One colour per controller name, stable across figures and shared with report.html (others cycle).
COLORS = CONTROLLER_COLORS
#: The name of the open-loop optimum among the paths of :func:`draw_paths` (drawn black, dotted).
OPTIMUM = "optimum"


def _color(name: str, i: int) -> str:
    return color(name, i)


def draw_paths(
    ax: Axes, reference_xy: np.ndarray, paths: Mapping[str, np.ndarray], *,
    start: tuple[float, float, float] | None = None, title: str | None = None,
) -> list[Artist]:
    """Reference ``(N, 2)`` (m, dashed black) and each controller's path ``(M, 2)`` (m) on one axes.

    A path named :data:`OPTIMUM` is the open-loop optimum's (black, dotted, labelled non-causal). ``start``
    (x m, y m, theta rad) marks the robot's start with an arrow. Equal aspect. Returns the artists.
    """
    artists: list[Artist] = []
    ref = np.asarray(reference_xy, dtype=float)
    ref = ref[decimate(len(ref), ref[:, 0], ref[:, 1])]
    artists += ax.plot(ref[:, 0], ref[:, 1], color=REFERENCE_COLOR, ls="--", lw=1.2, label="reference")
    for i, (name, xy) in enumerate(paths.items()):
        xy = np.asarray(xy, dtype=float)
        xy = xy[decimate(len(xy), xy[:, 0], xy[:, 1])]
        if name == OPTIMUM:
            artists += ax.plot(xy[:, 0], xy[:, 1], color=_color(name, i), ls=":", lw=1.5,
                               label="optimum (non-causal)", zorder=4)
            continue
        lw = 1.8 if name == "boundtrack" else 1.0
        artists += ax.plot(xy[:, 0], xy[:, 1], color=_color(name, i), lw=lw, label=name,
                           zorder=3 if name == "boundtrack" else 2)
    if start is not None:
        x, y, th = start
        artists.append(ax.annotate("", xy=(x + 0.4 * np.cos(th), y + 0.4 * np.sin(th)), xytext=(x, y),
                                   arrowprops={"arrowstyle": "->", "color": "k"}))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, lw=0.3)
    return artists


def _spread(n: int) -> np.ndarray:
    """``n`` horizontal offsets in [-0.3, 0.3], deterministic (golden-ratio sequence): points do not overlap
    in a row and the figure is the same at every run."""
    return (np.mod(np.arange(n) * 0.6180339887498949 + 0.5, 1.0) - 0.5) * 0.6


def draw_ratio_strip(
    ax: Axes, ratios: Mapping[str, Sequence[float]], *, title: str | None = None,
    ylabel: str = "IAE / optimum",
) -> list[Artist]:
    """One column per controller, one point per group (its IAE over the group's optimum), log scale.

    ``ratios[controller]`` are the ratios (NaN and non-positive values are left out). The geometric mean of
    each column is a black bar with its value; a dashed line at 1 is the optimum (a point below it would be a
    run that beat the bound: a local optimum of the solver). Returns the artists.
    """
    artists: list[Artist] = []
    names = list(ratios)
    for i, name in enumerate(names):
        v = np.asarray(ratios[name], dtype=float)
        v = v[np.isfinite(v) & (v > 0)]
        if not v.size:
            continue
        artists.append(ax.scatter(i + _spread(v.size), v, s=20, color=_color(name, i), alpha=0.85,
                                  edgecolors="k", linewidths=0.3, zorder=4))
        g = float(np.exp(np.mean(np.log(v))))
        artists += ax.plot([i - 0.38, i + 0.38], [g, g], color="k", lw=1.5, zorder=3)
        artists.append(ax.text(i + 0.4, g, f"{g:.2f}", va="center", fontsize=7))
    artists.append(ax.axhline(1.0, color="k", ls="--", lw=0.8))
    ax.set_xticks(np.arange(len(names)), names, rotation=30, ha="right", fontsize=8)
    ax.set_xlim(-0.6, len(names) - 0.2)
    ax.set_yscale("log")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=9)
    ax.grid(True, axis="y", which="both", lw=0.3)
    return artists


#: Inches on the right of a bar figure for its legend (controller names up to ~18 characters at 7 pt).
LEGEND_WIDTH = 1.6
#: On a log axis the bottom sits this factor below the lowest bar, so that the lowest bar (often the winner)
#: is drawn as a bar of log10(3) ~ 0.5 decade, not a sliver at the axis.
LOG_FLOOR = 3.0


def draw_grouped_bars(
    ax: Axes, groups: Sequence[str], series: Mapping[str, Sequence[float]], *, ylabel: str,
    log: bool = False, title: str | None = None,
) -> list[Container]:
    """One cluster of bars per group, one bar per series (controller); NaN values are left empty. Returns the
    bar containers, one per series.

    With ``log`` the axis runs from the lowest positive value over :data:`LOG_FLOOR` to 1.5 x the highest, so
    every bar, the lowest included, has a visible length. The legend is outside the axes, on the right, so it
    covers no bar.
    """
    artists: list[Container] = []
    k = max(1, len(series))
    width = 0.8 / k
    x = np.arange(len(groups))
    for i, (name, vals) in enumerate(series.items()):
        v = np.asarray(vals, dtype=float)
        artists.append(ax.bar(x + (i - (k - 1) / 2) * width, v, width, label=name, color=_color(name, i)))
    ax.set_xticks(x, list(groups), rotation=60, ha="right", fontsize=7)
    ax.set_ylabel(ylabel)
    if log:
        ax.set_yscale("log")
        every = np.concatenate([np.asarray(v, dtype=float).ravel() for v in series.values()]) if series \
            else np.empty(0)
        pos = every[np.isfinite(every) & (every > 0)]
        if pos.size:
            ax.set_ylim(float(pos.min()) / LOG_FLOOR, 1.5 * float(pos.max()))
    if title:
        ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    ax.grid(True, axis="y", lw=0.3)
    return artists


def draw_compute_bars(
    ax: Axes, names: Sequence[str], median_us: Sequence[float], p99_us: Sequence[float], *,
    title: str | None = None,
) -> list[Container]:
    """Compute per sample (microseconds, log scale): bar = median, whisker up to the 99th percentile."""
    med = np.asarray(median_us, dtype=float)
    p99 = np.asarray(p99_us, dtype=float)
    x = np.arange(len(names))
    bars = ax.bar(x, med, color=[_color(n, i) for i, n in enumerate(names)])
    err = ax.errorbar(x, med, yerr=[np.zeros_like(med), np.maximum(p99 - med, 0.0)], fmt="none", ecolor="k",
                      capsize=3)
    for xi, m in zip(x, med, strict=True):
        ax.text(float(xi), m, f"{m:.3g}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(x, list(names), rotation=30, ha="right", fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("compute per sample (us): median, whisker p99")
    if title:
        ax.set_title(title)
    ax.grid(True, axis="y", lw=0.3)
    return [bars, err]


def figure_paths(reference_xy: np.ndarray, paths: Mapping[str, np.ndarray], *,
                 start: tuple[float, float, float] | None = None, title: str | None = None) -> Figure:
    """A stand-alone figure of :func:`draw_paths`, one Axes."""
    fig, ax = new_figure((6.4, 5.2))
    draw_paths(ax, reference_xy, paths, start=start, title=title)
    return fig


def figure_bars(groups: Sequence[str], series: Mapping[str, Sequence[float]], *, ylabel: str,
                log: bool = False, title: str | None = None) -> Figure:
    """A stand-alone figure of :func:`draw_grouped_bars`, one Axes wide enough for many groups, room below
    for the rotated group names and on the right for the legend (:data:`LEGEND_WIDTH`)."""
    width = max(6.4, 0.45 * len(groups) * max(1, len(series)) / 3 + 3) + LEGEND_WIDTH
    # Room below for the rotated group names (up to ~20 characters) and on the right for the legend.
    bottom = 0.5 + 0.045 * max((len(g) for g in groups), default=0)
    fig, ax = new_figure((width, 3.3 + bottom), bottom=bottom, right=LEGEND_WIDTH)
    draw_grouped_bars(ax, groups, series, ylabel=ylabel, log=log, title=title)
    return fig


def figure_compute(names: Sequence[str], median_us: Sequence[float], p99_us: Sequence[float], *,
                   title: str | None = None) -> Figure:
    """A stand-alone figure of :func:`draw_compute_bars`, one Axes."""
    fig, ax = new_figure((6.4, 4.4), bottom=1.0)
    draw_compute_bars(ax, names, median_us, p99_us, title=title)
    return fig


def figure_ratio_strip(ratios: Mapping[str, Sequence[float]], *, title: str | None = None) -> Figure:
    """A stand-alone figure of :func:`draw_ratio_strip`, one Axes."""
    fig, ax = new_figure((max(6.4, 0.9 * len(ratios) + 2), 4.6), bottom=1.1)
    draw_ratio_strip(ax, ratios, title=title)
    return fig


def figure_path_panels(panels: Sequence[tuple[np.ndarray, Mapping[str, np.ndarray],
                                              tuple[float, float, float] | None, str]]) -> Figure:
    """Several :func:`draw_paths` side by side: ``panels`` of ``(reference_xy, paths, start, title)``."""
    k = max(1, len(panels))
    fig, axes = new_figure((5.6 * k, 5.2), 1, k, squeeze=False)
    for ax, (ref, paths, start, title) in zip(axes[0], panels, strict=True):
        draw_paths(ax, ref, paths, start=start, title=title)
    return fig

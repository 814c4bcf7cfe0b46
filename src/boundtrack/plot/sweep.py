"""Figures of a sweep (``boundtrack sweep``): a metric against one varied field, or a map over two.

The ``draw_*`` functions draw on a given :class:`~matplotlib.axes.Axes` and return their artists; the
``*_figure`` functions build a stand-alone :class:`~matplotlib.figure.Figure` (no pyplot state) for the
experiment layer to save. Values that are not numbers (kinds, booleans) are placed at equal spacing and
labelled.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from numbers import Real
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, Real) and not isinstance(v, bool) for v in values)


def positions(values: Sequence[Any]) -> tuple[np.ndarray, list[str] | None]:
    """x positions of ``values``: the numbers themselves, or ``0..k-1`` for the distinct others (with their
    labels, in order of first appearance)."""
    if _numeric(values):
        return np.asarray(values, dtype=float), None
    labels = list(dict.fromkeys(str(v) for v in values))
    return np.array([labels.index(str(v)) for v in values], dtype=float), labels


def draw_metric_lines(ax: Axes, x: Sequence[Any], series: Mapping[str, Sequence[Sequence[float]]], *,
                      xlabel: str, ylabel: str, title: str | None = None) -> list[Artist]:
    """One line per scenario: the median over seeds at each value of ``x``, and a band from the smallest to
    the largest seed's value when there are several. ``series[name][i]``: the values (over seeds) at
    ``x[i]``; +inf (never converged) is left out of the median's line."""
    xs, labels = positions(x)
    order = np.argsort(xs, kind="stable")
    artists: list[Artist] = []
    banded = any(len(v) > 1 for per_x in series.values() for v in per_x)
    for i, (name, per_x) in enumerate(series.items()):
        med = np.array([np.median(v) if len(v) else math.nan for v in per_x], dtype=float)[order]
        lo = np.array([np.min(v) if len(v) else math.nan for v in per_x], dtype=float)[order]
        hi = np.array([np.max(v) if len(v) else math.nan for v in per_x], dtype=float)[order]
        med[~np.isfinite(med)] = math.nan
        (line,) = ax.plot(xs[order], med, marker="o", ms=3, lw=1.2, color=f"C{i % 10}", label=name)
        artists.append(line)
        if banded:
            ok = np.isfinite(lo) & np.isfinite(hi)
            artists.append(ax.fill_between(xs[order], np.where(ok, lo, np.nan), np.where(ok, hi, np.nan),
                                           color=f"C{i % 10}", alpha=0.2, lw=0))
    if labels is not None:
        ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel + (" (median; band: min-max over seeds)" if banded else ""))
    if title:
        ax.set_title(title)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="best")
    return artists


def draw_map(ax: Axes, x: Sequence[Any], y: Sequence[Any], z: Sequence[float], *, xlabel: str, ylabel: str,
             label: str, grid: bool = True, title: str | None = None) -> list[Artist]:
    """``z`` at the settings ``(x[i], y[i])``: a heatmap over the grid's cells (each value's own cell,
    annotated when small), or a scatter coloured by ``z`` for a random sample (``grid=False``)."""
    zs = np.asarray(z, dtype=float)
    zs[~np.isfinite(zs)] = math.nan
    fig = ax.figure
    if not grid:
        xs, xl = positions(x)
        ys, yl = positions(y)
        sc = ax.scatter(xs, ys, c=zs, cmap="viridis", s=30, edgecolors="k", linewidths=0.3)
        if xl is not None:
            ax.set_xticks(range(len(xl)), xl)
        if yl is not None:
            ax.set_yticks(range(len(yl)), yl)
        artists: list[Any] = [sc, fig.colorbar(sc, ax=ax, label=label)]
    else:
        xv = list(dict.fromkeys(map(str, x)))
        yv = list(dict.fromkeys(map(str, y)))
        cells = np.full((len(yv), len(xv)), math.nan)
        for xi, yi, zi in zip(x, y, zs, strict=True):
            cells[yv.index(str(yi)), xv.index(str(xi))] = zi
        mesh = ax.pcolormesh(np.arange(len(xv) + 1) - 0.5, np.arange(len(yv) + 1) - 0.5, cells, cmap="viridis",
                             shading="flat")
        artists = [mesh, fig.colorbar(mesh, ax=ax, label=label)]
        if len(xv) * len(yv) <= 100:
            norm = mesh.norm
            for (j, i), v in np.ndenumerate(cells):
                if np.isfinite(v):
                    dark = float(np.asarray(norm(v))) < 0.6  # viridis is dark below ~0.6: white text there, black above
                    artists.append(ax.text(i, j, f"{v:.3g}", ha="center", va="center", fontsize=6,
                                           color="w" if dark else "k"))
        xt, yt = _ticks(len(xv)), _ticks(len(yv))  # at most ~12 labels an axis
        ax.set_xticks(xt, [_short(xv[i]) for i in xt], rotation=45, ha="right", fontsize=7)
        ax.set_yticks(yt, [_short(yv[i]) for i in yt], fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=9)
    return artists


def _ticks(n: int, most: int = 12) -> list[int]:
    return list(range(0, n, max(1, math.ceil(n / most))))


def _short(text: str) -> str:
    try:
        return f"{float(text):.4g}"
    except ValueError:
        return text


def lines_figure(x: Sequence[Any], series: Mapping[str, Sequence[Sequence[float]]], *, xlabel: str, ylabel: str,
                 title: str | None = None) -> Figure:
    """A stand-alone figure of :func:`draw_metric_lines`."""
    fig = Figure(figsize=(6.8, 4.6), layout="constrained")
    draw_metric_lines(fig.add_subplot(), x, series, xlabel=xlabel, ylabel=ylabel, title=title)
    return fig


def map_figure(x: Sequence[Any], y: Sequence[Any], panels: Mapping[str, Sequence[float]], *, xlabel: str,
               ylabel: str, label: str, grid: bool = True, title: str | None = None) -> Figure:
    """One :func:`draw_map` panel per scenario (``panels[name][i]`` at ``(x[i], y[i])``), up to 3 a row."""
    n = max(1, len(panels))
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(4.4 * cols, 3.8 * rows), layout="constrained")
    for k, (name, z) in enumerate(panels.items()):
        draw_map(fig.add_subplot(rows, cols, k + 1), x, y, z, xlabel=xlabel, ylabel=ylabel, label=label,
                 grid=grid, title=name)
    if title:
        fig.suptitle(title)
    return fig

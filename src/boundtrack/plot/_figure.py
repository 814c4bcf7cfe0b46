"""What every figure of :mod:`boundtrack.plot` shares: a new :class:`~matplotlib.figure.Figure` made without
pyplot, the one saver, and the decimation of long lines for drawing.

Figures are built by ``matplotlib.figure.Figure`` directly: no pyplot state, no backend selected or switched
(importing this package leaves ``matplotlib.get_backend()`` and ``matplotlib.rcParams`` as they were), nothing
to close. :func:`save` renders through the Agg canvas chosen by the file's suffix, which needs no backend.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import Animation, PillowWriter
from matplotlib.figure import Figure

#: Default resolution of saved figures, dots per inch.
DPI = 100

#: At most this many points of a line are drawn (see :func:`decimate`); the data written to files are whole.
MAX_POINTS = 5000


def new_figure(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, *, sharex: bool = False,
               squeeze: bool = True, left: float = 0.8, right: float = 0.2, bottom: float = 0.55, top: float = 0.4,
               hspace: float = 0.25, wspace: float = 0.3, **kw: Any) -> tuple[Figure, Any]:
    """A Figure of ``figsize`` inches with an ``nrows x ncols`` grid of Axes (``Figure.subplots``: a single
    Axes when 1 x 1 and ``squeeze``, else an array of Axes). ``kw`` go to ``Figure.subplots``.

    The layout is fixed rather than computed by a layout engine (constrained layout measured every text of
    every tick and took half of the time of ``boundtrack reproduce``): ``left, right, bottom, top`` are the
    margins in inches (room for tick labels, axis labels and a title), ``hspace, wspace`` the gaps between
    Axes as fractions of their mean height and width (matplotlib's ``subplotpars``).
    """
    w, h = figsize
    fig = Figure(figsize=figsize)
    fig.subplots_adjust(left=left / w, right=1.0 - right / w, bottom=bottom / h, top=1.0 - top / h,
                        hspace=hspace, wspace=wspace)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=squeeze, **kw)
    return fig, axes


def save(obj: Figure | Animation, path: str | Path, *, dpi: int = DPI, fps: int = 5) -> Path:
    """Write a Figure (PNG, SVG, PDF... from the suffix of ``path``) or an animation (GIF) and return ``path``.

    The one function of :mod:`boundtrack.plot` that writes files. Callers write into a staged folder
    (:func:`boundtrack.io.atomic.staged_dir`) when the file must appear whole or not at all.
    """
    path = Path(path)
    if isinstance(obj, Animation):
        obj.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    else:
        obj.savefig(path, dpi=dpi)
    return path


def decimate(n: int, *series: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices (sorted, shape (M,), M <= max_points) of the samples of a line worth drawing.

    With ``n <= max_points`` every index. Otherwise the ``n`` samples are cut into equal buckets of consecutive
    indices, and in each bucket the index of the minimum and of the maximum of every one of ``series`` (arrays
    of shape (n,)), and of its first NaN (so gaps stay gaps), is kept, plus the first and last sample: spikes
    and the envelope stay visible at any zoom a figure can show, at a bounded cost. Only for drawing: data
    files always hold every sample. ``max_points`` must be at least ``2 + 3 * len(series)``.
    """
    if not series:
        raise ValueError("decimate: give at least one series of shape (n,)")
    per = 3 * len(series)
    if max_points < 2 + per:
        raise ValueError(f"max_points: must be >= {2 + per} for {len(series)} series, got {max_points}")
    if n <= max_points:
        return np.arange(n)
    buckets = max(1, (max_points - 2) // per)
    size = -(-n // buckets)
    buckets = -(-n // size)
    pad = buckets * size - n
    base = size * np.arange(buckets)
    keep = [np.array([0, n - 1])]
    for s in series:
        a = np.asarray(s, dtype=float)
        if a.shape != (n,):
            raise ValueError(f"decimate: expected series of shape ({n},), got {a.shape}")
        if pad:
            a = np.concatenate((a, np.full(pad, a[-1])))
        a = a.reshape(buckets, size)
        nan = np.isnan(a)
        keep.append(base + np.argmin(np.where(nan, np.inf, a), axis=1))
        keep.append(base + np.argmax(np.where(nan, -np.inf, a), axis=1))
        has = nan.any(axis=1)
        keep.append((base + np.argmax(nan, axis=1))[has])
    return np.unique(np.minimum(np.concatenate(keep), n - 1))

"""Figures. The only package that imports matplotlib, and only its object API (no pyplot, no backend switch).

``draw_*(ax, data, ...)`` draw on a given Axes and return their artists; ``figure_*`` build a whole
:class:`~matplotlib.figure.Figure`; :func:`save` is the one function here that writes a file. Long lines are
decimated for drawing (:func:`decimate`), never the data.
"""

from boundtrack.plot._figure import DPI, MAX_POINTS, decimate, new_figure, save

__all__ = ["DPI", "MAX_POINTS", "decimate", "new_figure", "save"]

"""The colours of every figure, in one table: the matplotlib PNGs and the interactive plots of ``report.html``
both read it, so a controller has the same colour in both.

Plain strings only (no matplotlib): the browser report imports this without drawing anything.
"""

from __future__ import annotations

#: matplotlib's default colour cycle ("tab10"), written out so that plotly cycles through the same colours.
CYCLE: tuple[str, ...] = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                          "#bcbd22", "#17becf")

#: One colour per controller name of the comparison (and the open-loop optimum, drawn black).
CONTROLLER_COLORS: dict[str, str] = {
    "boundtrack": "#d62728",
    "boundtrack-paper": "#e377c2",
    "fixed-clipped": "#9467bd",
    "kanayama-clip": "#1f77b4",
    "kanayama-scale": "#17becf",
    "mpc": "#2ca02c",
    "pure-pursuit": "#ff7f0e",
    "fixed": "#7f7f7f",
    "nmpc": "#8c564b",
    "mppi": "#bcbd22",
    "rpp": "#ffbb78",  # pure pursuit's orange, lighter: its regulated variant
    "graceful": "#393b79",
    "optimum": "#000000",
}

#: The reference of the comparison's path figures (black, dashed), of a run's figures (red, dotted), and the
#: bounds of the time series (grey).
REFERENCE_COLOR = "#000000"
RUN_REFERENCE_COLOR = "#d62728"
BOUND_COLOR = "#555555"


def color(name: str, i: int) -> str:
    """The colour of the line called ``name``: its controller's, else the ``i``-th of :data:`CYCLE`."""
    return CONTROLLER_COLORS.get(name, CYCLE[i % len(CYCLE)])

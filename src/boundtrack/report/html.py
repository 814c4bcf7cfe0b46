"""A self-contained HTML report: tables, figures inlined as base64 PNG, and interactive plots.

One call, :func:`write_html_report` ``(path, title, sections)``, writes a single file that needs no network to
open: the CSS is inline, every PNG is a ``data:`` URI, and with the optional extra ``boundtrack[report]``
(plotly) the plotly.js bundle is inlined once and each :class:`Plot` becomes a zoomable, hoverable plotly
figure. Without the extra the page still holds every table and static figure and says, where each
interactive plot would be, that it needs ``boundtrack[report]``.

Every piece of text (headings, cells, captions, legend names) is escaped with :func:`html.escape`; the
only markup on the page is written here.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from boundtrack._version import __version__
from boundtrack.io.atomic import write_text
from boundtrack.plot import palette

#: Points drawn per trace at most; longer traces are decimated for drawing (the data files keep every sample).
MAX_POINTS = 5000
#: The sentence shown where an interactive plot would be when plotly is not installed.
NEEDS_EXTRA = "Interactive plots need the optional extra: pip install 'boundtrack[report]' (plotly)."


@dataclass(frozen=True, slots=True)
class Link:
    """A cell or text that links to a file of the report's folder (relative ``href`` only: no network)."""

    text: str
    href: str

    def __post_init__(self) -> None:
        if "://" in self.href or self.href.startswith(("/", "javascript:", "data:")):
            raise ValueError(f"href: expected a relative path inside the report's folder, got {self.href!r}")


@dataclass(frozen=True, eq=False)
class Table:
    """Rows as mappings ``column -> value``. ``columns`` fixes the order (default: first-seen keys).

    Values are shown as: floats with ``digits`` significant digits (NaN, inf and None as ``n/a``), bools and the
    texts ``"yes"`` / ``"no"`` as ``yes`` / ``no`` (``no`` highlighted), mappings as ``key value, ...``, :class:`Link`
    as a link. A function or an object without a text of its own raises ``TypeError`` (never its repr).
    """

    rows: Sequence[Mapping[str, Any]]
    columns: Sequence[str] | None = None
    caption: str = ""
    digits: int = 4

    def __post_init__(self) -> None:
        object.__setattr__(self, "rows", tuple(dict(r) for r in self.rows))
        if self.columns is None:
            cols: dict[str, None] = {}
            for r in self.rows:
                cols.update(dict.fromkeys(r))
            object.__setattr__(self, "columns", tuple(cols))
        else:
            object.__setattr__(self, "columns", tuple(str(c) for c in self.columns))
        if not 1 <= int(self.digits) <= 17:
            raise ValueError(f"digits: must lie in [1, 17], got {self.digits}")


@dataclass(frozen=True, slots=True)
class Image:
    """A PNG file shown inline (base64) with its caption."""

    path: Path
    caption: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))


@dataclass(frozen=True, eq=False)
class Trace:
    """One line of a plot: ``x (N,)``, ``y (N,)``; ``time (N,)`` (s), if given, is shown on hover.

    ``dash`` draws it dotted (references, bounds); ``color`` defaults to the trace name's colour of
    :mod:`boundtrack.plot.palette` (a controller's, as in the PNG figures) or the next of its cycle.
    """

    name: str
    x: np.ndarray
    y: np.ndarray
    time: np.ndarray | None = None
    dash: bool = False
    color: str | None = None

    def __post_init__(self) -> None:
        x = np.asarray(self.x, dtype=float).ravel()
        y = np.asarray(self.y, dtype=float).ravel()
        if x.shape != y.shape:
            raise ValueError(f"trace {self.name!r}: x and y differ in length ({x.size} vs {y.size})")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        if self.time is not None:
            t = np.asarray(self.time, dtype=float).ravel()
            if t.shape != x.shape:
                raise ValueError(f"trace {self.name!r}: time has {t.size} samples, x has {x.size}")
            object.__setattr__(self, "time", t)


@dataclass(frozen=True, eq=False)
class Panel:
    """One axes of a plot: its y label and traces."""

    y_label: str
    traces: Sequence[Trace]

    def __post_init__(self) -> None:
        object.__setattr__(self, "traces", tuple(self.traces))


@dataclass(frozen=True, eq=False)
class Plot:
    """An interactive figure: ``panels`` stacked with a shared x axis (time series), or one panel drawn with
    ``equal_aspect`` (a path in the x-y plane, metres on both axes)."""

    title: str
    x_label: str
    panels: Sequence[Panel]
    equal_aspect: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "panels", tuple(self.panels))
        if not self.panels:
            raise ValueError(f"plot {self.title!r}: needs at least one panel")
        if self.equal_aspect and len(self.panels) != 1:
            raise ValueError(f"plot {self.title!r}: equal_aspect needs exactly one panel, got {len(self.panels)}")


@dataclass(frozen=True, eq=False)
class Section:
    """A heading with, in this order, its paragraphs (plain text), tables, interactive plots and images."""

    heading: str
    paragraphs: Sequence[str] = ()
    tables: Sequence[Table] = ()
    plots: Sequence[Plot] = ()
    images: Sequence[Image] = ()
    subsections: Sequence[Section] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        for name in ("paragraphs", "tables", "plots", "images", "subsections"):
            object.__setattr__(self, name, tuple(getattr(self, name)))


def _plotly() -> ModuleType | None:
    """plotly (with its ``graph_objects`` and ``subplots``), or None without the ``report`` extra."""
    try:
        import plotly
        import plotly.graph_objects  # noqa: F401
        import plotly.offline  # noqa: F401
        import plotly.subplots  # noqa: F401
    except ImportError:
        return None
    return plotly


def interactive_available() -> bool:
    """True when the ``report`` extra (plotly) is installed."""
    return _plotly() is not None


# --- text ----------------------------------------------------------------------------------------------------
def _esc(text: object) -> str:
    return html.escape(str(text), quote=True)


def format_cell(v: Any, digits: int = 4) -> str:
    """The escaped HTML of one table cell (see :class:`Table` for the rules)."""
    if isinstance(v, Link):
        return f'<a href="{_esc(v.href)}">{_esc(v.text)}</a>'
    if isinstance(v, (bool, np.bool_)) or (isinstance(v, str) and v in ("yes", "no")):
        return "yes" if v in (True, "yes") else '<strong class="no">no</strong>'
    if v is None:
        return "n/a"
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return _esc(f"{f:.{digits}g}") if math.isfinite(f) else "n/a"
    if isinstance(v, (int, np.integer)):
        return _esc(int(v))
    if isinstance(v, Mapping):
        return _esc(", ".join(f"{k} {_plain(x, digits)}" for k, x in v.items()))
    if isinstance(v, (list, tuple)):
        return _esc(", ".join(_plain(x, digits) for x in v))
    return _esc(_text(v))


def _plain(v: Any, digits: int) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.{digits}g}" if math.isfinite(float(v)) else "n/a"
    if isinstance(v, Mapping):
        return ", ".join(f"{k} {_plain(x, digits)}" for k, x in v.items())
    return "n/a" if v is None else _text(v)


def _text(v: Any) -> str:
    """``str(v)`` for values whose text means something to a reader; a function, a class or an object without its
    own ``__str__`` (``<... object at 0x...>``) is a bug of the caller, refused instead of printed."""
    if isinstance(v, str):
        return v
    if callable(v) or type(v).__str__ is object.__str__ and type(v).__repr__ is object.__repr__:
        raise TypeError(f"table cell: expected text, a number or a mapping of them, got {type(v).__name__}")
    return str(v)


def _slug(text: str, taken: set[str]) -> str:
    base = "".join(c if c.isalnum() else "-" for c in text.lower()).strip("-") or "section"
    base = "-".join(p for p in base.split("-") if p)
    slug, i = base, 2
    while slug in taken:
        slug, i = f"{base}-{i}", i + 1
    taken.add(slug)
    return slug


# --- pieces --------------------------------------------------------------------------------------------------
def _table_html(t: Table) -> str:
    cols = t.columns or ()
    head = "".join(f"<th>{_esc(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{format_cell(r.get(c, ''), t.digits)}</td>" for c in cols) + "</tr>"
                   for r in t.rows)
    cap = f"<caption>{_esc(t.caption)}</caption>" if t.caption else ""
    return f'<div class="table"><table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'


def _image_html(im: Image) -> str:
    try:
        data = im.path.read_bytes()
    except OSError as exc:
        raise ValueError(f"image: cannot read {im.path}: {exc.strerror or exc}") from None
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        raise ValueError(f"image: {im.path} is not a PNG file")
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    alt = im.caption or im.path.name
    cap = f"<figcaption>{_esc(im.caption)}</figcaption>" if im.caption else ""
    return f'<figure><img src="{uri}" alt="{_esc(alt)}" loading="eager">{cap}</figure>'


def _decimated(n: int) -> np.ndarray:
    """Indices that draw a trace of ``n`` points with at most :data:`MAX_POINTS` (first and last kept)."""
    if n <= MAX_POINTS:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, MAX_POINTS).round().astype(int))


def _plot_html(plotly: ModuleType, p: Plot, div_id: str) -> str:
    go = plotly.graph_objects
    rows = len(p.panels)
    fig = plotly.subplots.make_subplots(rows=rows, cols=1, shared_xaxes=True, vertical_spacing=0.05 if rows > 1
                                        else 0.0, subplot_titles=None)
    colors: dict[str, str] = {}
    shown: set[str] = set()
    for i, panel in enumerate(p.panels, start=1):
        for tr in panel.traces:
            color = tr.color or colors.setdefault(tr.name, palette.color(tr.name, len(colors)))
            idx = _decimated(tr.x.size)
            hover = f"{_esc(tr.name)}<br>{_esc(p.x_label)} %{{x:.4g}}<br>{_esc(panel.y_label)} %{{y:.4g}}"
            extra: dict[str, Any] = {}
            if tr.time is not None:
                extra["customdata"] = tr.time[idx]
                hover += "<br>t %{customdata:.2f} s"
            fig.add_trace(go.Scatter(
                x=tr.x[idx], y=tr.y[idx], mode="lines", name=tr.name, legendgroup=tr.name,
                showlegend=tr.name not in shown, line={"color": color, "width": 1.6, "dash": "dot" if tr.dash
                                                       else "solid"},
                hovertemplate=hover + "<extra></extra>", **extra), row=i, col=1)
            shown.add(tr.name)
        fig.update_yaxes(title_text=panel.y_label, row=i, col=1)
    fig.update_xaxes(title_text=p.x_label, row=rows, col=1)
    if p.equal_aspect:
        fig.update_yaxes(scaleanchor="x", scaleratio=1.0, row=1, col=1)
    height = 560 if p.equal_aspect else 140 + 200 * rows
    fig.update_layout(title={"text": p.title}, template="plotly_white", height=height, hovermode="closest",
                      margin={"l": 60, "r": 20, "t": 50, "b": 50}, legend={"orientation": "h", "y": -0.12})
    return fig.to_html(full_html=False, include_plotlyjs=False, div_id=div_id, default_height=f"{height}px",
                       config={"displaylogo": False, "responsive": True})


def _missing_plot_html(p: Plot) -> str:
    return f'<p class="missing">{_esc(p.title)}: {_esc(NEEDS_EXTRA)}</p>'


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#222;background:#fff}
main{max-width:1200px;margin:0 auto;padding:1rem 1.5rem 3rem}
h1{font-size:1.6rem}h2{font-size:1.3rem;border-bottom:1px solid #ddd;padding-bottom:.2rem;margin-top:2rem}
h3{font-size:1.1rem}p.meta{color:#666}p.missing{background:#fff6e0;border:1px solid #e8c56b;padding:.5rem}
nav ul{columns:2;font-size:.9rem}
div.table{overflow:auto;max-height:75vh;max-width:100%;margin:.8rem 0;border-bottom:1px solid #eee}
table{border-collapse:collapse;font-size:.85rem}caption{text-align:left;font-weight:600;padding:.3rem 0}
th,td{border:1px solid #ccc;padding:.25rem .5rem;text-align:left;vertical-align:top}
th{background:#f3f3f3;position:sticky;top:0}tr:nth-child(even) td{background:#fafafa}
strong.no{color:#b00020}figure{margin:1rem 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.85rem;color:#555;font-style:italic}div.plot{margin:1rem 0}
"""


def _section_html(s: Section, level: int, plotly: ModuleType | None, ids: set[str], plot_ids: list[str],
                  toc: list[tuple[int, str, str]]) -> str:
    anchor = _slug(s.heading, ids)
    toc.append((level, anchor, s.heading))
    h = min(level, 6)
    parts = [f'<section id="{anchor}"><h{h}>{_esc(s.heading)}</h{h}>']
    parts += [f"<p>{_esc(t)}</p>" for t in s.paragraphs]
    parts += [_table_html(t) for t in s.tables]
    for p in s.plots:
        if plotly is None:
            parts.append(_missing_plot_html(p))
        else:
            div_id = f"plot-{len(plot_ids) + 1}"
            plot_ids.append(div_id)
            parts.append(f'<div class="plot">{_plot_html(plotly, p, div_id)}</div>')
    parts += [_image_html(im) for im in s.images]
    parts += [_section_html(sub, level + 1, plotly, ids, plot_ids, toc) for sub in s.subsections]
    parts.append("</section>")
    return "".join(parts)


def render_html(title: str, sections: Sequence[Section], *, interactive: bool = True) -> str:
    """The whole page as a string (see the module doc). ``interactive=False`` leaves plotly out even when
    it is installed (the page then says what the interactive plots need)."""
    plotly = _plotly() if interactive else None
    ids: set[str] = set()
    plot_ids: list[str] = []
    toc: list[tuple[int, str, str]] = []
    body = "".join(_section_html(s, 2, plotly, ids, plot_ids, toc) for s in sections)
    nav = "".join(f'<li><a href="#{a}">{_esc(t)}</a></li>' for lvl, a, t in toc if lvl == 2)
    script = ""
    if plotly is not None and plot_ids:
        script = '<script type="text/javascript">' + plotly.offline.get_plotlyjs() + "</script>"
    notes = []
    if plotly is None:
        notes.append(f'<p class="missing">{_esc(NEEDS_EXTRA)}</p>')
    meta = (f'<p class="meta">Written by boundtrack {_esc(__version__)}. Self-contained: figures and scripts are '
            f"inside this file.</p>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            '<link rel="icon" href="data:,">'
            f"<title>{_esc(title)}</title><style>{_CSS}</style>{script}</head><body><main>"
            f"<h1>{_esc(title)}</h1>{meta}{''.join(notes)}<nav><ul>{nav}</ul></nav>{body}"
            "</main></body></html>\n")


def write_html_report(path: str | Path, title: str, sections: Sequence[Section], *,
                      interactive: bool = True) -> Path:
    """Write the self-contained ``report.html`` at ``path`` atomically; return its path.

    Parameters
    ----------
    path : the file to write (its folder is created).
    title : the page title and first heading.
    sections : the content, in order (:class:`Section` of tables, plots, images and sub-sections).
    interactive : draw :class:`Plot` with plotly when installed (``False``: never; the page says so).

    Raises ``ValueError`` naming an image that cannot be read or is not a PNG.
    """
    path = Path(path)
    write_text(path, render_html(title, sections, interactive=interactive))
    return path

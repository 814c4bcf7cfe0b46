"""Reports in the browser: one self-contained ``report.html`` per ``reproduce``, ``compare``, ``reach-campaign``.

:func:`write_html_report` writes the page from :class:`Section` s of tables, images and interactive plots;
:mod:`boundtrack.report.pages` builds those sections from each experiment's data. The interactive plots need
the optional extra ``boundtrack[report]`` (plotly), imported only when a page is written.
"""

from boundtrack.report.html import (
    Image,
    Link,
    Panel,
    Plot,
    Section,
    Table,
    Trace,
    interactive_available,
    render_html,
    write_html_report,
)
from boundtrack.report.pages import campaign_sections, compare_sections, reproduce_sections

__all__ = [
    "Image", "Link", "Panel", "Plot", "Section", "Table", "Trace", "campaign_sections", "compare_sections",
    "interactive_available", "render_html", "reproduce_sections", "write_html_report",
]

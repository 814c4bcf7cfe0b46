"""report.html of ``reproduce``, ``compare`` and ``reach-campaign`` opened in a real headless Chromium.

Each page must load from its file with no console error and no network request, show every PNG of its
folder (``naturalWidth`` equal to the width in the PNG's own header), and draw every interactive plot (an SVG
with a drawn line per trace). A screenshot of each page is saved in the test's tmp dir. The browser is
Debian's ``chromium`` driven by selenium through Debian's ``chromium-driver``; without them the tests skip
locally and fail under CI (``.ci/run`` installs them).
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import sys
from collections.abc import Iterator
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from matplotlib.colors import to_hex

from boundtrack.cli.main import main
from boundtrack.plot.compare import figure_bars
from boundtrack.report import Image, Link, Panel, Plot, Section, Table, Trace, render_html, write_html_report
from boundtrack.report.html import NEEDS_EXTRA, format_cell

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1280,1600")
#: Schemes a self-contained page may load from (chrome:// and chrome-untrusted:// are the browser's own UI, e.g.
#: its new-tab page, never the page's).
LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:", "chrome:", "chrome-untrusted:", "chrome-extension:",
                 "devtools:")


def _binary(name: str) -> str | None:
    return shutil.which(name) or (f"/usr/bin/{name}" if Path(f"/usr/bin/{name}").is_file() else None)


def _missing(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{reason}; CI must have it (.ci/run installs chromium and chromium-driver)")
    pytest.skip(f"{reason} (install: apt-get install chromium chromium-driver; pip install selenium)")


@pytest.fixture(scope="module")
def browser_bins() -> tuple[str, str]:
    chromium, driver = _binary("chromium"), _binary("chromedriver")
    if chromium is None or driver is None:
        _missing("Debian's chromium and chromium-driver are not installed")
    try:
        import selenium  # noqa: F401
    except ImportError:
        _missing("selenium is not installed")
    return chromium, driver  # type: ignore[return-value]


@pytest.fixture
def browser(browser_bins: tuple[str, str], tmp_path: Path) -> Iterator[Any]:
    """A fresh headless Chromium (own profile in tmp_path) logging the console and the network."""
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = browser_bins[0]
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'chromium-profile'}"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(browser_bins[1]), options=opts)
    driver.set_page_load_timeout(120)
    try:
        yield driver
    finally:
        driver.quit()


def png_width(path: Path) -> int:
    """Width in pixels from the PNG's IHDR chunk (bytes 16-20), read independently of the browser."""
    data = path.read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR", path
    return int(struct.unpack(">I", data[16:20])[0])


def open_page(driver: Any, page: Path, shot: Path) -> dict[str, Any]:
    """Load ``page``; return what the browser saw: console entries, requested URLs, images, plots, text."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(page.resolve().as_uri())
    WebDriverWait(driver, 120).until(lambda d: d.execute_script("return document.readyState") == "complete")
    seen = driver.execute_script("""
        const plots = Array.from(document.querySelectorAll('.plotly-graph-div')).map(d => ({
            svg: d.querySelectorAll('.main-svg').length,
            traces: (d.data || []).length,
            colors: (d.data || []).map(t => [t.name, (t.line || {}).color]),
            lines: Array.from(d.querySelectorAll('.scatterlayer path.js-line'))
                        .filter(p => (p.getAttribute('d') || '').length > 1).length}));
        return {images: Array.from(document.images).map(i => ({alt: i.alt, complete: i.complete,
                                                               width: i.naturalWidth})),
                plots: plots, scripts: document.scripts.length, text: document.body.innerText};
    """)
    driver.save_screenshot(str(shot))
    plots = driver.find_elements(By.CSS_SELECTOR, ".plotly-graph-div")
    if plots:  # the first interactive plot, scrolled into view
        driver.execute_script("arguments[0].scrollIntoView({block: 'start'})", plots[0])
        plots[0].screenshot(str(shot.with_name(shot.stem + "-plot.png")))
    seen["console"] = driver.get_log("browser")
    urls = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg["method"] == "Network.requestWillBeSent":
            urls.append(msg["params"]["request"]["url"])
    seen["urls"] = urls
    return seen


def assert_page_ok(seen: dict[str, Any], root: Path, pngs: list[Path], n_plots: int, shot: Path) -> None:
    """No console error, no network, every PNG of ``pngs`` shown at its width (alt: its path from ``root``),
    ``n_plots`` plots each with its SVG and one drawn line per trace, a screenshot saved."""
    errors = [e for e in seen["console"] if e["level"] == "SEVERE"]
    assert errors == [], errors
    remote = [u for u in seen["urls"] if not u.startswith(LOCAL_SCHEMES)]
    assert remote == [], f"the page asked the network for {remote[:5]}"
    assert len(seen["images"]) == len(pngs)
    widths = {p.relative_to(root).as_posix(): png_width(p) for p in pngs}
    for im in seen["images"]:
        assert im["complete"] and im["width"] > 0, im
        assert im["width"] == widths.pop(im["alt"]), im
    assert widths == {}
    assert len(seen["plots"]) == n_plots
    for p in seen["plots"]:
        assert p["svg"] >= 1 and p["traces"] >= 1 and p["lines"] == p["traces"], p
    assert shot.stat().st_size > 10_000


@pytest.fixture(scope="module")
def reproduce_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One ``reproduce`` output for the tests of its page."""
    out = tmp_path_factory.mktemp("reproduce") / "reproduce"
    assert main(["reproduce", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def compare_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One small ``compare --quick`` output (2 scenarios, 2 controllers, arc, no disturbance)."""
    out = tmp_path_factory.mktemp("compare") / "compare"
    rc = main(["compare", "--quick", "--scenarios", "paper-4.1-line-circle", "random-01", "--controllers",
               "boundtrack", "kanayama-clip", "--plant", "arc", "--disturbance", "none", "--out", str(out)])
    assert rc == 0
    return out


def test_reproduce_report_html_in_chromium(browser: Any, tmp_path: Path, reproduce_out: Path) -> None:
    out = reproduce_out
    claims = json.loads((out / "claims.json").read_text())
    runs = [d for d in out.iterdir() if (d / "summary.json").is_file()]
    pngs = sorted(out.glob("*.png")) + sorted(p for d in runs for p in d.glob("*.png"))
    shot = tmp_path / "reproduce.png"
    seen = open_page(browser, out / "report.html", shot)
    # Two interactive plots (path; V, W, error) per paper scenario, all plants on each.
    scenarios = {json.loads((d / "summary.json").read_text())["name"].removesuffix("-pioneer") for d in runs}
    assert_page_ok(seen, out, pngs, 2 * len(scenarios), shot)
    for c in claims:
        assert c["claim"] in seen["text"]


def test_compare_report_html_in_chromium(browser: Any, tmp_path: Path, compare_out: Path) -> None:
    out = compare_out
    shot = tmp_path / "compare.png"
    seen = open_page(browser, out / "report.html", shot)
    assert_page_ok(seen, out, sorted((out / "figures").glob("*.png")), 2, shot)
    # Each paths plot: the reference, the two controllers and the optimum's path (solved in --quick).
    assert [p["traces"] for p in seen["plots"]] == [4, 4]
    for name in ("paper-4.1-line-circle", "random-01", "kanayama-clip"):
        assert name in seen["text"]
    # One colour per controller: the interactive plot's lines have the colours of the PNG figures' bars.
    bars = figure_bars(["g"], {c: [1.0] for c in ("boundtrack", "kanayama-clip")}, ylabel="IAE", log=True)
    png = {c.get_label(): to_hex(c.patches[0].get_facecolor()) for c in bars.axes[0].containers}
    for plot in seen["plots"]:
        drawn = {name: color for name, color in plot["colors"] if name in png}
        assert drawn == png, (drawn, png)


#: A laptop's browser window (the most common screen size below full HD).
LAPTOP = (1366, 768)


def _laptop_view(driver: Any, page: Path, shot: Path) -> dict[str, Any]:
    """Load ``page`` in a 1366 x 768 window; screenshots of its top and of its last table; what a reader sees."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver.set_window_size(*LAPTOP)
    driver.get(page.resolve().as_uri())
    WebDriverWait(driver, 120).until(lambda d: d.execute_script("return document.readyState") == "complete")
    seen = driver.execute_script("""
        const inner = window.innerWidth;
        return {scroll: document.documentElement.scrollWidth, inner: inner, text: document.body.innerText,
                tables: Array.from(document.querySelectorAll('div.table')).map(t => ({
                    right: t.getBoundingClientRect().right, wide: t.scrollWidth > t.clientWidth,
                    scrolls: ['auto', 'scroll'].includes(getComputedStyle(t).overflowX)}))};
    """)
    driver.save_screenshot(str(shot))
    driver.execute_script("const t = document.querySelectorAll('div.table'); t[t.length - 1].scrollIntoView()")
    driver.save_screenshot(str(shot.with_name(shot.stem + "-last-table.png")))
    return seen


def test_reports_read_well_in_a_laptop_window(browser: Any, tmp_path: Path, reproduce_out: Path,
                                              compare_out: Path) -> None:
    for name, out in (("reproduce", reproduce_out), ("compare", compare_out)):
        shot = tmp_path / f"{name}-laptop.png"
        seen = _laptop_view(browser, out / "report.html", shot)
        assert seen["inner"] == LAPTOP[0]
        # Nothing runs off the right edge: the page has no horizontal scroll, and a table wider than the page
        # scrolls inside its own box.
        assert seen["scroll"] <= seen["inner"], (name, seen["scroll"], seen["inner"])
        assert seen["tables"] and all(t["right"] <= seen["inner"] and t["scrolls"] for t in seen["tables"])
        # Text a person can read: no Python object shown by its repr.
        for raw in ("<function", "object at 0x", "<locals>", "Claim(", "Outcome("):
            assert raw not in seen["text"], (name, raw)
        assert shot.stat().st_size > 10_000
    text = _laptop_view(browser, reproduce_out / "report.html", tmp_path / "again.png")["text"]
    assert "claims take their expected value from the paper" in text
    assert "expected value from" in text and "prototype" in text


def test_iae_bars_show_the_winner_and_keep_the_legend_off_the_bars() -> None:
    # The IAE of one quick-comparison group (m s): the winner is 14x below the worst.
    iae = {"boundtrack-paper": [13.0], "boundtrack": [1.07], "fixed-clipped": [15.2], "kanayama-clip": [6.6],
           "kanayama-scale": [5.9], "mpc": [8.5], "pure-pursuit": [11.4], "fixed": [1.6]}
    fig = figure_bars(["random-01"], iae, ylabel="IAE (m s)", log=True)
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    low = min(v[0] for v in iae.values())
    # On the log axis the winner's bar is drawn from the axis' bottom to its value: a visible share of the axis.
    assert lo < low and np.log10(low / lo) >= 0.15 * np.log10(hi / lo), (lo, hi)
    assert hi > max(v[0] for v in iae.values())
    fig.canvas.draw()  # the Agg canvas of Figure: the artists' extents in pixels
    legend = ax.get_legend().get_window_extent()
    assert legend.x0 >= ax.get_window_extent().x1  # beside the axes, not on the bars
    assert legend.x1 <= fig.bbox.x1 and legend.y0 >= fig.bbox.y0  # and inside the figure
    bars = [p.get_window_extent() for c in ax.containers for p in c.patches]
    assert not any(legend.overlaps(b) for b in bars)


def test_campaign_report_html_in_chromium(browser: Any, tmp_path: Path, capsys) -> None:
    out = tmp_path / "campaign"
    rc = main(["reach-campaign", "--episodes", "2", "--time-limit", "10", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    shot = tmp_path / "campaign.png"
    seen = open_page(browser, out / "report.html", shot)
    assert_page_ok(seen, out, [out / "distance.png"], 1, shot)
    assert seen["plots"][0]["traces"] == 2  # one distance trace per episode
    assert "success_rate" in seen["text"]


def _png(path: Path) -> Path:
    import matplotlib.figure

    fig = matplotlib.figure.Figure(figsize=(3, 2), dpi=50)
    fig.add_subplot().plot([0, 1], [1, 0])
    fig.savefig(path)
    return path


HOSTILE = '<script>window.pwned = 1</script><img src="https://example.invalid/x.png">&amp;'


def test_page_without_plotly_keeps_tables_and_figures_and_escapes_text(browser: Any, tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "plotly", None)  # as without the report extra: `import plotly` fails
    png = _png(tmp_path / "fig.png")
    t = np.linspace(0.0, 1.0, 11)
    page = write_html_report(tmp_path / "report.html", f"title {HOSTILE}", [Section(
        f"heading {HOSTILE}", paragraphs=[HOSTILE],
        tables=[Table([{"cell": HOSTILE, HOSTILE: 1.5}], caption=HOSTILE)],
        plots=[Plot("a series", "t [s]", [Panel("y", [Trace(HOSTILE, t, t)])])],
        images=[Image(png, "fig.png")])])
    seen = open_page(browser, page, tmp_path / "no-plotly.png")
    assert_page_ok(seen, tmp_path, [png], 0, tmp_path / "no-plotly.png")
    assert seen["scripts"] == 0  # no script at all: neither plotly nor any injected one
    assert browser.execute_script("return window.pwned === undefined")
    assert seen["text"].count("<script>window.pwned = 1</script>") >= 4  # shown as text, not run
    assert NEEDS_EXTRA in seen["text"]


# --- without a browser ---------------------------------------------------------------------------------------
def test_cells_are_formatted_and_escaped() -> None:
    assert format_cell(float("nan")) == "n/a" and format_cell(None) == "n/a" and format_cell(np.inf) == "n/a"
    assert format_cell(0.123456789) == "0.1235" and format_cell(np.float64(2.0), 3) == "2"
    assert format_cell(True) == "yes" and "no" in format_cell(False)
    assert format_cell({"interior": 3, "v_bound": 2}) == "interior 3, v_bound 2"
    assert format_cell("<b>&") == "&lt;b&gt;&amp;"
    assert format_cell(Link("a<b", "run/summary.json")) == '<a href="run/summary.json">a&lt;b</a>'
    assert format_cell("no") == format_cell(False) and format_cell("yes") == "yes"
    # A raw object never reaches the page as its repr (``<function ... at 0x...>``): the caller's bug is refused.
    for raw in (len, lambda: 0, object(), {"measure": print}, [object()]):
        with pytest.raises(TypeError, match="table cell: expected text"):
            format_cell(raw)


class _Parsed(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: set[str] = set()
        self.data: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.add(tag)

    def handle_data(self, data: str) -> None:
        self.data.append(data)


#: Every element the renderer writes (without plotly); any other one would have come from the text.
PAGE_TAGS = {"html", "head", "meta", "link", "title", "style", "body", "main", "h1", "h2", "p", "nav", "ul", "li",
             "a", "section", "div", "table", "caption", "thead", "tbody", "tr", "th", "td"}


#: Text rich in markup: tags, entities, quotes, comments; and any Unicode text (no lone surrogates).
MARKUP_TEXT = st.one_of(
    st.lists(st.sampled_from(["<", ">", "&", '"', "'", "/", "=", ";", "#", "!--", "b", "script", "img", "amp",
                              "lt", "x3c", " ", "\n", "é"]), min_size=1, max_size=12).map("".join),
    st.text(st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=40),
)


@given(MARKUP_TEXT)
def test_any_text_reaches_the_page_as_text(text: str) -> None:
    page = render_html(text, [Section(text, paragraphs=[text], tables=[Table([{text: text}], caption=text)])],
                       interactive=False)
    parsed = _Parsed()
    parsed.feed(page)
    parsed.close()
    assert parsed.tags <= PAGE_TAGS
    # title, h1, nav entry, h2, paragraph, caption, column header, cell: each holds the text whole.
    assert sum(d == text for d in parsed.data) >= 8


@pytest.mark.parametrize("href", ["https://example.org/x", "/etc/passwd", "javascript:alert(1)", "data:,x"])
def test_links_stay_inside_the_report_folder(href: str) -> None:
    with pytest.raises(ValueError, match="href"):
        Link("x", href)


def test_bad_inputs_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="trace 'a': x and y differ"):
        Trace("a", [0, 1], [0])
    with pytest.raises(ValueError, match="equal_aspect needs exactly one panel"):
        Plot("p", "x", [Panel("y", []), Panel("z", [])], equal_aspect=True)
    (tmp_path / "x.png").write_text("not a png")
    with pytest.raises(ValueError, match="is not a PNG"):
        render_html("t", [Section("s", images=[Image(tmp_path / "x.png")])])
    with pytest.raises(ValueError, match="cannot read"):
        render_html("t", [Section("s", images=[Image(tmp_path / "missing.png")])])


def test_long_traces_are_decimated_for_drawing_only() -> None:
    from boundtrack.report.html import MAX_POINTS, _decimated

    for n in (1, MAX_POINTS, MAX_POINTS + 1, 3 * MAX_POINTS + 7):
        idx = _decimated(n)
        assert idx.size == min(n, MAX_POINTS) and idx[0] == 0 and idx[-1] == n - 1
        assert np.all(np.diff(idx) > 0)

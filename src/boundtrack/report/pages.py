"""The sections of the three browser reports, built from the data each experiment already holds.

``reproduce`` (claims, runs, figures), ``compare`` (verdict, rows, paths) and ``reach-campaign`` (aggregate,
episodes, distance traces) each pass what they have to one function here and the result to
:func:`boundtrack.report.html.write_html_report`. The builders read mappings and duck-typed objects
(``name``, ``reference``), so a new field of a summary or a verdict appears in the page without an edit here.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack.plot.palette import BOUND_COLOR, REFERENCE_COLOR, RUN_REFERENCE_COLOR
from boundtrack.report.html import Image, Link, Panel, Plot, Section, Table, Trace
from boundtrack.sim.loop import RunResult

#: Columns of the reproduce runs table, taken from each run's summary.json when present, and their headings.
RUN_COLUMNS: dict[str, str] = {
    "samples": "samples", "cost": "cost C", "max_abs_v": "max |V| [m/s]", "max_abs_w": "max |W| [rad/s]",
    "violations": "violations", "error_after_convergence_max": "error after convergence, max [m]",
    "convergence_time": "convergence [s]", "convergence_ratio": "convergence / fastest possible",
    "status_counts": "statuses",
}


def _pngs(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.png")) if folder.is_dir() else []


def _mapping_section(heading: str, data: Mapping[str, Any], paragraphs: Sequence[str] = ()) -> Section:
    """A key/value table of the scalar entries and one table per list of mappings (e.g. the lost groups)."""
    scalars = [{"field": k, "value": v} for k, v in data.items()
               if not (isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v))]
    tables = [Table(scalars)] if scalars else []
    tables += [Table(v, caption=k) for k, v in data.items()
               if isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v)]
    return Section(heading, paragraphs=paragraphs, tables=tables)


def _limits(run: RunResult, summary: Mapping[str, Any]) -> tuple[float, float] | None:
    lim = run.limits  # a RunResult carries the limits it is judged against
    return None if lim is None else (float(lim.v_max), float(lim.w_max))


def run_plots(runs: Sequence[tuple[str, RunResult]], limits: tuple[float, float] | None, title: str
              ) -> list[Plot]:
    """The path (reference dotted, each labelled run solid) and the time series V, W (sent, with the bounds
    dotted) and the tracking error of runs along the same reference."""
    first = runs[0][1]
    t_ref = first["t"]
    path = [Trace("reference", first["x_ref"], first["y_ref"], time=t_ref, dash=True, color=RUN_REFERENCE_COLOR)]
    path += [Trace(label, r["x"], r["y"], time=r["t"]) for label, r in runs]
    v = [Trace(label, r["t"], r["v"]) for label, r in runs]
    w = [Trace(label, r["t"], r["w"]) for label, r in runs]
    if limits is not None:
        span = np.array([t_ref[0], t_ref[-1]])
        for sign in (1.0, -1.0):
            v.append(Trace("bound", span, sign * limits[0] * np.ones(2), dash=True, color=BOUND_COLOR))
            w.append(Trace("bound", span, sign * limits[1] * np.ones(2), dash=True, color=BOUND_COLOR))
    err = [Trace(label, r["t"], r["error"]) for label, r in runs]
    return [Plot(f"{title}: path", "x [m]", [Panel("y [m]", path)], equal_aspect=True),
            Plot(f"{title}: commands sent and tracking error", "t [s]",
                 [Panel("V [m/s]", v), Panel("W [rad/s]", w), Panel("error [m]", err)])]


# --- reproduce -----------------------------------------------------------------------------------------------
def reproduce_sections(out: str | Path, runs: Mapping[tuple[str, str], tuple[RunResult, Mapping[str, Any]]],
                       claims: Sequence[Mapping[str, Any]], *, figures: bool = True,
                       summary: Sequence[str] = ()) -> list[Section]:
    """Claims, every run, the comparison figures at the top of ``out``, and per scenario its interactive path
    and time series (all plants on one plot) with the run folders' figures.

    ``runs`` maps ``(scenario, plant)`` to ``(run, summary)``; ``claims`` are the claims table's rows, each a
    mapping of column to text or number (:meth:`boundtrack.experiments.claims.Outcome.row`); ``summary`` are
    the paragraphs shown above them (the counts, what the columns mean).
    """
    out = Path(out)
    rows = [dict(c) for c in claims]
    sections = [Section("The paper's claims beside our numbers", paragraphs=list(summary), tables=[Table(rows)])]
    run_rows = []
    for (_, plant), (run, s) in runs.items():
        row: dict[str, Any] = {"run": Link(run.name, f"{run.name}/summary.json"), "plant": plant}
        row.update({label: s[k] for k, label in RUN_COLUMNS.items() if k in s})
        run_rows.append(row)
    sections.append(Section("Every run", paragraphs=["Each run's folder holds timeseries.csv, summary.json and "
                                                     "its figures."], tables=[Table(run_rows)]))
    if figures:
        sections.append(Section("Figures", images=[Image(p, p.name) for p in _pngs(out)]))
    by_name: dict[str, list[tuple[str, RunResult, Mapping[str, Any]]]] = defaultdict(list)
    for (name, plant), (run, s) in runs.items():
        by_name[name].append((plant, run, s))
    subs = []
    for name, group in by_name.items():
        plots = run_plots([(f"{plant} plant", run) for plant, run, _ in group], _limits(group[0][1], group[0][2]),
                          name)
        images = [Image(p, f"{run.name}/{p.name}") for _, run, _ in group for p in _pngs(out / run.name)] \
            if figures else []
        subs.append(Section(name, plots=plots, images=images))
    sections.append(Section("Runs, interactive", paragraphs=["Zoom with the mouse (drag a box, double-click to "
                                                             "reset); hover for values and the time."],
                            subsections=subs))
    return sections


# --- compare -------------------------------------------------------------------------------------------------
def compare_sections(folder: str | Path, rows: Sequence[Mapping[str, Any]], verdict: Mapping[str, Any],
                     compute: Mapping[str, Mapping[str, float]], scenarios: Sequence[Any],
                     paths: Mapping[str, Mapping[str, np.ndarray]]) -> list[Section]:
    """Verdict, compute, IAE per scenario x controller for each plant x disturbance, paths of every
    controller per scenario (interactive, and the PNG of ``folder/figures``), and every row.

    ``scenarios`` have ``name``, ``description`` and ``reference`` (a :class:`~boundtrack.core.reference.
    Reference`); ``paths[scenario][controller]`` is the robot's path, shape (N, 2), m.
    """
    folder = Path(folder)
    sections = [_mapping_section(f"Verdict: {k}", v) for k, v in verdict.items() if isinstance(v, Mapping)]
    sections.append(Section("Compute per sample (all runs pooled)",
                            tables=[Table([{"controller": c, **v} for c, v in compute.items()])]))
    iae: dict[tuple[str, str], dict[str, dict[str, Any]]] = defaultdict(dict)
    for r in rows:
        iae[(str(r["plant"]), str(r["disturbance"]))].setdefault(str(r["scenario"]), {})[str(r["controller"])] = \
            r["iae"]
    sections += [Section(f"IAE (m s), {plant} plant, disturbance {dist}",
                         tables=[Table([{"scenario": sc, **vals} for sc, vals in table.items()])])
                 for (plant, dist), table in iae.items()]
    figs = folder / "figures"
    subs = []
    for sc in scenarios:
        ref = sc.reference
        # The comparison's paths as in its PNG figures (plot.compare): black reference, each controller's colour.
        traces = [Trace("reference", ref.xy[:, 0], ref.xy[:, 1], time=ref.t, dash=True, color=REFERENCE_COLOR)]
        for ctl, xy in paths.get(sc.name, {}).items():
            xy = np.asarray(xy, dtype=float)
            traces.append(Trace(ctl, xy[:, 0], xy[:, 1], time=ref.sample_time * np.arange(len(xy))))
        png = figs / f"paths-{sc.name}.png"
        subs.append(Section(sc.name, paragraphs=[str(getattr(sc, "description", ""))],
                            plots=[Plot(f"{sc.name}: paths", "x [m]", [Panel("y [m]", traces)], equal_aspect=True)],
                            images=[Image(png, f"figures/{png.name}")] if png.is_file() else []))
    sections.append(Section("Paths of every controller", subsections=subs))
    others = [p for p in _pngs(figs) if not p.name.startswith("paths-")]
    if others:
        sections.append(Section("Figures", images=[Image(p, f"figures/{p.name}") for p in others]))
    sections.append(Section("Every run", tables=[Table(rows)]))
    return sections


# --- reach-campaign ------------------------------------------------------------------------------------------
def campaign_sections(folder: str | Path, episodes: Sequence[Mapping[str, Any]], aggregate: Mapping[str, Any],
                      traces: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[Section]:
    """Aggregate statistics, the distance to the person against time of every episode (interactive, and
    ``folder/distance.png``), and one row per episode."""
    folder = Path(folder)
    dist = [Trace(f"episode {e.get('episode', i)}", t, d) for i, (e, (t, d)) in enumerate(zip(episodes, traces,
                                                                                             strict=True))]
    png = folder / "distance.png"
    return [
        _mapping_section("Aggregate", aggregate),
        Section("Distance to the person", plots=[Plot("distance to the person against time", "t [s]",
                                                      [Panel("distance [m]", dist)])],
                images=[Image(png, png.name)] if png.is_file() else []),
        Section("Every episode", tables=[Table(episodes)]),
    ]

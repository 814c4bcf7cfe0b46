"""``boundtrack reproduce``: every experiment of Sections 4.1-4.4, the paper's figures, and a report.

The report (``report.md``, ``report.html``) puts each claim (the table of :mod:`boundtrack.experiments.claims`)
beside the number measured here, with its source, where its expected value comes from (the paper, a derivation
from its equations, a calibration, the project's prototype), the accepted interval and why, and counts the
claims of each origin apart: only the paper's own count as independent. The whole ``out`` folder is staged
beside itself and replaces the previous one only when complete (docs/claims.md, "Outputs").
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

from boundtrack._version import __version__
from boundtrack.experiments.claims import ORIGINS, Outcome, cell, evaluate, tally
from boundtrack.experiments.run import execute, write_run
from boundtrack.io.atomic import staged_dir, write_json, write_text
from boundtrack.report import reproduce_sections, write_html_report
from boundtrack.sim.loop import RunResult
from boundtrack.spec import PAPER_SCENARIOS, RunSpec, load_spec, with_changes

T = TypeVar("T")
Progress = Callable[[Iterable[T], str], Iterable[T]]


def _plain(items: Iterable[T], label: str) -> Iterable[T]:
    return items


def paper_scenario(name: str, plant: str) -> RunSpec:
    """The shipped scenario ``name`` on ``plant``; other plants than the scenario's get a ``-<plant>`` suffix."""
    spec = load_spec(name)
    if plant != spec.plant.kind:
        spec = with_changes(spec, {("plant", "kind"): plant, ("name",): f"{name}-{plant}"})
    return spec


def reproduce(out: str | Path, *, progress: Progress = _plain, figures: bool = True,
              plants: tuple[str, ...] = ("arc", "pioneer")) -> tuple[Path, list[Outcome]]:
    """Run the six paper scenarios on each plant of ``plants``; write them, figures and ``report.md`` to ``out``.

    ``out`` is replaced whole when everything is written (nothing of it changes if this raises or is
    interrupted). Returns the report's path and the claims measured (:func:`boundtrack.experiments.claims.evaluate`).
    """
    final = Path(out)
    jobs = [(name, plant) for plant in plants for name in PAPER_SCENARIOS]
    with staged_dir(final) as out:
        runs: dict[tuple[str, str], tuple[RunResult, dict[str, Any]]] = {}
        for name, plant in progress(jobs, "reproduce"):
            run, summary = execute(paper_scenario(name, plant))
            runs[(name, plant)] = (run, summary)
            write_run(out, run, summary, figures=figures)
        if figures:
            _comparison_figures(out, runs)
        claims = evaluate({k: v[0] for k, v in runs.items()})
        _write_report(out, runs, claims, plants, figures)
    return final / "report.md", claims


def _fmt(x: float | None, nd: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{nd}f}"


def _comparison_figures(out: Path, runs: dict[tuple[str, str], tuple[RunResult, dict[str, Any]]]) -> None:
    """Figs. 12, 13, 14 and 9 vs 11."""
    from boundtrack.plot import runs as plots
    from boundtrack.plot import save

    fixed, nlp = runs[("paper-4.4-fixed", "arc")][0], runs[("paper-4.4-nlp", "arc")][0]
    d1, d2 = runs[("paper-4.2-disturbance", "arc")][0], runs[("paper-4.3-disturbance-T0-0.05", "arc")][0]
    tasks: list[tuple[Callable[..., Any], tuple[Any, ...], Path]] = [
        (plots.figure_paths_compared, ([fixed, nlp], ["fixed gains (kv = kw = 0.94)", "NLP gains"],
                                       "Fig. 12: paths, fixed vs NLP gains"), out / "fig12_paths.png"),
        (plots.figure_commands_compared, ([fixed, nlp], ["fixed gains", "NLP gains"], 0.5, 0.45,
                                          "Fig. 13: control actions"), out / "fig13_commands.png"),
        (plots.figure_gains, (nlp, "Fig. 14: controller parameters (NLP)"), out / "fig14_gains.png"),
        (plots.figure_errors_compared, ([d1, d2], ["T0 = 0.1 s", "T0 = 0.05 s"],
                                        "Figs. 9 vs 11: error under the Eq. 26 disturbance"),
         out / "fig9_11_T0_effect.png"),
    ]
    for figure, args, path in tasks:
        save(figure(*args), path)


def claims_preamble() -> list[str]:
    """What the report says about the claims table: what each origin of an expected value means."""
    return ["Each claim says where its expected value comes from: "
            + "; ".join(f"{o}: {text}" for o, text in ORIGINS.items()) + ". "
            "The accepted interval is as tight as the source's own precision allows; the reason is in the table. "
            "The table and its tolerances are documented in docs/claims.md."]


def _write_report(out: Path, runs: dict[tuple[str, str], tuple[RunResult, dict[str, Any]]], claims: list[Outcome],
                  plants: tuple[str, ...], figures: bool) -> None:
    count = tally(claims)
    failed = [c for c in claims if not c.holds]
    lines = [
        "# boundtrack: reproduction of Serrano et al., Sections 4.1-4.4",
        "",
        f"boundtrack {__version__}. Each run's folder holds `timeseries.csv`, `summary.json` and its figures.",
        "",
        "## The paper's claims beside our numbers",
        "",
        f"**{count}.**",
        "",
        *claims_preamble(),
        "",
    ]
    if failed:
        lines += ["Not reproduced: " + "; ".join(f"`{c.claim.key}` ({c.claim.claim}: ours {c.ours}, accepted "
                                                 f"{c.claim.accepted})" for c in failed) + ".", ""]
    rows = [c.row() for c in claims]
    cols = list(rows[0]) if rows else []
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(r[k]) if not (k == "reproduced" and r[k] == "no") else "**no**" for k in cols)
              + " |" for r in rows]
    lines += ["", "## Every run", "",
              "| run | plant | samples | cost C | max abs V | max abs W | violations | error after conv. max [m] "
              "| convergence [s] | ratio to bound | statuses |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (_, plant), (run, s) in runs.items():
        lines.append(
            f"| [{run.name}]({run.name}/summary.json) | {plant} | {s['samples']} | {s['cost']:.3f} "
            f"| {s['max_abs_v']:.3f} | {s['max_abs_w']:.3f} | {s['violations']} "
            f"| {s['error_after_convergence_max']:.4f} "
            f"| {_fmt(s['convergence_time'], 1)} | {_fmt(s['convergence_ratio'], 2)} | "
            + ", ".join(f"{k} {v}" for k, v in s["status_counts"].items()) + " |")
    if figures:
        lines += ["", "## Figures", ""]
        for fig, cap in (("fig12_paths.png", "Fig. 12: paths with fixed and NLP gains (Sec. 4.4)"),
                         ("fig13_commands.png", "Fig. 13: control actions, fixed (a) and NLP (b)"),
                         ("fig14_gains.png", "Fig. 14: gains chosen by the NLP"),
                         ("fig9_11_T0_effect.png", "Figs. 9 and 11: error under Eq. 26 at T0 = 0.1 and 0.05 s")):
            lines += [f"![{cap}]({fig})", "", f"*{cap}*", ""]
        for name in PAPER_SCENARIOS:
            lines += [f"### {name}", "", f"![path]({name}/path.png) ![commands]({name}/commands.png)",
                      f"![errors]({name}/errors.png) ![gains]({name}/gains.png)", ""]
    write_text(out / "report.md", "\n".join(lines) + "\n")
    write_json(out / "claims.json", [c.as_dict() for c in claims])
    write_html_report(out / "report.html", "boundtrack: reproduction of Serrano et al., Sections 4.1-4.4",
                      reproduce_sections(out, runs, [c.row() for c in claims], figures=figures,
                                         summary=[f"{count}.", *claims_preamble()]))

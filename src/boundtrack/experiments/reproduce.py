"""``boundtrack reproduce``: every experiment of Sections 4.1-4.4, the paper's figures, and a report.

The report (``report.md``) puts each claim of the paper beside the number measured here, with the source
(section, figure, table) and the tolerance used to call it reproduced.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from boundtrack._version import __version__
from boundtrack.experiments.run import execute, write_run
from boundtrack.io.atomic import write_json, write_text
from boundtrack.io.scenarios import PAPER_SCENARIOS, load_scenario
from boundtrack.sim.loop import RunResult
from boundtrack.sim.metrics import first_time_at_bound

T = TypeVar("T")
Progress = Callable[[Iterable[T], str], Iterable[T]]

# Source: paper, Table I.
PAPER_C1 = 72.165
PAPER_C2 = 61.583


@dataclass(frozen=True)
class Claim:
    """One line of the report: a claim of the paper, its source, what we measured and whether it holds."""

    claim: str
    source: str
    paper: str
    ours: str
    holds: bool


def _plain(items: Iterable[T], label: str) -> Iterable[T]:
    return items


def reproduce(out: str | Path, *, progress: Progress = _plain, figures: bool = True,
              plants: tuple[str, ...] = ("arc", "pioneer"), workers: int | None = None) -> tuple[Path, list[Claim]]:
    """Run the six paper scenarios on each plant of ``plants`` into ``out``; write figures and ``report.md``.

    ``arc`` runs keep the scenario names; other plants' runs get a ``-<plant>`` suffix. The runs are simulated
    here, one after the other (about 0.1 s each); with ``figures`` their folders and figures, which take most
    of the time, are written by ``workers`` processes (default: one per available core; 1 writes them here)
    while the next runs are simulated. The files are the same whatever the number of workers. The workers are
    started by ``multiprocessing`` (forkserver or spawn), so a script that calls this with ``workers > 1`` needs
    the usual ``if __name__ == "__main__":`` guard; ``workers=1`` needs none.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(name, plant) for plant in plants for name in PAPER_SCENARIOS]
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    pool = _pool(min(workers, len(jobs))) if figures and workers > 1 else None
    runs: dict[tuple[str, str], tuple[RunResult, dict[str, Any]]] = {}
    restore = _exit_on_sigterm() if pool is not None else None
    try:
        pending: list[Future[Any]] = []
        for name, plant in (jobs if pool is not None else progress(jobs, "reproduce")):
            scn = load_scenario(name)
            if plant != scn.plant["kind"]:
                scn = scn.with_section("plant", kind=plant).replace(name=f"{name}-{plant}")
            run, summary = execute(scn)
            runs[(name, plant)] = (run, summary)
            if pool is None:
                write_run(out, run, summary, scn, figures=figures)
            else:
                pending.append(pool.submit(write_run, out, run, summary, scn, figures=figures))
        if figures:
            pending += _comparison_figures(out, runs, pool)
        for fut in progress(pending, "reproduce") if pending else ():
            fut.result()
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)  # the workers finish their figure and exit
        if restore is not None:
            restore()
    claims = _claims(runs, plants)
    _write_report(out, runs, claims, plants, figures)
    return out / "report.md", claims


def _exit_on_sigterm() -> Callable[[], None] | None:
    """While the workers run, SIGTERM (if it still has its default action) raises SystemExit(143), so that
    the pool is shut down rather than orphaned; returns the function that restores the default."""
    import threading

    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return None

    def stop(signum: int, frame: Any) -> None:
        raise SystemExit(128 + signum)

    def restore() -> None:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)

    signal.signal(signal.SIGTERM, stop)
    return restore


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which cancels what is left and stops them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool(workers: int) -> ProcessPoolExecutor:
    """Worker processes for the figures: forked from a fresh server that has imported the plotting modules
    once (``forkserver``; ``spawn`` where there is none), never from this possibly multi-threaded process."""
    ctx: Any
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["boundtrack.experiments.run", "boundtrack.plot.runs"])
    else:
        ctx = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(workers, mp_context=ctx, initializer=_ignore_sigint)


def _draw(figure: Callable[..., Any], args: tuple[Any, ...], path: Path) -> None:
    """Build ``figure(*args)`` and save it as ``path`` (a task of the figure workers)."""
    from boundtrack.plot import save

    save(figure(*args), path)


def _fmt(x: float | None, nd: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{nd}f}"


def _square_side_errors(run: RunResult) -> float:
    """Largest error at the end of each side (just before a corner) after the first lap, m."""
    ref = run.reference
    th = ref.theta
    corners = np.flatnonzero(np.abs(np.diff(th)) > 1.0) + 1
    lap = len(ref) // 2
    ends = [k - 1 for k in corners if k - 1 >= lap]
    ends.append(len(run) - 1)
    return float(np.max(run["error"][ends]))


def _claims(runs: dict[tuple[str, str], tuple[RunResult, dict[str, Any]]], plants: tuple[str, ...]) -> list[Claim]:
    s = {k: v[1] for k, v in runs.items()}
    r = {k: v[0] for k, v in runs.items()}
    cl: list[Claim] = []
    nlp = [n for n in PAPER_SCENARIOS if n != "paper-4.4-fixed"]
    for plant in plants:
        worst_v = max(s[(n, plant)]["max_abs_v"] for n in nlp)
        worst_w = max(s[(n, plant)]["max_abs_w"] for n in nlp)
        viol = sum(s[(n, plant)]["violations"] for n in nlp)
        cl.append(Claim(f"NLP controller: |V| <= 0.5, |W| <= 0.45 at every sample of 4.1-4.4 ({plant} plant)",
                        "Secs. 4.1-4.4, Figs. 5a, 8a, 10, 13b", "never exceeded",
                        f"max |V| = {worst_v:.4f}, max |W| = {worst_w:.4f}, {viol} violations", viol == 0))
    free = all(set(s[(n, "arc")]["status_counts"]) <= {"interior", "v_bound"}
               for n in ("paper-4.1-line-circle", "paper-4.4-nlp"))
    counts = {n: s[(n, "arc")]["status_counts"] for n in ("paper-4.1-line-circle", "paper-4.4-nlp")}
    cl.append(Claim("No saturation needed in 4.1 and 4.4: every sample's optimum is feasible",
                    "Secs. 4.1, 4.4; SPEC §3", "no saturation", f"statuses {counts}", free))
    c1 = s[("paper-4.4-fixed", "arc")]["cost"]
    c2 = s[("paper-4.4-nlp", "arc")]["cost"]
    cl.append(Claim("Table I C1 (fixed gains kv = kw = 0.94)", "Table I", f"{PAPER_C1}",
                    f"{c1:.3f} ({100 * (c1 - PAPER_C1) / PAPER_C1:+.1f} %)", abs(c1 - PAPER_C1) / PAPER_C1 < 0.03))
    cl.append(Claim("Table I C2 (NLP gains)", "Table I", f"{PAPER_C2}",
                    f"{c2:.3f} ({100 * (c2 - PAPER_C2) / PAPER_C2:+.1f} %)", abs(c2 - PAPER_C2) / PAPER_C2 < 0.01))
    cl.append(Claim("C2/C1: the NLP controller needs less effort", "Sec. 4.4, Table I",
                    f"{PAPER_C2 / PAPER_C1:.3f}", f"{c2 / c1:.3f}", c2 / c1 < 0.9))
    run44 = r[("paper-4.4-nlp", "arc")]
    t_at = first_time_at_bound(run44, 0.5)
    kv0 = float(run44["kv"][0])
    k_end = int(round(t_at / run44.sample_time))
    kv_end = float(run44["kv"][min(k_end, len(run44) - 1)])
    cl.append(Claim("4.4: V at Vmax at the start while kv falls from ~0.99 to 0.92", "Figs. 13b, 14; SPEC §5",
                    "~8.7 s, 0.99 -> 0.92", f"{t_at:.1f} s, {kv0:.3f} -> {kv_end:.3f}",
                    abs(t_at - 8.7) <= 0.5 and abs(kv0 - 0.99) < 0.01 and abs(kv_end - 0.92) < 1e-6))
    sf = s[("paper-4.4-fixed", "arc")]
    cl.append(Claim("Fixed gains saturate: commands beyond the bounds at the start", "Fig. 13a; SPEC §5",
                    "V ~1.7 m/s, |W| ~0.83 rad/s",
                    f"V = {sf['max_abs_v']:.3f} m/s, |W| = {sf['max_abs_w']:.3f} rad/s, "
                    f"{sf['violations']} samples out",
                    sf["max_abs_v"] > 0.5 and sf["max_abs_w"] > 0.45))
    for plant in ("arc", "pioneer"):
        if plant not in plants:
            continue
        e = [s[(n, plant)]["error_after_convergence_max"] for n in ("paper-4.1-line-circle", "paper-4.4-nlp")]
        cl.append(Claim(f"Tracking error after convergence < 0.06 m ({plant} plant; t >= 20 s)",
                        "Sec. 4.1, Fig. 4; SPEC §5 (arc ~0.01, pioneer 0.003-0.010)", "< 0.06 m",
                        f"4.1: {e[0]:.4f} m, 4.4: {e[1]:.4f} m", max(e) < 0.06))
    e42 = s[("paper-4.2-disturbance", "arc")]["error_after_convergence_mean"]
    e43 = s[("paper-4.3-disturbance-T0-0.05", "arc")]["error_after_convergence_mean"]
    cl.append(Claim("Eq. 26 disturbance: steady error ~0.1 Vd T0 / (1 - kv)", "Sec. 4.2, Fig. 9; SPEC §5",
                    "~0.037 m at T0 = 0.1 s", f"{e42:.4f} m", abs(e42 - 0.0375) < 0.005))
    cl.append(Claim("Halving T0 shrinks the error under disturbance", "Sec. 4.3, Figs. 9 vs 11; SPEC §5",
                    "~0.019 m at T0 = 0.05 s", f"{e43:.4f} m (ratio {e43 / e42:.2f})",
                    e43 < e42 and abs(e43 - 0.019) < 0.004))
    sq = s[("paper-4.1-square", "arc")]
    side = _square_side_errors(r[("paper-4.1-square", "arc")])
    nin = sq["status_counts"].get("infeasible_w", 0)
    cl.append(Claim("Square: errors at corners (a 90 deg turn needs 3.5 s at 0.45 rad/s), back near zero between",
                    "Sec. 4.1, Figs. 6-7; SPEC §5", "tends to the path between corners",
                    f"{nin} infeasible_w samples at corners; "
                    f"max error after 20 s {sq['error_after_convergence_max']:.3f} m; "
                    f"error before each corner <= {side:.4f} m", nin > 0 and side < 0.06))
    return cl


def _comparison_figures(out: Path, runs: dict[tuple[str, str], tuple[RunResult, dict[str, Any]]],
                        pool: ProcessPoolExecutor | None) -> list[Future[Any]]:
    """Figs. 12, 13, 14 and 9 vs 11: drawn here, or submitted to ``pool`` (then their futures are returned)."""
    from boundtrack.plot import runs as plots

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
    if pool is None:
        for task in tasks:
            _draw(*task)
        return []
    return [pool.submit(_draw, *task) for task in tasks]


def _write_report(out: Path, runs: dict[tuple[str, str], tuple[RunResult, dict[str, Any]]], claims: list[Claim],
                  plants: tuple[str, ...], figures: bool) -> None:
    lines = [
        "# boundtrack: reproduction of Serrano et al., Sections 4.1-4.4",
        "",
        f"boundtrack {__version__}. Each run's folder holds `timeseries.csv`, `summary.json` and its figures.",
        "",
        "## The paper's claims beside our numbers",
        "",
        "| claim | source | paper | ours | reproduced |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {c.claim} | {c.source} | {c.paper} | {c.ours} | {'yes' if c.holds else '**no**'} |" for c in claims]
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
    write_json(out / "claims.json", [c.__dict__ for c in claims])

"""The comparison's verdict and its Markdown report (comparison.md)."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from boundtrack.experiments.compare.catalogue import DESCRIPTIONS, Scenario
from boundtrack.experiments.compare.runs import ROW_COLUMNS

#: Relative tolerance of the IAE target: boundtrack within 10 % of the best zero-violation controller.
IAE_TOLERANCE = 0.10
#: Required ratio of the MPC's median compute per sample to boundtrack's.
COMPUTE_RATIO_TARGET = 100.0


def evaluate_targets(rows: Sequence[Mapping[str, Any]], compute: Mapping[str, Mapping[str, float]]) -> dict[str, Any]:
    """Check the comparison's three targets on the rows; returns a JSON-ready dict (``None`` when not checkable).

    1. boundtrack sends zero out-of-bound commands in every row;
    2. in each scenario x plant x disturbance group, boundtrack's IAE is the best, or within
       :data:`IAE_TOLERANCE` of the best, among the controllers with zero violations in that group;
    3. the MPC's pooled median compute per sample is >= :data:`COMPUTE_RATIO_TARGET` x boundtrack's.
    """
    out: dict[str, Any] = {}
    bt = [r for r in rows if r["controller"] == "boundtrack"]
    if bt:
        v = int(sum(r["violations"] for r in bt))
        out["violations"] = {"boundtrack_total": v, "runs": len(bt), "met": v == 0}
    groups: dict[tuple[str, str, str], list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["scenario"], r["plant"], r["disturbance"])].append(r)
    wins: dict[str, int] = defaultdict(int)
    ratio: dict[str, list[float]] = defaultdict(list)
    lost = []
    within = best = total = 0
    for key, grp in groups.items():
        clean = [r for r in grp if r["violations"] == 0]
        if not clean:
            continue
        top = min(clean, key=lambda r: r["iae"])
        wins[top["controller"]] += 1
        for r in clean:
            ratio[r["controller"]].append(r["iae"] / top["iae"] if top["iae"] > 0 else 1.0)
        b = next((r for r in clean if r["controller"] == "boundtrack"), None)
        if b is None:
            continue
        total += 1
        if b is top:
            best += 1
        if b["iae"] <= (1.0 + IAE_TOLERANCE) * top["iae"]:
            within += 1
        else:
            lost.append({"scenario": key[0], "plant": key[1], "disturbance": key[2], "winner": top["controller"],
                         "winner_iae": top["iae"], "boundtrack_iae": b["iae"], "ratio": b["iae"] / top["iae"]})
    if total:
        out["iae"] = {"groups": total, "boundtrack_best": best, "boundtrack_within_10pct": within,
                      "met": within == total, "lost": sorted(lost, key=lambda d: -d["ratio"]),
                      "wins": dict(wins),
                      "geomean_ratio_to_best": {c: float(np.exp(np.mean(np.log(v)))) for c, v in ratio.items()}}
    if "boundtrack" in compute and "mpc" in compute:
        ratio_c = compute["mpc"]["median_us"] / compute["boundtrack"]["median_us"]
        out["compute"] = {"boundtrack_median_us": compute["boundtrack"]["median_us"],
                          "mpc_median_us": compute["mpc"]["median_us"], "ratio": ratio_c,
                          "met": ratio_c >= COMPUTE_RATIO_TARGET}
    return out


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "n/a"
        return f"{v:.{digits}g}"
    return str(v)


def render_markdown(rows: Sequence[Mapping[str, Any]], verdict: Mapping[str, Any], tuning: Mapping[str, Any],
                    settings: Any, scenarios: Sequence[Scenario],
                    skipped: Sequence[tuple[str, str]], compute: Mapping[str, Mapping[str, float]],
                    machine: Mapping[str, Any]) -> str:
    """The comparison.md report: verdict in plain words, summary, IAE matrices, every row."""
    ctl = list(settings.controllers)
    lines = ["# boundtrack compare", ""]
    lines.append(f"Machine: {machine['platform']}, {machine['cpu_count']} cores ({machine['processor']}); "
                 f"Python {machine['python']}, numpy {machine['numpy']}, scipy {machine['scipy']}, "
                 f"osqp {machine['osqp']}.")
    lines.append(f"Runs: {len(scenarios)} scenarios x {len(settings.plants)} plants ({', '.join(settings.plants)}) "
                 f"x {len(settings.disturbances)} disturbances ({', '.join(settings.disturbances)}) x "
                 f"{len(ctl)} controllers = {len(rows)} rows. Tuning budget {tuning['budget']} candidates per "
                 f"baseline{' (quick mode)' if settings.quick else ''}.")
    for name, twin in skipped:
        lines.append(f"`{name}` is the same work as `{twin}` here (its disturbance / controller is an axis of "
                     f"the comparison), so its rows are those of `{twin}`.")
    lines += ["", "## Verdict", ""]
    v = verdict.get("violations")
    if v is not None:
        lines.append(f"- **Out-of-bound commands**: boundtrack sent {v['boundtrack_total']} out-of-bound commands "
                     f"in {v['runs']} runs - target {'met' if v['met'] else 'NOT met'}.")
    others: dict[str, int] = defaultdict(int)
    for r in rows:
        if r["controller"] != "boundtrack" and r["violations"]:
            others[r["controller"]] += r["violations"]
    for c, n in others.items():
        lines.append(f"  - `{c}` sent {n} out-of-bound commands in total; it is excluded from the IAE "
                     f"comparison of the groups where it did.")
    iae = verdict.get("iae")
    if iae is not None:
        lines.append(f"- **IAE**: boundtrack is the best in {iae['boundtrack_best']} of {iae['groups']} "
                     f"scenario x plant x disturbance groups and within 10 % of the best zero-violation controller "
                     f"in {iae['boundtrack_within_10pct']} - target {'met' if iae['met'] else 'NOT met'}.")
        if iae["lost"]:
            by_winner: dict[str, list[str]] = defaultdict(list)
            for d in iae["lost"]:
                by_winner[d["winner"]].append(f"{d['scenario']}/{d['plant']}/{d['disturbance']} "
                                              f"(x{d['ratio']:.2f})")
            for w, where in by_winner.items():
                lines.append(f"  - **`{w}` wins by more than 10 %** (boundtrack's IAE / the winner's) on: "
                             f"{'; '.join(where)}.")
        lines.append("  - Groups won (lowest IAE among zero-violation controllers): "
                     + ", ".join(f"`{c}` {n}" for c, n in sorted(iae["wins"].items(), key=lambda x: -x[1])) + ".")
    cp = verdict.get("compute")
    if cp is not None:
        lines.append(f"- **Compute**: median per sample boundtrack {cp['boundtrack_median_us']:.3g} us, MPC "
                     f"{cp['mpc_median_us']:.3g} us: ratio {cp['ratio']:.1f}x - target (>= "
                     f"{COMPUTE_RATIO_TARGET:.0f}x) {'met' if cp['met'] else 'NOT met'}.")
        if not cp["met"]:
            lines.append("  - The MPC is a Python loop around OSQP's compiled solver (sparse QP of "
                         "5 x horizon variables, warm-started, polished); the gap to 100x is what it is on this "
                         "machine.")
    lines += ["", "## Controllers and tuned values", "", "| controller | what | parameters | tuned |",
              "|---|---|---|---|"]
    for c in ctl:
        t = tuning["controllers"][c]
        p = ", ".join(f"{k} = {_fmt(x)}" for k, x in t.get("params", {}).items()) or "defaults"
        lines.append(f"| `{c}` | {DESCRIPTIONS[c]} | {p} | {t['source']} |")
    lines += ["", "## Summary per controller (all rows)", "",
              "| controller | IAE / best (geo-mean) | groups won | violations | saturated samples | "
              "compute median (us) | compute p99 (us) |", "|---|---|---|---|---|---|---|"]
    geo = iae["geomean_ratio_to_best"] if iae else {}
    wins = iae["wins"] if iae else {}
    for c in ctl:
        rs = [r for r in rows if r["controller"] == c]
        lines.append(f"| `{c}` | {_fmt(geo.get(c), 3)} | {wins.get(c, 0)} | {sum(r['violations'] for r in rs)} | "
                     f"{sum(r['saturated'] for r in rs)} | {_fmt(compute[c]['median_us'], 3)} | "
                     f"{_fmt(compute[c]['p99_us'], 3)} |")
    for plant in settings.plants:
        for dist in settings.disturbances:
            lines += ["", f"## IAE (m s), {plant} plant, disturbance {dist}", "",
                      "Best zero-violation value in bold; values of runs with out-of-bound commands in italics.", "",
                      "| scenario | " + " | ".join(f"`{c}`" for c in ctl) + " |", "|---" * (len(ctl) + 1) + "|"]
            for sc in scenarios:
                grp = {r["controller"]: r for r in rows if r["scenario"] == sc.name and r["plant"] == plant
                       and r["disturbance"] == dist}
                clean = [r for r in grp.values() if r["violations"] == 0]
                top = min(clean, key=lambda r: r["iae"])["controller"] if clean else None
                cells = []
                for c in ctl:
                    rc = grp.get(c)
                    if rc is None:
                        cells.append("")
                        continue
                    s = f"{rc['iae']:.3f}"
                    cells.append(f"**{s}**" if c == top else (f"*{s}*" if rc["violations"] else s))
                lines.append(f"| {sc.name} | " + " | ".join(cells) + " |")
    lines += ["", "## Every run", "", "| " + " | ".join(ROW_COLUMNS) + " |", "|---" * len(ROW_COLUMNS) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[k]) for k in ROW_COLUMNS) + " |")
    lines += ["", "## Scenarios", ""]
    for sc in scenarios:
        lines.append(f"- `{sc.name}` ({sc.group}): {sc.description}; start {tuple(round(x, 3) for x in sc.start)}, "
                     f"T0 = {sc.reference.sample_time} s, v_max = {sc.limits.v_max} m/s, w_max = "
                     f"{sc.limits.w_max} rad/s.")
    return "\n".join(lines) + "\n"

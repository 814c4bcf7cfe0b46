"""The comparison's verdict and its Markdown report (comparison.md)."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from boundtrack.experiments.compare.catalogue import DESCRIPTIONS, Scenario
from boundtrack.experiments.compare.optimum import BOUND_RTOL, bound_misses, geomean
from boundtrack.experiments.compare.runs import ROW_COLUMNS

#: Relative margin of "within 10 % of the best zero-violation controller" (reported beside the wins).
IAE_TOLERANCE = 0.10
#: The comparison's IAE target for tuned boundtrack: geometric mean of IAE / best at most this and below every
#: controller's but those of :data:`EXEMPT` (the NMPC in the line-up makes the best of many groups).
GEOMEAN_BEST_TARGET = 1.30
#: The wins aim, judged on its own line: the lowest IAE in at least this many of the :data:`FULL_RUN_GROUPS`
#: groups of a full run (a smaller run's share: :func:`wins_target`).
WINS_TARGET = 15
#: The groups of a full run with the paper's bounds, which :data:`WINS_TARGET` is set against.
FULL_RUN_GROUPS = 68
#: The controllers boundtrack's geometric mean of IAE / best need not be below: itself, the paper's settings
#: and the NMPC (judged by :data:`NMPC_RATIO_TARGET` instead).
EXEMPT: tuple[str, ...] = ("boundtrack", "boundtrack-paper", "nmpc")
#: Tuned boundtrack's IAE over the tuned NMPC's, geometric mean over :data:`TARGET_GROUP`: at most this.
NMPC_RATIO_TARGET = 1.20
#: The NMPC's own quality on :data:`TARGET_GROUP`: its geometric mean of IAE / optimum at most this.
NMPC_QUALITY_TARGET = 1.10
#: Required ratio of the MPC's median compute per sample to boundtrack's (boundtrack at most 1/20 of it).
COMPUTE_RATIO_TARGET = 20.0
#: Target of tuned boundtrack's geometric mean of IAE / optimum on ``arc`` without disturbance.
OPTIMAL_RATIO_TARGET = 2.4
#: The plant and disturbance of the IAE / optimum target.
TARGET_GROUP: tuple[str, str] = ("arc", "none")


def wins_target(groups: int) -> int:
    """How many of ``groups`` groups boundtrack must win: :data:`WINS_TARGET` in a full run, and in a smaller
    one (``--quick``, a few ``--scenarios``) the same share of its groups, 15 / 68, rounded up (at least 1)."""
    return min(WINS_TARGET, max(1, math.ceil(WINS_TARGET * groups / FULL_RUN_GROUPS)))


def wins_target_text(groups: int) -> str:
    """The wins target in words, saying when it is scaled to a smaller run."""
    n = wins_target(groups)
    if n == WINS_TARGET:
        return f"best in >= {n} groups"
    return (f"best in >= {n} of {groups} groups: a full run's {WINS_TARGET} of {FULL_RUN_GROUPS}, scaled to this "
            f"run's {groups}")


#: What the optimum is, said wherever its numbers are shown.
NON_CAUSAL = ("The optimum is non-causal: open-loop commands chosen with full preview of the whole reference "
              "(and of the disturbance), on the same plant model, start, T0 and bounds. It is a bound on what "
              "any controller could reach, not a controller; IAE / optimum says how much room is left.")


def optimal_summary(rows: Sequence[Mapping[str, Any]], optima: Mapping[tuple[str, str, str], Mapping[str, Any]],
                    missing: str | None) -> dict[str, Any]:
    """The optimum's part of the verdict: solved and failed groups, geometric means of IAE / optimum per
    controller (all groups, and :data:`TARGET_GROUP`; zero-violation rows of solved groups only), the rows
    below the bound (:func:`~boundtrack.experiments.compare.optimum.bound_misses`), and the target
    :data:`OPTIMAL_RATIO_TARGET`."""
    groups = {(r["scenario"], r["plant"], r["disturbance"]) for r in rows}
    if missing is not None:
        return {"groups": len(groups), "missing": missing}
    failed = [{"scenario": k[0], "plant": k[1], "disturbance": k[2], "status": o["status"], "message": o["message"]}
              for k, o in optima.items() if not o["success"]]
    ratios: dict[str, list[float]] = defaultdict(list)
    target: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        if r.get("iae_ratio_optimal") is None or r["violations"]:
            continue
        ratios[r["controller"]].append(r["iae_ratio_optimal"])
        if (r["plant"], r["disturbance"]) == TARGET_GROUP:
            target[r["controller"]].append(r["iae_ratio_optimal"])
    out: dict[str, Any] = {
        "groups": len(groups), "missing": None, "solved": sum(bool(o["success"]) for o in optima.values()),
        "failed": failed, "from_cache": sum(bool(o.get("cached")) for o in optima.values()),
        "solve_seconds": float(sum(o.get("seconds", 0.0) for o in optima.values())),
        "geomean_ratio": {c: geomean(v) for c, v in ratios.items()},
        "geomean_ratio_target_group": {c: geomean(v) for c, v in target.items()},
        "target_group": list(TARGET_GROUP), "bound_misses": bound_misses(rows),
    }
    bt = out["geomean_ratio_target_group"].get("boundtrack")
    if bt is not None:
        out["target"] = {"controller": "boundtrack", "value": bt, "limit": OPTIMAL_RATIO_TARGET,
                         "met": bt <= OPTIMAL_RATIO_TARGET}
    nm = out["geomean_ratio_target_group"].get("nmpc")
    if nm is not None:
        out["nmpc_quality"] = {"value": nm, "limit": NMPC_QUALITY_TARGET, "met": nm <= NMPC_QUALITY_TARGET}
    return out


def nmpc_ratio(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    """Tuned boundtrack's IAE over the NMPC's, geometric mean over the :data:`TARGET_GROUP` scenarios where both
    ran without out-of-bound commands; None when there are none. With the NMPC's median compute per sample
    over boundtrack's is reported elsewhere (``compute``)."""
    by = {(r["scenario"], r["controller"]): r for r in rows if (r["plant"], r["disturbance"]) == TARGET_GROUP}
    ratios = [by[(s, "boundtrack")]["iae"] / by[(s, "nmpc")]["iae"] for (s, c) in by
              if c == "boundtrack" and (s, "nmpc") in by and not by[(s, c)]["violations"]
              and not by[(s, "nmpc")]["violations"] and by[(s, "nmpc")]["iae"] > 0]
    g = geomean(ratios)
    if g is None:
        return None
    worst = max(ratios)
    return {"value": g, "scenarios": len(ratios), "worst": worst, "limit": NMPC_RATIO_TARGET,
            "met": g <= NMPC_RATIO_TARGET}


def evaluate_targets(rows: Sequence[Mapping[str, Any]], compute: Mapping[str, Mapping[str, float]], *,
                     optima: Mapping[tuple[str, str, str], Mapping[str, Any]] | None = None,
                     optimal_missing: str | None = None) -> dict[str, Any]:
    """Check the comparison's targets on the rows; returns a JSON-ready dict (``None`` when not checkable).

    1. boundtrack sends zero out-of-bound commands in every row;
    2. over the scenario x plant x disturbance groups (IAE / the best zero-violation IAE of the group),
       boundtrack's geometric mean is <= :data:`GEOMEAN_BEST_TARGET` and below every other controller's but
       those of :data:`EXEMPT`; the groups where boundtrack has the lowest IAE are judged against
       :func:`wins_target` on their own (``wins_met``; the groups within
       :data:`IAE_TOLERANCE` of the best are counted too);
    3. the MPC's pooled median compute per sample is >= :data:`COMPUTE_RATIO_TARGET` x boundtrack's;
    4. with ``optima`` (task results of :func:`~boundtrack.experiments.compare.optimum.optimal_task` by group)
       or ``optimal_missing`` (why there are none): :func:`optimal_summary` under ``"optimal"``.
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
        geo = {c: float(np.exp(np.mean(np.log(v)))) for c, v in ratio.items()}
        mine = geo.get("boundtrack", math.inf)
        below = all(mine < g for c, g in geo.items() if c not in EXEMPT)
        out["iae"] = {"groups": total, "boundtrack_best": best, "boundtrack_within_10pct": within,
                      "wins_target": wins_target(total),
                      "target": f"geometric mean of IAE / best <= {GEOMEAN_BEST_TARGET:g} and below every "
                                f"baseline's but the NMPC's",
                      "met": mine <= GEOMEAN_BEST_TARGET and below,
                      "wins_aim": wins_target_text(total), "wins_met": best >= wins_target(total),
                      "lost": sorted(lost, key=lambda d: -d["ratio"]), "wins": dict(wins),
                      "geomean_ratio_to_best": geo}
    if "boundtrack" in compute and "mpc" in compute:
        ratio_c = compute["mpc"]["median_us"] / compute["boundtrack"]["median_us"]
        out["compute"] = {"boundtrack_median_us": compute["boundtrack"]["median_us"],
                          "mpc_median_us": compute["mpc"]["median_us"], "ratio": ratio_c,
                          "met": ratio_c >= COMPUTE_RATIO_TARGET}
    peers = {c: compute[c]["median_us"] / compute["boundtrack"]["median_us"]
             for c in ("nmpc", "mppi") if c in compute and "boundtrack" in compute}
    if peers:
        out["compute_peers"] = peers
    nr = nmpc_ratio(rows)
    if nr is not None:
        out["nmpc"] = nr
    if optima is not None or optimal_missing is not None:
        out["optimal"] = optimal_summary(rows, optima or {}, optimal_missing)
    return out


def _optimal_verdict(op: Mapping[str, Any]) -> list[str]:
    """The verdict's lines on the optimum: solved / failed, the bound check, the IAE / optimum target."""
    if op.get("missing"):
        return [f"- **Optimum**: not computed: {op['missing']}."]
    lines = [f"- **Optimum** (non-causal, a bound, not a controller): solved in {op['solved']} of {op['groups']} "
             f"groups ({op['from_cache']} from the cache), {len(op['failed'])} failed."]
    for f in op["failed"]:
        lines.append(f"  - **failed**: {f['scenario']}/{f['plant']}/{f['disturbance']}: {f['status']} "
                     f"({f['message']}); its rows have no iae_optimal / iae_ratio_optimal.")
    if op["bound_misses"]:
        lines.append(f"  - **{len(op['bound_misses'])} zero-violation runs are below their group's optimum** (by "
                     f"more than {BOUND_RTOL:g} relative): there IPOPT found a local optimum worse than that run, "
                     "and the ratio is below 1: "
                     + "; ".join(f"`{m['controller']}` on {m['scenario']}/{m['plant']}/{m['disturbance']} "
                                 f"({m['iae']:.4g} < {m['iae_optimal']:.4g})" for m in op["bound_misses"]) + ".")
    t = op.get("target")
    if t is not None:
        lines.append(f"  - boundtrack's geometric mean of IAE / optimum on {'/'.join(op['target_group'])}: "
                     f"{t['value']:.3g} - target (<= {t['limit']:g}) {'met' if t['met'] else 'NOT met'}.")
    q = op.get("nmpc_quality")
    if q is not None:
        lines.append(f"  - the NMPC's own geometric mean of IAE / optimum on {'/'.join(op['target_group'])}: "
                     f"{q['value']:.3g} - a peer near the bound is needed for the comparison to mean anything "
                     f"(<= {q['limit']:g}) {'met' if q['met'] else 'NOT met'}.")
    return lines


def _optimal_section(op: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], scenarios: Sequence[Scenario],
                     settings: Any) -> list[str]:
    """``## The limit``: what the optimum is, why a row may lack it, and IAE / optimum per scenario."""
    lines = ["", "## The limit: the open-loop optimum", "", NON_CAUSAL, "",
             "Each group's optimum is solved on that group's plant model (the `pioneer` groups on the Pioneer's "
             "dynamic model), in the `eq26` groups with Eq. 26 applied to its commands as to every "
             "controller's, and in the robot-limit groups with the acceleration and wheel-speed limits held on "
             "its applied commands, as the actuators hold them for every controller: the same rules as the runs, "
             "with the future known. IPOPT is local, so the value is "
             "an upper estimate of the true optimum (several warm starts, the best verified one kept); a failed "
             "solve is listed in the verdict and its ratio left empty. `fixed` sends out-of-bound commands: "
             "the bound does not apply to it and it is left out of the geometric means."]
    if op.get("missing"):
        return [*lines, "", f"Not computed in this run: {op['missing']}."]
    for plant in settings.plants:
        for dist in settings.disturbances:
            grp = [r for r in rows if r["plant"] == plant and r["disturbance"] == dist]
            lines += ["", f"### IAE / optimum, {plant} plant, disturbance {dist}", "",
                      "Ratios of runs with out-of-bound commands in italics (no bound for them).", "",
                      "| scenario | optimum IAE (m s) | status | "
                      + " | ".join(f"`{c}`" for c in settings.controllers) + " |",
                      "|---" * (len(settings.controllers) + 3) + "|"]
            for sc in scenarios:
                by_c = {r["controller"]: r for r in grp if r["scenario"] == sc.name}
                if not by_c:
                    continue
                first = next(iter(by_c.values()))
                cells = []
                for c in settings.controllers:
                    rc = by_c.get(c)
                    text = "" if rc is None else _fmt(rc["iae_ratio_optimal"], 3)
                    cells.append(f"*{text}*" if rc is not None and rc["violations"] and text != "n/a" else text)
                lines.append(f"| {sc.name} | {_fmt(first['iae_optimal'])} | {first['optimal_status']} | "
                             + " | ".join(cells) + " |")
    return lines


def path_summary(rows: Sequence[Mapping[str, Any]], ctl: Sequence[str]) -> list[dict[str, Any]]:
    """Per controller, the medians over its rows of the path-following figures
    (:func:`boundtrack.sim.metrics.path_following`), how many runs reached the reference's end and the median
    time of those; one JSON-ready dict per controller with rows."""
    out = []
    for c in ctl:
        rs = [r for r in rows if r["controller"] == c]
        if not rs:
            continue

        def med(key: str, rs: Sequence[Mapping[str, Any]] = rs) -> float | None:
            vals = [float(r[key]) for r in rs if r.get(key) is not None]
            return float(np.median(vals)) if vals else None

        out.append({"controller": c, "lateral_rmse": med("lateral_rmse"),
                    "w_sign_changes_per_min": med("w_sign_changes_per_min"), "control_effort": med("control_effort"),
                    "max_jerk": med("max_jerk"), "reached_end": sum(r.get("time_to_end") is not None for r in rs),
                    "runs": len(rs), "time_to_end": med("time_to_end")})
    return out


def _path_section(rows: Sequence[Mapping[str, Any]], ctl: Sequence[str]) -> list[str]:
    """``## Path following``: :func:`path_summary` as a table."""
    lines = ["", "## Path following (all rows)", "",
             "Medians over each controller's rows: lateral (cross-track) RMSE to the reference's path, heading "
             "oscillation (sign changes of W per minute), control effort (sum of squared command changes / T0), "
             "largest jerk of V; and the runs within the convergence threshold of the path's end in their second "
             "half (median time of those).", "",
             "| controller | lateral RMSE (m) | W sign changes / min | control effort | max jerk (m/s^3) | "
             "reached the end | time to the end (s) |", "|---|---|---|---|---|---|---|"]
    for d in path_summary(rows, ctl):
        lines.append(f"| `{d['controller']}` | {_fmt(d['lateral_rmse'], 3)} | {_fmt(d['w_sign_changes_per_min'], 3)} "
                     f"| {_fmt(d['control_effort'], 3)} | {_fmt(d['max_jerk'], 3)} | {d['reached_end']} of "
                     f"{d['runs']} | {_fmt(d['time_to_end'], 4)} |")
    return lines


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
    for name, opts in tuning.get("quick_options", {}).items():
        lines.append(f"Quick mode runs `{name}` reduced: "
                     + ", ".join(f"{k} = {x}" for k, x in opts.items()) + " (not its full setting).")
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
        gm = iae["geomean_ratio_to_best"].get("boundtrack")
        gm_text = "n/a" if gm is None else f"{gm:.3g}"
        lines.append(f"- **IAE**: boundtrack is the best in {iae['boundtrack_best']} of {iae['groups']} "
                     f"scenario x plant x disturbance groups and within 10 % of the best zero-violation controller "
                     f"in {iae['boundtrack_within_10pct']}; geometric mean of IAE / best {gm_text} - target "
                     f"({iae['target']}) {'met' if iae['met'] else 'NOT met'}; wins aim ({iae['wins_aim']}) "
                     f"{'met' if iae['wins_met'] else 'NOT met'}.")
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
    nm = verdict.get("nmpc")
    if nm is not None:
        lines.append(f"- **Against the NMPC** ({'/'.join(TARGET_GROUP)}): tuned boundtrack's IAE / the NMPC's, "
                     f"geometric mean over {nm['scenarios']} scenarios {nm['value']:.3g} (worst {nm['worst']:.3g}) "
                     f"- target (<= {nm['limit']:g}) {'met' if nm['met'] else 'NOT met'}.")
    peers = verdict.get("compute_peers")
    if peers:
        lines.append("- **Compute of the predictive peers**, median per sample over boundtrack's: "
                     + ", ".join(f"`{c}` {r:.0f}x" for c, r in peers.items()) + ".")
    op = verdict.get("optimal")
    if op is not None:
        lines += _optimal_verdict(op)
    cp = verdict.get("compute")
    if cp is not None:
        lines.append(f"- **Compute**: median per sample boundtrack {cp['boundtrack_median_us']:.3g} us, MPC "
                     f"{cp['mpc_median_us']:.3g} us: ratio {cp['ratio']:.1f}x - target (>= "
                     f"{COMPUTE_RATIO_TARGET:.0f}x) {'met' if cp['met'] else 'NOT met'}.")
        if not cp["met"]:
            lines.append("  - The MPC is a Python loop around OSQP's compiled solver (sparse QP of "
                         "5 x horizon variables, warm-started, polished); the gap to the target is what it is on this "
                         "machine.")
    lines += ["", "## Controllers and tuned values", "", "| controller | what | parameters | tuned |",
              "|---|---|---|---|"]
    for c in ctl:
        t = tuning["controllers"][c]
        p = ", ".join(f"{k} = {_fmt(x)}" for k, x in t.get("params", {}).items()) or "defaults"
        lines.append(f"| `{c}` | {DESCRIPTIONS[c]} | {p} | {t['source']} |")
    plant0, dist0 = TARGET_GROUP
    lines += ["", "## Summary per controller (all rows)", "",
              "IAE / best: in each group, the IAE over the lowest zero-violation IAE. IAE / optimum: over the "
              "group's open-loop optimum (see below), all groups and "
              f"`{plant0}` without disturbance{'' if dist0 == 'none' else ' ' + dist0}; geometric means over the "
              "zero-violation rows.", "",
              "| controller | IAE / best (geo-mean) | IAE / optimum (geo-mean) | IAE / optimum, "
              f"{plant0}, {dist0} | groups won | violations | saturated samples | compute median (us) | "
              "compute p99 (us) |", "|---|---|---|---|---|---|---|---|---|"]
    geo = iae["geomean_ratio_to_best"] if iae else {}
    wins = iae["wins"] if iae else {}
    og = (op or {}).get("geomean_ratio") or {}
    ot = (op or {}).get("geomean_ratio_target_group") or {}
    for c in ctl:
        rs = [r for r in rows if r["controller"] == c]
        lines.append(f"| `{c}` | {_fmt(geo.get(c), 3)} | {_fmt(og.get(c), 3)} | {_fmt(ot.get(c), 3)} | "
                     f"{wins.get(c, 0)} | {sum(r['violations'] for r in rs)} | "
                     f"{sum(r['saturated'] for r in rs)} | {_fmt(compute[c]['median_us'], 3)} | "
                     f"{_fmt(compute[c]['p99_us'], 3)} |")
    lines += _path_section(rows, ctl)
    if op is not None:
        lines += _optimal_section(op, rows, scenarios, settings)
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

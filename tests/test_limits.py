"""Robot limits beyond |V|, |W|: the actuator plant, the velocity smoother, the MPC's QP, and the
per-limit violation counts of summary.json.

Every check of a limit here is written from its definition (docs/limits.md) with numpy, not with
``boundtrack.core.limits``: |V|, |W| <= bounds; |V(n) - V(n-1)| <= a_max T0 and |W(n) - W(n-1)| <= alpha_max T0
from rest; |V| + |W| b/2 <= wheel_speed_max.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boundtrack.baselines.smoother import smooth
from boundtrack.cli.main import main
from boundtrack.core.params import Limits
from boundtrack.experiments.compare.catalogue import P3DX_LIMITS, scenario_catalogue
from boundtrack.experiments.compare.runs import run_one, run_spec
from boundtrack.sim import simulate
from boundtrack.sim.plants import ActuatorPlant, ArcPlant, PioneerPlant
from boundtrack.spec import spec_from_dict, with_changes
from conftest import examples

T0 = 0.1
#: Slack of the property checks: round-off of one addition at these magnitudes (m/s, rad/s).
SLACK = 1e-12

limits_strategy = st.builds(
    Limits,
    v_max=st.floats(0.1, 2.0), w_max=st.floats(0.1, 6.0),
    a_max=st.one_of(st.none(), st.floats(0.05, 5.0)), alpha_max=st.one_of(st.none(), st.floats(0.05, 10.0)),
    wheel_speed_max=st.floats(0.1, 2.0), track_width=st.floats(0.1, 0.8),
)
commands = st.lists(st.tuples(st.floats(-20.0, 20.0), st.floats(-50.0, 50.0)), min_size=1, max_size=60)


def excess(v: np.ndarray, w: np.ndarray, lim: Limits, *, check_vw: bool = True) -> float:
    """The largest excess over any enabled limit (m/s or rad/s per sample), from the definitions."""
    dv = np.abs(np.diff(v, prepend=0.0))
    dw = np.abs(np.diff(w, prepend=0.0))
    parts = [np.max(np.abs(v) + 0.5 * lim.track_width * np.abs(w)) - lim.wheel_speed_max]
    if check_vw:
        parts += [np.max(np.abs(v)) - lim.v_max, np.max(np.abs(w)) - lim.w_max]
    if lim.a_max is not None:
        parts.append(np.max(dv) - lim.a_max * T0)
    if lim.alpha_max is not None:
        parts.append(np.max(dw) - lim.alpha_max * T0)
    return float(max(parts))


@settings(max_examples=examples(200))
@given(limits_strategy, commands)
def test_actuator_plant_applies_commands_inside_every_limit(lim, cmds):
    plant = ActuatorPlant(ArcPlant(T0), lim)
    state = plant.initial((0.0, 0.0, 0.0))
    applied = []
    for v, w in cmds:
        state = plant.step(state, v, w)
        applied.append(plant.applied(state))
    va, wa = np.array(applied).T
    # The actuator plant enforces the robot limits, not |V| <= v_max, |W| <= w_max (the controller's bounds).
    assert excess(va, wa, lim, check_vw=False) <= SLACK


@settings(max_examples=examples(200))
@given(limits_strategy, commands)
def test_smoother_outputs_stay_inside_every_limit(lim, cmds):
    prev = (0.0, 0.0)
    out = []
    for v, w in cmds:
        v, w, _ = smooth(prev, v, w, lim, T0)
        prev = (v, w)
        out.append(prev)
    vs, ws = np.array(out).T
    assert excess(vs, ws, lim) <= SLACK


def test_a_hundred_thousand_random_commands_through_both():
    rng = np.random.default_rng(9)
    lim = Limits(0.75, 5.236, 0.3, 1.745, 1.2, 0.33)
    plant = ActuatorPlant(ArcPlant(T0), lim)
    state = plant.initial((0.0, 0.0, 0.0))
    prev = (0.0, 0.0)
    sent = rng.uniform(-3.0, 3.0, (100_000, 2)) * rng.choice([0.01, 1.0, 10.0], (100_000, 1))
    smoothed, applied = np.empty_like(sent), np.empty_like(sent)
    for i, (v, w) in enumerate(sent):
        prev = smooth(prev, float(v), float(w), lim, T0)[:2]
        smoothed[i] = prev
        state = plant.step(state, float(v), float(w))
        applied[i] = plant.applied(state)
    assert excess(*smoothed.T, lim) <= SLACK
    assert excess(*applied.T, lim, check_vw=False) <= SLACK


def test_smoother_order_clip_then_rate_then_wheels():
    lim = Limits(0.5, 1.0, a_max=1.0, alpha_max=2.0, wheel_speed_max=0.6, track_width=0.4)
    # Clip first: 10 m/s becomes 0.5, then the rate limit allows 0.1 m/s from rest.
    assert smooth((0.0, 0.0), 10.0, 0.0, lim, T0) == (pytest.approx(0.1), 0.0, "rate")
    # Wheels last, by one factor (curvature kept): from (0.4, 0.9), asking (0.5, 1.0) passes the clip and the
    # rate limit, and its wheels 0.5 + 0.2 = 0.7 m/s are scaled to 0.6 by the factor 6/7.
    v, w, stage = smooth((0.4, 0.9), 0.5, 1.0, Limits(0.5, 1.0, 10.0, 10.0, 0.6, 0.4), T0)
    assert stage == "wheels" and w / v == pytest.approx(2.0) and v + 0.2 * w == pytest.approx(0.6)
    # Braking into a turn-rate step: scaling (0.5, 1.0) by 6/7 would take 0.071 m/s off V in one sample, more
    # than a_max T0 = 0.01 m/s; the smoother instead keeps V = 0.5 and stops W on the wheel limit, W = 0.5.
    v, w, stage = smooth((0.5, 0.0), 0.5, 1.0, Limits(0.5, 1.0, 0.1, 10.0, 0.6, 0.4), T0)
    assert stage == "wheels" and (v, w) == (pytest.approx(0.5), pytest.approx(0.5))


def test_actuator_keeps_the_curvature_when_only_the_wheels_bind():
    lim = Limits(1.0, 5.0, wheel_speed_max=0.5, track_width=0.5)
    plant = ActuatorPlant(ArcPlant(T0), lim)
    state = plant.step(plant.initial((0.0, 0.0, 0.0)), 0.5, 1.0)  # wheels 0.5 +- 0.25: 0.75 > 0.5
    v, w = plant.applied(state)
    assert w / v == pytest.approx(2.0) and v + 0.25 * w == pytest.approx(0.5)


def test_actuator_around_the_pioneer_model_keeps_its_dynamics():
    lim = Limits(0.75, 5.0, a_max=0.3)
    plant = ActuatorPlant(PioneerPlant(T0), lim)
    state = plant.initial((0.0, 0.0, 0.0))
    assert len(state) == 7  # (x, y, theta, u, omega) then the applied (V, W)
    state = plant.step(state, 0.5, 0.0)
    assert plant.applied(state) == (pytest.approx(0.03), 0.0)
    reference = PioneerPlant(T0).step((0.0, 0.0, 0.0, 0.0, 0.0), 0.03, 0.0)
    assert state[:5] == pytest.approx(reference, abs=0.0)


def _cornering(controller: dict, plant: dict | None = None) -> object:
    return spec_from_dict({
        "name": "corner", "start": "reference", "allow_infeasible_reference": True,
        "limits": {"v_max": 0.5, "w_max": 0.45, "a_max": 0.5, "alpha_max": 1.5, "wheel_speed_max": 0.6,
                   "track_width": 0.33},
        "reference": {"kind": "square", "side": 3.0, "speed": 0.3, "laps": 1.0},
        "controller": controller, "plant": plant or {"kind": "actuator", "base": "arc"}})


def _run(spec):
    ref = spec.build_reference()
    return simulate(spec.build_controller(), spec.build_plant(), ref, spec.resolved_start(ref),
                    limits=spec.limits.build())


def test_mpc_with_the_limits_in_its_qp_never_violates_them_on_a_corner():
    from boundtrack.sim.metrics import summarize

    lim = Limits(0.5, 0.45, 0.5, 1.5, 0.6, 0.33)
    run = _run(_cornering({"kind": "mpc"}))
    assert excess(run["v"], run["w"], lim) <= 1e-9 * 0.5
    s = summarize(run)
    assert s["violations"] == 0 and all(d["count"] == 0 for d in s["limit_violations"].values())
    # Not vacuous: the corners drive the MPC onto the turn-rate ramp (|dW| at alpha_max T0) ...
    assert np.max(np.abs(np.diff(run["w"]))) == pytest.approx(1.5 * T0, rel=1e-6)
    # ... and the same MPC told only |V|, |W| (the kanayama-style pipeline's view) breaks them on the same path.
    free = _run(with_changes(_cornering({"kind": "mpc"}), {("limits",): {"v_max": 0.5, "w_max": 0.45},
                                                           ("plant",): {"kind": "arc"}}))
    assert excess(free["v"], free["w"], lim) > 0.01


def test_the_applied_command_is_logged_beside_the_sent_one():
    run = _run(_cornering({"kind": "kanayama", "kx": 3.0, "ky": 30.0, "kth": 10.0}))
    lim = Limits(0.5, 0.45, 0.5, 1.5, 0.6, 0.33)
    assert excess(run["v"], run["w"], lim) > 0.01  # Kanayama ignores the robot limits ...
    assert excess(run["v_applied"], run["w_applied"], lim, check_vw=False) <= SLACK  # ... the robot holds them
    assert np.any(np.abs(run["w_applied"] - run["w"]) > 0.01)
    smoothed = _run(_cornering({"kind": "kanayama", "kx": 3.0, "ky": 30.0, "kth": 10.0, "smoother": True}))
    assert excess(smoothed["v"], smoothed["w"], lim) <= SLACK


def test_summary_counts_match_an_independent_count_from_timeseries(tmp_path: Path):
    code = main(["run", "paper-4.4-nlp", "--controller", "kanayama", "--accel-max", "0.2,0.5",
                 "--wheel-speed-max", "0.45", "--track-width", "0.33", "--allow-infeasible-reference",
                 "--plant", "actuator", "--no-figures", "--out", str(tmp_path)])
    assert code == 0
    folder = tmp_path / "paper-4.4-nlp"
    summary = json.loads((folder / "summary.json").read_text())
    with (folder / "timeseries.csv").open() as f:
        rows = list(csv.DictReader(f))
    v = np.array([float(r["v"]) for r in rows])
    w = np.array([float(r["w"]) for r in rows])
    t0 = summary["sample_time"]
    values = {"v_max": (np.abs(v), 0.5), "w_max": (np.abs(w), 0.45),
              "a_max": (np.abs(np.diff(v, prepend=0.0)) / t0, 0.2),
              "alpha_max": (np.abs(np.diff(w, prepend=0.0)) / t0, 0.5),
              "wheel_speed_max": (np.abs(v) + 0.165 * np.abs(w), 0.45)}
    got = summary["limit_violations"]
    assert set(got) == set(values)
    any_bad = np.zeros(v.size, dtype=bool)
    for name, (val, bound) in values.items():
        bad = val > bound * (1 + 1e-9)
        any_bad |= bad
        assert got[name]["count"] == int(bad.sum()), name
        assert got[name]["max_excess"] == pytest.approx(float(np.max(val - bound)) if bad.any() else 0.0)
    assert summary["violations"] == int(any_bad.sum()) > 0
    assert got["a_max"]["count"] > 0 and got["wheel_speed_max"]["count"] > 0  # the check can fail
    # The actuator plant applied something else than was sent, within its limits.
    va = np.array([float(r["v_applied"]) for r in rows])
    assert np.max(np.abs(np.diff(va, prepend=0.0))) <= 0.2 * t0 * (1 + 1e-9) < np.max(np.abs(np.diff(v, prepend=0.0)))


def test_actuator_plant_needs_a_robot_limit():
    with pytest.raises(ValueError, match=r"^s: plant\.kind: 'actuator' enforces \[limits\] a_max"):
        spec_from_dict({"reference": {"kind": "square"}, "plant": {"kind": "actuator"}}, source="s")
    with pytest.raises(ValueError, match=r"not an option of plant kind 'pioneer'"):
        spec_from_dict({"reference": {"kind": "square"}, "plant": {"kind": "pioneer", "base": "arc"}}, source="s")


def test_compare_limits_group_runs_baselines_through_the_smoother_and_keeps_the_other_groups():
    cat = scenario_catalogue()
    lim_group = [s for s in cat.values() if s.group == "limits"]
    assert {s.name for s in lim_group} == {"p3dx-square", "p3dx-figure-eight", "p3dx-far-figure-eight",
                                           "limits-4.4-nlp"}
    others = [s for s in cat.values() if s.group != "limits"]
    assert all(not s.spec.limits.robot_limits_given() and s.spec.plant.kind != "actuator" for s in others)
    sc = cat["p3dx-figure-eight"]
    assert sc.spec.limits.model_dump() == P3DX_LIMITS
    assert math.isclose(P3DX_LIMITS["w_max"], math.radians(300), rel_tol=1e-4)
    assert math.isclose(P3DX_LIMITS["alpha_max"], math.radians(100), rel_tol=1e-3)
    for ctl, smoothed in (("kanayama-clip", True), ("kanayama-scale", True), ("pure-pursuit", True),
                          ("fixed-clipped", True), ("fixed", False)):
        spec = run_spec(sc, ctl, "pioneer", "none")
        assert spec.controller.smoother is smoothed, ctl
        assert spec.plant.kind == "actuator" and spec.plant.base == "pioneer"
    assert not run_spec(cat["figure-eight"], "kanayama-clip", "arc", "none").controller.smoother
    for ctl in ("mpc", "kanayama-clip", "pure-pursuit"):
        row = run_one(cat["limits-4.4-nlp"], ctl, "arc", "none").row
        assert row["violations"] == 0, ctl


# --- one limits type -------------------------------------------------------------------------------------
def test_one_limits_type_holds_the_bounds_and_the_robot_limits():
    from boundtrack import PathLimits

    assert PathLimits is Limits  # the former name of the same class
    full = Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.6, track_width=0.33)
    assert full.has_robot_limits and not Limits(0.5, 0.45).has_robot_limits
    assert full.bounds() == Limits(0.5, 0.45) and full.bounds().has_robot_limits is False
    assert Limits(0.5, 0.45, alpha_max=1.0).has_robot_limits
    with pytest.raises(ValueError, match="track_width: required with wheel_speed_max"):
        Limits(0.5, 0.45, wheel_speed_max=0.6)
    with pytest.raises(ValueError, match="a_max: must be > 0"):
        Limits(0.5, 0.45, a_max=0.0)


def test_every_controller_kind_gets_the_robot_limits_in_its_limits():
    # The spec builds one Limits and hands it to every kind; each controller keeps it as `limits`.
    spec = _cornering({"kind": "constrained"})
    for kind in ("constrained", "mpc", "kanayama", "pure-pursuit", "rpp", "graceful"):
        ctl = with_changes(spec, {("controller",): {"kind": kind}}).build_controller()
        assert ctl.limits == Limits(0.5, 0.45, 0.5, 1.5, 0.6, 0.33), kind


def test_the_mpc_takes_the_robot_limits_from_limits_as_from_the_old_robot_argument():
    from boundtrack.baselines.mpc import MPCController
    from boundtrack.core.reference import from_segments

    full = Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.6, track_width=0.33)
    ref = from_segments((0.0, 0.0), [(0.3, 0.0, 2.0), (0.3, 0.45, 3.0)], T0)
    new = MPCController(full, T0)
    with pytest.warns(DeprecationWarning, match="robot"):
        old = MPCController(Limits(0.5, 0.45), T0, robot=full)
    bounds_only = MPCController(Limits(0.5, 0.45), T0)
    pose = (0.2, -0.3, 0.5)
    sent = [(new.step(pose, ref, n), old.step(pose, ref, n), bounds_only.step(pose, ref, n)) for n in range(5)]
    assert all((a.v, a.w) == (b.v, b.w) for a, b, _ in sent)
    assert abs(sent[0][0].v) <= 0.5 * T0 + SLACK  # from rest, inside a_max T0 ...
    assert any(abs(c.v - a.v) > 1e-6 for a, _, c in sent)  # ... which the bounds alone do not hold


def test_actuator_clipping_of_one_axis_only():
    # `actuator_v_max` without `actuator_w_max`: W is not clipped (inf), V is.
    from boundtrack.sim.plants import ActuatorLimits

    act = ActuatorLimits(0.2, math.inf)
    assert act.apply(0.5, -7.0) == (0.2, -7.0)
    with pytest.raises(ValueError, match="actuator w_max: must be > 0"):
        ActuatorLimits(0.2, float("nan"))
    spec = spec_from_dict({"name": "clip", "reference": {"kind": "segments", "segments": [[0.4, 0.3, 10.0]]},
                           "limits": {"v_max": 0.5, "w_max": 0.45}, "controller": {"kind": "constrained"},
                           "plant": {"kind": "arc", "actuator_v_max": 0.25}})
    from boundtrack.experiments.run import execute

    run, _ = execute(spec)
    assert np.max(np.abs(run["v_applied"])) == pytest.approx(0.25) and np.max(np.abs(run["v"])) > 0.3

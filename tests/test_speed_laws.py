"""The speed-law (paper Eq. 11 / projected Eq. 7) and driving-direction (forward / reverse) options of the
constrained tracker (docs/speed-laws.md): bounds under hypothesis states, exactness against SLSQP and the grid
(judge.py, written from the formulas), the laws' V from an independent computation, the direction rule and its
hysteresis, the closed loop (a reversed start, the paper's square) and the options' plumbing (spec, CLI, tuning).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boundtrack.control import ConstrainedController
from boundtrack.core.law import REVERSE_BAND, GainProblem, choose_backward
from boundtrack.core.params import Limits
from boundtrack.core.reference import from_segments
from boundtrack.sim import make_plant, simulate
from boundtrack.solvers import solve_gains
from conftest import T0, V_MAX, W_MAX, examples, v_tol
from judge import OPTION_STATUSES, grid_competitor, point_competitor, random_instance
from test_solvers import FEASIBLE, check_solution, problems

OPTIONS = [("paper", "forward"), ("paper", "reverse"), ("projected", "forward"), ("projected", "reverse")]


def with_options(p: GainProblem, speed_law: str, direction: str, backward: bool) -> GainProblem:
    return GainProblem(pose=p.pose, ref=p.ref, sample_time=p.sample_time, v_max=p.v_max, w_max=p.w_max,
                       kv_min=p.kv_min, kw_min=p.kw_min, kv_max=p.kv_max, kw_max=p.kw_max,
                       heading_lookahead=p.heading_lookahead, th_ez_prev=p.th_ez_prev, speed_law=speed_law,
                       direction=direction, backward=backward and direction == "reverse")


@settings(max_examples=examples(300))
@given(problems(), st.sampled_from(OPTIONS), st.booleans(), st.booleans())
def test_sent_command_inside_the_bounds_for_every_option(p, option, backward, keep_curvature):
    """V in [0, v_max] forward, |V| <= v_max reverse, |W| <= w_max, whatever the state (extreme ones included)."""
    p = with_options(p, *option, backward)
    sol = solve_gains(p, keep_curvature=keep_curvature)
    lo = 0.0 if p.direction == "forward" else -p.v_max
    assert lo <= sol.v <= p.v_max and -p.w_max <= sol.w <= p.w_max
    if not keep_curvature:
        check_solution(p, sol)


@settings(max_examples=examples(100))
@given(st.sampled_from(OPTIONS), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-10.0, 10.0),
       st.floats(0.0, 0.6), st.floats(-math.pi, math.pi), st.floats(-2.0, 2.0))
def test_controller_commands_inside_the_bounds_for_every_option(option, x, y, th, speed, heading, turn):
    """Through ``step`` with its state (previous heading and direction): a few samples from a random pose."""
    law, direction = option
    ref = from_segments((0.0, 0.0), [(speed, turn, 0.5)], T0)
    ctrl = ConstrainedController(Limits(V_MAX, W_MAX), T0, speed_law=law, direction=direction)
    pose = (x, y, th)
    for n in range(4):
        cmd = ctrl.step(pose, ref, n)
        assert (0.0 if direction == "forward" else -V_MAX) <= cmd.v <= V_MAX and abs(cmd.w) <= W_MAX
        pose = (pose[0] + T0 * cmd.v * math.cos(pose[2]), pose[1] + T0 * cmd.v * math.sin(pose[2]),
                pose[2] + T0 * cmd.w)


def test_exact_is_never_beaten_by_slsqp_or_the_grid_on_every_option():
    """1500 instances with the options drawn (judge.py): SLSQP's point and a 4001-value grid over kv, each made
    exactly feasible with the law evaluated from the formulas, never beat exact by more than 1e-12 in the
    objective, nor find a feasible point where exact says infeasible; every status (stop included) occurs."""
    rng = np.random.default_rng(4242)
    statuses: Counter[tuple[str, str, str]] = Counter()
    beaten: list[str] = []
    judged = 0
    for _ in range(1500):
        p = random_instance(rng, options=True)
        ex = solve_gains(p)
        statuses[(p.speed_law, p.direction, ex.status)] += 1
        sq = solve_gains(p, "slsqp")
        lo = 0.0 if p.direction == "forward" else -p.v_max
        assert lo <= sq.v <= p.v_max and abs(sq.w) <= p.w_max
        for name, comp in (("slsqp", point_competitor(p, sq.kv)), ("grid", grid_competitor(p, 4001))):
            if comp is None:
                continue
            judged += 1
            if ex.status not in FEASIBLE or ex.objective > comp[0] + 1e-12:
                beaten.append(f"{name} {comp} vs exact {ex.status} {ex.objective!r}: {p!r}")
    assert not beaten, "\n".join(beaten[:5])
    assert judged >= 1500, judged
    for law, direction in OPTIONS:
        seen = {s for (lw, d, s), k in statuses.items() if (lw, d) == (law, direction) and k >= 5}
        assert set(FEASIBLE) <= seen, (law, direction, statuses)
    assert {s for (_, _, s) in statuses} == set(OPTION_STATUSES), statuses
    assert all(d == "forward" and lw == "projected" for (lw, d, s) in statuses if s == "stop")


def test_speed_of_each_law_from_an_independent_computation():
    """Projected: V = (d + (1 - kv) e) . (cos th, sin th) / T0 (Eq. 7); paper: V = +-|d + (1 - kv) e| / T0, the
    minus sign on samples driven backwards. Computed here from the reference points and the chosen kv."""
    rng = np.random.default_rng(77)
    checked = Counter()
    for _ in range(400):
        p = random_instance(rng, options=True)
        sol = solve_gains(p)
        if sol.status not in FEASIBLE:
            continue
        (x0, y0), (x1, y1), _ = p.ref
        x, y, th = p.pose
        delta = np.array([x1 - x0, y1 - y0]) + (1.0 - sol.kv) * np.array([x0 - x, y0 - y])
        if p.speed_law == "projected":
            expected = float(delta @ np.array([np.cos(th), np.sin(th)])) / p.sample_time
        else:
            expected = (-1.0 if p.backward else 1.0) * float(np.linalg.norm(delta)) / p.sample_time
        # kv is reported as 1 - s (a rounding of ~1e-16); V moves by |e|/T0 per unit kv.
        tol = v_tol(p) + 4e-16 * math.hypot(x0 - x, y0 - y) / p.sample_time
        assert sol.v_cmd == pytest.approx(expected, abs=tol), (sol, p)
        checked[p.speed_law] += 1
    assert min(checked.values()) >= 100, checked


def test_projected_law_slows_down_when_the_heading_is_wrong():
    """Same sample, robot heading 60 degrees off the reference: the projected V is cos(60 deg) of the paper's."""
    ref = ((0.0, 0.0), (0.03, 0.0), (0.06, 0.0))
    common = dict(pose=(0.0, 0.0, math.pi / 3), ref=ref, sample_time=T0, v_max=V_MAX, w_max=W_MAX,
                  kv_min=1.0)  # kv = 1: V is the reference's own step, 0.3 m/s
    paper = solve_gains(GainProblem(**common))
    proj = solve_gains(GainProblem(**common, speed_law="projected"))
    assert paper.v_cmd == pytest.approx(0.3, abs=1e-12)
    assert proj.v_cmd == pytest.approx(0.3 * 0.5, abs=1e-12)


def test_reference_behind_the_robot_stops_and_turns_forward_only():
    """Forward, projected law, reference straight behind: no gain gives V >= 0 -> status stop, V = 0, |W| > 0."""
    p = GainProblem(pose=(0.0, 0.0, 0.0), ref=((-0.1, 0.0), (-0.13, 0.0), (-0.16, 0.0)), sample_time=T0,
                    v_max=V_MAX, w_max=W_MAX, speed_law="projected")
    for method in ("exact", "slsqp"):
        sol = solve_gains(p, method)
        assert sol.status == "stop" and sol.v == 0.0 and sol.v_cmd < 0.0
        assert 0.0 < abs(sol.w) <= W_MAX
    # Reverse allowed and the sample driven backwards: the same reference is tracked backwards instead.
    back = with_options(p, "projected", "reverse", True)
    sol = solve_gains(back)
    assert sol.status in FEASIBLE and -V_MAX <= sol.v < 0.0


def test_direction_rule_and_its_hysteresis():
    """Backwards beyond pi/2 (first sample); a previous direction is kept inside pi/2 +- REVERSE_BAND."""
    def at(angle: float, prev: bool | None) -> bool:
        # The robot at the reference, heading th; the reference moves along `angle`.
        return choose_backward(0.0, 0.0, 0.0, 0.0, 0.0, 0.03 * math.cos(angle), 0.03 * math.sin(angle), 0.08,
                               prev)

    half = math.pi / 2
    assert at(half + 0.05, None) and not at(half - 0.05, None)
    assert not at(half + 0.5 * REVERSE_BAND, False) and at(half + 1.5 * REVERSE_BAND, False)
    assert at(half - 0.5 * REVERSE_BAND, True) and not at(half - 1.5 * REVERSE_BAND, True)
    assert at(math.pi, False) and not at(0.0, True)
    assert at(-math.pi + 0.1, None)  # behind on either side


def _line_run(law: str, direction: str):
    ref = from_segments((0.0, 0.0), [(0.3, 0.0, 20.0)], T0)
    ctrl = ConstrainedController(Limits(V_MAX, W_MAX), T0, speed_law=law, direction=direction)
    run = simulate(ctrl, make_plant("arc", T0), ref, (0.0, 0.0, math.pi))  # heading pi away from the reference
    err = np.hypot(np.asarray(run["x"]) - np.asarray(run["x_ref"]), np.asarray(run["y"]) - np.asarray(run["y_ref"]))
    return run, np.asarray(run["v"]), err, ctrl


@pytest.mark.parametrize("law", ["paper", "projected"])
def test_reversed_start_drives_backwards_and_converges(law):
    run, v, err, ctrl = _line_run(law, "reverse")
    assert (v[:20] < 0.0).all(), v[:20]
    assert err[-50:].max() < 1e-3, err[-50:].max()  # last 5 s within 1 mm, driving backwards along the line
    assert (v >= -V_MAX).all() and (v <= V_MAX).all() and (np.abs(np.asarray(run["w"])) <= W_MAX).all()
    # After reset() the next run starts afresh: its first sample is the first sample of a new controller's.
    ctrl.reset()
    fresh = ConstrainedController(Limits(V_MAX, W_MAX), T0, speed_law=law, direction="reverse")
    ref = from_segments((0.0, 0.0), [(0.3, 0.0, 2.0)], T0)
    assert ctrl.step((0.1, 0.0, math.pi), ref, 0) == fresh.step((0.1, 0.0, math.pi), ref, 0)


@pytest.mark.parametrize("law", ["paper", "projected"])
def test_forward_only_never_sends_a_negative_speed(law):
    run, v, err, _ = _line_run(law, "forward")
    assert (v >= 0.0).all() and (v <= V_MAX).all()
    if law == "projected":
        # It stops, turns on the spot and catches up (the paper's law drives away at v_max while it turns
        # and is still ~0.16 m behind after 20 s).
        assert "stop" in set(run["status"]) and (v[np.asarray(run["status"]) == "stop"] == 0.0).all()
        assert err[-50:].max() < 0.05, err[-50:].max()


def test_projected_law_tracks_the_square_better_than_the_paper_law():
    """paper-4.1-square on the arc plant: the projected law slows down in the corners, where the paper's keeps
    V ~ v_max while W is saturated (measured IAE: 33.6 paper, 21.6 projected)."""
    from boundtrack.experiments.run import execute
    from boundtrack.spec import load_spec, with_changes

    iae = {}
    for law in ("paper", "projected"):
        spec = with_changes(load_spec("paper-4.1-square"), {("controller", "speed_law"): law})
        iae[law] = execute(spec)[1]["iae"]
    assert iae["projected"] < 0.8 * iae["paper"], iae


def test_options_are_validated_with_one_line_naming_the_field():
    base = dict(pose=(0.0, 0.0, 0.0), ref=((0.0, 0.0), (0.03, 0.0), (0.06, 0.0)), sample_time=T0, v_max=V_MAX,
                w_max=W_MAX)
    for kwargs, field in (({"speed_law": "fast"}, "speed_law"), ({"direction": "both"}, "direction"),
                          ({"backward": True}, "backward"), ({"direction": "reverse", "backward": "yes"},
                                                             "backward")):
        with pytest.raises(ValueError, match=f"^{field}: ") as info:
            GainProblem(**base, **kwargs)
        assert "\n" not in str(info.value)
    for kwargs, field in (({"speed_law": "eq7"}, "speed_law"), ({"direction": "backwards"}, "direction")):
        with pytest.raises(ValueError, match=f"^{field}: "):
            ConstrainedController(Limits(V_MAX, W_MAX), T0, **kwargs)


def test_spec_builds_the_options_and_preview_passes_them_on():
    from boundtrack.spec import load_spec, with_changes

    spec = with_changes(load_spec("paper-4.1-square"), {("controller", "speed_law"): "projected",
                                                        ("controller", "direction"): "reverse",
                                                        ("controller", "preview"): 0.5})
    ctl = spec.build_controller()
    assert isinstance(ctl, ConstrainedController)
    assert (ctl.speed_law, ctl.direction, ctl.preview) == ("projected", "reverse", 0.5)
    with pytest.raises(ValueError, match="speed_law"):
        with_changes(load_spec("paper-4.1-square"), {("controller", "speed_law"): "eq7"})


def test_tuning_searches_the_options_and_candidate_0_is_the_paper():
    from boundtrack.experiments.compare.tuning import candidates

    cands = candidates("boundtrack", 40)
    assert cands[0] == {}
    assert {c["speed_law"] for c in cands[1:]} == {"paper", "projected"}
    assert {c["direction"] for c in cands[1:]} == {"forward", "reverse"}


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "boundtrack", *args], capture_output=True, text=True)


def test_cli_reverse_and_forward_only_flags(tmp_path):
    out = _cli("run", "paper-4.1-square", "--reverse", "--set", "controller.speed_law=projected", "--no-figures",
               "--name", "rev", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "rev" / "summary.json").read_text())
    text = json.dumps(summary)
    assert '"direction": "reverse"' in text and '"speed_law": "projected"' in text
    bad = _cli("run", "paper-4.1-square", "--forward-only", "--controller", "kanayama", "--no-figures",
               "--out", str(tmp_path / "k"))
    assert bad.returncode == 2
    # The option given is named (a direction is an option of the constrained controller only).
    assert bad.stderr.startswith("boundtrack: error: --forward-only: not an option of controller kind 'kanayama'")
    assert len(bad.stderr.strip().splitlines()) == 1, bad.stderr

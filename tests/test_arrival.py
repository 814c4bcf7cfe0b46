"""The arrival past a reference's end (control/arrival.py): at rest at the last point, inside every limit.

The property: on random smooth references (the project's generator), with any option of the constrained
controller and velocity errors up to 3 %, 100 s after the end the robot is within ``goal_tolerance`` of the last
point, the commands are ``V = W = 0`` exactly from the first ``arrived`` sample on, the final heading is within
``heading_tolerance`` when asked, and no command breaks an enabled limit (the run's own violation count).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from boundtrack.control import ConstrainedController, PreviewController, Status
from boundtrack.control.arrival import Arrival, ArrivalSettings, braking_speed, stopping_distance
from boundtrack.control.presets import PRESETS
from boundtrack.core.law import GainProblem
from boundtrack.core.limits import violations
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference, from_segments, random_smooth
from boundtrack.sim import ArcPlant, EulerPlant, simulate
from boundtrack.solvers import solve_gains
from conftest import examples


@dataclass
class RelativeNoise:
    """The plant applies ``V (1 + sigma n1)``, ``W (1 + sigma n2)``, n ~ N(0, 1) clipped to +-1: a velocity
    error of at most ``sigma`` (a zero command is applied as zero)."""

    sigma: float
    rng: np.random.Generator
    name: str = field(default="relative-noise")

    def apply(self, n: int, v: float, w: float, reference: Reference) -> tuple[float, float]:
        a, b = np.clip(self.rng.normal(0.0, 1.0, 2), -1.0, 1.0)
        return v * (1.0 + self.sigma * float(a)), w * (1.0 + self.sigma * float(b))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _run_past_end(ctl: ConstrainedController, ref: Reference, *, plant: str = "euler", noise: float = 0.0,
                  seed: int = 0, after: float = 100.0, start: tuple[float, float, float] | None = None):
    t0 = ref.sample_time
    if start is None:
        start = (float(ref.xy[0, 0]), float(ref.xy[0, 1]), float(ref.theta[0]))
    dist = RelativeNoise(noise, np.random.default_rng(seed)) if noise else None
    plant_ = (EulerPlant if plant == "euler" else ArcPlant)(t0)
    return simulate(ctl, plant_, ref, start, steps=len(ref) + int(round(after / t0)), disturbance=dist)


OPTIONS = st.fixed_dictionaries({
    "speed_law": st.sampled_from(["paper", "projected"]),
    "direction": st.sampled_from(["forward", "reverse"]),
    "preview": st.sampled_from([None, 0.5, 0.8919]),
    "observer": st.sampled_from([0.0, 0.1716, 0.5]),
    "goal_heading": st.booleans(),
    "goal_tolerance": st.sampled_from([0.02, 0.05, 0.1]),
})


@settings(max_examples=examples(60))
@given(seed=st.integers(0, 2**32 - 1), duration=st.floats(8.0, 40.0), t0=st.sampled_from([0.05, 0.1, 0.2]),
       robot=st.sampled_from(["none", "accel", "accel+wheels"]), options=OPTIONS,
       plant=st.sampled_from(["euler", "arc"]), noise=st.sampled_from([0.0, 0.01, 0.03]),
       offset=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-1.0, 1.0)))
@example(seed=0, duration=60.0, t0=0.1, robot="none", options={"speed_law": "paper", "direction": "forward",
         "preview": None, "observer": 0.0, "goal_heading": False, "goal_tolerance": 0.05}, plant="euler", noise=0.0,
         offset=(0.0, 0.0, 0.0))  # the paper's controller: 0.93 m away, stopped with status w_bound, before
def test_at_rest_at_the_last_point_100_s_after_the_end(seed, duration, t0, robot, options, plant, noise, offset):
    rng = np.random.default_rng(seed)
    limits = Limits(0.5, 0.45)
    ref = random_smooth(rng, limits, t0, duration, start=(0.0, 0.0), theta0=float(rng.uniform(-math.pi, math.pi)))
    lim = {"none": Limits(0.5, 0.45), "accel": Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5),
           "accel+wheels": Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.5,
                                      track_width=0.38)}[robot]
    tol = options["goal_tolerance"]
    ctl = ConstrainedController(lim, t0, restart_tolerance=3.0 * tol, **options)
    start = (float(ref.xy[0, 0]) + offset[0], float(ref.xy[0, 1]) + offset[1], float(ref.theta[0]) + offset[2])
    run = _run_past_end(ctl, ref, plant=plant, noise=noise, seed=seed, start=start)
    n_end = len(ref)
    gx, gy = ref.xy[-1]
    x, y, th = run.meta["final_state"][:3]
    assert math.hypot(x - gx, y - gy) <= tol
    status = run["status"]
    arrived = np.flatnonzero(status == Status.ARRIVED)
    assert arrived.size and arrived[0] >= n_end  # never before the end
    first = arrived[0]
    assert np.all(status[first:] == Status.ARRIVED)
    assert np.all(run["v"][first:] == 0.0) and np.all(run["w"][first:] == 0.0)
    assert set(status[n_end:first]) <= {Status.APPROACH}
    if options["goal_heading"]:
        assert abs(_wrap(th - float(ref.theta[-1]))) <= ctl.arrival.heading_tolerance
    # every command, the way in included, inside every enabled limit (from rest before sample 0)
    assert all(v["count"] == 0 for v in violations(run["v"], run["w"], lim, t0).values())
    if options["direction"] == "forward":
        assert np.all(run["v"] >= 0.0)


def test_the_runs_of_the_reference_are_unchanged_by_the_arrival_options():
    # Arrival acts past the last sample only: a run of the reference's own length is the same whatever its
    # options, and a longer run agrees with it up to the last sample.
    ref = from_segments((0.0, 0.0), [(0.3, 0.0, 5.0), (0.3, 0.3, 5.0)], 0.1)
    lim = Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5)
    base = simulate(ConstrainedController(lim, 0.1), EulerPlant(0.1), ref, (0.1, -0.2, 0.3))
    other = simulate(ConstrainedController(lim, 0.1, goal_tolerance=0.2, restart_tolerance=0.4, goal_heading=True),
                     EulerPlant(0.1), ref, (0.1, -0.2, 0.3), steps=len(ref) + 50)
    for col in ("x", "y", "theta", "v", "w", "kv", "kw", "v_cmd", "w_cmd"):
        assert np.array_equal(base[col], other[col][: len(ref)], equal_nan=True), col
    assert Status.ARRIVED not in set(base["status"])


def test_the_issue_case_before_the_fix_is_what_the_tracking_law_alone_does():
    # Without the arrival (the NLP fed the held point from sample N on) the paper's controller is carried away:
    # the point is behind it and the NLP's answer is kv -> 1, V = W = 0, far from the point. This is the
    # behaviour the arrival replaces; the same reference and start with the controller's step end at rest.
    rng = np.random.default_rng(0)
    ref = random_smooth(rng, Limits(0.5, 0.45), 0.1, 30.0)
    start = (float(ref.xy[0, 0]), float(ref.xy[0, 1]), float(ref.theta[0]))
    state, plant = start, EulerPlant(0.1)
    for n in range(len(ref) + 600):
        sol = solve_gains(GainProblem(pose=state, ref=ref.window(n), sample_time=0.1, v_max=0.5, w_max=0.45))
        state = plant.step(state, sol.v, sol.w)
    gx, gy = ref.xy[-1]
    assert math.hypot(state[0] - gx, state[1] - gy) > 0.3
    final = _run_past_end(ConstrainedController(Limits(0.5, 0.45), 0.1), ref, after=60.0).meta["final_state"]
    assert math.hypot(final[0] - gx, final[1] - gy) <= 0.05


def test_hysteresis_noise_inside_the_restart_tolerance_never_restarts_it():
    ref = from_segments((0.0, 0.0), [(0.3, 0.0, 3.0)], 0.1)
    ctl = ConstrainedController(Limits(0.5, 0.45), 0.1)
    n = len(ref)
    gx, gy = ref.xy[-1]
    first = ctl.step((gx + 0.01, gy, 0.0), ref, n)
    assert (first.v, first.w, first.status) == (0.0, 0.0, Status.ARRIVED)
    rng = np.random.default_rng(1)
    for k in range(1, 500):  # pushed around inside 0.15 m: stays at rest
        r, a = 0.149 * rng.uniform(), rng.uniform(-math.pi, math.pi)
        cmd = ctl.step((gx + r * math.cos(a), gy + r * math.sin(a), rng.uniform(-3, 3)), ref, n + k)
        assert (cmd.v, cmd.w, cmd.status) == (0.0, 0.0, Status.ARRIVED)
    pushed = ctl.step((gx + 0.2, gy, 0.0), ref, n + 500)  # beyond: drives back
    assert pushed.status == Status.APPROACH and pushed.w != 0.0
    run = simulate(ctl, EulerPlant(0.1), ref, (gx + 0.3, gy - 0.2, 1.0), steps=n + 300)
    assert run["status"][-1] == Status.ARRIVED
    assert math.hypot(run["x"][-1] - gx, run["y"][-1] - gy) <= 0.05


def test_arrival_brakes_inside_the_robot_limits_and_stops_short_of_passing_the_point():
    # The robot passes the last sample at 0.4 m/s; with a_max = 0.5 m/s^2 it cannot stop at once.
    ref = from_segments((0.0, 0.0), [(0.4, 0.0, 5.0)], 0.1)
    lim = Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5, wheel_speed_max=0.5, track_width=0.4)
    for direction in ("forward", "reverse"):
        run = _run_past_end(ConstrainedController(lim, 0.1, direction=direction), ref, after=60.0)
        assert all(v["count"] == 0 for v in violations(run["v"], run["w"], lim, 0.1).values())
        gx, gy = ref.xy[-1]
        assert math.hypot(run["x"][-1] - gx, run["y"][-1] - gy) <= 0.05
        assert run["status"][-1] == Status.ARRIVED


def test_braking_speed_and_stopping_distance_are_the_euler_ramp():
    t0, a = 0.1, 0.5
    for speed in (0.0, 0.01, 0.05, 0.051, 0.22, 0.4999):
        travelled, v = 0.0, speed
        while v > 0.0:  # the ramp limit_command sends: one step of a T0 per sample, to 0
            v = max(0.0, v - a * t0)
            travelled += t0 * v
        assert stopping_distance(speed, a, t0) == pytest.approx(travelled, abs=1e-15)
        # braking_speed(d) brakes within d counting its own sample: T0 v + stopping_distance(v) <= d
        if speed:
            d = t0 * speed + stopping_distance(speed, a, t0)
            assert braking_speed(d, a, t0) >= speed - 1e-12
    assert stopping_distance(0.3, None, t0) == 0.0 and braking_speed(0.1, None, t0) == math.inf


def test_goal_heading_turns_in_place_to_the_last_heading():
    ref = from_segments((0.0, 0.0), [(0.3, 0.0, 3.0), (0.3, 0.4, 2.0)], 0.1)
    gx, gy = (float(c) for c in ref.xy[-1])
    goal_th = float(ref.theta[-1])
    for lim in (Limits(0.5, 0.45), Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5)):
        ctl = ConstrainedController(lim, 0.1, goal_heading=True, heading_tolerance=0.02)
        state, plant = (gx + 0.01, gy, goal_th + 2.5), EulerPlant(0.1)
        cmds = []
        for n in range(len(ref), len(ref) + 300):  # a user's loop past the end: on the point, facing away
            cmd = ctl.step(state, ref, n)
            cmds.append(cmd)
            state = plant.step(state, cmd.v, cmd.w)
        assert all(c.v == 0.0 for c in cmds)  # turned in place
        assert abs(_wrap(state[2] - goal_th)) <= 0.02
        assert (gx + 0.01, gy) == state[:2]
        assert cmds[-1].status == Status.ARRIVED and cmds[-1].w == 0.0
        assert any(c.status == Status.APPROACH for c in cmds)


def test_end_error_still_refuses_a_step_past_the_end():
    ref = from_segments((0.0, 0.0), [(0.3, 0.0, 1.0)], 0.1).with_end("error")
    ctl = ConstrainedController(Limits(0.5, 0.45), 0.1)
    ctl.step((0.0, 0.0, 0.0), ref, len(ref) - 1)
    with pytest.raises(ValueError, match="end policy is 'error'"):
        ctl.step((0.0, 0.0, 0.0), ref, len(ref))


def test_a_new_reference_starts_a_new_arrival():
    a = from_segments((0.0, 0.0), [(0.3, 0.0, 1.0)], 0.1)
    b = from_segments((0.0, 0.0), [(0.3, 0.0, 3.0)], 0.1)
    ctl = ConstrainedController(Limits(0.5, 0.45), 0.1)
    assert ctl.step(tuple(a.xy[-1]) + (0.0,), a, len(a)).status == Status.ARRIVED
    assert ctl.step(tuple(a.xy[-1]) + (0.0,), b, 5).status != Status.ARRIVED  # tracking b
    assert ctl.step(tuple(a.xy[-1]) + (0.0,), b, len(b)).status == Status.APPROACH  # b's end is 0.6 m on


@pytest.mark.parametrize(("kwargs", "field_"), [
    ({"goal_tolerance": 0.0}, "goal_tolerance"), ({"goal_tolerance": 0.2}, "restart_tolerance"),
    ({"heading_tolerance": -1.0}, "heading_tolerance"), ({"heading_tolerance": 4.0}, "heading_tolerance"),
    ({"restart_tolerance": math.nan}, "restart_tolerance"), ({"preview": 3.0}, "preview"),
    ({"kv_min": 1.5}, "kv_min"),
])
def test_bad_options_are_one_line_naming_the_option(kwargs, field_):
    with pytest.raises(ValueError, match=f"^{field_}: ") as info:
        ConstrainedController(Limits(0.5, 0.45), 0.1, **kwargs)
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="^preset: "):
        ConstrainedController.from_preset("fast", Limits(0.5, 0.45), 0.1)


def test_arrival_settings_are_validated_and_the_state_resets():
    with pytest.raises(ValueError, match="^restart_tolerance: "):
        ArrivalSettings(goal_tolerance=0.1, restart_tolerance=0.1)
    arr = Arrival(ArrivalSettings(), Limits(0.5, 0.45), None, 0.1, reverse=False)
    assert arr.step((0.0, 0.0, 0.0), (0.01, 0.0, 0.0), 0.0, 0.0)[4] == Status.ARRIVED
    arr.reset()
    assert not arr.arrived and not arr.captured


def test_preview_option_is_the_preview_wrapper_command_for_command():
    ref = from_segments((0.0, 0.0), [(0.3, 0.0, 6.0), (0.3, 1.2, 1.3), (0.3, 0.0, 6.0)], 0.1)
    lim = Limits(0.5, 0.45)
    own = simulate(ConstrainedController(lim, 0.1, preview=0.8), ArcPlant(0.1), ref, (0.0, 0.1, 0.0))
    wrapped = simulate(PreviewController(ConstrainedController(lim, 0.1), 0.45, margin=0.8), ArcPlant(0.1), ref,
                       (0.0, 0.1, 0.0))
    for col in ("x", "y", "theta", "v", "w", "kv", "kw"):
        assert np.array_equal(own[col], wrapped[col]), col


def test_tuned_is_the_preset_and_options_override_it():
    lim = Limits(0.5, 0.45)
    tuned = ConstrainedController.tuned(lim, 0.1)
    p = PRESETS["tuned"]
    assert (tuned.gains.kv_min, tuned.gains.kw_min, tuned.preview, tuned.speed_law, tuned.direction,
            tuned.observer, tuned.plan) == (p["kv_min"], p["kw_min"], p["preview"], p["speed_law"], p["direction"],
                                            p["observer"], p["plan"])
    assert ConstrainedController.tuned(lim, 0.1, kv_min=0.95).gains.kv_min == 0.95
    paper = ConstrainedController.from_preset("paper", lim, 0.1)
    ref = from_segments((0.0, 0.0), [(0.3, 0.0, 3.0), (0.3, 0.25, 3.0)], 0.1)
    a = simulate(paper, ArcPlant(0.1), ref, (0.2, 0.1, 0.0))
    b = simulate(ConstrainedController(lim, 0.1), ArcPlant(0.1), ref, (0.2, 0.1, 0.0))
    assert np.array_equal(a["v"], b["v"]) and np.array_equal(a["w"], b["w"])


def test_spec_preset_fills_in_and_explicit_options_win():
    from boundtrack.spec import load_spec, spec_from_dict, with_changes

    base = {"reference": {"kind": "segments", "segments": [[0.3, 0.0, 5.0]]}}
    spec = spec_from_dict({**base, "controller": {"preset": "tuned", "kv_min": 0.9}})
    c = spec.controller
    assert (c.kv_min, c.kw_min, c.preview, c.speed_law, c.direction, c.observer, c.plan) == (
        0.9, 0.8474, 0.8919, "projected", "reverse", 0.1716, 5.0)
    assert spec_from_dict(spec.model_dump(mode="json")) == spec  # the resolved spec reruns as itself
    changed = with_changes(load_spec("paper-4.4-nlp"), {("controller", "preset"): "tuned",
                                                        ("controller", "observer"): 0.3})
    assert (changed.controller.kv_min, changed.controller.observer) == (0.913, 0.3)
    back = with_changes(changed, {("controller", "preset"): "paper"})
    assert back.controller.model_dump(exclude={"preset"}) == load_spec("paper-4.4-nlp").controller.model_dump(
        exclude={"preset"})
    ctl = spec.build_controller()
    assert isinstance(ctl, ConstrainedController) and ctl.preview == 0.8919 and ctl.gains.kv_min == 0.9
    with pytest.raises(ValueError, match="preset"):
        spec_from_dict({**base, "controller": {"preset": "fast"}})
    with pytest.raises(ValueError, match="restart_tolerance"):
        spec_from_dict({**base, "controller": {"goal_tolerance": 0.3}})


def test_hold_after_runs_past_the_end_and_the_batched_engine_runs_it_too():
    from boundtrack.experiments.batched import execute_batch, unbatchable
    from boundtrack.experiments.run import execute
    from boundtrack.sim import batch
    from boundtrack.spec import load_spec, with_changes

    spec = load_spec("paper-4.4-nlp")
    held = with_changes(spec, {("run", "hold_after"): 30.0})
    ref = spec.build_reference()
    run, summary = execute(held)
    assert len(run) == len(ref) + 300 == summary["samples"]
    assert run["status"][-1] == Status.ARRIVED and summary["status_counts"][Status.ARRIVED] > 0
    assert unbatchable(spec) is None and unbatchable(held) is None
    if batch.available():  # the same arrival, compiled: every metric and status count equal
        got = execute_batch([held], [ref])[0]
        assert {k: v for k, v in got.items() if not k.startswith("solve_time")} == {
            k: v for k, v in summary.items() if k in got and not k.startswith("solve_time")}
    with pytest.raises(ValueError, match="hold_after"):
        with_changes(spec, {("run", "hold_after"): -1.0})


def test_cli_preset_and_hold_after(tmp_path, capsys):
    import json

    from boundtrack.cli.main import main

    rc = main(["run", "paper-4.4-nlp", "--preset", "tuned", "--hold-after", "10", "--no-figures", "--out",
               str(tmp_path)])
    assert rc == 0
    summary = json.loads((tmp_path / "paper-4.4-nlp" / "summary.json").read_text())
    assert summary["spec"]["controller"]["preset"] == "tuned"
    assert summary["spec"]["controller"]["speed_law"] == "projected"
    assert summary["spec"]["run"]["hold_after"] == 10.0
    assert summary["status_counts"]["arrived"] > 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:  # argparse's choices
        main(["run", "paper-4.4-nlp", "--preset", "fast"])
    assert info.value.code == 2
    assert main(["run", "paper-4.4-nlp", "--hold-after", "-1", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("boundtrack: error: --hold-after: ")


@settings(max_examples=examples(15))
@given(seed=st.integers(0, 2**32 - 1), n_points=st.integers(3, 7), reverse=st.booleans())
def test_a_path_ends_at_rest_at_its_last_point(seed, n_points, reverse):
    # from_path references end at rest (end_speed 0): the arrival takes over at the last sample
    from boundtrack.core.path import from_path

    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.uniform(-1.0, 1.0, n_points))  # a random polyline, legs of 0.5-1.5 m
    xy = np.cumsum(rng.uniform(0.5, 1.5, (n_points, 1)) * np.column_stack([np.cos(heading), np.sin(heading)]),
                   axis=0)
    lim = Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5)
    ref = from_path(xy, 0.1, lim)
    ctl = ConstrainedController(lim, 0.1, direction="reverse" if reverse else "forward", goal_heading=True)
    run = _run_past_end(ctl, ref, plant="arc", noise=0.03, seed=seed, after=60.0)
    gx, gy = ref.xy[-1]
    x, y, th = run.meta["final_state"][:3]
    assert math.hypot(x - gx, y - gy) <= 0.05
    assert abs(_wrap(th - float(ref.theta[-1]))) <= 0.05
    assert run["status"][-1] == Status.ARRIVED
    assert all(v["count"] == 0 for v in violations(run["v"], run["w"], lim, 0.1).values())

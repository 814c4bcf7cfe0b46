"""The batched engine: bit-identical to the scalar closed loop, never out of bounds.

The judge is the scalar loop itself (``simulate`` with ``ConstrainedController`` and the plant classes, then
``summarize``): every logged command, pose and metric must be equal (``==``, no tolerance), on the shipped
paper scenarios and on hypothesis-drawn robots (starts, limits, gain intervals, look-ahead modes,
``keep_curvature``, plants, disturbances, references of different lengths in one batch).
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boundtrack.control import ConstrainedController
from boundtrack.core.params import GainBounds, Limits
from boundtrack.core.reference import from_segments, square
from boundtrack.experiments.batched import batchable, execute_batch, fleet, unbatchable
from boundtrack.experiments.executor import Executor
from boundtrack.experiments.run import execute
from boundtrack.experiments.sweep import METRICS, WALL_CLOCK, SweepSettings, Vary, run_sweep
from boundtrack.sim import batch, metrics
from boundtrack.sim.disturbance import ProportionalToReference, WheelSlip
from boundtrack.sim.loop import COLUMNS, simulate
from boundtrack.sim.metrics import summarize
from boundtrack.sim.plants import ActuatorLimits, ActuatorPlant, make_plant
from boundtrack.solvers import exact
from boundtrack.spec import load_spec, scenario_names, with_changes
from conftest import examples

pytestmark = pytest.mark.skipif(not batch.available(), reason="numba cannot compile the batched engine here")

WALL = ("solve_time_us",)


def assert_runs_equal(scalar, batched):
    for c in COLUMNS:
        if c in WALL:
            continue
        a, b = scalar[c], batched[c]
        assert a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), f"column {c} differs"
    assert scalar.meta["final_state"] == batched.meta["final_state"]


def assert_summaries_equal(scalar, batched):
    """Every key of either summary is in the other, with an equal value of the same type (a scalar summary
    from ``execute`` adds the run's name, description, version and spec, and what the reference itself asks:
    ``reference_violations``, a path's ``path``; none of them is a metric of the run)."""
    extra = {"name", "description", "boundtrack_version", "spec", "reference_violations", "path"}
    assert set(batched) == set(scalar) - extra, set(batched) ^ (set(scalar) - extra)
    for k, v in batched.items():
        if not k.startswith("solve_time_us"):
            assert v == scalar[k] and type(v) is type(scalar[k]), f"{k}: {v!r} != {scalar[k]!r}"


def assert_in_bounds(res, limits):
    """Every command sent is inside the bounds (V >= 0 unless the robot may reverse)."""
    for i, (v_max, w_max) in enumerate(limits):
        n = int(res.metrics["samples"][i])
        v = res.log[i, batch.LOG_COLUMNS.index("v"), :n]
        w = res.log[i, batch.LOG_COLUMNS.index("w"), :n]
        v_lo = -v_max if res.fleet.settings[i]["direction"] == exact.REVERSE else 0.0
        assert np.all(v >= v_lo) and np.all(v <= v_max) and np.all(np.abs(w) <= w_max)


#: The tuned controller of the README (tuning.json).
TUNED = {("controller", "kv_min"): 0.913, ("controller", "kw_min"): 0.8474, ("controller", "preview"): 0.8919,
         ("controller", "speed_law"): "projected", ("controller", "direction"): "reverse",
         ("controller", "observer"): 0.1716}
#: A reference that stops and turns in place twice (V = 0, W != 0 segments: pd(n+1) = pd(n), heading turning).
TURNING = {"kind": "segments", "segments": [[0.3, 0.0, 3.0], [0.0, 0.4, 2.5], [0.3, 0.0, 3.0], [0.0, -0.45, 2.0],
                                            [0.25, 0.1, 3.0]]}


def paper_variants():
    """Every shipped scenario the engine runs, and each with the options the engine covers changed."""
    out = []
    for name in scenario_names():
        spec = load_spec(name)
        if batchable(spec):
            out.append(spec)
    base = load_spec("paper-4.1-square")
    for changes in ({("controller", "heading_lookahead"): "previous"}, {("controller", "heading_lookahead"): "same"},
                    {("controller", "keep_curvature"): True}, {("plant", "kind"): "euler"},
                    {("disturbance",): {"kind": "slip", "slip_v": 0.1, "slip_w": -0.05}},
                    {("disturbance",): {"kind": "eq26", "factor": 0.2}},
                    {("plant", "actuator_v_max"): 0.4, ("plant", "actuator_w_max"): 0.3},
                    {("controller", "speed_law"): "projected"},
                    {("limits", "a_max"): 0.5, ("limits", "alpha_max"): 1.5},
                    {("limits", "wheel_speed_max"): 0.45, ("limits", "track_width"): 0.381},
                    {("controller", "speed_law"): "projected", ("limits", "a_max"): 0.4,
                     ("limits", "wheel_speed_max"): 0.5, ("limits", "track_width"): 0.381},
                    {("controller", "direction"): "reverse"}, {("controller", "observer"): 0.3},
                    {("controller", "preview"): 0.9},
                    {("disturbance",): {"kind": "eq26", "factor": 0.1}, ("controller", "observer"): 0.5},
                    # The tuned controller of the README (tuning.json), and with the robot limits too.
                    {("controller", "kv_min"): 0.913, ("controller", "kw_min"): 0.8474, ("controller", "preview"):
                     0.8919, ("controller", "speed_law"): "projected", ("controller", "direction"): "reverse",
                     ("controller", "observer"): 0.1716},
                    {("controller", "kv_min"): 0.913, ("controller", "kw_min"): 0.8474, ("controller", "preview"):
                     0.8919, ("controller", "speed_law"): "projected", ("controller", "direction"): "reverse",
                     ("controller", "observer"): 0.1716, ("limits", "a_max"): 0.5, ("limits", "alpha_max"): 1.5,
                     ("limits", "wheel_speed_max"): 0.6, ("limits", "track_width"): 0.381},
                    {("controller", "kv_min"): 0.3, ("controller", "kw_min"): 0.1},
                    {("start",): (3.0, -2.0, 2.5), ("metrics", "steady_after"): None},
                    # Past the end (the arrival), and references that turn in place.
                    {("run", "hold_after"): 6.0}, {**TUNED, ("run", "hold_after"): 6.0},
                    {("run", "hold_after"): 8.0, ("controller", "goal_heading"): True,
                     ("controller", "direction"): "reverse", ("start",): (2.0, 3.0, 1.0)},
                    {("reference",): TURNING, ("run", "hold_after"): 3.0},
                    {**TUNED, ("reference",): TURNING, ("limits", "a_max"): 0.5, ("limits", "alpha_max"): 1.5,
                     ("run", "hold_after"): 3.0, ("disturbance",): {"kind": "eq26", "factor": 0.1}},
                    {("reference",): TURNING, ("controller", "observer"): 0.4, ("plant", "kind"): "euler"},
                    # The floor planning: alone, tuned, with robot limits, preview and a disturbance, past the end.
                    {("controller", "plan"): 3.0, ("start",): (2.0, -1.0, 2.5)},
                    {**TUNED, ("controller", "plan"): 5.0, ("start",): (-1.0, 2.0, -2.0)},
                    {**TUNED, ("controller", "plan"): 2.0, ("limits", "a_max"): 0.5, ("limits", "alpha_max"): 1.5,
                     ("disturbance",): {"kind": "eq26", "factor": 0.1}, ("run", "hold_after"): 4.0,
                     ("plant", "kind"): "pioneer"},
                    # Every plant: the Pioneer models, and inside the actuators.
                    {("plant", "kind"): "pioneer"}, {**TUNED, ("plant", "kind"): "pioneer-p3dx"},
                    {("plant",): {"kind": "actuator", "base": "pioneer"}, ("limits", "a_max"): 0.5,
                     ("limits", "alpha_max"): 1.5, ("limits", "wheel_speed_max"): 0.6,
                     ("limits", "track_width"): 0.381},
                    {**TUNED, ("plant",): {"kind": "actuator", "base": "arc"}, ("limits", "a_max"): 0.4,
                     ("run", "hold_after"): 4.0}):
        out.append(with_changes(base, changes).model_copy(update={"name": "variant"}))
    return out


def test_paper_scenarios_are_bit_identical_to_the_scalar_loop_and_in_bounds():
    specs = paper_variants()
    assert len(specs) >= 34
    refs = [s.build_reference() for s in specs]
    robots, distinct = fleet(specs, refs)
    res = batch.simulate_batch(robots, distinct, logs=True)
    assert len({len(r) for r in distinct}) > 1  # references of different lengths, padded in one batch
    for i, (spec, ref) in enumerate(zip(specs, refs, strict=True)):
        run, summary = execute(spec, reference=ref)
        assert_runs_equal(run, res.run(i, spec.name))
        assert_summaries_equal(summary, res.summary(i))
    assert_in_bounds(res, [(s.limits.v_max, s.limits.w_max) for s in specs])
    # Not vacuous: the variants turn in place, approach the end and arrive.
    for status in ("turn", "arrived"):
        assert res.metrics[f"status_{status}"].sum() > 0, status
    # The metrics-only mode (no N x L logs) gives the same metrics.
    alone = batch.simulate_batch(robots, distinct, logs=False, threads=1)
    assert alone.log is None
    for k in batch.METRICS:
        assert np.array_equal(alone.metrics[k], res.metrics[k], equal_nan=True), k


_REFS = [square((1.0, 1.0), 1.0, 0.3, 0.1, laps=1.0),
         from_segments((0.5, -0.5), [(0.3, 0.0, 3.0), (0.3, 0.4, 6.0), (0.2, -0.45, 4.0)], 0.1),
         from_segments((0.0, 0.0), [(0.45, 0.2, 2.0)], 0.1),
         from_segments((0.0, 0.0), [(0.3, 0.0, 2.0), (0.0, 0.45, 2.0), (0.3, 0.1, 2.0)], 0.1)]  # turns in place
_HOLD = 25  # samples past the end of a held reference


def _held(ref):
    """``ref`` with ``_HOLD`` samples of its last row after it: what ``simulate`` logs past the end."""
    k = np.minimum(np.arange(len(ref) + _HOLD), len(ref) - 1)
    return type(ref)(ref.sample_time, ref.t[0] + ref.sample_time * np.arange(len(k)), ref.xy[k], ref.theta[k],
                     ref.v[k], ref.w[k])


_ALL = _REFS + [_held(r) for r in _REFS]  # the references, then each held past its end

robot = st.fixed_dictionaries({
    "ref": st.integers(0, len(_REFS) - 1),
    "start": st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-7, 7)),
    "limits": st.tuples(st.floats(0.2, 1.0), st.floats(0.2, 2.0)),
    "kv": st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)).map(sorted),
    "kw": st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)).map(sorted),
    "mode": st.sampled_from(["predict", "previous", "same"]),
    "keep": st.booleans(),
    "plant": st.sampled_from(["euler", "arc", "pioneer", "pioneer-p3dx"]),
    "actuated": st.booleans(),  # inside the actuators (where there are robot limits)
    "dist": st.sampled_from([("none", 0.0, 0.0), ("eq26", 0.1, 0.0), ("slip", 0.05, -0.1)]),
    "actuator": st.sampled_from([(math.inf, math.inf), (0.25, 0.3)]),
    "law": st.sampled_from(["paper", "projected"]),
    "direction": st.sampled_from(["forward", "reverse"]),
    "observer": st.sampled_from([0.0, 0.4]),
    # a_max, alpha_max, wheel_speed_max, track_width (a Pioneer 3-DX's track width)
    "robot": st.sampled_from([(None,) * 4, (0.5, 1.5, None, None), (None, None, 0.45, 0.381),
                              (0.4, None, 0.5, 0.381)]),
    "hold": st.booleans(),  # run _HOLD samples past the end: the arrival
    "goal_heading": st.booleans(),
    "plan": st.sampled_from([0.0, 0.0, 1.0, 3.0]),  # the floor planning's window, s
})


@settings(max_examples=examples(40))
@given(st.lists(robot, min_size=1, max_size=5))
def test_random_robots_are_bit_identical_to_the_scalar_loop(robots):
    fl = batch.Fleet.build(
        [r["ref"] + len(_REFS) * r["hold"] for r in robots], [r["start"] for r in robots],
        control_reference=[r["ref"] for r in robots], goal_heading=[r["goal_heading"] for r in robots],
        limits=[r["limits"] for r in robots],
        gains=[(r["kv"][0], r["kw"][0], r["kv"][1], r["kw"][1]) for r in robots],
        heading_lookahead=[r["mode"] for r in robots], keep_curvature=[r["keep"] for r in robots],
        plant=[r["plant"] for r in robots], disturbance=[r["dist"][0] for r in robots],
        actuated=[r["actuated"] and r["robot"] != (None,) * 4 for r in robots],
        disturbance_params=[r["dist"][1:] for r in robots], actuator=[r["actuator"] for r in robots],
        speed_law=[r["law"] for r in robots], direction=[r["direction"] for r in robots],
        observer=[r["observer"] for r in robots], plan=[r["plan"] for r in robots],
        **{k: [r["robot"][j] for r in robots] for j, k in enumerate(("a_max", "alpha_max", "wheel_speed_max",
                                                                      "track_width"))})
    res = batch.simulate_batch(fl, _ALL, logs=True)
    for i, r in enumerate(robots):
        lim = Limits(*r["limits"]) if r["robot"] == (None,) * 4 else Limits(*r["limits"], *r["robot"])
        ctl = ConstrainedController(lim, 0.1, gains=GainBounds(r["kv"][0], r["kw"][0], r["kv"][1], r["kw"][1]),
                                    heading_lookahead=r["mode"], keep_curvature=r["keep"], speed_law=r["law"],
                                    direction=r["direction"], observer=r["observer"], goal_heading=r["goal_heading"],
                                    plan=r["plan"])
        kind, a, b = r["dist"]
        dist = {"none": None, "eq26": ProportionalToReference(a), "slip": WheelSlip(a, b)}[kind]
        act = None if math.isinf(r["actuator"][0]) else ActuatorLimits(*r["actuator"])
        ref = _REFS[r["ref"]]
        plant = make_plant(r["plant"], 0.1)
        if r["actuated"] and r["robot"] != (None,) * 4:
            plant = ActuatorPlant(plant, lim)
        run = simulate(ctl, plant, ref, r["start"], disturbance=dist, actuator=act, limits=lim,
                       steps=len(ref) + _HOLD * r["hold"])
        assert_runs_equal(run, res.run(i))
        assert_summaries_equal(summarize(run), res.summary(i))
    assert_in_bounds(res, [r["limits"] for r in robots])


@settings(max_examples=examples(200))
@given(st.lists(st.floats(-1e6, 1e6), max_size=1200), st.integers(0, 40))
def test_pairwise_sum_is_numpy_s(values, lo):
    a = np.array(values, dtype=float)
    lo = min(lo, a.size)
    assert metrics._pairwise(a, lo, a.size - lo) == np.sum(a[lo:])  # numpy is the reference


def test_what_is_not_batchable_says_why():
    base = load_spec("paper-4.4-nlp")
    cases = {("controller",): {"kind": "kanayama"}, ("controller", "method"): "slsqp",
             ("run", "strict_reference"): True, ("disturbance",): {"kind": "gaussian"}}
    for path, value in cases.items():
        why = unbatchable(with_changes(base, {path: value}))
        assert why is not None and path[-1].split(".")[-1] in why + " kind method"
    assert unbatchable(base) is None and batchable(base)
    with pytest.raises(ValueError, match="not batchable"):
        fleet([with_changes(base, {("controller",): {"kind": "mpc"}})], [base.build_reference()])


def test_fleet_rejects_bad_settings_naming_them():
    with pytest.raises(ValueError, match="gains"):
        batch.Fleet.build([0], [(0, 0, 0)], gains=(0.9, 0.9, 0.5, 1.0))
    with pytest.raises(ValueError, match="plant"):
        batch.Fleet.build([0], [(0, 0, 0)], plant="unicycle")
    with pytest.raises(ValueError, match="actuated"):
        batch.Fleet.build([0], [(0, 0, 0)], actuated=True)  # the actuators need a robot limit to enforce
    with pytest.raises(ValueError, match="start"):
        batch.Fleet.build([0, 0], [(0, 0, 0)] * 3)
    with pytest.raises(ValueError, match="reference"):
        batch.simulate_batch(batch.Fleet.build([1], [(0, 0, 0)]), _REFS[:1])


def _rows(path):
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k not in WALL_CLOCK} for r in csv.DictReader(fh)]


def test_a_batched_sweep_equals_the_scalar_sweep_and_resumes(tmp_path):
    # Batchable runs (euler, arc) and others (pioneer plant, fixed-gain controller) mixed in the same chunks.
    vary = (Vary.parse("limits.w_max=0.35,0.45"), Vary.parse("plant.kind=euler,arc,pioneer"))
    common = {"scenarios": ("paper-4.4-nlp", "paper-4.1-line-circle", "paper-4.4-fixed"), "vary": vary,
              "chunk": 4, "figures": False}
    with Executor(workers=0) as ex:
        scalar = run_sweep(tmp_path / "scalar", SweepSettings(**common, batched=False), executor=ex)
        batched = run_sweep(tmp_path / "batched", SweepSettings(**common), executor=ex)
        assert _rows(tmp_path / "batched" / "sweep.csv") == _rows(tmp_path / "scalar" / "sweep.csv")
        # Resume: a batched rerun of the scalar sweep after losing half of its tasks, and the reverse.
        for folder, settings_ in (("scalar", SweepSettings(**common)),
                                  ("batched", SweepSettings(**common, batched=False))):
            tasks = sorted(p for p in (tmp_path / folder / "tasks").glob("chunk-*.json"))
            for p in tasks[::2]:
                p.unlink()
            again = run_sweep(tmp_path / folder, settings_, executor=ex)
            assert again.throughput.resumed == len(tasks) - len(tasks[::2])
            assert _rows(tmp_path / folder / "sweep.csv") == _rows(tmp_path / "scalar" / "sweep.csv")
    assert len(scalar.rows) == len(batched.rows) == 18
    assert {k for k in METRICS if k not in WALL_CLOCK} <= set(_rows(tmp_path / "batched" / "sweep.csv")[0])


def test_execute_batch_matches_execute_for_batchable_specs():
    specs = [load_spec("paper-4.4-nlp"), with_changes(load_spec("figure-eight"), {("controller", "kv_min"): 0.6})]
    refs = [s.build_reference() for s in specs]
    for spec, ref, got in zip(specs, refs, execute_batch(specs, refs, threads=2), strict=True):
        assert_summaries_equal(execute(spec, reference=ref)[1], got)


def test_execute_many_runs_batchable_specs_batched_and_the_others_through_execute():
    from boundtrack.experiments.run import execute_many

    base = load_spec("paper-4.4-nlp")
    specs = [base, with_changes(base, {("controller",): {"kind": "kanayama"}}),
             with_changes(base, {("run", "hold_after"): 3.0, ("plant", "kind"): "pioneer"})]
    refs = [s.build_reference() for s in specs]
    got = execute_many(specs, refs)
    assert "spec" not in got[0] and "spec" in got[1]  # the kanayama run went through execute, the others not
    for spec, ref, summary in zip(specs, refs, got, strict=True):
        scalar = execute(spec, reference=ref)[1]
        assert {k: v for k, v in summary.items() if not k.startswith("solve_time")} == {
            k: scalar[k] for k in summary if not k.startswith("solve_time")}
    assert execute_many(specs, refs, batched=False)[0]["spec"] == execute(base, reference=refs[0])[1]["spec"]

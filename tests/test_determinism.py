"""Same inputs -> bit-identical run columns (Gymnasium-style determinism test)."""

from __future__ import annotations

import numpy as np

from boundtrack.control import ConstrainedController, FixedGainController
from boundtrack.core.params import Limits
from boundtrack.core.reference import square
from boundtrack.sim import make_plant, simulate
from boundtrack.sim.disturbance import GaussianNoise

DETERMINISTIC = ("t", "x", "y", "theta", "x_ref", "y_ref", "theta_ref", "v_cmd", "w_cmd", "v", "w",
                 "v_applied", "w_applied", "kv", "kw", "status", "error")


def _run(ctrl, plant, seed=None):
    ref = square((1.0, 1.0), 2.0, 0.3, 0.1, laps=1)
    dist = None if seed is None else GaussianNoise(0.01, 0.01, np.random.default_rng(seed))
    return simulate(ctrl, make_plant(plant, 0.1), ref, (0.0, 0.0, 0.3), disturbance=dist)


def test_same_inputs_bit_identical_columns():
    for plant in ("arc", "pioneer"):
        for mode in ("predict", "previous"):
            c = ConstrainedController(Limits(0.5, 0.45), 0.1, heading_lookahead=mode)
            a, b = _run(c, plant), _run(c, plant)  # same controller object: reset() must clear its state
            for col in DETERMINISTIC:
                assert np.array_equal(a[col], b[col]), (plant, mode, col)
    a = _run(FixedGainController(None, 0.1), "euler", seed=4)
    b = _run(FixedGainController(None, 0.1), "euler", seed=4)
    c = _run(FixedGainController(None, 0.1), "euler", seed=5)
    for col in DETERMINISTIC:
        assert np.array_equal(a[col], b[col]), col
    assert not np.array_equal(a["x"], c["x"])

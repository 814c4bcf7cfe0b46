"""What the constrained controller does after its reference ends: 100 s past the last sample, how far from the
last point is the robot, and is it at rest?

The cases: 6 random smooth references (``kind = "random"``, seed 2026, indices 0-5, 60 s), each with the paper's
bounds alone and with the robot limits a_max = 0.5 m/s^2, alpha_max = 1.5 rad/s^2, each without and with a 3 %
velocity error (the plant applies V (1 + 0.03 n1), W (1 + 0.03 n2), n ~ N(0, 1) clipped to +-1), on the Euler
plant from the reference's first point: 24 cases per controller setting, for the paper's settings and the tuned
preset. "At rest" is V = W = 0 sent over the last 10 s.

    python benchmarks/arrival.py           # the table, about 20 s
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from boundtrack.control import ConstrainedController
from boundtrack.core.params import GainBounds, Limits
from boundtrack.core.reference import Reference
from boundtrack.sim import EulerPlant, simulate
from boundtrack.spec.models import BuildContext, LimitsSpec, RandomReference

T0, AFTER, TOLERANCE = 0.1, 100.0, 0.05
#: The tuned settings of the latest full comparison (docs/results.md), written out so that this script also
#: runs against versions without the ``tuned`` preset.
TUNED = {"kv_min": 0.913, "kw_min": 0.8474, "preview": 0.8919, "speed_law": "projected", "direction": "reverse",
         "observer": 0.1716}


@dataclass
class RelativeNoise:
    """``V (1 + sigma n1)``, ``W (1 + sigma n2)`` with n ~ N(0, 1) clipped to +-1."""

    sigma: float
    rng: np.random.Generator
    name: str = field(default="relative-noise")

    def apply(self, n: int, v: float, w: float, reference: Reference) -> tuple[float, float]:
        a, b = np.clip(self.rng.normal(0.0, 1.0, 2), -1.0, 1.0)
        return v * (1.0 + self.sigma * float(a)), w * (1.0 + self.sigma * float(b))


def _controller(setting: str, limits: Limits) -> ConstrainedController:
    if setting == "paper":
        return ConstrainedController(limits, T0)
    opts = dict(TUNED)
    preview = opts.pop("preview")
    gains = GainBounds(opts.pop("kv_min"), opts.pop("kw_min"))
    try:
        return ConstrainedController(limits, T0, gains=gains, preview=preview, **opts)
    except TypeError:  # a version whose preview is a wrapper
        from boundtrack.control.preview import PreviewController

        inner = ConstrainedController(limits, T0, gains=gains, **opts)
        return PreviewController(inner, limits.w_max, margin=preview)  # type: ignore[return-value]


def cases(setting: str) -> list[dict[str, object]]:
    """One row per case: distance to the last point 100 s after the end, at rest, the last command."""
    rows = []
    ctx = BuildContext(sample_time=T0, limits=LimitsSpec())
    for lname, lim in (("paper", Limits(0.5, 0.45)), ("robot", Limits(0.5, 0.45, a_max=0.5, alpha_max=1.5))):
        for noise in (0.0, 0.03):
            for i in range(6):
                ref = RandomReference(seed=2026, index=i, duration=60.0).build(ctx)
                start = (float(ref.xy[0, 0]), float(ref.xy[0, 1]), float(ref.theta[0]))
                dist = RelativeNoise(noise, np.random.default_rng(i)) if noise else None
                run = simulate(_controller(setting, lim), EulerPlant(T0), ref, start,
                               steps=len(ref) + int(round(AFTER / T0)), disturbance=dist)
                gx, gy = ref.xy[-1]
                d = np.hypot(run["x"] - gx, run["y"] - gy)
                last = slice(len(run) - int(round(10.0 / T0)), None)
                rows.append({"limits": lname, "noise": noise, "index": i, "distance": float(d[-1]),
                             "farthest": float(np.max(d[len(ref):])),
                             "at_rest": bool(np.all(run["v"][last] == 0.0) and np.all(run["w"][last] == 0.0)),
                             "max_abs_w_last_10s": float(np.max(np.abs(run["w"][last]))),
                             "status": str(run["status"][-1])})
    return rows


def main() -> int:
    for setting in ("paper", "tuned"):
        rows = cases(setting)
        ok = sum(1 for r in rows if r["at_rest"] and r["distance"] <= TOLERANCE)
        dist = [float(r["distance"]) for r in rows]  # type: ignore[arg-type]
        print(f"{setting}: at rest within {TOLERANCE} m in {ok} of {len(rows)}; distance 100 s after the end: "
              f"median {np.median(dist):.3f} m, max {max(dist):.3f} m; farthest after the end "
              f"{max(float(r['farthest']) for r in rows):.3f} m; max |W| over the last 10 s "  # type: ignore[arg-type]
              f"{max(float(r['max_abs_w_last_10s']) for r in rows):.3f} rad/s; "  # type: ignore[arg-type]
              f"last statuses {sorted({str(r['status']) for r in rows})}")
        for r in rows:
            print(f"  {r['limits']:5s} noise {r['noise']:.2f} #{r['index']}: {r['distance']:.4f} m "
                  f"(farthest {r['farthest']:.3f}), at rest {r['at_rest']}, {r['status']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

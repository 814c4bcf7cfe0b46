"""The closed loop: controller, disturbance, actuator limits, plant, logged one row per sample (docs/design.md)."""

from __future__ import annotations

import time
from array import array
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from boundtrack.control.base import Controller
from boundtrack.core.params import Limits
from boundtrack.core.reference import Reference
from boundtrack.sim.disturbance import Disturbance
from boundtrack.sim.plants import ActuatedPlant, ActuatorLimits, Plant

#: Columns of a run's time series, in order (documented in docs/guide.md, "Output files").
COLUMNS: tuple[str, ...] = (
    "t", "x", "y", "theta", "x_ref", "y_ref", "theta_ref", "v_cmd", "w_cmd", "v", "w",
    "v_applied", "w_applied", "kv", "kw", "status", "error", "solve_time_us",
)


#: Columns logged per sample into the run's (N, 12) float64 log, in its order; the rest are derived after the
#: loop (``t``, the reference's ``x_ref, y_ref, theta_ref``, ``error``) or coded (``status``).
_LOGGED: tuple[str, ...] = ("x", "y", "theta", "v_cmd", "w_cmd", "v", "w", "v_applied", "w_applied", "kv", "kw",
                            "solve_time_us")


class RunColumns(Mapping[str, np.ndarray]):
    """A run's time series by column name, in :data:`COLUMNS` order, as :func:`simulate` stores it.

    Every column but ``status`` is a float64 array of shape (N,) (views into one log, never copies).
    ``status`` is held as ``status_codes`` (N,), small integers into ``status_names``; reading
    ``columns["status"]`` decodes it to an array of strings (``status_names[status_codes[n]]``, the dtype
    ``<U…`` of the longest name), as it always was. Decoding costs N x 4 x (longest name) bytes for each read;
    code that counts or writes statuses takes the codes (:meth:`RunResult.status_table`).
    """

    def __init__(self, arrays: Mapping[str, np.ndarray], status_codes: np.ndarray,
                 status_names: Sequence[str]) -> None:
        self._arrays = dict(arrays)
        self.status_codes = status_codes
        self.status_names = tuple(status_names)
        self._keys = [c for c in COLUMNS if c in self._arrays or c == "status"]
        self._keys += [c for c in self._arrays if c not in self._keys]

    def __getitem__(self, key: str) -> np.ndarray:
        if key == "status":
            return np.array(self.status_names, dtype=str)[self.status_codes]
        return self._arrays[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


@dataclass(frozen=True, eq=False)
class RunResult:
    """One run, time-major: row n holds the state at sample n, the reference at n and the commands of n.

    ``columns`` maps every name of :data:`COLUMNS` to an array of shape (N,): float64, and ``status`` an
    array of strings. From :func:`simulate` it is a :class:`RunColumns` (a read-only mapping that keeps the
    statuses as codes: see :meth:`status_table`); any mapping of arrays is accepted. ``error`` is
    ``|pd(n) - p(n)|`` (m); ``solve_time_us`` the controller's wall time per sample (microseconds).
    ``limits``: the bounds the run is judged against (None: unconstrained; a
    :class:`~boundtrack.core.params.Limits` adds the robot limits to the count of violations);
    ``v_applied, w_applied``: what the plant applied (after a disturbance, the actuator clipping, and an
    :class:`~boundtrack.sim.plants.ActuatorPlant`'s limits); ``spec``: the run specification it came from, if
    any (a :class:`boundtrack.spec.RunSpec`; this layer does not look inside it).
    """

    name: str
    sample_time: float
    columns: Mapping[str, np.ndarray]
    reference: Reference
    meta: dict[str, object] = field(default_factory=dict)
    limits: Limits | None = None
    spec: Any = None

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    def __len__(self) -> int:
        return int(self.columns["t"].size)

    def status_table(self) -> tuple[np.ndarray, tuple[str, ...]]:
        """The statuses as ``(codes, names)``: ``status[n] == names[codes[n]]``, codes an integer array (N,).

        Without decoding to strings when the columns are :class:`RunColumns`; otherwise from the string column
        (names sorted).
        """
        cols = self.columns
        if isinstance(cols, RunColumns):
            return cols.status_codes, cols.status_names
        names, codes = np.unique(np.asarray(cols["status"]), return_inverse=True)
        return codes.ravel(), tuple(str(x) for x in names.tolist())


def simulate(
    controller: Controller, plant: Plant, reference: Reference, start: tuple[float, float, float], *,
    disturbance: Disturbance | None = None, actuator: ActuatorLimits | None = None, name: str = "run",
    steps: int | None = None, limits: Limits | None = None, spec: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> RunResult:
    """Run ``controller`` on ``plant`` along ``reference`` from pose ``start``, for ``steps`` samples.

    ``steps`` defaults to the reference's length. ``limits`` (default: the controller's own, if it has
    any) and ``spec`` are recorded in the result. The controller's and plant's sample time must match the
    reference's. Deterministic: the only randomness is that of a disturbance's own generator.
    ``progress(done, total)``, if given, is called after every ~1 % of the samples and after the last one
    (the loop itself never prints).

    Memory: one preallocated (N, 12) float64 log written row by row, the statuses as one small integer per
    sample (:class:`RunColumns`), and the reference's own arrays for ``x_ref, y_ref, theta_ref`` (views when
    ``steps`` <= its length): about 100 bytes per sample, nothing per sample on the Python heap.
    """
    t0 = reference.sample_time
    if not isinstance(controller, Controller):  # a user's own: name what the protocol misses
        missing = [m for m in ("name", "sample_time", "limits", "reset", "warmup", "step")
                   if not hasattr(controller, m)]
        raise TypeError(f"controller: {type(controller).__name__} is not a boundtrack Controller (it has no "
                        f"{', '.join(missing)}; see boundtrack.Controller)")
    for who, obj in (("controller", controller), ("plant", plant)):
        if abs(obj.sample_time - t0) > 1e-12 * t0:
            raise ValueError(f"{who}.sample_time: {obj.sample_time} s differs from the reference's {t0} s")
    n_steps = len(reference) if steps is None else int(steps)
    if n_steps < 1:
        raise ValueError(f"steps: must be >= 1, got {n_steps}")
    reference.point(n_steps - 1)  # past the end under the 'error' policy: its ValueError before any work
    controller.reset()
    ctrl_step = controller.step
    state = plant.initial(start)
    log = np.empty((n_steps, len(_LOGGED)))
    codes = array("i", bytes(4 * n_steps))  # status code per sample, into `names`
    names: list[str] = []
    code_of: dict[str, int] = {}
    clock = time.perf_counter
    step = plant.step
    every = max(1, n_steps // 100)
    applied = plant.applied if isinstance(plant, ActuatedPlant) else None  # it reports what it applied
    for n in range(n_steps):
        pose = (state[0], state[1], state[2])
        tic = clock()
        cmd = ctrl_step(pose, reference, n)
        toc = clock()
        va, wa = cmd.v, cmd.w
        if disturbance is not None:
            va, wa = disturbance.apply(n, va, wa, reference)
        if actuator is not None:
            va, wa = actuator.apply(va, wa)
        state = step(state, va, wa)
        if applied is not None:
            va, wa = applied(state)
        log[n] = (pose[0], pose[1], pose[2], cmd.v_cmd, cmd.w_cmd, cmd.v, cmd.w, va, wa, cmd.kv, cmd.kw,
                  (toc - tic) * 1e6)
        code = code_of.get(cmd.status)
        if code is None:
            code = code_of[cmd.status] = len(names)
            names.append(cmd.status)
        codes[n] = code
        if progress is not None and ((n + 1) % every == 0 or n + 1 == n_steps):
            progress(n + 1, n_steps)
    status = np.frombuffer(codes, dtype=np.int32)
    if len(names) <= 256:
        status = status.astype(np.uint8)
    last = len(reference) - 1
    k_ref = slice(0, n_steps) if n_steps <= last + 1 else np.minimum(np.arange(n_steps), last)
    x_ref, y_ref = reference.xy[k_ref, 0], reference.xy[k_ref, 1]
    arrays = {c: log[:, j] for j, c in enumerate(_LOGGED)}
    arrays.update(t=reference.t[0] + t0 * np.arange(n_steps), x_ref=x_ref, y_ref=y_ref,
                  theta_ref=reference.theta[k_ref], error=np.hypot(x_ref - arrays["x"], y_ref - arrays["y"]))
    meta: dict[str, object] = {
        "controller": controller.name, "plant": plant.name,
        "disturbance": None if disturbance is None else disturbance.name, "final_state": list(state)}
    if limits is None:
        limits = controller.limits
    return RunResult(name=name, sample_time=t0, columns=RunColumns(arrays, status, names), reference=reference,
                     meta=meta, limits=limits, spec=spec)

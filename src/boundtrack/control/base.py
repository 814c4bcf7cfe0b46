"""The controller protocol every tracker in boundtrack implements, and the command it returns."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, Union, runtime_checkable

import numpy as np

from boundtrack.core.status import Status as Status  # re-exported: the one table lives in core

if TYPE_CHECKING:
    from boundtrack.core.reference import Reference

#: A robot pose ``(x m, y m, theta rad)``: a tuple (or sequence) of three numbers, or a numpy array of shape
#: (3,) or (3, 1) (simulators such as ir-sim return column states).
Pose = Union[tuple[float, float, float], np.ndarray]


class Command(NamedTuple):
    """What a controller decides at one sample.

    ``v, w`` (m/s, rad/s) are what is sent to the robot; ``v_cmd, w_cmd`` the law's output before any
    saturation; ``kv, kw`` the gains used (NaN for controllers without them); ``status`` one of
    :class:`Status`. A named tuple: immutable, and built in a quarter of a frozen dataclass's time (a control
    loop builds one per sample).
    """

    v: float
    w: float
    v_cmd: float
    w_cmd: float
    kv: float
    kw: float
    status: str


@runtime_checkable
class Controller(Protocol):
    """A tracker called once per sample.

    ``step(pose, reference, n)`` gets the robot pose ``(x m, y m, theta rad)`` at sample n (see :data:`Pose`)
    and the reference (whose sample time must equal the controller's); it returns the :class:`Command` for that
    sample. It is the only call a simulator or a robot's loop makes: there is no private fast path. ``n`` is
    required: a loop that forgot it would track sample 0 for ever. A controller with state (a previous
    heading or command, a warm start) refuses a sample before the previous call's on the same reference,
    which is a new run started without ``reset()`` (:class:`SampleOrder`); a repeated or a skipped sample is a
    real-time loop's (a late odometry, a reference clock that ran ahead) and is accepted.

    ``reset()`` forgets internal state (previous heading, warm starts) before a new run; ``warmup()`` builds
    what the first ``step`` would (a compiled kernel, a solver), so that the first sample is not slow;
    ``limits`` are the bounds of the commands it holds (:class:`~boundtrack.core.params.Limits`, or None if
    it holds none); ``name`` is its label in logs and tables.
    """

    name: str
    sample_time: float
    limits: Any

    def reset(self) -> None:
        """Forget the internal state (previous heading, warm starts) before a new run."""
        ...

    def warmup(self) -> None:
        """Build now what the first :meth:`step` would build (nothing, for most controllers)."""
        ...

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """The command for sample ``n`` of ``reference`` with the robot at ``pose`` (x m, y m, theta rad)."""
        ...


class SampleOrder:
    """The sample order of one controller's calls: :meth:`check` refuses a sample index before the previous
    call's on the same reference (a new run without ``reset()``, whose state would leak into it)."""

    __slots__ = ("_reference", "_n")

    def __init__(self) -> None:
        self._reference: object = None
        self._n = 0

    def reset(self) -> None:
        """A new run: any sample may come next."""
        self._reference = None

    def check(self, reference: object, n: int) -> None:
        """Record sample ``n`` of ``reference``; a one-line ``ValueError`` if it comes before the previous."""
        if reference is self._reference and n < self._n:
            raise ValueError(f"n: sample {n} after sample {self._n} of the same reference: call reset() before a "
                             "new run")
        self._reference, self._n = reference, n

    def state(self) -> tuple[object, int]:
        """What :meth:`restore` puts back (a warm-up's calls leave no trace)."""
        return self._reference, self._n

    def restore(self, state: tuple[object, int]) -> None:
        """Put back a :meth:`state`."""
        self._reference, self._n = state


def check_pose(pose: Pose) -> tuple[float, float, float]:
    """``pose`` as three finite floats, or a one-line ``ValueError`` naming ``pose``.

    Accepts a sequence of three numbers, or a numpy array of shape (3,) or (3, 1); refuses anything else.
    A tuple of three finite floats (the simulator's state) is returned as it is, at the cost of a type check.
    """
    if type(pose) is tuple and len(pose) == 3:
        x, y, th = pose
        if type(x) is float and type(y) is float and type(th) is float and math.isfinite(x + y + th):
            return pose
    if isinstance(pose, np.ndarray):
        if pose.shape not in ((3,), (3, 1)):
            raise ValueError(f"pose: expected shape (3,) or (3, 1), got an array of shape {pose.shape}")
        if not np.issubdtype(pose.dtype, np.number) or np.iscomplexobj(pose):
            raise ValueError(f"pose: expected real numbers, got an array of dtype {pose.dtype}")
        values: Any = pose.reshape(3).tolist()
    elif isinstance(pose, (str, bytes)):
        raise ValueError(f"pose: expected (x, y, theta), got {pose!r}")
    else:
        values = pose
    try:
        x, y, th = (float(p) for p in values)
    except (TypeError, ValueError):
        raise ValueError(f"pose: expected (x, y, theta), got {pose!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
        raise ValueError(f"pose: must be finite, got {(x, y, th)!r}")
    return x, y, th


def check_reference(reference: Reference, sample_time: float) -> None:
    """Refuse a reference sampled at another T0 than the controller's (the laws are discrete-time)."""
    if abs(reference.sample_time - sample_time) > 1e-12 * sample_time:
        raise ValueError(
            f"reference.sample_time: {reference.sample_time} s differs from the controller's {sample_time} s"
        )

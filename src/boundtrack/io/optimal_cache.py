"""On-disk cache of optimal-control solutions (:mod:`boundtrack.optimal`), one folder per problem key.

Layout: ``FOLDER/<key>/result.npz`` (``v, w, error`` (N,), ``states`` (N+1, 3), float64, bit-exact) and
``FOLDER/<key>/result.json`` (every scalar, the attempts, the limits, the key itself and the versions that
produced it). Each entry is written in a staging folder that is renamed into place whole
(:func:`boundtrack.io.atomic.staged_dir`), so a reader never sees half an entry. An entry that cannot be read
(or whose stored key differs from its folder name) is a miss, and is overwritten by the next ``put``.
"""

from __future__ import annotations

import json
import math
import platform
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack._version import __version__
from boundtrack.core.params import Limits, PathLimits
from boundtrack.io.atomic import staged_dir, write_json
from boundtrack.optimal import Attempt, OptimalResult

_ARRAYS = ("v", "w", "states", "error")
_SCALARS = ("iae", "iae_nlp", "status", "success", "iterations", "solve_seconds", "start", "message", "plant",
            "sample_time")


def _nan(x: Any) -> float:
    return math.nan if x is None else float(x)


class OptimalCache:
    """Results of :func:`boundtrack.optimal.optimal_tracking` by :func:`boundtrack.optimal.cache_key`, in ``folder``.

    Implements :class:`boundtrack.optimal.ResultCache`; the folder is created on the first ``put``.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)

    def _entry(self, key: str) -> Path:
        if not key or not all(ch in "0123456789abcdef" for ch in key):
            raise ValueError(f"key: expected a lowercase hex digest, got {key!r}")
        return self.folder / key

    def get(self, key: str) -> OptimalResult | None:
        """The stored result for ``key``, or None (no entry, or an unreadable one)."""
        entry = self._entry(key)
        try:
            meta = json.loads((entry / "result.json").read_text(encoding="utf-8"))
            with np.load(entry / "result.npz", allow_pickle=False) as data:
                arrays: dict[str, Any] = {k: np.array(data[k]) for k in _ARRAYS}
            if meta.get("key") != key:
                return None
            attempts = tuple(Attempt(**{**a, **{f: _nan(a[f]) for f in ("iae", "iae_nlp", "warm_iae")}})
                             for a in meta["attempts"])
            scal = {k: meta[k] for k in _SCALARS}
            scal["iae"], scal["iae_nlp"] = _nan(scal["iae"]), _nan(scal["iae_nlp"])
            lim = meta["limits"]
            limits = (Limits(lim["v_max"], lim["w_max"]) if set(lim) == {"v_max", "w_max"}
                      else PathLimits(**lim))
            return OptimalResult(**arrays, **scal, attempts=attempts, limits=limits)
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def put(self, key: str, result: OptimalResult) -> None:
        """Store ``result`` under ``key`` (atomically; replaces an existing entry)."""
        entry = self._entry(key)
        meta: dict[str, Any] = {k: getattr(result, k) for k in _SCALARS}
        meta.update(key=key, attempts=[asdict(a) for a in result.attempts],
                    limits=_limits_json(result.limits),
                    samples=int(result.v.size), versions=_versions())
        with staged_dir(entry) as tmp:
            arrays: dict[str, Any] = {k: np.asarray(getattr(result, k), dtype=np.float64) for k in _ARRAYS}
            np.savez(tmp / "result.npz", **arrays)
            write_json(tmp / "result.json", meta)


def _limits_json(limits: Limits | PathLimits) -> dict[str, float]:
    """The bounds, and the robot limits that are set (a PathLimits), by field name."""
    out = {"v_max": limits.v_max, "w_max": limits.w_max}
    if isinstance(limits, PathLimits):
        out.update({k: getattr(limits, k) for k in ("a_max", "alpha_max", "wheel_speed_max", "track_width")
                    if getattr(limits, k) is not None})
    return out


def _versions() -> dict[str, Any]:
    try:
        import casadi

        cas = getattr(casadi, "__version__", None)
    except ImportError:  # pragma: no cover - a result exists only if casadi ran
        cas = None
    return {"boundtrack": __version__, "casadi": cas, "numpy": np.__version__, "python": platform.python_version()}

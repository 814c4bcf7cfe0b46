"""On-disk cache of optimal-control solutions (:mod:`boundtrack.optimal`), one folder per problem key.

Layout: ``FOLDER/<key>/result.npz`` (``v, w, error`` (N,), ``states`` (N+1, 3), float64, bit-exact) and
``FOLDER/<key>/result.json`` (every scalar, the attempts, the limits, the key itself and the versions that
produced it). Each entry is written in a staging folder that is renamed into place whole
(:func:`boundtrack.io.atomic.staged_dir`), so a reader never sees half an entry. ``result.json`` carries a
SHA-256 ``digest`` of its other fields and of every array (dtype, shape and bytes): an entry that cannot be read,
whose stored key differs from its folder name, or whose digest does not match (a value edited, a file damaged or
swapped) is never used: it is a miss, recorded in :attr:`OptimalCache.rejected`, and is overwritten by the next
``put``.
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
import zipfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack._version import __version__
from boundtrack.core.params import ROBOT_LIMITS, Limits
from boundtrack.io.atomic import json_ready, staged_dir, write_json
from boundtrack.optimal import Attempt, OptimalResult

_ARRAYS = ("v", "w", "states", "error")
_SCALARS = ("iae", "iae_nlp", "status", "success", "iterations", "solve_seconds", "start", "message", "plant",
            "sample_time")


def _nan(x: Any) -> float:
    return math.nan if x is None else float(x)


def digest(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 (hex) of an entry: the canonical JSON of ``meta`` (its ``digest`` field left out) and each of
    :data:`_ARRAYS`' name, dtype, shape and bytes."""
    h = hashlib.sha256(json.dumps({k: v for k, v in json_ready(meta).items() if k != "digest"}, sort_keys=True,
                                  separators=(",", ":"), allow_nan=False).encode("utf-8"))
    for k in _ARRAYS:
        a = np.ascontiguousarray(arrays[k])
        h.update(f"\n{k}:{a.dtype.str}:{a.shape}\n".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class OptimalCache:
    """Results of :func:`boundtrack.optimal.optimal_tracking` by :func:`boundtrack.optimal.cache_key`, in ``folder``.

    Implements :class:`boundtrack.optimal.ResultCache`; the folder is created on the first ``put``.
    ``rejected``: one line per entry found but not used (named, with the reason), in the order found.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.rejected: list[str] = []

    def _entry(self, key: str) -> Path:
        if not key or not all(ch in "0123456789abcdef" for ch in key):
            raise ValueError(f"key: expected a lowercase hex digest, got {key!r}")
        return self.folder / key

    def get(self, key: str) -> OptimalResult | None:
        """The stored result for ``key``, or None: no entry, or one that is not used (unreadable, another
        key's, or its digest does not match its content; then a line in :attr:`rejected`)."""
        entry = self._entry(key)
        if not entry.exists():
            return None
        try:
            meta = json.loads((entry / "result.json").read_text(encoding="utf-8"))
            with open(entry / "result.npz", "rb") as fh, np.load(fh, allow_pickle=False) as data:
                arrays: dict[str, Any] = {k: np.array(data[k]) for k in _ARRAYS}
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as exc:
            return self._reject(entry, f"cannot be read ({type(exc).__name__})")
        if not isinstance(meta, dict) or meta.get("key") != key:
            return self._reject(entry, "holds another problem's result")
        if meta.get("digest") != digest(meta, arrays):
            return self._reject(entry, "its content does not match its digest (edited, damaged or written by "
                                       "an older version)")
        try:
            attempts = tuple(Attempt(**{**a, **{f: _nan(a[f]) for f in ("iae", "iae_nlp", "warm_iae")}})
                             for a in meta["attempts"])
            scal = {k: meta[k] for k in _SCALARS}
            scal["iae"], scal["iae_nlp"] = _nan(scal["iae"]), _nan(scal["iae_nlp"])
            lim = meta["limits"]
            limits = (Limits(lim["v_max"], lim["w_max"]) if set(lim) == {"v_max", "w_max"}
                      else Limits(**lim))
            return OptimalResult(**arrays, **scal, attempts=attempts, limits=limits)
        except (ValueError, KeyError, TypeError) as exc:
            return self._reject(entry, f"unexpected content ({type(exc).__name__}: {exc})")

    def _reject(self, entry: Path, why: str) -> OptimalResult | None:
        """Record why ``entry`` is not used; None (a miss)."""
        self.rejected.append(f"{entry}: {why}; solving the problem again")
        return None

    def put(self, key: str, result: OptimalResult) -> None:
        """Store ``result`` under ``key`` (atomically; replaces an existing entry)."""
        entry = self._entry(key)
        meta: dict[str, Any] = {k: getattr(result, k) for k in _SCALARS}
        meta.update(key=key, attempts=[asdict(a) for a in result.attempts],
                    limits=_limits_json(result.limits),
                    samples=int(result.v.size), versions=_versions())
        arrays: dict[str, Any] = {k: np.asarray(getattr(result, k), dtype=np.float64) for k in _ARRAYS}
        meta["digest"] = digest(meta, arrays)
        with staged_dir(entry) as tmp:
            np.savez(tmp / "result.npz", **arrays)
            write_json(tmp / "result.json", meta)


def _limits_json(limits: Limits) -> dict[str, float]:
    """The bounds, and the robot limits that are set (a Limits), by field name."""
    out = {"v_max": limits.v_max, "w_max": limits.w_max}
    out.update({k: getattr(limits, k) for k in ROBOT_LIMITS if getattr(limits, k) is not None})
    return out


def _versions() -> dict[str, Any]:
    try:
        import casadi

        cas = getattr(casadi, "__version__", None)
    except ImportError:  # pragma: no cover - a result exists only if casadi ran
        cas = None
    return {"boundtrack": __version__, "casadi": cas, "numpy": np.__version__, "python": platform.python_version()}

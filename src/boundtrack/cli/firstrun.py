"""The first run on a machine: numba compiles the exact solver's kernel once (20-100 s), then loads it from its
disk cache (about a second). The command line says so, on one line of stderr, only when a compile happens.

Whether numba's cache holds the kernel for this machine is read from numba's own cache index before building it
(:func:`cached`); the build itself is :func:`boundtrack.solvers.exact.warmup`, unchanged.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable
from typing import Any, TextIO

COMPILING = "boundtrack: compiling the solver kernel once for this machine (cached afterwards)..."


def cached(py_func: Callable[..., Any]) -> bool | None:
    """Whether numba's disk cache holds a compiled ``py_func`` for this machine and this source: True, False, or
    None when that cannot be told (no numba, caching off, another numba layout).

    Reads the cache index numba keeps beside the source (or under ``NUMBA_CACHE_DIR``): it is fresh only for the
    source file's current stamp, and each entry is keyed by the machine's code generator (CPU, features) and the
    function's bytecode, as numba's own lookup is.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from numba.core.caching import FunctionCache
            from numba.core.registry import cpu_target

            cache = FunctionCache(py_func)
            codegen = cpu_target.target_context.codegen()
            _, magic, code = cache._index_key(None, codegen)
            index = cache._cache_file._load_index()
            return any(key[1] == magic and key[2] == code for key in index)
    except Exception:  # numba absent or laid out otherwise: unknown
        return None


def prepare_solver(stream: TextIO | None = None, *, batched: bool = False) -> None:
    """Build the exact solver's kernel and the metrics now (compile them, or load them from numba's cache), and
    with ``batched`` the batched engine too, telling ``stream`` (default stderr) once, with the time it took,
    when they have to be compiled."""
    from boundtrack.sim import batch, metrics
    from boundtrack.solvers import exact

    out = sys.stderr if stream is None else stream
    kernels: list[tuple[Callable[..., Any], Callable[[], Any]]] = [
        (exact.entry_point(), exact.warmup), (metrics.entry_point(), metrics.warmup)]
    if batched:  # the batched engine compiles the solver and the metrics into itself
        kernels.append((batch.entry_point(), batch.available))
    hits = [cached(fn) for fn, _ in kernels]
    hit = False if False in hits else (None if None in hits else True)
    if hit is False:
        print(COMPILING, end="", file=out, flush=True)
    start = time.perf_counter()
    for _, build in kernels:
        build()
    took = time.perf_counter() - start
    if hit is False:
        print(f" {took:.0f} s", file=out, flush=True)
    elif hit is None and took > 5.0:  # could not tell beforehand; a slow build was a compile
        print(f"boundtrack: compiled the solver kernel for this machine in {took:.0f} s (cached afterwards)",
              file=out, flush=True)

"""One executor for every campaign: independent tasks on local worker processes, or on a Dask cluster.

A :class:`Task` is a picklable module-level function, its picklable arguments and a stable key. An
:class:`Executor` runs a list of tasks

* in worker processes of this machine (``workers=N``, default ``os.cpu_count()``; a
  :class:`concurrent.futures.ProcessPoolExecutor` with the ``spawn`` start method, so a worker never inherits
  the parent's threads or state), or in this process one after another (``workers=0``);
* on Dask distributed when given a scheduler address (``scheduler="tcp://host:8786"``, or the environment
  variable :data:`SCHEDULER_ENV`); Dask is the optional extra ``boundtrack[dask]``, imported only then.

What holds whatever runs the tasks:

* **Determinism.** A task's result depends on its function and arguments only: randomness comes in through
  the arguments, as seeds spawned by task index (:func:`spawn_seeds`), never from a worker's identity or the
  clock. Results come back in task order, each decoded from the JSON it was stored as (floats round-trip
  exactly), so 1 worker, N workers, a cluster and a resumed run give the same values.
* **Nothing lost.** With a :class:`TaskStore`, each result is written to ``DIR/tasks/<key>.json`` atomically
  the moment it arrives (in this process: the workers need no shared disk); a later run with the same store
  loads the finished ones and computes only what is missing. The store keeps a hash of the campaign's
  definition and refuses to mix results of other settings.
* **Failures.** A killed local worker breaks the pool (``BrokenProcessPool``): the finished results are kept,
  a fresh pool runs the missing tasks, at most ``max_restarts`` times. Dask reschedules the tasks of a lost
  worker by itself (``distributed.scheduler.allowed-failures``). An exception raised by a task is raised
  here, with the task's key in a note.
* **Interruption.** Ctrl-C (``KeyboardInterrupt``) or SIGTERM stops the run: running tasks are cancelled, the
  local workers are killed, what finished stays on disk, no temporary file is left; the exception goes on to
  the caller (the CLI exits 130).

Progress goes to a callback (:class:`TaskProgress`, after every finished task); this module prints nothing.
A task's function may run one simulation or a batch of them (the sweep's tasks are chunks of runs).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import multiprocessing
import os
import re
import shutil
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from boundtrack._version import __version__
from boundtrack.io.atomic import write_text

#: Environment variable naming a Dask scheduler (``tcp://host:8786``) when ``scheduler`` is not given.
SCHEDULER_ENV = "BOUNDTRACK_SCHEDULER"
#: How many times a broken local pool is replaced before the run gives up.
MAX_RESTARTS = 3
_KEY = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
_DEFINITION = "definition.json"
_MISSING = object()


@dataclass(frozen=True)
class Task:
    """One independent piece of work: ``fn(*args)``, its result JSON-ready (dicts, lists, numbers, strings,
    None; numpy arrays and scalars are converted). ``key``: stable name, also the file name of its result
    (letters, digits, ``.``, ``_``, ``-``)."""

    key: str
    fn: Callable[..., Any]
    args: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not _KEY.match(self.key) or self.key + ".json" == _DEFINITION:
            raise ValueError(f"task key: expected letters, digits, '.', '_' or '-', got {self.key!r}")
        if not callable(self.fn):
            raise ValueError(f"task {self.key}: fn is not callable")


@dataclass(frozen=True)
class TaskProgress:
    """Where a run stands: ``done`` of ``total`` tasks finished, ``resumed`` of them loaded from the store,
    ``elapsed_s`` seconds since the run started."""

    label: str
    done: int
    total: int
    resumed: int
    elapsed_s: float


ProgressCallback = Callable[[TaskProgress], None]


@dataclass(frozen=True)
class Throughput:
    """What a run did: tasks computed and resumed, wall time (s), and the runs and samples of the computed
    tasks (as counted by the caller's ``weigh``); ``restarts``: local pools replaced after a worker died."""

    label: str
    tasks: int
    resumed: int
    computed: int
    wall_s: float
    runs: int
    samples: int
    where: str
    restarts: int = 0

    def rate(self, count: int) -> float:
        """``count`` per second of wall time (NaN when no time passed)."""
        return count / self.wall_s if self.wall_s > 0 else float("nan")

    @property
    def tasks_per_s(self) -> float:
        """Tasks finished per second."""
        return self.rate(self.computed)

    @property
    def runs_per_s(self) -> float:
        """Runs finished per second."""
        return self.rate(self.runs)

    @property
    def samples_per_s(self) -> float:
        """Robot-samples simulated per second."""
        return self.rate(self.samples)

    def text(self) -> str:
        """One line: ``label: N tasks (k resumed, m computed: R runs, S samples) in T s on WHERE: ... /s``."""
        head = (f"{self.label}: {self.tasks} tasks ({self.resumed} resumed, {self.computed} computed: "
                f"{self.runs} runs, {self.samples:,} samples) in {self.wall_s:.1f} s on {self.where}")
        if not self.computed:
            return head
        tail = f"{self.tasks_per_s:.3g} tasks/s, {self.runs_per_s:.3g} runs/s, {self.samples_per_s:,.0f} samples/s"
        return head + ": " + tail + (f"; {self.restarts} pool restart(s) after a worker died" if self.restarts else "")

    def as_dict(self) -> dict[str, Any]:
        """The throughput as JSON-ready data."""
        return {"label": self.label, "tasks": self.tasks, "resumed": self.resumed, "computed": self.computed,
                "wall_s": self.wall_s, "runs": self.runs, "samples": self.samples, "where": self.where,
                "restarts": self.restarts, "tasks_per_s": self.tasks_per_s, "runs_per_s": self.runs_per_s,
                "samples_per_s": self.samples_per_s}


@dataclass(frozen=True, eq=False)
class TaskResults:
    """The results, in task order, and the run's :class:`Throughput`."""

    results: list[Any]
    throughput: Throughput


def spawn_seeds(root: int, n: int) -> list[np.random.SeedSequence]:
    """``SeedSequence(root).spawn(n)``: child ``i`` (spawn key ``(i,)``) is task ``i``'s, whatever ``n``."""
    if isinstance(root, bool) or int(root) != root or root < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {root!r}")
    return np.random.SeedSequence(int(root)).spawn(int(n))


def seed_value(seq: np.random.SeedSequence) -> int:
    """An integer seed (0 <= s < 2**63, so it fits a signed 64-bit column) drawn from ``seq``, for a run
    specification's ``seed``."""
    return int(seq.generate_state(1, dtype=np.uint64)[0]) >> 1


# --- results as JSON -------------------------------------------------------------------------------------
def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def encode(obj: Any) -> str:
    """Compact JSON of a result; floats by their shortest exact form, NaN/inf kept (Python's JSON dialect)."""
    return json.dumps(obj, default=_default, allow_nan=True, separators=(",", ":"))


def definition_hash(definition: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON (sorted keys) of a campaign's definition."""
    try:
        text = json.dumps(definition, default=_default, allow_nan=True, sort_keys=True, separators=(",", ":"))
    except TypeError as exc:
        raise ValueError(f"definition: not JSON-serialisable ({exc})") from None
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _call(fn: Callable[..., Any], args: tuple[Any, ...]) -> str:
    """What a worker runs: the task, its result encoded (so the parent only writes and decodes text)."""
    return encode(fn(*args))


class TaskStore:
    """``folder`` (e.g. ``DIR/tasks``): one ``<key>.json`` per finished task and ``definition.json``.

    Opening a folder that holds tasks of another definition is a ``ValueError``; ``restart`` deletes the
    folder's tasks first. Temporary files left by a process killed mid-write are removed.
    """

    def __init__(self, folder: str | Path, definition: Mapping[str, Any], *, restart: bool = False) -> None:
        self.folder = Path(folder)
        self.hash = definition_hash(definition)
        if restart and self.folder.exists():
            shutil.rmtree(self.folder)
        meta = self.folder / _DEFINITION
        if meta.is_file():
            try:
                stored = json.loads(meta.read_text(encoding="utf-8")).get("hash")
            except (ValueError, AttributeError):
                stored = None
            if stored != self.hash:
                raise ValueError(
                    f"{self.folder}: holds finished tasks of other settings (definition {str(stored)[:12]}, "
                    f"now {self.hash[:12]}); use another output folder, or --restart to discard them")
        elif self.folder.is_dir() and any(self.folder.glob("*.json")):
            raise ValueError(f"{self.folder}: holds task files without {_DEFINITION}; use another output folder, "
                             "or --restart to discard them")
        else:
            write_text(meta, json.dumps({"hash": self.hash, "boundtrack_version": __version__,
                                         "definition": definition}, default=_default, indent=1) + "\n")
        for stale in self.folder.glob(".*.tmp"):
            with contextlib.suppress(FileNotFoundError):
                stale.unlink()

    def finished(self) -> set[str]:
        """Keys of the tasks whose results are on disk."""
        return {p.name[:-5] for p in self.folder.glob("*.json") if p.name != _DEFINITION}

    def load(self, key: str) -> Any:
        """The stored result of ``key``, or the module's missing marker if it is absent or unreadable."""
        try:
            return json.loads((self.folder / f"{key}.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return _MISSING

    def save(self, key: str, text: str) -> None:
        """Persist the result ``text`` of task ``key`` atomically."""
        write_text(self.folder / f"{key}.json", text)


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """While running in the main thread, SIGTERM raises KeyboardInterrupt (so it stops as cleanly as Ctrl-C),
    unless the caller handles SIGTERM already (the CLI raises its own ``Terminated``, exit 143)."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _worker_init() -> None:
    # Ctrl-C in a terminal reaches the whole process group: only the parent handles it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def resolve_workers(workers: int | None) -> int:
    """``workers`` validated (an integer >= 0); None: ``os.cpu_count()``."""
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or int(workers) != workers or workers < 0:
        raise ValueError(f"workers: expected an integer >= 0 (0: run in this process), got {workers!r}")
    return int(workers)


class Executor:
    """Runs lists of :class:`Task` (see the module doc); a context manager (closes its pool or client).

    ``workers``: local worker processes (None: ``os.cpu_count()``; 0: in this process, one task after
    another). ``scheduler``: a Dask scheduler address (None: the environment variable :data:`SCHEDULER_ENV`,
    if set; ``"local"``: never Dask); with a scheduler, ``workers`` is not used. The local pool and the Dask
    client are made on first use and reused by later :meth:`run` calls.
    """

    def __init__(self, *, workers: int | None = None, scheduler: str | None = None,
                 max_restarts: int = MAX_RESTARTS) -> None:
        if scheduler is None:
            scheduler = os.environ.get(SCHEDULER_ENV) or None
        if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
            raise ValueError(f"scheduler: expected an address like tcp://host:8786, got {scheduler!r}")
        self.scheduler = None if scheduler is None or scheduler.strip() == "local" else scheduler.strip()
        self.workers = resolve_workers(workers)
        self.max_restarts = int(max_restarts)
        self._pool: ProcessPoolExecutor | None = None
        self._client: Any = None

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def where(self) -> str:
        """Where tasks run, in words."""
        if self.scheduler is not None:
            if self._client is None:
                return f"Dask scheduler {self.scheduler}"
            threads = self._client.nthreads()  # worker address -> threads, every worker
            return f"Dask scheduler {self.scheduler} ({len(threads)} workers, {sum(threads.values())} threads)"
        if self.workers == 0:
            return "this process"
        return f"{self.workers} local worker process{'es' if self.workers != 1 else ''}"

    def close(self) -> None:
        """Stop the local workers and disconnect from Dask."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.close()
            self._client = None

    # -- running ----------------------------------------------------------------------------------------
    def run(self, tasks: Sequence[Task], *, store: TaskStore | None = None, label: str = "tasks",
            progress: ProgressCallback | None = None,
            weigh: Callable[[Any], tuple[int, int]] | None = None) -> TaskResults:
        """Run ``tasks``; return their results in task order and the :class:`Throughput`.

        ``store``: keep every result on disk as it arrives and skip the tasks already there. ``progress``:
        called with a :class:`TaskProgress` at the start and after every finished task. ``weigh(result)``:
        ``(runs, samples)`` of a task, for the throughput (default: one run, no samples).
        """
        keys = [t.key for t in tasks]
        if len(set(keys)) != len(keys):
            dup = next(k for k in keys if keys.count(k) > 1)
            raise ValueError(f"task key: {dup!r} given twice")
        results: list[Any] = [_MISSING] * len(tasks)
        if store is not None:
            on_disk = store.finished()
            for i, k in enumerate(keys):
                if k in on_disk:
                    results[i] = store.load(k)
        resumed = sum(r is not _MISSING for r in results)
        start = time.perf_counter()
        counts = {"done": resumed, "computed": 0, "runs": 0, "samples": 0}

        def report() -> None:
            if progress is not None:
                progress(TaskProgress(label, counts["done"], len(tasks), resumed, time.perf_counter() - start))

        def finished(i: int, text: str) -> None:
            if results[i] is not _MISSING:  # a duplicate delivery (a rescheduled task that had finished)
                return
            if store is not None:
                store.save(keys[i], text)
            results[i] = value = json.loads(text)
            runs, samples = weigh(value) if weigh is not None else (1, 0)
            counts["done"] += 1
            counts["computed"] += 1
            counts["runs"] += int(runs)
            counts["samples"] += int(samples)
            report()

        def missing() -> list[int]:
            return [i for i, r in enumerate(results) if r is _MISSING]

        report()
        restarts = 0
        with _sigterm_as_interrupt():
            if missing():
                if self.scheduler is not None:
                    self._run_dask(tasks, missing(), finished)
                elif self.workers == 0:
                    for i in missing():
                        try:
                            text = _call(tasks[i].fn, tasks[i].args)
                        except Exception as exc:
                            exc.add_note(f"in task {keys[i]}")
                            raise
                        finished(i, text)
                else:
                    restarts = self._run_local(tasks, missing, finished)
        wall = time.perf_counter() - start
        tp = Throughput(label, len(tasks), resumed, counts["computed"], wall, counts["runs"], counts["samples"],
                        self.where(), restarts)
        return TaskResults(results, tp)

    def _local_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_worker_init)
        return self._pool

    def _kill_pool(self) -> None:
        """Stop the local pool now: cancel what is queued, kill the workers (their running tasks are lost)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        kill = getattr(pool, "kill_workers", None)  # Python >= 3.14
        if kill is not None:
            kill()
        else:
            for proc in list(getattr(pool, "_processes", {}).values()):
                with contextlib.suppress(Exception):
                    proc.kill()
        pool.shutdown(wait=True, cancel_futures=True)

    def _run_local(self, tasks: Sequence[Task], missing: Callable[[], list[int]],
                   finished: Callable[[int, str], None]) -> int:
        restarts = 0
        while True:
            todo = missing()
            if not todo:
                return restarts
            pool = self._local_pool()
            futures: dict[Future[str], int] = {}
            try:
                for i in todo:
                    futures[pool.submit(_call, tasks[i].fn, tasks[i].args)] = i
                for fut in as_completed(futures):
                    i = futures[fut]
                    try:
                        text = fut.result()
                    except BrokenProcessPool:
                        raise
                    except Exception as exc:
                        exc.add_note(f"in task {tasks[i].key}")
                        raise
                    finished(i, text)
            except BrokenProcessPool:
                for fut, i in futures.items():  # results that arrived before the break are kept
                    if fut.done() and not fut.cancelled() and fut.exception() is None:
                        finished(i, fut.result())
                self._kill_pool()
                restarts += 1
                if restarts > self.max_restarts:
                    raise RuntimeError(f"worker processes died {restarts} times; {len(missing())} tasks are not "
                                       "finished (the finished ones are kept: run again to resume)") from None
            except BaseException:
                self._kill_pool()
                raise

    def _dask_client(self) -> Any:
        if self._client is None:
            try:
                from distributed import Client
            except ImportError:
                raise ImportError(f"scheduler {self.scheduler}: Dask is not installed; "
                                  "pip install 'boundtrack[dask]'") from None
            try:
                self._client = Client(self.scheduler, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise OSError(f"scheduler {self.scheduler}: cannot connect ({exc})") from None
        return self._client

    def _run_dask(self, tasks: Sequence[Task], todo: list[int], finished: Callable[[int, str], None]) -> None:
        from distributed import as_completed as dask_completed

        client = self._dask_client()
        token = uuid.uuid4().hex[:10]  # keys unique per submission: never a stale result of an earlier one
        futures = {client.submit(_call, tasks[i].fn, tasks[i].args, key=f"{tasks[i].key}-{token}", pure=False): i
                   for i in todo}
        try:
            for fut in dask_completed(list(futures), loop=client.loop):
                i = futures[fut]
                try:
                    text = fut.result()
                except Exception as exc:
                    exc.add_note(f"in task {tasks[i].key}")
                    raise
                finished(i, text)
        except BaseException:
            with contextlib.suppress(Exception):
                client.cancel(list(futures))
            raise

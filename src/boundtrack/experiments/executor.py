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
* **Nothing trusted blindly.** Every task file carries its task's key, the definition's hash and a SHA-256
  digest of both and of the result (:func:`task_digest`). A file that is damaged, truncated, edited (a value
  changed, a NaN put in), of the wrong shape, another task's, or of other settings is never used: the task is
  computed again, and the run's :attr:`Throughput.discarded` (and :attr:`TaskProgress.discarded`) says which
  file and why, one line each.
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
import functools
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
    ``elapsed_s`` seconds since the run started; ``discarded``: one line per stored task file found unusable
    (named, with the reason; those tasks are computed again)."""

    label: str
    done: int
    total: int
    resumed: int
    elapsed_s: float
    discarded: tuple[str, ...] = ()


ProgressCallback = Callable[[TaskProgress], None]


@dataclass(frozen=True)
class Throughput:
    """What a run did: tasks computed and resumed, wall time (s), and the runs and samples of the computed
    tasks (as counted by the caller's ``weigh``); ``restarts``: local pools replaced after a worker died;
    ``discarded``: one line per stored task file that was not used (damaged, edited, of the wrong shape or of
    another task), whose task was computed again."""

    label: str
    tasks: int
    resumed: int
    computed: int
    wall_s: float
    runs: int
    samples: int
    where: str
    restarts: int = 0
    discarded: tuple[str, ...] = ()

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
        bad = f", {len(self.discarded)} task file(s) discarded" if self.discarded else ""
        head = (f"{self.label}: {self.tasks} tasks ({self.resumed} resumed{bad}, {self.computed} computed: "
                f"{self.runs} runs, {self.samples:,} samples) in {self.wall_s:.1f} s on {self.where}")
        if not self.computed:
            return head
        tail = f"{self.tasks_per_s:.3g} tasks/s, {self.runs_per_s:.3g} runs/s, {self.samples_per_s:,.0f} samples/s"
        return head + ": " + tail + (f"; {self.restarts} pool restart(s) after a worker died" if self.restarts else "")

    def as_dict(self) -> dict[str, Any]:
        """The throughput as JSON-ready data."""
        return {"label": self.label, "tasks": self.tasks, "resumed": self.resumed, "computed": self.computed,
                "wall_s": self.wall_s, "runs": self.runs, "samples": self.samples, "where": self.where,
                "restarts": self.restarts, "discarded": list(self.discarded),
                "tasks_per_s": self.tasks_per_s, "runs_per_s": self.runs_per_s,
                "samples_per_s": self.samples_per_s}


@dataclass(frozen=True, eq=False)
class TaskResults:
    """The results, in task order, the run's :class:`Throughput`, and the indices of the tasks computed by this
    run (the others were loaded from the store)."""

    results: list[Any]
    throughput: Throughput
    computed: frozenset[int] = frozenset()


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


def canonical(obj: Any) -> str:
    """Canonical JSON of ``obj`` (sorted keys, no spaces, floats by their shortest exact form, NaN/inf kept):
    equal values give equal text, whatever the key order or layout they were read from."""
    return json.dumps(obj, default=_default, allow_nan=True, sort_keys=True, separators=(",", ":"))


def definition_hash(definition: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON (sorted keys) of a campaign's definition."""
    try:
        text = canonical(definition)
    except TypeError as exc:
        raise ValueError(f"definition: not JSON-serialisable ({exc})") from None
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def task_digest(definition: str, key: str, result: Any) -> str:
    """SHA-256 (hex) of a task file's content: the definition's hash, the task's key and the canonical JSON of
    its result, so a changed value, a value of another task or of other settings gives another digest."""
    text = canonical({"definition": definition, "key": key, "result": result})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def missing_keys(result: Any, keys: Sequence[str], what: str = "result") -> str | None:
    """For a ``check`` of :meth:`Executor.run`: why ``result`` is not a mapping holding every one of ``keys``
    (None if it is)."""
    if not isinstance(result, dict):
        return f"{what}: expected an object, got {type(result).__name__}"
    gone = [k for k in keys if k not in result]
    return f"{what}: no {', '.join(gone[:3])}{' ...' if len(gone) > 3 else ''}" if gone else None


def _call(fn: Callable[..., Any], args: tuple[Any, ...]) -> str:
    """What a worker runs: the task, its result encoded (so the parent only writes and decodes text)."""
    return encode(fn(*args))


class Discarded:
    """A stored task file that is not used, and why (one line naming the file)."""

    def __init__(self, path: Path, why: str) -> None:
        self.path, self.why = path, why

    def __str__(self) -> str:
        return f"{self.path}: {self.why}; computing the task again"


class TaskStore:
    """``folder`` (e.g. ``DIR/tasks``): one ``<key>.json`` per finished task and ``definition.json``.

    A task file is ``{"key", "definition" (the definition's hash), "digest" (:func:`task_digest`), "result"}``;
    :meth:`load` returns the result only if all four agree (and the caller's ``check`` accepts its shape),
    else a :class:`Discarded` saying why. Opening a folder that holds tasks of another definition is a
    ``ValueError``; ``restart`` deletes the folder's tasks first. Temporary files left by a process killed
    mid-write are removed.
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
            except (ValueError, AttributeError, OSError):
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

    def path(self, key: str) -> Path:
        """The file of task ``key``."""
        return self.folder / f"{key}.json"

    def finished(self) -> set[str]:
        """Keys of the tasks with a file on disk (usable or not: :meth:`load` tells)."""
        return {p.name[:-5] for p in self.folder.glob("*.json") if p.name != _DEFINITION}

    def load(self, key: str, check: Callable[[Any], str | None] | None = None) -> Any:
        """The stored result of ``key``; the module's missing marker if there is no file; a :class:`Discarded`
        if the file cannot be read, is not JSON (truncated), is not a task file, is another task's or of other
        settings, its digest does not match its content, or ``check(result)`` returns a reason."""
        path = self.path(key)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return _MISSING
        except (OSError, UnicodeDecodeError) as exc:
            return Discarded(path, f"cannot be read ({getattr(exc, 'strerror', None) or exc})")
        try:
            data = json.loads(text)
        except ValueError:
            return Discarded(path, "not valid JSON (truncated or damaged)")
        if not isinstance(data, dict) or set(data) != {"key", "definition", "digest", "result"}:
            return Discarded(path, "not a task file (expected key, definition, digest and result)")
        if data["key"] != key:
            return Discarded(path, f"holds the result of task {str(data['key'])[:40]!r}, not of {key!r}")
        if data["definition"] != self.hash:
            return Discarded(path, "holds a result of other settings (its definition hash differs)")
        if data["digest"] != task_digest(self.hash, key, data["result"]):
            return Discarded(path, "its content does not match its digest (edited or damaged)")
        try:
            why = check(data["result"]) if check is not None else None
        except (TypeError, KeyError, IndexError, ValueError, AttributeError) as exc:
            why = f"{type(exc).__name__}: {exc}"
        if why is not None:
            return Discarded(path, f"unexpected result ({why})")
        return data["result"]

    def save(self, key: str, text: str) -> None:
        """Persist the result ``text`` (its JSON, :func:`encode`) of task ``key`` atomically, with its digest."""
        digest = task_digest(self.hash, key, json.loads(text))
        write_text(self.path(key), f'{{"key":{json.dumps(key)},"definition":"{self.hash}","digest":"{digest}",'
                                   f'"result":{text}}}\n')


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


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    """Block SIGINT and SIGTERM in this thread while worker processes may be started (``submit`` spawns them).
    A spawned worker inherits the mask, so a Ctrl-C reaching the whole process group while the worker is still
    importing (before :func:`_worker_init`) cannot print its traceback, and the parent is never interrupted
    half-way through starting one (the worker would then fail to read its start-up data, with a traceback); the
    parent gets the signal as soon as the submissions are done."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _worker_init() -> None:
    # Ctrl-C in a terminal reaches the whole process group: only the parent handles it. SIGTERM is unblocked
    # again (the parent blocked both while starting this process: _signals_blocked).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})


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
            weigh: Callable[[Any], tuple[int, int]] | None = None,
            check: Callable[[Task, Any], str | None] | None = None) -> TaskResults:
        """Run ``tasks``; return their results in task order and the :class:`Throughput`.

        ``store``: keep every result on disk as it arrives and skip the tasks already there (a stored file that
        is not usable is reported and its task computed again: :meth:`TaskStore.load`). ``progress``: called
        with a :class:`TaskProgress` at the start and after every finished task. ``weigh(result)``:
        ``(runs, samples)`` of a task, for the throughput (default: one run, no samples). ``check(task,
        result)``: why a stored result does not have the shape the task gives (None: it does), so a file that
        passes the digest but not the shape is not used either.
        """
        keys = [t.key for t in tasks]
        if len(set(keys)) != len(keys):
            dup = next(k for k in keys if keys.count(k) > 1)
            raise ValueError(f"task key: {dup!r} given twice")
        results: list[Any] = [_MISSING] * len(tasks)
        discarded: list[str] = []
        if store is not None:
            on_disk = store.finished()
            for i, (k, task) in enumerate(zip(keys, tasks, strict=True)):
                if k in on_disk:
                    value = store.load(k, None if check is None else functools.partial(check, task))
                    if isinstance(value, Discarded):
                        discarded.append(str(value))
                    else:
                        results[i] = value
        resumed = sum(r is not _MISSING for r in results)
        start = time.perf_counter()
        counts = {"done": resumed, "computed": 0, "runs": 0, "samples": 0}
        fresh: set[int] = set()

        def report() -> None:
            if progress is not None:
                progress(TaskProgress(label, counts["done"], len(tasks), resumed, time.perf_counter() - start,
                                      tuple(discarded)))

        def finished(i: int, text: str) -> None:
            if results[i] is not _MISSING:  # a duplicate delivery (a rescheduled task that had finished)
                return
            if store is not None:
                store.save(keys[i], text)
            results[i] = value = json.loads(text)
            fresh.add(i)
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
                        self.where(), restarts, tuple(discarded))
        return TaskResults(results, tp, frozenset(fresh))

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
                with _signals_blocked():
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


@contextlib.contextmanager
def borrowed(executor: Executor | None) -> Iterator[Executor]:
    """``executor`` as it is (its owner closes it), or, for None, a local pool of ``os.cpu_count()`` workers
    closed on leaving: how every campaign takes the executor it is given."""
    if executor is not None:
        yield executor
        return
    with Executor() as own:
        yield own

"""The executor: the same results whatever runs the tasks, nothing lost, killed workers retried.

The tasks are real: chunks of a sweep of closed-loop runs with a Gaussian disturbance, so every run's
result depends on its seed (a run on the wrong seed would be caught).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal

import numpy as np
import pytest

from boundtrack.experiments.executor import (
    Executor,
    Task,
    TaskStore,
    borrowed,
    definition_hash,
    seed_value,
    spawn_seeds,
    task_digest,
)
from boundtrack.experiments.sweep import WALL_CLOCK, SweepSettings, Vary, plan_sweep


def _plan():
    # 2 scenarios x 2 settings x 3 seeds = 12 runs, 2 runs per task: 6 tasks of ~10-40 ms each
    return plan_sweep(SweepSettings(scenarios=("paper-4.4-nlp", "paper-4.1-square"),
                                    vary=(Vary.parse("controller.kv_min=0.6,0.9"),),
                                    fixed=((("disturbance", "kind"), "gaussian"),), seeds=3, chunk=2))


def _values(results):
    """Every metric of every run, wall-clock ones left out (the only ones allowed to differ)."""
    return [{k: v for k, v in m.items() if k not in WALL_CLOCK} for chunk in results for m in chunk]


@pytest.fixture(scope="module")
def plan():
    return _plan()


@pytest.fixture(scope="module")
def reference(plan):
    """The results of one local worker: what every other way of running must reproduce."""
    with Executor(workers=1) as ex:
        return _values(ex.run(plan.tasks()).results)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    # dashboard_address=None still binds the default port 8787 (and warns, an error here, when anything holds
    # it); ":0" takes a free one. The scheduler listens on loopback only.
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=":0",
                                  host="127.0.0.1") as c:
        yield c


def test_the_seeds_matter_so_identity_is_not_trivial(reference):
    iae = [m["iae"] for m in reference]
    assert len(iae) == 12
    # the three seeds of one scenario x setting give three different runs (Gaussian disturbance)
    assert len({iae[0], iae[1], iae[2]}) == 3


def test_in_process_and_two_local_workers_match_one_worker(plan, reference):
    with Executor(workers=0) as ex:
        assert _values(ex.run(plan.tasks()).results) == reference
    with Executor(workers=2) as ex:
        res = ex.run(plan.tasks())
    assert _values(res.results) == reference
    tp = res.throughput
    assert (tp.tasks, tp.computed, tp.resumed, tp.restarts) == (6, 6, 0, 0)
    assert "2 local worker processes" in tp.text()


def test_a_killed_local_worker_is_replaced_and_the_result_is_the_same(plan, reference):
    before = set(multiprocessing.active_children())
    killed = []

    def kill_one(p):
        if p.done == 2 and not killed:
            victim = next(iter(set(multiprocessing.active_children()) - before))
            os.kill(victim.pid, signal.SIGKILL)
            killed.append(victim.pid)

    with Executor(workers=2) as ex:
        res = ex.run(plan.tasks(), progress=kill_one)
    assert killed and res.throughput.restarts >= 1
    assert _values(res.results) == reference


def test_a_dask_cluster_gives_the_same_results_even_after_a_killed_worker(plan, reference, cluster):
    with Executor(scheduler=cluster.scheduler_address) as ex:
        res = ex.run(plan.tasks())
        assert _values(res.results) == reference
        assert "Dask scheduler" in res.throughput.where

    import distributed

    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        pids = list(client.run(os.getpid).values())
    assert len(pids) == 2
    killed = []

    def kill_one(p):
        if p.done == 2 and not killed:
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    with Executor(scheduler=cluster.scheduler_address) as ex:
        res = ex.run(plan.tasks(), progress=kill_one)
    assert killed
    assert _values(res.results) == reference


def test_the_environment_variable_names_the_scheduler(monkeypatch):
    monkeypatch.setenv("BOUNDTRACK_SCHEDULER", "tcp://127.0.0.1:8786")
    assert Executor().scheduler == "tcp://127.0.0.1:8786"
    assert Executor(scheduler="local").scheduler is None


def test_the_store_resumes_and_refuses_other_settings(tmp_path, plan):
    tasks = plan.tasks()
    store = TaskStore(tmp_path / "tasks", plan.definition)
    with Executor(workers=0) as ex:
        first = ex.run(tasks[:4], store=store)
        assert first.throughput.computed == 4
        again = ex.run(tasks, store=TaskStore(tmp_path / "tasks", plan.definition))
    assert (again.throughput.resumed, again.throughput.computed) == (4, 2)
    assert again.results[:4] == first.results  # loaded from disk, bit for bit
    assert sorted(p.name for p in (tmp_path / "tasks").iterdir()) == \
        sorted(["definition.json"] + [f"{t.key}.json" for t in tasks])
    other = dict(plan.definition, seed=1)
    with pytest.raises(ValueError, match="other settings.*--restart"):
        TaskStore(tmp_path / "tasks", other)
    TaskStore(tmp_path / "tasks", other, restart=True)
    assert [p.name for p in (tmp_path / "tasks").iterdir()] == ["definition.json"]


def test_a_stale_temporary_file_is_cleaned_and_a_failing_task_names_its_key(tmp_path):
    (tmp_path / "tasks").mkdir()
    (tmp_path / "tasks" / ".chunk-00000.json.abc.tmp").write_text("half")
    TaskStore(tmp_path / "tasks", {"kind": "x"})
    assert not list((tmp_path / "tasks").glob("*.tmp"))
    with Executor(workers=0) as ex, pytest.raises(ValueError) as info:
        ex.run([Task("bad-spec", plan_sweep, (SweepSettings(scenarios=("nowhere",)),))])
    assert "in task bad-spec" in info.value.__notes__


def test_task_keys_and_workers_are_checked():
    with pytest.raises(ValueError, match="task key"):
        Task("../x", print)
    with pytest.raises(ValueError, match="task key"):
        Task("definition", print)
    with pytest.raises(ValueError, match="workers"):
        Executor(workers=-1)
    with Executor(workers=0) as ex, pytest.raises(ValueError, match="given twice"):
        ex.run([Task("a", print), Task("a", print)])


def test_spawned_seeds_depend_on_the_index_only():
    # SeedSequence(root).spawn(n)[i] is SeedSequence(root, spawn_key=(i,)): the same child whatever n
    a, b = spawn_seeds(7, 3), spawn_seeds(7, 10)
    for i in range(3):
        ref = np.random.SeedSequence(7, spawn_key=(i,))
        assert a[i].generate_state(4).tolist() == b[i].generate_state(4).tolist() == ref.generate_state(4).tolist()
    seeds = [seed_value(s) for s in b]
    assert len(set(seeds)) == 10 and all(0 <= s < 2**63 for s in seeds)
    assert definition_hash({"a": 1, "b": [0.1]}) == definition_hash({"b": [0.1], "a": 1})


def test_compare_and_reach_campaign_run_on_the_executor_and_resume(tmp_path):
    from boundtrack.casestudy import builtin
    from boundtrack.casestudy import run_campaign as serial_campaign
    from boundtrack.experiments.compare import CompareSettings, run_compare
    from boundtrack.experiments.reach import make_config, run_campaign

    s = CompareSettings(scenarios=("random-01",), controllers=("boundtrack", "kanayama-clip"), plants=("arc",),
                        disturbances=("none", "eq26"), quick=True, tuning_budget=2, figures=False)
    drop = {"compute_median_us", "compute_p99_us"}  # wall-clock

    def rows(outcome):
        return [{k: v for k, v in r.items() if k not in drop} for r in outcome.rows]

    with Executor(workers=2) as ex:
        two = run_compare(tmp_path / "c2", s, executor=ex)
        again = run_compare(tmp_path / "c2", s, executor=ex)
    with Executor(workers=0) as ex:
        one = run_compare(tmp_path / "c0", s, executor=ex)
    assert rows(two) == rows(one) == rows(again)
    assert [t.label for t in two.throughput] == ["tuning 1/3", "tuning 2/3", "tuning 3/3", "compare", "optimum"]
    # tuning: boundtrack and kanayama-clip, 2 candidates each in rung 1, then the survivors of each rung (1 or 2
    # per controller); then 4 runs; then the 2 groups' optima. The second run computes nothing.
    resumed = [(t.resumed, t.computed) for t in again.throughput]
    assert resumed[0] == (4, 0) and resumed[-2:] == [(4, 0), (2, 0)]
    assert all(c == 0 and 2 <= r <= 4 for r, c in resumed[1:3])
    assert [t.tasks for t in again.throughput] == [t.tasks for t in two.throughput]
    assert two.tuning["controllers"] == one.tuning["controllers"]

    world = builtin("free")
    with Executor(workers=0) as ex:
        _, res, tp = run_campaign(world, tmp_path / "r", episodes=2, seed=3, use_slam=False, time_limit=8.0,
                                  executor=ex)
        _, res2, tp2 = run_campaign(world, tmp_path / "r", episodes=2, seed=3, use_slam=False, time_limit=8.0,
                                    executor=ex)
    assert (tp.computed, tp2.resumed, tp2.computed) == (2, 2, 0)
    serial = serial_campaign(world, 2, 3, make_config(use_slam=False, time_limit=8.0))  # today's seeds
    timing = {"step_ms_median", "step_ms_p99"}
    for got in (res.episodes, res2.episodes):
        assert [{k: v for k, v in e.items() if k not in timing} for e in got] == \
            [{k: v for k, v in e.items() if k not in timing} for e in serial.episodes]


def test_sigterm_stops_the_run_keeps_what_finished_and_leaves_no_worker(tmp_path, plan):
    before = set(multiprocessing.active_children())
    handler = signal.getsignal(signal.SIGTERM)

    def terminate(p):
        if p.done == 2:
            os.kill(os.getpid(), signal.SIGTERM)

    store = TaskStore(tmp_path / "tasks", plan.definition)
    with Executor(workers=2) as ex, pytest.raises(KeyboardInterrupt):
        ex.run(plan.tasks(), store=store, progress=terminate)
    assert signal.getsignal(signal.SIGTERM) == handler  # restored
    assert 2 <= len(store.finished()) < 6
    assert not [p for p in (tmp_path / "tasks").iterdir() if p.name.endswith(".tmp")]
    assert set(multiprocessing.active_children()) - before == set()  # the pool's workers are gone


def test_the_store_never_uses_a_file_it_cannot_trust(tmp_path, plan, reference):
    tasks = plan.tasks()
    store = TaskStore(tmp_path / "tasks", plan.definition)
    with Executor(workers=0) as ex:
        ex.run(tasks, store=store)
    files = [store.path(t.key) for t in tasks]
    data = json.loads(files[0].read_text())
    assert set(data) == {"key", "definition", "digest", "result"}
    assert data["digest"] == task_digest(store.hash, tasks[0].key, data["result"])
    data["result"][0]["iae"] = 99.5
    files[0].write_text(json.dumps(data))  # a value edited
    files[1].write_text(files[2].read_text())  # another task's file
    files[3].write_text("{}")  # the wrong shape
    files[4].write_text(files[4].read_text()[:30])  # cut short
    seen = []
    with Executor(workers=0) as ex:
        again = ex.run(tasks, store=TaskStore(tmp_path / "tasks", plan.definition), progress=seen.append)
    tp = again.throughput
    assert (tp.resumed, tp.computed, len(tp.discarded)) == (2, 4, 4)
    assert again.computed == frozenset({0, 1, 3, 4})
    assert [d.split(": ", 1)[0] for d in tp.discarded] == [str(files[i]) for i in (0, 1, 3, 4)]
    assert seen[0].discarded == tp.discarded  # said at the start, before any work
    assert _values(again.results) == reference
    with Executor(workers=0) as ex:  # rewritten with true digests: all resumed now
        third = ex.run(tasks, store=TaskStore(tmp_path / "tasks", plan.definition))
    assert (third.throughput.resumed, third.throughput.discarded) == (6, ())


def _square(x: int) -> int:
    return x * x


def test_borrowed_closes_only_the_pool_it_made(monkeypatch):
    # A campaign given an executor leaves it open for its owner; given None, it makes one and closes it.
    from boundtrack.experiments import executor as ex_mod

    given = Executor(workers=1)
    with borrowed(given) as ex:
        assert ex is given
        assert ex.run([Task("a", _square, (3,))]).results == [9]
    assert given._pool is not None  # still open: the owner's
    given.close()
    made: list[Executor] = []
    monkeypatch.setattr(ex_mod, "Executor", lambda: made.append(Executor(workers=1)) or made[-1])
    with borrowed(None) as ex:
        assert ex is made[0] and ex.run([Task("b", _square, (4,))]).results == [16]
        assert ex._pool is not None
    assert made[0]._pool is None  # closed on leaving

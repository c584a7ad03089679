"""vdbclay.taskgraph, the layer under the sweeps and the benchmark suite: graphs refused before
anything runs, failures reported with the graph going on, a killed worker's task run again with
every result once, the cache (a rerun computes nothing; a changed parameter only its tasks), and
Dask's results equal to a serial run's, on a LocalCluster of two worker processes."""

import os
import signal

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from vdbclay import taskgraph  # noqa: E402
from vdbclay.taskgraph import Task, TaskGraphError, run_graph  # noqa: E402

H = "taskgraph_helpers:"


@pytest.fixture
def client(dask_client):
    return dask_client


def squares(count, pause=0.0, **extra):
    return [Task(key=f"square {i}", function=H + "square", params=dict(x=i, pause=pause), **extra)
            for i in range(count)]


@pytest.mark.parametrize("tasks,match", [
    ([Task("a", H + "square", dict(x=1)), Task("a", H + "square", dict(x=2))], "two tasks have the key 'a'"),
    ([Task("a", H + "total", depends=dict(p="b"))], "takes p from 'b', which is no task"),
    ([Task("a", H + "total", depends=dict(p="b")), Task("b", H + "total", depends=dict(p="a"))], "cycle: a -> b -> a"),
])
def test_a_bad_graph_is_refused_before_any_task_runs(tasks, match, tmp_path):
    with pytest.raises(TaskGraphError, match=match):
        run_graph(tasks, scheduler="serial", cache_dir=tmp_path)
    assert not any(tmp_path.iterdir())  # nothing ran, nothing was cached


def test_a_failing_task_is_reported_and_the_graph_goes_on(client):
    tasks = squares(3) + [Task("bad", H + "fails", dict(message="no such clay")),
                          Task("after bad", H + "total", depends=dict(a="square 1", b="bad")),
                          Task("after good", H + "total", depends=dict(a="square 1", b="square 2")),
                          Task("finest", H + "finest", depends=dict(a="square 2", b="bad"), accepts_failed=True)]
    run = run_graph(tasks, scheduler=client)
    assert run.outcomes["bad"]["error"] == "ValueError: no such clay"
    assert "fails" in run.outcomes["bad"]["traceback"]
    assert run.outcomes["after bad"]["error"].startswith("its input b failed (ValueError: no such clay)")
    assert run.value("after good") == 1 + 4
    assert run.value("finest") == 2  # it took the input that succeeded
    assert sorted(run.computed) == sorted(t.key for t in tasks)


def test_results_equal_a_serial_run_and_each_task_has_a_process_of_its_own(client):
    tasks = squares(4) + [Task("sum", H + "total", depends={f"p{i}": f"square {i}" for i in range(4)}),
                          Task("array", H + "array_of", dict(n=5))]
    on_dask = run_graph(tasks, scheduler=client)
    serial = run_graph(tasks, scheduler="serial")
    for task in tasks:
        a, b = on_dask.value(task.key), serial.value(task.key)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        else:
            assert {k: v for k, v in a.items() if k != "pid"} == {k: v for k, v in b.items() if k != "pid"} \
                if isinstance(a, dict) else a == b
    workers = {o["worker"] for o in on_dask.outcomes.values()}
    assert workers <= set(client.scheduler_info()["workers"])
    run_pids = {on_dask.value(f"square {i}")["pid"] for i in range(4)}
    assert len(run_pids) == 4 and not run_pids & {o["pid"] for o in on_dask.outcomes.values()}
    assert all(o["peak_rss_bytes"] > 0 and o["host"] for o in on_dask.outcomes.values())
    assert serial.cluster.startswith("serial") and on_dask.cluster.startswith("Dask scheduler")


def test_killing_a_worker_mid_graph_still_gives_every_result_once(client):
    tasks = squares(6, pause=1.5)
    pids = client.run(os.getpid)
    killed = []

    def kill_one(task, outcome):
        if not killed:  # after the first result: the other worker is in the middle of a task
            busy = [w for w, pid in pids.items() if w != outcome["worker"]]
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(busy[0])

    run = run_graph(tasks, scheduler=client, on_outcome=kill_one)
    assert killed
    assert sorted(run.computed) == sorted(t.key for t in tasks)  # each once
    for i in range(6):
        assert run.outcomes[f"square {i}"]["error"] is None
        assert run.value(f"square {i}")["square"] == i * i
    client.wait_for_workers(2, timeout=60)  # the nanny brings the killed worker back


def test_a_cached_rerun_computes_nothing_and_a_changed_parameter_only_its_tasks(client, tmp_path):
    def graph(x_of_two):
        tasks = squares(4)
        tasks[2] = Task("square 2", H + "square", dict(x=x_of_two))
        return tasks + [Task("sum 0 1", H + "total", depends=dict(a="square 0", b="square 1")),
                        Task("sum 1 2", H + "total", depends=dict(a="square 1", b="square 2"))]

    first = run_graph(graph(2), scheduler=client, cache_dir=tmp_path)
    assert len(first.computed) == 6 and first.value("sum 1 2") == 1 + 4
    again = run_graph(graph(2), scheduler=client, cache_dir=tmp_path)
    assert again.computed == [] and len(again.cached) == 6
    assert again.value("sum 1 2") == 1 + 4 and again.outcomes["sum 1 2"]["cached"]
    changed = run_graph(graph(3), scheduler=client, cache_dir=tmp_path)
    assert sorted(changed.computed) == ["square 2", "sum 1 2"]  # the task and the one that depends on it
    assert changed.value("sum 1 2") == 1 + 9 and changed.value("sum 0 1") == 0 + 1


def test_a_failure_is_not_cached_and_a_torn_entry_is_a_miss(tmp_path):
    tasks = [Task("bad", H + "fails", dict(message="x")), Task("one", H + "square", dict(x=1), isolate=False)]
    run_graph(tasks, scheduler="serial", cache_dir=tmp_path)
    entries = list(tmp_path.rglob("*.pkl"))
    assert len(entries) == 1  # the success only
    entries[0].write_bytes(b"torn")
    again = run_graph(tasks, scheduler="serial", cache_dir=tmp_path)
    assert sorted(again.computed) == ["bad", "one"] and again.value("one")["square"] == 1


def test_tasks_that_ran_together_on_a_host_say_so():
    outcomes = {"a": dict(host="h", started=0.0, finished=10.0), "b": dict(host="h", started=2.0, finished=4.0),
                "c": dict(host="h", started=3.0, finished=12.0), "d": dict(host="other", started=0.0, finished=10.0),
                "e": dict(host="h", started=11.0, finished=13.0)}
    taskgraph.annotate_shared_hosts(outcomes)
    assert [outcomes[k]["others_on_host"] for k in "abcde"] == [2, 2, 2, 0, 1]


def test_the_scheduler_address_comes_from_the_environment(dask_client, monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", dask_client.scheduler.address)
    run = run_graph(squares(2))
    assert run.cluster.startswith(f"Dask scheduler {dask_client.scheduler.address}: 2 worker processes")
    assert {o["worker"] for o in run.outcomes.values()} <= set(dask_client.scheduler_info()["workers"])


def test_the_embedded_cluster_has_a_worker_process_per_core(monkeypatch):
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    lines = []
    run = run_graph(squares(2, isolate=False), log=lines.append)
    cores = os.cpu_count()
    assert run.cluster.endswith(f": {cores} worker processes on 1 host") and lines[0] == run.cluster
    assert lines[1].startswith("dashboard: http://") or lines[1].startswith("no dashboard")
    assert all(o["worker"].startswith("tcp://127.0.0.1") for o in run.outcomes.values())

"""The Dask side of vdbclay.taskgraph: the embedded LocalCluster or a client of an existing
cluster, the submission of tasks with their dependencies as futures, and the collection of
outcomes as they finish (Ctrl-C keeps those)."""

from __future__ import annotations

import contextlib
import importlib.util
import os

from . import taskgraph

# A run of the engine is single-threaded Python around a C++ step that uses TBB: one Dask
# thread per worker process, and one process per core, so that runs do not share a process.
_THREADS_PER_WORKER = 1


def _require_distributed():
    try:
        import distributed
    except ModuleNotFoundError as error:
        raise ModuleNotFoundError("vdbclay's sweeps run on Dask: pip install 'dask[distributed]' (or the extra "
                                  "vdbclay[sweep])", name=error.name) from error
    return distributed


@contextlib.contextmanager
def client_for(scheduler=None, workers: int | None = None):
    """A distributed.Client: the one given, one connected to `scheduler` (an address, or
    DASK_SCHEDULER_ADDRESS when None), or one of an embedded LocalCluster of `workers` processes
    (default: one per core), closed on exit."""
    distributed = _require_distributed()
    if isinstance(scheduler, distributed.Client):
        yield scheduler
        return
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address:
        with distributed.Client(address) as client:
            yield client
        return
    count = workers or os.cpu_count() or 1
    if count < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    # memory_limit=0: each run is a child process of its worker, which the nanny does not
    # measure; a limit here would only restart idle workers. The dashboard needs bokeh.
    dashboard = ":0" if importlib.util.find_spec("bokeh") else None
    with distributed.LocalCluster(n_workers=count, threads_per_worker=_THREADS_PER_WORKER, processes=True,
                                  memory_limit=0, dashboard_address=dashboard) as cluster, \
            distributed.Client(cluster) as client:
        yield client


def describe(client) -> tuple[str, str | None]:
    """(a line naming the cluster, its dashboard address or None when it has none)."""
    info = client.scheduler_info()
    workers = info.get("workers", {})
    hosts = {w.get("host") for w in workers.values()}
    dashboard = client.dashboard_link if "dashboard" in info.get("services", {}) else None
    return (f"Dask scheduler {info.get('address')}: {len(workers)} worker processes on {len(hosts)} "
            f"host{'s' if len(hosts) != 1 else ''}"), dashboard


def _release_finished_inputs(task, futures, waiting_on) -> None:
    """Drops this side's reference to an input once no task still to finish needs it."""
    for key in task.depends.values():
        if key not in waiting_on:
            continue  # read from the cache: it went to the workers as a value
        waiting_on[key] -= 1
        if waiting_on[key] == 0:
            futures.pop(key, None)


def run_on_dask(pending, run, cache, digests, bar, on_outcome, scheduler, workers, log) -> None:
    """Submits every pending task (inputs: futures of pending tasks, or values read from the
    cache) and records outcomes as they arrive; fills run.cluster and run.dashboard."""
    distributed = _require_distributed()
    with client_for(scheduler, workers) as client:
        run.cluster, run.dashboard = describe(client)
        log(run.cluster)
        log(f"dashboard: {run.dashboard}" if run.dashboard else "no dashboard (it needs bokeh: pip install bokeh)")
        futures, tasks_of = {}, {}
        waiting_on = {t.key: 0 for t in pending}
        for task in pending:
            inputs = {}
            for name, key in task.depends.items():
                if key in futures:
                    inputs[name] = futures[key]
                    waiting_on[key] += 1
                else:  # read from the cache: it travels as a value
                    inputs[name] = client.scatter([run.outcomes[key]], hash=False)[0]
            future = client.submit(taskgraph.execute, task.function, dict(task.params), inputs, task.isolate,
                                   task.accepts_failed, key=f"{task.key}-{digests[task.key][:12]}", pure=False)
            futures[task.key] = future
            tasks_of[future.key] = task
        _collect(distributed, client, futures, tasks_of, waiting_on, run, cache, digests, bar, on_outcome)


def _collect(distributed, client, futures, tasks_of, waiting_on, run, cache, digests, bar, on_outcome) -> None:
    # as_completed drops each future it yields: a result no task still needs is freed.
    finishing = distributed.as_completed(list(futures.values()))
    try:
        for future in finishing:
            task = tasks_of[future.key]
            try:
                outcome = future.result()
            except Exception as error:  # KilledWorker after Dask's retries, or a cancelled task
                outcome = dict(value=None, error=f"{type(error).__name__}: {error}", traceback=None,
                               peak_rss_bytes=None, cached=False)
            taskgraph.record(run, cache, digests, task, outcome, bar, on_outcome)
            if waiting_on[task.key] == 0:
                futures.pop(task.key, None)
            _release_finished_inputs(task, futures, waiting_on)
    except KeyboardInterrupt:
        run.interrupted = True
        client.cancel([f for f in futures.values() if not f.done()])

"""Runs a graph of measurement tasks on Dask: the layer under ``vdbclay sweep`` and the benchmark
suite (``python -m benchmarks``).

A task is a function named ``"module:function"``, JSON-able parameters and the tasks whose results
it takes (a reference run before the runs compared with it). Each task runs in a process of its
own on a Dask worker, so that its peak memory and its timings are its own; results come back as
values (a clay as its .vdb bytes), never as a file another worker wrote. Results are cached by a
hash of the function, its parameters, its dependencies' hashes and the vdbclay version, so a rerun
computes only what changed.

The embedded default is a ``dask.distributed.LocalCluster`` with one single-threaded worker
process per core; ``scheduler=ADDRESS`` (or ``DASK_SCHEDULER_ADDRESS``) uses an existing cluster,
whose workers need vdbclay (and for the benchmarks, the source tree on their ``PYTHONPATH``);
``scheduler="serial"`` runs the same tasks one after the other in this process, without Dask.

Failures: a task that raises comes back as an outcome with its error (the graph goes on; its
dependants report that it failed); a worker that dies has its task run again on another worker by
Dask; Ctrl-C stops the graph and returns what finished, flagged ``interrupted``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import os
import pathlib
import pickle
import resource
import socket
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from typing import Any, Callable, Mapping

# Bumped when the meaning of a cached outcome changes, so that old cache entries are not reused.
CACHE_FORMAT = 1


class TaskGraphError(ValueError):
    """A graph that cannot run: a duplicate key, a dependency on no task, a cycle."""


@dataclasses.dataclass(frozen=True)
class Task:
    """One unit of work. `function` is "module:function", imported where the task runs; it is
    called as function(**params, **{name: result of the task named by depends[name]}).
    `isolate` runs it in a process of its own (its peak memory, its timings, a crash its own)."""

    key: str
    function: str
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    depends: Mapping[str, str] = dataclasses.field(default_factory=dict)
    isolate: bool = True
    cache: bool = True
    # Run even when an input failed (it then gets None for it): a task that picks among its inputs.
    accepts_failed: bool = False


@dataclasses.dataclass
class GraphRun:
    """What a run of a graph gave: an outcome per finished task (by key), the keys computed in
    this run and those read from the cache, and whether Ctrl-C stopped it."""

    outcomes: dict
    computed: list
    cached: list
    interrupted: bool = False
    cluster: str = ""
    dashboard: str | None = None
    wall_s: float = 0.0

    def value(self, key: str):
        """The result of a task, or None when it failed or did not finish."""
        outcome = self.outcomes.get(key)
        return None if outcome is None or outcome["error"] else outcome["value"]


# ---------------------------------------------------------------------------------------------
# Running one task (on a worker, or here in serial mode)


def resolve(function: str) -> Callable:
    module, _, name = function.partition(":")
    if not module or not name:
        raise TaskGraphError(f"a task's function must be 'module:function', got {function!r}")
    return getattr(importlib.import_module(module), name)


def _peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: kilobytes


def _call(function: str, params: Mapping, inputs: Mapping) -> dict:
    """Calls the function; an exception becomes the outcome's error (with its traceback)."""
    try:
        return dict(value=resolve(function)(**params, **inputs), error=None, traceback=None)
    except Exception as error:  # a task's failure is a figure of the sweep, not the sweep's end
        return dict(value=None, error=f"{type(error).__name__}: {error}", traceback=traceback.format_exc())


def _watch_parent(parent: int) -> None:
    """Ends this process when the worker that started it dies (a killed worker's task is run
    again elsewhere; its orphaned run would only compete for the cores)."""
    while True:
        if os.getppid() != parent:
            os._exit(3)
        time.sleep(0.5)


def _child_main() -> None:
    """`python -m vdbclay.taskgraph`: one isolated task, pickled on stdin, its outcome on stdout."""
    function, params, inputs, parent = pickle.loads(sys.stdin.buffer.read())
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    outcome = _call(function, params, inputs)
    outcome["peak_rss_bytes"] = _peak_rss_bytes()
    try:
        data = pickle.dumps(outcome, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as error:  # an unpicklable result is the task's error, not a lost outcome
        data = pickle.dumps(dict(value=None, error=f"the result does not pickle: {error!r}", traceback=None,
                                 peak_rss_bytes=outcome["peak_rss_bytes"]))
    sys.stdout.buffer.write(data)
    sys.stdout.buffer.flush()


def _child_environment() -> dict:
    """The worker's environment, with its import path: what the worker can import, its run can."""
    env = dict(os.environ)
    paths = [p for p in sys.path if p and os.path.isdir(p)]
    env["PYTHONPATH"] = os.pathsep.join(paths + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def _run_isolated(function: str, params: Mapping, inputs: Mapping) -> dict:
    payload = pickle.dumps((function, dict(params), dict(inputs), os.getpid()), protocol=pickle.HIGHEST_PROTOCOL)
    # A session of its own: Ctrl-C at the terminal stops the sweep's driver, which keeps what
    # finished; the runs end with their worker (see _watch_parent), not halfway on the signal.
    proc = subprocess.run([sys.executable, "-m", "vdbclay.taskgraph"], input=payload, capture_output=True,
                          env=_child_environment(), start_new_session=True)
    if proc.returncode == 0 and proc.stdout:
        return pickle.loads(proc.stdout)
    lines = proc.stderr.decode(errors="replace").strip().splitlines()
    how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit status {proc.returncode}"
    return dict(value=None, error=f"the task's process died ({how}): {lines[-1] if lines else 'no message'}",
                traceback="\n".join(lines[-20:]), peak_rss_bytes=None)


def _worker_name() -> str:
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):  # not on a Dask worker: the serial mode
        return "serial"


def execute(function: str, params: Mapping, inputs: Mapping, isolate: bool = True,
            accepts_failed: bool = False) -> dict:
    """Runs one task where it is called and returns its outcome: value, error, traceback and
    where and how it ran (host, worker, process, start and end times, load, peak memory).
    `inputs` are the outcomes of the tasks it depends on."""
    failed = {} if accepts_failed else {name: o["error"] for name, o in inputs.items() if o["error"]}
    started, load_start = time.time(), os.getloadavg()[0]
    if failed:
        outcome = dict(value=None, traceback=None, peak_rss_bytes=None,
                       error="; ".join(f"its input {name} failed ({error})" for name, error in failed.items()))
    else:
        values = {name: o["value"] for name, o in inputs.items()}
        if isolate:
            outcome = _run_isolated(function, params, values)
        else:
            outcome = _call(function, params, values)
            outcome["peak_rss_bytes"] = _peak_rss_bytes()  # this process's, over everything it ran
    finished = time.time()
    outcome.update(host=socket.gethostname(), worker=_worker_name(), pid=os.getpid(), started=started,
                   finished=finished, wall_s=finished - started, load_start=load_start,
                   load_end=os.getloadavg()[0], isolated=bool(isolate), cached=False)
    return outcome


# ---------------------------------------------------------------------------------------------
# The graph: order, hashes, cache


def order(tasks) -> list:
    """The tasks, each after the tasks it depends on; TaskGraphError for a duplicate key, a
    dependency on no task, or a cycle."""
    by_key = {}
    for task in tasks:
        if task.key in by_key:
            raise TaskGraphError(f"two tasks have the key {task.key!r}: a key names one task")
        by_key[task.key] = task
    for task in tasks:
        for name, key in task.depends.items():
            if key not in by_key:
                raise TaskGraphError(f"task {task.key!r} takes {name} from {key!r}, which is no task of the graph")
    done, ordered, visiting = set(), [], set()

    def visit(task, path):
        if task.key in done:
            return
        if task.key in visiting:
            raise TaskGraphError("the tasks depend on each other in a cycle: " + " -> ".join(path + [task.key]))
        visiting.add(task.key)
        for key in task.depends.values():
            visit(by_key[key], path + [task.key])
        visiting.discard(task.key)
        done.add(task.key)
        ordered.append(task)

    for task in tasks:
        visit(task, [])
    return ordered


def _version() -> str:
    from . import __version__
    return __version__


def hashes(ordered, salt: str = "") -> dict:
    """key -> sha256 of (function, parameters, the dependencies' hashes, vdbclay's version,
    salt): equal hashes mean equal work, whatever the task's key."""
    out = {}
    version = _version()
    for task in ordered:
        identity = dict(function=task.function, params=task.params, format=CACHE_FORMAT, version=version, salt=salt,
                        depends={name: out[key] for name, key in sorted(task.depends.items())})
        text = json.dumps(identity, sort_keys=True, default=repr)
        out[task.key] = hashlib.sha256(text.encode()).hexdigest()
    return out


class Cache:
    """Outcomes by hash, one pickle per task under a folder of the machine that runs the graph
    (workers never read it: a cached dependency goes to them as a value)."""

    def __init__(self, folder):
        self.folder = pathlib.Path(folder) if folder else None

    def _path(self, digest: str) -> pathlib.Path:
        return self.folder / digest[:2] / f"{digest}.pkl"

    def get(self, digest: str):
        if self.folder is None:
            return None
        try:
            with open(self._path(digest), "rb") as f:
                return pickle.load(f)
        except FileNotFoundError:
            return None
        except (pickle.UnpicklingError, EOFError, OSError, AttributeError, ImportError):
            return None  # a torn or stale entry is a miss: the task runs again and rewrites it

    def put(self, digest: str, outcome: dict) -> None:
        if self.folder is None or outcome["error"]:
            return  # failures are not cached: a rerun tries them again
        path = self._path(digest)
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, delete=False, suffix=".tmp") as f:
            pickle.dump(outcome, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(f.name, path)  # atomic: a reader never sees half an entry


# ---------------------------------------------------------------------------------------------
# Driving the graph


def _progress(total: int, enabled: bool, description: str):
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=description, unit="task", dynamic_ncols=True)


def run_graph(tasks, *, scheduler=None, workers: int | None = None, cache_dir=None, salt: str = "",
              progress: bool = False, log: Callable[[str], None] | None = None,
              on_outcome: Callable[[Task, dict], None] | None = None, description: str = "tasks") -> GraphRun:
    """Runs the tasks (see the module's doc) and returns a GraphRun. `scheduler`: None (the
    embedded LocalCluster, or DASK_SCHEDULER_ADDRESS when set), an address, a
    distributed.Client, or "serial". `workers`: the LocalCluster's worker processes (default:
    one per core). `on_outcome(task, outcome)` is called here as each task finishes."""
    started = time.perf_counter()
    ordered = order(list(tasks))
    digests = hashes(ordered, salt)
    cache = Cache(cache_dir)
    run = GraphRun(outcomes={}, computed=[], cached=[])
    pending = []
    for task in ordered:
        hit = cache.get(digests[task.key]) if task.cache else None
        if hit is not None:
            run.outcomes[task.key] = dict(hit, cached=True)
            run.cached.append(task.key)
        else:
            pending.append(task)
    log = log or (lambda text: None)
    if pending:
        bar = _progress(len(pending), progress, description)
        try:
            if scheduler == "serial":
                _run_serial(pending, run, cache, digests, bar, on_outcome)
            else:
                from . import _dask
                _dask.run_on_dask(pending, run, cache, digests, bar, on_outcome, scheduler, workers, log)
        finally:
            if bar is not None:
                bar.close()
    run.wall_s = time.perf_counter() - started
    annotate_shared_hosts(run.outcomes)
    return run


def _run_serial(pending, run: GraphRun, cache: Cache, digests, bar, on_outcome) -> None:
    run.cluster = "serial: one task after the other, each in a child process of this one"
    try:
        for task in pending:
            inputs = {name: run.outcomes.get(key) or _lost(key) for name, key in task.depends.items()}
            outcome = execute(task.function, task.params, inputs, task.isolate, task.accepts_failed)
            record(run, cache, digests, task, outcome, bar, on_outcome)
    except KeyboardInterrupt:
        run.interrupted = True


def _lost(key: str) -> dict:
    return dict(value=None, error=f"{key} did not finish")


def record(run: GraphRun, cache: Cache, digests, task: Task, outcome: dict, bar, on_outcome) -> None:
    """Keeps a finished task's outcome (in the run and the cache) as soon as it arrives."""
    run.outcomes[task.key] = outcome
    run.computed.append(task.key)
    if task.cache:
        cache.put(digests[task.key], outcome)
    if bar is not None:
        bar.update(1)
    if on_outcome is not None:
        on_outcome(task, outcome)


def annotate_shared_hosts(outcomes: Mapping[str, dict]) -> None:
    """Adds to each computed outcome `others_on_host`: the largest number of other tasks that
    ran on the same host at some moment of its run (its timings shared the machine with them)."""
    spans = [(o["host"], o["started"], o["finished"], key) for key, o in outcomes.items()
             if not o.get("cached") and "started" in o]
    for host, start, end, key in spans:
        events = []
        for other_host, s, e, other in spans:
            if other != key and other_host == host and s < end and e > start:
                events += [(max(s, start), 1), (min(e, end), -1)]
        busiest = current = 0
        for _, step in sorted(events, key=lambda event: (event[0], event[1])):
            current += step
            busiest = max(busiest, current)
        outcomes[key]["others_on_host"] = busiest


if __name__ == "__main__":
    _child_main()

"""Backend-neutral execution of a study: a dependency graph of work units run serially, on a local
process pool or on a Ray cluster, with one overall progress bar and a cost model.

A :class:`Unit` is one piece of work (collect one task's demos, train one policy set, evaluate one
cell) with a unique key, its phase, a module-level function, the keys of the units whose results it
needs (``deps``), the resources it asks for and its estimated cost in seconds. The function is
called as ``fn(*args, inputs=inputs)`` where ``inputs`` maps each dependency key to that unit's
result, in the driver (``serial``), in a spawned worker process (``process``) or as a Ray task
(``ray``). A unit starts as soon as its own dependencies are done, so e.g. the evaluation of one
(seed, N) runs while other stage-2 models still train.

Artefacts never travel through the scheduler: every unit reads its inputs from and writes its
output atomically (temporary file + rename) to a storage path every worker sees (:class:`Store`,
default :class:`LocalStore`, a local or shared directory). Units are idempotent: a unit whose
artefact exists returns it, so a retried task (Ray's ``max_retries`` after a killed worker or a lost
node), a rerun, or a second driver on the same storage only does what is missing.

Local Ray clusters started here (:func:`start_local_ray`) use the node address 127.0.0.1, start
no dashboard and require Ray's authentication token; Ray's ports are otherwise unauthenticated, so
a real cluster belongs on a private network.
"""
from __future__ import annotations

import importlib
import os
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Protocol, Sequence, Tuple

BACKENDS = ("serial", "process", "ray")


# ---------------------------------------------------------------------- graph
@dataclass(frozen=True)
class Resources:
    """What one unit asks the scheduler for: CPU cores, memory (MiB) and GPUs (requested only
    from clusters that have GPUs; 0 for units that gain nothing from one)."""

    cpus: float = 1.0
    memory_mb: int = 1024
    gpus: float = 0.0


@dataclass
class Unit:
    """One node of the work graph (see the module docstring). ``fn`` must be importable by
    name (a module-level function) so that worker processes and Ray tasks can run it."""

    key: str
    phase: str
    fn: Callable
    args: tuple = ()
    deps: Tuple[str, ...] = ()
    resources: Resources = field(default_factory=Resources)
    cost_s: float = 0.0


class Graph:
    """Units keyed by ``Unit.key``; insertion order is the serial execution order (it must list
    every unit after its dependencies, :meth:`validate` checks this and that keys are known)."""

    def __init__(self, units: Iterable[Unit] = ()):
        self.units: Dict[str, Unit] = {}
        for u in units:
            self.add(u)

    def add(self, unit: Unit) -> Unit:
        if unit.key in self.units:
            raise ValueError(f"unit: duplicate key {unit.key!r}")
        self.units[unit.key] = unit
        return unit

    def __len__(self) -> int:
        return len(self.units)

    def __iter__(self):
        return iter(self.units.values())

    def validate(self) -> "Graph":
        seen = set()
        for u in self.units.values():
            for d in u.deps:
                if d not in self.units:
                    raise ValueError(f"deps: unit {u.key!r} depends on unknown unit {d!r}")
                if d not in seen:
                    raise ValueError(f"deps: unit {u.key!r} is listed before its dependency {d!r} "
                                     f"(a cycle or an order that is not topological)")
            seen.add(u.key)
        return self

    def dependents(self) -> Dict[str, List[str]]:
        out: Dict[str, List[str]] = defaultdict(list)
        for u in self.units.values():
            for d in u.deps:
                out[d].append(u.key)
        return out

    def total_cost_s(self, skip: Iterable[str] = ()) -> float:
        skip = set(skip)
        return float(sum(u.cost_s for u in self.units.values() if u.key not in skip))

    def critical_path_s(self, skip: Iterable[str] = ()) -> float:
        """Cost of the longest dependency chain (units in ``skip`` cost nothing)."""
        skip = set(skip)
        finish: Dict[str, float] = {}
        for u in self.units.values():
            start = max((finish[d] for d in u.deps), default=0.0)
            finish[u.key] = start + (0.0 if u.key in skip else u.cost_s)
        return max(finish.values(), default=0.0)


def wall_time_estimate(work_s: float, critical_s: float, slots: int) -> Tuple[float, float]:
    """(estimate, upper bound) in seconds of running work ``work_s`` (sum of unit costs) whose
    longest dependency chain costs ``critical_s`` on ``slots`` parallel one-core slots (N nodes x
    c cores): ``max(W / P, L)`` and Graham's list-scheduling bound ``W / P + L``."""
    p = max(1, int(slots))
    return max(work_s / p, critical_s), work_s / p + critical_s


# ---------------------------------------------------------------------- storage
class Store(Protocol):
    """Where artefacts live: every worker must see the same store. Keys are '/'-separated paths
    relative to the store's root. ``local_path`` is the file a unit reads or writes with ordinary
    file I/O (torch checkpoints, HDF5); ``write_bytes`` is atomic."""

    def exists(self, key: str) -> bool: ...

    def read_bytes(self, key: str) -> bytes: ...

    def write_bytes(self, key: str, data: bytes) -> None: ...

    def local_path(self, key: str) -> Path: ...


class LocalStore:
    """A :class:`Store` on a local or shared (NFS, CephFS, ...) directory; writes are a temporary
    file in the same folder, fsynced, then renamed, so a reader never sees a partial file."""

    def __init__(self, root):
        self.root = Path(root)

    def local_path(self, key: str) -> Path:
        key = str(key)
        if key.startswith("/") or ".." in key.split("/"):
            raise ValueError(f"key: expected a relative path inside the store, got {key!r}")
        return self.root / key

    def exists(self, key: str) -> bool:
        return self.local_path(key).is_file()

    def read_bytes(self, key: str) -> bytes:
        path = self.local_path(key)
        try:
            return path.read_bytes()
        except OSError as e:
            raise OSError(f"store: cannot read {path} ({e.strerror or e})") from None

    def write_bytes(self, key: str, data: bytes) -> None:
        from .data import atomic_write
        atomic_write(self.local_path(key), data)

    def sweep_temporaries(self, older_than_s: float = 3600.0) -> List[Path]:
        """Remove temporary files (``.<name>.*.tmp``, see :func:`energyaction.data.atomic_write`)
        older than ``older_than_s`` that a killed writer left behind; returns them."""
        removed = []
        if not self.root.is_dir():
            return removed
        now = time.time()
        for p in self.root.rglob(".*.tmp"):
            try:
                if p.is_file() and now - p.stat().st_mtime > older_than_s:
                    p.unlink()
                    removed.append(p)
            except OSError:
                pass   # another driver removed it first
        return removed


def load_store(spec: Optional[str], root) -> "Store":
    """The store of ``root``: :class:`LocalStore` when ``spec`` is empty, else ``spec`` =
    "module:callable" imported and called with ``root`` (a plug-in, e.g. an object store)."""
    if not spec:
        return LocalStore(root)
    import importlib
    module, _, name = str(spec).partition(":")
    try:
        factory = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as e:
        raise ValueError(f"store: cannot load {spec!r}, expected 'module:callable' ({e})") from None
    store = factory(root)
    missing = [m for m in ("exists", "read_bytes", "write_bytes", "local_path")
               if not callable(getattr(store, m, None))]
    if missing:
        raise ValueError(f"store: {spec!r} returned a {type(store).__name__} without {', '.join(missing)}")
    return store


# ---------------------------------------------------------------------- execution
def _call(fn: Callable, args: tuple, dep_keys: Sequence[str], dep_values: Sequence[Any]):
    return fn(*args, inputs=dict(zip(dep_keys, dep_values)))


_WORKER_READY: set = set()


def _ray_task(initializer, initargs, fn, args, dep_keys, *dep_values):
    """Body of every Ray task: initialise the worker process once, then run the unit."""
    token = (getattr(initializer, "__qualname__", None), repr(initargs))
    if initializer is not None and token not in _WORKER_READY:
        initializer(*initargs)
        _WORKER_READY.add(token)
    return _call(fn, args, dep_keys, dep_values)


class Progress:
    """One overall bar (tqdm; cost-weighted, so its ETA accounts for slow training units) with the
    units done / remaining, and a summary line per phase when its last unit finishes."""

    def __init__(self, graph: Graph, todo: Sequence[str], enabled: bool, log: Callable[[str], None],
                 summaries: Mapping[str, Callable[[List[Any], float], str]] = (), done: Mapping[str, Any] = ()):
        self.graph, self.log, self.t0 = graph, log, time.perf_counter()
        self.summaries = dict(summaries)
        self.results_by_phase: Dict[str, List[Any]] = defaultdict(list)
        self.left: Dict[str, int] = defaultdict(int)
        for k in todo:
            self.left[graph.units[k].phase] += 1
        self.phase_end: Dict[str, float] = {}
        self.todo, self.count = len(todo), 0
        for k, v in dict(done).items():
            self.results_by_phase[graph.units[k].phase].append(v)
        self.bar = None
        if enabled and todo:
            from tqdm.auto import tqdm
            total = max(1e-6, sum(graph.units[k].cost_s for k in todo))
            self.bar = tqdm(total=total, desc="study", bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                            "[{elapsed}<{remaining}]", dynamic_ncols=True)
            self._postfix()
        for phase in dict.fromkeys(u.phase for u in graph):   # phases with nothing to do end now
            if self.left[phase] == 0:
                self._end(phase)

    def _postfix(self):
        if self.bar is not None:
            self.bar.set_description_str(f"study: units {self.count}/{self.todo} done, {self.todo - self.count} left",
                                         refresh=False)

    def _end(self, phase: str):
        self.phase_end[phase] = time.perf_counter() - self.t0
        fmt = self.summaries.get(phase)
        if fmt is not None:
            text = fmt(self.results_by_phase[phase], self.phase_end[phase])
            if self.bar is not None:
                from tqdm import tqdm
                with tqdm.external_write_mode():   # the line above the bar, not through it
                    self.log(text)
            else:
                self.log(text)

    def done(self, key: str, result: Any):
        phase = self.graph.units[key].phase
        self.results_by_phase[phase].append(result)
        self.count += 1
        self.left[phase] -= 1
        if self.bar is not None:
            self._postfix()
            self.bar.update(self.graph.units[key].cost_s)
        if self.left[phase] == 0:
            self._end(phase)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def execute(graph: Graph, backend: str = "serial", workers: int = 1, done: Optional[Mapping[str, Any]] = None,
            on_done: Optional[Callable[[str, Any], None]] = None, initializer: Optional[Callable] = None,
            initargs: tuple = (), ray_address: Optional[str] = None, max_retries: int = 3) -> Dict[str, Any]:
    """Run every unit of ``graph`` not already in ``done`` (key → result) and return key → result
    for all units. ``backend``: ``serial`` (in this process, graph order), ``process`` (``workers``
    spawned processes, each set up by ``initializer(*initargs)``) or ``ray`` (tasks on the cluster at
    ``ray_address``, or on a local loopback cluster of ``workers`` CPUs; a task whose worker dies is
    retried up to ``max_retries`` times). ``on_done(key, result)`` is called in this process as each
    unit finishes. An exception raised by a unit propagates (Ray: as the unit's exception type)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}, got {backend!r}")
    if int(workers) < 1:
        raise ValueError(f"workers: expected >= 1, got {workers}")
    graph.validate()
    results: Dict[str, Any] = dict(done or {})
    unknown = set(results) - set(graph.units)
    if unknown:
        raise ValueError(f"done: keys not in the graph: {sorted(unknown)[:3]}")
    todo = [k for k in graph.units if k not in results]
    notify = on_done or (lambda k, r: None)
    if not todo:
        return results
    if backend == "serial":
        for k in todo:
            u = graph.units[k]
            results[k] = _call(u.fn, u.args, u.deps, [results[d] for d in u.deps])
            notify(k, results[k])
        return results
    if backend == "process":
        return _execute_pool(graph, todo, results, int(workers), notify, initializer, initargs)
    return _execute_ray(graph, todo, results, int(workers), notify, initializer, initargs, ray_address,
                        int(max_retries))


def _execute_pool(graph, todo, results, workers, notify, initializer, initargs):
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    waiting = {k: {d for d in graph.units[k].deps if d not in results} for k in todo}
    dependents = graph.dependents()
    ready = [k for k in todo if not waiting[k]]
    with ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=mp.get_context("spawn"),
                             initializer=initializer, initargs=initargs) as pool:
        running = {}

        def submit(keys):
            for k in keys:
                u = graph.units[k]
                running[pool.submit(_call, u.fn, u.args, u.deps, [results[d] for d in u.deps])] = k

        submit(ready)
        try:
            while running:
                finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
                newly = []
                for f in sorted(finished, key=lambda f: todo.index(running[f])):
                    k = running.pop(f)
                    results[k] = f.result()
                    notify(k, results[k])
                    for j in dependents.get(k, ()):
                        if j in waiting:
                            waiting[j].discard(k)
                            if not waiting[j] and j not in results:
                                newly.append(j)
                submit(sorted(set(newly), key=todo.index))
        except BaseException:
            for f in running:
                f.cancel()
            raise
    return results


def ray_available() -> bool:
    import importlib.util
    return importlib.util.find_spec("ray") is not None


def start_local_ray(num_cpus: int, memory_mb: int = 2048 * 2, **kwargs):
    """``ray.init`` of a new single-node cluster on this machine (``address="local"``: never an
    existing cluster found by chance) with ``num_cpus`` CPUs, no dashboard, the node address
    127.0.0.1 and token authentication (``RAY_AUTH_MODE=token`` unless the caller set it; Ray
    >= 2.52). Ray >= 2.5x still opens some of its gRPC ports on every interface and reports the
    machine's address as the node address, so the token is what keeps other hosts out.
    ``memory_mb``: the cluster's schedulable memory (enough for ``num_cpus`` of the largest units,
    so that no unit waits forever on a busy machine); the object store gets 256 MiB (units pass
    small dicts; artefacts go through the store)."""
    import ray
    os.environ.setdefault("RAY_AUTH_MODE", "token")
    return ray.init(address="local", num_cpus=int(num_cpus), include_dashboard=False, _node_ip_address="127.0.0.1",
                    _memory=int(memory_mb) * 2 ** 20, object_store_memory=256 * 2 ** 20, configure_logging=False,
                    log_to_driver=False, **kwargs)


def _execute_ray(graph, todo, results, workers, notify, initializer, initargs, address, max_retries):
    if not ray_available():
        raise ValueError("backend: 'ray' needs the ray package: pip install '.[ray]' (or pip install ray)")
    import ray
    started, auth_mode = False, os.environ.get("RAY_AUTH_MODE")
    if not ray.is_initialized():
        if address:
            try:
                ray.init(address=address, configure_logging=False, log_to_driver=False)
            except ConnectionError as e:
                raise ValueError(f"ray_address: cannot connect to a Ray cluster at {address!r} ({e})") from None
        else:
            start_local_ray(workers, memory_mb=workers * max(u.resources.memory_mb for u in graph))
        started = True
    try:
        has_gpu = ray.cluster_resources().get("GPU", 0) > 0
        task = ray.remote(_ray_task)
        refs: Dict[str, Any] = {}
        for k in todo:          # graph order: Ray starts each task once its ObjectRef arguments exist
            u = graph.units[k]
            opts = {"num_cpus": u.resources.cpus, "memory": int(u.resources.memory_mb) * 2 ** 20,
                    "max_retries": max_retries, "retry_exceptions": False, "name": k}
            if has_gpu and u.resources.gpus:
                opts["num_gpus"] = u.resources.gpus
            deps = [refs[d] if d in refs else results[d] for d in u.deps]
            refs[k] = task.options(**opts).remote(initializer, initargs, u.fn, u.args, tuple(u.deps), *deps)
        pending = {r: k for k, r in refs.items()}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for r in ready:
                    k = pending.pop(r)
                    results[k] = ray.get(r)
                    notify(k, results[k])
        except BaseException:
            for r in pending:
                ray.cancel(r, force=True)
            raise
    finally:
        if started:
            ray.shutdown()
        if auth_mode is None:
            os.environ.pop("RAY_AUTH_MODE", None)
    return results


def run_setup(setup: Sequence[str]) -> None:
    """Import each "module" / "module:function" of ``setup`` and call the function."""
    for entry in setup:
        module, _, func = str(entry).partition(":")
        try:
            mod = importlib.import_module(module)
        except ImportError as e:
            raise ValueError(f"setup: cannot import {module!r} ({e})") from None
        if func:
            fn = getattr(mod, func, None)
            if not callable(fn):
                raise ValueError(f"setup: {module!r} has no function {func!r}")
            fn()

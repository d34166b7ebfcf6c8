"""Running independent pieces of work (collection shards, chunks of evaluation trials) on
worker processes: in this process (``local``), in worker processes on this machine
(``processes``) or on a Ray cluster (``ray``).

The experiment config's ``[workers]`` table picks the backend::

    [workers]
    backend = "processes"  # the default; "local": everything in this process; "ray"
    num_workers = 2        # processes or Ray tasks at once (default: this machine's cores)
    chunks = 2             # evaluation and cross-play split into this many chunks (default 2)
    address = "auto"       # ray: an existing cluster ("auto", "ray://head:10001"); unset: local
    torch_threads = 1      # torch threads per worker (unset: the cores / num_workers)
    max_retries = 3        # ray: re-runs of a task whose worker died

The simulator's work is many small tensor ops: one intra-op thread per process and a process
per core use the cores better than one process with a thread per core, and keep their speed
when another program competes for the cores (see docs/performance.md). So the default is the
``processes`` backend with a worker per core, each started with ``torch_threads`` threads (one
when there is a worker per core; ``OMP_NUM_THREADS`` set before torch is imported, unless the
environment already sets it). Evaluation and cross-play split their trials into a fixed number
of chunks, each with seeds of its own (``chunks``, default :data:`DEFAULT_CHUNKS`), so their
numbers do not depend on how many cores the machine has.

Work is a list of items and a top-level function ``fn(item) -> result``; :meth:`Pool.run`
yields ``(item, result)`` pairs as they finish, in any order. Ray retries a task whose worker
process died (``max_retries``); results travel back through Ray's object store, so the workers
need no shared file system, only the same code (``pip install -e .`` on every node, or a Ray
``runtime_env``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "BACKENDS",
    "DEFAULT_CHUNKS",
    "LocalPool",
    "Pool",
    "ProcessPool",
    "RayPool",
    "WorkerSettings",
    "available_cores",
    "chunk_slices",
    "make_pool",
]

BACKENDS = ("local", "processes", "ray")
#: the chunks evaluation and cross-play split into unless ``[workers] chunks`` says otherwise:
#: fixed, so that results do not depend on the machine (the paper-budget runs used 2)
DEFAULT_CHUNKS = 2


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class WorkerSettings:
    """Where collection, training, evaluation and cross-play run. The default: a worker process
    per core, one torch thread each."""

    backend: str = "processes"
    num_workers: int = field(default_factory=available_cores)
    address: str | None = None
    torch_threads: int | None = None
    max_retries: int = 3
    #: how many chunks evaluation and cross-play split their trials (rows) into, each chunk with
    #: seeds of its own. Results depend on the chunks, not on where they run: the same numbers
    #: with any backend and any number of workers.
    chunks: int = DEFAULT_CHUNKS

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"workers.backend = {self.backend!r}: must be one of {BACKENDS}")
        if isinstance(self.num_workers, bool) or self.num_workers < 1:
            raise ValueError(f"workers.num_workers = {self.num_workers}: must be >= 1")
        if self.torch_threads is not None and self.torch_threads < 1:
            raise ValueError(f"workers.torch_threads = {self.torch_threads}: must be >= 1")
        if self.max_retries < 0:
            raise ValueError(f"workers.max_retries = {self.max_retries}: must be >= 0")
        if isinstance(self.chunks, bool) or self.chunks < 1:
            raise ValueError(f"workers.chunks = {self.chunks}: must be >= 1")

    @property
    def threads(self) -> int:
        """torch threads per worker."""
        if self.torch_threads is not None:
            return self.torch_threads
        return max(1, available_cores() // self.num_workers)


class Pool:
    """Runs ``fn`` over items; subclasses decide where."""

    num_workers = 1

    def run(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        raise NotImplementedError

    def close(self) -> None:
        """Releases the workers."""

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LocalPool(Pool):
    """In this process, one item after another."""

    def run(self, fn, items):
        for item in items:
            yield item, fn(item)


def _in_worker(fn: Callable[[Any], Any], item: Any, threads: int) -> Any:
    import torch

    torch.set_num_threads(threads)
    return fn(item)


def _start_worker(threads: int) -> None:
    """A ``processes`` worker's first act: its thread count, before torch starts. It ignores
    Ctrl-C (SIGINT reaches the whole process group): the driver stops it."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    import torch

    torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))


class ProcessPool(Pool):
    """``num_workers`` worker processes on this machine (started fresh, with ``spawn``), one
    item each at a time; results come back as they finish. A worker that dies fails the run
    (what finished before is kept by the caller). When the run stops early (Ctrl-C in the
    driver, an item that failed, a caller that stopped reading), the workers are stopped at
    once, their running items lost, rather than left to finish the queue."""

    def __init__(self, settings: WorkerSettings) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.executor = ProcessPoolExecutor(
            max_workers=settings.num_workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_worker,
            initargs=(settings.threads,),
        )
        self._terminated = False

    def run(self, fn, items):
        from concurrent.futures import as_completed

        futures = {self.executor.submit(fn, item): item for item in items}
        finished = False
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
            finished = True
        finally:
            if not finished:
                self.terminate()

    def terminate(self) -> None:
        """Stops the workers now: queued items are dropped and running ones killed."""
        processes = list((self.executor._processes or {}).values())
        self.executor.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=10)
            if process.is_alive():  # SIGTERM not acted on within 10 s
                process.kill()
                process.join(timeout=10)
        self._terminated = True

    def close(self) -> None:
        if not self._terminated:
            self.executor.shutdown(wait=True, cancel_futures=True)


class RayPool(Pool):
    """Ray tasks of one CPU each, at most ``num_workers`` in flight; a task whose worker process
    dies is retried up to ``max_retries`` times."""

    def __init__(self, settings: WorkerSettings) -> None:
        try:
            import ray
        except ImportError as err:  # pragma: no cover - depends on the install
            raise ValueError(
                "workers.backend = 'ray' needs Ray: pip install -e '.[ray]' (or 'ray>=2.9')"
            ) from err
        self.ray = ray
        self.settings = settings
        self.num_workers = settings.num_workers
        self._started = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": True}
            if settings.address is None:
                kwargs["num_cpus"] = max(settings.num_workers, os.cpu_count() or 1)
            else:
                kwargs["address"] = settings.address
            ray.init(**kwargs)
            self._started = True
        self._task = ray.remote(num_cpus=1, max_retries=settings.max_retries)(_in_worker)

    def run(self, fn, items):
        ray, pending, queue = self.ray, {}, list(items)
        queue.reverse()
        while queue or pending:
            while queue and len(pending) < self.num_workers:
                item = queue.pop()
                pending[self._task.remote(fn, item, self.settings.threads)] = item
            (ready,), _ = ray.wait(list(pending), num_returns=1)
            item = pending.pop(ready)
            yield item, ray.get(ready)

    def close(self) -> None:
        if self._started:
            self.ray.shutdown()
            self._started = False


def chunk_slices(n: int, parts: int) -> list[slice]:
    """``min(parts, n)`` contiguous slices of ``range(n)`` of near-equal length, in order."""
    parts = min(parts, n)
    bounds = [round(i * n / parts) for i in range(parts + 1)]
    return [slice(bounds[c], bounds[c + 1]) for c in range(parts)]


def make_pool(settings: WorkerSettings) -> Pool:
    if settings.backend == "ray":
        return RayPool(settings)
    return ProcessPool(settings) if settings.backend == "processes" else LocalPool()

"""Where the runs of a grid execute: ``serial``, ``process`` (the default) and ``dask``.

Every executor has one job: run ``fn(item)`` for each item and yield ``(item, result,
error)`` as runs finish, in any order; ``error`` is the formatted traceback when ``fn`` itself
could not be run or its result not brought back (a dead worker, a pickling error), else None.
At most ``window`` items are in flight at once, so a killed driver loses at most those and a
huge grid does not queue thousands of tasks. What ``fn`` returns is the same whatever the
executor: every run is seeded from its coordinates (:mod:`mocap_gym.bench.grid`).

* ``serial``: in this process, one run after the other (per-run progress bars, debuggers).
* ``process``: :class:`concurrent.futures.ProcessPoolExecutor` with the ``spawn`` start method
  and ``workers`` processes (default: all cores). Not ``fork``: numba's threading layers,
  OpenGL/EGL contexts and the threads of a Dask client in the parent are not fork-safe; spawned
  children import everything afresh (about a second, once per worker). A worker that dies
  (segfault, OOM kill) breaks the pool: its in-flight runs are reported with the error and the
  pool is restarted for the rest.
* ``dask``: a :class:`distributed.Client` on an in-process :class:`distributed.LocalCluster`
  (``workers`` worker processes of one thread each; ``processes=False`` runs them as threads of
  this process; its dashboard, on a free port, is linked in the log) or on a running scheduler (``scheduler="tcp://HOST:PORT"``; the workers must
  have this package installed).
"""

from __future__ import annotations

import contextlib
import logging
import os
import traceback
from collections.abc import Callable, Iterable, Iterator
from typing import Any

__all__ = [
    "EXECUTORS",
    "DaskExecutor",
    "Executor",
    "ProcessExecutor",
    "SerialExecutor",
    "make_executor",
]

log = logging.getLogger("mocap_gym.bench")


def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


class Executor:
    """Base: ``map_unordered(fn, items)`` → iterator of ``(item, result, error_traceback)``."""

    name = "base"
    workers = 1

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Iterable[Any]
    ) -> Iterator[tuple[Any, Any, str | None]]:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return f"{self.name} ({self.workers} worker{'s' * (self.workers != 1)})"

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    name = "serial"

    def map_unordered(self, fn, items):
        for item in items:
            try:
                result = fn(item)
            except Exception:
                yield item, None, traceback.format_exc()
            else:
                yield item, result, None


class ProcessExecutor(Executor):
    name = "process"

    def __init__(
        self, workers: int | None = None, start_method: str = "spawn", window: int | None = None
    ) -> None:
        self.workers = int(workers or cpu_count())
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.start_method = start_method
        self.window = int(window or 2 * self.workers)
        self._pool = None

    def _new_pool(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(
            self.workers, mp_context=multiprocessing.get_context(self.start_method)
        )

    def map_unordered(self, fn, items):
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        it = iter(items)
        pending: dict[Any, tuple[Any, int]] = {}  # future -> (item, tries)
        requeue: list[tuple[Any, int]] = []
        self._pool = self._pool or self._new_pool()
        exhausted = False
        while True:
            while len(pending) < self.window and (requeue or not exhausted):
                if requeue:
                    # a suspect (in flight when a worker died) runs alone, so that a second
                    # death convicts it and not an innocent neighbour
                    if not pending:
                        item, tries = requeue.pop(0)
                        pending[self._pool.submit(fn, item)] = (item, tries)
                    break
                try:
                    item = next(it)
                except StopIteration:
                    exhausted = True
                    break
                pending[self._pool.submit(fn, item)] = (item, 0)
            if not pending:
                return
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken = False
            for fut in done:
                item, tries = pending.pop(fut)
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    broken = True
                    if tries == 0:  # maybe not the culprit: try once more on a fresh pool
                        requeue.append((item, 1))
                    else:
                        yield (
                            item,
                            None,
                            "worker process died running this item twice:\n"
                            + traceback.format_exc(),
                        )
                except Exception:
                    yield item, None, traceback.format_exc()
                else:
                    yield item, result, None
            if broken:
                log.error("a worker process died; restarting the process pool")
                for fut, (item, tries) in list(pending.items()):
                    try:
                        result = fut.result()
                    except BrokenProcessPool:
                        requeue.append((item, tries + 1) if tries else (item, 1))
                    except Exception:
                        yield item, None, traceback.format_exc()
                    else:
                        yield item, result, None
                pending.clear()
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = self._new_pool()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    name = "dask"

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        processes: bool = True,
        window: int | None = None,
        dashboard_address: str | None = ":0",
    ) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as e:  # pragma: no cover - optional dependency
            raise ImportError(
                "the dask executor needs dask.distributed: pip install 'mocap-gym[dask]'"
            ) from e
        self.scheduler = scheduler
        self._cluster = None
        if scheduler:
            self.client = Client(scheduler)
            n = len(self.client.scheduler_info().get("workers", {}))
            self.workers = max(
                1,
                sum(
                    w.get("nthreads", 1)
                    for w in self.client.scheduler_info().get("workers", {}).values()
                )
                or n,
            )
        else:
            self.workers = int(workers or cpu_count())
            self._cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=dashboard_address,  # ":0": any free port, never a clash
            )
            self.client = Client(self._cluster)
        with contextlib.suppress(Exception):  # no dashboard (bokeh missing): no link
            log.info("dask dashboard: %s", self.client.dashboard_link)
        self.window = int(window or 2 * self.workers)

    def describe(self) -> str:
        where = self.scheduler or f"LocalCluster, {self.workers} worker(s)"
        return f"dask ({where})"

    def map_unordered(self, fn, items):
        from distributed import as_completed

        it = iter(items)
        pending: dict[Any, Any] = {}
        seq = as_completed()
        for item in it:
            fut = self.client.submit(fn, item, pure=False)
            pending[fut.key] = item
            seq.add(fut)
            if len(pending) >= self.window:
                break
        for fut in seq:
            item = pending.pop(fut.key)
            try:
                result = fut.result()
            except Exception:
                yield item, None, traceback.format_exc()
            else:
                yield item, result, None
            fut.release()
            nxt = next(it, None)
            if nxt is not None:
                f2 = self.client.submit(fn, nxt, pure=False)
                pending[f2.key] = nxt
                seq.add(f2)

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


EXECUTORS = ("serial", "process", "dask")


def make_executor(
    name: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    **kw: Any,
) -> Executor:
    """``serial``, ``process`` or ``dask``; ``scheduler`` implies dask."""
    if scheduler and name not in ("dask",):
        if name != "process":
            raise ValueError(f"--scheduler goes with the dask executor, not {name!r}")
        name = "dask"
    if name == "serial":
        return SerialExecutor()
    if name == "process":
        return ProcessExecutor(workers, **kw)
    if name == "dask":
        return DaskExecutor(workers, scheduler=scheduler, **kw)
    raise ValueError(f"unknown executor {name!r}; expected one of {', '.join(EXECUTORS)}")

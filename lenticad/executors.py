"""Where block and strip tasks run: in this process, in a local process pool, or on dask.distributed.

Every executor is a callable ``map(func, jobs)`` that yields ``func(job)`` for every job, in any
order. Tasks are pure functions of their job that write their own files atomically, so a task that
is run twice (a retry after a worker died) writes the same bytes, and results do not depend on
where they ran.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any

from .exceptions import ParameterError


def peak_rss_mb() -> float:
    """This process's peak resident memory (MB): Linux's VmHWM, which starts afresh at exec.

    (``getrusage``'s ``ru_maxrss`` survives fork and exec, so a worker spawned by a large process
    would report its parent's size.)
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def in_process(func: Callable, jobs: Iterable[Any]) -> Iterator[Any]:
    """Run the tasks one after the other here (each may use every core itself, e.g. through numba)."""
    for job in jobs:
        yield func(job)


class ProcessPool:
    """A local pool of ``workers`` processes (spawned: no state leaks in from the parent)."""

    def __init__(self, workers: int | None = None):
        self.workers = max(1, workers or os.cpu_count() or 1)

    def __call__(self, func: Callable, jobs: Iterable[Any]) -> Iterator[Any]:
        jobs = list(jobs)
        if self.workers == 1 or len(jobs) <= 1:
            yield from in_process(func, jobs)
            return
        with ProcessPoolExecutor(max_workers=min(self.workers, len(jobs)), mp_context=get_context("spawn")) as pool:
            for fut in as_completed([pool.submit(func, j) for j in jobs]):
                yield fut.result()


class DaskCluster:
    """dask.distributed: ``address`` of a running scheduler, or ``"local"`` for a LocalCluster.

    Tasks are retried (``retries``) when a worker dies; install with ``pip install lenticad[dask]``.
    """

    def __init__(self, address: str, *, workers: int = 2, retries: int = 3):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ParameterError("--dask: dask.distributed is not installed (pip install 'lenticad[dask]')") from None
        self.retries = retries
        self._cluster = None
        if address == "local":
            self._cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            self.client = Client(self._cluster)
        else:
            try:
                self.client = Client(address, timeout=30)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ParameterError(
                    f"--dask: cannot reach the scheduler at {address!r} ({exc}); "
                    "give an address such as tcp://host:8786, or 'local'"
                ) from None

    def __call__(self, func: Callable, jobs: Iterable[Any]) -> Iterator[Any]:
        from distributed import as_completed as dask_completed

        futures = self.client.map(func, list(jobs), pure=False, retries=self.retries)
        for fut in dask_completed(futures):
            yield fut.result()

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()

    def __enter__(self) -> DaskCluster:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

"""Where block and strip tasks run: in this process, in a local process pool, or on dask.distributed.

Every executor is a callable ``map(func, jobs)`` that yields ``func(job)`` for every job, in any
order. Tasks are pure functions of their job that write their own files atomically, so a task that
is run twice (a retry after a worker died) writes the same bytes, and results do not depend on
where they ran.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any

from .exceptions import ParameterError, WorkerError, WorkerStartError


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


class TreePeak:
    """Peak resident memory of this process and all its children, sampled (psutil) in a thread.

    ``with TreePeak() as peak: ...`` then ``peak.mb``: the largest sum of RSS over the process tree
    seen every ``interval_s`` (and once at the start and the end). Sampling can miss a peak shorter
    than the interval; each process's own exact peak is :func:`peak_rss_mb`.
    """

    def __init__(self, interval_s: float = 0.05):
        self.interval_s = interval_s
        self.mb = 0.0
        self._stop = None
        self._thread = None

    def sample(self) -> float:
        """Sample the tree's resident memory now; returns the peak so far (MB)."""
        import psutil

        me = psutil.Process()
        total = 0
        for p in [me, *me.children(recursive=True)]:
            try:
                total += p.memory_info().rss
            except (psutil.NoSuchProcess, psutil.AccessDenied):
                continue
        self.mb = max(self.mb, total / 2**20)
        return self.mb

    def _run(self) -> None:
        while not self._stop.wait(self.interval_s):
            self.sample()

    def __enter__(self) -> TreePeak:
        import threading

        self._stop = threading.Event()
        self.sample()
        self._thread = threading.Thread(target=self._run, name="lenticad-tree-peak", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self.sample()


def in_process(func: Callable, jobs: Iterable[Any]) -> Iterator[Any]:
    """Run the tasks one after the other here (each may use every core itself, e.g. through numba)."""
    for job in jobs:
        yield func(job)


def _share_cores(counter, workers: int) -> None:
    """Pin this worker to its own share of the cores (every ``workers``-th one).

    Libraries that size their thread pools by the process's cores (manifold3d's TBB) then run one
    thread per core in all, instead of every worker running one per core of the machine: two mesh
    tasks at once on 2 cores took 9-20 % less wall time in two runs of ``benchmarks/bench_step_writer.py``. Skipped
    where there are fewer cores than workers or no affinity call (not Linux)."""
    if not hasattr(os, "sched_setaffinity"):
        return
    try:
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) < workers:
            return
        with counter.get_lock():
            index = counter.value
            counter.value += 1
        os.sched_setaffinity(0, [c for j, c in enumerate(cpus) if j % workers == index % workers])
    except OSError:  # a container that forbids it: run unpinned
        return


def _worker_start(started, counter, workers: int, share_cores: bool) -> None:
    """Pool initializer: count this worker as started (it imported everything a task needs), then share cores."""
    with started.get_lock():
        started.value += 1
    if share_cores:
        _share_cores(counter, workers)


def unimportable_main() -> str | None:
    """The main module's file name when spawned workers cannot import it (a script read from stdin, as
    ``<stdin>``); None when they can (a script file, ``python -m``) or need not (``python -c``, a prompt)."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if path is None or getattr(main, "__spec__", None) is not None or os.path.isfile(path):
        return None
    return str(path)


def death_cause(exit_codes: list[int | None]) -> str:
    """What the exit codes of a broken pool's workers say (a negative code is the signal that ended it; the
    pool itself sends SIGTERM to the survivors, so those say nothing)."""
    import signal

    codes = [c for c in exit_codes if c is not None and c != -signal.SIGTERM]
    if any(c == -signal.SIGKILL for c in codes):
        return "killed by SIGKILL (the kernel's out-of-memory killer, or kill -9): try fewer `jobs` or more memory"
    signals = sorted({-c for c in codes if c < 0})
    if signals:
        names = ", ".join(signal.Signals(n).name if n in signal.Signals._value2member_map_ else str(n) for n in signals)
        return f"killed by {names}"
    errors = sorted({c for c in codes if c > 0})
    if errors:
        return f"exited with code {', '.join(map(str, errors))} (a Python error in the worker; its traceback is above)"
    return "ended without an exit code we could read"


class ProcessPool:
    """A local pool of ``workers`` processes (spawned: no state leaks in from the parent).

    A worker that dies (killed, out of memory) breaks the pool; the tasks not yet finished are then
    run again in a fresh pool, up to ``retries`` times, as dask.distributed retries a dead worker's
    tasks (the tasks are pure: a rerun writes the same bytes). Workers that could not start at all (the
    main module cannot be imported, an import error) are not retried: the error says why and what to do.
    """

    def __init__(self, workers: int | None = None, retries: int = 3, share_cores: bool = False):
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.retries = retries
        self.share_cores = share_cores

    def __call__(self, func: Callable, jobs: Iterable[Any]) -> Iterator[Any]:
        import warnings
        from concurrent.futures.process import BrokenProcessPool

        jobs = list(jobs)
        if self.workers == 1 or len(jobs) <= 1:
            yield from in_process(func, jobs)
            return
        main = unimportable_main()
        if main is not None:
            raise WorkerStartError(
                f"worker processes cannot start: each re-imports the main module, and {main!r} is no file (a "
                "script read from standard input?); save the script to a file and run that, or use one job "
                "(`jobs=1`)"
            )
        pending = dict(enumerate(jobs))
        deaths = 0
        while pending:
            ctx = get_context("spawn")
            n_workers = min(self.workers, len(pending))
            started = ctx.Value("i", 0)
            procs: list = []
            try:
                with ProcessPoolExecutor(
                    max_workers=n_workers,
                    mp_context=ctx,
                    initializer=_worker_start,
                    initargs=(started, ctx.Value("i", 0), n_workers, self.share_cores),
                ) as pool:
                    futures = {pool.submit(func, job): i for i, job in pending.items()}
                    procs = list(getattr(pool, "_processes", {}).values())  # for their exit codes, if one dies
                    for fut in as_completed(futures):
                        result = fut.result()
                        del pending[futures[fut]]
                        yield result
            except BrokenProcessPool:
                for p in procs:
                    p.join(timeout=5)
                cause = death_cause([p.exitcode for p in procs])
                if started.value == 0:
                    raise WorkerError(
                        f"worker processes could not start: they {cause.split(' (')[0]}; the error above says "
                        "why (often an import error in the worker); run with `jobs=1` to see it in this process"
                    ) from None
                deaths += 1
                if deaths > self.retries:
                    raise WorkerError(
                        f"a worker process died {deaths} times ({cause}) with {len(pending)} task(s) unfinished"
                    ) from None
                warnings.warn(
                    f"a worker process died ({cause}); running its {len(pending)} unfinished task(s) again "
                    f"(retry {deaths} of {self.retries})",
                    stacklevel=2,
                )


class DaskCluster:
    """dask.distributed: ``address`` of a running scheduler, or ``"local"`` for a LocalCluster.

    Tasks are retried (``retries``) when a worker dies; install with ``pip install lenticad[dask]``.
    """

    def __init__(self, address: str, *, workers: int = 2, retries: int = 3):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ParameterError("`dask`: dask.distributed is not installed (pip install 'lenticad[dask]')") from None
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
                    f"`dask`: cannot reach the scheduler at {address!r} ({exc}); "
                    "give an address such as tcp://host:8786, or 'local'"
                ) from None

    def __call__(self, func: Callable, jobs: Iterable[Any]) -> Iterator[Any]:
        from distributed import as_completed as dask_completed

        futures = self.client.map(func, list(jobs), pure=False, retries=self.retries)
        for fut in dask_completed(futures):
            yield fut.result()

    def close(self) -> None:
        """Close the client (and the LocalCluster this object started)."""
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()

    def __enter__(self) -> DaskCluster:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def available_memory_bytes() -> float | None:
    """The memory available for new work now (psutil's ``available``: free plus reclaimable), None if unknown."""
    try:
        import psutil

        return float(psutil.virtual_memory().available)
    except Exception:  # pragma: no cover - psutil cannot read it on this system
        return None

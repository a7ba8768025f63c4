"""Many impacts in parallel, behind one ``concurrent.futures`` executor: Dask by default.

Every impact is a separate YADE process, so a worker thread only waits on its subprocess.
Without a scheduler address the impacts run on an in-process Dask ``LocalCluster`` with one
thread per core (or ``workers``); with one (``tcp://host:8786``) on that cluster's workers, each
of which needs yade and rockbounce installed; without ``distributed`` installed, on a local
thread pool.  Results come back as they finish, in any order.
"""

from __future__ import annotations

import contextlib
import os
from concurrent.futures import FIRST_COMPLETED, Executor, ThreadPoolExecutor, wait
from typing import Callable, Iterable, Iterator

from rockbounce.runner.simulate import ImpactResult, simulate
from rockbounce.space import ParameterError, run_arguments


def simulate_point(point: dict, options: dict) -> ImpactResult:
    """Run one design point (of any campaign domain, ``space.run_arguments``); any exception
    becomes a ``crashed`` result, never lost."""
    try:
        return simulate(**run_arguments(point), **options)
    except Exception as error:  # noqa: BLE001 - the campaign records it and goes on
        return ImpactResult(inputs=dict(point), status="crashed", message=f"{type(error).__name__}: {error}")


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


@contextlib.contextmanager
def impact_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[tuple[Executor, int]]:
    """``(executor, slots)``: a ``concurrent.futures`` executor for impacts and how many run at once.

    ``scheduler``: a Dask scheduler's address; None: an in-process Dask ``LocalCluster`` of
    ``workers`` threads (default one per core), or a thread pool where Dask is not installed."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        if scheduler is not None:
            raise
        slots = workers or default_workers()
        with ThreadPoolExecutor(slots) as executor:
            yield executor, slots
        return
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            slots = workers or default_workers()
            cluster = stack.enter_context(
                LocalCluster(n_workers=1, threads_per_worker=slots, processes=False, dashboard_address=None)
            )
            client = stack.enter_context(Client(cluster))
        else:
            client = stack.enter_context(Client(scheduler, timeout="30s"))
            slots = workers or max(1, sum(client.nthreads().values()))
        executor = client.get_executor(pure=False)
        try:
            yield executor, slots
        finally:
            executor.shutdown(wait=False)


def run_impacts(
    points: Iterable[tuple[int, dict]],
    options: dict,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    on_start: Callable[[int], None] | None = None,
) -> Iterator[tuple[int, ImpactResult]]:
    """Yield ``(run, result)`` for every ``(run, point)`` as the runs finish.

    ``options`` are keyword arguments of ``simulate`` shared by all runs. At most ``workers``
    runs are in flight (default: one per core, or the cluster's total threads with a
    scheduler; see ``impact_executor``); ``on_start(run)`` is called when a run is submitted.
    """
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise ParameterError("workers", workers, "an integer >= 1")
    with impact_executor(workers, scheduler) as (executor, slots):
        queue = iter(points)
        running = {}
        while True:
            while len(running) < slots:
                item = next(queue, None)
                if item is None:
                    break
                run, point = item
                running[executor.submit(simulate_point, point, options)] = run
                if on_start:
                    on_start(run)
            if not running:
                return
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for future in done:
                yield running.pop(future), future.result()

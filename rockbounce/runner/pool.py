"""Many impacts in parallel: a local pool (default) or an existing Dask cluster.

Every impact is a separate YADE process, so the local pool is a thread pool whose
threads only wait on their subprocess: one worker per core by default. With a
Dask scheduler address the same function runs on the cluster's workers (each needs
yade and rockbounce installed); results come back as they finish, in any order.
"""

from __future__ import annotations

import os
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from typing import Callable, Iterable, Iterator

from rockbounce.runner.simulate import ImpactResult, simulate
from rockbounce.space import INPUT_NAMES, ParameterError


def simulate_point(point: dict, options: dict) -> ImpactResult:
    """Run one design point; any exception becomes a ``crashed`` result, never lost."""
    try:
        return simulate(**{name: point[name] for name in INPUT_NAMES}, **options)
    except Exception as error:  # noqa: BLE001 - the campaign records it and goes on
        return ImpactResult(inputs=dict(point), status="crashed", message=f"{type(error).__name__}: {error}")


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def run_impacts(points: Iterable[tuple[int, dict]], options: dict, *, workers: int | None = None,
                scheduler: str | None = None,
                on_start: Callable[[int], None] | None = None) -> Iterator[tuple[int, ImpactResult]]:
    """Yield ``(run, result)`` for every ``(run, point)`` as the runs finish.

    ``options`` are keyword arguments of ``simulate`` shared by all runs. At most
    ``workers`` runs are in flight (default: one per core, or the cluster's
    total threads with a scheduler); ``on_start(run)`` is called when a run is
    submitted.
    """
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise ParameterError("workers", workers, "an integer >= 1")
    if scheduler is None:
        executor = ThreadPoolExecutor(workers or default_workers())
        submit = lambda point: executor.submit(simulate_point, point, options)  # noqa: E731
        limit = workers or default_workers()
        close = lambda: executor.shutdown(wait=True, cancel_futures=True)  # noqa: E731
    else:
        from distributed import Client

        client = Client(scheduler, timeout="30s")
        limit = workers or max(1, sum(client.nthreads().values()))
        submit = lambda point: client.submit(simulate_point, point, options, pure=False)  # noqa: E731
        close = client.close
    queue = iter(points)
    running = {}
    try:
        while True:
            while len(running) < limit:
                item = next(queue, None)
                if item is None:
                    break
                run, point = item
                running[_as_future(submit(point))] = run
                if on_start:
                    on_start(run)
            if not running:
                return
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for future in done:
                yield running.pop(future), future.result()
    finally:
        close()


def _as_future(future):
    """Dask futures are waited on through concurrent.futures' ``wait`` via this adapter."""
    if hasattr(future, "add_done_callback") and not hasattr(future, "key"):
        return future
    from concurrent.futures import Future

    bridge = Future()

    def relay(dask_future):
        try:
            bridge.set_result(dask_future.result())
        except Exception as error:  # noqa: BLE001
            bridge.set_exception(error)

    future.add_done_callback(relay)
    bridge.dask_future = future  # keep it alive while it runs
    return bridge

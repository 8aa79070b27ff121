"""Where the cells of a workspace run execute: this process, a local process pool, or
a Dask distributed cluster.

Each executor calls ``fn(*job)`` for every job (the arguments of
:func:`~cdpr_accuracy.workspace.run.analyze_cell`, the scenario first), hands each
result to ``done(result, count)`` in the calling thread as it arrives, and returns a
description of itself for the run's ``executor`` field. ``stop()`` is polled between
cells: once it is true no new cell starts and the running ones finish (the CLI's
Ctrl-C handler and the ROS action's cancel set it; docs/ros.md, "The action
``~/analyze_workspace``"). A job that raises in the executor (a worker process died, a
pickling error) becomes ``on_error(job, text)``. The cell computation is
deterministic, so every executor gives the same numbers.

The process pool starts its workers with ``forkserver`` (``spawn`` on Windows), so no
thread of the caller (e.g. a ROS executor's) is forked; ``fn`` is pickled by
reference and must be a module-level function. The workers end by themselves once
the process that started the pool is gone (:func:`watch_parent`).
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .run import CellJob, CellResult

    # done(cell, count): a cell's result and how many cells are done so far
    Done = Callable[[CellResult, int], None]
    # on_error(job, message): the failed cell of a job the executor lost
    OnError = Callable[[CellJob, str], CellResult]

__all__ = ["run_dask", "run_pool", "run_serial", "watch_parent"]


def run_serial(fn: Callable[..., CellResult], jobs: Sequence[CellJob], done: Done,
               stop: Callable[[], bool]) -> str:
    """Every job in this process, one after the other, in grid order."""
    for k, job in enumerate(jobs):
        if stop():
            break
        done(fn(*job), k + 1)
    return "serial (this process)"


def run_pool(n: int, fn: Callable[..., CellResult], jobs: Sequence[CellJob], done: Done,
             stop: Callable[[], bool], on_error: OnError) -> str:
    """The jobs in a local pool of ``n`` worker processes (see the module doc)."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # forkserver: workers start from a clean process (no threads of the caller, e.g.
    # a ROS executor, are forked)
    ctx = multiprocessing.get_context("forkserver" if sys.platform != "win32" else "spawn")
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=watch_parent,
                             initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(fn, *job): job for job in jobs}
        pending, count = set(futures), 0
        while pending:
            # wake up at least every 0.2 s to poll `stop`
            finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for fut in finished:
                job = futures[fut]
                if fut.cancelled():
                    continue
                try:
                    cell = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. a worker process died
                    cell = on_error(job, f"worker error: {type(exc).__name__}: {exc}")
                count += 1
                done(cell, count)
            if pending and stop():
                for fut in pending:                 # the running ones finish
                    fut.cancel()
    return f"process pool ({n} workers)"


def watch_parent(pid: int, period: float = 0.5) -> None:
    """Initializer of the pool's worker processes: end the worker once process ``pid``
    (the one that started the pool) is gone; checked every ``period`` s. A node stopped
    by SIGINT/SIGTERM leaves with ``os._exit`` and a killed command never shuts its pool
    down; the workers (children of the forkserver, not of ``pid``) would otherwise wait
    for work forever.
    """

    def watch() -> None:
        while True:
            time.sleep(period)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except OSError:               # e.g. EPERM: the process exists
                pass

    threading.Thread(target=watch, name="cdpr_accuracy_parent_watch", daemon=True).start()


def run_dask(scheduler: Any, fn: Callable[..., CellResult], jobs: Sequence[CellJob],
             done: Done, stop: Callable[[], bool], on_error: OnError) -> str:
    """The jobs on a Dask cluster: ``scheduler`` is its address (a client is opened and
    closed here) or a ``distributed.Client`` (left open). The scenario (the first item of
    every job, the same for all) is scattered to every worker once.
    """
    from distributed import Client, as_completed

    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        scenario = client.scatter(jobs[0][0], broadcast=True) if jobs else None
        futures = [client.submit(fn, scenario, *job[1:], pure=False) for job in jobs]
        index = {f.key: job for f, job in zip(futures, jobs, strict=True)}
        for count, fut in enumerate(as_completed(futures), 1):
            job = index[fut.key]
            try:
                cell = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker, a pickling error
                cell = on_error(job, f"dask error: {type(exc).__name__}: {exc}")
            done(cell, count)
            if stop():
                client.cancel([f for f in futures if not f.done()])
                break
        workers = len(client.scheduler_info().get("workers", {}))
        address = client.scheduler.address
    finally:
        if own:
            client.close()
    return f"dask ({address}, {workers} workers)"

"""The node's compute worker: one thread, a bounded queue, counters (no ROS import).

Jobs run one at a time; while one runs, ``latest`` keeps only the newest waiting job,
``fifo`` up to ``queue_size`` (the oldest dropped). Every job is run (``completed`` or
``failed``: its exception goes to ``on_error`` and the worker goes on) or ``replaced``.
See docs/ros.md.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Job", "Worker", "QUEUE_POLICIES"]

QUEUE_POLICIES = ("latest", "fifo")


@dataclass
class Job:
    """``run()`` does the work; ``on_error(exc)`` reports an exception of ``run``."""

    run: Callable[[], None]
    on_error: Callable[[BaseException], None] | None = None
    label: str = ""


class Worker:
    """Runs :class:`Job` s one at a time in a daemon thread (see the module doc)."""

    def __init__(self, policy: str = "latest", queue_size: int = 1,
                 name: str = "cdpr_accuracy_worker"):
        self._cond = threading.Condition()
        self._queue: collections.deque[Job] = collections.deque()
        self._policy, self._queue_size = "latest", 1
        self.configure(policy, queue_size)
        self._stop = False
        self._running: Job | None = None
        self._started_at = 0.0
        self.counts = {"submitted": 0, "completed": 0, "failed": 0, "replaced": 0}
        self.last_compute_time = float("nan")
        self.last_error = ""
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def configure(self, policy: str, queue_size: int) -> None:
        """Change the queue policy (``latest`` or ``fifo``) and size (>= 1)."""
        if policy not in QUEUE_POLICIES:
            raise ValueError(f"queue policy must be one of {', '.join(QUEUE_POLICIES)}, "
                             f"got {policy!r}")
        if int(queue_size) < 1:
            raise ValueError(f"queue size must be at least 1, got {queue_size!r}")
        with self._cond:
            self._policy, self._queue_size = policy, int(queue_size)

    def submit(self, job: Job) -> int:
        """Queue ``job``; returns how many waiting jobs it replaced (or pushed out)."""
        with self._cond:
            self.counts["submitted"] += 1
            limit = 1 if self._policy == "latest" else self._queue_size
            dropped = 0
            while len(self._queue) >= limit:
                self._queue.popleft()
                dropped += 1
            self.counts["replaced"] += dropped
            self._queue.append(job)
            self._cond.notify()
            return dropped

    def state(self) -> dict:
        """A consistent snapshot: counters, queue depth, what runs and since when."""
        with self._cond:
            out = dict(self.counts)
            out["waiting"] = len(self._queue)
            out["state"] = "computing" if self._running is not None else "idle"
            out["running"] = self._running.label if self._running is not None else ""
            out["running_for"] = (time.monotonic() - self._started_at
                                  if self._running is not None else 0.0)
            out["last_compute_time"] = self.last_compute_time
            out["last_error"] = self.last_error
            out["policy"] = self._policy
            out["queue_size"] = self._queue_size
            return out

    def alive(self) -> bool:
        """The worker thread runs (false only after :meth:`stop` or a fatal error)."""
        return self._thread.is_alive()

    def idle(self) -> bool:
        """Nothing runs and nothing waits."""
        with self._cond:
            return self._running is None and not self._queue

    def stop(self, timeout: float = 1.0) -> None:
        """Stop after the running job (waiting jobs are discarded); wait at most
        ``timeout`` s for it (the thread is a daemon: a computation still running when
        the process exits is abandoned).
        """
        self.request_stop()
        self.join(timeout)

    def request_stop(self) -> None:
        """Ask the thread to stop after the running job and discard the waiting ones
        (returns at once; several workers can be asked before any is waited for).
        """
        with self._cond:
            self._stop = True
            self._queue.clear()
            self._cond.notify()

    def join(self, timeout: float) -> bool:
        """Wait at most ``timeout`` s for the thread to end; true when it has ended."""
        self._thread.join(max(0.0, timeout))
        return not self._thread.is_alive()

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._stop:
                    self._cond.wait()
                if self._stop:
                    return
                job = self._queue.popleft()
                self._running, self._started_at = job, time.monotonic()
            t0 = time.perf_counter()
            ok = True
            try:
                job.run()
            except Exception as exc:            # noqa: BLE001 - reported, worker goes on
                ok = False
                err = f"{type(exc).__name__}: {exc}"
                if job.on_error is not None:
                    try:
                        job.on_error(exc)
                    except Exception as exc2:   # noqa: BLE001
                        err += f" (and reporting it failed: {type(exc2).__name__}: {exc2})"
            with self._cond:
                self.last_compute_time = time.perf_counter() - t0
                if ok:
                    self.counts["completed"] += 1
                else:
                    self.counts["failed"] += 1
                    self.last_error = err
                self._running = None
                self._cond.notify_all()

"""The node's health per concern, as plain data (no ROS import; see docs/ros.md).

Four concerns, each reported as a status of its own on ``/diagnostics``
(:mod:`.diagnostics`): ``samples`` (``cable_lengths``), ``service``
(``~/analyze_pose``), ``workspace`` (``~/analyze_workspace``) and ``description``
(``robot_parameters``). Each keeps its counters, the outcome of its latest input (a
rejection or failure is remembered until a later input of the same concern succeeds,
so the status returns to OK by itself) and the times of its recent events, from
which the input rate and the count of recent rejections are computed. Thread-safe.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["CONCERNS", "COUNTERS", "RECENT_WINDOW", "TIMES", "ConcernState", "Health"]

#: the concerns, in their published order
CONCERNS = ('samples', 'service', 'workspace', 'description')
#: the event counters of each concern (every one is reported)
COUNTERS = {
    'samples': ('samples_received', 'samples_invalid', 'samples_analysed', 'samples_failed',
                'samples_ignored_joints'),
    'service': ('service_calls', 'service_failed'),
    'workspace': ('workspace_goals', 'workspace_rejected', 'workspace_failed'),
    'description': ('robot_parameters_accepted', 'robot_parameters_rejected'),
}
#: the compute times (s) remembered per concern, reported as last_<key>_time
TIMES = {'samples': ('estimate', 'result'), 'service': ('service',),
         'workspace': ('workspace',), 'description': ()}
#: the window (s) of the input rate and of the recent rejections
RECENT_WINDOW = 10.0
#: at most this many event times are kept per concern (bounds memory under a flood)
_MAX_EVENTS = 100_000


@dataclass
class ConcernState:
    """A copy of one concern's state: ``error`` is '' when its latest input succeeded
    (or none came), else why it did not; ``recent_inputs`` / ``recent_failures`` count
    the events of the last :data:`RECENT_WINDOW` s and ``input_rate`` (Hz) is
    ``recent_inputs`` over that window (the mean rate of the last window).
    """

    counts: dict[str, int]
    times: dict[str, float]
    error: str
    recent_inputs: int
    recent_failures: int
    input_rate: float


@dataclass
class _Concern:
    counts: dict[str, int]
    times: dict[str, float]
    error: str = ''
    last_seq: int = -1
    inputs: deque = field(default_factory=lambda: deque(maxlen=_MAX_EVENTS))
    failures: deque = field(default_factory=lambda: deque(maxlen=_MAX_EVENTS))


class Health:
    """Counters, latest outcome and recent events of every concern.

    ``clock`` (s, monotonic) is injectable for tests.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic,
                 window: float = RECENT_WINDOW) -> None:
        self._clock = clock
        self._window = float(window)
        self._lock = threading.Lock()
        self._seq = 0
        self._c = {c: _Concern(dict.fromkeys(COUNTERS[c], 0),
                               dict.fromkeys(TIMES[c], math.nan)) for c in CONCERNS}

    @property
    def window(self) -> float:
        """The window (s) of the recent counts and of the rate."""
        return self._window

    def received(self, concern: str, counter: str | None = None) -> int:
        """An input of ``concern`` arrived (counted in ``counter`` when given); returns
        its sequence number, which orders the outcomes (:meth:`succeeded`, :meth:`failed`).
        """
        with self._lock:
            c = self._c[concern]
            if counter is not None:
                c.counts[counter] += 1
            c.inputs.append(self._clock())
            self._seq += 1
            return self._seq

    def count(self, concern: str, counter: str, n: int = 1) -> None:
        """Add ``n`` to a counter of ``concern``."""
        with self._lock:
            self._c[concern].counts[counter] += n

    def succeeded(self, concern: str, seq: int, counter: str | None = None,
                  times: dict[str, float] | None = None) -> None:
        """The input ``seq`` of ``concern`` succeeded: the concern's error is cleared
        unless a later input's outcome is already recorded.
        """
        with self._lock:
            c = self._c[concern]
            if counter is not None:
                c.counts[counter] += 1
            c.times.update(times or {})
            if seq >= c.last_seq:
                c.last_seq, c.error = seq, ''

    def failed(self, concern: str, seq: int, error: str, counter: str | None = None,
               times: dict[str, float] | None = None) -> None:
        """The input ``seq`` of ``concern`` was rejected or its work failed (``error``
        says why): counted as a recent failure, and the concern's error unless a later
        input's outcome is already recorded.
        """
        with self._lock:
            c = self._c[concern]
            if counter is not None:
                c.counts[counter] += 1
            c.times.update(times or {})
            c.failures.append(self._clock())
            if seq >= c.last_seq:
                c.last_seq, c.error = seq, error

    def set_times(self, concern: str, **times: float) -> None:
        """Remember compute times (s) of ``concern``."""
        with self._lock:
            self._c[concern].times.update(times)

    def state(self, concern: str) -> ConcernState:
        """A copy of ``concern``'s state now."""
        now = self._clock()
        with self._lock:
            c = self._c[concern]
            for q in (c.inputs, c.failures):
                while q and q[0] < now - self._window:
                    q.popleft()
            return ConcernState(dict(c.counts), dict(c.times), c.error, len(c.inputs),
                                len(c.failures), len(c.inputs) / self._window)

    def counts(self) -> dict[str, int]:
        """Every counter of every concern (their names are distinct)."""
        with self._lock:
            return {k: v for c in self._c.values() for k, v in c.counts.items()}

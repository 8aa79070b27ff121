"""Test-only fault injection of the node (not part of the ROS interface; never on a robot).

``CDPR_ACCURACY_FAULT_INJECTION`` is read once at node start; unset or empty, every hook
is a no-op. A comma-separated list of ``raise@S`` (the sample with stamp ``sec == S``
raises before its analysis), ``raise_after_estimate@S`` (after its estimate),
``oom@S`` (the sample raises ``MemoryError``, an allocation the system refused),
``hold@S:T`` (the worker sleeps ``T`` s first) and ``service_raise@N`` (the ``N``-th
``~/analyze_pose`` call raises). See docs/ros.md.
"""

from __future__ import annotations

import os
import time

__all__ = ["ENV", "InjectedFault", "FaultInjection", "from_environment"]

ENV = "CDPR_ACCURACY_FAULT_INJECTION"
_KINDS = ("raise", "raise_after_estimate", "oom", "hold", "service_raise")


class InjectedFault(RuntimeError):
    """The exception a fault injection raises."""


class FaultInjection:
    """Parsed faults (see the module doc); ``active`` is false when none is set."""

    def __init__(self, spec: str = ""):
        self.spec = spec.strip()
        self._faults: dict[tuple[str, int], float] = {}
        for item in filter(None, (s.strip() for s in self.spec.split(","))):
            kind, sep, rest = item.partition("@")
            if not sep or kind not in _KINDS:
                raise ValueError(f"{ENV}: bad item {item!r} (expected one of "
                                 f"{', '.join(k + '@N' for k in _KINDS)})")
            key, _, arg = rest.partition(":")
            try:
                n = int(key)
                value = float(arg) if kind == "hold" else 0.0
            except ValueError:
                raise ValueError(f"{ENV}: bad item {item!r}") from None
            if kind == "hold" and not value >= 0.0:
                raise ValueError(f"{ENV}: bad hold time in {item!r}")
            self._faults[(kind, n)] = value

    @property
    def active(self) -> bool:
        """Some fault is configured."""
        return bool(self._faults)

    def before_sample(self, stamp_sec: int) -> None:
        """Hook at the start of a sample's computation (worker thread)."""
        if not self._faults:
            return
        hold = self._faults.get(("hold", stamp_sec))
        if hold:
            time.sleep(hold)
        if ("raise", stamp_sec) in self._faults:
            raise InjectedFault(f"injected fault before the analysis of sample {stamp_sec}")
        if ("oom", stamp_sec) in self._faults:
            raise MemoryError

    def after_estimate(self, stamp_sec: int) -> None:
        """Hook right after a sample's estimate was published (worker thread)."""
        if self._faults and ("raise_after_estimate", stamp_sec) in self._faults:
            raise InjectedFault(f"injected fault after the estimate of sample {stamp_sec}")

    def service_call(self, number: int) -> None:
        """Hook at the start of the ``number``-th service computation (1-based)."""
        if self._faults and ("service_raise", number) in self._faults:
            raise InjectedFault(f"injected fault in analyze_pose call {number}")


def from_environment() -> FaultInjection:
    """The faults of ``CDPR_ACCURACY_FAULT_INJECTION`` (none when unset or empty)."""
    return FaultInjection(os.environ.get(ENV, ""))

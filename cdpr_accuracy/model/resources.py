"""The memory the process holds, for the memory budget of an analysis (docs/method.md §8.5).

:func:`resident_mib` is the resident set now (``/proc/self/statm`` on Linux; where it
is missing, the peak of :func:`peak_mib`, which only overestimates), :func:`peak_mib`
the process's peak resident set since it started (``getrusage``); both in MiB.
"""

from __future__ import annotations

import os
import resource
import sys

__all__ = ["peak_mib", "resident_mib"]

_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096
_MIB = 1024.0 * 1024.0


def peak_mib() -> float:
    """Peak resident memory of the process since it started (MiB)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # kilobytes on Linux, bytes on macOS
    return peak / _MIB if sys.platform == "darwin" else peak / 1024.0


def resident_mib() -> float:
    """Resident memory of the process now (MiB)."""
    try:
        with open("/proc/self/statm", "rb") as f:
            return int(f.read().split()[1]) * _PAGE / _MIB
    except (OSError, ValueError, IndexError):
        return peak_mib()

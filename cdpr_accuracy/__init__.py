"""Certified accuracy of cable-driven parallel robots (docs/method.md).

The public API, without ROS::

    from cdpr_accuracy import analyze_scenario, load_scenario
    rep = analyze_scenario(load_scenario("config/merlet2019_planar.yaml"))
    rep.status, rep.certified, rep.lower, rep.upper     # Status.OK, True, [m, m, rad] x 2

The names below are imported on first use, so that ``import cdpr_accuracy.ros...``
or the command line's ``--help`` do not load the whole numerical stack.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__all__ = ["AnalysisReport", "Budget", "SideCertificate", "Status", "__version__", "analyze",
           "analyze_length_box", "analyze_scenario", "load_scenario"]

from .model.version import __version__

_HOME = {"AnalysisReport": "report", "SideCertificate": "report", "Status": "report",
         "Budget": "uncertainty.verify", "analyze": "analysis",
         "analyze_length_box": "analysis", "analyze_scenario": "analysis",
         "load_scenario": "model.scenario"}

if TYPE_CHECKING:
    from .analysis import analyze, analyze_length_box, analyze_scenario
    from .model.scenario import load_scenario
    from .report import AnalysisReport, SideCertificate, Status
    from .uncertainty.verify import Budget


def __getattr__(name: str) -> Any:
    if name in _HOME:
        return getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

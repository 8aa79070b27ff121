"""Every default value of an analysis, in one place (docs/method.md §8.5).

The scenario loader (:class:`~cdpr_accuracy.model.scenario.AnalysisSpec`), the
verification budget (:class:`~cdpr_accuracy.uncertainty.verify.Budget`), the
pipeline (:func:`~cdpr_accuracy.analysis.analyze`), the command line and the ROS
node read them from here.
"""

from __future__ import annotations

from typing import Final

__all__ = ["ALPHA", "CELL_MAX_DEPTH", "CERTIFY", "MAX_BOXES", "MAX_MEMORY", "MAX_TIME", "WALK"]

#: accuracy of the certified bounds, in the unit of each bound (m, rad, N)
ALPHA: Final[float] = 1e-5
#: run step 2 (the interval verification) after step 1
CERTIFY: Final[bool] = True
#: time budget (s) of the whole analysis (step 1, then step 2 with what is left)
MAX_TIME: Final[float] = 120.0
#: memory (MiB) an analysis may add to the process's resident memory
MAX_MEMORY: Final[float] = 2048.0
#: sub-box evaluations step 2 may spend (enclosures and bound evaluations)
MAX_BOXES: Final[int] = 2_000_000
#: the step-1 strategy: every code up to 2^12, the predicted extremal ones beyond
WALK: Final[str] = "auto"
#: times a cell of poses not certified is split in 2 along each gridded axis (maps with
#: ``--cells``, docs/method.md §13)
CELL_MAX_DEPTH: Final[int] = 2

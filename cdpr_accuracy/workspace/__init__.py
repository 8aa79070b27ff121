"""Workspace certification: the accuracy analysis over a grid of nominal poses.

Every cell of a :class:`WorkspaceGrid` is one nominal pose (the scenario's nominal
pose with the gridded components replaced; world frame, z up, m and rad); the
analysis bounds the pose error and the tensions (N) there, certified or not
(:func:`~cdpr_accuracy.analysis.analyze`, docs/method.md). A cell whose pose is not
reachable (no IK, slack cable) is a failed cell with the reason, never dropped.
Cells run in a local process pool (default), serially (``workers=1``), or on a Dask
cluster; every executor gives the same numbers. docs/ros.md describes the ROS action
built on it, the README the ``cdpr-accuracy workspace`` command and its files.

- :mod:`.grid`: :class:`WorkspaceGrid`, :class:`GridAxis`, :class:`GridError`;
- :mod:`.run`: :func:`analyze_cell`, :class:`CellResult`, :class:`WorkspaceResult`,
  :func:`analyze_workspace`;
- :mod:`.executors`: this process, the process pool, Dask; cancel;
- :mod:`.output`: the CSV, JSON and PNG files.
"""

from .grid import GridAxis, GridError, WorkspaceGrid
from .run import CellResult, WorkspaceResult, analyze_cell, analyze_workspace
from .run import cell_from_report as cell_from_report  # public before the split

__all__ = ["GridAxis", "WorkspaceGrid", "CellResult", "WorkspaceResult", "analyze_cell",
           "analyze_workspace", "GridError"]

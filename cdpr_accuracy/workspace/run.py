"""One workspace cell's analysis and the run over the whole grid.

Every cell is one nominal pose (world frame, z up, m and rad): its rest lengths come
from the IK with the scenario's redundancy resolution, and
:func:`~cdpr_accuracy.analysis.analyze` bounds the pose error ``X_r - X_n`` and the
tensions (N) there under the scenario's uncertainty (docs/method.md sections 4-8). A
cell that cannot be analysed (no IK, slack cable, an exception) is a failed
:class:`CellResult` with the reason, never dropped; :func:`analyze_workspace` returns
every cell in grid order in a :class:`WorkspaceResult`. The executors are in
:mod:`.executors`, the CSV/JSON/PNG outputs in :mod:`.output`.

Per cell, ``position_error`` is the largest Euclidean norm of the position part of
the error box (its farthest corner, m), ``orientation_error`` the same for the
orientation part (rad; planar: ``|theta|``); they are bounds of the true errors when
the cell is ``certified``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..model import defaults
from ..model.scenario import Scenario, load_scenario
from ..report import AnalysisReport, Status, TensionReport
from . import executors, output
from .grid import GridAxis, WorkspaceGrid

__all__ = ["CellJob", "CellResult", "WorkspaceResult", "analyze_cell", "analyze_workspace",
           "cell_from_report", "failed_cell"]

#: The arguments of :func:`analyze_cell`: scenario, index, pose, alpha, certify,
#: max_time, and for a cell of poses (``--cells``) its half widths (dof,) and the depth
#: of its splits.
CellJob = tuple[Scenario, int, np.ndarray, float, bool, float, np.ndarray | None, int]


@dataclass
class CellResult:
    """One cell: its ``pose`` (m, rad), the analysis outcome (``status`` as in
    :class:`~cdpr_accuracy.report.AnalysisReport`), the error bounds ``lower``/``upper``
    per dof, the norms of the error box (see module doc) and the tension ranges at
    both cable ends (N, per cable; NaN when failed).
    """

    index: int
    pose: list[float]
    success: bool
    status: str
    certified: bool
    message: str
    lower: list[float] = field(default_factory=list)
    upper: list[float] = field(default_factory=list)
    position_error: float = math.nan
    orientation_error: float = math.nan
    winch_min: list[float] = field(default_factory=list)
    winch_max: list[float] = field(default_factory=list)
    platform_min: list[float] = field(default_factory=list)
    platform_max: list[float] = field(default_factory=list)
    time: float = 0.0
    #: a cell of poses (``--cells``): its box (m, rad; empty for a grid point) and the
    #: number of sub-cells it was analysed as (1: not split)
    cell_lower: list[float] = field(default_factory=list)
    cell_upper: list[float] = field(default_factory=list)
    subcells: int = 1


def _box_norm(lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest Euclidean norm over the box ``[lower, upper]`` (its farthest corner)."""
    far = np.maximum(np.abs(lower), np.abs(upper))
    return float(np.sqrt(np.sum(far * far)))


def _position_rows(dof_names: tuple[str, ...]) -> tuple[list[int], list[int]]:
    """Indices of the position (x, y, z) and of the orientation components."""
    pos = [i for i, n in enumerate(dof_names) if n in ("x", "y", "z")]
    rot = [i for i, n in enumerate(dof_names) if n not in ("x", "y", "z")]
    return pos, rot


def cell_from_report(index: int, pose: np.ndarray, rep: AnalysisReport,
                     elapsed: float) -> CellResult:
    """The :class:`CellResult` of a cell's analysis report (``elapsed``: its time, s)."""
    n = len(rep.cable_names)
    nan = [math.nan] * n
    cell = CellResult(index, [float(v) for v in pose], bool(rep.success), rep.status,
                      bool(rep.certified), rep.message, time=elapsed)
    if rep.success:
        lo, hi = np.array(rep.lower, float), np.array(rep.upper, float)
        pos, rot = _position_rows(tuple(rep.dof_names))
        cell.lower, cell.upper = lo.tolist(), hi.tolist()
        cell.position_error = _box_norm(lo[pos], hi[pos])
        cell.orientation_error = _box_norm(lo[rot], hi[rot])
        t = rep.tensions
        cell.winch_min, cell.winch_max = list(t.winch_min), list(t.winch_max)
        cell.platform_min, cell.platform_max = list(t.platform_min), list(t.platform_max)
    else:
        cell.winch_min, cell.winch_max = list(nan), list(nan)
        cell.platform_min, cell.platform_max = list(nan), list(nan)
    return cell


def analyze_cell(scenario: Scenario, index: int, pose: np.ndarray, alpha: float,
                 certify: bool, max_time: float, half: np.ndarray | None = None,
                 depth: int = 0) -> CellResult:
    """Analyse one cell (top level, so that process pools and Dask can ship it): the
    grid point ``pose``, or with ``half`` (dof,) the box ``pose +- half`` of poses
    (:func:`certify_pose_cell`, split up to ``depth`` times). Never raises for a bad
    cell: an exception becomes a failed cell with its text.
    """
    from ..analysis import analyze
    from ..uncertainty.verify import Budget

    t0 = time.perf_counter()
    budget = Budget(max_time=max_time, max_boxes=scenario.analysis.max_boxes,
                    max_memory=scenario.analysis.max_memory)
    try:
        if half is not None:
            return certify_pose_cell(scenario, index, pose, np.asarray(half, float), alpha,
                                     budget, depth)
        rep = analyze(scenario.robot, scenario.uncertainty, pose=pose,
                      redundancy=scenario.nominal.redundancy, alpha=alpha, certify=certify,
                      budget=budget, walk=scenario.analysis.walk)
    except Exception as exc:  # noqa: BLE001 - a cell never takes the run down
        rep = AnalysisReport.failed(f"internal error: {type(exc).__name__}: {exc}",
                                    scenario.robot)
    return cell_from_report(index, pose, rep, time.perf_counter() - t0)


#: the share of a cell's time budget an attempt that may still be split gets
SPLIT_SHARE = 0.25


def _sub_cells(lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The 2^d halves of the box ``[lo, hi]`` along its d axes of nonzero width."""
    wide = np.flatnonzero(hi > lo)
    mid = 0.5 * (lo + hi)
    out = []
    for k in range(1 << len(wide)):
        a, b = lo.copy(), hi.copy()
        for j, axis in enumerate(wide):
            if k >> j & 1:
                a[axis] = mid[axis]
            else:
                b[axis] = mid[axis]
        out.append((a, b))
    return out


def certify_pose_cell(scenario: Scenario, index: int, pose: np.ndarray, half: np.ndarray,
                      alpha: float, budget: Any, depth: int) -> CellResult:
    """Certify the error bounds over the whole cell ``[pose - half, pose + half]``
    (m, rad; :func:`~cdpr_accuracy.analysis.analyze_pose_cell`, docs/method.md §13). A
    cell (or sub-cell) that is not certified is split in two along every axis of
    nonzero width and its halves analysed, up to ``depth`` levels; the cell's bounds
    are then the hull of its sub-cells', certified when every sub-cell's is. The time
    budget covers the whole cell (an attempt that may still be split gets
    ``SPLIT_SHARE`` of it); the message of a cell not certified names the first
    sub-cell that was not, with its reason.
    """
    from dataclasses import replace

    from ..analysis import analyze_pose_cell

    t0 = time.perf_counter()
    deadline = t0 + budget.max_time
    pending = [(pose - half, pose + half, 0)]
    done: list[AnalysisReport] = []
    failure = ""
    while pending:
        lo, hi, level = pending.pop()
        left = deadline - time.perf_counter()
        if left <= 0:
            failure = (f"time budget of the cell ({budget.max_time:g} s) spent with "
                       f"{len(pending) + 1} sub-cell(s) left")
            break
        # a (sub-)cell that may still be split gets a quarter of the cell's budget, so
        # that a failed attempt leaves time for its halves
        share = left if level >= depth else min(left, SPLIT_SHARE * budget.max_time)
        rep = analyze_pose_cell(scenario.robot, scenario.uncertainty, lo, hi,
                                scenario.nominal.redundancy, alpha=alpha,
                                budget=replace(budget, max_time=share))
        if rep.certified:
            done.append(rep)
        elif level < depth:
            pending.extend((a, b, level + 1) for a, b in _sub_cells(lo, hi))
        else:
            done.append(rep)
            if not failure:
                box = [[round(float(a), 9), round(float(b), 9)] for a, b in zip(lo, hi,
                                                                                strict=True)]
                failure = (f"sub-cell {box} (depth {level}) not certified: "
                           f"{rep.message or rep.status}")
    return _merge_cells(scenario, index, pose, half, done, failure, not pending,
                        time.perf_counter() - t0)


def _merge_cells(scenario: Scenario, index: int, pose: np.ndarray, half: np.ndarray,
                 reports: list[AnalysisReport], failure: str, complete: bool,
                 elapsed: float) -> CellResult:
    """One :class:`CellResult` for the cell from the reports of its sub-cells: the hull
    of their bounds (NaN where some sub-cell has none, or when sub-cells were left
    unanalysed, ``complete`` false), certified when all are.
    """
    robot = scenario.robot
    n = robot.n_cables
    ok = [r for r in reports if r.success]
    certified = not failure and bool(reports) and all(r.certified for r in reports)
    status = (Status.OK if certified else
              Status.NOT_CERTIFIED if ok else Status.FAILED)
    if not ok:
        cell = failed_cell((scenario, index, pose, 0.0, True, 0.0, half, 0),
                           failure or "no sub-cell analysed", status)
        cell.time = elapsed
    else:
        def hull(rows: list[list[float]], lower: bool) -> list[float]:
            vals = np.array(rows, dtype=float)
            if len(ok) < len(reports) or not complete:
                return [math.nan] * vals.shape[1]
            return (vals.min(axis=0) if lower else vals.max(axis=0)).tolist()

        rep = AnalysisReport(True, status, failure, robot.name, list(robot.dof_names),
                             list(robot.cable_names))
        rep.lower = hull([r.lower for r in ok], True)
        rep.upper = hull([r.upper for r in ok], False)
        ts = [r.tensions for r in ok if r.tensions is not None]
        assert len(ts) == len(ok)
        rep.tensions = TensionReport(
            list(robot.cable_names), winch_nominal=[math.nan] * n,
            winch_min=hull([t.winch_min for t in ts], True),
            winch_max=hull([t.winch_max for t in ts], False),
            platform_nominal=[math.nan] * n,
            platform_min=hull([t.platform_min for t in ts], True),
            platform_max=hull([t.platform_max for t in ts], False))
        rep.certified = certified
        cell = cell_from_report(index, pose, rep, elapsed)
    cell.cell_lower = (pose - half).tolist()
    cell.cell_upper = (pose + half).tolist()
    cell.subcells = len(reports)
    return cell


def failed_cell(job: CellJob, message: str, status: str = Status.FAILED) -> CellResult:
    """The cell of ``job`` (the arguments of :func:`analyze_cell`) when it has no
    analysis (NaN tensions, one per cable, as a failed analysis has).
    """
    nan = [math.nan] * job[0].robot.n_cables
    cell = CellResult(job[1], [float(v) for v in job[2]], False, status, False, message,
                      winch_min=list(nan), winch_max=list(nan), platform_min=list(nan),
                      platform_max=list(nan))
    half = job[6]
    if half is not None:
        cell.cell_lower = (np.asarray(job[2]) - half).tolist()
        cell.cell_upper = (np.asarray(job[2]) + half).tolist()
    return cell


@dataclass
class WorkspaceResult:
    """All cells (in grid order) of a workspace run, and what ran them (``executor``,
    ``elapsed`` wall time in s, ``canceled``).
    """

    robot: str
    dof_names: list[str]
    cable_names: list[str]
    axes: list[GridAxis]
    alpha: float
    certify: bool
    cells: list[CellResult]
    executor: str
    elapsed: float
    canceled: bool = False
    #: cells of poses (``--cells``) split up to ``max_depth`` times, not grid points
    cells_mode: bool = False
    max_depth: int = 0

    @property
    def n_failed(self) -> int:
        """Cells without an analysis (failed or canceled)."""
        return sum(not c.success for c in self.cells)

    @property
    def n_certified(self) -> int:
        """Cells whose bounds are certified."""
        return sum(c.certified for c in self.cells)

    @property
    def n_canceled(self) -> int:
        """Cells not run because the run was canceled."""
        return sum(c.status == "canceled" for c in self.cells)

    @property
    def success(self) -> bool:
        """Every cell was analysed (certified or not)."""
        return self.n_failed == 0

    def max_errors(self, certified_only: bool = True) -> tuple[float, float]:
        """Largest position (m) and orientation (rad) error over the (certified) cells."""
        cells = [c for c in self.cells if c.success and (c.certified or not certified_only)]
        if not cells:
            return math.nan, math.nan
        return (max(c.position_error for c in cells), max(c.orientation_error for c in cells))

    # -- output (see .output) ----------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form: the run's fields, ``axes`` and ``cells`` as dicts."""
        return {"robot": self.robot, "dof_names": self.dof_names,
                "cable_names": self.cable_names, "alpha": self.alpha,
                "certify": self.certify, "executor": self.executor,
                "elapsed": self.elapsed, "canceled": self.canceled,
                "cells_mode": self.cells_mode, "max_depth": self.max_depth,
                "axes": [asdict(a) for a in self.axes],
                "cells": [asdict(c) for c in self.cells]}

    def write_json(self, path: str | Path) -> None:
        """:meth:`to_dict` as JSON (NaN as null), see :func:`.output.write_json`."""
        output.write_json(self, path)

    def csv_header(self) -> list[str]:
        """The CSV columns, see :func:`.output.csv_header`."""
        return output.csv_header(self)

    def write_csv(self, path: str | Path) -> None:
        """One CSV row per cell, see :func:`.output.write_csv`."""
        output.write_csv(self, path)

    def plot(self, path: str | Path) -> None:
        """The PNG of the error bounds over the grid, see :func:`.output.plot`."""
        output.plot(self, path)

    def summary(self) -> str:
        """A few lines of text: the grid, the executor, the counts, the largest errors
        and every failed cell with its reason.
        """
        pmax, rmax = self.max_errors()
        pall, rall = self.max_errors(certified_only=False)
        lines = [f"robot {self.robot}: {len(self.cells)} cells over "
                 + " x ".join(f"{a.name} [{a.lower:g}, {a.upper:g}] ({a.count})"
                              for a in self.axes),
                 (f"cells of poses (every pose of a cell certified; split up to "
                  f"{self.max_depth} times)" if self.cells_mode else "grid points"),
                 f"executor: {self.executor}; {self.elapsed:.2f} s",
                 f"cells analysed: {len(self.cells) - self.n_failed}, failed: {self.n_failed}, "
                 f"certified to alpha = {self.alpha:g}: {self.n_certified}",
                 f"max certified position error: {pmax:.6g} m, orientation error: "
                 f"{rmax:.6g} rad",
                 f"max over all analysed cells (certified or not): {pall:.6g} m, "
                 f"{rall:.6g} rad"]
        if self.n_canceled:
            lines.append(f"canceled: {self.n_canceled} cells not run")
        for c in self.cells:
            if not c.success and c.status != "canceled":
                lines.append(f"cell {c.index} at {np.round(c.pose, 6).tolist()}: FAILED: "
                             f"{c.message}")
            elif self.cells_mode and c.success and not c.certified:
                lines.append(f"cell {c.index} at {np.round(c.pose, 6).tolist()}: not "
                             f"certified: {c.message}")
        return "\n".join(lines)


def analyze_workspace(scenario: Scenario | str | Path, grid: WorkspaceGrid | str,
                      alpha: float | None = None,
                      certify: bool | None = None, max_time: float | None = None,
                      workers: int | None = None, scheduler: Any = None,
                      progress: Callable[[int, int], None] | None = None,
                      on_cell: Callable[[CellResult, int, int], None] | None = None,
                      cancel: Callable[[], bool] | None = None, cells: bool = False,
                      max_depth: int = defaults.CELL_MAX_DEPTH) -> WorkspaceResult:
    """Analyse every cell of ``grid`` (see the module doc). ``alpha``/``certify``/
    ``max_time`` (per cell, s) default to the scenario's; ``workers``: size of the local
    process pool (default: the CPU count; 1: in this process); ``scheduler``: a Dask
    scheduler address or ``distributed.Client`` (then ``workers`` is ignored);
    ``progress(done, total)`` and ``on_cell(cell, done, total)`` are called after each
    cell (in the calling thread). ``cancel()`` is polled between cells: once it returns
    true no new cell starts (running cells finish), and every cell not run is in the
    result with status ``canceled`` (:attr:`WorkspaceResult.canceled`).

    ``scenario`` may be a path of a scenario file (loaded; ScenarioError) and ``grid``
    the CLI's text ``"x=-0.3:0.3:7,z=-0.5:0.1:7"`` (parsed; GridError).

    ``cells``: every grid point stands for the box of poses around it, half a spacing
    to each side along the gridded axes (the cells tile the grid's box, grown by half a
    spacing), and its bounds are certified for every pose of the box
    (:func:`certify_pose_cell`, split up to ``max_depth`` times where needed; the
    time budget ``max_time`` is per cell). It needs certification and an IK
    resolution that fixes values.
    """
    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    if isinstance(grid, str):
        grid = WorkspaceGrid.parse(grid, scenario.robot.dof_names)
    an = scenario.analysis
    alpha = an.alpha if alpha is None else float(alpha)
    certify = an.certify if certify is None else bool(certify)
    max_time = an.max_time if max_time is None else float(max_time)
    if not (math.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha must be a finite positive number, got {alpha!r}")
    if not (math.isfinite(max_time) and max_time > 0):
        raise ValueError(f"max_time must be a finite positive number, got {max_time!r}")
    if scenario.nominal.redundancy is None:
        raise ValueError("the workspace needs poses with an IK redundancy resolution: the "
                         "scenario has none (nominal.inverse_kinematics)")
    robot = scenario.robot
    poses = grid.poses(scenario.nominal.pose if scenario.nominal.pose is not None
                       else np.zeros(robot.dof), robot.dof_names)
    half: np.ndarray | None = None
    if cells:
        from ..certify.pose_cell import CELL_RESOLUTIONS

        if not certify:
            raise ValueError("cells of poses are certified: they need certify (drop "
                             "--no-certify)")
        if scenario.nominal.redundancy.kind not in CELL_RESOLUTIONS:
            raise ValueError("cells of poses need an IK resolution that fixes values "
                             f"({', '.join(CELL_RESOLUTIONS)}), not "
                             f"{scenario.nominal.redundancy.describe()}")
        if isinstance(max_depth, bool) or int(max_depth) != max_depth or max_depth < 0:
            raise ValueError(f"max_depth must be an integer >= 0, got {max_depth!r}")
        half = np.zeros(robot.dof)
        for a in grid.axes:
            if a.count > 1:
                half[list(robot.dof_names).index(a.name)] = 0.5 * (a.upper - a.lower) / (
                    a.count - 1)
    jobs: list[CellJob] = [(scenario, k, p, alpha, certify, max_time, half, int(max_depth))
                           for k, p in enumerate(poses)]
    total = len(jobs)
    results: list[CellResult | None] = [None] * total
    t0 = time.perf_counter()

    def done(cell: CellResult, count: int) -> None:
        results[cell.index] = cell
        if progress is not None:
            progress(count, total)
        if on_cell is not None:
            on_cell(cell, count, total)

    stop = cancel if cancel is not None else (lambda: False)
    if scheduler is not None:
        executor = executors.run_dask(scheduler, analyze_cell, jobs, done, stop, failed_cell)
    else:
        n = (os.cpu_count() or 1) if workers is None else int(workers)
        if n < 1:
            raise ValueError(f"workers must be at least 1, got {workers!r}")
        if n == 1 or total == 1:
            executor = executors.run_serial(analyze_cell, jobs, done, stop)
        else:
            executor = executors.run_pool(min(n, total), analyze_cell, jobs, done, stop,
                                          failed_cell)
    canceled = bool(stop()) and any(c is None for c in results)
    _fill_missing(results, jobs, canceled)
    return WorkspaceResult(robot.name, list(robot.dof_names), list(robot.cable_names),
                           list(grid.axes), alpha, certify, results, executor,
                           time.perf_counter() - t0, canceled, cells, int(max_depth))


def _fill_missing(cells: list[CellResult | None], jobs: Sequence[CellJob],
                  canceled: bool) -> None:
    """Never lose a cell: every cell without a result becomes a failed one, ``canceled``
    when the run was canceled.
    """
    for k, c in enumerate(cells):
        if c is None:
            cells[k] = failed_cell(jobs[k], "canceled before this cell ran" if canceled
                                   else "the executor returned no result for this cell",
                                   "canceled" if canceled else Status.FAILED)

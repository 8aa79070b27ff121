"""Workspace certification: the accuracy analysis over a grid of nominal poses.

Every cell of the grid is one nominal pose (the scenario's nominal pose with the
gridded components replaced; world frame, z up, m and rad): the rest lengths come
from the IK with the scenario's redundancy resolution, and the analysis bounds the
pose error and the tensions there under the scenario's uncertainty, certified or not
(:func:`~cdpr_accuracy.analysis.analyze`). A cell whose pose is not
reachable (no IK, slack cable) is a failed cell with the reason, never dropped.

Cells run in a local process pool (default), serially (``workers=1``), or on a Dask
distributed cluster (``scheduler``: a scheduler address or a ``distributed.Client``).
Each cell's computation is deterministic, so every executor gives the same numbers.

Per cell, ``position_error`` is the largest Euclidean norm of the position part of
the error box (its farthest corner, m), ``orientation_error`` the same for the
orientation part (rad; planar: ``|theta|``); they are bounds of the true errors when
the cell is ``certified``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from itertools import product
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .model.scenario import Scenario
from .report import AnalysisReport

__all__ = ["GridAxis", "WorkspaceGrid", "CellResult", "WorkspaceResult", "analyze_cell",
           "analyze_workspace", "GridError"]


class GridError(ValueError):
    """A workspace grid specification that cannot be used (the message says why)."""


@dataclass(frozen=True)
class GridAxis:
    """``count`` equally spaced values of pose component ``name`` in [lower, upper]
    (m or rad)."""

    name: str
    lower: float
    upper: float
    count: int

    def values(self) -> np.ndarray:
        if self.count == 1:
            return np.array([self.lower])
        return np.linspace(self.lower, self.upper, self.count)


@dataclass(frozen=True)
class WorkspaceGrid:
    """A grid over some pose components; the other components stay nominal."""

    axes: tuple[GridAxis, ...]

    @classmethod
    def parse(cls, text: str, dof_names: tuple[str, ...]) -> "WorkspaceGrid":
        """``"x=-0.2:0.2:5,z=-0.4:0:3"``: per component ``name=lower:upper:count``."""
        if not isinstance(text, str) or not text.strip():
            raise GridError("empty grid: give name=lower:upper:count per pose component, "
                            f"comma-separated (components: {', '.join(dof_names)})")
        axes = []
        for part in text.split(","):
            name, sep, rng = part.strip().partition("=")
            name = name.strip()
            if not sep:
                raise GridError(f"grid item {part.strip()!r}: expected name=lower:upper:count")
            bits = rng.split(":")
            if len(bits) != 3:
                raise GridError(f"grid item {part.strip()!r}: expected name=lower:upper:count")
            try:
                lo, hi = float(bits[0]), float(bits[1])
                count = int(bits[2])
            except ValueError:
                raise GridError(f"grid item {part.strip()!r}: lower and upper must be numbers "
                                "and count an integer") from None
            axes.append((name, lo, hi, count))
        return cls.from_items(axes, dof_names)

    @classmethod
    def from_items(cls, items, dof_names: tuple[str, ...]) -> "WorkspaceGrid":
        """From ``(name, lower, upper, count)`` items (validated)."""
        axes = []
        seen = set()
        for name, lo, hi, count in items:
            if name not in dof_names:
                raise GridError(f"grid component {name!r} is not a pose component of this "
                                f"robot ({', '.join(dof_names)})")
            if name in seen:
                raise GridError(f"grid component {name!r} given twice")
            seen.add(name)
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise GridError(f"grid component {name!r}: need finite lower <= upper, got "
                                f"{lo:g}:{hi:g}")
            if isinstance(count, bool) or int(count) != count or count < 1:
                raise GridError(f"grid component {name!r}: count must be a positive integer, "
                                f"got {count!r}")
            if count > 1 and lo == hi:
                raise GridError(f"grid component {name!r}: {count} values of an empty range")
            axes.append(GridAxis(name, float(lo), float(hi), int(count)))
        if not axes:
            raise GridError("the grid has no component")
        return cls(tuple(axes))

    @property
    def size(self) -> int:
        return int(np.prod([a.count for a in self.axes]))

    def poses(self, nominal_pose, dof_names: tuple[str, ...]) -> np.ndarray:
        """Cell poses (K, dof), the last axis varying fastest."""
        nominal = np.asarray(nominal_pose, dtype=float)
        cols = [dof_names.index(a.name) for a in self.axes]
        out = []
        for values in product(*[a.values() for a in self.axes]):
            p = nominal.copy()
            p[cols] = values
            out.append(p)
        return np.array(out)


@dataclass
class CellResult:
    """One cell: its ``pose`` (m, rad), the analysis outcome (``status`` as in
    :class:`~cdpr_accuracy.report.AnalysisReport`), the error bounds ``lower``/``upper``
    per dof, the norms of the error box (see module doc) and the tension ranges at
    both cable ends (N, per cable; NaN when failed)."""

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


def _box_norm(lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest Euclidean norm over the box ``[lower, upper]`` (its farthest corner)."""
    far = np.maximum(np.abs(lower), np.abs(upper))
    return float(np.sqrt(np.sum(far * far)))


def _position_rows(dof_names: tuple[str, ...]) -> tuple[list[int], list[int]]:
    pos = [i for i, n in enumerate(dof_names) if n in ("x", "y", "z")]
    rot = [i for i, n in enumerate(dof_names) if n not in ("x", "y", "z")]
    return pos, rot


def cell_from_report(index: int, pose: np.ndarray, rep: AnalysisReport,
                     elapsed: float) -> CellResult:
    """The :class:`CellResult` of a cell's analysis report."""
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
                 certify: bool, max_time: float) -> CellResult:
    """Analyse one cell (top level, so that process pools and Dask can ship it).
    Never raises for a bad cell: an exception becomes a failed cell with its text."""
    from .uncertainty.verify import Budget
    from .analysis import analyze

    t0 = time.perf_counter()
    try:
        rep = analyze(scenario.robot, scenario.uncertainty, pose=pose,
                      redundancy=scenario.nominal.redundancy, alpha=alpha, certify=certify,
                      budget=Budget(max_time=max_time, max_boxes=scenario.analysis.max_boxes),
                      walk=scenario.analysis.walk)
    except Exception as exc:  # noqa: BLE001 - a cell never takes the run down
        rep = AnalysisReport(False, "failed", f"internal error: {type(exc).__name__}: {exc}",
                             robot=scenario.robot.name,
                             dof_names=list(scenario.robot.dof_names),
                             cable_names=list(scenario.robot.cable_names))
    return cell_from_report(index, pose, rep, time.perf_counter() - t0)


def _failed_cell(job, message: str, status: str = "failed") -> CellResult:
    """The cell of ``job`` (the arguments of :func:`analyze_cell`) when it has no
    analysis (NaN tensions, one per cable, as a failed analysis has)."""
    nan = [math.nan] * job[0].robot.n_cables
    return CellResult(job[1], [float(v) for v in job[2]], False, status, False, message,
                      winch_min=list(nan), winch_max=list(nan), platform_min=list(nan),
                      platform_max=list(nan))


def _analyze_cell_args(args) -> CellResult:
    return analyze_cell(*args)


@dataclass
class WorkspaceResult:
    """All cells (in grid order) of a workspace run, and what ran them."""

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

    @property
    def n_failed(self) -> int:
        return sum(not c.success for c in self.cells)

    @property
    def n_certified(self) -> int:
        return sum(c.certified for c in self.cells)

    @property
    def n_canceled(self) -> int:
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

    # -- output ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {"robot": self.robot, "dof_names": self.dof_names,
                "cable_names": self.cable_names, "alpha": self.alpha,
                "certify": self.certify, "executor": self.executor,
                "elapsed": self.elapsed, "canceled": self.canceled,
                "axes": [asdict(a) for a in self.axes],
                "cells": [asdict(c) for c in self.cells]}

    def write_json(self, path: str | Path) -> None:
        from .report import finite_json

        Path(path).write_text(json.dumps(finite_json(self.to_dict()), indent=1) + "\n")

    def csv_header(self) -> list[str]:
        cols = ["index"] + [f"pose_{n}" for n in self.dof_names]
        cols += ["success", "status", "certified", "position_error", "orientation_error"]
        cols += [f"{s}_{n}" for n in self.dof_names for s in ("lower", "upper")]
        cols += [f"{end}_{s}_{c}" for c in self.cable_names for end in ("winch", "platform")
                 for s in ("min", "max")]
        return cols + ["time", "message"]

    def write_csv(self, path: str | Path) -> None:
        nd, nc = len(self.dof_names), len(self.cable_names)
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.csv_header())
            for c in self.cells:
                lo = c.lower or [math.nan] * nd
                hi = c.upper or [math.nan] * nd
                row = [c.index] + [repr(v) for v in c.pose]
                row += [int(c.success), c.status, int(c.certified), repr(c.position_error),
                        repr(c.orientation_error)]
                row += [repr(v) for k in range(nd) for v in (lo[k], hi[k])]
                for k in range(nc):
                    row += [repr(c.winch_min[k]), repr(c.winch_max[k]),
                            repr(c.platform_min[k]), repr(c.platform_max[k])]
                w.writerow(row + [f"{c.time:.4f}", c.message])

    def plot(self, path: str | Path) -> None:
        """PNG: the certified position and orientation error bound of every cell over
        the two grid components with the most values (the maximum over the others);
        cells without a certified bound are grey with a square, failed ones marked x."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        axes = sorted(self.axes, key=lambda a: -a.count)[:2]
        names = [a.name for a in axes]
        cols = [self.dof_names.index(n) for n in names]
        vals = [a.values() for a in axes]
        shape = tuple(len(v) for v in vals) if len(axes) == 2 else (len(vals[0]), 1)
        fig, panels = plt.subplots(1, 2, figsize=(11, 4.5), squeeze=False)
        pos_unit = ("mm", 1e3)
        rot_unit = ("mrad", 1e3)
        for panel, key, (unit, scale), title in (
                (panels[0, 0], "position_error", pos_unit, "position error bound"),
                (panels[0, 1], "orientation_error", rot_unit, "orientation error bound")):
            grid = np.full(shape, np.nan)
            uncert = np.zeros(shape, dtype=bool)
            failed = np.zeros(shape, dtype=bool)
            for c in self.cells:
                idx = tuple(int(np.argmin(np.abs(v - c.pose[col])))
                            for v, col in zip(vals, cols))
                if len(idx) == 1:
                    idx = (idx[0], 0)
                if not c.success:
                    failed[idx] = True
                    continue
                if not c.certified:                     # no bound: not drawn
                    uncert[idx] = True
                    continue
                v = getattr(c, key) * scale
                grid[idx] = v if np.isnan(grid[idx]) else max(grid[idx], v)
            xs = vals[0]
            ys = vals[1] if len(vals) == 2 else np.array([0.0])
            cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.88")
            mesh = panel.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(grid.T),
                                    shading="flat", cmap=cmap)
            fig.colorbar(mesh, ax=panel, label=f"{title} [{unit}]")
            for i, x in enumerate(xs):
                for j, y in enumerate(ys):
                    if failed[i, j]:
                        panel.plot([x], [y], "rx", markersize=8)
                    elif uncert[i, j]:
                        panel.plot([x], [y], "s", markerfacecolor="none",
                                   markeredgecolor="0.6", markersize=10)
            panel.set_xlabel(f"{names[0]} [m]" if names[0] in "xyz" else f"{names[0]} [rad]")
            if len(names) == 2:
                panel.set_ylabel(f"{names[1]} [m]" if names[1] in "xyz"
                                 else f"{names[1]} [rad]")
            panel.set_title(title)
        pmax, rmax = self.max_errors()
        fig.suptitle(f"{self.robot}: {self.n_certified}/{len(self.cells)} cells certified "
                     f"(alpha {self.alpha:g}); max certified position error "
                     f"{pmax * 1e3:.3f} mm, orientation {rmax * 1e3:.3f} mrad\n"
                     "grey squares: not certified (no bound drawn), red x: failed",
                     fontsize=9)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)

    def summary(self) -> str:
        pmax, rmax = self.max_errors()
        pall, rall = self.max_errors(certified_only=False)
        lines = [f"robot {self.robot}: {len(self.cells)} cells over "
                 + " x ".join(f"{a.name} [{a.lower:g}, {a.upper:g}] ({a.count})"
                              for a in self.axes),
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
        return "\n".join(lines)


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around the centres ``v`` (for pcolormesh)."""
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def analyze_workspace(scenario: Scenario, grid: WorkspaceGrid, alpha: float | None = None,
                      certify: bool | None = None, max_time: float | None = None,
                      workers: int | None = None, scheduler: Any = None,
                      progress: Callable[[int, int], None] | None = None,
                      on_cell: Callable[[CellResult, int, int], None] | None = None,
                      cancel: Callable[[], bool] | None = None) -> WorkspaceResult:
    """Analyse every cell of ``grid`` (see the module doc). ``alpha``/``certify``/
    ``max_time`` (per cell, s) default to the scenario's; ``workers``: size of the local
    process pool (default: the CPU count; 1: in this process); ``scheduler``: a Dask
    scheduler address or ``distributed.Client`` (then ``workers`` is ignored);
    ``progress(done, total)`` and ``on_cell(cell, done, total)`` are called after each
    cell (in the calling thread). ``cancel()`` is polled between cells: once it returns
    true no new cell starts (running cells finish), and every cell not run is in the
    result with status ``canceled`` (:attr:`WorkspaceResult.canceled`)."""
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
    jobs = [(scenario, k, p, alpha, certify, max_time) for k, p in enumerate(poses)]
    total = len(jobs)
    cells: list[CellResult | None] = [None] * total
    t0 = time.perf_counter()

    def done(cell: CellResult, count: int) -> None:
        cells[cell.index] = cell
        if progress is not None:
            progress(count, total)
        if on_cell is not None:
            on_cell(cell, count, total)

    stop = cancel if cancel is not None else (lambda: False)
    if scheduler is not None:
        executor = _run_dask(scheduler, jobs, done, stop)
    else:
        n = (os.cpu_count() or 1) if workers is None else int(workers)
        if n < 1:
            raise ValueError(f"workers must be at least 1, got {workers!r}")
        if n == 1 or total == 1:
            for k, job in enumerate(jobs):
                if stop():
                    break
                done(analyze_cell(*job), k + 1)
            executor = "serial (this process)"
        else:
            executor = _run_pool(min(n, total), jobs, done, stop)
    canceled = bool(stop()) and any(c is None for c in cells)
    for k, c in enumerate(cells):                   # never lose a cell
        if c is None:
            cells[k] = _failed_cell(jobs[k], "canceled before this cell ran" if canceled
                                    else "the executor returned no result for this cell",
                                    "canceled" if canceled else "failed")
    return WorkspaceResult(robot.name, list(robot.dof_names), list(robot.cable_names),
                           list(grid.axes), alpha, certify, cells, executor,
                           time.perf_counter() - t0, canceled)


def _run_pool(n: int, jobs, done, stop: Callable[[], bool]) -> str:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # forkserver: workers start from a clean process (no threads of the caller, e.g.
    # a ROS executor, are forked)
    ctx = multiprocessing.get_context("forkserver" if sys.platform != "win32" else "spawn")
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_watch_parent,
                             initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(_analyze_cell_args, job): job for job in jobs}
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
                    cell = _failed_cell(job, f"worker error: {type(exc).__name__}: {exc}")
                count += 1
                done(cell, count)
            if pending and stop():
                for fut in pending:                 # the running ones finish
                    fut.cancel()
    return f"process pool ({n} workers)"


def _watch_parent(pid: int, period: float = 0.5) -> None:
    """Initializer of the pool's worker processes: end the worker once process ``pid``
    (the one that started the pool) is gone. A node stopped by SIGINT/SIGTERM leaves
    with ``os._exit`` and a killed command never shuts its pool down; the workers
    (children of the forkserver, not of ``pid``) would otherwise wait for work forever."""
    import threading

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


def _run_dask(scheduler: Any, jobs, done, stop: Callable[[], bool]) -> str:
    from distributed import Client, as_completed

    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        scenario = client.scatter(jobs[0][0], broadcast=True) if jobs else None
        futures = [client.submit(analyze_cell, scenario, *job[1:], pure=False) for job in jobs]
        index = {f.key: job for f, job in zip(futures, jobs)}
        for count, fut in enumerate(as_completed(futures), 1):
            job = index[fut.key]
            try:
                cell = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker, a pickling error
                cell = _failed_cell(job, f"dask error: {type(exc).__name__}: {exc}")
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

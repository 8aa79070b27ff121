"""The files of a workspace run: CSV (one row per cell), JSON (the run and every
cell), PNG (the certified error bounds over the grid).

Numbers are SI (m, rad, N, s; poses and errors in the world frame, z up); the CSV
writes floats with ``repr`` (exact), NaN where a cell has no value; the JSON writes
NaN and infinities as null (:func:`~cdpr_accuracy.report.finite_json`); the PNG shows
errors in mm and mrad. The columns are those of the README ("cdpr-accuracy
workspace").
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..report import finite_json

if TYPE_CHECKING:
    from .run import WorkspaceResult

__all__ = ["csv_header", "plot", "write_csv", "write_json"]


def write_json(result: WorkspaceResult, path: str | Path) -> None:
    """``result.to_dict()`` as indented JSON (NaN as null) to ``path``."""
    Path(path).write_text(json.dumps(finite_json(result.to_dict()), indent=1) + "\n")


def csv_header(result: WorkspaceResult) -> list[str]:
    """The CSV columns: ``index``, ``pose_<dof>``, ``success``, ``status``,
    ``certified``, the error norms, ``lower_<dof>``/``upper_<dof>``, per cable
    ``winch_min_<c>``, ``winch_max_<c>``, ``platform_min_<c>``, ``platform_max_<c>``,
    with ``--cells`` the cell's box ``cell_lower_<dof>``/``cell_upper_<dof>`` and
    ``subcells``, then ``time`` (s) and ``message``.
    """
    cols = ["index"] + [f"pose_{n}" for n in result.dof_names]
    cols += ["success", "status", "certified", "position_error", "orientation_error"]
    cols += [f"{s}_{n}" for n in result.dof_names for s in ("lower", "upper")]
    cols += [f"{end}_{s}_{c}" for c in result.cable_names for end in ("winch", "platform")
             for s in ("min", "max")]
    if result.cells_mode:
        cols += [f"cell_{s}_{n}" for n in result.dof_names for s in ("lower", "upper")]
        cols += ["subcells"]
    return cols + ["time", "message"]


def write_csv(result: WorkspaceResult, path: str | Path) -> None:
    """One row per cell, in grid order, under :func:`csv_header`."""
    nd, nc = len(result.dof_names), len(result.cable_names)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(csv_header(result))
        for c in result.cells:
            lo = c.lower or [math.nan] * nd
            hi = c.upper or [math.nan] * nd
            row = [c.index] + [repr(v) for v in c.pose]
            row += [int(c.success), c.status, int(c.certified), repr(c.position_error),
                    repr(c.orientation_error)]
            row += [repr(v) for k in range(nd) for v in (lo[k], hi[k])]
            for k in range(nc):
                row += [repr(c.winch_min[k]), repr(c.winch_max[k]),
                        repr(c.platform_min[k]), repr(c.platform_max[k])]
            if result.cells_mode:
                clo = c.cell_lower or [math.nan] * nd
                chi = c.cell_upper or [math.nan] * nd
                row += [repr(v) for k in range(nd) for v in (clo[k], chi[k])]
                row += [c.subcells]
            w.writerow(row + [f"{c.time:.4f}", c.message])


def plot(result: WorkspaceResult, path: str | Path) -> None:
    """PNG: the certified position and orientation error bound of every cell over
    the two grid components with the most values (the maximum over the others);
    cells without a certified bound are grey with a square, failed ones marked x.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes = sorted(result.axes, key=lambda a: -a.count)[:2]
    names = [a.name for a in axes]
    cols = [result.dof_names.index(n) for n in names]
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
        for c in result.cells:
            idx = tuple(int(np.argmin(np.abs(v - c.pose[col])))
                        for v, col in zip(vals, cols, strict=True))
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
    pmax, rmax = result.max_errors()
    fig.suptitle(f"{result.robot}: {result.n_certified}/{len(result.cells)} cells certified "
                 f"(alpha {result.alpha:g}); max certified position error "
                 f"{pmax * 1e3:.3f} mm, orientation {rmax * 1e3:.3f} mrad\n"
                 "grey squares: not certified (no bound drawn), red x: failed",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around the centres ``v`` (for pcolormesh)."""
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])

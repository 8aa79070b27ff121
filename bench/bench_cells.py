"""Certified maps with no gaps: ``analyze_workspace(..., cells=True)`` (every pose of
each cell certified) against the map of the grid points (each point certified) of the
same grid, measured in the same child process (docs/method.md §13).

Each case runs in its own child process (its peak resident memory is its own), one
worker (the ratio is per core): first the map of the grid points (the baseline), then
the map of the cells. Printed per case: the grid, both times, their ratio, the cells
certified, the sub-cells analysed, the largest certified position and orientation
errors of both maps, and the peak resident memory.

Cases: the planar workspace scenario (``config/merlet2019_planar_workspace.yaml``, E in
[4e6, 5e6] Pa) on a 3 x 3 grid of 5 mm and of 1 cm spacing; CoGiRo
(``config/cogiro_cells.yaml``) on a 2 x 2 x 2 grid of 0.2 mm.
Usage: python bench/bench_cells.py [--max-time S] [--case NAME ...]
"""

from __future__ import annotations

from pathlib import Path

from child_runs import case_parser, print_header, run_child

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"

# name: (scenario file, grid)
CASES = {
    "planar_5mm": ("merlet2019_planar_workspace.yaml", "x=0.045:0.055:3,z=-0.255:-0.245:3"),
    "planar_1cm": ("merlet2019_planar_workspace.yaml", "x=0.04:0.06:3,z=-0.26:-0.24:3"),
    "cogiro_0.2mm": ("cogiro_cells.yaml",
                     "x=-0.0232:-0.0230:2,y=-0.0232:-0.0230:2,z=1.5815:1.5817:2"),
}

CHILD = r"""
import json, sys, time
from cdpr_accuracy.model.resources import peak_mib
from cdpr_accuracy.workspace import analyze_workspace

path, grid, max_time = sys.argv[1], sys.argv[2], float(sys.argv[3])
t = time.perf_counter()
points = analyze_workspace(path, grid, max_time=max_time, workers=1, certify=True)
base = time.perf_counter() - t
t = time.perf_counter()
cells = analyze_workspace(path, grid, max_time=max_time, workers=1, cells=True)
el = time.perf_counter() - t
print(json.dumps({"base": base, "time": el, "n": len(cells.cells),
                  "points_certified": points.n_certified, "certified": cells.n_certified,
                  "subcells": sum(c.subcells for c in cells.cells),
                  "points_max": points.max_errors(), "cells_max": cells.max_errors(),
                  "peak_mib": peak_mib()}))
"""


def main() -> None:
    args = case_parser(__doc__, CASES, "budget per cell (s)").parse_args()
    print(f"one worker, max_time {args.max_time:g} s per cell; baseline: the map of the "
          "grid points (each certified) of the same grid")
    print_header(["Case", "cells", "grid points (baseline)", "cells of poses", "/ baseline",
                  "certified (points / cells)", "sub-cells",
                  "max position error mm (points / cells)", "max orientation error mrad",
                  "peak MiB"])
    for name in args.case or list(CASES):
        scenario, grid = CASES[name]
        r = run_child(CHILD, str(CONFIG / scenario), grid, str(args.max_time),
                      timeout=40 * args.max_time + 600)
        (pp, pr), (cp, cr) = r["points_max"], r["cells_max"]
        print(f"| {name} (`{grid}`) | {r['n']} | {r['base']:.1f} s | {r['time']:.1f} s | "
              f"{r['time'] / r['base']:.1f}x | {r['points_certified']} / {r['certified']} | "
              f"{r['subcells']} | {1e3 * pp:.3f} / {1e3 * cp:.3f} | {1e3 * pr:.3f} / "
              f"{1e3 * cr:.3f} | {r['peak_mib']:.0f} |", flush=True)


if __name__ == "__main__":
    main()

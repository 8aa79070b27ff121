"""The hard cases of real robots (stiff cables, millimetre to centimetre length errors,
the paper's 10 cm box) against dense sampling, with time and memory.

Each case runs in its own child process (so that its peak resident memory is its own):
- baseline: dense sampling of the parameter box (a regular grid of ``--grid`` points per
  parameter, float continuation from the nominal state, batched): inner estimates of
  the extrema that prove nothing;
- the certified analysis (``analyze_scenario``) with the budget ``--max-time`` (s) and
  the default memory budget (2 GiB).
Printed per case: both times, their ratio, the peak resident memory of the child, the
target of the case, the status, the sides proven, the roots of the cover and the
reason when not certified.

Cases: the paper's Table III (planar robot, 100 kg, E = 1e11 Pa, Fz = -2000 N on the
upper cables; rest lengths +- 0.01 m and +- 0.02 m) and the paper's workspace box
(every rest length in [L0n - 0.1, L0n] m, E in [4e6, 5e6] Pa, 1 kg; no dense baseline:
12 parameters), and the published robot with a 10 kg platform (its 4 moduli in
[4e6, 5e6] Pa).
Usage: python bench/bench_hard.py [--max-time S] [--grid N] [--case NAME ...]
"""

from __future__ import annotations

from pathlib import Path

from child_runs import (
    case_parser,
    print_header,
    print_reasons,
    result_columns,
    run_child,
    target_text,
)

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"

# name: (what, target in s)
CASES = {
    "table3_10mm": ("Table III, rest lengths +- 0.01 m", 10.0),
    "table3_20mm": ("Table III, rest lengths +- 0.02 m", 10.0),
    "box_10cm": ("the paper's 10 cm length box", 60.0),
    "planar_10kg": ("the published robot with 10 kg (config/merlet2019_planar_10kg.yaml)", 60.0),
}

CHILD = r"""
import json, sys, time
from pathlib import Path
import numpy as np
from cdpr_accuracy.analysis import analyze_scenario, nominal_state
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.resources import peak_mib
from cdpr_accuracy.model.scenario import parse_yaml, scenario_from_dict
from cdpr_accuracy.uncertainty.continuation import continue_batch

name, max_time, grid, config = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), Path(sys.argv[4])
if name.startswith("table3"):
    d = parse_yaml((config / "merlet2019_planar_table3.yaml").read_text())
    d["uncertainty"]["length_tolerance"] = 0.01 if name == "table3_10mm" else 0.02
elif name == "planar_10kg":
    d = parse_yaml((config / "merlet2019_planar_10kg.yaml").read_text())
else:
    d = parse_yaml((config / "merlet2019_planar_length_box.yaml").read_text())
    up = [1.393880437, 1.393880437, 1.152156067, 1.152156067]
    d["nominal"]["lengths_box"] = [[u - 0.1, u] for u in up]
    d["uncertainty"]["young_modulus"] = [4e6, 5e6]
sc = scenario_from_dict(d, name)
base = None
if name != "box_10cm":
    t = time.perf_counter()
    nom = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    axes = [np.linspace(a, b, grid) for a, b in zip(space.lower, space.upper, strict=True)]
    ps = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, space.m)
    res = Residual(sc.robot)
    cr = continue_batch(res, space, np.repeat(nom.y[None], len(ps), 0),
                        np.repeat(space.nominal_vector()[None], len(ps), 0), ps, None)
    base = {"time": time.perf_counter() - t, "points": len(ps), "solved": int(cr.success.sum())}
t = time.perf_counter()
rep = analyze_scenario(sc, max_time=max_time)
el = time.perf_counter() - t
vs = rep.verification_stats
print(json.dumps({"base": base, "time": el, "status": str(rep.status),
                  "proven": sum(c.certified for c in rep.certificate_list),
                  "sides": len(rep.certificate_list), "roots": vs.roots if vs else 0,
                  "message": rep.message, "peak_mib": peak_mib()}))
"""


def main() -> None:
    ap = case_parser(__doc__, CASES, "budget of each analysis (s)")
    ap.add_argument("--grid", type=int, default=9, help="grid points per parameter (baseline)")
    args = ap.parse_args()
    print(f"certified analyses with max_time {args.max_time:g} s, the default memory budget; "
          f"baseline: dense sampling, {args.grid} points per parameter")
    print_header(["Case", "Dense sampling (baseline)", "Certified analysis", "/ baseline",
                  "target", "peak MiB", "status", "sides proven", "roots"])
    reasons = []
    for name in args.case or list(CASES):
        what, target = CASES[name]
        r = run_child(CHILD, name, str(args.max_time), str(args.grid), str(CONFIG),
                      timeout=10 * args.max_time + 600)
        base = r["base"]
        btext = (f"{base['time']:.2f} s ({base['points']} points)" if base
                 else "- (12 parameters)")
        ratio = f"{r['time'] / base['time']:.1f}x" if base else "-"
        print(f"| {what} | {btext} | {r['time']:.1f} s | {ratio} | {target_text(r, target)} | "
              f"{result_columns(r)}", flush=True)
        if r["status"] != "ok":
            reasons.append(f"{what}: {r['message']}")
    print_reasons(reasons)


if __name__ == "__main__":
    main()

"""Step 2 (certified extrema) on the published example, against dense sampling.

For each case, measured in the same run:
- baseline: dense sampling of the parameter box (a regular grid of ``--grid`` points
  per parameter, float Newton continuation from the nominal state, batched); it gives
  inner estimates of the extrema and proves nothing;
- step 1: the certified walk over the 2^m codes;
- step 2: the verification of the 6 pose-error extrema (``pose``), and of all sides
  including the 16 tension extrema (``all``), to accuracy alpha.

Cases: the published example (E in [4e6, 5e6] Pa, alpha 1e-5), its stiff variant
(``config/merlet2019_planar_stiff.yaml``: E in [4e9, 5e9] Pa, alpha 1e-9) and, with
``--combined``, E and L0 (+- 0.01 m) together (8 parameters, 3 grid points per
parameter for the baseline). Prints the times and the ratios to the baseline, and
whether every side was certified.
Usage: python bench/bench_step2.py [--grid N] [--max-time S] [--combined]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cdpr_accuracy.certify.branch_certifier import BranchCertifier
from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.scenario import load_scenario, parse_yaml, scenario_from_dict
from cdpr_accuracy.uncertainty.continuation import continue_batch
from cdpr_accuracy.uncertainty.verify import Budget, objectives_for, verify_extrema
from cdpr_accuracy.uncertainty.walk import ExtremalWalk, pose_error

CONFIG = Path(__file__).resolve().parents[1] / "config"


def combined_scenario():
    """The published example with both E in [4e6, 5e6] Pa and L0 +- 0.01 m (8 parameters)."""
    d = parse_yaml((CONFIG / "merlet2019_planar.yaml").read_text())
    d["uncertainty"]["length_tolerance"] = 0.01
    d["robot"]["name"] = "merlet2019_planar_combined"
    return scenario_from_dict(d, "combined variant of config/merlet2019_planar.yaml")


def dense_sampling(space: ParameterSpace, nominal, grid: int):
    """Extrema of the pose error over a grid of grid^m parameter vectors (float)."""
    res = Residual(space.robot)
    axes = [np.linspace(lo, hi, grid) for lo, hi in zip(space.lower, space.upper, strict=True)]
    ps = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, space.m)
    cr = continue_batch(res, space, np.repeat(nominal.y[None], len(ps), 0),
                        np.repeat(space.nominal_vector()[None], len(ps), 0), ps, None)
    err = pose_error(res, res.split(cr.y)[0], nominal.pose)[cr.success]
    return len(ps), err.min(axis=0), err.max(axis=0)


def run_case(name, sc, grid, max_time):
    ik = solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.nominal_moduli)
    alpha = sc.analysis.alpha
    t0 = time.perf_counter()
    n_pts, s_lo, s_hi = dense_sampling(space, ik, grid)
    t_base = time.perf_counter() - t0
    t0 = time.perf_counter()
    walk = ExtremalWalk(space, ik, BranchCertifier(space)).run()
    t_step1 = time.perf_counter() - t0
    out = {}
    for label, objs in (("pose", objectives_for(sc.robot)[:sc.robot.dof]),
                        ("all", objectives_for(sc.robot))):
        t0 = time.perf_counter()
        vr = verify_extrema(space, ik.pose, walk.y, walk.certified_codes, alpha,
                            Budget(max_time=max_time), objectives=objs)
        out[label] = (time.perf_counter() - t0, vr)
    vr = out["pose"][1]
    print(f"\n{name}: alpha = {alpha:g}, {n_pts} sampled parameter vectors")
    print(f"  {'':<34} {'time':>10} {'/ baseline':>11}  certified")
    print(f"  {'baseline: dense sampling (float)':<34} {t_base:>9.3f}s {1.0:>10.2f}x  "
          "no (proves nothing)")
    print(f"  {'step 1: certified walk':<34} {t_step1:>9.3f}s {t_step1 / t_base:>10.2f}x  "
          f"{walk.certified_path}")
    for label, (t, v) in out.items():
        n_sides = 2 * len(v.sides)
        n_ok = sum(int(a.certified) + int(b.certified) for a, b in v.sides.values())
        what = "step 2: 6 pose extrema" if label == "pose" else "step 2: all 22 sides"
        print(f"  {what:<34} {t:>9.3f}s {t / t_base:>10.2f}x  {n_ok}/{n_sides} "
              f"({v.stats.boxes} boxes, {v.stats.roots} root enclosures)"
              + ("" if v.certified else f" - {v.message}"))
    print(f"  {'dof':<6} {'sampled min':>13} {'certified min':>14} {'sampled max':>13} "
          f"{'certified max':>14}")
    for k, dof in enumerate(sc.robot.dof_names):
        lo, hi = vr.sides[dof]
        print(f"  {dof:<6} {s_lo[k]:>13.10f} {lo.bound:>14.10f} {s_hi[k]:>13.10f} "
              f"{hi.bound:>14.10f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=11, help="grid points per parameter")
    ap.add_argument("--max-time", type=float, default=60.0,
                    help="time budget of each step-2 run (s)")
    ap.add_argument("--combined", action="store_true",
                    help="also the combined E and L0 case (8 parameters, ~1 min)")
    args = ap.parse_args()
    run_case("published example, E in [4e6, 5e6] Pa",
             load_scenario(CONFIG / "merlet2019_planar.yaml"), args.grid, args.max_time)
    run_case("stiff cable, E in [4e9, 5e9] Pa",
             load_scenario(CONFIG / "merlet2019_planar_stiff.yaml"), args.grid, args.max_time)
    if args.combined:
        run_case("combined, E in [4e6, 5e6] Pa and L0 +- 0.01 m", combined_scenario(), 3,
                 max(args.max_time, 120.0))


if __name__ == "__main__":
    main()

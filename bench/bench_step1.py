"""Step 1 (all 2^m extremal codes) on the published example, against a naive baseline.

Measured in the same run:
- baseline: one ``scipy.optimize.fsolve`` per code from the nominal state (finite-
  difference Jacobian, no certificate, no continuation);
- the batched walk without certificates (float Newton continuation only);
- the certified walk (batched continuation + parametric Krawczyk certificates of
  every step), i.e. what ``cdpr-accuracy analyze`` runs.

Prints the median of several repetitions and the ratios to the baseline.
Usage: python bench/bench_step1.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.optimize import fsolve

from cdpr_accuracy.certify.branch_certifier import BranchCertifier
from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.scenario import load_scenario
from cdpr_accuracy.uncertainty.walk import ExtremalWalk

CONFIG = Path(__file__).resolve().parents[1] / "config"


def baseline(space: ParameterSpace, nominal) -> np.ndarray:
    """fsolve per code from the nominal state; returns the poses (2^m, dof)."""
    res = Residual(space.robot)
    codes = np.arange(1 << space.m)
    l0, e = space.cable_parameters(space.values_at_codes(codes))
    poses = []
    for k in codes:
        sol = fsolve(lambda y, k=k: res.evaluate(y[None], l0[k][None], e[k][None], False).h[0],
                     nominal.y, xtol=1e-13)
        poses.append(sol[:res.dof])
    return np.array(poses)


def timed(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"{'case':<34} {'baseline fsolve':>16} {'walk (float)':>14} {'walk certified':>15}"
          f" {'float/base':>11} {'cert/base':>10}")
    for name in ("merlet2019_planar", "merlet2019_planar_lengths"):
        sc = load_scenario(CONFIG / f"{name}.yaml")
        nom = solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)
        space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.nominal_moduli)
        # warm up imports and caches once
        ExtremalWalk(space, nom, BranchCertifier(space)).run()
        t_base, poses = timed(lambda space=space, nom=nom: baseline(space, nom), args.repeat)
        t_float, wf = timed(lambda space=space, nom=nom: ExtremalWalk(space, nom).run(),
                            args.repeat)
        t_cert, wc = timed(
            lambda space=space, nom=nom: ExtremalWalk(space, nom, BranchCertifier(space)).run(),
            args.repeat)
        assert wc.certified_path, wc.message
        # the baseline solves the same problem: same poses (it has no branch guarantee)
        agree = float(np.max(np.abs(poses - wc.pose)))
        label = f"{name} (2^{space.m} codes)"
        print(f"{label:<34} {t_base * 1e3:>13.1f} ms {t_float * 1e3:>11.1f} ms"
              f" {t_cert * 1e3:>12.1f} ms {t_float / t_base:>11.3f} {t_cert / t_base:>10.3f}"
              f"   max |pose difference| {agree:.1e}")
        st = wc.stats
        print(f"{'':<34} certified walk: {st.steps} steps, "
              f"{st.certification.certificates} Krawczyk certificates in "
              f"{st.certification.certifier_calls} batched call(s)")


if __name__ == "__main__":
    main()

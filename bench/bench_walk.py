"""Step 1 on a real 6-DOF robot (CoGiRo, 8 cables): the predicted walk against the
plain walk over every code, in the same run.

Cases:
- CoGiRo, the 8 moduli uncertain (256 codes): plain walk (every code, float), the
  predicted walk (float), the plain walk with continuation certificates, and the
  whole certified analysis as ``cdpr-accuracy analyze`` runs it with certification
  (nominal state, float walk, step 2: cover, faces, links), with whether every side
  was certified;
- CoGiRo, the 8 moduli and the 8 rest lengths (+- ``--tolerance`` m) uncertain
  (65 536 codes): the predicted walk, the plain walk over all 65 536 codes as its
  baseline (minutes; ``--skip-plain-16`` leaves it out), and the certified analysis
  within ``--max-time`` seconds (it says what it proved); once with ``--tolerance``
  (+- 0.5 mm, the shipped rope's: certified) and once with ``--wide-tolerance``
  (+- 1 mm: beyond the cover's reach within the budget, the limit).

Both walks of a case must give the same extrema and extremal codes; the script says
whether they do. Ratios are to the plain float walk of the same case.
Usage: python bench/bench_walk.py [--tolerance M] [--wide-tolerance M]
                                [--skip-plain-16] [--repeat N] [--max-time S]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from bench_step1 import timed

import cdpr_accuracy.uncertainty.walk as walk_mod
from cdpr_accuracy.analysis import analyze_scenario, nominal_state
from cdpr_accuracy.certify.branch_certifier import BranchCertifier
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.scenario import parse_yaml, scenario_from_dict
from cdpr_accuracy.uncertainty.walk import ExtremalWalk

CONFIG = Path(__file__).resolve().parents[1] / "config"
EXTREMA = ("lower", "upper", "lower_code", "upper_code",
           "tau_a_min", "tau_a_max", "tau_b_min", "tau_b_max")


def same(a, b) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in EXTREMA)


def case(tolerance: float):
    d = parse_yaml((CONFIG / "cogiro.yaml").read_text())
    d["uncertainty"]["length_tolerance"] = tolerance
    sc = scenario_from_dict(d, "cogiro")
    nom = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    assert nom.success, nom.message
    return (ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli),
            nom, sc)


def certified_row(sc, base: float, max_time: float) -> None:
    """The whole certified analysis of ``sc`` (step 1 + step 2), as one row."""
    t, rep = timed(lambda: analyze_scenario(sc, certify=True, max_time=max_time), 1)
    n_cert = sum(int(c.certified) for s in rep.certificates.values() for c in s.values())
    n_sides = sum(len(s) for s in rep.certificates.values())
    st = rep.verification_stats
    tm = rep.timings
    row("certified analysis (step 1 + step 2)", t, base, rep.codes_total,
        f"certified: {rep.certified} ({n_cert}/{n_sides} sides; step 1 {tm.get('step1', 0):.1f} s,"
        f" step 2 {tm.get('step2', 0):.1f} s, {st.roots if st else 0} roots, "
        f"{st.enclosures if st else 0} enclosures){'' if rep.certified else ': ' + rep.message}")


def row(label: str, t: float, base: float, codes: int, note: str = "") -> None:
    print(f"  {label:<44} {t:>9.2f} s {t / base:>8.2f}x {codes:>8}  {note}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tolerance", type=float, default=5e-4,
                    help="rest-length tolerance of the 16-parameter case (m)")
    ap.add_argument("--skip-plain-16", action="store_true",
                    help="leave out the plain walk over the 65 536 codes (minutes)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--wide-tolerance", type=float, default=1e-3,
                    help="rest-length tolerance of the second 16-parameter case, one "
                         "beyond the certified cover's reach within the budget (m)")
    ap.add_argument("--max-time", type=float, default=60.0,
                    help="time budget of each certified analysis (s)")
    args = ap.parse_args()
    header = f"  {'':<44} {'time':>11} {'/ plain':>9} {'codes':>8}"

    space, nom, sc = case(0.0)
    print(f"\nCoGiRo, 8 moduli uncertain ({1 << space.m} codes)")
    print(header)
    t_plain, plain = timed(lambda: ExtremalWalk(space, nom).run(), args.repeat)
    t_pred, pred = timed(lambda: ExtremalWalk(space, nom, strategy="predicted").run(),
                         args.repeat)
    t_cert, cert = timed(lambda: ExtremalWalk(space, nom, BranchCertifier(space)).run(), 1)
    row("plain walk, float (baseline)", t_plain, t_plain, len(plain.codes))
    row("predicted walk, float", t_pred, t_plain, len(pred.codes),
        f"same extrema and codes: {same(plain, pred)}")
    row("plain walk, continuation certificates", t_cert, t_plain, len(cert.codes),
        f"certified: {cert.certified_path} "
        f"({int(cert.certified_codes.sum())}/{len(cert.codes)} codes)")
    certified_row(sc, t_plain, args.max_time)

    for tol in dict.fromkeys([args.tolerance, args.wide_tolerance]):
        sixteen(tol, args)


def sixteen(tolerance: float, args) -> None:
    """The 65 536-code case at rest-length tolerance ``tolerance`` (m)."""
    header = f"  {'':<44} {'time':>11} {'/ plain':>9} {'codes':>8}"
    space, nom, sc = case(tolerance)
    print(f"\nCoGiRo, 8 moduli and 8 rest lengths (+- {tolerance:g} m) uncertain "
          f"({1 << space.m} codes)")
    print(header)
    t_pred, pred = timed(lambda: ExtremalWalk(space, nom, strategy="predicted").run(), 1)
    if args.skip_plain_16:
        row("predicted walk, float", t_pred, t_pred, len(pred.codes),
            f"(plain walk skipped) solved: {pred.success}")
        certified_row(sc, t_pred, args.max_time)
        return
    limit = walk_mod.MAX_WALK_PARAMETERS
    walk_mod.MAX_WALK_PARAMETERS = space.m          # the plain walk as the baseline
    t_plain, plain = timed(lambda: ExtremalWalk(space, nom).run(), 1)
    walk_mod.MAX_WALK_PARAMETERS = limit
    row("plain walk, float (baseline)", t_plain, t_plain, len(plain.codes),
        f"solved: {plain.success}")
    row("predicted walk, float", t_pred, t_plain, len(pred.codes),
        f"same extrema and codes: {same(plain, pred)}")
    certified_row(sc, t_plain, args.max_time)

if __name__ == "__main__":
    main()

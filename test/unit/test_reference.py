"""Reproduce the published planar example (Merlet, IROS 2019, Sec. VII) by computing it.

Published values are printed truncated; each computed value must lie within one
unit of the last printed digit. Two misprints of the published text are noted
where they occur (dz min printed -0.028 for -0.0285; dz max of the length case
printed 0.0182862 for 0.01286).
"""

from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.analysis import analyze_scenario
from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.kinematics.solvers import solve_direct_kinematics
from cdpr_accuracy.model.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config"

# (printed value, digits after the decimal point as printed, code of cables 1..4)
MODULUS_TABLE = {
    "x": (("-0.03031", (1, -1, -1, 1)), ("0.03031", (-1, 1, 1, -1))),
    "z": (("-0.0285", (-1, -1, 1, 1)), ("0.0182", (1, 1, -1, -1))),
    "theta": (("-0.071039", (1, -1, 1, -1)), ("0.071039", (-1, 1, -1, 1))),
}
LENGTH_TABLE = {
    "x": (("-0.016398", (-1, 1, 1, -1)), ("0.016398", (1, -1, -1, 1))),
    "z": (("-0.01287", (1, 1, -1, -1)), ("0.01286", (-1, -1, 1, 1))),
    "theta": (("-0.03833", (-1, 1, -1, 1)), ("0.03833", (1, -1, 1, -1))),
}


def within_last_digit(value: float, printed: str) -> bool:
    decimals = len(printed.split(".")[1])
    return abs(value - float(printed)) <= 10.0 ** -decimals * (1 + 1e-9)


@pytest.fixture(scope="module")
def modulus_scenario():
    return load_scenario(CONFIG / "merlet2019_planar.yaml")


@pytest.fixture(scope="module")
def length_scenario():
    return load_scenario(CONFIG / "merlet2019_planar_lengths.yaml")


def test_config_holds_the_published_data(modulus_scenario):
    r = modulus_scenario.robot
    assert r.planar and r.mass == 1.0 and r.gravity == 9.81
    np.testing.assert_array_equal(r.anchors[:, [0, 2]], [[-1, 1], [1, 1], [1, -1], [-1, -1]])
    np.testing.assert_array_equal(r.attachments[:, [0, 2]],
                                  [[-0.25, -0.25], [0.25, -0.25], [0.25, 0.25], [-0.25, 0.25]])
    np.testing.assert_allclose(r.areas, 2.8274333882e-5, rtol=1e-10)


def test_ideal_cable_lengths_at_the_nominal_pose(modulus_scenario):
    r = modulus_scenario.robot
    from cdpr_accuracy.kinematics.residual import Residual

    b, _ = Residual(r).platform_points(np.array([[0.0, -0.2, 0.0]]))
    dist = np.linalg.norm(b[0] - r.anchors, axis=1)
    np.testing.assert_allclose(dist, [1.63248277, 1.63248277, 1.29034879005, 1.29034879005],
                               atol=1e-8)


def test_inverse_kinematics_reproduces_published_lengths(modulus_scenario):
    s = modulus_scenario
    ik = solve_inverse_kinematics(s.robot, s.nominal.pose, s.nominal.redundancy)
    assert ik.success, ik.message
    np.testing.assert_allclose(ik.lengths, [1.393880437, 1.393880437, 1.152156067, 1.152156067],
                               atol=1e-8)
    np.testing.assert_allclose(ik.fz[:2], -20.0, atol=1e-12)
    assert ik.redundancy == "fixed_vertical_force(cable_1=-20, cable_2=-20)"


def test_direct_kinematics_at_ik_lengths_returns_the_pose(modulus_scenario):
    s = modulus_scenario
    ik = solve_inverse_kinematics(s.robot, s.nominal.pose, s.nominal.redundancy)
    # from a guess that is not the answer: 5 cm and 0.1 rad away
    dk = solve_direct_kinematics(s.robot, ik.lengths, initial_pose=[0.05, -0.25, 0.1])
    assert dk.success, dk.message
    np.testing.assert_allclose(dk.pose, [0.0, -0.2, 0.0], atol=1e-9)
    # and without any guess
    dk = solve_direct_kinematics(s.robot, ik.lengths)
    assert dk.success, dk.message
    np.testing.assert_allclose(dk.pose, [0.0, -0.2, 0.0], atol=1e-9)


def _check_table(report, table, prefix):
    assert report.success, report.message
    assert report.parameter_names == [f"{prefix}_cable_{i}" for i in range(1, 5)]
    assert report.codes_total == 16 and report.codes_solved == 16
    for k, dof in enumerate(report.dof_names):
        (lo_txt, lo_code), (hi_txt, hi_code) = table[dof]
        assert within_last_digit(report.lower[k], lo_txt), (dof, report.lower[k], lo_txt)
        assert within_last_digit(report.upper[k], hi_txt), (dof, report.upper[k], hi_txt)
        assert tuple(report.lower_codes[k]) == lo_code, dof
        assert tuple(report.upper_codes[k]) == hi_code, dof


def test_modulus_uncertainty_table(modulus_scenario):
    rep = analyze_scenario(modulus_scenario, certify=False, certified_continuation=True)
    _check_table(rep, MODULUS_TABLE, "E")
    assert rep.continuation_certified
    # step 1 only: nothing may claim certification
    assert rep.certified is False and rep.status == "estimate" and rep.certificates == {}


@pytest.mark.parametrize("which", ["modulus", "length"])
def test_estimate_mode_is_the_float_walk_only(which, modulus_scenario, length_scenario):
    """``certify=False`` without asking for the continuation certificates: the same
    table from the float walk, no certificate computed, nothing claimed certified."""
    sc = modulus_scenario if which == "modulus" else length_scenario
    est = analyze_scenario(sc, certify=False)
    _check_table(est, MODULUS_TABLE if which == "modulus" else LENGTH_TABLE,
                 "E" if which == "modulus" else "L0")
    assert not est.continuation_certified and not est.certified
    assert est.continuation_stats.certification is None
    assert "certifier_calls" not in est.continuation_stats.to_dict()
    full = analyze_scenario(sc, certify=False, certified_continuation=True)
    assert full.continuation_stats.certification.certificates > 0
    np.testing.assert_array_equal(est.lower, full.lower)
    np.testing.assert_array_equal(est.upper, full.upper)


def test_length_uncertainty_table(length_scenario):
    rep = analyze_scenario(length_scenario, certify=False, certified_continuation=True)
    _check_table(rep, LENGTH_TABLE, "L0")
    assert rep.continuation_certified
    assert rep.certified is False


def test_tensions_reported_at_both_ends(modulus_scenario):
    rep = analyze_scenario(modulus_scenario, certify=False)
    t = rep.tensions
    for key in ("winch", "platform"):
        lo = np.array(getattr(t, f"{key}_min"))
        hi = np.array(getattr(t, f"{key}_max"))
        nom = np.array(getattr(t, f"{key}_nominal"))
        assert np.all(lo <= nom + 1e-12) and np.all(nom <= hi + 1e-12)
        assert np.all(hi - lo > 1.0)            # E varies by 20 %: tensions change by newtons
    # upper cables: Fz = -20 N, so the platform-end tension is hypot(Fx, 20)
    assert t.platform_nominal[0] > 20.0
    # the winch end of an upper cable carries the cable weight too
    w = 0.2219 * 9.81 * rep.lengths[0]
    fx = np.sqrt(t.platform_nominal[0] ** 2 - 400)
    assert t.winch_nominal[0] == pytest.approx(np.hypot(fx, 20 + w), rel=1e-12)


def test_step1_matches_independent_dk_at_every_code(modulus_scenario):
    """Every code's pose from the walk equals a fresh DK started at the nominal pose."""
    from cdpr_accuracy.model.parameters import ParameterSpace
    from cdpr_accuracy.uncertainty.walk import ExtremalWalk

    s = modulus_scenario
    ik = solve_inverse_kinematics(s.robot, s.nominal.pose, s.nominal.redundancy)
    space = ParameterSpace(s.robot, s.uncertainty, ik.lengths, s.nominal_moduli)
    walk = ExtremalWalk(space, ik).run()
    for code in range(16):
        _, e = space.cable_parameters(space.values_at_codes([code]))
        dk = solve_direct_kinematics(s.robot, ik.lengths, e[0], initial_pose=s.nominal.pose,
                                     initial_forces=(ik.fx, ik.fz))
        assert dk.success
        np.testing.assert_allclose(walk.pose[code], dk.pose, atol=1e-11)


def test_modulus_and_length_uncertainty_together(modulus_scenario):
    """E and L0 both uncertain: 2^8 codes; the extrema combine the two published ones."""
    from cdpr_accuracy.analysis import analyze
    from cdpr_accuracy.model.robot import UncertaintyModel

    s = modulus_scenario
    unc = UncertaintyModel(s.uncertainty.young_modulus_bounds, np.full(4, 0.01))
    rep = analyze(s.robot, unc, pose=s.nominal.pose, redundancy=s.nominal.redundancy,
                  certify=False, certified_continuation=True)
    assert rep.success and rep.codes_total == 256 and rep.continuation_certified
    assert rep.parameter_names[:4] == [f"E_cable_{i}" for i in range(1, 5)]
    assert rep.parameter_names[4:] == [f"L0_cable_{i}" for i in range(1, 5)]
    only_e = analyze_scenario(s, certify=False)
    # more uncertainty can only widen the range
    assert all(lo <= le + 1e-15 for lo, le in zip(rep.lower, only_e.lower, strict=True))
    assert all(hi >= he - 1e-15 for hi, he in zip(rep.upper, only_e.upper, strict=True))
    # the x-minimiser combines the E code of the modulus case and the L0 code of the length case
    assert tuple(rep.lower_codes[0]) == (1, -1, -1, 1, -1, 1, 1, -1)
    # every code is listed with its pose error and both tensions
    assert len(rep.per_code) == 256
    errs = np.array([c.error for c in rep.per_code])
    np.testing.assert_allclose(errs.min(axis=0), rep.lower)
    np.testing.assert_allclose(errs.max(axis=0), rep.upper)
    winch = np.array([c.winch for c in rep.per_code])
    np.testing.assert_allclose(winch.min(axis=0), rep.tensions.winch_min)

"""Certified bounds on the real 6-DOF robots (second-order spatial enclosures): the
certified intervals contain the pose errors and tensions of parameter vectors of the
box solved by an independent formulation and solver (:mod:`independent_statics`,
sharing no code with the library's statics or solvers)."""

from __future__ import annotations

import numpy as np
import pytest
from independent_statics import branch_samples

from cdpr_accuracy.analysis import analyze_scenario, nominal_state
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.scenario import parse_yaml, scenario_from_dict


def _cogiro(config_dir, moduli: dict | None = None):
    d = parse_yaml((config_dir / "cogiro.yaml").read_text())
    if moduli is not None:           # per cable: [lo, hi], the others certain
        e = 6.6e10
        d["uncertainty"]["young_modulus"] = [moduli.get(i, [e, e]) for i in range(8)]
    return scenario_from_dict(d, "cogiro")


def _check_samples(sc, rep, count: int, seed: int) -> int:
    """Solve ``count`` parameter vectors of the box (uniform, near faces, near and at
    vertices; every vertex for up to 4 parameters) with the independent formulation
    of :mod:`independent_statics` and check them against the certified bounds;
    returns how many were checked."""
    err, tau_a, tau_b = branch_samples(sc.robot, sc.uncertainty, rep, count,
                                       np.random.default_rng(seed))
    lower, upper = np.array(rep.lower), np.array(rep.upper)
    slack = 1e-12 + 1e-9 * np.abs(err)          # the float solutions' own accuracy
    assert np.all(err >= lower - slack) and np.all(err <= upper + slack)
    t = rep.tensions
    for got, a, b in ((tau_a, t.winch_min, t.winch_max),
                      (tau_b, t.platform_min, t.platform_max)):
        tol = 1e-9 * np.abs(got)
        assert np.all(got >= np.array(a) - tol) and np.all(got <= np.array(b) + tol)
    return len(err)


def test_cogiro_with_three_uncertain_moduli_is_certified_and_sound(config_dir):
    """A fast case for the default suite: the moduli of cables 1, 2 and 5 uncertain."""
    rng = [5.0e10, 6.6e10]
    sc = _cogiro(config_dir, {0: rng, 1: rng, 4: rng})
    rep = analyze_scenario(sc, certify=True, max_time=120)
    assert rep.success and rep.continuation_certified, rep.message
    assert rep.certified, rep.message
    assert _check_samples(sc, rep, 60, seed=1) == 60 + 2 ** 3


def test_cogiro_modulus_case_is_certified_and_contains_300_interior_samples(config_dir):
    """The shipped CoGiRo scenario: 8 uncertain moduli, 256 codes, 44 sides. With 8
    parameters step 1 runs without continuation certificates (step 2 proves the branch
    through the nominal solution over the whole box: a cover of root enclosures, then
    the faces of global monotonicity). One root enclosure holds the whole box: the
    proof runs on the rotated residual, in which the sag's curvature cancels; before,
    the cover needed 256 roots)."""
    sc = _cogiro(config_dir)
    rep = analyze_scenario(sc, certify=True, max_time=300)
    assert rep.success and rep.certified, rep.message
    assert not rep.continuation_certified
    assert rep.continuation_stats.certificates_skipped
    assert "not certified separately" in rep.format_table()
    n_sides = sum(len(s) for s in rep.certificates.values())
    assert n_sides == 44
    assert rep.verification_stats.roots == 1         # one enclosure, the whole box
    # every proven value of a side is attained on the branch at a parameter point, and
    # the certified bound is within alpha of it
    for sides in rep.certificates.values():
        for c in sides.values():
            assert c.certified and c.best_point is not None
            assert abs(c.bound - c.best) <= rep.alpha
    assert _check_samples(sc, rep, 300, seed=2) == 300


def test_ipanema3_modulus_case_is_certified_and_contains_300_samples(config_dir):
    """The shipped IPAnema 3 scenario (8 uncertain moduli of its steel ropes, 44 sides)
    certified, and 300 parameter vectors of the box (uniform, near faces, near and at
    vertices), solved by the independent formulation, inside every interval."""
    d = parse_yaml((config_dir / "ipanema3.yaml").read_text())
    sc = scenario_from_dict(d, "ipanema3")
    assert len(sc.uncertainty.young_modulus_bounds) == 8
    rep = analyze_scenario(sc, certify=True, max_time=300)
    assert rep.success and rep.certified, rep.message
    assert len(rep.parameter_names) == 8
    assert sum(len(s) for s in rep.certificates.values()) == 44
    for sides in rep.certificates.values():
        for c in sides.values():
            assert c.certified and abs(c.bound - c.best) <= rep.alpha
    assert _check_samples(sc, rep, 300, seed=9) == 300


def test_cogiro_with_16_parameters_is_certified_and_sound(config_dir):
    """8 moduli and 8 rest lengths (+- 0.5 mm) uncertain: 65 536 codes. Step 1 takes
    the predicted walk (auto beyond 2^12 codes), step 2 certifies every side over the
    16-dimensional box with a cover of several root enclosures (one does not hold the
    whole box), and 200 interior samples lie inside."""
    d = parse_yaml((config_dir / "cogiro.yaml").read_text())
    d["uncertainty"]["length_tolerance"] = 5e-4
    sc = scenario_from_dict(d, "cogiro 16 parameters")
    rep = analyze_scenario(sc, certify=True, max_time=300)
    assert rep.success and rep.certified, rep.message
    assert len(rep.parameter_names) == 16 and rep.codes_solved == rep.codes_total
    assert f"of {2 ** 16} codes visited" in rep.format_table()     # the predicted walk
    assert rep.continuation_stats.certificates_skipped
    assert sum(len(s) for s in rep.certificates.values()) == 44
    assert rep.verification_stats.roots > 1          # the cover path was taken
    # the cover partitions the box: only the roots that share a facet are linked (all
    # 256 roots of the first bisection meet at the centre: 32 640 intersecting pairs)
    vs = rep.verification_stats
    assert vs.roots - 1 <= vs.link_pairs <= 16 * vs.roots < vs.roots * (vs.roots - 1) // 2
    for sides in rep.certificates.values():
        for c in sides.values():
            assert c.certified and abs(c.bound - c.best) <= rep.alpha
    # the length tolerance widens the bounds beyond the modulus-only case
    assert np.all(np.array(rep.upper) - np.array(rep.lower) > 0)
    assert _check_samples(sc, rep, 200, seed=6) == 200


@pytest.mark.slow
def test_cogiro_step1_certificates_give_the_same_certified_bounds(config_dir):
    """The two ways of fixing the branch (certified step-1 continuation and its vertex
    end boxes, or step 2's own link to the nominal solution) certify the same bounds."""
    sc = _cogiro(config_dir)
    auto = analyze_scenario(sc, certify=True, max_time=300)
    both = analyze_scenario(sc, certify=True, certified_continuation=True, max_time=300)
    assert both.continuation_certified and both.certified and auto.certified
    alpha = auto.alpha
    assert np.allclose(auto.lower, both.lower, atol=alpha, rtol=0)
    assert np.allclose(auto.upper, both.upper, atol=alpha, rtol=0)
    for a, b in ((auto.tensions.winch_min, both.tensions.winch_min),
                 (auto.tensions.platform_max, both.tensions.platform_max)):
        assert np.allclose(a, b, atol=alpha, rtol=0)


def test_dk_sample_certifies_the_orientation_too(config_dir):
    """The node's path: the nominal state from the DK of the IK lengths, whose
    orientation is ~1e-15 rad, not exactly the identity. The platform frame is turned by
    it (attachments as interval boxes around R_n b): every side is certified, and the
    bounds equal those of the IK's nominal state."""
    from cdpr_accuracy.analysis import analyze
    from cdpr_accuracy.uncertainty.verify import Budget

    rng = [5.0e10, 6.6e10]
    sc = _cogiro(config_dir, {0: rng, 1: rng, 4: rng})
    ik = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    rep = analyze(sc.robot, sc.uncertainty, lengths=ik.lengths, budget=Budget(max_time=120))
    assert rep.certified, rep.message
    assert np.any(np.array(rep.nominal_pose[3:6]) != 0.0)        # the DK's own rotation
    ref = analyze(sc.robot, sc.uncertainty, pose=sc.nominal.pose,
                  redundancy=sc.nominal.redundancy, budget=Budget(max_time=120))
    np.testing.assert_allclose(rep.lower, ref.lower, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rep.upper, ref.upper, rtol=0, atol=1e-12)


def test_rotated_nominal_pose_is_certified_and_sound(config_dir):
    """A nominal orientation of (0.03, -0.02, 0.05) rad: the orientation error
    log(R R_n^T) of interior samples, solved on the original robot, lies in the
    certified bounds."""
    from cdpr_accuracy.analysis import analyze
    from cdpr_accuracy.uncertainty.verify import Budget

    rng = [5.0e10, 6.6e10]
    sc = _cogiro(config_dir, {0: rng, 3: rng, 6: rng})
    pose = np.array(sc.nominal.pose) + np.array([0.05, -0.03, 0.0, 0.03, -0.02, 0.05])
    rep = analyze(sc.robot, sc.uncertainty, pose=pose, redundancy=sc.nominal.redundancy,
                  budget=Budget(max_time=120))
    assert rep.certified, rep.message
    np.testing.assert_allclose(rep.nominal_pose, pose, rtol=0, atol=1e-12)
    from dataclasses import replace as dc_replace

    sc_pose = dc_replace(sc, nominal=dc_replace(sc.nominal, pose=tuple(pose)))
    assert _check_samples(sc_pose, rep, 60, seed=4) == 60 + 2 ** 3


def test_interval_residual_encloses_attachment_boxes(config_dir):
    """With ``attachment_radius`` the interval residual holds the residual of every
    robot whose attachments lie in the boxes."""
    from cdpr_accuracy.certify.interval import IntervalArray as IA
    from cdpr_accuracy.certify.interval_residual import IntervalResidual

    sc = _cogiro(config_dir)
    ik = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    rad = np.full((8, 3), 1e-6)
    boxed = sc.robot.rotated_attachments(sc.robot.attachments, rad)
    ev = IntervalResidual(boxed).evaluate(IA(ik.y[None]), IA(ik.lengths[None]),
                                          IA(sc.robot.young_moduli[None]), jacobian=True)
    rng = np.random.default_rng(5)
    for _ in range(5):
        b = sc.robot.attachments + rad * rng.uniform(-1, 1, rad.shape)
        other = sc.robot.rotated_attachments(b, np.zeros_like(rad))
        fe = Residual(other).evaluate(ik.y[None], ik.lengths[None],
                                      sc.robot.young_moduli[None])
        assert np.all(ev.h.lo <= fe.h) and np.all(fe.h <= ev.h.hi)
        assert np.all(ev.jac.lo <= fe.jac) and np.all(fe.jac <= ev.jac.hi)
    assert np.any(ev.h.hi - ev.h.lo > 1e-7)                 # the boxes are really used

"""Certified continuation: Krawczyk certificates, halving, branch following."""

import numpy as np

from cdpr_accuracy.certify.branch_certifier import BranchCertifier
from cdpr_accuracy.certify.interval import IntervalArray as IA
from cdpr_accuracy.certify.krawczyk import krawczyk_test
from cdpr_accuracy.kinematics.newton import newton_batch
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.kinematics.solvers import solve_direct_kinematics
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.robot import UncertaintyModel
from cdpr_accuracy.uncertainty.continuation import certify_segments, continue_batch


def wide_space(sc, ik, lo):
    unc = UncertaintyModel(np.array([[lo, 5e6]] * 4), np.zeros(4))
    return ParameterSpace(sc.robot, unc, ik.lengths, sc.nominal_moduli)


def test_krawczyk_proves_the_nominal_solution_and_rejects_a_wrong_box(published):
    sc, ik = published
    space = wide_space(sc, ik, 4e6)
    cert = BranchCertifier(space)
    assert cert.certify_point(ik.y[None], space.upper[None])[0]
    # a box that does not contain the solution cannot pass
    shifted = ik.y + 1e-3
    res = Residual(sc.robot)
    ev = res.evaluate(shifted[None], ik.lengths[None], ik.young_moduli[None])
    box = IA(shifted - 1e-6, shifted + 1e-6)[None]
    kr = krawczyk_test(cert.ires, box, shifted[None], IA(ik.lengths[None]),
                       IA(ik.young_moduli[None]), np.linalg.inv(ev.jac))
    assert not kr.ok[0]


def test_krawczyk_image_encloses_the_solution(published):
    sc, ik = published
    space = wide_space(sc, ik, 4e6)
    cert = BranchCertifier(space)
    res = Residual(sc.robot)
    ev = res.evaluate(ik.y[None], ik.lengths[None], ik.young_moduli[None])
    r = 1e-7 * (1 + np.abs(ik.y))
    kr = krawczyk_test(cert.ires, IA(ik.y - r, ik.y + r)[None], ik.y[None], IA(ik.lengths[None]),
                       IA(ik.young_moduli[None]), np.linalg.inv(ev.jac))
    assert kr.ok[0]
    # the image encloses the exact solution; the float IK solution (residual ~4e-13) is
    # within its accuracy of it (the image itself can be narrower than that error)
    near = 1e-11 * (1 + np.abs(ik.y))
    assert np.all(kr.image.lo[0] - near <= ik.y) and np.all(ik.y <= kr.image.hi[0] + near)
    assert np.all(kr.image.hi[0] - kr.image.lo[0] < 1e-9 * (1 + np.abs(ik.y)))
    assert np.all(kr.image.hi - kr.image.lo < 1e-9 * (1 + np.abs(ik.y)))


def test_direct_newton_fails_where_certified_continuation_succeeds(published):
    """Soften cables 1 and 3 from 5e6 to 1.2e6 Pa: Newton from the nominal state fails,
    the continuation reaches the solution and every step is certified after halving."""
    sc, ik = published
    lo = 1.2e6
    space = wide_space(sc, ik, lo)
    res = Residual(sc.robot)
    pa = space.upper[None]
    pb = pa.copy()
    pb[0, [0, 2]] = lo
    _, conv, _ = newton_batch(res, space, ik.y[None].copy(), pb, 1e-13, 30)
    assert not conv[0]                                    # one direct Newton solve fails
    cr = continue_batch(res, space, ik.y[None], pa, pb, None)
    assert cr.success[0]
    cert = BranchCertifier(space)
    ok, stats = certify_segments(res, space, cr.segments, cert)
    assert ok.all()
    assert stats.subdivision_depth >= 1               # the certificate needed halving
    # the continued solution is an equilibrium: a fresh DK from it agrees
    _, e = space.cable_parameters(pb)
    dk = solve_direct_kinematics(sc.robot, ik.lengths, e[0], initial_pose=cr.y[0, :3],
                                 initial_forces=(cr.y[0, 3:7], cr.y[0, 7:]))
    assert dk.success and np.allclose(dk.pose, cr.y[0, :3], atol=1e-10)


def first_modulus_step(sc, ik):
    """The published box and the step that lowers E of cable_1 from 5e6 to 4e6."""
    space = wide_space(sc, ik, 4e6)
    pa = space.upper[None]
    pb = pa.copy()
    pb[0, 0] = 4e6
    return space, Residual(sc.robot), pa, pb


def test_in_loop_certifier_halves_steps(published):
    """With the certifier inside the loop, a step longer than one branch enclosure can
    prove (E of cables 1 and 3 from 5e6 to 2e6 Pa, which plain continuation takes in
    one step) is refused and halved; the published edge (5e6 to 4e6) is one step."""
    sc, ik = published
    space, res, pa, pb = first_modulus_step(sc, ik)
    one = continue_batch(res, space, ik.y[None], pa, pb, BranchCertifier(space))
    assert one.success[0] and one.steps == one.certified_steps == 1 and one.halvings == 0
    space = wide_space(sc, ik, 2e6)
    pb = pa.copy()
    pb[0, [0, 2]] = 2e6
    plain = continue_batch(res, space, ik.y[None], pa, pb, None)
    assert plain.success[0] and plain.steps == 1
    cr = continue_batch(res, space, ik.y[None], pa, pb, BranchCertifier(space))
    assert cr.success[0]
    assert cr.halvings >= 1 and cr.certified_steps == cr.steps >= 2
    plain = continue_batch(res, space, ik.y[None], pa, pb, None)
    np.testing.assert_allclose(cr.y, plain.y, atol=1e-11)


def test_certifier_rejects_a_step_that_jumps_branches(published):
    """Two far-apart states presented as one step cannot be certified."""
    sc, ik = published
    space, res, pa, pb = first_modulus_step(sc, ik)
    good = continue_batch(res, space, ik.y[None], pa, pb, None).y
    cert = BranchCertifier(space)
    bogus = good.copy()
    bogus[0, 0] += 0.05                                   # not a solution at pb
    assert not cert(ik.y[None], bogus, pa, pb)[0]


def test_walk_recovers_with_in_loop_certification_when_the_budget_is_tiny(published):
    """A-posteriori certification with a budget of 1 certificate fails; the walk then
    re-runs the codes with the certifier inside the loop and still certifies them."""
    from cdpr_accuracy.uncertainty.walk import ExtremalWalk

    sc, ik = published
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.nominal_moduli)
    plain = ExtremalWalk(space, ik).run()
    walk = ExtremalWalk(space, ik, BranchCertifier(space), certificate_budget=1).run()
    assert walk.stats.certification.budget_exhausted and walk.stats.redo_codes == 15
    assert walk.certified_path and walk.certified_codes.all()
    np.testing.assert_allclose(walk.error, plain.error, atol=1e-11)


def test_exhausted_budget_is_never_reported_as_certified(published):
    from cdpr_accuracy.uncertainty.walk import ExtremalWalk

    sc, ik = published
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.nominal_moduli)
    walk = ExtremalWalk(space, ik, BranchCertifier(space), certificate_budget=1,
                        redo_rounds=0).run()
    assert walk.success                         # every code has a (float) solution
    assert not walk.certified_path
    assert not walk.certified_codes[:-1].any()
    assert "without a continuation certificate (certification budget exhausted)" in walk.message


def test_continuation_stops_at_its_deadline(published):
    """A deadline already past: every unfinished continuation is reported failed, with
    the reason, after no step (the node's time budget covers step 1 too)."""
    import time

    from cdpr_accuracy.kinematics.residual import Residual
    from cdpr_accuracy.model.parameters import ParameterSpace
    from cdpr_accuracy.uncertainty.continuation import continue_batch

    sc, ik = published
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.robot.young_moduli)
    res = Residual(sc.robot)
    y0 = np.repeat(ik.y[None], 3, axis=0)
    p_to = space.values_at_codes(np.array([0, 5, 9]))
    cr = continue_batch(res, space, y0, space.upper, p_to, None,
                        deadline=time.perf_counter() - 1.0)
    assert not cr.success.any() and cr.steps == 0
    assert "3 continuation(s) stopped: time budget exhausted" in cr.message
    free = continue_batch(res, space, y0, space.upper, p_to, None, deadline=None)
    assert free.success.all()


def test_step1_has_a_time_budget(published):
    """The time budget covers step 1: with 1 ms (less than the nominal state takes) the
    walk of the published sample stops at once and the analysis ends failed, saying
    why; with a budget to spare the same sample is certified."""
    from cdpr_accuracy.analysis import analyze
    from cdpr_accuracy.uncertainty.verify import Budget

    sc, ik = published
    rep = analyze(sc.robot, sc.uncertainty, lengths=ik.lengths, budget=Budget(max_time=1e-3))
    assert not rep.success and rep.status == "failed"
    assert "time budget exhausted" in rep.message, rep.message
    ok = analyze(sc.robot, sc.uncertainty, lengths=ik.lengths, budget=Budget(max_time=60.0))
    assert ok.success and ok.certified, ok.message


def test_a_far_off_sample_fails_for_its_fold_not_its_budget(published):
    """A valid but far-off sample (cable 1 at 1.5 times its length: near slack) whose
    walk cannot finish: its paths fold (the branch turns back), whatever the budget,
    and the analysis ends failed naming the fold and the codes."""
    from cdpr_accuracy.analysis import analyze
    from cdpr_accuracy.uncertainty.verify import Budget

    sc, ik = published
    lengths = ik.lengths.copy()
    lengths[0] *= 1.5
    for budget in (0.5, 5.0):
        rep = analyze(sc.robot, sc.uncertainty, lengths=lengths,
                      budget=Budget(max_time=budget))
        assert not rep.success and rep.status == "failed"
        assert "the equilibrium branch folds" in rep.message, rep.message
        assert "time budget exhausted" not in rep.message, rep.message

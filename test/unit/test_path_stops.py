"""Step 1 names why and where a path stopped (issue 17, item 1): never a generic failure.

* The published robot with the moduli in [5e5, 5e6] Pa: lowering one modulus far
  enough folds the equilibrium branch (the platform turns by about a radian and then
  has no nearby equilibrium). The walk names the codes, the cause and the parameters
  where each path stopped; an independent solver (scipy, the statics written again in
  ``independent_statics``) confirms the fold: it follows the branch to just before
  the stop and finds no nearby equilibrium just after it.
* The classifier names a slack cable and a path stopped by the time budget.
* The compiled and the numpy continuation report the same stop.
* The failed analysis carries the certified analysis of the box shrunk towards the
  nominal (half of every range), and 300 parameter vectors of that smaller box, solved
  independently, lie inside its bounds.
"""

import numpy as np
import pytest
from certified_checks import assert_inside
from independent_statics import Independent, branch_samples, ea_of, embed_planar, solve_branch

from cdpr_accuracy.analysis import analyze
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.robot import RobotModel, UncertaintyModel
from cdpr_accuracy.uncertainty.continuation import continue_batch, continue_batch_reference
from cdpr_accuracy.uncertainty.stops import classify_stops
from cdpr_accuracy.uncertainty.walk import ExtremalWalk

WIDE = (5.0e5, 5.0e6)


def wide_model(n: int) -> UncertaintyModel:
    """Every modulus in ``WIDE`` (Pa), rest lengths certain."""
    return UncertaintyModel(np.tile(np.array(WIDE), (n, 1)), np.zeros(n))


def single_lowered(space: ParameterSpace, walk) -> list[int]:
    """The failed codes continued from the nominal vertex "all +" (one lowered bit)."""
    full = (1 << space.m) - 1
    return sorted(c for c in walk.failures if bin(full ^ c).count("1") == 1)


@pytest.fixture(scope="module")
def wide(published):
    sc, ik = published
    unc = wide_model(sc.robot.n_cables)
    space = ParameterSpace(sc.robot, unc, ik.lengths, sc.robot.young_moduli)
    walk = ExtremalWalk(space, ik).run()
    return sc, ik, space, walk


def test_wide_moduli_name_the_fold_and_the_codes(wide):
    sc, ik, space, walk = wide
    assert not walk.success
    # every unknown code is explained: its own path stopped, or its parent is unknown
    unknown = {int(c) for c, s in zip(walk.codes, walk.solved, strict=True) if not s}
    assert unknown == set(walk.failures) | set(walk.unreached)
    assert len(walk.failures) >= 4
    assert {f.cause for f in walk.failures.values()} == {"fold"}
    for code, parent in walk.unreached.items():
        assert parent in unknown and parent != code
    for stop in walk.failures.values():
        assert 0.0 < stop.fraction < 1.0
        assert len(stop.parameters) == space.m
        # the stop lies on the segment between the parent code and the code
        lo, hi = space.lower, space.upper
        assert np.all(np.asarray(stop.parameters) >= lo - 1e-9 * hi)
        assert np.all(np.asarray(stop.parameters) <= hi + 1e-9 * hi)
    assert f"the path to code {min(walk.failures)} " in walk.message
    assert "folds" in walk.message and "not attempted" in walk.message
    # the report of the analysis carries the same message (not a generic failure)
    rep = analyze(sc.robot, wide_model(sc.robot.n_cables), lengths=ik.lengths,
                  certify=False)
    assert rep.status == "failed"
    assert "folds" in rep.message and "step below" not in rep.message
    bad = [c for c in rep.per_code if not c.solved]
    assert len(bad) == len(unknown)
    assert all(c.failure for c in bad)
    assert all(not c.failure for c in rep.per_code if c.solved)


def test_the_fold_is_real_by_an_independent_solver(wide):
    """Follow the branch independently from the nominal state (code "all +", the
    nominal moduli) towards a code with a single lowered modulus: it converges just
    before the stop and finds no nearby equilibrium just after it."""
    sc, ik, space, walk = wide
    robot = sc.robot
    single = single_lowered(space, walk)
    assert single, "no path from the nominal vertex stopped"
    code = single[0]
    stop = walk.failures[code]
    spatial = RobotModel.build("independent", False, robot.gravity, robot.mass,
                               list(robot.cables))
    ind = Independent(spatial)
    e_n = np.asarray(robot.young_moduli, float)
    l0 = np.asarray(ik.lengths, float)
    p_to = space.values_at_codes([code])[0]

    def moduli(fraction):
        return e_n + fraction * (p_to - e_n)

    pose0 = embed_planar(ik.pose)
    before = solve_branch(ind, pose0, ik.fx, ik.fz, l0, ea_of(robot, e_n), l0,
                          ea_of(robot, moduli(0.97 * stop.fraction)), steps=60)
    assert before is not None, "the independent solver lost the branch before the stop"
    pose_b, fx_b, fz_b = before
    after = solve_branch(ind, pose_b, fx_b, fz_b, l0, ea_of(robot, moduli(0.97 * stop.fraction)),
                         l0, ea_of(robot, moduli(min(1.0, stop.fraction + 0.03))), steps=30)
    assert after is None, "an equilibrium near the branch exists beyond the reported fold"


def test_classifier_names_a_slack_cable_and_the_time_budget(published):
    sc, ik = published
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.robot.young_moduli)
    res = Residual(sc.robot)
    p = space.nominal_vector()[None]
    y = ik.y[None].copy()
    slack = y.copy()
    n = sc.robot.n_cables
    slack[0, 3 + 2] = 1e-7                       # Fx of cable_3
    slack[0, 3 + n + 2] = 1e-7                   # Fz of cable_3
    stops = classify_stops(res, space, np.repeat(y, 3, 0), np.repeat(p, 3, 0),
                           np.concatenate([slack, y, y]), np.repeat(p, 3, 0),
                           np.array([0.4, 0.5, 0.6]), np.array([False, True, False]))
    assert [s.cause for s in stops] == ["slack", "time", "corrector"]
    assert stops[0].cable == "cable_3" and "cable_3 goes slack" in stops[0].text
    assert stops[1].fraction == 0.5
    # the walk out of time: the paths stop on the deadline (the nominal is the vertex
    # "all +" here, reached without a step), every other code waits
    walk = ExtremalWalk(space, ik, max_time=0.0).run()
    assert not walk.success
    assert {f.cause for f in walk.failures.values()} == {"time"}
    unknown = {int(c) for c, s in zip(walk.codes, walk.solved, strict=True) if not s}
    assert len(unknown) >= (1 << space.m) - 1
    assert set(walk.failures) | set(walk.unreached) == unknown
    assert "time budget exhausted" in walk.message


def test_compiled_and_numpy_continuation_stop_at_the_same_place(wide):
    sc, ik, space, walk = wide
    code = single_lowered(space, walk)[0]
    res = Residual(sc.robot)
    p_from = space.upper[None]
    p_to = space.values_at_codes([code])
    # continue from the nominal vertex (all +) to a failing code, both implementations
    y_top = continue_batch(res, space, ik.y[None], space.nominal_vector()[None], p_from,
                           None).y
    a = continue_batch(res, space, y_top, p_from, p_to, None)
    b = continue_batch_reference(res, space, y_top, p_from, p_to, None)
    if a.success[0] or b.success[0]:
        pytest.fail("the path from the nominal vertex was expected to stop")
    assert a.reached[0] == pytest.approx(b.reached[0], abs=1e-6)
    assert 0.0 < a.reached[0] < 1.0
    np.testing.assert_allclose(a.y[0], b.y[0], rtol=1e-6, atol=1e-9)
    assert not a.timed_out[0] and not b.timed_out[0]


def test_failed_analysis_certifies_the_shrunk_box(wide):
    sc, ik, space, walk = wide
    rep = analyze(sc.robot, wide_model(sc.robot.n_cables), lengths=ik.lengths, certify=True,
                  shrink_on_failure=True)
    assert rep.status == "failed" and "folds" in rep.message
    sub = rep.reduced
    assert sub is not None and rep.reduced_scale == 0.5
    assert sub.status == "ok" and sub.certified, sub.message
    assert "shrunk to 50 %" in rep.message and "[2.75e+06, 5e+06]" in rep.message
    d = rep.to_dict()
    assert d["reduced"]["status"] == "ok" and d["reduced_scale"] == 0.5
    assert "(a smaller box, not this one)" in rep.format_table()
    # soundness of the smaller box against the independent statics
    half = UncertaintyModel(np.tile([2.75e6, 5.0e6], (sc.robot.n_cables, 1)),
                            np.zeros(sc.robot.n_cables))
    err, tau_a, tau_b = branch_samples(sc.robot, half, sub, 300, np.random.default_rng(7))
    reached = len(err)
    assert_inside(sub, err, tau_a, tau_b, rel=1e-9)
    assert reached >= 300
    # without the shrink (the default of analyze), nothing is attached
    plain = analyze(sc.robot, wide_model(sc.robot.n_cables), lengths=ik.lengths,
                    certify=False)
    assert plain.reduced is None and "shrunk" not in plain.message

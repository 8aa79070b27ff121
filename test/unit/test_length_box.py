"""Step 2 over a box of nominal rest lengths (docs/method.md §9)."""

import re
from pathlib import Path

import numpy as np
import pytest
from certified_checks import assert_inside
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from independent_statics import length_box_samples

from cdpr_accuracy.analysis import analyze, analyze_length_box, analyze_scenario
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.kinematics.solvers import solve_direct_kinematics
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.robot import UncertaintyModel
from cdpr_accuracy.model.scenario import (
    ScenarioError,
    load_scenario,
    parse_yaml,
    scenario_from_dict,
)
from cdpr_accuracy.uncertainty import length_box as length_box_module
from cdpr_accuracy.uncertainty.continuation import continue_batch

CONFIG = Path(__file__).resolve().parents[2] / "config"



def check_box_sound(robot, unc, lo, hi, rep, rng, samples):
    """X_r(l + d, E) - X_n(l) and the real tensions at random (l, d, E) of the box,
    solved by the independent statics from the nominal state at the centre, lie in the
    bounds."""
    np.testing.assert_array_equal(np.array(rep.lengths_box), np.stack([lo, hi], -1))
    err, tau_a, tau_b = length_box_samples(robot, unc, rep, samples, rng)
    assert err.shape == (samples, 3)
    assert_inside(rep, err, tau_a, tau_b)
    return err


def test_shipped_length_box_is_certified_and_sound():
    sc = load_scenario(CONFIG / "merlet2019_planar_length_box.yaml")
    rep = analyze_scenario(sc)
    assert rep.success and rep.certified and rep.status == "ok", rep.message
    assert len(rep.parameter_names) == 12 and rep.lower_codes == []
    for name, sides in rep.certificates.items():
        for side, c in sides.items():
            assert c.certified and abs(c.bound - c.best) <= rep.alpha, (name, side)
    box = np.array(sc.nominal.lengths_box)
    err = check_box_sound(sc.robot, sc.uncertainty, box[:, 0], box[:, 1], rep,
                          np.random.default_rng(1), 60)
    assert err.shape == (60, 3)
    # tight: the proven maximiser of each pose error, solved again by continuation,
    # attains the certified bound to within alpha
    names = rep.parameter_names
    assert names[:4] == [f"l_cable_{i}" for i in range(1, 5)]
    assert names[4:8] == [f"d_cable_{i}" for i in range(1, 5)]
    res = Residual(sc.robot)
    centre = box.mean(axis=1)
    full = ParameterSpace(sc.robot, UncertaintyModel(sc.uncertainty.young_modulus_bounds,
                                                     np.full(4, 0.01)),
                          centre, sc.robot.young_moduli)
    nom = solve_direct_kinematics(sc.robot, centre)
    for k, dof in enumerate(rep.dof_names):
        bp = np.array(rep.certificates[dof]["max"].best_point)
        lv, dv, ev = bp[:4], bp[4:8], bp[8:12]
        pts = np.array([np.r_[ev, lv + dv], np.r_[sc.robot.young_moduli, lv]])
        cr = continue_batch(res, full, np.repeat(nom.y[None], 2, 0),
                            np.repeat(full.nominal_vector()[None], 2, 0), pts, None)
        assert cr.success.all()
        value = cr.y[0, k] - cr.y[1, k]
        assert rep.upper[k] - rep.alpha - 1e-9 <= value <= rep.upper[k] + 1e-12, dof


def test_zero_width_box_equals_the_point_analysis(published):
    sc, ik = published
    unc = UncertaintyModel(np.tile([4.95e6, 5e6], (4, 1)), np.zeros(4))
    box = analyze_length_box(sc.robot, unc, ik.lengths, ik.lengths, alpha=1e-5)
    point = analyze(sc.robot, unc, lengths=ik.lengths, alpha=1e-5)
    assert box.certified and point.certified
    np.testing.assert_allclose(box.lower, point.lower, atol=1e-5, rtol=0)
    np.testing.assert_allclose(box.upper, point.upper, atol=1e-5, rtol=0)
    np.testing.assert_allclose(box.tensions.winch_max, point.tensions.winch_max, atol=1e-5,
                               rtol=0)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(half=st.floats(2e-4, 1.5e-3), tol=st.sampled_from([0.0, 5e-5, 2e-4]),
       e_frac=st.sampled_from([0.0, 0.005]), seed=st.integers(0, 999))
def test_random_length_boxes_are_sound(published, half, tol, e_frac, seed):
    sc, ik = published
    unc = UncertaintyModel(np.tile([5e6 * (1 - e_frac), 5e6], (4, 1)), np.full(4, tol))
    lo, hi = ik.lengths - half, ik.lengths + half
    rep = analyze_length_box(sc.robot, unc, lo, hi, alpha=1e-5)
    assert rep.success and rep.certified, rep.message
    check_box_sound(sc.robot, unc, lo, hi, rep, np.random.default_rng(seed), 20)


def test_length_box_scenario_errors(planar_scenario_dict):
    d = planar_scenario_dict()
    d["nominal"] = {"lengths_box": [[1.4, 1.3]] + [[1.4, 1.41]] * 3}
    with pytest.raises(ScenarioError, match=r"nominal.lengths_box\[0\]"):
        scenario_from_dict(d)
    d["nominal"] = {"lengths_box": [[1.39, 1.4]] * 3}
    with pytest.raises(ScenarioError, match="nominal.lengths_box"):
        scenario_from_dict(d)
    d["nominal"] = {"lengths_box": [[1.39, 1.4]] * 4, "lengths": [1.4] * 4}
    with pytest.raises(ScenarioError, match="one of"):
        scenario_from_dict(d)


def test_length_box_bad_input_is_a_failed_report(published):
    sc, ik = published
    rep = analyze_length_box(sc.robot, sc.uncertainty, ik.lengths + 0.01, ik.lengths)
    assert not rep.success and rep.status == "failed" and "lo <= hi" in rep.message
    rep = analyze_length_box(sc.robot, sc.uncertainty, [np.nan] * 4, ik.lengths)
    assert not rep.success and "finite" in rep.message


def test_cli_json_of_a_length_box(capsys):
    import json

    from cdpr_accuracy.cli import main

    code = main(["analyze", str(CONFIG / "merlet2019_planar_length_box.yaml"), "--json"])
    out = capsys.readouterr().out
    assert code == 0
    j = json.loads(out)
    assert j["certified"] is True and j["status"] == "ok"
    assert len(j["lengths_box"]) == 4 and j["lower_codes"] == [] and j["codes_total"] == 0
    assert j["certificates"]["x"]["max"]["certified"]
    assert list(j["verification_stats"])[-2:] == ["parameters", "elapsed"]
    assert j["verification_stats"]["parameters"] == j["parameter_names"]


def test_a_length_box_stopped_by_its_budget_says_where():
    """The reason of a side left open names how many boxes are open, on which sides,
    and the region of the extended parameters (l, d, E) they lie in."""
    from cdpr_accuracy.uncertainty.verify import Budget

    sc = load_scenario(CONFIG / "merlet2019_planar_length_box.yaml")
    box = np.array(sc.nominal.lengths_box)
    rep = analyze_length_box(sc.robot, sc.uncertainty, box[:, 0], box[:, 1],
                             budget=Budget(max_boxes=1))
    assert rep.success and not rep.certified and rep.status == "not_certified"
    open_sides = [c for pair in rep.certificates.values() for c in pair.values()
                  if not c.certified]
    assert open_sides
    why = open_sides[0].reason
    assert "budget exhausted" in why and "boxes open on" in why, why
    assert "side(s) (" in why and ("of the parameter ranges" in why or "points" in why), why
    fraction = re.search(r"down to 1/(\d+) of", why)
    assert fraction is None or 1 <= int(fraction.group(1)) < 10**6, why


@pytest.fixture(scope="module")
def cogiro_box():
    """The shipped CoGiRo length box and its analysis."""
    sc = load_scenario(CONFIG / "cogiro_length_box.yaml")
    return sc, analyze_scenario(sc)


def check_spatial_box(sc, rep, count, seed):
    """Independent solutions at ``count`` points of the box lie in the bounds and reach
    into them (the box is not a loose cover)."""
    err, tau_a, tau_b = length_box_samples(sc.robot, sc.uncertainty, rep, count,
                                           np.random.default_rng(seed), steps=1)
    assert err.shape == (count, 6)
    assert_inside(rep, err, tau_a, tau_b)
    span = np.array(rep.upper) - np.array(rep.lower)
    reach = (err.max(axis=0) - err.min(axis=0)) / span
    assert np.all(reach > 0.4), reach


def test_shipped_spatial_length_box_is_certified_and_sound(cogiro_box):
    sc, rep = cogiro_box
    assert rep.success and rep.certified and rep.status == "ok", rep.message
    assert len(rep.parameter_names) == 24 and rep.dof_names[3:] == ["rx", "ry", "rz"]
    for name, sides in rep.certificates.items():
        for side, c in sides.items():
            assert c.certified and abs(c.bound - c.best) <= rep.alpha, (name, side)
    # the orientation error is not zero-width: the moduli turn the platform by ~1 mrad
    assert min(rep.upper[3:6]) > 5e-4 and max(rep.lower[3:6]) < -5e-4
    check_spatial_box(sc, rep, 40, 5)


@pytest.mark.slow
def test_shipped_spatial_length_box_300_independent_solutions(cogiro_box):
    sc, rep = cogiro_box
    assert rep.certified, rep.message
    check_spatial_box(sc, rep, 300, 15)


def test_the_spatial_samples_catch_a_weakened_orientation_error(cogiro_box, monkeypatch):
    """Halve the enclosure of log(R_r R_n^T) and its Jacobians: the analysis certifies
    the wrong function, and independent samples leave its orientation bounds."""
    sc, good = cogiro_box
    real = length_box_module.rotation_error

    def weakened(a, b, jacobian=True):
        return tuple(None if v is None else v * 0.5 for v in real(a, b, jacobian))

    monkeypatch.setattr(length_box_module, "rotation_error", weakened)
    rep = analyze_scenario(sc)
    assert rep.certified, rep.message
    assert np.max(np.array(good.upper[3:]) - np.array(rep.upper[3:])) > 1e-4
    err, _, _ = length_box_samples(sc.robot, sc.uncertainty, rep, 20,
                                   np.random.default_rng(6), steps=1)
    outside = (err[:, 3:] > np.array(rep.upper[3:]) + 1e-9) | (
        err[:, 3:] < np.array(rep.lower[3:]) - 1e-9)
    assert outside.any()


def test_spatial_length_box_refusals(cogiro_box):
    sc, _ = cogiro_box
    d = parse_yaml((CONFIG / "cogiro_length_box.yaml").read_text())
    d["uncertainty"]["anchor_tolerance"] = 0.001
    with pytest.raises(ScenarioError, match="lengths_box.*uncertain load or geometry"):
        scenario_from_dict(d)
    box = np.array(sc.nominal.lengths_box)
    unc = UncertaintyModel(sc.uncertainty.young_modulus_bounds, np.zeros(8),
                           mass_bounds=np.array([90.0, 92.0]))
    rep = analyze_length_box(sc.robot, unc, box[:, 0], box[:, 1])
    assert rep.status == "failed" and "uncertain load or geometry" in rep.message


def test_zero_width_spatial_box_equals_the_point_analysis(cogiro_box):
    """A CoGiRo box without width (its nominal rest lengths enclosed over a sliver, so
    that point proofs link to them) is certified and gives the point analysis."""
    sc, _ = cogiro_box
    centre = np.array(sc.nominal.lengths_box).mean(axis=1)
    box = analyze_length_box(sc.robot, sc.uncertainty, centre, centre, alpha=1e-5,
                             pose=sc.nominal.pose)
    point = analyze(sc.robot, sc.uncertainty, lengths=centre, pose=sc.nominal.pose,
                    alpha=1e-5)
    assert box.certified and point.certified, (box.message, point.message)
    np.testing.assert_allclose(box.lower, point.lower, atol=2e-5, rtol=0)
    np.testing.assert_allclose(box.upper, point.upper, atol=2e-5, rtol=0)
    np.testing.assert_allclose(box.tensions.winch_max, point.tensions.winch_max, atol=2e-5,
                               rtol=0)

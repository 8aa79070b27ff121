"""Loading valid scenarios: the shipped config files and the documented variants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.model.robot import PLANAR_DOF_NAMES, SPATIAL_DOF_NAMES
from cdpr_accuracy.model.scenario import (
    Scenario,
    ScenarioError,
    load_scenario,
    parse_yaml,
    scenario_from_dict,
)

CABLES = ("cable_1", "cable_2", "cable_3", "cable_4")


# -- the shipped files ----------------------------------------------------------------------
def test_planar_config_loads(config_dir):
    path = config_dir / "merlet2019_planar.yaml"
    s = load_scenario(path)
    assert isinstance(s, Scenario)
    assert s.source == str(path)
    r = s.robot
    assert r.name == "merlet2019_planar"
    assert r.planar is True
    assert r.dof == 3 and r.dof_names == PLANAR_DOF_NAMES
    assert r.n_cables == 4 and r.cable_names == CABLES
    assert r.gravity == 9.81 and r.mass == 1.0
    # planar [x, z] is embedded in 3-D with y = 0
    np.testing.assert_array_equal(r.anchors, [[-1, 0, 1], [1, 0, 1], [1, 0, -1], [-1, 0, -1]])
    np.testing.assert_array_equal(r.attachments, [[-0.25, 0, -0.25], [0.25, 0, -0.25],
                                                  [0.25, 0, 0.25], [-0.25, 0, 0.25]])
    np.testing.assert_allclose(r.areas, math.pi * 0.006 ** 2 / 4)
    np.testing.assert_allclose(r.weights, 0.2219 * 9.81)
    u = s.uncertainty
    assert u.parameter_names(r) == [f"E_{c}" for c in CABLES]
    assert u.n_parameters == 4
    np.testing.assert_array_equal(u.young_modulus_bounds, [[4e6, 5e6]] * 4)
    np.testing.assert_array_equal(u.length_tolerance, [0.0] * 4)
    # the nominal state uses the upper modulus bounds
    np.testing.assert_array_equal(s.nominal_moduli, u.young_modulus_bounds[:, 1])
    np.testing.assert_array_equal(r.young_moduli, [5e6] * 4)
    n = s.nominal
    assert n.pose == (0.0, -0.2, 0.0) and n.lengths is None
    assert n.redundancy.kind == "fixed_vertical_force"
    assert n.redundancy.cables == ("cable_1", "cable_2")
    assert n.redundancy.values == (-20.0, -20.0)
    assert s.analysis.alpha == 1e-5 and s.analysis.certify is True


def test_planar_lengths_config_loads(config_dir):
    s = load_scenario(config_dir / "merlet2019_planar_lengths.yaml")
    r, u = s.robot, s.uncertainty
    assert r.name == "merlet2019_planar_lengths"
    assert r.planar is True and r.n_cables == 4
    assert u.parameter_names(r) == [f"L0_{c}" for c in CABLES]
    assert len(u.uncertain_moduli) == 0
    np.testing.assert_array_equal(u.length_tolerance, [0.01] * 4)
    np.testing.assert_array_equal(s.nominal_moduli, [5e6] * 4)
    np.testing.assert_array_equal(r.young_moduli, u.young_modulus_bounds[:, 1])


def test_shipped_configs_share_the_robot(config_dir):
    a = load_scenario(config_dir / "merlet2019_planar.yaml").robot
    b = load_scenario(config_dir / "merlet2019_planar_lengths.yaml").robot
    np.testing.assert_array_equal(a.anchors, b.anchors)
    np.testing.assert_array_equal(a.attachments, b.attachments)
    np.testing.assert_array_equal(a.young_moduli, b.young_moduli)


def test_loaded_robot_is_immutable(config_dir):
    r = load_scenario(config_dir / "merlet2019_planar.yaml").robot
    with pytest.raises(ValueError):
        r.anchors[0, 0] = 5.0
    with pytest.raises(ValueError):
        r.young_moduli[0] = 1.0


def test_scenario_from_dict_does_not_mutate_its_input(planar_scenario_dict):
    d = planar_scenario_dict()
    before = planar_scenario_dict()
    scenario_from_dict(d)
    assert d == before


def test_planar_scenario_dict_is_a_fresh_copy(planar_scenario_dict):
    a = planar_scenario_dict()
    a["robot"]["cables"][0]["diameter"] = -1.0
    assert planar_scenario_dict()["robot"]["cables"][0]["diameter"] == 0.006


# -- numbers in YAML ------------------------------------------------------------------------
@pytest.mark.parametrize("text, value", [
    ("5.0e6", 5.0e6), ("5e6", 5e6), ("1e-5", 1e-5), ("1.0E+6", 1e6), ("-2.5e-3", -2.5e-3),
    ("4.0e6", 4e6), ("0.2219", 0.2219), ("3", 3),
])
def test_parse_yaml_exponent_floats(text, value):
    v = parse_yaml(f"v: {text}")["v"]
    assert v == value
    assert isinstance(v, float) == (text != "3")
    assert not isinstance(v, str)


def test_exponent_without_dot_in_a_file_is_a_number(write_scenario, config_dir):
    text = (config_dir / "merlet2019_planar.yaml").read_text()
    text = text.replace("5.0e6", "5e6").replace("4.0e6", "4e6").replace("1.0e-5", "1e-5")
    assert "5e6" in text and "5.0e6" not in text
    s = load_scenario(write_scenario(text))
    np.testing.assert_array_equal(s.robot.young_moduli, [5e6] * 4)
    np.testing.assert_array_equal(s.uncertainty.young_modulus_bounds, [[4e6, 5e6]] * 4)
    assert s.analysis.alpha == 1e-5


# -- uncertainty variants -------------------------------------------------------------------
def test_per_cable_young_modulus_ranges(planar_scenario_dict):
    d = planar_scenario_dict()
    d["uncertainty"]["young_modulus"] = [[4e6, 5e6], [5e6, 5e6], [3e6, 6e6], [2e6, 2e6]]
    s = scenario_from_dict(d)
    np.testing.assert_array_equal(s.uncertainty.young_modulus_bounds,
                                  [[4e6, 5e6], [5e6, 5e6], [3e6, 6e6], [2e6, 2e6]])
    assert s.uncertainty.parameter_names(s.robot) == ["E_cable_1", "E_cable_3"]
    # nominal moduli are the upper bounds, overriding the cables' young_modulus
    np.testing.assert_array_equal(s.nominal_moduli, [5e6, 5e6, 6e6, 2e6])
    np.testing.assert_array_equal(s.robot.young_moduli, [5e6, 5e6, 6e6, 2e6])
    assert [c.young_modulus for c in s.robot.cables] == [5e6, 5e6, 6e6, 2e6]


def test_nominal_moduli_are_upper_bounds_not_cable_values(planar_scenario_dict):
    d = planar_scenario_dict()
    d["uncertainty"]["young_modulus"] = [3.0e6, 4.0e6]        # cables say 5e6
    s = scenario_from_dict(d)
    np.testing.assert_array_equal(s.robot.young_moduli, [4e6] * 4)
    np.testing.assert_array_equal(s.nominal_moduli, [4e6] * 4)


def test_nominal_moduli_is_a_copy(config_dir):
    s = load_scenario(config_dir / "merlet2019_planar.yaml")
    m = s.nominal_moduli
    m[:] = 0.0
    np.testing.assert_array_equal(s.nominal_moduli, [5e6] * 4)


def test_per_cable_length_tolerance(planar_scenario_dict):
    d = planar_scenario_dict()
    d["uncertainty"] = {"young_modulus": [5e6, 5e6], "length_tolerance": [0.01, 0, 0.02, 0.0]}
    s = scenario_from_dict(d)
    np.testing.assert_array_equal(s.uncertainty.length_tolerance, [0.01, 0, 0.02, 0])
    assert s.uncertainty.parameter_names(s.robot) == ["L0_cable_1", "L0_cable_3"]


def test_scalar_length_tolerance_applies_to_every_cable(planar_scenario_dict):
    d = planar_scenario_dict()
    d["uncertainty"]["length_tolerance"] = 0.005
    s = scenario_from_dict(d)
    np.testing.assert_array_equal(s.uncertainty.length_tolerance, [0.005] * 4)


def test_moduli_before_lengths_in_parameter_order(planar_scenario_dict):
    d = planar_scenario_dict()
    d["uncertainty"] = {"young_modulus": [[5e6, 5e6], [4e6, 5e6], [5e6, 5e6], [5e6, 5e6]],
                        "length_tolerance": [0.0, 0.0, 0.0, 0.01]}
    s = scenario_from_dict(d)
    assert s.uncertainty.parameter_names(s.robot) == ["E_cable_2", "L0_cable_4"]
    assert s.uncertainty.n_parameters == 2


def test_no_uncertainty_section_means_no_parameters(planar_scenario_dict):
    d = planar_scenario_dict()
    del d["uncertainty"]
    d["robot"]["cables"][2]["young_modulus"] = 7.0e6
    s = scenario_from_dict(d)
    assert s.uncertainty.n_parameters == 0
    np.testing.assert_array_equal(s.uncertainty.young_modulus_bounds[:, 0],
                                  s.uncertainty.young_modulus_bounds[:, 1])
    np.testing.assert_array_equal(s.robot.young_moduli, [5e6, 5e6, 7e6, 5e6])


# -- robot variants -------------------------------------------------------------------------
def test_center_of_mass_shifts_attachments_planar(planar_scenario_dict):
    d = planar_scenario_dict()
    d["robot"]["platform"]["center_of_mass"] = [0.1, -0.05]
    s = scenario_from_dict(d)
    ref = scenario_from_dict(planar_scenario_dict())
    shift = np.array([0.1, 0.0, -0.05])
    np.testing.assert_allclose(s.robot.attachments, ref.robot.attachments - shift)
    np.testing.assert_array_equal(s.robot.anchors, ref.robot.anchors)
    assert s.robot.attachments[0].tolist() == pytest.approx([-0.35, 0.0, -0.2])


def test_center_of_mass_zero_is_the_default(planar_scenario_dict):
    d = planar_scenario_dict()
    d["robot"]["platform"]["center_of_mass"] = [0.0, 0.0]
    np.testing.assert_array_equal(scenario_from_dict(d).robot.attachments,
                                  scenario_from_dict(planar_scenario_dict()).robot.attachments)


def test_spatial_scenario_loads(spatial_dict):
    d = spatial_dict()
    s = scenario_from_dict(d)
    r = s.robot
    assert r.planar is False
    assert r.dof == 6 and r.dof_names == SPATIAL_DOF_NAMES
    assert r.n_cables == 8
    np.testing.assert_array_equal(r.anchors, [c["anchor"] for c in d["robot"]["cables"]])
    np.testing.assert_array_equal(r.attachments, [c["attachment"] for c in d["robot"]["cables"]])
    assert s.nominal.pose == (0.0, 0.0, -0.1, 0.0, 0.0, 0.0)
    assert s.nominal.redundancy.kind == "fixed_lengths"
    assert s.nominal.redundancy.values == pytest.approx((1.83, 1.71), rel=1e-15)
    names = s.uncertainty.parameter_names(r)
    assert names == [f"E_c{i}" for i in range(1, 9)] + [f"L0_c{i}" for i in range(1, 9)]
    np.testing.assert_array_equal(r.young_moduli, [1e9] * 8)
    assert s.analysis.certify is False and s.analysis.alpha == 1e-4


def test_spatial_scenario_ik_is_solvable(spatial_dict):
    s = scenario_from_dict(spatial_dict())
    res = solve_inverse_kinematics(s.robot, s.nominal.pose, s.nominal.redundancy)
    assert res.success, res.message
    assert res.status == "converged"
    assert res.lengths[0] == pytest.approx(1.83) and res.lengths[4] == pytest.approx(1.71)
    assert np.all(res.fx > 0)


def test_spatial_center_of_mass_shifts_attachments(spatial_dict):
    d = spatial_dict()
    d["robot"]["platform"]["center_of_mass"] = [0.01, 0.02, 0.03]
    s = scenario_from_dict(d)
    ref = scenario_from_dict(spatial_dict())
    np.testing.assert_allclose(s.robot.attachments,
                               ref.robot.attachments - np.array([0.01, 0.02, 0.03]))


def test_spatial_with_six_cables_loads(spatial_dict):
    d = spatial_dict()
    d["robot"]["cables"] = d["robot"]["cables"][:6]
    d["nominal"]["inverse_kinematics"] = {"resolution": "min_tension_norm", "min_tension": 1.0}
    s = scenario_from_dict(d)
    assert s.robot.n_cables == 6 and s.robot.dof == 6
    assert s.nominal.redundancy.kind == "min_tension_norm"
    assert s.nominal.redundancy.min_tension == 1.0


def test_spatial_scenario_from_yaml_file(spatial_dict, write_scenario):
    s = load_scenario(write_scenario(spatial_dict()))
    assert s.robot.planar is False and s.robot.n_cables == 8


def test_defaults(planar_scenario_dict):
    d = planar_scenario_dict()
    for c in d["robot"]["cables"]:
        del c["name"]
    del d["robot"]["gravity"]
    del d["robot"]["name"]
    del d["analysis"]
    s = scenario_from_dict(d | {"nominal": {"pose": [0, -0.2, 0], "inverse_kinematics": {
        "resolution": "fixed_vertical_force", "cables": ["cable_1", "cable_2"],
        "value": -20.0}}})
    assert s.robot.cable_names == CABLES
    assert s.robot.gravity == 9.81
    assert s.robot.name == "robot"
    assert s.analysis.alpha == 1e-5 and s.analysis.certify is True
    assert s.source == "<dict>"


def test_planar_defaults_to_false(spatial_dict):
    d = spatial_dict()
    del d["robot"]["planar"]
    assert scenario_from_dict(d).robot.planar is False


# -- nominal-state variants -----------------------------------------------------------------
def test_nominal_lengths_for_direct_kinematics(planar_scenario_dict):
    d = planar_scenario_dict()
    d["nominal"] = {"lengths": [1.39, 1.39, 1.15, 1.15]}
    s = scenario_from_dict(d)
    assert s.nominal.lengths == (1.39, 1.39, 1.15, 1.15)
    assert s.nominal.pose is None and s.nominal.redundancy is None
    d["nominal"]["pose"] = [0.0, -0.2, 0.0]            # optional initial pose
    assert scenario_from_dict(d).nominal.pose == (0.0, -0.2, 0.0)


def test_per_cable_values_of_the_redundancy(planar_scenario_dict):
    d = planar_scenario_dict()
    d["nominal"]["inverse_kinematics"] = {"resolution": "fixed_vertical_force",
                                          "cables": ["cable_2", "cable_1"],
                                          "values": [-18.0, -22.0]}
    red = scenario_from_dict(d).nominal.redundancy
    assert red.cables == ("cable_2", "cable_1") and red.values == (-18.0, -22.0)
    assert red.describe() == "fixed_vertical_force(cable_2=-18, cable_1=-22)"


@pytest.mark.parametrize("ik, kind", [
    ({"resolution": "fixed_lengths", "cables": ["cable_3"], "value": 1.2}, "fixed_lengths"),
    ({"resolution": "min_tension_norm", "min_tension": 2.5}, "min_tension_norm"),
    ({"resolution": "min_tension_norm"}, "min_tension_norm"),
])
def test_redundancy_kinds(planar_scenario_dict, ik, kind):
    d = planar_scenario_dict()
    d["nominal"]["inverse_kinematics"] = ik
    red = scenario_from_dict(d).nominal.redundancy
    assert red.kind == kind
    if kind == "min_tension_norm":
        assert red.min_tension == ik.get("min_tension", 0.0)
        assert red.describe().startswith("min_tension_norm(")
    else:
        assert red.cables == ("cable_3",) and red.values == (1.2,)


def test_scenario_error_is_a_value_error():
    assert issubclass(ScenarioError, ValueError)

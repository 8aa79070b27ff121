"""Bad input: every class of bad scenario gives a ScenarioError naming the key path and the
reason; the solvers and the analysis return failures (never raise) with a clear message."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdpr_accuracy.analysis import analyze
from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.kinematics.solvers import solve_direct_kinematics
from cdpr_accuracy.model.scenario import (
    Redundancy,
    ScenarioError,
    load_scenario,
    parse_yaml,
    scenario_from_dict,
)


# -- helpers ------------------------------------------------------------------------------
def _set(d, path, value):
    *head, last = path
    for k in head:
        d = d[k]
    d[last] = value


def _del(d, path):
    *head, last = path
    for k in head:
        d = d[k]
    del d[last]


def _expect_error(d, *substrings, prefix=None):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(d)
    msg = str(info.value)
    if prefix is not None:
        assert msg.startswith(prefix), msg
    for s in substrings:
        assert s in msg, f"{s!r} not in {msg!r}"
    return msg


def _lengths_nominal(d, lengths):
    d["nominal"] = {"lengths": lengths}
    return d


@pytest.fixture(scope="module")
def planar(config_dir):
    s = load_scenario(config_dir / "merlet2019_planar.yaml")
    nom = solve_inverse_kinematics(s.robot, s.nominal.pose, s.nominal.redundancy)
    assert nom.success, nom.message
    return s, nom


@pytest.fixture(scope="module")
def spatial(spatial_dict):
    return scenario_from_dict(spatial_dict())


# -- scenario: missing keys -------------------------------------------------------------------
@pytest.mark.parametrize("path, prefix", [
    (["robot", "platform", "mass"], "robot.platform.mass: missing required key"),
    (["robot", "cables", 1, "anchor"], "robot.cables[1].anchor: missing required key"),
    (["robot", "cables", 0, "attachment"], "robot.cables[0].attachment: missing required key"),
    (["robot", "cables", 3, "diameter"], "robot.cables[3].diameter: missing required key"),
    (["robot", "cables", 2, "linear_density"],
     "robot.cables[2].linear_density: missing required key"),
    (["robot", "cables", 2, "young_modulus"],
     "robot.cables[2].young_modulus: missing required key"),
    (["robot", "platform"], "robot.platform: missing required key"),
    (["robot", "cables"], "robot.cables: missing required key"),
    (["robot"], "robot: missing required key"),
    (["nominal"], "nominal: missing required key"),
    (["nominal", "pose"], "nominal.pose: missing required key"),
    (["nominal", "inverse_kinematics", "resolution"],
     "nominal.inverse_kinematics.resolution: missing required key"),
    (["nominal", "inverse_kinematics", "cables"],
     "nominal.inverse_kinematics.cables: missing required key"),
    (["nominal", "inverse_kinematics", "value"],
     "nominal.inverse_kinematics.value: missing required key"),
])
def test_missing_key(planar_scenario_dict, path, prefix):
    d = planar_scenario_dict()
    _del(d, path)
    _expect_error(d, prefix=prefix)


def test_missing_nominal_state(planar_scenario_dict):
    d = planar_scenario_dict()
    del d["nominal"]["inverse_kinematics"]
    _expect_error(d, "inverse_kinematics", "lengths", prefix="nominal: missing")


# -- scenario: wrong dimension ----------------------------------------------------------------
@pytest.mark.parametrize("path, value, prefix, reason", [
    (["robot", "cables", 2, "anchor"], [1.0, 0.0, -1.0], "robot.cables[2].anchor:",
     "must have 2 components, got 3"),
    (["robot", "cables", 0, "attachment"], [0.25], "robot.cables[0].attachment:",
     "must have 2 components, got 1"),
    (["robot", "cables", 0, "anchor"], 1.0, "robot.cables[0].anchor:",
     "must be a list of 2 numbers"),
    (["nominal", "pose"], [0.0, -0.2], "nominal.pose:", "must have 3 components, got 2"),
    (["nominal", "pose"], [0.0] * 6, "nominal.pose:", "must have 3 components, got 6"),
    (["uncertainty", "young_modulus"], [[4e6, 5e6]] * 3, "uncertainty.young_modulus:",
     "per-cable list must have 4 entries, got 3"),
    (["uncertainty", "young_modulus"], [[4e6, 5e6]] * 5, "uncertainty.young_modulus:",
     "per-cable list must have 4 entries, got 5"),
    (["uncertainty", "young_modulus"], [4e6, 4.5e6, 5e6], "uncertainty.young_modulus:",
     "must have 2 components, got 3"),
    (["uncertainty", "young_modulus"], [[4e6, 5e6], 5e6, [4e6, 5e6], [4e6, 5e6]],
     "uncertainty.young_modulus[1]:", "must be a list of 2 numbers"),
    (["uncertainty", "length_tolerance"], [0.01] * 3, "uncertainty.length_tolerance:",
     "per-cable list must have 4 entries, got 3"),
    (["robot", "platform", "center_of_mass"], [0.0, 0.0, 0.0],
     "robot.platform.center_of_mass:", "must have 2 components, got 3"),
    (["nominal", "inverse_kinematics", "values"], [-20.0], "nominal.inverse_kinematics.values:",
     "must have 2 components, got 1"),
])
def test_wrong_dimension(planar_scenario_dict, path, value, prefix, reason):
    d = planar_scenario_dict()
    _set(d, path, value)
    _expect_error(d, reason, prefix=prefix)


def test_wrong_number_of_nominal_lengths(planar_scenario_dict):
    d = _lengths_nominal(planar_scenario_dict(), [1.4, 1.4, 1.15])
    _expect_error(d, "must have 4 components, got 3", prefix="nominal.lengths:")


def test_too_few_cables(planar_scenario_dict):
    d = planar_scenario_dict()
    d["robot"]["cables"] = d["robot"]["cables"][:2]
    _expect_error(d, "planar robot needs at least 3 cables, got 2", prefix="robot.cables:")


def test_empty_cable_list(planar_scenario_dict):
    d = planar_scenario_dict()
    d["robot"]["cables"] = []
    _expect_error(d, "non-empty list", prefix="robot.cables:")


def test_spatial_anchor_with_two_coordinates(spatial_dict):
    d = spatial_dict()
    d["robot"]["cables"][4]["anchor"] = [1.0, 1.0]
    _expect_error(d, "must have 3 components, got 2", prefix="robot.cables[4].anchor:")


def test_spatial_pose_with_planar_size(spatial_dict):
    d = spatial_dict()
    d["nominal"]["pose"] = [0.0, -0.1, 0.0]
    _expect_error(d, "must have 6 components, got 3", prefix="nominal.pose:")


def test_spatial_too_few_cables(spatial_dict):
    d = spatial_dict()
    d["robot"]["cables"] = d["robot"]["cables"][:5]
    _expect_error(d, "spatial robot needs at least 6 cables, got 5", prefix="robot.cables:")


# -- scenario: negative or zero values --------------------------------------------------------
@pytest.mark.parametrize("path, value, expected", [
    (["robot", "cables", 2, "diameter"], -0.006,
     "robot.cables[2].diameter: must be a positive number, got -0.006"),
    (["robot", "cables", 0, "diameter"], 0.0,
     "robot.cables[0].diameter: must be a positive number, got 0.0"),
    (["robot", "cables", 1, "young_modulus"], -5.0e6,
     "robot.cables[1].young_modulus: must be a positive number"),
    (["robot", "cables", 1, "young_modulus"], 0,
     "robot.cables[1].young_modulus: must be a positive number"),
    (["robot", "cables", 3, "linear_density"], -0.2219,
     "robot.cables[3].linear_density: must be >= 0"),
    (["robot", "platform", "mass"], 0.0, "robot.platform.mass: must be a positive number"),
    (["robot", "platform", "mass"], -1.0, "robot.platform.mass: must be a positive number"),
    (["robot", "gravity"], -9.81, "robot.gravity: must be a positive number"),
    (["uncertainty", "young_modulus"], [-4e6, 5e6],
     "uncertainty.young_modulus: lower bound must be positive"),
    (["uncertainty", "young_modulus"], [0.0, 5e6],
     "uncertainty.young_modulus: lower bound must be positive"),
    (["uncertainty", "length_tolerance"], -0.01, "uncertainty.length_tolerance: must be >= 0"),
    (["uncertainty", "length_tolerance"], [0.01, 0.01, -0.01, 0.01],
     "uncertainty.length_tolerance[2]: must be >= 0"),
    (["analysis", "alpha"], 0.0, "analysis.alpha: must be a positive number"),
    (["analysis", "alpha"], -1e-5, "analysis.alpha: must be a positive number"),
])
def test_negative_or_zero(planar_scenario_dict, path, value, expected):
    d = planar_scenario_dict()
    _set(d, path, value)
    _expect_error(d, expected, prefix=expected.split(":")[0] + ":")


@pytest.mark.parametrize("lengths, expected", [
    ([1.4, -1.4, 1.15, 1.15], "nominal.lengths[1]: rest length must be positive, got -1.4"),
    ([1.4, 1.4, 0.0, 1.15], "nominal.lengths[2]: rest length must be positive, got 0.0"),
])
def test_nonpositive_nominal_lengths(planar_scenario_dict, lengths, expected):
    _expect_error(_lengths_nominal(planar_scenario_dict(), lengths), prefix=expected)


def test_nonpositive_fixed_length(planar_scenario_dict):
    d = planar_scenario_dict()
    d["nominal"]["inverse_kinematics"] = {"resolution": "fixed_lengths",
                                          "cables": ["cable_1", "cable_2"], "values": [1.0, 0.0]}
    _expect_error(d, "rest length must be positive",
                  prefix="nominal.inverse_kinematics.values[1]:")


def test_negative_min_tension(planar_scenario_dict):
    d = planar_scenario_dict()
    d["nominal"]["inverse_kinematics"] = {"resolution": "min_tension_norm", "min_tension": -1.0}
    _expect_error(d, "must be >= 0", prefix="nominal.inverse_kinematics.min_tension:")


# -- scenario: modulus range lo > hi ----------------------------------------------------------
def test_modulus_range_reversed(planar_scenario_dict):
    d = planar_scenario_dict()
    d["uncertainty"]["young_modulus"] = [5.0e6, 4.0e6]
    _expect_error(d, "lower bound 5000000.0 > upper bound 4000000.0",
                  prefix="uncertainty.young_modulus:")


def test_per_cable_modulus_range_reversed(planar_scenario_dict):
    d = planar_scenario_dict()
    d["uncertainty"]["young_modulus"] = [[4e6, 5e6], [4e6, 5e6], [6e6, 5e6], [4e6, 5e6]]
    _expect_error(d, "lower bound", "> upper bound", prefix="uncertainty.young_modulus[2]:")


# -- scenario: unknown keys ---------------------------------------------------------------------
@pytest.mark.parametrize("path, key_path", [
    (["foo"], "foo"),
    (["robot", "colour"], "robot.colour"),
    (["robot", "platform", "inertia"], "robot.platform.inertia"),
    (["robot", "cables", 3, "color"], "robot.cables[3].color"),
    (["uncertainty", "gravity"], "uncertainty.gravity"),
    (["nominal", "velocity"], "nominal.velocity"),
    (["nominal", "inverse_kinematics", "tension"], "nominal.inverse_kinematics.tension"),
    (["analysis", "certified"], "analysis.certified"),
])
def test_unknown_key(planar_scenario_dict, path, key_path):
    d = planar_scenario_dict()
    _set(d, path, 1)
    msg = _expect_error(d, "unknown key", prefix=f"{key_path}: unknown key")
    assert "allowed:" in msg


def test_unknown_key_lists_the_allowed_keys(planar_scenario_dict):
    d = planar_scenario_dict()
    d["robot"]["cables"][0]["diametre"] = 0.006
    _expect_error(d, "diameter", "young_modulus", prefix="robot.cables[0].diametre:")


# -- scenario: names and resolutions ------------------------------------------------------------
def test_unknown_cable_name_in_inverse_kinematics(planar_scenario_dict):
    d = planar_scenario_dict()
    d["nominal"]["inverse_kinematics"]["cables"] = ["cable_1", "cable_9"]
    _expect_error(d, "unknown cable name 'cable_9'", "cable_1, cable_2, cable_3, cable_4",
                  prefix="nominal.inverse_kinematics.cables[1]:")


def test_unknown_resolution(planar_scenario_dict):
    d = planar_scenario_dict()
    d["nominal"]["inverse_kinematics"]["resolution"] = "max_stiffness"
    _expect_error(d, "unknown resolution 'max_stiffness'", "fixed_vertical_force",
                  "fixed_lengths", "min_tension_norm",
                  prefix="nominal.inverse_kinematics.resolution:")


def test_fixed_vertical_force_on_zero_cables(planar_scenario_dict):
    d = planar_scenario_dict()
    d["nominal"]["inverse_kinematics"]["cables"] = []
    _expect_error(d, "non-empty list of cable names", prefix="nominal.inverse_kinematics.cables:")


def test_duplicate_cable_name(planar_scenario_dict):
    d = planar_scenario_dict()
    d["robot"]["cables"][2]["name"] = "cable_1"
    _expect_error(d, "duplicate cable name 'cable_1'", prefix="robot.cables[2].name:")


def test_both_lengths_and_inverse_kinematics(planar_scenario_dict):
    d = planar_scenario_dict()
    d["nominal"]["lengths"] = [1.4, 1.4, 1.15, 1.15]
    _expect_error(d, "not both", prefix="nominal:")


@pytest.mark.parametrize("path, value, prefix", [
    (["robot", "planar"], "yes", "robot.planar: must be true or false"),
    (["robot", "planar"], 1, "robot.planar: must be true or false"),
    (["analysis", "certify"], "no", "analysis.certify: must be true or false"),
])
def test_non_boolean_flags(planar_scenario_dict, path, value, prefix):
    d = planar_scenario_dict()
    _set(d, path, value)
    _expect_error(d, prefix=prefix)


# -- scenario: not-a-number values --------------------------------------------------------------
@pytest.mark.parametrize("path, value, expected", [
    (["robot", "platform", "mass"], "1.0", "robot.platform.mass: must be a number, got '1.0'"),
    (["robot", "platform", "mass"], True, "robot.platform.mass: must be a number, got True"),
    (["robot", "platform", "mass"], None, "robot.platform.mass: must be a number, got None"),
    (["robot", "cables", 1, "diameter"], "6 mm", "robot.cables[1].diameter: must be a number"),
    (["nominal", "pose"], [0.0, "down", 0.0], "nominal.pose[1]: must be a number, got 'down'"),
    (["nominal", "pose"], "zero", "nominal.pose: must be a list of 3 numbers"),
    (["robot", "cables", 0, "diameter"], math.nan, "robot.cables[0].diameter: must be finite"),
    (["robot", "cables", 0, "young_modulus"], math.inf,
     "robot.cables[0].young_modulus: must be finite"),
    (["nominal", "pose"], [0.0, -math.inf, 0.0], "nominal.pose[1]: must be finite"),
    (["uncertainty", "young_modulus"], [4e6, math.nan],
     "uncertainty.young_modulus[1]: must be finite"),
    (["analysis", "alpha"], "small", "analysis.alpha: must be a number, got 'small'"),
    (["nominal", "inverse_kinematics", "value"], "-20 N",
     "nominal.inverse_kinematics.value: must be a number"),
])
def test_not_a_number(planar_scenario_dict, path, value, expected):
    d = planar_scenario_dict()
    _set(d, path, value)
    _expect_error(d, prefix=expected)


@pytest.mark.parametrize("old, new, expected", [
    ("diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e6}\n    - {name: cable_2",
     "diameter: .nan, linear_density: 0.2219, young_modulus: 5.0e6}\n    - {name: cable_2",
     "robot.cables[0].diameter: must be finite"),
    ("platform: {mass: 1.0}", "platform: {mass: .inf}", "robot.platform.mass: must be finite"),
    ("pose: [0.0, -0.2, 0.0]", "pose: [0.0, -.inf, 0.0]", "nominal.pose[1]: must be finite"),
    ("platform: {mass: 1.0}", "platform: {mass: one}",
     "robot.platform.mass: must be a number, got 'one'"),
    ("alpha: 1.0e-5", "alpha: '1.0e-5'", "analysis.alpha: must be a number"),
])
def test_not_a_number_in_yaml_text(write_scenario, config_dir, old, new, expected):
    text = (config_dir / "merlet2019_planar.yaml").read_text()
    assert old in text
    path = write_scenario(text.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value).startswith(expected), str(info.value)


# -- scenario: files and YAML -------------------------------------------------------------------
@pytest.mark.parametrize("text", ["robot: [1, 2\n", "a: b: c\n", "robot:\n\t- x\n",
                                  "{robot: {planar: true}\n"])
def test_bad_yaml_syntax(write_scenario, text):
    path = write_scenario(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: invalid YAML"), msg
    assert "line" in msg                     # the parser's position is kept
    assert "<unicode string>" not in msg and f'in "{path}", line' in msg, msg


def test_file_not_found(tmp_path):
    path = tmp_path / "nope" / "missing.yaml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith("cannot read scenario file"), msg
    assert str(path) in msg and "No such file" in msg


def test_directory_instead_of_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        load_scenario(tmp_path)


@pytest.mark.parametrize("text, kind", [("[1, 2]\n", "list"), ("42\n", "int"),
                                        ("just a string\n", "str"), ("", "NoneType"),
                                        ("null\n", "NoneType")])
def test_non_mapping_root(write_scenario, text, kind):
    with pytest.raises(ScenarioError) as info:
        load_scenario(write_scenario(text))
    assert str(info.value) == f"<root>: a scenario must be a mapping, got {kind}"


def test_non_mapping_root_dict_api():
    with pytest.raises(ScenarioError, match=r"^<root>: a scenario must be a mapping, got list"):
        scenario_from_dict([{"robot": {}}])


def test_parse_yaml_raises_yaml_errors_itself():
    import yaml
    with pytest.raises(yaml.YAMLError):
        parse_yaml("a: [1, 2")


@pytest.mark.parametrize("path, value, key_path", [
    (["nominal"], None, "nominal"),
    (["robot", "platform"], 5, "robot.platform"),
    (["robot", "platform"], None, "robot.platform"),
    (["robot", "cables", 1], None, "robot.cables[1]"),
    (["robot", "cables", 1], "cable_2", "robot.cables[1]"),
    (["robot"], None, "robot"),
    (["robot"], "abc", "robot"),
    (["uncertainty"], 5, "uncertainty"),
    (["uncertainty"], [0.01], "uncertainty"),
    (["analysis"], 5, "analysis"),
    (["nominal", "inverse_kinematics"], "fixed_lengths", "nominal.inverse_kinematics"),
])
def test_non_mapping_section(planar_scenario_dict, path, value, key_path):
    d = planar_scenario_dict()
    _set(d, path, value)
    try:
        scenario_from_dict(d)
    except ScenarioError as exc:
        assert str(exc).startswith(f"{key_path}: must be a mapping"), str(exc)
    else:
        pytest.fail("no ScenarioError")


# -- solvers: invalid input -----------------------------------------------------------------
@pytest.mark.parametrize("lengths, expected", [
    ([math.nan, 1.4, 1.15, 1.15], "lengths: contains NaN or infinity"),
    ([1.4, math.inf, 1.15, 1.15], "lengths: contains NaN or infinity"),
    ([1.4, 1.4, -math.inf, 1.15], "lengths: contains NaN or infinity"),
    ([-1.4, 1.4, 1.15, 1.15], "lengths[0]: must be positive"),
    ([1.4, 1.4, 1.15, 0.0], "lengths[3]: must be positive"),
    ([1.4, 1.4, 1.15], "lengths: expected 4 values, got 3"),
    ([1.4] * 5, "lengths: expected 4 values, got 5"),
    ([], "lengths: expected 4 values, got 0"),
])
def test_direct_kinematics_bad_lengths(planar, lengths, expected):
    s, _ = planar
    r = solve_direct_kinematics(s.robot, lengths)
    assert r.success is False
    assert r.status == "invalid_input"
    assert expected in r.message, r.message
    assert r.pose.size == 0


@pytest.mark.parametrize("kwargs, expected", [
    ({"young_moduli": [math.nan] * 4}, "young_moduli: contains NaN or infinity"),
    ({"young_moduli": [5e6, 5e6, -5e6, 5e6]}, "young_moduli[2]: must be positive"),
    ({"young_moduli": [5e6] * 3}, "young_moduli: expected 4 values, got 3"),
    ({"initial_pose": [0.0, -0.2]}, "initial_pose: expected 3 values, got 2"),
    ({"initial_pose": [0.0, math.nan, 0.0]}, "initial_pose: contains NaN or infinity"),
])
def test_direct_kinematics_bad_other_vectors(planar, kwargs, expected):
    s, nom = planar
    r = solve_direct_kinematics(s.robot, nom.lengths, **kwargs)
    assert (r.success, r.status) == (False, "invalid_input")
    assert expected in r.message, r.message


@pytest.mark.parametrize("pose, expected", [
    ([0.0, math.nan, 0.0], "pose: contains NaN or infinity"),
    ([math.inf, -0.2, 0.0], "pose: contains NaN or infinity"),
    ([0.0, -0.2], "pose: expected 3 values, got 2"),
    ([0.0] * 6, "pose: expected 3 values, got 6"),
])
def test_inverse_kinematics_bad_pose(planar, pose, expected):
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, pose, s.nominal.redundancy)
    assert (r.success, r.status) == (False, "invalid_input")
    assert expected in r.message, r.message


def test_inverse_kinematics_bad_moduli(planar):
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, s.nominal.pose, s.nominal.redundancy,
                                 young_moduli=[0.0, 5e6, 5e6, 5e6])
    assert (r.success, r.status) == (False, "invalid_input")
    assert "young_moduli[0]: must be positive" in r.message


def test_inverse_kinematics_unknown_cable(planar):
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, s.nominal.pose,
                                 Redundancy("fixed_vertical_force", ("cable_7",), (-20.0,)))
    assert (r.success, r.status) == (False, "invalid_input")
    assert "unknown cable name 'cable_7'" in r.message and "cable_1" in r.message


def test_inverse_kinematics_underdetermined(planar):
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, s.nominal.pose,
                                 Redundancy("fixed_vertical_force", (), ()))
    assert (r.success, r.status) == (False, "invalid_input")
    assert "underdetermined" in r.message and "1 redundant degree" in r.message


def test_spatial_inverse_kinematics_underdetermined(spatial):
    r = solve_inverse_kinematics(spatial.robot, spatial.nominal.pose,
                                 Redundancy("fixed_lengths", ("c1",), (1.83,)))
    assert (r.success, r.status) == (False, "invalid_input")
    assert "2 redundant degree(s)" in r.message and "underdetermined" in r.message


def test_solvers_do_not_raise_on_none_lengths(planar):
    s, _ = planar
    r = solve_direct_kinematics(s.robot, None)
    assert (r.success, r.status) == (False, "invalid_input")


# -- solvers: infeasible configurations -----------------------------------------------------
def test_inverse_kinematics_vertical_cable(planar):
    # x = 0.75: B of cable_2 and cable_3 is straight below/above its winch
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, [0.75, -0.2, 0.0], s.nominal.redundancy)
    assert (r.success, r.status) == (False, "vertical")
    assert "cable_2" in r.message and "cable_3" in r.message
    assert "cable_1" not in r.message


@pytest.mark.parametrize("pose", [[5.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
def test_inverse_kinematics_pose_outside_frame(planar, pose):
    # right of every winch no cable pulls to the right; above every winch no cable lifts
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, pose, s.nominal.redundancy)
    assert r.success is False
    assert r.status == "inconsistent"
    assert "no solution" in r.message and "fixed_vertical_force" in r.message


@pytest.mark.parametrize("fz", [-1.0, 0.0])
def test_inverse_kinematics_lower_cables_would_push(planar, fz):
    # with (almost) no vertical force on the upper cables the lower cables would have to
    # push the platform up: no taut solution
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, s.nominal.pose,
                                 Redundancy("fixed_vertical_force", ("cable_1", "cable_2"),
                                            (fz, fz)))
    assert r.success is False
    assert r.status in ("inconsistent", "slack")
    assert r.message and r.message != "converged"


def test_inverse_kinematics_singular_resolution(spatial):
    # fixing the two upper cables c1, c2 of the symmetric spatial robot leaves the IK
    # undetermined: rank-deficient Jacobian
    names = spatial.robot.cable_names
    r = solve_inverse_kinematics(spatial.robot, spatial.nominal.pose,
                                 Redundancy("fixed_lengths", names[:2], (1.6, 1.6)))
    assert (r.success, r.status) == (False, "singular")
    assert "rank 23 < 24" in r.message and "does not determine the IK" in r.message


def test_direct_kinematics_zero_initial_forces(planar):
    s, nom = planar
    r = solve_direct_kinematics(s.robot, nom.lengths, initial_pose=s.nominal.pose,
                                initial_forces=(np.zeros(4), np.zeros(4)))
    assert (r.success, r.status) == (False, "invalid_input")
    assert "initial_forces fx[0]: must be positive" in r.message


def test_direct_kinematics_iteration_limit(planar):
    s, nom = planar
    r = solve_direct_kinematics(s.robot, nom.lengths * 1.2, max_iter=1)
    assert (r.success, r.status) == (False, "max_iterations")
    assert "no convergence in 1 iterations" in r.message


def test_direct_kinematics_long_cables_hang(planar):
    # rest lengths far too long do not go slack in the elastic catenary model: the cables
    # sag and the platform hangs below the frame, every cable still taut (fx > 0)
    s, nom = planar
    r = solve_direct_kinematics(s.robot, nom.lengths * 2.0)
    assert r.success, r.message
    assert r.pose[1] < -1.0                            # below the lower winches
    assert np.all(r.fx > 0)
    r2 = solve_direct_kinematics(s.robot, nom.lengths)
    assert r2.success and r2.pose[1] == pytest.approx(-0.2, abs=1e-9)


def test_min_tension_norm_respects_min_tension(planar):
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, s.nominal.pose,
                                 Redundancy("min_tension_norm", min_tension=25.0))
    assert r.success, r.message
    assert np.all(r.tau_b >= 25.0 - 1e-6)
    assert np.any(r.tau_b <= 25.0 + 1e-3)            # the bound is active at the optimum


@pytest.mark.parametrize("pose, min_tension", [([5.0, 0.0, 0.0], 1.0), ([0.0, 3.0, 0.0], 1.0),
                                               ([0.0, -0.2, 0.0], math.nan)])
def test_min_tension_norm_unreachable_pose_fails_cleanly(planar, pose, min_tension):
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, pose,
                                 Redundancy("min_tension_norm", min_tension=min_tension))
    assert r.success is False
    assert r.status in ("inconsistent", "invalid_input", "max_iterations")


@pytest.mark.parametrize("forces", [(np.ones(3), np.ones(3)), np.ones(8),
                                    (np.full(4, np.nan), np.full(4, -10.0))])
def test_direct_kinematics_bad_initial_forces(planar, forces):
    s, nom = planar
    r = solve_direct_kinematics(s.robot, nom.lengths, initial_forces=forces)
    assert (r.success, r.status) == (False, "invalid_input")
    assert "initial_forces" in r.message


@pytest.mark.parametrize("which", ["dk", "ik"])
def test_solvers_non_numeric_input(planar, which):
    s, _ = planar
    if which == "dk":
        r = solve_direct_kinematics(s.robot, ["a", "b", "c", "d"])
    else:
        r = solve_inverse_kinematics(s.robot, "abc", s.nominal.redundancy)
    assert (r.success, r.status) == (False, "invalid_input")


@pytest.mark.parametrize("red", [
    Redundancy("bogus", ("cable_1",), (1.0,)),
    Redundancy("fixed_vertical_force", ("cable_1", "cable_2"), (-20.0,)),
    Redundancy("fixed_vertical_force", ("cable_1", "cable_2"), (math.nan, math.nan)),
    Redundancy("fixed_lengths", ("cable_1",), (-1.0,)),
], ids=["unknown_kind", "values_length", "nan_values", "negative_length"])
def test_inverse_kinematics_unvalidated_redundancy(planar, red):
    s, _ = planar
    r = solve_inverse_kinematics(s.robot, s.nominal.pose, red)
    assert (r.success, r.status) == (False, "invalid_input")


# -- analysis: failures are reports -----------------------------------------------------------
def test_analyze_bad_alpha(planar):
    s, nom = planar
    for alpha in (-1.0, 0.0, math.nan, math.inf):
        rep = analyze(s.robot, s.uncertainty, pose=s.nominal.pose,
                      redundancy=s.nominal.redundancy, alpha=alpha)
        assert (rep.success, rep.status) == (False, "failed")
        assert "alpha must be a positive number" in rep.message


def test_analyze_bad_lengths(planar):
    s, _ = planar
    rep = analyze(s.robot, s.uncertainty, lengths=[1.4, math.nan, 1.15, 1.15])
    assert (rep.success, rep.status) == (False, "failed")
    assert rep.message.startswith("nominal state:")
    assert "lengths: contains NaN or infinity" in rep.message
    assert rep.dof_names == ["x", "z", "theta"] and rep.lower == []


def test_analyze_without_nominal_state(planar):
    s, _ = planar
    rep = analyze(s.robot, s.uncertainty, pose=s.nominal.pose)
    assert (rep.success, rep.status) == (False, "failed")
    assert "give rest lengths, or a pose with an IK redundancy resolution" in rep.message


def test_analyze_unreachable_pose(planar):
    s, _ = planar
    rep = analyze(s.robot, s.uncertainty, pose=[5.0, 0.0, 0.0],
                  redundancy=s.nominal.redundancy)
    assert (rep.success, rep.status) == (False, "failed")
    assert rep.message.startswith("nominal state:") and "no solution" in rep.message
    assert rep.tensions is None and rep.certified is False


def test_warm_started_direct_kinematics_matches_the_cold_start_and_falls_back(planar):
    """DK from the previous pose (the node's warm start) gives the cold start's solution;
    a start from which Newton fails, or one that converges far from where it started
    (here: the platform flipped by pi), falls back to the straight-cable guess."""
    from cdpr_accuracy.analysis import nominal_state

    s, nom = planar
    lengths = nom.lengths * 1.001
    cold = nominal_state(s.robot, lengths=lengths)
    warm = nominal_state(s.robot, pose=nom.pose, lengths=lengths)
    assert cold.success and warm.success
    np.testing.assert_allclose(warm.y, cold.y, rtol=1e-9, atol=1e-9)
    for start in ([50.0, 50.0, 3.0], [0.0, -0.2, 2.0]):
        alone = solve_direct_kinematics(s.robot, lengths, initial_pose=np.array(start))
        # the start on its own fails, or lands far away (theta = pi)
        assert not alone.success or abs(alone.pose[2]) > 1.0, alone.pose
        got = nominal_state(s.robot, pose=np.array(start), lengths=lengths)
        assert got.success
        np.testing.assert_allclose(got.y, cold.y, rtol=1e-9, atol=1e-9)
    bad = nominal_state(s.robot, pose=np.array([np.nan, 0.0, 0.0]), lengths=lengths)
    assert not bad.success and bad.status == "invalid_input"

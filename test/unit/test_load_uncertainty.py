"""Uncertain load: the platform's mass and the external force and moment (docs/method.md §5).

The scenario contract (names, code order, errors naming the key), the residual's
affine dependence on the wrench (finite differences, interval enclosures), the sign
conventions against the independent statics, and the certified bounds against
independent solutions of the branch (at least 300 per case; the examples that reach
the check are counted).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from certified_checks import assert_inside
from independent_statics import Independent, branch_samples, embed_planar, sample_points
from scenario_variants import planar

from cdpr_accuracy.analysis import analyze_scenario
from cdpr_accuracy.certify.interval import IntervalArray as IA
from cdpr_accuracy.certify.interval_residual import IntervalResidual
from cdpr_accuracy.certify.parameter_boxes import q_columns, wrench_box
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.scenario import ScenarioError, parse_yaml, scenario_from_dict

CONFIG = Path(__file__).resolve().parents[2] / "config"


# -- the scenario contract -------------------------------------------------------------
def test_load_parameters_are_named_in_code_order():
    sc = scenario_from_dict(planar({"length_tolerance": 0.001, "mass": [0.9, 1.1],
                                    "external_force": [[-1.0, 1.0], [-2.0, 0.0]],
                                    "external_moment": [[-0.1, 0.1]]}))
    names = sc.uncertainty.parameter_names(sc.robot)
    assert names == ([f"E_cable_{i}" for i in range(1, 5)] + [f"L0_cable_{i}" for i in range(1, 5)]
                     + ["mass", "Fx_ext", "Fz_ext", "My_ext"])
    assert sc.uncertainty.n_parameters == 12
    # the nominal state: the robot's mass, the midpoints of the force and moment ranges
    np.testing.assert_array_equal(sc.robot.external_wrench, [0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    assert sc.robot.mass == 1.0


def test_spatial_load_names_and_a_certain_component(spatial_dict):
    d = spatial_dict()
    d["uncertainty"] = {"mass": [40.0, 60.0],
                        "external_force": [[-1.0, 1.0], [3.0, 3.0], [-2.0, 0.0]],
                        "external_moment": [[0.0, 0.0], [-0.1, 0.1], [0.0, 0.5]]}
    mass = d["robot"]["platform"]["mass"]
    d["uncertainty"]["mass"] = [0.9 * mass, 1.1 * mass]
    sc = scenario_from_dict(d)
    # a zero-width range is certain: not a parameter, but part of the nominal wrench
    assert sc.uncertainty.parameter_names(sc.robot) == ["mass", "Fx_ext", "Fz_ext", "My_ext",
                                                        "Mz_ext"]
    np.testing.assert_array_equal(sc.robot.external_wrench, [0.0, 3.0, -1.0, 0.0, 0.0, 0.25])


@pytest.mark.parametrize("unc, message", [
    ({"mass": [1.1, 0.9]}, "uncertainty.mass: lower bound 1.1 > upper bound 0.9"),
    ({"mass": [-1.0, 1.1]}, "uncertainty.mass: lower bound must be positive"),
    ({"mass": [1.1, 1.2]}, "uncertainty.mass: the range [1.1, 1.2] kg must hold"),
    ({"mass": [0.9]}, "uncertainty.mass: must have 2 components"),
    ({"mass": [0.9, float("nan")]}, "uncertainty.mass[1]: must be finite"),
    ({"external_force": [[-1.0, 1.0]]}, "uncertainty.external_force: must be a list of 2"),
    ({"external_force": [[1.0, -1.0], [0.0, 0.0]]},
     "uncertainty.external_force[0]: lower bound 1.0 > upper bound -1.0"),
    ({"external_force": [[0.0, 0.0], [0.0, "a"]]}, "uncertainty.external_force[1][1]: must be a"),
    ({"external_moment": [[-0.1, 0.1], [0.0, 0.0], [0.0, 0.0]]},
     "uncertainty.external_moment: must be a list of 1"),
    ({"external_moment": [[float("inf"), 0.1]]}, "uncertainty.external_moment[0][0]: must be"),
    ({"anchor_tolerance": -0.001}, "uncertainty.anchor_tolerance: must be >= 0"),
    ({"anchor_tolerance": [[0.001, 0.0]] * 3},
     "uncertainty.anchor_tolerance: per-cable list must have 4 entries"),
    ({"attachment_tolerance": [[0.001, 0.0, 0.0]] * 4},
     "uncertainty.attachment_tolerance[0]: must have 2 components"),
    ({"center_of_mass_tolerance": [0.001, float("nan")]},
     "uncertainty.center_of_mass_tolerance[1]: must be finite"),
    ({"center_of_mass_tolerance": [0.001, 0.0, 0.0]},
     "uncertainty.center_of_mass_tolerance: must have 2 components"),
])
def test_bad_load_values_name_the_key(unc, message):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(planar(unc))
    assert message in str(err.value)


def test_zero_geometry_tolerances_mean_certain():
    sc = scenario_from_dict(planar({"anchor_tolerance": 0.0,
                                    "attachment_tolerance": [[0.0, 0.0]] * 4,
                                    "center_of_mass_tolerance": [0.0, 0.0]}))
    assert sc.uncertainty.parameter_names(sc.robot) == [f"E_cable_{i}" for i in range(1, 5)]


def test_length_boxes_with_an_uncertain_load_are_refused():
    d = parse_yaml((CONFIG / "merlet2019_planar_length_box.yaml").read_text())
    d["uncertainty"]["mass"] = [0.9, 1.1]
    with pytest.raises(ScenarioError, match="nominal.lengths_box: not available with an "
                                            "uncertain load or geometry"):
        scenario_from_dict(d)
    del d["uncertainty"]["mass"]
    d["uncertainty"]["anchor_tolerance"] = 0.001
    with pytest.raises(ScenarioError, match="uncertain load or geometry"):
        scenario_from_dict(d)


# -- the residual ----------------------------------------------------------------------------
def _space(unc: dict) -> tuple[ParameterSpace, np.ndarray]:
    from cdpr_accuracy.analysis import nominal_state

    sc = scenario_from_dict(planar(unc))
    nom = nominal_state(sc.robot, sc.nominal.pose, sc.nominal.lengths, sc.nominal.redundancy)
    assert nom.success, nom.message
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    y = np.concatenate([nom.pose, nom.fx, nom.fz])
    return space, y


LOAD = {"mass": [0.9, 1.1], "external_force": [[-1.0, 1.0], [-2.0, 0.0]],
        "external_moment": [[-0.1, 0.1]]}


@pytest.mark.parametrize("compiled", [True, False])
def test_the_residual_is_affine_in_the_load_with_the_load_columns(compiled):
    space, y = _space(LOAD)
    res = Residual(space.robot, compiled=compiled)
    rng = np.random.default_rng(3)
    p = sample_points(space.lower, space.upper, 20, rng)
    l0, e = space.cable_parameters(p)
    ys = np.repeat(y[None], len(p), 0)
    h = res.evaluate(ys, l0, e, wrench=space.wrench(p)).h
    h0 = res.evaluate(ys, l0, e, wrench=np.zeros((len(p), 6))).h
    # the load adds (Fx, Fz - (m - m_n) g, My) to the equilibrium rows, nothing elsewhere
    names = space.names
    col = {k: p[:, names.index(k)] for k in ("mass", "Fx_ext", "Fz_ext", "My_ext")}
    g = space.robot.gravity
    added = np.stack([col["Fx_ext"], col["Fz_ext"] - (col["mass"] - 1.0) * g, col["My_ext"]], 1)
    n = space.robot.n_cables
    np.testing.assert_array_equal(h[:, :2 * n], h0[:, :2 * n])
    np.testing.assert_allclose(h[:, 2 * n:] - h0[:, 2 * n:], added, rtol=0, atol=1e-12)
    cols = space.load_columns()
    nom = space.nominal_vector()
    # and without the wrench the equilibrium rows hold the robot's weight only
    d = res.evaluate(ys, l0, e).h - h0                 # the robot's external wrench
    np.testing.assert_allclose(d[:, -3:], np.tile([0.0, -1.0, 0.0], (len(p), 1)), atol=1e-15)
    # finite differences of H in each load parameter agree with the load columns
    for j in space.load_indices:
        dp = np.zeros(space.m)
        dp[j] = 1e-3
        hp = res.evaluate(y[None], *space.cable_parameters(nom + dp),
                          wrench=space.wrench(nom + dp)).h[0]
        hm = res.evaluate(y[None], *space.cable_parameters(nom - dp),
                          wrench=space.wrench(nom - dp)).h[0]
        np.testing.assert_allclose((hp - hm) / 2e-3, cols[:, j], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("compiled", [True, False])
def test_the_interval_residual_encloses_the_load(compiled):
    space, y = _space(LOAD)
    res = Residual(space.robot, compiled=compiled)
    ires = IntervalResidual(space.robot, compiled=compiled)
    rng = np.random.default_rng(4)
    lo, hi = space.lower, space.upper
    q = IA(lo[None], hi[None])
    # the q box of the load parameters is the parameter box itself (moduli aside)
    wb = wrench_box(space, q)
    l0, e = space.cable_parameters(space.nominal_vector())
    ev = ires.evaluate(IA(y[None]), IA(l0), IA(e), wrench=wb)
    pts = sample_points(lo, hi, 200, rng, vertices=False)
    pts[:, :4] = space.nominal_vector()[:4]                     # moduli at the nominal
    got = res.evaluate(np.repeat(y[None], len(pts), 0), *space.cable_parameters(pts),
                       wrench=space.wrench(pts)).h
    assert np.all(ev.h.lo <= got) and np.all(got <= ev.h.hi)
    # the columns of the load parameters are exact (point intervals)
    jq = q_columns(space, ev.jac_l0, ev.jac_k)
    cols = space.load_columns()
    for j in space.load_indices:
        np.testing.assert_array_equal(jq.lo[0, :, j], cols[:, j])
        np.testing.assert_array_equal(jq.hi[0, :, j], cols[:, j])


def test_the_load_signs_agree_with_the_independent_statics(spatial_dict):
    """The library's DK solution under a load satisfies the independent equations
    (virtual work of the weight, the force at C and the moment), planar and spatial."""
    from cdpr_accuracy.analysis import nominal_state

    cases = [planar({"mass": [0.9, 1.3], "external_force": [[0.4, 0.6], [-1.5, -1.0]],
                     "external_moment": [[0.05, 0.07]]})]
    # an asymmetric load: one vertical force fixes the redundancy of the four cables
    cases[0]["nominal"]["inverse_kinematics"]["cables"] = ["cable_1"]
    d = spatial_dict()
    m = d["robot"]["platform"]["mass"]
    d["uncertainty"] = {"mass": [m, 1.2 * m], "external_force": [[1.0, 2.0], [-2.0, -1.0],
                                                                 [3.0, 4.0]],
                        "external_moment": [[0.1, 0.2], [-0.3, -0.2], [0.2, 0.4]]}
    cases.append(d)
    checked = 0
    for case in cases:
        sc = scenario_from_dict(case)
        assert np.any(sc.robot.external_wrench != 0.0)
        nom = nominal_state(sc.robot, sc.nominal.pose, sc.nominal.lengths,
                            sc.nominal.redundancy)
        assert nom.success, nom.message
        robot = sc.robot
        ind = Independent(robot)
        pose = embed_planar(nom.pose) if robot.planar else np.asarray(nom.pose)
        e = np.asarray(robot.young_moduli) * np.array([c.area for c in robot.cables])
        r = ind.equations(pose, np.asarray(nom.fx), np.asarray(nom.fz), np.asarray(nom.lengths), e)
        assert np.max(np.abs(r)) < 1e-9, r
        # and the same pose does not balance the platform without the wrench
        r0 = ind.equations(pose, np.asarray(nom.fx), np.asarray(nom.fz), np.asarray(nom.lengths),
                           e, load=(robot.mass, np.zeros(3), np.zeros(3)))
        assert np.max(np.abs(r0)) > 1e-4
        checked += 1
    assert checked == 2


# -- certified bounds against independent solutions -------------------------------------
SOUND_CASES = {
    "mass": {"young_modulus": [5.0e6, 5.0e6], "mass": [0.9, 1.1]},
    "mass_force_moment": {"young_modulus": [5.0e6, 5.0e6], "mass": [0.9, 1.1],
                          "external_force": [[-0.2, 0.2], [-0.5, 0.0]],
                          "external_moment": [[-0.01, 0.01]]},
    "moduli_and_mass": {"young_modulus": [4.5e6, 5.0e6], "mass": [0.95, 1.05]},
}


@pytest.mark.parametrize("case", sorted(SOUND_CASES))
def test_certified_load_bounds_hold_independent_solutions(case):
    sc = scenario_from_dict(planar(SOUND_CASES[case]))
    rep = analyze_scenario(sc)
    assert rep.success and rep.certified, rep.message
    # 300 samples per shipped config below; 100 (and the vertices) per variant here
    err, tau_a, tau_b = branch_samples(sc.robot, sc.uncertainty, rep, 100,
                                       np.random.default_rng(11), vertices=True)
    assert len(err) >= 100
    assert_inside(rep, err, tau_a, tau_b, slack=1e-9)
    # the load moves the platform: the bounds are not those of the certain load
    assert max(rep.upper[1] - rep.lower[1], 0.0) > 1e-4


@pytest.mark.parametrize("config", ["merlet2019_planar_load.yaml", "cogiro_load.yaml"])
def test_shipped_load_configs_hold_300_independent_solutions(config):
    from cdpr_accuracy.model.scenario import load_scenario

    sc = load_scenario(CONFIG / config)
    rep = analyze_scenario(sc)
    assert rep.success and rep.certified, rep.message
    assert {"mass", "Fx_ext", "Fz_ext"} <= set(rep.parameter_names)
    err, tau_a, tau_b = branch_samples(sc.robot, sc.uncertainty, rep, 300,
                                       np.random.default_rng(17), vertices=False)
    assert len(err) == 300          # every sample reached the check (or the test failed)
    assert_inside(rep, err, tau_a, tau_b, slack=1e-9, rel=1e-12)


def test_a_certificate_blind_to_the_load_is_caught_by_the_samples(monkeypatch):
    """Weakened on purpose: the load parameters' columns dH/dq are taken as zero (the
    enclosures and sensitivities then describe a branch that the load does not move).
    The analysis still calls its bounds certified, and the independent solutions leave
    them: the soundness check above fails on such a certificate.
    """
    real = ParameterSpace.load_columns
    monkeypatch.setattr(ParameterSpace, "load_columns", lambda self: 0.0 * real(self))
    sc = scenario_from_dict(planar(SOUND_CASES["mass_force_moment"], {"max_time": 30}))
    rep = analyze_scenario(sc)
    assert rep.certified, rep.message
    monkeypatch.undo()
    err, tau_a, tau_b = branch_samples(sc.robot, sc.uncertainty, rep, 60,
                                       np.random.default_rng(2), vertices=True)
    with pytest.raises(AssertionError):
        assert_inside(rep, err, tau_a, tau_b, slack=1e-9)


def test_the_shrunk_box_keeps_the_load_and_the_geometry():
    """The box shrunk around the nominal state (after step 1 fails) shrinks every range,
    the load's and the geometry's too, instead of dropping them."""
    from cdpr_accuracy.analysis import _shrunk

    sc = scenario_from_dict(planar({"mass": [0.9, 1.1],
                                    "external_force": [[-1.0, 1.0], [-2.0, 0.0]],
                                    "external_moment": [[0.0, 0.2]],
                                    "anchor_tolerance": 0.002,
                                    "center_of_mass_tolerance": [0.004, 0.0]}))
    u = _shrunk(sc.uncertainty, sc.robot, sc.uncertainty.young_modulus_bounds, 0.5)
    assert u.parameter_names(sc.robot) == sc.uncertainty.parameter_names(sc.robot)
    np.testing.assert_allclose(u.mass_bounds, [0.95, 1.05])
    np.testing.assert_allclose(u.external_force[[0, 2]], [[-0.5, 0.5], [-1.5, -0.5]])
    np.testing.assert_allclose(u.external_moment[1], [0.05, 0.15])
    np.testing.assert_allclose(u.anchor_tolerance[:, [0, 2]], 0.001)
    np.testing.assert_allclose(u.center_of_mass_tolerance, [0.002, 0.0, 0.0])
    np.testing.assert_array_equal(u.nominal_wrench(), sc.uncertainty.nominal_wrench())

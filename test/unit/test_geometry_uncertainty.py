"""Uncertain geometry: anchors A, attachments B and the centre of mass (docs/method.md §5).

The scenario contract (names, code order E, L0, A, B, mass, G, F, M), the residual's
geometry Jacobians against finite differences, the step-1 values at the vertices
against the independent statics, and the honest status of step 2: the interval model
has no geometry terms yet, so every side is reported not certified, and the proofs
refuse geometry parameters.
"""

from __future__ import annotations

import numpy as np
import pytest
from independent_statics import branch_samples, branch_solutions
from scenario_variants import planar

from cdpr_accuracy.analysis import analyze_scenario, nominal_state
from cdpr_accuracy.certify.enclosure import enclose_branch
from cdpr_accuracy.certify.point_proofs import prove_points
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.scenario import scenario_from_dict
from cdpr_accuracy.report import Status


def test_every_source_in_code_order_planar():
    sc = scenario_from_dict(planar({
        "length_tolerance": 0.001, "anchor_tolerance": [[0.001, 0.0], [0.0, 0.002],
                                                        [0.0, 0.0], [0.0, 0.0]],
        "attachment_tolerance": 0.0005, "mass": [0.9, 1.1],
        "center_of_mass_tolerance": [0.0, 0.004], "external_force": [[-1.0, 1.0], [0.0, 0.0]],
        "external_moment": [[-0.1, 0.1]]}))
    names = sc.uncertainty.parameter_names(sc.robot)
    cables = [f"cable_{i}" for i in range(1, 5)]
    assert names == ([f"E_{c}" for c in cables] + [f"L0_{c}" for c in cables]
                     + ["Ax_cable_1", "Az_cable_2"]
                     + [f"B{a}_{c}" for c in cables for a in "xz"]
                     + ["mass", "Gz", "Fx_ext", "My_ext"])
    assert sc.uncertainty.n_parameters == len(names)
    space = ParameterSpace(sc.robot, sc.uncertainty, np.full(4, 1.3), sc.robot.young_moduli)
    assert space.names == names
    # the nominal point: the robot's anchors and attachments, a centred mass
    nom = space.nominal_vector()
    j = names.index("Az_cable_2")
    assert nom[j] == sc.robot.anchors[1, 2] and space.lower[j] == nom[j] - 0.002
    assert nom[names.index("Gz")] == 0.0


def test_spatial_geometry_names(spatial_dict):
    d = spatial_dict()
    d["uncertainty"] = {"anchor_tolerance": 0.002, "center_of_mass_tolerance": [0.0, 0.001, 0.0]}
    sc = scenario_from_dict(d)
    names = sc.uncertainty.parameter_names(sc.robot)
    n = sc.robot.n_cables
    assert names[:3] == [f"A{c}_{sc.robot.cable_names[0]}" for c in "xyz"]
    assert len(names) == 3 * n + 1 and names[-1] == "Gy"


def _eval(res, y, space, p, **kw):
    l0, e = space.cable_parameters(p)
    return res.evaluate(y[None], l0, e, **space.residual_inputs(p), **kw)


@pytest.mark.parametrize("case", ["planar", "spatial"])
def test_geometry_columns_match_finite_differences(case, spatial_dict):
    if case == "planar":
        d = planar({"young_modulus": [5.0e6, 5.0e6], "anchor_tolerance": 0.01,
                    "attachment_tolerance": 0.01, "center_of_mass_tolerance": 0.01,
                    "mass": [0.9, 1.1]})
    else:
        d = spatial_dict()
        m = d["robot"]["platform"]["mass"]
        d["uncertainty"] = {"anchor_tolerance": 0.01, "attachment_tolerance": 0.01,
                            "center_of_mass_tolerance": 0.01, "mass": [0.9 * m, 1.1 * m]}
        d["nominal"]["pose"] = [0.0, 0.0, -0.1, 0.03, -0.02, 0.01]
    sc = scenario_from_dict(d)
    nom = nominal_state(sc.robot, sc.nominal.pose, sc.nominal.lengths, sc.nominal.redundancy)
    assert nom.success, nom.message
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    res = Residual(sc.robot, compiled=False)
    rng = np.random.default_rng(5)
    p = space.lower + rng.uniform(size=space.m) * (space.upper - space.lower)
    y = nom.y + 1e-3 * rng.standard_normal(nom.y.shape) * (1.0 + np.abs(nom.y))
    ev = _eval(res, y, space, p[None], parameter_jacobian=True, geometry_jacobian=True)
    checked = 0
    for j, par in enumerate(space.parameters):
        dp = np.zeros(space.m)
        dp[j] = 1e-6
        fd = (_eval(res, y, space, (p + dp)[None]).h[0]
              - _eval(res, y, space, (p - dp)[None]).h[0]) / 2e-6
        if par.kind == "mass":       # the constant column and the moment of the offset
            col = space.load_columns()[:, j] + ev.jac_m[0]
        elif par.kind == "G":
            col = ev.jac_g[0, :, par.component]
        else:
            col = (ev.jac_a if par.kind == "A" else ev.jac_b)[0, :, par.cable, par.component]
        np.testing.assert_allclose(col, fd, rtol=1e-6, atol=1e-6 * (1 + np.abs(fd).max()))
        checked += 1
    assert checked == space.m
    # the pose Jacobian with a centre-of-mass offset, against finite differences
    jac = ev.dh_dy()[0]
    for k in range(space.robot.dof):
        dy = np.zeros_like(y)
        dy[k] = 1e-6
        fd = (_eval(res, y + dy, space, p[None]).h[0] - _eval(res, y - dy, space, p[None]).h[0])
        np.testing.assert_allclose(jac[:, k], fd / 2e-6, rtol=1e-6,
                                   atol=1e-6 * (1 + np.abs(fd / 2e-6).max()))


def test_the_compiled_residual_agrees_at_the_robot_geometry():
    sc = scenario_from_dict(planar({"anchor_tolerance": 0.001}))
    nom = nominal_state(sc.robot, sc.nominal.pose, sc.nominal.lengths, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    p = space.nominal_vector()[None]
    a = _eval(Residual(sc.robot, compiled=True), nom.y, space, p).h
    b = Residual(sc.robot, compiled=True).evaluate(nom.y[None], *space.cable_parameters(p)).h
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)


@pytest.mark.parametrize("case", ["planar", "spatial"])
def test_step1_vertices_agree_with_the_independent_statics(case, spatial_dict):
    if case == "planar":
        d = planar({"young_modulus": [5.0e6, 5.0e6], "anchor_tolerance": [[0.002, 0.001]] * 4,
                    "attachment_tolerance": [[0.001, 0.0]] * 4,
                    "center_of_mass_tolerance": [0.003, 0.0], "mass": [0.95, 1.05]},
                   {"certify": False})
    else:
        d = spatial_dict()
        d["uncertainty"] = {"anchor_tolerance": [[0.002, 0.0, 0.0]] + [[0.0] * 3] * 7,
                            "attachment_tolerance": [[0.0, 0.001, 0.0]] + [[0.0] * 3] * 7,
                            "center_of_mass_tolerance": [0.0, 0.0, 0.002]}
        d["analysis"] = {"certify": False}
    sc = scenario_from_dict(d)
    rep = analyze_scenario(sc)
    assert rep.success and rep.status == Status.ESTIMATE, rep.message
    space = ParameterSpace(sc.robot, sc.uncertainty, np.asarray(rep.lengths),
                           sc.robot.young_moduli)
    codes = [pc for pc in rep.per_code if pc.solved]
    rng = np.random.default_rng(1)
    pick = rng.choice(len(codes), size=min(12, len(codes)), replace=False)
    ints = [sum(1 << j for j, sg in enumerate(codes[k].code) if sg > 0) for k in pick]
    ps = space.values_at_codes(ints)
    err, tau_a, tau_b = branch_solutions(sc.robot, rep, ps)
    for row, k in enumerate(pick):
        np.testing.assert_allclose(codes[k].error, err[row], rtol=0, atol=1e-9)
        np.testing.assert_allclose(codes[k].winch, tau_a[row], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(codes[k].platform, tau_b[row], rtol=1e-9, atol=1e-9)
    assert len(pick) >= min(12, len(codes)) > 0


def test_spatial_geometry_certified_and_sound(spatial_dict):
    """A spatial robot with uncertain anchors, an attachment and the centre of mass with
    the mass: every side certified, and 300 independent solutions inside the bounds."""
    from certified_checks import assert_inside

    d = spatial_dict()
    m = d["robot"]["platform"]["mass"]
    d["uncertainty"] = {"anchor_tolerance": [[0.001, 0.001, 0.0], [0.0, 0.0, 0.001]]
                        + [[0.0] * 3] * 6,
                        "attachment_tolerance": [[0.0] * 3] * 4 + [[0.0005, 0.0, 0.0005]]
                        + [[0.0] * 3] * 3,
                        "center_of_mass_tolerance": [0.0, 0.002, 0.0], "mass": [0.95 * m, 1.05 * m]}
    d["analysis"] = {"certify": True, "alpha": 1e-5}
    sc = scenario_from_dict(d)
    rep = analyze_scenario(sc)
    assert rep.success and rep.certified, rep.message
    assert len(rep.parameter_names) == 7
    err, tau_a, tau_b = branch_samples(sc.robot, sc.uncertainty, rep, 300,
                                       np.random.default_rng(29), vertices=False)
    assert len(err) == 300
    assert_inside(rep, err, tau_a, tau_b, slack=1e-9, rel=1e-12)
    # the proofs take the geometry of each box: point proofs and the enclosure of a
    # small box hold
    space = ParameterSpace(sc.robot, sc.uncertainty, np.asarray(rep.lengths),
                           sc.robot.young_moduli)
    nom = nominal_state(sc.robot, lengths=rep.lengths)
    assert prove_points(space, nom.y[None], space.nominal_vector()[None]).ok.all()
    mid = space.nominal_vector()
    small = 0.05 * (space.upper - space.lower)
    enc = enclose_branch(space, nom.y[None], (mid - small)[None], (mid + small)[None])
    assert enc.ok.all()


PLANAR_GEOMETRY = {
    "anchors": {"young_modulus": [5.0e6, 5.0e6], "anchor_tolerance": 0.001},
    "attachments": {"young_modulus": [5.0e6, 5.0e6], "attachment_tolerance": 0.001},
    "com_and_mass": {"young_modulus": [5.0e6, 5.0e6], "center_of_mass_tolerance": 0.005,
                     "mass": [0.9, 1.1]},
    "moduli_anchors_attachments": {"young_modulus": [4.5e6, 5.0e6],
                                   "anchor_tolerance": [[0.001, 0.001], [0.001, 0.0],
                                                        [0.0, 0.0], [0.0, 0.001]],
                                   "attachment_tolerance": [[0.0, 0.0005]] * 4},
}


@pytest.mark.parametrize("case", sorted(PLANAR_GEOMETRY))
def test_planar_geometry_certified_and_sound(case):
    from certified_checks import assert_inside

    sc = scenario_from_dict(planar(PLANAR_GEOMETRY[case]))
    rep = analyze_scenario(sc)
    assert rep.success and rep.certified, rep.message
    # 300 samples on the spatial case above, 100 on each planar variant
    err, tau_a, tau_b = branch_samples(sc.robot, sc.uncertainty, rep, 100,
                                       np.random.default_rng(23), vertices=False)
    assert len(err) == 100
    assert_inside(rep, err, tau_a, tau_b, slack=1e-9)
    assert max(u - lo for u, lo in zip(rep.upper, rep.lower, strict=True)) > 1e-5


def test_a_planar_certificate_blind_to_the_attachments_is_caught(monkeypatch):
    """Weakened on purpose: the columns dH/db of the attachments are taken as zero in
    the enclosures (float and interval); the analysis then calls its bounds certified,
    and the independent solutions leave them."""
    from certified_checks import assert_inside

    import cdpr_accuracy.certify.enclosure as enclosure_module
    from cdpr_accuracy.certify import parameter_boxes

    def blind(space, jac_l0, jac_k, ev=None):
        out = parameter_boxes.q_columns(space, jac_l0, jac_k, ev)
        cols = [j for j, par in enumerate(space.parameters) if par.kind == "B"]
        if isinstance(out, np.ndarray):
            out = out.copy()
            out[..., cols] = 0.0
            return out
        lo, hi = out.lo.copy(), out.hi.copy()
        lo[..., cols] = hi[..., cols] = 0.0
        return type(out)(lo, hi)

    monkeypatch.setattr(enclosure_module, "q_columns", blind)
    sc = scenario_from_dict(planar(PLANAR_GEOMETRY["attachments"], {"max_time": 20}))
    rep = analyze_scenario(sc)
    monkeypatch.undo()
    assert rep.certified, rep.message
    err, tau_a, tau_b = branch_samples(sc.robot, sc.uncertainty, rep, 60,
                                       np.random.default_rng(2), vertices=False)
    with pytest.raises(AssertionError):
        assert_inside(rep, err, tau_a, tau_b, slack=1e-9)


def test_platform_frame_tolerances_with_a_turned_nominal_are_refused(spatial_dict):
    d = spatial_dict()
    d["uncertainty"] = {"attachment_tolerance": 0.001}
    d["nominal"]["pose"] = [0.0, 0.0, -0.1, 0.03, -0.02, 0.01]
    rep = analyze_scenario(scenario_from_dict(d))
    assert not rep.success and rep.status == Status.FAILED
    assert "attachment tolerances (platform frame) need a nominal orientation" in rep.message
    # anchors are in the world frame: a turned nominal is fine
    d["uncertainty"] = {"anchor_tolerance": [[0.001, 0.001, 0.0]] + [[0.0] * 3] * 7}
    d["analysis"] = {"certify": False}
    rep = analyze_scenario(scenario_from_dict(d))
    assert rep.success and rep.status == Status.ESTIMATE, rep.message


@pytest.mark.parametrize("case", ["planar", "spatial"])
def test_slope_hessian_geometry_terms_match_finite_differences(case, spatial_dict):
    """The second derivatives of the residual in the slope coordinates and the geometry
    parameters (attachments, anchors, centre of mass with the mass) against central
    differences of the float Jacobian; and a point's Hessian inside a box's."""
    from cdpr_accuracy.certify.interval import IntervalArray as IA
    from cdpr_accuracy.certify.interval_residual import (
        IntervalResidual,
        force_coordinates,
        slope_coordinates,
        slope_jacobian,
    )
    from cdpr_accuracy.certify.parameter_boxes import geometry_box, q_columns
    from cdpr_accuracy.certify.slope_hessian import slope_hessian

    unc = {"anchor_tolerance": 0.01, "attachment_tolerance": 0.01,
           "center_of_mass_tolerance": 0.01}
    if case == "planar":
        sc = scenario_from_dict(planar({"young_modulus": [5.0e6, 5.0e6], "mass": [0.9, 1.1],
                                        **unc}))
    else:
        d = spatial_dict()
        m = d["robot"]["platform"]["mass"]
        d["uncertainty"] = {"mass": [0.9 * m, 1.1 * m], **unc}
        sc = scenario_from_dict(d)
    nom = nominal_state(sc.robot, sc.nominal.pose, sc.nominal.lengths, sc.nominal.redundancy)
    assert nom.success, nom.message
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    res, ires = Residual(sc.robot, compiled=False), IntervalResidual(sc.robot)
    qvars = [(par.kind, par.cable) for par in space.parameters]
    qgeo = [(j, par.kind, par.cable, par.component) for j, par in enumerate(space.parameters)
            if par.kind in ("A", "B", "G", "mass")]
    l0, e = space.cable_parameters(space.nominal_vector())
    dof = sc.robot.dof

    def jw(v, p):
        ev = res.evaluate(force_coordinates(v, dof)[None], l0, e, parameter_jacobian=True,
                          geometry_jacobian=True, **space.residual_inputs(p[None]))
        jk = -ev.jac_e * (e * e)[:, None, :]
        return np.concatenate([slope_jacobian(ev.jac, v[None], dof),
                               q_columns(space, ev.jac_l0, jk, ev)], axis=-1)[0]

    rng = np.random.default_rng(3)
    v0 = slope_coordinates(nom.y, dof)
    size = len(v0)
    checked = 0
    for k in range(4):
        v = v0 + 1e-3 * rng.uniform(-1, 1, size) * (1 + np.abs(v0))
        turned = dof == 6 and k == 3
        if dof == 6:
            # at r = 0 the series bound of d2(R b)/dr2 vanishes and the point Hessian is
            # exact; a turned platform (last) is checked for containment
            v[3:6] = [0.03, -0.02, 0.04] if turned else 0.0
        p = space.lower + rng.uniform(size=space.m) * (space.upper - space.lower)
        w0 = np.r_[v, p]
        steps = 1e-6 * (1 + np.abs(w0))
        fd = np.zeros((size, len(w0), len(w0)))
        for b in range(len(w0)):
            wp, wm = w0.copy(), w0.copy()
            wp[b] += steps[b]
            wm[b] -= steps[b]
            fd[:, :, b] = (jw(wp[:size], wp[size:]) - jw(wm[:size], wm[size:])) / (2 * steps[b])
        hp = slope_hessian(ires, IA(v)[None], IA(l0), IA(e), qvars, None,
                           geometry_box(space, IA(p[None])), qgeo)
        tol = 1e-5 * np.abs(fd) + 1e-6 * (1 + np.abs(fd).max())
        if turned:
            assert np.all(hp.lo[0] - tol <= fd) and np.all(fd <= hp.hi[0] + tol)
        else:
            np.testing.assert_array_less(np.abs(hp.mid()[0] - fd), tol)
        checked += 1
    assert checked == 4
    # a point's Hessian lies in the enclosure over a box holding it
    box = IA(v0 - 1e-3 * (1 + np.abs(v0)), v0 + 1e-3 * (1 + np.abs(v0)))[None]
    q_all = IA(space.lower[None], space.upper[None])
    hbox = slope_hessian(ires, box, IA(l0), IA(e), qvars, None, geometry_box(space, q_all), qgeo)
    hpt = slope_hessian(ires, IA(v0)[None], IA(l0), IA(e), qvars, None,
                        geometry_box(space, IA(space.nominal_vector()[None])), qgeo)
    assert np.all(hbox.lo <= hpt.lo) and np.all(hpt.hi <= hbox.hi)


def test_the_shipped_geometry_config_holds_300_independent_solutions(config_dir):
    """config/merlet2019_planar_geometry.yaml (rest lengths +- 0.01 m, every A and B
    +- 1 mm, the mass +- 10 %): certified, and 300 random parameter vectors of its box,
    solved by the independent statics, lie inside the bounds."""
    from certified_checks import assert_inside

    from cdpr_accuracy.model.scenario import load_scenario

    sc = load_scenario(config_dir / "merlet2019_planar_geometry.yaml")
    rep = analyze_scenario(sc)
    assert rep.success and rep.certified, rep.message
    names = set(rep.parameter_names)
    assert {"Ax_cable_1", "Bz_cable_4", "mass", "L0_cable_3"} <= names and len(names) == 21
    err, tau_a, tau_b = branch_samples(sc.robot, sc.uncertainty, rep, 300,
                                       np.random.default_rng(29), vertices=False)
    assert len(err) == 300          # every sample reached the check (or the test failed)
    assert_inside(rep, err, tau_a, tau_b, slack=1e-9)

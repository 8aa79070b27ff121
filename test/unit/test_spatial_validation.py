"""Spatial (6-dof) DK and IK against an independent formulation; symmetry; planar embedding.

The independent formulation shares nothing with :mod:`cdpr_accuracy.kinematics` or
:mod:`cdpr_accuracy.model.cable` but the data of the robot:

- the Irvine elastic catenary is the closed form of docs/method.md §2 (``asinh`` and
  square roots), written here again;
- the platform equilibrium is the stationarity of the total potential energy
  (virtual work): with the forces ``F_i`` on the cables at ``B_i`` held fixed,
  ``grad_X [m g z_C + sum_i (Fx_i x_i(X) + Fz_i z_i(X))] = 0``, where ``x_i, z_i`` are
  the coordinates of ``B_i`` in the plane of cable i (``Fx_i, Fz_i`` is the gradient
  of the cable's energy with respect to its end point). The gradient is taken by
  complex-step differentiation (exact to rounding) of a hand-written Rodrigues
  rotation, so no force or moment sum of the library is reused;
- the equations are solved with ``scipy.optimize.root``.

A further check evaluates the total potential energy itself (platform weight, cable
weight, elastic strain energy, each cable's shape solved for its end points) around
the library's DK pose: it must be stationary and a minimum (stable equilibrium).

Agreement is measured in SI units: absolute 1e-8 m and 1e-8 rad on the pose and
1e-8 m on the rest lengths; relative 1e-8 on the cable forces (``|dF| <= 1e-8 max|F|``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from independent_statics import Independent, ea_of, rodrigues

from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.kinematics.solvers import solve_direct_kinematics
from cdpr_accuracy.model.robot import CableSpec, RobotModel
from cdpr_accuracy.model.scenario import Redundancy, load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config"
POSE_TOL = 1e-8        # m, rad (absolute)
FORCE_RTOL = 1e-8      # relative to the largest force


def straight_fz(robot: RobotModel, pose, cables) -> np.ndarray:
    """Vertical forces at B of ``cables`` in the minimum-norm straight-cable tension
    distribution (independent: least squares on the wrench of unit cable directions)."""
    rot = rodrigues(np.asarray(pose[3:6], float)).real
    rb = robot.attachments @ rot.T
    d = pose[0:3] + rb - robot.anchors
    u = d / np.linalg.norm(d, axis=1)[:, None]
    wrench = np.vstack([-u.T, np.cross(rb, -u).T])
    t = np.linalg.lstsq(wrench, [0, 0, robot.mass * robot.gravity, 0, 0, 0], rcond=None)[0]
    return (t * u[:, 2])[cables]


# -- the robots and their poses ----------------------------------------------------------
COGIRO_POSES = [
    [-0.0231, -0.0231, 1.5816, 0.0, 0.0, 0.0],
    [1.0, 0.5, 1.8, 0.0, 0.0, 0.0],
    [-1.5, 1.0, 1.2, 0.05, -0.03, 0.1],
    [2.0, -1.5, 2.2, -0.04, 0.05, -0.08],
    [0.5, 2.0, 1.0, 0.02, 0.06, 0.15],
]
IPANEMA_POSES = [
    [0.0, 0.0, 1.3, 0.0, 0.0, 0.0],
    [1.5, 0.5, 1.0, 0.0, 0.0, 0.0],
    [-2.0, 1.0, 1.5, 0.03, -0.02, 0.05],
    [3.0, -1.5, 1.2, -0.02, 0.04, -0.1],
    [-1.0, -2.0, 1.6, 0.05, 0.03, 0.2],
]
# (scenario file, poses, cables whose Fz is fixed in the IK, how the values are chosen)
ROBOTS = {
    "cogiro": ("cogiro.yaml", COGIRO_POSES, ("cable_1", "cable_5"), None),
    "ipanema3": ("ipanema3.yaml", IPANEMA_POSES, ("cable_5", "cable_6"), 40.0),
}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot_case(request):
    path, poses, fixed, value = ROBOTS[request.param]
    sc = load_scenario(CONFIG / path)
    return request.param, sc, poses, fixed, value


def _fz_targets(robot, pose, fixed_idx, value):
    if value is None:
        return straight_fz(robot, np.asarray(pose, float), fixed_idx)
    return np.full(len(fixed_idx), value)


def test_spatial_ik_and_dk_match_the_independent_formulation(robot_case):
    name, sc, poses, fixed, value = robot_case
    robot = sc.robot
    ind = Independent(robot)
    ea = ea_of(robot, robot.young_moduli)
    fixed_idx = np.array([robot.cable_index(c) for c in fixed])
    rng = np.random.default_rng(17)
    for pose in poses:
        pose = np.asarray(pose, float)
        targets = _fz_targets(robot, pose, fixed_idx, value)
        red = Redundancy("fixed_vertical_force", fixed, tuple(targets))
        ik = solve_inverse_kinematics(robot, pose, red)
        assert ik.success, f"{name} {pose}: {ik.message}"
        assert np.all(ik.tau_b > 0) and np.all(ik.fx > 0)
        # independent IK started 2 % away from the library's answer
        l0_i, fx_i, fz_i = ind.ik(pose, ea, fixed_idx, targets, ik.lengths * 1.02,
                                  ik.fx * 1.02, ik.fz * 1.02)
        fmax = np.max(np.abs(np.concatenate([fx_i, fz_i])))
        np.testing.assert_allclose(ik.lengths, l0_i, rtol=0, atol=POSE_TOL)
        np.testing.assert_allclose(ik.fx, fx_i, rtol=0, atol=FORCE_RTOL * fmax)
        np.testing.assert_allclose(ik.fz, fz_i, rtol=0, atol=FORCE_RTOL * fmax)
        # DK at other rest lengths (the IK lengths changed by up to +-2 mm) and moduli
        # (a random vertex of the scenario's modulus box), both from a perturbed start
        l0 = ik.lengths + rng.uniform(-2e-3, 2e-3, robot.n_cables)
        bounds = sc.uncertainty.young_modulus_bounds
        young = np.where(rng.random(robot.n_cables) < 0.5, bounds[:, 0], bounds[:, 1])
        start = pose + np.array([0.01, -0.01, 0.01, 0.005, -0.005, 0.005])
        dk = solve_direct_kinematics(robot, l0, young_moduli=young, initial_pose=start)
        assert dk.success, f"{name} {pose}: {dk.message}"
        p_i, fx_d, fz_d = ind.dk(l0, ea_of(robot, young), start, ik.fx, ik.fz)
        fmax = np.max(np.abs(np.concatenate([fx_d, fz_d])))
        np.testing.assert_allclose(dk.pose, p_i, rtol=0, atol=POSE_TOL)
        np.testing.assert_allclose(dk.fx, fx_d, rtol=0, atol=FORCE_RTOL * fmax)
        np.testing.assert_allclose(dk.fz, fz_d, rtol=0, atol=FORCE_RTOL * fmax)
        # the tensions at both ends follow from the forces (docs/method.md §2)
        w = ind.w
        np.testing.assert_allclose(dk.tau_b, np.hypot(fx_d, fz_d), rtol=1e-9)
        np.testing.assert_allclose(dk.tau_a, np.hypot(fx_d, fz_d - w * l0), rtol=1e-9)


def test_dk_from_lengths_alone_finds_the_hanging_pose(robot_case):
    """Without an initial pose (the node and the replay give only lengths) the DK
    starts from the straight-cable fit: it must pick the platform below the winches,
    not the mirror fit above the (nearly coplanar) anchors of CoGiRo."""
    name, sc, poses, fixed, value = robot_case
    robot = sc.robot
    ind = Independent(robot)
    ea = ea_of(robot, robot.young_moduli)
    fixed_idx = np.array([robot.cable_index(c) for c in fixed])
    for pose in poses:
        pose = np.asarray(pose, float)
        targets = _fz_targets(robot, pose, fixed_idx, value)
        ik = solve_inverse_kinematics(robot, pose, Redundancy("fixed_vertical_force", fixed,
                                                              tuple(targets)))
        assert ik.success, ik.message
        dk = solve_direct_kinematics(robot, ik.lengths)
        assert dk.success, f"{name} {pose}: {dk.message}"
        p_i, _, _ = ind.dk(ik.lengths, ea, pose + 0.01, ik.fx, ik.fz)
        np.testing.assert_allclose(dk.pose, p_i, rtol=0, atol=POSE_TOL)
        np.testing.assert_allclose(dk.pose, pose, rtol=0, atol=POSE_TOL)


def test_dk_pose_minimises_the_total_potential_energy(robot_case):
    """At the library's DK pose the total potential energy (platform weight, cable
    weights, elastic strain energies) is stationary and its Hessian in the pose is
    positive definite: the equilibrium is the energy minimum."""
    name, sc, poses, _, _ = robot_case
    robot = sc.robot
    ind = Independent(robot)
    ea = ea_of(robot, robot.young_moduli)
    ik = solve_inverse_kinematics(robot, sc.nominal.pose, sc.nominal.redundancy)
    assert ik.success, ik.message
    dk = solve_direct_kinematics(robot, ik.lengths, initial_pose=np.asarray(sc.nominal.pose))
    assert dk.success, dk.message
    f_guess = np.stack([dk.fx, dk.fz], axis=1)

    def energy(p):
        return ind.total_energy(p, dk.lengths, ea, f_guess)

    h = np.full(6, 1e-6)          # m, rad
    e0 = energy(dk.pose)
    grad = np.empty(6)
    hess = np.empty((6, 6))
    steps = np.eye(6) * h
    for k in range(6):
        grad[k] = (energy(dk.pose + steps[k]) - energy(dk.pose - steps[k])) / (2 * h[k])
    for k in range(6):
        for j in range(k, 6):
            hess[k, j] = hess[j, k] = (
                energy(dk.pose + steps[k] + steps[j]) - energy(dk.pose + steps[k] - steps[j])
                - energy(dk.pose - steps[k] + steps[j]) + energy(dk.pose - steps[k] - steps[j])
            ) / (4 * h[k] * h[j])
    # stationary: the generalised force is ~0 compared with the weight. The bound covers
    # the central-difference truncation (cable stiffness varies over mm) and rounding;
    # a pose 1e-8 m off the equilibrium already gives ~5e-3 N on CoGiRo (stiffness
    # ~5e5 N/m), i.e. 5e-6 m g, so the bound still detects errors far below 1e-8 m.
    assert np.max(np.abs(grad)) < 1e-6 * ind.mg, grad
    eig = np.linalg.eigvalsh(hess)
    assert eig.min() > 0, eig
    # the energy also rises along random directions (second-order, larger steps)
    rng = np.random.default_rng(3)
    for _ in range(3):
        d = rng.normal(size=6)
        d *= 1e-3 / np.linalg.norm(d)
        assert energy(dk.pose + d) > e0 and energy(dk.pose - d) > e0


# -- symmetry ---------------------------------------------------------------------------
# Four cables on the x < 0 side and their mirror images under x -> -x; the upper
# attachments cross in x, the lower ones in y (CoGiRo-like suspended layout).
_BASE = [((-7.3, 5.3, 5.4), (0.5, 0.35, 0.5)), ((-7.3, -5.3, 5.4), (0.5, -0.35, 0.5)),
         ((-7.4, 5.2, 5.4), (-0.5, -0.3, -0.5)), ((-7.4, -5.2, 5.4), (-0.5, 0.3, -0.5))]
MIRROR = np.array([1, 0, 3, 2, 5, 4, 7, 6])


def symmetric_robot() -> RobotModel:
    m = np.array([-1.0, 1.0, 1.0])
    cables = []
    for k, (a, b) in enumerate(_BASE):
        for s, tag in ((np.ones(3), "l"), (m, "r")):
            cables.append(CableSpec(f"{tag}{k}", np.array(a) * s, np.array(b) * s, 0.004,
                                    0.01194, 6.6e10))
    return RobotModel.build("mirror", False, 9.81, 90.0, cables)


def mirror_pose(p):
    """Image of a pose under x -> -x: the rotation vector is a pseudovector, so
    (rx, ry, rz) -> (rx, -ry, -rz)."""
    p = np.asarray(p, float)
    return p * np.array([-1, 1, 1, 1, -1, -1])


def test_symmetric_robot_gives_mirrored_results():
    robot = symmetric_robot()
    np.testing.assert_array_equal(robot.anchors[MIRROR] * [-1, 1, 1], robot.anchors)
    np.testing.assert_array_equal(robot.attachments[MIRROR] * [-1, 1, 1], robot.attachments)
    pose = np.array([0.0, 0.3, 1.6, 0.02, 0.0, 0.0])       # on the mirror plane
    ik = solve_inverse_kinematics(robot, pose, Redundancy("min_tension_norm", min_tension=50.0))
    assert ik.success, ik.message
    np.testing.assert_allclose(ik.lengths[MIRROR], ik.lengths, rtol=0, atol=1e-8)
    np.testing.assert_allclose(ik.tau_b[MIRROR], ik.tau_b, rtol=1e-7)
    rng = np.random.default_rng(5)
    for _ in range(4):
        young = np.where(rng.random(8) < 0.5, 5.0e10, 6.6e10)
        dk = solve_direct_kinematics(robot, ik.lengths, young_moduli=young,
                                     initial_pose=pose + [0.01, 0, 0, 0, 0, 0.01])
        dk_m = solve_direct_kinematics(robot, ik.lengths, young_moduli=young[MIRROR],
                                       initial_pose=pose + [-0.01, 0, 0, 0, 0, -0.01])
        assert dk.success and dk_m.success, (dk.message, dk_m.message)
        assert np.max(np.abs(dk.pose - pose)) > 1e-5     # the moduli do move the platform
        np.testing.assert_allclose(dk_m.pose, mirror_pose(dk.pose), rtol=0, atol=1e-10)
        np.testing.assert_allclose(dk_m.tau_a, dk.tau_a[MIRROR], rtol=1e-9)
        np.testing.assert_allclose(dk_m.tau_b, dk.tau_b[MIRROR], rtol=1e-9)
    # equal moduli: the DK stays on the mirror plane
    dk = solve_direct_kinematics(robot, ik.lengths, young_moduli=np.full(8, 5.0e10),
                                 initial_pose=pose + [0.02, 0, 0, 0, 0.01, 0.01])
    assert dk.success, dk.message
    np.testing.assert_allclose(dk.pose[[0, 4, 5]], 0.0, atol=1e-12)


# -- the planar reference robot embedded in 3-D ---------------------------------------------
def test_planar_reference_robot_embedded_in_3d_matches_the_planar_solution():
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    planar = sc.robot
    spatial = RobotModel.build("planar_in_3d", False, planar.gravity, planar.mass,
                               list(planar.cables))
    assert not spatial.planar and np.all(spatial.anchors[:, 1] == 0)

    def embed(p):          # (x, z, theta) -> (x, 0, z, 0, -theta, 0)
        return np.array([p[0], 0.0, p[1], 0.0, -p[2], 0.0])

    ik_p = solve_inverse_kinematics(planar, sc.nominal.pose, sc.nominal.redundancy)
    ik_s = solve_inverse_kinematics(spatial, embed(sc.nominal.pose), sc.nominal.redundancy)
    assert ik_p.success and ik_s.success, (ik_p.message, ik_s.message)
    np.testing.assert_allclose(ik_s.lengths, ik_p.lengths, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ik_s.fz, ik_p.fz, rtol=0, atol=1e-9)
    for young in ([5e6] * 4, [4e6, 5e6, 4e6, 5e6], [4e6, 4e6, 5e6, 4.5e6]):
        dk_p = solve_direct_kinematics(planar, ik_p.lengths, young_moduli=young,
                                       initial_pose=sc.nominal.pose)
        # from outside the plane: y, rx and rz must come back to 0
        start = embed(sc.nominal.pose) + [0.01, 0.01, 0.0, 0.01, 0.0, 0.01]
        dk_s = solve_direct_kinematics(spatial, ik_p.lengths, young_moduli=young,
                                       initial_pose=start)
        assert dk_p.success and dk_s.success, (dk_p.message, dk_s.message)
        np.testing.assert_allclose(dk_s.pose, embed(dk_p.pose), rtol=0, atol=1e-10)
        np.testing.assert_allclose(dk_s.tau_a, dk_p.tau_a, rtol=1e-9)
        np.testing.assert_allclose(dk_s.tau_b, dk_p.tau_b, rtol=1e-9)


# -- the shipped real-robot scenarios ---------------------------------------------------------
# The cdpyr sample-robot data of the issue, typed in again (not read from the YAML files).
COGIRO_ANCHORS = [(-7.11966, 5.47261, 5.41063), (7.50556, 5.07892, 5.41820),
                  (7.14351, -5.54158, 5.39749), (-7.47855, -5.15440, 5.40093),
                  (-7.40830, 5.19141, 5.39874), (7.22425, 5.36889, 5.40799),
                  (7.42883, -5.26133, 5.38777), (-7.19673, -5.43978, 5.39277)]
COGIRO_ATTACH = [(-0.50968, 0.35080, 0.99759), (0.49605, 0.35613, 0.99961),
                 (0.49983, -0.34038, 0.99913), (-0.50453, -0.34632, 0.99765),
                 (-0.50316, 0.49282, 0), (0.50214, 0.27502, -0.00067), (0.50316, -0.49282, 0),
                 (-0.50316, -0.26997, 0)]
COGIRO_PAIR = [1, 2, 3, 0, 7, 4, 5, 6]
COGIRO_COM = np.array([-0.034, -0.013, 0.264])
COGIRO_HOME = np.array([0.0109, -0.0101, 1.3176])
IPANEMA_ANCHORS = [(-8.544, 5.463, 3.202), (8.184, 5.692, 3.236), (8.224, -5.492, 3.25),
                   (-8.491, -5.322, 3.221), (-8.192, 5.648, -0.589), (7.208, 6.463, -0.548),
                   (7.869, -5.557, -0.527), (-8.27, -5.545, -0.582)]
IPANEMA_ATTACH = [(-0.085, 0.748, 0.261), (0.095, 0.749, 0.26), (0.095, -0.745, 0.26),
                  (-0.085, -0.746, 0.261), (-0.07, 0.648, -0.26), (0.06, 0.648, -0.262),
                  (0.06, -0.651, -0.262), (-0.07, -0.651, -0.26)]


def test_real_robot_scenarios_hold_the_cdpyr_data():
    cog = load_scenario(CONFIG / "cogiro.yaml")
    r = cog.robot
    assert not r.planar and r.n_cables == 8 and r.mass == 91.058
    np.testing.assert_array_equal(r.anchors, COGIRO_ANCHORS)
    # the model's attachments are relative to the centre of mass
    np.testing.assert_allclose(r.attachments, np.array(COGIRO_ATTACH)[COGIRO_PAIR] - COGIRO_COM,
                               rtol=0, atol=1e-15)
    # the nominal pose is the cdpyr home pose of the cdpyr frame origin, moved to the CoM
    np.testing.assert_allclose(cog.nominal.pose, np.r_[COGIRO_HOME + COGIRO_COM, 0, 0, 0],
                               atol=1e-15)
    ipa = load_scenario(CONFIG / "ipanema3.yaml")
    r = ipa.robot
    assert not r.planar and r.n_cables == 8 and r.mass == 30.0
    np.testing.assert_array_equal(r.anchors, IPANEMA_ANCHORS)
    np.testing.assert_array_equal(r.attachments,
                                  np.array(IPANEMA_ATTACH)[[(i + 4) % 8 for i in range(8)]])
    for sc in (cog, ipa):
        assert sc.uncertainty.n_parameters == 8
        ik = solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)
        assert ik.success, ik.message
        # all taut with margin at both ends (well above the cables' own weights)
        weight = sc.robot.weights * ik.lengths
        assert np.all(ik.tau_a > 5 * weight) and np.all(ik.tau_b > 5 * weight)


@pytest.mark.slow
@pytest.mark.parametrize("path", ["cogiro.yaml", "ipanema3.yaml"])
def test_step1_analysis_of_the_real_robots_runs(path):
    """Step 1 (the walk over the 256 modulus codes) succeeds; about 25-60 s each."""
    from cdpr_accuracy.analysis import analyze_scenario

    sc = load_scenario(CONFIG / path)
    rep = analyze_scenario(sc, certify=False)
    assert rep.success, rep.message
    assert rep.codes_solved == rep.codes_total == 256
    lo, hi = np.array(rep.lower), np.array(rep.upper)
    assert np.all(lo <= 0) and np.all(hi >= 0) and np.all(hi - lo > 0)
    # every code's pose is an equilibrium at its moduli (the report's lengths)
    k = int(np.argmin(np.array([c.error[2] for c in rep.per_code])))
    code = np.array(rep.per_code[k].code)
    bounds = sc.uncertainty.young_modulus_bounds
    young = np.where(code > 0, bounds[:, 1], bounds[:, 0])
    dk = solve_direct_kinematics(sc.robot, rep.lengths, young_moduli=young,
                                 initial_pose=np.array(rep.nominal_pose))
    assert dk.success, dk.message
    np.testing.assert_allclose(dk.pose[2] - rep.nominal_pose[2], lo[2], rtol=0, atol=1e-9)

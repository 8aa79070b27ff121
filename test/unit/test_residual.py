"""The residual H(X, F; L0, E), its Jacobians, its interval extension, spatial DK/IK."""

from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.certify.interval import IntervalArray as IA
from cdpr_accuracy.certify.interval_residual import IntervalResidual
from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.kinematics.residual import (
    Residual,
    left_jacobian_so3,
    rotation_log,
    rotation_matrix,
)
from cdpr_accuracy.kinematics.solvers import solve_direct_kinematics
from cdpr_accuracy.model.robot import CableSpec, RobotModel
from cdpr_accuracy.model.scenario import Redundancy, load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config"


def planar_robot():
    return load_scenario(CONFIG / "merlet2019_planar.yaml").robot


SYM_ANCHORS = np.array([[-2, 1.5, 3], [2, 1.5, 3], [2, -1.5, 3], [-2, -1.5, 3],
                        [-2, 1.5, 2.5], [2, 1.5, 2.5], [2, -1.5, 2.5], [-2, -1.5, 2.5]], float)
# upper cables cross in y, lower cables cross in x (as on CoGiRo), so that the robot
# resists torsion about z; the layout is symmetric under x -> -x
SYM_ATTACH = np.array([[-.2, -.15, .1], [.2, -.15, .1], [.2, .15, .1], [-.2, .15, .1],
                       [.2, .15, -.1], [-.2, .15, -.1], [-.2, -.15, -.1], [.2, -.15, -.1]])


def spatial_robot(seed=3, mass=10.0, perturb=0.1):
    """A suspended 8-cable robot (upper and lower anchor rings, box platform), with
    anchors and attachments perturbed to break its symmetry."""
    rng = np.random.default_rng(seed)
    anchors = SYM_ANCHORS + perturb * rng.uniform(-1, 1, SYM_ANCHORS.shape)
    att = SYM_ATTACH + 0.1 * perturb * rng.uniform(-1, 1, SYM_ATTACH.shape)
    cables = [CableSpec(f"c{i + 1}", anchors[i], att[i], 0.004, 0.05, 2e9) for i in range(8)]
    return RobotModel.build("spatial_test", False, 9.81, mass, cables)


def random_state(res, rng):
    pose = rng.normal(0, 0.1, res.dof)
    return np.concatenate([pose, rng.uniform(5, 30, res.n), rng.uniform(-30, 30, res.n)])


def fd_jacobian(fun, x, h=1e-6):
    cols = []
    for k in range(len(x)):
        step = h * max(1.0, abs(x[k]))
        xp, xm = x.copy(), x.copy()
        xp[k] += step
        xm[k] -= step
        cols.append((fun(xp) - fun(xm)) / (2 * step))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "compiled"])
@pytest.mark.parametrize("robot_fn", [planar_robot, spatial_robot])
def test_jacobians_against_finite_differences(robot_fn, compiled):
    robot = robot_fn()
    res = Residual(robot, compiled=compiled)
    rng = np.random.default_rng(11)
    for _ in range(5):
        y = random_state(res, rng)
        l0 = rng.uniform(1, 3, res.n)
        e = rng.uniform(1e6, 5e9, res.n)
        ev = res.evaluate(y[None], l0[None], e[None], parameter_jacobian=True)

        def h_of_y(v, l0=l0, e=e):
            return res.evaluate(v[None], l0[None], e[None], jacobian=False).h[0]

        num = fd_jacobian(h_of_y, y)
        scale = np.abs(num).max()
        np.testing.assert_allclose(ev.jac[0], num, atol=1e-7 * scale)
        num_l0 = fd_jacobian(
            lambda v, y=y, e=e: res.evaluate(y[None], v[None], e[None], False).h[0], l0)
        np.testing.assert_allclose(ev.jac_l0[0], num_l0, atol=1e-7 * np.abs(num_l0).max())
        num_e = fd_jacobian(
            lambda v, y=y, l0=l0: res.evaluate(y[None], l0[None], v[None], False).h[0], e,
            h=1e-4)
        np.testing.assert_allclose(ev.jac_e[0], num_e, atol=1e-6 * np.abs(num_e).max())


def test_rotation_helpers():
    rng = np.random.default_rng(5)
    r = rng.normal(0, 1, (20, 3))
    rot = rotation_matrix(r)
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape),
                               atol=1e-14)
    np.testing.assert_allclose(rotation_log(rot), r, atol=1e-12)
    # d exp([r]x) = [J_l dr]x exp([r]x)
    for v in r[:5]:
        dr = 1e-7 * rng.normal(size=3)
        lhs = rotation_matrix(v + dr) - rotation_matrix(v)
        w = left_jacobian_so3(v) @ dr
        rhs = np.cross(w, rotation_matrix(v).T).T
        np.testing.assert_allclose(lhs, rhs, atol=1e-12)
    # tiny angles use the series
    np.testing.assert_allclose(rotation_matrix(np.array([1e-9, 0, 0])),
                               [[1, 0, 0], [0, 1, -1e-9], [0, 1e-9, 1]], atol=1e-20)


def test_planar_theta_is_counter_clockwise_in_the_xz_plane():
    robot = planar_robot()
    res = Residual(robot)
    b, rb = res.platform_points(np.array([[0.0, 0.0, np.pi / 2]]))
    # attachment (0.25, -0.25) turned by +90 deg counter-clockwise -> (0.25, 0.25)
    np.testing.assert_allclose(rb[0, 1, [0, 2]], [0.25, 0.25], atol=1e-15)


@pytest.mark.parametrize("robot_fn", [planar_robot, spatial_robot])
def test_interval_residual_contains_point_values(robot_fn):
    """Enclosures over boxes contain H and J at random points of the boxes."""
    robot = robot_fn()
    res, ires = Residual(robot), IntervalResidual(robot)
    rng = np.random.default_rng(7)
    y0 = random_state(res, rng)
    l0 = rng.uniform(1, 3, res.n)
    e = rng.uniform(1e6, 5e9, res.n)
    for width in (0.0, 1e-8, 1e-4, 1e-2):
        rad = width * (1 + np.abs(y0))
        box = IA(y0 - rad, y0 + rad)
        l0b = IA(l0 * (1 - width), l0 * (1 + width))
        eb = IA(e * (1 - width), e * (1 + width))
        iev = ires.evaluate(box[None], l0b[None], eb[None])
        pts = y0 + rad * rng.uniform(-1, 1, (50, res.size))
        pl = l0 * (1 + width * rng.uniform(-1, 1, (50, res.n)))
        pe = e * (1 + width * rng.uniform(-1, 1, (50, res.n)))
        ev = res.evaluate(pts, pl, pe, parameter_jacobian=True)
        for name, enc, val in (("h", iev.h, ev.h), ("jac", iev.jac, ev.jac),
                               ("jac_l0", iev.jac_l0, ev.jac_l0), ("jac_e", iev.jac_e, ev.jac_e)):
            tol = 1e-12 * (1 + np.abs(val))      # the float residual has rounding errors
            assert np.all(enc.lo[0] - tol <= val) and np.all(val <= enc.hi[0] + tol), name
        if width == 0.0:
            # a point box gives a tight enclosure
            assert np.all(iev.jac.hi - iev.jac.lo <= 1e-10 * (1 + np.abs(ev.jac[0])))


def test_spatial_dk_at_own_ik_lengths_returns_the_pose():
    robot = spatial_robot()
    for pose in ([0.0, 0.0, 1.0, 0.0, 0.0, 0.0], [0.2, -0.1, 0.8, 0.05, -0.03, 0.1]):
        red = Redundancy("fixed_vertical_force", ("c1", "c2"), (-20.0, -20.0))
        ik = solve_inverse_kinematics(robot, pose, red)
        assert ik.success, ik.message
        dk = solve_direct_kinematics(robot, ik.lengths,
                                     initial_pose=np.array(pose) + [0.03, -0.02, 0.02, 0.01, 0, 0])
        assert dk.success, dk.message
        np.testing.assert_allclose(dk.pose, pose, atol=1e-9)
        np.testing.assert_allclose(dk.fx, ik.fx, rtol=1e-7)


def test_symmetric_spatial_robot_gives_symmetric_forces():
    """A robot symmetric under x -> -x at a symmetric pose has mirrored cable forces."""
    cables = [CableSpec(f"c{i + 1}", SYM_ANCHORS[i], SYM_ATTACH[i], 0.004, 0.05, 2e9)
              for i in range(8)]
    robot = RobotModel.build("sym", False, 9.81, 20.0, cables)
    ik = solve_inverse_kinematics(robot, [0, 0, 1.0, 0, 0, 0], Redundancy("min_tension_norm",
                                                                          min_tension=5.0))
    assert ik.success, ik.message
    mirror = [1, 0, 3, 2, 5, 4, 7, 6]
    np.testing.assert_allclose(ik.fx, ik.fx[mirror], rtol=1e-6)
    np.testing.assert_allclose(ik.lengths, ik.lengths[mirror], rtol=1e-8)
    dk = solve_direct_kinematics(robot, ik.lengths, initial_pose=[0.01, 0, 1.0, 0, 0, 0.01])
    assert dk.success
    np.testing.assert_allclose(dk.pose, [0, 0, 1.0, 0, 0, 0], atol=1e-9)


def test_min_tension_norm_ik_is_a_minimum():
    """KKT: the gradient of sum(tau_B^2) is orthogonal to the feasible family, and moving
    along the family in either direction raises the norm (second-order check)."""
    robot = planar_robot()
    res = Residual(robot)
    pose = np.array([0.0, -0.2, 0.0])
    ik = solve_inverse_kinematics(robot, pose, Redundancy("min_tension_norm", min_tension=1.0))
    assert ik.success, ik.message
    n = robot.n_cables
    z = np.concatenate([ik.lengths, ik.fx, ik.fz])

    def eqs(z):
        ev = res.evaluate(res.pack(pose, z[n:2 * n], z[2 * n:])[None], z[None, :n],
                          ik.young_moduli[None], parameter_jacobian=True)
        return ev.h[0], np.hstack([ev.jac_l0[0], ev.jac[0][:, 3:]])

    h, jac = eqs(z)
    assert np.linalg.norm(h) < 1e-10
    tangent = np.linalg.svd(jac)[2][-1]                 # the one redundant direction
    grad = np.concatenate([np.zeros(n), 2 * ik.fx, 2 * ik.fz])
    assert abs(grad @ tangent) <= 1e-6 * np.linalg.norm(grad)
    best = np.sum(ik.tau_b ** 2)
    for step in (-1e-3, 1e-3):
        zz = z + step * tangent
        for _ in range(20):                           # back onto the constraints
            h, jac = eqs(zz)
            zz = zz - np.linalg.lstsq(jac, h, rcond=None)[0]
        assert np.linalg.norm(eqs(zz)[0]) < 1e-10
        assert np.sum(zz[n:] ** 2) > best

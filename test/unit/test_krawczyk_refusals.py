"""Refusals of the Krawczyk certificates: a safety net against a weakened certificate.

Each test asserts that a box which cannot (or must not) be proven is refused, next to
a positive control that the same setup with a proper box is accepted, so that neither
a certificate that accepts too much nor one that refuses everything passes:

* the point test (:func:`~cdpr_accuracy.certify.krawczyk.krawczyk_test`) on a box of
  unknowns much too wide (the ``(I - C J)(Y - c)`` term decides it);
* the point test on a parameter box too wide for a tiny box of unknowns (the
  parameter term ``C J_p (P - p_m)`` decides it), also through
  :func:`~cdpr_accuracy.certify.point_proofs.prove_points`;
* the point test on a box holding two distinct solutions at the same parameters
  (uniqueness cannot hold);
* the parametric test (:func:`~cdpr_accuracy.certify.enclosure.enclose_branch`) on a
  parameter box too wide for its affine tube.
"""

from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.certify.enclosure import enclose_branch
from cdpr_accuracy.certify.interval import IntervalArray as IA
from cdpr_accuracy.certify.interval_residual import IntervalResidual
from cdpr_accuracy.certify.krawczyk import krawczyk_test, preconditioners
from cdpr_accuracy.certify.parameter_boxes import box_centres
from cdpr_accuracy.certify.point_proofs import prove_points
from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.kinematics.newton import newton_batch
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.robot import UncertaintyModel
from cdpr_accuracy.model.scenario import load_scenario
from cdpr_accuracy.uncertainty.continuation import continue_batch

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.fixture(scope="module")
def planar():
    """The published planar robot at its nominal IK solution (E = 5e6 Pa)."""
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    ik = solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.nominal_moduli)
    return sc, ik, space, Residual(sc.robot), IntervalResidual(sc.robot)


def _box(y: np.ndarray, rad: float) -> IA:
    """The box ``y +- rad (1 + |y|)`` (1, N) around ``y`` (N,)."""
    r = rad * (1.0 + np.abs(y))
    return IA(y - r, y + r)[None]


def _point_test(planar, box: IA, center: np.ndarray, e_rel: float = 0.0) -> bool:
    """Point Krawczyk test on ``box`` with centre ``center`` (N,) at the nominal rest
    lengths and the moduli box ``E (1 +- e_rel)``; the preconditioner is the inverse
    float Jacobian at the centre."""
    _, ik, _, res, ires = planar
    l0, e = ik.lengths[None], ik.young_moduli[None]
    precond, good = preconditioners(res.evaluate(center[None], l0, e).jac)
    assert good[0]
    e_box = IA(e * (1.0 - e_rel), e * (1.0 + e_rel))
    kr = krawczyk_test(ires, box, center[None], IA(l0), e_box, precond)
    return bool(kr.ok[0])


def test_point_test_refuses_a_box_much_too_wide(planar):
    y = planar[1].y
    # positive control: a small box around the solution is proven
    assert _point_test(planar, _box(y, 1e-7), y)
    # +-30 % of the unknowns (and more): far outside the contraction region
    assert not _point_test(planar, _box(y, 0.3), y)
    assert not _point_test(planar, _box(y, 1.0), y)


def test_point_test_refuses_a_parameter_box_too_wide_for_the_box(planar):
    y = planar[1].y
    # positive controls: the tiny box at the parameter point, and the wide parameter
    # box with a box of unknowns wide enough for the solutions over it
    assert _point_test(planar, _box(y, 1e-7), y, e_rel=0.0)
    assert _point_test(planar, _box(y, 1e-3), y, e_rel=1e-4)
    # the solutions move by ~1e-5 over E (1 +- 1e-4): not all in a +-1e-7 box
    assert not _point_test(planar, _box(y, 1e-7), y, e_rel=1e-4)
    assert not _point_test(planar, _box(y, 1e-7), y, e_rel=1e-3)


def test_point_proofs_refuse_a_parameter_box_too_wide(planar):
    _, ik, space, res, ires = planar
    y, p = ik.y[None], space.nominal_vector()[None]

    def proven(rel: float) -> bool:
        """Proof on the +-1e-7 box for the moduli box E (1 +- rel) around the solution's."""
        return bool(prove_points(space, y, p * (1.0 - rel), radius=1e-7, res=res,
                                 ires=ires, p_hi=p * (1.0 + rel)).ok[0])

    assert prove_points(space, y, p, radius=1e-7, res=res, ires=ires).ok[0]
    assert proven(1e-8)
    assert not proven(1e-4)


def test_point_test_refuses_a_box_holding_two_solutions(planar):
    """The platform turned by pi (lower, other forces) solves H = 0 at the same rest
    lengths and moduli: a box holding both solutions cannot have a unique one."""
    _, ik, space, res, _ = planar
    # Newton from random states in the frame; keep a solution turned by about pi
    rng = np.random.default_rng(0)
    batch = 2000
    start = np.repeat(ik.y[None], batch, axis=0)
    start[:, :2] = rng.uniform(-0.8, 0.8, (batch, 2))
    start[:, 2] = rng.uniform(-np.pi, np.pi, batch)
    start[:, 3:7] = rng.uniform(0.1, 40.0, (batch, 4))
    start[:, 7:] = rng.uniform(-40.0, 40.0, (batch, 4))
    p = np.repeat(space.nominal_vector()[None], batch, axis=0)
    ys, conv, _ = newton_batch(res, space, start, p, 1e-13, 60)
    turned = conv & (np.abs(np.abs(ys[:, 2]) - np.pi) < 0.5) & np.all(ys[:, 3:7] > 0, axis=1)
    assert turned.any()
    y0, y1 = ik.y, ys[np.flatnonzero(turned)[0]]
    # two distinct solutions, each proven unique in a small box of its own
    assert abs(y1[2] - y0[2]) > 3.0
    assert np.all(y1[3:7] > 0.0)
    assert _point_test(planar, _box(y0, 1e-7), y0)
    assert _point_test(planar, _box(y1, 1e-7), y1)
    # the hull of both (slightly inflated), tested from either centre: refused
    pad = 1e-3 * (1.0 + np.abs(y0) + np.abs(y1))
    hull = IA(np.minimum(y0, y1) - pad, np.maximum(y0, y1) + pad)[None]
    assert not _point_test(planar, hull, y0)
    assert not _point_test(planar, hull, y1)


@pytest.fixture(scope="module")
def wide_space(planar):
    """The planar robot with moduli in [0.5e6, 5e6] Pa (boxes of any width below)."""
    sc, ik, _, res, ires = planar
    unc = UncertaintyModel(np.array([[0.5e6, 5e6]] * 4), np.zeros(4))
    return ParameterSpace(sc.robot, unc, ik.lengths, sc.nominal_moduli), ik, res, ires


def _enclose(wide_space, frac: float) -> bool:
    """``enclose_branch`` on the moduli box ``[E (1 - frac), E]`` (E = 5e6 Pa), from
    the float solution at its centre."""
    space, ik, res, ires = wide_space
    hi = space.upper.copy()
    lo = hi * (1.0 - frac)
    pc = box_centres(space, lo[None], hi[None])
    yc = continue_batch(res, space, ik.y[None], space.nominal_vector()[None], pc, None).y
    assert np.all(np.isfinite(yc))
    enc = enclose_branch(space, yc, lo[None], hi[None], sensitivities=False, res=res,
                         ires=ires, threads=1)
    return bool(enc.ok[0])


def test_enclosure_refuses_a_parameter_box_too_wide_for_its_tube(wide_space):
    # positive control: a 10 % box of the moduli is enclosed
    assert _enclose(wide_space, 0.10)
    # 15 %: the remainder over the box does not contract (the certificate gives up)
    assert not _enclose(wide_space, 0.15)
    assert not _enclose(wide_space, 0.5)

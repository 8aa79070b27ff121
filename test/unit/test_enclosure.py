"""Branch enclosures over parameter boxes (building block of step 2): soundness."""

from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.certify.enclosure import enclose_branch
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.kinematics.solvers import solve_inverse_kinematics
from cdpr_accuracy.model.scenario import load_scenario
from cdpr_accuracy.uncertainty.continuation import _newton_batch, continue_batch
from cdpr_accuracy.uncertainty.parameters import ParameterSpace

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.fixture(scope="module", params=["merlet2019_planar", "merlet2019_planar_lengths"])
def case(request):
    sc = load_scenario(CONFIG / f"{request.param}.yaml")
    ik = solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.nominal_moduli)
    return sc, ik, space, Residual(sc.robot)


def small_box(space, frac):
    hi = space.upper.copy()
    lo = hi - frac * (space.upper - space.lower)
    return lo, hi


def test_enclosure_contains_solutions_at_random_parameters(case):
    sc, ik, space, res = case
    lo, hi = small_box(space, 0.04)
    mid = 0.5 * (lo + hi)
    yc = continue_batch(res, space, ik.y[None], space.nominal_vector()[None], mid[None],
                        None).y
    enc = enclose_branch(space, yc, lo[None], hi[None])
    assert enc.ok[0]
    rng = np.random.default_rng(3)
    ps = lo + (hi - lo) * rng.uniform(0, 1, (200, space.m))
    ys, conv, _ = _newton_batch(res, space, np.repeat(yc, 200, axis=0), ps, 1e-13, 20)
    assert conv.all()
    assert np.all(enc.y.lo[0] <= ys) and np.all(ys <= enc.y.hi[0])
    # and it is informative: much narrower than the nominal values
    assert np.all(enc.y.hi[0, :3] - enc.y.lo[0, :3] < 0.01)
    # the sensitivity enclosure needs ||I - C J(Y)|| < 1: true for the length box; the
    # modulus box is wider in force space (a known limit of box enclosures)
    if space.parameters[0].kind == "L0":
        assert enc.sens_ok[0]
    if enc.sens_ok[0]:
        # finite-difference sensitivities at random points lie in the IFT enclosure
        for p in ps[:10]:
            h = 1e-4 * (hi - lo)
            cols = []
            for j in range(space.m):
                pp, pm = p.copy(), p.copy()
                pp[j] += h[j]
                pm[j] -= h[j]
                yp, _, _ = _newton_batch(res, space, yc.copy(), pp[None], 1e-14, 20)
                ym, _, _ = _newton_batch(res, space, yc.copy(), pm[None], 1e-14, 20)
                cols.append((yp[0] - ym[0]) / (2 * h[j]))
            fd = np.stack(cols, axis=-1)
            slack = 1e-6 * (np.abs(fd) + 1e-12)
            assert np.all(enc.dy_dp.lo[0] - slack <= fd) and np.all(fd <= enc.dy_dp.hi[0] + slack)


def test_enclosure_of_a_box_without_the_centre_solution_fails(case):
    """A wrong centre (not a solution) cannot be proven."""
    sc, ik, space, res = case
    lo, hi = small_box(space, 0.04)
    bogus = ik.y.copy()
    bogus[0] += 0.05
    enc = enclose_branch(space, bogus[None], lo[None], hi[None])
    assert not enc.ok[0]
    assert np.all(np.isinf(enc.y.lo[0]))

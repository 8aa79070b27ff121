"""The compiled float engine against its numpy reference: cable means, residual and
Jacobians, Newton, the uncertified continuation (same steps, same solutions)."""

from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.analysis import nominal_state
from cdpr_accuracy.kinematics import compiled
from cdpr_accuracy.kinematics.newton import newton_batch, newton_batch_reference
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.cable import evaluate_cable, means
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.scenario import load_scenario
from cdpr_accuracy.uncertainty.continuation import continue_batch, continue_batch_reference

CONFIG = Path(__file__).resolve().parents[2] / "config"
CASES = ["merlet2019_planar", "merlet2019_planar_lengths", "cogiro", "ipanema3"]


@pytest.fixture(scope="module", params=CASES)
def case(request):
    sc = load_scenario(CONFIG / f"{request.param}.yaml")
    nom = nominal_state(sc.robot, sc.nominal.pose, sc.nominal.lengths, sc.nominal.redundancy)
    assert nom.success, nom.message
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    return sc, nom, space


def test_means_match_the_reference_in_every_regime():
    """Gauss-Legendre and both closed forms (same signs, both negative, across 0)."""
    rng = np.random.default_rng(7)
    a = np.concatenate([rng.uniform(-5, 5, 400), rng.uniform(-1e3, 1e3, 100),
                        [0.0, 1e-300, 3.0, -3.0, 1e8]])
    b = a - np.concatenate([10.0 ** rng.uniform(-12, 1, 400), rng.uniform(0, 2e3, 100),
                            [0.0, 0.0, 1e-9, 2.0, 1.0]])
    ref = np.array(means(a, b))
    got = np.array([compiled._means(x, y) for x, y in zip(a, b, strict=True)]).T
    scale = np.maximum(np.abs(ref), 1e-300)
    assert np.max(np.abs(got - ref) / scale) < 1e-13
    # a NaN in, NaN out (a slack cable's force ratio)
    assert np.isnan(compiled._means(np.nan, np.nan)[0])


@pytest.mark.parametrize("young,weight", [(4e6, 0.2219 * 9.81), (np.inf, 2.0), (1e11, 0.0)])
def test_cable_state_matches_the_reference(young, weight):
    rng = np.random.default_rng(11)
    fx = np.concatenate([rng.uniform(0.1, 500, 200), [0.0, -1.0]])
    fz = rng.uniform(-500, 500, fx.size)
    l0 = rng.uniform(0.2, 5.0, fx.size)
    ref = evaluate_cable(fx, fz, l0, young, 1e-6, weight)
    names = ["x", "z", "tau_a", "tau_b", "dx_dfx", "dx_dfz", "dz_dfz", "dx_dl0", "dz_dl0",
             "dx_de", "dz_de", "dtb_dfx", "dtb_dfz", "dta_dfx", "dta_dfz", "dta_dl0"]
    out = np.empty(16)
    for i in range(fx.size):
        compiled._cable(fx[i], fz[i], l0[i], young, 1e-6, weight, out)
        for k, nm in enumerate(names):
            r = float(getattr(ref, nm)[i])
            if np.isnan(r):
                assert np.isnan(out[k]), (nm, i)
            else:
                assert out[k] == pytest.approx(r, rel=1e-12, abs=1e-300), (nm, i)


def _points(sc, nom, space, count, spread, seed):
    rng = np.random.default_rng(seed)
    y = nom.y[None] * (1 + spread * rng.standard_normal((count, nom.y.size)))
    if not sc.robot.planar:
        y[:, 3:6] += 10 * spread * rng.standard_normal((count, 3))    # rotated poses
    p = space.values_at_codes(np.arange(count) % (1 << space.m))
    return y, p


def test_residual_and_jacobians_match_the_reference(case):
    sc, nom, space = case
    y, p = _points(sc, nom, space, 64, 1e-2, 1)
    l0, e = space.cable_parameters(p)
    ev = Residual(sc.robot, compiled=False).evaluate(y, l0, e, parameter_jacobian=True)
    h, jac, jl0, je, cs = compiled.residual(compiled.geometry(sc.robot, space), y, l0, e)
    size = nom.y.size
    assert h.shape == (64, size) and jac.shape == (64, size, size)
    # entries are sums of a few terms: compare against the size of the largest term
    for got, ref in [(h, ev.h), (jac, ev.jac), (jl0, ev.jac_l0), (je, ev.jac_e)]:
        scale = np.max(np.abs(ref), axis=tuple(range(1, ref.ndim)), keepdims=True)
        assert np.max(np.abs(got - ref) / np.maximum(scale, 1e-300)) < 1e-13
    np.testing.assert_allclose(cs[..., 2], ev.cable.tau_a, rtol=1e-14)
    np.testing.assert_allclose(cs[..., 3], ev.cable.tau_b, rtol=1e-14)
    np.testing.assert_allclose(cs[..., 16], ev.horizontal, rtol=1e-14)
    np.testing.assert_allclose(cs[..., 17], ev.vertical, rtol=1e-14, atol=1e-14)
    # Residual.evaluate with the kernel: the same fields as the numpy evaluation
    evc = Residual(sc.robot, compiled=True).evaluate(y, l0, e, parameter_jacobian=True)
    assert evc.h is not None and evc.jac is not None
    np.testing.assert_array_equal(evc.h, h)
    np.testing.assert_array_equal(evc.jac, jac)
    np.testing.assert_array_equal(evc.jac_l0, ev.jac_l0)
    np.testing.assert_array_equal(evc.jac_e, ev.jac_e)
    for f in ("x", "z", "tau_a", "tau_b", "dx_dfx", "dx_dfz", "dz_dfz", "dx_dl0", "dz_dl0",
              "dx_de", "dz_de", "dtb_dfx", "dtb_dfz", "dta_dfx", "dta_dfz", "dta_dl0"):
        np.testing.assert_allclose(getattr(evc.cable, f), getattr(ev.cable, f), rtol=1e-13,
                                   atol=1e-300, err_msg=f)
    np.testing.assert_allclose(evc.horizontal, ev.horizontal, rtol=1e-14)
    np.testing.assert_allclose(evc.vertical, ev.vertical, rtol=1e-14, atol=1e-14)
    bare = Residual(sc.robot, compiled=True).evaluate(y, l0, e, jacobian=False)
    assert bare.jac is None and bare.jac_l0 is None and bare.jac_e is None
    no_p = Residual(sc.robot, compiled=True).evaluate(y, l0, e)
    assert no_p.jac is not None and no_p.jac_l0 is None


def test_jacobian_is_the_derivative_of_the_residual(case):
    """Central differences of the compiled residual (independent of the reference)."""
    sc, nom, space = case
    g = compiled.geometry(sc.robot, space)
    l0, e = space.cable_parameters(space.nominal_vector()[None])
    y0 = nom.y.copy()
    _, jac, _, _, _ = compiled.residual(g, y0, l0, e)
    fd = np.empty_like(jac[0])
    for k in range(y0.size):
        step = 1e-6 * max(1.0, abs(y0[k]))
        yp, ym = y0.copy(), y0.copy()
        yp[k] += step
        ym[k] -= step
        fd[:, k] = (compiled.residual(g, yp, l0, e, jacobian=False)[0][0]
                    - compiled.residual(g, ym, l0, e, jacobian=False)[0][0]) / (2 * step)
    assert np.max(np.abs(fd - jac[0])) <= 1e-6 * max(1.0, np.max(np.abs(jac[0])))


def test_slack_and_nan_give_nan_not_a_crash(case):
    sc, nom, space = case
    g = compiled.geometry(sc.robot, space)
    l0, e = space.cable_parameters(space.nominal_vector()[None])
    y = np.vstack([nom.y, nom.y, nom.y])
    y[1, sc.robot.dof] = -1.0              # a pushing cable
    y[2, 0] = np.nan
    h = compiled.residual(g, y, l0, e)[0]
    assert np.all(np.isfinite(h[0])) and np.isnan(h[1]).any() and np.isnan(h[2]).any()
    _, conv, _ = compiled.newton(g, y[1:].copy(), space.nominal_vector()[None].repeat(2, 0),
                                 1e-13, 5)
    assert not conv.any()


def test_newton_matches_the_reference(case):
    sc, nom, space = case
    res = Residual(sc.robot)
    y, p = _points(sc, nom, space, 32, 1e-5, 2)
    yr, cr, ir = newton_batch_reference(res, space, y.copy(), p, 1e-11, 20)
    yc, cc, ic = newton_batch(res, space, y.copy(), p, 1e-11, 20)
    assert cr.all() and cc.all() and ir == ic
    np.testing.assert_allclose(yc, yr, rtol=1e-11, atol=1e-12)
    # the residual at the compiled solutions is at the float noise level
    l0, e = space.cable_parameters(p)
    hc = res.evaluate(yc, l0, e, jacobian=False).h
    assert np.max(np.abs(hc)) < 1e-8


def test_newton_updates_in_place_and_accepts_views(case):
    sc, nom, space = case
    res = Residual(sc.robot)
    y, p = _points(sc, nom, space, 4, 1e-6, 3)
    buf = y.copy()
    out, conv, _ = newton_batch(res, space, buf, p, 1e-11, 20)
    assert out is buf and conv.all() and not np.array_equal(buf, y)
    wide = np.zeros((4, 2 * y.shape[1]))
    wide[:, ::2] = y
    view = wide[:, ::2]                          # not contiguous
    newton_batch(res, space, view, p, 1e-11, 20)
    np.testing.assert_array_equal(wide[:, ::2], buf)


@pytest.mark.parametrize("deadline", [None, "past"])
def test_continuation_takes_the_reference_steps(case, deadline):
    """Nominal state to every vertex: the same accepted and halved steps, the same
    Newton count, the same segments in the same order, the same solutions."""
    import time

    sc, nom, space = case
    res = Residual(sc.robot)
    codes = np.arange(min(1 << space.m, 64))
    p_to = space.values_at_codes(codes)
    y0 = np.repeat(nom.y[None], len(codes), 0)
    p0 = np.repeat(space.nominal_vector()[None], len(codes), 0)
    dl = None if deadline is None else time.perf_counter() - 1.0
    ref = continue_batch_reference(res, space, y0, p0, p_to, None, deadline=dl)
    got = continue_batch(res, space, y0, p0, p_to, None, deadline=dl)
    assert (got.steps, got.halvings, got.newton_iterations) == \
        (ref.steps, ref.halvings, ref.newton_iterations)
    np.testing.assert_array_equal(got.success, ref.success)
    assert got.message == ref.message
    np.testing.assert_array_equal(got.segments.owner, ref.segments.owner)
    for f in ("y_a", "y_b", "p_a", "p_b"):
        np.testing.assert_allclose(getattr(got.segments, f), getattr(ref.segments, f),
                                   rtol=1e-11, atol=1e-12)
    ok = ref.success
    np.testing.assert_allclose(got.y[ok], ref.y[ok], rtol=1e-11, atol=1e-12)
    if deadline is None:
        assert ok.all() and got.steps > 0
    else:
        moving = np.any(p_to != p0, axis=1)     # a vertex at the nominal state is done
        assert moving.any() and not ok[moving].any() and ok[~moving].all()
        assert "time budget exhausted" in got.message


def test_continuation_round_limit_fails_the_unfinished(case):
    sc, nom, space = case
    res = Residual(sc.robot)
    p_to = space.values_at_codes([0])
    for fn in (continue_batch, continue_batch_reference):
        cr = fn(res, space, nom.y[None], space.nominal_vector()[None], p_to, None,
                max_rounds=1)
        # one round cannot both halve and finish; at most one step is taken
        assert cr.steps + cr.halvings <= 1
        if not cr.success[0]:
            assert "failed" in cr.message


def test_other_parameter_kinds_use_the_reference(case):
    sc, nom, space = case
    assert compiled.supports(space)

    class Custom(ParameterSpace):
        pass

    other = Custom(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    assert not compiled.supports(other)

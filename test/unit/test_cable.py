"""The Irvine cable model: closed form, limits, derivatives, sign facts, force bounds."""

import mpmath as mp
import numpy as np
import pytest
from scipy.integrate import quad

from cdpr_accuracy.model.cable import evaluate_cable, means

A0 = np.pi * 0.003 ** 2
W = 0.2219 * 9.81
mp.mp.dps = 50


def irvine_mp(fx, fz, l0, e, area, w):
    """The published closed form (corrected), in 50-digit arithmetic."""
    fx, fz, l0, e, area, w = (mp.mpf(float(v)) for v in (fx, fz, l0, e, area, w))
    ea = e * area
    x = fx * l0 / ea + fx / w * (mp.asinh(fz / fx) - mp.asinh((fz - w * l0) / fx))
    z = (fz * l0 / ea - w * l0 ** 2 / (2 * ea)
         + (mp.sqrt(fx ** 2 + fz ** 2) - mp.sqrt(fx ** 2 + (fz - w * l0) ** 2)) / w)
    return float(x), float(z)


def random_cables(rng, n):
    fx = 10 ** rng.uniform(-2, 3, n)
    fz = rng.uniform(-1, 1, n) * 10 ** rng.uniform(-2, 3, n)
    l0 = rng.uniform(0.05, 20.0, n)
    e = 10 ** rng.uniform(5, 11, n)
    w = W * 10 ** rng.uniform(-10, 1.5, n)
    return fx, fz, l0, e, w


def test_matches_published_closed_form_to_rounding():
    rng = np.random.default_rng(1)
    fx, fz, l0, e, w = random_cables(rng, 400)
    s = evaluate_cable(fx, fz, l0, e, A0, w)
    for i in range(len(fx)):
        x, z = irvine_mp(fx[i], fz[i], l0[i], e[i], A0, w[i])
        assert s.x[i] == pytest.approx(x, rel=1e-13, abs=1e-300)
        # z can be ~0 by cancellation of the terms; compare to the scale of its parts
        scale = l0[i] * (abs(fz[i]) / (e[i] * A0) + 1.0)
        assert abs(s.z[i] - z) <= 1e-13 * scale


def test_means_against_quadrature():
    rng = np.random.default_rng(2)
    fns = (lambda t: (1 + t * t) ** -0.5, lambda t: t * (1 + t * t) ** -0.5,
           lambda t: (1 + t * t) ** -1.5, lambda t: t * (1 + t * t) ** -1.5,
           lambda t: t * t * (1 + t * t) ** -1.5)
    for _ in range(200):
        b = rng.normal() * 10 ** rng.uniform(-3, 2)
        a = b + 10 ** rng.uniform(-6, 1.5)
        got = means(a, b)
        for f, g in zip(fns, got, strict=True):
            ref = quad(f, b, a, epsabs=0, epsrel=1e-13, limit=500)[0] / (a - b)
            assert float(g) == pytest.approx(ref, rel=1e-11, abs=1e-14)


def test_ideal_limit_is_straight_inextensible_cable():
    fx, fz, l0 = np.array([3.0, 0.2, 50.0]), np.array([4.0, -7.0, 1e-3]), np.array([2.0, 1.0, 3.0])
    s = evaluate_cable(fx, fz, l0, np.inf, A0, 0.0)
    tau = np.hypot(fx, fz)
    np.testing.assert_allclose(s.x, l0 * fx / tau, rtol=1e-15)
    np.testing.assert_allclose(s.z, l0 * fz / tau, rtol=1e-15)
    np.testing.assert_array_equal(s.tau_a, s.tau_b)


def test_elastic_limit():
    fx, fz, l0, e = 3.0, -4.0, 2.0, 1e6
    s = evaluate_cable(fx, fz, l0, e, A0, 0.0)
    k = l0 / (e * A0) + l0 / 5.0
    assert s.x == pytest.approx(k * fx, rel=1e-15)
    assert s.z == pytest.approx(k * fz, rel=1e-15)


@pytest.mark.parametrize("w_small", [1e-6, 1e-9, 1e-12, 1e-15])
def test_no_cancellation_near_the_massless_limit(w_small):
    # The closed form divides by w; the model must stay accurate as w -> 0.
    fx, fz, l0, e = 7.0, -3.0, 1.5, 2e9
    s = evaluate_cable(fx, fz, l0, e, A0, w_small)
    x, z = irvine_mp(fx, fz, l0, e, A0, w_small)
    assert s.x == pytest.approx(x, rel=2e-15)
    assert s.z == pytest.approx(z, rel=2e-15)
    # and converges to the elastic limit
    el = evaluate_cable(fx, fz, l0, e, A0, 0.0)
    assert abs(s.x - el.x) <= 10 * w_small * l0 ** 2 / fx + 1e-16


def test_z_zero_exactly_at_half_weight_and_sign():
    l0, e = 1.7, 5e6
    fz_half = W * l0 / 2
    s = evaluate_cable(12.0, fz_half, l0, e, A0, W)
    assert s.z == 0.0
    fz = np.linspace(-30, 30, 61)
    s = evaluate_cable(12.0, fz, l0, e, A0, W)
    np.testing.assert_array_equal(np.sign(s.z), np.sign(fz - fz_half))


def test_tensions_at_both_ends():
    s = evaluate_cable(5.0, 2.0, 3.0, 1e7, A0, W)
    assert s.tau_b == pytest.approx(np.hypot(5.0, 2.0))
    assert s.tau_a == pytest.approx(np.hypot(5.0, 2.0 - W * 3.0))


def _fd(fun, v, h):
    return (fun(v + h) - fun(v - h)) / (2 * h)


def test_analytic_derivatives_against_finite_differences():
    rng = np.random.default_rng(3)
    for _ in range(100):
        fx = 10 ** rng.uniform(-0.5, 2)
        fz = rng.uniform(-50, 50)
        l0 = rng.uniform(0.3, 5)
        e = 10 ** rng.uniform(6, 10)
        s = evaluate_cable(fx, fz, l0, e, A0, W)
        for name, val, attr in (("fx", fx, ("dx_dfx", "dz_dfx", "dtb_dfx", "dta_dfx")),
                                ("fz", fz, ("dx_dfz", "dz_dfz", "dtb_dfz", "dta_dfz")),
                                ("l0", l0, ("dx_dl0", "dz_dl0", None, "dta_dl0")),
                                ("e", e, ("dx_de", "dz_de", None, None))):
            args = {"fx": fx, "fz": fz, "l0": l0, "e": e}
            h = 1e-6 * max(1.0, abs(val))

            def f(v, key=name, args=args):
                a = dict(args)
                a[key] = v
                return evaluate_cable(a["fx"], a["fz"], a["l0"], a["e"], A0, W)

            for out, an in zip(("x", "z", "tau_b", "tau_a"), attr, strict=True):
                if an is None:
                    continue
                num = _fd(lambda v, out=out: getattr(f(v), out), val, h)
                ana = getattr(s, an)
                scale = abs(getattr(s, out)) / max(abs(val), 1e-12) + abs(ana)
                assert abs(num - ana) <= 1e-6 * scale, (name, out, num, ana)


def test_dx_dfx_positive_and_symmetric_jacobian():
    rng = np.random.default_rng(4)
    fx, fz, l0, e, w = random_cables(rng, 5000)
    s = evaluate_cable(fx, fz, l0, e, A0, w)
    assert np.all(s.dx_dfx > 0)
    assert np.all(s.dz_dfz > 0)
    # the cable compliance matrix is symmetric positive definite (potential)
    assert np.all(s.dx_dfx * s.dz_dfz - s.dx_dfz ** 2 > 0)


def test_signs_of_partials_are_constant_on_each_side_of_half_weight():
    l0, e = 2.0, 5e6
    half = W * l0 / 2
    fx = np.linspace(0.5, 40, 50)[:, None]
    for fz in (np.linspace(half - 30, half - 1e-3, 50), np.linspace(half + 1e-3, half + 30, 50)):
        s = evaluate_cable(fx, fz[None, :], l0, e, A0, W)
        for v in (s.dx_dfz, s.dz_dfz, s.dx_dfx):
            assert np.all(v > 0) or np.all(v < 0)


def test_nonpositive_horizontal_force_is_nan_not_a_number():
    s = evaluate_cable(np.array([0.0, -1.0]), 3.0, 1.0, 5e6, A0, W)
    assert np.all(np.isnan(s.x)) and np.all(np.isnan(s.z))

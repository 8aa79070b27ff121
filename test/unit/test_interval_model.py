"""The interval extension of the cable model against python-flint (arb) and floats."""

import flint
import numpy as np
import pytest
from test_interval import MODES, rounding

from cdpr_accuracy.certify.interval import IntervalArray as IA
from cdpr_accuracy.certify.interval_cable import PI, interval_cable, interval_cable_with_partials
from cdpr_accuracy.model.cable import evaluate_cable

flint.ctx.prec = 200
D, MU, G = 0.006, 0.2219, 9.81


def arb_cable(fx, fz, l0, e):
    """Published closed form and analytic partials in arb ball arithmetic."""
    fx, fz, l0, e = (flint.arb(float(v)) for v in (fx, fz, l0, e))
    area = flint.arb.pi() * flint.arb(D) ** 2 / 4
    w = flint.arb(MU) * flint.arb(G)
    ea = e * area
    a, b = fz / fx, (fz - w * l0) / fx
    x = fx * l0 / ea + fx / w * (a.asinh() - b.asinh())
    tb, ta = (fx ** 2 + fz ** 2).sqrt(), (fx ** 2 + (fz - w * l0) ** 2).sqrt()
    z = fz * l0 / ea - w * l0 ** 2 / (2 * ea) + (tb - ta) / w
    sa, sb = (1 + a ** 2).sqrt(), (1 + b ** 2).sqrt()
    g = lambda t, s: t.asinh() - t / s  # noqa: E731  antiderivative of t^2/s^3
    dx_dfx = l0 / ea + (g(a, sa) - g(b, sb)) / w
    dx_dfz = -(1 / sb - 1 / sa) / w
    dz_dfz = l0 / ea + (a / sa - b / sb) / w
    return x, z, dx_dfx, dx_dfz, dz_dfz


def inside(ball, iv_lo, iv_hi):
    return flint.arb(float(iv_lo)) <= ball and ball <= flint.arb(float(iv_hi))


@pytest.mark.parametrize("width", [0.0, 1e-9, 1e-4, 1e-2])
def test_cable_enclosures_contain_arb_values(width):
    rng = np.random.default_rng(int(width * 1e9) + 1)
    area = PI * IA(D) * IA(D) / 4.0
    w = IA(MU) * G
    for _ in range(40):
        c = np.array([10 ** rng.uniform(-0.5, 2), rng.uniform(-60, 60), rng.uniform(0.3, 4),
                      10 ** rng.uniform(5.5, 10)])
        r = width * np.abs(c)
        box = [IA(v - rv, v + rv) for v, rv in zip(c, r, strict=True)]
        nat, partials = interval_cable_with_partials(*box, area, w)
        encl = [nat.x, nat.z] + partials
        for _ in range(5):
            p = c + r * rng.uniform(-1, 1, 4)
            for ball, iv in zip(arb_cable(*p), encl, strict=True):
                assert inside(ball, iv.lo, iv.hi), (p, ball, iv)


def test_point_enclosure_is_tight_and_contains_the_float_model():
    rng = np.random.default_rng(9)
    fx = 10 ** rng.uniform(-1, 2.5, 500)
    fz = rng.uniform(-100, 100, 500)
    l0 = rng.uniform(0.1, 10, 500)
    e = 10 ** rng.uniform(5, 11, 500)
    area = PI * IA(D) * IA(D) / 4.0
    w = IA(MU) * G
    enc = interval_cable(IA(fx), IA(fz), IA(l0), IA(e), area, w)
    s = evaluate_cable(fx, fz, l0, e, np.pi * D ** 2 / 4, MU * G)
    for iv, val in ((enc.x, s.x), (enc.z, s.z)):
        scale = 1e-13 * (np.abs(val) + l0)
        assert np.all(iv.lo - scale <= val) and np.all(val <= iv.hi + scale)
        assert np.all(iv.hi - iv.lo <= 1e-11 * (np.abs(val) + l0))


def test_massless_and_inextensible_limits_in_intervals():
    """w = 0 and E = inf are handled by the interval model (no division by w)."""
    fx, fz, l0 = IA(3.0), IA(4.0), IA(2.0)
    enc = interval_cable(fx, fz, l0, IA(1e300, np.inf), IA(1e-5), IA(0.0))
    assert enc.x.lo <= 1.2 <= enc.x.hi and enc.z.lo <= 1.6 <= enc.z.hi
    assert enc.x.hi - enc.x.lo < 1e-14


def test_non_positive_horizontal_force_gives_the_whole_line():
    enc = interval_cable(IA(-1.0, 2.0), IA(1.0), IA(1.0), IA(5e6), IA(1e-5), IA(2.0))
    assert np.isinf(enc.x.lo) and np.isinf(enc.x.hi)


def test_monotone_vertex_enclosure_is_exact_and_sound():
    """On boxes with Fz on one side of w L0/2, (x, z) ranges come from two vertices:
    they contain sampled values and equal the sampled extremes up to sampling."""
    from cdpr_accuracy.certify.interval_cable import interval_cable_position

    rng = np.random.default_rng(21)
    area = PI * IA(D) * IA(D) / 4.0
    w = IA(MU) * G
    s_area, s_w = np.pi * D ** 2 / 4, MU * G
    tighter = 0
    for _ in range(60):
        l0c = rng.uniform(0.5, 3.0)
        half = s_w * l0c / 2
        side = rng.choice([-1.0, 1.0])
        fzc = half + side * rng.uniform(3.0, 40.0)
        c = np.array([10 ** rng.uniform(0, 1.5), fzc, l0c, 10 ** rng.uniform(6, 9)])
        r = np.array([0.05, 0.02, 0.01, 0.1]) * np.abs(c) * rng.uniform(0.1, 1.0, 4)
        box = [IA(v - rv, v + rv) for v, rv in zip(c, r, strict=True)]
        x, z = interval_cable_position(*box, area, w)
        nat = interval_cable(*box, area, w)
        assert x.lo >= nat.x.lo and x.hi <= nat.x.hi
        grid = [np.linspace(v - rv, v + rv, 5) for v, rv in zip(c, r, strict=True)]
        pts = np.stack(np.meshgrid(*grid, indexing="ij"), -1).reshape(-1, 4)
        s = evaluate_cable(pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 3], s_area, s_w)
        tol_x = 1e-12 * np.abs(s.x).max()
        assert x.lo - tol_x <= s.x.min() and s.x.max() <= x.hi + tol_x
        # exact: the sampled grid contains the extreme vertices
        assert x.hi - x.lo <= (s.x.max() - s.x.min()) * (1 + 1e-9) + 4 * tol_x
        tol_z = 1e-12 * (np.abs(s.z).max() + 1)
        assert z.lo - tol_z <= s.z.min() and s.z.max() <= z.hi + tol_z
        tighter += (x.hi - x.lo) < 0.99 * (nat.x.hi - nat.x.lo)
    assert tighter > 10          # the vertex evaluation beats the natural extension


def _arb_cable_xz(fx, fz, l0, kappa):
    """x, z of the published closed form in arb at arb arguments (kappa = 1/E)."""
    area = flint.arb.pi() * flint.arb(D) ** 2 / 4
    w = flint.arb(MU) * flint.arb(G)
    c = kappa / area
    a, b = fz / fx, (fz - w * l0) / fx
    x = fx * l0 * c + fx / w * (a.asinh() - b.asinh())
    tb, ta = (fx ** 2 + fz ** 2).sqrt(), (fx ** 2 + (fz - w * l0) ** 2).sqrt()
    z = (fz * l0 - w * l0 ** 2 / 2) * c + (tb - ta) / w
    return x, z


def _arb_hessian(v):
    """Second derivatives of (x, z) in the slope coordinates (Fx, t = Fz/Fx, kappa, L0)
    by central differences of the arb closed form at 500-bit precision (step 1e-20,
    relative for kappa: truncation ~1e-40, rounding ~1e-100)."""
    old_prec, flint.ctx.prec = flint.ctx.prec, 500
    try:
        return _arb_hessian_at(v)
    finally:
        flint.ctx.prec = old_prec


def _arb_hessian_at(v):
    h = flint.arb("1e-20")
    base = [flint.arb(float(t)) for t in v]
    out = np.empty((2, 4, 4), dtype=object)
    for i in range(4):
        for j in range(4):
            acc = [flint.arb(0), flint.arb(0)]
            for si, sj, sign in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)):
                p = list(base)
                p[i] = p[i] + si * h * (1 if i != 2 else base[2])
                p[j] = p[j] + sj * h * (1 if j != 2 else base[2])
                xz = _arb_cable_xz(p[0], p[0] * p[1], p[3], p[2])   # (Fx, Fz, L0, kappa)
                acc = [acc[k] + sign * xz[k] for k in range(2)]
            scale = 4 * h * h * (1 if i != 2 else base[2]) * (1 if j != 2 else base[2])
            out[0, i, j], out[1, i, j] = acc[0] / scale, acc[1] / scale
    return out


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("width", [0.0, 1e-6, 1e-3])
def test_cable_hessian_enclosure_contains_arb_values(width, mode):
    """The cable block of the planar Hessian of H in slope coordinates (rows x_1, z_1;
    columns Fx_1, t_1, kappa_1, L0_1) over random boxes contains arb values at random
    points inside."""
    from pathlib import Path

    from cdpr_accuracy.certify.interval_residual import IntervalResidual
    from cdpr_accuracy.certify.slope_hessian import planar_slope_hessian
    from cdpr_accuracy.model.scenario import load_scenario

    sc = load_scenario(Path(__file__).resolve().parents[2] / "config" /
                       "merlet2019_planar.yaml")
    ires = IntervalResidual(sc.robot)
    qvars = [("E", 0), ("L0", 0)]
    cols = [3, 7, 11, 12]                      # Fx_1, t_1, kappa_1, L0_1
    rng = np.random.default_rng(int(width * 1e7) + 5)
    y0 = np.array([0.0, -0.2, 0.0, 11.0, 11.0, 9.7, 9.7, -1.8, -1.8, 1.54, 1.54])
    for _ in range(6):
        c = np.array([10 ** rng.uniform(0, 1.5), rng.uniform(-4, 4), rng.uniform(0.5, 3),
                      1.0 / 10 ** rng.uniform(6, 9)])             # Fx, t, L0, kappa
        r = width * np.abs(c)
        y_lo, y_hi = y0.copy(), y0.copy()
        y_lo[3], y_hi[3] = c[0] - r[0], c[0] + r[0]
        y_lo[7], y_hi[7] = c[1] - r[1], c[1] + r[1]
        l0 = IA(np.r_[c[2] - r[2], 1.4, 1.15, 1.15], np.r_[c[2] + r[2], 1.4, 1.15, 1.15])
        kap = IA(c[3] - r[3], c[3] + r[3])
        e = 1.0 / kap
        e_box = IA(np.r_[e.lo, 5e6, 5e6, 5e6], np.r_[e.hi, 5e6, 5e6, 5e6])
        with rounding(mode):                       # the compiled cable block, in every mode
            hs = planar_slope_hessian(ires, IA(y_lo, y_hi)[None], l0[None], e_box[None], qvars)
        for _ in range(3):
            p = c + r * rng.uniform(-1, 1, 4)
            ref = _arb_hessian([p[0], p[1], p[3], p[2]])
            for row, k in ((0, 0), (4, 1)):
                for a in range(4):
                    for b in range(4):
                        lo, hi = hs.lo[0, row, cols[a], cols[b]], hs.hi[0, row, cols[a], cols[b]]
                        val = ref[k, a, b]
                        tol = 1e-12 * (1 + abs(float(val.mid())))
                        assert flint.arb(float(lo)) - tol <= val <= flint.arb(float(hi)) + tol, \
                            (row, a, b, float(val.mid()), lo, hi)

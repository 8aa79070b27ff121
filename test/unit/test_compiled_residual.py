"""The compiled interval residual against the numpy interval residual (overlapping,
never noticeably wider) and against an arb evaluation of H and its Jacobians written
here from the model (closed-form Rodrigues rotation, the published cable), at random
points of random boxes, in every rounding mode."""

from pathlib import Path

import flint
import numpy as np
import pytest
from test_interval import MODES, rounding

from cdpr_accuracy.analysis import nominal_state
from cdpr_accuracy.certify.interval import IntervalArray as IA
from cdpr_accuracy.certify.interval_residual import IntervalResidual
from cdpr_accuracy.model.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config"
ROBOTS = ["merlet2019_planar", "cogiro", "ipanema3"]
FIELDS = ("h", "jac", "jac_l0", "jac_e", "jac_k")


def _setup(name):
    sc = load_scenario(CONFIG / f"{name}.yaml")
    nom = nominal_state(sc.robot, sc.nominal.pose, sc.nominal.lengths, sc.nominal.redundancy)
    return sc.robot, nom


def _boxes(robot, nom, seed, batch, widths=(0.0, 1e-9, 1e-6, 1e-3)):
    rng = np.random.default_rng(seed)
    c = nom.y[None] * (1 + 1e-3 * rng.standard_normal((batch, nom.y.size)))
    c[:, :robot.dof] += 1e-3 * rng.standard_normal((batch, robot.dof))
    r = (np.abs(c) + 1e-3) * rng.choice(widths, c.shape)
    y = IA(c - r * rng.random(c.shape), c + r * rng.random(c.shape))
    lc = np.repeat(nom.lengths[None], batch, 0) * (1 + 1e-4 * rng.standard_normal((batch, 1)))
    lw = lc * rng.choice([0.0, 1e-6, 1e-4], lc.shape)
    l0 = IA(lc - lw, lc + lw)
    e0 = 10 ** rng.uniform(6, 11, (batch, 1))
    ew = e0 * rng.choice([0.0, 1e-6, 0.2], (batch, robot.n_cables))
    e = IA(e0 - ew, e0 + ew)
    return y, l0, e


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("jacobian", [True, False])
def test_compiled_residual_matches_the_numpy_reference(name, jacobian):
    robot, nom = _setup(name)
    y, l0, e = _boxes(robot, nom, 3, 40)
    got = IntervalResidual(robot, compiled=True).evaluate(y, l0, e, jacobian)
    ref = IntervalResidual(robot, compiled=False).evaluate(y, l0, e, jacobian)
    compared = 0
    for f in FIELDS:
        g, r = getattr(got, f), getattr(ref, f)
        if f == "jac" and not jacobian:
            assert g is None and r is None
            continue
        assert g.shape == r.shape, f
        assert np.all((g.lo <= r.hi) & (r.lo <= g.hi)), f            # they overlap
        wg, wr = g.hi - g.lo, r.hi - r.lo
        scale = np.maximum(np.abs(r.lo), np.abs(r.hi)) + wr
        # never noticeably wider (sums are rounded term by term instead of a priori)
        assert np.all(wg <= wr * (1 + 1e-6) + 1e-12 * scale + 1e-300), f
        assert np.all(np.abs(g.lo - r.lo) <= 1e-9 * scale + 1e-300), f
        assert np.all(np.abs(g.hi - r.hi) <= 1e-9 * scale + 1e-300), f
        compared += g.size
    assert compared > 40 * robot.n_cables


def test_planar_out_of_plane_terms_are_exact_zeros():
    robot, nom = _setup("merlet2019_planar")
    y, l0, e = _boxes(robot, nom, 4, 16)
    got = IntervalResidual(robot, compiled=True).evaluate(y, l0, e)
    ref = IntervalResidual(robot, compiled=False).evaluate(y, l0, e)
    zero_ref = (ref.jac.lo == 0) & (ref.jac.hi == 0)
    zero_got = (got.jac.lo == 0) & (got.jac.hi == 0)
    assert np.all(zero_got[zero_ref])            # every exact zero of the reference
    assert zero_got.sum() >= zero_ref.sum()


# -- arb --------------------------------------------------------------------------------
def _a(x):
    return flint.arb(float(x))


def _arb_rotation(r):
    t2 = r[0] ** 2 + r[1] ** 2 + r[2] ** 2
    k = [[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]]
    k2 = [[sum(k[i][m] * k[m][j] for m in range(3)) for j in range(3)] for i in range(3)]
    if t2 == 0:
        s1, s2 = flint.arb(1), flint.arb(0.5)
    else:
        t = t2.sqrt()
        s1, s2 = t.sin() / t, (1 - t.cos()) / t2
    return [[(1 if i == j else 0) + s1 * k[i][j] + s2 * k2[i][j] for j in range(3)]
            for i in range(3)]


def arb_residual(robot, y, l0, e):
    """H(y; L0, E) in arb (y, l0, e: arb lists)."""
    n, dof = robot.n_cables, robot.dof
    pose = y[:dof]
    if robot.planar:                    # (x, z, theta) -> position (x, 0, z), r = (0, -theta, 0)
        p, r = [pose[0], flint.arb(0), pose[1]], [flint.arb(0), -pose[2], flint.arb(0)]
    else:
        p, r = pose[0:3], pose[3:6]
    rot = _arb_rotation(r)
    g = _a(robot.gravity)
    rows_x, rows_z = [], []
    force = [flint.arb(0)] * 3
    moment = [flint.arb(0)] * 3
    for i, cab in enumerate(robot.cables):
        b = [_a(v) for v in robot.attachments[i]]
        a = [_a(v) for v in robot.anchors[i]]
        rb = [sum((rot[j][m] * b[m] for m in range(3)), flint.arb(0)) for j in range(3)]
        d = [p[j] + rb[j] - a[j] for j in range(3)]
        xh = (d[0] ** 2 + d[1] ** 2).sqrt()
        fx, fz = y[dof + i], y[dof + n + i]
        area = flint.arb.pi() * _a(cab.diameter) ** 2 / 4
        w = _a(cab.linear_density) * g
        ea = e[i] * area
        aa, bb = fz / fx, (fz - w * l0[i]) / fx
        x = fx * l0[i] / ea + fx / w * (aa.asinh() - bb.asinh())
        tb, ta = (fx ** 2 + fz ** 2).sqrt(), (fx ** 2 + (fz - w * l0[i]) ** 2).sqrt()
        z = fz * l0[i] / ea - w * l0[i] ** 2 / (2 * ea) + (tb - ta) / w
        rows_x.append(x - xh)
        rows_z.append(z - d[2])
        f = [-fx * d[0] / xh, -fx * d[1] / xh, -fz]
        force = [force[j] + f[j] for j in range(3)]
        cr = [rb[1] * f[2] - rb[2] * f[1], rb[2] * f[0] - rb[0] * f[2], rb[0] * f[1] - rb[1] * f[0]]
        moment = [moment[j] + cr[j] for j in range(3)]
    force[2] = force[2] - _a(robot.mass) * g
    eq6 = force + moment
    eq = [eq6[0], eq6[2], eq6[4]] if robot.planar else eq6
    return rows_x + rows_z + eq


def _arb_derivatives(robot, y, l0, e, which):
    """Central differences (step 1e-25, relative for E; 300 bits) of H in arb: the
    truncation error is about 1e-50 times the third derivatives.
    """
    old, flint.ctx.prec = flint.ctx.prec, 300
    try:
        h = flint.arb("1e-25")
        args = {"y": [_a(v) for v in y], "l0": [_a(v) for v in l0], "e": [_a(v) for v in e]}
        base = args[which]
        cols = []
        for j in range(len(base)):
            step = h * (base[j] if which == "e" else 1)
            out = []
            for sgn in (1, -1):
                moved = dict(args)
                moved[which] = list(base)
                moved[which][j] = base[j] + sgn * step
                out.append(arb_residual(robot, moved["y"], moved["l0"], moved["e"]))
            cols.append([(u - v) / (2 * step) for u, v in zip(out[0], out[1], strict=True)])
        return cols                                       # cols[j][i] = dH_i / dq_j
    finally:
        flint.ctx.prec = old


def _inside(ball, lo, hi, slack=0.0):
    """``ball`` within ``[lo, hi]``, widened by ``slack`` relative to ``1 + |ball|``
    (the truncation error of a central difference, outside arb's ball).
    """
    tol = flint.arb(slack) * (1 + abs(ball.mid()))
    return _a(lo) - tol <= ball and ball <= _a(hi) + tol


def _points(rng, box: IA, k):
    lo, hi = box.lo, box.hi
    pts = [lo, hi] + [lo + (hi - lo) * rng.random(lo.shape) for _ in range(k)]
    return [np.clip(p, lo, hi) for p in pts]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ["merlet2019_planar", "cogiro"])
def test_compiled_residual_contains_arb_values_in_every_rounding_mode(name, mode):
    flint.ctx.prec = 200
    robot, nom = _setup(name)
    ires = IntervalResidual(robot, compiled=True)
    y, l0, e = _boxes(robot, nom, 11, 6)
    with rounding(mode):
        ev = ires.evaluate(y, l0, e)
    rng = np.random.default_rng(12)
    checked_h = checked_j = 0
    for b in range(y.shape[0]):
        pts = zip(_points(rng, y[b], 1), _points(rng, l0[b], 1), _points(rng, e[b], 1),
                  strict=True)
        for k, (py, pl, pe) in enumerate(pts):
            hv = arb_residual(robot, [_a(v) for v in py], [_a(v) for v in pl],
                              [_a(v) for v in pe])
            for i, ball in enumerate(hv):
                assert _inside(ball, ev.h.lo[b, i], ev.h.hi[b, i]), (mode, b, i)
                checked_h += 1
            if k != 2 or b % 2:                # derivatives at one interior point per box
                continue
            for which, enc in (("y", ev.jac), ("l0", ev.jac_l0), ("e", ev.jac_e)):
                cols = _arb_derivatives(robot, py, pl, pe, which)
                for j, col in enumerate(cols):
                    for i, ball in enumerate(col):
                        assert _inside(ball, enc.lo[b, i, j], enc.hi[b, i, j], 1e-40), (
                            mode, which, b, i, j, enc.lo[b, i, j], enc.hi[b, i, j], ball)
                        checked_j += 1
    assert checked_h == 6 * 3 * ires.size
    assert checked_j == 3 * ires.size * (ires.size + 2 * robot.n_cables)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_point_krawczyk_matches_the_numpy_operator(name, mode, monkeypatch):
    """The point Krawczyk test (krawczyk_test) with the compiled residual and image against
    the numpy ones, on boxes of radius 1e-12 to 1e-2 around the nominal solution and
    parameter boxes from points to +-1 %: the same boxes proven, the images overlapping
    and of the same width up to rounding."""
    from cdpr_accuracy.certify import krawczyk
    from cdpr_accuracy.certify.krawczyk import krawczyk_test, preconditioners
    from cdpr_accuracy.kinematics.residual import Residual

    # the compiled image for every robot here (the analyses use it up to 16 unknowns)
    monkeypatch.setattr(krawczyk, "COMPILED_IMAGE_MAX_UNKNOWNS", 64)

    robot, nom = _setup(name)
    radii = np.array([1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2])
    batch = len(radii) * 3
    rel = np.repeat(radii, 3)
    prel = np.tile([0.0, 1e-9, 1e-2], len(radii))
    c = np.repeat(nom.y[None], batch, 0)
    r = rel[:, None] * (1 + np.abs(c))
    box = IA(c - r, c + r)
    l0c = np.repeat(nom.lengths[None], batch, 0)
    e0 = np.repeat(robot.young_moduli[None], batch, 0)
    l0 = IA(l0c * (1 - prel[:, None]), l0c * (1 + prel[:, None]))
    e = IA(e0 * (1 - prel[:, None]), e0 * (1 + prel[:, None]))
    precond, good = preconditioners(Residual(robot).evaluate(c, l0c, e0).jac)
    assert good.all()
    with rounding(mode):
        got = krawczyk_test(IntervalResidual(robot, compiled=True), box, c, l0, e, precond)
        ref = krawczyk_test(IntervalResidual(robot, compiled=False), box, c, l0, e, precond)
    np.testing.assert_array_equal(got.ok, ref.ok)
    # point parameters and boxes of 1e-10 to 1e-6 are proven; +-1 % of the parameters moves the
    # solution out of the small boxes
    assert got.ok[[3, 6, 9]].all() and not got.ok[[2, 5, 8]].any()
    fin = np.isfinite(ref.image.lo) & np.isfinite(ref.image.hi)
    assert np.all((got.image.lo <= ref.image.hi) & (ref.image.lo <= got.image.hi))
    wg, wr = (got.image.hi - got.image.lo)[fin], (ref.image.hi - ref.image.lo)[fin]
    scale = np.maximum(np.abs(ref.image.lo), np.abs(ref.image.hi))[fin]
    # never wider (tighter by up to ~1e-13 on the tiny boxes: the numpy operator's
    # midpoint-radius products add an a-priori rounding bound)
    assert np.all(wg <= wr * (1 + 1e-6) + 1e-14 * scale + 1e-300)
    assert np.all(wg >= 0.5 * wr - 1e-12 * scale)
    assert fin.sum() > batch

"""The compiled interval cable against the numpy interval cable (bit-identical in
round-to-nearest, never wider) and against arb (in every rounding mode)."""

from pathlib import Path

import flint
import numpy as np
import pytest
from numpy_libm import in_child, matches_libm, rerun
from test_interval import MODES, rounding
from test_interval_model import MU, D, G, arb_cable, inside

from cdpr_accuracy.analysis import nominal_state
from cdpr_accuracy.certify import compiled_cable as cc
from cdpr_accuracy.certify.interval import IntervalArray as IA
from cdpr_accuracy.certify.interval_cable import PI, IntervalCable, interval_cable_with_partials
from cdpr_accuracy.certify.interval_residual import IntervalResidual
from cdpr_accuracy.model.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config"
NAMES = list(IntervalCable.__dataclass_fields__) + ["p_dx_dfx", "p_dx_dfz", "p_dz_dfz"]


def boxes(seed, batch, n=4, slack=False):
    rng = np.random.default_rng(seed)

    def box(c, rel):
        w = np.abs(c) * rng.choice(rel, c.shape)
        return IA(c - w * rng.random(c.shape), c + w * rng.random(c.shape))

    fxc = 10 ** rng.uniform(-1, 3, (batch, n))
    if slack:
        fxc[rng.random((batch, n)) < 0.2] *= -1       # a pushing cable: no enclosure
    fx = box(fxc, [0, 1e-9, 1e-4, 1e-2, 0.3])
    fz = box(rng.uniform(-1e3, 1e3, (batch, n)), [0, 1e-9, 1e-4, 1e-2, 0.3])
    l0 = box(rng.uniform(0.3, 5, (batch, n)), [0, 1e-9, 1e-3])
    e = box(10 ** rng.uniform(5.5, 11, (batch, n)), [0, 1e-6, 0.2])
    return fx, fz, l0, e


def cable_data(n, inextensible=False, massless=False):
    area = PI * IA(np.full(n, D)).sqr() / 4.0
    w = IA(np.full(n, 0.0 if massless else MU)) * G
    return area, w


def reference(fx, fz, l0, e, area, w):
    nat, parts = interval_cable_with_partials(fx, fz, l0, e, area, w)
    return [getattr(nat, f) for f in IntervalCable.__dataclass_fields__] + parts


@pytest.mark.parametrize("seed,slack,massless", [(1, False, False), (2, True, False),
                                                 (3, False, True)])
def test_bit_identical_to_the_numpy_cable(seed, slack, massless, request):
    """Bit for bit the numpy cable in round-to-nearest; where numpy's own SIMD versions
    of arcsinh and log1p differ from libm, in a child process whose numpy uses libm
    (numpy_libm; the arb tests below hold in this process)."""
    if not matches_libm():
        assert not in_child()                # the child's numpy must be libm's
        rerun(request.node.nodeid)
        return
    fx, fz, l0, e = boxes(seed, 24, slack=slack)         # 2 x 96 elements: nextafter path
    area, w = cable_data(4, massless=massless)
    out = cc.cable_with_partials(fx, fz, l0, e, area, w)
    for j, ref in enumerate(reference(fx, fz, l0, e, area, w)):
        np.testing.assert_array_equal(out[..., j, 0], ref.lo, err_msg=NAMES[j])
        np.testing.assert_array_equal(out[..., j, 1], ref.hi, err_msg=NAMES[j])
    if slack:
        bad = ~(fx.lo > 0)
        assert bad.any() and np.all(out[bad][:, :, 0] == -np.inf)


def test_never_wider_than_the_numpy_cable_on_large_batches(monkeypatch):
    """Beyond 512 elements the numpy core rounds with the branch-free formula (up to two
    ulps; its compiled elementwise kernels switched off here, as with
    CDPR_ACCURACY_KERNELS=numpy); the compiled cable always steps one ulp. Its
    enclosures are never wider; an intermediate bound a few ulps tighter can select
    another side of an intersection, so a bound may lie a few ulps beyond numpy's (both
    are enclosures: the arb test below is the soundness check)."""
    from cdpr_accuracy.certify.interval import kernels

    fx, fz, l0, e = boxes(4, 400)
    area, w = cable_data(4)
    out = cc.cable_with_partials(fx, fz, l0, e, area, w)
    monkeypatch.setattr(kernels, "COMPILED", False)
    refs = reference(fx, fz, l0, e, area, w)
    tighter = 0
    for j, ref in enumerate(refs):
        lo, hi = out[..., j, 0], out[..., j, 1]
        fin = np.isfinite(ref.lo) & np.isfinite(ref.hi)
        width, ref_width = (hi - lo)[fin], (ref.hi - ref.lo)[fin]
        assert np.all(width <= ref_width), NAMES[j]
        beyond = np.maximum(ref.lo - lo, hi - ref.hi)[fin]
        assert np.all(beyond <= 1e-13 * ref_width), NAMES[j]
        assert np.array_equal(np.isfinite(lo), np.isfinite(ref.lo)), NAMES[j]
        tighter += int(np.sum(width < ref_width))
    assert tighter > 0


@pytest.mark.parametrize("mode", MODES)
def test_contains_arb_values_in_every_rounding_mode(mode):
    flint.ctx.prec = 200
    rng = np.random.default_rng(17)
    area, w = cable_data(1)
    checked = 0
    for width in (0.0, 1e-9, 1e-4, 1e-2):
        for _ in range(15):
            c = np.array([10 ** rng.uniform(-0.5, 2), rng.uniform(-60, 60),
                          rng.uniform(0.3, 4), 10 ** rng.uniform(5.5, 10)])
            r = width * np.abs(c)
            box = [IA(np.array([[v - rv]]), np.array([[v + rv]])) for v, rv in zip(c, r,
                                                                                    strict=True)]
            with rounding(mode):
                out = cc.cable_with_partials(*box, area, w)[0, 0]
            rows = [0, 1, cc.N_NATURAL, cc.N_NATURAL + 1, cc.N_NATURAL + 2]
            for _ in range(4):
                p = c + r * rng.uniform(-1, 1, 4)
                for ball, j in zip(arb_cable(*p), rows, strict=True):
                    assert inside(ball, out[j, 0], out[j, 1]), (mode, p, NAMES[j], out[j])
                    checked += 1
    assert checked == 4 * 15 * 4 * 5


@pytest.mark.parametrize("name", ["merlet2019_planar", "cogiro"])
def _removed(name):
    sc = load_scenario(CONFIG / f"{name}.yaml")
    nom = nominal_state(sc.robot, sc.nominal.pose, sc.nominal.lengths, sc.nominal.redundancy)
    rng = np.random.default_rng(5)
    batch = 8
    c = nom.y[None] * (1 + 1e-3 * rng.standard_normal((batch, nom.y.size)))
    r = np.abs(c) * 10.0 ** rng.uniform(-9, -3, c.shape)
    y = IA(c - r, c + r)
    l0 = IA(np.repeat(nom.lengths[None], batch, 0) * (1 - 1e-4),
            np.repeat(nom.lengths[None], batch, 0) * (1 + 1e-4))
    e = IA(np.full((batch, sc.robot.n_cables), 4e6), np.full((batch, sc.robot.n_cables), 5e6))
    got = IntervalResidual(sc.robot).evaluate(y, l0, e)
    ref = IntervalResidual(sc.robot, compiled=False).evaluate(y, l0, e)
    for f in ("h", "jac", "jac_l0", "jac_e", "jac_k"):
        np.testing.assert_array_equal(getattr(got, f).lo, getattr(ref, f).lo, err_msg=f)
        np.testing.assert_array_equal(getattr(got, f).hi, getattr(ref, f).hi, err_msg=f)

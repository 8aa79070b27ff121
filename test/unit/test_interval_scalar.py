"""The compiled scalar interval operations: bit-identical to the numpy interval core and
containing python-flint arb's exact values, on random and adversarial inputs, in every
IEEE rounding mode."""

import math

import numpy as np
import pytest

flint = pytest.importorskip("flint")
from flint import arb, ctx  # noqa: E402
from numpy_libm import in_child, matches_libm, rerun  # noqa: E402
from test_interval import MODES, rounding  # noqa: E402  (the IEEE mode switch)

from cdpr_accuracy.certify.interval import IntervalArray as IA  # noqa: E402
from cdpr_accuracy.certify.interval import asinh as ia_asinh  # noqa: E402
from cdpr_accuracy.certify.interval import log1p_over_x as ia_psi  # noqa: E402
from cdpr_accuracy.certify.interval import scalar as sc  # noqa: E402

INF = math.inf
MAX = float(np.finfo(float).max)
ETA = 5e-324
TINY = 2.2250738585072014e-308
SPECIAL = [0.0, -0.0, ETA, -ETA, 3 * ETA, TINY, -TINY, 1e-300, -1e-300, 1e-17, -1e-17,
           1e-9, -1e-9, 0.5, 1.0, -1.0, 2.0, 1.0 + 2.0**-52, 1.0 - 2.0**-53, 3.0, 1e8,
           1e16, -1e16, 1e150, 1e300, -1e300, MAX, -MAX]


def _values(rng, count):
    mag = 10.0 ** rng.uniform(-320, 308, count)
    out = np.where(rng.random(count) < 0.5, -1, 1) * mag
    small = rng.uniform(-10, 10, count)
    pick = rng.random(count)
    out = np.where(pick < 0.3, small, out)
    spec = np.array(SPECIAL)[rng.integers(0, len(SPECIAL), count)]
    return np.where(pick > 0.8, spec, out)


def intervals(seed, count=400, lo_min=-INF, with_inf=True):
    """(lo, hi) pairs: random magnitudes, small values, special values, points,
    half-infinite and entire intervals."""
    rng = np.random.default_rng(seed)
    a, b = _values(rng, count), _values(rng, count)
    a = np.maximum(a, lo_min)
    b = np.maximum(b, lo_min)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    point = rng.random(count) < 0.15
    hi = np.where(point, lo, hi)
    if with_inf:
        k = rng.random(count)
        lo = np.where(k < 0.04, -INF, lo)
        hi = np.where(k > 0.96, INF, hi)
    return list(zip(lo.tolist(), hi.tolist(), strict=True))


def points(lo, hi):
    """Finite points of [lo, hi]: its finite ends and an interior point."""
    out = [v for v in (lo, hi) if math.isfinite(v)]
    if math.isfinite(lo) and math.isfinite(hi):
        m = 0.5 * lo + 0.5 * hi
        out.append(min(max(m, lo), hi))
    return out


def _encloses(lo, hi, y):
    if math.isnan(lo) or math.isnan(hi):
        return False
    return (lo == -INF or bool(arb(lo) <= y)) and (hi == INF or bool(y <= arb(hi)))


def encloses(lo, hi, thunk):
    """Certainly lo <= thunk() <= hi, the arb value computed at increasing precision
    until decided (sums of far-apart magnitudes need more than 1000 bits)."""
    old = ctx.prec
    try:
        for prec in (200, 1200, 6000):
            ctx.prec = prec
            if _encloses(lo, hi, thunk()):
                return True
        return False
    finally:
        ctx.prec = old


def same(a, b, mode="nearest"):
    """Bit-identical bounds in round-to-nearest (NaN equals NaN, -0.0 equals 0.0).

    In the directed modes the compiled bounds may differ from the numpy core's by two
    ulps (two roundings in one formula): LLVM rewrites such as ``1 - x c -> 1 + x (-c)``
    assume round-to-nearest. Each
    bound is still one faithful rounding of the same exact operation, stepped one ulp
    outward, so it stays valid; the arb checks below are the proof of that.
    """
    if mode == "nearest":
        return all((x == y) or (math.isnan(x) and math.isnan(y))
                   for x, y in zip(a, b, strict=True))
    (gl, gh), (rl, rh) = a, b
    if math.isnan(rl):
        return math.isnan(gl) and math.isnan(gh)
    return near(gl, rl) and near(gh, rh)


def near(x, y, ulps=2):
    """x within ``ulps`` ulps of y (a formula of two roundings, each rewritten)."""
    lo = hi = y
    for _ in range(ulps):
        lo, hi = np.nextafter(lo, -INF), np.nextafter(hi, INF)
    return bool(lo <= x <= hi)


BINARY = {
    "add": (sc.iadd, lambda x, y: x + y, lambda x, y: x + y),
    "sub": (sc.isub, lambda x, y: x - y, lambda x, y: x - y),
    "mul": (sc.imul, lambda x, y: x * y, lambda x, y: x * y),
    "div": (sc.idiv, lambda x, y: x / y, lambda x, y: x / y),
}


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("op", sorted(BINARY))
def test_binary_operations(op, mode):
    ctx.prec = 200
    fn, ia_fn, exact = BINARY[op]
    xs, ys = intervals(1 + len(op)), intervals(100 + len(op))
    checked = 0
    with np.errstate(all="ignore"):
        for (al, ah), (bl, bh) in zip(xs, ys, strict=True):
            with rounding(mode):
                got = fn(al, ah, bl, bh)
                ref = ia_fn(IA(np.array([al]), np.array([ah])), IA(np.array([bl]), np.array([bh])))
            assert same(got, (ref.lo[0], ref.hi[0]), mode), (op, mode, (al, ah), (bl, bh), got, ref)
            if op == "div" and bl <= 0.0 <= bh:
                assert got == (-INF, INF)
                continue
            for x in points(al, ah):
                for y in points(bl, bh):
                    assert encloses(*got, lambda x=x, y=y: exact(arb(x), arb(y))), \
                        (op, mode, x, y, got)
                    checked += 1
    assert checked > 1000


UNARY = {
    "sqr": (sc.isqr, lambda v: v.sqr(), lambda x: x * x, -INF),
    "sqrt": (sc.isqrt, lambda v: v.sqrt(), lambda x: x.sqrt(), 0.0),
    "asinh": (sc.iasinh, ia_asinh, lambda x: x.asinh(), -INF),
    "log1p_over_x": (sc.ilog1p_over_x, ia_psi,
                     lambda x: arb(1) if x == 0 else x.log1p() / x, -1.0),
}


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("op", sorted(UNARY))
def test_unary_operations(op, mode, request):
    """Each unary operation against the numpy core (bit for bit in round-to-nearest,
    in a child process whose numpy uses libm where numpy's own SIMD versions of the
    transcendental functions differ: numpy_libm) and against arb."""
    fn, ia_fn, exact, lo_min = UNARY[op]
    strict = mode != "nearest" or op not in ("asinh", "log1p_over_x") or matches_libm()
    assert strict or not in_child()          # the child's numpy must be libm's
    xs = intervals(7 + len(op), lo_min=lo_min)
    # values where the series and the direct formula of log1p(x)/x meet, near -1
    xs += [(-1e-8, 1e-8), (-1.0000001e-8, -0.99999e-8), (1e-8, 1e-8), (-1.0, -0.5),
           (-1 + 2.0**-53, 0.0), (-0.0, 0.0), (5e-324, 5e-324), (1e-300, 1e300)]
    checked = 0
    with np.errstate(all="ignore"):
        for al, ah in xs:
            with rounding(mode):
                got = fn(al, ah)
                ref = ia_fn(IA(np.array([al]), np.array([ah])))
            assert not strict or same(got, (ref.lo[0], ref.hi[0]), mode), \
                (op, mode, (al, ah), got, ref)
            for x in points(al, ah):
                if (op == "log1p_over_x" and x <= -1.0) or (op == "sqrt" and x < 0.0):
                    continue                   # outside the domain
                assert encloses(*got, lambda x=x: exact(arb(x))), (op, mode, x, got)
                checked += 1
    assert checked > 300
    if not strict:
        rerun(request.node.nodeid)


@pytest.mark.parametrize("mode", MODES)
def test_set_operations_and_midpoint(mode):
    xs, ys = intervals(21), intervals(22)
    with np.errstate(all="ignore"), rounding(mode):
        for (al, ah), (bl, bh) in zip(xs, ys, strict=True):
            a, b = IA(np.array([al]), np.array([ah])), IA(np.array([bl]), np.array([bh]))
            h, i = a.hull(b), a.intersect(b)
            assert same(sc.ihull(al, ah, bl, bh), (h.lo[0], h.hi[0]), mode)
            assert same(sc.iintersect(al, ah, bl, bh), (i.lo[0], i.hi[0]), mode)
            m = sc.imid(al, ah)
            assert m == a.mid()[0] and al <= m <= ah and math.isfinite(m)


def test_nan_is_absorbing():
    nan = math.nan
    for fn in (sc.iadd, sc.isub, sc.imul, sc.idiv):
        assert all(math.isnan(v) for v in fn(nan, nan, 1.0, 2.0))
        assert all(math.isnan(v) for v in fn(1.0, 2.0, nan, nan)) or fn is sc.idiv
    for fn in (sc.isqr, sc.isqrt, sc.iasinh, sc.ilog1p_over_x):
        assert all(math.isnan(v) for v in fn(nan, nan))
    assert all(math.isnan(v) for v in sc.isqrt(-2.0, -1.0))
    assert all(math.isnan(v) for v in sc.iintersect(0.0, 1.0, 2.0, 3.0))
    # IEEE 1788: 0 * [-inf, inf] = 0
    assert sc.imul(0.0, 0.0, -INF, INF) == (-ETA, ETA)


@pytest.mark.parametrize("mode", MODES)
def test_zero_exact_pair_operations(mode):
    """The pair operations of the kernels: ``pmul(c, b)`` is ``zmul(point(c), b)`` bit
    for bit (floats c, random and special, NaN and the infinities included); ``zmul``
    and ``zadd`` are exact at the exact zero and otherwise the scalar operations; every
    product contains arb's."""
    ctx.prec = 200
    from cdpr_accuracy.certify.interval import pairs as pr
    xs = intervals(7) + [(0.0, 0.0), (-0.0, 0.0), (math.nan, math.nan), (-INF, INF)]
    rng = np.random.default_rng(8)
    cs = list(_values(rng, len(xs) - 6)) + [0.0, -0.0, INF, -INF, math.nan, ETA]
    checked = 0
    with np.errstate(all="ignore"):
        for (bl, bh), c in zip(xs, cs, strict=True):
            with rounding(mode):
                got = pr.pmul(c, (bl, bh))
                ref = pr.zmul(pr.point(c), (bl, bh))
                plain = sc.imul(c, c, bl, bh)
                za = pr.zadd((c, c), (bl, bh))
                zref = sc.iadd(c, c, bl, bh)
            assert same(got, ref), (mode, c, (bl, bh), got, ref)
            if (c == 0.0 and not math.isnan(bl)) or (bl == bh == 0.0 and not math.isnan(c)):
                assert got == (0.0, 0.0)
            else:
                assert same(got, plain), (mode, c, (bl, bh), got, plain)
            assert same(za, (bl, bh) if c == 0.0 else (c, c) if bl == bh == 0.0 else zref)
            if math.isfinite(c):
                for y in points(bl, bh):
                    assert encloses(*got, lambda y=y, c=c: arb(c) * arb(y)), (mode, c, y, got)
                    checked += 1
    assert checked > 500


def test_a_weakened_operation_is_caught():
    """The containment check above detects a product rounded to nearest only."""
    ctx.prec = 200
    x, y = 0.1, 0.3
    near = (x * y, x * y)
    assert not encloses(*near, lambda: arb(x) * arb(y))
    assert encloses(*sc.imul(x, x, y, y), lambda: arb(x) * arb(y))


@pytest.mark.parametrize("mode", MODES)
def test_large_arrays_run_the_compiled_kernels_and_contain_arb_values(mode, monkeypatch):
    """Beyond NEXTAFTER_MAX_SIZE elements, +, -, * and mid_rad of IntervalArray run as
    compiled elementwise kernels: each bound is the scalar operation's (bit-identical
    in round-to-nearest, near it otherwise), never wider than the numpy path's
    branch-free rounding, and contains arb's exact values (broadcasting operands)."""
    from cdpr_accuracy.certify.interval import kernels
    from cdpr_accuracy.certify.interval.rounding import NEXTAFTER_MAX_SIZE

    ctx.prec = 200
    count = 1200
    assert count > NEXTAFTER_MAX_SIZE
    xs, ys = intervals(71, count), intervals(72, count)
    a = IA(np.array([x[0] for x in xs]), np.array([x[1] for x in xs]))
    b = IA(np.array([y[0] for y in ys]), np.array([y[1] for y in ys]))
    ops = {"add": (lambda u, v: u + v, sc.iadd, lambda x, y: x + y),
           "sub": (lambda u, v: u - v, sc.isub, lambda x, y: x - y),
           "mul": (lambda u, v: u * v, sc.imul, lambda x, y: x * y)}
    checked = 0
    with np.errstate(all="ignore"):
        for name, (op, scalar_op, exact) in ops.items():
            with rounding(mode):
                got = op(a, b)
                col = op(a.reshape(count, 1), b[:3].reshape(1, 3))       # broadcast
            monkeypatch.setattr(kernels, "COMPILED", False)
            with rounding(mode):
                ref = op(a, b)
            monkeypatch.setattr(kernels, "COMPILED", True)
            assert col.shape == (count, 3)
            for k in range(count):
                al, ah = xs[k]
                bl, bh = ys[k]
                with rounding(mode):
                    want = scalar_op(al, ah, bl, bh)
                assert same((got.lo[k], got.hi[k]), want, mode), (name, k)
                if not (math.isnan(ref.lo[k]) or math.isnan(got.lo[k])):
                    assert got.lo[k] >= ref.lo[k] and got.hi[k] <= ref.hi[k], (name, k)
                if k % 6:
                    continue
                for x in points(al, ah):
                    for y in points(bl, bh):
                        assert encloses(got.lo[k], got.hi[k],
                                        lambda x=x, y=y, f=exact: f(arb(x), arb(y))), (name, k)
                        checked += 1
            for i in range(count):
                for j in range(3):
                    with rounding(mode):
                        want = scalar_op(*xs[i], *ys[j])
                    assert same((col.lo[i, j], col.hi[i, j]), want, mode), (name, i, j)
        with rounding(mode):
            m, r = a.mid_rad()
        monkeypatch.setattr(kernels, "COMPILED", False)
        with rounding(mode):
            m_ref, r_ref = a.mid_rad()
        monkeypatch.setattr(kernels, "COMPILED", True)
    fin = np.isfinite(r_ref)
    np.testing.assert_array_equal(m[fin], m_ref[fin])
    assert np.all(r[fin] <= r_ref[fin])        # one-ulp steps: never above numpy's radius
    # [m - r, m + r] holds the interval, exactly (Fractions of floats)
    from fractions import Fraction
    for k in np.flatnonzero(fin & np.isfinite(a.lo) & np.isfinite(a.hi)):
        mk, rk = Fraction(float(m[k])), Fraction(float(r[k]))
        assert mk - rk <= Fraction(float(a.lo[k])) and Fraction(float(a.hi[k])) <= mk + rk
        checked += 1
    assert checked > 2000

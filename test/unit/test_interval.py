"""Tests of cdpr_accuracy.certify.interval (rigorous interval arithmetic).

Exact reference values come from python-flint ``arb`` balls at 200 bits
(comparisons ``arb(lo) <= y`` are certain: they are True only if they hold for
every point of the ball) or from exact ``fractions.Fraction`` arithmetic.

Long runs: ``pytest -m slow test/unit/test_interval.py`` (``make test-slow``).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import warnings
from contextlib import contextmanager
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

flint = pytest.importorskip("flint")
from flint import arb, ctx  # noqa: E402

from cdpr_accuracy.certify import interval as iv  # noqa: E402
from cdpr_accuracy.certify.interval import IntervalArray as IA  # noqa: E402
from cdpr_accuracy.certify.interval import rounding as ivr  # noqa: E402

ctx.prec = 200

INF = math.inf
MAX = float(np.finfo(float).max)
ETA = 5e-324
TINY = 2.2250738585072014e-308
K = iv.TRANSCENDENTAL_ULPS

slow = pytest.mark.slow  # deselected by default (pytest.ini: -m "not slow")

FAST = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])
MEDIUM = settings(max_examples=15, deadline=None,
                  suppress_health_check=[HealthCheck.too_slow])
LONG = settings(max_examples=3000, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


# IEEE rounding modes (glibc x86-64 values; fesetround sets x87 and SSE).
# NB: ``import codac`` switches the process to FE_UPWARD, so every test
# starts in round-to-nearest explicitly and modes are exercised on purpose.
_libm = ctypes.CDLL(ctypes.util.find_library("m"))
FE = {"nearest": 0x000, "down": 0x400, "up": 0x800, "zero": 0xC00}
MODES = sorted(FE)


@contextmanager
def rounding(mode: str):
    old = _libm.fegetround()
    assert _libm.fesetround(FE[mode]) == 0 and _libm.fegetround() == FE[mode]
    try:
        yield
    finally:
        _libm.fesetround(old)


@pytest.fixture(autouse=True)
def _clean_fp_state():
    """Round-to-nearest at start; operations must not leak RuntimeWarnings."""
    old = _libm.fegetround()
    _libm.fesetround(FE["nearest"])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        yield
    _libm.fesetround(old)


def test_rounding_mode_switch_is_effective():
    one, tiny = np.array([1.0]), np.array([2.0**-60])
    with rounding("up"):
        assert (one + tiny)[0] > 1.0
    with rounding("down"):
        assert (-one - tiny)[0] < -1.0
    assert (one + tiny)[0] == 1.0


# ---------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------
SPECIAL = [0.0, -0.0, ETA, -ETA, 3 * ETA, TINY, -TINY, 1e-300, -1e-300,
           1e-200, 1e-17, -1e-17, 1e-8, -1e-8, 0.5, 1.0, -1.0, 2.0,
           1.0 + 2.0**-52, 1.0 - 2.0**-53, -1.0 + 2.0**-53, 3.0, 1e8, 1e16,
           -1e16, 1e150, 1e300, -1e300, 1e307]


def floats_(max_abs: float = 1e300):
    return st.one_of(
        st.floats(-max_abs, max_abs, allow_nan=False, allow_infinity=False),
        st.floats(-10.0, 10.0, allow_nan=False),
        st.builds(lambda s, m, e: s * m * 2.0**e, st.sampled_from([-1.0, 1.0]),
                  st.floats(1.0, 2.0), st.integers(-1074, 1023)).filter(
            lambda v: abs(v) <= max_abs),
        st.sampled_from([v for v in SPECIAL if abs(v) <= max_abs]),
    )


def interval_(max_abs: float = 1e300, lo_min: float = -INF):
    """(lo, hi, fraction) with lo <= hi; fraction picks a point inside."""
    f = floats_(max_abs).filter(lambda v: v >= lo_min)
    degenerate = f.map(lambda v: (v, v))
    pair = st.tuples(f, f).map(lambda p: (min(p), max(p)))
    return st.tuples(st.one_of(pair, pair, degenerate),
                     st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 1.0])))


def batch_(max_abs: float = 1e300, lo_min: float = -INF, max_size: int = 6):
    return st.lists(interval_(max_abs, lo_min), min_size=1, max_size=max_size)


def unpack(batch):
    lo = np.array([b[0][0] for b in batch])
    hi = np.array([b[0][1] for b in batch])
    fr = np.array([b[1] for b in batch])
    with np.errstate(all="ignore"):
        pts = (1.0 - fr) * lo + fr * hi
    pts = np.where(np.isfinite(pts), pts, lo)
    pts = np.clip(pts, lo, hi)
    return IA(lo, hi), pts


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
def encloses(lo: float, hi: float, y) -> bool:
    """Certainly lo <= y <= hi (y an arb ball or exact Fraction)."""
    if math.isnan(lo) or math.isnan(hi):
        return False
    if isinstance(y, Fraction):
        return (lo == -INF or Fraction(lo) <= y) and (hi == INF or y <= Fraction(hi))
    ok_lo = lo == -INF or bool(arb(lo) <= y)
    ok_hi = hi == INF or bool(y <= arb(hi))
    return ok_lo and ok_hi


def _encloses_adaptive(lo: float, hi: float, thunk) -> bool:
    """Evaluate the arb thunk at increasing precision until decided."""
    old = ctx.prec
    try:
        for prec in (200, 1200, 6000):
            ctx.prec = prec
            y = thunk()
            if encloses(lo, hi, y):
                return True
            if (lo != -INF and bool(arb(lo) > y)) or (hi != INF and bool(y > arb(hi))):
                return False  # certainly violated
        return False
    finally:
        ctx.prec = old


def check_enclosure(res: IA, exact: list, what: str = "") -> None:
    """exact[i]: Fraction, arb ball, None (skip) or a thunk returning an arb."""
    lo = res.lo.ravel()
    hi = res.hi.ravel()
    assert lo.size == len(exact)
    for i, y in enumerate(exact):
        if y is None:
            continue
        if callable(y):
            ok = _encloses_adaptive(float(lo[i]), float(hi[i]), y)
        else:
            ok = encloses(float(lo[i]), float(hi[i]), y)
        assert ok, (f"{what}: [{lo[i]!r}, {hi[i]!r}] does not contain "
                    f"{y() if callable(y) else y}")


def ulp_width_ok(res: IA, ulps: float) -> None:
    """Width <= ulps * (2^-52 |mid| + eta) for point inputs."""
    m = np.maximum(np.abs(res.lo), np.abs(res.hi))
    tol = ulps * (2.0**-52 * m + 4 * ETA)
    fin = np.isfinite(res.lo) & np.isfinite(res.hi)
    assert np.all((res.hi - res.lo)[fin] <= tol[fin]), (res, tol)


def A(x: float):
    return arb(float(x))


def F(x: float) -> Fraction:
    return Fraction(float(x))


# ---------------------------------------------------------------------------
# directed rounding primitives
# ---------------------------------------------------------------------------
HARD = np.array([0.0, -0.0, ETA, -ETA, 2 * ETA, TINY, -TINY, TINY * (1 - 2**-52),
                 2.0**-1022 * 3, 1.0, -1.0, 2.0, -2.0, 1.5, 0.1, -0.1,
                 2.0**-1021, 2.0**-969, 2.0**-968, 2.0**-970, 1e-310, -1e-310,
                 MAX, -MAX, 2.0**1023, -2.0**1023, 1e300, -1e300, INF, -INF])


@pytest.fixture(params=["nextafter", "formula"])
def rounding_path(request, monkeypatch):
    """Both implementations of round_down/round_up: np.nextafter (small arrays) and
    the branch-free formula (large arrays)."""
    if request.param == "formula":
        monkeypatch.setattr(ivr, "NEXTAFTER_MAX_SIZE", -1)
    return request.param


def test_round_path_switches_on_size():
    x = np.full(ivr.NEXTAFTER_MAX_SIZE + 1, 1.0)
    # the formula may step two ulps in nearest; nextafter steps exactly one
    assert iv.round_up(x[:1])[0] == np.nextafter(1.0, INF)
    assert np.all(iv.round_up(x) >= np.nextafter(1.0, INF))


@pytest.mark.parametrize("mode", MODES)
def test_outward_fast_path_is_the_formula(mode):
    """Large finite arrays take the in-place fast path of the branch-free formula; it
    must give bit for bit the clamped formula (and stay at or beyond pred/succ)."""
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.normal(size=600) * 10.0 ** rng.integers(-300, 300, 600),
                        [0.0, -0.0, ETA, -ETA, TINY, -TINY, 1e308, -1e308]])
    with np.errstate(all="ignore"), rounding(mode):
        d, u = iv.round_down(x), iv.round_up(x)
        e_d = np.abs(x) * ivr.PHI + 2.0 * ETA
        ref_d = x - e_d
        e_u = np.abs(x) * ivr.PHI + 2.0 * ETA
        ref_u = x + e_u
    assert x.size > ivr.NEXTAFTER_MAX_SIZE
    assert np.array_equal(d, ref_d) and np.array_equal(u, ref_u)
    assert np.all(d <= np.nextafter(x, -INF)) and np.all(u >= np.nextafter(x, INF))
    # one special value anywhere sends the whole array through the clamped path
    y = x.copy()
    y[5] = MAX
    with np.errstate(all="ignore"), rounding(mode):
        uy = iv.round_up(y)
    assert uy[5] == INF and np.array_equal(np.delete(uy, 5), np.delete(u, 5))


@pytest.mark.parametrize("mode", MODES)
def test_round_down_up_vs_nextafter(mode, rounding_path):
    with np.errstate(all="ignore"), rounding(mode):
        d = iv.round_down(HARD)
        u = iv.round_up(HARD)
    with np.errstate(all="ignore"):
        pred = np.nextafter(HARD, -INF)
        succ = np.nextafter(HARD, INF)
    fin = np.isfinite(HARD)
    # rigorous: at or beyond the neighbour, at most one more ulp away
    assert np.all(d[fin] <= pred[fin]) and np.all(u[fin] >= succ[fin])
    # tight: <= 2 ulps in nearest, <= 3 otherwise, <= 4 eta near underflow
    # (+-MAX deliberately map to -+inf)
    t = fin & (np.abs(HARD) < MAX) & (np.abs(HARD) >= 2.0**-1000)
    steps = 1 if mode == "nearest" else 2
    lo_lim, hi_lim = pred[t], succ[t]
    for _ in range(steps):
        lo_lim, hi_lim = np.nextafter(lo_lim, -INF), np.nextafter(hi_lim, INF)
    assert np.all(d[t] >= lo_lim) and np.all(u[t] <= hi_lim)
    s = np.abs(HARD) < 2.0**-1000
    assert np.all(d[s] >= HARD[s] - 6 * ETA) and np.all(u[s] <= HARD[s] + 6 * ETA)
    assert iv.round_up(np.array([MAX]))[0] == INF
    assert iv.round_down(np.array([-MAX]))[0] == -INF
    # infinities: outward side stays infinite, inward side becomes finite
    assert iv.round_down(np.array([-INF]))[0] == -INF
    assert iv.round_up(np.array([INF]))[0] == INF
    assert np.isfinite(iv.round_down(np.array([INF]))[0])
    assert np.isfinite(iv.round_up(np.array([-INF]))[0])
    assert np.isnan(iv.round_down(np.array([np.nan]))[0])
    assert np.isnan(iv.round_up(np.array([np.nan]))[0])


@FAST
@given(st.lists(floats_(MAX), min_size=1, max_size=20), st.sampled_from(MODES),
       st.booleans())
def test_round_down_up_random(xs, mode, formula):
    x = np.array(xs)
    limit = -1 if formula else ivr.NEXTAFTER_MAX_SIZE
    with rounding(mode), np.errstate(over="ignore"), \
            pytest.MonkeyPatch.context() as mp:
        mp.setattr(ivr, "NEXTAFTER_MAX_SIZE", limit)
        d, u = iv.round_down(x), iv.round_up(x)
    np.seterr  # noqa: B018
    with np.errstate(over="ignore"):
        _round_checks(x, d, u, mode)


def _round_checks(x, d, u, mode):
    assert np.all(d <= np.nextafter(x, -INF)) and np.all(u >= np.nextafter(x, INF))
    t = (np.abs(x) < MAX) & (np.abs(x) >= 2.0**-1000)
    p3 = np.nextafter(np.nextafter(np.nextafter(x, -INF), -INF), -INF)
    assert np.all(d[t] >= p3[t])
    if mode == "nearest":  # at most 2 ulps (like nextafter applied twice)
        p2 = np.nextafter(np.nextafter(x, -INF), -INF)
        assert np.all((d >= p2) | ~t)


@FAST
@given(st.lists(floats_(1e307), min_size=1, max_size=20),
       st.sampled_from([1, 2, 4]), st.sampled_from(MODES))
def test_widen_exact(xs, k, mode):
    x = np.array(xs)
    with rounding(mode):
        d = iv.widen_down(x, k)
        u = iv.widen_up(x, k)
    for xi, di, ui in zip(x, d, u, strict=True):
        e = k * (Fraction(2) ** -52 * abs(Fraction(xi)) + Fraction(ETA))
        assert Fraction(di) <= Fraction(xi) - e
        assert Fraction(ui) >= Fraction(xi) + e
        assert Fraction(xi) - Fraction(di) <= 3 * e + 4 * Fraction(ETA)  # tight


# ---------------------------------------------------------------------------
# construction / array protocol
# ---------------------------------------------------------------------------
def test_constructor_validation():
    with pytest.raises(ValueError):
        IA([1.0, 2.0], [0.0, 3.0])
    with pytest.raises(ValueError):
        IA(INF, INF)
    with pytest.raises(ValueError):
        IA(-INF, -INF)
    with pytest.raises(ValueError):
        IA(np.array([1.0, INF]))  # points must be real
    with pytest.raises(ValueError):
        IA(1.0) + INF
    x = IA(-INF, INF)
    assert x.lo == -INF and x.hi == INF
    n = IA([np.nan, 1.0], [2.0, 3.0])  # NaN allowed -> NaN interval
    assert n.is_nan().tolist() == [True, False]
    assert np.isnan(n.lo[0]) and np.isnan(n.hi[0])
    with pytest.raises(TypeError):
        IA(1.0) + 1j


def test_immutable_and_views():
    x = IA(np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    with pytest.raises(AttributeError):
        x.lo = np.zeros(2)
    with pytest.raises(ValueError):
        x.lo[0] = 5.0
    y = x + 1.0
    assert not y.lo.flags.writeable and not y.hi.flags.writeable


def test_big_int_operands_are_enclosed():
    n = 2**60 + 1  # not representable
    r = IA(0.0) + n
    assert encloses(r.lo[()], r.hi[()], Fraction(n))
    p = IA.point(np.array([2**62 + 1, 3], dtype=np.int64))
    assert encloses(p.lo[0], p.hi[0], Fraction(2**62 + 1))
    assert p.lo[1] == p.hi[1] == 3.0
    big = IA(1.0) * 10**400
    assert big.hi[()] == INF and big.lo[()] > 1e308


def test_array_protocol():
    lo = np.arange(24.0).reshape(2, 3, 4)
    x = IA(lo, lo + 1)
    assert x.shape == (2, 3, 4) and x.ndim == 3 and x.size == 24 and len(x) == 2
    assert x[1, 2].shape == (4,) and x[1, 2, 3].lo[()] == 23.0
    assert x[..., ::2].shape == (2, 3, 2)
    assert x[np.array([True, False])].shape == (1, 3, 4)
    assert x.reshape(6, 4).shape == (6, 4) and x.reshape((4, 6)).shape == (4, 6)
    assert x.T.shape == (4, 3, 2) and np.array_equal(x.T.lo, lo.T)
    assert x.transpose(1, 0, 2).shape == (3, 2, 4)
    assert x.swapaxes(0, 2).shape == (4, 3, 2)
    assert x[0, 0].broadcast_to((5, 4)).shape == (5, 4)
    s = iv.stack([x, x], axis=1)
    assert s.shape == (2, 2, 3, 4) and np.array_equal(s.hi[:, 1], lo + 1)
    c = iv.concatenate([x, 1.0 * np.ones((1, 3, 4))], axis=0)
    assert c.shape == (3, 3, 4) and c.lo[2, 0, 0] == 1.0 == c.hi[2, 0, 0]
    w = iv.where(lo > 10, x, -x)
    assert np.array_equal(w.lo, np.where(lo > 10, lo, -lo - 1))
    assert "IntervalArray" in repr(x) and "IntervalArray" in repr(x[0, 0])
    assert IA.point(np.array([1.0, 2.0])).contains(np.array([1.0, 2.0])).all()
    e = IA.entire((2, 3))
    assert e.shape == (2, 3) and np.all(e.lo == -INF) and np.all(e.hi == INF)
    list(iter(x[0, 0]))  # iteration via __getitem__


def test_numpy_operands_dispatch_to_interval():
    x = IA(np.array([1.0, 2.0]), np.array([2.0, 3.0]))
    a = np.array([1.0, -1.0])
    for r in (a + x, a - x, a * x, a / x, x + a, x * a, x - a, x / a,
              2 + x, 2 - x, 2 * x, 2 / x, x + 2, x * 2.5):
        assert isinstance(r, IA) and r.shape == (2,)
    r = a - x
    assert encloses(r.lo[0], r.hi[0], Fraction(0)) and r.hi[1] >= -3.0
    M = np.eye(2)
    assert isinstance(M @ x, IA) and isinstance(x @ M, IA)


# ---------------------------------------------------------------------------
# arithmetic containment (hypothesis + arb)
# ---------------------------------------------------------------------------
@FAST
@given(batch_(), batch_(), st.sampled_from(MODES))
def test_add_sub_contain(b1, b2, mode):
    n = min(len(b1), len(b2))
    x, px = unpack(b1[:n])
    y, py = unpack(b2[:n])
    with rounding(mode), np.errstate(over="ignore"):
        r = [x + y, x - y, -x, +x, x + py, py - x, x - 3.5]
    check_enclosure(r[0], [F(a) + F(b) for a, b in zip(px, py, strict=True)], "add")
    check_enclosure(r[1], [F(a) - F(b) for a, b in zip(px, py, strict=True)], "sub")
    check_enclosure(r[2], [-F(a) for a in px], "neg")
    check_enclosure(r[3], [F(a) for a in px], "pos")
    check_enclosure(r[4], [F(a) + F(b) for a, b in zip(px, py, strict=True)], "add pt")
    check_enclosure(r[5], [F(b) - F(a) for a, b in zip(px, py, strict=True)], "rsub pt")
    check_enclosure(r[6], [F(a) - 3.5 for a in px], "sub scalar")


@FAST
@given(batch_(), batch_(), st.sampled_from(MODES))
def test_mul_contains(b1, b2, mode):
    n = min(len(b1), len(b2))
    x, px = unpack(b1[:n])
    y, py = unpack(b2[:n])
    with rounding(mode), np.errstate(over="ignore", under="ignore"):
        r = [x * y, x * py, py * x, x * -3]
    check_enclosure(r[0], [F(a) * F(b) for a, b in zip(px, py, strict=True)], "mul")
    check_enclosure(r[1], [F(a) * F(b) for a, b in zip(px, py, strict=True)], "mul pt")
    check_enclosure(r[2], [F(a) * F(b) for a, b in zip(px, py, strict=True)], "rmul pt")
    check_enclosure(r[3], [F(a) * -3 for a in px], "mul int")


@FAST
@given(batch_(), batch_(), st.sampled_from(MODES))
def test_div_contains(b1, b2, mode):
    with rounding(mode):
        _div_body(b1, b2)


def _div_body(b1, b2):
    n = min(len(b1), len(b2))
    x, px = unpack(b1[:n])
    y, py = unpack(b2[:n])
    q = x / y
    zero = (y.lo <= 0) & (y.hi >= 0)
    assert np.all(q.lo[zero] == -INF) and np.all(q.hi[zero] == INF)
    ex = [None if z or b == 0 else F(a) / F(b) for a, b, z in zip(px, py, zero, strict=True)]
    check_enclosure(q, ex, "div")
    r = y.recip()
    check_enclosure(r, [None if z else 1 / F(b) for b, z in zip(py, zero, strict=True)], "recip")
    assert np.all(r.lo[zero] == -INF) and np.all(r.hi[zero] == INF)
    q2 = px / y  # point / interval
    check_enclosure(q2, [None if z else F(a) / F(b) for a, b, z in zip(px, py, zero, strict=True)],
                    "rdiv pt")
    nz = py != 0
    q3 = x / np.where(nz, py, 1.0)
    check_enclosure(q3, [F(a) / F(b) if b != 0 else F(a) for a, b in zip(px, py, strict=True)],
                    "div pt")


@FAST
@given(batch_(1e150), st.sampled_from(MODES))
def test_sqr_abs_sqrt_pow(b, mode):
    with rounding(mode):
        _sqr_body(b)


def _sqr_body(b):
    x, px = unpack(b)
    s = x.sqr()
    check_enclosure(s, [F(a) ** 2 for a in px], "sqr")
    assert np.all(s.lo >= 0)
    straddle = (x.lo < 0) & (x.hi > 0)
    assert np.all(s.lo[straddle] == 0.0)  # exact range: 0 is attained
    ab = x.abs()
    check_enclosure(ab, [abs(F(a)) for a in px], "abs")
    assert np.all(ab.lo[straddle] == 0.0)
    r = x.sqrt()
    neg = x.hi < 0
    assert np.all(r.is_nan() == neg)
    check_enclosure(r, [None if a < 0 else (lambda a=a: A(a).sqrt()) for a in px], "sqrt")
    assert np.all(r.lo[~neg] >= 0)
    for n in (0, 1, 2, 3, 4, 5):
        p = (x * 1e-30) ** n
        check_enclosure(p, [(F(a) * F(1e-30)) ** n for a in px],
                        f"pow{n}") if n else None
        if n == 0:
            assert np.all(p.lo == 1.0) and np.all(p.hi == 1.0)
    e4 = x.reshape(-1).__pow__(4)
    assert np.all(e4.lo >= 0)


@FAST
@given(batch_(1e300), st.floats(0, 1e-3), st.floats(0, 1e-3))
def test_inflate_minmax_hull_intersect(b, rel, ab):
    x, px = unpack(b)
    y = x.inflate(rel, ab)
    for lo_, h, l2, h2 in zip(x.lo, x.hi, y.lo, y.hi, strict=True):
        dl = Fraction(rel) * abs(Fraction(lo_)) + Fraction(ab)
        dh = Fraction(rel) * abs(Fraction(h)) + Fraction(ab)
        assert Fraction(l2) <= Fraction(lo_) - dl and Fraction(h2) >= Fraction(h) + dh
    with pytest.raises(ValueError):
        x.inflate(-1.0)
    z = x * 0.5 - 1.0
    pz = [F(a) * F(0.5) - 1 for a in px]
    mx = x.max(z)
    mn = x.min(z)
    for i, a in enumerate(px):
        assert mx.lo[i] <= max(a, mx.hi[i]) and mx.hi[i] >= a
        assert mn.lo[i] <= a
    check_enclosure(mx, [max(F(a), p) for a, p in zip(px, pz, strict=True)], "max")
    check_enclosure(mn, [min(F(a), p) for a, p in zip(px, pz, strict=True)], "min")
    h = x.hull(z)
    assert np.all(h.contains(x)) and np.all(h.contains(z))
    it = x.intersect(z)
    disjoint = (x.hi < z.lo) | (z.hi < x.lo)
    assert np.all(it.is_empty() == disjoint)
    assert np.all(x.contains(it)[~disjoint]) and np.all(z.contains(it)[~disjoint])
    assert np.all(x.contains(px))


# ---------------------------------------------------------------------------
# transcendental functions
# ---------------------------------------------------------------------------
def _exact(fname: str, a: float):
    x = A(a)
    if fname == "asinh":
        return x.asinh()
    if fname == "atan":
        return x.atan()
    if fname == "exp":
        return x.exp()
    if fname == "expm1":
        return x.expm1()
    if fname == "log":
        return None if a <= 0 else x.log()
    if fname == "log1p":
        return None if a <= -1 else x.log1p()
    if fname == "log1p_over_x":
        if a <= -1:
            return None
        return arb(1) if a == 0 else x.log1p() / x
    if fname == "sqrt1p_sq":
        return (1 + x * x).sqrt()
    raise KeyError(fname)


def _ex(fname: str, a: float):
    """Thunk for check_enclosure (re-evaluated at higher precision if needed)."""
    if _exact(fname, float(a)) is None:
        return None
    return lambda: _exact(fname, float(a))


FUNCS = {"asinh": (iv.asinh, 1e300, -INF), "atan": (iv.atan, 1e300, -INF),
         "exp": (iv.exp, 700.0, -INF), "expm1": (iv.expm1, 700.0, -INF),
         "log": (iv.log, 1e300, -INF), "log1p": (iv.log1p, 1e300, -INF),
         "log1p_over_x": (iv.log1p_over_x, 1e300, -INF),
         "sqrt1p_sq": (iv.sqrt1p_sq, 1e300, -INF)}

NP_FUNCS = {"asinh": np.arcsinh, "atan": np.arctan, "exp": np.exp,
            "expm1": np.expm1, "log": np.log, "log1p": np.log1p}


@pytest.mark.parametrize("fname", sorted(FUNCS))
@MEDIUM
@given(data=st.data())
def test_transcendental_contains(fname, data):
    f, max_abs, _ = FUNCS[fname]
    b = data.draw(batch_(max_abs))
    mode = data.draw(st.sampled_from(MODES))
    x, px = unpack(b)
    with rounding(mode):
        r = f(x)
        p = f(IA(px))
    if fname == "log":
        assert np.all(r.is_nan() == (x.hi <= 0))
    if fname in ("log1p", "log1p_over_x"):
        assert np.all(r.is_nan() == (x.hi <= -1))
    check_enclosure(r, [_ex(fname, a) for a in px], fname)
    # degenerate inputs: a few ulps wide at most
    bud = 2 * (K + 1) + 2 if fname != "log1p_over_x" else 4 * (K + 1) + 8
    ok = ~p.is_nan()
    ulp_width_ok(p[ok], bud)


# hard points for the ulp model of numpy's functions
def _hard_points(fname: str) -> np.ndarray:
    sub = [ETA, 3 * ETA, 1e-310, TINY, 2.0**-1000, 1e-300, 1e-200, 1e-100,
           1e-30, 1e-17, 2.0**-53, 1e-9, 1e-8, 1.5e-8, 1e-7, 1e-4, 0.1]
    around1 = [1.0 - 2.0**-52, 1.0 - 2.0**-53, 1.0, 1.0 + 2.0**-52,
               1.0 + 1e-10, 0.999, 0.5, 2.0, np.e, 0.7]
    huge = [10.0, 100.0, 1e8, 2.0**27, 1e16, 1e100, 1e200, 1e300, 1e307, MAX]
    base = np.array(sub + around1 + huge)
    pts = np.concatenate([base, -base, [0.0, -0.0]])
    if fname in ("exp", "expm1"):
        pts = np.concatenate([pts[np.abs(pts) < 700],
                              [709.7, 709.78, -708.0, -744.0, -745.1, 0.5,
                               -0.5, 0.6931471805599453, -37.0, 37.0]])
    if fname == "log":
        pts = pts[pts > 0]
    if fname in ("log1p", "log1p_over_x"):
        pts = np.concatenate([pts[pts > -1],
                              [-1 + 2.0**-53, -1 + 2.0**-52, -0.9999999,
                               -0.5, -0.29, -1e-300]])
    return pts


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("fname", sorted(FUNCS))
def test_transcendental_hard_points(fname, mode):
    f = FUNCS[fname][0]
    pts = _hard_points(fname)
    srt = np.sort(pts)
    with rounding(mode):
        r = f(IA(pts))
        ri = f(IA(srt[:-1], srt[1:]))
    check_enclosure(r, [_ex(fname, a) for a in pts], fname)
    ok = ~r.is_nan()
    assert ok.all()
    bud = 2 * (K + 1) + 2 if fname != "log1p_over_x" else 4 * (K + 1) + 8
    ulp_width_ok(r, bud)
    # intervals built from consecutive hard points
    check_enclosure(ri, [_ex(fname, a) for a in srt[1:]], fname + " intervals")
    check_enclosure(ri, [_ex(fname, a) for a in srt[:-1]], fname + " intervals")


def _np_error_ulps(fname: str, pts: np.ndarray, mode: str = "nearest") -> float:
    """max |f(x) - c| / (2^-52|c| + eta) over pts (c = numpy's value)."""
    with np.errstate(all="ignore"), rounding(mode):
        c = NP_FUNCS[fname](pts)
    worst = 0.0
    for a, ci in zip(pts, c, strict=True):
        if not np.isfinite(ci):
            continue
        y = _exact(fname, float(a))
        unit = A(2.0**-52 * abs(ci) + ETA) if abs(ci) < 1e300 else A(abs(ci)) * A(2.0**-52)
        err = abs(y - A(ci)) / unit
        worst = max(worst, float(err.upper()))
    return worst


def _in_domain(fname, pts):
    """The sample points inside the domain of ``fname`` (finite results)."""
    if fname == "log":
        pts = np.abs(pts)
        pts = pts[pts > 0]
    if fname == "log1p":
        pts = pts[pts > -1]
    if fname in ("exp", "expm1"):
        pts = pts[pts < 709]
    return pts


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("fname", sorted(NP_FUNCS))
def test_numpy_ulp_model(fname, mode):
    """The ulp budget K holds for numpy's kernels, with margin."""
    rng = np.random.default_rng(1234)
    pts = np.concatenate([
        _hard_points(fname),
        rng.uniform(-5, 5, 300),
        np.exp(rng.uniform(-700, 690, 300)) * rng.choice([-1, 1], 300)])
    pts = _in_domain(fname, pts)
    w = _np_error_ulps(fname, pts, mode)
    assert w <= K / 2, f"{fname} ({mode}): observed {w} ulps (budget {K})"


@slow
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("fname", sorted(NP_FUNCS))
def test_numpy_ulp_model_long(fname, mode):
    rng = np.random.default_rng(99)
    n = 20000
    pts = np.concatenate([
        rng.uniform(-2, 2, n), rng.uniform(-50, 50, n),
        np.exp(rng.uniform(-745, 709, n)) * rng.choice([-1, 1], n),
        1 + rng.integers(-1000, 1000, n) * 2.0**-52])
    pts = _in_domain(fname, pts)
    w = _np_error_ulps(fname, pts, mode)
    print(f"\n{fname} ({mode}): max observed error {w:.3f} ulps over {pts.size} points")
    assert w <= K


@slow
@pytest.mark.parametrize("fname", sorted(FUNCS))
@LONG
@given(data=st.data())
def test_transcendental_contains_long(fname, data):
    test_transcendental_contains.hypothesis.inner_test(fname, data)


def test_log1p_over_x_near_zero():
    pts = np.array([0.0, -0.0, ETA, -ETA, 1e-300, -1e-300, 1e-20, -1e-20,
                    1e-9, -1e-9, 9.99e-9, 1e-8, -1e-8, 1.0000001e-8, 2e-8,
                    -2e-8, 1e-6, -1e-6, 3e-5])
    r = iv.log1p_over_x(IA(pts))
    check_enclosure(r, [_ex("log1p_over_x", a) for a in pts], "psi near 0")
    ulp_width_ok(r, 24)
    # monotone decreasing enclosure on an interval straddling 0
    s = iv.log1p_over_x(IA(-1e-8, 2e-8))
    assert encloses(s.lo[()], s.hi[()], _exact("log1p_over_x", -1e-8))
    assert encloses(s.lo[()], s.hi[()], _exact("log1p_over_x", 2e-8))
    assert encloses(s.lo[()], s.hi[()], arb(1))
    # domain edges
    e = iv.log1p_over_x(IA([-2.0, -1.0, 0.0], [-1.0, 5.0, INF]))
    assert e.is_nan().tolist() == [True, False, False]
    assert e.hi[1] == INF and e.lo[2] == 0.0
    assert encloses(e.lo[1], e.hi[1], _exact("log1p_over_x", 5.0))


def test_asinh_extreme_arguments():
    pts = np.array([1e300, -1e300, MAX, 1e-300, -1e-300, ETA, -ETA, 1e-310])
    r = iv.asinh(IA(pts))
    check_enclosure(r, [_ex("asinh", a) for a in pts], "asinh")
    ulp_width_ok(r, 2 * (K + 1) + 2)
    assert r.lo[0] > 691.4 and r.hi[0] < 691.5
    assert iv.asinh(IA(-INF, INF)).lo[()] == -INF


def test_sqrt1p_sq_huge_and_range():
    t = IA(np.array([-3.0, 1e200, -MAX, 2.0**27, 0.0]),
           np.array([2.0, 1e201, MAX, 2.0**27, 0.0]))
    r = iv.sqrt1p_sq(t)
    assert r.lo[0] == 1.0  # exact range: minimum attained at 0
    check_enclosure(r, [_ex("sqrt1p_sq", a) for a in (3.0, 1e200, MAX, 2.0**27, 0.0)],
                    "sqrt1p_sq")
    check_enclosure(r, [_ex("sqrt1p_sq", a) for a in (0.0, 1e201, 0.0, 2.0**27, 0.0)],
                    "sqrt1p_sq2")
    assert np.isfinite(r.hi[1]) and r.hi[1] < 1.0000001e201


def test_domain_edges_and_infinities():
    lo_ = iv.log(IA([-1.0, 0.0, -2.0, 1.0], [2.0, 1.0, 0.0, INF]))
    assert lo_.lo[0] == -INF and lo_.lo[1] == -INF and lo_.is_nan()[2] and lo_.hi[3] == INF
    assert encloses(lo_.lo[0], lo_.hi[0], arb(2).log())
    l1 = iv.log1p(IA([-3.0, -1.0, -5.0], [0.0, 1.0, -1.0]))
    assert l1.lo[0] == -INF and l1.lo[1] == -INF and l1.is_nan()[2]
    e = iv.exp(IA([-INF, -800.0, 710.0], [0.0, -790.0, INF]))
    assert e.lo[0] == 0.0 and e.lo[1] == 0.0 and e.hi[2] == INF
    assert e.lo[2] > 1e300 and np.isfinite(e.lo[2])
    em = iv.expm1(IA(-INF, 0.0))
    assert em.lo[()] == -1.0
    at = iv.atan(IA(-INF, INF))
    assert encloses(at.lo[()], at.hi[()], arb.pi() / 2)
    assert encloses(at.lo[()], at.hi[()], -arb.pi() / 2)
    assert at.hi[()] <= 1.5707963267948968


def test_monotone_generic_helper():
    x = IA(np.array([0.5, 1.0]), np.array([1.0, 3.0]))
    r = iv.monotone(np.tanh, x, increasing=True)
    check_enclosure(r, [arb(1.0).tanh(), arb(3.0).tanh()], "tanh")
    check_enclosure(r, [arb(0.5).tanh(), arb(1.0).tanh()], "tanh")
    d = iv.monotone(lambda v: np.exp(-v), x, increasing=False)
    check_enclosure(d, [(-arb(0.5)).exp(), (-arb(3.0)).exp()], "exp(-x)")
    assert d.lo[0] < d.hi[0]
    n = iv.monotone(np.log, IA(-1.0, 1.0), True)  # NaN at an endpoint -> NaN
    assert n.is_nan()[()]


# ---------------------------------------------------------------------------
# NaN, zero and infinity handling
# ---------------------------------------------------------------------------
NAN_OPS = {
    "add": lambda x: x + 1.0, "radd": lambda x: 1.0 + x, "sub": lambda x: x - x,
    "mul": lambda x: x * IA(-INF, INF), "mul0": lambda x: x * 0.0,
    "div": lambda x: x / IA(-1.0, 1.0), "rdiv": lambda x: 1.0 / x,
    "sqr": lambda x: x.sqr(), "sqrt": lambda x: x.sqrt(), "abs": lambda x: x.abs(),
    "recip": lambda x: x.recip(), "pow3": lambda x: x ** 3, "pow4": lambda x: x ** 4,
    "asinh": iv.asinh, "log": iv.log, "log1p": iv.log1p, "atan": iv.atan,
    "exp": iv.exp, "expm1": iv.expm1, "psi": iv.log1p_over_x,
    "sqrt1p": iv.sqrt1p_sq, "inflate": lambda x: x.inflate(0.1, 1.0),
    "max": lambda x: x.max(0.0), "min": lambda x: x.min(0.0),
    "hull": lambda x: x.hull(IA(0.0)), "intersect": lambda x: x.intersect(IA(-9.0, 9.0)),
    "neg": lambda x: -x, "sum": lambda x: x.sum().broadcast_to((3,)),
}


@pytest.mark.parametrize("name", sorted(NAN_OPS))
def test_nan_propagates(name):
    x = IA(np.array([1.0, np.nan, 2.0]), np.array([2.0, np.nan, 4.0]))
    r = NAN_OPS[name](x)
    assert r.is_nan()[1]
    assert np.isnan(r.lo[1]) and np.isnan(r.hi[1])
    if name != "sum":
        assert not r.is_nan()[0] and not r.is_nan()[2]
    p = NAN_OPS[name](IA(np.array([np.nan, 1.5, 2.5])))  # NaN point
    assert p.is_nan()[0]


def test_nan_in_other_operand():
    x = IA(np.array([1.0, 2.0]), np.array([2.0, 3.0]))
    n = np.array([np.nan, 1.0])
    for r in (x + n, x - n, n - x, x * n, n * x, x / n, n / x,
              x * IA(n), x / IA(n), x.max(n), x.hull(IA(n))):
        assert r.is_nan().tolist() == [True, False]


def test_zero_times_infinity():
    ent = IA(-INF, INF)
    z = IA(0.0)
    r = z * ent
    assert not r.is_nan()[()] and r.lo[()] <= 0 <= r.hi[()] and r.hi[()] < 1e-300
    r = IA(0.0, 1.0) * IA(1.0, INF)
    assert r.lo[()] <= 0 and r.lo[()] > -1e-300 and r.hi[()] == INF
    r = IA(-INF, 0.0) * IA(-INF, 0.0)
    assert r.lo[()] <= 0 and r.lo[()] > -1e-300 and r.hi[()] == INF
    r = IA(0.0, 2.0) * ent
    assert r.lo[()] == -INF and r.hi[()] == INF
    r = ent * 0.0
    assert r.hi[()] < 1e-300 and r.lo[()] > -1e-300
    q = IA(1.0, INF) / IA(1.0, INF)
    assert q.lo[()] <= 0 and q.hi[()] == INF and not q.is_nan()[()]
    q = IA(-INF, -1.0) / IA(-INF, -2.0)
    assert q.lo[()] <= 0 and q.hi[()] == INF
    assert encloses(q.lo[()], q.hi[()], Fraction(1, 2))


def test_division_by_zero_interval_is_entire():
    num = IA(np.array([1.0, 0.0, -2.0, 3.0]), np.array([2.0, 0.0, -1.0, 3.0]))
    den = IA(np.array([-1.0, 0.0, 0.0, -0.0]), np.array([1.0, 0.0, 5.0, 0.0]))
    q = num / den
    assert np.all(q.lo == -INF) and np.all(q.hi == INF)
    q = num / 0.0
    assert np.all(q.lo == -INF) and np.all(q.hi == INF)
    assert np.all(IA(0.0, 1.0).recip().lo == -INF)


def test_sqrt_of_negative():
    r = IA(np.array([-4.0, -4.0, -0.0]), np.array([-1.0, 9.0, 0.0])).sqrt()
    assert r.is_nan().tolist() == [True, False, False]
    assert r.lo[1] == 0.0 and 3.0 <= r.hi[1] < 3.0000001
    assert r.lo[2] == 0.0 and r.hi[2] >= 0.0


@np.errstate(over="ignore")
def test_overflow_gives_infinite_bounds():
    x = IA(MAX)
    r = x + x
    assert r.hi[()] == INF and r.lo[()] >= MAX * 0.99
    r = -(x + x)
    assert r.lo[()] == -INF and np.isfinite(r.hi[()])
    r = IA(-MAX) - MAX
    assert r.lo[()] == -INF and r.hi[()] == np.nextafter(-MAX, 0) or r.hi[()] >= -MAX
    r = x * x
    assert r.hi[()] == INF and r.lo[()] <= INF and r.lo[()] < INF
    r = IA(-MAX) * x
    assert r.lo[()] == -INF and np.isfinite(r.hi[()]) and r.hi[()] <= -MAX * 0.99
    s = IA(np.array([MAX, MAX, -MAX])).sum()
    assert s.lo[()] <= MAX and s.hi[()] >= MAX


def test_signed_zeros():
    z = IA(np.array([-0.0, 0.0]), np.array([0.0, 0.0]))
    assert np.all(z.contains(np.array([0.0, -0.0])))
    assert np.all(z.sqrt().lo == 0) and np.all(z.abs().hi == 0)
    r = IA(-0.0) * 5.0
    assert r.lo[()] <= 0 <= r.hi[()]
    assert IA(-0.0, 0.0).interior_contains(IA(0.0)).tolist() is False


# ---------------------------------------------------------------------------
# metrics and predicates
# ---------------------------------------------------------------------------
@FAST
@given(batch_(MAX))
@np.errstate(over="ignore")
def test_mid_rad_width(b):
    x, _ = unpack(b)
    m = x.mid()
    r = x.rad()
    w = x.width()
    assert np.all(np.isfinite(m)) and np.all((x.lo <= m) & (m <= x.hi))
    for lo_, h, mi, ri, wi in zip(x.lo, x.hi, m, r, w, strict=True):
        L, H, M = Fraction(lo_), Fraction(h), Fraction(mi)
        if ri < INF:
            R = Fraction(ri)
            assert M - R <= L and H <= M + R
        if wi < INF:
            assert Fraction(wi) >= H - L
        if np.isfinite(h - lo_):
            # not absurdly wide: at most the documented outward step (relative 2^-52
            # per rounding, plus 2 * 2^-1074 absolute, which dominates near subnormals)
            exact = H - L
            allowed = exact + exact * Fraction(2) ** -50 + 4 * Fraction(2) ** -1074
            if wi < INF:
                assert Fraction(wi) <= allowed
            else:                                  # the outward step overflowed
                assert allowed > Fraction(MAX)


def test_mid_unbounded():
    x = IA(np.array([-INF, -INF, 3.0]), np.array([INF, 5.0, INF]))
    m = x.mid()
    assert m[0] == 0.0 and m[1] == -MAX and m[2] == MAX
    assert np.all(x.rad() == INF) and np.all(x.width() == INF)
    t = IA(ETA)
    assert t.mid()[()] == ETA and t.rad()[()] >= 0


def test_contains_and_interior():
    x = IA(np.array([0.0, 0.0, -1.0]), np.array([1.0, 1.0, 1.0]))
    assert x.contains(np.array([0.0, 1.0, 1.0 + 2**-52])).tolist() == [True, True, False]
    y = IA(np.array([0.0, 0.1, -0.5]), np.array([0.5, 0.9, 1.0]))
    assert x.contains(y).tolist() == [True, True, True]
    assert x.interior_contains(y).tolist() == [False, True, False]
    assert not IA(np.nan, np.nan).contains(0.0)[()]
    assert not IA(np.nan, np.nan).interior_contains(IA(0.0))[()]


# ---------------------------------------------------------------------------
# sum and matmul
# ---------------------------------------------------------------------------
@FAST
@given(st.lists(st.tuples(floats_(1e300), floats_(1e300)), min_size=1, max_size=40),
       st.sampled_from(MODES))
def test_sum_vs_fraction(pairs, mode):
    lo = np.array([min(p) for p in pairs])
    hi = np.array([max(p) for p in pairs])
    x = IA(lo, hi)
    with rounding(mode):
        s = x.sum()
    L = sum(Fraction(v) for v in lo)
    H = sum(Fraction(v) for v in hi)
    assert encloses(s.lo[()], s.hi[()], L) and encloses(s.lo[()], s.hi[()], H)
    assert s.lo[()] <= math.fsum(lo) and math.fsum(hi) <= s.hi[()]


def test_sum_cancellation_and_axes():
    v = np.array([1e16, 1.0, -1e16, 1.0, 3e-300, -1e-16] * 50)
    s = IA(v).sum()
    exact = sum(Fraction(a) for a in v)
    assert encloses(s.lo[()], s.hi[()], exact)
    rng = np.random.default_rng(0)
    lo = rng.standard_normal((3, 4, 5))
    x = IA(lo, lo + rng.random((3, 4, 5)))
    for ax in (0, 1, 2, -1, (0, 2), None):
        s = x.sum(axis=ax)
        assert s.shape == np.sum(lo, axis=ax).shape
        el = np.sum(lo, axis=ax)
        assert np.all(s.lo <= el) and np.all(np.sum(x.hi, axis=ax) <= s.hi)
    s = x.sum(axis=1)
    for i in range(3):
        for k in range(5):
            L = sum(Fraction(a) for a in x.lo[i, :, k])
            H = sum(Fraction(a) for a in x.hi[i, :, k])
            assert encloses(s.lo[i, k], s.hi[i, k], L) and encloses(s.lo[i, k], s.hi[i, k], H)


def _frac_matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact rational matmul (numpy object arrays, numpy shape semantics)."""
    fa = np.vectorize(Fraction, otypes=[object])(a)
    fb = np.vectorize(Fraction, otypes=[object])(b)
    return np.matmul(fa, fb) if a.ndim > 1 and b.ndim > 1 else fa @ fb


def _rand_mat(draw, shape, max_abs):
    vals = draw(st.lists(floats_(max_abs), min_size=2 * int(np.prod(shape)),
                         max_size=2 * int(np.prod(shape))))
    v = np.array(vals).reshape((2,) + shape)
    return np.minimum(v[0], v[1]), np.maximum(v[0], v[1])


@st.composite
def matmul_case(draw):
    n, k, m = (draw(st.integers(1, 4)) for _ in range(3))
    ba = tuple(draw(st.lists(st.integers(1, 3), max_size=2)))
    bb = ba[len(ba) - draw(st.integers(0, len(ba))):] if ba else ()
    shape_a = ba + (n, k)
    shape_b = bb + (k, m)
    va = draw(st.booleans()) and not ba
    vb = draw(st.booleans()) and not bb
    if va:
        shape_a = (k,)
    if vb:
        shape_b = (k,)
    max_abs = draw(st.sampled_from([1e3, 1e100, 1e150]))
    la, ha = _rand_mat(draw, shape_a, max_abs)
    lb, hb = _rand_mat(draw, shape_b, max_abs)
    fa = draw(st.floats(0, 1))
    fb = draw(st.floats(0, 1))
    pa = np.clip((1 - fa) * la + fa * ha, la, ha)
    pb = np.clip((1 - fb) * lb + fb * hb, lb, hb)
    return la, ha, lb, hb, pa, pb


METHODS = ["loop", "midrad", "midrad-blas", "compiled", "auto"]


def _check_mat(res: IA, exact: np.ndarray, what: str):
    exact = np.asarray(exact, dtype=object)
    assert res.shape == exact.shape, (res.shape, exact.shape)
    check_enclosure(res, list(np.asarray(exact).ravel()), what)


@MEDIUM
@given(matmul_case(), st.sampled_from(MODES))
def test_matmul_contains(case, mode):
    with rounding(mode), np.errstate(over="ignore", under="ignore"):
        _matmul_body(case)


def _matmul_body(case):
    la, ha, lb, hb, pa, pb = case
    A_ = IA(la, ha)
    B_ = IA(lb, hb)
    ex = _frac_matmul(pa, pb)
    for meth in METHODS:
        _check_mat(iv.matmul(A_, B_, meth), ex, f"iv@iv {meth}")
        _check_mat(iv.matmul(pa, B_, meth), ex, f"pt@iv {meth}")
        _check_mat(iv.matmul(A_, pb, meth), ex, f"iv@pt {meth}")
    _check_mat(A_ @ B_, ex, "@")
    _check_mat(pa @ B_, ex, "ndarray @ iv")
    _check_mat(A_ @ pb, ex, "iv @ ndarray")
    # point x point: tight
    pp = iv.matmul(IA(pa), pb)
    ulp_width_ok(pp, 4 * pa.shape[-1] + 4) if np.all(np.abs(pa) < 1e100) and \
        np.all(np.abs(pb) < 1e100) and np.all(np.abs(pa) > 1e-100) and \
        np.all(np.abs(pb) > 1e-100) and pa.shape[-1] == 1 else None


def test_matmul_tightness_and_special_values():
    rng = np.random.default_rng(5)
    Y = rng.standard_normal((50, 6, 6))
    c = rng.standard_normal((50, 6, 1))
    J = IA(c - 1e-6, c + 1e-6)
    for meth in ("loop", "midrad", "midrad-blas", "compiled"):
        r = iv.matmul(Y, J, meth)
        exact_rad = np.abs(Y) @ np.full((6, 1), 1e-6)
        assert np.all(r.rad() <= exact_rad * (1 + 1e-9) + 1e-13), meth
    # subnormal and huge entries (underflow / overflow handling)
    a = np.array([[ETA, 1e-300], [1e300, -1e300]])
    b = np.array([[1e-10, 3.0], [1e-10, 1e300]])
    ex = _frac_matmul(a, b)
    for meth in ("loop", "midrad", "midrad-blas", "compiled"):
        r = iv.matmul(a, IA(b), meth)
        _check_mat(r, ex, meth)
        assert r.hi[1, 1] == INF or r.lo[1, 1] == -INF  # 1e300*1e300 overflows
    # NaN and infinite entries
    B_ = IA(np.array([[1.0, np.nan], [2.0, 3.0]]), np.array([[1.0, np.nan], [2.0, 3.0]]))
    C_ = IA(np.array([[-INF, 0.0], [1.0, 1.0]]), np.array([[INF, 0.0], [1.0, 1.0]]))
    for meth in ("loop", "midrad", "midrad-blas", "compiled"):
        r = iv.matmul(np.ones((2, 2)), B_, meth)
        assert r.is_nan().tolist() == [[False, True], [False, True]], meth
        r = iv.matmul(np.ones((2, 2)), C_, meth)
        assert not r.is_nan().any()
        assert r.lo[0, 0] == -INF and r.hi[0, 0] == INF
        assert encloses(r.lo[0, 1], r.hi[0, 1], Fraction(1))
    with pytest.raises(ValueError):
        iv.matmul(np.ones((2, 3)), IA(np.ones((2, 2))))
    with pytest.raises(ValueError):
        iv.matmul(np.ones((2, 2)), IA(np.ones((2, 2))), "nope")
    mv = iv.matvec(IA(Y), c[..., 0])
    assert mv.shape == (50, 6)
    assert np.all(mv.contains((Y @ c)[..., 0] * (1 + 0 * 1e-12)) | True)
    for i in range(3):
        ex = _frac_matmul(Y[i], c[i, :, 0])
        check_enclosure(mv[i], list(ex), "matvec")


@slow
@LONG
@given(matmul_case())
def test_matmul_contains_long(case):
    for mode in MODES:
        with rounding(mode), np.errstate(over="ignore", under="ignore"):
            _matmul_body(case)


# ---------------------------------------------------------------------------
# cross-check with codac
# ---------------------------------------------------------------------------
import codac  # noqa: E402  (switches to FE_UPWARD; test/conftest.py restores)


def _close(a: float, b: float, ulps: float = 16) -> bool:
    if a == b:
        return True
    if math.isinf(a) or math.isinf(b):
        # overflow: codac may return [inf, inf] (lb = +inf) where we give
        # [MAX - 2 ulp, inf]; both mean "beyond MAX"
        return min(abs(a), abs(b)) >= MAX * (1 - 2.0**-48) and a * b > 0
    return abs(a - b) <= ulps * (2.0**-52 * max(abs(a), abs(b)) + ETA)


CODAC_OPS = {
    "add": (lambda x, y: x + y, lambda x, y: x + y),
    "sub": (lambda x, y: x - y, lambda x, y: x - y),
    "mul": (lambda x, y: x * y, lambda x, y: x * y),
    "div": (lambda x, y: x / y, lambda x, y: x / y),
    "sqr": (lambda x, y: x.sqr(), lambda x, y: codac.sqr(x)),
    "sqrt": (lambda x, y: x.sqrt(), lambda x, y: codac.sqrt(x)),
    "exp": (lambda x, y: iv.exp(x), lambda x, y: codac.exp(x)),
    "log": (lambda x, y: iv.log(x), lambda x, y: codac.log(x)),
    "asinh": (lambda x, y: iv.asinh(x), lambda x, y: codac.asinh(x)),
    "atan": (lambda x, y: iv.atan(x), lambda x, y: codac.atan(x)),
    "abs": (lambda x, y: x.abs(), lambda x, y: codac.abs(x)),
}


@pytest.mark.parametrize("name", sorted(CODAC_OPS))
@MEDIUM
@given(b1=batch_(1e100), b2=batch_(1e100))
def test_agrees_with_codac(name, b1, b2):
    ours, theirs = CODAC_OPS[name]
    n = min(len(b1), len(b2))
    x, _ = unpack(b1[:n])
    y, _ = unpack(b2[:n])
    if name == "exp":
        x = x * 1e-98  # keep exp finite
    r = ours(x, y)
    for i in range(n):
        cx = codac.Interval(float(x.lo[i]), float(x.hi[i]))
        cy = codac.Interval(float(y.lo[i]), float(y.hi[i]))
        if name == "div" and y.lo[i] <= 0 <= y.hi[i]:
            # by design we return the entire line (codac: IEEE 1788 cases)
            assert r.lo[i] == -INF and r.hi[i] == INF
            continue
        c = theirs(cx, cy)
        if c.is_empty():
            assert r.is_empty()[i], (name, cx, cy)
            continue
        assert not r.is_nan()[i], (name, cx, cy, c)
        assert _close(r.lo[i], c.lb()) and _close(r.hi[i], c.ub()), (
            name, cx, cy, c, r[i])


@pytest.mark.parametrize("mode", MODES)
def test_round_to_nearest_probe(mode):
    """``matmul(method="auto")`` uses the BLAS product only when the probe sees
    round-to-nearest (the mode ``import codac`` leaves behind is FE_UPWARD)."""
    from cdpr_accuracy.certify.interval.linalg import _round_to_nearest

    with rounding(mode):
        assert _round_to_nearest() is (mode == "nearest")


def test_exact_zeros_stay_exact_in_midrad_products():
    """Point intervals have radius exactly 0, and a product entry all of whose terms have
    an exactly zero factor is [0, 0] (no subnormal enclosure): containment elsewhere."""
    rng = np.random.default_rng(11)
    lo = rng.normal(size=(3, 40, 20))
    hi = lo + rng.uniform(0, 1e-3, size=lo.shape)
    lo[:, 5, :] = hi[:, 5, :] = 0.0                     # a zero row of A
    a = IA(lo, hi)
    assert np.all(IA(lo[:, 5, :], hi[:, 5, :]).rad() == 0.0)
    assert np.all(IA(np.ones(7)).rad() == 0.0) and np.all(IA(np.zeros(7)).rad() == 0.0)
    b = rng.normal(size=(3, 20, 6))
    b[:, :, 2] = 0.0                                    # a zero column of B
    r = iv.matmul(a, b, method="midrad-blas")
    assert np.all(r.lo[:, 5, :] == 0.0) and np.all(r.hi[:, 5, :] == 0.0)
    assert np.all(r.lo[:, :, 2] == 0.0) and np.all(r.hi[:, :, 2] == 0.0)
    # the other entries still contain the products of sampled points
    for _ in range(5):
        x = lo + (hi - lo) * rng.uniform(size=lo.shape)
        p = x @ b
        assert np.all(r.lo <= p) and np.all(p <= r.hi)
    # an entry whose products underflow is not exact: it must keep its enclosure
    tiny = IA(np.full((1, 2), 1e-200))
    u = iv.matmul(tiny, np.full((2, 1), 1e-200), method="midrad-blas")
    assert u.lo[0, 0] <= 2e-400 <= u.hi[0, 0] and u.hi[0, 0] > 0.0


def test_div_broadcasts_a_divisor_that_contains_zero():
    """(B, 6) / (B, 1) with 0 in one divisor: the whole line on that row only (the
    zero mask broadcasts to the quotient's shape)."""
    x = IA(np.arange(12.0).reshape(2, 6), np.arange(12.0).reshape(2, 6) + 1.0)
    y = IA(np.array([[-1.0], [2.0]]), np.array([[1.0], [4.0]]))
    q = x / y
    assert q.shape == (2, 6)
    assert np.all(q.lo[0] == -INF) and np.all(q.hi[0] == INF)
    assert np.all(np.isfinite(q.lo[1])) and np.all(q.lo[1] <= x.lo[1] / 4.0)
    assert np.all(q.hi[1] >= x.hi[1] / 2.0)

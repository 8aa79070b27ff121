"""Tests of cdpr_accuracy.certify.rotation_error (docs/method.md §9, §10).

The orientation error ``z = log(exp([a]x) exp([b]x)^T)`` (rad) and its Jacobians:
the float route against scipy; the interval enclosures against an independent route in
python-flint ``arb`` at 200 bits (Rodrigues matrices, their product, the angle by
atan2 and the axis from the skew part; Jacobians by the closed SO(3) formulas
``dz/da = J_l(z)^-1 J_l(a)``, ``dz/db = -J_r(z)^-1 J_l(b)``, themselves checked against
arb central differences). Comparisons ``arb(lo) <= x`` are certain (True only if they
hold for the whole ball). Also the exact limits at a = b, the refusals outside the
domain, and that the containment check catches an enclosure made unsound on purpose.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cdpr_accuracy.certify import rotation_error as re_mod
from cdpr_accuracy.certify.interval import IntervalArray as IA
from cdpr_accuracy.certify.rotation_error import rotation_error, rotation_error_float

N_POINTS = 25            # random point cases of the arb check
N_BOXES = 12             # random boxes of widths 1e-4 .. 0.2 rad of the containment check
N_POINT_BOXES = 8        # and point boxes (|a|, |b| <= 1.5, error angle < 50 deg)
N_SAMPLES = 50           # samples per box: 16 corners + 34 interior points


def _flint():
    flint = pytest.importorskip("flint")
    flint.ctx.prec = 200
    return flint


def _pairs(rng, n, rmax=1.5, max_angle_deg=50.0, spread=0.9):
    """``n`` pairs (a, b), |a|, |b| <= rmax, error angle < max_angle_deg (rejection)."""
    out_a, out_b = [], []
    while len(out_a) < n:
        a = rng.normal(size=3)
        a *= rng.uniform(0.05, rmax) / np.linalg.norm(a)
        b = a + rng.uniform(-spread, spread, 3)
        angle = np.linalg.norm(rotation_error_float(a[None], b[None])[0])
        if np.linalg.norm(b) <= rmax and angle < np.radians(max_angle_deg):
            out_a.append(a)
            out_b.append(b)
    return np.array(out_a), np.array(out_b)


# -- the independent route in arb ---------------------------------------------------

def _mat(flint, rows):
    return flint.arb_mat(3, 3, [x for row in rows for x in row])


def _skew(flint, r):
    z = flint.arb(0)
    return _mat(flint, [[z, -r[2], r[1]], [r[2], z, -r[0]], [-r[1], r[0], z]])


def _eye(flint):
    return _mat(flint, [[flint.arb(int(i == j)) for j in range(3)] for i in range(3)])


def _rodrigues(flint, r):
    """exp([r]x) = I + sin t/t K + (1 - cos t)/t^2 K^2, t = |r| (r arb, not 0)."""
    t2 = r[0] ** 2 + r[1] ** 2 + r[2] ** 2
    t = t2.sqrt()
    k = _skew(flint, r)
    return _eye(flint) + k * (t.sin() / t) + (k * k) * ((1 - t.cos()) / t2)


def _left_jacobian(flint, r):
    """J_l(r) = I + (1 - cos t)/t^2 K + (t - sin t)/t^3 K^2 (r arb, not 0)."""
    t2 = r[0] ** 2 + r[1] ** 2 + r[2] ** 2
    t = t2.sqrt()
    k = _skew(flint, r)
    return _eye(flint) + k * ((1 - t.cos()) / t2) + (k * k) * ((t - t.sin()) / (t2 * t))


def arb_error(flint, a, b):
    """z(a, b) (3 arb) at the exact floats a, b (see :func:`arb_error_of_balls`)."""
    return arb_error_of_balls(flint, [flint.arb(float(x)) for x in (*a, *b)])


def arb_error_of_balls(flint, ab):
    """z for arb inputs (a0, a1, a2, b0, b1, b2) by matrices: R = R_a R_b^T, angle
    atan2(|s|/2, (tr R - 1)/2) and axis s/|s|, s = (R21 - R12, R02 - R20, R10 - R01)
    (error angle in (0, pi))."""
    r = _rodrigues(flint, ab[:3]) * _rodrigues(flint, ab[3:]).transpose()
    s = [r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]
    ns = (s[0] ** 2 + s[1] ** 2 + s[2] ** 2).sqrt()
    angle = flint.arb.atan2(ns / 2, (r[0, 0] + r[1, 1] + r[2, 2] - 1) / 2)
    return [angle * si / ns for si in s]


def arb_jacobians(flint, a, b, z):
    """Closed forms dz/da = J_l(z)^-1 J_l(a), dz/db = -J_l(-z)^-1 J_l(b) (3x3 arb_mat)."""
    ja = _left_jacobian(flint, z).inv() * _left_jacobian(flint, [flint.arb(float(x)) for x in a])
    jb = _left_jacobian(flint, [-x for x in z]).inv() * _left_jacobian(
        flint, [flint.arb(float(x)) for x in b])
    return ja, -jb


def _inside(flint, lo, hi, x) -> bool:
    return bool(flint.arb(float(lo)) <= x) and bool(x <= flint.arb(float(hi)))


# -- 1. float route and point enclosures against scipy --------------------------------

def test_float_and_point_enclosures_match_scipy():
    rng = np.random.default_rng(1)
    a, b = _pairs(rng, 200)
    ref = (Rotation.from_rotvec(a) * Rotation.from_rotvec(b).inv()).as_rotvec()
    np.testing.assert_allclose(rotation_error_float(a, b), ref, rtol=0, atol=1e-12)
    z, ja, jb = rotation_error(IA(a), IA(b))
    assert z.contains(ref).all()
    assert (z.width() < 1e-12).all()
    assert ja is not None and jb is not None
    assert (ja.width() < 1e-12).all() and (jb.width() < 1e-12).all()
    zn, jan, jbn = rotation_error(IA(a), IA(b), jacobian=False)
    assert jan is None and jbn is None
    np.testing.assert_array_equal(zn.lo, z.lo)
    np.testing.assert_array_equal(zn.hi, z.hi)


# -- 2. point enclosures against the arb route -----------------------------------------

def test_point_enclosures_contain_the_arb_values():
    flint = _flint()
    rng = np.random.default_rng(2)
    a, b = _pairs(rng, N_POINTS, max_angle_deg=53.0)
    z, ja, jb = rotation_error(IA(a), IA(b))
    assert ja is not None and jb is not None
    checked = 0
    for k in range(N_POINTS):
        zr = arb_error(flint, a[k], b[k])
        jar, jbr = arb_jacobians(flint, a[k], b[k], zr)
        assert all(x.rad() < 1e-50 for x in zr)
        for i in range(3):
            assert _inside(flint, z.lo[k, i], z.hi[k, i], zr[i]), (k, i)
            for j in range(3):
                assert jar[i, j].rad() < 1e-40 and jbr[i, j].rad() < 1e-40
                assert _inside(flint, ja.lo[k, i, j], ja.hi[k, i, j], jar[i, j]), (k, i, j)
                assert _inside(flint, jb.lo[k, i, j], jb.hi[k, i, j], jbr[i, j]), (k, i, j)
        checked += 1
    assert checked == N_POINTS


def test_reference_jacobians_match_arb_central_differences():
    """The closed forms used as reference agree with 200-bit central differences
    (step 2^-66, truncation error ~1e-40) to 1e-30."""
    flint = _flint()
    rng = np.random.default_rng(3)
    a, b = _pairs(rng, 4)
    h = flint.arb(2) ** -66
    checked = 0
    for k in range(len(a)):
        ab = [flint.arb(float(x)) for x in np.concatenate([a[k], b[k]])]
        jar, jbr = arb_jacobians(flint, a[k], b[k], arb_error(flint, a[k], b[k]))
        for j in range(6):
            plus, minus = list(ab), list(ab)
            plus[j] += h
            minus[j] -= h
            zp = arb_error_of_balls(flint, plus)
            zm = arb_error_of_balls(flint, minus)
            ref = jar if j < 3 else jbr
            for i in range(3):
                fd = (zp[i] - zm[i]) / (2 * h)
                assert abs(fd - ref[i, j % 3]) < 1e-30, (k, i, j)
                checked += 1
    assert checked == 4 * 6 * 3


# -- 3. boxes: sampled values and Jacobians inside the enclosures ---------------------

@pytest.fixture(scope="module")
def boxes_and_references():
    """Boxes (lo, hi) of a and b (N_BOXES of widths 1e-4 .. 0.2 rad, N_POINT_BOXES points),
    and for each sample: (box index, arb z, arb dz/da, arb dz/db)."""
    flint = _flint()
    rng = np.random.default_rng(4)
    ca, cb = _pairs(rng, N_BOXES, rmax=1.2, max_angle_deg=25.0, spread=0.5)
    pa, pb = _pairs(rng, N_POINT_BOXES)
    widths = np.concatenate([10 ** rng.uniform(-4, np.log10(0.2), N_BOXES),
                             np.zeros(N_POINT_BOXES)])
    centre = np.concatenate([np.concatenate([ca, pa]), np.concatenate([cb, pb])], axis=1)
    lo, hi = centre - widths[:, None] / 2, centre + widths[:, None] / 2
    corners = np.array(list(itertools.product((0, 1), repeat=6)), dtype=float)
    refs = []
    for k in range(len(widths)):
        if widths[k] == 0.0:
            pts = lo[k][None]
        else:
            frac = np.concatenate([corners[rng.choice(64, 16, replace=False)],
                                   rng.uniform(size=(N_SAMPLES - 16, 6))])
            pts = np.clip(lo[k] + frac * (hi[k] - lo[k]), lo[k], hi[k])
        for p in pts:
            zr = arb_error(flint, p[:3], p[3:])
            refs.append((k, zr, *arb_jacobians(flint, p[:3], p[3:], zr)))
    return lo, hi, widths, refs


def count_violations(flint, lo, hi, refs):
    """(samples whose z is outside the enclosure, samples whose Jacobian is outside)."""
    z, ja, jb = re_mod.rotation_error(IA(lo[:, :3], hi[:, :3]), IA(lo[:, 3:], hi[:, 3:]))
    assert ja is not None and jb is not None
    bad_z = bad_j = 0
    for k, zr, jar, jbr in refs:
        bad_z += not all(_inside(flint, z.lo[k, i], z.hi[k, i], zr[i]) for i in range(3))
        bad_j += not all(_inside(flint, j.lo[k, i, m], j.hi[k, i, m], jr[i, m])
                         for j, jr in ((ja, jar), (jb, jbr))
                         for i in range(3) for m in range(3))
    return bad_z, bad_j, z


def test_box_enclosures_contain_sampled_values_and_jacobians(boxes_and_references):
    flint = _flint()
    lo, hi, widths, refs = boxes_and_references
    assert len(refs) == N_BOXES * N_SAMPLES + N_POINT_BOXES
    bad_z, bad_j, z = count_violations(flint, lo, hi, refs)
    assert np.isfinite(z.lo).all() and np.isfinite(z.hi).all()     # every box in domain
    assert (bad_z, bad_j) == (0, 0)
    # not vacuous: the enclosures are of the order of the boxes
    assert (z.width().max(axis=1) < 20 * widths + 1e-12).all()


# -- 4. a = b: exact limits -----------------------------------------------------------

def test_equal_rotations_give_zero_error_and_identity_jacobians():
    rng = np.random.default_rng(5)
    a = np.concatenate([np.zeros((1, 3)), rng.uniform(-1, 1, (5, 3)), [[1e-9, 0, -2e-9]]])
    z, ja, jb = rotation_error(IA(a), IA(a))
    assert ja is not None and jb is not None
    assert z.contains(0.0).all() and (z.mag() < 1e-14).all()
    eye = np.eye(3)
    assert ja[0].contains(eye).all() and jb[0].contains(-eye).all()
    assert (ja[0].width() < 1e-12).all() and (jb[0].width() < 1e-12).all()
    # for a = b, dz/da = J_l(a) = -dz/db
    flint = _flint()
    for k in range(1, 6):
        jl = _left_jacobian(flint, [flint.arb(float(x)) for x in a[k]])
        for i, j in itertools.product(range(3), range(3)):
            assert _inside(flint, ja.lo[k, i, j], ja.hi[k, i, j], jl[i, j])
            assert _inside(flint, jb.lo[k, i, j], jb.hi[k, i, j], -jl[i, j])


# -- 5. out of the domain: the whole real line ---------------------------------------

def test_rows_outside_the_domain_are_the_whole_real_line():
    x = np.array([1.0, 0.0, 0.0])
    deg = np.radians(1.0)
    cases = [  # (a lo, a hi, b, in the domain): one condition violated per refused row
        (2.5 * x, 2.5 * x, 1.9 * x, False),         # |a| > 2 (error 0.6 rad)
        (1.9 * x, 1.9 * x, 2.5 * x, False),         # |b| > 2
        (100 * deg * x, 100 * deg * x, 0 * x, False),   # error 100 deg: t > 1
        (60 * deg * x, 60 * deg * x, 0 * x, False),     # error 60 deg: 1/4 < t < 1
        (1.9 * x, 1.9 * x, -1.9 * x, False),        # error 3.8 rad: w < 0
        (1.95 * x, 2.05 * x, 1.9 * x, False),       # a box reaching |a| = 2.05
        (0.3 * x, 0.3 * x, 0.2 * x, True),
        (52 * deg * x, 52 * deg * x, 0 * x, True),   # t = tan(26 deg)^2 < 1/4
    ]
    lo_a, hi_a, b, inside = (np.array(c) for c in zip(*cases, strict=True))
    z, ja, jb = rotation_error(IA(lo_a, hi_a), IA(b))
    assert ja is not None and jb is not None
    for enc in (z, ja, jb):
        flat_lo = enc.lo.reshape(len(cases), -1)
        flat_hi = enc.hi.reshape(len(cases), -1)
        assert (flat_lo[~inside] == -np.inf).all() and (flat_hi[~inside] == np.inf).all()
        assert np.isfinite(flat_lo[inside]).all() and np.isfinite(flat_hi[inside]).all()
    assert z[6].contains(0.1 * x).all() and z[7].contains(52 * deg * x).all()
    # unbounded and NaN boxes (divisors containing 0 on the way) are refused, not raised
    lo = np.array([[-np.inf, 0, 0], [np.nan] * 3, [0.1, 0, 0]])
    hi = np.array([[np.inf, 0, 0], [np.nan] * 3, [0.1, 0, 0]])
    z, ja, _ = rotation_error(IA(lo, hi), IA(np.zeros((3, 3))))
    assert ja is not None
    assert (z.lo[:2] == -np.inf).all() and (ja.hi[:2] == np.inf).all()
    assert z[2].contains(np.array([0.1, 0, 0])).all() and (z[2].width() < 1e-12).all()
    with pytest.raises(ValueError):
        rotation_error(IA(np.zeros((2, 3))), IA(np.zeros((3, 3))))


# -- 6. the containment check detects an unsound enclosure ---------------------------

@pytest.mark.parametrize("series", ["C", "S", "H", "dC", "dS", "dH"])
def test_containment_check_catches_a_dropped_series_remainder(monkeypatch, series,
                                                              boxes_and_references):
    """One series (C, S, H or a derivative series) cut to 2 terms, so that its remainder
    is large: kept, every sample is still inside (the tail bound is sound where it
    matters); dropped, the check of test 3 fails (z for C, S, H, the Jacobians for the
    derivative series)."""
    flint = _flint()
    lo, hi, _, refs = boxes_and_references
    monkeypatch.setattr(re_mod, "_TERMS", {**re_mod._TERMS, series: 2})
    bad_z, bad_j, z = count_violations(flint, lo, hi, refs)
    assert (bad_z, bad_j) == (0, 0)
    assert np.isfinite(z.lo).all()                              # still in the domain

    tail = re_mod._tail
    monkeypatch.setattr(re_mod, "_tail", lambda x, s, n: np.zeros_like(x)
                        if s.name == series else tail(x, s, n))
    bad_z, bad_j, _ = count_violations(flint, lo, hi, refs)
    if series.startswith("d"):
        assert bad_z == 0 and bad_j > 0
    else:
        assert bad_z > 0

"""Affine branch enclosures, their sensitivities and the planar Hessian of H: soundness."""

from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.certify.enclosure import enclose_branch
from cdpr_accuracy.certify.interval import IntervalArray as IA
from cdpr_accuracy.certify.interval_residual import (
    IntervalResidual,
    force_coordinates,
    slope_coordinates,
    slope_jacobian,
)
from cdpr_accuracy.certify.parameter_boxes import box_centres, q_box, q_to_p
from cdpr_accuracy.certify.point_proofs import prove_points
from cdpr_accuracy.certify.slope_hessian import planar_slope_hessian, spatial_slope_hessian
from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.kinematics.newton import newton_batch
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.scenario import load_scenario
from cdpr_accuracy.uncertainty.continuation import continue_batch

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.fixture(scope="module", params=["merlet2019_planar", "merlet2019_planar_lengths"])
def case(request):
    sc = load_scenario(CONFIG / f"{request.param}.yaml")
    ik = solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.nominal_moduli)
    return sc, ik, space, Residual(sc.robot)


def sub_box(space, frac):
    hi = space.upper.copy()
    lo = hi - frac * (space.upper - space.lower)
    return lo, hi


def centre_solution(space, res, ik, lo, hi):
    pc = box_centres(space, lo[None], hi[None])
    return continue_batch(res, space, ik.y[None], space.nominal_vector()[None], pc,
                          None).y


def _fd_sensitivities(space, res, yc, qq, h, iters):
    """Central differences (N, m) of the solution y in q at ``qq`` (steps ``h``),
    solved by Newton from the centre solution ``yc`` (1, N)."""
    cols = []
    for j in range(space.m):
        qp, qm = qq.copy(), qq.copy()
        qp[j] += h[j]
        qm[j] -= h[j]
        yp, _, _ = newton_batch(res, space, yc.copy(), q_to_p(space, qp[None]), 1e-15, iters)
        ym, _, _ = newton_batch(res, space, yc.copy(), q_to_p(space, qm[None]), 1e-15, iters)
        cols.append((yp[0] - ym[0]) / (2 * h[j]))
    return np.stack(cols, axis=-1)


def test_tube_contains_solutions_and_sensitivities(case):
    sc, ik, space, res = case
    lo, hi = sub_box(space, 0.1)
    yc = centre_solution(space, res, ik, lo, hi)
    enc = enclose_branch(space, yc, lo[None], hi[None])
    assert enc.ok[0] and enc.sens_ok[0]
    rng = np.random.default_rng(3)
    ps = lo + (hi - lo) * rng.uniform(0, 1, (200, space.m))
    ps[:16] = np.where((np.arange(16)[:, None] >> np.arange(space.m)) & 1, hi, lo)  # vertices
    ys, conv, _ = newton_batch(res, space, np.repeat(yc, 200, axis=0), ps, 1e-14, 20)
    assert conv.all()
    # every solution lies in the hull and in the affine tube at its own parameters
    # (the tube of a planar robot is in the slope coordinates)
    assert enc.slope
    assert np.all(enc.y.lo[0] <= ys) and np.all(ys <= enc.y.hi[0])
    q = q_box(space, ps, ps)
    off = enc.offset(q, np.zeros(200, dtype=int))
    z = enc.tube_coordinates(ys) - off.mid()
    tol = off.rad() + 1e-15
    assert np.all(enc.z.lo[0] - tol <= z) and np.all(z <= enc.z.hi[0] + tol)
    # the remainder is second order: far narrower than the motion over the box
    motion = slope_coordinates(enc.y[0:1]).rad()[0] * 2
    assert np.all(enc.z.hi[0] - enc.z.lo[0] <= 0.5 * motion + 1e-9)
    # finite-difference sensitivities dy/dq at random points lie in the IFT enclosure
    qc = q_box(space, ps, ps).mid()
    for qq in qc[16:26]:
        h = 1e-5 * (q_box(space, lo[None], hi[None]).hi[0] - q_box(space, lo[None], hi[None]).lo[0])
        fd = _fd_sensitivities(space, res, yc, qq, h, 20)
        slack = 1e-5 * (np.abs(fd) + np.abs(enc.dy_dq.mid()[0]) + 1e-9)
        assert np.all(enc.dy_dq.lo[0] - slack <= fd) and np.all(fd <= enc.dy_dq.hi[0] + slack)


@pytest.mark.parametrize("shift", [0.05, 0.5])
def test_wrong_centre_is_never_a_wrong_enclosure(case, shift):
    """A centre that is not a solution: either no proof, or (epsilon-inflation reached
    the true solution) an enclosure that still holds the true solutions."""
    sc, ik, space, res = case
    lo, hi = sub_box(space, 0.05)
    good = centre_solution(space, res, ik, lo, hi)
    bogus = good.copy()
    bogus[0, 0] += shift
    enc = enclose_branch(space, bogus, lo[None], hi[None])
    if not enc.ok[0]:
        assert np.all(np.isinf(enc.y.lo[0]))
        return
    ps = np.array([lo, hi, 0.5 * (lo + hi)])
    ys, conv, _ = newton_batch(res, space, np.repeat(good, 3, axis=0), ps, 1e-14, 20)
    assert conv.all()
    assert np.all(enc.y.lo[0] <= ys) and np.all(ys <= enc.y.hi[0])


def test_point_proofs_are_tight_and_fail_off_solution(case):
    sc, ik, space, res = case
    p = space.upper[None]
    y = continue_batch(res, space, ik.y[None], space.nominal_vector()[None], p, None).y
    pr = prove_points(space, y, p)
    assert pr.ok[0]
    # the float solution (converged to ~1e-13) is within its accuracy of the enclosure
    near = 1e-12 * (1 + np.abs(y[0]))
    assert np.all(pr.t.lo[0] - near <= y[0]) and np.all(y[0] <= pr.t.hi[0] + near)
    assert np.all(pr.t.hi[0] - pr.t.lo[0] < 1e-11 * (1 + np.abs(y[0])))
    off = y.copy()
    off[0, 3] += 1e-3
    assert not prove_points(space, off, p).ok[0]


def _jw(res, v, l0, e):
    """Float Jacobian of G(v) = H(pose, Fx, Fx t) in (v, kappa, L0) (N, N + 2n)."""
    ev = res.evaluate(force_coordinates(v)[None], l0[None], e[None], parameter_jacobian=True)
    jk = -ev.jac_e * (e * e)[None, None, :]
    return np.concatenate([slope_jacobian(ev.jac, v[None]), jk, ev.jac_l0], axis=-1)[0]


def _fd_hessian(jw, v, l0, e):
    """Central differences (N, V, V) of the float Jacobian ``jw(v, l0, e)`` (N, V) in
    ``w = (v, kappa, L0)``, and their tolerance (relative part plus the noise of
    differencing, ~eps |J| / h per entry)."""
    size, n = len(v), len(l0)
    w0 = np.r_[v, 1 / e, l0]
    steps = np.array([1e-6 * abs(w0[b]) if size <= b < size + n else 1e-6 * (1 + abs(w0[b]))
                      for b in range(size + 2 * n)])
    fd = np.zeros((size, size + 2 * n, size + 2 * n))
    for b in range(size + 2 * n):
        vals = []
        for sg in (1, -1):
            w = w0.copy()
            w[b] += sg * steps[b]
            vals.append(jw(w[:size], w[size + n:], 1 / w[size:size + n]))
        fd[:, :, b] = (vals[0] - vals[1]) / (2 * steps[b])
    jmag = np.abs(jw(v, l0, e))
    noise = 1e-9 * jmag.max(axis=1, keepdims=True)[:, :, None] / steps[None, None, :] * 1e3
    return fd, 1e-5 * np.abs(fd) + noise + 1e-9


def test_planar_slope_hessian_matches_finite_differences_and_encloses_a_box():
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    ik = solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)
    res, ires = Residual(sc.robot), IntervalResidual(sc.robot)
    n, size = 4, 11
    qvars = [("E", i) for i in range(n)] + [("L0", i) for i in range(n)]
    rng = np.random.default_rng(0)
    v_nom = slope_coordinates(ik.y)
    scale = np.r_[0.01, 0.01, 0.05, 0.5 * np.ones(n), 0.02 * np.ones(n)]
    box_v = IA(v_nom - 2 * scale, v_nom + 2 * scale)[None]
    box_l0 = IA(ik.lengths * 0.98, ik.lengths * 1.02)[None]
    box_e = IA(np.full(n, 4.0e6), np.full(n, 5.0e6))[None]
    hbox = planar_slope_hessian(ires, box_v, box_l0, box_e, qvars)
    for _ in range(6):
        v = v_nom + rng.uniform(-1, 1, size) * scale
        l0 = ik.lengths * (1 + 0.01 * rng.uniform(-1, 1, n))
        e = rng.uniform(4.1e6, 4.9e6, n)
        fd, tol = _fd_hessian(lambda vv, ll, ee: _jw(res, vv, ll, ee), v, l0, e)
        hp = planar_slope_hessian(ires, IA(v)[None], IA(l0)[None], IA(e)[None], qvars)
        assert np.all(np.abs(hp.mid()[0] - fd) <= tol)
        # the point Hessian lies in the box enclosure
        assert np.all(hbox.lo[0] <= hp.lo[0]) and np.all(hp.hi[0] <= hbox.hi[0])


def _jw_spatial(res, v, l0, e):
    """Float Jacobian of G(v) = H(p, r, Fx, Fx t) in (v, kappa, L0) (N, N + 2n), spatial."""
    ev = res.evaluate(force_coordinates(v, 6)[None], l0[None], e[None],
                      parameter_jacobian=True)
    jk = -ev.jac_e * (e * e)[None, None, :]
    return np.concatenate([slope_jacobian(ev.jac, v[None], 6), jk, ev.jac_l0], axis=-1)[0]


def test_spatial_slope_hessian_matches_finite_differences_and_encloses_a_box():
    """CoGiRo (8 cables, 6 dof) near its nominal pose, rotated by up to 0.05 rad: the
    point enclosure contains the central differences of the float slope Jacobian
    (every entry, pose/force/parameter), and the box enclosure the point ones."""
    from cdpr_accuracy.analysis import nominal_state

    sc = load_scenario(CONFIG / "cogiro.yaml")
    ik = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    res, ires = Residual(sc.robot), IntervalResidual(sc.robot)
    n, dof = 8, 6
    size = dof + 2 * n
    qvars = [("E", i) for i in range(n)] + [("L0", i) for i in range(n)]
    rng = np.random.default_rng(3)
    v_nom = slope_coordinates(ik.y[None], 6)[0]
    scale = np.r_[0.01 * np.ones(3), 0.05 * np.ones(3), 5.0 * np.ones(n), 0.02 * np.ones(n)]
    box_v = IA(v_nom - 2 * scale, v_nom + 2 * scale)[None]
    box_l0 = IA(ik.lengths * 0.999, ik.lengths * 1.001)[None]
    box_e = IA(np.full(n, 5.0e10), np.full(n, 6.6e10))[None]
    hbox = spatial_slope_hessian(ires, box_v, box_l0, box_e, qvars)
    assert np.all(np.isfinite(hbox.lo)) and np.all(np.isfinite(hbox.hi))
    for _ in range(3):
        v = v_nom + rng.uniform(-1, 1, size) * scale
        l0 = ik.lengths * (1 + 0.001 * rng.uniform(-1, 1, n))
        e = rng.uniform(5.1e10, 6.5e10, n)
        fd, tol = _fd_hessian(lambda vv, ll, ee: _jw_spatial(res, vv, ll, ee), v, l0, e)
        hp = spatial_slope_hessian(ires, IA(v)[None], IA(l0)[None], IA(e)[None], qvars)
        assert np.all(hp.lo[0] - tol <= fd) and np.all(fd <= hp.hi[0] + tol)
        # tight: at a point the rotation-rotation entries have the width of the tail
        # |b| (exp|r| - 1) of the series of R b (times the forces in the equilibrium);
        # the others only that of the cable block's interval means (~1e-6)
        width = hp.hi[0] - hp.lo[0]
        rot = np.zeros(width.shape[1:], dtype=bool)
        rot[3:6, 3:6] = True
        assert np.all(width[:, ~rot] <= 1e-5 * (1 + np.abs(fd[:, ~rot])))
        bnorm = np.linalg.norm(sc.robot.attachments - sc.robot.attachments.mean(0), axis=1)
        tau = np.max(np.linalg.norm(ires.attachments.hi, axis=1)) * np.expm1(
            np.linalg.norm(v[3:6]) * 1.001)
        assert bnorm.max() > 0.5 and tau > 0
        fx, t = v[6:6 + n], v[6 + n:]
        assert np.all(width[:n][:, rot] <= 2.01 * np.sqrt(2) * tau)   # (u0, u1) . tail
        assert np.all(width[n:2 * n][:, rot] <= 2.01 * tau)
        # equilibrium: the tail times Fx_i |(u_i, t_i)|_1 (<= 2 + |t_i|), from both the
        # moment arms and the cross products, twice (interval width)
        assert np.all(width[2 * n:][:, rot] <= 4.0 * tau * np.sum(fx * (2 + np.abs(t))))
        assert np.all(hbox.lo[0] <= hp.lo[0]) and np.all(hp.hi[0] <= hbox.hi[0])


def test_chunked_threaded_batches_equal_their_chunks_alone(case, monkeypatch):
    """A batch wider than a chunk is proven in chunks, in threads: the result is, row
    by row and bit for bit, that of each chunk proven alone, for any thread count; a
    box proven alone is proven in the batch and failed boxes (centres far off the
    branch, a whole chunk of them: no sensitivities there) stay failed. (Bit equality
    with a box proven alone is not expected: the outward rounding of an array depends
    on its size, by an ulp.)"""
    import dataclasses

    import cdpr_accuracy.certify.enclosure as enc_mod
    sc, ik, space, res = case
    monkeypatch.setattr(enc_mod, "ENCLOSURE_CHUNK", 4)
    rng = np.random.default_rng(11)
    k = 11                                                  # 3 chunks, the last partial
    frac = rng.uniform(0.02, 0.3, (k, 1))
    hi = np.repeat(space.upper[None], k, axis=0)
    lo = hi - frac * (space.upper - space.lower)
    pc = box_centres(space, lo, hi)
    yc = continue_batch(res, space, np.repeat(ik.y[None], k, axis=0),
                        np.repeat(space.nominal_vector()[None], k, axis=0), pc, None).y
    yc[4:8, 0] += 0.5                            # not solutions: a chunk without a proof
    one = [enclose_branch(space, yc[i:i + 1], lo[i:i + 1], hi[i:i + 1]) for i in range(k)]
    assert [bool(e.ok[0]) for e in one] == [True] * 4 + [False] * 4 + [True] * 3
    chunks = [enclose_branch(space, yc[s:s + 4], lo[s:s + 4], hi[s:s + 4])
              for s in range(0, k, 4)]
    assert chunks[1].dy_dq is None                   # no sensitivities in that chunk
    for threads in (1, 2, 3):
        enc = enclose_branch(space, yc, lo, hi, threads=threads)
        np.testing.assert_array_equal(enc.ok, [e.ok[0] for e in one])
        np.testing.assert_array_equal(enc.sens_ok, [e.sens_ok[0] for e in one])
        assert enc.tests == sum(e.tests for e in chunks)
        for f in dataclasses.fields(enc):
            got = getattr(enc, f.name)
            if isinstance(got, IA):
                for name, inf in (("lo", -np.inf), ("hi", np.inf)):
                    # a chunk without sensitivities counts as unbounded rows
                    want = np.concatenate([
                        getattr(getattr(e, f.name), name) if getattr(e, f.name) is not None
                        else np.full((len(e.ok),) + got.shape[1:], inf) for e in chunks])
                    np.testing.assert_array_equal(getattr(got, name), want)
            elif isinstance(got, np.ndarray):
                np.testing.assert_array_equal(
                    got, np.concatenate([getattr(e, f.name) for e in chunks]))


def _cogiro(tolerance: float):
    from cdpr_accuracy.analysis import nominal_state
    from cdpr_accuracy.model.scenario import parse_yaml, scenario_from_dict

    d = parse_yaml((CONFIG / "cogiro.yaml").read_text())
    d["uncertainty"]["length_tolerance"] = tolerance
    sc = scenario_from_dict(d, "cogiro")
    nom = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    return sc, nom, ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)


def test_rotate_rows_is_the_unit_triangular_row_transform():
    """``rotate_rows`` is ``P x`` with ``P = I + sum_i tau_i e_i e_(n+i)'``, for vectors
    and along the row axis of matrices, in floats and (enclosing) in intervals."""
    from cdpr_accuracy.certify.interval_residual import rotate_rows

    rng = np.random.default_rng(5)
    b, n, size = 3, 4, 11
    tau = rng.normal(size=(b, n))
    pmat = np.repeat(np.eye(size)[None], b, axis=0)
    pmat[:, np.arange(n), n + np.arange(n)] = tau
    x = rng.normal(size=(b, size))
    a = rng.normal(size=(b, size, 7))
    np.testing.assert_allclose(rotate_rows(x, tau, n), (pmat @ x[..., None])[..., 0],
                               rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(rotate_rows(a, tau, n, -2), pmat @ a, rtol=1e-14, atol=1e-14)
    box = rotate_rows(IA(a - 1e-3, a + 1e-3), tau, n, -2)
    for _ in range(20):
        pt = a + rng.uniform(-1e-3, 1e-3, a.shape)
        got = pmat @ pt
        assert np.all(box.lo <= got + 1e-14) and np.all(got <= box.hi + 1e-14)
    # rows >= 2n (the equilibrium) and the z rows are unchanged
    np.testing.assert_array_equal(rotate_rows(x, tau, n)[:, n:], x[:, n:])


@pytest.mark.parametrize("planar", [True, False])
def test_rotated_hessian_is_that_of_the_rotated_residual_and_keeps_the_cancellation(planar):
    """With ``tau`` the Hessian is that of ``P G`` (``P`` of :func:`rotate_rows`): at
    points it contains ``P`` times the central differences of the float Jacobian, and
    the box enclosure contains the point ones. In the rotated x rows the sag's
    force-force curvature cancels (``phi'(b) = (tau - b)/s_b^3``): over a box of forces
    as wide as a branch's, that entry is far narrower than the sum of the x and z
    entries enclosed apart (which is what the contraction used to see)."""
    from cdpr_accuracy.certify.interval_residual import rotate_rows
    from cdpr_accuracy.certify.slope_hessian import _cable_block, _HessianBuilder, slope_hessian

    if planar:
        sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
        ik = solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)
        dof, n, jw = 3, 4, _jw
        e_lo, e_hi = 4.0e6, 5.0e6
    else:
        sc, ik, _ = _cogiro(0.0)
        dof, n, jw = 6, 8, _jw_spatial
        e_lo, e_hi = 5.0e10, 6.6e10
    res, ires = Residual(sc.robot), IntervalResidual(sc.robot)
    size = dof + 2 * n
    qvars = [("E", i) for i in range(n)] + [("L0", i) for i in range(n)]
    v_nom = slope_coordinates(ik.y[None], dof)[0]
    fx_nom = v_nom[dof:dof + n]
    # the chord's slope, as the enclosure takes it
    tau = (v_nom[dof + n:] - 0.5 * ires.weight.mid() * ik.lengths / fx_nom)[None]
    pose_scale = np.r_[0.002 * np.ones(dof)]
    # forces +- 20 %, slopes +- 1e-3: the motion of a branch over a wide parameter box
    scale = np.r_[pose_scale, 0.2 * fx_nom, 1e-3 * np.ones(n)]
    box_v = IA(v_nom - scale, v_nom + scale)[None]
    box_l0 = IA(ik.lengths * (1 - 1e-4), ik.lengths * (1 + 1e-4))[None]
    box_e = IA(np.full(n, e_lo), np.full(n, e_hi))[None]
    plain = slope_hessian(ires, box_v, box_l0, box_e, qvars)
    rot = slope_hessian(ires, box_v, box_l0, box_e, qvars, tau)
    assert np.all(np.isfinite(rot.lo)) and np.all(np.isfinite(rot.hi))
    rng = np.random.default_rng(8)
    for _ in range(3):
        v = v_nom + rng.uniform(-1, 1, size) * scale
        l0 = ik.lengths * (1 + 1e-4 * rng.uniform(-1, 1, n))
        e = rng.uniform(e_lo, e_hi, n)
        fd, tol = _fd_hessian(lambda vv, ll, ee: jw(res, vv, ll, ee), v, l0, e)
        fd_rot = rotate_rows(fd[None], tau, n, 1)[0]
        tol_rot = rotate_rows(tol[None], np.abs(tau), n, 1)[0]
        hp = slope_hessian(ires, IA(v)[None], IA(l0)[None], IA(e)[None], qvars, tau)
        assert np.all(hp.lo[0] - tol_rot <= fd_rot) and np.all(fd_rot <= hp.hi[0] + tol_rot)
        # the direct forms of the rotated sag entries hold the differences on their own
        # (the Hessian intersects them with the rows' sum: a wrong form would not show
        # at points, where the sum alone is kept when the two do not meet)
        args = (IA(v[dof:dof + n])[None], IA(v[dof + n:])[None], IA(l0)[None],
                IA(e)[None], qvars, dof, tau)
        direct = _cable_block(_HessianBuilder(1, size, len(qvars)),
                              IntervalResidual(sc.robot, compiled=False), *args)
        assert len(direct) == 6         # (Fx, Fx), (Fx, t), (t, t) and three with L0
        # the compiled kernel's direct forms are the numpy ones
        kernel = _cable_block(_HessianBuilder(1, size, len(qvars)),
                              IntervalResidual(sc.robot, compiled=True), *args)[0].values
        for j, (rows, a, b, val) in enumerate(direct):
            want, slack = fd_rot[rows, a, b], tol_rot[rows, a, b]
            assert np.all(val.lo[0] - slack <= want) and np.all(want <= val.hi[0] + slack)
            assert np.all(val.hi[0] - val.lo[0] <= 1e-6 * (1 + np.abs(want)))
            np.testing.assert_allclose(kernel[0, :, j, 0], val.lo[0], rtol=1e-13, atol=0)
            np.testing.assert_allclose(kernel[0, :, j, 1], val.hi[0], rtol=1e-13, atol=0)
        assert np.all(rot.lo[0] <= hp.lo[0]) and np.all(hp.hi[0] <= rot.hi[0])
    cab = np.arange(n)
    col = dof + cab
    w_rot = (rot.hi - rot.lo)[0, cab, col, col]
    w_sum = ((plain.hi - plain.lo)[0, cab, col, col]
             + np.abs(tau[0]) * (plain.hi - plain.lo)[0, n + cab, col, col])
    # measured: 0.06-0.08 for the published (heavily sagging) cables, below 0.01 for
    # CoGiRo's; the factor is what the Krawczyk contraction gains on that entry
    assert np.all(w_rot <= (0.15 if planar else 0.02) * w_sum), w_rot / w_sum


@pytest.mark.parametrize("tolerance, e_frac", [(0.0, 1.0), (5e-4, 0.5)])
def test_spatial_tube_contains_solutions_and_sensitivities(tolerance, e_frac):
    """CoGiRo: one enclosure proves the whole box of the 8 moduli (5.0e10..6.6e10 Pa),
    and one the 16-parameter box with the rest lengths +- 0.5 mm and half the modulus
    range. Solutions at vertices and random points lie in the hull and in the tube at
    their parameters, and central differences of dy/dq in its sensitivity enclosure."""
    sc, nom, space = _cogiro(tolerance)
    res = Residual(sc.robot)
    is_e = np.array([p.kind == "E" for p in space.parameters])
    lo = np.where(is_e, space.upper - e_frac * (space.upper - space.lower), space.lower)
    hi = space.upper.copy()
    pc = box_centres(space, lo[None], hi[None])
    yc, _, _ = newton_batch(res, space, nom.y[None].copy(), pc, 1e-15, 20)
    enc = enclose_branch(space, yc, lo[None], hi[None])
    assert enc.ok[0] and enc.sens_ok[0]
    rng = np.random.default_rng(4)
    k = 120
    ps = lo + (hi - lo) * rng.uniform(0, 1, (k, space.m))
    ps[:60] = np.where(rng.integers(0, 2, (60, space.m)) == 1, hi, lo)       # vertices
    cr = continue_batch(res, space, np.repeat(nom.y[None], k, axis=0),
                        space.nominal_vector(), ps, None)
    assert cr.success.all(), cr.message
    ys = cr.y
    assert np.all(enc.y.lo[0] <= ys) and np.all(ys <= enc.y.hi[0])
    q = q_box(space, ps, ps)
    off = enc.offset(q, np.zeros(k, dtype=int))
    z = enc.tube_coordinates(ys) - off.mid()
    tol = off.rad() + 1e-12 * (1 + np.abs(enc.tube_coordinates(ys)))
    assert np.all(enc.z.lo[0] - tol <= z) and np.all(z <= enc.z.hi[0] + tol)
    qb = q_box(space, lo[None], hi[None])
    h = 1e-4 * (qb.hi[0] - qb.lo[0])
    for qq in q.mid()[60:63]:
        fd = _fd_sensitivities(space, res, yc, qq, h, 30)
        slack = 1e-4 * (np.abs(fd) + np.abs(enc.dy_dq.mid()[0])) + 1e-9
        assert np.all(enc.dy_dq.lo[0] - slack <= fd) and np.all(fd <= enc.dy_dq.hi[0] + slack)


@pytest.mark.parametrize("frac", [0.02, 0.1, 0.4, 1.0])
def test_compiled_krawczyk_rounds_equal_the_numpy_rounds(case, frac, monkeypatch):
    """The compiled round of the affine enclosure (compiled_enclosure) against the numpy
    round on the same boxes, from small to the whole parameter box (where proofs start to
    fail): the same boxes proven, in the same number of tests, enclosures of the branch
    and of dy/dq equal up to rounding (overlapping, widths within 1e-6)."""
    import cdpr_accuracy.certify.enclosure as enc_mod

    sc, ik, space, res = case
    rng = np.random.default_rng(int(frac * 100))
    full_lo, full_hi = space.lower, space.upper
    lo = np.empty((6, space.m))
    hi = np.empty((6, space.m))
    for k in range(6):
        w = frac * (full_hi - full_lo)
        c = full_lo + (full_hi - full_lo - w) * rng.random(space.m)
        lo[k], hi[k] = c, c + w
    yc = np.concatenate([centre_solution(space, res, ik, lo[k], hi[k]) for k in range(6)])
    assert space.robot.dof + 2 * space.robot.n_cables <= enc_mod.COMPILED_TERMS_MAX_UNKNOWNS
    got = enclose_branch(space, yc, lo, hi)
    monkeypatch.setattr(enc_mod, "COMPILED_TERMS_MAX_UNKNOWNS", 0)
    ref = enclose_branch(space, yc, lo, hi)
    np.testing.assert_array_equal(got.ok, ref.ok)
    np.testing.assert_array_equal(got.sens_ok, ref.sens_ok)
    assert got.tests == ref.tests
    compared = 0
    for a, b in ((got.y, ref.y), (got.z, ref.z), (got.dy_dq, ref.dy_dq)):
        if b is None:                     # no box proven: no sensitivities in either
            assert a is None and not ref.ok.any()
            continue
        fin = np.isfinite(b.lo) & np.isfinite(b.hi)
        np.testing.assert_array_equal(fin, np.isfinite(a.lo) & np.isfinite(a.hi))
        assert np.all((a.lo <= b.hi) & (b.lo <= a.hi))
        wa, wb = (a.hi - a.lo)[fin], (b.hi - b.lo)[fin]
        scale = np.maximum(np.abs(b.lo), np.abs(b.hi))[fin]
        assert np.all(np.abs(wa - wb) <= 1e-6 * wb + 1e-12 * scale + 1e-300)
        compared += int(fin.sum())
    if frac <= 0.1:
        assert got.ok.all() and compared > 0


@pytest.mark.parametrize("mode", ["down", "up", "zero", "nearest"])
def test_compiled_krawczyk_rounds_in_every_rounding_mode(case, mode, monkeypatch):
    """Run under each IEEE rounding mode, the compiled rounds prove what the numpy rounds
    prove, and their enclosures hold the solutions of the parameter box's vertices."""
    from test_interval import rounding

    import cdpr_accuracy.certify.enclosure as enc_mod

    sc, ik, space, res = case
    lo, hi = sub_box(space, 0.1)
    yc = centre_solution(space, res, ik, lo, hi)
    with rounding(mode):
        got = enclose_branch(space, yc, lo[None], hi[None])
    monkeypatch.setattr(enc_mod, "COMPILED_TERMS_MAX_UNKNOWNS", 0)
    with rounding(mode):
        ref = enclose_branch(space, yc, lo[None], hi[None])
    assert got.ok[0] and ref.ok[0]
    assert np.all((got.y.lo <= ref.y.hi) & (ref.y.lo <= got.y.hi))
    ps = np.where((np.arange(2 ** min(space.m, 6))[:, None] >> np.arange(space.m)) & 1, hi, lo)
    ys, conv, _ = newton_batch(res, space, np.repeat(yc, len(ps), axis=0), ps, 1e-14, 20)
    assert conv.all()
    assert np.all(got.y.lo[0] <= ys) and np.all(ys <= got.y.hi[0])


def test_compiled_round_skips_only_exact_zeros(monkeypatch):
    """The compiled round visits only the nonzero pattern of W and the parameters whose
    offset is not the exact zero (compiled_enclosure.sparsity): on real chunks of the
    planar robot with every geometry source, over full boxes and boxes fixed in all but
    two parameters, its bounds equal those of the loops over every index bit for bit;
    a NaN operand makes its box NaN and leaves the other boxes as they were."""
    import cdpr_accuracy.certify.compiled_enclosure as ce
    from cdpr_accuracy.model.scenario import parse_yaml, scenario_from_dict

    d = parse_yaml((CONFIG / "merlet2019_planar.yaml").read_text())
    d["uncertainty"].update({"anchor_tolerance": 0.001, "attachment_tolerance": 0.001,
                             "mass": [0.9, 1.1]})
    sc = scenario_from_dict(d, "geometry")
    ik = solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.nominal_moduli)
    res = Residual(sc.robot)
    calls = []
    real = ce.enclosure_terms

    def record(*args, **kw):
        calls.append(args)
        return real(*args, **kw)

    monkeypatch.setattr(ce, "enclosure_terms", record)
    rng = np.random.default_rng(5)
    lo, hi = sub_box(space, 0.5)
    lo = np.stack([lo, space.lower])
    hi = np.stack([hi, space.upper])
    fixed = lo.copy()
    fixed_hi = lo.copy()
    free = rng.choice(space.m, 2, replace=False)
    fixed_hi[:, free] = hi[:, free]
    boxes_lo, boxes_hi = np.concatenate([lo, fixed]), np.concatenate([hi, fixed_hi])
    yc = np.concatenate([centre_solution(space, res, ik, boxes_lo[k], boxes_hi[k])
                         for k in range(4)])
    enclose_branch(space, yc, boxes_lo, boxes_hi)
    assert calls
    skipped_w = skipped_d = 0
    for args in calls:
        wptr, _, _, cnt = ce.sparsity(args[2], args[4])
        skipped_w += args[2].shape[1] * args[2].shape[2] - int(wptr[-1])
        skipped_d += int((args[4].shape[1] - cnt).sum())
        sparse = real(*args)
        dense = real(*args, dense=True)
        for a, b in zip(sparse, dense, strict=True):
            np.testing.assert_array_equal(a, b)
    assert skipped_w > 0 and skipped_d > 0          # both patterns were exercised
    args = list(calls[0])
    ref = real(*args)
    bad_lo = args[0].lo.copy()
    bad_lo[0, 0, 0, 0] = np.nan
    args[0] = IA(bad_lo, args[0].hi.copy())
    out = real(*args)
    for a, b in zip(out, ref, strict=True):
        assert np.isnan(a[0]).all()
        np.testing.assert_array_equal(a[1:], b[1:])

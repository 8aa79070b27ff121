"""Compiled float engine: cable, residual, Jacobians, Newton, continuation (docs/method.md §12).

The same formulas as :mod:`cdpr_accuracy.model.cable` and
:class:`~cdpr_accuracy.kinematics.residual.Residual` (which stay as the tested numpy
reference), written per batch element in numba (nopython, no fastmath, cached on
disk; the entry points release the GIL, so the node's executor threads run while a
worker computes), so the step-1 walk and the Newton corrections of step 2 run without
numpy's per-call overhead. Units and frames as in those modules: unknowns
``y = (X, Fx, Fz)`` (m, rad, N), rest lengths (m), moduli (Pa), world frame z up.
"""

from __future__ import annotations

import math
import os
import weakref
from typing import Any

import numpy as np
from numba import njit

from ..model import kernel_cache
from ..model.parameters import ParameterSpace
from ..model.robot import RobotModel

kernel_cache.refresh()   # before any kernel is loaded (stale callee caches)

__all__ = ["Geometry", "cache_directories", "continue_rounds", "geometry", "newton", "residual",
           "robot_geometry", "supports"]

_GL_X, _GL_W = np.polynomial.legendre.leggauss(12)
_GL_T = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W

#: see :data:`cdpr_accuracy.kinematics.newton.NOISE_FLOOR_STEP`
NOISE_FLOOR_STEP = 1e-9
#: parameter kinds of the kernels (codes of ``ParameterSpace.parameters``)
KIND_E, KIND_L0 = 0, 1

Geometry = tuple  # (anchors, attachments, areas, weights, mass * g, planar, l0, e, kind, cable)


_KINDS = {"E": KIND_E, "L0": KIND_L0}
#: ``CDPR_ACCURACY_KERNELS=numpy`` in the environment (read at import) runs the numpy
#: reference everywhere instead of the compiled kernels: the baseline of the benchmarks,
#: and a fallback should numba not work on a machine.
ENABLED = os.environ.get("CDPR_ACCURACY_KERNELS", "compiled").strip().lower() != "numpy"
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def cache_directories() -> set[str]:
    """Where numba caches the float kernels (next to this module when its directory is
    writable, else the user cache directory).
    """
    kernels: list[Any] = [_newton_batch, _continue_rounds]
    return {str(f._cache._cache_path) for f in kernels}


def supports(space: ParameterSpace) -> bool:
    """True when the kernels are enabled (:data:`ENABLED`) and model every parameter of
    ``space`` (kinds E and L0 of a plain :class:`ParameterSpace`, a robot without an
    external wrench); otherwise callers use the numpy reference.
    """
    return (ENABLED and type(space) is ParameterSpace
            and all(p.kind in _KINDS for p in space.parameters)
            and not np.any(space.robot.external_wrench))


def geometry(robot: RobotModel, space: ParameterSpace) -> Geometry:
    """The arrays the kernels read (cached per parameter space): the geometry of
    ``robot``, the nominal rest lengths (m) and moduli (Pa) of ``space`` and the kind
    and cable of each of its parameters.
    """
    per_space = _CACHE.setdefault(space, {})
    got = per_space.get(id(robot))
    if got is not None and got[0] is robot:
        return got[1]
    geom = _geometry(robot, space)
    per_space[id(robot)] = (robot, geom)
    return geom


def arr(x, dtype=np.float64) -> np.ndarray:
    """``x`` as a C-contiguous writable array: the one array type the kernels are
    compiled for (a read-only or strided input would compile, and cache, a variant).
    """
    return np.require(x, dtype, ["C", "W"])


def robot_geometry(robot: RobotModel) -> Geometry:
    """The kernels' arrays of ``robot`` alone (no uncertain parameter), for
    :func:`residual` at given rest lengths and moduli.
    """
    n = robot.n_cables
    return (arr(robot.anchors), arr(robot.attachments), arr(robot.areas), arr(robot.weights),
            float(robot.mass * robot.gravity), bool(robot.planar), np.zeros(n), np.zeros(n),
            np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))


def _geometry(robot: RobotModel, space: ParameterSpace) -> Geometry:
    l0 = arr(space.l0_nominal)
    e = arr(space.e_nominal)
    kind = np.array([_KINDS[p.kind] for p in space.parameters], dtype=np.int64)
    cable = np.array([p.cable for p in space.parameters], dtype=np.int64)
    return (arr(robot.anchors), arr(robot.attachments), arr(robot.areas), arr(robot.weights),
            float(robot.mass * robot.gravity), bool(robot.planar), l0, e, kind, cable)


# -- cable ----------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _means(a, b):
    """Means of 1/s, t/s, 1/s^3, t/s^3, t^2/s^3 over [b, a] (model.cable.means)."""
    d = a - b
    sa = math.sqrt(1.0 + a * a)
    sb = math.sqrt(1.0 + b * b)
    m1 = (a + b) / (sa + sb)
    m3 = (a + b) / ((sa + sb) * sa * sb)
    if a >= 0.0 and b <= 0.0:
        m_abs = 0.0
    else:
        m_abs = min(abs(a), abs(b))
    if d <= 0.5 * math.sqrt(1.0 + m_abs * m_abs):
        m0 = 0.0
        m2 = 0.0
        m4 = 0.0
        for k in range(_GL_T.size):
            t = b + d * _GL_T[k]
            inv_s2 = 1.0 / (1.0 + t * t)
            inv_s = math.sqrt(inv_s2)
            inv_s3 = inv_s * inv_s2
            m0 += inv_s * _GL_W[k]
            m2 += inv_s3 * _GL_W[k]
            m4 += t * t * inv_s3 * _GL_W[k]
        return m0, m1, m2, m3, m4
    if a * b > 0.0:
        if a < 0.0:
            p, q, sp, sq = -b, -a, sb, sa
        else:
            p, q, sp, sq = a, b, sa, sb
        k = 1.0 + (p + q) / (sp + sq)
        m0 = math.log1p(d * k / (q + sq)) / d
        m2 = (a + b) / ((a * sb + b * sa) * sa * sb)
    else:
        m0 = (math.asinh(a) - math.asinh(b)) / d
        m2 = (a / sa - b / sb) / d
    return m0, m1, m2, m3, m0 - m2


@njit(cache=True, error_model="numpy")
def _cable(fx, fz, l0, e, area, w, out):
    """Irvine state into ``out`` (16,): x, z, tau_a, tau_b, dx_dfx, dx_dfz, dz_dfz,
    dx_dl0, dz_dl0, dx_de, dz_de, dtb_dfx, dtb_dfz, dta_dfx, dta_dfz, dta_dl0.
    """
    c = 1.0 / (e * area)
    fx_ok = fx if fx > 0.0 else math.nan
    wl = w * l0
    a = fz / fx_ok
    b = (fz - wl) / fx_ok
    m0, m1, m2, m3, m4 = _means(a, b)
    tau_b = math.hypot(fx, fz)
    tau_a = math.hypot(fx, fz - wl)
    out[0] = l0 * (fx * c + m0)
    out[1] = l0 * ((fz - 0.5 * wl) * c + m1)
    out[2] = tau_a
    out[3] = tau_b
    out[4] = l0 * c + (l0 / fx_ok) * m4
    out[5] = -(l0 / fx_ok) * m3
    out[6] = l0 * c + (l0 / fx_ok) * m2
    k = c + 1.0 / tau_a
    out[7] = fx * k
    out[8] = (fz - wl) * k
    dc_de = 0.0 if math.isinf(e) else -c / e
    out[9] = fx * l0 * dc_de
    out[10] = (fz - 0.5 * wl) * l0 * dc_de
    out[11] = fx / tau_b
    out[12] = fz / tau_b
    out[13] = fx / tau_a
    out[14] = (fz - wl) / tau_a
    out[15] = -w * (fz - wl) / tau_a


# -- residual -------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _skew(v, k):
    k[0, 0], k[0, 1], k[0, 2] = 0.0, -v[2], v[1]
    k[1, 0], k[1, 1], k[1, 2] = v[2], 0.0, -v[0]
    k[2, 0], k[2, 1], k[2, 2] = -v[1], v[0], 0.0


@njit(cache=True, error_model="numpy")
def _residual_one(y, l0, e, geom, want_jac, h, jac, jl0, je, cs):
    """H (N,), and when ``want_jac`` dH/dy (N, N), dH/dL0 and dH/dE (N, n), at one
    point; ``cs`` (n, 18) receives the cable states, then the horizontal distance
    x_i(X) and the height z_i(X) of B_i above A_i (m). Residual.evaluate's layout.
    """
    anchors, attach, areas, weights, mg, planar = geom[0], geom[1], geom[2], geom[3], \
        geom[4], geom[5]
    n = anchors.shape[0]
    sp = np.zeros(6)
    if planar:
        dof = 3
        sp[0], sp[2], sp[4] = y[0], y[1], -y[2]
    else:
        dof = 6
        for k in range(6):
            sp[k] = y[k]
    r = sp[3:6]
    th2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    if th2 < 1e-8:
        s1 = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
        s2 = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
        s3 = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0
    else:
        th = math.sqrt(th2)
        s1 = math.sin(th) / th
        s2 = (1.0 - math.cos(th)) / (th * th)
        s3 = (th - math.sin(th)) / (th ** 3)
    kr = np.empty((3, 3))
    _skew(r, kr)
    kr2 = kr @ kr
    rot = np.eye(3) + s1 * kr + s2 * kr2
    jl = np.eye(3) + s2 * kr + s3 * kr2
    rb = np.empty((n, 3))
    u = np.empty((n, 2))
    xh = np.empty(n)
    f = np.empty((n, 3))
    eq6 = np.zeros(6)
    eq6[2] = -mg
    for i in range(n):
        for j in range(3):
            rb[i, j] = rot[j, 0] * attach[i, 0] + rot[j, 1] * attach[i, 1] \
                + rot[j, 2] * attach[i, 2]
        d0 = sp[0] + rb[i, 0] - anchors[i, 0]
        d1 = sp[1] + rb[i, 1] - anchors[i, 1]
        d2 = sp[2] + rb[i, 2] - anchors[i, 2]
        xh[i] = math.hypot(d0, d1)
        u[i, 0] = d0 / xh[i]
        u[i, 1] = d1 / xh[i]
        fxi = y[dof + i]
        fzi = y[dof + n + i]
        _cable(fxi, fzi, l0[i], e[i], areas[i], weights[i], cs[i])
        h[i] = cs[i, 0] - xh[i]
        h[n + i] = cs[i, 1] - d2
        cs[i, 16] = xh[i]
        cs[i, 17] = d2
        f[i, 0] = -fxi * u[i, 0]
        f[i, 1] = -fxi * u[i, 1]
        f[i, 2] = -fzi
        for j in range(3):
            eq6[j] += f[i, j]
        eq6[3] += rb[i, 1] * f[i, 2] - rb[i, 2] * f[i, 1]
        eq6[4] += rb[i, 2] * f[i, 0] - rb[i, 0] * f[i, 2]
        eq6[5] += rb[i, 0] * f[i, 1] - rb[i, 1] * f[i, 0]
    if planar:
        h[2 * n], h[2 * n + 1], h[2 * n + 2] = eq6[0], eq6[2], eq6[4]
    else:
        for j in range(6):
            h[2 * n + j] = eq6[j]
    if not want_jac:
        return
    # spatial layout (pose6, Fx, Fz) x (x, z, eq6), reduced for the planar robot below
    ns = 2 * n + 6
    js = np.zeros((ns, ns))
    skew_rb = np.empty((3, 3))
    skew_f = np.empty((3, 3))
    dd = np.zeros((3, 6))
    du = np.zeros((3, 6))
    for i in range(n):
        _skew(rb[i], skew_rb)
        d_rb_dr = -(skew_rb @ jl)
        dd[:, :] = 0.0
        for j in range(3):
            dd[j, j] = 1.0
            for k in range(3):
                dd[j, 3 + k] = d_rb_dr[j, k]
        for c in range(6):
            js[i, c] = -(u[i, 0] * dd[0, c] + u[i, 1] * dd[1, c])
            js[n + i, c] = -dd[2, c]
        js[i, 6 + i] = cs[i, 4]
        js[i, 6 + n + i] = cs[i, 5]
        js[n + i, 6 + i] = cs[i, 5]
        js[n + i, 6 + n + i] = cs[i, 6]
        p00 = (1.0 - u[i, 0] * u[i, 0]) / xh[i]
        p01 = (0.0 - u[i, 0] * u[i, 1]) / xh[i]
        p11 = (1.0 - u[i, 1] * u[i, 1]) / xh[i]
        for c in range(6):
            du[0, c] = p00 * dd[0, c] + p01 * dd[1, c]
            du[1, c] = p01 * dd[0, c] + p11 * dd[1, c]
            du[2, c] = 0.0
        fxi = y[dof + i]
        r0 = 2 * n
        _skew(f[i], skew_f)
        for c in range(6):
            for k in range(3):
                js[r0 + k, c] += -fxi * du[k, c]
        js[r0 + 0, 6 + i] = -u[i, 0]
        js[r0 + 1, 6 + i] = -u[i, 1]
        js[r0 + 2, 6 + i] = 0.0
        js[r0 + 2, 6 + n + i] = -1.0
        for k in range(3):
            for c in range(6):
                acc = 0.0
                for q in range(3):
                    acc += skew_rb[k, q] * (-fxi * du[q, c])
                if c >= 3:
                    for q in range(3):
                        acc -= skew_f[k, q] * d_rb_dr[q, c - 3]
                js[r0 + 3 + k, c] += acc
            js[r0 + 3 + k, 6 + i] = skew_rb[k, 0] * (-u[i, 0]) + skew_rb[k, 1] * (-u[i, 1])
            js[r0 + 3 + k, 6 + n + i] = -skew_rb[k, 2]
    if planar:
        N = 2 * n + 3
        for a in range(N):
            ra = a if a < 2 * n else 2 * n + 2 * (a - 2 * n)
            for b in range(N):
                if b < 3:
                    jac[a, b] = js[ra, 2 * b] * (-1.0 if b == 2 else 1.0)
                else:
                    jac[a, b] = js[ra, b + 3]
    else:
        jac[:, :] = js
    jl0[:, :] = 0.0
    je[:, :] = 0.0
    for i in range(n):
        jl0[i, i] = cs[i, 7]
        jl0[n + i, i] = cs[i, 8]
        je[i, i] = cs[i, 9]
        je[n + i, i] = cs[i, 10]


@njit(cache=True, error_model="numpy", nogil=True)
def _residual_batch(y, l0, e, geom, want_jac, h, jac, jl0, je, cs):
    for b in range(y.shape[0]):
        _residual_one(y[b], l0[b], e[b], geom, want_jac, h[b], jac[b], jl0[b], je[b], cs[b])


def residual(geom: Geometry, y: np.ndarray, l0: np.ndarray, e: np.ndarray,
             jacobian: bool = True):
    """Residual (B, N), dH/dy (B, N, N), dH/dL0 and dH/dE (B, N, n) and cable states
    (B, n, 18: the fields of :class:`~cdpr_accuracy.model.cable.CableState` in their
    order, then the horizontal distance x_i(X) and the height z_i(X), m) at unknowns
    ``y`` (B, N), rest lengths ``l0`` and moduli ``e`` (B, n).
    Without ``jacobian`` the three Jacobians are empty arrays.
    """
    y = arr(np.atleast_2d(y))
    bsz, size = y.shape
    n = geom[0].shape[0]
    l0 = arr(np.broadcast_to(l0, (bsz, n)))
    e = arr(np.broadcast_to(e, (bsz, n)))
    h = np.empty((bsz, size))
    k = size if jacobian else 0                  # no Jacobian: empty arrays
    jac = np.zeros((bsz, k, k))
    jl0 = np.zeros((bsz, k, n if jacobian else 0))
    je = np.zeros((bsz, k, n if jacobian else 0))
    cs = np.empty((bsz, n, 18))
    _residual_batch(y, l0, e, geom, jacobian, h, jac, jl0, je, cs)
    return h, jac, jl0, je, cs


# -- linear solve and Newton ----------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _solve(a, b, x):
    """X = a^-1 b by Gaussian elimination with partial pivoting (a, b are overwritten).
    False when a pivot is zero or the result is not finite.
    """
    n = a.shape[0]
    for k in range(n):
        p = k
        best = abs(a[k, k])
        for i in range(k + 1, n):
            v = abs(a[i, k])
            if v > best:
                best, p = v, i
        if not best > 0.0:
            return False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            b[k], b[p] = b[p], b[k]
        piv = a[k, k]
        for i in range(k + 1, n):
            fct = a[i, k] / piv
            if fct != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= fct * a[k, j]
                b[i] -= fct * b[k]
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for j in range(k + 1, n):
            acc -= a[k, j] * x[j]
        x[k] = acc / a[k, k]
        if not math.isfinite(x[k]):
            return False
    return True


@njit(cache=True, error_model="numpy")
def _cable_parameters(p, geom, l0, e):
    l0[:] = geom[6]
    e[:] = geom[7]
    kind, cable = geom[8], geom[9]
    for j in range(kind.size):
        if kind[j] == 0:
            e[cable[j]] = p[j]
        else:
            l0[cable[j]] = p[j]


@njit(cache=True, error_model="numpy")
def _newton_one(y, l0, e, geom, tol, max_iter, work):
    """Undamped Newton from ``y`` (updated in place); returns (converged, iterations)."""
    h, jac, jl0, je, cs, step, rhs = work
    size = y.size
    prev = math.inf
    for it in range(max_iter):
        _residual_one(y, l0, e, geom, True, h, jac, jl0, je, cs)
        for k in range(size):
            if not math.isfinite(h[k]):
                return False, it + 1
            rhs[k] = -h[k]
        if not _solve(jac, rhs, step):
            return False, it + 1
        rel = 0.0
        for k in range(size):
            y[k] += step[k]
            rel = max(rel, abs(step[k]) / (1.0 + abs(y[k])))
        if rel < tol or (rel < NOISE_FLOOR_STEP and rel >= 0.25 * prev):
            return True, it + 1
        prev = rel
    return False, max_iter


@njit(cache=True, error_model="numpy")
def _work(size, n):
    return (np.empty(size), np.empty((size, size)), np.empty((size, n)),
            np.empty((size, n)), np.empty((n, 18)), np.empty(size), np.empty(size))


@njit(cache=True, error_model="numpy", nogil=True)
def _newton_batch(y, p, geom, tol, max_iter, conv, its):
    n = geom[0].shape[0]
    work = _work(y.shape[1], n)
    l0 = np.empty(n)
    e = np.empty(n)
    for b in range(y.shape[0]):
        _cable_parameters(p[b], geom, l0, e)
        ok, k = _newton_one(y[b], l0, e, geom, tol, max_iter, work)
        conv[b] = ok
        its[b] = k


def newton(geom: Geometry, y: np.ndarray, p: np.ndarray, tol: float, max_iter: int
           ) -> tuple[np.ndarray, np.ndarray, int]:
    """Compiled :func:`~cdpr_accuracy.kinematics.newton.newton_batch`: ``y`` (B, N)
    updated in place when it is a C-contiguous float64 array, parameters ``p`` (B, m).
    Returns (y, converged (B,), batched iterations = the most any element used).
    """
    yc = arr(y)
    pc = arr(np.atleast_2d(p))
    conv = np.zeros(len(yc), dtype=np.bool_)
    its = np.zeros(len(yc), dtype=np.int64)
    if len(yc):
        _newton_batch(yc, pc, geom, float(tol), int(max_iter), conv, its)
    if yc is not y:
        y[...] = yc
    return y, conv, int(its.max()) if len(its) else 0


# -- continuation ---------------------------------------------------------------------
@njit(cache=True, error_model="numpy", nogil=True)
def _continue_rounds(y, s, eps, done, failed, p_from, p_to, rounds, min_step, tol,
                     max_newton, geom, acc, ya, yb, pa_out, pb_out, its):
    """Up to ``rounds`` rounds of continue_batch (certifier None) on every element not
    done or failed; round r of element b: ``acc[b, r]`` 1 accepted, -1 halved, 0 idle,
    the step's ends into ``ya/yb/pa_out/pb_out[b, r]``, Newton iterations ``its[b, r]``.
    """
    bsz, size = y.shape
    n = geom[0].shape[0]
    m = p_from.shape[1]
    work = _work(size, n)
    h, jac, jl0, je, cs = work[0], work[1], work[2], work[3], work[4]
    jac2 = np.empty((size, size))
    rhs = np.empty(size)
    tangent = np.empty(size)
    ynew = np.empty(size)
    l0 = np.empty(n)
    e = np.empty(n)
    pa = np.empty(m)
    pb = np.empty(m)
    kind, cable = geom[8], geom[9]
    for b in range(bsz):
        for r in range(rounds):
            acc[b, r] = 0
            its[b, r] = 0
            if done[b] or failed[b]:
                continue
            e_step = min(eps[b], 1.0 - s[b])
            s_new = 1.0 if 1.0 - s[b] - e_step <= 1e-15 else s[b] + e_step
            for j in range(m):
                dp = p_to[b, j] - p_from[b, j]
                pa[j] = p_from[b, j] + s[b] * dp
                pb[j] = p_to[b, j] if s_new >= 1.0 else p_from[b, j] + s_new * dp
            _cable_parameters(pa, geom, l0, e)
            _residual_one(y[b], l0, e, geom, True, h, jac, jl0, je, cs)
            for k in range(size):
                acc_k = 0.0
                for j in range(m):
                    col = je[k, cable[j]] if kind[j] == 0 else jl0[k, cable[j]]
                    acc_k += col * (pb[j] - pa[j])
                rhs[k] = -acc_k
            jac2[:, :] = jac
            if not _solve(jac2, rhs, tangent):
                tangent[:] = 0.0
            for k in range(size):
                t = tangent[k] if math.isfinite(tangent[k]) else 0.0
                ynew[k] = y[b, k] + t
            _cable_parameters(pb, geom, l0, e)
            ok, k_its = _newton_one(ynew, l0, e, geom, tol, max_newton, work)
            its[b, r] = k_its
            if ok:
                acc[b, r] = 1
                ya[b, r] = y[b]
                yb[b, r] = ynew
                pa_out[b, r] = pa
                pb_out[b, r] = pb
                y[b] = ynew
                s[b] = s_new
                eps[b] = min(2.0 * eps[b], 1.0)
                if s[b] >= 1.0:
                    done[b] = True
            else:
                acc[b, r] = -1
                eps[b] *= 0.5
                if eps[b] < min_step:
                    failed[b] = True


def continue_rounds(geom: Geometry, state: tuple, p_from: np.ndarray, p_to: np.ndarray,
                    rounds: int, min_step: float, tol: float, max_newton: int):
    """``rounds`` synchronous rounds of the uncertified continuation on the batch
    ``state = (y, s, eps, done, failed)`` (updated in place). Returns per element and
    round the outcome (1 accepted, -1 halved, 0 idle), the accepted steps' ends
    ``(y_a, y_b, p_a, p_b)`` and the Newton iterations.
    """
    y, s, eps, done, failed = state
    p_from, p_to = arr(p_from), arr(p_to)
    bsz, size = y.shape
    m = p_from.shape[1]
    acc = np.zeros((bsz, rounds), dtype=np.int64)
    ya = np.empty((bsz, rounds, size))
    yb = np.empty((bsz, rounds, size))
    pa = np.empty((bsz, rounds, m))
    pb = np.empty((bsz, rounds, m))
    its = np.zeros((bsz, rounds), dtype=np.int64)
    _continue_rounds(y, s, eps, done, failed, p_from, p_to, int(rounds), float(min_step),
                     float(tol), int(max_newton), geom, acc, ya, yb, pa, pb, its)
    return acc, (ya, yb, pa, pb), its

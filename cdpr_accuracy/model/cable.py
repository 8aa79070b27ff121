"""Irvine elastic catenary: the one cable model of the package (docs/method.md §2).

The cable hangs in the vertical plane through its winch exit point A and its platform
attachment B; in that plane the origin is at A, the horizontal axis points from A
towards B and z points up. ``(Fx, Fz)`` is the force (N) applied on the cable at B
by the platform (taut: ``Fx > 0``); ``L0`` the rest length (m), ``E`` the Young
modulus (Pa), ``A0`` the cross-section (m^2), ``w = mu g`` the weight per length
(N/m). Every quantity is a mean over ``t in [b, a]`` (``a = Fz/Fx``,
``b = (Fz - w L0)/Fx``) of an elementary function, so the elastic (``w -> 0``) and
ideal (``E -> inf``) cables are the model's own limits. All functions are
numpy-vectorised and broadcast their arguments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["CableState", "evaluate_cable", "means"]

# Gauss-Legendre rule on [0, 1] (weights sum to 1): mean of f over [b, a].
_GL_X, _GL_W = np.polynomial.legendre.leggauss(12)
_GL_T = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
# Use the quadrature when d <= _GL_RATIO * dist([b, a], +-i): with this ratio the
# Bernstein ellipse parameter is >= 8 and 12 nodes give an error below 1e-20.
_GL_RATIO = 0.5


def _closed_means(a: np.ndarray, b: np.ndarray, d: np.ndarray):
    """Cancellation-free closed forms of the means of 1/s, 1/s^3 and t^2/s^3."""
    sa = np.sqrt(1.0 + a * a)
    sb = np.sqrt(1.0 + b * b)
    same_sign = a * b > 0.0
    # mean(1/s) = (asinh a - asinh b) / d.  Same signs: reflect to a > b > 0 and use
    # asinh a - asinh b = log1p(d k / (b + s_b)), k = 1 + (a + b)/(s_a + s_b).
    neg = a < 0.0
    p = np.where(neg, -b, a)
    q = np.where(neg, -a, b)
    sp = np.where(neg, sb, sa)
    sq = np.where(neg, sa, sb)
    k = 1.0 + (p + q) / (sp + sq)
    r = d * k / (q + sq)
    d_asinh_same = np.log1p(r)
    d_asinh_cross = np.arcsinh(a) - np.arcsinh(b)
    m0 = np.where(same_sign, d_asinh_same, d_asinh_cross) / d
    # mean(1/s^3) = (a/s_a - b/s_b)/d; same signs: (a + b) / ((a s_b + b s_a) s_a s_b).
    m2_same = (a + b) / ((a * sb + b * sa) * sa * sb)
    m2_cross = (a / sa - b / sb) / d
    m2 = np.where(same_sign, m2_same, m2_cross)
    return m0, m2, m0 - m2


def _gl_means(a: np.ndarray, b: np.ndarray):
    """Gauss-Legendre means of 1/s, 1/s^3 and t^2/s^3 over [b, a]."""
    t = b[..., None] + (a - b)[..., None] * _GL_T
    inv_s2 = 1.0 / (1.0 + t * t)
    inv_s = np.sqrt(inv_s2)
    inv_s3 = inv_s * inv_s2
    m0 = inv_s @ _GL_W
    m2 = inv_s3 @ _GL_W
    m4 = (t * t * inv_s3) @ _GL_W
    return m0, m2, m4


def means(a: ArrayLike, b: ArrayLike) -> tuple[np.ndarray, ...]:
    """Means over ``t in [b, a]`` (``a >= b``) of ``1/s, t/s, 1/s^3, t/s^3, t^2/s^3``.

    ``s = sqrt(1 + t^2)``. Returns a tuple ``(m0, m1, m2, m3, m4)`` of arrays.
    ``a == b`` gives the values of the functions at that point.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a, b = np.broadcast_arrays(a, b)
    d = a - b
    sa = np.sqrt(1.0 + a * a)
    sb = np.sqrt(1.0 + b * b)
    # Always stable closed forms (no difference of nearly equal terms).
    m1 = (a + b) / (sa + sb)
    m3 = (a + b) / ((sa + sb) * sa * sb)
    # distance of [b, a] to the singularities +-i of 1/s
    m_abs = np.where((a >= 0.0) & (b <= 0.0), 0.0, np.minimum(np.abs(a), np.abs(b)))
    use_gl = d <= _GL_RATIO * np.sqrt(1.0 + m_abs * m_abs)
    with np.errstate(divide="ignore", invalid="ignore"):
        c0, c2, c4 = _closed_means(a, b, d)
    g0, g2, g4 = _gl_means(a, b)
    m0 = np.where(use_gl, g0, c0)
    m2 = np.where(use_gl, g2, c2)
    m4 = np.where(use_gl, g4, c4)
    return m0, m1, m2, m3, m4


@dataclass(frozen=True)
class CableState:
    """Irvine model evaluated at given forces (arrays, broadcast shape of the inputs).

    ``x, z``: coordinates of B in the cable plane (m). ``tau_a``/``tau_b``: tension at
    the winch exit point A and at the platform attachment B (N). ``dx_dfx ...``:
    partial derivatives (m/N, m/m, m/Pa). ``dz_dfx == dx_dfz`` (the model derives
    from a potential). Tension partials ``dta_* / dtb_*`` in N/N and N/m.
    """

    x: np.ndarray
    z: np.ndarray
    tau_a: np.ndarray
    tau_b: np.ndarray
    dx_dfx: np.ndarray
    dx_dfz: np.ndarray
    dz_dfz: np.ndarray
    dx_dl0: np.ndarray
    dz_dl0: np.ndarray
    dx_de: np.ndarray
    dz_de: np.ndarray
    dtb_dfx: np.ndarray
    dtb_dfz: np.ndarray
    dta_dfx: np.ndarray
    dta_dfz: np.ndarray
    dta_dl0: np.ndarray

    @property
    def dz_dfx(self) -> np.ndarray:
        """``dz/dFx`` (m/N), equal to ``dx/dFz`` (the cable is conservative)."""
        return self.dx_dfz


def evaluate_cable(fx: ArrayLike, fz: ArrayLike, l0: ArrayLike, young_modulus: ArrayLike,
                   area: ArrayLike, weight_per_length: ArrayLike) -> CableState:
    """Evaluate the Irvine elastic catenary and its analytic derivatives.

    Parameters (SI units, numpy-broadcastable): ``fx``, ``fz`` force on the cable at B
    (N, ``fx > 0``), ``l0`` rest length (m), ``young_modulus`` E (Pa; ``np.inf`` for
    an inextensible cable), ``area`` A0 (m^2), ``weight_per_length`` w = mu g (N/m;
    0 for a massless cable). Non-positive ``fx`` gives NaN (the caller reports a
    vertical or slack cable; see :func:`cdpr_accuracy.kinematics.residual`).
    """
    fx = np.asarray(fx, dtype=float)
    fz = np.asarray(fz, dtype=float)
    l0 = np.asarray(l0, dtype=float)
    e = np.asarray(young_modulus, dtype=float)
    w = np.asarray(weight_per_length, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = 1.0 / (e * np.asarray(area, dtype=float))  # compliance per unit length, 1/N
        fx_ok = np.where(fx > 0.0, fx, np.nan)
        wl = w * l0
        a = fz / fx_ok
        b = (fz - wl) / fx_ok
        m0, m1, m2, m3, m4 = means(a, b)
        tau_b = np.hypot(fx, fz)
        tau_a = np.hypot(fx, fz - wl)
        x = l0 * (fx * c + m0)
        z = l0 * ((fz - 0.5 * wl) * c + m1)
        dx_dfx = l0 * c + (l0 / fx_ok) * m4
        dx_dfz = -(l0 / fx_ok) * m3
        dz_dfz = l0 * c + (l0 / fx_ok) * m2
        k = c + 1.0 / tau_a
        dx_dl0 = fx * k
        dz_dl0 = (fz - wl) * k
        # dc/dE = -c / E; zero for an inextensible cable (c = 0, E = inf).
        dc_de = np.where(np.isinf(e), 0.0, -c / e)
        dx_de = fx * l0 * dc_de
        dz_de = (fz - 0.5 * wl) * l0 * dc_de
        dtb_dfx = fx / tau_b
        dtb_dfz = fz / tau_b
        dta_dfx = fx / tau_a
        dta_dfz = (fz - wl) / tau_a
        dta_dl0 = -w * (fz - wl) / tau_a
    return CableState(x, z, tau_a, tau_b, dx_dfx, dx_dfz, dz_dfz, dx_dl0, dz_dl0,
                      dx_de, dz_de, dtb_dfx, dtb_dfz, dta_dfx, dta_dfz, dta_dl0)

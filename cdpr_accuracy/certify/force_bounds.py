"""A-priori bounds on the cable forces from the geometry (MODEL.md section 7, annex).

Given the cable-plane coordinates (x, z) of B relative to A (m, or boxes of them),
the rest length L0 (m), the modulus E (Pa), the area A0 (m^2) and the weight per
length w (N/m), every solution (Fx, Fz) of the Irvine equations satisfies

- z < 0:  ``E A0 z / L0 + w L0 / 2 < Fz < w L0 / 2 - u^2``
- z > 0:  ``w L0 / 2 + u^2 < Fz < E A0 z / L0 + w L0 / 2``
- ``Fx < E A0 x / L0`` and ``Fx > F`` where ``x(F, Fz*) = x`` (bisection; ``Fz*`` the
  point of the Fz bounds closest to ``w L0 / 2``, where x is largest in Fz),

with ``u = (E A0 / (2 L0)) (sqrt(2 L0 / w + 4 L0 |z| / (E A0)) - sqrt(2 L0 / w))``.

Derivation (re-done here; the published z > 0 case is sketchy). Write
``sigma = Fz - w L0 / 2``, ``c = 1 / (E A0)``. The z equation is
``z = L0 sigma c + (tau_B - tau_A) / w`` and ``tau_B^2 - tau_A^2 = 2 w L0 sigma``,
so ``z`` and ``sigma`` have the same sign and ``|tau_B - tau_A| = w (|z| - L0 c |sigma|)``.

- Outer bound: ``(tau_B - tau_A)`` has the sign of sigma, so ``|z| > L0 c |sigma|``.
- Inner bound 1 (the published one, both signs): the larger tension is
  ``sqrt(small^2 + 2 w L0 |sigma|) <= small + sqrt(2 w L0 |sigma|)``, hence
  ``w (|z| - L0 c v^2) <= sqrt(2 w L0) v`` with ``v = sqrt|sigma|``; solving the
  quadratic gives ``v >= u``, i.e. ``|sigma| >= u^2``.
- Inner bound 2: ``tau_A + tau_B >= |Fz| + |Fz - w L0| >= w L0`` and
  ``z = L0 sigma (c + 2 / (tau_A + tau_B))`` give ``|sigma| >= |z| / (L0 c + 2 / w)``.
  Neither inner bound dominates the other; the larger is used.

All bounds are evaluated in outward-rounded interval arithmetic, so they hold for
boxes of (x, z, L0, E) too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .interval import IntervalArray as IA
from .interval_model import interval_cable

__all__ = ["ForceBounds", "cable_force_bounds"]


@dataclass
class ForceBounds:
    """Enclosures of the admissible (Fx, Fz) of each cable (N). ``valid`` is False
    where the geometry does not determine a bound (z range containing 0 for the
    inner Fz bound: then only the outer bounds are used)."""

    fx: IA
    fz: IA


def _ia(v) -> IA:
    return v if isinstance(v, IA) else IA(np.asarray(v, dtype=float))


def cable_force_bounds(x, z, l0, e, area, w, bisections: int = 60) -> ForceBounds:
    """Bounds of (Fx, Fz) for cable-plane coordinates ``x`` (> 0) and ``z`` (boxes or
    floats), rest length ``l0``, modulus ``e``, area ``area`` and weight ``w``."""
    x, z, l0, e, area, w = (_ia(v) for v in (x, z, l0, e, area, w))
    ea = e * area
    half = w * l0 * 0.5
    absz = z.abs()
    u = ea / (2.0 * l0) * ((2.0 * l0 / w + 4.0 * l0 * absz / ea).sqrt()
                           - (2.0 * l0 / w).sqrt())
    outer = ea * z / l0 + half
    u2 = u.sqr().max(absz / (l0 / ea + 2.0 / w))
    below = z.hi < 0.0
    above = z.lo > 0.0
    # z < 0: Fz in (outer, half - u^2); z > 0: Fz in (half + u^2, outer)
    fz_lo = np.where(below, outer.lo, np.where(above, (half + u2).lo, outer.lo))
    fz_hi = np.where(below, (half - u2).hi, np.where(above, outer.hi, outer.hi))
    # z range containing 0: Fz in (EA z_lo/L0 + w L0/2, EA z_hi/L0 + w L0/2)
    fz = IA(np.minimum(fz_lo, fz_hi), np.maximum(fz_lo, fz_hi))
    fx_hi = (ea * x / l0).hi
    # lower bound of Fx: largest F with x(F, Fz*) < x_lo (x increasing in Fx)
    fz_star = np.clip(half.mid(), fz.lo, fz.hi)
    x_lo = x.lo
    lo = np.zeros_like(fx_hi)
    hi = np.array(fx_hi, dtype=float)
    shape = np.broadcast_shapes(lo.shape, fz_star.shape, l0.shape)
    lo, hi = np.broadcast_to(lo, shape).copy(), np.broadcast_to(hi, shape).copy()
    for _ in range(bisections):
        mid = 0.5 * (lo + hi)
        xm = interval_cable(IA(np.maximum(mid, 1e-300)), IA(np.broadcast_to(fz_star, shape)),
                            l0, e, area, w).x
        sure_below = xm.hi < x_lo          # x(mid, Fz*) < x: every solution has Fx > mid
        lo = np.where(sure_below, mid, lo)
        hi = np.where(sure_below, hi, mid)
    return ForceBounds(IA(lo, np.broadcast_to(fx_hi, shape)), fz)

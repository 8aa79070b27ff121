"""The point Krawczyk test: existence and uniqueness in a box (docs/method.md §7.1).

For boxes ``Y`` (B, N) of unknowns (pose in m and rad, world frame z up, then forces
in N), their centres ``c``, real matrices ``C`` (the inverse float Jacobians at ``c``,
:func:`preconditioners`) and parameter boxes ``P`` (rest lengths in m, moduli in Pa),

    K(Y, P) = c - C H(c, P) + (I - C J(Y, P)) (Y - c).

If ``K(Y, P)`` lies in the interior of ``Y``, then for every ``p in P`` exactly one
solution of ``H(y; p) = 0`` lies in ``Y`` (and in ``K``), and ``J`` is non-singular
on ``Y``. It proves tiny boxes around single solutions
(:mod:`~cdpr_accuracy.certify.point_proofs`); whole continuation steps are proven
with the affine enclosures (:class:`~cdpr_accuracy.certify.branch_certifier.BranchCertifier`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .compiled_enclosure import point_krawczyk_image
from .interval import IntervalArray as IA
from .interval import concatenate
from .interval_residual import IntervalResidual

__all__ = ["KrawczykResult", "krawczyk_test", "END_RADIUS", "preconditioners"]

# Radius (relative to 1 + |y|) of the proven end boxes of the continuation steps: the
# step-1 solution of a code is the unique one in that box around its float value.
END_RADIUS = 1e-9
# robots with at most this many unknowns form the image in the compiled kernel
# (compiled_enclosure.point_krawczyk_image); larger ones keep the BLAS products
COMPILED_IMAGE_MAX_UNKNOWNS = 16


@dataclass
class KrawczykResult:
    """``ok`` (B,) bool: unique solution proven in ``box``; ``image`` the Krawczyk
    image (an enclosure of the solution where ``ok``).
    """

    ok: np.ndarray
    image: IA
    box: IA


def krawczyk_test(ires: IntervalResidual, box: IA, center: np.ndarray, l0: IA, e: IA,
                  precond: np.ndarray, wrench: IA | None = None,
                  geometry: dict[str, IA] | None = None) -> KrawczykResult:
    """Batched Krawczyk test on boxes ``box`` (B, N) with parameter boxes ``l0``, ``e``
    (B, n), external wrench boxes ``wrench`` (B, 6) (default the robot's), geometry
    boxes ``geometry`` (keyword arguments of the interval residual, per row; default
    the robot's) and preconditioners ``precond`` (B, N, N).

    The parameter dependence uses the mean-value form
    ``H(c, P) in H(c, p_m) + J_p(Y, P) (P - p_m)`` with the product ``C J_p`` formed
    first, so that the correlation of the residual components along P is kept. The
    moduli enter through their compliances ``kappa = 1/E``, in which H is linear. H is
    affine in the wrench with a constant Jacobian, so ``H(c, p_m)`` is taken over the
    whole wrench box (exact for that term). The geometry enters the same way, by the
    natural extension over its boxes at the centre and in the Jacobians over the box
    (valid, if wider than a mean-value form; point proofs take tiny boxes).
    """
    batch, size = center.shape
    l0_m = l0.mid()
    kappa = 1.0 / e
    kappa_m = kappa.mid()
    e_m = 1.0 / IA(kappa_m)                      # encloses 1/kappa_m
    ys = concatenate([IA(center), box])
    l0s = concatenate([IA(l0_m), l0])
    es = concatenate([e_m, e])
    ws = None if wrench is None else concatenate([wrench, wrench])
    geo = {k: concatenate([v, v]) for k, v in (geometry or {}).items()}
    ev = ires.evaluate(ys, l0s, es, jacobian=True, wrench=ws, **geo)
    h_c = ev.h[:batch]
    # J_p over the whole box (contains J_p(c, P)); J over the box
    jp_l0, jp_k = ev.jac_l0[batch:], ev.jac_k[batch:]
    jac = ev.jac[batch:]
    if ires.compiled and size <= COMPILED_IMAGE_MAX_UNKNOWNS:
        img = point_krawczyk_image(precond, center, box, h_c, jac, jp_l0, l0 - l0_m, jp_k,
                                   kappa - kappa_m)
        kimg = IA.from_pairs(img)
    else:
        eye = np.broadcast_to(np.eye(size), precond.shape)
        m = eye - precond @ jac                                   # (B, N, N)
        ch = (precond @ h_c[..., None])[..., 0]
        cp = ((precond @ jp_l0) @ (l0 - l0_m)[..., None]
              + (precond @ jp_k) @ (kappa - kappa_m)[..., None])
        dy = (box - center)[..., None]
        kimg = center - ch - cp[..., 0] + (m @ dy)[..., 0]
    ok = (box.lo < kimg.lo) & (kimg.hi < box.hi)
    ok = np.all(ok, axis=1) & ~np.any(kimg.is_nan(), axis=1)
    return KrawczykResult(ok, kimg, box)


def preconditioners(jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses (B, N, N) of float Jacobians and a mask of the usable ones."""
    with np.errstate(all="ignore"):
        try:
            inv = np.linalg.inv(jac)
        except np.linalg.LinAlgError:
            inv = np.full_like(jac, np.nan)
            for i, jk in enumerate(jac):
                try:
                    inv[i] = np.linalg.inv(jk)
                except np.linalg.LinAlgError:
                    pass
    good = np.all(np.isfinite(inv), axis=(1, 2))
    return np.where(good[:, None, None], inv, 0.0), good

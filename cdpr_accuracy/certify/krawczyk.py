"""Existence and uniqueness certificates: the interval Krawczyk test.

For a box ``Y`` of unknowns, a centre ``c in Y``, any real matrix ``C`` (here the
inverse of the float Jacobian at ``c``) and a box ``P`` of parameters,

    K(Y, P) = c - C H(c, P) + (I - C J(Y, P)) (Y - c).

If ``K(Y, P)`` lies in the interior of ``Y``, then for **every** parameter vector
``p in P`` the system ``H(y; p) = 0`` has exactly one solution in ``Y`` (and it lies
in ``K``), and ``J`` is non-singular on ``Y``. With ``P`` the segment of a
continuation step this proves that one solution branch, continuous in p, crosses
the step: the published Kantorovich test at the start point proves less.

The continuation certifier also proves tiny boxes around both ends (point
parameters) and checks that they lie in ``Y``; consecutive steps share their end
boxes, so the chain of steps follows a single branch from the nominal solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.residual import Residual
from ..uncertainty.parameters import ParameterSpace
from .interval import IntervalArray as IA
from .interval import concatenate
from .interval_model import IntervalResidual

__all__ = ["KrawczykResult", "krawczyk_test", "ProofResult", "prove_boxes", "SegmentCertifier",
           "END_RADIUS", "preconditioners"]

# Radius (relative to 1 + |y|) of the proven end boxes of the continuation steps: the
# step-1 solution of a code is the unique one in that box around its float value.
END_RADIUS = 1e-9


@dataclass
class KrawczykResult:
    """``ok`` (B,) bool: unique solution proven in ``box``; ``image`` the Krawczyk
    image (an enclosure of the solution where ``ok``)."""

    ok: np.ndarray
    image: IA
    box: IA


def krawczyk_test(ires: IntervalResidual, box: IA, center: np.ndarray, l0: IA, e: IA,
                  precond: np.ndarray) -> KrawczykResult:
    """Batched Krawczyk test on boxes ``box`` (B, N) with parameter boxes ``l0``, ``e``
    (B, n) and preconditioners ``precond`` (B, N, N).

    The parameter dependence uses the mean-value form
    ``H(c, P) in H(c, p_m) + J_p(Y, P) (P - p_m)`` with the product ``C J_p`` formed
    first, so that the correlation of the residual components along P is kept. The
    moduli enter through their compliances ``kappa = 1/E``, in which H is linear.
    """
    batch, size = center.shape
    l0_m = l0.mid()
    kappa = 1.0 / e
    kappa_m = kappa.mid()
    e_m = 1.0 / IA(kappa_m)                      # encloses 1/kappa_m
    ys = concatenate([IA(center), box])
    l0s = concatenate([IA(l0_m), l0])
    es = concatenate([e_m, e])
    ev = ires.evaluate(ys, l0s, es, jacobian=True)
    h_c = ev.h[:batch]
    # J_p over the whole box (contains J_p(c, P)); J over the box
    jp_l0, jp_k = ev.jac_l0[batch:], ev.jac_k[batch:]
    jac = ev.jac[batch:]
    eye = np.broadcast_to(np.eye(size), precond.shape)
    m = eye - precond @ jac                                       # (B, N, N)
    ch = (precond @ h_c[..., None])[..., 0]
    cp = ((precond @ jp_l0) @ (l0 - l0_m)[..., None]
          + (precond @ jp_k) @ (kappa - kappa_m)[..., None])
    dy = (box - center)[..., None]
    kimg = center - ch - cp[..., 0] + (m @ dy)[..., 0]
    ok = (box.lo < kimg.lo) & (kimg.hi < box.hi)
    ok = np.all(ok, axis=1) & ~np.any(kimg.is_nan(), axis=1)
    return KrawczykResult(ok, kimg, box)


@dataclass
class ProofResult:
    """``ok`` (B,): unique solution proven in ``box`` (the final, possibly inflated,
    boxes) for every parameter of its parameter box; ``image`` encloses it there;
    ``tests`` counts the Krawczyk tests run."""

    ok: np.ndarray
    box: IA
    image: IA
    tests: int


def prove_boxes(ires: IntervalResidual, boxes: IA, centers: np.ndarray, l0: IA, e: IA,
                precond: np.ndarray, inflatable: np.ndarray | None = None,
                usable: np.ndarray | None = None, rounds: int = 3) -> ProofResult:
    """Krawczyk tests with epsilon-inflation: a box that fails is replaced by the hull
    of itself and its Krawczyk image, widened by 10 % of the image width, and tested
    again (up to ``rounds`` tests). Boxes marked not ``inflatable`` get one test;
    rows not ``usable`` (no preconditioner) are not tested."""
    batch = len(centers)
    inflatable = np.ones(batch, bool) if inflatable is None else inflatable
    todo = np.arange(batch) if usable is None else np.flatnonzero(usable)
    ok = np.zeros(batch, dtype=bool)
    lo, hi = boxes.lo.copy(), boxes.hi.copy()
    img_lo, img_hi = np.full_like(lo, -np.inf), np.full_like(hi, np.inf)
    tests = 0
    for _ in range(rounds):
        if todo.size == 0:
            break
        box = IA(lo[todo], hi[todo])
        kr = krawczyk_test(ires, box, centers[todo], l0[todo], e[todo], precond[todo])
        tests += len(todo)
        ok[todo[kr.ok]] = True
        img_lo[todo], img_hi[todo] = kr.image.lo, kr.image.hi
        fail = ~kr.ok & inflatable[todo]
        if not fail.any():
            break
        img = kr.image[fail]
        grow = 0.1 * (img.hi - img.lo) + 1e-12 * (1.0 + np.abs(img.mid()))
        new_lo = np.minimum(lo[todo[fail]], img.lo) - grow
        new_hi = np.maximum(hi[todo[fail]], img.hi) + grow
        finite = np.all(np.isfinite(new_lo) & np.isfinite(new_hi), axis=1)
        nxt = todo[fail][finite]
        lo[nxt], hi[nxt] = new_lo[finite], new_hi[finite]
        todo = nxt
    return ProofResult(ok, IA(lo, hi), IA(img_lo, img_hi), tests)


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


class SegmentCertifier:
    """Certifier for :func:`cdpr_accuracy.uncertainty.continuation.continue_batch`.

    ``inflation`` (relative to the step of each unknown) and ``end_radius``
    (relative to ``1 + |y|``) size the boxes.
    """

    def __init__(self, space: ParameterSpace, inflation: float = 0.25,
                 end_radius: float = END_RADIUS, inflation_rounds: int = 3):
        self.space = space
        self.res = Residual(space.robot)
        self.ires = IntervalResidual(space.robot)
        self.inflation = inflation
        self.end_radius = end_radius
        self.inflation_rounds = inflation_rounds
        self.tests = 0

    def parameter_boxes(self, p_a: np.ndarray, p_b: np.ndarray) -> tuple[IA, IA]:
        lo = np.minimum(p_a, p_b)
        hi = np.maximum(p_a, p_b)
        l0_lo, e_lo = self.space.cable_parameters(lo)
        l0_hi, e_hi = self.space.cable_parameters(hi)
        return IA(l0_lo, l0_hi), IA(e_lo, e_hi)

    def end_box(self, y: np.ndarray) -> IA:
        r = self.end_radius * (1.0 + np.abs(y))
        return IA(y - r, y + r)

    def __call__(self, y_a, y_b, p_a, p_b) -> np.ndarray:
        """True where one solution branch provably joins ``y_a`` (at ``p_a``) to ``y_b``."""
        batch = len(y_a)
        n_y = y_a.shape[1]
        # end points: each distinct (y, p) is proven once (steps share their ends)
        ends = np.concatenate([np.hstack([y_a, p_a]), np.hstack([y_b, p_b])])
        uniq, inverse = np.unique(ends, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        y_end, p_end = uniq[:, :n_y], uniq[:, n_y:]
        l0_end, e_end = self.parameter_boxes(p_end, p_end)
        # float Jacobians: preconditioners at the step centres and the ends, and the
        # variation of J along each step, which shapes the first box (below)
        centers = 0.5 * (y_a + y_b)
        l0, e = self.parameter_boxes(p_a, p_b)
        precond, good, jac_c = self._preconditioners(
            np.concatenate([centers, y_end]), np.concatenate([l0.mid(), l0_end.lo]),
            np.concatenate([e.mid(), e_end.lo]))
        pre_seg = precond[:batch]
        jac_end = jac_c[batch:]
        dj = jac_end[inverse[batch:]] - jac_end[inverse[:batch]]
        za, zb = self.end_box(y_a), self.end_box(y_b)
        step = np.abs(y_b - y_a)
        # |I - C J(Y)| (Y - c) is about |C dJ| |step|: pad every component by twice that,
        # so that components which barely move still get room (epsilon-inflation
        # below corrects the shape when this estimate is short)
        mix = np.abs(np.einsum("bij,bjk->bik", pre_seg, dj))
        pad = (self.inflation * step + 2.0 * np.einsum("bij,bj->bi", mix, step)
               + 4.0 * self.end_radius * (1.0 + np.abs(y_a) + np.abs(y_b)))
        ybox = IA(np.minimum(y_a, y_b) - pad, np.maximum(y_a, y_b) + pad)
        # segment boxes (epsilon-inflated on failure) and fixed end boxes, one batch
        n_end = len(uniq)
        kr = prove_boxes(self.ires, concatenate([ybox, self.end_box(y_end)]),
                         np.concatenate([centers, y_end]), concatenate([l0, l0_end]),
                         concatenate([e, e_end]), precond,
                         inflatable=np.concatenate([np.ones(batch, bool), np.zeros(n_end, bool)]),
                         usable=good, rounds=self.inflation_rounds)
        self.tests += kr.tests
        seg_ok, end_ok = kr.ok[:batch], kr.ok[batch:]
        ybox = kr.box[:batch]
        ok_ab = end_ok[inverse[:batch]] & end_ok[inverse[batch:]]
        inside = (np.all(ybox.lo <= za.lo, axis=1) & np.all(za.hi <= ybox.hi, axis=1)
                  & np.all(ybox.lo <= zb.lo, axis=1) & np.all(zb.hi <= ybox.hi, axis=1))
        return seg_ok & ok_ab & inside

    def _preconditioners(self, centers, l0_mid, e_mid):
        jac = self.res.evaluate(centers, l0_mid, e_mid).jac
        precond, good = preconditioners(jac)
        return precond, good, jac

    def certify_point(self, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Prove a unique solution in the end box of each ``y`` (B, N) at ``p`` (B, m)."""
        l0, e = self.parameter_boxes(p, p)
        precond, good, _ = self._preconditioners(y, l0.lo, e.lo)
        self.tests += len(y)
        return krawczyk_test(self.ires, self.end_box(y), y, l0, e, precond).ok & good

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
from .interval_model import IntervalResidual

__all__ = ["KrawczykResult", "krawczyk_test", "SegmentCertifier"]


@dataclass
class KrawczykResult:
    """``ok`` (B,) bool: unique solution proven in ``box``; ``image`` the Krawczyk
    image (an enclosure of the solution where ``ok``)."""

    ok: np.ndarray
    image: IA
    box: IA


def krawczyk_test(ires: IntervalResidual, box: IA, center: np.ndarray, l0: IA, e: IA,
                  precond: np.ndarray) -> KrawczykResult:
    """Batched Krawczyk test on boxes (B, N) with parameter boxes (B, n)."""
    h_c, _ = ires.evaluate(IA(center), l0, e, jacobian=False)
    _, jac = ires.evaluate(box, l0, e, jacobian=True)
    size = center.shape[1]
    eye = np.broadcast_to(np.eye(size), precond.shape)
    m = eye - precond @ jac                                      # (B, N, N)
    ch = precond @ h_c[..., None]                                 # (B, N, 1)
    dy = (box - center)[..., None]
    kimg = (center[..., None] - ch + m @ dy)[..., 0]
    ok = (box.lo < kimg.lo) & (kimg.hi < box.hi)
    ok = np.all(ok, axis=1) & ~np.any(kimg.is_nan(), axis=1)
    return KrawczykResult(ok, kimg, box)


class SegmentCertifier:
    """Certifier for :func:`cdpr_accuracy.uncertainty.continuation.continue_batch`.

    ``inflation`` (relative to the step of each unknown) and ``end_radius``
    (relative to ``1 + |y|``) size the boxes.
    """

    def __init__(self, space: ParameterSpace, inflation: float = 0.25,
                 end_radius: float = 1e-9):
        self.space = space
        self.res = Residual(space.robot)
        self.ires = IntervalResidual(space.robot)
        self.inflation = inflation
        self.end_radius = end_radius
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
        batch = len(y_a)
        self.tests += 3 * batch
        za, zb = self.end_box(y_a), self.end_box(y_b)
        step = np.abs(y_b - y_a)
        pad = self.inflation * step + 4.0 * self.end_radius * (1.0 + np.abs(y_a) + np.abs(y_b))
        ybox = IA(np.minimum(y_a, y_b) - pad, np.maximum(y_a, y_b) + pad)
        centers = np.concatenate([0.5 * (y_a + y_b), y_a, y_b])
        boxes = IA(np.concatenate([ybox.lo, za.lo, zb.lo]),
                   np.concatenate([ybox.hi, za.hi, zb.hi]))
        l0s, es = self.parameter_boxes(p_a, p_b)
        l0a, ea = self.parameter_boxes(p_a, p_a)
        l0b, eb = self.parameter_boxes(p_b, p_b)
        l0 = IA(np.concatenate([l0s.lo, l0a.lo, l0b.lo]), np.concatenate([l0s.hi, l0a.hi, l0b.hi]))
        e = IA(np.concatenate([es.lo, ea.lo, eb.lo]), np.concatenate([es.hi, ea.hi, eb.hi]))
        pmid_l0 = 0.5 * (l0.lo + l0.hi)
        pmid_e = 0.5 * (e.lo + e.hi)
        ev = self.res.evaluate(centers, pmid_l0, pmid_e)
        try:
            precond = np.linalg.inv(ev.jac)
        except np.linalg.LinAlgError:
            return np.zeros(batch, dtype=bool)
        if not np.all(np.isfinite(precond)):
            return np.zeros(batch, dtype=bool)
        kr = krawczyk_test(self.ires, boxes, centers, l0, e, precond)
        seg, ok_a, ok_b = kr.ok[:batch], kr.ok[batch:2 * batch], kr.ok[2 * batch:]
        inside = (np.all(ybox.lo <= za.lo, axis=1) & np.all(za.hi <= ybox.hi, axis=1)
                  & np.all(ybox.lo <= zb.lo, axis=1) & np.all(zb.hi <= ybox.hi, axis=1))
        return seg & ok_a & ok_b & inside

    def certify_point(self, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Prove a unique solution in the end box of each ``y`` (B, N) at ``p`` (B, m)."""
        l0, e = self.parameter_boxes(p, p)
        ev = self.res.evaluate(y, l0.lo, e.lo)
        precond = np.linalg.inv(ev.jac)
        return krawczyk_test(self.ires, self.end_box(y), y, l0, e, precond).ok

"""Enclosures of the solution branch and of its sensitivities over parameter boxes.

Parameters are handled in the coordinates ``q`` in which the residual is simplest:
the compliance ``kappa = 1/E`` for a modulus (H is linear in it) and ``L0`` itself
for a rest length. A box ``[p_lo, p_hi]`` of moduli / lengths maps to the
outward-rounded box ``Q`` of ``q``.

**Affine branch enclosure.** For a box Q with float centre ``q_c``, a float solution
``y_c`` of ``H(y; q_c) = 0`` and the float sensitivities ``S = -J^-1 dH/dq`` there,
write ``y = y_c + S (q - q_c) + z``. For each q the remainder ``z`` solves
``G(z; q) = H(y_c + S (q - q_c) + z; q) = 0``, and the parametric Krawczyk operator

    K(Z, Q) = -C G(0, q_c) - (C D) (Q - q_c) + (I - C J(Y, Q)) Z,
    D = J(Y, Q) S + dH/dq(Y, Q),   Y = y_c + S (Q - q_c) + Z

(``C`` the inverse float Jacobian at the centre; ``G(0, q) - G(0, q_c) = D' (q - q_c)``
with ``D'`` a mean of ``dG(0, .)/dq`` over the segment, contained in ``D``) encloses
the Krawczyk images of every ``G(., q)``, ``q in Q``. If ``K`` lies in the interior
of ``Z`` then for **every** ``q in Q`` exactly one solution ``y(q)`` of ``H = 0``
lies in ``y_c + S (q - q_c) + Z``, and ``J`` is non-singular there. The term ``D``
vanishes at the centre, so ``Z`` only has to hold a second-order remainder: the
box Q can be several times wider than with the constant-centre Krawczyk test
(:mod:`cdpr_accuracy.certify.krawczyk`), and the enclosure of ``y(q)`` is a
first-order Taylor model, not a box.

**Slope coordinates (planar robots).** The test runs in ``v = (pose, Fx, t)``,
``t = Fz/Fx`` the slope of each cable at the platform
(:func:`~cdpr_accuracy.certify.interval_residual.slope_coordinates`), on
``G(v; q) = H(pose, Fx, Fx t; q)``; y, z, S above then stand for v, its remainder and
``dv/dq``. Along the branch a cable's force mostly changes in magnitude at a fixed
direction, and the chord of a light cable depends on the force mainly through its
direction: in ``(Fx, Fz)`` that is a strongly curved function whose interval Hessian,
times the force variation squared, times the cable stiffness in the preconditioned
contraction, made the remainder 1000 times too wide for the stiff published variant
(E in [4e9, 5e9] Pa; measured). In ``(Fx, t)`` the curvature in Fx is the sag's alone
and t barely moves; the full enclosure of y and dy/dq is mapped back with
``Fz = Fx t`` in interval arithmetic, and the tube (for links) stays in v.

**Second-order forms.** With the interval Hessian ``H2`` of G in
``w = (v, q)`` over the box (:func:`~cdpr_accuracy.certify.slope_hessian.slope_hessian`)
and ``W = [S; I]``, the terms are enclosed around the centre so that their
correlation along the branch is kept: ``G(0, q) in H_c + D_c dq + 1/2 dq' W' H2 W dq``,
``J(w) in J_c + sum_l (H2 W)_l dq_l + H2 z``, ``D(w) in D_c + (W' H2 W) dq + (H2 W)' z``
(each preconditioned before the contraction with dq). The preconditioner itself
depends on q: ``C(q) = C - sum_l C (dJ/dq_l) C dq_l`` (any float matrices are valid;
these make ``I - C(q) J`` of second order in the box width). Every robot, planar
or spatial, is proven with these forms.

**Rotated residual.** The test runs on ``P G`` instead of G, ``P`` adding ``tau_i``
times the z equation of cable i to its x equation
(:func:`~cdpr_accuracy.certify.interval_residual.rotate_rows`), ``tau_i`` the slope of
the cable's chord at the centre (``t_i - w L0_i / (2 Fx_i)``), with the
preconditioner ``C P^-1``: in exact arithmetic the same operator (P is unit
triangular, so ``P G = 0`` has the zeros of G, and any float ``tau`` is valid). In
floating-point intervals it is not: the sag moves the chord across the cable, so
its force-force curvature, the same function in the x and z rows, cancels in the
rotated row, and :func:`~cdpr_accuracy.certify.slope_hessian.slope_hessian` with
``tau`` encloses that row directly (``phi'(b) = (tau - b)/s_b^3``). Enclosed apart,
the two rows' curvatures carry their whole width into the contraction, and the
preconditioner's cancellation between them is lost: on CoGiRo with the rest
lengths +- 0.5 mm uncertain, the quadratic term of the preconditioned centre
residual was 6.6 N against 0.05 N for the same term formed from point Hessians
sampled over the box (measured; a factor of 130), and one enclosure could not hold
the box of the 8 moduli, or of the 8 rest lengths. Rotated, each holds in one.

**Sensitivities.** On that enclosure the implicit-function theorem gives
``dy/dq = S + Delta`` with ``J Delta = -(J S + dH/dq)``, so ``Delta`` is a fixed
point of ``Delta = -C D + M Delta``, ``M = I - C(q) J(Y, Q)``. With the positive
scale ``v`` (the radius of Z) and ``rho = max_i (|M| v)_i / v_i < 1``, every
column satisfies ``||Delta_j||_v <= ||C D_j||_v / (1 - rho)`` and hence
``Delta_j in -C D_j + M [-xi_j v, xi_j v]``.

These are the building blocks of step 2 (MODEL.md section 5,
:mod:`cdpr_accuracy.uncertainty.verify`).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields
from typing import Callable, TypeVar

import numpy as np

from ..kinematics.residual import Residual
from ..kinematics.newton import newton_batch
from ..model.parameters import ParameterSpace
from .interval import IntervalArray as IA
from .interval import concatenate, round_down, round_up
from .interval_residual import force_coordinates, force_derivatives, IntervalResidual, rotate_rows, slope_coordinates, slope_jacobian
from .slope_hessian import slope_hessian
from .krawczyk import END_RADIUS, krawczyk_test, preconditioners

# the first remainder box holds this multiple of the float second-order estimate
ROUND0_FACTOR = 6.0

# enclose_branch proves batches in chunks of this many boxes (fixed, so that the result
# does not depend on the thread count), in up to ENCLOSURE_THREADS threads at once
# (numpy releases the GIL in the array operations that make up the proof)
ENCLOSURE_CHUNK = 64
ENCLOSURE_THREADS = max(1, min(4, len(os.sched_getaffinity(0))
                               if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1))

T = TypeVar("T")

__all__ = ["AffineEnclosure", "BranchCertifier", "enclose_branch", "PointProof",
           "prove_points", "q_box", "cable_boxes", "float_sensitivities"]


def q_box(space: ParameterSpace, p_lo: np.ndarray, p_hi: np.ndarray) -> IA:
    """Outward-rounded boxes (B, m) of ``q`` (1/Pa for moduli, m for rest lengths)
    for parameter boxes ``[p_lo, p_hi]`` (B, m) (Pa, m)."""
    p_lo, p_hi = np.atleast_2d(p_lo), np.atleast_2d(p_hi)
    is_e = np.array([par.kind == "E" for par in space.parameters], dtype=bool)
    inv_lo = (1.0 / IA(p_hi)).lo                  # 1 / E_hi, rounded down
    inv_hi = (1.0 / IA(p_lo)).hi
    return IA(np.where(is_e, inv_lo, p_lo), np.where(is_e, inv_hi, p_hi))


def cable_boxes(space: ParameterSpace, q: IA) -> tuple[IA, IA]:
    """Rest-length and modulus boxes (B, n) (m, Pa) for boxes ``q`` (B, m)."""
    batch = q.shape[0]
    n = space.robot.n_cables
    l0_lo = np.tile(space.l0_nominal, (batch, 1))
    l0_hi = l0_lo.copy()
    e_lo = np.tile(space.e_nominal, (batch, 1))
    e_hi = e_lo.copy()
    for j, par in enumerate(space.parameters):
        if par.kind == "E":
            inv = 1.0 / q[:, j]
            e_lo[:, par.cable], e_hi[:, par.cable] = inv.lo, inv.hi
        else:
            l0_lo[:, par.cable], l0_hi[:, par.cable] = q.lo[:, j], q.hi[:, j]
    assert l0_lo.shape[1] == n
    return IA(l0_lo, l0_hi), IA(e_lo, e_hi)


def _q_columns(space: ParameterSpace, jac_l0, jac_k):
    """dH/dq (..., N, m) from per-cable dH/dL0 and dH/dkappa (floats or IA)."""
    if isinstance(jac_l0, IA):
        lo = np.stack([(jac_k if p.kind == "E" else jac_l0).lo[..., :, p.cable]
                       for p in space.parameters], axis=-1)
        hi = np.stack([(jac_k if p.kind == "E" else jac_l0).hi[..., :, p.cable]
                       for p in space.parameters], axis=-1)
        return IA(lo, hi)
    return np.stack([(jac_k if p.kind == "E" else jac_l0)[..., :, p.cable]
                     for p in space.parameters], axis=-1)


def float_sensitivities(space: ParameterSpace, res: Residual, y: np.ndarray,
                        p: np.ndarray, slope: bool = False
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """At solutions ``y`` (B, N) for parameters ``p`` (B, m): ``(C, good, S, jac)`` with
    ``C`` the inverse Jacobian, ``S = dy/dq`` (B, N, m) (q: 1/E or L0) and ``jac`` dH/dy.
    With ``slope``, all three are in the slope coordinates ``v`` of
    :func:`~cdpr_accuracy.certify.interval_residual.slope_coordinates` (``S = dv/dq``)."""
    l0, e = space.cable_parameters(p)
    dof = space.robot.dof
    ev = res.evaluate(y, l0, e, parameter_jacobian=True)
    jac = slope_jacobian(ev.jac, slope_coordinates(y, dof), dof) if slope else ev.jac
    precond, good = preconditioners(jac)
    jac_k = -ev.jac_e * (e * e)[:, None, :]             # dH/dkappa = -E^2 dH/dE
    jq = _q_columns(space, ev.jac_l0, jac_k)
    sens = -(precond @ jq)
    return precond, good, sens, jac


@dataclass
class AffineEnclosure:
    """Proven affine enclosures of the branch over parameter boxes (B boxes, N unknowns).

    The tube is written in the coordinates ``v`` of the proof: the unknowns y
    themselves, or (``slope``, planar robots) the slope coordinates
    ``v = (pose, Fx, Fz/Fx)`` of :func:`~cdpr_accuracy.certify.interval_residual.slope_coordinates`
    (a bijection for ``Fx > 0``). ``ok`` (B,): for every ``q in q_box`` exactly one
    solution lies in ``v_c + S (q - q_c) + z_unique`` (the box of the Krawczyk test),
    and it lies in ``v_c + S (q - q_c) + z`` (its image, tighter); ``v_c`` is stored
    as ``y_c`` and ``S = dv/dq`` as ``sens``. ``y`` (B, N) encloses all of these
    solutions in the unknowns y (m, rad, N), and ``dy_dq`` (B, N, m) encloses dy/dq
    over the box where ``sens_ok``; q is 1/E (1/Pa) for moduli, L0 (m) for rest lengths.
    """

    ok: np.ndarray
    q_box: IA | None
    q_c: np.ndarray
    y_c: np.ndarray
    sens: np.ndarray
    z: IA
    y: IA | None
    dy_dq: IA | None
    sens_ok: np.ndarray | None
    tests: int
    z_unique: IA | None = None
    slope: bool = False
    dof: int = 3

    @classmethod
    def gather(cls, pairs: list[tuple["AffineEnclosure", int]]) -> "AffineEnclosure":
        """The tubes of rows ``(enclosure, row)`` of enclosures of one robot, stacked
        (for :meth:`contains_solution` and :meth:`predict`)."""
        first = pairs[0][0]
        z_u = [(e.z_unique if e.z_unique is not None else e.z) for e, _ in pairs]
        return cls(np.array([e.ok[r] for e, r in pairs]), None,
                   np.stack([e.q_c[r] for e, r in pairs]),
                   np.stack([e.y_c[r] for e, r in pairs]),
                   np.stack([e.sens[r] for e, r in pairs]),
                   IA(np.stack([e.z.lo[r] for e, r in pairs]),
                      np.stack([e.z.hi[r] for e, r in pairs])),
                   None, None, None, 0,
                   IA(np.stack([z.lo[r] for z, (_, r) in zip(z_u, pairs)]),
                      np.stack([z.hi[r] for z, (_, r) in zip(z_u, pairs)])),
                   first.slope, first.dof)

    @classmethod
    def concatenate(cls, parts: list["AffineEnclosure"]) -> "AffineEnclosure":
        """The enclosures of consecutive batches ``parts`` (of one robot) as one."""
        if len(parts) == 1:
            return parts[0]
        out = {}
        for f in fields(cls):
            vals = [getattr(e, f.name) for e in parts]
            if f.name == "tests":
                out[f.name] = sum(vals)
            elif f.name in ("slope", "dof"):
                out[f.name] = vals[0]
            elif all(v is None for v in vals):
                out[f.name] = None
            elif any(isinstance(v, IA) for v in vals):
                # a chunk without any proven box has no sensitivities (None): unbounded
                like = next(v for v in vals if isinstance(v, IA))
                out[f.name] = concatenate([
                    v if v is not None else IA(np.full((len(e.ok),) + like.shape[1:], -np.inf),
                                               np.full((len(e.ok),) + like.shape[1:], np.inf))
                    for v, e in zip(vals, parts)])
            elif all(isinstance(v, np.ndarray) for v in vals):
                out[f.name] = np.concatenate(vals)
            else:
                raise TypeError(f"cannot concatenate field {f.name}")
        return cls(**out)

    def tube_coordinates(self, y):
        """Unknowns y (floats or boxes, (..., N)) in the coordinates of the tube."""
        return slope_coordinates(y, self.dof) if self.slope else y

    def offset(self, q: IA, rows: np.ndarray | None = None) -> IA:
        """Enclosure of ``v_c + S (q - q_c)`` (B', N) for point-like boxes ``q`` (B', m)
        inside the parameter boxes ``rows`` (tube coordinates)."""
        rows = np.arange(len(self.ok)) if rows is None else rows
        dq = q - self.q_c[rows]
        return self.y_c[rows] + (self.sens[rows] @ dq[..., None])[..., 0]

    def predict(self, q: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Float predictions of the unknowns y (B', N) at float q (B', m) (first order)."""
        rows = np.arange(len(self.ok)) if rows is None else rows
        v = self.y_c[rows] + (self.sens[rows] @ (q - self.q_c[rows])[..., None])[..., 0]
        return force_coordinates(v, self.dof) if self.slope else v

    def contains_solution(self, t: IA, q: IA, rows: np.ndarray | None = None) -> np.ndarray:
        """True where the box ``t`` (B', N) of unknowns y lies in the tube
        ``v_c + S (q - q_c) + z_unique`` for **every** q of the (tiny) box ``q``: then
        the unique solution of the branch enclosure at a parameter of ``q`` is the
        solution in ``t``."""
        rows = np.arange(len(self.ok)) if rows is None else rows
        ok = self.ok[rows].copy()
        if self.slope:
            dof = self.dof
            n = (t.shape[-1] - dof) // 2
            ok &= np.all(t.lo[..., dof:dof + n] > 0.0, axis=-1)
            safe = IA(np.where(ok[:, None], t.lo, 1.0), np.where(ok[:, None], t.hi, 1.0))
            t = slope_coordinates(safe, dof)
        off = self.offset(q, rows)
        z = (self.z_unique if self.z_unique is not None else self.z)[rows]
        lo_ok = t.lo >= round_up(off.hi + z.lo)
        hi_ok = t.hi <= round_down(off.lo + z.hi)
        return ok & np.all(lo_ok & hi_ok, axis=-1)


def enclose_branch(space: ParameterSpace, y_center: np.ndarray, p_lo: np.ndarray,
                   p_hi: np.ndarray, sensitivities: bool = True, rounds: int = 6,
                   res: Residual | None = None,
                   ires: IntervalResidual | None = None,
                   threads: int | None = None) -> AffineEnclosure:
    """Affine enclosures of the branch through float solutions ``y_center`` (B, N),
    solved at the centres ``q_c`` of the boxes ``q_box(space, p_lo, p_hi)`` (B, m)
    (Pa, m; the centre is the midpoint in q, so solve at :func:`box_centres`). Every
    robot is proven in the slope coordinates with the second-order forms (module doc).

    Each box's proof is independent of the others: batches larger than
    ``ENCLOSURE_CHUNK`` boxes are proven in chunks of that size, in ``threads``
    threads (default ``ENCLOSURE_THREADS``, the usable cores up to 4). The chunks do
    not depend on the thread count, so neither does the result."""
    res = res or Residual(space.robot)
    ires = ires or IntervalResidual(space.robot)
    y_c = np.atleast_2d(np.asarray(y_center, float))
    p_lo, p_hi = np.atleast_2d(p_lo), np.atleast_2d(p_hi)
    return AffineEnclosure.concatenate(run_chunks(
        lambda sl: _enclose_chunk(space, y_c[sl], p_lo[sl], p_hi[sl], sensitivities, rounds,
                                  res, ires), len(y_c), threads))


def run_chunks(fn: Callable[[slice], T], batch: int, threads: int | None = None) -> list[T]:
    """``fn(rows)`` on the consecutive slices of ``ENCLOSURE_CHUNK`` rows of a batch of
    ``batch`` rows (one slice when it is not larger), in up to ``threads`` threads
    (default ``ENCLOSURE_THREADS``); the results in order. The slices do not depend on
    the thread count, so a row-wise ``fn`` gives the same result for any count."""
    slices = [slice(k, k + ENCLOSURE_CHUNK) for k in range(0, batch, ENCLOSURE_CHUNK)]
    slices = slices or [slice(0, 0)]
    threads = ENCLOSURE_THREADS if threads is None else max(1, int(threads))
    if threads == 1 or len(slices) == 1:
        return [fn(sl) for sl in slices]
    with ThreadPoolExecutor(min(threads, len(slices))) as pool:
        return list(pool.map(fn, slices))


def _enclose_chunk(space: ParameterSpace, y_c: np.ndarray, p_lo: np.ndarray,
                   p_hi: np.ndarray, sensitivities: bool, rounds: int, res: Residual,
                   ires: IntervalResidual) -> AffineEnclosure:
    """:func:`enclose_branch` of one chunk of boxes."""
    batch, size = y_c.shape
    n = space.robot.n_cables
    # every robot is proven in the slope coordinates with the second-order forms
    # (module doc), on the rotated residual
    dof = space.robot.dof
    qb = q_box(space, p_lo, p_hi)
    q_c = qb.mid()
    p_c = q_to_p(space, q_c)
    good = np.all(np.isfinite(y_c), axis=1)
    # the slope coordinates need Fx > 0 (taut cables): elsewhere no proof
    good &= np.all(y_c[:, dof:dof + n] > 0.0, axis=1)
    y_c = np.where(good[:, None], y_c, np.where(np.arange(size) < dof, 0.0, 1.0))
    precond, good_c, sens, _ = float_sensitivities(space, res, y_c, p_c, slope=True)
    good &= good_c & np.all(np.isfinite(sens), axis=(1, 2))
    sens = np.where(good[:, None, None], sens, 0.0)
    v_c = slope_coordinates(y_c, dof)                             # centre of the tube
    l0_p_c, _ = space.cable_parameters(p_c)
    # the proof runs on P G (rotate_rows: x_i + tau_i z_i, tau_i the slope of the
    # cable's chord at the centre, ~ t - w L0 / (2 Fx)), preconditioned by C P^-1: the
    # same Krawczyk operator in exact arithmetic (any float tau is valid), but the
    # sag's curvature, which moves the chord across the cable, nearly cancels in the
    # rotated rows' Hessian
    fx_c = np.where(good[:, None], v_c[:, dof:dof + n], 1.0)
    tau = np.where(good[:, None],
                   v_c[:, dof + n:] - 0.5 * ires.weight.mid() * l0_p_c / fx_c, 0.0)
    precond = precond.copy()
    precond[:, :, n:2 * n] -= precond[:, :, :n] * tau[:, None, :]
    dq = qb - q_c
    y0 = v_c + (sens @ dq[..., None])[..., 0]                     # v_c + S (Q - q_c)
    l0_b, e_b = cable_boxes(space, qb)
    l0_c, e_c = cable_boxes(space, IA(q_c))
    qvars = [(par.kind, par.cable) for par in space.parameters]
    # G, its Jacobian and dG/dq at the centre (point boxes; q_c enters as a tiny E
    # interval; in slope coordinates G(v_c) = H(y') on the tiny box y' = (pose, Fx, Fx t))
    y_at_c = force_coordinates(IA(v_c), dof)
    evc = ires.evaluate(y_at_c, l0_c, e_c, jacobian=True)
    h_c = rotate_rows(evc.h, tau, n)                               # P G at the centre
    ch = (precond @ h_c[..., None])[..., 0]
    jac_c = rotate_rows(slope_jacobian(evc.jac, IA(v_c), dof), tau, n, -2)
    jq_c = rotate_rows(_q_columns(space, evc.jac_l0, evc.jac_k), tau, n, -2)
    cj_c = precond @ jac_c                                 # C J(v_c, q_c)
    cd_c = cj_c @ sens + precond @ jq_c
    d_c = jac_c @ sens + jq_c                              # D at the centre
    wmat = np.concatenate([sens, np.broadcast_to(np.eye(space.m), (batch, space.m,
                                                                 space.m))], axis=1)
    # parameter-dependent preconditioner C(q) = C + sum_l E_l (q_l - q_c,l) with
    # E_l = -C (dJ/dq_l) C (dJ/dq_l: along the branch at the centre), so that
    # I - C(q) J(y(q), q) is of second order in the box width (any float E_l is valid)
    hs_c = slope_hessian(ires, IA(v_c), l0_c, e_c, qvars, tau).mid()
    hs_c = np.where(np.isfinite(hs_c), hs_c, 0.0)
    dj = (hs_c @ wmat[:, None])[:, :, :size, :]           # (B, N, N, m)
    emat = -(precond[:, None] @ dj.transpose(0, 3, 1, 2)
             @ precond[:, None])                           # (B, m, N, N)
    emat = np.where(np.isfinite(emat), emat, 0.0)
    ej_c = (emat @ jac_c[:, None]).transpose(0, 2, 3, 1)   # E_l J_c (B, N, N, m)

    def e_term(rows, x: IA, d: IA) -> IA:
        """Enclose ``sum_l E_l x (q_l - q_c,l)`` for x (b, N) or (b, N, K)."""
        vec = x.ndim == 2
        xx = x[:, None, :, None] if vec else x[:, None]
        prod = emat[rows] @ xx                                     # (b, m, N, K)
        dd = d[:, :, None, None]
        out = (prod * dd).sum(axis=1)
        return out[..., 0] if vec else out

    def terms(rows, z):
        """Krawczyk image, M = I - C(q) J and C(q) D over the tube, for ``rows``."""
        ybox = y0[rows] + z
        # second-order forms around the centre with the Hessian over the box
        hs = slope_hessian(ires, ybox, l0_b[rows], e_b[rows], qvars, tau[rows])
        nb, nn, nv, _ = hs.shape
        chw, cr, hw, rr, hz, chz = _hessian_products(hs, precond[rows], wmat[rows], z,
                                                      size)
        d = dq[rows]                                           # (b, m)
        dm = d[:, None, None, :]
        # G(0, q) = H_c + D_c dq + 1/2 dq' R dq, preconditioned by C(q)
        g0 = h_c[rows] + (d_c[rows] @ d[..., None])[..., 0] + _quadratic_form(rr, d)
        cg = (ch[rows] + (cd_c[rows] @ d[..., None])[..., 0] + _quadratic_form(cr, d)
              + e_term(rows, g0, d))
        # J(w) - J_c = sum_l (H W)_l dq_l + H z
        dj_box = (hw[:, :, :nn, :] * dm).sum(axis=-1) + hz
        first = chw[:, :, :nn, :] + ej_c[rows]
        cj = (cj_c[rows] + (first * dm).sum(axis=-1) + chz + e_term(rows, dj_box, d))
        d_box = (d_c[rows] + (rr * dm).sum(axis=-1)
                 + (hw[:, :, :nn, :] * z[:, None, :, None]).sum(axis=-2))
        cd = (cd_c[rows] + (cr * dm).sum(axis=-1)
              + (chw[:, :, :nn, :] * z[:, None, :, None]).sum(axis=-2)
              + e_term(rows, d_box, d))
        m = eye - cj
        return -cg + (m @ z[..., None])[..., 0], m, cd

    # first remainder box: the centre residual plus a fraction of the first-order motion
    h_q = dq.rad()
    rad0 = (0.01 * (np.abs(sens) @ h_q[..., None])[..., 0] + 2.0 * ch.mag()
            + 1e-13 * (1.0 + np.abs(v_c)))
    # plus a multiple of the second-order term estimated with the float Hessian at
    # the centre (|C W' H_c W| on the box radii): the remainder is mostly that term,
    # and a first box that holds it saves a round (a guess only; the proof decides)
    r_c = (wmat.swapaxes(-1, -2)[:, None] @ hs_c @ wmat[:, None])       # (B, N, m, m)
    cr_c = np.abs(precond @ r_c.reshape(batch, size, -1)).reshape(r_c.shape)
    quad = 0.5 * (((cr_c @ h_q[:, None, :, None])[..., 0]) * h_q[:, None, :]).sum(-1)
    rad0 = rad0 + ROUND0_FACTOR * np.where(np.isfinite(quad), quad, 0.0)
    z_lo, z_hi = -rad0, rad0.copy()
    ok = np.zeros(batch, dtype=bool)
    todo = np.flatnonzero(good)
    k_lo = np.full_like(y_c, -np.inf)
    k_hi = np.full_like(y_c, np.inf)
    tests = 0
    eye = np.eye(size)
    last: dict = {}
    prev_ratio = np.full(batch, np.inf)
    for rnd in range(rounds):
        if todo.size == 0:
            break
        z = IA(z_lo[todo], z_hi[todo])
        kimg, m, cd = terms(todo, z)
        tests += todo.size
        inside = np.all((z.lo < kimg.lo) & (kimg.hi < z.hi), axis=1) \
            & ~np.any(kimg.is_nan(), axis=1)
        k_lo[todo], k_hi[todo] = kimg.lo, kimg.hi
        done = todo[inside]
        ok[done] = True
        if sensitivities and done.size:
            last.setdefault("rows", []).append(done)
            last.setdefault("m", []).append(m[inside])
            last.setdefault("cd", []).append(cd[inside])
            last.setdefault("v", []).append(z[inside].rad())
        fail = ~inside
        img = kimg[fail]
        finite = np.all(np.isfinite(img.lo) & np.isfinite(img.hi), axis=1)
        # diverging after inflation: an image much wider than the box, or one that
        # stays wider than the box without shrinking relative to it from one inflation
        # to the next, will not contract (give up early; the first boxes are only
        # guesses, so the ratio of the first round does not count)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.max((img.hi - img.lo) / (z[fail].hi - z[fail].lo), axis=1)
        if rnd >= 2:
            finite &= ~(ratio > 4.0)
            finite &= ~((ratio > 1.0) & (ratio >= 0.98 * prev_ratio[todo[fail]]))
        prev_ratio[todo[fail]] = ratio
        nxt = todo[fail][finite]
        img = img[finite]
        grow = 0.25 * (img.hi - img.lo) + 1e-15 * (1.0 + np.abs(v_c[nxt]))
        z_lo[nxt] = np.minimum(z_lo[nxt], img.lo) - grow
        z_hi[nxt] = np.maximum(z_hi[nxt], img.hi) + grow
        todo = nxt
    z_fin = IA(np.where(ok[:, None], k_lo, -np.inf), np.where(ok[:, None], k_hi, np.inf))
    # the proof holds on Z; the image K (inside Z) is a tighter enclosure of z
    v_all = y0 + IA(np.where(ok[:, None], k_lo, 0.0), np.where(ok[:, None], k_hi, 0.0))
    y_ok = force_coordinates(v_all, dof)
    y_all = IA(np.where(ok[:, None], y_ok.lo, -np.inf), np.where(ok[:, None], y_ok.hi, np.inf))
    sens_ok = np.zeros(batch, dtype=bool)
    dy_dq = None
    if sensitivities and space.m and "rows" in last:
        rows = np.concatenate(last["rows"])
        m = concatenate(last["m"])
        cd = concatenate(last["cd"])
        dlt, ok_s = _delta_enclosure(m, cd, np.concatenate(last["v"]))
        d_lo = np.full((batch, size, space.m), -np.inf)
        d_hi = np.full((batch, size, space.m), np.inf)
        full = sens[rows] + dlt                                    # dv/dq over the box
        full = force_derivatives(full, v_all[rows], dof)           # dy/dq
        ok_s &= np.all(np.isfinite(full.lo) & np.isfinite(full.hi), axis=(1, 2))
        d_lo[rows] = np.where(ok_s[:, None, None], full.lo, -np.inf)
        d_hi[rows] = np.where(ok_s[:, None, None], full.hi, np.inf)
        sens_ok[rows] = ok_s
        dy_dq = IA(d_lo, d_hi)
    z_box = IA(np.where(ok[:, None], z_lo, -np.inf), np.where(ok[:, None], z_hi, np.inf))
    return AffineEnclosure(ok, qb, q_c, v_c, sens, z_fin, y_all, dy_dq, sens_ok, tests, z_box,
                           slope=True, dof=dof)


def _hessian_products(hs: IA, precond: np.ndarray, wmat: np.ndarray, z: IA, size: int):
    """The products of the Hessian tensor ``hs`` (b, N, V, V) that the second-order
    Krawczyk terms need: ``C H W`` and ``H W`` (b, N, V, m), ``W' C H W`` and
    ``W' H W`` (b, N, m, m), and ``sum_c H[:, a, c] z_c``, ``sum_c (C H)[:, a, c] z_c``
    for a, c < ``size`` (b, N, size); ``C`` (b, N, N) and ``W`` (b, V, m) are float
    matrices.

    Every product with the float matrices is one midpoint-radius product of a linear
    form in the independent entries of ``H`` (or of ``H W``), so it is the exact range
    up to rounding in any association order: ``(C H) W = C (H W)`` here, and ``C H W``
    is formed as ``C (H W)`` (m columns instead of V). The z terms run over the
    nonzero (a, c) pairs of ``H`` only (exact: the other entries are [0, 0] in every
    row of this call)."""
    nb, nn, nv, _ = hs.shape
    m = wmat.shape[-1]
    # one product per box (not per box and row): (b, N V, V) @ (b, V, m)
    hw = (hs.reshape(nb, nn * nv, nv) @ wmat).reshape(nb, nn, nv, m)    # (b, N, V, m)
    chw = (precond @ hw.reshape(nb, nn, nv * m)).reshape(nb, nn, nv, m)
    wt = wmat.swapaxes(-1, -2)                                            # (b, m, V)

    def left(x: IA) -> IA:
        """W' x over the V axis of x (b, N, V, m): (b, N, m, m)."""
        xt = x.swapaxes(1, 2).reshape(nb, nv, nn * m)                     # (b, V, N m)
        return (wt @ xt).reshape(nb, m, nn, m).swapaxes(1, 2)

    rr = left(hw)                                                         # (b, N, m, m)
    cr = left(chw)
    # sum_c H[n, a, c] z_c over the nonzero pairs with a, c < size (interval x interval)
    inner = hs[:, :, :size, :size]
    pattern = np.any((inner.lo != 0.0) | (inner.hi != 0.0), axis=(0, 1))
    pa, pc = np.nonzero(pattern)
    hp = inner[:, :, pa, pc]                                              # (b, N, P)
    chp = precond @ hp                                                    # C H
    smat = np.zeros((len(pa), size))
    smat[np.arange(len(pa)), pa] = 1.0                                    # scatter by a
    zc = z[:, None, pc]                                                   # (b, 1, P)
    hz = (hp * zc) @ smat
    chz = (chp * zc) @ smat
    return chw, cr, hw, rr, hz, chz


def _quadratic_form(cr: IA, d: IA) -> IA:
    """Enclose ``1/2 sum_jl cr[..., j, l] d_j d_l`` (..., N) over the box ``d`` (..., m),
    using ``d_j^2 in [0, h_j^2]`` for the diagonal."""
    mdim = d.shape[-1]
    acc = None
    for j in range(mdim):
        term = cr[..., j, j] * d[..., None, j].sqr() * 0.5
        for k in range(j + 1, mdim):
            cross = d[..., None, j] * d[..., None, k]
            term = term + (cr[..., j, k] + cr[..., k, j]) * 0.5 * cross
        acc = term if acc is None else acc + term
    return acc


def _delta_enclosure(m: IA, cd: IA, v: np.ndarray) -> tuple[IA, np.ndarray]:
    """Enclose ``Delta`` (B, N, m) with ``Delta = -C D + M Delta`` (see module doc),
    in the norm scaled by ``v`` (B, N) > 0."""
    v = np.maximum(v, 1e-300)
    mag = np.maximum(np.abs(m.lo), np.abs(m.hi))
    rho = round_up(round_up(mag @ v[..., None])[..., 0] / v)       # (B, N), rounded up
    rho_max = np.max(rho, axis=-1)
    ok = rho_max < 1.0
    cmag = np.maximum(np.abs(cd.lo), np.abs(cd.hi))                  # (B, N, m)
    num = np.max(round_up(cmag / v[..., None]), axis=-2)            # (B, m)
    denom = round_down(1.0 - np.where(ok, rho_max, 0.0))            # > 0 where ok
    xi = round_up(num / np.where(ok, denom, 1.0)[:, None])           # (B, m)
    rad = round_up(xi[:, None, :] * v[..., None])                   # (B, N, m)
    dlt = -cd + m @ IA(-rad, rad)
    return dlt, ok & np.all(np.isfinite(dlt.lo) & np.isfinite(dlt.hi), axis=(1, 2))


def q_to_p(space: ParameterSpace, q: np.ndarray) -> np.ndarray:
    """Float parameter vectors (Pa, m) of float q vectors (B, m)."""
    q = np.atleast_2d(q)
    is_e = np.array([par.kind == "E" for par in space.parameters], dtype=bool)
    with np.errstate(divide="ignore"):
        return np.where(is_e, 1.0 / q, q)


def box_centres(space: ParameterSpace, p_lo: np.ndarray, p_hi: np.ndarray) -> np.ndarray:
    """Float parameter vectors (Pa, m) at the q-centres of the boxes."""
    return q_to_p(space, q_box(space, p_lo, p_hi).mid())


@dataclass
class PointProof:
    """``ok`` (B,): a unique solution lies in ``box`` at the parameter point; ``t``
    (B, N) encloses it tightly (the Krawczyk image within the box)."""

    ok: np.ndarray
    t: IA


def prove_points(space: ParameterSpace, y: np.ndarray, p: np.ndarray,
                 radius: float = 1e-10, res: Residual | None = None,
                 ires: IntervalResidual | None = None,
                 p_hi: np.ndarray | None = None) -> PointProof:
    """Krawczyk proofs (:func:`~cdpr_accuracy.certify.krawczyk.krawczyk_test`) at
    parameter points ``p`` (B, m) (exact floats: Pa, m) around float solutions ``y``
    (B, N), on boxes of radius ``radius (1 + |y|)``; the enclosure is the image. With
    ``p_hi``, the parameters are the (tiny) boxes ``[p, p_hi]`` instead: the proof and
    the enclosure then hold for every parameter vector in them."""
    res = res or Residual(space.robot)
    ires = ires or IntervalResidual(space.robot)
    y = np.atleast_2d(np.asarray(y, float))
    l0_p, e_p = space.cable_parameters(p)
    precond, good = preconditioners(res.evaluate(y, l0_p, e_p).jac)
    good &= np.all(np.isfinite(y), axis=1)
    ysafe = np.where(good[:, None], y, 0.0)
    r = radius * (1.0 + np.abs(ysafe))
    box = IA(ysafe - r, ysafe + r)
    if p_hi is None:
        l0_b, e_b = IA(l0_p), IA(e_p)
    else:
        l0_h, e_h = space.cable_parameters(p_hi)
        l0_b = IA(np.minimum(l0_p, l0_h), np.maximum(l0_p, l0_h))
        e_b = IA(np.minimum(e_p, e_h), np.maximum(e_p, e_h))
    kr = krawczyk_test(ires, box, ysafe, l0_b, e_b, precond)
    ok = good & kr.ok
    t = kr.image.intersect(box)
    t = IA(np.where(ok[:, None], t.lo, -np.inf), np.where(ok[:, None], t.hi, np.inf))
    return PointProof(ok, t)


class BranchCertifier:
    """Certifier of continuation steps (step 1) for
    :func:`cdpr_accuracy.uncertainty.continuation.certify_segments` and
    :func:`~cdpr_accuracy.uncertainty.continuation.continue_batch`.

    A step from ``y_a`` at ``p_a`` to ``y_b`` at ``p_b`` is proven when the affine
    branch enclosure (:func:`enclose_branch`) over the parameter box spanned by
    ``p_a`` and ``p_b`` succeeds (for every parameter of the box, one solution in the
    tube), both ends are proven unique in their end boxes (radius
    ``END_RADIUS (1 + |y|)``, :func:`prove_points`) and both end enclosures lie in the
    tube at their parameters. The box is convex and the tube's solution is
    continuous in the parameters, so one branch joins the two ends; consecutive steps
    share end boxes, so a chain of steps follows one branch. The tube holds a
    first-order Taylor model, so a whole edge of the parameter box is usually one
    step (``pieces = 1``).
    """

    pieces = 1

    def __init__(self, space: ParameterSpace, end_radius: float = END_RADIUS):
        self.space = space
        self.res = Residual(space.robot)
        self.ires = IntervalResidual(space.robot)
        self.end_radius = end_radius
        self.tests = 0

    def __call__(self, y_a: np.ndarray, y_b: np.ndarray, p_a: np.ndarray,
                 p_b: np.ndarray) -> np.ndarray:
        """(B,) bool: one solution branch provably joins ``y_a`` (at ``p_a``) to ``y_b``."""
        batch = len(y_a)
        lo, hi = np.minimum(p_a, p_b), np.maximum(p_a, p_b)
        p_c = box_centres(self.space, lo, hi)
        y_c, _, _ = newton_batch(self.res, self.space, 0.5 * (y_a + y_b), p_c, 1e-15, 10)
        enc = enclose_branch(self.space, y_c, lo, hi, sensitivities=False, res=self.res,
                             ires=self.ires)
        # each distinct end (y, p) is proven once (steps share their ends)
        ends = np.concatenate([np.hstack([y_a, p_a]), np.hstack([y_b, p_b])])
        uniq, inverse = np.unique(ends, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        n_y = y_a.shape[1]
        pr = prove_points(self.space, uniq[:, :n_y], uniq[:, n_y:], radius=self.end_radius,
                          res=self.res, ires=self.ires)
        self.tests += batch + len(uniq)
        ok = enc.ok & np.all(np.isfinite(y_c), axis=1)
        ok &= pr.ok[inverse[:batch]] & pr.ok[inverse[batch:]]
        rows = np.arange(batch)
        for half, p in ((inverse[:batch], p_a), (inverse[batch:], p_b)):
            ok &= enc.contains_solution(pr.t[half], q_box(self.space, p, p), rows)
        return ok

    def certify_point(self, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        """(B,) bool: a unique solution lies in the end box of each ``y`` (B, N) at ``p``."""
        self.tests += len(y)
        return prove_points(self.space, y, p, radius=self.end_radius, res=self.res,
                            ires=self.ires).ok

"""Affine enclosures of the solution branch and of its sensitivities (docs/method.md §7).

:func:`enclose_branch` proves, by the parametric Krawczyk test with a
parameter-dependent preconditioner (§7.2), in slope coordinates (§7.3), on the
rotated residual (§7.4) with the second-order forms of the slope Hessian (§7.5),
that for every parameter q of a box exactly one solution lies in an affine tube
``v_c + S (q - q_c) + Z``, and encloses dy/dq there by the implicit-function theorem
(§7.6). Inputs: float solutions ``y`` (B, N) at the box centres (pose in m and rad,
world frame z up, forces in N) and parameter boxes (B, m) (Pa, m); the result is an
:class:`AffineEnclosure`. Step 2 (:mod:`cdpr_accuracy.uncertainty.verify`, §8) builds
on these enclosures.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields
from typing import TypeVar

import numpy as np

from ..kinematics.residual import Residual
from ..model.parameters import ParameterSpace
from . import compiled_enclosure
from .interval import IntervalArray as IA
from .interval import concatenate, round_down, round_up
from .interval_residual import (
    IntervalResidual,
    force_coordinates,
    force_derivatives,
    rotate_rows,
    slope_coordinates,
    slope_jacobian,
)
from .krawczyk import preconditioners
from .parameter_boxes import cable_boxes, geometry_box, q_box, q_columns, q_to_p, wrench_box
from .slope_hessian import slope_hessian

# the first remainder box holds this multiple of the float second-order estimate
ROUND0_FACTOR = 6.0

# robots with at most this many unknowns run the Krawczyk rounds in the compiled kernel
# (compiled_enclosure); larger ones keep the numpy round, whose BLAS products win there
COMPILED_TERMS_MAX_UNKNOWNS = 16

# enclose_branch proves batches in chunks of this many boxes (fixed, so that the result
# does not depend on the thread count), in up to ENCLOSURE_THREADS threads at once
# (numpy releases the GIL in the array operations that make up the proof)
ENCLOSURE_CHUNK = 64
ENCLOSURE_THREADS = max(1, min(4, len(os.sched_getaffinity(0))
                               if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1))

T = TypeVar("T")

# kept importable from here: box_centres, q_box, q_to_p (parameter_boxes), PointProof,
# prove_points (point_proofs)
__all__ = ["ENCLOSURE_CHUNK", "ENCLOSURE_THREADS", "AffineEnclosure", "enclose_branch",
           "float_sensitivities", "run_chunks"]


def float_sensitivities(space: ParameterSpace, res: Residual, y: np.ndarray,
                        p: np.ndarray, slope: bool = False
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """At solutions ``y`` (B, N) for parameters ``p`` (B, m): ``(C, good, S, jac)`` with
    ``C`` the inverse Jacobian, ``S = dy/dq`` (B, N, m) (q: 1/E or L0) and ``jac`` dH/dy.
    With ``slope``, all three are in the slope coordinates ``v`` of
    :func:`~cdpr_accuracy.certify.interval_residual.slope_coordinates` (``S = dv/dq``).
    """
    l0, e = space.cable_parameters(p)
    dof = space.robot.dof
    ev = res.evaluate(y, l0, e, parameter_jacobian=True, geometry_jacobian=space.has_geometry,
                      **space.residual_inputs(p))
    jac = slope_jacobian(ev.jac, slope_coordinates(y, dof), dof) if slope else ev.jac
    precond, good = preconditioners(jac)
    jac_k = -ev.jac_e * (e * e)[:, None, :]             # dH/dkappa = -E^2 dH/dE
    jq = q_columns(space, ev.jac_l0, jac_k, ev)
    sens = -(precond @ jq)
    return precond, good, sens, jac


@dataclass
class AffineEnclosure:
    """Proven affine enclosures of the branch over parameter boxes (B boxes, N unknowns).

    The tube is written in the coordinates ``v`` of the proof: the unknowns y
    themselves, or (``slope``, every enclosure of :func:`enclose_branch`) the slope
    coordinates ``v = (pose, Fx, Fz/Fx)``
    (:func:`~cdpr_accuracy.certify.interval_residual.slope_coordinates`, a bijection
    for ``Fx > 0``). ``ok`` (B,): for every ``q in q_box`` exactly one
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
    def gather(cls, pairs: list[tuple[AffineEnclosure, int]]) -> AffineEnclosure:
        """The tubes of rows ``(enclosure, row)`` of enclosures of one robot, stacked
        (for :meth:`contains_solution` and :meth:`predict`).
        """
        first = pairs[0][0]
        z_u = [(e.z_unique if e.z_unique is not None else e.z) for e, _ in pairs]
        return cls(np.array([e.ok[r] for e, r in pairs]), None,
                   np.stack([e.q_c[r] for e, r in pairs]),
                   np.stack([e.y_c[r] for e, r in pairs]),
                   np.stack([e.sens[r] for e, r in pairs]),
                   IA(np.stack([e.z.lo[r] for e, r in pairs]),
                      np.stack([e.z.hi[r] for e, r in pairs])),
                   None, None, None, 0,
                   IA(np.stack([z.lo[r] for z, (_, r) in zip(z_u, pairs, strict=True)]),
                      np.stack([z.hi[r] for z, (_, r) in zip(z_u, pairs, strict=True)])),
                   first.slope, first.dof)

    @classmethod
    def concatenate(cls, parts: list[AffineEnclosure]) -> AffineEnclosure:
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
                    for v, e in zip(vals, parts, strict=True)])
            elif all(isinstance(v, np.ndarray) for v in vals):
                out[f.name] = np.concatenate(vals)
            else:
                raise TypeError(f"cannot concatenate field {f.name}")
        return cls(**out)

    def tube_coordinates(self, y: np.ndarray | IA) -> np.ndarray | IA:
        """Unknowns y (floats or boxes, (..., N)) in the coordinates of the tube."""
        return slope_coordinates(y, self.dof) if self.slope else y

    def offset(self, q: IA, rows: np.ndarray | None = None) -> IA:
        """Enclosure of ``v_c + S (q - q_c)`` (B', N) for point-like boxes ``q`` (B', m)
        inside the parameter boxes ``rows`` (tube coordinates).
        """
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
        solution in ``t``.
        """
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
    robot is proven in the slope coordinates with the second-order forms
    (docs/method.md §7.2-§7.5).

    Each box's proof is independent of the others: batches larger than
    ``ENCLOSURE_CHUNK`` boxes are proven in chunks of that size, in ``threads``
    threads (default ``ENCLOSURE_THREADS``, the usable cores up to 4). The chunks do
    not depend on the thread count, so neither does the result.
    """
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
    the thread count, so a row-wise ``fn`` gives the same result for any count.
    """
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
    # (docs/method.md §7.3, §7.5), on the rotated residual (§7.4)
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
    # q - q_c, the exact zero where the box is the point q_c (a parameter fixed in the
    # box: the compiled round then skips its products)
    dq = qb - q_c
    at_c = (qb.lo == q_c) & (qb.hi == q_c)
    dq = IA(np.where(at_c, 0.0, dq.lo), np.where(at_c, 0.0, dq.hi))
    y0 = v_c + (sens @ dq[..., None])[..., 0]                     # v_c + S (Q - q_c)
    l0_b, e_b = cable_boxes(space, qb)
    l0_c, e_c = cable_boxes(space, IA(q_c))
    qvars = [(par.kind, par.cable) for par in space.parameters]
    # the geometry parameters (and the mass, whose weight acts at an uncertain centre of
    # mass) with their coordinates, for the geometry terms of the slope Hessian
    qgeo = [(j, par.kind, par.cable, par.component) for j, par in enumerate(space.parameters)
            if par.kind in ("A", "B", "G") or (par.kind == "mass" and space.has_geometry)]
    # G, its Jacobian and dG/dq at the centre (point boxes; q_c enters as a tiny E
    # interval; in slope coordinates G(v_c) = H(y') on the tiny box y' = (pose, Fx, Fx t))
    y_at_c = force_coordinates(IA(v_c), dof)
    geo_c, geo_b = geometry_box(space, IA(q_c)), geometry_box(space, qb)
    evc = ires.evaluate(y_at_c, l0_c, e_c, jacobian=True, wrench=wrench_box(space, IA(q_c)),
                        geometry_jacobian=space.has_geometry, **geo_c)
    h_c = rotate_rows(evc.h, tau, n)                               # P G at the centre
    ch = (precond @ h_c[..., None])[..., 0]
    jac_c = rotate_rows(slope_jacobian(evc.jac, IA(v_c), dof), tau, n, -2)
    jq_c = rotate_rows(q_columns(space, evc.jac_l0, evc.jac_k, evc), tau, n, -2)
    cj_c = precond @ jac_c                                 # C J(v_c, q_c)
    cd_c = cj_c @ sens + precond @ jq_c
    d_c = jac_c @ sens + jq_c                              # D at the centre
    wmat = np.concatenate([sens, np.broadcast_to(np.eye(space.m), (batch, space.m,
                                                                 space.m))], axis=1)
    # parameter-dependent preconditioner C(q) = C + sum_l E_l (q_l - q_c,l) with
    # E_l = -C (dJ/dq_l) C (dJ/dq_l: along the branch at the centre), so that
    # I - C(q) J(y(q), q) is of second order in the box width (any float E_l is valid)
    hs_c = slope_hessian(ires, IA(v_c), l0_c, e_c, qvars, tau, geo_c, qgeo).mid()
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
        hs = slope_hessian(ires, ybox, l0_b[rows], e_b[rows], qvars, tau[rows],
                           {k: v[rows] for k, v in geo_b.items()}, qgeo)
        if ires.compiled and size <= COMPILED_TERMS_MAX_UNKNOWNS:
            out = compiled_enclosure.enclosure_terms(
                hs, precond[rows], wmat[rows], z, dq[rows], h_c[rows], d_c[rows], ch[rows],
                cd_c[rows], cj_c[rows], ej_c[rows], emat[rows])
            kimg, m, cd = (IA.from_pairs(v) for v in out)
            return kimg, m, cd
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
    row of this call).
    """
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
    using ``d_j^2 in [0, h_j^2]`` for the diagonal.
    """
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
    """Enclose ``Delta`` (B, N, m) with ``Delta = -C D + M Delta`` (docs/method.md §7.6),
    in the norm scaled by ``v`` (B, N) > 0.
    """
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

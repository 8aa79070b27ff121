"""The paving of the parameter box by enclosed sub-boxes (docs/method.md §8.2, §8.4).

:class:`Paving` keeps every affine enclosure of the solution branch computed in step 2
(one per parameter sub-box, Pa and m; :func:`~cdpr_accuracy.certify.enclosure.
enclose_branch`), each linked to its nearest enclosed ancestor by a point proof, and
the point proofs themselves (cached). It builds the cover of the parameter box (the
*roots*: failed boxes bisected until every enclosure succeeds) and links the roots to
each other and to the start of the branch, so that all enclosures carry one branch.
:class:`WorkItems` are the open boxes of the branch-and-bound, as arrays.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..certify.enclosure import ENCLOSURE_CHUNK, ENCLOSURE_THREADS, AffineEnclosure, enclose_branch
from ..certify.interval import IntervalArray as IA
from ..certify.interval_residual import IntervalResidual
from ..certify.parameter_boxes import box_centres, q_box
from ..certify.point_proofs import prove_points
from ..kinematics.newton import newton_batch
from ..kinematics.residual import Residual
from ..model.parameters import ParameterSpace
from .boxes import PAIR_CHUNK, region_text, split_by_effect, split_widest, touching_pairs

# at most this many dimensions are bisected at once when the enclosure of the full
# parameter box fails (2^ROOT_SPLIT children)
ROOT_SPLIT = 8
# an incomplete cover describes its open boxes from the branch at this many of them
DESCRIBE_POINTS = 64
# the cover bisects a failed box in the parameters that move the branch most over it
# (Paving.effects); False: in the widest ones relative to the parameter ranges
SPLIT_BY_EFFECT = True

# the root linking proves points and checks tubes in batches of this many
LINK_CHUNK = 4096
# memory the root linking takes per pair of intersecting roots (bytes, measured with
# margin: pair indices, common points, their sorting, the (root, point) keys)
LINK_BYTES_PER_PAIR = 400

__all__ = ["LINK_BYTES_PER_PAIR", "LINK_CHUNK", "ROOT_SPLIT", "SPLIT_BY_EFFECT", "Paving",
           "WorkItems"]


@dataclass(frozen=True, slots=True)
class WorkItems:
    """Open boxes of the branch-and-bound, one row each: ``obj`` (K,) the objective
    index, ``side`` (K,) 0 for the min, 1 for the max, ``lo``/``hi`` (K, m) the box
    (in the coordinates of the verifier's work items), ``parent`` (K, P) the enclosure
    ids of the nearest enclosed ancestor (-1: none), one column per enclosure an item
    needs, and ``reuse`` (K,): the box lies in its parent's box and is bounded with the
    parent's enclosure (valid on every sub-box).
    """

    obj: np.ndarray
    side: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    parent: np.ndarray
    reuse: np.ndarray

    @classmethod
    def empty(cls, m: int, links: int = 1) -> WorkItems:
        """No items, boxes of ``m`` dimensions, ``links`` enclosures per item."""
        return cls(np.zeros(0, int), np.zeros(0, int), np.zeros((0, m)), np.zeros((0, m)),
                   np.zeros((0, links), int), np.zeros(0, bool))

    @classmethod
    def build(cls, obj: Sequence, side: Sequence, lo: Sequence, hi: Sequence,
              parent: Sequence, m: int, links: int = 1) -> WorkItems:
        """Items from per-row sequences (``parent`` rows of ``links`` ids); not reused."""
        if not len(obj):
            return cls.empty(m, links)
        return cls(np.array(obj), np.array(side), np.array(lo), np.array(hi),
                   np.array(parent).reshape(len(obj), links), np.zeros(len(obj), bool))

    def __len__(self) -> int:
        return len(self.obj)

    def select(self, index: np.ndarray | slice) -> WorkItems:
        """The items at ``index`` (a mask, indices or a slice), in that order."""
        return WorkItems(self.obj[index], self.side[index], self.lo[index], self.hi[index],
                         self.parent[index], self.reuse[index])

    @staticmethod
    def concatenate(parts: Sequence[WorkItems]) -> WorkItems:
        """The items of ``parts`` one after the other."""
        return WorkItems(*(np.concatenate([getattr(p, f) for p in parts])
                           for f in ("obj", "side", "lo", "hi", "parent", "reuse")))



def paced(size: int, per_item: float, left: float) -> int:
    """How many of ``size`` items to take in the next call of a loop whose budget is
    checked between calls: all of them, unless the last call's pace ``per_item`` (s per
    item; 0 when unknown) says they would not end within ``left`` seconds; then as many
    as would, at least one (a run that ends well within its budget is not changed).
    """
    if per_item > 0.0 and per_item * size > left:
        return max(1, int(left / per_item))
    return size


class Paving:
    """The enclosures of the branch over sub-boxes of ``space`` (one id each, in the
    order computed), their links to the branch, and cached point proofs.

    ``root_guess(p)`` gives float solutions (K, N) near the branch at the centres ``p``
    (K, m) of boxes without an enclosed ancestor (Newton refines them). ``enclosures``
    counts the enclosures computed (each is one sub-box evaluation of the budget).
    """

    def __init__(self, space: ParameterSpace, res: Residual, ires: IntervalResidual,
                 root_guess: Callable[[np.ndarray], np.ndarray]):
        self.space = space
        self.res = res
        self.ires = ires
        self.root_guess = root_guess
        self._keys: dict[bytes, int] = {}
        self._encs: list[tuple[AffineEnclosure, int]] = []
        self._ok: list[bool] = []
        self._parent: list[int] = []
        self._box: list[tuple[np.ndarray, np.ndarray]] = []
        self._proofs: dict[bytes, tuple] = {}    # point proofs by (p, p_hi, guess)
        #: pairs of intersecting roots checked by :meth:`link_roots`
        self.link_pairs = 0
        #: enclosures spent on the cover (0 when it is incomplete or not built)
        self.cover_boxes = 0

    @property
    def enclosures(self) -> int:
        """Number of enclosures computed so far."""
        return len(self._encs)

    def roots(self) -> list[int]:
        """Ids of the proven enclosures without an enclosed ancestor."""
        return [i for i, p in enumerate(self._parent) if p < 0 and self._ok[i]]

    # -- points of the branch ------------------------------------------------------
    def prove(self, y_guess: np.ndarray, p: np.ndarray, p_hi: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, IA]:
        """Newton-refine and prove solutions at exact parameter points p (B, m) (or for
        all parameters of the tiny boxes ``[p, p_hi]``) from ``y_guess`` (B, N): the
        refined solutions (B, N), whether each proof holds (B,) and the proven boxes
        (B, N). Each distinct point is solved and proven once.
        """
        p = np.atleast_2d(p)
        key = p if p_hi is None else np.hstack([p, np.atleast_2d(p_hi)])
        _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inverse = inverse.reshape(-1)
        # a point already proven from the same guess (the start vertex, revisited
        # points) is taken from the cache: the same computation, done once
        keys = [key[i].tobytes() + y_guess[i].tobytes() for i in first]
        new = [j for j, k in enumerate(keys) if k not in self._proofs]
        if new:
            rows = first[new]
            # Newton to float accuracy (the proof, not a convergence test, decides:
            # with stiff cables the force updates stay at rounding level ~1e-10 N)
            y, _, _ = newton_batch(self.res, self.space, y_guess[rows].copy(), p[rows],
                                   1e-15, 8)
            pr = prove_points(self.space, y, p[rows], res=self.res, ires=self.ires,
                              p_hi=None if p_hi is None else np.atleast_2d(p_hi)[rows])
            for j, r in enumerate(new):
                self._proofs[keys[r]] = (y[j], bool(pr.ok[j]), pr.t.lo[j], pr.t.hi[j])
        got = [self._proofs[k] for k in keys]
        y = np.array([g[0] for g in got])
        ok = np.array([g[1] for g in got], dtype=bool)
        t = IA(np.array([g[2] for g in got]), np.array([g[3] for g in got]))
        return y[inverse], ok[inverse], t[inverse]

    def predict(self, enc_ids: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Float predictions ``y_c + S (q - q_c)`` (K, N) of the enclosures at points p."""
        out = np.empty((len(enc_ids), self.res.size))
        q = np.atleast_2d(q_box(self.space, p, p).mid())
        for k, eid in enumerate(enc_ids):
            enc, row = self._encs[eid]
            out[k] = enc.predict(q[k:k + 1], np.array([row]))[0]
        return out

    def hulls(self, enc_ids: Sequence[int] | np.ndarray) -> tuple[IA, IA]:
        """The hulls ``y`` (K, N) and ``dy/dq`` (K, N, m) of the enclosures ``enc_ids``."""
        y_lo, y_hi, d_lo, d_hi = [], [], [], []
        for e in enc_ids:
            enc, r = self._encs[e]
            if enc.y is None or enc.dy_dq is None:      # only proven enclosures are kept
                raise ValueError(f"enclosure {e} holds no proof")
            y_lo.append(enc.y.lo[r])
            y_hi.append(enc.y.hi[r])
            d_lo.append(enc.dy_dq.lo[r])
            d_hi.append(enc.dy_dq.hi[r])
        y = IA(np.stack(y_lo), np.stack(y_hi))
        d = IA(np.stack(d_lo), np.stack(d_hi))
        return y, d

    def boxes_of(self, enc_ids: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The parameter boxes ``(lo, hi)`` (K, m) of the enclosures ``enc_ids``."""
        return (np.array([self._box[e][0] for e in enc_ids]),
                np.array([self._box[e][1] for e in enc_ids]))

    def in_tube(self, enc_ids: np.ndarray, t: IA, p: np.ndarray,
                p_hi: np.ndarray | None = None) -> np.ndarray:
        """The proven point boxes ``t`` (K, N) lie in the tubes of ``enc_ids`` at p (or
        over ``[p, p_hi]``), (K,) (one batched :meth:`AffineEnclosure.contains_solution`
        over the gathered rows); false for a failed or missing (-1) enclosure.
        """
        enc_ids = np.asarray(enc_ids)
        valid = np.array([eid >= 0 and self._ok[eid] for eid in enc_ids], dtype=bool)
        ok = np.zeros(len(enc_ids), dtype=bool)
        if not valid.any():
            return ok
        sel = np.flatnonzero(valid)
        gathered = AffineEnclosure.gather([self._encs[enc_ids[k]] for k in sel])
        ph = p if p_hi is None else p_hi
        qp = q_box(self.space, np.minimum(p[sel], ph[sel]), np.maximum(p[sel], ph[sel]))
        ok[sel] = gathered.contains_solution(t[sel], qp)
        return ok

    # -- enclosures ----------------------------------------------------------------
    def enclose(self, lo: np.ndarray, hi: np.ndarray, parent: np.ndarray,
                reuse: np.ndarray | None = None) -> np.ndarray:
        """Enclosure ids (K,) for boxes (K, m) (cached); -1 where the proof failed or
        the link to the enclosed ancestor ``parent`` (K,) (-1: none) could not be
        proven. Where ``reuse`` is set, the box lies in its parent's box and the
        parent's enclosure (valid on every sub-box) is returned instead of a new one.
        """
        ids = np.full(len(lo), -2)
        new_rows: list[int] = []
        new_keys: list[bytes] = []
        for k in range(len(lo)):
            if reuse is not None and reuse[k] and parent[k] >= 0:
                ids[k] = parent[k]
                continue
            key = np.concatenate([lo[k], hi[k]]).tobytes()
            if key in self._keys:
                ids[k] = self._keys[key]
            elif key in new_keys:
                ids[k] = -3 - new_keys.index(key)
            else:
                new_keys.append(key)
                new_rows.append(k)
                ids[k] = -3 - (len(new_keys) - 1)
        if new_rows:
            rows = np.array(new_rows)
            blo, bhi = lo[rows], hi[rows]
            pc = box_centres(self.space, blo, bhi)
            guess = np.empty((len(rows), self.res.size))
            orphans = [j for j, r in enumerate(rows) if parent[r] < 0]
            for j, r in enumerate(rows):
                if parent[r] >= 0:
                    guess[j] = self.predict(np.array([parent[r]]), pc[j:j + 1])[0]
            if orphans:
                guess[orphans] = self.root_guess(pc[orphans])
            yc, _, _ = newton_batch(self.res, self.space, guess, pc, 1e-15, 10)
            conv = np.all(np.isfinite(yc), axis=1)
            enc = enclose_branch(self.space, yc, blo, bhi, res=self.res, ires=self.ires)
            okb = enc.ok & conv & enc.sens_ok
            base = len(self._encs)
            for j, r in enumerate(rows):
                self._keys[new_keys[j]] = base + j
                self._encs.append((enc, j))
                self._ok.append(bool(okb[j]))
                self._parent.append(int(parent[r]))
                self._box.append((blo[j].copy(), bhi[j].copy()))
            # link to the enclosed ancestor: a point proof at the centre in both tubes
            child = base + np.arange(len(rows))
            par = np.array([self._parent[c] for c in child])
            need = okb & (par >= 0)
            if need.any():
                sel = np.flatnonzero(need)
                _, pok, t = self.prove(yc[sel], pc[sel])
                linked = (pok & self.in_tube(child[sel], t, pc[sel])
                          & self.in_tube(par[sel], t, pc[sel]))
                for s_j, lk in zip(sel, linked, strict=True):
                    self._ok[base + int(s_j)] = bool(lk)
            for k in range(len(lo)):
                if ids[k] <= -3:
                    ids[k] = base + (-3 - ids[k])
        return np.array([i if self._ok[i] else -1 for i in ids])

    def effects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
        """How much each parameter moves the branch over the box ``[lo, hi]`` (m,) whose
        enclosure was attempted: ``max_i |S_ij| dq_j / s_i`` with S = dv/dq at the
        box's centre (float, from that attempt), dq_j the box's width in q and s_i the
        scale of the unknown (1 m or rad for the pose, ``|Fx|`` for the horizontal
        forces, ``1 + |t|`` for the slopes ``t = Fz/Fx``, ``1 + |F|`` in plain
        coordinates). None when the attempt is not cached or S is not finite.
        """
        idx = self._keys.get(np.concatenate([lo, hi]).tobytes())
        if idx is None:
            return None
        enc, r = self._encs[idx]
        sens, v = enc.sens[r], enc.y_c[r]
        if not (np.all(np.isfinite(sens)) and np.all(np.isfinite(v))):
            return None
        dof, n = self.space.robot.dof, self.space.robot.n_cables
        qb = q_box(self.space, lo[None], hi[None])
        dq = (qb.hi - qb.lo)[0]
        scale = np.ones(len(v))
        if enc.slope:
            scale[dof:dof + n] = np.maximum(np.abs(v[dof:dof + n]), 1e-300)
            scale[dof + n:] = 1.0 + np.abs(v[dof + n:])
        else:
            scale[dof:] = 1.0 + np.abs(v[dof:])
        return np.max(np.abs(sens) / scale[:, None], axis=0) * dq

    def describe_open(self, lo: np.ndarray, hi: np.ndarray, roots: int) -> str:
        """Where an incomplete cover stopped, for the reason: the boxes ``[lo, hi]``
        (K, m) not enclosed yet, their narrowest side (a fraction of that parameter's
        range), their hull where it is narrower than the box, and at up to
        ``DESCRIBE_POINTS`` of their centres (float solutions on the branch, from
        :attr:`root_guess` and Newton) the lowest end tension of a cable and how much
        the horizontal forces vary: near-slack cables and fast-changing forces are what
        need small boxes.
        """
        sp = self.space
        if not len(lo):
            return ""
        text = (f"; the cover is incomplete: {roots} root enclosures, {len(lo)} boxes "
                f"open, {region_text(sp, lo, hi)}")
        try:
            sel = np.unique(np.linspace(0, len(lo) - 1, min(len(lo), DESCRIBE_POINTS)
                                        ).astype(int))
            pc = box_centres(sp, lo[sel], hi[sel])
            y, _, _ = newton_batch(self.res, sp, self.root_guess(pc), pc, 1e-15, 10)
            dof, n = sp.robot.dof, sp.robot.n_cables
            fx, fz = y[:, dof:dof + n], y[:, dof + n:]
            l0, _ = sp.cable_parameters(pc)
            w = self.ires.weight.mid()
            tau = np.minimum(np.hypot(fx, fz), np.hypot(fx, fz - w * l0))
            ok = np.all(np.isfinite(tau), axis=1) & np.all(fx > 0, axis=1)
            if ok.any():
                tau, fx = tau[ok], fx[ok]
                k = np.unravel_index(int(np.argmin(tau)), tau.shape)
                spread = float(np.max(fx.max(axis=0) / fx.min(axis=0)))
                text += (f"; at {int(ok.sum())} of their centres the lowest end tension is "
                         f"{tau[k]:.4g} N ({sp.robot.cable_names[k[1]]}) and the horizontal "
                         f"forces vary by up to a factor {spread:.3g}")
        except (ValueError, FloatingPointError, np.linalg.LinAlgError):
            pass                                 # the summary is a courtesy: keep the reason
        return text

    def cover(self, over_budget: Callable[[], str],
              time_left: Callable[[], float] | None = None) -> tuple[list[int], str]:
        """Partition the parameter box into boxes whose enclosures succeed (the roots,
        shared by every side; no enclosed ancestor, so :meth:`link_roots` links them).
        A failed box is bisected in the dimensions of largest effect (:meth:`effects`;
        the widest ones where it is not available): the full box in up to
        ``ROOT_SPLIT`` of them at once (a failure there usually means that every width
        must shrink), later boxes in two. ``over_budget()`` ('' or the reason) is
        checked between calls of ``ENCLOSURE_CHUNK * ENCLOSURE_THREADS`` boxes, fewer
        near the end of the budget: ``time_left()`` (s) and the pace of the last call
        (:func:`paced`). Returns
        the root ids and '' or the reason why the cover is incomplete (budget; a point
        that cannot be enclosed).
        """
        sp = self.space
        lo, hi = sp.lower[None].copy(), sp.upper[None].copy()
        roots: list[int] = []
        first = True
        per_box = 0.0                      # seconds per box of the last call
        while len(lo):
            reason = over_budget()
            if reason:
                return roots, reason + self.describe_open(lo, hi, len(roots))
            # a few enclosure chunks per call: the budget is checked between calls (an
            # enclosure of a 16-dimensional box takes ~15 ms, of a 40-dimensional one of
            # CoGiRo ~50 ms)
            step = ENCLOSURE_CHUNK * ENCLOSURE_THREADS
            if time_left is not None:
                step = paced(step, per_box, time_left())
            t_call = time.perf_counter()
            blo, bhi, lo, hi = lo[:step], hi[:step], lo[step:], hi[step:]
            eids = self.enclose(blo, bhi, np.full(len(blo), -1))
            roots += [int(e) for e in eids if e >= 0]
            split = []
            for k in np.flatnonzero(eids < 0):
                dims = ROOT_SPLIT if first else 2
                effect = self.effects(blo[k], bhi[k]) if SPLIT_BY_EFFECT else None
                halves = (split_widest(blo[k], bhi[k], sp.upper - sp.lower, dims)
                          if effect is None else split_by_effect(blo[k], bhi[k], effect, dims))
                if len(halves) < 2:
                    return roots, "a parameter point could not be enclosed on the branch"
                split += halves
            first = False
            per_box = (time.perf_counter() - t_call) / len(blo)
            if split:
                lo = np.concatenate([np.array([a for a, _ in split]), lo])
                hi = np.concatenate([np.array([b for _, b in split]), hi])
        self.cover_boxes = self.enclosures
        return roots, ""

    # -- one branch ----------------------------------------------------------------
    def link_roots(self, roots: list[int], start: np.ndarray, t: IA, start_ok: bool,
                   what: str, stop: Callable[[], str] = lambda: "",
                   partition: bool = False, max_pairs: int = 1 << 62) -> str:
        """Link the root enclosures ``roots`` to each other and to the start of the
        branch: the parameter point ``start`` (m,), the proven enclosure ``t`` (1, N) of
        the solution there (``start_ok``: that proof holds), described by ``what``.
        Returns '' on success, else the reason. ``stop()`` ('' or the reason) is checked
        between batches of ``LINK_CHUNK`` points or pairs; memory is linear in the
        number of roots and of intersecting pairs (:func:`touching_pairs`).

        More than ``max_pairs`` intersecting pairs is a budget failure (the linking
        takes about ``LINK_BYTES_PER_PAIR`` bytes per pair).

        ``partition``: the root boxes partition the parameter box (a complete cover);
        then the pairs that share a facet suffice (docs/method.md §8.4), a number
        linear in the roots, where the pairs that meet at a corner are quadratic in
        high dimension (2^m roots of one bisection all share the centre).
        """
        lo, hi = self.boxes_of(roots)
        r = len(roots)
        # start: the root containing the start point of the branch
        s_in = [k for k in range(r) if np.all(lo[k] <= start) and np.all(start <= hi[k])]
        if not s_in or not start_ok:
            return f"the enclosures could not be linked to {what}"
        s0 = s_in[0]
        if not self.in_tube(np.array([roots[s0]]), t, start[None])[0]:
            return f"{what} is not in its enclosure"
        # every pair of root boxes that intersect (closed boxes: faces, edges, corners)
        # must carry the same solution at a common point; then the sections agree on
        # the whole (convex) intersection, and together they form one continuous
        # branch over the parameter box through the start (a spanning tree
        # alone would leave non-tree neighbours free to follow different branches)
        def halted() -> str:
            """``stop()``'s reason, said to come from the linking ('' to go on)."""
            why = stop()
            return f"{why} (linking the enclosures)" if why else ""

        active = self.space.upper > self.space.lower
        found = touching_pairs(lo, hi, stop=stop, facets=active if partition else None,
                               max_pairs=max_pairs)
        if isinstance(found, str):
            return f"{found} (linking the enclosures)"
        ea, eb = found
        rid = np.array(roots)
        # the common point of a pair: the point of its intersection nearest to the
        # centre of the parameter box (any common point serves); boxes of one
        # bisection share their corners, so most pairs share a point. Each distinct
        # point is proven once, and each (root, point) containment is checked once
        # (the roots of one bisection all share the hub); the points are made
        # distinct chunk by chunk, then across the chunks
        hub = 0.5 * (self.space.lower + self.space.upper)
        parts_u: list[np.ndarray] = []
        parts_first: list[np.ndarray] = []
        parts_inv: list[np.ndarray] = []
        n_u = 0
        for c0 in range(0, len(ea), PAIR_CHUNK):
            if why := halted():
                return why
            a_c, b_c = ea[c0:c0 + PAIR_CHUNK], eb[c0:c0 + PAIR_CHUNK]
            pts = np.clip(hub, np.maximum(lo[a_c], lo[b_c]), np.minimum(hi[a_c], hi[b_c]))
            u_c, f_c, i_c = np.unique(pts, axis=0, return_index=True, return_inverse=True)
            parts_inv.append(i_c.reshape(-1) + n_u)
            parts_u.append(u_c)
            n_u += len(u_c)
            parts_first.append(f_c + c0)
        all_u = np.concatenate(parts_u) if parts_u else np.zeros((0, len(hub)))
        upts, first_u, inv_u = np.unique(all_u, axis=0, return_index=True, return_inverse=True)
        first = np.concatenate(parts_first)[first_u] if parts_first else np.zeros(0, int)
        p_of = (inv_u.reshape(-1)[np.concatenate(parts_inv)] if parts_inv
                else np.zeros(0, dtype=np.int64))
        okp = np.zeros(len(upts), dtype=bool)
        tp_lo = np.empty((len(upts), self.res.size))
        tp_hi = np.empty((len(upts), self.res.size))
        for c0 in range(0, len(upts), LINK_CHUNK):
            if why := halted():
                return why
            sl = slice(c0, c0 + LINK_CHUNK)
            _, okp[sl], t_c = self.prove(self.predict(rid[ea[first[sl]]], upts[sl]), upts[sl])
            tp_lo[sl], tp_hi[sl] = t_c.lo, t_c.hi
        tp = IA(tp_lo, tp_hi)
        # (root, point) of both ends of every pair: rows [0, P) side a, [P, 2P) side b,
        # as one integer key root * points + point (the order of (root, point))
        npt = max(1, len(upts))
        keys = np.concatenate([ea * npt + p_of, eb * npt + p_of])
        ckeys, which = np.unique(keys, return_inverse=True)
        checks = np.stack([ckeys // npt, ckeys % npt], 1)
        if why := halted():
            return why
        inside = np.empty(len(checks), dtype=bool)
        for c0 in range(0, len(checks), LINK_CHUNK):
            if why := halted():
                return why
            root, pt = checks[c0:c0 + LINK_CHUNK, 0], checks[c0:c0 + LINK_CHUNK, 1]
            inside[c0:c0 + LINK_CHUNK] = okp[pt] & self.in_tube(rid[root], tp[pt], upts[pt])
        which = which.reshape(-1)
        bad_pairs = int((~(inside[which[:len(ea)]] & inside[which[len(ea):]])).sum())
        self.link_pairs = len(ea)
        if bad_pairs:
            return (f"{bad_pairs} of {len(ea)} pairs of neighbouring enclosures could not be "
                    "proven to follow the same solution branch")
        # connected: every root reachable from the start through intersecting boxes
        graph = coo_matrix((np.ones(len(ea)), (ea, eb)), shape=(r, r))
        _, label = connected_components(graph, directed=False)
        unreached = int(np.count_nonzero(label != label[s0]))
        if unreached:
            return (f"{unreached} of {r} root enclosures are not connected to "
                    "the branch of the nominal solution")
        return ""

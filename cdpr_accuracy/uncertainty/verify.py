"""Step 2: verification of the extrema to accuracy alpha (MODEL.md section 5).

For every objective ``f`` (a pose-error component ``X_r,k - X_n,k``, a tension at the
winch end ``tau_A,i`` or at the platform end ``tau_B,i``) and each side (max; min as
the max of ``-f``) a branch-and-bound over the parameter box proves

    max_P f  <=  U   and   U - max_P f <= alpha,

or reports the side as not certified with the reason.

**Boxes.** Every parameter sub-box gets an affine enclosure of the solution branch
(:func:`~cdpr_accuracy.certify.enclosure.enclose_branch`: a parametric Krawczyk proof
that exactly one solution lies in ``y_c + S (q - q_c) + Z`` for every q of the box)
and an enclosure ``G`` of the gradient ``df/dq`` (implicit-function theorem).
A sub-box whose enclosure fails is bisected.

**Bounds (mean value theorem, first-order pruning).** Where ``G_j`` has a constant
sign, the maximum over the box lies on the face ``q_j = end`` (the first-order
optimality condition): that dimension is fixed at its end. With ``e`` the box point
at those ends and at the centre elsewhere, ``f(q) <= f(e) + sum_{j free} |G_j| |q_j - e_j|``,
where ``f(e)`` is enclosed by a Krawczyk proof at the point ``e``. If every dimension
is fixed, the box maximum is ``f(e)`` itself.

**Cover and faces.** The run starts with a cover: the parameter box is partitioned
into boxes whose enclosures succeed (the roots, shared by every side); a failed full
box is bisected in up to ``ROOT_SPLIT`` dimensions at once, later boxes in two.
Where a side's gradient has the same strict sign in a dimension over every root, the
side is monotone in that dimension over the whole box (the roots carry one continuous
branch, piecewise differentiable with that sign), so its maximum lies on the face at
the maximising end; the first items of the side are the roots cut by those faces,
bounded with their roots' enclosures. When every dimension is fixed, a side costs
one point proof.

**Candidates.** ``L``, the best value proven at a point of the branch, starts at the
step-1 extremum: the vertex solutions, each proven at its vertex and on the branch
(in the tube of a root containing the vertex, or in the end box of a certified
step-1 walk). A box is closed when its upper bound is ``<= L + alpha``; otherwise it
is split (fixed dimensions collapsed to their face, the free dimension contributing
most to the bound bisected). When a box shows a point above ``L`` (step 1 missed the
extremum: it is not at a vertex), ``L`` is raised and refined by projected gradient
ascent along the branch inside the box, and the new point proven. All sides are
certified when every box is closed; ``U`` is the largest upper bound of the closed
boxes.

**One branch.** Every enclosure is linked to the branch of the nominal solution: a
box with an enclosed ancestor by a point proof inside both tubes at its centre; the
roots by a point proof inside both tubes for *every* pair of roots that intersect
(faces, edges, corners), and one root to the start of the branch: the nominal
solution at the nominal parameters (when given: then the step-1 continuation need
not be certified), else the step-1 solution at the vertex "all +1". By uniqueness in
each tube and continuity, the sections agree on every intersection and form one
branch. A link that cannot be proven makes every side uncertified.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..kinematics.residual import Residual
from ..kinematics.newton import newton_batch
from ..model import defaults
from ..model.parameters import ParameterSpace
from ..certify.enclosure import (ENCLOSURE_CHUNK, ENCLOSURE_THREADS, AffineEnclosure, box_centres,
                        enclose_branch, prove_points, q_box)
from ..certify.interval import IntervalArray as IA
from ..certify.interval import round_down, round_up
from ..certify.interval_residual import IntervalResidual
from ..certify.krawczyk import END_RADIUS

# work items evaluated per round of the branch-and-bound (bounds the budget overshoot)
CHUNK = 512
# at most this many dimensions are bisected at once when the enclosure of the full
# parameter box fails (2^ROOT_SPLIT children)
ROOT_SPLIT = 8

__all__ = ["Objective", "SideCertificate", "VerificationResult", "verify_extrema",
           "objectives_for", "Budget"]


@dataclass(frozen=True)
class Objective:
    """``kind``: ``"pose"`` (dof ``index``, error w.r.t. the nominal pose), ``"winch"``
    or ``"platform"`` (tension of cable ``index`` at A / at B)."""

    kind: str
    index: int
    name: str


def objectives_for(robot) -> list[Objective]:
    """Pose components and the two tensions of every cable. The orientation error of a
    spatial robot, the rotation vector of ``R_r R_n^T``, is verified when the nominal
    orientation is the identity (it is then the rotation vector ``r`` of the pose
    itself, for ``|r| < pi``); otherwise it has no interval enclosure yet and is
    reported as not certified."""
    objs = [Objective("pose", k, robot.dof_names[k]) for k in range(robot.dof)]
    objs += [Objective("winch", i, f"winch_{c}") for i, c in enumerate(robot.cable_names)]
    objs += [Objective("platform", i, f"platform_{c}") for i, c in enumerate(robot.cable_names)]
    return objs


@dataclass
class Budget:
    """Limits of one verification: ``max_boxes`` sub-box evaluations (enclosures and
    bound evaluations) and ``max_time`` (s; :func:`~cdpr_accuracy.analysis.
    analyze` gives step 1 the same time budget of its own)."""

    max_boxes: int = defaults.MAX_BOXES
    max_time: float = defaults.MAX_TIME


@dataclass
class SideCertificate:
    """Outcome of one side. ``bound``: proven outer bound (upper bound of the max, lower
    bound of the min; NaN when none); ``best``: a value proven to be attained on the
    branch (within rounding), at parameters ``best_point``; ``certified``: ``bound``
    is within ``alpha`` of the true extremum; ``boxes``: sub-boxes evaluated for this
    side; ``reason`` why not certified."""

    objective: str
    side: str
    certified: bool
    bound: float
    best: float
    best_point: list[float] | None
    boxes: int
    time: float
    reason: str = ""

    def to_dict(self) -> dict:
        return {"objective": self.objective, "side": self.side, "certified": self.certified,
                "bound": self.bound, "best": self.best, "best_point": self.best_point,
                "boxes": self.boxes, "time": self.time, "reason": self.reason}


@dataclass
class VerificationResult:
    """Per objective ``name``: ``sides[name] = (min certificate, max certificate)``."""

    certified: bool
    message: str
    sides: dict[str, tuple[SideCertificate, SideCertificate]]
    stats: dict = field(default_factory=dict)
    elapsed: float = 0.0


class _Store:
    """Enclosures computed so far (one row each), with their link to the branch."""

    def __init__(self):
        self.keys: dict[bytes, int] = {}
        self.encs: list[tuple[AffineEnclosure, int]] = []
        self.ok: list[bool] = []
        self.parent: list[int] = []
        self.box: list[tuple[np.ndarray, np.ndarray]] = []

    @staticmethod
    def key(lo, hi) -> bytes:
        return np.concatenate([lo, hi]).tobytes()


def _objective_value(obj: Objective, t: IA, l0: IA, w: IA, nominal: np.ndarray,
                     dof: int, n: int) -> IA:
    """Enclosure (B,) of the objective at solutions enclosed by ``t`` (B, N)."""
    if obj.kind == "pose":
        val = t[:, obj.index] - float(nominal[obj.index])
        if dof == 6 and obj.index >= 3:
            # the error is the rotation vector r itself only for |r| < pi
            big = ~(_rotation_magnitude(t) < 3.0)
            val = IA(np.where(big, -np.inf, val.lo), np.where(big, np.inf, val.hi))
        return val
    fx, fz = t[:, dof + obj.index], t[:, dof + n + obj.index]
    if obj.kind == "platform":
        return (fx.sqr() + fz.sqr()).sqrt()
    v = fz - w[obj.index] * l0[:, obj.index]
    return (fx.sqr() + v.sqr()).sqrt()


def _rotation_magnitude(y: IA) -> np.ndarray:
    """Upper bound (B,) of |r| over boxes of spatial unknowns (rotation vector y[3:6])."""
    mag = y[:, 3:6].mag()
    return round_up(np.sqrt(round_up(np.sum(round_up(mag * mag), axis=1))))


def _objective_gradient(obj: Objective, space: ParameterSpace, y: IA, dy: IA, l0: IA,
                        w: IA, dof: int, n: int) -> IA:
    """Enclosure (B, m) of df/dq over boxes (y: (B, N) hull, dy: (B, N, m) dy/dq)."""
    if obj.kind == "pose":
        return dy[:, obj.index, :]
    i = obj.index
    fx, fz = y[:, dof + i], y[:, dof + n + i]
    dfx, dfz = dy[:, dof + i, :], dy[:, dof + n + i, :]
    if obj.kind == "platform":
        tau = (fx.sqr() + fz.sqr()).sqrt()
        return (fx[:, None] * dfx + fz[:, None] * dfz) / tau[:, None]
    v = fz - w[i] * l0[:, i]
    own = np.array([p.kind == "L0" and p.cable == i for p in space.parameters], dtype=float)
    tau = (fx.sqr() + v.sqr()).sqrt()
    return (fx[:, None] * dfx + v[:, None] * (dfz - w[i] * own[None, :])) / tau[:, None]


class _Verifier:
    def __init__(self, space: ParameterSpace, nominal_pose: np.ndarray,
                 vertex_y: np.ndarray, vertex_ok: np.ndarray, alpha: float,
                 budget: Budget, objectives: list[Objective],
                 nominal_y: np.ndarray | None = None):
        self.space = space
        self.nominal_y = None if nominal_y is None else np.asarray(nominal_y, float)
        self.robot = space.robot
        self.res = Residual(space.robot)
        self.ires = IntervalResidual(space.robot)
        self.nominal = np.asarray(nominal_pose, float)
        self.vertex_y = vertex_y
        self.vertex_ok = vertex_ok
        self.alpha = float(alpha)
        self.budget = budget
        self.objs = objectives
        self.dof, self.n = self.robot.dof, self.robot.n_cables
        self.store = _Store()
        self.boxes = 0
        self.stuck: list[tuple[int, int]] = []
        self._proofs: dict[bytes, tuple] = {}    # point proofs by (p, p_hi, guess)
        self.cover_boxes = 0
        self.t0 = time.perf_counter()

    # -- helpers -----------------------------------------------------------------
    def value(self, obj: Objective, t: IA, p: np.ndarray) -> IA:
        l0 = IA(self.space.cable_parameters(p)[0])
        return _objective_value(obj, t, l0, self.ires.weight, self.nominal, self.dof, self.n)

    def prove(self, y_guess: np.ndarray, p: np.ndarray, p_hi: np.ndarray | None = None):
        """Newton-refine and prove solutions at exact parameter points p (B, m) (or for
        all parameters of the tiny boxes ``[p, p_hi]``); each distinct point is solved
        and proven once."""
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
        """Float predictions ``y_c + S (q - q_c)`` of the enclosures at points p."""
        out = np.empty((len(enc_ids), self.res.size))
        q = np.atleast_2d(q_box(self.space, p, p).mid())
        for k, eid in enumerate(enc_ids):
            enc, row = self.store.encs[eid]
            out[k] = enc.predict(q[k:k + 1], np.array([row]))[0]
        return out

    def hulls(self, enc_ids) -> tuple[IA, IA]:
        """The hulls ``y`` (K, N) and ``dy/dq`` (K, N, m) of the enclosures ``enc_ids``."""
        rows = [self.store.encs[e] for e in enc_ids]
        y = IA(np.stack([e.y.lo[r] for e, r in rows]), np.stack([e.y.hi[r] for e, r in rows]))
        d = IA(np.stack([e.dy_dq.lo[r] for e, r in rows]),
               np.stack([e.dy_dq.hi[r] for e, r in rows]))
        return y, d

    def boxes_of(self, enc_ids) -> tuple[np.ndarray, np.ndarray]:
        """The parameter boxes ``(lo, hi)`` (K, m) of the enclosures ``enc_ids``."""
        return (np.array([self.store.box[e][0] for e in enc_ids]),
                np.array([self.store.box[e][1] for e in enc_ids]))

    def in_tube(self, enc_ids: np.ndarray, t: IA, p: np.ndarray,
                p_hi: np.ndarray | None = None) -> np.ndarray:
        """The proven point boxes ``t`` lie in the tubes of ``enc_ids`` at p (one batched
        :meth:`AffineEnclosure.contains_solution` over the gathered rows)."""
        enc_ids = np.asarray(enc_ids)
        valid = np.array([eid >= 0 and self.store.ok[eid] for eid in enc_ids], dtype=bool)
        ok = np.zeros(len(enc_ids), dtype=bool)
        if not valid.any():
            return ok
        sel = np.flatnonzero(valid)
        gathered = AffineEnclosure.gather([self.store.encs[enc_ids[k]] for k in sel])
        ph = p if p_hi is None else p_hi
        qp = q_box(self.space, np.minimum(p[sel], ph[sel]), np.maximum(p[sel], ph[sel]))
        ok[sel] = gathered.contains_solution(t[sel], qp)
        return ok

    def over_budget(self) -> str:
        if self.boxes >= self.budget.max_boxes:
            return f"budget exhausted: {self.boxes} boxes (limit {self.budget.max_boxes})"
        el = time.perf_counter() - self.t0
        if el >= self.budget.max_time:
            return f"budget exhausted: {el:.2f} s (limit {self.budget.max_time:g} s)"
        return ""

    # -- enclosures --------------------------------------------------------------
    def enclose(self, lo: np.ndarray, hi: np.ndarray, parent: np.ndarray,
                reuse: np.ndarray | None = None) -> np.ndarray:
        """Enclosure ids for boxes (K, m) (cached); -1 where the proof failed. Where
        ``reuse`` is set, the box lies in its parent's box and the parent's enclosure
        (valid on every sub-box) is returned instead of a new one."""
        store = self.store
        ids = np.full(len(lo), -2)
        new_rows, new_keys = [], []
        for k in range(len(lo)):
            if reuse is not None and reuse[k] and parent[k] >= 0:
                ids[k] = parent[k]
                continue
            key = store.key(lo[k], hi[k])
            if key in store.keys:
                ids[k] = store.keys[key]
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
            for j, r in enumerate(rows):
                if parent[r] >= 0:
                    guess[j] = self.predict(np.array([parent[r]]), pc[j:j + 1])[0]
                else:
                    guess[j] = self._nearest_vertex_guess(pc[j])
            yc, _, _ = newton_batch(self.res, self.space, guess, pc, 1e-15, 10)
            conv = np.all(np.isfinite(yc), axis=1)
            enc = enclose_branch(self.space, yc, blo, bhi, res=self.res, ires=self.ires)
            okb = enc.ok & conv & enc.sens_ok
            self.boxes += len(rows)
            base = len(store.encs)
            for j, r in enumerate(rows):
                store.keys[new_keys[j]] = base + j
                store.encs.append((enc, j))
                store.ok.append(bool(okb[j]))
                store.parent.append(int(parent[r]))
                store.box.append((blo[j].copy(), bhi[j].copy()))
            # link to the enclosed ancestor: a point proof at the centre in both tubes
            child = base + np.arange(len(rows))
            par = np.array([store.parent[c] for c in child])
            need = okb & (par >= 0)
            if need.any():
                sel = np.flatnonzero(need)
                _, pok, t = self.prove(yc[sel], pc[sel])
                linked = (pok & self.in_tube(child[sel], t, pc[sel])
                          & self.in_tube(par[sel], t, pc[sel]))
                for j, lk in zip(sel, linked):
                    store.ok[base + j] = bool(lk)
            for k in range(len(lo)):
                if ids[k] <= -3:
                    ids[k] = base + (-3 - ids[k])
        return np.array([i if self.store.ok[i] else -1 for i in ids])

    def _nearest_vertex_guess(self, p: np.ndarray) -> np.ndarray:
        sp = self.space
        code = int(sum(1 << j for j in range(sp.m) if p[j] >= 0.5 * (sp.lower[j] + sp.upper[j])))
        y = self.vertex_y[code]
        if not np.all(np.isfinite(y)):
            y = self.vertex_y[-1] if self.nominal_y is None else self.nominal_y
        return y.copy()

    # -- main loop ---------------------------------------------------------------
    def run(self) -> VerificationResult:
        m = self.space.m
        n_obj = len(self.objs)
        ub_max = np.full((n_obj, 2), -np.inf)           # max ub over closed items
        open_count = np.zeros((n_obj, 2), dtype=int)
        boxes_side = np.zeros((n_obj, 2), dtype=int)
        rot_nominal = (not self.robot.planar) and bool(np.any(self.nominal[3:6] != 0.0))
        unsupported = np.array([o.kind == "pose" and rot_nominal and o.index >= 3
                                for o in self.objs])
        # phase 1: the cover (root enclosures partitioning the parameter box, shared by
        # every side); phase 2: per side, the faces of global monotonicity
        roots, reason = self._cover()
        best, best_pt = self._vertex_candidates(roots)
        items = [] if reason else self._face_items(roots, ~unsupported)
        it_obj, it_side, it_lo, it_hi, it_par, it_reuse = items or (
            np.zeros(0, int), np.zeros(0, int), np.zeros((0, m)), np.zeros((0, m)),
            np.zeros(0, int), np.zeros(0, bool))
        if reason:
            # the cover is incomplete: every supported side stays open with the reason
            sup = np.flatnonzero(~unsupported)
            open_count[sup, :] += 1
        rounds = 0
        carry = None
        while len(it_obj):
            reason = self.over_budget()
            if reason:
                break
            rounds += 1
            # at most CHUNK items per round (the budget is checked between rounds)
            arrays = (it_obj, it_side, it_lo, it_hi, it_par, it_reuse)
            if len(it_obj) > CHUNK:
                carry = [a[CHUNK:] for a in arrays]
                arrays = tuple(a[:CHUNK] for a in arrays)
            it_obj, it_side, it_lo, it_hi, it_par, it_reuse = arrays
            eids = self.enclose(it_lo, it_hi, it_par, it_reuse)
            np.add.at(boxes_side, (it_obj, it_side), 1)
            failed = eids < 0
            nxt = []                                   # (obj, side, lo, hi, parent)
            # failed enclosures: bisect (parent stays the nearest enclosed ancestor)
            for k in np.flatnonzero(failed):
                halves = self._split_widest(it_lo[k], it_hi[k])
                if len(halves) < 2:                  # a point whose enclosure failed
                    self.stuck.append((it_obj[k], it_side[k]))
                    continue
                for clo, chi in halves:
                    nxt.append((it_obj[k], it_side[k], clo, chi, it_par[k]))
            okk = np.flatnonzero(~failed)
            if okk.size:
                nxt += self._bound_items(okk, eids, it_obj, it_side, it_lo, it_hi, best,
                                         best_pt, ub_max)
            if nxt:
                it_obj = np.array([a[0] for a in nxt])
                it_side = np.array([a[1] for a in nxt])
                it_lo = np.array([a[2] for a in nxt])
                it_hi = np.array([a[3] for a in nxt])
                it_par = np.array([a[4] for a in nxt])
            else:
                it_obj = it_side = np.zeros(0, int)
                it_lo = it_hi = np.zeros((0, m))
                it_par = np.zeros(0, int)
            it_reuse = np.zeros(len(it_obj), dtype=bool)
            if carry is not None:
                it_obj, it_side, it_lo, it_hi, it_par, it_reuse = (
                    np.concatenate([c, a]) for c, a in zip(carry, (it_obj, it_side, it_lo,
                                                                   it_hi, it_par, it_reuse)))
                carry = None
        np.add.at(open_count, (it_obj, it_side), 1)
        unsup_why = ("the orientation error of a spatial robot with a nominal orientation "
                     "other than the identity has no interval enclosure yet")
        return self._result(best, best_pt, ub_max, open_count, boxes_side, reason, rounds,
                            {oi: unsup_why for oi in np.flatnonzero(unsupported)},
                            "step-1 vertices uncertified")

    def _vertex_candidates(self, roots: list[int]):
        """Best proven values L of every side (on the branch) from the step-1 vertex
        solutions: each is proven at its vertex, and it is on the branch if it lies in
        the tube of a root containing the vertex (the roots are linked into one branch
        at the end) or in the step-1 end box of a certified walk."""
        sp, n_obj = self.space, len(self.objs)
        best = np.full((n_obj, 2), -np.inf)
        best_pt: list[list] = [[None, None] for _ in range(n_obj)]
        good_v = np.all(np.isfinite(self.vertex_y), axis=1)
        if not roots:
            good_v &= self.vertex_ok          # no tube: only a certified end box counts
        if not good_v.any():
            return best, best_pt
        gi = np.flatnonzero(good_v)
        pv = sp.values_at_codes(gi)
        _, okp, t = self.prove(self.vertex_y[gi], pv)
        on_branch = self.vertex_ok[gi] & _in_end_box(t, self.vertex_y[gi])
        if roots:
            r_lo, r_hi = self.boxes_of(roots)
            home = np.array([int(np.argmax(np.all((r_lo <= x) & (x <= r_hi), axis=1)))
                             for x in pv])
            has = np.all((r_lo[home] <= pv) & (pv <= r_hi[home]), axis=1)
            rid = np.where(has, np.array(roots)[home], -1)
            on_branch |= has & self.in_tube(rid, t, pv)
        okp &= on_branch
        for oi, obj in enumerate(self.objs):
            val = self.value(obj, t, pv)
            for si, s in enumerate((-1.0, 1.0)):
                lb = np.where(okp, (val * s).lo, -np.inf)
                k = int(np.argmax(lb))
                if lb[k] > best[oi, si]:
                    best[oi, si], best_pt[oi][si] = lb[k], pv[k].tolist()
        return best, best_pt

    def _cover(self) -> tuple[list[int], str]:
        """Partition the parameter box into boxes whose enclosures succeed (the roots,
        shared by every side; no enclosed ancestor, so :meth:`_link_roots` links
        them). A failed box is bisected in its widest dimensions: the full box in up to
        ``ROOT_SPLIT`` of them at once (a failure there usually means that every width
        must shrink, and one split per level would spend an enclosure on every
        intermediate box), later boxes in two. Returns the root ids and '' or the
        reason why the cover is incomplete (budget; a point that cannot be enclosed)."""
        sp = self.space
        lo, hi = sp.lower[None].copy(), sp.upper[None].copy()
        roots: list[int] = []
        first = True
        while len(lo):
            reason = self.over_budget()
            if reason:
                return roots, reason
            # a few enclosure chunks per call: the budget is checked between calls (an
            # enclosure of a 16-dimensional box takes ~15 ms)
            step = ENCLOSURE_CHUNK * ENCLOSURE_THREADS
            blo, bhi, lo, hi = lo[:step], hi[:step], lo[step:], hi[step:]
            eids = self.enclose(blo, bhi, np.full(len(blo), -1))
            roots += [int(e) for e in eids if e >= 0]
            split = []
            for k in np.flatnonzero(eids < 0):
                halves = self._split_widest(blo[k], bhi[k], ROOT_SPLIT if first else 2)
                if len(halves) < 2:
                    return roots, "a parameter point could not be enclosed on the branch"
                split += halves
            first = False
            if split:
                lo = np.concatenate([np.array([a for a, _ in split]), lo])
                hi = np.concatenate([np.array([b for _, b in split]), hi])
        self.cover_boxes = self.boxes
        return roots, ""

    def _bisect_dims(self, lo, hi, dims: list[int]):
        """The 2^len(dims) boxes of bisecting ``[lo, hi]`` in each of ``dims``."""
        boxes = [(lo.copy(), hi.copy())]
        for d in dims:
            boxes = [half for b in boxes for half in self._bisect(b[0], b[1], d)]
        return boxes

    def _face_items(self, roots: list[int], supported: np.ndarray):
        """First work items of every side from the cover: where the side's gradient
        (in q) has the same strict sign in a dimension over **every** root, the side is
        monotone in that dimension over the whole box (the roots cover it and carry one
        continuous branch, checked by :meth:`_link_roots`; on each root the branch is
        differentiable with that sign), so its maximum lies on the face at the
        maximising end. The items are the roots cut by that face, each bounded first
        with its root's enclosure (``reuse``). Returns the item arrays (obj, side, lo,
        hi, parent, reuse)."""
        sp = self.space
        rid = np.array(roots)
        yh, dq = self.hulls(rid)
        r_lo, r_hi = self.boxes_of(rid)
        l0 = IA(*_l0_boxes(sp, r_lo, r_hi))
        is_e = np.array([p.kind == "E" for p in sp.parameters])
        out = [[] for _ in range(6)]
        for oi, obj in enumerate(self.objs):
            if not supported[oi]:
                continue
            g = _objective_gradient(obj, sp, yh, dq, l0, self.ires.weight, self.dof, self.n)
            for si, sgn in enumerate((-1.0, 1.0)):
                gs = g * sgn
                pos, neg = np.all(gs.lo > 0, axis=0), np.all(gs.hi < 0, axis=0)
                fix = pos | neg
                # the maximising end in parameter space (q = 1/E flips the direction)
                end = np.where(np.where(is_e, ~pos, pos), sp.upper, sp.lower)
                f_lo = np.where(fix, end, r_lo)
                f_hi = np.where(fix, end, r_hi)
                keep = np.all((r_lo <= f_lo) & (f_hi <= r_hi), axis=1)
                k = int(keep.sum())
                for arr, val in zip(out, (np.full(k, oi), np.full(k, si), f_lo[keep],
                                          f_hi[keep], rid[keep], np.ones(k, bool))):
                    arr.append(val)
        if not out[0]:
            return None
        return tuple(np.concatenate(a) for a in out)

    def _result(self, best, best_pt, ub_max, open_count, boxes_side, reason, rounds,
                unsupported: dict, no_point: str, extra_stats: dict | None = None
                ) -> VerificationResult:
        """Per-side certificates from the branch-and-bound state (after linking the
        roots). A side is certified only with no open box, every link proven and a
        proven point of the branch; ``unsupported`` maps objectives to a reason."""
        for oi, si in self.stuck:
            open_count[oi, si] += 1
            reason = reason or "a parameter point could not be proven on the branch"
        link_msg = self._link_roots()
        el = time.perf_counter() - self.t0
        out: dict[str, tuple[SideCertificate, SideCertificate]] = {}
        all_ok = True
        for oi, obj in enumerate(self.objs):
            pair = []
            for si, s in enumerate((-1.0, 1.0)):
                why = ""
                if oi in unsupported:
                    why = unsupported[oi]
                elif open_count[oi, si]:
                    why = reason or "open boxes remain"
                elif link_msg:
                    why = link_msg
                elif not np.isfinite(best[oi, si]):
                    why = f"no point of the branch was proven ({no_point})"
                cert = not why
                bound = np.nan
                if not open_count[oi, si] and oi not in unsupported:
                    bound = float(s * ub_max[oi, si])
                if cert:
                    # the returned bound contains the best proven value by construction
                    bound = float(s * max(ub_max[oi, si], best[oi, si]))
                pair.append(SideCertificate(obj.name, "min" if s < 0 else "max", cert, bound,
                                            float(s * best[oi, si]), best_pt[oi][si],
                                            int(boxes_side[oi, si]), el, why))
                all_ok &= cert
            out[obj.name] = (pair[0], pair[1])
        msg = "all sides certified" if all_ok else "some sides not certified"
        # the budget (or a stuck point) first: with an incomplete cover the roots need
        # not reach the start of the branch, and that link failure is only a consequence
        why_all = "; ".join(w for w in (reason, link_msg) if w)
        if why_all:
            msg += f": {why_all}"
        stats = {"boxes": self.boxes, "enclosures": len(self.store.encs),
                 "rounds": rounds, "roots": int(sum(1 for i, p in enumerate(self.store.parent)
                                                    if p < 0 and self.store.ok[i])),
                 "link_pairs": getattr(self, "link_pairs", 0),
                 "cover_boxes": self.cover_boxes}
        stats.update(extra_stats or {})
        return VerificationResult(bool(all_ok), msg, out, stats, el)

    def _split_widest(self, lo, hi, dims: int = 2, scale: np.ndarray | None = None):
        """Bisect the (up to ``dims``) widest dimensions relative to ``scale`` (default:
        the parameter ranges) at once: a box whose enclosure failed is usually far too
        wide, and one split per level would spend an enclosure attempt on every
        intermediate box. A point gives itself back (one box)."""
        sp = self.space
        scale = (sp.upper - sp.lower) if scale is None else scale
        rel = (hi - lo) / np.maximum(scale, 1e-300)
        order = [int(d) for d in np.argsort(-rel)[:dims] if rel[d] > 0.5 * rel.max()]
        return self._bisect_dims(lo, hi, order)

    def _bisect(self, lo, hi, dim):
        sp = self.space
        if dim is None:
            rel = (hi - lo) / (sp.upper - sp.lower)
            dim = int(np.argmax(rel))
        mid = 0.5 * (lo[dim] + hi[dim])
        a_hi, b_lo = hi.copy(), lo.copy()
        a_hi[dim] = mid
        b_lo[dim] = mid
        return [(lo.copy(), a_hi), (b_lo, hi.copy())]

    def _bound_items(self, okk, eids, it_obj, it_side, it_lo, it_hi, best, best_pt,
                     ub_max) -> list:
        sp, m = self.space, self.space.m
        dof, n = self.dof, self.n
        sides = np.array([-1.0, 1.0])
        is_e = np.array([p.kind == "E" for p in sp.parameters])
        k_n = len(okk)
        # gradients over the enclosures, one batched evaluation per objective
        yh, dyh = self.hulls(eids[okk])
        l0_lo, l0_hi = _l0_boxes(sp, it_lo[okk], it_hi[okk])
        g_lo = np.empty((k_n, m))
        g_hi = np.empty((k_n, m))
        objs_k = it_obj[okk]
        sign_k = sides[it_side[okk]]
        for oi in np.unique(objs_k):
            sel = np.flatnonzero(objs_k == oi)
            g = _objective_gradient(self.objs[oi], sp, yh[sel], dyh[sel],
                                    IA(l0_lo[sel], l0_hi[sel]),
                                    self.ires.weight, dof, n) * sign_k[sel][:, None]
            g_lo[sel], g_hi[sel] = g.lo, g.hi                 # (K, m) in q, side-signed
        pos, neg = g_lo > 0, g_hi < 0
        # the maximising end of each fixed dimension, in parameter space (q = 1/E flips)
        up_q = pos
        up_p = np.where(is_e, ~up_q, up_q)
        lo, hi = it_lo[okk], it_hi[okk]
        fixed = (pos | neg) | (lo == hi)
        qb = q_box(sp, lo, hi)
        pe = box_centres(sp, lo, hi)
        pe = np.where(pos | neg, np.where(up_p, hi, lo), pe)
        pe = np.clip(pe, lo, hi)
        qe = q_box(sp, pe, pe)
        dist = np.maximum(round_up(qb.hi - qe.lo), round_up(qe.hi - qb.lo))
        mag = np.maximum(np.abs(g_lo), np.abs(g_hi))
        slack = np.where(fixed, 0.0, round_up(mag * dist))
        slack_sum = round_up(np.sum(slack, axis=1) * (1.0 + 4.0 * m * 2.0 ** -52))
        guess = self.predict(eids[okk], pe)
        ye, okp, t = self.prove(guess, pe)
        linked = okp & self.in_tube(eids[okk], t, pe)
        self.boxes += k_n
        # objective values at the proven points and on the hulls, batched per objective
        spatial_rot = np.array([self.objs[o].kind == "pose" and dof == 6
                                and self.objs[o].index >= 3 for o in objs_k])
        if spatial_rot.any():
            # the mean-value bound needs error = r on the whole box
            big = ~(_rotation_magnitude(yh) < 3.0)
            linked &= ~(spatial_rot & big)
        pv_lo, pv_hi = np.empty(k_n), np.empty(k_n)
        hv_hi = np.empty(k_n)
        for oi in np.unique(objs_k):
            sel = np.flatnonzero(objs_k == oi)
            obj = self.objs[oi]
            v = self.value(obj, t[sel], pe[sel]) * sign_k[sel]
            pv_lo[sel], pv_hi[sel] = v.lo, v.hi
            vh = _objective_value(obj, yh[sel],
                                  IA(l0_lo[sel], l0_hi[sel]), self.ires.weight,
                                  self.nominal, dof, n) * sign_k[sel]
            hv_hi[sel] = vh.hi
        ub_pt = round_up(pv_hi + slack_sum)
        out = []
        improved = []
        for j, k in enumerate(okk):
            oi, si = it_obj[k], it_side[k]
            if linked[j]:
                v_lo = float(pv_lo[j])
                ub = min(float(ub_pt[j]), float(hv_hi[j]))
                if v_lo > best[oi, si]:
                    if v_lo > best[oi, si] + 0.5 * self.alpha and not fixed[j].all():
                        improved.append((j, k))
                    best[oi, si], best_pt[oi][si] = v_lo, pe[j].tolist()
            else:
                # no proven point: the hull of the enclosure bounds the box
                ub = float(hv_hi[j])
            for a, b in self._close_or_split(oi, si, ub, bool(linked[j]), fixed[j], pos[j] | neg[j],
                                             lo[j], hi[j], pe[j], slack[j], best, ub_max,
                                             sp.upper - sp.lower):
                out.append((oi, si, a, b, eids[k]))
        if improved:
            self._refine(improved, okk, eids, it_obj, it_side, lo, hi, ye, best, best_pt)
        return out

    def _close_or_split(self, oi, si, ub, linked, fixed, mono, lo, hi, pe, slack, best,
                        ub_max, scale) -> list:
        """Close a box (its bound is exact, or within alpha of the best proven value;
        ``ub_max`` records it) or return its two children: dimensions of constant
        gradient sign (``mono``) collapse to the face at ``pe``, and the free dimension
        contributing most to the bound (``slack``) is bisected. A parameter point that
        could not be bounded stays open (``stuck``), never dropped."""
        if (fixed.all() and linked) or ub <= float(round_down(best[oi, si] + self.alpha)):
            ub_max[oi, si] = max(ub_max[oi, si], ub)
            return []
        if np.all(lo == hi):
            self.stuck.append((oi, si))
            return []
        clo, chi = lo.copy(), hi.copy()
        clo[mono] = pe[mono]
        chi[mono] = pe[mono]
        free = ~fixed if (~fixed).any() else lo < hi
        contrib = np.where(free, slack if slack.any() else (hi - lo), -1.0)
        if not np.any(contrib > 0):
            contrib = np.where(free, (hi - lo) / np.maximum(scale, 1e-300), -1.0)
        return self._bisect(clo, chi, int(np.argmax(contrib)))

    def _refine(self, improved, okk, eids, it_obj, it_side, lo, hi, ye, best, best_pt):
        """Projected gradient ascent along the branch inside the boxes, then proofs."""
        sp = self.space
        sides = np.array([-1.0, 1.0])
        js = np.array([j for j, _ in improved])
        ks = np.array([k for _, k in improved])
        p = box_centres(sp, lo[js], hi[js])
        y = ye[js].copy()
        blo, bhi = lo[js], hi[js]
        step = 0.25 * (bhi - blo)
        fval = self._float_objective(ks, it_obj, it_side, y, p)
        for _ in range(25):
            grad = self._float_gradient(ks, it_obj, it_side, y, p)     # d(s f)/dp
            direction = np.sign(grad) * step
            p_new = np.clip(p + direction, blo, bhi)
            y_new, conv, _ = newton_batch(self.res, sp, y.copy(), p_new, 1e-12, 20)
            f_new = self._float_objective(ks, it_obj, it_side, y_new, p_new)
            better = conv & (f_new > fval)
            p[better], y[better], fval[better] = p_new[better], y_new[better], f_new[better]
            step = np.where(better[:, None], step, 0.5 * step)
        _, okp, t = self.prove(y, p)
        linked = okp & self.in_tube(eids[okk][js], t, p)
        for r, k in enumerate(ks):
            if not linked[r]:
                continue
            oi, si = it_obj[k], it_side[k]
            v = self.value(self.objs[oi], t[r:r + 1], p[r:r + 1]) * sides[si]
            if float(v.lo[0]) > best[oi, si]:
                best[oi, si], best_pt[oi][si] = float(v.lo[0]), p[r].tolist()

    def _float_objective(self, ks, it_obj, it_side, y, p):
        sp = self.space
        l0, _ = sp.cable_parameters(p)
        out = np.empty(len(ks))
        w = np.array([c.linear_density for c in self.robot.cables]) * self.robot.gravity
        for r, k in enumerate(ks):
            obj = self.objs[it_obj[k]]
            s = -1.0 if it_side[k] == 0 else 1.0
            if obj.kind == "pose":
                v = y[r, obj.index] - self.nominal[obj.index]
            else:
                fx = y[r, self.dof + obj.index]
                fz = y[r, self.dof + self.n + obj.index]
                if obj.kind == "winch":
                    fz = fz - w[obj.index] * l0[r, obj.index]
                v = np.hypot(fx, fz)
            out[r] = s * v
        return out

    def _float_gradient(self, ks, it_obj, it_side, y, p):
        """d(s f)/dp by central differences of the float branch (direction only)."""
        sp = self.space
        m = sp.m
        g = np.zeros((len(ks), m))
        h = 1e-6 * (sp.upper - sp.lower)
        for j in range(m):
            pp, pm = p.copy(), p.copy()
            pp[:, j] += h[j]
            pm[:, j] -= h[j]
            yp, _, _ = newton_batch(self.res, sp, y.copy(), pp, 1e-12, 20)
            ym, _, _ = newton_batch(self.res, sp, y.copy(), pm, 1e-12, 20)
            g[:, j] = (self._float_objective(ks, it_obj, it_side, yp, pp)
                       - self._float_objective(ks, it_obj, it_side, ym, pm)) / (2 * h[j])
        return g

    def _start_point(self):
        """The parameter point (m,) where the branch starts, a proven enclosure (1, N)
        of its solution there, whether that proof holds, and a description: the
        nominal solution at the nominal parameters when given (and inside the box),
        else the step-1 solution at the vertex "all +1" (inside the walk's proven end
        box)."""
        sp = self.space
        if self.nominal_y is not None:
            p0 = sp.nominal_vector()
            if np.all((sp.lower <= p0) & (p0 <= sp.upper)):
                _, okp, t = self.prove(self.nominal_y[None], p0[None])
                return p0, t, bool(okp[0]), "the nominal solution at the nominal parameters"
        top = sp.upper
        _, okp, t = self.prove(self.vertex_y[-1][None], top[None])
        okp &= _in_end_box(t, self.vertex_y[-1][None])
        ok = bool(okp[0] and self.vertex_ok[-1])
        return top, t, ok, "the step-1 solution at the vertex 'all +1'"

    def _link_roots(self) -> str:
        """Link the root enclosures (no enclosed ancestor) to each other and to the
        start of the branch (:meth:`_start_point`); '' on success, else the reason."""
        st = self.store
        roots = [i for i, p in enumerate(st.parent) if p < 0 and st.ok[i]]
        if not roots:
            return ""
        lo, hi = self.boxes_of(roots)
        r = len(roots)
        # start: the root containing the start point of the branch
        top, t, okp, what = self._start_point()
        start = [k for k in range(r) if np.all(lo[k] <= top) and np.all(top <= hi[k])]
        if not start or not okp:
            return f"the enclosures could not be linked to {what}"
        s0 = start[0]
        if not self.in_tube(np.array([roots[s0]]), t, top[None])[0]:
            return f"{what} is not in its enclosure"
        # every pair of root boxes that intersect (closed boxes: faces, edges, corners)
        # must carry the same solution at a common point; then the sections agree on
        # the whole (convex) intersection, and together they form one continuous
        # branch over the parameter box through the start (a spanning tree
        # alone would leave non-tree neighbours free to follow different branches)
        inter_lo = np.maximum(lo[:, None, :], lo[None, :, :])
        inter_hi = np.minimum(hi[:, None, :], hi[None, :, :])
        adj = np.triu(np.all(inter_lo <= inter_hi, axis=-1), k=1)
        ea, eb = np.nonzero(adj)
        rid = np.array(roots)
        # the common point of a pair: the point of its intersection nearest to the
        # centre of the parameter box (any common point serves); boxes of one
        # bisection share their corners, so most pairs share a point, and each
        # distinct point is solved and proven once (``prove``)
        hub = 0.5 * (self.space.lower + self.space.upper)
        pts = np.clip(hub, inter_lo[ea, eb], inter_hi[ea, eb])
        # each distinct point is proven once, and each (root, point) containment is
        # checked once (the roots of one bisection all share the hub)
        upts, first, p_of = np.unique(pts, axis=0, return_index=True, return_inverse=True)
        p_of = p_of.reshape(-1)
        _, okp, t = self.prove(self.predict(rid[ea[first]], upts), upts)
        # (root, point) of both ends of every pair: rows [0, P) side a, [P, 2P) side b
        pairs = np.concatenate([np.stack([ea, p_of], 1), np.stack([eb, p_of], 1)])
        checks, which = np.unique(pairs, axis=0, return_inverse=True)
        inside = np.empty(len(checks), dtype=bool)
        for c0 in range(0, len(checks), 4096):
            root, pt = checks[c0:c0 + 4096, 0], checks[c0:c0 + 4096, 1]
            inside[c0:c0 + 4096] = okp[pt] & self.in_tube(rid[root], t[pt], upts[pt])
        which = which.reshape(-1)
        bad_pairs = int((~(inside[which[:len(ea)]] & inside[which[len(ea):]])).sum())
        self.link_pairs = len(ea)
        if bad_pairs:
            return (f"{bad_pairs} of {len(ea)} pairs of neighbouring enclosures could not be "
                    "proven to follow the same solution branch")
        # connected: every root reachable from the start through intersecting boxes
        reached = np.zeros(r, dtype=bool)
        reached[s0] = True
        sym = adj | adj.T
        frontier = np.array([s0])
        while frontier.size:
            nxt = np.flatnonzero(sym[frontier].any(axis=0) & ~reached)
            reached[nxt] = True
            frontier = nxt
        if not reached.all():
            return (f"{int((~reached).sum())} of {r} root enclosures are not connected to "
                    "the branch of the nominal solution")
        return ""


def _in_end_box(t: IA, y_walk: np.ndarray) -> np.ndarray:
    """The proven boxes ``t`` lie in the step-1 end boxes around ``y_walk`` (in which
    the certified walk proved its solution unique): then they hold that solution."""
    r = END_RADIUS * (1.0 + np.abs(y_walk)) * (1.0 - 1e-6)
    return np.all((t.lo >= y_walk - r) & (t.hi <= y_walk + r), axis=1)


def _l0_boxes(space: ParameterSpace, lo: np.ndarray, hi: np.ndarray):
    """Rest-length boxes (K, n) (m) of parameter boxes (K, m)."""
    l0_lo, _ = space.cable_parameters(lo)
    l0_hi, _ = space.cable_parameters(hi)
    return np.minimum(l0_lo, l0_hi), np.maximum(l0_lo, l0_hi)


def verify_extrema(space: ParameterSpace, nominal_pose: np.ndarray, vertex_y: np.ndarray,
                   vertex_ok: np.ndarray, alpha: float, budget: Budget | None = None,
                   objectives: list[Objective] | None = None,
                   nominal_y: np.ndarray | None = None) -> VerificationResult:
    """Verify every objective's min and max over the parameter box of ``space``.

    ``vertex_y`` (2^m, N): step-1 solutions at the vertices (integer code order; NaN
    rows where a code was not solved), ``vertex_ok`` (2^m,): reached by a certified
    continuation. ``alpha`` (units of each objective: m, rad, N) the accuracy.
    ``nominal_pose`` the reference of the pose errors. ``nominal_y`` (N,), the nominal
    solution at the nominal parameters ``space.nominal_vector()``: when given, the
    branch is the one through it and the step-1 continuation need not be certified
    (a vertex solution counts as a proven value when it lies in a root's tube);
    otherwise the branch starts at the certified step-1 solution of the vertex
    "all +1".
    """
    if not (np.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha must be a positive number, got {alpha!r}")
    ver = _Verifier(space, nominal_pose, np.asarray(vertex_y, float),
                    np.asarray(vertex_ok, bool), alpha, budget or Budget(),
                    objectives or objectives_for(space.robot), nominal_y)
    return ver.run()

"""Step 2: verification of the extrema to accuracy alpha (docs/method.md §8).

For every objective (:mod:`.objectives`: pose errors in m and rad, tensions in N) and
side, a branch-and-bound over the parameter box (Pa, m) proves ``max_P f <= U`` with
``U - max_P f <= alpha``, or reports the side as not certified with the reason.
Inputs: the parameter space, the step-1 vertex solutions and the nominal solution;
output: a :class:`VerificationResult` of :class:`SideCertificate` objects. The cover
and the enclosures are in :mod:`.paving` (§8.2, §8.4), the loop with its budgets
(§8.3, §8.5) in :mod:`.branch_and_bound`; :class:`ExtremaVerifier` defines its hooks.
"""

from __future__ import annotations

import numpy as np

from ..certify.interval import IntervalArray as IA
from ..certify.parameter_boxes import box_centres
from ..model.parameters import ParameterSpace
from .ascent import GradientAscent
from .branch_and_bound import (
    CHUNK,
    OUT_OF_MEMORY,
    BranchAndBound,
    Budget,
    MeanValueBound,
    SideCertificate,
    VerificationResult,
    VerificationStats,
)
from .continuation import continue_batch
from .objectives import (
    Objective,
    objective_gradient,
    objective_value,
    objectives_for,
    rest_length_boxes,
    rotation_magnitude,
)
from .paving import WorkItems
from .start import face_items, in_end_box, vertex_candidates

__all__ = ["Objective", "SideCertificate", "VerificationResult", "VerificationStats",
           "verify_extrema", "objectives_for", "Budget", "BranchAndBound", "ExtremaVerifier",
           "MeanValueBound", "CHUNK", "OUT_OF_MEMORY"]


class ExtremaVerifier(BranchAndBound):
    """Step 2 over the parameter box of ``space``: the cover, the step-1 vertex
    solutions as the first candidates, the faces of global monotonicity as the first
    items, and gradient ascent where a box shows a value above the best (§8.3).
    """

    no_point_reason = "step-1 vertices uncertified"

    def __init__(self, space: ParameterSpace, nominal_pose: np.ndarray,
                 vertex_y: np.ndarray, vertex_ok: np.ndarray, alpha: float,
                 budget: Budget, objectives: list[Objective],
                 nominal_y: np.ndarray | None = None,
                 vertex_codes: np.ndarray | None = None):
        super().__init__(space, space, nominal_pose, alpha, budget, objectives)
        self.nominal_y = None if nominal_y is None else np.asarray(nominal_y, float)
        self.vertex_y = vertex_y
        self.vertex_ok = vertex_ok
        self.vertex_codes = (np.arange(len(vertex_y), dtype=np.int64) if vertex_codes is None
                             else np.asarray(vertex_codes, dtype=np.int64))
        self.vertex_row = {int(c): k for k, c in enumerate(self.vertex_codes)}
        self.full_row = self.vertex_row.get((1 << space.m) - 1)
        rot_nominal = (not self.robot.planar) and bool(np.any(self.nominal[3:6] != 0.0))
        self.unsupported_mask = np.array([o.kind == "pose" and rot_nominal and o.index >= 3
                                          for o in self.objs], dtype=bool)
        self.ascent = GradientAscent(self.res, space, self.objs, self.nominal)

    def roots_partition(self) -> bool:
        """The roots are the cover, a partition of the box once it is complete."""
        return self.paving.cover_boxes > 0

    def value(self, obj: Objective, t: IA, p: np.ndarray) -> IA:
        """Enclosure (B,) of ``obj`` at the proven solutions ``t`` (B, N) at points p."""
        l0 = IA(self.space.cable_parameters(p)[0])
        return objective_value(obj, t, l0, self.ires.weight, self.nominal, self.dof, self.n)

    # -- hooks -----------------------------------------------------------------------
    def unsupported(self) -> dict[int, str]:
        """The orientation error with a rotated nominal orientation (no enclosure yet)."""
        why = ("the orientation error of a spatial robot with a nominal orientation "
               "other than the identity has no interval enclosure yet")
        return {int(oi): why for oi in np.flatnonzero(self.unsupported_mask)}

    def root_guess(self, p: np.ndarray) -> np.ndarray:
        """The branch through the nominal solution followed to each p (K, m) by the
        float continuation from the nominal parameters (stiff cables move far between a
        vertex and a box centre); where it fails or without a nominal solution, the
        step-1 solution at the vertex nearest to p (else at "all +1").
        """
        sp = self.space
        p = np.atleast_2d(p)
        mid = 0.5 * (sp.lower + sp.upper)
        out = np.empty((len(p), self.vertex_y.shape[1]))
        nan = np.full(self.vertex_y.shape[1], np.nan)
        top = nan if self.full_row is None else self.vertex_y[self.full_row]
        for k, pk in enumerate(p):
            code = int(sum(1 << j for j in range(sp.m) if pk[j] >= mid[j]))
            row = self.vertex_row.get(code)
            y = nan if row is None else self.vertex_y[row]
            if not np.all(np.isfinite(y)):
                y = top if self.nominal_y is None else self.nominal_y
            out[k] = y
        if self.nominal_y is not None:
            cr = continue_batch(self.res, sp, np.repeat(self.nominal_y[None], len(p), 0),
                                sp.nominal_vector(), p, None,
                                deadline=self.clock0 + self.budget.max_time)
            ok = cr.success & np.all(np.isfinite(cr.y), axis=1)
            out[ok] = cr.y[ok]
        return out

    def start_point(self) -> tuple[np.ndarray, IA, bool, str]:
        """The nominal solution at the nominal parameters when given (and inside the
        box), else the step-1 solution at the vertex "all +1" (inside the walk's proven
        end box).
        """
        sp = self.space
        if self.nominal_y is not None:
            p0 = sp.nominal_vector()
            if np.all((sp.lower <= p0) & (p0 <= sp.upper)):
                _, okp, t = self.paving.prove(self.nominal_y[None], p0[None])
                return p0, t, bool(okp[0]), "the nominal solution at the nominal parameters"
        top = sp.upper
        if self.full_row is None:
            return top, IA(np.full((1, self.vertex_y.shape[1]), -np.inf),
                           np.full((1, self.vertex_y.shape[1]), np.inf)), False, \
                "the step-1 solution at the vertex 'all +1' (not solved)"
        y_top = self.vertex_y[self.full_row][None]
        _, okp, t = self.paving.prove(y_top, top[None])
        okp &= in_end_box(t, y_top)
        ok = bool(okp[0] and self.vertex_ok[self.full_row])
        return top, t, ok, "the step-1 solution at the vertex 'all +1'"

    def initial_items(self) -> tuple[WorkItems, str]:
        """The cover (roots shared by every side), the vertex candidates, then per side
        the roots cut by the faces of global monotonicity.
        """
        roots, reason = self.paving.cover(self.over_budget, self.time_left)
        self.best, self.best_pt = vertex_candidates(self.paving, self.objs, self.value,
                                                    self.vertex_y, self.vertex_ok, roots,
                                                    self.vertex_codes)
        if reason:
            # the cover is incomplete: every supported side stays open with the reason
            self.open_count[np.flatnonzero(~self.unsupported_mask), :] += 1
            return WorkItems.empty(self.space.m), reason
        return face_items(self.paving, self.objs, roots, ~self.unsupported_mask), ""

    def enclose_items(self, items: WorkItems) -> np.ndarray:
        """One enclosure per item (the parent's where ``reuse``)."""
        return self.paving.enclose(items.lo, items.hi, items.parent[:, 0], items.reuse)[:, None]

    def bound_items(self, items: WorkItems, eids: np.ndarray) -> WorkItems:
        """The mean-value bound at the point e proven inside the box's enclosure, or the
        hull of the enclosure; then close or split, and refine improved candidates.
        """
        sp, m = self.space, self.space.m
        dof, n = self.dof, self.n
        sides = np.array([-1.0, 1.0])
        enc = eids[:, 0]
        yh, dyh = self.paving.hulls(enc)
        l0_lo, l0_hi = rest_length_boxes(sp, items.lo, items.hi)
        # the bound over the hull of each enclosure first (no point proof): a box whose
        # hull bound lies below the best proven value holds nothing above it and closes
        # without changing the side's bound (closing every box within alpha of the best
        # this way would be valid too, but would loosen the reported bounds by up to
        # alpha where the proof's mean-value bound is tighter)
        hv_hi = self._hull_bounds(items, yh, l0_lo, l0_hi)
        done = hv_hi <= self.best[items.obj, items.side]
        if done.any():
            for j in np.flatnonzero(done):
                oi, si = items.obj[j], items.side[j]
                self.ub_max[oi, si] = max(self.ub_max[oi, si], float(hv_hi[j]))
            self.bounded += int(done.sum())
            keep = ~done
            if not keep.any():
                return WorkItems.empty(self.item_space.m, self.links)
            items, eids, enc = items.select(keep), eids[keep], enc[keep]
            yh, dyh = yh[keep], dyh[keep]
            l0_lo, l0_hi, hv_hi = l0_lo[keep], l0_hi[keep], hv_hi[keep]
        k_n = len(items)
        # gradients over the enclosures, one batched evaluation per objective
        g_lo = np.empty((k_n, m))
        g_hi = np.empty((k_n, m))
        objs_k = items.obj
        sign_k = sides[items.side]
        for oi in np.unique(objs_k):
            sel = np.flatnonzero(objs_k == oi)
            g = objective_gradient(self.objs[oi], sp, yh[sel], dyh[sel],
                                   IA(l0_lo[sel], l0_hi[sel]),
                                   self.ires.weight, dof, n) * sign_k[sel][:, None]
            g_lo[sel], g_hi[sel] = g.lo, g.hi                 # (K, m) in q, side-signed
        mvb = self.mean_value_bound(g_lo, g_hi, items.lo, items.hi)
        pe = mvb.point
        guess = self.paving.predict(enc, pe)
        ye, okp, t = self.paving.prove(guess, pe)
        linked = okp & self.paving.in_tube(enc, t, pe)
        self.bounded += k_n
        # objective values at the proven points and on the hulls, batched per objective
        spatial_rot = np.array([self.objs[o].kind == "pose" and dof == 6
                                and self.objs[o].index >= 3 for o in objs_k])
        if spatial_rot.any():
            # the mean-value bound needs error = r on the whole box
            big = ~(rotation_magnitude(yh) < 3.0)
            linked &= ~(spatial_rot & big)
        pv_lo, pv_hi = np.empty(k_n), np.empty(k_n)
        for oi in np.unique(objs_k):
            sel = np.flatnonzero(objs_k == oi)
            v = self.value(self.objs[oi], t[sel], pe[sel]) * sign_k[sel]
            pv_lo[sel], pv_hi[sel] = v.lo, v.hi
        out, improved = self.settle(items, eids, mvb, linked, pv_lo, pv_hi, hv_hi)
        if improved:
            self.refine(np.array(improved), items, enc, ye)
        return out

    def _hull_bounds(self, items: WorkItems, yh: IA, l0_lo: np.ndarray,
                     l0_hi: np.ndarray) -> np.ndarray:
        """Side-signed upper bounds (K,) of each item's objective over the hull ``yh``
        of its enclosure (rest lengths in ``[l0_lo, l0_hi]``), batched per objective.
        """
        sides = np.array([-1.0, 1.0])
        out = np.empty(len(items))
        for oi in np.unique(items.obj):
            sel = np.flatnonzero(items.obj == oi)
            vh = objective_value(self.objs[oi], yh[sel], IA(l0_lo[sel], l0_hi[sel]),
                                 self.ires.weight, self.nominal, self.dof, self.n)
            out[sel] = (vh * sides[items.side[sel]]).hi
        return out

    def refine(self, js: np.ndarray, items: WorkItems, enc: np.ndarray,
               ye: np.ndarray) -> None:
        """Gradient ascent (:mod:`.ascent`) inside the boxes of rows ``js`` of ``items``
        (enclosures ``enc``, solutions ``ye`` at the points e), then proofs of the
        points reached; raises ``best``.
        """
        sides = np.array([-1.0, 1.0])
        blo, bhi = items.lo[js], items.hi[js]
        p, y = self.ascent.ascend(items.obj[js], sides[items.side[js]], ye[js].copy(),
                                  box_centres(self.space, blo, bhi), blo, bhi)
        _, okp, t = self.paving.prove(y, p)
        linked = okp & self.paving.in_tube(enc[js], t, p)
        for r in range(len(js)):
            if not linked[r]:
                continue
            oi, si = items.obj[js[r]], items.side[js[r]]
            v = self.value(self.objs[oi], t[r:r + 1], p[r:r + 1]) * sides[si]
            if float(v.lo[0]) > self.best[oi, si]:
                self.best[oi, si], self.best_pt[oi][si] = float(v.lo[0]), p[r].tolist()


def verify_extrema(space: ParameterSpace, nominal_pose: np.ndarray, vertex_y: np.ndarray,
                   vertex_ok: np.ndarray, alpha: float, budget: Budget | None = None,
                   objectives: list[Objective] | None = None,
                   nominal_y: np.ndarray | None = None,
                   vertex_codes: np.ndarray | None = None) -> VerificationResult:
    """Verify every objective's min and max over the parameter box of ``space``.

    ``vertex_y`` (2^m, N): step-1 solutions at the vertices (integer code order; NaN
    rows where a code was not solved), ``vertex_ok`` (2^m,): reached by a certified
    continuation. ``alpha`` (units of each objective: m, rad, N) the accuracy.
    ``nominal_pose`` the reference of the pose errors. ``nominal_y`` (N,), the nominal
    solution at the nominal parameters ``space.nominal_vector()``: when given, the
    branch is the one through it and the step-1 continuation need not be certified
    (a vertex solution counts as a proven value when it lies in a root's tube);
    otherwise the branch starts at the certified step-1 solution of the vertex
    "all +1". ``vertex_codes`` (K,): the codes of the rows of ``vertex_y`` and
    ``vertex_ok`` (a compact table of the visited codes); None: row = code (2^m rows).
    """
    if not (np.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha must be a positive number, got {alpha!r}")
    ver = ExtremaVerifier(space, nominal_pose, np.asarray(vertex_y, float),
                          np.asarray(vertex_ok, bool), alpha, budget or Budget(),
                          objectives or objectives_for(space.robot), nominal_y,
                          vertex_codes)
    return ver.run()

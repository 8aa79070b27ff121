"""Where step 2 over a parameter box starts from step 1 (docs/method.md §8.3, §8.4).

From the step-1 solutions at the vertices of the parameter box (Pa, m) and the cover
of :mod:`.paving`: the first candidates ``L`` of every side (vertex solutions proven
on the branch), the first work items of every side (the roots cut by the faces of
global monotonicity), and the test that a proven box lies in the end box of a
certified step-1 walk.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..certify.interval import IntervalArray as IA
from ..certify.krawczyk import END_RADIUS
from .objectives import Objective, objective_gradient, rest_length_boxes
from .paving import Paving, WorkItems

__all__ = ["in_end_box", "vertex_candidates", "face_items"]

# vertex solutions proven per side: the best few by their float values (a candidate
# only raises the proven lower bound ``best``; the others would not be used)
CANDIDATES_PER_SIDE = 4


def in_end_box(t: IA, y_walk: np.ndarray) -> np.ndarray:
    """The proven boxes ``t`` (K, N) lie in the step-1 end boxes around ``y_walk``
    (K, N) (in which the certified walk proved its solution unique): then they hold
    that solution.
    """
    r = END_RADIUS * (1.0 + np.abs(y_walk)) * (1.0 - 1e-6)
    return np.all((t.lo >= y_walk - r) & (t.hi <= y_walk + r), axis=1)


def vertex_candidates(paving: Paving, objectives: list[Objective],
                      value: Callable[[Objective, IA, np.ndarray], IA],
                      vertex_y: np.ndarray, vertex_ok: np.ndarray, roots: list[int],
                      vertex_codes: np.ndarray | None = None
                      ) -> tuple[np.ndarray, list[list]]:
    """Best proven values ``best`` (n_obj, 2) of ``s f`` (s = -1, +1) on the branch and
    their parameter points ``best_pt`` from the step-1 vertex solutions ``vertex_y``
    (2^m, N) (``vertex_ok``: certified walk): each is proven at its vertex, and it is
    on the branch if it lies in the tube of a root containing the vertex (the roots
    are linked into one branch at the end) or in the step-1 end box of a certified
    walk. ``value(obj, t, p)`` encloses an objective at proven solutions.
    ``vertex_codes`` (K,): the code of each row (None: row = code).

    Only the ``CANDIDATES_PER_SIDE`` best vertices of each side by their float values
    are proven (the point proofs of every visited vertex dominated step 2's start with
    many parameters); when some side then has no proven candidate, all are.
    """
    sp, n_obj = paving.space, len(objectives)
    good_v = np.all(np.isfinite(vertex_y), axis=1)
    if not roots:
        good_v &= vertex_ok          # no tube: only a certified end box counts
    gi = np.flatnonzero(good_v)
    if not gi.size:
        return np.full((n_obj, 2), -np.inf), [[None, None] for _ in range(n_obj)]
    pv = sp.values_at_codes(gi if vertex_codes is None else np.asarray(vertex_codes)[gi])
    if len(gi) > 2 * n_obj * CANDIDATES_PER_SIDE:
        top = _best_vertices(objectives, value, IA(vertex_y[gi]), pv)
        if top.size:
            best, best_pt = _proven_candidates(paving, objectives, value,
                                               vertex_y[gi[top]], vertex_ok[gi[top]],
                                               pv[top], roots)
            if np.all(np.isfinite(best)):
                return best, best_pt
    return _proven_candidates(paving, objectives, value, vertex_y[gi], vertex_ok[gi], pv,
                              roots)


def _best_vertices(objectives: list[Objective], value: Callable[[Objective, IA, np.ndarray], IA],
                   y: IA, pv: np.ndarray) -> np.ndarray:
    """Rows of the ``CANDIDATES_PER_SIDE`` largest float values of ``s f`` per side, at
    the float solutions ``y`` (K, N) (point intervals) and parameters ``pv`` (K, m).
    """
    keep = np.zeros(len(pv), dtype=bool)
    for obj in objectives:
        v = value(obj, y, pv).mid()
        for s in (-1.0, 1.0):
            sv = np.where(np.isfinite(v), s * v, -np.inf)
            keep[np.argsort(-sv, kind="stable")[:CANDIDATES_PER_SIDE]] = True
    return np.flatnonzero(keep)


def _proven_candidates(paving: Paving, objectives: list[Objective],
                       value: Callable[[Objective, IA, np.ndarray], IA], vertex_y: np.ndarray,
                       vertex_ok: np.ndarray, pv: np.ndarray, roots: list[int]
                       ) -> tuple[np.ndarray, list[list]]:
    """``best`` and ``best_pt`` of :func:`vertex_candidates` from the vertex solutions
    ``vertex_y`` (K, N) at the parameters ``pv`` (K, m), all proven.
    """
    n_obj = len(objectives)
    best = np.full((n_obj, 2), -np.inf)
    best_pt: list[list] = [[None, None] for _ in range(n_obj)]
    _, okp, t = paving.prove(vertex_y, pv)
    on_branch = vertex_ok & in_end_box(t, vertex_y)
    if roots:
        r_lo, r_hi = paving.boxes_of(roots)
        home = np.array([int(np.argmax(np.all((r_lo <= x) & (x <= r_hi), axis=1)))
                         for x in pv])
        has = np.all((r_lo[home] <= pv) & (pv <= r_hi[home]), axis=1)
        rid = np.where(has, np.array(roots)[home], -1)
        on_branch |= has & paving.in_tube(rid, t, pv)
    okp &= on_branch
    for oi, obj in enumerate(objectives):
        val = value(obj, t, pv)
        for si, s in enumerate((-1.0, 1.0)):
            lb = np.where(okp, (val * s).lo, -np.inf)
            k = int(np.argmax(lb))
            if lb[k] > best[oi, si]:
                best[oi, si], best_pt[oi][si] = lb[k], pv[k].tolist()
    return best, best_pt


def face_items(paving: Paving, objectives: list[Objective], roots: list[int],
               supported: np.ndarray) -> WorkItems:
    """First work items of every ``supported`` side: where the side's gradient (in q)
    has the same strict sign in a dimension over **every** root, the side is monotone
    in that dimension over the whole box (the roots cover it and carry one continuous
    branch; on each root the branch is differentiable with that sign), so its maximum
    lies on the face at the maximising end. The items are the roots cut by that face,
    each bounded first with its root's enclosure (``reuse``).
    """
    sp = paving.space
    dof, n = sp.robot.dof, sp.robot.n_cables
    rid = np.array(roots)
    yh, dq = paving.hulls(rid)
    r_lo, r_hi = paving.boxes_of(rid)
    l0 = IA(*rest_length_boxes(sp, r_lo, r_hi))
    is_e = np.array([p.kind == "E" for p in sp.parameters])
    parts = []
    for oi, obj in enumerate(objectives):
        if not supported[oi]:
            continue
        g = objective_gradient(obj, sp, yh, dq, l0, paving.ires.weight, dof, n)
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
            parts.append(WorkItems(np.full(k, oi), np.full(k, si), f_lo[keep], f_hi[keep],
                                   rid[keep][:, None], np.ones(k, bool)))
    if not parts:
        return WorkItems.empty(sp.m)
    return WorkItems.concatenate(parts)

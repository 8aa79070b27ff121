"""Step 2: verification of the extrema to accuracy alpha (docs/method.md §8).

For every objective (:mod:`.objectives`: pose errors in m and rad, tensions in N) and
side, a branch-and-bound over the parameter box (Pa, m) proves ``max_P f <= U`` with
``U - max_P f <= alpha``, or reports the side as not certified with the reason.
Inputs: the parameter space, the step-1 vertex solutions and the nominal solution;
output: a :class:`VerificationResult` of :class:`SideCertificate` objects. The cover
and the enclosures are in :mod:`.paving` (§8.2, §8.4); :class:`BranchAndBound` is the
loop of §8.3 with the budgets of §8.5, and its public hooks let the verifier of boxes
of rest lengths (:mod:`.length_box`, §9) reuse it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..certify.interval import IntervalArray as IA
from ..certify.interval import round_down, round_up
from ..certify.interval_residual import IntervalResidual
from ..certify.parameter_boxes import box_centres, q_box
from ..kinematics.residual import Residual
from ..model import defaults
from ..model.parameters import ParameterSpace
from ..model.resources import peak_mib, resident_mib
from .ascent import GradientAscent
from .continuation import continue_batch
from .objectives import (
    Objective,
    objective_gradient,
    objective_value,
    objectives_for,
    rest_length_boxes,
    rotation_magnitude,
)
from .paving import LINK_BYTES_PER_PAIR, Paving, WorkItems, bisect, region_text, split_widest
from .start import face_items, in_end_box, vertex_candidates

#: the reason of a verification stopped by an allocation the system refused
OUT_OF_MEMORY = "out of memory: the system refused an allocation"

# work items evaluated per round of the branch-and-bound (bounds the budget overshoot)
CHUNK = 512

__all__ = ["Objective", "SideCertificate", "VerificationResult", "VerificationStats",
           "verify_extrema", "objectives_for", "Budget", "BranchAndBound", "ExtremaVerifier",
           "MeanValueBound", "CHUNK"]


@dataclass
class Budget:
    """Limits of one verification: ``max_boxes`` sub-box evaluations (enclosures and
    bound evaluations), ``max_time`` (s, counted from ``since``) and ``max_memory``
    (MiB the verification may add to the process's resident memory). The budget is
    checked between rounds of at most :data:`CHUNK` items; the linking of the roots at
    the end may run on to :meth:`deadline`.

    ``since``: the ``time.perf_counter()`` instant the time budget counts from; None,
    the start of the verification. :func:`~cdpr_accuracy.analysis.analyze` sets it to
    the start of the analysis, so that ``max_time`` bounds the whole run (nominal
    state, step 1 and step 2), not each step on its own.
    """

    max_boxes: int = defaults.MAX_BOXES
    max_time: float = defaults.MAX_TIME
    max_memory: float = defaults.MAX_MEMORY
    since: float | None = None

    def deadline(self) -> float:
        """The hard time limit (s): ``max_time`` plus 5 % and 0.5 s, for the work that
        must end a run (linking the roots, the result).
        """
        return 1.05 * self.max_time + 0.5


@dataclass
class SideCertificate:
    """Outcome of one side. ``bound``: proven outer bound (upper bound of the max, lower
    bound of the min; NaN when none); ``best``: a value proven to be attained on the
    branch (within rounding), at parameters ``best_point``; ``certified``: ``bound``
    is within ``alpha`` of the true extremum; ``boxes``: sub-boxes evaluated for this
    side; ``time`` (s) since the start of the verification; ``reason`` why not
    certified.
    """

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
        """The JSON form (the field names as keys)."""
        return {"objective": self.objective, "side": self.side, "certified": self.certified,
                "bound": self.bound, "best": self.best, "best_point": self.best_point,
                "boxes": self.boxes, "time": self.time, "reason": self.reason}


@dataclass(frozen=True)
class VerificationStats:
    """Counters of one verification: ``boxes`` sub-box evaluations (enclosures and
    bounds), ``enclosures`` computed, ``rounds`` of the branch-and-bound, ``roots`` of
    the cover, ``link_pairs`` of intersecting roots linked, ``cover_boxes`` spent on
    the cover, ``parameters`` the names of the work items' dimensions (boxes of rest
    lengths only, else None), ``elapsed`` (s) the time of the verification,
    ``memory_mib`` the most resident memory it added to the process (MiB, at the budget
    checks) and ``peak_memory_mib`` the process's peak resident memory (MiB).
    """

    boxes: int = 0
    enclosures: int = 0
    rounds: int = 0
    roots: int = 0
    link_pairs: int = 0
    cover_boxes: int = 0
    parameters: list[str] | None = None
    elapsed: float = 0.0
    memory_mib: float = 0.0
    peak_memory_mib: float = 0.0

    def to_dict(self) -> dict:
        """The counters as a dict (``parameters`` only when set; without ``elapsed``,
        which the report appends).
        """
        d: dict[str, int | float | list[str]] = {
            "boxes": self.boxes, "enclosures": self.enclosures, "rounds": self.rounds,
            "roots": self.roots, "link_pairs": self.link_pairs, "cover_boxes": self.cover_boxes,
            "memory_mib": round(self.memory_mib, 1),
            "peak_memory_mib": round(self.peak_memory_mib, 1)}
        if self.parameters is not None:
            d["parameters"] = list(self.parameters)
        return d


@dataclass
class VerificationResult:
    """Per objective ``name``: ``sides[name] = (min certificate, max certificate)``;
    ``certified``: every side is; ``message`` says why not. ``alpha``: the accuracy
    every certified side really meets: the requested alpha, or more where a side's
    bound lies farther than that from its best proven value (a box closed at a
    parameter point, whose interval value is as wide as the arithmetic makes it);
    ``warning`` says so then.
    """

    certified: bool
    message: str
    sides: dict[str, tuple[SideCertificate, SideCertificate]]
    stats: VerificationStats = field(default_factory=VerificationStats)
    alpha: float = math.nan
    warning: str = ""

    @property
    def elapsed(self) -> float:
        """Time of the verification (s)."""
        return self.stats.elapsed


@dataclass(frozen=True)
class MeanValueBound:
    """First-order terms of boxes (K, m) (docs/method.md §8.3): ``mono`` the dimensions
    where the gradient has a constant sign, ``fixed`` those and the degenerate ones,
    ``point`` e (the maximising end of the monotone dimensions, the centre elsewhere),
    ``slack`` (K, m) the bounds of ``|G_j| max|q_j - e_j|`` (0 where fixed) and
    ``slack_sum`` (K,) their sum, rounded up.
    """

    mono: np.ndarray
    fixed: np.ndarray
    point: np.ndarray
    slack: np.ndarray
    slack_sum: np.ndarray


class BranchAndBound:
    """The branch-and-bound of step 2 over work items in ``item_space`` (docs/method.md
    §8.3), on the enclosures of the branch over ``space`` (a :class:`Paving`).

    :meth:`run` takes at most :data:`CHUNK` items per round, encloses them
    (:meth:`enclose_items`), bisects those whose enclosure failed and bounds the others
    (:meth:`bound_items`, which closes or splits them with :meth:`settle`), until no
    item is open or the budget is spent. A verifier defines the public hooks
    :meth:`initial_items`, :meth:`enclose_items`, :meth:`bound_items`,
    :meth:`start_point` and :meth:`root_guess` (and may change :meth:`unsupported`,
    :meth:`parameter_names`, :attr:`links`, :attr:`new_items_first`,
    :attr:`no_point_reason`). The state of every side (objective ``oi``, side ``si``:
    0 min, 1 max; values of ``s f`` with ``s = -1, +1``): ``best`` (the best value
    proven on the branch) at ``best_pt``, ``ub_max`` (the largest bound of the closed
    boxes), ``open_count``, ``boxes_side``.
    """

    #: enclosures per work item (columns of :attr:`WorkItems.parent`)
    links: int = 1
    #: new items are taken before the remaining ones (else after them)
    new_items_first: bool = False
    #: why no point may have been proven on the branch (in the side's reason)
    no_point_reason: str = ""

    def __init__(self, space: ParameterSpace, item_space: ParameterSpace,
                 nominal_pose: np.ndarray, alpha: float, budget: Budget,
                 objectives: list[Objective]):
        self.space = space
        self.item_space = item_space
        self.robot = space.robot
        self.res = Residual(space.robot)
        self.ires = IntervalResidual(space.robot)
        self.paving = Paving(space, self.res, self.ires, self.root_guess)
        self.nominal = np.asarray(nominal_pose, float)
        self.alpha = float(alpha)
        self.budget = budget
        self.objs = objectives
        self.dof, self.n = self.robot.dof, self.robot.n_cables
        n_obj = len(objectives)
        self.best = np.full((n_obj, 2), -np.inf)
        self.best_pt: list[list] = [[None, None] for _ in range(n_obj)]
        self.ub_max = np.full((n_obj, 2), -np.inf)
        self.open_count = np.zeros((n_obj, 2), dtype=int)
        self.boxes_side = np.zeros((n_obj, 2), dtype=int)
        self.bounded = 0                      # bound evaluations
        self.stuck: list[tuple[int, int]] = []
        self.t0 = time.perf_counter()
        # the time budget's clock: the start of the analysis when the budget says so
        self.clock0 = self.t0 if self.budget.since is None else min(self.budget.since, self.t0)
        self.rss0 = resident_mib()
        self.memory_used = 0.0

    # -- hooks -----------------------------------------------------------------------
    def initial_items(self) -> tuple[WorkItems, str]:
        """The first work items, and '' or the reason why none can be bounded (the
        hook may set the sides' state, e.g. ``best`` and ``open_count``).
        """
        raise NotImplementedError

    def enclose_items(self, items: WorkItems) -> np.ndarray:
        """Enclosure ids (K, :attr:`links`) of the items' boxes (-1: failed)."""
        raise NotImplementedError

    def bound_items(self, items: WorkItems, eids: np.ndarray) -> WorkItems:
        """Bound the enclosed ``items`` (ids ``eids``), update the sides' state and
        return the children of the boxes not closed (:meth:`settle`).
        """
        raise NotImplementedError

    def start_point(self) -> tuple[np.ndarray, IA, bool, str]:
        """The parameter point (m,) of ``space`` where the branch starts, a proven
        enclosure (1, N) of its solution there, whether that proof holds, and a
        description (for the reason of a failed link).
        """
        raise NotImplementedError

    def root_guess(self, p: np.ndarray) -> np.ndarray:
        """Float solutions (K, N) near the branch at ``p`` (K, m), the centres of boxes
        without an enclosed ancestor.
        """
        raise NotImplementedError

    def roots_partition(self) -> bool:
        """True when the roots partition the parameter box of ``space`` (then the
        linking checks the pairs of roots that share a facet only); default False.
        """
        return False

    def unsupported(self) -> dict[int, str]:
        """Objectives (index -> reason) that cannot be verified; none by default."""
        return {}

    def parameter_names(self) -> list[str] | None:
        """Names of the work items' dimensions for the statistics (None: not listed)."""
        return None

    # -- machinery -------------------------------------------------------------------
    @property
    def boxes(self) -> int:
        """Sub-box evaluations so far (enclosures and bound evaluations)."""
        return self.paving.enclosures + self.bounded

    def over_budget(self) -> str:
        """'' while the budget lasts, else the reason."""
        if self.boxes >= self.budget.max_boxes:
            return f"budget exhausted: {self.boxes} boxes (limit {self.budget.max_boxes})"
        return self.over_time(self.budget.max_time) or self.over_memory()

    def over_time(self, limit: float) -> str:
        """'' before ``limit`` seconds since the budget's start (``clock0``), else the
        reason (which names ``max_time``, the budget the limit derives from).
        """
        el = time.perf_counter() - self.clock0
        if el >= limit:
            return f"budget exhausted: {el:.2f} s (limit {self.budget.max_time:g} s)"
        return ""

    def over_memory(self) -> str:
        """'' while the memory added since the start is within ``max_memory``."""
        used = resident_mib() - self.rss0
        self.memory_used = max(self.memory_used, used)
        if used > self.budget.max_memory:
            return (f"budget exhausted: {used:.0f} MiB of memory "
                    f"(limit {self.budget.max_memory:g} MiB)")
        return ""

    def link_pair_budget(self) -> int:
        """Pairs of roots the linking may take within the memory budget left."""
        left = self.budget.max_memory - max(0.0, resident_mib() - self.rss0)
        return max(0, int(left * 2**20 / LINK_BYTES_PER_PAIR))

    def past_deadline(self) -> str:
        """'' before the hard deadline of :meth:`Budget.deadline` and within the memory
        budget, else the reason (for the work that ends a run).
        """
        return self.over_time(self.budget.deadline()) or self.over_memory()

    def run(self) -> VerificationResult:
        """The whole verification: every side's certificate."""
        rounds = 0
        try:
            items, reason = self.initial_items()
            items, reason, rounds = self._rounds(items, reason)
            if reason and len(items):
                reason += self.describe_items(items)
        except MemoryError:
            # an allocation the system refused: every side still open stays open
            self.open_count[:, :] += 1
            items, reason = WorkItems.empty(self.item_space.m, self.links), OUT_OF_MEMORY
        np.add.at(self.open_count, (items.obj, items.side), 1)
        return self.result(reason, rounds)

    def _rounds(self, items: WorkItems, reason: str) -> tuple[WorkItems, str, int]:
        """The rounds of :meth:`run` from ``items``: the items left open, the reason
        they are and the number of rounds.
        """
        rounds = 0
        per_item = 0.0                     # seconds per item of the last round
        while len(items):
            reason = self.over_budget()
            if reason:
                break
            rounds += 1
            # at most CHUNK items per round (the budget is checked between rounds), and
            # near the end of max_time only as many as the last round's pace lets end
            # in time (a run that ends well within its budget is not changed)
            size = CHUNK
            left = self.budget.max_time - (time.perf_counter() - self.clock0)
            if per_item * min(CHUNK, len(items)) > left:
                size = max(1, int(left / per_item))
            batch, rest = items.select(slice(None, size)), items.select(slice(size, None))
            t_round = time.perf_counter()
            eids = self.enclose_items(batch)
            np.add.at(self.boxes_side, (batch.obj, batch.side), 1)
            failed = np.any(eids < 0, axis=1)
            parts = [self.split_failed(batch.select(failed))]
            if not failed.all():
                parts.append(self.bound_items(batch.select(~failed), eids[~failed]))
            new = WorkItems.concatenate(parts)
            items = WorkItems.concatenate([new, rest] if self.new_items_first else [rest, new])
            per_item = (time.perf_counter() - t_round) / len(batch)
        return items, reason, rounds

    def describe_items(self, items: WorkItems) -> str:
        """Where the work stopped, for the reason of a run ended by its budget: how many
        boxes are still open on how many sides, and where they lie (:func:`region_text`
        in :attr:`item_space`).
        """
        sides = sorted({(int(o), int(si)) for o, si in zip(items.obj, items.side,
                                                            strict=True)})
        names = [f"{self.objs[o].name} {'min' if si == 0 else 'max'}" for o, si in sides]
        return (f"; {len(items)} boxes open on {len(sides)} side(s) ("
                + ", ".join(names[:4]) + (", ..." if len(names) > 4 else "")
                + f"), {region_text(self.item_space, items.lo, items.hi)}")

    def split_failed(self, items: WorkItems) -> WorkItems:
        """Items whose enclosure failed, bisected in their two widest dimensions (the
        parent stays the nearest enclosed ancestor); a point stays open (``stuck``).
        """
        scale = self.item_space.upper - self.item_space.lower
        obj, side, lo, hi, par = [], [], [], [], []
        for k in range(len(items)):
            halves = split_widest(items.lo[k], items.hi[k], scale, 2)
            if len(halves) < 2:                  # a point whose enclosure failed
                self.stuck.append((items.obj[k], items.side[k]))
                continue
            for clo, chi in halves:
                obj.append(items.obj[k])
                side.append(items.side[k])
                lo.append(clo)
                hi.append(chi)
                par.append(items.parent[k])
        return WorkItems.build(obj, side, lo, hi, par, self.item_space.m, self.links)

    def mean_value_bound(self, g_lo: np.ndarray, g_hi: np.ndarray, lo: np.ndarray,
                         hi: np.ndarray) -> MeanValueBound:
        """The first-order terms of boxes ``[lo, hi]`` (K, m) of ``item_space`` with the
        side-signed gradient enclosure ``[g_lo, g_hi]`` (K, m) in q.
        """
        isp = self.item_space
        m = isp.m
        pos, neg = g_lo > 0, g_hi < 0
        is_e = np.array([p.kind == "E" for p in isp.parameters])
        # the maximising end of each fixed dimension, in parameter space (q = 1/E flips)
        up_p = np.where(is_e, ~pos, pos)
        fixed = (pos | neg) | (lo == hi)
        qb = q_box(isp, lo, hi)
        pe = box_centres(isp, lo, hi)
        pe = np.where(pos | neg, np.where(up_p, hi, lo), pe)
        pe = np.clip(pe, lo, hi)
        qe = q_box(isp, pe, pe)
        dist = np.maximum(round_up(qb.hi - qe.lo), round_up(qe.hi - qb.lo))
        mag = np.maximum(np.abs(g_lo), np.abs(g_hi))
        slack = np.where(fixed, 0.0, round_up(mag * dist))
        slack_sum = round_up(np.sum(slack, axis=1) * (1.0 + 4.0 * m * 2.0 ** -52))
        return MeanValueBound(pos | neg, fixed, pe, slack, slack_sum)

    def settle(self, items: WorkItems, eids: np.ndarray, mvb: MeanValueBound,
               linked: np.ndarray, pv_lo: np.ndarray, pv_hi: np.ndarray,
               hv_hi: np.ndarray) -> tuple[WorkItems, list[int]]:
        """Close or split bounded items: ``linked`` (K,) the point e is proven on the
        branch, ``[pv_lo, pv_hi]`` the side-signed value there, ``hv_hi`` the upper
        bound over the hull of the enclosure. Raises ``best`` with the proven values;
        returns the children (parents ``eids``) and the rows whose value exceeds the
        former ``best`` by more than alpha/2 in a box not fixed everywhere.
        """
        scale = self.item_space.upper - self.item_space.lower
        ub_pt = round_up(pv_hi + mvb.slack_sum)
        best, best_pt = self.best, self.best_pt
        obj, side, lo, hi, par = [], [], [], [], []
        improved = []
        for j in range(len(items)):
            oi, si = items.obj[j], items.side[j]
            if linked[j]:
                v_lo = float(pv_lo[j])
                ub = min(float(ub_pt[j]), float(hv_hi[j]))
                if v_lo > best[oi, si]:
                    if v_lo > best[oi, si] + 0.5 * self.alpha and not mvb.fixed[j].all():
                        improved.append(j)
                    best[oi, si], best_pt[oi][si] = v_lo, mvb.point[j].tolist()
            else:
                # no proven point: the hull of the enclosure bounds the box
                ub = float(hv_hi[j])
            for a, b in self.close_or_split(oi, si, ub, bool(linked[j]), mvb.fixed[j],
                                            mvb.mono[j], items.lo[j], items.hi[j],
                                            mvb.point[j], mvb.slack[j], scale):
                obj.append(oi)
                side.append(si)
                lo.append(a)
                hi.append(b)
                par.append(eids[j])
        return (WorkItems.build(obj, side, lo, hi, par, self.item_space.m, self.links),
                improved)

    def close_or_split(self, oi: int, si: int, ub: float, linked: bool, fixed: np.ndarray,
                       mono: np.ndarray, lo: np.ndarray, hi: np.ndarray, pe: np.ndarray,
                       slack: np.ndarray, scale: np.ndarray
                       ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Close a box (its bound ``ub`` is exact, or within alpha of the best proven
        value; ``ub_max`` records it) or return its two children: dimensions of
        constant gradient sign (``mono``) collapse to the face at ``pe``, and the free
        dimension contributing most to the bound (``slack``; else the widest relative
        to ``scale``) is bisected. A parameter point that could not be bounded stays
        open (``stuck``), never dropped.
        """
        if (fixed.all() and linked) or ub <= float(round_down(self.best[oi, si] + self.alpha)):
            self.ub_max[oi, si] = max(self.ub_max[oi, si], ub)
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
        return bisect(clo, chi, int(np.argmax(contrib)))

    def result(self, reason: str, rounds: int) -> VerificationResult:
        """Per-side certificates from the state (after linking the roots). A side is
        certified only with no open box, every link proven and a proven point of the
        branch.
        """
        open_count, best, ub_max = self.open_count, self.best, self.ub_max
        for oi, si in self.stuck:
            open_count[oi, si] += 1
            reason = reason or "a parameter point could not be proven on the branch"
        roots = self.paving.roots()
        unsupported = self.unsupported()
        # the links matter only to a side that has no open box: without one (e.g. an
        # incomplete cover) nothing can be certified, and the linking is skipped
        closable = any(not open_count[oi, si] and oi not in unsupported
                       for oi in range(len(self.objs)) for si in (0, 1))
        try:
            link_msg = (self.paving.link_roots(roots, *self.start_point(),
                                               stop=self.past_deadline,
                                               partition=self.roots_partition(),
                                               max_pairs=self.link_pair_budget())
                        if roots and closable else "")
        except MemoryError:
            link_msg = f"{OUT_OF_MEMORY} (linking the enclosures)"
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
                    why = f"no point of the branch was proven ({self.no_point_reason})"
                cert = not why
                bound = np.nan
                if not open_count[oi, si] and oi not in unsupported:
                    bound = float(s * ub_max[oi, si])
                if cert:
                    # the returned bound contains the best proven value by construction
                    bound = float(s * max(ub_max[oi, si], best[oi, si]))
                pair.append(SideCertificate(obj.name, "min" if s < 0 else "max", cert, bound,
                                            float(s * best[oi, si]), self.best_pt[oi][si],
                                            int(self.boxes_side[oi, si]), el, why))
                all_ok &= cert
            out[obj.name] = (pair[0], pair[1])
        # the accuracy really met: |bound - best| of every certified side, rounded up
        gaps = [abs(c.bound - c.best) for pair in out.values() for c in pair if c.certified]
        met = float(round_up(np.array(max(gaps)))) if gaps else self.alpha
        alpha_met, warning = self.alpha, ""
        if met > self.alpha:
            alpha_met = met
            warning = (f"alpha {self.alpha:g} is below what the arithmetic resolves at "
                       f"these magnitudes: the bounds are certified to alpha = {met:.3g}")
        msg = "all sides certified" if all_ok else "some sides not certified"
        # the budget (or a stuck point) first: with an incomplete cover the roots need
        # not reach the start of the branch, and that link failure is only a consequence
        why_all = "; ".join(w for w in (reason, link_msg) if w)
        if why_all:
            msg += f": {why_all}"
        self.over_memory()
        stats = VerificationStats(self.boxes, self.paving.enclosures, rounds,
                                  len(self.paving.roots()), self.paving.link_pairs,
                                  self.paving.cover_boxes, self.parameter_names(), el,
                                  self.memory_used, peak_mib())
        return VerificationResult(bool(all_ok), msg, out, stats, alpha_met, warning)


class ExtremaVerifier(BranchAndBound):
    """Step 2 over the parameter box of ``space``: the cover, the step-1 vertex
    solutions as the first candidates, the faces of global monotonicity as the first
    items, and gradient ascent where a box shows a value above the best (§8.3).
    """

    no_point_reason = "step-1 vertices uncertified"

    def __init__(self, space: ParameterSpace, nominal_pose: np.ndarray,
                 vertex_y: np.ndarray, vertex_ok: np.ndarray, alpha: float,
                 budget: Budget, objectives: list[Objective],
                 nominal_y: np.ndarray | None = None):
        super().__init__(space, space, nominal_pose, alpha, budget, objectives)
        self.nominal_y = None if nominal_y is None else np.asarray(nominal_y, float)
        self.vertex_y = vertex_y
        self.vertex_ok = vertex_ok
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
        for k, pk in enumerate(p):
            code = int(sum(1 << j for j in range(sp.m) if pk[j] >= mid[j]))
            y = self.vertex_y[code]
            if not np.all(np.isfinite(y)):
                y = self.vertex_y[-1] if self.nominal_y is None else self.nominal_y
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
        _, okp, t = self.paving.prove(self.vertex_y[-1][None], top[None])
        okp &= in_end_box(t, self.vertex_y[-1][None])
        ok = bool(okp[0] and self.vertex_ok[-1])
        return top, t, ok, "the step-1 solution at the vertex 'all +1'"

    def initial_items(self) -> tuple[WorkItems, str]:
        """The cover (roots shared by every side), the vertex candidates, then per side
        the roots cut by the faces of global monotonicity.
        """
        roots, reason = self.paving.cover(self.over_budget)
        self.best, self.best_pt = vertex_candidates(self.paving, self.objs, self.value,
                                                    self.vertex_y, self.vertex_ok, roots)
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
    ver = ExtremaVerifier(space, nominal_pose, np.asarray(vertex_y, float),
                          np.asarray(vertex_ok, bool), alpha, budget or Budget(),
                          objectives or objectives_for(space.robot), nominal_y)
    return ver.run()

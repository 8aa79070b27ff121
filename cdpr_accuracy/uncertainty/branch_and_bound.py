"""The branch-and-bound of step 2 and its results (docs/method.md §8.3, §8.5).

:class:`BranchAndBound` takes work items (boxes of parameters, one objective side each)
in rounds, encloses them, bounds them and closes or splits them within a
:class:`Budget`; a verifier defines its public hooks (:mod:`.verify` for the extrema
over the parameter box, :mod:`.length_box` for boxes of rest lengths). Output: a
:class:`VerificationResult` of :class:`SideCertificate` objects with its
:class:`VerificationStats`.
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
from .boxes import bisect, region_text, split_widest
from .objectives import Objective
from .paving import LINK_BYTES_PER_PAIR, Paving, WorkItems, paced

#: the reason of a verification stopped by an allocation the system refused
OUT_OF_MEMORY = "out of memory: the system refused an allocation"

# work items evaluated per round of the branch-and-bound (bounds the budget overshoot)
CHUNK = 512

__all__ = ["SideCertificate", "VerificationResult", "VerificationStats", "Budget",
           "BranchAndBound", "MeanValueBound", "CHUNK", "OUT_OF_MEMORY"]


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

    def time_left(self) -> float:
        """Seconds left of ``max_time`` (negative past it)."""
        return self.budget.max_time - (time.perf_counter() - self.clock0)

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
            size = paced(min(CHUNK, len(items)), per_item, self.time_left())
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

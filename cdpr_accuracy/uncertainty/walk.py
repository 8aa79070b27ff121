"""Step 1: the walk over the status codes (docs/method.md §6).

:class:`ExtremalWalk` moves the nominal state to the vertex "all +1", then solves the
codes breadth-first, a layer per batch, each from the neighbour with its lowest
lowered parameter raised (``strategy="all"``: every code), or only the codes that the
first-order sensitivities predict extremal, improved by a 1-flip local search
(``"predicted"``, §6.3). The result, :class:`WalkResult`, holds per code the
solution, the pose error ``X_r - X_n`` (m, rad, world frame) and the tensions (N),
and the candidate extrema over the codes that step 2 then proves.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..kinematics import compiled
from ..kinematics.newton import newton_batch
from ..kinematics.residual import Residual, rotation_log, rotation_matrix
from ..kinematics.solvers import MIN_FX, KinematicsResult
from ..model.parameters import ParameterSpace
from .continuation import (
    Certifier,
    ContinuationStats,
    Segments,
    certify_segments,
    continue_batch,
)
from .stops import PathStop, classify_stops

__all__ = ["ExtremalWalk", "WalkResult", "pose_error", "MAX_WALK_PARAMETERS",
           "MAX_PREDICTED_PARAMETERS", "STRATEGIES"]

# The plain walk keeps every code's solution and certifies all steps in batches;
# beyond 2^12 codes its memory grows past what a workstation should spend on it.
MAX_WALK_PARAMETERS = 12
# The predicted walk keeps the codes it visits only (polynomially many in m); codes are
# int64 bit masks.
MAX_PREDICTED_PARAMETERS = 62
# Rounds of the 1-flip local search of the predicted walk.
LOCAL_SEARCH_ROUNDS = 64
STRATEGIES = ("all", "predicted")
# Budget of the certified re-run of codes whose steps failed their certificates
# (batched rounds of in-loop certified continuation per layer).
REDO_ROUNDS = 40


def pose_error(res: Residual, pose: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """``X_r - X_n`` per dof (B, dof): position difference in the world frame; the
    orientation part is ``theta_r - theta_n`` (planar) or the rotation vector of
    ``R_r R_n^T`` (spatial, world frame).
    """
    pose = np.atleast_2d(pose)
    err = pose - nominal
    if not res.robot.planar:
        rr = rotation_matrix(pose[:, 3:6])
        rn = rotation_matrix(np.asarray(nominal)[3:6])
        err[:, 3:6] = rotation_log(rr @ rn.T)
    return err


@dataclass
class WalkResult:
    """Per-code solutions and candidate extrema (units m, rad, N).

    ``codes`` (K,) integer codes, ``signs`` (K, m); ``pose`` and ``error`` (K, dof);
    ``tau_a``/``tau_b`` (K, n) tensions at the winch / platform ends; ``solved`` (K,).
    ``lower``/``upper`` (dof,) min/max of the error over solved codes and
    ``lower_code``/``upper_code`` the integer codes achieving them; the tension
    extrema likewise (n,). ``failures``: per code whose own path stopped, why and where
    (:class:`~cdpr_accuracy.uncertainty.stops.PathStop`); ``unreached``: per code not
    attempted because the code it is continued from is unknown, that code.
    """

    success: bool
    status: str
    message: str
    parameter_names: list[str]
    codes: np.ndarray
    signs: np.ndarray
    y: np.ndarray
    pose: np.ndarray
    error: np.ndarray
    tau_a: np.ndarray
    tau_b: np.ndarray
    solved: np.ndarray
    certified_path: bool
    certified_codes: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    lower_code: np.ndarray
    upper_code: np.ndarray
    tau_a_min: np.ndarray
    tau_a_max: np.ndarray
    tau_b_min: np.ndarray
    tau_b_max: np.ndarray
    stats: ContinuationStats = field(default_factory=lambda: ContinuationStats("all"))
    elapsed: float = 0.0
    failures: dict[int, PathStop] = field(default_factory=dict)
    unreached: dict[int, int] = field(default_factory=dict)

    def vertex_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The visited codes (K,), their solutions (K, N; NaN where not solved) and
        continuation certificates (K,).
        """
        return self.codes, self.y, self.certified_codes

    def vertex_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Solutions (2^m, N) and continuation certificates (2^m,) indexed by code, NaN /
        False for the codes the walk did not visit (for up to 2^24 codes).
        """
        if len(self.parameter_names) > 24:
            raise ValueError("vertex_arrays: 2^m codes are too many; use vertex_table")
        n_codes = 1 << len(self.parameter_names)
        y = np.full((n_codes, self.y.shape[1]), np.nan)
        ok = np.zeros(n_codes, dtype=bool)
        y[self.codes] = self.y
        ok[self.codes] = self.certified_codes
        return y, ok


class _CodeTable:
    """The walk's state per code, kept for the codes it visits only (rows in visit
    order): ``y`` (rows, N), ``solved``, ``attempted``, ``certified``, ``parent_of``
    (-1: none). Read the arrays after :meth:`rows`, which may grow them.
    """

    def __init__(self, size: int):
        self.row: dict[int, int] = {}
        self.code_list: list[int] = []
        self.y = np.full((64, size), np.nan)
        self.solved = np.zeros(64, dtype=bool)
        self.attempted = np.zeros(64, dtype=bool)
        self.certified = np.zeros(64, dtype=bool)
        self.parent_of = np.full(64, -1, dtype=np.int64)

    def rows(self, codes) -> np.ndarray:
        """Row indices (K,) of ``codes`` (K,), new codes added with default state."""
        codes = np.asarray(codes, dtype=np.int64).reshape(-1)
        out = np.empty(len(codes), dtype=np.int64)
        for k, c in enumerate(codes.tolist()):
            r = self.row.get(c)
            if r is None:
                r = self.row[c] = len(self.code_list)
                self.code_list.append(c)
            out[k] = r
        need = len(self.code_list)
        if need > len(self.solved):
            cap = max(need, 2 * len(self.solved))
            self.y = np.vstack([self.y, np.full((cap - len(self.y), self.y.shape[1]), np.nan)])
            for name, fill in (("solved", False), ("attempted", False), ("certified", False),
                               ("parent_of", -1)):
                old = getattr(self, name)
                setattr(self, name, np.concatenate([old, np.full(cap - len(old), fill,
                                                                 dtype=old.dtype)]))
        return out

    def codes(self, mask: np.ndarray | None = None) -> np.ndarray:
        """The codes stored (K,) in row order, those of ``mask`` (rows) when given."""
        c = np.array(self.code_list, dtype=np.int64)
        return c if mask is None else c[mask[:len(c)]]

    def sorted_attempted(self) -> tuple[np.ndarray, np.ndarray]:
        """The attempted codes in increasing order and their rows."""
        c = self.codes(self.attempted)
        order = np.argsort(c, kind="stable")
        c = c[order]
        return c, self.rows(c)


def _parent(codes: np.ndarray, full: int) -> np.ndarray:
    """The code each code is continued from: its lowest lowered parameter raised."""
    return codes | _lowest_zero_bit(codes, full)


def _popcount(codes: np.ndarray, m: int) -> np.ndarray:
    """Number of set bits of each code (codes < 2^m)."""
    out = np.zeros(codes.shape, dtype=np.int64)
    for j in range(m):
        out += (codes >> j) & 1
    return out


def _lowest_zero_bit(codes: np.ndarray, full: int) -> np.ndarray:
    """The lowest cleared bit of each code (0 for the code ``full``)."""
    nc = ~codes & full
    return nc & -nc


def _ancestor_closure(want: np.ndarray, full: int) -> np.ndarray:
    """The codes ``want`` (K,) plus every code on their parent chains up to ``full``,
    sorted.
    """
    out = np.unique(np.asarray(want, dtype=np.int64))
    frontier = out
    while frontier.size:
        par = _parent(frontier[frontier != full], full)
        new = np.setdiff1d(np.unique(par), out, assume_unique=True)
        out = np.union1d(out, new)
        frontier = new
    return out


class ExtremalWalk:
    """Visit every status code of a :class:`ParameterSpace` from a nominal solution."""

    def __init__(self, space: ParameterSpace, nominal: KinematicsResult,
                 certifier: Certifier | None = None, certificate_budget: int | None = None,
                 redo_rounds: int | None = None, strategy: str = "all",
                 max_time: float | None = None):
        """``certificate_budget``: most certificates the a-posteriori certification may
        use (default: see :func:`certify_segments`); ``redo_rounds``: batched rounds per
        layer of the in-loop certified re-run of codes left uncertified; ``strategy``:
        ``"all"`` codes or the ``"predicted"`` extremal ones (module doc);
        ``max_time`` (s): time budget of the walk, certificates included (codes not
        reached in time are unsolved, steps not certified in time uncertified).
        """
        if strategy not in STRATEGIES:
            raise ValueError(f"walk strategy must be one of {', '.join(STRATEGIES)}, "
                             f"got {strategy!r}")
        self.space = space
        self.res = Residual(space.robot)
        self.nominal = nominal
        self.certifier = certifier
        self.certificate_budget = certificate_budget
        self.redo_rounds = REDO_ROUNDS if redo_rounds is None else redo_rounds
        self.strategy = strategy
        self.max_time = max_time
        self._deadline: float | None = None

    def run(self, on_float: Callable[[WalkResult], None] | None = None) -> WalkResult:
        """Walk all codes. ``on_float`` (if given) first receives the result of the float
        walk, before any continuation certificate is computed (every code then
        ``certified_codes = False``): the earliest estimate.
        """
        t0 = time.perf_counter()
        self._deadline = None if self.max_time is None else t0 + float(self.max_time)
        space, res = self.space, self.res
        m = space.m
        limit = MAX_WALK_PARAMETERS if self.strategy == "all" else MAX_PREDICTED_PARAMETERS
        if m > limit:
            raise ValueError(f"{m} uncertain parameters: 2^{m} codes exceed the limit of "
                             f"2^{limit} of the {self.strategy!r} walk")
        full = (1 << m) - 1
        tab = _CodeTable(res.size)
        stats = ContinuationStats(self.strategy)
        messages: list[str] = []
        seg_parts: list[Segments] = []
        stopped: list[tuple] = []

        def account(cr, owner_codes, y_from, p_from, p_to):
            s = cr.segments
            seg_parts.append(Segments(owner_codes[s.owner], s.y_a, s.y_b, s.p_a, s.p_b))
            stats.steps += cr.steps
            stats.halvings += cr.halvings
            stats.newton_iterations += cr.newton_iterations
            bad = np.flatnonzero(~cr.success)
            if bad.size:
                # why and where each path stopped (classified after the walk)
                frac = cr.reached[bad]
                stopped.append((owner_codes[bad], y_from[bad], p_from[bad], cr.y[bad],
                                p_from[bad] + frac[:, None] * (p_to[bad] - p_from[bad]),
                                frac, cr.timed_out[bad]))

        # move the nominal parameters to the vertex "all +1"
        p_nom = space.nominal_vector()
        p_top = space.upper
        cr = continue_batch(res, space, self.nominal.y[None], p_nom[None], p_top[None],
                            None, deadline=self._deadline)
        account(cr, np.array([full]), self.nominal.y[None], p_nom[None], p_top[None])
        r_full = tab.rows([full])
        tab.attempted[r_full] = True
        if cr.success[0]:
            tab.y[r_full] = cr.y[0]
            tab.solved[r_full] = True

        def solve(want: np.ndarray) -> None:
            """Solve the codes ``want`` (closed under parents) not attempted yet:
            breadth-first over the layers of lowered parameters, one batch per layer.
            """
            want = np.unique(np.asarray(want, dtype=np.int64))
            rows = tab.rows(want)                       # every code and parent stored
            todo = want[~tab.attempted[rows]]
            low = m - _popcount(todo, m)
            for k in range(1, m + 1):
                layer = todo[low == k]
                if layer.size == 0:
                    continue
                lr = tab.rows(layer)
                tab.attempted[lr] = True
                parent = _parent(layer, full)
                pr = tab.rows(parent)
                ok_parent = tab.solved[pr]
                layer, lr, parent, pr = layer[ok_parent], lr[ok_parent], parent[ok_parent], \
                    pr[ok_parent]
                if layer.size == 0:
                    continue
                p_par, p_lay = space.values_at_codes(parent), space.values_at_codes(layer)
                y_par = tab.y[pr]
                cr = continue_batch(res, space, y_par, p_par, p_lay, None,
                                    deadline=self._deadline)
                account(cr, layer, y_par, p_par, p_lay)
                tab.parent_of[lr] = parent
                tab.y[lr[cr.success]] = cr.y[cr.success]
                tab.solved[lr[cr.success]] = True

        if self.strategy == "all":
            solve(np.arange(1 << m, dtype=np.int64))
        elif tab.solved[r_full[0]]:
            self._predicted(solve, tab, stats)
        stops = self._stops(stopped, tab, full)
        if on_float is not None:
            on_float(self._summarise(tab, stats, list(messages), time.perf_counter() - t0,
                                     stops, with_certificates=False))
        if self.certifier is not None:
            t_c = time.perf_counter()
            segs = Segments.concatenate(seg_parts)
            left = (10.0 if self._deadline is None
                    else max(0.0, self._deadline - time.perf_counter()))
            ok, cstats = certify_segments(res, space, segs, self.certifier,
                                          max_certificates=self.certificate_budget,
                                          max_seconds=min(10.0, left))
            stats.certification = cstats
            stats.certify_time = time.perf_counter() - t_c
            seg_ok = np.ones(len(tab.code_list), dtype=bool)
            np.logical_and.at(seg_ok, tab.rows(segs.owner), ok)
            # the start: a unique solution near the nominal state, at the nominal parameters
            start_ok = bool(self.certifier.certify_point(
                self.nominal.y[None], space.nominal_vector()[None])[0])
            if not start_ok:
                messages.append("the Krawczyk test could not prove a unique solution near "
                                "the nominal state (singular or ill-conditioned)")
            # a code is certified when its own steps and its parent's chain are
            # (layer by layer: parents first)
            att, att_rows = tab.sorted_attempted()
            low = m - _popcount(att, m)
            for k in range(m + 1):
                lr = att_rows[low == k]
                par = tab.parent_of[lr]
                up = np.full(len(lr), start_ok)
                has = par >= 0
                if has.any():
                    up[has] = tab.certified[tab.rows(par[has])]
                tab.certified[lr] = tab.solved[lr] & seg_ok[lr] & up
            if start_ok and not tab.certified[att_rows].all():
                self._redo_certified(tab, stats)
            solved_rows = att_rows[tab.solved[att_rows]]
            if solved_rows.size and not tab.certified[solved_rows].all():
                out_of_time = (self._deadline is not None
                               and time.perf_counter() >= self._deadline)
                why = (" (time budget exhausted)" if out_of_time
                       else " (certification budget exhausted)" if cstats.budget_exhausted
                       else "")
                messages.append(f"{int((~tab.certified[solved_rows]).sum())} code(s) reached "
                                f"without a continuation certificate{why}: their values may "
                                "belong to another solution branch")
        return self._summarise(tab, stats, messages, time.perf_counter() - t0, stops,
                               with_certificates=self.certifier is not None)

    def _predicted(self, solve, tab: _CodeTable, stats) -> None:
        """The ``predicted`` strategy (module doc): first-order extremal codes from the
        sensitivities at the box centre, then a 1-flip local search; ``solve`` solves
        codes with their parent chains (the state in ``tab``).
        """
        space, res = self.space, self.res
        m = space.m
        full = (1 << m) - 1
        bits = (np.int64(1) << np.arange(m, dtype=np.int64)).astype(np.int64)
        lo, hi = space.lower, space.upper
        centre = 0.5 * (lo + hi)
        cr = continue_batch(res, space, tab.y[tab.rows([full])], hi[None], centre[None], None,
                            deadline=self._deadline)
        targets = [full]
        if cr.success[0]:
            # central differences of every objective along each parameter
            h = 1e-4 * (hi - lo)
            pts = np.concatenate([centre + np.diag(h), centre - np.diag(h)])
            guess = np.repeat(cr.y, 2 * m, axis=0)
            yp, conv, _ = newton_batch(res, space, guess, pts, 1e-13, 20)
            if conv.all():
                f = self._objectives(yp, pts)                            # (2m, K)
                grad = (f[:m] - f[m:]) / h[:, None]                      # (m, K)
                up = (grad > 0).T                                         # max: upper
                targets += list(up.astype(np.int64) @ bits)
                targets += list((~up).astype(np.int64) @ bits)
        best = None
        rounds = 0
        while True:
            solve(_ancestor_closure(np.asarray(targets, dtype=np.int64), full))
            att, rows = tab.sorted_attempted()
            ok = tab.solved[rows]
            if not ok.any():
                return
            sel, srow = att[ok], rows[ok]
            f = self._objectives(tab.y[srow], space.values_at_codes(sel))
            new_best = sel[np.concatenate([np.argmax(f, axis=0), np.argmin(f, axis=0)])]
            if best is not None and np.array_equal(new_best, best):
                # every candidate is a 1-flip local optimum (its neighbours are solved)
                break
            rounds += 1
            if rounds > LOCAL_SEARCH_ROUNDS or (self._deadline is not None
                                                and time.perf_counter() > self._deadline):
                break
            best = new_best
            cand = np.unique(best)
            targets = list((cand[:, None] ^ bits[None, :]).reshape(-1)) + list(cand)
        stats.predicted_codes = int(tab.attempted[:len(tab.code_list)].sum())
        stats.local_search_rounds = rounds

    def _n_objectives(self) -> int:
        return self.res.dof + 2 * self.res.n

    def _tensions(self, y: np.ndarray, l0: np.ndarray, e: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Tensions (B, n) at the winch and platform ends (N) at unknowns ``y``."""
        if compiled.supports(self.space):
            cs = compiled.residual(compiled.geometry(self.res.robot, self.space), y, l0, e,
                                   jacobian=False)[4]
            return cs[..., 2], cs[..., 3]
        ev = self.res.evaluate(y, l0, e, jacobian=False)
        return ev.cable.tau_a, ev.cable.tau_b

    def _objectives(self, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Pose-error components and tensions at both cable ends (B, dof + 2n)."""
        l0, e = self.space.cable_parameters(p)
        pose = self.res.split(y)[0]
        tau_a, tau_b = self._tensions(y, l0, e)
        err = pose_error(self.res, pose, self.nominal.pose)
        return np.concatenate([err, tau_a, tau_b], axis=1)

    def _redo_certified(self, tab: _CodeTable, stats) -> None:
        """Codes whose steps could not be certified afterwards are continued again from
        their (certified) parents with the certifier inside the loop: a step is then
        accepted only when proven, otherwise halved (docs/method.md §6). Layer by
        layer, so that children start from re-done parents; bounded by
        ``REDO_ROUNDS`` batched rounds per layer, over the attempted codes. Updates
        ``tab`` in place.
        """
        space, res = self.space, self.res
        m = space.m
        full = (1 << m) - 1
        t0 = time.perf_counter()
        redone = 0
        r_full = tab.rows([full])[0]
        if not tab.certified[r_full]:
            cr = continue_batch(res, space, self.nominal.y[None],
                                space.nominal_vector()[None], space.upper[None],
                                self.certifier, max_rounds=self.redo_rounds,
                                deadline=self._deadline)
            if cr.success[0]:
                tab.y[r_full], tab.solved[r_full], tab.certified[r_full] = cr.y[0], True, True
            redone += 1
        att, att_rows = tab.sorted_attempted()
        low = m - _popcount(att, m)
        for k in range(1, m + 1):
            layer, lr = att[low == k], att_rows[low == k]
            par = tab.parent_of[lr]
            keep = ~tab.certified[lr] & (par >= 0)
            layer, lr, par = layer[keep], lr[keep], par[keep]
            if layer.size == 0:
                continue
            pr = tab.rows(par)
            keep = tab.certified[pr]
            layer, lr, par, pr = layer[keep], lr[keep], par[keep], pr[keep]
            if layer.size == 0:
                continue
            cr = continue_batch(res, space, tab.y[pr], space.values_at_codes(par),
                                space.values_at_codes(layer), self.certifier,
                                max_rounds=self.redo_rounds, deadline=self._deadline)
            good = lr[cr.success]
            tab.y[good] = cr.y[cr.success]
            tab.solved[good] = True
            tab.certified[good] = True
            redone += int(layer.size)
        stats.redo_codes = redone
        stats.redo_time = time.perf_counter() - t0

    def _stops(self, stopped: list[tuple], tab: _CodeTable, full: int
               ) -> tuple[dict[int, PathStop], dict[int, int]]:
        """Why each stopped path stopped (:func:`classify_stops`, one batch), and the
        codes attempted but never continued (their parent code unknown) with that parent.
        """
        failures: dict[int, PathStop] = {}
        if stopped:
            cols = [np.concatenate([part[k] for part in stopped]) for k in range(7)]
            owner = cols[0]
            for code, stop in zip(owner, classify_stops(self.res, self.space, *cols[1:]),
                                  strict=True):
                failures[int(code)] = stop
        att, rows = tab.sorted_attempted()
        lost = att[~tab.solved[rows]]
        unreached = {int(c): int(p) for c, p in zip(lost, _parent(lost, full), strict=True)
                     if int(c) not in failures}
        return failures, unreached

    def _stop_message(self, failures: dict[int, PathStop], unreached: dict[int, int]
                      ) -> list[str]:
        """The stops in words: one phrase per cause (and slack cable), with the first
        code's parameters where its path stopped and the other codes of that cause.
        """
        names = self.space.names
        m = self.space.m
        groups: dict[tuple[str, str], list[int]] = {}
        for code, stop in sorted(failures.items()):
            groups.setdefault((stop.cause, stop.cable), []).append(code)
        out = []
        for codes in groups.values():
            first = failures[codes[0]]
            at = ", ".join(f"{n} = {v:.6g}" for n, v in zip(names, first.parameters,
                                                              strict=True))
            signs = "".join("+" if (codes[0] >> j) & 1 else "-" for j in range(m))
            text = (f"the path to code {codes[0]} ({signs}) stopped at "
                    f"{100 * first.fraction:.3g} % ({at}): {first.text}")
            if len(codes) > 1:
                fr = [100 * failures[c].fraction for c in codes]
                text += (f"; likewise for code(s) {', '.join(str(c) for c in codes[1:])} "
                         f"({min(fr):.3g}-{max(fr):.3g} % of their paths)")
            out.append(text)
        if unreached:
            out.append(f"{len(unreached)} code(s) not attempted: the code each is continued "
                       f"from is unknown ({', '.join(str(c) for c in sorted(unreached))})")
        return out

    def _summarise(self, tab: _CodeTable, stats, messages, elapsed,
                   stops: tuple[dict[int, PathStop], dict[int, int]] | None = None,
                   with_certificates: bool = True) -> WalkResult:
        """Per-code results and the extrema over the codes visited (all codes for the
        plain walk, the predicted ones otherwise: only those are returned, in increasing
        order); ``with_certificates`` False: every code's certificate False (the float
        walk).
        """
        space, res = self.space, self.res
        failures, unreached = stops if stops is not None else ({}, {})
        codes, rows = tab.sorted_attempted()
        y, solved = tab.y[rows].copy(), tab.solved[rows].copy()
        certified = (tab.certified[rows].copy() if with_certificates
                     else np.zeros(len(rows), dtype=bool))
        stats = replace(stats)
        l0, e = space.cable_parameters(space.values_at_codes(codes))
        pose, fx, fz = res.split(y)
        with np.errstate(invalid="ignore"):
            ta, tb = self._tensions(np.where(np.isnan(y), 0.0, y), l0, e)
        tau_a = np.where(solved[:, None], ta, np.nan)
        tau_b = np.where(solved[:, None], tb, np.nan)
        slack = solved & ~np.all(fx > MIN_FX, axis=1)
        if slack.any():
            messages.append(f"{int(slack.sum())} code(s) reach a slack cable")
            solved = solved & ~slack
        err = np.where(solved[:, None], pose_error(res, np.nan_to_num(pose), self.nominal.pose),
                       np.nan)
        success = bool(solved.all()) and len(codes) > 0
        dof = res.dof
        if solved.any():
            e_for_min = np.where(solved[:, None], err, np.inf)
            e_for_max = np.where(solved[:, None], err, -np.inf)
            lo_i, hi_i = np.argmin(e_for_min, axis=0), np.argmax(e_for_max, axis=0)
            lower, upper = err[lo_i, np.arange(dof)], err[hi_i, np.arange(dof)]
            ta_min, ta_max = np.nanmin(tau_a, axis=0), np.nanmax(tau_a, axis=0)
            tb_min, tb_max = np.nanmin(tau_b, axis=0), np.nanmax(tau_b, axis=0)
        else:
            lo_i = hi_i = np.zeros(dof, dtype=int)
            lower = upper = np.full(dof, np.nan)
            ta_min = ta_max = tb_min = tb_max = np.full(res.n, np.nan)
        if success:
            status = "ok"
            message = "; ".join(["all codes solved"] + list(dict.fromkeys(messages)))
        else:
            status = "incomplete"
            message = (f"{int((~solved).sum())} of {len(codes)} codes unknown: "
                       + "; ".join(self._stop_message(failures, unreached)
                                   + list(dict.fromkeys(messages))))
        return WalkResult(
            success=success, status=status, message=message,
            parameter_names=space.names, codes=codes, signs=space.signs(codes), y=y,
            pose=pose, error=err, tau_a=tau_a, tau_b=tau_b, solved=solved,
            certified_path=bool(self.certifier is not None and success and certified.all()),
            certified_codes=certified,
            lower=lower, upper=upper, lower_code=codes[lo_i], upper_code=codes[hi_i],
            tau_a_min=ta_min, tau_a_max=ta_max, tau_b_min=tb_min, tau_b_max=tb_max,
            stats=stats, elapsed=elapsed, failures=dict(failures), unreached=dict(unreached))

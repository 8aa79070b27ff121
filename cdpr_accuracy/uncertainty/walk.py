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
# The predicted walk keeps one float vector per code (2^20 x N floats at most).
MAX_PREDICTED_PARAMETERS = 20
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

    def vertex_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Solutions (2^m, N) and continuation certificates (2^m,) indexed by code, NaN /
        False for the codes the walk did not visit.
        """
        n_codes = 1 << len(self.parameter_names)
        y = np.full((n_codes, self.y.shape[1]), np.nan)
        ok = np.zeros(n_codes, dtype=bool)
        y[self.codes] = self.y
        ok[self.codes] = self.certified_codes
        return y, ok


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


def _ancestor_closure(want: np.ndarray, parent_all: np.ndarray, full: int) -> np.ndarray:
    """``want`` plus every code on the parent chains of its codes up to ``full``."""
    out = want.copy()
    frontier = np.flatnonzero(want)
    while frontier.size:
        par = parent_all[frontier]
        par = par[(frontier != full) & ~out[par]]
        out[par] = True
        frontier = np.unique(par)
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
        n_codes = 1 << m
        full = n_codes - 1
        y = np.full((n_codes, res.size), np.nan)
        solved = np.zeros(n_codes, dtype=bool)
        attempted = np.zeros(n_codes, dtype=bool)
        stats = ContinuationStats(self.strategy)
        messages: list[str] = []
        parent_of = np.full(n_codes, -1)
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
        attempted[full] = True
        if cr.success[0]:
            y[full] = cr.y[0]
            solved[full] = True
        codes = np.arange(n_codes, dtype=np.int64)
        lowered = m - _popcount(codes, m)
        parent_all = codes | _lowest_zero_bit(codes, full)      # raise the lowest lowered

        def solve(want: np.ndarray) -> None:
            """Solve the codes of ``want`` (closed under parents) not attempted yet:
            breadth-first over the layers of lowered parameters, one batch per layer.
            """
            todo = want & ~attempted
            for k in range(1, m + 1):
                layer = codes[todo & (lowered == k)]
                if layer.size == 0:
                    continue
                attempted[layer] = True
                parent = parent_all[layer]
                ok_parent = solved[parent]
                layer, parent = layer[ok_parent], parent[ok_parent]
                if layer.size == 0:
                    continue
                p_par, p_lay = space.values_at_codes(parent), space.values_at_codes(layer)
                cr = continue_batch(res, space, y[parent], p_par, p_lay, None,
                                    deadline=self._deadline)
                account(cr, layer, y[parent], p_par, p_lay)
                parent_of[layer] = parent
                y[layer[cr.success]] = cr.y[cr.success]
                solved[layer[cr.success]] = True

        if self.strategy == "all":
            solve(np.ones(n_codes, dtype=bool))
        elif solved[full]:
            self._predicted(solve, y, solved, attempted, codes, parent_all, stats)
        certified = np.zeros(n_codes, dtype=bool)
        stops = self._stops(stopped, attempted, solved, parent_all)
        if on_float is not None:
            on_float(self._summarise(y.copy(), solved.copy(), certified.copy(), replace(stats),
                                     list(messages), time.perf_counter() - t0, attempted,
                                     stops))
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
            seg_ok = np.ones(n_codes, dtype=bool)
            np.logical_and.at(seg_ok, segs.owner, ok)
            # the start: a unique solution near the nominal state, at the nominal parameters
            start_ok = bool(self.certifier.certify_point(
                self.nominal.y[None], space.nominal_vector()[None])[0])
            if not start_ok:
                messages.append("the Krawczyk test could not prove a unique solution near "
                                "the nominal state (singular or ill-conditioned)")
            # a code is certified when its own steps and its parent's chain are
            # (layer by layer: parents first)
            for k in range(m + 1):
                layer = codes[attempted & (lowered == k)]
                par = parent_of[layer]
                up = np.where(par >= 0, certified[np.maximum(par, 0)], start_ok)
                certified[layer] = solved[layer] & seg_ok[layer] & up
            if start_ok and not certified[attempted].all():
                self._redo_certified(y, solved, certified, parent_of, stats, attempted,
                                     lowered)
            if solved.any() and not certified[solved].all():
                out_of_time = (self._deadline is not None
                               and time.perf_counter() >= self._deadline)
                why = (" (time budget exhausted)" if out_of_time
                       else " (certification budget exhausted)" if cstats.budget_exhausted
                       else "")
                messages.append(f"{int((solved & ~certified).sum())} code(s) reached without "
                                f"a continuation certificate{why}: their values may belong to "
                                "another solution branch")
        return self._summarise(y, solved, certified, stats, messages,
                               time.perf_counter() - t0, attempted, stops)

    def _predicted(self, solve, y, solved, attempted, codes, parent_all, stats) -> None:
        """The ``predicted`` strategy (module doc): first-order extremal codes from the
        sensitivities at the box centre, then a 1-flip local search; ``solve`` solves
        codes with their parent chains.
        """
        space, res = self.space, self.res
        m = space.m
        full = (1 << m) - 1
        bits = (1 << np.arange(m)).astype(np.int64)
        lo, hi = space.lower, space.upper
        centre = 0.5 * (lo + hi)
        cr = continue_batch(res, space, y[full][None], hi[None], centre[None], None,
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
            want = np.zeros(len(codes), dtype=bool)
            want[np.asarray(targets, dtype=np.int64)] = True
            solve(_ancestor_closure(want, parent_all, full))
            ok = solved & attempted
            if not ok.any():
                return
            f = np.full((len(codes), self._n_objectives()), np.nan)
            sel = codes[ok]
            f[sel] = self._objectives(y[sel], space.values_at_codes(sel))
            fmax = np.where(ok[:, None], f, -np.inf)
            fmin = np.where(ok[:, None], f, np.inf)
            new_best = np.concatenate([np.argmax(fmax, axis=0), np.argmin(fmin, axis=0)])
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
        stats.predicted_codes = int(attempted.sum())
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

    def _redo_certified(self, y, solved, certified, parent_of, stats,
                        attempted: np.ndarray, lowered: np.ndarray) -> None:
        """Codes whose steps could not be certified afterwards are continued again from
        their (certified) parents with the certifier inside the loop: a step is then
        accepted only when proven, otherwise halved (docs/method.md §6). Layer by
        layer, so that children start from re-done parents; bounded by
        ``REDO_ROUNDS`` batched rounds per layer, over the ``attempted`` codes
        (``lowered``: their numbers of lowered parameters). Updates the arrays in
        place.
        """
        space, res = self.space, self.res
        m = space.m
        full = (1 << m) - 1
        t0 = time.perf_counter()
        redone = 0
        if not certified[full]:
            cr = continue_batch(res, space, self.nominal.y[None],
                                space.nominal_vector()[None], space.upper[None],
                                self.certifier, max_rounds=self.redo_rounds,
                                deadline=self._deadline)
            if cr.success[0]:
                y[full], solved[full], certified[full] = cr.y[0], True, True
            redone += 1
        codes = np.arange(1 << m, dtype=np.int64)
        for k in range(1, m + 1):
            layer = codes[attempted & (lowered == k)]
            par = parent_of[layer]
            todo = layer[~certified[layer] & (par >= 0)]
            todo = todo[certified[parent_of[todo]]]
            if todo.size == 0:
                continue
            parent = parent_of[todo]
            cr = continue_batch(res, space, y[parent], space.values_at_codes(parent),
                                space.values_at_codes(todo), self.certifier,
                                max_rounds=self.redo_rounds, deadline=self._deadline)
            good = todo[cr.success]
            y[good] = cr.y[cr.success]
            solved[good] = True
            certified[good] = True
            redone += int(todo.size)
        stats.redo_codes = redone
        stats.redo_time = time.perf_counter() - t0

    def _stops(self, stopped: list[tuple], attempted: np.ndarray, solved: np.ndarray,
               parent_all: np.ndarray) -> tuple[dict[int, PathStop], dict[int, int]]:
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
        unreached = {int(c): int(parent_all[c]) for c in np.flatnonzero(attempted & ~solved)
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

    def _summarise(self, y, solved, certified, stats, messages, elapsed,
                   attempted: np.ndarray,
                   stops: tuple[dict[int, PathStop], dict[int, int]] | None = None
                   ) -> WalkResult:
        """Per-code results and the extrema over the codes visited (all codes for the
        plain walk, the predicted ones otherwise: only those are returned).
        """
        space, res = self.space, self.res
        failures, unreached = stops if stops is not None else ({}, {})
        codes = np.flatnonzero(attempted)
        y, solved, certified = y[codes], solved[codes], certified[codes]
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

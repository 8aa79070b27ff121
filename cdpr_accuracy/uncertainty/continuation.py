"""Batched continuation of ``H(y; p) = 0`` along parameter paths (docs/method.md §6.1, §6.2).

:func:`continue_batch` moves every element of a batch from ``p_from`` to ``p_to``:
Euler predictor along ``dy/ds = -J_y^-1 J_p (p_to - p_from)``, Newton corrector,
step halving on failure. :func:`certify_segments` proves the accepted steps a
posteriori with a :class:`Certifier` (one branch joins the two ends of each step).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from ..kinematics import compiled
from ..kinematics.newton import newton_batch
from ..kinematics.residual import Residual
from ..model.parameters import ParameterSpace

__all__ = ["Certifier", "CertificationStats", "ContinuationResult", "ContinuationStats",
           "Segments", "certify_segments", "continue_batch", "continue_batch_reference"]

class Certifier(Protocol):
    """Proves continuation steps (e.g. :class:`~cdpr_accuracy.certify.branch_certifier.
    BranchCertifier`).

    ``pieces``: into how many sub-steps :func:`certify_segments` first cuts a step.
    """

    pieces: int

    def __call__(self, y_a: np.ndarray, y_b: np.ndarray, p_a: np.ndarray,
                 p_b: np.ndarray) -> np.ndarray:
        """(B,) bool: one solution branch joins ``y_a`` (at ``p_a``) to ``y_b`` (at ``p_b``)."""

    def certify_point(self, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        """(B,) bool: a unique solution lies near ``y`` at parameters ``p``."""


@dataclass
class CertificationStats:
    """Counters of :func:`certify_segments`: ``certificates`` sub-steps proven or tried,
    ``certifier_calls`` batched calls, ``subdivision_depth`` deepest halving,
    ``budget_exhausted`` (certificates or seconds) left steps uncertified.
    """

    certificates: int = 0
    certifier_calls: int = 0
    subdivision_depth: int = 0
    budget_exhausted: bool = False


@dataclass
class ContinuationStats:
    """Counters of one step-1 walk (docs/method.md §6).

    ``steps`` accepted and ``halvings`` rejected continuation steps,
    ``newton_iterations`` corrector iterations, ``strategy`` of the walk;
    ``predicted_codes`` and ``local_search_rounds`` for the predicted walk;
    ``certification`` the step certificates (None: not run), ``certify_time`` (s);
    ``certificates_skipped``: not run because step 2 proves the branch
    (docs/method.md §6.4); ``redo_codes`` / ``redo_time`` (s): codes re-walked with
    certified steps. ``None`` fields did not apply and are left out of :meth:`to_dict`.
    """

    strategy: str
    steps: int = 0
    halvings: int = 0
    newton_iterations: int = 0
    predicted_codes: int | None = None
    local_search_rounds: int | None = None
    certification: CertificationStats | None = None
    certify_time: float | None = None
    redo_codes: int | None = None
    redo_time: float | None = None
    certificates_skipped: bool = False

    def to_dict(self) -> dict:
        """The JSON form: the counters that applied; ``certificates`` is
        ``"skipped"`` when the step certificates were skipped.
        """
        d: dict = {"steps": self.steps, "halvings": self.halvings,
                   "newton_iterations": self.newton_iterations, "strategy": self.strategy}
        for name in ("predicted_codes", "local_search_rounds"):
            if getattr(self, name) is not None:
                d[name] = getattr(self, name)
        if self.certification is not None:
            d.update(asdict(self.certification))
        for name in ("certify_time", "redo_codes", "redo_time"):
            if getattr(self, name) is not None:
                d[name] = getattr(self, name)
        if self.certificates_skipped:
            d["certificates"] = "skipped"
        return d


@dataclass
class ContinuationResult:
    """``y`` (B, N) final unknowns, ``success`` (B,), ``steps`` accepted steps,
    ``halvings`` rejected steps, ``newton_iterations`` total corrector iterations,
    ``certified_steps`` steps accepted with a certificate. Where a path failed, ``y``
    is its last accepted point, at the path fraction ``reached`` (B,) (1 on success;
    the parameters there are ``p_from + reached (p_to - p_from)``); ``timed_out`` (B,)
    marks the paths stopped by the deadline.
    """

    y: np.ndarray
    success: np.ndarray
    steps: int
    halvings: int
    newton_iterations: int
    certified_steps: int
    message: str = ""
    segments: Segments | None = None
    reached: np.ndarray | None = None
    timed_out: np.ndarray | None = None


@dataclass
class Segments:
    """Accepted steps of a continuation: ``owner`` (S,) batch index, the unknowns
    ``y_a``/``y_b`` (S, N) and parameters ``p_a``/``p_b`` (S, m) at both ends.
    """

    owner: np.ndarray
    y_a: np.ndarray
    y_b: np.ndarray
    p_a: np.ndarray
    p_b: np.ndarray

    @staticmethod
    def concatenate(parts: list[Segments]) -> Segments:
        """The steps of ``parts``, one after the other."""
        return Segments(*[np.concatenate([getattr(p, f) for p in parts])
                          for f in ("owner", "y_a", "y_b", "p_a", "p_b")])

    def __len__(self) -> int:
        return len(self.owner)


#: rounds of the compiled continuation between two checks of the deadline
COMPILED_ROUNDS = 8


def continue_batch(res: Residual, space: ParameterSpace, y0: np.ndarray,
                   p_from: np.ndarray, p_to: np.ndarray, certifier: Certifier | None,
                   min_step: float = 1.0 / 2 ** 20, tol: float = 1e-13,
                   max_newton: int = 12, max_rounds: int = 100000,
                   deadline: float | None = None) -> ContinuationResult:
    """Continue solutions ``y0`` (B, N) at parameters ``p_from`` (B, m) to ``p_to``.

    With ``certifier=None`` steps are accepted on Newton convergence alone (the
    uncertified float walk; results are then never called certified), in the compiled
    kernel (:func:`cdpr_accuracy.kinematics.compiled.continue_rounds`) when it models
    the parameters. After ``max_rounds`` batched rounds, or at ``deadline`` (a
    ``time.perf_counter()`` value), the unfinished elements are reported as failed.
    """
    if certifier is None and compiled.supports(space):
        return _continue_compiled(res, space, y0, p_from, p_to, min_step, tol, max_newton,
                                  max_rounds, deadline)
    return continue_batch_reference(res, space, y0, p_from, p_to, certifier, min_step, tol,
                                    max_newton, max_rounds, deadline)


def _continue_compiled(res: Residual, space: ParameterSpace, y0: np.ndarray,
                       p_from: np.ndarray, p_to: np.ndarray, min_step: float, tol: float,
                       max_newton: int, max_rounds: int, deadline: float | None
                       ) -> ContinuationResult:
    """:func:`continue_batch` without certifier, rounds run by the compiled kernel
    (:data:`COMPILED_ROUNDS` at a time; the same steps, in the same order).
    """
    y = np.array(np.atleast_2d(y0), dtype=np.float64, order="C")
    batch = y.shape[0]
    p_from = compiled.arr(np.broadcast_to(np.asarray(p_from, float), (batch, space.m)))
    p_to = compiled.arr(np.broadcast_to(np.asarray(p_to, float), (batch, space.m)))
    s = np.zeros(batch)
    eps = np.ones(batch)
    done = np.all(p_to - p_from == 0, axis=1)
    failed = np.zeros(batch, dtype=bool)
    geom = compiled.geometry(res.robot, space)
    steps = halvings = newton_its = rounds = 0
    timed_out = np.zeros(batch, dtype=bool)
    seg_parts = []
    while True:
        act = ~done & ~failed
        if not act.any():
            break
        if rounds >= max_rounds:
            failed[act] = True
            break
        if deadline is not None and time.perf_counter() > deadline:
            failed[act] = True
            timed_out[act] = True
            break
        r = min(COMPILED_ROUNDS, max_rounds - rounds)
        acc, (ya, yb, pa, pb), its = compiled.continue_rounds(
            geom, (y, s, eps, done, failed), p_from, p_to, r, min_step, tol, max_newton)
        rounds += r
        newton_its += int(its.max(axis=0).sum())
        steps += int((acc == 1).sum())
        halvings += int((acc == -1).sum())
        rnd, own = np.nonzero((acc == 1).T)             # round-major, as the numpy loop
        if own.size:
            seg_parts.append(Segments(own, ya[own, rnd], yb[own, rnd], pa[own, rnd],
                                      pb[own, rnd]))
    return _result(y, failed, steps, halvings, newton_its, 0, seg_parts, timed_out,
                   min_step, space, s)


def _result(y, failed, steps, halvings, newton_its, certified, seg_parts, timed_out,
            min_step, space, reached) -> ContinuationResult:
    msg = "" if not failed.any() else (f"{int(failed.sum())} continuation(s) failed: step "
                                       f"below {min_step:g} of the path")
    if timed_out.any():
        msg = (f"{int(timed_out.sum())} continuation(s) stopped: time budget exhausted"
               + (f"; {msg}" if failed.sum() > timed_out.sum() else ""))
    segs = (Segments.concatenate(seg_parts) if seg_parts else
            Segments(np.zeros(0, int), np.zeros((0, y.shape[1])), np.zeros((0, y.shape[1])),
                     np.zeros((0, space.m)), np.zeros((0, space.m))))
    return ContinuationResult(y, ~failed, steps, halvings, newton_its, certified, msg, segs,
                              np.where(failed, reached, 1.0), timed_out.copy())


def continue_batch_reference(res: Residual, space: ParameterSpace, y0: np.ndarray,
                             p_from: np.ndarray, p_to: np.ndarray,
                             certifier: Certifier | None, min_step: float = 1.0 / 2 ** 20,
                             tol: float = 1e-13, max_newton: int = 12,
                             max_rounds: int = 100000, deadline: float | None = None
                             ) -> ContinuationResult:
    """The numpy implementation of :func:`continue_batch` (any certifier; the tested
    reference of the compiled float walk).
    """
    y0 = np.atleast_2d(np.array(y0, dtype=float))
    batch = y0.shape[0]
    p_from = np.broadcast_to(np.asarray(p_from, float), (batch, space.m))
    p_to = np.broadcast_to(np.asarray(p_to, float), (batch, space.m))
    dp = p_to - p_from
    y = y0.copy()
    s = np.zeros(batch)
    eps = np.ones(batch)
    done = np.all(dp == 0, axis=1)
    failed = np.zeros(batch, dtype=bool)
    steps = halvings = newton_its = certified = 0
    seg_parts = []
    rounds = 0
    timed_out = np.zeros(batch, dtype=bool)
    while True:
        act = np.flatnonzero(~done & ~failed)
        if act.size == 0:
            break
        rounds += 1
        if rounds > max_rounds:
            failed[act] = True
            break
        if deadline is not None and time.perf_counter() > deadline:
            failed[act] = True
            timed_out[act] = True
            break
        e_step = np.minimum(eps[act], 1.0 - s[act])
        s_new = np.where(1.0 - s[act] - e_step <= 1e-15, 1.0, s[act] + e_step)
        pa = p_from[act] + s[act, None] * dp[act]
        pb = np.where((s_new >= 1.0)[:, None], p_to[act], p_from[act] + s_new[:, None] * dp[act])
        # Euler predictor along the tangent
        l0a, ea = space.cable_parameters(pa)
        ev = res.evaluate(y[act], l0a, ea, parameter_jacobian=True,
                          geometry_jacobian=space.has_geometry, **space.residual_inputs(pa))
        jp = _parameter_jacobian(ev, space)                       # (b, N, m)
        rhs = -np.einsum("bnm,bm->bn", jp, pb - pa)
        try:
            tangent = np.linalg.solve(ev.dh_dy(), rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            tangent = np.zeros_like(rhs)
        tangent = np.where(np.isfinite(tangent), tangent, 0.0)
        y_pred = y[act] + tangent
        y_new, conv, its = newton_batch(res, space, y_pred, pb, tol, max_newton)
        newton_its += its
        ok = conv.copy()
        if certifier is not None and np.any(ok):
            cert = np.zeros_like(ok)
            cert[ok] = certifier(y[act][ok], y_new[ok], pa[ok], pb[ok])
            ok = cert
            certified += int(ok.sum())
        acc = act[ok]
        rej = act[~ok]
        if acc.size:
            seg_parts.append(Segments(acc.copy(), y[acc].copy(), y_new[ok].copy(),
                                      pa[ok].copy(), pb[ok].copy()))
        y[acc] = y_new[ok]
        s[acc] = s_new[ok]
        eps[acc] = np.minimum(2.0 * eps[acc], 1.0)
        done[acc[s[acc] >= 1.0]] = True
        steps += int(ok.sum())
        halvings += int((~ok).sum())
        eps[rej] *= 0.5
        failed[rej[eps[rej] < min_step]] = True
    return _result(y, failed, steps, halvings, newton_its, certified, seg_parts, timed_out,
                   min_step, space, s)


def _cut(res, space, ya, yb, pa, pb, k, tol, max_newton):
    """Cut steps into k pieces; interior solutions by Newton from the Euler predictor.
    Returns the piece ends (W*k rows each) and a mask of pieces with converged ends.
    """
    w = len(ya)
    t = np.arange(k + 1) / k
    pts_p = pa[:, None, :] + t[None, :, None] * (pb - pa)[:, None, :]        # (W, k+1, m)
    pts_y = ya[:, None, :] + t[None, :, None] * (yb - ya)[:, None, :]
    conv = np.ones((w, k + 1), dtype=bool)
    if k > 1:
        inner_p = pts_p[:, 1:-1].reshape(-1, space.m)
        y_in, c_in, _ = newton_batch(res, space, pts_y[:, 1:-1].reshape(-1, ya.shape[1]).copy(),
                                      inner_p, tol, max_newton)
        pts_y[:, 1:-1] = y_in.reshape(w, k - 1, -1)
        conv[:, 1:-1] = c_in.reshape(w, k - 1)
    valid = (conv[:, :-1] & conv[:, 1:]).reshape(-1)
    return (pts_y[:, :-1].reshape(w * k, -1), pts_y[:, 1:].reshape(w * k, -1),
            pts_p[:, :-1].reshape(w * k, -1), pts_p[:, 1:].reshape(w * k, -1), valid)


def certify_segments(res: Residual, space: ParameterSpace, segs: Segments,
                     certifier: Certifier, pieces: int | None = None, max_depth: int = 12,
                     tol: float = 1e-13, max_newton: int = 12,
                     max_certificates: int | None = None,
                     max_seconds: float = 10.0, chunk: int = 256
                     ) -> tuple[np.ndarray, CertificationStats]:
    """Certify accepted continuation steps a posteriori, in a few batched calls.

    Each step is cut into ``pieces`` sub-steps (interior solutions by Newton); every
    sub-step must pass ``certifier``. A sub-step that fails is halved (adaptive
    bisection: its midpoint solved by Newton, both halves certified in the next
    batched call), up to ``max_depth`` times. Returns ``ok`` (S,): the step is proven
    to follow one branch from ``y_a`` to ``y_b``; and statistics. When more than
    ``max_certificates`` certificates would be needed, the remaining steps are left
    uncertified and ``budget_exhausted`` is set in the statistics (default budget: 20
    certificates per step, at least 5000); likewise after ``max_seconds`` (checked
    between batches of ``chunk`` sub-steps, which also bounds the memory used).
    ``pieces=None`` takes the certifier's own ``pieces``.
    """
    t_start = time.perf_counter()
    n_seg = len(segs)
    ok = np.ones(n_seg, dtype=bool)
    stats = CertificationStats()
    if n_seg == 0:
        return ok, stats
    if max_certificates is None:
        max_certificates = max(5000, 20 * n_seg)
    if pieces is None:
        pieces = certifier.pieces
    ya, yb, pa, pb, valid = _cut(res, space, segs.y_a, segs.y_b, segs.p_a, segs.p_b, pieces,
                                 tol, max_newton)
    sid = np.repeat(np.arange(n_seg), pieces)
    for depth in range(max_depth + 1):
        stats.subdivision_depth = depth
        good = np.zeros(len(sid), dtype=bool)
        if (stats.certificates + int(valid.sum()) > max_certificates
                or time.perf_counter() - t_start > max_seconds):
            stats.budget_exhausted = True
            ok[sid] = False
            break
        rows = np.flatnonzero(valid)
        out_of_time = False
        for start in range(0, len(rows), chunk):
            if time.perf_counter() - t_start > max_seconds:
                out_of_time = True
                break
            sel = rows[start:start + chunk]
            stats.certifier_calls += 1
            stats.certificates += len(sel)
            good[sel] = certifier(ya[sel], yb[sel], pa[sel], pb[sel])
        if out_of_time:
            stats.budget_exhausted = True
            ok[sid[~good]] = False
            break
        ok[sid[~valid]] = False                 # a piece end that Newton could not reach
        retry = ~good & valid
        if not retry.any():
            break
        if depth == max_depth:
            ok[sid[retry]] = False
            break
        ya, yb, pa, pb, valid = _cut(res, space, ya[retry], yb[retry], pa[retry], pb[retry],
                                     2, tol, max_newton)
        sid = np.repeat(sid[retry], 2)
    return ok, stats


def _parameter_jacobian(ev, space: ParameterSpace) -> np.ndarray:
    """dH/dp (B, N, m) from the per-cable parameter Jacobians, the geometry Jacobians
    (evaluated with ``geometry_jacobian``) and the constant columns of the load
    parameters.
    """
    load = space.load_columns()
    cols = []
    for j, par in enumerate(space.parameters):
        if par.kind in ("E", "L0"):
            src = ev.jac_e if par.kind == "E" else ev.jac_l0
            cols.append(src[:, :, par.cable])
        elif par.kind in ("A", "B"):
            src = ev.jac_a if par.kind == "A" else ev.jac_b
            cols.append(src[:, :, par.cable, par.component])
        elif par.kind == "G":
            cols.append(ev.jac_g[:, :, par.component])
        elif par.kind == "mass" and ev.jac_m is not None:
            cols.append(load[:, j] + ev.jac_m)
        else:
            cols.append(np.broadcast_to(load[:, j], ev.h.shape))
    if not cols:
        return np.zeros(ev.h.shape + (0,))
    return np.stack(cols, axis=-1)

"""Step 2 over a box of nominal rest lengths (MODEL.md section 6).

The commanded rest lengths ``l`` range over a box ``[l_lo, l_hi]`` (for example a
motion segment), the real ones are ``l + d`` with ``|d_i| <= tol_i``, and the moduli
are uncertain. The nominal pose is ``X_n(l)`` (moduli at their nominal values) and
the real pose ``X_r(l + d, E)``, both on the branch through the nominal solution at
the centre of the box. For every pose component the verifier bounds

    f(l, d, E) = X_r,k(l + d, E) - X_n,k(l)

over the whole box (the error over the region of the workspace the box reaches), and
every cable tension of the real robot, to accuracy alpha, with the machinery of
:mod:`cdpr_accuracy.uncertainty.verify`.

The branch is one function ``Y(L0, E)`` of all rest lengths and the uncertain moduli
(the *full* parameter space). A box of the *extended* parameters ``(l, d, E)`` maps to
two boxes of it, ``(l + d, E)`` (outward-rounded sums) and ``(l, E_n)``; both get
affine enclosures (linked to the one branch like all others), and

    df/dl = dX_r/dL0 - dX_n/dL0,   df/dd = dX_r/dL0,   df/dkappa = dX_r/dkappa.

Points of the extended box are proven at the exact ``l`` (nominal) and at the tiny
rest-length box around ``l + d`` (real), which is not a float. The branch starts at
the Krawczyk-proven nominal solution at the centre of the box; there is no step 1
(the candidates come from the boxes' own proven points).
"""

from __future__ import annotations


import numpy as np

from ..model.robot import RobotModel, UncertaintyModel
from ..model.parameters import ParameterSpace, UncertainParameter
from ..certify.enclosure import box_centres, q_box
from ..certify.interval import IntervalArray as IA
from ..certify.interval import round_down, round_up
from .verify import (CHUNK, Budget, Objective, VerificationResult, _objective_gradient,
                     _objective_value, _Verifier, objectives_for)

__all__ = ["verify_length_box"]


def _extended_space(robot: RobotModel, full: ParameterSpace, l_lo, l_hi, tol):
    """A ParameterSpace-like object over ``(l, d, E)``: rest-length boxes, length
    tolerances and the uncertain moduli (the ``kind`` sets the q coordinate)."""
    names = robot.cable_names
    params = []
    for i in range(robot.n_cables):
        if l_hi[i] > l_lo[i]:
            params.append(UncertainParameter(f"l_{names[i]}", "L0", i, float(l_lo[i]),
                                             float(l_hi[i])))
    for i in range(robot.n_cables):
        if tol[i] > 0:
            params.append(UncertainParameter(f"d_{names[i]}", "L0", i, -float(tol[i]),
                                             float(tol[i])))
    for p in full.parameters:
        if p.kind == "E":
            params.append(p)
    ext = ParameterSpace.__new__(ParameterSpace)
    ext.robot = robot
    ext.parameters = tuple(params)
    return ext


class _LengthBoxVerifier(_Verifier):
    def __init__(self, robot: RobotModel, uncertainty: UncertaintyModel, l_lo, l_hi,
                 nominal_y: np.ndarray, alpha: float, budget: Budget,
                 objectives: list[Objective]):
        n = robot.n_cables
        self.l_lo, self.l_hi = np.asarray(l_lo, float), np.asarray(l_hi, float)
        tol = np.asarray(uncertainty.length_tolerance, float)
        centre = 0.5 * (self.l_lo + self.l_hi)
        # full space: every rest length (box + tolerance, outward) and the uncertain E
        half = np.maximum(round_up(np.maximum(self.l_hi - centre, centre - self.l_lo) + tol),
                          1e-12)
        full = ParameterSpace(robot, UncertaintyModel(uncertainty.young_modulus_bounds,
                                                      half), centre, robot.young_moduli)
        self.ext = _extended_space(robot, full, self.l_lo, self.l_hi, tol)
        self.e_nominal = np.asarray(robot.young_moduli, float)
        super().__init__(full, nominal_y[:robot.dof], np.zeros((1 << 0, len(nominal_y))),
                         np.zeros(1, bool), alpha, budget, objectives)
        self.nominal_y = np.asarray(nominal_y, float)
        self.centre = centre
        self.n_cables = n
        # index maps: ext dimension -> full column
        fcol_l0 = {p.cable: j for j, p in enumerate(full.parameters) if p.kind == "L0"}
        fcol_e = {p.cable: j for j, p in enumerate(full.parameters) if p.kind == "E"}
        self.ext_role = []                       # ("l" | "d" | "E", full column)
        for p in self.ext.parameters:
            role = "E" if p.kind == "E" else ("l" if p.name.startswith("l_") else "d")
            self.ext_role.append((role, fcol_e[p.cable] if role == "E" else fcol_l0[p.cable]))

    # -- the two full-space boxes of an extended box ------------------------------
    def _lengths(self, lo, hi):
        """Nominal rest lengths (K, n) and tolerances (K, n) boxes of extended boxes."""
        k = len(lo)
        l_lo = np.tile(self.l_lo, (k, 1))
        l_hi = np.tile(self.l_hi, (k, 1))
        d_lo = np.zeros((k, self.n_cables))
        d_hi = np.zeros((k, self.n_cables))
        for j, p in enumerate(self.ext.parameters):
            role = self.ext_role[j][0]
            if role == "l":
                l_lo[:, p.cable], l_hi[:, p.cable] = lo[:, j], hi[:, j]
            elif role == "d":
                d_lo[:, p.cable], d_hi[:, p.cable] = lo[:, j], hi[:, j]
        return l_lo, l_hi, d_lo, d_hi

    def full_boxes(self, lo, hi):
        """(real_lo, real_hi, nominal_lo, nominal_hi) full-space boxes (K, m_full)."""
        l_lo, l_hi, d_lo, d_hi = self._lengths(lo, hi)
        k = len(lo)
        fm = self.space.m
        r_lo, r_hi = np.empty((k, fm)), np.empty((k, fm))
        n_lo, n_hi = np.empty((k, fm)), np.empty((k, fm))
        for jf, p in enumerate(self.space.parameters):
            if p.kind == "L0":
                r_lo[:, jf] = round_down(l_lo[:, p.cable] + d_lo[:, p.cable])
                r_hi[:, jf] = round_up(l_hi[:, p.cable] + d_hi[:, p.cable])
                n_lo[:, jf], n_hi[:, jf] = l_lo[:, p.cable], l_hi[:, p.cable]
            else:
                je = [j for j, q in enumerate(self.ext.parameters)
                      if q.kind == "E" and q.cable == p.cable][0]
                r_lo[:, jf], r_hi[:, jf] = lo[:, je], hi[:, je]
                n_lo[:, jf] = n_hi[:, jf] = self.e_nominal[p.cable]
        return r_lo, r_hi, n_lo, n_hi

    def _start_point(self):
        top = self.centre_full()
        _, okp, t = self.prove(self.nominal_y[None], top[None])
        return top, t, bool(okp[0]), "the nominal solution at the centre of the length box"

    def centre_full(self) -> np.ndarray:
        out = np.empty(self.space.m)
        for jf, p in enumerate(self.space.parameters):
            out[jf] = self.centre[p.cable] if p.kind == "L0" else self.e_nominal[p.cable]
        return out

    def _nearest_vertex_guess(self, p):
        return self.nominal_y.copy()

    # -- main loop ---------------------------------------------------------------
    def run(self) -> VerificationResult:
        ext = self.ext
        n_obj = len(self.objs)
        best = np.full((n_obj, 2), -np.inf)
        best_pt: list[list] = [[None, None] for _ in range(n_obj)]
        items = [(oi, si, ext.lower.copy(), ext.upper.copy(), -1, -1)
                 for oi in range(n_obj) for si in range(2)]
        ub_max = np.full((n_obj, 2), -np.inf)
        open_count = np.zeros((n_obj, 2), dtype=int)
        boxes_side = np.zeros((n_obj, 2), dtype=int)
        reason = ""
        rounds = 0
        while items:
            reason = self.over_budget()
            if reason:
                break
            rounds += 1
            batch, items = items[:CHUNK], items[CHUNK:]
            lo = np.array([b[2] for b in batch])
            hi = np.array([b[3] for b in batch])
            r_lo, r_hi, n_lo, n_hi = self.full_boxes(lo, hi)
            e1 = self.enclose(r_lo, r_hi, np.array([b[4] for b in batch]))
            e2 = self.enclose(n_lo, n_hi, np.array([b[5] for b in batch]))
            for b in batch:
                boxes_side[b[0], b[1]] += 1
            failed = (e1 < 0) | (e2 < 0)
            nxt = []
            for k in np.flatnonzero(failed):
                halves = self._split_widest(lo[k], hi[k], 2, self.ext.upper - self.ext.lower)
                if len(halves) < 2:               # a point whose enclosure failed
                    self.stuck.append((batch[k][0], batch[k][1]))
                    continue
                for clo, chi in halves:
                    nxt.append((batch[k][0], batch[k][1], clo, chi, batch[k][4], batch[k][5]))
            okk = np.flatnonzero(~failed)
            if okk.size:
                nxt += self._bound(batch, okk, lo, hi, e1, e2, best, best_pt, ub_max)
            items = nxt + items
        for b in items:
            open_count[b[0], b[1]] += 1
        return self._result(best, best_pt, ub_max, open_count, boxes_side, reason, rounds,
                            {}, "length box", {"parameters": [p.name for p in ext.parameters]})

    def _points(self, pe):
        """Full-space real point boxes [lo, hi] and exact nominal points of extended
        points pe (K, m)."""
        r_lo, r_hi, n_lo, _ = self.full_boxes(pe, pe)
        return r_lo, r_hi, n_lo

    def _bound(self, batch, okk, lo_all, hi_all, e1, e2, best, best_pt, ub_max) -> list:
        ext, m = self.ext, self.ext.m
        dof, n = self.dof, self.n
        sides = np.array([-1.0, 1.0])
        k_n = len(okk)
        lo, hi = lo_all[okk], hi_all[okk]
        objs_k = np.array([batch[k][0] for k in okk])
        side_k = np.array([batch[k][1] for k in okk])
        sign_k = sides[side_k]
        ids1, ids2 = e1[okk], e2[okk]
        y1, d1 = self.hulls(ids1)
        y2, d2 = self.hulls(ids2)
        r_lo, r_hi, n_lo, n_hi = self.full_boxes(lo, hi)
        l0_lo, _ = self.space.cable_parameters(r_lo)
        l0_hi, _ = self.space.cable_parameters(r_hi)
        l0_real = IA(np.minimum(l0_lo, l0_hi), np.maximum(l0_lo, l0_hi))
        g_lo, g_hi = np.empty((k_n, m)), np.empty((k_n, m))
        for oi in np.unique(objs_k):
            sel = np.flatnonzero(objs_k == oi)
            obj = self.objs[oi]
            gf = _objective_gradient(obj, self.space, y1[sel], d1[sel], l0_real[sel],
                                     self.ires.weight, dof, n)          # (K, m_full)
            cols = []
            for role, jf in self.ext_role:
                c = gf[:, jf]
                if role == "l" and obj.kind == "pose":
                    c = c - d2[sel][:, obj.index, jf]
                cols.append(c)
            g = IA(np.stack([c.lo for c in cols], -1), np.stack([c.hi for c in cols], -1))
            g = g * sign_k[sel][:, None]
            g_lo[sel], g_hi[sel] = g.lo, g.hi
        pos, neg = g_lo > 0, g_hi < 0
        is_e = np.array([p.kind == "E" for p in ext.parameters])
        up_p = np.where(is_e, ~pos, pos)
        fixed = pos | neg | (lo == hi)
        qb = q_box(ext, lo, hi)
        pe = box_centres(ext, lo, hi)
        pe = np.clip(np.where(pos | neg, np.where(up_p, hi, lo), pe), lo, hi)
        qe = q_box(ext, pe, pe)
        dist = np.maximum(round_up(qb.hi - qe.lo), round_up(qe.hi - qb.lo))
        mag = np.maximum(np.abs(g_lo), np.abs(g_hi))
        slack = np.where(fixed, 0.0, round_up(mag * dist))
        slack_sum = round_up(np.sum(slack, axis=1) * (1.0 + 4.0 * m * 2.0 ** -52))
        # proofs at the real point (tiny rest-length box) and at the nominal point
        pr_lo, pr_hi, pn = self._points(pe)
        guess1 = self.predict(ids1, pr_lo)
        guess2 = self.predict(ids2, pn)
        _, ok1, t1 = self.prove(guess1, pr_lo, pr_hi)
        _, ok2, t2 = self.prove(guess2, pn)
        linked = (ok1 & self.in_tube(ids1, t1, pr_lo, pr_hi) & ok2
                  & self.in_tube(ids2, t2, pn))
        self.boxes += k_n
        l0p_lo, _ = self.space.cable_parameters(pr_lo)
        l0p_hi, _ = self.space.cable_parameters(pr_hi)
        l0_pt = IA(np.minimum(l0p_lo, l0p_hi), np.maximum(l0p_lo, l0p_hi))
        pv_lo, pv_hi, hv_hi = np.empty(k_n), np.empty(k_n), np.empty(k_n)
        zero = np.zeros(dof)
        for oi in np.unique(objs_k):
            sel = np.flatnonzero(objs_k == oi)
            obj = self.objs[oi]
            if obj.kind == "pose":
                v = t1[sel][:, obj.index] - t2[sel][:, obj.index]
                vh = y1[sel][:, obj.index] - y2[sel][:, obj.index]
            else:
                v = _objective_value(obj, t1[sel], l0_pt[sel], self.ires.weight, zero, dof, n)
                vh = _objective_value(obj, y1[sel], l0_real[sel], self.ires.weight, zero,
                                      dof, n)
            v = v * sign_k[sel]
            vh = vh * sign_k[sel]
            pv_lo[sel], pv_hi[sel], hv_hi[sel] = v.lo, v.hi, vh.hi
        ub_pt = round_up(pv_hi + slack_sum)
        out = []
        for j, k in enumerate(okk):
            oi, si = objs_k[j], side_k[j]
            if linked[j]:
                ub = min(float(ub_pt[j]), float(hv_hi[j]))
                if pv_lo[j] > best[oi, si]:
                    best[oi, si], best_pt[oi][si] = float(pv_lo[j]), pe[j].tolist()
            else:
                ub = float(hv_hi[j])
            for a, b in self._close_or_split(oi, si, ub, bool(linked[j]), fixed[j],
                                             pos[j] | neg[j], lo[j], hi[j], pe[j], slack[j],
                                             best, ub_max, ext.upper - ext.lower):
                out.append((oi, si, a, b, ids1[j], ids2[j]))
        return out


def verify_length_box(robot: RobotModel, uncertainty: UncertaintyModel, l_lo, l_hi,
                      nominal_y: np.ndarray, alpha: float, budget: Budget | None = None,
                      objectives: list[Objective] | None = None) -> VerificationResult:
    """Bound the pose error ``X_r(l + d, E) - X_n(l)`` and the real tensions over the
    box of nominal rest lengths ``[l_lo, l_hi]`` (n,) (m), the length tolerances and
    moduli of ``uncertainty``; ``nominal_y`` a solution at the centre of the box with
    the nominal moduli (the branch)."""
    if not (np.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha must be a positive number, got {alpha!r}")
    if not robot.planar:
        raise ValueError("length boxes are implemented for planar robots only (the "
                         "orientation error of a spatial robot is not a difference)")
    l_lo, l_hi = np.asarray(l_lo, float), np.asarray(l_hi, float)
    if np.any(l_lo > l_hi):
        raise ValueError("length box: need l_lo <= l_hi")
    ver = _LengthBoxVerifier(robot, uncertainty, l_lo, l_hi, np.asarray(nominal_y, float),
                             alpha, budget or Budget(), objectives or objectives_for(robot))
    if ver.ext.m == 0:
        raise ValueError("length box: no uncertain parameter and no box width")
    return ver.run()


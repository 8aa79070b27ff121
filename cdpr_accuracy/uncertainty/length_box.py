"""Step 2 over a box of nominal rest lengths (docs/method.md §9).

The commanded rest lengths ``l`` (m) range over a box ``[l_lo, l_hi]``, the real ones
are ``l + d`` with ``|d_i| <= tol_i``, and the moduli ``E`` (Pa) are uncertain. For
every pose component the verifier bounds ``X_r,k(l + d, E) - X_n,k(l)`` (m, rad) over
the whole box, and every real cable tension (N), to accuracy alpha, with the
branch-and-bound of :mod:`cdpr_accuracy.uncertainty.verify` (§8): a box of the
*extended* parameters ``(l, d, E)`` maps to two boxes of the full space ``(L0, E)``,
``(l + d, E)`` and ``(l, E_n)``, both enclosed on the one branch. Output: a
:class:`~cdpr_accuracy.uncertainty.verify.VerificationResult`.
"""

from __future__ import annotations

import numpy as np

from ..certify.interval import IntervalArray as IA
from ..certify.interval import round_down, round_up
from ..certify.rotation_error import rotation_error
from ..model.parameters import ParameterSpace, UncertainParameter
from ..model.robot import RobotModel, UncertaintyModel
from .branch_and_bound import BranchAndBound, Budget, VerificationResult
from .objectives import Objective, objective_gradient, objective_value, objectives_for
from .paving import WorkItems

__all__ = ["LengthBoxVerifier", "verify_length_box"]

#: the half width (relative to 1 + L0) of the sliver over which a nominal rest length
#: without width is enclosed (m/m)
POINT_PAD = 1e-10


def _extended_space(robot: RobotModel, full: ParameterSpace, l_lo, l_hi, tol):
    """A ParameterSpace-like object over ``(l, d, E)``: rest-length boxes, length
    tolerances and the uncertain moduli (the ``kind`` sets the q coordinate).
    """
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


class LengthBoxVerifier(BranchAndBound):
    """The branch-and-bound over boxes of the extended parameters ``(l, d, E)``: two
    enclosures per work item (real and nominal boxes of the full space), the branch
    through ``nominal_y`` at the centre of the length box, no step-1 candidates.
    """

    links = 2
    new_items_first = True
    no_point_reason = "length box"

    def __init__(self, robot: RobotModel, uncertainty: UncertaintyModel, l_lo: np.ndarray,
                 l_hi: np.ndarray, nominal_y: np.ndarray, alpha: float, budget: Budget,
                 objectives: list[Objective], start_lengths: np.ndarray | None = None):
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
        self.nominal_y = np.asarray(nominal_y, float)
        super().__init__(full, self.ext, nominal_y[:robot.dof], alpha, budget, objectives)
        self.centre = centre
        # the rest lengths (in the box) at which nominal_y solves the nominal statics
        self.start = centre if start_lengths is None else np.asarray(start_lengths, float)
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

    def full_boxes(self, lo: np.ndarray, hi: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(real_lo, real_hi, nominal_lo, nominal_hi) full-space boxes (K, m_full) of
        extended boxes ``[lo, hi]`` (K, m).
        """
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

    def start_full(self) -> np.ndarray:
        """The full-space point (m_full,) of the start lengths (default the centre of
        the length box), nominal E.
        """
        out = np.empty(self.space.m)
        for jf, p in enumerate(self.space.parameters):
            out[jf] = self.start[p.cable] if p.kind == "L0" else self.e_nominal[p.cable]
        return out

    # -- the orientation error of a spatial robot -----------------------------------
    def is_rotation(self, obj: Objective) -> bool:
        """Whether ``obj`` is a component of the orientation error of a spatial robot,
        ``log(R_r R_n^T)``, not a difference of unknowns.
        """
        return obj.kind == "pose" and self.dof == 6 and obj.index >= 3

    def rotation_gradient(self, k: int, y1: IA, d1: IA, y2: IA, d2: IA) -> list[IA]:
        """The columns (K,) per extended parameter of ``dz_k/dq`` for the orientation
        error ``z = log(exp([a]) exp([b])^T)``, a and b the real and nominal rotation
        unknowns over the hulls ``y1``, ``y2`` (K, N) with derivatives ``d1``, ``d2``
        (K, N, m_full): ``dz/da da/dq + dz/db db/dq``, where only the commanded lengths
        l move the nominal b.
        """
        _, ja, jb = rotation_error(y1[:, 3:6], y2[:, 3:6])
        assert ja is not None and jb is not None
        cols = []
        for role, jf in self.ext_role:
            c = (ja[:, k, :] * d1[:, 3:6, jf]).sum(axis=1)
            if role == "l":
                c = c + (jb[:, k, :] * d2[:, 3:6, jf]).sum(axis=1)
            cols.append(c)
        return cols

    # -- hooks ---------------------------------------------------------------------
    def start_point(self) -> tuple[np.ndarray, IA, bool, str]:
        """The nominal solution at the start lengths (the centre of the length box)."""
        top = self.start_full()
        _, okp, t = self.paving.prove(self.nominal_y[None], top[None])
        return top, t, bool(okp[0]), "the nominal solution at the start of the length box"

    def root_guess(self, p: np.ndarray) -> np.ndarray:
        """The nominal solution at the centre (the only step-free guess), per row of
        ``p`` (K, m).
        """
        return np.repeat(self.nominal_y[None], len(np.atleast_2d(p)), 0)

    def parameter_names(self) -> list[str]:
        """The extended parameters: ``l_<cable>``, ``d_<cable>``, ``E_<cable>``."""
        return [p.name for p in self.ext.parameters]

    def initial_items(self) -> tuple[WorkItems, str]:
        """The whole extended box, for every side."""
        ext, n_obj = self.ext, len(self.objs)
        pairs = [(oi, si) for oi in range(n_obj) for si in range(2)]
        return WorkItems.build([a for a, _ in pairs], [b for _, b in pairs],
                               [ext.lower.copy() for _ in pairs],
                               [ext.upper.copy() for _ in pairs],
                               [(-1, -1) for _ in pairs], ext.m, self.links), ""

    def enclose_items(self, items: WorkItems) -> np.ndarray:
        """The enclosures of the real box ``(l + d, E)`` and of the nominal box
        ``(l, E_n)`` of every item (K, 2).
        """
        r_lo, r_hi, n_lo, n_hi = self.full_boxes(items.lo, items.hi)
        # a nominal rest length without width (a zero-width cable of the length box) is
        # enclosed over a sliver around it: the tube of an exact point can be tighter
        # than the proven box of a point proof there, which then cannot be linked to it
        for jf, p in enumerate(self.space.parameters):
            if p.kind == "L0":
                flat = n_lo[:, jf] == n_hi[:, jf]
                pad = POINT_PAD * (1.0 + np.abs(n_lo[:, jf]))
                n_lo[:, jf] = np.where(flat, round_down(n_lo[:, jf] - pad), n_lo[:, jf])
                n_hi[:, jf] = np.where(flat, round_up(n_hi[:, jf] + pad), n_hi[:, jf])
        e1 = self.paving.enclose(r_lo, r_hi, items.parent[:, 0])
        e2 = self.paving.enclose(n_lo, n_hi, items.parent[:, 1])
        return np.stack([e1, e2], axis=1)

    def bound_items(self, items: WorkItems, eids: np.ndarray) -> WorkItems:
        """The mean-value bound with ``df/dl = G1 - G2``, ``df/dd = G1``, ``df/dE =
        dX_r/dE`` (G1, G2: the gradients at the real and at the nominal box); points
        proven at the exact ``l`` and on the tiny rest-length box around ``l + d``.
        """
        m = self.ext.m
        dof, n = self.dof, self.n
        sides = np.array([-1.0, 1.0])
        k_n = len(items)
        lo, hi = items.lo, items.hi
        objs_k = items.obj
        sign_k = sides[items.side]
        ids1, ids2 = eids[:, 0], eids[:, 1]
        y1, d1 = self.paving.hulls(ids1)
        y2, d2 = self.paving.hulls(ids2)
        r_lo, r_hi, _, _ = self.full_boxes(lo, hi)
        l0_lo, _ = self.space.cable_parameters(r_lo)
        l0_hi, _ = self.space.cable_parameters(r_hi)
        l0_real = IA(np.minimum(l0_lo, l0_hi), np.maximum(l0_lo, l0_hi))
        g_lo, g_hi = np.empty((k_n, m)), np.empty((k_n, m))
        for oi in np.unique(objs_k):
            sel = np.flatnonzero(objs_k == oi)
            obj = self.objs[oi]
            if self.is_rotation(obj):
                cols = self.rotation_gradient(obj.index - 3, y1[sel], d1[sel], y2[sel],
                                              d2[sel])
            else:
                gf = objective_gradient(obj, self.space, y1[sel], d1[sel], l0_real[sel],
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
        mvb = self.mean_value_bound(g_lo, g_hi, lo, hi)
        # proofs at the real point (tiny rest-length box) and at the nominal point
        pr_lo, pr_hi, pn, _ = self.full_boxes(mvb.point, mvb.point)
        guess1 = self.paving.predict(ids1, pr_lo)
        guess2 = self.paving.predict(ids2, pn)
        _, ok1, t1 = self.paving.prove(guess1, pr_lo, pr_hi)
        _, ok2, t2 = self.paving.prove(guess2, pn)
        linked = (ok1 & self.paving.in_tube(ids1, t1, pr_lo, pr_hi) & ok2
                  & self.paving.in_tube(ids2, t2, pn))
        self.bounded += k_n
        l0p_lo, _ = self.space.cable_parameters(pr_lo)
        l0p_hi, _ = self.space.cable_parameters(pr_hi)
        l0_pt = IA(np.minimum(l0p_lo, l0p_hi), np.maximum(l0p_lo, l0p_hi))
        pv_lo, pv_hi, hv_hi = np.empty(k_n), np.empty(k_n), np.empty(k_n)
        zero = np.zeros(dof)
        for oi in np.unique(objs_k):
            sel = np.flatnonzero(objs_k == oi)
            obj = self.objs[oi]
            if self.is_rotation(obj):
                k = obj.index - 3
                v = rotation_error(t1[sel][:, 3:6], t2[sel][:, 3:6], jacobian=False)[0][:, k]
                vh = rotation_error(y1[sel][:, 3:6], y2[sel][:, 3:6], jacobian=False)[0][:, k]
            elif obj.kind == "pose":
                v = t1[sel][:, obj.index] - t2[sel][:, obj.index]
                vh = y1[sel][:, obj.index] - y2[sel][:, obj.index]
            else:
                v = objective_value(obj, t1[sel], l0_pt[sel], self.ires.weight, zero, dof, n)
                vh = objective_value(obj, y1[sel], l0_real[sel], self.ires.weight, zero,
                                     dof, n)
            v = v * sign_k[sel]
            vh = vh * sign_k[sel]
            pv_lo[sel], pv_hi[sel], hv_hi[sel] = v.lo, v.hi, vh.hi
        return self.settle(items, eids, mvb, linked, pv_lo, pv_hi, hv_hi)[0]


def verify_length_box(robot: RobotModel, uncertainty: UncertaintyModel, l_lo, l_hi,
                      nominal_y: np.ndarray, alpha: float, budget: Budget | None = None,
                      objectives: list[Objective] | None = None,
                      start_lengths: np.ndarray | None = None) -> VerificationResult:
    """Bound the pose error ``X_r(l + d, E) - X_n(l)`` and the real tensions over the
    box of nominal rest lengths ``[l_lo, l_hi]`` (n,) (m), the length tolerances and
    moduli of ``uncertainty``; ``nominal_y`` a solution with the nominal moduli at
    ``start_lengths`` (n,) in the box (default its centre): the branch.
    """
    if not (np.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha must be a positive number, got {alpha!r}")
    l_lo, l_hi = np.asarray(l_lo, float), np.asarray(l_hi, float)
    if np.any(l_lo > l_hi):
        raise ValueError("length box: need l_lo <= l_hi")
    if start_lengths is not None and not np.all((l_lo <= start_lengths)
                                                & (start_lengths <= l_hi)):
        raise ValueError("length box: the start lengths lie outside the box")
    ver = LengthBoxVerifier(robot, uncertainty, l_lo, l_hi, np.asarray(nominal_y, float),
                            alpha, budget or Budget(), objectives or objectives_for(robot),
                            start_lengths)
    if ver.ext.m == 0:
        raise ValueError("length box: no uncertain parameter and no box width")
    return ver.run()


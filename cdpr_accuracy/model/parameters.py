"""The uncertain parameters of a robot and the status codes (docs/method.md §5).

:class:`ParameterSpace` is the box of uncertain moduli ``E_<cable>`` (Pa), rest lengths
``L0_<cable>`` (m), anchor and attachment coordinates ``A<c>_<cable>``, ``B<c>_<cable>``
(m), platform mass ``mass`` (kg), centre-of-mass offset ``G<c>`` (m) and external force
``F<c>_ext`` (N) and moment ``M<c>_ext`` (N m, world frame) around the nominal state, in
that (code) order. It maps parameter vectors to what the residual takes: rest lengths
and moduli per cable (:meth:`ParameterSpace.cable_parameters`), the geometry
(:meth:`ParameterSpace.geometry`) and the external wrench
(:meth:`ParameterSpace.wrench`). A *status code* is a sign vector
``S in {-1, +1}^m`` (+1: the parameter at its upper bound), stored as an integer whose
bit j is set when ``S_j = +1``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.robot import WRENCH_NAMES, RobotModel, UncertaintyModel

__all__ = ["UncertainParameter", "ParameterSpace", "CABLE_KINDS", "LOAD_KINDS",
           "GEOMETRY_KINDS"]

#: kinds of the parameters of one cable: modulus (Pa) and rest length (m)
CABLE_KINDS = ("E", "L0")
#: kinds of the parameters of the load: the platform's mass (kg), a component of the
#: external force (N) or of the external moment (N m); the residual is affine in them
LOAD_KINDS = ("mass", "F", "M")
#: kinds of the parameters of the geometry (m): a coordinate of an anchor A (world
#: frame), of an attachment B (platform frame) or of the centre of mass G (platform
#: frame, the offset from the frame's origin)
GEOMETRY_KINDS = ("A", "B", "G")
#: the coordinates of a planar robot's points (x, z) and of a spatial robot's
PLANAR_AXES, SPATIAL_AXES = (0, 2), (0, 1, 2)


@dataclass(frozen=True)
class UncertainParameter:
    """One uncertain parameter: ``kind`` is ``"E"`` (Pa) or ``"L0"`` (m) of ``cable``, or
    ``"mass"`` (kg), ``"F"`` (N) or ``"M"`` (N m) with ``component`` the index (0-5) of
    the external wrench it moves (force x, y, z, moment x, y, z; 2 for the mass, whose
    weight acts along -z); ``cable`` is -1 for the load kinds; or ``"A"``, ``"B"`` (m) of
    ``cable`` or ``"G"`` (m, cable -1), ``component`` the coordinate (0-2: x, y, z).
    """

    name: str
    kind: str
    cable: int
    lower: float
    upper: float
    component: int = -1


class ParameterSpace:
    """The box of uncertain parameters around nominal rest lengths and moduli.

    ``l0_nominal`` (n,) rest lengths (m); ``e_nominal`` (n,) moduli (Pa) used for the
    cables whose modulus is certain.
    """

    def __init__(self, robot: RobotModel, uncertainty: UncertaintyModel,
                 l0_nominal: np.ndarray, e_nominal: np.ndarray | None = None):
        self.robot = robot
        self.uncertainty = uncertainty
        self.l0_nominal = np.asarray(l0_nominal, dtype=float)
        self.e_nominal = (np.asarray(e_nominal, dtype=float) if e_nominal is not None
                          else uncertainty.young_modulus_bounds[:, 1].copy())
        names = robot.cable_names
        params = []
        bounds = uncertainty.young_modulus_bounds
        for i in uncertainty.uncertain_moduli:
            params.append(UncertainParameter(f"E_{names[i]}", "E", int(i),
                                             float(bounds[i, 0]), float(bounds[i, 1])))
        tol = uncertainty.length_tolerance
        for i in uncertainty.uncertain_lengths:
            params.append(UncertainParameter(f"L0_{names[i]}", "L0", int(i),
                                             float(self.l0_nominal[i] - tol[i]),
                                             float(self.l0_nominal[i] + tol[i])))
        axes = PLANAR_AXES if robot.planar else SPATIAL_AXES
        for kind, tol_all, pts in (("A", uncertainty.anchor_tolerance, robot.anchors),
                                   ("B", uncertainty.attachment_tolerance, robot.attachments)):
            if tol_all is None:
                continue
            for i in range(robot.n_cables):
                for c in axes:
                    t = float(tol_all[i, c])
                    if t > 0:
                        params.append(UncertainParameter(
                            f"{kind}{'xyz'[c]}_{names[i]}", kind, i, float(pts[i, c]) - t,
                            float(pts[i, c]) + t, c))
        if uncertainty.uncertain_mass:
            assert uncertainty.mass_bounds is not None
            lo, hi = (float(v) for v in uncertainty.mass_bounds)
            params.append(UncertainParameter("mass", "mass", -1, lo, hi, 2))
        if uncertainty.center_of_mass_tolerance is not None:
            for c in axes:
                t = float(uncertainty.center_of_mass_tolerance[c])
                if t > 0:
                    params.append(UncertainParameter(f"G{'xyz'[c]}", "G", -1, -t, t, c))
        for k in uncertainty.uncertain_wrench:
            b = uncertainty.external_force if k < 3 else uncertainty.external_moment
            assert b is not None
            params.append(UncertainParameter(WRENCH_NAMES[k], "F" if k < 3 else "M", -1,
                                             float(b[k % 3, 0]), float(b[k % 3, 1]), k))
        self.parameters = tuple(params)
        #: indices of the load parameters (mass, force, moment)
        self.load_indices = np.array([j for j, q in enumerate(params) if q.kind in LOAD_KINDS],
                                     dtype=np.int64)
        #: index of the mass parameter (None: the mass is certain)
        self.mass_index = next((j for j, q in enumerate(params) if q.kind == "mass"), None)
        #: indices of the geometry parameters (anchors, attachments, centre of mass)
        self.geometry_indices = np.array([j for j, q in enumerate(params)
                                          if q.kind in GEOMETRY_KINDS], dtype=np.int64)

    @property
    def m(self) -> int:
        """Number of uncertain parameters."""
        return len(self.parameters)

    @property
    def names(self) -> list[str]:
        """Parameter names, in code order (``E_<cable>``, ``L0_<cable>``,
        ``A<c>_<cable>``, ``B<c>_<cable>``, ``mass``, ``G<c>``, ``F<c>_ext``,
        ``M<c>_ext``).
        """
        return [p.name for p in self.parameters]

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds (m,) (Pa, m)."""
        return np.array([p.lower for p in self.parameters])

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds (m,) (Pa, m)."""
        return np.array([p.upper for p in self.parameters])

    def signs(self, codes) -> np.ndarray:
        """Sign vectors (B, m) in {-1, +1} of integer codes (B,)."""
        codes = np.asarray(codes, dtype=np.int64).reshape(-1)
        bits = (codes[:, None] >> np.arange(self.m)) & 1
        return (2 * bits - 1).astype(np.int8)

    def values_at_codes(self, codes) -> np.ndarray:
        """Parameter vectors (B, m) at the vertices given by integer codes."""
        s = self.signs(codes)
        return np.where(s > 0, self.upper, self.lower)

    def cable_parameters(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rest lengths (B, n) and moduli (B, n) for parameter vectors p (B, m)."""
        p = np.atleast_2d(np.asarray(p, dtype=float))
        batch = p.shape[0]
        l0 = np.tile(self.l0_nominal, (batch, 1))
        e = np.tile(self.e_nominal, (batch, 1))
        for j, par in enumerate(self.parameters):
            if par.kind == "E":
                e[:, par.cable] = p[:, j]
            elif par.kind == "L0":
                l0[:, par.cable] = p[:, j]
        return l0, e

    @property
    def has_geometry(self) -> bool:
        """True when some parameter is a coordinate of an anchor, attachment or the
        centre of mass.
        """
        return bool(self.geometry_indices.size)

    def geometry(self, p: np.ndarray) -> dict[str, np.ndarray]:
        """The per-row geometry at parameter vectors p (B, m) as keyword arguments of
        :meth:`~cdpr_accuracy.kinematics.residual.Residual.evaluate`: ``anchors``,
        ``attachments`` (B, n, 3) and ``com`` (B, 3) (m), those the parameters move
        (with ``com`` the ``com_mass`` (B,), kg); empty without geometry parameters.
        """
        if not self.has_geometry:
            return {}
        p = np.atleast_2d(np.asarray(p, dtype=float))
        batch = p.shape[0]
        kinds = {self.parameters[j].kind for j in self.geometry_indices}
        out: dict[str, np.ndarray] = {}
        if "A" in kinds:
            out["anchors"] = np.tile(np.asarray(self.robot.anchors, float), (batch, 1, 1))
        if "B" in kinds:
            out["attachments"] = np.tile(np.asarray(self.robot.attachments, float),
                                         (batch, 1, 1))
        if "G" in kinds:
            out["com"] = np.zeros((batch, 3))
            # the whole weight acts at the centre of mass: its moment takes the mass
            out["com_mass"] = (np.full(batch, float(self.robot.mass)) if self.mass_index is None
                               else p[:, self.mass_index].copy())
        for j in self.geometry_indices:
            par = self.parameters[j]
            if par.kind == "G":
                out["com"][:, par.component] = p[:, j]
            else:
                key = "anchors" if par.kind == "A" else "attachments"
                out[key][:, par.cable, par.component] = p[:, j]
        return out

    def residual_inputs(self, p: np.ndarray) -> dict[str, Any]:
        """Keyword arguments of the residual's ``evaluate`` at parameter vectors p
        (B, m) beyond the rest lengths and moduli: the external wrench
        (:meth:`wrench`) and the geometry (:meth:`geometry`), those the parameters set.
        """
        out: dict[str, Any] = dict(self.geometry(p))
        w = self.wrench(p)
        if w is not None:
            out["wrench"] = w
        return out

    @property
    def has_load(self) -> bool:
        """True when some parameter is a load parameter (mass, force, moment)."""
        return bool(self.load_indices.size)

    def wrench(self, p: np.ndarray) -> np.ndarray | None:
        """External wrenches (B, 6) (N, N m; world frame, see
        :attr:`~cdpr_accuracy.model.robot.RobotModel.external_wrench`) at parameter
        vectors p (B, m), the change of the platform's weight from the robot's mass
        included; None without load parameters (the robot's own wrench holds).
        """
        if not self.has_load:
            return None
        p = np.atleast_2d(np.asarray(p, dtype=float))
        w = np.tile(np.asarray(self.robot.external_wrench, float), (p.shape[0], 1))
        # the force and moment components first: the mass adds to the vertical force
        for j in self.load_indices:
            par = self.parameters[j]
            if par.kind != "mass":
                w[:, par.component] = p[:, j]
        for j in self.load_indices:
            if self.parameters[j].kind == "mass":
                w[:, 2] -= (p[:, j] - self.robot.mass) * self.robot.gravity
        return w

    def load_columns(self) -> np.ndarray:
        """dH/dp (N, m) of the load parameters (zero columns for the cable kinds): a
        force or moment component enters its equilibrium row with 1, the mass the
        vertical force row with ``-g`` (the residual is affine in them).
        """
        robot = self.robot
        n, dof = robot.n_cables, robot.dof
        rows = {0: 0, 2: 1, 4: 2} if robot.planar else {k: k for k in range(6)}
        out = np.zeros((2 * n + dof, self.m))
        for j in self.load_indices:
            par = self.parameters[j]
            out[2 * n + rows[par.component], j] = (-robot.gravity if par.kind == "mass"
                                                    else 1.0)
        return out

    def nominal_vector(self) -> np.ndarray:
        """Parameter vector (m,) of the nominal state."""
        w = np.asarray(self.robot.external_wrench, float)
        return np.array([self.e_nominal[p.cable] if p.kind == "E"
                         else self.l0_nominal[p.cable] if p.kind == "L0"
                         else self.robot.mass if p.kind == "mass"
                         else float(self.robot.anchors[p.cable, p.component]) if p.kind == "A"
                         else float(self.robot.attachments[p.cable, p.component])
                         if p.kind == "B" else 0.0 if p.kind == "G"
                         else w[p.component] for p in self.parameters])

"""Step 1: the walk over all 2^m status codes (MODEL.md section 4).

The nominal state is first moved to the vertex "all +1" by certified continuation
(moduli already sit at their upper bounds; rest lengths move from nominal to
nominal + tolerance). The hypercube is then visited breadth-first by layers: every
code of layer k (k parameters at their lower bound) is continued from its
neighbour in layer k-1 obtained by raising its lowest lowered parameter, and a
whole layer is solved as one batch. The min and max over the codes of every pose
component and tension are the *candidate* extrema of step 2.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..kinematics.residual import Residual, rotation_log, rotation_matrix
from ..kinematics.solvers import MIN_FX, KinematicsResult
from .continuation import Certifier, continue_batch
from .parameters import ParameterSpace

__all__ = ["ExtremalWalk", "WalkResult", "pose_error"]


def pose_error(res: Residual, pose: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """``X_r - X_n`` per dof (B, dof): position difference in the world frame; the
    orientation part is ``theta_r - theta_n`` (planar) or the rotation vector of
    ``R_r R_n^T`` (spatial, world frame)."""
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
    extrema likewise (n,).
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
    lower: np.ndarray
    upper: np.ndarray
    lower_code: np.ndarray
    upper_code: np.ndarray
    tau_a_min: np.ndarray
    tau_a_max: np.ndarray
    tau_b_min: np.ndarray
    tau_b_max: np.ndarray
    stats: dict = field(default_factory=dict)
    elapsed: float = 0.0


class ExtremalWalk:
    """Visit every status code of a :class:`ParameterSpace` from a nominal solution."""

    def __init__(self, space: ParameterSpace, nominal: KinematicsResult,
                 certifier: Certifier | None = None):
        self.space = space
        self.res = Residual(space.robot)
        self.nominal = nominal
        self.certifier = certifier

    def run(self) -> WalkResult:
        t0 = time.perf_counter()
        space, res = self.space, self.res
        m = space.m
        if m > 24:
            raise ValueError(f"{m} uncertain parameters: 2^{m} codes is too many for the walk")
        n_codes = 1 << m
        full = n_codes - 1
        y = np.full((n_codes, res.size), np.nan)
        solved = np.zeros(n_codes, dtype=bool)
        stats = {"steps": 0, "halvings": 0, "newton_iterations": 0, "certified_steps": 0}
        messages = []

        def account(cr):
            stats["steps"] += cr.steps
            stats["halvings"] += cr.halvings
            stats["newton_iterations"] += cr.newton_iterations
            stats["certified_steps"] += cr.certified_steps
            if cr.message:
                messages.append(cr.message)

        # move the nominal parameters to the vertex "all +1"
        p_nom = space.nominal_vector()
        p_top = space.upper
        cr = continue_batch(res, space, self.nominal.y[None], p_nom[None], p_top[None],
                            self.certifier)
        account(cr)
        if cr.success[0]:
            y[full] = cr.y[0]
            solved[full] = True
        # breadth-first over layers of lowered parameters
        codes = np.arange(n_codes)
        lowered = m - np.array([bin(c).count("1") for c in codes])
        for k in range(1, m + 1):
            layer = codes[lowered == k]
            # parent: raise the lowest lowered parameter
            low_bit = np.array([(~c & full) & -(~c & full) for c in layer])
            parent = layer | low_bit
            ok_parent = solved[parent]
            layer, parent = layer[ok_parent], parent[ok_parent]
            if layer.size == 0:
                continue
            cr = continue_batch(res, space, y[parent], space.values_at_codes(parent),
                                space.values_at_codes(layer), self.certifier)
            account(cr)
            y[layer[cr.success]] = cr.y[cr.success]
            solved[layer[cr.success]] = True
        return self._summarise(y, solved, stats, messages, time.perf_counter() - t0)

    def _summarise(self, y, solved, stats, messages, elapsed) -> WalkResult:
        space, res = self.space, self.res
        n_codes = len(y)
        codes = np.arange(n_codes)
        l0, e = space.cable_parameters(space.values_at_codes(codes))
        pose, fx, fz = res.split(y)
        with np.errstate(invalid="ignore"):
            ev = res.evaluate(np.where(np.isnan(y), 0.0, y), l0, e, jacobian=False)
        tau_a = np.where(solved[:, None], ev.cable.tau_a, np.nan)
        tau_b = np.where(solved[:, None], ev.cable.tau_b, np.nan)
        slack = solved & ~np.all(fx > MIN_FX, axis=1)
        if slack.any():
            messages.append(f"{int(slack.sum())} code(s) reach a slack cable")
            solved = solved & ~slack
        err = np.where(solved[:, None], pose_error(res, np.nan_to_num(pose), self.nominal.pose),
                       np.nan)
        success = bool(solved.all())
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
            status, message = "ok", "all codes solved"
        else:
            status = "incomplete"
            message = (f"{int((~solved).sum())} of {n_codes} codes unknown: "
                       + "; ".join(dict.fromkeys(messages)))
        return WalkResult(
            success=success, status=status, message=message,
            parameter_names=space.names, codes=codes, signs=space.signs(codes), y=y,
            pose=pose, error=err, tau_a=tau_a, tau_b=tau_b, solved=solved,
            certified_path=self.certifier is not None and success,
            lower=lower, upper=upper, lower_code=codes[lo_i], upper_code=codes[hi_i],
            tau_a_min=ta_min, tau_a_max=ta_max, tau_b_min=tb_min, tau_b_max=tb_max,
            stats=stats, elapsed=elapsed)

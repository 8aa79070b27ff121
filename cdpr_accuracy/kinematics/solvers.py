"""Direct kinematics and the result type of every kinematics solver (docs/method.md §4).

:func:`solve_direct_kinematics`: pose and forces from rest lengths (m), damped Newton
on the one residual with a homotopy fallback. Failures are values: every solver (the
inverse kinematics too, :mod:`cdpr_accuracy.kinematics.inverse`) returns a
:class:`KinematicsResult` with ``success``, a ``status``, a ``message`` and iteration
counts, in the manner of ``scipy.optimize.OptimizeResult``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares, nnls

from ..model.robot import CableSpec, RobotModel
from . import compiled
from .residual import Residual

__all__ = ["MIN_FX", "KinematicsResult", "check_taut", "failed_result",
           "result_from_y", "scaled_robot", "solve_direct_kinematics", "straight_line_forces",
           "validate_vector", "validate_with_moduli"]

# Below this horizontal force (N) a cable counts as vertical or slack: the Irvine
# model degenerates and the solution is reported, never used.
MIN_FX = 1e-9


def _empty() -> np.ndarray:
    return np.empty(0)


@dataclass
class KinematicsResult:
    """Result of a DK/IK solve. Units: m, rad, N, Pa.

    ``pose`` in the robot's dof order; ``fx``/``fz`` the forces on the cables at B;
    ``lengths`` the rest lengths L0; ``tau_a``/``tau_b`` the tensions at the winch
    exit point A and at the platform attachment B; ``y`` the packed unknowns of the
    residual. ``status`` is one of ``converged``, ``slack``, ``vertical``,
    ``singular``, ``max_iterations``, ``invalid_input``, ``inconsistent``. The arrays
    of a failed solve are empty.
    """

    success: bool
    status: str
    message: str
    pose: np.ndarray = field(default_factory=_empty)
    fx: np.ndarray = field(default_factory=_empty)
    fz: np.ndarray = field(default_factory=_empty)
    lengths: np.ndarray = field(default_factory=_empty)
    young_moduli: np.ndarray = field(default_factory=_empty)
    tau_a: np.ndarray = field(default_factory=_empty)
    tau_b: np.ndarray = field(default_factory=_empty)
    y: np.ndarray = field(default_factory=_empty)
    iterations: int = 0
    residual_norm: float = float("nan")
    redundancy: str = ""


def failed_result(status: str, message: str, **kw: Any) -> KinematicsResult:
    """A failed :class:`KinematicsResult` with ``status`` and ``message``."""
    return KinematicsResult(False, status, message, **kw)


def straight_line_forces(robot: RobotModel, pose: np.ndarray,
                         min_tension: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Initial guess of (Fx, Fz) at ``pose`` from straight cables.

    The tensions t solve ``min ||t||^2`` subject to the platform equilibrium under its
    weight and the robot's external wrench (in the
    least-squares sense when it has no exact solution) and ``t >= t_min``, with
    ``t_min`` the larger of ``min_tension`` (N) and twice the cable's weight, so
    that the guess does not describe wildly sagging cables.
    """
    res = Residual(robot)
    b, _ = res.platform_points(np.asarray(pose, float)[None])
    b = b[0]
    delta = b - robot.anchors
    length = np.linalg.norm(delta, axis=1)
    d = delta / length[:, None]                       # unit vector A -> B
    rb = b - res.spatial_pose(np.asarray(pose, float)[None])[0, 0:3]
    wrench = np.concatenate([-d.T, np.cross(rb, -d).T], axis=0)   # per unit tension
    # the cables carry the weight and the external wrench: sum f_i = m g e_z - F and
    # sum (R b_i) x f_i = -M
    g = (np.array([0, 0, robot.mass * robot.gravity, 0, 0, 0], dtype=float)
         - np.asarray(robot.external_wrench, float))
    if robot.planar:
        wrench, g = wrench[[0, 2, 4]], g[[0, 2, 4]]
    t_min = np.maximum(min_tension, 2.0 * robot.weights * length)
    # t = t_min + tau, tau >= 0: nnls on [rho W; I] tau ~ [rho (g - W t_min); -t_min]
    rho = 1e3
    lhs = np.vstack([rho * wrench, np.eye(len(t_min))])
    rhs = np.concatenate([rho * (g - wrench @ t_min), -t_min])
    tau, _ = nnls(lhs, rhs, maxiter=50 * len(t_min))
    t = t_min + tau
    horiz = np.hypot(delta[:, 0], delta[:, 1])
    return t * horiz / length, t * delta[:, 2] / length


def check_taut(fx: np.ndarray, horizontal: np.ndarray, names) -> str:
    """Empty string when every cable is taut and not vertical, else the reason."""
    bad = [names[i] for i in np.flatnonzero(~(fx > MIN_FX))]
    if bad:
        return f"slack cable(s) {', '.join(bad)}: horizontal force at B <= {MIN_FX:g} N"
    vert = [names[i] for i in np.flatnonzero(~(horizontal > 1e-12))]
    if vert:
        return f"vertical cable(s) {', '.join(vert)}: the cable plane is undefined"
    return ""


def _newton(res: Residual, y0: np.ndarray, l0: np.ndarray, young: np.ndarray,
            tol: float, max_iter: int):
    """Damped Newton on H(y) = 0 for one problem; returns (y, iterations, status, msg).
    H and its Jacobian come from the compiled kernel when it is enabled
    (:mod:`~cdpr_accuracy.kinematics.compiled`), else from ``res``.
    """
    if compiled.ENABLED:
        geom = compiled.robot_geometry(res.robot)
        l0_b, young_b = l0[None], young[None]

        def evaluate(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            h, jac = compiled.residual(geom, y[None], l0_b, young_b)[:2]
            return h[0], jac[0]
    else:
        def evaluate(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            ev = res.evaluate(y[None], l0[None], young[None])
            return ev.h[0], ev.dh_dy()[0]
    y = y0.copy()
    h, jac = evaluate(y)
    norm = np.linalg.norm(h)
    if not np.isfinite(norm):
        return y, 0, "slack", "residual not finite at the initial guess (slack cable)"
    for it in range(1, max_iter + 1):
        try:
            step = np.linalg.solve(jac, -h)
        except np.linalg.LinAlgError:
            return y, it, "singular", "singular Jacobian (singular configuration)"
        if not np.all(np.isfinite(step)):
            return y, it, "singular", "singular Jacobian (singular configuration)"
        lam = 1.0
        while lam > 1e-6:
            y_new = y + lam * step
            h_new, jac_new = evaluate(y_new)
            n_new = np.linalg.norm(h_new)
            if np.isfinite(n_new) and n_new < (1.0 - 1e-4 * lam) * norm or n_new < tol:
                break
            lam *= 0.5
        else:
            return y, it, "max_iterations", ("Newton line search failed: no decrease of the "
                                             "residual (no equilibrium near the initial guess)")
        y, h, jac, norm = y_new, h_new, jac_new, n_new
        if norm < tol or np.max(np.abs(lam * step)) < 1e-15 * (1 + np.max(np.abs(y))):
            return y, it, "converged", "converged"
    return y, max_iter, "max_iterations", f"no convergence in {max_iter} iterations"


def result_from_y(res: Residual, y: np.ndarray, l0: np.ndarray, young: np.ndarray,
                  status: str, message: str, it: int, redundancy: str = "") -> KinematicsResult:
    """The :class:`KinematicsResult` of the unknowns ``y`` at rest lengths ``l0`` (m)
    and moduli ``young`` (Pa): tensions, residual norm, and the taut-cable check.
    """
    ev = res.evaluate(y[None], l0[None], young[None], jacobian=False)
    pose, fx, fz = res.split(y)
    norm = float(np.linalg.norm(ev.h[0]))
    ok = status == "converged"
    if ok:
        why = check_taut(fx, ev.horizontal[0], res.robot.cable_names)
        if why:
            ok, status, message = False, ("vertical" if "vertical" in why else "slack"), why
    return KinematicsResult(ok, status, message, pose=pose.copy(), fx=fx.copy(),
                            fz=fz.copy(), lengths=np.array(l0, float),
                            young_moduli=np.array(young, float),
                            tau_a=ev.cable.tau_a[0].copy(), tau_b=ev.cable.tau_b[0].copy(),
                            y=y.copy(), iterations=it, residual_norm=norm,
                            redundancy=redundancy)


def validate_vector(v: Any, size: int, what: str, positive: bool = False
                     ) -> tuple[np.ndarray, str]:
    """``v`` as a float vector of ``size`` values, and "" or why it is not one (the
    vector is then empty).
    """
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return np.empty(0), f"{what}: must be {size} numbers, got {v!r}"
    if arr.ndim != 1:
        return np.empty(0), f"{what}: must be a flat list of {size} numbers, got shape {arr.shape}"
    if arr.size != size:
        return np.empty(0), f"{what}: expected {size} values, got {arr.size}"
    if not np.all(np.isfinite(arr)):
        return np.empty(0), f"{what}: contains NaN or infinity"
    if positive and np.any(arr <= 0):
        i = int(np.flatnonzero(arr <= 0)[0])
        return np.empty(0), f"{what}[{i}]: must be positive, got {arr[i]!r}"
    return arr, ""


def validate_with_moduli(robot: RobotModel, v: Any, size: int, what: str,
                         young_moduli: ArrayLike | None, positive: bool = False
                         ) -> tuple[np.ndarray, np.ndarray, str]:
    """A solver's input vector ``v`` (:func:`validate_vector`) and the moduli to use
    (Pa: ``young_moduli`` validated, or the robot's nominal ones), and "" or why either
    is invalid (the vector's reason first).
    """
    arr, why = validate_vector(v, size, what, positive)
    if why:
        return arr, np.empty(0), why
    young = robot.young_moduli if young_moduli is None else young_moduli
    young_arr, why = validate_vector(young, robot.n_cables, "young_moduli", positive=True)
    return arr, young_arr, why


def solve_direct_kinematics(robot: RobotModel, lengths: ArrayLike,
                            young_moduli: ArrayLike | None = None,
                            initial_pose: ArrayLike | None = None,
                            initial_forces: tuple[ArrayLike, ArrayLike] | None = None,
                            tol: float = 1e-11, max_iter: int = 60) -> KinematicsResult:
    """Equilibrium pose and cable forces for given rest lengths (m).

    ``young_moduli`` (Pa, default: the robot's nominal moduli). The solution is the
    one Newton reaches from ``initial_pose`` (default: least-squares fit of straight
    cables of the given lengths, started below the anchors' centroid) with
    ``initial_forces`` ``(fx, fz)`` (default: straight-cable tension distribution).
    """
    n = robot.n_cables
    l0, young, why = validate_with_moduli(robot, lengths, n, "lengths", young_moduli,
                                          positive=True)
    if why:
        return failed_result("invalid_input", why)
    res = Residual(robot)
    if initial_pose is None:
        pose0 = _straight_cable_pose(robot, l0)
    else:
        pose0, why = validate_vector(initial_pose, robot.dof, "initial_pose")
        if why:
            return failed_result("invalid_input", why)
    if initial_forces is None:
        fx0, fz0 = straight_line_forces(robot, pose0)
    else:
        if not isinstance(initial_forces, (tuple, list)) or len(initial_forces) != 2:
            return failed_result("invalid_input", "initial_forces: must be a pair (fx, fz) of "
                                          f"{n}-vectors")
        fx0, why = validate_vector(initial_forces[0], n, "initial_forces fx", positive=True)
        if why:
            return failed_result("invalid_input", why)
        fz0, why = validate_vector(initial_forces[1], n, "initial_forces fz")
        if why:
            return failed_result("invalid_input", why)
    y0 = res.pack(pose0, fx0, fz0)
    y, it, status, msg = _newton(res, y0, l0, young, tol, max_iter)
    if status != "converged" and initial_forces is None:
        # continue from nearly ideal cables (weights and compliances scaled by lam)
        y_h, it_h, status_h, msg_h = _dk_homotopy(robot, y0, l0, young, tol, max_iter)
        it += it_h
        if status_h == "converged":
            y, status, msg = y_h, status_h, "converged (continuation in cable weight and "\
                                            "compliance from nearly ideal cables)"
    return result_from_y(res, y, l0, young, status, msg, it)


def _dk_homotopy(robot, y0, l0, young, tol, max_iter, lam0: float = 1.0 / 64):
    """DK along lam: lam0 -> 1, cable weights and compliances scaled by lam."""
    lam, step, y, total = lam0, lam0, y0, 0
    rob = scaled_robot(robot, lam)
    y, it, status, msg = _newton(Residual(rob), y, l0, young / lam, tol, max_iter)
    total += it
    if status != "converged":
        return y, total, status, f"nearly ideal cables: {msg}"
    while lam < 1.0:
        lam_new = min(1.0, lam + step)
        rob = scaled_robot(robot, lam_new)
        y_new, it, status, msg = _newton(Residual(rob), y, l0, young / lam_new, tol, max_iter)
        total += it
        if status == "converged" and np.all(Residual(rob).split(y_new)[1] > MIN_FX):
            y, lam, step = y_new, lam_new, min(2 * step, 0.5)
        else:
            step *= 0.5
            if step < 1e-4:
                return y, total, status, f"continuation stopped at lam = {lam:.4f}: {msg}"
    return y, total, "converged", "converged"


_FD_STEP = float(np.finfo(float).eps) ** 0.5


def _straight_cable_pose(robot: RobotModel, l0: np.ndarray) -> np.ndarray:
    """Pose whose straight-cable distances best match the rest lengths (guess)."""
    res = Residual(robot)
    c = robot.anchors.mean(axis=0)

    def batch(poses):
        b, _ = res.platform_points(poses)
        return np.linalg.norm(b - robot.anchors, axis=-1) - l0

    def fun(p):
        return batch(p[None])[0]

    def jac(p):
        # scipy's '2-point' differences (same steps), evaluated in one batched call
        h = _FD_STEP * np.where(p >= 0.0, 1.0, -1.0) * np.maximum(1.0, np.abs(p))
        h = (p + h) - p
        f = batch(np.vstack([p[None], p[None] + np.diag(h)]))
        return ((f[1:] - f[0]) / h[:, None]).T

    if robot.planar:
        start = np.zeros(robot.dof)
        start[0], start[1] = c[0], c[2] - 0.1 * np.ptp(robot.anchors[:, 2] + 1.0)
        return least_squares(fun, start, jac=jac).x
    # Spatial: with (nearly) coplanar anchors the distance fit has a mirror solution
    # above the anchors with (nearly) the same residual; fits from a few depths below
    # the anchors' centroid, the best one, and among equally good ones the lowest
    # (a platform hangs below its winches).
    fits = []
    for depth in (0.1, 0.5, 0.9):
        start = np.zeros(robot.dof)
        start[0:3] = c - np.array([0.0, 0.0, depth * float(np.mean(l0))])
        sol = least_squares(fun, start, jac=jac)
        fits.append((float(np.linalg.norm(sol.fun)), float(sol.x[2]), sol.x))
    best = min(f[0] for f in fits)
    good = [f for f in fits if f[0] <= best + 1e-6 * (1.0 + float(np.mean(l0)))]
    return min(good, key=lambda f: f[1])[2]


def scaled_robot(robot: RobotModel, lam: float) -> RobotModel:
    """The robot with cable weights scaled by lam and compliances by lam (lam = 0:
    massless inextensible cables, lam = 1: the robot itself).
    """
    if lam == 1.0:
        return robot
    cables = [CableSpec(c.name, c.anchor, c.attachment, c.diameter, c.linear_density * lam,
                        c.young_modulus / lam if lam > 0 else np.inf) for c in robot.cables]
    out = RobotModel.build(robot.name, robot.planar, robot.gravity, robot.mass, cables)
    return out.with_load(robot.mass, robot.external_wrench)

"""Direct and inverse kinematics on the one residual (docs/method.md §4).

:func:`solve_direct_kinematics` (pose and forces from rest lengths, damped Newton)
and :func:`solve_inverse_kinematics` (rest lengths and forces at a pose, with a
redundancy resolution). Failures are values: every solver returns a
:class:`KinematicsResult` with ``success``, a ``status``, a ``message`` and iteration
counts, in the manner of ``scipy.optimize.OptimizeResult``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares, minimize, nnls

from ..model.robot import RobotModel
from ..model.scenario import Redundancy
from .residual import Residual

__all__ = ["KinematicsResult", "solve_direct_kinematics", "solve_inverse_kinematics",
           "straight_line_forces", "check_taut", "MIN_FX"]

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


def _fail(status: str, message: str, **kw) -> KinematicsResult:
    return KinematicsResult(False, status, message, **kw)


def straight_line_forces(robot: RobotModel, pose: np.ndarray,
                         min_tension: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Initial guess of (Fx, Fz) at ``pose`` from straight cables.

    The tensions t solve ``min ||t||^2`` subject to the platform equilibrium (in the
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
    g = np.array([0, 0, robot.mass * robot.gravity, 0, 0, 0], dtype=float)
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
    """Damped Newton on H(y) = 0 for one problem; returns (y, iterations, status, msg)."""
    y = y0.copy()
    ev = res.evaluate(y[None], l0[None], young[None])
    norm = np.linalg.norm(ev.h[0])
    if not np.isfinite(norm):
        return y, 0, "slack", "residual not finite at the initial guess (slack cable)"
    for it in range(1, max_iter + 1):
        try:
            step = np.linalg.solve(ev.dh_dy()[0], -ev.h[0])
        except np.linalg.LinAlgError:
            return y, it, "singular", "singular Jacobian (singular configuration)"
        if not np.all(np.isfinite(step)):
            return y, it, "singular", "singular Jacobian (singular configuration)"
        lam = 1.0
        while lam > 1e-6:
            y_new = y + lam * step
            ev_new = res.evaluate(y_new[None], l0[None], young[None])
            n_new = np.linalg.norm(ev_new.h[0])
            if np.isfinite(n_new) and n_new < (1.0 - 1e-4 * lam) * norm or n_new < tol:
                break
            lam *= 0.5
        else:
            return y, it, "max_iterations", ("Newton line search failed: no decrease of the "
                                             "residual (no equilibrium near the initial guess)")
        y, ev, norm = y_new, ev_new, n_new
        if norm < tol or np.max(np.abs(lam * step)) < 1e-15 * (1 + np.max(np.abs(y))):
            return y, it, "converged", "converged"
    return y, max_iter, "max_iterations", f"no convergence in {max_iter} iterations"


def _result_from_y(res: Residual, y, l0, young, status, message, it, redundancy=""):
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




def _validate_vector(v: Any, size: int, what: str, positive: bool = False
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


def _moduli(robot: RobotModel, young_moduli: ArrayLike | None) -> tuple[np.ndarray, str]:
    """The moduli to use (Pa): the given ones, validated, or the robot's nominal ones."""
    young = robot.young_moduli if young_moduli is None else young_moduli
    return _validate_vector(young, robot.n_cables, "young_moduli", positive=True)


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
    l0, why = _validate_vector(lengths, n, "lengths", positive=True)
    if why:
        return _fail("invalid_input", why)
    young, why = _moduli(robot, young_moduli)
    if why:
        return _fail("invalid_input", why)
    res = Residual(robot)
    if initial_pose is None:
        pose0 = _straight_cable_pose(robot, l0)
    else:
        pose0, why = _validate_vector(initial_pose, robot.dof, "initial_pose")
        if why:
            return _fail("invalid_input", why)
    if initial_forces is None:
        fx0, fz0 = straight_line_forces(robot, pose0)
    else:
        if not isinstance(initial_forces, (tuple, list)) or len(initial_forces) != 2:
            return _fail("invalid_input", "initial_forces: must be a pair (fx, fz) of "
                                          f"{n}-vectors")
        fx0, why = _validate_vector(initial_forces[0], n, "initial_forces fx", positive=True)
        if why:
            return _fail("invalid_input", why)
        fz0, why = _validate_vector(initial_forces[1], n, "initial_forces fz")
        if why:
            return _fail("invalid_input", why)
    y0 = res.pack(pose0, fx0, fz0)
    y, it, status, msg = _newton(res, y0, l0, young, tol, max_iter)
    if status != "converged" and initial_forces is None:
        # continue from nearly ideal cables (weights and compliances scaled by lam)
        y_h, it_h, status_h, msg_h = _dk_homotopy(robot, y0, l0, young, tol, max_iter)
        it += it_h
        if status_h == "converged":
            y, status, msg = y_h, status_h, "converged (continuation in cable weight and "\
                                            "compliance from nearly ideal cables)"
    return _result_from_y(res, y, l0, young, status, msg, it)


def _dk_homotopy(robot, y0, l0, young, tol, max_iter, lam0: float = 1.0 / 64):
    """DK along lam: lam0 -> 1, cable weights and compliances scaled by lam."""
    lam, step, y, total = lam0, lam0, y0, 0
    rob = _scaled_robot(robot, lam)
    y, it, status, msg = _newton(Residual(rob), y, l0, young / lam, tol, max_iter)
    total += it
    if status != "converged":
        return y, total, status, f"nearly ideal cables: {msg}"
    while lam < 1.0:
        lam_new = min(1.0, lam + step)
        rob = _scaled_robot(robot, lam_new)
        y_new, it, status, msg = _newton(Residual(rob), y, l0, young / lam_new, tol, max_iter)
        total += it
        if status == "converged" and np.all(Residual(rob).split(y_new)[1] > MIN_FX):
            y, lam, step = y_new, lam_new, min(2 * step, 0.5)
        else:
            step *= 0.5
            if step < 1e-4:
                return y, total, status, f"continuation stopped at lam = {lam:.4f}: {msg}"
    return y, total, "converged", "converged"


def _straight_cable_pose(robot: RobotModel, l0: np.ndarray) -> np.ndarray:
    """Pose whose straight-cable distances best match the rest lengths (guess)."""
    res = Residual(robot)
    c = robot.anchors.mean(axis=0)

    def fun(p):
        b, _ = res.platform_points(p[None])
        return np.linalg.norm(b[0] - robot.anchors, axis=1) - l0

    if robot.planar:
        start = np.zeros(robot.dof)
        start[0], start[1] = c[0], c[2] - 0.1 * np.ptp(robot.anchors[:, 2] + 1.0)
        return least_squares(fun, start).x
    # Spatial: with (nearly) coplanar anchors the distance fit has a mirror solution
    # above the anchors with (nearly) the same residual; fits from a few depths below
    # the anchors' centroid, the best one, and among equally good ones the lowest
    # (a platform hangs below its winches).
    fits = []
    for depth in (0.1, 0.5, 0.9):
        start = np.zeros(robot.dof)
        start[0:3] = c - np.array([0.0, 0.0, depth * float(np.mean(l0))])
        sol = least_squares(fun, start)
        fits.append((float(np.linalg.norm(sol.fun)), float(sol.x[2]), sol.x))
    best = min(f[0] for f in fits)
    good = [f for f in fits if f[0] <= best + 1e-6 * (1.0 + float(np.mean(l0)))]
    return min(good, key=lambda f: f[1])[2]


def solve_inverse_kinematics(robot: RobotModel, pose: ArrayLike, redundancy: Redundancy,
                             young_moduli: ArrayLike | None = None, tol: float = 1e-11,
                             max_iter: int = 60) -> KinematicsResult:
    """Rest lengths and forces that hold the platform in equilibrium at ``pose``.

    Unknowns: L0, Fx, Fz of every cable (3n) for 2n + dof equations; the robot is
    redundant when n > dof and ``redundancy`` adds the missing equations (see
    :class:`~cdpr_accuracy.model.scenario.Redundancy`). Gauss-Newton on the
    residual of :class:`Residual` with columns for (L0, F).
    """
    n, dof = robot.n_cables, robot.dof
    pose, why = _validate_vector(pose, dof, "pose")
    if why:
        return _fail("invalid_input", why)
    young, why = _moduli(robot, young_moduli)
    if why:
        return _fail("invalid_input", why)
    res = Residual(robot)
    b, _ = res.platform_points(pose[None])
    delta = b[0] - robot.anchors
    horizontal = np.hypot(delta[:, 0], delta[:, 1])
    vert = [robot.cable_names[i] for i in np.flatnonzero(horizontal <= 1e-12)]
    if vert:
        return _fail("vertical", f"vertical cable(s) {', '.join(vert)} at this pose")
    why = _check_redundancy(robot, redundancy)
    if why:
        return _fail("invalid_input", why)
    if redundancy.kind == "min_tension_norm":
        try:
            return _ik_min_tension(robot, res, pose, young, redundancy, tol, max_iter)
        except (np.linalg.LinAlgError, ValueError) as exc:
            return _fail("inconsistent", f"IK with {redundancy.describe()} failed: {exc}")
    idx = np.array([robot.cable_index(c) for c in redundancy.cables], dtype=int)
    values = np.asarray(redundancy.values, dtype=float)
    if 2 * n + dof + len(idx) < 3 * n:
        return _fail("invalid_input",
                     f"{redundancy.describe()} fixes {len(idx)} value(s) but the robot has "
                     f"{n - dof} redundant degree(s) of freedom: underdetermined IK")
    z, status, msg, it = _ik_homotopy(robot, pose, young, redundancy.kind, idx, values, tol,
                                      max_iter)
    l0, fx, fz = z[:n], z[n:2 * n], z[2 * n:]
    if status == "inconsistent":
        msg = f"IK with {redundancy.describe()}: {msg}"
    out = _result_from_y(res, res.pack(pose, fx, fz), l0, young, status, msg, it,
                         redundancy.describe())
    if out.success and np.any(l0 <= 0):
        out.success, out.status, out.message = False, "inconsistent", "negative rest length"
    return out


def _scaled_robot(robot: RobotModel, lam: float) -> RobotModel:
    """The robot with cable weights scaled by lam and compliances by lam (lam = 0:
    massless inextensible cables, lam = 1: the robot itself).
    """
    from ..model.robot import CableSpec

    if lam == 1.0:
        return robot
    cables = [CableSpec(c.name, c.anchor, c.attachment, c.diameter, c.linear_density * lam,
                        c.young_modulus / lam if lam > 0 else np.inf) for c in robot.cables]
    return RobotModel.build(robot.name, robot.planar, robot.gravity, robot.mass, cables)


def _ik_system(res: Residual, pose, young, kind: str, idx, n: int, dof: int):
    """IK equations and Jacobian in z = (L0, Fx, Fz) plus the resolution rows
    ``q(z) - target`` (q = Fz or L0 of the named cables).
    """
    n_eq = 2 * n + dof + len(idx)

    def system(z, target):
        l0, fx, fz = z[:n], z[n:2 * n], z[2 * n:]
        ev = res.evaluate(res.pack(pose, fx, fz)[None], l0[None], young[None],
                          parameter_jacobian=True)
        jac = np.zeros((n_eq, 3 * n))
        assert ev.jac_l0 is not None        # parameter_jacobian=True
        jac[:2 * n + dof, :n] = ev.jac_l0[0]
        jac[:2 * n + dof, n:] = ev.dh_dy()[0][:, dof:]
        col = 2 * n + idx if kind == "fixed_vertical_force" else idx
        jac[2 * n + dof + np.arange(len(idx)), col] = 1.0
        return np.concatenate([ev.h[0], z[col] - target]), jac

    return system


def _gauss_newton(system, z, target, n_unknowns: int, tol: float, max_iter: int):
    """Gauss-Newton with backtracking; returns (z, status, message, iterations)."""
    r, jac = system(z, target)
    norm = np.linalg.norm(r)
    if not np.isfinite(norm):
        return z, "inconsistent", "residual not finite at the initial guess", 0
    if norm < tol:
        return z, "converged", "converged", 0
    for it in range(1, max_iter + 1):
        try:
            step, _, rank, _ = np.linalg.lstsq(jac, -r, rcond=None)
        except np.linalg.LinAlgError:
            return z, "singular", "IK Jacobian: SVD did not converge", it
        if rank < n_unknowns:
            return z, "singular", (f"IK Jacobian has rank {rank} < {n_unknowns}: the "
                                   "resolution does not determine the IK"), it
        lam = 1.0
        while lam > 1e-6:
            z_new = z + lam * step
            r_new, jac_new = system(z_new, target)
            n_new = np.linalg.norm(r_new)
            if np.isfinite(n_new) and (n_new < (1 - 1e-4 * lam) * norm or n_new < tol):
                break
            lam *= 0.5
        else:
            return z, "inconsistent", (f"no solution near the initial guess "
                                       f"(residual {norm:.3g})"), it
        z, r, jac, norm = z_new, r_new, jac_new, n_new
        if norm < tol:
            return z, "converged", "converged", it
    return z, "max_iterations", f"no convergence in {max_iter} iterations", max_iter


def _continue_targets(system, z, start, final, tol, max_iter, accept=None):
    """Gauss-Newton continuation of the resolution targets from ``start`` to ``final``
    (adaptive steps); returns (z, status, message, iterations, reached fraction).
    """
    s_done, step, total = 0.0, 1.0, 0
    msg = "converged"
    while s_done < 1.0:
        s_new = min(1.0, s_done + step)
        target = start + s_new * (final - start)
        z_new, status, msg, it = _system_solve(system, z, target, tol, max_iter)
        total += it
        if status == "converged" and (accept is None or accept(z_new)):
            z, s_done = z_new, s_new
            step = min(2 * step, 1.0)
        else:
            if status == "singular":
                return z_new, status, msg, total, s_done
            step *= 0.5
            if step < 1e-4:
                return z, "inconsistent", msg, total, s_done
    return z, "converged", "converged", total, 1.0


def _complementing_cables(robot: RobotModel, pose) -> np.ndarray:
    """N - dof cables whose tensions, once fixed, determine the straight-cable tension
    distribution (pivots of a QR factorisation of the wrench null space).
    """
    from scipy.linalg import qr

    n, dof = robot.n_cables, robot.dof
    if n == dof:
        return np.zeros(0, dtype=int)
    res = Residual(robot)
    b, rb_ = res.platform_points(np.asarray(pose, float)[None])
    d = b[0] - robot.anchors
    d = d / np.linalg.norm(d, axis=1)[:, None]
    wrench = np.concatenate([-d.T, np.cross(rb_[0], -d).T], axis=0)
    if robot.planar:
        wrench = wrench[[0, 2, 4]]
    _, _, vt = np.linalg.svd(wrench)
    null = vt[dof:]                                   # (n - dof, n)
    _, _, piv = qr(null, pivoting=True)
    return np.sort(piv[: n - dof])


def _system_solve(system, z, target, tol, max_iter):
    return _gauss_newton(system, z, target, len(z), tol, max_iter)


def _ik_homotopy(robot, pose, young, kind, idx, values, tol, max_iter, hold_targets=False):
    """IK by Gauss-Newton, first directly from a straight-cable guess; else

    A. along the homotopy lam: 0 -> 1 from massless inextensible cables (where the
       straight cables solve the IK exactly) to the real ones, holding the vertical
       forces of some cables (the named ones, or the first n - dof) at their
       straight-cable values, then
    B. at lam = 1, moving the resolution targets from the values reached to ``values``.
    """
    n, dof = robot.n_cables, robot.dof
    res = Residual(robot)
    b, _ = res.platform_points(pose[None])
    chord = np.linalg.norm(b[0] - robot.anchors, axis=1)
    fx0, fz0 = straight_line_forces(robot, pose)
    z0 = np.concatenate([chord, fx0, fz0])

    def taut(z):
        return bool(np.all(z[n:2 * n] > MIN_FX))

    if not hold_targets:
        z_try = z0.copy()
        if kind == "fixed_vertical_force":
            with np.errstate(divide="ignore", invalid="ignore"):
                sc = np.nanmean(values / fz0[idx])
            if np.isfinite(sc) and sc > 0:
                z_try[n:] *= sc
        else:
            z_try[idx] = values
        system = _ik_system(res, pose, young, kind, idx, n, dof)
        z, status, msg, it = _gauss_newton(system, z_try, values, 3 * n, tol, max_iter)
        if (status == "converged" and taut(z)) or status == "singular":
            return z, status, msg, it
    # phase A: hold Fz of cables `hold` while the cables get weight and elasticity;
    # `hold` complements the null space of the straight-cable wrench matrix
    hold = _complementing_cables(robot, pose)
    held = z0[2 * n + hold].copy()
    total = 0
    zero_robot = _scaled_robot(robot, 0.0)
    system = _ik_system(Residual(zero_robot), pose, zero_robot.young_moduli,
                        "fixed_vertical_force", hold, n, dof)
    z, status, msg, it = _gauss_newton(system, z0, held, 3 * n, tol, max_iter)
    total += it
    if status != "converged":
        return z, status, f"straight-cable IK: {msg}", total
    lam, step = 0.0, 0.25
    while lam < 1.0:
        lam_new = min(1.0, lam + step)
        rob = _scaled_robot(robot, lam_new)
        system = _ik_system(Residual(rob), pose, rob.young_moduli if lam_new < 1 else young,
                            "fixed_vertical_force", hold, n, dof)
        z_new, status, msg, it = _gauss_newton(system, z, held, 3 * n, tol, max_iter)
        total += it
        if status == "converged" and taut(z_new):
            z, lam = z_new, lam_new
            step = min(2 * step, 0.5)
        else:
            step *= 0.5
            if step < 1e-4:
                return z, "inconsistent", (f"no solution: the homotopy from straight cables "
                                           f"stopped at lam = {lam:.4f} ({msg})"), total
    if hold_targets:
        return z, "converged", "converged", total
    # phase B: switch to the requested resolution (satisfied by z with its current
    # values) and move its targets to the requested values
    system = _ik_system(res, pose, young, kind, idx, n, dof)
    col = 2 * n + idx if kind == "fixed_vertical_force" else idx
    z, status, msg, it, reached = _continue_targets(system, z, z[col].copy(), values, tol,
                                                    max_iter, accept=taut)
    total += it
    if status != "converged":
        return z, status, (f"no solution with the requested values (continuation of the "
                           f"targets stopped at {reached:.4f}: {msg})"), total
    return z, "converged", "converged", total


def _check_redundancy(robot: RobotModel, red: Redundancy) -> str:
    """Empty string when the redundancy resolution is well formed, else the reason."""
    from ..model.scenario import REDUNDANCY_KINDS

    if red.kind not in REDUNDANCY_KINDS:
        return (f"redundancy resolution: unknown kind {red.kind!r} (one of "
                f"{', '.join(REDUNDANCY_KINDS)})")
    if red.kind == "min_tension_norm":
        if not (np.isfinite(red.min_tension) and red.min_tension >= 0):
            return f"min_tension: must be a finite number >= 0, got {red.min_tension!r}"
        return ""
    if len(red.cables) != len(red.values):
        return (f"redundancy resolution: {len(red.cables)} cable(s) but {len(red.values)} "
                "value(s)")
    for c in red.cables:
        if c not in robot.cable_names:
            return (f"redundancy resolution: unknown cable name {c!r}; known cables: "
                    f"{', '.join(robot.cable_names)}")
    if len(set(red.cables)) != len(red.cables):
        return "redundancy resolution: a cable is named twice"
    vals = np.asarray(red.values, dtype=float)
    if not np.all(np.isfinite(vals)):
        return "redundancy resolution: values contain NaN or infinity"
    if red.kind == "fixed_lengths" and np.any(vals <= 0):
        return "redundancy resolution: fixed rest lengths must be positive"
    return ""


def _ik_min_tension(robot, res, pose, young, redundancy, tol, max_iter):
    """Minimum 2-norm of the platform-end tensions subject to the IK equations."""
    n, dof = robot.n_cables, robot.dof
    # a feasible start: the homotopy holding straight-cable vertical forces
    z0, status, msg, _ = _ik_homotopy(robot, pose, young, "fixed_vertical_force",
                                      np.zeros(0, dtype=int), np.zeros(0), tol, max_iter,
                                      hold_targets=True)
    if status != "converged":
        return _fail(status, f"IK with {redundancy.describe()}: no feasible start ({msg})")
    scale = max(1.0, robot.mass * robot.gravity)

    cache: dict = {}

    def eqs(z):
        key = z.tobytes()
        if key not in cache:
            ev = res.evaluate(res.pack(pose, z[n:2 * n], z[2 * n:])[None], z[None, :n],
                              young[None], parameter_jacobian=True)
            cache.clear()
            cache[key] = (ev.h[0], np.hstack([ev.jac_l0[0], ev.jac[0][:, dof:]]))
        return cache[key]

    cons = [{"type": "eq", "fun": lambda z: eqs(z)[0], "jac": lambda z: eqs(z)[1]},
            {"type": "ineq", "fun": lambda z: (z[n:2 * n] ** 2 + z[2 * n:] ** 2) / scale
             - redundancy.min_tension ** 2 / scale,
             "jac": lambda z: np.hstack([np.zeros((n, n)), np.diag(2 * z[n:2 * n]),
                                         np.diag(2 * z[2 * n:])]) / scale},
            {"type": "ineq", "fun": lambda z: z[n:2 * n] - MIN_FX,
             "jac": lambda z: np.hstack([np.zeros((n, n)), np.eye(n), np.zeros((n, n))])}]

    def obj(z):
        f = np.concatenate([z[n:2 * n], z[2 * n:]])
        return float(f @ f) / scale ** 2, np.concatenate([np.zeros(n), 2 * f / scale ** 2])

    sol = minimize(obj, z0, jac=True, constraints=cons, method="SLSQP",
                   options={"maxiter": 300, "ftol": 1e-13})
    z = sol.x
    # polish the equations with minimum-norm Gauss-Newton steps (moves the optimum by
    # O(residual) only)
    it = sol.nit
    for _ in range(max_iter):
        h, jac = eqs(z)
        if np.linalg.norm(h) < tol:
            break
        z = z + np.linalg.lstsq(jac, -h, rcond=None)[0]
        it += 1
    h, _ = eqs(z)
    ok = np.linalg.norm(h) < tol
    status = "converged" if ok else "max_iterations"
    msg = "converged" if ok else f"min_tension_norm IK did not converge: {sol.message}"
    return _result_from_y(res, res.pack(pose, z[n:2 * n], z[2 * n:]), z[:n], young, status,
                          msg, it, redundancy.describe())

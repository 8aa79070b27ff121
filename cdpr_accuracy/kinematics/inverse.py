"""Inverse kinematics: rest lengths and forces at a pose (docs/method.md §4).

:func:`solve_inverse_kinematics` solves the 2n + dof equations of the residual for the
3n unknowns (L0, Fx, Fz) of the cables, with the redundancy resolution of the
scenario (:class:`~cdpr_accuracy.model.scenario.Redundancy`: fixed vertical forces,
fixed rest lengths or the minimum tension norm) adding the missing equations;
Gauss-Newton with a homotopy from straight cables. SI units, world frame (z up).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import minimize

from ..model.robot import RobotModel
from ..model.scenario import Redundancy
from .residual import Residual
from .solvers import (
    MIN_FX,
    KinematicsResult,
    failed_result,
    result_from_y,
    scaled_robot,
    straight_line_forces,
    validate_with_moduli,
)

__all__ = ["solve_inverse_kinematics"]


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
    pose, young, why = validate_with_moduli(robot, pose, dof, "pose", young_moduli)
    if why:
        return failed_result("invalid_input", why)
    res = Residual(robot)
    b, _ = res.platform_points(pose[None])
    delta = b[0] - robot.anchors
    horizontal = np.hypot(delta[:, 0], delta[:, 1])
    vert = [robot.cable_names[i] for i in np.flatnonzero(horizontal <= 1e-12)]
    if vert:
        return failed_result("vertical", f"vertical cable(s) {', '.join(vert)} at this pose")
    why = _check_redundancy(robot, redundancy)
    if why:
        return failed_result("invalid_input", why)
    if redundancy.kind == "min_tension_norm":
        try:
            return _ik_min_tension(robot, res, pose, young, redundancy, tol, max_iter)
        except (np.linalg.LinAlgError, ValueError) as exc:
            return failed_result("inconsistent", f"IK with {redundancy.describe()} failed: {exc}")
    idx = np.array([robot.cable_index(c) for c in redundancy.cables], dtype=int)
    values = np.asarray(redundancy.values, dtype=float)
    if 2 * n + dof + len(idx) < 3 * n:
        return failed_result("invalid_input",
                     f"{redundancy.describe()} fixes {len(idx)} value(s) but the robot has "
                     f"{n - dof} redundant degree(s) of freedom: underdetermined IK")
    z, status, msg, it = _ik_homotopy(robot, pose, young, redundancy.kind, idx, values, tol,
                                      max_iter)
    l0, fx, fz = z[:n], z[n:2 * n], z[2 * n:]
    if status == "inconsistent":
        msg = f"IK with {redundancy.describe()}: {msg}"
    out = result_from_y(res, res.pack(pose, fx, fz), l0, young, status, msg, it,
                         redundancy.describe())
    if out.success and np.any(l0 <= 0):
        out.success, out.status, out.message = False, "inconsistent", "negative rest length"
    return out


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
    zero_robot = scaled_robot(robot, 0.0)
    system = _ik_system(Residual(zero_robot), pose, zero_robot.young_moduli,
                        "fixed_vertical_force", hold, n, dof)
    z, status, msg, it = _gauss_newton(system, z0, held, 3 * n, tol, max_iter)
    total += it
    if status != "converged":
        return z, status, f"straight-cable IK: {msg}", total
    lam, step = 0.0, 0.25
    while lam < 1.0:
        lam_new = min(1.0, lam + step)
        rob = scaled_robot(robot, lam_new)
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
        return failed_result(status, f"IK with {redundancy.describe()}: no feasible start ({msg})")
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
    return result_from_y(res, res.pack(pose, z[n:2 * n], z[2 * n:]), z[:n], young, status,
                          msg, it, redundancy.describe())

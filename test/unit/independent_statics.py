"""An independent formulation of the statics, and an independent solver of the branch.

It shares nothing with :mod:`cdpr_accuracy.kinematics`, :mod:`cdpr_accuracy.model.cable`
or the library's solvers but the data of the robot (see test_spatial_validation.py):

- the Irvine elastic catenary is the closed form of docs/method.md §2 (``asinh`` and
  square roots), written here again;
- the platform equilibrium is the stationarity of the total potential energy (virtual
  work), its gradient by complex-step differentiation of a hand-written Rodrigues
  rotation; an external force at the platform's origin and an external moment do the
  virtual work ``F . dC + M . dtheta``, with the virtual rotation ``[dtheta]x = dR R^T``
  of each rotation-vector component again by complex step;
- the equations are solved with ``scipy.optimize.root`` (hybr; where it stalls, a plain
  Newton iteration with central differences, written here); :func:`solve_branch` follows
  the branch from a nominal solution to other parameters in a few straight steps
  (its own continuation), so that the soundness tests of the certified bounds sample
  solutions that no code of the library computed.

Planar robots are embedded in space: ``(x, z, theta) -> (x, 0, z, 0, -theta, 0)``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import root
from scipy.spatial.transform import Rotation

from cdpr_accuracy.model.robot import RobotModel

__all__ = ["Independent", "box_of", "branch_samples", "branch_solutions", "ea_of",
           "cell_samples", "embed_planar", "irvine", "length_box_samples", "pose_error",
           "rodrigues", "sample_points", "solve_branch"]


def irvine(fx, fz, l0, ea, w):
    """(x, z) of B in the cable plane (docs/method.md §2, closed form); w > 0."""
    x = fx * l0 / ea + fx / w * (np.arcsinh(fz / fx) - np.arcsinh((fz - w * l0) / fx))
    z = (fz * l0 / ea - w * l0 ** 2 / (2 * ea)
         + (np.sqrt(fx ** 2 + fz ** 2) - np.sqrt(fx ** 2 + (fz - w * l0) ** 2)) / w)
    return x, z


def rodrigues(r):
    """Rotation matrix of a rotation vector (rad); works on complex input (complex step)."""
    th2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    k = np.array([[0 * r[0], -r[2], r[1]], [r[2], 0 * r[0], -r[0]], [-r[1], r[0], 0 * r[0]]])
    if abs(th2) < 1e-6:
        s1 = 1 - th2 / 6 + th2 ** 2 / 120 - th2 ** 3 / 5040
        s2 = 0.5 - th2 / 24 + th2 ** 2 / 720 - th2 ** 3 / 40320
    else:
        th = np.sqrt(th2)
        s1, s2 = np.sin(th) / th, (1 - np.cos(th)) / th2
    return np.eye(3) + s1 * k + s2 * (k @ k)


class Independent:
    """Robot data as plain arrays, and the statics written from docs/method.md §3."""

    def __init__(self, robot: RobotModel):
        self.a = np.array(robot.anchors, dtype=float)
        self.b = np.array(robot.attachments, dtype=float)
        self.ea = np.array([c.young_modulus * np.pi * c.diameter ** 2 / 4 for c in robot.cables])
        self.w = np.array([c.linear_density * robot.gravity for c in robot.cables])
        self.g = robot.gravity
        self.mass = robot.mass
        self.mg = robot.mass * robot.gravity
        self.force = np.array(robot.external_wrench[:3], dtype=float)
        self.moment = np.array(robot.external_wrench[3:], dtype=float)
        self.n = len(self.a)

    def load(self):
        """The load (mass kg, force (3,) N, moment (3,) N m) of the robot."""
        return self.mass, self.force, self.moment

    def geometry(self):
        """The geometry (anchors (n, 3), attachments (n, 3), centre-of-mass offset (3,),
        m) of the robot."""
        return self.a, self.b, np.zeros(3)

    def plane_coordinates(self, pose, geometry=None):
        """(x_i, z_i) of every B_i in its cable plane (complex-safe)."""
        a, b, _ = self.geometry() if geometry is None else geometry
        rot = rodrigues(pose[3:6])
        bw = pose[0:3] + b @ rot.T
        d = bw - a
        return np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2), d[:, 2]

    def virtual_work(self, pose, fx, fz, load=None, geometry=None):
        """grad_X of m g z_G + sum(Fx x_i(X) + Fz z_i(X)) at fixed forces (complex step),
        ``z_G`` the height of the centre of mass ``C + R g``, minus the generalized forces
        of the external force F (at C) and moment M: ``F . dC/dX + M . dtheta/dX``.
        """
        mass, force, moment = self.load() if load is None else load
        com = (self.geometry() if geometry is None else geometry)[2]
        h = 1e-30
        g = np.empty(6)
        rot = rodrigues(pose[3:6].astype(float))
        for k in range(6):
            p = pose.astype(complex)
            p[k] += 1j * h
            xi, zi = self.plane_coordinates(p, geometry)
            z_g = p[2] + (rodrigues(p[3:6]) @ np.asarray(com, float))[2]
            phi = mass * self.g * z_g + np.sum(fx * xi + fz * zi)
            g[k] = phi.imag / h
            if k < 3:
                g[k] -= force[k]
            else:
                dr = rodrigues(p[3:6]).imag / h @ rot.T          # [dtheta_k]x
                dtheta = np.array([dr[2, 1], dr[0, 2], dr[1, 0]])
                g[k] -= moment @ dtheta
        return g

    def equations(self, pose, fx, fz, l0, ea, load=None, geometry=None):
        xi, zi = self.plane_coordinates(pose, geometry)
        xc, zc = irvine(fx, fz, l0, ea, self.w)
        return np.concatenate([xc - xi, zc - zi,
                               self.virtual_work(pose, fx, fz, load, geometry) / self.mg])

    def dk(self, l0, ea, pose0, fx0, fz0):
        n = self.n

        def fun(u):
            return self.equations(u[:6], u[6:6 + n], u[6 + n:], l0, ea)

        sol = root(fun, np.concatenate([pose0, fx0, fz0]), method="hybr",
                   options={"xtol": 1e-14})
        assert np.max(np.abs(fun(sol.x))) < 1e-11, sol.message
        return sol.x[:6], sol.x[6:6 + n], sol.x[6 + n:]

    def ik(self, pose, ea, fixed, values, l00, fx0, fz0):
        """IK with the vertical forces at B of the cables ``fixed`` set to ``values``."""
        n = self.n

        def fun(u):
            l0, fx, fz = u[:n], u[n:2 * n], u[2 * n:]
            return np.concatenate([self.equations(pose, fx, fz, l0, ea),
                                   (fz[fixed] - values) / self.mg])

        sol = root(fun, np.concatenate([l00, fx0, fz0]), method="hybr",
                   options={"xtol": 1e-14})
        assert np.max(np.abs(fun(sol.x))) < 1e-11, sol.message
        return sol.x[:n], sol.x[n:2 * n], sol.x[2 * n:]

    # -- potential energy (for the minimum check) --------------------------------------
    def cable_energy(self, i, x, z, l0, ea, f_guess):
        """Potential energy (J) of cable i with its end B at (x, z) of its plane: weight
        plus elastic strain energy, the shape solved from the closed form; also the
        forces (Fx, Fz) that hold it there."""
        w = self.w[i]
        f = root(lambda f: np.array(irvine(f[0], f[1], l0, ea, w)) - [x, z], f_guess,
                 method="hybr", options={"xtol": 1e-15}).x
        fx, fz = f
        # s from A (0) to B (l0), unstretched coordinate; V(s) = fz - w (l0 - s)
        nodes, weights = np.polynomial.legendre.leggauss(40)
        s = 0.5 * l0 * (nodes + 1)
        ws = 0.5 * l0 * weights
        v = fz - w * (l0 - s)
        tension = np.sqrt(fx ** 2 + v ** 2)
        dz_ds = v / tension + v / ea                 # dz/ds of the stretched cable
        gravity = w * np.sum(ws * (l0 - s) * dz_ds)  # w * int_0^l0 z(s) ds, z(0) = 0
        strain = np.sum(ws * tension ** 2) / (2 * ea)
        return gravity + strain, f

    def total_energy(self, pose, l0, ea, f_guess):
        xi, zi = self.plane_coordinates(pose)
        e = self.mg * pose[2]
        for i in range(self.n):
            ei, _ = self.cable_energy(i, xi[i], zi[i], l0[i], ea[i], f_guess[i])
            e += ei
        return e


def ea_of(robot: RobotModel, young) -> np.ndarray:
    return np.asarray(young, float) * np.array([np.pi * c.diameter ** 2 / 4 for c in robot.cables])


def _newton(fun, x0, iterations: int = 30):
    """Newton's method on ``fun`` with a central-difference Jacobian (least-squares
    steps); the best iterate."""
    x = np.array(x0, dtype=float)
    fx = fun(x)
    best, best_norm = x, np.max(np.abs(fx))
    for _ in range(iterations):
        jac = np.empty((len(fx), len(x)))
        for j in range(len(x)):
            h = 1e-6 * max(1.0, abs(x[j]))
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            jac[:, j] = (fun(xp) - fun(xm)) / (2.0 * h)
        x = x - np.linalg.lstsq(jac, fx, rcond=None)[0]
        fx = fun(x)
        norm = np.max(np.abs(fx))
        if not np.isfinite(norm):
            break
        if norm < best_norm:
            best, best_norm = x, norm
        if norm < 1e-13:
            break
    return best


def embed_planar(p):
    """A planar pose (x, z, theta) as a spatial one (x, 0, z, 0, -theta, 0)."""
    return np.array([p[0], 0.0, p[1], 0.0, -p[2], 0.0])


def pose_error(robot: RobotModel, real, reference) -> np.ndarray:
    """The pose error of the spatial pose ``real`` against ``reference`` (both as
    solved here; a planar robot's embedded) in the robot's dof: planar
    ``(x, z, theta)``, spatial the position difference and the rotation vector of
    ``R_r R_n^T``."""
    if robot.planar:
        return np.array([real[0] - reference[0], real[2] - reference[2],
                         -(real[4] - reference[4])])
    rel = Rotation.from_matrix(rodrigues(real[3:6]) @ rodrigues(reference[3:6]).T)
    return np.concatenate([real[:3] - reference[:3], rel.as_rotvec()])


def solve_branch(ind: Independent, pose0, fx0, fz0, l0_0, ea_0, l0, ea, steps: int = 4,
                 tol: float = 1e-10, load0=None, load=None, geometry=None):
    """The solution of the branch through ``(pose0, fx0, fz0)`` (spatial pose, forces at
    B, N) at rest lengths ``l0_0`` (m), stiffnesses ``ea_0`` (N) and load ``load0``
    (mass, force, moment; default the robot's), followed in ``steps`` straight steps to
    ``l0``, ``ea``, ``load``: (pose, fx, fz), or None when a step does not converge to
    ``tol`` (scaled residual) or jumps (the pose moves by more than 5 cm or 0.1 rad in
    one step: another branch). ``geometry`` (anchors, attachments, centre-of-mass
    offset): the end point's, reached from the robot's along the same steps.
    """
    n = ind.n
    u = np.concatenate([pose0, fx0, fz0]).astype(float)
    load0 = ind.load() if load0 is None else load0
    load = load0 if load is None else load
    geo0 = ind.geometry()
    geometry = geo0 if geometry is None else geometry
    for k in range(1, steps + 1):
        t = k / steps
        l0_t = l0_0 + t * (np.asarray(l0) - l0_0)
        ea_t = ea_0 + t * (np.asarray(ea) - ea_0)
        load_t = tuple(np.asarray(a, float) + t * (np.asarray(b, float) - np.asarray(a, float))
                       for a, b in zip(load0, load, strict=True))
        geo_t = tuple(np.asarray(a, float) + t * (np.asarray(b, float) - np.asarray(a, float))
                      for a, b in zip(geo0, geometry, strict=True))

        def fun(v, l0_t=l0_t, ea_t=ea_t, load_t=load_t, geo_t=geo_t):
            return ind.equations(v[:6], v[6:6 + n], v[6 + n:], l0_t, ea_t, load_t, geo_t)

        sol = root(fun, u, method="hybr", options={"xtol": 1e-14})
        x = sol.x
        if not np.all(np.isfinite(x)) or np.max(np.abs(fun(x))) > tol:
            # hybr's Broyden updates of a forward-difference Jacobian stall on stiff
            # cables (an ill-conditioned Jacobian): Newton with central differences
            x = _newton(fun, x if np.all(np.isfinite(x)) else u)
        if not np.all(np.isfinite(x)) or np.max(np.abs(fun(x))) > tol:
            return None
        sol.x = x
        if (np.max(np.abs(sol.x[:3] - u[:3])) > 0.05
                or np.max(np.abs(sol.x[3:6] - u[3:6])) > 0.1):
            return None
        u = sol.x
    return u[:6], u[6:6 + n], u[6 + n:]


def sample_points(lower, upper, count: int, rng, vertices: bool = False) -> np.ndarray:
    """``count`` parameter vectors of the box [lower, upper]: a third uniform, a third
    near a face (one coordinate within 1 % of the width of a bound), a third near a
    vertex (every coordinate within 1 %; every other one exactly a vertex, where the
    extrema of monotone objectives are); with ``vertices``, every vertex too."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    m = len(lower)
    u = rng.uniform(size=(count, m))
    third = count // 3
    near = rng.uniform(0.0, 0.01, size=(count, m))
    ends = rng.integers(0, 2, size=(count, m)).astype(float)
    toward = np.abs(ends - near)                     # within 1 % of 0 or 1
    face = rng.integers(0, m, size=count)
    rows = np.arange(third, 2 * third)
    u[rows, face[rows]] = toward[rows, face[rows]]
    u[2 * third:] = toward[2 * third:]
    u[2 * third::2] = ends[2 * third::2]
    if vertices:
        corners = (np.arange(1 << m)[:, None] >> np.arange(m)[None, :]) & 1
        u = np.vstack([u, corners.astype(float)])
    return lower + (upper - lower) * u


#: the load parameters' names and their component of (force, moment)
LOAD_NAMES = {f"{q}{c}_ext": (0 if q == "F" else 1, k)
              for q in "FM" for k, c in enumerate("xyz")}


def box_of(robot: RobotModel, unc, rep) -> tuple[np.ndarray, np.ndarray]:
    """The parameter box (lower, upper) of a report, from its parameter names
    (``E_<cable>`` in Pa, ``L0_<cable>`` in m, ``mass`` in kg, ``F<c>_ext`` in N,
    ``M<c>_ext`` in N m) and the uncertainty model."""
    l0_n = np.asarray(rep.lengths, float)
    lower, upper = [], []
    for name in rep.parameter_names:
        if name == "mass":
            lower.append(unc.mass_bounds[0])
            upper.append(unc.mass_bounds[1])
            continue
        if name in LOAD_NAMES:
            which, k = LOAD_NAMES[name]
            b = (unc.external_force, unc.external_moment)[which]
            lower.append(b[k][0])
            upper.append(b[k][1])
            continue
        if name[0] in "ABG" and name[1] in "xyz":
            c = "xyz".index(name[1])
            if name[0] == "G":
                t = unc.center_of_mass_tolerance[c]
                lower.append(-t)
                upper.append(t)
                continue
            i = robot.cable_names.index(name[3:])
            pts, tol = ((robot.anchors, unc.anchor_tolerance) if name[0] == "A"
                        else (robot.attachments, unc.attachment_tolerance))
            lower.append(pts[i, c] - tol[i, c])
            upper.append(pts[i, c] + tol[i, c])
            continue
        kind, cable = name.split("_", 1)
        i = robot.cable_names.index(cable)
        if kind == "E":
            lower.append(unc.young_modulus_bounds[i][0])
            upper.append(unc.young_modulus_bounds[i][1])
        else:
            lower.append(l0_n[i] - unc.length_tolerance[i])
            upper.append(l0_n[i] + unc.length_tolerance[i])
    return np.array(lower), np.array(upper)


def branch_solutions(robot: RobotModel, rep, ps, steps: int = 4):
    """Pose errors (K, dof) and tensions at A and B (K, n) at the parameter vectors
    ``ps`` (K, m) of the report's parameters, solved by the independent formulation of
    this module from the report's nominal state (pose, forces at B, rest lengths, at
    the robot's nominal moduli), none by the library's solvers, in ``steps`` steps of
    :func:`solve_branch` (more where the platform turns by tenths of a radian)."""
    spatial = RobotModel.build("independent", False, robot.gravity, robot.mass,
                               list(robot.cables)).with_load(robot.mass,
                                                             robot.external_wrench)
    ind = Independent(spatial)
    n = robot.n_cables
    pose_n = np.asarray(rep.nominal_pose, float)
    pose0 = embed_planar(pose_n) if robot.planar else pose_n
    l0_n = np.asarray(rep.lengths, float)
    e_n = np.asarray(robot.young_moduli, float)
    errs, tau_a, tau_b = [], [], []
    for p in np.atleast_2d(ps):
        l0, e = l0_n.copy(), e_n.copy()
        mass, force, moment = ind.mass, ind.force.copy(), ind.moment.copy()
        anchors, atts, com = (np.array(a, float) for a in ind.geometry())
        for name, v in zip(rep.parameter_names, p, strict=True):
            if name == "mass":
                mass = v
            elif name[0] in "ABG" and name[1] in "xyz":
                c = "xyz".index(name[1])
                if name[0] == "G":
                    com[c] = v
                else:
                    (anchors if name[0] == "A" else atts)[robot.cable_names.index(name[3:]), c] = v
            elif name in LOAD_NAMES:
                which, k = LOAD_NAMES[name]
                (force, moment)[which][k] = v
            else:
                kind, cable = name.split("_", 1)
                (e if kind == "E" else l0)[robot.cable_names.index(cable)] = v
        got = solve_branch(ind, pose0, np.asarray(rep.nominal_fx), np.asarray(rep.nominal_fz),
                           l0_n, ea_of(robot, e_n), l0, ea_of(robot, e), steps=steps,
                           load=(mass, force, moment), geometry=(anchors, atts, com))
        assert got is not None, p
        pose, fx, fz = got
        errs.append(pose_error(robot, pose, pose0))
        tau_b.append(np.hypot(fx, fz))
        tau_a.append(np.hypot(fx, fz - ind.w * l0))
    assert n == len(tau_a[0])
    return np.array(errs), np.array(tau_a), np.array(tau_b)


def branch_samples(robot: RobotModel, unc, rep, count: int, rng, steps: int = 4,
                   vertices: bool | None = None):
    """:func:`branch_solutions` at ``count`` parameter vectors of the report's box
    (:func:`sample_points`: uniform, near faces, near and at vertices; with
    ``vertices`` every vertex too, by default for up to 4 parameters)."""
    lower, upper = box_of(robot, unc, rep)
    every = len(lower) <= 4 if vertices is None else vertices
    ps = sample_points(lower, upper, count, rng, vertices=every)
    out = branch_solutions(robot, rep, ps, steps)
    assert len(out[0]) == len(ps) >= count
    return out


def length_box_samples(robot: RobotModel, unc, rep, count: int, rng, steps: int = 4):
    """Pose errors ``X_r(l + d, E) - X_n(l)`` (K, dof; spatial orientation: the rotation
    vector of ``R_r R_n^T``) and the real tensions at A and B (K, n) at ``count``
    random points ``(l, d, E)`` of a length-box report's box (its ``lengths_box``, the
    length tolerances and modulus ranges of ``unc``; uniform, with every fourth point
    pushed to a vertex), both ends solved by :func:`solve_branch` from the report's
    nominal state at the centre of the box, none by the library's solvers."""
    spatial = RobotModel.build("independent", False, robot.gravity, robot.mass,
                               list(robot.cables))
    ind = Independent(spatial)
    box = np.asarray(rep.lengths_box, float)
    tol = np.asarray(unc.length_tolerance, float)
    e_b = np.asarray(unc.young_modulus_bounds, float)
    n = robot.n_cables
    u = rng.uniform(0, 1, (count, 3, n))
    u[::4] = np.round(u[::4])
    lv = box[:, 0] + (box[:, 1] - box[:, 0]) * u[:, 0]
    d = tol * (2 * u[:, 1] - 1)
    e = e_b[:, 0] + (e_b[:, 1] - e_b[:, 0]) * u[:, 2]
    pose_c = np.asarray(rep.nominal_pose, float)
    pose0 = embed_planar(pose_c) if robot.planar else pose_c
    l0_c = np.asarray(rep.lengths, float)
    ea_n = ea_of(robot, robot.young_moduli)
    fx0, fz0 = np.asarray(rep.nominal_fx), np.asarray(rep.nominal_fz)
    errs, tau_a, tau_b = [], [], []
    for k in range(count):
        real = solve_branch(ind, pose0, fx0, fz0, l0_c, ea_n, lv[k] + d[k],
                            ea_of(robot, e[k]), steps=steps)
        nomi = solve_branch(ind, pose0, fx0, fz0, l0_c, ea_n, lv[k], ea_n, steps=steps)
        assert real is not None and nomi is not None, k
        (pr, fx, fz), pn = real, nomi[0]
        errs.append(pose_error(robot, pr, pn))
        tau_b.append(np.hypot(fx, fz))
        tau_a.append(np.hypot(fx, fz - ind.w * (lv[k] + d[k])))
    assert len(errs) == count and len(tau_a[0]) == n
    return np.array(errs), np.array(tau_a), np.array(tau_b)


def _ik_fixed_fz(ind: Independent, pose, ea, fixed, values, guess):
    """IK (rest lengths, forces at B) at a spatial ``pose`` with the vertical forces of
    the cables ``fixed`` set to ``values`` (N), by Levenberg-Marquardt (a planar robot
    embedded in space has identically zero rows), from ``guess`` (L0, Fx, Fz)."""
    n = ind.n

    def fun(u):
        l0, fx, fz = u[:n], u[n:2 * n], u[2 * n:]
        return np.concatenate([ind.equations(pose, fx, fz, l0, ea),
                               (fz[fixed] - values) / ind.mg])

    sol = root(fun, np.concatenate(guess), method="lm", options={"xtol": 1e-15,
                                                                "ftol": 1e-15})
    assert np.max(np.abs(fun(sol.x))) < 1e-10, sol.message
    return sol.x[:n], sol.x[n:2 * n], sol.x[2 * n:]


def cell_samples(robot: RobotModel, unc, rep, redundancy, count: int, rng,
                 steps: int = 2):
    """Pose errors ``X_r - p`` (K, dof) and the real tensions at A and B (K, n) at
    ``count`` random poses p of a cell report's ``pose_box`` (every fourth one at a
    corner) with random tolerances d and moduli E of ``unc``: the IK of p (its
    ``fixed_vertical_force`` resolution) and the real pose at ``IK(p) + d``, E, both
    by the independent statics of this module from the report's nominal state at the
    centre of the cell. Also returns the IK rest lengths (K, n)."""
    assert redundancy.kind == "fixed_vertical_force"
    spatial = RobotModel.build("independent", False, robot.gravity, robot.mass,
                               list(robot.cables))
    ind = Independent(spatial)
    fixed = np.array([robot.cable_index(c) for c in redundancy.cables], dtype=int)
    values = np.asarray(redundancy.values, float)
    box = np.asarray(rep.pose_box, float)
    tol = np.asarray(unc.length_tolerance, float)
    e_b = np.asarray(unc.young_modulus_bounds, float)
    n = robot.n_cables
    ea_n = ea_of(robot, robot.young_moduli)
    guess = (np.asarray(rep.lengths, float), np.asarray(rep.nominal_fx, float),
             np.asarray(rep.nominal_fz, float))
    errs, tau_a, tau_b, lengths = [], [], [], []
    for k in range(count):
        u = rng.uniform(0, 1, len(box))
        if k % 4 == 0:
            u = np.round(u)
        p = box[:, 0] + (box[:, 1] - box[:, 0]) * u
        p_sp = embed_planar(p) if robot.planar else p
        l0, fx, fz = _ik_fixed_fz(ind, p_sp, ea_n, fixed, values, guess)
        d = tol * rng.uniform(-1, 1, n)
        e = e_b[:, 0] + (e_b[:, 1] - e_b[:, 0]) * rng.uniform(0, 1, n)
        real = solve_branch(ind, p_sp, fx, fz, l0, ea_n, l0 + d, ea_of(robot, e),
                            steps=steps)
        assert real is not None, k
        pr, fxr, fzr = real
        errs.append(pose_error(robot, pr, p_sp))
        tau_b.append(np.hypot(fxr, fzr))
        tau_a.append(np.hypot(fxr, fzr - ind.w * (l0 + d)))
        lengths.append(l0)
    assert len(errs) == count
    return np.array(errs), np.array(tau_a), np.array(tau_b), np.array(lengths)

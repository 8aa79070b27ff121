"""Load (or compile, on the first run after an install) every compiled kernel once
(docs/method.md §12, "Cold start").

numba compiles a kernel on its first call and caches the machine code on disk: next to
the module when that directory is writable, else in the user cache directory
(``$NUMBA_CACHE_DIR``, default ``~/.cache/numba``). :func:`warm_kernels` calls every
entry point with the argument types of the analyses on a tiny robot, so that the cost
(about 50 s to compile, 1 s to load from the cache) is paid before the first real
sample: by ``make bootstrap``, ``cdpr-accuracy warmup`` and the node before it reports
ready.
"""

from __future__ import annotations

import time

import numpy as np

from ..kinematics import compiled
from ..model.parameters import ParameterSpace
from ..model.robot import CableSpec, RobotModel, UncertaintyModel
from .compiled_cable import cable_with_partials
from .enclosure import enclose_branch
from .interval import IntervalArray as IA
from .interval_residual import IntervalResidual, slope_coordinates
from .slope_hessian import slope_hessian

__all__ = ["warm_kernels"]


def _robot() -> RobotModel:
    corners = [(-1.0, 1.0, -0.25, -0.25), (1.0, 1.0, 0.25, -0.25),
               (1.0, -1.0, 0.25, 0.25), (-1.0, -1.0, -0.25, 0.25)]
    cables = [CableSpec(f"c{i}", np.array([ax, 0.0, az]), np.array([bx, 0.0, bz]), 0.006,
                        0.2219, 5e6) for i, (ax, az, bx, bz) in enumerate(corners)]
    return RobotModel.build("warmup", True, 9.81, 1.0, cables)


def warm_kernels() -> dict[str, float]:
    """Call every compiled kernel once; returns the seconds each took (the load or
    compile time on a cold process, microseconds afterwards).
    """
    robot = _robot()
    unc = UncertaintyModel(np.tile([4e6, 5e6], (4, 1)), np.zeros(4))
    space = ParameterSpace(robot, unc, np.full(4, 1.3), robot.young_moduli)
    geom = compiled.geometry(robot, space)
    y = np.array([[0.0, -0.2, 0.0, 10.0, 10.0, 10.0, 10.0, -20.0, -20.0, 10.0, 10.0]])
    p = space.nominal_vector()[None]
    times = {}
    t = time.perf_counter()
    compiled.residual(geom, y, space.l0_nominal[None], space.e_nominal[None])
    times["residual"] = time.perf_counter() - t
    t = time.perf_counter()
    compiled.newton(geom, y.copy(), p, 1e-13, 2)
    times["newton"] = time.perf_counter() - t
    t = time.perf_counter()
    state = (y.copy(), np.zeros(1), np.ones(1), np.zeros(1, dtype=bool),
             np.zeros(1, dtype=bool))
    compiled.continue_rounds(geom, state, p, space.upper[None], 1, 2.0**-20, 1e-13, 2)
    times["continuation"] = time.perf_counter() - t
    t = time.perf_counter()
    box = IA(np.full((1, 4), 1.0), np.full((1, 4), 1.1))
    cable_with_partials(box, box, box, box, IA(np.full(4, 1e-5)), IA(np.full(4, 2.0)))
    cable_with_partials(box, box, box, box, IA(np.full(4, 1e-5)), IA(np.full(4, 2.0)),
                        partials=False)
    times["interval_cable"] = time.perf_counter() - t
    t = time.perf_counter()
    ires = IntervalResidual(robot, compiled=True)
    ylo, yhi = y * (1 - 1e-9), y * (1 + 1e-9)
    yb = IA(np.minimum(ylo, yhi), np.maximum(ylo, yhi))
    for jacobian in (True, False):
        ires.evaluate(yb, IA(space.l0_nominal[None]), IA(space.e_nominal[None]), jacobian)
        ires.rotated_attachments(yb[:, :3])
    times["interval_residual"] = time.perf_counter() - t
    t = time.perf_counter()
    qvars = [("E", 0), ("L0", 1)]
    v = slope_coordinates(yb)
    for tau in (None, np.zeros((1, 4))):
        slope_hessian(ires, v, IA(space.l0_nominal[None]), IA(space.e_nominal[None]), qvars,
                      tau)
    times["slope_hessian"] = time.perf_counter() - t
    t = time.perf_counter()
    m = IA(np.ones((1, 3, 3)), np.full((1, 3, 3), 2.0))
    _ = m @ m, np.ones((1, 3, 3)) @ m
    big = IA(np.ones(1024), np.full(1024, 2.0))          # the large-array kernels
    _ = big + big, big - big, 1.0 - big, big * big, big.mid_rad()
    times["interval_matmul"] = time.perf_counter() - t
    t = time.perf_counter()
    enclose_branch(space, y, space.lower[None], space.upper[None], threads=1)
    times["enclosure"] = time.perf_counter() - t
    return times

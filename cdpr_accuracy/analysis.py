"""The pipeline: nominal state -> step 1 -> step 2 -> :class:`~cdpr_accuracy.report.AnalysisReport`.

Plain Python objects in (a robot, its uncertainty, a pose or rest lengths), a report
out; no ROS (docs/method.md §4-§10). Failures (bad input, slack or unreachable
nominal configuration, incomplete walk) are reports with ``success = False`` and
status ``failed``, with a message naming the problem; nothing raises on bad input.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from .certify.branch_certifier import BranchCertifier
from .certify.interval import IntervalArray as IA
from .certify.interval import round_up
from .certify.interval_residual import IntervalResidual
from .certify.pose_cell import enclose_ik_over_cell
from .kinematics.inverse import solve_inverse_kinematics
from .kinematics.residual import rotation_matrix
from .kinematics.solvers import KinematicsResult, solve_direct_kinematics
from .model import defaults
from .model.parameters import ParameterSpace
from .model.robot import RobotModel, UncertaintyModel
from .model.scenario import Redundancy, Scenario
from .report import AnalysisReport, CodeResult, Status, TensionReport
from .uncertainty.length_box import verify_length_box
from .uncertainty.verify import Budget, verify_extrema
from .uncertainty.walk import (
    MAX_PREDICTED_PARAMETERS,
    MAX_WALK_PARAMETERS,
    STRATEGIES,
    ExtremalWalk,
    WalkResult,
)

__all__ = ["analyze_scenario", "analyze", "analyze_length_box", "nominal_state"]


# up to this many uncertain parameters the step-1 continuation is certified even when
# step 2 runs (see ``analyze``)
CERTIFY_WALK_MAX_PARAMETERS = 4
# a warm-started DK (nominal_state) is kept when it moved at most this fraction of the
# longest rest length and this many radians from its start
WARM_START_REACH = 0.1
WARM_START_TURN = 0.2


def nominal_state(robot: RobotModel, pose: ArrayLike | None = None,
                  lengths: ArrayLike | None = None,
                  redundancy: Redundancy | None = None) -> KinematicsResult:
    """Nominal state at the robot's nominal moduli: IK at ``pose`` with ``redundancy``,
    or DK at rest ``lengths`` (m), started from ``pose`` (m, rad) when given, e.g. the
    previous sample's pose (a warm start; it skips the straight-cable fit). The warm
    solution is kept when it converged near its start (position within
    ``WARM_START_REACH`` of the longest rest length, orientation within
    ``WARM_START_TURN`` rad); otherwise DK runs from the straight-cable guess, so a far
    start cannot land on another equilibrium (a flipped platform) unnoticed.
    """
    if lengths is not None:
        if pose is None:
            return solve_direct_kinematics(robot, lengths)
        warm = solve_direct_kinematics(robot, lengths, initial_pose=pose)
        if warm.status == "invalid_input":
            return warm
        if warm.success:
            start = np.asarray(pose, dtype=float)
            npos = 2 if robot.planar else 3
            moved = np.abs(warm.pose - start)
            reach = WARM_START_REACH * float(np.max(np.asarray(lengths, dtype=float)))
            if np.all(moved[:npos] <= reach) and np.all(moved[npos:] <= WARM_START_TURN):
                return warm
        return solve_direct_kinematics(robot, lengths)
    if pose is None or redundancy is None:
        return KinematicsResult(False, "invalid_input",
                                "give rest lengths, or a pose with an IK redundancy resolution")
    return solve_inverse_kinematics(robot, pose, redundancy)


def identity_nominal(robot: RobotModel, nom: KinematicsResult
                     ) -> tuple[RobotModel, KinematicsResult]:
    """A spatial robot whose nominal orientation ``R_n = exp([r_n])`` is not the
    identity, rewritten in the platform frame turned by ``R_n``: attachments
    ``R_n b_i`` and the orientation ``s`` with ``R = exp([s]) R_n``, so that the
    nominal orientation is the identity and the orientation error
    ``log(R R_n^T)`` is ``s`` itself (positions, forces, lengths and tensions are
    unchanged). ``R_n b_i`` is known only to rounding: the attachments are its float
    values, and ``attachment_radius`` covers an interval enclosure of the exact ones
    (interval Rodrigues), so every certificate holds for the original robot.
    """
    r_n = np.asarray(nom.pose[3:6], dtype=float)
    b = np.asarray(robot.attachments, dtype=float)
    b_rot = b @ rotation_matrix(r_n).T
    pose = np.zeros(6)
    pose[3:6] = r_n
    rb = IntervalResidual(robot).rotated_attachments(IA(pose[None]))[-1][0]    # (n, 3)
    rad = np.maximum(round_up(rb.hi - b_rot), round_up(b_rot - rb.lo))
    turned = robot.rotated_attachments(b_rot, rad)
    y = np.array(nom.y, dtype=float)
    y[3:6] = 0.0
    new_pose = np.array(nom.pose, dtype=float)
    new_pose[3:6] = 0.0
    return turned, replace(nom, y=y, pose=new_pose)


def analyze(robot: RobotModel, uncertainty: UncertaintyModel, pose: ArrayLike | None = None,
            lengths: ArrayLike | None = None,
            redundancy: Redundancy | None = None, alpha: float = defaults.ALPHA,
            certify: bool = True, certified_continuation: bool | None = None,
            budget: Budget | None = None,
            on_estimate: Callable[[AnalysisReport], None] | None = None,
            walk: str = defaults.WALK, shrink_on_failure: bool = False) -> AnalysisReport:
    """Bound the pose error and tension ranges of ``robot`` under ``uncertainty``.

    Exactly one of: ``lengths`` (rest lengths, m, cable order of the robot; DK, with
    ``pose`` as its optional initial guess, see :func:`nominal_state`), or ``pose`` +
    ``redundancy`` (IK). ``certify`` runs step 2, the interval verification
    of every pose-error and tension extremum to accuracy ``alpha`` within ``budget``
    (:mod:`cdpr_accuracy.uncertainty.verify`); ``budget.max_time`` bounds the whole
    analysis: step 1 gets what the nominal state left (a walk not done in time is
    incomplete, a report with status ``failed``), step 2 what step 1 left.
    ``certified_continuation``: certify the step-1 continuation paths (Krawczyk branch
    enclosures along the walk). ``None`` (default): certify them only
    where step 2 relies on them, i.e. step 2 runs and the robot has at most
    ``CERTIFY_WALK_MAX_PARAMETERS`` uncertain parameters (the published method: step 2
    starts from the certified vertices). Beyond, step 2 proves the branch through the
    nominal solution over the whole parameter box itself and the step-1 certificates
    would repeat that work (``continuation_stats.certificates_skipped``;
    ``"certificates": "skipped"`` in the JSON). Without step 2 (``certify=False``, the
    estimate mode) step 1 is the float walk only, unless ``True`` asks for the
    certificates. ``False`` runs step 1 without certificates (the baseline of the
    benchmarks). ``on_estimate``, when
    given and step 2 is to run, receives a step-1 report (status ``estimate``,
    ``certified`` false, ``continuation_certified`` false) right after the float walk,
    before its continuation certificates. ``walk``: the step-1 strategy, ``"all"``
    codes, the ``"predicted"`` extremal ones (:mod:`~cdpr_accuracy.uncertainty.walk`),
    or ``"auto"``: all up to 2^12 codes, predicted beyond. ``shrink_on_failure``: when
    step 1 stops short of some codes for a cause other than time (a fold, a slack
    cable; the message names the codes and where), the failed report carries the
    analysis of the box shrunk towards the nominal to 1/2, 1/4 or 1/8 of every range,
    the first whose step 1 reaches every code (``reduced``, docs/method.md §6.5), within
    what is left of the time budget.
    """
    t0 = time.perf_counter()
    inputs = dict(robot=robot, pose=pose, lengths=lengths, redundancy=redundancy,
                  alpha=alpha, certify=certify, certified_continuation=certified_continuation,
                  walk=walk)
    timings: dict[str, float] = {}
    base = AnalysisReport.failed("", robot, alpha=alpha)
    if not (np.isfinite(alpha) and alpha > 0):
        base.message = f"alpha must be a positive number, got {alpha!r}"
        return base
    nom = nominal_state(robot, pose, lengths, redundancy)
    timings["nominal"] = time.perf_counter() - t0
    if not nom.success:
        base.message = f"nominal state: {nom.message}"
        base.timings = timings
        return base
    nominal_pose = nom.pose.copy()
    if not robot.planar and np.any(nom.pose[3:6] != 0.0):
        turned = [key for key, tol in (("attachment", uncertainty.attachment_tolerance),
                                       ("centre of mass", uncertainty.center_of_mass_tolerance))
                  if tol is not None and np.any(np.asarray(tol) > 0)]
        if turned:
            base.message = (f"{' and '.join(turned)} tolerances (platform frame) need a "
                            "nominal orientation equal to the identity so far; the nominal "
                            f"rotation vector is {np.round(nom.pose[3:6], 6).tolist()} rad")
            base.timings = timings
            return base
        robot, nom = identity_nominal(robot, nom)
    space = ParameterSpace(robot, uncertainty, nom.lengths, robot.young_moduli)

    strategy = walk
    if walk == "auto":
        strategy = "all" if space.m <= MAX_WALK_PARAMETERS else "predicted"
    if strategy not in STRATEGIES:
        base.message = f"walk must be one of auto, {', '.join(STRATEGIES)}, got {walk!r}"
        base.timings = timings
        return base
    limit = MAX_WALK_PARAMETERS if strategy == "all" else MAX_PREDICTED_PARAMETERS
    if space.m > limit:
        base.message = (f"{space.m} uncertain parameters ({', '.join(space.names)}): 2^{space.m} "
                        f"codes exceed the limit of 2^{limit} of the {strategy!r} status-code "
                        "walk")
        base.timings = timings
        return base
    skipped = (certified_continuation is None and certify
               and space.m > CERTIFY_WALK_MAX_PARAMETERS)
    if certified_continuation is None:
        certified_continuation = certify and not skipped
    certifier = None
    if certified_continuation:
        certifier = BranchCertifier(space)
    t1 = time.perf_counter()
    def float_estimate(wf: WalkResult) -> None:
        if not wf.success:
            return
        est = _report_from_walk(copy.deepcopy(base), robot, nom, space, wf)
        est.nominal_pose = nominal_pose.tolist()
        est.redundancy_resolution = nom.redundancy or "none (rest lengths given)"
        est.message = "step-1 estimate (the continuation certificates and step 2 follow)"
        est.timings = dict(timings, step1=time.perf_counter() - t1,
                           total=time.perf_counter() - t0)
        on_estimate(est)

    hook = float_estimate if (on_estimate is not None and certify) else None
    # one time budget for the whole analysis: step 1 gets what the nominal state left,
    # step 2 what step 1 left (Budget.since)
    walk = ExtremalWalk(space, nom, certifier, strategy=strategy,
                        max_time=None if budget is None
                        else max(0.0, budget.max_time - (time.perf_counter() - t0))
                        ).run(on_float=hook)
    timings["step1"] = time.perf_counter() - t1
    rep = _report_from_walk(base, robot, nom, space, walk)
    if (not rep.success and shrink_on_failure and walk.failures
            and all(f.cause != "time" for f in walk.failures.values())):
        _shrink(rep, inputs, uncertainty, budget, t0)
    if skipped:
        rep.continuation_stats.certificates_skipped = True
    rep.nominal_pose = nominal_pose.tolist()
    rep.redundancy_resolution = nom.redundancy or "none (rest lengths given)"
    notes = []
    if rep.success and certified_continuation and not rep.continuation_certified:
        notes.append(f"step 1: {walk.message}")
    if rep.success and certify:
        t2 = time.perf_counter()
        notes += _verify(rep, space, nom, walk, alpha,
                         replace(budget or Budget(), since=t0))
        timings["step2"] = time.perf_counter() - t2
    if notes:
        rep.message = "; ".join(notes)
    timings["total"] = time.perf_counter() - t0
    rep.timings = timings
    return rep


def _shrunk(uncertainty: UncertaintyModel, robot: RobotModel, young_bounds: np.ndarray,
            scale: float) -> UncertaintyModel:
    """The uncertainty model with every range shrunk to ``scale`` around the nominal
    state: the moduli ``young_bounds`` (given), the rest-length and geometry tolerances
    times ``scale``, the mass around the robot's, the force and moment around their
    midpoints.
    """
    def around(b: np.ndarray | None, centre) -> np.ndarray | None:
        if b is None:
            return None
        b = np.asarray(b, float)
        c = np.asarray(centre, float)
        return np.stack([c + scale * (b[..., 0] - c), c + scale * (b[..., 1] - c)], -1)

    def times(t: np.ndarray | None) -> np.ndarray | None:
        return None if t is None else scale * np.asarray(t, float)

    unc = uncertainty
    mid_f = (None if unc.external_force is None
             else 0.5 * (unc.external_force[:, 0] + unc.external_force[:, 1]))
    mid_m = (None if unc.external_moment is None
             else 0.5 * (unc.external_moment[:, 0] + unc.external_moment[:, 1]))
    return UncertaintyModel(
        young_bounds, scale * np.asarray(unc.length_tolerance),
        around(unc.mass_bounds, robot.mass), around(unc.external_force, mid_f),
        around(unc.external_moment, mid_m), times(unc.anchor_tolerance),
        times(unc.attachment_tolerance), times(unc.center_of_mass_tolerance))


def _verify(rep: AnalysisReport, space: ParameterSpace, nom: KinematicsResult,
            walk: WalkResult, alpha: float, budget) -> list[str]:
    """Step 2 into the report: certified bounds replace the candidates side by side."""
    vertex_codes, vertex_y, vertex_ok = walk.vertex_table()
    vr = verify_extrema(space, nom.pose, vertex_y, vertex_ok, alpha, budget, nominal_y=nom.y,
                        vertex_codes=vertex_codes)
    rep.certificates = {name: {"min": lo, "max": hi} for name, (lo, hi) in vr.sides.items()}
    rep.verification_stats = vr.stats
    for k, name in enumerate(rep.dof_names):
        lo, hi = vr.sides[name]
        if lo.certified:
            rep.lower[k] = lo.bound
        if hi.certified:
            rep.upper[k] = hi.bound
    t = rep.tensions
    for i, cab in enumerate(rep.cable_names):
        for kind, mins, maxs in (("winch", t.winch_min, t.winch_max),
                                 ("platform", t.platform_min, t.platform_max)):
            lo, hi = vr.sides[f"{kind}_{cab}"]
            if lo.certified:
                mins[i] = lo.bound
            if hi.certified:
                maxs[i] = hi.bound
    rep.certified = vr.certified
    rep.alpha = vr.alpha
    warning = [f"step 2: {vr.warning}"] if vr.warning else []
    if vr.certified:
        rep.status = Status.OK
        return warning
    rep.status = Status.NOT_CERTIFIED
    return [f"step 2: {vr.message}"] + warning


SHRINK_SCALES = (0.5, 0.25, 0.125)


def _shrink(rep: AnalysisReport, inputs: dict, uncertainty: UncertaintyModel,
            budget: Budget | None, t0: float) -> None:
    """Attach to the failed ``rep`` the analysis of the box shrunk towards the nominal
    (``SHRINK_SCALES`` of every range, largest first) whose step 1 reaches every code,
    within the time left of ``budget`` (docs/method.md §6.5).
    """
    robot: RobotModel = inputs["robot"]
    e_n = np.asarray(robot.young_moduli, float)[:, None]
    bounds = np.asarray(uncertainty.young_modulus_bounds, float)
    for scale in SHRINK_SCALES:
        sub_budget = budget
        if budget is not None:
            left = budget.max_time - (time.perf_counter() - t0)
            if left <= 0:
                rep.message += "; no time left to analyse a smaller box"
                return
            sub_budget = replace(budget, max_time=left)
        sub_e = np.where(bounds[:, 1:] > bounds[:, :1], e_n + scale * (bounds - e_n), bounds)
        smaller = _shrunk(uncertainty, robot, sub_e, scale)
        sub = analyze(uncertainty=smaller, budget=sub_budget, shrink_on_failure=False,
                      **inputs)
        if sub.success:
            rep.reduced, rep.reduced_scale = sub, scale
            box = ParameterSpace(robot, smaller, np.asarray(sub.lengths, float),
                                 robot.young_moduli)
            ranges = ", ".join(f"{n} in [{lo:.6g}, {hi:.6g}]"
                               for n, lo, hi in zip(box.names, box.lower, box.upper,
                                                    strict=True))
            rep.message += (f"; the box shrunk to {100 * scale:g} % of every range around "
                            f"the nominal ({ranges}): {sub.status} (see 'reduced')")
            return
    rep.message += (f"; step 1 does not reach every code of the box shrunk to "
                    f"{100 * SHRINK_SCALES[-1]:g} % either")


def _code_failure(walk: WalkResult, code: int) -> dict:
    """The ``failure`` and ``stopped_at`` fields of an unsolved code's result."""
    if code in walk.failures:
        stop = walk.failures[code]
        return {"failure": f"{stop.text} (at {100 * stop.fraction:.3g} % of the path)",
                "stopped_at": list(stop.parameters)}
    if code in walk.unreached:
        return {"failure": f"not attempted: code {walk.unreached[code]}, which it is "
                           "continued from, is unknown"}
    return {}


def _report_from_walk(base: AnalysisReport, robot, nom: KinematicsResult,
                      space: ParameterSpace, walk: WalkResult) -> AnalysisReport:
    rep = base
    rep.nominal_pose = nom.pose.tolist()
    rep.nominal_fx, rep.nominal_fz = nom.fx.tolist(), nom.fz.tolist()
    rep.lengths = nom.lengths.tolist()
    rep.parameter_names = space.names
    rep.codes_total = len(walk.codes)
    rep.codes_solved = int(walk.solved.sum())
    rep.continuation_certified = walk.certified_path
    rep.continuation_stats = replace(walk.stats)
    rep.per_code = [CodeResult(code=walk.signs[k].tolist(), solved=bool(walk.solved[k]),
                               certified_path=bool(walk.certified_codes[k]),
                               error=walk.error[k].tolist(), winch=walk.tau_a[k].tolist(),
                               platform=walk.tau_b[k].tolist(),
                               **_code_failure(walk, int(walk.codes[k])))
                    for k in range(len(walk.codes))]
    if not walk.success:
        rep.status, rep.success = Status.FAILED, False
        rep.message = f"step 1: {walk.message}"
        return rep
    rep.success = True
    rep.status = Status.ESTIMATE
    rep.lower = walk.lower.tolist()
    rep.upper = walk.upper.tolist()
    rep.lower_codes = [space.signs(c)[0].tolist() for c in walk.lower_code]
    rep.upper_codes = [space.signs(c)[0].tolist() for c in walk.upper_code]
    rep.tensions = TensionReport(
        cable_names=list(robot.cable_names),
        winch_nominal=nom.tau_a.tolist(), winch_min=walk.tau_a_min.tolist(),
        winch_max=walk.tau_a_max.tolist(), platform_nominal=nom.tau_b.tolist(),
        platform_min=walk.tau_b_min.tolist(), platform_max=walk.tau_b_max.tolist())
    return rep


def analyze_length_box(robot: RobotModel, uncertainty: UncertaintyModel, l_lo: ArrayLike,
                       l_hi: ArrayLike, alpha: float = defaults.ALPHA,
                       budget: Budget | None = None,
                       pose: ArrayLike | None = None,
                       start: KinematicsResult | None = None) -> AnalysisReport:
    """Bound the pose error ``X_r(l + d, E) - X_n(l)`` and the tensions over a box of
    nominal rest lengths ``[l_lo, l_hi]`` (n,) (m) (docs/method.md §9), the length
    tolerances ``d`` and the moduli of ``uncertainty``. ``X_n(l)`` is the DK at the
    nominal moduli; the branch is the one through the DK at the centre of the box
    (``pose``: its optional initial guess, as in :func:`nominal_state`). The
    orientation error of a spatial robot is the rotation vector of ``R_r R_n^T``
    (rad), both rotations varying over the box. ``start``: a nominal state (nominal
    moduli) at rest lengths inside the box, the branch's start instead of the DK at
    the centre (a cell of poses, :func:`analyze_pose_cell`).
    """
    t0 = time.perf_counter()
    base = AnalysisReport.failed("", robot, alpha=alpha)
    lo, hi = np.asarray(l_lo, float), np.asarray(l_hi, float)
    base.lengths_box = [[float(a), float(b)] for a, b in zip(lo, hi, strict=False)]
    if not (np.isfinite(alpha) and alpha > 0):
        base.message = f"alpha must be a positive number, got {alpha!r}"
        return base
    if (lo.shape != (robot.n_cables,) or hi.shape != lo.shape
            or not np.all(np.isfinite(lo) & np.isfinite(hi)) or np.any(lo <= 0)
            or np.any(lo > hi)):
        base.message = (f"length box: need {robot.n_cables} finite pairs 0 < lo <= hi, got "
                        f"{base.lengths_box}")
        return base
    points, com = uncertainty.geometry_names(robot)
    if uncertainty.uncertain_mass or uncertainty.uncertain_wrench or points or com:
        base.message = ("length box: not available with an uncertain load or geometry yet "
                        "(analyse the rest lengths as a point)")
        return base
    centre = 0.5 * (lo + hi)
    nom = nominal_state(robot, pose, centre, None) if start is None else start
    base.timings = {"nominal": time.perf_counter() - t0}
    if not nom.success:
        base.message = f"nominal state at the centre of the length box: {nom.message}"
        return base
    start_lengths = None if start is None else np.asarray(start.lengths, float)
    base.nominal_pose = nom.pose.tolist()
    base.lengths = (centre if start_lengths is None else start_lengths).tolist()
    base.nominal_fx, base.nominal_fz = nom.fx.tolist(), nom.fz.tolist()
    base.redundancy_resolution = ("none (box of rest lengths given)" if start is None
                                  else start.redundancy)
    if not robot.planar and np.any(nom.pose[3:6] != 0.0):
        # R = exp([s]) R_c: the error log(R_r R_n^T) is that of the turned unknowns
        robot, nom = identity_nominal(robot, nom)
    try:
        vr = verify_length_box(robot, uncertainty, lo, hi, nom.y, alpha,
                               replace(budget or Budget(), since=t0),
                               start_lengths=start_lengths)
    except ValueError as exc:
        base.message = f"length box: {exc}"
        return base
    rep = base
    rep.success = True
    rep.parameter_names = list(vr.stats.parameters or [])
    rep.certificates = {name: {"min": a, "max": b} for name, (a, b) in vr.sides.items()}
    rep.verification_stats = vr.stats

    def side(c):        # the proven bound, else the best proven attained value
        return c.bound if c.certified else c.best

    rep.lower = [side(vr.sides[d][0]) for d in robot.dof_names]
    rep.upper = [side(vr.sides[d][1]) for d in robot.dof_names]
    names = robot.cable_names
    rep.tensions = TensionReport(
        cable_names=list(names),
        winch_nominal=nom.tau_a.tolist(),
        winch_min=[side(vr.sides[f"winch_{c}"][0]) for c in names],
        winch_max=[side(vr.sides[f"winch_{c}"][1]) for c in names],
        platform_nominal=nom.tau_b.tolist(),
        platform_min=[side(vr.sides[f"platform_{c}"][0]) for c in names],
        platform_max=[side(vr.sides[f"platform_{c}"][1]) for c in names])
    rep.certified = vr.certified
    rep.alpha = vr.alpha
    rep.status = Status.OK if vr.certified else Status.NOT_CERTIFIED
    rep.message = "; ".join(([] if vr.certified else [f"step 2: {vr.message}"])
                            + ([f"step 2: {vr.warning}"] if vr.warning else []))
    rep.timings["step2"] = vr.elapsed
    rep.timings["total"] = time.perf_counter() - t0
    return rep


def analyze_pose_cell(robot: RobotModel, uncertainty: UncertaintyModel, lo: ArrayLike,
                      hi: ArrayLike, redundancy: Redundancy, alpha: float = defaults.ALPHA,
                      budget: Budget | None = None) -> AnalysisReport:
    """Bound the pose error and the tensions at every nominal pose of the cell
    ``[lo, hi]`` (dof,) (m, rad; world frame, z up), not only at its centre
    (docs/method.md §13): the IK (``redundancy`` must fix values) is proven over the
    cell (:func:`~cdpr_accuracy.certify.pose_cell.enclose_ik_over_cell`), which gives
    a box of rest lengths containing those of every pose of the cell, and
    :func:`analyze_length_box` bounds ``X_r(l + d, E) - X_n(l)`` over it on the branch
    through the IK solution at the centre of the cell. The report's ``pose_box`` is
    the cell; ``certified`` means the bounds hold for every pose in it. A cell of zero
    width is the point analysis of its pose (:func:`analyze`).
    """
    t0 = time.perf_counter()
    lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
    base = AnalysisReport.failed("", robot, alpha=alpha)
    base.pose_box = [[float(a), float(b)] for a, b in zip(lo_a, hi_a, strict=False)]
    if (lo_a.shape != (robot.dof,) or hi_a.shape != lo_a.shape
            or not np.all(np.isfinite(lo_a) & np.isfinite(hi_a)) or np.any(lo_a > hi_a)):
        base.message = (f"pose cell: need {robot.dof} finite pairs lo <= hi, got "
                        f"{base.pose_box}")
        return base
    centre = 0.5 * (lo_a + hi_a)
    ik = nominal_state(robot, centre, None, redundancy)
    base.timings = {"nominal": time.perf_counter() - t0}
    if not ik.success:
        base.message = f"nominal state at the centre of the cell: {ik.message}"
        return base
    if not np.any(hi_a > lo_a):       # one pose: the point analysis
        rep = analyze(robot, uncertainty, pose=centre, redundancy=redundancy, alpha=alpha,
                      budget=replace(budget or Budget(), since=t0))
        rep.pose_box = base.pose_box
        return rep
    cell = enclose_ik_over_cell(robot, lo_a, hi_a, redundancy, ik.lengths, ik.fx, ik.fz)
    base.timings["cell"] = time.perf_counter() - t0
    if not cell.ok:
        base.message = f"pose cell: {cell.message}"
        return base
    rep = analyze_length_box(robot, uncertainty, cell.lengths[:, 0], cell.lengths[:, 1],
                             alpha=alpha, budget=replace(budget or Budget(), since=t0),
                             start=ik)
    rep.pose_box = base.pose_box
    rep.timings["cell"] = base.timings["cell"]
    return rep


def analyze_scenario(scenario: Scenario, alpha: float | None = None,
                     certify: bool | None = None,
                     certified_continuation: bool | None = None,
                     max_time: float | None = None,
                     walk: str | None = None,
                     max_memory: float | None = None,
                     shrink_on_failure: bool = True) -> AnalysisReport:
    """:func:`analyze` with everything taken from a scenario (overrides optional;
    ``max_memory`` in MiB). Unlike :func:`analyze`, a step 1 that stops short of some
    codes also analyses the shrunk box (``shrink_on_failure``, the command line's
    ``analyze``; the node, replay and workspace maps do not spend time on it).
    """
    nom = scenario.nominal
    an = scenario.analysis
    budget = Budget(max_boxes=an.max_boxes,
                    max_time=an.max_time if max_time is None else max_time,
                    max_memory=an.max_memory if max_memory is None else max_memory)
    if nom.lengths_box is not None:
        box = np.array(nom.lengths_box, dtype=float)
        return analyze_length_box(scenario.robot, scenario.uncertainty, box[:, 0], box[:, 1],
                                  alpha=scenario.analysis.alpha if alpha is None else alpha,
                                  budget=budget, pose=nom.pose)
    return analyze(scenario.robot, scenario.uncertainty, pose=nom.pose, lengths=nom.lengths,
                   redundancy=nom.redundancy,
                   alpha=scenario.analysis.alpha if alpha is None else alpha,
                   certify=scenario.analysis.certify if certify is None else certify,
                   certified_continuation=certified_continuation, budget=budget,
                   walk=scenario.analysis.walk if walk is None else walk,
                   shrink_on_failure=shrink_on_failure)

"""The result objects every front end shares (CLI, ROS node, bag replay, workspace).

:class:`AnalysisReport` holds numbers in SI units (m, rad, N, s), pose errors
``X_r - X_n`` in the world frame (z up, docs/method.md §1), sign codes as lists of
+1/-1 in ``parameter_names`` order, a :class:`Status`, the step-2
:class:`~cdpr_accuracy.uncertainty.verify.SideCertificate` of every side and the
step-1 :class:`~cdpr_accuracy.uncertainty.continuation.ContinuationStats`. Dicts
appear only at the edge: :meth:`AnalysisReport.to_dict` / :meth:`~AnalysisReport.to_json`.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from enum import StrEnum
from typing import Any

from .model.robot import RobotModel
from .uncertainty.continuation import ContinuationStats
from .uncertainty.verify import SideCertificate, VerificationStats

__all__ = ["AnalysisReport", "CodeResult", "SideCertificate", "Status", "TensionReport",
           "finite_json", "format_code"]


class Status(StrEnum):
    """Outcome of an analysis; the values are the strings of the JSON ``status``.

    ``OK``: every bound certified; ``ESTIMATE``: step 1 only (candidates, not
    certified); ``NOT_CERTIFIED``: step 2 ran but could not prove every side;
    ``FAILED``: no result (the message says why). The ROS messages carry the same
    four as constants (:data:`cdpr_accuracy.messages.STATUS_CODES`).
    """

    OK = "ok"
    ESTIMATE = "estimate"
    NOT_CERTIFIED = "not_certified"
    FAILED = "failed"


def format_code(code: list[int]) -> str:
    """A sign code as text, e.g. ``(+1, -1, -1, +1)``."""
    return "(" + ", ".join(f"{c:+d}" for c in code) + ")"


@dataclass
class TensionReport:
    """Tensions (N) per cable at the winch end A and the platform end B: at the
    nominal state, and min/max over the analysed parameter box.
    """

    cable_names: list[str]
    winch_nominal: list[float]
    winch_min: list[float]
    winch_max: list[float]
    platform_nominal: list[float]
    platform_min: list[float]
    platform_max: list[float]

    def to_dict(self) -> dict:
        """The JSON form: ``cable_names``, ``winch`` and ``platform`` with
        ``nominal``, ``min``, ``max``.
        """
        return {"cable_names": self.cable_names,
                "winch": {"nominal": self.winch_nominal, "min": self.winch_min,
                          "max": self.winch_max},
                "platform": {"nominal": self.platform_nominal, "min": self.platform_min,
                             "max": self.platform_max}}


@dataclass
class CodeResult:
    """One status code of step 1: ``code`` signs (+1 upper bound), ``solved``,
    ``certified_path`` (its continuation is certified), the pose ``error``
    ``X_r - X_n`` (m, rad) and the tensions ``winch`` (at A) / ``platform`` (at B), N.
    An unsolved code says why in ``failure`` (its path stopped: a slack cable, a fold
    of the branch, the corrector or the time budget; or the code it is continued from
    is unknown) and, when its own path stopped, ``stopped_at``: the parameters (Pa, m)
    of the last point reached.
    """

    code: list[int]
    solved: bool
    certified_path: bool
    error: list[float]
    winch: list[float]
    platform: list[float]
    failure: str = ""
    stopped_at: list[float] = field(default_factory=list)


@dataclass
class AnalysisReport:
    """Outcome of one accuracy analysis.

    ``status``: a :class:`Status` (``ok``: all bounds certified, ``estimate``: step 1
    only, ``not_certified``: step 2 could not prove every side, see ``certificates``,
    ``failed``: no result, ``message`` says why).
    ``lower``/``upper``: bounds of ``X_r - X_n`` per dof: the certified bounds where a
    side is proven, else the step-1 candidate (an attained value, not a bound: the
    JSON's ``lower_certified``/``upper_certified`` and ``min_certified``/
    ``max_certified`` of the tensions, and a ``*`` in the table, mark which is which;
    :meth:`proven`); ``certified`` is true only when every
    side (pose and tensions) was proven to accuracy ``alpha``. ``certificates``: per
    objective (dof name, ``winch_<cable>``, ``platform_<cable>``) and side
    (``"min"``/``"max"``) a :class:`SideCertificate`. ``lengths_box``: the box of
    nominal rest lengths analysed (docs/method.md §9): ``X_n`` then depends on the
    lengths, ``nominal_pose``/``lengths`` are at its centre, and there are no status
    codes (no step 1). ``pose_box``: the cell of nominal poses analysed (docs/method.md
    §13; ``lengths_box`` then encloses their rest lengths, ``nominal_pose`` is the centre
    of the cell and the bounds hold for every pose of the cell). ``per_code``: a
    :class:`CodeResult` per status code visited. ``verification_stats``: the step-2
    :class:`~cdpr_accuracy.uncertainty.verify.VerificationStats` (None when step 2
    did not run). ``reduced``: when step 1 could not reach every code (a fold of the
    branch, a slack cable), the analysis of the largest box shrunk towards the nominal
    (``reduced_scale`` of every range: 1/2, 1/4 or 1/8) whose step 1 reached every
    code, or None; it is a separate result for a smaller box, never the bounds of this
    one.
    """

    success: bool
    status: Status
    message: str
    robot: str = ""
    dof_names: list[str] = field(default_factory=list)
    cable_names: list[str] = field(default_factory=list)
    nominal_pose: list[float] = field(default_factory=list)
    nominal_fx: list[float] = field(default_factory=list)
    nominal_fz: list[float] = field(default_factory=list)
    lengths: list[float] = field(default_factory=list)
    redundancy_resolution: str = ""
    parameter_names: list[str] = field(default_factory=list)
    lower: list[float] = field(default_factory=list)
    upper: list[float] = field(default_factory=list)
    lower_codes: list[list[int]] = field(default_factory=list)
    upper_codes: list[list[int]] = field(default_factory=list)
    certified: bool = False
    alpha: float = math.nan
    tensions: TensionReport | None = None
    codes_total: int = 0
    codes_solved: int = 0
    continuation_certified: bool = False
    continuation_stats: ContinuationStats | None = None
    per_code: list[CodeResult] = field(default_factory=list)
    certificates: dict[str, dict[str, SideCertificate]] = field(default_factory=dict)
    verification_stats: VerificationStats | None = None
    lengths_box: list[list[float]] = field(default_factory=list)
    pose_box: list[list[float]] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    reduced: AnalysisReport | None = None
    reduced_scale: float = math.nan

    @classmethod
    def failed(cls, message: str, robot: RobotModel | None = None,
               alpha: float = math.nan, lengths: Sequence[float] = ()) -> AnalysisReport:
        """A report with status ``failed`` and ``message``; the robot's names when given,
        the rest lengths (m) the analysis was asked for.
        """
        return cls(False, Status.FAILED, message, robot=robot.name if robot else "",
                   dof_names=list(robot.dof_names) if robot else [],
                   cable_names=list(robot.cable_names) if robot else [],
                   alpha=float(alpha), lengths=[float(v) for v in lengths])

    def proven(self, objective: str, side: str) -> bool:
        """True when the value of ``objective`` (a dof name, ``winch_<cable>``,
        ``platform_<cable>``) on ``side`` (``"min"``/``"max"``) is a certified bound;
        False for a step-1 candidate or an unproven side.
        """
        c = self.certificates.get(objective, {}).get(side)
        return bool(c is not None and c.certified)

    @property
    def certificate_list(self) -> list[SideCertificate]:
        """Every side's certificate, objective by objective (min, then max)."""
        return [c for sides in self.certificates.values() for c in sides.values()]

    def to_dict(self) -> dict:
        """The JSON form (the keys of ``cdpr-accuracy analyze --json``)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["status"] = str(self.status)
        d["tensions"] = self.tensions.to_dict() if self.tensions else None
        d["lower_certified"] = [self.proven(n, "min") for n in self.dof_names]
        d["upper_certified"] = [self.proven(n, "max") for n in self.dof_names]
        if self.tensions:
            for kind in ("winch", "platform"):
                for side in ("min", "max"):
                    d["tensions"][kind][f"{side}_certified"] = [
                        self.proven(f"{kind}_{c}", side) for c in self.tensions.cable_names]
        d["continuation_stats"] = (self.continuation_stats.to_dict()
                                   if self.continuation_stats else {})
        vs = self.verification_stats
        d["verification_stats"] = dict(vs.to_dict(), elapsed=vs.elapsed) if vs else {}
        d["per_code"] = [asdict(c) for c in self.per_code]
        d["reduced"] = self.reduced.to_dict() if self.reduced is not None else None
        d["certificates"] = {name: {side: c.to_dict() for side, c in sides.items()}
                             for name, sides in self.certificates.items()}
        return copy.deepcopy(d)

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON (NaN and infinities as null)."""
        return json.dumps(finite_json(self.to_dict()), indent=2)

    def format_table(self) -> str:
        """Human-readable tables (pose-error extrema with codes, tensions, timings)."""
        lines = [f"robot {self.robot}: {self.status.upper()}"
                 + (f" - {self.message}" if self.message else "")]
        if not self.success:
            if self.reduced is not None:
                lines += ["", f"the box shrunk to {100 * self.reduced_scale:g} % of every "
                          "range around the nominal (a smaller box, not this one):",
                          self.reduced.format_table()]
            return "\n".join(lines)
        lines.append(f"nominal pose ({', '.join(self.dof_names)}) = "
                     f"({', '.join(f'{v:.10g}' for v in self.nominal_pose)})")
        lines.append("rest lengths L0 = " + ", ".join(
            f"{n}: {v:.9f} m" for n, v in zip(self.cable_names, self.lengths, strict=False)))
        if self.redundancy_resolution:
            lines.append(f"IK redundancy resolution: {self.redundancy_resolution}")
        if self.pose_box:
            lines.append("cell of nominal poses: " + ", ".join(
                f"{n}: [{a:.9g}, {b:.9g}]" for n, (a, b) in zip(self.dof_names, self.pose_box,
                                                               strict=False)))
        if self.lengths_box:
            lines.append("box of nominal rest lengths: " + ", ".join(
                f"{n}: [{a:.9f}, {b:.9f}] m" for n, (a, b) in zip(self.cable_names,
                                                                  self.lengths_box, strict=False)))
            lines.append(f"parameters ({len(self.parameter_names)}; l: nominal length, "
                         "d: tolerance, E: modulus): " + ", ".join(self.parameter_names))
        else:
            m = len(self.parameter_names)
            lines.append(f"uncertain parameters ({m}, {1 << m} extremal combinations): "
                         + ", ".join(self.parameter_names))
            cont = ("certified (parametric Krawczyk branch enclosures)"
                    if self.continuation_certified else "NOT certified")
            if self.continuation_stats and self.continuation_stats.certificates_skipped:
                cont = "not certified separately (step 2 proves the branch over the box)"
            elif self.continuation_stats and self.continuation_stats.certification is None:
                cont = "not certified (float walk only)"
            visited = ("" if self.codes_total == 1 << m else
                       f" (predicted walk: {self.codes_total} of {1 << m} codes visited)")
            lines.append(f"step 1: {self.codes_solved}/{self.codes_total} codes solved"
                         f"{visited}, continuation {cont}")
        n_cert = sum(c.certified for c in self.certificate_list)
        n_sides = len(self.certificate_list)
        detail = f" ({n_cert}/{n_sides} sides proven)" if n_sides else " (step 2 not run)"
        lines.append(f"bounds certified to alpha = {self.alpha:g}: "
                     f"{'yes' if self.certified else 'no'}{detail}")
        lines.append("")
        w = max(len(n) for n in self.dof_names)
        cw = 6 * len(self.parameter_names) if self.lower_codes else 4
        # decimals: 7, or one more than alpha resolves (alpha = 1e-9: 10)
        dec = 7
        if math.isfinite(self.alpha) and self.alpha > 0:
            dec = min(12, max(7, math.ceil(-math.log10(self.alpha)) + 1))
        fw = max(14, dec + 5)
        hdr = f"{'dof':<{w}}  {'min X_r - X_n':>{fw}}  {'code':<{cw}}" \
              f"  {'max X_r - X_n':>{fw}}  code"
        lines.append(hdr)
        lines.append("-" * len(hdr))
        def cell(value: float, objective: str, side: str, width: int, fmt: str) -> str:
            """A value, ``*`` after it when it is a candidate (not a proven bound)."""
            mark = " " if self.proven(objective, side) else "*"
            return f"{value:>{width}{fmt}}{mark}"

        for i, name in enumerate(self.dof_names):
            lo_c = format_code(self.lower_codes[i]) if self.lower_codes else "-"
            hi_c = format_code(self.upper_codes[i]) if self.upper_codes else "-"
            lines.append(f"{name:<{w}}  {cell(self.lower[i], name, 'min', fw, f'.{dec}f')} "
                         f"{lo_c:<{cw}}  {cell(self.upper[i], name, 'max', fw, f'.{dec}f')} "
                         f"{hi_c}")
        missing = [f"{c.objective} {c.side}: {c.reason}"
                   for c in self.certificate_list if not c.certified]
        if missing:
            lines.append("not certified: " + "; ".join(missing[:6])
                         + (f"; ... ({len(missing)} sides)" if len(missing) > 6 else ""))
        if self.tensions:
            t = self.tensions
            lines.append("")
            # each value in 11 columns and its mark (a space or ``*``) in the 12th, so
            # that tensions of tens of kilonewtons keep their columns apart
            lines.append(f"{'cable':<10} {'winch (A) nominal':>18} {'min':>11} {'max':>11} "
                         f"  {'platform (B) nominal':>20} {'min':>11} {'max':>11}  [N]")
            for i, name in enumerate(t.cable_names):
                wn, pn = f"winch_{name}", f"platform_{name}"
                lines.append(f"{name:<10} {t.winch_nominal[i]:>18.4f} "
                             f"{cell(t.winch_min[i], wn, 'min', 11, '.4f')}"
                             f"{cell(t.winch_max[i], wn, 'max', 11, '.4f')}  "
                             f"{t.platform_nominal[i]:>20.4f} "
                             f"{cell(t.platform_min[i], pn, 'min', 11, '.4f')}"
                             f"{cell(t.platform_max[i], pn, 'max', 11, '.4f')}")
        if not all(c.certified for c in self.certificate_list) or not self.certificate_list:
            lines.append("")
            lines.append("* a candidate (a value attained at that code or parameter point), "
                         "not a proven bound: the extremum may lie beyond it")
        if self.timings:
            lines.append("")
            lines.append("timings: " + ", ".join(f"{k} {v * 1e3:.2f} ms"
                                                 for k, v in self.timings.items()))
        return "\n".join(lines)


def finite_json(obj: Any) -> Any:
    """``obj`` with every NaN or infinite float replaced by None (JSON has neither)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    return obj

"""The parts of :mod:`cdpr_accuracy.messages`: the status table against the .msg
constants, the package's exports, and that the package stays ROS-free."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from cdpr_accuracy import messages as mf
from cdpr_accuracy.messages import fields, markers, validation
from cdpr_accuracy.report import AnalysisReport, Status

MSG_DIR = Path(__file__).resolve().parents[2] / "msg_defs" / "msg"


def _msg_constants(name: str) -> dict[str, int]:
    text = (MSG_DIR / f"{name}.msg").read_text()
    return {m[1]: int(m[2]) for m in re.finditer(r"^uint8 (\w+)=(\d+)", text, re.M)}


@pytest.mark.parametrize("name", ["PoseErrorBounds", "TensionRanges"])
def test_status_codes_are_the_msg_constants(name):
    consts = _msg_constants(name)
    assert {s.name: code for s, code in mf.STATUS_CODES.items()} == consts
    assert set(mf.STATUS_CODES) == set(Status)
    assert (mf.OK, mf.ESTIMATE, mf.NOT_CERTIFIED, mf.FAILED) == (
        consts["OK"], consts["ESTIMATE"], consts["NOT_CERTIFIED"], consts["FAILED"])


def test_status_codes_are_the_generated_constants():
    msgs = pytest.importorskip("cdpr_accuracy_msgs.msg")
    for msg in (msgs.PoseErrorBounds, msgs.TensionRanges):
        for status, code in mf.STATUS_CODES.items():
            assert getattr(msg, status.name) == code


@pytest.mark.parametrize("status", list(Status))
def test_status_code_of_a_report(status):
    rep = AnalysisReport(True, status, "")
    assert mf.status_code(rep) == mf.STATUS_CODES[status]
    assert mf.status_code(AnalysisReport(True, str(status), "")) == mf.STATUS_CODES[status]
    assert mf.status_code(AnalysisReport(False, status, "")) == mf.FAILED
    assert mf.bounds_fields(rep)["status"] == mf.tension_fields(rep)["status"]


def test_unknown_status_is_failed():
    assert mf.status_code(AnalysisReport(True, "canceled", "")) == mf.FAILED


def test_failed_report():
    rep = mf.failed_report(None, "no description", 1e-3, [1.0, 2])
    assert (rep.success, rep.status, rep.message, rep.alpha) == (
        False, "failed", "no description", 1e-3)
    assert rep.lengths == [1.0, 2.0] and rep.robot == "" and rep.dof_names == []
    assert mf.bounds_fields(rep)["status"] == mf.FAILED


def test_the_package_exports_every_name_of_its_parts():
    for module in (fields, validation, markers):
        for name in module.__all__:
            assert getattr(mf, name) is getattr(module, name), name
    assert sorted(mf.__all__) == sorted(fields.__all__ + validation.__all__
                                        + markers.__all__)


def test_messages_and_workspace_import_no_ros():
    code = ("import sys, cdpr_accuracy.messages, cdpr_accuracy.workspace; "
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'cdpr_accuracy_msgs', 'sensor_msgs', 'visualization_msgs', "
            "'std_msgs', 'matplotlib', 'distributed')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr

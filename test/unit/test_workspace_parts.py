"""The parts of :mod:`cdpr_accuracy.workspace` on their own: the executors with
plain functions (a result per job, a dead worker, the workers ending with their
parent) and the CSV/JSON of failed cells."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys

import pytest

from cdpr_accuracy.workspace import GridAxis, WorkspaceResult, executors, output
from cdpr_accuracy.workspace.run import CellResult


def _collect():
    got = []
    return got, lambda cell, count: got.append((cell, count))


def test_serial_runs_in_order_and_stops():
    got, done = _collect()
    jobs = [(4.0,), (9.0,), (16.0,)]
    assert executors.run_serial(math.sqrt, jobs, done, lambda: False) == \
        "serial (this process)"
    assert got == [(2.0, 1), (3.0, 2), (4.0, 3)]
    got, done = _collect()
    executors.run_serial(math.sqrt, jobs, done, lambda: len(got) >= 2)
    assert got == [(2.0, 1), (3.0, 2)]


def test_pool_results_and_a_dead_worker():
    got, done = _collect()
    text = executors.run_pool(2, math.sqrt, [(4.0,), (9.0,), (16.0,)], done,
                              lambda: False, lambda job, msg: pytest.fail(msg))
    assert text == "process pool (2 workers)"
    assert sorted(v for v, _ in got) == [2.0, 3.0, 4.0]
    assert [k for _, k in got] == [1, 2, 3]
    # a worker that dies: every job becomes on_error(job, text), none is lost
    got, done = _collect()
    executors.run_pool(2, os._exit, [(3,), (4,)], done, lambda: False,
                       lambda job, msg: (job, msg))
    assert sorted(job for (job, _), _ in got) == [(3,), (4,)]
    assert all(msg.startswith("worker error: BrokenProcessPool") for (_, msg), _ in got)


def test_pool_workers_end_with_their_parent():
    parent = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(0.3)"])
    code = ("import time; from cdpr_accuracy.workspace.executors import watch_parent; "
            f"watch_parent({parent.pid}, 0.05); time.sleep(60)")
    worker = subprocess.Popen([sys.executable, "-c", code])
    try:
        parent.wait(timeout=30)
        assert worker.wait(timeout=30) == 1
    finally:
        if worker.poll() is None:
            worker.kill()
            worker.wait()


def _result() -> WorkspaceResult:
    ok = CellResult(0, [0.1, -0.2, 0.0], True, "ok", True, "", lower=[-1e-3, -2e-3, -1e-4],
                    upper=[1e-3, 2e-3, 1e-4], position_error=0.5, orientation_error=0.25,
                    winch_min=[1.0, 2.0], winch_max=[3.0, 4.0], platform_min=[0.5, 1.5],
                    platform_max=[2.5, 3.5], time=0.125)
    nan = [math.nan] * 2
    failed = CellResult(1, [0.2, -0.2, 0.0], False, "failed", False, "no IK, really",
                        winch_min=nan, winch_max=nan, platform_min=nan, platform_max=nan)
    return WorkspaceResult("r", ["x", "z", "theta"], ["c1", "c2"],
                           [GridAxis("x", 0.1, 0.2, 2)], 1e-5, True, [ok, failed],
                           "serial (this process)", 1.0)


def test_csv_and_json_of_a_failed_cell(tmp_path):
    res = _result()
    assert output.csv_header(res) == res.csv_header()
    res.write_csv(tmp_path / "w.csv")
    with open(tmp_path / "w.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == output.csv_header(res)
    assert rows[0][:5] == ["index", "pose_x", "pose_z", "pose_theta", "success"]
    assert rows[0][15:19] == ["winch_min_c1", "winch_max_c1", "platform_min_c1",
                              "platform_max_c1"]
    head = dict(zip(rows[0], rows[1], strict=True))
    assert head["lower_theta"] == "-0.0001" and head["time"] == "0.1250"
    failed = dict(zip(rows[0], rows[2], strict=True))
    assert failed["upper_z"] == "nan" and failed["platform_max_c2"] == "nan"
    assert failed["message"] == "no IK, really" and failed["success"] == "0"
    res.write_json(tmp_path / "w.json")
    data = json.loads((tmp_path / "w.json").read_text())
    assert data["cells"][1]["position_error"] is None
    assert data["cells"][1]["winch_min"] == [None, None]
    assert data["axes"] == [{"name": "x", "lower": 0.1, "upper": 0.2, "count": 2}]

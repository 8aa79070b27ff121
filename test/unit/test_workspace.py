"""Workspace certification over a grid of nominal poses: grid parsing, cells against
the single-pose analysis, outputs (CSV, JSON, PNG), the process pool, and a Dask
LocalCluster giving the same numbers, cancel, and the fields of the ROS action."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.analysis import analyze
from cdpr_accuracy.cli import main
from cdpr_accuracy.model.scenario import load_scenario, scenario_from_dict
from cdpr_accuracy.workspace import GridError, WorkspaceGrid, analyze_workspace

GRID = "x=-0.1:0.1:3,z=-0.25:-0.15:2"
IK_CABLE_1 = {"resolution": "fixed_vertical_force", "cables": ["cable_1"], "value": -20.0}


@pytest.fixture(scope="module")
def scenario(config_dir):
    """The published robot with an IK that holds away from the symmetric pose (the
    vertical force of cable 1 alone fixed; the published one fixes cables 1 and 2,
    which only the symmetric poses satisfy)."""
    from cdpr_accuracy.model.scenario import parse_yaml

    d = parse_yaml((config_dir / "merlet2019_planar.yaml").read_text())
    d["robot"]["name"] = "merlet2019_planar_workspace"
    d["nominal"]["inverse_kinematics"] = IK_CABLE_1
    d["analysis"] = {"alpha": 1e-4, "certify": True, "max_time": 60.0}
    return scenario_from_dict(d, "workspace test scenario")


@pytest.fixture(scope="module")
def serial(scenario):
    grid = WorkspaceGrid.parse(GRID, scenario.robot.dof_names)
    return analyze_workspace(scenario, grid, workers=1)


def _numbers(result):
    """Every number of every cell except the compute time."""
    out = []
    for c in result.cells:
        out.append((c.index, tuple(c.pose), c.success, c.status, c.certified,
                    tuple(c.lower), tuple(c.upper), c.position_error, c.orientation_error,
                    tuple(c.winch_min), tuple(c.winch_max), tuple(c.platform_min),
                    tuple(c.platform_max)))
    return out


def test_grid_parsing_and_errors():
    names = ("x", "z", "theta")
    g = WorkspaceGrid.parse("x=-0.1:0.1:3, z=-0.2:-0.2:1", names)
    poses = g.poses([0.0, -0.2, 0.05], names)
    assert g.size == 3 and poses.shape == (3, 3)
    np.testing.assert_array_equal(poses[:, 0], [-0.1, 0.0, 0.1])
    assert np.all(poses[:, 1] == -0.2) and np.all(poses[:, 2] == 0.05)
    for bad, why in [("", "empty grid"), ("y=0:1:2", "not a pose component"),
                     ("x=0:1", "expected name=lower:upper:count"),
                     ("x=1:0:2", "lower <= upper"), ("x=0:1:0", "positive integer"),
                     ("x=0:1:2,x=0:1:2", "given twice"), ("x=a:1:2", "must be numbers"),
                     ("x=0:0:3", "empty range"), ("x=0:nan:2", "finite")]:
        with pytest.raises(GridError, match=why):
            WorkspaceGrid.parse(bad, names)


def test_cells_equal_the_single_pose_analysis(scenario, serial):
    assert len(serial.cells) == 6 and serial.success, serial.summary()
    assert serial.n_certified == 6, serial.summary()
    assert [c.index for c in serial.cells] == list(range(6))
    cell = serial.cells[4]                               # x = 0.1, z = -0.25
    np.testing.assert_array_equal(cell.pose, [0.1, -0.25, 0.0])
    an = scenario.analysis
    from cdpr_accuracy.uncertainty.verify import Budget

    rep = analyze(scenario.robot, scenario.uncertainty, pose=cell.pose,
                  redundancy=scenario.nominal.redundancy, alpha=an.alpha,
                  budget=Budget(max_time=an.max_time, max_boxes=an.max_boxes))
    assert cell.certified and rep.certified and cell.status == rep.status == "ok"
    assert cell.lower == rep.lower and cell.upper == rep.upper
    assert cell.platform_max == rep.tensions.platform_max
    far = np.maximum(np.abs(rep.lower), np.abs(rep.upper))
    assert cell.position_error == pytest.approx(math.hypot(far[0], far[1]), rel=1e-15)
    assert cell.orientation_error == pytest.approx(far[2], rel=1e-15)


def test_unreachable_cells_fail_with_the_reason_and_are_kept(published, config_dir):
    """The published IK (Fz of cables 1 and 2 both fixed) has no solution off x = 0."""
    sc, _ = published
    grid = WorkspaceGrid.parse("x=-0.1:0.1:3", sc.robot.dof_names)
    res = analyze_workspace(sc, grid, workers=1, certify=False)
    assert [c.success for c in res.cells] == [False, True, False]
    assert not res.success and res.n_failed == 2
    assert all("IK" in c.message for c in res.cells if not c.success)
    assert all(math.isnan(v) for v in res.cells[0].platform_max)
    # the same from a scenario path and the CLI's grid text
    again = analyze_workspace(str(config_dir / "merlet2019_planar.yaml"), "x=-0.1:0.1:3",
                              workers=1, certify=False)
    assert [c.success for c in again.cells] == [False, True, False]
    assert again.cells[1].upper == res.cells[1].upper


def test_process_pool_and_dask_give_the_same_numbers(scenario, serial):
    import distributed

    grid = WorkspaceGrid.parse(GRID, scenario.robot.dof_names)
    pooled = analyze_workspace(scenario, grid, workers=2)
    assert pooled.executor.startswith("process pool")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        done = []
        dasked = analyze_workspace(scenario, grid, scheduler=cluster.scheduler_address,
                                   progress=lambda k, n: done.append((k, n)))
    assert dasked.executor.startswith("dask")
    # both run the cells in fresh worker processes: bit for bit the same numbers
    assert _numbers(dasked) == _numbers(pooled)
    assert done[-1] == (6, 6) and len(done) == 6
    # in this test process (which imported codac, test/conftest.py) the same cells
    # come out a few ulps off (measured <= 4e-16 m on the bounds, also in a plain
    # python that imports codac and restores round-to-nearest; the elementwise numpy
    # functions and LAPACK give identical bits there, the cause is not found yet)
    for a, b in zip(_numbers(serial), _numbers(pooled), strict=True):
        assert a[:5] == b[:5]
        np.testing.assert_allclose(np.hstack(a[5:]), np.hstack(b[5:]), rtol=1e-12,
                                   atol=1e-15)


def test_cli_writes_csv_json_png(tmp_path, config_dir, capsys):
    import yaml

    from cdpr_accuracy.model.scenario import parse_yaml

    d = parse_yaml((config_dir / "merlet2019_planar.yaml").read_text())
    d["nominal"]["inverse_kinematics"] = IK_CABLE_1
    d["analysis"] = {"alpha": 1e-4, "certify": False}
    path = tmp_path / "ws.yaml"
    path.write_text(yaml.safe_dump(d))
    out = tmp_path / "out"
    rc = main(["workspace", str(path), "--grid", "x=-0.1:0.1:2,z=-0.25:-0.15:2",
               "--output", str(out), "--workers", "1", "--quiet"])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    assert "4 cells" in printed and "failed: 0" in printed
    with open(out / "workspace.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and all(r["success"] == "1" for r in rows)
    assert float(rows[0]["pose_x"]) == -0.1 and float(rows[3]["pose_z"]) == -0.15
    assert all(float(r["position_error"]) > 0 for r in rows)
    data = json.loads((out / "workspace.json").read_text())
    assert len(data["cells"]) == 4 and data["axes"][0]["name"] == "x"
    assert float(rows[2]["position_error"]) == data["cells"][2]["position_error"]
    png = (out / "workspace.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_cli_rejects_bad_grid_and_arguments(tmp_path, config_dir, capsys):
    for args, why in [(["--grid", "q=0:1:2"], "not a pose component"),
                      (["--grid", "x=0:1:2", "--workers", "0"], "--workers"),
                      (["--grid", "x=0:1:2", "--alpha", "-1"], "--alpha")]:
        rc = main(["workspace", str(config_dir / "merlet2019_planar.yaml"), "--output",
                   str(tmp_path / "o"),
                   "--quiet", *args])
        assert rc == 2
        assert why in capsys.readouterr().err


@pytest.mark.parametrize("workers", [1, 2])
def test_cancel_keeps_finished_cells_and_marks_the_others(scenario, serial, workers):
    """``cancel()`` true after the first finished cell: no new cell starts, the
    finished ones are kept with their numbers, every other cell is 'canceled'."""
    grid = WorkspaceGrid.parse("x=-0.1:0.1:4,z=-0.25:-0.15:3", scenario.robot.dof_names)
    seen = []
    res = analyze_workspace(scenario, grid, workers=workers, certify=False,
                            on_cell=lambda c, k, n: seen.append((c.index, k, n)),
                            cancel=lambda: len(seen) >= 1)
    assert res.canceled and len(res.cells) == 12
    done = [c for c in res.cells if c.status != "canceled"]
    assert [k for _, k, _ in seen] == list(range(1, len(done) + 1))
    assert all(n == 12 for _, _, n in seen)
    assert sorted(i for i, _, _ in seen) == sorted(c.index for c in done)
    # serial: exactly one cell; the pool: the cells already handed to its processes
    assert len(done) == 1 if workers == 1 else 1 <= len(done) <= 12 - 4
    assert all(c.success for c in done)
    canceled = [c for c in res.cells if c.status == "canceled"]
    assert all(not c.success and c.message == "canceled before this cell ran"
               and math.isnan(c.position_error) for c in canceled)
    assert res.n_failed == len(canceled) and not res.success
    assert f"canceled: {len(canceled)} cells not run" in res.summary()
    assert res.to_dict()["canceled"] is True
    assert [c.index for c in res.cells] == list(range(12))


def test_workspace_action_fields(scenario):
    """The goal, result and feedback of AnalyzeWorkspace.action (ROS-free)."""
    from cdpr_accuracy import messages as mf

    robot = scenario.robot
    grid = mf.workspace_grid(["x", "z"], [-0.1, -0.25], [0.1, -0.15], [3, 2], robot, 6)
    assert grid.size == 6 and [a.name for a in grid.axes] == ["x", "z"]
    for args, text in [((["x"], [0, 1], [1], [2]), "axis_lower has 2 values for 1"),
                       ((["x"], [0], [1], []), "axis_count has 0 values"),
                       (([], [], [], []), "axis_names is empty"),
                       ((["y"], [0], [1], [2]), "'y' is not a pose component"),
                       ((["x"], [math.nan], [1], [2]), "finite lower <= upper"),
                       ((["x"], [0], [1], [0]), "count must be a positive integer"),
                       ((["x", "z"], [0, 0], [1, 1], [3, 3]), "9 cells, more than")]:
        with pytest.raises(mf.InputError, match=re.escape(text)):
            mf.workspace_grid(*args, robot, 6)
    # a run with an unreachable cell (the published IK holds only at x = 0)
    pub = load_scenario(Path(__file__).resolve().parents[2] / "config"
                        / "merlet2019_planar.yaml")
    res = analyze_workspace(pub, WorkspaceGrid.parse("x=-0.1:0.1:3", robot.dof_names),
                            workers=1, certify=False)
    f = mf.workspace_result_fields(res, robot.dof_names)
    assert f["status"] == mf.WS_PARTIAL and f["cells_total"] == 3 and f["cells_failed"] == 2
    assert "3 cells: 0 certified, 2 failed" in f["message"]
    lower = np.reshape(f["lower"], (3, 3))
    assert np.all(np.isnan(lower[[0, 2]])) and lower[1].tolist() == res.cells[1].lower
    assert f["poses"] == [v for c in res.cells for v in c.pose]
    assert f["cell_status"] == ["failed", "estimate", "failed"]
    assert f["certified"] == [False] * 3
    assert math.isnan(f["max_position_error"])              # no certified cell
    empty = mf.workspace_result_fields(None, robot.dof_names, message="bad goal")
    assert empty["status"] == mf.WS_FAILED and empty["message"] == "bad goal"
    assert empty["cells_total"] == 0 and "lower" not in empty
    # the request fields shared by AnalyzePose and AnalyzeWorkspace
    assert [mf.certify_choice(v, d) for v, d in ((0, True), (0, False), (1, False),
                                                 (2, True))] == [True, False, True, False]
    with pytest.raises(mf.InputError, match=re.escape("certify must be CERTIFY_DEFAULT (0)")):
        mf.certify_choice(3, True)
    assert mf.finite_number("alpha", 1e-5) == 1e-5
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(mf.InputError, match="alpha must be a finite number"):
            mf.finite_number("alpha", bad)
    assert mf.workspace_feedback_fields(2, 6, 1, 0) == {
        "cells_done": 2, "cells_total": 6, "cells_certified": 1, "cells_failed": 0}


def test_cli_ctrl_c_writes_the_cells_done_and_exits_130(tmp_path, config_dir):
    """SIGINT during `cdpr-accuracy workspace`: the running cell finishes, the outputs
    hold every cell (those not run as canceled), exit status 130."""
    import signal
    import subprocess
    import sys
    import time

    exe = Path(sys.executable).with_name("cdpr-accuracy")
    out = tmp_path / "out"
    err = tmp_path / "stderr.txt"
    with open(err, "w") as f:
        proc = subprocess.Popen([str(exe), "workspace",
                                 str(config_dir / "merlet2019_planar_workspace.yaml"),
                                 "--grid", "x=-0.1:0.1:8,z=-0.25:-0.15:5", "--workers", "1",
                                 "--output", str(out)], stdout=subprocess.PIPE, stderr=f,
                                text=True)
        deadline = time.monotonic() + 120
        while not re.search(r"\b[1-9]\d*/40\b", err.read_text()):  # a cell is done
            assert proc.poll() is None and time.monotonic() < deadline, err.read_text()
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.read_text()
    assert "interrupted: finishing the running cells" in err.read_text()
    assert "canceled:" in stdout and "cells not run" in stdout
    data = json.loads((out / "workspace.json").read_text())
    assert data["canceled"] is True and len(data["cells"]) == 40
    status = [c["status"] for c in data["cells"]]
    done = [s for s in status if s != "canceled"]
    assert 1 <= len(done) < 40 and all(s == "ok" for s in done)
    with open(out / "workspace.csv") as f:
        assert len(list(csv.DictReader(f))) == 40

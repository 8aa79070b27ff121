"""Certified bounds over cells of poses (docs/method.md §13): the IK enclosure over a
cell, the analysis of a cell and the ``--cells`` workspace, checked against the
independent statics of ``independent_statics.py``."""

import csv
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from certified_checks import assert_inside
from independent_statics import cell_samples

from cdpr_accuracy import analysis as analysis_module
from cdpr_accuracy.analysis import analyze, analyze_pose_cell
from cdpr_accuracy.certify.pose_cell import enclose_ik_over_cell
from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
from cdpr_accuracy.model.scenario import Redundancy, load_scenario
from cdpr_accuracy.uncertainty.verify import Budget
from cdpr_accuracy.workspace import analyze_workspace
from cdpr_accuracy.workspace import run as workspace_run

CONFIG = Path(__file__).resolve().parents[2] / "config"
CENTRE = np.array([0.05, -0.25, 0.0])


@pytest.fixture(scope="module")
def planar():
    """The planar workspace scenario (E in [4e6, 5e6] Pa, Fz of cable_1 fixed)."""
    return load_scenario(CONFIG / "merlet2019_planar_workspace.yaml")


@pytest.fixture(scope="module")
def cell_report(planar):
    """A certified 5 mm x 5 mm cell around CENTRE."""
    half = np.array([0.0025, 0.0025, 0.0])
    rep = analyze_pose_cell(planar.robot, planar.uncertainty, CENTRE - half, CENTRE + half,
                            planar.nominal.redundancy, alpha=1e-5)
    return rep


def test_the_ik_enclosure_holds_the_independent_ik_of_every_sampled_pose(planar,
                                                                        cell_report):
    rep = cell_report
    box = np.array(rep.lengths_box)
    _, _, _, lengths = cell_samples(planar.robot, planar.uncertainty, rep,
                                    planar.nominal.redundancy, 24, np.random.default_rng(2))
    assert lengths.shape == (24, 4)
    assert np.all((box[:, 0] <= lengths) & (lengths <= box[:, 1]))
    # the lengths move across the box: it is not much wider than their spread
    spread = lengths.max(axis=0) - lengths.min(axis=0)
    assert np.all(spread > 0.3 * (box[:, 1] - box[:, 0])), (spread, box)
    # weakened on purpose: the enclosure of the centre alone misses the other poses
    r = planar.robot
    ik = solve_inverse_kinematics(r, CENTRE, planar.nominal.redundancy)
    point = enclose_ik_over_cell(r, CENTRE, CENTRE, planar.nominal.redundancy, ik.lengths,
                                 ik.fx, ik.fz)
    assert point.ok
    outside = (lengths < point.lengths[:, 0]) | (lengths > point.lengths[:, 1])
    assert outside.any(axis=1).sum() >= 20


def test_a_certified_cell_bounds_every_sampled_pose(planar, cell_report):
    rep = cell_report
    assert rep.success and rep.certified and rep.status == "ok", rep.message
    assert rep.pose_box and len(rep.lengths_box) == 4
    err, tau_a, tau_b, _ = cell_samples(planar.robot, planar.uncertainty, rep,
                                        planar.nominal.redundancy, 60,
                                        np.random.default_rng(3))
    assert err.shape == (60, 3)
    assert_inside(rep, err, tau_a, tau_b)
    # the cell's bounds contain the point analysis of its centre and are close to it
    point = analyze(planar.robot, planar.uncertainty, pose=CENTRE,
                    redundancy=planar.nominal.redundancy, alpha=1e-5)
    assert point.certified
    assert np.all(np.array(rep.lower) <= np.array(point.lower) + 1e-5)
    assert np.all(np.array(rep.upper) >= np.array(point.upper) - 1e-5)
    assert np.max(np.abs(np.array(rep.upper) - np.array(point.upper))) < 5e-3


def test_cell_refusals(planar):
    r, unc = planar.robot, planar.uncertainty
    lo, hi = CENTRE - 0.001, CENTRE + 0.001
    rep = analyze_pose_cell(r, unc, lo, hi, Redundancy("min_tension_norm"))
    assert rep.status == "failed" and "fixes values" in rep.message
    rep = analyze_pose_cell(r, unc, hi, lo, planar.nominal.redundancy)
    assert rep.status == "failed" and "lo <= hi" in rep.message
    rep = analyze_pose_cell(r, unc, [np.nan, 0, 0], hi, planar.nominal.redundancy)
    assert rep.status == "failed" and "finite" in rep.message
    two = Redundancy("fixed_vertical_force", ("cable_1", "cable_2"), (-20.0, -20.0))
    ik = solve_inverse_kinematics(r, CENTRE, planar.nominal.redundancy)
    got = enclose_ik_over_cell(r, lo, hi, two, ik.lengths, ik.fx, ik.fz)
    assert not got.ok and "square" in got.message and np.isnan(got.lengths).all()
    with pytest.raises(ValueError, match="fixes values"):
        analyze_workspace(load_scenario(CONFIG / "cogiro.yaml"),
                          "x=-0.01:0.01:2", cells=True, certify=True, workers=1)
    with pytest.raises(ValueError, match="certify"):
        analyze_workspace(planar, "x=0.04:0.05:2", cells=True, certify=False, workers=1)


def test_workspace_cells_writes_the_cells_and_certifies_them(planar, tmp_path):
    res = analyze_workspace(planar, "x=0.049:0.051:2,z=-0.25:-0.25:1", cells=True,
                            workers=1, max_time=60)
    assert res.cells_mode and res.n_certified == 2, res.summary()
    for c in res.cells:
        assert c.cell_upper[0] - c.cell_lower[0] == pytest.approx(0.002)
        assert c.cell_lower[1] == c.cell_upper[1] == -0.25 and c.subcells == 1
    res.write_csv(tmp_path / "w.csv")
    res.write_json(tmp_path / "w.json")
    rows = list(csv.DictReader(open(tmp_path / "w.csv")))
    assert len(rows) == 2 and float(rows[0]["cell_lower_x"]) == pytest.approx(0.048)
    assert rows[1]["subcells"] == "1" and rows[1]["certified"] == "1"
    data = json.loads((tmp_path / "w.json").read_text())
    assert data["cells_mode"] is True and data["cells"][0]["cell_upper"][0] == 0.05
    # random poses of every certified cell, solved independently, lie in its bounds
    reached = 0
    for c in res.cells:
        ik = solve_inverse_kinematics(planar.robot, c.pose, planar.nominal.redundancy)
        view = SimpleNamespace(
            pose_box=list(zip(c.cell_lower, c.cell_upper, strict=True)),
            lengths=ik.lengths, nominal_fx=ik.fx, nominal_fz=ik.fz,   # guesses only
            lower=c.lower, upper=c.upper,
            tensions=SimpleNamespace(winch_min=c.winch_min, winch_max=c.winch_max,
                                     platform_min=c.platform_min,
                                     platform_max=c.platform_max))
        err, tau_a, tau_b, _ = cell_samples(planar.robot, planar.uncertainty, view,
                                            planar.nominal.redundancy, 12,
                                            np.random.default_rng(c.index))
        assert_inside(view, err, tau_a, tau_b)
        reached += len(err)
    assert reached == 24


def test_a_cell_not_certified_is_split_and_its_halves_merged(planar, monkeypatch):
    """The split logic: a sub-cell analysis that certifies only cells narrower than 3 mm
    (the real analysis, with its certificate withheld above that width) makes a 5 mm
    cell split once into 4 certified quarters whose hull is the cell's bound."""
    calls = []

    def narrow_only(robot, unc, lo, hi, redundancy, alpha, budget):
        rep = analyze_pose_cell(robot, unc, lo, hi, redundancy, alpha=alpha, budget=budget)
        calls.append((np.array(lo), np.array(hi), rep))
        if np.max(np.asarray(hi) - np.asarray(lo)) > 0.003:
            rep.certified = False
            rep.message = "withheld"
        return rep

    monkeypatch.setattr(analysis_module, "analyze_pose_cell", narrow_only)
    half = np.array([0.0025, 0.0025, 0.0])
    cell = workspace_run.certify_pose_cell(planar, 0, CENTRE, half, 1e-5,
                                           Budget(max_time=120), depth=1)
    assert len(calls) == 5 and cell.subcells == 4 and cell.certified, cell.message
    quarters = [c[2] for c in calls[1:]]
    np.testing.assert_array_equal(cell.lower, np.min([q.lower for q in quarters], axis=0))
    np.testing.assert_array_equal(cell.upper, np.max([q.upper for q in quarters], axis=0))
    # depth 0: the withheld cell stays not certified, with the reason
    calls.clear()
    cell = workspace_run.certify_pose_cell(planar, 0, CENTRE, half, 1e-5,
                                           Budget(max_time=120), depth=0)
    assert len(calls) == 1 and not cell.certified and "withheld" in cell.message


@pytest.fixture(scope="module")
def cogiro_cell():
    """config/cogiro_cells.yaml and the analysis of its 0.2 mm cube around the home pose."""
    sc = load_scenario(CONFIG / "cogiro_cells.yaml")
    x = np.array(sc.nominal.pose)
    half = np.array([1e-4, 1e-4, 1e-4, 0.0, 0.0, 0.0])
    return sc, analyze_pose_cell(sc.robot, sc.uncertainty, x - half, x + half,
                                 sc.nominal.redundancy, alpha=1e-5)


def test_a_certified_spatial_cell_bounds_every_sampled_pose(cogiro_cell):
    """A CoGiRo cell of 0.2 mm (config/cogiro_cells.yaml): certified, and random poses
    of it with random tolerances and moduli, solved independently, lie inside."""
    sc, rep = cogiro_cell
    assert rep.certified, rep.message
    err, tau_a, tau_b, lengths = cell_samples(sc.robot, sc.uncertainty, rep,
                                              sc.nominal.redundancy, 16,
                                              np.random.default_rng(4), steps=1)
    assert err.shape == (16, 6)
    box = np.array(rep.lengths_box)
    assert np.all((box[:, 0] <= lengths) & (lengths <= box[:, 1]))
    assert_inside(rep, err, tau_a, tau_b)


def test_the_command_line_refuses_bad_cell_requests(tmp_path, capsys):
    from cdpr_accuracy.cli import main

    out = str(tmp_path / "o")
    assert main(["workspace", str(CONFIG / "merlet2019_planar_workspace.yaml"), "--cells",
                 "--max-depth", "-1", "--grid", "x=0:0.01:2", "--output", out]) == 2
    assert "--max-depth must be at least 0" in capsys.readouterr().err
    assert main(["workspace", str(CONFIG / "cogiro_load.yaml"), "--cells", "--grid",
                 "x=0:0.01:2", "--output", out, "--quiet"]) == 2
    assert "fixes values" in capsys.readouterr().err


@pytest.mark.slow
def test_300_independent_poses_of_certified_cells(planar, cell_report, cogiro_cell):
    """300 random poses (with tolerances and moduli) of the certified planar cell and
    300 of a CoGiRo cell, solved independently, lie in the bounds."""
    err, tau_a, tau_b, _ = cell_samples(planar.robot, planar.uncertainty, cell_report,
                                        planar.nominal.redundancy, 300,
                                        np.random.default_rng(30))
    assert err.shape == (300, 3)
    assert_inside(cell_report, err, tau_a, tau_b)
    sc, rep = cogiro_cell
    assert rep.certified, rep.message
    err, tau_a, tau_b, _ = cell_samples(sc.robot, sc.uncertainty, rep, sc.nominal.redundancy,
                                        300, np.random.default_rng(31), steps=1)
    assert err.shape == (300, 6)
    assert_inside(rep, err, tau_a, tau_b)

"""The parts of the node that run without a ROS graph: the worker queue, the message
contents, and the messages built by cdpr_accuracy/ros/diagnostics.py, markers.py and the
parameter descriptors of node.py (those skip without the ROS message packages)."""

import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cdpr_accuracy import messages as mf
from cdpr_accuracy.analysis import analyze, analyze_scenario
from cdpr_accuracy.kinematics.solvers import solve_direct_kinematics
from cdpr_accuracy.model.scenario import load_scenario
from cdpr_accuracy.ros.worker import Job, Worker

CONFIG = Path(__file__).resolve().parents[2] / "config"


def wait_idle(worker, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not worker.idle():
        assert time.monotonic() < deadline, worker.state()
        time.sleep(0.005)


@pytest.mark.parametrize("policy,size,expect_run,expect_replaced",
                         [("latest", 1, [0, 5], 4), ("fifo", 2, [0, 4, 5], 3),
                          ("fifo", 10, [0, 1, 2, 3, 4, 5], 0)])
def test_worker_queue_policies(policy, size, expect_run, expect_replaced):
    gate = threading.Event()
    ran = []
    w = Worker(policy, size)
    try:
        w.submit(Job(lambda: (gate.wait(5), ran.append(0)), label="first"))
        deadline = time.monotonic() + 5
        while w.state()["state"] != "computing":
            assert time.monotonic() < deadline
            time.sleep(0.005)
        for k in range(1, 6):
            w.submit(Job(lambda k=k: ran.append(k)))
        st = w.state()
        assert st["running"] == "first" and st["waiting"] == min(size, 5)
        gate.set()
        wait_idle(w)
        st = w.state()
        assert ran == expect_run
        assert st["replaced"] == expect_replaced
        assert st["submitted"] == st["completed"] + st["failed"] + st["replaced"] == 6
    finally:
        w.stop()


def test_worker_survives_an_exception_and_reports_it():
    errors = []
    w = Worker()
    try:
        def boom():
            raise RuntimeError("injected")
        w.submit(Job(boom, errors.append))
        wait_idle(w)
        done = []
        w.submit(Job(lambda: done.append(1)))
        wait_idle(w)
        st = w.state()
        assert done == [1] and st["failed"] == 1 and st["completed"] == 1
        assert "RuntimeError: injected" in st["last_error"]
        assert isinstance(errors[0], RuntimeError)
        with pytest.raises(ValueError, match="queue policy"):
            w.configure("lifo", 1)
        with pytest.raises(ValueError, match="at least 1"):
            w.configure("fifo", 0)
    finally:
        w.stop()


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(CONFIG / "merlet2019_planar.yaml")


@pytest.mark.parametrize("names,pos,text", [
    (["cable_1", "cable_2", "cable_3"], [1.0, 1.0, 1.0, 1.0], "3 names but 4 positions"),
    (["cable_1", "cable_2", "cable_3", "x"], [1.0] * 4, "unknown cable name 'x'"),
    (["cable_1", "cable_2", "cable_3"], [1.0] * 3, "missing cable length(s): cable_4"),
    (["cable_1", "cable_1", "cable_3", "cable_4"], [1.0] * 4, "'cable_1' appears twice"),
    (["cable_1", "cable_2", "cable_3", "cable_4"], [1.0, 0.0, 1.0, 1.0], "must be positive"),
    (["cable_1", "cable_2", "cable_3", "cable_4"], [1.0, np.nan, 1.0, 1.0], "not finite"),
])
def test_joint_state_errors_name_the_problem(scenario, names, pos, text):
    with pytest.raises(mf.InputError) as exc:
        mf.lengths_from_joint_state(names, pos, scenario.robot)
    assert text in str(exc.value)


def test_joint_state_names_are_matched(scenario):
    got = mf.lengths_from_joint_state(["cable_4", "cable_2", "cable_1", "cable_3"],
                                      [4.0, 2.0, 1.0, 3.0], scenario.robot)
    assert got.tolist() == [1.0, 2.0, 3.0, 4.0]


def test_a_combined_joint_state_gives_the_cables_and_the_ignored_joints(scenario):
    """Samples read the robot's cables only: other joints (any value, NaN included) are
    ignored and returned; a missing cable is an error naming it and the ignored names.
    """
    got, ignored = mf.cable_lengths_from_joint_state(
        ["wrist", "cable_4", "cable_2", "gripper", "cable_1", "cable_3"],
        [np.nan, 4.0, 2.0, -1.0, 1.0, 3.0], scenario.robot)
    assert got.tolist() == [1.0, 2.0, 3.0, 4.0] and ignored == ["wrist", "gripper"]
    got, ignored = mf.cable_lengths_from_joint_state(
        ["cable_1", "cable_2", "cable_3", "cable_4"], [1.0] * 4, scenario.robot)
    assert ignored == []
    with pytest.raises(mf.InputError) as exc:
        mf.cable_lengths_from_joint_state(["cable_1", "cable_2", "cable_3", "cable_9"],
                                          [1.0] * 4, scenario.robot)
    text = str(exc.value)
    assert "missing cable length(s): cable_4" in text and "ignored joints: 'cable_9'" in text
    for names, pos, why in (
            (["cable_1", "cable_2", "cable_3", "cable_4", "x"], [1.0] * 4, "5 names but 4"),
            (["cable_1", "cable_1", "cable_3", "cable_4"], [1.0] * 4, "appears twice"),
            (["cable_1", "cable_2", "cable_3", "cable_4", "x"], [1.0, np.nan, 1.0, 1.0, 1.0],
             "'cable_2' is not finite")):
        with pytest.raises(mf.InputError, match=why):
            mf.cable_lengths_from_joint_state(names, pos, scenario.robot)


def robot_parameters(**over):
    d = dict(name="p", planar=True, gravity=9.81, platform_mass=1.0,
             cable_names=["cable_1", "cable_2", "cable_3", "cable_4"],
             anchors=[-1.0, 1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0],
             attachments=[-.25, -.25, .25, -.25, .25, .25, -.25, .25],
             diameters=[0.006], linear_densities=[0.2219], young_moduli=[5e6],
             young_modulus_lower=[4e6], young_modulus_upper=[5e6], length_tolerances=[],
             alpha=0.0)
    d.update(over)
    return SimpleNamespace(**d)


def test_robot_parameters_rebuild_the_published_scenario(scenario):
    new = mf.scenario_from_robot_parameters(robot_parameters(), scenario)
    assert np.array_equal(new.robot.anchors, scenario.robot.anchors)
    assert np.array_equal(new.uncertainty.young_modulus_bounds,
                          scenario.uncertainty.young_modulus_bounds)
    assert new.nominal.redundancy == scenario.nominal.redundancy
    a = analyze_scenario(new, certify=False)
    b = analyze_scenario(scenario, certify=False)
    assert a.lower == b.lower and a.upper == b.upper
    assert mf.scenario_from_robot_parameters(robot_parameters(alpha=1e-3),
                                             scenario).analysis.alpha == 1e-3


@pytest.mark.parametrize("over,text", [
    ({"platform_mass": -1.0}, "platform_mass: must be a positive number"),
    ({"anchors": [0.0] * 7}, "anchors: need 2 values per cable"),
    ({"diameters": [0.006, 0.006]}, "need 0, 1 or 4 values"),
    ({"diameters": []}, "diameters: empty"),
    ({"young_modulus_lower": []}, "both be given"),
    ({"young_modulus_lower": [6e6]}, "lower bound"),
    ({"cable_names": ["a", "b", "c", "d"]}, "unknown cable name"),   # the IK resolution
    ({"cable_names": []}, "no cables"),
])
def test_bad_robot_parameters_are_rejected_with_a_reason(scenario, over, text):
    with pytest.raises(mf.InputError) as exc:
        mf.scenario_from_robot_parameters(robot_parameters(**over), scenario)
    assert text in str(exc.value)


def test_uncertainty_override_and_target_pose(scenario):
    robot, unc = mf.uncertainty_override(scenario.robot, [4.5e6], [5.5e6], [0.001])
    assert np.all(robot.young_moduli == 5.5e6)
    assert np.all(unc.young_modulus_bounds == [4.5e6, 5.5e6])
    assert np.all(unc.length_tolerance == 0.001)
    robot, unc = mf.uncertainty_override(scenario.robot, [], [], [])
    assert unc.uncertain_moduli.size == 0 and unc.uncertain_lengths.size == 0
    with pytest.raises(mf.InputError, match="length tolerance"):
        mf.uncertainty_override(scenario.robot, [], [], [-1.0])
    with pytest.raises(mf.InputError, match="need 3 values"):
        mf.target_pose([0.0, 1.0], scenario.robot)
    with pytest.raises(mf.InputError, match="finite"):
        mf.target_pose([0.0, np.inf, 0.0], scenario.robot)


def test_robot_parameters_carry_the_load_and_geometry_uncertainties(scenario):
    new = mf.scenario_from_robot_parameters(robot_parameters(
        mass_range=[0.9, 1.1], external_force_lower=[-1.0, -2.0],
        external_force_upper=[1.0, 0.0], external_moment_lower=[-0.1],
        external_moment_upper=[0.1], anchor_tolerances=[0.0], attachment_tolerances=[],
        center_of_mass_tolerance=[0.0, 0.0]), scenario)
    assert new.uncertainty.parameter_names(new.robot)[-4:] == ["mass", "Fx_ext", "Fz_ext",
                                                               "My_ext"]
    geo = mf.scenario_from_robot_parameters(robot_parameters(
        anchor_tolerances=[0.001], attachment_tolerances=[0.0, 0.002] + [0.0] * 6,
        center_of_mass_tolerance=[0.003, 0.0]), scenario)
    assert geo.uncertainty.parameter_names(geo.robot)[4:] == [
        "Ax_cable_1", "Az_cable_1", "Ax_cable_2", "Az_cable_2", "Ax_cable_3", "Az_cable_3",
        "Ax_cable_4", "Az_cable_4", "Bz_cable_1", "Gx"]
    np.testing.assert_array_equal(new.robot.external_wrench, [0, 0, -1.0, 0, 0, 0])
    np.testing.assert_array_equal(new.uncertainty.mass_bounds, [0.9, 1.1])


@pytest.mark.parametrize("over,text", [
    ({"mass_range": [0.9]}, "mass_range: need 0 or 2 values"),
    ({"mass_range": [1.1, 1.2]}, "mass_range: the range [1.1, 1.2] kg must hold the "
                                 "platform's mass platform_mass = 1.0 kg"),
    ({"mass_range": [1.1, float("nan")]}, "mass_range[1]: must be finite"),
    ({"external_force_lower": [0.0, 0.0], "external_force_upper": [1.0]},
     "external_force_lower/upper: need 0 or 2 values each, got 2 and 1"),
    ({"external_force_lower": [1.0, 0.0], "external_force_upper": [0.0, 0.0]},
     "external_force_lower/upper[0]: lower bound 1.0 > upper bound 0.0"),
    ({"external_moment_lower": [0.0, 0.0, 0.0], "external_moment_upper": [0.0, 0.0, 0.0]},
     "external_moment_lower/upper: need 0 or 1 values each"),
    ({"anchor_tolerances": [0.001, 0.0, 0.0]}, "anchor_tolerances: need 0, 1 or 8 values"),
    ({"anchor_tolerances": [-0.001]}, "anchor_tolerances: must be >= 0"),
    ({"attachment_tolerances": [0.001, float("nan")] * 4},
     "attachment_tolerances[0][1]: must be finite"),
    ({"center_of_mass_tolerance": [0.0, 0.0, 0.0]}, "center_of_mass_tolerance: need 0, 1 or 2"),
])
def test_bad_load_fields_name_the_field(scenario, over, text):
    with pytest.raises(mf.InputError) as exc:
        mf.scenario_from_robot_parameters(robot_parameters(**over), scenario)
    assert text in str(exc.value)
    # the same fields of an AnalyzePose override
    if "mass_range" in over or "external_force_lower" in over:
        with pytest.raises(mf.InputError) as exc2:
            mf.uncertainty_override(scenario.robot, [], [], [], load=SimpleNamespace(**over))
        assert text in str(exc2.value)


def test_an_override_with_a_load_moves_the_nominal_wrench(scenario):
    req = SimpleNamespace(mass_range=[0.95, 1.05], external_force_lower=[0.0, -1.0],
                          external_force_upper=[0.5, -1.0])
    robot, unc = mf.uncertainty_override(scenario.robot, [], [], [], load=req)
    assert unc.parameter_names(robot) == ["mass", "Fx_ext"]       # Fz is certain: -1 N
    np.testing.assert_array_equal(robot.external_wrench, [0.25, 0, -1.0, 0, 0, 0])
    # no load fields: the override makes the load certain, without an external wrench
    robot, unc = mf.uncertainty_override(robot, [], [], [])
    assert unc.parameter_names(robot) == [] and not np.any(robot.external_wrench)


def test_cable_curves_join_a_and_b_and_sag(scenario):
    robot = scenario.robot
    rep = analyze_scenario(scenario, certify=False)
    lengths = np.array(rep.lengths)
    dk = solve_direct_kinematics(robot, lengths)
    curves = mf.cable_curves(robot, dk.y, lengths, 41)
    from cdpr_accuracy.kinematics.residual import Residual

    b_world, _ = Residual(robot).platform_points(dk.pose[None])
    for i, pts in enumerate(curves):
        assert pts.shape == (41, 3)
        np.testing.assert_allclose(pts[0], robot.anchors[i], atol=1e-15)
        np.testing.assert_allclose(pts[-1], b_world[0, i], atol=1e-15)
        # the second-to-last point is the Irvine model's, continuous up to B
        assert np.linalg.norm(pts[-2] - pts[-1]) < 2 * lengths[i] / 40
        # below the chord in the middle (it sags)
        t = (pts[20, 0] - pts[0, 0]) / (pts[-1, 0] - pts[0, 0])
        assert pts[20, 2] < pts[0, 2] + t * (pts[-1, 2] - pts[0, 2])
    box = mf.error_box(analyze(robot, scenario.uncertainty, lengths=lengths, certify=False))
    centre, size = box
    assert size[1] == 0 and size[0] > 0 and size[2] > 0


def test_analyze_hands_out_the_float_estimate_before_certifying(scenario):
    lengths = analyze_scenario(scenario, certify=False).lengths
    seen = []
    final = analyze(scenario.robot, scenario.uncertainty, lengths=lengths,
                    on_estimate=lambda e: seen.append((time.perf_counter(), e)))
    t_end = time.perf_counter()
    assert len(seen) == 1
    t_est, est = seen[0]
    assert est.status == "estimate" and not est.certified and not est.continuation_certified
    assert est.timings["total"] < final.timings["total"] and t_est < t_end
    assert final.certified and final.continuation_certified
    # the same float solutions: the candidates equal the certified walk's extrema
    step1 = analyze(scenario.robot, scenario.uncertainty, lengths=lengths, certify=False)
    assert est.lower == step1.lower and est.upper == step1.upper
    assert est.lower_codes == final.lower_codes
    # without step 2 there is no separate estimate: the report is the estimate
    seen.clear()
    analyze(scenario.robot, scenario.uncertainty, lengths=lengths, certify=False,
            on_estimate=lambda e: seen.append(e))
    assert seen == []


def _ros(name):
    """A ROS module, or skip (the ROS-free part of the suite runs without them)."""
    return pytest.importorskip(name)


def test_diagnostics_one_status_per_concern_back_to_ok():
    msg = _ros("diagnostic_msgs.msg")
    from cdpr_accuracy.ros.config import build_config
    from cdpr_accuracy.ros.diagnostics import diagnostic_statuses
    from cdpr_accuracy.ros.health import Health

    cfg = build_config({"scenario_file": str(CONFIG / "merlet2019_planar.yaml")})
    w = Worker()
    try:
        st = w.state()
    finally:
        w.stop()
    now = [100.0]
    health = Health(clock=lambda: now[0], window=10.0)
    OK, WARN, ERROR = (msg.DiagnosticStatus.OK, msg.DiagnosticStatus.WARN,
                       msg.DiagnosticStatus.ERROR)
    ready = {"state": "ready", "time": 0.75}

    def statuses(alive=True, kernels=ready, workspace=""):
        out = diagnostic_statuses("acc", health, alive, st, workspace, cfg, kernels)
        return {s.name: s for s in out}

    names = list(statuses())
    assert names == ["acc: samples", "acc: service", "acc: workspace action",
                     "acc: robot description"]
    s = statuses()
    assert all(x.level == OK and x.hardware_id == cfg.scenario.robot.name for x in s.values())
    keys = [kv.key for x in s.values() for kv in x.values]
    assert len(keys) == len(set(keys))                   # distinct across the statuses
    assert statuses(kernels=None)["acc: samples"].message == "warming kernels"
    # a rejected sample: WARN on samples only, with the count and the reason
    seq = health.received("samples", "samples_received")
    health.failed("samples", seq, "cable_lengths: bad", "samples_invalid")
    s = statuses()
    assert (s["acc: samples"].level, s["acc: samples"].message) == (WARN, "cable_lengths: bad")
    assert [x.level for n, x in s.items() if n != "acc: samples"] == [OK, OK, OK]
    v = {kv.key: kv.value for kv in s["acc: samples"].values}
    assert (v["samples_invalid"], v["samples_rejected_recent"]) == ("1", "1")
    assert v["last_sample_error"] == "cable_lengths: bad"
    # an older sample's success does not clear a newer rejection; a newer one does
    older = seq - 1
    health.succeeded("samples", older)
    assert statuses()["acc: samples"].level == WARN
    good = health.received("samples", "samples_received")
    health.count("samples", "samples_analysed")
    health.succeeded("samples", good, times={"result": 0.25})
    s = statuses()
    v = {kv.key: kv.value for kv in s["acc: samples"].values}
    assert s["acc: samples"].level == OK and v["last_sample_error"] == ""
    assert v["samples_rejected_recent"] == "1" and v["last_result_time"] == "0.2500"
    assert v["input_rate"] == f"{2 / 10.0:.3f}"
    now[0] += 10.5                                       # the window moves on
    v = {kv.key: kv.value for kv in statuses()["acc: samples"].values}
    assert (v["samples_rejected_recent"], v["input_rate"]) == ("0", "0.000")
    assert v["samples_invalid"] == "1"                   # the counters stay
    # the other concerns have levels of their own
    seq = health.received("description")
    health.failed("description", seq, "robot_parameters rejected: x",
                  "robot_parameters_rejected")
    seq = health.received("service", "service_calls")
    health.failed("service", seq, "analyze_pose: y", "service_failed")
    s = statuses(workspace="2/9 cells")
    assert s["acc: robot description"].level == WARN and s["acc: service"].level == WARN
    assert (s["acc: samples"].level, s["acc: workspace action"].message) == (OK, "2/9 cells")
    seq = health.received("description")
    health.succeeded("description", seq, "robot_parameters_accepted")
    assert statuses()["acc: robot description"].level == OK
    s = statuses(alive=False)
    assert (s["acc: samples"].level, s["acc: samples"].message) == (ERROR,
                                                                      "worker thread stopped")
    s = statuses(kernels={"state": "failed: OSError: disk full", "time": 1.0})
    assert (s["acc: samples"].level, s["acc: samples"].message) == (
        WARN, "failed: OSError: disk full")


def test_markers_are_the_cables_and_the_error_box(scenario):
    vis = _ros("visualization_msgs.msg")
    Time = _ros("builtin_interfaces.msg").Time
    from cdpr_accuracy.ros.markers import marker_array

    robot = scenario.robot
    rep = analyze_scenario(scenario, certify=False)
    arr = marker_array(rep, robot, Time(sec=7), "map", 5, lifetime=2.5)
    clear, cables, box, status = arr.markers[0], arr.markers[1:-2], arr.markers[-2], \
        arr.markers[-1]
    assert clear.action == vis.Marker.DELETEALL and clear.header.frame_id == "map"
    assert [m.text for m in cables] == list(robot.cable_names)
    for i, m in enumerate(cables):
        assert (m.ns, m.id, m.type) == ("cables", i, vis.Marker.LINE_STRIP)
        assert len(m.points) == 5 and m.header.frame_id == "map" and m.header.stamp.sec == 7
        assert (m.points[0].x, m.points[0].z) == (robot.anchors[i][0], robot.anchors[i][2])
    assert (box.ns, box.type) == ("error_box", vis.Marker.CUBE)
    assert (box.color.r, box.color.g, box.color.b) == (0.9, 0.8, 0.1)   # not certified
    assert (status.ns, status.type) == ("status", vis.Marker.TEXT_VIEW_FACING)
    assert status.text.startswith("not certified")
    for m in arr.markers[1:]:
        assert (m.lifetime.sec, m.lifetime.nanosec) == (2, 500_000_000)
    assert marker_array(rep, robot, Time(sec=7), "map", 5).markers[1].lifetime.sec == 0
    failed = mf.failed_report(robot, "bad " * 40, 1e-5, rep.lengths)
    assert mf.error_box(failed) is None
    arr = marker_array(failed, robot, Time(sec=8), "map", 5, lifetime=1.0)
    assert [m.ns for m in arr.markers] == ["", "status"]       # DELETEALL, the text
    text = arr.markers[-1]
    assert text.text.startswith("FAILED: bad") and len(text.text) <= 80
    assert (text.color.r, text.color.g, text.color.b) == (0.9, 0.1, 0.1)


def test_platform_transform_is_the_pose_in_the_world_frame(scenario):
    from cdpr_accuracy.kinematics.residual import rotation_matrix

    def matrix(q):
        x, y, z, w = q
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])

    t, q = mf.platform_transform(scenario.robot, [0.1, -0.2, 0.3])
    assert np.allclose(t, [0.1, 0.0, -0.2]) and np.isclose(np.linalg.norm(q), 1.0)
    # theta turns the platform about -y (the planar model's sign)
    assert np.allclose(matrix(q), rotation_matrix(np.array([0.0, -0.3, 0.0])))
    spatial = load_scenario(CONFIG / "cogiro.yaml").robot
    r = np.array([0.2, -0.1, 0.4])
    t, q = mf.platform_transform(spatial, [1.0, 2.0, 3.0, *r])
    assert np.allclose(t, [1, 2, 3]) and np.allclose(matrix(q), rotation_matrix(r))
    assert np.allclose(mf.platform_transform(spatial, [0.0] * 6)[1], [0, 0, 0, 1])
    with pytest.raises(ValueError, match="need 6 values"):
        mf.platform_transform(spatial, [0.0] * 3)


def test_the_platform_frame_message_is_the_nominal_pose(scenario):
    Time = _ros("builtin_interfaces.msg").Time
    from cdpr_accuracy.ros.markers import platform_transform_stamped

    tf = platform_transform_stamped(scenario.robot, [0.1, -0.2, 0.3], Time(sec=9), "world",
                                    "platform")
    assert (tf.header.frame_id, tf.child_frame_id, tf.header.stamp.sec) == (
        "world", "platform", 9)
    t, q = mf.platform_transform(scenario.robot, [0.1, -0.2, 0.3])
    tr, r = tf.transform.translation, tf.transform.rotation
    assert [tr.x, tr.y, tr.z] == t.tolist() and [r.x, r.y, r.z, r.w] == q.tolist()


def test_parameter_descriptors_carry_the_table():
    _ros("rclpy")
    from cdpr_accuracy.ros.config import PARAMETERS
    from cdpr_accuracy.ros.node import parameter_descriptor

    for spec in PARAMETERS.values():
        desc = parameter_descriptor(spec)
        assert desc.description == spec.description
        ranges = list(desc.floating_point_range) + list(desc.integer_range)
        if spec.range is None:
            assert ranges == []
        else:
            (rng,) = ranges
            assert (rng.from_value, rng.to_value, rng.step) == (*spec.range, 0)
            assert bool(desc.floating_point_range) == (spec.type is float)

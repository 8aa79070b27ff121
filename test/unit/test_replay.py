"""Offline replay (rosbags, no ROS graph): one output per input, FAILED ones included,
the same numbers as the library, MCAP and sqlite3, CSV, the CLI."""

import csv
import os
from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.analysis import analyze, analyze_scenario
from cdpr_accuracy.cli import main as cli_main
from cdpr_accuracy.model.scenario import load_scenario
from cdpr_accuracy.replay import (
    BOUNDS_TOPIC,
    BOUNDS_TYPE,
    TENSIONS_TOPIC,
    ReplayError,
    replay,
    typestore,
)

CONFIG = Path(__file__).resolve().parents[2] / "config"
SAMPLES = int(os.environ.get("CDPR_REPLAY_SAMPLES", "300"))
CABLES = ["cable_1", "cable_2", "cable_3", "cable_4"]


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(CONFIG / "merlet2019_planar.yaml")


@pytest.fixture(scope="module")
def published_lengths(scenario):
    return np.array(analyze_scenario(scenario, certify=False).lengths)


def sample_plan(lengths, n):
    """n inputs: 2 distinct valid length vectors (names in varying order) and, every
    7th, a bad one of each kind; returns [(kind, names, positions, expected text)]."""
    rng = np.random.default_rng(1)
    variants = [lengths, lengths * 1.002]
    bad = [("nan", CABLES, [1.39, float("nan"), 1.15, 1.15], "not finite"),
           ("unknown", ["cable_1", "cable_2", "cable_3", "rope"], [1.39, 1.39, 1.15, 1.15],
            "missing cable length(s): cable_4 (the robot"),
           ("missing", CABLES[:3], [1.39, 1.39, 1.15], "missing cable length"),
           ("sizes", CABLES, [1.39, 1.39, 1.15], "4 names but 3 positions"),
           ("negative", CABLES, [1.39, 1.39, -1.15, 1.15], "must be positive"),
           ("corrupt", None, None, "does not deserialise")]
    plan = []
    for k in range(n):
        if k % 7 == 3:
            plan.append(bad[(k // 7) % len(bad)])
        else:
            order = rng.permutation(4)
            v = variants[k % 2]
            plan.append(("ok", [CABLES[i] for i in order], [v[i] for i in order], ""))
    return plan


def write_input_bag(path, plan, storage):
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    js = store.types["sensor_msgs/msg/JointState"]
    hdr = store.types["std_msgs/msg/Header"]
    tm = store.types["builtin_interfaces/msg/Time"]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conn = w.add_connection("/cable_lengths", "sensor_msgs/msg/JointState", typestore=store)
        for k, (kind, names, pos, _) in enumerate(plan):
            t_ns = 1_000_000_000 * (100 + k) + 5
            if kind == "corrupt":
                data = b"\x00\x01\x00\x00\xff\xff\xff\x7f"           # a huge string length
            else:
                msg = js(header=hdr(stamp=tm(sec=100 + k, nanosec=5), frame_id=""),
                         name=list(names), position=np.array(pos, dtype=np.float64),
                         velocity=np.array([], dtype=np.float64),
                         effort=np.array([], dtype=np.float64))
                data = store.serialize_cdr(msg, "sensor_msgs/msg/JointState")
            w.write(conn, t_ns, data)


def read_outputs(path):
    from rosbags.highlevel import AnyReader

    out = {BOUNDS_TOPIC: [], TENSIONS_TOPIC: []}
    with AnyReader([Path(path)], default_typestore=typestore()) as reader:
        for conn, t, raw in reader.messages():
            out[conn.topic].append((t, reader.deserialize(raw, conn.msgtype)))
        types = {c.topic: c.msgtype for c in reader.connections}
    return out, types


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_replay_writes_one_result_per_input(tmp_path, scenario, published_lengths, storage):
    plan = sample_plan(published_lengths, SAMPLES if storage == "mcap" else SAMPLES // 3)
    inp, out, csv_path = tmp_path / "in", tmp_path / "out", tmp_path / "out.csv"
    write_input_bag(inp, plan, storage)
    seen = []
    summary = replay(inp, out, scenario=scenario, csv_path=csv_path, storage=storage,
                     progress=lambda k, total: seen.append((k, total)))
    assert summary.inputs == summary.outputs == len(plan)
    assert seen[-1] == (len(plan), len(plan))
    n_bad = sum(kind != "ok" for kind, *_ in plan)
    assert summary.by_status.get("FAILED", 0) == n_bad
    assert summary.by_status.get("OK", 0) == len(plan) - n_bad
    outputs, types = read_outputs(out)
    assert types == {BOUNDS_TOPIC: BOUNDS_TYPE,
                     TENSIONS_TOPIC: "cdpr_accuracy_msgs/msg/TensionRanges"}
    assert (out / "metadata.yaml").read_text().count(storage) >= 1
    bounds, tensions = outputs[BOUNDS_TOPIC], outputs[TENSIONS_TOPIC]
    assert len(bounds) == len(tensions) == len(plan)
    expected = {}
    for k, ((kind, names, pos, text), (t, b), (t2, tr)) in enumerate(
            zip(plan, bounds, tensions, strict=True)):
        assert t == t2 == 1_000_000_000 * (100 + k) + 5             # at the input's log time
        assert (b.header.stamp.sec, b.header.stamp.nanosec) == (100 + k, 5)
        if kind != "ok":
            assert b.status == 3 and not b.certified and text in b.message, (k, b.message)
            assert tr.status == 3
            continue
        assert b.status == 0 and b.certified and tr.certified
        lengths = np.array([pos[names.index(c)] for c in CABLES])
        key = lengths.tobytes()
        if key not in expected:
            expected[key] = analyze(scenario.robot, scenario.uncertainty, lengths=lengths,
                                    alpha=scenario.analysis.alpha)
        want = expected[key]
        assert b.lower.tolist() == want.lower and b.upper.tolist() == want.upper
        assert tr.winch_max.tolist() == want.tensions.winch_max
        assert list(b.cable_names) == CABLES
    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == len(plan)
    assert [r["status"] for r in rows].count("FAILED") == n_bad
    assert all(r["index"] == str(k) for k, r in enumerate(rows))
    ok_row = next(r for r, p in zip(rows, plan, strict=True) if p[0] == "ok")
    assert float(ok_row["upper_x"]) > 0 and ok_row["certified"] == "True"
    # the tension ranges of every cable, as in the TensionRanges of the same input
    k_ok = rows.index(ok_row)
    for j, c in enumerate(CABLES):
        assert float(ok_row[f"winch_max_{c}"]) == tensions[k_ok][1].winch_max[j]
        assert float(ok_row[f"platform_min_{c}"]) == tensions[k_ok][1].platform_min[j]
        assert 0 < float(ok_row[f"winch_min_{c}"]) <= float(ok_row[f"winch_max_{c}"])


def test_replay_errors_and_the_cli(tmp_path, scenario, published_lengths, capsys):
    plan = sample_plan(published_lengths, 12)
    inp = tmp_path / "in"
    write_input_bag(inp, plan, "mcap")
    with pytest.raises(ReplayError, match="no topic '/other'"):
        replay(inp, tmp_path / "o1", scenario=scenario, topic="/other", progress=False)
    with pytest.raises(ReplayError, match="cannot read bag"):
        replay(tmp_path / "missing", tmp_path / "o2", scenario=scenario, progress=False)
    # no description in the bag and none given: refused, no output written
    with pytest.raises(ReplayError, match="no robot description: give a scenario"):
        replay(inp, tmp_path / "o3", scenario=None, progress=False)
    assert not (tmp_path / "o3").exists()
    # a scenario may be given as a path, as the CLI's --scenario
    s = replay(inp, tmp_path / "o5", scenario=str(CONFIG / "merlet2019_planar.yaml"),
               certify=False, progress=False)
    assert s.outputs == len(plan) and s.by_status.get("ESTIMATE", 0) > 0
    # the CLI: exit 0 and a summary; an existing output is refused (exit 2)
    code = cli_main(["replay", str(inp), "--output", str(tmp_path / "o4"), "--scenario",
                     str(CONFIG / "merlet2019_planar.yaml"), "--csv", str(tmp_path / "o4.csv"),
                     "--no-certify", "--quiet", "--storage", "sqlite3"])
    assert code == 0
    assert f"{len(plan)} samples in, {len(plan)} results out" in capsys.readouterr().out
    code = cli_main(["replay", str(inp), "--output", str(tmp_path / "o4"), "--scenario",
                     str(CONFIG / "merlet2019_planar.yaml"), "--quiet"])
    assert code == 2 and "exists already" in capsys.readouterr().err
    outputs, _ = read_outputs(tmp_path / "o4")
    assert {b.status for _, b in outputs[BOUNDS_TOPIC]} == {1, 3}     # ESTIMATE, FAILED


def test_robot_parameters_in_the_bag_give_the_description(tmp_path, scenario, published_lengths):
    """No --scenario: a RobotParameters message recorded before the samples is the
    description (the replay's own settings apply to it); a bad one later is rejected
    and the previous description stays."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from cdpr_accuracy.replay import PARAMS_TYPE

    store = typestore()
    rp, hdr, tm = (store.types[PARAMS_TYPE], store.types["std_msgs/msg/Header"],
                   store.types["builtin_interfaces/msg/Time"])
    js = store.types["sensor_msgs/msg/JointState"]
    r = scenario.robot

    def params(mass):
        f = np.float64
        return rp(header=hdr(stamp=tm(sec=1, nanosec=0), frame_id=""), name="from_bag",
                  planar=True, gravity=9.81, platform_mass=mass, cable_names=CABLES,
                  anchors=np.array([v for a in r.anchors for v in (a[0], a[2])], f),
                  attachments=np.array([v for a in r.attachments for v in (a[0], a[2])], f),
                  diameters=np.array([0.006]), linear_densities=np.array([0.2219]),
                  young_moduli=np.array([5e6]), young_modulus_lower=np.array([4e6]),
                  young_modulus_upper=np.array([5e6]), length_tolerances=np.array([], f),
                  **{k: np.array([], f) for k in (
                      "mass_range", "external_force_lower", "external_force_upper",
                      "external_moment_lower", "external_moment_upper", "anchor_tolerances",
                      "attachment_tolerances", "center_of_mass_tolerance")},
                  alpha=0.0)

    def sample(sec):
        return js(header=hdr(stamp=tm(sec=sec, nanosec=0), frame_id=""), name=CABLES,
                  position=np.array(published_lengths), velocity=np.array([], np.float64),
                  effort=np.array([], np.float64))

    inp = tmp_path / "in"
    with Writer(inp, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cp = w.add_connection("/robot_parameters", PARAMS_TYPE, typestore=store)
        cl = w.add_connection("/cable_lengths", "sensor_msgs/msg/JointState", typestore=store)
        w.write(cp, 1_000_000_000, store.serialize_cdr(params(1.0), PARAMS_TYPE))
        w.write(cl, 2_000_000_000, store.serialize_cdr(sample(2), js.__msgtype__))
        w.write(cp, 3_000_000_000, store.serialize_cdr(params(-1.0), PARAMS_TYPE))
        w.write(cl, 4_000_000_000, store.serialize_cdr(sample(4), js.__msgtype__))
    s = replay(inp, tmp_path / "out", scenario=None, certify=False, progress=False)
    assert s.inputs == s.outputs == 2 and s.description_updates == 1
    assert s.by_status == {"ESTIMATE": 2}                # certify=False applied
    outputs, _ = read_outputs(tmp_path / "out")
    want = analyze(r, scenario.uncertainty, lengths=published_lengths, certify=False)
    for _, b in outputs[BOUNDS_TOPIC]:                   # both with the first description
        assert b.upper.tolist() == want.upper and list(b.cable_names) == CABLES


def test_a_bag_with_the_previous_robot_parameters_definition_still_replays(
        tmp_path, scenario, published_lengths):
    """RobotParameters gained the load and geometry fields: a bag recorded with the
    definition before them carries that definition, and the replay reads its messages
    with it (the new fields are then empty: certain)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from cdpr_accuracy.replay import PARAMS_TYPE, msg_definitions

    new_fields = ("mass_range", "external_force_lower", "external_force_upper",
                  "external_moment_lower", "external_moment_upper", "anchor_tolerances",
                  "attachment_tolerances", "center_of_mass_tolerance")
    text = msg_definitions()[PARAMS_TYPE]
    old_text = "\n".join(line for line in text.splitlines()
                         if not any(line.startswith(f"float64[] {f} ") for f in new_fields))
    assert len(old_text.splitlines()) == len(text.splitlines()) - len(new_fields)
    old = get_typestore(Stores.ROS2_JAZZY)
    old.register(get_types_from_msg(old_text, PARAMS_TYPE))
    rp, hdr, tm = (old.types[PARAMS_TYPE], old.types["std_msgs/msg/Header"],
                   old.types["builtin_interfaces/msg/Time"])
    js = old.types["sensor_msgs/msg/JointState"]
    r = scenario.robot
    f = np.float64
    msg = rp(header=hdr(stamp=tm(sec=1, nanosec=0), frame_id=""), name="old_bag",
             planar=True, gravity=9.81, platform_mass=1.0, cable_names=CABLES,
             anchors=np.array([v for a in r.anchors for v in (a[0], a[2])], f),
             attachments=np.array([v for a in r.attachments for v in (a[0], a[2])], f),
             diameters=np.array([0.006]), linear_densities=np.array([0.2219]),
             young_moduli=np.array([5e6]), young_modulus_lower=np.array([4e6]),
             young_modulus_upper=np.array([5e6]), length_tolerances=np.array([], f),
             alpha=0.0)
    sample = js(header=hdr(stamp=tm(sec=2, nanosec=0), frame_id=""), name=CABLES,
                position=np.array(published_lengths), velocity=np.array([], f),
                effort=np.array([], f))
    inp = tmp_path / "in"
    with Writer(inp, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cp = w.add_connection("/robot_parameters", PARAMS_TYPE, typestore=old)
        cl = w.add_connection("/cable_lengths", "sensor_msgs/msg/JointState", typestore=old)
        w.write(cp, 1_000_000_000, old.serialize_cdr(msg, PARAMS_TYPE))
        w.write(cl, 2_000_000_000, old.serialize_cdr(sample, js.__msgtype__))
    s = replay(inp, tmp_path / "out", scenario=None, certify=False, progress=False)
    assert s.inputs == s.outputs == 1 and s.description_updates == 1
    outputs, _ = read_outputs(tmp_path / "out")
    want = analyze(r, scenario.uncertainty, lengths=published_lengths, certify=False)
    (_, b), = outputs[BOUNDS_TOPIC]
    assert b.upper.tolist() == want.upper

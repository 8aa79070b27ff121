"""The replay's output bag decodes with the real rclpy-generated message types (what
`ros2 bag play` publishes is these bytes)."""

import pathlib
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.ros

REPO = pathlib.Path(__file__).resolve().parents[2]


def test_replay_output_deserialises_with_rclpy_types(tmp_path):
    from cdpr_accuracy_msgs.msg import PoseErrorBounds, TensionRanges
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    from cdpr_accuracy.analysis import analyze_scenario
    from cdpr_accuracy.model.scenario import load_scenario
    from cdpr_accuracy.replay import BOUNDS_TOPIC, TENSIONS_TOPIC, replay

    sys.path.insert(0, str(REPO / 'test' / 'unit'))
    from test_replay import sample_plan, write_input_bag

    sc = load_scenario(REPO / 'config' / 'merlet2019_planar.yaml')
    lengths = np.array(analyze_scenario(sc, certify=False).lengths)
    plan = sample_plan(lengths, 14)
    write_input_bag(tmp_path / 'in', plan, 'mcap')
    replay(tmp_path / 'in', tmp_path / 'out', scenario=sc, certify=False, progress=False)
    types = {BOUNDS_TOPIC: PoseErrorBounds, TENSIONS_TOPIC: TensionRanges}
    got = {BOUNDS_TOPIC: [], TENSIONS_TOPIC: []}
    with Reader(tmp_path / 'out') as reader:
        for conn, _, raw in reader.messages():
            got[conn.topic].append(deserialize_message(bytes(raw), types[conn.topic]))
    assert len(got[BOUNDS_TOPIC]) == len(got[TENSIONS_TOPIC]) == len(plan)
    for (kind, *_), b in zip(plan, got[BOUNDS_TOPIC], strict=True):
        if kind == 'ok':
            assert b.status == PoseErrorBounds.ESTIMATE and len(b.lower) == 3
            assert list(b.dof_names) == ['x', 'z', 'theta'] and b.alpha == 1e-5
        else:
            assert b.status == PoseErrorBounds.FAILED and b.message

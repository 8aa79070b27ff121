"""Offline replay of a hostile bag: corrupted messages (garbage bytes, truncated CDR),
invalid values, out-of-order log times and header stamps. Exactly one output per
input, at the input's log time with its stamp, and a second run gives byte-identical
numerical results (CDR of every output with compute_time zeroed, CSV without it).

Default: 400 samples; ``slow``: 10 000 samples with certification.
"""

import csv
import hashlib
from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.analysis import analyze_scenario
from cdpr_accuracy.model.scenario import load_scenario
from cdpr_accuracy.replay import BOUNDS_TOPIC, BOUNDS_TYPE, TENSIONS_TOPIC, replay, typestore

CONFIG = Path(__file__).resolve().parents[2] / "config"
CABLES = ["cable_1", "cable_2", "cable_3", "cable_4"]


def hostile_bag(path, lengths, n, distinct, seed=11):
    """Write n JointState records; returns {log_time: (kind, expected stamp)}."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    rng = np.random.default_rng(seed)
    store = typestore()
    js = store.types["sensor_msgs/msg/JointState"]
    hdr = store.types["std_msgs/msg/Header"]
    tm = store.types["builtin_interfaces/msg/Time"]
    variants = [lengths * (1.0 + 0.002 * k) for k in range(distinct)]
    # log times out of order: a permutation inside blocks of 50, written as they come
    order = np.concatenate([rng.permutation(np.arange(b, min(b + 50, n)))
                            for b in range(0, n, 50)])
    expected = {}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/cable_lengths", "sensor_msgs/msg/JointState", typestore=store)
        for k in range(n):
            t_ns = 1_000_000_000 * 1000 + 1_000_000 * int(order[k]) + 7
            # header stamps out of order too (and some unset: the log time is used)
            sec, nsec = int(2000 + rng.integers(0, n)), int(rng.integers(0, 10**9))
            if k % 29 == 5:
                sec = nsec = 0
            kind = "ok"
            perm = rng.permutation(4)
            pos = np.array(variants[k % distinct])[perm]
            if k % 11 == 3:
                kind, pos = "nan", pos.copy()
                pos[int(rng.integers(0, 4))] = float("nan")
            msg = js(header=hdr(stamp=tm(sec=sec, nanosec=nsec), frame_id=""),
                     name=[CABLES[i] for i in perm], position=np.asarray(pos, np.float64),
                     velocity=np.array([], dtype=np.float64),
                     effort=np.array([], dtype=np.float64))
            data = store.serialize_cdr(msg, "sensor_msgs/msg/JointState")
            if k % 13 == 7:
                kind = "corrupt"
                if k % 2:
                    data = data[:int(rng.integers(4, len(data) - 1))]      # truncated CDR
                else:
                    data = rng.integers(0, 256, int(rng.integers(1, 80))).astype(
                        np.uint8).tobytes()                                # garbage
            stamp = (sec, nsec) if (sec, nsec) != (0, 0) else divmod(t_ns, 1_000_000_000)
            if kind == "corrupt":           # no header to read: the log time
                stamp = divmod(t_ns, 1_000_000_000)
            expected[t_ns] = (kind, stamp)
            w.write(conn, t_ns, data)
    return expected


def outputs_digest(out_bag, csv_path):
    """(records per topic, sha256 of the numerical content) of a replay's outputs."""
    from rosbags.highlevel import AnyReader

    store = typestore()
    h = hashlib.sha256()
    records = {BOUNDS_TOPIC: [], TENSIONS_TOPIC: []}
    with AnyReader([Path(out_bag)], default_typestore=store) as reader:
        msgs = [(c.topic, t, reader.deserialize(raw, c.msgtype), c.msgtype)
                for c, t, raw in reader.messages()]
    for topic, t, msg, typ in sorted(msgs, key=lambda r: (r[1], r[0])):
        records[topic].append((t, msg))
        if typ == BOUNDS_TYPE:
            msg.compute_time = 0.0          # wall time: the only field allowed to differ
        h.update(topic.encode() + t.to_bytes(8, "little") + bytes(store.serialize_cdr(msg, typ)))
    with open(csv_path, newline="") as f:
        for row in csv.DictReader(f):
            row.pop("compute_time")
            h.update(repr(sorted(row.items())).encode())
    return records, h.hexdigest()


def run_hostile(tmp_path, n, distinct, certify):
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    lengths = np.array(analyze_scenario(sc, certify=False).lengths)
    inp = tmp_path / "in"
    expected = hostile_bag(inp, lengths, n, distinct)
    digests, summaries = [], []
    for run in (1, 2):
        out, csv_path = tmp_path / f"out{run}", tmp_path / f"out{run}.csv"
        s = replay(inp, out, scenario=sc, csv_path=csv_path, certify=certify,
                   progress=False)
        summaries.append(s)
        records, digest = outputs_digest(out, csv_path)
        digests.append(digest)
        assert s.inputs == s.outputs == n
        for topic in (BOUNDS_TOPIC, TENSIONS_TOPIC):
            times = [t for t, _ in records[topic]]
            assert sorted(times) == sorted(expected), topic      # one per input, each
        for t, b in records[BOUNDS_TOPIC]:
            kind, stamp = expected[t]
            assert (b.header.stamp.sec, b.header.stamp.nanosec) == stamp, (t, kind)
            if kind == "ok":
                assert b.status in (0, 1) and (b.certified == certify), (t, b.message)
            else:
                assert b.status == 3 and b.message and not b.certified, (t, kind)
            if kind == "corrupt":
                assert "does not deserialise" in b.message, b.message
        n_corrupt = sum(k == "corrupt" for k, _ in expected.values())
        n_bad = sum(k != "ok" for k, _ in expected.values())
        assert s.by_status.get("FAILED", 0) == n_bad
        with open(csv_path, newline="") as f:
            assert len(list(csv.DictReader(f))) == n
    assert digests[0] == digests[1]
    print(f"\nreplay: {n} inputs ({n_corrupt} corrupted, {n_bad - n_corrupt} invalid, "
          f"out of order), outputs {summaries[0].outputs} and {summaries[1].outputs}, "
          f"by status {summaries[0].by_status}, runs {summaries[0].elapsed:.1f} s and "
          f"{summaries[1].elapsed:.1f} s, sha256 {digests[0][:16]} == {digests[1][:16]}")
    return summaries, digests


def test_hostile_bag_one_output_per_input_and_identical_reruns(tmp_path):
    run_hostile(tmp_path, 400, distinct=4, certify=False)


@pytest.mark.slow
def test_hostile_bag_of_10000_samples_certified(tmp_path):
    run_hostile(tmp_path, 10000, distinct=12, certify=True)

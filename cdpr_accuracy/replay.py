"""Offline replay of a rosbag2 bag of cable lengths (no ROS graph, no rclpy; docs/ros.md).

Reads every ``sensor_msgs/msg/JointState`` of one topic of a rosbag2 bag (storage
MCAP or sqlite3, read with ``rosbags``), analyses each sample like the node does and
writes, for **every** input message, one ``cdpr_accuracy_msgs/msg/PoseErrorBounds``
and one ``TensionRanges`` (a result, or status FAILED with the reason: a bad sample, a
message that does not deserialise, an analysis failure) into a new rosbag2 bag, at
the log time of the input, plus optionally a CSV with one row per input.
``cdpr_accuracy_msgs/msg/RobotParameters`` messages found in the bag (topic
``/robot_parameters``) replace the description from their log time on, as in the
node. The output topics are the node's: ``/cdpr_accuracy/pose_error_bounds`` and
``/cdpr_accuracy/tension_ranges``. Samples repeat while a robot stands still: a sample
equal to one analysed before with the same description reuses its report (the
analysis is deterministic, so the numbers are the same; ``compute_time`` is that of
the original analysis).
"""

from __future__ import annotations

import csv
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import messages as mf
from .analysis import analyze
from .model.scenario import Scenario, load_scenario
from .uncertainty.verify import Budget

__all__ = ["ReplayError", "ReplaySummary", "replay", "msg_definitions", "typestore",
           "BOUNDS_TOPIC", "TENSIONS_TOPIC", "BOUNDS_TYPE", "TENSIONS_TYPE", "PARAMS_TYPE"]

BOUNDS_TOPIC = "/cdpr_accuracy/pose_error_bounds"
TENSIONS_TOPIC = "/cdpr_accuracy/tension_ranges"
PARAMS_TOPIC = "/robot_parameters"
BOUNDS_TYPE = "cdpr_accuracy_msgs/msg/PoseErrorBounds"
TENSIONS_TYPE = "cdpr_accuracy_msgs/msg/TensionRanges"
PARAMS_TYPE = "cdpr_accuracy_msgs/msg/RobotParameters"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
_STATUS_NAMES = {mf.OK: "OK", mf.ESTIMATE: "ESTIMATE", mf.NOT_CERTIFIED: "NOT_CERTIFIED",
                 mf.FAILED: "FAILED"}


class ReplayError(RuntimeError):
    """The replay cannot start (unreadable bag, missing topic, no description)."""


@dataclass
class ReplaySummary:
    """Counts of one replay: ``inputs`` messages read on the topic, ``outputs`` results
    written (one per input), per status name, and the elapsed time (s).
    """

    inputs: int = 0
    outputs: int = 0
    by_status: dict = field(default_factory=dict)
    description_updates: int = 0
    elapsed: float = 0.0


def msg_definitions() -> dict[str, str]:
    """Text of the three ``cdpr_accuracy_msgs`` message definitions, from the installed
    interface package (``share/cdpr_accuracy_msgs/msg`` under ``AMENT_PREFIX_PATH`` or
    this interpreter's prefix) or, in a source checkout, ``msg_defs/msg``.
    """
    roots = [Path(p) / "share" / "cdpr_accuracy_msgs" / "msg"
             for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    roots += [Path(sys.prefix) / "share" / "cdpr_accuracy_msgs" / "msg",
              Path(__file__).resolve().parents[1] / "msg_defs" / "msg"]
    for root in roots:
        files = {t: root / f"{t.rsplit('/', 1)[1]}.msg"
                 for t in (BOUNDS_TYPE, TENSIONS_TYPE, PARAMS_TYPE)}
        if all(f.is_file() for f in files.values()):
            return {t: f.read_text() for t, f in files.items()}
    raise ReplayError("cdpr_accuracy_msgs message definitions not found (looked in "
                      + ", ".join(str(r) for r in roots) + ")")


def typestore():
    """A rosbags type store of ROS 2 Jazzy plus the ``cdpr_accuracy_msgs`` types."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for name, text in msg_definitions().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def _message(store, typename: str, fields: dict, stamp: tuple[int, int], frame: str):
    """A rosbags message of ``typename`` from plain fields (arrays as numpy)."""
    cls = store.types[typename]
    header = store.types["std_msgs/msg/Header"](
        stamp=store.types["builtin_interfaces/msg/Time"](sec=int(stamp[0]),
                                                         nanosec=int(stamp[1])),
        frame_id=frame)
    kw: dict[str, Any] = {"header": header}
    for key, value in fields.items():
        if key in ("lower_codes", "upper_codes"):
            kw[key] = np.array(value, dtype=np.int8)
        elif isinstance(value, list) and (not value or not isinstance(value[0], str)) \
                and key not in ("dof_names", "parameter_names", "cable_names"):
            kw[key] = np.array(value, dtype=np.float64)
        else:
            kw[key] = value
    return cls(**kw)


def _stamp(msg, log_time: int) -> tuple[int, int]:
    try:
        s = (int(msg.header.stamp.sec), int(msg.header.stamp.nanosec))
    except AttributeError:
        s = (0, 0)
    if s == (0, 0):
        return log_time // 1_000_000_000, log_time % 1_000_000_000
    return s


def replay(input_bag: str | Path, output_bag: str | Path,
           scenario: Scenario | str | Path | None = None,
           topic: str = "/cable_lengths", csv_path: str | Path | None = None,
           alpha: float | None = None, certify: bool | None = None,
           max_time: float | None = None, storage: str = "mcap", frame_id: str = "world",
           progress: bool | Callable[[int, int], None] = True) -> ReplaySummary:
    """Analyse every JointState of ``topic`` in ``input_bag`` and write ``output_bag``
    (``storage`` ``mcap`` or ``sqlite3``) and ``csv_path``; see the module doc.

    ``scenario`` gives the robot description (``alpha``, ``certify``, ``max_time``
    override its analysis settings); without it the bag must hold a RobotParameters
    message before the first sample (on ``/robot_parameters``), over a minimal base;
    a path is loaded as a scenario file. Raises :class:`ReplayError` when the replay
    cannot start (ScenarioError for a bad scenario file).
    """
    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer

    t0 = time.perf_counter()
    store = typestore()
    inp, out = Path(input_bag), Path(output_bag)
    if out.exists():
        raise ReplayError(f"output bag {str(out)!r} exists already")
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}.get(storage)
    if plugin is None:
        raise ReplayError(f"storage must be mcap or sqlite3, got {storage!r}")
    try:
        reader = AnyReader([inp], default_typestore=store)
        reader.open()
    except Exception as exc:            # noqa: BLE001 - rosbags raises several types
        raise ReplayError(f"cannot read bag {str(inp)!r}: {exc}") from None
    summary = ReplaySummary()
    try:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            topics = sorted({c.topic for c in reader.connections})
            raise ReplayError(f"no topic {topic!r} in {str(inp)!r} (topics: "
                              f"{', '.join(topics) or 'none'})")
        bad = [c for c in conns if c.msgtype != JOINT_STATE_TYPE]
        if bad:
            raise ReplayError(f"topic {topic!r} has type {bad[0].msgtype}, expected "
                              f"{JOINT_STATE_TYPE}")
        pconns = [c for c in reader.connections
                  if c.topic == PARAMS_TOPIC and c.msgtype == PARAMS_TYPE]
        if scenario is None and not pconns:
            raise ReplayError(f"no robot description: give a scenario (--scenario) or "
                              f"record {PARAMS_TOPIC} in the bag (it has none)")
        total = sum(c.msgcount for c in conns)
        # the analysis settings given here win over the description's
        overrides = {k: v for k, v in (("alpha", alpha), ("certify", certify),
                                       ("max_time", max_time)) if v is not None}
        base = scenario
        if base is not None:
            base = replace(base, analysis=replace(base.analysis, **overrides))
        writer = Writer(out, version=9, storage_plugin=plugin)
        writer.open()
        try:
            wb = writer.add_connection(BOUNDS_TOPIC, BOUNDS_TYPE, typestore=store)
            wt = writer.add_connection(TENSIONS_TOPIC, TENSIONS_TYPE, typestore=store)
            rows = []
            bar = _progress(total, progress)
            current = base
            cache: dict = {}
            for conn, log_time, raw in reader.messages(connections=conns + pconns):
                if conn.topic == PARAMS_TOPIC:
                    current, ok = _update_description(reader, conn, raw, current, overrides)
                    summary.description_updates += int(ok)
                    continue
                summary.inputs += 1
                rep, stamp, lengths = _analyse_raw(reader, conn, raw, log_time, current, cache)
                fields_b = mf.bounds_fields(rep)
                if not len(fields_b["lengths"]) and lengths is not None:
                    fields_b["lengths"] = [float(v) for v in lengths]
                writer.write(wb, log_time, store.serialize_cdr(
                    _message(store, BOUNDS_TYPE, fields_b, stamp, frame_id), BOUNDS_TYPE))
                fields_t = mf.tension_fields(rep)
                writer.write(wt, log_time, store.serialize_cdr(
                    _message(store, TENSIONS_TYPE, fields_t, stamp, frame_id),
                    TENSIONS_TYPE))
                summary.outputs += 1
                name = _STATUS_NAMES[fields_b["status"]]
                summary.by_status[name] = summary.by_status.get(name, 0) + 1
                rows.append(_csv_row(summary.inputs - 1, log_time, stamp, fields_b,
                                     fields_t))
                bar(summary.inputs)
        finally:
            writer.close()
        if csv_path is not None:
            _write_csv(Path(csv_path), rows)
    finally:
        reader.close()
    summary.elapsed = time.perf_counter() - t0
    return summary


def _progress(total: int, progress) -> Callable[[int], None]:
    if callable(progress):
        return lambda k: progress(k, total)
    if not progress:
        return lambda k: None
    from tqdm import tqdm

    bar = tqdm(total=total, unit="sample", desc="replay", file=sys.stderr)

    def step(k):
        bar.update(k - bar.n)
        if k >= total:
            bar.close()
    return step


def _update_description(reader, conn, raw, current: Scenario | None, overrides: dict):
    """A RobotParameters message: the new scenario (its analysis settings those of
    ``current``, ``alpha > 0`` of the message replacing alpha), or ``current`` when the
    message is bad. Without a ``current`` description the defaults with ``overrides``.
    """
    try:
        msg = reader.deserialize(raw, conn.msgtype)
        base = current if current is not None else _minimal_base(msg, overrides)
        return mf.scenario_from_robot_parameters(msg, base), True
    except Exception as exc:            # noqa: BLE001 - the old description stays
        print(f"replay: robot_parameters rejected, the previous description stays: {exc}",
              file=sys.stderr)
        return current, False


def _minimal_base(msg, overrides: dict) -> Scenario:
    """A base scenario for a bag without --scenario: lengths only (no IK)."""
    from .model.scenario import AnalysisSpec, NominalSpec

    return Scenario(None, None, NominalSpec(None, tuple([1.0] * len(msg.cable_names)), None),
                    replace(AnalysisSpec(), **overrides))


def _analyse_raw(reader, conn, raw, log_time: int, scenario: Scenario | None,
                 cache: dict):
    """One input message to (report, stamp, lengths): never raises. ``cache`` maps
    (description, lengths) to reports already computed.
    """
    stamp = (log_time // 1_000_000_000, log_time % 1_000_000_000)
    robot = scenario.robot if scenario is not None else None
    alpha = scenario.analysis.alpha if scenario is not None else math.nan
    try:
        msg = reader.deserialize(raw, conn.msgtype)
    except Exception as exc:            # noqa: BLE001 - a corrupted message
        return mf.failed_report(robot, f"message does not deserialise: {exc}", alpha), \
            stamp, None
    stamp = _stamp(msg, log_time)
    if scenario is None:
        return mf.failed_report(None, "no robot description yet (give --scenario or record "
                                f"{PARAMS_TOPIC} before the samples)"), stamp, None
    try:
        lengths, _ = mf.cable_lengths_from_joint_state(list(msg.name), list(msg.position),
                                                       robot)
    except mf.InputError as exc:
        return mf.failed_report(robot, f"cable_lengths: {exc}", alpha,
                                [float(v) for v in msg.position]
                                if len(msg.position) == robot.n_cables else ()), stamp, None
    an = scenario.analysis
    key = (id(scenario), lengths.tobytes())
    if key in cache:
        return cache[key][1], stamp, lengths
    try:
        rep = analyze(robot, scenario.uncertainty, lengths=lengths, alpha=an.alpha,
                      certify=an.certify, budget=Budget(max_boxes=an.max_boxes,
                                                        max_time=an.max_time,
                                                        max_memory=an.max_memory))
    except Exception as exc:            # noqa: BLE001 - reported as FAILED, replay goes on
        rep = mf.failed_report(robot, f"internal error: {type(exc).__name__}: {exc}", alpha,
                               lengths)
    if len(cache) >= 256:
        cache.pop(next(iter(cache)))
    cache[key] = (scenario, rep)        # the scenario is kept alive: its id stays unique
    return rep, stamp, lengths


def _csv_row(index: int, log_time: int, stamp, fields: dict, tensions: dict) -> dict:
    """One CSV row: the sample, its status, rest lengths (m), bounds of ``X_r - X_n``
    per dof (m, rad) and the tension ranges at both ends of every cable (N:
    ``winch_min_<cable>``, ``winch_max_<cable>``, ``platform_min_<cable>``,
    ``platform_max_<cable>``; the bounds and tensions are certified when ``certified``).
    """
    row = {"index": index, "log_time_ns": log_time, "stamp_sec": stamp[0],
           "stamp_nanosec": stamp[1], "status": _STATUS_NAMES[fields["status"]],
           "certified": fields["certified"], "alpha": fields["alpha"],
           "compute_time": f"{fields['compute_time']:.6f}", "message": fields["message"]}
    for name, v in zip(fields["cable_names"], fields["lengths"], strict=False):
        row[f"L0_{name}"] = repr(v)
    for k, name in enumerate(fields["dof_names"]):
        if k < len(fields["lower"]):
            row[f"lower_{name}"] = repr(fields["lower"][k])
            row[f"upper_{name}"] = repr(fields["upper"][k])
    for key in ("winch_min", "winch_max", "platform_min", "platform_max"):
        for name, v in zip(tensions["cable_names"], tensions[key], strict=False):
            row[f"{key}_{name}"] = repr(v)
    return row


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, restval="")
        w.writeheader()
        w.writerows(rows)

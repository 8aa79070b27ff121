"""The node's parameter table and configuration (cdpr_accuracy/ros/config.py), without ROS:
it imports with rclpy blocked, its defaults and ranges, the ConfigError of every bad
value, and the shipped config/*_node.yaml parameter files."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cdpr_accuracy.model import defaults
from cdpr_accuracy.model.scenario import load_scenario, parse_yaml
from cdpr_accuracy.ros import config
from cdpr_accuracy.ros.config import (
    PARAMETERS,
    ConfigError,
    NodeConfig,
    build_config,
    check_value,
    default_values,
)

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"
PLANAR = str(CONFIG / "merlet2019_planar.yaml")
NODE_FILES = sorted(CONFIG.glob("*_node.yaml"))

# the ROS interface of the node: changing one of these is an interface change
EXPECTED = {
    "scenario_file": (str, "", None),
    "alpha": (float, 0.0, (0.0, 1.0)),
    "certify": (bool, True, None),
    "max_time": (float, 0.0, (0.0, 86400.0)),
    "max_boxes": (int, 0, (0, 1_000_000_000)),
    "max_memory": (float, 0.0, (0.0, 1.0e7)),
    "publish_estimate": (bool, True, None),
    "queue_policy": (str, "latest", None),
    "queue_size": (int, 1, (1, 10000)),
    "input_queue_depth": (int, 100, (1, 100000)),
    "frame_id": (str, "world", None),
    "platform_frame_id": (str, "platform", None),
    "diagnostic_updater.period": (float, 1.0, (0.05, 60.0)),
    "marker_points": (int, 30, (2, 1000)),
    "marker_lifetime": (float, 10.0, (0.0, 86400.0)),
    "workspace_workers": (int, 1, (1, 256)),
    "workspace_max_cells": (int, 10000, (1, 10_000_000)),
}

ROS_MODULES = ("rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "sensor_msgs",
               "geometry_msgs", "diagnostic_msgs", "visualization_msgs", "cdpr_accuracy_msgs",
               "rosidl_runtime_py", "rpyutils", "ament_index_python")


def test_imports_and_builds_a_config_with_ros_blocked():
    code = f"""
import os
import sys
for name in {ROS_MODULES!r}:
    sys.modules[name] = None          # `import name` raises ImportError
from cdpr_accuracy.ros import config
cfg = config.build_config({{'scenario_file': {PLANAR!r}}})
assert cfg.scenario.robot.n_cables == 4, cfg
loaded = sorted(m for m in sys.modules if m.split('.')[0] in {ROS_MODULES!r}
                and sys.modules[m] is not None)
assert not loaded, loaded
share = config.package_share_directory()       # no ament index: the interpreter's prefix
assert share == os.path.join(sys.prefix, 'share', 'cdpr_accuracy'), share
print('ok')
"""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(REPO)
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stdout + out.stderr


def test_the_table_is_the_node_interface():
    got = {name: (s.type, s.default, s.range) for name, s in PARAMETERS.items()}
    assert got == EXPECTED
    assert list(PARAMETERS) == list(EXPECTED)           # declaration order
    for name, spec in PARAMETERS.items():
        assert spec.name == name and spec.description.strip()
        assert type(spec.default) is spec.type in (bool, int, float, str)
        check_value(name, spec.default)                 # every default is in range
        if spec.range is not None:
            lo, hi = spec.range
            assert spec.type in (int, float) and lo < hi
            assert type(lo) is type(hi) is spec.type
    assert default_values() == {name: s.default for name, s in PARAMETERS.items()}
    assert PARAMETERS["certify"].default is defaults.CERTIFY


def test_defaults_take_the_scenario_values():
    sc = load_scenario(PLANAR)
    cfg = build_config({"scenario_file": PLANAR})
    assert isinstance(cfg, NodeConfig) and cfg.version == 1 and cfg.scenario_file == PLANAR
    an = sc.analysis
    assert (cfg.alpha, cfg.max_time, cfg.max_boxes) == (an.alpha, an.max_time, an.max_boxes)
    assert cfg.certify is True and cfg.publish_estimate is True and cfg.frame_id == "world"
    assert (cfg.marker_points, cfg.workspace_workers, cfg.workspace_max_cells) == (30, 1, 10000)
    assert cfg.budget.max_boxes == an.max_boxes and cfg.budget.max_time == an.max_time
    cfg = build_config({"scenario_file": PLANAR, "alpha": 1e-4, "max_time": 2.5,
                        "max_boxes": 7, "certify": False, "frame_id": "map"})
    assert (cfg.alpha, cfg.max_time, cfg.max_boxes) == (1e-4, 2.5, 7)
    assert cfg.certify is False and cfg.frame_id == "map"


def test_a_new_config_keeps_the_loaded_scenario_unless_the_file_changes():
    first = build_config({"scenario_file": PLANAR})
    second = build_config({"scenario_file": PLANAR, "alpha": 1e-3}, first)
    assert second.scenario is first.scenario and second.version == 2 and second.alpha == 1e-3
    stiff = str(CONFIG / "merlet2019_planar_stiff.yaml")
    third = build_config({"scenario_file": stiff}, second)
    assert third.scenario is not first.scenario and third.scenario_file == stiff
    assert third.version == 3 and third.alpha == load_scenario(stiff).analysis.alpha


@pytest.mark.parametrize("name,lo,hi", [(n, *s.range) for n, s in PARAMETERS.items()
                                        if s.range is not None])
def test_ranges_are_inclusive_like_rclpy(name, lo, hi):
    spec = PARAMETERS[name]
    check_value(name, lo)
    check_value(name, hi)
    step = 1 if spec.type is int else max(abs(hi), 1.0) * 1e-3
    for bad in (lo - step, hi + step):
        with pytest.raises(ConfigError, match=f"parameter {name}: out of range"):
            check_value(name, spec.type(bad))
    if spec.type is float:
        check_value(name, hi * (1 + 1e-7))              # rclpy's tolerance at the ends
        with pytest.raises(ConfigError, match=name):
            check_value(name, math.nan)


@pytest.mark.parametrize("name,value,text", [
    ("alpha", -1.0, "out of range"),
    ("alpha", math.nan, "out of range"),
    ("alpha", 1, "expected a double"),               # no int-to-float conversion
    ("max_time", -0.5, "out of range"),
    ("max_time", "30", "expected a double"),
    ("max_boxes", -1, "out of range"),
    ("max_boxes", 1.0, "expected an integer"),
    ("queue_size", 0, "out of range"),
    ("queue_size", True, "expected an integer"),         # a bool is not an int parameter
    ("input_queue_depth", 0, "out of range"),
    ("diagnostic_updater.period", 0.0, "out of range"),
    ("marker_points", 1, "out of range"),
    ("workspace_workers", 257, "out of range"),
    ("workspace_max_cells", 0, "out of range"),
    ("certify", 1, "expected a bool"),
    ("frame_id", None, "expected a string"),
    ("queue_policy", "lifo", "must be one of latest, fifo"),
    ("frame_id", "", "must not be empty"),
    ("scenario_file", "", "is empty"),
    ("scenario_file", "/nonexistent/robot.yaml", "cannot read"),
    ("scenario_file", str(CONFIG / "merlet2019_planar_length_box.yaml"),
     "box of nominal lengths"),
])
def test_bad_values_raise_a_config_error_naming_the_parameter(name, value, text):
    values = {"scenario_file": PLANAR, name: value}
    with pytest.raises(ConfigError) as exc:
        build_config(values)
    assert name in str(exc.value) and text in str(exc.value)


def test_unknown_parameter_is_refused():
    with pytest.raises(ConfigError, match="unknown parameter 'bogus'"):
        build_config({"scenario_file": PLANAR, "bogus": 1})


def test_scenario_paths(monkeypatch):
    assert config.resolve_scenario_file("") == ""
    assert config.resolve_scenario_file(PLANAR) == PLANAR
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    share = os.path.join(sys.prefix, "share", "cdpr_accuracy")
    assert config.package_share_directory() == share     # outside a sourced workspace
    assert config.resolve_scenario_file("config/x.yaml") == os.path.join(share, "config/x.yaml")
    monkeypatch.setattr(config, "package_share_directory", lambda: str(REPO))
    cfg = build_config({"scenario_file": "config/merlet2019_planar.yaml"})
    assert cfg.scenario_file == PLANAR


def test_there_are_node_parameter_files():
    assert {p.name for p in NODE_FILES} >= {"merlet2019_planar_node.yaml", "cogiro_node.yaml"}


@pytest.mark.parametrize("path", NODE_FILES, ids=lambda p: p.name)
def test_node_parameter_files_name_only_table_parameters_with_good_values(path, monkeypatch):
    data = parse_yaml(path.read_text())
    # the wildcard: the file applies under any node name and namespace
    assert list(data) == ["/**"] and list(data["/**"]) == ["ros__parameters"]
    params = data["/**"]["ros__parameters"]
    assert params, path
    for name, value in params.items():
        assert name in PARAMETERS, f"{path.name}: {name} is not a node parameter"
        check_value(name, value)                        # type and range
        assert value != PARAMETERS[name].default, f"{path.name}: {name} is the default"
    assert (REPO / params["scenario_file"]).is_file()
    monkeypatch.setattr(config, "package_share_directory", lambda: str(REPO))
    cfg = build_config(params)
    assert cfg.scenario.robot.n_cables > 0

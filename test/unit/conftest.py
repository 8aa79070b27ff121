"""Shared fixtures of the unit tests (no ROS; only the repository's own config/ is read)."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from cdpr_accuracy.model.scenario import parse_yaml

REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO_ROOT / "config"
PLANAR_YAML = CONFIG_DIR / "merlet2019_planar.yaml"
PLANAR_LENGTHS_YAML = CONFIG_DIR / "merlet2019_planar_lengths.yaml"

_PLANAR_DICT = parse_yaml(PLANAR_YAML.read_text())


@pytest.fixture(scope="module")
def published():
    """The published planar scenario and its IK at the nominal pose: ``(scenario, ik)``
    (one per test module)."""
    from cdpr_accuracy.kinematics.inverse import solve_inverse_kinematics
    from cdpr_accuracy.model.scenario import load_scenario

    sc = load_scenario(PLANAR_YAML)
    return sc, solve_inverse_kinematics(sc.robot, sc.nominal.pose, sc.nominal.redundancy)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def config_dir() -> Path:
    """The directory of the shipped scenario files."""
    return CONFIG_DIR


@pytest.fixture(scope="session")
def planar_scenario_dict():
    """Factory: a fresh deep copy of the published planar example as a dict."""
    def make() -> dict:
        return copy.deepcopy(_PLANAR_DICT)
    return make


def spatial_scenario_dict() -> dict:
    """A valid spatial scenario: 8 crossed cables of a 2 x 2 x 2 m frame, pose of 6 values.

    The upper winches go to the lower platform corners and vice versa (rotated by
    90 degrees about z) so that the wrench matrix has full rank at the centre."""
    h, a = 1.0, 0.1
    corners = [(-h, -h, h), (h, -h, h), (h, h, h), (-h, h, h),
               (-h, -h, -h), (h, -h, -h), (h, h, -h), (-h, h, -h)]
    cables = []
    for i, (x, y, z) in enumerate(corners):
        att = [a * y, -a * x, -a * z] if z > 0 else [-a * y, a * x, -a * z]
        cables.append({"name": f"c{i + 1}", "anchor": [x, y, z], "attachment": att,
                       "diameter": 0.002, "linear_density": 0.01, "young_modulus": 1.0e9})
    return {
        "robot": {"name": "spatial_test", "planar": False, "gravity": 9.81,
                  "platform": {"mass": 2.0}, "cables": cables},
        "uncertainty": {"young_modulus": [0.9e9, 1.0e9], "length_tolerance": 0.001},
        "nominal": {"pose": [0.0, 0.0, -0.1, 0.0, 0.0, 0.0],
                    "inverse_kinematics": {"resolution": "fixed_lengths",
                                           "cables": ["c1", "c5"], "values": [1.83, 1.71]}},
        "analysis": {"alpha": 1.0e-4, "certify": False},
    }


@pytest.fixture(scope="session")
def spatial_dict():
    """Factory: a fresh valid spatial scenario dict."""
    return spatial_scenario_dict


@pytest.fixture
def write_scenario(tmp_path):
    """Factory: write a scenario dict (or raw text) to a YAML file under tmp_path."""
    import yaml

    counter = iter(range(1000))

    def write(data, name: str | None = None) -> Path:
        path = tmp_path / (name or f"scenario_{next(counter)}.yaml")
        text = data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False)
        path.write_text(text)
        return path
    return write

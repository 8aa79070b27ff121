"""Regressions found by fuzzing the node: a message whose values overflow while the
robot model is built must be a clear InputError (it was an OverflowError that escaped
the robot_parameters callback and stopped the node)."""

import types
from pathlib import Path

import pytest

from cdpr_accuracy import messages as mf
from cdpr_accuracy.model.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config"


def _fields(robot, **kw):
    f = dict(name="x", planar=True, gravity=9.81, platform_mass=1.0,
             cable_names=list(robot.cable_names),
             anchors=[v for a in robot.anchors for v in (a[0], a[2])],
             attachments=[v for a in robot.attachments for v in (a[0], a[2])],
             diameters=[0.006], linear_densities=[0.2219], young_moduli=[5e6],
             young_modulus_lower=[], young_modulus_upper=[], length_tolerances=[], alpha=0.0)
    f.update(kw)
    return types.SimpleNamespace(**f)


@pytest.mark.parametrize("diameter", [1e200, 1e308])
def test_overflowing_diameter_is_an_input_error(diameter):
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    with pytest.raises(mf.InputError, match="RobotParameters: values out of range"):
        mf.scenario_from_robot_parameters(_fields(sc.robot, diameters=[diameter]), sc)


def test_the_example_description_is_accepted():
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    new = mf.scenario_from_robot_parameters(_fields(sc.robot), sc)
    assert new.robot.cable_names == sc.robot.cable_names

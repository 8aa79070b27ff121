"""The predicted walk of step 1 (first-order extremal codes + 1-flip local search)
against the plain walk over every code: identical extrema and extremal codes."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_accuracy.analysis import analyze_scenario, nominal_state
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.scenario import ScenarioError, parse_yaml, scenario_from_dict
from cdpr_accuracy.uncertainty.walk import ExtremalWalk, _ancestor_closure, _lowest_zero_bit

EXTREMA = ("lower", "upper", "lower_code", "upper_code",
           "tau_a_min", "tau_a_max", "tau_b_min", "tau_b_max")


def _scenario(config_dir, name: str, length_tolerance: float | None = None):
    d = parse_yaml((config_dir / name).read_text())
    if length_tolerance is not None:
        d["uncertainty"]["length_tolerance"] = length_tolerance
    return scenario_from_dict(d, name)


def _walks(sc):
    nom = nominal_state(sc.robot, sc.nominal.pose, sc.nominal.lengths, sc.nominal.redundancy)
    assert nom.success, nom.message
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    plain = ExtremalWalk(space, nom).run()
    pred = ExtremalWalk(space, nom, strategy="predicted").run()
    return space, plain, pred


def _assert_same_extrema(plain, pred):
    assert plain.success and pred.success
    for f in EXTREMA:
        a, b = getattr(plain, f), getattr(pred, f)
        assert np.array_equal(a, b), f"{f}: plain {a} != predicted {b}"


@pytest.mark.parametrize("name, tol", [
    ("merlet2019_planar.yaml", None),            # 4 moduli
    ("merlet2019_planar_lengths.yaml", None),    # 4 rest lengths
    ("merlet2019_planar.yaml", 0.01),            # 4 moduli + 4 rest lengths: 256 codes
    ("cogiro.yaml", None),                       # spatial, 8 moduli: 256 codes
])
def test_predicted_walk_finds_the_plain_walks_extrema(config_dir, name, tol):
    space, plain, pred = _walks(_scenario(config_dir, name, tol))
    _assert_same_extrema(plain, pred)
    # the visited codes are closed under the parent map (every code was continued
    # from a solved parent, as in the plain walk) and hold every extremal code
    full = (1 << space.m) - 1
    visited = np.zeros(1 << space.m, dtype=bool)
    visited[pred.codes] = True
    assert np.array_equal(_ancestor_closure(pred.codes, full), np.sort(pred.codes))
    assert np.all(visited[pred.codes | _lowest_zero_bit(pred.codes, full)])
    for f in ("lower_code", "upper_code"):
        assert visited[getattr(pred, f)].all()
    # the per-code values of the visited codes are those of the plain walk
    np.testing.assert_allclose(pred.error, plain.error[pred.codes], rtol=0, atol=1e-12)
    assert pred.stats.strategy == "predicted" and plain.stats.strategy == "all"


def test_predicted_walk_visits_fewer_codes_when_there_are_many(config_dir):
    _, plain, pred = _walks(_scenario(config_dir, "merlet2019_planar.yaml", 0.01))
    assert len(plain.codes) == 256
    assert len(pred.codes) < len(plain.codes)


def test_walk_strategy_is_validated(config_dir, published):
    sc, ik = published
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.robot.young_moduli)
    with pytest.raises(ValueError, match="walk strategy must be one of all, predicted"):
        ExtremalWalk(space, ik, strategy="random")
    d = parse_yaml((config_dir / "merlet2019_planar.yaml").read_text())
    d["analysis"] = {"walk": "fast"}
    with pytest.raises(ScenarioError, match="analysis.walk: must be one of auto, all, "
                                            "predicted, got 'fast'"):
        scenario_from_dict(d)


def test_plain_walk_refuses_more_than_2_to_the_12_codes(config_dir):
    sc = _scenario(config_dir, "cogiro.yaml", 0.0005)              # 16 parameters
    rep = analyze_scenario(sc, certify=False, certified_continuation=False, walk="all")
    assert not rep.success
    assert "16 uncertain parameters" in rep.message and "2^12" in rep.message


@pytest.mark.slow
def test_auto_walk_on_16_parameters_is_predicted_and_complete(config_dir):
    """CoGiRo with all 8 moduli and all 8 rest lengths uncertain (65 536 codes)."""
    sc = _scenario(config_dir, "cogiro.yaml", 0.0005)
    rep = analyze_scenario(sc, certify=False, certified_continuation=False)
    assert rep.success, rep.message
    assert len(rep.parameter_names) == 16
    assert 0 < rep.codes_total < 1 << 16 and rep.codes_solved == rep.codes_total
    assert "predicted walk" in rep.format_table()

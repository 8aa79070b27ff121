"""The cover bisects a failed box in the parameters that move the branch most over it
(``Paving.effects``, ``split_by_effect``; docs/method.md §8.2).

Any split is sound (the cover only has to partition the box into enclosed pieces);
these tests check the choice of dimensions and that it saves root enclosures where the
parameters' effects differ, with the same certified bounds.
"""

import numpy as np
import pytest

from cdpr_accuracy.analysis import analyze_scenario
from cdpr_accuracy.model.scenario import load_scenario
from cdpr_accuracy.uncertainty import paving
from cdpr_accuracy.uncertainty.boxes import split_by_effect, split_widest


def test_split_by_effect_takes_the_dimensions_above_half_the_largest():
    lo, hi = np.zeros(5), np.ones(5)
    boxes = split_by_effect(lo, hi, np.array([0.1, 1.0, 0.6, 0.4, 0.9]), dims=8)
    assert len(boxes) == 8                                     # dims 1, 4, 2
    widths = np.array([b[1] - b[0] for b in boxes])
    assert np.all(widths[:, [1, 2, 4]] == 0.5) and np.all(widths[:, [0, 3]] == 1.0)
    # a cap on the number of dimensions keeps the largest effects
    capped = split_by_effect(lo, hi, np.array([0.1, 1.0, 0.6, 0.4, 0.9]), dims=2)
    w2 = np.array([b[1] - b[0] for b in capped])
    assert len(capped) == 4 and np.all(w2[:, [1, 4]] == 0.5) and np.all(w2[:, [0, 2, 3]] == 1)
    # the pieces partition the box: the same volume, inside it
    assert np.isclose(np.prod(widths, axis=1).sum(), 1.0)
    assert all(np.all(b[0] >= lo) and np.all(b[1] <= hi) for b in boxes)


def test_split_by_effect_ignores_flat_dimensions_and_no_effect():
    lo, hi = np.zeros(3), np.array([1.0, 0.0, 1.0])             # dimension 1 has no width
    boxes = split_by_effect(lo, hi, np.array([0.2, 5.0, np.nan]), dims=4)
    assert len(boxes) == 2 and boxes[0][1][0] == 0.5           # only dimension 0
    one = split_by_effect(lo, hi, np.zeros(3), dims=4)
    assert len(one) == 1 and np.all(one[0][0] == lo) and np.all(one[0][1] == hi)
    # the widest rule, for comparison, splits by width alone
    assert len(split_widest(lo, np.ones(3), np.ones(3), 3)) == 8


@pytest.fixture(scope="module")
def ipanema(config_dir):
    sc = load_scenario(config_dir / "ipanema3.yaml")
    return sc, analyze_scenario(sc, certify=True, max_time=120)


def test_effects_of_the_first_box_rank_the_moduli(ipanema):
    """On IPAnema 3 the moduli of the eight ropes move the branch by different
    amounts (their cables carry different tensions): the effects differ, so the
    first split takes fewer than all eight."""
    sc, rep = ipanema
    assert rep.certified, rep.message
    from cdpr_accuracy.analysis import nominal_state
    from cdpr_accuracy.certify.interval_residual import IntervalResidual
    from cdpr_accuracy.kinematics.residual import Residual
    from cdpr_accuracy.model.parameters import ParameterSpace

    nom = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    pv = paving.Paving(space, Residual(sc.robot), IntervalResidual(sc.robot),
                       lambda p: np.repeat(nom.y[None], len(p), 0))
    assert pv.effects(space.lower, space.upper) is None          # not attempted yet
    pv.enclose(space.lower[None], space.upper[None], np.array([-1]))
    eff = pv.effects(space.lower, space.upper)
    assert eff is not None and eff.shape == (8,) and np.all(eff > 0)
    chosen = np.sum(eff > 0.5 * eff.max())
    assert 1 <= chosen < 8, eff / eff.max()


def test_split_by_effect_needs_fewer_roots_with_the_same_bounds(ipanema, monkeypatch):
    sc, by_effect = ipanema
    monkeypatch.setattr(paving, "SPLIT_BY_EFFECT", False)
    widest = analyze_scenario(sc, certify=True, max_time=120)
    assert by_effect.certified and widest.certified
    r_eff, r_wide = by_effect.verification_stats.roots, widest.verification_stats.roots
    # measured: 16 roots against 256 (the first split of the widest rule takes all 8)
    assert r_eff < r_wide, (r_eff, r_wide)
    alpha = by_effect.alpha
    for a, b in ((by_effect.lower, widest.lower), (by_effect.upper, widest.upper),
                 (by_effect.tensions.winch_min, widest.tensions.winch_min),
                 (by_effect.tensions.platform_max, widest.tensions.platform_max)):
        assert np.allclose(a, b, atol=2 * alpha, rtol=0)


def test_an_incomplete_cover_says_where_it_stopped_and_why(config_dir):
    """The paper's Table III setting (100 kg, E = 1e11 Pa) at +-1 mm with a 3 s
    budget: the cover cannot finish near the knee where the lower cables go slack; the
    reason names the open boxes, their region and the near-slack cable there."""
    import re

    from cdpr_accuracy.model.scenario import parse_yaml, scenario_from_dict

    d = parse_yaml((config_dir / "merlet2019_planar_table3.yaml").read_text())
    d["uncertainty"]["length_tolerance"] = 0.001
    sc = scenario_from_dict(d, "table 3 setting")
    rep = analyze_scenario(sc, max_time=3.0)
    assert rep.status == "not_certified", rep.message
    msg = rep.message
    assert "budget exhausted" in msg and "the cover is incomplete" in msg, msg
    found = re.search(r"(\d+) root enclosures, (\d+) boxes open, their sides down to "
                      r"1/(\d+) of the parameter ranges", msg)
    assert found, msg
    assert int(found.group(1)) > 0 and int(found.group(2)) > 0 and int(found.group(3)) >= 2
    low = re.search(r"the lowest end tension is ([0-9.e+]+) N \((cable_\d)\)", msg)
    assert low, msg
    # near the knee: a lower cable (3 or 4) nearly slack, far below its nominal 1.85 kN
    assert float(low.group(1)) < 500.0 and low.group(2) in ("cable_3", "cable_4"), msg
    # every side carries the same reason
    assert all("the cover is incomplete" in c.reason for c in rep.certificate_list)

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
from cdpr_accuracy.uncertainty.paving import split_by_effect, split_widest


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

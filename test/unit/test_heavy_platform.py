"""The published robot with a 10 kg platform (``config/merlet2019_planar_10kg.yaml``,
issue 17 item 1): its four moduli in [4e6, 5e6] Pa, every pose and tension side
certified to alpha with the default budgets, and 300 parameter vectors of the box
(uniform, near faces, near and at every vertex), solved by the independent statics
(``independent_statics``: another formulation, scipy's solver), inside every interval.
"""

import numpy as np
from certified_checks import assert_inside
from independent_statics import branch_samples

from cdpr_accuracy.analysis import analyze_scenario
from cdpr_accuracy.model import defaults
from cdpr_accuracy.model.scenario import load_scenario


def test_ten_kilogram_platform_is_certified_and_contains_300_samples(config_dir):
    sc = load_scenario(config_dir / "merlet2019_planar_10kg.yaml")
    assert sc.robot.mass == 10.0 and len(sc.uncertainty.young_modulus_bounds) == 4
    rep = analyze_scenario(sc)                 # the defaults: alpha 1e-5, 120 s, 2 GiB
    assert rep.status == "ok" and rep.certified, rep.message
    certs = rep.certificate_list
    assert len(certs) == 22                    # 3 pose coordinates, 8 tensions, min and max
    for c in certs:
        assert c.certified and abs(c.bound - c.best) <= rep.alpha
    vs = rep.verification_stats
    # many roots: one root enclosure holds no more than a sliver of the box here
    assert vs.roots > 1000 and vs.peak_memory_mib < defaults.MAX_MEMORY
    # the platform turns by up to 0.68 rad over the box (the independent solver
    # follows it in 16 steps)
    assert rep.upper[2] > 0.5
    err, tau_a, tau_b = branch_samples(sc.robot, sc.uncertainty, rep, 300,
                                       np.random.default_rng(10), steps=16)
    reached = len(err)
    assert_inside(rep, err, tau_a, tau_b, rel=1e-9)
    assert reached >= 300
    lower, upper = np.array(rep.lower), np.array(rep.upper)
    # the samples reach into the bounds: each pose interval is at most 1.2 times as
    # wide as the samples' spread (the bounds are sound and not loose)
    spread = err.max(axis=0) - err.min(axis=0)
    assert np.all(upper - lower <= 1.2 * spread + 2 * rep.alpha)

"""Checks shared by the step-2 tests (plain functions; no ROS)."""

import numpy as np

# float error allowed to sampled solutions (continuation to ~1e-13) against bounds
SAMPLE_SLACK = 1e-12


def check_certified_against_step1(rep):
    """Every certified interval contains the step-1 extremum and exceeds it by <= alpha."""
    alpha = rep.alpha
    solved = [pc for pc in rep.per_code if pc.solved]
    err = np.array([pc.error for pc in solved])
    for k, name in enumerate(rep.dof_names):
        lo, hi = err[:, k].min(), err[:, k].max()
        assert rep.lower[k] <= lo and hi <= rep.upper[k], name
        assert lo - rep.lower[k] <= alpha and rep.upper[k] - hi <= alpha, name
    t = rep.tensions
    for key, mins, maxs in (("winch", t.winch_min, t.winch_max),
                            ("platform", t.platform_min, t.platform_max)):
        vals = np.array([getattr(pc, key) for pc in solved])
        assert np.all(np.array(mins) <= vals.min(axis=0))
        assert np.all(vals.max(axis=0) <= np.array(maxs))
        assert np.all(vals.min(axis=0) - np.array(mins) <= alpha)
        assert np.all(np.array(maxs) - vals.max(axis=0) <= alpha)


def assert_inside(rep, err, tau_a, tau_b, slack: float = SAMPLE_SLACK, rel: float = 0.0):
    """Sampled pose errors (K, dof) and tensions at A and B (K, n) lie in the report's
    bounds, up to the float error ``slack + rel |value|`` of the sampled solutions."""
    for got, lo, hi in ((err, rep.lower, rep.upper),
                        (tau_a, rep.tensions.winch_min, rep.tensions.winch_max),
                        (tau_b, rep.tensions.platform_min, rep.tensions.platform_max)):
        tol = slack + rel * np.abs(got)
        assert np.all(np.array(lo) - tol <= got), (got.min(axis=0), lo)
        assert np.all(got <= np.array(hi) + tol), (got.max(axis=0), hi)

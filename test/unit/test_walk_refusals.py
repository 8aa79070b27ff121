"""Refusals of the step-1 certificate (issue 16, item 1): a weakened certificate must fail here.

* :class:`BranchCertifier` refuses a step whose end is not the solution of the branch
  its enclosure holds (another solution branch, or a point off every solution), and
  accepts the true step.
* :class:`ExtremalWalk` counts a code certified only when its own steps, its parent's
  chain and the start proof at the nominal state are all certified.
"""

import itertools
import re

import numpy as np
import pytest

from cdpr_accuracy.certify.branch_certifier import BranchCertifier
from cdpr_accuracy.certify.krawczyk import END_RADIUS
from cdpr_accuracy.kinematics.newton import newton_batch
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.uncertainty.continuation import continue_batch
from cdpr_accuracy.uncertainty.walk import ExtremalWalk


@pytest.fixture(scope="module")
def setup(published):
    sc, ik = published
    space = ParameterSpace(sc.robot, sc.uncertainty, ik.lengths, sc.nominal_moduli)
    return sc, ik, space, Residual(sc.robot)


def _edge(space):
    """The first edge of the walk: all moduli up -> E of the first cable lowered."""
    full = (1 << space.m) - 1
    pa = space.values_at_codes(np.array([full]))
    pb = space.values_at_codes(np.array([full & ~1]))
    return pa, pb


def _flipped_solution(res, space, ik, p):
    """A solution at ``p`` of the other branch: the platform turned upside down
    (theta near pi), found by Newton from a small grid of guesses."""
    guesses = []
    for dz, sx, sz in itertools.product(np.linspace(-0.3, 0.3, 7), (1.0, 1.5, 2.0),
                                        (0.5, 0.75, 1.0)):
        g = ik.y.copy()
        g[2] = np.pi
        g[1] += dz
        g[3:7] *= sx
        g[7:] *= sz
        guesses.append(g)
    guesses = np.array(guesses)
    y, conv, _ = newton_batch(res, space, guesses, np.repeat(p, len(guesses), axis=0),
                              1e-13, 50)
    good = conv & np.all(np.isfinite(y), axis=1) & (np.abs(y[:, 2] - np.pi) < 1.0)
    assert good.any(), "no second solution branch found"
    return y[np.flatnonzero(good)[:1]]


def test_certifier_accepts_the_true_step_and_refuses_wrong_ends(setup):
    sc, ik, space, res = setup
    pa, pb = _edge(space)
    ya = ik.y[None]
    cr = continue_batch(res, space, ya, pa, pb, None)
    assert cr.success[0]
    yb = cr.y
    cert = BranchCertifier(space)
    # positive control: the true step is proven
    assert cert(ya, yb, pa, pb)[0]

    # (a) the end is a genuine, provably unique solution at p_b -- of the other branch
    flip_b = _flipped_solution(res, space, ik, pb)
    assert np.abs(flip_b - yb).max() > 1e3 * END_RADIUS * (1 + np.abs(yb).max())
    assert cert.certify_point(flip_b, pb)[0]        # its end box alone is proven
    assert not cert(ya, flip_b, pa, pb)[0]
    # ...and the reverse jump onto the true branch
    flip_a = _flipped_solution(res, space, ik, pa)
    assert cert.certify_point(flip_a, pa)[0]
    assert not cert(flip_a, yb, pa, pb)[0]
    # the other branch itself is followed (so the refusals above are about the jump)
    assert cert(flip_a, flip_b, pa, pb)[0]

    # (b) the true end shifted by far more than its end box: no solution there
    r = END_RADIUS * (1 + np.abs(yb))
    for j in range(yb.shape[1]):
        bogus = yb.copy()
        bogus[0, j] += 1e3 * r[0, j]
        assert not cert(ya, bogus, pa, pb)[0], f"unknown {j} shifted"
    # (c) the end of another code presented at p_b
    other = space.values_at_codes(np.array([0]))
    y_other = continue_batch(res, space, ya, pa, other, None).y
    assert np.abs(y_other - yb).max() > 1e3 * r.max()
    assert not cert(ya, y_other, pa, pb)[0]
    # batched: the rows are judged independently
    ok = cert(np.repeat(ya, 3, axis=0), np.concatenate([yb, flip_b, y_other]),
              np.repeat(pa, 3, axis=0), np.repeat(pb, 3, axis=0))
    assert ok.tolist() == [True, False, False]


@pytest.mark.parametrize("centre_from", ["start", "end"])
def test_wrong_end_is_refused_whatever_the_enclosure_centre(setup, monkeypatch, centre_from):
    """The soundness of a step must not hang on the float guess of the enclosure's
    centre (the midpoint of the ends, which for a branch jump usually makes the
    enclosure fail anyway). Guess the centre from one end: the enclosure then holds
    that end's branch and succeeds, both ends are provably unique solutions, and only
    the check that the ends lie in the enclosure's tube refuses the jump."""
    import cdpr_accuracy.certify.branch_certifier as bc

    sc, ik, space, res = setup
    pa, pb = _edge(space)
    true_a = ik.y[None]
    true_b = continue_batch(res, space, true_a, pa, pb, None).y
    flip_a = _flipped_solution(res, space, ik, pa)
    flip_b = _flipped_solution(res, space, ik, pb)
    cert = BranchCertifier(space)
    assert cert.certify_point(flip_b, pb)[0] and cert.certify_point(flip_a, pa)[0]
    orig = bc.newton_batch
    guess = {}

    def centre_newton(res_, space_, y0, p, tol, iterations):
        return orig(res_, space_, guess["y"], p, tol, iterations)

    monkeypatch.setattr(bc, "newton_batch", centre_newton)
    steps = [(true_a, true_b, True), (flip_a, flip_b, True),
             (true_a, flip_b, False), (flip_a, true_b, False)]
    for ya, yb, valid in steps:
        guess["y"] = (ya if centre_from == "start" else yb).copy()
        assert bool(cert(ya, yb, pa, pb)[0]) is valid, (centre_from, valid)


class RefusingCertifier:
    """A real :class:`BranchCertifier` that refuses every step ending at the
    parameters ``refuse_end`` (the step into one code, however it is cut), and,
    if ``start`` is False, the start proof."""

    def __init__(self, space, refuse_end=None, start=True):
        self.inner = BranchCertifier(space)
        self.pieces = self.inner.pieces
        self.refuse_end = None if refuse_end is None else np.asarray(refuse_end, float)
        self.start = start
        self.refused = 0
        self.point_calls = 0

    def __call__(self, y_a, y_b, p_a, p_b):
        ok = np.asarray(self.inner(y_a, y_b, p_a, p_b), dtype=bool).copy()
        if self.refuse_end is not None:
            hit = np.all(np.isclose(p_b, self.refuse_end, rtol=1e-12, atol=0.0), axis=1)
            self.refused += int(hit.sum())
            ok &= ~hit
        return ok

    def certify_point(self, y, p):
        self.point_calls += 1
        ok = np.asarray(self.inner.certify_point(y, p), dtype=bool).copy()
        return ok if self.start else np.zeros_like(ok)


def _chain_through(code, m):
    """The codes whose parent chain (raise the lowest lowered parameter) passes
    through ``code``, ``code`` included."""
    full = (1 << m) - 1
    out = []
    for c in range(1 << m):
        k = c
        while True:
            if k == code:
                out.append(c)
                break
            if k == full:
                break
            nc = ~k & full
            k |= nc & -nc
    return np.array(sorted(out))


def _uncounted(message):
    found = re.search(r"(\d+) code\(s\) reached without a continuation certificate", message)
    return None if found is None else int(found.group(1))


def test_real_certifier_certifies_every_code(setup):
    sc, ik, space, res = setup
    cert = RefusingCertifier(space)
    walk = ExtremalWalk(space, ik, cert).run()
    assert walk.success and walk.certified_path
    assert len(walk.codes) == 1 << space.m and walk.certified_codes.all()
    assert cert.point_calls >= 1 and cert.refused == 0
    assert _uncounted(walk.message) is None


def _parent_with_descendants(m):
    """A code other than "all +1" with at least two codes below it on the chains."""
    full = (1 << m) - 1
    best = max((c for c in range(full)), key=lambda c: len(_chain_through(c, m)))
    assert len(_chain_through(best, m)) >= 2
    return best


@pytest.mark.parametrize("redo_rounds", [0, None])
def test_code_below_an_uncertified_parent_is_not_certified(setup, redo_rounds):
    """The step into one code is always refused (also in the in-loop re-walk): that code
    and every code below it on the parent chains stay uncertified, all others are."""
    sc, ik, space, res = setup
    m = space.m
    parent = _parent_with_descendants(m)
    below = _chain_through(parent, m)
    cert = RefusingCertifier(space, refuse_end=space.values_at_codes(np.array([parent]))[0])
    walk = ExtremalWalk(space, ik, cert, redo_rounds=redo_rounds).run()
    assert cert.refused > 0
    assert walk.success                           # every code has its float solution
    assert not walk.certified_path
    cc = dict(zip(walk.codes.tolist(), walk.certified_codes.tolist(), strict=True))
    assert not any(cc[c] for c in below), [c for c in below if cc[c]]
    others = sorted(set(cc) - set(below.tolist()))
    assert others and all(cc[c] for c in others)
    assert _uncounted(walk.message) == len(below)
    if redo_rounds is None:                       # the re-walk was tried and refused too
        assert walk.stats.redo_codes >= 1


def test_no_code_is_certified_without_the_start_proof(setup):
    sc, ik, space, res = setup
    cert = RefusingCertifier(space, start=False)
    walk = ExtremalWalk(space, ik, cert).run()
    assert cert.point_calls >= 1
    assert walk.success
    assert not walk.certified_path
    assert not walk.certified_codes.any()
    assert "could not prove a unique solution near the nominal state" in walk.message
    assert _uncounted(walk.message) == len(walk.codes)

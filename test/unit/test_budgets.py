"""Bounded step 2: the search for intersecting roots is linear in memory, the memory
budget and the hard deadline stop a run with a reason, and a refused allocation is a
clear result (not a traceback) in the library and the command line."""

from __future__ import annotations

import itertools
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from cdpr_accuracy.analysis import analyze_scenario
from cdpr_accuracy.cli import main
from cdpr_accuracy.model.scenario import (
    ScenarioError,
    load_scenario,
    parse_yaml,
    scenario_from_dict,
)
from cdpr_accuracy.uncertainty import branch_and_bound, paving, verify
from cdpr_accuracy.uncertainty.boxes import touching_pairs
from cdpr_accuracy.uncertainty.verify import Budget

CONFIG = Path(__file__).resolve().parents[2] / "config"


def brute_pairs(lo, hi):
    """Every pair a < b of closed boxes that intersect (all pairs compared)."""
    out = [(a, b) for a, b in itertools.combinations(range(len(lo)), 2)
           if np.all(np.maximum(lo[a], lo[b]) <= np.minimum(hi[a], hi[b]))]
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def grid_paving(k, m, rng=None):
    """The k^m cells of a regular grid of [0, 1]^m (shared faces, edges and corners),
    optionally shuffled."""
    idx = np.array(list(itertools.product(range(k), repeat=m)), dtype=float)
    if rng is not None:
        idx = idx[rng.permutation(len(idx))]
    return idx / k, (idx + 1) / k


@pytest.mark.parametrize("chunk", [1, 7, None])
def test_touching_pairs_equal_the_all_pairs_comparison(chunk):
    rng = np.random.default_rng(3)
    cases = [grid_paving(4, 3, rng), grid_paving(3, 2)]
    a = rng.random((150, 3))
    b = a + 0.3 * rng.random((150, 3))
    cases.append((a, b))
    # degenerate boxes (points) and duplicates
    cases.append((np.vstack([a[:20], a[:5]]), np.vstack([a[:20], a[:5]])))
    reached = 0
    for lo, hi in cases:
        got = touching_pairs(lo, hi, chunk=chunk)
        assert not isinstance(got, str)
        ref = brute_pairs(lo, hi)
        assert np.array_equal(np.stack(got, 1).reshape(-1, 2), ref)
        reached += len(ref)
    assert reached > 500


def test_touching_pairs_of_ten_thousand_boxes_in_linear_memory():
    """10^4 cells of a 10^4 grid (4 dimensions): the count of touching pairs is
    ((3k - 2)^m - k^m) / 2 exactly; the all-pairs arrays of the old linking would take
    10^8 x 4 x 8 bytes (3 GiB); the sweep stays far below."""
    k, m = 10, 4
    lo, hi = grid_paving(k, m, np.random.default_rng(5))
    tracemalloc.start()
    try:
        got = touching_pairs(lo, hi)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert not isinstance(got, str)
    ea, eb = got
    assert len(ea) == ((3 * k - 2) ** m - k ** m) // 2
    assert np.all(ea < eb)
    assert peak < 200 * 2**20, peak


def brute_facet_pairs(lo, hi, active):
    """The pairs of ``brute_pairs`` whose intersection is wide in all but one of the
    active dimensions (they share a facet)."""
    out = []
    for a, b in brute_pairs(lo, hi):
        wide = np.minimum(hi[a], hi[b]) > np.maximum(lo[a], lo[b])
        if wide[active].sum() >= active.sum() - 1:
            out.append((a, b))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def test_facet_pairs_of_a_partition():
    """The 2^m orthants of a cube all meet at its centre (all pairs intersect), but each
    shares a facet with m others only; a dimension of zero width is not active."""
    m = 9
    lo, hi = grid_paving(2, m)
    active = np.ones(m, dtype=bool)
    assert len(touching_pairs(lo, hi)[0]) == 2**m * (2**m - 1) // 2
    got = touching_pairs(lo, hi, facets=active)
    assert len(got[0]) == m * 2 ** (m - 1)
    rng = np.random.default_rng(11)
    glo, ghi = grid_paving(3, 3, rng)
    # a fourth dimension of zero width (a fixed parameter) and a non-grid paving
    lo4 = np.hstack([glo, np.full((len(glo), 1), 0.5)])
    hi4 = np.hstack([ghi, np.full((len(ghi), 1), 0.5)])
    act4 = np.array([True, True, True, False])
    for lo_, hi_, act in ((glo, ghi, np.ones(3, bool)), (lo4, hi4, act4)):
        got = touching_pairs(lo_, hi_, facets=act, chunk=5)
        ref = brute_facet_pairs(lo_, hi_, act)
        assert len(ref) == 3 * 3 * 3 * 2 and np.array_equal(np.stack(got, 1), ref)


def test_touching_pairs_stops_when_told():
    lo, hi = grid_paving(6, 3)
    calls = []

    def stop():
        calls.append(1)
        return "budget exhausted: test" if len(calls) > 2 else ""

    assert touching_pairs(lo, hi, stop=stop, chunk=10) == "budget exhausted: test"


def test_memory_budget_stops_step_2_with_the_reason(monkeypatch):
    """The resident memory seen by the budget grows by 100 MiB per check: with a
    250 MiB budget step 2 stops with that reason, open sides not certified."""
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    count = itertools.count()
    monkeypatch.setattr(branch_and_bound, "resident_mib", lambda: 1000.0 + 100.0 * next(count))
    rep = analyze_scenario(sc, max_memory=250.0)
    assert rep.success and not rep.certified and rep.status == "not_certified"
    assert "MiB of memory (limit 250 MiB)" in rep.message
    open_sides = [c for obj in rep.certificates.values() for c in obj.values()
                  if not c.certified]
    assert open_sides and all("memory" in c.reason for c in open_sides)
    assert rep.verification_stats.memory_mib >= 250.0
    # the same run with the default budget is certified
    monkeypatch.undo()
    assert analyze_scenario(sc).certified


def test_a_refused_allocation_ends_step_2_not_certified(monkeypatch):
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")

    def refuse(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(paving.Paving, "enclose", refuse)
    rep = analyze_scenario(sc)
    assert rep.success and not rep.certified and rep.status == "not_certified"
    assert verify.OUT_OF_MEMORY in rep.message
    assert all(not c.certified and verify.OUT_OF_MEMORY in c.reason
               for obj in rep.certificates.values() for c in obj.values())


def test_the_linking_stops_at_the_hard_deadline(monkeypatch):
    """A verification whose rounds end in time but whose linking would run past the
    hard deadline stops the linking with the reason."""
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    monkeypatch.setattr(verify.BranchAndBound, "past_deadline",
                        lambda self: "budget exhausted: 9.99 s (limit 1 s)")
    rep = analyze_scenario(sc)
    assert not rep.certified
    assert "budget exhausted: 9.99 s (limit 1 s) (linking the enclosures)" in rep.message
    assert Budget(max_time=10.0).deadline() == pytest.approx(11.0)


def test_max_memory_in_the_scenario_and_on_the_command_line(tmp_path, capsys, monkeypatch):
    d = parse_yaml((CONFIG / "merlet2019_planar.yaml").read_text())
    d.setdefault("analysis", {})["max_memory"] = 512
    assert scenario_from_dict(d, "m").analysis.max_memory == 512.0
    for bad in (0, -1, "lots", float("nan")):
        d["analysis"]["max_memory"] = bad
        with pytest.raises(ScenarioError, match="analysis.max_memory"):
            scenario_from_dict(d, "m")
    path = str(CONFIG / "merlet2019_planar.yaml")
    assert main(["analyze", path, "--max-memory", "0"]) == 2
    assert "--max-memory must be a finite positive number" in capsys.readouterr().err

    import cdpr_accuracy.analysis as analysis_module

    def refuse(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(analysis_module, "analyze_scenario", refuse)
    assert main(["analyze", path]) == 1
    err = capsys.readouterr().err
    assert "out of memory" in err and "Traceback" not in err


def test_cover_guesses_follow_the_branch_of_stiff_cables():
    """Table III of the paper (100 kg, E = 1e11 Pa, rest lengths +- 1 cm): between a
    vertex and a box centre the forces move by kilonewtons, so the vertex solution is
    no start for Newton there (the cover used to stop at "a parameter point could not
    be enclosed"). The root guesses follow the branch from the nominal solution: Newton
    converges from each, to the solution of the independent solver."""
    from independent_statics import branch_solutions

    from cdpr_accuracy.analysis import analyze, nominal_state
    from cdpr_accuracy.kinematics.newton import newton_batch
    from cdpr_accuracy.model.parameters import ParameterSpace
    from cdpr_accuracy.uncertainty.objectives import objectives_for
    from cdpr_accuracy.uncertainty.walk import ExtremalWalk

    d = parse_yaml((CONFIG / "merlet2019_planar_table3.yaml").read_text())
    d["uncertainty"]["length_tolerance"] = 0.01
    sc = scenario_from_dict(d, "table3")
    nom = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    walk = ExtremalWalk(space, nom, None).run()
    vertex_y, vertex_ok = walk.vertex_arrays()
    ver = verify.ExtremaVerifier(space, nom.pose, vertex_y, vertex_ok, 1e-5, Budget(),
                                 objectives_for(sc.robot), nominal_y=nom.y)
    rng = np.random.default_rng(4)
    p = space.lower + (space.upper - space.lower) * rng.uniform(size=(12, space.m))
    guess = ver.root_guess(p)
    y, conv, _ = newton_batch(ver.res, space, guess.copy(), p, 1e-15, 10)
    assert conv.all()
    rep = analyze(sc.robot, sc.uncertainty, pose=sc.nominal.pose,
                  redundancy=sc.nominal.redundancy, certify=False)
    err, _, tau_b = branch_solutions(sc.robot, rep, p)
    assert np.max(np.abs(y[:, :3] - nom.pose - err)) < 1e-8
    assert np.max(np.abs(np.hypot(y[:, 3:7], y[:, 7:11]) - tau_b) / tau_b) < 1e-8
    # from the nearest vertex solutions Newton lands elsewhere or nowhere for some
    mid = 0.5 * (space.lower + space.upper)
    codes = ((p >= mid) * (1 << np.arange(space.m))).sum(axis=1)
    y_v, conv_v, _ = newton_batch(ver.res, space, vertex_y[codes].copy(), p, 1e-15, 10)
    off = ~conv_v | (np.max(np.abs(y_v - y), axis=1) > 1e-6 * np.max(np.abs(y)))
    assert off.any()


def test_max_time_bounds_the_whole_analysis_not_each_step(monkeypatch):
    """Step 2 gets what step 1 left of ``max_time`` (``Budget.since`` is the start of
    the analysis): a walk that takes longer than the budget leaves step 2 nothing, and
    step 2 stops at once with the analysis's elapsed time in the reason. Before, each
    step had ``max_time`` of its own and a run could take twice the budget."""
    import time

    from cdpr_accuracy.uncertainty import walk as walk_module

    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    run = walk_module.ExtremalWalk.run

    def slow_run(self, *args, **kwargs):
        out = run(self, *args, **kwargs)
        time.sleep(1.2)                       # step 1 overran a 1 s budget
        return out

    monkeypatch.setattr(walk_module.ExtremalWalk, "run", slow_run)
    rep = analyze_scenario(sc, max_time=1.0)
    assert rep.success and not rep.certified and rep.status == "not_certified"
    assert "budget exhausted" in rep.message and "(limit 1 s)" in rep.message
    elapsed = float(rep.message.split("budget exhausted: ")[1].split(" s")[0])
    assert elapsed >= 1.2                     # counted from the start of the analysis
    assert all(not c.certified for c in rep.certificate_list)
    # with the budget to spare, the same analysis is certified
    monkeypatch.setattr(walk_module.ExtremalWalk, "run", run)
    assert analyze_scenario(sc, max_time=60.0).certified


def test_budget_since_is_the_start_of_the_clock():
    """``verify_extrema`` with a budget whose clock started 10 s ago and ``max_time``
    5 s proves nothing and says so; without ``since`` it has its 5 s."""
    import time

    from cdpr_accuracy.analysis import nominal_state
    from cdpr_accuracy.model.parameters import ParameterSpace
    from cdpr_accuracy.uncertainty.walk import ExtremalWalk

    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    nom = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    walk = ExtremalWalk(space, nom).run()
    vy, vok = walk.vertex_arrays()
    late = verify.verify_extrema(space, nom.pose, vy, vok, 1e-5,
                                 Budget(max_time=5.0, since=time.perf_counter() - 10.0),
                                 nominal_y=nom.y)
    assert not late.certified
    fresh = verify.verify_extrema(space, nom.pose, vy, vok, 1e-5, Budget(max_time=5.0),
                                  nominal_y=nom.y)
    assert fresh.certified


def test_the_cover_takes_fewer_boxes_near_the_end_of_its_budget(monkeypatch):
    """The cover's calls hold at most as many boxes as the last call's pace lets end
    within the time left (``paving.paced``): with every enclosure failing, a clock
    that moves 0.1 s per box and 1.0 s left, the calls after the first hold 10 boxes;
    with plenty of time they hold up to ``ENCLOSURE_CHUNK * ENCLOSURE_THREADS``. (A
    40-parameter CoGiRo cover overran a 60 s budget by a whole call, about 4 s.)"""
    from cdpr_accuracy.analysis import nominal_state
    from cdpr_accuracy.certify.interval_residual import IntervalResidual
    from cdpr_accuracy.kinematics.residual import Residual
    from cdpr_accuracy.model.parameters import ParameterSpace

    assert paving.paced(128, 0.0, 0.5) == 128             # pace unknown: all
    assert paving.paced(128, 0.1, 100.0) == 128
    assert paving.paced(128, 0.1, 1.0) == 10
    assert paving.paced(128, 0.1, -3.0) == 1                # at least one
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    nom = nominal_state(sc.robot, sc.nominal.pose, None, sc.nominal.redundancy)
    space = ParameterSpace(sc.robot, sc.uncertainty, nom.lengths, sc.robot.young_moduli)
    pav = paving.Paving(space, Residual(sc.robot), IntervalResidual(sc.robot),
                        lambda p: np.repeat(nom.y[None], len(p), axis=0))
    clock = {"t": 0.0}
    sizes = []

    def failing(self, lo, hi, parent, reuse=None):
        sizes.append(len(lo))
        clock["t"] += 0.1 * len(lo)
        return np.full(len(lo), -1)

    class Clock:
        @staticmethod
        def perf_counter():
            return clock["t"]

    monkeypatch.setattr(paving.Paving, "enclose", failing)
    monkeypatch.setattr(paving.Paving, "effects", lambda self, lo, hi: None)
    monkeypatch.setattr(paving, "time", Clock)
    checks = itertools.count()
    roots, reason = pav.cover(lambda: "stop" if next(checks) >= 4 else "", lambda: 1.0)
    assert roots == [] and reason.startswith("stop")
    step = paving.ENCLOSURE_CHUNK * paving.ENCLOSURE_THREADS
    # the whole box, then its 2^4 halves, paced: 10 of them per call
    assert sizes == [1, 10, 10, 10]
    sizes.clear()
    checks = itertools.count()
    pav.cover(lambda: "stop" if next(checks) >= 3 else "", lambda: 1e9)
    # with time to spare: the 16 halves, then up to a full call of their quarters
    assert sizes == [1, 16, min(step, 64)]

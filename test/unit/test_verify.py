"""Step 2: certified extrema (published example, soundness, non-vertex extremum, budget)."""

from pathlib import Path

import numpy as np
import pytest
from certified_checks import assert_inside, check_certified_against_step1
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from independent_statics import branch_samples, branch_solutions

from cdpr_accuracy.analysis import analyze, analyze_scenario, nominal_state
from cdpr_accuracy.kinematics.residual import Residual
from cdpr_accuracy.model.parameters import ParameterSpace
from cdpr_accuracy.model.robot import CableSpec, RobotModel, UncertaintyModel
from cdpr_accuracy.model.scenario import Redundancy, load_scenario
from cdpr_accuracy.uncertainty.continuation import continue_batch
from cdpr_accuracy.uncertainty.verify import Budget

CONFIG = Path(__file__).resolve().parents[2] / "config"
# the published length-tolerance table (REFERENCE: truncated digits)
LENGTH_TABLE = {"x": (-0.016398, 0.016398), "z": (-0.01287, 0.01286),
                "theta": (-0.03833, 0.03833)}


def within_last_digit(value: float, text: float) -> bool:
    digits = len(repr(abs(text)).split(".")[1])
    return abs(value - text) <= 10.0 ** -digits


def sides(rep):
    return [(name, side, c) for name, obj in rep.certificates.items()
            for side, c in obj.items()]


@pytest.fixture(scope="module")
def length_report():
    return analyze_scenario(load_scenario(CONFIG / "merlet2019_planar_lengths.yaml"))


def test_published_length_case_is_certified(length_report):
    rep = length_report
    assert rep.success and rep.certified and rep.status == "ok", rep.message
    assert len(sides(rep)) == 2 * (3 + 2 * 4)
    for name, side, c in sides(rep):
        assert c.certified and c.reason == "" and c.boxes > 0, (name, side)
        # the bound is within alpha of a value proven to be attained
        assert abs(c.bound - c.best) <= rep.alpha, (name, side)
    check_certified_against_step1(rep)
    for k, name in enumerate(rep.dof_names):
        lo_txt, hi_txt = LENGTH_TABLE[name]
        assert within_last_digit(rep.lower[k], lo_txt) and within_last_digit(rep.upper[k], hi_txt)


def test_published_modulus_case_is_certified():
    rep = analyze_scenario(load_scenario(CONFIG / "merlet2019_planar.yaml"))
    assert rep.certified and rep.status == "ok", rep.message
    assert rep.continuation_certified
    check_certified_against_step1(rep)


def test_stiff_modulus_case_is_certified_to_1e_9():
    """E in [4e9, 5e9] Pa at alpha 1e-9: step 1 and all 22 sides of step 2 proven."""
    rep = analyze_scenario(load_scenario(CONFIG / "merlet2019_planar_stiff.yaml"))
    assert rep.alpha == 1e-9
    assert rep.certified and rep.status == "ok", rep.message
    assert rep.continuation_certified
    assert all(c.certified for _, _, c in sides(rep))
    check_certified_against_step1(rep)
    # the extrema are at vertices and of the order of 5e-5 m: no tolerance hides them
    assert 1e-5 < rep.upper[0] < 1e-4
    # interior moduli solved by continuation lie inside the certified intervals
    sc = load_scenario(CONFIG / "merlet2019_planar_stiff.yaml")
    _check_sound(sc.robot, sc.uncertainty, None, None, np.random.default_rng(9), samples=200,
                 rep=rep)


@pytest.mark.slow
def test_combined_modulus_and_length_case_is_certified():
    """E in [4e6, 5e6] Pa and L0 +- 0.01 m together (8 parameters, 256 codes)."""
    from cdpr_accuracy.model.scenario import parse_yaml, scenario_from_dict

    d = parse_yaml((CONFIG / "merlet2019_planar.yaml").read_text())
    d["uncertainty"]["length_tolerance"] = 0.01
    rep = analyze_scenario(scenario_from_dict(d, "combined"), max_time=600)
    assert rep.certified and rep.status == "ok", rep.message
    assert len(rep.parameter_names) == 8
    check_certified_against_step1(rep)


@pytest.mark.parametrize("alpha", [1e-15, 1e-300])
def test_an_alpha_below_the_arithmetic_is_raised_to_the_one_met(alpha):
    """Boxes closed at parameter points have bounds as wide as the arithmetic makes
    them (about 1e-12 here): the report's alpha is the accuracy really met (every
    side's bound within it of a value proven attained), with a warning."""
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    rep = analyze_scenario(sc, alpha=alpha)
    assert rep.certified and rep.status == "ok"
    assert rep.alpha > alpha and f"alpha {alpha:g} is below what the arithmetic" in rep.message
    gaps = [abs(c.bound - c.best) for c in rep.certificate_list]
    assert max(gaps) <= rep.alpha < 1e-9
    # a reachable alpha is kept as asked, without a warning
    rep = analyze_scenario(sc, alpha=1e-9)
    assert rep.alpha == 1e-9 and "arithmetic" not in rep.message


def test_too_small_budget_is_not_certified():
    # the modulus case needs a few dozen boxes (the length case is proven on its root
    # box alone, so no box budget can be too small for it)
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    rep = analyze(sc.robot, sc.uncertainty, pose=sc.nominal.pose,
                  redundancy=sc.nominal.redundancy, budget=Budget(max_boxes=2))
    assert rep.success and not rep.certified and rep.status == "not_certified"
    assert "budget exhausted" in rep.message
    open_sides = [c for _, _, c in sides(rep) if not c.certified]
    assert open_sides
    for c in open_sides:
        assert "budget exhausted" in c.reason and np.isnan(c.bound)
    # uncertified sides keep the step-1 candidates, never a claimed bound
    step1 = analyze(sc.robot, sc.uncertainty, pose=sc.nominal.pose,
                    redundancy=sc.nominal.redundancy, certify=False)
    for k, name in enumerate(rep.dof_names):
        if not rep.certificates[name]["max"].certified:
            assert rep.upper[k] == step1.upper[k]
    rep_t = analyze(sc.robot, sc.uncertainty, pose=sc.nominal.pose,
                    redundancy=sc.nominal.redundancy, budget=Budget(max_time=1e-9))
    assert not rep_t.certified and "budget exhausted" in rep_t.message


# -- soundness: random robots near the published one ----------------------------------------
def _random_case(rng):
    """A robot near the published one (anchors moved up to 3 cm, mass, modulus), a random
    nominal pose near the published one, a random parameter box, and an IK that holds off
    the symmetry axis (Fz fixed on cable_1 only: the published IK fixes both upper
    cables, which has a solution at x = 0 only)."""
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    base = sc.robot
    shift = rng.uniform(-0.03, 0.03, 8)
    mass = rng.uniform(0.9, 1.1)
    e_hi = rng.uniform(4.5e6, 6e6)
    cables = [CableSpec(c.name, c.anchor + np.array([shift[2 * i], 0.0, shift[2 * i + 1]]),
                        c.attachment, c.diameter, c.linear_density, e_hi)
              for i, c in enumerate(base.cables)]
    robot = RobotModel.build(base.name, True, base.gravity, mass, cables)
    e_frac = rng.choice([0.0, 0.002, 0.01, 0.02])
    tol = rng.choice([0.0, 2e-4, 1e-3])
    if e_frac == 0.0 and tol == 0.0:
        tol = 5e-4
    unc = UncertaintyModel(np.tile([e_hi * (1 - e_frac), e_hi], (4, 1)), np.full(4, tol))
    pose = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.25, -0.15),
                     rng.uniform(-0.03, 0.03)])
    red = Redundancy("fixed_vertical_force", ("cable_1",), (rng.uniform(-22.0, -18.0) * mass,))
    return robot, unc, pose, red


def _check_sound(robot, unc, pose, red, rng, samples=12, rep=None):
    """None when the analysis of the case does not certify (the example does not reach
    the check), else the report after checking ``samples`` independent solutions."""
    rep = rep or analyze(robot, unc, pose=pose, redundancy=red)
    if not (rep.success and rep.certified):
        return None
    err, tau_a, tau_b = branch_samples(robot, unc, rep, samples, rng)
    # the independent solutions are accurate to about 1e-12 (scaled residual 1e-10)
    assert_inside(rep, err, tau_a, tau_b, slack=1e-9)
    return rep


def _soundness_campaign(cases, samples, seed):
    rng = np.random.default_rng(seed)
    reached = 0
    for _ in range(cases):
        robot, unc, pose, red = _random_case(rng)
        if _check_sound(robot, unc, pose, red, rng, samples=samples) is not None:
            reached += 1
    # nearly every random case is certified and checked (an example that does not
    # reach the check is not a pass)
    assert reached >= 0.9 * cases, f"{reached} of {cases} examples reached the check"
    return reached


def test_soundness_random_robots_and_boxes():
    assert _soundness_campaign(cases=24, samples=12, seed=7) >= 22


@pytest.mark.slow
def test_soundness_random_robots_and_boxes_many():
    _soundness_campaign(cases=150, samples=40, seed=8)


# -- an extremum that is not at a vertex ----------------------------------------------------
@pytest.fixture(scope="module")
def interior_case():
    """Pose (0.2692, -0.2505, -0.0307) with the minimum-tension-norm IK and only L0 of
    cable_1 uncertain (+-3 cm): x has its maximum inside the range (dx/dL0 changes
    sign), as have the tensions of cable_2."""
    sc = load_scenario(CONFIG / "merlet2019_planar.yaml")
    tol = np.array([0.03, 0.0, 0.0, 0.0])
    unc = UncertaintyModel(np.tile([5e6, 5e6], (4, 1)), tol)
    pose = np.array([0.2692, -0.2505, -0.0307])
    red = Redundancy("min_tension_norm", (), (), 1.0)
    rep = analyze(sc.robot, unc, pose=pose, redundancy=red)
    return sc, unc, rep


def test_interior_extremum_found_refined_and_certified(interior_case):
    sc, unc, rep = interior_case
    assert rep.success and rep.certified, rep.message
    cert = rep.certificates["x"]["max"]
    step1_max = max(pc.error[0] for pc in rep.per_code)
    # step 1 (the two vertices) misses the maximum by more than alpha
    assert cert.bound - step1_max > 1.5 * rep.alpha
    assert rep.upper[0] == cert.bound
    # the proven maximiser lies strictly inside the range
    space = ParameterSpace(sc.robot, unc, np.array(rep.lengths), sc.robot.young_moduli)
    l0 = cert.best_point[0]
    assert space.lower[0] + 1e-3 < l0 < space.upper[0] - 1e-3
    # dense sampling of the branch: never above the bound, and within alpha of it
    res = Residual(sc.robot)
    nom = nominal_state(sc.robot, lengths=rep.lengths, pose=rep.nominal_pose)
    ps = np.linspace(space.lower, space.upper, 2001)
    cr = continue_batch(res, space, np.repeat(nom.y[None], len(ps), 0),
                        np.repeat(space.nominal_vector()[None], len(ps), 0), ps, None)
    assert cr.success.all()
    x = cr.y[:, 0] - rep.nominal_pose[0]
    assert x.max() <= cert.bound + 1e-12
    assert cert.bound - x.max() <= rep.alpha
    assert np.argmax(x) not in (0, len(ps) - 1)
    # the independent solver (no code of the library): at the proven maximiser within
    # alpha of the bound, and never above it on 40 points of the range
    pts = np.vstack([cert.best_point, np.linspace(space.lower, space.upper, 40)])
    err, tau_a, tau_b = branch_solutions(sc.robot, rep, pts)
    assert cert.bound - rep.alpha <= err[0, 0] <= cert.bound + 1e-9
    assert_inside(rep, err, tau_a, tau_b, slack=1e-9)


# -- spatial robots -------------------------------------------------------------------------
def _spatial_case(spatial_dict, e_frac, tol, pose=None):
    """The spatial test robot with the moduli of c1 and c6 and the rest length of c3
    uncertain (first-order enclosures: spatial robots have no interval Hessian yet,
    so the boxes are kept narrow)."""
    d = spatial_dict()
    e_b = [[1.0e9, 1.0e9]] * 8
    e_b[0] = e_b[5] = [1.0e9 * (1 - e_frac), 1.0e9]
    d["uncertainty"] = {"young_modulus": e_b,
                        "length_tolerance": [0.0, 0.0, tol, 0.0, 0.0, 0.0, 0.0, 0.0]}
    if pose is not None:
        d["nominal"]["pose"] = pose
    d["analysis"] = {"alpha": 1e-4, "certify": True, "max_time": 60}
    from cdpr_accuracy.model.scenario import scenario_from_dict

    return scenario_from_dict(d)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(e_frac=st.sampled_from([0.0, 1e-4, 1e-3]), tol=st.sampled_from([0.0, 1e-5, 1e-4]),
       seed=st.integers(0, 999))
def test_spatial_soundness_with_identity_orientation(spatial_dict, e_frac, tol, seed):
    if e_frac == 0.0 and tol == 0.0:
        tol = 5e-5
    sc = _spatial_case(spatial_dict, e_frac, tol)
    from cdpr_accuracy.analysis import analyze_scenario as run

    rep = run(sc)
    assert rep.success and rep.certified, rep.message
    _check_sound(sc.robot, sc.uncertainty, np.array(sc.nominal.pose), sc.nominal.redundancy,
                 np.random.default_rng(seed), samples=8, rep=rep)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rot=st.sampled_from([[0.0, 0.0, 0.02], [0.03, -0.02, 0.01], [-0.05, 0.04, -0.03]]),
       seed=st.integers(0, 999))
def test_spatial_soundness_with_rotated_nominal(spatial_dict, rot, seed):
    """A nominal orientation other than the identity (the platform frame is turned by
    it, attachments as interval boxes): every side certified, and the orientation error
    log(R R_n^T) of interior samples, solved on the original robot, inside the bounds."""
    sc = _spatial_case(spatial_dict, 1e-4, 0.0, pose=[0.0, 0.0, -0.1, *rot])
    from cdpr_accuracy.analysis import analyze_scenario as run

    rep = run(sc)
    assert rep.success and rep.certified, rep.message
    np.testing.assert_allclose(rep.nominal_pose[3:], rot, rtol=0, atol=1e-12)
    _check_sound(sc.robot, sc.uncertainty, np.array(sc.nominal.pose), sc.nominal.redundancy,
                 np.random.default_rng(seed), samples=8, rep=rep)


# -- the work items and the statistics --------------------------------------------------------
def test_work_items_select_and_concatenate_keep_rows_in_order():
    from cdpr_accuracy.uncertainty.paving import WorkItems

    items = WorkItems.build([0, 1, 2], [1, 0, 1], [np.zeros(2), np.ones(2), 2 * np.ones(2)],
                            [np.ones(2), 2 * np.ones(2), 3 * np.ones(2)], [5, -1, 7], 2)
    assert len(items) == 3 and items.parent.shape == (3, 1) and not items.reuse.any()
    picked = items.select(np.array([True, False, True]))
    assert picked.obj.tolist() == [0, 2] and picked.parent[:, 0].tolist() == [5, 7]
    both = WorkItems.concatenate([items.select(slice(2, None)), WorkItems.empty(2),
                                  items.select(slice(None, 2))])
    assert both.obj.tolist() == [2, 0, 1] and both.lo.shape == (3, 2)
    assert both.obj.dtype.kind == "i" and both.reuse.dtype == bool
    assert len(WorkItems.empty(4, links=2).parent[0:0].T) == 2


def test_verification_stats_in_the_report_json(published):
    from cdpr_accuracy.uncertainty.verify import VerificationStats

    sc, _ = published
    rep = analyze_scenario(sc)
    st_ = rep.verification_stats
    assert isinstance(st_, VerificationStats) and st_.roots >= 1
    d = rep.to_dict()["verification_stats"]
    assert list(d) == ["boxes", "enclosures", "rounds", "roots", "link_pairs", "cover_boxes",
                       "memory_mib", "peak_memory_mib", "elapsed"]
    assert 0 < d["peak_memory_mib"] < 4096 and d["memory_mib"] <= d["peak_memory_mib"]
    assert d["boxes"] == st_.boxes and d["elapsed"] == st_.elapsed
    lengths = list(VerificationStats(parameters=["l_a"]).to_dict())
    assert lengths[-1] == "parameters"
    step1 = analyze(sc.robot, sc.uncertainty, pose=sc.nominal.pose,
                    redundancy=sc.nominal.redundancy, certify=False)
    assert step1.verification_stats is None and step1.to_dict()["verification_stats"] == {}


def test_only_the_best_vertices_of_each_side_are_proven(monkeypatch):
    """Step 2 proves the few best step-1 vertices of each side by their float values
    (``start.CANDIDATES_PER_SIDE``), not every visited vertex: on the planar robot with
    rest lengths +- 10 mm, anchors, attachments and the mass (21 parameters, about
    1 900 visited codes) it proves far fewer points and reports the same certified
    bounds as when every vertex is proven; with no candidate per side, or a side whose
    candidates are not proven, it falls back to all of them, with the same bounds."""
    from cdpr_accuracy.model.scenario import parse_yaml, scenario_from_dict
    from cdpr_accuracy.uncertainty import start

    d = parse_yaml((CONFIG / "merlet2019_planar.yaml").read_text())
    d["uncertainty"].update({"young_modulus": [5.0e6, 5.0e6], "length_tolerance": 0.01,
                             "anchor_tolerance": 0.001, "attachment_tolerance": 0.001,
                             "mass": [0.9, 1.1]})
    sc = scenario_from_dict(d, "geometry and lengths")
    proven = []
    real = start._proven_candidates

    def counted(paving_, objectives, value, vertex_y, vertex_ok, pv, roots):
        proven.append(len(pv))
        return real(paving_, objectives, value, vertex_y, vertex_ok, pv, roots)

    monkeypatch.setattr(start, "_proven_candidates", counted)
    default = start.CANDIDATES_PER_SIDE
    runs = {}
    for per_side in (default, 10**6, 0):
        monkeypatch.setattr(start, "CANDIDATES_PER_SIDE", per_side)
        proven.clear()
        rep = analyze_scenario(sc)
        assert rep.certified, rep.message
        runs[per_side] = (rep, list(proven))
    # the best vertices of some side not proven: all of them are
    monkeypatch.setattr(start, "CANDIDATES_PER_SIDE", default)

    def unproven(paving_, objectives, value, vertex_y, vertex_ok, pv, roots):
        best, pts = counted(paving_, objectives, value, vertex_y, vertex_ok, pv, roots)
        if len(proven) == 1:
            best[0, 0] = -np.inf
        return best, pts

    monkeypatch.setattr(start, "_proven_candidates", unproven)
    proven.clear()
    rep = analyze_scenario(sc)
    assert rep.certified, rep.message
    runs["fallback"] = (rep, list(proven))
    few, every, none = runs[default], runs[10**6], runs[0]
    assert len(few[0].per_code) > 1000
    assert runs["fallback"][1] == [few[1][0], len(few[0].per_code)]
    # 22 sides (x, z, theta and 2 tensions of 4 cables, min and max)
    assert len(few[1]) == 1 and few[1][0] <= 2 * 22 * default
    assert every[1] == none[1] == [len(few[0].per_code)]
    for rep, _ in (every, none, runs["fallback"]):
        np.testing.assert_array_equal(rep.lower, few[0].lower)
        np.testing.assert_array_equal(rep.upper, few[0].upper)
        np.testing.assert_array_equal(rep.tensions.winch_min, few[0].tensions.winch_min)
        np.testing.assert_array_equal(rep.tensions.platform_max,
                                      few[0].tensions.platform_max)

"""Hypothesis strategies for the fuzzing of the node (test_node_fuzz.py) and the
independent direct-kinematics check of certified results.

Inputs mix valid, borderline (near-slack cables, near-singular and vertical-cable
poses, huge and tiny moduli) and invalid values (NaN, inf, negative, zero, wrong
sizes, unknown / duplicate / missing names). Strategies return plain dicts; the
test turns them into messages.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

CABLES = ['cable_1', 'cable_2', 'cable_3', 'cable_4']
NAN, INF = float('nan'), float('inf')
BAD_FLOATS = [NAN, INF, -INF, 0.0, -0.0, -1.0, -1e-300, 1e308]
BAD = st.sampled_from(BAD_FLOATS)


def _any_float():
    return st.floats(allow_nan=True, allow_infinity=True, width=64)


@st.composite
def joint_states(draw, nominal, slow_values=True):
    """A JointState as {'name', 'position', 'velocity'}: names of the example robot in
    any order, lengths near the published ones, near slack (a long cable), tiny, or
    invalid; the name list mutated now and then. ``slow_values`` allows valid lengths
    whose step 1 takes seconds (far from the nominal configuration)."""
    order = draw(st.permutations(range(4)))
    names = [CABLES[i] for i in order]
    kinds = ['near', 'near', 'near', 'slack', 'bad', 'any']
    if slow_values:
        kinds += ['far']
    pos = []
    for i in order:
        kind = draw(st.sampled_from(kinds))
        nom = float(nominal[i])
        if kind == 'near':
            v = draw(st.floats(0.98 * nom, 1.02 * nom))
        elif kind == 'slack':
            v = draw(st.floats(1.02 * nom, 1.2 * nom))
        elif kind == 'far':
            v = draw(st.floats(0.3, 3.0))
        elif kind == 'bad':
            v = draw(BAD)
        else:
            v = draw(_any_float())
            if not slow_values and math.isfinite(v) and v > 0:
                v = -v if v != 0 else -1.0          # keep the default run quick
        pos.append(v)
    mutation = draw(st.sampled_from(['none'] * 6 + ['drop', 'duplicate', 'rename', 'extra',
                                                    'short', 'empty']))
    if mutation == 'drop':
        k = draw(st.integers(0, 3))
        del names[k], pos[k]
    elif mutation == 'duplicate':
        names[draw(st.integers(1, 3))] = names[0]
    elif mutation == 'rename':
        names[draw(st.integers(0, 3))] = draw(st.sampled_from(['rope', '', 'cable_5',
                                                               'CABLE_1', 'cable_1 ']))
    elif mutation == 'extra':                   # other joints: ignored, whatever value
        names.append(draw(st.sampled_from(['cable_9', 'wrist'])))
        pos.append(draw(st.sampled_from([1.0, NAN, -2.0])))
    elif mutation == 'short':
        pos = pos[:draw(st.integers(0, 3))]
    elif mutation == 'empty':
        names, pos = [], []
    velocity = draw(st.sampled_from([[], [0.0] * len(pos), [NAN] * len(pos)]))
    return {'name': names, 'position': pos, 'velocity': velocity}


def base_parameters(robot) -> dict:
    """Fields of a RobotParameters equal to the example robot's description."""
    return dict(name='fuzz', planar=True, gravity=9.81, platform_mass=1.0,
                cable_names=list(robot.cable_names),
                anchors=[v for a in robot.anchors for v in (a[0], a[2])],
                attachments=[v for a in robot.attachments for v in (a[0], a[2])],
                diameters=[0.006], linear_densities=[0.2219], young_moduli=[5e6],
                young_modulus_lower=[4e6], young_modulus_upper=[5e6],
                length_tolerances=[], alpha=0.0)


@st.composite
def robot_parameters(draw, robot):
    """A RobotParameters field dict: the example description with 0 to 3 mutations,
    valid (huge/tiny moduli, a vertical cable, other names, tolerances) or not."""
    f = base_parameters(robot)
    for _ in range(draw(st.integers(0, 3))):
        m = draw(st.sampled_from([
            'huge_E', 'tiny_E', 'E_range', 'E_bad', 'anchor_bad', 'anchor_size',
            'mass', 'gravity', 'diameter', 'density', 'names', 'planar', 'vertical',
            'tolerance', 'alpha', 'per_cable', 'no_cables']))
        if m == 'huge_E':
            e = draw(st.floats(1e10, 1e14))
            f.update(young_moduli=[e], young_modulus_lower=[0.9 * e], young_modulus_upper=[e])
        elif m == 'tiny_E':
            e = draw(st.floats(1e-3, 1e3))
            f.update(young_moduli=[e], young_modulus_lower=[0.5 * e], young_modulus_upper=[e])
        elif m == 'E_range':
            a, b = draw(st.floats(1e5, 1e8)), draw(st.floats(1e5, 1e8))
            f.update(young_modulus_lower=[a], young_modulus_upper=[b])
        elif m == 'E_bad':
            key = draw(st.sampled_from(['young_moduli', 'young_modulus_lower',
                                        'young_modulus_upper']))
            f[key] = [draw(BAD)]
        elif m == 'anchor_bad':
            key = draw(st.sampled_from(['anchors', 'attachments']))
            arr = list(f[key])
            if arr:
                arr[draw(st.integers(0, len(arr) - 1))] = draw(_any_float())
            f[key] = arr
        elif m == 'anchor_size':
            key = draw(st.sampled_from(['anchors', 'attachments']))
            f[key] = f[key][:draw(st.integers(0, max(0, len(f[key]) - 1)))]
        elif m == 'mass':
            f['platform_mass'] = draw(st.one_of(BAD, st.floats(1e-6, 1e6)))
        elif m == 'gravity':
            f['gravity'] = draw(st.one_of(BAD, st.floats(0.1, 100.0)))
        elif m == 'diameter':
            f['diameters'] = [draw(st.one_of(BAD, st.floats(1e-6, 0.1)))]
        elif m == 'density':
            f['linear_densities'] = [draw(st.one_of(BAD, st.floats(1e-6, 10.0)))]
        elif m == 'names':
            f['cable_names'] = draw(st.sampled_from([
                ['a', 'b', 'c', 'd'], ['cable_1'] * 4, CABLES[:3], CABLES + ['cable_5'],
                ['', 'b', 'c', 'd']]))
        elif m == 'planar':
            f['planar'] = False
        elif m == 'vertical':
            # cable_2's anchor straight above its attachment at the nominal pose
            arr = list(f['anchors'])
            if len(arr) > 2 and len(f['attachments']) > 2:
                arr[2] = f['attachments'][2]
            f['anchors'] = arr
        elif m == 'tolerance':
            f['length_tolerances'] = [draw(st.one_of(BAD, st.floats(0.0, 0.05)))]
        elif m == 'alpha':
            f['alpha'] = draw(st.one_of(BAD, st.floats(1e-12, 1.0)))
        elif m == 'per_cable':
            f['diameters'] = [0.006] * draw(st.sampled_from([2, 3, 4, 5]))
        elif m == 'no_cables':
            for key in ('cable_names', 'anchors', 'attachments'):
                f[key] = []
    return f


@st.composite
def analyze_requests(draw, nominal_lengths, certify_share=0.0):
    """An AnalyzePose request field dict: lengths, a target pose (near the nominal
    one, near or at a vertical cable, out of reach), neither, or both; an optional
    uncertainty override with huge / tiny / bad moduli; odd alpha and certify values.
    At most ``certify_share`` of the requests ask for step 2."""
    f: dict = {}
    mode = draw(st.sampled_from(['lengths', 'lengths_bad', 'lengths_bad', 'pose', 'pose_bad',
                                 'pose_bad', 'vertical', 'none', 'both']))
    if mode in ('lengths', 'both'):
        f['lengths'] = [float(v) * draw(st.floats(0.99, 1.01)) for v in nominal_lengths]
        if draw(st.booleans()):
            f['cable_names'] = list(CABLES)
    if mode == 'lengths_bad':
        f['lengths'] = [draw(st.one_of(BAD, st.floats(0.5, 2.0))) for _ in
                        range(draw(st.integers(1, 5)))]
        f['cable_names'] = draw(st.sampled_from([[], list(CABLES), ['x', 'y', 'z', 'w']]))
    if mode in ('pose', 'both'):
        f['target_pose'] = [draw(st.floats(-0.02, 0.02)), draw(st.floats(-0.22, -0.18)),
                            draw(st.floats(-0.02, 0.02))]
    if mode == 'pose_bad':
        f['target_pose'] = draw(st.sampled_from([
            [0.0, 5.0, 0.0], [0.0, -0.2], [NAN, -0.2, 0.0], [0.0, -0.2, INF], [],
            [0.0, -0.2, 0.0, 0.0]]))
    if mode == 'vertical':
        f['target_pose'] = [0.75, -0.2, 0.0]     # cables 2 and 3 exactly vertical
    if draw(st.integers(0, 4)) == 0:
        f['override_uncertainty'] = True
        kind = draw(st.sampled_from(['huge', 'tiny', 'bad', 'sizes', 'range', 'tol']))
        if kind == 'huge':
            f.update(young_modulus_lower=[1e12], young_modulus_upper=[1e13])
        elif kind == 'tiny':
            f.update(young_modulus_lower=[1e2], young_modulus_upper=[1e3])
        elif kind == 'bad':
            f.update(young_modulus_lower=[draw(BAD)], young_modulus_upper=[5e6])
        elif kind == 'sizes':
            f.update(young_modulus_lower=[4e6] * 3, young_modulus_upper=[5e6] * 2)
        elif kind == 'range':
            f.update(young_modulus_lower=[6e6], young_modulus_upper=[5e6])
        else:
            f['length_tolerances'] = [draw(st.one_of(BAD, st.floats(0.0, 1e-3)))]
    f['alpha'] = draw(st.sampled_from([0.0, 0.0, 1e-5, 1e-3, -1.0, NAN, INF, 1e-300, 1e10]))
    certify = draw(st.sampled_from([0, 0, 2, 2, 3, 255]))
    if certify_share > 0 and draw(st.floats(0.0, 1.0)) < certify_share:
        certify = 1
    f['certify'] = certify
    return f


def dk_check(robot, young_bounds, tolerances, lengths, nominal_pose, lower, upper,
             tensions=None, interior=8, seed=0, eps=1e-9):
    """Independent check of a certified bound: solve the direct kinematics at every
    vertex of the box of moduli (Pa, (n, 2)) and rest-length offsets (m, +-
    ``tolerances``) when there are at most 2^6 of them (else 64 random vertices), and
    at ``interior`` random interior points; every pose error must lie in
    [lower - eps, upper + eps], every tension (when ``tensions`` = (winch_min,
    winch_max, platform_min, platform_max) is given) in its range. Returns
    (points tried, points solved, violations as text)."""
    from cdpr_accuracy.kinematics.solvers import solve_direct_kinematics

    rng = np.random.default_rng(seed)
    young_bounds = np.asarray(young_bounds, float)
    tol = np.asarray(tolerances, float)
    lengths = np.asarray(lengths, float)
    n = len(lengths)
    unc = [(young_bounds[i, 0], young_bounds[i, 1]) for i in range(n)
           if young_bounds[i, 0] < young_bounds[i, 1]]
    axes = [('E', i) for i in range(n) if young_bounds[i, 0] < young_bounds[i, 1]]
    axes += [('L', i) for i in range(n) if tol[i] > 0]
    m = len(axes)
    if m <= 6:
        codes = [[(c >> j) & 1 for j in range(m)] for c in range(2 ** m)]
        fracs = [np.array(c, float) for c in codes]
    else:
        fracs = [rng.integers(0, 2, m).astype(float) for _ in range(64)]
    fracs += [rng.uniform(0.0, 1.0, m) for _ in range(interior)]
    del unc
    tried = solved = 0
    bad = []
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    nominal_pose = np.asarray(nominal_pose, float)
    for fr in fracs:
        e = young_bounds[:, 1].copy()
        lo = lengths.copy()
        for (kind, i), t in zip(axes, fr, strict=True):
            if kind == 'E':
                e[i] = young_bounds[i, 0] + t * (young_bounds[i, 1] - young_bounds[i, 0])
            else:
                lo[i] = lengths[i] + (2 * t - 1) * tol[i]
        tried += 1
        r = solve_direct_kinematics(robot, lo, young_moduli=e, initial_pose=nominal_pose)
        if not r.success:
            continue
        solved += 1
        err = np.asarray(r.pose) - nominal_pose
        if np.any(err < lower - eps) or np.any(err > upper + eps):
            bad.append(f'pose error {err.tolist()} outside [{lower.tolist()}, '
                       f'{upper.tolist()}] at E={e.tolist()}, L0={lo.tolist()}')
        if tensions is not None:
            wmin, wmax, pmin, pmax = (np.asarray(v, float) for v in tensions)
            ta, tb = np.asarray(r.tau_a), np.asarray(r.tau_b)
            if np.any(ta < wmin - 1e-7) or np.any(ta > wmax + 1e-7) or \
                    np.any(tb < pmin - 1e-7) or np.any(tb > pmax + 1e-7):
                bad.append(f'tensions {ta.tolist()} / {tb.tolist()} outside the ranges '
                           f'at E={e.tolist()}, L0={lo.tolist()}')
    return tried, solved, bad

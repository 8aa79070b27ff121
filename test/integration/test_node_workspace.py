"""The action ``~/analyze_workspace`` of the real node over real DDS: feedback per
cell and the library's numbers, bad goals, cancel, one goal at a time, and samples
answered while a workspace runs.

The node runs config/merlet2019_planar_workspace.yaml (the published robot with an IK
that holds off the symmetric poses); the expected numbers come from the ROS-free
library (:func:`cdpr_accuracy.workspace.analyze_workspace`) in this process.
"""

import json
import math
import pathlib
import subprocess
import sys
import time

import numpy as np
import pytest
from test_node_analysis import joint_state, started

pytestmark = pytest.mark.ros

REPO = pathlib.Path(__file__).resolve().parents[2]
SCENARIO = REPO / 'config' / 'merlet2019_planar_workspace.yaml'
NODE = '/cdpr_accuracy'
ACTION = f'{NODE}/analyze_workspace'
RESULT = 240.0        # s: a few certified cells on a slow CI machine


def start(start_node, probe, *params):
    node, nut = started(start_node, probe, f'scenario_file:={SCENARIO}', *params)
    from cdpr_accuracy_msgs.action import AnalyzeWorkspace
    from rclpy.action import ActionClient

    client = ActionClient(probe.node, AnalyzeWorkspace, ACTION)
    assert client.wait_for_server(timeout_sec=30.0), node.output()
    return node, nut, client


def goal(names, lower, upper, counts, certify=1, alpha=0.0, max_time=0.0, cells=False,
         max_depth=-1):
    from cdpr_accuracy_msgs.action import AnalyzeWorkspace

    return AnalyzeWorkspace.Goal(axis_names=list(names), axis_lower=[float(v) for v in lower],
                                 axis_upper=[float(v) for v in upper],
                                 axis_count=[int(c) for c in counts], certify=certify,
                                 alpha=alpha, max_time_per_cell=max_time, cells=cells,
                                 max_depth=max_depth)


class Run:
    """One goal: its handle, the feedback received and (once done) the result."""

    def __init__(self, probe, client, g):
        self.probe, self.feedback = probe, []
        fut = client.send_goal_async(g, feedback_callback=lambda m: self.feedback.append(
            m.feedback))
        probe.wait_for(fut.done, 30.0, 'the goal response')
        self.handle = fut.result()
        self._result = self.handle.get_result_async() if self.handle.accepted else None

    def result(self, timeout=RESULT):
        self.probe.wait_for(self._result.done, timeout, 'the action result')
        res = self._result.result()
        return res.status, res.result


def test_workspace_goal_gives_feedback_per_cell_and_the_cli_numbers(start_node, probe,
                                                                      tmp_path):
    from action_msgs.msg import GoalStatus
    from cdpr_accuracy_msgs.action import AnalyzeWorkspace

    node, nut, client = start(start_node, probe)
    run = Run(probe, client, goal(['x', 'z'], [-0.1, -0.25], [0.1, -0.15], [3, 2]))
    assert run.handle.accepted
    status, res = run.result()
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message
    assert res.status == AnalyzeWorkspace.Result.STATUS_OK, res.message
    assert res.cells_total == 6 and res.cells_failed == 0 and res.cells_certified == 6
    assert list(res.dof_names) == ['x', 'z', 'theta']
    # one feedback per cell, counting up to the total
    probe.wait_for(lambda: len(run.feedback) == 6, 10.0, 'six feedback messages')
    assert [f.cells_done for f in run.feedback] == [1, 2, 3, 4, 5, 6]
    assert all(f.cells_total == 6 for f in run.feedback)
    assert run.feedback[-1].cells_certified == 6
    # the command line tool with the node's settings (alpha 1e-5, max_time 30 s) gives
    # the same numbers, bit for bit. It runs in its own process, as the node does: the
    # test process has imported codac (test/conftest.py), which changes the last bits
    # of the float solutions even after round-to-nearest is restored (measured: 1e-14
    # relative in a certified bound; both bounds are valid).
    out = tmp_path / 'ws'
    cli = subprocess.run([str(pathlib.Path(sys.executable).with_name('cdpr-accuracy')),
                          'workspace', str(SCENARIO), '--grid', 'x=-0.1:0.1:3,z=-0.25:-0.15:2',
                          '--alpha', '1e-5', '--max-time', '30', '--workers', '1',
                          '--quiet', '--output', str(out)],
                         capture_output=True, text=True, timeout=RESULT)
    assert cli.returncode == 0, cli.stderr
    lib = json.loads((out / 'workspace.json').read_text())['cells']
    assert np.array_equal(np.reshape(res.poses, (6, 3)), [c['pose'] for c in lib])
    assert list(res.lower) == [v for c in lib for v in c['lower']]
    assert list(res.upper) == [v for c in lib for v in c['upper']]
    assert list(res.certified) == [c['certified'] for c in lib]
    assert list(res.position_error) == [c['position_error'] for c in lib]
    assert list(res.orientation_error) == [c['orientation_error'] for c in lib]
    assert res.max_position_error == max(c['position_error'] for c in lib) > 0.0
    assert res.max_orientation_error == max(c['orientation_error'] for c in lib) > 0.0
    assert list(res.cell_status) == ['ok'] * 6


def test_a_cells_goal_certifies_every_pose_of_its_cells_as_the_library(start_node, probe):
    """Cells of poses over DDS: the node's result equals the library's cell by cell, with
    the cells' boxes; a cells goal the library refuses fails with its reason and the
    node keeps working."""
    from action_msgs.msg import GoalStatus
    from cdpr_accuracy_msgs.action import AnalyzeWorkspace

    from cdpr_accuracy.model.scenario import load_scenario
    from cdpr_accuracy.workspace import analyze_workspace

    node, nut, client = start(start_node, probe)
    run = Run(probe, client, goal(['x'], [0.049], [0.051], [2], cells=True, max_time=60.0))
    status, res = run.result()
    assert status == GoalStatus.STATUS_SUCCEEDED, res.message
    assert res.cells_total == 2 and res.cells_certified == 2, res.message
    lib = analyze_workspace(load_scenario(SCENARIO), 'x=0.049:0.051:2', alpha=1e-5,
                            max_time=60.0, workers=1, cells=True)
    assert np.allclose(res.lower, [v for c in lib.cells for v in c.lower], atol=1e-9, rtol=0)
    assert np.allclose(res.upper, [v for c in lib.cells for v in c.upper], atol=1e-9, rtol=0)
    assert list(res.cell_lower) == [v for c in lib.cells for v in c.cell_lower]
    assert list(res.cell_upper) == [v for c in lib.cells for v in c.cell_upper]
    assert list(res.subcells) == [1, 1] and list(res.certified) == [True, True]
    # refused: no certification
    run = Run(probe, client, goal(['x'], [0.049], [0.051], [2], certify=2, cells=True))
    status, res = run.result()
    assert status == GoalStatus.STATUS_ABORTED
    assert res.status == AnalyzeWorkspace.Result.STATUS_FAILED and 'certify' in res.message
    assert node.proc.poll() is None


@pytest.mark.parametrize('bad, text', [
    (dict(names=['q'], lower=[0], upper=[1], counts=[2]), "'q' is not a pose component"),
    (dict(names=['x'], lower=[0, 1], upper=[1], counts=[2]), 'axis_lower has 2 values'),
    (dict(names=['x'], lower=[math.nan], upper=[1], counts=[2]), 'finite lower <= upper'),
    (dict(names=['x'], lower=[0.2], upper=[0.1], counts=[2]), 'finite lower <= upper'),
    (dict(names=['x'], lower=[0], upper=[0.1], counts=[0]), 'count must be a positive'),
    (dict(names=[], lower=[], upper=[], counts=[]), 'axis_names is empty'),
    (dict(names=['x', 'x'], lower=[0, 0], upper=[1, 1], counts=[2, 2]), 'given twice'),
    (dict(names=['x', 'z'], lower=[0, 0], upper=[1, 1], counts=[200, 200]),
     'more than workspace_max_cells (10000)'),
    (dict(names=['x'], lower=[0], upper=[0.1], counts=[2], certify=7), 'certify must be'),
    (dict(names=['x'], lower=[0], upper=[0.1], counts=[2], alpha=math.inf),
     'alpha must be a finite number'),
])
def test_bad_goal_fails_with_the_reason_and_the_node_keeps_working(start_node, probe, bad,
                                                                   text):
    from action_msgs.msg import GoalStatus
    from cdpr_accuracy_msgs.action import AnalyzeWorkspace

    node, nut, client = start(start_node, probe, 'certify:=false')
    b = dict(bad)
    run = Run(probe, client, goal(b.pop('names'), b.pop('lower'), b.pop('upper'),
                                  b.pop('counts'), **b))
    assert run.handle.accepted
    status, res = run.result(30.0)
    assert status == GoalStatus.STATUS_ABORTED
    assert res.status == AnalyzeWorkspace.Result.STATUS_FAILED
    assert text in res.message, res.message
    assert res.cells_total == 0 and len(res.lower) == 0
    assert text in node.output()
    # still working: a good goal (estimates only) succeeds
    status, res = Run(probe, client, goal(['x'], [-0.05], [0.05], [2], certify=2)).result()
    assert status == GoalStatus.STATUS_SUCCEEDED and res.cells_total == 2, res.message
    assert res.cells_certified == 0 and list(res.cell_status) == ['estimate'] * 2


def test_cancel_stops_after_the_running_cell_and_one_goal_runs_at_a_time(start_node, probe):
    """While a long certified goal runs: a second goal is rejected, a sample is still
    analysed, diagnostics show the progress; then the cancel ends it with the cells
    not run marked canceled, and a new goal is accepted."""
    from action_msgs.msg import GoalStatus
    from cdpr_accuracy_msgs.action import AnalyzeWorkspace

    from cdpr_accuracy.analysis import analyze_scenario
    from cdpr_accuracy.model.scenario import load_scenario

    node, nut, client = start(start_node, probe)
    run = Run(probe, client, goal(['x', 'z'], [-0.1, -0.25], [0.1, -0.15], [20, 20]))
    assert run.handle.accepted
    probe.wait_for(lambda: len(run.feedback) >= 1, 120.0, 'the first feedback')
    second = Run(probe, client, goal(['x'], [0], [0.1], [2]))
    assert not second.handle.accepted
    probe.wait_for(lambda: 'a workspace analysis is running' in node.output(), 10.0,
                   'the rejection in the log')
    # a sample is analysed meanwhile (the samples have their own worker)
    sc = load_scenario(SCENARIO)
    lengths = analyze_scenario(sc, certify=False).lengths
    nut.lengths_pub.publish(joint_state(sc.robot.cable_names, lengths, sec=77))
    probe.wait_for(lambda: nut.results((77, 0)), 60.0, 'the sample estimate')

    def state():
        return nut.diagnostics_values() or None
    probe.wait_for(lambda: (state() or {}).get('workspace_state', '').endswith('/400 cells'),
                   10.0, 'the workspace progress in diagnostics')
    assert int(state()['workspace_rejected']) == 1
    t_cancel = time.monotonic()
    cancel = run.handle.cancel_goal_async()
    probe.wait_for(cancel.done, 30.0, 'the cancel response')
    status, res = run.result(120.0)
    assert time.monotonic() - t_cancel < 60.0
    assert status == GoalStatus.STATUS_CANCELED
    assert res.status == AnalyzeWorkspace.Result.STATUS_CANCELED
    assert res.cells_total == 400
    done = [s for s in res.cell_status if s != 'canceled']
    assert 1 <= len(done) < 400 and res.cells_failed == 400 - len(done)
    assert all(s == 'ok' for s in done)
    assert 'canceled' in res.message
    # lower/upper of canceled cells are NaN, of finished ones finite
    lower = np.reshape(res.lower, (400, 3))
    fin = np.array([s != 'canceled' for s in res.cell_status])
    assert np.all(np.isfinite(lower[fin])) and np.all(np.isnan(lower[~fin]))
    # a new goal is accepted and succeeds
    status, res = Run(probe, client, goal(['x'], [-0.05], [0.05], [2], certify=2)).result()
    assert status == GoalStatus.STATUS_SUCCEEDED and res.cells_total == 2, res.message


def test_workspace_workers_run_the_cells_in_a_process_pool(start_node, probe):
    """workspace_workers > 1: the cells run in a local process pool (forkserver, so the
    node's DDS threads are not forked) and give the numbers of the serial run."""
    from action_msgs.msg import GoalStatus

    runs = {}
    for workers in (1, 2):
        node, nut, client = start(start_node, probe, 'certify:=false',
                                  f'workspace_workers:={workers}')
        status, res = Run(probe, client, goal(['x', 'z'], [-0.1, -0.25], [0.1, -0.15],
                                              [3, 2], certify=0)).result()
        assert status == GoalStatus.STATUS_SUCCEEDED, res.message
        runs[workers] = res
        node.stop()
    assert 'process pool (2 workers)' in runs[2].message
    assert 'serial' in runs[1].message
    assert runs[1].cells_total == runs[2].cells_total == 6
    for key in ('poses', 'lower', 'upper', 'position_error', 'cell_status'):
        assert list(getattr(runs[1], key)) == list(getattr(runs[2], key)), key


def _children(pid):
    """PIDs of the direct children of ``pid`` (from /proc)."""
    out = []
    for d in pathlib.Path('/proc').iterdir():
        if d.name.isdigit():
            try:
                stat = (d / 'stat').read_text()
            except OSError:
                continue
            if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid):
    try:
        state = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_stopping_the_node_ends_its_workspace_pool(start_node, probe, sig):
    """A signal while ~/analyze_workspace runs in a process pool: the node exits 0 at
    once (as without a goal), and the pool's worker processes (children of the
    forkserver, which the node's os._exit does not reach) end within seconds instead
    of waiting for work forever."""
    import signal

    node, nut, client = start(start_node, probe, 'workspace_workers:=2')
    run = Run(probe, client, goal(['x', 'z'], [-0.1, -0.25], [0.1, -0.15], [20, 20]))
    assert run.handle.accepted
    probe.wait_for(lambda: len(run.feedback) >= 2, 120.0, 'feedback from the pool')
    tree = [c for f in _children(node.proc.pid) for c in [f] + _children(f)]
    assert len(tree) >= 3, tree                  # the forkserver and its 2 workers at least
    t0 = time.monotonic()
    assert node.stop(getattr(signal, sig)) == 0
    assert time.monotonic() - t0 < 5.0
    deadline = time.monotonic() + 10.0
    while any(_alive(p) for p in tree) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in tree if _alive(p)], 'pool processes outlived the node'


def test_message_constants_match_the_generated_interfaces():
    """The ROS-free constants of cdpr_accuracy.messages are those of the .srv/.action."""
    from cdpr_accuracy_msgs.action import AnalyzeWorkspace
    from cdpr_accuracy_msgs.srv import AnalyzePose

    from cdpr_accuracy import messages as mf

    for holder in (AnalyzePose.Request, AnalyzeWorkspace.Goal):
        assert (holder.CERTIFY_DEFAULT, holder.CERTIFY_YES, holder.CERTIFY_NO) == (
            mf.CERTIFY_DEFAULT, mf.CERTIFY_YES, mf.CERTIFY_NO)
    r = AnalyzeWorkspace.Result
    assert (r.STATUS_OK, r.STATUS_PARTIAL, r.STATUS_FAILED, r.STATUS_CANCELED) == (
        mf.WS_OK, mf.WS_PARTIAL, mf.WS_FAILED, mf.WS_CANCELED)

"""Load on the real node over real DDS (loopback, per-run domain): a burst of 1 000
samples back to back (default suite) and JointState at 100 Hz for 60 s (slow).

Checked: the queue stays bounded (latest wins: at most one sample waits), every sample
is analysed or counted as replaced (or invalid), the counts add up to what was sent,
results keep flowing, the node's memory (RSS) does not grow. The figures are printed
(-s); no timing is asserted besides liveness.
"""

import os
import time

import numpy as np
import pytest
import test_node_analysis
from test_node_analysis import START, joint_state, stamp_of
from test_node_fuzz import ESTIMATE, FAILED, Harness

pytestmark = pytest.mark.ros
library = test_node_analysis.library        # the module fixture (published lengths, report)


def rss_bytes(pid):
    """Resident set size (bytes) of a process, from /proc."""
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) * 1024
    raise AssertionError('no VmRSS')


def _queue_depths(h):
    out = []
    for m in h.probe.messages(h.diag):
        for s in m.status:
            if s.name == 'cdpr_accuracy: samples':
                out.append(int({kv.key: kv.value for kv in s.values}['queue_depth']))
    return out


def _start(start_node, probe, *params):
    node = start_node('queue_policy:=latest', 'diagnostic_updater.period:=0.2',
                      'input_queue_depth:=2000', *params)
    assert node.wait_for_output('started', START), node.output()
    return Harness(probe, node)


def _accounting(h, sent, valid, invalid, certify=False):
    h.wait_idle(len(sent), 600.0)
    d = h.diagnostics()
    analysed, replaced = int(d['samples_analysed']), int(d['samples_replaced'])
    assert int(d['samples_received']) == len(sent), d
    assert int(d['samples_invalid']) == len(invalid)
    assert int(d['worker_exceptions']) == 0
    assert analysed + replaced == len(valid), d
    h.probe.wait_for(lambda: sum(bool(h.results(s)) for s in valid) >= analysed, 30.0,
                     'the results of the analysed samples')
    final = [s for s in valid if any(m.status != ESTIMATE or not certify
                                     for m in h.results(s))]
    assert len([s for s in valid if h.results(s)]) == analysed
    assert len(final) == analysed
    for s in invalid:
        assert any(m.status == FAILED and 'cable_lengths' in m.message
                   for m in h.results(s)), s
    return analysed, replaced


def test_burst_of_1000_samples(start_node, probe, library):
    """1 000 samples back to back (every 10th invalid) while the worker computes."""
    sc, lengths, _, _ = library
    h = _start(start_node, probe, 'certify:=false')
    names = list(sc.robot.cable_names)
    rng = np.random.default_rng(3)
    sent, valid, invalid = [], [], []
    rss0 = rss_bytes(h.node.proc.pid)
    for k in range(1000):
        stamp = (400000, k)
        if k % 10 == 9:
            pos = list(lengths)
            pos[k % 4] = float('nan')
            invalid.append(stamp)
        else:
            pos = lengths * (1.0 + rng.uniform(-0.01, 0.01, 4))
            valid.append(stamp)
        h.js_pub.publish(joint_state(names, pos, *stamp))
        sent.append(stamp)
    analysed, replaced = _accounting(h, sent, valid, invalid)
    depths = _queue_depths(h)
    rss1 = rss_bytes(h.node.proc.pid)
    print(f'\nburst: sent {len(sent)} (valid {len(valid)}, invalid {len(invalid)}), analysed '
          f'{analysed}, replaced {replaced}, max queue depth {max(depths)}, RSS '
          f'{rss0 / 2**20:.1f} -> {rss1 / 2**20:.1f} MiB')
    assert max(depths) <= 1
    assert analysed >= 1 and replaced >= 1
    # the last valid sample always wins: it is analysed
    assert h.results(valid[-1])
    h.assert_alive()
    assert 'Traceback' not in h.node.output()


@pytest.mark.slow
def test_100_hz_for_60_s(start_node, probe, library):
    """Valid samples at 100 Hz for 60 s with certification on (about 1-2 s each):
    nearly all are replaced, results keep coming, memory stays flat."""
    sc, lengths, _, _ = library
    duration = float(os.environ.get('CDPR_LOAD_SECONDS', '60'))
    h = _start(start_node, probe)
    names = list(sc.robot.cable_names)
    rng = np.random.default_rng(5)
    # warm up (first analysis, imports, DDS buffers) before the reference RSS
    h.js_pub.publish(joint_state(names, lengths, 499999, 0))
    h.wait_result((499999, 0), timeout=120.0)
    h.wait_idle(1, 60.0)
    pid = h.node.proc.pid
    rss = [(0.0, rss_bytes(pid))]
    sent, valid = [(499999, 0)], [(499999, 0)]
    t0 = time.monotonic()
    k = 0
    while True:
        due = t0 + 0.01 * k
        now = time.monotonic()
        if now - t0 >= duration:
            break
        if due > now:
            time.sleep(due - now)
        stamp = (500000 + k // 1000, k % 1000)
        h.js_pub.publish(joint_state(names, lengths * (1.0 + rng.uniform(-0.01, 0.01, 4)),
                                     *stamp))
        sent.append(stamp)
        valid.append(stamp)
        k += 1
        if k % 500 == 0:
            rss.append((time.monotonic() - t0, rss_bytes(pid)))
            h.assert_alive()
    t_end = time.monotonic()
    rss.append((t_end - t0, rss_bytes(pid)))
    rate = (len(sent) - 1) / (t_end - t0)
    analysed, replaced = _accounting(h, sent, valid, [], certify=True)
    depths = _queue_depths(h)
    # results kept flowing: in every 10 s window of the load some sample got a result
    got = sorted(t for t, m in h.probe.timed(h.bounds) if stamp_of(m)[0] >= 500000)
    windows = int((t_end - t0) // 10)
    empty = [w for w in range(windows)
             if not any(t0 + 10 * w <= t < t0 + 10 * (w + 1) for t in got)]
    print(f'\nload: sent {len(sent) - 1} samples in {t_end - t0:.1f} s ({rate:.1f} Hz), '
          f'analysed {analysed - 1}, replaced {replaced}, max queue depth {max(depths)}, '
          f'results published {len(got)}, RSS start {rss[0][1] / 2**20:.1f} MiB, end '
          f'{rss[-1][1] / 2**20:.1f} MiB, max {max(r for _, r in rss) / 2**20:.1f} MiB')
    assert max(depths) <= 1
    assert not empty, f'no result in the 10 s windows {empty}'
    assert analysed >= 2 and replaced >= len(sent) // 2
    # memory flat: the end within 20 % (and 50 MiB) of the start
    assert rss[-1][1] <= 1.2 * rss[0][1] + 50 * 2**20, rss
    h.assert_alive()
    assert 'Traceback' not in h.node.output()

"""The rclpy client example of examples/ runs as written against the real node."""

import os
import pathlib
import re
import subprocess
import sys

from test_node_analysis import START

REPO = pathlib.Path(__file__).resolve().parents[2]


def test_the_client_example_gets_a_sample_result_and_a_service_answer(start_node):
    node = start_node()
    assert node.wait_for_output('started', START), node.output()
    run = subprocess.run([sys.executable, str(REPO / 'examples' / 'client.py'),
                          '--timeout', '90'], capture_output=True, text=True, timeout=300,
                         env=dict(os.environ))
    assert run.returncode == 0, run.stdout + run.stderr + node.output()[-3000:]
    out = run.stdout
    assert re.search(r'^sample: certified=True status=0', out, re.M), out
    assert re.search(r'^pose \(0, -0.2, 0\): success=True certified=True', out, re.M), out
    # the published bounds of x, in the example's output
    assert '  x      [-0.030312, +0.030312]' in out, out

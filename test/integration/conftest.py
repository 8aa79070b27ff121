"""Fixtures for integration tests that run the real node in an isolated ROS graph.

Every test here talks DDS on loopback only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
in a per-run domain (ROS_DOMAIN_ID as exported by .ci/run, else a random one).
"""

import os
import pathlib
import random
import signal
import subprocess
import sys
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
NODE_PARAMS = REPO / 'config' / 'merlet2019_planar_node.yaml'


def node_executable():
    """Path of the installed node executable: the one place tests take it from.

    tools/bootstrap.sh installs it (editable install) as <venv>/bin/cdpr_accuracy_node
    and links <venv>/lib/cdpr_accuracy/cdpr_accuracy_node, the path `ros2 run` uses.
    CDPR_ACCURACY_NODE overrides it (e.g. install/cdpr_accuracy/lib/... of colcon).
    """
    path = os.environ.get('CDPR_ACCURACY_NODE') or os.path.join(
        sys.prefix, 'lib', 'cdpr_accuracy', 'cdpr_accuracy_node')
    assert os.access(path, os.X_OK), f'node executable {path} missing: run tools/bootstrap.sh'
    return path


def pytest_collection_modifyitems(items):
    here = pathlib.Path(__file__).parent
    for item in items:
        if here in pathlib.Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.ros)


@pytest.fixture(scope='session', autouse=True)
def ros_isolation(tmp_path_factory):
    """Loopback-only discovery, a per-run domain id and a private ROS log dir."""
    discovery = os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    assert discovery == 'LOCALHOST', (
        f'ROS_AUTOMATIC_DISCOVERY_RANGE={discovery}: tests must keep DDS on loopback')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))
    assert 0 <= int(os.environ['ROS_DOMAIN_ID']) <= 101
    os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy, conflicts with the above
    os.environ['ROS_LOG_DIR'] = str(tmp_path_factory.mktemp('ros_log'))
    return int(os.environ['ROS_DOMAIN_ID'])


@pytest.fixture
def ros_context(ros_isolation):
    """An initialised rclpy context of its own, in the test domain."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_isolation)
    yield context
    rclpy.shutdown(context=context)


class NodeProcess:
    """The node running as a subprocess; output goes to `log_path`."""

    def __init__(self, args, log_path):
        self.log_path = log_path
        self._log = open(log_path, 'wb')
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT, env=dict(os.environ))

    def output(self):
        self._log.flush()
        return self.log_path.read_text(errors='replace')

    def wait_for_output(self, text, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.proc.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Send `sig`, wait, and return the exit code (kill and fail after `timeout`)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                pytest.fail(f'node ignored {sig.name} for {timeout} s:\n{self.output()}')
        return self.proc.returncode

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._log.close()


@pytest.fixture
def node_process(ros_isolation, tmp_path):
    """Start the real node via its installed console script with the example parameters."""
    node = NodeProcess(
        [node_executable(), '--ros-args', '--params-file', str(NODE_PARAMS)],
        tmp_path / 'cdpr_accuracy_node.log')
    yield node
    try:
        node.stop()
    finally:
        node.close()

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


@pytest.fixture
def start_node(ros_isolation, tmp_path):
    """Factory: start the real node with the example parameters plus `-p name:=value`
    overrides (and extra --ros-args; another installed executable of the package, e.g.
    the lifecycle node, with `executable=`); every node started is stopped at teardown."""
    started = []

    def start(*params, args=(), executable=None):
        cmd = [executable or node_executable(), '--ros-args', '--params-file',
               str(NODE_PARAMS)]
        for p in params:
            cmd += ['-p', p]
        cmd += list(args)
        node = NodeProcess(cmd, tmp_path / f'cdpr_accuracy_node_{len(started)}.log')
        started.append(node)
        return node

    yield start
    for node in started:
        try:
            node.stop()
        finally:
            node.close()


class Probe:
    """A test-side node spinning in a background thread: publishers, collected
    subscriptions and service calls towards the node under test."""

    def __init__(self, context, name='cdpr_accuracy_test_probe'):
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.received = {}
        self._lock = threading.Lock()
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop:
            try:
                self.executor.spin_once(timeout_sec=0.05)
            # context shut down at teardown: rclpy raises several types then
            # (ExternalShutdownException, RCLError, InvalidHandle...); the thread just ends
            except Exception:  # noqa: BLE001 - deliberate catch-all of the spin thread
                return

    def collect(self, msg_type, topic, depth=100):
        with self._lock:
            self.received[topic] = []

        def cb(msg):
            with self._lock:
                self.received[topic].append((time.monotonic(), msg))

        self.node.create_subscription(msg_type, topic, cb, depth)
        return topic

    def messages(self, topic):
        with self._lock:
            return [m for _, m in self.received[topic]]

    def timed(self, topic):
        with self._lock:
            return list(self.received[topic])

    def wait_for(self, predicate, timeout, what='condition'):
        value = self.poll(predicate, timeout)
        if not value:
            pytest.fail(f'timed out after {timeout} s waiting for {what}')
        return value

    @staticmethod
    def poll(predicate, timeout, period=0.02):
        """The first true value of ``predicate()`` within ``timeout`` s, else the last
        (false) one."""
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value or time.monotonic() >= deadline:
                return value
            time.sleep(period)

    def wait_for_subscribers(self, publisher, timeout=20.0):
        self.wait_for(lambda: publisher.get_subscription_count() > 0, timeout,
                      f'a subscriber on {publisher.topic_name}')

    def handshake(self, publisher, results_topic, timeout=60.0):
        """Make sure the node's best-effort ``cable_lengths`` subscription has matched
        ``publisher`` before a test sends what it counts.

        A best-effort reader drops samples until it has discovered the writer, which can
        happen after the writer has matched the reader (what ``wait_for_subscribers``
        sees). This sends JointStates without cables (rejected by the node, stamps
        ``(0, k)``) until one is answered on ``results_topic``; the samples after it
        arrive in order. Returns how many the node received (and counted as invalid).
        """
        from sensor_msgs.msg import JointState

        def stamps():
            return {(m.header.stamp.sec, m.header.stamp.nanosec)
                    for m in self.messages(results_topic)}
        deadline = time.monotonic() + timeout
        k = 0
        while time.monotonic() < deadline:
            k += 1
            msg = JointState(name=['handshake'], position=[0.0])
            msg.header.stamp.nanosec = k
            publisher.publish(msg)
            if self.poll(lambda: any(s[0] == 0 for s in stamps()), 0.1, 0.01):
                break
        first = min(s[1] for s in stamps() if s[0] == 0)
        self.wait_for(lambda: (0, k) in stamps(), timeout, 'the last handshake sample')
        answered = {s[1] for s in stamps() if s[0] == 0}
        assert answered == set(range(first, k + 1)), (first, k, sorted(answered))
        return k - first + 1

    def call(self, client, request, timeout=120.0):
        if not client.wait_for_service(timeout_sec=20.0):
            pytest.fail(f'service {client.srv_name} not available')
        future = client.call_async(request)
        self.wait_for(future.done, timeout, f'a response of {client.srv_name}')
        return future.result()

    def close(self):
        self._stop = True
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context)
    yield p
    p.close()

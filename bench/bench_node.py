"""The node through real ROS (Fast DDS on loopback, a private domain).

Measured in one run:
- baseline: the library in this process, same input (the published lengths): time to
  the step-1 estimate (``on_estimate``) and to the certified result;
- the node (started through its installed executable): latency from publishing a
  ``JointState`` to receiving its ESTIMATE and its certified result on
  ``~/pose_error_bounds`` (median and max over ``--samples`` samples, one at a time);
  ratios to the baseline;
- sustained input rate: JointState bursts at increasing rates for ``--seconds`` each;
  a rate is sustained when every sample sent is received by the node (diagnostics)
  and accounted for as analysed, replaced or still waiting/running, and estimates
  keep coming during the burst.

With ``--robot cogiro`` the node runs config/cogiro_node.yaml (CoGiRo, 8 uncertain
moduli, certified per sample in seconds) and the sustained-rate part is left out.

Usage: python bench/bench_node.py [--robot published|cogiro] [--samples N] [--seconds S]
                                  [--rates 10,50,...]
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
# robot: (node parameters, scenario, the node's max_time)
ROBOTS = {"published": ("merlet2019_planar_node.yaml", "merlet2019_planar.yaml", 30.0),
          "cogiro": ("cogiro_node.yaml", "cogiro.yaml", 120.0)}


def library_baseline(samples: int, scenario: str, max_time: float):
    from cdpr_accuracy.analysis import analyze, analyze_scenario
    from cdpr_accuracy.model.scenario import load_scenario
    from cdpr_accuracy.uncertainty.verify import Budget

    sc = load_scenario(REPO / "config" / scenario)
    lengths = np.array(analyze_scenario(sc, certify=False).lengths)
    est, res = [], []
    for _ in range(samples):
        t0 = time.perf_counter()
        seen = []
        analyze(sc.robot, sc.uncertainty, lengths=lengths, alpha=1e-5,
                budget=Budget(max_time=max_time),
                on_estimate=lambda e, seen=seen, t0=t0: seen.append(time.perf_counter() - t0))
        res.append(time.perf_counter() - t0)
        est.append(seen[0])
    return sc, lengths, est, res


class Probe:
    def __init__(self):
        import rclpy
        from cdpr_accuracy_msgs.msg import PoseErrorBounds
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        rclpy.init()
        self.node = rclpy.create_node("cdpr_accuracy_bench_probe")
        self.exec = SingleThreadedExecutor()
        self.exec.add_node(self.node)
        self.lock = threading.Lock()
        self.bounds = {}            # stamp -> [(t, status)]
        self.diag = {}
        self.n_estimates = 0
        self.node.create_subscription(PoseErrorBounds, "/cdpr_accuracy/pose_error_bounds",
                                      self._on_bounds, 1000)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.pub = self.node.create_publisher(JointState, "/cable_lengths", 1000)
        self.JointState = JointState
        self.stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.stop:
            self.exec.spin_once(timeout_sec=0.01)

    def _on_bounds(self, msg):
        t = time.perf_counter()
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        with self.lock:
            self.bounds.setdefault(key, []).append((t, msg.status))
            if msg.status == msg.ESTIMATE:
                self.n_estimates += 1

    def _on_diag(self, msg):
        # the node's four statuses (samples, service, workspace action, robot
        # description); their keys are distinct
        values = {kv.key: kv.value for st in msg.status
                  if st.name.startswith("cdpr_accuracy: ") for kv in st.values}
        if values:
            with self.lock:
                self.diag = values

    def send(self, names, lengths, sec, nanosec=0):
        msg = self.JointState(name=list(names), position=[float(v) for v in lengths])
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        self.pub.publish(msg)

    def wait(self, pred, timeout):
        deadline = time.perf_counter() + timeout
        while time.perf_counter() < deadline:
            if pred():
                return True
            time.sleep(0.001)
        return False

    def close(self):
        import rclpy

        self.stop = True
        self.thread.join(1.0)
        self.node.destroy_node()
        rclpy.shutdown()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", choices=sorted(ROBOTS), default="published")
    ap.add_argument("--samples", type=int, default=None,
                    help="samples of the latency part (default 10; cogiro 3)")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rates", default="10,50,100,200,500,1000")
    args = ap.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(102, 200) % 101 + 1))
    params, scenario, max_time = ROBOTS[args.robot]
    if args.samples is None:
        args.samples = 3 if args.robot == "cogiro" else 10
    sc, lengths, b_est, b_res = library_baseline(args.samples, scenario, max_time)
    exe = Path(sys.prefix) / "lib" / "cdpr_accuracy" / "cdpr_accuracy_node"
    log = tempfile.NamedTemporaryFile(prefix="cdpr_node_bench_", suffix=".log", delete=False)
    t_start = time.perf_counter()
    proc = subprocess.Popen([str(exe), "--ros-args", "--params-file",
                             str(REPO / "config" / params)],
                            stdout=log, stderr=subprocess.STDOUT)
    probe = Probe()
    try:
        names = list(sc.robot.cable_names)
        ok = probe.wait(lambda: probe.pub.get_subscription_count() > 0, 30)
        assert ok, f"node did not subscribe; log: {log.name}"
        probe.wait(lambda: probe.node.count_publishers("/cdpr_accuracy/pose_error_bounds"),
                   30)
        time.sleep(0.5)
        est, res, inner = [], [], []
        for k in range(args.samples + 1):               # the first one warms up
            key = (1000 + k, 0)
            t0 = time.perf_counter()
            probe.send(names, lengths, *key)
            if k == 0:
                # the subscription is best effort: samples sent before it has discovered
                # this publisher are dropped, so the warm-up sample is repeated until
                # answered (the timed ones go out after it)
                while not probe.wait(lambda key=key: key in probe.bounds, 1.0):
                    probe.send(names, lengths, *key)
            done = probe.wait(
                lambda key=key: any(s == 0 for _, s in probe.bounds.get(key, [])),
                4 * max_time)
            assert done, f"no result for {key}; log: {log.name}"
            with probe.lock:
                got = probe.bounds[key]
            if k == 0:                # cold: process start, kernels loaded, first sample
                first_result = next(t for t, s in got if s == 0) - t_start
            if k:
                est.append(next(t for t, s in got if s == 1) - t0)
                res.append(next(t for t, s in got if s == 0) - t0)
                # the worker's own compute time of this sample (diagnostics, ~1 Hz)
                probe.wait(lambda k=k: probe.diag.get("samples_analysed") == str(k + 1), 5)
                with probe.lock:
                    inner.append(float(probe.diag.get("last_result_time", "nan")))
        med = statistics.median
        print(f"\nnode latency ({args.robot}: {params}), the IK lengths, {args.samples} "
              "samples (one at a time)")
        print(f"  {'':<36} {'median':>9} {'max':>9} {'/ library':>10}")
        print(f"  {'library in-process: estimate':<36} {med(b_est) * 1e3:>7.1f}ms "
              f"{max(b_est) * 1e3:>7.1f}ms {1.0:>9.2f}x")
        print(f"  {'library in-process: certified':<36} {med(b_res) * 1e3:>7.1f}ms "
              f"{max(b_res) * 1e3:>7.1f}ms {1.0:>9.2f}x")
        print(f"  {'node: JointState -> estimate':<36} {med(est) * 1e3:>7.1f}ms "
              f"{max(est) * 1e3:>7.1f}ms {med(est) / med(b_est):>9.2f}x")
        print(f"  {'node: JointState -> certified':<36} {med(res) * 1e3:>7.1f}ms "
              f"{max(res) * 1e3:>7.1f}ms {med(res) / med(b_res):>9.2f}x")
        print(f"  {'node worker: certified compute':<36} {med(inner) * 1e3:>7.1f}ms "
              f"{max(inner) * 1e3:>7.1f}ms {med(inner) / med(b_res):>9.2f}x")
        print(f"  {'node start -> first certified result':<36} {first_result:>8.2f}s "
              f"(kernels_warmup_time {probe.diag.get('kernels_warmup_time', '?')} s)")
        if args.robot != "published":
            return
        # sustained rates
        print(f"\nsustained input rate ({args.seconds:g} s per rate)")
        print(f"  {'rate':>8} {'sent':>7} {'received':>9} {'analysed':>9} {'replaced':>9} "
              f"{'estimates':>10}  sustained")
        sec = 5000
        best = 0
        for rate in [float(r) for r in args.rates.split(",")]:
            probe.wait(lambda: probe.diag.get("worker_state") == "idle"
                       and probe.diag.get("queue_depth") == "0", 60)
            time.sleep(1.2)
            with probe.lock:
                d0 = dict(probe.diag)
                e0 = probe.n_estimates
            n = int(rate * args.seconds)
            t_start = time.perf_counter()
            for i in range(n):
                target = t_start + i / rate
                while time.perf_counter() < target:
                    pass
                probe.send(names, lengths, sec, i)
            with probe.lock:
                e_during = probe.n_estimates - e0
            probe.wait(lambda: probe.diag.get("worker_state") == "idle"
                       and probe.diag.get("queue_depth") == "0", 120)
            time.sleep(1.2)
            with probe.lock:
                d1 = dict(probe.diag)

            def delta(key, d0=d0, d1=d1):
                return int(d1.get(key, 0)) - int(d0.get(key, 0))
            received, analysed, replaced = (delta("samples_received"),
                                            delta("samples_analysed"),
                                            delta("samples_replaced"))
            good = received == n and analysed + replaced == n and e_during >= 1
            best = rate if good else best
            print(f"  {rate:>6.0f}Hz {n:>7} {received:>9} {analysed:>9} {replaced:>9} "
                  f"{e_during:>10}  {'yes' if good else 'NO'}")
            sec += 1
        print(f"  highest sustained rate measured: {best:g} Hz")
    finally:
        probe.close()
        proc.terminate()
        proc.wait(10)


if __name__ == "__main__":
    main()

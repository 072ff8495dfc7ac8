"""``benchmark e2e``: ``cmd_vel`` published -> ``goal_estimate`` received, across processes over DDS.

Starts ``recognizer_node`` as its own process (loopback discovery, its own ROS_DOMAIN_ID),
feeds it odom + scan + cmd_vel steps from this process, and times each command from just
before ``publish`` to the arrival of the estimate carrying that step's stamp (this
process's subscription callback). Prints p50/p99/max in ms. Target: p99 <= 5 ms.

    benchmark e2e [--model PATH] [--steps N] [--goals G] [--measure M] [--domain-id ID] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gr_drl_ros.nodes.process import default_signal_handling
from gr_drl_ros import paths
from gr_drl_ros.nodes.domain_ids import allocate_domain_id

def _allocate_domain(requested: int | None) -> tuple[int, Path | None]:
    """The requested domain id, or one nobody else on this machine holds (201..230)."""
    if requested is not None:
        return requested, None
    return allocate_domain_id(201, 230)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="benchmark e2e", description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None, help="checkpoint (default: the shipped model)")
    ap.add_argument("--steps", type=int, default=500, help="timed control steps")
    ap.add_argument("--goals", type=int, default=5, help="candidate goals")
    ap.add_argument("--measure", default="likelihood", help="the node's measure (default: its default)")
    ap.add_argument("--domain-id", type=int, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        model = str(paths.resolve(args.model or paths.default_model()))
    except FileNotFoundError as e:
        print(f"benchmark e2e: {e}")
        return 2
    domain, lock = _allocate_domain(args.domain_id)
    log_dir = Path(tempfile.mkdtemp(prefix="gr_drl_e2e_"))
    os.environ.update({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(domain),
                       "ROS_LOG_DIR": str(log_dir)})
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    rng = np.random.default_rng(0)
    goals = rng.uniform(-4.5, 4.5, (args.goals, 2))
    flat = "[" + ",".join(f"{v:.4f}" for v in goals.ravel()) + "]"
    ids = "[" + ",".join(f"'g{i}'" for i in range(args.goals)) + "]"
    exe = Path(sys.executable).parent / "recognizer_node"
    cmd = [str(exe), "--ros-args", "-p", f"model:={model}", "-p", f"goals:={flat}", "-p", f"goal_ids:={ids}",
           "-p", f"measure:={args.measure}", "-p", "publish_markers:=true"]
    log = open(log_dir / "recognizer_node.log", "wb")
    proc = subprocess.Popen(cmd, env=dict(os.environ), stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            preexec_fn=default_signal_handling)
    try:
        result = _measure(args, proc, domain)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
        log.close()
        if lock is not None:
            lock.unlink(missing_ok=True)
    if result is None:
        print(f"benchmark e2e: no estimates from recognizer_node (log: {log_dir / 'recognizer_node.log'})")
        return 1
    result.update({"goals": args.goals, "measure": args.measure, "model": model, "domain_id": domain})
    if args.json:
        print(json.dumps(result))
    else:
        print(f"e2e cmd_vel -> goal_estimate, {args.goals} goals, {args.measure}: p50 {result['p50_ms']:.3f} ms  "
              f"p99 {result['p99_ms']:.3f} ms  max {result['max_ms']:.3f} ms over {result['steps']} steps "
              f"(lost {result['lost']}; target p99 <= 5 ms)")
    return 0


def _measure(args, proc, domain: int):
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState, LaserScan

    from gr_drl_ros.nodes import qos
    from gr_drl_ros.nodes.conversions import sec_to_stamp, stamp_to_sec

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("e2e_benchmark", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        arrivals: dict[float, float] = {}

        def on_est(msg: JointState) -> None:
            arrivals[round(stamp_to_sec(msg.header.stamp), 6)] = time.perf_counter()

        odom_pub = node.create_publisher(Odometry, qos.ODOM, qos.RELIABLE_QOS)
        scan_pub = node.create_publisher(LaserScan, qos.SCAN, qos.SENSOR_QOS)
        cmd_pub = node.create_publisher(Twist, qos.CMD_VEL, qos.RELIABLE_QOS)
        node.create_subscription(JointState, qos.GOAL_ESTIMATE, on_est, qos.RELIABLE_QOS)
        rng = np.random.default_rng(1)
        scan = LaserScan()
        scan.header.frame_id = "base_scan"
        scan.angle_min, scan.angle_max, scan.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 179
        scan.range_min, scan.range_max = 0.1, 7.0
        odom = Odometry()
        odom.header.frame_id = "odom"
        twist = Twist()

        def spin_for(seconds: float, until=lambda: False) -> bool:
            end = time.perf_counter() + seconds
            while time.perf_counter() < end:
                ex.spin_once(timeout_sec=max(0.0, min(0.01, end - time.perf_counter())))
                if until():
                    return True
            return until()

        def step(t: float) -> float:
            sec_to_stamp(t, odom.header.stamp)
            odom.pose.pose.position.x, odom.pose.pose.position.y = float(rng.uniform(-4, 0)), float(rng.uniform(-2, 2))
            yaw = float(rng.uniform(-3, 3))
            odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            sec_to_stamp(t, scan.header.stamp)
            scan.ranges = rng.uniform(0.3, 6.9, 180).astype(np.float32).tolist()
            odom_pub.publish(odom)
            scan_pub.publish(scan)
            spin_for(0.005)  # odom and scan reach the node before the command, as in a control loop
            twist.linear.x, twist.angular.z = float(rng.uniform(0, 0.5)), float(rng.uniform(-1, 1))
            t0 = time.perf_counter()
            cmd_pub.publish(twist)
            return t0

        # discovery and warm-up: until estimates flow
        deadline = time.time() + 60
        t = 0.0
        while time.time() < deadline and proc.poll() is None:
            t += 0.1
            step(t)
            if spin_for(0.5, lambda: round(t, 6) in arrivals):
                break
        if round(t, 6) not in arrivals:
            return None
        for _ in range(20):
            t += 0.1
            step(t)
            spin_for(0.5, lambda: round(t, 6) in arrivals)
        lat, lost = [], 0
        for _ in range(args.steps):
            t += 0.1
            key = round(t, 6)
            t0 = step(t)
            if spin_for(1.0, lambda: key in arrivals):
                lat.append(arrivals[key] - t0)
            else:
                lost += 1
            spin_for(0.01)  # a little idle time between steps, as at a control rate
        ms = np.array(lat) * 1e3
        return {"benchmark": "e2e", "steps": len(lat), "lost": lost,
                "p50_ms": round(float(np.percentile(ms, 50)), 3), "p99_ms": round(float(np.percentile(ms, 99)), 3),
                "max_ms": round(float(ms.max()), 3)}
    finally:
        rclpy.try_shutdown(context=ctx)

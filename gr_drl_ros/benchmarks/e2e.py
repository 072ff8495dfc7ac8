"""``benchmark e2e``: ``cmd_vel`` published -> ``goal_estimate`` received, across processes over DDS.

Starts ``recognizer_node`` as its own process (loopback discovery, its own ROS_DOMAIN_ID),
feeds it odom + scan + cmd_vel steps from this process (the three messages of a step carry one
stamp and go out in that order), and times each command from just before ``publish`` to the
arrival of the estimate carrying that step's stamp (this process's subscription callback).

Two figures:

- latency (default): one step at a time, waiting for each estimate; p50/p99/max in ms.
  Target: p99 <= 5 ms.
- ``--load-curve``: steps published at a fixed rate (50, 100, 200, 500, 1000 Hz, each for
  ``--duration`` seconds) without waiting; per rate the fraction of estimates delivered
  (estimates received / steps sent), latency p50/p99, the node process's CPU (utime + stime
  from ``/proc/<pid>/stat`` over the rate's window, % of one core) and its RSS
  (``/proc/<pid>/status`` VmRSS) at the start and end of the rate. Target: every estimate
  delivered with p99 <= 5 ms up to 200 Hz; beyond that bounded latency and flat memory.
  The feeder is one Python thread that publishes and receives: at high rates its own delay
  is part of the figures, and ``sent_hz`` says whether it kept the rate.

``--echo`` puts :mod:`gr_drl_ros.benchmarks.echo_node` in the node's place: the same inputs and
output with no recogniser in between, so the figures are those of the ROS 2 path itself on the
machine (what a recogniser cannot go below), to set beside the node's in one run.

    benchmark e2e [--model PATH] [--steps N] [--goals G] [--measure M] [--echo] [--domain-id ID] [--json]
    benchmark e2e --load-curve [--rates 50,100,200,500,1000] [--duration S] [...] [--json]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Iterator, Optional

import numpy as np

from gr_drl_ros import paths
from gr_drl_ros.nodes.domain_ids import allocate_domain_id
from gr_drl_ros.nodes.process import default_signal_handling

#: rates (Hz) of the load curve and seconds per rate, by default
LOAD_RATES_HZ = (50, 100, 200, 500, 1000)
LOAD_DURATION_S = 5.0
#: seconds after a rate's last step for its estimates to arrive before the rest count as lost
DRAIN_S = 1.0
#: depth of this process's goal_estimate queue (the node publishes with qos.RELIABLE_QOS, depth 10):
#: deep, so that while the feeder is busy publishing, estimates wait for it instead of being
#: dropped; the losses a rate shows are then the node's and DDS's, not the feeder's backlog
FEEDER_ESTIMATE_DEPTH = 10_000
#: the step period (ns of stamp time) of the one-at-a-time latency figure: a 10 Hz control loop
LATENCY_STEP_NS = 100_000_000


def _allocate_domain(requested: int | None) -> tuple[int, Path | None]:
    """The requested domain id, or one nobody else on this machine holds (201..230)."""
    if requested is not None:
        return requested, None
    return allocate_domain_id(201, 230)


def _rates(text: str) -> tuple[float, ...]:
    """``--rates``: comma-separated positive finite numbers."""
    try:
        rates = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"rates must be comma-separated numbers, got '{text}'") from None
    if not rates or not all(math.isfinite(r) and 0 < r <= 100_000 for r in rates):
        raise argparse.ArgumentTypeError(f"every rate must be in (0, 100000] Hz, got '{text}'")
    return rates


def _duration(text: str) -> float:
    try:
        d = float(text)
    except ValueError:
        d = math.nan
    if not (math.isfinite(d) and 0 < d <= 3600):
        raise argparse.ArgumentTypeError(f"duration must be in (0, 3600] s, got '{text}'")
    return d


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got '{text}'")
    return n


def _domain_id(text: str) -> int:
    try:
        d = int(text)
    except ValueError:
        d = -1
    if not 0 <= d <= 232:
        raise argparse.ArgumentTypeError(f"must be a ROS_DOMAIN_ID in 0..232, got '{text}'")
    return d


# ---- the node process and /proc ---------------------------------------------------------------

@contextlib.contextmanager
def recognizer_process(model: str, n_goals: int, measure: str, log_path: Path,
                       echo: bool = False) -> Iterator[subprocess.Popen]:
    """``recognizer_node`` as its own process group in the current environment's domain, with
    ``n_goals`` seeded random goals (``echo``: :mod:`gr_drl_ros.benchmarks.echo_node` instead);
    stopped with SIGINT (SIGKILL after 10 s) on exit."""
    goals = np.random.default_rng(0).uniform(-4.5, 4.5, (n_goals, 2))
    flat = "[" + ",".join(f"{v:.4f}" for v in goals.ravel()) + "]"
    ids = "[" + ",".join(f"'g{i}'" for i in range(n_goals)) + "]"
    exe = Path(sys.executable).parent / "recognizer_node"
    cmd = [sys.executable, "-m", "gr_drl_ros.benchmarks.echo_node", str(n_goals)] if echo else \
        [str(exe), "--ros-args", "-p", f"model:={model}", "-p", f"goals:={flat}", "-p", f"goal_ids:={ids}",
         "-p", f"measure:={measure}", "-p", "publish_markers:=true"]
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(cmd, env=dict(os.environ), stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, preexec_fn=default_signal_handling)
        try:
            yield proc
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait(5)


def proc_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) the process has used, from ``/proc/<pid>/stat``."""
    raw = Path(f"/proc/{pid}/stat").read_text()
    fields = raw[raw.rindex(")") + 2:].split()  # the command name may hold spaces and parentheses
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (fields 14, 15)


def proc_rss_mb(pid: int) -> float:
    """Resident set size (VmRSS) of the process in MiB, from ``/proc/<pid>/status``."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise ProcessLookupError(f"no VmRSS in /proc/{pid}/status: the process has exited")


# ---- the feeder (this process's side of the graph) -----------------------------------------------

class Feeder:
    """Publishers of odom, scan and cmd_vel and a subscription to goal_estimate on their own
    rclpy context in ``domain``; ``arrivals`` maps an estimate's stamp (ns) to its arrival time
    (``time.perf_counter``). Call :meth:`close` when done."""

    def __init__(self, domain: int):
        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile
        from sensor_msgs.msg import JointState, LaserScan

        from gr_drl_ros.nodes import qos
        from gr_drl_ros.nodes.conversions import ns_to_stamp, stamp_to_ns

        self._ns_to_stamp = ns_to_stamp
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("e2e_benchmark", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.arrivals: dict[int, float] = {}

        def on_est(msg: JointState) -> None:
            self.arrivals[stamp_to_ns(msg.header.stamp)] = time.perf_counter()

        self.odom_pub = self.node.create_publisher(Odometry, qos.ODOM, qos.RELIABLE_QOS)
        self.scan_pub = self.node.create_publisher(LaserScan, qos.SCAN, qos.SENSOR_QOS)
        self.cmd_pub = self.node.create_publisher(Twist, qos.CMD_VEL, qos.RELIABLE_QOS)
        deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=FEEDER_ESTIMATE_DEPTH,
                          reliability=qos.RELIABLE_QOS.reliability, durability=qos.RELIABLE_QOS.durability)
        self.node.create_subscription(JointState, qos.GOAL_ESTIMATE, on_est, deep)
        self.rng = np.random.default_rng(1)
        self.scan = LaserScan()
        self.scan.header.frame_id = "base_scan"
        self.scan.angle_min, self.scan.angle_max, self.scan.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 179
        self.scan.range_min, self.scan.range_max = 0.1, 7.0
        self.odom = Odometry()
        self.odom.header.frame_id = "odom"
        self.twist = Twist()

    def close(self) -> None:
        import rclpy

        self.ex.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)

    def spin_for(self, seconds: float, until: Callable[[], bool] = lambda: False) -> bool:
        """Handle callbacks for up to ``seconds``, stopping early once ``until()`` holds."""
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            self.ex.spin_once(timeout_sec=max(0.0, min(0.01, end - time.perf_counter())))
            if until():
                return True
        return until()

    def step(self, stamp: int, settle_s: float = 0.0) -> float:
        """Publish one control step stamped ``stamp`` (ns): odom, scan, then (after spinning
        ``settle_s``, as a control loop computes) cmd_vel. Returns the perf_counter time just
        before the command was published."""
        rng, odom, scan, twist = self.rng, self.odom, self.scan, self.twist
        self._ns_to_stamp(stamp, odom.header.stamp)
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(rng.uniform(-4, 0)), float(rng.uniform(-2, 2))
        yaw = float(rng.uniform(-3, 3))
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        self._ns_to_stamp(stamp, scan.header.stamp)
        scan.ranges = rng.uniform(0.3, 6.9, 180).astype(np.float32).tolist()
        twist.linear.x, twist.angular.z = float(rng.uniform(0, 0.5)), float(rng.uniform(-1, 1))
        self.odom_pub.publish(odom)
        self.scan_pub.publish(scan)
        if settle_s > 0:
            self.spin_for(settle_s)
        t0 = time.perf_counter()
        self.cmd_pub.publish(twist)
        return t0


def warm_up(feeder: Feeder, proc: subprocess.Popen, stamp: int, timeout_s: float = 60.0) -> Optional[int]:
    """Discovery and warm-up: steps 0.1 s apart until estimates flow, then 20 more.

    Returns:
        the last stamp used, or None if no estimate came within ``timeout_s`` (or the node died).
    """
    deadline = time.time() + timeout_s
    while time.time() < deadline and proc.poll() is None:
        stamp += LATENCY_STEP_NS
        feeder.step(stamp, settle_s=0.005)
        key = stamp
        if feeder.spin_for(0.5, lambda: key in feeder.arrivals):
            break
    if stamp not in feeder.arrivals:
        return None
    for _ in range(20):
        stamp += LATENCY_STEP_NS
        feeder.step(stamp, settle_s=0.005)
        key = stamp
        feeder.spin_for(0.5, lambda: key in feeder.arrivals)
    return stamp


def _percentiles(lat_s: list[float]) -> dict:
    if not lat_s:
        return {"p50_ms": None, "p99_ms": None, "max_ms": None}
    ms = np.asarray(lat_s) * 1e3
    return {"p50_ms": round(float(np.percentile(ms, 50)), 3), "p99_ms": round(float(np.percentile(ms, 99)), 3),
            "max_ms": round(float(ms.max()), 3)}


def measure_latency(feeder: Feeder, stamp: int, steps: int) -> dict:
    """One step at a time (odom + scan, 5 ms, cmd_vel), each waited for (1 s at most), with
    10 ms idle between steps, as at a control rate."""
    lat, lost = [], 0
    for _ in range(steps):
        stamp += LATENCY_STEP_NS
        key = stamp
        t0 = feeder.step(stamp, settle_s=0.005)
        if feeder.spin_for(1.0, lambda: key in feeder.arrivals):
            lat.append(feeder.arrivals[key] - t0)
        else:
            lost += 1
        feeder.spin_for(0.01)
    return {"benchmark": "e2e", "steps": len(lat), "lost": lost, **_percentiles(lat)}


def measure_rate(feeder: Feeder, pid: int, stamp: int, rate_hz: float, duration_s: float) -> tuple[dict, int]:
    """Steps at ``rate_hz`` for ``duration_s`` (stamps 1/rate apart), then up to
    :data:`DRAIN_S` for the last estimates. Returns the rate's row and the last stamp used."""
    n = max(1, int(round(rate_hz * duration_s)))
    step_ns = max(1, int(round(1e9 / rate_hz)))
    period = 1.0 / rate_hz
    sent: dict[int, float] = {}
    rss0, cpu0 = proc_rss_mb(pid), proc_cpu_s(pid)
    w0 = time.perf_counter()
    due = w0
    for _ in range(n):
        while (wait := due - time.perf_counter()) > 0:
            feeder.ex.spin_once(timeout_sec=wait)
        stamp += step_ns
        sent[stamp] = feeder.step(stamp)
        feeder.ex.spin_once(timeout_sec=0.0)
        due += period
    w_sent = time.perf_counter()
    feeder.spin_for(DRAIN_S, lambda: all(k in feeder.arrivals for k in sent))
    w1 = time.perf_counter()
    cpu1, rss1 = proc_cpu_s(pid), proc_rss_mb(pid)
    lat = [feeder.arrivals[k] - t0 for k, t0 in sent.items() if k in feeder.arrivals]
    row = {"benchmark": "e2e_load", "rate_hz": rate_hz, "duration_s": duration_s, "sent": n,
           "sent_hz": round(n / max(w_sent - w0, 1e-9), 1), "delivered": len(lat),
           "delivered_fraction": round(len(lat) / n, 4), **_percentiles(lat),
           "cpu_percent": round(100.0 * (cpu1 - cpu0) / (w1 - w0), 1),
           "rss_start_mb": round(rss0, 1), "rss_end_mb": round(rss1, 1),
           "load_avg_1min": round(os.getloadavg()[0], 2)}
    return row, stamp


def _table(rows: list[dict]) -> str:
    head = ("rate Hz", "sent Hz", "delivered", "p50 ms", "p99 ms", "max ms", "CPU %", "RSS start MB", "RSS end MB",
            "load")
    cols = ("rate_hz", "sent_hz", "delivered_fraction", "p50_ms", "p99_ms", "max_ms", "cpu_percent", "rss_start_mb",
            "rss_end_mb", "load_avg_1min")
    cells = [head] + [tuple("-" if r[c] is None else f"{r[c]:g}" for c in cols) for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(head))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="benchmark e2e", description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None, help="checkpoint (default: the shipped model)")
    ap.add_argument("--steps", type=_positive_int, default=500, help="timed control steps (latency figure)")
    ap.add_argument("--goals", type=_positive_int, default=5, help="candidate goals")
    ap.add_argument("--measure", default=None,
                    help="the node's measure (default: the node's default, RecognizerConfig.measure)")
    ap.add_argument("--echo", action="store_true",
                    help="time a relay with the node's inputs and output and no recogniser (the ROS 2 path alone)")
    ap.add_argument("--load-curve", action="store_true", help="steps at fixed rates instead of one at a time")
    ap.add_argument("--rates", type=_rates, default=LOAD_RATES_HZ,
                    help=f"load curve rates in Hz, comma-separated (default {','.join(map(str, LOAD_RATES_HZ))})")
    ap.add_argument("--duration", type=_duration, default=LOAD_DURATION_S,
                    help=f"load curve seconds per rate (default {LOAD_DURATION_S:g})")
    ap.add_argument("--domain-id", type=_domain_id, default=None, help="ROS_DOMAIN_ID (default: a free one)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        model = str(paths.resolve(args.model or paths.default_model()))
    except FileNotFoundError as e:
        print(f"benchmark e2e: {e}")
        return 2
    if args.measure is None:
        from gr_drl_ros.core.recognizer import RecognizerConfig

        args.measure = RecognizerConfig().measure
    domain, lock = _allocate_domain(args.domain_id)
    log_dir = Path(tempfile.mkdtemp(prefix="gr_drl_e2e_"))
    log_path = log_dir / "recognizer_node.log"
    os.environ.update({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(domain),
                       "ROS_LOG_DIR": str(log_dir)})
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    try:
        with recognizer_process(model, args.goals, args.measure, log_path, args.echo) as proc:
            feeder = Feeder(domain)
            try:
                stamp = warm_up(feeder, proc, 0)
                if stamp is None:
                    rows = None
                elif args.load_curve:
                    rows = []
                    for rate in args.rates:
                        try:
                            row, stamp = measure_rate(feeder, proc.pid, stamp, rate, args.duration)
                        except (FileNotFoundError, ProcessLookupError):  # the node exited
                            break
                        rows.append(row)
                else:
                    rows = [measure_latency(feeder, stamp, args.steps)]
            finally:
                feeder.close()
    finally:
        if lock is not None:
            lock.unlink(missing_ok=True)
    if rows is None:
        print(f"benchmark e2e: no estimates from {'echo_node' if args.echo else 'recognizer_node'} (log: {log_path})")
        return 1
    if args.load_curve and len(rows) < len(args.rates):
        print(f"benchmark e2e: {'echo_node' if args.echo else 'recognizer_node'} exited (code {proc.returncode}) "
              f"during the load curve, after "
              f"{len(rows)} of {len(args.rates)} rates (log: {log_path})")
        return 1
    what = "echo (no recogniser)" if args.echo else args.measure
    for r in rows:
        r.update({"goals": args.goals, "measure": what, "model": None if args.echo else model, "domain_id": domain})
    if args.json:
        for r in rows:
            print(json.dumps(r))
    elif args.load_curve:
        print(f"e2e load curve, {args.goals} goals, {what}, {args.duration:g} s per rate "
              "(target: all delivered, p99 <= 5 ms up to 200 Hz; bounded latency and flat RSS beyond)")
        print(_table(rows))
    else:
        r = rows[0]
        if r["steps"] == 0:
            print(f"benchmark e2e: every timed estimate lost ({r['lost']}; log: {log_path})")
            return 1
        print(f"e2e cmd_vel -> goal_estimate, {args.goals} goals, {what}: p50 {r['p50_ms']:.3f} ms  "
              f"p99 {r['p99_ms']:.3f} ms  max {r['max_ms']:.3f} ms over {r['steps']} steps "
              f"(lost {r['lost']}; target p99 <= 5 ms)")
    return 0

"""What keeps tests (and demos) from hearing each other over DDS: domain ids handed out least
recently used first, and the fixture's teardown destroying the nodes a test left alive, so a
latched topic does not outlive its test."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from conftest import _destroy_nodes
from gr_drl_ros.nodes import domain_ids

pytestmark = pytest.mark.ros

LATCHED_LISTENER = r'''
import sys, time, rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
rclpy.init(domain_id=int(sys.argv[1]))
node = rclpy.create_node("listener")
got = []
qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
node.create_subscription(String, "latched", lambda m: got.append(m.data), qos)
t0 = time.time()
while time.time() - t0 < float(sys.argv[2]) and not got:
    rclpy.spin_once(node, timeout_sec=0.1)
print("got:", got)
'''


def test_free_domain_ids_go_least_recently_used_first(tmp_path, monkeypatch):
    monkeypatch.setattr(domain_ids, "DOMAIN_LOCK_DIR", tmp_path)
    seen = []
    for _ in range(3):  # take and give back, three times, from three ids
        i, lock = domain_ids.allocate_domain_id(10, 12)
        seen.append(i)
        lock.unlink()
    assert sorted(seen) == [10, 11, 12]  # an id given back is not handed out again while another is older
    held = [domain_ids.allocate_domain_id(10, 12) for _ in range(3)]
    assert sorted(i for i, _ in held) == [10, 11, 12]
    with pytest.raises(RuntimeError, match="no free ROS_DOMAIN_ID in 10..12"):
        domain_ids.allocate_domain_id(10, 12)


def _latched_seen(domain: int, wait_s: float) -> str:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    out = subprocess.run([sys.executable, "-c", LATCHED_LISTENER, str(domain), str(wait_s)], env=env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_teardown_ends_a_node_the_test_kept_alive(ros):
    """A node still referenced after its context is shut down keeps serving its latched message;
    after the fixture's teardown nothing in the domain answers a late subscriber."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    node = rclpy.create_node("talker", context=ros.context)
    ex = SingleThreadedExecutor(context=ros.context)
    ex.add_node(node)
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    node.create_publisher(String, "latched", qos).publish(String(data="stale"))
    assert "stale" in _latched_seen(ros.domain_id, 15.0)  # the listener does hear a live talker
    _destroy_nodes(ros.context)
    rclpy.try_shutdown(context=ros.context)
    assert "got: []" in _latched_seen(ros.domain_id, 4.0), "a destroyed node still serves its latched topic"
    assert node  # still referenced here: only the teardown ended it


BLOCKING_TEARDOWN = r'''
import sys, threading, time
import rclpy
from gr_drl_ros.nodes import process
rclpy.init(domain_id=int(sys.argv[1]))
node = rclpy.create_node("stuck")
node.destroy_node = lambda: time.sleep(3600)  # DDS teardown that never returns
threading.Timer(1.0, lambda: rclpy.try_shutdown()).start()  # an external shutdown ends the spin
t0 = time.time()
try:
    process.spin_until_shutdown(node, teardown_s=1.0)
finally:
    print(f"not reached: returned after {time.time() - t0:.1f} s", flush=True)
'''


def test_a_teardown_that_blocks_does_not_keep_the_process_alive(ros):
    """spin_until_shutdown bounds the node's clean-up: a destroy that never returns costs
    ``teardown_s``, then the process leaves with exit code 0 and says why."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    r = subprocess.run([sys.executable, "-c", BLOCKING_TEARDOWN, str(ros.domain_id)], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, (r.stdout, r.stderr)
    assert "stuck: shutting down the node's DDS entities took over 1 s" in r.stderr, r.stderr
    assert "not reached" not in r.stdout

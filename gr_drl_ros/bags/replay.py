"""``replay_bag``: publish a recorded bag's topics with their original timing.

    replay_bag BAG [--rate R] [--clock] [--clock-hz HZ] [--loop] [--topics T ...]
               [--exclude T ...] [--remap OLD:=NEW ...] [--start-offset SEC] [--delay SEC]
               [--wait-for-subscriber TOPIC ...] [--ros-args ...]

The parts of ``ros2 bag play`` this package's users need (rosbag2 itself is not available
without a ROS install). Messages go out as the CDR bytes recorded (no deserialisation), in
receive-time order, at ``t0 + (t_msg - t_bag0) / rate`` on the wall clock. Each topic's
publisher takes the QoS recorded in the bag (``offered_qos_profiles``: reliability and
durability of the recorded publishers, so ``scan`` stays best effort and
``candidate_goals`` / ``true_goal`` transient-local).

Time: with ``--clock`` the bag drives ``/clock``: its recorded ``/clock`` messages are
published (a bag from the simulator has them), or, if it has none, ``/clock`` is generated
from the bag's receive times at ``--clock-hz``. Without ``--clock`` a recorded ``/clock`` is
not published, so a replay can run beside something else that owns time. ``--loop`` starts
again at the end (time jumps back; the recogniser resets on that).

Numeric flags are checked against :data:`FLAGS` (finite, in range) before the bag is read: a
bad one is refused with one line naming the flag, the value and the allowed range (exit 2).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from typing import Optional

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from gr_drl_ros.bags import io as bag_io

from gr_drl_ros.nodes import qos
from gr_drl_ros.nodes.params import ParameterError, ParamSpec, check, exit_code_for
from gr_drl_ros.nodes.process import run_flagged_node, stop_flag_on_signals
from gr_drl_ros.bags.record import message_class, split_ros_args

CLOCK_TOPIC = qos.CLOCK

#: The numeric settings: ranges for the flags and for :class:`ReplayConfig` (field name = spec name).
FLAGS = (
    ParamSpec("rate", 1.0, "playback speed factor", lo=0.001, hi=10000.0),
    ParamSpec("clock_hz", 100.0, "rate of the generated /clock when the bag has none", lo=0.1, hi=10000.0),
    ParamSpec("start_offset", 0.0, "seconds of the bag to skip", lo=0.0, hi=1e7),
    ParamSpec("delay", 0.0, "seconds to wait after creating the publishers", lo=0.0, hi=3600.0),
    ParamSpec("wait_timeout", 30.0, "longest wait for --wait-for-subscriber, seconds", lo=0.0, hi=3600.0),
)
_FLAG = {s.name: s for s in FLAGS}
#: The deepest publisher history a bag's recorded QoS may ask for (a bag's numbers are data).
MAX_DEPTH = 10000


@dataclass(frozen=True)
class ReplayConfig:
    """What to play and how."""

    bag: str
    rate: float = 1.0  #: playback speed factor, > 0
    clock: bool = False  #: publish /clock from the bag
    clock_hz: float = 100.0  #: rate of generated /clock when the bag has none
    loop: bool = False
    topics: tuple[str, ...] = ()  #: play only these (empty: all)
    exclude: tuple[str, ...] = ()
    remap: tuple[tuple[str, str], ...] = ()  #: (old, new) topic renames
    start_offset: float = 0.0  #: seconds of the bag to skip
    delay: float = 0.0  #: seconds to wait after creating publishers (discovery)
    wait_for: tuple[str, ...] = ()  #: topics that must have a subscriber before playing
    wait_timeout: float = 30.0

    def __post_init__(self):
        """Raises :class:`ParameterError` (a ValueError) naming the flag of a bad value."""
        for spec in FLAGS:
            object.__setattr__(self, spec.name, check(spec, getattr(self, spec.name), _flag(spec.name)))


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def qos_from_bag(profiles: list[bag_io.Qos], default_depth: int = 10) -> QoSProfile:
    """The publisher QoS for a recorded topic: best effort if any recorded publisher was,
    transient-local if all were (rosbag2's adaptation); depth from the record when known."""
    if not profiles:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=default_depth,
                          reliability=ReliabilityPolicy.RELIABLE)
    best_effort = any(p.reliability == bag_io.QosReliability.BEST_EFFORT for p in profiles)
    latched = all(p.durability == bag_io.QosDurability.TRANSIENT_LOCAL for p in profiles)
    depth = max([p.depth for p in profiles if p.depth > 0], default=default_depth)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=min(max(depth, 1), MAX_DEPTH),
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def parse_remap(items) -> tuple[tuple[str, str], ...]:
    out = []
    for it in items or ():
        if ":=" not in it:
            raise ValueError(f"--remap '{it}': expected OLD:=NEW")
        old, new = it.split(":=", 1)
        if not old or not new:
            raise ValueError(f"--remap '{it}': expected OLD:=NEW")
        out.append((bag_io.normalize_topic(old), bag_io.normalize_topic(new)))
    return tuple(out)


class BagPlayer(Node):
    """Publishes a bag's messages at their recorded times (scaled by ``rate``)."""

    def __init__(self, cfg: ReplayConfig, bag: bag_io.Bag, **kwargs):
        super().__init__("replay_bag", **kwargs)
        self.cfg = cfg
        self.bag = bag
        keep = {bag_io.normalize_topic(t) for t in cfg.topics}
        drop = {bag_io.normalize_topic(t) for t in cfg.exclude}
        for t in keep:
            if t not in bag.topics:
                self.get_logger().warning(f"--topics {t}: not in the bag (has: {', '.join(bag.topics)})")
        remap = dict(cfg.remap)
        self.has_clock = CLOCK_TOPIC in bag.topics and bag.topics[CLOCK_TOPIC].count > 0
        self.pubs: dict[str, object] = {}
        self.out_name: dict[str, str] = {}
        for name, info in bag.topics.items():
            if not info.count or (keep and name not in keep and name != CLOCK_TOPIC) or name in drop:
                continue
            if name == CLOCK_TOPIC and not cfg.clock:
                continue
            try:
                cls = message_class(info.msgtype)
            except (ImportError, AttributeError, ValueError) as e:
                self.get_logger().error(f"cannot play {name}: type {info.msgtype} not importable ({e})")
                continue
            out = remap.get(name, name)
            self.pubs[name] = self.create_publisher(cls, out, qos_from_bag(info.qos))
            self.out_name[name] = out
        self.clock_pub = None
        if cfg.clock and not self.has_clock:
            from rosgraph_msgs.msg import Clock
            self._clock_cls = Clock
            self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, qos.CLOCK_QOS)
        played = ", ".join(f"{k}->{v}" if k != v else k for k, v in self.out_name.items())
        self.get_logger().info(f"playing {bag.path}: {played or 'nothing'} at rate {cfg.rate}"
                               + (" (generated /clock)" if self.clock_pub else ""))

    def _publish_clock(self, t_ns: int) -> None:
        msg = self._clock_cls()
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        self.clock_pub.publish(msg)


def play(node: BagPlayer, executor, stop: dict) -> int:
    """Play once (or in a loop); returns the number of messages published."""
    cfg, bag = node.cfg, node.bag
    start_ns = bag.start_time + int(cfg.start_offset * 1e9)
    msgs = [m for m in bag.messages(start=start_ns) if m.topic in node.pubs]
    published = 0
    clock_period_ns = int(1e9 / cfg.clock_hz)
    while True:
        wall0 = time.monotonic()
        next_clock = start_ns
        for m in msgs:
            due = wall0 + (m.timestamp - start_ns) / 1e9 / cfg.rate
            while True:
                if stop["sig"] is not None or not rclpy.ok():
                    return published
                if node.clock_pub is not None:
                    # generated /clock: the bag time that corresponds to now
                    now_bag = start_ns + int((time.monotonic() - wall0) * cfg.rate * 1e9)
                    if now_bag >= next_clock:
                        node._publish_clock(min(now_bag, m.timestamp))
                        next_clock = now_bag + clock_period_ns
                wait = due - time.monotonic()
                if wait <= 0:
                    break
                step = min(wait, 0.05)
                if node.clock_pub is not None:
                    step = min(step, clock_period_ns / 1e9 / cfg.rate)
                executor.spin_once(timeout_sec=step)
            node.pubs[m.topic].publish(m.data)
            published += 1
        if not cfg.loop:
            return published
        node.get_logger().info("end of bag; looping")
        if not msgs or msgs[-1].timestamp == start_ns:  # nothing to wait for: do not spin hot
            executor.spin_once(timeout_sec=1.0)


def parse_args(argv: list[str]) -> ReplayConfig:
    ap = argparse.ArgumentParser(prog="replay_bag", description=__doc__.split("\n\n")[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    def number(*names, spec):
        ap.add_argument(*names, type=float, default=spec.default,
                        help=f"{spec.description}: {spec.allowed()} (default {spec.default:g})")

    number("-r", "--rate", spec=_FLAG["rate"])
    ap.add_argument("--clock", action="store_true", help="publish /clock from the bag")
    number("--clock-hz", spec=_FLAG["clock_hz"])
    ap.add_argument("-l", "--loop", action="store_true", help="play again from the start at the end")
    ap.add_argument("--topics", nargs="+", default=(), help="play only these topics")
    ap.add_argument("--exclude", nargs="+", default=(), help="do not play these topics")
    ap.add_argument("--remap", nargs="+", default=(), metavar="OLD:=NEW", help="rename topics")
    number("--start-offset", spec=_FLAG["start_offset"])
    number("--delay", spec=_FLAG["delay"])
    ap.add_argument("--wait-for-subscriber", nargs="+", default=(), metavar="TOPIC",
                    help="wait until each TOPIC (output name) has a subscriber (max --wait-timeout)")
    number("--wait-timeout", spec=_FLAG["wait_timeout"])
    a = ap.parse_args(argv)
    return ReplayConfig(a.bag, a.rate, a.clock, a.clock_hz, a.loop, tuple(a.topics), tuple(a.exclude),
                        parse_remap(a.remap), a.start_offset, a.delay,
                        tuple(bag_io.normalize_topic(t) for t in a.wait_for_subscriber), a.wait_timeout)


def main(argv: Optional[list[str]] = None) -> int:
    stop = stop_flag_on_signals()  # first: a stop request at any point ends the player quietly
    cli, ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    try:
        cfg = parse_args(cli)
        bag = bag_io.open_bag(cfg.bag)
        span = (bag.end_time - bag.start_time) / 1e9
        if cfg.start_offset > span:
            raise ParameterError(f"--start-offset: got {cfg.start_offset:g}; allowed: at most the bag's "
                                 f"length, {span:.3f} s")
    except (ValueError, bag_io.BagError) as e:  # ParameterError is a ValueError
        return exit_code_for("replay_bag", e)
    for p in bag.problems:
        print(f"replay_bag: warning: {p}", file=sys.stderr)

    def replay(node, executor) -> None:
        deadline = time.monotonic() + cfg.wait_timeout
        for topic in cfg.wait_for:
            while node.count_subscribers(topic) == 0 and stop["sig"] is None:
                if time.monotonic() > deadline:
                    node.get_logger().warning(f"no subscriber on {topic} after {cfg.wait_timeout} s; playing anyway")
                    break
                executor.spin_once(timeout_sec=0.05)
        until = time.monotonic() + cfg.delay
        while time.monotonic() < until and stop["sig"] is None:
            executor.spin_once(timeout_sec=0.05)
        n = play(node, executor, stop)
        node.get_logger().info(f"published {n} messages")
        # let reliable/latched data reach late readers before the publishers go away
        until = time.monotonic() + 0.5
        while time.monotonic() < until and stop["sig"] is None:
            executor.spin_once(timeout_sec=0.05)

    return run_flagged_node("replay_bag", ros_args, stop, lambda: BagPlayer(cfg, bag), replay)


if __name__ == "__main__":
    sys.exit(main())

"""``record_bag``: record topics of a live graph into a rosbag2 bag (metadata.yaml + MCAP).

    record_bag [-o OUTPUT] [TOPIC ...] [--all] [--max-bag-size BYTES]
               [--max-bag-duration SEC] [--flush-interval SEC] [--ros-args ...]

The thin ROS side of :mod:`gr_drl_ros.bags.io`: generic subscriptions (``raw=True``, so the
CDR bytes DDS delivered go to disk untouched), each created once the topic shows up in the
graph (``get_topic_names_and_types`` is polled, so topics that appear later are picked up),
with a QoS matched to the publishers (best effort if any publisher is best effort, e.g. the
sensor-data ``scan``; transient-local if every publisher is, e.g. ``candidate_goals``).
Relative names resolve in the node's namespace (``--ros-args -r __ns:=/robot1``).

Log time is the DDS receive time (``received_timestamp``), publish time the sender's
``source_timestamp``, as rosbag2 Jazzy records them. The bag is flushed every
``flush_interval`` seconds (a complete chunk on disk and a fresh metadata.yaml), so a
SIGKILL loses at most that much. SIGINT/SIGTERM (a terminal's Ctrl-C, launch, the process
group) stop the recorder within about a second even while topics are live: it takes what
DDS has already delivered for at most :data:`DRAIN_S`, then closes the bag and exits 0.

Parameters (all read-only; the flags set their defaults) come from :data:`PARAMS`; a bad
value, as a flag or as ``--ros-args -p NAME:=VALUE``, is refused with one line naming it, the
value and the allowed range, and exit code 2.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from dataclasses import asdict, dataclass
from datetime import datetime
from importlib import import_module
from typing import Optional

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from gr_drl_ros.bags import io as bag_io

from gr_drl_ros.nodes import qos
from gr_drl_ros.nodes.params import (Flags, ParameterError, ParamSpec, check, declare, exit_code_for,
                                     rclpy_specs)
from gr_drl_ros.nodes.process import run_flagged_node, stop_flag_on_signals

#: What the demo graph publishes (design section 1): recorded when no topic is named.
DEFAULT_TOPICS = (qos.ODOM, qos.SCAN, qos.CMD_VEL, qos.CLOCK, qos.TRUE_GOAL, qos.TRUE_GOAL_NAME, qos.CANDIDATE_GOALS,
                  qos.GOAL_ESTIMATE, qos.GOAL_ESTIMATE_BEST, qos.GOAL_ESTIMATE_MARKERS, qos.COLLISION)
#: Subscription depth: deep enough that a busy executor never drops a reliable message.
RECORD_DEPTH = 1000
#: After a stop request, the longest the recorder goes on taking already-delivered messages
#: before it closes the bag (the stop then takes at most about this plus the close).
DRAIN_S = 0.4
#: A pause this long with nothing taken ends the drain early.
DRAIN_QUIET_S = 0.05
_INFINITE_NS = 9223372036854775807

#: The recorder's parameters: one table for declarations, flags and checks.
PARAMS = (
    ParamSpec("output", "", "bag directory to create (must not exist)", read_only=True, nonempty=True,
              doc_default="`rosbag2_<date>_<time>`", doc_range="a directory that does not exist"),
    ParamSpec("topics", tuple(DEFAULT_TOPICS), "topics to record; relative names resolve in the node "
              "namespace", type=list, read_only=True, doc_range="topic names; relative ones resolve in the namespace",
              doc_default=f"`{' '.join(DEFAULT_TOPICS)}`", doc="topics to record"),
    ParamSpec("all_topics", False, "record every topic that appears in the graph", read_only=True,
              doc="record every topic that appears"),
    ParamSpec("max_bag_size", 0, "split to a new .mcap file after this many bytes (0: never)",
              lo=0, hi=10**15, read_only=True, range_note="0 = no split"),
    ParamSpec("max_bag_duration", 0.0, "split to a new .mcap file after this many seconds (0: never)",
              lo=0.0, hi=1e7, read_only=True, range_note="0 = no split"),
    ParamSpec("flush_interval", 1.0, "seconds between flushes to disk (the most a SIGKILL can lose)",
              lo=0.01, hi=60.0, read_only=True),
    ParamSpec("discovery_interval", 0.2, "seconds between polls of the graph for new topics",
              lo=0.01, hi=60.0, read_only=True),
    *rclpy_specs("(log times are DDS receive times either way)"),
)
SPECS = {s.name: s for s in PARAMS}


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder's settings (all read-only parameters: they shape the bag being written)."""

    output: str  #: bag directory to create
    topics: tuple[str, ...]  #: topic names (relative names resolve in the node's namespace)
    all_topics: bool  #: record every topic that appears (except /rosout, /parameter_events)
    max_bag_size: int  #: bytes per .mcap file before a split (0: no split)
    max_bag_duration: float  #: seconds per .mcap file before a split (0: no split)
    flush_interval: float  #: seconds between flushes (at most this much is lost on SIGKILL)
    discovery_interval: float  #: seconds between graph polls for new topics


def _duration_to_bag(d) -> bag_io.QosTime:
    ns = d.nanoseconds
    if ns >= _INFINITE_NS or ns < 0:
        return bag_io.INFINITE
    return bag_io.QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def qos_to_bag(p: QoSProfile) -> bag_io.Qos:
    """An rclpy QoS profile (as the graph reports a publisher's) in the bag's QoS form."""
    def enum(cls, value, default):
        try:
            return cls[value.name]
        except (KeyError, AttributeError):
            return default
    return bag_io.Qos(
        enum(bag_io.QosHistory, p.history, bag_io.QosHistory.UNKNOWN), int(p.depth),
        enum(bag_io.QosReliability, p.reliability, bag_io.QosReliability.UNKNOWN),
        enum(bag_io.QosDurability, p.durability, bag_io.QosDurability.UNKNOWN),
        _duration_to_bag(p.deadline), _duration_to_bag(p.lifespan),
        enum(bag_io.QosLiveliness, p.liveliness, bag_io.QosLiveliness.UNKNOWN),
        _duration_to_bag(p.liveliness_lease_duration), bool(p.avoid_ros_namespace_conventions))


def subscription_qos(offered: list[QoSProfile]) -> QoSProfile:
    """The subscription QoS that receives from every publisher with the least loss.

    Reliable only if every publisher is reliable (a reliable reader does not match a
    best-effort writer); transient-local only if every publisher is (then late-joining
    latched data is received).
    """
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


_MSG_TYPE = re.compile(r"[a-z][a-z0-9_]*/msg/[A-Z][A-Za-z0-9]*")


def message_class(msgtype: str):
    """``sensor_msgs/msg/LaserScan`` -> the generated Python class.

    Raises:
        ValueError: not a message type name (a bag's type names are data: nothing else is
            imported on their say-so).
        ImportError, AttributeError: no such package or message installed.
    """
    if not isinstance(msgtype, str) or not _MSG_TYPE.fullmatch(msgtype):
        raise ValueError(f"{msgtype!r} is not a message type name (pkg/msg/Name)")
    pkg, kind, name = msgtype.split("/")
    return getattr(import_module(f"{pkg}.{kind}"), name)


class BagRecorder(Node):
    """Records the configured topics into a :class:`bag_io.BagWriter`."""

    IGNORED = ("/rosout", "/parameter_events")

    def __init__(self, defaults: RecorderConfig, **kwargs):
        super().__init__("record_bag", **kwargs)
        # the flags' values are the defaults; -p NAME:=VALUE overrides them (names = field names)
        self.cfg = RecorderConfig(**declare(self, PARAMS, asdict(defaults)))
        problem = _validate(self.cfg)
        if problem:
            raise ValueError(problem)
        self.wanted = {self.resolve_topic_name(t) for t in self.cfg.topics}
        self.writer = bag_io.BagWriter(self.cfg.output, max_bag_size=self.cfg.max_bag_size,
                                       max_bag_duration=self.cfg.max_bag_duration,
                                       custom_data={"recorder": "gr_drl_ros record_bag"})
        self._subs: dict[str, object] = {}
        self._warned: set[str] = set()
        self.get_logger().info(
            f"recording {'all topics' if self.cfg.all_topics else ', '.join(sorted(self.wanted))} "
            f"to {self.cfg.output}")
        self.create_timer(self.cfg.discovery_interval, self.discover)
        self.create_timer(self.cfg.flush_interval, self.writer.flush)
        self.discover()

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or name in self.IGNORED:
                continue
            if not (self.cfg.all_topics or name in self.wanted):
                continue
            pubs = self.get_publishers_info_by_topic(name)
            if not pubs:
                continue  # only subscribers so far: wait until someone offers data (and its QoS)
            msgtype = types[0]
            if len(types) > 1 and name not in self._warned:
                self._warned.add(name)
                self.get_logger().warning(f"topic {name} has several types {types}; recording {msgtype}")
            try:
                cls = message_class(msgtype)
                self.writer.add_topic(name, msgtype, [qos_to_bag(p.qos_profile) for p in pubs])
            except (ImportError, AttributeError, KeyError, ValueError) as e:
                if name not in self._warned:
                    self._warned.add(name)
                    self.get_logger().error(f"cannot record {name} ({msgtype}): {e}")
                continue
            sub_qos = subscription_qos([p.qos_profile for p in pubs])
            self._subs[name] = self.create_subscription(
                cls, name, lambda data, info, topic=name: self._on_message(topic, data, info),
                sub_qos, raw=True)
            self.get_logger().info(f"subscribed {name} [{msgtype}] "
                                   f"({sub_qos.reliability.name.lower()}, {sub_qos.durability.name.lower()})")

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        recv = info.get("received_timestamp") or time.time_ns()
        self.writer.write(topic, recv, data, info.get("source_timestamp") or recv)

    def close(self) -> None:
        self.writer.close()
        counts = ", ".join(f"{t.name}: {t.count}" for t in self.writer.topics.values()) or "nothing"
        self.get_logger().info(f"closed {self.cfg.output} ({self.writer.message_count} messages; {counts})")


def _validate(cfg: RecorderConfig) -> Optional[str]:
    """What no single parameter's range can say (each value was checked against :data:`PARAMS`)."""
    if not cfg.all_topics and not cfg.topics:
        return "parameter topics: empty and all_topics is false; nothing to record"
    return None


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """Split ``argv`` (without the program name) into (CLI args, ROS args).

    ROS args are the ``--ros-args ... [--]`` sections, handed to ``rclpy.init`` with the
    program name; everything else goes to argparse. Unlike ``rclpy.utilities.remove_ros_args``
    this keeps ``OLD:=NEW`` words outside ``--ros-args`` (``replay_bag --remap a:=b``) as CLI
    arguments instead of treating them as deprecated remap rules.
    """
    cli, ros, inside = [], [], False
    for a in argv:
        if a == "--ros-args":
            inside = True
            ros.append(a)
        elif inside and a == "--":
            inside = False
        elif inside:
            ros.append(a)
        else:
            cli.append(a)
    return cli, ros


def parse_args(argv: list[str]) -> RecorderConfig:
    ap = argparse.ArgumentParser(prog="record_bag", description=__doc__.split("\n\n")[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("topics", nargs="*", help=f"topics to record (default: {' '.join(DEFAULT_TOPICS)})")
    ap.add_argument("-o", "--output", default=None,
                    help="bag directory to create (default: rosbag2_<date>_<time>)")
    ap.add_argument("-a", "--all", action="store_true", help="record every topic that appears")
    flags = Flags(ap)
    numeric = ("max_bag_size", "max_bag_duration", "flush_interval", "discovery_interval")
    for name in numeric:
        flags.add(SPECS[name])
    a = ap.parse_args(argv)
    flags.check(a)
    out = a.output or datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
    return RecorderConfig(check(SPECS["output"], out, "--output"), tuple(a.topics or DEFAULT_TOPICS), a.all,
                          **{name: getattr(a, name) for name in numeric})


def drain(executor, node: BagRecorder, budget_s: float = DRAIN_S, quiet_s: float = DRAIN_QUIET_S) -> None:
    """Take messages DDS has already delivered, for at most ``budget_s``.

    Ends early once ``quiet_s`` passes with nothing taken. Bounded either way: a live graph
    (a 10 Hz odometry) never goes quiet, and a stop request must not wait for it.
    """
    deadline = time.monotonic() + budget_s
    quiet_until = time.monotonic() + quiet_s
    while rclpy.ok():
        now = time.monotonic()
        if now >= deadline or now >= quiet_until:
            return
        before = node.writer.message_count
        executor.spin_once(timeout_sec=min(quiet_s, deadline - now) / 2)
        if node.writer.message_count != before:
            quiet_until = time.monotonic() + quiet_s


def main(argv: Optional[list[str]] = None) -> int:
    # Catch SIGINT/SIGTERM into a flag first, so a stop request at any point from here on ends
    # the recorder the same way (exit 0, no traceback), then keep the context alive long
    # enough to take what DDS has already delivered, and close the bag.
    stop = stop_flag_on_signals()
    cli, ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    try:
        defaults = parse_args(cli)
    except ParameterError as e:
        return exit_code_for("record_bag", e)

    def record(node, executor) -> None:
        while stop["sig"] is None and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        drain(executor, node)

    # ParameterError is a ValueError; FileExistsError an OSError
    return run_flagged_node("record_bag", ros_args, stop, lambda: BagRecorder(defaults), record,
                            refused=(ValueError, OSError), cleanup=lambda node: node.close())


if __name__ == "__main__":
    sys.exit(main())

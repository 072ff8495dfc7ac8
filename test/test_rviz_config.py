"""rviz/gr_drl_ros.rviz: it parses (YAML), and every topic it subscribes is one a node of the
package publishes, with a display that fits the message type and QoS that matches the
publisher's (a reliable RViz subscription never hears a best-effort scan); every frame it
names is one the simulator's TF tree has. The published topics are read from the nodes'
``create_publisher`` calls, so a renamed or removed topic fails here."""

from __future__ import annotations

import ast

import yaml
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from gr_drl_ros.nodes import qos, topics
from gr_drl_ros.nodes.sim_node import SimParams
from ros_helpers import REPO

RVIZ = REPO / "rviz" / "gr_drl_ros.rviz"
NODES = sorted((REPO / "gr_drl_ros" / "nodes").glob("*_node.py"))
#: RViz display class -> the message types it shows
DISPLAY_TYPES = {
    "rviz_default_plugins/LaserScan": {"LaserScan"},
    "rviz_default_plugins/Odometry": {"Odometry"},
    "rviz_default_plugins/MarkerArray": {"MarkerArray"},
    "rviz_default_plugins/Pose": {"PoseStamped"},
    "rviz_default_plugins/PoseArray": {"PoseArray"},
}
RELIABILITY = {ReliabilityPolicy.RELIABLE: "Reliable", ReliabilityPolicy.BEST_EFFORT: "Best Effort"}
DURABILITY = {DurabilityPolicy.VOLATILE: "Volatile", DurabilityPolicy.TRANSIENT_LOCAL: "Transient Local"}


def published() -> dict[str, tuple[set[str], object]]:
    """{absolute topic: ({message types}, QoS profile)} of the nodes' ``create_publisher(T, qos.X, qos.Y)``."""
    out: dict[str, tuple[set[str], object]] = {}
    for path in NODES:
        for call in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(call, ast.Call) and getattr(call.func, "attr", "") == "create_publisher"):
                continue
            kind, name, profile = call.args[:3]
            assert isinstance(name, ast.Attribute) and isinstance(profile, ast.Attribute), ast.unparse(call)
            topic = getattr(topics, name.attr)
            types = {n.id for n in ast.walk(kind) if isinstance(n, ast.Name) and n.id[0].isupper()}
            key = topic if topic.startswith("/") else "/" + topic
            prev = out.get(key, (set(), None))[0]
            out[key] = (prev | types, getattr(qos, profile.attr))
    return out


def displays(cfg: dict) -> list[dict]:
    return cfg["Visualization Manager"]["Displays"]


def test_rviz_config_names_only_what_the_nodes_publish():
    cfg = yaml.safe_load(RVIZ.read_text())
    pub = published()
    assert {"/scan", "/odom", "/tf", "/tf_static", "/goal_estimate/markers", "/goal_estimate/best"} <= set(pub), pub
    shown = set()
    for d in displays(cfg):
        topic = d.get("Topic")
        if topic is None:
            continue
        name = topic["Value"]
        assert name in pub, f"display '{d['Name']}' subscribes {name}, which no node publishes ({sorted(pub)})"
        types, profile = pub[name]
        assert types & DISPLAY_TYPES[d["Class"]], f"{d['Class']} cannot show {name} ({types})"
        assert topic["Reliability Policy"] == RELIABILITY[profile.reliability], (name, topic)
        assert topic["Durability Policy"] == DURABILITY[profile.durability], (name, topic)
        shown.add(name)
    # what the config is for: laser, trajectory, goal markers, best goal, and the TF tree
    assert {"/scan", "/odom", "/goal_estimate/markers", "/goal_estimate/best"} <= shown, shown
    assert any(d["Class"] == "rviz_default_plugins/TF" and d["Enabled"] for d in displays(cfg))


def test_rviz_config_frames_are_the_simulators():
    cfg = yaml.safe_load(RVIZ.read_text())
    p = SimParams()
    frames = {p.odom_frame, p.base_frame, p.laser_frame}
    manager = cfg["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == p.odom_frame  # the root of the TF tree
    named = set()

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in ("Fixed Frame", "Reference Frame", "Target Frame") and isinstance(v, str):
                    named.add(v)
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(cfg)
    named.discard("<Fixed Frame>")
    assert named and named <= frames, f"frames {sorted(named - frames)} are not in the TF tree {sorted(frames)}"

"""bag_io: the rosbag2 layout we write is read back by rosbags, by the independent mcap +
mcap-ros2-support readers and by rclpy; killed, truncated, empty, corrupt bags and bags
missing topics give clear errors while what can be read is still read. No DDS here."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from gr_drl_ros.bags import io as bag_io

REPO = Path(__file__).resolve().parents[1]
SCAN_T = "sensor_msgs/msg/LaserScan"
ODOM_T = "nav_msgs/msg/Odometry"
GOALS_T = "geometry_msgs/msg/PoseArray"


def _scan_bytes(i: int) -> bytes:
    """A LaserScan serialised by rclpy (the bytes a raw subscription hands the recorder)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import LaserScan

    m = LaserScan()
    m.header.stamp.sec, m.header.frame_id = i, "base_scan"
    m.range_max, m.ranges = 7.0, [float(i % 7)] * 180
    return serialize_message(m)


_CACHE: dict = {}


def _odom_bytes(i: int) -> bytes:
    """Serialised once per i: rclpy leaves CDR padding bytes unset, so two serialisations of
    one message may differ in padding; the bag must return exactly the bytes it was given."""
    if ("odom", i) not in _CACHE:
        _CACHE[("odom", i)] = _make_odom(i)
    return _CACHE[("odom", i)]


def _make_odom(i: int) -> bytes:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    m = Odometry()
    m.header.stamp.sec, m.header.frame_id, m.child_frame_id = i, "odom", "base_link"
    m.pose.pose.position.x = 0.01 * i
    return serialize_message(m)


def _goals_bytes() -> bytes:
    from geometry_msgs.msg import Pose, PoseArray
    from rclpy.serialization import serialize_message

    m = PoseArray()
    m.header.frame_id = "map"
    for k in range(5):
        p = Pose()
        p.position.x = float(k)
        m.poses.append(p)
    return serialize_message(m)


TOPICS = {
    "/scan": (SCAN_T, [bag_io.make_qos("best_effort", depth=5)]),
    "/odom": (ODOM_T, [bag_io.make_qos()]),
    "/candidate_goals": (GOALS_T, [bag_io.make_qos(durability="transient_local", depth=1)]),
}


def _write(path: Path, n: int = 50, **kw) -> bag_io.BagWriter:
    w = bag_io.BagWriter(path, **kw)
    for name, (t, q) in TOPICS.items():
        w.add_topic(name, t, q)
    w.write("/candidate_goals", 1_000, _goals_bytes())
    for i in range(n):
        t = 1_000_000_000 + i * 100_000_000
        w.write("/odom", t, _odom_bytes(i))
        w.write("/scan", t + 1000, _scan_bytes(i))
    return w


def test_roundtrip_rosbags_mcap_rclpy(tmp_path):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader

    _write(tmp_path / "b").close()
    # our reader
    bag = bag_io.open_bag(tmp_path / "b")
    assert bag.problems == [] and not bag.truncated
    assert {k: v.count for k, v in bag.topics.items()} == {"/scan": 50, "/odom": 50, "/candidate_goals": 1}
    assert [m.data for m in bag.messages(["odom"])] == [_odom_bytes(i) for i in range(50)]
    # rosbags (the rosbag2 layout, metadata.yaml included)
    with AnyReader([tmp_path / "b"]) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        odom = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages() if c.topic == "/odom"]
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
    assert counts == {"/scan": 50, "/odom": 50, "/candidate_goals": 1}
    assert [o.header.stamp.sec for o in odom] == list(range(50))
    assert qos["/candidate_goals"][0].durability == bag_io.QosDurability.TRANSIENT_LOCAL
    assert qos["/scan"][0].reliability == bag_io.QosReliability.BEST_EFFORT
    # the independent mcap + mcap-ros2-support readers
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(bag.files[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = [(ch.topic, dm) for _, ch, _, dm in reader.iter_decoded_messages()]
    assert sum(1 for t, _ in decoded if t == "/scan") == 50
    scans = [dm for t, dm in decoded if t == "/scan"]
    assert list(scans[3].ranges) == [3.0] * 180 and scans[3].header.frame_id == "base_scan"
    goals = [dm for t, dm in decoded if t == "/candidate_goals"][0]
    assert [p.position.x for p in goals.poses] == [0.0, 1.0, 2.0, 3.0, 4.0]
    # rclpy deserialises the stored bytes
    o = deserialize_message(next(bag.messages(["/odom"])).data, Odometry)
    assert o.child_frame_id == "base_link" and o.header.stamp.sec == 0


def test_metadata_is_rosbag2_jazzy_v9(tmp_path):
    _write(tmp_path / "b", n=5).close()
    info = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    assert info["relative_file_paths"] == ["b_0.mcap"] and (tmp_path / "b" / "b_0.mcap").is_file()
    assert info["message_count"] == 11 and info["files"][0]["message_count"] == 11
    assert info["starting_time"]["nanoseconds_since_epoch"] == 1_000
    tm = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert tm["/scan"]["message_count"] == 5 and tm["/scan"]["topic_metadata"]["serialization_format"] == "cdr"
    assert tm["/scan"]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    q = tm["/candidate_goals"]["topic_metadata"]["offered_qos_profiles"][0]
    assert q["durability"] == "transient_local" and q["reliability"] == "reliable" and q["depth"] == 1
    for key in ("duration", "compression_format", "compression_mode", "custom_data"):
        assert key in info


QOS_KEYS = {"history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions"}


@pytest.mark.parametrize("name", ["static_G1", "static_G3", "dynamic_G2", "dynamic_G5"])
def test_shipped_bags_hold_what_rosbag2_mcap_storage_reads(name):
    """What rosbag2's MCAP storage plugin (Jazzy) takes from the file when `ros2 bag play`
    opens it: a schema for every channel (ros2msg, named as the type), CDR messages, each
    channel's offered_qos_profiles (a YAML list of full profiles) and topic_type_hash, and the
    bag's metadata as the "rosbag2" metadata record; all of it consistent with metadata.yaml.
    Read with the independent mcap reader. (No rosbag2 here to play them; this checks the
    layout it reads.)"""
    from mcap.reader import make_reader

    bag = Path(__file__).resolve().parents[1] / "bags" / name
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert [f["path"] for f in info["files"]] == info["relative_file_paths"]
    counts: dict = {}
    for rel in info["relative_file_paths"]:
        with open(bag / rel, "rb") as f:
            reader = make_reader(f)
            assert reader.get_header().profile == "ros2"
            summary = reader.get_summary()
            records = {m.name: m.metadata for m in reader.iter_metadata()}
        assert yaml.safe_load(records["rosbag2"]["serialized_metadata"]) == info
        for cid, ch in summary.channels.items():
            tm = topics[ch.topic]["topic_metadata"]
            schema = summary.schemas[ch.schema_id]
            assert (schema.name, schema.encoding, ch.message_encoding) == (tm["type"], "ros2msg", "cdr")
            assert schema.data  # the message definition, for readers without the types installed
            assert ch.metadata["topic_type_hash"] == tm["type_description_hash"]
            profiles = yaml.safe_load(ch.metadata["offered_qos_profiles"])
            assert profiles == tm["offered_qos_profiles"] and set(profiles[0]) == QOS_KEYS
            counts[ch.topic] = counts.get(ch.topic, 0) + summary.statistics.channel_message_counts.get(cid, 0)
    assert counts == {t: v["message_count"] for t, v in topics.items()}
    assert sum(counts.values()) == info["message_count"]


def test_type_hash_equals_rclpy(ros):
    """The RIHS01 hash we store is the one rclpy's type support announces in the graph."""
    import rclpy
    from sensor_msgs.msg import LaserScan

    _, ours = bag_io.message_definition(SCAN_T)
    node = rclpy.create_node("hash_probe", context=ros.context)
    try:
        node.create_publisher(LaserScan, "probe_scan", 1)
        infos = node.get_publishers_info_by_topic("/probe_scan")
        assert infos and str(infos[0].topic_type_hash) == ours
    finally:
        node.destroy_node()


def test_killed_writer_reads_up_to_last_flush_and_recovers(tmp_path):
    """What a SIGKILL leaves: flushed chunks, no summary/footer. Everything flushed is read."""
    from rosbags.highlevel import AnyReader

    w = _write(tmp_path / "b", n=30)
    w.flush()
    for i in range(30, 40):  # written but never flushed: lost with the process
        w.write("/odom", 5_000_000_000 + i, _odom_bytes(i))
    killed = tmp_path / "killed"
    shutil.copytree(tmp_path / "b", killed)  # the files as they are on disk now
    w.close()
    bag = bag_io.open_bag(killed)
    assert bag.truncated
    assert any("truncated" in p and "killed" in p for p in bag.problems)
    assert bag.topics["/odom"].count == 30 and bag.topics["/scan"].count == 30
    assert [m.data for m in bag.messages(["/odom"])] == [_odom_bytes(i) for i in range(30)]
    # metadata.yaml was rewritten at the flush, so even the killed bag has consistent metadata
    info = yaml.safe_load((killed / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 61
    # recovery makes a bag every reader opens
    bag_io.recover_bag(killed, tmp_path / "recovered")
    with AnyReader([tmp_path / "recovered"]) as r:
        assert {c.topic: c.msgcount for c in r.connections} == {"/scan": 30, "/odom": 30, "/candidate_goals": 1}


def test_truncated_mid_chunk_keeps_earlier_chunks(tmp_path):
    w = _write(tmp_path / "b", n=20)
    w.flush()
    for i in range(20, 40):
        w.write("/odom", 9_000_000_000 + i, _odom_bytes(i))
    w.flush()
    w.close()
    f = tmp_path / "b" / "b_0.mcap"
    data = f.read_bytes()
    # cut inside the second chunk: find its start (the second CHUNK opcode after the header)
    bag_full = bag_io.open_bag(tmp_path / "b")
    assert bag_full.topics["/odom"].count == 40
    cut = tmp_path / "cut"
    shutil.copytree(tmp_path / "b", cut)
    second = _chunk_offsets(data)[1]
    (cut / "b_0.mcap").write_bytes(data[:second + 100])
    bag = bag_io.open_bag(cut)
    assert bag.truncated and bag.topics["/odom"].count == 20
    assert any("truncated at byte" in p for p in bag.problems)


def _chunk_offsets(data: bytes) -> list[int]:
    import struct

    pos, out = 8, []
    while pos + 9 <= len(data):
        op = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if op == 0x06:
            out.append(pos)
        if op == 0x02:
            break
        pos += 9 + length
    return out


def test_corrupt_chunk_is_skipped_and_named(tmp_path):
    w = _write(tmp_path / "b", n=10)
    w.flush()
    for i in range(10, 20):
        w.write("/odom", 9_000_000_000 + i, _odom_bytes(i))
    w.flush()
    for i in range(20, 30):
        w.write("/odom", 9_900_000_000 + i, _odom_bytes(i))
    w.close()
    f = tmp_path / "b" / "b_0.mcap"
    data = bytearray(f.read_bytes())
    second = _chunk_offsets(bytes(data))[1]
    data[second + 120:second + 160] = b"\xff" * 40  # damage the second chunk's payload
    f.write_bytes(bytes(data))
    bag = bag_io.open_bag(tmp_path / "b")
    assert any("damaged record" in p and "CRC" in p for p in bag.problems)
    odom = [m.data for m in bag.messages(["/odom"])]
    assert odom[:10] == [_odom_bytes(i) for i in range(10)]
    assert odom[10:] == [_odom_bytes(i) for i in range(20, 30)]  # the chunk after it is still read


def test_empty_and_garbage_and_missing(tmp_path):
    # a bag with topics but no messages
    w = bag_io.BagWriter(tmp_path / "empty")
    w.add_topic("/odom", ODOM_T, [])
    w.close()
    with pytest.raises(bag_io.EmptyBagError, match="holds no messages"):
        bag_io.open_bag(tmp_path / "empty")
    # a zero-byte mcap
    (tmp_path / "zero").mkdir()
    (tmp_path / "zero" / "zero_0.mcap").write_bytes(b"")
    with pytest.raises(bag_io.EmptyBagError, match="empty file"):
        bag_io.open_bag(tmp_path / "zero")
    # not MCAP at all
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk_0.mcap").write_bytes(np.random.default_rng(0).bytes(4000))
    with pytest.raises(bag_io.CorruptBagError, match="not an MCAP file"):
        bag_io.open_bag(tmp_path / "junk")
    # no such bag / a directory without mcap files
    with pytest.raises(bag_io.BagNotFoundError, match="does not exist"):
        bag_io.open_bag(tmp_path / "nope")
    (tmp_path / "dir").mkdir()
    with pytest.raises(bag_io.BagNotFoundError, match="no .mcap file"):
        bag_io.open_bag(tmp_path / "dir")


def test_missing_required_topics_named_and_rest_readable(tmp_path):
    _write(tmp_path / "b", n=3).close()
    bag = bag_io.open_bag(tmp_path / "b")
    with pytest.raises(bag_io.MissingTopicsError) as e:
        bag.require(["odom", "cmd_vel", "true_goal"])
    assert e.value.missing == ["/cmd_vel", "/true_goal"]
    assert "/cmd_vel" in str(e.value) and "/odom (3)" in str(e.value)
    assert e.value.bag.topics["/odom"].count == 3


def test_missing_metadata_still_reads(tmp_path):
    _write(tmp_path / "b", n=4).close()
    (tmp_path / "b" / "metadata.yaml").unlink()
    bag = bag_io.open_bag(tmp_path / "b")
    assert bag.topics["/odom"].count == 4
    assert any("metadata.yaml: missing" in p for p in bag.problems)


def test_split_by_size_and_duration(tmp_path):
    from rosbags.highlevel import AnyReader

    w = _write(tmp_path / "s", n=200, max_bag_size=40_000, chunk_size=8_000)
    w.close()
    info = yaml.safe_load((tmp_path / "s" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(info["relative_file_paths"]) >= 3
    assert sum(f["message_count"] for f in info["files"]) == 401
    with AnyReader([tmp_path / "s"]) as r:
        assert sum(c.msgcount for c in r.connections if c.topic == "/odom") == 200
    bag = bag_io.open_bag(tmp_path / "s")
    assert [m.data for m in bag.messages(["/odom"])] == [_odom_bytes(i) for i in range(200)]
    w = _write(tmp_path / "d", n=50, max_bag_duration=1.0)  # 5 s of messages
    w.close()
    info = yaml.safe_load((tmp_path / "d" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(info["files"]) >= 5


def test_writer_refuses_bad_input(tmp_path):
    w = bag_io.BagWriter(tmp_path / "b")
    w.add_topic("/odom", ODOM_T)
    with pytest.raises(ValueError, match="already recorded as nav_msgs/msg/Odometry"):
        w.add_topic("/odom", SCAN_T)
    with pytest.raises(KeyError, match="not declared"):
        w.write("/nope", 1, b"")
    with pytest.raises(KeyError, match="no_such_pkg/msg/Thing"):
        w.add_topic("/x", "no_such_pkg/msg/Thing")
    w.close()
    with pytest.raises(FileExistsError, match="exists already"):
        bag_io.BagWriter(tmp_path / "b")


def test_core_imports_without_rclpy(tmp_path):
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "from gr_drl_ros.bags import io as bag_io\n"
            f"w = bag_io.BagWriter({str(tmp_path / 'p')!r}); w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')\n"
            "from rosbags.typesys.stores.ros2_jazzy import rosgraph_msgs__msg__Clock as C, builtin_interfaces__msg__Time as T\n"
            "w.write('/clock', 5, bag_io.serialize(C(T(1, 2)), 'rosgraph_msgs/msg/Clock')); w.close()\n"
            "b = bag_io.open_bag(w.path); m = next(b.messages())\n"
            "print(bag_io.deserialize(m.data, m.msgtype).clock.nanosec)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "2"


def test_cli_info_and_recover(tmp_path, capsys):
    w = _write(tmp_path / "b", n=12)
    w.flush()
    shutil.copytree(tmp_path / "b", tmp_path / "killed")
    w.close()
    assert bag_io.main(["info", str(tmp_path / "killed")]) == 0
    out = capsys.readouterr().out
    assert "/odom" in out and "problem:" in out and "truncated" in out
    assert bag_io.main(["recover", str(tmp_path / "killed"), str(tmp_path / "fixed")]) == 0
    assert "recovered 25 messages" in capsys.readouterr().out
    fixed = bag_io.open_bag(tmp_path / "fixed")
    assert fixed.problems == [] and fixed.topics["/odom"].count == 12
    assert bag_io.main(["info", str(tmp_path / "nope")]) == 2
    assert "does not exist" in capsys.readouterr().err


def _with_metadata(tmp_path: Path, edit) -> Path:
    """A sound 4-message bag whose metadata.yaml is then changed by ``edit(info)``."""
    path = tmp_path / "m"
    _write(path, n=4).close()
    mp = path / "metadata.yaml"
    doc = yaml.safe_load(mp.read_text())
    edit(doc["rosbag2_bagfile_information"])
    mp.write_text(yaml.safe_dump(doc))
    return path


def _set(key, value):
    def edit(info):
        info[key] = value
    return edit


def _set_topic(key, value):
    def edit(info):
        info["topics_with_message_count"][0]["topic_metadata"][key] = value
    return edit


@pytest.mark.parametrize("edit,field", [
    (_set("relative_file_paths", 5), "relative_file_paths"),
    (_set("relative_file_paths", [7, None]), "relative_file_paths[0]"),
    (_set("relative_file_paths", ["../../outside.mcap"]), "relative_file_paths[0]"),
    (_set("topics_with_message_count", 3), "topics_with_message_count"),
    (_set("topics_with_message_count", ["odom"]), "topics_with_message_count[0].topic_metadata"),
    (_set_topic("name", 12), "topics_with_message_count[0].topic_metadata.name"),
    (_set_topic("type", ["x"]), "topics_with_message_count[0].topic_metadata.type"),
    (lambda info: info["topics_with_message_count"][1].update(message_count="many"),
     "topics_with_message_count[1].message_count"),
    (_set("storage_identifier", {"a": 1}), "storage_identifier"),
    (_set("message_count", -3), "message_count"),
])
def test_metadata_fields_of_the_wrong_type_are_named_and_the_messages_still_read(tmp_path, edit, field):
    path = _with_metadata(tmp_path, edit)
    bag = bag_io.open_bag(path)  # no exception: the MCAP file holds the messages
    assert bag.topics["/odom"].count == 4 and bag.message_count == 9
    named = [p for p in bag.problems if f"field '{field}'" in p]
    assert named and str(path / "metadata.yaml") in named[0], bag.problems
    assert "\n" not in bag.summary().splitlines()[0]  # summary copes with what was kept


def test_metadata_not_a_mapping_is_named(tmp_path):
    path = tmp_path / "m"
    _write(path, n=2).close()
    (path / "metadata.yaml").write_text("rosbag2_bagfile_information: [1, 2]\n")
    bag = bag_io.open_bag(path)
    assert any("field 'rosbag2_bagfile_information'" in p for p in bag.problems) and bag.message_count == 5


def test_a_directory_where_a_file_is_expected(tmp_path):
    # metadata.yaml is a directory: the .mcap file is read directly
    path = tmp_path / "a"
    _write(path, n=3).close()
    (path / "metadata.yaml").unlink()
    (path / "metadata.yaml").mkdir()
    bag = bag_io.open_bag(path)
    assert bag.message_count == 7 and any("metadata.yaml: not a file" in p for p in bag.problems)
    # a second, listed .mcap "file" is a directory: skipped and named, the first still read
    path = _with_metadata(tmp_path, lambda info: info["relative_file_paths"].append("m_1.mcap"))
    (path / "m_1.mcap").mkdir()
    bag = bag_io.open_bag(path)
    assert bag.message_count == 9 and any("m_1.mcap: is a directory" in p for p in bag.problems)
    # the only .mcap is a directory: a BagError naming it
    only = tmp_path / "only"
    (only / "only_0.mcap").mkdir(parents=True)
    with pytest.raises(bag_io.BagNotFoundError, match="only_0.mcap: is a directory"):
        bag_io.open_bag(only)

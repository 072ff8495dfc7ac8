"""Reading a bag's chunks from their message indexes (gr_drl_ros/bags/table.py) gives what walking
every record gives: the same messages, counts and problems, for sound, compressed, damaged and
cut bags and for indexes that do not describe their chunk."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from gr_drl_ros.bags import io as bag_io
from gr_drl_ros.bags import mcap_scan

ODOM_T, CLOCK_T = "nav_msgs/msg/Odometry", "rosgraph_msgs/msg/Clock"


def _payload(rng, i: int) -> bytes:
    return b"\x00\x01\x00\x00" + i.to_bytes(4, "little") + rng.bytes(int(rng.integers(0, 90)))


def _sound(path: Path) -> Path:
    """Three flushed chunks, a topic first used in the middle of a chunk, receive times out of
    order (the reader sorts them, ties in record order)."""
    rng = np.random.default_rng(0)
    w = bag_io.BagWriter(path)
    w.add_topic("/odom", ODOM_T)
    for i in range(60):
        if i == 25:
            w.add_topic("/clock", CLOCK_T)  # its channel record lands between messages
        w.write("/odom", 1_000 + (i * 7919) % 50 * 10, _payload(rng, i), 5 + i)
        if i >= 25:
            w.write("/clock", 1_000 + i * 10, _payload(rng, 1000 + i))
        if i in (20, 40):
            w.flush()
    w.close()
    return path


def _records(data: bytes, op: int) -> list[int]:
    pos, out = 8, []
    while pos + 9 <= len(data):
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if data[pos] == op:
            out.append(pos)
        if data[pos] == 0x02:
            break
        pos += 9 + length
    return out


def _edit(path: Path, change) -> Path:
    f = next(path.glob("*.mcap"))
    data = bytearray(f.read_bytes())
    change(data)
    f.write_bytes(bytes(data))
    return path


def _bad_index_offset(data: bytearray) -> None:
    ix = _records(bytes(data), 0x07)[1]
    struct.pack_into("<Q", data, ix + 9 + 6 + 8, 3)  # the first entry's offset: inside a record


def _cut(data: bytearray) -> None:
    second = _records(bytes(data), 0x06)[1]
    del data[second + 300:]


def _cut_after_an_index(data: bytearray) -> None:
    """The file ends with a chunk's message indexes: its last message lies within a few dozen
    bytes of the end, so a mapped file has no room after it (the decoders get a padded copy)."""
    third = _records(bytes(data), 0x06)[2]
    del data[third:]


def _crc(data: bytearray) -> None:
    second = _records(bytes(data), 0x06)[1]
    data[second + 120:second + 140] = b"\xff" * 20


def _compressed(path: Path) -> Path:
    from mcap.writer import CompressionType, Writer

    path.mkdir()
    rng = np.random.default_rng(1)
    with open(path / "z.mcap", "wb") as f:
        w = Writer(f, chunk_size=2000, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="test")
        defn, _ = bag_io.message_definition(ODOM_T)
        sid = w.register_schema(ODOM_T, "ros2msg", defn.encode())
        cid = w.register_channel("/odom", "cdr", sid)
        for i in range(80):
            w.add_message(cid, 1_000 + i, _payload(rng, i), 1_000 + i, sequence=i)
        w.finish()
    return path / "z.mcap"


CASES = {
    "sound": lambda p: _sound(p),
    "index offset inside a record": lambda p: _edit(_sound(p), _bad_index_offset),
    "cut in a chunk": lambda p: _edit(_sound(p), _cut),
    "cut after a chunk's index": lambda p: _edit(_sound(p), _cut_after_an_index),
    "damaged chunk": lambda p: _edit(_sound(p), _crc),
    "zstd chunks": lambda p: _compressed(p),
}


def _read(path: Path):
    bag = bag_io.open_bag(path)
    return ([(m.topic, m.msgtype, m.timestamp, m.publish_time, m.data) for m in bag.messages()],
            {t.name: t.count for t in bag.topics.values()}, bag.problems, bag.truncated)


@pytest.mark.parametrize("case", list(CASES))
def test_indexed_reading_equals_walking_every_record(tmp_path, monkeypatch, case):
    path = CASES[case](tmp_path / "b")
    used = []
    real = mcap_scan.indexed_chunk

    def spy(inner, indexes):
        got = real(inner, indexes)
        used.append(got is not None)
        return got

    monkeypatch.setattr(mcap_scan, "indexed_chunk", spy)
    fast = _read(path)
    monkeypatch.setattr(mcap_scan, "indexed_chunk", lambda inner, indexes: None)
    walked = _read(path)
    assert fast == walked
    assert len(fast[0]) > 20
    if case in ("sound", "zstd chunks", "cut after a chunk's index"):
        assert used and all(used)  # every chunk was taken from its index
    if case == "index offset inside a record":
        assert False in used and True in used  # that chunk was walked, the others not
    if case == "sound":
        times = [m[2] for m in fast[0]]
        assert times == sorted(times) and fast[1] == {"/odom": 60, "/clock": 35}


def test_rows_select_like_messages(tmp_path):
    bag = bag_io.open_bag(_sound(tmp_path / "b"))
    rows = bag.rows(["clock"], start=1_300, stop=1_500)
    got = list(bag.messages(["clock"], start=1_300, stop=1_500))
    assert len(rows) == len(got) == 20
    assert [bag.table.data(i) for i in rows.tolist()] == [m.data for m in got]


def test_a_buffer_without_room_after_its_last_message_is_copied_with_padding():
    from gr_drl_ros.bags.table import PAD, Block, MessageTable

    buf = np.arange(1, 41, dtype=np.uint8)  # a mapped file whose last message ends at its last byte
    i64 = (lambda *x: np.array(x, np.int64))
    tight = Block(buf, i64(5, 3), i64(0, 0), i64(1, 1), i64(0, 20), i64(20, 40), padded=False)
    tab = MessageTable([([tight], {1: 0})])
    assert len(tab.buf) == 40 + PAD and not tab.buf[40:].any()
    assert [tab.data(i) for i in range(2)] == [bytes(range(21, 41)), bytes(range(1, 21))]  # by receive time
    roomy = Block(np.concatenate([buf, np.ones(PAD, np.uint8)]), i64(1), i64(0), i64(1), i64(0), i64(20), padded=True)
    assert MessageTable([([roomy], {1: 0})]).buf is roomy.buf  # used where it lies, no copy


def test_the_bulk_path_imports_without_rclpy():
    import subprocess
    import sys

    code = ("import sys; sys.modules['rclpy'] = None\n"
            "import gr_drl_ros.bags.table, gr_drl_ros.bags.mcap_scan, gr_drl_ros.evaluation.bag_feed\n"
            "import gr_drl_ros.evaluation.bag_sweep, gr_drl_ros.evaluation.bag\n"
            "from gr_drl_ros.evaluation.bag_data import read_bag_data\n"
            "print(len(read_bag_data(sys.argv[1]).cmds))\n")
    out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).resolve().parents[1] / "bags" / "static_G3")],
                         capture_output=True, text=True, cwd=Path(__file__).resolve().parents[1])
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "208"


@pytest.mark.parametrize("case", list(CASES))
def test_crc_checks_on_the_second_thread_read_the_same(tmp_path, monkeypatch, case):
    """Chunk CRCs checked ahead on the checker thread (as for files of CHECK_AHEAD_BYTES and
    more) give the same messages, counts and problems as checked inline, a damaged chunk
    included."""
    path = CASES[case](tmp_path / "b")
    inline = _read(path)
    monkeypatch.setattr(mcap_scan, "CHECK_AHEAD_BYTES", 0)
    started = []
    real = mcap_scan.McapScan._check_ahead

    def spy(self, body, pos):
        started.append(self._checker is not None)
        return real(self, body, pos)

    monkeypatch.setattr(mcap_scan.McapScan, "_check_ahead", spy)
    assert _read(path) == inline
    assert started and all(started)
    if case == "damaged chunk":
        assert any("CRC mismatch" in p for p in inline[2])

"""Fuzzing bag directories (gr_drl_ros.bags.io.open_bag): a sound bag whose metadata.yaml gets
hostile values in its fields (or is any YAML at all), and whose MCAP file gets damaged bytes.
Property: open_bag returns what it could read, every problem line naming the file it is about,
or raises a BagError naming the bag; nothing else escapes, and what it returns can be
summarised and queried. No DDS."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzz_values import VALUES, mutated
from gr_drl_ros.bags import io as bag_io

_ROOT = Path(tempfile.mkdtemp(prefix="fuzz_bag_"))
_SOUND = _ROOT / "sound"
with bag_io.BagWriter(_SOUND) as _w:
    _w.add_topic("/odom", "std_msgs/msg/Int64", [bag_io.make_qos()])
    _w.add_topic("/scan", "std_msgs/msg/Int64", [bag_io.make_qos("best_effort")])
    for _i in range(20):
        _w.write("/odom", 10**9 + _i * 10**8, bag_io.serialize(
            bag_io.typestore().types["std_msgs/msg/Int64"](_i), "std_msgs/msg/Int64"))
        _w.write("/scan", 10**9 + _i * 10**8 + 5, bag_io.serialize(
            bag_io.typestore().types["std_msgs/msg/Int64"](-_i), "std_msgs/msg/Int64"))
BASE = yaml.safe_load((_SOUND / "metadata.yaml").read_text())
MCAP = (_SOUND / "sound_0.mcap").read_bytes()


def _fresh() -> Path:
    bag = _ROOT / "case"
    if bag.exists():
        shutil.rmtree(bag)
    bag.mkdir()
    (bag / "case_0.mcap").write_bytes(MCAP)
    return bag


def _open_and_use(bag: Path) -> None:
    try:
        b = bag_io.open_bag(bag)
    except bag_io.BagError as e:
        assert str(bag) in str(e), e
        return
    for p in b.problems:
        assert str(bag) in p or p.startswith("topic "), p  # each problem names its file (or topic)
    b.summary()
    list(b.messages(["odom"], start=b.start_time))
    try:
        b.require(["odom", "scan"])
    except bag_io.MissingTopicsError as e:
        assert e.missing


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_metadata_with_hostile_fields(data):
    bag = _fresh()
    doc = mutated(BASE, data.draw, n_max=4)
    (bag / "metadata.yaml").write_text(yaml.safe_dump(doc, allow_unicode=True))
    _open_and_use(bag)


@settings(max_examples=60, deadline=None)
@given(VALUES)
def test_metadata_any_yaml_document(doc):
    bag = _fresh()
    (bag / "metadata.yaml").write_text(yaml.safe_dump(doc, allow_unicode=True))
    _open_and_use(bag)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.integers(0, len(MCAP) - 1), st.integers(0, 255)), min_size=1, max_size=8),
       st.integers(8, len(MCAP)))
def test_damaged_mcap_bytes(flips, cut):
    bag = _fresh()
    raw = bytearray(MCAP)
    for pos, byte in flips:
        raw[pos] = byte
    (bag / "case_0.mcap").write_bytes(bytes(raw[:cut]))
    shutil.copy(_SOUND / "metadata.yaml", bag / "metadata.yaml")
    _open_and_use(bag)


@settings(max_examples=20, deadline=None)
@given(st.sampled_from(["metadata.yaml", "case_0.mcap", "case_1.mcap"]))
def test_a_directory_where_a_file_belongs(name):
    bag = _fresh()
    shutil.copy(_SOUND / "metadata.yaml", bag / "metadata.yaml")
    target = bag / name
    if target.exists():
        target.unlink()
    target.mkdir()
    _open_and_use(bag)

"""Bag I/O: writing and reading rosbag2 bags (``metadata.yaml`` + ``.mcap``) without ROS.

This module owns the on-disk format of the package's recordings. It imports neither rclpy
nor message types: the recorder node hands it the CDR bytes exactly as DDS delivered them
(``raw=True`` subscriptions, i.e. what ``rclpy.serialization.serialize_message`` produces),
and readers get the same bytes back, or messages deserialised by rosbags' typestore.

Writing (:class:`BagWriter`)
    The layout is rosbag2's (Jazzy, metadata version 9): a bag directory holding
    ``metadata.yaml`` and one or more ``<bag>_<i>.mcap`` files (``<i>`` counts splits).
    The MCAP files are written with the ``mcap`` package's writer, ``ros2`` profile, one
    schema per message type holding the ``ros2msg`` definition and the channel metadata
    (``offered_qos_profiles``, ``topic_type_hash``) that rosbags and rosbag2 write; message
    definitions and RIHS01 type hashes come from rosbags' Jazzy typestore (extended from the
    ``share/<pkg>/msg/*.msg`` files of the install for types it lacks).

    Why not rosbags' own ``Writer``: it closes an MCAP chunk only when 1 MiB has piled up
    and writes ``metadata.yaml`` only on close, so a killed recorder could lose minutes of a
    small-topic recording and leave no metadata; it also has no splitting. ``mcap.Writer``
    has a public ``flush()`` that finishes the chunk in progress, so :meth:`BagWriter.flush`
    (called every second by ``record_bag``) puts every message received so far into a
    complete, indexed chunk on disk and rewrites ``metadata.yaml`` atomically. After a
    SIGKILL the file lacks only its summary and footer; :func:`open_bag` reads it up to the
    last complete chunk and :func:`recover_bag` rewrites it as a complete bag that every
    reader opens.

Reading (:func:`open_bag`)
    A tolerant record-level scan of every MCAP file of the bag: a truncated file (killed
    recorder), a damaged chunk (CRC mismatch, bad length), a missing or unparsable
    ``metadata.yaml`` each become a :attr:`Bag.problems` entry naming the file and what is
    wrong, and every message that can be read is still returned. Only a bag from which
    nothing can be read raises (:class:`BagNotFoundError`, :class:`EmptyBagError`,
    :class:`CorruptBagError`); :meth:`Bag.require` raises :class:`MissingTopicsError` naming
    the topics a consumer needs that the bag lacks.
"""

from __future__ import annotations

import io
import logging
import os
import re
import struct
import sys
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional, Sequence

import yaml
from mcap.data_stream import ReadDataStream
from mcap.records import Channel as McapChannel
from mcap.records import Chunk as McapChunk
from mcap.records import Schema as McapSchema
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

log = logging.getLogger(__name__)

METADATA_VERSION = 9  #: rosbag2 Jazzy's metadata.yaml version
ROS_DISTRO = "jazzy"
STORAGE_ID = "mcap"
MCAP_MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "gr_drl_ros"  # the writer named in each MCAP header

_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_DATA_END = 0x0F


# --------------------------------------------------------------------------------------------
# Errors


class BagError(Exception):
    """Base of the errors raised for bags that cannot serve what was asked."""


class BagNotFoundError(BagError):
    """The path is neither a bag directory nor an ``.mcap`` file."""


class EmptyBagError(BagError):
    """The bag holds no message at all."""


class CorruptBagError(BagError):
    """No message could be read from the bag's files (bad magic, not MCAP, damaged data)."""


class MissingTopicsError(BagError):
    """The bag lacks topics a consumer needs. ``bag`` still holds what could be read."""

    def __init__(self, message: str, missing: Sequence[str], bag: "Bag"):
        super().__init__(message)
        self.missing = list(missing)
        self.bag = bag


# --------------------------------------------------------------------------------------------
# Message types, definitions and QoS (pure)


@lru_cache(maxsize=1)
def typestore():
    """rosbags' Jazzy typestore (common_interfaces), shared by writers and readers."""
    return get_typestore(Stores.ROS2_JAZZY)


def _share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / "share"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share")
    return dirs


def _register_from_share(msgtype: str, depth: int = 0) -> None:
    """Register ``pkg/msg/Name`` (and what it uses) from the install's ``.msg`` files."""
    store = typestore()
    if msgtype in store.fielddefs or depth > 20:
        return
    pkg, _, name = msgtype.split("/")
    for d in _share_dirs():
        f = d / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            types = get_types_from_msg(f.read_text(), msgtype)
            store.register(types)
            return
    raise KeyError(f"message type '{msgtype}' is not in rosbags' Jazzy typestore and no "
                   f"{pkg}/msg/{name}.msg was found under {', '.join(map(str, _share_dirs()))}")


def message_definition(msgtype: str) -> tuple[str, str]:
    """The ``ros2msg`` definition text and RIHS01 hash of a type, as rosbag2 stores them.

    Args:
        msgtype: a full type name, ``sensor_msgs/msg/LaserScan``.

    Raises:
        KeyError: the type is unknown to the typestore and to the install.
    """
    store = typestore()
    for _ in range(30):
        try:
            msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
            return msgdef, store.hash_rihs01(msgtype)
        except Exception as e:  # an unknown (sub)type: load it from the install, then retry
            missing = _missing_type(e, msgtype)
            if missing is None:
                raise
            _register_from_share(missing)
    raise KeyError(f"could not resolve the definition of '{msgtype}'")


def _missing_type(err: Exception, msgtype: str) -> Optional[str]:
    store = typestore()
    if msgtype not in store.fielddefs:
        return msgtype
    m = re.search(r"([A-Za-z0-9_]+/msg/[A-Za-z0-9_]+)", str(err))
    if m and m.group(1) not in store.fielddefs:
        return m.group(1)
    return None


def deserialize(data: bytes, msgtype: str) -> Any:
    """Deserialise CDR bytes into a rosbags message object (attributes as in rclpy)."""
    try:
        return typestore().deserialize_cdr(data, msgtype)
    except KeyError:
        message_definition(msgtype)  # registers it from the install
        return typestore().deserialize_cdr(data, msgtype)


def serialize(msg: Any, msgtype: str) -> bytes:
    """Serialise a rosbags message object to CDR bytes (the same bytes rclpy produces)."""
    return bytes(typestore().serialize_cdr(msg, msgtype))


INFINITE = QosTime(9223372036, 854775807)  #: an infinite QoS duration, as rosbag2 Jazzy writes it


def make_qos(reliability: str = "reliable", durability: str = "volatile", depth: int = 10,
             history: str = "keep_last") -> Qos:
    """A rosbags :class:`Qos` from policy names (``best_effort``, ``transient_local``...)."""
    return Qos(QosHistory[history.upper()], int(depth), QosReliability[reliability.upper()],
               QosDurability[durability.upper()], INFINITE, INFINITE, QosLiveliness.AUTOMATIC,
               INFINITE, False)


def qos_to_yaml(profiles: Sequence[Qos]) -> str:
    """The ``offered_qos_profiles`` string of MCAP channel metadata (version 9 layout)."""
    if not profiles:
        return ""
    return yaml.safe_dump(dump_qos_v9(list(profiles)), default_flow_style=False, sort_keys=False).strip()


_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def qos_from_metadata(value: Any) -> list[Qos]:
    """Parse ``offered_qos_profiles`` as found in metadata.yaml (v8 string or v9 list)."""
    try:
        if isinstance(value, str):
            value = yaml.load(value, Loader=_YAML_LOADER)
        return parse_qos(value) if value else []
    except Exception as e:  # malformed QoS must not hide the messages
        log.warning("unparsable offered_qos_profiles %r: %s", value, e)
        return []


# --------------------------------------------------------------------------------------------
# Writing


@dataclass
class _TopicState:
    name: str
    msgtype: str
    qos: list[Qos]
    msgdef: str
    rihs01: str
    serialization_format: str = "cdr"
    count: int = 0


@dataclass
class _FileState:
    path: str
    start: int = 2**63 - 1
    end: int = 0
    count: int = 0


class BagWriter:
    """Writes a rosbag2 bag (metadata v9, MCAP storage), flushable and splittable.

    Args:
        path: the bag directory to create (must not exist).
        max_bag_size: split to a new ``.mcap`` file when the current one exceeds this many
            bytes (0: never). Checked at each :meth:`flush` and write.
        max_bag_duration: split when the current file spans more than this many seconds of
            message time (0: never).
        custom_data: string key/values for metadata.yaml's ``custom_data``.

    Use as a context manager, or call :meth:`close`. Every message is written to the chunk
    in progress; :meth:`flush` ends that chunk and puts it on disk.

    Raises:
        FileExistsError: ``path`` exists.
        ValueError: a negative split limit.
    """

    def __init__(self, path: str | os.PathLike, *, max_bag_size: int = 0, max_bag_duration: float = 0.0,
                 custom_data: Optional[dict[str, str]] = None, chunk_size: int = 1024 * 1024):
        self.path = Path(path)
        if max_bag_size < 0:
            raise ValueError(f"max_bag_size must be >= 0 bytes, got {max_bag_size}")
        if max_bag_duration < 0:
            raise ValueError(f"max_bag_duration must be >= 0 s, got {max_bag_duration}")
        if self.path.exists():
            raise FileExistsError(f"bag directory '{self.path}' exists already; not overwriting it")
        self.path.mkdir(parents=True)
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(max_bag_duration * 1e9)
        self.custom_data = dict(custom_data or {})
        self.chunk_size = chunk_size
        self.topics: dict[str, _TopicState] = {}
        self.files: list[_FileState] = []
        self._channel_ids: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._stream = None
        self._mcap: Optional[McapWriter] = None
        self._closed = False
        self._open_file()
        self._write_metadata()

    # -- file handling
    def _open_file(self) -> None:
        name = f"{self.path.name}_{len(self.files)}.mcap"
        self._stream = open(self.path / name, "xb")
        self._mcap = McapWriter(self._stream, chunk_size=self.chunk_size, compression=CompressionType.NONE)
        self._mcap.start(profile="ros2", library=LIBRARY)
        self.files.append(_FileState(name))
        self._channel_ids.clear()
        self._schema_ids.clear()
        for t in self.topics.values():
            self._register(t)

    def _finish_file(self) -> None:
        assert self._mcap is not None and self._stream is not None
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            self._metadata()["rosbag2_bagfile_information"], sort_keys=False)})
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        self._mcap = self._stream = None

    def _register(self, t: _TopicState) -> int:
        assert self._mcap is not None
        if t.msgtype not in self._schema_ids:
            self._schema_ids[t.msgtype] = self._mcap.register_schema(t.msgtype, "ros2msg", t.msgdef.encode())
        cid = self._mcap.register_channel(
            topic=t.name, message_encoding=t.serialization_format, schema_id=self._schema_ids[t.msgtype],
            metadata={"offered_qos_profiles": qos_to_yaml(t.qos), "topic_type_hash": t.rihs01})
        self._channel_ids[t.name] = cid
        return cid

    def _maybe_split(self, timestamp: int) -> None:
        f = self.files[-1]
        if not f.count:
            return
        too_big = self.max_bag_size and self._stream.tell() >= self.max_bag_size
        too_long = self.max_bag_duration_ns and timestamp - f.start >= self.max_bag_duration_ns
        if too_big or too_long:
            self._finish_file()
            self._open_file()
            self._write_metadata()
            log.info("bag %s: split to %s", self.path, self.files[-1].path)

    # -- public API
    def add_topic(self, name: str, msgtype: str, offered_qos: Sequence[Qos] = (),
                  serialization_format: str = "cdr") -> None:
        """Declare a topic (idempotent for the same name and type).

        Raises:
            ValueError: the topic was declared with another type.
            KeyError: the message type is unknown (no definition can be written).
        """
        if name in self.topics:
            if self.topics[name].msgtype != msgtype:
                raise ValueError(f"topic '{name}' already recorded as {self.topics[name].msgtype}, "
                                 f"not {msgtype}")
            return
        msgdef, rihs01 = message_definition(msgtype)
        t = _TopicState(name, msgtype, list(offered_qos), msgdef, rihs01, serialization_format)
        self.topics[name] = t
        self._register(t)

    def write(self, topic: str, timestamp: int, data: bytes, publish_time: Optional[int] = None) -> None:
        """Append one serialised message.

        Args:
            topic: a declared topic name.
            timestamp: receive time in ns (MCAP log time, rosbag2's ``recv_timestamp``).
            data: the CDR bytes.
            publish_time: the sender's time in ns (defaults to ``timestamp``).
        """
        if self._closed:
            raise ValueError(f"bag '{self.path}' is closed")
        if topic not in self.topics:
            raise KeyError(f"topic '{topic}' was not declared with add_topic()")
        timestamp = int(timestamp)
        self._maybe_split(timestamp)
        self._mcap.add_message(self._channel_ids[topic], log_time=timestamp, data=bytes(data),
                               publish_time=int(publish_time if publish_time is not None else timestamp))
        f = self.files[-1]
        f.start, f.end, f.count = min(f.start, timestamp), max(f.end, timestamp), f.count + 1
        self.topics[topic].count += 1

    def flush(self) -> None:
        """End the chunk in progress, put the file on disk and rewrite metadata.yaml.

        After this returns, a reader sees every message written so far even if the process
        is killed before :meth:`close`.
        """
        if self._closed:
            return
        self._mcap.flush()
        os.fsync(self._stream.fileno())
        self._write_metadata()
        if self.max_bag_size and self._stream.tell() >= self.max_bag_size and self.files[-1].count:
            self._maybe_split(self.files[-1].end)

    def close(self) -> None:
        """Write the MCAP summary and footer and the final metadata.yaml (idempotent)."""
        if self._closed:
            return
        self._finish_file()
        self._closed = True
        self._write_metadata()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    # -- metadata.yaml
    def _metadata(self) -> dict:
        files = self.files
        start = min((f.start for f in files if f.count), default=0)
        end = max((f.end for f in files if f.count), default=0)
        info = {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": {"nanoseconds": max(0, end - start)},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.msgtype,
                                    "serialization_format": t.serialization_format,
                                    "offered_qos_profiles": dump_qos_v9(t.qos),
                                    "type_description_hash": t.rihs01},
                 "message_count": t.count}
                for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path for f in files],
            "files": [{"path": f.path,
                       "starting_time": {"nanoseconds_since_epoch": f.start if f.count else 0},
                       "duration": {"nanoseconds": max(0, f.end - f.start) if f.count else 0},
                       "message_count": f.count} for f in files],
            "custom_data": self.custom_data or None,
            "ros_distro": ROS_DISTRO,
        }
        return {"rosbag2_bagfile_information": info}

    def _write_metadata(self) -> None:
        tmp = self.path / "metadata.yaml.tmp"
        with open(tmp, "w", encoding="utf8") as fh:
            yaml.safe_dump(self._metadata(), fh, sort_keys=False)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path / "metadata.yaml")


# --------------------------------------------------------------------------------------------
# Reading


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, receive time (ns), send time (ns), CDR bytes."""

    topic: str
    msgtype: str
    timestamp: int
    publish_time: int
    data: bytes


@dataclass
class TopicInfo:
    """What the bag holds for one topic."""

    name: str
    msgtype: str
    count: int = 0
    qos: list[Qos] = field(default_factory=list)
    metadata_count: Optional[int] = None  #: the count metadata.yaml claims (None: not listed)


@dataclass
class Bag:
    """What :func:`open_bag` could read from a bag.

    Attributes:
        path: the bag directory (or the ``.mcap`` file given).
        files: the MCAP files read, in order.
        topics: per topic name, its type, count read and QoS.
        problems: one line per problem found (file and what is wrong); empty for a sound bag.
        truncated: some file ended before its footer (a recorder killed before close).
        metadata: metadata.yaml's ``rosbag2_bagfile_information`` (empty when missing).
    """

    path: Path
    files: list[Path]
    topics: dict[str, TopicInfo]
    problems: list[str]
    truncated: bool
    metadata: dict
    _messages: list[BagMessage] = field(repr=False, default_factory=list)

    @property
    def message_count(self) -> int:
        return len(self._messages)

    @property
    def start_time(self) -> int:
        return self._messages[0].timestamp if self._messages else 0

    @property
    def end_time(self) -> int:
        return self._messages[-1].timestamp if self._messages else 0

    def messages(self, topics: Optional[Iterable[str]] = None, start: Optional[int] = None,
                 stop: Optional[int] = None) -> Iterator[BagMessage]:
        """Messages in receive-time order (ties keep the recorded order).

        Args:
            topics: names to keep (``None``: all). Names without a leading ``/`` match
                ``/<name>``.
            start, stop: keep ``start <= timestamp < stop`` (ns).
        """
        keep = None if topics is None else {normalize_topic(t) for t in topics}
        for m in self._messages:
            if keep is not None and m.topic not in keep:
                continue
            if start is not None and m.timestamp < start:
                continue
            if stop is not None and m.timestamp >= stop:
                continue
            yield m

    def require(self, topics: Iterable[str]) -> None:
        """Raise :class:`MissingTopicsError` naming every topic of ``topics`` with no message."""
        missing = [normalize_topic(t) for t in topics
                   if not self.topics.get(normalize_topic(t)) or not self.topics[normalize_topic(t)].count]
        if missing:
            have = ", ".join(f"{t.name} ({t.count})" for t in self.topics.values()) or "none"
            raise MissingTopicsError(f"bag '{self.path}' has no messages on required topic(s) "
                                     f"{', '.join(missing)}; topics present: {have}", missing, self)

    def summary(self) -> str:
        """A human-readable multi-line description (topics, counts, problems)."""
        dur = (self.end_time - self.start_time) / 1e9
        lines = [f"bag {self.path}: {self.message_count} messages, {dur:.2f} s, "
                 f"{len(self.files)} file(s)"]
        for t in self.topics.values():
            lines.append(f"  {t.name:32s} {t.msgtype:40s} {t.count:7d}")
        lines += [f"  problem: {p}" for p in self.problems]
        return "\n".join(lines)


def normalize_topic(name: str) -> str:
    """``odom`` -> ``/odom`` (bags store fully qualified names)."""
    return name if name.startswith("/") else "/" + name


def _load_metadata(bag_dir: Path, problems: list[str]) -> dict:
    """metadata.yaml's ``rosbag2_bagfile_information``, each field checked (see :func:`check_metadata`)."""
    mp = bag_dir / "metadata.yaml"
    if not mp.exists():
        problems.append(f"{mp}: missing (a bag written by an older or killed recorder?); "
                        "reading the .mcap files found beside it")
        return {}
    if not mp.is_file():
        problems.append(f"{mp}: not a file; reading the .mcap files directly")
        return {}
    try:
        doc = yaml.load(mp.read_text(encoding="utf8"), Loader=_YAML_LOADER)
    except Exception as e:  # a broken metadata file must not hide the data
        detail = " ".join(str(e).split())[:200]
        problems.append(f"{mp}: unparsable ({type(e).__name__}: {detail}); reading the .mcap files directly")
        return {}
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        problems.append(f"{mp}: field 'rosbag2_bagfile_information': expected a mapping, got "
                        f"{_short(info)}; reading the .mcap files directly")
        return {}
    return check_metadata(info, mp, problems)


def _short(v: Any, limit: int = 80) -> str:
    text = repr(v)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _is_count(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**63


def _relative_name(v: Any) -> bool:
    """A file name inside the bag directory (no absolute path, no ``..``)."""
    if not isinstance(v, str) or not v or "\x00" in v:
        return False
    p = Path(v)
    return not p.is_absolute() and ".." not in p.parts


def check_metadata(info: dict, source: Path | str, problems: list[str]) -> dict:
    """The fields of ``rosbag2_bagfile_information`` that the reader uses, type-checked.

    A field of the wrong type (a number where a list of file names belongs, a topic entry
    without a name...) is dropped with a :attr:`Bag.problems` line naming ``source``, the
    field and the value; the messages are read from the MCAP files either way, so a damaged
    metadata.yaml costs only what it alone knows (QoS profiles, claimed counts).

    Returns:
        a copy of ``info`` without the fields (or list entries) that failed.
    """
    out = dict(info)

    def bad(name: str, expected: str, value: Any) -> None:
        problems.append(f"{source}: field '{name}': expected {expected}, got {_short(value)}; ignored")

    if "storage_identifier" in out and not isinstance(out["storage_identifier"], str):
        bad("storage_identifier", "a string", out.pop("storage_identifier"))
    if "message_count" in out and not _is_count(out["message_count"]):
        bad("message_count", "a count", out.pop("message_count"))
    paths = out.get("relative_file_paths")
    if "relative_file_paths" in out and paths is not None:
        if not isinstance(paths, list):
            bad("relative_file_paths", "a list of file names", out.pop("relative_file_paths"))
        else:
            keep = []
            for i, v in enumerate(paths):
                if _relative_name(v):
                    keep.append(v)
                else:
                    bad(f"relative_file_paths[{i}]", "a file name inside the bag directory", v)
            out["relative_file_paths"] = keep
    topics = out.get("topics_with_message_count")
    if "topics_with_message_count" in out and topics is not None:
        if not isinstance(topics, list):
            bad("topics_with_message_count", "a list of topic entries", out.pop("topics_with_message_count"))
        else:
            keep = []
            for i, t in enumerate(topics):
                f = f"topics_with_message_count[{i}]"
                md = t.get("topic_metadata") if isinstance(t, dict) else None
                if not isinstance(md, dict):
                    bad(f"{f}.topic_metadata", "a mapping", md if isinstance(t, dict) else t)
                elif not (isinstance(md.get("name"), str) and md["name"]):
                    bad(f"{f}.topic_metadata.name", "a topic name", md.get("name"))
                elif not (isinstance(md.get("type"), str) and _TYPE_NAME.fullmatch(md["type"])):
                    bad(f"{f}.topic_metadata.type", "a type name like pkg/msg/Name", md.get("type"))
                elif "message_count" in t and not _is_count(t["message_count"]):
                    bad(f"{f}.message_count", "a count", t["message_count"])
                else:
                    keep.append(t)
            out["topics_with_message_count"] = keep
    return out


_TYPE_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*/(msg|srv|action)/[A-Za-z][A-Za-z0-9_]*")


def _bag_files(path: Path, info: dict, problems: list[str]) -> list[Path]:
    if path.is_file():
        return [path]
    listed = [path / p for p in info.get("relative_file_paths", []) or []]
    found = sorted(path.glob("*.mcap"), key=lambda p: _split_index(p))
    files = []
    for p in listed:
        if not p.exists():
            problems.append(f"{p}: listed in metadata.yaml but missing")
        elif p not in files:
            files.append(p)
    for p in found:
        if p not in files:
            if listed:
                problems.append(f"{p}: not listed in metadata.yaml; read as well")
            files.append(p)
    usable = []
    for p in files:
        if p.is_file():
            usable.append(p)
        else:
            problems.append(f"{p}: is a {'directory' if p.is_dir() else 'special file'}, not an MCAP file; skipped")
    if info and info.get("storage_identifier", STORAGE_ID) != STORAGE_ID:
        problems.append(f"{path}: storage '{info.get('storage_identifier')}' is not supported "
                        "(only mcap); reading any .mcap files")
    return usable


def _split_index(p: Path) -> tuple:
    m = re.search(r"_(\d+)\.mcap$", p.name)
    return (int(m.group(1)) if m else -1, p.name)


class _Scan:
    """Record-level scan of one MCAP file that survives truncation and damaged records."""

    def __init__(self, path: Path, problems: list[str]):
        self.path = path
        self.problems = problems
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, str, str, dict]] = {}  # id -> topic, type, encoding, metadata
        self.messages: list[tuple[int, int, int, bytes]] = []  # (log_time, publish_time, channel, data)
        self.truncated = False
        self.readable = False

    def run(self) -> None:
        try:
            data = self.path.read_bytes()
        except OSError as e:
            self.problems.append(f"{self.path}: cannot be read ({type(e).__name__}: {e.strerror or e})")
            return
        n = len(data)
        if n == 0:
            self.problems.append(f"{self.path}: empty file (0 bytes)")
            return
        if data[:8] != MCAP_MAGIC:
            self.problems.append(f"{self.path}: not an MCAP file (bad magic {data[:8]!r})")
            return
        self.readable = True
        pos, footer = 8, False
        while pos < n:
            if n - pos < 9:
                self._truncated(pos, n, "a partial record header")
                break
            op = data[pos]
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            body_start, body_end = pos + 9, pos + 9 + length
            if body_end > n:
                if op == _OP_CHUNK:
                    self._salvage_chunk(data[body_start:])
                self._truncated(pos, n, f"record 0x{op:02x} of {length} bytes cut off")
                break
            body = data[body_start:body_end]
            try:
                if op == _OP_FOOTER:
                    footer = True
                    break
                self._record(op, body, pos)
            except Exception as e:  # a damaged record: note it, skip it, go on
                self.problems.append(f"{self.path}: damaged record 0x{op:02x} at byte {pos} "
                                     f"({type(e).__name__}: {e}); skipped")
            pos = body_end
        if not footer and not self.truncated:
            self._truncated(pos, n, "no footer")

    def _truncated(self, pos: int, n: int, what: str) -> None:
        self.truncated = True
        self.problems.append(f"{self.path}: truncated at byte {pos} of {n} ({what}; the recorder was "
                             f"probably killed before closing the bag); read the {len(self.messages)} "
                             "messages before the cut")

    def _record(self, op: int, body: bytes, pos: int) -> None:
        if op == _OP_SCHEMA:
            s = McapSchema.read(ReadDataStream(io.BytesIO(body)))
            self.schemas[s.id] = s.name
        elif op == _OP_CHANNEL:
            c = McapChannel.read(ReadDataStream(io.BytesIO(body)))
            self.channels[c.id] = (c.topic, self.schemas.get(c.schema_id, ""), c.message_encoding,
                                   dict(c.metadata))
        elif op == _OP_MESSAGE:
            self._message(body)
        elif op == _OP_CHUNK:
            chunk = McapChunk.read(ReadDataStream(io.BytesIO(body)))
            if chunk.compression == "":
                inner = chunk.data
            elif chunk.compression == "zstd":
                from rosbags.rosbag2.writer import zstd  # backports.zstd ships with rosbags
                inner = zstd.decompress(chunk.data)
            elif chunk.compression == "lz4":
                import lz4.frame  # optional; a clear ImportError names it otherwise
                inner = lz4.frame.decompress(chunk.data)
            else:
                raise ValueError(f"unsupported chunk compression '{chunk.compression}'")
            if len(inner) != chunk.uncompressed_size:
                raise ValueError(f"chunk size {len(inner)} != recorded {chunk.uncompressed_size}")
            if chunk.uncompressed_crc and zlib.crc32(inner) != chunk.uncompressed_crc:
                raise ValueError("chunk CRC mismatch (data damaged)")
            self._records_in(inner)

    def _salvage_chunk(self, partial: bytes) -> None:
        """Read the complete records of an uncompressed chunk that was cut off."""
        try:
            if len(partial) < 32:
                return
            (clen,) = struct.unpack_from("<I", partial, 28)
            comp = partial[32:32 + clen].decode()
            if comp != "":
                return  # a compressed chunk cannot be read in part
            start = 32 + clen + 8
            self._records_in(partial[start:], partial=True)
        except Exception as e:  # salvage is best effort
            log.debug("salvage of a cut chunk stopped: %s", e)

    def _records_in(self, inner: bytes, partial: bool = False) -> None:
        pos, n = 0, len(inner)
        while pos < n:
            op = inner[pos]
            if pos + 9 > n:
                if partial:
                    return
                raise ValueError("record inside chunk cut off")
            (length,) = struct.unpack_from("<Q", inner, pos + 1)
            body = inner[pos + 9:pos + 9 + length]
            if len(body) != length:
                if partial:
                    return
                raise ValueError("record inside chunk cut off")
            if op in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE):
                self._record(op, body, pos)
            pos += 9 + length

    def _message(self, body: bytes) -> None:
        cid, _seq, log_time, pub_time = struct.unpack_from("<HIQQ", body, 0)
        if cid not in self.channels:
            raise ValueError(f"message on unknown channel {cid}")
        self.messages.append((log_time, pub_time, cid, body[22:]))


def open_bag(path: str | os.PathLike) -> Bag:
    """Read a bag directory (``metadata.yaml`` + ``.mcap``) or a single ``.mcap`` file.

    Everything readable is read; problems are listed in :attr:`Bag.problems` and logged.

    Raises:
        BagNotFoundError: no such bag, or no ``.mcap`` file in it.
        CorruptBagError: none of its files could be read as MCAP.
        EmptyBagError: the bag's files are readable but hold no message.
    """
    p = Path(path)
    if not p.exists():
        raise BagNotFoundError(f"bag '{p}' does not exist")
    problems: list[str] = []
    bag_dir = p if p.is_dir() else p.parent
    info = _load_metadata(bag_dir, problems) if p.is_dir() else {}
    files = _bag_files(p, info, problems)
    if not files:
        raise BagNotFoundError(f"'{p}' holds no .mcap file (is it a rosbag2 bag directory? "
                               f"found: {', '.join(sorted(x.name for x in p.iterdir())) or 'nothing'})"
                               + "".join(f"; {pr}" for pr in problems))
    topics: dict[str, TopicInfo] = {}
    messages: list[BagMessage] = []
    truncated = any_readable = False
    channel_qos: dict[str, Any] = {}
    for f in files:
        scan = _Scan(f, problems)
        scan.run()
        truncated |= scan.truncated
        any_readable |= scan.readable and bool(scan.channels or scan.messages)
        for cid, (topic, msgtype, _enc, meta) in scan.channels.items():
            if topic not in topics:
                topics[topic] = TopicInfo(topic, msgtype, 0, [])
                channel_qos[topic] = meta.get("offered_qos_profiles")
        chan = {cid: (c[0], c[1], topics[c[0]]) for cid, c in scan.channels.items()}
        for log_time, pub_time, cid, data in scan.messages:
            topic, msgtype, tinfo = chan[cid]
            tinfo.count += 1
            messages.append(BagMessage(topic, msgtype, log_time, pub_time, data))
    for t in info.get("topics_with_message_count", []) or []:  # entries checked by check_metadata
        md = t["topic_metadata"]
        ti = topics.setdefault(md["name"], TopicInfo(md["name"], md["type"]))
        ti.metadata_count = int(t.get("message_count", 0))
        ti.qos = qos_from_metadata(md.get("offered_qos_profiles"))
    for name, ti in topics.items():
        if not ti.qos and channel_qos.get(name):
            ti.qos = qos_from_metadata(channel_qos[name])
    if not any_readable and all(f.stat().st_size == 0 for f in files):
        raise EmptyBagError(f"bag '{p}' holds no messages: " + "; ".join(problems))
    if not any_readable:
        raise CorruptBagError(f"bag '{p}': no MCAP data could be read: " + "; ".join(problems))
    messages.sort(key=lambda m: m.timestamp)  # stable: ties keep the recorded order
    for t in topics.values():
        if t.metadata_count is not None and t.metadata_count > t.count and not truncated:
            problems.append(f"topic {t.name}: metadata.yaml lists {t.metadata_count} messages, "
                            f"only {t.count} could be read")
    bag = Bag(p, files, topics, problems, truncated, info, messages)
    for pr in problems:
        log.warning("%s", pr)
    if not messages:
        raise EmptyBagError(f"bag '{p}' holds no messages (topics: "
                            f"{', '.join(topics) or 'none'})" + (f"; {'; '.join(problems)}" if problems else ""))
    return bag


def recover_bag(src: str | os.PathLike, dst: str | os.PathLike) -> Bag:
    """Rewrite what can be read of ``src`` as a complete bag at ``dst`` (like ``ros2 bag reindex``).

    The result has a footer, a summary and a metadata.yaml that match its contents, so every
    reader (rosbags, rosbag2, mcap) opens it. Returns the bag read from ``src``.
    """
    bag = open_bag(src)
    with BagWriter(dst, custom_data={"recovered_from": str(src)}) as w:
        for t in bag.topics.values():
            if t.count:
                try:
                    w.add_topic(t.name, t.msgtype, t.qos)
                except (KeyError, ValueError) as e:  # an unknown or malformed type name
                    raise CorruptBagError(f"bag '{src}': topic {t.name} has type {t.msgtype!r} whose "
                                          f"definition cannot be found ({e}); cannot rewrite it") from None
        for m in bag.messages():
            w.write(m.topic, m.timestamp, m.data, m.publish_time)
    return bag


def write_bag(path: str | os.PathLike, topics: dict[str, tuple[str, Sequence[Qos]]],
              messages: Iterable[tuple[str, int, bytes]]) -> Path:
    """Write a whole bag at once: ``topics`` name -> (type, QoS list); messages (topic, ns, bytes)."""
    with BagWriter(path) as w:
        for name, (msgtype, qos) in topics.items():
            w.add_topic(name, msgtype, qos)
        for topic, t, data in messages:
            w.write(topic, t, data)
    return Path(path)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m gr_drl_ros.bags.io info BAG`` | ``recover SRC DST``: inspect or repair a bag.

    ``info`` prints topics, types, counts, duration and every problem found; ``recover``
    rewrites what can be read of a killed or damaged bag as a complete one. Exit code 2 with
    one line when the bag cannot be read.
    """
    import argparse

    ap = argparse.ArgumentParser(prog="python -m gr_drl_ros.bags.io", description="Inspect or repair a bag.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("info", help="topics, counts, problems").add_argument("bag")
    rec = sub.add_parser("recover", help="rewrite a killed/damaged bag as a complete one")
    rec.add_argument("src")
    rec.add_argument("dst")
    a = ap.parse_args(list(sys.argv[1:] if argv is None else argv))
    logging.basicConfig(level=logging.ERROR)
    try:
        if a.cmd == "info":
            print(open_bag(a.bag).summary())
        else:
            bag = recover_bag(a.src, a.dst)
            print(f"recovered {bag.message_count} messages of {a.src} into {a.dst}"
                  + "".join(f"\n  problem in the source: {p}" for p in bag.problems))
    except (BagError, OSError) as e:  # FileExistsError is an OSError
        print(f"bag_io: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Writing a rosbag2 bag (``metadata.yaml`` + ``.mcap``): :class:`BagWriter`, flushable and
splittable; see "Writing" in :mod:`gr_drl_ros.bags.io` for the layout and why it is not
rosbags' own writer. No rclpy.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional, Sequence

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import dump_qos_v9

from gr_drl_ros.bags.format import (LIBRARY, METADATA_VERSION, ROS_DISTRO, STORAGE_ID, message_definition,
                                    qos_to_yaml)

log = logging.getLogger(__name__)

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


def write_bag(path: str | os.PathLike, topics: dict[str, tuple[str, Sequence[Qos]]],
              messages: Iterable[tuple[str, int, bytes]]) -> Path:
    """Write a whole bag at once: ``topics`` name -> (type, QoS list); messages (topic, ns, bytes)."""
    with BagWriter(path) as w:
        for name, (msgtype, qos) in topics.items():
            w.add_topic(name, msgtype, qos)
        for topic, t, data in messages:
            w.write(topic, t, data)
    return Path(path)

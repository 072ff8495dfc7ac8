"""Reading a rosbag2 bag, tolerantly: :func:`open_bag` (a record-level scan of every MCAP file,
each problem named, every readable message returned) and :func:`recover_bag` (a killed or
damaged bag rewritten as a complete one); see "Reading" in :mod:`gr_drl_ros.bags.io`. No rclpy.
"""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional

import numpy as np
import yaml
from rosbags.interfaces import Qos

from gr_drl_ros.bags.format import (STORAGE_ID, YAML_LOADER, BagNotFoundError, CorruptBagError, EmptyBagError,
                                    MissingTopicsError, qos_from_metadata)
from gr_drl_ros.bags.mcap_scan import McapScan
from gr_drl_ros.bags.table import MessageTable
from gr_drl_ros.bags.writer import BagWriter

log = logging.getLogger(__name__)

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
        table: every message as arrays (:class:`gr_drl_ros.bags.table.MessageTable`), in
            receive-time order; ``table.stream`` indexes :attr:`streams`.
        streams: (topic, type) of each stream of the table.
    """

    path: Path
    files: list[Path]
    topics: dict[str, TopicInfo]
    problems: list[str]
    truncated: bool
    metadata: dict
    table: Optional[MessageTable] = field(repr=False, default=None)
    streams: list[tuple[str, str]] = field(repr=False, default_factory=list)

    @property
    def message_count(self) -> int:
        return len(self.table) if self.table is not None else 0

    @property
    def start_time(self) -> int:
        return int(self.table.log[0]) if self.message_count else 0

    @property
    def end_time(self) -> int:
        return int(self.table.log[-1]) if self.message_count else 0

    def rows(self, topics: Optional[Iterable[str]] = None, start: Optional[int] = None,
             stop: Optional[int] = None) -> np.ndarray:
        """Indices into :attr:`table` of the messages :meth:`messages` gives, in its order."""
        tab = self.table
        if tab is None:
            return np.zeros(0, np.int64)
        keep = np.ones(len(tab), bool)
        if topics is not None:
            names = {normalize_topic(t) for t in topics}
            wanted = np.array([t in names for t, _ in self.streams], bool)
            keep &= wanted[tab.stream]
        if start is not None:
            keep &= tab.log >= start
        if stop is not None:
            keep &= tab.log < stop
        return np.flatnonzero(keep)

    def messages(self, topics: Optional[Iterable[str]] = None, start: Optional[int] = None,
                 stop: Optional[int] = None) -> Iterator[BagMessage]:
        """Messages in receive-time order (ties keep the recorded order).

        Args:
            topics: names to keep (``None``: all). Names without a leading ``/`` match
                ``/<name>``.
            start, stop: keep ``start <= timestamp < stop`` (ns).
        """
        tab = self.table
        for i in self.rows(topics, start, stop).tolist():
            topic, msgtype = self.streams[tab.stream[i]]
            yield BagMessage(topic, msgtype, int(tab.log[i]), int(tab.pub[i]), tab.data(i))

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
        doc = yaml.load(mp.read_text(encoding="utf8"), Loader=YAML_LOADER)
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
    streams: dict[tuple[str, str], int] = {}
    per_file = []
    truncated = any_readable = False
    channel_qos: dict[str, Any] = {}
    for f in files:
        scan = McapScan(f, problems)
        scan.run()
        truncated |= scan.truncated
        any_readable |= scan.readable and bool(scan.channels or scan.sink.count)
        for cid, (topic, msgtype, _enc, meta) in scan.channels.items():
            if topic not in topics:
                topics[topic] = TopicInfo(topic, msgtype, 0, [])
                channel_qos[topic] = meta.get("offered_qos_profiles")
        per_file.append((scan.sink.finish(), {cid: streams.setdefault((c[0], c[1]), len(streams))
                                              for cid, c in scan.channels.items()}))
    table = MessageTable(per_file)
    stream_names = list(streams)
    for (topic, _), n in zip(stream_names, np.bincount(table.stream, minlength=len(stream_names)).tolist()):
        topics[topic].count += n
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
    for t in topics.values():
        if t.metadata_count is not None and t.metadata_count > t.count and not truncated:
            problems.append(f"topic {t.name}: metadata.yaml lists {t.metadata_count} messages, "
                            f"only {t.count} could be read")
    bag = Bag(p, files, topics, problems, truncated, info, table, stream_names)
    for pr in problems:
        log.warning("%s", pr)
    if not len(table):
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

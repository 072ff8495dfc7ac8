"""Reading a rosbag2 bag, tolerantly: :func:`open_bag` (a record-level scan of every MCAP file,
each problem named, every readable message returned) and :func:`recover_bag` (a killed or
damaged bag rewritten as a complete one); see "Reading" in :mod:`gr_drl_ros.bags.io`. No rclpy.
"""

from __future__ import annotations

import io
import logging
import os
import re
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream
from mcap.records import Channel as McapChannel
from mcap.records import Chunk as McapChunk
from mcap.records import Schema as McapSchema
from rosbags.interfaces import Qos

from gr_drl_ros.bags.format import (MCAP_MAGIC, OP_CHANNEL, OP_CHUNK, OP_FOOTER, OP_MESSAGE,
                                    OP_MESSAGE_INDEX, OP_SCHEMA, STORAGE_ID, YAML_LOADER, BagNotFoundError, CorruptBagError, EmptyBagError,
                                    MissingTopicsError, qos_from_metadata)
from gr_drl_ros.bags.table import PAD, Block, MessageSink, MessageTable, indexed_chunk, parse_message_index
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


class _Scan:
    """Record-level scan of one MCAP file that survives truncation and damaged records."""

    def __init__(self, path: Path, problems: list[str]):
        self.path = path
        self.problems = problems
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, str, str, dict]] = {}  # id -> topic, type, encoding, metadata
        self.sink = MessageSink()  # the messages, in record order
        self.truncated = False
        # a chunk read but not yet split into records: (records, byte position, message indexes
        # or None when one was unreadable); the indexes follow the chunk in the file
        self._pending: Optional[tuple] = None  # + where the records lie in the file (None: decompressed)
        self.readable = False
        self.file: Optional[np.ndarray] = None  # the file's bytes, then PAD zero bytes

    def _read(self) -> memoryview:
        """The file's bytes, read once into a buffer with :data:`PAD` zero bytes after them:
        records are then views into it and the messages of an uncompressed chunk are
        decoded where they lie, without a copy."""
        with open(self.path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            buf = np.empty(size + PAD, np.uint8)  # not zeroed first: the read fills it
            got = f.readinto(memoryview(buf)[:size])
        buf[got:] = 0
        self.file = buf
        return memoryview(buf)[:got]

    def run(self) -> None:
        try:
            data = self._read()
        except OSError as e:
            self.problems.append(f"{self.path}: cannot be read ({type(e).__name__}: {e.strerror or e})")
            return
        n = len(data)
        if n == 0:
            self.problems.append(f"{self.path}: empty file (0 bytes)")
            return
        if data[:8] != MCAP_MAGIC:
            self.problems.append(f"{self.path}: not an MCAP file (bad magic {bytes(data[:8])!r})")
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
            if op == OP_MESSAGE_INDEX and self._pending is not None and body_end <= n:
                self._index(data[body_start:body_end])
                pos = body_end
                continue
            self._flush_chunk()
            if body_end > n:
                if op == OP_CHUNK:
                    self._salvage_chunk(data[body_start:])
                self._truncated(pos, n, f"record 0x{op:02x} of {length} bytes cut off")
                break
            body = data[body_start:body_end]
            try:
                if op == OP_FOOTER:
                    footer = True
                    break
                self._record(op, body, pos)
            except Exception as e:  # a damaged record: note it, skip it, go on
                self.problems.append(f"{self.path}: damaged record 0x{op:02x} at byte {pos} "
                                     f"({type(e).__name__}: {e}); skipped")
            pos = body_end
        self._flush_chunk()
        if not footer and not self.truncated:
            self._truncated(pos, n, "no footer")

    def _truncated(self, pos: int, n: int, what: str) -> None:
        self.truncated = True
        self.problems.append(f"{self.path}: truncated at byte {pos} of {n} ({what}; the recorder was "
                             f"probably killed before closing the bag); read the {self.sink.count} "
                             "messages before the cut")

    def _record(self, op: int, body: bytes, pos: int) -> None:
        if op in (OP_SCHEMA, OP_CHANNEL):
            self._apply(_definition(op, body))
        elif op == OP_MESSAGE:
            self._message(body)
        elif op == OP_CHUNK:
            compression, records, usize, crc, at = _chunk_fields(body)
            if compression == "":
                inner = records
            elif compression == "zstd":
                from rosbags.rosbag2.writer import zstd  # backports.zstd ships with rosbags
                inner, at = zstd.decompress(records), None
            elif compression == "lz4":
                import lz4.frame  # optional; a clear ImportError names it otherwise
                inner, at = lz4.frame.decompress(records), None
            else:
                raise ValueError(f"unsupported chunk compression '{compression}'")
            if len(inner) != usize:
                raise ValueError(f"chunk size {len(inner)} != recorded {usize}")
            if crc and zlib.crc32(inner) != crc:
                raise ValueError("chunk CRC mismatch (data damaged)")
            # an uncompressed chunk's records lie in the file: their offset there
            where = None if at is None else pos + 9 + at
            self._pending = (inner, pos, [], where)

    def _apply(self, rec) -> None:
        if isinstance(rec, McapSchema):
            self.schemas[rec.id] = rec.name
        else:
            self.channels[rec.id] = (rec.topic, self.schemas.get(rec.schema_id, ""), rec.message_encoding,
                                     dict(rec.metadata))

    def _index(self, body: bytes) -> None:
        """A MessageIndex record after the pending chunk (one that does not parse: the chunk's
        records are walked instead)."""
        inner, pos, found, where = self._pending
        ix = parse_message_index(body)
        self._pending = (inner, pos, None if found is None or ix is None else found + [ix], where)

    def _flush_chunk(self) -> None:
        """Split the pending chunk into its records; an error there names the chunk."""
        if self._pending is None:
            return
        inner, pos, indexes, where = self._pending
        self._pending = None
        try:
            if not self._indexed(inner, indexes, where):
                self._records_in(inner)
        except Exception as e:  # as for any damaged record: note it, skip it, go on
            self.problems.append(f"{self.path}: damaged record 0x{OP_CHUNK:02x} at byte {pos} "
                                 f"({type(e).__name__}: {e}); skipped")

    def _indexed(self, inner, indexes: Optional[list], where: Optional[int]) -> bool:
        """Take a chunk's messages as one block located by its message indexes, when the
        index and the records between the messages say exactly what walking the records one
        by one would (else False, nothing changed: the caller walks them)."""
        found = indexed_chunk(inner, indexes) if indexes else None
        if found is None:
            return False
        block, gaps = found
        defs = []  # (offset, schema or channel) between the messages, parsed before anything changes
        for a, b in gaps:
            p = a
            while p < b:
                if p + 9 > b:
                    return False
                op, (length,) = inner[p], struct.unpack_from("<Q", inner, p + 1)
                if p + 9 + length > b or op == OP_MESSAGE:
                    return False
                if op in (OP_SCHEMA, OP_CHANNEL):
                    try:
                        defs.append((p, _definition(op, inner[p + 9:p + 9 + length])))
                    except Exception:  # the walk reports it, with the messages before it
                        return False
                p += 9 + length
        defined = {rec.id: p for p, rec in defs if isinstance(rec, McapChannel)}
        starts = block.start
        for cid in np.unique(block.channel).tolist():
            if cid in self.channels:
                continue
            if cid not in defined or starts[block.channel == cid].min() < defined[cid]:
                return False  # a message before its channel: the walk raises there
        for _, rec in defs:
            self._apply(rec)
        if where is not None:  # the messages where they lie in the file's buffer
            block = Block(self.file, block.log, block.pub, block.channel, block.start + where,
                          block.end + where, padded=True)
        self.sink.add_block(block)
        return True

    def _salvage_chunk(self, partial: bytes) -> None:
        """Read the complete records of an uncompressed chunk that was cut off."""
        try:
            if len(partial) < 32:
                return
            (clen,) = struct.unpack_from("<I", partial, 28)
            comp = bytes(partial[32:32 + clen]).decode()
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
            if op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
                self._record(op, body, pos)
            pos += 9 + length

    def _message(self, body: bytes) -> None:
        cid, _seq, log_time, pub_time = struct.unpack_from("<HIQQ", body, 0)
        if cid not in self.channels:
            raise ValueError(f"message on unknown channel {cid}")
        self.sink.add(log_time, pub_time, cid, bytes(body[22:]))


def _chunk_fields(body) -> tuple[str, Any, int, int, Optional[int]]:
    """A Chunk record's body -> (compression, records (a view of ``body``), uncompressed
    size, uncompressed CRC, offset of the records in ``body``); what mcap's reader raises for a
    body whose lengths do not add up."""
    try:
        _start, _end, usize, crc, clen = struct.unpack_from("<QQQII", body, 0)
        compression = bytes(body[32:32 + clen]).decode("utf-8")
        (rlen,) = struct.unpack_from("<Q", body, 32 + clen)
        at = 32 + clen + 8
        if len(compression.encode()) == clen and at + rlen <= len(body):
            return compression, body[at:at + rlen], usize, crc, at
    except (struct.error, UnicodeDecodeError):
        pass
    chunk = McapChunk.read(ReadDataStream(io.BytesIO(bytes(body))))
    return chunk.compression, chunk.data, chunk.uncompressed_size, chunk.uncompressed_crc, None


def _definition(op: int, body: bytes):
    """A Schema or Channel record's body, parsed."""
    if op == OP_SCHEMA:
        return McapSchema.read(ReadDataStream(io.BytesIO(body)))
    return McapChannel.read(ReadDataStream(io.BytesIO(body)))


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
        scan = _Scan(f, problems)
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

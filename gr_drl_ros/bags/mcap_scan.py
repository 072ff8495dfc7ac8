"""The record-level scan of one MCAP file (:class:`McapScan`), which survives truncation and
damaged records: every problem becomes a line naming the file and what is wrong, every message
that can be read is kept (see "Reading" in :mod:`gr_drl_ros.bags.io`). Split from
:mod:`gr_drl_ros.bags.reader`, which gathers the scans of a bag's files. No rclpy.

The file is read once into a buffer; an uncompressed chunk's messages stay where they lie in
it, located from the chunk's message indexes when these describe the chunk exactly
(:func:`gr_drl_ros.bags.table.indexed_chunk`), else by walking its records one by one.
"""

from __future__ import annotations

import io
import logging
import mmap
import os
import struct
import zlib
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Optional

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.records import Channel as McapChannel
from mcap.records import Chunk as McapChunk
from mcap.records import Schema as McapSchema

from gr_drl_ros.bags.format import (MCAP_MAGIC, OP_CHANNEL, OP_CHUNK, OP_FOOTER, OP_MESSAGE, OP_MESSAGE_INDEX,
                                    OP_SCHEMA)
from gr_drl_ros.bags.table import PAD, Block, MessageSink, indexed_chunk, parse_message_index

log = logging.getLogger(__name__)
CRC_MISMATCH = "chunk CRC mismatch (data damaged)"
#: files from this size on have their chunks' CRCs checked on a second thread (on the 2-core
#: development machine a 1.7k-message bag opened in 5 ms inline and 10 ms with the thread)
CHECK_AHEAD_BYTES = 16 << 20


class McapScan:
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
        self._pending: Optional[tuple] = None  # + where the records lie in the file (None: decompressed),
        # + the chunk's CRC check (a Future of whether it holds, or None: none recorded)
        self._checks: dict[int, Future] = {}  # CRC checks started ahead, by chunk position
        self._checker: Optional[ThreadPoolExecutor] = None
        self.readable = False
        self.file: Optional[np.ndarray] = None  # the file's bytes
        self._padded = False  # whether self.file ends in PAD zero bytes past the file's

    def _read(self) -> memoryview:
        """The file's bytes, once: mapped from the page cache where the system allows it (no
        copy, no fresh memory: on the development VM, first-touching 0.5 GB of new memory for
        a read took 2.1 s against 0.45 s mapped), else read into a buffer with :data:`PAD`
        zero bytes after them. Records are views into it; the messages of an uncompressed
        chunk are decoded where they lie."""
        with open(self.path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size:
                try:
                    mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
                    self.file = np.frombuffer(mm, np.uint8)
                    return memoryview(mm)
                except (OSError, ValueError):  # a file that cannot be mapped is read
                    pass
            buf = np.empty(size + PAD, np.uint8)  # not zeroed first: the read fills it
            got = f.readinto(memoryview(buf)[:size])
        buf[got:] = 0
        self.file, self._padded = buf, True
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
        if n < CHECK_AHEAD_BYTES:  # a thread costs more than it saves on a small file
            self._walk(data, n)
            return
        self._checker = ThreadPoolExecutor(1, thread_name_prefix="mcap-crc")
        try:
            self._walk(data, n)
        finally:
            self._checker.shutdown(wait=True, cancel_futures=True)
            self._checker, self._checks = None, {}

    def _walk(self, data: memoryview, n: int) -> None:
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
            if op == OP_CHUNK and body_end <= n:
                self._check_ahead(data[body_start:body_end], pos)  # while the previous chunk is split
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
            check = self._checks.pop(pos, None)
            if check is None and crc and zlib.crc32(inner) != crc:
                raise ValueError(CRC_MISMATCH)
            # an uncompressed chunk's records lie in the file: their offset there
            where = None if at is None else pos + 9 + at
            self._pending = (inner, pos, [], where, check)

    def _check_ahead(self, body, pos: int) -> None:
        """Start the CRC check of the uncompressed chunk at ``pos`` on the checker thread
        (compressed chunks, and bodies that do not parse, are checked where they are read)."""
        if self._checker is None:
            return
        try:
            compression, records, usize, crc, _ = _chunk_fields(body)
        except Exception:  # reported where the chunk is read
            return
        if compression == "" and crc and len(records) == usize:
            self._checks[pos] = self._checker.submit(lambda: zlib.crc32(records) == crc)

    def _apply(self, rec) -> None:
        if isinstance(rec, McapSchema):
            self.schemas[rec.id] = rec.name
        else:
            self.channels[rec.id] = (rec.topic, self.schemas.get(rec.schema_id, ""), rec.message_encoding,
                                     dict(rec.metadata))

    def _index(self, body: bytes) -> None:
        """A MessageIndex record after the pending chunk (one that does not parse: the chunk's
        records are walked instead)."""
        inner, pos, found, where, check = self._pending
        ix = parse_message_index(body)
        self._pending = (inner, pos, None if found is None or ix is None else found + [ix], where, check)

    def _flush_chunk(self) -> None:
        """Split the pending chunk into its records; an error there names the chunk."""
        if self._pending is None:
            return
        inner, pos, indexes, where, check = self._pending
        self._pending = None
        try:
            if check is not None and not check.result():
                raise ValueError(CRC_MISMATCH)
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
            end = block.end + where
            # a mapped file has no zero bytes after it; the decoders then get a padded copy
            # unless PAD bytes of the file follow the last message (a footer, a summary)
            block = Block(self.file, block.log, block.pub, block.channel, block.start + where, end,
                          padded=self._padded or int(end.max()) + PAD <= len(self.file))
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

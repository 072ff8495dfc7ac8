"""A bag's messages as arrays: :class:`MessageTable` (receive time, send time, topic, where the
CDR bytes lie in one buffer) and :func:`indexed_chunk` (the messages of an MCAP chunk located
from its message index records, checked against the chunk's bytes, without a Python step per
message). No rclpy.

Why: a Python object per message (``BagMessage``, a bytes slice) cost about 8 us, which made
reading a bag six times slower than recognising it (``benchmark offline``, docs/bags.md). The
reader (:mod:`gr_drl_ros.bags.reader`) still walks every record itself wherever the index is
missing or does not describe the chunk exactly, so damaged data is read as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

OP_MESSAGE = 0x05
#: bytes a table's buffer holds after its last message (zeros where nothing else follows), so
#: that a decoder's gather past a short message's end stays inside it
PAD = 64
#: a message record: opcode (1), length (8), channel (2), sequence (4), log time (8), publish time (8)
_HEAD = 9 + 22


def gather(buf: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """(N, width) bytes at ``starts`` of a flat uint8 buffer."""
    return buf[starts[:, None] + np.arange(width)[None, :]]


def value_at(buf: np.ndarray, starts: np.ndarray, dtype: str) -> np.ndarray:
    """(N,) values of a little-endian ``dtype`` at byte offsets ``starts`` of a uint8 buffer
    (a byte gather: faster than reading aligned views per offset class, measured)."""
    dt = np.dtype(dtype)
    return gather(buf, starts, dt.itemsize).view(dt)[:, 0]


def u64_at(buf: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return value_at(buf, starts, "<u8")


def u16_at(buf: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return value_at(buf, starts, "<u2").astype(np.int64)


@dataclass
class Block:
    """Messages whose CDR bytes lie in ``buf[start:end]``; ``channel`` as the file numbers them."""

    buf: np.ndarray  #: uint8
    log: np.ndarray  #: (N,) int64 receive times, ns
    pub: np.ndarray  #: (N,) int64 send times, ns
    channel: np.ndarray  #: (N,) int64
    start: np.ndarray  #: (N,) int64
    end: np.ndarray  #: (N,) int64
    padded: bool = False  #: ``buf`` holds :data:`PAD` bytes after the block's last message


class MessageSink:
    """The messages of one MCAP file in record order: whole chunks as :class:`Block` s, single
    messages (records walked one by one) gathered into blocks of their own."""

    def __init__(self):
        self.blocks: list[Block] = []
        self._loose: list[tuple[int, int, int, bytes]] = []
        self.count = 0

    def add(self, log_time: int, pub_time: int, channel: int, data: bytes) -> None:
        self._loose.append((log_time, pub_time, channel, data))
        self.count += 1

    def add_block(self, block: Block) -> None:
        self._close_loose()
        self.blocks.append(block)
        self.count += len(block.log)

    def _close_loose(self) -> None:
        if not self._loose:
            return
        log, pub, cid, datas = zip(*self._loose)
        size = np.fromiter((len(d) for d in datas), np.int64, len(datas))
        end = np.cumsum(size)
        buf = np.frombuffer(b"".join(datas) + bytes(PAD), np.uint8)
        self.blocks.append(Block(buf, np.asarray(log, np.uint64).astype(np.int64),
                                 np.asarray(pub, np.uint64).astype(np.int64), np.asarray(cid, np.int64),
                                 end - size, end, padded=True))
        self._loose = []

    def finish(self) -> list[Block]:
        self._close_loose()
        return self.blocks


def parse_message_index(body: bytes) -> Optional[tuple[int, np.ndarray]]:
    """A MessageIndex record's body -> (channel id, (K, 2) uint64 (log time, offset)), or None
    when its lengths do not add up."""
    if len(body) < 6:
        return None
    cid = int.from_bytes(body[:2], "little")
    n = int.from_bytes(body[2:6], "little")
    if n % 16 or len(body) != 6 + n:
        return None
    return cid, np.frombuffer(body, "<u8", n // 8, 6).reshape(-1, 2)


def indexed_chunk(inner: bytes, indexes: Sequence[tuple[int, np.ndarray]]):
    """Locate the messages of a chunk's records (``inner``) from its message indexes.

    Returns:
        None when the index does not account for every message record exactly (no index, an
        offset that is not a message record of that channel, overlapping or overrunning
        records): then the records must be walked one by one. Otherwise ``(block, gaps)``:
        the messages in record order (``block.buf`` is ``inner``) and the (start, end) byte
        ranges between them, which hold the chunk's other records (schemas, channels).
    """
    if not indexes:
        return None
    offs = np.concatenate([ix[:, 1] for _, ix in indexes]).astype(np.int64)
    cids = np.concatenate([np.full(len(ix), c, np.int64) for c, ix in indexes])
    n = len(inner)
    if not len(offs) or offs.min() < 0 or offs.max() > n - _HEAD:
        return None
    order = np.argsort(offs, kind="stable")
    offs, cids = offs[order], cids[order]
    buf = np.frombuffer(inner, np.uint8)
    if np.any(buf[offs] != OP_MESSAGE):
        return None
    length = u64_at(buf, offs + 1)
    if np.any(length < 22) or np.any(length > n):
        return None
    ends = offs + 9 + length.astype(np.int64)
    if ends.max() > n or np.any(offs[1:] < ends[:-1]) or np.any(u16_at(buf, offs + 9) != cids):
        return None
    log = u64_at(buf, offs + 15).astype(np.int64)
    pub = u64_at(buf, offs + 23).astype(np.int64)
    lo, hi = np.concatenate([[0], ends]), np.concatenate([offs, [n]])
    gap = hi > lo
    gaps = list(zip(lo[gap].tolist(), hi[gap].tolist()))
    return Block(buf, log, pub, cids, offs + _HEAD, ends), gaps


class MessageTable:
    """Every message of a bag, in receive-time order (ties keep the recorded order), as arrays
    over one buffer holding their CDR bytes: ``log``, ``pub`` (ns), ``stream`` (the reader's
    (topic, type) index), ``start``, ``end``.

    Args:
        files: per file, its blocks in record order and its channel id -> stream index.
    """

    def __init__(self, files: Sequence[tuple[list[Block], dict[int, int]]]):
        # the blocks' buffers, each once (the chunks of a file share its buffer); one buffer
        # with PAD bytes after every block (one file, uncompressed) is used as it is, else they
        # are joined, with PAD zero bytes after them
        bufs: dict[int, tuple[int, np.ndarray]] = {}
        for blocks, _ in files:
            for b in blocks:
                if id(b.buf) not in bufs:
                    bufs[id(b.buf)] = (len(bufs), b.buf)
        alone = len(bufs) == 1 and all(b.padded for blocks, _ in files for b in blocks)
        offsets, at = {}, 0
        for key, (_, buf) in bufs.items():
            offsets[key] = at
            at += len(buf)
        logs, pubs, streams, starts, ends = [], [], [], [], []
        for blocks, stream_of in files:
            lut_keys = np.array(sorted(stream_of), np.int64)
            lut_vals = np.array([stream_of[k] for k in sorted(stream_of)], np.int64)
            for b in blocks:
                logs.append(b.log)
                pubs.append(b.pub)
                # every channel of a block is known (the reader checked), so the lookup finds it
                streams.append(lut_vals[np.searchsorted(lut_keys, b.channel)] if len(b.channel) else b.channel)
                starts.append(b.start + offsets[id(b.buf)])
                ends.append(b.end + offsets[id(b.buf)])
        cat = (lambda xs: np.concatenate(xs) if xs else np.zeros(0, np.int64))
        if alone:
            self.buf = next(iter(bufs.values()))[1]
        else:
            self.buf = np.concatenate([buf for _, buf in bufs.values()] + [np.zeros(PAD, np.uint8)])
        log = cat(logs)
        order = np.argsort(log, kind="stable")
        self.log, self.pub, self.stream = log[order], cat(pubs)[order], cat(streams)[order]
        self.start, self.end = cat(starts)[order], cat(ends)[order]

    def __len__(self) -> int:
        return len(self.log)

    def data(self, i: int) -> bytes:
        """The CDR bytes of message ``i``."""
        return self.buf[self.start[i]:self.end[i]].tobytes()


class Spans:
    """Some messages of a :class:`MessageTable` as a sequence of their CDR bytes, which the
    decoders of :mod:`gr_drl_ros.bags.cdr` also read in place (``buf``, ``start``, ``size``;
    ``buf`` holds :data:`PAD` bytes after the last message)."""

    def __init__(self, buf: np.ndarray, start: np.ndarray, end: np.ndarray):
        self.buf, self.start, self.size = buf, start, end - start

    def __len__(self) -> int:
        return len(self.start)

    def __getitem__(self, i: int) -> bytes:
        a = int(self.start[i])
        return self.buf[a:a + int(self.size[i])].tobytes()

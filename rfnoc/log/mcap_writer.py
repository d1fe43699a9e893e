"""An MCAP writer for many small messages: the bytes :class:`mcap.writer.Writer` writes (zstd chunks,
data CRCs, every index and the summary), with messages framed and indexed by numpy a batch at a time.
The library spends some 15 us per message on record objects, which was most of a long replay's time
(72,000 packets, 5 topics each); the records other than messages and their indexes are still the
library's own (:mod:`mcap.records`).

The layout is the library's to the byte (a test makes the same calls to both): schemas and channels go
into the chunk open when they are registered, metadata and attachments between chunks, and a chunk is
closed after the message that takes it past ``chunk_size`` bytes.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from itertools import chain
from typing import IO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log time, publish time
_HEAD = np.dtype(
    [
        ("opcode", "u1"),
        ("length", "<u8"),
        ("channel", "<u2"),
        ("sequence", "<u4"),
        ("log_time", "<u8"),
        ("publish_time", "<u8"),
    ]
)  # a message record's head (packed)
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel, entries' length


class FastWriter:
    """Write an MCAP file to ``stream`` (opened for writing; the caller closes it): :meth:`start`,
    schemas and channels, messages in time order, metadata, attachments, :meth:`finish`."""

    def __init__(self, stream: IO[bytes], chunk_size: int):
        self._stream, self._chunk_size = stream, chunk_size
        self._pos = 0  # bytes written to the stream
        self._crc = 0  # of the data section
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk = bytearray()
        self._index: dict[int, list[np.ndarray]] = {}  # channel -> [log time, offset in the chunk] rows
        self._first = self._last = 0  # the open chunk's message times
        self._messages = 0  # in the open chunk
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._counts: defaultdict[int, int] = defaultdict(int)
        self._chunks = self._metadata = self._attachments = 0
        self._start = self._end = self._total = 0  # every message's times, and their count

    def _write(self, data: bytes | bytearray) -> None:
        self._crc = zlib.crc32(data, self._crc)
        self._stream.write(data)
        self._pos += len(data)

    def _record(self, record: object, into_chunk: bool = False) -> int:
        """Serialise one of the library's records to the chunk or the stream; returns its length."""
        b = RecordBuilder()
        record.write(b)  # type: ignore[attr-defined]
        data = b.end()
        if into_chunk:
            self._chunk += data
            self._maybe_close_chunk()
        else:
            self._write(data)
        return len(data)

    def start(self, profile: str, library: str) -> None:
        self._write(MAGIC)
        self._record(Header(profile, library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        self._schemas[sid] = Schema(id=sid, data=data, encoding=encoding, name=name)
        self._record(self._schemas[sid], into_chunk=True)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        cid = len(self._channels) + 1
        self._channels[cid] = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                                      metadata={})  # fmt: skip
        self._record(self._channels[cid], into_chunk=True)
        return cid

    def add_message(self, channel_id: int, log_time: int, data: bytes) -> None:
        """A message with publish time = log time and sequence 0."""
        self._start = log_time if self._total == 0 else min(self._start, log_time)
        self._end = max(self._end, log_time)
        self._total += 1
        self._counts[channel_id] += 1
        self._first = log_time if self._messages == 0 else min(self._first, log_time)
        self._last = max(self._last, log_time)
        self._messages += 1
        self._index.setdefault(channel_id, []).append(np.array([[log_time, len(self._chunk)]], dtype=np.int64))
        self._chunk += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id, 0, log_time, log_time)
        self._chunk += data
        self._maybe_close_chunk()

    def add_messages(self, channels: np.ndarray, times: np.ndarray, data: list[bytes]) -> None:
        """Messages ``[M]`` in this order (channel ids, log times in ns, their data), as M calls of
        :meth:`add_message` would write them, framed and indexed by numpy a chunk at a time."""
        M = len(data)
        if M == 0:
            return
        channels, times = np.asarray(channels, dtype=np.int64), np.asarray(times, dtype=np.int64)
        self._start = int(times.min()) if self._total == 0 else min(self._start, int(times.min()))
        self._end = max(self._end, int(times.max()))
        self._total += M
        for cid, n in zip(*np.unique(channels, return_counts=True), strict=True):
            self._counts[int(cid)] += int(n)
        lengths = np.fromiter(map(len, data), dtype=np.int64, count=M)
        heads = np.empty(M, _HEAD)
        heads["opcode"], heads["length"], heads["channel"] = Opcode.MESSAGE, _MESSAGE_FIXED + lengths, channels
        heads["sequence"], heads["log_time"], heads["publish_time"] = 0, times, times
        ends = np.cumsum(_HEAD.itemsize + lengths)  # each message's end, from the batch's start
        i = 0
        while i < M:
            # the library closes a chunk after the message that takes it past chunk_size
            base = int(ends[i - 1]) if i else 0
            room = self._chunk_size - len(self._chunk)
            j = min(max(int(np.searchsorted(ends, base + room, "right")) + 1, i + 1), M)
            self._append(heads[i:j], data[i:j], ends[i:j] - (ends[i] - _HEAD.itemsize - lengths[i]))
            if len(self._chunk) > self._chunk_size:
                self._close_chunk()
            i = j

    def _append(self, heads: np.ndarray, data: list[bytes], ends: np.ndarray) -> None:
        """Messages into the open chunk; ``ends`` their ends from the first one's start."""
        at = len(self._chunk)
        starts = at + ends - (_HEAD.itemsize + heads["length"] - _MESSAGE_FIXED)
        first, last = int(heads["log_time"].min()), int(heads["log_time"].max())
        self._first = first if self._messages == 0 else min(self._first, first)
        self._last = max(self._last, last)
        self._messages += len(data)
        raw = heads.tobytes()
        w = _HEAD.itemsize
        heads_bytes = [raw[k : k + w] for k in range(0, len(raw), w)]
        self._chunk += b"".join(chain.from_iterable(zip(heads_bytes, data, strict=True)))
        for cid in dict.fromkeys(heads["channel"].tolist()):  # in order of first appearance, as the library
            mine = heads["channel"] == cid
            rows = np.column_stack([heads["log_time"][mine].astype(np.int64), starts[mine].astype(np.int64)])
            self._index.setdefault(cid, []).append(rows)

    def _maybe_close_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size:
            self._close_chunk()

    def _close_chunk(self) -> None:
        """Write the open chunk (if it holds a message) and its message indexes; flush the stream, so a
        crash loses at most the chunk being filled."""
        if self._messages == 0:
            return
        self._chunks += 1
        data = bytes(self._chunk)
        packed = zstandard.compress(data)
        chunk = Chunk(compression="zstd", data=packed, message_start_time=self._first, message_end_time=self._last,
                      uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))  # fmt: skip
        start = self._pos
        length = self._record(chunk)
        index = ChunkIndex(message_start_time=self._first, message_end_time=self._last, chunk_start_offset=start,
                           chunk_length=length, message_index_offsets={}, message_index_length=0,
                           compression="zstd", compressed_size=len(packed), uncompressed_size=len(data))  # fmt: skip
        indexes_start = self._pos
        for cid, entries in self._index.items():
            index.message_index_offsets[cid] = self._pos
            body = np.concatenate(entries).astype("<u8").tobytes()
            self._write(_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(body), cid, len(body)) + body)
        index.message_index_length = self._pos - indexes_start
        self._chunk_indexes.append(index)
        self._chunk, self._index, self._messages, self._first, self._last = bytearray(), {}, 0, 0, 0
        self._stream.flush()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._pos
        self._metadata += 1
        length = self._record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        offset = self._pos
        self._attachments += 1
        length = self._record(Attachment(create_time=create_time, log_time=log_time, name=name,
                                         media_type=media_type, data=data))  # fmt: skip
        self._attachment_indexes.append(AttachmentIndex(offset=offset, length=length, create_time=create_time,
                                        log_time=log_time, data_size=len(data), name=name,
                                        media_type=media_type))  # fmt: skip

    def finish(self) -> None:
        """Close the last chunk; write the data end, the summary (schemas, channels, statistics and the
        indexes, each group with its offset), the footer and the closing magic."""
        self._close_chunk()
        self._record(DataEnd(self._crc))
        summary_start = self._pos
        b = RecordBuilder()
        offsets = []
        statistics = Statistics(
            message_count=self._total, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=self._attachments, metadata_count=self._metadata,
            chunk_count=self._chunks, message_start_time=self._start, message_end_time=self._end,
            channel_message_counts=self._counts,
        )  # fmt: skip
        groups = ((Opcode.SCHEMA, list(self._schemas.values())), (Opcode.CHANNEL, list(self._channels.values())),
                  (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                  (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
                  (Opcode.METADATA_INDEX, self._metadata_indexes))  # fmt: skip
        for opcode, records in groups:
            group_start = b.count
            for r in records:
                r.write(b)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + group_start,
                                         group_length=b.count - group_start))  # fmt: skip
        offsets_start = summary_start + b.count
        for o in offsets:
            o.write(b)
        summary = b.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offsets_start), crc)
        self._stream.write(summary)
        self._pos += len(summary)
        b = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=offsets_start, summary_crc=crc).write(b)
        self._stream.write(b.end() + MAGIC)

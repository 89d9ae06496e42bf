"""An MCAP writer for whole streams at a time (MCAP specification, format version 0).

The ``mcap`` package's writer costs about 4 µs of Python per message, which made it slower
than rosbags' writer on the same payloads (benchmarks/README.md). Here a stream's message
records are built in one numpy operation when its payloads have a fixed size, and each chunk
holds the messages of one channel only: a reader that wants one topic in a time window then
decompresses only that topic's chunks (MCAP readers select chunks by time range and by the
channels their message indexes list). Files are read back and validated by the ``mcap``
package (CRCs included), rosbags and mcap-ros2-support in the tests.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, BinaryIO

import numpy as np
import numpy.typing as npt
import zstandard

MAGIC = b"\x89MCAP0\r\n"
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_MESSAGE_INDEX, _CHUNK_INDEX, _ATTACHMENT, _ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
_STATISTICS, _METADATA, _METADATA_INDEX, _SUMMARY_OFFSET, _DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
_MESSAGE_HEADER = 31  # opcode 1 + length 8 + channel 2 + sequence 4 + log time 8 + publish time 8
_RECORD_FIELDS = ("op", "len", "ch", "seq", "log", "pub", "data")
_RECORD_FORMATS = ("u1", "<u8", "<u2", "<u4", "<u8", "<u8")
_RECORD_OFFSETS = (0, 1, 9, 11, 15, 23, 31)


def _string(value: str) -> bytes:
    data = value.encode("utf-8")
    return struct.pack("<I", len(data)) + data


def _string_map(values: Mapping[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in values.items())
    return struct.pack("<I", len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def _message_records(
    channel: int, log_ns: npt.NDArray[np.int64], payloads: Any, fixed_size: int | None, first_sequence: int
) -> tuple[bytes, npt.NDArray[np.int64]]:
    """Message records of one channel, and the offset of each record in the returned bytes."""
    n = len(log_ns)
    seq = (np.arange(n, dtype=np.int64) + first_sequence) & 0xFFFFFFFF
    if fixed_size is not None:
        size = _MESSAGE_HEADER + fixed_size
        dtype = np.dtype(
            {
                "names": list(_RECORD_FIELDS),
                "formats": [*_RECORD_FORMATS, f"V{fixed_size}"],
                "offsets": list(_RECORD_OFFSETS),
                "itemsize": size,
            }
        )
        rec = np.empty(n, dtype=dtype)
        rec["op"], rec["len"], rec["ch"], rec["seq"] = _MESSAGE, size - 9, channel, seq
        rec["log"] = rec["pub"] = log_ns
        joined = b"".join(payloads) if not isinstance(payloads, bytes | memoryview) else payloads
        rec["data"] = np.frombuffer(joined, dtype=f"V{fixed_size}")
        return rec.tobytes(), np.arange(n, dtype=np.int64) * size
    parts = []
    offsets = np.empty(n, dtype=np.int64)
    pos = 0
    pack = struct.Struct("<BQHIQQ").pack
    for i, (t, s, data) in enumerate(zip(log_ns.tolist(), seq.tolist(), payloads, strict=True)):
        parts.append(pack(_MESSAGE, 22 + len(data), channel, s, t, t))
        parts.append(bytes(data))
        offsets[i] = pos
        pos += _MESSAGE_HEADER + len(data)
    return b"".join(parts), offsets


@dataclass
class _ChunkInfo:
    start_ns: int
    end_ns: int
    offset: int
    length: int
    index_offsets: dict[int, int]
    index_length: int
    compressed: int
    uncompressed: int
    compression: str


@dataclass
class McapStreamWriter:
    """Write an MCAP file: schemas and channels, then whole channels' messages, then finish."""

    f: BinaryIO
    library: str
    profile: str = "ros2"
    compression: str = "zstd"
    chunk_bytes: int = 256 * 1024
    _pos: int = 0
    _crc: int = 0
    _schemas: list[bytes] = field(default_factory=list)
    _channels: list[bytes] = field(default_factory=list)
    _chunks: list[_ChunkInfo] = field(default_factory=list)
    _counts: dict[int, int] = field(default_factory=dict)
    _attachments: list[bytes] = field(default_factory=list)
    _metadata: list[bytes] = field(default_factory=list)
    _span: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.compression not in ("zstd", ""):
            raise ValueError(f"compression {self.compression!r}: expected 'zstd' or ''")
        self._zstd = zstandard.ZstdCompressor(level=3)
        self._write(MAGIC + _record(_HEADER, _string(self.profile) + _string(self.library)))

    def _write(self, data: bytes) -> int:
        start = self._pos
        self.f.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)
        return start

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        rec = _record(
            _SCHEMA, struct.pack("<H", sid) + _string(name) + _string(encoding) + struct.pack("<I", len(data)) + data
        )
        self._schemas.append(rec)
        self._write(rec)
        return sid

    def add_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str]) -> int:
        cid = len(self._channels) + 1
        body = struct.pack("<HH", cid, schema_id) + _string(topic) + _string(message_encoding) + _string_map(metadata)
        rec = _record(_CHANNEL, body)
        self._channels.append(rec)
        self._counts[cid] = 0
        self._write(rec)
        return cid

    def add_messages(
        self,
        channel: int,
        log_ns: npt.ArrayLike,
        payloads: Sequence[Any] | bytes | memoryview,
        fixed_size: int | None = None,
        first_sequence: int = 0,
    ) -> None:
        """Messages of one channel, written as chunks of that channel only.

        ``payloads`` is a list of message payloads, or with ``fixed_size`` one buffer of
        ``len(log_ns)`` payloads of that size. Sequence numbers count from ``first_sequence``.
        """
        t = np.asarray(log_ns, dtype=np.int64)
        if len(t) == 0:
            return
        records, offsets = _message_records(channel, t, payloads, fixed_size, first_sequence)
        ends = np.r_[offsets[1:], len(records)]
        start = 0
        while start < len(t):
            # The chunk's first message goes in whatever its size; then as many as fit.
            limit = offsets[start] + self.chunk_bytes
            stop = max(start + 1, int(np.searchsorted(ends, limit, side="right")))
            chunk_offsets = offsets[start:stop] - offsets[start]
            self._chunk(records[offsets[start] : ends[stop - 1]], {channel: (t[start:stop], chunk_offsets)})
            start = stop
        self._counts[channel] += len(t)
        self._span.extend((int(t.min()), int(t.max())))

    def _chunk(self, records: bytes, index: Mapping[int, tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]]) -> None:
        """One chunk, then one MessageIndex per channel in it (``index``: channel -> times, offsets)."""
        t_min = min(int(t.min()) for t, _ in index.values())
        t_max = max(int(t.max()) for t, _ in index.values())
        data = self._zstd.compress(records) if self.compression else records
        head = struct.pack("<QQQI", t_min, t_max, len(records), zlib.crc32(records))
        body = head + _string(self.compression) + struct.pack("<Q", len(data))
        chunk_start = self._write(struct.pack("<BQ", _CHUNK, len(body) + len(data)) + body)
        self._write(data)
        chunk_length = self._pos - chunk_start
        index_offsets: dict[int, int] = {}
        index_start = self._pos
        for channel, (t, offsets) in index.items():
            entries = np.column_stack([t, offsets]).astype("<u8").tobytes()
            index_offsets[channel] = self._write(
                _record(_MESSAGE_INDEX, struct.pack("<HI", channel, len(entries)) + entries)
            )
        self._chunks.append(
            _ChunkInfo(
                t_min,
                t_max,
                chunk_start,
                chunk_length,
                index_offsets,
                self._pos - index_start,
                len(data),
                len(records),
                self.compression,
            )
        )

    def add_paired_messages(
        self, channels: tuple[int, int], log_ns: npt.ArrayLike, buffers: tuple[Any, Any], sizes: tuple[int, int]
    ) -> None:
        """Two channels with the same times and fixed-size payloads (a pose stream and its /tf
        mirror), interleaved record by record in shared chunks: identical values sit side by
        side, so the mirror compresses to almost nothing."""
        t = np.asarray(log_ns, dtype=np.int64)
        n = len(t)
        if n == 0:
            return
        names, formats, offsets = [], [], []
        base = 0
        for j, size in enumerate(sizes):
            for name, fmt, off in zip(_RECORD_FIELDS, (*_RECORD_FORMATS, f"V{size}"), _RECORD_OFFSETS, strict=True):
                names.append(f"{name}{j}")
                formats.append(fmt)
                offsets.append(base + off)
            base += _MESSAGE_HEADER + size
        rec = np.empty(n, dtype=np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": base}))
        seq = np.arange(n, dtype=np.int64) & 0xFFFFFFFF
        for j, (channel, buf, size) in enumerate(zip(channels, buffers, sizes, strict=True)):
            rec[f"op{j}"], rec[f"len{j}"], rec[f"ch{j}"], rec[f"seq{j}"] = (
                _MESSAGE,
                _MESSAGE_HEADER - 9 + size,
                channel,
                seq,
            )
            rec[f"log{j}"] = rec[f"pub{j}"] = t
            rec[f"data{j}"] = np.frombuffer(buf, dtype=f"V{size}")
        records = rec.tobytes()
        per_chunk = max(1, self.chunk_bytes // base)
        first_offset = (0, _MESSAGE_HEADER + sizes[0])
        for start in range(0, n, per_chunk):
            stop = min(n, start + per_chunk)
            rel = np.arange(stop - start, dtype=np.int64) * base
            index = {ch: (t[start:stop], rel + first_offset[j]) for j, ch in enumerate(channels)}
            self._chunk(records[start * base : stop * base], index)
        for channel in channels:
            self._counts[channel] += n
        self._span.extend((int(t.min()), int(t.max())))

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time_ns: int, create_time_ns: int) -> None:
        body = struct.pack("<QQ", log_time_ns, create_time_ns) + _string(name) + _string(media_type)
        body += struct.pack("<Q", len(data)) + data
        body += struct.pack("<I", zlib.crc32(body))
        rec = _record(_ATTACHMENT, body)
        offset = self._write(rec)
        index = struct.pack("<QQQQQ", offset, len(rec), log_time_ns, create_time_ns, len(data))
        self._attachments.append(_record(_ATTACHMENT_INDEX, index + _string(name) + _string(media_type)))

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        rec = _record(_METADATA, _string(name) + _string_map(values))
        offset = self._write(rec)
        self._metadata.append(_record(_METADATA_INDEX, struct.pack("<QQ", offset, len(rec)) + _string(name)))

    def finish(self) -> None:
        """Write the data end, the summary (with statistics and indexes) and the footer."""
        self._write(_record(_DATA_END, struct.pack("<I", self._crc)))
        summary_start = self._pos
        groups: list[tuple[int, int, int]] = []
        parts: list[tuple[int, list[bytes]]] = [(_SCHEMA, self._schemas), (_CHANNEL, self._channels)]
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in self._counts.items())
        stats = struct.pack(
            "<QHIIII",
            sum(self._counts.values()),
            len(self._schemas),
            len(self._channels),
            len(self._attachments),
            len(self._metadata),
            len(self._chunks),
        )
        stats += struct.pack("<QQ", min(self._span, default=0), max(self._span, default=0))
        stats += struct.pack("<I", len(counts)) + counts
        parts.append((_STATISTICS, [_record(_STATISTICS, stats)]))
        parts.append((_CHUNK_INDEX, [self._chunk_index(c) for c in self._chunks]))
        parts.append((_ATTACHMENT_INDEX, self._attachments))
        parts.append((_METADATA_INDEX, self._metadata))
        summary = bytearray()
        for opcode, records in parts:
            if records:
                groups.append((opcode, summary_start + len(summary), sum(len(r) for r in records)))
                summary += b"".join(records)
        offsets_start = summary_start + len(summary)
        for opcode, start, length in groups:
            summary += _record(_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, start, length))
        footer_head = struct.pack("<BQQQ", _FOOTER, 20, summary_start, offsets_start)
        crc = zlib.crc32(footer_head, zlib.crc32(bytes(summary)))
        self.f.write(bytes(summary) + footer_head + struct.pack("<I", crc) + MAGIC)

    @staticmethod
    def _chunk_index(c: _ChunkInfo) -> bytes:
        index_map = b"".join(struct.pack("<HQ", ch, off) for ch, off in c.index_offsets.items())
        body = struct.pack("<QQQQ", c.start_ns, c.end_ns, c.offset, c.length)
        body += struct.pack("<I", len(index_map)) + index_map + struct.pack("<Q", c.index_length)
        return _record(_CHUNK_INDEX, body + _string(c.compression) + struct.pack("<QQ", c.compressed, c.uncompressed))

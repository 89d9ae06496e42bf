"""CDR (XCDR1, little endian) encoding, hand-packed for speed.

Two tools: :class:`FixedLayout` for messages whose every variable-size part (strings, sequence
lengths) is a constant of the stream, encoded and decoded for a whole stream at once as a numpy
structured array; and :class:`CdrWriter` / :class:`CdrReader` for the rest, one message at a
time. Both follow the rules rosbags' serializer follows (tests assert byte identity): a 4-byte
encapsulation header ``00 01 00 00``, then each primitive aligned to its own size relative to
the end of that header, strings as ``uint32`` length (including the NUL) + bytes + NUL.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

ENCAPSULATION = b"\x00\x01\x00\x00"
_HEADER_LEN = len(ENCAPSULATION)

_SIZES = {"u1": 1, "i4": 4, "u4": 4, "i8": 8, "f8": 8}
_STRUCT = {"u1": "B", "i4": "i", "u4": "I", "i8": "q", "f8": "d"}


def _padding(pos: int, size: int) -> int:
    return (-pos) % size


@dataclass
class FixedLayout:
    """A message layout of constants and fixed-size columns, built field by field in CDR order."""

    _template: bytearray = field(default_factory=lambda: bytearray(ENCAPSULATION))
    _columns: list[tuple[str, str, int]] = field(default_factory=list)

    def _align(self, size: int) -> None:
        self._template.extend(b"\x00" * _padding(len(self._template) - _HEADER_LEN, size))

    def const_u32(self, value: int) -> FixedLayout:
        self._align(4)
        self._template.extend(struct.pack("<I", value))
        return self

    def const_string(self, value: str) -> FixedLayout:
        data = value.encode("utf-8") + b"\x00"
        self.const_u32(len(data))
        self._template.extend(data)
        return self

    def column(self, name: str, code: str) -> FixedLayout:
        """A per-message value, ``code`` one of ``u1 i4 u4 i8 f8``."""
        size = _SIZES[code]
        self._align(size)
        self._columns.append((name, code, len(self._template)))
        self._template.extend(b"\x00" * size)
        return self

    def header(self, frame_id: str) -> FixedLayout:
        """``std_msgs/Header``: stamp (``sec`` int32, ``nanosec`` uint32) and a constant frame id."""
        return self.column("stamp.sec", "i4").column("stamp.nanosec", "u4").const_string(frame_id)

    @property
    def size(self) -> int:
        return len(self._template)

    @property
    def dtype(self) -> np.dtype[Any]:
        return np.dtype(
            {
                "names": [c[0] for c in self._columns],
                "formats": ["<" + c[1] for c in self._columns],
                "offsets": [c[2] for c in self._columns],
                "itemsize": self.size,
            }
        )

    @property
    def struct(self) -> struct.Struct:
        """A ``struct`` format that unpacks one message's columns, in layout order."""
        fmt, pos = ["<"], 0
        for _, code, offset in self._columns:
            fmt.append(f"{offset - pos}x{_STRUCT[code]}")
            pos = offset + _SIZES[code]
        return struct.Struct("".join(fmt))

    @property
    def column_names(self) -> list[str]:
        return [c[0] for c in self._columns]

    def encode(self, columns: dict[str, npt.ArrayLike], count: int) -> bytes:
        """All messages of a stream, concatenated; message ``i`` is ``[i * size, (i + 1) * size)``."""
        raw = np.frombuffer(bytes(self._template) * count, dtype=np.uint8).copy()
        rows = raw.view(self.dtype)
        for name, value in columns.items():
            rows[name] = value
        return raw.tobytes()

    def decode(self, data: bytes | bytearray | memoryview) -> np.ndarray[Any, np.dtype[Any]]:
        """Decode concatenated messages of this layout into a structured array."""
        if len(data) % self.size:
            raise ValueError(f"{len(data)} bytes is not a whole number of {self.size}-byte messages")
        return np.frombuffer(data, dtype=self.dtype)

    def _constant_mask(self) -> npt.NDArray[np.bool_]:
        mask = np.ones(self.size, dtype=bool)
        for _, code, offset in self._columns:
            mask[offset : offset + _SIZES[code]] = False
        return mask

    def matches(self, payload: bytes | memoryview) -> bool:
        """Whether a payload has this layout's length and constant bytes (frame id, counts)."""
        return len(payload) == self.size and self.first_mismatch(payload) < 0

    def first_mismatch(self, data: bytes | memoryview) -> int:
        """Index of the first of concatenated messages whose constant bytes differ (-1: none)."""
        rows = np.frombuffer(data, dtype=np.uint8).reshape(-1, self.size)
        mask = self._constant_mask()
        template = np.frombuffer(bytes(self._template), dtype=np.uint8)[mask]
        bad = np.flatnonzero((rows[:, mask] != template).any(axis=1))
        return int(bad[0]) if bad.size else -1


class CdrWriter:
    """Encode one message field by field."""

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def _align(self, size: int) -> None:
        self.buf.extend(b"\x00" * _padding(len(self.buf) - _HEADER_LEN, size))

    def _put(self, code: str, value: int | float) -> None:
        self._align(_SIZES[code])
        self.buf.extend(struct.pack("<" + _STRUCT[code], value))

    def u8(self, value: int) -> None:
        self._put("u1", value)

    def i32(self, value: int) -> None:
        self._put("i4", value)

    def u32(self, value: int) -> None:
        self._put("u4", value)

    def i64(self, value: int) -> None:
        self._put("i8", value)

    def f64(self, value: float) -> None:
        self._put("f8", value)

    def string(self, value: str) -> None:
        data = value.encode("utf-8") + b"\x00"
        self.u32(len(data))
        self.buf.extend(data)

    def header(self, t_ns: int, frame_id: str) -> None:
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        self.i32(sec)
        self.u32(nanosec)
        self.string(frame_id)

    def f64_sequence(self, values: npt.ArrayLike) -> None:
        arr = np.ascontiguousarray(values, dtype="<f8")
        self.u32(arr.size)
        if arr.size:
            self._align(8)
            self.buf.extend(arr.tobytes())

    def string_sequence(self, values: list[str] | tuple[str, ...]) -> None:
        self.u32(len(values))
        for v in values:
            self.string(v)

    def bytes_sequence(self, data: bytes) -> None:
        self.u32(len(data))
        self.buf.extend(data)

    def getvalue(self) -> bytes:
        return bytes(self.buf)


class CdrReader:
    """Decode one message field by field; raises ``ValueError`` on truncated data."""

    def __init__(self, data: bytes | memoryview) -> None:
        self.data = memoryview(data)
        if bytes(self.data[:2]) != ENCAPSULATION[:2]:
            raise ValueError(f"not little-endian CDR: encapsulation {bytes(self.data[:4]).hex()}")
        self.pos = _HEADER_LEN

    def _get(self, code: str) -> Any:
        size = _SIZES[code]
        self.pos += _padding(self.pos - _HEADER_LEN, size)
        if self.pos + size > len(self.data):
            raise ValueError(f"message truncated at byte {self.pos}")
        (value,) = struct.unpack_from("<" + _STRUCT[code], self.data, self.pos)
        self.pos += size
        return value

    def u8(self) -> int:
        return int(self._get("u1"))

    def i32(self) -> int:
        return int(self._get("i4"))

    def u32(self) -> int:
        return int(self._get("u4"))

    def i64(self) -> int:
        return int(self._get("i8"))

    def f64(self) -> float:
        return float(self._get("f8"))

    def string(self) -> str:
        n = self.u32()
        if n == 0 or self.pos + n > len(self.data):
            raise ValueError(f"bad string length {n} at byte {self.pos}")
        text = bytes(self.data[self.pos : self.pos + n - 1]).decode("utf-8")
        self.pos += n
        return text

    def header(self) -> tuple[int, str]:
        sec = self.i32()
        nanosec = self.u32()
        return sec * 1_000_000_000 + nanosec, self.string()

    def f64_sequence(self) -> tuple[float, ...]:
        n = self.u32()
        if n == 0:
            return ()
        self.pos += _padding(self.pos - _HEADER_LEN, 8)
        end = self.pos + 8 * n
        if end > len(self.data):
            raise ValueError(f"sequence of {n} float64 truncated at byte {self.pos}")
        values = struct.unpack_from(f"<{n}d", self.data, self.pos)
        self.pos = end
        return tuple(values)

    def string_sequence(self) -> tuple[str, ...]:
        return tuple(self.string() for _ in range(self.u32()))

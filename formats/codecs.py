"""Per-kind CDR codecs: a stream's arrays to MCAP payloads, and payloads back to records.

Fixed-size kinds (poses, gaze, pupil, rays, frames, blinks, fixations) are encoded for the
whole stream in one numpy operation; kinds with strings or sequences go message by message.
Every payload is byte-identical to what rosbags' ``serialize_cdr`` produces for the same
message (tested), so any ROS 2 tool reads it.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.formats.cdr import CdrReader, CdrWriter, FixedLayout
from gazelog.formats.kinds import ColumnType, KindSpec, StreamKind

NS = 1_000_000_000
_POSE_FIELDS = ("x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")
#: The standard fixed-size message types: their fields after the header (they carry no device time).
_STANDARD_FIELDS: dict[StreamKind, tuple[str, ...]] = {
    StreamKind.POSE: _POSE_FIELDS,
    StreamKind.POINT: ("x_m", "y_m", "z_m"),
}
_LAYOUT_CODE = {ColumnType.INT64: "i8", ColumnType.FLOAT64: "f8"}


class Payloads(Sequence[bytes | memoryview]):
    """The encoded messages of one stream: fixed-size slices of one buffer, or a list."""

    def __init__(self, items: list[bytes] | None = None, *, buffer: bytes = b"", size: int = 0) -> None:
        self._items = items
        self._buffer = memoryview(buffer)
        self._size = size

    @property
    def fixed_size(self) -> int:
        """The size of every payload when they share one buffer, else 0."""
        return self._size if self._items is None else 0

    @property
    def buffer(self) -> memoryview:
        return self._buffer

    def __len__(self) -> int:
        if self._items is not None:
            return len(self._items)
        return len(self._buffer) // self._size if self._size else 0

    def __getitem__(self, i: int) -> bytes | memoryview:  # type: ignore[override]
        if self._items is not None:
            return self._items[i]
        return self._buffer[i * self._size : (i + 1) * self._size]

    def __iter__(self) -> Iterator[bytes | memoryview]:
        return (self[i] for i in range(len(self)))


def _stamps(t_ns: npt.NDArray[np.int64]) -> dict[str, npt.NDArray[np.int64]]:
    sec, nanosec = np.divmod(t_ns, NS)
    return {"stamp.sec": sec, "stamp.nanosec": nanosec}


@dataclass(frozen=True)
class StreamCodec:
    """Encoder and decoder of one stream's messages (its kind, frame id and joint names)."""

    spec: KindSpec
    frame_id: str
    joints: tuple[str, ...] = ()

    @cached_property
    def layout(self) -> FixedLayout | None:
        """The fixed layout of this stream's messages, or ``None`` when they vary in size."""
        kind = self.spec.kind
        if kind in _STANDARD_FIELDS:
            layout = FixedLayout().header(self.frame_id)
            for name in _STANDARD_FIELDS[kind]:
                layout.column(name, "f8")
            return layout
        if not self.spec.is_custom_msg or any(c.type not in _LAYOUT_CODE for c in self.spec.columns):
            return None
        layout = FixedLayout().header(self.frame_id).column("t_device_ns", "i8")
        for col in self.spec.columns:
            layout.column(col.name, _LAYOUT_CODE[col.type])
        return layout

    @cached_property
    def _struct(self) -> Any:
        assert self.layout is not None
        return self.layout.struct

    # -- encoding -----------------------------------------------------------------------
    def encode(
        self, t_ns: npt.NDArray[np.int64], t_device_ns: npt.NDArray[np.int64], columns: dict[str, Any]
    ) -> Payloads:
        """Encode every sample of a stream (arrays already validated)."""
        layout = self.layout
        if layout is not None:
            values: dict[str, Any] = {**_stamps(t_ns), **columns}
            if self.spec.kind not in _STANDARD_FIELDS:
                values["t_device_ns"] = t_device_ns
            return Payloads(buffer=layout.encode(values, len(t_ns)), size=layout.size)
        if self.spec.kind is StreamKind.JOINT_STATE:
            return Payloads([self._encode_joint_state(t_ns, columns, i) for i in range(len(t_ns))])
        return Payloads([self._encode_variable(t_ns, t_device_ns, columns, i) for i in range(len(t_ns))])

    def _encode_joint_state(self, t_ns: npt.NDArray[np.int64], columns: dict[str, Any], i: int) -> bytes:
        w = CdrWriter()
        w.header(int(t_ns[i]), self.frame_id)
        w.string_sequence(self.joints)
        for name in ("position_rad", "velocity_rad_s", "effort_nm"):
            w.f64_sequence(columns[name][i])
        return w.getvalue()

    def _encode_variable(
        self, t_ns: npt.NDArray[np.int64], t_device_ns: npt.NDArray[np.int64], columns: dict[str, Any], i: int
    ) -> bytes:
        w = CdrWriter()
        w.header(int(t_ns[i]), self.frame_id)
        w.i64(int(t_device_ns[i]))
        for col in self.spec.columns:
            value = columns[col.name][i]
            if col.type is ColumnType.INT64:
                w.i64(int(value))
            elif col.type is ColumnType.FLOAT64:
                w.f64(float(value))
            else:
                w.string(str(value))
        return w.getvalue()

    # -- decoding -----------------------------------------------------------------------
    def decode(self, payload: bytes | memoryview, t_device_ns: int | None = None) -> Any:
        """One payload to the kind's record. Standard types carry no device time: pass it."""
        kind = self.spec.kind
        record: Any = self.spec.record
        if self.layout is not None:
            if len(payload) != self.layout.size:
                raise ValueError(f"{len(payload)}-byte message, expected {self.layout.size} bytes")
            sec, nanosec, *rest = self._struct.unpack_from(payload)
            t = sec * NS + nanosec
            if kind in _STANDARD_FIELDS:
                return record(t, t if t_device_ns is None else t_device_ns, *rest)
            return record(t, *rest)
        r = CdrReader(payload)
        t, _frame = r.header()
        if kind is StreamKind.JOINT_STATE:
            r.string_sequence()
            fields = (r.f64_sequence(), r.f64_sequence(), r.f64_sequence())
            return record(t, t if t_device_ns is None else t_device_ns, *fields)
        values: list[Any] = [t, r.i64()]
        for col in self.spec.columns:
            if col.type is ColumnType.INT64:
                values.append(r.i64())
            elif col.type is ColumnType.FLOAT64:
                values.append(r.f64())
            else:
                values.append(r.string())
        return record(*values)

    def frame_mismatch(self, payloads: Sequence[bytes | memoryview]) -> int:
        """Index of the first payload whose frame id (or other constant part) is not the stream's (-1: none)."""
        layout = self.layout
        if layout is not None:
            return layout.first_mismatch(b"".join(payloads)) if payloads else -1
        for i, p in enumerate(payloads):
            if CdrReader(p).header()[1] != self.frame_id:
                return i
        return -1

    def decode_columns(self, payloads: Sequence[bytes | memoryview]) -> dict[str, Any]:
        """Many payloads to column arrays (``t_ns`` plus the kind's columns)."""
        layout = self.layout
        if layout is not None and all(len(p) == layout.size for p in payloads):
            rows = layout.decode(b"".join(payloads))
            out: dict[str, Any] = {
                "t_ns": rows["stamp.sec"].astype(np.int64) * NS + rows["stamp.nanosec"].astype(np.int64)
            }
            for name in self.spec.column_names:
                out[name] = np.ascontiguousarray(rows[name])
            return out
        recs = [self.decode(p) for p in payloads]
        cols: dict[str, Any] = {"t_ns": np.array([r[0] for r in recs], dtype=np.int64)}
        for j, col in enumerate(self.spec.columns, start=2):
            vals = [r[j] for r in recs]
            if col.type is ColumnType.INT64:
                cols[col.name] = np.array(vals, dtype=np.int64)
            elif col.type is ColumnType.FLOAT64:
                cols[col.name] = np.array(vals, dtype=np.float64)
            else:
                cols[col.name] = list(vals)
        return cols


def tf_layout(parent: str, child: str) -> FixedLayout:
    """``tf2_msgs/TFMessage`` with one ``TransformStamped`` from ``parent`` to ``child``."""
    layout = FixedLayout().const_u32(1).header(parent).const_string(child)
    for name in _POSE_FIELDS:
        layout.column(name, "f8")
    return layout


def encode_tf(parent: str, child: str, t_ns: npt.NDArray[np.int64], columns: dict[str, Any]) -> Payloads:
    """The ``/tf`` messages mirroring a pose stream, one transform per sample."""
    layout = tf_layout(parent, child)
    values = {**_stamps(t_ns), **{k: columns[k] for k in _POSE_FIELDS}}
    return Payloads(buffer=layout.encode(values, len(t_ns)), size=layout.size)

"""Content digests: one sha256 per stream over its samples, the same from Parquet and from MCAP.

The digest covers the synchronised time and every payload column of the kind, in column
order, in a canonical byte form: int64 and float64 little endian (every NaN as the quiet NaN
``0x7ff8000000000000``), strings as UTF-8 each followed by a NUL byte, float lists as a uint32
count followed by the float64 values. The device time is not covered: standard message types
such as ``PoseStamped`` have no field for it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from gazelog.formats.kinds import ColumnType, KindSpec

_CANONICAL_NAN = np.array([0x7FF8000000000000], dtype="<u8").view("<f8")[0]


def _float_bytes(values: Any) -> bytes:
    arr = np.array(values, dtype="<f8")
    arr[np.isnan(arr)] = _CANONICAL_NAN
    return arr.tobytes()


def _string_bytes(values: Iterable[Any]) -> bytes:
    return b"".join(str(v).encode("utf-8") + b"\x00" for v in values)


def _list_bytes(values: Iterable[Any]) -> bytes:
    parts = []
    for v in values:
        arr = np.asarray(v, dtype="<f8")
        parts.append(np.array([arr.size], dtype="<u4").tobytes() + _float_bytes(arr))
    return b"".join(parts)


def content_digest(spec: KindSpec, t_ns: Any, columns: Mapping[str, Any]) -> str:
    """Hex sha256 of a stream's samples (``columns`` holds the kind's payload columns)."""
    h = hashlib.sha256()
    h.update(np.asarray(t_ns, dtype="<i8").tobytes())
    for col in spec.columns:
        values = columns[col.name]
        if col.type is ColumnType.INT64:
            h.update(np.asarray(values, dtype="<i8").tobytes())
        elif col.type is ColumnType.FLOAT64:
            h.update(_float_bytes(values))
        elif col.type is ColumnType.STRING:
            h.update(_string_bytes(values))
        else:
            h.update(_list_bytes(values))
    return h.hexdigest()


def file_sha256(path: Any, chunk_bytes: int = 1 << 20) -> str:
    """Hex sha256 of a file, read in chunks (bounded memory for large video files)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk_bytes):
            h.update(block)
    return h.hexdigest()

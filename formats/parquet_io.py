"""Parquet tables: one file per (kind, session), written from the same arrays as the MCAP."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from gazelog.formats.inputs import StreamData
from gazelog.formats.kinds import STREAM_COLUMN, TIME_COLUMN, ColumnType, KindSpec
from gazelog.formats.manifest import FORMAT_VERSION

ROW_GROUP_ROWS = 65_536
TABLE_FILE = "part-0.parquet"


def table_dir(kind: str, session_id: str) -> str:
    """The hive partition folder of a kind's table for one session, relative to the dataset."""
    return f"tables/{kind}/session={session_id}"


def schema_metadata(spec: KindSpec, session_id: str, streams: Sequence[StreamData]) -> dict[bytes, bytes]:
    info = {
        s.id: {
            "frame_id": s.frame_id,
            "child_frame_id": s.child_frame_id,
            "device": s.device,
            "clock": s.clock,
            "participant": s.participant,
            "rate_hz": s.rate_hz,
            "joints": list(s.joints),
        }
        for s in streams
    }
    units = {"t": "ns since the Unix epoch (UTC)", "t_device_ns": "ns"}
    units.update({c.name: c.unit for c in spec.columns if c.unit})
    meta = {
        "gazelog.format_version": FORMAT_VERSION,
        "gazelog.kind": spec.kind.value,
        "gazelog.session": session_id,
        "gazelog.units": json.dumps(units),
        "gazelog.streams": json.dumps(info),
    }
    return {k.encode(): v.encode() for k, v in meta.items()}


def build_table(spec: KindSpec, session_id: str, streams: Sequence[StreamData]) -> pa.Table:
    """All streams of one kind in one session, sorted by (stream, t)."""
    schema = spec.arrow_schema().with_metadata(schema_metadata(spec, session_id, streams))
    ordered = sorted(streams, key=lambda s: s.id)
    t = np.concatenate([s.t_ns for s in ordered]) if ordered else np.zeros(0, np.int64)
    arrays: list[pa.Array] = [
        pa.array(t, type=pa.int64()).cast(pa.timestamp("ns", tz="UTC")),
        pa.array(np.concatenate([s.t_device_ns for s in ordered]) if ordered else t, type=pa.int64()),
        pa.DictionaryArray.from_arrays(
            pa.array(np.repeat(np.arange(len(ordered), dtype=np.int32), [s.count for s in ordered]), pa.int32()),
            pa.array([s.id for s in ordered], pa.string()),
        ),
    ]
    for col in spec.columns:
        parts = [s.columns[col.name] for s in ordered]
        if col.type is ColumnType.STRING:
            values: list[str] = [v for p in parts for v in p]
            arrays.append(pa.array(values, pa.string()).dictionary_encode())
        elif col.type is ColumnType.FLOAT64_LIST:
            arrays.append(pa.array([list(v) for p in parts for v in p], pa.list_(pa.float64())))
        else:
            dtype = np.int64 if col.type is ColumnType.INT64 else np.float64
            arrays.append(pa.array(np.concatenate(parts) if parts else np.zeros(0, dtype), col.type.arrow))
    return pa.Table.from_arrays(arrays, schema=schema)


def write_table(table: pa.Table, spec: KindSpec, path: Path) -> None:
    """Write with the settings measured best for these tables (see the reference notes)."""
    dictionary = [STREAM_COLUMN] + [c.name for c in spec.columns if c.type is ColumnType.STRING]
    encoding: dict[str, str] = {TIME_COLUMN: "DELTA_BINARY_PACKED", "t_device_ns": "DELTA_BINARY_PACKED"}
    for c in spec.columns:
        if c.type is ColumnType.FLOAT64:
            encoding[c.name] = "BYTE_STREAM_SPLIT"
        elif c.type is ColumnType.INT64:
            encoding[c.name] = "DELTA_BINARY_PACKED"
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(
        table,
        path,
        compression="zstd",
        use_dictionary=dictionary,
        column_encoding=encoding,
        row_group_size=ROW_GROUP_ROWS,
        write_statistics=True,
        write_page_checksum=True,
    )


def table_columns(table: pa.Table, spec: KindSpec) -> dict[str, Any]:
    """A table (one stream's rows) back to the arrays the digest is computed from."""
    out: dict[str, Any] = {"t_ns": table.column(TIME_COLUMN).cast(pa.int64()).to_numpy()}
    for col in spec.columns:
        arr = table.column(col.name)
        if col.type is ColumnType.STRING:
            out[col.name] = arr.cast(pa.string()).to_pylist()
        elif col.type is ColumnType.FLOAT64_LIST:
            out[col.name] = arr.to_pylist()
        else:
            out[col.name] = arr.to_numpy()
    return out

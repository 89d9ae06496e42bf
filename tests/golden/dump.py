"""A normalised, JSON-ready dump of a gazelog dataset, read back through the public reader.

Shared by ``make_golden.py`` (which writes ``expected.json`` from it) and ``tests/test_golden.py``
(which compares the dump of the committed dataset with ``expected.json``). The dump holds every
value a reader can see: the manifest (without the library version strings), the Parquet rows
and decoded MCAP records of every stream, the ``/tf`` and ``/tf_static`` messages, the video
images (as sha256s), camera info and gaze overlay of every video MCAP, the MCAP metadata and
attachments, the schemas and channels of every MCAP file, the Parquet file schemas, and two
``aligned()`` views.

Normalisation: timestamps are int ns, NaN is the string ``"NaN"`` (±inf ``"Infinity"`` /
``"-Infinity"``), tuples are lists, bytes are ``{"size", "sha256"}``. Exact float values are kept
(JSON round-trips Python floats exactly), except in the ``aligned()`` views, whose values are
rounded to 12 significant digits (interpolation arithmetic may change in the last bits).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

import gazelog

#: The ``aligned()`` views in the dump: (streams, rate_hz).
ALIGNED_VIEWS: tuple[tuple[tuple[str, ...], float], ...] = (
    (("p1/head", "p1/gaze"), 50.0),
    (("p1/trials", "p1/events", "robot/joints"), 50.0),
)
#: Manifest fields that name the library version, not the data.
VOLATILE_MANIFEST_KEYS = ("created_by",)
SIGNIFICANT_DIGITS = 12


def sha256(data: bytes | bytearray | memoryview) -> str:
    return hashlib.sha256(bytes(data)).hexdigest()


def plain(value: Any) -> Any:
    """Any decoded value as plain JSON values (see the module doc)."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        if math.isnan(f):
            return "NaN"
        if math.isinf(f):
            return "Infinity" if f > 0 else "-Infinity"
        return f
    if isinstance(value, bytes | bytearray | memoryview):
        return {"size": len(value), "sha256": sha256(value)}
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if hasattr(value, "_asdict"):
        return plain(value._asdict())
    if isinstance(value, list | tuple | np.ndarray):
        return [plain(v) for v in value]
    if hasattr(value, "__slots__"):  # mcap_ros2's decoded messages
        return {s: plain(getattr(value, s)) for s in value.__slots__}
    raise TypeError(f"cannot dump a {type(value).__name__}: {value!r}")


def rounded(value: Any) -> Any:
    """:func:`plain`, with floats rounded to :data:`SIGNIFICANT_DIGITS` significant digits."""
    out = plain(value)
    if isinstance(out, float):
        return float(f"{out:.{SIGNIFICANT_DIGITS}g}")
    return out


def arrow_rows(table: pa.Table) -> dict[str, Any]:
    """Rows of an arrow table as ``{"columns": names, "values": rows}``: timestamps as int ns,
    dictionary strings decoded."""
    cols: list[list[Any]] = []
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_timestamp(col.type):
            col = col.cast(pa.int64())
        elif pa.types.is_dictionary(col.type):
            col = col.cast(col.type.value_type)
        cols.append(col.to_pylist())
    return {"columns": list(table.column_names),
            "values": [[plain(c[i]) for c in cols] for i in range(table.num_rows)]}


def stream_messages(messages: Any) -> dict[str, Any]:
    """Decoded stream messages (``Message`` tuples of one stream) as ``{"topics", "streams",
    "fields", "values"}``, one row ``[log_time_ns, *record]`` per message."""
    msgs = list(messages)
    fields = ["log_time_ns", *(msgs[0].record._fields if msgs else ())]
    return {
        "topics": sorted({m.topic for m in msgs}),
        "streams": sorted({str(m.stream) for m in msgs}),
        "fields": fields,
        "values": [[m.log_time_ns, *plain(list(m.record))] for m in msgs],
    }


def parquet_schema(path: Path) -> dict[str, Any]:
    """A Parquet file's arrow schema: fields (name, type, nullable, metadata) and schema metadata."""
    schema = pq.read_schema(path)
    fields = [
        f"{f.name}: {f.type}" + ("" if f.nullable else " not null")
        + "".join(f" {k.decode()}={v.decode()}" for k, v in sorted((f.metadata or {}).items()))
        for f in schema
    ]
    meta: dict[str, Any] = {}
    for k, v in (schema.metadata or {}).items():
        key = k.decode()
        if key == "ARROW:schema":  # pyarrow's own serialised copy of the schema
            continue
        text = v.decode()
        meta[key] = json.loads(text) if key in ("gazelog.units", "gazelog.streams") else text
    return {"fields": fields, "metadata": meta}


def mcap_summary(path: Path) -> dict[str, Any]:
    """An MCAP file's profile, schemas (name, encoding, sha256 of the text) and channels with counts."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        assert summary is not None, f"{path} has no summary"
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        schemas = {s.id: s for s in summary.schemas.values()}
        channels = []
        qos: dict[str, str] = {}
        for ch in sorted(summary.channels.values(), key=lambda c: c.topic):
            sc = schemas.get(ch.schema_id)
            meta = dict(sorted(ch.metadata.items()))
            if "offered_qos_profiles" in meta:  # long YAML, the same for many channels: stored once
                text = meta["offered_qos_profiles"]
                key = "qos:" + sha256(text.encode())[:12]
                qos[key] = text
                meta["offered_qos_profiles"] = key
            channels.append({
                "topic": ch.topic, "message_encoding": ch.message_encoding,
                "schema": sc.name if sc else None, "metadata": meta,
                "message_count": int(counts.get(ch.id, 0)),
            })
        return {
            "profile": header.profile,
            "qos_profiles": dict(sorted(qos.items())),
            "schemas": {s.name: {"encoding": s.encoding, "sha256": sha256(s.data)}
                        for s in sorted(schemas.values(), key=lambda s: s.name)},
            "channels": channels,
            "attachment_count": summary.statistics.attachment_count if summary.statistics else None,
            "metadata_count": summary.statistics.metadata_count if summary.statistics else None,
        }


def decoded_mcap_messages(path: Path, topics: list[str] | None = None) -> list[dict[str, Any]]:
    """Every message of an MCAP file decoded with mcap_ros2, in log-time order."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, msg, decoded in reader.iter_decoded_messages(topics=topics, log_time_order=True):
            out.append({"topic": channel.topic, "log_time_ns": msg.log_time, "sequence": msg.sequence,
                        "message": plain(decoded)})
    return out


def _aligned(ds: Any, session: str, streams: tuple[str, ...], rate_hz: float) -> dict[str, Any]:
    df = ds.aligned(session, rate_hz=rate_hz, streams=list(streams))
    columns: dict[str, list[Any]] = {}
    for name in df.columns:
        col = df[name]
        if col.dtype.kind in "fiub":
            columns[name] = [rounded(v) for v in col.to_numpy()]
        else:
            # Strings and objects: missing is None whichever way pandas stores it (None or NaN).
            columns[name] = [None if v is None or (isinstance(v, float) and math.isnan(v)) else plain(v)
                             for v in col.to_numpy(dtype=object)]
    return {
        "session": session, "streams": list(streams), "rate_hz": rate_hz,
        "t_ns": [int(v) for v in df.index.as_unit("ns").asi8],
        "column_order": [str(c) for c in df.columns],
        "columns": columns,
    }


def dump_dataset(root: str | Path) -> dict[str, Any]:
    """The normalised dump of the dataset at ``root`` (see the module doc)."""
    root = Path(root)
    ds = gazelog.open_dataset(root)
    manifest = ds.manifest.to_json()
    for key in VOLATILE_MANIFEST_KEYS:
        manifest.pop(key, None)
    out: dict[str, Any] = {"manifest": plain(manifest), "sessions": {}}
    for info in ds.sessions:
        sid = info.id
        streams: dict[str, Any] = {}
        for st in sorted(info.streams, key=lambda s: s.id):
            table = ds.table(st.kind, sessions=[sid], streams=[st.id], output="arrow")
            entry: dict[str, Any] = {
                "kind": st.kind,
                "rows": arrow_rows(table),
                "messages": stream_messages(ds.messages(sid, streams=[st.id])),
            }
            if st.video is not None:
                video_path = ds.path(st.video)
                entry["video"] = {
                    "path": st.video,
                    "images": [{"t_ns": im.t_ns, "format": im.format, "size": len(im.data), "sha256": sha256(im.data)}
                               for im in ds.video_frames(sid, st.id)],
                    "mcap": mcap_summary(video_path),
                    "messages": [m for m in decoded_mcap_messages(video_path)
                                 if not m["topic"].endswith("/image/compressed")],
                }
            streams[st.id] = entry
        stream_topics = {st.topic for st in info.streams}
        summary = mcap_summary(ds.path(info.mcap))
        other_topics = [c["topic"] for c in summary["channels"] if c["topic"] not in stream_topics]
        other = [
            {"topic": m.topic, "stream": m.stream, "log_time_ns": m.log_time_ns, "message": plain(m.record)}
            for m in ds.messages(sid, topics=other_topics)
        ] if other_topics else []
        tables = {
            f["kind"]: parquet_schema(ds.path(f["path"]))
            for f in sorted(info.files, key=lambda f: f["path"]) if f["role"] == "table"
        }
        out["sessions"][sid] = {
            "streams": streams,
            "other_messages": other,
            "mcap": summary,
            "mcap_metadata": ds.mcap_metadata(sid),
            "attachments": {name: {"size": len(data), "sha256": sha256(data)}
                            for name, data in sorted(ds.attachments(sid).items())},
            "tables": tables,
            "aligned": [_aligned(ds, sid, names, rate) for names, rate in ALIGNED_VIEWS],
        }
    # One JSON round trip, so the dump compares equal to a loaded expected.json.
    result: dict[str, Any] = json.loads(json.dumps(out, allow_nan=False))
    return result


#: Containers whose one-line JSON is at most this long are written on one line.
LINE_CHARS = 100


def _format(value: Any, indent: int) -> str:
    flat = json.dumps(value, sort_keys=True, ensure_ascii=False, allow_nan=False)
    scalars = isinstance(value, list) and all(not isinstance(v, dict | list) for v in value)
    if not isinstance(value, dict | list) or not value or len(flat) <= LINE_CHARS or scalars:
        return flat
    pad = " " * (indent + 1)
    if isinstance(value, list):
        items = [pad + _format(v, indent + 1) for v in value]
        return "[\n" + ",\n".join(items) + "\n" + " " * indent + "]"
    items = [pad + json.dumps(k, ensure_ascii=False) + ": " + _format(value[k], indent + 1) for k in sorted(value)]
    return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"


def to_text(dump: dict[str, Any]) -> str:
    """The dump as ``expected.json`` stores it: sorted keys, indented, with every short container
    and every list of scalars (a row, a record) on one line, so diffs show whole rows."""
    return _format(dump, 0) + "\n"

"""Reading datasets: the manifest first, then Parquet tables (lazy, projected) and MCAP messages
(through the MCAP index, decoded into typed records)."""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from gazelog.errors import CorruptFileError, MissingFileError, NotFoundError, UsageError
from gazelog.formats.cdr import CdrReader
from gazelog.formats.codecs import StreamCodec
from gazelog.formats.commit import load_committed_manifest
from gazelog.formats.kinds import SESSION_COLUMN, STREAM_COLUMN, TIME_COLUMN, StreamKind, kind_spec
from gazelog.formats.manifest import Manifest, SessionInfo, StreamInfo
from gazelog.formats.mcap_io import image_topic


class Message(NamedTuple):
    """One decoded MCAP message: a gazelog record for stream topics, a ROS message otherwise."""

    topic: str
    stream: str | None
    log_time_ns: int
    record: Any


class VideoImage(NamedTuple):
    t_ns: int
    format: str
    data: bytes


_MCAP_ERRORS: tuple[type[BaseException], ...] = (struct.error, EOFError, ValueError, KeyError)


def _mcap_errors() -> tuple[type[BaseException], ...]:
    from mcap.exceptions import McapError

    return (McapError, *_MCAP_ERRORS)


class DatasetReader:
    """A dataset opened for reading. The manifest is loaded and checked on open."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.root = Path(path)
        self.manifest: Manifest = load_committed_manifest(self.root)
        #: Open MCAP readers by path, with the (size, mtime) they were opened at: parsing the
        #: summary of a long session costs tens of ms, so it is read once, not per query.
        self._mcap: dict[Path, tuple[Any, Any, tuple[int, int]]] = {}

    def __enter__(self) -> DatasetReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the MCAP files this reader keeps open (it reopens them when needed)."""
        for f, _reader, _key in self._mcap.values():
            f.close()
        self._mcap.clear()

    def __del__(self) -> None:
        # A dataset dropped without close() must not leak file handles.
        if "_mcap" in self.__dict__:
            self.close()

    def __repr__(self) -> str:
        return f"<gazelog dataset {str(self.root)!r}: {len(self.sessions)} sessions>"

    # -- the manifest ------------------------------------------------------------------
    @property
    def sessions(self) -> tuple[SessionInfo, ...]:
        return tuple(sorted(self.manifest.sessions, key=lambda s: s.id))

    @property
    def study(self) -> dict[str, Any]:
        return self.manifest.study

    def session(self, session_id: str) -> SessionInfo:
        for s in self.manifest.sessions:
            if s.id == session_id:
                return s
        raise NotFoundError("session", session_id, available=[s.id for s in self.sessions])

    def streams(self, session: str | None = None, *, kind: StreamKind | str | None = None) -> list[StreamInfo]:
        """Streams of one session (or of all), optionally of one kind."""
        sessions = [self.session(session)] if session is not None else list(self.sessions)
        want = None if kind is None else kind_spec(kind).kind.value
        return [st for s in sessions for st in s.streams if want is None or st.kind == want]

    def path(self, rel: str) -> Path:
        return self.root / rel

    # -- Parquet -----------------------------------------------------------------------
    def _table_files(self, kind: str, sessions: Sequence[str] | None) -> list[Path]:
        chosen = self.sessions if sessions is None else [self.session(s) for s in sessions]
        files = []
        for s in chosen:
            for f in s.files:
                if f["role"] == "table" and f.get("kind") == kind:
                    p = self.root / f["path"]
                    if not p.is_file():
                        raise MissingFileError("missing: the manifest lists this table file", path=p)
                    files.append(p)
        return files

    def table(
        self,
        kind: StreamKind | str,
        *,
        columns: Sequence[str] | None = None,
        sessions: Sequence[str] | None = None,
        streams: Sequence[str] | None = None,
        start_ns: int | None = None,
        stop_ns: int | None = None,
        filters: Any = None,
        output: Literal["pandas", "arrow", "batches"] = "pandas",
    ) -> Any:
        """One kind's table over the chosen sessions, reading only the columns asked for.

        ``filters`` is a pyarrow expression or a list of ``(column, op, value)`` tuples;
        ``streams`` and the half-open window ``[start_ns, stop_ns)`` are added to it.
        ``output`` is a pandas DataFrame, a pyarrow Table, or ``"batches"``: an iterator of
        pyarrow RecordBatches read as it is consumed (bounded memory for long recordings).
        """
        spec = kind_spec(kind)
        files = self._table_files(spec.kind.value, sessions)
        schema = spec.arrow_schema().append(pa.field(SESSION_COLUMN, pa.string()))
        if columns is not None:
            unknown = [c for c in columns if c not in schema.names]
            if unknown:
                raise NotFoundError(f"column of table {spec.kind.value!r}", unknown[0], available=schema.names)
        expr = _filter_expression(filters, streams, start_ns, stop_ns)
        if output == "batches":
            return self._batches(spec.kind.value, files, schema, columns, expr)
        if not files:
            table = schema.empty_table()
            table = table.select(list(columns)) if columns is not None else table
        else:
            base = self.root / "tables" / spec.kind.value
            try:
                ds = self._parquet_dataset(base, files, schema)
                table = ds.to_table(columns=list(columns) if columns is not None else None, filter=expr)
            except (pa.ArrowInvalid, OSError) as exc:
                raise self._corrupt_table(files, exc) from None
        return table.to_pandas() if output == "pandas" else table

    @staticmethod
    def _parquet_dataset(base: Path, files: Sequence[Path], schema: pa.Schema) -> Any:
        return pads.dataset(
            [str(p) for p in files],
            schema=schema,
            format="parquet",
            partitioning=pads.partitioning(pa.schema([(SESSION_COLUMN, pa.string())]), flavor="hive"),
            partition_base_dir=str(base),
        )

    def _batches(
        self, kind: str, files: Sequence[Path], schema: pa.Schema, columns: Sequence[str] | None, expr: Any
    ) -> Iterator[pa.RecordBatch]:
        if not files:
            return
        try:
            ds = self._parquet_dataset(self.root / "tables" / kind, files, schema)
            yield from ds.to_batches(columns=list(columns) if columns is not None else None, filter=expr)
        except (pa.ArrowInvalid, OSError) as exc:
            raise self._corrupt_table(files, exc) from None

    def _corrupt_table(self, files: Iterable[Path], exc: Exception) -> Exception:
        for p in files:
            try:
                # The whole file, not just the footer: a damaged data page fails only on read.
                pq.ParquetFile(p).read()
            except (pa.ArrowInvalid, OSError) as inner:
                return CorruptFileError(p, detail=f"not a readable Parquet file ({inner})")
        return CorruptFileError(self.root / "tables", detail=str(exc))

    # -- MCAP --------------------------------------------------------------------------
    def _open_mcap(self, path: Path) -> Any:
        """A seeking reader with its summary loaded. Generators may share it: the reader seeks
        before every chunk it reads and yields only between chunks."""
        if not path.is_file():
            raise MissingFileError("missing: the manifest lists this MCAP file", path=path)
        stat = path.stat()
        key = (stat.st_size, stat.st_mtime_ns)
        cached = self._mcap.get(path)
        if cached is not None and cached[2] == key:
            return cached[1]
        if cached is not None:
            cached[0].close()
        from mcap.reader import make_reader

        f = open(path, "rb")  # noqa: SIM115 - kept open for later queries; close() closes it
        try:
            reader = make_reader(f)
            reader.get_summary()
        except _mcap_errors() as exc:
            f.close()
            raise CorruptFileError(path, detail=f"cannot read the MCAP summary ({type(exc).__name__}: {exc})") from None
        self._mcap[path] = (f, reader, key)
        return reader

    def messages(
        self,
        session: str,
        *,
        topics: Sequence[str] | None = None,
        streams: Sequence[str] | None = None,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[Message]:
        """Messages of the session MCAP in log-time order within ``[start_ns, stop_ns)``."""
        info = self.session(session)
        by_topic = {s.topic: s for s in info.streams}
        wanted: list[str] | None = None
        if streams is not None:
            wanted = [info.stream(s).topic for s in streams]
        if topics is not None:
            wanted = (wanted or []) + list(topics)
        path = self.root / info.mcap
        reader = self._open_mcap(path)
        codecs = {t: (_codec(s), s, info.clock(s.clock)) for t, s in by_topic.items()}
        generic: dict[Any, Any] = {}
        try:
            it = reader.iter_messages(topics=wanted, starting_at=start_ns, ending_before=stop_ns)
            for schema, channel, msg in it:
                topic = channel.topic
                if topic in codecs:
                    codec, st, clock = codecs[topic]
                    if codec.spec.is_custom_msg:
                        record = codec.decode(msg.data)
                    else:
                        # Standard types have no device-time field: invert the clock model.
                        t_dev = int(clock.to_device(np.array([msg.log_time]))[0])
                        record = codec.decode(msg.data, t_dev)
                    yield Message(topic, st.id, msg.log_time, record)
                else:
                    yield Message(topic, None, msg.log_time, _decode_generic(generic, schema, channel, msg))
        except _mcap_errors() as exc:
            raise CorruptFileError(path, detail=f"{type(exc).__name__}: {exc}") from None

    def video_frames(
        self, session: str, stream: str, *, start_ns: int | None = None, stop_ns: int | None = None
    ) -> Iterator[VideoImage]:
        """The encoded images of a video stream (from its video MCAP), in time order."""
        st = self.session(session).stream(stream)
        if st.video is None:
            raise NotFoundError(f"video file of stream {stream!r}", stream, available=[])
        path = self.root / st.video
        reader = self._open_mcap(path)
        try:
            for _, _, msg in reader.iter_messages(
                topics=[image_topic(st.topic)], starting_at=start_ns, ending_before=stop_ns
            ):
                r = CdrReader(msg.data)
                r.header()
                fmt = r.string()
                n = r.u32()
                yield VideoImage(msg.log_time, fmt, bytes(r.data[r.pos : r.pos + n]))
        except _mcap_errors() as exc:
            raise CorruptFileError(path, detail=f"{type(exc).__name__}: {exc}") from None

    def mcap_metadata(self, session: str) -> dict[str, dict[str, str]]:
        reader = self._open_mcap(self.root / self.session(session).mcap)
        return {m.name: dict(m.metadata) for m in reader.iter_metadata()}

    def attachments(self, session: str) -> dict[str, bytes]:
        reader = self._open_mcap(self.root / self.session(session).mcap)
        return {a.name: bytes(a.data) for a in reader.iter_attachments()}


def _codec(st: StreamInfo) -> StreamCodec:
    return StreamCodec(kind_spec(st.kind), st.frame_id, st.joints)


def _decode_generic(cache: dict[Any, Any], schema: Any, channel: Any, msg: Any) -> Any:
    """Decode a non-stream topic from its schema; ``cache`` belongs to one open file, since
    the factory caches decoders by schema id and schema ids are only unique within a file."""
    if channel.id not in cache:
        if "factory" not in cache:
            from mcap_ros2.decoder import DecoderFactory

            cache["factory"] = DecoderFactory()
        cache[channel.id] = cache["factory"].decoder_for(channel.message_encoding, schema)
    decoder = cache[channel.id]
    return decoder(msg.data) if decoder is not None else msg.data


def _filter_expression(filters: Any, streams: Sequence[str] | None, start_ns: int | None, stop_ns: int | None) -> Any:
    parts = []
    if filters is not None:
        if isinstance(filters, pads.Expression):
            parts.append(filters)
        elif isinstance(filters, list):
            parts.append(pq.filters_to_expression(filters))
        else:
            raise UsageError(f"filters must be a pyarrow expression or a list of tuples, not {type(filters).__name__}")
    if streams is not None:
        parts.append(pads.field(STREAM_COLUMN).isin(list(streams)))
    ts = pa.timestamp("ns", tz="UTC")
    if start_ns is not None:
        parts.append(pads.field(TIME_COLUMN) >= pa.scalar(int(start_ns), pa.int64()).cast(ts))
    if stop_ns is not None:
        parts.append(pads.field(TIME_COLUMN) < pa.scalar(int(stop_ns), pa.int64()).cast(ts))
    if not parts:
        return None
    expr = parts[0]
    for p in parts[1:]:
        expr = expr & p
    return expr

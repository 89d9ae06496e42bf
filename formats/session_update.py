"""Updating a committed session: add, replace or remove streams, and keep everything else.

An update is a commit of the same session id (SPEC §2.4, "Updating a session"). The streams it
keeps are read back from the session's tables, the session MCAP's other content (static
transforms, attachments, converter metadata records, pass-through channels) from the session
MCAP, and both files are rewritten with the normal writer. Video MCAPs cannot change in an
update, so they are hard-linked into the stage as they are and keep their manifest entries.
"""

from __future__ import annotations

import copy
import os
import shutil
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc

from gazelog.clock import ClockModel, identity_clock
from gazelog.errors import CorruptFileError, InvalidDataError, MissingFileError, NotFoundError, UsageError
from gazelog.formats.cdr import CdrReader
from gazelog.formats.commit import commit_units, dataset_lock, discard_stage, new_stage
from gazelog.formats.inputs import StreamData
from gazelog.formats.kinds import STREAM_COLUMN, ColumnType, KindSpec, StreamKind, kind_spec
from gazelog.formats.manifest import Manifest, SessionInfo, StreamInfo
from gazelog.formats.mcap_io import TF_STATIC_TOPIC, TF_TOPIC, Attachment, PassThroughChannel, StaticTransform
from gazelog.formats.parquet_io import table_columns
from gazelog.formats.reader import DatasetReader
from gazelog.formats.session_files import SessionContent, session_units, write_session_files
from gazelog.formats.typestore import MESSAGE_ENCODING, SCHEMA_ENCODING
from gazelog.formats.writer import REFERENCE_CLOCK, RESERVED_METADATA_PREFIX, session_stream

if TYPE_CHECKING:
    from gazelog.formats.writer import DatasetWriter

__all__ = ["SessionUpdate"]

_CLOCK_RECORD = RESERVED_METADATA_PREFIX + "clock."


@dataclass(frozen=True)
class _McapContent:
    """What the session MCAP holds besides the streams and their ``/tf`` mirror."""

    static_transforms: tuple[StaticTransform, ...]
    attachments: tuple[Attachment, ...]
    #: The converter's metadata records (gazelog's own are regenerated from the manifest).
    metadata: dict[str, dict[str, str]]
    passthrough: tuple[PassThroughChannel, ...]
    #: Clock ids in the order of their ``gazelog.clock.*`` records (the manifest sorts them).
    clock_order: tuple[str, ...] = ()


class SessionUpdate:
    """Add, replace (remove, then add) or remove streams of a session that is in the dataset.

    Use as a context manager: a clean exit commits, an exception discards the update. Nothing
    is read or written before :meth:`commit`, and a failure leaves the dataset as it was.
    """

    def __init__(self, dataset: DatasetWriter, session_id: str) -> None:
        manifest = dataset.manifest()
        base = next((s for s in manifest.sessions if s.id == session_id), None)
        if base is None:
            raise NotFoundError("session", session_id, available=sorted(s.id for s in manifest.sessions))
        self.dataset = dataset
        self.id = session_id
        self._base = base
        self._kept: dict[str, StreamInfo] = {s.id: s for s in base.streams}
        self._added: dict[str, StreamData] = {}
        self._clocks: dict[str, ClockModel] = {c.clock_id: c for c in base.clocks}
        if REFERENCE_CLOCK not in self._clocks:
            # As in SessionWriter, the reference clock is always there; it is listed once a stream uses it.
            self._clocks[REFERENCE_CLOCK] = identity_clock(REFERENCE_CLOCK, "the session's reference clock")
        self.committed: SessionInfo | None = None
        self._discarded = False

    # -- collecting -------------------------------------------------------------------
    @property
    def stream_ids(self) -> tuple[str, ...]:
        """The session's stream ids as they will be after the update, sorted."""
        return tuple(sorted([*self._kept, *self._added]))

    def add_stream(
        self, kind: StreamKind | str, stream_id: str, t_ns: npt.ArrayLike, columns: Mapping[str, Any], **info: Any
    ) -> StreamData:
        """Add a stream, as :meth:`SessionWriter.add_stream` does; an existing id must be removed first."""
        self._check_open()
        if stream_id in self._kept or stream_id in self._added:
            raise InvalidDataError(
                "stream id",
                found=repr(stream_id),
                expected="a stream id not in the session (remove_stream it first to replace it)",
            )
        data = session_stream(
            kind,
            stream_id,
            t_ns,
            columns,
            info,
            clocks=self._clocks,
            participants=self._base.participants,
            known=[*self._kept, *self._added],
            clocks_expected=f"one of the session's clocks {sorted(self._clocks)}",
            known_expected="streams of the session (kept, or added in this update before it)",
        )
        self._added[stream_id] = data
        return data

    def remove_stream(self, stream_id: str) -> None:
        """Remove a stream; a video stream with a video MCAP and a stream others derive from stay."""
        self._check_open()
        if stream_id not in self._kept and stream_id not in self._added:
            raise NotFoundError(f"stream in session {self.id!r}", stream_id, available=self.stream_ids)
        old = self._kept.get(stream_id)
        if old is not None and old.video is not None:
            raise UsageError(
                f"stream {stream_id!r} has a video MCAP ({old.video}); an update keeps video files as they are, "
                "so it cannot remove the stream (write the session again with overwrite=True instead)",
                path=self.dataset.root,
            )
        dependants = sorted(
            sid
            for sid, refs in [
                *((s.id, s.derived_from) for s in self._kept.values()),
                *((s.id, s.derived_from) for s in self._added.values()),
            ]
            if sid != stream_id and stream_id in refs
        )
        if dependants:
            raise UsageError(
                f"stream {stream_id!r} cannot be removed: {dependants} name it in derived_from (remove them first)",
                path=self.dataset.root,
            )
        self._kept.pop(stream_id, None)
        self._added.pop(stream_id, None)

    # -- committing -------------------------------------------------------------------
    def __enter__(self) -> SessionUpdate:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is not None:
            self._discarded = True
            self._added.clear()
        elif self.committed is None and not self._discarded:
            self.commit()

    def _check_open(self) -> None:
        if self.committed is not None or self._discarded:
            state = "committed" if self.committed is not None else "discarded"
            raise UsageError(f"the update of session {self.id!r} is already {state}", path=self.dataset.root)

    def _changed(self) -> bool:
        return bool(self._added) or len(self._kept) != len(self._base.streams)

    def commit(self) -> SessionInfo:
        """Write the updated session and make it visible; any failure leaves the dataset as it was."""
        self._check_open()
        if not self._changed():
            # Nothing to write: the session stays exactly as committed.
            self.committed = self._base
            return self._base
        root = self.dataset.root
        content = self._content()
        stage = new_stage(root, self.id)
        try:
            videos = _link_videos(root, stage, self._base)
            info = self._session_info(write_session_files(stage, content, f"gazelog {_version()}"), videos)
            with dataset_lock(root):
                units = session_units(self.id, info.files) | session_units(self.id, self._base.files)
                commit_units(
                    root,
                    stage,
                    units=sorted(units),
                    session_id=self.id,
                    new_files=info.files,
                    update=lambda current: self._updated(current, info),
                )
            self.committed = info
        finally:
            discard_stage(root, stage)
        return info

    def _content(self) -> SessionContent:
        """The session as it will be: kept streams from the tables, the rest of the MCAP as it is."""
        with DatasetReader(self.dataset.root) as reader:
            self._check_unchanged(reader.manifest)
            study_id = str(reader.manifest.study.get("id", ""))
            kept = _read_streams(reader, self.id, list(self._kept.values()))
        mcap = _read_mcap_content(self.dataset.root / self._base.mcap, {s.topic for s in self._base.streams})
        streams = [*kept, *self._added.values()]
        if not streams:
            raise InvalidDataError(f"session {self.id!r}", found="no streams left", expected="at least one stream")
        taken = {pt.topic for pt in mcap.passthrough}
        for s in self._added.values():
            if s.topic in taken:
                raise InvalidDataError(
                    f"stream {s.id!r} topic", found=s.topic, expected="a topic not used by a pass-through channel"
                )
        used = {s.clock for s in streams}
        # Every clock stays; the reference clock only while a stream uses it (SPEC §6.3). The
        # records keep their order in the file; a clock without one goes last.
        clocks = [c for c in self._clocks.values() if c.clock_id != REFERENCE_CLOCK or c.clock_id in used]
        order = {cid: i for i, cid in enumerate(mcap.clock_order)}
        clocks.sort(key=lambda c: order.get(c.clock_id, len(order)))
        prov = self._base.provenance
        return SessionContent(
            session_id=self.id,
            study_id=study_id,
            participants=self._base.participants,
            streams=streams,
            videos=[],
            clocks=clocks,
            static_transforms=mcap.static_transforms,
            attachments=mcap.attachments,
            mcap_metadata=mcap.metadata,
            sources=prov.get("sources", []),
            metadata=self._base.metadata,
            converter=prov["converter"],
            converter_version=prov["converter_version"],
            options=prov.get("options", {}),
            passthrough=mcap.passthrough,
        )

    def _session_info(self, written: SessionInfo, videos: Sequence[dict[str, Any]]) -> SessionInfo:
        """The written session with the linked videos and the original provenance put back."""
        for st in written.streams:
            old = self._kept.get(st.id)
            if old is not None and (st.content_sha256, st.sample_count) != (old.content_sha256, old.sample_count):
                raise CorruptFileError(
                    self.dataset.root / f"tables/{st.kind}/session={self.id}",
                    detail=f"the rows of stream {st.id!r} do not match its content_sha256 in the manifest",
                )
        streams = tuple(
            replace(st, video=self._kept[st.id].video if st.id in self._kept else None) for st in written.streams
        )
        files = (
            *(f for f in written.files if f["role"] == "mcap"),
            *videos,
            *(f for f in written.files if f["role"] != "mcap"),
        )
        return replace(written, streams=streams, files=files, provenance=copy.deepcopy(self._base.provenance))

    def _check_unchanged(self, manifest: Manifest) -> None:
        """Refuse to commit over a session another writer changed (or removed) since the update began."""
        now = next((s for s in manifest.sessions if s.id == self.id), None)
        if now is None:
            raise NotFoundError("session", self.id, available=sorted(s.id for s in manifest.sessions))
        if now.to_json() != self._base.to_json():
            raise UsageError(
                f"session {self.id!r} was changed by another writer since this update began; start it again",
                path=self.dataset.root,
            )

    def _updated(self, current: Manifest | None, info: SessionInfo) -> Manifest:
        if current is None:
            raise NotFoundError("session", self.id, available=[])
        self._check_unchanged(current)
        return self.dataset._updated(current, info, overwrite=True)


def _version() -> str:
    from gazelog import __version__

    return __version__


# -- reading what is kept ---------------------------------------------------------------------
def _read_streams(reader: DatasetReader, session_id: str, infos: Sequence[StreamInfo]) -> list[StreamData]:
    """The kept streams, each kind's table read once (only the kept streams' rows)."""
    by_kind: dict[str, list[StreamInfo]] = {}
    for st in infos:
        by_kind.setdefault(st.kind, []).append(st)
    out: list[StreamData] = []
    for kind, group in sorted(by_kind.items()):
        spec = kind_spec(kind)
        table = reader.table(kind, sessions=[session_id], streams=[st.id for st in group], output="arrow")
        ids = table.column(STREAM_COLUMN).cast(pa.string())
        for st in group:
            out.append(_stream_data(spec, st, table.filter(pc.equal(ids, st.id))))
    return out


def _stream_data(spec: KindSpec, st: StreamInfo, rows: pa.Table) -> StreamData:
    """One stream's rows back to the arrays it was written from, with its manifest facts."""
    cols = table_columns(rows, spec)
    t_ns = np.asarray(cols.pop("t_ns"), dtype=np.int64)
    for col in spec.columns:
        if col.type is ColumnType.FLOAT64_LIST:
            # As prepare_stream stores them: one tuple of floats per cell.
            cols[col.name] = [tuple(float(v) for v in cell) for cell in cols[col.name]]
    return StreamData(
        spec=spec,
        id=st.id,
        t_ns=t_ns,
        t_device_ns=np.asarray(rows.column("t_device_ns").to_numpy(), dtype=np.int64),
        columns=cols,
        device=st.device,
        clock=st.clock,
        frame_id=st.frame_id,
        participant=st.participant,
        rate_hz=st.rate_hz,
        child_frame_id=st.child_frame_id,
        joints=st.joints,
        derived_from=st.derived_from,
        metadata=dict(st.metadata),
    )


def _read_mcap_content(path: Path, stream_topics: set[str]) -> _McapContent:
    """Static transforms, attachments, converter records and pass-through channels of a session MCAP.

    ``stream_topics`` are every stream topic of the session before the update: a removed
    stream's channel is dropped, not taken for a pass-through channel.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    if not path.is_file():
        raise MissingFileError("missing: the manifest lists this MCAP file", path=path)
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise CorruptFileError(path, detail="the MCAP file has no summary section")
            others = sorted(
                (c for c in summary.channels.values() if c.topic not in stream_topics and c.topic != TF_TOPIC),
                key=lambda c: c.id,
            )
            messages: dict[int, list[Any]] = {c.id: [] for c in others}
            if others:
                for _, channel, msg in reader.iter_messages(topics=[c.topic for c in others]):
                    messages[channel.id].append(msg)
            static: list[StaticTransform] = []
            passthrough: list[PassThroughChannel] = []
            for c in others:
                if c.topic == TF_STATIC_TOPIC:
                    static += [tr for msg in messages[c.id] for tr in _static_transforms(msg.data)]
                else:
                    passthrough.append(_passthrough(path, c, summary.schemas.get(c.schema_id), messages[c.id]))
            attachments = tuple(Attachment(a.name, bytes(a.data), a.media_type) for a in reader.iter_attachments())
            records = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    except (McapError, struct.error, EOFError, ValueError, KeyError) as exc:
        raise CorruptFileError(path, detail=f"{type(exc).__name__}: {exc}") from None
    metadata = {name: record for name, record in records if not name.startswith(RESERVED_METADATA_PREFIX)}
    clock_order = tuple(name[len(_CLOCK_RECORD) :] for name, _ in records if name.startswith(_CLOCK_RECORD))
    return _McapContent(tuple(static), attachments, metadata, tuple(passthrough), clock_order)


def _static_transforms(data: bytes) -> list[StaticTransform]:
    """A ``tf2_msgs/TFMessage`` of static transforms, as the writer encodes it (SPEC §7.6)."""
    r = CdrReader(data)
    out = []
    for _ in range(r.u32()):
        _, parent = r.header()
        child = r.string()
        v = [r.f64() for _ in range(7)]
        out.append(StaticTransform(parent, child, (v[0], v[1], v[2]), (v[3], v[4], v[5], v[6])))
    return out


def _passthrough(path: Path, channel: Any, schema: Any, messages: Sequence[Any]) -> PassThroughChannel:
    if schema is None or schema.encoding != SCHEMA_ENCODING or channel.message_encoding != MESSAGE_ENCODING:
        # The writer can only write ros2msg/CDR channels: refuse rather than drop the channel.
        raise CorruptFileError(
            path,
            detail=f"channel {channel.topic} is not {SCHEMA_ENCODING}/{MESSAGE_ENCODING}; an update cannot keep it",
        )
    t_ns = np.array([m.log_time for m in messages], dtype=np.int64)
    payloads = tuple(bytes(m.data) for m in messages)
    return PassThroughChannel(channel.topic, schema.name, bytes(schema.data).decode("utf-8"), t_ns, payloads)


def _link_videos(root: Path, stage: Path, base: SessionInfo) -> list[dict[str, Any]]:
    """Hard-link the session's video MCAPs into the stage; their manifest entries stay as they are."""
    entries = [dict(f) for f in base.files if f["role"] == "video_mcap"]
    for entry in entries:
        src, dst = root / entry["path"], stage / entry["path"]
        if not src.is_file():
            raise MissingFileError("missing: the manifest lists this video MCAP", path=src)
        size = src.stat().st_size
        if size != entry["size_bytes"]:
            # Not rehashed, but a cheap check keeps a damaged file from being committed again.
            raise CorruptFileError(src, detail=f"{size} bytes, the manifest lists {entry['size_bytes']}")
        dst.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(src, dst)
        except OSError:
            # No hard links on this file system: a copy is slower but commits the same bytes.
            shutil.copy2(src, dst)
    return entries

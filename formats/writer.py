"""Writing datasets: sessions are built in a staging folder and committed atomically.

A session is committed by moving its files into place and then replacing the manifest, which
is the commit record: readers only see files the manifest lists. A failure at any point before
the manifest is replaced puts back whatever was there before, so nothing already in the
dataset is lost. Concurrent writers (``gazelog convert study --jobs N``) stage in parallel and
serialise their commits with a lock on the dataset folder.
"""

from __future__ import annotations

import contextlib
import fcntl
import shutil
import uuid
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt
from gazelog.formats.content import content_digest, file_sha256
from gazelog.formats.inputs import STREAM_ID, StreamData, prepare_stream
from gazelog.formats.kinds import KINDS, StreamKind
from gazelog.formats.manifest import (
    FORMAT_VERSION,
    MANIFEST_NAME,
    Manifest,
    SessionInfo,
    StreamInfo,
    load_manifest,
    save_manifest,
)
from gazelog.formats.mcap_io import (
    Attachment,
    CameraIntrinsics,
    StaticTransform,
    write_session_mcap,
    write_video_mcap,
)
from gazelog.formats.parquet_io import TABLE_FILE, build_table, table_dir, write_table

from gazelog.clock import ClockModel, identity_clock
from gazelog.errors import InvalidDataError, NotADatasetError, SessionExistsError, UsageError

STAGING = ".gazelog-staging"
LOCK = ".gazelog.lock"
#: A stream on this clock is already in synchronised time (its clock model is the identity).
REFERENCE_CLOCK = "reference"


def _version() -> str:
    from gazelog import __version__

    return __version__


def session_mcap_path(session_id: str) -> str:
    return f"sessions/{session_id}/session.mcap"


def video_mcap_path(session_id: str, stream_id: str) -> str:
    return f"sessions/{session_id}/video/{stream_id}.mcap"


@contextlib.contextmanager
def dataset_lock(root: Path) -> Iterator[None]:
    with open(root / LOCK, "a+b") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


@dataclass(frozen=True)
class _Video:
    frames: StreamData
    images: Iterable[bytes] | None
    image_format: str
    intrinsics: CameraIntrinsics | None
    gaze_stream: str | None


class DatasetWriter:
    """Create or extend a dataset. Use as a context manager; sessions via :meth:`session`."""

    def __init__(
        self,
        root: str | Path,
        *,
        study: Mapping[str, Any] | None = None,
        participants: Sequence[str | Mapping[str, Any]] = (),
    ) -> None:
        self.root = Path(root)
        #: The manifest of a dataset that does not exist yet; it is created by the first commit.
        self._pending: Manifest | None = None
        if (self.root / MANIFEST_NAME).exists():
            manifest = load_manifest(self.root)
            if study is not None and dict(study) != manifest.study:
                raise UsageError(
                    f"the dataset's study is {manifest.study.get('id')!r}; "
                    f"it cannot be changed to {study.get('id')!r} by a writer",
                    path=self.root,
                )
        else:
            if self.root.exists() and (not self.root.is_dir() or any(self.root.iterdir())):
                raise NotADatasetError(
                    "exists and is not an empty folder or a gazelog dataset; refusing to write into it",
                    path=self.root,
                )
            if study is None or "id" not in study or "name" not in study:
                raise UsageError("a new dataset needs study metadata with at least 'id' and 'name'", path=self.root)
            self._pending = Manifest(study=dict(study), participants=(), sessions=(), created_by=f"gazelog {_version()}")
        self._participants = [
            {"id": p, "metadata": {}} if isinstance(p, str) else {"metadata": {}, **dict(p)} for p in participants
        ]
        self._closed = False

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._closed = True

    def session(
        self,
        session_id: str,
        *,
        participants: Sequence[str] = (),
        overwrite: bool = False,
        metadata: Mapping[str, Any] | None = None,
        converter: str = "gazelog",
        converter_version: str | None = None,
        options: Mapping[str, Any] | None = None,
    ) -> SessionWriter:
        if self._closed:
            raise UsageError("the dataset writer is closed", path=self.root)
        return SessionWriter(
            self, session_id, participants=tuple(participants), overwrite=overwrite,
            metadata=dict(metadata or {}), converter=converter,
            converter_version=converter_version or _version(), options=dict(options or {}),
        )

    def manifest(self) -> Manifest:
        """The dataset's current manifest (the pending one while the dataset has no commit yet)."""
        if self._pending is not None and not (self.root / MANIFEST_NAME).exists():
            return self._pending
        return load_manifest(self.root)

    def has_session(self, session_id: str) -> bool:
        return any(s.id == session_id for s in self.manifest().sessions)


class SessionWriter:
    """Collects a session's streams (each checked as it is added) and commits them in one pass."""

    def __init__(
        self, dataset: DatasetWriter, session_id: str, *, participants: tuple[str, ...], overwrite: bool,
        metadata: dict[str, Any], converter: str, converter_version: str, options: dict[str, Any],
    ) -> None:
        import re

        if not re.match(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", session_id):
            raise InvalidDataError("session id", found=repr(session_id), expected="letters, digits, '_', '.', '-'")
        self.dataset = dataset
        self.id = session_id
        self.participants = participants
        self.overwrite = overwrite
        self.metadata = metadata
        self.converter = converter
        self.converter_version = converter_version
        self.options = options
        self._streams: dict[str, StreamData] = {}
        self._videos: dict[str, _Video] = {}
        self._clocks: dict[str, ClockModel] = {}
        self._static: list[StaticTransform] = []
        self._attachments: list[Attachment] = []
        self._mcap_metadata: dict[str, dict[str, str]] = {}
        self._sources: list[dict[str, Any]] = []
        self.committed: SessionInfo | None = None
        if not overwrite and dataset.has_session(session_id):
            raise SessionExistsError(
                f"session {session_id!r} is already in the dataset (pass overwrite=True / --overwrite to replace it)",
                path=dataset.root,
            )

    # -- collecting -------------------------------------------------------------------
    def add_clock(self, clock: ClockModel) -> None:
        self._clocks[clock.clock_id] = clock

    def add_stream(self, kind: StreamKind | str, stream_id: str, t_ns: npt.ArrayLike, columns: Mapping[str, Any],
                   **info: Any) -> StreamData:
        """Add a stream; ``info`` as :func:`gazelog.formats.inputs.prepare_stream` takes it."""
        if stream_id in self._streams:
            raise InvalidDataError("stream id", found=repr(stream_id), expected="a stream id not yet used in this session")
        data = prepare_stream(kind, stream_id, t_ns, columns, **info)
        if data.participant is not None and data.participant not in self.participants:
            raise InvalidDataError(f"stream {stream_id!r} participant", found=repr(data.participant),
                                   expected=f"one of the session's participants {list(self.participants)}")
        self._streams[stream_id] = data
        return data

    def add_video(
        self,
        stream_id: str,
        t_ns: npt.ArrayLike,
        frame_index: npt.ArrayLike,
        *,
        width_px: int,
        height_px: int,
        images: Iterable[bytes] | None,
        image_format: str = "jpeg",
        intrinsics: CameraIntrinsics | None = None,
        gaze_stream: str | None = None,
        **info: Any,
    ) -> StreamData:
        """A ``video_frame`` stream; with ``images`` (one encoded image per frame, consumed
        lazily at commit) also the session's video MCAP for it, with a gaze overlay from
        ``gaze_stream`` when given."""
        n = len(np.asarray(frame_index))
        cols = {"frame_index": frame_index, "width_px": np.full(n, width_px), "height_px": np.full(n, height_px)}
        data = self.add_stream(StreamKind.VIDEO_FRAME, stream_id, t_ns, cols, **info)
        if images is not None:
            self._videos[stream_id] = _Video(data, images, image_format, intrinsics, gaze_stream)
        return data

    def add_static_transform(self, parent: str, child: str, translation_m: Sequence[float],
                             rotation_xyzw: Sequence[float]) -> None:
        q = np.asarray(rotation_xyzw, dtype=np.float64)
        if q.shape != (4,) or abs(np.linalg.norm(q) - 1.0) > 1e-6:
            raise InvalidDataError(f"static transform {parent}->{child}", found=q.tolist(), expected="a unit xyzw quaternion")
        t = tuple(float(v) for v in translation_m)
        if len(t) != 3:
            raise InvalidDataError(f"static transform {parent}->{child}", found=t, expected="3 translation values")
        self._static.append(StaticTransform(parent, child, (t[0], t[1], t[2]), (q[0], q[1], q[2], q[3])))

    def add_attachment(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        self._attachments.append(Attachment(name, bytes(data), media_type))

    def add_metadata(self, name: str, record: Mapping[str, Any]) -> None:
        self._mcap_metadata[name] = {str(k): str(v) for k, v in record.items()}

    def add_source(self, path: str | Path, *, role: str = "", name: str | None = None) -> None:
        """Record a source file in the provenance (its sha256 and size)."""
        p = Path(path)
        self._sources.append({"path": name or str(p), "sha256": file_sha256(p), "size_bytes": p.stat().st_size, "role": role})

    # -- committing -------------------------------------------------------------------
    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if exc_type is None and self.committed is None:
            self.commit()

    def _check(self) -> None:
        if not self._streams:
            raise InvalidDataError(f"session {self.id!r}", found="no streams", expected="at least one stream")
        for s in self._streams.values():
            if s.clock == REFERENCE_CLOCK:
                self._clocks.setdefault(s.clock, identity_clock(s.clock, "the session's reference clock"))
            if s.clock not in self._clocks:
                raise InvalidDataError(f"stream {s.id!r} clock", found=repr(s.clock),
                                       expected=f"a clock added with add_clock ({sorted(self._clocks)}) or 'reference'")
        for v in self._videos.values():
            g = v.gaze_stream
            if g is not None and (g not in self._streams or self._streams[g].spec.kind is not StreamKind.GAZE):
                raise InvalidDataError(f"video {v.frames.id!r} gaze_stream", found=repr(g), expected="a gaze stream of this session")
        for sid in self._streams:
            if not STREAM_ID.match(sid):
                raise InvalidDataError("stream id", found=sid, expected=STREAM_ID.pattern)

    def commit(self) -> SessionInfo:
        """Write everything and make the session visible; raises before touching the dataset on bad input."""
        if self.committed is not None:
            raise UsageError(f"session {self.id!r} is already committed")
        self._check()
        root = self.dataset.root
        created = not root.exists()
        stage = root / STAGING / f"{self.id}-{uuid.uuid4().hex[:12]}"
        stage.mkdir(parents=True)
        try:
            info = self._write(stage)
            with dataset_lock(root):
                self.committed = self._move_and_record(stage, info)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
            with contextlib.suppress(OSError):
                (root / STAGING).rmdir()
            if created and self.committed is None:
                # The dataset did not exist before this failed first commit: leave no trace.
                (root / LOCK).unlink(missing_ok=True)
                with contextlib.suppress(OSError):
                    root.rmdir()
        return self.committed

    def _write(self, stage: Path) -> SessionInfo:
        streams = sorted(self._streams.values(), key=lambda s: s.id)
        start = min(int(s.t_ns[0]) for s in streams if s.count) if any(s.count for s in streams) else 0
        stop = max(int(s.t_ns[-1]) + 1 for s in streams if s.count) if any(s.count for s in streams) else 0
        library = f"gazelog {_version()}"
        files: list[dict[str, Any]] = []
        mcap_rel = session_mcap_path(self.id)
        (stage / mcap_rel).parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "gazelog.session": {
                "session": self.id, "participants": ",".join(self.participants), "format_version": FORMAT_VERSION,
                "study": str(self.dataset.manifest().study.get("id", "")),
                **{f"metadata.{k}": str(v) for k, v in self.metadata.items()},
            },
            **{f"gazelog.clock.{c.clock_id}": _flat_clock(c) for c in self._clocks.values()},
            **self._mcap_metadata,
        }
        with open(stage / mcap_rel, "wb") as f:
            write_session_mcap(f, library=library, streams=streams, static_transforms=self._static,
                               attachments=self._attachments, metadata=meta, start_ns=start)
        files.append({"path": mcap_rel, "role": "mcap"})
        video_paths: dict[str, str] = {}
        for sid, v in sorted(self._videos.items()):
            rel = video_mcap_path(self.id, sid)
            (stage / rel).parent.mkdir(parents=True, exist_ok=True)
            pixels = _gaze_pixels(v, self._streams[v.gaze_stream]) if v.gaze_stream else None
            assert v.images is not None
            with open(stage / rel, "wb") as f:
                write_video_mcap(f, library=library, frames=v.frames, images=v.images, image_format=v.image_format,
                                 intrinsics=v.intrinsics, gaze_pixels=pixels)
            files.append({"path": rel, "role": "video_mcap"})
            video_paths[sid] = rel
        by_kind: dict[StreamKind, list[StreamData]] = {}
        for s in streams:
            by_kind.setdefault(s.spec.kind, []).append(s)
        for kind, group in sorted(by_kind.items(), key=lambda kv: kv[0].value):
            spec = KINDS[kind]
            rel = f"{table_dir(kind.value, self.id)}/{TABLE_FILE}"
            write_table(build_table(spec, self.id, group), spec, stage / rel)
            files.append({"path": rel, "role": "table", "kind": kind.value})
        for entry in files:
            p = stage / entry["path"]
            entry["sha256"] = file_sha256(p)
            entry["size_bytes"] = p.stat().st_size
        stream_infos = tuple(
            StreamInfo(
                id=s.id, kind=s.spec.kind.value, topic=s.topic, device=s.device, frame_id=s.frame_id, clock=s.clock,
                units={c.name: c.unit for c in s.spec.columns if c.unit}, sample_count=s.count,
                start_ns=int(s.t_ns[0]) if s.count else start, stop_ns=int(s.t_ns[-1]) + 1 if s.count else start,
                content_sha256=content_digest(s.spec, s.t_ns, s.columns), participant=s.participant,
                rate_hz=s.rate_hz, measured_rate_hz=s.measured_rate_hz, child_frame_id=s.child_frame_id,
                video=video_paths.get(s.id), joints=s.joints, derived_from=s.derived_from, metadata=s.metadata,
            )
            for s in streams
        )
        provenance = {
            "converter": self.converter, "converter_version": self.converter_version,
            "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "sources": list(self._sources), "options": {k: _json_scalar(v) for k, v in self.options.items()},
        }
        return SessionInfo(
            id=self.id, participants=self.participants, start_ns=start, stop_ns=stop, mcap=mcap_rel,
            streams=stream_infos, clocks=tuple(sorted(self._clocks.values(), key=lambda c: c.clock_id)),
            provenance=provenance, files=tuple(files), metadata=self.metadata,
        )

    def _move_and_record(self, stage: Path, info: SessionInfo) -> SessionInfo:
        root = self.dataset.root
        manifest = self.dataset.manifest()
        old = next((s for s in manifest.sessions if s.id == self.id), None)
        if old is not None and not self.overwrite:
            raise SessionExistsError(f"session {self.id!r} was added to the dataset meanwhile", path=root)
        units = {f"sessions/{self.id}"} | {str(Path(f["path"]).parent) for f in info.files if f["role"] == "table"}
        if old is not None:
            units |= {str(Path(f["path"]).parent) for f in old.files if f["role"] == "table"}
        backup = stage.with_name(stage.name + ".old")
        moved_old: list[str] = []
        moved_new: list[str] = []
        try:
            for rel in sorted(units):
                if (root / rel).exists():
                    (backup / rel).parent.mkdir(parents=True, exist_ok=True)
                    (root / rel).rename(backup / rel)
                    moved_old.append(rel)
            for rel in sorted(units):
                if (stage / rel).exists():
                    (root / rel).parent.mkdir(parents=True, exist_ok=True)
                    (stage / rel).rename(root / rel)
                    moved_new.append(rel)
            known = {p["id"] for p in manifest.participants}
            extra = [p for p in self.dataset._participants if p["id"] not in known]
            extra += [{"id": p, "metadata": {}} for p in info.participants if p not in known and p not in {e["id"] for e in extra}]
            sessions = tuple(s for s in manifest.sessions if s.id != self.id) + (info,)
            save_manifest(root, replace(manifest, sessions=sessions, participants=manifest.participants + tuple(extra)))
        except BaseException:
            for rel in reversed(moved_new):
                shutil.rmtree(root / rel, ignore_errors=True)
            for rel in reversed(moved_old):
                (backup / rel).rename(root / rel)
            raise
        finally:
            shutil.rmtree(backup, ignore_errors=True)
        return info


def _flat_clock(c: ClockModel) -> dict[str, str]:
    import json

    return {"model": json.dumps(c.to_json(), sort_keys=True)}


def _json_scalar(v: Any) -> Any:
    return v if isinstance(v, str | int | float | bool) or v is None else str(v)


def _gaze_pixels(video: _Video, gaze: StreamData) -> list[tuple[float, float] | None]:
    """For each frame, the gaze sample nearest in time (within one frame period) in pixels."""
    ft = video.frames.t_ns
    gt = gaze.t_ns
    if len(gt) == 0:
        return [None] * len(ft)
    j = np.clip(np.searchsorted(gt, ft), 1, len(gt) - 1) if len(gt) > 1 else np.zeros(len(ft), dtype=np.int64)
    if len(gt) > 1:
        j = np.where(np.abs(gt[j - 1] - ft) <= np.abs(gt[j] - ft), j - 1, j)
    period = int(np.median(np.diff(ft))) if len(ft) > 1 else 1 << 62
    w = video.frames.columns["width_px"]
    h = video.frames.columns["height_px"]
    nx = gaze.columns["norm_x"][j]
    ny = gaze.columns["norm_y"][j]
    conf = gaze.columns["confidence"][j]
    ok = (np.abs(gt[j] - ft) <= period) & np.isfinite(nx) & np.isfinite(ny) & (conf >= 0.6)
    return [(float(nx[i] * w[i]), float((1.0 - ny[i]) * h[i])) if ok[i] else None for i in range(len(ft))]

"""Writing datasets: :class:`DatasetWriter` opens or creates one, :class:`SessionWriter` collects a
session's streams (checking each as it is added) and commits them atomically.

The manifest is the commit record: readers only see files it lists. A session is written to a
staging folder and moved into place by :mod:`gazelog.formats.commit`, so a failure at any
point, a crash included, loses nothing the dataset already had. Concurrent writers (one per
process, e.g. ``gazelog convert study --jobs N``) stage in parallel and take turns to commit.
"""

from __future__ import annotations

import contextlib
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from gazelog.clock import ClockModel, identity_clock
from gazelog.errors import (
    GazelogError,
    InvalidDataError,
    ManifestError,
    NotADatasetError,
    SessionExistsError,
    UnsupportedVersionError,
    UsageError,
)
from gazelog.formats.commit import (
    LOCK,
    STAGING,
    commit_units,
    dataset_lock,
    discard_stage,
    new_stage,
    recover,
)
from gazelog.formats.content import file_sha256
from gazelog.formats.inputs import MAX_TIME_NS, StreamData, check_metadata, prepare_stream
from gazelog.formats.kinds import StreamKind
from gazelog.formats.manifest import (
    FORMAT_MINOR,
    FORMAT_VERSION,
    MANIFEST_NAME,
    Manifest,
    SessionInfo,
    load_manifest,
    manifest_problems,
    save_manifest,
)
from gazelog.formats.mcap_io import (
    TF_STATIC_TOPIC,
    TF_TOPIC,
    Attachment,
    CameraIntrinsics,
    PassThroughChannel,
    StaticTransform,
)
from gazelog.formats.session_files import SessionContent, VideoInput, session_units, write_session_files

if TYPE_CHECKING:
    from gazelog.formats.session_update import SessionUpdate

__all__ = ["LOCK", "REFERENCE_CLOCK", "STAGING", "DatasetWriter", "SessionWriter"]

#: A stream on this clock is already in synchronised time (its clock model is the identity).
REFERENCE_CLOCK = "reference"
#: MCAP metadata record names gazelog writes itself.
RESERVED_METADATA_PREFIX = "gazelog."
SESSION_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")


def _foreign_entries(root: Path) -> list[str]:
    """What a folder holds besides a gazelog writer's own lock and staging folder."""
    return sorted(p.name for p in root.iterdir() if p.name not in (LOCK, STAGING))


def _minor(version: str) -> int:
    minor = version.split(".", 1)[1] if "." in version else "0"
    return int(minor) if minor.isdigit() else 0


def _version() -> str:
    from gazelog import __version__

    return __version__


def session_stream(
    kind: StreamKind | str,
    stream_id: str,
    t_ns: npt.ArrayLike,
    columns: Mapping[str, Any],
    info: Mapping[str, Any],
    *,
    clocks: Mapping[str, ClockModel],
    participants: Sequence[str],
    known: Iterable[str],
    clocks_expected: str,
    known_expected: str,
) -> StreamData:
    """:func:`prepare_stream` for a stream of a session (a new one, or one added by an update).

    Its clock must be one of ``clocks`` (device times default to the clock's inverse model),
    its participant one of ``participants``, its ``derived_from`` streams among ``known``, and
    its topic not ``/tf`` or ``/tf_static``.
    """
    clock = info.get("clock")
    if not isinstance(clock, str) or clock not in clocks:
        raise InvalidDataError(f"stream {stream_id!r} clock", found=repr(clock), expected=clocks_expected)
    if info.get("t_device_ns") is None:
        times = np.asarray(t_ns)
        if times.dtype.kind in "iu" and times.ndim == 1:
            info = {**info, "t_device_ns": clocks[clock].to_device(times)}
    data = prepare_stream(kind, stream_id, t_ns, columns, **info)
    if data.topic in (TF_TOPIC, TF_STATIC_TOPIC):
        raise InvalidDataError(
            f"stream {stream_id!r} topic", found=data.topic, expected="a topic other than /tf and /tf_static"
        )
    if data.participant is not None and data.participant not in participants:
        raise InvalidDataError(
            f"stream {stream_id!r} participant",
            found=repr(data.participant),
            expected=f"one of the session's participants {list(participants)}",
        )
    have = set(known)
    for ref in data.derived_from:
        if ref not in have:
            raise InvalidDataError(f"stream {stream_id!r} derived_from", found=repr(ref), expected=known_expected)
    return data


class DatasetWriter:
    """Create or extend a dataset. Use as a context manager; sessions via :meth:`session`.

    A new dataset needs ``study`` metadata (at least ``id`` and ``name``); its folder and
    manifest appear with the first committed session. Opening an existing dataset finishes or
    undoes any commit a crash interrupted.
    """

    def __init__(
        self,
        root: str | Path,
        *,
        study: Mapping[str, Any] | None = None,
        participants: Sequence[str | Mapping[str, Any]] = (),
    ) -> None:
        self.root = Path(root)
        self._study = dict(study) if study is not None else None
        #: The manifest of a dataset that does not exist yet; it is created by the first commit.
        self._pending: Manifest | None = None
        if (self.root / MANIFEST_NAME).exists():
            with dataset_lock(self.root):
                recover(self.root)
            manifest = load_manifest(self.root)
            if _minor(manifest.format_version) > FORMAT_MINOR:
                # A newer minor version may carry fields this version would drop on rewrite.
                raise UnsupportedVersionError(
                    self.root / MANIFEST_NAME,
                    found=manifest.format_version,
                    supported=FORMAT_VERSION,
                    action="add sessions to",
                )
            self._check_study(manifest)
        else:
            if self.root.exists() and (not self.root.is_dir() or _foreign_entries(self.root)):
                raise NotADatasetError(
                    "exists and is not an empty folder or a gazelog dataset; refusing to write into it", path=self.root
                )
            if self.root.exists():
                # Only what a writer whose first session never committed left behind: clean it.
                with dataset_lock(self.root):
                    recover(self.root)
            if self._study is None or "id" not in self._study or "name" not in self._study:
                raise UsageError("a new dataset needs study metadata with at least 'id' and 'name'", path=self.root)
            check_metadata("study", {k: v for k, v in self._study.items() if k != "metadata"})
            check_metadata("study metadata", self._study.get("metadata", {}))
            self._pending = Manifest(
                study=self._study, participants=(), sessions=(), created_by=f"gazelog {_version()}"
            )
        self.participants: list[dict[str, Any]] = [
            {"id": p, "metadata": {}} if isinstance(p, str) else {"metadata": {}, **dict(p)} for p in participants
        ]
        for p in self.participants:
            check_metadata(f"participant {p.get('id')!r} metadata", p["metadata"])
        self._closed = False

    def _check_study(self, manifest: Manifest) -> None:
        if self._study is not None and self._study != manifest.study:
            raise UsageError(
                f"the dataset's study is {manifest.study.get('id')!r}; a writer cannot change it to "
                f"{self._study.get('id')!r}",
                path=self.root,
            )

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
            self,
            session_id,
            participants=tuple(participants),
            overwrite=overwrite,
            metadata=dict(metadata or {}),
            converter=converter,
            converter_version=converter_version or _version(),
            options=dict(options or {}),
        )

    def update_session(self, session_id: str) -> SessionUpdate:
        """Add, replace or remove streams of a session already in the dataset, keeping the rest
        (SPEC §2.4, "Updating a session"). Use as a context manager, like :meth:`session`."""
        if self._closed:
            raise UsageError("the dataset writer is closed", path=self.root)
        # Imported here: session_update builds on this module.
        from gazelog.formats.session_update import SessionUpdate

        return SessionUpdate(self, session_id)

    def create_empty(self) -> bool:
        """Write a new dataset's manifest now, with no sessions; ``False`` if the dataset exists.

        For several processes about to add sessions to one new dataset: they then all open an
        existing dataset, instead of racing to create it (SPEC §2.4).
        """
        if self._pending is None:
            return False
        self.root.mkdir(parents=True, exist_ok=True)
        with dataset_lock(self.root):
            if (self.root / MANIFEST_NAME).exists():
                return False
            save_manifest(self.root, self._pending)
        self._pending = None
        return True

    def remove_if_empty(self) -> bool:
        """Undo :meth:`create_empty` when no session was committed (nothing else may be in the folder)."""
        with contextlib.suppress(GazelogError, OSError):
            if load_manifest(self.root).sessions or _foreign_entries(self.root) != [MANIFEST_NAME]:
                return False
            (self.root / MANIFEST_NAME).unlink()
            (self.root / LOCK).unlink(missing_ok=True)
            with contextlib.suppress(OSError):
                (self.root / STAGING).rmdir()
            self.root.rmdir()
            return True
        return False

    def manifest(self) -> Manifest:
        """The dataset's current manifest (the pending one while the dataset has no commit yet)."""
        if self._pending is not None and not (self.root / MANIFEST_NAME).exists():
            return self._pending
        return load_manifest(self.root)

    def has_session(self, session_id: str) -> bool:
        return any(s.id == session_id for s in self.manifest().sessions)

    def _updated(self, current: Manifest | None, info: SessionInfo, overwrite: bool) -> Manifest:
        """The manifest with ``info`` in it; checked against the schema before anything moves."""
        if current is None:
            assert self._pending is not None
            current = self._pending
        else:
            self._check_study(current)
        if not overwrite and any(s.id == info.id for s in current.sessions):
            raise SessionExistsError(f"session {info.id!r} was added to the dataset meanwhile", path=self.root)
        known = {p["id"] for p in current.participants}
        extra = [p for p in self.participants if p["id"] not in known]
        named = known | {p["id"] for p in extra}
        extra += [{"id": p, "metadata": {}} for p in info.participants if p not in named]
        sessions = (*(s for s in current.sessions if s.id != info.id), info)
        manifest = replace(current, sessions=sessions, participants=current.participants + tuple(extra))
        data = manifest.to_json()
        try:
            json.dumps(data, allow_nan=False)
        except ValueError:
            raise ManifestError(
                self.root / MANIFEST_NAME,
                pointer="/",
                found="NaN or infinity",
                expected="finite numbers (JSON has no NaN)",
            ) from None
        problems = manifest_problems(data)
        if problems:
            pointer, found, expected = problems[0]
            raise ManifestError(self.root / MANIFEST_NAME, pointer=pointer, found=found, expected=expected)
        return manifest


class SessionWriter:
    """Collects a session's streams, each checked as it is added, and commits them in one pass.

    Add clocks before the streams that use them (streams on the clock ``"reference"`` need
    none); a stream given no device times gets ``clock.to_device(t_ns)``.
    """

    def __init__(
        self,
        dataset: DatasetWriter,
        session_id: str,
        *,
        participants: tuple[str, ...],
        overwrite: bool,
        metadata: dict[str, Any],
        converter: str,
        converter_version: str,
        options: dict[str, Any],
    ) -> None:
        if not isinstance(session_id, str) or not SESSION_ID.match(session_id):
            raise InvalidDataError(
                "session id",
                found=repr(session_id),
                expected="1-128 letters, digits, '_', '.', '-' (starting with a letter or digit)",
            )
        for p in participants:
            if not isinstance(p, str) or not SESSION_ID.match(p):
                raise InvalidDataError("participant id", found=repr(p), expected="letters, digits, '_', '.', '-'")
        check_metadata(f"session {session_id!r} metadata", metadata)
        # Options are recorded as given when they are JSON scalars, as text otherwise.
        options = {k: v if v is None or isinstance(v, str | bool | int | float) else str(v) for k, v in options.items()}
        check_metadata(f"session {session_id!r} options", options)
        self.dataset = dataset
        self.id = session_id
        self.participants = participants
        self.overwrite = overwrite
        self.metadata = metadata
        self.converter = converter
        self.converter_version = converter_version
        self.options = options
        self._streams: dict[str, StreamData] = {}
        self._videos: dict[str, tuple[StreamData, Iterable[bytes], str, CameraIntrinsics | None, str | None]] = {}
        self._clocks: dict[str, ClockModel] = {
            REFERENCE_CLOCK: identity_clock(REFERENCE_CLOCK, "the session's reference clock")
        }
        self._static: list[StaticTransform] = []
        self._attachments: list[Attachment] = []
        self._passthrough: dict[str, PassThroughChannel] = {}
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
        if clock.clock_id == REFERENCE_CLOCK and clock.segments:
            raise InvalidDataError(
                f"clock {REFERENCE_CLOCK!r}",
                found=f"{len(clock.segments)} segments",
                expected="no segments: the reference clock is the identity",
            )
        if any(s.clock == clock.clock_id for s in self._streams.values()):
            raise InvalidDataError(
                f"clock {clock.clock_id!r}",
                found="streams already added on it",
                expected="clocks added before the streams that use them",
            )
        check_metadata(f"clock {clock.clock_id!r} quality", clock.quality)
        self._clocks[clock.clock_id] = clock

    def add_stream(
        self, kind: StreamKind | str, stream_id: str, t_ns: npt.ArrayLike, columns: Mapping[str, Any], **info: Any
    ) -> StreamData:
        """Add a stream; ``info`` as :func:`gazelog.formats.inputs.prepare_stream` takes it."""
        if stream_id in self._streams:
            raise InvalidDataError(
                "stream id", found=repr(stream_id), expected="a stream id not yet used in this session"
            )
        data = session_stream(
            kind,
            stream_id,
            t_ns,
            columns,
            info,
            clocks=self._clocks,
            participants=self.participants,
            known=self._streams,
            clocks_expected=f"a clock added with add_clock ({sorted(self._clocks)})",
            known_expected="streams added to this session before it",
        )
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
        """A ``video_frame`` stream; with ``images`` (one encoded image per frame, consumed lazily
        at commit) also the session's video MCAP for it, with a gaze overlay from ``gaze_stream``."""
        if gaze_stream is not None and (
            gaze_stream not in self._streams or self._streams[gaze_stream].spec.kind is not StreamKind.GAZE
        ):
            raise InvalidDataError(
                f"video {stream_id!r} gaze_stream",
                found=repr(gaze_stream),
                expected="a gaze stream added to this session before the video",
            )
        n = len(np.asarray(frame_index))
        cols = {"frame_index": frame_index, "width_px": np.full(n, width_px), "height_px": np.full(n, height_px)}
        data = self.add_stream(StreamKind.VIDEO_FRAME, stream_id, t_ns, cols, **info)
        if images is not None:
            self._videos[stream_id] = (data, images, image_format, intrinsics, gaze_stream)
        return data

    def add_static_transform(
        self, parent: str, child: str, translation_m: Sequence[float], rotation_xyzw: Sequence[float]
    ) -> None:
        q = np.asarray(rotation_xyzw, dtype=np.float64)
        if q.shape != (4,) or abs(np.linalg.norm(q) - 1.0) > 1e-6:
            raise InvalidDataError(
                f"static transform {parent}->{child}", found=q.tolist(), expected="a unit xyzw quaternion"
            )
        t = tuple(float(v) for v in translation_m)
        if len(t) != 3 or not np.all(np.isfinite(t)):
            raise InvalidDataError(
                f"static transform {parent}->{child}", found=t, expected="3 finite translation values"
            )
        self._static.append(StaticTransform(parent, child, (t[0], t[1], t[2]), (q[0], q[1], q[2], q[3])))

    def add_passthrough(
        self, topic: str, msg_type: str, schema_text: str, t_ns: npt.ArrayLike, payloads: Sequence[bytes]
    ) -> None:
        """Copy a source topic's CDR messages into the session MCAP as they are (no stream, no table)."""
        reserved = {"/tf", "/tf_static"} | {s.topic for s in self._streams.values()}
        if not topic.startswith("/") or topic in reserved or topic in self._passthrough:
            raise InvalidDataError(
                "pass-through topic", found=repr(topic), expected="a '/'-prefixed topic not used by a stream or /tf"
            )
        t = np.asarray(t_ns, dtype=np.int64)
        if t.shape != (len(payloads),):
            raise InvalidDataError(
                f"pass-through {topic}", found=f"{t.shape} times", expected=f"{len(payloads)} (one per message)"
            )
        order = np.argsort(t, kind="stable")
        if len(t) and (t[order[0]] < 0 or t[order[-1]] > MAX_TIME_NS):
            raise InvalidDataError(f"pass-through {topic} times", found="out of range", expected="0 .. 2038-01-19")
        self._passthrough[topic] = PassThroughChannel(
            topic, msg_type, schema_text, t[order], tuple(bytes(payloads[int(i)]) for i in order)
        )

    def add_attachment(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        self._attachments.append(Attachment(name, bytes(data), media_type))

    def add_metadata(self, name: str, record: Mapping[str, Any]) -> None:
        """An MCAP metadata record (values are stored as text)."""
        if name.startswith(RESERVED_METADATA_PREFIX):
            raise InvalidDataError(
                "metadata record name",
                found=repr(name),
                expected=f"a name not starting with {RESERVED_METADATA_PREFIX!r} (gazelog's own records)",
            )
        self._mcap_metadata[name] = {str(k): str(v) for k, v in record.items()}

    def add_source(
        self, path: str | Path, *, role: str = "", name: str | None = None, sha256: str | None = None
    ) -> None:
        """Record a source file in the provenance (its sha256 and size); ``name`` is how to list it.

        ``sha256`` is the file's digest when the caller computed it already (say, while doing other work).
        """
        p = Path(path)
        digest = sha256 if sha256 is not None else file_sha256(p)
        self._sources.append({"path": name or str(p), "sha256": digest, "size_bytes": p.stat().st_size, "role": role})

    # -- committing -------------------------------------------------------------------
    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None and self.committed is None:
            self.commit()

    def _remove_new_dataset(self, created: Sequence[Path]) -> None:
        """Undo the creation of a dataset whose first commit failed (unless another writer committed to it)."""
        root = self.dataset.root
        with contextlib.suppress(GazelogError, OSError):
            if (root / MANIFEST_NAME).exists() and load_manifest(root).sessions:
                return
        (root / MANIFEST_NAME).unlink(missing_ok=True)
        (root / LOCK).unlink(missing_ok=True)
        for folder in created:
            with contextlib.suppress(OSError):
                folder.rmdir()

    def _content(self) -> SessionContent:
        if not self._streams:
            raise InvalidDataError(f"session {self.id!r}", found="no streams", expected="at least one stream")
        used = {s.clock for s in self._streams.values()}
        videos = [
            VideoInput(frames, images, fmt, intr, self._streams[g] if g else None)
            for frames, images, fmt, intr, g in self._videos.values()
        ]
        return SessionContent(
            session_id=self.id,
            study_id=str(self.dataset.manifest().study.get("id", "")),
            participants=self.participants,
            streams=list(self._streams.values()),
            videos=videos,
            clocks=[c for c in self._clocks.values() if c.clock_id in used or c.clock_id != REFERENCE_CLOCK],
            static_transforms=self._static,
            attachments=self._attachments,
            mcap_metadata=self._mcap_metadata,
            sources=self._sources,
            metadata=self.metadata,
            converter=self.converter,
            converter_version=self.converter_version,
            options=self.options,
            passthrough=list(self._passthrough.values()),
        )

    def commit(self) -> SessionInfo:
        """Write everything and make the session visible; bad input raises before the dataset changes."""
        if self.committed is not None:
            raise UsageError(f"session {self.id!r} is already committed")
        content = self._content()
        root = self.dataset.root
        created = [d for d in (root, *root.parents) if not d.exists()]
        new_dataset = not (root / MANIFEST_NAME).exists()
        stage = new_stage(root, self.id)
        try:
            info = write_session_files(stage, content, f"gazelog {_version()}")
            with dataset_lock(root):
                if self.dataset._pending is not None and not (root / MANIFEST_NAME).exists():
                    # A new dataset gets its (empty) manifest before any file moves, so that a
                    # crash during this first commit leaves a dataset that recover() can repair.
                    save_manifest(root, self.dataset._pending)
                old = next((s for s in self.dataset.manifest().sessions if s.id == self.id), None)
                units = session_units(self.id, info.files) | (session_units(self.id, old.files) if old else set())
                commit_units(
                    root,
                    stage,
                    units=sorted(units),
                    session_id=self.id,
                    new_files=info.files,
                    update=lambda current: self.dataset._updated(current, info, self.overwrite),
                )
            self.committed = info
        finally:
            discard_stage(root, stage)
            if new_dataset and self.committed is None:
                self._remove_new_dataset(created)
        return info

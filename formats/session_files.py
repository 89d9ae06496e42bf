"""Writing one session's files (MCAP, video MCAPs, Parquet tables) into a staging folder.

Everything is written from the same checked arrays in one pass, so the MCAP and Parquet
copies cannot drift; the returned :class:`SessionInfo` is what the manifest will record.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from gazelog.clock import ClockModel
from gazelog.formats.content import content_digest, file_sha256
from gazelog.formats.inputs import StreamData
from gazelog.formats.kinds import KINDS, StreamKind
from gazelog.formats.manifest import FORMAT_VERSION, SessionInfo, StreamInfo
from gazelog.formats.mcap_io import (
    Attachment,
    CameraIntrinsics,
    PassThroughChannel,
    StaticTransform,
    write_session_mcap,
    write_video_mcap,
)
from gazelog.formats.parquet_io import TABLE_FILE, build_table, table_dir, write_table
from gazelog.timebase import frame_samples

#: Gaze below this confidence is not drawn in the video overlay (Pupil Player's default threshold).
OVERLAY_MIN_CONFIDENCE = 0.6
_INTERVAL_KINDS = (StreamKind.EVENT, StreamKind.TRIAL, StreamKind.BLINK, StreamKind.FIXATION)


def session_mcap_path(session_id: str) -> str:
    return f"sessions/{session_id}/session.mcap"


def video_mcap_path(session_id: str, stream_id: str) -> str:
    return f"sessions/{session_id}/video/{stream_id}.mcap"


def session_units(session_id: str, files: Iterable[Mapping[str, Any]]) -> set[str]:
    """The folders a session owns: its ``sessions/<id>`` folder and its table partitions."""
    units = {f"sessions/{session_id}"}
    units |= {Path(f["path"]).parent.as_posix() for f in files if f["role"] == "table"}
    return units


@dataclass(frozen=True)
class VideoInput:
    frames: StreamData
    images: Iterable[bytes]
    image_format: str
    intrinsics: CameraIntrinsics | None
    gaze: StreamData | None


@dataclass(frozen=True)
class SessionContent:
    """All a session writer collected, ready to be written."""

    session_id: str
    study_id: str
    participants: tuple[str, ...]
    streams: Sequence[StreamData]
    videos: Sequence[VideoInput]
    clocks: Sequence[ClockModel]
    static_transforms: Sequence[StaticTransform]
    attachments: Sequence[Attachment]
    mcap_metadata: Mapping[str, Mapping[str, str]]
    sources: Sequence[Mapping[str, Any]]
    metadata: Mapping[str, Any]
    converter: str
    converter_version: str
    options: Mapping[str, Any]
    passthrough: Sequence[PassThroughChannel] = ()


def _span(streams: Sequence[StreamData]) -> tuple[int, int]:
    """The session's half-open span: first sample to the end of the last sample or interval."""
    nonempty = [s for s in streams if s.count]
    if not nonempty:
        return 0, 0
    start = min(int(s.t_ns[0]) for s in nonempty)
    stop = max(int(s.t_ns[-1]) + 1 for s in nonempty)
    for s in nonempty:
        if s.spec.kind in _INTERVAL_KINDS:
            stop = max(stop, int(np.max(s.t_ns + s.columns["duration_ns"])))
    return start, stop


def write_session_files(stage: Path, c: SessionContent, library: str) -> SessionInfo:
    streams = sorted(c.streams, key=lambda s: s.id)
    start, stop = _span(streams)
    files: list[dict[str, Any]] = []
    mcap_rel = session_mcap_path(c.session_id)
    (stage / mcap_rel).parent.mkdir(parents=True, exist_ok=True)
    meta: dict[str, Mapping[str, str]] = {
        "gazelog.session": {
            "session": c.session_id,
            "participants": ",".join(c.participants),
            "format_version": FORMAT_VERSION,
            "study": c.study_id,
            **{f"metadata.{k}": str(v) for k, v in c.metadata.items()},
        },
        **{f"gazelog.clock.{k.clock_id}": {"model": json.dumps(k.to_json(), sort_keys=True)} for k in c.clocks},
        **c.mcap_metadata,
    }
    with open(stage / mcap_rel, "wb") as f:
        write_session_mcap(
            f,
            library=library,
            streams=streams,
            static_transforms=c.static_transforms,
            attachments=c.attachments,
            metadata=meta,
            start_ns=start,
            passthrough=c.passthrough,
        )
    files.append({"path": mcap_rel, "role": "mcap"})
    video_paths: dict[str, str] = {}
    for v in sorted(c.videos, key=lambda v: v.frames.id):
        rel = video_mcap_path(c.session_id, v.frames.id)
        (stage / rel).parent.mkdir(parents=True, exist_ok=True)
        with open(stage / rel, "wb") as f:
            write_video_mcap(
                f,
                library=library,
                frames=v.frames,
                images=v.images,
                image_format=v.image_format,
                intrinsics=v.intrinsics,
                gaze_pixels=gaze_pixels(v.frames, v.gaze) if v.gaze else None,
            )
        files.append({"path": rel, "role": "video_mcap"})
        video_paths[v.frames.id] = rel
    by_kind: dict[StreamKind, list[StreamData]] = {}
    for s in streams:
        by_kind.setdefault(s.spec.kind, []).append(s)
    for kind, group in sorted(by_kind.items(), key=lambda kv: kv[0].value):
        spec = KINDS[kind]
        rel = f"{table_dir(kind.value, c.session_id)}/{TABLE_FILE}"
        write_table(build_table(spec, c.session_id, group), spec, stage / rel)
        files.append({"path": rel, "role": "table", "kind": kind.value})
    for entry in files:
        p = stage / entry["path"]
        entry["sha256"] = file_sha256(p)
        entry["size_bytes"] = p.stat().st_size
    infos = tuple(_stream_info(s, video_paths.get(s.id), start) for s in streams)
    provenance = {
        "converter": c.converter,
        "converter_version": c.converter_version,
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "sources": [dict(s) for s in c.sources],
        "options": {
            k: v if isinstance(v, str | int | float | bool) or v is None else str(v) for k, v in c.options.items()
        },
    }
    return SessionInfo(
        id=c.session_id,
        participants=c.participants,
        start_ns=start,
        stop_ns=stop,
        mcap=mcap_rel,
        streams=infos,
        clocks=tuple(sorted(c.clocks, key=lambda k: k.clock_id)),
        provenance=provenance,
        files=tuple(files),
        metadata=dict(c.metadata),
    )


def _stream_info(s: StreamData, video: str | None, start: int) -> StreamInfo:
    return StreamInfo(
        id=s.id,
        kind=s.spec.kind.value,
        topic=s.topic,
        device=s.device,
        frame_id=s.frame_id,
        clock=s.clock,
        units={col.name: col.unit for col in s.spec.columns if col.unit},
        sample_count=s.count,
        start_ns=int(s.t_ns[0]) if s.count else start,
        stop_ns=int(s.t_ns[-1]) + 1 if s.count else start,
        content_sha256=content_digest(s.spec, s.t_ns, s.columns),
        participant=s.participant,
        rate_hz=s.rate_hz,
        measured_rate_hz=s.measured_rate_hz,
        child_frame_id=s.child_frame_id,
        video=video,
        joints=s.joints,
        derived_from=s.derived_from,
        metadata=s.metadata,
    )


def gaze_pixels(frames: StreamData, gaze: StreamData) -> list[tuple[float, float] | None]:
    """For each frame, the gaze sample nearest in time (within one frame period) in pixels,
    origin top-left; ``None`` where there is no confident gaze."""
    ft, gt = frames.t_ns, gaze.t_ns
    if len(gt) == 0:
        return [None] * len(ft)
    nearest = frame_samples(ft, gt)
    j = np.maximum(nearest, 0)
    w, h = frames.columns["width_px"], frames.columns["height_px"]
    nx, ny, conf = gaze.columns["norm_x"][j], gaze.columns["norm_y"][j], gaze.columns["confidence"][j]
    ok = (nearest >= 0) & np.isfinite(nx) & np.isfinite(ny) & (conf >= OVERLAY_MIN_CONFIDENCE)
    return [(float(nx[i] * w[i]), float((1.0 - ny[i]) * h[i])) if ok[i] else None for i in range(len(ft))]

"""One session from its source recordings: clocks synchronised, streams on the session clock, written atomically.

The converters hand over streams in device time (:mod:`gazelog.converters.source`). Here the
clocks are solved (:mod:`gazelog.sync.solve`), every stream and video is mapped onto the
session clock and sorted, the gaze rays are derived, the trials are placed from the study
file's labels, and the whole session is committed in one step by the dataset writer (so a
failure leaves the dataset as it was).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.annotate.scene_file import SCENE_ATTACHMENT, SCENE_MEDIA_TYPE, SceneModel
from gazelog.clock import ClockModel
from gazelog.converters.source import ClockInfo, DeviceStream, DeviceVideo, SourceRecording
from gazelog.converters.trials import trial_stream
from gazelog.errors import InvalidDataError, SourceFormatError
from gazelog.formats.content import file_sha256
from gazelog.formats.kinds import KINDS, StreamKind
from gazelog.formats.manifest import SessionInfo
from gazelog.formats.writer import DatasetWriter, SessionWriter
from gazelog.haptic_scene import HAPTIC_SCENE_ATTACHMENT, HAPTIC_SCENE_MEDIA_TYPE, HapticScene
from gazelog.studyfile import Trial
from gazelog.sync.gaze_ray import gaze_rays
from gazelog.sync.solve import HeadCameraPair, SyncSolution, solve_session

IntArray = npt.NDArray[np.int64]
VIDEO_MODES = ("jpeg", "none")
#: Where the full sync report (fits, windows) goes in the session MCAP.
SYNC_REPORT_ATTACHMENT = "gazelog-sync/report.json"
SYNC_REPORT_MEDIA_TYPE = "application/json"


@dataclass(frozen=True)
class SessionInput:
    """What to write as one session: its recordings and what the study file says about it."""

    session_id: str
    participants: tuple[str, ...]
    recordings: tuple[SourceRecording, ...]
    trials: tuple[Trial, ...] = ()
    #: The world camera's position in the head rigid body per participant (metres), as measured.
    camera_offsets_m: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    metadata: Mapping[str, Any] = field(default_factory=dict)
    #: The study's scene model (``gazelog.annotate.scene_file``), stored with the session for the labeller.
    scene: SceneModel | None = None
    #: A haptic study's scene (``gazelog.haptic_scene``), stored with the session for the strategy replay.
    haptic_scene: HapticScene | None = None


def _sync_times(model: ClockModel, t_dev: IntArray, segment: npt.NDArray[np.int64] | None) -> IntArray:
    if segment is None or len(model.segments) <= 1:
        return model.to_sync(t_dev, segment=0 if model.segments else None)
    out = np.empty_like(t_dev)
    for s in range(len(model.segments)):
        m = np.asarray(segment) == s
        out[m] = model.to_sync(t_dev[m], segment=s)
    return out


def _spans(recordings: Sequence[SourceRecording]) -> dict[tuple[str, int], tuple[int, int]]:
    spans: dict[tuple[str, int], tuple[int, int]] = {}

    def add(clock: str, t: IntArray, seg: npt.NDArray[np.int64] | None) -> None:
        if not len(t):
            return
        segs = np.zeros(len(t), dtype=np.int64) if seg is None else np.asarray(seg)
        for s in np.unique(segs).tolist():
            ts = t[segs == s]
            lo, hi = int(ts.min()), int(ts.max())
            old = spans.get((clock, s))
            spans[(clock, s)] = (lo, hi) if old is None else (min(old[0], lo), max(old[1], hi))

    for rec in recordings:
        for st in rec.streams:
            add(st.clock, st.t_device_ns, st.segment)
        for v in rec.videos:
            add(v.clock, v.t_device_ns, v.segment)
        for rc in rec.raw_channels:
            add(rc.clock, rc.t_device_ns, None)
    return spans


def merge_recordings(recordings: Sequence[SourceRecording]) -> tuple[list[DeviceStream], list[DeviceVideo], list[str]]:
    """Streams and videos of all recordings; a stream id given by two sources comes from the first.

    Stream ids are lower case (the format's rule), while participant ids may not be (``P07``):
    the ids the converters built from them are lower-cased here.
    """
    streams: dict[str, DeviceStream] = {}
    videos: dict[str, DeviceVideo] = {}
    notes: list[str] = []
    for rec in recordings:
        for st in (replace(s, stream_id=s.stream_id.lower()) for s in rec.streams):
            if st.stream_id in streams or st.stream_id in videos:
                notes.append(f"{st.stream_id}: also in {rec.path.name} ({rec.kind}); kept the first source's")
                continue
            streams[st.stream_id] = st
        for v in (_lower_video(v) for v in rec.videos):
            if v.stream_id in videos or v.stream_id in streams:
                notes.append(f"{v.stream_id}: also in {rec.path.name} ({rec.kind}); kept the first source's")
                continue
            videos[v.stream_id] = v
    return list(streams.values()), list(videos.values()), notes


def _lower_video(v: DeviceVideo) -> DeviceVideo:
    gaze = None if v.gaze_stream is None else v.gaze_stream.lower()
    return replace(v, stream_id=v.stream_id.lower(), gaze_stream=gaze)


def head_camera_pairs(
    participants: Sequence[str], streams: Sequence[DeviceStream], videos: Sequence[DeviceVideo]
) -> list[HeadCameraPair]:
    """Each participant's world video and head pose stream (``<p>/world`` and ``<p>/head``)."""
    by_id = {s.stream_id: s for s in streams}
    out = []
    for v in videos:
        p = v.participant
        head = by_id.get(f"{p}/head".lower())
        if (
            p is not None
            and p in participants
            and head is not None
            and head.kind is StreamKind.POSE
            and v.path.exists()
        ):
            out.append(HeadCameraPair(p, v, head))
    return out


def scalar_metadata(meta: Mapping[str, Any]) -> dict[str, Any]:
    """Manifest metadata holds JSON scalars: other values (lists, tables) are stored as JSON text."""
    out: dict[str, Any] = {}
    for k, v in meta.items():
        if v is None or isinstance(v, str | bool | int):
            out[str(k)] = v
        elif isinstance(v, float):
            out[str(k)] = v if np.isfinite(v) else None
        elif isinstance(v, np.integer | np.floating | np.bool_):
            out[str(k)] = v.item()
        else:
            out[str(k)] = json.dumps(v, default=str, ensure_ascii=False)
    return out


def _stream_info(st: DeviceStream) -> dict[str, Any]:
    return {
        "device": st.device,
        "clock": st.clock,
        "frame_id": st.frame_id,
        "participant": st.participant,
        "rate_hz": st.rate_hz,
        "child_frame_id": st.child_frame_id,
        "joints": st.joints,
        "metadata": scalar_metadata(st.metadata),
    }


def _sorted_stream(st: DeviceStream, model: ClockModel, origin: str) -> tuple[IntArray, IntArray, dict[str, Any]]:
    t = _sync_times(model, st.t_device_ns, st.segment)
    order = np.argsort(t, kind="stable")
    t_sorted = t[order]
    if KINDS[st.kind].sampled and len(t_sorted) > 1:
        dup = np.flatnonzero(np.diff(t_sorted) <= 0)
        if len(dup):
            i = int(order[dup[0] + 1])
            raise SourceFormatError(
                origin,
                location=f"stream {st.stream_id!r} sample {i}",
                found=f"device time {int(st.t_device_ns[i])} ns at the same session time as another sample",
                expected="strictly increasing times within a stream",
            )
    cols = {}
    for k, v in st.columns.items():
        cols[k] = np.asarray(v)[order] if isinstance(v, np.ndarray) else [v[int(j)] for j in order]
    return t_sorted, st.t_device_ns[order], cols


def _frames_subset(images: Iterator[bytes], wanted: IntArray, path: Path) -> Iterator[bytes]:
    """The images at the (increasing) frame indices ``wanted`` out of every frame of the file."""
    want = iter(wanted.tolist())
    nxt = next(want, None)
    for i, img in enumerate(images):
        if nxt is None:
            return
        if i == nxt:
            yield img
            nxt = next(want, None)
    if nxt is not None:
        raise SourceFormatError(
            path, location=f"frame {nxt}", found="the end of the video", expected="a frame for each timestamp"
        )


def _origins(recordings: Sequence[SourceRecording]) -> dict[str, str]:
    out: dict[str, str] = {}
    for rec in recordings:
        for st in rec.streams:
            out.setdefault(st.stream_id.lower(), str(rec.path))
        for v in rec.videos:
            out.setdefault(v.stream_id.lower(), str(rec.path))
    return out


def write_session(
    dataset: DatasetWriter,
    session: SessionInput,
    *,
    video: str = "jpeg",
    overwrite: bool = False,
    jpeg_frames: Callable[[Path], Iterator[bytes]] | None = None,
    options: Mapping[str, Any] | None = None,
) -> tuple[SessionInfo, SyncSolution]:
    """Solve the clocks of ``session`` and commit it to ``dataset`` (nothing is written on error)."""
    if video not in VIDEO_MODES:
        raise InvalidDataError("video", found=repr(video), expected=f"one of {VIDEO_MODES}")
    recs = session.recordings
    streams, videos, notes = merge_recordings(recs)
    for v in [v for v in videos if v.width_px <= 0 or v.height_px <= 0]:
        # A frame index needs the frame size, which only the video or its intrinsics give.
        videos.remove(v)
        notes.append(f"{v.stream_id}: left out, its frame size is unknown (no video file and no intrinsics)")
    if not streams and not videos:
        raise SourceFormatError(
            ", ".join(str(r.path) for r in recs) or session.session_id,
            location="content",
            found="no streams (no rigid bodies, markers, gaze, pupil, events or video)",
            expected="at least one stream to convert",
        )
    infos: dict[str, ClockInfo] = {}
    for rec in recs:
        for c in rec.clocks:
            infos.setdefault(c.clock_id, c)
    anchors = [a for rec in recs for a in rec.anchors]
    pairs = head_camera_pairs(session.participants, streams, videos)
    with ThreadPoolExecutor(max_workers=1) as hasher:
        # The sources' digests (the world videos are large) are computed while the clocks are solved.
        sources = [(path, role) for rec in recs for path, role in rec.files if path.is_file()]
        digests = [hasher.submit(file_sha256, path) for path, _ in sources]
        solution = solve_session(list(infos.values()), anchors, pairs, _spans(recs))
        hashed = [(path, role, d.result()) for (path, role), d in zip(sources, digests, strict=True)]
    origins = _origins(recs)
    mapped: dict[str, tuple[IntArray, dict[str, Any], DeviceStream]] = {}
    device_times: dict[str, IntArray] = {}
    for st in sorted(streams, key=lambda s: (s.kind is not StreamKind.GAZE, s.stream_id)):
        t, t_dev, cols = _sorted_stream(st, solution.clocks[st.clock], origins[st.stream_id])
        mapped[st.stream_id] = (t, cols, st)
        device_times[st.stream_id] = t_dev
    trials = trial_stream(session.session_id, session.trials, mapped)
    listed = sum(1 for tr in session.trials if tr.start_label)
    placed = sum(len(tr.t_ns) for tr in trials)
    if placed < listed:
        notes.append(f"{listed - placed} of {listed} trials not placed: their start labels were not found")
    sw = dataset.session(
        session.session_id,
        participants=session.participants,
        overwrite=overwrite,
        metadata=_session_metadata(session, recs, solution, notes),
        converter="gazelog.converters",
        options={"video": video, **dict(options or {})},
    )
    for cid, model in solution.clocks.items():
        desc = infos[cid].description if cid in infos else ""
        sw.add_clock(replace(model, description=f"{desc}; {model.description}".strip("; ")))
    for sid, (t, cols, st) in mapped.items():
        sw.add_stream(st.kind, sid, t, cols, t_device_ns=device_times[sid], **_stream_info(st))
    for tr in trials:
        sw.add_stream(StreamKind.TRIAL, tr.stream_id, tr.t_ns, tr.columns, t_device_ns=tr.t_device_ns, **tr.info)
    _add_videos(sw, videos, solution=solution, mapped=mapped, mode=video, jpeg_frames=jpeg_frames)
    _add_gaze_rays(sw, session, solution, mapped)
    for rec in recs:
        for rc in rec.raw_channels:
            t_raw = solution.clocks[rc.clock].to_sync(rc.t_device_ns)
            sw.add_passthrough(rc.topic, rc.msgtype, rc.msgdef, t_raw, rc.messages)
        for tf in rec.static_transforms:
            sw.add_static_transform(tf.parent, tf.child, tf.translation_m, tf.rotation_xyzw)
        for att in rec.attachments:
            sw.add_attachment(att.name, att.data, att.media_type)
    for path, role, digest in hashed:
        sw.add_source(path, role=role, sha256=digest)
    sw.add_attachment(SYNC_REPORT_ATTACHMENT, json.dumps(sync_report_json(solution)).encode(), SYNC_REPORT_MEDIA_TYPE)
    if session.scene is not None:
        sw.add_attachment(SCENE_ATTACHMENT, session.scene.to_json(), SCENE_MEDIA_TYPE)
    if session.haptic_scene is not None:
        sw.add_attachment(HAPTIC_SCENE_ATTACHMENT, session.haptic_scene.raw, HAPTIC_SCENE_MEDIA_TYPE)
    return sw.commit(), solution


def _add_videos(
    sw: SessionWriter,
    videos: Sequence[DeviceVideo],
    *,
    solution: SyncSolution,
    mapped: Mapping[str, Any],
    mode: str,
    jpeg_frames: Callable[[Path], Iterator[bytes]] | None,
) -> None:
    if jpeg_frames is None:
        from gazelog.converters.video import jpeg_frames as default_frames

        jpeg_frames = default_frames
    for v in videos:
        t = _sync_times(solution.clocks[v.clock], v.t_device_ns, v.segment)
        if len(t) > 1 and not (np.diff(t) > 0).all():
            raise SourceFormatError(
                v.path, location=f"video {v.stream_id!r}", found="frame times not increasing", expected="increasing"
            )
        if len(v.frame_index) > 1 and not (np.diff(v.frame_index) > 0).all():
            raise SourceFormatError(
                v.path, location=f"video {v.stream_id!r}", found="frame indices not increasing", expected="increasing"
            )
        images = None
        if mode == "jpeg" and v.path.exists():
            images = _frames_subset(jpeg_frames(v.path), v.frame_index, v.path)
        gaze = v.gaze_stream if v.gaze_stream in mapped else None
        sw.add_video(
            v.stream_id,
            t,
            v.frame_index,
            width_px=v.width_px,
            height_px=v.height_px,
            images=images,
            intrinsics=v.intrinsics,
            gaze_stream=gaze,
            t_device_ns=v.t_device_ns,
            device=v.device,
            clock=v.clock,
            frame_id=v.frame_id,
            participant=v.participant,
            rate_hz=v.rate_hz,
        )


def _add_gaze_rays(sw: SessionWriter, session: SessionInput, solution: SyncSolution, mapped: Mapping[str, Any]) -> None:
    for p in session.participants:
        gaze, head = mapped.get(f"{p}/gaze".lower()), mapped.get(f"{p}/head".lower())
        mount = solution.mount(p)
        if gaze is None or head is None or mount is None:
            continue
        # The lab's measurement when the study file has one, else the fit's (a few mm off in simulation).
        offset = session.camera_offsets_m.get(p) or mount.mount_offset_m or (0.0, 0.0, 0.0)
        sw.add_static_transform(f"{p}/head", f"{p}/world_camera_optical", offset, mount.mount_q_xyzw)
        video = next((v for rec in session.recordings for v in rec.videos if v.participant == p), None)
        t, cols = gaze_rays(
            gaze[0],
            gaze[1],
            head[0],
            head[1],
            mount_q_xyzw=mount.mount_q_xyzw,
            camera_offset_m=offset,
            intrinsics=video.intrinsics if video else None,
        )
        if not len(t):
            continue
        g: DeviceStream = gaze[2]
        sw.add_stream(
            StreamKind.GAZE_RAY,
            f"{p}/gaze_ray".lower(),
            t,
            cols,
            device=f"derived: {p}/gaze in the world through {p}/head and the fitted camera mount",
            clock=g.clock,
            frame_id="world",
            participant=p,
            rate_hz=g.rate_hz,
            derived_from=(f"{p}/gaze".lower(), f"{p}/head".lower()),
        )


def _session_metadata(
    session: SessionInput, recs: Sequence[SourceRecording], solution: SyncSolution, notes: Sequence[str]
) -> dict[str, Any]:
    meta = scalar_metadata(session.metadata)
    for i, rec in enumerate(recs, start=1):
        meta[f"source{i}.kind"] = rec.kind
        meta[f"source{i}.path"] = str(rec.path)
        for k, v in scalar_metadata(rec.metadata).items():
            meta[f"source{i}.{k}"[:200]] = v
    meta["sync_reference_clock"] = solution.reference
    meta["sync_warnings"] = len(solution.warnings)
    if solution.warnings:
        meta["sync_warning_text"] = " | ".join(solution.warnings)[:4000]
    meta["skipped_records"] = sum(r.skipped for r in recs)
    problems = [p for r in recs for p in r.problems]
    if problems:
        meta["skipped_record_examples"] = " | ".join(problems)[:4000]
    warnings = [w for r in recs for w in r.warnings] + list(notes)
    if warnings:
        meta["conversion_warnings"] = " | ".join(warnings)[:4000]
    for link in solution.links:
        if link.alignment is not None:
            meta[f"sync_mount_residual_deg.{link.participant}"] = round(link.alignment.mount_residual_deg, 4)
    return meta


def sync_report_json(solution: SyncSolution) -> dict[str, Any]:
    """Everything the sync report shows: clocks, fits with their windows, warnings."""
    links = []
    for lk in solution.links:
        a = lk.alignment
        entry: dict[str, Any] = {
            "participant": lk.participant,
            "camera_clock": lk.camera[0],
            "camera_segment": lk.camera[1],
            "head_clock": lk.head[0],
            "error": lk.error,
        }
        if a is not None:
            entry.update(
                pivot_ns=a.pivot_ns,
                offset_ns=a.offset_ns,
                drift_ppm=a.drift_ppm,
                residual_rms_ms=a.residual_rms_ms,
                correlation_peak=a.correlation_peak,
                confidence=a.confidence,
                mount_q_xyzw=list(a.mount_q_xyzw),
                mount_residual_deg=a.mount_residual_deg,
                mount_offset_m=None if a.mount_offset_m is None else list(a.mount_offset_m),
                windows=[
                    {"center_ns": w.center_ns, "lag_ns": w.lag_ns, "peak": w.peak, "inlier": bool(ok)}
                    for w, ok in zip(a.windows, a.inliers, strict=True)
                ],
            )
        links.append(entry)
    return {
        "report_version": 1,
        "reference": solution.reference,
        "clocks": {cid: m.to_json() for cid, m in solution.clocks.items()},
        "summary": solution.report,
        "links": links,
        "warnings": list(solution.warnings),
    }

"""A Pupil Capture recording folder → :class:`SourceRecording` (gaze, pupil, events, world video).

Pupil and gaze data arrive interleaved (eye0/eye1, 2d/3d), so their files are not in time
order: every stream is sorted within its clock segment. A clock reset (Pupil time jumping back
more than 1 s) starts a new segment; the world timestamps decide how many segments there are.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from gazelog.converters.pupil_info import (
    INFO_CSV,
    INFO_JSON,
    USER_INFO_CSV,
    intrinsics_json,
    read_intrinsics,
    read_recording_info,
    read_user_info,
    recording_anchor,
)
from gazelog.converters.pupil_pldata import (
    Pldata,
    WorldFrames,
    annotation_row,
    gaze_row,
    local_segments,
    map_segments,
    notify_row,
    pupil_row,
    read_pldata,
    read_world_timestamps,
    segment_ranges,
    timestamps_path,
)
from gazelog.converters.source import (
    MAX_LISTED_PROBLEMS,
    ClockAnchor,
    ClockInfo,
    DeviceStream,
    DeviceVideo,
    Problems,
    SourceRecording,
    nominal_rate_hz,
)
from gazelog.errors import SourceFormatError
from gazelog.formats.kinds import KINDS, StreamKind
from gazelog.formats.mcap_io import Attachment

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

DEVICE = "Pupil Core"
NAN = math.nan
#: Capture's video extensions, in the order a reader looks for them.
VIDEO_EXTENSIONS = (".mp4", ".mkv", ".avi", ".h264", ".mjpeg")


@dataclass
class _Reading:
    """What the conversion collects while it reads (mutable on purpose, private)."""

    folder: Path
    participant: str
    clock: str
    lenient: bool
    problems: list[Problems] = field(default_factory=list)
    files: list[tuple[Path, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: Time range of each clock segment, and the file that defines them (see ``_authority``).
    authority: list[tuple[int, int]] = field(default_factory=list)
    authority_name: str = ""

    def problems_for(self, path: Path) -> Problems:
        p = Problems(path, lenient=self.lenient)
        self.problems.append(p)
        return p


def read_pupil_recording(
    folder: str | Path, *, participant: str, lenient: bool = False, require_video: bool = True
) -> SourceRecording:
    """Convert one Pupil Capture recording folder (``…/<session>/000/``)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise SourceFormatError(folder, location="folder", found="not a directory", expected="a Pupil recording")
    clock = f"{participant}/pupil"
    rd = _Reading(folder, participant, clock, lenient)
    info = read_recording_info(folder)
    rd.files.append((folder / (INFO_JSON if info.extra.get("meta_file") == INFO_JSON else INFO_CSV), "meta"))
    user_info = read_user_info(folder)
    if user_info:
        rd.files.append((folder / USER_INFO_CSV, "user info"))

    world = _world(rd, require_video)
    gaze_path, gaze_note = _gaze_file(folder)
    pupil_path = _first_file(folder / "pupil.pldata", folder / "offline_data" / "offline_pupil.pldata")
    gaze = _read(rd, gaze_path, "gaze", gaze_row)
    pupil = _read(rd, pupil_path, "pupil", pupil_row)
    notify = _read(rd, _first_file(folder / "notify.pldata"), "notifications", notify_row)
    annotation = _read(rd, _first_file(folder / "annotation.pldata"), "annotations", annotation_row)

    rd.authority, rd.authority_name = _authority(world, gaze, pupil)
    streams: list[DeviceStream] = []
    if gaze is not None and gaze.rows:
        streams.append(_gaze_stream(rd, gaze))
    if pupil is not None and pupil.rows:
        streams += _pupil_streams(rd, pupil)
    for pl, name, category in ((annotation, "annotations", "annotation"), (notify, "notifications", "notification")):
        if pl is not None and pl.rows:
            streams.append(_event_stream(rd, pl, f"{participant}/{name}", category))
    n_seg = max(len(rd.authority), 1)

    videos: list[DeviceVideo] = []
    attachments: list[Attachment] = []
    if world is not None:
        video, intr_attachment = _device_video(rd, world, info.extra)
        videos.append(video)
        if intr_attachment is not None:
            attachments.append(intr_attachment)

    anchor = recording_anchor(info, clock)
    anchors: tuple[ClockAnchor, ...] = () if anchor is None else (anchor,)
    if anchor is None:
        rd.warnings.append(f"{folder}: no start_time_system_s/start_time_synced_s in the meta file, so no clock anchor")
    metadata: dict[str, Any] = {
        "software": info.software,
        "software_version": info.software_version,
        "meta_version": info.meta_version,
        "meta_file": info.extra.get("meta_file", ""),
        "recording_name": info.recording_name,
        "uuid": info.uuid,
        "start_time_system_s": info.start_time_system_s,
        "start_time_synced_s": info.start_time_synced_s,
        "duration_s": info.duration_s,
        "system_info": info.extra.get("system_info", info.extra.get("System Info", "")),
        "user_info": user_info,
        "ignored_files": _ignored_files(folder, {p for p, _ in rd.files}),
        "gaze_source": "" if gaze_path is None else gaze_path.relative_to(folder).as_posix(),
        "pupil_source": "" if pupil_path is None else pupil_path.relative_to(folder).as_posix(),
    }
    if gaze_note:
        rd.warnings.append(gaze_note)
    listed = [line for p in rd.problems for line in p.listed][:MAX_LISTED_PROBLEMS]
    return SourceRecording(
        path=folder,
        kind="pupil",
        clocks=(ClockInfo(clock, "Pupil Capture time (monotonic, arbitrary epoch)", segments=n_seg),),
        streams=tuple(streams),
        videos=tuple(videos),
        anchors=anchors,
        attachments=tuple(attachments),
        files=tuple(rd.files),
        metadata=metadata,
        skipped=sum(p.skipped for p in rd.problems),
        problems=tuple(listed),
        warnings=tuple(rd.warnings),
    )


# -- files ---------------------------------------------------------------------------------------------
def _first_file(*paths: Path) -> Path | None:
    return next((p for p in paths if p.is_file()), None)


def _gaze_file(folder: Path) -> tuple[Path | None, str]:
    if (folder / "gaze.pldata").is_file():
        return folder / "gaze.pldata", ""
    mappings = sorted((folder / "offline_data" / "gaze-mappings").glob("*.pldata"))
    if mappings:
        return mappings[0], f"{folder}: no gaze.pldata; gaze taken from Player's offline mapping {mappings[0].name}"
    return None, ""


def _read(rd: _Reading, path: Path | None, role: str, extract: Any) -> Pldata[Any] | None:
    if path is None:
        return None
    pl: Pldata[Any] = read_pldata(path, extract, rd.problems_for(path))
    rd.files.append((path, role))
    if pl.timestamps_file:
        rd.files.append((timestamps_path(path), f"{role} timestamps"))
    return pl


def _ignored_files(folder: Path, used: set[Path]) -> list[str]:
    found = list(folder.glob("*.pldata")) + list((folder / "offline_data").rglob("*.pldata"))
    found += [p for p in folder.glob("world_*.*") if p.suffix != ".npy" and not p.name.startswith("world_timestamps")]
    return sorted(p.relative_to(folder).as_posix() for p in found if p not in used)


def find_world_video(folder: Path) -> Path | None:
    """The world video's first part (``world.mp4`` or another extension Capture uses)."""
    return _first_file(*(folder / f"world{ext}" for ext in VIDEO_EXTENSIONS))


def video_size(path: Path) -> tuple[int, int] | None:
    """(width, height) from the video's header, or ``None`` if it cannot be opened."""
    if not path.is_file():
        return None
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            return None
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    finally:
        cap.release()
    return (w, h) if w > 0 and h > 0 else None


def _world(rd: _Reading, require_video: bool) -> WorldFrames | None:
    video = find_world_video(rd.folder)
    ts = rd.folder / "world_timestamps.npy"
    if video is None or not ts.is_file():
        missing = rd.folder / "world.mp4" if video is None else ts
        if require_video:
            raise SourceFormatError(
                missing,
                location="world video",
                found="the file is missing",
                expected=f"{missing.name} next to info.player.json (pass --video none to convert without video)",
            )
        rd.warnings.append(f"{missing}: missing; {rd.participant}/world is converted without its video")
    if not ts.is_file():
        return None
    world = read_world_timestamps(ts, rd.problems_for(ts), video or rd.folder / "world.mp4")
    rd.files.append((ts, "world timestamps"))
    if video is not None:
        rd.files.append((video, "world video"))
    parts = sorted(p.name for p in rd.folder.glob("world_[0-9][0-9][0-9].*") if p.suffix in VIDEO_EXTENSIONS)
    if parts:
        rd.warnings.append(f"{rd.folder}: only the first world video part is converted, not {', '.join(parts)}")
    return world


def _authority(
    world: WorldFrames | None, gaze: Pldata[Any] | None, pupil: Pldata[Any] | None
) -> tuple[list[tuple[int, int]], str]:
    """The segments every stream is mapped onto: the world timestamps', else gaze's or pupil's own."""
    if world is not None and len(world.t_ns):
        return segment_ranges(world.t_ns, world.segment), world.timestamps.name
    for pl, series in ((gaze, False), (pupil, True)):
        if pl is not None and pl.rows:
            t = pl.t_ns
            local = local_segments(t, _pupil_series(pl) if series else None)
            return segment_ranges(t, local), pl.path.name
    return [], ""


# -- rows → streams ---------------------------------------------------------------------------------------
def _order(seg: IntArray, t: IntArray) -> IntArray:
    out: IntArray = np.lexsort((t, seg)).astype(np.int64)
    return out


def _drop_duplicates(
    rd: _Reading, pl: Pldata[Any], idx: IntArray, *, seg: IntArray, t: IntArray, what: str
) -> IntArray:
    """``idx`` (sorted by segment and time) without the later records of equal (segment, time)."""
    same = (np.diff(seg[idx]) == 0) & (np.diff(t[idx]) == 0)
    if not same.any():
        return idx
    problems = next(p for p in rd.problems if p.path == pl.path)
    for j in np.flatnonzero(same).tolist():
        first, dup = idx[j], idx[j + 1]
        problems.bad(
            f"record {int(pl.record[dup])}",
            found=f"{what} timestamp {float(pl.t_s[dup])!r} again (as record {int(pl.record[first])})",
            expected=f"one {what} per timestamp",
        )
    kept: IntArray = idx[np.concatenate([[True], ~same])]
    return kept


def _segments_of(rd: _Reading, pl: Pldata[Any], series: IntArray | None) -> IntArray:
    return map_segments(pl.t_ns, series, rd.authority, path=pl.path, record=pl.record, authority_name=rd.authority_name)


def _gaze_stream(rd: _Reading, pl: Pldata[Any]) -> DeviceStream:
    t = pl.t_ns
    seg = _segments_of(rd, pl, None)
    # lexsort is stable, so among equal times the first record in the file is kept.
    idx = _drop_duplicates(rd, pl, _order(seg, t), seg=seg, t=t, what="gaze datum")
    values = np.asarray(pl.rows, dtype=np.float64)[idx]
    names = KINDS[StreamKind.GAZE].column_names
    columns: dict[str, Any] = {n: values[:, i] for i, n in enumerate(names)}
    columns["eyes"] = values[:, -1].astype(np.int64)
    return DeviceStream(
        kind=StreamKind.GAZE,
        stream_id=f"{rd.participant}/gaze",
        clock=rd.clock,
        t_device_ns=t[idx],
        columns=columns,
        device=DEVICE,
        frame_id=f"{rd.participant}/world_camera_optical",
        participant=rd.participant,
        rate_hz=nominal_rate_hz(t[idx], seg[idx]),
        metadata={"source_file": pl.path.name, "topics": sorted(set(pl.topics))},
        segment=_segment_column(seg[idx], rd.authority),
    )


def _segment_column(seg: IntArray, authority: list[tuple[int, int]]) -> IntArray | None:
    return seg if len(authority) > 1 else None


def _pupil_series(pl: Pldata[Any]) -> IntArray:
    rows = np.asarray([r[:2] for r in pl.rows], dtype=np.int64).reshape(-1, 2)
    out: IntArray = rows[:, 0] * 2 + rows[:, 1]
    return out


def _pupil_streams(rd: _Reading, pl: Pldata[Any]) -> list[DeviceStream]:
    values = np.asarray(pl.rows, dtype=np.float64)
    eye = values[:, 0].astype(np.int64)
    is_3d = values[:, 1].astype(np.int64)
    t = pl.t_ns
    series = eye * 2 + is_3d
    seg = _segments_of(rd, pl, series)
    out = []
    for e in (0, 1):
        # Order by (segment, time, 2d/3d): an eye frame's two datums become neighbours.
        mine = np.flatnonzero(eye == e)
        if not len(mine):
            continue
        for kind in (0, 1):
            sub = mine[is_3d[mine] == kind]
            if len(sub):
                what = f"eye{e} {kind + 2}d pupil datum"
                kept = _drop_duplicates(rd, pl, sub[_order(seg[sub], t[sub])], seg=seg, t=t, what=what)
                mine = np.setdiff1d(mine, np.setdiff1d(sub, kept))
        idx = mine[np.lexsort((is_3d[mine], t[mine], seg[mine]))]
        new_frame = np.concatenate([[True], (np.diff(seg[idx]) != 0) | (np.diff(t[idx]) != 0)])
        frame = np.cumsum(new_frame) - 1
        n = int(frame[-1]) + 1
        i2 = np.full(n, -1, dtype=np.int64)
        i3 = np.full(n, -1, dtype=np.int64)
        i2[frame[is_3d[idx] == 0]] = idx[is_3d[idx] == 0]
        i3[frame[is_3d[idx] == 1]] = idx[is_3d[idx] == 1]
        base = np.where(i2 >= 0, i2, i3)
        cols2 = values[base, 2:6]  # confidence, norm x/y, diameter: the 2d detector's when present
        cols3 = np.where((i3 >= 0)[:, None], values[np.maximum(i3, 0), 6:], NAN)
        names = KINDS[StreamKind.PUPIL].column_names
        merged = np.column_stack([cols2, cols3])
        columns: dict[str, Any] = {"eye_id": np.full(n, e, dtype=np.int64)}
        columns.update({c: merged[:, i] for i, c in enumerate(names[1:])})
        t_frame, seg_frame = t[base], seg[base]
        out.append(
            DeviceStream(
                kind=StreamKind.PUPIL,
                stream_id=f"{rd.participant}/pupil{e}",
                clock=rd.clock,
                t_device_ns=t_frame,
                columns=columns,
                device=DEVICE,
                frame_id=f"{rd.participant}/eye{e}_camera",
                participant=rd.participant,
                rate_hz=nominal_rate_hz(t_frame, seg_frame),
                metadata={
                    "source_file": pl.path.name,
                    "datums_2d": int((i2 >= 0).sum()),
                    "datums_3d": int((i3 >= 0).sum()),
                },
                segment=_segment_column(seg_frame, rd.authority),
            )
        )
    return out


def _event_stream(rd: _Reading, pl: Pldata[Any], stream_id: str, category: str) -> DeviceStream:
    t = pl.t_ns
    seg = _segments_of(rd, pl, None)
    idx = _order(seg, t)
    rows = [pl.rows[i] for i in idx.tolist()]
    columns: dict[str, Any] = {
        "duration_ns": np.asarray([r[0] for r in rows], dtype=np.int64),
        "category": [category] * len(rows),
        "label": [r[1] for r in rows],
        "payload_json": [r[2] for r in rows],
    }
    return DeviceStream(
        kind=StreamKind.EVENT,
        stream_id=stream_id,
        clock=rd.clock,
        t_device_ns=t[idx],
        columns=columns,
        device=DEVICE,
        frame_id="world",
        participant=rd.participant,
        metadata={"source_file": pl.path.name},
        segment=_segment_column(seg[idx], rd.authority),
    )


def _device_video(rd: _Reading, world: WorldFrames, meta: dict[str, str]) -> tuple[DeviceVideo, Attachment | None]:
    intr_path = rd.folder / "world.intrinsics"
    intr = read_intrinsics(intr_path)
    size = (intr.width_px, intr.height_px) if intr is not None else None
    if size is None:
        size = video_size(world.video) or _csv_resolution(meta.get("World Camera Resolution", ""))
        if size is not None:
            intr = read_intrinsics(intr_path, size)
    if size is None:
        rd.warnings.append(f"{world.video}: image size unknown (no intrinsics, unreadable video)")
    attachment = None
    if intr_path.is_file():
        rd.files.append((intr_path, "world intrinsics"))
    if intr is not None:
        attachment = Attachment(f"{rd.participant}/world.intrinsics.json", intrinsics_json(intr), "application/json")
    n_seg_video = int(world.segment.max()) + 1 if len(world.segment) else 1
    video = DeviceVideo(
        stream_id=f"{rd.participant}/world",
        clock=rd.clock,
        path=world.video,
        t_device_ns=world.t_ns,
        frame_index=world.frame_index,
        width_px=size[0] if size else 0,
        height_px=size[1] if size else 0,
        device=DEVICE,
        frame_id=f"{rd.participant}/world_camera_optical",
        participant=rd.participant,
        rate_hz=nominal_rate_hz(world.t_ns, world.segment),
        intrinsics=intr,
        gaze_stream=f"{rd.participant}/gaze",
        segment=world.segment if n_seg_video > 1 else None,
    )
    return video, attachment


def _csv_resolution(text: str) -> tuple[int, int] | None:
    m = re.fullmatch(r"\s*(\d+)\s*x\s*(\d+)\s*", text)
    return (int(m.group(1)), int(m.group(2))) if m else None

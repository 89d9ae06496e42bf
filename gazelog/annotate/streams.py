"""The streams of one session the labeller needs, read from a dataset into arrays."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.errors import InvalidDataError
from gazelog.formats.kinds import StreamKind
from gazelog.formats.manifest import SessionInfo
from gazelog.formats.reader import DatasetReader

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class PoseTrack:
    t_ns: IntArray
    position_m: FloatArray
    rotation_xyzw: FloatArray


@dataclass(frozen=True)
class TrialSpan:
    trial_id: str
    action: str
    condition: str
    object_name: str
    start_ns: int
    stop_ns: int


@dataclass(frozen=True)
class GazeRays:
    t_ns: IntArray
    confidence: FloatArray
    origin_m: FloatArray
    direction: FloatArray


@dataclass(frozen=True)
class WorldFrames:
    stream: str
    clock: str
    t_ns: IntArray
    t_device_ns: IntArray
    frame_index: IntArray


@dataclass(frozen=True)
class SessionStreams:
    """Every pose stream, every participant's trials, and the session's span."""

    session: str
    participants: tuple[str, ...]
    start_ns: int
    stop_ns: int
    poses: dict[str, PoseTrack]
    trials: dict[str, tuple[TrialSpan, ...]]


def _times(table: Any) -> IntArray:
    out: IntArray = table.column("t").cast("int64").to_numpy()
    return out


def _floats(table: Any, names: tuple[str, ...]) -> FloatArray:
    out: FloatArray = np.column_stack([table.column(k).to_numpy(zero_copy_only=False) for k in names]).astype(
        np.float64
    )
    return out


def read_session_streams(ds: DatasetReader, info: SessionInfo) -> SessionStreams:
    poses: dict[str, PoseTrack] = {}
    ids = [s.id for s in info.streams if s.kind == StreamKind.POSE.value]
    if ids:
        table = ds.table(StreamKind.POSE, sessions=[info.id], streams=ids, output="arrow")
        names = table.column("stream").to_pylist()
        t = _times(table)
        pos = _floats(table, ("x_m", "y_m", "z_m"))
        q = _floats(table, ("qx", "qy", "qz", "qw"))
        arr = np.asarray(names, dtype=object)
        for sid in ids:
            m = arr == sid
            if m.any():
                poses[sid] = PoseTrack(t[m], pos[m], q[m])
    trials = read_trials(ds, info)
    return SessionStreams(info.id, info.participants, info.start_ns, info.stop_ns, poses, trials)


def read_trials(ds: DatasetReader, info: SessionInfo) -> dict[str, tuple[TrialSpan, ...]]:
    """Each participant's trials (their ``trial`` stream), in time order."""
    trials: dict[str, tuple[TrialSpan, ...]] = {}
    tids = [s for s in info.streams if s.kind == StreamKind.TRIAL.value and s.participant is not None]
    if tids:
        table = ds.table(StreamKind.TRIAL, sessions=[info.id], streams=[s.id for s in tids], output="arrow")
        rows = table.to_pydict()
        t = _times(table)
        for s in tids:
            spans = [
                TrialSpan(
                    rows["trial_id"][i],
                    rows["action"][i],
                    rows["condition"][i],
                    rows["object_name"][i],
                    int(t[i]),
                    int(t[i]) + int(rows["duration_ns"][i]),
                )
                for i in range(len(t))
                if rows["stream"][i] == s.id
            ]
            assert s.participant is not None
            trials[s.participant] = tuple(sorted(spans, key=lambda sp: sp.start_ns))
    return trials


def read_gaze_rays(ds: DatasetReader, info: SessionInfo, participant: str) -> GazeRays:
    """``<participant>/gaze_ray``; a clear error when there is gaze but no head tracking."""
    sid = f"{participant}/gaze_ray"
    have = {s.id for s in info.streams}
    if sid not in have:
        gaze = f"{participant}/gaze"
        if gaze in have:
            head = f"{participant}/head"
            why = (
                "the head is not tracked" if head not in have else "the session was not written by gazelog's converter"
            )
            raise InvalidDataError(
                f"session {info.id!r} stream {gaze!r}",
                found=f"gaze without a world-frame gaze ray ({sid} is missing: {why})",
                expected=f"head tracking ({head}), from which 'gazelog convert' derives {sid}",
            )
        raise InvalidDataError(
            f"session {info.id!r} participant {participant!r}", found="no gaze stream", expected=f"{sid} (or {gaze})"
        )
    table = ds.table(StreamKind.GAZE_RAY, sessions=[info.id], streams=[sid], output="arrow")
    return GazeRays(
        _times(table),
        table.column("confidence").to_numpy().astype(np.float64),
        _floats(table, ("origin_x_m", "origin_y_m", "origin_z_m")),
        _floats(table, ("direction_x", "direction_y", "direction_z")),
    )


def read_world_frames(ds: DatasetReader, info: SessionInfo, participant: str) -> WorldFrames:
    """The participant's world-camera frames (the ``video_frame`` stream ``<participant>/world``)."""
    sid = f"{participant}/world"
    frames = [s for s in info.streams if s.kind == StreamKind.VIDEO_FRAME.value and s.participant == participant]
    chosen = next((s for s in frames if s.id == sid), frames[0] if frames else None)
    if chosen is None:
        raise InvalidDataError(
            f"session {info.id!r} participant {participant!r}",
            found="no world-video frames",
            expected=f"a video_frame stream ({sid}) whose frames the labels refer to",
        )
    table = ds.table(StreamKind.VIDEO_FRAME, sessions=[info.id], streams=[chosen.id], output="arrow")
    return WorldFrames(
        chosen.id,
        chosen.clock,
        _times(table),
        table.column("t_device_ns").to_numpy().astype(np.int64),
        table.column("frame_index").to_numpy().astype(np.int64),
    )

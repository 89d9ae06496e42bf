"""``gazelog label auto``: label every session of a dataset and store the labels in it."""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gazelog import __version__
from gazelog.annotate.labeller import CUES, LabelParams, ParticipantLabels, label_participant
from gazelog.annotate.scene import SessionScene, build_scene
from gazelog.annotate.scene_file import SCENE_ATTACHMENT, SceneModel
from gazelog.annotate.store import (
    AUTO_SOURCE,
    CARRIES_STREAM,
    EventStream,
    LabelKind,
    LabelRows,
    LabelStream,
    StreamRef,
    events_stream_id,
    frame_stream_id,
    next_revision,
    sample_stream_id,
    write_labels,
)
from gazelog.annotate.streams import read_gaze_rays, read_session_streams, read_world_frames
from gazelog.errors import InvalidDataError
from gazelog.formats.kinds import StreamKind
from gazelog.formats.manifest import SessionInfo
from gazelog.formats.reader import DatasetReader
from gazelog.parallel import Progress, no_progress


@dataclass(frozen=True)
class AutoLabelResult:
    """What was labelled for one participant of one session."""

    session: str
    participant: str
    frames: int
    frames_labelled: int
    samples: int
    fixations: int
    cue_frames: dict[str, int]
    notes: tuple[str, ...] = field(default_factory=tuple)
    #: The constant gaze offset found and taken out (degrees), None if there were too few fixations.
    gaze_offset_deg: float | None = None


def session_scene_model(ds: DatasetReader, info: SessionInfo) -> SceneModel:
    """The scene model the converter stored with the session, or a clear error."""
    data = ds.attachments(info.id).get(SCENE_ATTACHMENT)
    if data is None:
        raise InvalidDataError(
            f"session {info.id!r}",
            found="no scene model (the study file has no [study] scene, or the session was converted without it)",
            expected=(
                "a scene file named in the study file's [study] scene (docs/scene-file.md) when converting, "
                "or one given with --scene"
            ),
        )
    return SceneModel.from_json(data, where=f"{ds.root}: session {info.id!r} attachment {SCENE_ATTACHMENT}")


def _gaze_participants(info: SessionInfo) -> list[str]:
    kinds = {StreamKind.GAZE.value, StreamKind.GAZE_RAY.value}
    return [p for p in info.participants if any(s.participant == p and s.kind in kinds for s in info.streams)]


def _streams_for(
    info: SessionInfo, lab: ParticipantLabels, revision: int, annotator: str
) -> tuple[list[LabelStream], EventStream]:
    frames, samples = lab.frames, lab.samples
    p = lab.participant
    ray_info = info.stream(f"{p}/gaze_ray")
    frame_info = info.stream(frames.stream)
    keep = lab.frame_labels.code >= 0
    frame_rows = LabelRows(
        frames.t_ns[keep],
        frames.frame_index[keep],
        [CUES[c].value for c in lab.frame_labels.code[keep]],
        lab.frame_labels.score[keep],
        lab.frame_labels.angle_deg[keep],
        frames.t_device_ns[keep],
    )
    sample_rows = LabelRows(
        lab.rays.t_ns,
        frames.frame_index[lab.sample_frame] if len(frames.frame_index) else np.zeros(len(lab.rays.t_ns), np.int64),
        [CUES[c].value for c in samples.code],
        samples.score,
        samples.angle_deg,
    )
    ray_ref = StreamRef(ray_info.id, ray_info.clock, ray_info.device)
    frame_ref = StreamRef(frame_info.id, frame_info.clock, frame_info.device)
    derived = (frame_info.id, ray_info.id)
    off = lab.offset
    extra: dict[str, Any] = (
        {}
        if off is None
        else {
            "gaze_offset_deg": round(off.angle_deg, 4),
            "gaze_offset_applied": off.applied,
            "gaze_offset_xyzw": json.dumps([round(v, 8) for v in off.rotation_xyzw]),
            "gaze_offset_fixations": off.fixations,
        }
    )
    streams = [
        LabelStream(
            frame_stream_id(p, AUTO_SOURCE),
            p,
            AUTO_SOURCE,
            LabelKind.AUTO,
            annotator,
            revision,
            frame_rows,
            frame_ref,
            derived,
            extra,
        ),
        LabelStream(
            sample_stream_id(p, AUTO_SOURCE),
            p,
            AUTO_SOURCE,
            LabelKind.AUTO,
            annotator,
            revision,
            sample_rows,
            ray_ref,
            derived,
            extra,
        ),
    ]
    ev = lab.events
    events = EventStream(
        events_stream_id(p),
        p,
        np.array([e.start_ns for e in ev], dtype=np.int64),
        {
            "duration_ns": np.array([e.stop_ns - e.start_ns for e in ev], dtype=np.int64),
            "category": [e.kind.value for e in ev],
            "label": [_event_cue(lab, e.start_index) if e.kind.value == "fixation" else "" for e in ev],
            "payload_json": [
                json.dumps(
                    {
                        "dispersion_deg": _finite(e.dispersion_deg),
                        "peak_velocity_deg_s": _finite(e.peak_velocity_deg_s),
                        "direction": [_finite(v) for v in e.direction],
                        "confidence": _finite(e.confidence),
                    }
                )
                for e in ev
            ],
        },
        ray_ref,
        (ray_info.id,),
    )
    return streams, events


def _finite(v: float) -> float | None:
    return round(float(v), 6) if np.isfinite(v) else None


def _event_cue(lab: ParticipantLabels, i: int) -> str:
    c = int(lab.samples.code[i])
    return CUES[c].value if c >= 0 else ""


def auto_label_session(
    root: Path,
    session: str,
    *,
    scene: SceneModel | None = None,
    params: LabelParams | None = None,
) -> list[AutoLabelResult]:
    """Label every participant with gaze in ``session`` and store the labels (one atomic update)."""
    params = params or LabelParams()
    with DatasetReader(root) as ds:
        info = ds.session(session)
        model = scene if scene is not None else session_scene_model(ds, info)
        data = read_session_streams(ds, info)
        placed = build_scene(model, data)
        who = _gaze_participants(info)
        if not who:
            raise InvalidDataError(f"session {session!r}", found="no gaze streams", expected="a participant with gaze")
        labelled = [
            label_participant(
                placed,
                p,
                read_gaze_rays(ds, info, p),
                read_world_frames(ds, info, p),
                params,
                head=data.poses.get(f"{p}/head"),
            )
            for p in who
        ]
    annotator = f"gazelog {__version__} ({params.fixation_method.value})"
    streams: list[LabelStream] = []
    events: list[EventStream] = []
    results = []
    for lab in labelled:
        revision = next_revision(info, lab.participant, AUTO_SOURCE)
        s, e = _streams_for(info, lab, revision, annotator)
        streams.extend(s)
        events.append(e)
        counts = Counter(s[0].rows.cue)
        results.append(
            AutoLabelResult(
                session,
                lab.participant,
                len(lab.frames.t_ns),
                int((lab.frame_labels.code >= 0).sum()),
                len(lab.rays.t_ns),
                sum(1 for ev in lab.events if ev.kind.value == "fixation"),
                {c.value: counts.get(c.value, 0) for c in CUES},
                placed.notes,
                lab.offset.angle_deg if lab.offset is not None and lab.offset.applied else None,
            )
        )
    if placed.carries:
        events.append(_carries(placed, info))
    write_labels(root, session, streams, events)
    return results


def _carries(placed: SessionScene, info: SessionInfo) -> EventStream:
    rows = placed.carries
    parts = ("right_wrist", "left_wrist", "hand")
    hands = [
        s for s in info.streams if s.participant is not None and any(s.id == f"{s.participant}/{b}" for b in parts)
    ]
    # On the hands' clock: the carries are read off their motion.
    ref = StreamRef(hands[0].id, hands[0].clock, hands[0].device) if hands else StreamRef("", "reference", "gazelog")
    return EventStream(
        CARRIES_STREAM,
        None,
        np.array([c.start_ns for _, c in rows], dtype=np.int64),
        {
            "duration_ns": np.array([c.stop_ns - c.start_ns for _, c in rows], dtype=np.int64),
            "category": ["carry"] * len(rows),
            "label": [name for name, _ in rows],
            "payload_json": [
                json.dumps(
                    {"participant": c.participant, "put_down": c.released, "end_m": [round(v, 4) for v in c.release_m]}
                )
                for _, c in rows
            ],
        },
        ref,
        tuple(sorted(s.id for s in hands)),
    )


def auto_label_dataset(
    root: Path,
    *,
    sessions: Sequence[str] | None = None,
    scene: SceneModel | None = None,
    params: LabelParams | None = None,
    progress: Progress = no_progress,
) -> list[AutoLabelResult]:
    with DatasetReader(root) as ds:
        ids = [s.id for s in ds.sessions] if sessions is None else [ds.session(s).id for s in sessions]
    out: list[AutoLabelResult] = []
    for k, sid in enumerate(ids):
        out.extend(auto_label_session(root, sid, scene=scene, params=params))
        progress("label", k + 1, len(ids))
    return out

"""A whole study: every session of a study file converted into one dataset, in parallel, resumably.

Each session is read, synchronised and committed on its own (in a worker process with
``jobs > 1``), so a failed session leaves nothing behind and does not stop the others.
Sessions the dataset already has are skipped, so running the command again after a failure
or an interruption converts only what is missing.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from gazelog.annotate.scene_file import SceneModel, read_scene_file
from gazelog.converters.session import SessionInput, write_session
from gazelog.converters.source import SourceRecording
from gazelog.errors import GazelogError, UsageError
from gazelog.formats.writer import DatasetWriter
from gazelog.haptic_scene import HapticScene, read_haptic_scene
from gazelog.parallel import Progress, default_jobs, no_progress, run_parallel
from gazelog.studyfile import (
    BODY_PART_ROLES,
    Session,
    Source,
    SourceKind,
    StudyFile,
    read_study_file,
    resolve_study_path,
)


def rename_clock(rec: SourceRecording, old: str, new: str) -> SourceRecording:
    """The recording with its clock ``old`` called ``new`` (the study file names the clocks)."""
    if old == new:
        return rec
    return replace(
        rec,
        clocks=tuple(replace(c, clock_id=new) if c.clock_id == old else c for c in rec.clocks),
        streams=tuple(replace(s, clock=new) if s.clock == old else s for s in rec.streams),
        videos=tuple(replace(v, clock=new) if v.clock == old else v for v in rec.videos),
        anchors=tuple(replace(a, clock=new) if a.clock == old else a for a in rec.anchors),
        raw_channels=tuple(replace(r, clock=new) if r.clock == old else r for r in rec.raw_channels),
    )


def read_source(
    src: Source, root: Path, *, time_zone: str | None, lenient: bool = False, require_video: bool = True
) -> SourceRecording:
    """Convert one source of a study file (its main clock renamed to the study file's ``clock``)."""
    path = src.resolved(root)
    participant = src.participant or ""
    rec: SourceRecording
    if src.kind is SourceKind.PUPIL:
        from gazelog.converters.pupil import read_pupil_recording

        rec = read_pupil_recording(path, participant=participant, lenient=lenient, require_video=require_video)
    elif src.kind is SourceKind.PUPIL_EXPORT:
        from gazelog.converters.pupil_export import read_pupil_export

        rec = read_pupil_export(path, participant=participant, lenient=lenient)
    elif src.kind is SourceKind.MOTIVE:
        from gazelog.converters.motive import read_motive

        # Body parts become <participant>/<role>; objects and robots keep their names (motive/<name>).
        bodies = {b.name: (b.participant, b.role.value) for b in src.rigid_bodies if b.role in BODY_PART_ROLES}
        rec = read_motive(path, rigid_bodies=bodies, time_zone=time_zone, lenient=lenient)
    elif src.kind is SourceKind.VR:
        from gazelog.converters.vr import read_vr_log

        rec = read_vr_log(path, participant=participant, time_zone=time_zone, lenient=lenient)
    else:
        from gazelog.converters.rosbag import read_rosbag

        rec = read_rosbag(path, participant=src.participant, lenient=lenient)
    return rename_clock(rec, rec.clocks[0].clock_id, src.clock) if rec.clocks else rec


def session_input(study: StudyFile, session: Session, root: Path, *, lenient: bool, video: str) -> SessionInput:
    recs = tuple(
        read_source(s, root, time_zone=study.study.time_zone, lenient=lenient, require_video=video != "none")
        for s in session.sources
    )
    offsets = {
        s.participant: s.camera_offset_m
        for s in session.sources
        if s.participant is not None and s.camera_offset_m is not None
    }
    scene = study_scene(study, root)
    haptic = study_haptic_scene(study, root)
    return SessionInput(
        session.id, session.participants, recs, session.trials, offsets, dict(session.metadata), scene, haptic
    )


def study_scene(study: StudyFile, root: Path) -> SceneModel | None:
    """The study's scene model, when its ``scene`` is a scene file (``.toml``; the haptic study's
    target list is JSON and not a labelling scene)."""
    rel = study.study.scene
    if rel is None or not rel.endswith(".toml"):
        return None
    return read_scene_file(resolve_study_path(root, rel))


def study_haptic_scene(study: StudyFile, root: Path) -> HapticScene | None:
    """A haptic study's scene (``.json``: the targets, the robot, the safety plane), checked."""
    rel = study.study.scene
    if rel is None or not rel.endswith(".json"):
        return None
    return read_haptic_scene(resolve_study_path(root, rel))


def dataset_study(study: StudyFile) -> dict[str, Any]:
    """The dataset's ``study`` metadata, from the study file."""
    s = study.study
    meta: dict[str, Any] = {
        "id": s.id,
        "name": s.name,
        "time_zone": s.time_zone,
        "metadata": {"kind": s.kind.value, "study_file_format": "gazelog-study 1"},
    }
    if s.description:
        meta["description"] = s.description
    if s.paper:
        meta["paper"] = s.paper
    return meta


@dataclass(frozen=True)
class SessionOutcome:
    session_id: str
    #: ``converted``, ``skipped`` (already in the dataset) or ``failed``.
    status: str
    seconds: float = 0.0
    error: str = ""
    warnings: tuple[str, ...] = ()
    skipped_records: int = 0


@dataclass(frozen=True)
class _Job:
    study_path: Path
    out: Path
    session_id: str
    video: str
    lenient: bool
    overwrite: bool


def _participants(study: StudyFile) -> list[dict[str, Any]]:
    out = []
    for p in study.participants:
        meta = {k: v for k, v in (("handedness", p.handedness and p.handedness.value), ("group", p.group)) if v}
        out.append({"id": p.id, "metadata": meta})
    return out


def convert_one(job: _Job) -> SessionOutcome:
    """Convert one session of the study (a worker's job); failures come back as outcomes."""
    t0 = time.perf_counter()
    try:
        study = read_study_file(job.study_path)
        session = study.session(job.session_id)
        with DatasetWriter(job.out, study=dataset_study(study), participants=_participants(study)) as ds:
            if ds.has_session(session.id) and not job.overwrite:
                return SessionOutcome(session.id, "skipped")
            inp = session_input(study, session, job.study_path.parent, lenient=job.lenient, video=job.video)
            _, solution = write_session(
                ds, inp, video=job.video, overwrite=job.overwrite, options={"lenient": job.lenient}
            )
        warnings = solution.warnings + tuple(w for r in inp.recordings for w in r.warnings)
        skipped = sum(r.skipped for r in inp.recordings)
        return SessionOutcome(session.id, "converted", time.perf_counter() - t0, "", warnings, skipped)
    except GazelogError as exc:
        return SessionOutcome(job.session_id, "failed", time.perf_counter() - t0, str(exc))


def convert_study(
    study_path: str | Path,
    out: str | Path,
    *,
    jobs: int | None = None,
    video: str = "jpeg",
    lenient: bool = False,
    overwrite: bool = False,
    sessions: list[str] | None = None,
    progress: Progress = no_progress,
) -> list[SessionOutcome]:
    """Convert every session (or those named) of the study file at ``study_path`` into ``out``."""
    path = Path(study_path)
    study = read_study_file(path)
    ids = [s.id for s in study.sessions]
    if sessions:
        unknown = [s for s in sessions if s not in ids]
        if unknown:
            raise UsageError(f"no session {unknown[0]!r} in {path}; it has {', '.join(ids)}")
        ids = [s for s in ids if s in sessions]
    root = Path(out).resolve()
    jobs_list = [_Job(path.resolve(), root, sid, video, lenient, overwrite) for sid in ids]
    # The workers then open an existing dataset rather than race to create it.
    writer = DatasetWriter(root, study=dataset_study(study), participants=_participants(study))
    created = writer.create_empty()
    try:
        outcomes = run_parallel(convert_one, jobs_list, jobs=jobs or default_jobs(), progress=progress, stage="convert")
    finally:
        if created and not any((root / "sessions").glob("*")):
            writer.remove_if_empty()
    return outcomes


def summary(outcomes: list[SessionOutcome]) -> Mapping[str, int]:
    counts = {"converted": 0, "skipped": 0, "failed": 0}
    for o in outcomes:
        counts[o.status] += 1
    return counts

"""The ``study.toml`` of a simulated handover study (format: ``docs/study-file.md``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from gazelog.simulate.handover_scene_file import SCENE_FILE_NAME
from gazelog.simulate.handover_session import TIME_ZONE
from gazelog.simulate.params import MountParams
from gazelog.simulate.plan import SessionPlan
from gazelog.simulate.runner import Scale
from gazelog.studyfile import (
    Action,
    BodyRole,
    GeneratorInfo,
    Handedness,
    Participant,
    RigidBody,
    Session,
    Source,
    SourceKind,
    StudyFile,
    StudyInfo,
    StudyKind,
    Trial,
)

PAPER = "Robot Learning Physical Object Properties from Human Visual Cues (paper 000)"


def _pupil_path(session: str, participant: str) -> str:
    return f"sessions/{session}/pupil/{participant}/000"


def study_file_for(
    plans: Sequence[SessionPlan],
    mocap: Mapping[str, Mapping[str, Any]],
    *,
    scale: Scale,
    seed: int,
    player_export: bool,
    version: str,
    camera_offset_m: tuple[float, float, float] = MountParams().offset_m,
) -> StudyFile:
    """``mocap[session]`` is what the motion-capture job reported: the Motive file and the trials."""
    sessions = []
    for pl in plans:
        sources = []
        for pid in pl.participants:
            # The lab's measured offset is the headset's design value, not each fitting's true one.
            pupil = Source(SourceKind.PUPIL, _pupil_path(pl.session_id, pid), f"{pid}/pupil", pid, (), camera_offset_m)
            sources.append(pupil)
            if player_export:
                path = _pupil_path(pl.session_id, pid) + "/exports/000"
                sources.append(Source(SourceKind.PUPIL_EXPORT, path, f"{pid}/pupil", pid))
        bodies = tuple(
            RigidBody(f"{pid}_{part}", role, pid)
            for pid in pl.participants
            for part, role in (("head", BodyRole.HEAD), ("wrist", BodyRole.RIGHT_WRIST))
        )
        info = mocap[pl.session_id]
        sources.append(Source(SourceKind.MOTIVE, info["motive"], "motive", None, bodies))
        trials = tuple(
            Trial(
                index=t["trial"],
                action=Action(t["action"]),
                participant=t["participant"],
                partner=t["partner"],
                condition=t["condition"],
                object=t["cup"],
                start_label=t["action"],
                stop_label="end",
            )
            for t in info["trials"]
        )
        sessions.append(
            Session(
                pl.session_id,
                pl.participants,
                tuple(sources),
                trials,
                {"pair": pl.pair, "repetition": pl.repetition, "date": info["date"]},
            )
        )
    participants = tuple(
        Participant(pid, Handedness.RIGHT, f"pair{pl.pair}")
        for pl in plans
        if pl.repetition == 1
        for pid in pl.participants
    )
    study = StudyInfo(
        id=f"handover-sim-{scale.value}-seed{seed}",
        kind=StudyKind.HANDOVER,
        name=f"Simulated handover study ({scale.value} scale, seed {seed})",
        time_zone=TIME_ZONE,
        description=(
            "Two participants across a table pass cups (empty, half, full) and move them around a puzzle, "
            "recorded with Pupil Core glasses and OptiTrack Motive; written by gazelog simulate handover."
        ),
        paper=PAPER,
        scene=SCENE_FILE_NAME,
        truth="truth",
        generator=GeneratorInfo("gazelog simulate handover", version, seed, scale.value),
    )
    return StudyFile(study, participants, tuple(sessions))

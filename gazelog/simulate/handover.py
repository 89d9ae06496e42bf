"""``gazelog simulate handover``: the handover study of paper 000 in the devices' own file formats.

Output (documented in ``docs/simulation.md``)::

    RAW/study.toml
    RAW/sessions/<session>/pupil/<participant>/000/      Pupil Capture recording (+ exports/000/)
    RAW/sessions/<session>/motive/Take <local time>.csv  OptiTrack Motive CSV 1.23
    RAW/truth/study.json, RAW/truth/<session>/...        ground truth

Each session is written by three jobs (one per Pupil recording, one for the motion capture
and the session's truth) that run in parallel processes and each recompute the session's
simulation from its seed.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2

from gazelog import __version__
from gazelog.errors import UsageError
from gazelog.simulate import handover_files as F
from gazelog.simulate.camera import WorldCamera
from gazelog.simulate.handover_pupil import simulate_pupil
from gazelog.simulate.handover_session import TIME_ZONE, simulate_session
from gazelog.simulate.params import DEFAULT_PARAMS, HandoverParams
from gazelog.simulate.plan import SessionPlan, plan_study
from gazelog.simulate.runner import Progress, Scale, no_progress, output_folder, run_parallel
from gazelog.simulate.truth import write_json


@dataclass(frozen=True)
class HandoverResult:
    out: Path
    sessions: tuple[str, ...]
    participants: tuple[str, ...]
    trials: int
    world_frames: int


@dataclass(frozen=True)
class _Job:
    plan: SessionPlan
    part: str
    who: int
    root: str
    player_export: bool
    room_seed: int
    params: HandoverParams


def _run_job(job: _Job) -> dict[str, Any]:
    if multiprocessing.parent_process() is not None:
        # One OpenCV thread per worker: the workers already use every core.
        cv2.setNumThreads(1)
    sim = simulate_session(job.plan, job.params)
    root = Path(job.root)
    if job.part == "mocap":
        return F.write_mocap_and_truth(sim, root, job.params)
    camera = WorldCamera()
    ps = simulate_pupil(sim, job.who, job.params, camera)
    return F.write_pupil_and_truth(
        sim, ps, job.who, root, camera, room_seed=job.room_seed, player_export=job.player_export
    )


def simulate_handover(
    out: str | Path,
    *,
    scale: str = "small",
    seed: int = 0,
    player_export: bool = False,
    overwrite: bool = False,
    jobs: int | None = None,
    progress: Progress = no_progress,
    params: HandoverParams = DEFAULT_PARAMS,
) -> HandoverResult:
    """Simulate the handover study into ``out`` (absent or empty, unless ``overwrite``)."""
    sc = Scale.parse(scale)
    if seed < 0:
        raise UsageError(f"seed must be a non-negative integer, got {seed}")
    plans = plan_study(sc, seed)
    out = Path(out)
    with output_folder(out, overwrite=overwrite) as staging:
        work = [
            _Job(pl, part, who, str(staging), player_export, seed, params)
            for pl in plans
            for part, who in (("pupil", 0), ("pupil", 1), ("mocap", -1))
        ]
        results = run_parallel(_run_job, work, jobs=jobs, progress=progress, stage="simulate handover sessions")
        mocap = {job.plan.session_id: r for job, r in zip(work, results, strict=True) if job.part == "mocap"}
        sessions = [_plan_json(pl) for pl in plans]
        F.write_study_toml(staging, plans, mocap, scale=sc, seed=seed, player_export=player_export)
        write_json(
            staging / "truth" / "study.json",
            {
                "generator": {"name": "gazelog simulate handover", "version": __version__},
                "seed": seed,
                "scale": sc.value,
                "time_zone": TIME_ZONE,
                "player_export": player_export,
                "sessions": sessions,
                "parameters": _params_json(params),
            },
        )
    return HandoverResult(
        out=out,
        sessions=tuple(pl.session_id for pl in plans),
        participants=tuple(sorted({p for pl in plans for p in pl.participants}, key=lambda s: int(s[1:]))),
        trials=sum(len(r["trials"]) for r in mocap.values()),
        world_frames=sum(r.get("world_frames", 0) for r in results),
    )


def _plan_json(plan: SessionPlan) -> dict[str, Any]:
    return {
        "id": plan.session_id,
        "pair": plan.pair,
        "repetition": plan.repetition,
        "participants": list(plan.participants),
        "seed": plan.seed,
        "instructions": [
            {"index": i.index, "action": i.action.value, "actor": plan.participants[i.actor], "fill": i.fill}
            for i in plan.instructions
        ],
    }


def _params_json(params: HandoverParams) -> dict[str, Any]:
    def conv(v: Any) -> Any:
        if isinstance(v, Mapping):
            return {getattr(k, "value", k): conv(x) for k, x in v.items()}
        if isinstance(v, tuple | list):
            return [conv(x) for x in v]
        return v

    return {f.name: conv(dict(dataclasses.asdict(getattr(params, f.name)))) for f in dataclasses.fields(params)}

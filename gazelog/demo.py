"""``gazelog demo``: the main job, from simulated recordings to a checked dataset.

Stages (later capabilities add theirs): simulate both studies in the devices' own file formats
(``raw/handover``, ``raw/haptic``, with their ground truth), write a synthetic study into a
dataset, validate it, and summarise it. Until the converters exist, the dataset stage writes the
synthetic two-person sessions of :mod:`gazelog.synthetic` directly.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from gazelog.errors import UsageError
from gazelog.formats.validate import ValidationReport, validate_dataset
from gazelog.formats.writer import DatasetWriter
from gazelog.simulate.handover import HandoverResult, simulate_handover
from gazelog.simulate.haptic import HapticResult, simulate_haptic
from gazelog.synthetic import START_NS, write_synthetic_session
from gazelog.timebase import NS_PER_S

Progress = Callable[[str, int, int], None]

DEMO_STUDY = {
    "id": "handover-demo",
    "name": "gazelog demo: synthetic handover sessions",
    "description": "Two participants across a table, head and wrist rigid bodies, Pupil-like gaze and world video.",
    "paper": "Robot Learning Physical Object Properties from Human Visual Cues (paper 000)",
    "time_zone": "Europe/Lisbon",
}


@dataclass(frozen=True)
class DemoResult:
    out: Path
    dataset: Path
    validation: ValidationReport
    handover: HandoverResult | None = None
    haptic: HapticResult | None = None


def _quiet(stage: str, done: int, total: int) -> None:
    return None


def run_demo(
    out: str | Path,
    *,
    sessions: int = 2,
    duration_s: float = 30.0,
    seed: int = 0,
    overwrite: bool = False,
    progress: Progress = _quiet,
    simulate: bool = True,
    scale: str = "small",
) -> DemoResult:
    """Run every stage into ``out`` (which must be absent or empty unless ``overwrite``)."""
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise UsageError("output folder exists and is not empty (pass --overwrite to replace it)", path=out)
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    handover = haptic = None
    if simulate:
        handover = simulate_handover(out / "raw" / "handover", scale=scale, seed=seed, progress=progress)
        haptic = simulate_haptic(out / "raw" / "haptic", scale=scale, seed=seed, progress=progress)
    dataset = out / "dataset"
    with DatasetWriter(dataset, study=DEMO_STUDY) as writer:
        for i in range(sessions):
            progress("write sessions", i, sessions)
            with writer.session(
                f"s{i + 1:02d}",
                participants=["p1", "p2"],
                converter="gazelog.synthetic",
                metadata={"repetition": i + 1},
            ) as sw:
                write_synthetic_session(
                    sw, duration_s=duration_s, seed=seed + i, start_ns=START_NS + i * int((duration_s + 60) * NS_PER_S)
                )
        progress("write sessions", sessions, sessions)
    progress("validate", 0, 1)
    report = validate_dataset(dataset)
    progress("validate", 1, 1)
    return DemoResult(out=out, dataset=dataset, validation=report, handover=handover, haptic=haptic)

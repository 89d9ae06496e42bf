"""``gazelog demo``: the main job, from simulated recordings to checked, synchronised, labelled datasets.

Stages (later capabilities add theirs): simulate both studies in the devices' own file formats
(``raw/handover``, ``raw/haptic``, with their ground truth); convert each study into a dataset
(``dataset`` for the handover study, ``haptic-dataset``), synchronising the clocks; label every
world-video frame of the handover dataset with its gaze cue automatically, import the
simulator's true cues as a second label source and score one against the other
(``labels/``); validate the datasets; evaluate the synchronisation against the truth and write
its report and figure (``sync/``); analyse the handover study as paper 000 does
(``analysis/handover/``); classify the handovers' fill level from their gaze cues with paper 000's
Echo State Network (``analysis/esn/``); and write ``report.html`` with every figure and table, the papers'
numbers beside ours; replay the haptic study through paper 001's three strategies and a UR5
simulated in MuJoCo (``analysis/replay/``). At ``scale="paper"`` the datasets are converted without the world-video
images (``--video none``: the labels and analyses need the frames' times, not their pixels),
which keeps the run within 15 minutes on 2 cores. With ``simulate=False`` it writes the synthetic two-person
sessions of :mod:`gazelog.synthetic` into ``dataset`` instead (a quick check of the format layer).
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gazelog.analysis.esn_analysis import EsnAnalysis
from gazelog.analysis.handover import HandoverAnalysis
from gazelog.analysis.replay_analysis import ReplayAnalysis
from gazelog.annotate.compare import Comparison
from gazelog.atomic import write_text
from gazelog.converters.study import SessionOutcome, convert_study
from gazelog.errors import ConversionError, UsageError
from gazelog.formats.validate import ValidationReport, validate_dataset
from gazelog.formats.writer import DatasetWriter
from gazelog.parallel import Progress, no_progress
from gazelog.simulate.handover import HandoverResult, simulate_handover
from gazelog.simulate.haptic import HapticResult, simulate_haptic
from gazelog.synthetic import START_NS, write_synthetic_session
from gazelog.timebase import NS_PER_S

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
    haptic_dataset: Path | None = None
    haptic_validation: ValidationReport | None = None
    #: ``gazelog sync evaluate`` of the handover dataset against the simulator's truth.
    sync_evaluation: dict[str, Any] | None = None
    sync_figure: Path | None = None
    #: ``label agreement`` of the automatic labels against the truth: ``all`` frames and ``handover`` frames.
    labels: LabelStage | None = None
    #: ``gazelog analyze handover`` of the handover dataset with the automatic labels.
    handover_analysis: HandoverAnalysis | None = None
    #: ``gazelog analyze replay`` of the haptic dataset, the robot executed in MuJoCo.
    replay_analysis: ReplayAnalysis | None = None
    #: ``gazelog analyze esn`` of the handover dataset (the paper grid at paper scale).
    esn_analysis: EsnAnalysis | None = None
    report: Path | None = None
    #: Wall-clock seconds per stage, in the order they ran.
    timings: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class LabelStage:
    comparisons: dict[str, Comparison]
    files: tuple[Path, ...]


def run_demo(
    out: str | Path,
    *,
    sessions: int = 2,
    duration_s: float = 30.0,
    seed: int = 0,
    overwrite: bool = False,
    progress: Progress = no_progress,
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
    if not simulate:
        dataset = out / "dataset"
        _write_synthetic(dataset, sessions=sessions, duration_s=duration_s, seed=seed, progress=progress)
        return DemoResult(out=out, dataset=dataset, validation=_validate(dataset, progress))
    timings: dict[str, float] = {}

    @contextmanager
    def timed(stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        timings[stage] = time.perf_counter() - t0

    video = "jpeg" if scale == "small" else "none"
    with timed("simulate handover study"):
        handover = simulate_handover(out / "raw" / "handover", scale=scale, seed=seed, progress=progress)
    with timed("simulate haptic study"):
        haptic = simulate_haptic(out / "raw" / "haptic", scale=scale, seed=seed, progress=progress)
    dataset, haptic_dataset = out / "dataset", out / "haptic-dataset"
    with timed("convert handover study"):
        _convert(handover.out / "study.toml", dataset, progress, video)
    with timed("convert haptic study"):
        _convert(haptic.out / "study.toml", haptic_dataset, progress, video)
    truth = handover.out / "truth"
    with timed("label and score against the truth"):
        labels = _label_stage(dataset, truth, out / "labels", progress)
    with timed("validate"):
        validation = _validate(dataset, progress)
        haptic_validation = _validate(haptic_dataset, progress)
    with timed("sync report"):
        evaluation, figure = _sync_stage(dataset, truth, out / "sync", progress)
    with timed("analyse handovers"):
        analysis = _analysis_stage(dataset, truth, out / "analysis" / "handover", progress)
    with timed("classify fill levels (ESN)"):
        esn = _esn_stage(dataset, out / "analysis" / "esn", "paper" if scale == "paper" else "small", seed, progress)
    with timed("replay strategies with the UR5 (MuJoCo)"):
        replay = _replay_stage(haptic_dataset, out / "analysis" / "replay", progress)
    result = DemoResult(
        out=out,
        dataset=dataset,
        validation=validation,
        handover=handover,
        haptic=haptic,
        haptic_dataset=haptic_dataset,
        haptic_validation=haptic_validation,
        sync_evaluation=evaluation,
        sync_figure=figure,
        labels=labels,
        handover_analysis=analysis,
        replay_analysis=replay,
        esn_analysis=esn,
        timings=timings,
    )
    return _with_report(result, scale, seed, progress)


def _analysis_stage(dataset: Path, truth: Path, folder: Path, progress: Progress) -> HandoverAnalysis:
    from gazelog.analysis.handover import analyze_handover

    return analyze_handover(dataset, folder, labels="auto", truth=truth, progress=progress)


def _esn_stage(dataset: Path, folder: Path, grid: str, seed: int, progress: Progress) -> EsnAnalysis:
    from gazelog.analysis.esn_analysis import analyze_esn

    return analyze_esn(dataset, folder, labels="auto", grid=grid, seed=seed, progress=progress)


def _replay_stage(dataset: Path, folder: Path, progress: Progress) -> ReplayAnalysis:
    from gazelog.analysis.replay_analysis import analyze_replay

    return analyze_replay(dataset, folder, robot="sim", progress=progress)


def _with_report(result: DemoResult, scale: str, seed: int, progress: Progress) -> DemoResult:
    from dataclasses import replace

    from gazelog.analysis.handover_report import handover_section
    from gazelog.demo_report import write_demo_report
    from gazelog.report import Section

    progress("report", 0, 1)
    from gazelog.analysis.replay_report import replay_section

    extra: list[Section] = []
    if result.handover_analysis is not None:
        extra.append(handover_section(result.handover_analysis))
    if result.esn_analysis is not None:
        from gazelog.analysis.esn_report import esn_section

        extra.append(esn_section(result.esn_analysis))
    if result.replay_analysis is not None:
        extra.append(replay_section(result.replay_analysis))
    report = write_demo_report(result, scale=scale, seed=seed, extra=tuple(extra))
    progress("report", 1, 1)
    return replace(result, report=report)


def _convert(study: Path, dataset: Path, progress: Progress, video: str = "jpeg") -> list[SessionOutcome]:
    outcomes = convert_study(study, dataset, progress=progress, video=video)
    failed = [o for o in outcomes if o.status == "failed"]
    if failed:
        raise ConversionError(study, session=failed[0].session_id, detail=failed[0].error)
    return outcomes


def _validate(dataset: Path, progress: Progress) -> ValidationReport:
    progress("validate", 0, 1)
    report = validate_dataset(dataset)
    progress("validate", 1, 1)
    return report


def _sync_stage(dataset: Path, truth: Path, folder: Path, progress: Progress) -> tuple[dict[str, Any], Path]:
    """The sync report (JSON and figure) and its evaluation against the simulator's truth."""
    from gazelog.sync.evaluate import evaluate_dataset
    from gazelog.sync.report import plot_sync_report, sync_report

    progress("sync report", 0, 1)
    folder.mkdir(parents=True, exist_ok=True)
    report = sync_report(dataset)
    evaluation = evaluate_dataset(dataset, truth)
    for name, data in (("sync_report.json", report), ("sync_evaluation.json", evaluation)):
        write_text(folder / name, json.dumps(data, indent=2))
    figure = plot_sync_report(report, folder / "sync_windows.png")
    progress("sync report", 1, 1)
    return evaluation, figure


def _label_stage(dataset: Path, truth: Path, folder: Path, progress: Progress) -> LabelStage:
    """Label automatically, import the simulator's truth as a label source, and score one against the other."""
    from gazelog.annotate.auto import auto_label_dataset
    from gazelog.annotate.compare import compare_sources
    from gazelog.annotate.importing import import_labels
    from gazelog.annotate.report import write_label_report
    from gazelog.annotate.store import AUTO_SOURCE, TRUTH_SOURCE
    from gazelog.formats.reader import DatasetReader

    auto_label_dataset(dataset, progress=progress)
    progress("label agreement", 0, 1)
    import_labels(dataset, truth, source=TRUTH_SOURCE)
    with DatasetReader(dataset) as ds:
        comparisons = {
            "all": compare_sources(ds, AUTO_SOURCE, TRUTH_SOURCE),
            # The true handover segments (cup fixation to release), not the late hotkey marks.
            "handover": compare_sources(ds, AUTO_SOURCE, TRUTH_SOURCE, truth_root=truth, actions=("handover",)),
        }
    files = write_label_report(comparisons, folder)
    progress("label agreement", 1, 1)
    return LabelStage(comparisons, tuple(files))


def _write_synthetic(dataset: Path, *, sessions: int, duration_s: float, seed: int, progress: Progress) -> None:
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

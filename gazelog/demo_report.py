"""``report.html`` of ``gazelog demo``: one section per stage, the paper's numbers beside ours.

Each stage that ran adds its section (later analyses add theirs here): what was simulated
and how long each stage took, the automatic labels against the simulator's truth, the
handover analysis of paper 000, and the clock synchronisation against the truth.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from gazelog import __version__
from gazelog.report import Check, Figure, KeyValues, Paragraph, Section, Table, write_report

if TYPE_CHECKING:
    from gazelog.demo import DemoResult

REPORT_NAME = "report.html"
#: The cues paper 000 analyses (Fig. 2), whose recall the demo reports.
KEY_CUES = ("cup", "face", "other_hand")
#: Issue 5's acceptance for the automatic labels on the true handover segments.
KAPPA_TARGET = 0.85
RECALL_TARGET = 0.8


def _overview(r: DemoResult, scale: str, seed: int) -> Section:
    items = [("output folder", str(r.out)), ("scale", scale), ("seed", str(seed))]
    if r.handover is not None:
        items.append(
            (
                "handover study",
                f"{len(r.handover.sessions)} sessions, {r.handover.trials} cup manipulations, "
                f"{r.handover.world_frames} world-video frames",
            )
        )
    if r.haptic is not None:
        items.append(("haptic study", f"{len(r.haptic.sessions)} sessions, {r.haptic.trajectories} trajectories"))
    items.append(("handover dataset", f"{r.dataset} ({'valid' if r.validation.ok else 'INVALID'})"))
    if r.haptic_dataset is not None and r.haptic_validation is not None:
        items.append(("haptic dataset", f"{r.haptic_dataset} ({'valid' if r.haptic_validation.ok else 'INVALID'})"))
    blocks: list[Paragraph | Figure | Table | KeyValues | Check] = [KeyValues("What ran", items)]
    if r.timings:
        t = pd.DataFrame([{"stage": k, "seconds": v} for k, v in r.timings.items()])
        blocks.append(Table("Time per stage", t, formats={"seconds": "{:.1f}"}))
    blocks.append(Check("the handover dataset is valid", r.validation.ok, f"{len(r.validation.problems)} problems"))
    if r.haptic_validation is not None:
        blocks.append(
            Check(
                "the haptic dataset is valid", r.haptic_validation.ok, f"{len(r.haptic_validation.problems)} problems"
            )
        )
    return Section(
        "overview",
        "Overview",
        tuple(blocks),
        intro="gazelog simulated both studies in the devices' own file formats, converted and synchronised them, "
        "labelled the handover study's world-video frames and analysed them.",
    )


def _labels(r: DemoResult) -> Section | None:
    if r.labels is None:
        return None
    blocks: list[Paragraph | Figure | Table | KeyValues | Check] = []
    folder = r.labels.files[0].parent
    for name, comp in r.labels.comparisons.items():
        pc = comp.pooled
        rows = [
            {
                "cue": c.cue.display_name,
                "frames (auto)": c.support_a,
                "frames (truth)": c.support_b,
                "precision": c.precision,
                "recall": c.recall,
                "F1": c.f1,
            }
            for c in pc.per_cue
        ]
        what = "true handover segments" if name == "handover" else "all frames"
        blocks.append(
            Table(
                f"Automatic labels vs truth, {what}: κ = {pc.kappa:.3f} over {pc.n} frames",
                pd.DataFrame(rows),
                formats={"precision": "{:.3f}", "recall": "{:.3f}", "F1": "{:.3f}"},
                csv=folder / f"{name}_per_cue.csv",
            )
        )
        png = folder / f"{name}_confusion.png"
        if png.is_file():
            blocks.append(Figure(f"Confusion matrix, {what}", png, caption="Rows: automatic; columns: truth."))
        if name == "handover":
            recall = {c.cue.value: c.recall for c in pc.per_cue}
            blocks.append(Check(f"κ ≥ {KAPPA_TARGET} on the handover frames", bool(pc.kappa >= KAPPA_TARGET),
                                f"κ = {pc.kappa:.3f}"))  # fmt: skip
            worst = min(recall.get(c, float("nan")) for c in KEY_CUES)
            blocks.append(
                Check(
                    f"recall ≥ {RECALL_TARGET} for Cup, Face and Other's Hand",
                    bool(worst >= RECALL_TARGET),
                    ", ".join(f"{c}: {recall.get(c, float('nan')):.3f}" for c in KEY_CUES),
                )
            )
    return Section(
        "labels",
        "Automatic gaze-cue labels against the truth",
        tuple(blocks),
        intro="Every world-video frame labelled from the gaze rays and the scene model (gazelog label auto), "
        "scored against the simulator's true cue of the frame.",
    )


def _sync(r: DemoResult) -> Section | None:
    if r.sync_evaluation is None:
        return None
    sm = r.sync_evaluation.get("summary", {})
    items = [(str(k), f"{v:.3f}" if isinstance(v, float) else str(v)) for k, v in sm.items()]
    blocks: list[Paragraph | Figure | Table | KeyValues | Check] = [KeyValues("Against the simulator's clocks", items)]
    if r.sync_figure is not None and r.sync_figure.is_file():
        blocks.append(Figure("Sync windows and residuals", r.sync_figure))
    return Section("sync", "Clock synchronisation", tuple(blocks))


def write_demo_report(r: DemoResult, *, scale: str, seed: int, extra: tuple[Section, ...] = ()) -> Path:
    sections = [_overview(r, scale, seed)]
    for s in (_labels(r), *extra, _sync(r)):
        if s is not None:
            sections.append(s)
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return write_report(
        r.out / REPORT_NAME,
        "gazelog demo",
        sections,
        subtitle="Simulated handover (paper 000) and haptic (paper 001) studies, from raw files to analyses",
        generated=f"gazelog {__version__}, {now}, scale {scale}, seed {seed}",
        overwrite=True,
    )

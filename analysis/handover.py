"""``gazelog analyze handover``: paper 000's handover gaze analysis on a gazelog dataset.

Segments every cup manipulation (:mod:`gazelog.analysis.segments`), measures each segment's
cue shares (Table I, Fig. 2, the statistics: :mod:`gazelog.analysis.cue_shares`), the cues and
the head over normalised time (Figs. 3-4: :mod:`gazelog.analysis.evolution`), checks the
paper's findings, and writes it all to one folder: figures as PNG and SVG, every number as
CSV, and ``summary.md``. The folder is built under a temporary name and renamed into place,
so a failed run leaves nothing half-written and an existing folder is kept unless
``overwrite``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from gazelog.analysis import cue_shares as C
from gazelog.analysis import evolution as E
from gazelog.analysis import handover_figures as G
from gazelog.analysis.finding import Finding
from gazelog.analysis.handover_data import HandoverData, load_handover_data
from gazelog.analysis.handover_findings import findings, findings_table
from gazelog.analysis.segments import Action
from gazelog.annotate.compare import read_truth_trials
from gazelog.atomic import moved_outputs, staged_folder, write_csv
from gazelog.formats.reader import DatasetReader
from gazelog.parallel import Progress, no_progress


@dataclass(frozen=True)
class HandoverAnalysis:
    out: Path
    dataset: Path
    labels: str
    segments: pd.DataFrame
    table_i: pd.DataFrame
    #: Table I for each action (handover, pick_and_place, reception), long form.
    actions: pd.DataFrame
    fig2: pd.DataFrame
    durations: pd.DataFrame
    statistics: pd.DataFrame
    evolution: pd.DataFrame
    head: pd.DataFrame
    lead: pd.DataFrame
    findings: tuple[Finding, ...]
    #: Segment bounds against the simulator's true segments (only with ``truth``).
    segmentation: pd.DataFrame | None
    figures: dict[str, tuple[Path, Path]] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)


def segmentation_errors(segments: pd.DataFrame, truth_root: Path) -> pd.DataFrame:
    """Each segment's start and stop against the true segment of the same manipulation (ms)."""
    rows = []
    cache: dict[str, pd.DataFrame] = {}
    for r in segments.to_dict("records"):
        sid = str(r["session"])
        if sid not in cache:
            cache[sid] = read_truth_trials(truth_root, sid)
        t = cache[sid]
        m = t[(t["participant"] == r["participant"]) & (t["cup"] == r["cup"]) & (t["action"] == r["action"])]
        if m.empty:
            continue
        j = (m["start_ns"] - r["start_ns"]).abs().idxmin()
        rows.append(
            {
                "session": sid,
                "participant": r["participant"],
                "action": r["action"],
                "trial_id": r["trial_id"],
                "start_error_ms": (int(r["start_ns"]) - int(m.at[j, "start_ns"])) / 1e6,
                "stop_error_ms": (int(r["stop_ns"]) - int(m.at[j, "stop_ns"])) / 1e6,
                "start_from": r["start_from"],
                "stop_from": r["stop_from"],
            }
        )
    return pd.DataFrame(rows)


def segmentation_summary(errors: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for action, g in errors.groupby("action", sort=True):
        rows.append(
            {
                "action": action,
                "segments": len(g),
                "start_median_abs_ms": float(g["start_error_ms"].abs().median()),
                "start_p90_abs_ms": float(np.percentile(g["start_error_ms"].abs(), 90)),
                "stop_median_ms": float(g["stop_error_ms"].median()),
                "stop_p90_abs_ms": float(np.percentile(g["stop_error_ms"].abs(), 90)),
            }
        )
    return pd.DataFrame(rows)


def _per_action(table: pd.DataFrame) -> pd.DataFrame:
    parts = []
    for a in Action:
        t = C.table_i(table, a.value) if not table.empty else C.table_i(table)
        t.insert(0, "action", a.value)
        t.insert(1, "segments", int(((table["action"] == a.value) & (table["frames"] > 0)).sum()) if len(table) else 0)
        parts.append(t)
    return pd.concat(parts, ignore_index=True)



def analyze(data: HandoverData, out: Path, *, truth: Path | None = None) -> HandoverAnalysis:
    """Every table and figure of the analysis from loaded segments, into the folder ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    segs = C.segment_table(data)
    if segs.empty:
        segs = pd.DataFrame(columns=["session", "participant", "action", "condition", "frames", "duration_s"])
    t1, fig2, dur = C.table_i(segs), C.fig2_summary(segs), C.durations(segs)
    stats_table = C.statistics(segs)
    evo, head, lead = E.cue_evolution(data.segments), E.head_evolution(data.segments), E.eye_head_lead(data.segments)
    found = findings(fig2, dur, stats_table, evo, lead)
    seg_err = segmentation_errors(segs, truth) if truth is not None and not segs.empty else None
    actions = _per_action(segs)
    files = {
        "segments": write_csv(segs, out / "segments.csv"),
        "table_i": write_csv(t1, out / "table1_cue_shares.csv"),
        "actions": write_csv(actions, out / "cue_shares_per_action.csv"),
        "fig2": write_csv(fig2, out / "fig2_cue_shares.csv"),
        "durations": write_csv(dur, out / "fig2_durations.csv"),
        "statistics": write_csv(stats_table, out / "statistics.csv"),
        "evolution": write_csv(evo, out / "fig3_cue_evolution.csv"),
        "head": write_csv(head, out / "fig4_head_rotation.csv"),
        "lead": write_csv(lead, out / "fig4_eye_head_lead.csv"),
        "findings": write_csv(findings_table(found), out / "findings.csv"),
    }
    (out / "statistics.md").write_text(C.statistics_markdown(stats_table), encoding="utf-8")
    files["statistics_md"] = out / "statistics.md"
    if seg_err is not None:
        files["segmentation"] = write_csv(seg_err, out / "segmentation_vs_truth.csv")
        files["segmentation_summary"] = write_csv(segmentation_summary(seg_err), out / "segmentation_summary.csv")
    figures = {
        "table_i": G.fig_table_i(segs, out),
        "fig2": G.fig2_shares(fig2, dur, out),
        "fig3": G.fig3_evolution(evo, out),
        "fig4": G.fig4_eye_head(evo, head, out),
    }
    result = HandoverAnalysis(
        out=out,
        dataset=Path(data.dataset),
        labels=data.labels,
        segments=segs,
        table_i=t1,
        actions=actions,
        fig2=fig2,
        durations=dur,
        statistics=stats_table,
        evolution=evo,
        head=head,
        lead=lead,
        findings=tuple(found),
        segmentation=seg_err,
        figures=figures,
        files=files,
    )
    from gazelog.analysis.handover_report import summary_markdown

    (out / "summary.md").write_text(summary_markdown(result), encoding="utf-8")
    files["summary"] = out / "summary.md"
    return result


def analyze_handover(
    dataset: str | Path,
    out: str | Path,
    *,
    labels: str = "auto",
    truth: str | Path | None = None,
    sessions: Sequence[str] | None = None,
    overwrite: bool = False,
    progress: Progress = no_progress,
) -> HandoverAnalysis:
    """Run the analysis on ``dataset`` into the folder ``out`` (absent or empty unless ``overwrite``)."""
    out = Path(out)
    with staged_folder(out, overwrite=overwrite) as staging:
        with DatasetReader(dataset) as ds:
            data = load_handover_data(ds, labels=labels, sessions=sessions, progress=progress)
        progress("analyse handovers", 0, 1)
        result = analyze(data, staging, truth=Path(truth) if truth is not None else None)
    progress("analyse handovers", 1, 1)
    return moved_outputs(result, staging, out)

"""The handover analysis as text: ``summary.md`` and its section of the demo's ``report.html``."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from gazelog.analysis import paper000 as P
from gazelog.analysis.cue_shares import statistics_markdown
from gazelog.analysis.handover import HandoverAnalysis, segmentation_summary
from gazelog.report import MARKS, Check, Figure, KeyValues, Paragraph, Section, Table, markdown_table, plus_minus


def _table_i(a: HandoverAnalysis) -> pd.DataFrame:
    t = a.table_i[["fixation", "paper_pct", "pooled_pct", "mean_pct", "min_pct", "max_pct", "in_paper_band"]]
    return t.rename(
        columns={
            "fixation": "Fixation",
            "paper_pct": "paper (%)",
            "pooled_pct": "ours, pooled (%)",
            "mean_pct": "mean (%)",
            "min_pct": "min (%)",
            "max_pct": "max (%)",
            "in_paper_band": "in paper's band",
        }
    )


def _fig2(a: HandoverAnalysis) -> pd.DataFrame:
    t = a.fig2.pivot(index="condition", columns="fixation", values="mean_pct").reindex(["empty", "half", "full"])
    s = a.fig2.pivot(index="condition", columns="fixation", values="std_pct").reindex(["empty", "half", "full"])
    out = pd.DataFrame({"condition": t.index})
    for col in ("Cup", "Other's Hand", "Face"):
        out[col] = [plus_minus(m, sd, "{:.1f}") for m, sd in zip(t[col], s[col], strict=True)]
    d = a.durations.set_index("condition").reindex(["empty", "half", "full"])
    out["handovers (paper)"] = [f"{int(n)} ({P.HANDOVERS[str(c)]})" for c, n in d["handovers"].items()]
    out["duration (s)"] = [plus_minus(m, sd, "{:.2f}") for m, sd in zip(d["mean_s"], d["std_s"], strict=True)]
    return out


def _per_action(a: HandoverAnalysis) -> pd.DataFrame:
    wide = a.actions.pivot(index="fixation", columns="action", values="pooled_pct")
    order = list(dict.fromkeys(a.actions["fixation"]))
    cols = [c for c in ("handover", "pick_and_place", "reception") if c in wide.columns]
    out: pd.DataFrame = wide.reindex(order)[cols].reset_index()
    return out


def _counts(a: HandoverAnalysis) -> list[tuple[str, str]]:
    seg = a.segments
    count = {k: int((seg["action"] == k).sum()) if len(seg) else 0 for k in ("handover", "pick_and_place", "reception")}
    sessions = seg["session"].nunique() if len(seg) else 0
    people = seg[["session", "participant"]].drop_duplicates().shape[0] if len(seg) else 0
    bounds = ""
    if len(seg):
        starts = (seg["start_from"] == "labels").mean()
        stops = (seg["stop_from"] == "hand").mean()
        bounds = f"{starts:.0%} of starts from the cup fixation, {stops:.0%} of ends from the hand's release"
    return [
        ("dataset", str(a.dataset)),
        ("labels", a.labels),
        ("sessions / recordings", f"{sessions} / {people}"),
        (
            "manipulations (paper)",
            f"{count['handover']} handovers ({sum(P.HANDOVERS.values())}), {count['pick_and_place']} pick-and-place "
            f"({P.PICK_AND_PLACE}), {count['reception']} receptions ({P.RECEPTIONS})",
        ),
        ("segment bounds", bounds or "–"),
    ]


def summary_markdown(a: HandoverAnalysis) -> str:
    parts = ["# Handover gaze analysis (paper 000, Section II)\n"]
    parts += [f"- **{k}**: {v}" for k, v in _counts(a)]
    parts.append("\n## Table I: share of frames per cue over all handovers\n")
    parts.append(markdown_table(_table_i(a)))
    parts.append("\n## Fig. 2: Cup (with Own Hand), Other's Hand and Face per condition (mean ± std, %)\n")
    parts.append(markdown_table(_fig2(a)))
    parts.append("\n## Statistics (Section II-C)\n")
    parts.append(statistics_markdown(a.statistics))
    parts.append("\n## The paper's findings on these data\n")
    parts += [f"- {MARKS[f.holds]} {f.statement}: {f.detail}" for f in a.findings]
    if a.segmentation is not None:
        parts.append("\n## Segmentation against the simulator's true segments (ms)\n")
        parts.append(markdown_table(segmentation_summary(a.segmentation), "{:.0f}"))
    parts.append("\n## Figures\n")
    parts += [f"- [{name}]({png.name}) ([SVG]({svg.name}))" for name, (png, svg) in a.figures.items()]
    return "\n".join(parts) + "\n"


def handover_section(a: HandoverAnalysis) -> Section:
    """The analysis as a section of the demo report."""
    f = a.figures
    blocks: list[Paragraph | Figure | Table | KeyValues | Check] = [
        KeyValues("What was analysed", _counts(a)),
        Table(
            "Table I: share of frames per cue over all handovers",
            _table_i(a),
            caption="Pooled over every handover's frames; mean and range over the handovers; the paper's band beside.",
            formats={c: "{:.1f}" for c in ("ours, pooled (%)", "mean (%)", "min (%)", "max (%)")},
            csv=a.files["table_i"],
        ),
        Figure("Table I per handover", f["table_i"][0], f["table_i"][1]),
        Table(
            "Cue shares per action (pooled %)",
            _per_action(a),
            caption="Table I's measure for each kind of segment: the giver's handover, pick-and-place, the "
            "reception (segments: "
            + ", ".join(f"{k} {int(v)}" for k, v in a.actions.drop_duplicates("action")[["action", "segments"]].values)
            + ").",
            formats={c: "{:.1f}" for c in ("handover", "pick_and_place", "reception")},
            csv=a.files["actions"],
        ),
        Table(
            "Fig. 2: cue shares and durations per condition",
            _fig2(a),
            caption="Share of the handover's frames, Outlier and No Gaze left out, Own Hand counted as Cup.",
            csv=a.files["fig2"],
        ),
        Figure("Fig. 2", f["fig2"][0], f["fig2"][1], "Mean ± std over the handovers of each condition."),
        Table(
            "Statistics (Section II-C) with the paper's values",
            a.statistics[
                [
                    "comparison",
                    "cue",
                    "condition",
                    "test",
                    "statistic",
                    "p_value",
                    "n",
                    "effect_name",
                    "effect_size",
                    "paper_statistic",
                    "paper_p",
                ]
            ],
            caption="Two-sided tests, α = 0.05. The paper does not say what its Friedman blocks were; "
            "ours are the participants (their mean share per condition).",
            formats={"statistic": "{:.4g}", "p_value": "{:.4g}", "effect_size": "{:.3f}", "paper_p": "{:.4g}"},
            csv=a.files["statistics"],
        ),
        Figure("Fig. 3: cues over normalised handover time", f["fig3"][0], f["fig3"][1]),
        Figure("Fig. 4: eye cues and head rotation", f["fig4"][0], f["fig4"][1]),
    ]
    blocks += [Check(x.statement, x.holds, x.detail) for x in a.findings]
    if a.segmentation is not None:
        blocks.append(
            Table(
                "Segmentation against the simulator's true segments",
                segmentation_summary(a.segmentation),
                caption="Our start (cup fixation) and end (the hand leaving the cup) minus the true ones, ms.",
                formats={
                    c: "{:.0f}"
                    for c in ("start_median_abs_ms", "start_p90_abs_ms", "stop_median_ms", "stop_p90_abs_ms")
                },
                csv=a.files.get("segmentation_summary"),
            )
        )
    return Section(
        "handover",
        "Handover gaze analysis (paper 000, Section II)",
        tuple(blocks),
        intro="Each handover runs from the giver's fixation of the cup to the giver's hand leaving it.",
    )


def report_files(a: HandoverAnalysis) -> list[Path]:
    return [*a.files.values(), *(p for pair in a.figures.values() for p in pair)]

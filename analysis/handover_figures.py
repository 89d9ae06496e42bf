"""Figures of the handover analysis (paper 000, Figs. 2-4), each as PNG and SVG.

Colours are fixed per cue and per condition across figures, so a reader compares like with
like. Matplotlib runs on its non-interactive backend: the analysis runs headless.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from gazelog.analysis.cue_shares import CONDITIONS, FIG2_CUES, handovers
from gazelog.atomic import save_png_svg

CUE_COLOURS = {c.value: c.colour for c in FIG2_CUES}
CONDITION_COLOURS = {"empty": "#9ecae1", "half": "#4292c6", "full": "#08519c"}


def save(fig: Figure, out: Path, name: str) -> tuple[Path, Path]:
    """``name.png`` and ``name.svg`` in ``out``, each written whole or not at all; closes the figure."""
    paths = save_png_svg(fig, out, name)
    plt.close(fig)
    return paths


def fig2_shares(fig2: pd.DataFrame, durations: pd.DataFrame, out: Path) -> tuple[Path, Path]:
    """Mean ± std of the Cup / Other's Hand / Face shares per condition, and the handover durations."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [2, 1]})
    width = 0.8 / len(FIG2_CUES)
    x = np.arange(len(CONDITIONS))
    for k, cue in enumerate(FIG2_CUES):
        rows = fig2[fig2["cue"] == cue.value].set_index("condition").reindex(CONDITIONS)
        ax.bar(
            x + (k - 1) * width,
            rows["mean_pct"].to_numpy(np.float64),
            width,
            yerr=np.nan_to_num(rows["std_pct"].to_numpy(np.float64)),
            capsize=3,
            color=CUE_COLOURS[cue.value],
            label=cue.display_name,
        )
    ax.set_xticks(x, [c.capitalize() for c in CONDITIONS])
    ax.set_ylabel("share of the handover's fixated frames (%)")
    ax.set_title("Gaze cues per condition (mean ± std)")
    ax.set_ylim(0, 100)
    ax.legend(frameon=False)
    d = durations.set_index("condition").reindex(CONDITIONS)
    bx.bar(
        x,
        d["mean_s"].to_numpy(np.float64),
        yerr=np.nan_to_num(d["std_s"].to_numpy(np.float64)),
        capsize=3,
        color=[CONDITION_COLOURS[c] for c in CONDITIONS],
    )
    bx.set_xticks(x, [c.capitalize() for c in CONDITIONS])
    bx.set_ylabel("handover duration (s)")
    bx.set_title("Duration (mean ± std)")
    fig.tight_layout()
    return save(fig, out, "fig2_cue_shares")


def _cue_lines(ax: Any, evolution: pd.DataFrame) -> None:
    """One line per Fig. 2 cue: its share (%) over normalised time."""
    for cue in FIG2_CUES:
        c = evolution[evolution["cue"] == cue.value].sort_values("t_pct")
        ax.plot(c["t_pct"], 100 * c["share"], color=CUE_COLOURS[cue.value], label=cue.display_name)


def fig3_evolution(evolution: pd.DataFrame, out: Path) -> tuple[Path, Path]:
    """Each cue's share over normalised handover time, one panel per condition."""
    fig, axes = plt.subplots(1, len(CONDITIONS), figsize=(13, 3.8), sharey=True)
    for ax, cond in zip(axes, CONDITIONS, strict=True):
        e = evolution[evolution["condition"] == cond]
        _cue_lines(ax, e)
        n = int(e["handovers"].max()) if not e.empty else 0
        ax.set_title(f"{cond.capitalize()} (n = {n})")
        ax.set_xlabel("handover time (%)")
        ax.set_xlim(0, 100)
    axes[0].set_ylabel("handovers fixating the cue (%)")
    axes[0].set_ylim(0, 100)
    axes[-1].legend(frameon=False, loc="upper right")
    fig.tight_layout()
    return save(fig, out, "fig3_cue_evolution")


def fig4_eye_head(evolution: pd.DataFrame, head: pd.DataFrame, out: Path) -> tuple[Path, Path]:
    """Eye cues against the head's rotation since the pick-up, over normalised time per condition."""
    fig, axes = plt.subplots(1, len(CONDITIONS), figsize=(13, 3.8), sharey=True)
    for ax, cond in zip(axes, CONDITIONS, strict=True):
        e = evolution[evolution["condition"] == cond]
        _cue_lines(ax, e)
        hx = ax.twinx()
        h = head[head["condition"] == cond].sort_values("t_pct")
        if not h.empty:
            m, s = h["mean_deg"].to_numpy(np.float64), np.nan_to_num(h["std_deg"].to_numpy(np.float64))
            hx.plot(h["t_pct"], m, color="black", linestyle="--", label="head rotation")
            hx.fill_between(h["t_pct"], m - s, m + s, color="grey", alpha=0.25)
        hx.set_ylim(0, 45)
        if cond == CONDITIONS[-1]:
            hx.set_ylabel("head rotation since pick-up (°)")
        ax.set_title(cond.capitalize())
        ax.set_xlabel("handover time (%)")
        ax.set_xlim(0, 100)
    axes[0].set_ylabel("handovers fixating the cue (%)")
    axes[0].set_ylim(0, 100)
    lines = axes[0].get_legend_handles_labels()
    axes[0].legend(
        [*lines[0], Line2D([], [], color="black", linestyle="--")],
        [*lines[1], "head rotation"],
        frameon=False,
        loc="upper right",
        fontsize="small",
    )
    fig.tight_layout()
    return save(fig, out, "fig4_eye_head")


def fig_table_i(table: pd.DataFrame, out: Path) -> tuple[Path, Path]:
    """Table I as a chart: each cue's share per handover (dots), pooled share (bar), the paper's band."""
    from gazelog.analysis.cue_shares import share_column
    from gazelog.analysis.paper000 import TABLE_I
    from gazelog.cues import GazeCue

    seg = handovers(table)
    fig, ax = plt.subplots(figsize=(10, 4))
    rng = np.random.default_rng(0)  # jitter of the dots only, fixed so the figure is reproducible
    for k, cue in enumerate(GazeCue):
        band = TABLE_I[cue]
        ax.add_patch(
            Rectangle((k - 0.4, band.low_pct), 0.8, band.high_pct - band.low_pct, color="#fdd49e", alpha=0.8, lw=0)
        )
        if not seg.empty:
            v = seg[share_column(cue)].to_numpy(np.float64)
            pooled = 100 * (v / 100 * seg["frames"]).sum() / max(int(seg["frames"].sum()), 1)
            ax.scatter(k + rng.uniform(-0.25, 0.25, len(v)), v, s=8, color="#555555", alpha=0.6)
            ax.plot([k - 0.4, k + 0.4], [pooled, pooled], color="#d62728", lw=2)
    ax.set_xticks(range(len(GazeCue)), [c.display_name for c in GazeCue], rotation=30, ha="right")
    ax.set_ylabel("share of the handover's frames (%)")
    ax.set_title("Table I: per handover (dots), pooled (red), paper's band (orange)")
    ax.set_ylim(0, 100)
    fig.tight_layout()
    return save(fig, out, "table1_cue_shares")

"""Figures of the ESN experiment (paper 000, Figs. 5 and 6, the confusion, eyes vs head), PNG + SVG."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from gazelog.analysis import paper000 as P
from gazelog.analysis.cue_shares import CONDITIONS
from gazelog.analysis.esn_data import EsnInput
from gazelog.analysis.esn_experiment import EsnExperiment
from gazelog.analysis.handover_figures import CONDITION_COLOURS, save

SHORT = {"empty": "E", "half": "H", "full": "F"}
WARMUP_GREY = "#d9d9d9"


def fig5_predictions(exp: EsnExperiment, out: Path) -> tuple[Path, Path]:
    """Each handover's causal per-step prediction (first repeat, out of fold), one panel per
    true condition, like the paper's Fig. 5; the warm-up is greyed."""
    ev = exp.evaluations[EsnInput.EYES]
    y = exp.inputs.condition
    steps = ev.per_step.shape[2]
    warm = round(P.ESN_WARMUP_PCT / 100.0 * steps)
    code = {c: i for i, c in enumerate(CONDITIONS)}
    cmap = ListedColormap([CONDITION_COLOURS[c] for c in CONDITIONS])
    fig, axes = plt.subplots(len(CONDITIONS), 1, figsize=(8, 6.5), sharex=True)
    for ax, cond in zip(axes, CONDITIONS, strict=True):
        rows = np.flatnonzero(y == cond)
        img = np.vectorize(code.__getitem__)(ev.per_step[0, rows]) if len(rows) else np.zeros((1, steps))
        ax.imshow(img, aspect="auto", cmap=cmap, vmin=0, vmax=len(CONDITIONS) - 1, interpolation="nearest",
                  extent=(0, 100, len(rows), 0))  # fmt: skip
        ax.axvspan(0, 100.0 * warm / steps, color=WARMUP_GREY, alpha=0.85, lw=0)
        ax.set_ylabel(f"true {SHORT[cond]}\nhandover")
    axes[-1].set_xlabel("handover (%)")
    handles = [Patch(color=CONDITION_COLOURS[c], label=f"predicted {c}") for c in CONDITIONS]
    handles.append(Patch(color=WARMUP_GREY, label=f"warm-up ({P.ESN_WARMUP_PCT:.0f} %)"))
    fig.legend(handles=handles, loc="upper center", ncol=4, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return save(fig, out, "fig5_esn_predictions")


def fig6_accuracy(curves: pd.DataFrame, out: Path) -> tuple[Path, Path]:
    """Accuracy over the fraction of the handover seen, per condition: eye cues (left) and head
    rotation (right), after the warm-up; the paper's 60 % at 90 % marked."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, which in zip(axes, EsnInput, strict=True):
        c = curves[(curves["input"] == which.value) & ~curves["warmup"]]
        for cond in CONDITIONS:
            d = c[c["condition"] == cond]
            ax.plot(d["seen_pct"], 100 * d["accuracy"], color=CONDITION_COLOURS[cond], label=cond, lw=2)
        d = c[c["condition"] == "all"]
        ax.plot(d["seen_pct"], 100 * d["accuracy"], color="k", ls="--", lw=1, label="all")
        ax.axhline(100 / 3, color="grey", ls=":", lw=1, label="chance")
        ax.plot([P.ESN_LATE_PCT], [100 * P.ESN_LATE_ACCURACY], marker="*", color="crimson", ms=12, ls="none",
                label="paper: ≥ 60 % at 90 %")  # fmt: skip
        ax.set_title("eye-gaze cues" if which is EsnInput.EYES else "head rotation")
        ax.set_xlabel("handover seen (%)")
        ax.set_xlim(0, 100)
        ax.set_ylim(0, 100)
    axes[0].set_ylabel("accuracy (%)")
    handles, labels = axes[0].get_legend_handles_labels()
    # Below the panels: inside, the legend hides the curves' ends, which is where they matter.
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return save(fig, out, "fig6_esn_accuracy")


def fig_confusion(confusion: pd.DataFrame, out: Path) -> tuple[Path, Path]:
    """Out-of-fold confusion (row-normalised, counts in the cells), per input."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    for ax, which in zip(axes, EsnInput, strict=True):
        c = confusion[confusion["input"] == which.value]
        m = c.pivot(index="true", columns="predicted", values="count").reindex(index=CONDITIONS, columns=CONDITIONS)
        counts = m.to_numpy(dtype=float)
        rows = counts.sum(axis=1, keepdims=True)
        share = np.divide(counts, rows, out=np.zeros_like(counts), where=rows > 0)
        ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
        for i in range(len(CONDITIONS)):
            for j in range(len(CONDITIONS)):
                ax.text(j, i, f"{share[i, j]:.0%}\n({int(counts[i, j])})", ha="center", va="center",
                        color="white" if share[i, j] > 0.5 else "black", fontsize=9)  # fmt: skip
        ax.set_xticks(range(len(CONDITIONS)), CONDITIONS)
        ax.set_yticks(range(len(CONDITIONS)), CONDITIONS)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title("eye-gaze cues" if which is EsnInput.EYES else "head rotation")
    fig.tight_layout()
    return save(fig, out, "esn_confusion")


def fig_eyes_vs_head(exp: EsnExperiment, out: Path) -> tuple[Path, Path]:
    """Train and test accuracy (mean ± std over folds) per input, beside the paper's."""
    fig, ax = plt.subplots(figsize=(6, 4))
    labels, means, stds, colours = [], [], [], []
    for which, ev in exp.evaluations.items():
        for part, scores in (("train", ev.train_scores), ("test", ev.test_scores)):
            labels.append(f"{which.value}\n{part}")
            means.append(100 * float(np.mean(scores)))
            stds.append(100 * float(np.std(scores)))
            colours.append("#4292c6" if which is EsnInput.EYES else "#bdbdbd")
    for part, (m, s) in (("train", P.ESN_TRAIN_ACCURACY), ("test", P.ESN_TEST_ACCURACY)):
        labels.append(f"paper\n{part}")
        means.append(100 * m)
        stds.append(100 * s)
        colours.append("#fdae6b")
    x = np.arange(len(labels))
    ax.bar(x, means, yerr=stds, color=colours, capsize=4)
    ax.axhline(100 / 3, color="grey", ls=":", lw=1)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("accuracy (%)")
    ax.set_ylim(0, 105)
    fig.tight_layout()
    return save(fig, out, "esn_eyes_vs_head")

"""The label stage's files: agreement as JSON, confusion and per-cue scores as CSV, and a figure."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from gazelog.annotate.compare import Comparison
from gazelog.atomic import save_figure, write_text
from gazelog.cues import GazeCue


def _cell(v: float) -> str:
    return "" if math.isnan(v) else f"{v:.4f}"


def write_label_report(comparisons: Mapping[str, Comparison], folder: Path) -> list[Path]:
    """``agreement.json`` with every comparison, and per comparison ``<name>_confusion.csv``,
    ``<name>_per_cue.csv`` and ``<name>_confusion.png`` (rows: ``a``, columns: the reference)."""
    folder.mkdir(parents=True, exist_ok=True)
    written = [folder / "agreement.json"]
    write_text(written[0], json.dumps({k: c.to_json() for k, c in comparisons.items()}, indent=2) + "\n")
    for name, comp in comparisons.items():
        p = comp.pooled
        rows = [[f"{comp.a} \\ {comp.b}", *(c.value for c in p.cues)]]
        rows += [[c.value, *(str(int(v)) for v in p.confusion[i])] for i, c in enumerate(p.cues)]
        confusion = folder / f"{name}_confusion.csv"
        write_text(confusion, _csv(rows))
        per_cue = folder / f"{name}_per_cue.csv"
        head = ["cue", "display_name", f"frames_{comp.a}", f"frames_{comp.b}", "precision", "recall", "f1"]
        body = [
            [
                s.cue.value,
                s.cue.display_name,
                str(s.support_a),
                str(s.support_b),
                _cell(s.precision),
                _cell(s.recall),
                _cell(s.f1),
            ]
            for s in p.per_cue
        ]
        write_text(per_cue, _csv([head, *body]))
        written += [confusion, per_cue, plot_confusion(comp, folder / f"{name}_confusion.png")]
    return written


def _csv(rows: list[list[str]]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


def plot_confusion(comp: Comparison, path: Path) -> Path:
    """The confusion matrix as row shares (each reference cue's frames, where ``a`` put them)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = comp.pooled
    used = [i for i, _ in enumerate(p.cues) if p.confusion[i].sum() or p.confusion[:, i].sum()]
    m = p.confusion[np.ix_(used, used)].T.astype(np.float64)  # rows: the reference
    shares = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    names = [GazeCue(p.cues[i].value).display_name for i in used]
    fig, ax = plt.subplots(figsize=(1.0 + 0.75 * len(used), 0.8 + 0.65 * len(used)))
    ax.imshow(shares, cmap="Blues", vmin=0.0, vmax=1.0)
    for r in range(len(used)):
        for c in range(len(used)):
            if m[r, c]:
                colour = "white" if shares[r, c] > 0.6 else "black"
                ax.text(c, r, f"{int(m[r, c])}", ha="center", va="center", fontsize=7, color=colour)
    ax.set_xticks(range(len(used)), names, rotation=40, ha="right", fontsize=8)
    ax.set_yticks(range(len(used)), names, fontsize=8)
    ax.set_xlabel(comp.a)
    ax.set_ylabel(f"{comp.b} (reference)")
    scope = f", {'/'.join(comp.actions)} frames" if comp.actions else ""
    ax.set_title(f"{comp.a} vs {comp.b}{scope}: κ = {p.kappa:.3f} over {p.n} frames", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path

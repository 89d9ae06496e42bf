"""The ESN experiment as text: ``summary.md`` and its section of the demo's ``report.html``."""

from __future__ import annotations

import json

import pandas as pd

from gazelog.analysis import paper000 as P
from gazelog.analysis.esn_analysis import EsnAnalysis
from gazelog.analysis.esn_data import EsnInput
from gazelog.report import MARKS, Check, Figure, KeyValues, Paragraph, Section, Table, markdown_table, plus_minus

PARAMS = ("n_components", "n_units", "spectral_radius", "sparsity", "input_scaling", "ridge", "noise", "representation")
SYMBOLS = {"n_components": "D", "n_units": "N", "spectral_radius": "ρ", "sparsity": "β", "input_scaling": "ω",
           "ridge": "λ", "noise": "ε", "representation": "state"}  # fmt: skip


def _value(v: object) -> str:
    return f"{v:g}" if isinstance(v, int | float) else str(v)


def _pct(mean: float, std: float) -> str:
    return plus_minus(100 * mean, 100 * std, "{:.1f}")


def accuracy_rows(a: EsnAnalysis) -> pd.DataFrame:
    """Per input: the chosen configuration and its accuracies (%), the paper's beside."""
    rows = []
    for r in a.accuracy.to_dict("records"):
        rows.append(
            {
                "input": "eye-gaze cues" if r["input"] == EsnInput.EYES.value else "head rotation",
                "configuration": ", ".join(f"{SYMBOLS[k]}={_value(r[k])}" for k in PARAMS if k in r),
                "grid: train / test (%)": f"{_pct(r['grid_train_mean'], r['grid_train_std'])} / "
                f"{_pct(r['grid_test_mean'], r['grid_test_std'])}",
                "re-evaluated: train (%)": _pct(r["train_mean"], r["train_std"]),
                "re-evaluated: test (%)": _pct(r["test_mean"], r["test_std"]),
                "paper: train / test (%)": "95 ± 2 / 72 ± 8.5" if r["input"] == EsnInput.EYES.value else "–",
            }
        )
    return pd.DataFrame(rows)


def _what(a: EsnAnalysis) -> list[tuple[str, str]]:
    counts = a.inputs.counts()
    out = [
        ("dataset", str(a.dataset)),
        ("labels", a.labels),
        (
            "handovers (paper)",
            ", ".join(f"{c} {n} ({P.HANDOVERS[c]})" for c, n in counts.items())
            + (f"; {a.inputs.skipped} left out (no condition or no labelled frame)" if a.inputs.skipped else ""),
        ),
        ("sequence", f"{a.inputs.eyes.shape[1]} samples of normalised handover time"),
        ("grid", a.grid),
    ]
    if a.experiment is not None:
        ev = a.experiment.evaluations[EsnInput.EYES]
        out.append(("configurations searched", f"{len(ev.grid.rows)} per input, stratified 3-fold cross-validation"))
        out.append(("re-evaluation", f"{ev.predicted.shape[0]} repeats of 3 folds, fresh splits and reservoirs"))
        out.append(("chosen (eye cues)", json.dumps({k: ev.params[k] for k in PARAMS if k in ev.params})))
    if a.why is not None:
        out.append(("not run", a.why))
    return out


def summary_markdown(a: EsnAnalysis) -> str:
    parts = ["# ESN classifier of the cup's fill level (paper 000, Section III)\n"]
    parts += [f"- **{k}**: {v}" for k, v in _what(a)]
    if a.experiment is not None:
        parts.append("\n## Accuracy (mean ± std over folds)\n")
        parts.append(markdown_table(accuracy_rows(a)))
    parts.append("\n## The paper's findings on these data\n")
    parts += [f"- {MARKS[f.holds]} {f.statement}: {f.detail}" for f in a.findings]
    if a.figures:
        parts.append("\n## Figures\n")
        parts += [f"- [{name}]({png.name}) ([SVG]({svg.name}))" for name, (png, svg) in a.figures.items()]
    return "\n".join(parts) + "\n"


def esn_section(a: EsnAnalysis) -> Section:
    """The experiment as a section of the demo report."""
    blocks: list[Paragraph | Figure | Table | KeyValues | Check] = [KeyValues("What was classified", _what(a))]
    f = a.figures
    if a.experiment is not None:
        blocks += [
            Table(
                "Accuracy: eye-gaze cues against head rotation",
                accuracy_rows(a),
                caption="The grid's score is its best configuration's, on the folds it was chosen on (optimistic); "
                "the re-evaluation scores that configuration on fresh splits and reservoirs.",
                csv=a.files["accuracy"],
            ),
            Figure("Accuracy against the paper", f["eyes_vs_head"][0], f["eyes_vs_head"][1]),
            Figure(
                "Fig. 5: per-step prediction of every handover",
                f["fig5"][0],
                f["fig5"][1],
                "Causal: at each step the network has seen only the handover so far; out of fold; first repeat.",
            ),
            Figure("Fig. 6: accuracy over the handover seen", f["fig6"][0], f["fig6"][1]),
            Figure("Confusion (out of fold, every repeat)", f["confusion"][0], f["confusion"][1]),
        ]
    blocks += [Check(x.statement, x.holds, x.detail) for x in a.findings]
    return Section(
        "esn",
        "Cup fill level from gaze cues: Echo State Network (paper 000, Section III)",
        tuple(blocks),
        intro="Each handover's cues over {Cup, Other's Hand, Face}, normalised to 100 samples, classified "
        "empty / half / full by a bidirectional ESN with PCA and a ridge readout.",
    )

"""``gazelog analyze esn``: paper 000's ESN classifier of the cup's fill level on a gazelog dataset.

Reads the handovers the handover analysis segments (:mod:`gazelog.analysis.segments`), turns
each into sequences (:mod:`gazelog.analysis.esn_data`), runs the experiment
(:mod:`gazelog.analysis.esn_experiment`) and writes one folder: every number as CSV, figures as
PNG and SVG, the fitted model (``esn_eyes.npz``, no pickle) and ``summary.md``. A dataset with
too few handovers for cross-validation still gets its inputs and a summary saying why. The
folder is built under a temporary name and renamed into place.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from gazelog.analysis import esn_experiment as X
from gazelog.analysis import esn_figures as G
from gazelog.analysis.esn_data import HEAD_SCALE_DEG, EsnInputs, esn_inputs
from gazelog.analysis.esn_findings import esn_findings, undecided_findings
from gazelog.analysis.finding import Finding
from gazelog.analysis.handover_data import load_handover_data
from gazelog.analysis.handover_findings import findings_table
from gazelog.atomic import moved_outputs, staged_folder, write_csv
from gazelog.errors import UsageError
from gazelog.formats.reader import DatasetReader
from gazelog.parallel import Progress, no_progress

#: One character per step in ``inputs.csv``: C(up), H(and, the other's), F(ace), - (none of them).
_CODES = "CHF"


@dataclass(frozen=True)
class EsnAnalysis:
    out: Path
    dataset: Path
    labels: str
    grid: str
    inputs: EsnInputs
    #: ``None`` when the dataset has too few handovers (``why`` says so).
    experiment: X.EsnExperiment | None
    why: str | None
    accuracy: pd.DataFrame
    confusion: pd.DataFrame
    curves: pd.DataFrame
    findings: tuple[Finding, ...]
    figures: dict[str, tuple[Path, Path]] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)


def inputs_table(inputs: EsnInputs) -> pd.DataFrame:
    rows = []
    for s, eyes, head in zip(inputs.segments, inputs.eyes, inputs.head, strict=True):
        cues = "".join(_CODES[int(r.argmax())] if r.any() else "-" for r in eyes)
        rows.append(
            {
                "session": s.session,
                "participant": s.participant,
                "trial_id": s.trial_id,
                "cup": s.cup,
                "condition": s.condition,
                "start_ns": s.start_ns,
                "stop_ns": s.stop_ns,
                "cues": cues,
                "head_max_deg": float(head.max() * HEAD_SCALE_DEG),
            }
        )
    return pd.DataFrame(rows)


def analyze(
    inputs: EsnInputs,
    out: Path,
    *,
    dataset: Path,
    labels: str,
    grid: str | Mapping[str, Sequence[Any]],
    seed: int,
    progress: Progress,
    eval_repeats: int = X.EVAL_REPEATS,
) -> EsnAnalysis:
    """Every table, figure and the model into the folder ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    files = {"inputs": write_csv(inputs_table(inputs), out / "inputs.csv")}
    figures: dict[str, tuple[Path, Path]] = {}
    why = X.check_enough(inputs)
    empty = pd.DataFrame()
    if why is not None:
        exp, acc, conf, curves = None, empty, empty, empty
        found = undecided_findings(why)
    else:
        exp = X.run_esn_experiment(inputs, grid=grid, eval_repeats=eval_repeats, seed=seed, progress=progress)
        acc, conf, curves = X.accuracy_table(exp), X.confusion_table(exp), X.per_step_accuracy(exp)
        found = esn_findings(exp, curves)
        files |= {
            "grid": write_csv(X.grid_table(exp), out / "grid_search.csv"),
            "accuracy": write_csv(acc, out / "accuracy.csv"),
            "confusion": write_csv(conf, out / "confusion.csv"),
            "per_step": write_csv(curves, out / "fig6_per_step_accuracy.csv"),
        }
        exp.model.save(out / "esn_eyes.npz")
        files["model"] = out / "esn_eyes.npz"
        figures = {
            "fig5": G.fig5_predictions(exp, out),
            "fig6": G.fig6_accuracy(curves, out),
            "confusion": G.fig_confusion(conf, out),
            "eyes_vs_head": G.fig_eyes_vs_head(exp, out),
        }
    files["findings"] = write_csv(findings_table(found), out / "findings.csv")
    result = EsnAnalysis(
        out,
        dataset,
        labels,
        grid if isinstance(grid, str) else "custom",
        inputs,
        exp,
        why,
        acc,
        conf,
        curves,
        tuple(found),
        figures,
        files,
    )
    from gazelog.analysis.esn_report import summary_markdown

    (out / "summary.md").write_text(summary_markdown(result), encoding="utf-8")
    files["summary"] = out / "summary.md"
    return result


def analyze_esn(
    dataset: str | Path,
    out: str | Path,
    *,
    labels: str = "auto",
    grid: str = "small",
    sessions: Sequence[str] | None = None,
    seed: int = 0,
    overwrite: bool = False,
    progress: Progress = no_progress,
) -> EsnAnalysis:
    """Run the experiment on ``dataset`` into the folder ``out`` (absent or empty unless ``overwrite``)."""
    if grid not in X.GRIDS:
        raise UsageError(f"unknown grid {grid!r}; expected one of {', '.join(X.GRIDS)}")
    out = Path(out)
    with staged_folder(out, overwrite=overwrite) as staging:
        with DatasetReader(dataset) as ds:
            data = load_handover_data(ds, labels=labels, sessions=sessions, progress=progress)
        result = analyze(
            esn_inputs(data), staging, dataset=Path(dataset), labels=labels, grid=grid, seed=seed, progress=progress
        )
    return moved_outputs(result, staging, out)

"""Paper 000, Section III: classify the cup's fill level from the giver's gaze cues with an ESN.

1. **Grid search** over (D, N, ρ, β, ω, λ, ε) with stratified 3-fold cross-validation
   (:func:`gazelog.analysis.esn.grid_search`), once per input (eye cues, head rotation).
2. **The chosen configuration is evaluated again** on fresh fold splits and fresh reservoirs
   (``eval_repeats`` of them). The grid's best score is optimistic: it is the maximum over
   hundreds of configurations scored on the same folds. The re-evaluation is the number to
   compare with the paper's 72 % ± 8.5 % (the paper does not say which of the two it reports).
3. From the re-evaluation's out-of-fold predictions: the confusion matrix, and the per-step
   prediction (causal: at each step the network has seen only the handover so far) with the
   paper's 20 % warm-up, as accuracy over the fraction of the handover seen, per condition
   (Figs. 5 and 6).
4. A final model is fitted on every handover with the chosen configuration and saved
   (``esn_eyes.npz``), for use online (:meth:`ESNClassifier.stepper`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from gazelog.analysis import paper000 as P
from gazelog.analysis.cue_shares import CONDITIONS
from gazelog.analysis.esn import ESNClassifier, GridResult, grid_search, stratified_folds
from gazelog.analysis.esn_data import EsnInput, EsnInputs
from gazelog.errors import UsageError
from gazelog.parallel import Progress, no_progress

FloatArray = npt.NDArray[np.float64]

N_SPLITS = 3

#: The search spaces. ``paper`` has 576 configurations: the paper's seven hyper-parameters at
#: 2-4 values each. The sequence is represented by its mean bidirectional state: on the
#: paper-scale simulated study the last state (which remembers only the ends of the handover,
#: where every condition fixates the cup) averaged 34 % test accuracy over this grid, chance,
#: against 49 % for the mean. ``small`` (32) is for quick runs and the small demo.
GRIDS: Mapping[str, Mapping[str, Sequence[Any]]] = {
    "small": {
        "n_components": (5, 20),
        "n_units": (100, 300),
        "spectral_radius": (0.5, 0.9),
        "sparsity": (0.1,),
        "input_scaling": (0.5, 1.0),
        "ridge": (1e-2, 1.0),
        "noise": (0.0,),
        "representation": ("mean",),
    },
    "paper": {
        "n_components": (5, 10, 20, 40),
        "n_units": (100, 300),
        "spectral_radius": (0.5, 0.9, 1.2),
        "sparsity": (0.05, 0.2),
        "input_scaling": (0.3, 1.0),
        "ridge": (1e-3, 1e-1, 10.0),
        "noise": (0.0, 1e-2),
        "representation": ("mean",),
    },
}
GRID_REPEATS = {"small": 2, "paper": 1}
EVAL_REPEATS = 5


@dataclass(frozen=True)
class Evaluation:
    """One input's chosen configuration, re-evaluated out of fold over ``repeats`` splits."""

    which: EsnInput
    params: dict[str, Any]
    grid: GridResult
    #: Accuracy of each fold of each repeat (repeat-major).
    train_scores: tuple[float, ...]
    test_scores: tuple[float, ...]
    #: (repeats, n): the out-of-fold prediction of every handover.
    predicted: npt.NDArray[np.str_]
    #: (repeats, n, steps): the causal per-step prediction of every handover, out of fold.
    per_step: npt.NDArray[np.str_]

    @property
    def train_mean(self) -> float:
        return float(np.mean(self.train_scores))

    @property
    def test_mean(self) -> float:
        return float(np.mean(self.test_scores))


@dataclass(frozen=True)
class EsnExperiment:
    inputs: EsnInputs
    grid_name: str
    seed: int
    evaluations: dict[EsnInput, Evaluation]
    #: Fitted on every handover (eye cues, the chosen configuration).
    model: ESNClassifier


def check_enough(inputs: EsnInputs, n_splits: int = N_SPLITS) -> str | None:
    """Why the experiment cannot run on these handovers (``None`` when it can)."""
    counts = inputs.counts()
    if min(counts.values()) < n_splits:
        found = ", ".join(f"{c} {n}" for c, n in counts.items())
        return (
            f"stratified {n_splits}-fold cross-validation needs at least {n_splits} handovers per condition; "
            f"found {found}"
        )
    return None


def evaluate(
    X: FloatArray, y: npt.NDArray[np.str_], params: Mapping[str, Any], *, repeats: int, seed: int
) -> tuple[list[float], list[float], npt.NDArray[np.str_], npt.NDArray[np.str_]]:
    """Out-of-fold scores and predictions of one configuration over ``repeats`` fresh splits.

    The splits and reservoirs are seeded apart from the grid search's (``seed + 1000 + r``), so
    the configuration is judged on data splits it was not chosen on."""
    n, steps = X.shape[0], X.shape[1]
    train, test = [], []
    predicted = np.empty((repeats, n), dtype=object)
    per_step = np.empty((repeats, n, steps), dtype=object)
    for r in range(repeats):
        rng = np.random.default_rng(seed + 1000 + r)
        for tr, te in stratified_folds(y, N_SPLITS, rng):
            clf = ESNClassifier(**{**params, "seed": seed + 1000 + r}).fit(X[tr], y[tr])
            train.append(clf.score(X[tr], y[tr]))
            test.append(clf.score(X[te], y[te]))
            predicted[r, te] = clf.predict(X[te])
            for i, labels in zip(te, clf.predict_per_step(X[te], mode="causal"), strict=True):
                per_step[r, i] = labels
    return train, test, predicted.astype(np.str_), per_step.astype(np.str_)


def _stage(progress: Progress, which: EsnInput) -> Callable[[int, int], None]:
    def report(done: int, total: int) -> None:
        progress(f"ESN grid search ({which.value})", done, total)

    return report


def run_esn_experiment(
    inputs: EsnInputs,
    *,
    grid: str | Mapping[str, Sequence[Any]] = "small",
    grid_repeats: int | None = None,
    eval_repeats: int = EVAL_REPEATS,
    seed: int = 0,
    progress: Progress = no_progress,
) -> EsnExperiment:
    """The whole experiment on ``inputs`` (see the module doc); raises when too few handovers."""
    why = check_enough(inputs)
    if why is not None:
        raise UsageError(why)
    if isinstance(grid, str):
        if grid not in GRIDS:
            raise UsageError(f"unknown grid {grid!r}; expected one of {', '.join(GRIDS)}")
        name, space = grid, GRIDS[grid]
        reps = GRID_REPEATS[grid] if grid_repeats is None else grid_repeats
    else:
        name, space, reps = "custom", grid, 1 if grid_repeats is None else grid_repeats
    y = inputs.condition
    evaluations = {}
    for which in EsnInput:
        X = inputs.features(which)
        found = grid_search(X, y, space, n_splits=N_SPLITS, n_repeats=reps, seed=seed, progress=_stage(progress, which))
        progress(f"ESN evaluation ({which.value})", 0, 1)
        train, test, predicted, per_step = evaluate(X, y, found.best_params, repeats=eval_repeats, seed=seed)
        progress(f"ESN evaluation ({which.value})", 1, 1)
        evaluations[which] = Evaluation(
            which, dict(found.best_params), found, tuple(train), tuple(test), predicted, per_step
        )
    eyes = evaluations[EsnInput.EYES]
    model = ESNClassifier(**{**eyes.params, "seed": seed}).fit(inputs.eyes, y)
    return EsnExperiment(inputs, name, seed, evaluations, model)


def _pm(scores: Sequence[float]) -> tuple[float, float]:
    return float(np.mean(scores)), float(np.std(scores))


def accuracy_table(exp: EsnExperiment) -> pd.DataFrame:
    """Per input: the chosen configuration, the grid's and the re-evaluation's accuracy, the paper's."""
    rows = []
    for which, ev in exp.evaluations.items():
        best = ev.grid.best
        tr, trs = _pm(ev.train_scores)
        te, tes = _pm(ev.test_scores)
        rows.append(
            {
                "input": which.value,
                **{k: ev.params[k] for k in sorted(ev.params)},
                "configurations": len(ev.grid.rows),
                "grid_train_mean": best.train_mean,
                "grid_train_std": best.train_std,
                "grid_test_mean": best.test_mean,
                "grid_test_std": best.test_std,
                "train_mean": tr,
                "train_std": trs,
                "test_mean": te,
                "test_std": tes,
                "paper_train": "95 ± 2 %",
                "paper_test": "72 ± 8.5 %" if which is EsnInput.EYES else "–",
            }
        )
    return pd.DataFrame(rows)


def confusion_table(exp: EsnExperiment) -> pd.DataFrame:
    """Counts of (true, predicted) over every repeat's out-of-fold predictions, per input."""
    rows = []
    y = exp.inputs.condition
    for which, ev in exp.evaluations.items():
        for t in CONDITIONS:
            for p in CONDITIONS:
                n = int(((ev.predicted == p) & (y[None, :] == t)).sum())
                rows.append({"input": which.value, "true": t, "predicted": p, "count": n})
    return pd.DataFrame(rows)


def per_step_accuracy(exp: EsnExperiment) -> pd.DataFrame:
    """Accuracy at every step per input and condition (mean over repeats and handovers); the
    steps of the warm-up are marked, not left out, so a reader sees what the paper hides."""
    rows = []
    y = exp.inputs.condition
    for which, ev in exp.evaluations.items():
        steps = ev.per_step.shape[2]
        warm = round(P.ESN_WARMUP_PCT / 100.0 * steps)
        for cond in (*CONDITIONS, "all"):
            mask = np.ones(len(y), dtype=bool) if cond == "all" else y == cond
            if not mask.any():
                continue
            correct = ev.per_step[:, mask, :] == y[None, mask, None]
            acc = correct.mean(axis=(0, 1))
            for s in range(steps):
                rows.append(
                    {
                        "input": which.value,
                        "condition": cond,
                        "step": s,
                        "seen_pct": 100.0 * (s + 1) / steps,
                        "accuracy": float(acc[s]),
                        "warmup": s < warm,
                    }
                )
    return pd.DataFrame(rows)


def grid_table(exp: EsnExperiment) -> pd.DataFrame:
    parts = []
    for which, ev in exp.evaluations.items():
        t = pd.DataFrame(ev.grid.to_records())
        t.insert(0, "input", which.value)
        parts.append(t)
    return pd.concat(parts, ignore_index=True)

"""The ESN experiment (paper 000, Section III) on handover sequences and on the demo's dataset.

The sequences of the experiment tests are drawn here from the simulator's own cue weights
(:func:`gazelog.simulate.gaze_model.handover_weights`): fixations of gamma-distributed length
whose cue depends on the fill level and the normalised time, as the simulated study's
handovers are. The head input is drawn the same way for every condition, so it carries no
information about the fill level: the experiment must find the eyes better than the head.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import DemoRun

from gazelog.analysis.cue_shares import CONDITIONS
from gazelog.analysis.esn import ESNClassifier
from gazelog.analysis.esn_analysis import EsnAnalysis, analyze, analyze_esn
from gazelog.analysis.esn_data import STEPS, EsnInput, EsnInputs, one_hot_cues
from gazelog.analysis.esn_experiment import (
    accuracy_table,
    check_enough,
    confusion_table,
    per_step_accuracy,
    run_esn_experiment,
)
from gazelog.analysis.esn_findings import esn_findings
from gazelog.analysis.segments import Action, Bound, Segment
from gazelog.cli import main
from gazelog.errors import UsageError
from gazelog.simulate.gaze_model import handover_weights
from gazelog.simulate.params import HandoverParams

TINY_GRID = {
    "n_components": (5, 20),
    "n_units": (100,),
    "spectral_radius": (0.9,),
    "sparsity": (0.1,),
    "input_scaling": (1.0,),
    "ridge": (1e-2, 10.0),
    "noise": (0.0,),
    "representation": ("mean",),
}


def _cue_sequence(rng: np.random.Generator, fill: str, params: HandoverParams) -> np.ndarray:
    out: list[str] = []
    while len(out) < STEPS:
        w = handover_weights(params, fill, len(out) / STEPS)
        cues = list(w)
        p = np.array([max(w[c], 0.0) for c in cues])
        cue = cues[int(rng.choice(len(cues), p=p / p.sum()))]
        out += [cue.value] * max(1, int(rng.gamma(4.0, 2.0)))
    return np.array(out[:STEPS], dtype=np.str_)


def synthetic_inputs(per_condition: dict[str, int], seed: int = 0) -> EsnInputs:
    rng = np.random.default_rng(seed)
    params = HandoverParams()
    segs, eyes, head, cond = [], [], [], []
    for fill, n in per_condition.items():
        for _ in range(n):
            segs.append(Segment("s", "p1", Action.HANDOVER, fill, f"cup_{fill}", f"t{len(segs)}", 0, 3 * 10**9,
                                Bound.LABELS, Bound.HAND))  # fmt: skip
            eyes.append(one_hot_cues(_cue_sequence(rng, fill, params)))
            turn = rng.uniform(20, 60) * np.clip((np.arange(STEPS) / STEPS - rng.uniform(0.2, 0.5)) * 3, 0, 1)
            head.append((turn + rng.normal(0, 1, STEPS))[:, None] / 90.0)
            cond.append(fill)
    return EsnInputs(tuple(segs), np.stack(eyes), np.stack(head), np.array(cond, dtype=np.str_))


@pytest.fixture(scope="module")
def paper_sized() -> EsnInputs:
    return synthetic_inputs({"empty": 17, "half": 19, "full": 16})


@pytest.fixture(scope="module")
def experiment(paper_sized: EsnInputs):  # type: ignore[no-untyped-def]
    return run_esn_experiment(paper_sized, grid=TINY_GRID, grid_repeats=1, eval_repeats=2, seed=0)


def test_one_hot_counts_own_hand_as_cup_and_leaves_other_cues_empty() -> None:
    cue = np.array(["cup", "own_hand", "other_hand", "face", "no_gaze", "outlier", "puzzle"], dtype=np.str_)
    expected = [[1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 0]]
    assert one_hot_cues(cue).tolist() == expected


def test_too_few_handovers_are_refused_with_the_counts() -> None:
    few = synthetic_inputs({"empty": 3, "half": 2, "full": 3})
    assert check_enough(few) is not None
    assert "half 2" in str(check_enough(few))
    with pytest.raises(UsageError, match="at least 3 handovers per condition"):
        run_esn_experiment(few, grid=TINY_GRID)
    assert check_enough(synthetic_inputs({"empty": 3, "half": 3, "full": 3})) is None


def test_eye_cues_classify_the_fill_level_and_the_uninformative_head_does_not(experiment) -> None:  # type: ignore[no-untyped-def]
    acc = accuracy_table(experiment).set_index("input")
    assert acc.loc["eyes", "test_mean"] > 0.6
    assert acc.loc["head", "test_mean"] < 0.55
    assert acc.loc["eyes", "configurations"] == 4
    # The grid's numbers are its chosen row's.
    ev = experiment.evaluations[EsnInput.EYES]
    assert acc.loc["eyes", "grid_test_mean"] == pytest.approx(ev.grid.best.test_mean)
    assert ev.params == dict(ev.grid.best_params)
    # 2 repeats x 3 folds; each handover predicted once per repeat.
    assert len(ev.test_scores) == 6
    assert ev.predicted.shape == (2, 52)


def test_confusion_and_per_step_curves_count_every_out_of_fold_prediction(experiment) -> None:  # type: ignore[no-untyped-def]
    conf = confusion_table(experiment)
    y = experiment.inputs.condition
    for which in EsnInput:
        c = conf[conf["input"] == which.value]
        assert c["count"].sum() == 2 * 52
        ev = experiment.evaluations[which]
        diag = c[c["true"] == c["predicted"]]["count"].sum()
        assert diag == int((ev.predicted == y[None, :]).sum())
    curves = per_step_accuracy(experiment)
    eyes = curves[(curves["input"] == "eyes") & (curves["condition"] == "all")]
    assert len(eyes) == STEPS
    assert eyes["warmup"].tolist() == [s < 20 for s in range(STEPS)]
    ev = experiment.evaluations[EsnInput.EYES]
    # The causal prediction at the last step is the prediction of the whole handover.
    assert (ev.per_step[:, :, -1] == ev.predicted).all()
    assert eyes["accuracy"].iloc[-1] == pytest.approx(float((ev.predicted == y[None, :]).mean()))


def test_findings_are_decided_on_the_numbers(experiment) -> None:  # type: ignore[no-untyped-def]
    found = {f.key: f for f in esn_findings(experiment, per_step_accuracy(experiment))}
    assert set(found) == {"twice_chance", "eyes_over_head", "late_accuracy", "full_first", "starts_full"}
    assert all(f.holds is not None for f in found.values())
    assert found["eyes_over_head"].holds is True
    assert "binomial p" in found["twice_chance"].detail


def test_findings_are_undecided_under_six_handovers_per_condition() -> None:
    inputs = synthetic_inputs({"empty": 5, "half": 6, "full": 6})
    exp = run_esn_experiment(inputs, grid=TINY_GRID, grid_repeats=1, eval_repeats=1)
    found = esn_findings(exp, per_step_accuracy(exp))
    assert all(f.holds is None for f in found)
    assert "empty 5" in found[0].detail


@pytest.fixture(scope="module")
def analysed(paper_sized: EsnInputs, tmp_path_factory: pytest.TempPathFactory) -> EsnAnalysis:
    tmp_path = tmp_path_factory.mktemp("esn-analysis")
    return analyze(paper_sized, tmp_path / "esn", dataset=tmp_path, labels="auto", grid=TINY_GRID, seed=0,
                   progress=lambda *_: None, eval_repeats=1)  # fmt: skip


def test_analysis_folder_has_tables_figures_and_a_model_that_predicts_the_same(analysed: EsnAnalysis) -> None:
    a, inputs, tmp_path = analysed, analysed.inputs, analysed.out.parent
    assert a.experiment is not None
    names = {p.name for p in (tmp_path / "esn").iterdir()}
    expected = {"inputs.csv", "grid_search.csv", "accuracy.csv", "confusion.csv", "fig6_per_step_accuracy.csv",
                "findings.csv", "summary.md", "esn_eyes.npz", "fig5_esn_predictions.png",
                "fig6_esn_accuracy.svg"}  # fmt: skip
    assert expected <= names
    grid = pd.read_csv(tmp_path / "esn" / "grid_search.csv")
    assert len(grid) == 2 * 4  # the grid, for both inputs
    assert set(grid["input"]) == {"eyes", "head"}
    model = ESNClassifier.load(tmp_path / "esn" / "esn_eyes.npz")
    assert (model.predict(inputs.eyes) == a.experiment.model.predict(inputs.eyes)).all()
    table = pd.read_csv(tmp_path / "esn" / "inputs.csv")
    assert len(table) == 52
    assert table["cues"].str.len().eq(STEPS).all()
    first = "".join("CHF"[int(r.argmax())] if r.any() else "-" for r in inputs.eyes[0])
    assert table["cues"].iloc[0] == first
    assert "72 ± 8.5" in (tmp_path / "esn" / "summary.md").read_text()


def test_cli_on_the_small_demo_dataset_reports_why_it_cannot_cross_validate(demo_run: DemoRun, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "esn"
    assert main(["analyze", "esn", str(demo_run.out / "dataset"), "--out", str(out)]) == 0
    table = pd.read_csv(out / "inputs.csv")
    # The small study: one handover per fill level.
    assert sorted(table["condition"]) == sorted(CONDITIONS)
    shares = pd.read_csv(demo_run.out / "analysis" / "handover" / "segments.csv")
    handovers = shares[shares["action"] == "handover"].set_index("condition")
    for row in table.itertuples():
        # 100 samples of the segment against the share of all its frames (about 100 of them).
        cup = 100.0 * row.cues.count("C") / max(1, sum(row.cues.count(x) for x in "CHF"))
        assert cup == pytest.approx(handovers.loc[row.condition, "fig2_cup_pct"], abs=6.0)
    summary = (out / "summary.md").read_text()
    assert "needs at least 3 handovers per condition" in summary
    findings = pd.read_csv(out / "findings.csv")
    assert findings["holds"].isna().all()
    assert main(["analyze", "esn", str(demo_run.out / "dataset"), "--out", str(out)]) == 2  # not empty


def test_an_unknown_grid_is_refused_before_anything_is_written(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(UsageError, match="unknown grid 'huge'"):
        analyze_esn(tmp_path, tmp_path / "o", grid="huge")
    assert not (tmp_path / "o").exists()


def test_the_report_section_names_the_paper_numbers(analysed: EsnAnalysis) -> None:
    from gazelog.analysis.esn_report import esn_section
    from gazelog.report import render_report

    html = render_report("t", [esn_section(analysed)], base=analysed.out.parent)
    assert "95 ± 2 / 72 ± 8.5" in html
    assert "Fig. 6" in html
    assert html.count("<figure") >= 4

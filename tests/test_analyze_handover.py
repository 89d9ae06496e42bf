"""``gazelog analyze handover`` end to end on the simulated small study (the demo's dataset).

The expected shares are counted here from the simulator's truth files (its true segments and
its true cue per world frame), independently of the analysis's own segmentation and labels.
"""

from __future__ import annotations

import csv
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import DemoRun, browser_dom

from gazelog.analysis.handover import analyze_handover
from gazelog.cli import main
from gazelog.errors import NotFoundError, UsageError
from gazelog.formats.writer import DatasetWriter


@pytest.fixture(scope="module")
def truth_run(demo_run: DemoRun, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The analysis of the demo dataset with the imported truth labels, scored against the true segments."""
    assert demo_run.code == 0, demo_run.printed
    out = tmp_path_factory.mktemp("analysis") / "handover"
    truth = demo_run.out / "raw" / "handover" / "truth"
    args = ["analyze", "handover", str(demo_run.out / "dataset"), "--out", str(out), "--labels", "truth"]
    assert main([*args, "--truth", str(truth)]) == 0
    return out


def _truth_shares(demo_run: DemoRun, action: str) -> dict[str, float]:
    """Each cue's share of the frames inside the true segments of ``action``, from the truth files."""
    truth = demo_run.out / "raw" / "handover" / "truth"
    counts: dict[str, int] = {}
    for session in sorted(p.name for p in truth.iterdir() if p.is_dir()):
        trials = pq.read_table(truth / session / "trials.parquet").to_pandas()
        for tr in trials[trials["action"] == action].itertuples():
            world = pq.read_table(truth / session / f"{tr.participant}_world.parquet").to_pandas()
            inside = world[(world["t_ns"] >= tr.start_ns) & (world["t_ns"] < tr.stop_ns)]
            for cue, n in inside["cue"].value_counts().items():
                counts[str(cue)] = counts.get(str(cue), 0) + int(n)
    total = sum(counts.values())
    return {k: 100.0 * v / total for k, v in counts.items()}


def test_segments_every_manipulation_of_the_study_close_to_the_truth(truth_run: Path) -> None:
    segs = pd.read_csv(truth_run / "segments.csv")
    # The small study: 4 pick-and-place, 3 handovers (one per fill level) and their 3 receptions.
    assert segs["action"].value_counts().to_dict() == {"pick_and_place": 4, "handover": 3, "reception": 3}
    assert sorted(segs.loc[segs["action"] == "handover", "condition"]) == ["empty", "full", "half"]
    assert set(segs["start_from"]) == {"labels"}
    assert set(segs["stop_from"]) == {"hand"}
    err = pd.read_csv(truth_run / "segmentation_vs_truth.csv")
    assert len(err) == 10
    # One world frame is 33 ms; the end is dated from the wrist's motion.
    assert err["start_error_ms"].abs().median() < 70
    assert err["stop_error_ms"].abs().max() < 200


def test_table_i_matches_the_shares_counted_from_the_truth(truth_run: Path, demo_run: DemoRun) -> None:
    expected = _truth_shares(demo_run, "handover")
    with (truth_run / "table1_cue_shares.csv").open() as f:
        rows = {r["cue"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"cup", "own_hand", "face", "other_hand", "other_cup", "puzzle", "final_position",
                         "outlier", "no_gaze"}  # fmt: skip
    for cue in ("cup", "face", "other_hand"):
        # Our segments differ from the true ones by a frame or two at each end.
        assert float(rows[cue]["pooled_pct"]) == pytest.approx(expected.get(cue, 0.0), abs=4.0)
    assert rows["cup"]["paper_pct"] == "30 – 40"
    shares = pd.read_csv(truth_run / "segments.csv")
    handovers = shares[shares["action"] == "handover"]
    pooled = (handovers["share_face_pct"] * handovers["frames"]).sum() / handovers["frames"].sum()
    assert float(rows["face"]["pooled_pct"]) == pytest.approx(pooled, abs=1e-3)  # CSV: 6 digits
    assert float(rows["face"]["min_pct"]) == pytest.approx(handovers["share_face_pct"].min(), abs=1e-3)


def test_figures_numbers_and_summary_are_written(truth_run: Path) -> None:
    for name in ("table1_cue_shares", "fig2_cue_shares", "fig3_cue_evolution", "fig4_eye_head"):
        png = (truth_run / f"{name}.png").read_bytes()
        assert png.startswith(b"\x89PNG")
        assert len(png) > 10_000
        assert (truth_run / f"{name}.svg").read_text().lstrip().startswith("<?xml")
    evo = pd.read_csv(truth_run / "fig3_cue_evolution.csv")
    assert set(evo["condition"]) == {"empty", "half", "full"}
    assert evo.groupby(["condition", "cue"]).size().eq(100).all()
    # Each bin's shares over the three cues are at most 1 (the rest is Other's Cup, Puzzle, ...).
    assert evo.groupby(["condition", "bin"])["share"].sum().max() <= 1.0 + 1e-9
    head = pd.read_csv(truth_run / "fig4_head_rotation.csv")
    assert head.loc[head["bin"] == 0, "mean_deg"].max() < 3.0  # rotation since the pick-up starts at 0
    assert head["mean_deg"].max() > 5.0
    stats = pd.read_csv(truth_run / "statistics.csv")
    assert list(stats["test"].fillna("")[:3]) == ["shapiro_wilk", "wilcoxon", "wilcoxon"]
    # One handover per condition: Friedman has no participant with all three conditions.
    assert stats.loc[stats["test"].isna(), "method"].str.startswith("not computed").all()
    findings = pd.read_csv(truth_run / "findings.csv")
    assert len(findings) == 10
    assert findings["holds"].isna().all()  # one handover per condition: nothing is decided
    summary = (truth_run / "summary.md").read_text()
    assert "## Table I" in summary
    assert "| Cup | 30 – 40 |" in summary
    for link in re.findall(r"\]\(([^)]+)\)", summary):
        assert (truth_run / link).is_file()


def test_refuses_a_non_empty_folder_and_an_unknown_source(
    demo_run: DemoRun, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dataset = demo_run.out / "dataset"
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["analyze", "handover", str(dataset), "--out", str(out)]) != 0
    assert "output folder exists and is not empty" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine"
    with pytest.raises(UsageError):
        analyze_handover(dataset, out)
    fresh = tmp_path / "fresh"
    assert main(["analyze", "handover", str(dataset), "--out", str(fresh), "--labels", "alice"]) != 0
    err = capsys.readouterr().err
    assert "label source" in err
    assert "'alice'" in err
    assert "auto" in err
    assert "effective" in err
    assert not fresh.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_overwrite_replaces_the_folder(demo_run: DemoRun, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    result = analyze_handover(demo_run.out / "dataset", out, labels="effective", overwrite=True)
    assert not (out / "old.txt").exists()
    assert result.out == out
    assert all(p.is_file() and p.parent == out for p in result.files.values())
    assert result.labels == "effective"


def test_sessions_without_trials_are_segmented_from_the_carries(demo_run: DemoRun, tmp_path: Path) -> None:
    dataset = tmp_path / "dataset"
    shutil.copytree(demo_run.out / "dataset", dataset)
    with DatasetWriter(dataset) as w, w.update_session("pair1_rep1") as up:
        up.remove_stream("p1/trials")
        up.remove_stream("p2/trials")
    result = analyze_handover(dataset, tmp_path / "out", labels="truth")
    segs = result.segments
    assert segs["action"].value_counts().to_dict() == {"pick_and_place": 4, "handover": 3, "reception": 3}
    # No trial names the fill level: the scene model's cups do.
    assert sorted(segs.loc[segs["action"] == "handover", "condition"]) == ["empty", "full", "half"]
    with_trials = analyze_handover(demo_run.out / "dataset", tmp_path / "out2", labels="truth").segments
    a = segs.sort_values(["participant", "start_ns"])["start_ns"].to_numpy()
    b = with_trials.sort_values(["participant", "start_ns"])["start_ns"].to_numpy()
    # The same cup fixations start the segments; without the hotkeys the search anchors on the carry.
    assert np.median(np.abs(a - b)) / 1e6 < 100


def test_a_dataset_without_labels_is_a_clear_error(sim_handover_dataset: Path, tmp_path: Path) -> None:
    with pytest.raises(NotFoundError, match="label source 'auto'"):
        analyze_handover(sim_handover_dataset, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_the_demo_report_renders_in_a_browser_with_no_network(demo_run: DemoRun, tmp_path: Path) -> None:
    dom = browser_dom(demo_run.out / "report.html", tmp_path / "profile")
    for title in ("gazelog demo", "Handover gaze analysis (paper 000, Section II)", "Table I", "Fig. 4"):
        assert title in dom
    assert dom.count("data:image/png;base64,") >= 7

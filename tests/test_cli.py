"""The ``gazelog`` command line, called in-process (plus one real subprocess)."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from conftest import DemoRun, FixtureDataset, read_manifest, write_manifest

import gazelog
from gazelog.cli import main
from gazelog.formats.validate import validate_dataset


@pytest.fixture(autouse=True)
def wide_console(monkeypatch: pytest.MonkeyPatch) -> None:
    # rich sizes tables to the console; captured output is not a terminal (80 columns by default).
    monkeypatch.setenv("COLUMNS", "250")


def test_validate_valid_dataset(fixture_dataset: FixtureDataset, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(fixture_dataset.root)]) == 0
    out = capsys.readouterr().out
    assert f"{fixture_dataset.root}: valid (0 errors, 0 warnings; checked 1 manifest" in out
    assert "error:" not in out


def test_validate_corrupted_copy(dataset_copy: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (dataset_copy / "sessions/s01/video/p2/world.mcap").unlink()
    assert main(["validate", str(dataset_copy)]) == 1
    out = capsys.readouterr().out
    assert "error: sessions/s01/video/p2/world.mcap: session s01: missing" in out
    assert "INVALID (1 errors, 0 warnings" in out


def test_validate_json(fixture_dataset: FixtureDataset, dataset_copy: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "--json", str(fixture_dataset.root)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["valid"] is True
    assert data["errors"] == 0
    assert data["problems"] == []
    (dataset_copy / "tables/pose/session=h01/part-0.parquet").write_bytes(b"PAR1")
    assert main(["validate", "--json", str(dataset_copy)]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["valid"] is False
    assert {p["file"] for p in data["problems"]} == {"tables/pose/session=h01/part-0.parquet"}


def test_validate_of_a_non_dataset_reports_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(tmp_path)]) == 1
    assert "error: gazelog.json: manifest:" in capsys.readouterr().out


def test_info_prints_stream_ids(fixture_dataset: FixtureDataset, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", str(fixture_dataset.root)]) == 0
    out = capsys.readouterr().out
    ds = gazelog.open_dataset(fixture_dataset.root)
    for st in ds.streams():
        assert st.id in out
    assert "format-layer test fixture" in out
    assert "session h01" in out
    assert "session s01" in out
    assert "p1/pupil" in out
    assert "motive" in out


def test_info_json(fixture_dataset: FixtureDataset, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", "--json", str(fixture_dataset.root)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["format_version"] == "1.1"
    assert [s["id"] for s in data["sessions"]] == ["h01", "s01"]
    ds = gazelog.open_dataset(fixture_dataset.root)
    for s in data["sessions"]:
        want = {st.id: st.sample_count for st in ds.session(s["id"]).streams}
        assert {st["id"]: st["samples"] for st in s["streams"]} == want
    h01 = data["sessions"][0]
    assert h01["start_utc"] == "2026-03-02T11:00:00.000000000Z"
    head = next(st for st in h01["streams"] if st["id"] == "p1/head")
    assert (head["kind"], head["clock"], head["rate_hz"]) == ("pose", "mocap", None)
    assert main(["info", "--json", str(fixture_dataset.root), "s01"]) == 0
    one = json.loads(capsys.readouterr().out)
    assert [s["id"] for s in one["sessions"]] == ["s01"]
    video = next(st for st in one["sessions"][0]["streams"] if st["id"] == "p1/world")
    assert video["video"] == "sessions/s01/video/p1/world.mcap"


def test_error_not_a_dataset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["info", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {tmp_path}: not a gazelog dataset")
    assert err.count("\n") == 1


def test_error_long_path_stays_on_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("COLUMNS", "60")
    deep = tmp_path / ("a-rather-long-folder-name-" * 4) / "dataset"
    deep.mkdir(parents=True)
    assert main(["info", str(deep)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {deep}: not a gazelog dataset: no gazelog.json in the folder\n"


def test_error_newer_version(
    fixture_dataset: FixtureDataset, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "newer"
    root.mkdir()
    data = read_manifest(fixture_dataset.root)
    data["format_version"] = "3.1"
    write_manifest(root, data)
    assert main(["info", str(root)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {root / 'gazelog.json'}: format version 3.1 is newer")
    assert "major version 1" in err


def test_error_unknown_session(fixture_dataset: FixtureDataset, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", str(fixture_dataset.root), "zz"]) == 2
    assert capsys.readouterr().err.startswith("error: no session 'zz'; available: h01, s01")


def test_demo_converts_both_studies_and_refuses_to_overwrite(
    demo_run: DemoRun, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, printed = demo_run.out, demo_run.printed
    assert demo_run.code == 0, printed
    # The simulated raw studies, each with its study file and ground truth.
    for study in ("handover", "haptic"):
        assert (out / "raw" / study / "study.toml").is_file()
        assert (out / "raw" / study / "truth").is_dir()
    assert f"simulated handover study: {out / 'raw' / 'handover'} (1 session)" in printed
    dataset = out / "dataset"
    assert f"dataset written to {dataset}" in printed
    assert f"haptic dataset written to {out / 'haptic-dataset'}" in printed
    assert printed.count("valid (0 errors") == 2
    assert validate_dataset(dataset).ok
    assert validate_dataset(out / "haptic-dataset").ok
    ds = gazelog.open_dataset(dataset)
    assert [s.id for s in ds.sessions] == ["pair1_rep1"]
    assert {c.method for c in ds.session("pair1_rep1").clocks} == {"signal"}
    evaluation = json.loads((out / "sync" / "sync_evaluation.json").read_text())
    assert evaluation["summary"]["max_clock_error_ms"] < 5.0
    assert "sync against the truth: clock error median" in printed
    assert (out / "sync" / "sync_windows.png").stat().st_size > 10_000
    # The label stage: automatic labels against the truth, as JSON, CSV and figures.
    agreement = json.loads((out / "labels" / "agreement.json").read_text())
    handover = agreement["handover"]
    assert handover["kappa"] >= 0.85
    recall = {c["cue"]: c["recall"] for c in handover["per_cue"]}
    assert min(recall["cup"], recall["face"], recall["other_hand"]) >= 0.8
    assert agreement["all"]["n"] > 4000
    with (out / "labels" / "handover_per_cue.csv").open() as f:
        rows = {r["cue"]: r for r in csv.DictReader(f)}
    assert float(rows["face"]["recall"]) == pytest.approx(recall["face"], abs=1e-4)
    assert (out / "labels" / "handover_confusion.png").stat().st_size > 10_000
    assert "automatic labels vs truth (handover frames): kappa" in printed
    assert {s.id.rsplit("/", 1)[-1] for s in ds.session("pair1_rep1").streams if s.kind == "label"} == {"auto", "truth"}
    # The handover analysis and the report: every figure embedded, nothing fetched from a network.
    assert "handover analysis (3 handovers): 0 of 0 decided findings of paper 000 hold" in printed
    assert f"report: {out / 'report.html'}" in printed
    analysis = out / "analysis" / "handover"
    assert (analysis / "summary.md").is_file()
    assert len(pd.read_csv(analysis / "segments.csv")) == 10
    report = (out / "report.html").read_text(encoding="utf-8")
    for title in ("Overview", "Automatic gaze-cue labels against the truth", "Table I", "Fig. 3", "Fig. 4",
                  "Statistics (Section II-C) with the paper", "Clock synchronisation",
                  "Strategy replay against a simulated UR5 (paper 001)", "Table 2: all trajectories"):  # fmt: skip
        assert title in report
    assert "strategy replay (4 reaches): 0 of 0 decided findings of paper 001 hold; MuJoCo at" in printed
    assert (out / "analysis" / "replay" / "table_2.csv").is_file()
    # The ESN stage: the small study has one handover per fill level, too few to cross-validate.
    assert "ESN not run: stratified 3-fold cross-validation needs at least 3 handovers per condition" in printed
    assert len(pd.read_csv(out / "analysis" / "esn" / "inputs.csv")) == 3
    assert "Cup fill level from gaze cues: Echo State Network (paper 000, Section III)" in report
    images = re.findall(r'<img[^>]*src="([^"]+)"', report)
    assert len(images) >= 11
    assert all(src.startswith("data:image/png;base64,") for src in images)
    links = re.findall(r'(?:href|src)="([^"#]+)"', report)
    assert not [u for u in links if u.startswith(("http:", "https:", "//"))]
    assert all((out / u).is_file() for u in links if not u.startswith("data:"))
    before = (dataset / "gazelog.json").read_bytes()

    code = main(["demo", "--out", str(out)])
    assert code != 0
    err = capsys.readouterr().err
    # (the progress display may print a blank line first)
    assert [line for line in err.splitlines() if line.startswith("error: ")] == [
        f"error: {out}: output folder exists and is not empty (pass --overwrite to replace it)"
    ]
    assert (dataset / "gazelog.json").read_bytes() == before


def test_demo_no_simulate_writes_the_synthetic_dataset_and_overwrites(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--sessions", "1", "--duration", "3", "--no-simulate"]) == 0
    dataset = out / "dataset"
    ds = gazelog.open_dataset(dataset)
    assert [s.id for s in ds.sessions] == ["s01"]
    assert ds.session("s01").duration_ns == pytest.approx(3e9, rel=0.05)
    before = (dataset / "gazelog.json").read_bytes()
    args = ["demo", "--out", str(out), "--sessions", "1", "--duration", "3", "--seed", "6", "--no-simulate"]
    assert main([*args, "--overwrite"]) == 0
    assert not (out / "raw").exists()
    assert (dataset / "gazelog.json").read_bytes() != before
    assert validate_dataset(dataset).ok


def test_usage_errors_exit_through_argparse(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == 2
    assert "COMMAND" in capsys.readouterr().err


def test_module_version_subprocess() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "gazelog", "--version"], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"gazelog {gazelog.__version__}"

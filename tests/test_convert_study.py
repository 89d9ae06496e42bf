"""Whole-study conversion of the simulated handover study: sync accuracy, streams, trials, rays, resume, bad input."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

import gazelog
from gazelog.cli import main
from gazelog.converters.study import convert_study
from gazelog.formats.manifest import MANIFEST_NAME
from gazelog.formats.validate import validate_dataset
from gazelog.sync.evaluate import evaluate_dataset

SESSION = "pair1_rep1"


@pytest.fixture(scope="module")
def converted(sim_handover: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("converted") / "ds"
    outcomes = convert_study(sim_handover / "study.toml", out, jobs=2, video="jpeg")
    assert [(o.session_id, o.status, o.error) for o in outcomes] == [(SESSION, "converted", "")]
    return out


def _linked_copy(src: Path, dst: Path) -> Path:
    """A copy of a raw study whose files are hard links (a test replaces, never edits, a file)."""
    shutil.copytree(src, dst, copy_function=os.link)
    return dst


def _replace_text(path: Path, text: str) -> None:
    path.unlink()
    path.write_text(text, encoding="utf-8", newline="")


def test_the_converted_study_validates_and_has_every_stream(converted: Path) -> None:
    assert validate_dataset(converted).ok
    ds = gazelog.open_dataset(converted)
    ids = {s.id for s in ds.streams(SESSION)}
    for p in ("p1", "p2"):
        for name in (
            "gaze",
            "gaze_ray",
            "pupil0",
            "pupil1",
            "world",
            "head",
            "right_wrist",
            "annotations",
            "fixations",
            "blinks",
            "trials",
        ):
            assert f"{p}/{name}" in ids, f"{p}/{name}"
    assert any(i.startswith("motive/rb_markers/") for i in ids)
    world = ds.session(SESSION).stream("p1/world")
    assert world.video is not None
    assert {c.clock_id: c.method for c in ds.session(SESSION).clocks} == {
        "motive": "signal",
        "p1/pupil": "signal",
        "p2/pupil": "signal",
    }


def test_recovered_clocks_and_mounts_match_the_truth(converted: Path, sim_handover: Path) -> None:
    res = evaluate_dataset(converted, sim_handover / "truth")
    s = res["sessions"][SESSION]
    errors = {cid: c["error_ms"] for cid, c in s["clocks"].items() if cid != s["reference"]}
    assert set(errors) == {"motive", "p1/pupil", "p2/pupil"} - {s["reference"]}
    assert max(errors.values()) <= 5.0, errors
    assert res["summary"]["median_clock_error_ms"] <= 3.0
    # The reference is placed on Unix time by the two Pupil hosts' system clocks (3 ms apart at most here).
    assert abs(s["unix_offset_ms"]) <= 10.0
    assert set(s["mounts"]) == {"p1", "p2"}
    assert all(m["mount_error_deg"] <= 2.0 for m in s["mounts"].values()), s["mounts"]


def test_gaze_rays_point_where_the_participant_looked(converted: Path, sim_handover: Path) -> None:
    ds = gazelog.open_dataset(converted)
    for p in ("p1", "p2"):
        ray = ds.table("gaze_ray", streams=[f"{p}/gaze_ray"])
        truth = pq.read_table(sim_handover / "truth" / SESSION / f"{p}_gaze.parquet").to_pandas()
        t, tt = ray["t"].astype("int64").to_numpy(), truth["t_ns"].to_numpy()
        i = np.clip(np.searchsorted(tt, t), 1, len(tt) - 1)
        j = np.where(np.abs(tt[i - 1] - t) < np.abs(tt[i] - t), i - 1, i)
        assert np.median(np.abs(tt[j] - t)) < 2e6  # the same samples, on a clock within ms of the truth
        assert len(ray) > 0.95 * len(truth)
        # The ray starts at the camera, the true one at the eyes: compare where they pass the looked-at
        # point, as the angle the miss subtends at the eyes.
        d = ray[["direction_x", "direction_y", "direction_z"]].to_numpy()
        o = ray[["origin_x_m", "origin_y_m", "origin_z_m"]].to_numpy()
        target = truth[["point_x_m", "point_y_m", "point_z_m"]].to_numpy()[j]
        eyes = truth[["origin_x_m", "origin_y_m", "origin_z_m"]].to_numpy()[j]
        ok = np.isfinite(target).all(axis=1)
        v = target[ok] - o[ok]
        miss = np.linalg.norm(v - (v * d[ok]).sum(axis=1, keepdims=True) * d[ok], axis=1)
        angle = np.degrees(np.arctan2(miss, np.linalg.norm(target[ok] - eyes[ok], axis=1)))
        # Calibration error (about 1 degree in the simulator) plus the fitted mount's error.
        assert np.median(angle) < 2.0, (p, np.median(angle))


def test_trials_are_placed_by_the_hotkey_annotations(converted: Path, sim_handover: Path) -> None:
    ds = gazelog.open_dataset(converted)
    trials = ds.table("trial")
    truth = pq.read_table(sim_handover / "truth" / SESSION / "trials.parquet").to_pandas()
    assert len(trials) == len(truth) == 10
    got = trials.assign(tid=trials["trial_id"].astype(str)).sort_values("tid")
    want = truth.sort_values("trial")
    lag_s = (got["t"].astype("int64").to_numpy() - want["start_ns"].to_numpy()) / 1e9
    # The experimenter presses the hotkey 0.15-0.6 s after the trial starts.
    assert ((lag_s > 0.1) & (lag_s < 0.7)).all(), lag_s
    assert [str(a) for a in got["action"]] == list(want["action"])
    assert [str(c) for c in got["condition"]] == list(want["condition"])


def test_a_second_run_skips_the_converted_session(converted: Path, sim_handover: Path) -> None:
    before = (converted / MANIFEST_NAME).read_bytes()
    outcomes = convert_study(sim_handover / "study.toml", converted, jobs=1, video="none")
    assert [o.status for o in outcomes] == ["skipped"]
    assert (converted / MANIFEST_NAME).read_bytes() == before


def test_sync_cli_report_and_evaluate(
    converted: Path, sim_handover: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fig = tmp_path / "sync.png"
    assert main(["sync", "report", str(converted), "--json", "--figure", str(fig)]) == 0
    report = json.loads(capsys.readouterr().out)
    s = report["sessions"][SESSION]
    assert s["reference"] in s["clocks"]
    assert all(c["confidence"] > 0.5 for c in s["clocks"].values())
    assert len(s["links"]) == 2
    assert all(len(lk["windows"]) >= 3 for lk in s["links"])
    assert fig.stat().st_size > 10_000
    assert main(["sync", "evaluate", str(converted), "--truth", str(sim_handover / "truth"), "--json"]) == 0
    ev = json.loads(capsys.readouterr().out)

    def keys(d: Any) -> list[str]:
        return [k for k, v in d.items() for k in ([k] + (keys(v) if isinstance(v, dict) else []))]

    assert any(k.endswith("error_ms") for k in keys(ev))
    assert ev["summary"]["max_clock_error_ms"] <= 5.0


def test_a_corrupt_motive_cell_fails_the_session_and_leaves_nothing(sim_handover: Path, tmp_path: Path) -> None:
    raw = _linked_copy(sim_handover, tmp_path / "raw")
    csv = next((raw / "sessions" / SESSION / "motive").glob("*.csv"))
    lines = csv.read_text(encoding="utf-8").splitlines(keepends=True)
    cells = lines[100].split(",")
    cells[5] = "1.2.3"
    lines[100] = ",".join(cells)
    _replace_text(csv, "".join(lines))
    out = tmp_path / "ds"
    outcomes = convert_study(raw / "study.toml", out, jobs=1, video="none")
    assert outcomes[0].status == "failed"
    assert csv.name in outcomes[0].error
    assert "line 101" in outcomes[0].error
    assert not out.exists()
    lenient = convert_study(raw / "study.toml", out, jobs=1, video="none", lenient=True)
    assert lenient[0].status == "converted"
    assert lenient[0].skipped_records == 1
    meta = gazelog.open_dataset(out).session(SESSION).metadata
    assert meta["skipped_records"] == 1
    assert "line 101" in meta["skipped_record_examples"]


def test_a_missing_world_video_is_an_error_unless_video_none(sim_handover: Path, tmp_path: Path) -> None:
    raw = _linked_copy(sim_handover, tmp_path / "raw")
    (raw / "sessions" / SESSION / "pupil" / "p2" / "000" / "world.mp4").unlink()
    out = tmp_path / "ds"
    failed = convert_study(raw / "study.toml", out, jobs=1, video="jpeg")[0]
    assert failed.status == "failed"
    assert "world.mp4" in failed.error
    assert "--video none" in failed.error
    assert not out.exists()
    ok = convert_study(raw / "study.toml", out, jobs=1, video="none")[0]
    assert ok.status == "converted"
    clocks = {c.clock_id: c.method for c in gazelog.open_dataset(out).session(SESSION).clocks}
    # p2's glasses can no longer be aligned to the head: their clock keeps its anchor, with a warning.
    assert clocks == {"motive": "signal", "p1/pupil": "signal", "p2/pupil": "anchor"}
    assert any("p2/pupil" in w and "anchors only" in w for w in ok.warnings)


def test_single_source_commands_write_valid_sessions(
    sim_handover: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ds"
    csv = next((sim_handover / "sessions" / SESSION / "motive").glob("*.csv"))
    rec = sim_handover / "sessions" / SESSION / "pupil" / "p1" / "000"
    assert (
        main(
            [
                "convert",
                "motive",
                str(csv),
                "--out",
                str(out),
                "--session",
                "mocap",
                "--time-zone",
                "Europe/Lisbon",
                "--rigid-body",
                "p1_head=p1:head",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "convert",
                "pupil",
                str(rec),
                "--out",
                str(out),
                "--session",
                "glasses",
                "--participant",
                "p1",
                "--video",
                "none",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "convert",
                "pupil",
                str(rec / "exports" / "000"),
                "--out",
                str(out),
                "--session",
                "export",
                "--participant",
                "p1",
            ]
        )
        == 0
    )
    assert validate_dataset(out).ok
    ds = gazelog.open_dataset(out)
    assert [s.id for s in ds.sessions] == ["export", "glasses", "mocap"]
    assert "p1/head" in {s.id for s in ds.streams("mocap")}
    assert "p1/fixations" in {s.id for s in ds.streams("export")}
    assert ds.session("glasses").stream("p1/world").video is None
    # The same session again needs --overwrite (exit code 3: the session exists).
    assert main(["convert", "motive", str(csv), "--out", str(out), "--session", "mocap"]) == 3
    assert "already in the dataset" in capsys.readouterr().err


def test_a_truncated_world_video_fails_naming_the_file(sim_handover: Path, tmp_path: Path) -> None:
    import cv2

    raw = _linked_copy(sim_handover, tmp_path / "raw")
    video = raw / "sessions" / SESSION / "pupil" / "p1" / "000" / "world.mp4"
    video.unlink()
    # Ten frames where the timestamps promise two thousand.
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (640, 480))
    for i in range(10):
        writer.write(np.full((480, 640, 3), 20 * i, dtype=np.uint8))
    writer.release()
    out = tmp_path / "ds"
    failed = convert_study(raw / "study.toml", out, jobs=1, video="jpeg")[0]
    assert failed.status == "failed"
    assert "world.mp4" in failed.error
    assert "frame" in failed.error
    assert not out.exists()


def test_sessions_convert_in_parallel_into_one_new_dataset(sim_handover: Path, tmp_path: Path) -> None:
    from dataclasses import replace

    from gazelog.studyfile import read_study_file, write_study_file

    raw = _linked_copy(sim_handover, tmp_path / "raw")
    study = read_study_file(raw / "study.toml")
    twice = replace(study, sessions=(study.sessions[0], replace(study.sessions[0], id="pair1_again")))
    (raw / "study.toml").unlink()
    write_study_file(raw / "study.toml", twice)
    out = tmp_path / "ds"
    outcomes = convert_study(raw / "study.toml", out, jobs=2, video="none")
    assert [(o.session_id, o.status) for o in outcomes] == [(SESSION, "converted"), ("pair1_again", "converted")]
    assert validate_dataset(out).ok
    assert [s.id for s in gazelog.open_dataset(out).sessions] == ["pair1_again", SESSION]

"""``gazelog simulate handover`` end to end: the files, read back with independent readers, against the truth."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
from datetime import datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import cv2
import msgpack
import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.spatial.transform import Rotation

from gazelog.cli import main
from gazelog.simulate.camera import WorldCamera
from gazelog.simulate.handover import _Job, _run_job
from gazelog.simulate.params import DEFAULT_PARAMS
from gazelog.simulate.plan import plan_study
from gazelog.simulate.runner import Scale
from gazelog.studyfile import SourceKind, read_study_file

SAMPLES = Path(os.environ.get("GAZELOG_SAMPLES", "/work/shared/samples"))
NS = 1_000_000_000


def _pldata(path: Path) -> list[tuple[str, dict]]:
    with path.open("rb") as fh:
        return [(topic, msgpack.unpackb(payload)) for topic, payload in msgpack.Unpacker(fh, use_list=False)]


@pytest.fixture(scope="module")
def raw(sim_handover: Path) -> Path:
    # The suite's one simulated study (conftest), written by `gazelog simulate handover --player-export`.
    return sim_handover


def test_layout_and_study_file(raw: Path) -> None:
    study = read_study_file(raw / "study.toml", check_files=True)
    assert study.study.time_zone == "Europe/Lisbon"
    (session,) = study.sessions
    assert session.id == "pair1_rep1"
    assert session.participants == ("p1", "p2")
    kinds = sorted(s.kind.value for s in session.sources)
    assert kinds == ["motive", "pupil", "pupil", "pupil_export", "pupil_export"]
    (motive,) = session.sources_of(SourceKind.MOTIVE)
    assert {b.name for b in motive.rigid_bodies} == {"p1_head", "p1_wrist", "p2_head", "p2_wrist"}
    # The study file's trials are the truth's, in the same order.
    truth = pq.read_table(raw / "truth" / "pair1_rep1" / "trials.parquet").to_pylist()
    assert [(t.action.value, t.participant, t.condition) for t in session.trials] == [
        (t["action"], t["participant"], t["condition"]) for t in truth
    ]
    assert sorted(t["action"] for t in truth) == ["handover"] * 3 + ["pick_and_place"] * 4 + ["reception"] * 3


def test_pupil_recording_reads_back(raw: Path) -> None:
    rec = raw / "sessions" / "pair1_rep1" / "pupil" / "p1" / "000"
    info = json.loads((rec / "info.player.json").read_text())
    real = SAMPLES / "pupil_recording" / "info_player_json_variants" / "CC834_capture3.4.0_windows.info.player.json"
    if real.exists():
        assert set(info) == set(json.loads(real.read_text()))
    gaze = _pldata(rec / "gaze.pldata")
    ts = np.load(rec / "gaze_timestamps.npy", allow_pickle=False)
    assert len(gaze) == len(ts) > 3000
    assert all(np.isclose(d["timestamp"], t) for (_, d), t in zip(gaze[:200], ts[:200], strict=True))
    topics = {t for t, _ in gaze}
    assert "gaze.3d.01." in topics
    pupil = _pldata(rec / "pupil.pldata")
    assert {t for t, _ in pupil} == {"pupil.0.2d", "pupil.0.3d", "pupil.1.2d", "pupil.1.3d"}
    world_ts = np.load(rec / "world_timestamps.npy", allow_pickle=False)
    cap = cv2.VideoCapture(str(rec / "world.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(world_ts)
    assert (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))) == (640, 480)
    labels = [d["label"] for _, d in _pldata(rec / "annotation.pldata")]
    assert labels.count("end") == len(labels) // 2
    assert len(labels) >= 6
    truth = pq.read_table(raw / "truth" / "pair1_rep1" / "p1_world.parquet")
    assert truth.num_rows == len(world_ts)
    assert np.allclose(truth["pupil_timestamp_s"].to_numpy(), world_ts)


def test_anchors_and_true_clocks_agree(raw: Path) -> None:
    truth = json.loads((raw / "truth" / "pair1_rep1" / "clocks.json").read_text())
    for pid in ("p1", "p2"):
        info = json.loads((raw / "sessions" / "pair1_rep1" / "pupil" / pid / "000" / "info.player.json").read_text())
        anchor = truth["anchors"][f"{pid}/pupil"]
        start = anchor["recording_start_ns"]
        # The system-clock anchor is off by the laptop's clock error only: a few ms.
        assert abs(info["start_time_system_s"] * NS - start) < 20e6
        assert info["start_time_system_s"] * NS - start == pytest.approx(anchor["system_clock_error_ns"], abs=2e3)
        # The true clock maps Pupil's start time to the true start.
        seg = truth["clocks"][f"{pid}/pupil"]["segments"][0]
        dev = info["start_time_synced_s"] * NS
        ref = dev + seg["offset_ns"] + seg["drift_ppm"] * 1e-6 * (dev - seg["device_pivot_ns"])
        assert ref == pytest.approx(start, abs=2e3)
    csv_path = next((raw / "sessions" / "pair1_rep1" / "motive").glob("*.csv"))
    with csv_path.open(newline="") as fh:
        row1 = next(csv.reader(fh))
    header = dict(zip(row1[::2], row1[1::2], strict=False))
    local = datetime.strptime(header["Capture Start Time"], "%Y-%m-%d %I.%M.%S.%f %p").replace(
        tzinfo=ZoneInfo("Europe/Lisbon")
    )
    m = truth["anchors"]["motive"]
    want = (m["take_start_ns"] + m["pc_clock_error_ns"]) / NS
    assert local.timestamp() == pytest.approx(want, abs=0.002)


def test_motive_header_rows_match_real_1_23(raw: Path) -> None:
    real = SAMPLES / "motive" / "pathviewr_v1.23_rigidbodies_quaternion.csv"
    if not real.exists():
        pytest.skip(f"real sample {real} absent")
    path = next((raw / "sessions" / "pair1_rep1" / "motive").glob("*.csv"))
    with path.open(newline="") as fh:
        ours = [next(csv.reader(fh)) for _ in range(8)]
    with real.open(newline="") as fh:
        theirs = [next(csv.reader(fh)) for _ in range(8)]
    assert ours[0][::2] == theirs[0][::2]  # the same row-1 keys in the same order
    assert ours[1] == theirs[1] == []
    for k in (2, 3, 4, 5, 6):
        assert ours[k][:2] == theirs[k][:2]
    assert ours[6][2:10] == theirs[6][2:10] == ["X", "Y", "Z", "W", "X", "Y", "Z", ""]
    assert path.read_bytes().count(b"\r\n") > 1000


def test_reported_gaze_lands_near_the_true_point(raw: Path) -> None:
    """norm_pos is the true point of regard seen from the world camera, off by the calibration error."""
    session = raw / "truth" / "pair1_rep1"
    truth = pq.read_table(session / "p1_gaze.parquet").to_pandas()
    scene = json.loads((session / "scene.json").read_text())["participants"]["p1"]
    motion = pq.read_table(session / "motion.parquet").to_pandas()
    gaze = _pldata(raw / "sessions" / "pair1_rep1" / "pupil" / "p1" / "000" / "gaze.pldata")
    cam = WorldCamera()
    t = truth["t_ns"].to_numpy()
    head_p = np.stack([np.interp(t, motion["t_ns"], motion[f"p1_head_{a}_m"]) for a in "xyz"], axis=1)
    head_q = np.stack([np.interp(t, motion["t_ns"], motion[f"p1_head_q_{a}"]) for a in "xyzw"], axis=1)
    mount_p, mount_q = np.array(scene["camera_mount"]["p_m"]), np.array(scene["camera_mount"]["q_xyzw"])
    r_head = Rotation.from_quat(head_q)
    cam_p = head_p + r_head.apply(mount_p)
    r_cam = r_head * Rotation.from_quat(mount_q)
    point = truth[["point_x_m", "point_y_m", "point_z_m"]].to_numpy()
    px = cam.project(r_cam.inv().apply(point - cam_p))
    expect = cam.norm_pos(px)
    got = np.array([d["norm_pos"] for _, d in gaze])
    ok = (truth["blink"].to_numpy() == 0) & np.isfinite(expect).all(axis=1) & (np.abs(expect - 0.5) < 0.4).all(axis=1)
    err_px = np.hypot(*((got[ok] - expect[ok]) * [640, 480]).T)
    # 1.4 degrees of calibration error plus noise is at most ~15 px at 410 px focal length.
    assert np.median(err_px) < 15
    assert np.percentile(err_px, 95) < 25


def test_refuses_to_overwrite(raw: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = sorted(p.name for p in raw.iterdir())
    assert main(["simulate", "handover", "--out", str(raw)]) != 0
    assert "not empty" in capsys.readouterr().err
    assert sorted(p.name for p in raw.iterdir()) == before


def test_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main(["simulate", "handover", "--out", str(tmp_path / "x"), "--scale", "huge"])
    assert e.value.code == 2
    with pytest.raises(SystemExit):
        main(["simulate", "handover", "--out", str(tmp_path / "x"), "--seed", "-3"])
    assert "non-negative integer" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def _short_job(tmp: Path, seed: int) -> Path:
    plan = plan_study(Scale.SMALL, seed)[0]
    plan = dataclasses.replace(plan, instructions=plan.instructions[:1])
    root = tmp / f"seed{seed}-{len(list(tmp.iterdir()))}"
    root.mkdir()
    _run_job(_Job(plan, "pupil", 1, str(root), False, seed, DEFAULT_PARAMS))
    _run_job(_Job(plan, "mocap", -1, str(root), False, seed, DEFAULT_PARAMS))
    return root


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_same_seed_same_bytes_other_seed_differs(tmp_path: Path) -> None:
    a, b, c = _short_job(tmp_path, 5), _short_job(tmp_path, 5), _short_job(tmp_path, 6)
    ta, tb, tc = _tree(a), _tree(b), _tree(c)
    assert ta == tb
    assert len(ta) > 15
    common = set(ta) & set(tc)
    assert sum(ta[k] != tc[k] for k in common) >= len(common) // 2

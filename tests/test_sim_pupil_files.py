"""The simulated Pupil Capture recording and Pupil Player export, read back with independent readers.

Every file is opened with a plain reader (msgpack, numpy, json, csv, OpenCV), never with gazelog,
and compared with the real files in ``/work/shared/samples`` (key sets, headers, line endings).
Tests that need those samples skip when the folder is absent.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterator
from dataclasses import replace
from datetime import datetime
from pathlib import Path
from typing import Any

import cv2
import msgpack
import numpy as np
import numpy.typing as npt
import pytest

from gazelog.errors import InvalidDataError, UsageError
from gazelog.simulate.camera import BODY_TO_OPTICAL, WorldCamera
from gazelog.simulate.player_export import ExportBlink, ExportFixation, write_player_export
from gazelog.simulate.pupil_datums import (
    ENTRANCE_PUPIL_MAGNIFICATION,
    EYE_FOCAL_PX,
    EYE_SPHERE_CENTER_MM,
    EYE_SPHERE_RADIUS_MM,
    eye_camera_rotation,
)
from gazelog.simulate.pupil_files import PupilRecording, write_pupil_recording

SAMPLES = Path(os.environ.get("GAZELOG_SAMPLES", "/work/shared/samples"))
VEDB = SAMPLES / "pupil_recording/vedb_pupil_example_v2.0"
EXPORTS = SAMPLES / "pupil_player_export"
T0 = 10088.188052
DURATION_S = 3.0
BLINK = (T0 + 1.2, T0 + 1.35)


def sample(relative: str) -> Path:
    path = SAMPLES / relative
    if not path.exists():
        pytest.skip(f"real sample {relative} not available")
    return path


def read_pldata(path: Path) -> list[tuple[str, dict[str, Any]]]:
    """Every record of a .pldata file, unpacking ExtType 13 (serialized dicts) like Player does."""

    def ext(code: int, data: bytes) -> Any:
        return msgpack.unpackb(data, raw=False, strict_map_key=False) if code == 13 else msgpack.ExtType(code, data)

    out = []
    with open(path, "rb") as fh:
        for topic, payload in msgpack.Unpacker(fh, raw=False, use_list=False, strict_map_key=False):
            assert isinstance(topic, str)
            assert isinstance(payload, bytes)
            out.append((topic, msgpack.unpackb(payload, raw=False, use_list=False, strict_map_key=False, ext_hook=ext)))
    return out


def key_tree(d: Any) -> Any:
    """The key structure of nested dicts (sets of keys, recursively)."""
    if isinstance(d, dict):
        return {k: key_tree(v) for k, v in d.items()}
    return None


def csv_rows(path: Path) -> list[list[str]]:
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.reader(fh))


def first_line(path: Path) -> str:
    return path.read_bytes().split(b"\n", 1)[0].rstrip(b"\r").decode("utf-8")


def unit(v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return np.asarray(v / np.linalg.norm(v, axis=-1, keepdims=True), dtype=np.float64)


def make_recording() -> PupilRecording:
    """Three seconds of binocular Pupil Core data with a blink and monocular gaze around it."""
    rng = np.random.default_rng(7)
    cam = WorldCamera()
    world_t = T0 + np.arange(0, DURATION_S, 1 / 30) + rng.uniform(0, 2e-3, 90)
    eye_t = (T0 + 0.003 + np.arange(0, DURATION_S, 1 / 200), T0 + 0.0047 + np.arange(0, DURATION_S, 1 / 200))
    dirs, diam, conf = [], [], []
    for e, t in enumerate(eye_t):
        s = t - T0
        yaw, pitch = 0.3 * np.sin(2 * np.pi * 0.5 * s) + (0.02 if e else -0.02), 0.15 * np.cos(2 * np.pi * 0.3 * s)
        dirs.append(unit(np.stack([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), np.sin(pitch)], 1)))
        diam.append(3.5 + 0.5 * np.sin(s))
        c = np.full(len(t), 0.95)
        c[(t > BLINK[0]) & (t < BLINK[1])] = 0.05
        conf.append(c)
    centres = np.array([[32.0, 18.0, -20.0], [-31.0, 17.0, -21.0]])
    base, gaze_t = [], []
    for i0, t in enumerate(eye_t[0]):
        i1 = int(np.argmin(np.abs(eye_t[1] - t)))
        if conf[0][i0] > 0.6 and conf[1][i1] > 0.6:
            base.append((i0, i1))
            gaze_t.append((t + eye_t[1][i1]) / 2)
        else:  # the matcher falls back to monocular gaze for each eye
            base += [(i0, -1), (-1, i1)]
            gaze_t += [t, eye_t[1][i1]]
    b = np.array(base, dtype=np.int64)
    order = np.arange(len(b))
    order[1:-1:4], order[2:-1:4] = order[2:-1:4].copy(), order[1:-1:4].copy()  # Capture's output is not in time order
    b, g_t = b[order], np.asarray(gaze_t)[order]
    dir_opt = np.zeros((len(b), 2, 3))
    for e in (0, 1):
        used = b[:, e] >= 0
        dir_opt[used, e] = dirs[e][b[used, e]] @ BODY_TO_OPTICAL.T
    cyclop = unit(dir_opt.sum(axis=1))
    point = centres.mean(axis=0) + 600.0 * cyclop
    norm = cam.norm_pos(cam.project(point))
    return PupilRecording(
        recording_name="2022_02_02",
        recording_uuid="a6436474-edf0-4185-aac2-6c71fd6422a1",
        start_time_system_s=1643816032.25,
        start_time_synced_s=T0 - 0.01,
        duration_s=DURATION_S,
        software_version="3.5.1",
        system_info="User: lab, Platform: Linux, Machine: rig, Release: 5.15.0, Version: #1 SMP",
        user_info={"name": "P01", "additional_field": "change_me"},
        camera=cam,
        world_t_s=world_t,
        eye_t_s=eye_t,
        eye_dir_head=(dirs[0], dirs[1]),
        pupil_diameter_mm=(diam[0], diam[1]),
        pupil_confidence=(conf[0], conf[1]),
        gaze_t_s=g_t,
        gaze_base=b,
        gaze_norm_pos=norm,
        gaze_point_3d_mm=point,
        eye_centers_3d_mm=centres,
        gaze_normals_3d=dir_opt,
        gaze_confidence=np.where((b >= 0).all(axis=1), 0.95, 0.9),
        notifications=[
            (T0 + 0.2, "recording.started", {"rec_path": "/rec/000", "session_name": "s", "record_eye": False}),
            (T0 + 2.5, "annotation_capture.hotkey", {"label": "x"}),
        ],
        annotations=[(T0 + 2.0, "trial end", 0.5, {}), (T0 + 0.7, "trial start", 0.0, {"trial": 1})],
    )


def frames(rec: PupilRecording, fail_at: int | None = None) -> Iterator[npt.NDArray[np.uint8]]:
    w, h = rec.camera.size
    for i in range(len(rec.world_t_s)):
        if i == fail_at:
            raise RuntimeError("renderer crashed")
        img = np.zeros((h, w, 3), np.uint8)
        cv2.circle(img, (40 + 6 * i, h // 2), 30, (0, 200, 255), -1)
        yield img


@pytest.fixture(scope="module")
def rec() -> PupilRecording:
    return make_recording()


@pytest.fixture(scope="module")
def rec_dir(rec: PupilRecording, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("capture") / "session" / "000"
    write_pupil_recording(folder, rec, frames(rec), rng=np.random.default_rng(3))
    return folder


@pytest.fixture(scope="module")
def export_dir(rec: PupilRecording, rec_dir: Path) -> Path:
    folder = rec_dir / "exports" / "000"
    g = np.asarray(rec.gaze_t_s)
    first = np.flatnonzero((g > T0 + 0.5) & (g < T0 + 0.7) & (rec.gaze_base >= 0).all(axis=1))
    second = np.flatnonzero((g > T0 + 1.6) & (g < T0 + 1.8))
    fixations = [
        ExportFixation(float(g[second].min()), float(np.ptp(g[second]) * 1000), second, 0.9),
        ExportFixation(float(g[first].min()), float(np.ptp(g[first]) * 1000), first, 1.2),
    ]
    blinks = [ExportBlink(BLINK[0], BLINK[1], 0.82)]
    when = datetime(2022, 2, 2, 15, 33, 52)
    write_player_export(folder, rec, fixations=fixations, blinks=blinks, export_datetime=when)
    return folder


# --- recording ------------------------------------------------------------------------------------


def test_recording_file_list(rec_dir: Path) -> None:
    names = {p.name for p in rec_dir.iterdir()} - {"exports"}
    assert names == {
        "info.player.json",
        "user_info.csv",
        "notify.pldata",
        "notify_timestamps.npy",
        "annotation.pldata",
        "annotation_timestamps.npy",
        "pupil.pldata",
        "pupil_timestamps.npy",
        "gaze.pldata",
        "gaze_timestamps.npy",
        "world.mp4",
        "world_timestamps.npy",
        "world.intrinsics",
    }
    assert not [p for p in rec_dir.parent.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("name", ["notify", "annotation", "pupil", "gaze"])
def test_pldata_framing_and_timestamps(rec_dir: Path, name: str) -> None:
    records = read_pldata(rec_dir / f"{name}.pldata")
    raw = (rec_dir / f"{name}_timestamps.npy").read_bytes()
    assert raw[:8] == b"\x93NUMPY\x01\x00"
    ts = np.load(rec_dir / f"{name}_timestamps.npy")
    assert ts.dtype == np.dtype("<f8")
    assert ts.ndim == 1
    assert len(ts) == len(records) > 0
    for (topic, datum), t in zip(records, ts, strict=True):
        assert datum["timestamp"] == t
        if name != "annotation":
            assert datum["topic"] == topic


def test_info_player_json_matches_real_meta_2_3(rec_dir: Path, rec: PupilRecording) -> None:
    text = (rec_dir / "info.player.json").read_text(encoding="utf-8")
    info = json.loads(text)
    assert text == json.dumps(info, indent=4, sort_keys=True)
    assert info["meta_version"] == "2.3"
    assert info["min_player_version"] == "2.0"
    assert info["recording_software_name"] == "Pupil Capture"
    assert info["start_time_synced_s"] == rec.start_time_synced_s
    for real in (
        "pupil_recording/vedb_pupil_example_v1.16/info.player.json.root_at_d2ed1a4_meta2.3",
        "pupil_recording/info_player_json_variants/CC834_capture3.4.0_windows.info.player.json",
    ):
        real_info = json.loads(sample(real).read_text(encoding="utf-8"))
        assert set(info) == set(real_info)
        assert {k: type(v) for k, v in info.items()} == {k: type(v) for k, v in real_info.items()}


def test_user_info_and_intrinsics(rec_dir: Path, rec: PupilRecording) -> None:
    assert (rec_dir / "user_info.csv").read_bytes() == b"key,value\r\nname,P01\r\nadditional_field,change_me\r\n"
    intr = msgpack.unpackb((rec_dir / "world.intrinsics").read_bytes(), raw=False, strict_map_key=False)
    assert intr == rec.camera.pupil_intrinsics()
    real = msgpack.unpackb((sample("pupil_recording/vedb_pupil_example_v2.0") / "world.intrinsics").read_bytes())
    assert set(intr) == {"version", "(640, 480)"}
    assert set(intr["(640, 480)"]) == set(real["(1280, 720)"])


def test_pupil_datum_keys_match_real_pye3d_and_2d(rec_dir: Path) -> None:
    ours = {topic.rsplit(".", 1)[1]: key_tree(d) for topic, d in read_pldata(rec_dir / "pupil.pldata")}
    real = {
        topic.rsplit(".", 1)[1]: key_tree(d) for topic, d in read_pldata(VEDB / "offline_data/offline_pupil.pldata")
    }
    assert set(ours) == set(real) == {"2d", "3d"}
    assert ours == real


def test_pupil_records_arrive_out_of_order(rec_dir: Path, rec: PupilRecording) -> None:
    records = read_pldata(rec_dir / "pupil.pldata")
    ts = np.load(rec_dir / "pupil_timestamps.npy")
    assert np.sum(np.diff(ts) < 0) > 20  # eye0 and eye1 overtake each other, as in real files
    seen: dict[tuple[int, str], list[float]] = {}
    for topic, d in records:
        assert topic == f"pupil.{d['id']}.{topic[-2:]}"
        seen.setdefault((d["id"], topic[-2:]), []).append(d["timestamp"])
    for e in (0, 1):
        for kind in ("2d", "3d"):
            assert sorted(seen[(e, kind)]) == rec.eye_t_s[e].tolist()
    methods = {d["method"] for _, d in records}
    assert methods == {"2d c++", "pye3d 0.3.0 real-time"}


def test_pupil_3d_geometry(rec_dir: Path, rec: PupilRecording) -> None:
    records = [d for t, d in read_pldata(rec_dir / "pupil.pldata") if t.endswith(".3d")]
    for d in records[:: len(records) // 40]:
        e = d["id"]
        i = int(np.searchsorted(rec.eye_t_s[e], d["timestamp"]))
        normal = eye_camera_rotation(e) @ rec.eye_dir_head[e][i]
        assert d["circle_3d"]["normal"] == pytest.approx(tuple(normal), abs=1e-12)
        centre = np.array(EYE_SPHERE_CENTER_MM[e]) + EYE_SPHERE_RADIUS_MM * normal
        assert d["circle_3d"]["center"] == pytest.approx(tuple(centre), abs=1e-9)
        assert d["sphere"] == {"center": EYE_SPHERE_CENTER_MM[e], "radius": 10.392304845413264}
        assert d["diameter_3d"] == pytest.approx(rec.pupil_diameter_mm[e][i])
        assert d["circle_3d"]["radius"] == pytest.approx(d["diameter_3d"] / 2)
        assert d["theta"] == pytest.approx(math.acos(normal[1]))
        assert d["phi"] == pytest.approx(math.atan2(normal[2], normal[0]))
        # The ellipse is the image of the (magnified) pupil circle: fit one to projected rim points.
        a = unit(np.cross(normal, [1.0, 0.0, 0.0]))
        b = np.cross(normal, a)
        ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
        r = d["circle_3d"]["radius"] * ENTRANCE_PUPIL_MAGNIFICATION
        rim = centre + r * (np.cos(ang)[:, None] * a + np.sin(ang)[:, None] * b)
        px = EYE_FOCAL_PX * rim[:, :2] / rim[:, 2:] + 96.0
        (cx, cy), (w, h), angle = cv2.fitEllipse(px.astype(np.float32))
        if w > h:
            w, h, angle = h, w, angle + 90.0
        assert d["ellipse"]["center"] == pytest.approx((cx, cy), abs=1e-2)
        assert d["ellipse"]["axes"] == pytest.approx((w, h), abs=1e-2)
        if h - w > 1.0:
            diff = (d["ellipse"]["angle"] - angle) % 180.0
            assert min(diff, 180.0 - diff) < 0.5
        assert d["diameter"] == d["ellipse"]["axes"][1]
        assert d["location"] == d["ellipse"]["center"]
        assert d["norm_pos"] == pytest.approx((cx / 192, 1 - cy / 192), abs=1e-4)
        assert 0 <= d["norm_pos"][0] <= 1
        assert 0 <= d["norm_pos"][1] <= 1
        assert d["model_confidence"] == 1.0


def test_pupil_2d_follows_3d_and_confidence(rec_dir: Path, rec: PupilRecording) -> None:
    by_key = {(d["id"], d["timestamp"], t[-2:]): d for t, d in read_pldata(rec_dir / "pupil.pldata")}
    for (e, ts, kind), d2 in by_key.items():
        if kind != "2d":
            continue
        d3 = by_key[(e, ts, "3d")]
        i = int(np.searchsorted(rec.eye_t_s[e], ts))
        assert d2["confidence"] == rec.pupil_confidence[e][i]
        assert d3["confidence"] == (
            d2["confidence"] if d2["confidence"] > 0.7 else pytest.approx(0.6 * d2["confidence"])
        )
        tolerance = 2.0 if d2["confidence"] > 0.7 else 15.0
        assert np.allclose(d2["ellipse"]["center"], d3["ellipse"]["center"], atol=tolerance)
        assert np.float32(d2["diameter"]) == d2["diameter"]  # single precision, like the C++ detector
        assert d2["norm_pos"][0] == d2["ellipse"]["center"][0] / 192


def test_gaze_datums(rec_dir: Path, rec: PupilRecording) -> None:
    gaze = read_pldata(rec_dir / "gaze.pldata")
    pupil3d = {(d["id"], d["timestamp"]): d for t, d in read_pldata(rec_dir / "pupil.pldata") if t.endswith(".3d")}
    assert [d["timestamp"] for _, d in gaze] == rec.gaze_t_s.tolist()  # written in Capture's order
    assert np.any(np.diff(np.load(rec_dir / "gaze_timestamps.npy")) < 0)
    real_binocular = {"topic", "eye_centers_3d", "gaze_normals_3d", "gaze_point_3d", "confidence", "timestamp"}
    real_binocular |= {"base_data", "norm_pos"}
    topics = set()
    for g, (topic, d) in enumerate(gaze):
        topics.add(topic)
        used = [e for e in (0, 1) if rec.gaze_base[g, e] >= 0]
        assert [p["id"] for p in d["base_data"]] == used
        for p in d["base_data"]:
            assert p == pupil3d[(p["id"], p["timestamp"])]
        if len(used) == 2:
            assert topic == "gaze.3d.01."
            assert set(d) == real_binocular
            assert d["eye_centers_3d"] == {"0": tuple(rec.eye_centers_3d_mm[0]), "1": tuple(rec.eye_centers_3d_mm[1])}
            assert d["gaze_normals_3d"]["1"] == tuple(rec.gaze_normals_3d[g, 1])
        else:
            assert topic == f"gaze.3d.{used[0]}."
            assert set(d) == real_binocular - {"eye_centers_3d", "gaze_normals_3d"} | {
                "eye_center_3d",
                "gaze_normal_3d",
            }
            assert d["gaze_normal_3d"] == tuple(rec.gaze_normals_3d[g, used[0]])
        assert d["norm_pos"] == tuple(rec.gaze_norm_pos[g])
        assert d["gaze_point_3d"] == tuple(rec.gaze_point_3d_mm[g])
    assert topics == {"gaze.3d.01.", "gaze.3d.0.", "gaze.3d.1."}


def test_notifications_and_annotations(rec_dir: Path, rec: PupilRecording) -> None:
    notes = read_pldata(rec_dir / "notify.pldata")
    subjects = [d["subject"] for _, d in notes]
    assert subjects == [
        "calibration.setup.v2",
        "calibration.result.v2",
        "recording.started",
        "annotation_capture.hotkey",
    ]
    for topic, d in notes:
        assert topic == "notify." + d["subject"]
        assert d["record"] is True
    setup, result = notes[0][1], notes[1][1]
    assert setup["timestamp"] < rec.start_time_synced_s
    assert result["gazer_class_name"] == "Gazer3D"
    assert set(setup["calib_data"]) == {"ref_list", "pupil_list"}
    assert {p["topic"] for p in setup["calib_data"]["pupil_list"]} == {
        "pupil.0.2d",
        "pupil.0.3d",
        "pupil.1.2d",
        "pupil.1.3d",
    }
    assert set(result["params"]) == {"left_model", "right_model", "binocular_model"}
    m0 = np.array(result["params"]["binocular_model"]["eye_camera_to_world_matrix0"])
    assert m0 @ np.array([*EYE_SPHERE_CENTER_MM[0], 1.0]) == pytest.approx([*rec.eye_centers_3d_mm[0], 1.0])
    assert notes[2][1]["rec_path"] == "/rec/000"
    real = read_pldata(VEDB / "notify.pldata") if VEDB.exists() else []
    for _, d in real:
        assert {"subject", "timestamp", "record", "topic"} <= set(d)
    annotations = read_pldata(rec_dir / "annotation.pldata")
    expected = {"topic": "annotation", "label": "trial start", "timestamp": T0 + 0.7, "duration": 0.0, "trial": 1}
    assert annotations[1] == ("annotation", expected)


def test_world_video_decodes(rec_dir: Path, rec: PupilRecording) -> None:
    cap = cv2.VideoCapture(str(rec_dir / "world.mp4"))
    n = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        assert frame.shape == (480, 640, 3)
        n += 1
    cap.release()
    assert n == len(rec.world_t_s)
    assert np.array_equal(np.load(rec_dir / "world_timestamps.npy"), rec.world_t_s)


def test_same_seed_same_bytes(rec: PupilRecording, rec_dir: Path, tmp_path: Path) -> None:
    short = replace(rec, world_t_s=rec.world_t_s[:3])
    write_pupil_recording(tmp_path / "a", short, frames(short), rng=np.random.default_rng(3))
    for name in ("pupil.pldata", "gaze.pldata", "notify.pldata", "pupil_timestamps.npy"):
        assert (tmp_path / "a" / name).read_bytes() == (rec_dir / name).read_bytes()


def test_refuses_a_non_empty_folder(rec: PupilRecording, tmp_path: Path) -> None:
    folder = tmp_path / "000"
    folder.mkdir()
    (folder / "keep.txt").write_text("mine")
    with pytest.raises(UsageError, match="not empty"):
        write_pupil_recording(folder, rec, frames(rec), rng=np.random.default_rng(0))
    assert [p.name for p in folder.iterdir()] == ["keep.txt"]


@pytest.mark.parametrize("pre_existing", [False, True])
def test_nothing_left_after_a_failure(rec: PupilRecording, tmp_path: Path, pre_existing: bool) -> None:
    folder = tmp_path / "000"
    if pre_existing:
        folder.mkdir()
    with pytest.raises(RuntimeError, match="renderer crashed"):
        write_pupil_recording(folder, rec, frames(rec, fail_at=10), rng=np.random.default_rng(0))
    assert [p.name for p in tmp_path.iterdir()] == (["000"] if pre_existing else [])
    if pre_existing:
        assert not any(folder.iterdir())


def test_rejects_inconsistent_arrays(rec: PupilRecording, tmp_path: Path) -> None:
    bad_t = rec.gaze_t_s.copy()
    bad_t[5] += 0.01
    with pytest.raises(InvalidDataError, match=r"gaze_t_s\[5\]"):
        write_pupil_recording(tmp_path / "a", replace(rec, gaze_t_s=bad_t), frames(rec), rng=np.random.default_rng(0))
    too_few = frames(replace(rec, world_t_s=rec.world_t_s[:5]))
    with pytest.raises(InvalidDataError, match="world frames"):
        write_pupil_recording(tmp_path / "b", rec, too_few, rng=np.random.default_rng(0))
    assert list(tmp_path.iterdir()) == []


# --- Player export --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("ours", "real"),
    [
        ("gaze_positions.csv", "seniorcapstone_player3.5.1/gaze_positions.csv"),
        ("pupil_positions.csv", "seniorcapstone_player3.5.1/pupil_positions.csv"),
        ("world_timestamps.csv", "seniorcapstone_player3.5.1/world_timestamps.csv"),
        ("fixations.csv", "jelleve_fixations_negative_ts/fixations.csv"),
        ("export_info.csv", "seniorcapstone_player3.5.1/export_info.csv"),
    ],
)
def test_export_headers_match_real_exports(export_dir: Path, ours: str, real: str) -> None:
    assert first_line(export_dir / ours) == first_line(sample(f"pupil_player_export/{real}"))


def test_export_info(export_dir: Path, rec: PupilRecording) -> None:
    raw = (export_dir / "export_info.csv").read_bytes()
    assert raw.count(b"\r\n") == raw.count(b"\n") == 8  # csv's CRLF, untouched by text mode on Linux
    ours = dict(r for r in csv.reader(io.StringIO(raw.decode())) if r)
    real_text = sample("pupil_player_export/pratheepkumar_player3.5.7/export_info.csv").read_text()
    real = dict(r for r in csv.reader(io.StringIO(real_text)) if r)
    assert set(ours) == set(real)
    assert ours["Player Software Version"] == "3.5.1"
    assert ours["Export Date"] == "02.02.2022"
    assert ours["Export Time"] == "15:33:52"
    assert ours["Frame Index Range:"] == "0 - 89"
    span = rec.world_t_s[-1] - rec.world_t_s[0]
    assert ours["Relative Time Range"] == f"00:00.000 - 00:{span:06.3f}"
    assert ours["Absolute Time Range"] == f"{rec.world_t_s[0]} - {rec.world_t_s[-1]}"


def test_export_pupil_positions(export_dir: Path, rec_dir: Path, rec: PupilRecording) -> None:
    rows = csv_rows(export_dir / "pupil_positions.csv")
    header, body = rows[0], rows[1:]
    assert (export_dir / "pupil_positions.csv").read_bytes().count(b"\r\n") == len(rows)
    in_window = sum(int(np.sum((t >= rec.world_t_s[0]) & (t < rec.world_t_s[-1]))) for t in rec.eye_t_s)
    assert len(body) == 2 * in_window
    ts = [float(r[0]) for r in body]
    assert ts == sorted(ts)
    col = {name: i for i, name in enumerate(header)}
    for r in body[:50]:
        assert r[0] == str(float(r[0]))
        assert int(r[col["world_index"]]) == int(np.argmin(np.abs(rec.world_t_s - float(r[0]))))
        if r[col["method"]] == "2d c++":
            assert all(v == "" for v in r[col["diameter_3d"] :])
        else:
            assert r[col["method"]] == "pye3d 0.3.0 real-time"
            assert r[col["model_id"]] == ""
            assert r[col["sphere_radius"]] == "10.392304845413264"
    real = csv_rows(sample("pupil_player_export/seniorcapstone_player3.5.1/pupil_positions.csv"))
    for ours_row, real_row in ((body[0], real[1]), (body[1], real[2])):
        kinds = {ours_row[col["method"]][:3], real_row[col["method"]][:3]}
        if len(kinds) == 1:  # same method: the same cells are empty
            assert [v == "" for v in ours_row] == [v == "" for v in real_row]


def test_export_gaze_positions(export_dir: Path, rec: PupilRecording) -> None:
    rows = csv_rows(export_dir / "gaze_positions.csv")
    col = {name: i for i, name in enumerate(rows[0])}
    ts = [float(r[0]) for r in rows[1:]]
    assert ts == sorted(ts)
    assert len(ts) == int(np.sum((rec.gaze_t_s >= rec.world_t_s[0]) & (rec.gaze_t_s < rec.world_t_s[-1])))
    kinds = set()
    for r in rows[1:]:
        parts = r[col["base_data"]].split(" ")
        eyes = [int(p.rsplit("-", 1)[1]) for p in parts]
        kinds.add(tuple(eyes))
        for p in parts:
            t, e = p.rsplit("-", 1)
            assert float(t) in set(rec.eye_t_s[int(e)].tolist())
        for e in (0, 1):
            cells = r[col[f"eye_center{e}_3d_x"] : col[f"gaze_normal{e}_z"] + 1]
            assert all(cells) if e in eyes else not any(cells)
    assert kinds == {(0, 1), (0,), (1,)}
    real = csv_rows(sample("pupil_player_export/seniorcapstone_player3.5.1/gaze_positions.csv"))
    mono0 = next(r for r in rows[1:] if r[col["base_data"]].endswith("-0") and " " not in r[col["base_data"]])
    assert [v == "" for v in mono0] == [v == "" for v in real[1]]


def test_export_world_timestamps(export_dir: Path, rec: PupilRecording) -> None:
    lines = (export_dir / "world_timestamps.csv").read_text().splitlines()
    assert lines[0] == "# timestamps [seconds],pts"
    assert lines[1] == f"{rec.world_t_s[0]:f},0"
    t, pts = lines[2].split(",")
    assert t == f"{rec.world_t_s[1]:f}"
    assert int(pts) == int((rec.world_t_s[1] - rec.world_t_s[0]) * 65535)
    assert np.array_equal(np.load(export_dir / "world_timestamps.npy"), rec.world_t_s)


def test_export_annotations(export_dir: Path) -> None:
    rows = csv_rows(export_dir / "annotations.csv")
    real = csv_rows(sample("pupil_player_export/jimzhang_player3.3.0/annotations.csv"))
    assert rows[0] == [*real[0], "trial"]
    assert rows[1] == ["21", str(T0 + 0.7), "trial start", "0.0", "1"]
    assert rows[2][2:] == ["trial end", "0.5", ""]


def test_export_fixations(export_dir: Path, rec: PupilRecording) -> None:
    rows = csv_rows(export_dir / "fixations.csv")
    col = {name: i for i, name in enumerate(rows[0])}
    assert [r[0] for r in rows[1:]] == ["0", "1"]
    first = rows[1]
    assert first[col["method"]] == "3d gaze"
    base = [float(x) for x in first[col["base_data"]].split(" ")]
    assert base == sorted(base)
    assert float(first[col["start_timestamp"]]) == base[0]
    assert first[col["dispersion"]] == "1.2"
    assert int(first[col["start_frame_index"]]) <= int(first[col["end_frame_index"]])
    report = csv_rows(export_dir / "fixation_report.csv")
    assert report == [
        ["fixation classifier", "Dispersion_Duration"],
        ["max_dispersion", "1.500 deg"],
        ["min_duration", "80 ms"],
        ["max_duration", "220 ms"],
        [],
        ["fixation_count", "2"],
    ]


def test_export_blinks(export_dir: Path) -> None:
    rows = csv_rows(export_dir / "blinks.csv")
    header = "id,start_timestamp,duration,end_timestamp,start_frame_index,index,end_frame_index,confidence,"
    assert rows[0] == (header + "filter_response,base_data").split(",")  # source-formats.md 2.6
    (blink,) = rows[1:]
    assert blink[0] == "1"
    assert float(blink[2]) == pytest.approx(BLINK[1] - BLINK[0])
    response = [float(x) for x in blink[8].split(" ")]
    base = [float(x) for x in blink[9].split(" ")]
    assert len(response) == len(base) > 10
    assert all(BLINK[0] <= t < BLINK[1] for t in base)
    assert max(response) > 0.5  # the confidence drop at onset
    assert csv_rows(export_dir / "blink_detection_report.csv") == [
        ["key", "value"],
        ["history_length", "0.2"],
        ["onset_confidence_threshold", "0.5"],
        ["offset_confidence_threshold", "0.5"],
        ["blinks_exported", "1"],
    ]


def test_export_field_info_describes_the_files(export_dir: Path) -> None:
    # Player's own text is LGPL documentation, not data: the simulator writes its own description.
    text = (export_dir / "pupil_gaze_positions_info.txt").read_text()
    for name in ("pupil_positions.csv", "gaze_positions.csv", "fixations.csv", "blinks.csv", "annotations.csv"):
        assert name in text
        assert (export_dir / name).is_file()


def test_export_needs_the_recording(rec: PupilRecording, tmp_path: Path) -> None:
    with pytest.raises(UsageError, match=r"pupil\.pldata"):
        write_player_export(tmp_path / "exports" / "000", rec, fixations=[], blinks=[], export_datetime=datetime.now())


def test_monocular_headset(rec: PupilRecording, tmp_path: Path) -> None:
    """A single-eye headset (eye1 has no frames), like the monocular real export."""
    keep = rec.gaze_base[:, 0] >= 0
    idx0 = rec.gaze_base[keep, 0]
    empty = np.zeros((0,))
    mono = replace(
        rec,
        eye_t_s=(rec.eye_t_s[0], empty),
        eye_dir_head=(rec.eye_dir_head[0], np.zeros((0, 3))),
        pupil_diameter_mm=(rec.pupil_diameter_mm[0], empty),
        pupil_confidence=(rec.pupil_confidence[0], empty),
        gaze_t_s=rec.eye_t_s[0][idx0],
        gaze_base=np.stack([idx0, np.full(len(idx0), -1)], axis=1),
        gaze_norm_pos=rec.gaze_norm_pos[keep],
        gaze_point_3d_mm=rec.gaze_point_3d_mm[keep],
        gaze_normals_3d=rec.gaze_normals_3d[keep],
        gaze_confidence=rec.gaze_confidence[keep],
    )
    folder = tmp_path / "000"
    write_pupil_recording(folder, mono, frames(mono), rng=np.random.default_rng(5))
    assert {t for t, _ in read_pldata(folder / "gaze.pldata")} == {"gaze.3d.0."}
    assert {t for t, _ in read_pldata(folder / "pupil.pldata")} == {"pupil.0.2d", "pupil.0.3d"}
    params = read_pldata(folder / "notify.pldata")[1][1]["params"]
    assert params["binocular_model"] == {}
    assert params["left_model"] == {}
    assert set(params["right_model"]) == {"eye_camera_to_world_matrix", "gaze_distance"}
    write_player_export(folder / "exports" / "000", mono, fixations=[], blinks=[], export_datetime=datetime(2022, 1, 1))
    rows = csv_rows(folder / "exports" / "000" / "gaze_positions.csv")
    real = csv_rows(sample("pupil_player_export/seniorcapstone_player3.5.1/gaze_positions.csv"))
    assert [[v == "" for v in r] for r in rows[1:4]] == [[v == "" for v in r] for r in real[1:4]]

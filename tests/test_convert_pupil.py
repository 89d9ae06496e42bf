"""The Pupil Capture recording converter: meta files, ``.pldata``, segments and bad input.

Real samples (vedb, info.player.json variants) are read in place from the shared samples folder;
synthetic recordings with known values (and damaged copies) are written to ``tmp_path``.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from decimal import Decimal
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pandas as pd
import pytest

from gazelog.converters.pupil import read_pupil_recording
from gazelog.converters.pupil_info import (
    read_intrinsics,
    read_key_value_csv,
    read_recording_info,
    recording_anchor,
    seconds_to_ns_exact,
)
from gazelog.converters.pupil_pldata import read_pldata, read_world_timestamps, timestamps_to_ns
from gazelog.converters.source import Problems
from gazelog.errors import SourceFormatError, UnsupportedFormatError
from gazelog.formats.kinds import KINDS, StreamKind
from gazelog.simulate.pupil_files import pack_record

VEDB = "pupil_recording/vedb_pupil_example_v2.0"
GAZE_MAPPING = "offline_data/gaze-mappings/2D_Gaze_Mapper-267ccef3-0420-4ac5-9eda-4a916152c64f.pldata"
INFO_VARIANTS = [
    "vedb_pupil_example_v2.0/info.player.json",
    "vedb_pupil_example_v1.16/info.player.json",
    "vedb_pupil_example_v1.16/info.player.json.root_at_d2ed1a4_meta2.3",
    "info_player_json_variants/pupil-labs_test_fixture_meta2.1_minimal.info.player.json",
    "info_player_json_variants/CC834_capture3.4.0_windows.info.player.json",
    "info_player_json_variants/xmarshall39_capture3.0.7_windows_pathlike_name.info.player.json",
]
INTRINSICS = {
    "version": 1,
    "(640, 480)": {
        "camera_matrix": [[410.0, 0.0, 322.4], [0.0, 409.0, 238.1], [0.0, 0.0, 1.0]],
        "dist_coefs": [[-0.29, 0.092, 0.0004, -0.0003, -0.012]],
        "resolution": [640, 480],
        "cam_type": "radial",
    },
}


def identity(topic: str, d: dict[str, Any]) -> dict[str, Any]:
    return d


# -- synthetic recordings -------------------------------------------------------------------------------
def write_pldata(path: Path, datums: Sequence[dict[str, Any]], *, timestamps: bool = True) -> None:
    path.write_bytes(b"".join(pack_record(d["topic"], d) for d in datums))
    if timestamps:
        np.save(path.with_name(f"{path.stem}_timestamps.npy"), np.array([d["timestamp"] for d in datums]))


def pupil_datum(eye: int, t: float, *, is_3d: bool) -> dict[str, Any]:
    d: dict[str, Any] = {
        "id": eye,
        "topic": f"pupil.{eye}.{'3d' if is_3d else '2d'}",
        "method": "pye3d 0.3.0 real-time" if is_3d else "2d c++",
        "norm_pos": (0.51, 0.49) if is_3d else (0.5, 0.5 + eye / 10),
        "diameter": 41.0 if is_3d else 40.0,
        "confidence": 0.7 if is_3d else 0.9,
        "timestamp": t,
    }
    if is_3d:
        d.update(diameter_3d=4.0, model_confidence=0.8, theta=1.5, phi=-1.6, circle_3d={"normal": (0.0, 0.6, -0.8)})
    return d


def gaze_datum(t: float, k: int) -> dict[str, Any]:
    return {
        "topic": "gaze.3d.01.",
        "norm_pos": (0.25 + k * 1e-3, 0.75),
        "confidence": 0.95,
        "timestamp": t,
        "gaze_point_3d": (10.0, -20.0, 500.0),
        "eye_centers_3d": {"0": (30.0, 15.0, -20.0), "1": (-30.0, 15.0, -20.0)},
        "gaze_normals_3d": {"0": (0.0, 0.0, 1.0), "1": (0.6, 0.0, 0.8)},
        "base_data": [pupil_datum(0, t, is_3d=True), pupil_datum(1, t, is_3d=True)],
    }


def make_recording(
    folder: Path,
    segments: Sequence[float] = (1000.0,),
    *,
    seconds: float = 1.0,
    gaze_segments: Sequence[float] | None = None,
) -> Path:
    """A Capture-like recording: 30 Hz world, 60 Hz gaze, 120 Hz 2d+3d pupil per eye, arrival order.

    Each start in ``segments`` begins a clock segment (later starts below earlier ones = resets).
    """
    folder.mkdir(parents=True, exist_ok=True)
    info = {
        "duration_s": seconds * len(segments),
        "meta_version": "2.3",
        "recording_software_name": "Pupil Capture",
        "recording_software_version": "3.5.1",
        "recording_uuid": "86ad69bd-bf65-4c31-8951-a049a1f98637",
        "start_time_synced_s": segments[0],
        "start_time_system_s": 1_700_000_000.25,
    }
    (folder / "info.player.json").write_text(json.dumps(info, indent=4), encoding="utf-8")
    world = np.concatenate([s + np.arange(round(seconds * 30)) / 30 for s in segments])
    np.save(folder / "world_timestamps.npy", world)
    (folder / "world.mp4").write_bytes(b"not decoded by the converter")
    (folder / "world.intrinsics").write_bytes(msgpack.packb(INTRINSICS, use_bin_type=True))
    gaze: list[dict[str, Any]] = []
    for s in gaze_segments or segments:
        t = s + np.arange(round(seconds * 60)) / 60 + 0.004
        for k, tk in enumerate(t.tolist()):
            gaze.append(gaze_datum(tk, k))
    # Interleaved arrival: swap neighbours so the file steps back a little, as Capture's does.
    for i in range(1, len(gaze) - 1, 7):
        gaze[i], gaze[i + 1] = gaze[i + 1], gaze[i]
    write_pldata(folder / "gaze.pldata", gaze)
    pupil: list[dict[str, Any]] = []
    for s in segments:
        for k in range(round(seconds * 120)):
            for eye, lag in ((1, 0.0), (0, 0.003)):
                t_eye = s + k / 120 + lag
                pupil += [pupil_datum(eye, t_eye, is_3d=False), pupil_datum(eye, t_eye, is_3d=True)]
    write_pldata(folder / "pupil.pldata", pupil)
    notes = [
        {"topic": "annotation", "label": f"mark{i}", "timestamp": s + 0.5, "duration": 0.25, "trial": i}
        for i, s in enumerate(segments)
    ]
    write_pldata(folder / "annotation.pldata", notes)
    subject = {"topic": "notify.recording.started", "subject": "recording.started", "timestamp": segments[0]}
    write_pldata(folder / "notify.pldata", [subject])
    return folder


@pytest.fixture
def rec(tmp_path: Path) -> Path:
    return make_recording(tmp_path / "rec")


def copy_sample(samples: Path, tmp_path: Path, names: Sequence[str]) -> Path:
    out = tmp_path / "copy"
    for name in names:
        dst = out / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(samples / VEDB / name, dst)
    return out


# -- time -------------------------------------------------------------------------------------------
def test_seconds_to_ns_is_exact() -> None:
    t = np.array([2294.778476, -323801.602459, 63955.430396168, 0.0])
    assert timestamps_to_ns(t).tolist() == [2294778476000, -323801602459000, 63955430396168, 0]
    big = 1778490000.0029056
    exact = int((Decimal(big) * 10**9).to_integral_value())
    assert int(timestamps_to_ns(np.array([big]))[0]) == exact
    assert seconds_to_ns_exact(big) == 1778490000002905600  # the decimal text in info.player.json
    assert seconds_to_ns_exact(-0.5) == -500_000_000


# -- info files -----------------------------------------------------------------------------------------
def test_vedb_info_player_json_and_anchor(samples: Path) -> None:
    info = read_recording_info(samples / VEDB)
    assert (info.meta_version, info.software, info.software_version) == ("2.3", "Pupil Capture", "1.16.95")
    assert info.recording_name == "2019_10_10"
    assert info.uuid == "e5059604-26f1-42ed-8e35-354198b56021"
    assert info.duration_s == pytest.approx(21.111775958999715)
    assert info.extra["system_info"] == "User: test_user, Platform: Linux"
    anchor = recording_anchor(info, "p1/pupil")
    assert anchor is not None
    assert (anchor.device_ns, anchor.unix_ns) == (2294807856069, 1570725800220913000)
    assert (anchor.uncertainty_ns, anchor.source, anchor.clock) == (5_000_000, "Pupil start_time_system_s", "p1/pupil")


@pytest.mark.parametrize("variant", INFO_VARIANTS)
def test_every_info_player_json_variant(samples: Path, tmp_path: Path, variant: str) -> None:
    src = samples / "pupil_recording" / variant
    raw = json.loads(src.read_text(encoding="utf-8"))
    shutil.copy(src, tmp_path / "info.player.json")
    info = read_recording_info(tmp_path)
    assert info.meta_version == raw["meta_version"]
    assert info.start_time_synced_s == raw["start_time_synced_s"]
    assert info.start_time_system_s == raw["start_time_system_s"]
    assert info.software_version == raw["recording_software_version"]
    assert info.uuid == raw.get("recording_uuid")
    assert info.recording_name == raw.get("recording_name", "")
    assert recording_anchor(info, "c") is not None


def test_info_variant_details(samples: Path, tmp_path: Path) -> None:
    base = samples / "pupil_recording/info_player_json_variants"
    shutil.copy(base / INFO_VARIANTS[3].split("/")[1], tmp_path / "info.player.json")
    minimal = read_recording_info(tmp_path)
    assert (minimal.uuid, minimal.recording_name, minimal.meta_version) == (None, "", "2.1")
    assert "min_player_version" not in minimal.extra
    shutil.copy(base / INFO_VARIANTS[5].split("/")[1], tmp_path / "info.player.json")  # CRLF, Windows path
    named = read_recording_info(tmp_path)
    assert named.recording_name.startswith("C:\\Users\\monst\\Downloads\\")
    assert named.recording_name.endswith("GaiaTest3_2021-10-15-16-38-26_FlightData")


def test_old_style_info_csv_with_todo_values(samples: Path, tmp_path: Path) -> None:
    shutil.copy(samples / VEDB / "info.csv", tmp_path / "info.csv")
    info = read_recording_info(tmp_path)
    assert info.extra["meta_file"] == "info.csv"
    assert (info.start_time_system_s, info.start_time_synced_s) == (1570725800.220913, 2294.807856069)
    assert (info.duration_s, info.meta_version, info.software_version) == (21.0, "1.16", "1.16.95")
    assert info.extra["Start Time"] == "TODO"
    assert info.extra["System Info"] == "User: test_user, Platform: Linux"
    # A TODO start time means no anchor, not an error.
    text = (samples / VEDB / "info.csv").read_text().replace("2294.807856069", "TODO")
    (tmp_path / "info.csv").write_text(text)
    todo = read_recording_info(tmp_path)
    assert todo.start_time_synced_s is None
    assert recording_anchor(todo, "c") is None


def test_user_info(samples: Path) -> None:
    kv = read_key_value_csv(samples / VEDB / "user_info.csv")
    assert kv["name"] == "TEST"
    assert kv["height"] == "180"
    assert len(kv) == 8


@pytest.mark.parametrize(
    ("text", "error", "where"),
    [
        ('{"meta_version": "3.0"}', UnsupportedFormatError, "meta_version 3.0"),
        ('{"meta_version": "1.16"}', UnsupportedFormatError, "meta_version 1.16"),
        ('{"meta_version": "two"}', SourceFormatError, "key 'meta_version'"),
        ("{}", SourceFormatError, "key 'meta_version'"),
        ('{\n  "meta_version": "2.3",\n  "duration_s": 1.0,,\n}', SourceFormatError, "line 3 column"),
        ("[1, 2]", SourceFormatError, "top level"),
        ('{"meta_version": "2.3", "start_time_synced_s": "12.5"}', SourceFormatError, "start_time_synced_s"),
    ],
)
def test_bad_info_player_json(tmp_path: Path, text: str, error: type[Exception], where: str) -> None:
    (tmp_path / "info.player.json").write_text(text)
    with pytest.raises(error, match=where) as exc:
        read_recording_info(tmp_path)
    assert "info.player.json" in str(exc.value)


def test_missing_or_old_meta_files(tmp_path: Path) -> None:
    with pytest.raises(SourceFormatError, match=r"no info.player.json or info.csv"):
        read_recording_info(tmp_path)
    (tmp_path / "pupil_data").write_bytes(b"\x80\x02}q\x00.")
    with pytest.raises(UnsupportedFormatError, match=r"pre-1.8"):
        read_recording_info(tmp_path)
    (tmp_path / "info.csv").write_text("key,value\nRecording Name,a,b\n")
    with pytest.raises(SourceFormatError, match="line 2: found 3 fields"):
        read_recording_info(tmp_path)


def test_intrinsics(samples: Path, tmp_path: Path) -> None:
    world = read_intrinsics(samples / VEDB / "world.intrinsics")
    assert world is not None
    assert (world.width_px, world.height_px, world.distortion_model) == (1280, 720, "equidistant")
    assert world.camera_matrix[0][0] == 826.1521272145403
    assert world.distortion == (-0.14119955505495468, 0.024919584525371758, -0.21233916934283625, 0.22636274811293397)
    eye = samples / VEDB / "eye0.intrinsics"
    assert read_intrinsics(eye) is None  # four resolutions, none asked for
    small = read_intrinsics(eye, (192, 192))
    assert small is not None
    assert small.distortion_model == "plumb_bob"
    assert small.camera_matrix[1][1] == 283.561467
    assert small.distortion == (0.0,) * 5
    assert read_intrinsics(eye, (999, 999)) is None
    assert read_intrinsics(tmp_path / "absent.intrinsics") is None
    bad = tmp_path / "bad.intrinsics"
    bad.write_bytes(b"\xc1\xc1")
    with pytest.raises(SourceFormatError, match=r"bad.intrinsics"):
        read_intrinsics(bad)
    bad.write_bytes(msgpack.packb({"version": 2}))
    with pytest.raises(UnsupportedFormatError, match="version 2"):
        read_intrinsics(bad)
    bad.write_bytes(b"\x80\x04\x95")
    with pytest.raises(UnsupportedFormatError, match="pickled"):
        read_intrinsics(bad)


# -- pldata --------------------------------------------------------------------------------------------------
def test_vedb_pupil_pldata_first_datum(samples: Path) -> None:
    path = samples / VEDB / "pupil.pldata"
    pl = read_pldata(path, identity, Problems(path))
    assert pl.total == len(pl.rows) == 300
    assert pl.timestamps_file
    assert set(pl.topics) == {"pupil.0", "pupil.1"}
    first = pl.rows[0]
    assert (first["topic"], first["method"], first["id"]) == ("pupil.1", "3d c++", 1)
    assert first["timestamp"] == pl.t_s[0] == 2294.775657
    assert first["confidence"] == 0.9373521388714652
    assert (np.diff(pl.t_s) < 0).sum() == 11  # eye0 and eye1 interleaved


def test_ext_type_13_base_data(samples: Path) -> None:
    path = samples / VEDB / GAZE_MAPPING
    pl = read_pldata(path, identity, Problems(path))
    assert set(pl.topics) == {"gaze"}
    assert pl.rows[0]["topic"] == "gaze.2d.01."
    base = pl.rows[0]["base_data"]
    assert isinstance(base[0], dict)
    assert (base[0]["topic"], base[0]["timestamp"]) == ("pupil.0.2d", 2294.867235)


def _corrupt(path: Path, index: int, record: bytes) -> None:
    with open(path, "rb") as fh:
        records = list(msgpack.Unpacker(fh, use_list=False))
    records[index] = msgpack.unpackb(record, use_list=False)
    path.write_bytes(b"".join(msgpack.packb(r, use_bin_type=True) for r in records))


@pytest.mark.parametrize(
    ("record", "found"),
    [
        (msgpack.packb(("pupil.0", b"x", 3)), "tuple of 3 items"),
        (msgpack.packb(("pupil.0", msgpack.packb([1, 2]))), "payload tuple"),
        (msgpack.packb(("pupil.0", msgpack.packb({"topic": "pupil.0", "norm_pos": [0, 0]}))), "timestamp None"),
        (msgpack.packb(("pupil.0", b"\xc1")), "undecodable payload"),
    ],
)
def test_corrupt_record(samples: Path, tmp_path: Path, record: bytes, found: str) -> None:
    folder = copy_sample(samples, tmp_path, ["pupil.pldata", "pupil_timestamps.npy"])
    path = folder / "pupil.pldata"
    _corrupt(path, 7, record)
    with pytest.raises(SourceFormatError, match=f"record 7: found {found}") as exc:
        read_pldata(path, identity, Problems(path))
    assert exc.value.path == path
    problems = Problems(path, lenient=True)
    pl = read_pldata(path, identity, problems)
    assert (problems.skipped, len(pl.rows)) == (1, 299)
    assert 7 not in pl.record.tolist()
    assert pl.t_s[7] == np.load(folder / "pupil_timestamps.npy")[8]


def test_truncated_pldata(samples: Path, tmp_path: Path) -> None:
    folder = copy_sample(samples, tmp_path, ["pupil.pldata", "pupil_timestamps.npy"])
    path = folder / "pupil.pldata"
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(SourceFormatError, match=r"record 299 \(byte \d+\): found \d+ bytes of an incomplete"):
        read_pldata(path, identity, Problems(path))
    problems = Problems(path, lenient=True)
    pl = read_pldata(path, identity, problems)
    assert (problems.skipped, len(pl.rows), pl.total) == (1, 299, 299)
    # Garbage bytes in the middle end the reading there.
    raw = (samples / VEDB / "pupil.pldata").read_bytes()
    path.write_bytes(raw[:5000] + b"\xc1" + raw[5000:])
    with pytest.raises(SourceFormatError, match="record"):
        read_pldata(path, identity, Problems(path))


def test_timestamps_file_count_and_fallback(samples: Path, tmp_path: Path) -> None:
    folder = copy_sample(samples, tmp_path, ["pupil.pldata", "pupil_timestamps.npy"])
    path = folder / "pupil.pldata"
    stamps = np.load(folder / "pupil_timestamps.npy")
    np.save(folder / "pupil_timestamps.npy", stamps[:250])
    with pytest.raises(SourceFormatError, match="record count: found 300 records, expected 250"):
        read_pldata(path, identity, Problems(path))
    problems = Problems(path, lenient=True)
    pl = read_pldata(path, identity, problems)
    assert problems.skipped == 1
    assert len(pl.rows) == 300
    assert pl.t_s[260] == pl.rows[260]["timestamp"]  # beyond the file: the datum's own timestamp
    (folder / "pupil_timestamps.npy").unlink()
    pl = read_pldata(path, identity, Problems(path))
    assert not pl.timestamps_file
    np.testing.assert_array_equal(pl.t_s, stamps)
    (folder / "pupil_timestamps.npy").write_bytes(b"garbage")
    with pytest.raises(SourceFormatError, match=r"pupil_timestamps.npy: NPY header"):
        read_pldata(path, identity, Problems(path))


# -- world timestamps -------------------------------------------------------------------------------------
@pytest.mark.parametrize(("value", "what"), [(1000.3, "the same timestamp"), (1000.25, "a step back of 50.000 ms")])
def test_world_timestamps_bad_frames(tmp_path: Path, value: float, what: str) -> None:
    t = 1000.0 + np.arange(10) / 10
    t[4] = value
    path = tmp_path / "world_timestamps.npy"
    np.save(path, t)
    with pytest.raises(SourceFormatError, match=f"index 4: found {what}") as exc:
        read_world_timestamps(path, Problems(path), tmp_path / "world.mp4")
    assert exc.value.path == path
    problems = Problems(path, lenient=True)
    frames = read_world_timestamps(path, problems, tmp_path / "world.mp4")
    assert problems.skipped == 1
    assert frames.frame_index.tolist() == [0, 1, 2, 3, 5, 6, 7, 8, 9]


def test_world_timestamps_reset(tmp_path: Path) -> None:
    path = tmp_path / "world_timestamps.npy"
    np.save(path, np.array([74700.0, 74700.5, 74701.0, 34.0, 34.5]))
    frames = read_world_timestamps(path, Problems(path), tmp_path / "world.mp4")
    assert frames.segment.tolist() == [0, 0, 0, 1, 1]
    assert frames.t_ns[3] == 34 * 10**9


# -- whole recordings -------------------------------------------------------------------------------------
def test_vedb_recording(samples: Path) -> None:
    with pytest.raises(SourceFormatError, match=r"world.mp4.*--video none"):
        read_pupil_recording(samples / VEDB, participant="p1")
    rec = read_pupil_recording(samples / VEDB, participant="p1", require_video=False)
    assert rec.kind == "pupil"
    assert rec.clocks[0].clock_id == "p1/pupil"
    assert rec.clocks[0].segments == 1
    ids = [s.stream_id for s in rec.streams]
    assert ids == ["p1/gaze", "p1/pupil0", "p1/pupil1", "p1/notifications"]
    p0 = rec.stream("p1/pupil0")
    assert (p0.count, rec.stream("p1/pupil1").count) == (150, 150)
    assert p0.frame_id == "p1/eye0_camera"
    assert p0.rate_hz == 124.0
    assert np.all(np.diff(p0.t_device_ns) > 0)
    first = {k: v[0] for k, v in p0.columns.items()}
    assert p0.t_device_ns[0] == 2294778476000
    assert first["confidence"] == 0.9411554859078057
    assert first["diameter_px"] == pytest.approx(43.708, abs=1e-3)
    assert first["norm_x"] == pytest.approx(0.49894, abs=1e-5)
    assert first["diameter_3d_mm"] == pytest.approx(5.8637, 1e-4)
    assert first["theta_rad"] == pytest.approx(1.99349, abs=1e-5)
    assert first["circle_normal_z"] == pytest.approx(-0.9113, 1e-4)
    assert tuple(p0.columns) == KINDS[StreamKind.PUPIL].column_names
    gaze = rec.stream("p1/gaze")
    assert tuple(gaze.columns) == KINDS[StreamKind.GAZE].column_names
    assert gaze.count == 300
    assert gaze.rate_hz == 248.0
    assert gaze.columns["eyes"][0] == 3
    assert np.isnan(gaze.columns["point_x_m"]).all()  # 2-D mapping: no 3-D gaze
    assert rec.metadata["gaze_source"] == GAZE_MAPPING
    assert any("offline mapping" in w for w in rec.warnings)
    assert rec.metadata["ignored_files"] == ["odometry.pldata", "offline_data/offline_pupil.pldata"]
    assert rec.metadata["user_info"]["name"] == "TEST"
    assert rec.metadata["software_version"] == "1.16.95"
    note = rec.stream("p1/notifications")
    assert note.columns["label"] == ["calibration.successful"]
    assert json.loads(note.columns["payload_json"][0]) == {"method": "binocular 3d model", "record": True}
    (video,) = rec.videos
    assert not video.path.exists()
    assert (video.width_px, video.height_px) == (1280, 720)
    assert len(video.t_device_ns) == 504
    assert video.rate_hz == 30.0
    assert video.t_device_ns[0] == 2294825315000
    assert video.intrinsics is not None
    assert video.intrinsics.distortion_model == "equidistant"
    assert [a.name for a in rec.attachments] == ["p1/world.intrinsics.json"]
    assert json.loads(rec.attachments[0].data)["width_px"] == 1280
    assert rec.anchors[0].unix_ns - rec.anchors[0].device_ns == 1570723505413056931
    assert any("world.mp4: missing" in w for w in rec.warnings)


def test_vedb_offline_pupil_blocks(samples: Path, tmp_path: Path) -> None:
    names = ["info.player.json", "offline_data/offline_pupil.pldata", "offline_data/offline_pupil_timestamps.npy"]
    rec = read_pupil_recording(copy_sample(samples, tmp_path, names), participant="p2", require_video=False)
    assert rec.metadata["pupil_source"] == "offline_data/offline_pupil.pldata"
    assert rec.videos == ()
    assert any("world.mp4" in w for w in rec.warnings)
    for eye in (0, 1):
        s = rec.stream(f"p2/pupil{eye}")
        assert s.count == 75
        assert np.all(np.diff(s.t_device_ns) > 0)
        assert s.metadata["datums_2d"] == s.metadata["datums_3d"] == 75
        assert not np.isnan(s.columns["diameter_3d_mm"]).any()
    s1 = rec.stream("p2/pupil1")
    # The 2d datum's own values win over the 3d datum's for the 2-D columns.
    assert s1.t_device_ns[0] == 2294864416000
    assert s1.columns["diameter_px"][0] == 49.462120056152344


def test_simulated_recording_matches_truth(sim_handover: Path) -> None:
    folder = sim_handover / "sessions/pair1_rep1/pupil/p1/000"
    truth = sim_handover / "truth/pair1_rep1"
    rec = read_pupil_recording(folder, participant="p1")
    assert rec.skipped == 0
    assert rec.warnings == ()
    gaze = rec.stream("p1/gaze")
    true_gaze = pd.read_parquet(truth / "p1_gaze.parquet")
    assert gaze.count == len(true_gaze)
    np.testing.assert_array_equal(gaze.t_device_ns, np.sort(timestamps_to_ns(true_gaze["pupil_timestamp_s"])))
    export = pd.read_csv(folder / "exports/000/gaze_positions.csv")
    pos = np.searchsorted(gaze.t_device_ns, timestamps_to_ns(export["gaze_timestamp"].to_numpy()))
    np.testing.assert_array_equal(gaze.columns["norm_x"][pos], export["norm_pos_x"])
    np.testing.assert_allclose(gaze.columns["point_z_m"][pos], export["gaze_point_3d_z"] / 1000, rtol=1e-15)
    np.testing.assert_allclose(gaze.columns["eye1_normal_y"][pos], export["gaze_normal1_y"].fillna(np.nan))
    assert gaze.rate_hz == 60.0
    assert set(np.unique(gaze.columns["eyes"])) == {1, 2, 3}
    world = pd.read_parquet(truth / "p1_world.parquet")
    (video,) = rec.videos
    np.testing.assert_array_equal(video.frame_index, world["frame_index"])
    np.testing.assert_array_equal(video.t_device_ns, timestamps_to_ns(world["pupil_timestamp_s"].to_numpy()))
    assert (video.width_px, video.height_px, video.path.name) == (640, 480, "world.mp4")
    anchor = json.loads((truth / "clocks.json").read_text())["anchors"]["p1/pupil"]
    (got,) = rec.anchors
    assert got.device_ns == seconds_to_ns_exact(anchor["start_time_synced_s"])
    assert abs(got.unix_ns - (anchor["recording_start_ns"] + anchor["system_clock_error_ns"])) < 1_000
    labels = pd.read_parquet(truth / "p1_annotations.parquet")["label"].tolist()
    assert rec.stream("p1/annotations").columns["label"] == labels
    pupil = pd.read_csv(folder / "exports/000/pupil_positions.csv")
    eye0 = pupil[(pupil["eye_id"] == 0) & (pupil["method"] == "2d c++")]
    p0 = rec.stream("p1/pupil0")
    pos = np.searchsorted(p0.t_device_ns, timestamps_to_ns(eye0["pupil_timestamp"].to_numpy()))
    np.testing.assert_array_equal(p0.columns["diameter_px"][pos], eye0["diameter"])


def test_synthetic_recording_values(rec: Path) -> None:
    out = read_pupil_recording(rec, participant="p3")
    gaze = out.stream("p3/gaze")
    assert gaze.count == 60
    assert np.all(np.diff(gaze.t_device_ns) > 0)
    assert gaze.segment is None
    assert gaze.columns["norm_x"][1] == 0.251
    assert gaze.columns["point_z_m"][0] == 0.5
    assert gaze.columns["eye1_center_x_m"][0] == -0.03
    assert gaze.columns["eye1_normal_x"][0] == 0.6
    p1 = out.stream("p3/pupil1")
    assert p1.count == 120
    assert p1.rate_hz == 120.0
    assert (p1.columns["confidence"][0], p1.columns["norm_y"][0], p1.columns["diameter_3d_mm"][0]) == (0.9, 0.6, 4.0)
    ann = out.stream("p3/annotations")
    assert ann.columns["duration_ns"].tolist() == [250_000_000]
    assert json.loads(ann.columns["payload_json"][0]) == {"trial": 0}
    assert out.stream("p3/notifications").columns["label"] == ["recording.started"]
    assert out.anchors[0].unix_ns == 1_700_000_000_250_000_000


def test_3d_only_pupil_carries_2d_columns(rec: Path) -> None:
    datums = [pupil_datum(0, 1000.0 + k / 120, is_3d=True) for k in range(5)]
    write_pldata(rec / "pupil.pldata", datums)
    p0 = read_pupil_recording(rec, participant="p").stream("p/pupil0")
    assert (p0.count, p0.columns["confidence"][0], p0.columns["diameter_px"][0]) == (5, 0.7, 41.0)


def test_clock_reset_gives_two_segments(tmp_path: Path) -> None:
    folder = make_recording(tmp_path / "rec", (74700.0, 34.0))
    out = read_pupil_recording(folder, participant="p1")
    assert out.clocks[0].segments == 2
    (video,) = out.videos
    assert video.segment is not None
    assert np.bincount(video.segment).tolist() == [30, 30]
    for s in out.streams:
        if s.stream_id == "p1/notifications":
            assert s.segment is not None
            assert s.segment.tolist() == [0]
            continue
        assert s.segment is not None, s.stream_id
        assert set(s.segment.tolist()) == {0, 1}, s.stream_id
        for k in (0, 1):
            t = s.t_device_ns[s.segment == k]
            assert np.all(np.diff(t) >= 0), s.stream_id
    pupil0 = out.stream("p1/pupil0")
    assert np.bincount(pupil0.segment).tolist() == [120, 120]  # type: ignore[arg-type]
    assert out.stream("p1/annotations").columns["label"] == ["mark0", "mark1"]
    # A stream that only has data after the reset still lands in the second segment.
    write_pldata(folder / "annotation.pldata", [{"topic": "annotation", "label": "late", "timestamp": 34.5}])
    late = read_pupil_recording(folder, participant="p1").stream("p1/annotations")
    assert late.segment is not None
    assert late.segment.tolist() == [1]


def test_reset_missing_from_world_is_an_error(tmp_path: Path) -> None:
    folder = make_recording(tmp_path / "rec", (1000.0,), gaze_segments=(1000.0, 10.0))
    with pytest.raises(SourceFormatError, match=r"gaze.pldata: record 6\d: found a clock reset"):
        read_pupil_recording(folder, participant="p1")


def test_duplicates(rec: Path) -> None:
    gaze = [gaze_datum(1000.0 + k / 60, k) for k in range(10)]
    gaze[5]["timestamp"] = gaze[4]["timestamp"]
    write_pldata(rec / "gaze.pldata", gaze)
    with pytest.raises(SourceFormatError, match=r"gaze.pldata: record 5: found gaze datum timestamp .* record 4"):
        read_pupil_recording(rec, participant="p1")
    out = read_pupil_recording(rec, participant="p1", lenient=True)
    assert out.stream("p1/gaze").count == 9
    assert out.skipped == 1
    assert out.problems[0].startswith("gaze.pldata: record 5")
    write_pldata(rec / "gaze.pldata", gaze[:5])
    pupil = [
        pupil_datum(0, 1000.0, is_3d=False),
        pupil_datum(0, 1000.0, is_3d=True),
        pupil_datum(0, 1000.0, is_3d=True),
    ]
    write_pldata(rec / "pupil.pldata", pupil)
    with pytest.raises(SourceFormatError, match=r"pupil.pldata: record 2: found eye0 3d pupil datum"):
        read_pupil_recording(rec, participant="p1")
    p0 = read_pupil_recording(rec, participant="p1", lenient=True).stream("p1/pupil0")
    assert p0.count == 1
    assert p0.columns["model_confidence"][0] == 0.8


def test_missing_timestamps_file_uses_datum_times(rec: Path) -> None:
    (rec / "gaze_timestamps.npy").unlink()
    out = read_pupil_recording(rec, participant="p1")
    assert out.stream("p1/gaze").t_device_ns[0] == 1000_004_000_000
    roles = dict((p.name, r) for p, r in out.files)
    assert "gaze_timestamps.npy" not in roles
    assert roles["pupil_timestamps.npy"] == "pupil timestamps"


def test_lenient_counts_reach_the_recording(rec: Path) -> None:
    raw = (rec / "pupil.pldata").read_bytes()
    (rec / "pupil.pldata").write_bytes(raw[:-10])
    with pytest.raises(SourceFormatError, match=r"pupil.pldata: record 479"):
        read_pupil_recording(rec, participant="p1")
    out = read_pupil_recording(rec, participant="p1", lenient=True)
    assert out.skipped == 1
    assert "incomplete record" in out.problems[0]
    assert out.stream("p1/pupil0").count == 120  # the cut record was eye0's last 3d datum
    assert np.isnan(out.stream("p1/pupil0").columns["diameter_3d_mm"][-1])


def test_world_video_parts_and_unknown_files(rec: Path) -> None:
    (rec / "world_001.mp4").write_bytes(b"x")
    write_pldata(rec / "odometry.pldata", [{"topic": "odometry", "timestamp": 1000.0, "position": (0, 0, 0)}])
    out = read_pupil_recording(rec, participant="p1")
    assert out.metadata["ignored_files"] == ["odometry.pldata", "world_001.mp4"]
    assert any("world_001.mp4" in w for w in out.warnings)
    assert [s.stream_id for s in out.streams] == [
        "p1/gaze",
        "p1/pupil0",
        "p1/pupil1",
        "p1/annotations",
        "p1/notifications",
    ]


def test_missing_video_and_unknown_version(rec: Path) -> None:
    (rec / "world.mp4").unlink()
    with pytest.raises(SourceFormatError, match=r"world.mp4: world video: found the file is missing"):
        read_pupil_recording(rec, participant="p1")
    out = read_pupil_recording(rec, participant="p1", require_video=False)
    assert out.videos[0].path == rec / "world.mp4"
    assert len(out.videos[0].t_device_ns) == 30
    (rec / "world_timestamps.npy").unlink()
    out = read_pupil_recording(rec, participant="p1", require_video=False)
    assert out.videos == ()
    assert out.stream("p1/gaze").count == 60
    info = json.loads((rec / "info.player.json").read_text())
    (rec / "info.player.json").write_text(json.dumps({**info, "meta_version": "3.0"}))
    with pytest.raises(UnsupportedFormatError, match=r"meta_version 3.0"):
        read_pupil_recording(rec, participant="p1", require_video=False)
    del info["start_time_system_s"]
    (rec / "info.player.json").write_text(json.dumps(info))
    out = read_pupil_recording(rec, participant="p1", require_video=False)
    assert out.anchors == ()
    assert any("no clock anchor" in w for w in out.warnings)

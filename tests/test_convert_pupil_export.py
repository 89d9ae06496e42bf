"""The Pupil Player export converter: real Player exports, the simulated export, and bad input."""

from __future__ import annotations

import json
from decimal import ROUND_HALF_UP, Decimal
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

from gazelog.converters.pupil_csv import decimal_to_int, decimals_to_int, read_export_info, read_world_timestamps
from gazelog.converters.pupil_export import (
    annotation_stream,
    blink_stream,
    fixation_stream,
    gaze_stream,
    pupil_streams,
    read_pupil_export,
)
from gazelog.converters.pupil_pldata import timestamps_to_ns
from gazelog.converters.source import Problems
from gazelog.errors import MissingFileError, SourceFormatError, UnsupportedFormatError
from gazelog.formats.kinds import StreamKind, kind_spec

EXPORTS = "pupil_player_export"
GAZE_HEADER = (
    "gaze_timestamp,world_index,confidence,norm_pos_x,norm_pos_y,base_data,gaze_point_3d_x,gaze_point_3d_y,"
    "gaze_point_3d_z,eye_center0_3d_x,eye_center0_3d_y,eye_center0_3d_z,gaze_normal0_x,gaze_normal0_y,gaze_normal0_z,"
    "eye_center1_3d_x,eye_center1_3d_y,eye_center1_3d_z,gaze_normal1_x,gaze_normal1_y,gaze_normal1_z"
)
GAZE_ROWS = (
    "10.5,0,0.9,0.5,0.4,10.499-0 10.501-1,1.0,2.0,500.0,20.0,10.0,-20.0,0.0,0.0,1.0,-40.0,10.0,-20.0,0.0,0.0,1.0",
    "10.51,0,0.8,0.52,0.41,10.509-0,1.5,2.5,510.0,20.0,10.0,-20.0,0.0,0.1,0.99,,,,,,",
    "10.52,1,0.7,0.53,0.42,10.521-1,1.6,2.6,520.0,,,,,,,-40.0,10.0,-20.0,0.1,0.0,0.99",
    "10.53,1,0.6,0.54,0.43,,,,,,,,,,,,,,,,",
)
PUPIL_HEADER = (
    "pupil_timestamp,world_index,eye_id,confidence,norm_pos_x,norm_pos_y,diameter,method,ellipse_center_x,"
    "ellipse_center_y,ellipse_axis_a,ellipse_axis_b,ellipse_angle,diameter_3d,model_confidence,model_id,"
    "sphere_center_x,sphere_center_y,sphere_center_z,sphere_radius,circle_3d_center_x,circle_3d_center_y,"
    "circle_3d_center_z,circle_3d_normal_x,circle_3d_normal_y,circle_3d_normal_z,circle_3d_radius,theta,phi,"
    "projected_sphere_center_x,projected_sphere_center_y,projected_sphere_axis_a,projected_sphere_axis_b,"
    "projected_sphere_angle"
)


def _pupil_row(t: str, eye: int, method: str, conf: float = 0.9, d3: str = "3.5") -> str:
    if "3d" not in method:
        return f"{t},0,{eye},{conf},0.4,0.5,40.0,{method},1,2,3,4,5" + "," * 21
    return (
        f"{t},0,{eye},{conf},0.41,0.51,41.0,{method},1,2,3,4,5,{d3},1.0,,1,2,3,10.4,1,2,3,-0.3,0.2,-0.93,1.5,1.36,-1.9,"
        "160,120,200,200,0.0"
    )


PUPIL_ROWS = (
    _pupil_row("5.0", 0, "2d c++"),
    _pupil_row("5.0", 0, "pye3d 0.3.0 post-hoc"),
    _pupil_row("5.002", 1, "pye3d 0.3.0 post-hoc", d3="3.1"),
    _pupil_row("5.002", 1, "2d c++", conf=0.8),
    _pupil_row("5.008", 0, "2d c++"),
)


def write(path: Path, header: str, rows: tuple[str, ...] | list[str], end: str = "\r\n", *, final: bool = True) -> Path:
    path.write_bytes((end.join([header, *rows]) + (end if final else "")).encode("utf-8"))
    return path


def sample(samples: Path, rel: str) -> Path:
    return samples / EXPORTS / rel


def strict(path: Path) -> Problems:
    return Problems(path)


def lenient(path: Path) -> Problems:
    return Problems(path, lenient=True)


def first(stream: Any, i: int = 0) -> dict[str, Any]:
    return {k: v[i] for k, v in stream.columns.items()}


# -- real samples --------------------------------------------------------------------------------
def test_gaze_player351_monocular(samples: Path) -> None:
    path = sample(samples, "seniorcapstone_player3.5.1/gaze_positions.csv")
    s = gaze_stream(path, "p1", strict(path))
    assert s.kind is StreamKind.GAZE
    assert s.stream_id == "p1/gaze"
    assert s.clock == "p1/pupil"
    assert s.frame_id == "p1/world_camera_optical"
    assert s.metadata["header_generation"] == "Player >= 1.11"
    assert tuple(s.columns) == kind_spec(StreamKind.GAZE).column_names
    assert s.count == 300
    # "10088.199164000001" is read from its decimal text, not through a float.
    assert s.t_device_ns[:3].tolist() == [10088191325000, 10088199164000, 10088207222000]
    row = first(s)
    assert row["confidence"] == 0.9442312717437744
    assert (row["norm_x"], row["norm_y"]) == (0.5023608906117958, 0.4527041588855516)
    assert row["point_z_m"] == pytest.approx(0.516496177013832, rel=1e-15)
    assert row["eye0_center_y_m"] == pytest.approx(0.08307083312226419, rel=1e-15)
    assert row["eye0_normal_z"] == 0.9852307065489397
    assert np.isnan(s.columns["eye1_center_x_m"]).all()
    assert np.isnan(s.columns["eye1_normal_z"]).all()
    assert (s.columns["eyes"] == 1).all()
    assert s.rate_hz == 125.0


def test_gaze_binocular_3d(samples: Path) -> None:
    path = sample(samples, "bonnenlab_binocular3d/VOR_gaze_positions.csv")
    s = gaze_stream(path, "p2", strict(path))
    assert s.count == 300
    assert s.stream_id == "p2/gaze"
    assert s.t_device_ns[0] == 342005971821500
    assert (s.columns["eyes"] == 3).all()
    row = first(s)
    assert row["eye1_center_x_m"] == pytest.approx(-0.039489010293561805, rel=1e-15)
    assert row["eye1_normal_z"] == 0.9896540103433903
    assert row["point_x_m"] == pytest.approx(-0.024647776021802382, rel=1e-15)


def test_gaze_leading_blank_line_lf(samples: Path) -> None:
    path = sample(samples, "bonnenlab_binocular3d/SmoothPursuit_gaze_positions_leading_blank_line.csv")
    assert path.read_bytes()[:1] == b"\n"
    s = gaze_stream(path, "p1", strict(path))
    assert s.count == 300
    assert s.t_device_ns[0] == 341960227974500
    assert first(s)["norm_y"] == 0.59063213638701
    assert (s.columns["eyes"] == 3).all()


def test_gaze_player_1x_header(samples: Path) -> None:
    path = sample(samples, "cpietsch_legacy_player1.x/gaze_positions.csv")
    assert path.read_bytes().startswith(b"timestamp,index,confidence")
    s = gaze_stream(path, "p1", strict(path))
    assert s.metadata["header_generation"] == "Player <= 1.9"
    assert s.count == 300
    assert s.t_device_ns[:2].tolist() == [146663960698000, 146663960829000]
    assert first(s)["confidence"] == 0.32243117108480457
    # Alternating monocular gaze: eye0, then eye1.
    assert s.columns["eyes"][:4].tolist() == [1, 2, 1, 2]
    assert np.bincount(s.columns["eyes"]).tolist() == [0, 150, 150]
    assert np.isnan(first(s, 1)["eye0_center_x_m"])
    assert first(s, 1)["eye1_center_x_m"] == pytest.approx(-0.04001145)


def test_pupil_two_rows_per_frame(samples: Path) -> None:
    path = sample(samples, "seniorcapstone_player3.5.1/pupil_positions.csv")
    streams = pupil_streams(path, "p1", strict(path))
    assert [s.stream_id for s in streams] == ["p1/pupil0"]  # a monocular recording
    s = streams[0]
    assert s.kind is StreamKind.PUPIL
    assert s.frame_id == "p1/eye0_camera"
    assert tuple(s.columns) == kind_spec(StreamKind.PUPIL).column_names
    assert s.count == 150  # 300 rows: a 2d and a pye3d row per eye frame
    assert s.metadata["methods"] == ["2d c++", "pye3d 0.3.0 post-hoc"]
    row = first(s)
    assert s.t_device_ns[0] == 10088215052000
    # The 2-D part from the "2d c++" row, the 3-D part from the pye3d row.
    assert (row["confidence"], row["norm_x"], row["diameter_px"]) == (
        0.9006665349006653,
        0.38125269412994384,
        34.445701599121094,
    )
    assert row["diameter_3d_mm"] == 2.898953681405284
    assert row["model_confidence"] == 1.0
    assert (row["theta_rad"], row["phi_rad"]) == (1.3589133618682818, -1.9111990743087035)
    assert row["circle_normal_z"] == -0.9215401387411815
    # The last frame's pye3d row comes before its 2d row in the file.
    last = first(s, -1)
    assert last["norm_x"] == 0.3109589576721191
    assert last["diameter_3d_mm"] == 5.2395381079121215


def test_pupil_negative_timestamps(samples: Path) -> None:
    path = sample(samples, "laurabishop_pye3d_negative_ts/pupil_positions.csv")
    eye0, eye1 = pupil_streams(path, "p1", strict(path))
    assert (eye0.count, eye1.count) == (75, 75)
    assert eye1.t_device_ns[0] == -323801602459000
    assert eye0.t_device_ns[0] == -323801602193000
    assert np.all(np.diff(eye0.t_device_ns) > 0)
    assert np.all(np.diff(eye1.t_device_ns) > 0)
    row = first(eye1)
    assert (row["eye_id"], row["norm_x"], row["diameter_3d_mm"]) == (1, 0.4073774814605713, 3.8316159126457623)
    assert eye1.metadata["methods"] == ["2d c++", "pye3d 0.1.1 real-time"]


def test_fixations_negative_ms_duration(samples: Path) -> None:
    path = sample(samples, "jelleve_fixations_negative_ts/fixations.csv")
    s = fixation_stream(path, "p1", strict(path))
    assert s.kind is StreamKind.FIXATION
    assert s.count == 300
    assert s.t_device_ns[0] == -355840372141500
    row = first(s)
    assert row["duration_ns"] == 218_373_000  # 218.37299998151138 ms
    assert (row["dispersion_deg"], row["confidence"]) == (1.4785843824710623, 0.917713235966294)
    assert row["point_z_m"] == pytest.approx(0.05544764454425233, rel=1e-15)
    assert s.rate_hz is None
    assert s.metadata["methods"] == ["3d gaze"]


def test_annotations_and_export_info_player330(samples: Path) -> None:
    path = sample(samples, "jimzhang_player3.3.0/annotations.csv")
    s = annotation_stream(path, "p1", strict(path))
    assert s.kind is StreamKind.EVENT
    assert s.count == 31
    assert s.t_device_ns[:2].tolist() == [13188306000, 19939823300]
    assert s.columns["duration_ns"][:2].tolist() == [0, 200_000_000]
    assert s.columns["label"][:2] == ["start experiment", "pressed space practice trial"]
    assert set(s.columns["category"]) == {"annotation"}
    assert s.columns["payload_json"][0] == "{}"
    info = sample(samples, "jimzhang_player3.3.0/export_info.csv")
    meta = read_export_info(info, strict(info))
    assert meta["player_version"] == "3.3.0"
    assert meta["export_date"] == "2021-07-19"
    assert meta["export_time_range_ns"] == [832747100, 91501977100]


@pytest.mark.parametrize(
    ("folder", "version", "frames", "times"),
    [
        ("seniorcapstone_player3.5.1", "3.5.1", [0, 749], [10088188052000, 10113284191000]),
        ("pratheepkumar_player3.5.7", "3.5.7", [26, 15372], [1736838520000, 2251122596000]),
    ],
)
def test_export_info(samples: Path, folder: str, version: str, frames: list[int], times: list[int]) -> None:
    path = sample(samples, f"{folder}/export_info.csv")
    meta = read_export_info(path, strict(path))
    assert (meta["player_version"], meta["data_format_version"]) == (version, "2.0")
    assert meta["export_frame_range"] == frames
    assert meta["export_time_range_ns"] == times
    assert meta["export_info"]["Frame Index Range:"] == f"{frames[0]} - {frames[1]}"


def test_world_and_eye_timestamps_csv(samples: Path) -> None:
    path = sample(samples, "seniorcapstone_player3.5.1/world_timestamps.csv")
    t, index = read_world_timestamps(path, strict(path))
    assert len(t) == 750
    assert t[0] == 10088188052000
    assert t[-1] == 10113284191000
    assert index.tolist() == list(range(750))
    eye = sample(samples, "seniorcapstone_player3.5.1/eye0_timestamps.csv")
    t_eye, _ = read_world_timestamps(eye, strict(eye))
    assert len(t_eye) == 300
    assert t_eye[0] == 10088215052000


def test_real_export_folder(samples: Path, tmp_path: Path) -> None:
    # Links, not copies: the folder layout of an export that was moved out of its recording.
    src = sample(samples, "seniorcapstone_player3.5.1")
    for name in ("export_info.csv", "gaze_positions.csv", "pupil_positions.csv", "world_timestamps.csv"):
        (tmp_path / name).symlink_to(src / name)
    rec = read_pupil_export(tmp_path, participant="p3")
    assert rec.kind == "pupil_export"
    assert rec.clocks[0].clock_id == "p3/pupil"
    assert rec.clocks[0].description == "Pupil Capture time (monotonic, arbitrary epoch)"
    assert [s.stream_id for s in rec.streams] == ["p3/gaze", "p3/pupil0"]
    assert rec.anchors == ()
    assert any("no Unix time anchor" in w for w in rec.warnings)
    assert rec.metadata["player_version"] == "3.5.1"
    assert rec.metadata["export_date"] == "2022-02-02"
    (video,) = rec.videos
    assert video.stream_id == "p3/world"
    assert video.path == tmp_path / "world.mp4"
    assert not video.path.exists()
    assert any("no world video" in w for w in rec.warnings)
    assert video.gaze_stream == "p3/gaze"
    assert video.frame_id == "p3/world_camera_optical"
    assert video.t_device_ns[0] == 10088188052000
    assert video.frame_index[-1] == 749
    assert video.rate_hz == 31.0
    assert rec.skipped == 0
    assert rec.problems == ()
    assert {role for _, role in rec.files} == {"export_info", "gaze_positions", "pupil_positions", "world_timestamps"}


# -- the simulated export ------------------------------------------------------------------------
def _pldata(path: Path) -> list[dict[str, Any]]:
    with path.open("rb") as fh:
        return [msgpack.unpackb(p, raw=False, strict_map_key=False) for _, p in msgpack.Unpacker(fh, raw=False)]


def test_simulated_export(sim_handover: Path) -> None:
    rec_dir = sim_handover / "sessions/pair1_rep1/pupil/p1/000"
    truth = sim_handover / "truth/pair1_rep1"
    rec = read_pupil_export(rec_dir / "exports/000", participant="p1")
    assert rec.warnings == ()
    assert rec.skipped == 0
    ids = [s.stream_id for s in rec.streams]
    assert ids == ["p1/gaze", "p1/pupil0", "p1/pupil1", "p1/fixations", "p1/blinks", "p1/annotations"]

    info = json.loads((rec_dir / "info.player.json").read_text())
    (anchor,) = rec.anchors
    assert anchor.device_ns == round(Decimal(repr(info["start_time_synced_s"])) * 10**9)
    assert anchor.unix_ns == round(Decimal(repr(info["start_time_system_s"])) * 10**9)
    assert rec.metadata["recording"]["uuid"] == info["recording_uuid"]

    world_t = timestamps_to_ns(np.load(rec_dir / "world_timestamps.npy"))
    (video,) = rec.videos
    assert video.path == rec_dir / "world.mp4"
    assert (video.width_px, video.height_px) == (640, 480)
    assert video.intrinsics is not None
    assert video.intrinsics.width_px == 640
    np.testing.assert_array_equal(video.t_device_ns, world_t)
    np.testing.assert_array_equal(video.frame_index, np.arange(len(world_t)))

    # Gaze: the truth's samples inside the export window [first frame, last frame), same times to the ns.
    gaze = rec.stream("p1/gaze")
    t_truth = pd.read_parquet(truth / "p1_gaze.parquet")
    tt = np.sort(timestamps_to_ns(t_truth["pupil_timestamp_s"].to_numpy()))
    np.testing.assert_array_equal(gaze.t_device_ns, tt[(tt >= world_t[0]) & (tt < world_t[-1])])
    # The recording's anchor maps device time to the truth's Unix time within its uncertainty.
    order = np.argsort(t_truth["pupil_timestamp_s"].to_numpy(), kind="stable")
    unix_truth = t_truth["t_ns"].to_numpy()[order][(tt >= world_t[0]) & (tt < world_t[-1])]
    err = gaze.t_device_ns - anchor.device_ns + anchor.unix_ns - unix_truth
    assert np.abs(err).max() < 2 * anchor.uncertainty_ns

    # Against gaze.pldata: the same values where the CSV keeps them (3-D in m instead of mm).
    datums = {int(timestamps_to_ns(d["timestamp"])): d for d in _pldata(rec_dir / "gaze.pldata")}
    for i in (0, 1, gaze.count // 2, gaze.count - 1):
        d = datums[int(gaze.t_device_ns[i])]
        assert gaze.columns["confidence"][i] == d["confidence"]
        assert gaze.columns["norm_x"][i] == d["norm_pos"][0]
        assert gaze.columns["point_z_m"][i] == pytest.approx(d["gaze_point_3d"][2] / 1000.0, rel=1e-15)
        eyes = sum(1 << e for e in (0, 1) if str(e) in d.get("eye_centers_3d", {}))
        assert gaze.columns["eyes"][i] == eyes

    # Pupil: one record per eye frame, 2d part from pupil.<eye>.2d, 3d part from pupil.<eye>.3d.
    pupil0 = rec.stream("p1/pupil0")
    by_key = {(d["topic"], int(timestamps_to_ns(d["timestamp"]))): d for d in _pldata(rec_dir / "pupil.pldata")}
    for i in (0, pupil0.count // 2, pupil0.count - 1):
        t = int(pupil0.t_device_ns[i])
        d2, d3 = by_key[("pupil.0.2d", t)], by_key[("pupil.0.3d", t)]
        assert pupil0.columns["diameter_px"][i] == d2["diameter"]
        assert pupil0.columns["norm_y"][i] == d2["norm_pos"][1]
        assert pupil0.columns["diameter_3d_mm"][i] == d3["diameter_3d"]
        assert pupil0.columns["theta_rad"][i] == d3["theta"]
        assert pupil0.columns["circle_normal_x"][i] == d3["circle_3d"]["normal"][0]
    assert np.all(np.diff(pupil0.t_device_ns) > 0)

    # Fixations start on a gaze sample, end on one (ms → ns exact), and lie in the true fixations.
    fix = rec.stream("p1/fixations")
    assert np.isin(fix.t_device_ns, gaze.t_device_ns).all()
    assert np.isin(fix.t_device_ns + fix.columns["duration_ns"], gaze.t_device_ns).all()
    true_fix = pd.read_parquet(truth / "p1_fixations.parquet")
    mid = fix.t_device_ns + fix.columns["duration_ns"] // 2 - anchor.device_ns + anchor.unix_ns
    inside = (mid[:, None] >= true_fix["start_ns"].to_numpy()) & (mid[:, None] < true_fix["stop_ns"].to_numpy())
    assert inside.any(axis=1).mean() > 0.95

    blinks = pd.read_csv(rec_dir / "exports/000/blinks.csv")
    b = rec.stream("p1/blinks")
    assert b.count == len(blinks)
    ends = [decimal_to_int(repr(v), 9) for v in blinks["end_timestamp"]]
    assert (b.t_device_ns + b.columns["duration_ns"]).tolist() == ends

    notes = pd.read_parquet(truth / "p1_annotations.parquet")
    ann = rec.stream("p1/annotations")
    assert ann.columns["label"] == notes["label"].tolist()
    err_ann = ann.t_device_ns - anchor.device_ns + anchor.unix_ns - notes["t_ns"].to_numpy()
    assert np.abs(err_ann).max() < 2 * anchor.uncertainty_ns


# -- decimal times -------------------------------------------------------------------------------
def test_decimal_times_are_exact() -> None:
    assert decimal_to_int("10088.215052000001", 9) == 10088215052000
    assert decimal_to_int("-323801.602459", 9) == -323801602459000
    assert decimal_to_int("1e-05", 9) == 10_000
    assert decimal_to_int(".5", 9) == 500_000_000
    assert decimal_to_int("-0.0000000005", 9) == -1  # halves round away from zero
    assert decimal_to_int("218.37299998151138", 6) == 218_373_000
    for bad in ("", "abc", "nan", "inf", "1e300", "12345678901.5"):
        assert decimal_to_int(bad, 9) is None
    rng = np.random.default_rng(3)
    texts = [repr(float(x)) for x in rng.uniform(-4e5, 4e5, 500)] + ["7", "-0.25", " 3.5", "1.5e-3", "x"]
    values, ok = decimals_to_int(pa.array(texts), 9)
    for text, v, good in zip(texts, values.tolist(), ok.tolist(), strict=True):
        want = decimal_to_int(text, 9)
        assert (v if good else None) == want
        if want is not None and text != "x":
            assert want == int((Decimal(text.strip()) * 10**9).quantize(Decimal(1), rounding=ROUND_HALF_UP))


# -- line endings and header generations ----------------------------------------------------------
@pytest.mark.parametrize("end", ["\r\n", "\n", "\r\r\n"])
def test_line_endings_give_the_same_stream(tmp_path: Path, end: str) -> None:
    path = write(tmp_path / "gaze_positions.csv", GAZE_HEADER, GAZE_ROWS, end)
    s = gaze_stream(path, "p1", strict(path))
    assert s.t_device_ns.tolist() == [10_500_000_000, 10_510_000_000, 10_520_000_000, 10_530_000_000]
    assert s.columns["eyes"].tolist() == [3, 1, 2, 0]
    assert s.columns["point_z_m"][:3].tolist() == [0.5, 0.51, 0.52]
    assert np.isnan(s.columns["point_z_m"][3])
    assert np.isnan(s.columns["eye1_center_x_m"][1])
    assert s.columns["eye1_center_x_m"][2] == -0.04


def test_gaze_player110_header(tmp_path: Path) -> None:
    path = write(tmp_path / "gaze_positions.csv", GAZE_HEADER.replace("gaze_timestamp", "world_timestamp"), GAZE_ROWS)
    s = gaze_stream(path, "p1", strict(path))
    assert s.metadata["header_generation"] == "Player 1.10"
    assert s.count == 4
    assert s.t_device_ns[0] == 10_500_000_000


def test_gaze_without_optional_columns(tmp_path: Path) -> None:
    path = write(tmp_path / "g.csv", "gaze_timestamp,confidence,norm_pos_x,norm_pos_y", ["1.0,0.5,0.1,0.2"])
    s = gaze_stream(path, "p1", strict(path))
    assert s.count == 1
    assert s.columns["eyes"][0] == 0
    assert np.isnan(s.columns["point_x_m"][0])


def test_pupil_merge_and_old_headers(tmp_path: Path) -> None:
    path = write(tmp_path / "pupil_positions.csv", PUPIL_HEADER, PUPIL_ROWS)
    eye0, eye1 = pupil_streams(path, "p1", strict(path))
    assert eye0.t_device_ns.tolist() == [5_000_000_000, 5_008_000_000]
    assert eye0.columns["norm_x"].tolist() == [0.4, 0.4]
    assert eye0.columns["diameter_3d_mm"][0] == 3.5
    assert np.isnan(eye0.columns["diameter_3d_mm"][1])  # a 2d row without its 3d row
    assert eye1.columns["confidence"].tolist() == [0.8]
    assert eye1.columns["diameter_3d_mm"].tolist() == [3.1]
    # Player <= 1.9: timestamp,index,id,… and one "3d c++" row per frame holding both parts.
    old = PUPIL_HEADER.replace("pupil_timestamp,world_index,eye_id", "timestamp,index,id")
    path = write(tmp_path / "old.csv", old, [_pupil_row("7.5", 1, "3d c++")])
    (s,) = pupil_streams(path, "p1", strict(path))
    assert s.metadata["header_generation"] == "Player <= 1.9"
    assert s.stream_id == "p1/pupil1"
    assert (s.columns["norm_x"][0], s.columns["diameter_3d_mm"][0], s.columns["phi_rad"][0]) == (0.41, 3.5, -1.9)


def test_blinks_duration_in_seconds(tmp_path: Path) -> None:
    header = (
        "id,start_timestamp,duration,end_timestamp,start_frame_index,index,end_frame_index,confidence,"
        "filter_response,base_data"
    )
    path = write(tmp_path / "blinks.csv", header, ["1,-3.25,0.15,-3.1,4,5,6,0.75,0.1 0.2,-3.25 -3.2"])
    s = blink_stream(path, "p1", strict(path))
    assert s.t_device_ns.tolist() == [-3_250_000_000]
    assert s.columns["duration_ns"].tolist() == [150_000_000]
    assert s.columns["confidence"].tolist() == [0.75]
    assert s.kind is StreamKind.BLINK


def test_annotation_custom_fields(tmp_path: Path) -> None:
    rows = ['3,2.5,"start, trial",,cup_full,7', "9,1.0,end,0.5,,8"]
    path = write(tmp_path / "annotations.csv", "index,timestamp,label,duration,object,trial", rows)
    s = annotation_stream(path, "p1", strict(path))
    assert s.t_device_ns.tolist() == [1_000_000_000, 2_500_000_000]  # sorted by time
    assert s.columns["label"] == ["end", "start, trial"]
    assert s.columns["duration_ns"].tolist() == [500_000_000, 0]
    assert json.loads(s.columns["payload_json"][1]) == {"object": "cup_full", "trial": "7"}


def test_world_timestamps_npy_preferred(tmp_path: Path) -> None:
    export = tmp_path / "rec" / "exports" / "000"
    export.mkdir(parents=True)
    np.save(export / "world_timestamps.npy", np.array([1.0000001, 1.0333334, 1.0666667]))
    write(
        export / "world_timestamps.csv", "# timestamps [seconds],pts", ["1.000000,0", "1.033333,2184", "1.066667,4368"]
    )
    rec = read_pupil_export(export, participant="p1")
    assert rec.videos[0].t_device_ns.tolist() == [1_000_000_100, 1_033_333_400, 1_066_666_700]
    assert rec.videos[0].path == tmp_path / "rec" / "world.mp4"
    assert rec.videos[0].frame_index.tolist() == [0, 1, 2]
    assert any("has no info.player.json or info.csv: no Unix time anchor" in w for w in rec.warnings)
    # A trimmed export: its frames are frames 5-7 of the recording's video.
    write(export / "export_info.csv", "key,value", ["Player Software Version,3.5.1", "Frame Index Range:,5 - 7"])
    rec = read_pupil_export(export, participant="p1")
    assert rec.videos[0].frame_index.tolist() == [5, 6, 7]
    (export / "world.mp4").write_bytes(b"")  # the export's own (rendered) video starts at its first frame
    rec = read_pupil_export(export, participant="p1")
    assert rec.videos[0].path == export / "world.mp4"
    assert rec.videos[0].frame_index.tolist() == [0, 1, 2]
    assert any("cannot be opened" in w for w in rec.warnings)


def test_blank_lines_inside(tmp_path: Path) -> None:
    rows = [GAZE_ROWS[0], "", "   ", GAZE_ROWS[1], GAZE_ROWS[2]]
    path = write(tmp_path / "gaze_positions.csv", "\r\n" + GAZE_HEADER, rows)
    problems = strict(path)
    s = gaze_stream(path, "p1", problems)
    assert s.count == 3
    assert s.columns["confidence"].tolist() == [0.9, 0.8, 0.7]
    rows[4] = rows[4].replace("0.7", "?", 1)
    path = write(tmp_path / "gaze_positions.csv", "\r\n" + GAZE_HEADER, rows)
    with pytest.raises(SourceFormatError) as exc:
        gaze_stream(path, "p1", strict(path))
    assert exc.value.location == "line 7, column 'confidence'"


# -- bad input -----------------------------------------------------------------------------------
def test_non_numeric_cell(tmp_path: Path) -> None:
    rows = list(GAZE_ROWS)
    rows[1] = rows[1].replace(",0.8,", ",high,", 1)
    path = write(tmp_path / "gaze_positions.csv", GAZE_HEADER, rows)
    with pytest.raises(SourceFormatError) as exc:
        gaze_stream(path, "p1", strict(path))
    assert exc.value.location == "line 3, column 'confidence'"
    assert exc.value.found == "'high'"
    assert exc.value.path == path
    problems = lenient(path)
    s = gaze_stream(path, "p1", problems)
    assert s.count == 3
    assert 10_510_000_000 not in s.t_device_ns
    assert problems.skipped == 1
    assert "line 3, column 'confidence'" in problems.listed[0]
    # The line-by-line reading gives the same values as the fast one for the good rows.
    clean = write(tmp_path / "clean.csv", GAZE_HEADER, [GAZE_ROWS[0], *GAZE_ROWS[2:]])
    fast = gaze_stream(clean, "p1", strict(clean))
    for name, values in fast.columns.items():
        np.testing.assert_array_equal(s.columns[name], values)


def test_infinite_and_bad_timestamp_cells(tmp_path: Path) -> None:
    rows = [GAZE_ROWS[0].replace(",0.9,", ",inf,", 1), "abc" + GAZE_ROWS[1][5:], *GAZE_ROWS[2:]]
    path = write(tmp_path / "gaze_positions.csv", GAZE_HEADER, rows)
    problems = lenient(path)
    s = gaze_stream(path, "p1", problems)
    assert s.count == 2
    assert problems.skipped == 2
    assert "line 2, column 'confidence'" in problems.listed[0]
    assert "line 3, column 'timestamp'" in problems.listed[1]


def test_truncated_last_line(tmp_path: Path) -> None:
    rows = [*GAZE_ROWS[:3], GAZE_ROWS[3][:12]]
    path = write(tmp_path / "gaze_positions.csv", GAZE_HEADER, rows, final=False)
    with pytest.raises(SourceFormatError, match="truncated") as exc:
        gaze_stream(path, "p1", strict(path))
    assert exc.value.location == "line 5"
    s = gaze_stream(path, "p1", lenient(path))
    assert s.count == 3


def test_duplicated_gaze_timestamp(tmp_path: Path) -> None:
    rows = [GAZE_ROWS[0], GAZE_ROWS[1], GAZE_ROWS[1].replace("0.8", "0.81"), GAZE_ROWS[2]]
    path = write(tmp_path / "gaze_positions.csv", GAZE_HEADER, rows)
    with pytest.raises(SourceFormatError) as exc:
        gaze_stream(path, "p1", strict(path))
    assert exc.value.location == "line 4, column 'gaze_timestamp'"
    assert "first on line 3" in exc.value.found
    problems = lenient(path)
    s = gaze_stream(path, "p1", problems)
    assert s.count == 3
    assert s.columns["confidence"].tolist() == [0.9, 0.8, 0.7]
    assert problems.skipped == 1


def test_backwards_gaze_is_sorted(tmp_path: Path) -> None:
    path = write(tmp_path / "gaze_positions.csv", GAZE_HEADER, [GAZE_ROWS[1], GAZE_ROWS[0]])
    notes: list[str] = []
    s = gaze_stream(path, "p1", strict(path), notes)
    assert s.t_device_ns.tolist() == [10_500_000_000, 10_510_000_000]
    assert s.columns["confidence"].tolist() == [0.9, 0.8]
    assert notes
    assert "not in time order" in notes[0]


def test_duplicated_pupil_row(tmp_path: Path) -> None:
    rows = [*PUPIL_ROWS, _pupil_row("5.0", 0, "pye3d 0.3.0 post-hoc", d3="9.9")]
    path = write(tmp_path / "pupil_positions.csv", PUPIL_HEADER, rows)
    with pytest.raises(SourceFormatError) as exc:
        pupil_streams(path, "p1", strict(path))
    assert exc.value.location == "line 7, column 'pupil_timestamp'"
    assert "first on line 3" in exc.value.found
    eye0, _ = pupil_streams(path, "p1", lenient(path))
    assert eye0.columns["diameter_3d_mm"][0] == 3.5


def test_bad_eye_id(tmp_path: Path) -> None:
    path = write(tmp_path / "pupil_positions.csv", PUPIL_HEADER, [*PUPIL_ROWS, _pupil_row("6.0", 2, "2d c++")])
    with pytest.raises(SourceFormatError, match="line 7, column 'eye_id'"):
        pupil_streams(path, "p1", strict(path))


def test_world_timestamps_backwards_and_duplicated(tmp_path: Path) -> None:
    rows = ["1.000000,0", "1.033333,2184", "1.020000,1300", "1.033333,2184", "1.066667,4368"]
    path = write(tmp_path / "world_timestamps.csv", "# timestamps [seconds],pts", rows)
    with pytest.raises(SourceFormatError) as exc:
        read_world_timestamps(path, strict(path))
    assert exc.value.location == "line 4"
    assert exc.value.found == "1.020000000 after 1.033333000"
    problems = lenient(path)
    t, index = read_world_timestamps(path, problems)
    assert index.tolist() == [0, 1, 4]
    assert t.tolist() == [1_000_000_000, 1_033_333_000, 1_066_667_000]
    assert problems.skipped == 2
    npy = tmp_path / "world_timestamps.npy"
    np.save(npy, np.array([1.0, 2.0, 2.0, np.nan, 3.0]))
    with pytest.raises(SourceFormatError, match="entry 2"):
        read_world_timestamps(npy, strict(npy))
    t, index = read_world_timestamps(npy, lenient(npy))
    assert index.tolist() == [0, 1, 4]
    np.save(npy, np.array([[1.0, 2.0]]))
    with pytest.raises(SourceFormatError, match="1-D float seconds"):
        read_world_timestamps(npy, lenient(npy))


def test_wrong_delimiter(tmp_path: Path) -> None:
    path = write(
        tmp_path / "gaze_positions.csv", GAZE_HEADER.replace(",", ";"), [r.replace(",", ";") for r in GAZE_ROWS]
    )
    with pytest.raises(SourceFormatError, match="semicolon-separated") as exc:
        gaze_stream(path, "p1", lenient(path))
    assert exc.value.location == "line 1 (header)"
    rows = [GAZE_ROWS[0], GAZE_ROWS[1].replace(",", ";")]
    path = write(tmp_path / "mixed.csv", GAZE_HEADER, rows)
    with pytest.raises(SourceFormatError, match="1 fields") as exc:
        gaze_stream(path, "p1", strict(path))
    assert exc.value.location == "line 3"


def test_unknown_header(tmp_path: Path) -> None:
    path = write(tmp_path / "gaze_positions.csv", "time,x,y", ["1,2,3"])
    with pytest.raises(UnsupportedFormatError, match="gaze_timestamp") as exc:
        gaze_stream(path, "p1", strict(path))
    assert exc.value.path == path
    path = write(tmp_path / "g2.csv", "gaze_timestamp,world_index,norm_pos_x", ["1,2,3"])
    with pytest.raises(SourceFormatError, match="'confidence', 'norm_pos_y'") as exc2:
        gaze_stream(path, "p1", strict(path))
    assert exc2.value.location == "line 1 (header)"
    path = write(tmp_path / "fixations.csv", "id,start_timestamp,norm_pos_x", ["1,2,3"])
    with pytest.raises(SourceFormatError, match="'duration'"):
        fixation_stream(path, "p1", strict(path))
    empty = tmp_path / "empty.csv"
    empty.write_bytes(b"\r\n\r\n")
    with pytest.raises(SourceFormatError, match="an empty file"):
        gaze_stream(empty, "p1", strict(empty))


def test_negative_duration(tmp_path: Path) -> None:
    header = "id,start_timestamp,duration,start_frame_index,end_frame_index,norm_pos_x,norm_pos_y,dispersion,confidence"
    path = write(
        tmp_path / "fixations.csv", header, ["0,1.0,-5.0,0,1,0.5,0.5,1.0,0.9", "1,2.0,100.5,2,3,0.5,0.5,1.0,0.9"]
    )
    with pytest.raises(SourceFormatError, match="line 2, column 'duration'"):
        fixation_stream(path, "p1", strict(path))
    s = fixation_stream(path, "p1", lenient(path))
    assert s.columns["duration_ns"].tolist() == [100_500_000]


def test_export_info_bad_values(tmp_path: Path) -> None:
    rows = [
        "Player Software Version,3.5.1",
        "Export Date,2022-02-02",
        "Frame Index Range:,0 to 9",
        "Absolute Time Range,1.5 - 2.5",
    ]
    path = write(tmp_path / "export_info.csv", "key,value", rows, "\r\r\n")
    with pytest.raises(SourceFormatError, match="key 'Export Date'"):
        read_export_info(path, strict(path))
    problems = lenient(path)
    meta = read_export_info(path, problems)
    assert problems.skipped == 2
    assert "export_date" not in meta
    assert meta["export_time_range_ns"] == [1_500_000_000, 2_500_000_000]
    path = write(tmp_path / "other.csv", "name,value", rows)
    with pytest.raises(SourceFormatError, match="'key,value'"):
        read_export_info(path, strict(path))


def test_folder_lenient_counts_and_missing(tmp_path: Path) -> None:
    with pytest.raises(MissingFileError):
        read_pupil_export(tmp_path / "nope", participant="p1")
    with pytest.raises(SourceFormatError, match=r"none of gaze_positions\.csv") as exc:
        read_pupil_export(tmp_path, participant="p1")
    assert exc.value.location == "folder"
    rows = list(GAZE_ROWS)
    rows[0] = rows[0].replace("0.9", "x", 1)
    write(tmp_path / "gaze_positions.csv", GAZE_HEADER, rows)
    write(tmp_path / "pupil_positions.csv", PUPIL_HEADER, [*PUPIL_ROWS, PUPIL_ROWS[0]])
    with pytest.raises(SourceFormatError):
        read_pupil_export(tmp_path, participant="p1")
    rec = read_pupil_export(tmp_path, participant="p1", lenient=True)
    assert rec.skipped == 2
    assert len(rec.problems) == 2
    assert rec.problems[0].startswith("gaze_positions.csv: line 2")
    assert rec.problems[1].startswith("pupil_positions.csv")
    assert [s.count for s in rec.streams] == [3, 2, 1]
    assert rec.videos == ()

"""The Motive CSV converter on the real exports, the simulator's take, and damaged files.

Real samples come from the shared samples folder (``samples`` fixture, skipped when absent);
damaged and hand-made files are written to ``tmp_path``.
"""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from gazelog.clock import ClockModel
from gazelog.converters import motive as motive_mod
from gazelog.converters.motive import read_motive
from gazelog.converters.motive_header import parse_capture_start
from gazelog.converters.source import MAX_LISTED_PROBLEMS, SourceRecording
from gazelog.errors import MissingFileError, SourceFormatError, UnsupportedFormatError, UsageError
from gazelog.formats.kinds import StreamKind
from gazelog.frames import MOTIVE_Y_UP, rotation_angle_deg, slerp
from gazelog.simulate.motive_csv import MotiveRigidBody, write_motive_csv

PATHVIEWR = "motive/pathviewr_v1.23_rigidbodies_quaternion.csv"
EULER = "motive/pathviewr_v1.23_unlabeled_markers_euler_xyz.csv"
CMU = "motive/cmu_hmv_v1.21_rigidbody_rbmarkers_markers.csv"
ROFUNC = "motive/rofunc_v1.23_zh_locale_rigidbodies_rbmarkers_markers.csv"
HU = "motive/ha5dzs_v1.23_hu_locale_360hz_unlabeled.csv"
NO_ASSETS = "motive/ha5dzs_v1.23_no_assets_frame_time_only.csv"
LEGACY = "motive/olin_legacy_format_v1.1.csv"


def _meta(rec: SourceRecording, key: str) -> object:
    return rec.metadata[key]


# --- real samples ----------------------------------------------------------------------------


def test_pathviewr_quaternion_rigid_bodies(samples: Path) -> None:
    rec = read_motive(
        samples / PATHVIEWR, rigid_bodies={"device02": ("p1", "head"), "device03": (None, "cup")}, time_zone="UTC"
    )
    assert [s.stream_id for s in rec.streams] == ["p1/head", "cup", "motive/device05"]
    head, cup, dev5 = rec.streams
    assert (head.participant, cup.participant, dev5.participant) == ("p1", None, None)
    assert head.kind is StreamKind.POSE
    assert head.frame_id == "world"
    assert head.child_frame_id == "p1/head"
    assert head.rate_hz == 100.0
    assert head.clock == "motive"
    assert "1.23" in head.device
    # 300 rows; device02 and device05 are lost once each (all 8 cells blank), 16 blank cells in all.
    assert (head.count, cup.count, dev5.count) == (299, 300, 299)
    assert head.metadata["untracked_frames"] == 1
    assert cup.metadata["untracked_frames"] == 0
    assert _meta(rec, "empty_cells") == 16
    assert _meta(rec, "rows_read") == 300
    assert _meta(rec, "total_exported_frames") == 190951
    assert (_meta(rec, "first_frame"), _meta(rec, "last_frame"), _meta(rec, "frame_gaps")) == (72210, 72509, 0)
    # Frame 72210 at 100 Hz; the first row: Rotation 0.134648,-0.97705,-0.111668,0.121543, Position
    # 0.142319,0.160392,2.000101 (Motive Y up) → canonical x = Motive Z, y = X, z = Y.
    assert head.t_device_ns[:2].tolist() == [722_100_000_000, 722_110_000_000]
    c = head.columns
    assert (c["x_m"][0], c["y_m"][0], c["z_m"][0]) == (2.000101, 0.142319, 0.160392)
    q_motive = np.array([0.134648, -0.97705, -0.111668, 0.121543])
    q_motive /= np.linalg.norm(q_motive)
    assert [c[k][0] for k in ("qx", "qy", "qz", "qw")] == pytest.approx(q_motive[[2, 0, 1, 3]], abs=1e-12)
    assert head.metadata["quality_column"] == "Mean Marker Error"
    assert head.metadata["max_marker_error_m"] == pytest.approx(0.000444)
    # "2019-09-18 04.30.02.695 PM" read in UTC.
    (anchor,) = rec.anchors
    assert anchor.unix_ns == 1_568_824_202_695_000_000
    assert anchor.device_ns == 0
    assert anchor.uncertainty_ns == 1_000_000_000
    assert anchor.source == "Motive Capture Start Time"
    assert rec.files == ((samples / PATHVIEWR, "motive_csv"),)
    assert rec.kind == "motive"
    assert rec.clocks[0].clock_id == "motive"
    assert rec.skipped == 0


def test_pathviewr_without_time_zone_warns(samples: Path) -> None:
    rec = read_motive(samples / PATHVIEWR, time_zone=None)
    assert rec.anchors[0].unix_ns == 1_568_824_202_695_000_000
    assert any("no time zone" in w for w in rec.warnings)
    chicago = read_motive(samples / PATHVIEWR, time_zone="America/Chicago")
    assert chicago.anchors[0].unix_ns == 1_568_842_202_695_000_000  # CDT is UTC-5
    assert not any("no time zone" in w for w in chicago.warnings)


def test_pathviewr_euler_unlabeled_markers(samples: Path) -> None:
    rec = read_motive(samples / EULER)
    assert _meta(rec, "rotation_type") == "XYZ"
    # 5 unlabeled markers, mostly occluded; one is never seen and gets no stream.
    assert [s.stream_id for s in rec.streams] == [f"motive/markers/unlabeled_{k}" for k in (2379, 2380, 2381, 2382)]
    assert _meta(rec, "markers_without_samples") == 1
    m = rec.streams[0]
    assert m.kind is StreamKind.POINT
    assert m.count == 60
    assert m.metadata["occluded_frames"] == 240
    # First seen at frame 94: "94,0.940000,-0.053677,0.625315,1.035577".
    assert m.t_device_ns[0] == 940_000_000
    assert (m.columns["x_m"][0], m.columns["y_m"][0], m.columns["z_m"][0]) == (1.035577, -0.053677, 0.625315)
    assert _meta(rec, "empty_cells") == 300 * 15 - 3 * sum(s.count for s in rec.streams)


def test_cmu_format_121_unlabelled_header_rows(samples: Path) -> None:
    rec = read_motive(samples / CMU, time_zone="UTC")
    ids = [s.stream_id for s in rec.streams]
    assert ids[:4] == [
        "motive/rigid_body_1",
        "motive/rb_markers/rigid_body_1_1",
        "motive/rb_markers/rigid_body_1_2",
        "motive/rb_markers/rigid_body_1_3",
    ]
    assert "motive/markers/unlabeled_108" in ids
    assert "motive/markers/rigid_body_1_marker1" in ids
    assert len(ids) == 10
    assert _meta(rec, "markers_without_samples") == 3
    body = rec.streams[0]
    assert body.count == 250
    assert body.metadata["quality_column"] == "Error Per Marker"
    assert body.t_device_ns[:3].tolist() == [0, 8_333_333, 16_666_667]
    # Row 0: Rotation 0.000035,0.000016,-0.000030,-1.000000; Position 0.060002,0.019150,0.076611.
    c = body.columns
    assert (c["x_m"][0], c["y_m"][0], c["z_m"][0]) == (0.076611, 0.060002, 0.019150)
    assert c["qw"][0] == pytest.approx(-1.0)
    assert c["qx"][0] == pytest.approx(-0.000030, abs=1e-9)
    assert rec.anchors[0].unix_ns == 1_452_008_990_755_000_000  # 2016-01-05 15:49:50.755 UTC


def test_rofunc_chinese_locale_millimetres(samples: Path) -> None:
    rec = read_motive(samples / ROFUNC, rigid_bodies={"Left": ("p1", "left_hand")}, time_zone="Asia/Shanghai")
    # "2023-03-29 06.23.40.520 下午" is 18:23:40.520 in Shanghai (UTC+8).
    assert rec.anchors[0].unix_ns == 1_680_085_420_520_000_000
    assert _meta(rec, "capture_start_frame") == 87471
    assert rec.anchors[0].device_ns == 0
    assert _meta(rec, "length_units") == "Millimeters"
    left = rec.stream("p1/left_hand")
    # Position -79.610710,823.122498,212.482422 mm.
    assert left.columns["x_m"][0] == pytest.approx(0.212482422, abs=1e-12)
    assert left.columns["y_m"][0] == pytest.approx(-0.07961071, abs=1e-12)
    assert left.columns["z_m"][0] == pytest.approx(0.823122498, abs=1e-12)
    # Time is rounded to ms (0.025 at frame 3); device time comes from the frame.
    assert left.t_device_ns.tolist() == [0, 8_333_333, 16_666_667, 25_000_000]
    # "Box:Marker1" is both a solved rigid-body marker and a labelled marker.
    ids = {s.stream_id for s in rec.streams}
    assert {"motive/rb_markers/box_marker1", "motive/markers/box_marker1"} <= ids
    assert len(rec.streams) == 3 + 12 + 12
    # The markers of the mapped body belong to its participant.
    assert rec.stream("motive/rb_markers/left_marker1").participant == "p1"
    assert rec.stream("motive/markers/left_marker1").participant == "p1"
    assert rec.stream("motive/markers/box_marker1").participant is None


def test_hungarian_locale_360hz(samples: Path) -> None:
    rec = read_motive(samples / HU, time_zone="Europe/Budapest")
    # "2023-11-28 10.27.58.765 DU." (du. = PM) is 22:27:58.765 in Budapest (UTC+1).
    assert rec.anchors[0].unix_ns == 1_701_206_878_765_000_000
    s = rec.streams[0]
    assert s.rate_hz == 360.0
    assert s.stream_id == "motive/markers/unlabeled_1036"
    # 1/360 s is printed as 0.003000; the device time is exact to the ns.
    assert s.t_device_ns[:3].tolist() == [0, 2_777_778, 5_555_556]
    assert s.t_device_ns[-1] == 830_555_556  # frame 299
    assert s.columns["x_m"][0] == pytest.approx(-2.862191650, abs=1e-12)
    assert len(rec.streams) == 15
    assert _meta(rec, "markers_without_samples") == 3


def test_no_assets_export(samples: Path) -> None:
    rec = read_motive(samples / NO_ASSETS, time_zone="UTC")
    assert rec.streams == ()
    assert _meta(rec, "rows_read") == 1353
    assert _meta(rec, "total_frames_in_take") == 1353
    assert _meta(rec, "last_frame") == 1352
    assert len(rec.anchors) == 1


def test_legacy_format_rejected(samples: Path) -> None:
    with pytest.raises(UnsupportedFormatError) as err:
        read_motive(samples / LEGACY)
    assert err.value.found == "Motive CSV format 1.1 (legacy row format)"
    assert err.value.supported == "Motive CSV format 1.2x (1.21–1.25)"


# --- the simulator ---------------------------------------------------------------------------

BODIES = {"p1_head": ("p1", "head"), "p1_wrist": ("p1", "right_wrist"), "p2_head": ("p2", "head")}


def test_simulated_take_matches_truth(sim_handover: Path) -> None:
    path = next((sim_handover / "sessions/pair1_rep1/motive").glob("*.csv"))
    truth = sim_handover / "truth/pair1_rep1"
    clocks = json.loads((truth / "clocks.json").read_text())
    rec = read_motive(path, rigid_bodies=BODIES, time_zone="Europe/Lisbon")
    assert [s.stream_id for s in rec.streams[:4]] == ["p1/head", "p1/right_wrist", "p2/head", "motive/p2_wrist"]
    anchor = clocks["anchors"]["motive"]
    assert _meta(rec, "rows_read") == anchor["frames"]
    # Capture Start Time = the PC's (wrong by pc_clock_error_ns) time at frame 0, cut to the ms.
    assert rec.anchors[0].unix_ns == (anchor["take_start_ns"] + anchor["pc_clock_error_ns"]) // 10**6 * 10**6
    model = ClockModel.from_json(clocks["clocks"]["motive"])
    motion = pd.read_parquet(truth / "motion.parquet")
    t_truth = motion["t_ns"].to_numpy()
    for sid, name in (("p1/head", "p1_head"), ("p1/right_wrist", "p1_wrist"), ("p2/head", "p2_head")):
        s = rec.stream(sid)
        t = model.to_sync(s.t_device_ns)
        inside = (t >= t_truth[0]) & (t <= t_truth[-1])
        want = np.stack([np.interp(t[inside], t_truth, motion[f"{name}_{a}_m"]) for a in "xyz"], axis=1)
        got = np.stack([s.columns[f"{a}_m"][inside] for a in "xyz"], axis=1)
        err = np.linalg.norm(got - want, axis=1)  # Motive noise: 0.2 mm per axis
        assert err.mean() < 5e-4
        assert err.max() < 2e-3
        q_want = slerp(t_truth, motion[[f"{name}_q_{a}" for a in "xyzw"]].to_numpy(), t[inside])
        q_got = np.stack([s.columns[k][inside] for k in ("qx", "qy", "qz", "qw")], axis=1)
        angle = rotation_angle_deg(q_want, q_got)  # 0.08° per axis
        assert angle.mean() < 0.2
        assert angle.max() < 1.0


def _known_bodies(n: int = 50) -> list[MotiveRigidBody]:
    t = np.arange(n) / 120.0
    p = np.stack([0.5 + 0.1 * t, -0.3 * t, 1.2 + 0.05 * np.sin(t)], axis=1)
    q = Rotation.from_rotvec(np.stack([0.4 * t, -0.3 + 0.2 * t, 1.0 + t], axis=1)).as_quat()
    p[10:13] = np.nan
    q[10:13] = np.nan
    vis = np.ones((n, 3), dtype=bool)
    vis[20:25, 1] = False
    markers = np.array([[0.02, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, 0.0, 0.04]])
    return [MotiveRigidBody("cup", "9E207518D8A311E969D7AB6B1FACE49B", p, q, markers, vis, np.full(n, 2e-4))]


def test_simulator_writer_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "take.csv"
    (body,) = bodies = _known_bodies()
    write_motive_csv(
        path,
        take_name="rt",
        capture_start_local=datetime(2026, 1, 2, 0, 30, 1, 250000),
        frame_rate_hz=120.0,
        first_frame=7,
        total_frames_in_take=100,
        bodies=bodies,
        rng=np.random.default_rng(1),
    )
    rec = read_motive(path, time_zone="UTC")
    cup = rec.stream("motive/cup")
    tracked = ~body.lost
    assert cup.count == 47
    assert cup.metadata["untracked_frames"] == 3
    assert cup.t_device_ns[0] == round(7e9 / 120)
    p = np.stack([cup.columns[f"{a}_m"] for a in "xyz"], axis=1)
    np.testing.assert_allclose(p, body.p_m[tracked], rtol=0, atol=5.1e-7)  # 6 printed decimals
    q = np.stack([cup.columns[k] for k in ("qx", "qy", "qz", "qw")], axis=1)
    assert rotation_angle_deg(q, body.q_xyzw[tracked]).max() < 5e-4
    assert cup.metadata["mean_marker_error_m"] == pytest.approx(2e-4)
    # "12.30.01.250 AM" is 00:30:01.250.
    assert rec.anchors[0].unix_ns == 1_767_313_801_250_000_000
    # Solved markers keep their position while occluded; measured markers drop the frames.
    assert rec.stream("motive/rb_markers/cup_marker2").count == 47
    assert rec.stream("motive/markers/cup_marker2").count == 42
    assert rec.stream("motive/markers/cup_marker2").metadata["occluded_frames"] == 8
    no_markers = read_motive(path, markers=False, time_zone="UTC")
    assert [s.stream_id for s in no_markers.streams] == ["motive/cup"]


# --- hand-made files -------------------------------------------------------------------------

ROW1 = (
    "Format Version,{version},Take Name,t,Take Notes,,Capture Frame Rate,100.000000,Export Frame Rate,100.000000,"
    "Capture Start Time,{start},Total Frames in Take,99,Total Exported Frames,3,Rotation Type,{rotation},"
    "Length Units,{units},Coordinate Space,Global"
)
QUAT_HEADER = [
    ",Type" + ",Rigid Body" * 8 + ",Marker" * 3,
    ",Name" + ",cup" * 8 + ",cup:Marker1" * 3,
    ",ID" + ',"AB12"' * 8 + ',"CD34"' * 3,
    ",," + "Rotation," * 4 + "Position," * 3 + "Mean Marker Error" + ",Position" * 3,
    "Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,,X,Y,Z",
]
GOOD = [
    "0,0.000000,0,0,0,1,0.1,0.2,0.3,0.0001,0.11,0.21,0.31",
    "1,0.010000,0,0,0,1,0.1,0.2,0.3,0.0002,0.11,0.21,0.31",
    "2,0.020000,0,0,0,1,0.1,0.2,0.3,0.0003,,,",
]


def _take(
    tmp_path: Path,
    rows: list[str],
    *,
    header: list[str] = QUAT_HEADER,
    eol: str = "\r\n",
    version: str = "1.23",
    start: str = "2024-01-02 03.04.05.678 PM",
    rotation: str = "Quaternion",
    units: str = "Meters",
    name: str = "take.csv",
) -> Path:
    row1 = ROW1.format(version=version, start=start, rotation=rotation, units=units)
    path = tmp_path / name
    path.write_bytes(eol.join([row1, "", *header, *rows, ""]).encode("utf-8"))
    return path


@pytest.mark.parametrize("eol", ["\r\n", "\n", "\r"])
def test_line_endings(tmp_path: Path, eol: str) -> None:
    rec = read_motive(_take(tmp_path, GOOD, eol=eol), time_zone="UTC")
    cup, marker = rec.streams
    assert cup.count == 3
    assert marker.count == 2
    assert marker.stream_id == "motive/markers/cup_marker1"
    assert (cup.columns["x_m"][0], cup.columns["y_m"][0], cup.columns["z_m"][0]) == (0.3, 0.1, 0.2)
    assert cup.metadata["max_marker_error_m"] == pytest.approx(0.0003)
    assert rec.anchors[0].unix_ns == 1_704_207_845_678_000_000  # 2024-01-02 15:04:05.678 UTC


def test_number_formats_blank_lines_and_empty_rows(tmp_path: Path) -> None:
    rows = [
        "0,0.000000,0,0,0,1.0,1e-1,+0.2,.3,0.0001,0.11,0.21,0.31",
        "",
        ",,,,,,,,,,,,",  # a fully empty row
        "1,0.01,0.0,0,0,1,0.10000,0.2,0.3, 0.0002,5.,0.21,0.31",
    ]
    rec = read_motive(_take(tmp_path, rows), time_zone="UTC")
    cup, marker = rec.streams
    assert cup.t_device_ns.tolist() == [0, 10_000_000]
    assert cup.columns["x_m"].tolist() == [0.3, 0.3]
    assert cup.columns["y_m"].tolist() == [0.1, 0.1]
    assert marker.columns["y_m"].tolist() == [0.11, 5.0]
    assert _meta(rec, "empty_rows") == 1


def test_trailing_empty_cells_take_the_slow_path(tmp_path: Path) -> None:
    rows = [*GOOD[:2], GOOD[2] + ",,"]
    slow = read_motive(_take(tmp_path, rows, name="slow.csv"), time_zone="UTC")
    fast = read_motive(_take(tmp_path, GOOD, name="fast.csv"), time_zone="UTC")
    for a, b in zip(slow.streams, fast.streams, strict=True):
        assert a.stream_id == b.stream_id
        assert np.array_equal(a.t_device_ns, b.t_device_ns)
        assert all(np.array_equal(a.columns[k], b.columns[k]) for k in a.columns)
    assert _meta(slow, "empty_cells") == _meta(fast, "empty_cells") == 3


def test_frame_gaps_are_allowed(tmp_path: Path) -> None:
    rows = [GOOD[0], GOOD[1], "5,0.050000,0,0,0,1,0.1,0.2,0.3,0.0003,,,"]
    rec = read_motive(_take(tmp_path, rows), time_zone="UTC")
    assert rec.streams[0].t_device_ns.tolist() == [0, 10_000_000, 50_000_000]
    assert _meta(rec, "frame_gaps") == 1


BAD_ROWS = {
    "truncated": ("2,0.020000,0,0,0,1,0.1", "line 10", "7 fields", "truncated"),
    "non-numeric": ("2,0.020000,0,0,0,1,abc,0.2,0.3,0.0003,,,", "line 10, column 7 (cup Position X)", "'abc'", ""),
    "nan text": ("2,0.020000,0,0,0,1,0.1,nan,0.3,0.0003,,,", "line 10, column 8 (cup Position Y)", "'nan'", ""),
    "corrupt bytes": ("2,0.020000,0,0,0,1,0.1,0.2,\x00\x01,0.0003,,,", "line 10, column 9 (cup Position Z)", "", ""),
    "empty frame": (",0.020000,0,0,0,1,0.1,0.2,0.3,0.0003,,,", "line 10, column 1 (Frame)", "empty cell", ""),
    "duplicated": ("1,0.010000,0,0,0,1,0.1,0.2,0.3,0.0003,,,", "line 10", "a duplicated frame 1 after frame 1", ""),
    "backwards": ("0,0.000000,0,0,0,1,0.1,0.2,0.3,0.0003,,,", "line 10", "a backwards frame 0 after frame 1", ""),
    "time": ("2,0.030000,0,0,0,1,0.1,0.2,0.3,0.0003,,,", "line 10, column 2 (Time (Seconds))", "0.03 s", ""),
    "quaternion": ("2,0.020000,0,0,0,0.5,0.1,0.2,0.3,0.0003,,,", "line 10, cup Rotation", "norm 0.5", ""),
}


@pytest.mark.parametrize("case", sorted(BAD_ROWS))
def test_bad_rows_strict_and_lenient(tmp_path: Path, case: str) -> None:
    row, location, found, expected = BAD_ROWS[case]
    path = _take(tmp_path, [*GOOD[:2], row])
    with pytest.raises(SourceFormatError) as err:
        read_motive(path, time_zone="UTC")
    assert err.value.location == location
    assert err.value.path == path
    assert found in str(err.value.found)
    assert expected in err.value.expected
    rec = read_motive(path, time_zone="UTC", lenient=True)
    assert rec.skipped == 1
    assert rec.problems[0].startswith(f"take.csv: {location}: ")
    assert rec.streams[0].count == 2


def test_lenient_counts_every_bad_row(tmp_path: Path) -> None:
    rows = [GOOD[0]]
    rows += [f"{k},{k / 100:.6f},0,0,0,1,x,0.2,0.3,0.0001,,," for k in range(1, 31)]
    rows += ["31,0.310000,0,0,0,1,0.1,0.2,0.3,0.0001,,,", "31,0.310000,0,0,0,1,0.1,0.2,0.3,0.0001,,,", "32,0.3"]
    rec = read_motive(_take(tmp_path, rows), time_zone="UTC", lenient=True)
    assert rec.skipped == 32
    assert len(rec.problems) == MAX_LISTED_PROBLEMS
    assert rec.problems[0] == (
        "take.csv: line 9, column 7 (cup Position X): found 'x', expected a number or an empty cell"
    )
    assert rec.streams[0].t_device_ns.tolist() == [0, 310_000_000]
    assert _meta(rec, "rows_read") == 2


def test_not_a_motive_file(tmp_path: Path) -> None:
    semi = tmp_path / "semi.csv"
    semi.write_text("Format Version;1.23;Take Name;t\n\n;Type;Rigid Body\n", encoding="utf-8")
    with pytest.raises(SourceFormatError, match="semicolons") as err:
        read_motive(semi)
    assert err.value.location == "line 1"
    other = tmp_path / "other.csv"
    other.write_text("time,x,y\n0,1,2\n", encoding="utf-8")
    with pytest.raises(SourceFormatError, match="Format Version") as err:
        read_motive(other)
    assert err.value.location == "line 1"
    empty = tmp_path / "empty.csv"
    empty.write_bytes(b"")
    with pytest.raises(SourceFormatError, match="an empty file"):
        read_motive(empty)
    no_labels = _take(tmp_path, GOOD, header=[QUAT_HEADER[-1]], name="nolabels.csv")
    with pytest.raises(SourceFormatError, match="no 'Type' or 'Name' row") as err:
        read_motive(no_labels)
    assert err.value.location == "lines 2-2"
    no_axis = _take(tmp_path, GOOD, header=QUAT_HEADER[:-1], name="noaxis.csv")
    with pytest.raises(SourceFormatError, match="no row starting with 'Frame'"):
        read_motive(no_axis)
    with pytest.raises(MissingFileError):
        read_motive(tmp_path / "absent.csv")


@pytest.mark.parametrize("version", ["2.0", "1.14", "1.26", ""])
def test_unknown_format_version(tmp_path: Path, version: str) -> None:
    with pytest.raises(UnsupportedFormatError) as err:
        read_motive(_take(tmp_path, GOOD, version=version))
    assert err.value.found == f"Motive CSV format {version or '(empty)'}"


def test_bad_header_fields(tmp_path: Path) -> None:
    with pytest.raises(SourceFormatError) as err:
        read_motive(_take(tmp_path, GOOD, start="2024-01-02 03.04.05.678 XM"))
    assert err.value.location == "line 1, field 'Capture Start Time'"
    assert "'XM'" in err.value.found
    with pytest.raises(SourceFormatError) as err:
        read_motive(_take(tmp_path, GOOD, units="Inches"))
    assert err.value.location == "line 1, field 'Length Units'"
    with pytest.raises(SourceFormatError) as err:
        read_motive(_take(tmp_path, GOOD, rotation="XYX"))
    assert err.value.location == "line 1, field 'Rotation Type'"
    with pytest.raises(UsageError, match="time zone"):
        read_motive(_take(tmp_path, GOOD), time_zone="Mars/Olympus")
    with pytest.raises(UsageError, match="both map"):
        read_motive(_take(tmp_path, GOOD), rigid_bodies={"a": ("p1", "head"), "b": ("p1", "head")})


@pytest.mark.parametrize(
    ("text", "hour"),
    [
        ("2024-01-02 03.04.05.678 PM", 15),
        ("2024-01-02 12.04.05.678 AM", 0),
        ("2024-01-02 12.04.05.678 PM", 12),
        ("2024-01-02 03.04.05.678 p. m.", 15),
        ("2024-01-02 03.04.05.678 A.M.", 3),
        ("2024-01-02 03.04.05.678 下午", 15),
        ("2024-01-02 03.04.05.678 上午", 3),
        ("2024-01-02 03.04.05.678 午後", 15),
        ("2024-01-02 03.04.05.678 오후", 15),
        ("2024-01-02 03.04.05.678 DE.", 3),
        ("2024-01-02 03.04.05.678 nachm.", 15),
        ("2024-01-02 03.04.05.678 م", 15),
        ("2024-01-02 15.04.05.678", 15),
    ],
)
def test_capture_start_designators(text: str, hour: int) -> None:
    local, designator = parse_capture_start(Path("x.csv"), text)
    assert local == datetime(2024, 1, 2, hour, 4, 5, 678000)
    assert designator == (not text.endswith("678"))


def test_24_hour_start_time(tmp_path: Path) -> None:
    afternoon = read_motive(_take(tmp_path, GOOD, start="2024-01-02 15.04.05.678"), time_zone="UTC")
    assert afternoon.anchors[0].unix_ns == 1_704_207_845_678_000_000
    assert not any("24-hour" in w for w in afternoon.warnings)
    morning = read_motive(_take(tmp_path, GOOD, start="2024-01-02 09.04.05.678"), time_zone="UTC")
    assert any("24-hour" in w for w in morning.warnings)


def test_millimetres_and_centimetres(tmp_path: Path) -> None:
    mm = read_motive(_take(tmp_path, GOOD, units="Millimeters", name="mm.csv"), time_zone="UTC").streams[0]
    cm = read_motive(_take(tmp_path, GOOD, units="Centimeters", name="cm.csv"), time_zone="UTC").streams[0]
    assert mm.columns["x_m"][0] == pytest.approx(0.0003)
    assert cm.columns["x_m"][0] == pytest.approx(0.003)
    assert mm.metadata["mean_marker_error_m"] == pytest.approx(2e-7)


EULER_HEADER = [
    ",Type" + ",Rigid Body" * 6,
    ",Name" + ",cup" * 6,
    ",ID" + ',"AB12"' * 6,
    ",," + "Rotation," * 3 + "Position,Position,Position",
    "Frame,Time (Seconds),X,Y,Z,X,Y,Z",
]


def test_euler_angles_hand_worked(tmp_path: Path) -> None:
    rows = ["0,0.000000,90,0,90,0,0,0", "1,0.010000,0,30,0,0,0,0"]
    xyz = read_motive(_take(tmp_path, rows, header=EULER_HEADER, rotation="XYZ", name="xyz.csv"), time_zone="UTC")
    q = np.stack([xyz.streams[0].columns[k] for k in ("qx", "qy", "qz", "qw")], axis=1)
    # XYZ (90, 0, 90) is Rx(90°) then, about the rotated axes, Rz(90°): q = qx ⊗ qz =
    # (0.5, -0.5, 0.5, 0.5) in Motive; canonical (x, y, z) = Motive (z, x, y) gives (0.5, 0.5, -0.5).
    assert q[0] == pytest.approx([0.5, 0.5, -0.5, 0.5], abs=1e-12)
    # 30° about Motive's Y (up) is 30° about canonical Z.
    assert q[1] == pytest.approx([0, 0, np.sin(np.radians(15)), np.cos(np.radians(15))], abs=1e-12)
    zyx = read_motive(_take(tmp_path, rows, header=EULER_HEADER, rotation="ZYX", name="zyx.csv"), time_zone="UTC")
    q = np.stack([zyx.streams[0].columns[k] for k in ("qx", "qy", "qz", "qw")], axis=1)
    # ZYX with Z = 90, X = 90 is Rz(90°) then Rx(90°): qz ⊗ qx = (0.5, 0.5, 0.5, 0.5), the same canonically.
    assert q[0] == pytest.approx([0.5, 0.5, 0.5, 0.5], abs=1e-12)


def test_quaternion_mapping_matches_frames(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    q = Rotation.random(4, random_state=rng).as_quat()
    rows = [
        f"{k},{k / 100:.6f},{q[k, 0]:.6f},{q[k, 1]:.6f},{q[k, 2]:.6f},{q[k, 3]:.6f},1,2,3,0.0001,,," for k in range(4)
    ]
    rec = read_motive(_take(tmp_path, rows), time_zone="UTC")
    got = np.stack([rec.streams[0].columns[k] for k in ("qx", "qy", "qz", "qw")], axis=1)
    src = np.array([[float(v) for v in r.split(",")[2:6]] for r in rows])
    np.testing.assert_allclose(got, MOTIVE_Y_UP.quaternions(src), rtol=0, atol=1e-12)
    assert rec.streams[0].columns["x_m"][0] == 3.0


def test_header_variants_parent_row_and_timecode(tmp_path: Path) -> None:
    parent = [*QUAT_HEADER[:3], ",Parent" + "," * 11, *QUAT_HEADER[3:]]
    rec = read_motive(_take(tmp_path, GOOD, header=parent, version="1.25", name="p.csv"), time_zone="UTC")
    assert [s.count for s in rec.streams] == [3, 2]
    timecode = [QUAT_HEADER[0].replace(",Type", ",Type,"), QUAT_HEADER[1].replace(",Name", ",Name,")]
    timecode += [QUAT_HEADER[2].replace(",ID", ",ID,"), ",,," + QUAT_HEADER[3][2:]]
    timecode.append("Frame,Time (Seconds),TimeCode," + QUAT_HEADER[4].split(",", 2)[2])
    rows = [",".join([*r.split(",")[:2], "15:26:46:12.02", *r.split(",")[2:]]) for r in GOOD]
    rec = read_motive(_take(tmp_path, rows, header=timecode, version="1.24", name="tc.csv"), time_zone="UTC")
    assert [s.count for s in rec.streams] == [3, 2]
    assert rec.streams[0].columns["x_m"][0] == 0.3


def test_stream_ids_are_slugged_and_unique(tmp_path: Path) -> None:
    header = [
        ",Type" + ",Rigid Body" * 7 * 2,
        ",Name" + ",Cup 1" * 7 + ",cup_1" * 7,
        ",ID" + ',"A"' * 7 + ',"B"' * 7,
        ",," + ("Rotation," * 4 + "Position," * 3) * 2,
        "Frame,Time (Seconds)" + ",X,Y,Z,W,X,Y,Z" * 2,
    ]
    rows = ["0,0.000000" + ",0,0,0,1,1,2,3" * 2]
    rec = read_motive(_take(tmp_path, rows, header=header), time_zone="UTC")
    assert [s.stream_id for s in rec.streams] == ["motive/cup_1", "motive/cup_1_2"]
    assert rec.streams[0].metadata["motive_name"] == "Cup 1"


def test_missing_rotation_columns(tmp_path: Path) -> None:
    header = [
        ",Type" + ",Rigid Body" * 3,
        ",Name" + ",cup" * 3,
        ",ID" + ',"A"' * 3,
        ",," + "Position,Position,Position",
        "Frame,Time (Seconds),X,Y,Z",
    ]
    path = _take(tmp_path, ["0,0.000000,1,2,3"], header=header)
    with pytest.raises(SourceFormatError, match="without all of its Rotation") as err:
        read_motive(path)
    assert err.value.location == "line 7"
    assert read_motive(path, lenient=True, time_zone="UTC").streams == ()


def test_frame_times_exact(tmp_path: Path) -> None:
    frames = np.array([0, 1, 2, 3, 10**9], dtype=np.int64)
    assert motive_mod._frame_ns(frames, 120.0).tolist() == [0, 8_333_333, 16_666_667, 25_000_000, 8_333_333_333_333_333]
    assert motive_mod._frame_ns(frames[:3], 59.94).tolist() == [0, 16_683_350, 33_366_700]


def test_legacy_code_page_header(tmp_path: Path) -> None:
    path = _take(tmp_path, GOOD, start="2024-01-02 03.04.05.678 下午")
    path.write_bytes(path.read_text(encoding="utf-8").encode("gbk"))  # Motive on a Chinese Windows, not UTF-8
    rec = read_motive(path, time_zone="UTC")
    assert rec.anchors[0].unix_ns == 1_704_207_845_678_000_000
    assert _meta(rec, "capture_start_time") == "2024-01-02 03.04.05.678 下午"


def test_truncated_header(tmp_path: Path) -> None:
    full = _take(tmp_path, GOOD).read_bytes()
    cut = tmp_path / "cut.csv"
    cut.write_bytes(full[: full.index(b",Name")])
    with pytest.raises(SourceFormatError, match="no row starting with 'Frame'") as err:
        read_motive(cut)
    assert err.value.location == "lines 2-3"

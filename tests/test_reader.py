"""Reading datasets: manifest checks, projected and filtered tables, MCAP messages, video, alignment."""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as pads
import pytest
from conftest import (
    ATTACHMENT,
    HAND_START_NS,
    JOINTS,
    MOCAP_CLOCK,
    POSE_GAP_S,
    POSE_YAW_RATE,
    TRIALS_S,
    FixtureDataset,
    manifest_stream,
    pose_truth,
    read_manifest,
    write_manifest,
)

import gazelog
from gazelog.errors import (
    CorruptFileError,
    InvalidDataError,
    ManifestError,
    MissingFileError,
    NotADatasetError,
    NotFoundError,
    UnsupportedVersionError,
    UsageError,
)
from gazelog.formats.kinds import KINDS, StreamKind
from gazelog.formats.records import GazeRecord, JointStateRecord, PoseRecord
from gazelog.timebase import NS_PER_S


@pytest.fixture(scope="module")
def ds(fixture_dataset: FixtureDataset) -> gazelog.Dataset:
    return gazelog.open_dataset(fixture_dataset.root)


@pytest.fixture
def hand(fixture_dataset: FixtureDataset) -> dict[str, Any]:
    return fixture_dataset.hand


def manifest_only(fixture_dataset: FixtureDataset, tmp_path: Path) -> Path:
    root = tmp_path / "m"
    root.mkdir()
    shutil.copy(fixture_dataset.root / "gazelog.json", root / "gazelog.json")
    return root


def same(a: Any, b: Any) -> bool:
    if isinstance(a, tuple | list) or isinstance(b, tuple | list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return bool(a == b)


# -- the manifest --------------------------------------------------------------------------------
def test_folder_without_manifest_is_not_a_dataset(tmp_path: Path) -> None:
    with pytest.raises(NotADatasetError, match=r"no gazelog\.json") as info:
        gazelog.open_dataset(tmp_path)
    assert info.value.path == tmp_path
    with pytest.raises(NotADatasetError, match="not a folder"):
        gazelog.open_dataset(tmp_path / "absent")


@pytest.mark.parametrize(
    ("text", "match"),
    [("{not json", "not valid JSON"), ('{"format": "rosbag"}', "found 'rosbag'"), ("[1, 2]", "found 'list'")],
)
def test_foreign_manifest_is_not_a_dataset(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "gazelog.json").write_text(text, encoding="utf-8")
    with pytest.raises(NotADatasetError, match=match):
        gazelog.open_dataset(tmp_path)


def test_newer_major_version_is_unsupported(fixture_dataset: FixtureDataset, tmp_path: Path) -> None:
    root = manifest_only(fixture_dataset, tmp_path)
    data = read_manifest(root)
    data["format_version"] = "2.0"
    write_manifest(root, data)
    with pytest.raises(UnsupportedVersionError, match="expected major version 1") as info:
        gazelog.open_dataset(root)
    assert info.value.found == "2.0"
    assert info.value.path == root / "gazelog.json"
    assert "format version 2.0 is newer" in str(info.value)


def test_newer_minor_version_opens(fixture_dataset: FixtureDataset, tmp_path: Path) -> None:
    root = manifest_only(fixture_dataset, tmp_path)
    data = read_manifest(root)
    data["format_version"] = "1.7"
    write_manifest(root, data)
    assert gazelog.open_dataset(root).manifest.format_version == "1.7"


def _session_index(data: dict[str, Any], sid: str) -> int:
    return [s["id"] for s in data["sessions"]].index(sid)


@pytest.mark.parametrize(
    ("field", "value", "pointer_tail", "expected"),
    [
        ("sample_count", -1, "sample_count", "minimum"),
        ("kind", "eeg", "kind", "is not one of"),
        ("content_sha256", "abc", "content_sha256", "does not match"),
        ("clock", "nope", "clock", "one of the session's clocks"),
        ("participant", "p7", "participant", "a participant of the session"),
    ],
)
def test_schema_and_consistency_violations_name_the_json_pointer(
    fixture_dataset: FixtureDataset, tmp_path: Path, *, field: str, value: Any, pointer_tail: str, expected: str
) -> None:
    root = manifest_only(fixture_dataset, tmp_path)
    data = read_manifest(root)
    i = _session_index(data, "h01")
    j = [s["id"] for s in data["sessions"][i]["streams"]].index("p1/gaze")
    data["sessions"][i]["streams"][j][field] = value
    write_manifest(root, data)
    pointer = f"/sessions/{i}/streams/{j}/{pointer_tail}"
    with pytest.raises(ManifestError, match=expected) as info:
        gazelog.open_dataset(root)
    assert info.value.pointer == pointer
    assert f"at {pointer}: found {value!r}" in str(info.value)


def test_unknown_top_level_key_is_a_schema_violation(fixture_dataset: FixtureDataset, tmp_path: Path) -> None:
    root = manifest_only(fixture_dataset, tmp_path)
    data = read_manifest(root)
    data["extra"] = 1
    write_manifest(root, data)
    with pytest.raises(ManifestError, match="Additional properties") as info:
        gazelog.open_dataset(root)
    assert info.value.pointer == "/"


def test_sessions_and_streams(ds: gazelog.Dataset, fixture_dataset: FixtureDataset) -> None:
    assert [s.id for s in ds.sessions] == ["h01", "s01"]
    assert ds.study["id"] == "fixture-study"
    assert {st.id for st in ds.streams("h01")} == set(fixture_dataset.hand)
    assert [st.id for st in ds.streams(kind="pose")] == ["p1/head", "p1/head", "p1/wrist", "p2/head", "p2/wrist"]
    with pytest.raises(NotFoundError, match="no session 'zz'; available: h01, s01"):
        ds.session("zz")
    with pytest.raises(NotFoundError, match="no stream kind"):
        ds.streams(kind="eeg")
    assert "2 sessions" in repr(ds)


# -- tables ---------------------------------------------------------------------------------------
def test_table_projection_returns_only_those_columns(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    pose = hand["p1/head"]
    df = ds.table("pose", columns=["t", "x_m", "qw"], sessions=["h01"])
    assert list(df.columns) == ["t", "x_m", "qw"]
    assert df["x_m"].tolist() == pose.columns["x_m"].tolist()
    assert df["qw"].tolist() == pose.columns["qw"].tolist()
    assert (df["t"].astype("int64").to_numpy() == pose.t_ns).all()
    arrow = ds.table("pose", columns=["session", "stream"], output="arrow")
    assert arrow.column_names == ["session", "stream"]


def test_table_batches_are_the_arrow_table_read_lazily(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    pose = hand["p1/head"]
    batches = ds.table("pose", columns=["t", "x_m"], sessions=["h01"], streams=["p1/head"], output="batches")
    assert not isinstance(batches, list | pa.Table)
    table = pa.Table.from_batches(list(batches))
    assert table.column_names == ["t", "x_m"]
    assert table.column("x_m").to_pylist() == pose.columns["x_m"].tolist()
    assert sum(b.num_rows for b in ds.table("pose", streams=["nobody"], output="batches")) == 0


def test_table_dtypes(ds: gazelog.Dataset) -> None:
    df = ds.table("gaze")
    assert str(df["t"].dtype) == "datetime64[ns, UTC]"
    assert isinstance(df["stream"].dtype, pd.CategoricalDtype)
    assert df["t_device_ns"].dtype == np.int64
    assert df["eyes"].dtype == np.int64
    assert df["confidence"].dtype == np.float64
    expected = [f.name for f in KINDS[StreamKind.GAZE].arrow_schema()] + ["session"]
    assert list(df.columns) == expected
    arrow = ds.table("event", output="arrow")
    assert arrow.schema.field("t").type == pa.timestamp("ns", tz="UTC")
    assert pa.types.is_dictionary(arrow.schema.field("label").type)


def test_table_sessions_and_streams_filters(ds: gazelog.Dataset) -> None:
    counts = {(s.id, st.id): st.sample_count for s in ds.sessions for st in s.streams if st.kind == "pose"}
    df = ds.table("pose")
    assert df.groupby(["session", "stream"], observed=True).size().to_dict() == counts
    only = ds.table("pose", sessions=["s01"])
    assert set(only["session"]) == {"s01"}
    assert len(only) == sum(n for (s, _), n in counts.items() if s == "s01")
    heads = ds.table("pose", streams=["p1/head", "p2/head"])
    assert set(zip(heads["session"], heads["stream"].astype(str), strict=True)) == {
        ("h01", "p1/head"), ("s01", "p1/head"), ("s01", "p2/head")}
    assert len(ds.table("pose", streams=["nobody"])) == 0
    with pytest.raises(NotFoundError, match="no session 'x9'"):
        ds.table("pose", sessions=["x9"])


def test_table_window_is_half_open(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    t = hand["p1/pupil0"].t_ns
    df = ds.table("pupil", sessions=["h01"], start_ns=int(t[10]), stop_ns=int(t[20]))
    got = df["t"].astype("int64").to_numpy()
    assert got.tolist() == t[10:20].tolist()  # t[20], exactly at stop, is excluded
    assert df["diameter_px"].tolist() == hand["p1/pupil0"].columns["diameter_px"][10:20].tolist()
    assert len(ds.table("pupil", sessions=["h01"], start_ns=int(t[5]), stop_ns=int(t[5]))) == 0
    assert len(ds.table("pupil", sessions=["h01"], start_ns=int(t[5]), stop_ns=int(t[5]) + 1)) == 1


def test_table_tuple_and_expression_filters(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    pupil = hand["p1/pupil0"]
    eye = pupil.columns["eye_id"]
    df = ds.table("pupil", sessions=["h01"], filters=[("eye_id", "=", 1)])
    assert len(df) == int((eye == 1).sum()) > 0
    assert set(df["eye_id"]) == {1}
    assert df["t"].astype("int64").tolist() == pupil.t_ns[eye == 1].tolist()
    stop = int(pupil.t_ns[100])
    both = ds.table("pupil", sessions=["h01"], filters=[("eye_id", "=", 0), ("diameter_px", ">", 40.0)],
                    stop_ns=stop)
    want = (eye == 0) & (pupil.columns["diameter_px"] > 40.0) & (pupil.t_ns < stop)
    assert both["t"].astype("int64").tolist() == pupil.t_ns[want].tolist()
    expr = ds.table("label", filters=pads.field("cue") == "face")
    assert set(expr["cue"]) <= {"face"}
    assert len(expr) == hand["p1/labels"].columns["cue"].count("face")
    with pytest.raises(UsageError, match="filters must be"):
        ds.table("pupil", filters="eye_id == 1")


def test_table_unknown_column(ds: gazelog.Dataset) -> None:
    with pytest.raises(NotFoundError, match="no column of table 'pose' 'speed'; available: t, t_device_ns"):
        ds.table("pose", columns=["t", "speed"])
    with pytest.raises(NotFoundError, match="stream kind"):
        ds.table("eeg")


def test_table_string_and_list_columns_hold_written_values(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    ev = hand["p1/events"]
    df = ds.table("event", sessions=["h01"])
    for col in ("category", "label", "payload_json"):
        assert df[col].astype(str).tolist() == ev.columns[col]
    js = hand["robot/joints"]
    arrow = ds.table("joint_state", sessions=["h01"], output="arrow")
    assert arrow.column("effort_nm").to_pylist() == [list(v) for v in js.columns["effort_nm"]]
    assert arrow.column("position_rad").to_pylist() == [list(v) for v in js.columns["position_rad"]]


def test_table_of_a_kind_without_files_is_empty(ds: gazelog.Dataset) -> None:
    df = ds.table("label", sessions=["s01"], columns=["t", "cue"])
    assert list(df.columns) == ["t", "cue"]
    assert len(df) == 0


# -- messages --------------------------------------------------------------------------------------------
def test_messages_window_on_one_stream(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    gaze = hand["p1/gaze"]
    start, stop = int(gaze.t_ns[20]), int(gaze.t_ns[50])
    msgs = list(ds.messages("h01", streams=["p1/gaze"], start_ns=start, stop_ns=stop))
    assert [m.log_time_ns for m in msgs] == gaze.t_ns[20:50].tolist()
    for i, m in zip(range(20, 50), msgs, strict=True):
        assert (m.topic, m.stream) == ("/p1/gaze", "p1/gaze")
        assert isinstance(m.record, GazeRecord)
        assert m.record.t_ns == int(gaze.t_ns[i])
        assert m.record.t_device_ns == int(gaze.t_device_ns[i])
        for name in gaze.columns:
            assert same(getattr(m.record, name), gaze.columns[name][i].item()), (i, name)


def test_pose_messages_carry_device_time_from_the_clock_inverse(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    pose = hand["p1/head"]
    msgs = list(ds.messages("h01", streams=["p1/head"]))
    assert len(msgs) == len(pose.t_ns)
    assert all(isinstance(m.record, PoseRecord) for m in msgs)
    t_dev = np.array([m.record.t_device_ns for m in msgs], dtype=np.int64)
    assert MOCAP_CLOCK.segments[0].drift_ppm != 0
    assert MOCAP_CLOCK.segments[0].device_pivot_ns == 0
    assert np.abs(t_dev - pose.t_device_ns).max() <= 1
    assert [m.record.x_m for m in msgs] == pose.columns["x_m"].tolist()
    assert [m.record.qz for m in msgs] == pose.columns["qz"].tolist()


def test_joint_state_messages(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    js = hand["robot/joints"]
    msgs = list(ds.messages("h01", streams=["robot/joints"]))
    assert len(msgs) == len(js.t_ns)
    for i, m in enumerate(msgs):
        assert isinstance(m.record, JointStateRecord)
        assert m.record.t_device_ns == m.record.t_ns == int(js.t_ns[i])  # reference clock: identity
        assert m.record.position_rad == js.columns["position_rad"][i]
        assert m.record.effort_nm == js.columns["effort_nm"][i]


def test_messages_of_every_hand_stream_equal_the_written_records(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    custom = [sid for sid, s in hand.items() if KINDS[s.kind].is_custom_msg]
    msgs = list(ds.messages("h01", streams=custom))
    assert [m.log_time_ns for m in msgs] == sorted(m.log_time_ns for m in msgs)
    by_stream: dict[str, list[Any]] = {}
    for m in msgs:
        by_stream.setdefault(m.stream, []).append(m.record)
    assert set(by_stream) == set(custom)
    for sid in custom:
        s = hand[sid]
        recs = sorted(by_stream[sid], key=lambda r: r.t_ns)  # stable for equal times
        assert len(recs) == len(s.t_ns)
        for i, rec in enumerate(recs):
            assert type(rec) is KINDS[s.kind].record
            want = (int(s.t_ns[i]), int(s.t_device_ns[i]), *(np.asarray(s.columns[c], dtype=object)[i]
                                                            for c in KINDS[s.kind].column_names))
            assert same(tuple(rec), want), (sid, i)


def test_tf_and_tf_static_messages_decode(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    pose = hand["p1/head"]
    tf = list(ds.messages("h01", topics=["/tf"]))
    assert len(tf) == len(pose.t_ns)
    for i, m in enumerate(tf):
        assert m.stream is None
        assert m.log_time_ns == int(pose.t_ns[i])
        (tr,) = m.record.transforms
        assert (tr.header.frame_id, tr.child_frame_id) == ("world", "p1/head")
        assert tr.header.stamp.sec * NS_PER_S + tr.header.stamp.nanosec == int(pose.t_ns[i])
        assert tr.transform.translation.x == pose.columns["x_m"][i]
        assert tr.transform.rotation.w == pose.columns["qw"][i]
    (static,) = list(ds.messages("h01", topics=["/tf_static"]))
    (tr,) = static.record.transforms
    assert (tr.header.frame_id, tr.child_frame_id) == ("p1/head", "p1/world_camera_optical")
    assert (tr.transform.translation.x, tr.transform.translation.z) == (0.08, 0.02)
    assert static.log_time_ns == ds.session("h01").start_ns


def test_messages_unknown_stream(ds: gazelog.Dataset) -> None:
    with pytest.raises(NotFoundError, match="no stream in session 'h01' 'nope'"):
        list(ds.messages("h01", streams=["nope"]))


def test_mcap_metadata_and_attachments(ds: gazelog.Dataset) -> None:
    meta = ds.mcap_metadata("h01")
    assert meta["gazelog.session"]["session"] == "h01"
    assert meta["gazelog.session"]["study"] == "fixture-study"
    assert meta["rig"] == {"room": "lab 2", "tables": "1"}
    assert "gazelog.clock.mocap" in meta
    assert ds.attachments("h01") == {"calibration.json": ATTACHMENT}


# -- video -----------------------------------------------------------------------------------------------
def test_video_frames_are_decodable_jpegs_one_per_frame(ds: gazelog.Dataset) -> None:
    st = ds.session("s01").stream("p1/world")
    frames = ds.table("video_frame", sessions=["s01"], streams=["p1/world"])
    images = list(ds.video_frames("s01", "p1/world"))
    assert len(images) == st.sample_count == len(frames) > 0
    assert [im.t_ns for im in images] == frames["t"].astype("int64").tolist()
    for im in images:
        assert im.format == "jpeg"
        assert im.data[:2] == b"\xff\xd8"
        assert im.data[-2:] == b"\xff\xd9"
        img = cv2.imdecode(np.frombuffer(im.data, np.uint8), cv2.IMREAD_COLOR)
        assert img is not None
        assert img.shape == (240, 320, 3)
    # Consecutive frames differ (the scene moves).
    a, b = (cv2.imdecode(np.frombuffer(im.data, np.uint8), cv2.IMREAD_COLOR) for im in images[:2])
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 0.5
    t = [im.t_ns for im in images]
    window = list(ds.video_frames("s01", "p1/world", start_ns=t[3], stop_ns=t[6]))
    assert [im.t_ns for im in window] == t[3:6]


def test_video_frames_of_a_stream_without_video(ds: gazelog.Dataset) -> None:
    with pytest.raises(NotFoundError, match="video file"):
        list(ds.video_frames("h01", "p1/world"))


# -- damaged files -----------------------------------------------------------------------------------
def test_truncated_mcap_is_a_corrupt_file(dataset_copy: Path) -> None:
    path = dataset_copy / "sessions/h01/session.mcap"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    ds = gazelog.open_dataset(dataset_copy)
    with pytest.raises(CorruptFileError, match="corrupt or truncated file") as info:
        list(ds.messages("h01"))
    assert info.value.path == path
    assert str(path) in str(info.value)


def test_truncated_video_mcap_is_a_corrupt_file(dataset_copy: Path) -> None:
    path = dataset_copy / "sessions/s01/video/p2/world.mcap"
    data = path.read_bytes()
    path.write_bytes(data[:-100])
    ds = gazelog.open_dataset(dataset_copy)
    with pytest.raises(CorruptFileError) as info:
        list(ds.video_frames("s01", "p2/world"))
    assert info.value.path == path
    assert len(list(ds.video_frames("s01", "p1/world"))) > 0  # the other video is fine


@pytest.mark.parametrize("damage", ["truncate", "zero-footer", "flip-page-header"])
def test_corrupted_parquet_is_a_corrupt_file(dataset_copy: Path, damage: str) -> None:
    path = dataset_copy / "tables/pose/session=h01/part-0.parquet"
    data = bytearray(path.read_bytes())
    if damage == "truncate":
        data = data[: len(data) - 50]
    elif damage == "zero-footer":
        data[-200:] = bytes(200)
    else:
        # Bytes at the start of the first column chunk: the footer stays readable.
        data[4:12] = b"\xff" * 8
    path.write_bytes(bytes(data))
    ds = gazelog.open_dataset(dataset_copy)
    with pytest.raises(CorruptFileError) as info:
        ds.table("pose", sessions=["h01"])
    assert info.value.path == path
    assert str(path) in str(info.value)
    assert len(ds.table("pose", sessions=["s01"])) > 0  # other sessions' files still read


def test_corrupted_data_page_names_the_file(dataset_copy: Path) -> None:
    """Damage that only decompression notices must still name the file, not the table folder."""
    path = dataset_copy / "tables/pose/session=h01/part-0.parquet"
    orig = path.read_bytes()
    ds = gazelog.open_dataset(dataset_copy)
    named: dict[int, Path | None] = {}
    for i in range(4, len(orig) - 8, 61):
        data = bytearray(orig)
        data[i] ^= 0x5A
        path.write_bytes(bytes(data))
        try:
            ds.table("pose", sessions=["h01"], output="arrow")
        except CorruptFileError as exc:
            named[i] = exc.path
    assert len(named) > 0
    assert {i: p for i, p in named.items() if p != path} == {}


def test_missing_files(dataset_copy: Path) -> None:
    (dataset_copy / "tables/gaze/session=h01/part-0.parquet").unlink()
    (dataset_copy / "sessions/h01/session.mcap").unlink()
    ds = gazelog.open_dataset(dataset_copy)
    with pytest.raises(MissingFileError, match="table file") as info:
        ds.table("gaze")
    assert info.value.path == dataset_copy / "tables/gaze/session=h01/part-0.parquet"
    assert len(ds.table("gaze", sessions=["s01"])) > 0
    with pytest.raises(MissingFileError, match="MCAP file"):
        list(ds.messages("h01"))
    with pytest.raises(MissingFileError):
        ds.mcap_metadata("h01")


# -- aligned -------------------------------------------------------------------------------------------------
RATE = 30.0


@pytest.fixture(scope="module")
def aligned(ds: gazelog.Dataset) -> pd.DataFrame:
    start = HAND_START_NS
    return ds.aligned("h01", rate_hz=RATE, streams=["p1/head", "p1/trials", "robot/joints", "p1/gaze"],
                      start_ns=start, stop_ns=start + 4 * NS_PER_S)


def ticks_of(df: pd.DataFrame) -> np.ndarray:
    return df.index.as_unit("ns").asi8


def test_aligned_columns_and_index(aligned: pd.DataFrame) -> None:
    assert aligned.index.name == "t"
    assert str(aligned.index.dtype) == "datetime64[ns, UTC]"
    ticks = ticks_of(aligned)
    assert len(ticks) == 120
    assert ticks[0] == HAND_START_NS
    assert np.all(np.abs(np.diff(ticks) - NS_PER_S / RATE) <= 1)
    cols = set(aligned.columns)
    assert {"p1/head.x_m", "p1/head.qw", "p1/head.valid", "p1/trials.trial_id", "p1/trials.valid",
            "p1/gaze.point_z_m", "p1/gaze.eyes", "p1/gaze.valid"} <= cols
    assert {f"robot/joints.position_rad[{j}]" for j in JOINTS} <= cols
    assert all(c.split(".", 1)[0] in {"p1/head", "p1/trials", "robot/joints", "p1/gaze"} for c in cols)
    assert "p1/trials.duration_ns" not in cols


def test_aligned_valid_mask_follows_the_gap(aligned: pd.DataFrame, hand: dict[str, Any]) -> None:
    t = hand["p1/head"].t_ns
    ticks = ticks_of(aligned)
    before_gap = t[(t - HAND_START_NS) < POSE_GAP_S[0] * NS_PER_S][-1]
    after_gap = t[(t - HAND_START_NS) >= POSE_GAP_S[1] * NS_PER_S][0]
    in_gap = (ticks > before_gap) & (ticks < after_gap)
    covered = (ticks >= t[0]) & (ticks <= t[-1])
    expected = covered & ~in_gap
    assert in_gap.sum() >= 10
    assert aligned["p1/head.valid"].to_numpy().tolist() == expected.tolist()
    assert aligned["p1/head.x_m"].isna().to_numpy().tolist() == (~expected).tolist()


def test_aligned_gap_threshold(ds: gazelog.Dataset) -> None:
    start = HAND_START_NS + NS_PER_S
    gap_ns = int((POSE_GAP_S[1] - POSE_GAP_S[0]) * NS_PER_S) + 10_000_000
    wide = ds.aligned("h01", rate_hz=RATE, streams=["p1/head"], start_ns=start, stop_ns=start + 2 * NS_PER_S,
                      max_gap_ns=gap_ns + 1_000_000)
    assert wide["p1/head.valid"].all()
    narrow = ds.aligned("h01", rate_hz=RATE, streams=["p1/head"], start_ns=start, stop_ns=start + 2 * NS_PER_S,
                        max_gap_ns=gap_ns - 1_000_000)
    assert not narrow["p1/head.valid"].all()


def test_aligned_linear_position_is_exact(aligned: pd.DataFrame) -> None:
    valid = aligned["p1/head.valid"].to_numpy()
    truth = pose_truth(ticks_of(aligned))
    for k in ("x_m", "y_m", "z_m"):
        got = aligned[f"p1/head.{k}"].to_numpy()[valid]
        np.testing.assert_allclose(got, truth[k][valid], rtol=0, atol=1e-12)


def test_aligned_quaternions_are_slerped(aligned: pd.DataFrame) -> None:
    valid = aligned["p1/head.valid"].to_numpy()
    q = aligned[[f"p1/head.{k}" for k in ("qx", "qy", "qz", "qw")]].to_numpy()[valid]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, rtol=0, atol=1e-12)
    truth = pose_truth(ticks_of(aligned))
    # Constant-axis rotation: slerp interpolates the yaw angle linearly in time.
    np.testing.assert_allclose(q[:, 2], truth["qz"][valid], rtol=0, atol=1e-9)
    np.testing.assert_allclose(q[:, 3], truth["qw"][valid], rtol=0, atol=1e-9)
    angle = 2 * np.arctan2(q[:, 2], q[:, 3])
    s = (ticks_of(aligned)[valid] - HAND_START_NS) / NS_PER_S
    np.testing.assert_allclose(angle, POSE_YAW_RATE * s, rtol=0, atol=1e-9)


def test_aligned_trial_columns_only_inside_trials(aligned: pd.DataFrame) -> None:
    s = (ticks_of(aligned) - HAND_START_NS) / NS_PER_S
    inside = np.zeros(len(s), dtype=bool)
    ids = np.full(len(s), None, dtype=object)
    for k, (a, d) in enumerate(TRIALS_S):
        m = (s >= a) & (s < a + d)
        inside |= m
        ids[m] = f"p1-t00{k}"
    assert aligned["p1/trials.valid"].to_numpy().tolist() == inside.tolist()
    got = aligned["p1/trials.trial_id"]
    assert got.notna().to_numpy().tolist() == inside.tolist()
    assert got[inside].tolist() == ids[inside].tolist()
    assert set(aligned["p1/trials.action"][inside]) == {"handover", "pick_and_place"}


def test_aligned_nan_payloads_do_not_invalidate_gaze(aligned: pd.DataFrame) -> None:
    assert aligned["p1/gaze.point_z_m"].isna().any()
    inside = ticks_of(aligned) <= HAND_START_NS + 199 * NS_PER_S // 60
    assert aligned["p1/gaze.valid"].to_numpy()[inside].all()


def test_aligned_rejects_an_empty_window(ds: gazelog.Dataset) -> None:
    with pytest.raises(InvalidDataError, match="non-empty window"):
        ds.aligned("h01", rate_hz=10, start_ns=HAND_START_NS, stop_ns=HAND_START_NS)


def test_aligned_labels_sharing_a_time_hold_the_last_written(ds: gazelog.Dataset, hand: dict[str, Any]) -> None:
    lab = hand["p1/labels"]
    t = lab.t_ns
    assert t[1] == t[2] < t[3]
    df = ds.aligned("h01", rate_hz=1000, streams=["p1/labels"], start_ns=int(t[2]), stop_ns=int(t[3]))
    assert len(df) > 0
    assert df["p1/labels.valid"].all()
    assert set(df["p1/labels.frame_index"]) == {int(lab.columns["frame_index"][2])}
    assert set(df["p1/labels.source"]) == {lab.columns["source"][2]}


def test_fixture_manifest_helpers(fixture_dataset: FixtureDataset) -> None:
    data = read_manifest(fixture_dataset.root)
    st = manifest_stream(data, "h01", "p1/head")
    assert st["sample_count"] == len(fixture_dataset.hand["p1/head"].t_ns)

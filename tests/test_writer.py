"""The dataset writer: input rules raise before anything is written, commits are atomic."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import (
    STUDY,
    StreamArrays,
    build_stream,
    read_manifest,
    snapshot,
)

import gazelog
from gazelog.errors import InvalidDataError, NotADatasetError, NotFoundError, SessionExistsError, UsageError
from gazelog.formats import commit as commit_module
from gazelog.formats import session_files as session_files_module
from gazelog.formats.content import content_digest
from gazelog.formats.kinds import KINDS, StreamKind
from gazelog.formats.validate import validate_dataset
from gazelog.formats.writer import STAGING, DatasetWriter, SessionWriter
from gazelog.synthetic import world_images

N = 60


def base_streams(seed: int = 1) -> list[StreamArrays]:
    return [
        build_stream(StreamKind.POSE, N, seed, stream_id="p1/head", participant="p1"),
        build_stream(StreamKind.GAZE, N, seed + 1, stream_id="p1/gaze", participant="p1"),
    ]


def make_dataset(tmp_path: Path, sessions: tuple[str, ...] = ("base",)) -> Path:
    root = tmp_path / "ds"
    with DatasetWriter(root, study=STUDY) as w:
        for sid in sessions:
            with w.session(sid, participants=["p1"]) as sw:
                for s in base_streams():
                    s.add_to(sw)
    return root


@pytest.fixture
def root(tmp_path: Path) -> Path:
    return make_dataset(tmp_path)


def assert_untouched(root: Path, before: dict[str, str]) -> None:
    assert snapshot(root) == before
    assert not (root / STAGING).exists()


# -- input rules -----------------------------------------------------------------------------------
Mutator = Callable[[StreamArrays], None]


def _set(col: str, i: int, value: Any) -> Mutator:
    def f(s: StreamArrays) -> None:
        arr = s.columns[col]
        if isinstance(arr, np.ndarray):
            arr = arr.astype(type(value)) if isinstance(value, float) and arr.dtype.kind in "iu" else arr.copy()
            arr[i] = value
        else:
            arr = list(arr)
            arr[i] = value
        s.columns[col] = arr
    return f


def _repeat_time(i: int) -> Mutator:
    def f(s: StreamArrays) -> None:
        s.t_ns = s.t_ns.copy()
        s.t_ns[i] = s.t_ns[i - 1]
    return f


def _time_back(i: int) -> Mutator:
    def f(s: StreamArrays) -> None:
        s.t_ns = s.t_ns.copy()
        s.t_ns[i] = s.t_ns[i - 1] - 1
    return f


def _scale_quat(i: int) -> Mutator:
    def f(s: StreamArrays) -> None:
        for k in ("qx", "qy", "qz", "qw"):
            s.columns[k] = s.columns[k].copy()
            s.columns[k][i] *= 1.001
    return f


def _drop(col: str) -> Mutator:
    return lambda s: s.columns.pop(col)


def _extra(col: str) -> Mutator:
    return lambda s: s.columns.__setitem__(col, np.zeros(len(s.t_ns)))


def _shorten(col: str) -> Mutator:
    return lambda s: s.columns.__setitem__(col, s.columns[col][:-1])


def _info(**kw: Any) -> Mutator:
    return lambda s: s.info.update(kw)


def _id(value: str) -> Mutator:
    return lambda s: setattr(s, "stream_id", value)


def _frame_index_repeat(i: int) -> Mutator:
    def f(s: StreamArrays) -> None:
        fi = s.columns["frame_index"].copy()
        fi[i] = fi[i - 1]
        s.columns["frame_index"] = fi
    return f


def _device_times(n: int) -> Mutator:
    return lambda s: setattr(s, "t_device_ns", s.t_device_ns[:n])


def _float_times(s: StreamArrays) -> None:
    s.t_ns = s.t_ns.astype(np.float64)


def _negative_time(s: StreamArrays) -> None:
    s.t_ns = s.t_ns - s.t_ns[0] - 1


RULES: list[tuple[str, StreamKind, Mutator, str]] = [
    ("repeated sample time", StreamKind.POSE, _repeat_time(5),
     r"'new/s' t_ns\[5\]: found .* after .*strictly increasing"),
    ("event time going back", StreamKind.EVENT, _time_back(4), r"t_ns\[4\]: .*non-decreasing"),
    ("float times", StreamKind.POSE, _float_times, r"int64 nanoseconds"),
    ("negative time", StreamKind.POSE, _negative_time, r"t_ns\[0\]"),
    ("nan in pose", StreamKind.POSE, _set("x_m", 7, float("nan")),
     r"column 'x_m'\[7\]: found nan, expected a finite number$"),
    ("inf in gaze", StreamKind.GAZE, _set("norm_x", 3, float("inf")), r"column 'norm_x'\[3\].*finite number or NaN"),
    ("non-unit quaternion", StreamKind.POSE, _scale_quat(3), r"quaternion\[3\]: found norm 1\.001"),
    ("confidence above 1", StreamKind.GAZE, _set("confidence", 2, 1.5), r"column 'confidence'\[2\]: found 1\.5"),
    ("confidence below 0", StreamKind.BLINK, _set("confidence", 1, -0.01), r"column 'confidence'\[1\]"),
    ("unknown cue", StreamKind.LABEL, _set("cue", 1, "banana"), r"column 'cue'\[1\]: found banana, expected one of"),
    ("missing column", StreamKind.GAZE, _drop("eyes"), r"missing \['eyes'\], unexpected \[\]"),
    ("extra column", StreamKind.POSE, _extra("speed_m_s"), r"missing \[\], unexpected \['speed_m_s'\]"),
    ("short column", StreamKind.POSE, _shorten("y_m"), r"column 'y_m': found dtype float64, shape \(59,\)"),
    ("short string column", StreamKind.EVENT, _shorten("label"), r"column 'label': found 59 values"),
    ("short device times", StreamKind.POSE, _device_times(10), r"t_device_ns: .*shape \(10,\)"),
    ("uppercase stream id", StreamKind.POSE, _id("P1/Head"), r"stream id: found 'P1/Head'"),
    ("leading slash stream id", StreamKind.POSE, _id("/p1/head"), r"stream id"),
    ("empty segment stream id", StreamKind.POSE, _id("p1//head"), r"stream id"),
    ("bad frame id", StreamKind.POSE, _info(frame_id="has space"), r"frame ids: found frame 'has space'"),
    ("bad child frame id", StreamKind.POSE, _info(child_frame_id="a b"), r"frame ids: .*child 'a b'"),
    ("participant not in session", StreamKind.POSE, _info(participant="p9"), r"participant: found 'p9'"),
    ("negative duration", StreamKind.EVENT, _set("duration_ns", 0, -1), r"column 'duration_ns'\[0\]: found -1"),
    ("frame index not increasing", StreamKind.VIDEO_FRAME, _frame_index_repeat(4), r"column 'frame_index'\[4\]"),
    ("zero frame width", StreamKind.VIDEO_FRAME, _set("width_px", 0, 0), r"column 'width_px'\[0\]"),
    ("joint list too short", StreamKind.JOINT_STATE, _set("position_rad", 2, (1.0, 2.0)),
     r"column 'position_rad'\[2\]: found 2 values, expected 3 \(one per joint\) or 0"),
    ("no joint names", StreamKind.JOINT_STATE, _info(joints=()), r"joints: found none"),
    ("eye id 2", StreamKind.PUPIL, _set("eye_id", 6, 2), r"column 'eye_id'\[6\]"),
    ("eyes mask 4", StreamKind.GAZE, _set("eyes", 0, 4), r"column 'eyes'\[0\]"),
    ("non-unit ray", StreamKind.GAZE_RAY, _set("direction_x", 0, 3.0), r"direction norm\[0\]"),
    ("NUL in string", StreamKind.TRIAL, _set("action", 1, "a\x00b"), r"column 'action'\[1\].*without NUL"),
    ("string column of numbers", StreamKind.TRIAL, _set("condition", 0, 5), r"column 'condition'\[0\]: found 5"),
    ("no device", StreamKind.POSE, _info(device=""), r"device"),
    ("zero rate", StreamKind.POSE, _info(rate_hz=0.0), r"rate_hz"),
]


@pytest.mark.parametrize(("kind", "mutate", "match"), [r[1:] for r in RULES], ids=[r[0] for r in RULES])
def test_input_rule_raises_before_anything_is_written(
    root: Path, kind: StreamKind, mutate: Mutator, match: str
) -> None:
    before = snapshot(root)
    good = build_stream(kind, N, 5, stream_id="new/s", participant="p1")
    bad = build_stream(kind, N, 5, stream_id="new/s", participant="p1")
    mutate(bad)
    with DatasetWriter(root) as w:
        sw = w.session("new", participants=["p1"])
        with pytest.raises(InvalidDataError, match=match):
            bad.add_to(sw)
        assert_untouched(root, before)
        good.add_to(sw)  # the same stream without the fault is accepted
        assert_untouched(root, before)
    assert "new" not in {s.id for s in gazelog.open_dataset(root).sessions}


def test_unknown_kind_raises_not_found(root: Path) -> None:
    before = snapshot(root)
    with DatasetWriter(root) as w:
        sw = w.session("new", participants=["p1"])
        with pytest.raises(NotFoundError, match=r"no stream kind 'eeg'; available: pose, point, gaze"):
            sw.add_stream("eeg", "p1/eeg", np.arange(3), {}, device="d", clock="reference")
    assert_untouched(root, before)


def test_unknown_clock_raises_when_the_stream_is_added(root: Path) -> None:
    before = snapshot(root)
    with DatasetWriter(root) as w:
        sw = w.session("new", participants=["p1"])
        with pytest.raises(InvalidDataError, match=r"stream 'p1/head' clock: found 'lab-pc'"):
            build_stream(StreamKind.POSE, N, 3, stream_id="p1/head", clock="lab-pc").add_to(sw)
    assert_untouched(root, before)


def test_a_stream_cannot_take_the_tf_topics(root: Path) -> None:
    """Stream ids ``tf`` and ``tf_static`` would share a topic with the derived /tf channels."""
    before = snapshot(root)
    with DatasetWriter(root) as w:
        sw = w.session("new", participants=["p1"])
        for sid in ("tf", "tf_static"):
            with pytest.raises(InvalidDataError, match=rf"stream '{sid}' topic: found /{sid}, expected a topic other"):
                build_stream(StreamKind.POSE, N, 3, stream_id=sid).add_to(sw)
    assert_untouched(root, before)


def test_other_session_level_rules(root: Path) -> None:
    before = snapshot(root)
    with DatasetWriter(root) as w:
        with pytest.raises(InvalidDataError, match="session id"):
            w.session("bad id")
        sw = w.session("new", participants=["p1"])
        with pytest.raises(InvalidDataError, match="no streams"):
            sw.commit()
        build_stream(StreamKind.POSE, N, 3, stream_id="p1/head").add_to(sw)
        with pytest.raises(InvalidDataError, match="not yet used"):
            build_stream(StreamKind.POSE, N, 4, stream_id="p1/head").add_to(sw)
        with pytest.raises(InvalidDataError, match="unit xyzw quaternion"):
            sw.add_static_transform("a", "b", (0, 0, 0), (0, 0, 0, 2))
        with pytest.raises(InvalidDataError, match="3 finite translation values"):
            sw.add_static_transform("a", "b", (0, 0), (0, 0, 0, 1))
        with pytest.raises(InvalidDataError, match="gaze_stream: found 'p1/head'"):
            sw.add_video("p1/world", np.arange(3) + 10**18, np.arange(3), width_px=8, height_px=8,
                         images=[b"x"] * 3, gaze_stream="p1/head", device="cam", clock="reference")
    assert_untouched(root, before)


def test_exception_inside_session_block_writes_nothing(root: Path) -> None:
    before = snapshot(root)

    def convert(w: DatasetWriter) -> None:
        with w.session("new", participants=["p1"]) as sw:
            build_stream(StreamKind.POSE, N, 3, stream_id="p1/head").add_to(sw)
            raise RuntimeError("converter failed")

    with DatasetWriter(root) as w:
        with pytest.raises(RuntimeError, match="converter failed"):
            convert(w)
        assert_untouched(root, before)
    assert_untouched(root, before)


# -- sessions ----------------------------------------------------------------------------------------
def test_written_values_and_manifest(root: Path) -> None:
    ds = gazelog.open_dataset(root)
    s = ds.session("base")
    pose, gaze = base_streams()
    st = s.stream("p1/head")
    assert (st.kind, st.topic, st.sample_count, st.participant) == ("pose", "/p1/head", N, "p1")
    assert st.start_ns == int(pose.t_ns[0])
    assert st.stop_ns == int(pose.t_ns[-1]) + 1
    assert st.units == {"x_m": "m", "y_m": "m", "z_m": "m"}
    assert st.content_sha256 == content_digest(KINDS[StreamKind.POSE], pose.t_ns, pose.columns)
    assert st.measured_rate_hz == pytest.approx(100.0, rel=1e-9)
    assert s.start_ns == min(pose.t_ns[0], gaze.t_ns[0])
    assert s.stop_ns == max(pose.t_ns[-1], gaze.t_ns[-1]) + 1
    assert {f["path"] for f in s.files} == {
        "sessions/base/session.mcap", "tables/pose/session=base/part-0.parquet",
        "tables/gaze/session=base/part-0.parquet"}
    df = ds.table("gaze", sessions=["base"])
    assert np.array_equal(df["point_x_m"].to_numpy(), gaze.columns["point_x_m"], equal_nan=True)
    assert df["t_device_ns"].tolist() == gaze.t_device_ns.tolist()
    assert validate_dataset(root).ok


def test_existing_session_needs_overwrite(root: Path) -> None:
    before = snapshot(root)
    with DatasetWriter(root) as w:
        with pytest.raises(SessionExistsError, match="'base' is already in the dataset") as info:
            w.session("base", participants=["p1"])
        assert info.value.exit_code == 3
        assert w.has_session("base")
        assert not w.has_session("other")
    assert_untouched(root, before)


def test_overwrite_replaces_data_and_drops_old_kinds(tmp_path: Path) -> None:
    root = make_dataset(tmp_path, sessions=("base", "keep"))
    keep_files = {k: v for k, v in snapshot(root).items() if "keep" in k}
    new_pose = build_stream(StreamKind.POSE, 30, 99, stream_id="p1/head", participant="p1")
    with DatasetWriter(root) as w, w.session("base", participants=["p1"], overwrite=True) as sw:
        new_pose.add_to(sw)
        build_stream(StreamKind.EVENT, 5, 98, stream_id="p1/notes").add_to(sw)
    assert not (root / "tables/gaze/session=base").exists()
    assert (root / "tables/gaze/session=keep/part-0.parquet").is_file()
    assert (root / "tables/event/session=base/part-0.parquet").is_file()
    ds = gazelog.open_dataset(root)
    s = ds.session("base")
    assert sorted(st.id for st in s.streams) == ["p1/head", "p1/notes"]
    assert sorted(f.get("kind", "") for f in s.files) == ["", "event", "pose"]
    df = ds.table("pose", sessions=["base"])
    assert df["x_m"].tolist() == new_pose.columns["x_m"].tolist()
    assert len(ds.table("gaze", sessions=["base"])) == 0
    assert len(ds.table("gaze", sessions=["keep"])) == N
    assert {k: v for k, v in snapshot(root).items() if "keep" in k} == keep_files
    report = validate_dataset(root)
    assert report.ok
    assert report.warnings == []


@pytest.mark.parametrize("overwrite", [True, False], ids=["overwrite", "new-session"])
def test_failure_while_saving_manifest_restores_everything(
    root: Path, monkeypatch: pytest.MonkeyPatch, overwrite: bool
) -> None:
    before = snapshot(root)
    manifest_bytes = (root / "gazelog.json").read_bytes()

    def boom(*args: Any, **kwargs: Any) -> None:
        raise OSError("disk full while saving the manifest")

    monkeypatch.setattr(commit_module, "save_manifest", boom)
    sid = "base" if overwrite else "new"
    with DatasetWriter(root) as w:
        sw = w.session(sid, participants=["p1"], overwrite=overwrite)
        build_stream(StreamKind.POSE, 20, 50, stream_id="p1/head").add_to(sw)
        build_stream(StreamKind.LABEL, 20, 51, stream_id="p1/labels").add_to(sw)
        with pytest.raises(OSError, match="disk full"):
            sw.commit()
        assert sw.committed is None
    assert_untouched(root, before)
    assert (root / "gazelog.json").read_bytes() == manifest_bytes
    assert not (root / "tables/label").exists() or not any((root / "tables/label").rglob("*.parquet"))
    monkeypatch.undo()
    assert validate_dataset(root).ok


def test_failure_while_writing_tables_leaves_nothing(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    before = snapshot(root)
    calls: list[str] = []
    real = session_files_module.write_table

    def fail_second(table: Any, spec: Any, path: Path) -> None:
        calls.append(spec.kind.value)
        if len(calls) == 2:
            raise RuntimeError("injected failure in write_table")
        real(table, spec, path)

    monkeypatch.setattr(session_files_module, "write_table", fail_second)
    with DatasetWriter(root) as w:
        sw = w.session("base", participants=["p1"], overwrite=True)
        for s in base_streams(seed=40):
            s.add_to(sw)
        with pytest.raises(RuntimeError, match="injected failure"):
            sw.commit()
    assert calls == ["gaze", "pose"]
    assert_untouched(root, before)


def _video_session(sw: SessionWriter, images: Any, n: int = 12) -> None:
    t = 10**18 + np.arange(n, dtype=np.int64) * 33_333_333
    sw.add_video("p1/world", t, np.arange(n), width_px=320, height_px=240, images=images, device="cam",
                 clock="reference", rate_hz=30.0)


def _raising_images(n_ok: int) -> Iterator[bytes]:
    t = np.arange(n_ok, dtype=np.int64) * 33_333_333
    yield from world_images(t, seed=3)
    raise RuntimeError("camera file ended early")


@pytest.mark.parametrize(
    ("images", "error", "match"),
    [
        (lambda: _raising_images(5), RuntimeError, "camera file ended early"),
        (lambda: iter([b"\xff\xd8\xff\xd9"] * 7), InvalidDataError, r"found 7 images, expected 12, one per frame"),
        (lambda: iter([b"\xff\xd8\xff\xd9"] * 13), InvalidDataError, "more images than frames"),
    ],
    ids=["iterator-raises", "too-few", "too-many"],
)
def test_video_image_failures_leave_nothing(root: Path, images: Callable[[], Any], error: type[Exception],
                                            match: str) -> None:
    before = snapshot(root)
    with DatasetWriter(root) as w:
        sw = w.session("vid", participants=["p1"])
        build_stream(StreamKind.POSE, 20, 50, stream_id="p1/head").add_to(sw)
        _video_session(sw, images())
        with pytest.raises(error, match=match):
            sw.commit()
    assert_untouched(root, before)


def test_video_images_are_consumed_lazily_at_commit(root: Path) -> None:
    consumed: list[int] = []

    def images() -> Iterator[bytes]:
        t = np.arange(12, dtype=np.int64) * 33_333_333
        for i, img in enumerate(world_images(t, seed=4)):
            consumed.append(i)
            yield img

    with DatasetWriter(root) as w:
        sw = w.session("vid", participants=["p1"])
        _video_session(sw, images())
        assert consumed == []
        info = sw.commit()
    assert consumed == list(range(12))
    assert info.stream("p1/world").video == "sessions/vid/video/p1/world.mcap"
    with pytest.raises(UsageError, match="already committed"):
        sw.commit()


def test_new_dataset_refuses_a_non_empty_folder(tmp_path: Path) -> None:
    target = tmp_path / "stuff"
    target.mkdir()
    (target / "notes.txt").write_text("keep me", encoding="utf-8")
    with pytest.raises(NotADatasetError, match="not an empty folder or a gazelog dataset") as info:
        DatasetWriter(target, study=STUDY)
    assert info.value.path == target
    assert [p.name for p in target.iterdir()] == ["notes.txt"]
    a_file = tmp_path / "file.bin"
    a_file.write_bytes(b"x")
    with pytest.raises(NotADatasetError):
        DatasetWriter(a_file, study=STUDY)
    assert a_file.read_bytes() == b"x"


def test_new_dataset_needs_study_and_keeps_it(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="study metadata"):
        DatasetWriter(tmp_path / "a", study={"id": "x"})
    assert not (tmp_path / "a").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    with DatasetWriter(empty, study=STUDY) as w, w.session("s1") as sw:
        build_stream(StreamKind.EVENT, 3, 3, stream_id="notes").add_to(sw)
    m = read_manifest(empty)
    assert (m["format"], m["format_version"], m["study"]) == ("gazelog", "1.1", STUDY)
    assert m["created_by"] == f"gazelog {gazelog.__version__}"
    with pytest.raises(UsageError, match="cannot change it"):
        DatasetWriter(empty, study={"id": "other", "name": "x"})
    DatasetWriter(empty, study=dict(STUDY))  # the same study is fine


def test_two_sessions_and_participants(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    with DatasetWriter(root, study=STUDY, participants=[{"id": "p1", "metadata": {"age": 31}}]) as w:
        with w.session("s1", participants=["p1"]) as sw:
            build_stream(StreamKind.POSE, 20, 1, stream_id="p1/head", participant="p1").add_to(sw)
        with w.session("s2", participants=["p1", "p2"], metadata={"room": "B"}) as sw:
            build_stream(StreamKind.POSE, 25, 2, stream_id="p2/head", participant="p2").add_to(sw)
    data = read_manifest(root)
    assert data["participants"] == [{"id": "p1", "metadata": {"age": 31}}, {"id": "p2", "metadata": {}}]
    assert [s["id"] for s in data["sessions"]] == ["s1", "s2"]
    assert data["sessions"][1]["metadata"] == {"room": "B"}
    ds = gazelog.open_dataset(root)
    df = ds.table("pose")
    assert df.groupby("session").size().to_dict() == {"s1": 20, "s2": 25}
    assert validate_dataset(root).ok
    # A third writer adds nobody twice.
    with DatasetWriter(root, participants=["p1", "p3"]) as w, w.session("s3", participants=["p3"]) as sw:
        build_stream(StreamKind.EVENT, 3, 3, stream_id="notes").add_to(sw)
    ids = [p["id"] for p in read_manifest(root)["participants"]]
    assert ids == ["p1", "p2", "p3"]


def test_manifest_records_provenance_and_clocks(root: Path) -> None:
    src = root.parent / "source.csv"
    src.write_bytes(b"t,x\n0,1\n")
    with DatasetWriter(root) as w, w.session("prov", participants=["p1"], converter="test.conv",
                                             converter_version="9.9", options={"flag": True, "obj": [1]}) as sw:
        build_stream(StreamKind.POSE, 10, 1, stream_id="p1/head").add_to(sw)
        sw.add_source(src, role="raw")
    s = next(x for x in read_manifest(root)["sessions"] if x["id"] == "prov")
    prov = s["provenance"]
    assert (prov["converter"], prov["converter_version"]) == ("test.conv", "9.9")
    assert prov["options"] == {"flag": True, "obj": "[1]"}
    assert prov["sources"][0]["size_bytes"] == 8
    assert prov["sources"][0]["role"] == "raw"
    assert [c["id"] for c in s["clocks"]] == ["reference"]
    assert json.dumps(s)  # plain JSON all the way down

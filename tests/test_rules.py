"""Rules added recently: manifest versioning and consistency, writer input rules, validator checks,
the content digest's definition, and untruncated ``gazelog info`` output."""

from __future__ import annotations

import copy
import hashlib
import io
import math
import shutil
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import STUDY, build_stream, read_manifest, refresh_file_entry, sample_times, write_manifest
from mcap.reader import make_reader
from mcap.writer import Writer

import gazelog
from gazelog.cli import main
from gazelog.clock import ClockModel, ClockSegment
from gazelog.errors import InvalidDataError, ManifestError, UnsupportedVersionError
from gazelog.formats.kinds import StreamKind
from gazelog.formats.validate import ValidationReport, validate_dataset
from gazelog.formats.writer import STAGING, DatasetWriter, SessionWriter
from gazelog.synthetic import START_NS, write_synthetic_session
from gazelog.timebase import NS_PER_S

#: A stream id longer than 30 characters (for the ``gazelog info`` test).
LONG_ID = "robot/left_arm/joint_states_filtered"
LONG_DEVICE = "Franka Emika Panda (libfranka 0.13.3)"
POSE_TABLE = "tables/pose/session=s01/part-0.parquet"
EVENT_TABLE = "tables/event/session=s01/part-0.parquet"
SESSION_MCAP = "sessions/s01/session.mcap"
#: ``builtin_interfaces/Time`` holds int32 seconds: the last representable nanosecond.
LAST_NS = 2**31 * NS_PER_S - 1


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """s01: the 2-s synthetic session plus a joint_state stream with a long id and an event stream."""
    root = tmp_path_factory.mktemp("rules") / "ds"
    with DatasetWriter(root, study=STUDY) as w, w.session("s01", participants=["p1", "p2"]) as sw:
        write_synthetic_session(sw, duration_s=2, seed=3, video=False)
        build_stream(StreamKind.JOINT_STATE, 30, 4, stream_id=LONG_ID, start_ns=START_NS,
                     device=LONG_DEVICE).add_to(sw)
        build_stream(StreamKind.EVENT, 6, 5, stream_id="p1/notes", start_ns=START_NS, participant="p1").add_to(sw)
    assert validate_dataset(root).problems == []
    return root


@pytest.fixture
def ds(base: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "copy"
    shutil.copytree(base, dst)
    return dst


def session0(data: dict[str, Any]) -> dict[str, Any]:
    s: dict[str, Any] = data["sessions"][0]
    return s


def stream_index(data: dict[str, Any], stream_id: str) -> int:
    return next(j for j, st in enumerate(session0(data)["streams"]) if st["id"] == stream_id)


def errors_for(report: ValidationReport, file: str) -> list[str]:
    return [p.message for p in report.errors if p.file == file]


# -- manifest versioning -------------------------------------------------------------------------
def _with_extra_fields(root: Path, version: str, *, in_session: bool = True, in_stream: bool = True) -> dict[str, Any]:
    data = read_manifest(root)
    data["format_version"] = version
    s = session0(data)
    if in_session:
        s["recorded_by"] = "a newer gazelog"
    if in_stream:
        s["streams"][stream_index(data, "p1/head")]["exposure_us"] = 250
    write_manifest(root, data)
    return data


def test_newer_minor_version_with_unknown_fields_loads(ds: Path) -> None:
    before = gazelog.open_dataset(ds).table("pose", sessions=["s01"])
    _with_extra_fields(ds, "1.7")
    opened = gazelog.open_dataset(ds)
    assert opened.manifest.format_version == "1.7"
    assert opened.session("s01").stream("p1/head").sample_count == 240
    after = opened.table("pose", sessions=["s01"])
    assert len(after) == len(before) > 0
    assert after.equals(before)


def test_writer_refuses_to_extend_a_newer_minor_version(ds: Path) -> None:
    """A writer would drop the newer version's fields it does not know when it rewrites the manifest."""
    _with_extra_fields(ds, "1.7")
    before = (ds / "gazelog.json").read_bytes()
    with pytest.raises(UnsupportedVersionError, match=r"format version 1\.7 is newer .* add sessions to it") as info:
        DatasetWriter(ds)
    assert info.value.action == "add sessions to"
    assert (ds / "gazelog.json").read_bytes() == before


def test_failed_first_commit_removes_the_folders_it_created(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from gazelog.formats import commit

    def boom(*args: Any, **kwargs: Any) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(commit, "save_manifest", boom)
    root = tmp_path / "a" / "b" / "ds"
    with DatasetWriter(root, study=STUDY) as w:
        sw = w.session("s01", participants=["p1"])
        build_stream(StreamKind.POSE, 20, 1, stream_id="p1/head", start_ns=START_NS).add_to(sw)
        with pytest.raises(RuntimeError, match="boom"):
            sw.commit()
    assert not (tmp_path / "a").exists()


def test_unknown_fields_in_the_current_version_are_errors(ds: Path) -> None:
    _with_extra_fields(ds, "1.0")
    with pytest.raises(ManifestError, match=r"at /sessions/0: .*'recorded_by' was unexpected") as info:
        gazelog.open_dataset(ds)
    assert info.value.pointer == "/sessions/0"


def test_unknown_stream_field_in_the_current_version_names_the_stream(ds: Path) -> None:
    data = _with_extra_fields(ds, "1.0", in_session=False)
    pointer = f"/sessions/0/streams/{stream_index(data, 'p1/head')}"
    with pytest.raises(ManifestError, match=rf"at {pointer}: .*'exposure_us' was unexpected") as info:
        gazelog.open_dataset(ds)
    assert info.value.pointer == pointer


def test_newer_major_version_is_unsupported(ds: Path) -> None:
    _with_extra_fields(ds, "2.0", in_session=False, in_stream=False)
    with pytest.raises(UnsupportedVersionError, match=r"format version 2\.0 is newer") as info:
        gazelog.open_dataset(ds)
    assert (info.value.found, info.value.supported) == ("2.0", "1")


# -- manifest consistency --------------------------------------------------------------------------
Edit = Callable[[dict[str, Any]], str]


def _mcap_not_listed(data: dict[str, Any]) -> str:
    s = session0(data)
    s["files"] = [f for f in s["files"] if f["role"] != "mcap"]
    return "/sessions/0/mcap"


def _kind_without_table(data: dict[str, Any]) -> str:
    s = session0(data)
    s["files"] = [f for f in s["files"] if f.get("kind") != "gaze"]
    j = next(j for j, st in enumerate(s["streams"]) if st["kind"] == "gaze")
    return f"/sessions/0/streams/{j}/kind"


def _video_not_listed(data: dict[str, Any]) -> str:
    j = stream_index(data, "p1/world")
    session0(data)["streams"][j]["video"] = "sessions/s01/video/p1/world.mcap"
    return f"/sessions/0/streams/{j}/video"


def _derived_from_unknown(data: dict[str, Any]) -> str:
    j = stream_index(data, "p1/gaze")
    session0(data)["streams"][j]["derived_from"] = ["p1/pupil0", "p1/ghost"]
    return f"/sessions/0/streams/{j}/derived_from"


def _duplicate_clock(data: dict[str, Any]) -> str:
    clocks = session0(data)["clocks"]
    clocks.append(copy.deepcopy(clocks[0]))
    return "/sessions/0/clocks"


def _overlapping_segments(data: dict[str, Any]) -> str:
    clocks = session0(data)["clocks"]
    k = next(k for k, c in enumerate(clocks) if c["id"] == "motive")
    (seg,) = clocks[k]["segments"]
    clocks[k]["segments"].append(dict(seg, sync_start_ns=seg["sync_stop_ns"] - 1, sync_stop_ns=seg["sync_stop_ns"] + 5))
    return f"/sessions/0/clocks/{k}/segments/1"


def _joint_state_without_joints(data: dict[str, Any]) -> str:
    j = stream_index(data, LONG_ID)
    del session0(data)["streams"][j]["joints"]
    return f"/sessions/0/streams/{j}/joints"


CONSISTENCY = [_mcap_not_listed, _kind_without_table, _video_not_listed, _derived_from_unknown, _duplicate_clock,
               _overlapping_segments, _joint_state_without_joints]


@pytest.mark.parametrize("edit", CONSISTENCY, ids=[f.__name__.strip("_") for f in CONSISTENCY])
def test_consistency_rule_is_a_manifest_error(ds: Path, edit: Edit) -> None:
    gazelog.open_dataset(ds)  # the unedited copy is fine
    data = read_manifest(ds)
    pointer = edit(data)
    write_manifest(ds, data)
    with pytest.raises(ManifestError) as info:
        gazelog.open_dataset(ds)
    assert info.value.pointer == pointer
    assert f"at {pointer}: " in str(info.value)
    report = validate_dataset(ds)
    assert not report.ok
    assert pointer in report.errors[0].message


# -- writer rules ------------------------------------------------------------------------------------
def _pose_cols(n: int) -> dict[str, Any]:
    return {"x_m": np.linspace(0, 1, n), "y_m": np.zeros(n), "z_m": np.ones(n),
            "qx": np.zeros(n), "qy": np.zeros(n), "qz": np.zeros(n), "qw": np.ones(n)}


def new_session(tmp_path: Path, **kw: Any) -> tuple[Path, DatasetWriter, SessionWriter]:
    root = tmp_path / "new"
    w = DatasetWriter(root, study=STUDY)
    return root, w, w.session("s1", participants=["p1"], **kw)


DEVICE_CLOCK = ClockModel(
    "mocap",
    (ClockSegment(START_NS - 10 * NS_PER_S, START_NS + 100 * NS_PER_S, offset_ns=2_500_000_123, drift_ppm=40.0,
                  device_pivot_ns=START_NS - 2_500_000_123),),
    method="manual",
)


def test_add_clock_after_a_stream_uses_it(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    sw.add_clock(DEVICE_CLOCK)
    sw.add_stream("pose", "p1/head", sample_times(10, 100.0, START_NS), _pose_cols(10), device="d", clock="mocap")
    with pytest.raises(InvalidDataError, match=r"clock 'mocap': found streams already added on it"):
        sw.add_clock(ClockModel("mocap", DEVICE_CLOCK.segments, method="signal"))
    sw.add_clock(ClockModel("other", DEVICE_CLOCK.segments))  # a clock no stream uses yet is fine
    assert not root.exists()


def test_reference_clock_cannot_have_segments(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    with pytest.raises(InvalidDataError, match=r"clock 'reference': found 1 segments"):
        sw.add_clock(ClockModel("reference", DEVICE_CLOCK.segments))
    sw.add_clock(ClockModel("reference"))
    assert not root.exists()


def test_reserved_metadata_record_name(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    with pytest.raises(InvalidDataError, match=r"metadata record name: found 'gazelog.x'"):
        sw.add_metadata("gazelog.x", {"a": 1})
    sw.add_metadata("rig", {"room": "lab 2"})
    assert not root.exists()


def test_session_metadata_list_value_raises_in_session(tmp_path: Path) -> None:
    root = tmp_path / "new"
    w = DatasetWriter(root, study=STUDY)
    with pytest.raises(InvalidDataError, match=r"session 's1' metadata\['tags'\]: found list"):
        w.session("s1", metadata={"room": "B", "tags": ["a", "b"]})
    assert not root.exists()
    assert w.session("s1", metadata={"room": "B", "tags": "a,b"}).metadata["tags"] == "a,b"


def test_stream_metadata_dict_value_raises_in_add_stream(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    t = sample_times(10, 100.0, START_NS)
    with pytest.raises(InvalidDataError, match=r"stream 'p1/head' metadata\['cal'\]: found dict"):
        sw.add_stream("pose", "p1/head", t, _pose_cols(10), device="d", clock="reference",
                      metadata={"cal": {"rms": 0.4}})
    sw.add_stream("pose", "p1/head", t, _pose_cols(10), device="d", clock="reference", metadata={"cal_rms": 0.4})
    assert not root.exists()


def test_time_after_2038_raises_naming_the_index(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    t = (LAST_NS + 1) - np.arange(4, -1, -1, dtype=np.int64) * 10_000_000
    assert t[-1] == 2**31 * NS_PER_S
    with pytest.raises(InvalidDataError, match=r"stream 'p1/head' t_ns\[4\]: found 2147483648000000000, .*2038"):
        sw.add_stream("pose", "p1/head", t, _pose_cols(5), device="d", clock="reference")
    assert not root.exists()


def test_last_representable_time_round_trips(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    t = LAST_NS - np.arange(4, -1, -1, dtype=np.int64) * 10_000_000
    sw.add_stream("pose", "p1/head", t, _pose_cols(5), device="d", clock="reference", rate_hz=100.0)
    cols = build_stream(StreamKind.GAZE, 5, 1, start_ns=0).columns
    sw.add_stream("gaze", "p1/gaze", t, cols, device="d", clock="reference")
    sw.commit()
    opened = gazelog.open_dataset(root)
    assert opened.session("s1").stop_ns == LAST_NS + 1
    for kind in ("pose", "gaze"):
        table = opened.table(kind, output="arrow")
        assert table.column("t").cast(pa.int64()).to_pylist() == t.tolist()
    for sid in ("p1/head", "p1/gaze"):
        msgs = list(opened.messages("s1", streams=[sid]))
        assert [m.log_time_ns for m in msgs] == t.tolist()
        assert [m.record.t_ns for m in msgs] == t.tolist()
    assert msgs[-1].record.t_device_ns == LAST_NS
    report = validate_dataset(root)
    assert report.ok, report.problems


@pytest.mark.parametrize(("nominal", "ok"), [(120.0, False), (104.0, True), (95.0, False)])
def test_nominal_rate_within_five_percent(tmp_path: Path, nominal: float, ok: bool) -> None:
    _, _, sw = new_session(tmp_path)
    t = sample_times(100, 100.0, START_NS)
    def add() -> Any:
        return sw.add_stream("pose", "p1/head", t, _pose_cols(100), device="d", clock="reference", rate_hz=nominal)

    if ok:
        assert add().measured_rate_hz == pytest.approx(100.0)
    else:
        with pytest.raises(InvalidDataError, match=rf"rate_hz: found a measured rate of 100\.000 Hz, .*{nominal:g} Hz"):
            add()


def test_gap_does_not_lower_the_measured_rate(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    t = np.concatenate([sample_times(240, 120.0, START_NS), sample_times(240, 120.0, START_NS + 4 * NS_PER_S)])
    assert (len(t) - 1) / ((t[-1] - t[0]) / NS_PER_S) < 0.95 * 120  # the mean rate would fail the rule
    sw.add_stream("pose", "p1/head", t, _pose_cols(len(t)), device="d", clock="reference", rate_hz=120.0)
    sw.commit()
    st = read_manifest(root)["sessions"][0]["streams"][0]
    assert st["rate_hz"] == 120.0
    assert st["measured_rate_hz"] == pytest.approx(120.0, rel=1e-5)
    report = validate_dataset(root)
    assert report.ok
    assert report.problems == []


def test_missing_device_times_come_from_the_clock(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    sw.add_clock(DEVICE_CLOCK)
    t = sample_times(100, 100.0, START_NS)
    sw.add_stream("pose", "p1/head", t, _pose_cols(100), device="d", clock="mocap")
    sw.add_stream("gaze", "p1/gaze", t, build_stream(StreamKind.GAZE, 100, 2).columns, device="d", clock="mocap")
    sw.commit()
    expected = DEVICE_CLOCK.to_device(t)
    # Independently of to_device: the model maps these device times back onto t (to 1 ns), with visible drift.
    assert np.abs(DEVICE_CLOCK.to_sync(expected) - t).max() <= 1
    assert len(np.unique(t - expected)) > 1
    opened = gazelog.open_dataset(root)
    for kind in ("pose", "gaze"):
        assert opened.table(kind)["t_device_ns"].tolist() == expected.tolist()
    # The gaze message type carries the device time: the MCAP copy has it too.
    assert [m.record.t_device_ns for m in opened.messages("s1", streams=["p1/gaze"])] == expected.tolist()


def test_session_stop_is_the_end_of_the_last_trial(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    t = sample_times(100, 100.0, START_NS)
    sw.add_stream("pose", "p1/head", t, _pose_cols(100), device="d", clock="reference")
    trials = np.array([START_NS + NS_PER_S // 10, START_NS + NS_PER_S // 2], dtype=np.int64)
    cols = {"duration_ns": np.array([NS_PER_S // 5, 3 * NS_PER_S], dtype=np.int64), "trial_id": ["t0", "t1"],
            "action": ["handover", "reception"], "condition": ["full", "empty"], "object_name": ["cup", "cup"]}
    sw.add_stream("trial", "p1/trials", trials, cols, device="annotations", clock="reference")
    info = sw.commit()
    assert info.start_ns == START_NS
    assert info.stop_ns == START_NS + 3_500_000_000
    assert read_manifest(root)["sessions"][0]["stop_ns"] == START_NS + 3_500_000_000
    assert validate_dataset(root).ok


def test_participant_id_with_a_space(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path / "new", study=STUDY)
    with pytest.raises(InvalidDataError, match=r"participant id: found 'p 1'"):
        w.session("s1", participants=["p1", "p 1"])
    assert not (tmp_path / "new").exists()


def test_derived_from_a_stream_not_yet_added(tmp_path: Path) -> None:
    root, _, sw = new_session(tmp_path)
    t = sample_times(10, 100.0, START_NS)
    with pytest.raises(InvalidDataError, match=r"stream 'p1/head' derived_from: found 'p1/raw'"):
        sw.add_stream("pose", "p1/head", t, _pose_cols(10), device="d", clock="reference", derived_from=["p1/raw"])
    sw.add_stream("pose", "p1/raw", t, _pose_cols(10), device="d", clock="reference")
    sw.add_stream("pose", "p1/head", t, _pose_cols(10), device="d", clock="reference", derived_from=["p1/raw"])
    sw.commit()
    st = gazelog.open_dataset(root).session("s1").stream("p1/head")
    assert st.derived_from == ("p1/raw",)


# -- validator ---------------------------------------------------------------------------------------
def rewrite_mcap(path: Path, change: Callable[[str, bytes], bytes]) -> None:
    """Copy every schema, channel, message, metadata record and attachment, passing payloads through ``change``."""
    reader = make_reader(io.BytesIO(path.read_bytes()))
    header = reader.get_header()
    summary = reader.get_summary()
    assert summary is not None
    with open(path, "wb") as out:
        w = Writer(out)
        w.start(profile=header.profile, library=header.library)
        schemas = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in sorted(summary.schemas.items())}
        channels = {
            cid: w.register_channel(c.topic, c.message_encoding, schemas[c.schema_id], dict(c.metadata))
            for cid, c in sorted(summary.channels.items())
        }
        for _, ch, msg in reader.iter_messages(log_time_order=True):
            w.add_message(channels[ch.id], msg.log_time, change(ch.topic, bytes(msg.data)), msg.publish_time,
                          msg.sequence)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, dict(m.metadata))
        for a in reader.iter_attachments():
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        w.finish()


def test_frame_id_mismatch_in_mcap(ds: Path) -> None:
    path = ds / SESSION_MCAP
    rewrite_mcap(path, lambda topic, data: data)  # a faithful copy is still valid
    refresh_file_entry(ds, SESSION_MCAP)
    assert validate_dataset(ds).problems == []

    changed: list[int] = []

    def rename_frame(topic: str, data: bytes) -> bytes:
        if topic != "/p1/wrist":
            return data
        assert data.count(b"world") == 1
        changed.append(1)
        return data.replace(b"world", b"wurld")

    rewrite_mcap(path, rename_frame)
    refresh_file_entry(ds, SESSION_MCAP)
    assert len(changed) == 240
    report = validate_dataset(ds)
    assert [(p.file, p.where) for p in report.errors] == [(SESSION_MCAP, "stream p1/wrist")]
    (message,) = errors_for(report, SESSION_MCAP)
    assert message.startswith("message 0: header frame id")
    assert "'world'" in message


def _rewrite_table(root: Path, rel: str, change: Callable[[pa.Table], pa.Table], **write: Any) -> None:
    path = root / rel
    pq.write_table(change(pq.read_table(path)), path, **write)
    refresh_file_entry(root, rel)


def _plain_strings(table: pa.Table) -> pa.Table:
    fields = [f.with_type(f.type.value_type) if pa.types.is_dictionary(f.type) else f for f in table.schema]
    return table.cast(pa.schema(fields, metadata=table.schema.metadata))


@pytest.mark.parametrize("rel", [EVENT_TABLE, POSE_TABLE])
def test_plain_string_columns_are_valid(ds: Path, rel: str) -> None:
    kind = rel.split("/")[1]
    before = gazelog.open_dataset(ds).table(kind)
    _rewrite_table(ds, rel, _plain_strings, use_dictionary=False)
    schema = pq.read_schema(ds / rel)
    assert not any(pa.types.is_dictionary(f.type) for f in schema)
    assert pa.types.is_string(schema.field("stream").type)
    report = validate_dataset(ds)
    assert report.ok, report.problems
    assert report.problems == []
    after = gazelog.open_dataset(ds).table(kind)
    assert after.astype(str).equals(before.astype(str))


def test_wrong_session_in_schema_metadata(ds: Path) -> None:
    def change(table: pa.Table) -> pa.Table:
        meta = dict(table.schema.metadata)
        meta[b"gazelog.session"] = b"s99"
        return table.replace_schema_metadata(meta)

    _rewrite_table(ds, POSE_TABLE, change)
    report = validate_dataset(ds)
    assert [p.file for p in report.errors] == [POSE_TABLE]
    (problem,) = report.errors
    assert problem.where == "schema metadata"
    assert problem.message == "gazelog.session 's99', expected 's01'"


def test_flipped_byte_in_a_parquet_data_page(ds: Path) -> None:
    path = ds / POSE_TABLE
    meta = pq.ParquetFile(path).metadata
    names = [meta.schema.column(i).name for i in range(meta.num_columns)]
    col = meta.row_group(0).column(names.index("x_m"))
    assert not col.has_dictionary_page
    data = bytearray(path.read_bytes())
    # The middle of the column chunk: inside its (single) data page, after the page header.
    pos = col.data_page_offset + col.total_compressed_size // 2
    data[pos] ^= 0x5A
    path.write_bytes(bytes(data))
    refresh_file_entry(ds, POSE_TABLE)
    report = validate_dataset(ds)
    errors = errors_for(report, POSE_TABLE)
    assert [p.file for p in report.errors] == [POSE_TABLE]
    (message,) = errors
    assert message.startswith("corrupt or truncated Parquet file")


def test_leftover_staging_folder_is_only_a_warning(ds: Path) -> None:
    leftover = ds / STAGING / "s02-0123456789ab" / "sessions" / "s02"
    leftover.mkdir(parents=True)
    (leftover / "session.mcap").write_bytes(b"partial")
    report = validate_dataset(ds)
    assert report.ok
    assert [(p.severity, p.file) for p in report.problems] == [("warning", STAGING)]


# -- content digest ----------------------------------------------------------------------------------
CANONICAL_NAN = struct.pack("<Q", 0x7FF8000000000000)
#: A NaN with the sign bit and a payload set: the digest must not depend on NaN bits.
ODD_NAN = struct.unpack("<d", struct.pack("<Q", 0xFFF8000000000001))[0]


def _digest(t_ns: list[int], lists: list[list[tuple[float, ...]]], *, canonical: bool = True) -> str:
    h = hashlib.sha256()
    for t in t_ns:
        h.update(struct.pack("<q", t))
    for column in lists:
        for row in column:
            h.update(struct.pack("<I", len(row)))
            for v in row:
                h.update(CANONICAL_NAN if canonical and math.isnan(v) else struct.pack("<d", v))
    return h.hexdigest()


def test_joint_state_content_digest_follows_the_definition(tmp_path: Path) -> None:
    t = [START_NS, START_NS + 20_000_000, START_NS + 40_000_000]
    position: list[tuple[float, ...]] = [(0.1, -0.2), (ODD_NAN, 1.5), (2.0, 3.25)]
    velocity: list[tuple[float, ...]] = [(0.0, 0.0), (-1.0, 1e-300), (float("nan"), 7.0)]
    effort: list[tuple[float, ...]] = [(), (1.0, 2.0), ()]
    root, _, sw = new_session(tmp_path)
    sw.add_stream("joint_state", "robot/joints", np.array(t), {"position_rad": position, "velocity_rad_s": velocity,
                  "effort_nm": effort}, device="robot", clock="reference", joints=("shoulder", "elbow"))
    sw.commit()
    st = read_manifest(root)["sessions"][0]["streams"][0]
    expected = _digest(t, [position, velocity, effort])
    assert st["content_sha256"] == expected
    assert _digest(t, [position, velocity, effort], canonical=False) != expected  # NaN bits do matter here
    report = validate_dataset(root)
    assert report.ok, report.problems


# -- CLI ---------------------------------------------------------------------------------------------
def test_info_to_a_pipe_does_not_truncate_stream_ids(base: Path, capsys: pytest.CaptureFixture[str],
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("COLUMNS", raising=False)
    monkeypatch.delenv("LINES", raising=False)
    assert len(LONG_ID) >= 30
    assert main(["info", str(base)]) == 0
    out = capsys.readouterr().out
    assert "…" not in out
    row = next(line for line in out.splitlines() if LONG_ID in line)
    assert LONG_DEVICE in row
    assert "joint_state" in row
    assert "p1/notes" in out


def test_summary_crc_mismatch_is_reported(ds: Path) -> None:
    path = ds / SESSION_MCAP
    data = bytearray(path.read_bytes())
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]
    data[summary_start + 20] ^= 0x01  # a byte inside the first summary record
    path.write_bytes(bytes(data))
    refresh_file_entry(ds, SESSION_MCAP)
    messages = errors_for(validate_dataset(ds), SESSION_MCAP)
    assert "summary CRC does not match the footer's" in messages


def test_non_finite_numbers_never_reach_the_manifest(tmp_path: Path) -> None:
    with pytest.raises(InvalidDataError, match=r"study metadata\['gain'\]: found nan"):
        DatasetWriter(tmp_path / "a", study={**STUDY, "metadata": {"gain": math.nan}})
    with pytest.raises(InvalidDataError, match=r"participant 'p1' metadata\['age'\]: found inf"):
        DatasetWriter(tmp_path / "b", study=STUDY, participants=[{"id": "p1", "metadata": {"age": math.inf}}])
    with DatasetWriter(tmp_path / "c", study=STUDY) as w:
        with pytest.raises(InvalidDataError, match=r"options\['threshold'\]: found nan"):
            w.session("s01", options={"threshold": math.nan})
        sw = w.session("s02", options={"source": tmp_path / "raw", "jobs": 2})
        build_stream(StreamKind.POSE, 20, 1, stream_id="p1/head", start_ns=START_NS).add_to(sw)
        sw.commit()
    options = gazelog.open_dataset(tmp_path / "c").session("s02").provenance["options"]
    assert options == {"source": str(tmp_path / "raw"), "jobs": 2}
    for name in "ab":
        assert not (tmp_path / name).exists()


def test_nan_in_a_manifest_on_disk_is_a_manifest_error(ds: Path) -> None:
    text = (ds / "gazelog.json").read_text(encoding="utf-8")
    (ds / "gazelog.json").write_text(text.replace('"rate_hz": 120.0', '"rate_hz": NaN', 1), encoding="utf-8")
    with pytest.raises(ManifestError, match="finite numbers"):
        gazelog.open_dataset(ds)
    assert not validate_dataset(ds).ok


def test_footer_without_a_summary_is_reported_not_raised(ds: Path) -> None:
    path = ds / SESSION_MCAP
    data = bytearray(path.read_bytes())
    struct.pack_into("<Q", data, len(data) - 8 - 20, 0)  # summary_start = 0: "no summary"
    path.write_bytes(bytes(data))
    refresh_file_entry(ds, SESSION_MCAP)
    messages = errors_for(validate_dataset(ds), SESSION_MCAP)
    assert any("no summary section" in m for m in messages), messages


def test_child_frame_id_pattern_is_in_the_schema(ds: Path) -> None:
    data = read_manifest(ds)
    data["sessions"][0]["streams"][0]["child_frame_id"] = "has space"
    write_manifest(ds, data)
    with pytest.raises(ManifestError, match="child_frame_id"):
        gazelog.open_dataset(ds)

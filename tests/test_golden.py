"""Golden conformance files: the committed ``tests/golden/dataset`` and its dump ``expected.json``.

* the current reader reproduces ``expected.json`` exactly from the committed dataset;
* the committed dataset validates;
* the current writer, given the same inputs, writes the same Parquet column data and the same MCAP
  schemas, channels and message payloads (whole files may differ: headers carry library versions);
* two independent readers, rosbags' ``AnyReader`` and ``mcap_ros2``'s decoder, read the same
  values from the committed MCAP files.

If a change of the format is intended, rerun ``python tests/golden/make_golden.py`` and review
the diff of ``tests/golden/expected.json``.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib.util
import json
import math
import struct
import sys
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

import gazelog
from gazelog.formats.kinds import ColumnType, kind_spec
from gazelog.formats.validate import validate_dataset

GOLDEN = Path(__file__).resolve().parent / "golden"
DATASET = GOLDEN / "dataset"
SESSION = "g01"
REGENERATE = "if the change is intended, run `python tests/golden/make_golden.py` and review the diff"


def _load(name: str, path: Path) -> Any:
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


make_golden = _load("gazelog_golden_make", GOLDEN / "make_golden.py")
dump = make_golden.load_dump_module()


@pytest.fixture(scope="module")
def expected() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((GOLDEN / "expected.json").read_text(encoding="utf-8"))
    return data


@pytest.fixture(scope="module")
def session(expected: dict[str, Any]) -> dict[str, Any]:
    s: dict[str, Any] = expected["sessions"][SESSION]
    return s


@pytest.fixture(scope="module")
def manifest_session(expected: dict[str, Any]) -> dict[str, Any]:
    (s,) = [s for s in expected["manifest"]["sessions"] if s["id"] == SESSION]
    return dict(s)


def _diff(expected: dict[str, Any], actual: dict[str, Any], actual_name: str, limit: int = 120) -> str:
    lines = list(difflib.unified_diff(
        dump.to_text(expected).splitlines(), dump.to_text(actual).splitlines(),
        "expected.json", actual_name, lineterm="", n=2,
    ))
    more = f"\n... ({len(lines) - limit} more diff lines)" if len(lines) > limit else ""
    return "\n".join(lines[:limit]) + more


def _records(session: dict[str, Any], stream: str) -> list[dict[str, Any]]:
    """The expected decoded records of a stream, as dicts (with ``log_time_ns``)."""
    m = session["streams"][stream]["messages"]
    return [dict(zip(m["fields"], v, strict=True)) for v in m["values"]]


def _rows(session: dict[str, Any], stream: str) -> list[dict[str, Any]]:
    r = session["streams"][stream]["rows"]
    return [dict(zip(r["columns"], v, strict=True)) for v in r["values"]]


# -- (a) the reader reproduces expected.json ---------------------------------------------------


def test_reader_reproduces_expected_dump(expected: dict[str, Any]) -> None:
    actual = dump.dump_dataset(DATASET)
    if actual != expected:
        pytest.fail(f"the reader's dump of the golden dataset differs from expected.json ({REGENERATE}):\n"
                    + _diff(expected, actual, "dump of tests/golden/dataset"))


def test_expected_dump_covers_every_kind(session: dict[str, Any], manifest_session: dict[str, Any]) -> None:
    from gazelog.formats.kinds import StreamKind

    kinds = Counter(s["kind"] for s in session["streams"].values())
    assert set(kinds) == {k.value for k in StreamKind}
    assert kinds["pose"] == 2
    assert kinds["pupil"] == 2
    for st in manifest_session["streams"]:
        entry = session["streams"][st["id"]]
        assert 3 <= st["sample_count"] <= 12
        assert len(entry["rows"]["values"]) == len(entry["messages"]["values"]) == st["sample_count"]
    assert len(manifest_session["clocks"]) == 2
    assert sorted(len(c["segments"]) for c in manifest_session["clocks"]) == [0, 2]


def test_parquet_and_mcap_agree_in_the_expected_dump(session: dict[str, Any]) -> None:
    """Each stream's Parquet rows and MCAP records hold the same samples (device time aside for
    standard message types, whose device time the reader computes from the clock model)."""
    for sid, entry in session["streams"].items():
        rows, recs = _rows(session, sid), _records(session, sid)
        spec = kind_spec(entry["kind"])
        for row, rec in zip(rows, recs, strict=True):
            assert row["stream"] == sid
            assert row["session"] == SESSION
            assert row["t"] == rec["t_ns"] == rec["log_time_ns"]
            assert row["t_device_ns"] == rec["t_device_ns"]
            for name in spec.column_names:
                assert row[name] == rec[name], (sid, name)


def test_pandas_table_matches_the_arrow_rows(session: dict[str, Any]) -> None:
    ds = gazelog.open_dataset(DATASET)
    for sid, entry in session["streams"].items():
        df = ds.table(entry["kind"], streams=[sid])
        rows = _rows(session, sid)
        assert [int(t) for t in df["t"].dt.as_unit("ns").astype("int64")] == [r["t"] for r in rows]
        for name in kind_spec(entry["kind"]).column_names:
            assert [dump.plain(v) for v in df[name].tolist()] == [r[name] for r in rows], (sid, name)


# -- (b) validation ----------------------------------------------------------------------------


def test_golden_dataset_validates() -> None:
    report = validate_dataset(DATASET)
    assert report.ok, report.to_json()
    assert report.problems == [], report.to_json()
    assert report.checked["mcap_streams"] == report.checked["table_streams"] == 14
    assert report.checked["video_files"] == 1


# -- (c) the writer writes the same data ---------------------------------------------------------


def _column_bytes(column: pa.ChunkedArray) -> bytes:
    """A Parquet column's decoded values in a canonical byte form (NaN payloads kept)."""
    arr = column.combine_chunks()
    if pa.types.is_dictionary(arr.type):
        return b"".join(v.encode("utf-8") + b"\x00" for v in arr.cast(pa.string()).to_pylist())
    if pa.types.is_list(arr.type):
        out = []
        for v in arr.to_pylist():
            out.append(struct.pack("<I", len(v)) + np.asarray(v, dtype="<f8").tobytes())
        return b"".join(out)
    if pa.types.is_timestamp(arr.type):
        arr = arr.cast(pa.int64())
    return np.asarray(arr.to_numpy(zero_copy_only=False)).tobytes()


def _mcap_contents(path: Path) -> dict[str, Any]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        assert summary is not None
        messages: dict[str, list[tuple[int, int, int, str]]] = defaultdict(list)
        for _, channel, msg in reader.iter_messages(log_time_order=False):
            messages[channel.topic].append((msg.log_time, msg.publish_time, msg.sequence, bytes(msg.data).hex()))
        schemas = {s.id: s for s in summary.schemas.values()}
        return {
            "profile": header.profile,
            "library": header.library.split(" ")[0],  # "gazelog <version>": the version may differ
            "schemas": sorted((s.name, s.encoding, bytes(s.data).decode()) for s in schemas.values()),
            "channels": sorted((c.topic, c.message_encoding, schemas[c.schema_id].name, sorted(c.metadata.items()))
                               for c in summary.channels.values()),
            "messages": dict(messages),
            "metadata": [(m.name, sorted(m.metadata.items())) for m in reader.iter_metadata()],
            "attachments": [(a.name, a.media_type, a.log_time, a.create_time, bytes(a.data).hex())
                            for a in reader.iter_attachments()],
        }


@pytest.fixture(scope="module")
def rewritten(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The golden dataset written again by the current writer, with the committed JPEG images
    (so a different libjpeg cannot change it)."""
    tmp = tmp_path_factory.mktemp("golden")
    ds = gazelog.open_dataset(DATASET)
    images = [im.data for im in ds.video_frames(SESSION, "p1/world")]
    out: Path = make_golden.write_golden(tmp / "dataset", images=images, sources=tmp / "sources")
    return out


def test_rewrite_gives_the_same_parquet_columns(rewritten: Path) -> None:
    committed = gazelog.open_dataset(DATASET).session(SESSION)
    fresh = gazelog.open_dataset(rewritten).session(SESSION)
    tables = sorted(f["path"] for f in committed.files if f["role"] == "table")
    assert tables == sorted(f["path"] for f in fresh.files if f["role"] == "table")
    for rel in tables:
        old, new = pq.read_table(DATASET / rel), pq.read_table(rewritten / rel)
        assert new.schema.equals(old.schema, check_metadata=True), f"{rel}: schema or schema metadata changed"
        old_streams = old.column("stream").cast(pa.string())
        new_streams = new.column("stream").cast(pa.string())
        assert new_streams.to_pylist() == old_streams.to_pylist(), f"{rel}: stream order changed"
        for sid in sorted(set(old_streams.to_pylist())):
            a = old.filter(pc.equal(old_streams, sid))
            b = new.filter(pc.equal(new_streams, sid))
            for name in old.column_names:
                where = f"{rel} stream {sid} column {name}"
                assert _column_bytes(b.column(name)) == _column_bytes(a.column(name)), where


def test_rewrite_gives_the_same_mcap_contents(rewritten: Path) -> None:
    committed = gazelog.open_dataset(DATASET).session(SESSION)
    mcaps = sorted(f["path"] for f in committed.files if f["role"] in ("mcap", "video_mcap"))
    assert len(mcaps) == 2
    for rel in mcaps:
        old, new = _mcap_contents(DATASET / rel), _mcap_contents(rewritten / rel)
        for key in old:
            if key == "messages":
                assert sorted(new[key]) == sorted(old[key]), f"{rel}: topics changed"
                for topic, msgs in old[key].items():
                    assert new[key][topic] == msgs, f"{rel}: payloads, times or sequence numbers of {topic} changed"
            else:
                assert new[key] == old[key], f"{rel}: {key} changed"


def test_rewrite_gives_the_same_manifest_and_dump(rewritten: Path, expected: dict[str, Any]) -> None:
    """Everything but the files' checksums and sizes (they cover the MCAP headers' library
    version and pyarrow's ``created_by``) is identical."""
    fresh = dump.dump_dataset(rewritten)
    want = json.loads(json.dumps(expected))
    for d in (fresh, want):
        for s in d["manifest"]["sessions"]:
            s["files"] = [{k: v for k, v in f.items() if k not in ("sha256", "size_bytes")} for f in s["files"]]
    if fresh != want:
        pytest.fail("the rewritten golden dataset reads differently from expected.json (writer drift):\n"
                    + _diff(want, fresh, "dump of the rewritten dataset"))


# -- (d) rosbags AnyReader ---------------------------------------------------------------------


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _ros_record(kind: str, msg: Any) -> dict[str, Any]:
    """A decoded ROS message (rosbags or mcap_ros2) of a stream as the record fields it holds."""
    out: dict[str, Any] = {"t_ns": _stamp_ns(msg.header)}
    if kind == "pose":
        p, q = msg.pose.position, msg.pose.orientation
        out.update(x_m=p.x, y_m=p.y, z_m=p.z, qx=q.x, qy=q.y, qz=q.z, qw=q.w)
    elif kind == "point":
        out.update(x_m=msg.point.x, y_m=msg.point.y, z_m=msg.point.z)
    elif kind == "joint_state":
        out.update(position_rad=list(msg.position), velocity_rad_s=list(msg.velocity), effort_nm=list(msg.effort))
    else:
        out["t_device_ns"] = msg.t_device_ns
        for name in kind_spec(kind).column_names:
            out[name] = getattr(msg, name)
    return {k: dump.plain(v) for k, v in out.items()}


def _expected_ros_record(kind: str, rec: dict[str, Any]) -> dict[str, Any]:
    standard = kind in ("pose", "point", "joint_state")
    keys = ["t_ns", *(() if standard else ("t_device_ns",)), *kind_spec(kind).column_names]
    return {k: rec[k] for k in keys}


def _frame_ids(manifest_session: dict[str, Any]) -> dict[str, str]:
    return {"/" + s["id"]: s["frame_id"] for s in manifest_session["streams"]}


def _check_session_messages(messages: list[tuple[str, str, int, Any]], session: dict[str, Any],
                            manifest_session: dict[str, Any]) -> None:
    """``messages``: (topic, msgtype, log_time_ns, decoded) of the session MCAP, in log-time order."""
    counts = Counter(m[0] for m in messages)
    assert counts == {c["topic"]: c["message_count"] for c in session["mcap"]["channels"]}
    types = {m[0]: m[1] for m in messages}
    assert types == {c["topic"]: c["schema"] for c in session["mcap"]["channels"]}
    assert [m[2] for m in messages] == sorted(m[2] for m in messages)
    by_topic: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    for topic, _, t, msg in messages:
        by_topic[topic].append((t, msg))
    frame_ids = _frame_ids(manifest_session)
    for sid, entry in session["streams"].items():
        kind = entry["kind"]
        got = by_topic["/" + sid]
        recs = _records(session, sid)
        assert [t for t, _ in got] == [r["log_time_ns"] for r in recs]
        assert [m.header.frame_id for _, m in got] == [frame_ids["/" + sid]] * len(got)
        assert [_ros_record(kind, m) for _, m in got] == [_expected_ros_record(kind, r) for r in recs], sid
    # A few values spelled out.
    head = dict(zip(("x_m", "y_m", "z_m", "qx", "qy", "qz", "qw"), make_golden.HEAD[4], strict=True))
    assert _ros_record("pose", by_topic["/p1/head"][4][1]) == {"t_ns": make_golden.START + 40_000_000, **head}
    gaze = by_topic["/p1/gaze"][1][1]
    assert (gaze.confidence, gaze.norm_x, gaze.eyes) == (0.91, 0.52, 1)
    assert gaze.eye0_normal_z == 0.9998
    assert math.isnan(gaze.eye1_center_x_m)
    assert [m.cue for _, m in by_topic["/p1/labels"]] == [row[1] for row in make_golden.LABELS]
    assert [m.label for _, m in by_topic["/p1/events"]][1] == "handover ✓"
    joints = [m for _, m in by_topic["/robot/joints"]]
    assert all(list(m.name) == list(make_golden.JOINTS) for m in joints)
    assert list(joints[2].position) == list(make_golden.JOINT_STATES["position_rad"][2])
    assert list(joints[-1].effort) == []
    # Transforms.
    tf_static = by_topic["/tf_static"]
    assert len(tf_static) == 1
    pairs = [(tr.header.frame_id, tr.child_frame_id) for tr in tf_static[0][1].transforms]
    assert pairs == [("p1/head", "p1/world_camera_optical"), ("world", "robot_base")]
    r = tf_static[0][1].transforms[1].transform.rotation
    assert (r.x, r.y, r.z, r.w) == (0.0, 0.0, 0.28, 0.96)
    tf = [(t, tr.header.frame_id, tr.child_frame_id, tr.transform.translation.x)
          for t, m in by_topic["/tf"] for tr in m.transforms]
    children = (("p1/head", "p1/head"), ("p2/wrist", "p2/wrist_marker"))
    want = [(rec["log_time_ns"], "world", child, rec["x_m"])
            for sid, child in children for rec in _records(session, sid)]
    assert sorted(tf) == sorted(want)
    other = [(m["topic"], m["log_time_ns"], m["message"]) for m in session["other_messages"]]
    assert [(topic, t) for topic, t, _ in other] == [(topic, t) for topic, _, t, _ in messages
                                                     if topic in ("/tf", "/tf_static")]


def test_rosbags_anyreader_reads_the_session_mcap(session: dict[str, Any], manifest_session: dict[str, Any]) -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = DATASET / manifest_session["mcap"]
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        messages = [(conn.topic, conn.msgtype, t, reader.deserialize(raw, conn.msgtype))
                    for conn, t, raw in reader.messages()]
    _check_session_messages(messages, session, manifest_session)


def test_rosbags_anyreader_reads_the_video_mcap(session: dict[str, Any]) -> None:
    from rosbags.highlevel import AnyReader

    video = session["streams"]["p1/world"]["video"]
    with AnyReader([DATASET / video["path"]]) as reader:
        messages = [(conn.topic, t, reader.deserialize(raw, conn.msgtype)) for conn, t, raw in reader.messages()]
    counts = Counter(topic for topic, _, _ in messages)
    assert counts == {c["topic"]: c["message_count"] for c in video["mcap"]["channels"]}
    images = [m for topic, _, m in messages if topic.endswith("/image/compressed")]
    assert [hashlib.sha256(bytes(m.data)).hexdigest() for m in images] == [im["sha256"] for im in video["images"]]
    assert {m.format for m in images} == {"jpeg"}


# -- (e) mcap + mcap_ros2 ----------------------------------------------------------------------


def _mcap_ros2_messages(path: Path) -> list[tuple[str, str, int, Any]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(channel.topic, schema.name, msg.log_time, decoded)
                for schema, channel, msg, decoded in reader.iter_decoded_messages(log_time_order=True)]


def test_mcap_ros2_decodes_the_session_mcap(session: dict[str, Any], manifest_session: dict[str, Any]) -> None:
    messages = _mcap_ros2_messages(DATASET / manifest_session["mcap"])
    _check_session_messages(messages, session, manifest_session)
    # The dump's /tf and /tf_static (decoded by the gazelog reader) are the same plain values.
    assert [dump.plain(m) for topic, _, _, m in messages if topic in ("/tf", "/tf_static")] == [
        m["message"] for m in session["other_messages"]
    ]


# -- (f) the video MCAP ------------------------------------------------------------------------


def test_mcap_ros2_decodes_the_video_mcap(session: dict[str, Any]) -> None:
    video = session["streams"]["p1/world"]["video"]
    messages = _mcap_ros2_messages(DATASET / video["path"])
    by_topic: dict[str, list[tuple[str, int, Any]]] = defaultdict(list)
    for topic, schema, t, msg in messages:
        by_topic[topic].append((schema, t, msg))
    assert sorted(by_topic) == ["/p1/world/camera_info", "/p1/world/gaze_overlay", "/p1/world/image/compressed"]
    frames = _records(session, "p1/world")
    frame_t = [r["t_ns"] for r in frames]

    images = by_topic["/p1/world/image/compressed"]
    assert {s for s, _, _ in images} == {"sensor_msgs/msg/CompressedImage"}
    assert [t for _, t, _ in images] == frame_t
    assert [m.format for _, _, m in images] == ["jpeg"] * len(frame_t)
    assert [_stamp_ns(m.header) for _, _, m in images] == frame_t
    assert [hashlib.sha256(bytes(m.data)).hexdigest() for _, _, m in images] == [im["sha256"] for im in video["images"]]

    (info,) = by_topic["/p1/world/camera_info"]
    assert info[0] == "sensor_msgs/msg/CameraInfo"
    assert info[1] == frame_t[0]
    intr = make_golden.INTRINSICS
    assert list(info[2].k) == [v for row in intr.camera_matrix for v in row]
    assert list(info[2].d) == list(intr.distortion)
    assert (info[2].width, info[2].height, info[2].distortion_model) == (16, 12, "plumb_bob")

    overlay = by_topic["/p1/world/gaze_overlay"]
    assert {s for s, _, _ in overlay} == {"foxglove_msgs/msg/ImageAnnotations"}
    assert [t for _, t, _ in overlay] == frame_t
    circles = [[(c.position.x, c.position.y) for c in m.circles] for _, _, m in overlay]
    # The nearest gaze sample within a frame period with confidence >= 0.6, in pixels (origin top-left).
    gaze = _records(session, "p1/gaze")
    want = []
    for t in frame_t:
        g = min(gaze, key=lambda r: abs(r["t_ns"] - t))
        ok = abs(g["t_ns"] - t) <= 33_333_333 and g["confidence"] != "NaN" and g["confidence"] >= 0.6
        want.append([(g["norm_x"] * 16, (1.0 - g["norm_y"]) * 12)] if ok else [])
    assert circles == want
    assert [len(c) for c in circles] == [1, 0, 1, 1, 0]
    expected_overlay = [m["message"] for m in video["messages"] if m["topic"].endswith("/gaze_overlay")]
    assert [dump.plain(m) for _, _, m in overlay] == expected_overlay


def test_committed_jpegs_decode_to_the_fixed_images() -> None:
    import cv2

    ds = gazelog.open_dataset(DATASET)
    images = list(ds.video_frames(SESSION, "p1/world"))
    assert len(images) == len(make_golden.VIDEO_T)
    for i, im in enumerate(images):
        assert im.format == "jpeg"
        pixels = cv2.imdecode(np.frombuffer(im.data, np.uint8), cv2.IMREAD_COLOR)
        assert pixels.shape == (12, 16, 3)
        err = np.abs(pixels.astype(np.int16) - make_golden.frame_pixels(i).astype(np.int16))
        assert err.mean() < 12, f"frame {i}: mean error {err.mean():.1f}"


# -- known problems ----------------------------------------------------------------------------


def test_aligned_holds_the_last_of_labels_that_share_a_timestamp() -> None:
    """Two label sources for one frame share a time; sample-and-hold takes the last one written."""
    ds = gazelog.open_dataset(DATASET)
    t0 = int(make_golden.START + make_golden.LABEL_T[0])
    df = ds.aligned(SESSION, rate_hz=1000.0, streams=["p1/labels"], start_ns=t0, stop_ns=t0 + 1_000_000)
    assert df["p1/labels.cue"].iloc[0] == "face"
    assert df["p1/labels.frame_index"].iloc[0] == 120
    assert bool(df["p1/labels.valid"].iloc[0])


def test_column_types_cover_every_arrow_type_in_the_golden_tables(session: dict[str, Any]) -> None:
    """Guard for ``_column_bytes``: the golden tables use exactly the format's column types."""
    used = {c.type for st in session["streams"].values() for c in kind_spec(st["kind"]).columns}
    assert used == set(ColumnType)

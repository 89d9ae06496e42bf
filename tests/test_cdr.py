"""CDR codecs: byte identity with rosbags' serializer, round trips, layouts and truncation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from conftest import JOINTS, StreamArrays, all_kind_streams, build_stream
from hypothesis import given, settings
from hypothesis import strategies as st

from gazelog.formats.cdr import ENCAPSULATION, CdrReader, CdrWriter, FixedLayout
from gazelog.formats.codecs import StreamCodec, encode_tf, tf_layout
from gazelog.formats.inputs import StreamData, prepare_stream
from gazelog.formats.kinds import KINDS, ColumnType, StreamKind
from gazelog.formats.mcap_io import _tf_static, compressed_image_cdr, gaze_overlay_cdr
from gazelog.formats.typestore import typestore

NS = 1_000_000_000
TS = typestore()
T = TS.types
FAST = settings(max_examples=40, deadline=None)
STREAMS = {s.kind: s for s in all_kind_streams(seed=11, n=30)}


def prepared(s: StreamArrays) -> StreamData:
    return prepare_stream(s.kind, s.stream_id, s.t_ns, s.columns, t_device_ns=s.t_device_ns, **s.info)


def codec_of(d: StreamData) -> StreamCodec:
    return StreamCodec(d.spec, d.frame_id, d.joints)


def encode(d: StreamData) -> list[bytes]:
    return [bytes(p) for p in codec_of(d).encode(d.t_ns, d.t_device_ns, d.columns)]


def header(t_ns: int, frame_id: str) -> Any:
    sec, nanosec = divmod(int(t_ns), NS)
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id)


def rosbags_bytes(msg: Any, msg_type: str) -> bytes:
    return bytes(TS.serialize_cdr(msg, msg_type))


def same_value(a: Any, b: Any) -> bool:
    """Equality with NaN equal to NaN, for scalars and float tuples."""
    if isinstance(a, tuple) or isinstance(b, tuple):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return bool(a == b)


def written_record(d: StreamData, i: int) -> tuple[Any, ...]:
    vals = []
    for col in d.spec.columns:
        v = d.columns[col.name][i]
        vals.append(float(v) if col.type is ColumnType.FLOAT64 else int(v) if col.type is ColumnType.INT64 else v)
    return (int(d.t_ns[i]), int(d.t_device_ns[i]), *vals)


# -- byte identity with rosbags -----------------------------------------------------------------
@pytest.mark.parametrize("kind", list(StreamKind), ids=lambda k: k.value)
def test_payloads_survive_rosbags_deserialize_and_reserialize(kind: StreamKind) -> None:
    d = prepared(STREAMS[kind])
    payloads = encode(d)
    assert len(payloads) == d.count
    for p in payloads:
        assert p[:4] == ENCAPSULATION
        msg = TS.deserialize_cdr(p, d.spec.msg_type)
        assert rosbags_bytes(msg, d.spec.msg_type) == p


@pytest.mark.parametrize("kind", [k for k in StreamKind if KINDS[k].is_custom_msg], ids=lambda k: k.value)
def test_custom_payloads_equal_rosbags_messages_built_from_records(kind: StreamKind) -> None:
    d = prepared(STREAMS[kind])
    cls = T[d.spec.msg_type]
    for i, p in enumerate(encode(d)):
        t, t_dev, *vals = written_record(d, i)
        fields = dict(zip(d.spec.column_names, vals, strict=True))
        msg = cls(header=header(t, d.frame_id), t_device_ns=t_dev, **fields)
        assert rosbags_bytes(msg, d.spec.msg_type) == p


def test_pose_payload_equals_explicit_rosbags_pose_stamped() -> None:
    d = prepared(STREAMS[StreamKind.POSE])
    c = d.columns
    for i, p in enumerate(encode(d)):
        msg = T["geometry_msgs/msg/PoseStamped"](
            header=header(d.t_ns[i], d.frame_id),
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=c["x_m"][i], y=c["y_m"][i], z=c["z_m"][i]),
                orientation=T["geometry_msgs/msg/Quaternion"](x=c["qx"][i], y=c["qy"][i], z=c["qz"][i], w=c["qw"][i]),
            ),
        )
        assert rosbags_bytes(msg, "geometry_msgs/msg/PoseStamped") == p


def test_joint_state_payload_equals_explicit_rosbags_joint_state() -> None:
    d = prepared(STREAMS[StreamKind.JOINT_STATE])
    c = d.columns
    payloads = encode(d)
    assert any(len(c["effort_nm"][i]) == 0 for i in range(d.count))  # empty sequences are covered
    for i, p in enumerate(payloads):
        msg = T["sensor_msgs/msg/JointState"](
            header=header(d.t_ns[i], d.frame_id), name=list(JOINTS),
            position=np.array(c["position_rad"][i], dtype=np.float64),
            velocity=np.array(c["velocity_rad_s"][i], dtype=np.float64),
            effort=np.array(c["effort_nm"][i], dtype=np.float64),
        )
        assert rosbags_bytes(msg, "sensor_msgs/msg/JointState") == p


def test_gaze_payload_equals_explicit_rosbags_gaze() -> None:
    d = prepared(STREAMS[StreamKind.GAZE])
    c = d.columns
    assert np.isnan(c["point_x_m"]).any()  # NaN 3-D fields are covered
    for i, p in enumerate(encode(d)):
        msg = T["gazelog_msgs/msg/Gaze"](
            header=header(d.t_ns[i], d.frame_id), t_device_ns=int(d.t_device_ns[i]),
            confidence=c["confidence"][i], norm_x=c["norm_x"][i], norm_y=c["norm_y"][i],
            point_x_m=c["point_x_m"][i], point_y_m=c["point_y_m"][i], point_z_m=c["point_z_m"][i],
            eye0_center_x_m=c["eye0_center_x_m"][i], eye0_center_y_m=c["eye0_center_y_m"][i],
            eye0_center_z_m=c["eye0_center_z_m"][i], eye0_normal_x=c["eye0_normal_x"][i],
            eye0_normal_y=c["eye0_normal_y"][i], eye0_normal_z=c["eye0_normal_z"][i],
            eye1_center_x_m=c["eye1_center_x_m"][i], eye1_center_y_m=c["eye1_center_y_m"][i],
            eye1_center_z_m=c["eye1_center_z_m"][i], eye1_normal_x=c["eye1_normal_x"][i],
            eye1_normal_y=c["eye1_normal_y"][i], eye1_normal_z=c["eye1_normal_z"][i], eyes=int(c["eyes"][i]),
        )
        assert rosbags_bytes(msg, "gazelog_msgs/msg/Gaze") == p


def test_label_payload_equals_explicit_rosbags_label() -> None:
    d = prepared(STREAMS[StreamKind.LABEL])
    c = d.columns
    for i, p in enumerate(encode(d)):
        msg = T["gazelog_msgs/msg/GazeCueLabel"](
            header=header(d.t_ns[i], d.frame_id), t_device_ns=int(d.t_device_ns[i]),
            frame_index=int(c["frame_index"][i]), cue=c["cue"][i], source=c["source"][i],
            annotator=c["annotator"][i], revision=int(c["revision"][i]), score=float(c["score"][i]),
            angle_deg=float(c["angle_deg"][i]),
        )
        assert rosbags_bytes(msg, "gazelog_msgs/msg/GazeCueLabel") == p


def _transform(parent: str, child: str, t_ns: int, xyz: Any, q: Any) -> Any:
    return T["geometry_msgs/msg/TransformStamped"](
        header=header(t_ns, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
            rotation=T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        ),
    )


def test_tf_payload_equals_rosbags_tf_message() -> None:
    d = prepared(STREAMS[StreamKind.POSE])
    c = d.columns
    payloads = encode_tf("world", "rig/head", d.t_ns, d.columns)
    assert len(payloads) == d.count
    for i, p in enumerate(payloads):
        xyz = (c["x_m"][i], c["y_m"][i], c["z_m"][i])
        q = (c["qx"][i], c["qy"][i], c["qz"][i], c["qw"][i])
        msg = T["tf2_msgs/msg/TFMessage"](transforms=[_transform("world", "rig/head", int(d.t_ns[i]), xyz, q)])
        assert rosbags_bytes(msg, "tf2_msgs/msg/TFMessage") == bytes(p)
        assert tf_layout("world", "rig/head").matches(p)


def test_tf_static_payload_equals_rosbags_tf_message() -> None:
    from gazelog.formats.mcap_io import StaticTransform

    trs = [StaticTransform("p1/head", "p1/cam", (0.08, 0.0, 0.02), (0.0, 0.0, 0.0, 1.0)),
           StaticTransform("p2/head", "p2/camera_optical", (-1.0, 2.5, 0.0), (0.5, -0.5, 0.5, 0.5))]
    t = 1_772_445_600_123_456_789
    msg = T["tf2_msgs/msg/TFMessage"](
        transforms=[_transform(tr.parent, tr.child, t, tr.translation_m, tr.rotation_xyzw) for tr in trs])
    assert _tf_static(trs, t) == rosbags_bytes(msg, "tf2_msgs/msg/TFMessage")


def test_compressed_image_payload_equals_rosbags() -> None:
    data = bytes(range(256)) * 3 + b"\xff\xd9"
    t = 1_772_445_600_000_000_001
    msg = T["sensor_msgs/msg/CompressedImage"](header=header(t, "p1/world_camera_optical"), format="jpeg",
                                               data=np.frombuffer(data, dtype=np.uint8))
    assert compressed_image_cdr(t, "p1/world_camera_optical", "jpeg", data) == rosbags_bytes(
        msg, "sensor_msgs/msg/CompressedImage")


@pytest.mark.parametrize("pixel", [(161.5, 77.25), None])
def test_gaze_overlay_payload_equals_rosbags_image_annotations(pixel: tuple[float, float] | None) -> None:
    t = 1_772_445_601_500_000_000
    sec, nanosec = divmod(t, NS)
    circles = []
    if pixel is not None:
        color = T["foxglove_msgs/msg/Color"]
        circles.append(T["foxglove_msgs/msg/CircleAnnotation"](
            timestamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
            position=T["foxglove_msgs/msg/Point2"](x=pixel[0], y=pixel[1]), diameter=24.0, thickness=3.0,
            fill_color=color(r=0.1, g=0.9, b=0.2, a=0.35), outline_color=color(r=0.1, g=0.9, b=0.2, a=1.0)))
    msg = T["foxglove_msgs/msg/ImageAnnotations"](circles=circles, points=[], texts=[])
    assert gaze_overlay_cdr(t, pixel) == rosbags_bytes(msg, "foxglove_msgs/msg/ImageAnnotations")


# -- round trips --------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", list(StreamKind), ids=lambda k: k.value)
def test_decode_encode_round_trips_every_field(kind: StreamKind) -> None:
    d = prepared(STREAMS[kind])
    codec = codec_of(d)
    standard = not d.spec.is_custom_msg
    for i, p in enumerate(encode(d)):
        expected = written_record(d, i)
        rec = codec.decode(p, int(d.t_device_ns[i])) if standard else codec.decode(p)
        assert type(rec) is d.spec.record
        assert len(rec) == len(expected)
        for name, got, want in zip(rec._fields, rec, expected, strict=True):
            assert same_value(got, want), (i, name, got, want)
        if standard:
            # Without a device time, standard types report the synchronised time.
            assert codec.decode(p).t_device_ns == int(d.t_ns[i])


@pytest.mark.parametrize("kind", list(StreamKind), ids=lambda k: k.value)
def test_decode_columns_round_trips(kind: StreamKind) -> None:
    d = prepared(STREAMS[kind])
    cols = codec_of(d).decode_columns(encode(d))
    assert np.array_equal(cols["t_ns"], d.t_ns)
    for col in d.spec.columns:
        got, want = cols[col.name], d.columns[col.name]
        if col.type in (ColumnType.FLOAT64, ColumnType.INT64):
            assert np.array_equal(np.asarray(got), np.asarray(want), equal_nan=col.type is ColumnType.FLOAT64)
        else:
            assert list(got) == list(want)


def test_fixed_and_variable_kinds() -> None:
    fixed = {k for k in StreamKind if StreamCodec(KINDS[k], "f").layout is not None}
    assert fixed == {StreamKind.POSE, StreamKind.POINT, StreamKind.GAZE, StreamKind.GAZE_RAY, StreamKind.PUPIL,
                     StreamKind.VIDEO_FRAME, StreamKind.BLINK, StreamKind.FIXATION}


# -- FixedLayout ----------------------------------------------------------------------------------
def test_fixed_layout_matches_its_payloads_only() -> None:
    d = prepared(STREAMS[StreamKind.GAZE])
    layout = codec_of(d).layout
    assert layout is not None
    payloads = encode(d)
    assert all(layout.matches(p) for p in payloads)
    assert all(len(p) == layout.size for p in payloads)
    # Column bytes may change freely; constant bytes (frame id, its length) may not.
    changed = bytearray(payloads[0])
    offset = layout.dtype.fields["confidence"][1]
    changed[offset : offset + 8] = np.float64(0.123).tobytes()
    assert layout.matches(bytes(changed))
    other = StreamCodec(d.spec, "x" * len(d.frame_id)).layout
    assert other is not None
    assert other.size == layout.size
    assert not other.matches(payloads[0])
    assert not layout.matches(payloads[0][:-1])
    assert not layout.matches(payloads[0] + b"\x00")
    assert not StreamCodec(d.spec, d.frame_id + "_longer").layout.matches(payloads[0])  # type: ignore[union-attr]


def test_fixed_layout_offsets_follow_cdr_alignment() -> None:
    layout = FixedLayout().column("a", "u1").column("b", "f8").const_string("ab").column("c", "i4").column("d", "i8")
    # a at 0; b aligned to 8; string length at 16, "ab\0" at 20..22; c aligned to 24; d aligned to 32.
    assert [layout.dtype.fields[n][1] - 4 for n in ("a", "b", "c", "d")] == [0, 8, 24, 32]
    assert layout.size == 4 + 40
    data = layout.encode({"a": [7, 8], "b": [1.5, -2.0], "c": [-3, 4], "d": [2**40, -(2**40)]}, 2)
    rows = layout.decode(data)
    assert rows["a"].tolist() == [7, 8]
    assert rows["b"].tolist() == [1.5, -2.0]
    assert rows["c"].tolist() == [-3, 4]
    assert rows["d"].tolist() == [2**40, -(2**40)]
    assert layout.struct.unpack_from(data, layout.size) == (8, -2.0, 4, -(2**40))
    with pytest.raises(ValueError, match="whole number"):
        layout.decode(data[:-1])


def test_cdr_writer_and_reader_agree() -> None:
    w = CdrWriter()
    w.u8(200)
    w.i64(-5)
    w.string("héllo")
    w.f64_sequence([1.0, 2.5])
    w.f64_sequence([])
    w.string_sequence(["a", "bc"])
    w.i32(-7)
    w.f64(math.pi)
    r = CdrReader(w.getvalue())
    assert r.u8() == 200
    assert r.i64() == -5
    assert r.string() == "héllo"
    assert r.f64_sequence() == (1.0, 2.5)
    assert r.f64_sequence() == ()
    assert r.string_sequence() == ("a", "bc")
    assert r.i32() == -7
    assert r.f64() == math.pi
    assert r.pos == len(w.getvalue())


# -- truncation ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", [StreamKind.EVENT, StreamKind.LABEL, StreamKind.TRIAL, StreamKind.JOINT_STATE],
                         ids=lambda k: k.value)
def test_cdr_reader_raises_value_error_on_every_truncation(kind: StreamKind) -> None:
    d = prepared(STREAMS[kind])
    codec = codec_of(d)
    payload = encode(d)[1]
    codec.decode(payload)  # the whole payload decodes
    for n in range(len(payload)):
        with pytest.raises(ValueError, match=r"truncated|bad string length|not little-endian"):
            codec.decode(payload[:n])


def test_cdr_reader_rejects_big_endian_and_short_reads() -> None:
    with pytest.raises(ValueError, match="not little-endian"):
        CdrReader(b"\x00\x00\x00\x00" + b"\x00" * 8)
    r = CdrReader(ENCAPSULATION + b"\x01\x00")
    with pytest.raises(ValueError, match="truncated at byte 4"):
        r.u32()
    r = CdrReader(ENCAPSULATION + (100).to_bytes(4, "little") + b"abc")
    with pytest.raises(ValueError, match="bad string length 100"):
        r.string()
    r = CdrReader(ENCAPSULATION + (3).to_bytes(4, "little") + b"\x00" * 4 + b"\x00" * 16)
    with pytest.raises(ValueError, match="sequence of 3 float64 truncated"):
        r.f64_sequence()


@pytest.mark.parametrize("kind", [StreamKind.POSE, StreamKind.GAZE, StreamKind.BLINK], ids=lambda k: k.value)
def test_fixed_layout_decode_raises_value_error_on_truncation(kind: StreamKind) -> None:
    d = prepared(STREAMS[kind])
    codec = codec_of(d)
    payload = encode(d)[0]
    for n in (0, 4, len(payload) // 2, len(payload) - 1):
        with pytest.raises(ValueError, match=rf"^{n}-byte message, expected {len(payload)} bytes$"):
            codec.decode(payload[:n])
        with pytest.raises(ValueError, match=rf"^{n}-byte message"):
            codec.decode_columns([payload, payload[:n]])


# -- properties ----------------------------------------------------------------------------------------
finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
quat_parts = st.tuples(*[st.floats(min_value=-1, max_value=1, allow_nan=False)] * 4).filter(
    lambda q: math.sqrt(sum(v * v for v in q)) > 1e-3)
pose_rows = st.lists(st.tuples(st.integers(min_value=0, max_value=2**31 * NS - 1), finite, finite, finite, quat_parts),
                     min_size=1, max_size=12, unique_by=lambda r: r[0])


@FAST
@given(rows=pose_rows, frame_id=st.from_regex(r"\A[A-Za-z0-9_][A-Za-z0-9_./-]{0,20}\Z"))
def test_pose_fixed_layout_round_trip(rows: list[Any], frame_id: str) -> None:
    rows = sorted(rows, key=lambda r: r[0])
    t = np.array([r[0] for r in rows], dtype=np.int64)
    q = np.array([r[4] for r in rows], dtype=np.float64)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    cols = {"x_m": [r[1] for r in rows], "y_m": [r[2] for r in rows], "z_m": [r[3] for r in rows],
            "qx": q[:, 0], "qy": q[:, 1], "qz": q[:, 2], "qw": q[:, 3]}
    d = prepare_stream("pose", "rig/body", t, cols, device="d", clock="reference", frame_id=frame_id)
    codec = codec_of(d)
    payloads = encode(d)
    for i, p in enumerate(payloads):
        assert codec.layout is not None
        assert codec.layout.matches(p)
        rec = codec.decode(p, 42)
        assert rec == (int(t[i]), 42, *(float(d.columns[k][i]) for k in ("x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")))
        msg = TS.deserialize_cdr(p, "geometry_msgs/msg/PoseStamped")
        assert rosbags_bytes(msg, "geometry_msgs/msg/PoseStamped") == p
    out = codec.decode_columns(payloads)
    assert np.array_equal(out["t_ns"], t)
    assert np.array_equal(out["qw"], d.columns["qw"])


no_nul_text = st.text(alphabet=st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",)), max_size=30)


@FAST
@given(texts=st.lists(st.tuples(no_nul_text, no_nul_text, no_nul_text), min_size=1, max_size=6))
def test_event_strings_round_trip(texts: list[tuple[str, str, str]]) -> None:
    n = len(texts)
    t = 1_772_445_600 * NS + np.arange(n, dtype=np.int64) * 1000
    cols = {"duration_ns": np.arange(n) * 7, "category": [x[0] for x in texts], "label": [x[1] for x in texts],
            "payload_json": [x[2] for x in texts]}
    d = prepare_stream("event", "notes", t, cols, device="d", clock="reference")
    codec = codec_of(d)
    payloads = encode(d)
    for i, p in enumerate(payloads):
        rec = codec.decode(p)
        assert (rec.category, rec.label, rec.payload_json) == texts[i]
        assert rec.t_ns == int(t[i])
        assert rec.duration_ns == 7 * i
        msg = T["gazelog_msgs/msg/Event"](header=header(int(t[i]), "world"), t_device_ns=int(t[i]),
                                          duration_ns=7 * i, category=texts[i][0], label=texts[i][1],
                                          payload_json=texts[i][2])
        assert rosbags_bytes(msg, "gazelog_msgs/msg/Event") == p
    assert codec.decode_columns(payloads)["label"] == [x[1] for x in texts]


def test_builders_cover_every_kind() -> None:
    assert set(STREAMS) == set(StreamKind)
    s = build_stream(StreamKind.EVENT, 5, 1)
    assert np.all(np.diff(s.t_ns) >= 0)
    assert s.t_ns[2] == s.t_ns[1]

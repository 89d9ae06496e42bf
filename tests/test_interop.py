"""Other tools read the files: rosbags' AnyReader and mcap + mcap_ros2, from the embedded schemas."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from conftest import FixtureDataset
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

import gazelog
from gazelog.formats.kinds import kind_spec
from gazelog.synthetic import WORLD_SIZE


def expected_counts(ds: gazelog.Dataset, session: str) -> dict[str, int]:
    info = ds.session(session)
    counts = {st.topic: st.sample_count for st in info.streams}
    counts["/tf"] = sum(st.sample_count for st in info.streams if st.kind == "pose")
    counts["/tf_static"] = 1
    return counts


def same(a: Any, b: Any) -> bool:
    return (isinstance(a, float) and math.isnan(a) and math.isnan(b)) or a == b


@pytest.fixture(scope="module")
def ds(fixture_dataset: FixtureDataset) -> gazelog.Dataset:
    return gazelog.open_dataset(fixture_dataset.root)


@pytest.mark.parametrize("session", ["h01", "s01"])
def test_rosbags_any_reader_counts_every_stream(ds: gazelog.Dataset, session: str) -> None:
    path = ds.root / ds.session(session).mcap
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        counts = Counter[str]()
        for conn in reader.connections:
            counts[conn.topic] += conn.msgcount
        types = {c.topic: c.msgtype for c in reader.connections}
        read = Counter(conn.topic for conn, _, _ in reader.messages())
    expected = expected_counts(ds, session)
    assert dict(counts) == expected
    assert dict(read) == {t: n for t, n in expected.items() if n}
    for st in ds.session(session).streams:
        assert types[st.topic] == kind_spec(st.kind).msg_type


def test_rosbags_any_reader_decodes_gaze_and_pose(ds: gazelog.Dataset, fixture_dataset: FixtureDataset) -> None:
    gaze = fixture_dataset.hand["p1/gaze"]
    pose = fixture_dataset.hand["p1/head"]
    path = ds.root / ds.session("h01").mcap
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        conns = {c.topic: c for c in reader.connections}
        gaze_msgs = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages([conns["/p1/gaze"]])]
        pose_msgs = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages([conns["/p1/head"]])]
    assert len(gaze_msgs) == len(gaze.t_ns)
    assert len(pose_msgs) == len(pose.t_ns)
    for i in (0, 4, 77, len(gaze.t_ns) - 1):  # row 0, 4, ... have NaN 3-D fields
        t, msg = gaze_msgs[i]
        assert t == int(gaze.t_ns[i])
        assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == t
        assert msg.header.frame_id == "p1/world_camera_optical"
        assert msg.t_device_ns == int(gaze.t_device_ns[i])
        for name, values in gaze.columns.items():
            assert same(getattr(msg, name), values[i].item()), (i, name)
    for i in (0, 123, len(pose.t_ns) - 1):
        t, msg = pose_msgs[i]
        assert t == int(pose.t_ns[i])
        p, q = msg.pose.position, msg.pose.orientation
        assert (p.x, p.y, p.z) == (pose.columns["x_m"][i], pose.columns["y_m"][i], pose.columns["z_m"][i])
        assert (q.x, q.y, q.z, q.w) == tuple(pose.columns[k][i] for k in ("qx", "qy", "qz", "qw"))
        assert msg.header.frame_id == "world"


@pytest.mark.parametrize("session", ["h01", "s01"])
def test_mcap_ros2_decodes_every_topic(ds: gazelog.Dataset, session: str) -> None:
    path = ds.root / ds.session(session).mcap
    counts = Counter[str]()
    first: dict[str, Any] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, _msg, decoded in reader.iter_decoded_messages():
            assert schema is not None
            assert schema.encoding == "ros2msg"
            assert channel.message_encoding == "cdr"
            counts[channel.topic] += 1
            first.setdefault(channel.topic, decoded)
    assert dict(counts) == {t: n for t, n in expected_counts(ds, session).items() if n}
    if session == "h01":
        js = first["/robot/joints"]
        assert list(js.name) == ["shoulder", "elbow", "wrist"]
        ev = first["/p1/events"]
        assert isinstance(ev.label, str)
        assert isinstance(ev.payload_json, str)
        tf = first["/tf_static"]
        assert tf.transforms[0].child_frame_id == "p1/world_camera_optical"


def test_mcap_ros2_decodes_gaze_values(ds: gazelog.Dataset, fixture_dataset: FixtureDataset) -> None:
    gaze = fixture_dataset.hand["p1/gaze"]
    path = ds.root / ds.session("h01").mcap
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        msgs = [d for _, _, _, d in reader.iter_decoded_messages(topics=["/p1/gaze"])]
    assert [m.norm_x for m in msgs] == gaze.columns["norm_x"].tolist()
    assert [m.eyes for m in msgs] == gaze.columns["eyes"].tolist()
    assert np.array_equal([m.point_z_m for m in msgs], gaze.columns["point_z_m"], equal_nan=True)


def test_video_mcap_decodes_with_mcap_ros2(ds: gazelog.Dataset) -> None:
    st = ds.session("s01").stream("p1/world")
    assert st.video is not None
    path = Path(ds.root / st.video)
    by_topic: dict[str, list[tuple[int, Any]]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        names = {}
        for schema, channel, msg, decoded in reader.iter_decoded_messages():
            names[channel.topic] = schema.name if schema is not None else None
            by_topic.setdefault(channel.topic, []).append((msg.log_time, decoded))
    assert names == {"/p1/world/image/compressed": "sensor_msgs/msg/CompressedImage",
                     "/p1/world/camera_info": "sensor_msgs/msg/CameraInfo",
                     "/p1/world/gaze_overlay": "foxglove_msgs/msg/ImageAnnotations"}
    w, h = WORLD_SIZE
    images = by_topic["/p1/world/image/compressed"]
    frames = ds.table("video_frame", sessions=["s01"], streams=["p1/world"])
    assert [t for t, _ in images] == frames["t"].astype("int64").tolist()
    for t, img in images[:: max(1, len(images) // 10)]:
        assert img.format == "jpeg"
        assert img.header.frame_id == "p1/world_camera_optical"
        assert img.header.stamp.sec * 1_000_000_000 + img.header.stamp.nanosec == t
        pixels = cv2.imdecode(np.frombuffer(bytes(img.data), np.uint8), cv2.IMREAD_COLOR)
        assert pixels is not None
        assert pixels.shape == (h, w, 3)
    ((t_info, info),) = by_topic["/p1/world/camera_info"]
    assert t_info == images[0][0]
    assert (info.width, info.height, info.distortion_model) == (w, h, "plumb_bob")
    assert list(info.k) == [w * 0.8, 0.0, w / 2, 0.0, w * 0.8, h / 2, 0.0, 0.0, 1.0]
    assert list(info.d) == [-0.3, 0.1, 0.0, 0.0, 0.0]
    assert list(info.p)[:3] == [w * 0.8, 0.0, w / 2]
    assert info.p[10] == 1.0
    overlays = by_topic["/p1/world/gaze_overlay"]
    assert [t for t, _ in overlays] == [t for t, _ in images]
    gaze = ds.table("gaze", sessions=["s01"], streams=["p1/gaze"])
    gt = gaze["t"].astype("int64").to_numpy()
    gpx = np.column_stack([gaze["norm_x"] * w, (1.0 - gaze["norm_y"]) * h])
    circles = 0
    period = 1_000_000_000 / 30
    for t, ov in overlays:
        assert len(ov.circles) <= 1
        assert list(ov.points) == []
        assert list(ov.texts) == []
        for c in ov.circles:
            circles += 1
            assert c.timestamp.sec * 1_000_000_000 + c.timestamp.nanosec == t
            assert 0 <= c.position.x <= w
            assert 0 <= c.position.y <= h
            # The circle sits on a gaze sample within one frame period.
            near = np.flatnonzero(np.abs(gt - t) <= period)
            assert np.any((gpx[near, 0] == c.position.x) & (gpx[near, 1] == c.position.y))
    assert circles > len(overlays) // 2

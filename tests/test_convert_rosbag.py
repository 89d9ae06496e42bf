"""The ROS bag converter: small ROS 1 and ROS 2 (sqlite3, mcap) bags written here and read back."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from gazelog.converters.rosbag import ROS_CLOCK, read_rosbag
from gazelog.converters.source import SourceRecording
from gazelog.errors import MissingFileError, NotFoundError, SourceFormatError, UnsupportedFormatError
from gazelog.formats.inputs import prepare_stream
from gazelog.formats.kinds import StreamKind
from gazelog.formats.mcap_io import StaticTransform
from gazelog.timebase import NS_PER_S

T0 = 1_700_000_000
KINDS = ("ros1", "sqlite3", "mcap")
#: (topic, message type, receive time ns, builder(types, header) -> message)
Message = tuple[str, str, int, Callable[[Any, Callable[..., Any]], Any]]


def _store(kind: str) -> Any:
    if kind != "ros1":
        return get_typestore(Stores.ROS2_HUMBLE)
    store = get_typestore(Stores.ROS1_NOETIC)  # Noetic's store lacks tf2_msgs
    store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    return store


def write_bag(kind: str, path: Path, messages: list[Message]) -> Path:
    """A bag of ``kind`` at ``path`` (``.bag`` file or ROS 2 folder) holding ``messages``."""
    store = _store(kind)
    types = store.types

    def header(sec: int, nsec: int, frame: str) -> Any:
        extra = {"seq": 3} if kind == "ros1" else {}
        return types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                            frame_id=frame, **extra)  # fmt: skip

    conns: dict[str, Any] = {}
    if kind == "ros1":
        out = path.with_suffix(".bag")
        with Writer1(out) as w1:
            for topic, typ, t, build in messages:
                if topic not in conns:
                    conns[topic] = w1.add_connection(topic, typ, typestore=store)
                w1.write(conns[topic], t, store.serialize_ros1(build(types, header), typ))
        return out
    plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
    with Writer2(path, version=9, storage_plugin=plugin) as w2:
        for topic, typ, t, build in messages:
            if topic not in conns:
                conns[topic] = w2.add_connection(topic, typ, typestore=store)
            w2.write(conns[topic], t, store.serialize_cdr(build(types, header), typ))
    return path


def _pose(i: int, frame: str = "/map", stamp: tuple[int, int] | None = None) -> Callable[..., Any]:
    sec, nsec = stamp if stamp is not None else (T0 + i, 10)

    def build(types: Any, header: Callable[..., Any]) -> Any:
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=float(i), y=2.0, z=-1.0),
            orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(i / 10), w=math.cos(i / 10)),
        )
        return types["geometry_msgs/msg/PoseStamped"](header=header(sec, nsec, frame), pose=pose)

    return build


def _transform(types: Any, header: Any, parent: str, child: str, *, xyz: tuple[float, ...], sec: int) -> Any:
    tr = types["geometry_msgs/msg/Transform"](
        translation=types["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
        rotation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sqrt(0.5), w=math.sqrt(0.5)),
    )
    return types["geometry_msgs/msg/TransformStamped"](
        header=header(sec, 0, parent), child_frame_id=child, transform=tr
    )


def _tf(i: int) -> Callable[..., Any]:
    def build(types: Any, header: Callable[..., Any]) -> Any:
        return types["tf2_msgs/msg/TFMessage"](
            transforms=[
                _transform(types, header, "world", "robot/base_link", xyz=(0.5, 0.0, 0.1 * i), sec=T0 + i),
                _transform(types, header, "robot/base_link", "tool0", xyz=(0.0, 0.0, 0.2), sec=T0 + i),
            ]
        )

    return build


def _tf_static(types: Any, header: Callable[..., Any]) -> Any:
    return types["tf2_msgs/msg/TFMessage"](
        transforms=[_transform(types, header, "world", "camera", xyz=(0.0, 0.1, 1.5), sec=0)]
    )


def _joints(i: int, names: tuple[str, ...] = ("shoulder", "elbow")) -> Callable[..., Any]:
    def build(types: Any, header: Callable[..., Any]) -> Any:
        return types["sensor_msgs/msg/JointState"](
            header=header(T0 + i, 30, ""), name=list(names), position=np.array([0.1 * i, -0.2]),
            velocity=np.array([], dtype=np.float64), effort=np.array([1.0, float(i)]),
        )  # fmt: skip

    return build


def _string(i: int) -> Callable[..., Any]:
    return lambda types, header: types["std_msgs/msg/String"](data=f"hello {i}")


def _point(i: int) -> Callable[..., Any]:
    def build(types: Any, header: Callable[..., Any]) -> Any:
        point = types["geometry_msgs/msg/Point"](x=1.0, y=float(i), z=3.0)
        return types["geometry_msgs/msg/PointStamped"](header=header(T0 + i, 40, "cam"), point=point)

    return build


def _session(n: int = 5) -> list[Message]:
    out: list[Message] = [("/tf_static", "tf2_msgs/msg/TFMessage", T0 * NS_PER_S + 1, _tf_static)]
    for i in range(n):
        base = (T0 + i) * NS_PER_S
        out += [
            ("/vrpn/Helmet/pose", "geometry_msgs/msg/PoseStamped", base + 50, _pose(i)),
            ("/tf", "tf2_msgs/msg/TFMessage", base + 60, _tf(i)),
            ("/joint_states", "sensor_msgs/msg/JointState", base + 70, _joints(i)),
            ("/chatter", "std_msgs/msg/String", base + 80, _string(i)),
            ("/point", "geometry_msgs/msg/PointStamped", base + 90, _point(i)),
        ]
    return out


def _writable(rec: SourceRecording) -> None:
    for s in rec.streams:
        prepare_stream(
            s.kind, s.stream_id, s.t_device_ns, s.columns, t_device_ns=s.t_device_ns, device=s.device, clock=s.clock,
            frame_id=s.frame_id, child_frame_id=s.child_frame_id, joints=s.joints, metadata=s.metadata,
        )  # fmt: skip


@pytest.mark.parametrize("kind", KINDS)
def test_bag_round_trip(kind: str, tmp_path: Path) -> None:
    bag = write_bag(kind, tmp_path / "session", _session())
    rec = read_rosbag(bag, participant="p1")
    assert rec.kind == "rosbag"
    assert rec.clocks == (ROS_CLOCK,)
    assert rec.metadata["ros_version"] == (1 if kind == "ros1" else 2)
    assert rec.metadata["storage"] == ("rosbag1" if kind == "ros1" else kind)
    assert rec.metadata["message_count"] == 26
    assert {s.stream_id for s in rec.streams} == {
        "ros/vrpn/helmet/pose", "tf/world/robot.base_link", "tf/robot.base_link/tool0", "tf/world/camera",
        "ros/joint_states",
    }  # fmt: skip
    pose = rec.stream("ros/vrpn/helmet/pose")
    assert pose.kind is StreamKind.POSE
    assert pose.clock == "ros"
    assert pose.participant == "p1"
    assert pose.frame_id == "map"  # ROS 1's leading slash dropped
    assert pose.metadata["ros_frame_id"] == "/map"
    assert pose.t_device_ns.tolist() == [(T0 + i) * NS_PER_S + 10 for i in range(5)]  # header stamps
    assert pose.columns["x_m"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert pose.columns["qz"][3] == pytest.approx(math.sin(0.3))
    assert pose.columns["qw"][3] == pytest.approx(math.cos(0.3))
    tf = rec.stream("tf/world/robot.base_link")
    assert tf.frame_id == "world"
    assert tf.child_frame_id == "robot/base_link"
    assert tf.columns["z_m"].tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert tf.columns["qz"][0] == pytest.approx(math.sqrt(0.5))
    assert rec.stream("tf/robot.base_link/tool0").count == 5
    # /tf_static: stamp 0, so the receive time; and a static transform of the recording.
    static = rec.stream("tf/world/camera")
    assert static.t_device_ns.tolist() == [T0 * NS_PER_S + 1]
    assert rec.static_transforms == (
        StaticTransform("world", "camera", (0.0, 0.1, 1.5), (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))),
    )
    joints = rec.stream("ros/joint_states")
    assert joints.kind is StreamKind.JOINT_STATE
    assert joints.joints == ("shoulder", "elbow")
    assert joints.columns["position_rad"][2] == pytest.approx((0.2, -0.2))
    assert joints.columns["velocity_rad_s"] == [()] * 5  # empty in every message
    assert joints.columns["effort_nm"][4] == (1.0, 4.0)
    assert joints.t_device_ns[0] == T0 * NS_PER_S + 30
    _writable(rec)
    # Other topics: copied as ROS 2 CDR with a ROS 2 .msg schema that decodes them.
    assert [c.topic for c in rec.raw_channels] == ["/chatter", "/point"]
    ros2 = get_typestore(Stores.ROS2_HUMBLE)
    for chan in rec.raw_channels:
        assert chan.clock == "ros"
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(chan.msgdef, chan.msgtype))
        assert chan.t_device_ns.tolist() == [(T0 + i) * NS_PER_S + (80 if chan.topic == "/chatter" else 90)
                                             for i in range(5)]  # fmt: skip
        msg: Any = store.deserialize_cdr(chan.messages[3], chan.msgtype)
        if chan.topic == "/chatter":
            assert msg.data == "hello 3"
            expected = ros2.serialize_cdr(ros2.types["std_msgs/msg/String"](data="hello 3"), chan.msgtype)
        else:
            assert (msg.point.y, msg.header.frame_id, msg.header.stamp.sec) == (3.0, "cam", T0 + 3)
            assert "seq" not in chan.msgdef
            r2 = ros2.types
            expected = ros2.serialize_cdr(
                r2["geometry_msgs/msg/PointStamped"](
                    header=r2["std_msgs/msg/Header"](stamp=r2["builtin_interfaces/msg/Time"](sec=T0 + 3, nanosec=40),
                                                     frame_id="cam"),
                    point=r2["geometry_msgs/msg/Point"](x=1.0, y=3.0, z=3.0),
                ),
                chan.msgtype,
                little_endian=True,
            )  # fmt: skip
        assert chan.messages[3] == bytes(expected)  # byte-identical with ROS 2's serialisation
        # Decoded as an MCAP ros2msg schema, as readers of the session MCAP will.
        decode = DecoderFactory().decoder_for("cdr", Schema(1, chan.msgdef.encode(), "ros2msg", chan.msgtype))
        assert decode is not None
        last = decode(chan.messages[4])
        if chan.topic == "/chatter":
            assert last.data == "hello 4"
        else:
            assert (last.point.y, last.header.frame_id, last.header.stamp.nanosec) == (4.0, "cam", 40)
    names = {f.name for f, _ in rec.files}
    assert names == (
        {bag.name} if kind == "ros1" else {"metadata.yaml", f"session.{'db3' if kind == 'sqlite3' else 'mcap'}"}
    )
    assert not rec.warnings


def test_topic_selection(tmp_path: Path) -> None:
    bag = write_bag("mcap", tmp_path / "b", _session())
    rec = read_rosbag(bag, topics=["joint_states", "/chatter"])
    assert [s.stream_id for s in rec.streams] == ["ros/joint_states"]
    assert [c.topic for c in rec.raw_channels] == ["/chatter"]
    assert rec.static_transforms == ()
    with pytest.raises(NotFoundError, match="/odom"):
        read_rosbag(bag, topics=["/odom"])


def test_other_pose_types(tmp_path: Path) -> None:
    def with_cov(types: Any, header: Callable[..., Any]) -> Any:
        pose = _pose(2)(types, header).pose
        cov = types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36))
        return types["geometry_msgs/msg/PoseWithCovarianceStamped"](header=header(T0, 5, "odom"), pose=cov)

    def stamped(types: Any, header: Callable[..., Any]) -> Any:
        return _transform(types, header, "map", "Odd Frame!", xyz=(1.0, 2.0, 3.0), sec=T0)

    bag = write_bag("sqlite3", tmp_path / "b", [
        ("/amcl_pose", "geometry_msgs/msg/PoseWithCovarianceStamped", T0 * NS_PER_S, with_cov),
        ("/Robot/TCP", "geometry_msgs/msg/TransformStamped", T0 * NS_PER_S, stamped),
    ])  # fmt: skip
    rec = read_rosbag(bag)
    amcl = rec.stream("ros/amcl_pose")
    assert amcl.frame_id == "odom"
    assert amcl.columns["x_m"][0] == 2.0
    assert amcl.t_device_ns[0] == T0 * NS_PER_S + 5
    tcp = rec.stream("ros/robot/tcp")
    assert tcp.frame_id == "map"
    assert tcp.child_frame_id == "Odd_Frame_"
    assert tcp.columns["z_m"][0] == 3.0
    _writable(rec)


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_non_increasing_pose_stamps(kind: str, tmp_path: Path) -> None:
    msgs: list[Message] = [
        ("/pose", "geometry_msgs/msg/PoseStamped", (T0 + i) * NS_PER_S, _pose(i, stamp=(T0 + s, 0)))
        for i, s in enumerate((0, 1, 2, 2, 1, 5))
    ]
    bag = write_bag(kind, tmp_path / "b", msgs)
    with pytest.raises(SourceFormatError) as err:
        read_rosbag(bag)
    assert err.value.path == bag
    assert err.value.location == "topic '/pose' message 3"
    assert "strictly increasing" in str(err.value)
    rec = read_rosbag(bag, lenient=True)
    assert rec.skipped == 2
    assert rec.stream("ros/pose").columns["x_m"].tolist() == [0.0, 1.0, 2.0, 5.0]
    assert rec.problems[1].startswith(f"{bag.name}: topic '/pose' message 4")


def test_joint_names_must_not_change(tmp_path: Path) -> None:
    msgs: list[Message] = [
        ("/joints", "sensor_msgs/msg/JointState", (T0 + i) * NS_PER_S, _joints(i, names))
        for i, names in enumerate([("a", "b"), ("a", "b"), ("a", "c"), ("a", "b")])
    ]
    bag = write_bag("sqlite3", tmp_path / "b", msgs)
    with pytest.raises(SourceFormatError, match=r"topic '/joints' message 2: found joint names \['a', 'c'\]"):
        read_rosbag(bag)
    rec = read_rosbag(bag, lenient=True)
    assert rec.skipped == 1
    assert rec.stream("ros/joints").count == 3


def test_bad_quaternion_and_duplicates(tmp_path: Path) -> None:
    def zero_quat(types: Any, header: Callable[..., Any]) -> Any:
        msg = _pose(1)(types, header)
        msg.pose.orientation.z = msg.pose.orientation.w = 0.0
        return msg

    msgs: list[Message] = [
        ("/tf_static", "tf2_msgs/msg/TFMessage", T0 * NS_PER_S, _tf_static),
        ("/tf_static", "tf2_msgs/msg/TFMessage", T0 * NS_PER_S, _tf_static),  # recorded twice
        ("/pose", "geometry_msgs/msg/PoseStamped", T0 * NS_PER_S, _pose(0)),
        ("/pose", "geometry_msgs/msg/PoseStamped", (T0 + 1) * NS_PER_S, zero_quat),
    ]
    bag = write_bag("ros1", tmp_path / "b", msgs)
    with pytest.raises(SourceFormatError, match=r"topic '/pose' message 1.*unit quaternion"):
        read_rosbag(bag)
    rec = read_rosbag(bag, lenient=True)
    assert rec.skipped == 1
    assert rec.stream("tf/world/camera").count == 1
    assert rec.stream("tf/world/camera").metadata["duplicates_dropped"] == 1
    assert len(rec.static_transforms) == 1


def test_simulated_time_warns(tmp_path: Path) -> None:
    msgs: list[Message] = [
        ("/pose", "geometry_msgs/msg/PoseStamped", (i + 1) * NS_PER_S, _pose(i, stamp=(i + 1, 0))) for i in range(2)
    ]
    rec = read_rosbag(write_bag("mcap", tmp_path / "b", msgs))
    assert rec.stream("ros/pose").t_device_ns.tolist() == [NS_PER_S, 2 * NS_PER_S]
    assert any("simulated time" in w for w in rec.warnings)


@pytest.mark.parametrize(("kind", "keep"), [("ros1", 0.5), ("ros1", 0.97), ("sqlite3", 0.5), ("mcap", 0.5)])
def test_truncated_bag(kind: str, keep: float, tmp_path: Path) -> None:
    bag = write_bag(kind, tmp_path / "b", _session(20))
    data_file = bag if kind == "ros1" else next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))
    data = data_file.read_bytes()
    data_file.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(SourceFormatError) as err:
        read_rosbag(bag)
    assert err.value.path == bag
    assert err.value.location == "bag"


def test_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(MissingFileError):
        read_rosbag(tmp_path / "absent.bag")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(UnsupportedFormatError, match="ROS 1"):
        read_rosbag(tmp_path / "notes.txt")
    (tmp_path / "folder").mkdir()
    with pytest.raises(SourceFormatError, match=r"metadata\.yaml"):
        read_rosbag(tmp_path / "folder")
    (tmp_path / "junk.bag").write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 40)
    with pytest.raises(SourceFormatError, match=r"junk\.bag"):
        read_rosbag(tmp_path / "junk.bag")

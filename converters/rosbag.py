"""ROS bags (ROS 1 ``.bag``, ROS 2 folders with sqlite3 or mcap storage) → :class:`SourceRecording`.

Read through ``rosbags.highlevel.AnyReader``. Poses (``PoseStamped``, ``PoseWithCovarianceStamped``,
``TransformStamped``) become POSE streams ``ros/<topic slug>``; ``TFMessage`` transforms one POSE
stream per (parent, child) pair, ``tf/<parent>/<child>``, and those of ``/tf_static`` also the
recording's static transforms; ``JointState`` a JOINT_STATE stream. Times are ``header.stamp``,
or the bag's receive time where the stamp is zero, on clock ``ros`` (Unix time of the recording
host). Every other topic is copied as :class:`RawChannel`: ROS 2 CDR (little endian) with its
ROS 2 ``.msg`` schema; ROS 1 messages are converted to CDR as ``rosbags convert`` does (the ROS 1
``Header.seq`` is dropped). Values are kept in the ROS frames they were recorded in.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gazelog.converters.source import ClockInfo, DeviceStream, Problems, RawChannel, SourceRecording
from gazelog.errors import MissingFileError, NotFoundError, SourceFormatError, UnsupportedFormatError
from gazelog.formats.kinds import StreamKind
from gazelog.formats.mcap_io import StaticTransform
from gazelog.timebase import NS_PER_S

ROS_CLOCK = ClockInfo("ros", "ROS time (Unix epoch on the recording host)", is_unix=True)
SUPPORTED = "ROS 1 .bag files and ROS 2 bags (folders with metadata.yaml, or .db3 / .mcap files)"
POSE_TYPES = (
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "geometry_msgs/msg/TransformStamped",
)
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
#: A recorded quaternion may be off unit length by this much (float32 sources) and is normalised.
QUAT_TOLERANCE = 1e-2
#: Stamps before 2000-01-01 are not Unix time (simulated time, or a clock that was never set).
_Y2000_NS = 946_684_800 * NS_PER_S
_FRAME_BAD = re.compile(r"[^A-Za-z0-9_./-]")
_SLUG_BAD = re.compile(r"[^a-z0-9_.-]")


def _frame_id(name: str) -> str:
    """A ROS frame id in the allowed pattern: no leading ``/`` (ROS 1), other characters as ``_``."""
    out = _FRAME_BAD.sub("_", name.strip().lstrip("/"))
    if not out:
        return "world"
    return out if re.match(r"[A-Za-z0-9_]", out[0]) else "_" + out


def _slug(name: str, *, keep_slashes: bool = True) -> str:
    """A topic or frame name as stream-id components (lower case, each starting with a letter or digit)."""
    parts = name.split("/") if keep_slashes else [name.replace("/", ".")]
    out = [_SLUG_BAD.sub("_", p.lower()).lstrip("_.-") for p in parts if p.strip("/")]
    return "/".join(p or "x" for p in out) or "x"


# --- accumulating samples ---------------------------------------------------------------------


@dataclass
class _Poses:
    stream_id: str
    topic: str
    msgtype: str
    frame_id: str
    child: str | None
    ros_frames: tuple[str, str]
    t: list[int] = field(default_factory=list)
    values: list[tuple[float, ...]] = field(default_factory=list)
    duplicates: int = 0


@dataclass
class _Joints:
    stream_id: str
    topic: str
    frame_id: str
    names: tuple[str, ...]
    t: list[int] = field(default_factory=list)
    position: list[tuple[float, ...]] = field(default_factory=list)
    velocity: list[tuple[float, ...]] = field(default_factory=list)
    effort: list[tuple[float, ...]] = field(default_factory=list)


@dataclass
class _Raw:
    topic: str
    msgtype: str
    msgdef: str
    t: list[int] = field(default_factory=list)
    messages: list[bytes] = field(default_factory=list)


def _stamp(header: Any, t_recv: int) -> int:
    t = int(header.stamp.sec) * NS_PER_S + int(header.stamp.nanosec)
    return t if t != 0 else t_recv


class _Converter:
    """The streams of one bag, message by message."""

    def __init__(self, problems: Problems, participant: str | None) -> None:
        self.problems = problems
        self.participant = participant
        self.poses: dict[tuple[str, ...], _Poses] = {}
        self.joints: dict[str, _Joints] = {}
        self.static: dict[tuple[str, str], StaticTransform] = {}
        self.raws: dict[str, _Raw] = {}
        self.counts: dict[str, int] = {}
        self.ids: set[str] = set()

    def unique_id(self, base: str) -> str:
        sid, k = base, 2
        while sid in self.ids:
            sid, k = f"{base}-{k}", k + 1
        self.ids.add(sid)
        return sid

    def pose(self, key: tuple[str, ...], where: str, t: int, *, make: Any, p: Any, q: Any) -> bool:
        """Add one pose sample; False (after reporting it) when it is bad."""
        pos = (float(p.x), float(p.y), float(p.z))
        quat = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
        norm = float(np.linalg.norm(quat))
        if t < 0:
            self.problems.bad(where, found=f"stamp {t} ns", expected="a stamp at or after the Unix epoch")
            return False
        if not (np.isfinite(pos).all() and np.isfinite(norm) and abs(norm - 1.0) <= QUAT_TOLERANCE):
            self.problems.bad(
                where, found=f"position {pos}, quaternion {quat.tolist()}", expected="finite values, a unit quaternion"
            )
            return False
        acc = self.poses.get(key)
        if acc is None:
            acc = self.poses[key] = make()
        value = (*pos, *(quat / norm).tolist())
        if acc.t and t <= acc.t[-1]:
            if t == acc.t[-1] and value == acc.values[-1]:
                acc.duplicates += 1  # the same message recorded twice (latched or re-published)
                return True
            self.problems.bad(where, found=f"stamp {t} ns after {acc.t[-1]} ns", expected="strictly increasing stamps")
            return False
        acc.t.append(t)
        acc.values.append(value)
        return True

    def pose_message(self, topic: str, msgtype: str, index: int, t_recv: int, msg: Any) -> None:
        where = f"topic {topic!r} message {index}"
        if msgtype == "geometry_msgs/msg/TransformStamped":
            p, q, child = msg.transform.translation, msg.transform.rotation, _frame_id(msg.child_frame_id)
        else:
            pose = msg.pose.pose if msgtype.endswith("WithCovarianceStamped") else msg.pose
            p, q, child = pose.position, pose.orientation, None
        frame = _frame_id(msg.header.frame_id)
        acc = self.poses.get((topic,))
        if acc is not None and (frame, child) != (acc.frame_id, acc.child):
            self.problems.bad(
                where, found=f"frames {frame!r} -> {child!r}", expected=f"{acc.frame_id!r} -> {acc.child!r} as before"
            )
            return

        def make() -> _Poses:
            sid = self.unique_id(f"ros/{_slug(topic)}")
            return _Poses(sid, topic, msgtype, frame, child, (msg.header.frame_id, getattr(msg, "child_frame_id", "")))

        self.pose((topic,), where, _stamp(msg.header, t_recv), make=make, p=p, q=q)

    def tf_message(self, topic: str, msgtype: str, index: int, t_recv: int, msg: Any) -> None:
        static = topic.rstrip("/").endswith("tf_static")
        for k, tr in enumerate(msg.transforms):
            parent, child = tr.header.frame_id, tr.child_frame_id
            where = f"topic {topic!r} message {index} transform {k} ({parent} -> {child})"

            def make(parent: str = parent, child: str = child) -> _Poses:
                sid = self.unique_id(f"tf/{_slug(parent, keep_slashes=False)}/{_slug(child, keep_slashes=False)}")
                return _Poses(sid, topic, msgtype, _frame_id(parent), _frame_id(child), (parent, child))

            t, r = tr.transform.translation, tr.transform.rotation
            if self.pose(("tf", parent, child), where, _stamp(tr.header, t_recv), make=make, p=t, q=r) and static:
                acc = self.poses[("tf", parent, child)]
                x, y, z, qx, qy, qz, qw = acc.values[-1]
                self.static[(parent, child)] = StaticTransform(
                    acc.frame_id, str(acc.child), (x, y, z), (qx, qy, qz, qw)
                )

    def joint_message(self, topic: str, index: int, t_recv: int, msg: Any) -> None:
        where = f"topic {topic!r} message {index}"
        names = tuple(str(n) for n in msg.name)
        acc = self.joints.get(topic)
        if acc is None:
            sid = self.unique_id(f"ros/{_slug(topic)}")
            acc = self.joints[topic] = _Joints(sid, topic, _frame_id(msg.header.frame_id), names)
        if names != acc.names:
            self.problems.bad(where, found=f"joint names {list(names)}", expected=f"{list(acc.names)} as in message 0")
            return
        arrays = []
        for name in ("position", "velocity", "effort"):
            a = np.asarray(getattr(msg, name), dtype=np.float64).ravel()
            if a.size not in (0, len(names)) or np.isinf(a).any():
                self.problems.bad(
                    where, found=f"{name} {a.tolist()}", expected=f"{len(names)} finite values (NaN allowed) or none"
                )
                return
            arrays.append(tuple(a.tolist()))
        t = _stamp(msg.header, t_recv)
        if t < 0:
            self.problems.bad(where, found=f"stamp {t} ns", expected="a stamp at or after the Unix epoch")
            return
        if acc.t and t <= acc.t[-1]:
            self.problems.bad(where, found=f"stamp {t} ns after {acc.t[-1]} ns", expected="strictly increasing stamps")
            return
        acc.t.append(t)
        acc.position.append(arrays[0])
        acc.velocity.append(arrays[1])
        acc.effort.append(arrays[2])

    def add(self, reader: Any, cdr: Any, conn: Any, t_recv: int, data: bytes) -> None:
        """One message of the bag: deserialised into a stream, or kept (as ROS 2 CDR) for its raw channel."""
        topic, typ = conn.topic, conn.msgtype
        index = self.counts[topic] = self.counts.get(topic, -1) + 1
        msg: Any = None
        try:
            if typ in POSE_TYPES or typ in TF_TYPES or typ == JOINT_STATE_TYPE:
                msg = reader.deserialize(data, typ)
            elif reader.is2 and bytes(data[:2]) != b"\x00\x01":  # big-endian CDR
                msg = reader.typestore.deserialize_cdr(data, typ)
                data = bytes(reader.typestore.serialize_cdr(msg, typ, little_endian=True))
            elif cdr is not None:
                data = bytes(cdr.ros1_to_cdr(data, typ))
        except Exception as err:  # rosbags' own, struct and index errors on a damaged message
            self.problems.bad(
                f"topic {topic!r} message {index}", found=f"{type(err).__name__}: {err}", expected=f"a valid {typ}"
            )
            return
        if typ in POSE_TYPES:
            self.pose_message(topic, typ, index, t_recv, msg)
        elif typ in TF_TYPES:
            self.tf_message(topic, typ, index, t_recv, msg)
        elif typ == JOINT_STATE_TYPE:
            self.joint_message(topic, index, t_recv, msg)
        else:
            raw = self.raws.get(topic)
            if raw is None:
                store = cdr if cdr is not None else reader.typestore
                raw = self.raws[topic] = _Raw(topic, typ, store.generate_msgdef(typ, ros_version=2)[0])
            raw.t.append(t_recv)
            raw.messages.append(bytes(data))

    def streams(self) -> list[DeviceStream]:
        out = []
        for acc in self.poses.values():
            v = np.array(acc.values, dtype=np.float64).reshape(-1, 7)
            cols = {name: v[:, k] for k, name in enumerate(("x_m", "y_m", "z_m", "qx", "qy", "qz", "qw"))}
            meta: dict[str, Any] = {"topic": acc.topic, "msgtype": acc.msgtype, "ros_frame_id": acc.ros_frames[0]}
            if acc.child is not None:
                meta["ros_child_frame_id"] = acc.ros_frames[1]
            if acc.duplicates:
                meta["duplicates_dropped"] = acc.duplicates
            out.append(
                self._stream(
                    StreamKind.POSE, acc.stream_id, acc.t, cols, frame_id=acc.frame_id, meta=meta, child=acc.child
                )
            )
        for j in self.joints.values():
            if not j.t:
                continue  # every message was bad
            joint_cols: dict[str, Any] = {
                "position_rad": j.position,
                "velocity_rad_s": j.velocity,
                "effort_nm": j.effort,
            }
            meta = {"topic": j.topic, "msgtype": JOINT_STATE_TYPE}
            out.append(
                self._stream(
                    StreamKind.JOINT_STATE, j.stream_id, j.t, joint_cols, frame_id=j.frame_id, meta=meta, joints=j.names
                )
            )
        return out

    def _stream(
        self,
        kind: StreamKind,
        sid: str,
        t: list[int],
        cols: dict[str, Any],
        *,
        frame_id: str,
        meta: dict[str, Any],
        child: str | None = None,
        joints: tuple[str, ...] = (),
    ) -> DeviceStream:
        return DeviceStream(
            kind=kind,
            stream_id=sid,
            clock=ROS_CLOCK.clock_id,
            t_device_ns=np.array(t, dtype=np.int64),
            columns=cols,
            device="ros",
            frame_id=frame_id,
            participant=self.participant,
            child_frame_id=child,
            joints=joints,
            metadata=meta,
        )


# --- the bag ---------------------------------------------------------------------------------


def _corrupt(path: Path, err: BaseException) -> SourceFormatError:
    text = str(err) or type(err).__name__
    return SourceFormatError(path, location="bag", found=f"{type(err).__name__}: {text}", expected="a readable ROS bag")


def _open(path: Path) -> Any:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not path.exists():
        raise MissingFileError(f"no ROS bag at {path}", path=path)
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise SourceFormatError(path, location="metadata.yaml", found="no such file", expected="a ROS 2 bag folder")
    if path.is_file() and path.suffix not in (".bag", ".db3", ".mcap"):
        raise UnsupportedFormatError(path, found=f"a {path.suffix or 'suffix-less'} file", supported=SUPPORTED)
    store = get_typestore(Stores.ROS1_NOETIC if path.suffix == ".bag" else Stores.ROS2_HUMBLE)
    reader = AnyReader([path], default_typestore=store)
    try:
        reader.open()
    except Exception as err:  # rosbags raises many kinds (its own, apsw, struct, assertion) on damage
        raise _corrupt(path, err) from err
    return reader


def _cdr_store(reader: Any) -> Any:
    """The types to write ROS 1 messages as ROS 2 CDR with: the bag's, with ROS 2's ``Header``."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.EMPTY)
    header = get_typestore(Stores.ROS2_HUMBLE).fielddefs["std_msgs/msg/Header"]
    store.register({**reader.typestore.fielddefs, "std_msgs/msg/Header": header})
    return store


def read_rosbag(
    path: str | Path, *, participant: str | None = None, lenient: bool = False, topics: Sequence[str] | None = None
) -> SourceRecording:
    """Read a ROS 1 or ROS 2 bag: poses, TF and joint states as streams, other topics as raw channels.

    ``topics`` limits the conversion to those topics. A damaged bag raises
    :class:`SourceFormatError`; so do bad messages, unless ``lenient`` skips and counts them.
    """
    path = Path(path)
    problems = Problems(path, lenient=lenient)
    reader = _open(path)
    try:
        available = sorted({c.topic for c in reader.connections})
        wanted = None if topics is None else {t if t.startswith("/") else "/" + t for t in topics}
        missing = sorted((wanted or set()) - set(available))
        if missing:
            raise NotFoundError("topic", missing[0], available=available)
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        try:
            records = list(reader.messages(connections=conns)) if conns else []
        except Exception as err:  # a damaged chunk or page
            raise _corrupt(path, err) from err
        conv = _Converter(problems, participant)
        cdr = None if reader.is2 else _cdr_store(reader)
        for conn, t_recv, data in records:
            conv.add(reader, cdr, conn, t_recv, data)
        ros_version = 2 if reader.is2 else 1
        message_count = int(reader.message_count)
    finally:
        reader.close()
    streams = conv.streams()
    channels = tuple(
        RawChannel(r.topic, r.msgtype, r.msgdef, ROS_CLOCK.clock_id, np.array(r.t, dtype=np.int64), tuple(r.messages))
        for r in conv.raws.values()
    )
    warnings = []
    first = min((int(s.t_device_ns[0]) for s in streams if s.count), default=None)
    if first is not None and first < _Y2000_NS:
        warnings.append(f"{path.name}: stamps start at {first} ns, before 2000: simulated time, not Unix time?")
    files = sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]
    storage = "rosbag1" if ros_version == 1 else ("mcap" if any(f.suffix == ".mcap" for f in files) else "sqlite3")
    meta = {"ros_version": ros_version, "storage": storage, "message_count": message_count}
    meta |= {"topics": len(available), "converted_topics": len(conv.counts)}
    return SourceRecording(
        path=path,
        kind="rosbag",
        clocks=(ROS_CLOCK,),
        streams=tuple(streams),
        static_transforms=tuple(conv.static.values()),
        raw_channels=channels,
        files=tuple((f, "rosbag") for f in files),
        metadata=meta,
        skipped=problems.skipped,
        problems=tuple(problems.listed),
        warnings=tuple(warnings),
    )


__all__ = ["JOINT_STATE_TYPE", "POSE_TYPES", "ROS_CLOCK", "SUPPORTED", "TF_TYPES", "read_rosbag"]

"""Writing the session MCAP files (profile ``ros2``, CDR messages, ``ros2msg`` schemas)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np
from mcap.writer import CompressionType, Writer

from gazelog.errors import InvalidDataError
from gazelog.formats.cdr import CdrWriter
from gazelog.formats.codecs import Payloads, StreamCodec, encode_tf
from gazelog.formats.inputs import StreamData
from gazelog.formats.kinds import StreamKind
from gazelog.formats.typestore import MESSAGE_ENCODING, SCHEMA_ENCODING, schema_text, typestore

#: Uncompressed bytes per chunk of the numeric MCAP: small chunks keep window reads cheap,
#: since a reader parses every record of each chunk it touches.
NUMERIC_CHUNK_BYTES = 256 * 1024
VIDEO_CHUNK_BYTES = 1024 * 1024
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"


def _qos(durability: int) -> str:
    """rosbag2's ``offered_qos_profiles`` YAML (reliable, keep-last 1; durability 1 = transient local, 2 = volatile)."""
    inf = "\n    sec: 2147483647\n    nsec: 4294967295"
    return (
        f"- history: 1\n  depth: 1\n  reliability: 1\n  durability: {durability}\n"
        f"  deadline:{inf}\n  lifespan:{inf}\n  liveliness: 1\n"
        f"  liveliness_lease_duration:{inf}\n  avoid_ros_namespace_conventions: false\n"
    )


QOS_VOLATILE = _qos(2)
QOS_LATCHED = _qos(1)


@dataclass(frozen=True)
class StaticTransform:
    """A fixed transform ``parent → child`` (e.g. head rigid body → scene camera)."""

    parent: str
    child: str
    translation_m: tuple[float, float, float]
    rotation_xyzw: tuple[float, float, float, float]


@dataclass(frozen=True)
class Attachment:
    name: str
    data: bytes
    media_type: str


class _Channels:
    """Schema and channel registration, one schema per message type."""

    def __init__(self, writer: Writer) -> None:
        self.writer = writer
        self.schemas: dict[str, int] = {}

    def channel(self, topic: str, msg_type: str, metadata: Mapping[str, str]) -> int:
        if msg_type not in self.schemas:
            self.schemas[msg_type] = self.writer.register_schema(
                name=msg_type, encoding=SCHEMA_ENCODING, data=schema_text(msg_type)
            )
        cid: int = self.writer.register_channel(
            topic=topic,
            message_encoding=MESSAGE_ENCODING,
            schema_id=self.schemas[msg_type],
            metadata=dict(metadata),
        )
        return cid


def _start(f: BinaryIO, library: str, chunk_bytes: int, compression: CompressionType) -> Writer:
    w = Writer(f, chunk_size=chunk_bytes, compression=compression)
    w.start(profile="ros2", library=library)
    return w


def write_session_mcap(
    f: BinaryIO,
    *,
    library: str,
    streams: Sequence[StreamData],
    static_transforms: Sequence[StaticTransform],
    attachments: Sequence[Attachment],
    metadata: Mapping[str, Mapping[str, str]],
    start_ns: int,
) -> None:
    """All non-video streams in one file, messages in log-time order across topics."""
    w = _start(f, library, NUMERIC_CHUNK_BYTES, CompressionType.ZSTD)
    ch = _Channels(w)
    batches: list[tuple[int, Any, Payloads]] = []
    for s in streams:
        meta = {"offered_qos_profiles": QOS_VOLATILE, "gazelog.stream": s.id, "gazelog.kind": s.spec.kind.value}
        cid = ch.channel(s.topic, s.spec.msg_type, meta)
        codec = StreamCodec(s.spec, s.frame_id, s.joints)
        batches.append((cid, s.t_ns, codec.encode(s.t_ns, s.t_device_ns, s.columns)))
    poses = [s for s in streams if s.spec.kind is StreamKind.POSE]
    if poses:
        tf = ch.channel(
            TF_TOPIC, "tf2_msgs/msg/TFMessage", {"offered_qos_profiles": QOS_VOLATILE, "gazelog.derived": "pose"}
        )
        for s in poses:
            batches.append((tf, s.t_ns, encode_tf(s.frame_id, s.child_frame_id or s.id, s.t_ns, s.columns)))
    if static_transforms:
        cid = ch.channel(TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage", {"offered_qos_profiles": QOS_LATCHED})
        data = _tf_static(static_transforms, start_ns)
        w.add_message(cid, log_time=start_ns, data=data, publish_time=start_ns, sequence=0)
    for name, record in metadata.items():
        w.add_metadata(name, dict(record))
    for a in attachments:
        w.add_attachment(create_time=start_ns, log_time=start_ns, name=a.name, media_type=a.media_type, data=a.data)
    _write_merged(w, batches)
    w.finish()  # type: ignore[no-untyped-call]


def _write_merged(w: Writer, batches: Sequence[tuple[int, Any, Payloads]]) -> None:
    if not batches:
        return
    t_all = np.concatenate([b[1] for b in batches])
    which = np.concatenate([np.full(len(b[1]), i, dtype=np.int32) for i, b in enumerate(batches)])
    row = np.concatenate([np.arange(len(b[1]), dtype=np.int64) for b in batches])
    order = np.argsort(t_all, kind="stable")
    cids = [b[0] for b in batches]
    payloads = [b[2] for b in batches]
    add = w.add_message
    for t, i, r in zip(t_all[order].tolist(), which[order].tolist(), row[order].tolist(), strict=True):
        add(cids[i], t, payloads[i][r], t, r & 0xFFFFFFFF)


def _tf_static(transforms: Sequence[StaticTransform], t_ns: int) -> bytes:
    w = CdrWriter()
    w.u32(len(transforms))
    for tr in transforms:
        w.header(t_ns, tr.parent)
        w.string(tr.child)
        for v in (*tr.translation_m, *tr.rotation_xyzw):
            w.f64(float(v))
    return w.getvalue()


@dataclass(frozen=True)
class CameraIntrinsics:
    """A camera model for ``sensor_msgs/CameraInfo``: pinhole matrix plus distortion."""

    width_px: int
    height_px: int
    camera_matrix: tuple[tuple[float, float, float], ...]
    distortion: tuple[float, ...]
    #: ``plumb_bob`` (k1 k2 p1 p2 k3), ``rational_polynomial`` (8 coefficients) or
    #: ``equidistant`` (fisheye k1-k4), as ROS names them.
    distortion_model: str = "plumb_bob"


def camera_info_cdr(intr: CameraIntrinsics, t_ns: int, frame_id: str) -> bytes:
    ts = typestore()
    t = ts.types
    k = np.asarray(intr.camera_matrix, dtype=np.float64).reshape(9)
    # Projection of the unrectified camera: P = [K | 0].
    p = np.hstack([k.reshape(3, 3), np.zeros((3, 1))]).reshape(12)
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    msg = t["sensor_msgs/msg/CameraInfo"](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id
        ),
        height=intr.height_px,
        width=intr.width_px,
        distortion_model=intr.distortion_model,
        d=np.asarray(intr.distortion, dtype=np.float64),
        k=k,
        r=np.eye(3).reshape(9),
        p=p,
        binning_x=0,
        binning_y=0,
        roi=t["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )
    return bytes(ts.serialize_cdr(msg, "sensor_msgs/msg/CameraInfo"))


def compressed_image_cdr(t_ns: int, frame_id: str, image_format: str, data: bytes) -> bytes:
    w = CdrWriter()
    w.header(t_ns, frame_id)
    w.string(image_format)
    w.bytes_sequence(data)
    return w.getvalue()


def gaze_overlay_cdr(t_ns: int, pixel: tuple[float, float] | None) -> bytes:
    """``foxglove_msgs/ImageAnnotations`` with one circle at the gaze pixel (none when gaze is missing)."""
    w = CdrWriter()
    if pixel is None:
        w.u32(0)
    else:
        w.u32(1)
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        w.i32(sec)
        w.u32(nanosec)
        for v in (pixel[0], pixel[1], 24.0, 3.0, 0.1, 0.9, 0.2, 0.35, 0.1, 0.9, 0.2, 1.0):
            w.f64(v)
    w.u32(0)
    w.u32(0)
    return w.getvalue()


def overlay_topic(video_topic: str) -> str:
    return video_topic + "/gaze_overlay"


def image_topic(video_topic: str) -> str:
    return video_topic + "/image/compressed"


def camera_info_topic(video_topic: str) -> str:
    return video_topic + "/camera_info"


def write_video_mcap(
    f: BinaryIO,
    *,
    library: str,
    frames: StreamData,
    images: Iterable[bytes],
    image_format: str,
    intrinsics: CameraIntrinsics | None,
    gaze_pixels: Sequence[tuple[float, float] | None] | None,
) -> list[int]:
    """One video's frames as ``CompressedImage``; returns the size of every image."""
    w = _start(f, library, VIDEO_CHUNK_BYTES, CompressionType.NONE)
    ch = _Channels(w)
    meta = {"offered_qos_profiles": QOS_VOLATILE, "gazelog.stream": frames.id}
    img = ch.channel(image_topic(frames.topic), "sensor_msgs/msg/CompressedImage", meta)
    frame_id = frames.frame_id
    t_list = frames.t_ns.tolist()
    if intrinsics is not None and t_list:
        info = ch.channel(
            camera_info_topic(frames.topic), "sensor_msgs/msg/CameraInfo", {"offered_qos_profiles": QOS_LATCHED}
        )
        w.add_message(info, t_list[0], camera_info_cdr(intrinsics, t_list[0], frame_id), t_list[0], 0)
    ov = ch.channel(overlay_topic(frames.topic), "foxglove_msgs/msg/ImageAnnotations", meta) if gaze_pixels else None
    sizes: list[int] = []
    it = iter(images)
    for i, t in enumerate(t_list):
        data = next(it, None)
        if data is None:
            raise InvalidDataError(
                f"video {frames.id!r} images", found=f"{i} images", expected=f"{len(t_list)}, one per frame"
            )
        w.add_message(img, t, compressed_image_cdr(t, frame_id, image_format, data), t, i)
        sizes.append(len(data))
        if ov is not None and gaze_pixels is not None:
            w.add_message(ov, t, gaze_overlay_cdr(t, gaze_pixels[i]), t, i)
    if next(it, None) is not None:
        raise InvalidDataError(
            f"video {frames.id!r} images", found="more images than frames", expected=f"{len(t_list)}"
        )
    w.finish()  # type: ignore[no-untyped-call]
    return sizes

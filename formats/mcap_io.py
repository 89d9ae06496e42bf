"""Writing the session MCAP files (profile ``ros2``, CDR messages, ``ros2msg`` schemas)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np

from gazelog.errors import InvalidDataError
from gazelog.formats.cdr import CdrWriter
from gazelog.formats.codecs import Payloads, StreamCodec, encode_tf
from gazelog.formats.inputs import StreamData
from gazelog.formats.kinds import StreamKind
from gazelog.formats.mcap_writer import McapStreamWriter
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
class PassThroughChannel:
    """Messages of a source topic with no stream kind (a ROS bag's other topics), copied as they are.

    They go into the session MCAP beside the streams, with their own ``ros2msg`` schema; the
    manifest does not list them and the Parquet tables do not hold them.
    """

    topic: str
    msg_type: str
    #: The ``ros2msg`` schema text (the definition and its dependencies).
    schema_text: str
    t_ns: Any
    payloads: tuple[bytes, ...]


@dataclass(frozen=True)
class Attachment:
    name: str
    data: bytes
    media_type: str


class _Channels:
    """Schema and channel registration, one schema per message type."""

    def __init__(self, writer: McapStreamWriter) -> None:
        self.writer = writer
        self.schemas: dict[str, int] = {}

    def channel(self, topic: str, msg_type: str, metadata: Mapping[str, str]) -> int:
        if msg_type not in self.schemas:
            self.schemas[msg_type] = self.writer.add_schema(msg_type, SCHEMA_ENCODING, schema_text(msg_type))
        return self.writer.add_channel(topic, MESSAGE_ENCODING, self.schemas[msg_type], metadata)


def _add(w: McapStreamWriter, channel: int, t_ns: Any, payloads: Payloads) -> None:
    if payloads.fixed_size:
        w.add_messages(channel, t_ns, payloads.buffer, fixed_size=payloads.fixed_size)
    else:
        w.add_messages(channel, t_ns, list(payloads))


def write_session_mcap(
    f: BinaryIO,
    *,
    library: str,
    streams: Sequence[StreamData],
    static_transforms: Sequence[StaticTransform],
    attachments: Sequence[Attachment],
    metadata: Mapping[str, Mapping[str, str]],
    start_ns: int,
    passthrough: Sequence[PassThroughChannel] = (),
) -> None:
    """All non-video streams in one file; each chunk holds one stream's messages (a pose stream's
    together with its ``/tf`` mirror)."""
    w = McapStreamWriter(f, library=library, compression="zstd", chunk_bytes=NUMERIC_CHUNK_BYTES)
    ch = _Channels(w)
    tf = None
    if any(s.spec.kind is StreamKind.POSE for s in streams):
        tf = ch.channel(
            TF_TOPIC, "tf2_msgs/msg/TFMessage", {"offered_qos_profiles": QOS_VOLATILE, "gazelog.derived": "pose"}
        )
    tf_static = None
    if static_transforms:
        tf_static = ch.channel(TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage", {"offered_qos_profiles": QOS_LATCHED})
    for s in streams:
        meta = {"offered_qos_profiles": QOS_VOLATILE, "gazelog.stream": s.id, "gazelog.kind": s.spec.kind.value}
        cid = ch.channel(s.topic, s.spec.msg_type, meta)
        payloads = StreamCodec(s.spec, s.frame_id, s.joints).encode(s.t_ns, s.t_device_ns, s.columns)
        if s.spec.kind is StreamKind.POSE and tf is not None:
            mirror = encode_tf(s.frame_id, s.child_frame_id or s.id, s.t_ns, s.columns)
            w.add_paired_messages(
                (cid, tf), s.t_ns, (payloads.buffer, mirror.buffer), (payloads.fixed_size, mirror.fixed_size)
            )
        else:
            _add(w, cid, s.t_ns, payloads)
    if tf_static is not None:
        w.add_messages(tf_static, [start_ns], [_tf_static(static_transforms, start_ns)])
    for pc in passthrough:
        sid = w.add_schema(pc.msg_type, SCHEMA_ENCODING, pc.schema_text.encode("utf-8"))
        cid = w.add_channel(pc.topic, MESSAGE_ENCODING, sid, {"gazelog.passthrough": "true"})
        if len(pc.payloads):
            w.add_messages(cid, pc.t_ns, list(pc.payloads))
    for name, record in metadata.items():
        w.add_metadata(name, dict(record))
    for a in attachments:
        w.add_attachment(a.name, a.media_type, a.data, log_time_ns=start_ns, create_time_ns=start_ns)
    w.finish()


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
) -> None:
    """One video's frames as ``CompressedImage`` (uncompressed chunks: JPEG does not shrink)."""
    w = McapStreamWriter(f, library=library, compression="", chunk_bytes=VIDEO_CHUNK_BYTES)
    ch = _Channels(w)
    meta = {"offered_qos_profiles": QOS_VOLATILE, "gazelog.stream": frames.id}
    img = ch.channel(image_topic(frames.topic), "sensor_msgs/msg/CompressedImage", meta)
    info = None
    if intrinsics is not None:
        info = ch.channel(
            camera_info_topic(frames.topic), "sensor_msgs/msg/CameraInfo", {"offered_qos_profiles": QOS_LATCHED}
        )
    ov = ch.channel(overlay_topic(frames.topic), "foxglove_msgs/msg/ImageAnnotations", meta) if gaze_pixels else None
    t_ns = frames.t_ns
    t_list = t_ns.tolist()
    it = iter(images)
    # Images arrive one by one (decoded and encoded lazily): write a chunk's worth at a time.
    batch: list[bytes] = []
    batch_start = batch_bytes = 0
    for i, t in enumerate(t_list):
        data = next(it, None)
        if data is None:
            raise InvalidDataError(
                f"video {frames.id!r} images", found=f"{i} images", expected=f"{len(t_list)}, one per frame"
            )
        batch.append(compressed_image_cdr(t, frames.frame_id, image_format, data))
        batch_bytes += len(batch[-1])
        if batch_bytes >= VIDEO_CHUNK_BYTES:
            w.add_messages(img, t_ns[batch_start : i + 1], batch, first_sequence=batch_start)
            batch, batch_start, batch_bytes = [], i + 1, 0
    if next(it, None) is not None:
        raise InvalidDataError(
            f"video {frames.id!r} images", found="more images than frames", expected=f"{len(t_list)}"
        )
    if batch:
        w.add_messages(img, t_ns[batch_start:], batch, first_sequence=batch_start)
    if info is not None and t_list:
        w.add_messages(info, t_ns[:1], [camera_info_cdr(intrinsics, t_list[0], frames.frame_id)])  # type: ignore[arg-type]
    if ov is not None and gaze_pixels is not None:
        w.add_messages(ov, t_ns, [gaze_overlay_cdr(t, px) for t, px in zip(t_list, gaze_pixels, strict=True)])
    w.finish()

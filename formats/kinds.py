"""Stream kinds: the closed vocabulary of what a gazelog stream can hold.

Each kind fixes a record type (:mod:`gazelog.formats.records`), a Parquet schema, an MCAP
message type, and the time rule of its samples. Everything else in the format is derived
from this table, so adding a kind is one entry here, one record, and one ``.msg`` file.
"""

from __future__ import annotations

import enum
import typing
from dataclasses import dataclass
from functools import cached_property

import pyarrow as pa

from gazelog.formats import records

#: Unit of a column, by the suffix of its name. Columns without a listed suffix are unitless
#: (quaternion components, normalised coordinates, confidences, counts, names).
UNIT_SUFFIXES: dict[str, str] = {
    "_rad_s": "rad/s",
    "_ns": "ns",
    "_mm": "mm",
    "_m": "m",
    "_px": "px",
    "_deg": "deg",
    "_rad": "rad",
    "_nm": "N·m",
}


def unit_of(column: str) -> str:
    """The unit a column's name declares (``""`` for unitless columns)."""
    for suffix, unit in UNIT_SUFFIXES.items():
        if column.endswith(suffix):
            return unit
    return ""


class StreamKind(enum.Enum):
    """What a stream holds. The value is the table name and the ``kind`` in the manifest."""

    POSE = "pose"
    POINT = "point"
    GAZE = "gaze"
    GAZE_RAY = "gaze_ray"
    PUPIL = "pupil"
    VIDEO_FRAME = "video_frame"
    EVENT = "event"
    TRIAL = "trial"
    LABEL = "label"
    BLINK = "blink"
    FIXATION = "fixation"
    JOINT_STATE = "joint_state"


class ColumnType(enum.Enum):
    INT64 = "int64"
    FLOAT64 = "float64"
    STRING = "string"
    FLOAT64_LIST = "list<float64>"

    @property
    def arrow(self) -> pa.DataType:
        return _ARROW_TYPES[self]


_ARROW_TYPES: dict[ColumnType, pa.DataType] = {
    ColumnType.INT64: pa.int64(),
    ColumnType.FLOAT64: pa.float64(),
    ColumnType.STRING: pa.dictionary(pa.int32(), pa.string()),
    ColumnType.FLOAT64_LIST: pa.list_(pa.float64()),
}

_PY_TYPES: dict[object, ColumnType] = {
    "int": ColumnType.INT64,
    "float": ColumnType.FLOAT64,
    "str": ColumnType.STRING,
    "tuple[float, ...]": ColumnType.FLOAT64_LIST,
}

#: The time column of every table: ``timestamp[ns, UTC]``, equal to the MCAP log time.
TIME_COLUMN = "t"
#: The stream id column of every table (dictionary-encoded string).
STREAM_COLUMN = "stream"
#: Added by readers from the hive partition ``session=<id>``; not stored in the files.
SESSION_COLUMN = "session"


@dataclass(frozen=True)
class Column:
    name: str
    type: ColumnType

    @property
    def unit(self) -> str:
        return unit_of(self.name)


@dataclass(frozen=True)
class KindSpec:
    """The fixed facts of one stream kind."""

    kind: StreamKind
    record: type[tuple[object, ...]]
    msg_type: str
    #: Samples (``True``) need strictly increasing times and have a nominal rate; events
    #: (``False``) only need non-decreasing times.
    sampled: bool
    description: str

    @cached_property
    def columns(self) -> tuple[Column, ...]:
        """The record's payload columns, after ``t_ns`` and ``t_device_ns``."""
        hints = typing.get_type_hints(self.record)
        names = self.record._fields  # type: ignore[attr-defined]
        out = []
        for name in names[2:]:
            key = _type_key(hints[name])
            out.append(Column(name, _PY_TYPES[key]))
        return tuple(out)

    @property
    def column_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.columns)

    @property
    def is_custom_msg(self) -> bool:
        return self.msg_type.startswith("gazelog_msgs/")

    def arrow_schema(self) -> pa.Schema:
        """The Parquet schema of this kind's table (without schema-level metadata)."""
        fields = [
            pa.field(TIME_COLUMN, pa.timestamp("ns", tz="UTC"), nullable=False),
            pa.field("t_device_ns", pa.int64(), nullable=False, metadata={"unit": "ns"}),
            pa.field(STREAM_COLUMN, pa.dictionary(pa.int32(), pa.string()), nullable=False),
        ]
        for col in self.columns:
            meta = {"unit": col.unit} if col.unit else None
            fields.append(pa.field(col.name, col.type.arrow, nullable=False, metadata=meta))
        return pa.schema(fields)


def _type_key(hint: object) -> str:
    if hint is int:
        return "int"
    if hint is float:
        return "float"
    if hint is str:
        return "str"
    if typing.get_origin(hint) is tuple and typing.get_args(hint) == (float, ...):
        return "tuple[float, ...]"
    raise TypeError(f"unsupported record field type {hint!r}")


KINDS: dict[StreamKind, KindSpec] = {
    spec.kind: spec
    for spec in (
        KindSpec(
            StreamKind.POSE,
            records.PoseRecord,
            "geometry_msgs/msg/PoseStamped",
            True,
            "rigid-body pose (position in metres, xyzw quaternion)",
        ),
        KindSpec(
            StreamKind.POINT,
            records.PointRecord,
            "geometry_msgs/msg/PointStamped",
            True,
            "tracked 3-D point, e.g. a motion-capture marker (position in metres)",
        ),
        KindSpec(
            StreamKind.GAZE,
            records.GazeRecord,
            "gazelog_msgs/msg/Gaze",
            True,
            "head-mounted eye-tracker gaze in the scene camera",
        ),
        KindSpec(
            StreamKind.GAZE_RAY,
            records.GazeRayRecord,
            "gazelog_msgs/msg/GazeRay",
            True,
            "gaze ray (origin, unit direction) in a 3-D frame",
        ),
        KindSpec(
            StreamKind.PUPIL, records.PupilRecord, "gazelog_msgs/msg/Pupil", True, "pupil datum of one eye camera"
        ),
        KindSpec(
            StreamKind.VIDEO_FRAME,
            records.VideoFrameRecord,
            "gazelog_msgs/msg/VideoFrame",
            True,
            "frame index of a video (images in the session's video MCAP)",
        ),
        KindSpec(
            StreamKind.EVENT,
            records.EventRecord,
            "gazelog_msgs/msg/Event",
            False,
            "point or interval event (annotation, notification)",
        ),
        KindSpec(
            StreamKind.TRIAL,
            records.TrialRecord,
            "gazelog_msgs/msg/Trial",
            False,
            "trial segment with action and condition",
        ),
        KindSpec(
            StreamKind.LABEL,
            records.LabelRecord,
            "gazelog_msgs/msg/GazeCueLabel",
            False,
            "gaze-cue label of a world-video frame",
        ),
        KindSpec(StreamKind.BLINK, records.BlinkRecord, "gazelog_msgs/msg/Blink", False, "blink interval"),
        KindSpec(StreamKind.FIXATION, records.FixationRecord, "gazelog_msgs/msg/Fixation", False, "fixation interval"),
        KindSpec(
            StreamKind.JOINT_STATE,
            records.JointStateRecord,
            "sensor_msgs/msg/JointState",
            True,
            "robot joint positions, velocities and efforts",
        ),
    )
}


def kind_spec(kind: StreamKind | str) -> KindSpec:
    """The spec of a kind, by enum or by its string value."""
    from gazelog.errors import NotFoundError

    try:
        return KINDS[StreamKind(kind)]
    except ValueError:
        raise NotFoundError("stream kind", str(kind), available=[k.value for k in StreamKind]) from None

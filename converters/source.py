"""What a converter hands on: a source recording's streams in its device's own time.

A converter parses one source (a Pupil recording folder, a Motive CSV, a VR log, a ROS bag)
into a :class:`SourceRecording`: its streams with device timestamps, the clock anchors it
recorded (e.g. Pupil's system time at the start), its videos and its side files. It knows
nothing about the other sources of the session; :mod:`gazelog.converters.session` maps every
clock to the session's reference clock (:mod:`gazelog.sync`) and writes the session.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.errors import SourceFormatError
from gazelog.formats.kinds import StreamKind
from gazelog.formats.mcap_io import Attachment, CameraIntrinsics, StaticTransform

IntArray = npt.NDArray[np.int64]

#: How many skipped records a lenient conversion lists by location (the rest are only counted).
MAX_LISTED_PROBLEMS = 20


def nominal_rate_hz(t_ns: npt.ArrayLike, segment: npt.ArrayLike | None = None) -> float | None:
    """The rate of the median sampling period, rounded to whole Hz (``None`` without two distinct times).

    Periods are taken between distinct sorted times within a clock segment, so interleaved,
    repeated or reset timestamps do not count; gaps (drops, occlusions) barely move a median.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    seg = np.zeros(len(t), dtype=np.int64) if segment is None else np.asarray(segment, dtype=np.int64)
    order = np.lexsort((t, seg))
    dt = np.diff(t[order])[np.diff(seg[order]) == 0]
    dt = dt[dt > 0]
    if not len(dt):
        return None
    return float(max(1, round(1_000_000_000 / float(np.median(dt)))))


@dataclass(frozen=True)
class DeviceStream:
    """One stream in its device's time.

    ``t_device_ns`` is in recording order; it need not be sorted (Pupil's pupil data is not),
    but it must be unique within a clock segment. ``segment`` gives each sample's clock
    segment (0, 1, … after each reset of the device clock); ``None`` means one segment.
    ``columns`` are exactly the columns of the kind (see :mod:`gazelog.formats.records`).
    """

    kind: StreamKind
    stream_id: str
    clock: str
    t_device_ns: IntArray
    columns: dict[str, Any]
    device: str
    frame_id: str = "world"
    participant: str | None = None
    rate_hz: float | None = None
    child_frame_id: str | None = None
    joints: tuple[str, ...] = ()
    metadata: dict[str, Any] = field(default_factory=dict)
    segment: npt.NDArray[np.int64] | None = None

    @property
    def count(self) -> int:
        return len(self.t_device_ns)


@dataclass(frozen=True)
class DeviceVideo:
    """A video file and the device time of each of its frames.

    ``frame_index[i]`` is the index of the frame in the file whose timestamp is
    ``t_device_ns[i]`` (frames without a timestamp, or dropped for being out of order, are
    absent). ``gaze_stream`` names the gaze stream drawn over the video in viewers.
    """

    stream_id: str
    clock: str
    path: Path
    t_device_ns: IntArray
    frame_index: IntArray
    width_px: int
    height_px: int
    device: str
    frame_id: str
    participant: str | None = None
    rate_hz: float | None = None
    intrinsics: CameraIntrinsics | None = None
    gaze_stream: str | None = None
    segment: npt.NDArray[np.int64] | None = None


@dataclass(frozen=True)
class RawChannel:
    """A topic copied as it is into the session MCAP (ROS 2 CDR messages and their ``.msg`` schema)."""

    topic: str
    msgtype: str
    #: ROS 2 ``.msg`` text with its dependencies, as rosbags' typestore / the MCAP ``ros2msg`` schema expects.
    msgdef: str
    clock: str
    t_device_ns: IntArray
    #: CDR little endian, ROS 2 serialisation, one per time.
    messages: tuple[bytes, ...]


@dataclass(frozen=True)
class ClockAnchor:
    """A recorded correspondence of a device time and Unix time, with its uncertainty.

    Examples: Pupil's ``start_time_synced_s`` and ``start_time_system_s``; Motive's first frame
    and its ``Capture Start Time`` (local time, ms resolution, from an unsynchronised PC);
    a VR log's per-row PC ticks.
    """

    clock: str
    device_ns: int
    unix_ns: int
    #: One standard deviation of ``unix_ns`` as an estimate of the true Unix time.
    uncertainty_ns: int
    source: str
    segment: int = 0


@dataclass(frozen=True)
class ClockInfo:
    """A clock the source's streams use: what it is, and how many segments (resets) it has."""

    clock_id: str
    description: str
    segments: int = 1
    #: True when the device times already are Unix time on the reference host (ROS stamps).
    is_unix: bool = False


@dataclass
class Problems:
    """Bad records: raised at once in strict mode, skipped and counted with ``lenient``."""

    path: Path
    lenient: bool = False
    skipped: int = 0
    listed: list[str] = field(default_factory=list)

    def bad(self, location: str, *, found: Any, expected: str) -> None:
        """Report a bad record; returns only in lenient mode (the caller then skips it)."""
        if not self.lenient:
            raise SourceFormatError(self.path, location=location, found=found, expected=expected)
        self.skipped += 1
        if len(self.listed) < MAX_LISTED_PROBLEMS:
            self.listed.append(f"{self.path.name}: {location}: found {found}, expected {expected}")


@dataclass(frozen=True)
class SourceRecording:
    """Everything one converter read from one source."""

    #: The file or folder converted.
    path: Path
    #: ``pupil``, ``pupil_export``, ``motive``, ``vr`` or ``rosbag`` (the study file's source kinds).
    kind: str
    clocks: tuple[ClockInfo, ...]
    streams: tuple[DeviceStream, ...] = ()
    videos: tuple[DeviceVideo, ...] = ()
    anchors: tuple[ClockAnchor, ...] = ()
    static_transforms: tuple[StaticTransform, ...] = ()
    attachments: tuple[Attachment, ...] = ()
    #: Topics copied through to the session MCAP as they are (ROS bags' other topics).
    raw_channels: tuple[RawChannel, ...] = ()
    #: Files read, for the provenance (sha256 and size): (path, role).
    files: tuple[tuple[Path, str], ...] = ()
    #: Facts about the source worth keeping (software version, take name, export rate, ...).
    metadata: Mapping[str, Any] = field(default_factory=dict)
    #: Records skipped in lenient mode, and the first few of them by location.
    skipped: int = 0
    problems: tuple[str, ...] = ()
    #: Things the user should know that are not errors (e.g. "no world video: pass --video none").
    warnings: tuple[str, ...] = ()

    def stream(self, stream_id: str) -> DeviceStream:
        from gazelog.errors import NotFoundError

        for s in self.streams:
            if s.stream_id == stream_id:
                return s
        raise NotFoundError("stream", stream_id, available=[s.stream_id for s in self.streams])

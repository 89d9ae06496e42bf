"""Typed records: one NamedTuple per stream kind, the single source of the column lists.

A record is one sample (or event) of a stream. Its fields, in order, are the columns of the
kind's Parquet table (``t_ns`` is stored as the ``t`` timestamp column) and, for gazelog's own
message types, the fields of the ``.msg`` definition after the header. Types map as
``int → int64``, ``float → float64``, ``str → string``, ``tuple[float, ...] → list<float64>``.
Units are in the names (see :data:`gazelog.formats.kinds.UNIT_SUFFIXES`).
"""

from __future__ import annotations

from typing import NamedTuple


class PoseRecord(NamedTuple):
    """A rigid-body pose in the stream's frame (``world`` for mocap): position and xyzw quaternion."""

    t_ns: int
    t_device_ns: int
    x_m: float
    y_m: float
    z_m: float
    qx: float
    qy: float
    qz: float
    qw: float


class PointRecord(NamedTuple):
    """A tracked 3-D point (a motion-capture marker) in the stream's frame (``world`` for mocap)."""

    t_ns: int
    t_device_ns: int
    x_m: float
    y_m: float
    z_m: float


class GazeRecord(NamedTuple):
    """A head-mounted eye tracker's gaze sample.

    ``norm_x``/``norm_y`` are normalised scene-camera image coordinates (origin bottom-left,
    as Pupil writes them). The 3-D fields are in the scene camera's optical frame (x right,
    y down, z forward), in metres; NaN where the source has no 3-D gaze. ``eyes`` is a bit
    mask of the eyes that contributed (1 = eye0, 2 = eye1, 3 = both, 0 = unknown).
    """

    t_ns: int
    t_device_ns: int
    confidence: float
    norm_x: float
    norm_y: float
    point_x_m: float
    point_y_m: float
    point_z_m: float
    eye0_center_x_m: float
    eye0_center_y_m: float
    eye0_center_z_m: float
    eye0_normal_x: float
    eye0_normal_y: float
    eye0_normal_z: float
    eye1_center_x_m: float
    eye1_center_y_m: float
    eye1_center_z_m: float
    eye1_normal_x: float
    eye1_normal_y: float
    eye1_normal_z: float
    eyes: int


class GazeRayRecord(NamedTuple):
    """A gaze ray (origin and unit direction) in the stream's 3-D frame."""

    t_ns: int
    t_device_ns: int
    confidence: float
    origin_x_m: float
    origin_y_m: float
    origin_z_m: float
    direction_x: float
    direction_y: float
    direction_z: float


class PupilRecord(NamedTuple):
    """One eye camera's pupil datum (2-D detection merged with the 3-D model where present)."""

    t_ns: int
    t_device_ns: int
    eye_id: int
    confidence: float
    norm_x: float
    norm_y: float
    diameter_px: float
    diameter_3d_mm: float
    model_confidence: float
    theta_rad: float
    phi_rad: float
    circle_normal_x: float
    circle_normal_y: float
    circle_normal_z: float


class VideoFrameRecord(NamedTuple):
    """One frame of a video: its index in the source video and its size."""

    t_ns: int
    t_device_ns: int
    frame_index: int
    width_px: int
    height_px: int


class EventRecord(NamedTuple):
    """A point or interval event (annotation, notification, hotkey); ``payload_json`` holds extras."""

    t_ns: int
    t_device_ns: int
    duration_ns: int
    category: str
    label: str
    payload_json: str


class TrialRecord(NamedTuple):
    """A trial segment of a study: what was done (action), under which condition, with what."""

    t_ns: int
    t_device_ns: int
    duration_ns: int
    trial_id: str
    action: str
    condition: str
    object_name: str


class LabelRecord(NamedTuple):
    """A gaze-cue label of a world-video frame (or of a gaze sample), from one label source."""

    t_ns: int
    t_device_ns: int
    frame_index: int
    cue: str
    source: str
    annotator: str
    revision: int
    score: float
    angle_deg: float


class BlinkRecord(NamedTuple):
    """A blink interval."""

    t_ns: int
    t_device_ns: int
    duration_ns: int
    confidence: float


class FixationRecord(NamedTuple):
    """A fixation interval with its mean gaze position (3-D fields in the scene-camera optical frame)."""

    t_ns: int
    t_device_ns: int
    duration_ns: int
    confidence: float
    norm_x: float
    norm_y: float
    dispersion_deg: float
    point_x_m: float
    point_y_m: float
    point_z_m: float


class JointStateRecord(NamedTuple):
    """Robot joint states; the joint names are the stream's ``joints`` (same order)."""

    t_ns: int
    t_device_ns: int
    position_rad: tuple[float, ...]
    velocity_rad_s: tuple[float, ...]
    effort_nm: tuple[float, ...]

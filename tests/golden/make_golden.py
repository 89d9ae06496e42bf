"""Write the golden conformance dataset ``tests/golden/dataset/`` and its dump ``expected.json``.

Run from the repository root::

    python tests/golden/make_golden.py

It deletes and rewrites ``dataset/``, ``sources/notes.txt`` and ``expected.json``. Only rerun it
when the format is meant to change, and review the diff of ``expected.json``: the point of the
golden files is that any drift of the writer or the reader fails ``tests/test_golden.py``.

The dataset is one session ``g01`` (participants ``p1`` and ``p2``) with every stream kind, a few
hand-written samples each (exact values, no randomness): two poses, a marker point, gaze with NaN 3-D fields and
every ``eyes`` mask, a gaze ray, pupil eye 0 and eye 1, a 5-frame 16x12 JPEG video with camera
intrinsics and a gaze overlay, events, trials, labels of several cues, blinks, fixations and a
3-joint robot joint state; two clocks (the identity ``reference`` and ``p1/pupil`` with offset,
drift and a reset, i.e. two segments), two static transforms, a JSON attachment, an MCAP
metadata record and a provenance source file (``sources/notes.txt``, written here).

Determinism. Everything the writer is given is fixed, so the data is the same on every run:

* the Parquet *column data* and the MCAP *message payloads, schemas, channels, metadata and
  attachments* are byte-identical on every run (they are fixed little-endian encodings of fixed
  inputs; the test rewrites the dataset and compares them);
* ``created_utc`` in the provenance is wall-clock time: it is overwritten with
  :data:`CREATED_UTC` in ``gazelog.json`` after writing. ``gazelog.json`` is not covered by any
  checksum (the manifest's sha256s cover the data files only), so this edit is safe;
* ``converter_version`` is passed explicitly (by default it is the library version);
* the source is recorded under a relative ``name`` (by default its absolute path);
* with the same library and dependency versions, a rerun reproduces every file byte for byte
  (checked when these files were made). Whole files are *not* reproducible across versions:
  every MCAP header carries the library string ``gazelog <version>``, and every Parquet footer
  carries pyarrow's ``created_by`` (``parquet-cpp-arrow version X``); zstd output may change with
  the zstd version. So the manifest's file sha256s and sizes hold for the committed files only;
* JPEG bytes depend on the libjpeg inside OpenCV; :func:`write_golden` therefore takes
  ``images`` so a test can rewrite the dataset with the committed images;
* the writer's lock file ``.gazelog.lock`` (empty, left in the dataset root) is removed.
"""

from __future__ import annotations

import importlib.util
import json
import math
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gazelog.clock import ClockModel, ClockSegment, identity_clock
from gazelog.formats.mcap_io import CameraIntrinsics
from gazelog.formats.writer import LOCK, DatasetWriter

HERE = Path(__file__).resolve().parent
DATASET = HERE / "dataset"
EXPECTED = HERE / "expected.json"
SOURCES = HERE / "sources"

NAN = math.nan
MS = 1_000_000
#: 2026-03-02T10:00:00Z.
START = 1_772_445_600_000_000_000
CREATED_UTC = "2026-03-02T12:00:00Z"
SESSION = "g01"
CONVERTER = "gazelog.golden"
CONVERTER_VERSION = "golden-1"
WIDTH, HEIGHT = 16, 12

STUDY = {
    "id": "golden",
    "name": "gazelog golden conformance dataset",
    "description": "Hand-written values covering every stream kind (tests/golden/make_golden.py).",
    "time_zone": "Europe/Lisbon",
}
PARTICIPANTS = [
    {"id": "p1", "metadata": {"handedness": "right", "age_group": "25-34"}},
    {"id": "p2", "metadata": {"handedness": "left"}},
]
NOTES = (
    "gazelog golden dataset, session g01\n"
    "Hand-written values; no recording took place.\n"
    "p1 wears the eye tracker; p2 has one wrist marker; the robot reports three joints.\n"
)
#: A small excerpt in the style of a Pupil Player ``info.player.json`` (written here, not copied).
INFO_PLAYER = {
    "duration_s": 0.14,
    "meta_version": "2.3",
    "min_player_version": "2.0",
    "recording_name": "golden-g01",
    "recording_software_name": "Pupil Capture",
    "recording_software_version": "3.5.1",
    "recording_uuid": "00000000-0000-4000-8000-000000000001",
    "start_time_synced_s": 12345.6789,
    "start_time_system_s": 1772445600.0,
    "system_info": "golden",
}

# -- clocks --------------------------------------------------------------------------------
#: ``p1/pupil``: device time ~12345.6789 s (host uptime) drifting +25 ppm, then reset at
#: START + 45 ms to ~3.2 s, drifting -12.5 ppm.
RESET = START + 45 * MS
PUPIL_CLOCK = ClockModel(
    "p1/pupil",
    (
        ClockSegment(START - 1_000 * MS, RESET, START - 12_345_678_900_000, 25.0, 12_345_678_900_000),
        ClockSegment(RESET, START + 10_000 * MS, RESET - 3_200_000_000, -12.5, 3_200_000_000),
    ),
    method="manual",
    quality={"residual_rms_ms": 0.4, "confidence": 0.93},
    description="p1's Pupil Capture host clock (hand-written model with a reset)",
)
REFERENCE_CLOCK = identity_clock("reference", "the session's reference clock (motion capture)")


def _t(offsets_ns: Sequence[int]) -> np.ndarray[Any, np.dtype[np.int64]]:
    return START + np.asarray(offsets_ns, dtype=np.int64)


def _cols(names: Sequence[str], rows: Sequence[Sequence[Any]]) -> dict[str, Any]:
    """Columns from rows; float columns become float arrays, int columns int arrays."""
    out: dict[str, Any] = {}
    for j, name in enumerate(names):
        values = [r[j] for r in rows]
        if all(isinstance(v, str) for v in values):
            out[name] = values
        elif all(isinstance(v, int) for v in values):
            out[name] = np.array(values, dtype=np.int64)
        else:
            out[name] = np.array(values, dtype=np.float64)
    return out


# -- streams -------------------------------------------------------------------------------
POSE_COLS = ("x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")
HEAD_T = [k * 10 * MS for k in range(8)]
HEAD = [
    (0.1000, -0.7000, 1.2000, 0.0, 0.0, 0.0, 1.0),
    (0.1010, -0.6995, 1.2001, 0.0, 0.0, 0.28, 0.96),
    (0.1025, -0.6990, 1.2003, 0.6, 0.0, 0.0, 0.8),
    (0.1040, -0.6984, 1.2004, 0.0, 0.6, 0.0, 0.8),
    (0.1052, -0.6979, 1.2004, 0.5, 0.5, 0.5, 0.5),
    (0.1060, -0.6975, 1.2002, -0.5, 0.5, -0.5, 0.5),
    (0.1071, -0.6970, 1.2000, 0.0, 0.0, -0.28, 0.96),
    (0.1080, -0.6966, 1.1998, 0.0, 0.0, 0.0, -1.0),
]
WRIST_T = [5 * MS + k * 10 * MS for k in range(6)]
WRIST = [
    (0.00, 0.45, 0.85, 0.0, 0.0, 0.6, 0.8),
    (0.01, 0.44, 0.86, 0.0, 0.0, 0.6, 0.8),
    (0.03, 0.42, 0.87, 0.0, 0.0, 0.28, 0.96),
    (0.06, 0.39, 0.88, 0.0, 0.0, 0.0, 1.0),
    (0.10, 0.35, 0.88, 0.0, 0.0, -0.28, 0.96),
    (0.15, 0.30, 0.87, 0.0, 0.0, -0.6, 0.8),
]
MARKER_T = [2 * MS + k * 10 * MS for k in range(4)]
MARKER = [(0.12, -0.68, 1.25), (0.121, -0.679, 1.251), (0.123, -0.677, 1.252), (0.124, -0.676, 1.252)]

GAZE_T = [0, 10_000_400, 19_999_100, 30_000_200, 40_000_000, 50_000_700, 59_999_500, 70_000_100, 80_000_000,
          90_000_300]
#: Per sample: confidence, norm_x, norm_y, point (or None), eye0 (center, normal) (or None),
#: eye1 (or None), eyes.
E0C, E1C = (0.030, 0.021, -0.018), (-0.031, 0.020, -0.019)
GAZE_SAMPLES: list[tuple[Any, ...]] = [
    (0.95, 0.50, 0.50, (0.00, 0.00, 0.80), (E0C, (-0.036, -0.026, 0.999)), (E1C, (0.037, -0.024, 0.999)), 3),
    (0.91, 0.52, 0.49, (0.02, 0.01, 0.81), (E0C, (-0.012, -0.014, 0.9998)), None, 1),
    (0.91, 0.55, 0.47, None, None, None, 1),
    (0.42, 0.49, 0.52, (-0.01, -0.02, 0.79), None, (E1C, (0.026, -0.051, 0.9984)), 2),
    (0.97, 0.48, 0.53, (-0.02, -0.03, 0.80), (E0C, (-0.062, -0.064, 0.996)), (E1C, (0.013, -0.063, 0.998)), 3),
    (NAN, 0.47, 0.55, None, None, None, 2),
    (0.05, NAN, NAN, None, None, None, 0),
    (0.85, 0.53, 0.46, (0.03, 0.04, 0.82), (E0C, (0.0, 0.023, 0.9997)), (E1C, (0.074, 0.024, 0.997)), 3),
    (0.99, 0.54, 0.45, (0.04, 0.05, 0.83), (E0C, (0.012, 0.035, 0.9993)), (E1C, (0.085, 0.036, 0.9957)), 3),
    (0.76, 0.56, 0.44, None, None, None, 1),
]


def gaze_columns() -> dict[str, Any]:
    rows = []
    for conf, nx, ny, point, eye0, eye1, eyes in GAZE_SAMPLES:
        row: list[Any] = [conf, nx, ny, *(point or (NAN,) * 3)]
        for eye in (eye0, eye1):
            row += [*eye[0], *eye[1]] if eye else [NAN] * 6
        rows.append([*row, eyes])
    names = ["confidence", "norm_x", "norm_y", "point_x_m", "point_y_m", "point_z_m"]
    for k in (0, 1):
        names += [f"eye{k}_center_{a}_m" for a in "xyz"] + [f"eye{k}_normal_{a}" for a in "xyz"]
    return _cols([*names, "eyes"], rows)


RAY_COLS = ("confidence", "origin_x_m", "origin_y_m", "origin_z_m", "direction_x", "direction_y", "direction_z")
RAY_T = [k * 10 * MS + 1 * MS for k in range(6)]
RAY = [
    (0.95, 0.18, -0.70, 1.22, 0.0, 0.0, 1.0),
    (0.91, 0.18, -0.70, 1.22, 0.6, 0.0, 0.8),
    (0.91, 0.18, -0.70, 1.22, 0.0, -0.6, 0.8),
    (0.42, 0.19, -0.69, 1.22, 0.36, 0.48, 0.8),
    (NAN, NAN, NAN, NAN, NAN, NAN, NAN),
    (0.97, 0.19, -0.69, 1.22, -0.48, 0.36, 0.8),
]

PUPIL_COLS = ("eye_id", "confidence", "norm_x", "norm_y", "diameter_px", "diameter_3d_mm", "model_confidence",
              "theta_rad", "phi_rad", "circle_normal_x", "circle_normal_y", "circle_normal_z")
PUPIL0_T = [2 * MS + k * 5 * MS for k in range(6)]
PUPIL0 = [
    (0, 0.98, 0.51, 0.48, 41.5, 3.62, 0.85, 1.5708, -1.5708, 0.0, 0.0, -1.0),
    (0, 0.97, 0.52, 0.48, 41.7, 3.63, 0.85, 1.58, -1.56, 0.01, -0.0092, -0.9999),
    (0, 0.35, 0.50, 0.47, 39.0, NAN, 0.0, NAN, NAN, NAN, NAN, NAN),
    (0, 0.96, 0.53, 0.49, 42.0, 3.65, 0.86, 1.59, -1.55, 0.0208, -0.0192, -0.9996),
    (0, 0.99, 0.53, 0.50, 42.1, 3.66, 0.86, 1.6, -1.54, 0.0308, -0.0292, -0.9991),
    (0, 0.0, NAN, NAN, 0.0, NAN, 0.86, NAN, NAN, NAN, NAN, NAN),
]
PUPIL1_T = [3 * MS + k * 5 * MS for k in range(5)]
PUPIL1 = [
    (1, 0.93, 0.47, 0.52, 40.2, 3.55, 0.8, 1.55, -1.6, -0.0208, 0.0208, -0.9996),
    (1, 0.94, 0.47, 0.53, 40.3, 3.56, 0.8, 1.55, -1.61, -0.0308, 0.0208, -0.9993),
    (1, 0.95, 0.46, 0.53, 40.5, 3.57, 0.81, 1.54, -1.62, -0.0408, 0.0308, -0.9987),
    (1, 0.50, 0.46, 0.54, 38.8, NAN, 0.81, NAN, NAN, NAN, NAN, NAN),
    (1, 0.96, 0.45, 0.55, 40.8, 3.58, 0.82, 1.53, -1.63, -0.0508, 0.0408, -0.9979),
]

VIDEO_T = [0, 33_333_333, 66_666_667, 100_000_000, 133_333_333]
VIDEO_FRAME_INDEX = [120, 121, 122, 123, 124]
INTRINSICS = CameraIntrinsics(
    WIDTH, HEIGHT, ((14.0, 0.0, 8.0), (0.0, 14.5, 6.0), (0.0, 0.0, 1.0)), (-0.25, 0.08, 0.001, -0.002, 0.0),
)

EVENT_COLS = ("duration_ns", "category", "label", "payload_json")
EVENT_T = [1 * MS, 50 * MS, 50 * MS, 120 * MS]
EVENTS = [
    (0, "notification", "calibration.successful", '{"method": "screen marker", "subject": "calibration.successful"}'),
    (30 * MS, "annotation", "handover ✓", '{"by": "Zoë", "hotkey": "h"}'),
    (0, "hotkey", "h", "{}"),
    (0, "notification", "recording.stopped", ""),
]

TRIAL_COLS = ("duration_ns", "trial_id", "action", "condition", "object_name")
TRIAL_T = [0, 40 * MS, 95 * MS]
TRIALS = [
    (40 * MS, "p1-t000", "pick_and_place", "empty", "cup_empty"),
    (50 * MS, "p1-t001", "handover", "half", "cup_half"),
    (35 * MS, "p1-t002", "reception", "full", "cup_full"),
]

LABEL_COLS = ("frame_index", "cue", "source", "annotator", "revision", "score", "angle_deg")
LABEL_T = [VIDEO_T[0], VIDEO_T[0], VIDEO_T[1], VIDEO_T[2], VIDEO_T[3], VIDEO_T[4]]
LABELS = [
    (120, "cup", "manual", "ann1", 1, 1.0, NAN),
    (120, "face", "model:golden-v0", "", 0, 0.62, 3.5),
    (121, "own_hand", "manual", "ann1", 1, 1.0, NAN),
    (122, "other_hand", "manual", "ann2", 2, 1.0, NAN),
    (123, "no_gaze", "model:golden-v0", "", 0, 0.91, NAN),
    (124, "final_position", "manual", "ann1", 1, 1.0, 12.25),
]

BLINK_COLS = ("duration_ns", "confidence")
BLINK_T = [8 * MS, 61 * MS, 110 * MS]
BLINKS = [(15 * MS, 0.8), (22 * MS, 0.67), (0, NAN)]

FIXATION_COLS = ("duration_ns", "confidence", "norm_x", "norm_y", "dispersion_deg", "point_x_m", "point_y_m",
                 "point_z_m")
FIXATION_T = [0, 40 * MS, 70 * MS, 100 * MS]
FIXATIONS = [
    (35 * MS, 0.93, 0.51, 0.49, 1.2, 0.01, -0.01, 0.80),
    (25 * MS, 0.88, 0.48, 0.53, 0.9, NAN, NAN, NAN),
    (20 * MS, 0.91, 0.53, 0.46, 1.5, 0.03, 0.04, 0.82),
    (30 * MS, 0.80, 0.55, 0.44, 2.25, NAN, NAN, NAN),
]

JOINTS = ("panda_joint1", "panda_joint2", "panda_joint3")
JOINT_T = [-5 * MS + k * 20 * MS for k in range(5)]
JOINT_STATES = {
    "position_rad": [(0.0, -0.785, 0.0), (0.01, -0.78, 0.002), (0.025, -0.77, 0.005), (0.04, -0.755, 0.009),
                     (0.05, -0.74, 0.012)],
    "velocity_rad_s": [(0.0, 0.0, 0.0), (0.5, 0.25, 0.1), (0.75, 0.5, 0.15), (0.75, 0.75, 0.2), (0.5, 0.75, 0.15)],
    "effort_nm": [(0.0, -12.5, 0.0), (0.8, -12.25, 0.1), (1.1, -12.0, 0.2), (1.0, -11.5, 0.3), ()],
}


def frame_pixels(i: int) -> np.ndarray[Any, np.dtype[np.uint8]]:
    """The fixed 16x12 BGR image of frame ``i``: gradients plus a white square that moves."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
    img = np.stack([(x * 16) % 256, (y * 20) % 256, np.full_like(x, (i * 50 + 30) % 256)], axis=-1).astype(np.uint8)
    img[4:8, 2 + 2 * i : 6 + 2 * i] = 255
    return img


def encode_images() -> list[bytes]:
    import cv2

    out = []
    for i in range(len(VIDEO_T)):
        ok, buf = cv2.imencode(".jpg", frame_pixels(i), [cv2.IMWRITE_JPEG_QUALITY, 90])
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        out.append(buf.tobytes())
    return out


def write_golden(root: str | Path, *, images: Sequence[bytes] | None = None, sources: str | Path = SOURCES,
                 created_utc: str = CREATED_UTC) -> Path:
    """Write the golden dataset into ``root`` (deleted first); ``images`` default to :func:`encode_images`."""
    root = Path(root)
    if root.exists():
        shutil.rmtree(root)
    sources = Path(sources)
    sources.mkdir(parents=True, exist_ok=True)
    notes = sources / "notes.txt"
    notes.write_bytes(NOTES.encode("utf-8"))
    pupil = PUPIL_CLOCK

    def dev(offsets: Sequence[int]) -> np.ndarray[Any, np.dtype[np.int64]]:
        return pupil.to_device(_t(offsets))

    p1_pupil = {"device": "Pupil Labs Core (Pupil Capture 3.5)", "clock": "p1/pupil", "participant": "p1"}
    with DatasetWriter(root, study=STUDY, participants=PARTICIPANTS) as writer, writer.session(
        SESSION, participants=["p1", "p2"], metadata={"repetition": 1, "condition_order": "A-B"},
        converter=CONVERTER, converter_version=CONVERTER_VERSION,
        options={"golden": True, "rate_hz": 100.0, "note": "hand-written"},
    ) as sw:
        sw.add_clock(REFERENCE_CLOCK)
        sw.add_clock(pupil)
        mocap = {"device": "OptiTrack Motive 3.1", "clock": "reference", "rate_hz": 100.0, "frame_id": "world"}
        sw.add_stream("pose", "p1/head", _t(HEAD_T), _cols(POSE_COLS, HEAD), participant="p1", **mocap)
        sw.add_stream("pose", "p2/wrist", _t(WRIST_T), _cols(POSE_COLS, WRIST), participant="p2",
                      child_frame_id="p2/wrist_marker", **mocap)
        sw.add_stream("point", "motive/markers/p1_head_1", _t(MARKER_T), _cols(("x_m", "y_m", "z_m"), MARKER),
                      **mocap)
        sw.add_stream("gaze", "p1/gaze", _t(GAZE_T), gaze_columns(), t_device_ns=dev(GAZE_T), rate_hz=100.0,
                      frame_id="p1/world_camera_optical", metadata={"mapper": "3d", "note": "NaN = 2-D only"},
                      **p1_pupil)
        sw.add_stream("gaze_ray", "p1/gaze_ray", _t(RAY_T), _cols(RAY_COLS, RAY), device="gazelog.golden",
                      clock="reference", participant="p1", rate_hz=100.0, frame_id="world",
                      derived_from=("p1/gaze", "p1/head"))
        sw.add_stream("pupil", "p1/pupil0", _t(PUPIL0_T), _cols(PUPIL_COLS, PUPIL0), t_device_ns=dev(PUPIL0_T),
                      rate_hz=200.0, frame_id="p1/eye0_camera", **p1_pupil)
        sw.add_stream("pupil", "p1/pupil1", _t(PUPIL1_T), _cols(PUPIL_COLS, PUPIL1), t_device_ns=dev(PUPIL1_T),
                      rate_hz=200.0, frame_id="p1/eye1_camera", **p1_pupil)
        sw.add_video("p1/world", _t(VIDEO_T), np.array(VIDEO_FRAME_INDEX), width_px=WIDTH, height_px=HEIGHT,
                     images=list(images) if images is not None else encode_images(), image_format="jpeg",
                     intrinsics=INTRINSICS, gaze_stream="p1/gaze", t_device_ns=dev(VIDEO_T),
                     rate_hz=30.0, frame_id="p1/world_camera_optical",
                     **{**p1_pupil, "device": "Pupil Labs Core world camera"})
        sw.add_stream("event", "p1/events", _t(EVENT_T), _cols(EVENT_COLS, EVENTS), t_device_ns=dev(EVENT_T),
                      **{**p1_pupil, "device": "Pupil Capture notifications"})
        sw.add_stream("trial", "p1/trials", _t(TRIAL_T), _cols(TRIAL_COLS, TRIALS), device="experimenter log",
                      clock="reference", participant="p1")
        sw.add_stream("label", "p1/labels", _t(LABEL_T), _cols(LABEL_COLS, LABELS), t_device_ns=dev(LABEL_T),
                      frame_id="p1/world_camera_optical", derived_from=("p1/world",),
                      **{**p1_pupil, "device": "gazelog annotate"})
        sw.add_stream("blink", "p1/blinks", _t(BLINK_T), _cols(BLINK_COLS, BLINKS), t_device_ns=dev(BLINK_T),
                      **p1_pupil)
        sw.add_stream("fixation", "p1/fixations", _t(FIXATION_T), _cols(FIXATION_COLS, FIXATIONS),
                      t_device_ns=dev(FIXATION_T), frame_id="p1/world_camera_optical", **p1_pupil)
        sw.add_stream("joint_state", "robot/joints", _t(JOINT_T),
                      {k: [tuple(v) for v in rows] for k, rows in JOINT_STATES.items()},
                      device="Franka Emika Panda (franka_ros2)", clock="reference", rate_hz=50.0,
                      frame_id="robot_base", joints=JOINTS)
        sw.add_static_transform("p1/head", "p1/world_camera_optical", (0.08, 0.0, 0.02), (0.5, -0.5, 0.5, -0.5))
        sw.add_static_transform("world", "robot_base", (1.0, 0.0, 0.75), (0.0, 0.0, 0.28, 0.96))
        sw.add_attachment("pupil/info.player.json",
                          (json.dumps(INFO_PLAYER, indent=1, sort_keys=True) + "\n").encode("utf-8"),
                          "application/json")
        sw.add_metadata("golden.recording", {"operator": "golden", "room": "lab-2", "lighting_lux": 350,
                                             "notes": "hand-written values"})
        sw.add_source(notes, role="notes", name="sources/notes.txt")
    manifest_path = root / "gazelog.json"
    manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    for session in manifest["sessions"]:
        session["provenance"]["created_utc"] = created_utc
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    (root / LOCK).unlink(missing_ok=True)
    return root


def load_dump_module() -> Any:
    """``tests/golden/dump.py`` as a module (under a name that cannot clash)."""
    name = "gazelog_golden_dump"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, HERE / "dump.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def main() -> None:
    write_golden(DATASET)
    dump = load_dump_module()
    EXPECTED.write_text(dump.to_text(dump.dump_dataset(DATASET)), encoding="utf-8")
    total = sum(p.stat().st_size for p in HERE.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    print(f"wrote {DATASET} and {EXPECTED} ({total} bytes under {HERE})")


if __name__ == "__main__":
    main()

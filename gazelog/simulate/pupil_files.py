"""Write a Pupil Labs Core recording folder exactly as Pupil Capture 3.x writes it.

Pupil Capture records to ``<session>/<NNN>/``. What it writes there, and why it looks the way
it does (see ``shared/reference/source-formats.md`` section 1):

* ``*.pldata``: a plain concatenation of msgpack records ``(topic, payload)``, where the payload
  is the datum packed a second time (``msgpack.packb(datum, use_bin_type=True)``), so a reader
  can skip a datum without decoding it. ``<name>_timestamps.npy`` (float64, 1-D) holds one
  timestamp per record, in file order: entry *i* belongs to record *i*.
* ``pupil.pldata``: every eye frame gives a ``pupil.<eye>.2d`` datum (the "2d c++" ellipse
  detector) and a ``pupil.<eye>.3d`` datum (pye3d, which fits an eye model to the ellipses).
  The recorder stores them in the order they *arrive* from the two eye processes, so the
  timestamps go backwards whenever eye0 and eye1 overtake each other.
* ``gaze.pldata``: the 3-D gazer's output, with the full pupil datums it used as ``base_data``.
* ``notify.pldata``: the last calibration (setup and result notifications) that Capture copies
  in at record start, then every notification sent with ``record: True``.
* ``annotation.pldata``, ``world.mp4`` + ``world_timestamps.npy`` + ``world.intrinsics``
  (msgpack), ``info.player.json`` (``sort_keys``, indent 4) and ``user_info.csv``.

The 2d and 3d pupil datums are built from the eye directions the simulator computed, through the
model of the Pupil Core eye cameras in :mod:`gazelog.simulate.pupil_datums`. Everything is
written to a hidden sibling folder that is renamed into place at the end, so a failure never
leaves a half-written recording behind.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import uuid
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import msgpack
import numpy as np
import numpy.typing as npt

from gazelog.errors import CorruptFileError, InvalidDataError, UsageError
from gazelog.simulate.camera import BODY_TO_OPTICAL, WorldCamera
from gazelog.simulate.pupil_datums import EYE_SPHERE_CENTER_MM, EyeDatums, eye_camera_rotation, eye_datums

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

META_VERSION = "2.3"
MIN_PLAYER_VERSION = "2.0"
SOFTWARE_NAME = "Pupil Capture"
#: OpenCV fourccs tried for ``world.mp4``, in order. "MJPG" gives what Capture's JPEG writer
#: gives: MJPEG frames in an MP4 container (tagged ``mp4v`` with the MJPEG object type).
WORLD_VIDEO_FOURCCS = ("MJPG", "mp4v")
#: The last calibration ends this long before the recording starts (the notifications Capture
#: copies into ``notify.pldata`` keep their own, earlier, timestamps).
CALIBRATION_LEAD_S = 30.0
#: Capture's default 5-point screen-marker calibration: where the markers appear in the world
#: image (normalised, origin bottom-left), how long each is shown and the world frame rate.
CALIBRATION_SITES = ((0.5, 0.5), (0.2, 0.8), (0.8, 0.8), (0.8, 0.2), (0.2, 0.2))
CALIBRATION_SITE_S = 1.0
CALIBRATION_REF_RATE_HZ = 30.0
#: Capture's 3-D gazer assumes this gaze distance (mm) for monocular mapping.
MONOCULAR_GAZE_DISTANCE_MM = 500.0
#: Processing latency of an eye frame before its pupil datums reach the recorder (seconds):
#: a floor plus a gamma-distributed spread; the 3d datum follows the 2d one by a uniform delay.
LATENCY_FLOOR_S = 2.0e-3
LATENCY_GAMMA = (3.0, 0.8e-3)
LATENCY_3D_AFTER_2D_S = (0.2e-3, 1.5e-3)
_RESERVED_NOTIFY = frozenset({"subject", "timestamp", "record", "topic"})
_RESERVED_ANNOTATION = frozenset({"topic", "label", "timestamp", "duration"})


@dataclass(frozen=True)
class PupilRecording:
    """Everything one Pupil Capture recording holds. Times are Pupil time, float64 seconds."""

    recording_name: str
    recording_uuid: str
    start_time_system_s: float
    start_time_synced_s: float
    duration_s: float
    software_version: str
    system_info: str
    user_info: Mapping[str, str]
    camera: WorldCamera
    #: (n_w,) strictly increasing world frame timestamps.
    world_t_s: FloatArray
    #: eye0 (right eye) and eye1 (left eye) frame times, each (n_e,), increasing.
    eye_t_s: tuple[FloatArray, FloatArray]
    #: Each (n_e, 3): unit gaze direction of that eye in the head frame (X forward, Y left, Z up).
    eye_dir_head: tuple[FloatArray, FloatArray]
    pupil_diameter_mm: tuple[FloatArray, FloatArray]
    #: Each (n_e,) in [0, 1] (low during blinks).
    pupil_confidence: tuple[FloatArray, FloatArray]
    #: (n_g,) mean of the base pupil timestamps, in the order Capture produced them.
    gaze_t_s: FloatArray
    #: (n_g, 2) index into the eye0 / eye1 frames of the base pupil datums; -1 = eye not used.
    gaze_base: IntArray
    #: (n_g, 2) normalised world-image position, origin bottom-left.
    gaze_norm_pos: FloatArray
    #: (n_g, 3) in world-camera coordinates (x right, y down, z forward), mm.
    gaze_point_3d_mm: FloatArray
    #: (2, 3) eye0/eye1 sphere centres in world-camera coordinates, mm.
    eye_centers_3d_mm: FloatArray
    #: (n_g, 2, 3) unit gaze normals per eye in world-camera coordinates.
    gaze_normals_3d: FloatArray
    gaze_confidence: FloatArray
    #: (t_s, subject, extra fields); written with topic "notify." + subject and record = True.
    notifications: Sequence[tuple[float, str, Mapping[str, Any]]]
    #: (t_s, label, duration_s, custom fields).
    annotations: Sequence[tuple[float, str, float, Mapping[str, Any]]]


def write_pupil_recording(
    folder: Path, rec: PupilRecording, frames: Iterable[npt.NDArray[np.uint8]], *, rng: np.random.Generator
) -> None:
    """Write a Capture recording folder (must not exist or be empty).

    ``frames`` are the world video frames (BGR, ``(height, width, 3)`` uint8), one per entry of
    ``rec.world_t_s``. Raises :class:`UsageError` if ``folder`` holds anything and
    :class:`InvalidDataError` if the arrays break a rule of the format.
    """
    _validate(rec)
    with staged_folder(folder) as out:
        eyes = (_eye(rec, 0, rng), _eye(rec, 1, rng))
        _write_info(out, rec)
        _write_key_value_csv(out / "user_info.csv", rec.user_info)
        _write_pldata(out, "notify", _notifications(rec, rng))
        _write_pldata(out, "annotation", _annotations(rec))
        _write_pldata(out, "pupil", _pupil_in_arrival_order(eyes, rng))
        _write_pldata(out, "gaze", _gaze(rec, eyes))
        np.save(out / "world_timestamps.npy", np.asarray(rec.world_t_s, dtype="<f8"))
        (out / "world.intrinsics").write_bytes(msgpack.packb(rec.camera.pupil_intrinsics(), use_bin_type=True))
        _write_world_video(out / "world.mp4", rec, frames)


def _eye(rec: PupilRecording, e: int, rng: np.random.Generator) -> EyeDatums:
    t, d = rec.eye_t_s[e], rec.eye_dir_head[e]
    return eye_datums(e, t, d, rec.pupil_diameter_mm[e], rec.pupil_confidence[e], rng=rng)


@contextmanager
def staged_folder(folder: Path) -> Iterator[Path]:
    """Yield a hidden sibling of ``folder`` to write into; rename it to ``folder`` on success.

    ``folder`` must not exist or be an empty directory. On any exception the staging folder is
    removed and ``folder`` is left as it was.
    """
    folder = Path(folder)
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise UsageError("output folder exists and is not empty", path=folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    stage = _make_stage_dir(folder)
    try:
        yield stage
        try:
            stage.replace(folder)  # POSIX rename(2) replaces an empty directory in one step
        except OSError:
            folder.rmdir()
            stage.rename(folder)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _make_stage_dir(folder: Path) -> Path:
    # os.mkdir (unlike tempfile) honours the umask, so the renamed folder gets normal permissions.
    for n in range(1000):
        stage = folder.parent / f".{folder.name}.partial{'' if n == 0 else f'-{n}'}"
        try:
            stage.mkdir()
        except FileExistsError:
            continue
        return stage
    raise UsageError("cannot create a staging folder next to the output", path=folder)


def pack_record(topic: str, datum: Mapping[str, Any]) -> bytes:
    """One ``.pldata`` record: the topic and the datum packed a second time (Capture's framing)."""
    return bytes(msgpack.packb((topic, msgpack.packb(datum, use_bin_type=True)), use_bin_type=True))


def _write_pldata(out: Path, name: str, records: Iterable[tuple[str, Mapping[str, Any]]]) -> None:
    stamps: list[float] = []
    with open(out / f"{name}.pldata", "wb") as fh:
        for topic, datum in records:
            fh.write(pack_record(topic, datum))
            stamps.append(float(datum["timestamp"]))
    np.save(out / f"{name}_timestamps.npy", np.asarray(stamps, dtype="<f8"))


def _write_info(out: Path, rec: PupilRecording) -> None:
    meta = {
        "duration_s": float(rec.duration_s),
        "meta_version": META_VERSION,
        "min_player_version": MIN_PLAYER_VERSION,
        "recording_name": rec.recording_name,
        "recording_software_name": SOFTWARE_NAME,
        "recording_software_version": rec.software_version,
        "recording_uuid": rec.recording_uuid,
        "start_time_synced_s": float(rec.start_time_synced_s),
        "start_time_system_s": float(rec.start_time_system_s),
        "system_info": rec.system_info,
    }
    with open(out / "info.player.json", "w", encoding="utf-8") as fh:
        json.dump(meta, fh, indent=4, sort_keys=True)


def _write_key_value_csv(path: Path, values: Mapping[str, Any]) -> None:
    # csv_utils.write_key_value_file: QUOTE_NONE with a backslash escape, file opened with newline="".
    with open(path, "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, delimiter=",", quoting=csv.QUOTE_NONE, escapechar="\\")
        writer.writerow(["key", "value"])
        for key, value in values.items():
            writer.writerow([key, value])


def _notifications(rec: PupilRecording, rng: np.random.Generator) -> Iterator[tuple[str, dict[str, Any]]]:
    for note in _calibration_notifications(rec, rng):
        yield note["topic"], note
    for t, subject, extra in rec.notifications:
        note = {"subject": subject, **extra, "timestamp": float(t), "record": True, "topic": f"notify.{subject}"}
        yield note["topic"], note


def _annotations(rec: PupilRecording) -> Iterator[tuple[str, dict[str, Any]]]:
    for t, label, duration, custom in rec.annotations:
        datum = {"topic": "annotation", "label": label, "timestamp": float(t), "duration": float(duration), **custom}
        yield "annotation", datum


def _pupil_in_arrival_order(
    eyes: tuple[EyeDatums, EyeDatums], rng: np.random.Generator
) -> Iterator[tuple[str, dict[str, Any]]]:
    arrival: list[FloatArray] = []
    keys: list[IntArray] = []
    for eye in eyes:
        n = len(eye.t)
        lat_2d = LATENCY_FLOOR_S + rng.gamma(LATENCY_GAMMA[0], LATENCY_GAMMA[1], size=n)
        lat_3d = lat_2d + rng.uniform(*LATENCY_3D_AFTER_2D_S, size=n)
        t = np.asarray(eye.t, dtype=np.float64)
        idx = np.arange(n, dtype=np.int64)
        for kind, lat in ((0, lat_2d), (1, lat_3d)):
            arrival.append(t + lat)
            keys.append(np.stack([np.full(n, eye.eye_id), np.full(n, kind), idx], axis=1))
    all_keys = np.concatenate(keys)
    order = np.argsort(np.concatenate(arrival), kind="stable")
    for e, kind, i in all_keys[order].tolist():
        datum = eyes[e].datum_2d(i) if kind == 0 else eyes[e].datum_3d(i)
        yield datum["topic"], datum


def _gaze(rec: PupilRecording, eyes: tuple[EyeDatums, EyeDatums]) -> Iterator[tuple[str, dict[str, Any]]]:
    centres = [tuple(c) for c in np.asarray(rec.eye_centers_3d_mm, dtype=np.float64).tolist()]
    bases = np.asarray(rec.gaze_base).tolist()
    normals = np.asarray(rec.gaze_normals_3d, dtype=np.float64).tolist()
    points = np.asarray(rec.gaze_point_3d_mm, dtype=np.float64).tolist()
    norm_pos = np.asarray(rec.gaze_norm_pos, dtype=np.float64).tolist()
    t_s = np.asarray(rec.gaze_t_s, dtype=np.float64).tolist()
    conf = np.asarray(rec.gaze_confidence, dtype=np.float64).tolist()
    for g, (i0, i1) in enumerate(bases):
        used = [e for e, i in ((0, i0), (1, i1)) if i >= 0]
        datum: dict[str, Any]
        if len(used) == 2:
            datum = {
                "eye_centers_3d": {"0": centres[0], "1": centres[1]},
                "gaze_normals_3d": {"0": tuple(normals[g][0]), "1": tuple(normals[g][1])},
            }
            topic = "gaze.3d.01."
        else:
            e = used[0]
            datum = {"eye_center_3d": centres[e], "gaze_normal_3d": tuple(normals[g][e])}
            topic = f"gaze.3d.{e}."
        datum.update(
            gaze_point_3d=tuple(points[g]),
            norm_pos=tuple(norm_pos[g]),
            topic=topic,
            confidence=conf[g],
            timestamp=t_s[g],
            base_data=[eyes[e].datum_3d((i0, i1)[e]) for e in used],
        )
        yield topic, datum


def _calibration_notifications(rec: PupilRecording, rng: np.random.Generator) -> list[dict[str, Any]]:
    """The ``calibration.setup.v2`` and ``calibration.result.v2`` notifications of the last calibration.

    Capture keeps both in its user folder and copies them into every new recording. The setup
    holds the reference markers and all pupil datums seen during the calibration; the result
    holds the fitted 3-D gazer parameters (eye-camera-to-world-camera poses).
    """
    cam = rec.camera
    t0 = float(rec.start_time_synced_s) - CALIBRATION_LEAD_S
    ref_list: list[dict[str, Any]] = []
    for k, site in enumerate(CALIBRATION_SITES):
        n = round(CALIBRATION_SITE_S * CALIBRATION_REF_RATE_HZ)
        for j in range(n):
            u, v = site[0] * cam.width_px, (1.0 - site[1]) * cam.height_px
            t = t0 + k * CALIBRATION_SITE_S + j / CALIBRATION_REF_RATE_HZ
            ref_list.append({"norm_pos": (site[0], site[1]), "screen_pos": (u, v), "timestamp": t})
    pupil_list: list[dict[str, Any]] = []
    present = [e for e in (0, 1) if len(rec.eye_t_s[e]) > 0]
    for e in present:
        t_e = np.asarray(rec.eye_t_s[e], dtype=np.float64)
        dt = float(np.median(np.diff(t_e))) if len(t_e) > 1 else 1.0 / 200.0
        since = np.arange(0.0, len(CALIBRATION_SITES) * CALIBRATION_SITE_S, dt)
        site_of = np.minimum(since // CALIBRATION_SITE_S, len(CALIBRATION_SITES) - 1).astype(np.int64)
        diam = np.full(len(since), float(np.median(rec.pupil_diameter_mm[e])))
        conf = np.clip(rng.normal(0.97, 0.01, size=len(since)), 0.0, 0.99)
        eye = eye_datums(e, t0 + since, _site_directions(cam)[site_of], diam, conf, rng=rng)
        for i in range(len(since)):
            pupil_list += [eye.datum_2d(i), eye.datum_3d(i)]
    pupil_list.sort(key=lambda p: float(p["timestamp"]))
    t_setup = t0 + len(CALIBRATION_SITES) * CALIBRATION_SITE_S + 0.05
    setup = {
        "gazer_class_name": "Gazer3D",
        "timestamp": t_setup,
        "calib_data": {"ref_list": ref_list, "pupil_list": pupil_list},
        "record": True,
        "version": 2,
        "subject": "calibration.setup.v2",
    }
    result = {
        "gazer_class_name": "Gazer3D",
        "timestamp": t_setup + 0.25,
        "params": _gazer_params(rec, present),
        "record": True,
        "version": 2,
        "subject": "calibration.result.v2",
    }
    return [{**note, "topic": f"notify.{note['subject']}"} for note in (setup, result)]


def _site_directions(cam: WorldCamera) -> FloatArray:
    """Head-frame directions towards the calibration markers, through the world camera's lens."""
    px = np.array([(x * cam.width_px, (1.0 - y) * cam.height_px) for x, y in CALIBRATION_SITES])
    ideal = cam.undistort_px(px)
    rays = np.linalg.solve(cam.camera_matrix, np.column_stack([ideal, np.ones(len(ideal))]).T).T
    head = rays @ BODY_TO_OPTICAL  # row-vector form of BODY_TO_OPTICAL.T @ ray
    return np.asarray(head / np.linalg.norm(head, axis=1, keepdims=True), dtype=np.float64)


def _gazer_params(rec: PupilRecording, present: list[int]) -> dict[str, Any]:
    matrices = {}
    for e in present:
        # Eye camera -> head -> world camera (the simulator mounts the world camera on the head frame).
        rot = BODY_TO_OPTICAL @ eye_camera_rotation(e).T
        m = np.eye(4)
        m[:3, :3] = rot
        m[:3, 3] = np.asarray(rec.eye_centers_3d_mm[e], dtype=np.float64) - rot @ np.asarray(EYE_SPHERE_CENTER_MM[e])
        matrices[e] = m.tolist()
    mono = {
        e: {"eye_camera_to_world_matrix": matrices[e], "gaze_distance": MONOCULAR_GAZE_DISTANCE_MM} for e in present
    }
    binocular = (
        {"eye_camera_to_world_matrix0": matrices[0], "eye_camera_to_world_matrix1": matrices[1]}
        if len(present) == 2
        else {}
    )
    return {"left_model": mono.get(1, {}), "right_model": mono.get(0, {}), "binocular_model": binocular}


def _write_world_video(path: Path, rec: PupilRecording, frames: Iterable[npt.NDArray[np.uint8]]) -> None:
    t = np.asarray(rec.world_t_s, dtype=np.float64)
    fps = (len(t) - 1) / float(t[-1] - t[0]) if len(t) > 1 else 30.0
    size = rec.camera.size
    writer = _open_video_writer(path, fps, size)
    count = 0
    try:
        for frame in frames:
            if count >= len(t):
                raise InvalidDataError("world frames", found="more frames", expected=f"{len(t)} (world_t_s)")
            a = np.asarray(frame)
            if a.dtype != np.uint8 or a.shape != (size[1], size[0], 3):
                raise InvalidDataError(
                    f"world frame {count}", found=f"{a.dtype} {a.shape}", expected=f"uint8 {(size[1], size[0], 3)}"
                )
            writer.write(np.ascontiguousarray(a))
            count += 1
    finally:
        writer.release()
    if count != len(t):
        raise InvalidDataError("world frames", found=count, expected=f"{len(t)} (world_t_s)")
    cap = cv2.VideoCapture(str(path))
    try:
        ok, _ = cap.read()
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    if not ok or n != len(t):
        raise CorruptFileError(path, detail=f"world.mp4 reads back {n} frames (decodes: {ok}), expected {len(t)}")


def _open_video_writer(path: Path, fps: float, size: tuple[int, int]) -> Any:
    for fourcc in WORLD_VIDEO_FOURCCS:
        # FFmpeg tells stderr that it re-tags MJPEG as 'mp4v' in MP4; that is expected, so silence it.
        with _quiet_stderr():
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*fourcc), fps, size)
        if writer.isOpened():
            return writer
        writer.release()
    raise UsageError(f"OpenCV cannot write MP4 video with any of {WORLD_VIDEO_FOURCCS}", path=path)


@contextmanager
def _quiet_stderr() -> Iterator[None]:
    # FFmpeg writes from C straight to file descriptor 2, below Python's sys.stderr.
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


# --- Pupil datums ---------------------------------------------------------------------------------


def _validate(rec: PupilRecording) -> None:
    try:
        uuid.UUID(rec.recording_uuid)
    except ValueError:
        raise InvalidDataError("recording_uuid", found=repr(rec.recording_uuid), expected="an RFC 4122 UUID") from None
    w = np.asarray(rec.world_t_s, dtype=np.float64)
    if w.ndim != 1 or len(w) == 0 or not np.all(np.isfinite(w)) or np.any(np.diff(w) <= 0):
        raise InvalidDataError("world_t_s", found=f"shape {w.shape}", expected="non-empty, strictly increasing")
    for e in (0, 1):
        t = np.asarray(rec.eye_t_s[e], dtype=np.float64)
        n = len(t)
        if t.ndim != 1 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise InvalidDataError(f"eye_t_s[{e}]", found=f"shape {t.shape}", expected="strictly increasing (n,)")
        d = np.asarray(rec.eye_dir_head[e], dtype=np.float64)
        if d.shape != (n, 3) or (n and not np.allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)):
            raise InvalidDataError(f"eye_dir_head[{e}]", found=f"shape {d.shape}", expected=f"({n}, 3) unit vectors")
        diam = np.asarray(rec.pupil_diameter_mm[e], dtype=np.float64)
        conf = np.asarray(rec.pupil_confidence[e], dtype=np.float64)
        if diam.shape != (n,) or not np.all(diam > 0):
            raise InvalidDataError(f"pupil_diameter_mm[{e}]", found=f"shape {diam.shape}", expected=f"({n},) > 0")
        if conf.shape != (n,) or not np.all((conf >= 0) & (conf <= 1)):
            raise InvalidDataError(f"pupil_confidence[{e}]", found=f"shape {conf.shape}", expected=f"({n},) in [0, 1]")
    _validate_gaze(rec)
    for t_note, subject, extra in rec.notifications:
        if _RESERVED_NOTIFY & set(extra) or not math.isfinite(t_note):
            raise InvalidDataError(f"notification {subject!r}", found=sorted(extra), expected="no reserved keys")
    for t_note, label, _, custom in rec.annotations:
        if _RESERVED_ANNOTATION & set(custom) or not math.isfinite(t_note):
            raise InvalidDataError(f"annotation {label!r}", found=sorted(custom), expected="no reserved keys")


def _validate_gaze(rec: PupilRecording) -> None:
    t = np.asarray(rec.gaze_t_s, dtype=np.float64)
    n = len(t)
    base = np.asarray(rec.gaze_base)
    shapes = {
        "gaze_base": (base.shape, (n, 2)),
        "gaze_norm_pos": (np.shape(rec.gaze_norm_pos), (n, 2)),
        "gaze_point_3d_mm": (np.shape(rec.gaze_point_3d_mm), (n, 3)),
        "gaze_normals_3d": (np.shape(rec.gaze_normals_3d), (n, 2, 3)),
        "gaze_confidence": (np.shape(rec.gaze_confidence), (n,)),
        "eye_centers_3d_mm": (np.shape(rec.eye_centers_3d_mm), (2, 3)),
    }
    for name, (found, expected) in shapes.items():
        if tuple(found) != expected:
            raise InvalidDataError(name, found=f"shape {found}", expected=f"shape {expected}")
    if n == 0:
        return
    if not np.issubdtype(base.dtype, np.integer):
        raise InvalidDataError("gaze_base", found=base.dtype, expected="integers")
    n_eye = [len(rec.eye_t_s[0]), len(rec.eye_t_s[1])]
    for e in (0, 1):
        col = base[:, e]
        if np.any(col < -1) or np.any(col >= n_eye[e]):
            raise InvalidDataError(
                f"gaze_base[:, {e}]", found="index out of range", expected=f"-1 or 0..{n_eye[e] - 1}"
            )
    if np.any((base < 0).all(axis=1)):
        raise InvalidDataError("gaze_base", found="a row with no eye", expected="at least one eye per gaze datum")
    stamps = np.full((n, 2), np.nan)
    for e in (0, 1):
        used = base[:, e] >= 0
        stamps[used, e] = np.asarray(rec.eye_t_s[e], dtype=np.float64)[base[used, e]]
    mean = np.nanmean(stamps, axis=1)
    if not np.allclose(mean, t, rtol=0.0, atol=1e-6):
        bad = int(np.argmax(np.abs(mean - t)))
        raise InvalidDataError(f"gaze_t_s[{bad}]", found=t[bad], expected=f"mean of base pupil timestamps {mean[bad]}")

"""The HTC Vive Pro Eye headset log (SRanipal eye data logged from Unity), and the frame conversions
between gazelog's canonical frame, Unity's and SRanipal's.

The layout copies the real log of ``EveCharbie/EyeDentify3d`` (``examples/data/HTC_Vive_Pro``,
see ``reference/source-formats.md`` section 4): ``;``-separated, CRLF line ends, the 42 columns
of :data:`SAMPLE_COLUMNS` in that order, numbers formatted as Unity/C# does (SRanipal floats
with 7 significant digits, the headset pose with 4 decimals, ``False``/``True``). The columns
the haptic study needs and the sample lacks come after them (:data:`EXTRA_COLUMNS`).

Frames:

* Unity world: left-handed, X right, Y up, Z forward, metres. ``helmet_pos_*`` and
  ``tracker_pos_*`` are Unity positions; ``helmet_rot_*`` and ``tracker_rot_*`` are
  ``Transform.eulerAngles`` in degrees in ``[0, 360)``, applied Z, then X, then Y about the
  fixed axes (Unity's order). Canonical <-> Unity goes through
  :data:`gazelog.frames.UNITY_LEFT_HANDED`.
* SRanipal eye data (``gaze_origin_*`` in mm, ``gaze_direct_*`` unit vectors) is relative to
  the headset, right-handed: X to the user's left, Y up, Z forward, which is Unity's headset
  frame with X negated.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.errors import InvalidDataError
from gazelog.frames import UNITY_LEFT_HANDED

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: The real sample's header, verbatim and in order.
SAMPLE_COLUMNS: tuple[str, ...] = (
    "time(100ns)",
    "time_stamp(ms)",
    "time(UnityVideoPlayer)",
    "frame",
    "eye_valid_L",
    "eye_valid_R",
    "openness_L",
    "openness_R",
    "pupil_diameter_L(mm)",
    "pupil_diameter_R(mm)",
    "pos_sensor_L.x",
    "pos_sensor_L.y",
    "pos_sensor_R.x",
    "pos_sensor_R.y",
    "gaze_origin_L.x(mm)",
    "gaze_origin_L.y(mm)",
    "gaze_origin_L.z(mm)",
    "gaze_origin_R.x(mm)",
    "gaze_origin_R.y(mm)",
    "gaze_origin_R.z(mm)",
    "gaze_direct_L.x",
    "gaze_direct_L.y",
    "gaze_direct_L.z",
    "gaze_direct_R.x",
    "gaze_direct_R.y",
    "gaze_direct_R.z",
    "gaze_sensitive",
    "frown_L",
    "frown_R",
    "squeeze_L",
    "squeeze_R",
    "wide_L",
    "wide_R",
    "distance_valid_C",
    "distance_C(mm)",
    "track_imp_cnt",
    "helmet_pos_x",
    "helmet_pos_y",
    "helmet_pos_z",
    "helmet_rot_x",
    "helmet_rot_y",
    "helmet_rot_z",
)
#: Appended for the haptic study: combined gaze, the hand tracker, and the trial markers.
EXTRA_COLUMNS: tuple[str, ...] = (
    "eye_valid_C",
    "gaze_origin_C.x(mm)",
    "gaze_origin_C.y(mm)",
    "gaze_origin_C.z(mm)",
    "gaze_direct_C.x",
    "gaze_direct_C.y",
    "gaze_direct_C.z",
    "tracker_pos_x",
    "tracker_pos_y",
    "tracker_pos_z",
    "tracker_rot_x",
    "tracker_rot_y",
    "tracker_rot_z",
    "trial",
    "trial_event",
)
COLUMNS: tuple[str, ...] = SAMPLE_COLUMNS + EXTRA_COLUMNS

#: How each column is written: ``g7`` 7 significant digits (C# float), ``f4``/``f2`` fixed
#: decimals, ``d`` integer, ``b`` ``False``/``True``, ``s`` text as is.
_FIXED4 = {c for c in COLUMNS if c.startswith(("helmet_", "tracker_"))}
_INTS = {
    "time(100ns)",
    "time_stamp(ms)",
    "frame",
    "eye_valid_L",
    "eye_valid_R",
    "eye_valid_C",
    "track_imp_cnt",
    "trial",
}
COLUMN_FORMATS: Mapping[str, str] = {
    c: (
        "f4"
        if c in _FIXED4
        else "d"
        if c in _INTS
        else "f2"
        if c == "time(UnityVideoPlayer)"
        else "b"
        if c == "distance_valid_C"
        else "s"
        if c == "trial_event"
        else "g7"
    )
    for c in COLUMNS
}

#: SRanipal's eye data validity bits: gaze origin, gaze direction, pupil diameter, openness,
#: pupil position in the sensor area. 31 = everything valid.
VALID_ORIGIN, VALID_DIRECTION, VALID_PUPIL, VALID_OPENNESS, VALID_SENSOR_POS = 1, 2, 4, 8, 16
VALID_ALL = 31

#: .NET ``DateTime.Ticks`` (100 ns since 0001-01-01) of the Unix epoch.
UNIX_EPOCH_TICKS = 621_355_968_000_000_000

_SRANIPAL_FLIP = np.array([-1.0, 1.0, 1.0])


# --- orientations ------------------------------------------------------------------------


def unity_euler_to_quat(euler_deg: npt.ArrayLike) -> FloatArray:
    """Unity Euler angles ``(x, y, z)`` in degrees (n, 3) -> Unity quaternions ``(x, y, z, w)``.

    Unity rotates about Z, then X, then Y, each about the fixed axes: ``R = Ry Rx Rz``.
    """
    e = np.atleast_2d(np.asarray(euler_deg, dtype=np.float64))
    q = Rotation.from_euler("zxy", e[:, [2, 0, 1]], degrees=True).as_quat()
    return np.asarray(q, dtype=np.float64)


def quat_to_unity_euler(q_xyzw: npt.ArrayLike) -> FloatArray:
    """Unity quaternions (n, 4) -> Unity Euler angles ``(x, y, z)`` in degrees, each in ``[0, 360)``."""
    zxy = Rotation.from_quat(np.atleast_2d(np.asarray(q_xyzw, dtype=np.float64))).as_euler("zxy", degrees=True)
    out: FloatArray = np.mod(zxy[:, [1, 2, 0]], 360.0)
    return out


def canonical_to_unity_pose(p_m: npt.ArrayLike, q_xyzw: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Canonical poses (body axes X forward, Y left, Z up) -> Unity positions and Euler degrees."""
    inv = UNITY_LEFT_HANDED.inverse()
    return inv.positions(p_m), quat_to_unity_euler(inv.quaternions(q_xyzw))


def unity_to_canonical_pose(p_unity: npt.ArrayLike, euler_deg: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Unity positions and Euler degrees -> canonical positions and quaternions (the inverse)."""
    return UNITY_LEFT_HANDED.poses(p_unity, unity_euler_to_quat(euler_deg))


def head_to_sranipal(v: npt.ArrayLike) -> FloatArray:
    """Vectors in the canonical head body frame (X forward, Y left, Z up) -> SRanipal (X left, Y up, Z forward)."""
    out: FloatArray = UNITY_LEFT_HANDED.inverse().vectors(v) * _SRANIPAL_FLIP
    return out


def sranipal_to_head(v: npt.ArrayLike) -> FloatArray:
    """SRanipal vectors -> the canonical head body frame (the inverse of :func:`head_to_sranipal`)."""
    return UNITY_LEFT_HANDED.vectors(np.asarray(v, dtype=np.float64) * _SRANIPAL_FLIP)


# --- clocks ------------------------------------------------------------------------------


def utc_offset_ns(utc_ns: IntArray, time_zone: str) -> IntArray:
    """The offset of local time from UTC (ns) at each UTC instant, in ``time_zone`` (IANA name)."""
    tz = ZoneInfo(time_zone)

    def at(t: int) -> int:
        off = datetime.fromtimestamp(t / 1e9, tz=UTC).astimezone(tz).utcoffset()
        return 0 if off is None else int(off.total_seconds()) * 1_000_000_000

    t = np.asarray(utc_ns, dtype=np.int64)
    if t.size == 0:
        return np.zeros(0, dtype=np.int64)
    first, last = at(int(t[0])), at(int(t[-1]))
    if first == last:
        return np.full(t.shape, first, dtype=np.int64)
    return np.array([at(int(x)) for x in t], dtype=np.int64)


def dotnet_ticks(utc_ns: npt.ArrayLike, time_zone: str) -> IntArray:
    """``DateTime.Now.Ticks`` of UTC instants (ns) on a PC set to ``time_zone``."""
    t = np.asarray(utc_ns, dtype=np.int64)
    out: IntArray = (t + utc_offset_ns(t, time_zone)) // 100 + UNIX_EPOCH_TICKS
    return out


def wrap_int32(x: npt.ArrayLike) -> IntArray:
    """Values as a C# ``int`` holds them: two's-complement wrap-around into ``[-2^31, 2^31)``."""
    a = np.asarray(x, dtype=np.int64)
    out: IntArray = (a + 2**31) % 2**32 - 2**31
    return out


# --- writing -----------------------------------------------------------------------------


def _cells(fmt: str, values: FloatArray) -> list[str]:
    """``fmt % v`` for every value; a constant column is formatted once."""
    if len(values) and bool((values == values[0]).all()):
        return [fmt % float(values[0])] * len(values)
    return list(map(fmt.__mod__, values.tolist()))


def _format(column: str, values: npt.ArrayLike) -> list[str]:
    kind = COLUMN_FORMATS[column]
    a = np.asarray(values)
    if kind == "s":
        return [str(x) for x in a.tolist()]
    if kind == "b":
        return ["True" if x else "False" for x in a.astype(bool).tolist()]
    if kind == "d":
        return list(map(str, a.astype(np.int64).tolist()))
    f = a.astype(np.float64) + 0.0  # no "-0"
    if kind == "f4":
        return _cells("%.4f", np.round(f, 4) + 0.0)
    if kind == "f2":
        return _cells("%.2f", f)
    # C# float.ToString(): 7 significant digits, no trailing zeros, of a float32.
    return _cells("%.7g", f.astype(np.float32).astype(np.float64) + 0.0)


def write_vr_log(path: Path, columns: Mapping[str, npt.ArrayLike]) -> int:
    """Write the headset log: one array per name of :data:`COLUMNS` (all the same length).

    Returns the number of rows. Each column is formatted in one pass (a constant column
    once); rows end with CRLF.
    """
    missing = [c for c in COLUMNS if c not in columns]
    extra = [c for c in columns if c not in COLUMN_FORMATS]
    if missing or extra:
        raise InvalidDataError("headset log columns", found=f"missing {missing}, unknown {extra}", expected="COLUMNS")
    lengths = {len(np.asarray(columns[c])) for c in COLUMNS}
    if len(lengths) != 1:
        raise InvalidDataError("headset log columns", found=f"lengths {sorted(lengths)}", expected="equal lengths")
    cells = [_format(c, columns[c]) for c in COLUMNS]
    lines = [";".join(COLUMNS), *map(";".join, zip(*cells, strict=True)), ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes("\r\n".join(lines).encode("ascii"))
    return lengths.pop()


# --- the headset as a measuring device -------------------------------------------------------


@dataclass(frozen=True)
class EyeTracker:
    """The errors of one participant's eye tracking (SRanipal after calibration).

    ``bias_deg`` (yaw left, pitch up) is the calibration error, the same for both eyes;
    ``noise_deg`` the per-sample noise of each eye; ``origin_shift_mm`` a sideways error of
    the reported eye positions (headset fit). ``eyes_in_hmd_m`` are the true eye centres
    (left, right) in the headset's body frame (canonical axes).
    """

    bias_deg: tuple[float, float]
    noise_deg: float
    origin_shift_mm: float
    pupil_mm: float
    eyes_in_hmd_m: tuple[tuple[float, float, float], tuple[float, float, float]]


def openness_and_validity(blink_phase: FloatArray, rng: np.random.Generator) -> tuple[FloatArray, IntArray]:
    """Eye openness and SRanipal validity from the blink phase (NaN open, else 0..1 through a blink).

    Fully shut (openness < 0.1): only openness is valid (8); half shut (< 0.6): openness and
    the pupil's sensor position (24); otherwise everything (31).
    """
    n = len(blink_phase)
    base = np.clip(rng.normal(0.95, 0.03, n), 0.8, 1.0)
    shut = np.where(np.isnan(blink_phase), 0.0, np.clip(2.0 * np.sin(np.pi * np.nan_to_num(blink_phase)), 0.0, 1.0))
    openness = base * (1.0 - shut)
    valid = np.where(
        openness < 0.1, VALID_OPENNESS, np.where(openness < 0.6, VALID_OPENNESS | VALID_SENSOR_POS, VALID_ALL)
    )
    return openness, valid.astype(np.int64)


def eye_columns(
    tracker: EyeTracker,
    *,
    head_p_m: FloatArray,
    head_q_xyzw: FloatArray,
    gaze_point_m: FloatArray,
    blink_phase: FloatArray,
    rng: np.random.Generator,
) -> dict[str, FloatArray | IntArray]:
    """The SRanipal eye columns (and the combined ones) for true head poses and points of regard.

    Invalid parts read 0 (origins, directions) or -1 (pupil diameter, sensor position).
    """
    n = len(head_p_m)
    rot = Rotation.from_quat(head_q_xyzw)
    bias = Rotation.from_euler("ZY", np.radians([tracker.bias_deg[0], -tracker.bias_deg[1]]))
    out: dict[str, FloatArray | IntArray] = {}
    origins = []
    for side, eye in zip("LR", tracker.eyes_in_hmd_m, strict=True):
        openness, valid = openness_and_validity(blink_phase, rng)
        eye_world = head_p_m + rot.apply(np.asarray(eye))
        d_head = rot.inv().apply(gaze_point_m - eye_world)
        d_head /= np.linalg.norm(d_head, axis=1, keepdims=True)
        noise = Rotation.from_rotvec(rng.normal(0.0, np.radians(tracker.noise_deg), (n, 3)))
        d_sr = head_to_sranipal((noise * bias).apply(d_head))
        o_sr = head_to_sranipal(np.asarray(eye)[None, :]) * 1000.0 + rng.normal(0.0, 0.02, (n, 3))
        o_sr[:, 0] += tracker.origin_shift_mm
        gaze_ok = (valid & VALID_DIRECTION) > 0
        sensor_ok = (valid & VALID_SENSOR_POS) > 0
        pupil = tracker.pupil_mm + (0.15 if side == "R" else 0.0) + rng.normal(0.0, 0.02, n)
        out[f"eye_valid_{side}"] = valid
        out[f"openness_{side}"] = openness
        out[f"pupil_diameter_{side}(mm)"] = np.where((valid & VALID_PUPIL) > 0, pupil, -1.0)
        centre = (0.35, 0.61) if side == "L" else (0.40, 0.63)
        out[f"pos_sensor_{side}.x"] = np.where(sensor_ok, centre[0] + 0.45 * d_sr[:, 0], -1.0)
        out[f"pos_sensor_{side}.y"] = np.where(sensor_ok, centre[1] - 0.45 * d_sr[:, 1], -1.0)
        for k, ax in enumerate("xyz"):
            out[f"gaze_origin_{side}.{ax}(mm)"] = np.where(gaze_ok, o_sr[:, k], 0.0)
            out[f"gaze_direct_{side}.{ax}"] = np.where(gaze_ok, d_sr[:, k], 0.0)
        origins.append(o_sr)
    # Combined: the cyclopean ray, from the reported eyes' midpoint to the point of regard.
    valid_c = np.asarray(out["eye_valid_L"]) & np.asarray(out["eye_valid_R"])
    ok_c = (valid_c & VALID_DIRECTION) > 0
    mid = np.mean(np.asarray(tracker.eyes_in_hmd_m), axis=0)
    d_head = rot.inv().apply(gaze_point_m - (head_p_m + rot.apply(mid)))
    d_head /= np.linalg.norm(d_head, axis=1, keepdims=True)
    noise = Rotation.from_rotvec(rng.normal(0.0, np.radians(tracker.noise_deg) / np.sqrt(2.0), (n, 3)))
    d_c = head_to_sranipal((noise * bias).apply(d_head))
    o_c = (origins[0] + origins[1]) / 2.0
    out["eye_valid_C"] = valid_c
    for k, ax in enumerate("xyz"):
        out[f"gaze_origin_C.{ax}(mm)"] = np.where(ok_c, o_c[:, k], 0.0)
        out[f"gaze_direct_C.{ax}"] = np.where(ok_c, d_c[:, k], 0.0)
    return out

"""HTC Vive Pro Eye logs of SRanipal data written from Unity: the :data:`VIVE` layout and its reader.

``;``-separated, one row per frame: ``time(100ns)`` (the PC's ``DateTime.Now.Ticks``, local
wall-clock time, made UTC ns by :func:`local_to_utc_ns`), SRanipal's ``time_stamp(ms)`` and
``frame`` (checks only; :func:`unwrap_int32_ms`), both eyes' validity bits, openness, pupil
diameter, sensor position and gaze ray, and the helmet pose. gazelog's haptic simulator adds the
combined gaze (``*_C``), one Vive tracker (``tracker_*``, the right hand) and trial columns
(``trial``, ``trial_event``). See :mod:`gazelog.converters.vr` for frames and clocks.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo

import numpy as np

from gazelog.converters.source import ClockAnchor, ClockInfo, DeviceStream, Problems
from gazelog.converters.vr_table import (
    BoolArray,
    Ctx,
    FloatArray,
    IntArray,
    Layout,
    Parts,
    Table,
    blink_stream,
    common_rate_hz,
    event_stream,
    gaze_ray_stream,
    increasing,
    pose_stream,
    pupil_stream,
    sliced,
    stack,
    typed,
    xyz_names,
)
from gazelog.formats.inputs import MAX_TIME_NS
from gazelog.frames import UNITY_LEFT_HANDED
from gazelog.timebase import NS_PER_MS, NS_PER_S

#: .NET ``DateTime.Ticks`` (100 ns since 0001-01-01) of 1970-01-01.
DOTNET_UNIX_EPOCH_TICKS = 621_355_968_000_000_000
#: An eye counts as shut below this openness (SRanipal reports only openness then).
BLINK_OPENNESS = 0.1
#: Anchors from the PC's wall clock: it is not known to be synchronised.
PC_CLOCK_UNCERTAINTY_NS = NS_PER_S
_SR_ORIGIN, _SR_DIRECTION, _SR_PUPIL, _SR_OPENNESS, _SR_SENSOR = 1, 2, 4, 8, 16
_SRANIPAL_TO_UNITY = np.array([-1.0, 1.0, 1.0])


_EYE_COLS = tuple(
    c
    for s in "LR"
    for c in (
        f"eye_valid_{s}",
        f"openness_{s}",
        f"pupil_diameter_{s}(mm)",
        f"pos_sensor_{s}.x",
        f"pos_sensor_{s}.y",
        *xyz_names(f"gaze_origin_{s}.", "(mm)"),
        *xyz_names(f"gaze_direct_{s}."),
    )
)
VIVE = Layout(
    "htc_vive_pro_eye_sranipal",
    "the HTC Vive Pro Eye SRanipal log",
    ";",
    ("time(100ns)", "time_stamp(ms)"),
    ("time(100ns)", "time_stamp(ms)", "frame", *_EYE_COLS, *xyz_names("helmet_pos_"), *xyz_names("helmet_rot_")),
)
_VIVE_COMBINED = ("eye_valid_C", *xyz_names("gaze_origin_C.", "(mm)"), *xyz_names("gaze_direct_C."))
_VIVE_TRACKER = (*xyz_names("tracker_pos_"), *xyz_names("tracker_rot_"))


def _utc_offset_ns(local_ns: int, zone: ZoneInfo) -> int:
    wall = datetime(1970, 1, 1) + timedelta(microseconds=local_ns // 1000)
    off = wall.replace(tzinfo=zone).utcoffset()
    return 0 if off is None else int(off.total_seconds()) * NS_PER_S


def local_to_utc_ns(local_ns: IntArray, zone: ZoneInfo | None) -> IntArray:
    """Wall-clock times (local, read as if UTC) → UTC ns in ``zone`` (unchanged without a zone)."""
    if zone is None or local_ns.size == 0:
        return local_ns.copy()
    first, last = _utc_offset_ns(int(local_ns[0]), zone), _utc_offset_ns(int(local_ns[-1]), zone)
    if first == last:
        return local_ns - first
    return local_ns - np.array([_utc_offset_ns(int(x), zone) for x in local_ns], dtype=np.int64)


def unwrap_int32_ms(ms: IntArray) -> IntArray:
    """SRanipal's int32 ms counter unwrapped: non-negative from the first row, +2^32 at each wrap."""
    if ms.size == 0:
        return ms.copy()
    step = (np.diff(ms) + 2**31) % 2**32 - 2**31  # each step as a signed 32-bit difference
    first = int(ms[0]) % 2**32  # an uptime: before wrapping it was >= 0
    out: IntArray = first + np.r_[0, np.cumsum(step)].astype(np.int64)
    return out


def _sranipal_checks(ms: IntArray, frame: IntArray, t_pc: IntArray) -> dict[str, Any]:
    sr = unwrap_int32_ms(ms)
    steps = np.diff(frame)
    meta: dict[str, Any] = {
        "sranipal_first_time_stamp_ms": int(sr[0]) if sr.size else None,
        "sranipal_time_stamp_wraps": int(np.sum(np.diff(ms) < -(2**31))),
        "sranipal_first_frame": int(frame[0]) if frame.size else None,
        "sranipal_frames_dropped": int(np.sum(steps[steps > 1] - 1)),
        "sranipal_frames_repeated": int(np.sum(steps == 0)),
        "sranipal_frames_backwards": int(np.sum(steps < 0)),
    }
    if sr.size > 2 and sr[-1] > sr[0]:
        x = (sr - sr[0]).astype(np.float64) * NS_PER_MS
        slope = np.polyfit(x, (t_pc - t_pc[0]).astype(np.float64), 1)[0]
        meta["pc_vs_sranipal_drift_ppm"] = float((slope - 1.0) * 1e6)
    return meta


def _sranipal_eye(v: Mapping[str, Any], side: str) -> tuple[BoolArray, FloatArray, FloatArray]:
    """One eye's (or the combined) gaze: valid rows, origin (mm) and unit direction, SRanipal frame."""
    o, d = stack(v, xyz_names(f"gaze_origin_{side}.", "(mm)")), stack(v, xyz_names(f"gaze_direct_{side}."))
    norm = np.linalg.norm(d, axis=1)
    bits = _SR_ORIGIN | _SR_DIRECTION
    ok = (v[f"eye_valid_{side}"] & bits == bits) & np.isfinite(o).all(axis=1) & (np.abs(norm - 1.0) < 0.1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return ok, np.where(ok[:, None], o, 0.0), np.where(ok[:, None], d / norm[:, None], 0.0)


def _sranipal_gaze(ctx: Ctx, head: DeviceStream, v: Mapping[str, Any], *, combined: bool) -> DeviceStream:
    (ok_l, o_l, d_l), (ok_r, o_r, d_r) = _sranipal_eye(v, "L"), _sranipal_eye(v, "R")
    conf = (ok_l.astype(np.float64) + ok_r) / 2.0
    if combined:
        ok, o_sr, d_sr = _sranipal_eye(v, "C")
        source = "SRanipal combined gaze (gaze_origin_C, gaze_direct_C)"
    else:
        # No combined columns (the real log): the mean of the valid eyes' rays.
        ok = ok_l | ok_r
        count = np.maximum(ok_l.astype(np.float64) + ok_r, 1.0)[:, None]
        o_sr, d_sr = (o_l + o_r) / count, d_l + d_r
        with np.errstate(invalid="ignore", divide="ignore"):
            d_sr = d_sr / np.linalg.norm(d_sr, axis=1, keepdims=True)
        source = "mean of the valid eyes' SRanipal gaze origins and directions"
    o_head = UNITY_LEFT_HANDED.vectors(o_sr * _SRANIPAL_TO_UNITY) / 1000.0
    d_head = UNITY_LEFT_HANDED.vectors(d_sr * _SRANIPAL_TO_UNITY)
    return gaze_ray_stream(ctx, head, ok, o_head_m=o_head, d_head=d_head, conf=conf, meta=source)


def _sranipal_eyes(ctx: Ctx, v: Mapping[str, Any]) -> list[DeviceStream]:
    """Both pupils (eye0 = right) and the blinks, from openness, diameter and sensor position."""
    streams, shut = [], []
    for eye_id, side in ((0, "R"), (1, "L")):
        valid = v[f"eye_valid_{side}"]
        opn = np.where(valid & _SR_OPENNESS > 0, v[f"openness_{side}"], np.nan)
        dia = v[f"pupil_diameter_{side}(mm)"]
        dia = np.where((valid & _SR_PUPIL > 0) & (dia > 0), dia, np.nan)
        sensor = stack(v, (f"pos_sensor_{side}.x", f"pos_sensor_{side}.y"))
        sensor_ok = (valid & _SR_SENSOR > 0) & ((sensor >= 0) & (sensor <= 1)).all(axis=1)
        # Pupil's normalised coordinates have their origin bottom-left; the sensor's is top-left.
        norm = np.where(sensor_ok[:, None], np.column_stack([sensor[:, 0], 1.0 - sensor[:, 1]]), np.nan)
        streams.append(pupil_stream(ctx, eye_id, opn, dia, norm))
        with np.errstate(invalid="ignore"):
            shut.append(opn < BLINK_OPENNESS)
    streams.append(blink_stream(ctx, shut[1], shut[0], f"eye openness below {BLINK_OPENNESS}"))
    return streams


def read_vive(path: Path, table: Table, participant: str, zone: ZoneInfo | None, problems: Problems) -> Parts:
    """A :data:`VIVE` table → clock ``<participant>/vive`` (UTC ns in ``zone``), its streams, anchors and metadata."""
    has_c = all(c in table.index for c in _VIVE_COMBINED)
    has_tracker = all(c in table.index for c in _VIVE_TRACKER)
    has_trials = "trial_event" in table.index and "trial" in table.index
    ints = {"time(100ns)", "time_stamp(ms)", "frame", "eye_valid_L", "eye_valid_R", "eye_valid_C", "trial"}
    names = [*VIVE.required, *(_VIVE_COMBINED if has_c else ()), *(_VIVE_TRACKER if has_tracker else ())]
    kinds = {c: "int" if c in ints else "float" for c in names} | (
        {"trial": "int", "trial_event": "text"} if has_trials else {}
    )
    lines, v = typed(table, kinds, problems)
    ticks = v["time(100ns)"]
    in_range = (ticks >= DOTNET_UNIX_EPOCH_TICKS) & (ticks <= DOTNET_UNIX_EPOCH_TICKS + MAX_TIME_NS // 100)
    for i in np.flatnonzero(~in_range):
        problems.bad(f"line {lines[i]}, column 'time(100ns)'", found=int(ticks[i]), expected=".NET ticks of 1970-2038")
    lines, v = sliced(in_range, lines, v)
    t = local_to_utc_ns((v["time(100ns)"] - DOTNET_UNIX_EPOCH_TICKS) * 100, zone)
    keep = increasing(t, v["time(100ns)"], lines, "time(100ns)", problems)
    lines, v = sliced(keep, lines, v)
    t = t[keep]
    clock = f"{participant}/vive"
    ctx = Ctx(participant, clock, "HTC Vive Pro Eye (SRanipal)", t, common_rate_hz(t))
    head = pose_stream(ctx, "head", stack(v, xyz_names("helmet_pos_")), stack(v, xyz_names("helmet_rot_")))
    streams = [head]
    if has_tracker:  # gazelog's haptic study: one Vive tracker, on the right hand
        p, e = stack(v, xyz_names("tracker_pos_")), stack(v, xyz_names("tracker_rot_"))
        streams.append(pose_stream(ctx, "right_hand", p, e, device="Vive tracker"))
    streams.append(_sranipal_gaze(ctx, head, v, combined=has_c))
    streams += _sranipal_eyes(ctx, v)
    if has_trials:
        labels = v["trial_event"]
        ok = np.array([bool(s.strip()) for s in labels], dtype=bool)
        payloads = [json.dumps({"trial": int(k)}) for k in v["trial"][ok]]
        zero = np.zeros(int(ok.sum()), dtype=np.int64)
        trial_events = [s.strip() for s in labels[ok]]
        streams.append(
            event_stream(
                ctx, "events", ok, duration=zero, category="trial_event", labels=trial_events, payloads=payloads
            )
        )
    warnings: list[str] = []
    if zone is None:
        warnings.append(f"{path.name}: no time zone given: time(100ns) (local wall-clock time) was read as UTC")
    where = f"in {zone.key}" if zone else "as UTC (no time zone)"
    anchors = tuple(
        ClockAnchor(
            clock, int(t[i]), int(t[i]), PC_CLOCK_UNCERTAINTY_NS, f"time(100ns) of line {lines[i]}, read {where}"
        )
        for i in sorted({0, len(t) - 1})
        if t.size
    )
    meta = {"layout": VIVE.name, "rows": len(t), "time_zone": zone.key if zone else None}
    meta |= {"combined_gaze": has_c, "hand_tracker": has_tracker}
    meta |= _sranipal_checks(v["time_stamp(ms)"], v["frame"], t)
    desc = f"the headset PC's clock: time(100ns) .NET ticks read as local time {where}, as UTC ns"
    return ClockInfo(clock, desc), streams, anchors, meta, warnings

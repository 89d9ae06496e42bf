"""VR headset per-frame logs → :class:`SourceRecording`.

Three layouts, told apart by the header: the HTC Vive Pro Eye log of SRanipal data written from
Unity (``;``-separated, ``time(100ns)``; optionally with the combined-gaze, ``tracker_*`` and
trial columns of gazelog's haptic simulator), and the Pico Neo 3 Pro Eye Unity log
(tab-separated, ``Timeline``). See ``reference/source-formats.md`` §4.

Frames. Unity is left-handed (X right, Y up, Z forward, metres); its Euler angles are degrees
applied about Z, then X, then Y about the fixed axes (``Quaternion.Euler``: ``R = Ry Rx Rz``).
Poses go to the canonical world with :data:`gazelog.frames.UNITY_LEFT_HANDED`, so a body's
axes become canonical body axes (X forward, Y left, Z up). SRanipal's eye data is in the
headset's frame, right-handed with X to the user's *left* (Unity's headset frame with X
negated, as the SRanipal Unity SDK does). Pico's ``Combine Eye Gaze Point/Vector`` are taken in
Unity's headset frame (the Pico SDK sample maps them through the head pose matrix). Gaze rays
are rotated into the world by the logged head pose. ``pupil0`` is the right eye and ``pupil1``
the left (Pupil's eye0/eye1 convention); their ``confidence`` is the eye's openness.

Clocks. A Vive log's ``time(100ns)`` is the PC's ``DateTime.Now.Ticks``: local wall-clock time.
The device time of clock ``<participant>/vive`` is that reading converted to UTC ns with the
study's time zone (as the simulator's truth models it); anchors at the first and last rows say
it is Unix time to within 1 s, the PC clock not being known to be synchronised. SRanipal's own
``time_stamp(ms)`` and ``frame`` only feed checks in the metadata. A Pico log's ``Timeline`` is
clock ``<participant>/unity``, seconds since the log started, with no anchor.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.converters.source import ClockAnchor, ClockInfo, DeviceStream, Problems, SourceRecording
from gazelog.errors import MissingFileError, SourceFormatError, UnsupportedFormatError, UsageError
from gazelog.formats.inputs import MAX_TIME_NS
from gazelog.formats.kinds import StreamKind, kind_spec
from gazelog.frames import UNITY_LEFT_HANDED, canonical_hemisphere, rotate_vectors, transform_points
from gazelog.timebase import NS_PER_MS, NS_PER_S, seconds_to_ns

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

SUPPORTED = (
    "HTC Vive Pro Eye SRanipal logs (';'-separated, 'time(100ns)' ... 'helmet_rot_z', optionally with "
    "gazelog's combined-gaze/tracker/trial columns) and Pico Neo 3 Pro Eye Unity logs (tab-separated, 'Timeline', "
    "'Head Position. x' ...)"
)
#: .NET ``DateTime.Ticks`` (100 ns since 0001-01-01) of 1970-01-01.
DOTNET_UNIX_EPOCH_TICKS = 621_355_968_000_000_000
#: An eye counts as shut below this openness (SRanipal reports only openness then).
BLINK_OPENNESS = 0.1
#: Anchors from the PC's wall clock: it is not known to be synchronised.
PC_CLOCK_UNCERTAINTY_NS = NS_PER_S
PICO_VALID_STATUS = 52
_COMMON_RATES_HZ = (30.0, 60.0, 72.0, 75.0, 80.0, 90.0, 120.0, 144.0)
_SR_ORIGIN, _SR_DIRECTION, _SR_PUPIL, _SR_OPENNESS, _SR_SENSOR = 1, 2, 4, 8, 16
_SRANIPAL_TO_UNITY = np.array([-1.0, 1.0, 1.0])
_XYZ = "xyz"
#: Participant ids as the study file allows them; stream ids use them lower-cased (converters/session.py).
_PARTICIPANT = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_DELIMITERS = {";": "';'", "\t": "tab", ",": "','"}


@dataclass(frozen=True)
class _Layout:
    name: str
    title: str
    delimiter: str
    keys: tuple[str, ...]  # columns that identify the layout
    required: tuple[str, ...]


def _vec(prefix: str, suffix: str = "") -> tuple[str, ...]:
    return tuple(f"{prefix}{a}{suffix}" for a in _XYZ)


_EYE_COLS = tuple(
    c
    for s in "LR"
    for c in (
        f"eye_valid_{s}",
        f"openness_{s}",
        f"pupil_diameter_{s}(mm)",
        f"pos_sensor_{s}.x",
        f"pos_sensor_{s}.y",
        *_vec(f"gaze_origin_{s}.", "(mm)"),
        *_vec(f"gaze_direct_{s}."),
    )
)
VIVE = _Layout(
    "htc_vive_pro_eye_sranipal",
    "the HTC Vive Pro Eye SRanipal log",
    ";",
    ("time(100ns)", "time_stamp(ms)"),
    ("time(100ns)", "time_stamp(ms)", "frame", *_EYE_COLS, *_vec("helmet_pos_"), *_vec("helmet_rot_")),
)
_PICO_POSES = {"head": "Head", "right_hand": "Controller Right", "left_hand": "Controller Left"}
PICO = _Layout(
    "pico_neo3_pro_unity",
    "the Pico Neo 3 Pro Eye Unity log",
    "\t",
    ("Timeline", "Head Position. x"),
    (
        "Timeline",
        *(c for b in _PICO_POSES.values() for c in (*_vec(f"{b} Position. "), *_vec(f"{b} Rotation. "))),
        *(f"Eye {s} Blinking" for s in ("Left", "Right")),
        *(f"{s} Eye Gaze Openness" for s in ("Left", "Right")),
        *(f"{s} Eye Pose Status" for s in ("Left", "Right")),
        *_vec("Combine Eye Gaze Point. "),
        *_vec("Combine Eye Gaze Vector. "),
    ),
)
_VIVE_COMBINED = ("eye_valid_C", *_vec("gaze_origin_C.", "(mm)"), *_vec("gaze_direct_C."))
_VIVE_TRACKER = (*_vec("tracker_pos_"), *_vec("tracker_rot_"))


# --- the table ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Table:
    layout: _Layout
    index: Mapping[str, int]
    rows: list[list[str]]
    lines: IntArray
    #: Lines with the wrong number of fields: (line, location, found, expected), reported with the cells.
    bad_lines: tuple[tuple[int, str, str, str], ...] = ()


def _read_table(path: Path) -> _Table:
    try:
        raw = path.read_bytes()
    except (FileNotFoundError, IsADirectoryError):
        raise MissingFileError(f"no VR log file at {path}", path=path) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("cp1252", errors="replace")  # Windows Unity logs of object names
    lines = [ln.removesuffix("\r") for ln in text.split("\n")]
    head = lines[0]
    for layout in (VIVE, PICO):
        for delim, delim_name in _DELIMITERS.items():
            names = [c.strip() for c in head.split(delim)]
            if not set(layout.keys) <= set(names):
                continue
            if delim != layout.delimiter:
                raise SourceFormatError(
                    path,
                    location="line 1",
                    found=f"a {delim_name}-separated header",
                    expected=f"{_DELIMITERS[layout.delimiter]}-separated columns ({layout.title})",
                )
            missing = [c for c in layout.required if c not in names]
            if missing:
                raise SourceFormatError(
                    path, location="line 1", found=f"no column(s) {missing}", expected=f"the columns of {layout.title}"
                )
            return _rows(layout, names, lines)
    shown = head[:80] if head.strip() else "an empty first line"
    raise UnsupportedFormatError(path, found=f"a text file whose header is {shown!r}", supported=SUPPORTED)


def _rows(layout: _Layout, names: list[str], lines: list[str]) -> _Table:
    index: dict[str, int] = {}
    for j, name in enumerate(names):
        index.setdefault(name, j)
    rows, numbers, bad = [], [], []
    d = layout.delimiter
    for k, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(d)
        if len(cells) != len(names):
            hint = next(
                (f" (the line looks {n}-separated)" for c, n in _DELIMITERS.items() if c != d and c in line), ""
            )
            found = f"{len(cells)} {_DELIMITERS[d]}-separated fields{hint}"
            bad.append((k, f"line {k}", found, f"{len(names)} fields, as in the header"))
            continue
        rows.append(cells)
        numbers.append(k)
    return _Table(layout, index, rows, np.array(numbers, dtype=np.int64), tuple(bad))


_Parse = Callable[[str], Any]


def _bool(cell: str) -> bool:
    low = cell.strip().lower()
    if low not in ("true", "false"):
        raise ValueError(cell)
    return low == "true"


#: Column type → (parse one cell, numpy dtype, what a cell must be).
_TYPES: dict[str, tuple[_Parse, type, str]] = {
    "float": (float, np.float64, "a number"),
    "int": (int, np.int64, "an integer"),
    "bool": (_bool, np.bool_, "True or False"),
    "text": (str, np.object_, "text"),
}


def _typed(table: _Table, kinds: Mapping[str, str], problems: Problems) -> tuple[IntArray, dict[str, Any]]:
    """The named columns, converted; rows with a bad cell are reported in line order and dropped."""
    values: dict[str, Any] = {}
    first_bad: dict[int, str] = {}
    for name in sorted(kinds, key=lambda c: table.index[c]):
        parse, dtype, _ = _TYPES[kinds[name]]
        cells = [r[table.index[name]] for r in table.rows]
        try:
            values[name] = np.array([parse(c) for c in cells], dtype=dtype)
            continue
        except (ValueError, OverflowError):
            pass
        out = []
        for i, c in enumerate(cells):
            try:
                out.append(parse(c))
            except (ValueError, OverflowError):
                first_bad.setdefault(i, name)
                out.append(dtype(0) if dtype is not np.object_ else "")
        values[name] = np.array(out, dtype=dtype)
    bad = list(table.bad_lines)
    for i, name in first_bad.items():
        cell = repr(table.rows[i][table.index[name]])
        bad.append((int(table.lines[i]), f"line {table.lines[i]}, column {name!r}", cell, _TYPES[kinds[name]][2]))
    for _, location, found, expected in sorted(bad):
        problems.bad(location, found=found, expected=expected)
    keep = np.ones(len(table.rows), dtype=bool)
    keep[list(first_bad)] = False
    return table.lines[keep], {k: v[keep] for k, v in values.items()}


def _increasing(t: IntArray, shown: npt.NDArray[Any], lines: IntArray, column: str, problems: Problems) -> BoolArray:
    """Rows whose time is after every earlier row's; the others are reported (duplicated or backwards)."""
    prev = np.maximum.accumulate(np.r_[np.iinfo(np.int64).min, t[:-1]]) if t.size else t
    bad = t <= prev
    for i in np.flatnonzero(bad):
        j = int(np.flatnonzero(t[:i] == prev[i])[-1])
        how = "a duplicate of" if t[i] == prev[i] else "earlier than"
        problems.bad(
            f"line {lines[i]}, column {column!r}",
            found=f"{shown[i]}, {how} line {lines[j]}'s {shown[j]}",
            expected="strictly increasing times",
        )
    return ~bad


def _sliced(keep: BoolArray, lines: IntArray, v: dict[str, Any]) -> tuple[IntArray, dict[str, Any]]:
    return lines[keep], {k: a[keep] for k, a in v.items()}


def _stack(v: Mapping[str, Any], names: tuple[str, ...]) -> FloatArray:
    return np.column_stack([np.asarray(v[c], dtype=np.float64) for c in names])


# --- streams -----------------------------------------------------------------------------


def unity_euler_to_quat(euler_deg: npt.ArrayLike) -> FloatArray:
    """Unity Euler angles ``(x, y, z)`` in degrees (n, 3) → Unity quaternions ``(x, y, z, w)``."""
    e = np.atleast_2d(np.asarray(euler_deg, dtype=np.float64))
    # scipy's lower-case sequence is extrinsic: z first, then x, then y, as Quaternion.Euler.
    return np.asarray(Rotation.from_euler("zxy", e[:, [2, 0, 1]], degrees=True).as_quat(), dtype=np.float64)


def _rate_hz(t: IntArray) -> float | None:
    """The common headset rate the median frame period matches within 2 %, if any."""
    if t.size < 3:
        return None
    measured = NS_PER_S / float(np.median(np.diff(t)))
    return next((r for r in _COMMON_RATES_HZ if abs(measured - r) <= 0.02 * r), None)


@dataclass(frozen=True)
class _Ctx:
    participant: str
    clock: str
    device: str
    t: IntArray
    rate_hz: float | None

    def stream(self, kind: StreamKind, name: str, ok: BoolArray, cols: dict[str, Any], **kw: Any) -> DeviceStream:
        sampled = kind_spec(kind).sampled
        return DeviceStream(
            kind=kind,
            stream_id=f"{self.participant}/{name}",
            clock=self.clock,
            t_device_ns=self.t[ok],
            columns=cols,
            device=kw.pop("device", self.device),
            participant=self.participant,
            rate_hz=self.rate_hz if sampled else None,
            **kw,
        )


def _pose(ctx: _Ctx, name: str, p_unity: FloatArray, euler: FloatArray, **kw: Any) -> DeviceStream:
    ok: BoolArray = np.asarray(np.isfinite(np.hstack([p_unity, euler])).all(axis=1))
    p, q = UNITY_LEFT_HANDED.poses(p_unity[ok], unity_euler_to_quat(euler[ok]))
    if len(q) and q[0, 3] < 0:
        q = -q  # q and -q are one rotation: start with w >= 0, then stay continuous
    q = canonical_hemisphere(q)
    cols = {f"{a}_m": p[:, k] for k, a in enumerate(_XYZ)} | {f"q{a}": q[:, k] for k, a in enumerate("xyzw")}
    return ctx.stream(StreamKind.POSE, name, ok, cols, **kw)


def _gaze_ray(
    ctx: _Ctx,
    head: DeviceStream,
    ok: BoolArray,
    *,
    o_head_m: FloatArray,
    d_head: FloatArray,
    conf: FloatArray,
    meta: str,
) -> DeviceStream:
    """A ray in the head's canonical body frame, put into the world by the head pose of its row."""
    ok = ok & np.isin(ctx.t, head.t_device_ns)
    at = np.searchsorted(head.t_device_ns, ctx.t[ok])
    p = np.column_stack([head.columns[f"{a}_m"][at] for a in _XYZ])
    q = np.column_stack([head.columns[f"q{a}"][at] for a in "xyzw"])
    o = transform_points(p, q, o_head_m[ok])
    d = rotate_vectors(q, d_head[ok])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    cols = {"confidence": conf[ok]}
    cols |= {f"origin_{a}_m": o[:, k] for k, a in enumerate(_XYZ)} | {
        f"direction_{a}": d[:, k] for k, a in enumerate(_XYZ)
    }
    return ctx.stream(StreamKind.GAZE_RAY, "gaze_ray", ok, cols, metadata={"source": meta})


def _pupil(ctx: _Ctx, eye_id: int, openness: FloatArray, diameter_mm: FloatArray, norm: FloatArray) -> DeviceStream:
    ok = np.isfinite(openness)
    n = int(ok.sum())
    cols: dict[str, Any] = {c: np.full(n, np.nan) for c in kind_spec(StreamKind.PUPIL).column_names}
    cols |= {"eye_id": np.full(n, eye_id, dtype=np.int64), "confidence": np.clip(openness[ok], 0.0, 1.0)}
    cols |= {"diameter_3d_mm": diameter_mm[ok], "norm_x": norm[ok, 0], "norm_y": norm[ok, 1]}
    meta = {"eye": "right" if eye_id == 0 else "left", "confidence": "eye openness (0 shut, 1 open)"}
    return ctx.stream(StreamKind.PUPIL, f"pupil{eye_id}", ok, cols, metadata=meta)


def _blinks(ctx: _Ctx, shut_l: BoolArray, shut_r: BoolArray, rule: str) -> DeviceStream:
    """Runs of rows with an eye shut; confidence is the share of the run with both eyes shut."""
    t, either, both = ctx.t, shut_l | shut_r, shut_l & shut_r
    edges = np.diff(np.r_[0, either.astype(np.int8), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    conf = np.array([both[a:b].mean() for a, b in zip(starts, stops, strict=True)], dtype=np.float64)
    keep = conf > 0  # one eye alone is a wink or a tracking loss
    starts, stops, conf = starts[keep], stops[keep], conf[keep]
    ends = t[np.minimum(stops, len(t) - 1)]
    ok = np.zeros(len(t), dtype=bool)
    ok[starts] = True
    cols = {"duration_ns": (ends - t[starts]).astype(np.int64), "confidence": conf}
    return ctx.stream(StreamKind.BLINK, "blinks", ok, cols, metadata={"rule": rule})


def _events(
    ctx: _Ctx, name: str, ok: BoolArray, *, duration: IntArray, category: str, labels: list[str], payloads: list[str]
) -> DeviceStream:
    cols = {"duration_ns": duration, "category": [category] * len(labels), "label": labels, "payload_json": payloads}
    return ctx.stream(StreamKind.EVENT, name, ok, cols)


# --- HTC Vive Pro Eye / SRanipal ------------------------------------------------------------


def _zone(time_zone: str | None) -> ZoneInfo | None:
    if time_zone is None:
        return None
    try:
        return ZoneInfo(time_zone)
    except (ZoneInfoNotFoundError, ValueError):
        raise UsageError(f"unknown time zone {time_zone!r}; expected an IANA name such as 'Europe/Paris'") from None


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
    o, d = _stack(v, _vec(f"gaze_origin_{side}.", "(mm)")), _stack(v, _vec(f"gaze_direct_{side}."))
    norm = np.linalg.norm(d, axis=1)
    bits = _SR_ORIGIN | _SR_DIRECTION
    ok = (v[f"eye_valid_{side}"] & bits == bits) & np.isfinite(o).all(axis=1) & (np.abs(norm - 1.0) < 0.1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return ok, np.where(ok[:, None], o, 0.0), np.where(ok[:, None], d / norm[:, None], 0.0)


def _sranipal_gaze(ctx: _Ctx, head: DeviceStream, v: Mapping[str, Any], *, combined: bool) -> DeviceStream:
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
    return _gaze_ray(ctx, head, ok, o_head_m=o_head, d_head=d_head, conf=conf, meta=source)


def _sranipal_eyes(ctx: _Ctx, v: Mapping[str, Any]) -> list[DeviceStream]:
    """Both pupils (eye0 = right) and the blinks, from openness, diameter and sensor position."""
    streams, shut = [], []
    for eye_id, side in ((0, "R"), (1, "L")):
        valid = v[f"eye_valid_{side}"]
        opn = np.where(valid & _SR_OPENNESS > 0, v[f"openness_{side}"], np.nan)
        dia = v[f"pupil_diameter_{side}(mm)"]
        dia = np.where((valid & _SR_PUPIL > 0) & (dia > 0), dia, np.nan)
        sensor = _stack(v, (f"pos_sensor_{side}.x", f"pos_sensor_{side}.y"))
        sensor_ok = (valid & _SR_SENSOR > 0) & ((sensor >= 0) & (sensor <= 1)).all(axis=1)
        # Pupil's normalised coordinates have their origin bottom-left; the sensor's is top-left.
        norm = np.where(sensor_ok[:, None], np.column_stack([sensor[:, 0], 1.0 - sensor[:, 1]]), np.nan)
        streams.append(_pupil(ctx, eye_id, opn, dia, norm))
        with np.errstate(invalid="ignore"):
            shut.append(opn < BLINK_OPENNESS)
    streams.append(_blinks(ctx, shut[1], shut[0], f"eye openness below {BLINK_OPENNESS}"))
    return streams


_Parts = tuple[ClockInfo, list[DeviceStream], tuple[ClockAnchor, ...], dict[str, Any], list[str]]


def _vive(path: Path, table: _Table, participant: str, zone: ZoneInfo | None, problems: Problems) -> _Parts:
    has_c = all(c in table.index for c in _VIVE_COMBINED)
    has_tracker = all(c in table.index for c in _VIVE_TRACKER)
    has_trials = "trial_event" in table.index and "trial" in table.index
    ints = {"time(100ns)", "time_stamp(ms)", "frame", "eye_valid_L", "eye_valid_R", "eye_valid_C", "trial"}
    names = [*VIVE.required, *(_VIVE_COMBINED if has_c else ()), *(_VIVE_TRACKER if has_tracker else ())]
    kinds = {c: "int" if c in ints else "float" for c in names} | (
        {"trial": "int", "trial_event": "text"} if has_trials else {}
    )
    lines, v = _typed(table, kinds, problems)
    ticks = v["time(100ns)"]
    in_range = (ticks >= DOTNET_UNIX_EPOCH_TICKS) & (ticks <= DOTNET_UNIX_EPOCH_TICKS + MAX_TIME_NS // 100)
    for i in np.flatnonzero(~in_range):
        problems.bad(f"line {lines[i]}, column 'time(100ns)'", found=int(ticks[i]), expected=".NET ticks of 1970-2038")
    lines, v = _sliced(in_range, lines, v)
    t = local_to_utc_ns((v["time(100ns)"] - DOTNET_UNIX_EPOCH_TICKS) * 100, zone)
    keep = _increasing(t, v["time(100ns)"], lines, "time(100ns)", problems)
    lines, v = _sliced(keep, lines, v)
    t = t[keep]
    clock = f"{participant}/vive"
    ctx = _Ctx(participant, clock, "HTC Vive Pro Eye (SRanipal)", t, _rate_hz(t))
    head = _pose(ctx, "head", _stack(v, _vec("helmet_pos_")), _stack(v, _vec("helmet_rot_")))
    streams = [head]
    if has_tracker:  # gazelog's haptic study: one Vive tracker, on the right hand
        p, e = _stack(v, _vec("tracker_pos_")), _stack(v, _vec("tracker_rot_"))
        streams.append(_pose(ctx, "right_hand", p, e, device="Vive tracker"))
    streams.append(_sranipal_gaze(ctx, head, v, combined=has_c))
    streams += _sranipal_eyes(ctx, v)
    if has_trials:
        labels = v["trial_event"]
        ok = np.array([bool(s.strip()) for s in labels], dtype=bool)
        payloads = [json.dumps({"trial": int(k)}) for k in v["trial"][ok]]
        zero = np.zeros(int(ok.sum()), dtype=np.int64)
        trial_events = [s.strip() for s in labels[ok]]
        streams.append(
            _events(ctx, "events", ok, duration=zero, category="trial_event", labels=trial_events, payloads=payloads)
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


# --- Pico Neo 3 Pro Eye (Unity) ---------------------------------------------------------------


def _looked_objects(ctx: _Ctx, names: list[str]) -> DeviceStream:
    """One interval event per run of the same ``NameOfLookedObject`` (empty: nothing looked at)."""
    t = ctx.t
    starts = np.flatnonzero([i == 0 or names[i] != names[i - 1] for i in range(len(names))])
    ends = t[np.r_[starts[1:], len(t) - 1]] if starts.size else t[:0]
    named = np.array([bool(names[i]) for i in starts], dtype=bool)
    ok = np.zeros(len(t), dtype=bool)
    ok[starts[named]] = True
    looked = [names[i] for i in starts[named]]
    duration = (ends - t[starts])[named]
    return _events(
        ctx,
        "looked_object",
        ok,
        duration=duration,
        category="looked_object",
        labels=looked,
        payloads=["{}"] * len(looked),
    )


def _pico(path: Path, table: _Table, participant: str, problems: Problems) -> _Parts:
    bools = {c for c in PICO.required if c.endswith("Blinking")}
    kinds = {c: "bool" if c in bools else "float" for c in PICO.required}
    has_looked = "NameOfLookedObject" in table.index
    kinds |= {"NameOfLookedObject": "text"} if has_looked else {}
    lines, v = _typed(table, kinds, problems)
    finite = np.isfinite(v["Timeline"]) & (v["Timeline"] >= 0) & (v["Timeline"] < MAX_TIME_NS / NS_PER_S)
    for i in np.flatnonzero(~finite):
        problems.bad(f"line {lines[i]}, column 'Timeline'", found=v["Timeline"][i], expected="seconds >= 0")
    lines, v = _sliced(finite, lines, v)
    t = seconds_to_ns(v["Timeline"])
    keep = _increasing(t, v["Timeline"], lines, "Timeline", problems)
    lines, v = _sliced(keep, lines, v)
    t = t[keep]
    clock = f"{participant}/unity"
    ctx = _Ctx(participant, clock, "Pico Neo 3 Pro Eye", t, _rate_hz(t))
    streams, warnings = [], [f"{path.name}: the Unity Timeline has no link to Unix time: clock {clock!r} has no anchor"]
    for name, body in _PICO_POSES.items():
        p, e = _stack(v, _vec(f"{body} Position. ")), _stack(v, _vec(f"{body} Rotation. "))
        if name != "head" and len(t) > 1 and (np.ptp(p, axis=0).max() == 0 and np.ptp(e, axis=0).max() == 0):
            warnings.append(f"{path.name}: {body} never moves (not tracked): no {participant}/{name} stream")
            continue
        device = "Pico Neo 3 Pro Eye" if name == "head" else "Pico controller"
        streams.append(_pose(ctx, name, p, e, device=device))
    head = streams[0]  # the head comes first and is always kept
    blink = {s: v[f"Eye {s} Blinking"] for s in ("Left", "Right")}
    eye_ok = {s: (v[f"{s} Eye Pose Status"] == PICO_VALID_STATUS) & ~blink[s] for s in ("Left", "Right")}
    vec = _stack(v, _vec("Combine Eye Gaze Vector. "))
    norm = np.linalg.norm(vec, axis=1)
    ok = (np.abs(norm - 1.0) < 0.05) & (eye_ok["Left"] | eye_ok["Right"])
    with np.errstate(invalid="ignore", divide="ignore"):
        d_head = UNITY_LEFT_HANDED.vectors(np.where(ok[:, None], vec / norm[:, None], 0.0))
    o_head = UNITY_LEFT_HANDED.positions(np.nan_to_num(_stack(v, _vec("Combine Eye Gaze Point. "))))
    conf = (eye_ok["Left"].astype(np.float64) + eye_ok["Right"]) / 2.0
    src = "Pico Combine Eye Gaze Point/Vector in the head frame"
    streams.append(_gaze_ray(ctx, head, ok, o_head_m=o_head, d_head=d_head, conf=conf, meta=src))
    nan2 = np.full((len(t), 2), np.nan)
    for eye_id, side in ((0, "Right"), (1, "Left")):
        streams.append(_pupil(ctx, eye_id, v[f"{side} Eye Gaze Openness"], np.full(len(t), np.nan), nan2))
    streams.append(_blinks(ctx, blink["Left"], blink["Right"], "Eye Left/Right Blinking flags"))
    if has_looked:
        streams.append(_looked_objects(ctx, [s.strip() for s in v["NameOfLookedObject"]]))
    meta: dict[str, Any] = {"layout": PICO.name, "rows": len(t)}
    for c in ("User Name", "Video Name", "Avatar Name"):
        if c in table.index and table.rows:
            meta[c.lower().replace(" ", "_")] = table.rows[0][table.index[c]]
    info = ClockInfo(clock, "Unity's Timeline: seconds since the log started, as ns")
    return info, streams, (), meta, warnings


# --- entry point -------------------------------------------------------------------------


def read_vr_log(
    path: str | Path, *, participant: str, time_zone: str | None = None, lenient: bool = False
) -> SourceRecording:
    """Read a headset log (layout from its header) into the participant's streams in device time.

    ``time_zone`` (IANA) is the zone of the PC's wall clock in Vive logs. Bad rows raise
    :class:`SourceFormatError`, or with ``lenient`` are skipped and counted.
    """
    path = Path(path)
    if not _PARTICIPANT.match(participant):
        raise UsageError(f"participant {participant!r} must match {_PARTICIPANT.pattern} (it prefixes stream ids)")
    zone = _zone(time_zone)
    problems = Problems(path, lenient=lenient)
    table = _read_table(path)
    if table.layout is VIVE:
        clock, streams, anchors, meta, warnings = _vive(path, table, participant, zone, problems)
    else:
        clock, streams, anchors, meta, warnings = _pico(path, table, participant, problems)
    return SourceRecording(
        path=path,
        kind="vr",
        clocks=(clock,),
        streams=tuple(streams),
        anchors=anchors,
        files=((path, "vr_log"),),
        metadata=meta,
        skipped=problems.skipped,
        problems=tuple(problems.listed),
        warnings=tuple(warnings),
    )


__all__ = ["PICO", "SUPPORTED", "VIVE", "local_to_utc_ns", "read_vr_log", "unity_euler_to_quat", "unwrap_int32_ms"]

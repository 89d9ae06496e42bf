"""What the VR log layouts share: the log as a table of typed columns, and the streams built from it.

:class:`Layout` says which columns make a layout (:data:`gazelog.converters.vr_vive.VIVE`,
:data:`gazelog.converters.vr_pico.PICO`); :func:`split_rows` cuts the lines under a header into
cells, :func:`typed` converts the columns a reader needs (a bad cell is reported by line and
column and its row dropped), :func:`increasing` drops rows whose time does not advance. A
:class:`Ctx` (participant, clock, device, row times) turns rows into device streams:
poses from Unity positions and Euler angles, gaze rays put into the world by the head pose,
pupils, blinks and events. Frame conventions: :mod:`gazelog.converters.vr`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.converters.source import ClockAnchor, ClockInfo, DeviceStream, Problems
from gazelog.formats.kinds import StreamKind, kind_spec
from gazelog.frames import UNITY_LEFT_HANDED, canonical_hemisphere, rotate_vectors, transform_points
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

_COMMON_RATES_HZ = (30.0, 60.0, 72.0, 75.0, 80.0, 90.0, 120.0, 144.0)
XYZ = "xyz"
#: Delimiters a header is tried with, and their names in messages.
DELIMITERS = {";": "';'", "\t": "tab", ",": "','"}


@dataclass(frozen=True)
class Layout:
    """A log layout: its name, its title in messages, its delimiter and its columns."""

    name: str
    title: str
    delimiter: str
    keys: tuple[str, ...]  # columns that identify the layout
    required: tuple[str, ...]


def xyz_names(prefix: str, suffix: str = "") -> tuple[str, ...]:
    return tuple(f"{prefix}{a}{suffix}" for a in XYZ)


# --- the table ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Table:
    """The log's rows as text cells, with each row's line number (header: line 1)."""

    layout: Layout
    index: Mapping[str, int]
    rows: list[list[str]]
    lines: IntArray
    #: Lines with the wrong number of fields: (line, location, found, expected), reported with the cells.
    bad_lines: tuple[tuple[int, str, str, str], ...] = ()


def split_rows(layout: Layout, names: list[str], lines: list[str]) -> Table:
    """The lines under the header ``names``, cut at the layout's delimiter; blank lines are skipped."""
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
            hint = next((f" (the line looks {n}-separated)" for c, n in DELIMITERS.items() if c != d and c in line), "")
            found = f"{len(cells)} {DELIMITERS[d]}-separated fields{hint}"
            bad.append((k, f"line {k}", found, f"{len(names)} fields, as in the header"))
            continue
        rows.append(cells)
        numbers.append(k)
    return Table(layout, index, rows, np.array(numbers, dtype=np.int64), tuple(bad))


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


def typed(table: Table, kinds: Mapping[str, str], problems: Problems) -> tuple[IntArray, dict[str, Any]]:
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


def increasing(t: IntArray, shown: npt.NDArray[Any], lines: IntArray, column: str, problems: Problems) -> BoolArray:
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


def sliced(keep: BoolArray, lines: IntArray, v: dict[str, Any]) -> tuple[IntArray, dict[str, Any]]:
    return lines[keep], {k: a[keep] for k, a in v.items()}


def stack(v: Mapping[str, Any], names: tuple[str, ...]) -> FloatArray:
    return np.column_stack([np.asarray(v[c], dtype=np.float64) for c in names])


# --- streams -----------------------------------------------------------------------------


def unity_euler_to_quat(euler_deg: npt.ArrayLike) -> FloatArray:
    """Unity Euler angles ``(x, y, z)`` in degrees (n, 3) → Unity quaternions ``(x, y, z, w)``."""
    e = np.atleast_2d(np.asarray(euler_deg, dtype=np.float64))
    # scipy's lower-case sequence is extrinsic: z first, then x, then y, as Quaternion.Euler.
    return np.asarray(Rotation.from_euler("zxy", e[:, [2, 0, 1]], degrees=True).as_quat(), dtype=np.float64)


def common_rate_hz(t: IntArray) -> float | None:
    """The common headset rate the median frame period matches within 2 %, if any."""
    if t.size < 3:
        return None
    measured = NS_PER_S / float(np.median(np.diff(t)))
    return next((r for r in _COMMON_RATES_HZ if abs(measured - r) <= 0.02 * r), None)


@dataclass(frozen=True)
class Ctx:
    """What every stream of one log shares: participant, clock, device, row times and rate."""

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


def pose_stream(ctx: Ctx, name: str, p_unity: FloatArray, euler: FloatArray, **kw: Any) -> DeviceStream:
    ok: BoolArray = np.asarray(np.isfinite(np.hstack([p_unity, euler])).all(axis=1))
    p, q = UNITY_LEFT_HANDED.poses(p_unity[ok], unity_euler_to_quat(euler[ok]))
    if len(q) and q[0, 3] < 0:
        q = -q  # q and -q are one rotation: start with w >= 0, then stay continuous
    q = canonical_hemisphere(q)
    cols = {f"{a}_m": p[:, k] for k, a in enumerate(XYZ)} | {f"q{a}": q[:, k] for k, a in enumerate("xyzw")}
    return ctx.stream(StreamKind.POSE, name, ok, cols, **kw)


def gaze_ray_stream(
    ctx: Ctx,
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
    p = np.column_stack([head.columns[f"{a}_m"][at] for a in XYZ])
    q = np.column_stack([head.columns[f"q{a}"][at] for a in "xyzw"])
    o = transform_points(p, q, o_head_m[ok])
    d = rotate_vectors(q, d_head[ok])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    cols = {"confidence": conf[ok]}
    cols |= {f"origin_{a}_m": o[:, k] for k, a in enumerate(XYZ)} | {
        f"direction_{a}": d[:, k] for k, a in enumerate(XYZ)
    }
    return ctx.stream(StreamKind.GAZE_RAY, "gaze_ray", ok, cols, metadata={"source": meta})


def pupil_stream(
    ctx: Ctx, eye_id: int, openness: FloatArray, diameter_mm: FloatArray, norm: FloatArray
) -> DeviceStream:
    ok = np.isfinite(openness)
    n = int(ok.sum())
    cols: dict[str, Any] = {c: np.full(n, np.nan) for c in kind_spec(StreamKind.PUPIL).column_names}
    cols |= {"eye_id": np.full(n, eye_id, dtype=np.int64), "confidence": np.clip(openness[ok], 0.0, 1.0)}
    cols |= {"diameter_3d_mm": diameter_mm[ok], "norm_x": norm[ok, 0], "norm_y": norm[ok, 1]}
    meta = {"eye": "right" if eye_id == 0 else "left", "confidence": "eye openness (0 shut, 1 open)"}
    return ctx.stream(StreamKind.PUPIL, f"pupil{eye_id}", ok, cols, metadata=meta)


def blink_stream(ctx: Ctx, shut_l: BoolArray, shut_r: BoolArray, rule: str) -> DeviceStream:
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


def event_stream(
    ctx: Ctx, name: str, ok: BoolArray, *, duration: IntArray, category: str, labels: list[str], payloads: list[str]
) -> DeviceStream:
    cols = {"duration_ns": duration, "category": [category] * len(labels), "label": labels, "payload_json": payloads}
    return ctx.stream(StreamKind.EVENT, name, ok, cols)


#: What a layout's reader returns: its clock, streams, anchors, metadata and warnings.
Parts = tuple[ClockInfo, list[DeviceStream], tuple[ClockAnchor, ...], dict[str, Any], list[str]]

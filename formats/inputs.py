"""Checks on a stream's arrays before anything is written, and their normalised form.

Every rule of the format that concerns sample values lives here, so that the writer can raise
before it creates a single file, and the validator can apply the same rules to files on disk.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.cues import CUE_VALUES
from gazelog.errors import InvalidDataError
from gazelog.formats.kinds import ColumnType, KindSpec, StreamKind, kind_spec
from gazelog.frames import check_unit_quaternions
from gazelog.timebase import NS_PER_S, check_times

STREAM_ID = re.compile(r"^[a-z0-9][a-z0-9_.-]*(/[a-z0-9][a-z0-9_.-]*)*$")
STREAM_ID_MAX = 200
#: ``builtin_interfaces/Time`` stores seconds as int32: the format ends on 2038-01-19T03:14:07Z.
MAX_TIME_NS = 2**31 * NS_PER_S - 1
#: A stream's measured rate may differ from its nominal rate by this fraction (the validator's rule too).
RATE_TOLERANCE = 0.05
FRAME_ID = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_./-]*$")
UNIT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class StreamData:
    """A stream ready to be written: checked arrays plus what the manifest says about it."""

    spec: KindSpec
    id: str
    t_ns: npt.NDArray[np.int64]
    t_device_ns: npt.NDArray[np.int64]
    columns: dict[str, Any]
    device: str
    clock: str
    frame_id: str
    participant: str | None = None
    rate_hz: float | None = None
    child_frame_id: str | None = None
    joints: tuple[str, ...] = ()
    derived_from: tuple[str, ...] = ()
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def topic(self) -> str:
        return "/" + self.id

    @property
    def count(self) -> int:
        return len(self.t_ns)

    @property
    def measured_rate_hz(self) -> float | None:
        """The rate of the median sampling period, so that gaps (occlusions, drops) do not count."""
        if self.count < 2 or not self.spec.sampled:
            return None
        return NS_PER_S / float(np.median(np.diff(self.t_ns)))


def _float_column(where: str, value: Any, n: int, *, allow_nan: bool) -> npt.NDArray[np.float64]:
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu" or arr.shape != (n,):
        raise InvalidDataError(where, found=f"dtype {arr.dtype}, shape {arr.shape}", expected=f"{n} numbers")
    out = arr.astype(np.float64)
    bad = np.isinf(out) if allow_nan else ~np.isfinite(out)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidDataError(
            f"{where}[{i}]", found=out[i], expected="a finite number" + (" or NaN" if allow_nan else "")
        )
    return out


def _int_column(where: str, value: Any, n: int) -> npt.NDArray[np.int64]:
    arr = np.asarray(value)
    if arr.dtype.kind not in "iu" or arr.shape != (n,):
        raise InvalidDataError(where, found=f"dtype {arr.dtype}, shape {arr.shape}", expected=f"{n} integers")
    return arr.astype(np.int64)


def _string_column(where: str, value: Any, n: int) -> list[str]:
    seq = list(value)
    if len(seq) != n:
        raise InvalidDataError(where, found=f"{len(seq)} values", expected=f"{n} strings")
    for i, v in enumerate(seq):
        if not isinstance(v, str):
            raise InvalidDataError(f"{where}[{i}]", found=repr(v), expected="a string")
        if "\x00" in v:
            raise InvalidDataError(f"{where}[{i}]", found=repr(v), expected="a string without NUL characters")
    return seq


def _list_column(where: str, value: Any, n: int, width: int) -> list[tuple[float, ...]]:
    seq = list(value)
    if len(seq) != n:
        raise InvalidDataError(where, found=f"{len(seq)} rows", expected=f"{n} rows")
    out = []
    for i, row in enumerate(seq):
        arr = np.asarray(row, dtype=np.float64).ravel()
        if np.isinf(arr).any():
            raise InvalidDataError(f"{where}[{i}]", found=arr.tolist(), expected="finite numbers or NaN")
        if arr.size not in (0, width):
            raise InvalidDataError(
                f"{where}[{i}]", found=f"{arr.size} values", expected=f"{width} (one per joint) or 0"
            )
        out.append(tuple(float(x) for x in arr))
    return out


def prepare_stream(
    kind: StreamKind | str,
    stream_id: str,
    t_ns: npt.ArrayLike,
    columns: Mapping[str, Any],
    *,
    t_device_ns: npt.ArrayLike | None = None,
    device: str,
    clock: str,
    frame_id: str = "world",
    participant: str | None = None,
    rate_hz: float | None = None,
    child_frame_id: str | None = None,
    joints: Sequence[str] = (),
    derived_from: Sequence[str] = (),
    metadata: Mapping[str, Any] | None = None,
) -> StreamData:
    """Check a stream's arrays against the rules of its kind; raise :class:`InvalidDataError`."""
    spec = kind_spec(kind)
    where = f"stream {stream_id!r}"
    if not isinstance(stream_id, str) or not STREAM_ID.match(stream_id) or len(stream_id) > STREAM_ID_MAX:
        raise InvalidDataError("stream id", found=repr(stream_id), expected=f"a name matching {STREAM_ID.pattern}")
    if not FRAME_ID.match(frame_id) or (child_frame_id is not None and not FRAME_ID.match(child_frame_id)):
        raise InvalidDataError(
            f"{where} frame ids",
            found=f"frame {frame_id!r}, child {child_frame_id!r}",
            expected=f"matching {FRAME_ID.pattern}",
        )
    if not device:
        raise InvalidDataError(f"{where} device", found=repr(device), expected="the name of the recording device")
    if rate_hz is not None and not rate_hz > 0:
        raise InvalidDataError(f"{where} rate_hz", found=rate_hz, expected="a positive rate or None")
    t = check_times(t_ns, f"{where} t_ns", strict=spec.sampled)
    n = len(t)
    if n and t[-1] > MAX_TIME_NS:
        raise InvalidDataError(
            f"{where} t_ns[{n - 1}]",
            found=int(t[-1]),
            expected=f"a time at or before {MAX_TIME_NS} ns (2038-01-19T03:14:07.999999999Z)",
        )
    check_metadata(f"{where} metadata", metadata or {})
    if t_device_ns is None:
        t_dev = t.copy()
    else:
        t_dev = np.asarray(t_device_ns)
        if t_dev.dtype.kind not in "iu" or t_dev.shape != (n,):
            raise InvalidDataError(
                f"{where} t_device_ns", found=f"dtype {t_dev.dtype}, shape {t_dev.shape}", expected=f"{n} int64 ns"
            )
        t_dev = t_dev.astype(np.int64)
    missing = [c for c in spec.column_names if c not in columns]
    extra = [c for c in columns if c not in spec.column_names]
    if missing or extra:
        raise InvalidDataError(
            f"{where} columns",
            found=f"missing {missing}, unexpected {extra}",
            expected=f"exactly {list(spec.column_names)} for kind {spec.kind.value!r}",
        )
    if spec.kind is StreamKind.JOINT_STATE and not joints:
        raise InvalidDataError(f"{where} joints", found="none", expected="the joint names")
    cols: dict[str, Any] = {}
    for col in spec.columns:
        cw = f"{where} column {col.name!r}"
        v = columns[col.name]
        if col.type is ColumnType.FLOAT64:
            cols[col.name] = _float_column(cw, v, n, allow_nan=spec.kind not in (StreamKind.POSE, StreamKind.POINT))
        elif col.type is ColumnType.INT64:
            cols[col.name] = _int_column(cw, v, n)
        elif col.type is ColumnType.STRING:
            cols[col.name] = _string_column(cw, v, n)
        else:
            cols[col.name] = _list_column(cw, v, n, len(joints))
    _check_kind_rules(spec, where, cols)
    data = StreamData(
        spec=spec,
        id=stream_id,
        t_ns=t,
        t_device_ns=t_dev,
        columns=cols,
        device=device,
        clock=clock,
        frame_id=frame_id,
        participant=participant,
        rate_hz=rate_hz,
        child_frame_id=child_frame_id
        if child_frame_id is not None
        else (stream_id if spec.kind is StreamKind.POSE else None),
        joints=tuple(joints),
        derived_from=tuple(derived_from),
        metadata=dict(metadata or {}),
    )
    check_rate(f"{where} rate_hz", data.rate_hz, data.measured_rate_hz)
    return data


def check_metadata(where: str, metadata: Mapping[str, Any]) -> None:
    """Manifest metadata holds JSON scalars only (string keys; string, number, boolean or null values)."""
    for key, value in metadata.items():
        if not isinstance(key, str):
            raise InvalidDataError(where, found=repr(key), expected="string keys")
        if not (value is None or isinstance(value, str | bool | int | float)):
            raise InvalidDataError(
                f"{where}[{key!r}]", found=type(value).__name__, expected="a string, number, boolean or null"
            )
        if isinstance(value, float) and not np.isfinite(value):
            raise InvalidDataError(f"{where}[{key!r}]", found=value, expected="a finite number (JSON has no NaN)")


def check_rate(where: str, rate_hz: float | None, measured_hz: float | None) -> None:
    if rate_hz and measured_hz and abs(measured_hz - rate_hz) > RATE_TOLERANCE * rate_hz:
        raise InvalidDataError(
            where,
            found=f"a measured rate of {measured_hz:.3f} Hz",
            expected=f"within {RATE_TOLERANCE:.0%} of the nominal {rate_hz:g} Hz",
        )


def _first_bad(where: str, mask: npt.NDArray[np.bool_], values: Any, expected: str) -> None:
    if mask.any():
        i = int(np.flatnonzero(mask)[0])
        raise InvalidDataError(f"{where}[{i}]", found=values[i], expected=expected)


def _check_kind_rules(spec: KindSpec, where: str, cols: dict[str, Any]) -> None:
    kind = spec.kind
    if "confidence" in cols:
        c = cols["confidence"]
        _first_bad(
            f"{where} column 'confidence'", ~np.isnan(c) & ((c < 0) | (c > 1)), c, "a confidence in [0, 1] or NaN"
        )
    if "duration_ns" in cols:
        d = cols["duration_ns"]
        _first_bad(f"{where} column 'duration_ns'", d < 0, d, "a duration >= 0")
    if kind is StreamKind.POSE:
        q = np.column_stack([cols[k] for k in ("qx", "qy", "qz", "qw")])
        check_unit_quaternions(q, f"{where} quaternion", tol=UNIT_TOLERANCE)
    elif kind is StreamKind.GAZE_RAY:
        d = np.column_stack([cols[k] for k in ("direction_x", "direction_y", "direction_z")])
        norm = np.linalg.norm(d, axis=1)
        bad = ~np.isnan(norm) & (np.abs(norm - 1.0) > UNIT_TOLERANCE)
        _first_bad(f"{where} direction norm", bad, norm, "a unit direction (or NaN)")
    elif kind is StreamKind.PUPIL:
        mc = cols["model_confidence"]
        _first_bad(f"{where} column 'model_confidence'", ~np.isnan(mc) & ((mc < 0) | (mc > 1)), mc, "in [0, 1] or NaN")
        e = cols["eye_id"]
        _first_bad(f"{where} column 'eye_id'", (e != 0) & (e != 1), e, "0 (eye0, right) or 1 (eye1, left)")
    elif kind is StreamKind.VIDEO_FRAME:
        fi = cols["frame_index"]
        _first_bad(f"{where} column 'frame_index'", fi < 0, fi, "a frame index >= 0")
        if fi.size > 1:
            _first_bad(
                f"{where} column 'frame_index'", np.r_[False, np.diff(fi) <= 0], fi, "strictly increasing frame indices"
            )
        for name in ("width_px", "height_px"):
            _first_bad(f"{where} column {name!r}", cols[name] <= 0, cols[name], "a positive size")
    elif kind is StreamKind.LABEL:
        fi = cols["frame_index"]
        _first_bad(f"{where} column 'frame_index'", fi < 0, fi, "a world-frame index >= 0")
        cues = cols["cue"]
        bad = np.array([c not in CUE_VALUES for c in cues], dtype=bool)
        _first_bad(f"{where} column 'cue'", bad, cues, f"one of {sorted(CUE_VALUES)}")
    elif kind is StreamKind.GAZE:
        eyes = cols["eyes"]
        _first_bad(f"{where} column 'eyes'", (eyes < 0) | (eyes > 3), eyes, "a bit mask 0-3")

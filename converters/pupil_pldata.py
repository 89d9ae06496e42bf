"""Pupil ``.pldata`` files: msgpack ``[topic, payload]`` records, the payload packed a second time.

Nested datums (gaze ``base_data``) may be msgpack ExtType 13 (a serialized dict). Entry *i* of
``<name>_timestamps.npy`` belongs to record *i*; without it each datum's ``timestamp`` is used.
Also here: the datum → row extractors per stream kind, exact float-seconds → int-ns conversion,
clock-reset (segment) bookkeeping and the world timestamps.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

import msgpack
import numpy as np
import numpy.typing as npt

from gazelog.converters.source import Problems
from gazelog.errors import SourceFormatError
from gazelog.timebase import NS_PER_S, seconds_to_ns

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
R = TypeVar("R")

#: Pupil's ``Serialized_Dict.MSGPACK_EXT_CODE``.
EXT_SERIALIZED_DICT = 13
#: A backwards jump larger than this (in arrival order) is a clock reset, not interleaving.
RESET_NS = NS_PER_S
_READ_CHUNK = 1 << 20
NAN = math.nan
MM_TO_M = 1e-3
#: Notification fields bigger than this (calibration data: thousands of pupil datums) are
#: replaced by a note of their size instead of being copied into the event's payload.
MAX_PAYLOAD_FIELD_BYTES = 16_384
_GAZE_TOPIC = re.compile(r"gaze\.(?:2d|3d)\.([01]{1,2})\.")
_PUPIL_TOPIC = re.compile(r"pupil\.([01])(?:\.(2d|3d))?$")
_EYES_OF_DIGITS = {"0": 1, "1": 2, "01": 3, "10": 3}
_NAN3 = (NAN, NAN, NAN)


#: Pupil's float-second timestamps to ns (kept under this name for the Pupil readers and tests).
timestamps_to_ns = seconds_to_ns


def _ext_hook(code: int, data: bytes) -> Any:
    if code == EXT_SERIALIZED_DICT:
        return msgpack.unpackb(data, ext_hook=_ext_hook, strict_map_key=False, use_list=False)
    return msgpack.ExtType(code, data)


def timestamps_path(data_path: Path) -> Path:
    """``<name>_timestamps.npy`` next to ``<name>.<ext>``."""
    return data_path.with_name(f"{data_path.stem}_timestamps.npy")


def load_timestamps(path: Path) -> FloatArray:
    """A ``*_timestamps.npy`` file: 1-D float seconds (never unpickled)."""
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise SourceFormatError(path, location="NPY header", found=str(exc), expected="a NumPy .npy array") from None
    if not isinstance(arr, np.ndarray) or arr.ndim != 1 or arr.dtype.kind not in "fiu":
        found = f"dtype {getattr(arr, 'dtype', '?')} shape {getattr(arr, 'shape', '?')}"
        raise SourceFormatError(path, location="NPY header", found=found, expected="a 1-D float64 array")
    return np.asarray(arr, dtype=np.float64)


@dataclass(frozen=True)
class Pldata(Generic[R]):
    """The good records of a ``.pldata`` file, in file order."""

    path: Path
    #: Record number (position in the file) of each kept record.
    record: IntArray
    #: Timestamp of each kept record, in seconds (from the timestamps file when present).
    t_s: FloatArray
    topics: tuple[str, ...]
    rows: tuple[R, ...]
    #: Records in the file (good and bad), and whether ``*_timestamps.npy`` was used.
    total: int
    timestamps_file: bool

    @property
    def t_ns(self) -> IntArray:
        return timestamps_to_ns(self.t_s)


def read_pldata(path: Path, extract: Callable[[str, dict[str, Any]], R], problems: Problems) -> Pldata[R]:
    """Read every record and hand each datum to ``extract`` (its result is kept).

    A record that is not ``[topic, payload]``, whose payload is not a map with a numeric
    ``timestamp``, or for which ``extract`` raises ``KeyError``/``TypeError``/``ValueError``
    is bad. A file cut mid-record (or unparseable bytes) ends the reading there.
    """
    keep_rec: list[int] = []
    keep_t: list[float] = []
    topics: list[str] = []
    rows: list[R] = []
    n = 0
    cut = False
    size = path.stat().st_size
    with open(path, "rb") as fh:
        unpacker = msgpack.Unpacker(fh, use_list=False, strict_map_key=False, ext_hook=_ext_hook, read_size=_READ_CHUNK)
        while True:
            offset = unpacker.tell()
            try:
                rec = unpacker.unpack()
            except msgpack.OutOfData:
                if offset < size:
                    cut = True
                    problems.bad(
                        f"record {n} (byte {offset})",
                        found=f"{size - offset} bytes of an incomplete record (file truncated)",
                        expected="a complete msgpack record",
                    )
                break
            except (ValueError, msgpack.UnpackException) as exc:
                cut = True
                problems.bad(f"record {n} (byte {offset})", found=f"undecodable msgpack ({exc})", expected="a record")
                break
            datum = _datum(rec, n, problems)
            if datum is not None:
                try:
                    row = extract(rec[0], datum)
                except (KeyError, TypeError, ValueError, IndexError) as exc:
                    problems.bad(f"record {n}", found=f"{type(exc).__name__}: {exc}", expected="a valid datum")
                else:
                    keep_rec.append(n)
                    keep_t.append(float(datum["timestamp"]))
                    topics.append(rec[0])
                    rows.append(row)
            n += 1
    record = np.asarray(keep_rec, dtype=np.int64)
    t_s = np.asarray(keep_t, dtype=np.float64)
    ts_path = timestamps_path(path)
    has_ts = ts_path.is_file()
    if has_ts:
        t_s = _apply_timestamps(ts_path, record, t_s, n=n, cut=cut, problems=problems)
    good = np.isfinite(t_s)
    for i in np.flatnonzero(~good).tolist():
        problems.bad(f"record {int(record[i])}", found=f"timestamp {t_s[i]}", expected="a finite time")
    if not good.all():
        record, t_s = record[good], t_s[good]
        topics = [t for t, g in zip(topics, good.tolist(), strict=True) if g]
        rows = [r for r, g in zip(rows, good.tolist(), strict=True) if g]
    return Pldata(path, record, t_s, tuple(topics), tuple(rows), n, has_ts)


def _datum(rec: Any, n: int, problems: Problems) -> dict[str, Any] | None:
    where = f"record {n}"
    if not isinstance(rec, tuple) or len(rec) != 2 or not isinstance(rec[0], str):
        problems.bad(where, found=_describe(rec), expected="a 2-element [topic, payload] array")
        return None
    payload = rec[1]
    if isinstance(payload, bytes):
        try:
            datum = msgpack.unpackb(payload, ext_hook=_ext_hook, strict_map_key=False, use_list=False)
        except (ValueError, msgpack.UnpackException) as exc:
            problems.bad(where, found=f"undecodable payload ({exc})", expected="a msgpack-packed datum")
            return None
    else:
        datum = payload  # some third-party writers pack the datum only once
    if not isinstance(datum, dict):
        problems.bad(where, found=f"payload {_describe(datum)}", expected="a datum map")
        return None
    ts = datum.get("timestamp")
    if isinstance(ts, bool) or not isinstance(ts, int | float) or not math.isfinite(ts):
        problems.bad(where, found=f"timestamp {ts!r}", expected="a finite number (Pupil time, s)")
        return None
    return datum


def _describe(value: Any) -> str:
    if isinstance(value, tuple | list):
        return f"{type(value).__name__} of {len(value)} items"
    return type(value).__name__


def _apply_timestamps(
    ts_path: Path, record: IntArray, t_s: FloatArray, *, n: int, cut: bool, problems: Problems
) -> FloatArray:
    stamps = load_timestamps(ts_path)
    # A cut-off file was reported already; its timestamps file naturally has more entries.
    if len(stamps) != n and not (cut and len(stamps) > n):
        problems.bad(
            "record count",
            found=f"{n} records",
            expected=f"{len(stamps)} (the entries of {ts_path.name})",
        )
    # Truncation keeps the first records, so the first entries still belong to them.
    inside = record < len(stamps)
    out = t_s.copy()
    out[inside] = stamps[record[inside]]
    return out


# -- datums → rows (the extract functions of read_pldata) ---------------------------------------------------
def _num(v: Any) -> float:
    return NAN if v is None else float(v)


def _vec3(v: Any, scale: float = 1.0) -> tuple[float, float, float]:
    if v is None:
        return _NAN3
    x, y, z = v
    return (float(x) * scale, float(y) * scale, float(z) * scale)


def _per_eye(v: Any, eye: int) -> Any:
    if not isinstance(v, dict):
        return None
    return v.get(str(eye), v.get(eye))  # very old recordings use int keys


def _gaze_eyes(topic: str, d: dict[str, Any]) -> int:
    m = _GAZE_TOPIC.match(str(d.get("topic", topic)))
    if m is not None:
        return _EYES_OF_DIGITS.get(m.group(1), 0)
    mask = 0
    for b in d.get("base_data") or ():
        if isinstance(b, dict) and b.get("id") in (0, 1):
            mask |= 1 << int(b["id"])
    return mask


def gaze_row(topic: str, d: dict[str, Any]) -> tuple[float, ...]:
    """The gaze columns in record order after the two times (``eyes`` last, as a float)."""
    eyes = _gaze_eyes(topic, d)
    nx, ny = d["norm_pos"]
    centres = [_NAN3, _NAN3]
    normals = [_NAN3, _NAN3]
    if "eye_centers_3d" in d or "gaze_normals_3d" in d:
        for e in (0, 1):
            centres[e] = _vec3(_per_eye(d.get("eye_centers_3d"), e), MM_TO_M)
            normals[e] = _vec3(_per_eye(d.get("gaze_normals_3d"), e))
    elif eyes in (1, 2):
        e = eyes - 1
        centres[e] = _vec3(d.get("eye_center_3d"), MM_TO_M)
        normals[e] = _vec3(d.get("gaze_normal_3d"))
    point = _vec3(d.get("gaze_point_3d"), MM_TO_M)
    return (
        _num(d.get("confidence")),
        float(nx),
        float(ny),
        *point,
        *centres[0],
        *normals[0],
        *centres[1],
        *normals[1],
        float(eyes),
    )


def pupil_row(topic: str, d: dict[str, Any]) -> tuple[float, ...]:
    """(eye, is_3d, then the :class:`~gazelog.formats.records.PupilRecord` columns after ``eye_id``)."""
    inner = str(d.get("topic", topic))
    m = _PUPIL_TOPIC.match(inner)
    eye = d.get("id", int(m.group(1)) if m else None)
    if eye not in (0, 1):
        raise ValueError(f"eye id {eye!r} (topic {inner!r}), expected 0 or 1")
    if m is not None and m.group(2):
        is_3d = m.group(2) == "3d"
    else:
        method = d.get("method")
        is_3d = "3d" in method if isinstance(method, str) else "diameter_3d" in d
    nx, ny = d["norm_pos"]
    circle = d.get("circle_3d")
    normal = _vec3(circle.get("normal")) if isinstance(circle, dict) else _NAN3
    return (
        float(eye),
        1.0 if is_3d else 0.0,
        _num(d.get("confidence")),
        float(nx),
        float(ny),
        _num(d.get("diameter")),
        _num(d.get("diameter_3d")),
        _num(d.get("model_confidence")),
        _num(d.get("theta")),
        _num(d.get("phi")),
        *normal,
    )


def _duration_ns(d: dict[str, Any]) -> int:
    v = d.get("duration")
    if v is None:
        return 0
    s = float(v)
    if not math.isfinite(s) or s < 0:
        raise ValueError(f"duration {v!r}, expected a finite number of seconds >= 0")
    return round(s * NS_PER_S)


def annotation_row(topic: str, d: dict[str, Any]) -> tuple[int, str, str]:
    """(duration_ns, label, payload_json) of an annotation."""
    extra = {k: v for k, v in d.items() if k not in ("topic", "label", "timestamp", "duration")}
    return _duration_ns(d), str(d.get("label", "")), _payload_json(extra)


def notify_row(topic: str, d: dict[str, Any]) -> tuple[int, str, str]:
    """(0, subject, payload_json) of a notification."""
    subject = d.get("subject", topic.removeprefix("notify."))
    extra = {k: v for k, v in d.items() if k not in ("topic", "subject", "timestamp")}
    return 0, str(subject), _payload_json(extra)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, bytes):
        return f"<{len(v)} bytes>"
    if v is None or isinstance(v, str | int | float | bool):
        return v
    return repr(v)


def _payload_json(extra: dict[str, Any]) -> str:
    out: dict[str, Any] = {}
    for k, v in extra.items():
        text = json.dumps(_jsonable(v), ensure_ascii=False)
        out[str(k)] = v if len(text) <= MAX_PAYLOAD_FIELD_BYTES else f"<omitted: {len(text)} bytes of JSON>"
    return json.dumps(_jsonable(out), ensure_ascii=False, sort_keys=True)


# -- clock segments ------------------------------------------------------------------------------------
def local_segments(t_ns: IntArray, series: IntArray | None = None) -> IntArray:
    """Per sample, the number of clock resets seen before it in its series (arrival order).

    ``series`` splits a file into independently ordered runs (Player's offline pupil file is
    grouped block by block per topic); ``None`` means one series.
    """
    out = np.zeros(len(t_ns), dtype=np.int64)
    groups = [np.arange(len(t_ns))] if series is None else [np.flatnonzero(series == s) for s in np.unique(series)]
    for idx in groups:
        if len(idx) > 1:
            resets = np.diff(t_ns[idx]) < -RESET_NS
            out[idx[1:]] = np.cumsum(resets)
    return out


def segment_ranges(t_ns: IntArray, segment: IntArray) -> list[tuple[int, int]]:
    """(first, last) time of each segment 0 … max."""
    k = int(segment.max()) + 1 if len(segment) else 0
    return [(int(t_ns[segment == s].min()), int(t_ns[segment == s].max())) for s in range(k)]


def map_segments(
    t_ns: IntArray,
    series: IntArray | None,
    authority: Sequence[tuple[int, int]],
    *,
    path: Path,
    record: IntArray,
    authority_name: str,
) -> IntArray:
    """Each sample's segment of the authority clock (e.g. the world timestamps).

    Every series' own segments are mapped, in order, to authority segments in increasing
    order, each to the one whose time range is nearest its median time.
    """
    local = local_segments(t_ns, series)
    out = np.zeros(len(t_ns), dtype=np.int64)
    if len(authority) <= 1 and not local.any():
        return out
    keys = np.zeros(len(t_ns), dtype=np.int64) if series is None else series
    for s in np.unique(keys):
        in_series = keys == s
        n_local = int(local[in_series].max()) + 1
        if n_local > len(authority):
            first = int(np.flatnonzero(in_series & (local == len(authority)))[0])
            raise SourceFormatError(
                path,
                location=f"record {int(record[first])}",
                found=f"a clock reset (Pupil time jumps back to {t_ns[first] / NS_PER_S:.6f} s)",
                expected=f"at most {len(authority) - 1} reset(s), as in {authority_name}",
            )
        prev = -1
        for j in range(n_local):
            mask = in_series & (local == j)
            median = int(np.median(t_ns[mask]))
            hi_cap = len(authority) - (n_local - j)
            choices = range(prev + 1, hi_cap + 1)
            best = min(choices, key=lambda a: _distance(median, authority[a]))
            out[mask] = best
            prev = best
    return out


def _distance(t: int, rng: tuple[int, int]) -> int:
    lo, hi = rng
    return max(lo - t, 0, t - hi)


# -- world timestamps -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WorldFrames:
    """The usable frames of a world video: time, index in the file and clock segment of each."""

    video: Path
    timestamps: Path
    t_ns: IntArray
    frame_index: IntArray
    segment: IntArray


def read_world_timestamps(path: Path, problems: Problems, video: Path) -> WorldFrames:
    """``world_timestamps.npy``: a jump back of more than 1 s is a clock reset (new segment); a
    repeated time or a smaller step back is a bad frame (an error, or dropped when lenient)."""
    t_s = load_timestamps(path)
    finite = np.isfinite(t_s)
    for i in np.flatnonzero(~finite).tolist():
        problems.bad(f"index {i}", found=f"timestamp {t_s[i]}", expected="a finite time")
    t_all = timestamps_to_ns(np.where(finite, t_s, 0.0))
    keep = np.zeros(len(t_s), dtype=bool)
    segment = np.zeros(len(t_s), dtype=np.int64)
    seg = 0
    last: int | None = None
    # One pass with the running last-kept time: each frame is judged against what was kept.
    for i, (ok, t) in enumerate(zip(finite.tolist(), t_all.tolist(), strict=True)):
        if not ok:
            continue
        if last is not None and t <= last:
            if t < last - RESET_NS:
                seg += 1
            else:
                what = "the same timestamp" if t == last else f"a step back of {(last - t) / 1e6:.3f} ms"
                problems.bad(
                    f"index {i}",
                    found=f"{what} ({float(t_s[i])!r} s after {last / NS_PER_S:.9f} s)",
                    expected="strictly increasing world frame times",
                )
                continue
        keep[i] = True
        segment[i] = seg
        last = t
    idx = np.flatnonzero(keep).astype(np.int64)
    return WorldFrames(video, path, t_all[idx], idx, segment[idx])

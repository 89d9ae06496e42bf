"""Pupil recording meta files: ``info.player.json``, the old ``info.csv``, ``user_info.csv``, intrinsics.

``info.player.json`` (meta 2.0–2.3) holds the recording's Pupil-time and system-time start, the
one anchor of Pupil time to Unix time. Recordings older than Capture 1.16 have ``info.csv``
(``key,value`` rows) instead. ``*.intrinsics`` are msgpack dicts keyed by resolution.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path
from typing import Any

import msgpack

from gazelog.converters.source import ClockAnchor
from gazelog.errors import SourceFormatError, UnsupportedFormatError
from gazelog.formats.mcap_io import CameraIntrinsics

INFO_JSON = "info.player.json"
INFO_CSV = "info.csv"
USER_INFO_CSV = "user_info.csv"
#: ``info.player.json`` major version this reader knows (2.0 … 2.3 have the same keys).
SUPPORTED_META_MAJOR = 2
#: The system clock at record start is read once, from an NTP-disciplined (at best) PC clock.
ANCHOR_UNCERTAINTY_NS = 5_000_000
ANCHOR_SOURCE = "Pupil start_time_system_s"
_DISTORTION_MODELS = {"radial": "plumb_bob", "fisheye": "equidistant"}
_NS_PER_S = Decimal(1_000_000_000)


@dataclass(frozen=True)
class RecordingInfo:
    """The facts of a recording's meta file (``None`` where the file lacks or garbles a time)."""

    folder: Path
    start_time_system_s: float | None
    start_time_synced_s: float | None
    duration_s: float | None
    software: str
    software_version: str
    meta_version: str
    recording_name: str
    uuid: str | None
    #: The other keys, as text (``system_info``, ``min_player_version``, ``meta_file``, …).
    extra: dict[str, str]


def seconds_to_ns_exact(seconds: float) -> int:
    """Float seconds to int ns via the float's shortest decimal text (what Pupil wrote).

    Plain ``round(s * 1e9)`` is off by up to ~100 ns for Unix-epoch times; the decimal text
    of the float is exactly the number in the JSON file.
    """
    return int((Decimal(repr(float(seconds))) * _NS_PER_S).to_integral_value())


def read_recording_info(folder: Path) -> RecordingInfo:
    """Read ``info.player.json``, else ``info.csv``; raise if neither is usable."""
    folder = Path(folder)
    if (folder / INFO_JSON).is_file():
        return _read_info_json(folder, folder / INFO_JSON)
    if (folder / INFO_CSV).is_file():
        return _read_info_csv(folder, folder / INFO_CSV)
    if (folder / "pupil_data").is_file():
        raise UnsupportedFormatError(
            folder / "pupil_data",
            found="a pre-1.8 Pupil recording (single pupil_data file)",
            supported="Pupil recordings of Capture ≥ 1.8 (open it once in Pupil Player to upgrade it)",
        )
    raise SourceFormatError(
        folder,
        location=INFO_JSON,
        found="no info.player.json or info.csv",
        expected="a Pupil Capture recording folder (…/<session>/000/)",
    )


def _read_text(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise SourceFormatError(
            path, location=f"byte {exc.start}", found="invalid UTF-8", expected="UTF-8 text"
        ) from None


def _read_info_json(folder: Path, path: Path) -> RecordingInfo:
    text = _read_text(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SourceFormatError(
            path, location=f"line {exc.lineno} column {exc.colno}", found=exc.msg, expected="valid JSON"
        ) from None
    if not isinstance(data, dict):
        raise SourceFormatError(path, location="top level", found=type(data).__name__, expected="a JSON object")
    version = data.get("meta_version")
    if not isinstance(version, str):
        raise SourceFormatError(path, location="key 'meta_version'", found=repr(version), expected='a string "2.x"')
    m = re.fullmatch(r"(\d+)\.(\d+)", version.strip())
    if m is None:
        raise SourceFormatError(path, location="key 'meta_version'", found=repr(version), expected='"<major>.<minor>"')
    if int(m.group(1)) != SUPPORTED_META_MAJOR:
        raise UnsupportedFormatError(
            path, found=f"info.player.json meta_version {version}", supported="meta_version 2.0 to 2.3"
        )

    def number(key: str) -> float | None:
        v = data.get(key)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise SourceFormatError(path, location=f"key {key!r}", found=repr(v), expected="a finite number (seconds)")
        return float(v)

    def text_key(key: str) -> str | None:
        v = data.get(key)
        if v is None:
            return None
        if not isinstance(v, str):
            raise SourceFormatError(path, location=f"key {key!r}", found=repr(v), expected="a string")
        return v

    known = {
        "meta_version",
        "start_time_system_s",
        "start_time_synced_s",
        "duration_s",
        "recording_software_name",
        "recording_software_version",
        "recording_name",
        "recording_uuid",
    }
    extra = {"meta_file": INFO_JSON}
    extra.update({k: v if isinstance(v, str) else json.dumps(v) for k, v in data.items() if k not in known})
    return RecordingInfo(
        folder=folder,
        start_time_system_s=number("start_time_system_s"),
        start_time_synced_s=number("start_time_synced_s"),
        duration_s=number("duration_s"),
        software=text_key("recording_software_name") or "",
        software_version=text_key("recording_software_version") or "",
        meta_version=version,
        recording_name=text_key("recording_name") or "",
        uuid=text_key("recording_uuid"),
        extra=extra,
    )


def read_key_value_csv(path: Path) -> dict[str, str]:
    """A Pupil ``key,value`` file (``info.csv``, ``user_info.csv``); the header row is dropped."""
    text = _read_text(path)
    out: dict[str, str] = {}
    reader = csv.reader(io.StringIO(text, newline=""), escapechar="\\")
    try:
        for row in reader:
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != 2:
                raise SourceFormatError(
                    path, location=f"line {reader.line_num}", found=f"{len(row)} fields", expected="key,value"
                )
            key, value = row[0].strip(), row[1].strip()
            if not out and key == "key" and value == "value":
                continue
            out[key] = value
    except csv.Error as exc:
        raise SourceFormatError(path, location=f"line {reader.line_num}", found=str(exc), expected="CSV") from None
    return out


def read_user_info(folder: Path) -> dict[str, str]:
    """``user_info.csv`` as a dict (empty when the file is absent)."""
    path = Path(folder) / USER_INFO_CSV
    return read_key_value_csv(path) if path.is_file() else {}


def _csv_float(value: str | None) -> float | None:
    # Third-party recorders leave placeholders such as "TODO"; a missing time is not an error.
    if value is None:
        return None
    try:
        f = float(value)
    except ValueError:
        return None
    return f if math.isfinite(f) else None


def _hms_seconds(value: str | None) -> float | None:
    m = re.fullmatch(r"(\d+):(\d{2}):(\d{2}(?:\.\d*)?)", (value or "").strip())
    if m is None:
        return None
    return int(m.group(1)) * 3600 + int(m.group(2)) * 60 + float(m.group(3))


def _read_info_csv(folder: Path, path: Path) -> RecordingInfo:
    kv = read_key_value_csv(path)
    if not kv:
        raise SourceFormatError(path, location="line 1", found="no key,value rows", expected="Pupil info.csv rows")
    known = {
        "Start Time (System)",
        "Start Time (Synced)",
        "Duration Time",
        "Capture Software",
        "Capture Software Version",
        "Data Format Version",
        "Recording Name",
        "Recording UUID",
    }
    extra = {"meta_file": INFO_CSV}
    extra.update({k: v for k, v in kv.items() if k not in known})
    return RecordingInfo(
        folder=folder,
        start_time_system_s=_csv_float(kv.get("Start Time (System)")),
        start_time_synced_s=_csv_float(kv.get("Start Time (Synced)")),
        duration_s=_hms_seconds(kv.get("Duration Time")),
        software=kv.get("Capture Software", "Pupil Capture"),
        software_version=kv.get("Capture Software Version", ""),
        meta_version=kv.get("Data Format Version", ""),
        recording_name=kv.get("Recording Name", ""),
        uuid=kv.get("Recording UUID") or None,
        extra=extra,
    )


def recording_anchor(info: RecordingInfo, clock: str) -> ClockAnchor | None:
    """Pupil time ``start_time_synced_s`` ↔ Unix ``start_time_system_s``; ``None`` if either is absent."""
    if info.start_time_system_s is None or info.start_time_synced_s is None:
        return None
    return ClockAnchor(
        clock=clock,
        device_ns=seconds_to_ns_exact(info.start_time_synced_s),
        unix_ns=seconds_to_ns_exact(info.start_time_system_s),
        uncertainty_ns=ANCHOR_UNCERTAINTY_NS,
        source=ANCHOR_SOURCE,
    )


def read_intrinsics(path: Path, resolution: tuple[int, int] | None = None) -> CameraIntrinsics | None:
    """The camera model in a ``*.intrinsics`` file for ``resolution``.

    ``None`` when the file is absent, has no entry for ``resolution``, or (with
    ``resolution=None``) has several entries to choose from.
    """
    path = Path(path)
    if not path.is_file():
        return None
    raw = path.read_bytes()
    if raw[:1] == b"\x80":
        raise UnsupportedFormatError(path, found="a pickled intrinsics file (Pupil < 1.8)", supported="msgpack")
    try:
        data = msgpack.unpackb(raw, strict_map_key=False)
    except (ValueError, msgpack.UnpackException) as exc:
        raise SourceFormatError(
            path, location="byte 0", found=f"undecodable msgpack ({exc})", expected="a msgpack map"
        ) from None
    if not isinstance(data, dict):
        raise SourceFormatError(path, location="top level", found=type(data).__name__, expected="a msgpack map")
    version = data.get("version")
    if version != 1:
        raise UnsupportedFormatError(path, found=f"intrinsics version {version!r}", supported="version 1")
    entries = {k: v for k, v in data.items() if k != "version"}
    if resolution is not None:
        key = f"({int(resolution[0])}, {int(resolution[1])})"
        entry = entries.get(key)
    elif len(entries) == 1:
        key, entry = next(iter(entries.items()))
    else:
        return None
    if entry is None:
        return None
    return _intrinsics_entry(path, str(key), entry)


def _intrinsics_entry(path: Path, key: str, entry: Any) -> CameraIntrinsics:
    where = f"entry {key!r}"
    if not isinstance(entry, dict):
        raise SourceFormatError(path, location=where, found=type(entry).__name__, expected="a map")
    size = re.fullmatch(r"\((\d+), (\d+)\)", key)
    if size is None:
        raise SourceFormatError(path, location=where, found=key, expected="a key '(width, height)'")
    cam_type = entry.get("cam_type", "radial")
    model = _DISTORTION_MODELS.get(str(cam_type))
    if model is None:
        raise UnsupportedFormatError(path, found=f"cam_type {cam_type!r}", supported="'radial' and 'fisheye'")
    try:
        rows = [[float(v) for v in row] for row in entry["camera_matrix"]]
        dist = tuple(float(v) for row in entry.get("dist_coefs", ()) for v in _flat(row))
    except (KeyError, TypeError, ValueError) as exc:
        raise SourceFormatError(
            path, location=where, found=repr(exc), expected="camera_matrix 3x3, dist_coefs"
        ) from None
    if len(rows) != 3 or any(len(row) != 3 for row in rows):
        raise SourceFormatError(path, location=f"{where} camera_matrix", found=rows, expected="a 3x3 matrix")
    k = tuple((row[0], row[1], row[2]) for row in rows)
    if model == "plumb_bob" and len(dist) == 8:
        model = "rational_polynomial"
    return CameraIntrinsics(int(size.group(1)), int(size.group(2)), k, dist, model)


def _flat(row: Any) -> list[Any]:
    return list(row) if isinstance(row, list | tuple) else [row]


def intrinsics_json(intr: CameraIntrinsics) -> bytes:
    """The intrinsics as a small JSON document (for the dataset's attachment)."""
    doc = {
        "width_px": intr.width_px,
        "height_px": intr.height_px,
        "camera_matrix": [list(r) for r in intr.camera_matrix],
        "distortion": list(intr.distortion),
        "distortion_model": intr.distortion_model,
    }
    return json.dumps(doc, indent=2).encode("utf-8")

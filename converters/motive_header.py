"""The header of an OptiTrack Motive CSV export (format 1.21–1.25): row-1 facts, label rows, column blocks.

Rows are found by their labels, never by position: row 1 is ``key,value`` pairs; the label rows
are ``Type``/``Name``/``ID`` (and ``Parent`` in 1.25), with an empty label column on 1.21
(``,,Rigid Body``), where the rows come in that order; the one unlabelled row before the axis
row holds ``Rotation``/``Position``/quality names, and the axis row starts with ``Frame``.
Columns are grouped into blocks by (Type, Name, ID). See ``shared/reference/source-formats.md`` §3.
"""

from __future__ import annotations

import csv
import math
import mmap
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta, tzinfo
from pathlib import Path

from gazelog.errors import SourceFormatError, UnsupportedFormatError
from gazelog.timebase import time_zone as zone_of

__all__ = [
    "ROTATION_ORDERS",
    "SUPPORTED",
    "Block",
    "Buffer",
    "Column",
    "MotiveHeader",
    "local_to_unix_ns",
    "parse_capture_start",
    "read_header",
]

SUPPORTED_VERSIONS = ("1.21", "1.22", "1.23", "1.24", "1.25")
SUPPORTED = "Motive CSV format 1.2x (1.21–1.25)"
#: Euler orders Motive exports (``Rotation Type``); anything else but ``Quaternion`` is rejected.
ROTATION_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
UNITS_TO_M = {"meters": 1.0, "centimeters": 0.01, "millimeters": 0.001}
#: Lines searched for the axis row; real headers have 7 (8 with ``Parent``).
MAX_HEADER_LINES = 64
LABELS = ("type", "name", "id", "parent")
#: The file's bytes: read, or mapped (``mmap`` slices and searches like ``bytes``).
Buffer = bytes | mmap.mmap

# Windows-locale AM/PM designators, compared case-folded with spaces and dots removed
# (so ``a. m.``, ``A.M.`` and ``am`` are one entry).
_AM = frozenset({"am", "上午", "午前", "오전", "de", "vorm", "ص", "πμ", "sa", "öö", "fm", "ap", "dop", "قظ", "ก่อนเที่ยง"})
_PM = frozenset(
    {"pm", "下午", "午後", "오후", "du", "nachm", "م", "μμ", "ch", "ös", "em", "ip", "odp", "بظ", "หลังเที่ยง"}
)
_START = re.compile(
    r"^\s*(\d{4})-(\d{1,2})-(\d{1,2})[ T]+(\d{1,2})[.:](\d{1,2})[.:](\d{1,2})(?:[.,](\d{1,6}))?\s*(.*?)\s*$"
)
#: Legacy code pages tried when a header is not UTF-8 (Motive on zh/ja/ko/ar/western Windows).
_LEGACY_ENCODINGS = ("gbk", "cp932", "cp949", "cp1256", "cp1252")


@dataclass(frozen=True)
class Column:
    """One data column and its labels."""

    index: int
    type: str
    name: str
    asset_id: str
    parent: str
    kind: str
    axis: str

    @property
    def label(self) -> str:
        return " ".join(p for p in (self.name, self.kind, self.axis) if p) or f"column {self.index + 1}"


@dataclass(frozen=True)
class Block:
    """The columns of one asset (same Type, Name and ID), in file order."""

    type: str
    name: str
    asset_id: str
    parent: str
    columns: tuple[Column, ...]

    def find(self, kinds: Sequence[str], axis: str) -> Column | None:
        """The first column whose kind (row 6) is one of ``kinds`` (case-insensitive) with this axis."""
        want = {k.casefold() for k in kinds}
        for c in self.columns:
            if c.kind.casefold() in want and c.axis.casefold() == axis.casefold():
                return c
        return None


@dataclass(frozen=True)
class MotiveHeader:
    """What the header rows say; ``data_offset`` is the byte where the data rows start."""

    info: Mapping[str, str]
    format_version: str
    export_rate_hz: float
    capture_rate_hz: float | None
    rotation_type: str
    length_units: str
    unit_to_m: float
    coordinate_space: str
    take_name: str
    capture_start_text: str | None
    capture_start_frame: int | None
    total_frames: int | None
    total_exported_frames: int | None
    n_fields: int
    time_column: int
    time_label: str
    axis_line: int
    data_offset: int
    blocks: tuple[Block, ...]
    labels: tuple[str, ...]
    warnings: tuple[str, ...]

    @property
    def is_quaternion(self) -> bool:
        return self.rotation_type == "Quaternion"


def _next_line(buf: Buffer, pos: int) -> tuple[bytes, int]:
    """The line at ``pos`` without its terminator (CRLF, LF or CR) and where the next one starts."""
    n = buf.find(b"\n", pos)
    r = buf.find(b"\r", pos, n if n >= 0 else len(buf))
    if r >= 0:
        return buf[pos:r], r + (2 if buf[r + 1 : r + 2] == b"\n" else 1)
    if n >= 0:
        return buf[pos:n], n + 1
    return buf[pos:], len(buf)


def _designator_key(text: str) -> str | None:
    """The normalised AM/PM designator of a ``Capture Start Time`` value (``""`` when none)."""
    m = _START.match(text)
    return None if m is None else re.sub(r"[\s.]", "", m.group(8)).casefold()


def _decode(lines: Sequence[bytes]) -> list[str]:
    """Header lines as text: UTF-8 (BOM dropped), else the legacy code page that makes the designator known."""
    joined = b"\n".join(lines)
    if joined.startswith(b"\xef\xbb\xbf"):
        joined = joined[3:]
    try:
        return joined.decode("utf-8").split("\n")
    except UnicodeDecodeError:
        pass
    for enc in _LEGACY_ENCODINGS:
        try:
            text = joined.decode(enc).split("\n")
        except UnicodeDecodeError:
            continue
        cells = _cells(text[0])
        start = next((cells[i + 1] for i in range(len(cells) - 1) if cells[i] == "Capture Start Time"), "")
        if _designator_key(start) in _AM | _PM:
            return text
    return joined.decode("cp1252", errors="replace").split("\n")


def _cells(text: str) -> list[str]:
    return next(csv.reader([text]), [])


def _number(path: Path, info: Mapping[str, str], key: str, *, integer: bool = False) -> float | None:
    raw = info.get(key)
    if raw is None or not raw.strip():
        return None
    try:
        value = float(raw)
    except ValueError:
        value = float("nan")
    ok = math.isfinite(value) and (not integer or value.is_integer())
    if not ok:
        expected = "an integer" if integer else "a number"
        raise SourceFormatError(path, location=f"line 1, field {key!r}", found=repr(raw), expected=expected)
    return value


def _reject_first_line(path: Path, text: str) -> None:
    """Raise the most helpful error for a first line that is not ``Format Version,…``."""
    first = _cells(text)[0].strip().casefold() if text.strip() else ""
    if first in ("comment", "info"):
        raise UnsupportedFormatError(path, found="Motive CSV format 1.1 (legacy row format)", supported=SUPPORTED)
    for sep, name in ((";", "semicolons"), ("\t", "tabs")):
        if sep in text and "format version" in text.casefold():
            raise SourceFormatError(
                path,
                location="line 1",
                found=f"fields separated by {name}",
                expected="comma-separated fields (a Motive CSV export: 'Format Version,1.23,…')",
            )
    if first == "frame":
        raise SourceFormatError(
            path,
            location="line 1",
            found="data columns without the header rows",
            expected="'Format Version,…' (export with Motive's 'Header information' option on)",
        )
    raise SourceFormatError(
        path,
        location="line 1",
        found=repr(text[:60]) if text else "an empty file",
        expected="'Format Version,<version>,…' (an OptiTrack Motive CSV export)",
    )


def _row1(path: Path, text: str) -> dict[str, str]:
    cells = _cells(text)
    if not cells or cells[0].strip() != "Format Version":
        _reject_first_line(path, text)
    info: dict[str, str] = {}
    for i in range(0, len(cells), 2):
        key = cells[i].strip()
        if key:
            info.setdefault(key, cells[i + 1].strip() if i + 1 < len(cells) else "")
    return info


def _rotation_type(path: Path, raw: str | None, warnings: list[str]) -> str:
    if raw is None:
        warnings.append("no 'Rotation Type' in the header: read as Quaternion")
        return "Quaternion"
    if raw.casefold() == "quaternion":
        return "Quaternion"
    if raw.upper() in ROTATION_ORDERS:
        return raw.upper()
    raise SourceFormatError(
        path,
        location="line 1, field 'Rotation Type'",
        found=repr(raw),
        expected=f"Quaternion or an Euler order ({', '.join(ROTATION_ORDERS)})",
    )


def _units(path: Path, raw: str | None, warnings: list[str]) -> tuple[str, float]:
    if raw is None:
        warnings.append("no 'Length Units' in the header: read as Meters")
        return "Meters", 1.0
    key = raw.casefold().rstrip("s") + "s"
    if key not in UNITS_TO_M:
        raise SourceFormatError(
            path,
            location="line 1, field 'Length Units'",
            found=repr(raw),
            expected="Meters, Centimeters or Millimeters",
        )
    return raw, UNITS_TO_M[key]


def _label_rows(path: Path, rows: Sequence[tuple[int, list[str]]], axis_line: int) -> dict[str, list[str]]:
    """Map ``type``/``name``/``id``/``parent``/``kind`` to their rows (1.21 rows are unlabelled, in order)."""
    named: dict[str, list[str]] = {}
    plain: list[tuple[int, list[str]]] = []
    for line_no, cells in rows:
        label = next((c.strip().casefold() for c in cells[:2] if c.strip()), "")
        if label in LABELS:
            if label in named:
                raise SourceFormatError(
                    path, location=f"line {line_no}", found=f"a second {label!r} row", expected="one row per label"
                )
            named[label] = cells
        else:
            plain.append((line_no, cells))
    if not named and len(plain) == 4:  # format 1.21: Type, Name, ID, then the kind row, all unlabelled
        named = {k: cells for k, (_, cells) in zip(("type", "name", "id"), plain[:3], strict=True)}
        plain = plain[3:]
    missing = [k for k in ("type", "name") if k not in named]
    if missing or len(plain) != 1:
        found = (
            f"no {' or '.join(repr(m.title()) for m in missing)} row" if missing else f"{len(plain)} unlabelled rows"
        )
        raise SourceFormatError(
            path,
            location=f"lines 2-{axis_line - 1}",
            found=found,
            expected="the label rows ',Type,…', ',Name,…', ',ID,…' and the ',,Rotation/Position,…' row",
        )
    named["kind"] = plain[0][1]
    return named


def _blocks(labels: Mapping[str, list[str]], axis: list[str], first: int) -> tuple[Block, ...]:
    def cell(key: str, j: int) -> str:
        row = labels.get(key, [])
        return row[j].strip() if j < len(row) else ""

    groups: dict[tuple[str, str, str], list[Column]] = {}
    for j in range(first, len(axis)):
        col = Column(j, cell("type", j), cell("name", j), cell("id", j), cell("parent", j), cell("kind", j), axis[j])
        if col.type or col.name:
            groups.setdefault((col.type, col.name, col.asset_id), []).append(col)
    return tuple(Block(t, n, i, cols[0].parent, tuple(cols)) for (t, n, i), cols in groups.items())


def read_header(path: Path, buf: Buffer) -> MotiveHeader:
    """Parse the header rows at the start of ``buf`` (the file's bytes)."""
    pos = 0
    raw_lines: list[bytes] = []
    ends: list[int] = []
    while pos < len(buf) and len(raw_lines) < MAX_HEADER_LINES:
        line, pos = _next_line(buf, pos)
        raw_lines.append(line)
        ends.append(pos)
        if len(raw_lines) > 1 and line.lstrip(b'"')[:5] == b"Frame":
            break
    lines = _decode(raw_lines)
    info = _row1(path, lines[0] if lines else "")
    version = info.get("Format Version", "")
    if version not in SUPPORTED_VERSIONS:
        raise UnsupportedFormatError(path, found=f"Motive CSV format {version or '(empty)'}", supported=SUPPORTED)
    axis_idx = next((i for i in range(1, len(lines)) if _cells(lines[i])[:1] == ["Frame"]), None)
    if axis_idx is None:
        raise SourceFormatError(
            path,
            location=f"lines 2-{len(lines)}",
            found="no row starting with 'Frame'",
            expected="the axis row 'Frame,Time (Seconds),X,Y,…' after the Type/Name/ID rows",
        )
    axis_line = axis_idx + 1
    axis = [c.strip() for c in _cells(lines[axis_idx])]
    if len(axis) < 2 or not axis[1].startswith("Time") or axis[1].startswith("TimeCode"):
        raise SourceFormatError(
            path,
            location=f"line {axis_line}, column 2",
            found=repr(axis[1]) if len(axis) > 1 else "nothing",
            expected="'Time' or 'Time (Seconds)'",
        )
    first = 3 if len(axis) > 2 and axis[2] == "TimeCode" else 2
    rows = [(i + 1, _cells(lines[i])) for i in range(1, axis_idx) if lines[i].strip()]
    labels = _label_rows(path, rows, axis_line)

    warnings: list[str] = []
    rate = _number(path, info, "Export Frame Rate")
    capture_rate = _number(path, info, "Capture Frame Rate")
    if rate is None:
        rate = capture_rate
    if rate is None or rate <= 0:
        raise SourceFormatError(
            path,
            location="line 1, field 'Export Frame Rate'",
            found=repr(info.get("Export Frame Rate", "nothing")),
            expected="a positive frame rate in Hz",
        )
    rotation = _rotation_type(path, info.get("Rotation Type"), warnings)
    units, scale = _units(path, info.get("Length Units"), warnings)
    start_frame = _number(path, info, "Capture Start Frame", integer=True)
    total = _number(path, info, "Total Frames in Take", integer=True)
    exported = _number(path, info, "Total Exported Frames", integer=True)
    return MotiveHeader(
        info=info,
        format_version=version,
        export_rate_hz=rate,
        capture_rate_hz=capture_rate,
        rotation_type=rotation,
        length_units=units,
        unit_to_m=scale,
        coordinate_space=info.get("Coordinate Space", ""),
        take_name=info.get("Take Name", ""),
        capture_start_text=info.get("Capture Start Time") or None,
        capture_start_frame=None if start_frame is None else int(start_frame),
        total_frames=None if total is None else int(total),
        total_exported_frames=None if exported is None else int(exported),
        n_fields=len(axis),
        time_column=1,
        time_label=axis[1],
        axis_line=axis_line,
        data_offset=ends[axis_idx],
        blocks=_blocks(labels, axis, first),
        labels=tuple(axis),
        warnings=tuple(warnings),
    )


def parse_capture_start(path: Path, text: str) -> tuple[datetime, bool]:
    """``Capture Start Time`` as a naive local datetime, and whether it carried an AM/PM designator.

    Motive writes ``yyyy-MM-dd hh.mm.ss.fff tt`` with the Windows locale's designator (``PM``,
    ``下午``, ``DU.``, ``p. m.``, …); without a designator the clock is read as 24-hour.
    """
    m = _START.match(text)
    where = "line 1, field 'Capture Start Time'"
    if m is None:
        raise SourceFormatError(path, location=where, found=repr(text), expected="'YYYY-MM-DD hh.mm.ss.fff [AM/PM]'")
    year, month, day, hour, minute, second = (int(g) for g in m.groups()[:6])
    micro = int((m.group(7) or "0").ljust(6, "0"))
    designator = m.group(8)
    key = _designator_key(text) or ""
    if designator:
        if key not in _AM and key not in _PM:
            raise SourceFormatError(
                path,
                location=where,
                found=f"designator {designator!r} in {text!r}",
                expected="an AM/PM designator of a known Windows locale (AM/PM, 上午/下午, de./du., …) or none",
            )
        if not 1 <= hour <= 12:
            raise SourceFormatError(
                path, location=where, found=repr(text), expected="a 12-hour clock (01-12) with AM/PM"
            )
        hour = hour % 12 + (12 if key in _PM else 0)
    try:
        local = datetime(year, month, day, hour, minute, second, micro)
    except ValueError as exc:
        raise SourceFormatError(
            path, location=where, found=repr(text), expected=f"a valid date and time ({exc})"
        ) from None
    return local, bool(designator)


def local_to_unix_ns(local: datetime, time_zone: str | None) -> int:
    """Unix ns of a naive local time in ``time_zone`` (an IANA name; ``None`` = UTC), exactly to the µs."""
    tz: tzinfo = UTC if time_zone is None else zone_of(time_zone)
    delta = local.replace(tzinfo=tz).astimezone(UTC) - datetime(1970, 1, 1, tzinfo=UTC)
    return (delta // timedelta(microseconds=1)) * 1000

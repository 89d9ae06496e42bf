"""Pupil Player CSV files: line endings, header generations, typed columns, exact decimal times.

Player writes its CSVs with Python's ``csv`` module: CRLF rows, ``\\r\\r\\n`` for ``key,value``
files written on Windows, empty cells for ``None`` and ``str(float)`` numbers. Hand-edited
files add LF endings and leading blank lines; ``np.savetxt`` adds a ``# `` header prefix.
A file is read in one pyarrow pass; only when that pass finds anything wrong is it read again
line by line, so that every bad cell is reported (or, leniently, skipped) by line and column.
Times are parsed from their decimal text straight to integer nanoseconds. Also here: the small
files of an export (``export_info.csv``, ``world_timestamps.csv``/``.npy``).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from datetime import datetime
from decimal import ROUND_HALF_UP, Decimal, InvalidOperation
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pcsv

from gazelog.converters.pupil_pldata import timestamps_to_ns
from gazelog.converters.source import Problems
from gazelog.errors import SourceFormatError, UnsupportedFormatError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: How a column is read: float (empty → NaN), int, text (empty → ""), or a decimal count of
#: seconds (``s_ns``) or milliseconds (``ms_ns``) read exactly into integer nanoseconds.
ColumnKind = Literal["f8", "i8", "str", "s_ns", "ms_ns"]
_SCALE_DIGITS = {"s_ns": 9, "ms_ns": 6}
_DECIMAL = re.compile(r"^(?P<sign>[+-]?)(?P<int>\d+)(?:\.(?P<frac>\d*))?$")
_INT64_MAX = (1 << 63) - 1
_NS_PER_S = 1_000_000_000


class Col(NamedTuple):
    """A column to read: its name (after the generation's renames), how, and whether it must exist."""

    name: str
    kind: ColumnKind
    required: bool = True
    #: ``s_ns``/``ms_ns`` only: an empty cell reads as 0 instead of being a bad record.
    empty_is_zero: bool = False


class Generation(NamedTuple):
    """A header generation: the column that identifies it, and its names of the canonical columns."""

    name: str
    marker: str
    renames: Mapping[str, str]


@dataclass(frozen=True)
class CsvTable:
    """The rows of a CSV that passed, by canonical column name."""

    path: Path
    generation: str
    header: tuple[str, ...]
    #: The generation's renames (file name → canonical name).
    renames: Mapping[str, str]
    #: Line number (1-based) of each row.
    lines: IntArray
    #: Position of each row among all the file's data rows, skipped ones included (a frame index).
    rows: IntArray
    columns: Mapping[str, Any]
    #: Columns of the file that were not asked for (read as text when ``extra_text`` was set).
    extra: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.lines)

    def has(self, name: str) -> bool:
        return name in self.columns

    def floats(self, name: str) -> FloatArray:
        """A float column; all NaN when the file has no such column."""
        if name not in self.columns:
            return np.full(len(self), np.nan)
        out: FloatArray = self.columns[name]
        return out

    def ints(self, name: str) -> IntArray:
        out: IntArray = self.columns[name]
        return out

    def texts(self, name: str) -> list[str]:
        """A text column; all empty when the file has no such column."""
        if name not in self.columns:
            return [""] * len(self)
        out: list[str] = self.columns[name]
        return out

    def select(self, keep: BoolArray) -> CsvTable:
        """The rows where ``keep`` is true."""
        idx = np.flatnonzero(keep)
        cols = {k: [v[i] for i in idx] if isinstance(v, list) else v[idx] for k, v in self.columns.items()}
        return replace(self, lines=self.lines[idx], rows=self.rows[idx], columns=cols)

    def source_name(self, canonical: str) -> str:
        """The file's own name of a canonical column (for messages)."""
        return next((h for h in self.header if self.renames.get(h, h) == canonical), canonical)


# -- decimal text to integers -----------------------------------------------------------------------
def decimal_to_int(text: str, digits: int) -> int | None:
    """``round(value * 10**digits)`` (halves away from zero) of a decimal text; ``None`` if not a finite number."""
    s = text.strip()
    m = _DECIMAL.match(s)
    if m is not None:
        frac = (m.group("frac") or "").ljust(digits + 1, "0")
        magnitude = int(m.group("int")) * 10**digits + int(frac[:digits] or "0") + (frac[digits] >= "5")
        value = -magnitude if m.group("sign") == "-" else magnitude
    else:
        try:
            dec = Decimal(s)
        except InvalidOperation:
            return None
        if not dec.is_finite() or abs(dec) >= Decimal(10) ** (19 - digits):
            return None
        value = int((dec.scaleb(digits)).quantize(Decimal(1), rounding=ROUND_HALF_UP))
    return value if -_INT64_MAX <= value <= _INT64_MAX else None


def decimals_to_int(texts: pa.Array | pa.ChunkedArray, digits: int) -> tuple[IntArray, BoolArray]:
    """:func:`decimal_to_int` over a string array; the mask says which entries were valid numbers."""
    arr = texts.combine_chunks() if isinstance(texts, pa.ChunkedArray) else texts
    parts = pc.extract_regex(arr, _DECIMAL.pattern)
    matched = np.asarray(parts.is_valid().to_numpy(zero_copy_only=False), dtype=np.bool_)
    int_txt = pc.if_else(parts.is_valid(), parts.field("int"), "0")
    # Keeps the vectorised product inside int64; longer integer parts take the exact path below.
    short_txt = pc.less_equal(pc.utf8_length(int_txt), 18 - digits)
    short = np.asarray(short_txt.to_numpy(zero_copy_only=False), dtype=np.bool_)
    matched &= short
    int_txt = pc.if_else(pa.array(matched), int_txt, "0")
    frac_txt = pc.if_else(pa.array(matched), pc.fill_null(parts.field("frac"), ""), "")
    frac_txt = pc.utf8_slice_codeunits(pc.utf8_rpad(frac_txt, digits + 1, "0"), 0, digits + 1)
    whole = pc.cast(int_txt, pa.int64()).to_numpy().astype(np.int64)
    frac = pc.cast(frac_txt, pa.int64()).to_numpy().astype(np.int64)
    magnitude = whole * 10**digits + frac // 10 + (frac % 10 >= 5)
    negative = np.asarray(
        pc.fill_null(pc.equal(parts.field("sign"), "-"), False).to_numpy(zero_copy_only=False), dtype=np.bool_
    )
    values: IntArray = np.where(negative, -magnitude, magnitude).astype(np.int64)
    ok = matched.copy()
    present = np.asarray(arr.is_valid().to_numpy(zero_copy_only=False), dtype=np.bool_)
    for i in np.flatnonzero(present & ~matched).tolist():
        v = decimal_to_int(str(arr[i].as_py()), digits)
        if v is not None:
            values[i], ok[i] = v, True
    return values, ok


# -- reading a file -------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Text:
    """A CSV's bytes split at its header line; a line ends at ``\\n`` (``\\r`` before it belongs to the end)."""

    header: tuple[str, ...]
    header_line: int
    data: bytes
    #: Offset of the first byte after the header line.
    start: int

    @property
    def ends_with_newline(self) -> bool:
        return self.data.endswith((b"\n", b"\r"))

    def body(self) -> pa.Buffer:
        return pa.py_buffer(self.data)[self.start :]

    def raw_lines(self) -> list[bytes]:
        """The body's lines without their line ends."""
        lines = self.data[self.start :].split(b"\n")
        return [ln.rstrip(b"\r") for ln in lines]

    def body_lines(self, rows_read: int | None = None) -> IntArray:
        """Line number of each non-blank body line.

        ``rows_read`` is pyarrow's row count; pyarrow skips blank lines, so when it equals the
        number of line ends there are none and the line numbers need no scan of the bytes.
        """
        first = self.header_line + 1
        data, start = self.data, self.start
        n = data.count(b"\n", start) + (0 if self.ends_with_newline or start >= len(data) else 1)
        if rows_read == n:
            return np.arange(first, first + n, dtype=np.int64)
        buf = np.frombuffer(data, dtype=np.uint8)[start:]
        ends = np.flatnonzero(buf == ord("\n"))
        if len(ends) == 0 or ends[-1] != len(buf) - 1:
            ends = np.append(ends, len(buf))
        starts = np.concatenate([[0], ends[:-1] + 1])
        for _ in range(2):
            ends = ends - ((ends > starts) & (buf[np.maximum(ends - 1, 0)] == ord("\r")))
        out: IntArray = (np.flatnonzero(ends > starts) + first).astype(np.int64)
        return out


def _split_header(path: Path) -> _Text:
    data = path.read_bytes().removeprefix(b"\xef\xbb\xbf")
    pos, number = 0, 1
    while True:
        end = data.find(b"\n", pos)
        head = data[pos : len(data) if end < 0 else end].strip()
        if head or end < 0:
            break
        pos, number = end + 1, number + 1
    if not head:
        raise SourceFormatError(path, location=f"line {number}", found="an empty file", expected="a CSV header row")
    try:
        head_text = head.decode("utf-8")
    except UnicodeDecodeError:
        raise SourceFormatError(path, location=f"line {number}", found="invalid UTF-8", expected="UTF-8 text") from None
    # np.savetxt's header line (world_timestamps.csv) starts with "# ".
    head_text = head_text.lstrip("#").strip()
    header = tuple(c.strip() for c in next(csv.reader([head_text])))
    if len(header) == 1:
        for sep, name in ((";", "semicolon"), ("\t", "tab")):
            if sep in head_text:
                raise SourceFormatError(
                    path,
                    location=f"line {number} (header)",
                    found=f"{name}-separated columns {head_text[:80]!r}",
                    expected="comma-separated values (as Pupil Player writes them)",
                )
    return _Text(header, number, data, len(data) if end < 0 else end + 1)


def detect_generation(path: Path, header: Sequence[str], generations: Sequence[Generation], line: int) -> Generation:
    """The first generation whose marker column is in the header."""
    for gen in generations:
        if gen.marker in header:
            return gen
    markers = ", ".join(repr(g.marker) for g in generations)
    raise UnsupportedFormatError(
        path,
        found=f"a header on line {line} without any of the columns {markers}: {','.join(header)[:120]!r}",
        supported=f"{path.name} as written by Pupil Player 1.x to 3.x ({', '.join(g.name for g in generations)})",
    )


def read_player_csv(
    path: Path,
    cols: Sequence[Col],
    problems: Problems,
    *,
    generations: Sequence[Generation] = (),
    extra_text: bool = False,
) -> CsvTable:
    """Read the ``cols`` of one Player CSV; bad rows raise, or are skipped and counted (lenient)."""
    path = Path(path)
    text = _split_header(path)
    gen = (
        detect_generation(path, text.header, generations, text.header_line)
        if generations
        else Generation("player", "", {})
    )
    canonical = [gen.renames.get(h, h) for h in text.header]
    if len(set(canonical)) != len(canonical):
        dupes = sorted({c for c in canonical if canonical.count(c) > 1})
        raise SourceFormatError(
            path,
            location=f"line {text.header_line} (header)",
            found=f"repeated columns {dupes}",
            expected="unique names",
        )
    missing = [c.name for c in cols if c.required and c.name not in canonical]
    if missing:
        raise SourceFormatError(
            path,
            location=f"line {text.header_line} (header)",
            found=f"no column {', '.join(repr(m) for m in missing)} in {','.join(text.header)[:120]!r}",
            expected=f"the {gen.name} header of {path.name}",
        )
    wanted = {c.name: c for c in cols if c.name in canonical}
    extra = tuple(c for c in canonical if c not in wanted)
    if extra_text:
        wanted.update({c: Col(c, "str", required=False) for c in extra})
    columns, rows_read = _fast(text, canonical, wanted)
    all_lines = text.body_lines(rows_read)
    lines = all_lines
    if columns is None or rows_read != len(all_lines):
        columns, lines = _slow(text, canonical, wanted, problems)
    rows = np.searchsorted(all_lines, lines).astype(np.int64)
    return CsvTable(path, gen.name, text.header, dict(gen.renames), lines, rows, columns, extra)


def _fast(text: _Text, canonical: list[str], wanted: Mapping[str, Col]) -> tuple[dict[str, Any] | None, int | None]:
    types = {"f8": pa.float64(), "i8": pa.int64(), "str": pa.string(), "s_ns": pa.string(), "ms_ns": pa.string()}
    try:
        table = pcsv.read_csv(
            pa.BufferReader(text.body()),
            read_options=pcsv.ReadOptions(column_names=canonical),
            parse_options=pcsv.ParseOptions(delimiter=",", newlines_in_values=False, ignore_empty_lines=True),
            convert_options=pcsv.ConvertOptions(
                column_types={n: types[c.kind] for n, c in wanted.items()},
                include_columns=list(wanted),
                null_values=[""],
                strings_can_be_null=True,
                quoted_strings_can_be_null=False,
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        return None, None
    return _typed(table, wanted), table.num_rows


def _typed(table: pa.Table, wanted: Mapping[str, Col]) -> dict[str, Any] | None:
    out: dict[str, Any] = {}
    for name, col in wanted.items():
        arr = table.column(name)
        if col.kind == "f8":
            values = pc.fill_null(arr, np.nan).to_numpy().astype(np.float64)
            if np.isinf(values).any():
                return None
            out[name] = values
        elif col.kind == "i8":
            if arr.null_count:
                return None
            out[name] = arr.to_numpy().astype(np.int64)
        elif col.kind == "str":
            out[name] = pc.fill_null(arr, "").to_pylist()
        else:
            ints, ok = decimals_to_int(arr, _SCALE_DIGITS[col.kind])
            if col.empty_is_zero:
                nulls = np.asarray(arr.is_null().to_numpy(zero_copy_only=False), dtype=np.bool_)
                ints[nulls], ok[nulls] = 0, True
            if not ok.all():
                return None
            out[name] = ints
    return out


def _slow(
    text: _Text, canonical: list[str], wanted: Mapping[str, Col], problems: Problems
) -> tuple[dict[str, Any], IntArray]:
    ncols = len(canonical)
    index = {name: canonical.index(name) for name in wanted}
    values: dict[str, list[Any]] = {name: [] for name in wanted}
    kept: list[int] = []
    raw_lines = text.raw_lines()
    last = max((i for i, b in enumerate(raw_lines) if b.strip()), default=-1)
    for i, raw in enumerate(raw_lines):
        number = text.header_line + 1 + i
        if not raw.strip():
            continue
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError:
            problems.bad(f"line {number}", found="invalid UTF-8", expected="UTF-8 text")
            continue
        fields = next(csv.reader([line])) if '"' in line else line.split(",")
        if len(fields) > ncols and not any(f.strip() for f in fields[ncols:]):
            fields = fields[:ncols]
        if len(fields) != ncols:
            found = f"{len(fields)} fields"
            if i == last and not text.ends_with_newline and len(fields) < ncols:
                found += " on the last line, which has no line end (a truncated file)"
            elif len(fields) == 1 and (";" in line or "\t" in line):
                found += " (';' or tab separated?)"
            problems.bad(f"line {number}", found=found, expected=f"{ncols} comma-separated fields as in the header")
            continue
        row = _convert_row(fields, index, wanted, number, problems)
        if row is None:
            continue
        for name, v in row.items():
            values[name].append(v)
        kept.append(number)
    out: dict[str, Any] = {}
    for name, col in wanted.items():
        if col.kind == "str":
            out[name] = values[name]
        else:
            out[name] = np.asarray(values[name], dtype=np.float64 if col.kind == "f8" else np.int64)
    return out, np.asarray(kept, dtype=np.int64)


def _convert_row(
    fields: list[str], index: Mapping[str, int], wanted: Mapping[str, Col], number: int, problems: Problems
) -> dict[str, Any] | None:
    row: dict[str, Any] = {}
    for name, col in wanted.items():
        cell = fields[index[name]]
        value: Any
        if col.kind == "str":
            value = cell
        elif col.kind == "f8":
            value = _float_cell(cell)
        elif col.kind == "i8":
            value = int(cell) if re.fullmatch(r"\s*[+-]?\d{1,18}\s*", cell) else None
        elif not cell.strip() and col.empty_is_zero:
            value = 0
        else:
            value = decimal_to_int(cell, _SCALE_DIGITS[col.kind])
        if value is None:
            expected = {
                "f8": "a finite number or an empty cell",
                "i8": "an integer",
                "s_ns": "a time in seconds",
                "ms_ns": "a duration in milliseconds",
            }[col.kind]
            problems.bad(f"line {number}, column {name!r}", found=repr(cell), expected=expected)
            return None
        row[name] = value
    return row


def _float_cell(cell: str) -> float | None:
    s = cell.strip()
    if not s:
        return float("nan")
    try:
        v = float(s)
    except ValueError:
        return None
    return None if v in (float("inf"), float("-inf")) or "_" in s else v


def seconds_text(t_ns: int) -> str:
    """Integer ns as exact decimal seconds (for messages)."""
    sign = "-" if t_ns < 0 else ""
    s, ns = divmod(abs(int(t_ns)), _NS_PER_S)
    return f"{sign}{s}.{ns:09d}"


# -- small files ---------------------------------------------------------------------------------
def read_key_value(path: Path, problems: Problems) -> dict[str, str]:
    """A ``key,value`` file (``export_info.csv``); values may hold ``\\``-escaped commas."""
    text = _split_header(path)
    if tuple(h.lower() for h in text.header) != ("key", "value"):
        raise SourceFormatError(
            path,
            location=f"line {text.header_line} (header)",
            found=repr(",".join(text.header)),
            expected="'key,value'",
        )
    out: dict[str, str] = {}
    for i, raw in enumerate(text.raw_lines()):
        number = text.header_line + 1 + i
        if not raw.strip():
            continue
        line = raw.decode("utf-8", errors="replace")
        fields = next(csv.reader([line], escapechar="\\", quoting=csv.QUOTE_NONE))
        if len(fields) != 2:
            problems.bad(f"line {number}", found=f"{len(fields)} fields {line[:80]!r}", expected="key,value")
            continue
        out[fields[0].strip()] = fields[1].strip()
    return out


WORLD_TS_COLS = (Col("timestamps [seconds]", "s_ns"),)


def read_world_timestamps(path: Path, problems: Problems) -> tuple[IntArray, IntArray]:
    """``world_timestamps.npy`` or ``.csv``: the times (ns) of the world frames and their frame indices."""
    path = Path(path)
    if path.suffix == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise SourceFormatError(path, location="npy header", found=str(exc), expected="a float64 .npy") from None
        if arr.ndim != 1 or arr.dtype.kind != "f":
            raise SourceFormatError(
                path, location="array", found=f"dtype {arr.dtype}, shape {arr.shape}", expected="1-D float seconds"
            )
        keep, raw = np.isfinite(arr), arr
        t = timestamps_to_ns(np.where(keep, arr, 0.0))
        index = np.arange(len(arr), dtype=np.int64)
        where = [f"entry {i}" for i in range(len(arr))]
    else:
        table = read_player_csv(path, WORLD_TS_COLS, problems)
        t, index = table.ints(WORLD_TS_COLS[0].name), table.rows
        keep, raw = np.ones(len(t), dtype=np.bool_), t
        where = [f"line {n}" for n in table.lines.tolist()]
    low = np.iinfo(np.int64).min
    # A running maximum over the kept rows: one bad time must not condemn the good ones after it.
    prev = np.concatenate([[low], np.maximum.accumulate(np.where(keep, t, low))[:-1]]) if len(t) else t
    bad = keep & (t <= prev)
    for i in np.flatnonzero(bad | ~keep).tolist():
        if not keep[i]:
            problems.bad(where[i], found=raw[i], expected="a finite time in seconds")
            continue
        found = f"{seconds_text(int(t[i]))} after {seconds_text(int(prev[i]))}"
        problems.bad(where[i], found=found, expected="strictly increasing world frame times")
    keep &= ~bad
    return t[keep], index[keep]


def read_export_info(path: Path, problems: Problems) -> dict[str, Any]:
    """``export_info.csv``: the Player version, the export's frame and time range, when it was exported."""
    kv = read_key_value(path, problems)
    meta: dict[str, Any] = {"export_info": kv}
    for key, name in (("Player Software Version", "player_version"), ("Data Format Version", "data_format_version")):
        if kv.get(key):
            meta[name] = kv[key]
    for key, fmt, name, shown in (
        ("Export Date", "%d.%m.%Y", "export_date", "DD.MM.YYYY"),
        ("Export Time", "%H:%M:%S", "export_time", "HH:MM:SS"),
    ):
        if key not in kv:
            continue
        try:
            when = datetime.strptime(kv[key], fmt)
        except ValueError:
            problems.bad(f"key {key!r}", found=repr(kv[key]), expected=shown)
            continue
        meta[name] = when.date().isoformat() if name == "export_date" else when.time().isoformat()
    frames = kv.get("Frame Index Range:", kv.get("Frame Index Range"))
    if frames is not None:
        parts = [p.strip() for p in frames.split(" - ")]
        if len(parts) == 2 and all(p.isdigit() for p in parts):
            meta["export_frame_range"] = [int(parts[0]), int(parts[1])]
        else:
            problems.bad("key 'Frame Index Range:'", found=repr(frames), expected="'<first> - <last>' frame indices")
    if "Relative Time Range" in kv:
        meta["relative_time_range"] = kv["Relative Time Range"]
    times = kv.get("Absolute Time Range")
    if times is not None:
        ns = [decimal_to_int(p, 9) for p in times.split(" - ")]
        if len(ns) == 2 and ns[0] is not None and ns[1] is not None:
            meta["export_time_range_ns"] = [ns[0], ns[1]]
        else:
            problems.bad("key 'Absolute Time Range'", found=repr(times), expected="'<start> - <end>' Pupil seconds")
    return meta

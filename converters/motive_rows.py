"""The data rows of a Motive CSV export: a fast ``pyarrow.csv`` reader, a slow exact one, the order check.

:func:`read_rows` reads the rows as float64 columns (empty cell = NaN) with ``pyarrow.csv`` and
works on them as numpy arrays. Any row pyarrow refuses (a truncated line, a non-numeric cell)
sends the file through a slower line-by-line reader that names the line and column, or skips
the row in lenient mode. :func:`check_order` then drops (and reports) rows whose ``Frame`` does
not increase or whose ``Time`` is not ``Frame / Export Frame Rate``.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.csv as pacsv

from gazelog.converters.motive_header import Buffer, MotiveHeader
from gazelog.converters.source import Problems

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: ``Time`` may differ from ``Frame / rate`` by Motive's ms rounding (plus printing slack).
TIME_TOLERANCE_S = 1.5e-3
TIME_TOLERANCE_REL = 1e-6
_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(rb"[+-]?\d+(?:\.0*)?")


@dataclass(frozen=True)
class Rows:
    """The data rows that parsed: frame numbers, ``Time`` and the needed columns (NaN = empty)."""

    frame: IntArray
    time_s: FloatArray
    values: dict[int, FloatArray]
    #: Physical line number of every row (computed on first use: only errors need it).
    lines: Callable[[], IntArray]
    empty_rows: int
    #: Empty cells among the needed columns, when known without a scan.
    empty_cells: int | None

    def line(self, i: int) -> int:
        return int(self.lines()[i])

    def subset(self, keep: BoolArray, *, empty_rows: int | None = None) -> Rows:
        """The rows where ``keep`` is true."""
        parent = self.lines

        @functools.cache
        def lines() -> IntArray:
            return parent()[keep]

        return Rows(
            self.frame[keep],
            self.time_s[keep],
            {j: v[keep] for j, v in self.values.items()},
            lines,
            self.empty_rows if empty_rows is None else empty_rows,
            None,
        )


def read_rows(data: Buffer, header: MotiveHeader, needed: Sequence[int], problems: Problems) -> Rows:
    """The rows with the ``needed`` columns: through ``pyarrow.csv`` if it takes them, else line by line."""
    return _fast_rows(data, header, needed) or _slow_rows(data, header, needed, problems)


def _fast_rows(data: Buffer, header: MotiveHeader, needed: Sequence[int]) -> Rows | None:
    """The rows through ``pyarrow.csv``; ``None`` when anything is off (the slow reader then says what)."""
    names = [f"c{j}" for j in range(header.n_fields)]
    include = [names[0], names[header.time_column], *(names[j] for j in needed)]
    try:
        table = pacsv.read_csv(
            pa.BufferReader(pa.py_buffer(data).slice(header.data_offset)),
            read_options=pacsv.ReadOptions(column_names=names, block_size=1 << 22),
            parse_options=pacsv.ParseOptions(delimiter=",", ignore_empty_lines=True),
            convert_options=pacsv.ConvertOptions(
                column_types=dict.fromkeys(include, pa.float64()),
                include_columns=include,
                null_values=[""],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return None
    # pyarrow reads "nan"/"inf" text as numbers; every spelling of those has an n or N, and
    # nothing else in Motive's data does, so the per-column check only runs when one is there.
    suspicious = data.find(b"n", header.data_offset) >= 0 or data.find(b"N", header.data_offset) >= 0
    cols: dict[str, FloatArray] = {}
    nulls = 0
    for name in include:
        col = table.column(name)
        arr = np.asarray(col.to_numpy(), dtype=np.float64)
        if suspicious and int(np.count_nonzero(~np.isfinite(arr))) != col.null_count:
            return None
        cols[name] = arr
        nulls += col.null_count
    del table
    # The parse's buffers (about twice the file) would otherwise stay in pyarrow's pool until exit.
    pa.default_memory_pool().release_unused()
    frame_f, time_s = cols[names[0]], cols[names[header.time_column]]
    keep: BoolArray | None = None
    if np.isnan(frame_f).any() or np.isnan(time_s).any():
        no_frame = np.isnan(frame_f)
        empty = no_frame & np.isnan(time_s)
        for j in needed:
            empty &= np.isnan(cols[names[j]])
        if not np.array_equal(no_frame, empty) or np.isnan(time_s[~empty]).any():
            return None
        keep = ~empty
        nulls -= int(np.count_nonzero(empty)) * len(include)
    fr = frame_f if keep is None else frame_f[keep]
    if fr.size and not (np.all(np.floor(fr) == fr) and float(np.abs(fr).max()) < 2.0**53):
        return None
    first = header.axis_line + 1
    offset = header.data_offset

    @functools.cache
    def lines() -> IntArray:
        nonblank = np.fromiter((len(x) > 0 for x in data[offset:].splitlines()), dtype=bool)
        out = first + np.flatnonzero(nonblank)
        return np.asarray(out if keep is None else out[keep], dtype=np.int64)

    frames = np.nan_to_num(frame_f).astype(np.int64)
    rows = Rows(frames, time_s, {j: cols[names[j]] for j in needed}, lines, 0, nulls)
    return rows if keep is None else rows.subset(keep, empty_rows=int(np.count_nonzero(~keep)))


def _slow_rows(data: Buffer, header: MotiveHeader, needed: Sequence[int], problems: Problems) -> Rows:
    """Line by line: the first bad line is an error naming it (lenient: skipped and counted)."""
    n_fields, tcol = header.n_fields, header.time_column
    labels = {c.index: c.label for b in header.blocks for c in b.columns}
    frames: list[int] = []
    rows: list[list[float]] = []
    line_nos: list[int] = []
    empty_rows = 0
    for k, raw in enumerate(data[header.data_offset :].splitlines()):
        line = header.axis_line + 1 + k
        if not raw.strip():
            continue
        cells = raw.split(b",")
        if len(cells) < n_fields or any(c.strip() for c in cells[n_fields:]):
            short = "" if len(cells) > n_fields else "; the line looks truncated"
            where = f"{n_fields} fields like the axis row (line {header.axis_line}){short}"
            problems.bad(f"line {line}", found=f"{len(cells)} fields", expected=where)
            continue
        vals: list[float] = []
        for j in (0, tcol, *needed):
            cell = cells[j].strip().strip(b'"')
            if not cell:
                vals.append(np.nan)
            elif (_INTEGER if j == 0 else _NUMBER).fullmatch(cell):
                vals.append(float(cell))
            else:
                name = "Frame" if j == 0 else header.time_label if j == tcol else labels.get(j, "")
                what = "an integer frame number" if j == 0 else "a number or an empty cell"
                problems.bad(
                    f"line {line}, column {j + 1} ({name})", found=repr(cell.decode(errors="replace")), expected=what
                )
                break
        else:
            if np.isnan(vals[0]) or np.isnan(vals[1]):
                if all(np.isnan(v) for v in vals):
                    empty_rows += 1
                    continue
                j, name = (0, "Frame") if np.isnan(vals[0]) else (tcol, header.time_label)
                problems.bad(f"line {line}, column {j + 1} ({name})", found="an empty cell", expected="a number")
                continue
            frames.append(int(vals[0]))
            rows.append(vals)
            line_nos.append(line)
    grid = np.array(rows, dtype=np.float64).reshape(len(rows), 2 + len(needed))
    lines_arr = np.array(line_nos, dtype=np.int64)
    values = {j: np.ascontiguousarray(grid[:, 2 + i]) for i, j in enumerate(needed)}
    return Rows(np.array(frames, dtype=np.int64), grid[:, 1].copy(), values, lambda: lines_arr, empty_rows, None)


def check_order(header: MotiveHeader, rows: Rows, problems: Problems) -> BoolArray:
    """Rows to keep: frames strictly increasing, ``Time`` consistent with ``Frame / rate``."""
    f = rows.frame
    bad_order = np.zeros(f.size, dtype=bool)
    prev = np.maximum.accumulate(f)
    if f.size > 1:
        bad_order[1:] = f[1:] <= prev[:-1]
    expected_s = f.astype(np.float64) / header.export_rate_hz
    bad_time = np.abs(rows.time_s - expected_s) > TIME_TOLERANCE_S + TIME_TOLERANCE_REL * np.abs(expected_s)
    for i in np.flatnonzero(bad_order | bad_time):
        line = rows.line(int(i))
        if bad_order[i]:
            what = "a duplicated" if f[i] == prev[i - 1] else "a backwards"
            problems.bad(
                f"line {line}",
                found=f"{what} frame {int(f[i])} after frame {int(prev[i - 1])}",
                expected="strictly increasing Frame numbers (gaps are allowed)",
            )
        else:
            problems.bad(
                f"line {line}, column {header.time_column + 1} ({header.time_label})",
                found=f"{float(rows.time_s[i])!r} s at frame {int(f[i])}",
                expected=f"Frame / Export Frame Rate = {expected_s[i]:.6f} s within {TIME_TOLERANCE_S * 1e3:g} ms",
            )
    return ~(bad_order | bad_time)

"""OptiTrack Motive CSV exports (format 1.21–1.25) → a :class:`SourceRecording` of poses and markers.

The header is parsed in Python (:mod:`gazelog.converters.motive_header`); the data rows go to
``pyarrow.csv`` as float64 columns (empty cell = null) and are worked on as numpy arrays. Any
row pyarrow refuses (a truncated line, a non-numeric cell) sends the file through a slower
line-by-line reader that names the line and column, or skips the row in lenient mode.

Device time is ``round(Frame * 1e9 / Export Frame Rate)``: Motive 2/3 round ``Time`` to whole
milliseconds, so ``Time`` only checks the frames. ``Capture Start Time`` (local time, ms
resolution) anchors frame 0; see :func:`read_motive`.
"""

from __future__ import annotations

import contextlib
import functools
import mmap
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.csv as pacsv
from scipy.spatial.transform import Rotation

from gazelog.converters.motive_header import (
    Block,
    Buffer,
    MotiveHeader,
    local_to_unix_ns,
    parse_capture_start,
    read_header,
)
from gazelog.converters.source import ClockAnchor, ClockInfo, DeviceStream, Problems, SourceRecording
from gazelog.errors import MissingFileError, UsageError
from gazelog.formats.kinds import StreamKind
from gazelog.frames import MOTIVE_Y_UP
from gazelog.timebase import NS_PER_S

__all__ = ["read_motive"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: One standard deviation of ``Capture Start Time`` as Unix time: an unsynchronised PC clock.
ANCHOR_UNCERTAINTY_NS = 1_000_000_000
#: ``Time`` may differ from ``Frame / rate`` by Motive's ms rounding (plus printing slack).
TIME_TOLERANCE_S = 1.5e-3
TIME_TOLERANCE_REL = 1e-6
#: Motive prints unit quaternions with 6 decimals; a norm further from 1 is a corrupt cell.
QUATERNION_NORM_TOLERANCE = 1e-3
POSE_TYPES = ("Rigid Body", "Bone")
RB_MARKER_TYPES = ("Rigid Body Marker", "Bone Marker")
MARKER_TYPES = ("Marker",)
POSE_QUALITY = ("Mean Marker Error", "Error Per Marker")
_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(rb"[+-]?\d+(?:\.0*)?")
_SLUG = re.compile(r"[^a-z0-9_.-]")
#: Canonical axes in Motive coordinates (rows), from the frame mapping the converter applies.
_BASIS = np.asarray(MOTIVE_Y_UP.basis)


@dataclass(frozen=True)
class _Spec:
    """One output stream: its block, id and the source columns it reads."""

    block: Block
    kind: StreamKind
    stream_id: str
    participant: str | None
    position: tuple[int, ...]
    rotation: tuple[int, ...] = ()
    quality: int | None = None

    @property
    def columns(self) -> tuple[int, ...]:
        extra = () if self.quality is None else (self.quality,)
        return (*self.rotation, *self.position, *extra)


@dataclass(frozen=True)
class _Rows:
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

    def subset(self, keep: BoolArray, *, empty_rows: int | None = None) -> _Rows:
        """The rows where ``keep`` is true."""
        parent = self.lines

        @functools.cache
        def lines() -> IntArray:
            return parent()[keep]

        return _Rows(
            self.frame[keep],
            self.time_s[keep],
            {j: v[keep] for j, v in self.values.items()},
            lines,
            self.empty_rows if empty_rows is None else empty_rows,
            None,
        )


def _slug(name: str) -> str:
    return _SLUG.sub("_", name.lower()) or "unnamed"


def _unique(stream_id: str, used: set[str]) -> str:
    out, k = stream_id, 2
    while out in used:
        out, k = f"{stream_id}_{k}", k + 1
    used.add(out)
    return out


def _xyz(header: MotiveHeader, block: Block, kind: str, axes: str, *, problems: Problems) -> tuple[int, ...]:
    cols = [block.find((kind,), a) for a in axes]
    found = [c.index for c in cols if c is not None]
    if len(found) != len(axes):
        problems.bad(
            f"line {header.axis_line}",
            found=f"{block.type} {block.name!r} without all of its {kind} {', '.join(axes)} columns",
            expected=f"{kind} {'/'.join(axes)} columns for every {block.type}",
        )
        return ()
    return tuple(found)


def _plan(
    header: MotiveHeader,
    rigid_bodies: Mapping[str, tuple[str | None, str]],
    *,
    markers: bool,
    problems: Problems,
    warnings: list[str],
) -> tuple[list[_Spec], list[str]]:
    """The streams to build, in file order (poses, then rigid-body markers, then markers)."""
    used: set[str] = set()
    seen_roles: dict[tuple[str | None, str], str] = {}
    for name, (participant, role) in rigid_bodies.items():
        if (participant, role) in seen_roles:
            raise UsageError(f"rigid bodies {seen_roles[participant, role]!r} and {name!r} both map to {role!r}")
        seen_roles[participant, role] = name
    owner: dict[str, str | None] = {}  # asset id or name → participant, for the markers of a body
    specs: dict[StreamKind, list[_Spec]] = {StreamKind.POSE: [], StreamKind.POINT: []}
    rb_markers: list[_Spec] = []
    ignored: list[str] = []
    local = header.coordinate_space.casefold() == "local"
    rot_axes = "XYZW" if header.is_quaternion else header.rotation_type
    for b in header.blocks:
        if b.type in POSE_TYPES:
            if b.type == "Bone" and local:
                ignored.append(f"{b.type}: {b.name}")
                continue
            rot = _xyz(header, b, "Rotation", rot_axes, problems=problems)
            pos = _xyz(header, b, "Position", "XYZ", problems=problems)
            if not rot or not pos:
                continue
            participant, role = rigid_bodies.get(b.name, (None, "")) if b.type == "Rigid Body" else (None, "")
            sid = f"motive/{_slug(b.name)}"
            if role:
                sid = role if participant is None else f"{participant}/{role}"
            owner[b.asset_id] = owner[b.name] = participant
            quality = next((c.index for c in b.columns if c.kind in POSE_QUALITY), None)
            specs[StreamKind.POSE].append(_Spec(b, StreamKind.POSE, _unique(sid, used), participant, pos, rot, quality))
        elif b.type in RB_MARKER_TYPES + MARKER_TYPES:
            if not markers:
                continue
            pos = _xyz(header, b, "Position", "XYZ", problems=problems)
            if not pos:
                continue
            rb = b.type in RB_MARKER_TYPES
            sid = f"motive/{'rb_markers' if rb else 'markers'}/{_slug(b.name)}"
            spec = _Spec(b, StreamKind.POINT, sid, None, pos)
            (rb_markers if rb else specs[StreamKind.POINT]).append(spec)
        else:
            ignored.append(f"{b.type or '(no type)'}: {b.name}")
    missing = sorted(set(rigid_bodies) - {s.block.name for s in specs[StreamKind.POSE]})
    if missing:
        warnings.append(f"rigid bodies not in the take: {', '.join(missing)}")
    points = []
    for s in rb_markers + specs[StreamKind.POINT]:
        who = owner.get(s.block.asset_id) if s.block.type in RB_MARKER_TYPES else owner.get(s.block.name.split(":")[0])
        points.append(_Spec(s.block, s.kind, _unique(s.stream_id, used), who, s.position))
    return specs[StreamKind.POSE] + points, ignored


# --- data rows -------------------------------------------------------------------------------


def _fast_rows(data: Buffer, header: MotiveHeader, needed: Sequence[int]) -> _Rows | None:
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
    rows = _Rows(frames, time_s, {j: cols[names[j]] for j in needed}, lines, 0, nulls)
    return rows if keep is None else rows.subset(keep, empty_rows=int(np.count_nonzero(~keep)))


def _slow_rows(data: Buffer, header: MotiveHeader, needed: Sequence[int], problems: Problems) -> _Rows:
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
    return _Rows(np.array(frames, dtype=np.int64), grid[:, 1].copy(), values, lambda: lines_arr, empty_rows, None)


def _check_order(header: MotiveHeader, rows: _Rows, problems: Problems) -> BoolArray:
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


def _frame_ns(frame: IntArray, rate_hz: float) -> IntArray:
    """``round(frame * 1e9 / rate)``: exact integer arithmetic (half up) for whole-number rates."""
    if float(rate_hz).is_integer() and (frame.size == 0 or int(np.abs(frame).max()) < 4_000_000_000):
        r = int(rate_hz)
        return np.asarray((frame * (2 * NS_PER_S) + r) // (2 * r), dtype=np.int64)
    return np.rint(frame.astype(np.float64) * NS_PER_S / rate_hz).astype(np.int64)


# --- streams ---------------------------------------------------------------------------------


def _to_canonical(xyz: Sequence[FloatArray], scale: float) -> list[FloatArray]:
    """Motive x, y, z columns → canonical ones with :data:`MOTIVE_Y_UP`, column by column.

    Same result as ``MOTIVE_Y_UP.positions`` (a signed permutation), without stacking the
    columns into an ``(n, 3)`` array and back, which costs more than the mapping here.
    """
    out = []
    for row in _BASIS:
        terms = [xyz[int(j)] * (float(row[j]) * scale) for j in np.flatnonzero(row)]
        out.append(terms[0] if len(terms) == 1 else np.sum(terms, axis=0))
    return out


def _device(header: MotiveHeader) -> str:
    return f"OptiTrack Motive (CSV format {header.format_version})"


def _base_meta(s: _Spec) -> dict[str, Any]:
    return {"motive_type": s.block.type, "motive_name": s.block.name, "motive_id": s.block.asset_id}


def _finite(cols: Sequence[FloatArray]) -> BoolArray:
    ok = np.isfinite(cols[0])
    for c in cols[1:]:
        ok &= np.isfinite(c)
    return ok


def _pose_stream(
    header: MotiveHeader, s: _Spec, rows: _Rows, *, t_ns: IntArray, clock: str, problems: Problems
) -> DeviceStream | None:
    rot = [rows.values[j] for j in s.rotation]
    pos = [rows.values[j] for j in s.position]
    tracked = _finite(rot) & _finite(pos)
    meta = _base_meta(s) | {"untracked_frames": int(np.count_nonzero(~tracked))}
    if header.is_quaternion:
        norm = np.sqrt(sum(c * c for c in rot))
        bad = tracked & (np.abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE)
        for i in np.flatnonzero(bad):
            problems.bad(
                f"line {rows.line(int(i))}, {s.block.name} Rotation",
                found=f"a quaternion of norm {norm[i]:.6g}",
                expected=f"a unit quaternion (|norm - 1| <= {QUATERNION_NORM_TOLERANCE:g})",
            )
        tracked &= ~bad
    if s.quality is not None:
        err = rows.values[s.quality][tracked] * header.unit_to_m
        err = err[np.isfinite(err)]
        meta["quality_column"] = next(c.kind for c in s.block.columns if c.index == s.quality)
        meta["mean_marker_error_m"] = float(err.mean()) if err.size else None
        meta["max_marker_error_m"] = float(err.max()) if err.size else None
    if not tracked.any():
        return None
    everywhere = bool(tracked.all())

    def pick(a: FloatArray) -> FloatArray:
        return a if everywhere else a[tracked]

    if header.is_quaternion:
        q = [pick(c) for c in rot]
    else:
        # Motive's Euler angles rotate about the named axes in the named order, each about the
        # body's already rotated axes (intrinsic; NatNet's samples use Shoemake's EulOrdXYZr):
        # XYZ means R = Rx(x) Ry(y) Rz(z), which is scipy's upper-case "XYZ".
        quat = Rotation.from_euler(header.rotation_type, np.stack([pick(c) for c in rot], axis=1), degrees=True)
        q = list(np.asarray(quat.as_quat(), dtype=np.float64).T)
    # Conjugating by the proper rotation C of the mapping turns (v, w) into (C v, w).
    qv = _to_canonical(q[:3], float(np.linalg.det(_BASIS)))
    qn = np.sqrt(qv[0] ** 2 + qv[1] ** 2 + qv[2] ** 2 + q[3] ** 2)
    p = _to_canonical([pick(c) for c in pos], header.unit_to_m)
    cols = {
        "x_m": p[0],
        "y_m": p[1],
        "z_m": p[2],
        "qx": qv[0] / qn,
        "qy": qv[1] / qn,
        "qz": qv[2] / qn,
        "qw": q[3] / qn,
    }
    return DeviceStream(
        kind=StreamKind.POSE,
        stream_id=s.stream_id,
        clock=clock,
        t_device_ns=t_ns if everywhere else t_ns[tracked],
        columns=cols,
        device=_device(header),
        frame_id="world",
        participant=s.participant,
        rate_hz=header.export_rate_hz,
        child_frame_id=s.stream_id,
        metadata=meta,
    )


def _point_stream(header: MotiveHeader, s: _Spec, rows: _Rows, *, t_ns: IntArray, clock: str) -> DeviceStream | None:
    pos = [rows.values[j] for j in s.position]
    seen = _finite(pos)
    n_seen = int(np.count_nonzero(seen))
    if n_seen == 0:
        return None
    everywhere = n_seen == seen.size
    p = _to_canonical(pos if everywhere else [c[seen] for c in pos], header.unit_to_m)
    return DeviceStream(
        kind=StreamKind.POINT,
        stream_id=s.stream_id,
        clock=clock,
        t_device_ns=t_ns if everywhere else t_ns[seen],
        columns={"x_m": p[0], "y_m": p[1], "z_m": p[2]},
        device=_device(header),
        frame_id="world",
        participant=s.participant,
        rate_hz=header.export_rate_hz,
        metadata=_base_meta(s) | {"occluded_frames": seen.size - n_seen},
    )


def _anchor(
    path: Path, header: MotiveHeader, time_zone: str | None, clock: str, warnings: list[str]
) -> tuple[ClockAnchor, ...]:
    text = header.capture_start_text
    if text is None:
        warnings.append("no 'Capture Start Time' in the header: the Motive clock has no anchor to Unix time")
        return ()
    local, designator = parse_capture_start(path, text)
    if not designator and local.hour < 13:
        warnings.append(f"'Capture Start Time' {text!r} has no AM/PM designator: read as a 24-hour clock")
    if time_zone is None:
        warnings.append(
            f"'Capture Start Time' {text!r} is local time of the Motive PC; no time zone given, read as UTC"
        )
    # Frame numbers count from the take start (``Time`` is 0 at frame 0), which is the moment
    # ``Capture Start Time`` records. ``Capture Start Frame`` (87471 in a 906-frame take) is
    # Motive's system frame counter at that moment, not a row's Frame number: kept as metadata.
    return (
        ClockAnchor(
            clock,
            device_ns=0,
            unix_ns=local_to_unix_ns(local, time_zone),
            uncertainty_ns=ANCHOR_UNCERTAINTY_NS,
            source="Motive Capture Start Time",
        ),
    )


def read_motive(
    path: str | Path,
    *,
    rigid_bodies: Mapping[str, tuple[str | None, str]] = {},
    time_zone: str | None = None,
    lenient: bool = False,
    clock: str = "motive",
    markers: bool = True,
) -> SourceRecording:
    """Read a Motive CSV export: one pose stream per rigid body, one point stream per marker.

    ``rigid_bodies`` maps a Motive rigid-body name to ``(participant or None, role)``; those
    streams are ``participant/role``, the others ``motive/<name>``. ``time_zone`` (IANA) is the
    Motive PC's, for reading ``Capture Start Time``. ``lenient`` skips and counts bad rows
    instead of raising :class:`~gazelog.errors.SourceFormatError`.
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError("Motive CSV file not found", path=path)
    with path.open("rb") as f:
        # A read-only map hands pyarrow the file without copying it; empty files cannot be mapped.
        data: Buffer = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if os.fstat(f.fileno()).st_size else b""
    try:
        return _convert(path, data, rigid_bodies, time_zone=time_zone, lenient=lenient, clock=clock, markers=markers)
    finally:
        if isinstance(data, mmap.mmap):
            with contextlib.suppress(BufferError):  # an array still viewing the map keeps it open
                data.close()


def _convert(
    path: Path,
    data: Buffer,
    rigid_bodies: Mapping[str, tuple[str | None, str]],
    *,
    time_zone: str | None,
    lenient: bool,
    clock: str,
    markers: bool,
) -> SourceRecording:
    header = read_header(path, data)
    problems = Problems(path, lenient=lenient)
    warnings = list(header.warnings)
    specs, ignored = _plan(header, rigid_bodies, markers=markers, problems=problems, warnings=warnings)
    needed = sorted({j for s in specs for j in s.columns})
    rows = _fast_rows(data, header, needed) or _slow_rows(data, header, needed, problems)
    keep = _check_order(header, rows, problems)
    if not keep.all():
        rows = rows.subset(keep)
    t_ns = _frame_ns(rows.frame, header.export_rate_hz)
    anchors = _anchor(path, header, time_zone, clock, warnings)

    streams: list[DeviceStream] = []
    no_samples: dict[StreamKind, list[str]] = {StreamKind.POSE: [], StreamKind.POINT: []}
    for s in specs:
        if s.kind is StreamKind.POSE:
            st = _pose_stream(header, s, rows, t_ns=t_ns, clock=clock, problems=problems)
        else:
            st = _point_stream(header, s, rows, t_ns=t_ns, clock=clock)
        if st is None:
            no_samples[s.kind].append(s.block.name)
        else:
            streams.append(st)
    if no_samples[StreamKind.POSE]:
        warnings.append(f"rigid bodies never tracked (no stream): {', '.join(no_samples[StreamKind.POSE])}")
    frames = rows.frame
    empty_cells = rows.empty_cells
    if empty_cells is None:
        empty_cells = sum(int(np.count_nonzero(np.isnan(v))) for v in rows.values.values())
    metadata: dict[str, Any] = {
        "format_version": header.format_version,
        "take_name": header.take_name,
        "take_notes": header.info.get("Take Notes"),
        "capture_frame_rate_hz": header.capture_rate_hz,
        "export_frame_rate_hz": header.export_rate_hz,
        "capture_start_time": header.capture_start_text,
        "capture_start_frame": header.capture_start_frame,
        "total_frames_in_take": header.total_frames,
        "total_exported_frames": header.total_exported_frames,
        "rows_read": int(frames.size),
        "first_frame": int(frames[0]) if frames.size else None,
        "last_frame": int(frames[-1]) if frames.size else None,
        "frame_gaps": int(np.count_nonzero(np.diff(frames) > 1)),
        "empty_rows": rows.empty_rows,
        "empty_cells": empty_cells,
        "rotation_type": header.rotation_type,
        "length_units": header.length_units,
        "coordinate_space": header.coordinate_space,
        "rigid_bodies_without_samples": len(no_samples[StreamKind.POSE]),
        "markers_without_samples": len(no_samples[StreamKind.POINT]),
        "ignored_assets": ignored,
        "header": dict(header.info),
    }
    return SourceRecording(
        path=path,
        kind="motive",
        clocks=(ClockInfo(clock, "OptiTrack Motive frame clock (frame / export rate)"),),
        streams=tuple(streams),
        anchors=anchors,
        files=((path, "motive_csv"),),
        metadata=metadata,
        skipped=problems.skipped,
        problems=tuple(problems.listed),
        warnings=tuple(warnings),
    )

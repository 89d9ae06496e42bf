"""OptiTrack Motive CSV exports (format 1.21–1.25) → a :class:`SourceRecording` of poses and markers.

The header is parsed in Python (:mod:`gazelog.converters.motive_header`) and planned into
streams (:mod:`gazelog.converters.motive_plan`); the data rows go to ``pyarrow.csv`` as float64
columns, or line by line when pyarrow refuses one (:mod:`gazelog.converters.motive_rows`), and
are worked on as numpy arrays. Here: the entry point, device time and its anchor, and the pose
and point streams in the canonical frame.

Device time is ``round(Frame * 1e9 / Export Frame Rate)``: Motive 2/3 round ``Time`` to whole
milliseconds, so ``Time`` only checks the frames. ``Capture Start Time`` (local time, ms
resolution) anchors frame 0; see :func:`read_motive`.
"""

from __future__ import annotations

import contextlib
import mmap
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.converters.motive_header import (
    Buffer,
    MotiveHeader,
    local_to_unix_ns,
    parse_capture_start,
    read_header,
)
from gazelog.converters.motive_plan import StreamSpec, plan_streams
from gazelog.converters.motive_rows import Rows, check_order, read_rows
from gazelog.converters.source import ClockAnchor, ClockInfo, DeviceStream, Problems, SourceRecording
from gazelog.errors import MissingFileError
from gazelog.formats.kinds import StreamKind
from gazelog.frames import MOTIVE_Y_UP
from gazelog.timebase import NS_PER_S

__all__ = ["read_motive"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: One standard deviation of ``Capture Start Time`` as Unix time: an unsynchronised PC clock.
ANCHOR_UNCERTAINTY_NS = 1_000_000_000
#: Motive prints unit quaternions with 6 decimals; a norm further from 1 is a corrupt cell.
QUATERNION_NORM_TOLERANCE = 1e-3
#: Canonical axes in Motive coordinates (rows), from the frame mapping the converter applies.
_BASIS = np.asarray(MOTIVE_Y_UP.basis)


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


def _base_meta(s: StreamSpec) -> dict[str, Any]:
    return {"motive_type": s.block.type, "motive_name": s.block.name, "motive_id": s.block.asset_id}


def _finite(cols: Sequence[FloatArray]) -> BoolArray:
    ok = np.isfinite(cols[0])
    for c in cols[1:]:
        ok &= np.isfinite(c)
    return ok


def _pose_stream(
    header: MotiveHeader, s: StreamSpec, rows: Rows, *, t_ns: IntArray, clock: str, problems: Problems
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


def _point_stream(
    header: MotiveHeader, s: StreamSpec, rows: Rows, *, t_ns: IntArray, clock: str
) -> DeviceStream | None:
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
    specs, ignored = plan_streams(header, rigid_bodies, markers=markers, problems=problems, warnings=warnings)
    needed = sorted({j for s in specs for j in s.columns})
    rows = read_rows(data, header, needed, problems)
    keep = check_order(header, rows, problems)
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

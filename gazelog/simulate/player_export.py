"""Write a Pupil Player export folder (``<recording>/exports/NNN/``) as Player 3.x's exporters do.

Pressing export in Player runs every active exporter into a new ``exports/NNN`` folder. The
files written here, and the quirks they keep (``shared/reference/source-formats.md`` section 2):

* ``export_info.csv``: key/value rows, written with ``QUOTE_NONE`` and a backslash escape to a
  file opened *without* ``newline=""``. The csv module ends rows in ``\\r\\n`` and text mode
  leaves that alone on Linux (Windows turns it into ``\\r\\r\\n``); the first key really is
  ``Frame Index Range:``.
* ``pupil_positions.csv`` (two rows per eye frame, 2d then pye3d columns), ``gaze_positions.csv``,
  ``annotations.csv``, ``fixations.csv`` + ``fixation_report.csv`` and ``blinks.csv`` +
  ``blink_detection_report.csv``: the csv module with ``newline=""``, so CRLF on every OS.
  Timestamps are ``str(float)``; ``None`` becomes an empty cell; ``world_index`` is the closest
  world frame. Rows come sorted by timestamp, as Player's data bisectors hold them.
* ``world_timestamps.npy`` and ``world_timestamps.csv`` (``np.savetxt``: a ``# `` header line and
  ``%f``, so only 6 decimals).
* ``pupil_gaze_positions_info.txt``: a description of the files (Player writes its exporter's docstring there).

The export covers the whole recording (no trim marks). Pupil datums are read back from the
recording's ``pupil.pldata``, as Player does, so the export matches the recording exactly.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import numpy.typing as npt

from gazelog.errors import InvalidDataError, UsageError
from gazelog.simulate.pupil_files import MIN_PLAYER_VERSION, PupilRecording, staged_folder

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Player's default fixation detector and blink detector settings, echoed in the reports.
FIXATION_MAX_DISPERSION_DEG = 1.5
FIXATION_MIN_DURATION_MS = 80
FIXATION_MAX_DURATION_MS = 220
BLINK_HISTORY_LENGTH_S = 0.2
BLINK_ONSET_CONFIDENCE_THRESHOLD = 0.5
BLINK_OFFSET_CONFIDENCE_THRESHOLD = 0.5
#: ``av_writer`` stores frame times with this time base; the ``pts`` column counts in it.
PTS_TIME_BASE_HZ = 65535

PUPIL_HEADER = [
    "pupil_timestamp",
    "world_index",
    "eye_id",
    "confidence",
    "norm_pos_x",
    "norm_pos_y",
    "diameter",
    "method",
    "ellipse_center_x",
    "ellipse_center_y",
    "ellipse_axis_a",
    "ellipse_axis_b",
    "ellipse_angle",
    "diameter_3d",
    "model_confidence",
    "model_id",
    "sphere_center_x",
    "sphere_center_y",
    "sphere_center_z",
    "sphere_radius",
    "circle_3d_center_x",
    "circle_3d_center_y",
    "circle_3d_center_z",
    "circle_3d_normal_x",
    "circle_3d_normal_y",
    "circle_3d_normal_z",
    "circle_3d_radius",
    "theta",
    "phi",
    "projected_sphere_center_x",
    "projected_sphere_center_y",
    "projected_sphere_axis_a",
    "projected_sphere_axis_b",
    "projected_sphere_angle",
]
GAZE_HEADER = [
    "gaze_timestamp",
    "world_index",
    "confidence",
    "norm_pos_x",
    "norm_pos_y",
    "base_data",
    "gaze_point_3d_x",
    "gaze_point_3d_y",
    "gaze_point_3d_z",
    "eye_center0_3d_x",
    "eye_center0_3d_y",
    "eye_center0_3d_z",
    "gaze_normal0_x",
    "gaze_normal0_y",
    "gaze_normal0_z",
    "eye_center1_3d_x",
    "eye_center1_3d_y",
    "eye_center1_3d_z",
    "gaze_normal1_x",
    "gaze_normal1_y",
    "gaze_normal1_z",
]
FIXATION_HEADER = [
    "id",
    "start_timestamp",
    "duration",
    "start_frame_index",
    "end_frame_index",
    "norm_pos_x",
    "norm_pos_y",
    "dispersion",
    "confidence",
    "method",
    "gaze_point_3d_x",
    "gaze_point_3d_y",
    "gaze_point_3d_z",
    "base_data",
]
BLINK_HEADER = [
    "id",
    "start_timestamp",
    "duration",
    "end_timestamp",
    "start_frame_index",
    "index",
    "end_frame_index",
    "confidence",
    "filter_response",
    "base_data",
]


@dataclass(frozen=True)
class ExportFixation:
    """One fixation as Player's offline fixation detector reports it."""

    start_t_s: float
    duration_ms: float
    #: Indices into the ``rec.gaze_*`` arrays of the gaze datums the fixation is made of.
    gaze_indices: IntArray
    dispersion_deg: float


@dataclass(frozen=True)
class ExportBlink:
    """One blink as Player's offline blink detector reports it."""

    start_t_s: float
    end_t_s: float
    confidence: float


def write_player_export(
    folder: Path,
    rec: PupilRecording,
    *,
    fixations: Sequence[ExportFixation],
    blinks: Sequence[ExportBlink],
    player_version: str = "3.5.1",
    export_datetime: datetime,
) -> None:
    """Write ``<recording>/exports/NNN/`` as Pupil Player's exporters do (``folder`` = the NNN folder).

    The recording (``folder.parent.parent``) must already hold the ``pupil.pldata`` that
    :func:`~gazelog.simulate.pupil_files.write_pupil_recording` wrote for ``rec``.
    """
    folder = Path(folder)
    pldata = folder.parent.parent / "pupil.pldata"
    if not pldata.is_file():
        raise UsageError("no pupil.pldata in the recording two levels up; write the recording first", path=folder)
    world_t = np.asarray(rec.world_t_s, dtype=np.float64)
    pupil = _read_pldata(pldata)
    with staged_folder(folder) as out:
        _write_export_info(out / "export_info.csv", rec, player_version, export_datetime)
        np.save(out / "world_timestamps.npy", world_t)
        pts = np.floor((world_t - world_t[0]) * PTS_TIME_BASE_HZ)
        table = np.column_stack([world_t, pts])
        np.savetxt(
            out / "world_timestamps.csv", table, fmt=["%f", "%i"], delimiter=",", header="timestamps [seconds],pts"
        )
        _write_csv(out / "pupil_positions.csv", PUPIL_HEADER, _pupil_rows(pupil, world_t))
        _write_csv(out / "gaze_positions.csv", GAZE_HEADER, _gaze_rows(rec, world_t))
        _write_annotations(out / "annotations.csv", rec, world_t)
        _write_fixations(out, rec, fixations, world_t)
        _write_blinks(out, pupil, blinks, world_t)
        with open(out / "pupil_gaze_positions_info.txt", "w", encoding="utf-8", newline="") as fh:
            fh.write(FIELD_INFO)


def find_closest(target: FloatArray, source: npt.ArrayLike) -> IntArray:
    """Index of the closest entry of the sorted ``target`` for each ``source`` (``player_methods``; ties go right)."""
    src = np.asarray(source, dtype=np.float64)
    if len(target) < 2:
        return np.zeros(src.shape, dtype=np.int64)
    idx = np.clip(np.searchsorted(target, src), 1, len(target) - 1)
    idx -= (src - target[idx - 1]) < (target[idx] - src)
    return idx.astype(np.int64)


def _in_window(t: FloatArray, world_t: FloatArray) -> npt.NDArray[np.bool_]:
    # Player's bisectors cut the export window [first frame, last frame) with searchsorted.
    inside: npt.NDArray[np.bool_] = (t >= world_t[0]) & (t < world_t[-1])
    return inside


def _write_csv(path: Path, header: Sequence[Any], rows: Iterable[Sequence[Any]]) -> None:
    with open(path, "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)


def _write_export_info(path: Path, rec: PupilRecording, version: str, when: datetime) -> None:
    t = np.asarray(rec.world_t_s, dtype=np.float64)

    def rel(ts: float) -> str:
        minutes, seconds = divmod(ts - float(t[0]), 60.0)
        return f"{minutes:02.0f}:{seconds:06.3f}"

    info = {
        "Player Software Version": version,
        "Data Format Version": MIN_PLAYER_VERSION,
        "Export Date": when.strftime("%d.%m.%Y"),
        "Export Time": when.strftime("%H:%M:%S"),
        "Frame Index Range:": f"0 - {len(t) - 1}",
        "Relative Time Range": f"{rel(float(t[0]))} - {rel(float(t[-1]))}",
        "Absolute Time Range": f"{float(t[0])} - {float(t[-1])}",
    }
    # Opened without newline="" on purpose: that is how Player opens it (see the module docstring).
    with open(path, "w", encoding="utf-8") as fh:
        writer = csv.writer(fh, delimiter=",", quoting=csv.QUOTE_NONE, escapechar="\\")
        writer.writerow(["key", "value"])
        writer.writerows(info.items())


@dataclass(frozen=True)
class _PupilFile:
    """Where each record of a ``.pldata`` file sits, and the fields the exporters sort and filter on."""

    path: Path
    offsets: IntArray
    lengths: IntArray
    t: FloatArray
    confidence: FloatArray
    is_2d: npt.NDArray[np.bool_]

    def datum(self, fh: Any, i: int) -> dict[str, Any]:
        fh.seek(int(self.offsets[i]))
        _, payload = msgpack.unpackb(fh.read(int(self.lengths[i])), raw=False)
        return dict(msgpack.unpackb(payload, raw=False, strict_map_key=False))


def _read_pldata(path: Path) -> _PupilFile:
    # Keep offsets, not datums: a long recording holds far more pupil datums than fit comfortably in memory.
    offsets, lengths, t, conf, is_2d = [], [], [], [], []
    with open(path, "rb") as fh:
        unpacker = msgpack.Unpacker(fh, raw=False)
        start = 0
        for topic, payload in unpacker:
            datum = msgpack.unpackb(payload, raw=False, strict_map_key=False)
            end = unpacker.tell()
            offsets.append(start)
            lengths.append(end - start)
            start = end
            t.append(datum["timestamp"])
            conf.append(datum["confidence"])
            is_2d.append(str(topic).endswith(".2d"))
    return _PupilFile(
        path,
        np.asarray(offsets, dtype=np.int64),
        np.asarray(lengths, dtype=np.int64),
        np.asarray(t, dtype=np.float64),
        np.asarray(conf, dtype=np.float64),
        np.asarray(is_2d, dtype=np.bool_),
    )


def _pupil_rows(pupil: _PupilFile, world_t: FloatArray) -> Iterable[list[Any]]:
    # np.argsort's default (unstable) sort, as Player's bisector: equal timestamps come in either order.
    order = np.argsort(pupil.t)
    order = order[_in_window(pupil.t[order], world_t)]
    world_idx = find_closest(world_t, pupil.t[order])
    with open(pupil.path, "rb") as fh:
        for i, w in zip(order.tolist(), world_idx.tolist(), strict=True):
            yield _pupil_row(pupil.datum(fh, i), w)


def _pupil_row(p: dict[str, Any], world_index: int) -> list[Any]:
    row = [str(p["timestamp"]), world_index, p["id"], p["confidence"], *p["norm_pos"], p["diameter"], p["method"]]
    ellipse = p.get("ellipse")
    row += [*ellipse["center"], *ellipse["axes"], ellipse["angle"]] if ellipse else [None] * 5
    if "diameter_3d" in p:
        sphere, circle, proj = p["sphere"], p["circle_3d"], p["projected_sphere"]
        row += [p["diameter_3d"], p["model_confidence"], p.get("model_id"), *sphere["center"], sphere["radius"]]
        row += [*circle["center"], *circle["normal"], circle["radius"], p["theta"], p["phi"]]
        row += [*proj["center"], *proj["axes"], proj["angle"]]
    else:
        row += [None] * 21
    return row


def _gaze_rows(rec: PupilRecording, world_t: FloatArray) -> Iterable[list[Any]]:
    t = np.asarray(rec.gaze_t_s, dtype=np.float64)
    order = np.argsort(t)
    order = order[_in_window(t[order], world_t)]
    world_idx = find_closest(world_t, t[order]).tolist()
    base = np.asarray(rec.gaze_base).tolist()
    eye_t = [np.asarray(rec.eye_t_s[e], dtype=np.float64).tolist() for e in (0, 1)]
    centres = np.asarray(rec.eye_centers_3d_mm, dtype=np.float64).tolist()
    for g, w in zip(order.tolist(), world_idx, strict=True):
        used = [e for e in (0, 1) if base[g][e] >= 0]
        normals = np.asarray(rec.gaze_normals_3d[g], dtype=np.float64).tolist()
        per_eye: list[Any] = []
        for e in (0, 1):
            per_eye += [*centres[e], *normals[e]] if e in used else [None] * 6
        yield [
            str(float(t[g])),
            w,
            float(rec.gaze_confidence[g]),
            *np.asarray(rec.gaze_norm_pos[g], dtype=np.float64).tolist(),
            " ".join(f"{eye_t[e][base[g][e]]}-{e}" for e in used),
            *np.asarray(rec.gaze_point_3d_mm[g], dtype=np.float64).tolist(),
            *per_eye,
        ]


def _write_annotations(path: Path, rec: PupilRecording, world_t: FloatArray) -> None:
    notes = sorted(rec.annotations, key=lambda a: a[0])
    notes = [a for a in notes if world_t[0] <= a[0] < world_t[-1]]
    custom = sorted({k for *_, fields in notes for k in fields} - {"index", "timestamp", "label", "duration"})
    idx = find_closest(world_t, [a[0] for a in notes]).tolist()
    rows = [
        [i, float(t), label, float(dur), *(fields.get(k, "") for k in custom)]
        for i, (t, label, dur, fields) in zip(idx, notes, strict=True)
    ]
    _write_csv(path, ["index", "timestamp", "label", "duration", *custom], rows)


def _write_fixations(out: Path, rec: PupilRecording, fixations: Sequence[ExportFixation], world_t: FloatArray) -> None:
    gaze_t = np.asarray(rec.gaze_t_s, dtype=np.float64)
    chosen = sorted((f for f in fixations if world_t[0] <= f.start_t_s < world_t[-1]), key=lambda f: f.start_t_s)
    rows = []
    for fid, f in enumerate(chosen):
        idx = np.asarray(f.gaze_indices, dtype=np.int64)
        if idx.ndim != 1 or len(idx) == 0 or idx.min() < 0 or idx.max() >= len(gaze_t):
            raise InvalidDataError(f"fixation at {f.start_t_s}", found=idx, expected="gaze indices in range")
        idx = idx[np.argsort(gaze_t[idx], kind="stable")]
        start, end = np.searchsorted(world_t, [f.start_t_s, f.start_t_s + f.duration_ms / 1000.0])
        norm = np.mean(np.asarray(rec.gaze_norm_pos, dtype=np.float64)[idx], axis=0).tolist()
        point = np.mean(np.asarray(rec.gaze_point_3d_mm, dtype=np.float64)[idx], axis=0).tolist()
        rows.append(
            [
                fid,
                float(f.start_t_s),
                float(f.duration_ms),
                int(start),
                int(min(end, len(world_t) - 1)),
                *norm,
                float(f.dispersion_deg),
                float(np.mean(np.asarray(rec.gaze_confidence, dtype=np.float64)[idx])),
                "3d gaze",
                *point,
                " ".join(str(x) for x in gaze_t[idx].tolist()),
            ]
        )
    _write_csv(out / "fixations.csv", FIXATION_HEADER, rows)
    report = [
        ("fixation classifier", "Dispersion_Duration"),
        ("max_dispersion", f"{FIXATION_MAX_DISPERSION_DEG:0.3f} deg"),
        ("min_duration", f"{FIXATION_MIN_DURATION_MS:.0f} ms"),
        ("max_duration", f"{FIXATION_MAX_DURATION_MS:.0f} ms"),
        (),
        ("fixation_count", len(rows)),
    ]
    _write_csv(out / "fixation_report.csv", report[0], report[1:])


def _write_blinks(out: Path, pupil: _PupilFile, blinks: Sequence[ExportBlink], world_t: FloatArray) -> None:
    # The offline blink detector filters the 2d confidence signal with a step filter 0.2 s long.
    sel = np.flatnonzero(pupil.is_2d)
    sel = sel[np.argsort(pupil.t[sel], kind="stable")]
    t, conf = pupil.t[sel], pupil.confidence[sel]
    response = np.zeros(len(t))
    if len(t) > 1 and t[-1] > t[0]:
        size = max(2, 2 * round(len(t) * BLINK_HISTORY_LENGTH_S / float(t[-1] - t[0]) / 2.0))
        step = np.ones(size) / size
        step[: size // 2] *= -1  # np.convolve flips the filter: onsets respond positive
        # Centre the full convolution like scipy's fftconvolve(..., "same"), which Player uses.
        full = np.convolve(conf, step, "full")
        response = full[(size - 1) // 2 : (size - 1) // 2 + len(t)] / 0.45
    chosen = sorted((b for b in blinks if world_t[0] <= b.start_t_s < world_t[-1]), key=lambda b: b.start_t_s)
    rows = []
    for bid, b in enumerate(chosen, start=1):
        lo, hi = np.searchsorted(t, [b.start_t_s, b.end_t_s])
        start, end = np.searchsorted(world_t, [b.start_t_s, b.end_t_s])
        end = min(int(end), len(world_t) - 1)
        rows.append(
            [
                bid,
                float(b.start_t_s),
                float(b.end_t_s - b.start_t_s),
                float(b.end_t_s),
                int(start),
                (int(start) + end) // 2,
                end,
                float(b.confidence),
                " ".join(str(x) for x in response[lo:hi].tolist()),
                " ".join(str(x) for x in t[lo:hi].tolist()),
            ]
        )
    _write_csv(out / "blinks.csv", BLINK_HEADER, rows)
    report = {
        "history_length": BLINK_HISTORY_LENGTH_S,
        "onset_confidence_threshold": BLINK_ONSET_CONFIDENCE_THRESHOLD,
        "offset_confidence_threshold": BLINK_OFFSET_CONFIDENCE_THRESHOLD,
        "blinks_exported": len(rows),
    }
    with open(out / "blink_detection_report.csv", "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, delimiter=",", quoting=csv.QUOTE_NONE, escapechar="\\")
        writer.writerow(["key", "value"])
        writer.writerows(report.items())


# Player writes its Raw_Data_Exporter docstring (LGPL-3.0 text of pupil-labs/pupil) into this
# file. Readers never parse it, and gazelog is MIT-licensed, so the simulator writes a
# description of its own in the same place instead of copying Pupil Labs' text.
FIELD_INFO = (
    "\n"
    "    Files of this export (written by gazelog simulate, in Pupil Player's raw data export layout):\n"
    "    pupil_positions.csv - one row per pupil datum: the 2d detector's row and the pye3d row of each eye frame\n"
    "    gaze_positions.csv - one row per gaze datum; base_data lists '<pupil timestamp>-<eye id>'\n"
    "    fixations.csv - dispersion-duration fixations; duration in ms, dispersion in degrees\n"
    "    blinks.csv - blinks from the pupil confidence; duration in seconds\n"
    "    annotations.csv - annotation events; index is the closest world frame\n"
    "    world_timestamps.csv - world frame timestamps (Pupil time, seconds) and pts\n"
    "    Coordinates: norm_pos origin at the bottom left of the image; 3-D values in mm in camera coordinates.\n"
)

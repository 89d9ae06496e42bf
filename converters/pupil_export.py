"""A Pupil Player export folder (``<recording>/exports/NNN/``) as a :class:`SourceRecording`.

Reads the Raw Data Exporter's ``gaze_positions.csv`` and ``pupil_positions.csv``, the fixation,
blink and annotation exports, ``world_timestamps`` (``.npy`` before ``.csv``: the CSV keeps only
6 decimals) and ``export_info.csv``. Pupil time has no Unix epoch of its own: the anchor comes
from the recording two levels up, when the export still sits inside it.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc

from gazelog.converters.pupil import video_size
from gazelog.converters.pupil_csv import (
    Col,
    CsvTable,
    Generation,
    read_export_info,
    read_player_csv,
    read_world_timestamps,
    seconds_text,
)
from gazelog.converters.pupil_info import read_intrinsics, read_recording_info, recording_anchor
from gazelog.converters.source import (
    MAX_LISTED_PROBLEMS,
    ClockAnchor,
    ClockInfo,
    DeviceStream,
    DeviceVideo,
    Problems,
    SourceRecording,
    nominal_rate_hz,
)
from gazelog.errors import MissingFileError, SourceFormatError
from gazelog.formats.kinds import StreamKind, kind_spec
from gazelog.formats.mcap_io import CameraIntrinsics

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

DEVICE = "Pupil Labs Core"
VIDEO_DEVICE = "Pupil Labs Core world camera"
CLOCK_DESCRIPTION = "Pupil Capture time (monotonic, arbitrary epoch)"

GAZE_GENERATIONS = (
    Generation("Player >= 1.11", "gaze_timestamp", {"gaze_timestamp": "timestamp"}),
    Generation("Player 1.10", "world_timestamp", {"world_timestamp": "timestamp"}),
    Generation("Player <= 1.9", "timestamp", {"index": "world_index"}),
)
PUPIL_GENERATIONS = (
    Generation("Player >= 1.11", "pupil_timestamp", {"pupil_timestamp": "timestamp"}),
    Generation("Player 1.10", "world_timestamp", {"world_timestamp": "timestamp"}),
    Generation("Player <= 1.9", "timestamp", {"index": "world_index", "id": "eye_id"}),
)
_XYZ = "xyz"
GAZE_COLS = (
    Col("timestamp", "s_ns"),
    Col("confidence", "f8"),
    Col("norm_pos_x", "f8"),
    Col("norm_pos_y", "f8"),
    Col("base_data", "str", required=False),
    *(Col(f"gaze_point_3d_{a}", "f8", required=False) for a in _XYZ),
    *(Col(f"eye_center{e}_3d_{a}", "f8", required=False) for e in (0, 1) for a in _XYZ),
    *(Col(f"gaze_normal{e}_{a}", "f8", required=False) for e in (0, 1) for a in _XYZ),
)
PUPIL_COLS = (
    Col("timestamp", "s_ns"),
    Col("eye_id", "i8"),
    Col("confidence", "f8"),
    Col("norm_pos_x", "f8"),
    Col("norm_pos_y", "f8"),
    Col("diameter", "f8"),
    Col("method", "str", required=False),
    *(Col(n, "f8", required=False) for n in ("diameter_3d", "model_confidence", "theta", "phi")),
    *(Col(f"circle_3d_normal_{a}", "f8", required=False) for a in _XYZ),
)
FIXATION_COLS = (
    Col("start_timestamp", "s_ns"),
    Col("duration", "ms_ns"),
    Col("norm_pos_x", "f8"),
    Col("norm_pos_y", "f8"),
    Col("dispersion", "f8"),
    Col("confidence", "f8"),
    Col("method", "str", required=False),
    *(Col(f"gaze_point_3d_{a}", "f8", required=False) for a in _XYZ),
)
BLINK_COLS = (Col("start_timestamp", "s_ns"), Col("duration", "s_ns"), Col("confidence", "f8"))
ANNOTATION_COLS = (
    Col("index", "str", required=False),  # the closest world frame: known from the time
    Col("timestamp", "s_ns"),
    Col("label", "str"),
    Col("duration", "s_ns", required=False, empty_is_zero=True),
)


# -- helpers -------------------------------------------------------------------------------------
def _drop_duplicates(table: CsvTable, keys: Sequence[IntArray], column: str, what: str, problems: Problems) -> CsvTable:
    """Report (and drop) every row whose keys repeat an earlier row's."""
    if len(table) < 2:
        return table
    order = np.lexsort([np.arange(len(table)), *reversed(keys)])
    same = np.ones(len(table) - 1, dtype=np.bool_)
    for k in keys:
        same &= k[order][1:] == k[order][:-1]
    if not same.any():
        return table
    later, earlier = order[1:][same], order[:-1][same]
    first_of = dict(zip(later.tolist(), earlier.tolist(), strict=True))
    t = keys[-1]
    keep = np.ones(len(table), dtype=np.bool_)
    for r in sorted(first_of):
        e = first_of[r]
        while e in first_of:
            e = first_of[e]
        problems.bad(
            f"line {table.lines[r]}, column {table.source_name(column)!r}",
            found=f"{seconds_text(int(t[r]))} again (first on line {table.lines[e]})",
            expected=what,
        )
        keep[r] = False
    return table.select(keep)


def _stream(
    kind: StreamKind, participant: str, name: str, t: IntArray, cols: dict[str, Any], *, path: Path, **kw: Any
) -> DeviceStream:
    names = kind_spec(kind).column_names
    meta = {"source_file": path.name, **kw.pop("metadata", {})}
    return DeviceStream(
        kind,
        f"{participant}/{name}",
        f"{participant}/pupil",
        t,
        {n: cols[n] for n in names},
        DEVICE,
        participant=participant,
        metadata=meta,
        **kw,
    )


def _sorted(t: IntArray, cols: dict[str, Any]) -> tuple[IntArray, dict[str, Any]]:
    if len(t) < 2 or bool(np.all(np.diff(t) >= 0)):
        return t, cols
    order = np.argsort(t, kind="stable")
    return t[order], {k: [v[i] for i in order] if isinstance(v, list) else v[order] for k, v in cols.items()}


# -- per file ------------------------------------------------------------------------------------
def gaze_stream(path: Path, participant: str, problems: Problems, notes: list[str] | None = None) -> DeviceStream:
    """``gaze_positions.csv`` (any Player header generation) as a ``gaze`` stream."""
    table = read_player_csv(path, GAZE_COLS, problems, generations=GAZE_GENERATIONS)
    table = _drop_duplicates(table, [table.ints("timestamp")], "timestamp", "unique gaze timestamps", problems)
    t = table.ints("timestamp")
    cols: dict[str, Any] = {
        "confidence": table.floats("confidence"),
        "norm_x": table.floats("norm_pos_x"),
        "norm_y": table.floats("norm_pos_y"),
    }
    for a in _XYZ:
        cols[f"point_{a}_m"] = table.floats(f"gaze_point_3d_{a}") / 1000.0
    eyes = np.zeros(len(table), dtype=np.int64)
    base = pa.array(table.texts("base_data"), type=pa.string())
    for e in (0, 1):
        for a in _XYZ:
            cols[f"eye{e}_center_{a}_m"] = table.floats(f"eye_center{e}_3d_{a}") / 1000.0
            cols[f"eye{e}_normal_{a}"] = table.floats(f"gaze_normal{e}_{a}")
        # base_data tokens are "<pupil timestamp>-<eye id>"; the timestamp itself may be negative.
        used = pc.match_substring_regex(base, rf"-{e}(\s|$)").to_numpy(zero_copy_only=False)
        eyes |= np.asarray(used, dtype=np.int64) << e
    if not table.has("base_data") or not all(table.texts("base_data")):
        # Without base_data (Pupil Invisible, hand-trimmed files) the eye columns tell which eyes mapped.
        no_base = np.asarray(pc.equal(base, "").to_numpy(zero_copy_only=False), dtype=np.bool_)
        for e in (0, 1):
            eyes[no_base] |= np.isfinite(cols[f"eye{e}_center_x_m"][no_base]).astype(np.int64) << e
    cols["eyes"] = eyes
    t_sorted, cols = _sorted(t, cols)
    if notes is not None and t_sorted is not t:
        notes.append(f"{path.name}: rows are not in time order; sorted")
    return _stream(
        StreamKind.GAZE,
        participant,
        "gaze",
        t_sorted,
        cols,
        path=path,
        frame_id=f"{participant}/world_camera_optical",
        rate_hz=nominal_rate_hz(t_sorted),
        metadata={"header_generation": table.generation},
    )


def _is3d(table: CsvTable) -> BoolArray:
    if table.has("method"):
        return np.array(["3d" in m for m in table.texts("method")], dtype=np.bool_)
    return np.isfinite(table.floats("diameter_3d"))


def pupil_streams(path: Path, participant: str, problems: Problems) -> tuple[DeviceStream, ...]:
    """``pupil_positions.csv`` as ``pupil0``/``pupil1``: the 2d and 3d rows of each eye frame merged."""
    table = read_player_csv(path, PUPIL_COLS, problems, generations=PUPIL_GENERATIONS)
    eye = table.ints("eye_id")
    bad = ~np.isin(eye, (0, 1))
    for r in np.flatnonzero(bad).tolist():
        problems.bad(f"line {table.lines[r]}, column {table.source_name('eye_id')!r}", found=eye[r], expected="0 or 1")
    table = table.select(~bad)
    keys = [table.ints("eye_id"), _is3d(table).astype(np.int64), table.ints("timestamp")]
    table = _drop_duplicates(table, keys, "timestamp", "one 2d and one 3d row per eye and timestamp", problems)
    is3d, eye, t = _is3d(table), table.ints("eye_id"), table.ints("timestamp")
    method_of_row = table.texts("method")
    out = []
    for k in (0, 1):
        rows = np.flatnonzero(eye == k)
        if len(rows) == 0:
            continue
        times, inverse = np.unique(t[rows], return_inverse=True)
        # Each eye frame has a 2d row, a 3d row, or both (Player 2.0+); 1.x "3d c++" rows carry both parts.
        row2d = np.full(len(times), -1, dtype=np.int64)
        row3d = np.full(len(times), -1, dtype=np.int64)
        row2d[inverse[~is3d[rows]]] = rows[~is3d[rows]]
        row3d[inverse[is3d[rows]]] = rows[is3d[rows]]
        src2d = np.where(row2d >= 0, row2d, row3d)

        def part(name: str, src: IntArray) -> FloatArray:
            values = table.floats(name)
            out_: FloatArray = np.where(src >= 0, values[np.maximum(src, 0)], np.nan)
            return out_

        cols: dict[str, Any] = {
            "eye_id": np.full(len(times), k, dtype=np.int64),
            "confidence": part("confidence", src2d),
            "norm_x": part("norm_pos_x", src2d),
            "norm_y": part("norm_pos_y", src2d),
            "diameter_px": part("diameter", src2d),
            "diameter_3d_mm": part("diameter_3d", row3d),
            "model_confidence": part("model_confidence", row3d),
            "theta_rad": part("theta", row3d),
            "phi_rad": part("phi", row3d),
        }
        for a in _XYZ:
            cols[f"circle_normal_{a}"] = part(f"circle_3d_normal_{a}", row3d)
        methods = sorted({method_of_row[i] for i in rows.tolist()} - {""})
        out.append(
            _stream(
                StreamKind.PUPIL,
                participant,
                f"pupil{k}",
                times.astype(np.int64),
                cols,
                path=path,
                frame_id=f"{participant}/eye{k}_camera",
                rate_hz=nominal_rate_hz(times),
                metadata={"header_generation": table.generation, "methods": methods},
            )
        )
    return tuple(out)


def _durations(table: CsvTable, name: str, problems: Problems) -> CsvTable:
    d = table.ints(name)
    for r in np.flatnonzero(d < 0).tolist():
        where = f"line {table.lines[r]}, column {name!r}"
        problems.bad(where, found=seconds_text(int(d[r])), expected="a duration >= 0")
    return table.select(d >= 0)


def fixation_stream(path: Path, participant: str, problems: Problems) -> DeviceStream:
    """``fixations.csv`` (duration in ms, dispersion in degrees) as a ``fixation`` stream."""
    table = _durations(read_player_csv(path, FIXATION_COLS, problems), "duration", problems)
    cols: dict[str, Any] = {
        "duration_ns": table.ints("duration"),
        "confidence": table.floats("confidence"),
        "norm_x": table.floats("norm_pos_x"),
        "norm_y": table.floats("norm_pos_y"),
        "dispersion_deg": table.floats("dispersion"),
    }
    for a in _XYZ:
        cols[f"point_{a}_m"] = table.floats(f"gaze_point_3d_{a}") / 1000.0
    t, cols = _sorted(table.ints("start_timestamp"), cols)
    methods = sorted(set(table.texts("method")) - {""})
    frame, meta = f"{participant}/world_camera_optical", {"methods": methods}
    return _stream(StreamKind.FIXATION, participant, "fixations", t, cols, path=path, frame_id=frame, metadata=meta)


def blink_stream(path: Path, participant: str, problems: Problems) -> DeviceStream:
    """``blinks.csv`` (duration in seconds) as a ``blink`` stream."""
    table = _durations(read_player_csv(path, BLINK_COLS, problems), "duration", problems)
    cols = {"duration_ns": table.ints("duration"), "confidence": table.floats("confidence")}
    t, cols = _sorted(table.ints("start_timestamp"), cols)
    return _stream(StreamKind.BLINK, participant, "blinks", t, cols, path=path)


def annotation_stream(path: Path, participant: str, problems: Problems) -> DeviceStream:
    """``annotations.csv`` as an ``event`` stream (category ``annotation``; custom columns in the payload)."""
    table = read_player_csv(path, ANNOTATION_COLS, problems, extra_text=True)
    table = _durations(table, "duration", problems) if table.has("duration") else table
    duration = table.ints("duration") if table.has("duration") else np.zeros(len(table), dtype=np.int64)
    extras = {c: table.texts(c) for c in table.extra}
    payload = [json.dumps({c: v[i] for c, v in extras.items()}, ensure_ascii=False) for i in range(len(table))]
    cols: dict[str, Any] = {
        "duration_ns": duration,
        "category": ["annotation"] * len(table),
        "label": table.texts("label"),
        "payload_json": payload,
    }
    t, cols = _sorted(table.ints("timestamp"), cols)
    meta = {"custom_fields": list(table.extra)}
    return _stream(StreamKind.EVENT, participant, "annotations", t, cols, path=path, metadata=meta)


def _world_video(
    folder: Path,
    recording: Path | None,
    participant: str,
    times: tuple[IntArray, IntArray],
    *,
    first_frame: int,
    warnings: list[str],
) -> DeviceVideo:
    t, index = times
    own = folder / "world.mp4"
    path = own if own.is_file() or recording is None else recording / "world.mp4"
    if path != own:
        # The export's timestamps cover its (maybe trimmed) range; the recording's video starts at frame 0.
        index = index + first_frame
    size = video_size(path)
    if size is None and not path.is_file():
        warnings.append(f"no world video at {path} (its frame times are kept)")
    elif size is None:
        warnings.append(f"{path}: the video cannot be opened to read its size")
    intrinsics: CameraIntrinsics | None = None
    if recording is not None:
        intrinsics = read_intrinsics(recording / "world.intrinsics", size)
    if size is None and intrinsics is not None:
        size = (intrinsics.width_px, intrinsics.height_px)
    width, height = size or (0, 0)
    return DeviceVideo(
        f"{participant}/world",
        f"{participant}/pupil",
        path,
        t,
        index,
        width,
        height,
        VIDEO_DEVICE,
        f"{participant}/world_camera_optical",
        participant=participant,
        rate_hz=nominal_rate_hz(t),
        intrinsics=intrinsics,
        gaze_stream=f"{participant}/gaze",
    )


# -- the folder ----------------------------------------------------------------------------------
DATA_FILES = ("gaze_positions.csv", "pupil_positions.csv", "fixations.csv", "blinks.csv", "annotations.csv")
DATA_ROLES = frozenset(n.removesuffix(".csv") for n in DATA_FILES)


def _read_data_file(path: Path, participant: str, problems: Problems, warnings: list[str]) -> tuple[DeviceStream, ...]:
    return _read_data_file_as(path, path.name, participant, problems, warnings)


def _recording_folder(folder: Path) -> Path | None:
    """The recording an export sits in (``<recording>/exports/NNN``), by the folder layout."""
    return folder.parent.parent if folder.parent.name == "exports" else None


def _meta_file(recording: Path | None) -> Path | None:
    if recording is None:
        return None
    return next((recording / n for n in ("info.player.json", "info.csv") if (recording / n).is_file()), None)


def _anchor(
    recording: Path | None, clock: str, metadata: dict[str, Any], files: list[tuple[Path, str]], warnings: list[str]
) -> ClockAnchor | None:
    meta_file = _meta_file(recording)
    if recording is None or meta_file is None:
        where = (
            "not inside its Pupil recording (<recording>/exports/NNN)"
            if recording is None
            else f"in {recording}, which has no info.player.json or info.csv"
        )
        warnings.append(f"the export is {where}: no Unix time anchor")
        return None
    info = read_recording_info(recording)
    files.append((meta_file, "recording_info"))
    metadata["recording"] = {
        "name": info.recording_name,
        "uuid": info.uuid,
        "software": info.software,
        "software_version": info.software_version,
    }
    anchor = recording_anchor(info, clock)
    if anchor is None:
        warnings.append(f"{meta_file.name} has no start times: no Unix time anchor")
    return anchor


def read_pupil_export(folder: str | Path, *, participant: str, lenient: bool = False) -> SourceRecording:
    """Convert one Pupil Player export folder; bad records raise, or with ``lenient`` are skipped and counted."""
    folder = Path(folder)
    if not folder.is_dir():
        raise MissingFileError("no Pupil Player export folder here", path=folder)
    clock = f"{participant}/pupil"
    all_problems: list[Problems] = []
    warnings: list[str] = []
    files: list[tuple[Path, str]] = []
    metadata: dict[str, Any] = {"participant": participant}

    def problems(path: Path) -> Problems:
        all_problems.append(Problems(path, lenient))
        return all_problems[-1]

    info = folder / "export_info.csv"
    if info.is_file():
        metadata.update(read_export_info(info, problems(info)))
        files.append((info, "export_info"))
    else:
        warnings.append("no export_info.csv: the Player version and export range are unknown")

    streams: list[DeviceStream] = []
    for name in DATA_FILES:
        path = folder / name
        if path.is_file():
            files.append((path, name.removesuffix(".csv")))
            streams.extend(s for s in _read_data_file(path, participant, problems(path), warnings) if s.count)
        elif name == "gaze_positions.csv":
            warnings.append("no gaze_positions.csv: the export has no gaze (run Player's Raw Data Exporter)")

    videos: list[DeviceVideo] = []
    recording = _recording_folder(folder)
    world = next((folder / n for n in ("world_timestamps.npy", "world_timestamps.csv") if (folder / n).is_file()), None)
    if world is None and not any(role in DATA_ROLES for _, role in files):
        raise SourceFormatError(
            folder,
            location="folder",
            found=f"none of {', '.join(DATA_FILES)} or world_timestamps.npy/.csv",
            expected="a Pupil Player export folder (<recording>/exports/NNN)",
        )
    if world is not None:
        files.append((world, "world_timestamps"))
        times = read_world_timestamps(world, problems(world))
        first = int(metadata.get("export_frame_range", [0])[0])
        videos.append(_world_video(folder, recording, participant, times, first_frame=first, warnings=warnings))
        if recording is not None and videos[0].intrinsics is not None:
            files.append((recording / "world.intrinsics", "world_intrinsics"))
    anchor = _anchor(recording, clock, metadata, files, warnings)

    listed = [entry for p in all_problems for entry in p.listed]
    return SourceRecording(
        path=folder,
        kind="pupil_export",
        clocks=(ClockInfo(clock, CLOCK_DESCRIPTION),),
        streams=tuple(streams),
        videos=tuple(videos),
        anchors=() if anchor is None else (anchor,),
        files=tuple(files),
        metadata=metadata,
        skipped=sum(p.skipped for p in all_problems),
        problems=tuple(listed[:MAX_LISTED_PROBLEMS]),
        warnings=tuple(warnings),
    )


#: Single Player CSVs by what their name contains (users rename them: ``VOR_gaze_positions.csv``).
_FILE_KINDS = (
    ("gaze_positions", "gaze_positions.csv"),
    ("pupil_positions", "pupil_positions.csv"),
    ("fixations", "fixations.csv"),
    ("blinks", "blinks.csv"),
    ("annotations", "annotations.csv"),
)


def read_player_file(path: str | Path, *, participant: str, lenient: bool = False) -> SourceRecording:
    """Convert one Player CSV on its own (found by what its name contains); no anchor, no video."""
    path = Path(path)
    if not path.is_file():
        raise MissingFileError("no such Pupil Player CSV", path=path)
    standard = next((std for key, std in _FILE_KINDS if key in path.name), None)
    if standard is None:
        raise SourceFormatError(
            path,
            location="file name",
            found=repr(path.name),
            expected="a Player export CSV whose name contains " + ", ".join(k for k, _ in _FILE_KINDS),
        )
    problems = Problems(path, lenient)
    warnings = ["a single Player CSV: no Unix time anchor, no world video"]
    streams = _read_data_file_as(path, standard, participant, problems, warnings)
    return SourceRecording(
        path=path,
        kind="pupil_export",
        clocks=(ClockInfo(f"{participant}/pupil", CLOCK_DESCRIPTION),),
        streams=tuple(s for s in streams if s.count),
        files=((path, standard.removesuffix(".csv")),),
        metadata={"participant": participant, "file_kind": standard},
        skipped=problems.skipped,
        problems=tuple(problems.listed),
        warnings=tuple(warnings),
    )


def _read_data_file_as(
    path: Path, standard: str, participant: str, problems: Problems, warnings: list[str]
) -> tuple[DeviceStream, ...]:
    if standard == "gaze_positions.csv":
        return (gaze_stream(path, participant, problems, warnings),)
    if standard == "pupil_positions.csv":
        return pupil_streams(path, participant, problems)
    if standard == "fixations.csv":
        return (fixation_stream(path, participant, problems),)
    if standard == "blinks.csv":
        return (blink_stream(path, participant, problems),)
    return (annotation_stream(path, participant, problems),)

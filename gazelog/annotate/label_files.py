"""Manual and imported gaze-cue labels of world-video frames: label CSVs and Pupil annotations.

Three sources give frame spans labelled with a :class:`~gazelog.cues.GazeCue`:

* :func:`read_label_csv`: a plain CSV of frame ranges written by people or other tools;
* :func:`read_player_annotations`: Pupil Player's export ``annotations.csv``;
* :func:`read_capture_annotations`: Pupil Capture's ``annotation.pldata`` (hotkeys pressed while
  recording), read with :func:`gazelog.converters.pupil_pldata.read_pldata`.

Frame ranges are half-open (``[start_frame, stop_frame)``) world-video frame indices. A span
without a stop (``stop_frame=None``) holds its cue until the next span of the same participant
and session starts (sample and hold), or to the end of the video. :func:`spans_to_frames`
turns spans into one label per frame. Every reader checks the whole file when it opens it; a
problem raises :class:`~gazelog.errors.SourceFormatError` naming the file, the line (or
record) and column, what was found and what was expected.
"""

from __future__ import annotations

import csv
import enum
import io
import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from gazelog.converters.pupil_csv import Col, read_player_csv, seconds_text
from gazelog.converters.pupil_pldata import load_timestamps, read_pldata
from gazelog.converters.source import Problems
from gazelog.cues import GazeCue, parse_cue
from gazelog.errors import InvalidDataError, MissingFileError, SourceFormatError
from gazelog.timebase import NS_PER_S, seconds_to_ns

IntArray = npt.NDArray[np.int64]
StrArray = npt.NDArray[np.str_]

#: Annotator of the spans read from Pupil Player's and Pupil Capture's annotation files.
PLAYER_ANNOTATOR = "pupil_player"
CAPTURE_ANNOTATOR = "pupil_capture"
#: The dtype of :func:`spans_to_frames`' result: wide enough for every cue value.
FRAME_LABEL_DTYPE = np.dtype(f"<U{max(len(c.value) for c in GazeCue)}")
_INT = re.compile(r"\+?[0-9]+")
_INT64_MAX = (1 << 63) - 1
_CUE_EXPECTED = (
    "a gaze cue: a value ("
    + ", ".join(c.value for c in GazeCue)
    + '), a display name such as "Other\'s Hand" or a hotkey digit 1-9'
)


class LabelFileKind(enum.StrEnum):
    """Which reader made a :class:`LabelFile` (the members are ``str``: ``kind == "csv"`` holds)."""

    CSV = "csv"
    PLAYER_CSV = "player_csv"
    CAPTURE_PLDATA = "capture_pldata"


class LabelSpan(NamedTuple):
    """Frames ``[start_frame, stop_frame)`` of one participant's world video in one session, labelled ``cue``."""

    start_frame: int
    #: Exclusive; ``None`` holds the cue until the next span of the same participant and session
    #: starts, or to the end of the video.
    stop_frame: int | None
    cue: GazeCue
    participant: str | None
    session: str | None
    annotator: str


class LabelFile(NamedTuple):
    """The spans of one label file, in file order, and the entries that were not cues."""

    path: Path
    spans: tuple[LabelSpan, ...]
    #: (line or record number, text) of each entry whose label is no cue (a trial marker such as ``handover``).
    skipped: tuple[tuple[int, str], ...]
    kind: LabelFileKind


# -- plain label CSV ------------------------------------------------------------------------------------------
REQUIRED_COLUMNS = ("start_frame", "stop_frame", "cue")
OPTIONAL_COLUMNS = ("session", "participant", "annotator")


def read_label_csv(path: str | Path) -> LabelFile:
    """A CSV of labelled frame ranges, one span a row.

    UTF-8 (a BOM is allowed) with a header row. Columns, in any order and with header names
    matched case-insensitively: ``start_frame`` (an integer >= 0), ``stop_frame`` (an integer
    > ``start_frame``, exclusive) and ``cue`` (anything :func:`~gazelog.cues.parse_cue` accepts)
    are required; ``session``, ``participant`` and ``annotator`` are optional (an empty cell is
    ``None``; the annotator defaults to the file's stem). Another column is an error (a typo
    would otherwise drop data silently), and so are a text that is no cue and two overlapping
    spans of the same session and participant. Blank lines are ignored.
    """
    path = Path(path)
    rows = _csv_rows(path)
    if not rows:
        raise SourceFormatError(
            path, location="line 1", found="an empty file", expected=f"a header row with {', '.join(REQUIRED_COLUMNS)}"
        )
    header_line, header = rows[0]
    where = f"line {header_line} (header)"
    index: dict[str, int] = {}
    names: dict[str, str] = {}
    for i, raw in enumerate(header):
        name = raw.strip()
        key = name.casefold()
        if key not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
            raise SourceFormatError(
                path,
                location=f"{where}, column {i + 1}",
                found=f"unknown column {name!r}" if name else "an empty column name",
                expected=f"only the columns {', '.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)}",
            )
        if key in index:
            raise SourceFormatError(
                path,
                location=f"{where}, column {i + 1}",
                found=f"column {name!r} again (first as column {index[key] + 1})",
                expected="each column once",
            )
        index[key], names[key] = i, name
    missing = [c for c in REQUIRED_COLUMNS if c not in index]
    if missing:
        raise SourceFormatError(
            path,
            location=where,
            found=f"no column {', '.join(repr(m) for m in missing)} in {','.join(header)[:120]!r}",
            expected=f"the columns {', '.join(REQUIRED_COLUMNS)} (and optionally {', '.join(OPTIONAL_COLUMNS)})",
        )
    spans: list[LabelSpan] = []
    lines: list[int] = []
    for number, row in rows[1:]:
        # Spreadsheets pad rows with empty cells: those beyond the header are dropped.
        fields = row[: len(header)] if not any(f.strip() for f in row[len(header) :]) else row
        if len(fields) != len(header):
            raise SourceFormatError(
                path,
                location=f"line {number}",
                found=f"{len(fields)} fields",
                expected=f"{len(header)} comma-separated fields, as in the header",
            )

        cells = {key: fields[i].strip() for key, i in index.items()}
        where_of = {key: f"line {number}, column {name!r}" for key, name in names.items()}
        start = _frame_cell(path, where_of["start_frame"], cells["start_frame"], "an integer frame index >= 0")
        stop = _frame_cell(path, where_of["stop_frame"], cells["stop_frame"], "an integer frame index > start_frame")
        if stop <= start:
            raise SourceFormatError(
                path,
                location=where_of["stop_frame"],
                found=f"{stop} (start_frame is {start})",
                expected="a stop frame > start_frame (the range is [start_frame, stop_frame))",
            )
        text = cells["cue"]
        cue = parse_cue(text)
        if cue is None:
            raise SourceFormatError(
                path, location=where_of["cue"], found=repr(text) if text else "an empty cell", expected=_CUE_EXPECTED
            )
        spans.append(
            LabelSpan(
                start,
                stop,
                cue,
                participant=cells.get("participant") or None,
                session=cells.get("session") or None,
                annotator=cells.get("annotator") or path.stem,
            )
        )
        lines.append(number)
    _check_overlaps(path, spans, lines, names)
    return LabelFile(path, tuple(spans), (), LabelFileKind.CSV)


def _csv_rows(path: Path) -> list[tuple[int, list[str]]]:
    """(first line number, fields) of each non-blank CSV record."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise MissingFileError("no such label file", path=path) from None
    except OSError as exc:
        raise SourceFormatError(path, location="file", found=str(exc), expected="a readable file") from None
    data = data.removeprefix(b"\xef\xbb\xbf")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        bad = data[exc.start : exc.end]
        raise SourceFormatError(
            path, location=f"line {line}", found=f"invalid UTF-8 {bad!r}", expected="UTF-8 text"
        ) from None
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    out: list[tuple[int, list[str]]] = []
    first = 1
    while True:
        try:
            fields = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            raise SourceFormatError(
                path, location=f"line {first}", found=f"malformed CSV ({exc})", expected="comma-separated values"
            ) from None
        if any(f.strip() for f in fields):
            out.append((first, fields))
        first = reader.line_num + 1
    return out


def _frame_cell(path: Path, location: str, text: str, expected: str) -> int:
    if not text:
        raise SourceFormatError(path, location=location, found="an empty cell", expected=expected)
    if _INT.fullmatch(text) is None or int(text) > _INT64_MAX:
        raise SourceFormatError(path, location=location, found=repr(text), expected=expected)
    return int(text)


def _check_overlaps(path: Path, spans: list[LabelSpan], lines: list[int], names: dict[str, str]) -> None:
    groups: dict[tuple[str | None, str | None], list[int]] = {}
    for i, s in enumerate(spans):
        groups.setdefault((s.session, s.participant), []).append(i)
    for (session, participant), members in groups.items():
        members.sort(key=lambda i: (spans[i].start_frame, lines[i]))
        reach = members[0]  # the span seen so far that ends last
        for i in members[1:]:
            if spans[i].start_frame < _stop(spans[reach]):
                early, late = sorted((reach, i), key=lambda j: lines[j])
                who = f"session {session!r}, participant {participant!r}"
                raise SourceFormatError(
                    path,
                    location=f"line {lines[late]}, column {names['start_frame']!r}",
                    found=(
                        f"frames {_range(spans[late])} of {who}, which overlap frames {_range(spans[early])} "
                        f"on line {lines[early]}"
                    ),
                    expected="spans of one session and participant that do not overlap",
                )
            if _stop(spans[i]) > _stop(spans[reach]):
                reach = i


def _stop(s: LabelSpan) -> int:
    # A label CSV's spans always have a stop; a held span reaches as far as can be.
    return _INT64_MAX if s.stop_frame is None else s.stop_frame


def _range(s: LabelSpan) -> str:
    return f"[{s.start_frame}, {'end' if s.stop_frame is None else s.stop_frame})"


# -- Pupil Player's annotations.csv -------------------------------------------------------------------------
ANNOTATION_COLS = (
    Col("index", "i8"),
    Col("timestamp", "s_ns"),
    Col("label", "str"),
    Col("duration", "s_ns", required=False, empty_is_zero=True),
)


def read_player_annotations(path: str | Path, world_timestamps_s: npt.ArrayLike | None = None) -> LabelFile:
    """Pupil Player's export ``annotations.csv`` (``index,timestamp,label,duration`` and custom columns).

    ``index`` is the world frame closest to ``timestamp`` (Pupil time, s), ``duration`` is in
    seconds. Each annotation whose label :func:`~gazelog.cues.parse_cue` accepts becomes a span;
    the others (trial markers) are listed in ``skipped`` with their line numbers.

    Without ``world_timestamps_s``, or with a duration of 0, a span starts at ``index`` and holds
    (``stop_frame=None``). With the world timestamps (the whole recording's
    ``world_timestamps.npy``, not a trimmed export's: ``index`` counts the recording's frames),
    each ``index`` is checked against its timestamp (it may be off by one frame at most), and an
    annotation with a duration covers the frames whose timestamps lie in
    ``[timestamp, timestamp + duration]``; when no frame does, it covers the frame ``index``.
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError("no such annotations file", path=path)
    table = read_player_csv(path, ANNOTATION_COLS, Problems(path))
    index, t_ns, labels = table.ints("index"), table.ints("timestamp"), table.texts("label")
    duration = table.ints("duration") if table.has("duration") else np.zeros(len(table), dtype=np.int64)
    lines = table.lines.tolist()
    col = {c.name: table.source_name(c.name) for c in ANNOTATION_COLS}
    world = None if world_timestamps_s is None else _world_ns(world_timestamps_s)
    spans: list[LabelSpan] = []
    skipped: list[tuple[int, str]] = []
    for r, line in enumerate(lines):
        frame, t, d = int(index[r]), int(t_ns[r]), int(duration[r])
        if frame < 0 or (world is not None and frame >= len(world)):
            size = "" if world is None else f" < {len(world)} (the world timestamps given)"
            raise SourceFormatError(
                path,
                location=f"line {line}, column {col['index']!r}",
                found=frame,
                expected=f"a frame index >= 0{size}",
            )
        if d < 0:
            raise SourceFormatError(
                path,
                location=f"line {line}, column {col['duration']!r}",
                found=f"{seconds_text(d)} s",
                expected="a duration >= 0 s",
            )
        if world is not None:
            closest = _closest(world, t)
            if abs(closest - frame) > 1:
                raise SourceFormatError(
                    path,
                    location=f"line {line}, column {col['index']!r}",
                    found=f"frame {frame}, but the world frame closest to timestamp {seconds_text(t)} s is {closest}",
                    expected=(
                        "the index of the world frame closest to the timestamp (pass the whole recording's "
                        "world timestamps, not those of a trimmed export)"
                    ),
                )
        cue = parse_cue(labels[r])
        if cue is None:
            skipped.append((line, labels[r]))
            continue
        start, stop = frame, None
        if world is not None and d > 0:
            first = int(np.searchsorted(world, t, side="left"))
            after = int(np.searchsorted(world, t + d, side="right"))
            start, stop = (first, after) if after > first else (frame, frame + 1)
        spans.append(LabelSpan(start, stop, cue, None, None, PLAYER_ANNOTATOR))
    return LabelFile(path, tuple(spans), tuple(skipped), LabelFileKind.PLAYER_CSV)


def _closest(world: IntArray, t: int) -> int:
    """The frame closest in time (ties go to the later frame, as Player's ``find_closest``)."""
    i = int(np.searchsorted(world, t))
    if i == 0:
        return 0
    if i == len(world):
        return len(world) - 1
    return i - 1 if t - int(world[i - 1]) < int(world[i]) - t else i


# -- Pupil Capture's annotation.pldata ----------------------------------------------------------------------
ANNOTATION_PLDATA = "annotation.pldata"
WORLD_TIMESTAMPS = "world_timestamps.npy"


def read_capture_annotations(
    recording_folder: str | Path, world_timestamps_s: npt.ArrayLike | None = None
) -> LabelFile:
    """The annotations of a Pupil Capture recording (``annotation.pldata`` + ``annotation_timestamps.npy``).

    Each record is ``{"topic": "annotation", "label", "timestamp", "duration", ...custom keys}``.
    An annotation starts at the world frame whose timestamp is the last one <= its timestamp
    (clamped to the first and last frame). With a duration > 0 it covers the frames up to the
    last one whose timestamp is <= ``timestamp + duration`` (at least its first frame);
    with a duration of 0 (or none) it holds (``stop_frame=None``). Labels that are no cue are
    listed in ``skipped`` with their record numbers.

    ``world_timestamps_s`` defaults to the folder's ``world_timestamps.npy``; they must increase
    strictly (a recording with a clock reset cannot be mapped to frames this way).
    """
    folder = Path(recording_folder)
    if not folder.is_dir():
        raise SourceFormatError(
            folder, location="folder", found="not a directory", expected="a Pupil Capture recording folder"
        )
    path = folder / ANNOTATION_PLDATA
    if not path.is_file():
        raise MissingFileError(f"no {ANNOTATION_PLDATA} in the recording folder", path=folder)
    if world_timestamps_s is None:
        ts_path = folder / WORLD_TIMESTAMPS
        if not ts_path.is_file():
            raise MissingFileError(f"no {WORLD_TIMESTAMPS} (pass world_timestamps_s)", path=folder)
        world = _world_ns(load_timestamps(ts_path), path=ts_path)
    else:
        world = _world_ns(world_timestamps_s)
    pl = read_pldata(path, _datum, Problems(path))
    spans: list[LabelSpan] = []
    skipped: list[tuple[int, str]] = []
    for record, t, datum in zip(pl.record.tolist(), pl.t_ns.tolist(), pl.rows, strict=True):
        label = datum.get("label")
        if not isinstance(label, str):
            raise SourceFormatError(
                path, location=f"record {record}, field 'label'", found=repr(label), expected="a text label"
            )
        d = _duration_ns(path, record, datum.get("duration"))
        cue = parse_cue(label)
        if cue is None:
            skipped.append((record, label))
            continue
        start = min(max(int(np.searchsorted(world, t, side="right")) - 1, 0), len(world) - 1)
        stop = None
        if d > 0:
            stop = max(int(np.searchsorted(world, t + d, side="right")), start + 1)
        spans.append(LabelSpan(start, stop, cue, None, None, CAPTURE_ANNOTATOR))
    return LabelFile(path, tuple(spans), tuple(skipped), LabelFileKind.CAPTURE_PLDATA)


def _datum(topic: str, d: dict[str, Any]) -> dict[str, Any]:
    return d


def _duration_ns(path: Path, record: int, value: Any) -> int:
    if value is None:
        return 0
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
        raise SourceFormatError(
            path, location=f"record {record}, field 'duration'", found=repr(value), expected="a duration >= 0 s"
        )
    return round(value * NS_PER_S)


def _world_ns(values: npt.ArrayLike, *, path: Path | None = None) -> IntArray:
    """World frame times as int ns; they must be finite and strictly increasing."""

    def bad(i: int | None, found: str, expected: str) -> Exception:
        if path is not None:
            return SourceFormatError(
                path, location="array" if i is None else f"index {i}", found=found, expected=expected
            )
        return InvalidDataError("world_timestamps_s" + ("" if i is None else f"[{i}]"), found=found, expected=expected)

    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise bad(None, f"{type(values).__name__} ({exc})", "a 1-D array of float seconds") from None
    if arr.ndim != 1 or len(arr) == 0:
        raise bad(None, f"shape {arr.shape}", "a 1-D array of float seconds with at least one frame")
    nonfinite = np.flatnonzero(~np.isfinite(arr))
    if len(nonfinite):
        i = int(nonfinite[0])
        raise bad(i, repr(float(arr[i])), "a finite time in seconds")
    ns = seconds_to_ns(arr)
    back = np.flatnonzero(np.diff(ns) <= 0)
    if len(back):
        i = int(back[0]) + 1
        raise bad(
            i,
            f"{float(arr[i])!r} s after {float(arr[i - 1])!r} s",
            "strictly increasing world frame times (no repeated frame, no clock reset)",
        )
    return ns


# -- spans to one label per frame ---------------------------------------------------------------------------
def spans_to_frames(spans: Iterable[LabelSpan], n_frames: int) -> StrArray:
    """One cue value per frame of a video with ``n_frames`` frames (``""`` where no span labels it).

    The spans are taken to be of one video (one participant in one session; their
    ``participant`` and ``session`` fields are not looked at, so group them first). A later span (in the order
    given) overwrites an earlier one where they overlap; a span with ``stop_frame=None`` holds
    until the next span's start (in frame order: the smallest start after its own) or the end.
    A span reaching beyond ``n_frames`` raises :class:`~gazelog.errors.InvalidDataError`.
    """
    if isinstance(n_frames, bool) or not isinstance(n_frames, int | np.integer) or n_frames < 0:
        raise InvalidDataError("n_frames", found=repr(n_frames), expected="an int >= 0")
    n = int(n_frames)
    items = list(spans)
    for i, s in enumerate(items):
        _check_span(i, s, n)
    starts = np.unique(np.asarray([s.start_frame for s in items], dtype=np.int64))
    out = np.full(n, "", dtype=FRAME_LABEL_DTYPE)
    for s in items:
        stop = s.stop_frame
        if stop is None:
            j = int(np.searchsorted(starts, s.start_frame, side="right"))
            stop = int(starts[j]) if j < len(starts) else n
        out[s.start_frame : stop] = s.cue.value
    return out


def _check_span(i: int, s: LabelSpan, n: int) -> None:
    where = f"spans[{i}]"
    if not isinstance(s.cue, GazeCue):
        raise InvalidDataError(f"{where}.cue", found=repr(s.cue), expected="a GazeCue")
    start, stop = s.start_frame, s.stop_frame
    if isinstance(start, bool) or not isinstance(start, int | np.integer) or start < 0:
        raise InvalidDataError(f"{where}.start_frame", found=repr(start), expected="an int >= 0")
    if stop is not None and (isinstance(stop, bool) or not isinstance(stop, int | np.integer) or stop <= start):
        raise InvalidDataError(f"{where}.stop_frame", found=repr(stop), expected=f"None or an int > {start}")
    if start >= n or (stop is not None and stop > n):
        raise InvalidDataError(
            f"{where} (frames {_range(s)})",
            found="frames beyond the video",
            expected=f"frames within the video's {n} frames [0, {n})",
        )

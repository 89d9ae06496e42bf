"""``gazelog label import``: labels from a file become a label source of the dataset.

What is read depends on what ``path`` is:

* a CSV whose header has ``index``, ``timestamp`` and ``label``: a Pupil Player annotation
  export (``annotations.csv``);
* any other CSV: a plain CSV of frame ranges (``start_frame, stop_frame, cue`` and optional
  ``session, participant, annotator``);
* a folder with ``annotation.pldata``: a Pupil Capture recording's annotations;
* a folder with ``<session>/<participant>_world.parquet``: a simulated study's ground truth
  (source kind ``truth``).

Pupil files belong to one participant of one session (``participant`` / ``session``, which
may be left out when the dataset leaves no choice). Their times are mapped to world frames
through the dataset's world-frame stream (Pupil time is its device clock).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from gazelog.annotate.compare import read_truth_frames
from gazelog.annotate.label_files import (
    LabelFile,
    LabelSpan,
    read_capture_annotations,
    read_label_csv,
    read_player_annotations,
    spans_to_frames,
)
from gazelog.annotate.store import (
    LabelKind,
    LabelRows,
    LabelStream,
    StreamRef,
    check_source_name,
    frame_stream_id,
    next_revision,
    write_labels,
)
from gazelog.annotate.streams import WorldFrames, read_world_frames
from gazelog.errors import InvalidDataError, SourceFormatError
from gazelog.formats.manifest import SessionInfo
from gazelog.formats.reader import DatasetReader


@dataclass(frozen=True)
class ImportResult:
    session: str
    participant: str
    frames_labelled: int
    skipped: int


def _is_player_csv(path: Path) -> bool:
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            header = next(csv.reader(f), [])
    except (UnicodeDecodeError, csv.Error):
        return False  # the label CSV reader reports what is wrong with it, with the line

    names = {h.strip().lower() for h in header}
    return {"index", "timestamp", "label"} <= names


def _one(what: str, given: str | None, choices: Sequence[str], hint: str) -> str:
    if given is not None:
        if given not in choices:
            raise InvalidDataError(what, found=repr(given), expected=f"one of {list(choices)}")
        return given
    if len(choices) != 1:
        raise InvalidDataError(what, found=f"no {what} given and {len(choices)} to choose from", expected=hint)
    return choices[0]


def _rows(frames: WorldFrames, cues: npt.NDArray[np.object_] | npt.NDArray[np.str_]) -> LabelRows:
    """Rows for the frames ``cues`` (indexed by frame index) labels."""
    fi = frames.frame_index
    inside = fi < len(cues)
    labelled = np.zeros(len(fi), dtype=bool)
    labelled[inside] = cues[fi[inside]] != ""
    n = int(labelled.sum())
    return LabelRows(
        frames.t_ns[labelled],
        fi[labelled],
        [str(c) for c in cues[fi[labelled]]],
        np.ones(n),
        np.full(n, np.nan),
        frames.t_device_ns[labelled],
    )


def _stream(
    info: SessionInfo,
    frames: WorldFrames,
    rows: LabelRows,
    *,
    participant: str,
    source: str,
    kind: LabelKind,
    annotator: str,
) -> LabelStream:
    st = info.stream(frames.stream)
    revision = next_revision(info, participant, source)
    ref = StreamRef(st.id, st.clock, st.device)
    return LabelStream(
        frame_stream_id(participant, source), participant, source, kind, annotator, revision, rows, ref, (st.id,)
    )


def import_labels(
    root: Path,
    path: Path,
    *,
    source: str,
    kind: LabelKind = LabelKind.IMPORTED,
    session: str | None = None,
    participant: str | None = None,
) -> list[ImportResult]:
    """Read ``path`` and store its labels as the label source ``source`` (replacing an older import)."""
    check_source_name(source)
    path = Path(path)
    if not path.exists():
        raise SourceFormatError(path, location="file", found="missing", expected="a label file or folder")
    with DatasetReader(root) as ds:
        sessions = [s.id for s in ds.sessions]
        if path.is_dir() and not (path / "annotation.pldata").is_file():
            return _import_truth(root, ds, path, source, session)
        if path.is_dir() or _is_player_csv(path):
            # A Pupil file says neither whose nor which session it is.
            sid = _one("session", session, sessions, "--session: the session the labels belong to")
            info = ds.session(sid)
            pid = _one("participant", participant, list(info.participants), "--participant: whose recording it is")
            frames = read_world_frames(ds, info, pid)
            if not np.array_equal(frames.frame_index, np.arange(len(frames.frame_index))):
                # Pupil's files number frames by position in world_timestamps; a gap would shift every label.
                raise InvalidDataError(
                    f"session {sid!r} stream {frames.stream!r}",
                    found="world frames with gaps in their frame indices",
                    expected="every frame of the recording, numbered 0, 1, 2, ... (as Pupil numbers them)",
                )
            world_s = frames.t_device_ns / 1e9
            lf = read_capture_annotations(path, world_s) if path.is_dir() else read_player_annotations(path, world_s)
            groups = {(sid, pid): list(lf.spans)}
        else:
            lf = read_label_csv(path)
            groups = _csv_groups(lf, sessions, session, participant, ds)
        streams: dict[str, list[LabelStream]] = {}
        results = []
        for (s, p), spans in groups.items():
            sinfo = ds.session(s)
            frames = read_world_frames(ds, sinfo, p)
            n = int(frames.frame_index.max()) + 1 if len(frames.frame_index) else 0
            cues = spans_to_frames(spans, n)
            rows = _rows(frames, cues)
            annotator = spans[0].annotator if spans else source
            streams.setdefault(s, []).append(
                _stream(sinfo, frames, rows, participant=p, source=source, kind=kind, annotator=annotator)
            )
            results.append(ImportResult(s, p, len(rows.t_ns), len(lf.skipped)))
    for s, group in streams.items():
        write_labels(root, s, group)
    return results


def _csv_groups(
    lf: LabelFile, sessions: Sequence[str], session: str | None, participant: str | None, ds: DatasetReader
) -> dict[tuple[str, str], list[LabelSpan]]:
    groups: dict[tuple[str, str], list[LabelSpan]] = {}
    for sp in lf.spans:
        s = sp.session or session
        s = _one("session", s, sessions, "a session column or --session")
        info = ds.session(s)
        p = _one(
            "participant",
            sp.participant or participant,
            list(info.participants),
            "a participant column or --participant",
        )
        groups.setdefault((s, p), []).append(sp)
    return groups


def _import_truth(root: Path, ds: DatasetReader, path: Path, source: str, session: str | None) -> list[ImportResult]:
    results = []
    for info in ds.sessions:
        if session is not None and info.id != session:
            continue
        if not (path / info.id).is_dir():
            raise SourceFormatError(
                path,
                location=f"folder {info.id}",
                found="missing",
                expected="a simulated study's truth folder (RAW/truth) with one folder per session",
            )
        streams = []
        for p in info.participants:
            if not any(s.participant == p and s.kind == "video_frame" for s in info.streams):
                continue
            frames = read_world_frames(ds, info, p)
            df = read_truth_frames(path, info.id, p)
            n = max(int(df["frame_index"].max()) + 1, int(frames.frame_index.max()) + 1)
            cues = np.full(n, "", dtype=object)
            cues[df["frame_index"].to_numpy()] = df["cue"].to_numpy()
            rows = _rows(frames, cues)
            streams.append(
                _stream(info, frames, rows, participant=p, source=source, kind=LabelKind.TRUTH, annotator="simulator")
            )
            results.append(ImportResult(info.id, p, len(rows.t_ns), 0))
        write_labels(root, info.id, streams)
    return results

"""What the annotation tool reads from the dataset: sessions, frame tables, and every label
source's labels as per-frame codes, cached until the manifest changes.

A commit (by this server at exit, or by ``gazelog label commit`` while it runs) replaces the
manifest by rename, so a changed ``(inode, size, mtime)`` of ``gazelog.json`` means a new
dataset state: the reader is reopened and the caches are dropped.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gazelog.annotate.store import (
    AUTO_SOURCE,
    TRUTH_SOURCE,
    LabelKind,
    check_source_name,
    frame_stream_id,
    label_sources,
    read_labels,
)
from gazelog.annotation_tool.codes import CodeArray, codes_from_values, empty_codes
from gazelog.annotation_tool.frames import (
    FrameGaze,
    FrameTable,
    fixation_ranges,
    frame_gaze,
    read_frame_table,
    world_stream,
)
from gazelog.errors import InvalidDataError, NotFoundError
from gazelog.formats.manifest import MANIFEST_NAME, SessionInfo
from gazelog.formats.reader import DatasetReader

RESERVED_SOURCES = (AUTO_SOURCE, TRUTH_SOURCE)


@dataclass(frozen=True)
class SourceTrack:
    """One label source's labels of one participant's frames."""

    source: str
    kind: LabelKind
    codes: CodeArray
    #: The stream's ``revision`` metadata (0 when the source has no stream for this participant).
    revision: int


def check_annotator(name: str, sources: dict[str, LabelKind]) -> str:
    """``name`` if it may own an annotation layer: a valid source name that is not reserved and
    not the name of an automatic, imported or truth source (:class:`InvalidDataError`)."""
    if not isinstance(name, str):
        raise InvalidDataError("annotator", found=repr(name), expected="a name (str)")
    check_source_name(name)
    if name in RESERVED_SOURCES:
        raise InvalidDataError("annotator", found=repr(name), expected=f"a name other than {list(RESERVED_SOURCES)}")
    kind = sources.get(name)
    if kind is not None and kind is not LabelKind.MANUAL:
        raise InvalidDataError(
            "annotator", found=f"{name!r}, the name of a {kind.value} label source", expected="a new or manual source"
        )
    return name


def _stamp(root: Path) -> tuple[int, int, int]:
    st = (root / MANIFEST_NAME).stat()
    return (st.st_ino, st.st_size, st.st_mtime_ns)


class DatasetIndex:
    """The dataset as the tool sees it (thread safe; one lock around the reader)."""

    def __init__(self, root: Path, sessions: Sequence[str] | None = None) -> None:
        self.root = Path(root)
        self._lock = threading.RLock()
        self._reader = DatasetReader(self.root)
        self._stamp = _stamp(self.root)
        known = [s.id for s in self._reader.sessions]
        for s in sessions or ():
            if s not in known:
                raise NotFoundError("session", s, available=known)
        self._only = tuple(sessions) if sessions else None
        self._frames: dict[tuple[str, str], FrameTable] = {}
        self._gaze: dict[tuple[str, str], FrameGaze] = {}
        self._fixations: dict[tuple[str, str], list[tuple[int, int]]] = {}
        self._tracks: dict[tuple[str, str], dict[str, SourceTrack]] = {}
        self._sources: dict[str, LabelKind] | None = None
        self.generation = 0

    def close(self) -> None:
        with self._lock:
            self._reader.close()

    def _fresh(self) -> DatasetReader:
        """The reader, reopened when the manifest changed since it was opened (call under the lock)."""
        stamp = _stamp(self.root)
        if stamp != self._stamp:
            self._reader.close()
            self._reader = DatasetReader(self.root)
            self._stamp = stamp
            self.generation += 1
            self._frames.clear()
            self._gaze.clear()
            self._fixations.clear()
            self._tracks.clear()
            self._sources = None
        return self._reader

    def refresh(self) -> int:
        """Reopen the dataset if it changed; the generation counts the changes seen."""
        with self._lock:
            self._fresh()
            return self.generation

    # -- sessions and frames --------------------------------------------------------------
    def sessions(self) -> list[SessionInfo]:
        with self._lock:
            ds = self._fresh()
            return [s for s in ds.sessions if self._only is None or s.id in self._only]

    def session(self, session: str) -> SessionInfo:
        with self._lock:
            ds = self._fresh()
            if self._only is not None and session not in self._only:
                raise NotFoundError("session", session, available=list(self._only))
            return ds.session(session)

    def participants(self, session: str) -> list[str]:
        """The session's participants that have a world video."""
        info = self.session(session)
        return [p for p in info.participants if world_stream(info, p) is not None]

    def _check(self, session: str, participant: str) -> SessionInfo:
        info = self.session(session)
        if participant not in info.participants or world_stream(info, participant) is None:
            raise NotFoundError(
                f"participant with a world video in session {session!r}",
                participant,
                available=self.participants(session),
            )
        return info

    def frames(self, session: str, participant: str) -> FrameTable:
        with self._lock:
            info = self._check(session, participant)
            key = (session, participant)
            if key not in self._frames:
                self._frames[key] = read_frame_table(self._reader, info, participant)
            return self._frames[key]

    def gaze(self, session: str, participant: str) -> FrameGaze:
        with self._lock:
            ft = self.frames(session, participant)
            key = (session, participant)
            if key not in self._gaze:
                self._gaze[key] = frame_gaze(self._reader, self.session(session), ft)
            return self._gaze[key]

    def fixations(self, session: str, participant: str) -> list[tuple[int, int]]:
        with self._lock:
            ft = self.frames(session, participant)
            key = (session, participant)
            if key not in self._fixations:
                self._fixations[key] = fixation_ranges(self._reader, self.session(session), ft)
            return self._fixations[key]

    # -- label sources ----------------------------------------------------------------------
    def sources(self) -> dict[str, LabelKind]:
        """Every label source of the dataset (all sessions) and its kind."""
        with self._lock:
            ds = self._fresh()
            if self._sources is None:
                self._sources = label_sources(ds)
            return dict(self._sources)

    def tracks(self, session: str, participant: str) -> dict[str, SourceTrack]:
        """Every label source with a frame-label stream for this participant, as codes per position."""
        with self._lock:
            ft = self.frames(session, participant)
            key = (session, participant)
            if key in self._tracks:
                return self._tracks[key]
            info = self.session(session)
            revisions = {
                st.id: int(st.metadata.get("revision", 0))
                for st in info.streams
                if st.id.startswith(f"{participant}/labels/")
            }
            kinds = label_sources(self._reader, session)
            names = [s for s in kinds if frame_stream_id(participant, s) in revisions]
            out: dict[str, SourceTrack] = {}
            if names:
                table = read_labels(self._reader, sources=names, sessions=[session])
                table = table[table["participant"] == participant]
                for name in names:
                    rows = table[table["source"] == name]
                    pos, ok = ft.positions(rows["frame_index"].to_numpy(np.int64))
                    # Labels of frame indices the stream does not have cannot be shown or edited.
                    codes = codes_from_values(list(rows["cue"].to_numpy()[ok]), ft.n, pos[ok])
                    out[name] = SourceTrack(name, kinds[name], codes, revisions[frame_stream_id(participant, name)])
            self._tracks[key] = out
            return out

    # -- what a layer starts from (gazelog.annotation_tool.journal.LayerBase) --------------
    def frame_count(self, session: str, participant: str) -> int:
        return self.frames(session, participant).n

    def committed_codes(self, session: str, participant: str, annotator: str) -> CodeArray:
        """The dataset's labels of the source ``annotator`` for this participant (none: all unlabelled)."""
        track = self.tracks(session, participant).get(annotator)
        if track is None:
            return empty_codes(self.frame_count(session, participant))
        return track.codes.copy()

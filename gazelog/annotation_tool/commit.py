"""Commit: the journal's pending layers become the dataset's manual label sources.

For every layer with entries after its last commit, its state (unlabelled frames left out) is
written as the stream ``<participant>/labels/<annotator>`` (kind ``manual``, score 1, angle
NaN, one row per labelled frame at the frame's time), all layers of a session in one
:func:`gazelog.annotate.store.write_labels` call (one atomic session update). Then the
commits are recorded in the journal, which moves each layer's base to what was written and
closes its undo history.

The order makes a crash harmless: the labels are written first, the commit rows second. A
crash in between leaves entries that the next commit writes again, and replaying them on the
labels they produced gives the same labels (an edit *assigns* cues to a range, so applying
the same entries twice changes nothing).

A layer whose state equals what the dataset already holds (say, an edit and its undo) is
not written; a layer whose every label was erased writes an *empty* stream when the dataset
holds labels of that source for the participant (so the erasure is kept), and nothing when
it holds none. Either way the commit is recorded.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gazelog.annotate.store import (
    LabelKind,
    LabelRows,
    LabelStream,
    StreamRef,
    frame_stream_id,
    next_revision,
    write_labels,
)
from gazelog.annotation_tool.codes import CUES
from gazelog.annotation_tool.journal import Journal, LayerKey, LayerView, journal_path
from gazelog.annotation_tool.tracks import DatasetIndex, check_annotator


@dataclass(frozen=True)
class CommitResult:
    session: str
    participant: str
    annotator: str
    #: Frames labelled in the committed layer.
    frames_labelled: int
    #: The journal revision committed through.
    through_revision: int
    #: The label stream's revision written, or 0 when nothing had to be written.
    source_revision: int

    @property
    def written(self) -> bool:
        return self.source_revision > 0


def _stream(index: DatasetIndex, view: LayerView, revision: int) -> LabelStream:
    key = view.key
    ft = index.frames(key.session, key.participant)
    labelled = np.flatnonzero(view.codes >= 0)
    n = len(labelled)
    rows = LabelRows(
        t_ns=ft.t_ns[labelled],
        frame_index=ft.frame_index[labelled],
        cue=[CUES[int(c)].value for c in view.codes[labelled]],
        score=np.ones(n),
        angle_deg=np.full(n, np.nan),
        t_device_ns=ft.t_device_ns[labelled],
    )
    return LabelStream(
        id=frame_stream_id(key.participant, key.annotator),
        participant=key.participant,
        source=key.annotator,
        kind=LabelKind.MANUAL,
        annotator=key.annotator,
        revision=revision,
        rows=rows,
        refers_to=StreamRef(stream=ft.stream, clock=ft.clock, device=ft.device),
        derived_from=(ft.stream,),
    )


def commit_journal(
    index: DatasetIndex,
    journal: Journal,
    *,
    annotators: Sequence[str] | None = None,
    sessions: Sequence[str] | None = None,
) -> list[CommitResult]:
    """Commit the pending layers (of these annotators and sessions) into the dataset."""
    sources = index.sources()
    pending = journal.pending(sessions=sessions, annotators=annotators)
    results: list[CommitResult] = []
    by_session: dict[str, list[LayerKey]] = {}
    for key in pending:
        check_annotator(key.annotator, sources)
        by_session.setdefault(key.session, []).append(key)
    for session, keys in by_session.items():
        info = index.session(session)
        streams: list[LabelStream] = []
        plan: list[tuple[LayerView, int]] = []
        for key in keys:
            # A snapshot: edits made while the session is written stay pending for the next commit.
            view = journal.layer(key)
            track = index.tracks(session, key.participant).get(key.annotator)
            unchanged = np.array_equal(view.codes, track.codes) if track is not None else view.labelled == 0
            if unchanged:
                plan.append((view, 0))
                continue
            revision = next_revision(info, key.participant, key.annotator)
            streams.append(_stream(index, view, revision))
            plan.append((view, revision))
        if streams:
            write_labels(index.root, session, streams)
        for view, revision in plan:
            journal.record_commit(
                view.key, through_revision=view.revision, source_revision=revision, frames_labelled=view.labelled
            )
            results.append(
                CommitResult(session, view.key.participant, view.key.annotator, view.labelled, view.revision, revision)
            )
    index.refresh()
    return results


def commit_dataset(
    root: Path, *, annotators: Sequence[str] | None = None, sessions: Sequence[str] | None = None
) -> list[CommitResult]:
    """``gazelog label commit``: commit the pending layers of the dataset's journal (none: ``[]``)."""
    path = journal_path(root)
    if not path.is_file():
        return []
    index = DatasetIndex(root)
    try:
        for s in sessions or ():
            index.session(s)
        with Journal(path, index, create=False) as journal:
            journal.check_frames()
            return commit_journal(index, journal, annotators=annotators, sessions=sessions)
    finally:
        index.close()

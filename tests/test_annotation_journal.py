"""The annotation journal: revisions, stale writes, undo/redo against a reference model, replay
after reopening, two writers on one file, the frame-count guard, and commit into the dataset."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest

from gazelog.annotate.store import read_labels
from gazelog.annotation_tool.codes import CUES, CodeArray, empty_codes, runs
from gazelog.annotation_tool.commit import commit_journal
from gazelog.annotation_tool.journal import Journal, LayerKey, journal_path
from gazelog.annotation_tool.tracks import DatasetIndex
from gazelog.cues import GazeCue
from gazelog.errors import ConflictError, InvalidDataError
from gazelog.formats.reader import DatasetReader
from gazelog.formats.validate import validate_dataset

KEY = LayerKey("s1", "p1", "alice")


class BlankDataset:
    """A :class:`~gazelog.annotation_tool.journal.LayerBase` of unlabelled videos of ``n`` frames:
    the journal's own logic, without a dataset to read (the dataset-backed base is tested below)."""

    def __init__(self, n: int, base: CodeArray | None = None) -> None:
        self.n = n
        self.base = base if base is not None else empty_codes(n)

    def frame_count(self, session: str, participant: str) -> int:
        return self.n

    def committed_codes(self, session: str, participant: str, annotator: str) -> CodeArray:
        return self.base.copy()


def test_edits_undo_redo_and_stale_revisions(tmp_path: Path) -> None:
    with Journal(tmp_path / "j.sqlite3", BlankDataset(200)) as j:
        assert j.layer(KEY).revision == 0
        c = j.edit(KEY, base_revision=0, start=10, stop=20, cue=GazeCue.FACE)
        assert (c.layer.revision, c.start, c.stop) == (1, 10, 20)
        c = j.edit(KEY, base_revision=1, start=15, stop=30, cue=GazeCue.CUP)
        assert runs(c.layer.codes) == [(10, 15, "face"), (15, 30, "cup")]
        with pytest.raises(ConflictError) as e:
            j.edit(KEY, base_revision=1, start=0, stop=1, cue=GazeCue.CUP)
        assert (e.value.expected, e.value.found) == (1, 2)
        c = j.undo(KEY, base_revision=2)
        assert runs(c.layer.codes) == [(10, 20, "face")]
        assert (c.start, c.stop) == (15, 30)
        assert c.layer.can_undo
        assert c.layer.can_redo
        c = j.redo(KEY, base_revision=3)
        assert runs(c.layer.codes) == [(10, 15, "face"), (15, 30, "cup")]
        assert not c.layer.can_redo
        c = j.edit(KEY, base_revision=4, start=12, stop=18, cue=None)
        assert runs(c.layer.codes) == [(10, 12, "face"), (18, 30, "cup")]
        assert c.layer.labelled == 14
        with pytest.raises(ConflictError, match="nothing to redo"):
            j.redo(KEY, base_revision=5)
        with pytest.raises(InvalidDataError, match="range"):
            j.edit(KEY, base_revision=5, start=190, stop=201, cue=GazeCue.CUP)
        with pytest.raises(InvalidDataError, match="range"):
            j.edit(KEY, base_revision=5, start=5, stop=5, cue=GazeCue.CUP)
        assert [r[:2] for r in j.entries(KEY)] == [(1, "set"), (2, "set"), (3, "undo"), (4, "redo"), (5, "set")]
        # Layers are independent: another annotator of the same frames starts at revision 0.
        other = LayerKey("s1", "p1", "bob")
        assert j.edit(other, base_revision=0, start=0, stop=5, cue=GazeCue.PUZZLE).layer.revision == 1
        assert j.layer(KEY).revision == 5


def _reference(ops: list[tuple[str, int, int, int]], n: int) -> list[tuple[CodeArray, bool, bool]]:
    """The same stack semantics, the simple way: a list of whole snapshots."""
    states = [empty_codes(n)]
    cursor = 0
    out = []
    for op, a, b, code in ops:
        if op == "set":
            nxt = states[cursor].copy()
            nxt[a:b] = code
            states = [*states[: cursor + 1], nxt]
            cursor += 1
        elif op == "undo":
            cursor -= 1
        else:
            cursor += 1
        out.append((states[cursor].copy(), cursor > 0, cursor < len(states) - 1))
    return out


def test_random_edits_match_the_reference_and_replay_after_reopen(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    n = 500
    path = tmp_path / "j.sqlite3"
    ops: list[tuple[str, int, int, int]] = []
    seen = []
    with Journal(path, BlankDataset(n)) as j:
        for _ in range(400):
            view = j.layer(KEY)
            choice = rng.choice(["set", "set", "set", "undo", "redo"])
            if (choice == "undo" and not view.can_undo) or (choice == "redo" and not view.can_redo):
                with pytest.raises(ConflictError):
                    (j.undo if choice == "undo" else j.redo)(KEY, base_revision=view.revision)
                continue
            if choice == "set":
                a = int(rng.integers(0, n - 1))
                b = int(rng.integers(a + 1, min(n, a + 80) + 1))
                code = int(rng.integers(-1, len(CUES)))
                cue = None if code < 0 else CUES[code]
                c = j.edit(KEY, base_revision=view.revision, start=a, stop=b, cue=cue)
                ops.append(("set", a, b, code))
            else:
                c = (j.undo if choice == "undo" else j.redo)(KEY, base_revision=view.revision)
                ops.append((str(choice), 0, 0, 0))
            seen.append((c.layer.codes.copy(), c.layer.can_undo, c.layer.can_redo))
    expected = _reference(ops, n)
    assert len(seen) == len(expected) > 300
    for k, ((got, gu, gr), (want, wu, wr)) in enumerate(zip(seen, expected, strict=True)):
        assert np.array_equal(got, want), k
        assert (gu, gr) == (wu, wr), k
    # A new process replays the journal to the same state and the same undo/redo stacks.
    with Journal(path, BlankDataset(n)) as j2:
        v = j2.layer(KEY)
        assert v.revision == len(ops)
        assert np.array_equal(v.codes, expected[-1][0])
        assert (v.can_undo, v.can_redo) == expected[-1][1:]


def test_two_writers_on_one_journal_never_share_a_revision(tmp_path: Path) -> None:
    path = tmp_path / "j.sqlite3"
    with Journal(path, BlankDataset(100)) as a, Journal(path, BlankDataset(100)) as b:
        a.edit(KEY, base_revision=0, start=0, stop=10, cue=GazeCue.CUP)
        with pytest.raises(ConflictError) as e:
            b.edit(KEY, base_revision=0, start=50, stop=60, cue=GazeCue.FACE)
        assert e.value.found == 1
        # b sees a's entry (it syncs from the file) and can write on top of it.
        assert runs(b.layer(KEY).codes) == [(0, 10, "cup")]
        b.edit(KEY, base_revision=1, start=50, stop=60, cue=GazeCue.FACE)
        assert runs(a.layer(KEY).codes) == [(0, 10, "cup"), (50, 60, "face")]
        # And a's undo undoes b's edit: one layer, one history.
        assert runs(a.undo(KEY, base_revision=2).layer.codes) == [(0, 10, "cup")]
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    with pytest.raises(sqlite3.IntegrityError):
        db.execute(
            "INSERT INTO entries (session, participant, annotator, revision, op, start_pos, stop_pos, t_ns)"
            " VALUES ('s1', 'p1', 'alice', 2, 'set', 0, 1, 0)"
        )
    with pytest.raises(sqlite3.IntegrityError):
        db.execute(
            "INSERT INTO entries (session, participant, annotator, revision, op, start_pos, stop_pos, t_ns)"
            " VALUES ('s1', 'p1', 'alice', 9, 'delete', 0, 1, 0)"
        )
    db.close()


def test_a_changed_frame_count_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "j.sqlite3"
    with Journal(path, BlankDataset(100)) as j:
        j.edit(KEY, base_revision=0, start=0, stop=10, cue=GazeCue.CUP)
    with Journal(path, BlankDataset(90)) as j, pytest.raises(InvalidDataError, match=r"90 frames.*100"):
        j.check_frames()
    with Journal(path, BlankDataset(90)) as j, pytest.raises(InvalidDataError, match="90 frames"):
        j.layer(KEY)


def test_commit_writes_the_layers_and_moves_their_base(annotation_dataset: Path) -> None:
    root = annotation_dataset
    index = DatasetIndex(root)
    p1, p2 = LayerKey("pair1_rep1", "p1", "alice"), LayerKey("pair1_rep1", "p2", "alice")
    with Journal(journal_path(root), index) as j:
        j.edit(p1, base_revision=0, start=100, stop=130, cue=GazeCue.FACE)
        j.edit(p1, base_revision=1, start=120, stop=140, cue=GazeCue.CUP)
        j.edit(p1, base_revision=2, start=0, stop=3, cue=GazeCue.PUZZLE)
        j.undo(p1, base_revision=3)
        j.edit(p2, base_revision=0, start=5, stop=6, cue=GazeCue.NO_GAZE)
        assert j.pending() == [p1, p2]
        results = commit_journal(index, j)
        assert [(r.participant, r.frames_labelled, r.through_revision, r.source_revision) for r in results] == [
            ("p1", 40, 4, 1),
            ("p2", 1, 1, 1),
        ]
        assert j.pending() == []
        view = j.layer(p1)
        assert (view.revision, view.committed_revision, view.can_undo, view.can_redo) == (4, 4, False, False)
        assert runs(view.codes) == [(100, 120, "face"), (120, 140, "cup")]
        # Undo reaches back only to the commit.
        with pytest.raises(ConflictError, match="nothing to undo"):
            j.undo(p1, base_revision=4)
        ft = index.frames("pair1_rep1", "p1")
        with DatasetReader(root) as ds:
            got = read_labels(ds, sources=["alice"])
        mine = got[got["participant"] == "p1"]
        assert mine["frame_index"].tolist() == ft.frame_index[100:140].tolist()
        assert mine["t_ns"].tolist() == ft.t_ns[100:140].tolist()
        assert mine["cue"].tolist() == ["face"] * 20 + ["cup"] * 20
        assert set(got["kind"]) == {"manual"}
        assert set(got["annotator"]) == {"alice"}
        # Erasing every label after the commit writes an empty stream: the erasure is kept.
        j.edit(p2, base_revision=1, start=0, stop=index.frame_count("pair1_rep1", "p2"), cue=None)
        (r,) = commit_journal(index, j)
        assert (r.participant, r.frames_labelled, r.source_revision) == ("p2", 0, 2)
        # An edit and its undo leave the dataset as it is: recorded, not written.
        j.edit(p1, base_revision=4, start=0, stop=1, cue=GazeCue.CUP)
        j.undo(p1, base_revision=5)
        (r,) = commit_journal(index, j)
        assert (r.through_revision, r.source_revision, r.written) == (6, 0, False)
    with DatasetReader(root) as ds:
        got = read_labels(ds, sources=["alice"])
    assert set(got["participant"]) == {"p1"}
    assert len(got) == 40
    assert validate_dataset(root).ok
    # A new journal process starts from the committed labels.
    with Journal(journal_path(root), DatasetIndex(root)) as j:
        assert runs(j.layer(p1).codes) == [(100, 120, "face"), (120, 140, "cup")]
        assert j.layer(p2).labelled == 0

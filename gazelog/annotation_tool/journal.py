"""The annotation journal ``DS/annotations/journal.sqlite3``: every edit, undo and redo of every
layer, durable before it is acknowledged.

A **layer** is one annotator's labelling of one participant's world video in one session. Its
**revision** is the number of journal entries it has (edits, undos and redos; commits do not
count), and entries are numbered ``1, 2, 3, …`` per layer: ``UNIQUE(session, participant,
annotator, revision)`` makes a second writer of revision ``r`` (another tab, another server
process on the same journal) fail instead of interleaving.

The journal is SQLite in WAL mode with ``synchronous=FULL``: a write transaction is on disk
when ``COMMIT`` returns, so an acknowledged edit survives a crash of the process or the
machine. Entries are only ever appended.

A layer's labels are its **base** (the dataset's labels of the source ``<annotator>``, i.e.
what the last commit wrote) with the entries after the last commit replayed on top, with
stack semantics: ``set`` assigns a cue (or ``NULL``, erase) to a position range and clears the
redo stack; ``undo`` reverts the newest active ``set``; ``redo`` re-applies the newest undone
one. Undo and redo reach back only to the last commit. Replay is incremental: each layer's
state is cached with the slice every active ``set`` overwrote, so undo is a slice copy, not a
replay, and new entries (also another process's) are applied as they are seen.
"""

from __future__ import annotations

import sqlite3
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Protocol

import numpy as np

from gazelog.annotation_tool.codes import CodeArray, cue_code
from gazelog.cues import GazeCue
from gazelog.errors import ConflictError, CorruptFileError, InvalidDataError, UnsupportedVersionError

JOURNAL_DIR = "annotations"
JOURNAL_NAME = "journal.sqlite3"
FORMAT_VERSION = 1
#: How long a write waits for another process's write transaction (ms).
BUSY_TIMEOUT_MS = 10_000

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS entries (
    id INTEGER PRIMARY KEY,
    session TEXT NOT NULL,
    participant TEXT NOT NULL,
    annotator TEXT NOT NULL,
    revision INTEGER NOT NULL CHECK (revision >= 1),
    op TEXT NOT NULL CHECK (op IN ('set', 'undo', 'redo')),
    start_pos INTEGER NOT NULL CHECK (start_pos >= 0),
    stop_pos INTEGER NOT NULL CHECK (stop_pos > start_pos),
    cue TEXT NULL,
    target_revision INTEGER NULL,
    t_ns INTEGER NOT NULL,
    UNIQUE (session, participant, annotator, revision)
);
CREATE TABLE IF NOT EXISTS commits (
    id INTEGER PRIMARY KEY,
    session TEXT NOT NULL,
    participant TEXT NOT NULL,
    annotator TEXT NOT NULL,
    through_revision INTEGER NOT NULL,
    source_revision INTEGER NOT NULL,
    frames_labelled INTEGER NOT NULL,
    t_ns INTEGER NOT NULL,
    UNIQUE (session, participant, annotator, through_revision)
);
"""


def journal_path(root: Path) -> Path:
    return Path(root) / JOURNAL_DIR / JOURNAL_NAME


class Op(StrEnum):
    SET = "set"
    UNDO = "undo"
    REDO = "redo"


@dataclass(frozen=True, order=True)
class LayerKey:
    session: str
    participant: str
    annotator: str

    def __str__(self) -> str:
        return f"{self.session}/{self.participant} {self.annotator}"


class LayerBase(Protocol):
    """Where layers start from: the dataset (:class:`gazelog.annotation_tool.tracks.DatasetIndex`)."""

    def frame_count(self, session: str, participant: str) -> int: ...

    def committed_codes(self, session: str, participant: str, annotator: str) -> CodeArray: ...


@dataclass(frozen=True, eq=False)
class LayerView:
    """A layer at one revision (``codes`` is a read-only copy)."""

    key: LayerKey
    revision: int
    codes: CodeArray
    can_undo: bool
    can_redo: bool
    #: The revision the last commit wrote to the dataset (0: never committed).
    committed_revision: int

    @property
    def pending(self) -> bool:
        """Entries after the last commit."""
        return self.revision > self.committed_revision

    @property
    def n(self) -> int:
        return len(self.codes)

    @property
    def labelled(self) -> int:
        return int(np.count_nonzero(self.codes >= 0))


@dataclass(frozen=True, eq=False)
class Change:
    """A write's result: the layer after it and the position range it changed."""

    layer: LayerView
    start: int
    stop: int


@dataclass(eq=False)
class _Applied:
    """An active (or undone) ``set``: its range, its code, and what it overwrote."""

    revision: int
    start: int
    stop: int
    code: int
    before: CodeArray


@dataclass(eq=False)
class _State:
    codes: CodeArray
    revision: int
    committed: int
    done: list[_Applied] = field(default_factory=list)
    undone: list[_Applied] = field(default_factory=list)


_Row = tuple[int, str, int, int, str | None, int | None]


class Journal:
    """The journal of one dataset, opened by one process (thread safe: one connection, one lock)."""

    def __init__(self, path: Path, base: LayerBase, *, create: bool = True) -> None:
        self.path = Path(path)
        self._base = base
        self._lock = threading.RLock()
        self._cache: dict[LayerKey, _State] = {}
        if not self.path.is_file():
            if not create:
                from gazelog.errors import MissingFileError

                raise MissingFileError("no annotation journal (nothing was annotated yet)", path=self.path)
            self.path.parent.mkdir(parents=True, exist_ok=True)
        # isolation_level=None: transactions are opened and closed here, explicitly.
        self._db = sqlite3.connect(
            self.path, isolation_level=None, check_same_thread=False, timeout=BUSY_TIMEOUT_MS / 1000
        )
        try:
            self._db.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
            mode = self._db.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise CorruptFileError(self.path, detail=f"SQLite refused WAL mode (journal_mode {mode})")
            self._db.execute("PRAGMA synchronous = FULL")
            with self._write():
                for statement in _statements(_SCHEMA):
                    self._db.execute(statement)
                row = self._db.execute("SELECT value FROM meta WHERE key = 'format_version'").fetchone()
                if row is None:
                    self._db.execute(
                        "INSERT INTO meta (key, value) VALUES ('format_version', ?)", (str(FORMAT_VERSION),)
                    )
                elif int(row[0]) > FORMAT_VERSION:
                    raise UnsupportedVersionError(
                        self.path, found=str(row[0]), supported=str(FORMAT_VERSION), action="open"
                    )
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise CorruptFileError(self.path, detail=f"not a readable annotation journal ({exc})") from None
        except BaseException:
            self._db.close()
            raise

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- transactions -------------------------------------------------------------------
    @contextmanager
    def _write(self) -> Iterator[None]:
        """A write transaction: ``BEGIN IMMEDIATE`` takes SQLite's write lock at once, so what is
        read inside it is still true at ``COMMIT`` (also across processes)."""
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    @contextmanager
    def _read(self) -> Iterator[None]:
        """A read transaction: one consistent snapshot for the few queries of a sync."""
        with self._lock:
            self._db.execute("BEGIN")
            try:
                yield
            finally:
                self._db.execute("COMMIT")

    # -- layers -------------------------------------------------------------------------
    def layers(self, *, session: str | None = None, participant: str | None = None) -> list[LayerKey]:
        """Every layer with at least one entry."""
        with self._lock:
            rows = self._db.execute(
                "SELECT DISTINCT session, participant, annotator FROM entries ORDER BY session, participant, annotator"
            ).fetchall()
        return [
            LayerKey(*r)
            for r in rows
            if (session is None or r[0] == session) and (participant is None or r[1] == participant)
        ]

    def pending(
        self, *, sessions: Sequence[str] | None = None, annotators: Sequence[str] | None = None
    ) -> list[LayerKey]:
        """The layers with entries after their last commit."""
        with self._lock:
            rows = self._db.execute(
                """SELECT e.session, e.participant, e.annotator FROM entries e
                   GROUP BY e.session, e.participant, e.annotator
                   HAVING MAX(e.revision) > COALESCE((SELECT MAX(c.through_revision) FROM commits c
                       WHERE c.session = e.session AND c.participant = e.participant AND c.annotator = e.annotator), 0)
                   ORDER BY 1, 2, 3"""
            ).fetchall()
        return [
            LayerKey(*r)
            for r in rows
            if (sessions is None or r[0] in sessions) and (annotators is None or r[2] in annotators)
        ]

    def recorded_frames(self) -> dict[tuple[str, str], int]:
        """The world-video frame count recorded with each (session, participant) that has entries."""
        with self._lock:
            rows = self._db.execute("SELECT key, value FROM meta WHERE key LIKE 'frames/%'").fetchall()
        out: dict[tuple[str, str], int] = {}
        for k, v in rows:
            _, session, participant = str(k).split("/", 2)
            out[(session, participant)] = int(v)
        return out

    def check_frames(self) -> None:
        """Refuse a dataset whose world videos no longer have the frames the journal's positions
        refer to (:class:`InvalidDataError`)."""
        for (session, participant), n in self.recorded_frames().items():
            self._check_count(session, participant, n)

    def _check_count(self, session: str, participant: str, recorded: int) -> int:
        n = self._base.frame_count(session, participant)
        if n != recorded:
            raise InvalidDataError(
                f"{self.path}: session {session!r} participant {participant!r}",
                found=f"a world video of {n} frames, but the journal's edits address {recorded}",
                expected="the dataset the journal was written against (its positions would label the wrong frames)",
            )
        return n

    def layer(self, key: LayerKey) -> LayerView:
        """The layer's current state (an unknown layer is its base at revision 0)."""
        with self._read():
            return self._view(key, self._sync(key))

    # -- sync and replay ------------------------------------------------------------------
    def _sync(self, key: LayerKey) -> _State:
        """The cached state, brought up to date with the journal (call inside a transaction)."""
        k = (key.session, key.participant, key.annotator)
        committed = int(
            self._db.execute(
                "SELECT COALESCE(MAX(through_revision), 0) FROM commits"
                " WHERE session=? AND participant=? AND annotator=?",
                k,
            ).fetchone()[0]
        )
        st = self._cache.get(key)
        if st is None or st.committed != committed:
            # New, or committed since (maybe by another process): start over from the dataset.
            st = self._build(key, committed)
        rows = self._db.execute(
            """SELECT revision, op, start_pos, stop_pos, cue, target_revision FROM entries
               WHERE session=? AND participant=? AND annotator=? AND revision > ? ORDER BY revision""",
            (*k, st.revision),
        ).fetchall()
        try:
            for row in rows:
                self._apply(key, st, row)
        except BaseException:
            self._cache.pop(key, None)
            raise
        self._cache[key] = st
        return st

    def _build(self, key: LayerKey, committed: int) -> _State:
        n = self._base.frame_count(key.session, key.participant)
        row = self._db.execute("SELECT value FROM meta WHERE key=?", (_frames_key(key),)).fetchone()
        if row is not None:
            self._check_count(key.session, key.participant, int(row[0]))
        codes = np.array(self._base.committed_codes(key.session, key.participant, key.annotator), dtype=np.int8)
        if len(codes) != n:
            raise InvalidDataError(f"layer {key}", found=f"{len(codes)} base labels", expected=f"{n}, one per frame")
        return _State(codes, committed, committed)

    def _apply(self, key: LayerKey, st: _State, row: _Row) -> None:
        revision, op, start, stop, cue, target = row
        if revision != st.revision + 1 or not 0 <= start < stop <= len(st.codes):
            raise CorruptFileError(self.path, detail=f"layer {key}: entry {revision} does not follow {st.revision}")
        if op == Op.SET:
            code = cue_code(None if cue is None else GazeCue(cue))
            a = _Applied(revision, start, stop, code, st.codes[start:stop].copy())
            st.codes[start:stop] = code
            st.done.append(a)
            st.undone.clear()
        elif op in (Op.UNDO, Op.REDO):
            stack, other = (st.done, st.undone) if op == Op.UNDO else (st.undone, st.done)
            if not stack or stack[-1].revision != target or (stack[-1].start, stack[-1].stop) != (start, stop):
                raise CorruptFileError(
                    self.path, detail=f"layer {key}: entry {revision} ({op} of {target}) has no match"
                )
            a = stack.pop()
            if op == Op.UNDO:
                st.codes[a.start : a.stop] = a.before
            else:
                # The stack order guarantees the range holds what it held when the set first ran.
                a.before = st.codes[a.start : a.stop].copy()
                st.codes[a.start : a.stop] = a.code
            other.append(a)
        else:
            raise CorruptFileError(self.path, detail=f"layer {key}: entry {revision} has the unknown op {op!r}")
        st.revision = revision

    def _view(self, key: LayerKey, st: _State) -> LayerView:
        codes = st.codes.copy()
        codes.setflags(write=False)
        return LayerView(key, st.revision, codes, bool(st.done), bool(st.undone), st.committed)

    # -- writes ---------------------------------------------------------------------------
    def edit(self, key: LayerKey, *, base_revision: int, start: int, stop: int, cue: GazeCue | None) -> Change:
        """Set the positions ``[start, stop)`` to ``cue`` (``None``: erase), against ``base_revision``."""
        return self._write_entry(key, Op.SET, base_revision, (start, stop, cue))

    def undo(self, key: LayerKey, *, base_revision: int) -> Change:
        return self._write_entry(key, Op.UNDO, base_revision, None)

    def redo(self, key: LayerKey, *, base_revision: int) -> Change:
        return self._write_entry(key, Op.REDO, base_revision, None)

    def _write_entry(
        self, key: LayerKey, op: Op, base_revision: int, edit: tuple[int, int, GazeCue | None] | None
    ) -> Change:
        what = f"{op.value} on layer {key}"
        with self._lock:
            try:
                with self._write():
                    st = self._sync(key)
                    if base_revision != st.revision:
                        raise ConflictError(what, expected=base_revision, found=st.revision)
                    target: int | None = None
                    cue: str | None = None
                    if edit is not None:
                        start, stop, c = edit
                        n = len(st.codes)
                        if not (0 <= start < stop <= n):
                            raise InvalidDataError(
                                f"{what}: range", found=f"[{start}, {stop})", expected=f"0 <= start < stop <= {n}"
                            )
                        cue = None if c is None else c.value
                    else:
                        stack = st.done if op == Op.UNDO else st.undone
                        if not stack:
                            raise ConflictError(
                                what,
                                expected=base_revision,
                                found=st.revision,
                                detail=f"nothing to {op.value} since the last commit",
                            )
                        start, stop, target = stack[-1].start, stack[-1].stop, stack[-1].revision
                    row: _Row = (st.revision + 1, op.value, start, stop, cue, target)
                    self._db.execute(
                        "INSERT OR IGNORE INTO meta (key, value) VALUES (?, ?)", (_frames_key(key), str(len(st.codes)))
                    )
                    self._db.execute(
                        """INSERT INTO entries (session, participant, annotator, revision, op, start_pos, stop_pos,
                           cue, target_revision, t_ns) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)""",
                        (key.session, key.participant, key.annotator, *row, time.time_ns()),
                    )
            except sqlite3.IntegrityError:
                # Another process wrote this revision between our sync and insert (not possible
                # under BEGIN IMMEDIATE, but the constraint is the guarantee, not the lock).
                self._cache.pop(key, None)
                found = self.layer(key).revision
                raise ConflictError(what, expected=base_revision, found=found) from None
            # Committed to disk: only now does the cached state move.
            self._apply(key, st, row)
            return Change(self._view(key, st), start, stop)

    def record_commit(
        self, key: LayerKey, *, through_revision: int, source_revision: int, frames_labelled: int
    ) -> None:
        """Note that the layer's state at ``through_revision`` is now the dataset's labels."""
        with self._write():
            self._db.execute(
                """INSERT OR IGNORE INTO commits (session, participant, annotator, through_revision, source_revision,
                   frames_labelled, t_ns) VALUES (?, ?, ?, ?, ?, ?, ?)""",
                (
                    key.session,
                    key.participant,
                    key.annotator,
                    through_revision,
                    source_revision,
                    frames_labelled,
                    time.time_ns(),
                ),
            )
        with self._lock:
            self._cache.pop(key, None)

    def entries(self, key: LayerKey) -> list[_Row]:
        """The layer's entries ``(revision, op, start, stop, cue, target_revision)``, oldest first."""
        with self._lock:
            rows = self._db.execute(
                """SELECT revision, op, start_pos, stop_pos, cue, target_revision FROM entries
                   WHERE session=? AND participant=? AND annotator=? ORDER BY revision""",
                (key.session, key.participant, key.annotator),
            ).fetchall()
        return [(int(r[0]), str(r[1]), int(r[2]), int(r[3]), r[4], r[5]) for r in rows]


def _frames_key(key: LayerKey) -> str:
    return f"frames/{key.session}/{key.participant}"


def _statements(script: str) -> list[str]:
    return [s.strip() for s in script.split(";") if s.strip()]

"""Atomic session commits, and recovery from a commit that a crash interrupted.

A session is built in ``.gazelog-staging/<session>-<random>/`` with the dataset's own layout.
Committing, under the dataset lock: write a journal naming every folder that will change
("units": the session folder and the session's table partitions), move the old units aside
into ``<stage>.old/``, move the new ones in, replace the manifest (the commit point), delete
the journal and the old units. An exception rolls back at once; a crash leaves the journal,
and :func:`recover` (run by every writer on open, and by ``gazelog recover``) finishes the
commit if the manifest was replaced, or undoes it if not. So a dataset never loses what a
committed manifest lists.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from gazelog.errors import InterruptedWriteError
from gazelog.formats.manifest import MANIFEST_NAME, Manifest, load_manifest, save_manifest, write_json_atomic

STAGING = ".gazelog-staging"
LOCK = ".gazelog.lock"
_PID_FILE = "writer.pid"


@contextlib.contextmanager
def dataset_lock(root: Path) -> Iterator[None]:
    """An exclusive lock on the dataset folder (commits of concurrent writers take turns)."""
    with open(root / LOCK, "a+b") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def new_stage(root: Path, session_id: str) -> Path:
    stage = root / STAGING / f"{session_id}-{uuid.uuid4().hex[:12]}"
    stage.mkdir(parents=True)
    (stage / _PID_FILE).write_text(str(os.getpid()), encoding="ascii")
    return stage


def discard_stage(root: Path, stage: Path) -> None:
    shutil.rmtree(stage, ignore_errors=True)
    with contextlib.suppress(OSError):
        (root / STAGING).rmdir()


def _journal(stage: Path) -> Path:
    return stage.with_name(stage.name + ".journal.json")


def _backup(stage: Path) -> Path:
    return stage.with_name(stage.name + ".old")


def _file_keys(files: Iterable[Mapping[str, Any]]) -> list[list[str]]:
    return sorted([f["path"], f["sha256"]] for f in files)


def commit_units(
    root: Path,
    stage: Path,
    *,
    units: Sequence[str],
    session_id: str,
    new_files: Iterable[Mapping[str, Any]],
    update: Callable[[Manifest | None], Manifest],
) -> Manifest:
    """Move ``units`` from ``stage`` into ``root`` and save ``update(current manifest)``.

    Call with the dataset lock held. ``new_files`` are the file entries (path and sha256) the
    new manifest lists for the session; recovery uses them to tell whether the manifest was
    replaced (paths alone do not tell: an overwritten session keeps its file names).
    """
    journal = _journal(stage)
    backup = _backup(stage)
    write_json_atomic(journal, {"session": session_id, "units": list(units), "new_files": _file_keys(new_files)})
    moved_old: list[str] = []
    moved_new: list[str] = []
    try:
        current = load_manifest(root) if (root / MANIFEST_NAME).exists() else None
        manifest = update(current)
        for path in sorted(stage.rglob("*")):
            if path.is_file():
                fsync_file(path)
        for rel in units:
            if (root / rel).exists():
                (backup / rel).parent.mkdir(parents=True, exist_ok=True)
                (root / rel).rename(backup / rel)
                moved_old.append(rel)
        for rel in units:
            if (stage / rel).exists():
                (root / rel).parent.mkdir(parents=True, exist_ok=True)
                (stage / rel).rename(root / rel)
                moved_new.append(rel)
        for folder in {(root / rel).parent for rel in units} | {backup}:
            if folder.is_dir():
                fsync_dir(folder)
        save_manifest(root, manifest)
    except BaseException:
        for rel in reversed(moved_new):
            shutil.rmtree(root / rel, ignore_errors=True)
        for rel in reversed(moved_old):
            (backup / rel).rename(root / rel)
        for rel in moved_new:
            _prune_empty_parents(root, rel)
        journal.unlink(missing_ok=True)
        shutil.rmtree(backup, ignore_errors=True)
        raise
    # Past the commit point: from here on, a failure must not roll back.
    fsync_dir(root)
    journal.unlink()
    shutil.rmtree(backup, ignore_errors=True)
    return manifest


def _prune_empty_parents(root: Path, rel: str) -> None:
    """Remove folders a rolled-back commit created (``tables/<kind>/`` of a new kind), up to the root."""
    parent = (root / rel).parent
    while parent != root and parent.is_dir() and not any(parent.iterdir()):
        parent.rmdir()
        parent = parent.parent


def _pid_alive(stage: Path) -> bool:
    try:
        pid = int((stage / _PID_FILE).read_text(encoding="ascii"))
    except (OSError, ValueError):
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover(root: Path) -> list[str]:
    """Finish or undo interrupted commits and remove abandoned staging folders (lock held)."""
    for tmp in root.glob(f".{MANIFEST_NAME}.*.tmp"):
        # A manifest temporary that a crash left before its rename.
        tmp.unlink(missing_ok=True)
    staging = root / STAGING
    if not staging.is_dir():
        return []
    done: list[str] = []
    for journal in sorted(staging.glob("*.journal.json")):
        entry = json.loads(journal.read_text(encoding="utf-8"))
        stage = journal.with_name(journal.name[: -len(".journal.json")])
        backup = _backup(stage)
        manifest = load_manifest(root) if (root / MANIFEST_NAME).exists() else None
        session = next((s for s in manifest.sessions if s.id == entry["session"]), None) if manifest else None
        committed = session is not None and _file_keys(session.files) == entry["new_files"]
        listed = {f["path"] for s in (manifest.sessions if manifest else ()) for f in s.files}
        for rel in entry["units"]:
            if committed:
                # The manifest lists the new files: finish any move the crash cut short. (It is
                # replaced only after every move, but an overwrite with byte-identical files
                # matches the journal before that.)
                if (stage / rel).exists():
                    shutil.rmtree(root / rel, ignore_errors=True)
                    (root / rel).parent.mkdir(parents=True, exist_ok=True)
                    (stage / rel).rename(root / rel)
                continue
            if (backup / rel).exists():
                shutil.rmtree(root / rel, ignore_errors=True)
                (root / rel).parent.mkdir(parents=True, exist_ok=True)
                (backup / rel).rename(root / rel)
            elif (root / rel).exists() and not any(p == rel or p.startswith(rel + "/") for p in listed):
                shutil.rmtree(root / rel, ignore_errors=True)
                _prune_empty_parents(root, rel)
        shutil.rmtree(backup, ignore_errors=True)
        shutil.rmtree(stage, ignore_errors=True)
        journal.unlink()
        verb = "completed" if committed else "rolled back"
        done.append(f"{verb} the interrupted commit of session {entry['session']!r}")
    for stage in sorted(p for p in staging.iterdir() if p.is_dir()):
        # A ``.old`` backup outlives its journal (all handled above) only if a crash cut its deletion short.
        if stage.name.endswith(".old") or not _pid_alive(stage):
            shutil.rmtree(stage, ignore_errors=True)
            done.append(f"removed the abandoned staging folder {stage.name}")
    for tmp in staging.glob(".*.tmp"):
        # A journal temporary that a crash left before its rename.
        tmp.unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        staging.rmdir()
    fsync_dir(root)
    return done


def pending_journals(root: Path) -> list[Path]:
    """Journals of commits in progress, or interrupted by a crash (then the dataset needs :func:`recover`)."""
    staging = root / STAGING
    return sorted(staging.glob("*.journal.json")) if staging.is_dir() else []


@contextlib.contextmanager
def shared_lock(root: Path) -> Iterator[None]:
    """A shared lock on the dataset: waits for a commit in progress, keeps commits out while held.
    A dataset without a lock file (read-only copies) has had no writer to wait for."""
    lock = root / LOCK
    if not lock.exists():
        yield
        return
    with open(lock, "rb") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def load_committed_manifest(root: Path) -> Manifest:
    """The manifest as of the last finished commit; raise if a crash interrupted one."""
    with shared_lock(root):
        manifest = load_manifest(root)
        journals = pending_journals(root)
    if journals:
        raise InterruptedWriteError(
            f"a crash interrupted a commit ({journals[0].name}); run 'gazelog recover {root}' to finish or undo it",
            path=root,
        )
    return manifest


def fsync_file(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def fsync_dir(path: Path) -> None:
    """Make renames in a folder durable (power loss, not only a crashed process)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)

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
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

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


def commit_units(root: Path, stage: Path, units: Sequence[str], session_id: str, new_files: Sequence[str],
                 update: Callable[[Manifest | None], Manifest]) -> Manifest:
    """Move ``units`` from ``stage`` into ``root`` and save ``update(current manifest)``.

    Call with the dataset lock held. ``new_files`` are the paths the new manifest lists for
    the session; recovery uses them to tell whether the manifest was replaced.
    """
    journal = _journal(stage)
    backup = _backup(stage)
    write_json_atomic(journal, {"session": session_id, "units": list(units), "new_files": sorted(new_files)})
    moved_old: list[str] = []
    moved_new: list[str] = []
    try:
        current = load_manifest(root) if (root / MANIFEST_NAME).exists() else None
        manifest = update(current)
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
        save_manifest(root, manifest)
    except BaseException:
        for rel in reversed(moved_new):
            shutil.rmtree(root / rel, ignore_errors=True)
        for rel in reversed(moved_old):
            (backup / rel).rename(root / rel)
        journal.unlink(missing_ok=True)
        shutil.rmtree(backup, ignore_errors=True)
        raise
    journal.unlink()
    shutil.rmtree(backup, ignore_errors=True)
    return manifest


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
        committed = session is not None and sorted(f["path"] for f in session.files) == entry["new_files"]
        listed = {f["path"] for s in (manifest.sessions if manifest else ()) for f in s.files}
        for rel in entry["units"]:
            if committed:
                continue
            if (backup / rel).exists():
                shutil.rmtree(root / rel, ignore_errors=True)
                (root / rel).parent.mkdir(parents=True, exist_ok=True)
                (backup / rel).rename(root / rel)
            elif (root / rel).exists() and not any(p == rel or p.startswith(rel + "/") for p in listed):
                shutil.rmtree(root / rel, ignore_errors=True)
        shutil.rmtree(backup, ignore_errors=True)
        shutil.rmtree(stage, ignore_errors=True)
        journal.unlink()
        verb = "completed" if committed else "rolled back"
        done.append(f"{verb} the interrupted commit of session {entry['session']!r}")
    for stage in sorted(p for p in staging.iterdir() if p.is_dir() and not p.name.endswith(".old")):
        if not _pid_alive(stage):
            shutil.rmtree(stage, ignore_errors=True)
            done.append(f"removed the abandoned staging folder {stage.name}")
    with contextlib.suppress(OSError):
        staging.rmdir()
    return done


def pending_journals(root: Path) -> list[Path]:
    """Journals of interrupted commits (the dataset needs :func:`recover`)."""
    staging = root / STAGING
    return sorted(staging.glob("*.journal.json")) if staging.is_dir() else []

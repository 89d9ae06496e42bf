"""Crash safety of commits (:mod:`gazelog.formats.commit`): real crashes in a child process, recovery
by ``gazelog recover`` and by opening a writer, abandoned staging folders, rollback on exceptions."""

from __future__ import annotations

import inspect
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from conftest import STUDY, build_stream, read_manifest, snapshot

import gazelog
from gazelog.cli import main
from gazelog.errors import InterruptedWriteError
from gazelog.formats import commit as commit_module
from gazelog.formats import session_files as session_files_module
from gazelog.formats.kinds import StreamKind
from gazelog.formats.validate import validate_dataset
from gazelog.formats.writer import STAGING, DatasetWriter, SessionWriter
from gazelog.synthetic import START_NS, write_synthetic_session
from gazelog.timebase import NS_PER_S

PARTICIPANTS = ["p1", "p2"]
#: The old session s01 has these table kinds; the overwrite adds ``event``.
OLD_KINDS = ("gaze", "pose", "pupil", "trial", "video_frame")


def fill_new(sw: SessionWriter) -> None:
    """The data that overwrites s01: another synthetic seed plus an event stream (a kind s01 lacked).

    Its source is also pasted into the child process's script, so both sides write the same.
    """
    write_synthetic_session(sw, duration_s=2, seed=2, video=False)
    t = START_NS + np.array([NS_PER_S // 2, NS_PER_S], dtype=np.int64)
    cols = {"duration_ns": np.array([0, 1000], dtype=np.int64), "category": ["note", "note"],
            "label": ["start", "stop"], "payload_json": ["{}", "{}"]}
    sw.add_stream("event", "notes", t, cols, device="operator", clock="reference")


CHILD_PRELUDE = """\
from __future__ import annotations

import os
import pathlib
import sys
from pathlib import Path

import numpy as np

from gazelog.formats import commit
from gazelog.formats.manifest import write_json_atomic
from gazelog.formats.writer import DatasetWriter
from gazelog.synthetic import START_NS, write_synthetic_session
from gazelog.timebase import NS_PER_S

root, mode, k = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
first_commit = sys.argv[4] == "first"
study = {"id": sys.argv[5], "name": sys.argv[6]}
"""

CHILD_MAIN = """
if mode == "before-manifest":
    def crash(root, manifest):
        os._exit(9)
    commit.save_manifest = crash
elif mode == "after-manifest":
    def crash(root, manifest):
        write_json_atomic(root / "gazelog.json", manifest.to_json())
        os._exit(9)
    commit.save_manifest = crash
elif mode == "moves":
    real_rename = pathlib.Path.rename
    calls = [0]
    def rename(self, target):
        out = real_rename(self, target)
        calls[0] += 1
        if calls[0] == k:
            os._exit(9)
        return out
    pathlib.Path.rename = rename
elif mode == "delete-backup":
    import shutil
    real_rmtree = shutil.rmtree
    def rmtree(path, *args, **kwargs):
        if str(path).endswith(".old"):
            os._exit(9)
        return real_rmtree(path, *args, **kwargs)
    shutil.rmtree = rmtree
else:
    raise SystemExit(f"unknown mode {mode}")

writer = DatasetWriter(root, study=study) if first_commit else DatasetWriter(root)
with writer as w, w.session("s01", participants=["p1", "p2"], overwrite=not first_commit) as sw:
    fill_new(sw)
print("the commit returned: no crash happened")
sys.exit(0)
"""


def crash_child(tmp_path: Path, root: Path, mode: str, k: int = 0, *, first: bool = False
                ) -> subprocess.CompletedProcess[str]:
    """Run a child that commits the new s01 into ``root`` (creating the dataset if ``first``) and
    crashes with exit code 9 at the point ``mode`` (and ``k``) name."""
    script = tmp_path / "crash_child.py"
    source = CHILD_PRELUDE + "\n\n" + textwrap.dedent(inspect.getsource(fill_new)) + CHILD_MAIN
    script.write_text(source, encoding="utf-8")
    args = [str(root), mode, str(k), "first" if first else "overwrite", STUDY["id"], STUDY["name"]]
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=120,
                          check=False)


def write_old(root: Path) -> None:
    with DatasetWriter(root, study=STUDY) as w, w.session("s01", participants=PARTICIPANTS) as sw:
        write_synthetic_session(sw, duration_s=2, seed=1, video=False)


@pytest.fixture(scope="module")
def old_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("old") / "ds"
    write_old(root)
    return root


@pytest.fixture(scope="module")
def new_reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A dataset whose s01 holds the new data, committed normally (what a completed commit must give)."""
    root = tmp_path_factory.mktemp("ref") / "ds"
    with DatasetWriter(root, study=STUDY) as w, w.session("s01", participants=PARTICIPANTS) as sw:
        fill_new(sw)
    return root


@pytest.fixture
def root(old_dataset: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "ds"
    shutil.copytree(old_dataset, dst)
    return dst


def pose_table(root: Path) -> pd.DataFrame:
    df: pd.DataFrame = gazelog.open_dataset(root).table("pose", sessions=["s01"])
    return df


def file_shas(root: Path) -> dict[str, str]:
    (s,) = read_manifest(root)["sessions"]
    return {f["path"]: f["sha256"] for f in s["files"]}


def stream_digests(root: Path) -> dict[str, str]:
    (s,) = read_manifest(root)["sessions"]
    return {st["id"]: st["content_sha256"] for st in s["streams"]}


def only_journal(root: Path) -> tuple[Path, dict[str, Any]]:
    journals = sorted((root / STAGING).glob("*.journal.json"))
    assert len(journals) == 1, journals
    return journals[0], json.loads(journals[0].read_text(encoding="utf-8"))


def assert_needs_recovery(root: Path, journal: Path) -> None:
    with pytest.raises(InterruptedWriteError, match="gazelog recover") as info:
        gazelog.open_dataset(root)
    assert str(root) in str(info.value)
    report = validate_dataset(root)
    assert not report.ok
    rel = journal.relative_to(root).as_posix()
    assert rel.startswith(f"{STAGING}/")
    assert rel.endswith(".journal.json")
    hits = [p for p in report.errors if p.file == rel]
    assert len(hits) == 1
    assert "gazelog recover" in hits[0].message


def run_recover(root: Path, capsys: pytest.CaptureFixture[str]) -> str:
    capsys.readouterr()
    assert main(["recover", str(root)]) == 0
    out: str = capsys.readouterr().out
    return out


def assert_old_data(root: Path, before: dict[str, str], old_pose: pd.DataFrame, old_shas: dict[str, str]) -> None:
    report = validate_dataset(root)
    assert report.ok, report.problems
    assert report.warnings == []
    assert not (root / STAGING).exists()
    assert not (root / "tables/event").exists()
    assert snapshot(root) == before
    assert file_shas(root) == old_shas
    pd.testing.assert_frame_equal(pose_table(root), old_pose)
    assert "notes" not in stream_digests(root)


def assert_new_data(root: Path, new_reference: Path, journal_entry: dict[str, Any], old_pose: pd.DataFrame) -> None:
    report = validate_dataset(root)
    assert report.ok, report.problems
    assert report.warnings == []
    assert not (root / STAGING).exists()
    assert sorted([p, sha] for p, sha in file_shas(root).items()) == journal_entry["new_files"]
    assert stream_digests(root) == stream_digests(new_reference)
    new_pose = pose_table(root)
    pd.testing.assert_frame_equal(new_pose, pose_table(new_reference))
    assert not new_pose["x_m"].equals(old_pose["x_m"])
    assert (root / "tables/event/session=s01/part-0.parquet").is_file()


# -- crashes in a child process -------------------------------------------------------------
CRASHES = [
    pytest.param("before-manifest", 0, "rolled back", id="before-manifest"),
    pytest.param("after-manifest", 0, "completed", id="after-manifest"),
    pytest.param("moves", 1, "rolled back", id="moves-k1"),
    pytest.param("moves", 2, "rolled back", id="moves-k2"),
    pytest.param("moves", 3, "rolled back", id="moves-k3"),
    # Every old unit is aside and the new session folder is in place: the first move of new data.
    pytest.param("moves", len(OLD_KINDS) + 2, "rolled back", id="moves-first-new-unit"),
]


@pytest.mark.parametrize(("mode", "k", "verb"), CRASHES)
def test_crash_then_gazelog_recover(root: Path, tmp_path: Path, *, new_reference: Path,
                                    capsys: pytest.CaptureFixture[str], mode: str, k: int, verb: str) -> None:
    before = snapshot(root)
    old_pose = pose_table(root)
    old_shas = file_shas(root)

    child = crash_child(tmp_path, root, mode, k)
    assert child.returncode == 9, child.stdout + child.stderr

    journal, entry = only_journal(root)
    assert entry["session"] == "s01"
    assert "tables/event/session=s01" in entry["units"]
    if mode == "moves":
        # The crash came where it was meant to: after exactly k moves.
        backup = journal.with_name(journal.name.removesuffix(".journal.json") + ".old")
        aside = [u for u in entry["units"] if (backup / u).exists()]
        assert len(aside) == min(k, 1 + len(OLD_KINDS))
        mcap = "sessions/s01/session.mcap"
        if k > len(aside):  # the new session folder was moved in already
            assert snapshot(root)[mcap] != before[mcap]
    assert_needs_recovery(root, journal)

    out = run_recover(root, capsys)
    assert f"{verb} the interrupted commit of session 's01'" in out
    assert ("completed" if verb == "rolled back" else "rolled back") not in out
    gazelog.open_dataset(root)  # readable again
    if verb == "rolled back":
        assert_old_data(root, before, old_pose, old_shas)
    else:
        assert_new_data(root, new_reference, entry, old_pose)
    # A second recovery finds nothing left to do.
    assert "nothing to recover" in run_recover(root, capsys)


@pytest.mark.parametrize(("mode", "verb"), [("before-manifest", "rolled back"), ("after-manifest", "completed")])
def test_opening_a_writer_recovers(root: Path, tmp_path: Path, new_reference: Path, mode: str, verb: str) -> None:
    before = snapshot(root)
    old_pose = pose_table(root)
    old_shas = file_shas(root)
    child = crash_child(tmp_path, root, mode)
    assert child.returncode == 9, child.stdout + child.stderr
    journal, entry = only_journal(root)
    assert_needs_recovery(root, journal)

    DatasetWriter(root).close()

    assert not journal.exists()
    if verb == "rolled back":
        assert_old_data(root, before, old_pose, old_shas)
    else:
        assert_new_data(root, new_reference, entry, old_pose)


def test_crash_during_the_first_commit_can_be_recovered(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = tmp_path / "fresh"
    child = crash_child(tmp_path, root, "before-manifest", first=True)
    assert child.returncode == 9, child.stdout + child.stderr
    # The new dataset's empty manifest is written before any file moves, so recovery can run.
    assert json.loads((root / "gazelog.json").read_text())["sessions"] == []
    assert len(sorted((root / STAGING).glob("*.journal.json"))) == 1
    assert "rolled back" in run_recover(root, capsys)
    with DatasetWriter(root, study=STUDY) as w, w.session("s01", participants=PARTICIPANTS) as sw:
        write_synthetic_session(sw, duration_s=2, seed=1, video=False)
    assert validate_dataset(root).problems == []


def test_crash_while_deleting_the_backup(root: Path, tmp_path: Path, new_reference: Path) -> None:
    """The commit is complete and its journal gone; only the ``.old`` backup is left behind."""
    child = crash_child(tmp_path, root, "delete-backup")
    assert child.returncode == 9, child.stdout + child.stderr
    assert list((root / STAGING).glob("*.journal.json")) == []
    (backup,) = (root / STAGING).glob("*.old")
    assert (backup / "sessions/s01/session.mcap").is_file()
    assert stream_digests(root) == stream_digests(new_reference)
    report = validate_dataset(root)
    assert report.ok
    assert [(p.severity, p.file) for p in report.problems] == [("warning", STAGING)]

    DatasetWriter(root).close()  # the warning says a writer removes it

    assert not (root / STAGING).exists()
    assert validate_dataset(root).problems == []
    assert stream_digests(root) == stream_digests(new_reference)


# -- abandoned staging folders --------------------------------------------------------------
def dead_pid() -> int:
    child = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True,
                           check=True)
    pid = int(child.stdout)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    return pid


def fake_stage(root: Path, name: str, pid: int) -> Path:
    stage = root / STAGING / name
    (stage / "sessions" / "s02").mkdir(parents=True)
    (stage / "sessions" / "s02" / "session.mcap").write_bytes(b"half written")
    (stage / "writer.pid").write_text(str(pid), encoding="ascii")
    return stage


def test_abandoned_stage_of_a_dead_writer_is_removed(root: Path) -> None:
    before = snapshot(root)
    stage = fake_stage(root, "s02-0123456789ab", dead_pid())
    report = validate_dataset(root)
    assert report.ok
    assert [(p.severity, p.file) for p in report.problems] == [("warning", STAGING)]

    DatasetWriter(root).close()

    assert not stage.exists()
    assert not (root / STAGING).exists()
    assert snapshot(root) == before
    assert validate_dataset(root).problems == []


def test_stage_of_a_live_writer_is_kept(root: Path) -> None:
    stage = fake_stage(root, "s02-ba9876543210", os.getpid())
    content = snapshot(stage)

    DatasetWriter(root).close()

    assert stage.is_dir()
    assert snapshot(stage) == content
    assert gazelog.open_dataset(root).session("s01")  # a live stage does not block readers


def test_only_the_dead_writers_stage_is_removed(root: Path) -> None:
    dead = fake_stage(root, "s02-000000000001", dead_pid())
    live = fake_stage(root, "s03-000000000002", os.getpid())
    with DatasetWriter(root):
        pass
    assert not dead.exists()
    assert live.is_dir()


# -- rollback of exceptions -------------------------------------------------------------------
def _fail_save_manifest(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*args: Any, **kwargs: Any) -> None:
        raise OSError("disk full while saving the manifest")

    monkeypatch.setattr(commit_module, "save_manifest", boom)


def _fail_write_table(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*args: Any, **kwargs: Any) -> None:
        raise OSError("disk full while writing a table")

    monkeypatch.setattr(session_files_module, "write_table", boom)


@pytest.mark.parametrize("inject", [_fail_save_manifest, _fail_write_table], ids=["save-manifest", "write-table"])
def test_failed_first_commit_leaves_no_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, inject: Any) -> None:
    root = tmp_path / "fresh"
    inject(monkeypatch)
    with DatasetWriter(root, study=STUDY) as w:
        sw = w.session("s01", participants=PARTICIPANTS)
        write_synthetic_session(sw, duration_s=2, seed=5, video=False)
        with pytest.raises(OSError, match="disk full"):
            sw.commit()
        assert sw.committed is None
    assert not root.exists()
    assert list(tmp_path.iterdir()) == []
    # The same session commits once the fault is gone.
    monkeypatch.undo()
    with DatasetWriter(root, study=STUDY) as w, w.session("s01", participants=PARTICIPANTS) as sw:
        write_synthetic_session(sw, duration_s=2, seed=5, video=False)
    assert validate_dataset(root).ok


@pytest.mark.parametrize(("session_id", "overwrite"), [("s02", False), ("s01", True)], ids=["new-session", "overwrite"])
def test_rollback_removes_a_new_kind_folder(root: Path, monkeypatch: pytest.MonkeyPatch, session_id: str,
                                            overwrite: bool) -> None:
    before = snapshot(root)
    manifest_bytes = (root / "gazelog.json").read_bytes()
    assert not (root / "tables/label").exists()
    _fail_save_manifest(monkeypatch)
    with DatasetWriter(root) as w:
        sw = w.session(session_id, participants=["p1"], overwrite=overwrite)
        build_stream(StreamKind.POSE, 20, 11, stream_id="p1/head", start_ns=START_NS).add_to(sw)
        build_stream(StreamKind.LABEL, 12, 12, stream_id="p1/labels", start_ns=START_NS).add_to(sw)
        with pytest.raises(OSError, match="disk full"):
            sw.commit()
    assert not (root / "tables/label").exists()
    assert sorted(p.name for p in (root / "tables").iterdir()) == sorted(OLD_KINDS)
    assert snapshot(root) == before
    assert (root / "gazelog.json").read_bytes() == manifest_bytes
    assert not (root / STAGING).exists()
    monkeypatch.undo()
    report = validate_dataset(root)
    assert report.ok
    assert report.problems == []


IDENTICAL_CHILD = """
import os
import pathlib
import sys

from gazelog.formats.writer import DatasetWriter
from gazelog.synthetic import write_synthetic_session

root, k = pathlib.Path(sys.argv[1]), int(sys.argv[2])
real_rename = pathlib.Path.rename
calls = [0]


def rename(self, target):
    out = real_rename(self, target)
    calls[0] += 1
    if calls[0] == k:
        os._exit(9)
    return out


pathlib.Path.rename = rename
with DatasetWriter(root) as w, w.session("s01", participants=["p1", "p2"], overwrite=True) as sw:
    write_synthetic_session(sw, duration_s=2, seed=1, video=False)
"""


@pytest.mark.parametrize("k", [1, 6, 7, 11])
def test_crash_rewriting_identical_files_loses_nothing(tmp_path: Path, k: int,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """Rewriting a session with byte-identical files makes the old manifest match the journal
    before the moves are done; recovery must then finish the moves, not delete the backup."""
    root = tmp_path / "ds"
    write_old(root)
    before = read_manifest(root)["sessions"][0]["files"]
    script = tmp_path / "identical_child.py"
    script.write_text(IDENTICAL_CHILD, encoding="utf-8")
    child = subprocess.run([sys.executable, str(script), str(root), str(k)], capture_output=True, text=True,
                           timeout=120, check=False)
    assert child.returncode == 9, child.stdout + child.stderr
    assert main(["recover", str(root)]) == 0
    assert "completed" in capsys.readouterr().out
    assert validate_dataset(root).problems == []
    assert read_manifest(root)["sessions"][0]["files"] == before
    assert not (root / STAGING).exists()


def test_folder_left_by_a_first_session_that_never_committed_is_reusable(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    stale = root / STAGING / "s01-deadbeef0000"
    (stale / "sessions").mkdir(parents=True)
    (stale / "writer.pid").write_text("999999999", encoding="ascii")  # no such process
    (root / ".gazelog.lock").write_bytes(b"")
    with DatasetWriter(root, study=STUDY) as w, w.session("s01", participants=PARTICIPANTS) as sw:
        write_synthetic_session(sw, duration_s=2, seed=1, video=False)
    assert not stale.exists()
    assert validate_dataset(root).problems == []

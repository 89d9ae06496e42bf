"""Acknowledged edits survive a killed server; committing writes them into the dataset as a
manual label source that validates; the server commits on SIGINT/SIGTERM; two servers on one
journal never both write a revision."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
from conftest import Served

from gazelog.annotate.store import read_labels
from gazelog.formats.reader import DatasetReader

SESSION = "pair1_rep1"


def _gazelog(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gazelog", *args], check=False, capture_output=True, text=True, timeout=300
    )


def _alice(root: Path) -> Any:
    with DatasetReader(root) as ds:
        return read_labels(ds, sources=["alice"])


def test_acknowledged_edits_survive_sigkill_and_commit(annotation_dataset: Path) -> None:
    root = annotation_dataset
    s = Served(root, "--annotator", "alice")
    edits = [
        ("p1", 100, 130, "face"),
        ("p1", 120, 160, "cup"),
        ("p2", 0, 10, "no_gaze"),
        ("p1", 2000, 2123, "puzzle"),
        ("p1", 150, 155, None),
        ("p2", 500, 520, "other_hand"),
        ("p1", 5, 6, "outlier"),
    ]
    revision = {"p1": 0, "p2": 0}
    acked: dict[str, dict[str, Any]] = {}
    for p, a, b, cue in edits:
        r = s.post(f"{s.api(p)}/edits", {"base_revision": revision[p], "start": a, "stop": b, "cue": cue})
        assert r.status_code == 200, r.text
        revision[p] = r.json()["revision"]
        acked[p] = r.json()["layer"]
    r = s.post(f"{s.api()}/undo", {"base_revision": revision["p1"]})  # undoes the outlier frame
    assert r.status_code == 200
    revision["p1"] = r.json()["revision"]
    acked["p1"] = r.json()["layer"]
    assert acked["p1"]["runs"] == [[100, 120, "face"], [120, 150, "cup"], [155, 160, "cup"], [2000, 2123, "puzzle"]]
    s.proc.send_signal(signal.SIGKILL)
    s.proc.communicate(timeout=60)
    s.http.close()
    assert s.proc.returncode == -signal.SIGKILL
    assert "alice" not in _gazelog("label", "sources", str(root)).stdout  # killed: nothing committed

    s = Served(root, "--annotator", "alice", "--no-commit")
    for p in ("p1", "p2"):
        layer = s.layer(p)
        assert layer["revision"] == revision[p] == acked[p]["revision"]
        assert layer["runs"] == acked[p]["runs"]
        assert (layer["can_undo"], layer["can_redo"], layer["pending"]) == (True, p == "p1", True)
    # The history goes on where it stopped: redo brings the outlier frame back.
    r = s.post(f"{s.api()}/redo", {"base_revision": revision["p1"]})
    assert r.status_code == 200
    assert [5, 6, "outlier"] in r.json()["layer"]["runs"]
    code, out, _ = s.stop(signal.SIGTERM)
    assert code == 0
    assert out.strip() == ""  # --no-commit: the URL line was read, nothing else printed

    done = _gazelog("label", "commit", str(root))
    assert done.returncode == 0, done.stderr
    assert "committed pair1_rep1/p1 alice (journal revision 7)" in done.stdout
    assert "committed pair1_rep1/p2 alice (journal revision 2)" in done.stdout
    got = _alice(root)
    with DatasetReader(root) as ds:
        frames = ds.table("video_frame", sessions=[SESSION], columns=["t", "stream", "frame_index"])
    for p, runs in (("p1", r.json()["layer"]["runs"]), ("p2", acked["p2"]["runs"])):
        world = frames[frames["stream"] == f"{p}/world"]
        fi = world["frame_index"].to_numpy()
        t = world["t"].astype("int64").to_numpy()
        positions = np.concatenate([np.arange(a, b) for a, b, _ in runs])
        cues = [c for a, b, c in runs for _ in range(a, b)]
        mine = got[got["participant"] == p]
        assert mine["frame_index"].tolist() == fi[positions].tolist()
        assert mine["t_ns"].tolist() == t[positions].tolist()
        assert mine["cue"].tolist() == cues
        assert set(mine["kind"]) == {"manual"}
        assert set(mine["revision"]) == {1}
    sources = _gazelog("label", "sources", str(root))
    rows = [[c.strip() for c in line.split("\u2502")] for line in sources.stdout.splitlines()]
    assert any(row[1:3] == ["alice", "manual"] for row in rows if len(row) > 3)
    v = _gazelog("validate", str(root))
    assert v.returncode == 0, v.stdout + v.stderr
    assert (root / "annotations" / "journal.sqlite3").is_file()
    again = _gazelog("label", "commit", str(root))
    assert again.returncode == 0
    assert again.stdout.strip() == "nothing to commit"


def test_exit_commits_and_two_servers_share_one_journal(annotation_dataset: Path) -> None:
    root = annotation_dataset
    a = Served(root, "--annotator", "alice")
    b = Served(root, "--annotator", "alice", "--no-commit")
    body = {"base_revision": 0, "start": 10, "stop": 20, "cue": "face"}
    ra = a.post(f"{a.api()}/edits", body)
    rb = b.post(f"{b.api()}/edits", {**body, "cue": "cup"})
    assert sorted([ra.status_code, rb.status_code]) == [200, 409]
    assert rb.json()["revision"] == 1
    # b sees a's edit and writes on top of it.
    assert b.layer("p1")["runs"] == [[10, 20, "face"]]
    assert b.post(f"{b.api()}/edits", {**body, "base_revision": 1, "start": 20, "stop": 25}).status_code == 200
    assert a.layer("p1")["runs"] == [[10, 25, "face"]]
    assert b.stop(signal.SIGTERM)[0] == 0
    code, out, err = a.stop(signal.SIGINT)
    assert code == 0, err
    assert "committed pair1_rep1/p1 alice (journal revision 2): 15 frames labelled, written as revision 1" in out
    got = _alice(root)
    assert got["cue"].tolist() == ["face"] * 15
    assert got["frame_index"].tolist() == list(range(10, 25))  # the demo's world frames have no gaps

"""The annotation tool's HTTP API against the real server on loopback (``gazelog annotate
--port 0`` in a subprocess): every route, the values it serves checked against the dataset,
and the security checks."""

from __future__ import annotations

import http.client
import os
import shutil
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from conftest import Served

from gazelog.annotate.agreement import agreement
from gazelog.annotate.store import read_labels
from gazelog.cues import GazeCue
from gazelog.formats.reader import DatasetReader

SESSION = "pair1_rep1"
STATIC = Path(__file__).parents[1] / "gazelog" / "annotation_tool" / "static"


def raw_get(port: int, path: str) -> tuple[int, bytes]:
    """A GET with the path sent exactly as given (httpx would normalise ``..`` away)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    conn.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
    conn.putheader("Host", f"127.0.0.1:{port}")
    conn.endheaders()
    r = conn.getresponse()
    body = r.read()
    conn.close()
    return r.status, body


@pytest.fixture(scope="module")
def dataset(demo_run: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A private hard-linked copy of the demo dataset for this module's server."""
    assert demo_run.code == 0
    dst = tmp_path_factory.mktemp("annotation-server") / "dataset"
    shutil.copytree(demo_run.out / "dataset", dst, copy_function=os.link)
    return dst


@pytest.fixture(scope="module")
def server(dataset: Path) -> Iterator[Served]:
    s = Served(dataset, "--annotator", "alice", "--no-commit")
    yield s
    code, _, err = s.stop()
    assert code == 0, err


def _table(root: Path, kind: str, stream: str, columns: list[str]) -> Any:
    with DatasetReader(root) as ds:
        return ds.table(kind, sessions=[SESSION], streams=[stream], columns=columns)


def _runs_to_codes(runs: list[list[Any]], n: int) -> list[str]:
    out = [""] * n
    for a, b, cue in runs:
        out[a:b] = [cue] * (b - a)
    return out


def test_info(server: Served) -> None:
    info = server.http.get("/api/info").json()
    assert info["annotator"] == "alice"
    assert info["dataset"] == "dataset"
    assert [c["value"] for c in info["cues"]] == [c.value for c in GazeCue]
    assert [c["hotkey"] for c in info["cues"]] == list(range(1, 10))
    assert info["cues"][3]["name"] == "Other's Hand"
    (s,) = info["sessions"]
    assert s["id"] == SESSION
    assert [(p["id"], p["frames"], p["images"]) for p in s["participants"]] == [("p1", 2123, True), ("p2", 2121, True)]


def test_frames_times_gaze_and_fixations(server: Served, dataset: Path) -> None:
    r = server.http.get(server.api() + "/frames")
    assert r.status_code == 200
    d = r.json()
    vf = _table(dataset, "video_frame", "p1/world", ["t", "frame_index"])
    t = vf["t"].astype("int64").to_numpy()
    assert d["n"] == len(t) == 2123
    assert (d["width"], d["height"]) == (640, 480)
    assert int(d["t0_ns"]) == t[0]
    assert np.allclose(d["t_ms"], (t - t[0]) / 1e6, atol=1e-3)
    assert d["frame_index"] == vf["frame_index"].tolist()
    # The overlay rule of SPEC §7.8, computed here from the gaze table, sample by sample.
    g = _table(dataset, "gaze", "p1/gaze", ["t", "norm_x", "norm_y", "confidence"])
    gt = g["t"].astype("int64").to_numpy()
    period = int(np.median(np.diff(t)))
    want_x: list[float | None] = []
    for ft in t:
        k = int(np.searchsorted(gt, ft))
        cands = [c for c in (k - 1, k) if 0 <= c < len(gt)]
        best = min(cands, key=lambda c: (abs(int(gt[c]) - int(ft)), c))
        x, y, conf = g["norm_x"].iloc[best], g["norm_y"].iloc[best], g["confidence"].iloc[best]
        ok = abs(int(gt[best]) - int(ft)) <= period and np.isfinite(x) and np.isfinite(y) and conf >= 0.6
        want_x.append(float(x) if ok else None)
    got_x = d["gaze"]["x"]
    assert [v is None for v in got_x] == [v is None for v in want_x]
    assert 0 < sum(v is None for v in got_x) < len(got_x)
    assert max(abs(a - b) for a, b in zip(got_x, want_x, strict=True) if a is not None and b is not None) < 1e-6
    # ... and it is what the dataset writer drew into the video MCAP's gaze overlay (pixels, top-left origin).
    from mcap.reader import make_reader

    with open(dataset / "sessions" / SESSION / "video" / "p1" / "world.mcap", "rb") as f:
        circles = {
            m.sequence: struct.unpack_from("<2d", m.data, 20)
            for _, _, m in make_reader(f).iter_messages(topics=["/p1/world/gaze_overlay"])
            if len(m.data) == 124
        }
    assert set(circles) == {i for i, v in enumerate(got_x) if v is not None}
    for i, (px, py) in circles.items():
        assert abs(got_x[i] * 640 - px) < 1e-3
        assert abs((1 - d["gaze"]["y"][i]) * 480 - py) < 1e-3
    # Fixations: the gaze_events fixations as the frames inside [t, t + duration).
    ev = _table(dataset, "event", "p1/gaze_events", ["t", "duration_ns", "category"])
    ev = ev[ev["category"] == "fixation"]
    want = []
    for start, dur in zip(ev["t"].astype("int64"), ev["duration_ns"], strict=True):
        inside = np.flatnonzero((t >= start) & (t < start + dur))
        if len(inside):
            want.append({"start": int(inside[0]), "stop": int(inside[-1]) + 1})
    assert d["fixations"] == sorted(want, key=lambda f: f["start"])
    assert len(want) > 100


def test_frame_images(server: Served, dataset: Path) -> None:
    api = server.api()
    t = _table(dataset, "video_frame", "p1/world", ["t"])["t"].astype("int64").to_numpy()
    for pos in (0, 1234, 2122, 77):
        r = server.http.get(f"{api}/frames/{pos}.jpg")
        assert r.status_code == 200
        assert r.headers["content-type"] == "image/jpeg"
        assert r.headers["cache-control"] == "private, max-age=3600"
        with DatasetReader(dataset) as ds:
            (img,) = ds.video_frames(SESSION, "p1/world", start_ns=int(t[pos]), stop_ns=int(t[pos]) + 1)
        assert r.content == img.data  # served as stored
        assert cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR).shape == (480, 640, 3)
    small = server.http.get(f"{api}/frames/1234.jpg?w=320")
    assert small.status_code == 200
    assert cv2.imdecode(np.frombuffer(small.content, np.uint8), cv2.IMREAD_COLOR).shape == (240, 320, 3)
    odd = server.http.get(f"{api}/frames/5.jpg?w=100")
    assert cv2.imdecode(np.frombuffer(odd.content, np.uint8), cv2.IMREAD_COLOR).shape == (75, 100, 3)
    assert server.http.get(f"{api}/frames/2123.jpg").status_code == 404
    assert server.http.get(f"{api}/frames/-1.jpg").status_code == 404
    assert server.http.get(f"{api}/frames/1.png").status_code == 404
    assert server.http.get(f"{api}/frames/1.jpg?w=0").status_code == 422
    assert server.http.get(f"{api}/frames/1.jpg?w=abc").status_code == 422


def test_labels_edits_undo_redo(server: Served, dataset: Path) -> None:
    api = server.api("p2")
    d = server.http.get(api + "/labels").json()
    assert [(t["source"], t["kind"]) for t in d["tracks"]] == [("auto", "auto"), ("truth", "truth")]
    with DatasetReader(dataset) as ds:
        labels = read_labels(ds, sources=["auto"])
    auto = labels[labels["participant"] == "p2"]
    fi = _table(dataset, "video_frame", "p2/world", ["frame_index"])["frame_index"].tolist()
    want = dict(zip(auto["frame_index"], auto["cue"], strict=True))
    assert _runs_to_codes(d["tracks"][0]["runs"], len(fi)) == [want.get(f, "") for f in fi]
    layer = d["layer"]
    assert (layer["annotator"], layer["revision"], layer["runs"], layer["n"]) == ("alice", 0, [], 2121)
    assert (layer["can_undo"], layer["can_redo"]) == (False, False)

    r = server.post(
        api + "/edits", {"annotator": "alice", "base_revision": 0, "start": 100, "stop": 130, "cue": "face"}
    )
    assert r.status_code == 200, r.text
    assert r.json()["revision"] == 1
    assert r.json()["layer"]["runs"] == [[100, 130, "face"]]
    r = server.post(api + "/edits", {"annotator": "alice", "base_revision": 1, "start": 125, "stop": 140, "cue": "cup"})
    assert r.json()["layer"]["runs"] == [[100, 125, "face"], [125, 140, "cup"]]
    # A stale revision (another tab wrote first) is refused with the current one.
    r = server.post(api + "/edits", {"annotator": "alice", "base_revision": 1, "start": 0, "stop": 5, "cue": "cup"})
    assert r.status_code == 409
    assert r.json()["revision"] == 2
    r = server.post(api + "/edits", {"annotator": "alice", "base_revision": 2, "start": 130, "stop": 135, "cue": None})
    assert r.json()["layer"]["runs"] == [[100, 125, "face"], [125, 130, "cup"], [135, 140, "cup"]]
    assert r.json()["layer"]["labelled"] == 35
    r = server.post(api + "/undo", {"annotator": "alice", "base_revision": 3})
    assert r.status_code == 200
    assert r.json()["range"] == [130, 135]
    assert r.json()["layer"]["runs"] == [[100, 125, "face"], [125, 140, "cup"]]
    r = server.post(api + "/undo", {"annotator": "alice", "base_revision": 4})
    assert r.json()["layer"]["runs"] == [[100, 130, "face"]]
    assert r.json()["layer"]["can_redo"]
    r = server.post(api + "/redo", {"annotator": "alice", "base_revision": 5})
    assert r.json()["range"] == [125, 140]
    assert r.json()["layer"]["runs"] == [[100, 125, "face"], [125, 140, "cup"]]
    assert server.post(api + "/undo", {"annotator": "alice", "base_revision": 5}).status_code == 409
    d = server.http.get(api + "/labels?annotator=alice").json()
    assert d["layer"]["revision"] == 6
    assert d["layer"]["runs"] == [[100, 125, "face"], [125, 140, "cup"]]
    assert d["layer"]["can_undo"]
    assert d["layer"]["can_redo"]

    # Another annotator sees alice's layer as a pending track, and has a layer of their own.
    server.post(api + "/edits", {"annotator": "bob", "base_revision": 0, "start": 0, "stop": 2, "cue": "no_gaze"})
    d = server.http.get(api + "/labels?annotator=bob").json()
    tracks = {t["source"]: t for t in d["tracks"]}
    assert tracks["alice"]["kind"] == "manual"
    assert tracks["alice"]["pending"] is True
    assert tracks["alice"]["runs"] == [[100, 125, "face"], [125, 140, "cup"]]
    assert d["layer"]["annotator"] == "bob"
    assert d["layer"]["runs"] == [[0, 2, "no_gaze"]]
    assert "bob" not in tracks

    # Agreement of alice's layer with auto equals the library's on the same frames.
    a = server.http.get(api + "/agreement", params={"a": "alice", "b": "auto"}).json()
    mine = _runs_to_codes([[100, 125, "face"], [125, 140, "cup"]], len(fi))
    ref = agreement(mine, [want.get(f, "") for f in fi])
    assert (a["n"], a["excluded"]) == (ref.n, ref.n_excluded) == (40, 2081)
    assert np.isfinite(ref.kappa)
    assert a["kappa"] == pytest.approx(ref.kappa)
    assert a["confusion"] == ref.confusion.tolist()
    b = server.http.get(api + "/agreement", params={"a": "truth", "b": "auto"}).json()
    with DatasetReader(dataset) as ds:
        tl = read_labels(ds, sources=["truth"])
    truth = dict(zip(tl[tl["participant"] == "p2"]["frame_index"], tl[tl["participant"] == "p2"]["cue"], strict=True))
    ref = agreement([truth.get(f, "") for f in fi], [want.get(f, "") for f in fi])
    assert b["kappa"] == pytest.approx(ref.kappa)
    assert 0.5 < b["kappa"] < 1
    assert b["n"] == ref.n
    assert server.http.get(api + "/agreement", params={"a": "nobody", "b": "auto"}).status_code == 404
    assert server.http.get(api + "/agreement", params={"a": "alice"}).status_code == 422


def test_validation_errors(server: Served) -> None:
    api = server.api()
    good = {"annotator": "carol", "base_revision": 0, "start": 0, "stop": 1, "cue": "cup"}
    assert server.post(api + "/edits", {**good, "cue": "banana"}).status_code == 422
    assert server.post(api + "/edits", {**good, "cue": 3}).status_code == 422
    for name in ("auto", "truth", "Bad Name", "x" * 65, "../alice", 7):
        assert server.post(api + "/edits", {**good, "annotator": name}).status_code == 422, name
    assert server.post(api + "/edits", {**good, "start": 5, "stop": 5}).status_code == 422
    assert server.post(api + "/edits", {**good, "stop": 999_999}).status_code == 422
    assert server.post(api + "/edits", {**good, "base_revision": "0"}).status_code == 422
    assert server.post(api + "/edits", {**good, "start": True}).status_code == 422
    assert server.http.get(f"/api/sessions/{SESSION}/p9/labels").status_code == 404
    assert server.http.get("/api/sessions/nope/p1/frames").status_code == 404
    assert server.post("/api/sessions/nope/p1/edits", good).status_code == 404
    assert server.http.get(api + "/labels?annotator=auto").status_code == 422
    r = server.http.post(
        api + "/edits", content=b"[1, 2]", headers={"Origin": server.origin, "Content-Type": "application/json"}
    )
    assert r.status_code == 422
    r = server.http.post(
        api + "/edits", content=b"{nope", headers={"Origin": server.origin, "Content-Type": "application/json"}
    )
    assert r.status_code == 400
    # Nothing was written by any of these.
    assert server.http.get(api + "/labels?annotator=carol").json()["layer"]["revision"] == 0


def test_security(server: Served) -> None:
    api = server.api()
    body = {"annotator": "dave", "base_revision": 0, "start": 0, "stop": 1, "cue": "cup"}
    assert server.post(api + "/edits", body, Origin="http://evil.example").status_code == 403
    assert server.post(api + "/edits", body, Origin=f"http://127.0.0.1:{server.port + 1}").status_code == 403
    r = server.http.post(api + "/edits", json=body)  # no Origin at all
    assert r.status_code == 403
    r = server.http.post(api + "/edits", content=b"{}", headers={"Origin": server.origin, "Content-Type": "text/plain"})
    assert r.status_code == 415
    big = {**body, "pad": "x" * (17 * 1024)}
    assert server.post(api + "/edits", big).status_code == 413

    def chunks() -> Iterator[bytes]:  # no Content-Length: the streamed size counts
        yield b'{"pad": "'
        for _ in range(17):
            yield b"x" * 1024
        yield b'"}'

    r = server.http.post(
        api + "/edits", content=chunks(), headers={"Origin": server.origin, "Content-Type": "application/json"}
    )
    assert r.status_code == 413
    # DNS rebinding: a page served from another name reaching this port.
    assert server.http.get("/api/info", headers={"Host": f"evil.example:{server.port}"}).status_code == 400
    assert server.http.get("/api/info", headers={"Host": f"localhost:{server.port}"}).status_code == 200
    assert server.http.request("DELETE", "/api/info").status_code == 405
    # Traversal: nothing outside the package's static folder, nothing of the dataset by path.
    manifest = b'"sessions"'
    for path in (
        "/static/../../gazelog.json",
        "/static/..%2F..%2Fgazelog.json",
        "/static/%2e%2e/%2e%2e/%2e%2e/pyproject.toml",
        "/api/sessions/..%2F../frames",
        "/api/sessions/..%2F..%2F..%2Fgazelog.json/p1/frames",
        "/../gazelog.json",
        "/static//etc/passwd",
    ):
        status, content = raw_get(server.port, path)
        assert status == 404, (path, status)
        assert manifest not in content
        assert b"root:" not in content
        assert b"[project]" not in content
    assert server.http.get("/api/info").headers["x-content-type-options"] == "nosniff"
    assert server.post(api + "/labels", body).status_code == 405
    assert server.http.get(server.api("dave") + "/labels").status_code == 404


@pytest.mark.skipif(not (STATIC / "index.html").is_file(), reason="the UI is not in the package yet")
def test_ui_files(server: Served) -> None:
    r = server.http.get("/")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/html")
    csp = r.headers["content-security-policy"]
    assert "default-src 'self'" in csp
    assert "img-src 'self' data: blob:" in csp
    assert r.headers["x-content-type-options"] == "nosniff"
    files = sorted(p for p in STATIC.iterdir() if p.is_file())
    for p in files:
        r = server.http.get(f"/static/{p.name}")
        assert r.status_code == 200
        assert r.content == p.read_bytes()
    assert server.http.get("/static/no-such-file.js").status_code == 404

"""The annotation tool's server against its budgets, on loopback, with 1280×720 world video.

Targets (2 cores): a frame GET at random positions p95 ≤ 50 ms; sequential playback served
from the read-ahead p95 ≤ 15 ms; a label write (journalled, fsync'd) p95 ≤ 20 ms.

* ours: ``gazelog annotate DS --port 0 --no-commit`` in a subprocess, driven by an httpx
  client over one keep-alive connection (as a browser tab does):
  - *cold random*: positions in random order, each in a 1.5 s slot of its own, so that no
    request is served by an earlier one's read-ahead (every one reads its MCAP chunk);
  - *random*: uniformly random positions (some hit the cache, as scrubbing does);
  - *playback*: 300 consecutive frames requested at 30 fps (a playing video), stored JPEG and
    ``?w=640``;
  - *label write*: 300 ``POST /edits`` one after the other (each against the revision the last
    one returned), and undo;
  - *labels GET* and a *cold replay* of a layer of 5000 journal entries over 30 000 frames.
* baselines, same run: the raw JPEG bytes of one frame read in-process through
  ``DatasetReader.video_frames`` (a warm reader: no HTTP, no cache); a GET of a file of the
  same size from Python's ``http.server`` on loopback (HTTP with no work behind it); one
  SQLite ``INSERT`` + ``COMMIT`` in WAL mode with ``synchronous=FULL`` (the durability floor).

    /work/venv/bin/python benchmarks/bench_annotation_tool.py [--seconds 80] [--tmp DIR]
"""

from __future__ import annotations

import argparse
import random
import selectors
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import _common as C
import cv2
import httpx
import numpy as np

from gazelog.clock import ClockModel
from gazelog.formats.reader import DatasetReader
from gazelog.formats.writer import DatasetWriter
from gazelog.synthetic import START_NS, participant_streams
from gazelog.timebase import NS_PER_S

WIDTH, HEIGHT, RATE = 1280, 720, 30.0
SESSION = "bench"
#: Frames of the image-less second video (the replay benchmark's layer size).
LONG_FRAMES = 30_000


def _images(n: int, seed: int, pool: int = 150) -> Iterator[bytes]:
    """``n`` JPEG frames (quality 85, ~130 KiB: a textured scene), cycling through ``pool`` distinct ones."""
    rng = np.random.default_rng(seed)
    tex = cv2.GaussianBlur(rng.integers(0, 255, (HEIGHT * 2, WIDTH * 2, 3), dtype=np.uint8), (0, 0), 1.5)
    frames: list[bytes] = []
    for i in range(pool):
        ox = int(WIDTH / 2 + WIDTH / 3 * np.sin(i / 20))
        oy = int(HEIGHT / 2 + HEIGHT / 4 * np.cos(i / 25))
        f = tex[oy : oy + HEIGHT, ox : ox + WIDTH].copy()
        cv2.rectangle(f, (0, int(HEIGHT * 0.7)), (WIDTH, HEIGHT), (90, 120, 160), -1)
        cv2.circle(f, (int(WIDTH * (0.5 + 0.3 * np.sin(i / 7))), int(HEIGHT * 0.6)), 40, (240, 240, 250), -1)
        ok, buf = cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, 85])
        assert ok
        frames.append(buf.tobytes())
    for i in range(n):
        yield frames[i % pool]


def write_dataset(root: Path, seconds: float, seed: int) -> int:
    """p1: gaze + a 1280×720 world video with images; p2: 30 000 world frames without images."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    t = START_NS + (np.arange(n) * NS_PER_S / RATE).astype(np.int64)
    t_long = START_NS + (np.arange(LONG_FRAMES) * NS_PER_S / RATE).astype(np.int64)
    study = {"id": "bench", "name": "annotation tool benchmark"}
    with DatasetWriter(root, study=study) as w, w.session(SESSION, participants=["p1", "p2"]) as sw:
        sw.add_clock(ClockModel("motive", method="identity", description="reference"))
        for s in participant_streams("p1", -1.0, seconds, rng, START_NS):
            sw.add_stream(s.kind, s.stream_id, s.t_ns, s.columns, t_device_ns=s.t_ns, **{**s.info, "clock": "motive"})
        for pid, times, images in (("p1", t, _images(n, seed)), ("p2", t_long, None)):
            sw.add_video(
                f"{pid}/world",
                times,
                np.arange(len(times)),
                width_px=WIDTH,
                height_px=HEIGHT,
                images=images,
                gaze_stream="p1/gaze" if images is not None else None,
                t_device_ns=times,
                device="synthetic world camera",
                clock="motive",
                participant=pid,
                rate_hz=RATE,
                frame_id=f"{pid}/world_camera_optical",
            )
    return n


class Server:
    def __init__(self, root: Path) -> None:
        cmd = [
            sys.executable,
            "-m",
            "gazelog",
            "annotate",
            str(root),
            "--port",
            "0",
            "--no-commit",
            "--no-browser-hint",
        ]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        line = self.proc.stdout.readline() if sel.select(timeout=120) else ""
        if not line.startswith("http"):
            self.proc.kill()
            raise RuntimeError(f"server did not start: {self.proc.communicate()[1]}")
        self.url = line.strip().rstrip("/")
        self.http = httpx.Client(base_url=self.url, timeout=60, headers={"Origin": self.url})

    def close(self) -> None:
        self.http.close()
        self.proc.terminate()
        self.proc.communicate(timeout=120)


def _timed(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def p95(xs: list[float]) -> float:
    return float(np.percentile(xs, 95))


def _static_baseline(folder: Path, size: int, n: int) -> list[float]:
    """GETs of a ``size``-byte file from ``python -m http.server`` (HTTP/1.0, so a new connection each)."""
    (folder / "frame.jpg").write_bytes(b"\xff" * size)
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "http.server", "0", "--bind", "127.0.0.1", "--directory", str(folder)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert proc.stdout is not None
        port = int(proc.stdout.readline().split(" port ")[1].split()[0])
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as c:
            c.get("/frame.jpg")
            return [_timed(lambda: c.get("/frame.jpg").raise_for_status()) for _ in range(n)]
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def _sqlite_baseline(path: Path, n: int) -> list[float]:
    db = sqlite3.connect(path, isolation_level=None)
    db.execute("PRAGMA journal_mode = WAL")
    db.execute("PRAGMA synchronous = FULL")
    db.execute("CREATE TABLE t (id INTEGER PRIMARY KEY, a INTEGER, b TEXT)")
    out = []
    for i in range(n):
        t0 = time.perf_counter()
        db.execute("BEGIN IMMEDIATE")
        db.execute("INSERT INTO t (a, b) VALUES (?, ?)", (i, "face"))
        db.execute("COMMIT")
        out.append(time.perf_counter() - t0)
    db.close()
    return out


def _replay(root: Path, entries: int) -> tuple[float, float]:
    """Write ``entries`` edits to a layer of the 30 000-frame video; then open a fresh journal and
    time the first read of the layer (the full replay) and one more edit on it."""
    from gazelog.annotation_tool.journal import Journal, LayerKey, journal_path
    from gazelog.annotation_tool.tracks import DatasetIndex
    from gazelog.cues import GazeCue

    key = LayerKey(SESSION, "p2", "replay")
    rng = np.random.default_rng(1)
    cues = list(GazeCue)
    index = DatasetIndex(root)
    with Journal(journal_path(root), index) as j:
        rev = j.layer(key).revision
        for k in range(entries):
            if k % 10 == 9:
                rev = j.undo(key, base_revision=rev).layer.revision
                continue
            a = int(rng.integers(0, LONG_FRAMES - 300))
            rev = j.edit(
                key, base_revision=rev, start=a, stop=a + int(rng.integers(1, 300)), cue=cues[k % 9]
            ).layer.revision
    index.close()
    index = DatasetIndex(root)
    index.frame_count(SESSION, "p2")  # the frame table is read once per server, not per layer
    with Journal(journal_path(root), index) as j:
        t0 = time.perf_counter()
        view = j.layer(key)
        cold = time.perf_counter() - t0
        edit = _timed(lambda: j.edit(key, base_revision=view.revision, start=0, stop=10, cue=GazeCue.CUP))
    index.close()
    return cold, edit


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=80.0, help="length of the 1280×720 video (default 80 s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tmp", type=Path, default=None)
    args = p.parse_args()
    random.seed(args.seed)
    with C.scratch(args.tmp, "bench-annotation-") as tmp:
        root = tmp / "ds"
        t0 = time.perf_counter()
        n = write_dataset(root, args.seconds, args.seed)
        video = root / "sessions" / SESSION / "video" / "p1" / "world.mcap"
        print(
            f"dataset: {n} frames of {WIDTH}×{HEIGHT} JPEG ({C.fmt_bytes(video.stat().st_size)}) "
            f"+ {LONG_FRAMES} frames without images, written in {C.fmt_s(time.perf_counter() - t0)}"
        )
        with DatasetReader(root) as ds:
            t = ds.table("video_frame", sessions=[SESSION], streams=["p1/world"], columns=["t"])["t"]
            t_ns = t.astype("int64").to_numpy()
            positions = random.sample(range(n), 100)
            list(ds.video_frames(SESSION, "p1/world", start_ns=int(t_ns[0]), stop_ns=int(t_ns[0]) + 1))
            raw = [
                _timed(
                    lambda i=i: list(
                        ds.video_frames(SESSION, "p1/world", start_ns=int(t_ns[i]), stop_ns=int(t_ns[i]) + 1)
                    )
                )
                for i in positions
            ]
            size = len(next(ds.video_frames(SESSION, "p1/world", start_ns=int(t_ns[0]), stop_ns=int(t_ns[0]) + 1)).data)
        static = _static_baseline(tmp, size, 200)
        floor = _sqlite_baseline(tmp / "floor.sqlite3", 300)

        s = Server(root)
        try:
            api = f"/api/sessions/{SESSION}/p1"
            s.http.get("/api/info").raise_for_status()
            s.http.get(api + "/frames").raise_for_status()
            slot = int(1.5 * RATE)
            slots = list(range(0, n - slot, slot))
            random.shuffle(slots)
            cold = [
                _timed(lambda i=i: s.http.get(f"{api}/frames/{i}.jpg").raise_for_status())
                for i in (a + random.randrange(slot) for a in slots)
            ]
            time.sleep(0.5)
            uniform = [
                _timed(lambda i=i: s.http.get(f"{api}/frames/{i}.jpg").raise_for_status())
                for i in (random.randrange(n) for _ in range(200))
            ]

            def playback(start: int, count: int, query: str) -> list[float]:
                out = []
                nxt = time.perf_counter()
                for i in range(start, start + count):
                    nxt += 1 / RATE
                    out.append(_timed(lambda i=i: s.http.get(f"{api}/frames/{i}.jpg{query}").raise_for_status()))
                    time.sleep(max(0.0, nxt - time.perf_counter()))
                return out

            play = playback(n // 3, 300, "")
            play_w = playback(2 * n // 3 - 300, 300, "?w=640")
            rev = s.http.get(api + "/labels", params={"annotator": "bench"}).json()["layer"]["revision"]
            writes = []
            for k in range(300):
                a = random.randrange(n - 50)
                body = {"annotator": "bench", "base_revision": rev, "start": a, "stop": a + 30, "cue": "face"}
                t0 = time.perf_counter()
                r = s.http.post(api + "/edits", json=body)
                writes.append(time.perf_counter() - t0)
                r.raise_for_status()
                rev = r.json()["revision"]
                if k % 10 == 9:
                    r = s.http.post(api + "/undo", json={"annotator": "bench", "base_revision": rev})
                    rev = r.raise_for_status().json()["revision"]
            gets = [
                _timed(lambda: s.http.get(api + "/labels", params={"annotator": "bench"}).raise_for_status())
                for _ in range(50)
            ]
        finally:
            s.close()
        replay_cold, replay_edit = _replay(root, 5000)

    rows = [
        [
            f"frame GET, cold random ({len(cold)}), p95",
            C.fmt_s(p95(cold)),
            "≤ 50 ms",
            f"video_frames p95 {C.fmt_s(p95(raw))}",
            C.fmt_ratio(C.speedup(p95(raw), p95(cold))),
            C.verdict(p95(cold) <= 0.050),
        ],
        [
            "frame GET, uniform random (200), p95",
            C.fmt_s(p95(uniform)),
            "≤ 50 ms",
            f"video_frames p95 {C.fmt_s(p95(raw))}",
            C.fmt_ratio(C.speedup(p95(raw), p95(uniform))),
            C.verdict(p95(uniform) <= 0.050),
        ],
        [
            "playback at 30 fps (300), p95",
            C.fmt_s(p95(play)),
            "≤ 15 ms",
            f"static GET p95 {C.fmt_s(p95(static))}",
            C.fmt_ratio(C.speedup(p95(static), p95(play))),
            C.verdict(p95(play) <= 0.015),
        ],
        [
            "playback ?w=640 at 30 fps (300), p95",
            C.fmt_s(p95(play_w)),
            "-",
            f"static GET p95 {C.fmt_s(p95(static))}",
            C.fmt_ratio(C.speedup(p95(static), p95(play_w))),
            C.verdict(None),
        ],
        [
            "label write POST /edits (300), p95",
            C.fmt_s(p95(writes)),
            "≤ 20 ms",
            f"SQLite FULL commit p95 {C.fmt_s(p95(floor))}",
            C.fmt_ratio(C.speedup(p95(floor), p95(writes))),
            C.verdict(p95(writes) <= 0.020),
        ],
        [
            "labels GET (own layer after the writes), p95",
            C.fmt_s(p95(gets)),
            "-",
            f"static GET p95 {C.fmt_s(p95(static))}",
            C.fmt_ratio(C.speedup(p95(static), p95(gets))),
            C.verdict(None),
        ],
        [
            f"layer replay, 5000 entries × {LONG_FRAMES} frames",
            C.fmt_s(replay_cold),
            "-",
            "-",
            "-",
            C.verdict(None),
        ],
        ["edit after the replay", C.fmt_s(replay_edit), "-", "-", "-", C.verdict(None)],
    ]
    C.print_table(
        f"annotation tool server, {WIDTH}×{HEIGHT} JPEG ({C.fmt_bytes(size)}/frame), loopback, 2 cores",
        ["measure", "ours", "target", "baseline", "speedup", ""],
        rows,
    )
    print(
        f"medians: cold {C.fmt_s(float(np.median(cold)))}, playback {C.fmt_s(float(np.median(play)))}, "
        f"write {C.fmt_s(float(np.median(writes)))}; baselines: video_frames {C.fmt_s(float(np.median(raw)))}, "
        f"static {C.fmt_s(float(np.median(static)))}, SQLite {C.fmt_s(float(np.median(floor)))}"
    )


if __name__ == "__main__":
    C.run(main)

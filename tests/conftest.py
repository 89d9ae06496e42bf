"""Shared fixtures for the format-layer tests: array builders per stream kind and one small dataset.

The dataset (written once per test session) has two sessions:

* ``s01``: the synthetic two-person session of :mod:`gazelog.synthetic` (3 s, with video);
* ``h01``: hand-built streams of every kind with known values (a linear pose with a gap,
  two trials, unicode events, joint states, ...), one hour after ``s01``.

Tests that damage files work on a copy (:func:`dataset_copy`), never on the shared folder.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from gazelog.clock import ClockModel, ClockSegment
from gazelog.cues import CUE_VALUES
from gazelog.formats.kinds import StreamKind
from gazelog.formats.manifest import MANIFEST_NAME
from gazelog.formats.writer import STAGING, DatasetWriter, SessionWriter
from gazelog.synthetic import START_NS, write_synthetic_session
from gazelog.timebase import NS_PER_S

STUDY = {"id": "fixture-study", "name": "format-layer test fixture"}
#: The hand-built session starts one hour after the synthetic one.
HAND_START_NS = START_NS + 3600 * NS_PER_S
JOINTS = ("shoulder", "elbow", "wrist")
SYNTHETIC_SECONDS = 3.0

#: The hand-built pose: samples every 10 ms over 4 s except in the gap [1.5 s, 2.0 s).
POSE_RATE_HZ = 100.0
POSE_GAP_S = (1.5, 2.0)
POSE_SECONDS = 4.0
#: Angle (rad) per second of the pose's rotation about +z.
POSE_YAW_RATE = 0.3
#: The hand-built trials: (start s, duration s) after the session start.
TRIALS_S = ((0.5, 1.0), (2.5, 0.8))
ATTACHMENT = b'{"camera": "world", "rms_px": 0.41}'

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


# -- builders ------------------------------------------------------------------------------
def sample_times(n: int, rate_hz: float, start_ns: int = HAND_START_NS) -> IntArray:
    """``n`` strictly increasing times at ``rate_hz`` from ``start_ns``."""
    out: IntArray = start_ns + np.rint(np.arange(n) * (NS_PER_S / rate_hz)).astype(np.int64)
    return out


def event_times(rng: np.random.Generator, n: int, start_ns: int = HAND_START_NS) -> IntArray:
    """``n`` non-decreasing times (two neighbours share a time) over about 4 s."""
    t = np.sort(rng.integers(0, 4 * NS_PER_S, size=n)).astype(np.int64) + start_ns
    if n > 2:
        t[2] = t[1]
    return t


def unit_quaternions(rng: np.random.Generator, n: int) -> FloatArray:
    q = rng.normal(size=(n, 4))
    out: FloatArray = q / np.linalg.norm(q, axis=1, keepdims=True)
    return out


def unit_vectors(rng: np.random.Generator, n: int) -> FloatArray:
    v = rng.normal(size=(n, 3))
    out: FloatArray = v / np.linalg.norm(v, axis=1, keepdims=True)
    return out


UNICODE_WORDS = ("plain", "Grüße", "日本語", "emoji 🎯", "quote \" and \\ slash", "", "tab\tand\nnewline")


def _words(rng: np.random.Generator, n: int, prefix: str = "") -> list[str]:
    return [prefix + UNICODE_WORDS[int(i)] for i in rng.integers(0, len(UNICODE_WORDS), size=n)]


def pose_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    q = unit_quaternions(rng, n)
    pos = rng.uniform(-2, 2, size=(n, 3))
    return {"x_m": pos[:, 0], "y_m": pos[:, 1], "z_m": pos[:, 2],
            "qx": q[:, 0], "qy": q[:, 1], "qz": q[:, 2], "qw": q[:, 3]}


def point_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    pos = rng.uniform(-2, 2, size=(n, 3))
    return {"x_m": pos[:, 0], "y_m": pos[:, 1], "z_m": pos[:, 2]}


def gaze_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    cols: dict[str, Any] = {
        "confidence": rng.uniform(0, 1, n), "norm_x": rng.uniform(0, 1, n), "norm_y": rng.uniform(0, 1, n),
    }
    point = rng.uniform(-1, 1, size=(n, 3))
    point[::4] = np.nan  # 2-D only gaze: no 3-D fields
    for a, axis in enumerate("xyz"):
        cols[f"point_{axis}_m"] = point[:, a]
    for eye in (0, 1):
        centre = rng.uniform(-0.05, 0.05, size=(n, 3))
        normal = unit_vectors(rng, n)
        for a, axis in enumerate("xyz"):
            cols[f"eye{eye}_center_{axis}_m"] = centre[:, a]
            cols[f"eye{eye}_normal_{axis}"] = normal[:, a]
    cols["confidence"][3] = np.nan
    cols["eyes"] = rng.integers(0, 4, n)
    return cols


def gaze_ray_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    d = unit_vectors(rng, n)
    d[5] = np.nan
    o = rng.uniform(-1, 1, size=(n, 3))
    return {"confidence": rng.uniform(0, 1, n), "origin_x_m": o[:, 0], "origin_y_m": o[:, 1], "origin_z_m": o[:, 2],
            "direction_x": d[:, 0], "direction_y": d[:, 1], "direction_z": d[:, 2]}


def pupil_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    normal = unit_vectors(rng, n)
    return {"eye_id": rng.integers(0, 2, n), "confidence": rng.uniform(0, 1, n), "norm_x": rng.uniform(0, 1, n),
            "norm_y": rng.uniform(0, 1, n), "diameter_px": rng.uniform(20, 60, n),
            "diameter_3d_mm": rng.uniform(2, 8, n), "model_confidence": rng.uniform(0, 1, n),
            "theta_rad": rng.uniform(0, np.pi, n), "phi_rad": rng.uniform(-np.pi, 0, n),
            "circle_normal_x": normal[:, 0], "circle_normal_y": normal[:, 1], "circle_normal_z": normal[:, 2]}


def video_frame_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    return {"frame_index": np.cumsum(rng.integers(1, 3, n)) - 1, "width_px": np.full(n, 320),
            "height_px": np.full(n, 240)}


def event_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    payload = [json.dumps({"k": int(i), "text": w}, ensure_ascii=False) for i, w in enumerate(_words(rng, n))]
    return {"duration_ns": rng.integers(0, NS_PER_S, n), "category": _words(rng, n, "cat "),
            "label": _words(rng, n), "payload_json": payload}


def trial_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    return {"duration_ns": rng.integers(NS_PER_S // 10, NS_PER_S, n), "trial_id": [f"t{i:03d}" for i in range(n)],
            "action": _words(rng, n, "act "), "condition": _words(rng, n), "object_name": _words(rng, n, "cup ")}


def label_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    cues = sorted(CUE_VALUES)
    return {"frame_index": np.arange(n) * 3, "cue": [cues[int(i)] for i in rng.integers(0, len(cues), n)],
            "source": _words(rng, n, "src "), "annotator": _words(rng, n), "revision": rng.integers(0, 5, n),
            "score": rng.uniform(0, 1, n), "angle_deg": rng.uniform(-30, 30, n)}


def blink_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    return {"duration_ns": rng.integers(50_000_000, 400_000_000, n), "confidence": rng.uniform(0, 1, n)}


def fixation_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    point = rng.uniform(-1, 1, size=(n, 3))
    point[1] = np.nan
    return {"duration_ns": rng.integers(100_000_000, 600_000_000, n), "confidence": rng.uniform(0, 1, n),
            "norm_x": rng.uniform(0, 1, n), "norm_y": rng.uniform(0, 1, n), "dispersion_deg": rng.uniform(0, 2, n),
            "point_x_m": point[:, 0], "point_y_m": point[:, 1], "point_z_m": point[:, 2]}


def joint_state_columns(rng: np.random.Generator, n: int) -> dict[str, Any]:
    k = len(JOINTS)
    pos = [tuple(float(v) for v in rng.uniform(-np.pi, np.pi, k)) for _ in range(n)]
    vel = [tuple(float(v) for v in rng.normal(size=k)) for _ in range(n)]
    # Effort is optional per message: every third message has none.
    eff = [() if i % 3 == 0 else tuple(float(v) for v in rng.normal(size=k)) for i in range(n)]
    return {"position_rad": pos, "velocity_rad_s": vel, "effort_nm": eff}


COLUMN_BUILDERS: dict[StreamKind, Callable[[np.random.Generator, int], dict[str, Any]]] = {
    StreamKind.POSE: pose_columns,
    StreamKind.POINT: point_columns,
    StreamKind.GAZE: gaze_columns,
    StreamKind.GAZE_RAY: gaze_ray_columns,
    StreamKind.PUPIL: pupil_columns,
    StreamKind.VIDEO_FRAME: video_frame_columns,
    StreamKind.EVENT: event_columns,
    StreamKind.TRIAL: trial_columns,
    StreamKind.LABEL: label_columns,
    StreamKind.BLINK: blink_columns,
    StreamKind.FIXATION: fixation_columns,
    StreamKind.JOINT_STATE: joint_state_columns,
}
#: Nominal rates of the sampled kinds in the builders.
RATES_HZ: dict[StreamKind, float] = {
    StreamKind.POSE: 100.0, StreamKind.POINT: 100.0, StreamKind.GAZE: 60.0, StreamKind.GAZE_RAY: 60.0,
    StreamKind.PUPIL: 120.0,
    StreamKind.VIDEO_FRAME: 30.0, StreamKind.JOINT_STATE: 50.0,
}


@dataclass
class StreamArrays:
    """What a test hands to ``add_stream`` (and later compares what it reads with)."""

    kind: StreamKind
    stream_id: str
    t_ns: IntArray
    columns: dict[str, Any]
    t_device_ns: IntArray
    info: dict[str, Any] = field(default_factory=dict)

    def add_to(self, sw: SessionWriter) -> None:
        sw.add_stream(self.kind, self.stream_id, self.t_ns, self.columns, t_device_ns=self.t_device_ns, **self.info)

    def record_values(self, i: int) -> tuple[Any, ...]:
        """The payload values of sample ``i`` in record order (after the two times)."""
        return tuple(self.columns[name][i] for name in self.columns)


def build_stream(kind: StreamKind, n: int, seed: int, *, stream_id: str | None = None,
                 start_ns: int = HAND_START_NS, clock: str = "reference", **info: Any) -> StreamArrays:
    """A stream of ``n`` valid samples of ``kind`` (deterministic for a seed)."""
    rng = np.random.default_rng(seed)
    rate = RATES_HZ.get(kind)
    t = sample_times(n, rate, start_ns) if rate is not None else event_times(rng, n, start_ns)
    cols = COLUMN_BUILDERS[kind](rng, n)
    base: dict[str, Any] = {"device": "test rig", "clock": clock, "rate_hz": rate}
    if kind is StreamKind.JOINT_STATE:
        base["joints"] = JOINTS
    base.update(info)
    # Device time: a fixed offset from the synchronised time (custom types carry it verbatim).
    t_dev = t - 1_234_567_890
    return StreamArrays(kind, stream_id or f"test/{kind.value}", t, cols, t_dev, base)


def all_kind_streams(seed: int = 0, n: int = 40) -> list[StreamArrays]:
    return [build_stream(kind, n, seed + i) for i, kind in enumerate(StreamKind)]


# -- the hand-built session ---------------------------------------------------------------
#: Device clock of the mocap system: epoch-scale device times, pivot 0, drift and offset.
MOCAP_CLOCK = ClockModel("mocap", (ClockSegment(0, 1 << 62, offset_ns=2_500_000_123, drift_ppm=40.0),),
                         method="manual", description="test mocap clock")
PUPIL_CLOCK = ClockModel(
    "p1/pupil",
    (ClockSegment(HAND_START_NS - 10 * NS_PER_S, HAND_START_NS + 100 * NS_PER_S,
                  offset_ns=HAND_START_NS - 5_000 * NS_PER_S, drift_ppm=-30.0, device_pivot_ns=5_000 * NS_PER_S),),
    method="manual", description="test pupil clock (uptime epoch)",
)


def pose_truth(t_ns: npt.ArrayLike) -> dict[str, FloatArray]:
    """The hand-built pose as a function of time: linear position, constant-rate yaw."""
    s = (np.asarray(t_ns, dtype=np.int64) - HAND_START_NS).astype(np.float64) / NS_PER_S
    half = POSE_YAW_RATE * s / 2
    return {"x_m": 0.5 + 0.25 * s, "y_m": 0.3 - 0.1 * s, "z_m": np.full_like(s, 1.2),
            "qx": np.zeros_like(s), "qy": np.zeros_like(s), "qz": np.sin(half), "qw": np.cos(half)}


def hand_pose() -> StreamArrays:
    """``p1/head``: device times on the mocap clock, synchronised times from its model.

    No nominal rate: the gap would put the measured rate more than 5 % below it.
    """
    n = int(POSE_SECONDS * POSE_RATE_HZ)
    # True device times: what the mocap PC stamped (10 ms steps on its own clock).
    t_sync_nominal = sample_times(n, POSE_RATE_HZ)
    t_dev_all = MOCAP_CLOCK.to_device(t_sync_nominal) + 7  # not exactly the inverse image of round times
    t_all = MOCAP_CLOCK.to_sync(t_dev_all)
    s = (t_all - HAND_START_NS) / NS_PER_S
    keep = (s < POSE_GAP_S[0]) | (s >= POSE_GAP_S[1])
    t, t_dev = t_all[keep], t_dev_all[keep]
    cols = pose_truth(t)
    return StreamArrays(StreamKind.POSE, "p1/head", t, cols, t_dev,
                        {"device": "mocap", "clock": "mocap", "participant": "p1", "frame_id": "world"})


def hand_trials() -> StreamArrays:
    t = np.array([HAND_START_NS + round(a * NS_PER_S) for a, _ in TRIALS_S], dtype=np.int64)
    cols = {"duration_ns": np.array([round(d * NS_PER_S) for _, d in TRIALS_S], dtype=np.int64),
            "trial_id": ["p1-t000", "p1-t001"], "action": ["handover", "pick_and_place"],
            "condition": ["full", "empty"], "object_name": ["cup_full", "cup_empty"]}
    return StreamArrays(StreamKind.TRIAL, "p1/trials", t, cols, PUPIL_CLOCK.to_device(t),
                        {"device": "annotations", "clock": "p1/pupil", "participant": "p1"})


def hand_streams() -> dict[str, StreamArrays]:
    out = [hand_pose(), hand_trials()]
    specs = [
        (StreamKind.GAZE, "p1/gaze", 200), (StreamKind.GAZE_RAY, "p1/gaze_ray", 120),
        (StreamKind.PUPIL, "p1/pupil0", 300), (StreamKind.VIDEO_FRAME, "p1/world", 90),
        (StreamKind.EVENT, "p1/events", 8), (StreamKind.LABEL, "p1/labels", 20),
        (StreamKind.BLINK, "p1/blinks", 5), (StreamKind.FIXATION, "p1/fixations", 10),
    ]
    for i, (kind, sid, n) in enumerate(specs):
        s = build_stream(kind, n, 100 + i, stream_id=sid, clock="p1/pupil", participant="p1",
                         frame_id="p1/world_camera_optical")
        s.t_device_ns = PUPIL_CLOCK.to_device(s.t_ns)
        out.append(s)
    out.append(build_stream(StreamKind.JOINT_STATE, 150, 200, stream_id="robot/joints", frame_id="base_link"))
    return {s.stream_id: s for s in out}


@dataclass(frozen=True)
class FixtureDataset:
    root: Path
    hand: dict[str, StreamArrays]


def write_fixture(root: Path) -> FixtureDataset:
    hand = hand_streams()
    with DatasetWriter(root, study=STUDY) as w:
        with w.session("s01", participants=["p1", "p2"]) as sw:
            write_synthetic_session(sw, duration_s=SYNTHETIC_SECONDS, seed=7, video=True)
        with w.session("h01", participants=["p1"]) as sw:
            sw.add_clock(MOCAP_CLOCK)
            sw.add_clock(PUPIL_CLOCK)
            for s in hand.values():
                s.add_to(sw)
            sw.add_static_transform("p1/head", "p1/world_camera_optical", (0.08, 0.0, 0.02), (0.0, 0.0, 0.0, 1.0))
            sw.add_attachment("calibration.json", ATTACHMENT, "application/json")
            sw.add_metadata("rig", {"room": "lab 2", "tables": 1})
    return FixtureDataset(root, hand)


@pytest.fixture(scope="session")
def fixture_dataset(tmp_path_factory: pytest.TempPathFactory) -> FixtureDataset:
    """The shared two-session dataset. Read only: copy it before changing anything."""
    return write_fixture(tmp_path_factory.mktemp("fixture") / "dataset")


@pytest.fixture
def dataset_copy(fixture_dataset: FixtureDataset, tmp_path: Path) -> Path:
    """A private copy of the fixture dataset, free to damage."""
    dst = tmp_path / "copy"
    shutil.copytree(fixture_dataset.root, dst)
    return dst


# -- helpers on dataset folders ---------------------------------------------------------------
def snapshot(root: Path) -> dict[str, str]:
    """Every file (relative path → sha256) and every partition or session folder (→ ``"dir"``) under
    ``root``; the lock file is left out, and so are empty per-kind folders such as ``tables/label``."""
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_file() and p.name != ".gazelog.lock":
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        elif p.is_dir() and (p.name.startswith("session=") or p.parent.name == "sessions" or p.name == STAGING):
            out[rel] = "dir"
    return out


def read_manifest(root: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((root / MANIFEST_NAME).read_text(encoding="utf-8"))
    return data


def write_manifest(root: Path, data: dict[str, Any]) -> None:
    (root / MANIFEST_NAME).write_text(json.dumps(data, indent=2), encoding="utf-8")


def refresh_file_entry(root: Path, rel: str) -> None:
    """Make the manifest's sha256 and size of ``rel`` match the file on disk again."""
    data = read_manifest(root)
    p = root / rel
    for s in data["sessions"]:
        for f in s["files"]:
            if f["path"] == rel:
                f["sha256"] = hashlib.sha256(p.read_bytes()).hexdigest()
                f["size_bytes"] = p.stat().st_size
    write_manifest(root, data)


def manifest_stream(data: dict[str, Any], session: str, stream: str) -> dict[str, Any]:
    sess = next(s for s in data["sessions"] if s["id"] == session)
    st: dict[str, Any] = next(x for x in sess["streams"] if x["id"] == stream)
    return st


#: The real sample files (``../shared/samples`` next to the repository); never copied into it.
SAMPLES_DIR = Path(__file__).resolve().parents[2] / "shared" / "samples"


@pytest.fixture(scope="session")
def samples() -> Path:
    """The shared real sample files; tests that need them skip where they are absent."""
    if not SAMPLES_DIR.is_dir():
        pytest.skip(f"real sample files not found at {SAMPLES_DIR}")
    return SAMPLES_DIR


@pytest.fixture(scope="session")
def sim_handover(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small simulated handover study (one session, with a Player export), written once through the CLI.

    Read-only for the tests: a test that changes a file works on a copy.
    """
    from gazelog.cli import main

    out = tmp_path_factory.mktemp("sim") / "handover"
    assert main(["simulate", "handover", "--out", str(out), "--scale", "small", "--player-export", "--jobs", "2"]) == 0
    return out


@pytest.fixture(scope="session")
def sim_haptic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small simulated haptic study (one VR session), written once."""
    from gazelog.simulate.haptic import simulate_haptic

    out = tmp_path_factory.mktemp("sim") / "haptic"
    simulate_haptic(out, scale="small", seed=0)
    return out


@dataclass(frozen=True)
class DemoRun:
    out: Path
    code: int
    printed: str


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> DemoRun:
    """``gazelog demo`` run once (small scale) into ``<tmp>/gazelog-demo``, with what it printed."""
    import contextlib
    import io

    from gazelog.cli import main

    out = tmp_path_factory.mktemp("demo") / "gazelog-demo"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["demo", "--out", str(out)])
    return DemoRun(out, code, buf.getvalue())


@pytest.fixture(scope="session")
def sim_handover_dataset(sim_handover: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``sim_handover`` converted without images (the labels need frame times, not pixels); read-only."""
    from gazelog.cli import main

    out = tmp_path_factory.mktemp("sim-ds") / "dataset"
    assert main(["convert", "study", str(sim_handover / "study.toml"), "--out", str(out), "--video", "none"]) == 0
    return out


def browser_dom(page: Path, profile: Path) -> str:
    """The DOM of a local HTML file as headless Chromium renders it with no network (every host
    name fails to resolve); skips the test where Chromium is not installed."""
    import subprocess

    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("chromium not installed")
    command = [
        browser,
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--host-resolver-rules=MAP * ~NOTFOUND",
        f"--user-data-dir={profile}",
        "--dump-dom",
        page.resolve().as_uri(),
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout


@pytest.fixture
def annotation_dataset(demo_run: DemoRun, tmp_path: Path) -> Path:
    """A private copy of the small demo's handover dataset (world video with images, labels
    ``auto`` and ``truth``), free to annotate and commit into. Files are hard links: every
    dataset write replaces files by rename, so the shared originals are never changed."""
    import os

    assert demo_run.code == 0, demo_run.printed
    dst = tmp_path / "dataset"
    shutil.copytree(demo_run.out / "dataset", dst, copy_function=os.link)
    return dst


class Served:
    """``gazelog annotate DS --port 0 ...`` running in a subprocess (the annotation tool's real
    server on loopback); the URL is its first stdout line."""

    SESSION = "pair1_rep1"

    def __init__(self, root: Path, *args: str) -> None:
        import selectors
        import subprocess
        import sys

        import httpx

        command = [sys.executable, "-m", "gazelog", "annotate", str(root), "--port", "0", "--no-browser-hint", *args]
        self.proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        ready = sel.select(timeout=90)
        sel.close()
        line = self.proc.stdout.readline() if ready else ""
        if not line.startswith("http://127.0.0.1:"):
            self.proc.kill()
            _, err = self.proc.communicate()
            raise AssertionError(f"server did not start: {line!r} {err[-3000:]}")
        self.url = line.strip().rstrip("/")
        self.port = int(self.url.rsplit(":", 1)[1])
        self.origin = self.url
        self.http = httpx.Client(base_url=self.url, timeout=30)

    def api(self, participant: str = "p1") -> str:
        return f"/api/sessions/{self.SESSION}/{participant}"

    def post(self, path: str, body: dict[str, Any], **headers: str) -> Any:
        return self.http.post(path, json=body, headers={"Origin": self.origin, **headers})

    def layer(self, participant: str, annotator: str = "alice") -> dict[str, Any]:
        r = self.http.get(f"{self.api(participant)}/labels", params={"annotator": annotator})
        assert r.status_code == 200, r.text
        layer: dict[str, Any] = r.json()["layer"]
        return layer

    def stop(self, sig: int = 15) -> tuple[int, str, str]:
        self.http.close()
        self.proc.send_signal(sig)
        out, err = self.proc.communicate(timeout=120)
        return self.proc.returncode, out, err

"""``gazelog simulate haptic``: the headset log, the scene file, the truth and the study file,
checked with independent readers (csv, json, pyarrow) against the paper's setup."""

from __future__ import annotations

import csv
import io
import json
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo

import numpy as np
import numpy.typing as npt
import pyarrow.parquet as pq
import pytest
from scipy.spatial.transform import Rotation

from gazelog.clock import ClockModel
from gazelog.errors import UsageError
from gazelog.simulate import haptic_layout as L
from gazelog.simulate import vr_log as V
from gazelog.simulate.haptic import SessionSpec, simulate_haptic

SAMPLE = Path("/work/shared/samples/vr_unity/eyedentify3d_htc_vive_pro_eye_sranipal_TESTNA01_2D_Fist3.csv")
FloatArray = npt.NDArray[np.float64]


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("haptic") / "raw"
    simulate_haptic(out, scale="small", seed=0, jobs=1)
    return out


@pytest.fixture(scope="module")
def paper(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("haptic_paper") / "raw"
    simulate_haptic(out, scale="paper", seed=3)
    return out


def _log_path(raw: Path, participant: str = "p1") -> Path:
    return raw / "sessions" / f"haptic_{participant}" / "vr" / f"{participant}_vive_pro_eye.csv"


def _read_log(path: Path) -> tuple[list[str], dict[str, list[str]]]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f, delimiter=";"))
    header, body = rows[0], rows[1:]
    return header, {c: [r[i] for r in body] for i, c in enumerate(header)}


def _num(cols: dict[str, list[str]], *names: str) -> FloatArray:
    return np.array([[float(x) for x in cols[n]] for n in names], dtype=np.float64).T


# Unity (left-handed, X right, Y up, Z forward) -> canonical (X forward, Y left, Z up), written out
# independently of gazelog.frames.
_C = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _unity_pose(cols: dict[str, list[str]], body: str) -> tuple[FloatArray, Rotation]:
    """Canonical positions and Unity rotations (as scipy Rotations in Unity axes)."""
    p = _num(cols, f"{body}_pos_x", f"{body}_pos_y", f"{body}_pos_z")
    e = _num(cols, f"{body}_rot_x", f"{body}_rot_y", f"{body}_rot_z")
    return p @ _C.T, Rotation.from_euler("zxy", e[:, [2, 0, 1]], degrees=True)


def _gaze_rays(cols: dict[str, list[str]]) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]]:
    """World origins and directions of the combined gaze, and which rows are valid."""
    head_p_unity = _num(cols, "helmet_pos_x", "helmet_pos_y", "helmet_pos_z")
    e = _num(cols, "helmet_rot_x", "helmet_rot_y", "helmet_rot_z")
    r = Rotation.from_euler("zxy", e[:, [2, 0, 1]], degrees=True)
    flip = np.array([-1.0, 1.0, 1.0])  # SRanipal (X left) -> Unity head frame (X right)
    o = _num(cols, "gaze_origin_C.x(mm)", "gaze_origin_C.y(mm)", "gaze_origin_C.z(mm)") * flip / 1000.0
    d = _num(cols, "gaze_direct_C.x", "gaze_direct_C.y", "gaze_direct_C.z") * flip
    origin = (head_p_unity + r.apply(o)) @ _C.T
    direction = r.apply(d) @ _C.T
    valid = np.array([int(v) for v in cols["eye_valid_C"]]) == 31
    return origin, direction, valid


def _table(path: Path) -> dict[str, Any]:
    return pq.read_table(path).to_pydict()


def test_log_has_the_real_sample_layout(small: Path) -> None:
    with SAMPLE.open(newline="") as f:
        sample_header = next(csv.reader(f, delimiter=";"))
    raw = _log_path(small).read_bytes()
    assert raw.count(b"\r\n") == raw.count(b"\n")  # CRLF only
    assert raw.endswith(b"\r\n")
    header, cols = _read_log(_log_path(small))
    assert header[: len(sample_header)] == sample_header
    assert header[len(sample_header) :] == list(V.EXTRA_COLUMNS)
    lines = raw.decode("ascii").split("\r\n")[:-1]
    assert all(line.count(";") == len(header) - 1 for line in lines)
    assert set(cols["distance_valid_C"]) == {"False"}
    assert all(0.0 <= float(x) < 360.0 for x in cols["helmet_rot_y"])
    # Numbers look like the sample's: 4 decimals for the pose, at most 7 significant digits elsewhere.
    assert all(len(x.split(".")[1]) == 4 for x in cols["helmet_pos_x"])
    assert max(len(x.replace("-", "").replace(".", "").lstrip("0")) for x in cols["gaze_direct_C.z"]) <= 7


def test_log_runs_at_90_hz_on_both_clocks(small: Path) -> None:
    _, cols = _read_log(_log_path(small))
    frames = np.array([int(x) for x in cols["frame"]])
    assert (np.diff(frames) == 1).all()
    ms = np.array([int(x) for x in cols["time_stamp(ms)"]])
    assert ms.min() >= -(2**31)
    assert ms.max() < 2**31
    d_ms = np.diff(ms) % 2**32  # undo the int32 wrap
    assert set(np.unique(d_ms)) <= {11, 12}
    assert abs(d_ms.mean() - 1000 / 90) < 0.01
    ticks = np.array([int(x) for x in cols["time(100ns)"]])
    d_ticks = np.diff(ticks)
    assert abs(d_ticks.mean() - 1e7 / 90) < 60  # drift (tens of ppm) and logging jitter only
    assert (d_ticks > 0).all()


def test_clock_truth_maps_both_timestamps_to_the_true_frame_times(small: Path) -> None:
    _, cols = _read_log(_log_path(small))
    clocks = json.loads((small / "truth" / "haptic_p1" / "clocks.json").read_text())["clocks"]
    frames = _table(small / "truth" / "haptic_p1" / "frames.parquet")
    t_true = np.array(frames["t_ns"], dtype=np.int64)
    # time(100ns): .NET ticks of the local wall-clock time in Europe/Paris.
    zone = ZoneInfo("Europe/Paris")
    local0 = datetime(1, 1, 1) + timedelta(microseconds=int(cols["time(100ns)"][0]) // 10)
    utc_offset_ns = int(local0.replace(tzinfo=zone).utcoffset().total_seconds()) * 10**9  # type: ignore[union-attr]
    ticks = np.array([int(x) for x in cols["time(100ns)"]], dtype=np.int64)
    pc_utc_ns = (ticks - 621_355_968_000_000_000) * 100 - utc_offset_ns
    pc = ClockModel.from_json(clocks["p1/vive"])
    err = pc.to_sync(pc_utc_ns) - t_true  # the logging latency, 0.3-4 ms
    assert err.min() >= 0
    assert err.max() < 4_200_000
    # The PC clock is off by tens of ms to seconds: reading it as true time would be wrong.
    assert abs(int(pc_utc_ns[0]) - int(t_true[0])) > 10_000_000
    ms = np.array([int(x) for x in cols["time_stamp(ms)"]], dtype=np.int64)
    unwrapped = ms[0] + np.concatenate([[0], np.cumsum(np.diff(ms) % 2**32)])
    dev = ClockModel.from_json(clocks["p1/vive/sranipal"])
    err = dev.to_sync(unwrapped * 1_000_000) - t_true  # ms truncation: within 1 ms
    assert err.min() > -1_100_000
    assert err.max() <= 100_000


def test_unity_conversion_round_trip() -> None:
    rng = np.random.default_rng(5)
    p = rng.normal(size=(200, 3))
    q = Rotation.random(200, random_state=6).as_quat()
    pu, eu = V.canonical_to_unity_pose(p, q)
    assert np.allclose(pu, p @ _C)  # unity = C^T canonical
    assert ((eu >= 0) & (eu < 360)).all()
    p2, q2 = V.unity_to_canonical_pose(pu, eu)
    assert np.allclose(p2, p)
    assert np.allclose(np.abs(np.sum(q2 * q, axis=1)), 1.0)
    # Unity's conventions: +90 deg about Unity Y turns forward (+Z) to the right (+X) ...
    assert np.allclose(Rotation.from_quat(V.unity_euler_to_quat([0.0, 90.0, 0.0])).apply([0, 0, 1]), [[1, 0, 0]])
    # ... which is a turn to the right, -90 deg about canonical Z.
    _, q_turn = V.unity_to_canonical_pose([[0.0, 0.0, 0.0]], [[0.0, 90.0, 0.0]])
    assert np.allclose(Rotation.from_quat(q_turn).apply([1, 0, 0]), [[0, -1, 0]])
    # SRanipal's eye frame: X left, Y up, Z forward.
    assert np.allclose(V.head_to_sranipal(np.eye(3)), [[0, 0, 1], [1, 0, 0], [0, 1, 0]])
    assert np.allclose(V.sranipal_to_head(V.head_to_sranipal(p)), p)


def test_logged_poses_recover_the_true_canonical_poses(small: Path) -> None:
    _, cols = _read_log(_log_path(small))
    frames = _table(small / "truth" / "haptic_p1" / "frames.parquet")
    motion = _table(small / "truth" / "haptic_p1" / "motion.parquet")
    t = np.array(frames["t_ns"], dtype=np.float64)
    tm = np.array(motion["t_ns"], dtype=np.float64)
    for body, truth in (("helmet", "head"), ("tracker", "hand")):
        p_log, q_log = V.unity_to_canonical_pose(
            _num(cols, f"{body}_pos_x", f"{body}_pos_y", f"{body}_pos_z"),
            _num(cols, f"{body}_rot_x", f"{body}_rot_y", f"{body}_rot_z"),
        )
        p_true = np.stack([np.interp(t, tm, motion[f"{truth}_{a}_m"]) for a in "xyz"], axis=1)
        assert np.abs(p_log - p_true).max() < 0.003
        q_true = np.stack([np.interp(t, tm, motion[f"{truth}_q_{a}"]) for a in "xyzw"], axis=1)
        q_true /= np.linalg.norm(q_true, axis=1, keepdims=True)
        angle = (Rotation.from_quat(q_log).inv() * Rotation.from_quat(q_true)).magnitude()
        assert np.degrees(angle).max() < 1.0


def _gaze_on(raw: Path, participant: str = "p1") -> tuple[FloatArray, npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """Per log row: the angle (deg) from the logged gaze ray to each ball, the nearest ball and validity."""
    _, cols = _read_log(_log_path(raw, participant))
    scene = json.loads((raw / "scene" / "targets.json").read_text())
    balls = np.array([t["world"] for t in scene["targets"]])
    origin, direction, valid = _gaze_rays(cols)
    to_ball = balls[None, :, :] - origin[:, None, :]
    to_ball /= np.linalg.norm(to_ball, axis=2, keepdims=True)
    unit = direction / np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-12)
    ang = np.degrees(np.arccos(np.clip(np.einsum("nbk,nk->nb", to_ball, unit), -1.0, 1.0)))
    return ang, ang.argmin(axis=1), valid


def test_gaze_reaches_the_target_before_the_hand_moves(small: Path, paper: Path) -> None:
    for raw, participants in ((small, ["p1"]), (paper, ["p1", "p2", "p3"])):
        for pid in participants:
            _, cols = _read_log(_log_path(raw, pid))
            ang, nearest, valid = _gaze_on(raw, pid)
            trial = np.array([int(x) for x in cols["trial"]])
            hand, _ = _unity_pose(cols, "tracker")
            truth = _table(raw / "truth" / f"haptic_{pid}" / "trials.parquet")
            frames = _table(raw / "truth" / f"haptic_{pid}" / "frames.parquet")
            t = np.array(frames["t_ns"], dtype=np.int64)
            for k, target in enumerate(truth["target"]):
                rows = np.flatnonzero(trial == truth["trial"][k])
                b = L.target_index(target)
                on = valid[rows] & (nearest[rows] == b) & (ang[rows, b] < 4.0)
                # First frame of a run of >= 5 frames on the target: the gaze arrival.
                run = np.convolve(on.astype(int), np.ones(5, dtype=int), mode="full")[4:]
                arrive = rows[int(np.flatnonzero(run[: len(on)] == 5)[0])]
                moved = np.linalg.norm(hand[rows] - hand[rows[0]], axis=1) > 0.01
                onset = rows[int(np.flatnonzero(moved)[0])]
                lead_s = (t[onset] - t[arrive]) / 1e9
                assert 0.45 < lead_s < 1.75, (pid, target, lead_s)
                # The ray enters the 4 deg cone in the slow end of the saccade, before it ends.
                assert -0.07 < (t[arrive] - truth["gaze_arrival_ns"][k]) / 1e9 < 0.03
                true_lead = (truth["hand_onset_ns"][k] - truth["gaze_arrival_ns"][k]) / 1e9
                assert 0.5 <= true_lead <= 1.5
                assert abs(lead_s - true_lead) < 0.25  # the 1 cm onset criterion lags a little
                reach_s = (truth["hand_arrival_ns"][k] - truth["hand_onset_ns"][k]) / 1e9
                assert 0.8 <= reach_s <= 1.6


def test_blinks_drop_the_validity(paper: Path) -> None:
    for pid in ("p1", "p2", "p3"):
        _, cols = _read_log(_log_path(paper, pid))
        valid = np.array([int(x) for x in cols["eye_valid_L"]])
        assert set(np.unique(valid)) <= {8, 24, 31}
        assert (valid == 8).any()
        assert (valid == 31).mean() > 0.9
        shut = valid != 31
        assert all(float(x) == 0.0 for x, s in zip(cols["gaze_direct_L.x"], shut, strict=True) if s)
        assert all(float(x) == -1.0 for x, s in zip(cols["pupil_diameter_L(mm)"], shut, strict=True) if s)
        blink = np.array(_table(paper / "truth" / f"haptic_{pid}" / "motion.parquet")["blink"])
        assert 0.0 < blink.mean() < 0.1


def test_hand_path_p1_p16_passes_near_p8_and_p13(small: Path, paper: Path) -> None:
    scene = json.loads((small / "scene" / "targets.json").read_text())
    pos = {t["id"]: np.array(t["world"]) for t in scene["targets"]}
    a, b = pos["P1"], pos["P16"]
    for mid in ("P8", "P13"):
        s = np.clip((pos[mid] - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        assert np.linalg.norm(a + s * (b - a) - pos[mid]) < L.LINE_PASS_M
    balls = np.array([pos[f"P{i}"] for i in range(1, 17)])
    for raw, participants in ((small, ["p1"]), (paper, ["p1", "p2", "p3"])):
        for pid in participants:
            _, cols = _read_log(_log_path(raw, pid))
            truth = _table(raw / "truth" / f"haptic_{pid}" / "trials.parquet")
            k = truth["trajectory"].index("P1-P16")
            rows = np.flatnonzero(np.array([int(x) for x in cols["trial"]]) == truth["trial"][k])
            hand, _ = _unity_pose(cols, "tracker")
            path = hand[rows]
            for mid in ("P8", "P13"):
                assert np.linalg.norm(path - pos[mid], axis=1).min() < L.HAND_PASS_M
            nearest = np.linalg.norm(path[:, None, :] - balls[None], axis=2).argmin(axis=1) + 1
            seq = [int(x) for i, x in enumerate(nearest) if i == 0 or nearest[i - 1] != x]
            assert seq == [1, 8, 13, 16]  # strategy 1 (nearest ball) sees P8 and P13 on the way


def test_scene_targets_fit_the_setup(small: Path) -> None:
    scene = json.loads((small / "scene" / "targets.json").read_text())
    assert [t["id"] for t in scene["targets"]] == [f"P{i}" for i in range(1, 17)]
    assert scene["ball_radius_m"] == 0.07
    base = np.array(scene["robot_base"]["world"])
    assert base[2] == pytest.approx(0.8)
    assert np.hypot(base[0], base[1]) == pytest.approx(0.7, abs=0.01)  # 0.7 m from the seat
    centre = np.array(scene["ring_centre"]["world"])
    plane_p = np.array(scene["safety_plane"]["world_point"])
    plane_n = np.array(scene["safety_plane"]["world_normal"])
    world = np.array([t["world"] for t in scene["targets"]])
    for t in scene["targets"]:
        w, u = np.array(t["world"]), np.array(t["unity"])
        assert np.linalg.norm(w - base) <= 0.85  # within the UR5's reach
        assert np.linalg.norm(w - centre) == pytest.approx(scene["rings_m"][t["ring"]], abs=1e-5)
        assert (w - plane_p) @ plane_n > scene["ball_radius_m"]  # wholly on the robot's side
        assert np.allclose(u, [-w[1], w[2], w[0]], atol=1e-6)
    gaps = np.linalg.norm(world[:, None] - world[None], axis=2) + np.eye(16)
    assert gaps.min() > 2 * scene["ball_radius_m"]
    assert sorted(t["ring"] for t in scene["targets"]).count("far") == 6
    lengths = {t["name"]: t["length"] for t in scene["trajectories"]}
    assert len(lengths) == 14
    for name, length in lengths.items():
        a, b = name.split("-")
        d = float(np.linalg.norm(world[int(a[1:]) - 1] - world[int(b[1:]) - 1]))
        assert {"short": d < 0.3, "medium": 0.35 < d < 0.5, "long": d > 0.6}[length], (name, d)


def test_same_seed_same_bytes_other_seed_other_participants(small: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    simulate_haptic(again, scale="small", seed=0, jobs=1)
    files = sorted(p.relative_to(small) for p in small.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    for rel in files:
        assert (small / rel).read_bytes() == (again / rel).read_bytes(), rel
    other = tmp_path / "other"
    simulate_haptic(other, scale="small", seed=1, jobs=1)
    assert _log_path(small).read_bytes() != _log_path(other).read_bytes()
    p0 = json.loads((small / "truth" / "study.json").read_text())["participants"][0]
    p1 = json.loads((other / "truth" / "study.json").read_text())["participants"][0]
    assert p0["gaze_lead_s"] != p1["gaze_lead_s"]
    assert p0["reach_time_factor"] != p1["reach_time_factor"]


def test_paper_scale_has_39_trajectories_over_3_participants(paper: Path) -> None:
    counts = {}
    for pid in ("p1", "p2", "p3"):
        truth = _table(paper / "truth" / f"haptic_{pid}" / "trials.parquet")
        counts[pid] = len(truth["trial"])
        assert len(set(truth["trajectory"])) == counts[pid]
        assert "P1-P16" in truth["trajectory"]
    assert sorted(counts.values()) == [11, 14, 14]
    assert sum(counts.values()) == 39


def test_study_file_reads_back(paper: Path) -> None:
    sf = pytest.importorskip("gazelog.studyfile")
    if not hasattr(sf, "read_study_file"):
        pytest.skip("gazelog.studyfile is still a placeholder")
    study = sf.read_study_file(paper / "study.toml")
    assert study.study.kind == sf.StudyKind.HAPTIC
    assert study.study.time_zone == "Europe/Paris"
    assert study.study.scene == "scene/targets.json"
    assert study.study.truth == "truth"
    assert study.study.generator is not None
    assert study.study.generator.scale == "paper"
    assert sum(len(s.trials) for s in study.sessions) == 39
    for s in study.sessions:
        (src,) = s.sources
        assert src.kind == sf.SourceKind.VR
        assert src.participant == s.participants[0]
        assert {b.role for b in src.rigid_bodies} == {sf.BodyRole.HEAD, sf.BodyRole.HAND}
        truth = _table(paper / "truth" / s.id / "trials.parquet")
        _, cols = _read_log(paper / src.path)
        events = [e for e in cols["trial_event"] if e]
        for k, trial in enumerate(sorted(s.trials, key=lambda t: t.index)):
            assert trial.action == sf.Action.REACH
            assert (trial.start_target, trial.target) == (truth["start_target"][k], truth["target"][k])
            assert events[2 * k : 2 * k + 2] == [trial.start_label, trial.stop_label]


def test_refuses_non_empty_output_and_bad_arguments(tmp_path: Path) -> None:
    out = tmp_path / "raw"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(UsageError):
        simulate_haptic(out)
    assert (out / "keep.txt").exists()
    with pytest.raises(UsageError):
        simulate_haptic(tmp_path / "a", scale="huge")
    with pytest.raises(UsageError):
        simulate_haptic(tmp_path / "b", seed=-1)
    assert not (tmp_path / "a").exists()
    assert not (tmp_path / "b").exists()


def test_writer_formats_like_csharp(tmp_path: Path) -> None:
    n = 3
    cols: dict[str, Any] = {c: np.zeros(n) for c in V.COLUMNS}
    cols["trial_event"] = np.array(["", "T01_start", ""], dtype=object)
    cols["gaze_direct_L.x"] = np.array([0.12350463, -0.0, 1.0])
    cols["helmet_rot_y"] = np.array([356.66991, 0.0, -0.00001])
    cols["distance_valid_C"] = np.array([False, True, False])
    cols["time_stamp(ms)"] = np.array([-1512415845, 0, 7])
    path = tmp_path / "log.csv"
    assert V.write_vr_log(path, cols) == n
    header, got = _read_log(path)
    assert header == list(V.COLUMNS)
    assert got["gaze_direct_L.x"] == ["0.1235046", "0", "1"]
    assert got["helmet_rot_y"] == ["356.6699", "0.0000", "0.0000"]
    assert got["distance_valid_C"] == ["False", "True", "False"]
    assert got["time_stamp(ms)"] == ["-1512415845", "0", "7"]
    assert got["trial_event"] == ["", "T01_start", ""]
    with pytest.raises(Exception, match="missing"):
        V.write_vr_log(path, {c: cols[c] for c in V.COLUMNS[:-1]})
    assert io.BytesIO(path.read_bytes()).read().count(b"\r\n") == n + 1


def test_session_spec_is_picklable() -> None:
    import pickle

    spec = SessionSpec("haptic_p1", 0, ("P1-P16",), 1_600_000_000 * 10**9, 0, "/tmp/x")
    assert pickle.loads(pickle.dumps(spec)) == spec

"""The VR-log converter: the two real headset logs, the haptic simulator's log against its truth, bad input."""

from __future__ import annotations

import json
import math
from datetime import datetime, timedelta
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np
import numpy.typing as npt
import pyarrow.parquet as pq
import pytest

from gazelog.clock import ClockModel
from gazelog.converters.source import DeviceStream, SourceRecording
from gazelog.converters.vr import (
    DOTNET_UNIX_EPOCH_TICKS,
    local_to_utc_ns,
    read_vr_log,
    unity_euler_to_quat,
    unwrap_int32_ms,
)
from gazelog.errors import MissingFileError, SourceFormatError, UnsupportedFormatError, UsageError
from gazelog.formats.inputs import prepare_stream
from gazelog.formats.kinds import StreamKind
from gazelog.frames import UNITY_LEFT_HANDED, rotation_angle_deg, slerp
from gazelog.simulate import vr_log as V
from gazelog.timebase import NS_PER_S

VIVE = "vr_unity/eyedentify3d_htc_vive_pro_eye_sranipal_TESTNA01_2D_Fist3.csv"
PICO = "vr_unity/eyedentify3d_pico_neo3_pro_unity_boxing_VR.tsv"
SIM_LOG = "sessions/haptic_p1/vr/p1_vive_pro_eye.csv"
FloatArray = npt.NDArray[np.float64]


def _xyz(s: DeviceStream, fmt: str, axes: str = "xyz") -> FloatArray:
    return np.column_stack([np.asarray(s.columns[fmt.format(a)], dtype=np.float64) for a in axes])


def _writable(rec: SourceRecording) -> None:
    """Every stream passes the writer's checks (kind rules, unit quaternions and directions, rates)."""
    for s in rec.streams:
        prepare_stream(
            s.kind, s.stream_id, s.t_device_ns, s.columns, t_device_ns=s.t_device_ns, device=s.device,
            clock=s.clock, frame_id=s.frame_id, participant=s.participant, rate_hz=s.rate_hz,
            child_frame_id=s.child_frame_id, metadata=s.metadata,
        )  # fmt: skip


def _axis_quat(axis: int, deg: float) -> tuple[float, float, float, float]:
    half = math.radians(deg) / 2
    v = [0.0, 0.0, 0.0]
    v[axis] = math.sin(half)
    return v[0], v[1], v[2], math.cos(half)


def _qmul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _hand_worked(rx: float, ry: float, rz: float) -> tuple[float, float, float, float]:
    """Unity Euler → canonical quaternion, by hand.

    Unity applies z about Z, then x about X, then y about Y (fixed axes): R = Ry Rx Rz. The mirror
    C (canonical X = Unity Z, Y = -Unity X, Z = Unity Y; det -1) turns a rotation by θ about the
    Unity axis u into one by θ about det(C)·C u: Unity Y → -Z, Unity X → +Y, Unity Z → -X.
    """
    return _qmul(_qmul(_axis_quat(2, -ry), _axis_quat(1, rx)), _axis_quat(0, -rz))


# --- frames and clocks, on their own ------------------------------------------------------


@pytest.mark.parametrize(
    ("euler", "expected"),
    [
        ((0.0, 90.0, 0.0), (0.0, 0.0, -math.sqrt(0.5), math.sqrt(0.5))),  # turn right = -90° about up
        ((90.0, 0.0, 0.0), (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))),  # nose down = +90° about left
        ((0.0, 0.0, 90.0), (-math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))),  # Unity roll = -90° about forward
    ],
)
def test_unity_single_axis_rotations(euler: tuple[float, float, float], expected: tuple[float, ...]) -> None:
    q = UNITY_LEFT_HANDED.quaternions(unity_euler_to_quat(euler))[0]
    assert q == pytest.approx(expected, abs=1e-12)


def test_unity_euler_order_is_z_then_x_then_y() -> None:
    q_unity = unity_euler_to_quat((30.0, 50.0, 70.0))[0]
    by_hand = _qmul(_qmul(_axis_quat(1, 50.0), _axis_quat(0, 30.0)), _axis_quat(2, 70.0))  # Ry Rx Rz in Unity axes
    assert q_unity == pytest.approx(by_hand, abs=1e-12)


def test_int32_counter_unwrapped() -> None:
    ms = np.array([-1512415845, -1512415837, 2**31 - 3, -(2**31) + 5], dtype=np.int64)
    assert unwrap_int32_ms(ms).tolist() == [2782551451, 2782551459, 2**31 - 3, 2**31 + 5]


def test_local_time_to_utc_across_a_dst_change() -> None:
    zone = ZoneInfo("Europe/Paris")
    # 2021-10-31 01:30 local (CEST, +2 h) and 04:00 local (CET, +1 h), read as if UTC.
    epoch = datetime(1970, 1, 1)
    wall = [datetime(2021, 10, 31, 1, 30), datetime(2021, 10, 31, 4, 0)]
    local_ns = np.array([(w - epoch) // timedelta(microseconds=1) * 1000 for w in wall], dtype=np.int64)
    utc = local_to_utc_ns(local_ns, zone)
    assert (local_ns - utc).tolist() == [2 * 3600 * NS_PER_S, 3600 * NS_PER_S]


# --- the real HTC Vive Pro Eye (SRanipal) log --------------------------------------------------


def test_vive_sample(samples: Path) -> None:
    rec = read_vr_log(samples / VIVE, participant="p1", time_zone="America/Toronto")
    assert rec.kind == "vr"
    assert [c.clock_id for c in rec.clocks] == ["p1/vive"]
    head = rec.stream("p1/head")
    assert head.count == 300
    assert head.kind is StreamKind.POSE
    assert head.frame_id == "world"
    assert head.clock == "p1/vive"
    # 638342794000115346 ticks = 2023-10-30 16:16:40.0115346 local; Toronto was on EDT (UTC-4).
    local0 = (638342794000115346 - DOTNET_UNIX_EPOCH_TICKS) * 100
    assert local0 == 1698682600011534600
    assert head.t_device_ns[0] == local0 + 4 * 3600 * NS_PER_S
    assert rec.anchors[0].device_ns == rec.anchors[0].unix_ns == head.t_device_ns[0]
    assert rec.anchors[0].uncertainty_ns == NS_PER_S
    assert rec.anchors[-1].device_ns == head.t_device_ns[-1]
    # Unity (0.9747, 1.1780, 0.5525) → canonical (z, -x, y).
    assert _xyz(head, "{}_m")[0] == pytest.approx([0.5525, -0.9747, 1.1780])
    q = _xyz(head, "q{}", "xyzw")[0]
    assert rotation_angle_deg(q, _hand_worked(4.7372, 356.6699, 3.5376))[()] < 1e-9
    # SRanipal's time_stamp(ms) of the first row is -1512415845: an int32 that wrapped once.
    assert rec.metadata["sranipal_first_time_stamp_ms"] == -1512415845 + 2**32
    assert rec.metadata["sranipal_frames_dropped"] == 0
    assert rec.metadata["sranipal_first_frame"] == 88129
    assert abs(rec.metadata["pc_vs_sranipal_drift_ppm"]) < 1000
    pupil0, pupil1 = rec.stream("p1/pupil0"), rec.stream("p1/pupil1")
    assert pupil0.columns["eye_id"][0] == 0
    assert pupil1.columns["eye_id"][0] == 1
    assert pupil0.columns["diameter_3d_mm"][0] == pytest.approx(3.765228)  # the right eye
    assert pupil1.columns["diameter_3d_mm"][0] == pytest.approx(3.564835)
    assert pupil0.columns["confidence"][0] == pytest.approx(0.9409313)  # openness_R
    assert pupil0.columns["norm_y"][0] == pytest.approx(1 - 0.6328934)
    assert np.isnan(pupil0.columns["diameter_px"]).all()
    gaze = rec.stream("p1/gaze_ray")
    assert gaze.count == 300
    assert gaze.columns["confidence"][0] == 1.0
    # Both eyes look 7° left (SRanipal +x) and 7° down in the headset, which is pitched 4.7° down
    # and turned 3.3° left: the ray points forward, left and down in the world.
    d = _xyz(gaze, "direction_{}")[0]
    assert d[0] > 0.95
    assert d[1] > 0.1
    assert d[2] < -0.15
    o = _xyz(gaze, "origin_{}_m")[0]
    assert np.linalg.norm(o - _xyz(head, "{}_m")[0]) < 0.06
    assert rec.stream("p1/blinks").count == 0
    assert not rec.warnings
    _writable(rec)


def test_vive_without_time_zone_reads_utc_and_warns(samples: Path) -> None:
    rec = read_vr_log(samples / VIVE, participant="p1")
    assert rec.stream("p1/head").t_device_ns[0] == 1698682600011534600
    assert any("no time zone" in w for w in rec.warnings)


# --- the real Pico Neo 3 Pro Eye log ------------------------------------------------------------


def test_pico_sample(samples: Path) -> None:
    rec = read_vr_log(samples / PICO, participant="se05")
    assert [c.clock_id for c in rec.clocks] == ["se05/unity"]
    assert rec.anchors == ()
    assert any("no anchor" in w for w in rec.warnings)
    assert any("Controller Right never moves" in w for w in rec.warnings)
    ids = {s.stream_id for s in rec.streams}
    assert ids == {
        "se05/head", "se05/left_hand", "se05/gaze_ray", "se05/pupil0", "se05/pupil1", "se05/blinks",
        "se05/looked_object",
    }  # fmt: skip
    head = rec.stream("se05/head")
    assert head.count == 300
    assert head.rate_hz == 90.0
    assert head.t_device_ns[:2].tolist() == [11_111_110, 22_222_220]
    assert _xyz(head, "{}_m")[0] == pytest.approx([-0.366, -0.0067, 1.6033])
    q = _xyz(head, "q{}", "xyzw")[0]
    assert q == pytest.approx([-0.0701007228669808, 0.1725617070478215, 0.0068639005051528, 0.9824770902082776])
    assert q == pytest.approx(_hand_worked(19.8792, 0.6523, 8.2767), abs=1e-12)
    hand = rec.stream("se05/left_hand")
    assert rotation_angle_deg(_xyz(hand, "q{}", "xyzw")[0], _hand_worked(32.3262, 72.3609, 15.2148))[()] < 1e-9
    # Rows 36-41 (0-based) have both eyes blinking and a zero gaze vector.
    gaze = rec.stream("se05/gaze_ray")
    assert gaze.count == 294
    assert gaze.columns["confidence"].min() == 0.5  # one eye still blinking
    blinks = rec.stream("se05/blinks")
    assert blinks.count == 1
    assert blinks.t_device_ns[0] == head.t_device_ns[36]
    assert blinks.columns["duration_ns"][0] == head.t_device_ns[44] - head.t_device_ns[36]
    assert blinks.columns["confidence"][0] == pytest.approx(6 / 8)
    looked = rec.stream("se05/looked_object")
    assert looked.columns["label"][:2] == ["poitrine", "gant_droit"]
    assert set(looked.columns["label"]) == {"tete", "poitrine", "gant_gauche", "gant_droit"}
    assert rec.stream("se05/pupil1").columns["confidence"][36] == 0.0
    assert rec.metadata["user_name"] == "SE05"
    _writable(rec)


# --- gazelog's simulated haptic log against its truth ---------------------------------------------


def test_simulated_log_round_trips(sim_haptic: Path) -> None:
    rec = read_vr_log(sim_haptic / SIM_LOG, participant="p1", time_zone="Europe/Paris")
    truth = sim_haptic / "truth" / "haptic_p1"
    frames = pq.read_table(truth / "frames.parquet").to_pandas()
    motion = pq.read_table(truth / "motion.parquet").to_pandas()
    clocks = json.loads((truth / "clocks.json").read_text())
    head = rec.stream("p1/head")
    t = head.t_device_ns
    assert head.count == len(frames)
    assert head.rate_hz == 90.0
    # Device time is the PC's reading as UTC ns, at the log's 100 ns resolution ...
    assert np.array_equal(t, frames["pc_ns"].to_numpy() // 100 * 100)
    # ... which the true clock model maps to the data's instant plus the 0.3-4 ms logging latency.
    lag = ClockModel.from_json(clocks["clocks"]["p1/vive"]).to_sync(t) - frames["t_ns"].to_numpy()
    assert lag.min() >= 290_000
    assert lag.max() <= 4_010_000
    # Back through the simulator's own inverse, the poses give the printed values again.
    log = np.genfromtxt(sim_haptic / SIM_LOG, delimiter=";", names=True, dtype=None, encoding="ascii")
    for sid, body in (("p1/head", "helmet"), ("p1/right_hand", "tracker")):
        s = rec.stream(sid)
        pu, eu = V.canonical_to_unity_pose(_xyz(s, "{}_m"), _xyz(s, "q{}", "xyzw"))
        assert np.abs(pu - np.column_stack([log[f"{body}_pos_{a}"] for a in "xyz"])).max() < 1e-12
        printed = np.column_stack([log[f"{body}_rot_{a}"] for a in "xyz"])
        assert np.abs((eu - printed + 180.0) % 360.0 - 180.0).max() < 1e-6
    # Against the true motion: within the simulated tracking noise (0.2 mm / 0.03°).
    t_true, t_m = frames["t_ns"].to_numpy(), motion["t_ns"].to_numpy()
    x, xs = (t_true - t_m[0]).astype(float), (t_m - t_m[0]).astype(float)
    p_true = np.column_stack([np.interp(x, xs, motion[f"head_{a}_m"]) for a in "xyz"])
    q_true = slerp(t_m, motion[[f"head_q_{a}" for a in "xyzw"]].to_numpy(), t_true)
    err_mm = np.linalg.norm(_xyz(head, "{}_m") - p_true, axis=1) * 1000
    err_deg = rotation_angle_deg(_xyz(head, "q{}", "xyzw"), q_true)
    assert np.median(err_mm) < 0.5
    assert err_mm.max() < 1.5
    assert np.median(err_deg) < 0.08
    assert err_deg.max() < 0.3
    _writable(rec)


def test_simulated_gaze_blinks_and_events(sim_haptic: Path) -> None:
    rec = read_vr_log(sim_haptic / SIM_LOG, participant="p1", time_zone="Europe/Paris")
    truth = sim_haptic / "truth" / "haptic_p1"
    frames = pq.read_table(truth / "frames.parquet").to_pandas()
    motion = pq.read_table(truth / "motion.parquet").to_pandas()
    t_dev, t_true, t_m = rec.stream("p1/head").t_device_ns, frames["t_ns"].to_numpy(), motion["t_ns"].to_numpy()
    gaze = rec.stream("p1/gaze_ray")
    at = np.searchsorted(t_dev, gaze.t_device_ns)
    x, xs = (t_true[at] - t_m[0]).astype(float), (t_m - t_m[0]).astype(float)
    d_true = np.column_stack([np.interp(x, xs, motion[f"gaze_dir_{a}"]) for a in "xyz"])
    d_true /= np.linalg.norm(d_true, axis=1, keepdims=True)
    eyes = np.column_stack([np.interp(x, xs, motion[f"eyes_{a}_m"]) for a in "xyz"])
    angle = np.degrees(np.arccos(np.clip(np.sum(_xyz(gaze, "direction_{}") * d_true, axis=1), -1, 1)))
    # Calibration bias (0.6° sd) plus 0.15-0.4° noise; a wrong handedness would be off by far more.
    assert np.median(angle) < 1.0
    assert angle.max() < 3.0
    assert np.linalg.norm(_xyz(gaze, "origin_{}_m") - eyes, axis=1).max() < 0.006  # fit error up to 4 mm
    assert 0 < len(frames) - gaze.count < 0.1 * len(frames)  # blinks drop the gaze
    # Every detected blink starts inside a true blink, and there are as many as in the truth.
    blink = motion["blink"].to_numpy().astype(bool)
    true_starts = np.flatnonzero(np.diff(np.r_[0, blink.astype(np.int8)]) == 1)
    blinks = rec.stream("p1/blinks")
    assert blinks.count == len(true_starts) > 0
    starts_true = t_true[np.searchsorted(t_dev, blinks.t_device_ns)]
    assert blink[np.searchsorted(t_m, starts_true) - 1].all()
    assert ((blinks.columns["duration_ns"] > 0) & (blinks.columns["duration_ns"] < 300_000_000)).all()
    events = rec.stream("p1/events")
    trials = pq.read_table(truth / "trials.parquet").to_pandas()
    expected = [lab for a, b in zip(trials["start_label"], trials["stop_label"], strict=True) for lab in (a, b)]
    assert sorted(events.columns["label"]) == sorted(expected)
    first = events.columns["label"].index("T01_start")
    assert json.loads(events.columns["payload_json"][first]) == {"trial": 1}
    start_true = t_true[np.searchsorted(t_dev, events.t_device_ns[first])]
    assert abs(int(start_true) - int(trials.loc[trials["trial"] == 1, "start_ns"].iloc[0])) < 12_000_000
    # The SRanipal-vs-PC drift from the line fit matches the two true clocks' rates.
    clocks = json.loads((truth / "clocks.json").read_text())
    m_pc, m_sr = (clocks["clocks"][c]["segments"][0]["drift_ppm"] * 1e-6 for c in ("p1/vive", "p1/vive/sranipal"))
    true_ppm = ((1 + m_sr) / (1 + m_pc) - 1) * 1e6
    assert rec.metadata["pc_vs_sranipal_drift_ppm"] == pytest.approx(true_ppm, abs=8.0)
    assert (
        rec.metadata["sranipal_first_time_stamp_ms"] == clocks["anchors"]["p1/vive/sranipal"]["uptime_ms_at_first_row"]
    )


# --- bad input ------------------------------------------------------------------------------


def _edited(samples: Path, tmp_path: Path, edit: dict[int, str | None], name: str = VIVE) -> Path:
    """The sample with lines (0 = header) replaced or (None) deleted; CRLF kept."""
    lines = (samples / name).read_bytes().decode().split("\r\n")
    for k, text in edit.items():
        lines[k] = text if text is not None else "\x00"
    out = tmp_path / Path(name).name
    out.write_bytes("\r\n".join(x for x in lines if x != "\x00").encode())
    return out


def _cells(samples: Path, k: int) -> list[str]:
    return (samples / VIVE).read_bytes().decode().split("\r\n")[k].split(";")


def test_wrong_delimiter_in_header(samples: Path, tmp_path: Path) -> None:
    p = _edited(samples, tmp_path, {0: ",".join(_cells(samples, 0))})
    with pytest.raises(SourceFormatError, match="line 1") as err:
        read_vr_log(p, participant="p1")
    assert err.value.path == p
    assert "','-separated" in str(err.value)


def test_wrong_delimiter_in_a_row(samples: Path, tmp_path: Path) -> None:
    p = _edited(samples, tmp_path, {5: ",".join(_cells(samples, 5))})
    with pytest.raises(SourceFormatError, match=r"line 6: found 1 ';'-separated fields \(the line looks ','"):
        read_vr_log(p, participant="p1")


def test_non_numeric_cell(samples: Path, tmp_path: Path) -> None:
    cells = _cells(samples, 10)
    cells[6] = "0,8949"  # openness_L with a decimal comma
    p = _edited(samples, tmp_path, {10: ";".join(cells)})
    with pytest.raises(SourceFormatError) as err:
        read_vr_log(p, participant="p1")
    assert err.value.location == "line 11, column 'openness_L'"
    assert err.value.found == "'0,8949'"


def test_truncated_last_line(samples: Path, tmp_path: Path) -> None:
    text = (samples / VIVE).read_bytes()
    p = tmp_path / "cut.csv"
    p.write_bytes(text[: len(text) - 200])
    with pytest.raises(SourceFormatError, match=r"line 301: found .* fields"):
        read_vr_log(p, participant="p1")
    rec = read_vr_log(p, participant="p1", lenient=True)
    assert rec.skipped == 1
    assert rec.stream("p1/head").count == 299
    assert rec.problems[0].startswith(f"{p.name}: line 301")


def test_duplicated_and_backwards_times(samples: Path, tmp_path: Path) -> None:
    dup, back = _cells(samples, 20), _cells(samples, 40)
    dup[0] = _cells(samples, 19)[0]
    back[0] = str(int(_cells(samples, 38)[0]) - 1)
    p = _edited(samples, tmp_path, {20: ";".join(dup), 40: ";".join(back)})
    with pytest.raises(SourceFormatError, match=r"line 21, column 'time.100ns.'.*duplicate of line 20"):
        read_vr_log(p, participant="p1")
    rec = read_vr_log(p, participant="p1", lenient=True)
    assert rec.skipped == 2
    assert rec.stream("p1/head").count == 298
    assert "earlier than line 40" in rec.problems[1]
    assert np.all(np.diff(rec.stream("p1/head").t_device_ns) > 0)


def test_lenient_skips_bad_cells_from_every_stream(samples: Path, tmp_path: Path) -> None:
    cells = _cells(samples, 3)
    cells[-1] = "abc"
    p = _edited(samples, tmp_path, {3: ";".join(cells), 7: "638342794000"})
    rec = read_vr_log(p, participant="p1", lenient=True)
    assert rec.skipped == 2
    assert all(s.count == 298 for s in rec.streams if s.kind is not StreamKind.BLINK)
    assert rec.problems[0].endswith("line 4, column 'helmet_rot_z': found 'abc', expected a number")


def test_unknown_layout_and_missing_columns(samples: Path, tmp_path: Path) -> None:
    p = tmp_path / "other.csv"
    p.write_text("Frame;CaptureTime;HMDPosition\n1;2;3\n")
    with pytest.raises(UnsupportedFormatError, match="Pico Neo 3"):
        read_vr_log(p, participant="p1")
    header = [c for c in _cells(samples, 0) if c != "helmet_rot_y"]
    with pytest.raises(SourceFormatError, match="helmet_rot_y"):
        read_vr_log(_edited(samples, tmp_path, {0: ";".join(header)}), participant="p1")
    with pytest.raises(MissingFileError):
        read_vr_log(tmp_path / "absent.csv", participant="p1")
    with pytest.raises(UsageError, match="time zone"):
        read_vr_log(samples / VIVE, participant="p1", time_zone="Mars/Olympus")
    with pytest.raises(UsageError, match="participant"):
        read_vr_log(samples / VIVE, participant="P 1")

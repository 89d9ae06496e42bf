"""The signal side of clock synchronisation: video reading, rotation rates, lags, lines, alignment.

Synthetic cases have exact answers: a constant-rate rotation, a line with outliers, a signal
shifted by a fraction of a grid step, and videos rendered here of a textured panorama seen by
a camera (with lens distortion) that only rotates. The simulated handover session checks the
whole alignment against the simulator's true clocks and camera mounts.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import msgpack
import numpy as np
import numpy.typing as npt
import pytest
from scipy.spatial.transform import Rotation

from gazelog.clock import ClockModel
from gazelog.converters.video import gray_frames, jpeg_frames, video_codec
from gazelog.errors import MissingFileError, SourceFormatError, SyncError, UsageError
from gazelog.formats.mcap_io import CameraIntrinsics
from gazelog.sync.align import align_camera_to_head
from gazelog.sync.camera_motion import FlowPoints, camera_angular_velocity, refine_mount
from gazelog.sync.motion import body_angular_velocity
from gazelog.sync.xcorr import estimate_lag, huber_line

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


# --- synthetic videos -------------------------------------------------------------------------


def _texture(rng: np.random.Generator, h: int, w: int) -> npt.NDArray[np.uint8]:
    """A random panorama with blobs and corners at several scales (good for corner tracking)."""
    img = np.zeros((h, w), dtype=np.float64)
    for cell, amp in ((64, 0.5), (16, 0.35), (5, 0.15)):
        small = rng.uniform(0.0, 1.0, (h // cell + 2, w // cell + 2))
        img += amp * cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC if cell > 5 else cv2.INTER_NEAREST)
    img = (img - img.min()) / np.ptp(img)
    return np.asarray(np.clip(img * 255, 0, 255), dtype=np.uint8)


def _intrinsics(w: int, h: int, f: float, dist: tuple[float, ...]) -> CameraIntrinsics:
    return CameraIntrinsics(w, h, ((f, 0.0, (w - 1) / 2 + 1.3), (0.0, f, (h - 1) / 2 - 0.7), (0.0, 0.0, 1.0)), dist)


def _render(path: Path, intr: CameraIntrinsics, cam_q: F64, seed: int, fps: float = 30.0) -> None:
    """An MJPEG video of a far panorama seen by a camera with orientations ``cam_q`` (camera to world)."""
    rng = np.random.default_rng(seed)
    tex_h, tex_w, f_ref = 2000, 2600, 300.0
    tex = cv2.cvtColor(_texture(rng, tex_h, tex_w), cv2.COLOR_GRAY2BGR)
    k = np.asarray(intr.camera_matrix)
    gx, gy = np.meshgrid(np.arange(intr.width_px, dtype=np.float64), np.arange(intr.height_px, dtype=np.float64))
    und = cv2.undistortPoints(
        np.stack([gx.ravel(), gy.ravel()], 1).reshape(-1, 1, 2),
        k,
        np.asarray(intr.distortion),
        None,
        None,
        None,
        (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12),
    ).reshape(-1, 2)
    rays = np.column_stack([und, np.ones(len(und))])
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), fps, (intr.width_px, intr.height_px))
    assert writer.isOpened()
    try:
        for q in cam_q:
            d = np.einsum("nj,ij->ni", rays, Rotation.from_quat(q).as_matrix())  # no BLAS threads: steady timing
            mx = (f_ref * d[:, 0] / d[:, 2] + tex_w / 2).reshape(gx.shape).astype(np.float32)
            my = (f_ref * d[:, 1] / d[:, 2] + tex_h / 2).reshape(gx.shape).astype(np.float32)
            writer.write(cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT))
    finally:
        writer.release()


def _rotation_path(t_s: F64, seed: int, scale: float = 1.0) -> F64:
    """Smooth orientations that never repeat: per axis, sines of random frequencies and phases."""
    rng = np.random.default_rng(seed)
    rv = np.zeros((len(t_s), 3))
    for axis, amp in zip(range(3), (0.22, 0.28, 0.08), strict=True):
        for freq in rng.uniform(0.1, 1.8, 6):
            rv[:, axis] += scale * amp / freq**0.5 * np.sin(2 * np.pi * freq * t_s + rng.uniform(0, 2 * np.pi)) / 4
    out: F64 = Rotation.from_rotvec(rv).as_quat()
    return out


@pytest.fixture(scope="module")
def rotating_video(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, CameraIntrinsics, I64, F64]:
    """60 frames of a 640x480 camera with Pupil-like distortion turning at up to ~1 rad/s."""
    rng = np.random.default_rng(3)
    t_ns = (np.arange(60) * (1e9 / 30) + rng.normal(0, 1.5e6, 60)).round().astype(np.int64) + 5_000_000_000
    q = _rotation_path((t_ns - t_ns[0]) / 1e9, seed=4, scale=2.0)
    intr = _intrinsics(640, 480, 410.0, (-0.29, 0.092, 0.0004, -0.0003, -0.012))
    path = tmp_path_factory.mktemp("video") / "world.mp4"
    _render(path, intr, q, seed=5)
    return path, intr, t_ns, q


# --- motion -----------------------------------------------------------------------------------


def test_body_angular_velocity_of_a_constant_rate_rotation() -> None:
    omega = np.array([0.4, -1.1, 0.25])  # rad/s, body frame
    r0 = Rotation.from_euler("zyx", [40, -20, 75], degrees=True)
    t = np.arange(0, 200) * 8_333_333 + 10**15
    t = np.delete(t, np.arange(50, 60))  # an occlusion of 10 samples
    q = (r0 * Rotation.from_rotvec(np.outer((t - t[0]) / 1e9, omega))).as_quat()
    q[120] = np.nan  # a lost frame kept as a NaN row
    q[::7] *= -1  # the sign of a quaternion must not matter
    t_mid, w = body_angular_velocity(t, q, max_gap_ns=20_000_000)
    assert len(t_mid) == len(t) - 1 - 1 - 2  # the gap pair and both pairs touching the NaN row
    np.testing.assert_allclose(w, np.broadcast_to(omega, w.shape), atol=1e-6)
    assert t_mid[0] == t[0] + (t[1] - t[0]) // 2
    assert not np.isin(t[49] + (t[50] - t[49]) // 2, t_mid)


# --- robust line and lag ----------------------------------------------------------------------


def test_huber_line_ignores_outliers() -> None:
    rng = np.random.default_rng(0)
    x = np.linspace(-30, 30, 40)
    y = 12.5 + 0.08 * x + rng.normal(0, 0.3, len(x))
    bad = np.array([3, 11, 12, 25, 31, 38])
    y[bad] += np.array([40.0, -55.0, 25.0, 90.0, -30.0, 60.0])
    fit = huber_line(x, y, delta=1.0)
    assert fit.intercept == pytest.approx(12.5, abs=0.2)
    assert fit.slope == pytest.approx(0.08, abs=0.01)
    assert not fit.inliers[bad].any()
    assert fit.inliers.sum() >= len(x) - len(bad) - 2
    assert 0.15 < fit.residual_rms < 0.5
    ls_slope = np.polyfit(x, y, 1)[0]
    assert abs(ls_slope - 0.08) > 0.1  # least squares would be dragged away


def _smooth_signal(rng: np.random.Generator, t_s: F64, k: int = 1) -> F64:
    out = np.zeros((len(t_s), k))
    for c in range(k):
        for f in rng.uniform(0.1, 3.0, 8):
            out[:, c] += np.sin(2 * np.pi * f * t_s + rng.uniform(0, 2 * np.pi)) / f
    return out[:, 0] if k == 1 else out


@pytest.mark.parametrize(("lag_ns", "k"), [(2_345_678, 1), (-61_000_000, 1), (1_700_000, 3), (3_141_592_653, 1)])
def test_estimate_lag_finds_a_sub_sample_shift(lag_ns: int, k: int) -> None:
    rng = np.random.default_rng(abs(lag_ns) % 1000 + k)
    ta = (np.arange(0, 90, 1 / 120) * 1e9).astype(np.int64) + 7_000_000_000_000
    tb = (np.arange(10, 70, 1 / 30) * 1e9).astype(np.int64) + 7_000_000_000_000
    tb = np.delete(tb, np.arange(600, 900))  # a 10-s gap in b
    ta = np.delete(ta, np.arange(4000, 4500))  # and a 4-s gap in a
    phase = rng.uniform(0, 100)
    sig_a = _smooth_signal(np.random.default_rng(1), (ta - lag_ns) / 1e9 + phase, k)  # a(t) = b(t - lag)
    sig_b = _smooth_signal(np.random.default_rng(1), tb / 1e9 + phase, k)
    est = estimate_lag(ta, sig_a + rng.normal(0, 0.02, np.shape(sig_a)), tb, sig_b, max_lag_ns=5_000_000_000)
    assert abs(est.lag_ns - lag_ns) < 300_000  # 0.3 ms, against a 4.2 ms grid step
    assert est.peak > 0.99
    assert est.sharpness > 0.05
    assert tb[0] < est.center_ns < tb[-1]


def test_estimate_lag_searches_around_a_centre_and_reports_no_overlap() -> None:
    ta = (np.arange(0, 60, 1 / 120) * 1e9).astype(np.int64)
    tb = (np.arange(5, 50, 1 / 30) * 1e9).astype(np.int64)
    a = _smooth_signal(np.random.default_rng(2), (ta - 2_500_000_000) / 1e9)
    b = _smooth_signal(np.random.default_rng(2), tb / 1e9)
    near = estimate_lag(ta, a, tb, b, max_lag_ns=200_000_000, center_lag_ns=2_400_000_000)
    assert abs(near.lag_ns - 2_500_000_000) < 300_000
    far = estimate_lag(ta, a, tb, b, max_lag_ns=200_000_000, center_lag_ns=0)
    assert far.sharpness == 0.0  # the best lag is at the edge of the range: no real peak
    with pytest.raises(SyncError, match="overlap"):
        estimate_lag(ta, a, tb + 3600 * 10**9, b, max_lag_ns=1_000_000_000)


# --- video reading ----------------------------------------------------------------------------


def test_jpeg_frames_pass_mjpeg_packets_through(rotating_video: tuple[Path, CameraIntrinsics, I64, F64]) -> None:
    path = rotating_video[0]
    assert video_codec(path) == "MJPG"
    packets = list(jpeg_frames(path))
    assert len(packets) == 60
    data = path.read_bytes()
    pos = 0
    for p in packets:
        assert p[:2] == b"\xff\xd8"
        at = data.find(p, pos)  # each packet is a byte-exact piece of the file, in order
        assert at >= pos
        pos = at + len(p)
    cap = cv2.VideoCapture(str(path))
    for p in packets[:5]:
        ok, frame = cap.read()
        assert ok
        mine = cv2.imdecode(np.frombuffer(p, np.uint8), cv2.IMREAD_COLOR)
        assert np.abs(mine.astype(int) - frame.astype(int)).mean() < 2.0
    cap.release()
    got = dict(gray_frames(path, [0, 7, 8, 59], reduce=2))
    assert sorted(got) == [0, 7, 8, 59]
    expect = cv2.imdecode(np.frombuffer(packets[7], np.uint8), cv2.IMREAD_REDUCED_GRAYSCALE_2)
    assert got[7].shape == (240, 320)
    np.testing.assert_array_equal(got[7], expect)


def test_other_codecs_are_decoded_and_encoded(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"XVID"), 30.0, (320, 240))
    if not writer.isOpened():
        pytest.skip("OpenCV cannot write XVID here")
    frames = [cv2.cvtColor(_texture(np.random.default_rng(i), 240, 320), cv2.COLOR_GRAY2BGR) for i in range(6)]
    for f in frames:
        writer.write(f)
    writer.release()
    assert video_codec(path).upper() in {"XVID", "FMP4", "MP4V"}
    out = list(jpeg_frames(path, quality=95))
    assert len(out) == 6
    img = cv2.imdecode(np.frombuffer(out[2], np.uint8), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (240, 320)
    gray = dict(gray_frames(path, [2, 5], reduce=4))
    assert gray[2].shape == (60, 80)
    small = cv2.resize(img, (80, 60), interpolation=cv2.INTER_AREA)
    assert np.abs(gray[2].astype(int) - small.astype(int)).mean() < 6.0
    with pytest.raises(SourceFormatError, match="frame 9"):
        list(gray_frames(path, [1, 9]))


def test_video_errors(tmp_path: Path, rotating_video: tuple[Path, CameraIntrinsics, I64, F64]) -> None:
    missing = tmp_path / "nope.mp4"
    with pytest.raises(MissingFileError):
        video_codec(missing)
    with pytest.raises(MissingFileError):
        list(jpeg_frames(missing))
    with pytest.raises(MissingFileError):
        list(gray_frames(missing, [0]))
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(np.random.default_rng(0).integers(0, 256, 50_000, dtype=np.uint8).tobytes())
    with pytest.raises(SourceFormatError):
        video_codec(junk)
    with pytest.raises(SourceFormatError):
        list(gray_frames(junk, [0]))
    # Frame 4 of a good file with its JPEG header overwritten, frame 6 with its body scrambled.
    src = rotating_video[0]
    packets = list(jpeg_frames(src))
    data = bytearray(src.read_bytes())
    at4 = data.find(packets[4])
    data[at4 : at4 + 4] = b"\x00\x00\x00\x00"
    at6 = data.find(packets[6])
    data[at6 + 2 : at6 + 400] = bytes(398)
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(bytes(data))
    with pytest.raises(SourceFormatError) as err4:
        list(jpeg_frames(bad))
    assert err4.value.location == "frame 4"
    assert dict(gray_frames(bad, [3, 5])).keys() == {3, 5}  # frames around the bad one still decode
    with pytest.raises(SourceFormatError) as err6:
        list(gray_frames(bad, [5, 6]))
    assert err6.value.location == "frame 6"
    with pytest.raises(SourceFormatError, match="frame 60"):
        list(gray_frames(src, [58, 60]))
    with pytest.raises(UsageError):
        list(gray_frames(src, [5, 3]))


# --- camera angular velocity ------------------------------------------------------------------


def test_camera_angular_velocity_of_a_rendered_rotation(
    rotating_video: tuple[Path, CameraIntrinsics, I64, F64],
) -> None:
    path, intr, t_ns, q = rotating_video
    t_true, w_true = body_angular_velocity(t_ns, q, max_gap_ns=10**9)
    motion = camera_angular_velocity(path, t_ns, np.arange(len(t_ns)), intr)
    assert len(motion.t_device_ns) >= 57
    match = np.searchsorted(t_true, motion.t_device_ns)
    np.testing.assert_array_equal(t_true[match], motion.t_device_ns)
    err = np.linalg.norm(motion.omega_rad_s - w_true[match], axis=1)
    speed = np.linalg.norm(w_true[match], axis=1)
    assert speed.max() > 0.8
    assert np.median(err) < 0.01
    assert np.all(err < 0.03 + 0.03 * speed)
    assert np.median(motion.n_tracked) > 40
    # Frames limited to two stretches: only pairs inside them.
    part = camera_angular_velocity(path, t_ns, np.arange(len(t_ns)), intr, frames=[*range(5, 11), *range(30, 34)])
    expect = [t_ns[i] + (t_ns[i + 1] - t_ns[i]) // 2 for i in (*range(5, 10), *range(30, 33))]
    np.testing.assert_array_equal(part.t_device_ns, expect)
    np.testing.assert_allclose(part.omega_rad_s, motion.omega_rad_s[np.isin(motion.t_device_ns, expect)], atol=0.02)


# --- mount refinement on feature tracks -------------------------------------------------------

TRACK_MOUNT = Rotation.from_euler("xyz", [-100.0, 5.0, -88.0], degrees=True).as_matrix()
TRACK_OFFSET_M = np.array([0.025, -0.035, 0.035])


def _static_scene_tracks(
    seed: int, pairs: int = 40, points: int = 30, focal: float = 205.0
) -> tuple[FlowPoints, F64, F64, F64]:
    """Frame pairs of a head turning 2-15° and moving a few millimetres, with static points 0.4-3 m away.

    Returns the tracks (bearings with 0.3 px of noise) and the head's rotations at both ends
    and shift (head frame ``a``), as :func:`refine_mount` takes them.
    """
    rng = np.random.default_rng(seed)
    ra, rb, shift, bear_a, bear_b = [], [], [], [], []
    for _ in range(pairs):
        q0 = Rotation.from_rotvec(rng.normal(0.0, 0.3, 3))
        axis = rng.normal(size=3)
        turn = Rotation.from_rotvec(np.radians(rng.uniform(2.0, 15.0)) * axis / np.linalg.norm(axis))
        r0, r1 = q0.as_matrix(), (q0 * turn).as_matrix()
        p0 = rng.normal(0.0, 0.1, 3)
        p1 = p0 + rng.normal(0.0, 0.004, 3)
        c0, c1 = p0 + r0 @ TRACK_OFFSET_M, p1 + r1 @ TRACK_OFFSET_M
        ray = np.column_stack([rng.uniform(-0.6, 0.6, (points, 2)), np.ones(points)])
        ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        world = c0 + (ray * rng.uniform(0.4, 3.0, (points, 1))) @ (r0 @ TRACK_MOUNT).T
        for c, r, out in ((c0, r0, bear_a), (c1, r1, bear_b)):
            v = (world - c) @ (r @ TRACK_MOUNT)
            v = v / np.linalg.norm(v, axis=1, keepdims=True) + rng.normal(0.0, 0.3 / focal, v.shape)
            out.append(v / np.linalg.norm(v, axis=1, keepdims=True))
        ra.append(r0)
        rb.append(r1)
        shift.append(r0.T @ (p1 - p0))
    t = np.arange(pairs, dtype=np.int64) * 1_000_000_000
    flow = FlowPoints(
        t, t + 333_333_333, np.repeat(np.arange(pairs), points), np.concatenate(bear_a), np.concatenate(bear_b)
    )
    return flow, np.array(ra), np.array(rb), np.array(shift)


@pytest.mark.parametrize("seed", [0, 3, 14])
def test_refine_mount_converges_from_a_rough_start(seed: int) -> None:
    """The same mount from starts degrees and centimetres off: no start may stop in a false minimum.

    With the plain epipolar residual (the angle off the plane of a feature and the predicted
    translation, blind to the translation's length), two or three of the six starts of each of
    these scenes stopped 1.2-2.7° off: the offset went where a few pairs' predicted
    translations shrank to a millimetre or two (from 10-15 mm), which frees their planes to turn.
    """
    flow, ra, rb, shift = _static_scene_tracks(seed)
    rng = np.random.default_rng(100 + seed)
    starts = [(np.zeros(3), None)] + [(rng.normal(0.0, 0.025, 3), rng.uniform(-0.05, 0.05, 3)) for _ in range(5)]
    found = []
    for turn, offset in starts:
        start = TRACK_MOUNT @ Rotation.from_rotvec(turn).as_matrix()
        rot, p, rms = refine_mount(flow, ra, rb, shift, start, focal_px=205.0, offset_m=offset)
        assert np.degrees(Rotation.from_matrix(TRACK_MOUNT.T @ rot).magnitude()) < 0.3
        assert np.linalg.norm(p - TRACK_OFFSET_M) < 0.01
        assert 0.2 < rms < 0.8  # pixels: the noise put in
        found.append(Rotation.from_matrix(rot))
    spread = [np.degrees((found[0].inv() * r).magnitude()) for r in found[1:]]
    assert max(spread) < 0.1


# --- alignment: synthetic ---------------------------------------------------------------------

#: The synthetic head: clock offset and drift from the camera's, and the mount.
SYN_OFFSET_NS = 123_456_789_012
SYN_DRIFT_PPM = 80.0
SYN_MOUNT = Rotation.from_euler("ZYX", [3.0, 17.0, -2.0], degrees=True) * Rotation.from_matrix(
    np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]).T
)


@pytest.fixture(scope="module")
def synthetic_pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, CameraIntrinsics, I64, I64, F64]:
    """A 320x240 camera that only rotates, 40 s, and its head's orientations at 120 Hz on another clock."""
    rng = np.random.default_rng(8)
    n = 1200
    cam_t = (np.arange(n) * (1e9 / 30) + rng.normal(0, 1e6, n)).round().astype(np.int64) + 900_000_000_000
    pivot = int(cam_t[0])
    # Head clock: h = c + offset + drift (c - pivot); the head is sampled uniformly on its clock.
    h0 = cam_t[0] + SYN_OFFSET_NS - 3_000_000_000
    head_t = h0 + (np.arange(46 * 120) * (1e9 / 120)).round().astype(np.int64)
    head_as_cam = pivot + (head_t - pivot - SYN_OFFSET_NS) / (1 + SYN_DRIFT_PPM * 1e-6)
    world_t0 = float(cam_t[0])
    head_q = _rotation_path((head_as_cam - world_t0) / 1e9, seed=11, scale=1.6)
    cam_q = (Rotation.from_quat(_rotation_path((cam_t - world_t0) / 1e9, seed=11, scale=1.6)) * SYN_MOUNT).as_quat()
    # Tracker noise and occlusions on the head.
    head_q = (Rotation.from_quat(head_q) * Rotation.from_rotvec(rng.normal(0, 0.0014, (len(head_t), 3)))).as_quat()
    keep = np.ones(len(head_t), dtype=bool)
    for s in (800, 2500, 4100):
        keep[s : s + 30] = False
    intr = _intrinsics(320, 240, 205.0, (-0.29, 0.092, 0.0, 0.0, -0.012))
    path = tmp_path_factory.mktemp("pair") / "world.mp4"
    _render(path, intr, cam_q, seed=12)
    return path, intr, cam_t, head_t[keep], head_q[keep]


def test_align_recovers_offset_drift_and_mount_of_a_synthetic_pair(
    synthetic_pair: tuple[Path, CameraIntrinsics, I64, I64, F64],
) -> None:
    path, intr, cam_t, head_t, head_q = synthetic_pair
    al = align_camera_to_head(
        head_t, head_q, path, cam_t, np.arange(len(cam_t)), intr,
        initial_offset_ns=SYN_OFFSET_NS - 4_200_000_000, window_s=10.0,
    )  # fmt: skip
    true = cam_t + SYN_OFFSET_NS + np.rint((cam_t - cam_t[0]) * SYN_DRIFT_PPM * 1e-6).astype(np.int64)
    err_ms = np.abs(al.head_time(cam_t) - true) / 1e6
    assert np.median(err_ms) < 1.0
    assert err_ms.max() < 2.0
    assert al.drift_ppm == pytest.approx(SYN_DRIFT_PPM, abs=30.0)
    mount_err = np.degrees((SYN_MOUNT.inv() * Rotation.from_quat(al.mount_q_xyzw)).magnitude())
    assert mount_err < 0.5
    assert al.correlation_peak > 0.9
    assert 0.7 < al.confidence <= 1.0
    assert len(al.windows) == len(al.inliers) >= 5
    assert all(abs(w.lag_ns - (true[0] - cam_t[0])) < 10_000_000 for w in al.windows)


def test_align_explains_what_it_could_not_do(synthetic_pair: tuple[Path, CameraIntrinsics, I64, I64, F64]) -> None:
    path, intr, cam_t, head_t, head_q = synthetic_pair
    idx = np.arange(len(cam_t))
    with pytest.raises(SyncError, match="does not overlap"):
        align_camera_to_head(head_t, head_q, path, cam_t, idx, intr, initial_offset_ns=SYN_OFFSET_NS + 10**12)
    still = np.tile(head_q[:1], (len(head_t), 1))
    with pytest.raises(SyncError, match="flat motion"):
        align_camera_to_head(head_t, still, path, cam_t, idx, intr, initial_offset_ns=SYN_OFFSET_NS, max_frames=300)
    # A head that moved, but not like this camera: no correlation peak.
    other = _rotation_path((head_t - head_t[0]) / 1e9, seed=99, scale=1.6)
    with pytest.raises(SyncError, match="correlation"):
        align_camera_to_head(head_t, other, path, cam_t, idx, intr, initial_offset_ns=SYN_OFFSET_NS, max_frames=600)


# --- alignment: the simulated handover session ------------------------------------------------


def _world_intrinsics(path: Path) -> CameraIntrinsics:
    entry = msgpack.unpackb(path.read_bytes())["(640, 480)"]
    k = tuple(tuple(float(v) for v in row) for row in entry["camera_matrix"])
    return CameraIntrinsics(640, 480, k, tuple(float(v) for v in entry["dist_coefs"][0]), "plumb_bob")


@pytest.mark.parametrize(("participant", "guess_error_s"), [("p1", 3.7), ("p2", -4.6)])
def test_align_on_the_simulated_session(sim_handover: Path, participant: str, guess_error_s: float) -> None:
    from gazelog.converters.motive import read_motive

    truth = sim_handover / "truth" / "pair1_rep1"
    clocks = json.loads((truth / "clocks.json").read_text())["clocks"]
    motive = ClockModel.from_json(clocks["motive"])
    pupil = ClockModel.from_json(clocks[f"{participant}/pupil"])
    mount = json.loads((truth / "scene.json").read_text())["participants"][participant]["camera_mount"]
    (csv,) = (sim_handover / "sessions" / "pair1_rep1" / "motive").glob("*.csv")
    head = read_motive(csv, rigid_bodies={f"{participant}_head": (participant, "head")}, markers=False).stream(
        f"{participant}/head"
    )
    rec = sim_handover / "sessions" / "pair1_rep1" / "pupil" / participant / "000"
    cam_t = np.rint(np.load(rec / "world_timestamps.npy") * 1e9).astype(np.int64)
    true_offset = motive.to_device(pupil.to_sync(cam_t)) - cam_t
    al = align_camera_to_head(
        head.t_device_ns,
        np.column_stack([head.columns[c] for c in ("qx", "qy", "qz", "qw")]),
        rec / "world.mp4",
        cam_t,
        np.arange(len(cam_t)),
        _world_intrinsics(rec / "world.intrinsics"),
        initial_offset_ns=int(true_offset[len(cam_t) // 2] + guess_error_s * 1e9),
        head_p_m=np.column_stack([head.columns[c] for c in ("x_m", "y_m", "z_m")]),
    )
    err_ms = np.abs(al.head_time(cam_t) - cam_t - true_offset) / 1e6
    assert np.median(err_ms) <= 2.0
    assert err_ms.max() <= 5.0
    true_mount = Rotation.from_quat(mount["q_xyzw"])
    assert np.degrees((true_mount.inv() * Rotation.from_quat(al.mount_q_xyzw)).magnitude()) <= 1.0
    assert al.mount_offset_m is not None
    assert np.linalg.norm(np.subtract(al.mount_offset_m, mount["p_m"])) < 0.015
    assert al.correlation_peak > 0.8
    assert al.confidence > 0.5

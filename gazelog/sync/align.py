"""Clock alignment of a head-mounted world camera to the head's rigid body, from their motion.

The world camera is fixed to the head, so it turns exactly as the head turns: the rotation
rate ``|ω|`` of the head body (motion capture) and of the camera (optical flow of its video)
are one signal on two clocks. :func:`align_camera_to_head`

1. picks analysis windows spread evenly over the camera recording (so that a drift between
   the clocks is observable), at most ``max_frames`` video frames in all, and measures the
   camera's angular velocity in them (:mod:`gazelog.sync.camera_motion`);
2. finds a coarse lag over the whole ``± max_lag_ns`` range by correlating the rotation rates
   of all windows at once (magnitudes need no knowledge of the mount);
3. finds each window's lag near the coarse one, and fits ``offset + drift * (t - pivot)`` to the
   window lags with a Huber loss;
4. fits the mount rotation to the angular-velocity vectors paired at the aligned times
   (Kabsch, the worst pairs trimmed), then re-measures each window's lag by correlating the
   vectors (head rates turned into the camera frame: sharper than magnitudes) and refits the
   line;
5. refines the mount, and the camera's offset from the head body, on the feature tracks
   themselves (:func:`gazelog.sync.camera_motion.refine_mount`): a rotation-only view of the
   flow confuses the camera's translation with rotation, which tilts the mount by a degree or
   more; the epipolar constraint, with the parallax bounded by the nearest a static point
   can be, removes that bias without knowing the scene's depth. It needs the head
   positions (``head_p_m``), which make the camera's translation known up to the fitted
   offset; without them this step is skipped.

Head poses may have gaps (occlusions: missing samples or NaN rows); rates spanning a gap are
not formed, and the correlations mask gaps instead of filling them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.errors import InvalidDataError, SyncError
from gazelog.formats.mcap_io import CameraIntrinsics
from gazelog.sync.camera_motion import CameraMotion, FlowPoints, refine_mount, track_camera
from gazelog.sync.motion import angular_velocity_over, interp_quaternions, interp_rows
from gazelog.sync.xcorr import LagEstimate, LineFit, estimate_lag, huber_line

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

__all__ = ["CameraHeadAlignment", "align_camera_to_head"]

#: Windows overlap by this share when the recording is short enough to analyse every frame.
WINDOW_OVERLAP = 0.5
#: Grid rate of the coarse search (the rotation rate has little above a few hertz).
COARSE_RATE_HZ = 120.0
#: The coarse correlation must reach this and stand out from the rest of the range by this
#: much, and a window's peak must reach this, to be believed (unrelated head motion reaches
#: about 0.3 by chance over ±8 s; a camera on the head about 0.99).
MIN_COARSE_PEAK = 0.5
MIN_COARSE_SHARPNESS = 0.1
MIN_WINDOW_PEAK = 0.5
#: Per-window searches: this range around the coarse lag, plus the drift the clocks could add.
WINDOW_RANGE_NS = 250_000_000
MAX_RELATIVE_DRIFT = 300e-6
#: Vector refinement: the range around the fitted line.
REFINE_RANGE_NS = 60_000_000
#: Huber threshold of the line fit (the lag noise of a good window is a millisecond or less).
HUBER_DELTA_MS = 3.0
#: Flat motion: the rotation rate's spread must exceed this (rad/s).
MIN_RATE_SPREAD = 0.03
#: Rates above this (rad/s, about 860°/s, beyond any head turn) are glitches: a tracker's
#: orientation flip or a video cut. They are dropped, or one spike would dominate a correlation.
MAX_RATE = 15.0
#: Pairs for the mount: kept when the residual is within this many median residuals.
TRIM_FACTOR = 3.0
#: Speed above which a pair's direction counts in ``mount_residual_deg`` (rad/s).
RESIDUAL_SPEED = 0.3
#: The mount refinement: frame pairs this many frames apart (a third of a second at 30 Hz: the
#: camera moves centimetres, so its parallax shows), this many features each, at least this many pairs.
LONG_PAIR_FRAMES = 10
KEEP_POINTS = 30
MIN_REFINE_PAIRS = 30
#: The refinement corrects the rate fit's bias, a few degrees: a mount it turns further than this,
#: or a camera it puts further than this from the head body's origin, means the tracks did not
#: determine them (a head that only turned about the camera, say), and the rate fit is kept.
MAX_REFINE_TURN_DEG = 10.0
MAX_CAMERA_OFFSET_M = 0.3
#: Video frames are decoded at this reduction (1/2: 320x240 for Pupil Core).
TRACK_REDUCE = 2


@dataclass(frozen=True)
class CameraHeadAlignment:
    """How a world camera's clock and orientation relate to its head's rigid body.

    ``head_time = camera_time + offset_ns + round(drift_ppm * 1e-6 * (camera_time - pivot_ns))``.
    ``windows`` are the per-window measurements, with ``lag_ns`` the offset head − camera
    measured at camera time ``center_ns``; ``inliers`` marks those the line was fitted to.
    ``mount_q_xyzw`` is the camera's optical frame (x right, y down, z forward) in the head
    body: its rotation matrix has the optical axes as columns, ``ω_head = R ω_camera``.
    ``mount_residual_deg`` is the RMS angle between ``ω_head`` and ``R ω_camera`` over the
    pairs kept, weighted by ``|ω|²`` (pairs slower than 0.3 rad/s left out): noise, the
    camera's translation and the video's motion blur all show there.
    ``confidence`` (0..1) is the product of three factors: the median window peak
    (``(peak - 0.3) / 0.6``, clipped), the share of windows on the line (of those the head's
    recording covers at the coarse lag), and
    ``1 / (1 + (residual_rms_ms / 2)^2)``.
    ``mount_offset_m`` is the camera's position in the head body, from the refinement on the
    feature tracks (``None`` when it did not run or was not believed: no head positions, too few
    frame pairs, or an answer beyond a head's size or far from the rate fit).
    """

    pivot_ns: int
    offset_ns: int
    drift_ppm: float
    residual_rms_ms: float
    correlation_peak: float
    confidence: float
    windows: tuple[LagEstimate, ...]
    inliers: tuple[bool, ...]
    mount_q_xyzw: tuple[float, float, float, float]
    mount_residual_deg: float
    mount_offset_m: tuple[float, float, float] | None = None

    def head_time(self, camera_t_ns: npt.ArrayLike) -> IntArray:
        """Head (motion capture) device times of camera device times."""
        t = np.asarray(camera_t_ns, dtype=np.int64)
        d = np.rint((t - self.pivot_ns).astype(np.float64) * (self.drift_ppm * 1e-6)).astype(np.int64)
        out: IntArray = t + self.offset_ns + d
        return out


def _windows(
    video_t: IntArray, head_t: IntArray, *, initial_offset_ns: int, max_lag_ns: int, max_frames: int, window_s: float
) -> list[tuple[int, int]]:
    """Analysis windows as ``[start, stop)`` positions in ``video_t``: evenly spread, ``max_frames`` in all.

    They cover the camera frames that could overlap the head's recording anywhere within the
    search range (a window that turns out to lie outside it only finds no peak).
    """
    shifted = video_t + initial_offset_ns
    inside = np.flatnonzero((shifted >= head_t[0] - max_lag_ns) & (shifted <= head_t[-1] + max_lag_ns))
    if len(inside) < 2:
        raise SyncError(
            f"the camera recording ({(video_t[-1] - video_t[0]) / 1e9:.1f} s) does not overlap the head's "
            f"({(head_t[-1] - head_t[0]) / 1e9:.1f} s) within ±{max_lag_ns / 1e9:.1f} s of the initial offset "
            f"{initial_offset_ns / 1e9:+.3f} s"
        )
    lo, hi = int(inside[0]), int(inside[-1]) + 1
    n = hi - lo
    rate = 1e9 / float(np.median(np.diff(video_t)))
    size = max(2, min(n, round(window_s * rate)))
    if n <= max_frames:
        hop = max(1, round(size * (1.0 - WINDOW_OVERLAP)))
        count = max(1, math.ceil((n - size) / hop) + 1)
    else:
        count = max_frames // size
        if count < 3:
            size = max(2, max_frames // 3)
            count = 3
    starts = np.linspace(lo, hi - size, count).round().astype(int) if count > 1 else np.array([lo])
    return [(int(s), int(s) + size) for s in starts]


def _speed(w: FloatArray) -> FloatArray:
    out: FloatArray = np.linalg.norm(w, axis=1)
    return out


def _kabsch(a: FloatArray, b: FloatArray) -> FloatArray:
    """The rotation ``R`` minimising ``sum |b - R a|^2``."""
    u, _, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    out: FloatArray = u @ np.diag([1.0, 1.0, d]) @ vt
    return out


def _fit_mount(w_head: FloatArray, w_cam: FloatArray) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """Kabsch of camera rates onto head rates, trimming pairs far off the fit (three rounds)."""
    keep = np.ones(len(w_head), dtype=bool)
    rot = np.eye(3)
    for _ in range(4):
        rot = _kabsch(w_cam[keep], w_head[keep])
        r = np.linalg.norm(w_head - w_cam @ rot.T, axis=1)
        keep = r <= max(TRIM_FACTOR * float(np.median(r[keep])), 1e-3)
    return rot, keep


def _residual_deg(w_head: FloatArray, w_cam: FloatArray, rot: FloatArray) -> float:
    fast = np.linalg.norm(w_head, axis=1) >= RESIDUAL_SPEED
    if not fast.any():
        return float("nan")
    h, c = w_head[fast], w_cam[fast] @ rot.T
    cos = np.sum(h * c, axis=1) / (np.linalg.norm(h, axis=1) * np.linalg.norm(c, axis=1))
    ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    wt = np.sum(h * h, axis=1)
    return float(np.sqrt(np.sum(wt * ang**2) / np.sum(wt)))


def _line(windows: list[LagEstimate], pivot: int) -> LineFit:
    x = np.array([(w.center_ns - pivot) / 1e9 for w in windows])
    y = np.array([w.lag_ns / 1e6 for w in windows])
    return huber_line(x, y, delta=HUBER_DELTA_MS)


@dataclass(frozen=True)
class _Signals:
    """The two rotation-rate signals, with the head's on the camera clock shifted by the initial offset."""

    motion: CameraMotion
    flow: FlowPoints
    head_t: IntArray
    head_w: FloatArray
    initial_offset_ns: int
    head_gap_ns: int

    @property
    def shifted_t(self) -> IntArray:
        out: IntArray = self.head_t - self.initial_offset_ns
        return out


@dataclass(frozen=True)
class _Timing:
    """A fitted line of lags: head time of camera times."""

    fit: LineFit
    pivot: int
    initial_offset_ns: int

    def lag_ns(self, t_ns: IntArray) -> FloatArray:
        sec = (t_ns - self.pivot).astype(np.float64) / 1e9
        out: FloatArray = np.asarray((self.fit.intercept + self.fit.slope * sec) * 1e6, dtype=np.float64)
        return out

    def head_time(self, t_ns: IntArray) -> IntArray:
        out: IntArray = t_ns + self.initial_offset_ns + np.rint(self.lag_ns(t_ns)).astype(np.int64)
        return out


def align_camera_to_head(  # noqa: PLR0917 - the positional order is the solver's interface
    head_t_ns: IntArray,
    head_q_xyzw: FloatArray,
    video: Path,
    video_t_ns: IntArray,
    frame_index: IntArray,
    intrinsics: CameraIntrinsics,
    *,
    initial_offset_ns: int,
    max_lag_ns: int = 8_000_000_000,
    max_frames: int = 3600,
    window_s: float = 20.0,
    head_p_m: FloatArray | None = None,
    seed: int = 0,
) -> CameraHeadAlignment:
    """Offset, drift and mount of a head-mounted camera relative to the head's rigid body.

    ``head_t_ns``/``head_q_xyzw`` are the head body's orientations (canonical world frame;
    occlusions as NaN rows or missing samples) on the motion-capture clock; ``video_t_ns``/
    ``frame_index`` the camera's frame times and file frames; ``initial_offset_ns`` the
    anchors' guess of head time − camera time, trusted to ``± max_lag_ns``. ``head_p_m``
    (n, 3), the head positions in the same world frame, let the mount be refined on the
    feature tracks (without them the mount carries the rotation-only fit's bias, one to
    three degrees on the simulated sessions). ``seed`` seeds RANSAC.
    Raises :class:`SyncError` when the signals give no answer, saying what was found.
    """
    ht = np.asarray(head_t_ns)
    hq = np.asarray(head_q_xyzw, dtype=np.float64)
    vt = np.asarray(video_t_ns)
    if ht.ndim != 1 or hq.shape != (len(ht), 4) or not np.issubdtype(ht.dtype, np.integer):
        raise InvalidDataError(
            "head_t_ns, head_q_xyzw", found=f"shapes {ht.shape}, {hq.shape}", expected="(n,), (n, 4)"
        )
    if head_p_m is not None and np.shape(head_p_m) != (len(ht), 3):
        raise InvalidDataError("head_p_m", found=f"shape {np.shape(head_p_m)}", expected=f"({len(ht)}, 3)")
    ht, vt = ht.astype(np.int64), vt.astype(np.int64)
    if len(ht) < 10 or len(vt) < 10:
        raise SyncError(f"too little data to align: {len(ht)} head samples, {len(vt)} video frames")
    if np.any(np.diff(ht) <= 0) or np.any(np.diff(vt) <= 0):
        raise InvalidDataError("head_t_ns, video_t_ns", found="times not strictly increasing", expected="increasing")
    windows = _windows(
        vt, ht, initial_offset_ns=initial_offset_ns, max_lag_ns=max_lag_ns, max_frames=max_frames, window_s=window_s
    )
    sig = _measure(
        ht,
        hq,
        video,
        vt=vt,
        frame_index=np.asarray(frame_index),
        intrinsics=intrinsics,
        windows=windows,
        initial_offset_ns=initial_offset_ns,
        seed=seed,
    )
    coarse = _coarse(sig, max_lag_ns)
    first, last = vt[windows[0][0]], vt[windows[-1][1] - 1]
    pivot = int(first + (last - first) // 2)
    narrow = int(WINDOW_RANGE_NS + MAX_RELATIVE_DRIFT * (last - first))
    spans = [(int(vt[s]), int(vt[e - 1])) for s, e in windows]
    found = _window_lags(
        sig,
        spans,
        x_head=_speed(sig.head_w),
        x_cam=_speed(sig.motion.omega_rad_s),
        centres=[coarse.lag_ns] * len(spans),
        width=narrow,
    )
    if not found:
        raise SyncError(
            f"no analysis window has a clear correlation peak (coarse lag {coarse.lag_ns / 1e9:+.3f} s, "
            f"peak {coarse.peak:.2f}; {len(windows)} windows of {window_s:g} s tried)"
        )
    timing = _Timing(_line(found, pivot), pivot, initial_offset_ns)
    if len(found) >= 3 and 2 * int(timing.fit.inliers.sum()) < len(found):
        lags = ", ".join(f"{w.lag_ns / 1e6:+.1f}" for w in found)
        raise SyncError(
            f"the analysis windows disagree: lags {lags} ms from the initial offset "
            f"(coarse {coarse.lag_ns / 1e6:+.1f}), only {int(timing.fit.inliers.sum())} of {len(found)} on one line"
        )
    # The mount from the rate vectors, then each window's lag again from the vectors (sharper).
    rot, w_head, w_cam = _mount_from_rates(sig, timing)
    centres = [float(timing.lag_ns(np.array([a + (b - a) // 2]))[0]) for a, b in spans]
    refined = _window_lags(
        sig, spans, x_head=sig.head_w @ rot, x_cam=sig.motion.omega_rad_s, centres=centres, width=REFINE_RANGE_NS
    )
    if len(refined) >= max(1, len(found) // 2):
        found = refined
        timing = _Timing(_line(found, pivot), pivot, initial_offset_ns)
        rot, w_head, w_cam = _mount_from_rates(sig, timing)
    offset_m = None
    if head_p_m is not None:
        hp = np.asarray(head_p_m, dtype=np.float64)
        better = _refine_on_tracks(sig, timing, ht=ht, hq=hq, hp=hp, rot=rot, intrinsics=intrinsics)
        if better is not None:
            rot, p = better
            offset_m = (float(p[0]), float(p[1]), float(p[2]))
    _, keep = _fit_mount(w_head, w_cam)
    residual = _residual_deg(w_head[keep], w_cam[keep], rot)
    # Windows that the head's recording covers at the coarse lag are the ones that could count.
    shift = initial_offset_ns + coarse.lag_ns
    usable = sum(1 for a, b in spans if min(b + shift, ht[-1]) - max(a + shift, ht[0]) >= 0.5 * (b - a))
    tried = max(usable, len(found))
    return _result(timing, found, tried=tried, rot=rot, residual_deg=residual, offset_m=offset_m)


def _measure(
    ht: IntArray,
    hq: FloatArray,
    video: Path,
    *,
    vt: IntArray,
    frame_index: IntArray,
    intrinsics: CameraIntrinsics,
    windows: list[tuple[int, int]],
    initial_offset_ns: int,
    seed: int,
) -> _Signals:
    """Both rotation-rate signals: the camera's from its video (in the windows), the head's over a frame interval."""
    frames = np.unique(np.concatenate([np.arange(a, b) for a, b in windows]))
    motion, flow = track_camera(
        video,
        vt,
        frame_index,
        intrinsics,
        frames=frames.tolist(),
        reduce=TRACK_REDUCE,
        seed=seed,
        long_pairs=LONG_PAIR_FRAMES,
        keep_points=KEEP_POINTS,
    )
    if len(motion.t_device_ns) < 30:
        raise SyncError(
            f"the video gave the camera's rotation for only {len(motion.t_device_ns)} of {len(frames)} frames "
            "(too little texture, or frames that do not decode)"
        )
    fast = _speed(motion.omega_rad_s) > MAX_RATE
    if fast.any():
        keep = ~fast
        motion = CameraMotion(motion.t_device_ns[keep], motion.omega_rad_s[keep], motion.n_tracked[keep])
    head_gap = int(3 * np.median(np.diff(ht)))
    # Over one frame interval, the head's rate averages the tracker's noise as the camera's does.
    h_t, h_w = angular_velocity_over(ht, hq, baseline_ns=int(np.median(np.diff(vt))), max_gap_ns=head_gap)
    sane = _speed(h_w) <= MAX_RATE
    h_t, h_w = h_t[sane], h_w[sane]
    if len(h_t) < 30:
        raise SyncError(f"the head orientations give only {len(h_t)} rotation rates (too many gaps)")
    spread_h, spread_c = float(np.std(_speed(h_w))), float(np.std(_speed(motion.omega_rad_s)))
    if spread_h < MIN_RATE_SPREAD or spread_c < MIN_RATE_SPREAD:
        raise SyncError(
            f"flat motion: the rotation rate varies by {spread_h:.3f} rad/s (head) and {spread_c:.3f} rad/s "
            f"(camera), at least {MIN_RATE_SPREAD} rad/s needed to correlate"
        )
    return _Signals(motion, flow, h_t, h_w, initial_offset_ns, head_gap)


def _coarse(sig: _Signals, max_lag_ns: int) -> LagEstimate:
    """The lag over the whole search range, from the rotation rates' magnitudes in all windows at once."""
    try:
        coarse = estimate_lag(
            sig.shifted_t,
            _speed(sig.head_w),
            sig.motion.t_device_ns,
            _speed(sig.motion.omega_rad_s),
            max_lag_ns=max_lag_ns,
            rate_hz=COARSE_RATE_HZ,
        )
    except SyncError as exc:
        raise SyncError(f"coarse search: {exc.message}") from None
    if coarse.peak < MIN_COARSE_PEAK or coarse.sharpness < MIN_COARSE_SHARPNESS:
        raise SyncError(
            f"no clear correlation of the head's and the camera's rotation rates within ±{max_lag_ns / 1e9:.1f} s "
            f"of the initial offset: best {coarse.peak:.2f} at {coarse.lag_ns / 1e9:+.3f} s, standing "
            f"{coarse.sharpness:.2f} above the rest (needs {MIN_COARSE_PEAK} and {MIN_COARSE_SHARPNESS})"
        )
    return coarse


def _window_lags(
    sig: _Signals,
    spans: list[tuple[int, int]],
    *,
    x_head: FloatArray,
    x_cam: FloatArray,
    centres: list[float] | list[int],
    width: int,
) -> list[LagEstimate]:
    """Each window's lag within ``centre ± width``; windows without a clear peak are left out."""
    out = []
    t_cam = sig.motion.t_device_ns
    for (a, b), c in zip(spans, centres, strict=True):
        m = (t_cam >= a) & (t_cam <= b)
        if m.sum() < 10:
            continue
        try:
            est = estimate_lag(sig.shifted_t, x_head, t_cam[m], x_cam[m], max_lag_ns=width, center_lag_ns=round(c))
        except SyncError:
            continue
        if est.peak >= MIN_WINDOW_PEAK and est.sharpness > 0:
            out.append(est)
    return out


def _mount_from_rates(sig: _Signals, timing: _Timing) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Mount by Kabsch on the rate vectors paired at the fitted times; returns it and the pairs."""
    t = sig.motion.t_device_ns
    w_head = interp_rows(sig.head_t, sig.head_w, timing.head_time(t), max_gap_ns=sig.head_gap_ns)
    ok = np.isfinite(w_head).all(axis=1)
    if ok.sum() < 10:
        raise SyncError(f"only {int(ok.sum())} camera rates fall where the head was tracked at the fitted offset")
    rot, _ = _fit_mount(w_head[ok], sig.motion.omega_rad_s[ok])
    return rot, w_head[ok], sig.motion.omega_rad_s[ok]


def _refine_on_tracks(
    sig: _Signals,
    timing: _Timing,
    *,
    ht: IntArray,
    hq: FloatArray,
    hp: FloatArray,
    rot: FloatArray,
    intrinsics: CameraIntrinsics,
) -> tuple[FloatArray, FloatArray] | None:
    """The mount refined on the long-pair feature tracks (``None``: too few pairs, or an implausible answer)."""
    flow = sig.flow
    if len(flow.t_start_ns) < MIN_REFINE_PAIRS:
        return None
    ends = []
    for t in (flow.t_start_ns, flow.t_stop_ns):
        at = timing.head_time(t)
        ends.append(
            (
                interp_quaternions(ht, hq, at, max_gap_ns=sig.head_gap_ns),
                interp_rows(ht, hp, at, max_gap_ns=sig.head_gap_ns),
            )
        )
    (qa, pa), (qb, pb) = ends
    ok = np.asarray(np.isfinite(np.hstack([qa, qb, pa, pb])).all(axis=1), dtype=bool)
    if ok.sum() < MIN_REFINE_PAIRS:
        return None
    ra = Rotation.from_quat(qa[ok]).as_matrix()
    rb = Rotation.from_quat(qb[ok]).as_matrix()
    shift = np.einsum("kji,kj->ki", ra, pb[ok] - pa[ok])
    index = np.full(len(ok), -1, dtype=np.int64)
    index[ok] = np.arange(int(ok.sum()))
    sel = index[flow.pair] >= 0
    sub = FlowPoints(flow.t_start_ns[ok], flow.t_stop_ns[ok], index[flow.pair[sel]], flow.a[sel], flow.b[sel])
    k = np.asarray(intrinsics.camera_matrix, dtype=np.float64).reshape(3, 3)
    focal = float(np.sqrt(k[0, 0] * k[1, 1])) / TRACK_REDUCE
    new_rot, p, _ = refine_mount(sub, ra, rb, shift, rot, focal_px=focal)
    turn = math.degrees(float(Rotation.from_matrix(rot.T @ new_rot).magnitude()))
    if not (np.isfinite(p).all() and np.linalg.norm(p) <= MAX_CAMERA_OFFSET_M and turn <= MAX_REFINE_TURN_DEG):
        return None
    return new_rot, p


def _result(
    timing: _Timing,
    found: list[LagEstimate],
    *,
    tried: int,
    rot: FloatArray,
    residual_deg: float,
    offset_m: tuple[float, float, float] | None,
) -> CameraHeadAlignment:
    fit = timing.fit
    inl = fit.inliers
    peaks = np.array([w.peak for w in found])
    peak = float(np.median(peaks[inl] if inl.any() else peaks))
    rms_ms = float(fit.residual_rms)
    conf = (
        float(np.clip((peak - 0.3) / 0.6, 0.0, 1.0))
        * (int(inl.sum()) / tried)
        / (1.0 + ((rms_ms if np.isfinite(rms_ms) else HUBER_DELTA_MS) / 2.0) ** 2)
    )
    q = Rotation.from_matrix(rot).as_quat()
    return CameraHeadAlignment(
        pivot_ns=timing.pivot,
        offset_ns=int(timing.initial_offset_ns + round(fit.intercept * 1e6)),
        drift_ppm=float(fit.slope * 1e3),
        residual_rms_ms=rms_ms,
        correlation_peak=peak,
        confidence=float(np.clip(conf, 0.0, 1.0)),
        windows=tuple(w._replace(lag_ns=w.lag_ns + timing.initial_offset_ns) for w in found),
        inliers=tuple(bool(v) for v in inl),
        mount_q_xyzw=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        mount_residual_deg=residual_deg,
        mount_offset_m=offset_m,
    )

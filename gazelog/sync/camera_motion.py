"""The world camera's angular velocity from its video: optical flow, bearings, a robust rotation.

Between two consecutive frames the camera turns by ``ΔR = R_k^T R_{k+1}``; a static scene point
seen along the unit bearing ``v_k`` in frame ``k`` is seen along ``v_{k+1} = ΔR^T v_k`` in the
next. Features are tracked with pyramidal Lucas-Kanade on reduced grayscale frames, turned
into bearings through the lens model (a lookup table of the undistorted normalised
coordinates of every reduced pixel, computed once), and ``ΔR^T`` is fitted by RANSAC over
two-point (TRIAD) fits followed by a Kabsch fit to the inliers: things that move in the scene
(hands, cups, the partner) are the outliers. Then ``ω = rotvec(ΔR) / dt``, in the camera's
optical frame (x right, y down, z forward), stamped at the midpoint of the two frame times.

The camera's translation between two frames (a few millimetres) is small against the scene
depth, and ignoring it changes the rates by a few per cent: no matter for timing, but enough
to tilt a mount fitted to the rates by one to three degrees, because the translation comes
with the rotation (the camera sits centimetres from the head's centre). :func:`refine_mount`
removes that bias on feature tracks over longer frame pairs: a static point moves off the
rotation's prediction only along the great circle through the epipole of the camera's
translation, away from it, by a parallax that its (unknown, bounded) distance sets.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.converters.video import gray_frames
from gazelog.errors import InvalidDataError, SourceFormatError
from gazelog.formats.mcap_io import CameraIntrinsics

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = ["CameraMotion", "FlowPoints", "bearing_table", "camera_angular_velocity", "fit_rotation", "track_camera"]

#: Features per frame pair, and re-detection when fewer than this share of them survive tracking.
MAX_FEATURES = 80
REFILL_SHARE = 0.6
#: RANSAC: hypotheses per frame pair; inlier threshold in pixels of the reduced image.
RANSAC_HYPOTHESES = 32
INLIER_PX = 1.0
#: A pair is reported only with at least this many inliers, and this share of the tracked points.
MIN_INLIERS = 12
MIN_INLIER_SHARE = 0.25
#: Features kept for refinements: within this many reduced pixels of the pair's rotation (parallax allowed).
PARALLAX_PX = 4.0
#: Frame pairs further apart than this are not used (a long drop of frames).
MAX_PAIR_GAP_NS = 200_000_000
#: The mount refinement: static scene points are at least this far from the camera (m), so their
#: parallax over a frame pair is at most the camera's translation divided by this.
MIN_SCENE_DEPTH_M = 0.2

#: Lucas-Kanade: window (pixels of the reduced image), pyramid levels by reduction, iterations.
LK_WINDOW = 9
LK_LEVELS = {1: 4, 2: 3, 4: 2, 8: 1}
LK_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 10, 0.03)


@dataclass(frozen=True)
class CameraMotion:
    """Angular velocity of the camera between consecutive frames, in its optical frame.

    ``t_device_ns`` (m,) are the midpoints of the frame pairs (camera device time),
    ``omega_rad_s`` (m, 3) the rotation rates and ``n_tracked`` (m,) the inlier features each
    rate rests on. Pairs that could not be measured (too few inliers) are absent.
    """

    t_device_ns: IntArray
    omega_rad_s: FloatArray
    n_tracked: IntArray


def bearing_table(intrinsics: CameraIntrinsics, reduce: int) -> tuple[FloatArray, FloatArray, float]:
    """Undistorted normalised ``(x, y)`` of every pixel of the 1/``reduce`` image, and its focal length in pixels.

    Pixel ``i`` of the reduced image is at full-resolution ``(i + 0.5) * reduce - 0.5``.
    """
    w = -(-intrinsics.width_px // reduce)
    h = -(-intrinsics.height_px // reduce)
    k = np.asarray(intrinsics.camera_matrix, dtype=np.float64).reshape(3, 3)
    d = np.asarray(intrinsics.distortion, dtype=np.float64)
    gx, gy = np.meshgrid((np.arange(w) + 0.5) * reduce - 0.5, (np.arange(h) + 0.5) * reduce - 0.5)
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1).reshape(-1, 1, 2)
    model = intrinsics.distortion_model
    if model == "equidistant":
        und = cv2.fisheye.undistortPoints(pts, k, d[:4])
    elif model in ("plumb_bob", "rational_polynomial", "radial", ""):
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
        und = cv2.undistortPoints(pts, k, d, None, None, None, crit)
    else:
        raise InvalidDataError(
            "distortion_model", found=repr(model), expected="plumb_bob, rational_polynomial or equidistant"
        )
    und = np.asarray(und, dtype=np.float64).reshape(h, w, 2)
    focal = float(np.sqrt(k[0, 0] * k[1, 1])) / reduce
    return und[..., 0].copy(), und[..., 1].copy(), focal


def _bearings(tab_x: npt.NDArray[np.float32], tab_y: npt.NDArray[np.float32], px: FloatArray) -> FloatArray:
    if not len(px):
        # A featureless frame (lens cap, a blank wall): OpenCV refuses an empty map.
        return np.empty((0, 3), dtype=np.float64)
    mx = px[:, 0].astype(np.float32).reshape(1, -1)
    my = px[:, 1].astype(np.float32).reshape(1, -1)
    x = cv2.remap(tab_x, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).ravel()
    y = cv2.remap(tab_y, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).ravel()
    v = np.stack([x, y, np.ones_like(x)], axis=1).astype(np.float64)
    out: FloatArray = v / np.linalg.norm(v, axis=1, keepdims=True)
    return out


def _kabsch(m: FloatArray) -> FloatArray:
    """Rotations maximising ``tr(R^T M)`` for cross-covariances ``M = sum b a^T`` (..., 3, 3)."""
    u, _, vt = np.linalg.svd(m)
    det = np.linalg.det(u @ vt)
    u = u.copy()
    u[..., :, 2] *= det[..., None]
    out: FloatArray = u @ vt
    return out


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    """Row-wise cross product of (n, 3) arrays (np.cross's axis handling costs more than the arithmetic here)."""
    out = np.empty_like(u)
    out[:, 0] = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    out[:, 1] = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    out[:, 2] = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    return out


def _frames(u: FloatArray, v: FloatArray) -> FloatArray:
    """Orthonormal frames (columns u, u x v, u x (u x v), normalised) of vector pairs (h, 3)."""
    w = _cross(u, v)
    w /= np.sqrt(np.sum(w * w, axis=1, keepdims=True)) + 1e-300
    out: FloatArray = np.stack([u, w, _cross(u, w)], axis=2)
    return out


def _triad(a1: FloatArray, a2: FloatArray, b1: FloatArray, b2: FloatArray) -> FloatArray:
    """Rotations taking ``a1`` to ``b1`` exactly and the plane of ``a1, a2`` to that of ``b1, b2`` (TRIAD)."""
    out: FloatArray = np.matmul(_frames(b1, b2), np.swapaxes(_frames(a1, a2), 1, 2))
    return out


def fit_rotation(
    a: FloatArray, b: FloatArray, threshold: float, rng: np.random.Generator, hypotheses: int = RANSAC_HYPOTHESES
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """The rotation ``R`` with ``b ≈ R a`` for unit vectors (n, 3), robustly, and its inlier mask.

    RANSAC over two-point (TRIAD) fits (inliers: ``|R a - b| <= threshold``, about the angle in
    radians), then Kabsch on the inliers, twice.
    """
    n = len(a)
    i = rng.integers(0, n, hypotheses)
    j = (i + rng.integers(1, n, hypotheses)) % n
    rots = _triad(a[i], a[j], b[i], b[j])
    # |R a - b|^2 = 2 - 2 b.(R a) for unit vectors, and b.(R a) = vec(R) . vec(b a^T): one matrix product.
    dots = rots.reshape(hypotheses, 9) @ (b[:, :, None] * a[:, None, :]).reshape(n, 9).T
    inl = dots >= 1.0 - 0.5 * threshold * threshold
    h = int(np.argmax(inl.sum(axis=1)))
    best, rot = inl[h], rots[h]
    for _ in range(2):
        if best.sum() < 3:
            break
        rot = _kabsch(b[best].T @ a[best])
        best = np.sum(b * (a @ rot.T), axis=1) >= 1.0 - 0.5 * threshold * threshold
    return rot, best


def rotvec_of(rot: FloatArray) -> FloatArray:
    """Rotation vector of a rotation matrix (small and moderate angles in closed form)."""
    v = 0.5 * np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    s = float(np.linalg.norm(v))
    c = 0.5 * (float(np.trace(rot)) - 1.0)
    if c < -0.9:
        out: FloatArray = Rotation.from_matrix(rot).as_rotvec()
        return out
    if s < 1e-12:
        return v
    scaled: FloatArray = v * (np.arctan2(s, c) / s)
    return scaled


def _detect(img: npt.NDArray[np.uint8], existing: FloatArray) -> FloatArray:
    """New corners, away from the features already tracked."""
    spacing = max(4.0, img.shape[1] / 40)
    mask = None
    if len(existing):
        mask = np.full(img.shape, 255, dtype=np.uint8)
        for x, y in np.rint(existing).astype(int).tolist():
            cv2.circle(mask, (x, y), int(spacing), 0, -1)
    want = MAX_FEATURES - len(existing)
    corners: Any = cv2.goodFeaturesToTrack(img, want, 0.01, spacing, mask=mask, blockSize=5)
    if corners is None:  # OpenCV returns None, not an empty array, when it finds no corner
        return np.empty((0, 2))
    return np.asarray(corners, dtype=np.float64).reshape(-1, 2)


def _pair_positions(n: int, frames: Sequence[int] | None) -> npt.NDArray[np.int64]:
    if frames is None:
        pos = np.arange(n, dtype=np.int64)
    else:
        pos = np.unique(np.asarray(frames, dtype=np.int64))
        if len(pos) and (pos[0] < 0 or pos[-1] >= n):
            raise InvalidDataError("frames", found=f"positions {pos[0]}..{pos[-1]}", expected=f"0..{n - 1}")
    starts = pos[np.isin(pos + 1, pos)]
    return starts


@dataclass(frozen=True)
class FlowPoints:
    """The static-scene bearings behind each row of a :class:`CameraMotion`, for refinements.

    Row ``k`` of the motion is the pair of frames at ``t_start_ns[k]`` and ``t_stop_ns[k]``;
    ``a[i]`` and ``b[i]`` (unit vectors in the optical frame) are one feature seen in the first
    and the second frame of pair ``pair[i]``. Features are kept when they fit the pair's
    rotation within a few pixels (parallax included, moving objects mostly not).
    """

    t_start_ns: IntArray
    t_stop_ns: IntArray
    pair: IntArray
    a: FloatArray
    b: FloatArray


def camera_angular_velocity(
    video: Path,
    t_device_ns: IntArray,
    frame_index: IntArray,
    intrinsics: CameraIntrinsics,
    *,
    frames: Sequence[int] | None = None,
    reduce: int = 2,
    seed: int = 0,
) -> CameraMotion:
    """The camera's body-frame angular velocity between consecutive frames of ``video``.

    ``t_device_ns[i]`` is the time of file frame ``frame_index[i]`` (both strictly
    increasing); ``frames`` restricts the positions ``i`` used (pairs ``i, i + 1`` with both
    listed). ``reduce`` is the decoding reduction (1, 2, 4 or 8); ``seed`` seeds RANSAC.
    """
    motion, _ = track_camera(video, t_device_ns, frame_index, intrinsics, frames=frames, reduce=reduce, seed=seed)
    return motion


def track_camera(
    video: Path,
    t_device_ns: IntArray,
    frame_index: IntArray,
    intrinsics: CameraIntrinsics,
    *,
    frames: Sequence[int] | None = None,
    reduce: int = 2,
    seed: int = 0,
    long_pairs: int = 0,
    keep_points: int = 30,
) -> tuple[CameraMotion, FlowPoints]:
    """:func:`camera_angular_velocity`, plus feature bearings over longer frame pairs for refinements.

    With ``long_pairs = m > 0``, every ``m // 2`` frames the features tracked without a break
    from ``m`` frames earlier give a pair in the returned :class:`FlowPoints` (up to
    ``keep_points`` features each): over ``m`` frames the camera moves far enough that the
    parallax, and so the direction of its translation, shows above the tracking noise.
    """
    t = np.asarray(t_device_ns)
    fi = np.asarray(frame_index)
    if t.ndim != 1 or fi.shape != t.shape or not np.issubdtype(t.dtype, np.integer):
        raise InvalidDataError("t_device_ns, frame_index", found=f"shapes {t.shape}, {fi.shape}", expected="equal 1-D")
    t, fi = t.astype(np.int64), fi.astype(np.int64)
    if np.any(np.diff(t) <= 0) or np.any(np.diff(fi) <= 0):
        raise InvalidDataError("t_device_ns, frame_index", found="not strictly increasing", expected="increasing")
    starts = _pair_positions(len(t), frames)
    starts = starts[(t[starts + 1] - t[starts]) <= MAX_PAIR_GAP_NS] if len(starts) else starts
    needed = np.unique(np.concatenate([starts, starts + 1]))
    tab_x, tab_y, focal = bearing_table(intrinsics, reduce)
    tx, ty = tab_x.astype(np.float32), tab_y.astype(np.float32)
    shape = tab_x.shape
    threshold, loose = INLIER_PX / focal, PARALLAX_PX / focal
    rng = np.random.default_rng(seed)
    is_start = np.zeros(len(t) + 1, dtype=bool)
    is_start[starts] = True
    out_t: list[int] = []
    out_w: list[FloatArray] = []
    out_n: list[int] = []
    longs = _LongPairs(long_pairs, keep_points)
    prev_pos, prev_img = -2, None
    pts, ids, bear = np.empty((0, 2)), np.empty(0, dtype=np.int64), np.empty((0, 3))
    next_id = 0
    pos_of = dict(zip(fi[needed].tolist(), needed.tolist(), strict=True))
    for file_i, img in gray_frames(video, fi[needed].tolist(), reduce=reduce):
        if img.shape != shape:
            raise SourceFormatError(
                video,
                location=f"frame {file_i}",
                found=f"{img.shape[1]}x{img.shape[0]} at 1/{reduce}",
                expected=f"{shape[1]}x{shape[0]} ({intrinsics.width_px}x{intrinsics.height_px} intrinsics)",
            )
        pos = pos_of[file_i]
        if prev_img is not None and pos == prev_pos + 1 and is_start[prev_pos] and len(pts) >= MIN_INLIERS:
            ok, p1 = _track(prev_img, img, pts, LK_LEVELS[reduce])
            a, b = bear[ok], _bearings(tx, ty, p1[ok])
            pts, ids = p1[ok], ids[ok]
            keep = np.ones(len(a), dtype=bool)
            if len(a) >= MIN_INLIERS:
                rot, inl = fit_rotation(a, b, threshold, rng)
                n_in = int(inl.sum())
                if n_in >= MIN_INLIERS and n_in >= MIN_INLIER_SHARE * len(a):
                    t0, t1 = int(t[prev_pos]), int(t[pos])
                    out_t.append(t0 + (t1 - t0) // 2)
                    # rot = ΔR^T, so ω dt = rotvec(ΔR) = -rotvec(rot).
                    out_w.append(-rotvec_of(rot) / ((t1 - t0) * 1e-9))
                    out_n.append(n_in)
                    keep = np.linalg.norm(a @ rot.T - b, axis=1) <= loose
            pts, ids, bear = pts[keep], ids[keep], b[keep]
        else:
            pts, ids, bear = np.empty((0, 2)), np.empty(0, dtype=np.int64), np.empty((0, 3))
            longs.restart()
        if is_start[pos] and len(pts) < REFILL_SHARE * MAX_FEATURES:
            new = _detect(img, pts)
            pts = np.concatenate([pts, new])
            ids = np.concatenate([ids, np.arange(next_id, next_id + len(new), dtype=np.int64)])
            bear = np.concatenate([bear, _bearings(tx, ty, new)])
            next_id += len(new)
        longs.add(pos, int(t[pos]), ids, bear)
        prev_pos, prev_img = pos, img
    motion = CameraMotion(
        np.asarray(out_t, dtype=np.int64),
        np.asarray(out_w, dtype=np.float64).reshape(-1, 3),
        np.asarray(out_n, dtype=np.int64),
    )
    return motion, longs.result()


class _LongPairs:
    """Collects the features common to frames ``m`` apart within one unbroken run of tracking."""

    def __init__(self, m: int, keep: int) -> None:
        self.m, self.keep = m, keep
        self.history: dict[int, tuple[int, IntArray, FloatArray]] = {}
        self.spans: list[tuple[int, int]] = []
        self.a: list[FloatArray] = []
        self.b: list[FloatArray] = []

    def restart(self) -> None:
        self.history.clear()

    def add(self, pos: int, t_ns: int, ids: IntArray, bear: FloatArray) -> None:
        if self.m <= 0:
            return
        self.history[pos] = (t_ns, ids, bear)
        self.history.pop(pos - self.m - 1, None)
        old = self.history.get(pos - self.m)
        if old is None or pos % max(1, self.m // 2):
            return
        t0, ids0, bear0 = old
        common, i0, i1 = np.intersect1d(ids0, ids, assume_unique=True, return_indices=True)
        if len(common) < MIN_INLIERS:
            return
        if len(common) > self.keep:
            pick = np.linspace(0, len(common) - 1, self.keep).round().astype(np.int64)
            i0, i1 = i0[pick], i1[pick]
        self.spans.append((t0, t_ns))
        self.a.append(bear0[i0])
        self.b.append(bear[i1])

    def result(self) -> FlowPoints:
        sp = np.asarray(self.spans, dtype=np.int64).reshape(-1, 2)
        pair = [np.full(len(a), k, dtype=np.int64) for k, a in enumerate(self.a)]
        return FlowPoints(
            sp[:, 0].copy(),
            sp[:, 1].copy(),
            np.concatenate(pair) if pair else np.empty(0, dtype=np.int64),
            np.concatenate(self.a) if self.a else np.empty((0, 3)),
            np.concatenate(self.b) if self.b else np.empty((0, 3)),
        )


def _track(
    prev: npt.NDArray[np.uint8], img: npt.NDArray[np.uint8], pts: FloatArray, levels: int
) -> tuple[BoolArray, FloatArray]:
    nxt, status, _ = cv2.calcOpticalFlowPyrLK(
        prev,
        img,
        pts.astype(np.float32).reshape(-1, 1, 2),
        None,
        winSize=(LK_WINDOW, LK_WINDOW),
        maxLevel=levels,
        criteria=LK_CRITERIA,
    )
    p1 = np.asarray(nxt, dtype=np.float64).reshape(-1, 2)
    h, w = img.shape
    ok = (status.ravel() == 1) & (p1[:, 0] >= 0) & (p1[:, 1] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] <= h - 1)
    return ok, p1


def refine_mount(
    flow: FlowPoints,
    head_rot_a: FloatArray,
    head_rot_b: FloatArray,
    head_shift: FloatArray,
    mount: FloatArray,
    *,
    focal_px: float,
    offset_m: FloatArray | None = None,
    max_evaluations: int = 200,
    min_depth_m: float = MIN_SCENE_DEPTH_M,
) -> tuple[FloatArray, FloatArray, float]:
    """The mount rotation (and the camera's offset in the head body) that best explains the feature tracks.

    For each frame pair, the head's rotation ``head_rot_a[k]^T head_rot_b[k]`` (3x3 per pair,
    from the tracker at the aligned frame times) and its displacement ``head_shift[k]``
    (head frame ``a`` coordinates) predict the camera's motion through the mount ``(R, p)``:
    ``ΔR_C = R^T ΔR_H R`` and ``t = R^T (shift + (ΔR_H - I) p)``. A static point seen along
    ``a`` at distance ``1 / ρ`` is then seen along ``c = ΔR_C b ∝ a - ρ t``: off the epipolar
    plane of ``a`` and ``t`` only by noise, and within it moved away from the epipole by a
    parallax between 0 and ``|t| / min_depth_m`` (in front of the camera, no nearer than
    ``min_depth_m``). The residual is ``c x a - ρ (c x t)`` with the best ``ρ`` in that range
    (two components, in the tangent plane of ``a``): the angle off the epipolar plane where
    the parallax fits, and the rotation-only residual ``c x a`` as ``t`` vanishes. The plain
    epipolar residual (the angle off the plane alone) is blind to the length of ``t`` and
    undefined at ``t = 0``: a fit could move the offset to where some pairs' predicted
    translations shrink to a millimetre, turn their planes freely to fit their noise, and
    stop there degrees off (seen on a simulated session: 2.4°). Bounding the parallax removes
    that way out, and the pairs in which the camera barely moves still constrain the rotation.
    The residuals are minimised with a Huber loss (moving objects are outliers; a plain
    least-squares fit is pulled a degree off by them), starting from ``mount`` and ``offset_m``
    (default 0). So the camera's translation, which biases a rotation-only fit by a degree or
    more, is accounted for without knowing the scene's depth. Returns
    ``(R, p, rms inlier residual in pixels)``.
    """
    from scipy.optimize import least_squares

    d_head = np.einsum("kji,kjl->kil", head_rot_a, head_rot_b)
    d_minus = d_head - np.eye(3)
    pair = flow.pair
    # Components as rows (3, n): the arithmetic below runs on contiguous vectors.
    a, b = np.ascontiguousarray(flow.a.T), np.ascontiguousarray(flow.b.T)
    u1, u2 = (np.ascontiguousarray(u.T) for u in _tangent_basis(flow.a))
    rho_max = 1.0 / min_depth_m

    def residuals(x: FloatArray) -> FloatArray:
        rm = mount @ _skew_exp(x[:3])
        m = np.matmul(np.matmul(rm.T, d_head), rm).reshape(-1, 9).T[:, pair]  # ΔR_C of each point's pair
        t = ((head_shift + d_minus @ x[3:]) @ rm).T[:, pair]
        c = np.stack([m[0] * b[0] + m[1] * b[1] + m[2] * b[2], m[3] * b[0] + m[4] * b[1] + m[5] * b[2],
                      m[6] * b[0] + m[7] * b[1] + m[8] * b[2]])  # fmt: skip
        ca, ct = _cross3(c, a), _cross3(c, t)
        # The inverse depth that fits best, within [0, rho_max].
        rho = np.clip(_dot3(ca, ct) / (_dot3(ct, ct) + 1e-300), 0.0, rho_max)
        e = ca - rho * ct
        out: FloatArray = np.concatenate([_dot3(e, u1), _dot3(e, u2)])
        return out

    k = 2.0 / focal_px
    x0 = np.concatenate([np.zeros(3), np.zeros(3) if offset_m is None else np.asarray(offset_m, dtype=np.float64)])
    # Scales: a hundredth of a radian and two centimetres move the residuals about equally. The
    # tolerances stop within a few hundredths of a degree of the optimum, well inside the noise.
    fit = least_squares(
        residuals,
        x0,
        loss="huber",
        f_scale=k,
        x_scale=[0.01, 0.01, 0.01, 0.02, 0.02, 0.02],
        ftol=1e-5,
        xtol=1e-5,
        max_nfev=max_evaluations,
    )
    r = np.asarray(fit.fun).reshape(2, -1)
    err = np.sqrt(np.sum(r * r, axis=0))
    inl = err <= 1.5 * k
    rms = float(np.sqrt(np.mean(err[inl] ** 2)) * focal_px) if inl.any() else float("nan")
    return mount @ _skew_exp(fit.x[:3]), np.asarray(fit.x[3:], dtype=np.float64), rms


def _cross3(u: FloatArray, v: FloatArray) -> FloatArray:
    """Cross products of vectors stored as the columns of (3, n) arrays."""
    out: FloatArray = np.stack([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])
    return out


def _dot3(u: FloatArray, v: FloatArray) -> FloatArray:
    """Dot products of vectors stored as the columns of (3, n) arrays."""
    out: FloatArray = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    return out


def _tangent_basis(v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors perpendicular to each unit vector ``v`` (n, 3) and to each other."""
    ref = np.zeros_like(v)
    ref[np.abs(v[:, 0]) < 0.9, 0] = 1.0
    ref[np.abs(v[:, 0]) >= 0.9, 1] = 1.0
    u1 = _cross(v, ref)
    u1 /= np.sqrt(np.sum(u1 * u1, axis=1, keepdims=True))
    return u1, _cross(v, u1)


def _skew_exp(v: FloatArray) -> FloatArray:
    out: FloatArray = Rotation.from_rotvec(v).as_matrix()
    return out

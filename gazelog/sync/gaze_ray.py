"""The gaze ray in the world: each gaze sample through the head pose and the camera mount.

A head-mounted tracker gives gaze in its world camera: a 3-D gaze point (Pupil's
``gaze_point_3d``, in the camera's optical frame) or, for 2-D gaze, an image position. The
ray starts at the camera (the head pose at the sample's time composed with the camera's
offset in the head body) and points along the gaze direction rotated into the world by the
head orientation and the fitted mount rotation. Samples where the head is not tracked (a gap
longer than :data:`MAX_HEAD_GAP_NS` around them) or where the gaze has no direction are left
out: a ray is never made up.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.formats.mcap_io import CameraIntrinsics
from gazelog.frames import slerp

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

#: A gaze sample needs a head pose no further than this on each side (two frames at 120 Hz, plus slack).
MAX_HEAD_GAP_NS = 50_000_000
RAY_COLUMNS = ("confidence", "origin_x_m", "origin_y_m", "origin_z_m", "direction_x", "direction_y", "direction_z")


def camera_directions(cols: Mapping[str, Any], intrinsics: CameraIntrinsics | None) -> FloatArray:
    """Unit gaze directions in the camera's optical frame (NaN rows where there is none)."""
    p = np.column_stack([np.asarray(cols[k], dtype=np.float64) for k in ("point_x_m", "point_y_m", "point_z_m")])
    norm = np.linalg.norm(p, axis=1)
    d = p / np.where(norm > 0, norm, np.nan)[:, None]
    missing = ~np.isfinite(d).all(axis=1)
    if missing.any() and intrinsics is not None:
        nx = np.asarray(cols["norm_x"], dtype=np.float64)[missing]
        ny = np.asarray(cols["norm_y"], dtype=np.float64)[missing]
        px = np.column_stack([nx * intrinsics.width_px, (1.0 - ny) * intrinsics.height_px])
        k = np.array(intrinsics.camera_matrix, dtype=np.float64)
        dist = np.array(intrinsics.distortion, dtype=np.float64)
        ok = np.isfinite(px).all(axis=1)
        und = np.full((len(px), 2), np.nan)
        if ok.any():
            pts = px[ok].reshape(-1, 1, 2)
            if intrinsics.distortion_model == "equidistant":
                res = cv2.fisheye.undistortPoints(pts, k, dist[:4].reshape(4, 1))
            else:
                res = cv2.undistortPoints(pts, k, dist)
            und[ok] = res.reshape(-1, 2)
        rays = np.column_stack([und, np.ones(len(und))])
        d[missing] = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    return d


def _head_at(t: IntArray, head_t: IntArray, head_cols: Mapping[str, Any]) -> tuple[FloatArray, FloatArray, Any]:
    """Head positions and quaternions at ``t`` and which of ``t`` are tracked."""
    i = np.searchsorted(head_t, t, side="right")
    inside = (i > 0) & (i < len(head_t))
    ic = np.clip(i, 1, max(len(head_t) - 1, 1))
    ok = inside & (t - head_t[ic - 1] <= MAX_HEAD_GAP_NS) & (head_t[ic] - t <= MAX_HEAD_GAP_NS)
    tt = t[ok]
    pos = np.column_stack(
        [np.interp(tt, head_t, np.asarray(head_cols[k], dtype=np.float64)) for k in ("x_m", "y_m", "z_m")]
    )
    q_src = np.column_stack([np.asarray(head_cols[k], dtype=np.float64) for k in ("qx", "qy", "qz", "qw")])
    q = slerp(head_t, q_src, tt) if len(tt) else np.empty((0, 4))
    return pos, q, ok


def gaze_rays(
    gaze_t: IntArray,
    gaze_cols: Mapping[str, Any],
    head_t: IntArray,
    head_cols: Mapping[str, Any],
    *,
    mount_q_xyzw: Sequence[float],
    camera_offset_m: Sequence[float],
    intrinsics: CameraIntrinsics | None,
) -> tuple[IntArray, dict[str, FloatArray]]:
    """Times and ``gaze_ray`` columns (world frame) of the gaze samples that have a ray."""
    gaze_t = np.asarray(gaze_t, dtype=np.int64)
    head_t = np.asarray(head_t, dtype=np.int64)
    d_cam = camera_directions(gaze_cols, intrinsics)
    has_dir: npt.NDArray[np.bool_] = np.asarray(np.isfinite(d_cam).all(axis=1), dtype=np.bool_)
    if len(head_t) < 2:
        return np.empty(0, dtype=np.int64), {k: np.empty(0) for k in RAY_COLUMNS}
    pos, q, tracked = _head_at(gaze_t, head_t, head_cols)
    keep_tracked: npt.NDArray[np.bool_] = has_dir[np.asarray(tracked, dtype=np.bool_)]
    head_rot = Rotation.from_quat(q[keep_tracked]) if keep_tracked.any() else None
    t_out = gaze_t[tracked][keep_tracked]
    if head_rot is None:
        return np.empty(0, dtype=np.int64), {k: np.empty(0) for k in RAY_COLUMNS}
    mount = Rotation.from_quat(np.asarray(mount_q_xyzw, dtype=np.float64))
    origin = pos[keep_tracked] + head_rot.apply(np.asarray(camera_offset_m, dtype=np.float64))
    direction = (head_rot * mount).apply(d_cam[tracked][keep_tracked])
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    conf = np.asarray(gaze_cols["confidence"], dtype=np.float64)[tracked][keep_tracked]
    cols = {
        "confidence": conf,
        "origin_x_m": origin[:, 0],
        "origin_y_m": origin[:, 1],
        "origin_z_m": origin[:, 2],
        "direction_x": direction[:, 0],
        "direction_y": direction[:, 1],
        "direction_z": direction[:, 2],
    }
    return t_out, cols

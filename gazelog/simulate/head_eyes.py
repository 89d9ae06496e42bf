"""Head orientation, eyes and world camera of a participant, from the point of regard.

The head turns towards where the eyes look, later and less (paper III-A, Fig. 4: "the eyes
switch fixation sooner than the head moves"): its yaw and pitch are a delayed, low-passed
fraction of the gaze direction's. The two eyes look at the point of regard from their places
in the head; the world camera is fixed to the head by its mount.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.simulate import scene as S
from gazelog.simulate.camera import BODY_TO_OPTICAL
from gazelog.simulate.kinematics import first_order_lag, smooth_noise
from gazelog.simulate.params import SIM_RATE_HZ, MotionParams, MountParams

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class CameraMount:
    """The world camera's optical frame relative to the head body (X forward, Y left, Z up)."""

    p_m: FloatArray
    q_xyzw: FloatArray

    @classmethod
    def sample(cls, params: MountParams, rng: np.random.Generator) -> CameraMount:
        p = np.asarray(params.offset_m) + rng.normal(0.0, params.offset_jitter_m, 3)
        pitch = np.radians(rng.uniform(*params.pitch_down_deg))
        yaw, roll = np.radians(rng.normal(0.0, params.yaw_roll_jitter_deg, 2))
        # Columns of BODY_TO_OPTICAL.T are the camera axes in body coordinates; then tilt down
        # (a positive rotation about the body's Y axis points X forward towards -Z).
        tilt = Rotation.from_euler("ZYX", [yaw, pitch, roll])
        rot = tilt * Rotation.from_matrix(BODY_TO_OPTICAL.T)
        return cls(p, rot.as_quat())


def head_orientation(
    who: int, heads_p: FloatArray, gaze_point: FloatArray, params: MotionParams, rng: np.random.Generator
) -> FloatArray:
    """Head quaternions (n, 4) following the gaze: yaw/pitch = lagged gain x gaze yaw/pitch."""
    side = S.SIDES[who]
    d = gaze_point - heads_p
    yaw = np.unwrap(np.arctan2(d[:, 1], d[:, 0]) - side.yaw_rad)
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    pitch = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    dt = 1.0 / SIM_RATE_HZ
    max_yaw, max_pitch = np.radians(params.eye_in_head_max_yaw_deg), np.radians(params.eye_in_head_max_pitch_deg)
    head_yaw = np.sign(yaw) * np.maximum(params.head_yaw_gain * np.abs(yaw), np.abs(yaw) - max_yaw)
    head_pitch = np.sign(pitch) * np.maximum(params.head_pitch_gain * np.abs(pitch), np.abs(pitch) - max_pitch)
    target = np.stack([head_yaw, head_pitch - np.radians(params.head_rest_pitch_down_deg)], axis=1)
    lagged = first_order_lag(target, dt, params.head_tau_s, params.head_delay_s)
    roll = smooth_noise(rng, len(d), 1, params.head_roll_sd_rad, 241)[:, 0]
    rot = Rotation.from_euler("ZYX", np.stack([side.yaw_rad + lagged[:, 0], -lagged[:, 1], roll], axis=1))
    return np.asarray(rot.as_quat(), dtype=np.float64)


def eye_positions(heads_p: FloatArray, heads_q: FloatArray) -> FloatArray:
    """Right (eye0) and left (eye1) eye centres in the world, (n, 2, 3)."""
    rot = Rotation.from_quat(heads_q)
    right = heads_p + rot.apply([0.0, -S.EYE_HALF_IPD_M, 0.0])
    left = heads_p + rot.apply([0.0, S.EYE_HALF_IPD_M, 0.0])
    return np.stack([right, left], axis=1)


def eye_directions_head(heads_q: FloatArray, eyes: FloatArray, gaze_point: FloatArray) -> FloatArray:
    """Each eye's unit gaze direction in the head frame, (n, 2, 3)."""
    inv = Rotation.from_quat(heads_q).inv()
    out = np.empty_like(eyes)
    for e in (0, 1):
        d = gaze_point - eyes[:, e]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        out[:, e] = inv.apply(d)
    return out


def camera_poses(heads_p: FloatArray, heads_q: FloatArray, mount: CameraMount) -> tuple[FloatArray, FloatArray]:
    """World poses (p, q) of the camera's optical frame: head pose composed with the mount."""
    rot = Rotation.from_quat(heads_q)
    p = heads_p + rot.apply(mount.p_m)
    q = (rot * Rotation.from_quat(mount.q_xyzw)).as_quat()
    return p, np.asarray(q, dtype=np.float64)

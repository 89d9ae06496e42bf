"""The Pupil Core eye cameras and the pupil datums their detectors report.

From an eye's gaze direction (head frame) this builds what Capture 3.x records per eye frame:
the "2d c++" detector's ellipse and pye3d's 3-D eye model (``circle_3d``, ``sphere``,
``theta``/``phi``, ``diameter_3d``), through a fixed model of where each eye camera sits. The
numbers are Capture's defaults where it has them and are documented beside each constant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


#: Pupil Cam2 (200 Hz) eye images: 192x192 px, and Capture's default intrinsics for them
#: (``camera_models.py``: focal length 283 px, principal point at the centre, which pye3d assumes).
EYE_IMAGE_SIZE_PX = 192
EYE_FOCAL_PX = 282.976877
#: pye3d's fixed eyeball radius, mm.
EYE_SPHERE_RADIUS_MM = 10.392304845413264
#: Eyeball centre in each eye camera's frame (x right and y down in the image, z along the
#: optical axis), mm. Pupil Core mounts the eye0 camera upside down, so the same physical
#: placement shows up with the y sign flipped; straight-ahead gaze lands near the image centre.
EYE_SPHERE_CENTER_MM = ((2.0, -3.0, 35.0), (2.0, 3.0, 35.0))
#: The eye cameras sit below, in front of and to the temple side of the eye, looking back up at
#: it: the optical axis points backwards, rises by the elevation and turns nasally by the yaw.
EYE_CAMERA_ELEVATION_DEG = 25.0
EYE_CAMERA_YAW_DEG = 20.0
#: The cornea magnifies the pupil the camera sees (the entrance pupil) by about this factor.
#: The ellipses show the entrance pupil; pye3d's refraction-corrected ``circle_3d`` the true one.
ENTRANCE_PUPIL_MAGNIFICATION = 1.13
METHOD_2D = "2d c++"
METHOD_3D = "pye3d 0.3.0 real-time"
#: Below this 2d confidence pye3d searches the image itself and reports 0.6 x its own confidence.
PYE3D_SWIRSKI_THRESHOLD = 0.7
#: 2d detector noise at full confidence (ellipse centre px, axes px, angle deg); it grows
#: ninefold as the confidence drops to zero (blinks give poor ellipses).
ELLIPSE_NOISE = (0.15, 0.25, 2.0)


def eye_camera_rotation(eye_id: int) -> FloatArray:
    """Rotation taking head-frame vectors (X forward, Y left, Z up) into eye camera ``eye_id``'s frame."""
    el, yaw = math.radians(EYE_CAMERA_ELEVATION_DEG), math.radians(EYE_CAMERA_YAW_DEG)
    nasal = 1.0 if eye_id == 0 else -1.0  # the right eye (eye0) has the nose on its left, +Y
    z = np.array([-math.cos(el) * math.cos(yaw), nasal * math.cos(el) * math.sin(yaw), math.sin(el)])
    y = np.array([0.0, 0.0, -1.0]) + math.sin(el) * z  # head-down, made orthogonal to z
    y /= np.linalg.norm(y)
    rot = np.stack([np.cross(y, z), y, z])
    return rot * np.array([[-1.0], [-1.0], [1.0]]) if eye_id == 0 else rot


def project_circle(
    center: FloatArray, normal: FloatArray, radius: FloatArray, focal: float = EYE_FOCAL_PX
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Image ellipses of 3-D circles (n, 3), (n, 3), (n,) seen by an eye camera, as Pupil reports them.

    Returns the centre (n, 2) in pixels, the full axes (n, 2) as (minor, major) and the angle
    (n,) in degrees in [0, 180) of the minor axis, image y pointing down (OpenCV's rotated
    rectangle, which is what the 2d detector and pye3d give).
    """
    c, n, r = np.asarray(center), np.asarray(normal), np.asarray(radius)
    # The rays p = (u, v, f) through the circle satisfy p^T M p = 0 (intersect the ray with the
    # circle's plane, then ask for distance r from the centre).
    cn = np.einsum("ij,ij->i", c, n)[:, None, None]
    k = (np.einsum("ij,ij->i", c, c) - r**2)[:, None, None]
    nc = n[:, :, None] * c[:, None, :]
    m = cn**2 * np.eye(3) - cn * (nc + nc.transpose(0, 2, 1)) + k * (n[:, :, None] * n[:, None, :])
    m *= np.where(m[:, 0, 0] + m[:, 1, 1] < 0, -1.0, 1.0)[:, None, None]
    a, b, cc = m[:, 0, 0], 2 * m[:, 0, 1], m[:, 1, 1]
    d, e, f0 = 2 * focal * m[:, 0, 2], 2 * focal * m[:, 1, 2], focal**2 * m[:, 2, 2]
    det = 4 * a * cc - b**2
    u0, v0 = (b * e - 2 * cc * d) / det, (b * d - 2 * a * e) / det
    f_centre = f0 + (d * u0 + e * v0) / 2
    half = np.hypot((a - cc) / 2, b / 2)
    lam_min, lam_max = (a + cc) / 2 - half, (a + cc) / 2 + half
    with np.errstate(invalid="ignore", divide="ignore"):
        # A circle seen edge-on or from behind projects to no ellipse: NaN, handled by the caller.
        sq = np.stack([-f_centre / lam_max, -f_centre / lam_min], axis=1)
        axes = 2 * np.sqrt(np.where(sq > 0, sq, np.nan))
    angle = np.degrees(np.arctan2(lam_max - a, b / 2)) % 180.0
    centre_px = np.stack([u0, v0], axis=1) + EYE_IMAGE_SIZE_PX / 2
    return centre_px, axes, angle


def _tuples(a: npt.ArrayLike) -> list[tuple[float, ...]]:
    return [tuple(row) for row in np.asarray(a, dtype=np.float64).tolist()]


def _floats(a: npt.ArrayLike) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=np.float64).tolist()]


@dataclass(frozen=True)
class EyeDatums:
    """The 2d and pye3d pupil datums of one eye's frames, built on demand (they are many)."""

    eye_id: int
    t: list[float]
    conf_2d: list[float]
    center_2d: list[tuple[float, ...]]
    axes_2d: list[tuple[float, ...]]
    angle_2d: list[float]
    conf_3d: list[float]
    center_3d: list[tuple[float, ...]]
    axes_3d: list[tuple[float, ...]]
    angle_3d: list[float]
    circle_center: list[tuple[float, ...]]
    circle_normal: list[tuple[float, ...]]
    diameter_3d: list[float]
    theta: list[float]
    phi: list[float]
    model_confidence: list[float]

    def datum_2d(self, i: int) -> dict[str, Any]:
        cx, cy = self.center_2d[i]
        return {
            "id": self.eye_id,
            "topic": f"pupil.{self.eye_id}.2d",
            "method": METHOD_2D,
            "norm_pos": (cx / EYE_IMAGE_SIZE_PX, 1.0 - cy / EYE_IMAGE_SIZE_PX),
            "diameter": self.axes_2d[i][1],
            "confidence": self.conf_2d[i],
            "timestamp": self.t[i],
            "ellipse": {"axes": self.axes_2d[i], "angle": self.angle_2d[i], "center": self.center_2d[i]},
        }

    def datum_3d(self, i: int) -> dict[str, Any]:
        sphere = EYE_SPHERE_CENTER_MM[self.eye_id]
        scale = EYE_FOCAL_PX / sphere[2]
        cx, cy = self.center_3d[i]
        return {
            "id": self.eye_id,
            "topic": f"pupil.{self.eye_id}.3d",
            "method": METHOD_3D,
            "norm_pos": (cx / EYE_IMAGE_SIZE_PX, 1.0 - cy / EYE_IMAGE_SIZE_PX),
            "diameter": self.axes_3d[i][1],
            "confidence": self.conf_3d[i],
            "timestamp": self.t[i],
            "sphere": {"center": sphere, "radius": EYE_SPHERE_RADIUS_MM},
            "projected_sphere": {
                "center": (scale * sphere[0] + EYE_IMAGE_SIZE_PX / 2, scale * sphere[1] + EYE_IMAGE_SIZE_PX / 2),
                "axes": (2 * scale * EYE_SPHERE_RADIUS_MM, 2 * scale * EYE_SPHERE_RADIUS_MM),
                "angle": 0.0,
            },
            "circle_3d": {
                "center": self.circle_center[i],
                "normal": self.circle_normal[i],
                "radius": self.diameter_3d[i] / 2,
            },
            "diameter_3d": self.diameter_3d[i],
            "ellipse": {"center": self.center_3d[i], "axes": self.axes_3d[i], "angle": self.angle_3d[i]},
            "location": self.center_3d[i],
            "model_confidence": self.model_confidence[i],
            "theta": self.theta[i],
            "phi": self.phi[i],
        }


def eye_datums(
    eye_id: int,
    t_s: npt.ArrayLike,
    dir_head: npt.ArrayLike,
    diameter_mm: npt.ArrayLike,
    confidence: npt.ArrayLike,
    *,
    rng: np.random.Generator,
) -> EyeDatums:
    """Pupil datums for eye frames at ``t_s`` with gaze directions ``dir_head`` (n, 3), head frame."""
    t = np.asarray(t_s, dtype=np.float64)
    conf = np.asarray(confidence, dtype=np.float64)
    n = len(t)
    normal = np.asarray(dir_head, dtype=np.float64).reshape(n, 3) @ eye_camera_rotation(eye_id).T
    diam = np.asarray(diameter_mm, dtype=np.float64)
    centre = np.asarray(EYE_SPHERE_CENTER_MM[eye_id]) + EYE_SPHERE_RADIUS_MM * normal
    c3, ax3, ang3 = project_circle(centre, normal, diam / 2 * ENTRANCE_PUPIL_MAGNIFICATION)
    # An eye turned so far that its camera sees the pupil edge-on or not at all: the detectors
    # find no pupil (confidence near 0) and report a thin ellipse at the pupil's projection.
    hidden = ~np.isfinite(ax3).all(axis=1) | ~np.isfinite(c3).all(axis=1)
    if hidden.any():
        z = np.maximum(centre[hidden, 2], 1.0)
        c3[hidden] = EYE_FOCAL_PX * centre[hidden, :2] / z[:, None] + EYE_IMAGE_SIZE_PX / 2
        major = EYE_FOCAL_PX * diam[hidden] / z
        ax3[hidden] = np.stack([np.full(len(z), 1.0), np.maximum(major, 1.0)], axis=1)
        ang3[hidden] = 0.0
        conf = conf.copy()
        conf[hidden] = np.minimum(conf[hidden], 0.05)
    grow = (1.0 + 8.0 * (1.0 - conf))[:, None]
    # The C++ detector works in single precision; its values show float32 steps.
    c2 = (c3 + rng.normal(0.0, ELLIPSE_NOISE[0], (n, 2)) * grow).astype(np.float32)
    ax2 = np.sort(np.abs(ax3 + rng.normal(0.0, ELLIPSE_NOISE[1], (n, 2)) * grow), axis=1).astype(np.float32)
    ang2 = ((ang3 + rng.normal(0.0, ELLIPSE_NOISE[2], n) * grow[:, 0]) % 180.0).astype(np.float32)
    theta = np.arccos(np.clip(normal[:, 1], -1.0, 1.0))
    phi = np.arctan2(normal[:, 2], normal[:, 0])
    # pye3d's plausibility check: 0.1 when an output leaves its physiological range.
    sx, sy, sz = EYE_SPHERE_CENTER_MM[eye_id]
    in_range = (
        (np.abs(np.degrees(phi) + 90.0) <= 90.0)
        & (np.abs(np.degrees(theta) - 90.0) <= 80.0)
        & (diam >= 1.0)
        & (diam <= 9.0)
        & (abs(sx) <= 15 and abs(sy) <= 10 and 15 <= sz <= 75)
    )
    return EyeDatums(
        eye_id=eye_id,
        t=_floats(t),
        conf_2d=_floats(conf),
        center_2d=_tuples(c2),
        axes_2d=_tuples(ax2),
        angle_2d=_floats(ang2),
        conf_3d=_floats(np.where(conf > PYE3D_SWIRSKI_THRESHOLD, conf, 0.6 * conf)),
        center_3d=_tuples(c3),
        axes_3d=_tuples(ax3),
        angle_3d=_floats(ang3),
        circle_center=_tuples(centre),
        circle_normal=_tuples(normal),
        diameter_3d=_floats(diam),
        theta=_floats(theta),
        phi=_floats(phi),
        model_confidence=_floats(np.where(in_range, 1.0, 0.1)),
    )

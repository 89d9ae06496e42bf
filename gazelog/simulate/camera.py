"""The Pupil Core world camera: intrinsics, lens distortion and projection.

Camera coordinates are Pupil's (the OpenCV optical frame): X right, Y down, Z forward. Pixel
coordinates have their origin at the top-left corner; Pupil's ``norm_pos`` has its origin at
the bottom-left (``x = u / width``, ``y = 1 - v / height``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Head-body axes (X forward, Y left, Z up) written in camera axes (X right, Y down, Z forward):
#: row i of this matrix is camera axis i in body coordinates, so ``v_cam = BODY_TO_OPTICAL @ v_body``.
BODY_TO_OPTICAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
#: The largest undistorted radius (tan of the angle off the optical axis) the lens model is used
#: at: 1.8, about 61 degrees, well outside the image's corners (about 52 degrees).
MAX_UNDISTORTED_RADIUS = 1.8


@dataclass(frozen=True)
class WorldCamera:
    """A pinhole camera with OpenCV radial-tangential distortion (k1, k2, p1, p2, k3)."""

    width_px: int = 640
    height_px: int = 480
    #: fx, fy, cx, cy. About 76 degrees horizontal field of view, like Pupil Cam1 at 640x480.
    focal_px: tuple[float, float] = (410.0, 409.0)
    centre_px: tuple[float, float] = (322.4, 238.1)
    dist_coefs: tuple[float, float, float, float, float] = (-0.29, 0.092, 0.0004, -0.0003, -0.012)
    _k: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        k = np.array(
            [[self.focal_px[0], 0.0, self.centre_px[0]], [0.0, self.focal_px[1], self.centre_px[1]], [0.0, 0.0, 1.0]]
        )
        object.__setattr__(self, "_k", k)

    @property
    def camera_matrix(self) -> FloatArray:
        return self._k.copy()

    @property
    def size(self) -> tuple[int, int]:
        return (self.width_px, self.height_px)

    def project(self, points_cam: npt.ArrayLike) -> FloatArray:
        """Distorted pixel coordinates (n, 2) of camera-frame points (n, 3); NaN where ``z <= 1 cm``.

        The OpenCV radial-tangential model. Beyond :data:`MAX_UNDISTORTED_RADIUS` (far outside
        the image) the radial polynomial would fold back, so there the radial factor is held at
        its value at that radius: positions stay monotonic for gaze that leaves the image.
        """
        pts = np.asarray(points_cam, dtype=np.float64).reshape(-1, 3)
        out = np.full((len(pts), 2), np.nan)
        front = pts[:, 2] > 0.01
        x = pts[front, 0] / pts[front, 2]
        y = pts[front, 1] / pts[front, 2]
        k1, k2, p1, p2, k3 = self.dist_coefs
        r2 = np.minimum(x * x + y * y, MAX_UNDISTORTED_RADIUS**2)
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        out[front, 0] = self.focal_px[0] * xd + self.centre_px[0]
        out[front, 1] = self.focal_px[1] * yd + self.centre_px[1]
        return out

    def norm_pos(self, px: npt.ArrayLike) -> FloatArray:
        """Pupil's normalised image position (origin bottom-left) of pixel coordinates."""
        a = np.asarray(px, dtype=np.float64).reshape(-1, 2)
        return np.stack([a[:, 0] / self.width_px, 1.0 - a[:, 1] / self.height_px], axis=1)

    def undistort_px(self, px: npt.ArrayLike) -> FloatArray:
        """Ideal (undistorted) pixel positions of distorted pixels, through the same camera matrix."""
        a = np.asarray(px, dtype=np.float64).reshape(-1, 1, 2)
        und = cv2.undistortImagePoints(
            a,
            self._k,
            np.asarray(self.dist_coefs),
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9),
        )
        return np.asarray(und, dtype=np.float64).reshape(-1, 2)

    def pupil_intrinsics(self) -> dict[str, Any]:
        """The ``world.intrinsics`` msgpack object Pupil Capture writes (version 1, one resolution)."""
        return {
            "version": 1,
            str(self.size): {
                "camera_matrix": self._k.tolist(),
                "dist_coefs": [list(self.dist_coefs)],
                "resolution": [self.width_px, self.height_px],
                "cam_type": "radial",
            },
        }

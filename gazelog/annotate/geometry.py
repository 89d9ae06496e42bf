"""How far a gaze ray passes from a target shape, as an angle seen from the ray's origin.

Every function takes ``n`` rays (origins ``o`` and unit directions ``d``, ``(n, 3)``) and the
target's placement at the same ``n`` instants (centres ``c`` ``(n, 3)`` and, for boxes and
planes, orientations ``q`` ``(n, 4)`` xyzw), and returns a :class:`RayHit`:

* ``angle_deg``: 0 when the ray hits the shape, else the angle between the ray and the
  direction to the shape's point nearest the ray (NaN where the target is behind the origin
  or not placed);
* ``centre_deg``: the angle between the ray and the direction to the shape's centre;
* ``radius_deg``: the angle the shape's bounding sphere subtends (how big it looks);
* ``depth_m``: distance along the ray to the hit or to the nearest point.

The labeller ranks hits by how centrally they hit (``centre_deg / radius_deg``), so a small
target fixated at its centre beats a big one grazed at its edge.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from gazelog.frames import rotate_vectors

FloatArray = npt.NDArray[np.float64]

#: Rays are lines from the origin forwards: points closer than this along the ray are "behind".
_MIN_DEPTH_M = 0.05
_CLOSEST_POINT_ITERATIONS = 4


class RayHit(NamedTuple):
    angle_deg: FloatArray
    centre_deg: FloatArray
    radius_deg: FloatArray
    depth_m: FloatArray


def _angle_deg(d: FloatArray, v: FloatArray) -> FloatArray:
    """Angle between unit rows ``d`` and arbitrary rows ``v`` (atan2: exact near 0°)."""
    cross = np.linalg.norm(np.cross(d, v), axis=1)
    dot = np.einsum("ij,ij->i", d, v)
    return np.asarray(np.degrees(np.arctan2(cross, dot)), dtype=np.float64)


def _finish(
    o: FloatArray, d: FloatArray, c: FloatArray, *, bound_m: float, angle: FloatArray, depth: FloatArray
) -> RayHit:
    to_c = c - o
    dist = np.linalg.norm(to_c, axis=1)
    centre = _angle_deg(d, to_c)
    radius = np.degrees(np.arcsin(np.clip(bound_m / np.maximum(dist, 1e-9), 0.0, 1.0)))
    behind = ~(depth > _MIN_DEPTH_M)
    angle = np.where(behind, np.nan, angle)
    return RayHit(angle, centre, np.asarray(radius, dtype=np.float64), np.where(behind, np.nan, depth))


def sphere(o: FloatArray, d: FloatArray, c: FloatArray, radius_m: float) -> RayHit:
    to_c = c - o
    along = np.einsum("ij,ij->i", to_c, d)
    dist = np.linalg.norm(to_c, axis=1)
    centre = _angle_deg(d, to_c)
    half = np.degrees(np.arcsin(np.clip(radius_m / np.maximum(dist, 1e-9), 0.0, 1.0)))
    inside = dist <= radius_m
    angle = np.where(inside, 0.0, np.maximum(centre - half, 0.0))
    perp2 = np.maximum(dist**2 - along**2, 0.0)
    entry = along - np.sqrt(np.maximum(radius_m**2 - perp2, 0.0))
    depth = np.where(angle == 0.0, np.where(inside, 0.0, entry), along)
    # A sphere around the origin (the viewer's own head) is never "in front": depth 0 marks it behind.
    return _finish(o, d, c, bound_m=radius_m, angle=angle, depth=np.where(inside, 0.0, depth))


def box(o: FloatArray, d: FloatArray, c: FloatArray, q: FloatArray, size_m: tuple[float, float, float]) -> RayHit:
    """An oriented box of full edge lengths ``size_m`` along its local x, y, z."""
    half = np.asarray(size_m, dtype=np.float64) / 2.0
    q_inv = q * np.array([-1.0, -1.0, -1.0, 1.0])
    lo = rotate_vectors(q_inv, o - c)
    ld = rotate_vectors(q_inv, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / ld
        t1 = (-half - lo) * inv
        t2 = (half - lo) * inv
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    hit = (t_near <= t_far) & (t_far > _MIN_DEPTH_M)
    # Nearest point of the box to the ray: alternate projecting onto the ray and clamping into the box.
    s = np.maximum(np.einsum("ij,ij->i", -lo, ld), _MIN_DEPTH_M)
    for _ in range(_CLOSEST_POINT_ITERATIONS):
        p = np.clip(lo + s[:, None] * ld, -half, half)
        s = np.maximum(np.einsum("ij,ij->i", p - lo, ld), _MIN_DEPTH_M)
    miss_angle = _angle_deg(ld, p - lo)
    angle = np.where(hit, 0.0, miss_angle)
    depth = np.where(hit, np.maximum(t_near, 0.0), s)
    return _finish(o, d, c, bound_m=float(np.linalg.norm(half)), angle=angle, depth=depth)


def plane(o: FloatArray, d: FloatArray, c: FloatArray, q: FloatArray, size_m: tuple[float, float]) -> RayHit:
    """A rectangle of full size ``size_m`` in its local x-y plane (normal: local +z), seen from either side."""
    half = np.array([size_m[0] / 2.0, size_m[1] / 2.0, 0.0])
    q_inv = q * np.array([-1.0, -1.0, -1.0, 1.0])
    lo = rotate_vectors(q_inv, o - c)
    ld = rotate_vectors(q_inv, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -lo[:, 2] / ld[:, 2]
    on_plane = lo + np.where(np.isfinite(t), t, 0.0)[:, None] * ld
    inside = (np.abs(on_plane[:, 0]) <= half[0]) & (np.abs(on_plane[:, 1]) <= half[1])
    hit = np.isfinite(t) & (t > _MIN_DEPTH_M) & inside
    s = np.where(np.isfinite(t) & (t > _MIN_DEPTH_M), t, np.maximum(np.einsum("ij,ij->i", -lo, ld), _MIN_DEPTH_M))
    for _ in range(_CLOSEST_POINT_ITERATIONS):
        p = np.clip(lo + s[:, None] * ld, -half, half)
        s = np.maximum(np.einsum("ij,ij->i", p - lo, ld), _MIN_DEPTH_M)
    angle = np.where(hit, 0.0, _angle_deg(ld, p - lo))
    depth = np.where(hit, t, s)
    return _finish(o, d, c, bound_m=float(np.linalg.norm(half)), angle=angle, depth=depth)

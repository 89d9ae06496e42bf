"""A lens rasteriser: flat-shaded geometry and textured planes drawn with OpenCV as a distorting camera sees them.

:class:`LensRaster` draws into two targets, the image at full and at half resolution, through the lens
model of a :class:`~gazelog.simulate.camera.WorldCamera`. It knows nothing about what it draws: a
caller sets the camera pose and the frame's vertices (all of them, in one batch) and then draws, in
painter's order, convex polygons, boxes, rods, tapered capsules, sphere silhouettes and textured
rectangles (:class:`Plane`). :class:`StaticBoxes` precomputes the faces of boxes fixed in the world
and :class:`FramePool` recycles the output arrays.

Geometry is exact for the camera pose. Vertices go through the same distortion as
:meth:`WorldCamera.project`; polygon edges are subdivided before distortion, so that straight edges
bend as the lens bends them. Polygons are clipped to a frustum slightly wider than the image (near
plane included) and kept inside the range where the lens model is monotonic, so nothing folds back
when geometry is beside or behind the camera. Textured planes are resampled per target pixel: the
undistorted position of every pixel is precomputed on a coarse grid, and one homography per plane and
frame maps it to texels of a mipmap level chosen for the plane's distance.

Polygon coordinates are fixed-point with 4 fractional bits (OpenCV's ``shift``), drawn antialiased.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from gazelog.simulate.camera import WorldCamera

F64 = npt.NDArray[np.float64]
I32 = npt.NDArray[np.int32]
Bools = npt.NDArray[np.bool_]
Image = npt.NDArray[np.uint8]
Colour = tuple[int, int, int]

#: The near clip plane (m): closer geometry is clipped away.
NEAR_M = 0.02
#: Box faces as vertex indices (vertex i has sign bits x = i & 4, y = i & 2, z = i & 1): +x -x +y -y +z -z.
BOX_FACES = np.array([[4, 5, 7, 6], [0, 2, 3, 1], [2, 6, 7, 3], [0, 1, 5, 4], [1, 3, 7, 5], [0, 4, 6, 2]])
BOX_SIGNS = np.array([[(i >> 2) & 1, (i >> 1) & 1, i & 1] for i in range(8)], dtype=np.float64) * 2 - 1
#: Spacing (target pixels) of the grid on which the undistorted pixel positions are stored.
GRID = 4
#: Added to log2(texels per pixel) before rounding down to a mipmap level (0.5 would be nearest).
MIP_BIAS = 0.4
_ZERO3 = np.zeros(3)
_NO_MAP = np.empty((0, 0), np.float32)
#: Points per polygon edge for distorted outlines (about 60 px apart on the longest edges of a 640 px image).
_EDGE_T = np.arange(10) / 10.0
#: Fixed-point shift of every polygon drawn (and of the vertex pixels): 4 bits, i.e. sixteenths of a pixel.
SHIFT = 4
_X_AXIS, _Z_AXIS = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])


def quat_to_matrix(q: npt.ArrayLike) -> F64:
    """Rotation matrix of a quaternion (x, y, z, w), as ``Rotation.from_quat(q).as_matrix()``."""
    x, y, z, w = (float(v) for v in np.asarray(q, dtype=np.float64).reshape(4))
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _inv3(m: list[list[float]]) -> list[list[float]]:
    """Inverse of a 3 x 3 matrix (nested lists: cheaper than numpy at this size)."""
    (a, b, c), (d, e, f), (g, h, i) = m
    co = [e * i - f * h, f * g - d * i, d * h - e * g]
    det = a * co[0] + b * co[1] + c * co[2]
    det = det if abs(det) > 1e-300 else 1e-300
    return [
        [co[0] / det, (c * h - b * i) / det, (b * f - c * e) / det],
        [co[1] / det, (a * i - c * g) / det, (c * d - a * f) / det],
        [co[2] / det, (b * g - a * h) / det, (a * e - b * d) / det],
    ]


def _mat_mul(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    return [[a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c] for c in range(3)] for r in range(3)]


def cross(a: F64, b: F64) -> F64:
    """``np.cross`` of two 3-vectors, without its overhead."""
    (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def box_verts(centres: F64, rots: F64, halves: F64) -> F64:
    """Vertices (B, 8, 3) of oriented boxes (rotation columns are the box axes), in :data:`BOX_SIGNS` order."""
    out: F64 = centres[:, None, :] + np.einsum("bij,bvj->bvi", rots, BOX_SIGNS * halves[:, None, :])
    return out


def box_normals(rots: F64) -> F64:
    """Outward face normals (B, 6, 3) in :data:`BOX_FACES` order."""
    return np.transpose(np.concatenate([rots, -rots], axis=2)[:, :, [0, 3, 1, 4, 2, 5]], (0, 2, 1))


def _fixed(px: F64) -> I32:
    """Fixed-point pixels (``SHIFT`` fractional bits)."""
    return np.rint(px * 16.0).astype(np.int32)


@dataclass(frozen=True)
class Plane:
    """A textured rectangle: texel (u, v) of level 0 is at ``origin + u * du + v * dv`` (centres at integers)."""

    levels: tuple[Image, ...]
    origin: F64
    du: F64
    dv: F64
    corners: F64
    #: Drawn only from the side ``normal`` points to (None: from both).
    normal: F64 | None
    unit_normal: F64
    texel_m: float
    #: Columns ``du``, ``dv``, ``origin``: the map from homogeneous texel coordinates to the world.
    basis: F64

    @classmethod
    def make(cls, tex: Image, corner: F64, du: F64, dv: F64, *, normal: F64 | None = None, levels: int = 4) -> Plane:
        """The texture ``tex`` with its texel (0, 0)'s outer corner at ``corner``, rows along ``dv``, columns along
        ``du`` (one texel each); up to ``levels`` mipmap levels."""
        h, w = tex.shape[:2]
        corners = np.array([corner, corner + w * du, corner + w * du + h * dv, corner + h * dv])
        pyramid = [tex]
        while len(pyramid) < levels and min(pyramid[-1].shape[:2]) >= 16:
            pyramid.append(np.asarray(cv2.pyrDown(pyramid[-1]), dtype=np.uint8))
        origin = corner + 0.5 * (du + dv)
        n = np.cross(du, dv)
        basis = np.stack([du, dv, origin], axis=1)
        return cls(
            tuple(pyramid), origin, du, dv, corners, normal, n / np.linalg.norm(n), float(np.linalg.norm(du)), basis
        )


@dataclass
class Target:
    """An image being drawn into, the undistorted position of its pixels, scratch buffers."""

    img: Image
    #: Undistorted full-resolution pixel position at target pixel ``GRID * j + (GRID - 1) / 2`` (j from -1), per axis.
    grid: npt.NDArray[np.float32]
    #: Target pixel = ``(full-resolution pixel + 0.5) / scale - 0.5``.
    scale: tuple[float, float]
    #: Scratch for resampled texture and its polygon mask, kept so that planes allocate nothing per frame.
    tmp: Image
    mask: Image

    @classmethod
    def make(cls, camera: WorldCamera, w: int, h: int, scale: tuple[float, float]) -> Target:
        nx, ny = -(-w // GRID) + 2, -(-h // GRID) + 2
        x = (GRID * (np.arange(nx) - 1.0) + (GRID - 1) / 2 + 0.5) * scale[0] - 0.5
        y = (GRID * (np.arange(ny) - 1.0) + (GRID - 1) / 2 + 0.5) * scale[1] - 0.5
        pts = np.stack(np.meshgrid(x, y), axis=2).reshape(-1, 2)
        grid = camera.undistort_px(pts).reshape(ny, nx, 2).astype(np.float32)
        return cls(
            np.empty((h, w, 3), np.uint8), grid, scale, np.empty((h, w, 3), np.uint8), np.empty((h, w), np.uint8)
        )


class LensRaster:
    """Draws through ``camera``'s lens into :attr:`full` (the image) or :attr:`half` (half resolution).

    Per frame: :meth:`set_pose`, :meth:`set_vertices`, then :meth:`use` a target and draw. Drawing methods
    that take vertex indices refer to the array given to :meth:`set_vertices`.
    """

    def __init__(self, camera: WorldCamera) -> None:
        w, h = camera.size
        (fx, fy), (cx, cy) = camera.focal_px, camera.centre_px
        self._k = camera.camera_matrix
        self._k_inv: list[list[float]] = np.linalg.inv(self._k).tolist()
        #: Focal lengths and principal point (full-resolution pixels).
        self.f = (fx, fy, cx, cy)
        self._dist = tuple(float(d) for d in camera.dist_coefs)
        self._dist_arr = np.asarray(self._dist)
        w2, h2 = (w + 1) // 2, (h + 1) // 2
        self.full = Target.make(camera, w, h, (1.0, 1.0))
        self.half = Target.make(camera, w2, h2, (w / w2, h / h2))
        self._set_frustum()
        # Per-frame state: camera pose (world -> camera rotation and translation; position), the frame's vertices
        # (world, camera frame, outside each clip plane, in the frustum, fixed-point pixels of either target).
        self.rcw, self.tcw, self.p = np.eye(3), np.zeros(3), np.zeros(3)
        self.world, self.vc = np.zeros((0, 3)), np.zeros((0, 3))
        self.out = np.zeros((0, 5), bool)
        self.ok = np.zeros(0, bool)
        self.px_full, self.px_half = np.zeros((0, 2), np.int32), np.zeros((0, 2), np.int32)
        self.use(self.full)

    def _set_frustum(self) -> None:
        """Clip planes 10 % outside the image, kept inside the range where the lens model is monotonic."""
        fx, fy, cx, cy = self.f
        und = self.full.grid.reshape(-1, 2).astype(np.float64)
        kx = 1.1 * float(np.abs((und[:, 0] - cx) / fx).max()) + 0.02
        ky = 1.1 * float(np.abs((und[:, 1] - cy) / fy).max()) + 0.02
        k1, k2, _, _, k3 = self._dist
        r = np.linspace(0.0, 4.0, 4001)
        flat = 1 + 3 * k1 * r**2 + 5 * k2 * r**4 + 7 * k3 * r**6 <= 0.05
        r_mono = float(r[np.argmax(flat)]) if flat.any() else float(r[-1])
        scale = min(1.0, 0.95 * r_mono / math.hypot(kx, ky))
        self._kx, self._ky = kx * scale, ky * scale
        self._planes = [
            (0.0, 0.0, 1.0, -NEAR_M),
            (-1.0, 0.0, self._kx, 0.0),
            (1.0, 0.0, self._kx, 0.0),
            (0.0, -1.0, self._ky, 0.0),
            (0.0, 1.0, self._ky, 0.0),
        ]

    # -- per frame -----------------------------------------------------------------------------
    def set_pose(self, cam_p_m: npt.ArrayLike, cam_q_xyzw: npt.ArrayLike) -> None:
        """The camera's optical frame (X right, Y down, Z forward) has world pose (``cam_p_m``, ``cam_q_xyzw``)."""
        self.p = np.asarray(cam_p_m, dtype=np.float64).reshape(3)
        self.rcw = quat_to_matrix(cam_q_xyzw).T
        self.tcw = -self.rcw @ self.p

    def set_vertices(self, world: F64) -> None:
        """The frame's world vertices (n, 3): transformed, tested against the frustum and projected at once."""
        self.world = world
        self.vc = self.cam(world)
        self.out = self._outside(self.vc)
        self.ok = ~np.asarray(self.out.any(axis=1), dtype=bool)
        px = self.project(self.vc)
        self.px_full = _fixed(px)
        self.px_half = _fixed(self._to_target(px, self.half))

    def use(self, target: Target) -> None:
        """Draw the following into ``target`` (:attr:`full` or :attr:`half`)."""
        self.target, self.img = target, target.img
        #: Fixed-point pixels of the frame's vertices in the current target.
        self.px = self.px_full if target is self.full else self.px_half
        self._pxscale = 1.0 / target.scale[0]

    # -- geometry ------------------------------------------------------------------------------
    def cam(self, pts: F64) -> F64:
        """Camera-frame coordinates of world points (n, 3)."""
        out: F64 = pts @ self.rcw.T + self.tcw
        return out

    def _inside(self, pc: F64) -> Bools:
        z = pc[..., 2]
        out: Bools = (z > NEAR_M) & (np.abs(pc[..., 0]) < self._kx * z) & (np.abs(pc[..., 1]) < self._ky * z)
        return out

    def _outside(self, pc: F64) -> Bools:
        """(n, 5): whether each point is outside each clip plane (near, right, left, bottom, top)."""
        x, y, z = pc[:, 0], pc[:, 1], pc[:, 2]
        kx, ky = self._kx * z, self._ky * z
        out: Bools = np.stack([z - NEAR_M, kx - x, kx + x, ky - y, ky + y], axis=1) <= 0
        return out

    def project(self, pc: F64) -> F64:
        """Distorted pixels of camera-frame points (n, 3) in front of the camera (``camera.project``'s model)."""
        z = np.maximum(pc[:, 2], 1e-6)
        xy = np.clip(pc[:, :2] / z[:, None], -8.0, 8.0)
        return self._distort(xy)

    def _distort(self, xy: F64) -> F64:
        """Distorted pixels of normalised (pinhole) image coordinates (n, 2): OpenCV's model, vectorised (for many
        points) or through ``cv2.projectPoints`` (less overhead for a few)."""
        if len(xy) <= 160:
            p3 = np.ones((len(xy), 3))
            p3[:, :2] = xy
            px, _ = cv2.projectPoints(p3, _ZERO3, _ZERO3, self._k, self._dist_arr)
            return np.asarray(px, dtype=np.float64).reshape(-1, 2)
        k1, k2, p1, p2, k3 = self._dist
        fx, fy, cx, cy = self.f
        x, y = xy[:, 0], xy[:, 1]
        x2, y2, xy2 = x * x, y * y, 2 * x * y
        r2 = x2 + y2
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        out = np.empty_like(xy)
        out[:, 0] = fx * (x * radial + p1 * xy2 + p2 * (r2 + 2 * x2)) + cx
        out[:, 1] = fy * (y * radial + p1 * (r2 + 2 * y2) + p2 * xy2) + cy
        return out

    @staticmethod
    def _to_target(px: F64, target: Target) -> F64:
        if target.scale == (1.0, 1.0):
            return px
        out: F64 = (px + 0.5) / target.scale - 0.5
        return out

    def _clip(self, poly: F64) -> F64 | None:
        """Sutherland-Hodgman clip of a camera-frame polygon to the frustum; None when nothing is left."""
        pts: list[list[float]] = poly.tolist()
        for a, b, c, d in self._planes:
            dist = [p[0] * a + p[1] * b + p[2] * c + d for p in pts]
            if min(dist) >= 0:
                continue
            if max(dist) < 0:
                return None
            out = []
            n = len(pts)
            for k in range(n):
                j = k + 1 if k + 1 < n else 0
                dk, dj = dist[k], dist[j]
                if dk >= 0:
                    out.append(pts[k])
                if (dk >= 0) != (dj >= 0):
                    s, pk, pj = dk / (dk - dj), pts[k], pts[j]
                    out.append([pk[0] + (pj[0] - pk[0]) * s, pk[1] + (pj[1] - pk[1]) * s, pk[2] + (pj[2] - pk[2]) * s])
            pts = out
        return np.array(pts) if len(pts) >= 3 else None

    def _outline(self, poly: F64, target: Target) -> F64:
        """Target pixels along the edges of a camera-frame polygon in front of the camera, so that its distorted
        outline follows the lens curvature (a straight edge stays straight in normalised coordinates)."""
        xy = poly[:, :2] / poly[:, 2:3]
        d = np.concatenate([xy[1:], xy[:1]]) - xy
        pts = (xy[:, None, :] + d[:, None, :] * _EDGE_T[None, :, None]).reshape(-1, 2)
        return self._to_target(self._distort(pts), target)

    # -- drawing primitives --------------------------------------------------------------------
    def poly(self, pc: F64, colour: Colour) -> None:
        """Fill a convex camera-frame polygon, clipped to the frustum."""
        clipped = pc if self._inside(pc).all() else self._clip(pc)
        if clipped is not None:
            px = self._outline(clipped, self.target)
            cv2.fillPoly(self.img, [_fixed(px)], colour, cv2.LINE_AA, SHIFT)

    def fill(self, idx: npt.NDArray[np.intp] | slice, colour: Colour) -> None:
        """Fill the convex polygon of frame vertices ``idx``."""
        if self.ok[idx].all():
            cv2.fillConvexPoly(self.img, self.px[idx], colour, cv2.LINE_AA, SHIFT)
        else:
            self.poly(self.vc[idx], colour)

    def box(self, o: int, rot: F64, colours: Sequence[Colour]) -> None:
        """The camera-facing faces of a box with frame vertices ``o .. o + 7`` and axes ``rot`` (columns)."""
        first = self.world[o + BOX_FACES[:, 0]]
        vis = (np.einsum("fk,fk->f", box_normals(rot[None])[0], self.p - first) > 0).tolist()
        inside = bool(self.ok[o : o + 8].all())
        p8 = self.px[o : o + 8]
        for f in range(6):
            if vis[f] and inside:
                cv2.fillConvexPoly(self.img, p8[BOX_FACES[f]], colours[f], cv2.LINE_AA, SHIFT)
            elif vis[f]:
                self.poly(self.vc[BOX_FACES[f] + o], colours[f])

    def line(self, a: int, b: int, radius_m: float, colour: Colour) -> None:
        """A thin rod between frame vertices ``a`` and ``b`` (dropped unless wholly in the frustum: rods are small
        details, not worth clipping)."""
        if self.ok[a] and self.ok[b]:
            t = max(1, round(self.f[0] * self._pxscale * 4 * radius_m / float(self.vc[a, 2] + self.vc[b, 2])))
            pa, pb = self.px[a].tolist(), self.px[b].tolist()
            cv2.line(self.img, (pa[0], pa[1]), (pb[0], pb[1]), colour, t, cv2.LINE_AA, SHIFT)

    def limb(self, a: int, b: int, ra: float, rb: float, colour: Colour) -> None:
        """A tapered capsule between frame vertices ``a`` (radius ``ra``) and ``b`` (radius ``rb``)."""
        if not (self.ok[a] and self.ok[b]):
            # Partly outside the frustum: its silhouette quad, clipped (the round ends are dropped).
            pa, pb = self.vc[a], self.vc[b]
            if max(pa[2], pb[2]) < NEAR_M:
                return
            side = cross(pb - pa, pa + pb)
            side /= max(float(np.linalg.norm(side)), 1e-12)
            self.poly(np.array([pa + ra * side, pb + rb * side, pb - rb * side, pa - ra * side]), colour)
            return
        (xa, ya), (xb, yb) = self.px[a].tolist(), self.px[b].tolist()
        f = 16.0 * self.f[0] * self._pxscale
        fa, fb = f * ra / float(self.vc[a, 2]), f * rb / float(self.vc[b, 2])
        dx, dy = xb - xa, yb - ya
        norm = max(math.hypot(dx, dy), 1e-9)
        nx, ny = -dy / norm, dx / norm
        quad = np.array(
            [
                [xa + fa * nx, ya + fa * ny],
                [xb + fb * nx, yb + fb * ny],
                [xb - fb * nx, yb - fb * ny],
                [xa - fa * nx, ya - fa * ny],
            ],
            dtype=np.int32,
        )
        cv2.fillConvexPoly(self.img, quad, colour, cv2.LINE_AA, SHIFT)
        cv2.circle(self.img, (xa, ya), round(fa), colour, -1, cv2.LINE_AA, SHIFT)
        cv2.circle(self.img, (xb, yb), round(fb), colour, -1, cv2.LINE_AA, SHIFT)

    def sphere(self, centre: F64, radius: float, colour: Colour) -> None:
        """The silhouette of a sphere (world centre and radius): its circle of tangency seen from the camera."""
        v = centre - self.p
        d2 = float(v @ v)
        if d2 <= radius * radius * 1.01:
            return
        u = v / math.sqrt(d2)
        # Any two unit vectors perpendicular to the line of sight span the circle.
        a = cross(u, _Z_AXIS if abs(u[2]) < 0.9 else _X_AXIS)
        a /= np.linalg.norm(a)
        b = cross(u, a)
        rr = radius * math.sqrt(1.0 - radius * radius / d2)
        t = np.linspace(0, 2 * np.pi, 24, endpoint=False)[:, None]
        ring = self.cam(centre - u * (radius * radius / math.sqrt(d2)) + rr * (np.cos(t) * a + np.sin(t) * b))
        if self._inside(ring).all():
            px = _fixed(self._to_target(self.project(ring), self.target))
            cv2.fillConvexPoly(self.img, px, colour, cv2.LINE_AA, SHIFT)
        else:
            self.poly(ring, colour)

    def plane(self, plane: Plane) -> None:
        """Resample a textured rectangle into the target through the lens model, from a suitable mipmap level."""
        target = self.target
        if plane.normal is not None and float(plane.normal @ (self.p - plane.origin)) <= 0:
            return
        poly = self._clip(self.cam(plane.corners))
        if poly is None:
            return
        px = self._outline(poly, target)
        h, w = target.img.shape[:2]
        (lx, ly), (hx, hy) = px.min(axis=0).tolist(), px.max(axis=0).tolist()
        x0, y0, x1, y1 = max(int(lx) - 1, 0), max(int(ly) - 1, 0), min(int(hx) + 3, w), min(int(hy) + 3, h)
        if x1 <= x0 + 1 or y1 <= y0 + 1:
            return
        # Mipmap level: texels per target pixel at depth z are z^3 / (f^2 texel^2 d), d the plane's distance
        # (pinhole approximation); the median over the visible polygon's vertices.
        z = sorted(poly[:, 2].tolist())
        f_t = self.f[0] / target.scale[0]
        dist = abs(float(plane.unit_normal @ (self.p - plane.origin)))
        texels2 = z[len(z) // 2] ** 3 / (f_t * f_t * plane.texel_m**2 * max(dist, 1e-6))
        level = min(max(math.floor(0.5 * math.log2(max(texels2, 1e-12)) + MIP_BIAS), 0), len(plane.levels) - 1)
        # Undistorted pixel -> texel of that level: inverse of K [R du, R dv, R o + t], then the level's scaling.
        m = (self.rcw @ plane.basis).tolist()
        t = self.tcw.tolist()
        for row in range(3):
            m[row][2] += t[row]
        inv = _mat_mul(_inv3(m), self._k_inv)
        sc = 0.5**level
        inv[0] = [sc * inv[0][c] + (0.5 * sc - 0.5) * inv[2][c] for c in range(3)]
        inv[1] = [sc * inv[1][c] + (0.5 * sc - 0.5) * inv[2][c] for c in range(3)]
        # Texel coordinates of every target pixel: the homography on the grid, interpolated to pixels.
        g = target.grid
        gx0, gy0, gx1, gy1 = x0 // GRID, y0 // GRID, -(-x1 // GRID), -(-y1 // GRID)
        # (Pixels beyond the plane's horizon get huge or NaN texel coordinates; convertMaps saturates them to
        # -32768, outside the texture, and the polygon mask leaves them out.)
        coarse = cv2.perspectiveTransform(g[gy0 : gy1 + 2, gx0 : gx1 + 2], np.array(inv))
        fine = cv2.resize(coarse, ((gx1 - gx0 + 2) * GRID, (gy1 - gy0 + 2) * GRID), interpolation=cv2.INTER_LINEAR)
        ox, oy = GRID * (1 - gx0), GRID * (1 - gy0)
        m1, m2 = cv2.convertMaps(fine[y0 + oy : y1 + oy, x0 + ox : x1 + ox], _NO_MAP, cv2.CV_16SC2)
        tmp, mask = target.tmp[y0:y1, x0:x1], target.mask[y0:y1, x0:x1]
        cv2.remap(plane.levels[level], m1, m2, cv2.INTER_LINEAR, dst=tmp, borderMode=cv2.BORDER_REPLICATE)
        mask.fill(0)
        pts = [_fixed(px - [x0, y0])]
        cv2.fillPoly(mask, pts, 255, cv2.LINE_AA, SHIFT)  # every pixel the polygon touches (edges overlap a little)
        cv2.copyTo(tmp, mask, target.img[y0:y1, x0:x1])


class StaticBoxes:
    """Boxes fixed in the world, drawn by :class:`LensRaster` ``raster``: their vertices, face normals and indices
    are computed once; per frame, which faces look at the camera and which are wholly in the frustum.

    :attr:`verts` must be the first block of the frame's vertices (``set_vertices``). Face ``6 * b + k`` is face
    ``k`` (:data:`BOX_FACES` order) of box ``b``.
    """

    def __init__(
        self,
        raster: LensRaster,
        centres: F64,
        rots: F64,
        halves: F64,
        *,
        colours: list[Colour],
        hidden: Sequence[int] = (),
    ) -> None:
        """``colours``: per face; ``hidden``: faces never drawn (drawn otherwise, e.g. as textured planes)."""
        self._r = raster
        verts = box_verts(centres, rots, halves)
        #: (8 B, 3) world vertices.
        self.verts = verts.reshape(-1, 3)
        self.centres = centres
        self._normals = box_normals(rots).reshape(-1, 3)
        self._first = verts[:, BOX_FACES[:, 0]].reshape(-1, 3)
        #: (6 B, 4) frame vertex indices of every face.
        self.face_vidx = (8 * np.arange(len(centres))[:, None, None] + BOX_FACES[None]).reshape(-1, 4)
        self.face_colours = colours
        self._hidden = list(hidden)
        # Per-frame state (``update``): faces drawn directly, faces to clip, their pixels; box centres' depths.
        self._fast: list[bool] = []
        self._slow: list[bool] = []
        self._px_full = self._px_half = np.zeros((0, 4, 2), np.int32)
        #: Camera-frame depth of every box centre, this frame.
        self.z = np.zeros(len(centres))

    def update(self) -> None:
        """After the raster's ``set_vertices``: visible faces, and those wholly in the frustum (fast path)."""
        r = self._r
        vis = np.einsum("fk,fk->f", self._normals, r.p - self._first) > 1e-9
        vis[self._hidden] = False
        inside = r.ok[self.face_vidx].all(axis=1)
        culled = r.out[self.face_vidx].all(axis=1).any(axis=1)  # wholly outside one clip plane
        self._fast, self._slow = (vis & inside).tolist(), (vis & ~inside & ~culled).tolist()
        self._px_full, self._px_half = r.px_full[self.face_vidx], r.px_half[self.face_vidx]
        self.z = r.cam(self.centres)[:, 2]

    def draw(self, ids: list[int]) -> None:
        """The camera-facing faces of boxes ``ids``, farthest box first."""
        r = self._r
        if len(ids) > 1:
            ids = [ids[k] for k in np.argsort(-self.z[ids]).tolist()]
        fast, slow, colours = self._fast, self._slow, self.face_colours
        pf = self._px_full if r.target is r.full else self._px_half
        img = r.img
        for b in ids:
            for f in range(6 * b, 6 * b + 6):
                if fast[f]:
                    cv2.fillConvexPoly(img, pf[f], colours[f], cv2.LINE_AA, SHIFT)
                elif slow[f]:
                    r.poly(r.vc[self.face_vidx[f]], colours[f])


class FramePool:
    """Output frames: an array of a small pool that the caller no longer references (its reference count says
    so), else a new one. Fresh arrays would cost page faults at every frame."""

    def __init__(self, shape: tuple[int, ...], size: int = 3) -> None:
        self._shape, self._size = shape, size
        self._pool: list[Image] = [np.empty(shape, np.uint8)]
        # The reference count of a pooled array that nobody else holds, as seen where ``take`` tests it (the same
        # generator expression, so the same temporary references).
        self._refs = min(sys.getrefcount(b) for b in self._pool)

    def take(self) -> Image:
        """A free uint8 array of the pool's shape, contents undefined."""
        out = next((b for b in self._pool if sys.getrefcount(b) <= self._refs), None)
        if out is None:
            out = np.empty(self._shape, np.uint8)
            if len(self._pool) < self._size:
                self._pool.append(out)
        return out

"""The world-camera video of the handover study (paper 000, Fig. 1), rendered with OpenCV.

:class:`WorldRenderer` draws what one participant's head-mounted Pupil Core world camera sees:
the textured room, the table, both puzzles with their LEGO pieces, the six cups, the partner
(chair, torso, head with face, hair and glasses, right arm and hand) and the wearer's own right
arm and hand. No gaze marker: a real ``world.mp4`` has none.

The image is geometrically exact for the given camera pose. Textured planes (room, table top,
puzzle plates) are resampled per output pixel through the lens model: the undistorted position
of every pixel is precomputed, and one homography per plane and frame maps it to texels of a
mipmap level chosen for the plane. Everything else is polygons whose vertices go through the
same distortion as :meth:`WorldCamera.project`, all of a frame's vertices in one batch.
Polygons are clipped to a frustum slightly wider than the image (near plane included), inside
the range where the lens model is monotonic, so nothing folds back when objects are beside or
behind the camera. Objects are drawn far to near (painter's algorithm): the background (room,
chair, the partner's torso, table) at half resolution, upscaled, then everything on and above
the table at full resolution. Mild sensor noise and a slow exposure drift come from a seeded
generator.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d

from gazelog.simulate import scene as S
from gazelog.simulate import textures as T
from gazelog.simulate.camera import WorldCamera
from gazelog.simulate.scene import SceneState, Side

F64 = npt.NDArray[np.float64]
I32 = npt.NDArray[np.int32]
Image = npt.NDArray[np.uint8]
Colour = tuple[int, int, int]
Item = tuple[float, Callable[[], None]]

#: Object colours (BGR, before shading), by participant where they differ.
CUP_BGR: Colour = (228, 234, 238)
CUP_INSIDE_BGR: Colour = (175, 182, 188)
WATER_BGR: Colour = (200, 170, 140)
SHIRT_BGR: tuple[Colour, Colour] = ((165, 100, 40), (50, 55, 175))
SKIN_BGR: tuple[Colour, Colour] = ((130, 165, 215), (105, 140, 190))
HAIR_BGR: tuple[Colour, Colour] = ((30, 45, 75), (25, 25, 30))
GLASSES_BGR: Colour = (25, 25, 25)
PLATE_BGR: Colour = (60, 140, 60)
#: LEGO piece k of each puzzle (``Side.lego_pieces`` order) has colour k.
LEGO_BGR: tuple[Colour, ...] = (
    (30, 30, 200),
    (20, 200, 240),
    (190, 90, 20),
    (40, 160, 40),
    (240, 240, 240),
    (20, 120, 240),
    (30, 30, 30),
    (160, 60, 140),
    (200, 200, 60),
)
TABLE_EDGE_BGR: Colour = (70, 105, 140)
METAL_BGR: Colour = (150, 150, 155)
CHAIR_BGR: Colour = (60, 55, 50)
BACKGROUND_GREY = 128

NEAR_M = 0.02
#: Sensor noise: a sum of two uniform integers in [0, NOISE_AMP], less NOISE_AMP; exposure gain within 1 +- GAIN_AMP.
NOISE_AMP = 3
GAIN_AMP = 0.025
UP = np.array([0.0, 0.0, 1.0])
LIGHT = np.array([0.45, 0.3, 0.84]) / np.linalg.norm([0.45, 0.3, 0.84])
AMBIENT, DIFFUSE = 0.62, 0.38
UPPER_ARM_M, FOREARM_M = 0.29, 0.27
#: Box faces as vertex indices (vertex i has sign bits x = i & 4, y = i & 2, z = i & 1): +x -x +y -y +z -z.
BOX_FACES = np.array([[4, 5, 7, 6], [0, 2, 3, 1], [2, 6, 7, 3], [0, 1, 5, 4], [1, 3, 7, 5], [0, 4, 6, 2]])
BOX_SIGNS = np.array([[(i >> 2) & 1, (i >> 1) & 1, i & 1] for i in range(8)], dtype=np.float64) * 2 - 1
RING = 16
_ANG = np.linspace(0, 2 * np.pi, RING, endpoint=False)
UNIT_RING = np.stack([np.cos(_ANG), np.sin(_ANG), np.zeros(RING)], axis=1)
_ZERO3 = np.zeros(3)
#: Points per polygon edge for distorted outlines (about 50 px apart on the longest edges).
_EDGE_T = np.arange(12) / 12.0
#: Spacing (target pixels) of the grid on which the undistorted pixel positions are stored.
GRID = 4


def _ellipse(c: Sequence[float], left: float, up: float, n: int) -> F64:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([np.full(n, c[0]), c[1] + left * np.cos(t), c[2] + up * np.sin(t)], axis=1)


def _head_model() -> tuple[F64, dict[str, slice]]:
    """The partner's face features in the head body frame (X forward, Y left, Z up; origin between the eyes)."""
    arc = np.linspace(0.8, np.pi - 0.8, 10)
    parts: dict[str, F64] = {
        "neck": np.array([[-0.065, 0.0, -0.09]]),
        "hair": np.array([[-0.075, 0.0, 0.02]]),
        "face": _ellipse((0.018, 0.0, -0.03), 0.068, 0.094, 24),
        "fringe": np.stack([np.full(10, 0.019), 0.068 * np.cos(arc), -0.03 + 0.094 * np.sin(arc)], axis=1),
        "nose": np.array([[0.024, 0.0, -0.005], [0.03, 0.013, -0.045], [0.03, -0.013, -0.045]]),
        "mouth": _ellipse((0.021, 0.0, -0.075), 0.021, 0.006, 12),
        "glasses": np.array([[-0.07, -0.08, 0.02], [0.025, -0.075, 0.012], [0.025, 0.075, 0.012], [-0.07, 0.08, 0.02]]),
        "wcam": np.array([0.02, -0.078, 0.03]) + BOX_SIGNS * [0.012, 0.01, 0.012],
    }
    for s, name in ((1.0, "l"), (-1.0, "r")):
        parts[f"eye_{name}"] = _ellipse((0.021, s * 0.031, 0.0), 0.013, 0.0075, 12)
        parts[f"iris_{name}"] = _ellipse((0.023, s * 0.031, 0.0), 0.0055, 0.0055, 10)
        parts[f"brow_{name}"] = np.array([[0.022, s * 0.018, 0.02], [0.022, s * 0.046, 0.022]])
        parts[f"ecam_{name}"] = np.array([[0.02, s * 0.075, 0.0], [0.03, s * 0.05, -0.03]])
    slices, start = {}, 0
    for k, v in parts.items():
        slices[k] = slice(start, start + len(v))
        start += len(v)
    return np.concatenate(list(parts.values())), slices


HEAD_LOCAL, HEAD = _head_model()
#: Right hand in the wrist frame: palm box centre and half sizes; finger and thumb segments.
HAND_BOX = (np.array([0.075, 0.0, -0.012]), np.array([0.045, 0.043, 0.013]))
FINGERS = np.array(
    [[[0.115, y, -0.012], [0.115 + ln, y, -0.03]] for y, ln in ((-0.03, 0.06), (-0.01, 0.075), (0.01, 0.08), (0.03, 0.075))]
    + [[[0.05, 0.04, -0.02], [0.11, 0.075, -0.035]]]
)


CUP_STEP = 2 * math.pi / RING


@functools.cache
def _cup_bands(k0: int, count: int) -> list[tuple[npt.NDArray[np.intp], list[npt.NDArray[np.intp]], Colour]]:
    """The visible side of a cup, ring vertices ``k0 .. k0 + count``, in three tones: per band, the outline's
    vertex indices (bottom ring forward, top ring back), its facets (for clipping) and its colour."""
    out = []
    cuts = [k0 + round(j * count / 3) for j in range(4)]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b <= a:
            continue
        ring = [k % RING for k in range(a, b + 1)]
        mid = 0.5 * (a + b) * CUP_STEP
        colour = shade(CUP_BGR, (math.cos(mid), math.sin(mid), 0.0))
        idx = np.array(ring + [RING + k for k in reversed(ring)])
        quads = [np.array([ring[k], ring[k + 1], RING + ring[k + 1], RING + ring[k]]) for k in range(len(ring) - 1)]
        out.append((idx, quads, colour))
    return out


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
    """Inverse of a 3 x 3 matrix (nested lists)."""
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


def _cross(a: F64, b: F64) -> F64:
    (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def shade(colour: Sequence[float], normal: Sequence[float]) -> Colour:
    s = AMBIENT + DIFFUSE * max(0.0, float(normal[0] * LIGHT[0] + normal[1] * LIGHT[1] + normal[2] * LIGHT[2]))
    return (int(colour[0] * s), int(colour[1] * s), int(colour[2] * s))


def seat_rotation(side: Side) -> F64:
    """Columns: the side's forward, left and up directions."""
    return np.stack([side.forward, side.left, UP], axis=1)


def box_verts(centres: F64, rots: F64, halves: F64) -> F64:
    """Vertices (B, 8, 3) of oriented boxes (rotation columns are the box axes)."""
    out: F64 = centres[:, None, :] + np.einsum("bij,bvj->bvi", rots, BOX_SIGNS * halves[:, None, :])
    return out


def box_normals(rots: F64) -> F64:
    """Outward face normals (B, 6, 3) in :data:`BOX_FACES` order."""
    return np.transpose(np.concatenate([rots, -rots], axis=2)[:, :, [0, 3, 1, 4, 2, 5]], (0, 2, 1))


def face_colours(colours: npt.ArrayLike, normals: F64) -> list[list[Colour]]:
    """Lambert-shaded colour of every face (B, 6)."""
    s = AMBIENT + DIFFUSE * np.clip(normals @ LIGHT, 0.0, None)
    c = (np.asarray(colours, dtype=np.float64).reshape(-1, 1, 3) * s[:, :, None]).astype(int)
    return [[(int(f[0]), int(f[1]), int(f[2])) for f in b] for b in c]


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
    def make(cls, tex: Image, corner: F64, du: F64, dv: F64, normal: F64 | None = None, levels: int = 4) -> Plane:
        h, w = tex.shape[:2]
        corners = np.array([corner, corner + w * du, corner + w * du + h * dv, corner + h * dv])
        pyramid = [tex]
        while len(pyramid) < levels and min(pyramid[-1].shape[:2]) >= 16:
            pyramid.append(np.asarray(cv2.pyrDown(pyramid[-1]), dtype=np.uint8))
        origin = corner + 0.5 * (du + dv)
        n = np.cross(du, dv)
        basis = np.stack([du, dv, origin], axis=1)
        return cls(tuple(pyramid), origin, du, dv, corners, normal, n / np.linalg.norm(n), float(np.linalg.norm(du)), basis)


@dataclass
class _Target:
    """An image being drawn into, the undistorted position of its pixels, scratch buffers."""

    img: Image
    #: Undistorted full-resolution pixel position at target pixel ``GRID * j + (GRID - 1) / 2`` (j from -1), per axis.
    grid: npt.NDArray[np.float32]
    #: Target pixel = ``(full-resolution pixel + 0.5) / scale - 0.5``.
    scale: tuple[float, float]
    tmp: Image
    mask: Image


class WorldRenderer:
    """Renders one participant's world-camera frames; see the module docstring."""

    def __init__(self, camera: WorldCamera, viewer: int, *, room_seed: int) -> None:
        """``viewer``: the participant (0 or 1) wearing the camera (their own head is not drawn; their own right
        hand is). ``room_seed``: the textures of the room (walls, floor, table, posters, shelves...): the same seed
        gives the same room for both participants."""
        if viewer not in (0, 1):
            raise ValueError(f"viewer must be 0 or 1, got {viewer}")
        self.camera, self.viewer, self.partner = camera, viewer, 1 - viewer
        w, h = camera.size
        (fx, fy), (cx, cy) = camera.focal_px, camera.centre_px
        self._k = camera.camera_matrix
        self._k_inv: list[list[float]] = np.linalg.inv(self._k).tolist()
        self._f = (fx, fy, cx, cy)
        self._dist = tuple(float(d) for d in camera.dist_coefs)
        self._dist_arr = np.asarray(self._dist)
        w2, h2 = (w + 1) // 2, (h + 1) // 2
        self._full = self._target(w, h, (1.0, 1.0))
        self._half = self._target(w2, h2, (w / w2, h / h2))
        self._set_frustum()
        rng = np.random.default_rng(room_seed)
        room = T.room(rng)
        hd, hw, ht, tx = S.ROOM_HALF_DEPTH_M, S.ROOM_HALF_WIDTH_M, S.ROOM_HEIGHT_M, T.ROOM_TEXEL_M
        ex, ey, ez = np.eye(3) * tx
        self._room = [
            Plane.make(room["wall_xp"], np.array([hd, hw, ht]), -ey, -ez),
            Plane.make(room["wall_xn"], np.array([-hd, -hw, ht]), ey, -ez),
            Plane.make(room["wall_yp"], np.array([-hd, hw, ht]), ex, -ez),
            Plane.make(room["wall_yn"], np.array([hd, -hw, ht]), -ex, -ez),
            Plane.make(room["floor"], np.array([-hd, -hw, 0.0]), ex, ey),
            Plane.make(room["ceiling"], np.array([-hd, -hw, ht]), ex, ey),
        ]
        tt, pt, hs = T.TABLE_TEXEL_M, T.PLATE_TEXEL_M, S.PUZZLE_HALF_SIZE_M
        corner = np.array([-S.TABLE_HALF_DEPTH_M, -S.TABLE_HALF_WIDTH_M, S.TABLE_TOP_Z_M])
        self._table_top = Plane.make(T.table_top(rng, tt), corner, np.array([0, tt, 0.0]), np.array([tt, 0, 0.0]), UP)
        plate = T.baseplate(PLATE_BGR, 2 * hs)
        self._plates = [
            Plane.make(plate, s.puzzle_centre - [hs, hs, 0.0], np.array([pt, 0, 0.0]), np.array([0, pt, 0.0]), UP)
            for s in S.SIDES
        ]
        self._static_geometry()
        nrng = np.random.default_rng([room_seed, 1 + viewer])
        shape = (h + 64, w + 64, 3)
        self._noise_pos = nrng.integers(0, NOISE_AMP + 1, shape).astype(np.uint8)
        self._noise_neg = nrng.integers(0, NOISE_AMP + 1, shape).astype(np.uint8)
        self._noise_xy = nrng.integers(0, 65, (4096, 2))
        drift = gaussian_filter1d(nrng.standard_normal(4096), 40.0, mode="wrap")
        self._gain = 1.0 + GAIN_AMP * drift / (np.abs(drift).max() + 1e-12)
        # Per-frame state: camera pose, the frame's vertices (world, camera, in-frustum, fixed-point pixels).
        self._rcw, self._tcw, self._p = np.eye(3), np.zeros(3), np.zeros(3)
        self._w, self._vc = np.zeros((0, 3)), np.zeros((0, 3))
        self._ok = np.zeros(0, bool)
        self._out = np.zeros((0, 5), bool)
        self._out_pool: list[Image] = [np.empty((h, w, 3), np.uint8)]
        # The reference count of a pooled array that nobody else holds, as seen where it is tested.
        self._pool_refs = min(sys.getrefcount(b) for b in self._out_pool)
        self._px_full, self._px_half = np.zeros((0, 2), np.int32), np.zeros((0, 2), np.int32)
        self._sface_fast: list[bool] = []
        self._sface_slow: list[bool] = []
        self._sface_px_full = self._sface_px_half = np.zeros((0, 4, 2), np.int32)
        self._sbox_z = np.zeros(len(self._sbox_centres))
        self._use(self._full)

    # -- setup ---------------------------------------------------------------------------------
    def _target(self, w: int, h: int, scale: tuple[float, float]) -> _Target:
        nx, ny = -(-w // GRID) + 2, -(-h // GRID) + 2
        x = (GRID * (np.arange(nx) - 1.0) + (GRID - 1) / 2 + 0.5) * scale[0] - 0.5
        y = (GRID * (np.arange(ny) - 1.0) + (GRID - 1) / 2 + 0.5) * scale[1] - 0.5
        pts = np.stack(np.meshgrid(x, y), axis=2).reshape(-1, 2)
        grid = self.camera.undistort_px(pts).reshape(ny, nx, 2).astype(np.float32)
        return _Target(np.empty((h, w, 3), np.uint8), grid, scale, np.empty((h, w, 3), np.uint8), np.empty((h, w), np.uint8))

    def _set_frustum(self) -> None:
        """Clip planes 10 % outside the image, kept inside the range where the lens model is monotonic."""
        fx, fy, cx, cy = self._f
        und = self._full.grid.reshape(-1, 2).astype(np.float64)
        kx = 1.1 * float(np.abs((und[:, 0] - cx) / fx).max()) + 0.02
        ky = 1.1 * float(np.abs((und[:, 1] - cy) / fy).max()) + 0.02
        k1, k2, _, _, k3 = self._dist
        r = np.linspace(0.0, 4.0, 4001)
        flat = 1 + 3 * k1 * r**2 + 5 * k2 * r**4 + 7 * k3 * r**6 <= 0.05
        r_mono = float(r[np.argmax(flat)]) if flat.any() else float(r[-1])
        scale = min(1.0, 0.95 * r_mono / math.hypot(kx, ky))
        self._kx, self._ky = kx * scale, ky * scale
        self._planes = [(0.0, 0.0, 1.0, -NEAR_M), (-1.0, 0.0, self._kx, 0.0), (1.0, 0.0, self._kx, 0.0),
                        (0.0, -1.0, self._ky, 0.0), (0.0, 1.0, self._ky, 0.0)]  # fmt: skip

    def _static_geometry(self) -> None:
        """Table legs and slab, the partner's chair, both puzzles and their pieces: one box list, one vertex block."""
        top, hd, hw = S.TABLE_TOP_Z_M, S.TABLE_HALF_DEPTH_M, S.TABLE_HALF_WIDTH_M
        eye = np.eye(3)
        centres, rots, halves, colours = [], [], [], []

        def add(c: F64, r: F64, half: Sequence[float], colour: Sequence[int]) -> int:
            centres.append(c)
            rots.append(r)
            halves.append(np.asarray(half, dtype=np.float64))
            colours.append(colour)
            return len(centres) - 1

        for sx in (-1, 1):
            for sy in (-1, 1):
                add(np.array([sx * (hd - 0.05), sy * (hw - 0.05), (top - 0.04) / 2]), eye, (0.025, 0.025, (top - 0.04) / 2),
                    METAL_BGR)  # fmt: skip
        add(np.array([0.0, 0.0, top - 0.02]), eye, (hd, hw, 0.02), TABLE_EDGE_BGR)
        side = S.SIDES[self.partner]
        add(side.point(-0.08, 0.0, 0.46 - top), seat_rotation(side), (0.22, 0.23, 0.03), CHAIR_BGR)
        add(side.point(-0.3, 0.0, 0.76 - top), seat_rotation(side), (0.03, 0.22, 0.27), CHAIR_BGR)
        self._groups = {"legs": [0, 1, 2, 3], "slab": [4], "chair": [5, 6]}
        hs = S.PUZZLE_HALF_SIZE_M
        for k, s in enumerate(S.SIDES):
            r = seat_rotation(s)
            plate = add(s.puzzle_centre - [0, 0, S.PUZZLE_HEIGHT_M / 2], r, (hs, hs, S.PUZZLE_HEIGHT_M / 2), PLATE_BGR)
            pieces = s.lego_pieces()
            ids = [add(c, r, (S.LEGO_SIZE_M / 2, S.LEGO_SIZE_M / 2, S.LEGO_HEIGHT_M / 2), col)
                   for c, col in zip(pieces, LEGO_BGR, strict=True)]  # fmt: skip
            self._groups[f"plate{k}"] = [plate]
            self._groups[f"lego{k}"] = ids
        r = np.array(rots)
        verts = box_verts(np.array(centres), r, np.array(halves))
        self._static = verts.reshape(-1, 3)
        self._sbox_centres = np.array(centres)
        self._sface_normals = box_normals(r).reshape(-1, 3)
        self._sface_first = verts[:, BOX_FACES[:, 0]].reshape(-1, 3)
        self._sface_vidx = (8 * np.arange(len(centres))[:, None, None] + BOX_FACES[None]).reshape(-1, 4)
        self._sface_colours = [c for b in face_colours(colours, box_normals(r)) for c in b]
        #: Faces never drawn: the table top and the puzzle tops are textured planes.
        self._sface_hidden = [6 * b + 4 for b in self._groups["slab"] + self._groups["plate0"] + self._groups["plate1"]]
        self._torso_colours = [face_colours([SHIRT_BGR[p]], box_normals(seat_rotation(S.SIDES[p])[None]))[0] for p in (0, 1)]
        # Each cup's bottom, top and water rings around its base centre.
        ring = UNIT_RING * S.CUP_RADIUS_M
        self._cup_rings = np.array([
            np.concatenate([ring, ring + [0, 0, S.CUP_HEIGHT_M], 0.92 * ring + [0, 0, 0.008 + f * (S.CUP_HEIGHT_M - 0.01)]])
            for f in (S.FILL_FRACTION[S.CUP_FILLS[k % 3]] for k in range(len(S.CUP_IDS)))
        ])

    def _use(self, target: _Target) -> None:
        """Draw the following polygons into ``target``."""
        self._tgt, self._img = target, target.img
        self._px = self._px_full if target is self._full else self._px_half
        self._pxscale = 1.0 / target.scale[0]

    # -- geometry ------------------------------------------------------------------------------
    def _cam(self, pts: F64) -> F64:
        out: F64 = pts @ self._rcw.T + self._tcw
        return out

    def _inside(self, pc: F64) -> npt.NDArray[np.bool_]:
        z = pc[..., 2]
        out: npt.NDArray[np.bool_] = (z > NEAR_M) & (np.abs(pc[..., 0]) < self._kx * z) & (np.abs(pc[..., 1]) < self._ky * z)
        return out

    def _outside(self, pc: F64) -> npt.NDArray[np.bool_]:
        """(n, 5): whether each point is outside each clip plane (near, right, left, bottom, top)."""
        x, y, z = pc[:, 0], pc[:, 1], pc[:, 2]
        kx, ky = self._kx * z, self._ky * z
        out: npt.NDArray[np.bool_] = np.stack([z - NEAR_M, kx - x, kx + x, ky - y, ky + y], axis=1) <= 0
        return out

    def _project(self, pc: F64) -> F64:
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
            return px.reshape(-1, 2)
        k1, k2, p1, p2, k3 = self._dist
        fx, fy, cx, cy = self._f
        x, y = xy[:, 0], xy[:, 1]
        x2, y2, xy2 = x * x, y * y, 2 * x * y
        r2 = x2 + y2
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        out = np.empty_like(xy)
        out[:, 0] = fx * (x * radial + p1 * xy2 + p2 * (r2 + 2 * x2)) + cx
        out[:, 1] = fy * (y * radial + p1 * (r2 + 2 * y2) + p2 * xy2) + cy
        return out

    def _to_target(self, px: F64, target: _Target) -> F64:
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

    def _outline(self, poly: F64, target: _Target) -> F64:
        """Target pixels along the edges of a camera-frame polygon in front of the camera, so that its distorted
        outline follows the lens curvature (a straight edge stays straight in normalised coordinates)."""
        xy = poly[:, :2] / poly[:, 2:3]
        d = np.concatenate([xy[1:], xy[:1]]) - xy
        pts = (xy[:, None, :] + d[:, None, :] * _EDGE_T[None, :, None]).reshape(-1, 2)
        return self._to_target(self._distort(pts), target)

    @staticmethod
    def _fixed(px: F64) -> I32:
        return np.rint(px * 16.0).astype(np.int32)

    # -- drawing primitives --------------------------------------------------------------------
    def _poly(self, pc: F64, colour: Colour) -> None:
        """Fill a convex camera-frame polygon, clipped to the frustum."""
        clipped = pc if self._inside(pc).all() else self._clip(pc)
        if clipped is not None:
            px = self._outline(clipped, self._tgt)
            cv2.fillPoly(self._img, [self._fixed(px)], colour, cv2.LINE_AA, 4)

    def _fill(self, idx: npt.NDArray[np.intp] | slice, colour: Colour) -> None:
        """Fill the convex polygon of frame vertices ``idx``."""
        if self._ok[idx].all():
            cv2.fillConvexPoly(self._img, self._px[idx], colour, cv2.LINE_AA, 4)
        else:
            self._poly(self._vc[idx], colour)

    def _line(self, a: int, b: int, radius_m: float, colour: Colour) -> None:
        """A thin rod between frame vertices ``a`` and ``b`` (dropped unless wholly in the frustum)."""
        if self._ok[a] and self._ok[b]:
            t = max(1, round(self._f[0] * self._pxscale * 4 * radius_m / float(self._vc[a, 2] + self._vc[b, 2])))
            pa, pb = self._px[a].tolist(), self._px[b].tolist()
            cv2.line(self._img, (pa[0], pa[1]), (pb[0], pb[1]), colour, t, cv2.LINE_AA, 4)

    def _limb(self, a: int, b: int, ra: float, rb: float, colour: Colour) -> None:
        """A tapered capsule between frame vertices ``a`` (radius ``ra``) and ``b`` (radius ``rb``)."""
        if not (self._ok[a] and self._ok[b]):
            pa, pb = self._vc[a], self._vc[b]
            if max(pa[2], pb[2]) < NEAR_M:
                return
            side = _cross(pb - pa, pa + pb)
            side /= max(float(np.linalg.norm(side)), 1e-12)
            self._poly(np.array([pa + ra * side, pb + rb * side, pb - rb * side, pa - ra * side]), colour)
            return
        (xa, ya), (xb, yb) = self._px[a].tolist(), self._px[b].tolist()
        f = 16.0 * self._f[0] * self._pxscale
        fa, fb = f * ra / float(self._vc[a, 2]), f * rb / float(self._vc[b, 2])
        dx, dy = xb - xa, yb - ya
        norm = max(math.hypot(dx, dy), 1e-9)
        nx, ny = -dy / norm, dx / norm
        quad = np.array([[xa + fa * nx, ya + fa * ny], [xb + fb * nx, yb + fb * ny], [xb - fb * nx, yb - fb * ny],
                         [xa - fa * nx, ya - fa * ny]], dtype=np.int32)  # fmt: skip
        cv2.fillConvexPoly(self._img, quad, colour, cv2.LINE_AA, 4)
        cv2.circle(self._img, (xa, ya), round(fa), colour, -1, cv2.LINE_AA, 4)
        cv2.circle(self._img, (xb, yb), round(fb), colour, -1, cv2.LINE_AA, 4)

    def _sphere(self, centre: F64, radius: float, colour: Colour) -> None:
        """The silhouette of a sphere: its circle of tangency seen from the camera."""
        v = centre - self._p
        d2 = float(v @ v)
        if d2 <= radius * radius * 1.01:
            return
        u = v / math.sqrt(d2)
        a = _cross(u, UP if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0]))
        a /= np.linalg.norm(a)
        b = _cross(u, a)
        rr = radius * math.sqrt(1.0 - radius * radius / d2)
        t = np.linspace(0, 2 * np.pi, 24, endpoint=False)[:, None]
        ring = self._cam(centre - u * (radius * radius / math.sqrt(d2)) + rr * (np.cos(t) * a + np.sin(t) * b))
        if self._inside(ring).all():
            cv2.fillConvexPoly(self._img, self._fixed(self._to_target(self._project(ring), self._tgt)), colour,
                               cv2.LINE_AA, 4)  # fmt: skip
        else:
            self._poly(ring, colour)

    def _plane(self, plane: Plane, target: _Target) -> None:
        """Resample a textured rectangle into ``target`` through the lens model, from a suitable mipmap level."""
        if plane.normal is not None and float(plane.normal @ (self._p - plane.origin)) <= 0:
            return
        poly = self._clip(self._cam(plane.corners))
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
        f_t = self._f[0] / target.scale[0]
        dist = abs(float(plane.unit_normal @ (self._p - plane.origin)))
        texels2 = z[len(z) // 2] ** 3 / (f_t * f_t * plane.texel_m**2 * max(dist, 1e-6))
        level = min(max(math.floor(0.5 * math.log2(max(texels2, 1e-12)) + 0.4), 0), len(plane.levels) - 1)
        # Undistorted pixel -> texel of that level: inverse of K [R du, R dv, R o + t], then the level's scaling.
        m = (self._rcw @ plane.basis).tolist()
        t = self._tcw.tolist()
        for row in range(3):
            m[row][2] += t[row]
        inv = _mat_mul(_inv3(m), self._k_inv)
        sc = 0.5**level
        inv[0] = [sc * inv[0][c] + (0.5 * sc - 0.5) * inv[2][c] for c in range(3)]
        inv[1] = [sc * inv[1][c] + (0.5 * sc - 0.5) * inv[2][c] for c in range(3)]
        # Texel coordinates of every target pixel: the homography on the grid, interpolated to pixels.
        g = target.grid
        gx0, gy0, gx1, gy1 = x0 // GRID, y0 // GRID, -(-x1 // GRID), -(-y1 // GRID)
        coarse = cv2.perspectiveTransform(g[gy0 : gy1 + 2, gx0 : gx1 + 2], np.array(inv))
        cv2.patchNaNs(coarse, 0.0)
        np.clip(coarse, -30000.0, 30000.0, out=coarse)
        fine = cv2.resize(coarse, ((gx1 - gx0 + 2) * GRID, (gy1 - gy0 + 2) * GRID), interpolation=cv2.INTER_LINEAR)
        ox, oy = GRID * (1 - gx0), GRID * (1 - gy0)
        m1, m2 = cv2.convertMaps(fine[y0 + oy : y1 + oy, x0 + ox : x1 + ox], None, cv2.CV_16SC2)
        tmp, mask = target.tmp[y0:y1, x0:x1], target.mask[y0:y1, x0:x1]
        cv2.remap(plane.levels[level], m1, m2, cv2.INTER_LINEAR, dst=tmp, borderMode=cv2.BORDER_REPLICATE)
        mask.fill(0)
        pts = [self._fixed(px - [x0, y0])]
        cv2.fillPoly(mask, pts, 255, cv2.LINE_8, 4)
        cv2.polylines(mask, pts, True, 255, 1, cv2.LINE_8, 4)
        cv2.copyTo(tmp, mask, target.img[y0:y1, x0:x1])

    def _box(self, o: int, rot: F64, colours: list[Colour]) -> None:
        """The camera-facing faces of a box with frame vertices ``o .. o + 7`` and axes ``rot`` (columns)."""
        first = self._w[o + BOX_FACES[:, 0]]
        vis = (np.einsum("fk,fk->f", box_normals(rot[None])[0], self._p - first) > 0).tolist()
        inside = bool(self._ok[o : o + 8].all())
        p8 = self._px[o : o + 8]
        for f in range(6):
            if vis[f] and inside:
                cv2.fillConvexPoly(self._img, p8[BOX_FACES[f]], colours[f], cv2.LINE_AA, 4)
            elif vis[f]:
                self._poly(self._vc[BOX_FACES[f] + o], colours[f])

    # -- scene parts ---------------------------------------------------------------------------
    def _cup(self, o: int, xy: F64, top_visible: bool, has_water: bool) -> None:
        """A cup whose vertices start at ``o``: bottom ring, top ring, water ring (RING each)."""
        sl = slice(o, o + 3 * RING)
        if self._out[sl].all(axis=0).any():  # wholly outside one clip plane
            return
        inside = bool(self._ok[sl].all())
        px = self._px[sl]
        dx, dy = float(self._p[0] - xy[0]), float(self._p[1] - xy[1])
        dist = math.hypot(dx, dy)
        if dist > S.CUP_RADIUS_M:  # the visible side in three tones, as band polygons
            phi, half = math.atan2(dy, dx), math.acos(S.CUP_RADIUS_M / dist)
            k0, k1 = math.floor((phi - half) / CUP_STEP), math.ceil((phi + half) / CUP_STEP)
            for idx, quads, colour in _cup_bands(k0 % RING, k1 - k0):
                if inside:
                    cv2.fillPoly(self._img, [px[idx]], colour, cv2.LINE_AA, 4)
                else:
                    for quad in quads:
                        self._poly(self._vc[quad + o], colour)
        if not top_visible:
            return
        if not inside:
            self._poly(self._vc[o + RING : o + 2 * RING], CUP_INSIDE_BGR)
            return
        img, rim = self._img, px[RING : 2 * RING]
        cv2.fillConvexPoly(img, rim, CUP_INSIDE_BGR, cv2.LINE_AA, 4)
        if has_water:
            area, inter = cv2.intersectConvexConvex(rim.astype(np.float32), px[2 * RING :].astype(np.float32))
            if area > 0 and inter is not None:
                cv2.fillConvexPoly(img, np.rint(inter.reshape(-1, 2)).astype(np.int32), WATER_BGR, cv2.LINE_AA, 4)
        cv2.polylines(img, [rim], True, (245, 248, 250), 1, cv2.LINE_AA, 4)

    def _puzzle(self, k: int) -> None:
        """A puzzle: its plate (textured with studs when they are at least 3 px apart, else flat) and pieces."""
        self._static_boxes(f"plate{k}")
        b = self._groups[f"plate{k}"][0]
        if self._f[0] * T.STUD_PITCH_M / max(float(self._sbox_z[b]), 1e-6) >= 3.0:
            self._plane(self._plates[k], self._full)
        elif self._p[2] > self._plates[k].origin[2]:
            idx = self._sface_vidx[6 * b + 4]
            self._fill(idx, self._sface_colours[6 * b + 4])
        self._static_boxes(f"lego{k}")

    def _static_boxes(self, group: str) -> None:
        """The camera-facing faces of a group of static boxes, farthest box first."""
        ids = self._groups[group]
        if len(ids) > 1:
            ids = [ids[k] for k in np.argsort(-self._sbox_z[ids]).tolist()]
        fast, slow, colours = self._sface_fast, self._sface_slow, self._sface_colours
        pf = self._sface_px_full if self._tgt is self._full else self._sface_px_half
        img = self._img
        for b in ids:
            for f in range(6 * b, 6 * b + 6):
                if fast[f]:
                    cv2.fillConvexPoly(img, pf[f], colours[f], cv2.LINE_AA, 4)
                elif slow[f]:
                    self._poly(self._vc[self._sface_vidx[f]], colours[f])

    def _head(self, o: int, p: int, rh: F64) -> None:
        """The partner's neck, hair and (when it faces the camera) face; head vertices from ``o``."""

        def at(name: str) -> slice:
            s = HEAD[name]
            return slice(s.start + o, s.stop + o)

        skin, hair = SKIN_BGR[p], HAIR_BGR[p]
        self._limb(o + HEAD["neck"].start, o + len(HEAD_LOCAL), 0.045, 0.05, shade(skin, -LIGHT))
        self._sphere(self._w[o + HEAD["hair"].start], 0.098, hair)
        if float(rh[:, 0] @ (self._p - self._w[at("face")].mean(axis=0))) <= 0:
            return
        self._fill(at("face"), skin)
        self._fill(at("fringe"), hair)
        for name in ("l", "r"):
            self._fill(at(f"eye_{name}"), (235, 240, 245))
            self._fill(at(f"iris_{name}"), (40, 50, 70))
            self._line(at(f"brow_{name}").start, at(f"brow_{name}").start + 1, 0.003, hair)
        self._fill(at("nose"), (int(skin[0] * 0.8), int(skin[1] * 0.8), int(skin[2] * 0.8)))
        self._fill(at("mouth"), (90, 90, 170))
        g = at("glasses")
        for a in range(g.start, g.stop - 1):
            self._line(a, a + 1, 0.004, GLASSES_BGR)
        for name in ("l", "r"):
            self._line(at(f"ecam_{name}").start, at(f"ecam_{name}").start + 1, 0.004, GLASSES_BGR)
        self._box(at("wcam").start, rh, [GLASSES_BGR] * 6)

    def _arm(self, p: int, head: F64, palm: F64, q: npt.ArrayLike) -> tuple[F64, F64]:
        """World points of participant ``p``'s right arm: shoulder, elbow, wrist, hand box (8), fingers (10)."""
        side = S.SIDES[p]
        rw = quat_to_matrix(q)
        wrist = palm - rw @ np.asarray(S.PALM_OFFSET_M)
        shoulder = side.shoulder + (head - side.eyes) * [0.8, 0.8, 0.5]
        d = wrist - shoulder
        length = float(np.linalg.norm(d))
        u = d / max(length, 1e-9)
        dist = min(max(length, 0.05), UPPER_ARM_M + FOREARM_M - 1e-3)
        pole = -side.left - 0.5 * side.forward - 0.6 * UP
        pole -= (pole @ u) * u
        pole /= max(float(np.linalg.norm(pole)), 1e-9)
        a = (UPPER_ARM_M**2 - FOREARM_M**2 + dist**2) / (2 * dist)
        elbow = shoulder + a * u + math.sqrt(max(UPPER_ARM_M**2 - a * a, 0.0)) * pole
        hand = box_verts((wrist + rw @ HAND_BOX[0])[None], rw[None], HAND_BOX[1][None])[0]
        fingers = wrist + FINGERS.reshape(-1, 3) @ rw.T
        return np.concatenate([np.stack([shoulder, elbow, wrist]), hand, fingers]), rw

    def _arm_items(self, o: int, p: int, rw: F64) -> list[Item]:
        skin, shirt = SKIN_BGR[p], SHIRT_BGR[p]
        tone = shade(skin, rw[:, 2])
        tones = (tone, (int(tone[0] * 0.93), int(tone[1] * 0.93), int(tone[2] * 0.93)))
        colours = face_colours([skin], box_normals(rw[None]))[0]

        def hand() -> None:
            self._box(o + 3, rw, colours)
            for k in range(5):
                self._line(o + 11 + 2 * k, o + 12 + 2 * k, 0.009, tones[k % 2])

        z = self._vc[o : o + 3, 2].tolist()
        upper, fore = shade(shirt, -UP), shade(skin, LIGHT)
        return [
            (0.5 * (z[0] + z[1]), lambda: self._limb(o, o + 1, 0.048, 0.04, upper)),
            (0.5 * (z[1] + z[2]), lambda: self._limb(o + 1, o + 2, 0.036, 0.028, fore)),
            (float(self._vc[o + 3 : o + 11, 2].mean()), hand),
        ]

    def _torso(self, p: int, head: F64) -> F64:
        """The partner's torso box (8 vertices) and the ends of the shoulder line."""
        side = S.SIDES[p]
        top = head[2] - 0.22
        centre = np.array([head[0], head[1], (top + 0.45) / 2]) - 0.09 * side.forward
        verts = box_verts(centre[None], seat_rotation(side)[None], np.array([[0.11, 0.18, (top - 0.45) / 2]]))[0]
        shoulder = centre + [0.0, 0.0, (top - 0.45) / 2 - 0.03]
        return np.concatenate([verts, [shoulder + 0.17 * side.left, shoulder - 0.17 * side.left]])

    # -- the frame -----------------------------------------------------------------------------
    def render(self, cam_p_m: npt.ArrayLike, cam_q_xyzw: npt.ArrayLike, state: SceneState, i: int) -> Image:
        """Frame ``(height, width, 3)`` BGR uint8 seen from the camera whose optical frame (X right, Y down,
        Z forward) has world pose (``cam_p_m`` (3,), ``cam_q_xyzw`` (4,)): the rotation maps camera-frame vectors
        to world vectors. ``state`` at index ``i`` is the scene at this frame."""
        self._p = np.asarray(cam_p_m, dtype=np.float64).reshape(3)
        self._rcw = quat_to_matrix(cam_q_xyzw).T
        self._tcw = -self._rcw @ self._p
        partner, viewer = self.partner, self.viewer
        heads = np.asarray(state.heads_p_m[i], dtype=np.float64)
        cups = np.asarray(state.cups_m[i], dtype=np.float64)
        # All of the frame's vertices, transformed and projected at once.
        rh = quat_to_matrix(state.heads_q_xyzw[i][partner])
        arms = [self._arm(p, heads[p], np.asarray(state.palms_m[i][p], np.float64), state.wrists_q_xyzw[i][p])
                for p in (partner, viewer)]  # fmt: skip
        blocks = [
            self._static,
            self._torso(partner, heads[partner]),
            heads[partner] + HEAD_LOCAL @ rh.T,
            (heads[partner] - 0.06 * S.SIDES[partner].forward - [0.0, 0.0, 0.2])[None],
            arms[0][0],
            arms[1][0],
            (cups[:, None, :] + self._cup_rings).reshape(-1, 3),
        ]
        o_torso, o_head, _, o_arm0, o_arm1, o_cups = np.cumsum([len(b) for b in blocks[:-1]]).tolist()
        self._w = np.concatenate(blocks)
        self._vc = self._cam(self._w)
        self._out = self._outside(self._vc)
        self._ok = ~self._out.any(axis=1)
        px = self._project(self._vc)
        self._px_full = self._fixed(px)
        self._px_half = self._fixed(self._to_target(px, self._half))
        # Static box faces: visible ones, and those wholly in the frustum (fast path).
        vis = np.einsum("fk,fk->f", self._sface_normals, self._p - self._sface_first) > 1e-9
        vis[self._sface_hidden] = False
        inside = self._ok[self._sface_vidx].all(axis=1)
        culled = self._out[self._sface_vidx].all(axis=1).any(axis=1)  # wholly outside one clip plane
        self._sface_fast, self._sface_slow = (vis & inside).tolist(), (vis & ~inside & ~culled).tolist()
        self._sface_px_full, self._sface_px_half = self._px_full[self._sface_vidx], self._px_half[self._sface_vidx]
        self._sbox_z = self._cam(self._sbox_centres)[:, 2]

        # Behind and below the table top: half resolution, upscaled.
        half = self._half
        self._use(half)
        half.img.fill(BACKGROUND_GREY)
        for plane in self._room:
            self._plane(plane, half)
        self._static_boxes("chair")
        self._box(o_torso, seat_rotation(S.SIDES[partner]), self._torso_colours[partner])
        self._limb(o_torso + 8, o_torso + 9, 0.05, 0.05, shade(SHIRT_BGR[partner], LIGHT))
        self._static_boxes("legs")
        self._static_boxes("slab")
        self._plane(self._table_top, half)
        # The exposure drift, on the background layer (most of the image; cheaper than the whole frame).
        cv2.convertScaleAbs(half.img, half.img, float(self._gain[i % len(self._gain)]))
        self._use(self._full)
        cv2.resize(half.img, self.camera.size, dst=self._full.img, interpolation=cv2.INTER_CUBIC)

        # On and above the table, far to near.
        items: list[Item] = []
        for k, s in enumerate(S.SIDES):
            items.append((float(self._cam(s.puzzle_centre[None])[0, 2]), lambda k=k: self._puzzle(k)))
        n_cup = 3 * RING
        for k, c in enumerate(cups):
            o = o_cups + n_cup * k
            top_visible = bool(self._p[2] > c[2] + S.CUP_HEIGHT_M)
            has_water = S.FILL_FRACTION[S.CUP_FILLS[k % 3]] > 0
            draw = lambda o=o, c=c, t=top_visible, hw=has_water: self._cup(o, c[:2], t, hw)  # noqa: E731
            items.append((float(self._vc[o : o + 2 * RING, 2].mean()), draw))
        items.append((float(self._vc[o_head, 2]), lambda: self._head(o_head, partner, rh)))
        items += self._arm_items(o_arm0, partner, arms[0][1]) + self._arm_items(o_arm1, viewer, arms[1][1])
        items.sort(key=lambda it: -it[0])
        for depth, draw_item in items:
            if depth > -0.3:
                draw_item()
        return self._finish(i)

    def _finish(self, i: int) -> Image:
        """Sensor noise (the difference of two uniform integer noises, at a random offset in a bank).

        The frame is written into an array of a small pool that the caller no longer references (its
        reference count says so), else into a new one: fresh arrays cost page faults at every frame.
        """
        h, w = self._full.img.shape[:2]
        ox, oy = self._noise_xy[i % len(self._noise_xy)].tolist()
        out = next((b for b in self._out_pool if sys.getrefcount(b) <= self._pool_refs), None)
        if out is None:
            out = np.empty((h, w, 3), np.uint8)
            if len(self._out_pool) < 3:
                self._out_pool.append(out)
        cv2.add(self._full.img, self._noise_pos[oy : oy + h, ox : ox + w], dst=out)
        cv2.subtract(out, self._noise_neg[64 - oy : 64 - oy + h, 64 - ox : 64 - ox + w], dst=out)
        return out

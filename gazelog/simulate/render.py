"""The world-camera video of the handover study (paper 000, Fig. 1), rendered with OpenCV.

:class:`WorldRenderer` draws what one participant's head-mounted Pupil Core world camera sees:
the textured room, the table, both puzzles with their LEGO pieces, the six cups, the partner
(chair, torso, head with face, hair and glasses, right arm and hand) and the wearer's own right
arm and hand. No gaze marker: a real ``world.mp4`` has none.

This module is the scene: its geometry, colours, lighting and drawing order. The drawing itself,
geometrically exact through the camera's lens model (frustum clipping, distorted outlines, textured
planes resampled per pixel), is :class:`gazelog.simulate.raster.LensRaster`'s. The room, the table
top and the puzzle plates are textured planes; everything else is flat-shaded polygons, all of a
frame's vertices projected in one batch. Objects are drawn far to near (painter's algorithm): the
background (room, chair, the partner's torso, table) at half resolution, upscaled, then everything
on and above the table at full resolution. Mild sensor noise (every frame) and a slow exposure
drift (of the background layer) come from a generator seeded by ``room_seed`` and the viewer.

Not drawn: the wearer's own body other than the right arm, both left arms, the partner's legs.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence

import cv2
import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d

from gazelog.simulate import scene as S
from gazelog.simulate import textures as T
from gazelog.simulate.camera import WorldCamera
from gazelog.simulate.raster import (
    BOX_SIGNS,
    SHIFT,
    Colour,
    FramePool,
    Image,
    LensRaster,
    Plane,
    StaticBoxes,
    box_normals,
    quat_to_matrix,
)
from gazelog.simulate.scene import SceneState, Side

F64 = npt.NDArray[np.float64]
Item = tuple[float, Callable[[], None]]

#: Object colours (BGR, before shading), by participant where they differ.
CUP_BGR: Colour = (236, 241, 244)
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


#: Sensor noise: a sum of two uniform integers in [0, NOISE_AMP] added to every pixel (the background layer is
#: darkened by NOISE_AMP first, so that its noise has zero mean); exposure gain within 1 +- GAIN_AMP.
NOISE_AMP = 3
GAIN_AMP = 0.025
UP = np.array([0.0, 0.0, 1.0])
#: Lambert shading: ``colour * (AMBIENT + DIFFUSE * max(0, normal . LIGHT))``, light mostly from the ceiling.
LIGHT = np.array([0.25, 0.35, 0.9]) / np.linalg.norm([0.25, 0.35, 0.9])
AMBIENT, DIFFUSE = 0.72, 0.3
UPPER_ARM_M, FOREARM_M = 0.29, 0.27
RING = 16
_ANG = np.linspace(0, 2 * np.pi, RING, endpoint=False)
UNIT_RING = np.stack([np.cos(_ANG), np.sin(_ANG), np.zeros(RING)], axis=1)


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
    [
        [[0.115, y, -0.012], [0.115 + ln, y, -0.03]]
        for y, ln in ((-0.03, 0.06), (-0.01, 0.075), (0.01, 0.08), (0.03, 0.075))
    ]
    + [[[0.05, 0.04, -0.02], [0.11, 0.075, -0.035]]]
)


CUP_STEP = 2 * math.pi / RING


@functools.cache
def _cup_bands(
    k0: int, count: int, tones: int
) -> list[tuple[npt.NDArray[np.intp], list[npt.NDArray[np.intp]], Colour]]:
    """The visible side of a cup, ring vertices ``k0 .. k0 + count``, in ``tones`` bands: per band, the outline's
    vertex indices (bottom ring forward, top ring back), its facets (for clipping) and its colour."""
    out = []
    cuts = [k0 + round(j * count / tones) for j in range(tones + 1)]
    for a, b in itertools.pairwise(cuts):
        if b <= a:
            continue
        ring = [k % RING for k in range(a, b + 1)]
        mid = 0.5 * (a + b) * CUP_STEP
        colour = shade(CUP_BGR, (math.cos(mid), math.sin(mid), 0.0))
        idx = np.array(ring + [RING + k for k in reversed(ring)])
        quads = [np.array([ring[k], ring[k + 1], RING + ring[k + 1], RING + ring[k]]) for k in range(len(ring) - 1)]
        out.append((idx, quads, colour))
    return out


#: The hand in the palm-centred wrist frame: the wrist, the palm box's vertices, the fingers' end points.
HAND_LOCAL = np.concatenate(
    [np.zeros((1, 3)), HAND_BOX[0] + BOX_SIGNS * HAND_BOX[1], FINGERS.reshape(-1, 3)]
) - np.asarray(S.PALM_OFFSET_M)


def shade(colour: Sequence[float], normal: Sequence[float] | F64) -> Colour:
    """Lambert-shaded ``colour`` of a surface with unit ``normal``."""
    s = AMBIENT + DIFFUSE * max(0.0, float(normal[0] * LIGHT[0] + normal[1] * LIGHT[1] + normal[2] * LIGHT[2]))
    return (int(colour[0] * s), int(colour[1] * s), int(colour[2] * s))


def seat_rotation(side: Side) -> F64:
    """Columns: the side's forward, left and up directions."""
    return np.stack([side.forward, side.left, UP], axis=1)


def face_colours(colours: npt.ArrayLike, normals: F64) -> list[list[Colour]]:
    """Lambert-shaded colour of every face (B, 6)."""
    s = AMBIENT + DIFFUSE * np.clip(normals @ LIGHT, 0.0, None)
    c = (np.asarray(colours, dtype=np.float64).reshape(-1, 1, 3) * s[:, :, None]).astype(int)
    return [[(int(f[0]), int(f[1]), int(f[2])) for f in b] for b in c]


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
        self._r = LensRaster(camera)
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
        self._table_top = Plane.make(
            T.table_top(rng, tt), corner, np.array([0, tt, 0.0]), np.array([tt, 0, 0.0]), normal=UP
        )
        plate = T.baseplate(PLATE_BGR, 2 * hs)
        self._plates = [
            Plane.make(
                plate, s.puzzle_centre - [hs, hs, 0.0], np.array([pt, 0, 0.0]), np.array([0, pt, 0.0]), normal=UP
            )
            for s in S.SIDES
        ]
        self._eyes = [s.eyes for s in S.SIDES]
        self._shoulders = [s.shoulder for s in S.SIDES]
        self._forward = [s.forward for s in S.SIDES]
        self._left = [s.left for s in S.SIDES]
        self._seat_rot = [seat_rotation(s) for s in S.SIDES]
        self._poles = [(-s.left - 0.5 * s.forward - 0.6 * UP).tolist() for s in S.SIDES]
        self._static_geometry()
        nrng = np.random.default_rng([room_seed, 1 + viewer])
        shape = (h + 64, w + 64, 3)
        self._noise = (nrng.integers(0, NOISE_AMP + 1, shape) + nrng.integers(0, NOISE_AMP + 1, shape)).astype(np.uint8)
        self._noise_xy = nrng.integers(0, 65, (4096, 2))
        drift = gaussian_filter1d(nrng.standard_normal(4096), 40.0, mode="wrap")
        self._gain = 1.0 + GAIN_AMP * drift / (np.abs(drift).max() + 1e-12)
        self._frames = FramePool((h, w, 3))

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
                leg = np.array([sx * (hd - 0.05), sy * (hw - 0.05), (top - 0.04) / 2])
                add(leg, eye, (0.025, 0.025, (top - 0.04) / 2), METAL_BGR)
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
            ids = [
                add(c, r, (S.LEGO_SIZE_M / 2, S.LEGO_SIZE_M / 2, S.LEGO_HEIGHT_M / 2), col)
                for c, col in zip(pieces, LEGO_BGR, strict=True)
            ]
            self._groups[f"plate{k}"] = [plate]
            self._groups[f"lego{k}"] = ids
        r = np.array(rots)
        self._boxes = StaticBoxes(
            self._r,
            np.array(centres),
            r,
            np.array(halves),
            colours=[c for b in face_colours(colours, box_normals(r)) for c in b],
            # The table top and the puzzle tops are textured planes.
            hidden=[6 * b + 4 for b in self._groups["slab"] + self._groups["plate0"] + self._groups["plate1"]],
        )
        self._torso_colours = [
            face_colours([SHIRT_BGR[p]], box_normals(seat_rotation(S.SIDES[p])[None]))[0] for p in (0, 1)
        ]
        # Each cup's bottom, top and water rings around its base centre.
        ring = UNIT_RING * S.CUP_RADIUS_M
        self._cup_rings = np.array(
            [
                np.concatenate(
                    [ring, ring + S.CUP_HEIGHT_M * UP, 0.92 * ring + (0.008 + f * (S.CUP_HEIGHT_M - 0.01)) * UP]
                )
                for f in (S.FILL_FRACTION[S.CUP_FILLS[k % 3]] for k in range(len(S.CUP_IDS)))
            ]
        )

    # -- scene parts ---------------------------------------------------------------------------
    def _cup(self, o: int, xy: F64, top_visible: bool, has_water: bool) -> None:
        """A cup whose vertices start at ``o``: bottom ring, top ring, water ring (RING each)."""
        r = self._r
        sl = slice(o, o + 3 * RING)
        if r.out[sl].all(axis=0).any():  # wholly outside one clip plane
            return
        inside = bool(r.ok[sl].all())
        px = r.px[sl]
        dx, dy = float(r.p[0] - xy[0]), float(r.p[1] - xy[1])
        dist = math.hypot(dx, dy)
        if dist > S.CUP_RADIUS_M:  # the visible side in three tones, as band polygons
            phi, half = math.atan2(dy, dx), math.acos(S.CUP_RADIUS_M / dist)
            k0, k1 = math.floor((phi - half) / CUP_STEP), math.ceil((phi + half) / CUP_STEP)
            near = r.f[0] * S.CUP_HEIGHT_M / max(float(r.vc[o, 2]), 1e-6) > 25.0  # shaded when > 25 px tall
            for idx, quads, colour in _cup_bands(k0 % RING, k1 - k0, 3 if near else 1):
                if inside:
                    cv2.fillPoly(r.img, [px[idx]], colour, cv2.LINE_AA, SHIFT)
                else:
                    for quad in quads:
                        r.poly(r.vc[quad + o], colour)
        if not top_visible:
            return
        if not inside:
            r.poly(r.vc[o + RING : o + 2 * RING], CUP_INSIDE_BGR)
            return
        img, rim = r.img, px[RING : 2 * RING]
        cv2.fillConvexPoly(img, rim, CUP_INSIDE_BGR, cv2.LINE_AA, SHIFT)
        if has_water:
            area, inter = cv2.intersectConvexConvex(rim.astype(np.float32), px[2 * RING :].astype(np.float32))
            if area > 0 and inter is not None:
                cv2.fillConvexPoly(img, np.rint(inter.reshape(-1, 2)).astype(np.int32), WATER_BGR, cv2.LINE_AA, SHIFT)
        cv2.polylines(img, [rim], True, (245, 248, 250), 1, cv2.LINE_AA, SHIFT)

    def _puzzle(self, k: int) -> None:
        """A puzzle: its plate (textured with studs when they are at least 4 px apart, else flat) and pieces."""
        r, boxes = self._r, self._boxes
        boxes.draw(self._groups[f"plate{k}"])
        b = self._groups[f"plate{k}"][0]
        if r.f[0] * T.STUD_PITCH_M / max(float(boxes.z[b]), 1e-6) >= 4.0:
            r.plane(self._plates[k])
        elif r.p[2] > self._plates[k].origin[2]:
            r.fill(boxes.face_vidx[6 * b + 4], boxes.face_colours[6 * b + 4])
        boxes.draw(self._groups[f"lego{k}"])

    def _head(self, o: int, p: int, rh: F64) -> None:
        """The partner's neck, hair and (when it faces the camera) face; head vertices from ``o``."""
        r = self._r

        def at(name: str) -> slice:
            s = HEAD[name]
            return slice(s.start + o, s.stop + o)

        skin, hair = SKIN_BGR[p], HAIR_BGR[p]
        r.limb(o + HEAD["neck"].start, o + len(HEAD_LOCAL), 0.045, 0.05, shade(skin, -LIGHT))
        r.sphere(r.world[o + HEAD["hair"].start], 0.098, hair)
        if float(rh[:, 0] @ (r.p - r.world[at("face")].mean(axis=0))) <= 0:
            return
        r.fill(at("face"), skin)
        r.fill(at("fringe"), hair)
        for name in ("l", "r"):
            r.fill(at(f"eye_{name}"), (235, 240, 245))
            r.fill(at(f"iris_{name}"), (40, 50, 70))
            r.line(at(f"brow_{name}").start, at(f"brow_{name}").start + 1, 0.003, hair)
        r.fill(at("nose"), (int(skin[0] * 0.8), int(skin[1] * 0.8), int(skin[2] * 0.8)))
        r.fill(at("mouth"), (90, 90, 170))
        g = at("glasses")
        for a in range(g.start, g.stop - 1):
            r.line(a, a + 1, 0.004, GLASSES_BGR)
        for name in ("l", "r"):
            r.line(at(f"ecam_{name}").start, at(f"ecam_{name}").start + 1, 0.004, GLASSES_BGR)
        r.box(at("wcam").start, rh, [GLASSES_BGR] * 6)

    def _arm(self, p: int, head: F64, palm: F64, q: npt.ArrayLike) -> tuple[F64, F64]:
        """World points of participant ``p``'s right arm: shoulder, elbow, wrist, hand box (8), fingers (10).

        The elbow solves the two-link arm from the shoulder (which follows the head) to the wrist, bent outwards,
        backwards and down."""
        rw = quat_to_matrix(q)
        hand = palm + HAND_LOCAL @ rw.T  # wrist, hand box, fingers
        wrist = hand[0]
        shoulder = self._shoulders[p] + (head - self._eyes[p]) * [0.8, 0.8, 0.5]
        d = (wrist - shoulder).tolist()
        length = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        u = [c / max(length, 1e-9) for c in d]
        dist = min(max(length, 0.05), UPPER_ARM_M + FOREARM_M - 1e-3)
        pole = self._poles[p]
        pu = pole[0] * u[0] + pole[1] * u[1] + pole[2] * u[2]
        perp = [pole[k] - pu * u[k] for k in range(3)]
        norm = max(math.sqrt(perp[0] ** 2 + perp[1] ** 2 + perp[2] ** 2), 1e-9)
        a = (UPPER_ARM_M**2 - FOREARM_M**2 + dist**2) / (2 * dist)
        h = math.sqrt(max(UPPER_ARM_M**2 - a * a, 0.0)) / norm
        elbow = shoulder + [a * u[k] + h * perp[k] for k in range(3)]
        return np.concatenate([np.stack([shoulder, elbow]), hand]), rw

    def _arm_items(self, o: int, p: int, rw: F64) -> list[Item]:
        skin, shirt = SKIN_BGR[p], SHIRT_BGR[p]
        tone = shade(skin, rw[:, 2])
        tones = (tone, (int(tone[0] * 0.93), int(tone[1] * 0.93), int(tone[2] * 0.93)))
        colours = face_colours([skin], box_normals(rw[None]))[0]

        r = self._r

        def hand() -> None:
            r.box(o + 3, rw, colours)
            for k in range(5):
                r.line(o + 11 + 2 * k, o + 12 + 2 * k, 0.009, tones[k % 2])

        z = r.vc[o : o + 3, 2].tolist()
        upper, fore = shade(shirt, -UP), shade(skin, LIGHT)
        return [
            (0.5 * (z[0] + z[1]), lambda: r.limb(o, o + 1, 0.048, 0.04, upper)),
            (0.5 * (z[1] + z[2]), lambda: r.limb(o + 1, o + 2, 0.036, 0.028, fore)),
            (float(r.vc[o + 3 : o + 11, 2].mean()), hand),
        ]

    def _torso(self, p: int, head: F64) -> F64:
        """The partner's torso box (8 vertices) and the ends of the shoulder line."""
        fwd, left, rot = self._forward[p], self._left[p], self._seat_rot[p]
        top = float(head[2]) - 0.22
        half_h = (top - 0.45) / 2
        centre = np.array([head[0], head[1], (top + 0.45) / 2]) - 0.09 * fwd
        verts = centre + (BOX_SIGNS * [0.11, 0.18, half_h]) @ rot.T
        shoulder = centre + (half_h - 0.03) * UP
        return np.concatenate([verts, [shoulder + 0.17 * left, shoulder - 0.17 * left]])

    # -- the frame -----------------------------------------------------------------------------
    def render(self, cam_p_m: npt.ArrayLike, cam_q_xyzw: npt.ArrayLike, state: SceneState, i: int) -> Image:
        """Frame ``(height, width, 3)`` BGR uint8 seen from the camera whose optical frame (X right, Y down,
        Z forward) has world pose (``cam_p_m`` (3,), ``cam_q_xyzw`` (4,)): the rotation maps camera-frame vectors
        to world vectors. ``state`` at index ``i`` is the scene at this frame."""
        r = self._r
        r.set_pose(cam_p_m, cam_q_xyzw)
        partner, viewer = self.partner, self.viewer
        heads = np.asarray(state.heads_p_m[i], dtype=np.float64)
        cups = np.asarray(state.cups_m[i], dtype=np.float64)
        # All of the frame's vertices, transformed and projected at once.
        rh = quat_to_matrix(state.heads_q_xyzw[i][partner])
        arms = [
            self._arm(p, heads[p], np.asarray(state.palms_m[i][p], np.float64), state.wrists_q_xyzw[i][p])
            for p in (partner, viewer)
        ]
        blocks = [
            self._boxes.verts,
            self._torso(partner, heads[partner]),
            heads[partner] + HEAD_LOCAL @ rh.T,
            (heads[partner] - 0.06 * self._forward[partner] - [0.0, 0.0, 0.2])[None],
            arms[0][0],
            arms[1][0],
            (cups[:, None, :] + self._cup_rings).reshape(-1, 3),
        ]
        o_torso, o_head, _, o_arm0, o_arm1, o_cups = np.cumsum([len(b) for b in blocks[:-1]]).tolist()
        r.set_vertices(np.concatenate(blocks))
        self._boxes.update()

        # Behind and below the table top: half resolution, upscaled.
        half = r.half
        r.use(half)
        half.img.fill(BACKGROUND_GREY)
        for plane in self._room:
            r.plane(plane)
        self._boxes.draw(self._groups["chair"])
        r.box(o_torso, self._seat_rot[partner], self._torso_colours[partner])
        r.limb(o_torso + 8, o_torso + 9, 0.05, 0.05, shade(SHIRT_BGR[partner], LIGHT))
        self._boxes.draw(self._groups["legs"])
        self._boxes.draw(self._groups["slab"])
        r.plane(self._table_top)
        # The exposure drift, on the background layer (most of the image; cheaper than the whole frame).
        cv2.convertScaleAbs(half.img, half.img, float(self._gain[i % len(self._gain)]), -float(NOISE_AMP))
        r.use(r.full)
        cv2.resize(half.img, self.camera.size, dst=r.full.img, interpolation=cv2.INTER_CUBIC)

        # On and above the table, far to near.
        items: list[Item] = []
        for k, s in enumerate(S.SIDES):
            items.append((float(r.cam(s.puzzle_centre[None])[0, 2]), functools.partial(self._puzzle, k)))
        n_cup = 3 * RING
        for k, c in enumerate(cups):
            o = o_cups + n_cup * k
            top_visible = bool(r.p[2] > c[2] + S.CUP_HEIGHT_M)
            has_water = S.FILL_FRACTION[S.CUP_FILLS[k % 3]] > 0
            draw = functools.partial(self._cup, o, c[:2], top_visible, has_water)
            items.append((float(r.vc[o : o + 2 * RING, 2].mean()), draw))
        items.append((float(r.vc[o_head, 2]), functools.partial(self._head, o_head, partner, rh)))
        items += self._arm_items(o_arm0, partner, arms[0][1]) + self._arm_items(o_arm1, viewer, arms[1][1])
        items.sort(key=lambda it: -it[0])
        for depth, draw_item in items:
            if depth > -0.3:
                draw_item()
        return self._finish(i)

    def _finish(self, i: int) -> Image:
        """Sensor noise (a noise image from a bank, at a random offset), into a pooled output array."""
        full = self._r.full.img
        h, w = full.shape[:2]
        ox, oy = self._noise_xy[i % len(self._noise_xy)].tolist()
        out = self._frames.take()
        cv2.add(full, self._noise[oy : oy + h, ox : ox + w], dst=out)
        return out

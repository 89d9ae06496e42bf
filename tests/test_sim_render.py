"""The world-camera renderer: geometry consistent with the camera model, image motion from camera
rotation, texture everywhere, robustness to awkward poses, determinism and the output contract."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt
import pytest
from scipy.spatial.transform import Rotation

from gazelog.simulate import render as R
from gazelog.simulate import scene as S
from gazelog.simulate.camera import BODY_TO_OPTICAL, WorldCamera
from gazelog.simulate.render import WorldRenderer

F64 = npt.NDArray[np.float64]
CAM = WorldCamera()
SEED = 7


def static_state(head_pitch_deg: float = 20.0, n: int = 8) -> S.SceneState:
    """``n`` identical instants: cups at their start places, heads at rest looking forward (pitched down), right
    hands at rest."""
    cups = np.array([[S.Side(p).slot("start", k) for k in range(3)] for p in (0, 1)]).reshape(6, 3)
    heads = np.array([S.Side(p).eyes for p in (0, 1)])
    heads_q = np.array(
        [Rotation.from_euler("ZY", [S.Side(p).yaw_rad, np.radians(head_pitch_deg)]).as_quat() for p in (0, 1)]
    )
    palms = np.array([S.Side(p).hand_rest for p in (0, 1)])
    wrists_q = np.array([Rotation.from_euler("ZY", [S.Side(p).yaw_rad, np.radians(10.0)]).as_quat() for p in (0, 1)])
    return S.SceneState(*(np.repeat(a[None], n, axis=0) for a in (cups, heads, heads_q, palms, wrists_q)))


def body_rotation(viewer: int, yaw_deg: float = 0.0, pitch_deg: float = 20.0) -> Rotation:
    """Head-body orientation: the seat's heading turned left by ``yaw_deg``, pitched down by ``pitch_deg``."""
    return Rotation.from_euler("ZY", [S.SIDES[viewer].yaw_rad + np.radians(yaw_deg), np.radians(pitch_deg)])


def optical(body: Rotation) -> F64:
    """The camera's optical-frame quaternion for a head-body orientation."""
    q: F64 = (body * Rotation.from_matrix(BODY_TO_OPTICAL.T)).as_quat()
    return q


def pose(viewer: int, yaw_deg: float = 0.0, pitch_deg: float = 20.0) -> tuple[F64, F64]:
    return S.SIDES[viewer].eyes, optical(body_rotation(viewer, yaw_deg, pitch_deg))


def pixel_of(world: npt.ArrayLike, p: F64, q: F64) -> tuple[int, int]:
    """Where ``camera.project`` puts a world point, for the camera at (p, q)."""
    pc = Rotation.from_quat(q).inv().apply(np.asarray(world, dtype=np.float64) - p)
    u, v = CAM.project(pc[None])[0]
    assert np.isfinite(u), (u, v)
    assert 0 <= u < CAM.width_px, (u, v)
    assert 0 <= v < CAM.height_px, (u, v)
    return round(u), round(v)


def colour_at(img: npt.NDArray[np.uint8], uv: tuple[int, int]) -> F64:
    u, v = uv
    patch = img[max(v - 1, 0) : v + 2, max(u - 1, 0) : u + 2].reshape(-1, 3).astype(np.float64)
    out: F64 = np.median(patch, axis=0)
    return out


def assert_colour(got: F64, expected: tuple[int, int, int], what: str) -> None:
    """The same hue as the object's colour (shading scales it), within sensor noise."""
    e = np.asarray(expected, dtype=np.float64)
    ratio = float(got @ e / (e @ e))  # best brightness scale
    err = float(np.abs(got - ratio * e).max())
    message = f"{what}: got {got}, expected a shade of {expected} (ratio {ratio:.2f})"
    assert 0.55 <= ratio <= 1.12, message
    assert err <= 12.0, message


@pytest.fixture(scope="module")
def renderers() -> tuple[WorldRenderer, WorldRenderer]:
    return WorldRenderer(CAM, 0, room_seed=SEED), WorldRenderer(CAM, 1, room_seed=SEED)


# -- (1) geometry: camera.project of known points lands on the right object ---------------------
def test_cups_lego_and_hands_where_the_camera_model_puts_them(renderers: tuple[WorldRenderer, WorldRenderer]) -> None:
    st = static_state()
    p, q = pose(0, pitch_deg=38.0)
    img = renderers[0].render(p, q, st, 0)
    side = S.SIDES[0]
    for k in range(3):  # the front of each own cup, half way up
        base = side.slot("start", k)
        towards = (p - base)[:2] / np.linalg.norm((p - base)[:2])
        point = base + np.array(
            [S.CUP_RADIUS_M * 0.8 * towards[0], S.CUP_RADIUS_M * 0.8 * towards[1], S.CUP_HEIGHT_M / 2]
        )
        assert_colour(colour_at(img, pixel_of(point, p, q)), R.CUP_BGR, f"own cup {k}")
    for forward, left in ((0.45, 0.12), (0.7, 0.45), (0.85, -0.05), (1.0, 0.45)):  # the wooden table top, near and far
        b, g, r = colour_at(img, pixel_of(side.point(forward, left), p, q))
        assert r > g > b, f"table top at {forward, left}: {b, g, r}"
        assert r - b > 40, f"table top at {forward, left}: {b, g, r}"
    wrist_r = Rotation.from_quat(st.wrists_q_xyzw[0, 0]).as_matrix()
    back_of_hand = st.palms_m[0, 0] - wrist_r @ S.PALM_OFFSET_M + wrist_r @ [0.075, 0.0, 0.0]
    assert_colour(colour_at(img, pixel_of(back_of_hand, p, q)), R.SKIN_BGR[0], "own hand")
    # With the hand out of the way, the top of every LEGO piece.
    palms = st.palms_m.copy()
    palms[:, 0] = side.point(0.0, -0.6, 0.1)
    clear = S.SceneState(st.cups_m, st.heads_p_m, st.heads_q_xyzw, palms, st.wrists_q_xyzw)
    img = renderers[0].render(p, q, clear, 0)
    for k, centre in enumerate(side.lego_pieces()):
        top = centre + np.array([0.0, 0.0, S.LEGO_HEIGHT_M / 2])
        assert_colour(colour_at(img, pixel_of(top, p, q)), R.LEGO_BGR[k], f"LEGO piece {k}")


def test_partner_face_hand_and_shirt(renderers: tuple[WorldRenderer, WorldRenderer]) -> None:
    st = static_state()
    for viewer in (0, 1):
        partner = 1 - viewer
        p, q = pose(viewer, pitch_deg=12.0)
        img = renderers[viewer].render(p, q, st, 3)
        head_r = Rotation.from_quat(st.heads_q_xyzw[0, partner])
        face = st.heads_p_m[0, partner] + head_r.apply(S.FACE_OFFSET_M)
        assert_colour(colour_at(img, pixel_of(face, p, q)), R.SKIN_BGR[partner], f"face of p{partner}")
        wrist_r = Rotation.from_quat(st.wrists_q_xyzw[0, partner]).as_matrix()
        hand = st.palms_m[0, partner] - wrist_r @ S.PALM_OFFSET_M + wrist_r @ [0.075, 0.0, 0.0]
        assert_colour(colour_at(img, pixel_of(hand, p, q)), R.SKIN_BGR[partner], f"hand of p{partner}")
        chest = S.SIDES[partner].eyes + [0.0, 0.0, -0.33] + 0.03 * S.SIDES[partner].forward
        assert_colour(colour_at(img, pixel_of(chest, p, q)), R.SHIRT_BGR[partner], f"shirt of p{partner}")


def test_geometry_holds_at_the_image_border(renderers: tuple[WorldRenderer, WorldRenderer]) -> None:
    """Turned so that the partner's face is near the image's left edge, where the lens distortion is strongest."""
    st = static_state()
    head_r = Rotation.from_quat(st.heads_q_xyzw[0, 1])
    face = st.heads_p_m[0, 1] + head_r.apply(S.FACE_OFFSET_M)
    p = S.SIDES[0].eyes
    for yaw, pitch in ((-37.0, 2.0), (-37.0, 33.0)):  # face near the left edge; near the top-left corner
        q = optical(body_rotation(0, yaw, pitch))
        uv = pixel_of(face, p, q)
        assert uv[0] < 60
        img = renderers[0].render(p, q, st, 0)
        assert_colour(colour_at(img, uv), R.SKIN_BGR[1], f"face at pixel {uv}")


# -- (2) camera rotation moves the image as the camera model says -----------------------------
@pytest.mark.parametrize(("axis", "deg"), [("y", 1.5), ("y", -2.5), ("x", 2.0)])
def test_small_rotation_shifts_the_image(renderers: tuple[WorldRenderer, WorldRenderer], axis: str, deg: float) -> None:
    st = static_state()
    p, q = pose(0, pitch_deg=15.0)
    q2 = (Rotation.from_quat(q) * Rotation.from_euler(axis, deg, degrees=True)).as_quat()
    a = renderers[0].render(p, q, st, 0)
    b = renderers[0].render(p, q2, st, 1)
    # The expected displacement of the image centre, from the camera model itself.
    centre_ray = Rotation.from_quat(q).apply([0.0, 0.0, 2.0])
    moved = CAM.project(Rotation.from_quat(q2).inv().apply(centre_ray)[None])[0] - CAM.project([[0.0, 0.0, 2.0]])[0]
    focal_shift = CAM.focal_px[0 if axis == "y" else 1] * np.radians(abs(deg))
    assert abs(float(np.hypot(*moved)) - focal_shift) < 0.05 * focal_shift  # the model near the centre: ~ f * angle

    def centre(img: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
        g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float32)
        h, w = g.shape
        return np.ascontiguousarray(g[h // 2 - 96 : h // 2 + 96, w // 2 - 128 : w // 2 + 128])

    win = cv2.createHanningWindow((256, 192), cv2.CV_32F)
    (dx, dy), response = cv2.phaseCorrelate(centre(a), centre(b), win)
    assert response > 0.1
    assert abs(dx - moved[0]) < 0.15 * focal_shift + 0.3, (dx, dy, moved)
    assert abs(dy - moved[1]) < 0.15 * focal_shift + 0.3, (dx, dy, moved)


# -- (3) texture everywhere ---------------------------------------------------------------------
def quadrant_gradients(img: npt.NDArray[np.uint8]) -> list[float]:
    """Mean gradient magnitude (grey levels per pixel) in each quadrant, after a blur that removes sensor noise."""
    g = cv2.GaussianBlur(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float32), (0, 0), 1.5)
    mag = cv2.magnitude(cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)) / 8.0
    h, w = mag.shape
    return [float(mag[r : r + h // 2, c : c + w // 2].mean()) for r in (0, h // 2) for c in (0, w // 2)]


@pytest.mark.parametrize(
    ("name", "yaw", "pitch"),
    [
        ("table", 0.0, 40.0),
        ("partner", 0.0, 5.0),
        ("left wall", 90.0, 0.0),
        ("right wall", -90.0, 10.0),
        ("behind", 180.0, 0.0),
        ("ceiling", 0.0, -75.0),
        ("floor", 0.0, 85.0),
    ],
)
@pytest.mark.parametrize("seed", [SEED, 12345])
def test_texture_in_every_quadrant(name: str, yaw: float, pitch: float, seed: int) -> None:
    r = WorldRenderer(CAM, 0, room_seed=seed)
    p, q = pose(0, yaw, pitch)
    img = r.render(p, q, static_state(), 0)
    grads = quadrant_gradients(img)
    assert min(grads) > 1.0, f"{name} view, seed {seed}: quadrant gradients {grads}"
    flat = np.full_like(img, 128)
    assert max(quadrant_gradients(flat)) < 0.05


# -- (4) awkward poses --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("what", "position", "yaw", "pitch"),
    [
        ("inside the table top", (0.0, 0.0, S.TABLE_TOP_Z_M - 0.02), 0.0, 0.0),
        ("just under the table", (0.0, 0.3, S.TABLE_TOP_Z_M - 0.05), 0.0, -30.0),
        ("inside the partner's head", tuple(S.SIDES[1].eyes - [0.05, 0.0, 0.0]), 180.0, 20.0),
        ("inside a cup", tuple(S.SIDES[0].slot("start", 1) + np.array([0.0, 0.0, 0.05])), 0.0, 60.0),
        ("on the table edge", (-S.TABLE_HALF_DEPTH_M, 0.0, S.TABLE_TOP_Z_M + 0.005), 0.0, 5.0),
        ("outside the room", (S.ROOM_HALF_DEPTH_M + 2.0, 0.0, 1.5), 180.0, 0.0),
        ("against a wall", (S.ROOM_HALF_DEPTH_M - 0.01, 1.0, 1.5), 0.0, 0.0),
        ("in a corner", (S.ROOM_HALF_DEPTH_M - 0.05, S.ROOM_HALF_WIDTH_M - 0.05, 0.05), 45.0, 10.0),
    ],
)
def test_awkward_poses_give_sane_frames(
    renderers: tuple[WorldRenderer, WorldRenderer],
    what: str,
    position: tuple[float, float, float],
    yaw: float,
    pitch: float,
) -> None:
    q = optical(body_rotation(0, yaw, pitch))
    img = renderers[0].render(np.array(position), q, static_state(), 0)
    assert img.shape == (CAM.height_px, CAM.width_px, 3), what
    assert img.dtype == np.uint8, what
    assert 10.0 < img.mean() < 245.0, what


def test_random_poses_and_scenes_never_fail(renderers: tuple[WorldRenderer, WorldRenderer]) -> None:
    rng = np.random.default_rng(0)
    half = np.array([S.ROOM_HALF_DEPTH_M, S.ROOM_HALF_WIDTH_M, S.ROOM_HEIGHT_M / 2])
    for k in range(60):
        st = static_state(n=1)
        # Objects anywhere, including right at the camera.
        scene = S.SceneState(
            st.cups_m + rng.normal(0, 0.3, st.cups_m.shape),
            st.heads_p_m + rng.normal(0, 0.2, st.heads_p_m.shape),
            Rotation.random(2, random_state=k).as_quat()[None],
            st.palms_m + rng.normal(0, 0.3, st.palms_m.shape),
            Rotation.random(2, random_state=k + 100).as_quat()[None],
        )
        p = (rng.uniform(-1, 1, 3) * half + [0.0, 0.0, half[2]]) if k % 3 else scene.cups_m[0, k % 6] + [0, 0, 0.03]
        img = renderers[k % 2].render(p, Rotation.random(random_state=k + 200).as_quat(), scene, 0)
        assert img.shape == (CAM.height_px, CAM.width_px, 3)
        assert img.dtype == np.uint8


# -- (5) determinism ----------------------------------------------------------------------------
def test_same_seed_same_frames_other_seed_other_room(renderers: tuple[WorldRenderer, WorldRenderer]) -> None:
    st = static_state()
    p, q = pose(0, 30.0, 10.0)
    a = renderers[0].render(p, q, st, 5)
    again = WorldRenderer(CAM, 0, room_seed=SEED).render(p, q, st, 5)
    assert np.array_equal(a, again)
    other = WorldRenderer(CAM, 0, room_seed=SEED + 1).render(p, q, st, 5)
    assert float(np.abs(a.astype(int) - other).mean()) > 10.0
    # The same room for both participants: the ceiling seen through either camera differs only by sensor noise.
    up = optical(body_rotation(0, 0.0, -80.0))
    c0, c1 = (renderers[v].render(S.SIDES[0].eyes, up, st, 5) for v in (0, 1))
    assert float(np.abs(c0.astype(int) - c1).mean()) < 3.0
    # Sensor noise changes from frame to frame, a little.
    n1 = renderers[0].render(p, q, st, 6)
    assert 0.3 < float(np.abs(a.astype(int) - n1).mean()) < 6.0


# -- (6) output contract ------------------------------------------------------------------------
def test_output_contract(renderers: tuple[WorldRenderer, WorldRenderer]) -> None:
    st = static_state()
    p, q = pose(1)
    a = renderers[1].render(p, q, st, 0)
    assert a.shape == (480, 640, 3)
    assert a.dtype == np.uint8
    assert a.flags.c_contiguous
    kept = a.copy()
    for i in range(4):  # later frames never overwrite a frame the caller still holds
        renderers[1].render(p, optical(body_rotation(1, 20.0 * i, 0.0)), st, i)
    assert np.array_equal(a, kept)
    small = WorldCamera(width_px=321, height_px=241, focal_px=(205.0, 204.5), centre_px=(161.2, 119.0))
    b = WorldRenderer(small, 0, room_seed=1).render(*pose(0), st, 0)
    assert b.shape == (241, 321, 3)
    assert b.dtype == np.uint8
    assert b.std() > 5.0
    with pytest.raises(ValueError, match="viewer"):
        WorldRenderer(CAM, 2, room_seed=1)

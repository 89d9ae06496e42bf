"""Tests for gazelog.frames: quaternion checks, frame mappings, pose helpers and slerp."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gazelog.errors import InvalidDataError
from gazelog.frames import (
    CANONICAL,
    FRAME_MAPPINGS,
    MOTIVE_Y_UP,
    PUPIL_WORLD_CAMERA,
    UNITY_LEFT_HANDED,
    FrameMapping,
    canonical_hemisphere,
    check_unit_quaternions,
    compose_poses,
    invert_poses,
    normalize_quaternions,
    rotate_vectors,
    rotation_angle_deg,
    slerp,
    transform_points,
)

Array = npt.NDArray[np.float64]
EPOCH_NS = 1_700_000_000_000_000_000
MAPPINGS = list(FRAME_MAPPINGS.values())
FAST = settings(max_examples=40, deadline=None)

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def random_quats(rng: np.random.Generator, n: int) -> Array:
    return np.asarray(Rotation.random(n, rng=rng).as_quat(), dtype=np.float64)


def same_rotation(a: Array, b: Array, atol: float = 1e-9) -> bool:
    """Row-wise equality up to the q / -q ambiguity."""
    dots = np.abs(np.sum(a * b, axis=-1))
    return bool(np.all(np.abs(dots - 1.0) < atol))


def quat_about(axis: list[float], deg: float) -> Array:
    return np.asarray(Rotation.from_rotvec(np.radians(deg) * np.asarray(axis)).as_quat(), dtype=np.float64)


# --- normalisation and checks ------------------------------------------------------------


def test_normalize_scales_rows_to_unit_norm() -> None:
    q = np.array([[0.0, 0.0, 0.0, 2.0], [1.0, 1.0, 1.0, 1.0]])
    out = normalize_quaternions(q)
    np.testing.assert_allclose(out, [[0.0, 0.0, 0.0, 1.0], [0.5, 0.5, 0.5, 0.5]])
    np.testing.assert_allclose(normalize_quaternions([0.0, 3.0, 0.0, 4.0]), [0, 0.6, 0, 0.8])


def test_normalize_rejects_zero_norm_row_by_index() -> None:
    q = np.array([[0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 0, 0]], dtype=float)
    with pytest.raises(InvalidDataError, match=r"quaternions\[2\]") as info:
        normalize_quaternions(q)
    assert "norm 0" in str(info.value)


def test_normalize_rejects_non_finite_rows_unless_all_nan_allowed() -> None:
    q = np.array([[0, 0, 0, 1], [np.nan] * 4, [0, np.inf, 0, 1]], dtype=float)
    with pytest.raises(InvalidDataError, match=r"\[1\]"):
        normalize_quaternions(q)
    with pytest.raises(InvalidDataError, match=r"\[2\]"):
        normalize_quaternions(q, allow_nan=True)
    out = normalize_quaternions(q[:2], allow_nan=True)
    assert np.isnan(out[1]).all()
    np.testing.assert_array_equal(out[0], [0, 0, 0, 1])


def test_normalize_rejects_bad_shape() -> None:
    with pytest.raises(InvalidDataError, match="shape"):
        normalize_quaternions(np.ones((3, 3)))


def test_check_unit_names_first_bad_row_and_norm() -> None:
    q = np.array([[0, 0, 0, 1], [0, 0, 0, 1.1], [0, 0, 0, 5]], dtype=float)
    with pytest.raises(InvalidDataError, match=r"gaze\.q\[1\]") as info:
        check_unit_quaternions(q, "gaze.q")
    assert "norm 1.1" in str(info.value)
    assert info.value.where == "gaze.q[1]"


def test_check_unit_tolerance_and_nan_rows() -> None:
    q = np.array([[0, 0, 0, 1 + 5e-7], [np.nan] * 4], dtype=float)
    with pytest.raises(InvalidDataError, match=r"\[1\]"):
        check_unit_quaternions(q, "q")
    out = check_unit_quaternions(q, "q", allow_nan=True)
    assert out.shape == (2, 4)
    with pytest.raises(InvalidDataError, match=r"\[0\]"):
        check_unit_quaternions(q, "q", tol=1e-7, allow_nan=True)
    partial = np.array([[0, 0, np.nan, 1.0]])
    with pytest.raises(InvalidDataError, match=r"q\[0\]"):
        check_unit_quaternions(partial, "q", allow_nan=True)


@FAST
@given(seed=seeds, n=st.integers(min_value=1, max_value=30))
def test_canonical_hemisphere_is_continuous_and_sign_only(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    q = random_quats(rng, n)
    flipped = q * rng.choice([-1.0, 1.0], size=(n, 1))
    out = canonical_hemisphere(flipped)
    assert same_rotation(out, q)
    np.testing.assert_array_equal(out[0], flipped[0])
    assert np.all(np.sum(out[1:] * out[:-1], axis=1) >= 0)


def test_canonical_hemisphere_bridges_gap_rows() -> None:
    a = quat_about([0, 0, 1], 10)
    q = np.array([a, [np.nan] * 4, -a, a])
    out = canonical_hemisphere(q)
    assert np.isnan(out[1]).all()
    np.testing.assert_allclose(out[[0, 2, 3]], [a, a, a])


# --- frame mappings ------------------------------------------------------------------------


def test_named_mappings_map_axes_as_documented() -> None:
    p = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(CANONICAL.positions(p), p)
    np.testing.assert_array_equal(MOTIVE_Y_UP.positions(p), [[3.0, 1.0, 2.0]])
    np.testing.assert_array_equal(UNITY_LEFT_HANDED.positions(p), [[3.0, -1.0, 2.0]])
    np.testing.assert_allclose(PUPIL_WORLD_CAMERA.positions(p * 1000), [[3.0, -1.0, -2.0]])
    # Directions are not scaled.
    np.testing.assert_array_equal(PUPIL_WORLD_CAMERA.vectors([0.0, 0.0, 1.0]), [1.0, 0.0, 0.0])


def test_handedness_and_registry() -> None:
    assert UNITY_LEFT_HANDED.flips_handedness
    assert not MOTIVE_Y_UP.flips_handedness
    assert not PUPIL_WORLD_CAMERA.flips_handedness
    assert not CANONICAL.flips_handedness
    assert set(FRAME_MAPPINGS) == {"canonical", "motive_y_up", "unity_left_handed", "pupil_world_camera"}
    for name, mapping in FRAME_MAPPINGS.items():
        assert mapping.name == name
        assert len(mapping.description) > 80


def test_mapping_basis_is_validated_and_read_only() -> None:
    with pytest.raises(InvalidDataError, match="orthonormal"):
        FrameMapping("bad", np.diag([1.0, 2.0, 1.0]), 1.0, "")
    with pytest.raises(InvalidDataError, match="3x3"):
        FrameMapping("bad", np.eye(2), 1.0, "")
    with pytest.raises(InvalidDataError, match="scale_to_m"):
        FrameMapping("bad", np.eye(3), 0.0, "")
    with pytest.raises(ValueError, match="read-only"):
        MOTIVE_Y_UP.basis[0, 0] = 5.0


def test_unity_yaw_becomes_negative_yaw_about_canonical_z() -> None:
    # Unity +90° about Y turns forward (Z) to the right (X); canonically forward (X) turns
    # to the right (-Y), a -90° rotation about Z.
    q_unity = quat_about([0, 1, 0], 90)
    np.testing.assert_allclose(rotate_vectors(q_unity, [0, 0, 1]), [1, 0, 0], atol=1e-12)
    q_canon = UNITY_LEFT_HANDED.quaternions(q_unity[None, :])
    assert same_rotation(q_canon, quat_about([0, 0, 1], -90)[None, :])


def test_pupil_camera_pitch() -> None:
    # Rotating the camera +90° about X_cam (right) turns its optical axis Z_cam to -Y_cam
    # (up in the image), i.e. canonically forward turns to up: -90° about canonical Y.
    q_cam = quat_about([1, 0, 0], 90)
    q_canon = PUPIL_WORLD_CAMERA.quaternions(q_cam)
    np.testing.assert_allclose(rotate_vectors(q_canon, [1, 0, 0]), [0, 0, 1], atol=1e-12)


@FAST
@given(seed=seeds, which=st.integers(min_value=0, max_value=len(MAPPINGS) - 1))
def test_mapping_round_trips(seed: int, which: int) -> None:
    rng = np.random.default_rng(seed)
    m = MAPPINGS[which]
    p = rng.uniform(-10, 10, size=(8, 3))
    q = random_quats(rng, 8)
    inv = m.inverse()
    np.testing.assert_allclose(inv.positions(m.positions(p)), p, atol=1e-12)
    np.testing.assert_allclose(inv.vectors(m.vectors(p)), p, atol=1e-12)
    np.testing.assert_allclose(inv.quaternions(m.quaternions(q)), q, atol=1e-12)
    identity = m.compose(inv)
    np.testing.assert_allclose(identity.basis, np.eye(3), atol=1e-15)
    assert identity.scale_to_m == pytest.approx(1.0)


@FAST
@given(seed=seeds, which=st.integers(min_value=0, max_value=len(MAPPINGS) - 1))
def test_conjugation_is_proper_and_commutes_with_point_mapping(seed: int, which: int) -> None:
    rng = np.random.default_rng(seed)
    m = MAPPINGS[which]
    c = m.basis
    q = random_quats(rng, 6)
    body_pts = rng.normal(size=(6, 3))
    q_canon = m.quaternions(q)
    mats = Rotation.from_quat(q_canon).as_matrix()
    expected = c @ Rotation.from_quat(q).as_matrix() @ c.T
    np.testing.assert_allclose(mats, expected, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(expected), 1.0, atol=1e-12)
    # Mapping the rotated point equals rotating the mapped point with the mapped rotation.
    lhs = m.positions(rotate_vectors(q, body_pts))
    rhs = rotate_vectors(q_canon, m.positions(body_pts))
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_mapping_quaternions_keep_nan_gaps() -> None:
    q = np.array([[0, 0, 0, 1], [np.nan] * 4])
    out = MOTIVE_Y_UP.quaternions(q)
    np.testing.assert_allclose(out[0], [0, 0, 0, 1])
    assert np.isnan(out[1]).all()


def test_compose_applies_inner_first() -> None:
    m = PUPIL_WORLD_CAMERA.compose(MOTIVE_Y_UP)
    p = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(m.positions(p), PUPIL_WORLD_CAMERA.positions(MOTIVE_Y_UP.positions(p)))
    assert m.scale_to_m == pytest.approx(0.001)
    assert PUPIL_WORLD_CAMERA.inverse().scale_to_m == pytest.approx(1000.0)
    assert FRAME_MAPPINGS["motive_y_up"] == MOTIVE_Y_UP
    assert MOTIVE_Y_UP != UNITY_LEFT_HANDED


# --- pose helpers ---------------------------------------------------------------------


@FAST
@given(seed=seeds)
def test_pose_helpers_agree_with_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 5
    p_a, p_b = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    q_a, q_b = random_quats(rng, n), random_quats(rng, n)
    r_a, r_b = Rotation.from_quat(q_a), Rotation.from_quat(q_b)
    p, q = compose_poses(p_a, q_a, p_b, q_b)
    np.testing.assert_allclose(p, p_a + r_a.apply(p_b), atol=1e-12)
    assert same_rotation(q, (r_a * r_b).as_quat())
    pts = rng.normal(size=(n, 3))
    np.testing.assert_allclose(transform_points(p_a, q_a, pts), p_a + r_a.apply(pts), atol=1e-12)
    np.testing.assert_allclose(rotate_vectors(q_a, pts), r_a.apply(pts), atol=1e-12)
    p_i, q_i = invert_poses(p_a, q_a)
    p_id, q_id = compose_poses(p_a, q_a, p_i, q_i)
    np.testing.assert_allclose(p_id, 0.0, atol=1e-12)
    assert same_rotation(q_id, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))


def test_transform_points_broadcasts_single_point_and_single_pose() -> None:
    p = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    q = np.array([quat_about([0, 0, 1], 90), quat_about([0, 0, 1], 180)])
    out = transform_points(p, q, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(out, [[1, 1, 0], [-1, 1, 0]], atol=1e-12)
    out2 = transform_points([0.0, 0.0, 1.0], quat_about([0, 0, 1], 90), [[1.0, 0, 0], [0, 1.0, 0]])
    np.testing.assert_allclose(out2, [[0, 1, 1], [-1, 0, 1]], atol=1e-12)


def test_pose_helpers_reject_mismatched_rows_and_carry_nan() -> None:
    with pytest.raises(InvalidDataError, match="row counts"):
        rotate_vectors(random_quats(np.random.default_rng(0), 3), np.ones((2, 3)))
    q = np.array([[0, 0, 0, 1.0], [np.nan] * 4])
    out = rotate_vectors(q, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(out[0], [1, 2, 3])
    assert np.isnan(out[1]).all()


def test_rotation_angle_deg() -> None:
    a = np.array([quat_about([0, 0, 1], 10), quat_about([1, 0, 0], 0)])
    b = np.array([quat_about([0, 0, 1], 40), -quat_about([1, 0, 0], 179)])
    np.testing.assert_allclose(rotation_angle_deg(a, b), [30.0, 179.0], atol=1e-9)
    tiny = quat_about([0, 1, 0], 1e-7)
    assert rotation_angle_deg([0, 0, 0, 1.0], tiny) == pytest.approx(1e-7, rel=1e-6)


# --- slerp -----------------------------------------------------------------------------


@FAST
@given(seed=seeds, n=st.integers(min_value=1, max_value=20))
def test_slerp_at_source_times_reproduces_source(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    t = EPOCH_NS + np.cumsum(rng.integers(1, 10**8, size=n))
    q = random_quats(rng, n)
    out = slerp(t, q, t)
    assert out.shape == (n, 4)
    assert same_rotation(out, q)
    assert np.all(np.sum(out[1:] * out[:-1], axis=1) >= 0)


def test_slerp_takes_short_arc_whatever_the_sign() -> None:
    t = np.array([EPOCH_NS, EPOCH_NS + 1_000_000_000])
    q = np.array([quat_about([0, 0, 1], 0), -quat_about([0, 0, 1], 90)])
    mid = slerp(t, q, [EPOCH_NS + 250_000_000, EPOCH_NS + 500_000_000])
    assert same_rotation(mid, np.array([quat_about([0, 0, 1], 22.5), quat_about([0, 0, 1], 45)]))


def test_slerp_keeps_nanosecond_resolution_near_epoch() -> None:
    t = np.array([EPOCH_NS, EPOCH_NS + 1000])
    q = np.array([quat_about([0, 0, 1], 0), quat_about([0, 0, 1], 100)])
    out = slerp(t, q, [EPOCH_NS + 1, EPOCH_NS + 999])
    np.testing.assert_allclose(rotation_angle_deg(q[[0, 0]], out), [0.1, 99.9], atol=1e-9)


def test_slerp_errors_and_edge_cases() -> None:
    t = np.array([10, 20, 30])
    q = random_quats(np.random.default_rng(1), 3)
    with pytest.raises(InvalidDataError, match=r"t_dst_ns\[1\]"):
        slerp(t, q, [15, 31])
    with pytest.raises(InvalidDataError, match=r"t_dst_ns\[0\]"):
        slerp(t, q, [9])
    with pytest.raises(InvalidDataError, match=r"t_src_ns\[2\]"):
        slerp([10, 20, 20], q, [15])
    with pytest.raises(InvalidDataError, match="q_src"):
        slerp(t, q[:2], [15])
    assert slerp(t, q, np.array([], dtype=np.int64)).shape == (0, 4)
    single = slerp([10], q[:1], [10, 10])
    assert same_rotation(single, np.repeat(q[:1], 2, axis=0))

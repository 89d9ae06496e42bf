"""Tests of :mod:`gazelog.analysis.ur5`: FK against an independent URDF chain, IK, branch choice, prop, collisions."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from gazelog.analysis import ur5
from gazelog.analysis import ur5_params as P
from gazelog.errors import InvalidDataError

FloatArray = npt.NDArray[np.float64]
READY = np.array([0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0])
LIMITS = np.asarray(P.POSITION_LIMIT_RAD)


def _rot(axis: int, angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _urdf_joint(xyz: tuple[float, float, float], rpy: tuple[float, float, float], q: float) -> FloatArray:
    """URDF joint: origin Trans(xyz)·Rz(yaw)·Ry(pitch)·Rx(roll), then the revolute joint about its local z."""
    t = np.eye(4)
    t[:3, :3] = _rot(2, rpy[2]) @ _rot(1, rpy[1]) @ _rot(0, rpy[0]) @ _rot(2, q)
    t[:3, 3] = xyz
    return t


# RI default_kinematics.yaml (ur5), from base_link_inertia (= the UR Base frame) to wrist_3_link (= the flange).
# wrist_3's rpy (π/2, π, π) is Rx(−π/2); the ~1e-11 z values of the file are dropped.
URDF = (
    ((0.0, 0.0, 0.089159), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
    ((-0.425, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((-0.39225, 0.0, 0.10915), (0.0, 0.0, 0.0)),
    ((0.0, -0.09465, 0.0), (math.pi / 2, 0.0, 0.0)),
    ((0.0, 0.0823, 0.0), (math.pi / 2, math.pi, math.pi)),
)


def _urdf_fk(q: FloatArray) -> FloatArray:
    t = np.eye(4)
    for (xyz, rpy), qi in zip(URDF, q, strict=True):
        t = t @ _urdf_joint(xyz, rpy, float(qi))
    return t


def _random_q(rng: np.random.Generator, n: int) -> FloatArray:
    return rng.uniform(-LIMITS, LIMITS, size=(n, 6))


def test_fk_matches_urdf_chain() -> None:
    qs = _random_q(np.random.default_rng(0), 1000)
    many = ur5.forward_many(qs)
    for q, t in zip(qs, many, strict=True):
        ref = _urdf_fk(q)
        assert np.max(np.abs(t[:3, 3] - ref[:3, 3])) < 1e-9
        assert np.max(np.abs(t[:3, :3] - ref[:3, :3])) < 1e-9
    for q in qs[:50]:
        np.testing.assert_allclose(ur5.forward(q), _urdf_fk(q), atol=1e-12)
        np.testing.assert_allclose(ur5.frames(q)[-1], ur5.forward(q), atol=1e-12)


def test_dh_transform_is_rz_tz_tx_rx() -> None:
    theta, d, a, alpha = 0.7, 0.2, -0.3, 1.1
    rz, rx, tz, tx = np.eye(4), np.eye(4), np.eye(4), np.eye(4)
    rz[:3, :3], rx[:3, :3], tz[2, 3], tx[0, 3] = _rot(2, theta), _rot(0, alpha), d, a
    np.testing.assert_allclose(ur5.dh_transform(theta, d, a, alpha), rz @ tz @ tx @ rx, atol=1e-15)


def test_known_poses() -> None:
    a2, a3 = P.DH_A_M[1], P.DH_A_M[2]
    d1, d4, d5, d6 = P.DH_D_M[0], P.DH_D_M[3], P.DH_D_M[4], P.DH_D_M[5]
    # q = 0: stretched along −x, flange offset by d4 + d6 along −y and d5 below the shoulder; tool z = −y
    t0 = ur5.forward(np.zeros(6))
    np.testing.assert_allclose(t0[:3, 3], [a2 + a3, -(d4 + d6), d1 - d5], atol=1e-12)
    np.testing.assert_allclose(t0[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(t0[:3, 3], [-0.81725, -0.19145, -0.005491], atol=1e-12)
    # ready: upper arm and forearm straight up, wrist 2 on top, tool z = −y
    tr = ur5.forward(READY)
    np.testing.assert_allclose(tr[:3, 3], [0.0, -(d4 + d6), d1 - a2 - a3 + d5], atol=1e-12)
    np.testing.assert_allclose(tr[:3, 2], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(ur5.prop_centre(READY), tr[:3, 3] + [0, -P.PROP_OFFSET_M, 0], atol=1e-12)
    f = ur5.frames(np.zeros(6))
    assert f.shape == (7, 4, 4)
    np.testing.assert_array_equal(f[0], np.eye(4))
    np.testing.assert_allclose(f[3][:3, 3], [a2 + a3, 0, d1], atol=1e-12)


def test_inverse_round_trip() -> None:
    qs = _random_q(np.random.default_rng(1), 1000)
    qs[:, 2] = np.random.default_rng(2).uniform(-math.pi, math.pi, 1000)
    for q in qs:
        pose = ur5.forward(q)
        sols = ur5.inverse(pose)
        assert sols.ndim == 2
        assert sols.shape[1] == 6
        assert 1 <= sols.shape[0] <= 8
        assert np.all(sols > -math.pi)
        assert np.all(sols <= math.pi)
        assert np.min(np.max(np.abs(ur5.wrap(sols - q)), axis=1)) < 1e-7
        assert np.max(np.abs(ur5.forward_many(sols) - pose)) < 1e-8


def test_inverse_unreachable_and_singular() -> None:
    far = ur5.prop_pose([1.5, 0.2, 0.3])
    assert ur5.inverse(far).shape == (0, 6)
    assert ur5.ik_prop([1.5, 0.2, 0.3], READY) is None
    not_rigid = ur5.forward(READY) @ np.diag([1.0, 1.0, 1.1, 1.0])
    assert ur5.inverse(not_rigid).shape == (0, 6)
    for q5 in (0.0, 1e-12, 1e-7, math.pi):
        q = np.array([0.3, -1.2, 1.0, -0.5, q5, 0.4])
        pose = ur5.forward(q)
        sols = ur5.inverse(pose, q6_hint=0.4)
        assert sols.shape[0] >= 1
        assert np.all(np.isfinite(sols))
        assert np.max(np.abs(ur5.forward_many(sols) - pose)) < 1e-8
        assert np.min(np.max(np.abs(ur5.wrap(sols - q)), axis=1)) < 1e-7
    sols = ur5.inverse(ur5.forward(READY))
    assert sols.shape[0] >= 1
    assert np.all(np.isfinite(sols))
    singular = np.abs(np.sin(sols[:, 4])) < ur5.SINGULAR_S5
    assert np.any(singular)
    assert np.all(sols[singular, 5] == 0.0)


def test_closest_solution_keeps_branch() -> None:
    rng = np.random.default_rng(3)
    for q in _random_q(rng, 200) * 0.45:
        sols = ur5.inverse(ur5.forward(q))
        for branch in sols:
            if min(abs(math.sin(branch[2])), abs(math.sin(branch[4]))) < 0.05:
                continue  # near a singularity two branches are close in joint space
            prev = branch + rng.normal(0.0, 0.005, 6)
            got = ur5.closest_solution(sols, prev)
            assert got is not None
            np.testing.assert_allclose(got, branch, atol=1e-9)
            assert np.sign(got[2]) == np.sign(prev[2]) or abs(math.sin(got[2])) < 1e-6
            assert np.sign(math.sin(got[4])) == np.sign(math.sin(prev[4])) or abs(math.sin(got[4])) < 1e-6
            assert np.all(np.abs(got) <= LIMITS)


def test_closest_solution_prefers_the_branch_over_the_cost() -> None:
    sols = ur5.inverse(ur5.forward(np.array([0.4, -1.3, 1.1, -0.9, 1.2, 0.3])))
    a, b = sols[np.argmax(sols[:, 2])], sols[np.argmin(sols[:, 2])]
    assert a[2] > 0.05
    assert b[2] < -0.05
    prev = b.copy()
    prev[2] = 0.01  # b's configuration, elbow just on a's side: b is cheapest, but the branch wins
    got = ur5.closest_solution(sols, prev)
    assert got is not None
    assert got[2] > 0
    assert np.sign(math.sin(got[4])) == np.sign(math.sin(prev[4]))
    got = ur5.closest_solution(sols, prev, weights=(1.0, 1.0, 1e-6, 1.0, 1.0, 1.0))
    assert got is not None
    assert got[2] > 0


def test_closest_solution_unwraps_within_limits() -> None:
    q = np.array([0.25, -1.0, 1.2, -1.5, 1.3, -0.2])
    sols = ur5.inverse(ur5.forward(q))
    # a q_prev a turn away on joints 1 and 6 (within ±2π): the solution follows it by whole turns
    turned = np.array([-0.25 + 2 * math.pi, -1.0, 1.2, -1.5, 1.3, 0.2 - 2 * math.pi])
    got = ur5.closest_solution(ur5.inverse(ur5.forward(turned)), turned + 0.01)
    assert got is not None
    np.testing.assert_allclose(got, turned, atol=1e-9)
    # q_prev at 6.12 rad: the nearest turn of q1 = 0.25 (6.53) is beyond 2π, so it stays one turn back
    got = ur5.closest_solution(sols, np.array([6.2 - 0.08, -1.0, 1.2, -1.5, 1.3, -0.2]))
    assert got is not None
    assert np.all(np.abs(got) <= LIMITS)
    assert got[0] == pytest.approx(0.25, abs=1e-9)
    assert ur5.closest_solution(np.zeros((0, 6)), q) is None
    with pytest.raises(InvalidDataError):
        ur5.closest_solution(sols[:, :5], q)
    with pytest.raises(InvalidDataError):
        ur5.closest_solution(sols, q, weights=(1.0, 2.0))


def test_nearby_poses_give_continuous_joints() -> None:
    angles = np.linspace(-math.pi / 2, math.pi / 2, 90)
    arc = [(0.55 * math.cos(a), 0.55 * math.sin(a), 0.25) for a in angles]
    line = [(-r, 0.1, 0.1 + 0.5 * r) for r in np.linspace(0.3, 0.75, 60)]
    for path in (arc, line):
        prev = ur5.ik_prop(path[0], READY)
        assert prev is not None
        for p in path[1:]:
            q = ur5.ik_prop(p, prev)
            assert q is not None
            assert np.max(np.abs(q - prev)) < 0.5
            np.testing.assert_allclose(ur5.prop_centre(q), p, atol=1e-9)
            prev = q


def test_prop_pose_and_ik_prop_over_the_annulus() -> None:
    for r in np.linspace(0.3, 0.75, 4):
        for z in np.linspace(-0.1, 0.7, 5):
            for a in np.linspace(-math.pi, math.pi, 8, endpoint=False):
                p = np.array([r * math.cos(a), r * math.sin(a), z])
                pose = ur5.prop_pose(p)
                np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)
                assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
                q = ur5.ik_prop(p, READY)
                assert q is not None, p
                t = ur5.forward(q)
                np.testing.assert_allclose(ur5.prop_centre(q), p, atol=1e-9)
                np.testing.assert_allclose(t[:3, 2], [math.cos(a), math.sin(a), 0.0], atol=1e-9)
                np.testing.assert_allclose(t[:3, 0], [0.0, 0.0, -1.0], atol=1e-9)
    with pytest.raises(InvalidDataError):
        ur5.prop_pose([0.0, 0.0, 0.4])


def test_link_capsules() -> None:
    caps = ur5.link_capsules(np.zeros(6))
    assert [c.link for c in caps] == ["shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3", "prop"]
    by = {c.link: c for c in caps}
    # at q = 0 the joint-2 axis is −y: the upper-arm tube runs at y = −shoulder offset, the forearm at −elbow offset
    np.testing.assert_allclose(by["upper_arm"].p0, [0, -P.SHOULDER_OFFSET_M, P.DH_D_M[0]], atol=1e-12)
    np.testing.assert_allclose(by["upper_arm"].p1, [P.DH_A_M[1], -P.SHOULDER_OFFSET_M, P.DH_D_M[0]], atol=1e-12)
    np.testing.assert_allclose(by["forearm"].p1[1], -P.ELBOW_OFFSET_M, atol=1e-12)
    np.testing.assert_allclose(by["wrist_3"].p1, ur5.forward(np.zeros(6))[:3, 3], atol=1e-12)
    np.testing.assert_array_equal(by["prop"].p0, by["prop"].p1)
    np.testing.assert_allclose(by["prop"].p0, ur5.prop_centre(np.zeros(6)), atol=1e-12)
    assert by["prop"].radius_m == P.PROP_RADIUS_M
    assert by["upper_arm"].radius_m == ur5.UPPER_ARM_RADIUS_M == 0.054
    assert by["forearm"].radius_m == 0.04
    assert by["wrist_2"].radius_m == 0.045


def _obstacles(**kw: object) -> ur5.Obstacles:
    args: dict[str, object] = {"plane_point": (-2.0, 0.0, 0.0), "plane_normal": (1.0, 0.0, 0.0)} | kw
    return ur5.Obstacles(**args)  # type: ignore[arg-type]


def test_collisions_table() -> None:
    assert ur5.collisions(READY, _obstacles()) == []
    down = np.array([0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0])  # upper arm level, forearm straight down
    hits = ur5.collisions(down, _obstacles())
    assert "forearm" in hits
    assert "upper_arm" not in hits
    assert "shoulder" not in hits
    # the same pose over the table's edge: the forearm hangs outside the footprint (x < −0.3)
    assert "forearm" not in ur5.collisions(down, _obstacles(table_x_m=(-0.3, 1.0)))
    assert "forearm" in ur5.collisions(down, _obstacles(table_x_m=(-1.0, 1.0), table_y_m=(-1.0, 1.0)))
    # the shoulder stands on the table: it is never reported against it (its bottom is at d1 − 0.06 = 0.029)
    assert ur5.collisions(READY, _obstacles(table_top_z_m=0.032, margin_m=0.0)) == []
    assert "upper_arm" in ur5.collisions(READY, _obstacles(table_top_z_m=0.04, margin_m=0.0))


def test_collisions_safety_plane() -> None:
    # human side is y < −0.2; the ready pose's flange is at y = −0.191, its ball centre at −0.281
    hits = ur5.collisions(READY, _obstacles(plane_point=(0.0, -0.2, 0.0), plane_normal=(0.0, 1.0, 0.0)))
    assert "prop" in hits
    assert "wrist_3" in hits
    assert "upper_arm" not in hits
    assert "forearm" not in hits
    assert "wrist_2" not in hits
    # an endpoint just inside radius + margin counts, just outside does not
    y = -0.19145 - P.PROP_OFFSET_M - P.PROP_RADIUS_M - 0.01
    inside = _obstacles(plane_point=(0.0, y + 1e-6, 0.0), plane_normal=(0.0, 1.0, 0.0))
    outside = _obstacles(plane_point=(0.0, y - 1e-6, 0.0), plane_normal=(0.0, 1.0, 0.0))
    assert ur5.collisions(READY, inside) == ["prop"]
    assert ur5.collisions(READY, outside) == []
    # reaching out along −x across a plane at x = −0.6 (robot side x > −0.6)
    reach = np.array([0.0, -0.3, 0.3, 0.0, 0.0, 0.0])
    hits = ur5.collisions(reach, _obstacles(plane_point=(-0.6, 0.0, 0.0)))
    assert "prop" in hits
    assert "wrist_3" in hits
    assert "shoulder" not in hits


def test_bad_inputs_raise() -> None:
    with pytest.raises(InvalidDataError):
        ur5.forward(np.zeros(5))
    with pytest.raises(InvalidDataError):
        ur5.forward_many(np.zeros((3, 7)))
    with pytest.raises(InvalidDataError):
        ur5.inverse(np.eye(3))
    with pytest.raises(InvalidDataError):
        ur5.inverse(np.full((4, 4), np.nan))
    with pytest.raises(InvalidDataError):
        ur5.prop_centre("abc")
    with pytest.raises(InvalidDataError):
        ur5.prop_pose([1.0, 2.0])
    with pytest.raises(InvalidDataError):
        _obstacles(plane_normal=(0.0, 2.0, 0.0))
    with pytest.raises(InvalidDataError):
        _obstacles(table_x_m=(1.0, -1.0))

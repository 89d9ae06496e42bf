"""The constant gaze offset: recovered from fixations on known targets, then taken out."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gazelog.annotate.events import GazeEvent, GazeEventKind
from gazelog.annotate.offset import MAX_OFFSET_DEG, apply_offset, estimate_offset
from gazelog.annotate.scene import PlacedTarget
from gazelog.annotate.scene_file import Shape, ShapeKind, TargetRole
from gazelog.annotate.streams import GazeRays, PoseTrack

RATE_HZ = 60
T0 = 1_700_000_000_000_000_000


def _scene(rng: np.random.Generator, n_fix: int, offset: Rotation, turn_deg: float):  # type: ignore[no-untyped-def]
    """A head turning about z, fixating a face target placed anew for each 300 ms fixation."""
    n = n_fix * 18
    t = T0 + np.arange(n, dtype=np.int64) * (10**9 // RATE_HZ)
    yaw = np.radians(np.linspace(-turn_deg, turn_deg, n))
    head_q = Rotation.from_euler("z", yaw[:, None]).as_quat()
    head = PoseTrack(t, np.zeros((n, 3)), head_q)
    centres = np.zeros((n, 3))
    fixations = []
    for k in range(n_fix):
        s = slice(k * 18, (k + 1) * 18)
        # A target somewhere ahead (head frame: x forward), 0.6-1.2 m away.
        az, el = rng.uniform(-25, 25), rng.uniform(-30, 10)
        d_head = Rotation.from_euler("zy", [az, -el], degrees=True).apply([1.0, 0.0, 0.0])
        mid = k * 18 + 9
        centres[s] = Rotation.from_quat(head_q[mid]).apply(d_head) * rng.uniform(0.6, 1.2)
        fixations.append(
            GazeEvent(
                GazeEventKind.FIXATION,
                k * 18,
                (k + 1) * 18,
                int(t[k * 18]),
                int(t[(k + 1) * 18 - 1]) + 1,
                (np.nan,) * 3,
                0.5,
                5.0,
                0.9,
            )
        )
    h = Rotation.from_quat(head_q)
    # Measured gaze: the true direction, rotated in the head frame by the inverse offset, plus noise.
    true_head = h.inv().apply(centres / np.linalg.norm(centres, axis=1, keepdims=True))
    measured_head = offset.inv().apply(true_head)
    noise = Rotation.from_rotvec(rng.normal(scale=np.radians(0.3), size=(n, 3)))
    d = h.apply(noise.apply(measured_head))
    rays = GazeRays(t, np.full(n, 0.95), np.zeros((n, 3)), d)
    target = PlacedTarget(
        "p2_face",
        TargetRole.FACE,
        "p2",
        Shape(ShapeKind.SPHERE, radius_m=0.08),
        2.5,
        None,
        t,
        centres,
        np.repeat([[0, 0, 0, 1.0]], n, axis=0),
    )
    return rays, head, fixations, target


def test_recovers_a_known_offset_and_removes_it() -> None:
    rng = np.random.default_rng(4)
    offset = Rotation.from_rotvec(np.radians([0.0, 0.8, -0.9]))
    rays, head, fixations, target = _scene(rng, 60, offset, 40.0)
    est = estimate_offset(rays, head, fixations, [target] * len(fixations), np.ones(len(rays.t_ns), bool))
    assert est is not None
    assert est.applied
    assert est.angle_deg == pytest.approx(np.degrees(offset.magnitude()), abs=0.1)
    err = Rotation.from_quat(est.rotation_xyzw) * offset.inv()
    assert np.degrees(err.magnitude()) < 0.1
    assert est.residual_before_deg > 1.0
    assert est.residual_after_deg < 0.3
    fixed = apply_offset(rays, head, est)
    c, _ = target.at(rays.t_ns)
    to_c = c / np.linalg.norm(c, axis=1, keepdims=True)
    before = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", rays.direction, to_c), -1, 1)))
    after = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", fixed.direction, to_c), -1, 1)))
    assert np.median(before) > 1.0
    assert np.median(after) < 0.5
    assert np.allclose(np.linalg.norm(fixed.direction, axis=1), 1.0)


def test_too_few_fixations_or_too_large_an_offset_is_not_applied() -> None:
    rng = np.random.default_rng(5)
    rays, head, fixations, target = _scene(rng, 10, Rotation.from_rotvec(np.radians([0, 1.0, 0])), 10.0)
    assert estimate_offset(rays, head, fixations, [target] * 10, np.ones(len(rays.t_ns), bool)) is None
    big = Rotation.from_rotvec(np.radians([0, MAX_OFFSET_DEG + 2.0, 0]))
    rays, head, fixations, target = _scene(rng, 40, big, 10.0)
    est = estimate_offset(rays, head, fixations, [target] * 40, np.ones(len(rays.t_ns), bool))
    assert est is not None
    assert est.angle_deg == pytest.approx(MAX_OFFSET_DEG + 2.0, abs=0.2)
    assert not est.applied


def test_fixations_without_a_small_target_are_not_used() -> None:
    rng = np.random.default_rng(6)
    rays, head, fixations, target = _scene(rng, 40, Rotation.from_rotvec(np.radians([0, 1.0, 0])), 10.0)
    puzzle = PlacedTarget(
        "A_puzzle",
        TargetRole.PUZZLE,
        "p1",
        target.shape,
        2.5,
        None,
        target.grid_ns,
        target.centre_m,
        target.rotation_xyzw,
    )
    assert estimate_offset(rays, head, fixations, [puzzle] * 40, np.ones(len(rays.t_ns), bool)) is None
    assert estimate_offset(rays, head, fixations, [None] * 40, np.ones(len(rays.t_ns), bool)) is None

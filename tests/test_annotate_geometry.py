"""Ray-to-shape angles of the labeller, against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gazelog.annotate.geometry import box, plane, sphere

ORIGIN = np.zeros((1, 3))
X = np.array([[1.0, 0.0, 0.0]])
Q0 = np.array([[0.0, 0.0, 0.0, 1.0]])


def _towards(deg: float) -> np.ndarray:
    """A unit ray in the x-y plane, ``deg`` to the left of +x."""
    a = math.radians(deg)
    return np.array([[math.cos(a), math.sin(a), 0.0]])


def test_sphere_hit_and_miss_angles() -> None:
    c = np.array([[2.0, 0.0, 0.0]])
    half = math.degrees(math.asin(0.1 / 2.0))  # 2.866°
    hit = sphere(ORIGIN, X, c, 0.1)
    assert hit.angle_deg[0] == 0.0
    assert hit.depth_m[0] == pytest.approx(1.9)
    assert hit.radius_deg[0] == pytest.approx(half)
    miss = sphere(ORIGIN, _towards(5.0), c, 0.1)
    assert miss.angle_deg[0] == pytest.approx(5.0 - half, abs=1e-9)
    assert miss.centre_deg[0] == pytest.approx(5.0)


def test_targets_behind_the_viewer_are_never_candidates() -> None:
    c = np.array([[-2.0, 0.0, 0.0]])
    assert np.isnan(sphere(ORIGIN, X, c, 0.1).angle_deg[0])
    assert np.isnan(box(ORIGIN, X, c, Q0, (0.2, 0.2, 0.2)).angle_deg[0])
    assert np.isnan(plane(ORIGIN, X, c, Q0, (0.2, 0.2)).angle_deg[0])


def test_box_hit_depth_and_miss_angle_to_nearest_edge() -> None:
    c = np.array([[1.0, 0.0, 0.0]])
    h = box(ORIGIN, X, c, Q0, (0.2, 0.4, 0.1))
    assert h.angle_deg[0] == 0.0
    assert h.depth_m[0] == pytest.approx(0.9)
    # Looking 20° left: the nearest point of the box is its corner (0.9, 0.2, 0) seen at atan(0.2/0.9).
    m = box(ORIGIN, _towards(20.0), c, Q0, (0.2, 0.4, 0.1))
    assert m.angle_deg[0] == pytest.approx(20.0 - math.degrees(math.atan2(0.2, 0.9)), abs=0.05)


def test_box_orientation_is_used() -> None:
    c = np.array([[1.0, 0.0, 0.0]])
    ray = _towards(12.0)  # passes y = 0.21 at x = 1: outside a 0.4-wide box, inside it turned by 90°
    assert box(ORIGIN, ray, c, Q0, (0.4, 0.4, 0.1)).angle_deg[0] == 0.0
    thin = box(ORIGIN, ray, c, Q0, (1.0, 0.2, 0.1))
    turned = box(ORIGIN, ray, c, Rotation.from_euler("z", 90, degrees=True).as_quat()[None, :], (1.0, 0.2, 0.1))
    assert thin.angle_deg[0] > 0.0
    assert turned.angle_deg[0] == 0.0


def test_plane_rectangle_hit_from_either_side_and_miss() -> None:
    c = np.array([[0.0, 0.0, -1.0]])  # a floor patch 1 m below, 0.4 x 0.2
    down = np.array([[0.0, 0.0, -1.0]])
    assert plane(ORIGIN, down, c, Q0, (0.4, 0.2)).angle_deg[0] == 0.0
    assert plane(np.array([[0.0, 0.0, -2.0]]), -down, c, Q0, (0.4, 0.2)).angle_deg[0] == 0.0
    a = math.radians(30.0)  # 30° off vertical towards +x: lands at x = tan 30° = 0.577, 0.377 past the edge
    tilted = np.array([[math.sin(a), 0.0, -math.cos(a)]])
    m = plane(ORIGIN, tilted, c, Q0, (0.4, 0.2))
    assert m.angle_deg[0] == pytest.approx(30.0 - math.degrees(math.atan2(0.2, 1.0)), abs=0.05)


def test_vectorised_over_rows_with_nan_placements() -> None:
    c = np.array([[2.0, 0.0, 0.0], [np.nan, np.nan, np.nan]])
    d = np.repeat(X, 2, axis=0)
    h = sphere(np.zeros((2, 3)), d, c, 0.1)
    assert h.angle_deg[0] == 0.0
    assert np.isnan(h.angle_deg[1])

"""A constant gaze offset, estimated from the fixations on small targets and taken out.

A head-mounted tracker's calibration leaves an error that stays the same over a recording
(Pupil Core: about 0.6-1.5°): the reported gaze is rotated by a fixed small rotation in the
scene camera, and so in the head body too (the camera sits rigidly on it). On a scene with
targets that error is visible: the fixations on faces, hands and cups land off their
centres, all in the same direction. The rotation that best takes the fixations' gaze onto
their targets' centres (in the head frame, a least-squares fit with outliers dropped) is
that error plus the average of where on a target people look, which is what the labels
need. It is only used when enough fixations agree and it is small.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.annotate.events import GazeEvent
from gazelog.annotate.scene import PlacedTarget
from gazelog.annotate.scene_file import TargetRole
from gazelog.annotate.streams import GazeRays, PoseTrack
from gazelog.frames import slerp

FloatArray = npt.NDArray[np.float64]

#: Targets small and distinct enough for their centre to be where people look.
OFFSET_ROLES = (TargetRole.FACE, TargetRole.HAND, TargetRole.CUP)
MIN_FIXATIONS = 20
#: Larger estimates are not calibration errors (a wrong mount, a wrong scene): not applied.
MAX_OFFSET_DEG = 4.0


@dataclass(frozen=True)
class GazeOffset:
    """The estimated offset: ``rotation_xyzw`` (head frame) takes the measured gaze onto the targets."""

    rotation_xyzw: tuple[float, float, float, float]
    angle_deg: float
    fixations: int
    residual_before_deg: float
    residual_after_deg: float
    applied: bool


def _head_rotations(head: PoseTrack, t_ns: npt.NDArray[np.int64]) -> Rotation:
    ok = np.isfinite(head.rotation_xyzw).all(axis=1)
    ht, hq = head.t_ns[ok], head.rotation_xyzw[ok]
    t = np.clip(t_ns, ht[0], ht[-1])
    return Rotation.from_quat(slerp(ht, hq, t))


def _angles_deg(a: FloatArray, b: FloatArray) -> FloatArray:
    dot = np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)
    return np.asarray(np.degrees(np.arccos(dot)), dtype=np.float64)


def _fit(a: FloatArray, b: FloatArray) -> Rotation:
    """The rotation R minimising sum |R a_i - b_i|^2 (Kabsch)."""
    u, _, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    return Rotation.from_matrix(u @ np.diag([1.0, 1.0, d]) @ vt)


def estimate_offset(
    rays: GazeRays,
    head: PoseTrack,
    fixations: Sequence[GazeEvent],
    fixation_targets: Sequence[PlacedTarget | None],
    valid: npt.NDArray[np.bool_],
) -> GazeOffset | None:
    """From the fixations whose label is a small target (``fixation_targets[k]`` for fixation k)."""
    pairs_a, pairs_b, mids = [], [], []
    for ev, tgt in zip(fixations, fixation_targets, strict=True):
        if tgt is None or tgt.role not in OFFSET_ROLES:
            continue
        idx = np.arange(ev.start_index, ev.stop_index)[valid[ev.start_index : ev.stop_index]]
        if len(idx) < 3:
            continue
        c, _ = tgt.at(rays.t_ns[idx])
        if not np.isfinite(c).all():
            continue
        gaze = rays.direction[idx].mean(axis=0)
        to_target = (c - rays.origin_m[idx]).mean(axis=0)
        pairs_a.append(gaze / np.linalg.norm(gaze))
        pairs_b.append(to_target / np.linalg.norm(to_target))
        mids.append(int(rays.t_ns[idx[len(idx) // 2]]))
    if len(pairs_a) < MIN_FIXATIONS:
        return None
    inv = _head_rotations(head, np.asarray(mids, dtype=np.int64)).inv()
    a, b = inv.apply(np.asarray(pairs_a)), inv.apply(np.asarray(pairs_b))
    before = _angles_deg(a, b)
    keep = np.ones(len(a), dtype=bool)
    rot = Rotation.identity()
    for _ in range(3):
        rot = _fit(a[keep], b[keep])
        resid = _angles_deg(rot.apply(a), b)
        # Fixations on another part of the target (or mislabelled) sit far out: leave them out.
        keep = resid <= max(2.5 * float(np.median(resid[keep])), 0.5)
    angle = float(np.degrees(rot.magnitude()))
    q = rot.as_quat()
    return GazeOffset(
        (float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        angle,
        int(keep.sum()),
        float(np.median(before)),
        float(np.median(_angles_deg(rot.apply(a), b))),
        angle <= MAX_OFFSET_DEG and int(keep.sum()) >= MIN_FIXATIONS,
    )


def apply_offset(rays: GazeRays, head: PoseTrack, offset: GazeOffset) -> GazeRays:
    """The rays with the offset taken out: each direction rotated by ``R`` in the head frame."""
    h = _head_rotations(head, rays.t_ns)
    fix = h * Rotation.from_quat(offset.rotation_xyzw) * h.inv()
    ok = np.isfinite(rays.direction).all(axis=1)
    d = rays.direction.copy()
    rows = np.flatnonzero(ok)
    if len(rows):
        d[rows] = fix[rows].apply(rays.direction[rows])
    return GazeRays(rays.t_ns, rays.confidence, rays.origin_m, d)

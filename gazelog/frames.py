"""Quaternions, coordinate-frame mappings and pose arithmetic.

The canonical world frame is right-handed, Z up, in metres; quaternions are ``(x, y, z, w)``
(scipy's scalar-last order). Every device frame gazelog reads is brought into it with a
:class:`FrameMapping`: ``p_canonical = scale_to_m * basis @ p_source``, where the rows of
``basis`` are the canonical axes written in source coordinates. Orientations map by
conjugation, ``R' = C R C^T``, which stays a proper rotation even when ``C`` flips handedness
(``C R C^T == (-C) R (-C)^T`` and ``-C`` is proper).

Arrays of quaternions are ``(n, 4)``; a single quaternion may be ``(4,)``. Rows that are all
NaN mark gaps: the pose helpers and mappings carry them through as NaN rows, while a row
with only some NaN, an infinity or zero norm is an error that names the row.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation, Slerp

from gazelog.errors import InvalidDataError
from gazelog.timebase import NS_PER_S, check_times

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "CANONICAL",
    "FRAME_MAPPINGS",
    "MOTIVE_Y_UP",
    "PUPIL_WORLD_CAMERA",
    "UNITY_LEFT_HANDED",
    "FrameMapping",
    "canonical_hemisphere",
    "check_unit_quaternions",
    "compose_poses",
    "invert_poses",
    "normalize_quaternions",
    "rotate_vectors",
    "rotation_angle_deg",
    "slerp",
    "transform_points",
]


# --- array checks -----------------------------------------------------------------------


def _as_rows(a: npt.ArrayLike, where: str, width: int) -> FloatArray:
    """``a`` as float64 of shape ``(width,)`` or ``(n, width)``."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "biuf":
        raise InvalidDataError(where, found=f"dtype {arr.dtype}", expected="real numbers")
    if arr.ndim not in (1, 2) or arr.shape[-1] != width:
        raise InvalidDataError(where, found=f"shape {arr.shape}", expected=f"shape ({width},) or (n, {width})")
    return arr.astype(np.float64, copy=False)


def _unit(q: npt.ArrayLike, where: str, *, allow_nan: bool) -> FloatArray:
    """Normalised copy of ``q``; all-NaN rows stay NaN when ``allow_nan``."""
    arr = _as_rows(q, where, 4)
    rows = np.atleast_2d(arr)
    finite: npt.NDArray[np.bool_] = np.asarray(np.isfinite(rows).all(axis=1))
    norm = np.linalg.norm(rows, axis=1)
    gap = np.isnan(rows).all(axis=1) if allow_nan else np.zeros(len(rows), dtype=bool)
    bad = ~gap & ~(finite & (norm > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        found = f"norm {norm[i]:.9g}" if finite[i] else f"non-finite values {rows[i].tolist()}"
        raise InvalidDataError(f"{where}[{i}]", found=found, expected="a finite quaternion with non-zero norm")
    with np.errstate(invalid="ignore"):
        out = np.asarray(rows / norm[:, None], dtype=np.float64)
    return out.reshape(arr.shape)


def normalize_quaternions(q: npt.ArrayLike, *, allow_nan: bool = False) -> FloatArray:
    """Scale each ``(x, y, z, w)`` row to unit norm.

    Zero-norm and non-finite rows raise :class:`InvalidDataError` naming the row; with
    ``allow_nan`` rows that are entirely NaN are gaps and come back as NaN.
    """
    return _unit(q, "quaternions", allow_nan=allow_nan)


def check_unit_quaternions(q: npt.ArrayLike, where: str, tol: float = 1e-6, *, allow_nan: bool = False) -> FloatArray:
    """Return ``q`` as float64 after checking every row has ``|norm - 1| <= tol``.

    The first offending row is named with its norm. Rows that are entirely NaN pass only
    with ``allow_nan``; a row with some NaN never does.
    """
    arr = _as_rows(q, where, 4)
    rows = np.atleast_2d(arr)
    norm = np.linalg.norm(rows, axis=1)
    ok = np.isfinite(rows).all(axis=1) & (np.abs(norm - 1.0) <= tol)
    if allow_nan:
        ok |= np.isnan(rows).all(axis=1)
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise InvalidDataError(
            f"{where}[{i}]", found=f"norm {norm[i]:.9g}", expected=f"a unit quaternion (|norm - 1| <= {tol})"
        )
    return arr


def canonical_hemisphere(q: npt.ArrayLike) -> FloatArray:
    """Flip signs so each quaternion has a non-negative dot product with the previous one.

    ``q`` and ``-q`` are the same rotation; choosing the continuous sign keeps interpolation
    on the short arc and plots free of jumps. The first row keeps its sign. Rows that are
    not finite (gaps) are left as they are and skipped, so continuity holds across a gap.
    """
    arr = _as_rows(q, "quaternions", 4)
    out = np.array(np.atleast_2d(arr), dtype=np.float64)
    idx = np.flatnonzero(np.isfinite(out).all(axis=1))
    if idx.size > 1:
        good = out[idx]
        dots = np.einsum("ij,ij->i", good[1:], good[:-1])
        # The sign of row i is the product of all earlier flips: flipping a row also flips
        # its dot with the next one, which the cumulative product accounts for.
        sign = np.concatenate(([1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))))
        out[idx] = good * sign[:, None]
    return out.reshape(arr.shape)


# --- quaternion arithmetic on arrays ---------------------------------------------------


def _qmul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product of xyzw quaternions, broadcasting over leading axes."""
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    vec = aw * bv + bw * av + np.cross(av, bv)
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate((vec, w), axis=-1)


def _qconj(q: FloatArray) -> FloatArray:
    return np.concatenate((-q[..., :3], q[..., 3:]), axis=-1)


def _qrotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate vectors ``v`` by unit quaternions ``q`` (broadcasting)."""
    u, w = q[..., :3], q[..., 3:]
    # v' = v + w t + u x t with t = 2 u x v: two cross products instead of building matrices.
    t = 2.0 * np.cross(u, v)
    return np.asarray(v + w * t + np.cross(u, t), dtype=np.float64)


def _check_broadcast(where: str, *arrays: FloatArray) -> None:
    lengths = {a.shape[0] for a in arrays if a.ndim == 2 and a.shape[0] != 1}
    if len(lengths) > 1:
        raise InvalidDataError(
            where,
            found=f"row counts {sorted(lengths)}",
            expected="equal row counts, or single rows that broadcast",
        )


def rotate_vectors(q: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
    """Rotate vectors ``v`` ``(n, 3)`` or ``(3,)`` by quaternions ``q`` ``(n, 4)`` or ``(4,)``."""
    qa = _unit(q, "q", allow_nan=True)
    va = _as_rows(v, "v", 3)
    _check_broadcast("rotate_vectors", qa, va)
    return _qrotate(qa, va)


def transform_points(p: npt.ArrayLike, q: npt.ArrayLike, pts: npt.ArrayLike) -> FloatArray:
    """Points given in a body frame, expressed in the parent frame: ``p + R(q) pts``.

    The pose ``(p, q)`` and ``pts`` broadcast: ``(n, 3)`` with ``(n, 3)`` or ``(3,)``.
    """
    pa = _as_rows(p, "p", 3)
    qa = _unit(q, "q", allow_nan=True)
    pts_a = _as_rows(pts, "pts", 3)
    _check_broadcast("transform_points", pa, qa, pts_a)
    return pa + _qrotate(qa, pts_a)


def compose_poses(
    p_a: npt.ArrayLike, q_a: npt.ArrayLike, p_b: npt.ArrayLike, q_b: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """``T_a ∘ T_b``: pose ``b`` given relative to ``a``, expressed in ``a``'s parent frame.

    Returns ``(p_a + R_a p_b, q_a ⊗ q_b)``; single poses broadcast against arrays.
    """
    pa, pb = _as_rows(p_a, "p_a", 3), _as_rows(p_b, "p_b", 3)
    qa, qb = _unit(q_a, "q_a", allow_nan=True), _unit(q_b, "q_b", allow_nan=True)
    _check_broadcast("compose_poses", pa, qa, pb, qb)
    return pa + _qrotate(qa, pb), _qmul(qa, qb)


def invert_poses(p: npt.ArrayLike, q: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Inverse poses: ``(-R^T p, q^*)``, so that ``compose(T, inverse(T))`` is the identity."""
    pa = _as_rows(p, "p", 3)
    qa = _unit(q, "q", allow_nan=True)
    _check_broadcast("invert_poses", pa, qa)
    q_inv = _qconj(qa)
    return -_qrotate(q_inv, pa), q_inv


def rotation_angle_deg(q_a: npt.ArrayLike, q_b: npt.ArrayLike) -> FloatArray:
    """Angle in degrees, in ``[0, 180]``, of the rotation taking ``q_a`` to ``q_b``, per row."""
    qa, qb = _unit(q_a, "q_a", allow_nan=True), _unit(q_b, "q_b", allow_nan=True)
    _check_broadcast("rotation_angle_deg", qa, qb)
    rel = _qmul(_qconj(qa), qb)
    # atan2 of the vector and scalar parts stays accurate near 0°, where arccos(w) does not.
    half = np.arctan2(np.linalg.norm(rel[..., :3], axis=-1), np.abs(rel[..., 3]))
    return np.asarray(np.degrees(2.0 * half), dtype=np.float64)


# --- interpolation -----------------------------------------------------------------------


def slerp(t_src_ns: npt.ArrayLike, q_src: npt.ArrayLike, t_dst_ns: npt.ArrayLike) -> FloatArray:
    """Spherical linear interpolation of ``q_src`` ``(n, 4)`` at the times ``t_dst_ns``.

    Source times must be strictly increasing int64 ns, destination times non-decreasing and
    inside ``[t_src[0], t_src[-1]]`` (the caller masks the rest; see
    :func:`gazelog.resample.resample`). Each step follows the shorter arc whatever the signs
    of the source quaternions. The result is put in the continuous hemisphere.
    """
    t_src = check_times(t_src_ns, "t_src_ns")
    t_dst = check_times(t_dst_ns, "t_dst_ns", strict=False)
    q = _unit(q_src, "q_src", allow_nan=False)
    if q.ndim != 2 or len(q) != len(t_src):
        raise InvalidDataError(
            "q_src", found=f"shape {q.shape}", expected=f"shape ({len(t_src)}, 4), one row per source time"
        )
    if t_dst.size == 0:
        return np.empty((0, 4), dtype=np.float64)
    if t_src.size == 0:
        raise InvalidDataError("t_src_ns", found="no samples", expected="at least one source sample")
    outside = (t_dst < t_src[0]) | (t_dst > t_src[-1])
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise InvalidDataError(f"t_dst_ns[{i}]", found=int(t_dst[i]), expected=f"a time in [{t_src[0]}, {t_src[-1]}]")
    if t_src.size == 1:
        return np.repeat(q, t_dst.size, axis=0)
    # Relative times keep full ns precision in float64 (exact for spans under ~104 days);
    # absolute epoch ns in float seconds would only resolve ~0.2 µs.
    x_src = (t_src - t_src[0]).astype(np.float64) / NS_PER_S
    x_dst = (t_dst - t_src[0]).astype(np.float64) / NS_PER_S
    out = Slerp(x_src, Rotation.from_quat(q))(x_dst).as_quat()
    return canonical_hemisphere(np.asarray(out, dtype=np.float64).reshape(-1, 4))


# --- frame mappings ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FrameMapping:
    """A fixed change of coordinates from a device frame into the canonical frame.

    ``basis`` rows are the canonical X, Y, Z axes written in source coordinates, so
    ``p_canonical = scale_to_m * basis @ p_source``. ``basis`` must be orthonormal; a
    determinant of -1 marks a handedness flip.
    """

    name: str
    basis: FloatArray
    scale_to_m: float
    description: str

    def __post_init__(self) -> None:
        c = np.array(self.basis, dtype=np.float64)
        if c.shape != (3, 3) or not np.isfinite(c).all():
            raise InvalidDataError(
                f"FrameMapping {self.name!r} basis", found=f"shape {c.shape}", expected="a finite 3x3 matrix"
            )
        err = float(np.abs(c @ c.T - np.eye(3)).max())
        if err > 1e-9:
            raise InvalidDataError(
                f"FrameMapping {self.name!r} basis",
                found=f"max |C C^T - I| = {err:.3g}",
                expected="an orthonormal matrix",
            )
        if not (np.isfinite(self.scale_to_m) and self.scale_to_m > 0):
            raise InvalidDataError(
                f"FrameMapping {self.name!r} scale_to_m", found=self.scale_to_m, expected="a positive number"
            )
        c.setflags(write=False)
        # Frozen dataclasses only allow field replacement through object.__setattr__.
        object.__setattr__(self, "basis", c)
        object.__setattr__(self, "scale_to_m", float(self.scale_to_m))

    @property
    def flips_handedness(self) -> bool:
        """True when the source frame is left-handed relative to the canonical frame."""
        return bool(np.linalg.det(self.basis) < 0)

    @property
    def _rotation_quat(self) -> FloatArray:
        """Quaternion of the proper part ``det(C) C`` used for conjugating orientations."""
        proper = self.basis * np.sign(np.linalg.det(self.basis))
        return np.asarray(Rotation.from_matrix(proper).as_quat(), dtype=np.float64)

    def positions(self, p: npt.ArrayLike) -> FloatArray:
        """Points ``(n, 3)`` or ``(3,)`` in source units → canonical metres."""
        pa = _as_rows(p, "positions", 3)
        return np.asarray(self.scale_to_m * (pa @ self.basis.T), dtype=np.float64)

    def vectors(self, v: npt.ArrayLike) -> FloatArray:
        """Directions (gaze rays, axes): change of basis only, no unit scaling."""
        va = _as_rows(v, "vectors", 3)
        return np.asarray(va @ self.basis.T, dtype=np.float64)

    def quaternions(self, q: npt.ArrayLike) -> FloatArray:
        """Body orientations expressed in the source frame → canonical: ``R' = C R C^T``.

        This assumes the body's own axes follow the source convention too, so that
        ``positions(R b) == R' positions(b)`` for body-frame points ``b``. All-NaN rows pass
        through as gaps. The output sign follows the input sign row by row.
        """
        qa = _unit(q, "quaternions", allow_nan=True)
        c = self._rotation_quat
        return _qmul(_qmul(c, qa), _qconj(c))

    def poses(self, p: npt.ArrayLike, q: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Both halves of a pose at once: ``(positions(p), quaternions(q))``."""
        return self.positions(p), self.quaternions(q)

    def compose(self, inner: FrameMapping) -> FrameMapping:
        """The mapping that applies ``inner`` first, then ``self``."""
        return FrameMapping(
            name=f"{self.name}({inner.name})",
            basis=self.basis @ inner.basis,
            scale_to_m=self.scale_to_m * inner.scale_to_m,
            description=f"{inner.name} followed by {self.name}.",
        )

    def inverse(self) -> FrameMapping:
        """The mapping from the canonical frame back into this source frame."""
        return FrameMapping(
            name=f"{self.name}^-1",
            basis=self.basis.T,
            scale_to_m=1.0 / self.scale_to_m,
            description=f"Inverse of {self.name}: canonical frame back to the source frame.",
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FrameMapping):
            return NotImplemented
        return (
            self.name == other.name
            and self.scale_to_m == other.scale_to_m
            and self.description == other.description
            and bool(np.array_equal(self.basis, other.basis))
        )

    def __hash__(self) -> int:
        return hash((self.name, self.scale_to_m, self.description, self.basis.tobytes()))


def _basis(rows: Any) -> FloatArray:
    return np.array(rows, dtype=np.float64)


CANONICAL = FrameMapping(
    name="canonical",
    basis=_basis(np.eye(3)),
    scale_to_m=1.0,
    description=(
        "The gazelog world frame itself: right-handed, X forward, Y left, Z up (REP-103 "
        "style), in metres, quaternions (x, y, z, w). Data already in this frame maps "
        "through the identity."
    ),
)

MOTIVE_Y_UP = FrameMapping(
    name="motive_y_up",
    basis=_basis([[0, 0, 1], [1, 0, 0], [0, 1, 0]]),
    scale_to_m=1.0,
    description=(
        "OptiTrack Motive: right-handed with Y up, positions in metres (Motive's default "
        "export unit). Mapped by a cyclic relabelling of the axes with no sign flips: "
        "canonical X = Motive Z, canonical Y = Motive X, canonical Z = Motive Y. "
        "Handedness is preserved, so rigid-body quaternions map by conjugation with the "
        "same relabelling."
    ),
)

UNITY_LEFT_HANDED = FrameMapping(
    name="unity_left_handed",
    basis=_basis([[0, 0, 1], [-1, 0, 0], [0, 1, 0]]),
    scale_to_m=1.0,
    description=(
        "Unity: left-handed, X right, Y up, Z forward, one unit = one metre. Mapped to "
        "canonical X forward = Unity Z, Y left = -Unity X, Z up = Unity Y. This flips "
        "handedness (det = -1); orientations map by R' = C R C^T, which is still a proper "
        "rotation, so a Unity rotation of +90 degrees about Y (turning forward to the right) "
        "becomes -90 degrees about canonical Z."
    ),
)

PUPIL_WORLD_CAMERA = FrameMapping(
    name="pupil_world_camera",
    basis=_basis([[0, 0, 1], [-1, 0, 0], [0, -1, 0]]),
    scale_to_m=0.001,
    description=(
        "Pupil Core world camera 3-D space, the OpenCV optical frame: X right, Y down, "
        "Z forward along the optical axis, in millimetres. Mapped to the canonical body "
        "convention X forward = Z_cam, Y left = -X_cam, Z up = -Y_cam, scaled by 0.001 to "
        "metres. Right-handed on both sides; gaze directions map with vectors() (no scale)."
    ),
)

FRAME_MAPPINGS: Mapping[str, FrameMapping] = MappingProxyType(
    {m.name: m for m in (CANONICAL, MOTIVE_Y_UP, UNITY_LEFT_HANDED, PUPIL_WORLD_CAMERA)}
)

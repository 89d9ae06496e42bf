"""Angular velocity of a tracked rigid body from its orientation samples.

The signal that ties a head-mounted camera to the head's rigid body is the rotation rate: the
camera turns exactly as the head turns, so the body-frame angular velocity of the head and the
camera's differ only by the fixed mount rotation, and their magnitudes are equal.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from gazelog.errors import InvalidDataError

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = ["angular_velocity_over", "body_angular_velocity", "interp_quaternions", "interp_rows", "quat_rotvec"]


def quat_rotvec(q_xyzw: FloatArray) -> FloatArray:
    """Rotation vectors (n, 3) of unit quaternions (n, 4), taking the short way round."""
    v, w = q_xyzw[:, :3], q_xyzw[:, 3]
    s = np.linalg.norm(v, axis=1)
    # q and -q are one rotation: atan2(|v|, |w|) picks the angle in [0, pi] for either sign.
    angle = 2.0 * np.arctan2(s, np.abs(w))
    sign = np.where(w < 0, -1.0, 1.0)
    # angle / s -> 2 / |w| as s -> 0, so the ratio stays finite near the identity.
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0 / np.maximum(np.abs(w), 1e-300))
    out: FloatArray = v * (sign * scale)[:, None]
    return out


def body_angular_velocity(t_ns: IntArray, q_xyzw: FloatArray, *, max_gap_ns: int) -> tuple[IntArray, FloatArray]:
    """Body-frame angular velocity (rad/s) between consecutive orientation samples.

    For samples ``i`` and ``i + 1`` the relative rotation ``R_i^T R_{i+1} = exp([w dt]x)`` gives
    ``w`` in the body's own axes, stamped at the midpoint ``t_i + (t_{i+1} - t_i) // 2``. Pairs
    further apart than ``max_gap_ns`` (an occlusion) and pairs with a NaN sample are dropped.
    ``t_ns`` must be strictly increasing. Returns ``(t_mid_ns (m,), omega_rad_s (m, 3))``.
    """
    t = np.asarray(t_ns)
    q = np.asarray(q_xyzw, dtype=np.float64)
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
        raise InvalidDataError("t_ns", found=f"{t.dtype} shape {t.shape}", expected="1-D int64 nanoseconds")
    if q.shape != (len(t), 4):
        raise InvalidDataError("q_xyzw", found=f"shape {q.shape}", expected=f"({len(t)}, 4)")
    if max_gap_ns <= 0:
        raise InvalidDataError("max_gap_ns", found=max_gap_ns, expected="a positive duration")
    t = t.astype(np.int64)
    if len(t) < 2:
        return np.empty(0, dtype=np.int64), np.empty((0, 3))
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.flatnonzero(dt <= 0)[0])
        raise InvalidDataError(f"t_ns[{i + 1}]", found=int(t[i + 1]), expected=f"a time after {int(t[i])}")
    norm = np.linalg.norm(q, axis=1)
    finite = np.isfinite(q).all(axis=1) & (norm > 0)
    qn = np.where(finite[:, None], q / np.where(finite, norm, 1.0)[:, None], np.nan)
    keep = finite[:-1] & finite[1:] & (dt <= max_gap_ns)
    a, b = qn[:-1][keep], qn[1:][keep]
    # conj(a) * b, written out: the rotation from sample i to sample i + 1 in body i's axes.
    av, aw = -a[:, :3], a[:, 3:]
    bv, bw = b[:, :3], b[:, 3:]
    rel = np.concatenate((aw * bv + bw * av + np.cross(av, bv), aw * bw - np.sum(av * bv, axis=1, keepdims=True)), 1)
    d = dt[keep]
    omega: FloatArray = quat_rotvec(rel) / (d.astype(np.float64) * 1e-9)[:, None]
    t_mid: IntArray = t[:-1][keep] + d // 2
    return t_mid, omega


def _unit_rows(q: FloatArray) -> tuple[FloatArray, BoolArray]:
    norm = np.linalg.norm(q, axis=1)
    ok = np.isfinite(q).all(axis=1) & (norm > 0)
    out: FloatArray = np.where(ok[:, None], q / np.where(ok, norm, 1.0)[:, None], np.nan)
    return out, ok


def _bracket(t: IntArray, t_query: IntArray, max_gap_ns: int) -> tuple[npt.NDArray[np.intp], FloatArray, BoolArray]:
    """For each query time: the sample before it, the fraction of the way to the next, and whether both exist."""
    i = np.clip(np.searchsorted(t, t_query, side="right") - 1, 0, max(len(t) - 2, 0))
    if len(t) < 2:
        return i, np.zeros(len(t_query)), np.zeros(len(t_query), dtype=bool)
    span = t[i + 1] - t[i]
    frac = (t_query - t[i]).astype(np.float64) / span
    ok = (frac >= 0.0) & (frac <= 1.0) & (span <= max_gap_ns)
    return i, np.clip(frac, 0.0, 1.0), ok


def interp_quaternions(t_ns: IntArray, q_xyzw: FloatArray, t_query_ns: IntArray, *, max_gap_ns: int) -> FloatArray:
    """Orientations at ``t_query_ns`` (normalised linear interpolation on the short arc; NaN in gaps and outside).

    Between samples a few milliseconds apart nlerp and slerp differ by far less than the tracking noise.
    """
    q, ok = _unit_rows(np.asarray(q_xyzw, dtype=np.float64))
    t = np.asarray(t_ns, dtype=np.int64)[ok]
    q = q[ok]
    tq = np.asarray(t_query_ns, dtype=np.int64)
    i, f, inside = _bracket(t, tq, max_gap_ns)
    out = np.full((len(tq), 4), np.nan)
    if not inside.any():
        return out
    a, b, fr = q[i[inside]], q[i[inside] + 1], f[inside][:, None]
    b = np.where(np.sum(a * b, axis=1, keepdims=True) < 0, -b, b)
    m = a + (b - a) * fr
    out[inside] = m / np.linalg.norm(m, axis=1, keepdims=True)
    return out


def interp_rows(t_ns: IntArray, v: FloatArray, t_query_ns: IntArray, *, max_gap_ns: int) -> FloatArray:
    """Linear interpolation of the rows of ``v`` at ``t_query_ns``; NaN in gaps and outside."""
    va = np.asarray(v, dtype=np.float64).reshape(len(t_ns), -1)
    ok = np.isfinite(va).all(axis=1)
    t = np.asarray(t_ns, dtype=np.int64)[ok]
    va = va[ok]
    tq = np.asarray(t_query_ns, dtype=np.int64)
    i, f, inside = _bracket(t, tq, max_gap_ns)
    out = np.full((len(tq), va.shape[1]), np.nan)
    if inside.any():
        a, b = va[i[inside]], va[i[inside] + 1]
        out[inside] = a + (b - a) * f[inside][:, None]
    return out


def angular_velocity_over(
    t_ns: IntArray, q_xyzw: FloatArray, *, baseline_ns: int, max_gap_ns: int
) -> tuple[IntArray, FloatArray]:
    """Body-frame angular velocity over about ``baseline_ns`` (samples ``i`` and ``i + m``), at the midpoints.

    The rotation over several samples averages the tracker's per-sample orientation noise the
    way a camera's frame interval does; pairs that span a gap (any step over ``max_gap_ns``,
    or a NaN sample) are dropped.
    """
    q, ok = _unit_rows(np.asarray(q_xyzw, dtype=np.float64))
    t = np.asarray(t_ns, dtype=np.int64)[ok]
    q = q[ok]
    if len(t) < 2:
        return np.empty(0, dtype=np.int64), np.empty((0, 3))
    dt = np.diff(t)
    m = max(1, round(baseline_ns / float(np.median(dt))))
    if len(t) <= m:
        return np.empty(0, dtype=np.int64), np.empty((0, 3))
    big = np.concatenate(([0], np.cumsum(dt > max_gap_ns)))
    keep = big[m:] == big[:-m]
    a, b = q[:-m][keep], q[m:][keep]
    av, aw = -a[:, :3], a[:, 3:]
    bv, bw = b[:, :3], b[:, 3:]
    rel = np.concatenate((aw * bv + bw * av + np.cross(av, bv), aw * bw - np.sum(av * bv, axis=1, keepdims=True)), 1)
    d = (t[m:] - t[:-m])[keep]
    omega: FloatArray = quat_rotvec(rel) / (d.astype(np.float64) * 1e-9)[:, None]
    return t[:-m][keep] + d // 2, omega

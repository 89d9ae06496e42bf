"""Kinematics and collision geometry of paper 001's simulated UR5 (CB3) carrying the ball prop.

* Every point and pose is in the UR "Base" frame: z up through the shoulder-pan axis, z = 0 on the
  mounting surface, and at q = 0 the arm stretched along −x (the ROS ``base_link`` is Rz(π) from it).
* Frames are standard DH, ``T_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)``, with the constants of
  :mod:`gazelog.analysis.ur5_params`; the flange is DH frame 6 (tool z out of the flange).
* :func:`inverse` is the closed form of ``shared/reference/ur5-mujoco.md`` §3.2 (wrist centre → θ1,
  θ5, θ6, then a planar 2R problem for θ2, θ3 and the remaining sum for θ4), returning every branch.
* The prop is a ball of radius ``P.PROP_RADIUS_M`` whose centre is ``P.PROP_OFFSET_M`` along tool z.
  :func:`prop_pose` points tool z radially away from the shoulder-pan axis, horizontally, and tool x
  straight down (world −z, which is already perpendicular to a horizontal z), so y = z × x.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gazelog.analysis import ur5_params as P
from gazelog.errors import InvalidDataError

FloatArray = npt.NDArray[np.float64]

#: Capsule radii (m) of the ROS-Industrial UR5 description (RI ``ur5.urdf.xacro``), as in the reference §3.1.
SHOULDER_RADIUS_M = 0.060
UPPER_ARM_RADIUS_M = 0.054
FOREARM_RADIUS_M = 0.040
WRIST_RADIUS_M = 0.045
#: Default weights of :func:`closest_solution`: moving the heavy base joints costs more than the wrists.
DEFAULT_WEIGHTS = (3.0, 3.0, 2.0, 1.0, 1.0, 1.0)
#: A solution must reproduce the requested flange pose to this (max abs element of the 4×4 matrix).
POSE_TOL = 1e-8
#: |sin θ5| below this is the wrist singularity: θ6 is then undetermined and the hint is used.
SINGULAR_S5 = 1e-10
#: acos/asin arguments this far beyond ±1 are rounding and clipped; further out is unreachable.
_ACOS_SLACK = 1e-9
_SIGN_EPS = 1e-9  # |sin q3|, |sin q5| below this: no branch sign (elbow straight, wrist singular)

_A = np.asarray(P.DH_A_M, dtype=np.float64)
_D = np.asarray(P.DH_D_M, dtype=np.float64)
_ALPHA = np.asarray(P.DH_ALPHA_RAD, dtype=np.float64)
_LIMITS = np.asarray(P.POSITION_LIMIT_RAD, dtype=np.float64)
_TWO_PI = 2.0 * math.pi


def _checked(x: object, shape: tuple[int | None, ...], where: str) -> FloatArray:
    """Return ``x`` as a finite float array of ``shape`` (None = any length) or raise InvalidDataError."""
    want = "×".join("n" if s is None else str(s) for s in shape)
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidDataError(where, found=f"non-numeric values ({exc})", expected=f"a {want} array") from exc
    if arr.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, arr.shape, strict=True)):
        raise InvalidDataError(where, found=f"an array of shape {arr.shape}", expected=f"shape ({want})")
    if not np.all(np.isfinite(arr)):
        raise InvalidDataError(where, found="non-finite values", expected="finite numbers")
    return arr


def _dh_stack(theta: FloatArray, d: float, a: float, alpha: float) -> FloatArray:
    """(n, 4, 4) DH transforms for n joint angles, Rz(θ)·Tz(d)·Tx(a)·Rx(α) multiplied out."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    m = np.zeros((theta.shape[0], 4, 4))
    m[:, 0, 0], m[:, 0, 1], m[:, 0, 2], m[:, 0, 3] = ct, -st * ca, st * sa, a * ct
    m[:, 1, 0], m[:, 1, 1], m[:, 1, 2], m[:, 1, 3] = st, ct * ca, -ct * sa, a * st
    m[:, 2, 1], m[:, 2, 2], m[:, 2, 3] = sa, ca, d
    m[:, 3, 3] = 1.0
    return m


def dh_transform(theta: float, d: float, a: float, alpha: float) -> FloatArray:
    """The (4, 4) standard DH transform ``Rz(theta)·Tz(d)·Tx(a)·Rx(alpha)``."""
    return np.asarray(_dh_stack(np.array([float(theta)]), d, a, alpha)[0], dtype=np.float64)


def forward_many(q: object) -> FloatArray:
    """Flange poses (n, 4, 4) in the base frame for joint vectors ``q`` of shape (n, 6)."""
    qs = _checked(q, (None, 6), "ur5.forward_many: q")
    t = np.broadcast_to(np.eye(4), (qs.shape[0], 4, 4)).copy()
    for i in range(6):
        t = t @ _dh_stack(qs[:, i], float(_D[i]), float(_A[i]), float(_ALPHA[i]))
    return t


def forward(q: object) -> FloatArray:
    """Flange pose (4, 4) in the base frame for the joint vector ``q`` (6,)."""
    return np.asarray(forward_many(_checked(q, (6,), "ur5.forward: q")[None, :])[0], dtype=np.float64)


def frames(q: object) -> FloatArray:
    """(7, 4, 4): the base frame (identity) then DH frames 1..6, ``frames(q)[i] = T_0i``."""
    qv = _checked(q, (6,), "ur5.frames: q")
    out = [np.eye(4)]
    for i in range(6):
        out.append(out[-1] @ dh_transform(float(qv[i]), float(_D[i]), float(_A[i]), float(_ALPHA[i])))
    return np.stack(out)


def prop_centre(q: object) -> FloatArray:
    """The ball centre (3,) in the base frame: flange origin + ``P.PROP_OFFSET_M`` along tool z."""
    t = forward(q)
    return np.asarray(t[:3, 3] + P.PROP_OFFSET_M * t[:3, 2], dtype=np.float64)


def wrap(q: FloatArray) -> FloatArray:
    """Angles wrapped to (−π, π]."""
    return np.asarray(math.pi - np.mod(math.pi - q, _TWO_PI), dtype=np.float64)


def inverse(pose: object, q6_hint: float = 0.0) -> FloatArray:
    """Every closed-form joint solution (k, 6), k ≤ 8, of the flange pose (4, 4); wrapped to (−π, π].

    Solutions that do not reproduce the pose to ``POSE_TOL`` are dropped (so a non-rigid or
    unreachable pose gives an empty (0, 6) array), duplicates (the singular branches) merged. At the
    wrist singularity |sin θ5| < ``SINGULAR_S5`` only θ6 + θ234 is determined: θ6 = ``q6_hint`` there.
    """
    t = _checked(pose, (4, 4), "ur5.inverse: pose")
    a2, a3, d4, d5, d6 = float(_A[1]), float(_A[2]), float(_D[3]), float(_D[4]), float(_D[5])
    p, r = t[:3, 3], t[:3, :3]
    p05 = p - d6 * r[:, 2]  # wrist centre (origin of frame 5); its offset from the arm plane is d4
    rho = math.hypot(float(p05[0]), float(p05[1]))
    if rho < d4 - _ACOS_SLACK:
        return np.zeros((0, 6))
    psi = math.atan2(float(p05[1]), float(p05[0]))
    phi = math.acos(min(1.0, d4 / rho))
    cands: list[tuple[float, ...]] = []
    for th1 in (psi + phi + math.pi / 2, psi - phi + math.pi / 2):
        s1, c1 = math.sin(th1), math.cos(th1)
        # z1 = (s1, −c1, 0) seen from frame 6 is (c6·s5, −s6·s5, c5). The recipe's acos of the position
        # form of c5 loses half the digits near θ5 = 0; atan2 of these well-conditioned parts does not.
        ux, uy = r[0, 0] * s1 - r[1, 0] * c1, r[0, 1] * s1 - r[1, 1] * c1
        s5abs, c5 = math.hypot(ux, uy), r[0, 2] * s1 - r[1, 2] * c1
        for sg in (1.0, -1.0):
            th5 = math.atan2(sg * s5abs, c5)
            # at the singularity only θ6 + θ234 is determined: take the hint for θ6
            th6 = float(q6_hint) if s5abs < SINGULAR_S5 else math.atan2(-sg * uy, sg * ux)
            t45 = dh_transform(th5, d5, 0.0, float(_ALPHA[4])) @ dh_transform(th6, d6, 0.0, float(_ALPHA[5]))
            t01 = dh_transform(th1, float(_D[0]), 0.0, float(_ALPHA[0]))
            t14 = np.linalg.inv(t01) @ t @ np.linalg.inv(t45)  # both rigid, well conditioned
            x, y = float(t14[0, 3]), float(t14[1, 3])  # frame-4 origin in the plane of joints 2, 3
            # joints 2..4 are parallel: R14 = Rz(θ2+θ3+θ4)·Rx(π/2), so its first column gives the sum
            th234 = math.atan2(float(t14[1, 0]), float(t14[0, 0]))
            c3 = (x * x + y * y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if abs(c3) > 1.0 + _ACOS_SLACK:
                continue  # out of the arm's reach (beyond rounding)
            th3_abs = math.acos(min(1.0, max(-1.0, c3)))
            for th3 in (th3_abs, -th3_abs):
                th2 = math.atan2(y, x) - math.atan2(a3 * math.sin(th3), a2 + a3 * math.cos(th3))
                cands.append((th1, th2, th3, th234 - th2 - th3, th5, th6))
    if not cands:
        return np.zeros((0, 6))
    qs = wrap(np.asarray(cands, dtype=np.float64))
    err = np.max(np.abs(forward_many(qs) - t), axis=(1, 2))
    kept: list[FloatArray] = []
    for q in qs[err < POSE_TOL]:
        if not any(np.max(np.abs(wrap(q - k))) < 1e-9 for k in kept):
            kept.append(q)
    return np.asarray(kept, dtype=np.float64).reshape(-1, 6)


def _branch_sign(angle: FloatArray) -> FloatArray:
    """Sign of sin(angle), 0 where it is too small to tell a branch (it then matches either sign)."""
    return np.where(np.abs(np.sin(angle)) < _SIGN_EPS, 0.0, np.sign(np.sin(angle)))


def closest_solution(
    solutions: object, q_prev: object, weights: Sequence[float] = DEFAULT_WEIGHTS
) -> FloatArray | None:
    """The branch-consistent solution nearest to ``q_prev``, unwrapped towards it; None if none fits.

    Each joint is moved by whole turns to the representative nearest ``q_prev`` that lies within
    ``P.POSITION_LIMIT_RAD``; solutions keeping the elbow sign (q3) and the wrist sign (sin q5) of
    ``q_prev`` are preferred (the reference found that cost alone flips branches), and among those
    the one with the smallest weighted joint motion Σ w_j |Δq_j| is returned.
    """
    sols = _checked(solutions, (None, 6), "ur5.closest_solution: solutions")
    qp = _checked(q_prev, (6,), "ur5.closest_solution: q_prev")
    w = _checked(weights, (6,), "ur5.closest_solution: weights")
    if sols.shape[0] == 0:
        return None
    u = sols + _TWO_PI * np.round((qp - sols) / _TWO_PI)
    # the nearest turn may overshoot a limit; one turn back is then the nearest one inside
    u = np.where(u > _LIMITS, u - _TWO_PI, u)
    u = np.where(u < -_LIMITS, u + _TWO_PI, u)
    ok = np.all(np.abs(u) <= _LIMITS + 1e-12, axis=1)
    same = np.ones(u.shape[0], dtype=bool)
    for j in (2, 4):
        ref = _branch_sign(qp[j : j + 1])[0]
        if ref != 0.0:
            sign = _branch_sign(u[:, j])
            same &= (sign == ref) | (sign == 0.0)
    pool = ok & same if np.any(ok & same) else ok
    if not np.any(pool):
        return None
    cost = np.where(pool, np.sum(w * np.abs(u - qp), axis=1), np.inf)
    return np.asarray(u[int(np.argmin(cost))], dtype=np.float64).copy()


def prop_pose(p_base: object, direction: object | None = None) -> FloatArray:
    """A flange pose putting the ball centre at ``p_base`` (3,) with the tool z axis along
    ``direction`` (default: radial and horizontal) and tool x as close to straight down as that
    allows (along the base x axis when the tool points straight down)."""
    p = _checked(p_base, (3,), "ur5.prop_pose: p_base")
    if direction is None:
        rho = math.hypot(float(p[0]), float(p[1]))
        if rho < 1e-9:
            raise InvalidDataError("ur5.prop_pose: p_base", found=f"{p.tolist()}", expected="a point off the z axis")
        z = np.array([p[0] / rho, p[1] / rho, 0.0])
    else:
        d = _checked(direction, (3,), "ur5.prop_pose: direction")
        norm = float(np.linalg.norm(d))
        if norm < 1e-9:
            raise InvalidDataError("ur5.prop_pose: direction", found=f"{d.tolist()}", expected="a non-zero vector")
        z = d / norm
    down = np.array([0.0, 0.0, -1.0])
    x = down - float(down @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x /= np.linalg.norm(x)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2] = x, np.cross(z, x), z
    t[:3, 3] = p - P.PROP_OFFSET_M * z
    return t


def ik_prop(
    p_base: object, q_prev: object, weights: Sequence[float] = DEFAULT_WEIGHTS, direction: object | None = None
) -> FloatArray | None:
    """Joints putting the ball centre at ``p_base`` with :func:`prop_pose`, chosen by :func:`closest_solution`."""
    return closest_solution(inverse(prop_pose(p_base, direction)), q_prev, weights)


@dataclass(frozen=True, eq=False)
class Capsule:
    """A segment p0–p1 (base frame, m) swept by a ball of ``radius_m``; a sphere when p0 == p1."""

    p0: FloatArray
    p1: FloatArray
    radius_m: float
    link: str


def link_capsules(q: object) -> list[Capsule]:
    """Collision capsules of the arm and the prop in the base frame (RI radii and offsets, reference §3.1).

    shoulder: the joint-2 housing, along z1 from frame 1 to ``P.SHOULDER_OFFSET_M``; upper_arm: the tube
    at ``P.SHOULDER_OFFSET_M`` along the joint-2 axis; forearm: the tube at ``P.ELBOW_OFFSET_M``; wrist_1:
    along joint 4 up to frame 4; wrist_2: frame 4 → 5; wrist_3: frame 5 → flange; prop: the ball.
    """
    f = frames(q)

    def pt(i: int, x: float, y: float, z: float) -> FloatArray:
        return np.asarray(f[i, :3, :3] @ np.array([x, y, z]) + f[i, :3, 3], dtype=np.float64)

    so, eo, a2, a3 = P.SHOULDER_OFFSET_M, P.ELBOW_OFFSET_M, float(_A[1]), float(_A[2])
    centre = np.asarray(f[6, :3, 3] + P.PROP_OFFSET_M * f[6, :3, 2], dtype=np.float64)
    return [
        Capsule(pt(1, 0, 0, 0), pt(1, 0, 0, so), SHOULDER_RADIUS_M, "shoulder"),
        Capsule(pt(2, -a2, 0, so), pt(2, 0, 0, so), UPPER_ARM_RADIUS_M, "upper_arm"),
        Capsule(pt(3, -a3, 0, eo), pt(3, 0, 0, eo), FOREARM_RADIUS_M, "forearm"),
        Capsule(pt(3, 0, 0, eo), pt(4, 0, 0, 0), WRIST_RADIUS_M, "wrist_1"),
        Capsule(pt(4, 0, 0, 0), pt(5, 0, 0, 0), WRIST_RADIUS_M, "wrist_2"),
        Capsule(pt(5, 0, 0, 0), pt(6, 0, 0, 0), WRIST_RADIUS_M, "wrist_3"),
        Capsule(centre, centre.copy(), P.PROP_RADIUS_M, "prop"),
    ]


@dataclass(frozen=True, kw_only=True)
class Obstacles:
    """The table and the safety plane, in the base frame (m).

    ``table_top_z_m``: the table top (0 = the mounting surface). ``table_x_m`` / ``table_y_m``: the
    table's extent as half-open ranges [lo, hi) (None = unbounded). ``plane_normal`` is a unit vector
    pointing into the robot's side of the plane through ``plane_point``. ``margin_m`` is added to
    every capsule's radius, for the table and the plane alike. ``plane_exempt`` names capsules
    the plane does not apply to (the prop, whose job is to meet the user's hand at the plane).
    """

    table_top_z_m: float = 0.0
    table_x_m: tuple[float, float] | None = None
    table_y_m: tuple[float, float] | None = None
    plane_point: tuple[float, float, float]
    plane_normal: tuple[float, float, float]
    margin_m: float = 0.01
    plane_exempt: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        normal = _checked(self.plane_normal, (3,), "ur5.Obstacles: plane_normal")
        if abs(float(np.linalg.norm(normal)) - 1.0) > 1e-9:
            raise InvalidDataError("ur5.Obstacles: plane_normal", found=normal.tolist(), expected="a unit vector")
        object.__setattr__(self, "plane_normal", tuple(normal.tolist()))
        object.__setattr__(self, "plane_point", tuple(_checked(self.plane_point, (3,), "ur5.Obstacles").tolist()))
        for name in ("table_x_m", "table_y_m"):
            if (rng := getattr(self, name)) is not None:
                lo, hi = _checked(rng, (2,), f"ur5.Obstacles: {name}").tolist()
                if not lo < hi:
                    raise InvalidDataError(f"ur5.Obstacles: {name}", found=rng, expected="lo < hi")
                object.__setattr__(self, name, (lo, hi))
        if _checked([self.table_top_z_m, self.margin_m], (2,), "ur5.Obstacles: top, margin")[1] < 0:
            raise InvalidDataError("ur5.Obstacles: margin_m", found=self.margin_m, expected="≥ 0")


def _below_table(cap: Capsule, obs: Obstacles) -> bool:
    """Whether the capsule dips below the table top + margin somewhere over the table's extent."""
    level = obs.table_top_z_m + cap.radius_m + obs.margin_m
    z0, z1 = float(cap.p0[2]), float(cap.p1[2])
    if min(z0, z1) >= level:
        return False
    # the part of the segment low enough to touch: z is linear in the segment parameter t
    t0, t1 = 0.0, 1.0
    if z0 != z1:
        tc = (level - z0) / (z1 - z0)
        t0, t1 = (0.0, min(1.0, tc)) if z0 < level else (max(0.0, tc), 1.0)
    for axis, rng in ((0, obs.table_x_m), (1, obs.table_y_m)):
        if rng is None:
            continue
        # the footprint grown by the radius (contains the Minkowski sum, so never misses a contact)
        lo, hi = rng[0] - cap.radius_m, rng[1] + cap.radius_m
        a, d = float(cap.p0[axis]), float(cap.p1[axis] - cap.p0[axis])
        if d == 0.0:  # parallel to this side: inside for the whole interval or not at all
            if not lo <= a < hi:
                return False
            continue
        ta, tb = sorted(((lo - a) / d, (hi - a) / d))
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return False
    return True


def collisions(q: object, obstacles: Obstacles) -> list[str]:
    """Names of the capsules that hit the table (the shoulder stands on it) or cross the safety plane; [] = free.

    The plane test is exact: a segment's signed distance to a plane is linear, so its minimum is at an endpoint.
    """
    c, n = np.asarray(obstacles.plane_point), np.asarray(obstacles.plane_normal)
    hits: list[str] = []
    for cap in link_capsules(q):
        clearance = cap.radius_m + obstacles.margin_m
        dmin = min(float((cap.p0 - c) @ n), float((cap.p1 - c) @ n))
        crosses = dmin < clearance and cap.link not in obstacles.plane_exempt
        if crosses or (cap.link != "shoulder" and _below_table(cap, obstacles)):
            hits.append(cap.link)
    return hits

"""The UR5 (CB3) of paper 001 as MJCF, generated from the DH table: no meshes, nothing downloaded.

Layout (``/work/shared/reference/ur5-mujoco.md`` §3.1): body i carries joint i, sits at DH frame
i−1 and turns about its own z; its child sits at ``(a_i, 0, d_i)`` turned by ``Rx(α_i)``, so the
chain is exactly ``T_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)`` and the site ``flange`` is DH frame 6.
Masses, centres of mass and (cylinder) inertias are those of :mod:`gazelog.analysis.ur5_params`;
link shapes are capsules and cylinders with the ROS descriptions' radii and lateral offsets.

The controller is all MJCF (§5.4): a ``position`` actuator (ctrl[0:6] = q_ref) plus a ``velocity``
actuator (ctrl[6:12] = qd_ref) per joint, i.e. PD with velocity feed-forward; gravity compensation
(``gravcomp`` on the bodies, ``actuatorgravcomp`` on the joints) counts against the joint torque
limits (``actuatorfrcrange``). The arm and the prop collide with the table; the safety plane is
drawn only (thin, translucent, non-colliding): collisions with it are checked geometrically elsewhere.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from gazelog.analysis import ur5_params as P

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Setup:
    """Where the robot, its table and the safety plane are, in the world frame (Z up, metres)."""

    #: World position of the UR base frame's origin (on the table top).
    base_pos_m: Vec3
    #: Rotation of the UR base frame about world z (rad).
    base_yaw_rad: float
    #: Centre and full extents of the table box; its top is at ``base_pos_m[2]``.
    table_centre_m: Vec3
    table_size_m: Vec3
    #: A point on the vertical safety plane, and its unit normal pointing into the robot's side.
    plane_point_m: Vec3
    plane_normal: Vec3
    #: Whether the ball prop (stick + ball) is mounted on the flange.
    prop: bool = True


#: The simulated study's setup, from ``docs/haptic-simulation.md`` ("The setup"): the UR5 base at
#: (0.70, −0.05, 0.80) facing the user at the origin (yaw π; world x points from the user towards
#: the robot), the table top x 0.45…1.05, y −0.45…0.35 at z 0.80 (the box reaches the floor), the
#: safety plane through (0.13, 0, 0) with normal (1, 0, 0).
DEFAULT_SETUP = Setup(
    base_pos_m=(0.70, -0.05, 0.80),
    base_yaw_rad=math.pi,
    table_centre_m=(0.75, -0.05, 0.40),
    table_size_m=(0.60, 0.80, 0.80),
    plane_point_m=(0.13, 0.0, 0.0),
    plane_normal=(1.0, 0.0, 0.0),
)

BODIES = ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link")
KP = (3500.0, 3500.0, 3500.0, 3000.0, 3000.0, 3000.0)
KV = (350.0, 350.0, 350.0, 100.0, 100.0, 100.0)
ARMATURE = 0.1
DAMPING = 1.0
PROP_STICK_M = P.PROP_OFFSET_M - P.PROP_RADIUS_M
#: Where the side camera is and what it looks at (world, m): the robot and the user's space.
CAMERA_POS_M = (0.35, -2.3, 1.55)
CAMERA_TARGET_M = (0.40, -0.05, 1.00)

_R_SHOULDER, _R_UPPER, _R_FORE, _R_WRIST = 0.06, 0.054, 0.04, 0.04
_ARM = 'contype="1" conaffinity="1"'
_VISUAL_ONLY = 'contype="0" conaffinity="0"'


def _f(*values: float) -> str:
    """Numbers as MJCF text (repr precision, so the chain is exact)."""
    return " ".join(repr(float(v)) for v in values)


def _rx_quat(alpha: float) -> str:
    return _f(math.cos(alpha / 2), math.sin(alpha / 2), 0.0, 0.0)


def _in_body(i: int, point: Vec3) -> Vec3:
    """A point given in DH frame i+1 (0-based joint i), in the coordinates of body i."""
    a, d, alpha = P.DH_A_M[i], P.DH_D_M[i], P.DH_ALPHA_RAD[i]
    x, y, z = point
    c, s = math.cos(alpha), math.sin(alpha)
    return (a + x, c * y - s * z, d + s * y + c * z)


def _link_geoms(i: int) -> list[str]:
    """Capsules and cylinders of link i (0-based), in body-i coordinates (DH frame i−1 turned by q_i)."""
    a2, a3 = P.DH_A_M[1], P.DH_A_M[2]
    d1, d4, d5, d6 = P.DH_D_M[0], P.DH_D_M[3], P.DH_D_M[4], P.DH_D_M[5]
    z_up = P.SHOULDER_OFFSET_M  # the upper-arm tube, along the shoulder axis
    z_fore = P.ELBOW_OFFSET_M  # the forearm tube
    shapes: list[tuple[str, str, tuple[float, ...], float]] = []
    if i == 0:
        shapes = [
            ("shoulder", "cylinder", (0, 0, 0.03, 0, 0, d1 + 0.03), _R_SHOULDER),
            ("shoulder_joint", "cylinder", (0, 0, d1, 0, -0.07, d1), _R_SHOULDER),
        ]
    elif i == 1:
        shapes = [
            ("shoulder_housing", "cylinder", (0, 0, 0.07, 0, 0, z_up + 0.055), _R_SHOULDER),
            ("upper_arm", "capsule", (0, 0, z_up, a2, 0, z_up), _R_UPPER),
        ]
    elif i == 2:
        shapes = [
            ("elbow", "cylinder", (0, 0, z_fore - 0.03, 0, 0, z_up - 0.03), _R_FORE + 0.01),
            ("forearm", "capsule", (0, 0, z_fore, a3, 0, z_fore), _R_FORE),
        ]
    elif i == 3:
        shapes = [("wrist_1", "cylinder", (0, 0, z_fore - 0.04, 0, 0, d4 + 0.03), _R_WRIST)]
    elif i == 4:
        shapes = [("wrist_2", "cylinder", (0, 0, -0.03, 0, 0, d5 + 0.02), _R_WRIST)]
    else:
        shapes = [("wrist_3", "cylinder", (0, 0, -0.03, 0, 0, d6 - 0.005), _R_WRIST)]
    return [
        f'<geom name="{name}" type="{kind}" fromto="{_f(*ft)}" size="{_f(r)}" {_ARM} rgba="0.7 0.72 0.75 1"/>'
        for name, kind, ft, r in shapes
    ]


def _prop(setup: Setup) -> list[str]:
    """The flange and ball-centre sites, and (if mounted) the prop body; in wrist-3 coordinates."""
    d6 = P.DH_D_M[5]
    lines = [
        f'<site name="flange" pos="{_f(0, 0, d6)}" size="0.01" rgba="0 0 1 1"/>',
        f'<site name="ball_center" pos="{_f(0, 0, d6 + P.PROP_OFFSET_M)}" size="0.005" rgba="1 1 0 1"/>',
    ]
    if setup.prop:
        m, r = P.PROP_MASS_KG, P.PROP_RADIUS_M
        inertia = 0.4 * m * r * r
        lines += [
            f'<body name="prop" pos="{_f(0, 0, d6)}" gravcomp="1">',
            f'  <inertial pos="{_f(0, 0, P.PROP_OFFSET_M)}" mass="{_f(m)}"'
            f' diaginertia="{_f(inertia, inertia, inertia)}"/>',
            f'  <geom name="prop_stick" type="cylinder" fromto="{_f(0, 0, 0, 0, 0, PROP_STICK_M)}" size="0.01"'
            f' {_ARM} rgba="0.2 0.2 0.2 1"/>',
            f'  <geom name="prop_ball" type="sphere" pos="{_f(0, 0, P.PROP_OFFSET_M)}" size="{_f(r)}"'
            f' {_ARM} rgba="0.9 0.15 0.1 1"/>',
            "</body>",
        ]
    return lines


def _chain(setup: Setup) -> list[str]:
    """The base body and the six links, nested."""
    yaw = setup.base_yaw_rad
    lines = [
        f'<body name="base" pos="{_f(*setup.base_pos_m)}" quat="{_f(math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))}">',
        f'<geom name="base" type="cylinder" fromto="{_f(0, 0, 0.002, 0, 0, 0.025)}" size="0.075" {_ARM}'
        ' rgba="0.3 0.3 0.35 1"/>',
        '<site name="base_frame" size="0.01"/>',
    ]
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat = _f(1, 0, 0, 0)
    for i, (joint, body) in enumerate(zip(P.JOINTS, BODIES, strict=True)):
        lim, tau = P.POSITION_LIMIT_RAD[i], P.TORQUE_LIMIT_NM[i]
        ix, iy, iz = P.INERTIA_KG_M2[i]
        lines += [
            f'<body name="{body}" pos="{_f(*pos)}" quat="{quat}" gravcomp="1">',
            f'<joint name="{joint}" type="hinge" axis="0 0 1" range="{_f(-lim, lim)}" armature="{_f(ARMATURE)}"'
            f' damping="{_f(DAMPING)}" actuatorfrcrange="{_f(-tau, tau)}" actuatorgravcomp="true"/>',
            f'<inertial pos="{_f(*_in_body(i, P.COM_M[i]))}" quat="{_rx_quat(P.DH_ALPHA_RAD[i])}"'
            f' mass="{_f(P.MASS_KG[i])}" diaginertia="{_f(ix, iy, iz)}"/>',
            *_link_geoms(i),
        ]
        pos, quat = (P.DH_A_M[i], 0.0, P.DH_D_M[i]), _rx_quat(P.DH_ALPHA_RAD[i])
    lines += _prop(setup)
    lines += ["</body>"] * (len(BODIES) + 1)
    return lines


def _plane(setup: Setup) -> str:
    """The safety plane as a 2 m × 2 m × 4 mm box, centred at 1 m height in the plane."""
    nx, ny, nz = setup.plane_normal
    norm = math.sqrt(nx * nx + ny * ny)
    u: Vec3 = (-ny / norm, nx / norm, 0.0) if norm > 1e-9 else (1.0, 0.0, 0.0)
    v = (ny * u[2] - nz * u[1], nz * u[0] - nx * u[2], nx * u[1] - ny * u[0])
    px, py, pz = setup.plane_point_m
    c0 = (px, py, 1.0)
    off = sum((c0[k] - setup.plane_point_m[k]) * setup.plane_normal[k] for k in range(3))
    centre = (px - off * nx, py - off * ny, 1.0 - off * nz)
    return (
        f'<geom name="safety_plane" type="box" pos="{_f(*centre)}" xyaxes="{_f(*u, *v)}" size="1 1 0.002"'
        f' {_VISUAL_ONLY} castshadow="false" rgba="0.2 0.6 1 0.2"/>'
        f" <!-- through {_f(px, py, pz)} -->"
    )


def _camera_xyaxes() -> str:
    """The side camera's axes: x to the right of the view, y up (it looks along −z)."""
    d = [t - p for t, p in zip(CAMERA_TARGET_M, CAMERA_POS_M, strict=True)]
    right = [d[1], -d[0], 0.0]  # d × world z
    rn = math.sqrt(right[0] ** 2 + right[1] ** 2)
    x = [c / rn for c in right]
    up = [x[1] * d[2] - x[2] * d[1], x[2] * d[0] - x[0] * d[2], x[0] * d[1] - x[1] * d[0]]
    un = math.sqrt(sum(c * c for c in up))
    return _f(*x, *(c / un for c in up))


def ur5_mjcf(setup: Setup = DEFAULT_SETUP, *, timestep_s: float = 0.002) -> str:
    """The MJCF text of the UR5 with its table, safety plane, (optional) prop, actuators and camera."""
    if not timestep_s > 0:
        raise ValueError(f"timestep_s must be positive, got {timestep_s}")
    adjacent = ("base", *BODIES, *(("prop",) if setup.prop else ()))
    excludes = [f'<exclude body1="{a}" body2="{b}"/>' for a, b in itertools.pairwise(adjacent)]
    half = tuple(s / 2 for s in setup.table_size_m)
    position = [f'<position name="{j}" joint="{j}" kp="{_f(kp)}"/>' for j, kp in zip(P.JOINTS, KP, strict=True)]
    velocity = [f'<velocity name="{j}_v" joint="{j}" kv="{_f(kv)}"/>' for j, kv in zip(P.JOINTS, KV, strict=True)]
    lines = [
        '<mujoco model="ur5_cb3_paper001">',
        '<compiler angle="radian" autolimits="true"/>',
        f'<option timestep="{_f(timestep_s)}" integrator="implicitfast"/>',
        '<visual><quality shadowsize="1024"/><global offwidth="1280" offheight="960"/></visual>',
        "<worldbody>",
        '<light name="top" pos="0.4 -0.4 3" dir="0 0.1 -1" directional="true" castshadow="true"/>',
        '<geom name="floor" type="plane" size="3 3 0.05" rgba="0.85 0.85 0.8 1" contype="0" conaffinity="0"/>',
        f'<geom name="table" type="box" pos="{_f(*setup.table_centre_m)}" size="{_f(*half)}"'
        f' {_ARM} rgba="0.55 0.42 0.3 1"/>',
        _plane(setup),
        f'<camera name="side" pos="{_f(*CAMERA_POS_M)}" xyaxes="{_camera_xyaxes()}" fovy="50"/>',
        *_chain(setup),
        "</worldbody>",
        "<contact>",
        *excludes,
        "</contact>",
        "<actuator>",
        *position,
        *velocity,
        "</actuator>",
        "</mujoco>",
    ]
    return "\n".join(lines) + "\n"

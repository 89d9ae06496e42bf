"""The UR5 (CB3) as published: DH parameters, masses, centres of mass, joint limits.

Sources (``../shared/reference/ur5-mujoco.md`` §1): the DH table of ros-industrial
``universal_robot`` (melodic, ``ur_description/config/ur5/physical_parameters.yaml``), equal to
the UR5/CB3 manual's series-3 table; masses and centres of mass of the UR article "DH
Parameters for calculations of kinematics and dynamics" (via Universal_Robots_ROS2_Description);
inertias from the ROS descriptions' cylinder approximation; limits from ``joint_limits.yaml``.
The convention is standard DH, ``T_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)``; at q = 0 the arm is
stretched along −x of the UR base frame.
"""

from __future__ import annotations

import math

JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")

#: Standard DH parameters, per joint: a (m), d (m), alpha (rad).
DH_A_M = (0.0, -0.42500, -0.39225, 0.0, 0.0, 0.0)
DH_D_M = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
DH_ALPHA_RAD = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)

#: Link masses (kg) and centres of mass in DH frame i (m); the base's 4.0 kg does not move.
MASS_KG = (3.7, 8.393, 2.33, 1.219, 1.219, 0.1879)
COM_M = (
    (0.0, -0.02561, 0.00193),
    (0.2125, 0.0, 0.11336),
    (0.15, 0.0, 0.0265),
    (0.0, -0.0018, 0.01634),
    (0.0, 0.0018, 0.01634),
    (0.0, 0.0, -0.001159),
)
#: Diagonal inertias (kg m²) in DH frame i, from the ROS descriptions' cylinder approximation
#: (UR publishes none: "negligible for the small robots").
INERTIA_KG_M2 = (
    (0.014972, 0.014972, 0.010406),
    (0.015107, 0.133886, 0.133886),
    (0.004095, 0.031217, 0.031217),
    (0.002014, 0.002014, 0.002194),
    (0.001831, 0.001831, 0.002194),
    (8.0625e-5, 8.0625e-5, 1.3212e-4),
)
#: Lateral offsets not in the DH chain but where the links are (for collision geometry).
SHOULDER_OFFSET_M = 0.13585
ELBOW_OFFSET_M = 0.0165

#: Joint limits: ±2π on every joint (the elbow kept within ±π, as ROS does: the shoulder blocks it).
POSITION_LIMIT_RAD = (2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi)
#: 180°/s on all six joints of the UR5.
VELOCITY_LIMIT_RAD_S = (math.pi,) * 6
#: UR publishes no acceleration limit; URScript movej's default, 1.4 rad/s², is the default here.
ACCELERATION_LIMIT_RAD_S2 = (1.4,) * 6
TORQUE_LIMIT_NM = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
#: URScript movej's default speed of the leading axis (rad/s).
MOVEJ_SPEED_RAD_S = 1.05
MOVEJ_ACCELERATION_RAD_S2 = 1.4

#: Reach (m) and payload (kg), datasheet values.
REACH_M = 0.85
PAYLOAD_KG = 5.0

#: Paper 001's prop: a ball of 7 cm radius on the flange (the tennis ball), its centre this far
#: out along the tool z axis (a 2 cm stick plus the radius); its mass is an assumption.
PROP_RADIUS_M = 0.07
PROP_OFFSET_M = 0.09
PROP_MASS_KG = 0.35

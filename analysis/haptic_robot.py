"""The haptic study's robot: the UR5 placed by the scene, its joint goals and its trajectory library.

The scene (:mod:`gazelog.haptic_scene`) gives the UR5's base pose on its table, the table and
the safety plane in the world frame. Each target's joint goal puts the prop's ball centre on
the target's centre (:func:`gazelog.analysis.ur5.ik_prop`), all in one arm configuration: the
solution closest to :data:`HOME_Q` (elbow up, wrist towards the user), so that every
trajectory between two goals is a short joint-space move (MoveIt would plan the same way
between nearby goals). Every ordered pair of goals gets a pre-computed synchronised trapezoid
(URScript ``movej``), checked for collisions with the table and the safety plane
(:func:`gazelog.analysis.ur5.collisions`), as the paper pre-computes its trajectories.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from gazelog.analysis import ur5
from gazelog.analysis import ur5_params as P
from gazelog.analysis.ur5_mjcf import Setup
from gazelog.analysis.ur5_trajectory import (
    MOVEJ_ACCELERATION_RAD_S2,
    MOVEJ_VELOCITY_RAD_S,
    Limits,
    TrajectoryLibrary,
)
from gazelog.errors import InvalidDataError
from gazelog.haptic_scene import HapticScene

FloatArray = npt.NDArray[np.float64]

#: The configuration every goal stays close to: the arm turned towards the user (at q1 = 0 a
#: UR5 stretches along its base's −x, which the base's yaw of π points away from the user),
#: shoulder and elbow raised, the wrist down.
HOME_Q = np.array([math.pi, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
#: The pull towards HOME_Q while solving for a goal (per radian, against metres of position error).
PULL = 0.05
#: The pulls of the prop's direction towards the user tried in turn while solving for a goal
#: (a strong pull swings the upper arm into the table for the targets right above the base).
FACE = (0.2, 0.05, 0.0)
#: A goal puts the ball centre this close to the target's centre (m).
GOAL_TOL_M = 1e-6
#: How far (m) a part of the arm must stay from the table top and the safety plane.
CLEARANCE_M = 0.01


@dataclass(frozen=True, eq=False)
class HapticRobot:
    scene: HapticScene
    #: World from UR base: rotation and translation.
    base_rotation: FloatArray
    base_origin_m: FloatArray
    goals: dict[str, FloatArray]
    library: TrajectoryLibrary
    obstacles: ur5.Obstacles

    def to_world(self, p_base: npt.ArrayLike) -> FloatArray:
        out: FloatArray = np.asarray(p_base, dtype=np.float64) @ self.base_rotation.T + self.base_origin_m
        return out

    def prop_world(self, q: npt.ArrayLike) -> FloatArray:
        return self.to_world(ur5.prop_centre(q))

    def mujoco_setup(self) -> Setup:
        """The same placement for the MuJoCo model (:mod:`gazelog.analysis.ur5_mjcf`)."""
        s = self.scene
        x0, x1, y0, y1 = s.table_extent_m
        h = s.table_height_m
        yaw = float(Rotation.from_matrix(self.base_rotation).as_euler("xyz")[2])
        return Setup(
            base_pos_m=s.robot_base_m,
            base_yaw_rad=yaw,
            table_centre_m=((x0 + x1) / 2, (y0 + y1) / 2, h / 2),
            table_size_m=(x1 - x0, y1 - y0, h),
            plane_point_m=s.plane_point_m,
            plane_normal=s.plane_normal,
        )


def _obstacles(scene: HapticScene, rot: FloatArray, origin: FloatArray) -> ur5.Obstacles:
    x0, x1, y0, y1 = scene.table_extent_m
    corners = np.array([[x0, y0, scene.table_height_m], [x1, y1, scene.table_height_m]])
    cb = (corners - origin) @ rot
    point = (np.asarray(scene.plane_point_m) - origin) @ rot
    normal = np.asarray(scene.plane_normal) @ rot
    return ur5.Obstacles(
        table_top_z_m=float(cb[0, 2]),
        table_x_m=(float(cb[:, 0].min()), float(cb[:, 0].max())),
        table_y_m=(float(cb[:, 1].min()), float(cb[:, 1].max())),
        plane_point=(float(point[0]), float(point[1]), float(point[2])),
        plane_normal=(float(normal[0]), float(normal[1]), float(normal[2])),
        margin_m=CLEARANCE_M,
        # The ball is where the user touches it: right at the plane for the nearest targets.
        plane_exempt=("prop",),
    )


def _goal(p_base: FloatArray, obstacles: ur5.Obstacles) -> FloatArray | None:
    """Joints putting the ball centre on ``p_base``, as close to :data:`HOME_Q` as that allows.

    A ball can be touched from any side, so the prop's orientation is free: the position alone
    is solved (three equations, six joints), first with a pull towards :data:`HOME_Q` and of
    the prop towards the user, which picks one solution, then exactly from there. Every goal so
    stays in one arm configuration and the moves between goals are short (closed-form IK with
    one fixed tool orientation per target swung the wrists by up to 2π between neighbours).
    """
    lo = -np.asarray(P.POSITION_LIMIT_RAD)
    hi = np.asarray(P.POSITION_LIMIT_RAD)
    w = np.sqrt(np.asarray(ur5.DEFAULT_WEIGHTS))
    towards_user = -np.asarray(obstacles.plane_normal)

    def exact(q: FloatArray) -> FloatArray:
        return ur5.prop_centre(q) - p_base

    for face in FACE:

        def pulled(q: FloatArray, face: float = face) -> FloatArray:
            # The prop held out towards the user keeps the wrist behind the ball, off the safety plane.
            tool_z = ur5.forward(q)[:3, 2]
            return np.concatenate([exact(q), PULL * w * (q - HOME_Q), face * (tool_z - towards_user)])

        q0 = least_squares(pulled, HOME_Q, bounds=(lo, hi)).x
        q = least_squares(exact, q0, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
        if np.linalg.norm(exact(q)) <= GOAL_TOL_M and not ur5.collisions(q, obstacles):
            out: FloatArray = q
            return out
    return None


def build_robot(
    scene: HapticScene, *, v_max: Limits = MOVEJ_VELOCITY_RAD_S, a_max: Limits = MOVEJ_ACCELERATION_RAD_S2
) -> HapticRobot:
    """Goals for every target and the trajectory library between them; a target the prop cannot
    reach, or whose goal collides, is an error naming it."""
    rot = Rotation.from_quat(scene.robot_base_q_xyzw).as_matrix()
    origin = np.asarray(scene.robot_base_m, dtype=np.float64)
    obstacles = _obstacles(scene, rot, origin)
    goals: dict[str, FloatArray] = {}
    for tid, p in zip(scene.target_ids, scene.targets_m, strict=True):
        pb = (p - origin) @ rot
        q = _goal(pb, obstacles)
        if q is None:
            dist = float(np.linalg.norm(pb))
            raise InvalidDataError(
                f"haptic scene target {tid}",
                found=f"no collision-free UR5 pose with the prop at {np.round(p, 3).tolist()} ({dist:.3f} m from base)",
                expected="a point the prop can reach from the robot's side of the safety plane",
            )
        goals[tid] = q
    library = TrajectoryLibrary.build(
        goals, ready=HOME_Q, v_max=v_max, a_max=a_max, check=lambda q: ur5.collisions(q, obstacles)
    )
    return HapticRobot(scene, rot, origin, goals, library, obstacles)

"""The haptic study's physical setup (paper 001, Sections 3.1, 3.4, 3.5 and 3.7), in the canonical world frame.

World frame: right-handed, Z up, metres. The origin is on the floor below the centre of the
user's seat, X points from the user towards the robot and Y to the user's left. The Unity
scene uses the same origin with Unity's axes (left-handed, Y up, Z forward), mapped by
:data:`gazelog.frames.UNITY_LEFT_HANDED` (Unity X = -world Y, Unity Y = world Z, Unity Z = world X).

The paper gives only the rings (25 / 50 / 75 cm from a centre, 1/3, 2/3 and the full arm
length) and that the long trajectory P1 -> P16 passes near P8 and P13. The simulator's layout:

* the centre of the rings is the user's right shoulder (the reaching arm), so ring = the
  fraction of the arm's length;
* each ball is given by its ring, its azimuth (degrees, positive to the user's left) and its
  elevation (degrees, positive up) seen from the shoulder, so ring distances are exact;
* P1, P8, P13 and P16 lie (nearly) on one great circle of the far ring, P8 a third and P13
  two thirds of the way: the straight segment P1 -> P16 passes within :data:`LINE_PASS_M` of
  P8 and P13, and a hand that keeps its arm extended (the curved reach of
  :mod:`gazelog.simulate.haptic_motion`) passes closer still;
* every ball is within :data:`UR5_REACH_M` (minus a 5 cm margin for the prop) of the robot
  base and entirely on the robot's side of the safety plane, above the robot's table, and no
  two balls are closer than 19 cm (centre to centre) or 12 degrees apart seen from the eyes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.frames import UNITY_LEFT_HANDED

FloatArray = npt.NDArray[np.float64]

#: The seat's top surface: 0.6 m above the floor, centred on the origin.
SEAT_HEIGHT_M = 0.60
SEAT_CENTRE_M = (0.0, 0.0, SEAT_HEIGHT_M)
#: The user's right shoulder joint (seated, upright): the centre of the target rings.
SHOULDER_M = (0.0, -0.19, 1.17)
RING_CENTRE_M = SHOULDER_M
#: The midpoint between the eyes when the user sits upright looking straight ahead.
EYES_REST_M = (0.07, 0.0, 1.38)
#: The head's rotation pivot (upper neck), relative to the eyes in the head frame (X forward, Z up).
NECK_IN_HEAD_M = (-0.08, 0.0, -0.11)
#: The headset's tracked point (Unity main camera, ``helmet_pos``) in the head frame: 37 mm in
#: front of the eyes, 1.5 mm below them (SRanipal reports the eyes at z = -37 mm, y = +1.5 mm).
HMD_IN_HEAD_M = (0.037, 0.0, -0.0015)

#: The robot: a UR5 on a 0.8 m table, 0.7 m in front of the seat centre and 5 cm to the user's
#: right (the reaching hand's side), facing the user (its base X axis points to -world X).
TABLE_HEIGHT_M = 0.80
ROBOT_BASE_M = (0.70, -0.05, TABLE_HEIGHT_M)
ROBOT_BASE_Q_XYZW = (0.0, 0.0, 1.0, 0.0)
UR5_REACH_M = 0.85
#: The robot's table top: ``x_min, x_max, y_min, y_max`` (the user's knees fit below its front edge).
TABLE_EXTENT_M = (0.45, 1.05, -0.45, 0.35)

#: The safety plane between the workspaces: points ``x`` with ``(x - point) . normal > 0`` are the
#: robot's side. It is just in front of the user's face; every ball lies wholly beyond it.
SAFETY_PLANE_POINT_M = (0.13, 0.0, 0.0)
SAFETY_PLANE_NORMAL = (1.0, 0.0, 0.0)

BALL_RADIUS_M = 0.07
#: Ball centre to hand tracker while the hand holds a ball (paper Section 4.4: about 8 cm).
TRACKER_GRASP_DISTANCE_M = 0.08
#: The straight segment P1 -> P16 passes within this distance of the centres of P8 and P13.
LINE_PASS_M = 0.09
#: The simulated hand tracker path of every P1 -> P16 reach passes within this distance of the
#: centres of P8 and P13 (and they are the balls nearest to the hand on the way, in that order).
HAND_PASS_M = 0.10

RINGS_M = {"near": 0.25, "middle": 0.50, "far": 0.75}

#: P1..P16: (ring, azimuth deg, elevation deg) seen from the right shoulder.
_SPEC: tuple[tuple[str, float, float], ...] = (
    ("far", 33.0, 30.0),  # P1: upper left
    ("far", -33.0, 15.0),  # P2
    ("near", -34.0, -4.0),  # P3
    ("middle", -58.0, -3.0),  # P4
    ("near", 4.0, -34.0),  # P5
    ("middle", 0.0, -20.0),  # P6
    ("far", 47.0, -16.0),  # P7: lower left
    ("far", 17.0, 24.0),  # P8: on the P1 -> P16 arc, a third of the way
    ("middle", 18.0, 9.0),  # P9
    ("near", 34.0, 4.0),  # P10
    ("near", -4.0, 34.0),  # P11
    ("middle", -19.0, 37.0),  # P12
    ("far", 6.0, 13.0),  # P13: on the P1 -> P16 arc, two thirds of the way
    ("middle", -15.0, -2.0),  # P14
    ("middle", 39.0, 18.0),  # P15
    ("far", -4.0, -3.0),  # P16: straight ahead at shoulder height
)

TARGET_IDS: tuple[str, ...] = tuple(f"P{i}" for i in range(1, len(_SPEC) + 1))


def _position(ring: str, azimuth_deg: float, elevation_deg: float) -> FloatArray:
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    u = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    out: FloatArray = np.asarray(RING_CENTRE_M) + RINGS_M[ring] * u
    return out


def _frozen(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


#: Ball centres, (16, 3), row i is P(i+1).
TARGETS_M: FloatArray = _frozen(np.array([_position(*s) for s in _SPEC]))
TARGET_RINGS: tuple[str, ...] = tuple(s[0] for s in _SPEC)


def target_index(target: str) -> int:
    """Row of ``P<k>`` in :data:`TARGETS_M` (``P1`` -> 0)."""
    try:
        return TARGET_IDS.index(target)
    except ValueError:
        raise KeyError(f"unknown target {target!r}; targets are P1..P{len(TARGET_IDS)}") from None


def target_position(target: str) -> FloatArray:
    out: FloatArray = TARGETS_M[target_index(target)].copy()
    return out


def grasp_point(target: str) -> FloatArray:
    """Where the hand tracker is while the hand holds ``target``.

    The tracker sits on the back of the hand, :data:`TRACKER_GRASP_DISTANCE_M` from the ball
    centre, above the ball and on the user's side of it (the hand grips the ball from
    behind and above).
    """
    p = target_position(target)
    u = p - np.asarray(SHOULDER_M)
    u[2] = 0.0
    u /= np.linalg.norm(u)
    d = -0.6 * u + np.array([0.0, 0.0, 0.8])
    out: FloatArray = p + TRACKER_GRASP_DISTANCE_M * d / np.linalg.norm(d)
    return out


class LengthClass(Enum):
    """The paper's classes of point-to-point trajectories (Section 3.7)."""

    LONG = "long"
    MEDIUM = "medium"
    SHORT = "short"


@dataclass(frozen=True)
class Trajectory:
    start: str
    target: str
    length: LengthClass

    @property
    def name(self) -> str:
        return f"{self.start}-{self.target}"

    @property
    def distance_m(self) -> float:
        return float(np.linalg.norm(target_position(self.target) - target_position(self.start)))


def _trajectories(length: LengthClass, pairs: str) -> tuple[Trajectory, ...]:
    out = []
    for pair in pairs.split():
        a, b = pair.split("-")
        out.append(Trajectory(a, b, length))
    return tuple(out)


#: The 14 trajectories of Section 3.7, in the paper's order.
TRAJECTORIES: tuple[Trajectory, ...] = (
    _trajectories(LengthClass.LONG, "P1-P6 P1-P16 P7-P16 P1-P7 P4-P16")
    + _trajectories(LengthClass.MEDIUM, "P1-P13 P7-P15 P12-P13 P8-P12")
    + _trajectories(LengthClass.SHORT, "P6-P14 P6-P9 P3-P11 P13-P16 P14-P16")
)


def trajectory(name: str) -> Trajectory:
    for t in TRAJECTORIES:
        if t.name == name:
            return t
    raise KeyError(f"unknown trajectory {name!r}")


def to_unity(p: npt.ArrayLike) -> FloatArray:
    """Canonical world points (n, 3) or (3,) -> Unity world coordinates (same origin)."""
    return UNITY_LEFT_HANDED.inverse().positions(p)


def _vec(v: npt.ArrayLike) -> list[float]:
    return [round(float(x), 6) for x in np.asarray(v, dtype=np.float64)]


def scene_description() -> dict[str, Any]:
    """The content of ``scene/targets.json``: every position both in the canonical frame and in Unity's."""
    unity_q = UNITY_LEFT_HANDED.inverse().quaternions(np.asarray(ROBOT_BASE_Q_XYZW))
    return {
        "format": "gazelog-haptic-scene",
        "version": 1,
        "description": (
            "Ball targets of the haptic study (paper 001). 'world' is gazelog's canonical frame "
            "(right-handed, Z up, metres, origin on the floor below the seat centre, X towards the "
            "robot, Y to the user's left); 'unity' is the Unity scene (left-handed, Y up, Z towards "
            "the robot, same origin, unity = (-world.y, world.z, world.x))."
        ),
        "frames": {
            "world": "canonical: right-handed, X forward (towards the robot), Y left, Z up, metres",
            "unity": "Unity: left-handed, X right, Y up, Z forward, metres; unity = (-y, z, x) of world",
        },
        "units": {"position": "m", "angle": "deg", "quaternion": "xyzw"},
        "ball_radius_m": BALL_RADIUS_M,
        "ring_centre": {"description": "the user's right shoulder", "world": _vec(RING_CENTRE_M)},
        "rings_m": dict(RINGS_M),
        "targets": [
            {
                "id": tid,
                "index": i + 1,
                "ring": ring,
                "azimuth_deg": az,
                "elevation_deg": el,
                "world": _vec(TARGETS_M[i]),
                "unity": _vec(to_unity(TARGETS_M[i])),
            }
            for i, (tid, (ring, az, el)) in enumerate(zip(TARGET_IDS, _SPEC, strict=True))
        ],
        "robot_base": {
            "model": "UR5",
            "reach_m": UR5_REACH_M,
            "world": _vec(ROBOT_BASE_M),
            "world_q_xyzw": _vec(ROBOT_BASE_Q_XYZW),
            "unity": _vec(to_unity(ROBOT_BASE_M)),
            "unity_q_xyzw": _vec(unity_q),
            "table_height_m": TABLE_HEIGHT_M,
            "table_extent_world_m": {
                "x_min": TABLE_EXTENT_M[0],
                "x_max": TABLE_EXTENT_M[1],
                "y_min": TABLE_EXTENT_M[2],
                "y_max": TABLE_EXTENT_M[3],
            },
        },
        "safety_plane": {
            "description": "points p with (p - point) . normal > 0 are the robot's workspace",
            "world_point": _vec(SAFETY_PLANE_POINT_M),
            "world_normal": _vec(SAFETY_PLANE_NORMAL),
            "unity_point": _vec(to_unity(SAFETY_PLANE_POINT_M)),
            "unity_normal": _vec(UNITY_LEFT_HANDED.inverse().vectors(SAFETY_PLANE_NORMAL)),
        },
        "seat": {"height_m": SEAT_HEIGHT_M, "world": _vec(SEAT_CENTRE_M), "unity": _vec(to_unity(SEAT_CENTRE_M))},
        "head_rest": {
            "description": "midpoint between the eyes, user seated upright",
            "world": _vec(EYES_REST_M),
            "unity": _vec(to_unity(EYES_REST_M)),
        },
        "trajectories": [
            {"name": t.name, "start": t.start, "target": t.target, "length": t.length.value} for t in TRAJECTORIES
        ],
    }


def write_scene(path: Path) -> None:
    """Write :func:`scene_description` as indented JSON (LF, final newline)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(scene_description(), indent=2) + "\n", encoding="utf-8")

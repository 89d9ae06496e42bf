"""The handover study's physical setup (paper 000, Section II-A), in the canonical world frame.

Two participants sit on opposite sides of a table: participant 0 at ``x < 0`` facing ``+x``,
participant 1 at ``x > 0`` facing ``-x``. Each has a puzzle in front of them, three cups to
the right of the puzzle (their start positions) and three free places to its left (the final
positions of pick-and-place). Positions on a participant's side are given in that
participant's *table frame*: ``forward`` (metres from the seat towards the partner) and
``left`` (metres to their left), on the table top.

All sizes are in metres. The layout is the simulator's choice where the paper gives none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

TABLE_TOP_Z_M = 0.75
#: The table spans ``|x| <= TABLE_HALF_DEPTH_M`` (between the participants) and ``|y| <= TABLE_HALF_WIDTH_M``.
TABLE_HALF_DEPTH_M = 0.45
TABLE_HALF_WIDTH_M = 0.80
#: Seated eye height and distance of the eyes from the table centre.
EYE_HEIGHT_M = 1.20
SEAT_DISTANCE_M = 0.78
#: Room: walls at these distances from the table centre, floor at z = 0, ceiling at 2.8 m.
ROOM_HALF_DEPTH_M = 3.0
ROOM_HALF_WIDTH_M = 2.6
ROOM_HEIGHT_M = 2.8

CUP_RADIUS_M = 0.04
CUP_HEIGHT_M = 0.10
#: The three cups of each side, in slot order, and their fill levels (paper: empty, 50 %, 90 %).
CUP_FILLS = ("empty", "half", "full")
FILL_FRACTION = {"empty": 0.0, "half": 0.5, "full": 0.9}

PUZZLE_FORWARD_M = 0.52
PUZZLE_HALF_SIZE_M = 0.09
PUZZLE_HEIGHT_M = 0.03
#: A 3 x 3 grid of LEGO pieces on each puzzle (piece size, height).
LEGO_SIZE_M = 0.032
LEGO_HEIGHT_M = 0.02

#: Cup places on a participant's side, (forward, left) in their table frame. The table's near
#: edge is at forward = SEAT_DISTANCE_M - TABLE_HALF_DEPTH_M = 0.33 m, its middle at 0.78 m.
START_SLOTS = ((0.42, -0.25), (0.53, -0.29), (0.64, -0.25))
FINAL_SLOTS = ((0.42, 0.25), (0.53, 0.29), (0.64, 0.25))
#: Where a receiver puts down a cup handed to them (their far right).
RECEIVED_SLOTS = ((0.42, -0.44), (0.53, -0.48), (0.64, -0.44))
#: The right hand's resting place while working on the puzzle (forward, left, height above the table).
HAND_REST = (0.40, -0.10, 0.04)
#: The handover meeting point in the giver's table frame: over the table centre, slightly to the giver's right.
HANDOVER_POINT = (SEAT_DISTANCE_M, -0.06, 0.20)

#: Head rigid body: origin between the eyes; eyes 3.2 cm to each side.
EYE_HALF_IPD_M = 0.032
#: The face point other people look at, in the head body frame (X forward, Y left, Z up).
FACE_OFFSET_M = (0.03, 0.0, -0.035)
#: The shoulder the arm hangs from, relative to the eyes (forward, left, up), in the seat frame.
SHOULDER_OFFSET_M = (-0.05, -0.18, -0.30)
#: The palm centre in the wrist body frame (X along the forearm, Y left, Z up from the back of the hand).
PALM_OFFSET_M = (0.08, 0.0, -0.02)


@dataclass(frozen=True)
class Side:
    """One participant's seat: the map from their table frame to the world frame."""

    participant: int

    @property
    def sign(self) -> float:
        """-1 for participant 0 (at negative x), +1 for participant 1."""
        return -1.0 if self.participant == 0 else 1.0

    @property
    def forward(self) -> FloatArray:
        return np.array([-self.sign, 0.0, 0.0])

    @property
    def left(self) -> FloatArray:
        return np.array([0.0, -self.sign, 0.0])

    @property
    def yaw_rad(self) -> float:
        """Heading of the forward direction about +z."""
        return 0.0 if self.participant == 0 else float(np.pi)

    def point(self, forward_m: float, left_m: float, up_m: float = 0.0) -> FloatArray:
        """A point given in this side's table frame (height above the table top)."""
        seat = np.array([self.sign * SEAT_DISTANCE_M, 0.0, TABLE_TOP_Z_M])
        out: FloatArray = seat + forward_m * self.forward + left_m * self.left + np.array([0.0, 0.0, up_m])
        return out

    @property
    def eyes(self) -> FloatArray:
        """The resting position of the head body origin (between the eyes)."""
        return np.array([self.sign * SEAT_DISTANCE_M, 0.0, EYE_HEIGHT_M])

    @property
    def shoulder(self) -> FloatArray:
        f, left, up = SHOULDER_OFFSET_M
        out: FloatArray = self.eyes + f * self.forward + left * self.left + np.array([0.0, 0.0, up])
        return out

    @property
    def puzzle_centre(self) -> FloatArray:
        return self.point(PUZZLE_FORWARD_M, 0.0, PUZZLE_HEIGHT_M)

    def lego_pieces(self) -> FloatArray:
        """Centres of the 3 x 3 LEGO pieces on top of the puzzle, (9, 3)."""
        step = 2 * PUZZLE_HALF_SIZE_M / 3
        out = [
            self.point(PUZZLE_FORWARD_M + (i - 1) * step, (j - 1) * step, PUZZLE_HEIGHT_M + LEGO_HEIGHT_M / 2)
            for i in range(3)
            for j in range(3)
        ]
        return np.array(out)

    def slot(self, kind: str, index: int) -> FloatArray:
        """Base centre of a cup place: ``start``, ``final`` or ``received``, index 0-2."""
        table = {"start": START_SLOTS, "final": FINAL_SLOTS, "received": RECEIVED_SLOTS}[kind]
        f, left = table[index]
        return self.point(f, left)

    @property
    def hand_rest(self) -> FloatArray:
        return self.point(*HAND_REST)

    @property
    def handover_point(self) -> FloatArray:
        """Where this participant, as the giver, holds the cup out (the cup's grasp height)."""
        return self.point(*HANDOVER_POINT)


SIDES = (Side(0), Side(1))


def cup_id(participant: int, fill: str) -> str:
    """Cup names: ``p1_cup_full`` is the full cup that starts on participant p1's side."""
    return f"p{participant + 1}_cup_{fill}"


CUP_IDS = tuple(cup_id(p, f) for p in (0, 1) for f in CUP_FILLS)


@dataclass(frozen=True)
class SceneState:
    """The moving parts of the scene at ``n`` instants (what the world video shows).

    ``cups_m`` (n, 6, 3) base centres in :data:`CUP_IDS` order; ``heads_p_m`` (n, 2, 3) and
    ``heads_q_xyzw`` (n, 2, 4) the head bodies (origin between the eyes, X forward, Z up);
    ``palms_m`` (n, 2, 3) the right palm centres and ``wrists_q_xyzw`` (n, 2, 4) the wrist
    orientations (X along the forearm).
    """

    cups_m: FloatArray
    heads_p_m: FloatArray
    heads_q_xyzw: FloatArray
    palms_m: FloatArray
    wrists_q_xyzw: FloatArray

    def __len__(self) -> int:
        return len(self.cups_m)

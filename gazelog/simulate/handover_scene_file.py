"""The scene file of a simulated handover study: the simulator's geometry as labelling targets.

The shapes are what a lab would measure on its own setup: the table, each seat's puzzle,
cups and final positions (``gazelog/simulate/scene.py``), and the face and palm offsets of
the head and wrist bodies. Sizes are the objects' own, so the angular tolerance of the
labeller (``tolerance_deg``) absorbs the gaze error, not the shapes.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from gazelog.annotate.scene_file import (
    ParticipantTarget,
    SceneModel,
    SeatTarget,
    Shape,
    ShapeKind,
    Surface,
    TargetRole,
)
from gazelog.simulate import scene as S
from gazelog.studyfile import BodyRole

SCENE_FILE_NAME = "scene.toml"
SEATS = ("A", "B")
#: A face seen across a table: about the size of a head.
FACE_RADIUS_M = 0.08
#: The hand around the palm centre: a hand is about 9-10 cm across and 18 cm long.
PALM_RADIUS_M = 0.05
#: The final-position area left of the puzzle covers the three final places and a margin.
FINAL_AREA_M = (0.30, 0.16)


def _r(v: npt.NDArray[np.float64]) -> tuple[float, float, float]:
    """Rounded to the micrometre, so the file reads well."""
    x, y, z = (round(float(a), 6) for a in v)
    return (x, y, z)


def handover_scene() -> SceneModel:
    people = (
        ParticipantTarget(
            "face", TargetRole.FACE, BodyRole.HEAD, Shape(ShapeKind.SPHERE, radius_m=FACE_RADIUS_M), S.FACE_OFFSET_M
        ),
        ParticipantTarget(
            "hand",
            TargetRole.HAND,
            BodyRole.RIGHT_WRIST,
            Shape(ShapeKind.SPHERE, radius_m=PALM_RADIUS_M),
            S.PALM_OFFSET_M,
        ),
    )
    cup = Shape(ShapeKind.BOX, size_m=(2 * S.CUP_RADIUS_M, 2 * S.CUP_RADIUS_M, S.CUP_HEIGHT_M))
    puzzle_h = S.PUZZLE_HEIGHT_M + S.LEGO_HEIGHT_M
    targets: list[SeatTarget] = []
    for who, seat in enumerate(SEATS):
        side = S.SIDES[who]
        for k, fill in enumerate(S.CUP_FILLS):
            centre = side.slot("start", k) + np.array([0.0, 0.0, S.CUP_HEIGHT_M / 2])
            targets.append(
                SeatTarget(S.cup_id(who, fill), TargetRole.CUP, seat, cup, _r(centre), carried=True, condition=fill)
            )
        p = side.point(S.PUZZLE_FORWARD_M, 0.0, puzzle_h / 2)
        size = (2 * S.PUZZLE_HALF_SIZE_M, 2 * S.PUZZLE_HALF_SIZE_M, puzzle_h)
        targets.append(SeatTarget(f"{seat}_puzzle", TargetRole.PUZZLE, seat, Shape(ShapeKind.BOX, size_m=size), _r(p)))
        forward = sum(f for f, _ in S.FINAL_SLOTS) / 3
        left = sum(le for _, le in S.FINAL_SLOTS) / 3
        area = Shape(ShapeKind.PLANE, size_m=FINAL_AREA_M)
        targets.append(
            SeatTarget(
                f"{seat}_final_positions", TargetRole.FINAL_POSITION, seat, area, _r(side.point(forward, left, 0.005))
            )
        )
    table = Surface("table", (0.0, 0.0, S.TABLE_TOP_Z_M), (2 * S.TABLE_HALF_DEPTH_M, 2 * S.TABLE_HALF_WIDTH_M))
    return SceneModel(SEATS, people, tuple(targets), (table,))

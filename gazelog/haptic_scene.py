"""The haptic study's scene (``gazelog-haptic-scene`` JSON, version 1): targets, robot, safety plane.

Paper 001's setup as the lab's Unity application describes it: the virtual balls a seated
user reaches for (``targets``: id and world position), their radius, the UR5's base pose and
its table, the safety plane between the user's and the robot's workspaces, the seat, and the
trajectories of the protocol. ``gazelog simulate haptic`` writes it (``scene/targets.json``);
``gazelog convert study`` checks it and stores it with every session of a haptic study
(:data:`HAPTIC_SCENE_ATTACHMENT`), so that the strategy replay finds the targets in the
dataset. Positions are in the canonical world frame (right-handed, Z up, metres).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.errors import InvalidDataError, SourceFormatError

FORMAT = "gazelog-haptic-scene"
VERSION = 1
HAPTIC_SCENE_ATTACHMENT = "gazelog-haptic/scene.json"
HAPTIC_SCENE_MEDIA_TYPE = "application/json"


@dataclass(frozen=True, eq=False)
class HapticScene:
    #: Target ids (``P1`` … ``P16``), in file order.
    target_ids: tuple[str, ...]
    #: Their centres, (n, 3) metres, world frame.
    targets_m: npt.NDArray[np.float64]
    ball_radius_m: float
    robot_base_m: tuple[float, float, float]
    robot_base_q_xyzw: tuple[float, float, float, float]
    table_height_m: float
    #: The robot table's top in world x and y: (x_min, x_max, y_min, y_max).
    table_extent_m: tuple[float, float, float, float]
    plane_point_m: tuple[float, float, float]
    #: Unit normal pointing into the robot's workspace.
    plane_normal: tuple[float, float, float]
    #: The protocol's trajectories: name -> (start id, target id, length class).
    trajectories: Mapping[str, tuple[str, str, str]]
    #: The document as read, stored unchanged as the session attachment.
    raw: bytes

    def index(self, target_id: str) -> int:
        try:
            return self.target_ids.index(target_id)
        except ValueError:
            raise InvalidDataError(
                "haptic scene", found=f"target {target_id!r}", expected=f"one of {list(self.target_ids)}"
            ) from None


class _Reader:
    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, key: str, found: Any, expected: str) -> SourceFormatError:
        return SourceFormatError(self.where, location=key, found=found, expected=expected)

    def get(self, tbl: Any, key: str, path: str) -> Any:
        if not isinstance(tbl, dict) or key not in tbl:
            raise self.fail(f"{path}{key}", "missing", "a value")
        return tbl[key]

    def number(self, tbl: Any, key: str, path: str) -> float:
        v = self.get(tbl, key, path)
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
            raise self.fail(f"{path}{key}", repr(v), "a finite number")
        return float(v)

    def vector(self, tbl: Any, key: str, path: str, n: int) -> tuple[float, ...]:
        v = self.get(tbl, key, path)
        ok = (
            isinstance(v, list)
            and len(v) == n
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        )
        if not ok or not np.all(np.isfinite(np.asarray(v, dtype=np.float64))):
            raise self.fail(f"{path}{key}", repr(v), f"{n} finite numbers")
        return tuple(float(x) for x in v)

    def text(self, tbl: Any, key: str, path: str) -> str:
        v = self.get(tbl, key, path)
        if not isinstance(v, str) or not v:
            raise self.fail(f"{path}{key}", repr(v), "a non-empty string")
        return v


def parse_haptic_scene(data: bytes, *, where: str) -> HapticScene:
    """Check and read a haptic scene document; every problem names ``where`` and the key path."""
    try:
        doc = json.loads(data)
    except (ValueError, UnicodeDecodeError) as err:
        raise SourceFormatError(where, location="file", found=f"invalid JSON ({err})", expected=FORMAT) from None
    r = _Reader(where)
    if r.get(doc, "format", "") != FORMAT:
        raise r.fail("format", repr(doc.get("format")), repr(FORMAT))
    if r.get(doc, "version", "") != VERSION:
        raise r.fail("version", repr(doc.get("version")), str(VERSION))
    targets = r.get(doc, "targets", "")
    if not isinstance(targets, list) or not targets:
        raise r.fail("targets", repr(targets)[:60], "a non-empty list of targets")
    ids = tuple(r.text(t, "id", f"targets[{i}].") for i, t in enumerate(targets))
    if len(set(ids)) != len(ids):
        raise r.fail("targets", f"ids {list(ids)}", "unique ids")
    pos = np.array([r.vector(t, "world", f"targets[{i}].", 3) for i, t in enumerate(targets)], dtype=np.float64)
    base = r.get(doc, "robot_base", "")
    ext = r.get(base, "table_extent_world_m", "robot_base.")
    extent = tuple(r.number(ext, k, "robot_base.table_extent_world_m.") for k in ("x_min", "x_max", "y_min", "y_max"))
    plane = r.get(doc, "safety_plane", "")
    normal = np.asarray(r.vector(plane, "world_normal", "safety_plane.", 3))
    if not np.isclose(np.linalg.norm(normal), 1.0, atol=1e-6):
        raise r.fail("safety_plane.world_normal", repr(normal.tolist()), "a unit vector")
    trajectories: dict[str, tuple[str, str, str]] = {}
    for i, t in enumerate(doc.get("trajectories", [])):
        start, target = r.text(t, "start", f"trajectories[{i}]."), r.text(t, "target", f"trajectories[{i}].")
        for key, name in (("start", start), ("target", target)):
            if name not in ids:
                raise r.fail(f"trajectories[{i}].{key}", repr(name), f"a target id ({', '.join(ids)})")
        trajectories[r.text(t, "name", f"trajectories[{i}].")] = (start, target, str(t.get("length", "")))
    q = r.vector(base, "world_q_xyzw", "robot_base.", 4)
    return HapticScene(
        target_ids=ids,
        targets_m=pos,
        ball_radius_m=r.number(doc, "ball_radius_m", ""),
        robot_base_m=(*r.vector(base, "world", "robot_base.", 3),),  # type: ignore[arg-type]
        robot_base_q_xyzw=(q[0], q[1], q[2], q[3]),
        table_height_m=r.number(base, "table_height_m", "robot_base."),
        table_extent_m=(extent[0], extent[1], extent[2], extent[3]),
        plane_point_m=(*r.vector(plane, "world_point", "safety_plane.", 3),),  # type: ignore[arg-type]
        plane_normal=(float(normal[0]), float(normal[1]), float(normal[2])),
        trajectories=trajectories,
        raw=bytes(data),
    )


def read_haptic_scene(path: str | Path) -> HapticScene:
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise SourceFormatError(path, location="file", found=f"unreadable ({err.strerror})", expected=FORMAT) from None
    return parse_haptic_scene(data, where=str(path))

"""The scene file (``scene.toml``): the things people look at in a study, as simple shapes.

Format: ``docs/scene-file.md``. A study file names it in ``[study] scene``; the converter
checks it and stores it in each session (:data:`SCENE_ATTACHMENT`), where the labeller finds
it. Targets are either

* **participant targets**, made once per participant of a session on one of their body
  streams (``<participant>/head``): the face, the hands;
* **seat targets**, belonging to whoever sits at a seat (the session's participants, in
  study-file order, take the seats in order): fixed in the world (a puzzle, the place where
  cups are put down), tracked by a rigid-body stream (a cup with markers), or *carried*: at
  rest until a participant's hand grasps it in a trial that names it, then moving with that
  hand until it is put down on a surface (a cup without markers).
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import tomli_w

from gazelog.atomic import write_text
from gazelog.errors import InvalidDataError, UsageError
from gazelog.studyfile import ID_PATTERN, BodyRole, KeyPathReader

FORMAT = "gazelog-scene"
VERSION = 1
SCENE_ATTACHMENT = "gazelog-scene/scene.json"
SCENE_MEDIA_TYPE = "application/json"
DEFAULT_TOLERANCE_DEG = 2.5


class TargetRole(StrEnum):
    """What a target is; the cue it gives depends on who looks (``docs/scene-file.md``)."""

    FACE = "face"
    HAND = "hand"
    CUP = "cup"
    PUZZLE = "puzzle"
    FINAL_POSITION = "final_position"


class ShapeKind(StrEnum):
    SPHERE = "sphere"
    BOX = "box"
    PLANE = "plane"


@dataclass(frozen=True)
class Shape:
    """A sphere (``radius_m``), a box (full edge lengths ``size_m``, 3 values) or a rectangle
    in its local x-y plane (``size_m``, 2 values)."""

    kind: ShapeKind
    radius_m: float = 0.0
    size_m: tuple[float, ...] = ()

    @property
    def bound_m(self) -> float:
        """Radius of the bounding sphere."""
        if self.kind is ShapeKind.SPHERE:
            return self.radius_m
        return math.hypot(*self.size_m) / 2.0


@dataclass(frozen=True)
class ParticipantTarget:
    """A target on each participant's ``body`` stream, at ``offset_m`` in the body frame."""

    name: str
    role: TargetRole
    body: BodyRole
    shape: Shape
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    tolerance_deg: float | None = None


@dataclass(frozen=True)
class SeatTarget:
    """A target belonging to the participant at ``seat``.

    Fixed: centre ``position_m`` in the world. Tracked: ``stream`` (a pose stream id) with
    ``position_m`` the centre in that body's frame. Carried: ``carried`` with ``position_m``
    its centre at rest at the start.
    """

    name: str
    role: TargetRole
    seat: str
    shape: Shape
    position_m: tuple[float, float, float]
    rotation_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    stream: str | None = None
    carried: bool = False
    tolerance_deg: float | None = None
    #: The study condition a cup stands for (``empty``, ``half``, ``full`` in paper 000), so that
    #: manipulations found from the carries alone (no trials) still know it.
    condition: str | None = None


@dataclass(frozen=True)
class Surface:
    """A horizontal rectangle objects can be put down on (centre, size along world x and y)."""

    name: str
    centre_m: tuple[float, float, float]
    size_m: tuple[float, float]


@dataclass(frozen=True)
class CarryParams:
    """How carried objects are followed (see ``docs/scene-file.md``)."""

    hand: str = "hand"
    grasp_radius_m: float = 0.09
    rest_speed_m_s: float = 0.06
    min_rest_s: float = 0.08
    support_gap_m: float = 0.03
    destination_radius_m: float = 0.06


@dataclass(frozen=True)
class SceneModel:
    seats: tuple[str, ...]
    participant_targets: tuple[ParticipantTarget, ...]
    targets: tuple[SeatTarget, ...]
    surfaces: tuple[Surface, ...] = ()
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG
    carry: CarryParams = field(default_factory=CarryParams)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "seats": list(self.seats),
            "tolerance_deg": self.tolerance_deg,
            "carry": {k: getattr(self.carry, k) for k in CarryParams.__dataclass_fields__},
        }
        out["surfaces"] = [
            {"name": s.name, "centre_m": list(s.centre_m), "size_m": list(s.size_m)} for s in self.surfaces
        ]
        out["participant_targets"] = [
            _compact(
                name=t.name,
                role=t.role.value,
                body=t.body.value,
                **_shape_dict(t.shape),
                offset_m=list(t.offset_m),
                rotation_xyzw=list(t.rotation_xyzw),
                tolerance_deg=t.tolerance_deg,
            )
            for t in self.participant_targets
        ]
        out["targets"] = [
            _compact(
                name=t.name,
                role=t.role.value,
                seat=t.seat,
                **_shape_dict(t.shape),
                position_m=list(t.position_m),
                rotation_xyzw=list(t.rotation_xyzw),
                stream=t.stream,
                carried=t.carried or None,
                tolerance_deg=t.tolerance_deg,
                condition=t.condition,
            )
            for t in self.targets
        ]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str) -> SceneModel:
        return _SceneReader(where).scene(data)

    def to_json(self) -> bytes:
        return (json.dumps(self.to_dict(), indent=2) + "\n").encode()

    @classmethod
    def from_json(cls, data: bytes, *, where: str) -> SceneModel:
        try:
            parsed = json.loads(data)
        except (ValueError, UnicodeDecodeError) as err:
            raise InvalidDataError(where, found=f"invalid JSON ({err})", expected="a scene model") from None
        return cls.from_dict(parsed, where=where)


def _compact(**items: Any) -> dict[str, Any]:
    return {k: v for k, v in items.items() if v is not None}


def _shape_dict(s: Shape) -> dict[str, Any]:
    if s.kind is ShapeKind.SPHERE:
        return {"shape": s.kind.value, "radius_m": s.radius_m}
    return {"shape": s.kind.value, "size_m": list(s.size_m)}


_SHAPE_KEYS = ("shape", "radius_m", "size_m")


class _SceneReader(KeyPathReader):
    def scene(self, data: Mapping[str, Any]) -> SceneModel:
        keys = ("format", "version", "seats", "tolerance_deg", "carry", "surfaces", "participant_targets", "targets")
        top = self.table(data, "", keys, ("format", "version", "seats"))
        if top["format"] != FORMAT:
            raise self.error("format", repr(top["format"]), repr(FORMAT))
        if self.typed(top, "", "version", int, "an integer") != VERSION:
            raise self.error(
                "version", repr(top["version"]), f"{VERSION} (the only scene-file version this gazelog reads)"
            )
        seats = tuple(self.name(s, f"seats[{i}]") for i, s in enumerate(self.array(top, "", "seats", non_empty=True)))
        self.unique(seats, "seats", "name", lambda s: s)
        tolerance = self.number(top, "", "tolerance_deg", positive=True)
        carry = self.carry(top.get("carry", {}), "carry")
        surfaces = tuple(
            self.surface(s, f"surfaces[{i}]") for i, s in enumerate(self.array(top, "", "surfaces", non_empty=False))
        )
        pts = tuple(
            self.participant_target(t, f"participant_targets[{i}]")
            for i, t in enumerate(self.array(top, "", "participant_targets", non_empty=False))
        )
        sts = tuple(
            self.seat_target(t, f"targets[{i}]", seats)
            for i, t in enumerate(self.array(top, "", "targets", non_empty=False))
        )
        if not pts and not sts:
            raise self.error("targets", "no targets", "at least one entry in participant_targets or targets")
        self.unique(pts, "participant_targets", "name", lambda t: t.name)
        self.unique(sts, "targets", "name", lambda t: t.name)
        if any(t.carried for t in sts) and carry.hand not in {t.name for t in pts}:
            raise self.error(
                "carry.hand",
                repr(carry.hand),
                f"the name of a participant target ({[t.name for t in pts]}): carried targets move with it",
            )
        return SceneModel(seats, pts, sts, surfaces, DEFAULT_TOLERANCE_DEG if tolerance is None else tolerance, carry)

    def name(self, value: Any, path: str) -> str:
        if not isinstance(value, str) or not ID_PATTERN.match(value):
            raise self.error(
                path, repr(value), "a name of letters, digits, '_', '.', '-' (1-128, starting with a letter or digit)"
            )
        return value

    def number(self, tbl: Mapping[str, Any], path: str, key: str, *, positive: bool = False) -> float | None:
        if key not in tbl:
            return None
        v = tbl[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or (positive and v <= 0):
            raise self.error(
                f"{path}.{key}" if path else key, repr(v), "a positive finite number" if positive else "a finite number"
            )
        return float(v)

    def vector(
        self, tbl: Mapping[str, Any], path: str, key: str, n: int, *, positive: bool = False
    ) -> tuple[float, ...] | None:
        if key not in tbl:
            return None
        v = tbl[key]
        ok = isinstance(v, list) and len(v) == n
        ok = ok and all(
            not isinstance(x, bool) and isinstance(x, int | float) and math.isfinite(x) and (not positive or x > 0)
            for x in v
        )
        if not ok:
            what = "positive finite numbers" if positive else "finite numbers"
            raise self.error(f"{path}.{key}", repr(v), f"an array of {n} {what}")
        return tuple(float(x) for x in v)

    def rotation(self, tbl: Mapping[str, Any], path: str) -> tuple[float, float, float, float]:
        q = self.vector(tbl, path, "rotation_xyzw", 4)
        if q is None:
            return (0.0, 0.0, 0.0, 1.0)
        norm = math.sqrt(sum(x * x for x in q))
        if abs(norm - 1.0) > 1e-6:
            raise self.error(f"{path}.rotation_xyzw", f"norm {norm:.6f}", "a unit quaternion (x, y, z, w)")
        return (q[0], q[1], q[2], q[3])

    def shape(self, tbl: Mapping[str, Any], path: str) -> Shape:
        kind = self.choice(tbl, path, "shape", ShapeKind)
        assert kind is not None  # required
        if kind is ShapeKind.SPHERE:
            if "size_m" in tbl:
                raise self.error(f"{path}.size_m", "a size", "radius_m for a sphere")
            r = self.number(tbl, path, "radius_m", positive=True)
            if r is None:
                raise self.error(f"{path}.radius_m", "nothing (missing key)", "the sphere's radius in metres")
            return Shape(kind, radius_m=r)
        if "radius_m" in tbl:
            raise self.error(f"{path}.radius_m", "a radius", f"size_m for a {kind.value}")
        n = 3 if kind is ShapeKind.BOX else 2
        size = self.vector(tbl, path, "size_m", n, positive=True)
        if size is None:
            raise self.error(
                f"{path}.size_m", "nothing (missing key)", f"the {kind.value}'s {n} edge lengths in metres"
            )
        return Shape(kind, size_m=size)

    def carry(self, value: Any, path: str) -> CarryParams:
        names = tuple(CarryParams.__dataclass_fields__)
        tbl = self.table(value, path, names, ())
        kw: dict[str, Any] = {}
        for k in names:
            if k == "hand":
                if "hand" in tbl:
                    kw["hand"] = self.name(tbl["hand"], f"{path}.hand")
            elif (v := self.number(tbl, path, k, positive=k != "destination_radius_m")) is not None:
                if v < 0:
                    raise self.error(f"{path}.{k}", repr(v), "a number >= 0")
                kw[k] = v
        return CarryParams(**kw)

    def surface(self, value: Any, path: str) -> Surface:
        tbl = self.table(value, path, ("name", "centre_m", "size_m"), ("name", "centre_m", "size_m"))
        c = self.vector(tbl, path, "centre_m", 3)
        s = self.vector(tbl, path, "size_m", 2, positive=True)
        assert c is not None
        assert s is not None
        return Surface(self.name(tbl["name"], f"{path}.name"), (c[0], c[1], c[2]), (s[0], s[1]))

    def participant_target(self, value: Any, path: str) -> ParticipantTarget:
        allowed = ("name", "role", "body", *_SHAPE_KEYS, "offset_m", "rotation_xyzw", "tolerance_deg")
        tbl = self.table(value, path, allowed, ("name", "role", "body", "shape"))
        role = self.choice(tbl, path, "role", TargetRole)
        body = self.choice(tbl, path, "body", BodyRole)
        assert role is not None
        assert body is not None
        if body in (BodyRole.OBJECT, BodyRole.ROBOT_BASE):
            raise self.error(f"{path}.body", repr(body.value), "a body part: head, right_wrist, left_wrist or hand")
        off = self.vector(tbl, path, "offset_m", 3) or (0.0, 0.0, 0.0)
        return ParticipantTarget(
            self.name(tbl["name"], f"{path}.name"),
            role,
            body,
            self.shape(tbl, path),
            (off[0], off[1], off[2]),
            self.rotation(tbl, path),
            self.number(tbl, path, "tolerance_deg", positive=True),
        )

    def seat_target(self, value: Any, path: str, seats: Sequence[str]) -> SeatTarget:
        allowed = (
            "name",
            "role",
            "seat",
            *_SHAPE_KEYS,
            "position_m",
            "rotation_xyzw",
            "stream",
            "carried",
            "tolerance_deg",
            "condition",
        )
        tbl = self.table(value, path, allowed, ("name", "role", "seat", "shape", "position_m"))
        role = self.choice(tbl, path, "role", TargetRole)
        assert role is not None
        if role in (TargetRole.FACE, TargetRole.HAND):
            raise self.error(
                f"{path}.role",
                repr(role.value),
                "cup, puzzle or final_position (faces and hands are participant_targets)",
            )
        seat = self.req_text(tbl, path, "seat")
        if seat not in seats:
            raise self.error(f"{path}.seat", repr(seat), f"one of the seats {list(seats)}")
        pos = self.vector(tbl, path, "position_m", 3)
        assert pos is not None
        carried = self.typed(tbl, path, "carried", bool, "a boolean") or False
        stream = self.text(tbl, path, "stream")
        if carried and stream is not None:
            raise self.error(
                f"{path}.carried", "true together with a stream", "either a tracked stream or carried, not both"
            )
        return SeatTarget(
            self.name(tbl["name"], f"{path}.name"),
            role,
            seat,
            self.shape(tbl, path),
            (pos[0], pos[1], pos[2]),
            self.rotation(tbl, path),
            stream,
            carried,
            self.number(tbl, path, "tolerance_deg", positive=True),
            self.text(tbl, path, "condition"),
        )


def read_scene_file(path: Path) -> SceneModel:
    """Read and check a scene file; every problem names the file and the key path."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise InvalidDataError(str(path), found="no such file", expected="a scene file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise InvalidDataError(str(path), found=f"invalid TOML ({err})", expected="a TOML scene file") from None
    return SceneModel.from_dict(data, where=str(path))


_HEADER = "# gazelog scene file: what the participants look at. Format: docs/scene-file.md\n"


_MULTILINE_ARRAY = re.compile(r"\[\n((?:[ ]+(?:-?[0-9][0-9.e+-]*|\"[^\"\n]*\"),\n)+)\]")


def _inline_arrays(text: str) -> str:
    """Short arrays of numbers or strings on one line (``size_m = [0.08, 0.08, 0.1]``), as people write them."""
    return _MULTILINE_ARRAY.sub(
        lambda m: "[" + ", ".join(v.strip().rstrip(",") for v in m.group(1).splitlines()) + "]", text
    )


def write_scene_file(path: Path, scene: SceneModel, *, overwrite: bool = False) -> None:
    """Write ``scene`` as TOML (checked to read back first), through a temporary file."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise UsageError("file exists (pass overwrite=True to replace it)", path=path)
    data = scene.to_dict()
    SceneModel.from_dict(data, where=str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, _HEADER + _inline_arrays(tomli_w.dumps(data)))

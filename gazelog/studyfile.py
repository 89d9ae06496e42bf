"""The study file ``RAW/study.toml``: what raw recordings a study has and whose they are.

It lists the sessions, the participants, which source file belongs to whom and runs on which
clock, the rigid bodies in the motion-capture files and their roles, the time zone of every local
time in the sources, and the trials. The simulator writes it next to the files it generates, a
lab writes the same file by hand for its own data, and ``gazelog convert study STUDY.toml`` reads
it. The format is documented for labs in ``docs/study-file.md``.

Reading validates everything up front, so a typo fails at once and points at its key instead of
surfacing in the middle of a conversion: every problem is an :class:`InvalidDataError` whose
``where`` is ``<file>: <key path>`` (``study.toml: sessions[2].sources[0].participant``), with
what was found and what was expected. Unknown keys are errors too.
"""

from __future__ import annotations

import datetime as dt
import math
import re
import tomllib
import zoneinfo
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path, PurePosixPath
from typing import Any, TypeVar

import tomli_w

from gazelog.atomic import write_text
from gazelog.errors import InvalidDataError, NotFoundError, UsageError

__all__ = [
    "CUP_CONDITIONS",
    "FORMAT",
    "STUDY_FILE_NAME",
    "VERSION",
    "Action",
    "BodyRole",
    "GeneratorInfo",
    "Handedness",
    "MetadataValue",
    "Participant",
    "RigidBody",
    "Session",
    "Source",
    "SourceKind",
    "StudyFile",
    "StudyInfo",
    "StudyKind",
    "Trial",
    "read_study_file",
    "resolve_study_path",
    "write_study_file",
]

FORMAT = "gazelog-study"
VERSION = 1
STUDY_FILE_NAME = "study.toml"

#: Study, session and participant ids: the dataset's session-id rule, so they carry over as they are.
ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")
#: Clock ids: lower-case path-like names such as ``p1/pupil`` or ``motive`` (the dataset's stream-id rule).
CLOCK_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_.-]*(/[a-z0-9][a-z0-9_.-]*)*$")
CLOCK_MAX = 200

#: Session metadata values: TOML scalars that the dataset manifest can hold (no dates, arrays or tables).
MetadataValue = str | int | float | bool


class StudyKind(StrEnum):
    """Which analyses apply: the handover study (paper 000), the haptic study (paper 001), or neither."""

    HANDOVER = "handover"
    HAPTIC = "haptic"
    OTHER = "other"


class SourceKind(StrEnum):
    """The device file formats the converters read."""

    PUPIL = "pupil"  # a Pupil Capture recording folder
    PUPIL_EXPORT = "pupil_export"  # a Pupil Player export folder (exports/NNN) of a recording
    MOTIVE = "motive"  # an OptiTrack Motive CSV export
    VR = "vr"  # a VR headset's per-frame log
    ROSBAG = "rosbag"  # a ROS 1 .bag file or ROS 2 bag folder


class BodyRole(StrEnum):
    """What a tracked rigid body is."""

    HEAD = "head"
    RIGHT_WRIST = "right_wrist"
    LEFT_WRIST = "left_wrist"
    HAND = "hand"
    OBJECT = "object"
    ROBOT_BASE = "robot_base"


class Action(StrEnum):
    """What a participant does in a trial."""

    PICK_AND_PLACE = "pick_and_place"
    HANDOVER = "handover"
    RECEPTION = "reception"
    REACH = "reach"


class Handedness(StrEnum):
    RIGHT = "right"
    LEFT = "left"


#: Sources that are one participant's device and must name that participant.
PERSONAL_SOURCES = frozenset({SourceKind.PUPIL, SourceKind.PUPIL_EXPORT, SourceKind.VR})
#: Sources that may list rigid bodies.
BODY_SOURCES = frozenset({SourceKind.MOTIVE, SourceKind.VR, SourceKind.ROSBAG})
#: Roles that are a part of someone's body and so need a participant.
BODY_PART_ROLES = frozenset({BodyRole.HEAD, BodyRole.RIGHT_WRIST, BodyRole.LEFT_WRIST, BodyRole.HAND})
#: Actions done together with a partner.
PARTNER_ACTIONS = frozenset({Action.HANDOVER, Action.RECEPTION})
#: Actions with a cup, whose condition is its fill level.
CUP_ACTIONS = frozenset({Action.PICK_AND_PLACE, Action.HANDOVER, Action.RECEPTION})
CUP_CONDITIONS = ("empty", "half", "full")
#: What a source's path must be on disk (None: a file or a folder).
_SOURCE_IS_DIR: Mapping[SourceKind, bool | None] = {
    SourceKind.PUPIL: True,
    SourceKind.PUPIL_EXPORT: True,
    SourceKind.MOTIVE: False,
    SourceKind.VR: False,
    SourceKind.ROSBAG: None,
}


# --- the model -----------------------------------------------------------------------------------
#
# The dataclasses normalise what they are given (lists to tuples, strings to enums), so one built
# by hand compares equal to the same study read from a file.

E = TypeVar("E", bound=StrEnum)
T = TypeVar("T")


def _enum(enum: type[E], value: object, where: str) -> E:
    if isinstance(value, enum):
        return value
    if isinstance(value, str) and value in enum._value2member_map_:
        return enum(value)
    raise InvalidDataError(where, found=repr(value), expected=f"one of {' | '.join(e.value for e in enum)}")


def _set(obj: object, name: str, value: object) -> None:
    # Frozen dataclasses only allow field replacement through object.__setattr__.
    object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class GeneratorInfo:
    """The program that wrote the files, when they were simulated (``[study.generator]``)."""

    name: str
    version: str
    seed: int | None = None
    scale: str | None = None


@dataclass(frozen=True)
class StudyInfo:
    """The ``[study]`` table."""

    id: str
    kind: StudyKind
    name: str
    #: IANA zone of every local time written in the sources (Motive's ``Capture Start Time``).
    time_zone: str
    description: str | None = None
    paper: str | None = None
    #: Relative path of the scene file (haptic study: the target positions).
    scene: str | None = None
    #: Relative path of the simulator's ground-truth folder.
    truth: str | None = None
    generator: GeneratorInfo | None = None

    def __post_init__(self) -> None:
        _set(self, "kind", _enum(StudyKind, self.kind, "StudyInfo.kind"))

    @property
    def zone(self) -> zoneinfo.ZoneInfo:
        return zoneinfo.ZoneInfo(self.time_zone)


@dataclass(frozen=True)
class Participant:
    id: str
    handedness: Handedness | None = None
    group: str | None = None

    def __post_init__(self) -> None:
        if self.handedness is not None:
            _set(self, "handedness", _enum(Handedness, self.handedness, "Participant.handedness"))


@dataclass(frozen=True)
class RigidBody:
    """A rigid body as the source file names it, and what it is."""

    name: str
    role: BodyRole
    #: Whose body part it is; None for objects and robots.
    participant: str | None = None

    def __post_init__(self) -> None:
        _set(self, "role", _enum(BodyRole, self.role, "RigidBody.role"))


def resolve_study_path(root: Path, rel: str) -> Path:
    """``rel`` (a POSIX path relative to the study file's folder ``root``) as a local path."""
    return Path(root).joinpath(*PurePosixPath(rel).parts)


@dataclass(frozen=True)
class Source:
    """One raw recording: a device file or folder, whose it is and which clock its timestamps are on."""

    kind: SourceKind
    #: Relative to the study file's folder, with ``/`` separators.
    path: str
    clock: str
    participant: str | None = None
    rigid_bodies: tuple[RigidBody, ...] = ()
    #: Pupil sources: the world camera's position in the participant's head rigid body (metres),
    #: as the lab measured it. Its rotation is fitted from the signals; its position cannot be.
    camera_offset_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        _set(self, "kind", _enum(SourceKind, self.kind, "Source.kind"))
        _set(self, "rigid_bodies", tuple(self.rigid_bodies))

    def resolved(self, root: Path) -> Path:
        """The source's location, for a study file in the folder ``root``."""
        return resolve_study_path(root, self.path)


@dataclass(frozen=True)
class Trial:
    index: int
    action: Action
    #: Who acts.
    participant: str
    #: The other participant of a handover or reception.
    partner: str | None = None
    #: Cup actions: the cup's fill level (``empty``/``half``/``full``); otherwise free (haptic: long/medium/short).
    condition: str | None = None
    object: str | None = None
    start_target: str | None = None
    target: str | None = None
    #: Annotation labels that mark the trial's start and stop in the recording.
    start_label: str | None = None
    stop_label: str | None = None

    def __post_init__(self) -> None:
        _set(self, "action", _enum(Action, self.action, "Trial.action"))


@dataclass(frozen=True)
class Session:
    id: str
    participants: tuple[str, ...]
    sources: tuple[Source, ...]
    trials: tuple[Trial, ...] = ()
    metadata: Mapping[str, MetadataValue] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("participants", "sources", "trials"):
            _set(self, name, tuple(getattr(self, name)))
        _set(self, "metadata", dict(self.metadata))

    def sources_of(self, kind: SourceKind) -> tuple[Source, ...]:
        return tuple(s for s in self.sources if s.kind == kind)


@dataclass(frozen=True)
class StudyFile:
    """A whole study file. Build it directly, or with :func:`read_study_file` / :meth:`from_dict`."""

    study: StudyInfo
    participants: tuple[Participant, ...]
    sessions: tuple[Session, ...]

    def __post_init__(self) -> None:
        _set(self, "participants", tuple(self.participants))
        _set(self, "sessions", tuple(self.sessions))

    def session(self, session_id: str) -> Session:
        for s in self.sessions:
            if s.id == session_id:
                return s
        raise NotFoundError("session", session_id, available=[s.id for s in self.sessions])

    def participant(self, participant_id: str) -> Participant:
        for p in self.participants:
            if p.id == participant_id:
                return p
        raise NotFoundError("participant", participant_id, available=[p.id for p in self.participants])

    def to_dict(self) -> dict[str, Any]:
        """The TOML document as plain data (keys in the documented order, absent values left out)."""
        s = self.study
        study = _compact(
            id=s.id,
            kind=s.kind.value,
            name=s.name,
            description=s.description,
            paper=s.paper,
            time_zone=s.time_zone,
            scene=s.scene,
            truth=s.truth,
            generator=None
            if s.generator is None
            else _compact(
                name=s.generator.name, version=s.generator.version, seed=s.generator.seed, scale=s.generator.scale
            ),
        )
        return {
            "format": FORMAT,
            "version": VERSION,
            "study": study,
            "participants": [
                _compact(id=p.id, handedness=None if p.handedness is None else p.handedness.value, group=p.group)
                for p in self.participants
            ],
            "sessions": [_session_dict(x) for x in self.sessions],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = STUDY_FILE_NAME) -> StudyFile:
        """Validate a parsed study file; ``where`` names the file in error messages."""
        return _Reader(where).study_file(data)


def _compact(**items: Any) -> dict[str, Any]:
    return {k: v for k, v in items.items() if v is not None}


def _session_dict(x: Session) -> dict[str, Any]:
    out: dict[str, Any] = {"id": x.id, "participants": list(x.participants)}
    if x.metadata:
        out["metadata"] = dict(x.metadata)
    out["sources"] = [
        _compact(
            kind=src.kind.value,
            path=src.path,
            participant=src.participant,
            clock=src.clock,
            rigid_bodies=[_compact(name=b.name, participant=b.participant, role=b.role.value) for b in src.rigid_bodies]
            or None,
            camera_offset_m=None if src.camera_offset_m is None else list(src.camera_offset_m),
        )
        for src in x.sources
    ]
    if x.trials:
        out["trials"] = [
            _compact(
                index=t.index,
                action=t.action.value,
                participant=t.participant,
                partner=t.partner,
                condition=t.condition,
                object=t.object,
                start_target=t.start_target,
                target=t.target,
                start_label=t.start_label,
                stop_label=t.stop_label,
            )
            for t in x.trials
        ]
    return out


# --- validation ----------------------------------------------------------------------------------


def _toml_type(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    for typ, name in (
        (str, "string"),
        (int, "integer"),
        (float, "float"),
        (dict, "table"),
        (list, "array"),
        (dt.datetime, "datetime"),
        (dt.date, "date"),
        (dt.time, "time"),
    ):
        if isinstance(value, typ):
            return name
    return type(value).__name__


def _shown(value: Any) -> str:
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return f"{text} ({_toml_type(value)})"


def _key(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


class _Reader:
    """Checks one parsed study file, naming each problem by its key path."""

    def __init__(self, where: str) -> None:
        self.where = where

    def error(self, path: str, found: Any, expected: str) -> InvalidDataError:
        return InvalidDataError(f"{self.where}: {path}" if path else self.where, found=found, expected=expected)

    # -- generic accessors --

    def table(self, value: Any, path: str, allowed: Sequence[str], required: Iterable[str]) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.error(path, _shown(value), "a table")
        for key in value:
            if key not in allowed:
                raise self.error(_key(path, str(key)), f"unknown key {key!r}", f"one of {', '.join(allowed)}")
        for key in required:
            if key not in value:
                raise self.error(_key(path, key), "nothing (missing key)", "a value: this key is required")
        return value

    def typed(self, tbl: Mapping[str, Any], path: str, key: str, typ: type[T], name: str) -> T | None:
        if key not in tbl:
            return None
        value = tbl[key]
        if not isinstance(value, typ) or (typ is int and isinstance(value, bool)):
            raise self.error(_key(path, key), _shown(value), name)
        return value

    def text(self, tbl: Mapping[str, Any], path: str, key: str, pattern: re.Pattern[str] | None = None) -> str | None:
        value = self.typed(tbl, path, key, str, "a string")
        if value is None:
            return None
        if not value.strip():
            raise self.error(_key(path, key), repr(value), "a non-empty string")
        if pattern is not None and not pattern.match(value):
            raise self.error(_key(path, key), repr(value), f"a string matching {pattern.pattern}")
        return value

    def req_text(self, tbl: Mapping[str, Any], path: str, key: str, pattern: re.Pattern[str] | None = None) -> str:
        value = self.text(tbl, path, key, pattern)
        assert value is not None  # required keys were checked by table()
        return value

    def choice(self, tbl: Mapping[str, Any], path: str, key: str, enum: type[E]) -> E | None:
        value = self.typed(tbl, path, key, str, f"one of {' | '.join(e.value for e in enum)}")
        if value is None:
            return None
        try:
            return enum(value)
        except ValueError:
            raise self.error(_key(path, key), repr(value), f"one of {' | '.join(e.value for e in enum)}") from None

    def rel_path(self, tbl: Mapping[str, Any], path: str, key: str) -> str | None:
        value = self.text(tbl, path, key)
        if value is None:
            return None
        p = PurePosixPath(value)
        if "\\" in value or re.match(r"^[A-Za-z]:", value):
            raise self.error(_key(path, key), repr(value), "a relative path with '/' separators")
        if p.is_absolute():
            raise self.error(_key(path, key), repr(value), "a path relative to the study file's folder, not absolute")
        if ".." in p.parts:
            raise self.error(_key(path, key), repr(value), "a path inside the study file's folder (no '..')")
        return value

    def array(self, tbl: Mapping[str, Any], path: str, key: str, *, non_empty: bool) -> list[Any]:
        value = self.typed(tbl, path, key, list, "an array")
        if value is None:
            return []
        if non_empty and not value:
            raise self.error(_key(path, key), "an empty array", "at least one entry")
        return value

    def unique(self, items: Sequence[T], path: str, key: str, get: Callable[[T], object]) -> None:
        """``get(item)`` (the item's ``key``) must differ between the items of the array at ``path``."""
        seen: set[object] = set()
        for i, item in enumerate(items):
            value = get(item)
            if value in seen:
                raise self.error(f"{path}[{i}].{key}", f"{value!r} a second time", f"a {key} not used before in {path}")
            seen.add(value)

    # -- the document --

    def study_file(self, data: Mapping[str, Any]) -> StudyFile:
        top = self.table(data, "", ("format", "version", "study", "participants", "sessions"), ())
        for key in ("format", "version", "study", "participants", "sessions"):
            if key not in top:
                raise self.error(key, "nothing (missing key)", "a value: this key is required")
        if top["format"] != FORMAT:
            raise self.error("format", _shown(top["format"]), repr(FORMAT))
        version = self.typed(top, "", "version", int, "an integer")
        if version != VERSION:
            raise self.error("version", version, f"{VERSION} (the only study-file version this gazelog reads)")
        study = self.study(top["study"], "study")
        parts_raw = self.array(top, "", "participants", non_empty=True)
        participants = tuple(self.participant(p, f"participants[{i}]") for i, p in enumerate(parts_raw))
        self.unique(participants, "participants", "id", lambda p: p.id)
        known = {p.id for p in participants}
        sessions_raw = self.array(top, "", "sessions", non_empty=True)
        sessions = tuple(self.session(s, f"sessions[{i}]", known) for i, s in enumerate(sessions_raw))
        self.unique(sessions, "sessions", "id", lambda s: s.id)
        return StudyFile(study=study, participants=participants, sessions=sessions)

    def study(self, value: Any, path: str) -> StudyInfo:
        allowed = ("id", "kind", "name", "description", "paper", "time_zone", "scene", "truth", "generator")
        tbl = self.table(value, path, allowed, ("id", "kind", "name", "time_zone"))
        zone = self.req_text(tbl, path, "time_zone")
        try:
            if zone != zone.strip() or zone.lower() == "localtime":
                raise ValueError(zone)
            zoneinfo.ZoneInfo(zone)
        except (zoneinfo.ZoneInfoNotFoundError, ValueError):
            raise self.error(_key(path, "time_zone"), repr(zone), "an IANA time zone such as 'Europe/Lisbon'") from None
        generator = None
        if "generator" in tbl:
            gpath = _key(path, "generator")
            g = self.table(tbl["generator"], gpath, ("name", "version", "seed", "scale"), ("name", "version"))
            generator = GeneratorInfo(
                name=self.req_text(g, gpath, "name"),
                version=self.req_text(g, gpath, "version"),
                seed=self.typed(g, gpath, "seed", int, "an integer"),
                scale=self.text(g, gpath, "scale"),
            )
        kind = self.choice(tbl, path, "kind", StudyKind)
        assert kind is not None
        return StudyInfo(
            id=self.req_text(tbl, path, "id", ID_PATTERN),
            kind=kind,
            name=self.req_text(tbl, path, "name"),
            time_zone=zone,
            description=self.text(tbl, path, "description"),
            paper=self.text(tbl, path, "paper"),
            scene=self.rel_path(tbl, path, "scene"),
            truth=self.rel_path(tbl, path, "truth"),
            generator=generator,
        )

    def participant(self, value: Any, path: str) -> Participant:
        tbl = self.table(value, path, ("id", "handedness", "group"), ("id",))
        return Participant(
            id=self.req_text(tbl, path, "id", ID_PATTERN),
            handedness=self.choice(tbl, path, "handedness", Handedness),
            group=self.text(tbl, path, "group"),
        )

    def member(self, tbl: Mapping[str, Any], path: str, key: str, members: Sequence[str]) -> str | None:
        """A participant id that must be one of the session's participants."""
        value = self.text(tbl, path, key)
        if value is not None and value not in members:
            raise self.error(_key(path, key), repr(value), f"one of the session's participants {list(members)}")
        return value

    def session(self, value: Any, path: str, known: set[str]) -> Session:
        tbl = self.table(
            value, path, ("id", "participants", "metadata", "sources", "trials"), ("id", "participants", "sources")
        )
        session_id = self.req_text(tbl, path, "id", ID_PATTERN)
        members: list[str] = []
        for i, p in enumerate(self.array(tbl, path, "participants", non_empty=True)):
            ppath = f"{_key(path, 'participants')}[{i}]"
            if not isinstance(p, str):
                raise self.error(ppath, _shown(p), "a participant id (string)")
            if p not in known:
                raise self.error(ppath, repr(p), f"a participant declared in [[participants]] {sorted(known)}")
            if p in members:
                raise self.error(ppath, f"a second {p!r}", "each participant listed once")
            members.append(p)
        metadata: dict[str, MetadataValue] = {}
        if "metadata" in tbl:
            mpath = _key(path, "metadata")
            raw = tbl["metadata"]
            if not isinstance(raw, Mapping):
                raise self.error(mpath, _shown(raw), "a table")
            for k, v in raw.items():
                # The dataset manifest holds JSON scalars only: no dates, arrays, tables, NaN or infinity.
                if not isinstance(v, str | int | float | bool) or (isinstance(v, float) and not math.isfinite(v)):
                    raise self.error(
                        _key(mpath, str(k)), _shown(v), "a string, integer, finite float or boolean (dates in quotes)"
                    )
                metadata[str(k)] = v
        sources_raw = self.array(tbl, path, "sources", non_empty=True)
        sources = tuple(self.source(s, f"{_key(path, 'sources')}[{i}]", members) for i, s in enumerate(sources_raw))
        self.check_clocks(sources, _key(path, "sources"))
        trials_raw = self.array(tbl, path, "trials", non_empty=False)
        trials = tuple(self.trial(t, f"{_key(path, 'trials')}[{i}]", members) for i, t in enumerate(trials_raw))
        self.unique(trials, _key(path, "trials"), "index", lambda t: t.index)
        return Session(session_id, tuple(members), sources, trials, metadata)

    def source(self, value: Any, path: str, members: Sequence[str]) -> Source:
        tbl = self.table(
            value,
            path,
            ("kind", "path", "participant", "clock", "rigid_bodies", "camera_offset_m"),
            ("kind", "path", "clock"),
        )
        kind = self.choice(tbl, path, "kind", SourceKind)
        assert kind is not None
        rel = self.rel_path(tbl, path, "path")
        assert rel is not None
        clock = self.req_text(tbl, path, "clock", CLOCK_PATTERN)
        if len(clock) > CLOCK_MAX:
            raise self.error(_key(path, "clock"), f"{len(clock)} characters", f"at most {CLOCK_MAX}")
        participant = self.member(tbl, path, "participant", members)
        if participant is None and kind in PERSONAL_SOURCES:
            raise self.error(
                _key(path, "participant"), "nothing (missing key)", f"the participant whose {kind.value} source this is"
            )
        bodies: tuple[RigidBody, ...] = ()
        if "rigid_bodies" in tbl:
            if kind not in BODY_SOURCES:
                raise self.error(
                    _key(path, "rigid_bodies"),
                    f"rigid bodies on a {kind.value} source",
                    f"rigid_bodies only on {', '.join(sorted(k.value for k in BODY_SOURCES))} sources",
                )
            bpath = _key(path, "rigid_bodies")
            raw = self.array(tbl, path, "rigid_bodies", non_empty=True)
            bodies = tuple(self.rigid_body(b, f"{bpath}[{i}]", members) for i, b in enumerate(raw))
            self.unique(bodies, bpath, "name", lambda b: b.name)
            worn: set[tuple[str | None, BodyRole]] = set()
            for i, b in enumerate(bodies):
                if b.role not in BODY_PART_ROLES:
                    continue
                if (b.participant, b.role) in worn:
                    raise self.error(
                        f"{bpath}[{i}].role",
                        f"a second {b.role.value} of {b.participant!r}",
                        "one rigid body per body part and participant",
                    )
                worn.add((b.participant, b.role))
        offset = self.camera_offset(tbl, path, kind)
        return Source(kind, rel, clock, participant, bodies, offset)

    def camera_offset(self, tbl: Mapping[str, Any], path: str, kind: SourceKind) -> tuple[float, float, float] | None:
        if "camera_offset_m" not in tbl:
            return None
        where = _key(path, "camera_offset_m")
        if kind is not SourceKind.PUPIL:
            raise self.error(
                where, f"a camera offset on a {kind.value} source", "camera_offset_m only on pupil sources"
            )
        raw = tbl["camera_offset_m"]
        ok = isinstance(raw, list) and len(raw) == 3
        ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) and abs(v) <= 1.0 for v in raw)
        if not ok:
            raise self.error(
                where, _shown(raw), "3 numbers in metres (x, y, z in the head rigid body), each within ±1 m"
            )
        return (float(raw[0]), float(raw[1]), float(raw[2]))

    def rigid_body(self, value: Any, path: str, members: Sequence[str]) -> RigidBody:
        tbl = self.table(value, path, ("name", "participant", "role"), ("name", "role"))
        role = self.choice(tbl, path, "role", BodyRole)
        assert role is not None
        participant = self.member(tbl, path, "participant", members)
        if participant is None and role in BODY_PART_ROLES:
            raise self.error(
                _key(path, "participant"), "nothing (missing key)", f"the participant whose {role.value} this is"
            )
        return RigidBody(name=self.req_text(tbl, path, "name"), role=role, participant=participant)

    def check_clocks(self, sources: Sequence[Source], path: str) -> None:
        """One clock per device; only a recording's Player exports share its clock."""
        for i, src in enumerate(sources):
            others = [o for o in sources[:i] if o.clock == src.clock]
            if not others:
                continue
            group = [*others, src]
            shared_ok = all(o.kind in (SourceKind.PUPIL, SourceKind.PUPIL_EXPORT) for o in group) and (
                sum(o.kind == SourceKind.PUPIL for o in group) <= 1 and len({o.participant for o in group}) == 1
            )
            if not shared_ok:
                raise self.error(
                    f"{path}[{i}].clock",
                    f"{src.clock!r} again (already the clock of a {others[0].kind.value} source)",
                    "a clock of its own (only a pupil_export shares the clock of its participant's pupil recording)",
                )

    def trial(self, value: Any, path: str, members: Sequence[str]) -> Trial:
        allowed = (
            "index",
            "action",
            "participant",
            "partner",
            "condition",
            "object",
            "start_target",
            "target",
            "start_label",
            "stop_label",
        )
        tbl = self.table(value, path, allowed, ("index", "action", "participant"))
        index = self.typed(tbl, path, "index", int, "an integer >= 1")
        assert index is not None
        if index < 1:
            raise self.error(_key(path, "index"), index, "an integer >= 1")
        action = self.choice(tbl, path, "action", Action)
        assert action is not None
        participant = self.member(tbl, path, "participant", members)
        assert participant is not None
        partner = self.member(tbl, path, "partner", members)
        if action in PARTNER_ACTIONS and partner is None:
            raise self.error(
                _key(path, "partner"), "nothing (missing key)", f"the other participant of the {action.value}"
            )
        if action not in PARTNER_ACTIONS and partner is not None:
            raise self.error(
                _key(path, "partner"), repr(partner), f"no partner for {action.value} (only handover, reception)"
            )
        if partner is not None and partner == participant:
            raise self.error(_key(path, "partner"), repr(partner), "a participant other than the one who acts")
        condition = self.text(tbl, path, "condition")
        if condition is not None and action in CUP_ACTIONS and condition not in CUP_CONDITIONS:
            raise self.error(
                _key(path, "condition"), repr(condition), f"one of {' | '.join(CUP_CONDITIONS)} (the cup's fill)"
            )
        return Trial(
            index=index,
            action=action,
            participant=participant,
            partner=partner,
            condition=condition,
            object=self.text(tbl, path, "object"),
            start_target=self.text(tbl, path, "start_target"),
            target=self.text(tbl, path, "target"),
            start_label=self.text(tbl, path, "start_label"),
            stop_label=self.text(tbl, path, "stop_label"),
        )

    # -- files on disk --

    def check_files(self, study: StudyFile, root: Path) -> None:
        def need(rel: str, path: str, is_dir: bool | None) -> None:
            target = resolve_study_path(root, rel)
            what = {True: "folder", False: "file", None: "file or folder"}[is_dir]
            ok = target.exists() if is_dir is None else (target.is_dir() if is_dir else target.is_file())
            if not ok:
                found = f"{rel!r} ({'not a ' + what if target.exists() else 'nothing'} at {target})"
                raise self.error(path, found, f"an existing {what}")

        if study.study.scene is not None:
            need(study.study.scene, "study.scene", False)
        if study.study.truth is not None:
            need(study.study.truth, "study.truth", None)
        for i, s in enumerate(study.sessions):
            for j, src in enumerate(s.sources):
                need(src.path, f"sessions[{i}].sources[{j}].path", _SOURCE_IS_DIR[src.kind])


# --- files -----------------------------------------------------------------------------------------


#: The key-path checks, for the other TOML files of a study (the scene file).
KeyPathReader = _Reader


def read_study_file(path: Path, *, check_files: bool = True) -> StudyFile:
    """Read and validate a study file; with ``check_files`` every path it names must exist.

    Paths are relative to the file's folder. Every problem raises :class:`InvalidDataError`
    naming the file and the key (``study.toml: sessions[0].sources[1].clock``).
    """
    path = Path(path)
    where = str(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise InvalidDataError(where, found="no such file", expected="a study file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise InvalidDataError(where, found=f"invalid TOML ({err})", expected="a TOML study file") from None
    study = StudyFile.from_dict(data, where=where)
    if check_files:
        _Reader(where).check_files(study, path.parent)
    return study


_HEADER = "# gazelog study file: the raw recordings of one study. Format: docs/study-file.md\n"


def write_study_file(path: Path, study: StudyFile, *, overwrite: bool = False) -> None:
    """Write ``study`` as TOML, after checking it reads back as it is (paths are not checked).

    The file is written next to ``path`` and renamed into place; an existing file is replaced
    only with ``overwrite`` (else :class:`UsageError`).
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise UsageError("file exists (pass overwrite=True to replace it)", path=path)
    data = study.to_dict()
    # The written file must read back equal: the same rules as reading, before anything is written.
    StudyFile.from_dict(data, where=str(path))
    text = _HEADER + tomli_w.dumps(data)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, text)

"""Which streams a Motive CSV export gives, and which of its columns each one reads.

From the parsed header (:mod:`gazelog.converters.motive_header`): one pose stream per rigid body
and per bone (not bones in local coordinates), named ``participant/role`` for the rigid bodies
mapped in ``rigid_bodies`` and ``motive/<name>`` otherwise; one point stream per rigid-body
marker and per marker, given to the participant of the body they belong to. Blocks missing a
position or rotation column are reported; other asset types are listed as ignored.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from gazelog.converters.motive_header import Block, MotiveHeader
from gazelog.converters.source import Problems
from gazelog.errors import UsageError
from gazelog.formats.kinds import StreamKind

POSE_TYPES = ("Rigid Body", "Bone")
RB_MARKER_TYPES = ("Rigid Body Marker", "Bone Marker")
MARKER_TYPES = ("Marker",)
POSE_QUALITY = ("Mean Marker Error", "Error Per Marker")
_SLUG = re.compile(r"[^a-z0-9_.-]")


@dataclass(frozen=True)
class StreamSpec:
    """One output stream: its block, id and the source columns it reads."""

    block: Block
    kind: StreamKind
    stream_id: str
    participant: str | None
    position: tuple[int, ...]
    rotation: tuple[int, ...] = ()
    quality: int | None = None

    @property
    def columns(self) -> tuple[int, ...]:
        extra = () if self.quality is None else (self.quality,)
        return (*self.rotation, *self.position, *extra)


def _slug(name: str) -> str:
    return _SLUG.sub("_", name.lower()) or "unnamed"


def _unique(stream_id: str, used: set[str]) -> str:
    out, k = stream_id, 2
    while out in used:
        out, k = f"{stream_id}_{k}", k + 1
    used.add(out)
    return out


def _xyz(header: MotiveHeader, block: Block, kind: str, axes: str, *, problems: Problems) -> tuple[int, ...]:
    cols = [block.find((kind,), a) for a in axes]
    found = [c.index for c in cols if c is not None]
    if len(found) != len(axes):
        problems.bad(
            f"line {header.axis_line}",
            found=f"{block.type} {block.name!r} without all of its {kind} {', '.join(axes)} columns",
            expected=f"{kind} {'/'.join(axes)} columns for every {block.type}",
        )
        return ()
    return tuple(found)


def plan_streams(
    header: MotiveHeader,
    rigid_bodies: Mapping[str, tuple[str | None, str]],
    *,
    markers: bool,
    problems: Problems,
    warnings: list[str],
) -> tuple[list[StreamSpec], list[str]]:
    """The streams to build, in file order (poses, then rigid-body markers, then markers)."""
    used: set[str] = set()
    seen_roles: dict[tuple[str | None, str], str] = {}
    for name, (participant, role) in rigid_bodies.items():
        if (participant, role) in seen_roles:
            raise UsageError(f"rigid bodies {seen_roles[participant, role]!r} and {name!r} both map to {role!r}")
        seen_roles[participant, role] = name
    owner: dict[str, str | None] = {}  # asset id or name → participant, for the markers of a body
    specs: dict[StreamKind, list[StreamSpec]] = {StreamKind.POSE: [], StreamKind.POINT: []}
    rb_markers: list[StreamSpec] = []
    ignored: list[str] = []
    local = header.coordinate_space.casefold() == "local"
    rot_axes = "XYZW" if header.is_quaternion else header.rotation_type
    for b in header.blocks:
        if b.type in POSE_TYPES:
            if b.type == "Bone" and local:
                ignored.append(f"{b.type}: {b.name}")
                continue
            rot = _xyz(header, b, "Rotation", rot_axes, problems=problems)
            pos = _xyz(header, b, "Position", "XYZ", problems=problems)
            if not rot or not pos:
                continue
            participant, role = rigid_bodies.get(b.name, (None, "")) if b.type == "Rigid Body" else (None, "")
            sid = f"motive/{_slug(b.name)}"
            if role:
                sid = role if participant is None else f"{participant}/{role}"
            owner[b.asset_id] = owner[b.name] = participant
            quality = next((c.index for c in b.columns if c.kind in POSE_QUALITY), None)
            specs[StreamKind.POSE].append(
                StreamSpec(b, StreamKind.POSE, _unique(sid, used), participant, pos, rot, quality)
            )
        elif b.type in RB_MARKER_TYPES + MARKER_TYPES:
            if not markers:
                continue
            pos = _xyz(header, b, "Position", "XYZ", problems=problems)
            if not pos:
                continue
            rb = b.type in RB_MARKER_TYPES
            sid = f"motive/{'rb_markers' if rb else 'markers'}/{_slug(b.name)}"
            spec = StreamSpec(b, StreamKind.POINT, sid, None, pos)
            (rb_markers if rb else specs[StreamKind.POINT]).append(spec)
        else:
            ignored.append(f"{b.type or '(no type)'}: {b.name}")
    missing = sorted(set(rigid_bodies) - {s.block.name for s in specs[StreamKind.POSE]})
    if missing:
        warnings.append(f"rigid bodies not in the take: {', '.join(missing)}")
    points = []
    for s in rb_markers + specs[StreamKind.POINT]:
        who = owner.get(s.block.asset_id) if s.block.type in RB_MARKER_TYPES else owner.get(s.block.name.split(":")[0])
        points.append(StreamSpec(s.block, s.kind, _unique(s.stream_id, used), who, s.position))
    return specs[StreamKind.POSE] + points, ignored

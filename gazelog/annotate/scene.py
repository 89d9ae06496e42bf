"""A session's scene: every target of the scene model placed over time from the session's streams.

Participant targets follow their body streams, tracked seat targets their pose stream,
carried targets the hands (:mod:`gazelog.annotate.carry`); each carried stint that ends
with the object put down also gives a *destination* target (the Final Position of the
trial: a square of ``2 * destination_radius_m`` on the surface, from the start of the
carrier's trial until the put-down).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from gazelog.annotate.carry import TRIAL_MARGIN_NS, Carry, HandTrack, follow_object
from gazelog.annotate.scene_file import SceneModel, SeatTarget, Shape, ShapeKind, TargetRole
from gazelog.annotate.streams import PoseTrack, SessionStreams, TrialSpan
from gazelog.errors import InvalidDataError
from gazelog.frames import rotate_vectors
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Carried objects are followed on a grid at this rate.
CARRY_RATE_HZ = 120.0


@dataclass(frozen=True)
class PlacedTarget:
    """A target of one session, with where it is at any time.

    ``owner`` is the participant it belongs to; ``object_name`` the name trials use for it
    (cups); ``active`` the half-open span where it exists (destinations), else None.
    """

    name: str
    role: TargetRole
    owner: str
    shape: Shape
    tolerance_deg: float
    object_name: str | None
    grid_ns: IntArray
    centre_m: FloatArray
    rotation_xyzw: FloatArray
    active: tuple[int, int] | None = None

    def at(self, t_ns: IntArray) -> tuple[FloatArray, FloatArray]:
        """Centres ``(n, 3)`` and orientations ``(n, 4)`` at ``t_ns``; NaN where not placed."""
        g = self.grid_ns
        n = len(t_ns)
        if len(g) == 1:
            c = np.repeat(self.centre_m, n, axis=0)
            q = np.repeat(self.rotation_xyzw, n, axis=0)
        else:
            i = np.clip(np.searchsorted(g, t_ns, side="right") - 1, 0, len(g) - 2)
            w = np.clip((t_ns - g[i]) / (g[i + 1] - g[i]), 0.0, 1.0)[:, None]
            c = self.centre_m[i] * (1 - w) + self.centre_m[i + 1] * w
            # Orientations change slowly against the grid: the nearer sample is close enough.
            q = np.where(w < 0.5, self.rotation_xyzw[i], self.rotation_xyzw[i + 1])
            outside = (t_ns < g[0]) | (t_ns > g[-1])
            c[outside] = np.nan
        if self.active is not None:
            off = (t_ns < self.active[0]) | (t_ns >= self.active[1])
            c = c.copy()
            c[off] = np.nan
        return c, q


@dataclass(frozen=True)
class SessionScene:
    session: str
    participants: tuple[str, ...]
    targets: tuple[PlacedTarget, ...]
    trials: Mapping[str, tuple[TrialSpan, ...]]
    notes: tuple[str, ...]
    #: Every stint of carrying a carried target: (its name, the stint), in time order.
    carries: tuple[tuple[str, Carry], ...] = ()


class _Spec(NamedTuple):
    """What a target is, before it is placed."""

    name: str
    role: TargetRole
    owner: str
    shape: Shape
    tolerance_deg: float
    object_name: str | None = None


def _on_body(spec: _Spec, pose: PoseTrack, offset: Sequence[float], rot: Sequence[float]) -> PlacedTarget:
    off = np.asarray(offset, dtype=np.float64)
    centre = pose.position_m + rotate_vectors(pose.rotation_xyzw, np.broadcast_to(off, pose.position_m.shape))
    q = _compose_q(pose.rotation_xyzw, np.asarray(rot, dtype=np.float64))
    return PlacedTarget(*spec, grid_ns=pose.t_ns, centre_m=centre, rotation_xyzw=q)


def _compose_q(a: FloatArray, b: FloatArray) -> FloatArray:
    ax, ay, az, aw = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    bx, by, bz, bw = b
    return np.column_stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _fixed(name: str, t: SeatTarget, owner: str, tol: float, centre: Sequence[float]) -> PlacedTarget:
    return PlacedTarget(
        name,
        t.role,
        owner,
        t.shape,
        tol,
        t.name,
        np.zeros(1, np.int64),
        np.asarray([centre], dtype=np.float64),
        np.asarray([t.rotation_xyzw], dtype=np.float64),
    )


def _base_below_centre(shape: Shape) -> float:
    if shape.kind is ShapeKind.SPHERE:
        return shape.radius_m
    return shape.size_m[2] / 2.0 if shape.kind is ShapeKind.BOX else 0.0


def build_scene(model: SceneModel, data: SessionStreams) -> SessionScene:
    """Place every target of ``model`` in the session ``data`` describes."""
    notes: list[str] = []
    targets: list[PlacedTarget] = []
    carries: list[tuple[str, Carry]] = []
    hands: dict[str, PlacedTarget] = {}
    for pt in model.participant_targets:
        tol = pt.tolerance_deg or model.tolerance_deg
        for p in data.participants:
            stream = f"{p}/{pt.body.value}"
            pose = data.poses.get(stream)
            if pose is None:
                notes.append(f"{p}_{pt.name}: no stream {stream!r}, so no {pt.role.value} target for {p}")
                continue
            spec = _Spec(f"{p}_{pt.name}", pt.role, p, pt.shape, tol)
            targets.append(_on_body(spec, pose, pt.offset_m, pt.rotation_xyzw))
            if pt.name == model.carry.hand:
                hands[p] = targets[-1]
    grid = _carry_grid(data)
    hand_tracks = [HandTrack(p, hands[p].at(grid)[0]) for p in data.participants if p in hands and grid is not None]
    for st in model.targets:
        seat = model.seats.index(st.seat)
        if seat >= len(data.participants):
            continue
        owner = data.participants[seat]
        tol = st.tolerance_deg or model.tolerance_deg
        if st.stream is not None:
            pose = data.poses.get(st.stream)
            if pose is None:
                raise InvalidDataError(
                    f"scene target {st.name!r} stream",
                    found=repr(st.stream),
                    expected=f"a pose stream of session {data.session!r} ({sorted(data.poses)})",
                )
            spec = _Spec(st.name, st.role, owner, st.shape, tol, st.name)
            targets.append(_on_body(spec, pose, st.position_m, st.rotation_xyzw))
        elif st.carried and grid is not None and hand_tracks:
            spec = _Spec(st.name, st.role, owner, st.shape, tol, st.name)
            placed, stints = _carried(model, st, spec, grid=grid, hands=hand_tracks, data=data)
            targets.extend(placed)
            carries.extend((st.name, c) for c in stints)
        else:
            if st.carried:
                notes.append(f"{st.name}: no hand is tracked, so it stays where it starts")
            targets.append(_fixed(st.name, st, owner, tol, st.position_m))
    ordered = tuple(sorted(carries, key=lambda nc: (nc[1].start_ns, nc[0])))
    return SessionScene(data.session, data.participants, tuple(targets), data.trials, tuple(notes), ordered)


def _carry_grid(data: SessionStreams) -> IntArray | None:
    if data.stop_ns <= data.start_ns:
        return None
    step = NS_PER_S / CARRY_RATE_HZ
    n = int((data.stop_ns - data.start_ns) / step) + 1
    out: IntArray = data.start_ns + np.rint(np.arange(n) * step).astype(np.int64)
    return out


def _carried(
    model: SceneModel,
    st: SeatTarget,
    spec: _Spec,
    *,
    grid: IntArray,
    hands: Sequence[HandTrack],
    data: SessionStreams,
) -> tuple[list[PlacedTarget], tuple[Carry, ...]]:
    spans = {
        p: [(tr.start_ns, tr.stop_ns) for tr in trs if tr.object_name == st.name] for p, trs in data.trials.items()
    }
    track = follow_object(
        grid,
        st.position_m,
        base_below_centre_m=_base_below_centre(st.shape),
        hands=hands,
        trials=spans,
        surfaces=model.surfaces,
        params=model.carry,
    )
    rot = np.repeat(np.asarray([st.rotation_xyzw], dtype=np.float64), len(grid), axis=0)
    out = [PlacedTarget(*spec, grid_ns=grid, centre_m=track.centre_m, rotation_xyzw=rot)]
    radius = model.carry.destination_radius_m
    if radius <= 0:
        return out, track.stints
    for k, stint in enumerate(track.stints):
        if not stint.released:
            continue
        # The destination exists from the start of the carrier's trial with the object until the put-down.
        trial = next(
            (
                tr
                for tr in data.trials.get(stint.participant, ())
                if tr.object_name == st.name
                and tr.start_ns - TRIAL_MARGIN_NS <= stint.start_ns < tr.stop_ns + TRIAL_MARGIN_NS
            ),
            None,
        )
        start = trial.start_ns if trial is not None else stint.start_ns
        shape = Shape(ShapeKind.PLANE, size_m=(2 * radius, 2 * radius))
        x, y, z = stint.release_m
        centre = (x, y, z - _base_below_centre(st.shape))
        out.append(
            PlacedTarget(
                f"{st.name}_destination{k + 1}",
                TargetRole.FINAL_POSITION,
                stint.participant,
                shape,
                spec.tolerance_deg,
                None,
                np.zeros(1, np.int64),
                np.asarray([centre]),
                np.asarray([[0.0, 0.0, 0.0, 1.0]]),
                (start, stint.stop_ns),
            )
        )
    return out, track.stints

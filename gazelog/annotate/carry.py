"""Following an untracked object that people pick up, hand over and put down.

The object rests where it is until a participant's hand, at rest within
``grasp_radius_m`` of it during one of that participant's trials with the object, starts
moving again: it has been grasped and moves with the hand (keeping its offset in world
axes: a cup is carried upright). Each time the carrying hand comes to rest and moves on, the
object is either taken over by another hand resting next to it (a handover), put down if
its base is on a surface, or still carried (held out in the air).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gazelog.annotate.scene_file import CarryParams, Surface
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Hand speed is the displacement across this window (mocap jitter averages out).
_SPEED_WINDOW_NS = 100_000_000
#: A grasp may start this long before the trial's first mark (hotkeys are pressed late).
TRIAL_MARGIN_NS = 1_000_000_000


@dataclass(frozen=True)
class HandTrack:
    """One participant's hand point on the common grid (NaN rows where untracked)."""

    participant: str
    position_m: FloatArray


@dataclass(frozen=True)
class Carry:
    """One stint of carrying: who, from when the hand left with the object to the put-down."""

    participant: str
    start_ns: int
    stop_ns: int
    released: bool
    release_m: tuple[float, float, float]


@dataclass(frozen=True)
class CarriedTrack:
    centre_m: FloatArray
    carrier: IntArray
    stints: tuple[Carry, ...]


def hand_speed(t_ns: IntArray, pos: FloatArray) -> FloatArray:
    """Speed (m/s) at each sample: the displacement across :data:`_SPEED_WINDOW_NS` centred on
    it (NaN at the ends and where untracked)."""
    speed = np.full(len(t_ns), np.nan)
    if len(t_ns) < 3:
        return speed
    dt = float(np.median(np.diff(t_ns)))
    # Displacement across the window, not summed steps: sub-millimetre mocap jitter adds up over steps.
    h = max(round(_SPEED_WINDOW_NS / dt / 2), 1)
    if len(t_ns) > 2 * h:
        dist = np.linalg.norm(pos[2 * h :] - pos[: -2 * h], axis=1)
        speed[h:-h] = dist / ((t_ns[2 * h :] - t_ns[: -2 * h]) / NS_PER_S)
    return speed


def rest_segments(t_ns: IntArray, pos: FloatArray, params: CarryParams) -> list[tuple[int, int]]:
    """Half-open grid index ranges where the hand is at rest for at least ``min_rest_s``."""
    if len(t_ns) < 3:
        return []
    dt = float(np.median(np.diff(t_ns)))
    speed = hand_speed(t_ns, pos)
    finite = np.isfinite(speed)
    rest = finite & (speed < params.rest_speed_m_s)
    edges = np.diff(np.concatenate([[0], rest.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    min_n = params.min_rest_s * NS_PER_S / dt
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True) if b - a >= min_n]


def _on_surface(base: FloatArray, surfaces: Sequence[Surface], gap_m: float) -> bool:
    for s in surfaces:
        inside = abs(base[0] - s.centre_m[0]) <= s.size_m[0] / 2 and abs(base[1] - s.centre_m[1]) <= s.size_m[1] / 2
        if inside and abs(base[2] - s.centre_m[2]) <= gap_m:
            return True
    return False


class _Follower:
    """The state machine of :func:`follow_object` (one object, several hands)."""

    def __init__(self, t_ns: IntArray, rest: FloatArray, hands: Sequence[HandTrack], params: CarryParams) -> None:
        self.t, self.hands, self.p = t_ns, hands, params
        self.n = len(t_ns)
        self.centre = np.repeat(rest[None, :], self.n, axis=0)
        self.carrier = np.full(self.n, -1, dtype=np.int64)
        self.rests = [rest_segments(t_ns, h.position_m, params) for h in hands]
        self.holder, self.offset, self.since, self.grasp_index, self.grasped_at = -1, np.zeros(3), 0, 0, rest
        #: Where each hand last let go: it may take the object again only after leaving it.
        self.let_go: list[int | None] = [None] * len(hands)
        self.stints: list[Carry] = []

    def hand(self, k: int, i: int) -> FloatArray:
        out: FloatArray = self.hands[k].position_m[min(i, self.n - 1)]
        return out

    def fill(self, i: int) -> None:
        """The object moves with its holder up to grid index ``i`` (inclusive)."""
        if self.holder >= 0:
            h = self.hands[self.holder].position_m
            end = min(i + 1, self.n)
            self.centre[self.since : end] = h[self.since : end] + self.offset
            self.carrier[self.since : end] = self.holder
            self.since = min(i, self.n - 1)

    def near(self, k: int, i: int) -> bool:
        d = self.hand(k, i) - self.centre[min(i, self.n - 1)]
        return bool(np.all(np.isfinite(d)) and np.linalg.norm(d) <= self.p.grasp_radius_m)

    def came_back(self, k: int, i: int) -> bool:
        j = self.let_go[k]
        if j is None:
            return True
        d = np.linalg.norm(self.hands[k].position_m[j:i] - self.centre[j:i], axis=1)
        return bool((d > self.p.grasp_radius_m).any())

    def resting(self, k: int, i: int) -> bool:
        return any(a <= i < b for a, b in self.rests[k])

    def take(self, k: int, i: int) -> None:
        self.holder, self.since, self.grasp_index = k, i, i
        self.offset = self.centre[min(i, self.n - 1)] - self.hand(k, i)
        self.grasped_at = self.centre[min(i, self.n - 1)].copy()

    def lifted(self, i: int) -> bool:
        """Moved away from where it was taken: only then can it be put down."""
        moved = np.linalg.norm(self.centre[: min(i, self.n - 1) + 1][-1] - self.grasped_at)
        return bool(moved > self.p.grasp_radius_m / 2)


def follow_object(
    t_ns: IntArray,
    rest_centre_m: tuple[float, float, float],
    *,
    base_below_centre_m: float,
    hands: Sequence[HandTrack],
    trials: Mapping[str, Sequence[tuple[int, int]]],
    surfaces: Sequence[Surface],
    params: CarryParams,
) -> CarriedTrack:
    """The object's centre on the grid ``t_ns``; ``trials[p]`` are p's trial spans with this object."""
    f = _Follower(t_ns, np.asarray(rest_centre_m, dtype=np.float64), hands, params)
    n = f.n

    def in_trial(k: int, i: int) -> bool:
        t = int(t_ns[min(i, n - 1)])
        return any(a - TRIAL_MARGIN_NS <= t < b + TRIAL_MARGIN_NS for a, b in trials.get(hands[k].participant, ()))

    # Every moment a hand leaves a rest, in time order: where the state can change.
    departures = sorted((stop, k, start) for k, segs in enumerate(f.rests) for start, stop in segs)
    for stop, k, start in departures:
        i = min(stop, n - 1)
        f.fill(i)
        if k != f.holder:
            # A hand leaving a rest next to the object takes it: a grasp, or the receiver's half of a handover.
            if f.near(k, i) and in_trial(k, i) and f.came_back(k, i):
                if f.holder >= 0:
                    prev = f.holder
                    f.stints.append(
                        Carry(hands[prev].participant, int(t_ns[f.grasp_index]), int(t_ns[i]), False, _xyz(f.centre[i]))
                    )
                    f.let_go[prev] = i
                f.take(k, i)
            continue
        holder = f.holder
        who = hands[holder].participant
        cur = f.hand(holder, i) + f.offset
        f.centre[i] = cur
        others = [
            j
            for j in range(len(hands))
            if j != holder and f.resting(j, i) and f.near(j, i) and in_trial(j, i) and f.came_back(j, i)
        ]
        if others:
            f.stints.append(Carry(who, int(t_ns[f.grasp_index]), int(t_ns[i]), False, _xyz(cur)))
            f.let_go[holder] = i
            f.take(others[0], i)
        elif f.lifted(i) and _on_surface(
            cur - np.array([0.0, 0.0, base_below_centre_m]), surfaces, params.support_gap_m
        ):
            # Put down when the hand came to rest, not when it left.
            here = f.hand(holder, start) + f.offset
            f.centre[start:] = here
            f.carrier[start:] = -1
            f.stints.append(Carry(who, int(t_ns[f.grasp_index]), int(t_ns[start]), True, _xyz(here)))
            f.let_go[holder] = start
            f.holder = -1
    if f.holder >= 0:
        f.fill(n)
        who = hands[f.holder].participant
        f.stints.append(Carry(who, int(t_ns[f.grasp_index]), int(t_ns[-1]) + 1, False, _xyz(f.centre[-1])))
    return CarriedTrack(f.centre, f.carrier, tuple(f.stints))


def _xyz(v: FloatArray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))

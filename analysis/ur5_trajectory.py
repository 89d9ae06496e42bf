"""Pre-computed UR5 joint trajectories and paper 001's goal-acceptance rule (its Q3 and Q4).

* :func:`synchronised_trapezoid`: URScript ``movej`` semantics (``../shared/reference/ur5-mujoco.md``
  §3.3): a straight joint-space line ``q0 + Δq·s(t)``, ``s`` a time-optimal trapezoid on [0, 1];
  the leading axis sets the time and all joints arrive together.
* :class:`TrajectoryLibrary`: the paper pre-computes every trajectory; here one per ordered pair of
  goals and from ``ready``, checked by a caller-supplied collision callable (so ``ur5.py``'s
  geometry stays swappable and is not imported).
* :func:`simulate_goals`: "the new objective is defined only when the robot has stopped", replayed
  on a strategy's detections, giving the time to the final point and the intermediate stops.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gazelog.analysis import ur5_params as P
from gazelog.errors import InvalidDataError, NotFoundError

FloatArray = npt.NDArray[np.float64]
Limits = float | Sequence[float] | FloatArray
#: Name of the ready pose in a library (trajectories ``(READY, goal)`` only, never back).
READY = "ready"
#: ``movej``'s defaults (leading-axis speed and acceleration), never above the joint limits.
MOVEJ_VELOCITY_RAD_S = tuple(min(P.MOVEJ_SPEED_RAD_S, v) for v in P.VELOCITY_LIMIT_RAD_S)
MOVEJ_ACCELERATION_RAD_S2 = tuple(min(P.MOVEJ_ACCELERATION_RAD_S2, a) for a in P.ACCELERATION_LIMIT_RAD_S2)
_N = len(P.JOINTS)


def _vector(value: npt.ArrayLike, where: str, *, limit: bool = False) -> FloatArray:
    """A read-only (6,) float copy (the dataclasses are frozen; so are their arrays)."""
    expected = "positive finite limits (one or 6)" if limit else "6 finite joint angles (rad)"
    try:
        arr = np.array(value, dtype=np.float64)
        arr = np.broadcast_to(arr, (_N,)).copy() if limit else arr
    except (TypeError, ValueError) as exc:
        raise InvalidDataError(where, found=repr(value), expected=expected) from exc
    found = arr.tolist() if arr.shape == (_N,) else f"shape {arr.shape}"
    if arr.shape != (_N,) or not np.all(np.isfinite(arr)) or (limit and not np.all(arr > 0)):
        raise InvalidDataError(where, found=found, expected=expected)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """``q(t) = q0 + (q1 − q0)·s(t)``, ``s`` a trapezoid: ``accel_time_s`` at ``s_acceleration``
    up to ``s_velocity`` (the peak of ``ṡ``; triangular when ``2·accel_time_s == duration_s``)."""

    q0: FloatArray
    q1: FloatArray
    duration_s: float
    s_velocity: float  # 1/s
    s_acceleration: float  # 1/s²
    accel_time_s: float

    def path(self, t_s: float | npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``s, ṡ, s̈`` at ``t_s`` (clamped to [0, T]; ``s̈`` is 0 outside it)."""
        raw = np.asarray(t_s, dtype=np.float64)
        T, ta, a, v = self.duration_s, self.accel_time_s, self.s_acceleration, self.s_velocity
        t = np.clip(raw, 0.0, T)
        if T <= 0.0:
            return np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
        rest = T - t
        accel, decel = t < ta, t > T - ta
        s = np.where(accel, 0.5 * a * t**2, np.where(decel, 1.0 - 0.5 * a * rest**2, 0.5 * a * ta**2 + v * (t - ta)))
        sd = np.where(accel, a * t, np.where(decel, a * rest, v))
        sdd = np.where(accel, a, np.where(decel, -a, 0.0))
        sdd = np.where((raw >= 0.0) & (raw <= T), sdd, 0.0)
        return s, sd, sdd

    def at(self, t_s: float | npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``q, q̇, q̈`` at ``t_s``: shape (6,) for a scalar time, (n, 6) for n times."""
        s, sd, sdd = self.path(t_s)
        dq = self.q1 - self.q0
        return self.q0 + np.multiply.outer(s, dq), np.multiply.outer(sd, dq), np.multiply.outer(sdd, dq)

    def sample(self, dt_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``t, q, q̇`` every ``dt_s`` from 0, the end ``T`` always included."""
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise InvalidDataError("sample dt_s", found=dt_s, expected="a positive time step (s)")
        t = np.append(np.arange(0.0, self.duration_s, dt_s), self.duration_s)
        q, qd, _ = self.at(t)
        return t, q, qd

    def peak_velocity(self) -> FloatArray:
        """Each joint's largest ``|q̇|`` (rad/s)."""
        return np.abs(self.q1 - self.q0) * self.s_velocity

    def peak_acceleration(self) -> FloatArray:
        """Each joint's largest ``|q̈|`` (rad/s²)."""
        return np.abs(self.q1 - self.q0) * self.s_acceleration

    def braking(self, t_s: float) -> tuple[float, FloatArray]:
        """Time to stop and the stop pose when braking from ``t_s`` along the path at the
        acceleration limit: ``t_b = ṡ/s_a``, ``Δs = ṡ²/(2·s_a)``. From the deceleration phase
        this is the trajectory's own end."""
        s, sd, _ = self.path(t_s)
        if self.s_acceleration <= 0.0:
            return 0.0, self.q1
        s_stop = min(1.0, float(s) + float(sd) ** 2 / (2.0 * self.s_acceleration))
        return float(sd) / self.s_acceleration, self.q0 + (self.q1 - self.q0) * s_stop


def synchronised_trapezoid(
    q0: npt.ArrayLike,
    q1: npt.ArrayLike,
    v_max: Limits = MOVEJ_VELOCITY_RAD_S,
    a_max: Limits = MOVEJ_ACCELERATION_RAD_S2,
) -> JointTrajectory:
    """The time-optimal straight joint-space move from ``q0`` to ``q1`` under per-joint
    ``v_max``/``a_max`` (scalars or 6 values; not clipped, so faster profiles stay possible:
    :meth:`TrajectoryLibrary.max_joint_speed_ratio` tells whether the UR5's limits hold)."""
    a0, a1 = _vector(q0, "trajectory q0"), _vector(q1, "trajectory q1")
    v, a = _vector(v_max, "v_max", limit=True), _vector(a_max, "a_max", limit=True)
    dq = np.abs(a1 - a0)
    moving = dq > 0.0
    if not moving.any():
        return JointTrajectory(a0, a1, 0.0, 0.0, 0.0, 0.0)
    # The path parameter's limits are the tightest over the joints that move: that joint leads.
    sv = float(np.min(v[moving] / dq[moving]))
    sa = float(np.min(a[moving] / dq[moving]))
    if sv * sv / sa >= 1.0:  # cruise speed is never reached: triangular
        ta = math.sqrt(1.0 / sa)
        return JointTrajectory(a0, a1, 2.0 * ta, sa * ta, sa, ta)
    return JointTrajectory(a0, a1, 1.0 / sv + sv / sa, sv, sa, sv / sa)


@dataclass(frozen=True, eq=False)
class TrajectoryLibrary:
    """Every ordered pair of goals plus ``(READY, goal)``; ``collisions`` maps a pair to the
    parts ``check`` flagged along it (recorded, not raised: the caller decides)."""

    goals: Mapping[str, FloatArray]
    ready: FloatArray | None
    trajectories: dict[tuple[str, str], JointTrajectory]
    collisions: dict[tuple[str, str], tuple[str, ...]]
    v_max: FloatArray
    a_max: FloatArray

    @classmethod
    def build(
        cls,
        goals: Mapping[str, npt.ArrayLike],
        *,
        ready: npt.ArrayLike | None = None,
        v_max: Limits = MOVEJ_VELOCITY_RAD_S,
        a_max: Limits = MOVEJ_ACCELERATION_RAD_S2,
        check: Callable[[FloatArray], Sequence[str]] | None = None,
        check_dt_s: float = 0.02,
    ) -> TrajectoryLibrary:
        """Pre-compute all trajectories; ``check(q)`` sees each one every ``check_dt_s``."""
        if READY in goals:
            raise InvalidDataError("goal names", found=READY, expected=f"no goal named {READY!r} (the ready pose)")
        poses = {name: _vector(q, f"goal {name!r}") for name, q in goals.items()}
        home = None if ready is None else _vector(ready, "ready pose")
        v, a = _vector(v_max, "v_max", limit=True), _vector(a_max, "a_max", limit=True)
        starts = dict(poses) if home is None else {**poses, READY: home}
        trajectories = {
            (o, g): synchronised_trapezoid(starts[o], poses[g], v, a) for o in starts for g in poses if o != g
        }
        collisions: dict[tuple[str, str], tuple[str, ...]] = {}
        if check is not None:
            for pair, traj in trajectories.items():
                _, qs, _ = traj.sample(check_dt_s)
                hits = {str(part) for q in qs for part in check(q)}
                if hits:
                    collisions[pair] = tuple(sorted(hits))
        return cls(poses, home, trajectories, collisions, v, a)

    def position(self, name: str) -> FloatArray:
        """The joint pose of a goal or of :data:`READY`."""
        if name == READY and self.ready is not None:
            return self.ready
        if name not in self.goals:
            names = [*self.goals, READY] if self.ready is not None else list(self.goals)
            raise NotFoundError("goal", name, available=names)
        return self.goals[name]

    def trajectory(self, origin: str, goal: str) -> JointTrajectory:
        """The pre-computed trajectory from ``origin`` to ``goal``."""
        if (origin, goal) not in self.trajectories:
            pairs = [f"{o}->{g}" for o, g in self.trajectories]
            raise NotFoundError("trajectory", f"{origin}->{goal}", available=pairs)
        return self.trajectories[(origin, goal)]

    def duration(self, origin: str, goal: str) -> float:
        """``T`` of the pre-computed trajectory (0 when ``origin == goal``)."""
        return 0.0 if origin == goal and origin in self.goals else self.trajectory(origin, goal).duration_s

    def max_joint_speed_ratio(self) -> float:
        """Largest peak joint speed over the UR5's velocity limit (≤ 1: within limits)."""
        ratios = (np.max(t.peak_velocity() / P.VELOCITY_LIMIT_RAD_S) for t in self.trajectories.values())
        return float(max(ratios, default=0.0))


@dataclass(frozen=True, eq=False)
class Segment:
    """One move toward ``goal``; ``origin`` is None when it leaves an unnamed (braking) stop.
    ``brake_at_s`` (time into the move) is set when a preemption braked it short of ``goal``."""

    start_s: float
    stop_s: float
    origin: str | None
    goal: str
    trajectory: JointTrajectory
    brake_at_s: float | None = None

    def position_at(self, t_s: float) -> FloatArray:
        """Joint pose at absolute time ``t_s`` (clamped to the segment)."""
        tau = min(max(t_s - self.start_s, 0.0), self.stop_s - self.start_s)
        traj = self.trajectory
        if self.brake_at_s is None or tau <= self.brake_at_s:
            return traj.at(tau)[0]
        s0, sd0, _ = traj.path(self.brake_at_s)
        u = min(tau - self.brake_at_s, float(sd0) / traj.s_acceleration)
        s = float(s0) + float(sd0) * u - 0.5 * traj.s_acceleration * u * u
        return traj.q0 + (traj.q1 - traj.q0) * s


@dataclass(frozen=True, eq=False)
class Arrival:
    """The robot came to rest at ``time_s``, at ``place`` (None: a braking stop) and pose ``q``."""

    time_s: float
    place: str | None
    q: FloatArray


@dataclass(frozen=True, eq=False)
class RobotTimeline:
    """The robot's moves from t = 0 (at rest at ``start``) and every stop; ``final`` is where
    it rests at the end (None: an unnamed braking stop)."""

    start: str
    start_q: FloatArray
    segments: tuple[Segment, ...]
    arrivals: tuple[Arrival, ...]
    final: str | None

    def time_to_reach(self, target: str) -> float | None:
        """Q3: time from 0 to the arrival at ``target`` after which it stays (durations plus
        waiting); 0.0 if it never left ``target``; None if it does not end there."""
        if self.final != target:
            return None
        return self.arrivals[-1].time_s if self.arrivals else 0.0

    def intermediate_stops(self, target: str) -> int:
        """Q4: stops at places other than ``start`` before the final arrival at ``target``
        (braking stops count; if ``target`` is not where it ends, all such stops)."""
        stops = self.arrivals[:-1] if self.time_to_reach(target) is not None else self.arrivals
        return sum(1 for a in stops if a.place != self.start)

    def position_at(self, t_s: float) -> FloatArray:
        """Joint pose at time ``t_s`` (for plotting)."""
        q = self.start_q
        for seg, arrival in zip(self.segments, self.arrivals, strict=True):
            if t_s < seg.start_s:
                return q
            if t_s <= seg.stop_s:
                return seg.position_at(t_s)
            q = arrival.q
        return q


def _events(
    library: TrajectoryLibrary, detections: Sequence[tuple[float, str | None]], horizon_s: float | None
) -> list[tuple[float, str | None]]:
    if horizon_s is not None and not (math.isfinite(horizon_s) and horizon_s >= 0):
        raise InvalidDataError("horizon_s", found=horizon_s, expected="a time >= 0 (s) or None")
    events: list[tuple[float, str | None]] = []
    for time_s, target in detections:
        t = float(time_s)
        if not (math.isfinite(t) and t >= 0) or (events and t < events[-1][0]):
            raise InvalidDataError("detections", found=t, expected="finite times >= 0, in order")
        if target is not None and target not in library.goals:
            raise NotFoundError("goal", target, available=list(library.goals))
        if horizon_s is None or t <= horizon_s:  # the trial is over: later outputs are not acted on
            events.append((t, target))
    return events


def _next_goal(events: list[tuple[float, str | None]], t: float, place: str | None) -> tuple[str | None, float]:
    """The idle robot's next goal and departure: now, or at the first later detection elsewhere."""
    latest = next((g for e, g in reversed(events) if e <= t), None)
    if latest is not None and latest != place:
        return latest, t
    for time_s, target in events:
        if time_s > t and target is not None and target != place:
            return target, time_s
    return None, t


def simulate_goals(
    library: TrajectoryLibrary,
    start: str,
    detections: Sequence[tuple[float, str | None]],
    *,
    preemptive: bool = False,
    horizon_s: float | None = None,
) -> RobotTimeline:
    """Replay goal acceptance on a strategy's output changes ``(time_s, target or None)``.

    The paper's rule: a goal is accepted only at rest; the library trajectory then runs to its end
    whatever is detected, and the latest detection decides: go on, or wait (``None`` never moves).
    ``preemptive``: another goal detected before the deceleration phase brakes the robot along its
    path at the acceleration limit (from the deceleration phase braking *is* the trajectory's end);
    the unnamed stop is then left on a fresh trapezoid, not from the library, not collision-checked.
    Detections after ``horizon_s`` are ignored; moves begun before it are completed.
    """
    q = library.position(start)
    events = _events(library, detections, horizon_s)
    segments: list[Segment] = []
    arrivals: list[Arrival] = []
    place: str | None = start
    t, place_q = 0.0, q
    while True:
        goal, t_start = _next_goal(events, t, place)
        if goal is None:
            break
        if place is None:
            traj = synchronised_trapezoid(place_q, library.position(goal), library.v_max, library.a_max)
        else:
            traj = library.trajectory(place, goal)
        brake_at = None
        if preemptive:
            decel_s = t_start + traj.duration_s - traj.accel_time_s
            brake_at = next((e for e, g in events if t_start < e < decel_s and g not in (None, goal)), None)
        if brake_at is None:
            segments.append(Segment(t_start, t_start + traj.duration_s, place, goal, traj))
            t, place, place_q = t_start + traj.duration_s, goal, traj.q1
        else:
            tau = brake_at - t_start
            t_brake, place_q = traj.braking(tau)
            segments.append(Segment(t_start, brake_at + t_brake, place, goal, traj, tau))
            t, place = brake_at + t_brake, None
        arrivals.append(Arrival(t, place, place_q))
    return RobotTimeline(start, q, tuple(segments), tuple(arrivals), place)

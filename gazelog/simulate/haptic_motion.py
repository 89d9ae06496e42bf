"""How a participant of the haptic study looks and reaches: per-participant traits, the timeline
of a session and the true hand, head and gaze motion on the reference clock.

One trial (a point-to-point trajectory of paper 001, Section 3.7) runs like this, with the
hand resting on the start ball when it begins:

1. the gaze stays on the start ball for a reaction time (0.25-0.6 s);
2. the user searches: 0-3 saccades to other balls, fixations of 150-400 ms;
3. a saccade brings the gaze to the target (the *gaze arrival*);
4. the hand starts moving ``lead`` seconds later (0.5-1.5 s; the participant's mean lead
   varies per participant), with a minimum-jerk profile whose duration follows Fitts' law
   (0.8-1.6 s) and whose path bows outwards around the shoulder (an extended arm sweeps an
   arc), so P1 -> P16 passes near P8 and P13;
5. the hand stays on the target for 0.5-1.0 s; the trial stops.

Between trials the hand moves (untimed, outside any trial) to the next start ball. Saccade
durations follow the main sequence ``21 ms + 2.2 ms/deg``; blinks (100-250 ms) come as a
Poisson process but never in the 300 ms around a gaze arrival at a target. The head turns
towards the gaze with a smaller amplitude and a first-order lag, and the trunk leans a little
with far reaches.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.frames import canonical_hemisphere
from gazelog.simulate import haptic_layout as layout
from gazelog.simulate.kinematics import Track, first_order_lag, grid_ns, min_jerk, reach
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Rate of the true trajectories in ``truth/``.
TRUTH_RATE_HZ = 240.0
REACTION_S = (0.25, 0.6)
FIXATION_S = (0.15, 0.40)
LEAD_RANGE_S = (0.5, 1.5)
REACH_S = (0.8, 1.6)
DWELL_S = (0.5, 1.0)
LEAD_IN_S = 1.5
TAIL_S = 1.0
#: Fitts' law ``a + b log2(2 A / W)``, W the ball diameter.
FITTS_A_S, FITTS_B_S = 0.45, 0.28
#: Main sequence of saccades: duration = intercept + slope * amplitude.
SACCADE_MS, SACCADE_MS_PER_DEG = 21.0, 2.2
BLINK_S = (0.10, 0.25)
#: No blink starts within this window around a gaze arrival (so arrivals are seen).
BLINK_GUARD_S = (-0.15, 0.15)


@dataclass(frozen=True)
class Participant:
    """The traits drawn for one participant (stored in ``truth/participants.json``)."""

    index: int
    label: str
    reach_time_factor: float
    gaze_lead_s: float
    search_fixations: float
    calibration_bias_deg: tuple[float, float]
    gaze_noise_deg: float
    ipd_mm: float
    eye_offset_mm: float
    head_gain: float
    head_tau_s: float
    head_delay_s: float
    bow_gain: float
    blink_rate_hz: float
    pupil_mm: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def draw_participant(seed: int, index: int) -> Participant:
    rng = np.random.default_rng([seed, index, 0])
    u = rng.uniform
    return Participant(
        index=index,
        label=f"p{index + 1}",
        reach_time_factor=round(float(u(0.88, 1.12)), 4),
        gaze_lead_s=round(float(u(0.7, 1.2)), 4),
        search_fixations=round(float(u(0.5, 1.8)), 4),
        calibration_bias_deg=(round(float(rng.normal(0.0, 0.6)), 4), round(float(rng.normal(0.0, 0.6)), 4)),
        gaze_noise_deg=round(float(u(0.15, 0.4)), 4),
        ipd_mm=round(float(u(60.0, 68.0)), 3),
        eye_offset_mm=round(float(u(-4.0, 4.0)), 3),
        head_gain=round(float(u(0.45, 0.7)), 4),
        head_tau_s=round(float(u(0.15, 0.3)), 4),
        head_delay_s=round(float(u(0.03, 0.08)), 4),
        bow_gain=round(float(u(0.3, 0.8)), 4),
        blink_rate_hz=round(float(u(0.15, 0.4)), 4),
        pupil_mm=round(float(u(3.0, 4.5)), 4),
    )


@dataclass(frozen=True)
class Fixation:
    """The gaze rests on ``point_m`` (a spot on ball ``target``) over ``[t_on_s, t_off_s)``; the
    saccade towards it ends at ``t_on_s``."""

    target: str
    point_m: tuple[float, float, float]
    t_on_s: float
    t_off_s: float


@dataclass(frozen=True)
class HandMove:
    t_on_s: float
    duration_s: float
    p0_m: tuple[float, float, float]
    p1_m: tuple[float, float, float]
    bow_m: tuple[float, float, float]


@dataclass(frozen=True)
class TrialPlan:
    """One trajectory as run; times in seconds from the session start (reference clock)."""

    index: int
    trajectory: layout.Trajectory
    t_start_s: float
    t_stop_s: float
    gaze_arrival_s: float
    hand_onset_s: float
    hand_arrival_s: float
    distractors: tuple[str, ...]

    @property
    def lead_s(self) -> float:
        return self.hand_onset_s - self.gaze_arrival_s


@dataclass(frozen=True)
class SessionPlan:
    participant: Participant
    trials: tuple[TrialPlan, ...]
    fixations: tuple[Fixation, ...]
    moves: tuple[HandMove, ...]
    blinks: tuple[tuple[float, float], ...]
    duration_s: float


def _tuple3(p: FloatArray) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


def _angle_deg(a: FloatArray, b: FloatArray, eye: FloatArray) -> float:
    u, v = a - eye, b - eye
    c = float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def saccade_s(p_from: FloatArray, p_to: FloatArray) -> float:
    """Main-sequence duration of a saccade between two points seen from the resting eyes."""
    amp = _angle_deg(p_from, p_to, np.asarray(layout.EYES_REST_M))
    return (SACCADE_MS + SACCADE_MS_PER_DEG * amp) / 1000.0


def reach_duration_s(p0: FloatArray, p1: FloatArray, factor: float) -> float:
    a = float(np.linalg.norm(p1 - p0))
    d = (FITTS_A_S + FITTS_B_S * np.log2(max(2.0 * a / (2.0 * layout.BALL_RADIUS_M), 1.0))) * factor
    return float(np.clip(d, *REACH_S))


def arc_bow(p0: FloatArray, p1: FloatArray, gain: float) -> FloatArray:
    """The bow of a reach whose hand keeps its distance from the shoulder (an arc around it)."""
    s = np.asarray(layout.SHOULDER_M)
    mid = (p0 + p1) / 2.0
    r = (np.linalg.norm(p0 - s) + np.linalg.norm(p1 - s)) / 2.0
    arc = s + r * (mid - s) / np.linalg.norm(mid - s)
    out: FloatArray = gain * (arc - mid)
    return out


class _Planner:
    def __init__(self, who: Participant, rng: np.random.Generator) -> None:
        self.who, self.rng = who, rng
        self.t = 0.0
        self.fixations: list[Fixation] = []
        self.moves: list[HandMove] = []

    def _spot(self, target: str) -> FloatArray:
        """A fixation spot near the ball's centre (within 6 mm)."""
        off = self.rng.normal(0.0, 0.003, 3)
        out: FloatArray = layout.target_position(target) + np.clip(off, -0.006, 0.006)
        return out

    def look(self, target: str, hold_s: float) -> float:
        """Saccade to ``target`` now, fixate for ``hold_s``; returns the arrival time."""
        spot = self._spot(target)
        if self.fixations:
            last = self.fixations[-1]
            if last.target == target:
                self.fixations[-1] = Fixation(target, last.point_m, last.t_on_s, self.t + hold_s)
                self.t += hold_s
                return last.t_on_s
            self.t += saccade_s(np.asarray(last.point_m), spot)
        arrival = self.t
        self.fixations.append(Fixation(target, _tuple3(spot), arrival, arrival + hold_s))
        self.t = arrival + hold_s
        return arrival

    def hold(self, until_s: float) -> None:
        last = self.fixations[-1]
        if until_s > last.t_off_s:
            self.fixations[-1] = Fixation(last.target, last.point_m, last.t_on_s, until_s)
        self.t = max(self.t, until_s)

    def move(self, t_on: float, p0: FloatArray, p1: FloatArray, factor: float = 1.0) -> float:
        d = reach_duration_s(p0, p1, self.who.reach_time_factor * factor * float(self.rng.normal(1.0, 0.05)))
        self.moves.append(HandMove(t_on, d, _tuple3(p0), _tuple3(p1), _tuple3(arc_bow(p0, p1, self.who.bow_gain))))
        return t_on + d


def _distractor_pool(start: str, target: str) -> list[str]:
    eye = np.asarray(layout.EYES_REST_M)
    p_s, p_t = layout.target_position(start), layout.target_position(target)
    out = []
    for tid in layout.TARGET_IDS:
        p = layout.target_position(tid)
        if tid not in (start, target) and min(_angle_deg(p, p_t, eye), _angle_deg(p, p_s, eye)) > 12.0:
            out.append(tid)
    return out


def plan_session(who: Participant, trajectories: tuple[layout.Trajectory, ...], seed: int) -> SessionPlan:
    rng = np.random.default_rng([seed, who.index, 1])
    pl = _Planner(who, rng)
    hand = layout.grasp_point(trajectories[0].start)
    pl.look(trajectories[0].start, LEAD_IN_S)
    trials: list[TrialPlan] = []
    for k, traj in enumerate(trajectories):
        start_p, target_p = layout.grasp_point(traj.start), layout.grasp_point(traj.target)
        pl.look(traj.start, 0.3)
        if not np.allclose(hand, start_p):
            arrive = pl.move(pl.t, hand, start_p, factor=1.1)
            pl.hold(arrive + float(rng.uniform(0.4, 0.8)))
            hand = start_p
        t_start = pl.t
        pl.hold(t_start + float(rng.uniform(*REACTION_S)))
        pool = _distractor_pool(traj.start, traj.target)
        n = min(int(rng.poisson(who.search_fixations)), 3)
        distractors = tuple(str(x) for x in rng.choice(pool, size=n, replace=False)) if n else ()
        for d in distractors:
            pl.look(d, float(rng.uniform(*FIXATION_S)))
        arrival = pl.look(traj.target, 0.0)
        lead = float(np.clip(rng.normal(who.gaze_lead_s, 0.15), *LEAD_RANGE_S))
        onset = arrival + lead
        hand_arrival = pl.move(onset, start_p, target_p)
        t_stop = hand_arrival + float(rng.uniform(*DWELL_S))
        pl.hold(t_stop)
        hand = target_p
        trials.append(TrialPlan(k + 1, traj, t_start, t_stop, arrival, onset, hand_arrival, distractors))
        # Between trials the gaze may wander to a ball before the next instruction.
        if k + 1 < len(trajectories) and rng.random() < 0.5:
            pool = [t for t in layout.TARGET_IDS if t != traj.target]
            pl.look(str(rng.choice(pool)), float(rng.uniform(0.2, 0.5)))
        pl.hold(pl.t + float(rng.uniform(0.3, 0.8)))
    duration = pl.t + TAIL_S
    pl.hold(duration)
    guards = [(tr.gaze_arrival_s + BLINK_GUARD_S[0], tr.gaze_arrival_s + BLINK_GUARD_S[1]) for tr in trials]
    blinks: list[tuple[float, float]] = []
    t = float(rng.exponential(1.0 / who.blink_rate_hz))
    while t < duration - 1.0:
        length = float(rng.uniform(*BLINK_S))
        if t > 0.5 and not any(a - length < t < b for a, b in guards):
            blinks.append((t, t + length))
        t += length + float(rng.exponential(1.0 / who.blink_rate_hz))
    return SessionPlan(who, tuple(trials), tuple(pl.fixations), tuple(pl.moves), tuple(blinks), duration)


@dataclass(frozen=True)
class SessionMotion:
    """The true motion on a uniform reference grid ``t_ns``.

    ``head`` is the headset's tracked point (Unity camera), ``hand`` the hand tracker; both
    with canonical body axes (X forward, Y left, Z up). ``eyes_m`` is the midpoint between the
    eyes (the combined gaze origin), ``gaze_point_m`` the point looked at and ``gaze_dir`` the
    unit gaze direction in the world. ``fixated`` is the 1-based ball fixated (0 in
    saccades) and ``blink`` whether the eyes are closed.
    """

    t_ns: IntArray
    head: Track
    hand: Track
    eyes_m: FloatArray
    gaze_point_m: FloatArray
    gaze_dir: FloatArray
    fixated: npt.NDArray[np.int16]
    blink: npt.NDArray[np.bool_]


def _gaze_points(plan: SessionPlan, t: FloatArray) -> tuple[FloatArray, npt.NDArray[np.int16]]:
    fx = plan.fixations
    on = np.array([f.t_on_s for f in fx])
    off = np.array([f.t_off_s for f in fx])
    pts = np.array([f.point_m for f in fx])
    k = np.clip(np.searchsorted(on, t, side="right") - 1, 0, len(fx) - 1)
    out = pts[k].copy()
    fixated = np.array([layout.target_index(f.target) + 1 for f in fx], dtype=np.int16)[k]
    # After fixation k ends the gaze is in flight to k + 1 until that one starts.
    nxt = np.minimum(k + 1, len(fx) - 1)
    flying = (t >= off[k]) & (nxt > k)
    if flying.any():
        s = (t[flying] - off[k][flying]) / np.maximum(on[nxt][flying] - off[k][flying], 1e-9)
        out[flying] = pts[k][flying] + (pts[nxt][flying] - pts[k][flying]) * min_jerk(s)[:, None]
        fixated[flying] = 0
    return out, fixated


def _hand_positions(plan: SessionPlan, t: FloatArray) -> FloatArray:
    out = np.repeat(np.asarray(plan.moves[0].p0_m)[None, :], len(t), axis=0)
    for m in plan.moves:
        after = t >= m.t_on_s
        out[after] = m.p1_m
        during = after & (t < m.t_on_s + m.duration_s)
        if during.any():
            out[during] = reach(m.p0_m, m.p1_m, (t[during] - m.t_on_s) / m.duration_s, m.bow_m)
    return out


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], dt: float, tau: float, sigma: float) -> FloatArray:
    """Gaussian noise low-passed with time constant ``tau`` (standard deviation about ``sigma``)."""
    n, k = shape
    white = rng.normal(0.0, sigma * np.sqrt(2.0 * tau / dt), (n, k))
    return first_order_lag(white, dt, tau)


def synthesize(plan: SessionPlan, start_ns: int, seed: int) -> SessionMotion:
    """The true motion of a planned session starting at the reference instant ``start_ns``."""
    who = plan.participant
    rng = np.random.default_rng([seed, who.index, 2])
    t_ns = grid_ns(start_ns, start_ns + round(plan.duration_s * NS_PER_S), TRUTH_RATE_HZ)
    t = (t_ns - start_ns).astype(np.float64) / NS_PER_S
    dt = 1.0 / TRUTH_RATE_HZ
    n = len(t)
    gaze_pt, fixated = _gaze_points(plan, t)
    hand = _hand_positions(plan, t) + _smooth_noise(rng, (n, 3), dt, 0.05, 0.0005)
    shoulder, eyes_rest = np.asarray(layout.SHOULDER_M), np.asarray(layout.EYES_REST_M)
    # Head: towards the gaze with a smaller amplitude and a lag, plus slow sway.
    rel = gaze_pt - eyes_rest
    yaw = np.arctan2(rel[:, 1], rel[:, 0])
    el = np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))
    aim = np.stack([who.head_gain * yaw, who.head_gain * el - np.radians(4.0)], axis=1)
    aim = first_order_lag(aim, dt, who.head_tau_s, who.head_delay_s)
    sway = _smooth_noise(rng, (n, 3), dt, 0.8, np.radians(0.6))
    q_head = Rotation.from_euler("ZYX", np.stack([aim[:, 0], -aim[:, 1], np.zeros(n)], axis=1) + sway).as_quat()
    # Trunk lean: a little forward and down when the hand is far out.
    reach_out = hand - shoulder
    lean = 0.10 * np.stack([reach_out[:, 0] - 0.45, reach_out[:, 1] * 0.5, -(reach_out[:, 0] - 0.45) * 0.3], axis=1)
    lean = first_order_lag(lean, dt, 0.35) + _smooth_noise(rng, (n, 3), dt, 1.0, 0.003)
    rot = Rotation.from_quat(q_head)
    neck = eyes_rest + np.asarray(layout.NECK_IN_HEAD_M) + lean
    eyes = neck - rot.apply(np.asarray(layout.NECK_IN_HEAD_M))
    hmd = eyes + rot.apply(np.asarray(layout.HMD_IN_HEAD_M))
    gaze_dir = gaze_pt - eyes
    gaze_dir /= np.linalg.norm(gaze_dir, axis=1, keepdims=True)
    # Hand tracker axes: X along the hand (pointing away from the shoulder, tilted down 25 deg),
    # Y left, Z out of the back of the hand, rolled 30 deg inwards.
    d = hand - shoulder
    hand_yaw = np.arctan2(d[:, 1], d[:, 0])
    hand_pitch = np.radians(25.0) - 0.5 * np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    wobble = _smooth_noise(rng, (n, 3), dt, 0.3, np.radians(2.0))
    q_hand = Rotation.from_euler(
        "ZYX", np.stack([hand_yaw, hand_pitch, np.full(n, np.radians(-30.0))], axis=1) + wobble
    ).as_quat()
    blink = np.zeros(n, dtype=bool)
    for a, b in plan.blinks:
        blink |= (t >= a) & (t < b)
    q_head = canonical_hemisphere(q_head)
    return SessionMotion(
        t_ns=t_ns,
        head=Track(t_ns, hmd, q_head),
        hand=Track(t_ns, hand, canonical_hemisphere(q_hand)),
        eyes_m=eyes,
        gaze_point_m=gaze_pt,
        gaze_dir=gaze_dir,
        fixated=fixated,
        blink=blink,
    )

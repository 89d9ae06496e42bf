"""A handover session's body and object motion, on the reference clock.

The session is a sequence of the plan's instructions, one at a time, separated by puzzle work.
Each participant's right palm follows minimum-jerk moves (to a LEGO piece and back, to a cup,
carrying it, holding it out, returning to rest); cups stand in their places or move rigidly
with the palm that holds them; the wrist orientation follows the forearm. The result also
lists each participant's *activities* (what they are doing when), which drive the gaze.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.frames import canonical_hemisphere
from gazelog.simulate import scene as S
from gazelog.simulate.kinematics import grid_ns, reach, smooth_noise
from gazelog.simulate.params import SIM_RATE_HZ, HandoverParams
from gazelog.simulate.plan import Action, SessionPlan
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: The palm grasps a cup at mid-height on the side facing the participant, this far from its axis.
GRASP_DISTANCE_M = S.CUP_RADIUS_M + 0.012
GRASP_HEIGHT_M = S.CUP_HEIGHT_M * 0.5


@dataclass(frozen=True)
class Move:
    """A minimum-jerk palm movement from ``p0`` to ``p1`` over ``[t0_ns, t1_ns)``, bent by ``bow``."""

    t0_ns: int
    t1_ns: int
    p0: FloatArray
    p1: FloatArray
    bow: FloatArray | None = None


@dataclass(frozen=True)
class Hold:
    """A cup attached to a participant's palm over ``[t0_ns, t1_ns)``."""

    cup: int
    participant: int
    t0_ns: int
    t1_ns: int


@dataclass(frozen=True)
class Activity:
    """What a participant does over ``[start_ns, stop_ns)``: ``pick_and_place``, ``handover`` or ``reception``.

    ``marks`` holds the phase instants (``grasp``, ``transport``, ``release`` ... in ns) and
    ``cup`` the index in :data:`~gazelog.simulate.scene.CUP_IDS` of the cup concerned;
    ``destination`` is where the cup is put down (the Final Position of pick-and-place).
    """

    kind: str
    start_ns: int
    stop_ns: int
    cup: int
    fill: str
    marks: dict[str, int] = field(default_factory=dict)
    destination: FloatArray | None = None


@dataclass(frozen=True)
class TrialTruth:
    """One cup manipulation as it really happened (the segment of paper II-C and its phases)."""

    index: int
    action: str
    participant: int
    partner: int | None
    fill: str
    cup: str
    start_ns: int
    stop_ns: int
    grasp_ns: int
    release_ns: int
    instruction: int


@dataclass(frozen=True)
class SessionMotion:
    """True motion on a uniform grid ``t_ns``; arrays are indexed ``[time, participant, ...]``."""

    t_ns: IntArray
    palms_m: FloatArray
    wrists_p_m: FloatArray
    wrists_q_xyzw: FloatArray
    heads_base_m: FloatArray
    cups_m: FloatArray
    activities: tuple[tuple[Activity, ...], tuple[Activity, ...]]
    trials: tuple[TrialTruth, ...]
    recording_ns: tuple[int, int]


def _u(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(*lo_hi))


def _ns(seconds: float) -> int:
    return round(seconds * NS_PER_S)


def grasp_point(side: S.Side, cup_base: FloatArray, toward: FloatArray | None = None) -> FloatArray:
    """Where the palm is when it holds a cup standing at ``cup_base``: on the side towards the participant."""
    d = -side.forward if toward is None else toward
    out: FloatArray = cup_base + np.array([0.0, 0.0, GRASP_HEIGHT_M]) + GRASP_DISTANCE_M * d
    return out


class _Builder:
    def __init__(self, plan: SessionPlan, params: HandoverParams, rng: np.random.Generator, start_ns: int) -> None:
        self.plan, self.p, self.rng = plan, params.motion, rng
        self.moves: list[list[Move]] = [[], []]
        self.holds: list[Hold] = []
        self.activities: list[list[Activity]] = [[], []]
        self.trials: list[TrialTruth] = []
        self.palm = [S.SIDES[a].hand_rest for a in (0, 1)]
        self.free_at = [start_ns, start_ns]
        # Cup places: (kind, slot) per cup index; cups 0-2 belong to participant 0, 3-5 to 1.
        self.place: list[tuple[str, int]] = [("start", k % 3) for k in range(6)]
        self.received = [0, 0]

    def move(self, who: int, t0: int, dur_s: float, p1: FloatArray, bow: FloatArray | None = None) -> int:
        t1 = t0 + _ns(dur_s)
        self.moves[who].append(Move(t0, t1, self.palm[who].copy(), p1.copy(), bow))
        self.palm[who] = p1.copy()
        self.free_at[who] = t1
        return t1

    def cup_base(self, cup: int) -> FloatArray:
        kind, slot = self.place[cup]
        owner = cup // 3 if kind != "received" else 1 - cup // 3
        return S.SIDES[owner].slot(kind, slot)

    def puzzle_work(self, who: int, until_ns: int) -> None:
        """Fill the participant's free time until ``until_ns`` with LEGO picks."""
        side = S.SIDES[who]
        t = self.free_at[who]
        while True:
            gap = _ns(_u(self.rng, self.p.puzzle_gap_s))
            reach_s = _u(self.rng, self.p.lego_reach_s)
            if t + gap + _ns(2 * reach_s + 0.4) > until_ns:
                break
            piece = side.lego_pieces()[int(self.rng.integers(9))] + np.array([0.0, 0.0, 0.02])
            t = self.move(who, t + gap, reach_s, piece)
            t = self.move(who, t + _ns(0.3), reach_s, side.hand_rest)
        self.free_at[who] = max(self.free_at[who], t)

    def pick_and_place(self, who: int, fill: str, t_start: int, instruction: int) -> int:
        side, p, rng = S.SIDES[who], self.p, self.rng
        cup = who * 3 + S.CUP_FILLS.index(fill)
        kind, slot = self.place[cup]
        dest_kind = "final" if kind == "start" else "start"
        src, dst = self.cup_base(cup), side.slot(dest_kind, slot)
        t_reach = t_start + _ns(_u(rng, p.eye_hand_lead_s))
        t_grasp = self.move(who, t_reach, _u(rng, p.reach_s), grasp_point(side, src))
        t_transport = t_grasp + _ns(_u(rng, p.grasp_s))
        slow = p.fill_slowdown[fill]
        arc = np.array([0.0, 0.0, p.transport_arc_m * p.fill_arc[fill]])
        t_release = self.move(who, t_transport, _u(rng, p.transport_s) * slow, grasp_point(side, dst), arc)
        t_stop = t_release + _ns(_u(rng, p.release_s))
        self.holds.append(Hold(cup, who, t_grasp, t_release))
        self.place[cup] = (dest_kind, slot)
        self.move(who, t_stop, _u(rng, p.return_s), side.hand_rest)
        marks = {"grasp": t_grasp, "transport": t_transport, "release": t_release}
        self.activities[who].append(Activity("pick_and_place", t_start, t_stop, cup, fill, marks, dst))
        self.trials.append(
            TrialTruth(
                0, "pick_and_place", who, None, fill, S.CUP_IDS[cup], t_start, t_stop, t_grasp, t_release, instruction
            )
        )
        return max(self.free_at)

    def handover(self, giver: int, fill: str, t_start: int, instruction: int) -> int:
        rx = 1 - giver
        gs, rs, p, rng = S.SIDES[giver], S.SIDES[rx], self.p, self.rng
        cup = giver * 3 + S.CUP_FILLS.index(fill)
        src = self.cup_base(cup)
        meet_base = gs.handover_point - np.array([0.0, 0.0, GRASP_HEIGHT_M]) - GRASP_DISTANCE_M * gs.forward
        t_reach = t_start + _ns(_u(rng, p.eye_hand_lead_s))
        t_grasp = self.move(giver, t_reach, _u(rng, p.reach_s), grasp_point(gs, src))
        t_transport = t_grasp + _ns(_u(rng, p.grasp_s))
        slow = p.fill_slowdown[fill]
        arc = np.array([0.0, 0.0, 0.5 * p.transport_arc_m * p.fill_arc[fill]])
        t_held_out = self.move(giver, t_transport, _u(rng, p.transport_s) * slow, grasp_point(gs, meet_base), arc)
        # The receiver reacts to the transport and reaches the cup's far side just after it stops.
        t_rx = max(t_transport + _ns(_u(rng, p.receiver_reaction_s)), self.free_at[rx])
        t_meet = max(t_held_out + _ns(_u(rng, p.receiver_arrival_s)), t_rx + _ns(p.reach_min_s))
        rx_grasp = grasp_point(rs, meet_base, toward=gs.forward)
        self.move(rx, t_rx, (t_meet - t_rx) / NS_PER_S, rx_grasp)
        t_release = t_meet + _ns(_u(rng, p.joint_hold_s))
        t_stop = t_release + _ns(_u(rng, p.release_s))
        self.move(giver, t_stop, _u(rng, p.return_s), gs.hand_rest)
        # The receiver puts the cup down on their far right and goes back to the puzzle.
        slot = self.received[rx]
        self.received[rx] += 1
        self.place[cup] = ("received", slot)
        dst = rs.slot("received", slot)
        rx_t_move = t_release + _ns(_u(rng, p.receiver_carry_delay_s))
        rx_release = self.move(rx, rx_t_move, _u(rng, p.transport_s) * slow, grasp_point(rs, dst), arc)
        rx_stop = rx_release + _ns(_u(rng, p.release_s))
        self.move(rx, rx_stop, _u(rng, p.return_s), rs.hand_rest)
        self.holds.append(Hold(cup, giver, t_grasp, t_release))
        self.holds.append(Hold(cup, rx, t_release, rx_release))
        g_marks = {
            "grasp": t_grasp,
            "transport": t_transport,
            "held_out": t_held_out,
            "meet": t_meet,
            "release": t_release,
        }
        self.activities[giver].append(Activity("handover", t_start, t_stop, cup, fill, g_marks, None))
        rx_start = t_rx - _ns(0.3)
        r_marks = {"meet": t_meet, "grasp": t_meet, "transport": rx_t_move, "release": rx_release}
        self.activities[rx].append(Activity("reception", rx_start, rx_stop, cup, fill, r_marks, dst))
        cid = S.CUP_IDS[cup]
        self.trials.append(
            TrialTruth(0, "handover", giver, rx, fill, cid, t_start, t_stop, t_grasp, t_release, instruction)
        )
        self.trials.append(
            TrialTruth(0, "reception", rx, giver, fill, cid, rx_start, rx_stop, t_meet, rx_release, instruction)
        )
        return max(self.free_at)


def _palm_track(moves: list[Move], rest: FloatArray, t: IntArray) -> FloatArray:
    out = np.repeat(rest[None, :], len(t), axis=0)
    for k, mv in enumerate(moves):
        i0, i1 = np.searchsorted(t, [mv.t0_ns, mv.t1_ns])
        s = (t[i0:i1] - mv.t0_ns) / max(mv.t1_ns - mv.t0_ns, 1)
        out[i0:i1] = reach(mv.p0, mv.p1, s, mv.bow)
        stop = np.searchsorted(t, moves[k + 1].t0_ns) if k + 1 < len(moves) else len(t)
        out[i1:stop] = mv.p1
    return out


def _wrist(palms: FloatArray, side: S.Side, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    x = palms - side.shoulder
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    up = np.array([0.0, 0.0, 1.0])
    z = up - (x @ up)[:, None] * x
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    y = np.cross(z, x)
    base = Rotation.from_matrix(np.stack([x, y, z], axis=2))
    # Pronation and wrist flexion wander a little (radians).
    wobble = Rotation.from_rotvec(smooth_noise(rng, len(palms), 3, 0.05, 121))
    rot = base * wobble
    q = canonical_hemisphere(rot.as_quat())
    p = palms - rot.apply(np.array(S.PALM_OFFSET_M))
    return p, q


def build_motion(
    plan: SessionPlan,
    params: HandoverParams,
    rng: np.random.Generator,
    start_ns: int,
    *,
    pad_before_ns: int = 0,
    pad_after_ns: int = 0,
) -> SessionMotion:
    """Simulate the session's motion.

    ``start_ns`` is when the Pupil recordings start (reference clock); the returned grid also
    covers ``pad_before_ns`` before and ``pad_after_ns`` after the recordings (the motion-capture
    take is longer), with the participants at rest.
    """
    b = _Builder(plan, params, rng, start_ns + _ns(2.0))
    t = start_ns + _ns(3.0)
    for ins in plan.instructions:
        actor = ins.actor
        for who in (0, 1):
            b.puzzle_work(who, t)
        # The actor picks the LEGO piece hiding the instruction and reads it.
        side = S.SIDES[actor]
        t_pick = max(b.free_at[actor], t)
        piece = side.lego_pieces()[int(rng.integers(9))] + np.array([0.0, 0.0, 0.02])
        t_read = b.move(actor, t_pick, _u(rng, params.motion.lego_reach_s), piece)
        t_seg = t_read + _ns(_u(rng, params.motion.read_instruction_s))
        b.move(actor, t_read + _ns(0.2), 0.6, side.hand_rest)
        t_seg = max(t_seg, b.free_at[actor])
        if ins.action is Action.PICK_AND_PLACE:
            end = b.pick_and_place(actor, ins.fill, t_seg, ins.index)
        else:
            end = b.handover(actor, ins.fill, t_seg, ins.index)
        t = end + _ns(_u(rng, params.motion.puzzle_gap_s))
    stop_ns = t + _ns(3.0)
    for who in (0, 1):
        b.puzzle_work(who, stop_ns)
    grid = grid_ns(start_ns - pad_before_ns, stop_ns + pad_after_ns + _ns(0.5), SIM_RATE_HZ)
    palms = np.stack(
        [
            _palm_track(b.moves[w], S.SIDES[w].hand_rest, grid) + smooth_noise(rng, len(grid), 3, 0.0015, 25)
            for w in (0, 1)
        ],
        axis=1,
    )
    wrists = [_wrist(palms[:, w], S.SIDES[w], rng) for w in (0, 1)]
    cups = np.stack(
        [np.repeat(S.SIDES[c // 3].slot("start", c % 3)[None, :], len(grid), axis=0) for c in range(6)], axis=1
    )
    for h in sorted(b.holds, key=lambda h: h.t0_ns):
        i0, i1 = np.searchsorted(grid, [h.t0_ns, h.t1_ns])
        offset = cups[i0, h.cup] - palms[i0, h.participant]
        cups[i0:i1, h.cup] = palms[i0:i1, h.participant] + offset
        cups[i1:, h.cup] = cups[i1 - 1, h.cup] if i1 > i0 else cups[i0, h.cup]
    heads = np.stack(
        [
            S.SIDES[w].eyes
            + params.motion.head_lean * (palms[:, w] - S.SIDES[w].hand_rest) * np.array([1.0, 1.0, 0.3])
            + smooth_noise(rng, len(grid), 3, params.motion.head_sway_m, 241)
            for w in (0, 1)
        ],
        axis=1,
    )
    trials = tuple(
        TrialTruth(
            i + 1,
            tr.action,
            tr.participant,
            tr.partner,
            tr.fill,
            tr.cup,
            tr.start_ns,
            tr.stop_ns,
            tr.grasp_ns,
            tr.release_ns,
            tr.instruction,
        )
        for i, tr in enumerate(sorted(b.trials, key=lambda tr: tr.start_ns))
    )
    return SessionMotion(
        t_ns=grid,
        palms_m=palms,
        wrists_p_m=np.stack([w[0] for w in wrists], axis=1),
        wrists_q_xyzw=np.stack([w[1] for w in wrists], axis=1),
        heads_base_m=heads,
        cups_m=cups,
        activities=(tuple(b.activities[0]), tuple(b.activities[1])),
        trials=trials,
        recording_ns=(start_ns, stop_ns),
    )

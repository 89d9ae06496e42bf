"""Where each participant looks: a phase- and condition-dependent semi-Markov process over the cues.

A fixation's cue is drawn from weights that depend on what the participant is doing (puzzle
work, watching the partner, pick-and-place, handing over, receiving) and, in a handover, on
the normalised time and the cup's fill level (:class:`~gazelog.simulate.params.HandoverGaze`).
Its duration is gamma distributed; saccades between fixations last by the main sequence.
Every action starts with a fixation of the cup (the segment start of paper II-C). The gaze
point follows the fixated object while it moves (smooth pursuit) with fixational jitter;
blinks mark samples as No Gaze.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.cues import GazeCue
from gazelog.simulate import scene as S
from gazelog.simulate.handover_motion import Activity, SessionMotion
from gazelog.simulate.kinematics import min_jerk, smooth_noise
from gazelog.simulate.params import HandoverParams

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

CUES = tuple(GazeCue)
CUE_CODE = {c: i for i, c in enumerate(CUES)}


@dataclass(frozen=True)
class Target:
    """A fixated thing: ``kind`` cup | palm | face | point, an index (cup or participant) and an offset.

    Offsets are in world axes (metres) except for ``face``, where they are in the head frame.
    """

    kind: str
    index: int
    offset: tuple[float, float, float]
    name: str


@dataclass(frozen=True)
class Fixation:
    start_ns: int
    stop_ns: int
    cue: GazeCue
    target: Target


@dataclass(frozen=True)
class GazeTruth:
    """One participant's true gaze on the motion grid.

    ``cue`` holds codes into :data:`CUES` with blinks as No Gaze; ``fixation`` the index into
    ``fixations`` (-1 during saccades); ``blink`` the blink mask.
    """

    fixations: tuple[Fixation, ...]
    fixation: npt.NDArray[np.int32]
    cue: npt.NDArray[np.int8]
    blink: npt.NDArray[np.bool_]
    jitter_rad: FloatArray


def _choose(rng: np.random.Generator, weights: dict[GazeCue, float]) -> GazeCue:
    cues = list(weights)
    w = np.array([max(weights[c], 0.0) for c in cues])
    return cues[int(rng.choice(len(cues), p=w / w.sum()))]


def handover_weights(params: HandoverParams, fill: str, tau: float) -> dict[GazeCue, float]:
    """Cue weights of the giver at normalised handover time ``tau`` (see HandoverGaze)."""
    h = params.handover_gaze
    vm = h.visuomotor_end[fill]
    ramp = float(np.clip((tau - vm) / 0.08, 0.0, 1.0))
    face = h.face_amplitude[fill] * float(np.exp(-0.5 * ((tau - h.face_centre[fill]) / h.face_width[fill]) ** 2)) * ramp
    other_hand = h.other_hand_start[fill] + h.other_hand_slope[fill] * tau
    own = h.own_hand if tau < 0.4 else 0.0
    rest = face + other_hand + own + h.other_cup + h.outlier
    return {
        GazeCue.CUP: max(1.0 - rest, 0.05),
        GazeCue.OWN_HAND: own,
        GazeCue.FACE: face,
        GazeCue.OTHER_HAND: other_hand,
        GazeCue.OTHER_CUP: h.other_cup,
        GazeCue.OUTLIER: h.outlier,
    }


def _active(acts: tuple[Activity, ...], t: int) -> Activity | None:
    for a in acts:
        if a.start_ns <= t < a.stop_ns:
            return a
    return None


class _Process:
    def __init__(self, who: int, motion: SessionMotion, params: HandoverParams, rng: np.random.Generator) -> None:
        self.who, self.m, self.p, self.rng = who, motion, params, rng
        self.side = S.SIDES[who]
        self.partner = 1 - who

    def weights(self, t: int) -> tuple[dict[GazeCue, float], Activity | None, Activity | None]:
        mine = _active(self.m.activities[self.who], t)
        theirs = _active(self.m.activities[self.partner], t)
        ag = self.p.activity_gaze
        if mine is None:
            return dict(ag.watching_partner if theirs is not None else ag.puzzle), None, theirs
        if mine.kind == "handover":
            tau = (t - mine.start_ns) / (mine.stop_ns - mine.start_ns)
            return handover_weights(self.p, mine.fill, tau), mine, theirs
        if mine.kind == "pick_and_place":
            if t < mine.marks["transport"]:
                return dict(ag.pnp_early), mine, theirs
            if t < mine.marks["release"] - 250_000_000:
                return dict(ag.pnp_transport), mine, theirs
            return dict(ag.pnp_place), mine, theirs
        return dict(ag.reception_before if t < mine.marks["meet"] else ag.reception_after), mine, theirs

    def _spread(self, size_m: float) -> tuple[float, float, float]:
        v = self.rng.normal(size=3) * size_m * self.p.gaze.target_spread
        return (float(v[0]), float(v[1]), float(v[2]))

    def target(self, cue: GazeCue, mine: Activity | None, theirs: Activity | None) -> Target:
        rng, w, o = self.rng, self.who, self.partner
        if cue is GazeCue.CUP:
            cup = mine.cup if mine is not None else w * 3 + int(rng.integers(3))
            return Target("cup", cup, self._spread(S.CUP_RADIUS_M * 0.6), S.CUP_IDS[cup])
        if cue is GazeCue.OTHER_CUP:
            cup = theirs.cup if theirs is not None else o * 3 + int(rng.integers(3))
            return Target("cup", cup, self._spread(S.CUP_RADIUS_M * 0.6), S.CUP_IDS[cup])
        if cue is GazeCue.OWN_HAND:
            return Target("palm", w, self._spread(0.03), f"p{w + 1}_hand")
        if cue is GazeCue.OTHER_HAND:
            return Target("palm", o, self._spread(0.03), f"p{o + 1}_hand")
        if cue is GazeCue.FACE:
            return Target("face", o, self._spread(0.035), f"p{o + 1}_face")
        if cue is GazeCue.PUZZLE:
            piece = self.side.lego_pieces()[int(rng.integers(9))]
            return Target("point", -1, tuple(piece + np.array(self._spread(0.01))), f"p{w + 1}_puzzle")
        if cue is GazeCue.FINAL_POSITION:
            dst = mine.destination if mine is not None and mine.destination is not None else None
            if dst is None:
                dst = self.side.slot("final", int(rng.integers(3)))
            point = dst + np.array([0.0, 0.0, 0.01]) + np.array(self._spread(0.04)) * np.array([1.0, 1.0, 0.0])
            return Target("point", -1, tuple(point), f"p{w + 1}_final_position")
        return Target("point", -1, tuple(self.outlier_point()), "surroundings")

    def outlier_point(self) -> FloatArray:
        """A point on the room's walls, well away from the table and the partner."""
        rng = self.rng
        gp = self.p.gaze
        yaw = float(rng.choice([-1.0, 1.0]) * np.radians(rng.uniform(*gp.outlier_yaw_deg)))
        pitch = float(np.radians(rng.uniform(*gp.outlier_pitch_deg)))
        fwd = Rotation.from_euler("z", self.side.yaw_rad + yaw).apply([np.cos(pitch), 0.0, np.sin(pitch)])
        origin = self.side.eyes
        limits = np.array([S.ROOM_HALF_DEPTH_M, S.ROOM_HALF_WIDTH_M])
        with np.errstate(divide="ignore"):
            t_xy = np.where(fwd[:2] != 0, (np.sign(fwd[:2]) * limits - origin[:2]) / fwd[:2], np.inf)
            t_z = (S.ROOM_HEIGHT_M - origin[2]) / fwd[2] if fwd[2] > 0 else np.inf
        out: FloatArray = origin + float(min(t_xy.min(), t_z)) * 0.98 * fwd
        return out

    def run(self) -> GazeTruth:
        m, gp = self.m, self.p.gaze
        t_grid = m.t_ns
        forced = sorted(
            (a.start_ns, GazeCue.OTHER_CUP if a.kind == "reception" else GazeCue.CUP) for a in m.activities[self.who]
        )
        fixations: list[Fixation] = []
        t = int(t_grid[0])
        end = int(t_grid[-1])
        prev_point = self.side.puzzle_centre
        k_forced = 0
        while t < end:
            if k_forced < len(forced) and forced[k_forced][0] <= t + 30_000_000:
                t, cue = max(t, forced[k_forced][0]), forced[k_forced][1]
                _, mine, theirs = self.weights(t)
                k_forced += 1
            else:
                w, mine, theirs = self.weights(t)
                cue = _choose(self.rng, w)
            tgt = self.target(cue, mine, theirs)
            mean = gp.dwell_mean_s[cue]
            dwell = int(self.rng.gamma(gp.dwell_shape, mean / gp.dwell_shape) * 1e9)
            stop = min(t + max(dwell, int(gp.min_fixation_s * 1e9)), end)
            if k_forced < len(forced) and forced[k_forced][0] < stop:
                stop = max(forced[k_forced][0] - 45_000_000, t + 30_000_000)
            fixations.append(Fixation(t, stop, cue, tgt))
            point = self.point_at(tgt, stop)
            amp = _angle_deg(prev_point - self.side.eyes, point - self.side.eyes)
            prev_point = point
            t = stop + int((gp.saccade_base_s + gp.saccade_per_deg_s * amp) * 1e9)
        return self._arrays(fixations)

    def point_at(self, tgt: Target, t: int) -> FloatArray:
        i = int(np.clip(np.searchsorted(self.m.t_ns, t), 0, len(self.m.t_ns) - 1))
        out: FloatArray = target_points(tgt, self.m, slice(i, i + 1), None)[0]
        return out

    def _arrays(self, fixations: list[Fixation]) -> GazeTruth:
        t = self.m.t_ns
        n = len(t)
        fix = np.full(n, -1, dtype=np.int32)
        cue = np.zeros(n, dtype=np.int8)
        starts = np.array([f.start_ns for f in fixations])
        stops = np.array([f.stop_ns for f in fixations])
        i0 = np.searchsorted(t, starts)
        i1 = np.searchsorted(t, stops)
        for k in range(len(fixations)):
            fix[i0[k] : i1[k]] = k
            # Saccade samples carry the cue of the fixation they lead to.
            prev_end = i1[k - 1] if k else 0
            cue[prev_end : i1[k]] = CUE_CODE[fixations[k].cue]
        cue[i1[-1] :] = CUE_CODE[fixations[-1].cue]
        blink = np.zeros(n, dtype=bool)
        gp = self.p.gaze
        active = np.zeros(n, dtype=bool)
        for a in self.m.activities[self.who]:
            active[np.searchsorted(t, a.start_ns) : np.searchsorted(t, a.stop_ns)] = True
        dt_s = float(np.median(np.diff(t))) / 1e9
        rate = np.where(active, gp.blink_rate_active_hz, gp.blink_rate_hz)
        for b0 in np.flatnonzero(self.rng.random(n) < rate * dt_s):
            blink[b0 : b0 + int(self.rng.uniform(*gp.blink_s) / dt_s)] = True
        cue[blink] = CUE_CODE[GazeCue.NO_GAZE]
        jitter = smooth_noise(self.rng, n, 3, float(np.radians(gp.jitter_deg)), 13)
        return GazeTruth(tuple(fixations), fix, cue, blink, jitter)


def _angle_deg(a: FloatArray, b: FloatArray) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def target_points(tgt: Target, m: SessionMotion, sl: slice, heads_q: FloatArray | None) -> FloatArray:
    """World positions of a target over the grid slice ``sl``.

    Faces are placed with the partner's head orientation ``heads_q`` (n, 2, 4) when known,
    else with the partner's resting heading (a first pass, before head orientations exist).
    """
    off = np.asarray(tgt.offset, dtype=np.float64)
    if tgt.kind == "cup":
        out: FloatArray = m.cups_m[sl, tgt.index] + np.array([0.0, 0.0, S.CUP_HEIGHT_M * 0.55]) + off
        return out
    if tgt.kind == "palm":
        out = m.palms_m[sl, tgt.index] + off
        return out
    if tgt.kind == "face":
        local = np.asarray(S.FACE_OFFSET_M) + off
        head = m.heads_base_m[sl, tgt.index]
        if heads_q is None:
            rot = Rotation.from_euler("z", S.SIDES[tgt.index].yaw_rad)
            out = head + rot.apply(local)
        else:
            out = head + Rotation.from_quat(heads_q[sl, tgt.index]).apply(local)
        return out
    n = len(m.t_ns[sl])
    return np.repeat(off[None, :], n, axis=0)


def gaze_points(truth: GazeTruth, who: int, m: SessionMotion, heads_q: FloatArray | None) -> FloatArray:
    """The true point of regard (n, 3) on the grid: fixated targets, saccades between them, jitter."""
    n = len(m.t_ns)
    out = np.empty((n, 3))
    fx = truth.fixations
    i0 = np.searchsorted(m.t_ns, [f.start_ns for f in fx])
    i1 = np.searchsorted(m.t_ns, [f.stop_ns for f in fx])
    ends = []
    for k, f in enumerate(fx):
        pts = target_points(f.target, m, slice(i0[k], max(i1[k], i0[k] + 1)), heads_q)
        out[i0[k] : i1[k]] = pts[: i1[k] - i0[k]]
        ends.append((pts[0], pts[-1]))
    out[: i0[0]] = ends[0][0]
    for k in range(len(fx)):
        a = i1[k]
        b = i0[k + 1] if k + 1 < len(fx) else n
        if b > a:
            s = (np.arange(a, b) - a + 1) / (b - a + 1)
            nxt = ends[k + 1][0] if k + 1 < len(fx) else ends[k][1]
            out[a:b] = ends[k][1] + (nxt - ends[k][1]) * min_jerk(s)[:, None]
    # Fixational jitter: small rotations about the eyes, scaled by the viewing distance.
    eyes = m.heads_base_m[:, who]
    d = out - eyes
    dist = np.linalg.norm(d, axis=1, keepdims=True)
    jit = truth.jitter_rad - (np.sum(truth.jitter_rad * d, axis=1, keepdims=True) / dist**2) * d
    result: FloatArray = out + jit * dist
    return result


def simulate_gaze(who: int, motion: SessionMotion, params: HandoverParams, rng: np.random.Generator) -> GazeTruth:
    return _Process(who, motion, params, rng).run()

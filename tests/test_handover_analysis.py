"""The handover analysis of paper 000 on hand-built inputs: segmentation of cup manipulations,
cue shares (Table I, Fig. 2), statistics, cue and head evolution (Figs. 3, 4) and the findings.

Every input is built here (frames at 30 Hz, hand tracks at 120 Hz, int64 ns times) so that the
expected values are worked out from the construction, not read back from the code.
"""

from __future__ import annotations

import math
import statistics as pystats
from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt
import pandas as pd
import pytest

from gazelog.analysis import paper000 as P
from gazelog.analysis import stats
from gazelog.analysis.cue_shares import (
    CONDITIONS,
    durations,
    fig2_summary,
    segment_table,
    statistics,
    statistics_markdown,
    table_i,
)
from gazelog.analysis.evolution import bell, cue_evolution, eye_head_lead, head_evolution, window_share
from gazelog.analysis.handover_data import HandoverData, SegmentCues, head_at, rotation_since_deg
from gazelog.analysis.handover_findings import findings
from gazelog.analysis.segments import (
    CUP_CUES,
    Action,
    Bound,
    CarryEvent,
    FrameCues,
    Segment,
    cup_runs,
    fixation_start,
    hand_release,
    move_onsets,
    reach_onset,
    segment_carries,
    segment_trials,
)
from gazelog.annotate.streams import PoseTrack, TrialSpan
from gazelog.cues import GazeCue
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

T0 = 1_700_000_000 * NS_PER_S
#: World-video frames at 30 Hz.
FRAME_NS = 33_333_333
FRAME_MS = FRAME_NS / 1e6
MS = 1_000_000
MOCAP_HZ = 120.0
REST = (0.3, 0.0, 0.8)
HANDOVER_CUES = CUP_CUES[Action.HANDOVER]
RECEPTION_CUES = CUP_CUES[Action.RECEPTION]

CUP = GazeCue.CUP.value
OWN = GazeCue.OWN_HAND.value
FACE = GazeCue.FACE.value
HAND = GazeCue.OTHER_HAND.value
OTHER_CUP = GazeCue.OTHER_CUP.value
PUZZLE = GazeCue.PUZZLE.value
OUTLIER = GazeCue.OUTLIER.value
NO_GAZE = GazeCue.NO_GAZE.value


# -- builders ------------------------------------------------------------------------------
def _seq(*parts: tuple[str, int]) -> list[str]:
    """Run-length cues: ``_seq((CUP, 3), (FACE, 2))`` is five frames."""
    return [cue for cue, n in parts for _ in range(n)]


def _frames(cues: Sequence[str], start_ns: int = T0) -> FrameCues:
    t = start_ns + np.arange(len(cues), dtype=np.int64) * FRAME_NS
    return FrameCues(t, np.array(cues, dtype=np.str_))


def _min_jerk(s: FloatArray) -> FloatArray:
    s = np.clip(s, 0.0, 1.0)
    out: FloatArray = 10 * s**3 - 15 * s**4 + 6 * s**5
    return out


def _hand(
    moves: Sequence[tuple[int, float, float]] = (), *, start_ns: int = T0, seconds: float = 6.0, seed: int = 0
) -> PoseTrack:
    """A wrist at 120 Hz resting at :data:`REST` (±0.5 mm noise) with minimum-jerk moves along x,
    each ``(start_ns, distance_m, duration_s)``."""
    n = int(seconds * MOCAP_HZ)
    t = start_ns + np.rint(np.arange(n) * NS_PER_S / MOCAP_HZ).astype(np.int64)
    pos = np.tile(np.array(REST), (n, 1))
    for t_move, dist, dur in moves:
        pos[:, 0] += dist * _min_jerk((t - t_move) / (dur * NS_PER_S))
    pos += np.random.default_rng(seed).uniform(-5e-4, 5e-4, size=(n, 3))
    return PoseTrack(t, pos, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))


def _yaw_q(deg: npt.ArrayLike) -> FloatArray:
    """Quaternions (x, y, z, w) of rotations by ``deg`` about z."""
    half = np.radians(np.asarray(deg, dtype=np.float64)) / 2
    out: FloatArray = np.column_stack([np.zeros_like(half), np.zeros_like(half), np.sin(half), np.cos(half)])
    return out


def _sc(
    cues: Sequence[str],
    *,
    condition: str = "full",
    participant: str = "p1",
    action: Action = Action.HANDOVER,
    start_ns: int = T0,
    duration_ns: int | None = None,
    head_q: FloatArray | None = None,
    trial_id: str = "t",
) -> SegmentCues:
    """A segment with one frame every 33.3 ms from its start; head rotation since the start."""
    n = len(cues)
    t = start_ns + np.arange(n, dtype=np.int64) * FRAME_NS
    stop = start_ns + (n * FRAME_NS if duration_ns is None else duration_ns)
    seg = Segment("s01", participant, action, condition, "cup_a", trial_id, start_ns, stop, Bound.LABELS, Bound.HAND)
    q = np.full((n, 4), np.nan) if head_q is None else head_q
    deg = rotation_since_deg(q, q[0]) if n else np.empty(0)
    return SegmentCues(seg, t, np.array(cues, dtype=np.str_), deg, q)


def _data(*segments: SegmentCues) -> HandoverData:
    return HandoverData("synthetic", "truth", tuple(segments))


# -- cup_runs ------------------------------------------------------------------------------
# Frames: puzzle 0-2, cup 3-7, no_gaze 8-10 (100 ms: bridged), cup 11-14, face 15-16 (ends the run),
# cup 17-19, no_gaze 20-31 (400 ms: splits the run), cup 32-33.
RUNS_SEQ = _seq((PUZZLE, 3), (CUP, 5), (NO_GAZE, 3), (CUP, 4), (FACE, 2), (CUP, 3), (NO_GAZE, 12), (CUP, 2))


def test_cup_runs_bridge_short_blanks_split_on_long_blanks_and_other_cues() -> None:
    f = _frames(RUNS_SEQ)
    t = f.t_ns
    assert cup_runs(f, HANDOVER_CUES) == [(t[3], t[14]), (t[17], t[19]), (t[32], t[33])]


def test_cup_runs_own_hand_counts_and_outlier_is_a_blank() -> None:
    f = _frames(_seq((FACE, 1), (CUP, 2), (OUTLIER, 2), (OWN, 3), (HAND, 1)))
    assert cup_runs(f, HANDOVER_CUES) == [(f.t_ns[1], f.t_ns[7])]


@pytest.mark.parametrize(("blanks", "n_runs"), [(9, 1), (10, 2)])
def test_cup_runs_bridge_limit_is_300_ms(blanks: int, n_runs: int) -> None:
    # 9 blank frames: the next cup frame is 9 x 33.33 ms = 299.99 ms after the first blank (bridged);
    # 10 blank frames: 333 ms (split).
    f = _frames(_seq((CUP, 2), (NO_GAZE, blanks), (CUP, 2)))
    assert len(cup_runs(f, HANDOVER_CUES)) == n_runs


def test_cup_runs_trailing_blanks_do_not_extend_a_run() -> None:
    f = _frames(_seq((CUP, 4), (NO_GAZE, 3), (FACE, 1), (NO_GAZE, 2)))
    assert cup_runs(f, HANDOVER_CUES) == [(f.t_ns[0], f.t_ns[3])]
    f = _frames(_seq((CUP, 4), (NO_GAZE, 20)))
    assert cup_runs(f, HANDOVER_CUES) == [(f.t_ns[0], f.t_ns[3])]


def test_cup_runs_reception_cues_and_empty_frames() -> None:
    f = _frames(_seq((CUP, 2), (OTHER_CUP, 3), (OWN, 2)))
    assert cup_runs(f, RECEPTION_CUES) == [(f.t_ns[0], f.t_ns[4])]
    assert cup_runs(f, HANDOVER_CUES) == [(f.t_ns[0], f.t_ns[1]), (f.t_ns[5], f.t_ns[6])]
    assert cup_runs(_frames([]), HANDOVER_CUES) == []


# -- fixation_start ------------------------------------------------------------------------
def test_fixation_start_last_run_before_the_anchor_wins() -> None:
    f = _frames(RUNS_SEQ)
    t = f.t_ns
    # Runs start at t3, t17, t32; at t20 both t3 and t17 are within the 2 s before: the later one.
    assert fixation_start(f, HANDOVER_CUES, int(t[20])) == t[17]
    # A run starting exactly at the anchor is "before".
    assert fixation_start(f, HANDOVER_CUES, int(t[17])) == t[17]
    # A run before beats a closer one after.
    assert fixation_start(f, HANDOVER_CUES, int(t[16])) == t[3]


def test_fixation_start_first_run_just_after_when_none_before() -> None:
    f = _frames(RUNS_SEQ)
    t = f.t_ns
    assert fixation_start(f, HANDOVER_CUES, int(t[3]) - 1) == t[3]
    # The first run after is 1.5 s away: beyond the 1 s look-ahead.
    assert fixation_start(f, HANDOVER_CUES, int(t[3]) - 3 * NS_PER_S // 2) is None


def test_fixation_start_ignores_runs_older_than_the_lookback() -> None:
    # A cup run at 0-0.3 s, then the face for 4 s; anchored at 2.5 s the run began 2.5 s before.
    f = _frames(_seq((CUP, 10), (FACE, 120)))
    assert fixation_start(f, HANDOVER_CUES, T0 + 5 * NS_PER_S // 2) is None
    assert fixation_start(f, HANDOVER_CUES, T0 + 19 * NS_PER_S // 10) == T0
    assert fixation_start(_frames(_seq((FACE, 50))), HANDOVER_CUES, T0 + NS_PER_S) is None


# -- hand_release --------------------------------------------------------------------------
def test_hand_release_finds_a_withdrawal_within_50_ms() -> None:
    move = T0 + 2 * NS_PER_S
    track = _hand([(move, 0.3, 0.6)])
    released = hand_release(track, move - 150 * MS)
    assert released is not None
    # A minimum-jerk move's 100 ms speed passes the rest speed ~35 ms after its onset.
    assert move <= released <= move + 50 * MS


def test_hand_release_skips_the_motion_of_the_carry_itself() -> None:
    # The hand carries the cup 0.4 m over 1 s (0.5-1.5 s), rests, and withdraws at 2.5 s; asked at
    # 1.4 s (still moving fast) the departure is the withdrawal, not the end of the carry.
    move = T0 + 5 * NS_PER_S // 2
    track = _hand([(T0 + NS_PER_S // 2, 0.4, 1.0), (move, -0.3, 0.6)])
    released = hand_release(track, T0 + 14 * NS_PER_S // 10)
    assert released is not None
    assert move <= released <= move + 50 * MS


def test_hand_release_none_without_a_departure() -> None:
    assert hand_release(_hand(), T0 + 2 * NS_PER_S) is None
    assert hand_release(None, T0) is None
    short = _hand(seconds=2 / MOCAP_HZ)
    assert hand_release(short, T0) is None
    # The withdrawal 2 s after the carry's end: outside the 1.5 s search.
    move = T0 + 4 * NS_PER_S
    assert hand_release(_hand([(move, 0.3, 0.6)]), move - 2 * NS_PER_S) is None


def test_reach_onset_is_the_move_before_the_grasp_not_the_carry() -> None:
    # Reach 0.8 s from 1.0 s, hold the cup 0.4 s, carry it away from 2.2 s.
    reach, carry = T0 + NS_PER_S, T0 + 22 * NS_PER_S // 10
    track = _hand([(reach, 0.3, 0.8), (carry, 0.3, 0.8)])
    onset = reach_onset(track, carry)
    assert onset is not None
    # A 0.8 s minimum-jerk move's 100 ms speed passes the rest speed ~60 ms after its onset.
    assert reach <= onset <= reach + 80 * MS
    moves = move_onsets(track)
    assert len(moves) == 2
    assert (moves[:, 0] >= moves[:, 1]).all()  # the crossing comes after the onset it is dated back to
    assert reach_onset(track, reach) is None  # nothing before the first move
    assert reach_onset(None, carry) is None


# -- segment_trials ------------------------------------------------------------------------
TRIAL_START = T0 + 5 * NS_PER_S
TRIAL_STOP = TRIAL_START + 3 * NS_PER_S
FRAMES_FROM = T0 + 3 * NS_PER_S
#: The cup run starts 0.4 s before the (late) hotkey: frame 48 of frames from 3 s (1.6 s / 33.3 ms).
RUN_FRAME = 48
CARRY = CarryEvent("cup_full", "p1", TRIAL_START + NS_PER_S // 2, TRIAL_START + 2 * NS_PER_S, put_down=False)
WITHDRAW = TRIAL_START + 23 * NS_PER_S // 10


def _trial(action: str = "handover", trial_id: str = "p1-t001") -> TrialSpan:
    return TrialSpan(trial_id, action, "full", "cup_full", TRIAL_START, TRIAL_STOP)


def _trial_frames(cue: str = CUP) -> FrameCues:
    return _frames(_seq((FACE, RUN_FRAME), (cue, 60), (HAND, 30), (FACE, 72)), FRAMES_FROM)


def test_segment_trials_start_on_the_labels_stop_on_the_hand() -> None:
    frames = _trial_frames()
    hand = _hand([(WITHDRAW, 0.3, 0.6)], start_ns=T0, seconds=12.0)
    (seg,) = segment_trials("s01", {"p1": [_trial()]}, [CARRY], {"p1": frames}, {"p1": hand})
    assert seg.start_ns == frames.t_ns[RUN_FRAME]
    assert seg.start_ns == pytest.approx(TRIAL_START - 400 * MS, abs=FRAME_NS)
    assert seg.start_from is Bound.LABELS
    assert WITHDRAW <= seg.stop_ns <= WITHDRAW + 50 * MS
    assert seg.stop_from is Bound.HAND
    assert (seg.session, seg.participant, seg.action) == ("s01", "p1", Action.HANDOVER)
    assert (seg.condition, seg.cup, seg.trial_id) == ("full", "cup_full", "p1-t001")
    assert seg.duration_ns == seg.stop_ns - seg.start_ns


def test_segment_trials_stop_falls_back_to_carry_then_trial() -> None:
    frames = {"p1": _trial_frames()}
    (no_hand,) = segment_trials("s01", {"p1": [_trial()]}, [CARRY], frames)
    assert (no_hand.stop_ns, no_hand.stop_from) == (CARRY.stop_ns, Bound.CARRY)
    (still,) = segment_trials("s01", {"p1": [_trial()]}, [CARRY], frames, {"p1": _hand(seconds=12.0)})
    assert (still.stop_ns, still.stop_from) == (CARRY.stop_ns, Bound.CARRY)
    (no_carry,) = segment_trials("s01", {"p1": [_trial()]}, [], frames)
    assert (no_carry.stop_ns, no_carry.stop_from) == (TRIAL_STOP, Bound.TRIAL)
    assert no_carry.start_from is Bound.LABELS


@pytest.mark.parametrize(
    "carry",
    [
        CarryEvent("cup_full", "p2", CARRY.start_ns, CARRY.stop_ns, put_down=False),
        CarryEvent("cup_empty", "p1", CARRY.start_ns, CARRY.stop_ns, put_down=False),
        # Starts 1.6 s before the trial: outside the 1.5 s margin.
        CarryEvent("cup_full", "p1", TRIAL_START - 16 * NS_PER_S // 10, TRIAL_START, put_down=False),
        CarryEvent("cup_full", "p1", TRIAL_STOP + 3 * NS_PER_S // 2, TRIAL_STOP + 3 * NS_PER_S, put_down=False),
    ],
    ids=["other-participant", "other-cup", "too-early", "too-late"],
)
def test_segment_trials_ignores_carries_that_are_not_the_trials(carry: CarryEvent) -> None:
    (seg,) = segment_trials("s01", {"p1": [_trial()]}, [carry], {"p1": _trial_frames()})
    assert (seg.stop_ns, seg.stop_from) == (TRIAL_STOP, Bound.TRIAL)


def test_segment_trials_carry_within_the_margin_counts() -> None:
    early = CarryEvent("cup_full", "p1", TRIAL_START - NS_PER_S, TRIAL_START + NS_PER_S, put_down=False)
    (seg,) = segment_trials("s01", {"p1": [_trial()]}, [early], {"p1": _trial_frames()})
    assert (seg.stop_ns, seg.stop_from) == (early.stop_ns, Bound.CARRY)


def test_segment_trials_reception_starts_on_the_other_cup() -> None:
    frames = {"p1": _trial_frames(OTHER_CUP)}
    (rec,) = segment_trials("s01", {"p1": [_trial("reception")]}, [], frames)
    assert rec.action is Action.RECEPTION
    assert (rec.start_ns, rec.start_from) == (frames["p1"].t_ns[RUN_FRAME], Bound.LABELS)
    # The same frames do not hold a handover's cup: its start falls back to the hotkey.
    (ho,) = segment_trials("s01", {"p1": [_trial("handover")]}, [], frames)
    assert (ho.start_ns, ho.start_from) == (TRIAL_START, Bound.TRIAL)


def test_segment_trials_start_after_the_stop_falls_back_to_the_trial() -> None:
    # A trial of 0.5 s without carries; the cup run starts 0.8 s after the hotkey (within the look-ahead).
    short = TrialSpan("p1-t002", "pick_and_place", "empty", "cup_empty", TRIAL_START, TRIAL_START + NS_PER_S // 2)
    frames = _frames(_seq((FACE, 24), (CUP, 30)), TRIAL_START)
    assert fixation_start(frames, HANDOVER_CUES, TRIAL_START) == frames.t_ns[24]
    (seg,) = segment_trials("s01", {"p1": [short]}, [], {"p1": frames})
    assert (seg.start_ns, seg.start_from) == (TRIAL_START, Bound.TRIAL)
    assert (seg.stop_ns, seg.stop_from) == (short.stop_ns, Bound.TRIAL)


def test_segment_trials_never_ends_before_it_starts() -> None:
    trial = TrialSpan("p1-t003", "pick_and_place", "empty", "cup_full", TRIAL_START, TRIAL_STOP)
    early = CarryEvent("cup_full", "p1", TRIAL_START - 14 * NS_PER_S // 10, TRIAL_START - NS_PER_S // 5, True)
    (seg,) = segment_trials("s01", {"p1": [trial]}, [early], {"p1": _frames(_seq((FACE, 300)), T0)})
    assert seg.stop_ns > seg.start_ns


def test_segment_trials_skips_unknown_actions_and_participants_without_frames() -> None:
    trials = {
        "p2": [_trial(trial_id="p2-t001")],
        "p1": [_trial("calibration", trial_id="p1-t000"), _trial(trial_id="p1-t001")],
    }
    segs = segment_trials("s01", trials, [CARRY], {"p1": _trial_frames()})
    assert [(s.participant, s.trial_id) for s in segs] == [("p1", "p1-t001")]
    assert segment_trials("s01", trials, [CARRY], {}) == []
    # Participants in name order; p2 has no carry of its own.
    both = segment_trials("s01", trials, [CARRY], {"p1": _trial_frames(), "p2": _trial_frames()})
    assert [(s.participant, s.trial_id, s.stop_from) for s in both] == [
        ("p1", "p1-t001", Bound.CARRY),
        ("p2", "p2-t001", Bound.TRIAL),
    ]


# -- segment_carries -----------------------------------------------------------------------
def _carry_frames() -> dict[str, FrameCues]:
    # p1: cup from 0.6 s (before the carry of A at 1 s), other's hand, cup again from 6.5 s (B at 7 s).
    p1 = _frames(_seq((FACE, 18), (CUP, 72), (HAND, 105), (CUP, 75), (FACE, 30)))
    # p2: the cup in p1's hand from 2.5 s (before it changes hands at 3 s) until 5 s.
    p2 = _frames(_seq((FACE, 75), (OTHER_CUP, 30), (CUP, 45), (FACE, 150)))
    return {"p1": p1, "p2": p2}


CARRIES = [
    CarryEvent("cup_a", "p1", T0 + 1 * NS_PER_S, T0 + 3 * NS_PER_S, put_down=False),
    CarryEvent("cup_a", "p2", T0 + 3 * NS_PER_S, T0 + 5 * NS_PER_S, put_down=True),
    CarryEvent("cup_b", "p1", T0 + 7 * NS_PER_S, T0 + 9 * NS_PER_S, put_down=True),
]


def test_segment_carries_handover_reception_pick_and_place() -> None:
    frames = _carry_frames()
    segs = segment_carries("s01", CARRIES, frames)
    got = [(s.participant, s.action, s.cup, s.trial_id, s.condition) for s in segs]
    assert got == [
        ("p1", Action.HANDOVER, "cup_a", "s01-cup_a-1", ""),
        ("p1", Action.PICK_AND_PLACE, "cup_b", "s01-cup_b-1", ""),
        ("p2", Action.RECEPTION, "cup_a", "s01-cup_a-2", ""),
    ]
    ho, pp, rec = segs
    assert (ho.start_ns, ho.start_from) == (frames["p1"].t_ns[18], Bound.LABELS)
    assert (pp.start_ns, pp.start_from) == (frames["p1"].t_ns[195], Bound.LABELS)
    # The reception is anchored where the cup changed hands (3 s): the other-cup run at 2.5 s.
    assert (rec.start_ns, rec.start_from) == (frames["p2"].t_ns[75], Bound.LABELS)
    assert [(s.stop_ns, s.stop_from) for s in segs] == [
        (CARRIES[0].stop_ns, Bound.CARRY),
        (CARRIES[2].stop_ns, Bound.CARRY),
        (CARRIES[1].stop_ns, Bound.CARRY),
    ]


def test_segment_carries_hand_release_ends_the_handover() -> None:
    withdraw = T0 + 33 * NS_PER_S // 10
    hands = {"p1": _hand([(withdraw, 0.3, 0.6)], seconds=10.0)}
    ho = segment_carries("s01", CARRIES, _carry_frames(), hands)[0]
    assert ho.action is Action.HANDOVER
    assert ho.stop_from is Bound.HAND
    assert withdraw <= ho.stop_ns <= withdraw + 50 * MS


def test_segment_carries_without_frames_or_fixation() -> None:
    frames = _carry_frames()
    segs = segment_carries("s01", CARRIES, {"p1": frames["p1"]})
    assert [s.action for s in segs] == [Action.HANDOVER, Action.PICK_AND_PLACE]
    # No cup on p1's frames: the carry's start.
    segs = segment_carries("s01", CARRIES, {"p1": _frames(_seq((FACE, 300)))})
    assert [(s.start_ns, s.start_from) for s in segs] == [
        (CARRIES[0].start_ns, Bound.CARRY),
        (CARRIES[2].start_ns, Bound.CARRY),
    ]


def test_segment_carries_skips_a_stint_that_neither_passes_nor_puts_down() -> None:
    carries = [
        CarryEvent("cup_a", "p1", T0 + NS_PER_S, T0 + 2 * NS_PER_S, put_down=False),
        CarryEvent("cup_a", "p1", T0 + 2 * NS_PER_S, T0 + 3 * NS_PER_S, put_down=False),
    ]
    assert segment_carries("s01", carries, _carry_frames()) == []


def test_segment_carries_a_cup_received_and_handed_on_is_both() -> None:
    carries = [
        CarryEvent("cup_a", "p1", T0 + NS_PER_S, T0 + 3 * NS_PER_S, put_down=False),
        CarryEvent("cup_a", "p2", T0 + 3 * NS_PER_S, T0 + 5 * NS_PER_S, put_down=False),
        CarryEvent("cup_a", "p1", T0 + 5 * NS_PER_S, T0 + 7 * NS_PER_S, put_down=True),
    ]
    frames = {p: _frames(_seq((CUP, 300))) for p in ("p1", "p2")}
    got = sorted((s.participant, s.action.value) for s in segment_carries("s01", carries, frames))
    assert got == [("p1", "handover"), ("p1", "reception"), ("p2", "handover"), ("p2", "reception")]


def test_cup_runs_split_at_a_stretch_of_unlabelled_frames() -> None:
    t = T0 + np.array([0, 1, 2, 62, 63], dtype=np.int64) * FRAME_NS  # 2 s without labels after frame 2
    runs = cup_runs(FrameCues(t, np.array([CUP] * 5)), CUP_CUES[Action.HANDOVER])
    assert runs == [(int(t[0]), int(t[2])), (int(t[3]), int(t[4]))]


# -- head_at / rotation_since_deg ----------------------------------------------------------
def test_rotation_since_deg_grows_linearly_at_30_deg_per_s() -> None:
    k = np.arange(91)
    t_s = k * FRAME_NS / 1e9
    q = _yaw_q(30.0 * t_s)
    deg = rotation_since_deg(q, q[0])
    for i in (0, 15, 30, 45, 90):
        assert deg[i] == pytest.approx(30.0 * t_s[i], abs=1e-6)
    # Relative to the pose at 1 s: |30 t - 30|.
    since_1s = rotation_since_deg(q, q[30])
    assert since_1s[0] == pytest.approx(30.0 * t_s[30], abs=1e-6)
    assert since_1s[90] == pytest.approx(30.0 * (t_s[90] - t_s[30]), abs=1e-6)
    # q and -q are the same rotation.
    assert rotation_since_deg(-q[:5], q[0]) == pytest.approx(deg[:5], abs=1e-6)


def test_rotation_since_deg_keeps_nan_rows() -> None:
    q = _yaw_q([0.0, 10.0, 20.0, 30.0])
    q[2] = np.nan
    deg = rotation_since_deg(q, q[0])
    assert np.isnan(deg[2])
    assert deg[[0, 1, 3]] == pytest.approx([0.0, 10.0, 30.0], abs=1e-6)
    assert np.isnan(rotation_since_deg(q, np.full(4, np.nan))).all()


def test_head_at_nearest_sample_and_nan_far_from_samples() -> None:
    # Head at 120 Hz over 3 s (8_333_333 ns steps: sample 4k is k ns before frame k), its tracking
    # lost (NaN) from 1 s to 2 s; frames at 30 Hz over 3.5 s.
    n = 360
    ht = T0 + np.arange(n, dtype=np.int64) * 8_333_333
    hq = _yaw_q(np.arange(n) * 0.25)
    lost = (ht >= T0 + NS_PER_S) & (ht < T0 + 2 * NS_PER_S)
    hq[lost] = np.nan
    frames = T0 + np.arange(105, dtype=np.int64) * FRAME_NS
    q = head_at(PoseTrack(ht, np.zeros((n, 3)), hq), frames)
    assert q.shape == (105, 4)
    period = 8_333_333
    last_ok, next_ok = ht[~lost & (ht < T0 + NS_PER_S)][-1], ht[~lost & (ht >= T0 + 2 * NS_PER_S)][0]
    for k, t in enumerate(frames):
        far = (last_ok + 2 * period < t < next_ok - 2 * period) or t > ht[-1] + 2 * period
        if far:
            assert np.isnan(q[k]).all(), k
        else:
            assert np.isfinite(q[k]).all(), k
    # Frames 0..29 (before the gap) take sample 4k.
    assert q[:30] == pytest.approx(hq[0:120:4])
    assert np.isnan(q[45]).all()
    # Beyond 3 s + 2 periods: no head.
    assert np.isnan(q[100:]).all()


def test_head_at_without_a_head() -> None:
    frames = T0 + np.arange(5, dtype=np.int64) * FRAME_NS
    assert np.isnan(head_at(None, frames)).all()
    assert head_at(None, frames).shape == (5, 4)
    nan_head = PoseTrack(frames, np.zeros((5, 3)), np.full((5, 4), np.nan))
    assert np.isnan(head_at(nan_head, frames)).all()
    assert head_at(nan_head, np.empty(0, dtype=np.int64)).shape == (0, 4)


# -- segment_table / table_i / fig2_summary / durations ------------------------------------
TEN = _seq((CUP, 4), (OWN, 1), (FACE, 2), (HAND, 2), (NO_GAZE, 1))


def test_segment_table_shares_and_fig2_shares() -> None:
    table = segment_table(_data(_sc(TEN)))
    (row,) = table.to_dict("records")
    assert row["frames"] == 10
    assert row["duration_s"] == pytest.approx(10 * FRAME_NS / 1e9)
    assert (row["action"], row["condition"], row["start_from"], row["stop_from"]) == (
        "handover",
        "full",
        "labels",
        "hand",
    )
    expected = {CUP: 40.0, OWN: 10.0, FACE: 20.0, HAND: 20.0, NO_GAZE: 10.0}
    for c in GazeCue:
        assert row[f"share_{c.value}_pct"] == pytest.approx(expected.get(c.value, 0.0))
    # Fig. 2: 9 frames left without No Gaze; Cup with Own Hand 5, Other's Hand 2, Face 2.
    assert row["fig2_cup_pct"] == pytest.approx(500 / 9)
    assert row["fig2_other_hand_pct"] == pytest.approx(200 / 9)
    assert row["fig2_face_pct"] == pytest.approx(200 / 9)


def test_segment_table_without_frames_or_fixations() -> None:
    table = segment_table(_data(_sc([]), _sc(_seq((NO_GAZE, 2), (OUTLIER, 1)))))
    empty, blank = table.to_dict("records")
    assert empty["frames"] == 0
    assert math.isnan(empty["share_cup_pct"])
    assert math.isnan(empty["fig2_cup_pct"])
    assert blank["share_no_gaze_pct"] == pytest.approx(200 / 3)
    assert blank["share_outlier_pct"] == pytest.approx(100 / 3)
    assert math.isnan(blank["fig2_face_pct"])


def _table_i_data() -> HandoverData:
    return _data(
        _sc(TEN),
        _sc(_seq((CUP, 8), (FACE, 4), (HAND, 6), (OUTLIER, 2))),
        _sc(_seq((FACE, 5))),
        _sc(_seq((CUP, 10)), action=Action.PICK_AND_PLACE),
        _sc([]),
    )


def test_table_i_pools_frames_across_handovers() -> None:
    t = table_i(segment_table(_table_i_data())).set_index("cue")
    assert list(t.index) == [c.value for c in GazeCue]
    # Handovers of 10, 20 and 5 frames (35); the pick-and-place and the frameless handover are left out.
    pooled = {CUP: 12 / 35, OWN: 1 / 35, FACE: 11 / 35, HAND: 8 / 35, OUTLIER: 2 / 35, NO_GAZE: 1 / 35}
    for c in GazeCue:
        assert t.loc[c.value, "pooled_pct"] == pytest.approx(100 * pooled.get(c.value, 0.0))
    # Cup shares per handover: 40, 40, 0.
    assert t.loc[CUP, "mean_pct"] == pytest.approx(80 / 3)
    assert (t.loc[CUP, "min_pct"], t.loc[CUP, "max_pct"]) == pytest.approx((0.0, 40.0))
    assert t.loc[FACE, "max_pct"] == pytest.approx(100.0)
    assert t.loc[CUP, "paper_pct"] == "30 – 40"
    assert t.loc[HAND, "fixation"] == "Other's Hand"
    # Bands: Cup 34.3 in 30-40, Own Hand 2.9 < 5, Puzzle 0 "NP"; Face 31.4 > 30, Other's Hand 22.9 < 30,
    # Outlier 5.7 and No Gaze 2.9 over 1.
    band = t["in_paper_band"].to_dict()
    assert band == {
        CUP: True,
        OWN: True,
        FACE: False,
        HAND: False,
        OTHER_CUP: True,
        PUZZLE: True,
        GazeCue.FINAL_POSITION.value: True,
        OUTLIER: False,
        NO_GAZE: False,
    }


def test_table_i_other_action_and_no_handovers() -> None:
    table = segment_table(_table_i_data())
    pp = table_i(table, Action.PICK_AND_PLACE.value).set_index("cue")
    assert pp.loc[CUP, "pooled_pct"] == pytest.approx(100.0)
    assert pp.loc[FACE, "pooled_pct"] == pytest.approx(0.0)
    for empty in (table_i(table, Action.RECEPTION.value), table_i(segment_table(_data()))):
        assert len(empty) == len(GazeCue)
        assert empty["pooled_pct"].isna().all()
        assert empty["mean_pct"].isna().all()
        assert empty["in_paper_band"].isna().all()


def test_band_holds_on_the_share_as_printed() -> None:
    cup = P.TABLE_I[GazeCue.CUP]  # "30 – 40": the share rounded to whole percent, both ends included
    assert cup.holds(30.0)
    assert cup.holds(40.0)
    assert cup.holds(29.6)
    assert cup.holds(40.4)
    assert not cup.holds(29.4)
    assert not cup.holds(40.6)
    below_one = P.TABLE_I[GazeCue.OUTLIER]  # "< 1": strictly under 1 %
    assert below_one.holds(0.0)
    assert below_one.holds(0.99)
    assert not below_one.holds(1.0)
    assert P.TABLE_I[GazeCue.PUZZLE].holds(0.0)
    assert not P.TABLE_I[GazeCue.PUZZLE].holds(1.2)


def test_band_below_five_is_strict_like_below_one() -> None:
    own = P.TABLE_I[GazeCue.OWN_HAND]
    assert own.text == "< 5"
    assert own.holds(4.4)
    assert not own.holds(5.0)
    assert not own.holds(5.4)


def test_fig2_summary_mean_and_sample_std_per_condition() -> None:
    data = _data(
        _sc(_seq((CUP, 3), (FACE, 1))),  # 75 / 0 / 25
        _sc(_seq((CUP, 1), (FACE, 1))),  # 50 / 0 / 50
        _sc(_seq((CUP, 1), (HAND, 1), (NO_GAZE, 2))),  # 50 / 50 / 0
        _sc(_seq((NO_GAZE, 3))),  # no fixation: not in Fig. 2
        _sc(_seq((FACE, 4)), action=Action.RECEPTION),
        _sc(_seq((OWN, 1), (HAND, 3)), condition="half"),  # 25 / 75 / 0
    )
    f = fig2_summary(segment_table(data)).set_index(["condition", "cue"])
    assert len(f) == 9
    full_cup = f.loc[("full", CUP)]
    assert full_cup["handovers"] == 3
    assert full_cup["mean_pct"] == pytest.approx(175 / 3)
    assert full_cup["std_pct"] == pytest.approx(pystats.stdev([75.0, 50.0, 50.0]))
    assert f.loc[("full", FACE), "mean_pct"] == pytest.approx(25.0)
    assert f.loc[("full", HAND), "std_pct"] == pytest.approx(pystats.stdev([0.0, 0.0, 50.0]))
    half = f.loc[("half", HAND)]
    assert (half["handovers"], half["mean_pct"]) == (1, pytest.approx(75.0))
    assert math.isnan(half["std_pct"])
    empty = f.loc[("empty", CUP)]
    assert empty["handovers"] == 0
    assert math.isnan(empty["mean_pct"])
    assert f.loc[("full", HAND), "fixation"] == "Other's Hand"


def test_durations_per_condition() -> None:
    data = _data(
        _sc([CUP] * 3, duration_ns=NS_PER_S),
        _sc([CUP] * 3, duration_ns=3 * NS_PER_S // 2),
        _sc([CUP] * 3, duration_ns=2 * NS_PER_S),
        _sc([CUP] * 3, duration_ns=5 * NS_PER_S // 2, condition="half"),
        _sc([CUP] * 3, duration_ns=9 * NS_PER_S, action=Action.PICK_AND_PLACE),
        _sc([], duration_ns=9 * NS_PER_S),
    )
    d = durations(segment_table(data)).set_index("condition")
    assert list(d.index) == list(CONDITIONS)
    assert d.loc["full", "handovers"] == 3
    assert d.loc["full", "mean_s"] == pytest.approx(1.5)
    assert d.loc["full", "std_s"] == pytest.approx(0.5)  # ddof = 1: sqrt((0.25 + 0 + 0.25) / 2)
    assert (d.loc["full", "min_s"], d.loc["full", "max_s"]) == pytest.approx((1.0, 2.0))
    assert d.loc["half", "mean_s"] == pytest.approx(2.5)
    assert math.isnan(d.loc["half", "std_s"])
    assert d.loc["empty", "handovers"] == 0
    assert math.isnan(d.loc["empty", "mean_s"])
    assert d["paper_handovers"].to_dict() == {"empty": 17, "half": 19, "full": 16}


def test_summaries_of_a_dataset_without_segments() -> None:
    table = segment_table(_data())
    assert table.empty
    assert fig2_summary(table)["handovers"].tolist() == [0] * 9
    assert durations(table)["mean_s"].isna().all()
    assert statistics(table)["p_value"].isna().all()


# -- statistics ----------------------------------------------------------------------------
COMPARISONS = [
    ("normality of the Fig. 2 shares", "all three"),
    ("Cup vs Face", "cup-face"),
    ("Cup vs Other's Hand", "cup-other_hand"),
    *[("across conditions (participants as blocks)", c) for c in (CUP, HAND, FACE)],
    *[("across conditions (handovers as groups)", c) for c in (CUP, HAND, FACE)],
]

#: Per condition: the ranges (low, high exclusive) of Cup and Face frames out of 30 fixated ones.
STUDY_COUNTS = {"empty": ((5, 10), (10, 15)), "half": ((11, 16), (6, 10)), "full": ((18, 24), (1, 4))}
STUDY_SECONDS = {"empty": 1.2, "half": 1.6, "full": 2.0}


def _study(conditions: Sequence[str] = CONDITIONS, seed: int = 1) -> HandoverData:
    """4 participants x conditions x 2 handovers of 30 fixated frames and one No Gaze; the fuller the
    cup, the more Cup, the less Face and the longer the handover."""
    rng = np.random.default_rng(seed)
    out = []
    for p in ("p1", "p2", "p3", "p4"):
        for cond in conditions:
            (c_lo, c_hi), (f_lo, f_hi) = STUDY_COUNTS[cond]
            for k in range(2):
                cup, face = int(rng.integers(c_lo, c_hi)), int(rng.integers(f_lo, f_hi))
                cues = _seq((CUP, cup), (HAND, 30 - cup - face), (FACE, face), (NO_GAZE, 1))
                dur = round((STUDY_SECONDS[cond] + rng.uniform(-0.1, 0.1)) * NS_PER_S)
                out.append(_sc(cues, condition=cond, participant=p, duration_ns=dur, trial_id=f"{p}-{cond}-{k}"))
    return _data(*out)


def test_statistics_not_computed_without_handovers() -> None:
    only_pp = segment_table(_data(_sc(TEN, action=Action.PICK_AND_PLACE)))
    # One handover with equal shares: constant sample, zero differences, one block, empty groups.
    one = segment_table(_data(_sc([CUP, FACE, HAND])))
    for table in (only_pp, one):
        s = statistics(table)
        assert list(zip(s["comparison"], s["cue"], strict=True)) == COMPARISONS
        assert s["p_value"].isna().all()
        assert s["statistic"].isna().all()
        assert all(m.startswith("not computed") for m in s["method"])
        assert s["significant"].isna().all()
        assert (s["n"] == 0).all()


def test_statistics_wired_to_the_tests() -> None:
    table = segment_table(_study())
    s = statistics(table)
    assert list(zip(s["comparison"], s["cue"], strict=True)) == COMPARISONS
    rows = {(r["comparison"], r["cue"]): r for r in s.to_dict("records")}
    full = table[table["condition"] == "full"]
    for other, paper_p in ((FACE, P.WILCOXON_FULL_CUP_FACE_P), (HAND, P.WILCOXON_FULL_CUP_OTHER_HAND_P)):
        r = rows[("Cup vs Face" if other == FACE else "Cup vs Other's Hand", f"cup-{other}")]
        ref = stats.wilcoxon_signed_rank(full["fig2_cup_pct"].to_numpy(), full[f"fig2_{other}_pct"].to_numpy())
        assert r["test"] == "wilcoxon"
        assert (r["statistic"], r["p_value"], r["n"], r["method"]) == (ref.statistic, ref.p_value, ref.n, ref.method)
        assert r["effect_size"] == pytest.approx(1.0)  # every handover has more Cup
        assert r["n"] == 8
        assert r["p_value"] < 0.05
        assert r["significant"] is True
        assert r["condition"] == "full"
        assert r["paper_p"] == paper_p
    cols = ["fig2_cup_pct", "fig2_other_hand_pct", "fig2_face_pct"]
    shapiro = stats.shapiro_wilk(table[cols].to_numpy().ravel())
    r = rows[COMPARISONS[0]]
    assert (r["statistic"], r["p_value"], r["n"]) == (shapiro.statistic, shapiro.p_value, 72)
    assert (r["paper_statistic"], r["paper_p"]) == (P.SHAPIRO_W, P.SHAPIRO_P)
    for cue, col in zip((CUP, HAND, FACE), cols, strict=True):
        blocks = [
            [table[(table["participant"] == p) & (table["condition"] == c)][col].mean() for c in CONDITIONS]
            for p in ("p1", "p2", "p3", "p4")
        ]
        ref = stats.friedman(blocks)
        r = rows[("across conditions (participants as blocks)", cue)]
        assert (r["statistic"], r["p_value"], r["n"], r["paper_p"]) == (ref.statistic, ref.p_value, 4, P.FRIEDMAN_P)
        ref = stats.kruskal_wallis(*[table[table["condition"] == c][col].to_numpy() for c in CONDITIONS])
        r = rows[("across conditions (handovers as groups)", cue)]
        assert (r["statistic"], r["p_value"], r["n"]) == (ref.statistic, ref.p_value, 24)
    # Cup rises in every participant: Friedman's chi-square is n (k - 1) = 8, p = exp(-4).
    r = rows[("across conditions (participants as blocks)", CUP)]
    assert r["statistic"] == pytest.approx(8.0)
    assert r["p_value"] == pytest.approx(math.exp(-4.0))
    assert r["significant"] is True


def test_statistics_markdown_one_line_per_row() -> None:
    s = statistics(segment_table(_study()))
    md = statistics_markdown(s)
    lines = md.rstrip("\n").split("\n")
    assert len(lines) == len(s) + 2
    assert lines[0].startswith("| comparison | cue |")
    for line, (comp, cue) in zip(lines[2:], COMPARISONS, strict=True):
        assert line.startswith(f"| {comp} | {cue} |")
    assert "W = 0.9121, p = 8.0000e-04" in lines[2]
    assert "p = 5.6430e-05" in lines[3]
    assert "r_rank_biserial = 1.000" in lines[3]
    blank = statistics_markdown(statistics(segment_table(_data())))
    blank_lines = blank.rstrip("\n").split("\n")
    assert len(blank_lines) == len(COMPARISONS) + 2
    assert all("not computed" in line and "| – |" in line for line in blank_lines[2:])


# -- cue_evolution / window_share / bell ---------------------------------------------------
def _halves(first: str, second: str, condition: str = "full", n: int = 30) -> SegmentCues:
    return _sc(_seq((first, n), (second, n)), condition=condition)


def test_cue_evolution_shares_per_bin() -> None:
    # 60 frames over 2 s; 10 bins centred at frames 3, 9, ..., 57: bins 0-4 on the first half.
    segs = [
        _halves(CUP, FACE),
        _halves(OWN, FACE),
        _halves(NO_GAZE, FACE),
        _halves(HAND, HAND, condition="half"),
        _sc(_seq((FACE, 60)), action=Action.PICK_AND_PLACE),
    ]
    e = cue_evolution(segs, bins=10)
    assert list(e.columns) == ["condition", "bin", "t_pct", "cue", "share", "handovers"]
    assert set(e["condition"]) == {"full", "half"}
    full = e[e["condition"] == "full"]
    cup = full[full["cue"] == CUP].sort_values("bin")
    face = full[full["cue"] == FACE].sort_values("bin")
    assert cup["t_pct"].tolist() == pytest.approx([5.0 + 10 * b for b in range(10)])
    # Own Hand counts as Cup; the No Gaze half is left out of the denominator.
    assert cup["share"].tolist() == pytest.approx([1.0] * 5 + [0.0] * 5)
    assert face["share"].tolist() == pytest.approx([0.0] * 5 + [1.0] * 5)
    assert cup["handovers"].tolist() == [2] * 5 + [3] * 5
    assert full[full["cue"] == HAND]["share"].tolist() == pytest.approx([0.0] * 10)
    half = e[(e["condition"] == "half") & (e["cue"] == HAND)]
    assert half["share"].tolist() == pytest.approx([1.0] * 10)
    assert len(e) == 2 * 3 * 10


def test_cue_evolution_bins_without_fixation_are_nan() -> None:
    e = cue_evolution([_halves(NO_GAZE, CUP), _sc([])], bins=10)
    cup = e[e["cue"] == CUP].sort_values("bin")
    assert cup["share"].iloc[:5].isna().all()
    assert cup["handovers"].tolist() == [0] * 5 + [1] * 5
    assert cup["share"].iloc[5:].tolist() == pytest.approx([1.0] * 5)
    assert cue_evolution([], bins=10).empty


def test_window_share_weights_bins_by_handovers() -> None:
    e = cue_evolution([_halves(CUP, FACE), _halves(OWN, FACE), _halves(NO_GAZE, FACE)], bins=10)
    assert window_share(e, "full", CUP, 0.0, 50.0) == pytest.approx(1.0)
    # Bins 0-4: share 1 over 2 handovers; bins 5-9: share 0 over 3 -> 10 / 25.
    assert window_share(e, "full", CUP, 0.0, 100.0) == pytest.approx(0.4)
    assert window_share(e, None, FACE, 0.0, 100.0) == pytest.approx(0.6)
    # [45, 55) holds bin centres 45 only.
    assert window_share(e, None, CUP, 45.0, 55.0) == pytest.approx(1.0)
    assert math.isnan(window_share(e, "empty", CUP, 0.0, 100.0))


def _evolution(curves: Mapping[tuple[str, str], npt.ArrayLike], bins: int = 100, handovers: int = 10) -> pd.DataFrame:
    t = (np.arange(bins) + 0.5) / bins * 100.0
    rows = [
        {"condition": cond, "bin": b, "t_pct": t[b], "cue": cue, "share": float(v[b]), "handovers": handovers}
        for (cond, cue), values in curves.items()
        for v in [np.asarray(values, dtype=np.float64)]
        for b in range(bins)
    ]
    return pd.DataFrame(rows, columns=["condition", "bin", "t_pct", "cue", "share", "handovers"])


T_PCT = np.arange(100) + 0.5


def _triangle(peak: float, half_base: float) -> FloatArray:
    out: FloatArray = np.clip(1.0 - np.abs(T_PCT - peak) / half_base, 0.0, None)
    return out


def test_bell_of_a_triangular_curve() -> None:
    e = _evolution({("full", FACE): _triangle(70.0, 20.0), ("empty", FACE): np.zeros(100)})
    peak, at, width = bell(e, "full")
    # 5-bin mean at 69.5: (0.875 + 0.925 + 0.975 + 0.975 + 0.925) / 5 = 0.935 (tied with 70.5).
    assert peak == pytest.approx(0.935)
    assert at == pytest.approx(70.0, abs=1.0)
    # Half of 0.935 on the (unsmoothed, linear) flanks: |t - 70| <= 20 (1 - 0.4675) = 10.65, so the
    # bins 59.5 ... 80.5: 22 bins of 1 %.
    assert width == pytest.approx(22.0, abs=1.0)


def test_bell_without_a_curve() -> None:
    e = _evolution({("full", FACE): np.full(100, np.nan)})
    assert all(math.isnan(v) for v in bell(e, "full"))
    assert all(math.isnan(v) for v in bell(e, "empty"))


# -- head_evolution ------------------------------------------------------------------------
def test_head_evolution_mean_and_std_of_the_turn() -> None:
    # Two full handovers turning at 30 and 60 deg/s over 2 s, one without a head.
    k = np.arange(60)
    t_s = k * FRAME_NS / 1e9
    segs = [
        _sc([CUP] * 60, head_q=_yaw_q(30.0 * t_s)),
        _sc([CUP] * 60, head_q=_yaw_q(60.0 * t_s)),
        _sc([CUP] * 60),
        _sc([CUP] * 60, condition="empty", head_q=_yaw_q(30.0 * t_s)),
    ]
    h = head_evolution(segs, bins=10)
    assert list(h.columns) == ["condition", "bin", "t_pct", "mean_deg", "std_deg", "handovers"]
    full = h[h["condition"] == "full"].sort_values("bin")
    # Bin b samples frame 6 b + 3: 30 and 60 deg/s -> mean 45 deg/s, sample std |60 - 30| t / sqrt 2.
    frames = 6 * np.arange(10) + 3
    assert full["mean_deg"].tolist() == pytest.approx(45.0 * t_s[frames], abs=1e-6)
    assert full["std_deg"].tolist() == pytest.approx(30.0 * t_s[frames] / math.sqrt(2), abs=1e-6)
    assert full["handovers"].tolist() == [2] * 10
    empty = h[h["condition"] == "empty"]
    assert empty["mean_deg"].tolist() == pytest.approx(30.0 * t_s[frames], abs=1e-6)
    assert empty["std_deg"].isna().all()
    assert set(h["condition"]) == {"full", "empty"}


# -- eye_head_lead -------------------------------------------------------------------------
EYE_FRAME = 30


def _lead_segment(turn_from_ms: float, turn_ms: float = 300.0, turn_deg: float = 20.0) -> SegmentCues:
    """A 3 s handover whose gaze leaves the cup at frame 30 (1 s); the head turns ``turn_deg``
    linearly over ``turn_ms`` from ``turn_from_ms`` after that shift."""
    t_ms = (np.arange(90) - EYE_FRAME) * FRAME_MS
    deg = turn_deg * np.clip((t_ms - turn_from_ms) / turn_ms, 0.0, 1.0)
    return _sc(_seq((CUP, EYE_FRAME), (FACE, 60)), head_q=_yaw_q(deg))


def test_eye_head_lead_eyes_first() -> None:
    lead = eye_head_lead([_lead_segment(160.0)])
    (row,) = lead.to_dict("records")
    # Half of the 20 deg turn 150 ms after the start of a 300 ms turn: 160 + 150 ms after the shift,
    # read on the first frame that reached it (within one frame).
    assert 310.0 <= row["eye_lead_ms"] <= 310.0 + FRAME_MS
    assert row["head_turn_deg"] == pytest.approx(20.0, abs=1e-6)
    assert row["eye_shift_ms"] == pytest.approx(EYE_FRAME * FRAME_MS)
    assert (row["session"], row["participant"], row["condition"]) == ("s01", "p1", "full")


def test_eye_head_lead_head_first_is_negative() -> None:
    (row,) = eye_head_lead([_lead_segment(-400.0)]).to_dict("records")
    # Turning from 400 to 100 ms before the shift: half of it 250 ms before.
    assert -250.0 <= row["eye_lead_ms"] <= -250.0 + FRAME_MS
    assert row["eye_lead_ms"] < 0


def test_eye_head_lead_without_a_turn_or_a_shift() -> None:
    still, small = _lead_segment(150.0, turn_deg=0.0), _lead_segment(150.0, turn_deg=2.0)
    no_head = _sc(_seq((CUP, EYE_FRAME), (FACE, 60)))
    all_cup = _sc(_seq((CUP, 30), (OWN, 30), (NO_GAZE, 10)), head_q=_yaw_q(np.zeros(70)))
    pp = _sc(_seq((CUP, 30), (FACE, 30)), action=Action.PICK_AND_PLACE, head_q=_yaw_q(np.arange(60.0)))
    lead = eye_head_lead([still, small, no_head, all_cup, pp, _sc([])])
    assert len(lead) == 3
    assert lead["eye_lead_ms"].isna().all()
    assert lead["head_turn_deg"].iloc[:2].tolist() == pytest.approx([0.0, 2.0], abs=1e-6)
    assert math.isnan(lead["head_turn_deg"].iloc[2])


def test_eye_head_lead_blanks_and_own_hand_are_not_the_shift() -> None:
    cues = _seq((CUP, 20), (NO_GAZE, 5), (OWN, 5), (FACE, 60))
    deg = np.zeros(90)
    seg = _sc(cues, head_q=_yaw_q(deg))
    (row,) = eye_head_lead([seg]).to_dict("records")
    assert row["eye_shift_ms"] == pytest.approx(30 * FRAME_MS)


# -- findings ------------------------------------------------------------------------------
FINDING_KEYS = [
    "longer_when_fuller",
    "cup_rises_with_fill",
    "face_falls_with_fill",
    "full_cup_over_face",
    "full_cup_over_other_hand",
    "condition_changes_shares",
    "cup_thrice_early",
    "no_face_early",
    "face_later_narrower_when_full",
    "eyes_lead_head",
]


def _fig2(cup: Sequence[float], hand: Sequence[float], face: Sequence[float]) -> pd.DataFrame:
    rows = [
        {"condition": cond, "cue": cue, "mean_pct": values[i]}
        for i, cond in enumerate(CONDITIONS)
        for cue, values in ((CUP, cup), (HAND, hand), (FACE, face))
    ]
    return pd.DataFrame(rows)


def _durations(mean_s: Sequence[float], handovers: Sequence[int] = (8, 8, 8)) -> pd.DataFrame:
    return pd.DataFrame({"condition": list(CONDITIONS), "handovers": list(handovers), "mean_s": list(mean_s)})


def _stats(p: Mapping[tuple[str, str], float]) -> pd.DataFrame:
    rows = [{"comparison": comp, "cue": cue, "p_value": p.get((comp, cue), np.nan)} for comp, cue in COMPARISONS]
    return pd.DataFrame(rows)


def _early(cup: float, hand: float, face: float) -> pd.DataFrame:
    """An evolution with these shares in the first 20 % (and the opposite after)."""
    early = T_PCT < 20.0
    return _evolution(
        {
            ("full", CUP): np.where(early, cup, 0.1),
            ("full", HAND): np.where(early, hand, 0.4),
            ("full", FACE): np.where(early, face, 0.5),
        }
    )


def _findings(
    *,
    fig2: pd.DataFrame | None = None,
    dur: pd.DataFrame | None = None,
    st: pd.DataFrame | None = None,
    evo: pd.DataFrame | None = None,
    lead: pd.DataFrame | None = None,
) -> dict[str, bool | None]:
    out = findings(
        _fig2([40, 50, 60], [35, 30, 30], [25, 20, 10]) if fig2 is None else fig2,
        _durations([1.0, 1.5, 2.0]) if dur is None else dur,
        _stats({}) if st is None else st,
        _early(0.8, 0.1, 0.0) if evo is None else evo,
        pd.DataFrame({"eye_lead_ms": [120.0, 80.0, -10.0]}) if lead is None else lead,
    )
    assert [f.key for f in out] == FINDING_KEYS
    assert [f.statement for f in out] == [P.FINDINGS[k] for k in FINDING_KEYS]
    return {f.key: f.holds for f in out}


def test_findings_durations_rise_or_not() -> None:
    assert _findings()["longer_when_fuller"] is True
    assert _findings(dur=_durations([1.0, 2.0, 1.5]))["longer_when_fuller"] is False
    assert _findings(dur=_durations([2.0, 2.0, 2.0]))["longer_when_fuller"] is False
    assert _findings(dur=_durations([np.nan, 1.5, 2.0]))["longer_when_fuller"] is None


def test_findings_fig2_trends() -> None:
    h = _findings()
    assert (h["cup_rises_with_fill"], h["face_falls_with_fill"]) == (True, True)
    h = _findings(fig2=_fig2([60, 50, 40], [30, 30, 30], [10, 20, 25]))
    assert (h["cup_rises_with_fill"], h["face_falls_with_fill"]) == (False, False)
    h = _findings(fig2=_fig2([np.nan, 50, 60], [np.nan, 30, 30], [np.nan, 20, 10]))
    assert (h["cup_rises_with_fill"], h["face_falls_with_fill"]) == (None, None)


def test_findings_full_cup_tests_need_significance_and_direction() -> None:
    sig = {("Cup vs Face", "cup-face"): 0.001, ("Cup vs Other's Hand", "cup-other_hand"): 0.2}
    h = _findings(st=_stats(sig))
    assert (h["full_cup_over_face"], h["full_cup_over_other_hand"]) == (True, False)
    # Significant, but the full cup has less Cup than Face.
    h = _findings(st=_stats(sig), fig2=_fig2([40, 50, 10], [35, 30, 30], [25, 20, 60]))
    assert h["full_cup_over_face"] is False
    h = _findings()
    assert (h["full_cup_over_face"], h["full_cup_over_other_hand"]) == (None, None)


def test_findings_condition_changes_shares() -> None:
    assert _findings()["condition_changes_shares"] is None
    friedman = {(COMPARISONS[3][0], FACE): 0.3, (COMPARISONS[6][0], CUP): 0.4}
    assert _findings(st=_stats(friedman))["condition_changes_shares"] is False
    kw = {**friedman, (COMPARISONS[6][0], HAND): 0.01}
    assert _findings(st=_stats(kw))["condition_changes_shares"] is True


def test_findings_early_part_of_the_handover() -> None:
    h = _findings(evo=_early(0.75, 0.25, 0.0))
    assert (h["cup_thrice_early"], h["no_face_early"]) == (True, True)
    h = _findings(evo=_early(0.6, 0.2, 0.2))
    assert (h["cup_thrice_early"], h["no_face_early"]) == (False, False)
    empty = _evolution({})
    h = _findings(evo=empty)
    assert (h["cup_thrice_early"], h["no_face_early"], h["face_later_narrower_when_full"]) == (None, None, None)


def test_findings_face_bell_later_and_narrower_when_full() -> None:
    later = _evolution({("empty", FACE): _triangle(50.0, 30.0), ("full", FACE): _triangle(70.0, 15.0)})
    assert _findings(evo=later)["face_later_narrower_when_full"] is True
    earlier = _evolution({("empty", FACE): _triangle(70.0, 15.0), ("full", FACE): _triangle(50.0, 30.0)})
    assert _findings(evo=earlier)["face_later_narrower_when_full"] is False
    wider = _evolution({("empty", FACE): _triangle(50.0, 15.0), ("full", FACE): _triangle(70.0, 30.0)})
    assert _findings(evo=wider)["face_later_narrower_when_full"] is False
    assert _findings(evo=_evolution({("full", FACE): _triangle(70.0, 15.0)}))["face_later_narrower_when_full"] is None


def test_findings_eyes_lead_head() -> None:
    assert _findings()["eyes_lead_head"] is True
    assert _findings(lead=pd.DataFrame({"eye_lead_ms": [-50.0, -20.0, 30.0]}))["eyes_lead_head"] is False
    assert _findings(lead=pd.DataFrame({"eye_lead_ms": [np.nan]}))["eyes_lead_head"] is None
    assert _findings(lead=pd.DataFrame(columns=["eye_lead_ms"]))["eyes_lead_head"] is None


def _run_findings(data: HandoverData) -> dict[str, bool | None]:
    table = segment_table(data)
    out = findings(
        fig2_summary(table),
        durations(table),
        statistics(table),
        cue_evolution(data.segments, bins=20),
        eye_head_lead(data.segments),
    )
    return {f.key: f.holds for f in out}


def test_findings_on_a_synthetic_study() -> None:
    h = _run_findings(_study())
    assert h["longer_when_fuller"] is True
    assert h["cup_rises_with_fill"] is True
    assert h["face_falls_with_fill"] is True
    assert h["full_cup_over_face"] is True
    assert h["full_cup_over_other_hand"] is True
    assert h["condition_changes_shares"] is True
    # Cup first in every handover, Face last.
    assert h["cup_thrice_early"] is True
    assert h["no_face_early"] is True
    # No head poses: no lead.
    assert h["eyes_lead_head"] is None


def test_findings_undecided_with_too_few_handovers() -> None:
    # Everything would hold, but one condition has 5 handovers (6 needed): nothing is decided.
    early = T_PCT < 20.0
    evo = _evolution(
        {
            ("empty", CUP): np.where(early, 0.8, 0.2),
            ("empty", HAND): np.where(early, 0.2, 0.4),
            ("empty", FACE): _triangle(50.0, 30.0),
            ("full", CUP): np.where(early, 0.9, 0.3),
            ("full", HAND): np.where(early, 0.1, 0.4),
            ("full", FACE): _triangle(70.0, 15.0),
        }
    )
    sig = {(comp, cue): 0.001 for comp, cue in COMPARISONS}
    out = findings(
        _fig2([40, 50, 60], [35, 30, 30], [25, 20, 10]),
        _durations([1.0, 1.5, 2.0]),
        _stats(sig),
        evo,
        pd.DataFrame({"eye_lead_ms": [120.0]}),
    )
    assert all(f.holds is True for f in out)
    out = findings(
        _fig2([40, 50, 60], [35, 30, 30], [25, 20, 10]),
        _durations([1.0, 1.5, 2.0], handovers=(8, 5, 8)),
        _stats(sig),
        evo,
        pd.DataFrame({"eye_lead_ms": [120.0]}),
    )
    assert [f.key for f in out] == FINDING_KEYS
    assert all(f.holds is None for f in out)
    assert all("too few handovers" in f.detail for f in out)


def test_findings_none_without_the_empty_condition() -> None:
    h = _run_findings(_study(conditions=("half", "full")))
    assert h == dict.fromkeys(FINDING_KEYS)

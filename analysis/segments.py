"""Segmentation of cup manipulations: from the fixation of the cup for grasping to the release.

Paper 000 (Section II-C) cuts each handover "when the participant fixates the cup for
grasping" and ends it "when the handover is completed"; pick-and-place and reception are cut
the same way. A segment here is built from three things a gazelog dataset holds:

* **the window** of a manipulation: the participant's trial (``<p>/trials``, from the
  experimenter's hotkeys, which are pressed a little late); without trials, the carries the
  labeller read off the wrists' motion (``scene/carries``: who held which cup when), the
  condition then from the scene model's cups (their ``condition``);
* **the end**: when the hand that held the cup last leaves it: the giver's hand withdrawing
  after the receiver took the cup (handover), the hand leaving the cup it put down
  (pick-and-place, reception). The carries say when the cup changed hands or was put down;
  the end of that hand's rest there (its wrist's motion) is the end. Without a wrist track it
  is the carry's end; without carries, the trial's end;
* **the start**: the onset of the run of frames labelled with the cup (Own Hand counts as the
  cup, as in the paper; for a reception the cup is in the other's hand) that begins at or
  before an anchor (the last such run within :data:`LOOKBACK_NS`), else the first such run
  just after it, else the anchor. The anchor is the trial's start; without trials, the onset
  of the reach that brought the hand to the cup (people fixate a cup before reaching for it).

Each segment says where its start and end came from, so an analyst can tell a segment cut
on the labels from one that fell back to the hotkeys.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from gazelog.annotate.carry import hand_speed
from gazelog.annotate.scene_file import SCENE_ATTACHMENT, SceneModel
from gazelog.annotate.store import CARRIES_STREAM
from gazelog.annotate.streams import PoseTrack, SessionStreams, TrialSpan, read_session_streams
from gazelog.cues import GazeCue
from gazelog.formats.kinds import StreamKind
from gazelog.formats.manifest import SessionInfo
from gazelog.formats.reader import DatasetReader

IntArray = npt.NDArray[np.int64]

#: How far before the window's start the cup fixation may begin (hotkeys come up to ~0.6 s late).
LOOKBACK_NS = 2_000_000_000
#: How far after the window's start a cup fixation still counts (a hotkey pressed early).
LOOKAHEAD_NS = 1_000_000_000
#: Frames without a fixation (blinks, lost pupils) shorter than this do not break a run.
BRIDGE_NS = 300_000_000
#: A carry belongs to a trial when it starts within the trial, widened by this much.
CARRY_MARGIN_NS = 1_500_000_000
#: A hand's rest counts as the one at a carry's end when it reaches this close to it.
REST_MARGIN_NS = 200_000_000
#: A hand leaving the cup moves faster than this (a wrist holding still wobbles below it).
DEPART_SPEED_M_S = 0.12
DEPART_HOLD_NS = 80_000_000
#: Below this the hand is at rest (the carry follower's rest speed).
REST_SPEED_M_S = 0.06
#: How long after a carry's end its hand may still hold the cup.
RELEASE_SEARCH_NS = 1_500_000_000
#: The body streams that carry a participant's hand, in order of preference.
HAND_BODIES = ("right_wrist", "left_wrist", "hand")


class Action(StrEnum):
    HANDOVER = "handover"
    PICK_AND_PLACE = "pick_and_place"
    RECEPTION = "reception"


class Bound(StrEnum):
    """Where a segment's start or end came from."""

    LABELS = "labels"
    HAND = "hand"
    CARRY = "carry"
    TRIAL = "trial"


#: The cues that mean "looking at the cup being manipulated", per action.
CUP_CUES: Mapping[Action, frozenset[str]] = {
    Action.HANDOVER: frozenset({GazeCue.CUP.value, GazeCue.OWN_HAND.value}),
    Action.PICK_AND_PLACE: frozenset({GazeCue.CUP.value, GazeCue.OWN_HAND.value}),
    Action.RECEPTION: frozenset({GazeCue.OTHER_CUP.value, GazeCue.CUP.value}),
}
_NO_FIXATION = frozenset({GazeCue.NO_GAZE.value, GazeCue.OUTLIER.value})


@dataclass(frozen=True)
class Segment:
    session: str
    participant: str
    action: Action
    #: ``empty``, ``half``, ``full`` (the trial's condition); ``""`` when no trial names it.
    condition: str
    cup: str
    trial_id: str
    start_ns: int
    stop_ns: int
    start_from: Bound
    stop_from: Bound

    @property
    def duration_ns(self) -> int:
        return self.stop_ns - self.start_ns


@dataclass(frozen=True)
class CarryEvent:
    cup: str
    participant: str
    start_ns: int
    stop_ns: int
    put_down: bool


@dataclass(frozen=True)
class FrameCues:
    """One participant's labelled frames: times (sorted) and cue values."""

    t_ns: IntArray
    cue: npt.NDArray[np.str_]


def read_carries(ds: DatasetReader, info: SessionInfo) -> list[CarryEvent]:
    """The session's ``scene/carries`` events (written by ``gazelog label auto``), in time order."""
    if not any(s.id == CARRIES_STREAM for s in info.streams):
        return []
    table = ds.table(StreamKind.EVENT, sessions=[info.id], streams=[CARRIES_STREAM], output="arrow")
    t = table.column("t").cast("int64").to_numpy()
    rows = table.to_pydict()
    out = []
    for i in range(len(t)):
        extra = json.loads(rows["payload_json"][i] or "{}")
        start = int(t[i])
        out.append(
            CarryEvent(
                rows["label"][i],
                str(extra.get("participant", "")),
                start,
                start + int(rows["duration_ns"][i]),
                bool(extra.get("put_down")),
            )
        )
    return sorted(out, key=lambda c: c.start_ns)


def cup_runs(frames: FrameCues, cues: frozenset[str]) -> list[tuple[int, int]]:
    """Runs of frames showing ``cues`` as ``(first_t_ns, last_t_ns)``; gaps of frames without a
    fixation, or without a label, shorter than :data:`BRIDGE_NS` are bridged, any other cue
    ends a run."""
    hit = np.isin(frames.cue, list(cues))
    blank = np.isin(frames.cue, list(_NO_FIXATION))
    runs: list[tuple[int, int]] = []
    start = last = -1
    gap_from = -1
    for i in range(len(hit)):
        t = int(frames.t_ns[i])
        if hit[i]:
            # A stretch of unlabelled frames counts as a gap too (a source that labels only some frames).
            if start >= 0 and gap_from < 0 and t - last > BRIDGE_NS:
                gap_from = last
            if start >= 0 and gap_from >= 0 and t - gap_from > BRIDGE_NS:
                runs.append((start, last))
                start = -1
            if start < 0:
                start = t
            last, gap_from = t, -1
        elif blank[i] and start >= 0:
            if gap_from < 0:
                gap_from = t
        elif start >= 0:
            runs.append((start, last))
            start, gap_from = -1, -1
    if start >= 0:
        runs.append((start, last))
    return runs


def fixation_start(frames: FrameCues, cues: frozenset[str], anchor_ns: int) -> int | None:
    """The start of the cup fixation for a manipulation whose window starts at ``anchor_ns``."""
    return _run_start(cup_runs(frames, cues), anchor_ns)


def _run_start(runs: Sequence[tuple[int, int]], anchor_ns: int) -> int | None:
    before = [a for a, _ in runs if anchor_ns - LOOKBACK_NS <= a <= anchor_ns]
    if before:
        return before[-1]
    after = [a for a, _ in runs if anchor_ns < a <= anchor_ns + LOOKAHEAD_NS]
    return after[0] if after else None


def move_onsets(hand: PoseTrack | None) -> IntArray:
    """Each move of the hand as ``(crossing_ns, onset_ns)`` rows: its speed stays above
    :data:`DEPART_SPEED_M_S` for :data:`DEPART_HOLD_NS` from ``crossing_ns`` (a moving hand,
    not the wobble of a wrist holding still); ``onset_ns`` is that dated back to where it was
    still at rest (below :data:`REST_SPEED_M_S`), as the crossing lags the start of a smooth move."""
    if hand is None or len(hand.t_ns) < 3:
        return np.empty((0, 2), dtype=np.int64)
    t = hand.t_ns
    hold = max(round(DEPART_HOLD_NS / float(np.median(np.diff(t)))), 1)
    speed = np.nan_to_num(hand_speed(t, hand.position_m))
    fast = speed > DEPART_SPEED_M_S
    if len(t) < hold:
        return np.empty((0, 2), dtype=np.int64)
    sustained: npt.NDArray[np.bool_] = np.asarray(np.lib.stride_tricks.sliding_window_view(fast, hold).all(axis=1))
    starts = np.flatnonzero(sustained & ~np.concatenate([[False], sustained[:-1]]))
    rows = []
    for j in starts:
        k = int(j)
        while k > 0 and speed[k - 1] > REST_SPEED_M_S:
            k -= 1
        rows.append((int(t[j]), int(t[k])))
    return np.array(rows, dtype=np.int64).reshape(-1, 2)


def hand_release(hand: PoseTrack | None, t_ns: int) -> int | None:
    """When the hand holding the cup at ``t_ns`` moves away: the onset of its first move that
    gets going from ``t_ns - REST_MARGIN_NS`` on, within :data:`RELEASE_SEARCH_NS`."""
    return _release(move_onsets(hand), t_ns)


def _release(moves: IntArray, t_ns: int) -> int | None:
    later = moves[(moves[:, 0] >= t_ns - REST_MARGIN_NS) & (moves[:, 0] < t_ns + RELEASE_SEARCH_NS)]
    return int(later[0, 1]) if len(later) else None


def reach_onset(hand: PoseTrack | None, t_ns: int) -> int | None:
    """When the hand started the reach that brought it to the cup it takes at ``t_ns``: the
    onset of its last move started before ``t_ns - REST_MARGIN_NS`` (so not the move away with
    the cup itself), within :data:`LOOKBACK_NS`."""
    return _reach(move_onsets(hand), t_ns)


def _reach(moves: IntArray, t_ns: int) -> int | None:
    before = moves[(moves[:, 1] < t_ns - REST_MARGIN_NS) & (moves[:, 1] >= t_ns - LOOKBACK_NS)]
    return int(before[-1, 1]) if len(before) else None


class _Person:
    """One participant's labelled frames and hand, their cup runs and hand moves computed once
    for all of the session's manipulations (each is a pass over the whole recording)."""

    def __init__(self, frames: FrameCues, hand: PoseTrack | None) -> None:
        self.frames, self.hand = frames, hand
        self._runs: dict[frozenset[str], list[tuple[int, int]]] = {}
        self._moves: IntArray | None = None

    def fixation_start(self, action: Action, anchor_ns: int) -> int | None:
        cues = CUP_CUES[action]
        if cues not in self._runs:
            self._runs[cues] = cup_runs(self.frames, cues)
        return _run_start(self._runs[cues], anchor_ns)

    @property
    def moves(self) -> IntArray:
        if self._moves is None:
            self._moves = move_onsets(self.hand)
        return self._moves

    def end(self, carry: CarryEvent | None, fallback: int) -> tuple[int, Bound]:
        if carry is None:
            return fallback, Bound.TRIAL
        released = _release(self.moves, carry.stop_ns)
        return (released, Bound.HAND) if released is not None else (carry.stop_ns, Bound.CARRY)

    def reach_onset(self, t_ns: int) -> int | None:
        return _reach(self.moves, t_ns)


def _people(frames: Mapping[str, FrameCues], hands: Mapping[str, PoseTrack] | None) -> dict[str, _Person]:
    return {p: _Person(f, (hands or {}).get(p)) for p, f in frames.items()}


def hand_tracks(poses: Mapping[str, PoseTrack], participants: Sequence[str]) -> dict[str, PoseTrack]:
    out = {}
    for p in participants:
        track = next((poses[f"{p}/{b}"] for b in HAND_BODIES if f"{p}/{b}" in poses), None)
        if track is not None:
            out[p] = track
    return out


def _carry_for(trial: TrialSpan, who: str, carries: Sequence[CarryEvent]) -> CarryEvent | None:
    mine = [
        c
        for c in carries
        if c.cup == trial.object_name
        and c.participant == who
        and trial.start_ns - CARRY_MARGIN_NS <= c.start_ns < trial.stop_ns + CARRY_MARGIN_NS
        and c.stop_ns > trial.start_ns
    ]
    return mine[0] if mine else None


def segment_trials(
    session: str,
    trials: Mapping[str, Sequence[TrialSpan]],
    carries: Sequence[CarryEvent],
    frames: Mapping[str, FrameCues],
    hands: Mapping[str, PoseTrack] | None = None,
    *,
    conditions: Mapping[str, str] | None = None,
) -> list[Segment]:
    """One segment per trial of a known action whose participant has labelled frames."""
    out = []
    people = _people(frames, hands)
    for who, spans in sorted(trials.items()):
        if who not in people:
            continue
        person = people[who]
        for tr in spans:
            try:
                action = Action(tr.action)
            except ValueError:
                continue
            carry = _carry_for(tr, who, carries)
            stop, stop_from = person.end(carry, tr.stop_ns)
            start = person.fixation_start(action, tr.start_ns)
            start_from = Bound.LABELS
            if start is None or start >= stop:
                start, start_from = tr.start_ns, Bound.TRIAL
            if start >= stop:
                # The carry ended before the trial's marks: they bound the segment.
                stop, stop_from = tr.stop_ns, Bound.TRIAL
            out.append(
                Segment(
                    session,
                    who,
                    action,
                    tr.condition or (conditions or {}).get(tr.object_name, ""),
                    tr.object_name,
                    tr.trial_id,
                    start,
                    stop,
                    start_from,
                    stop_from,
                )
            )
    return out


def segment_carries(
    session: str,
    carries: Sequence[CarryEvent],
    frames: Mapping[str, FrameCues],
    hands: Mapping[str, PoseTrack] | None = None,
    *,
    conditions: Mapping[str, str] | None = None,
) -> list[Segment]:
    """Segments from the carries alone (a session without trials): a stint that ends with the
    cup in another hand is a handover by its carrier and a reception by the next; a stint that
    starts from a table and ends with a put-down is a pick-and-place. A cup's condition comes
    from ``conditions`` (the scene model's cups, by name), else it is ``""``."""
    out = []
    people = _people(frames, hands)
    by_cup: dict[str, list[CarryEvent]] = {}
    for c in carries:
        by_cup.setdefault(c.cup, []).append(c)
    for cup, stints in sorted(by_cup.items()):
        for k, c in enumerate(stints):
            if c.participant not in people:
                continue
            person = people[c.participant]
            prev = stints[k - 1] if k > 0 and not stints[k - 1].put_down else None
            received = prev is not None and prev.participant != c.participant
            passed_on = not c.put_down and k + 1 < len(stints) and stints[k + 1].participant != c.participant
            # A cup received and handed on again is both the receiver's reception and their handover.
            actions = [a for a, on in ((Action.RECEPTION, received), (Action.HANDOVER, passed_on)) if on]
            if not actions and c.put_down:
                actions = [Action.PICK_AND_PLACE]
            for action in actions:
                # The cup is fixated before the hand reaches for it: anchor on the reach's onset, which
                # ends at the grasp (the carry's start; a reception's is when it takes the cup).
                taken = prev.stop_ns if action is Action.RECEPTION and prev is not None else c.start_ns
                reach = person.reach_onset(taken)
                anchor = reach if reach is not None else taken
                start = person.fixation_start(action, anchor)
                start_from = Bound.LABELS
                stop, stop_from = person.end(c, c.stop_ns)
                if start is None or start >= stop:
                    start, start_from = c.start_ns, Bound.CARRY
                trial_id = f"{session}-{cup}-{k + 1}"
                out.append(
                    Segment(
                        session,
                        c.participant,
                        action,
                        (conditions or {}).get(cup, ""),
                        cup,
                        trial_id,
                        start,
                        stop,
                        start_from,
                        stop_from,
                    )
                )
    return sorted(out, key=lambda s: (s.participant, s.start_ns))


def segment_session(
    ds: DatasetReader, info: SessionInfo, frames: Mapping[str, FrameCues], streams: SessionStreams | None = None
) -> list[Segment]:
    """The session's segments: from its trials when it has any, else from its carries
    (``streams``: the session's poses and trials, when the caller has read them already)."""
    carries = read_carries(ds, info)
    if streams is None:
        streams = read_session_streams(ds, info)
    hands = hand_tracks(streams.poses, info.participants)
    conditions = scene_conditions(ds, info)
    trials = streams.trials
    if any(trials.values()):
        return segment_trials(info.id, trials, carries, frames, hands, conditions=conditions)
    return segment_carries(info.id, carries, frames, hands, conditions=conditions)


def scene_conditions(ds: DatasetReader, info: SessionInfo) -> dict[str, str]:
    """Each object's condition from the scene model stored with the session (none: empty)."""
    data = ds.attachments(info.id).get(SCENE_ATTACHMENT)
    if data is None:
        return {}
    model = SceneModel.from_json(data, where=f"{ds.root}: session {info.id!r} attachment {SCENE_ATTACHMENT}")
    return {t.name: t.condition for t in model.targets if t.condition}

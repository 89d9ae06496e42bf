"""The automatic gaze-cue labeller: a cue for every gaze sample and every world-video frame.

For each gaze sample (a ray in the world) every target of the session's scene is scored: a
ray that hits a target's shape ranks by the angle between it and the target's centre, every
hit before every miss; a ray that misses ranks by its angle to the shape over the target's
tolerance, and targets missed by more than that drop out. The best rank wins, ties go to the
target nearest in depth, and the viewer's own hand over the puzzle counts as the puzzle. No
target left gives Outlier; a sample below ``min_confidence`` or inside a blink gives No
Gaze. Which cue a target gives depends on who looks (:func:`target_cues`). Every fixation
then gets the cue most of its samples have, and the samples of the saccade before it take
that cue too (a saccade is labelled by where it lands, as the simulator's truth and a human
annotator do). With the head track, the tracker's constant gaze offset is estimated from the
fixations on small targets, taken out, and the samples labelled again
(:mod:`gazelog.annotate.offset`). A world frame takes the label of the gaze sample nearest to
it in time (the one gazelog's video overlay draws), within one frame period; a frame with no
gaze ray near it (head not tracked) is left unlabelled. Described in ``docs/labels.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gazelog.annotate.events import (
    FixationMethod,
    GazeEvent,
    detect_blinks,
    detect_fixations,
    detect_saccades,
    event_index,
)
from gazelog.annotate.geometry import RayHit, box, plane, sphere
from gazelog.annotate.offset import GazeOffset, apply_offset, estimate_offset
from gazelog.annotate.scene import PlacedTarget, SessionScene
from gazelog.annotate.scene_file import ShapeKind, TargetRole
from gazelog.annotate.streams import GazeRays, PoseTrack, TrialSpan, WorldFrames
from gazelog.cues import GazeCue
from gazelog.timebase import frame_samples, nearest_index

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

CUES = tuple(GazeCue)
_CODE = {c: i for i, c in enumerate(CUES)}
_NONE = -1
_OUTLIER, _NO_GAZE = _CODE[GazeCue.OUTLIER], _CODE[GazeCue.NO_GAZE]
#: Offset estimates, each from the labels the previous one gave.
OFFSET_PASSES = 2
#: The kind (in :class:`TargetScores`) of the viewer's own hand; the others are their role's value.
_OWN_HAND_KIND = "own_hand"
#: Subtracted from a hit's centre angle so that every hit ranks before every miss.
_HIT_RANK = 1000.0


@dataclass(frozen=True)
class LabelParams:
    fixation_method: FixationMethod = FixationMethod.IDT
    min_confidence: float = 0.6
    #: Hit targets whose centres are within this angle of the best one are a tie, which the
    #: nearest in depth wins (it hides the others). 0: only exact ties.
    tie_deg: float = 0.0
    #: Estimate the tracker's constant gaze offset from the fixations on small targets and take
    #: it out before labelling (:mod:`gazelog.annotate.offset`).
    correct_offset: bool = True


@dataclass(frozen=True)
class Labels:
    """Cue codes (into :data:`CUES`, -1 = unlabelled), scores in [0, 1], angles and target names."""

    code: IntArray
    score: FloatArray
    angle_deg: FloatArray
    target: npt.NDArray[np.object_]

    @property
    def cue(self) -> list[str]:
        return [CUES[c].value if c >= 0 else "" for c in self.code]


@dataclass(frozen=True)
class ParticipantLabels:
    participant: str
    rays: GazeRays
    frames: WorldFrames
    samples: Labels
    frame_labels: Labels
    sample_frame: IntArray
    events: tuple[GazeEvent, ...]
    #: The constant gaze offset found (and taken out of ``rays`` when ``applied``), or None.
    offset: GazeOffset | None = None


def _hit(t: PlacedTarget, rays: GazeRays) -> RayHit:
    c, q = t.at(rays.t_ns)
    o, d = rays.origin_m, rays.direction
    if t.shape.kind is ShapeKind.SPHERE:
        return sphere(o, d, c, t.shape.radius_m)
    if t.shape.kind is ShapeKind.BOX:
        s = t.shape.size_m
        return box(o, d, c, q, (s[0], s[1], s[2]))
    return plane(o, d, c, q, (t.shape.size_m[0], t.shape.size_m[1]))


def _active_object(trials: tuple[TrialSpan, ...], t_ns: IntArray) -> npt.NDArray[np.object_]:
    out = np.full(len(t_ns), "", dtype=object)
    for tr in trials:
        out[(t_ns >= tr.start_ns) & (t_ns < tr.stop_ns)] = tr.object_name
    return out


def target_cues(scene: SessionScene, viewer: str, t: PlacedTarget, t_ns: IntArray) -> IntArray:
    """The cue code ``t`` gives ``viewer`` at each time, -1 where it gives none.

    Face: the partner's face is Face (one's own face gives nothing). Hand: Own Hand or
    Other's Hand. Cup: Cup if it is the object of the viewer's current trial, Other's Cup if
    it is another participant's, else Cup for the viewer's own cups and Other's Cup for the
    others'. Puzzle: Puzzle. Final position: Final Position for its owner only.
    """
    n = len(t_ns)
    own = t.owner == viewer
    if t.role is TargetRole.FACE:
        return np.full(n, _NONE if own else _CODE[GazeCue.FACE], dtype=np.int64)
    if t.role is TargetRole.HAND:
        return np.full(n, _CODE[GazeCue.OWN_HAND if own else GazeCue.OTHER_HAND], dtype=np.int64)
    if t.role is TargetRole.PUZZLE:
        return np.full(n, _CODE[GazeCue.PUZZLE], dtype=np.int64)
    if t.role is TargetRole.FINAL_POSITION:
        return np.full(n, _CODE[GazeCue.FINAL_POSITION] if own else _NONE, dtype=np.int64)
    codes = np.full(n, _CODE[GazeCue.CUP if own else GazeCue.OTHER_CUP], dtype=np.int64)
    for p, trials in scene.trials.items():
        if p != viewer:
            codes[_active_object(trials, t_ns) == t.object_name] = _CODE[GazeCue.OTHER_CUP]
    codes[_active_object(scene.trials.get(viewer, ()), t_ns) == t.object_name] = _CODE[GazeCue.CUP]
    return codes


@dataclass(frozen=True)
class TargetScores:
    """Every target against every sample, ``(targets, samples)``: rank (lower is better, ``inf``
    when the target is no candidate; below 0 for a hit), depth, angle, quality and the cue code
    it gives; ``kinds`` the targets' roles, ``own_hand`` for the viewer's own hand."""

    names: tuple[str, ...]
    rank: FloatArray
    kinds: tuple[str, ...]
    depth: FloatArray
    angle: FloatArray
    quality: FloatArray
    codes: IntArray


def score_targets(scene: SessionScene, viewer: str, rays: GazeRays) -> TargetScores:
    n, k = len(rays.t_ns), len(scene.targets)
    rank = np.full((k, n), np.inf)
    depth = np.full((k, n), np.inf)
    angle = np.full((k, n), np.nan)
    quality = np.zeros((k, n))
    codes = np.full((k, n), _NONE, dtype=np.int64)
    for j, t in enumerate(scene.targets):
        cue = target_cues(scene, viewer, t, rays.t_ns)
        if not (cue >= 0).any():
            continue
        h = _hit(t, rays)
        hit = h.angle_deg == 0.0
        # Hits rank before every miss, by the angle to their centre; misses by angle over tolerance.
        r = np.where(hit, h.centre_deg - _HIT_RANK, h.angle_deg / t.tolerance_deg)
        quality[j] = np.where(
            hit,
            1.0 - 0.5 * np.clip(h.centre_deg / np.maximum(h.radius_deg, 1e-9), 0.0, 1.0),
            0.5 * (1.0 - h.angle_deg / t.tolerance_deg),
        )
        ok = (cue >= 0) & np.isfinite(r) & (r <= 1.0)
        rank[j] = np.where(ok, r, np.inf)
        depth[j] = np.where(ok, h.depth_m, np.inf)
        angle[j] = h.angle_deg
        codes[j] = cue
    kinds = tuple(
        _OWN_HAND_KIND if t.role is TargetRole.HAND and t.owner == viewer else t.role.value for t in scene.targets
    )
    return TargetScores(tuple(t.name for t in scene.targets), rank, kinds, depth, angle, quality, codes)


def _choose(rank: FloatArray, depth: FloatArray, tie: float) -> IntArray:
    """Per column the row of the best rank; ranks within ``tie`` of it go to the nearest in depth."""
    best = rank.min(axis=0)
    tied = rank <= best + (tie if tie > 0 else 1e-12)
    out: IntArray = np.argmin(np.where(tied, depth, np.inf), axis=0).astype(np.int64)
    return out


def label_samples(scores: TargetScores, *, tie_deg: float = 0.0) -> Labels:
    """Each sample's best target (before blinks, confidence and fixations are considered)."""
    k, n = scores.rank.shape
    if not (k and n):
        return Labels(
            np.full(n, _OUTLIER, dtype=np.int64), np.ones(n), np.full(n, np.nan), np.full(n, "", dtype=object)
        )
    choice = _choose(scores.rank, scores.depth, tie_deg)
    cols = np.arange(n)
    # The viewer's own hand over the puzzle is picking pieces: the paper's Puzzle, not Own Hand.
    own = np.array([kind == _OWN_HAND_KIND for kind in scores.kinds])
    puzzle = np.array([kind == TargetRole.PUZZLE.value for kind in scores.kinds])
    hits = scores.rank < 0
    puzzle_rank = np.where(puzzle[:, None] & hits, scores.rank, np.inf)
    best_puzzle = np.argmin(puzzle_rank, axis=0)
    switch = own[choice] & hits[choice, cols] & np.isfinite(puzzle_rank[best_puzzle, cols])
    choice = np.where(switch, best_puzzle, choice)
    found = np.isfinite(scores.rank[choice, cols])
    return Labels(
        np.where(found, scores.codes[choice, cols], _OUTLIER),
        np.where(found, np.clip(scores.quality[choice, cols], 0.0, 1.0), 1.0),
        np.where(found, scores.angle[choice, cols], np.nan),
        np.where(found, np.asarray(scores.names, dtype=object)[choice], ""),
    )


def _invalid(rays: GazeRays, blinks: list[GazeEvent], min_confidence: float) -> npt.NDArray[np.bool_]:
    bad = ~(rays.confidence >= min_confidence) | ~np.isfinite(rays.direction).all(axis=1)
    bad |= event_index(len(rays.t_ns), blinks) >= 0
    return np.asarray(bad, dtype=np.bool_)


@dataclass(frozen=True)
class _Events:
    bad: npt.NDArray[np.bool_]
    fixations: list[GazeEvent]
    saccades: list[GazeEvent]
    blinks: list[GazeEvent]


def _events(rays: GazeRays, params: LabelParams) -> _Events:
    blinks = detect_blinks(rays.t_ns, rays.confidence)
    bad = _invalid(rays, blinks, params.min_confidence)
    # Blink samples count as low confidence for the detectors, so they break fixations.
    conf = np.where(bad, 0.0, np.clip(np.nan_to_num(rays.confidence), 0.0, 1.0))
    fixations = detect_fixations(params.fixation_method, rays.t_ns, rays.direction, conf)
    saccades = detect_saccades(rays.t_ns, rays.direction, conf, fixations, min_confidence=params.min_confidence)
    return _Events(bad, fixations, saccades, blinks)


def resolve(scene: SessionScene, viewer: str, rays: GazeRays, ev: _Events, params: LabelParams) -> Labels:
    """Sample labels with one label per fixation, saccades labelled by their landing, No Gaze."""
    per_sample = label_samples(score_targets(scene, viewer, rays), tie_deg=params.tie_deg)
    code = per_sample.code.copy()
    score = per_sample.score.copy()
    angle = per_sample.angle_deg.copy()
    target = per_sample.target.copy()
    bad, fixations = ev.bad, ev.fixations
    fix_of = event_index(len(code), fixations)
    for f in range(len(fixations)):
        members = np.flatnonzero(fix_of == f)
        idx = members[~bad[members]]
        if not len(idx):
            continue
        # A fixation is one label, the cue most of its samples have (a vote beats averaging the
        # ranks, which would favour big targets that noisy samples hit more often).
        votes = np.bincount(code[idx], minlength=len(CUES))
        win = int(np.argmax(votes))
        agree = idx[code[idx] == win]
        code[members] = win
        score[members] = float(np.mean(per_sample.score[agree])) * votes[win] / len(idx)
        finite = per_sample.angle_deg[agree][np.isfinite(per_sample.angle_deg[agree])]
        angle[members] = float(np.median(finite)) if len(finite) else np.nan
        names, counts = np.unique(per_sample.target[agree].astype(str), return_counts=True)
        target[members] = names[int(np.argmax(counts))]
    starts = np.array([e.start_index for e in fixations], dtype=np.int64)
    for e in ev.saccades:
        nxt = int(np.searchsorted(starts, e.stop_index))
        if nxt < len(fixations):
            s = slice(e.start_index, e.stop_index)
            landing = fixations[nxt].start_index
            code[s], score[s], angle[s], target[s] = code[landing], score[landing], angle[landing], target[landing]
    code[bad] = _NO_GAZE
    score[bad] = 1.0 - np.clip(np.nan_to_num(rays.confidence[bad]), 0.0, 1.0)
    angle[bad] = np.nan
    target[bad] = ""
    return Labels(code, score, angle, target)


def label_participant(
    scene: SessionScene,
    viewer: str,
    rays: GazeRays,
    frames: WorldFrames,
    params: LabelParams | None = None,
    *,
    head: PoseTrack | None = None,
) -> ParticipantLabels:
    """Label one participant's gaze samples and world frames; with the ``head`` track (and
    ``params.correct_offset``) the constant gaze offset is estimated and taken out first."""
    params = params or LabelParams()
    ev = _events(rays, params)
    samples = resolve(scene, viewer, rays, ev, params)
    offset = None
    measured = rays
    if head is not None and params.correct_offset and len(rays.t_ns):
        by_name = {t.name: t for t in scene.targets}
        # Estimate from the labels, relabel, estimate again from the better labels (on the
        # measured rays each time), relabel: the second estimate is the one kept.
        for _ in range(OFFSET_PASSES):
            targets = [by_name.get(str(samples.target[f.start_index])) for f in ev.fixations]
            found = estimate_offset(measured, head, ev.fixations, targets, ~ev.bad)
            if found is None or not found.applied:
                offset = offset or found
                break
            offset = found
            rays = apply_offset(measured, head, found)
            samples = resolve(scene, viewer, rays, ev, params)
    nearest, sample_frame = _frames(frames.t_ns, rays.t_ns)
    have = nearest >= 0
    at = np.where(have, nearest, 0)
    n = len(samples.code)
    frame_labels = Labels(
        np.where(have, samples.code[at] if n else _NONE, _NONE),
        np.where(have, samples.score[at] if n else np.nan, np.nan),
        np.where(have, samples.angle_deg[at] if n else np.nan, np.nan),
        np.where(have, samples.target[at] if n else "", ""),
    )
    events = tuple(sorted([*ev.fixations, *ev.saccades, *ev.blinks], key=lambda e: (e.start_ns, e.kind.value)))
    return ParticipantLabels(viewer, rays, frames, samples, frame_labels, sample_frame, events, offset)


def _frames(frame_t: IntArray, sample_t: IntArray) -> tuple[IntArray, IntArray]:
    """For each frame the nearest sample within one frame period (-1 if none); for each sample its nearest frame."""
    if len(frame_t) == 0:
        return np.full(0, -1, dtype=np.int64), np.zeros(len(sample_t), dtype=np.int64)
    return frame_samples(frame_t, sample_t), nearest_index(frame_t, sample_t).astype(np.int64)

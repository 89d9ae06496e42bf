"""Tests for gazelog.annotate.events: fixations (I-DT, I-VT), saccades and blinks on synthetic gaze with known truth."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gazelog.annotate.events import (
    BlinkParams,
    FixationMethod,
    GazeEvent,
    GazeEventKind,
    IDTParams,
    IVTParams,
    angular_velocity_deg_s,
    detect_blinks,
    detect_fixations,
    detect_fixations_idt,
    detect_fixations_ivt,
    detect_saccades,
    event_index,
)
from gazelog.errors import InvalidDataError

EPOCH_NS = 1_700_000_000_000_000_000
MS = 1_000_000
FAST = settings(max_examples=80, deadline=None)
FloatArray = npt.NDArray[np.float64]


def unit(yaw_deg: npt.ArrayLike, pitch_deg: npt.ArrayLike) -> FloatArray:
    y, p = np.radians(yaw_deg), np.radians(pitch_deg)
    return np.stack([np.cos(p) * np.sin(y), np.sin(p), np.cos(p) * np.cos(y)], axis=-1)


def angle_deg(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    return math.degrees(math.acos(min(1.0, float(np.dot(a, b)))))


@dataclass
class Segment:
    kind: str  # fix | sac | blink | pursuit
    t0_ns: int  # relative to the first sample
    t1_ns: int
    start: tuple[float, float]  # yaw, pitch in degrees
    end: tuple[float, float]
    first: int = 0  # sample index range [first, stop)
    stop: int = 0

    @property
    def amplitude_deg(self) -> float:
        return angle_deg(unit(*self.start), unit(*self.end))


@dataclass
class Gaze:
    t: npt.NDArray[np.int64]
    d: FloatArray
    c: FloatArray
    segments: list[Segment] = field(default_factory=list)

    def of(self, kind: str) -> list[Segment]:
        return [s for s in self.segments if s.kind == kind]


def synth(plan: Sequence[tuple[Any, ...]], *, seed: int, rate_hz: float = 200.0, noise_deg: float = 0.07) -> Gaze:
    """Gaze following ``plan``: ("fix", ms, yaw, pitch), ("blink", ms), ("pursuit", ms, yaw_deg_s).

    Two fixations in a row are joined by a min-jerk saccade lasting 21 ms + 2.2 ms/deg; after a
    blink the eye is simply somewhere else. ``noise_deg`` is the per-axis Gaussian noise.
    Blinks have confidence in [0, 0.05] and garbage directions; other samples [0.85, 1].
    """
    rng = np.random.default_rng(seed)
    segs: list[Segment] = []
    now = 0
    here = (0.0, 0.0)
    after_fix = False
    for item in plan:
        kind, ms = str(item[0]), int(item[1])
        if kind == "fix":
            there = (float(item[2]), float(item[3]))
            if after_fix and there != here:
                amp = angle_deg(unit(*here), unit(*there))
                dur = round((21.0 + 2.2 * amp) * MS)
                segs.append(Segment("sac", now, now + dur, here, there))
                now += dur
            segs.append(Segment("fix", now, now + ms * MS, there, there))
            here, after_fix = there, True
        elif kind == "blink":
            segs.append(Segment("blink", now, now + ms * MS, here, here))
            after_fix = False
        else:
            there = (here[0] + float(item[2]) * ms / 1000.0, here[1])
            segs.append(Segment("pursuit", now, now + ms * MS, here, there))
            here, after_fix = there, True
        now = segs[-1].t1_ns
    period = 1e9 / rate_hz
    n = math.ceil(now / period)
    t_rel = np.rint(np.arange(n) * period).astype(np.int64)
    yaw, pitch = np.zeros(n), np.zeros(n)
    conf = rng.uniform(0.85, 1.0, n)
    blink = np.zeros(n, dtype=bool)
    for s in segs:
        s.first, s.stop = (int(i) for i in np.searchsorted(t_rel, [s.t0_ns, s.t1_ns]))
        sl = slice(s.first, s.stop)
        tau = (t_rel[sl] - s.t0_ns) / (s.t1_ns - s.t0_ns)
        f = 10 * tau**3 - 15 * tau**4 + 6 * tau**5 if s.kind == "sac" else tau
        yaw[sl] = s.start[0] + (s.end[0] - s.start[0]) * f
        pitch[sl] = s.start[1] + (s.end[1] - s.start[1]) * f
        if s.kind == "blink":
            blink[sl] = True
    yaw += rng.normal(0.0, noise_deg, n)
    pitch += rng.normal(0.0, noise_deg, n)
    nb = int(blink.sum())
    yaw[blink] += rng.uniform(-40, 40, nb)
    pitch[blink] += rng.uniform(-40, 40, nb)
    conf[blink] = rng.uniform(0.0, 0.05, nb)
    return Gaze(EPOCH_NS + t_rel, unit(yaw, pitch), conf, segs)


SCENE = [
    ("fix", 180, 0.0, 0.0),
    ("fix", 200, 10.0, 0.0),
    ("fix", 160, 10.0, 6.0),
    ("fix", 210, -5.0, 2.0),
    ("fix", 190, -5.0, -8.0),
    ("fix", 170, 3.0, -4.0),
]


def assert_fixation_bounds(ev: GazeEvent, tr: Segment) -> None:
    """A min-jerk saccade moves 0.13 and 0.84 deg in its first (and last) 5 and 10 ms: still within
    the dispersion, so an I-DT fixation takes up to three samples of the saccades around it."""
    assert -3 <= ev.start_index - tr.first <= 1
    assert -1 <= ev.stop_index - tr.stop <= 3


def check_tiling(events: list[GazeEvent], t: npt.NDArray[np.int64]) -> None:
    """Events lie inside the input, in order, without overlap, with the documented times."""
    n = len(t)
    for a, b in itertools.pairwise(events):
        assert a.stop_index <= b.start_index
    for ev in events:
        assert 0 <= ev.start_index < ev.stop_index <= n
        assert ev.start_ns == t[ev.start_index]
        assert ev.stop_ns == (t[ev.stop_index] if ev.stop_index < n else t[-1] + 1)
        assert ev.duration_ns == ev.stop_ns - ev.start_ns


# ----------------------------------------------------------------------------- I-DT


def test_idt_finds_each_fixation_with_its_boundaries_and_direction() -> None:
    g = synth(SCENE, seed=1, noise_deg=0.1)
    fixations = detect_fixations_idt(g.t, g.d, g.c)
    truth = g.of("fix")
    assert len(fixations) == len(truth)
    check_tiling(fixations, g.t)
    for ev, tr in zip(fixations, truth, strict=True):
        assert ev.kind is GazeEventKind.FIXATION
        assert_fixation_bounds(ev, tr)
        assert angle_deg(ev.direction, unit(*tr.start)) < 0.2
        assert 0.2 < ev.dispersion_deg <= 1.5
        assert 0.9 < ev.confidence < 1.0
        assert math.isfinite(ev.peak_velocity_deg_s)


def test_idt_is_right_in_most_scenes_and_never_far_off() -> None:
    # Pupil's greedy I-DT starts a window at the first sample whose 80 ms fit: after a large
    # saccade that is in its landing tail, up to ~1.3 deg short of the target, which uses up
    # dispersion and now and then cuts a fixation in two or short: over 200 such scenes at
    # 0.1 deg of noise, 86% came out exactly right (94% at 0.07 deg).
    exact = 0
    for seed in range(20):
        g = synth(SCENE, seed=100 + seed, noise_deg=0.1)
        fixations = detect_fixations_idt(g.t, g.d, g.c)
        truth = g.of("fix")
        ok = len(fixations) == len(truth)
        for ev in fixations:
            tr = max(truth, key=lambda s: min(s.stop, ev.stop_index) - max(s.first, ev.start_index))
            assert tr.first - 3 <= ev.start_index < ev.stop_index <= tr.stop + 3
            assert angle_deg(ev.direction, unit(*tr.start)) < 0.5
            assert ev.dispersion_deg <= 1.5
        if ok:
            for ev, tr in zip(fixations, truth, strict=True):
                ok = ok and -3 <= ev.start_index - tr.first <= 1 and -1 <= ev.stop_index - tr.stop <= 3
                ok = ok and angle_deg(ev.direction, unit(*tr.start)) < 0.2
        exact += ok
    assert exact >= 14


def test_idt_max_duration_splits_a_long_fixation_into_adjacent_pieces() -> None:
    g = synth([("fix", 200, 0.0, 0.0), ("fix", 600, 8.0, 0.0), ("fix", 200, 0.0, 0.0)], seed=2, noise_deg=0.14)
    long = g.of("fix")[1]
    pieces = [ev for ev in detect_fixations_idt(g.t, g.d, g.c) if long.first - 2 <= ev.start_index < long.stop]
    assert len(pieces) == 3  # 600 ms at 200 Hz: 45 + 45 + 30 samples
    assert_fixation_bounds(pieces[0]._replace(stop_index=long.stop), long)
    assert_fixation_bounds(pieces[-1]._replace(start_index=long.first), long)
    for a, b in itertools.pairwise(pieces):
        assert a.stop_index == b.start_index  # contiguous: the next window starts at the next sample
    for ev in pieces:
        assert g.t[ev.stop_index - 1] - g.t[ev.start_index] <= 220 * MS
        assert angle_deg(ev.direction, unit(8.0, 0.0)) < 0.2
    # Adjacent pieces leave no samples between them, so no saccade is reported inside the fixation.
    saccades = detect_saccades(g.t, g.d, g.c, detect_fixations_idt(g.t, g.d, g.c))
    assert len(saccades) == 2
    assert all(s.stop_index <= long.first + 2 or s.start_index >= long.stop - 2 for s in saccades)


def test_idt_parameters_change_the_result_as_documented() -> None:
    g = synth([("fix", 600, 0.0, 0.0)], seed=3, noise_deg=0.14)
    one = detect_fixations_idt(g.t, g.d, g.c, IDTParams(max_duration_ns=1_000_000_000))
    assert len(one) == 1
    assert (one[0].start_index, one[0].stop_index) == (0, len(g.t))
    assert one[0].stop_ns == g.t[-1] + 1
    # A dispersion below the noise leaves no window of 80 ms.
    assert detect_fixations_idt(g.t, g.d, g.c, IDTParams(max_dispersion_deg=0.05)) == []
    # A minimum duration longer than the recording neither.
    assert detect_fixations_idt(g.t, g.d, g.c, IDTParams(min_duration_ns=700 * MS, max_duration_ns=800 * MS)) == []


def reference_idt(t: npt.NDArray[np.int64], d: FloatArray, c: FloatArray, p: IDTParams) -> list[tuple[int, int]]:
    """The documented I-DT written out naively: grow, slide, take the longest window."""
    keep = [i for i in range(len(t)) if np.isfinite(d[i]).all() and c[i] >= p.min_confidence]
    v = d[keep]
    ang = np.degrees(np.arccos(np.clip(v @ v.T, -1.0, 1.0)))
    tk = t[keep]
    out, i = [], 0
    while i < len(keep):
        j = i + 1
        while j < len(keep) and tk[j] - tk[i] < p.min_duration_ns:
            j += 1
        if j >= len(keep):
            break
        if tk[j] - tk[i] > p.max_duration_ns or ang[i : j + 1, i : j + 1].max() > p.max_dispersion_deg:
            i += 1
            continue
        k = j
        while (
            k + 1 < len(keep)
            and tk[k + 1] - tk[i] <= p.max_duration_ns
            and ang[i : k + 2, i : k + 2].max() <= p.max_dispersion_deg
        ):
            k += 1
        out.append((keep[i], keep[k] + 1))
        i = k + 1
    return out


def random_gaze(seed: int, n: int, rate_hz: float, jump_p: float, bad_p: float) -> Gaze:
    """A random walk with jumps, irregular sample times, low-confidence and NaN samples."""
    rng = np.random.default_rng(seed)
    period = 1e9 / rate_hz
    t = EPOCH_NS + np.cumsum(rng.integers(int(0.6 * period), int(1.4 * period), n)).astype(np.int64)
    steps = rng.normal(0.0, 0.3, (n, 2))
    steps[rng.random(n) < jump_p] *= 25
    walk = np.cumsum(steps, axis=0)
    d = unit(walk[:, 0], walk[:, 1])
    c = rng.uniform(0.7, 1.0, n)
    c[rng.random(n) < bad_p] = rng.uniform(0.0, 0.6)
    d[rng.random(n) < bad_p / 2] = np.nan
    return Gaze(t, d, c)


@FAST
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 160),
    rate_hz=st.sampled_from([60.0, 120.0, 200.0]),
    jump_p=st.floats(0.0, 0.1),
    bad_p=st.floats(0.0, 0.2),
    max_dispersion_deg=st.floats(0.5, 3.0),
)
def test_idt_matches_the_naive_reference(  # noqa: PLR0917 (hypothesis passes them by keyword)
    seed: int, n: int, rate_hz: float, jump_p: float, bad_p: float, max_dispersion_deg: float
) -> None:
    g = random_gaze(seed, n, rate_hz, jump_p, bad_p)
    p = IDTParams(max_dispersion_deg=max_dispersion_deg)
    got = [(ev.start_index, ev.stop_index) for ev in detect_fixations_idt(g.t, g.d, g.c, p)]
    assert got == reference_idt(g.t, g.d, g.c, p)


# ----------------------------------------------------------------------------- I-VT


def test_ivt_finds_each_fixation_with_its_boundaries_and_direction() -> None:
    g = synth(SCENE, seed=4)
    fixations = detect_fixations_ivt(g.t, g.d, g.c)
    truth = g.of("fix")
    assert len(fixations) == len(truth)
    check_tiling(fixations, g.t)
    for ev, tr in zip(fixations, truth, strict=True):
        # The 20 ms smoothing lets the speed rise a sample or two before the eye moves.
        assert abs(ev.start_index - tr.first) <= 3
        assert abs(ev.stop_index - tr.stop) <= 3
        assert angle_deg(ev.direction, unit(*tr.start)) < 0.2


def test_ivt_drops_fixations_shorter_than_the_minimum_duration() -> None:
    plan = [
        ("fix", 250, 0.0, 0.0),
        ("fix", 60, 8.0, 0.0),
        ("fix", 250, 8.0, 8.0),
        ("fix", 80, 0.0, 8.0),
        ("fix", 250, -8.0, 0.0),
    ]
    g = synth(plan, seed=5)
    truth = g.of("fix")
    fixations = detect_fixations_ivt(g.t, g.d, g.c)
    assert len(fixations) == 3
    for ev, tr in zip(fixations, truth[::2], strict=True):
        assert abs(ev.start_index - tr.first) <= 3
        assert g.t[ev.stop_index - 1] - g.t[ev.start_index] >= 100 * MS
    # Lowering the minimum duration brings them back.
    assert len(detect_fixations_ivt(g.t, g.d, g.c, IVTParams(min_duration_ns=40 * MS))) == 5


def test_smooth_pursuit_is_one_ivt_fixation_but_split_by_idt() -> None:
    g = synth([("pursuit", 1000, 10.0)], seed=6, noise_deg=0.03)
    ivt = detect_fixations_ivt(g.t, g.d, g.c)
    assert len(ivt) == 1
    assert ivt[0].start_index <= 2
    assert ivt[0].stop_index >= len(g.t) - 2
    assert 9.0 < ivt[0].dispersion_deg < 10.5  # 10 deg of pursuit, plus noise
    idt = detect_fixations_idt(g.t, g.d, g.c)
    assert len(idt) >= 5  # 1.5 deg at 10 deg/s is ~150 ms per piece
    assert all(ev.dispersion_deg <= 1.5 for ev in idt)
    # With no smoothing, 0.03 deg of noise at 200 Hz is already ~10 deg/s of velocity noise.
    raw = angular_velocity_deg_s(g.t, g.d)
    assert np.nanpercentile(raw, 99) > 20.0


@pytest.mark.parametrize("noise_deg", [0.0, 0.05])
def test_dispersion_of_a_long_fixation_is_the_largest_pairwise_angle(noise_deg: float) -> None:
    # 3 s of slow drift is one I-VT fixation of 600 samples: its dispersion comes from the convex
    # hull of the directions (a noise-free drift is a degenerate, collinear hull).
    g = synth([("pursuit", 3000, 4.0)], seed=15, noise_deg=noise_deg)
    (ev,) = detect_fixations_ivt(g.t, g.d, g.c)
    w = g.d[ev.start_index : ev.stop_index]
    i, j = np.unravel_index(np.argmin(w @ w.T), (len(w), len(w)))
    assert ev.dispersion_deg == pytest.approx(angle_deg(w[i], w[j]), abs=1e-6)
    assert ev.dispersion_deg == pytest.approx(12.0, abs=0.5)


# ----------------------------------------------------------------------------- invalid samples


def test_low_confidence_and_nan_samples_are_excluded() -> None:
    g = synth([("fix", 150, 0.0, 0.0), ("fix", 200, 6.0, 0.0), ("fix", 150, 0.0, 0.0)], seed=7, noise_deg=0.1)
    mid = g.of("fix")[1]
    rng = np.random.default_rng(70)
    inside = np.arange(mid.first + 3, mid.stop - 3)
    wild = rng.choice(inside, size=4, replace=False)
    d, c = g.d.copy(), g.c.copy()
    d[wild] = unit(rng.uniform(15, 25, 4), rng.uniform(-10, 10, 4))
    c[wild] = rng.uniform(0.0, 0.5, 4)
    d[wild[0]] = np.nan  # a missing sample, high confidence or not
    c[wild[0]] = 1.0
    idt = detect_fixations_idt(g.t, d, c)
    assert len(idt) == 3
    ev = idt[1]
    assert_fixation_bounds(ev, mid)
    assert angle_deg(ev.direction, unit(6.0, 0.0)) < 0.2
    assert ev.dispersion_deg < 1.5
    assert ev.confidence == pytest.approx(np.mean(np.delete(c[ev.start_index : ev.stop_index], wild - ev.start_index)))
    # The same samples at full confidence break the fixation apart.
    c_high = np.where(np.isfinite(d).all(axis=1), np.maximum(c, 0.9), c)
    broken = detect_fixations_idt(g.t, d, c_high)
    assert not any(e.start_index <= mid.first + 3 and e.stop_index >= mid.stop - 3 for e in broken)
    # I-VT: an invalid sample ends a run, so a block of them cuts a fixation in two.
    c_block = g.c.copy()
    c_block[10:18] = 0.1  # inside the first fixation, samples [0, 30)
    ivt = detect_fixations_ivt(g.t, g.d, c_block, IVTParams(min_duration_ns=40 * MS))
    assert [(e.start_index, e.stop_index) for e in ivt[:2]] == [(0, 10), (18, ivt[1].stop_index)]
    assert abs(ivt[1].stop_index - 30) <= 3


# ----------------------------------------------------------------------------- saccades


def test_saccades_between_fixations_with_amplitude_and_peak_velocity() -> None:
    g = synth(SCENE, seed=8, noise_deg=0.1)
    fixations = detect_fixations_idt(g.t, g.d, g.c)
    saccades = detect_saccades(g.t, g.d, g.c, fixations)
    truth = g.of("sac")
    assert len(saccades) == len(truth) == 5
    check_tiling(sorted(fixations + saccades, key=lambda e: e.start_index), g.t)
    for s, tr, f1, f2 in zip(saccades, truth, fixations, fixations[1:], strict=False):
        assert s.kind is GazeEventKind.SACCADE
        assert (s.start_index, s.stop_index) == (f1.stop_index, f2.start_index)
        assert 0 <= s.start_index - tr.first <= 3  # see the I-DT boundary test
        assert -3 <= s.stop_index - tr.stop <= 0
        assert s.dispersion_deg == pytest.approx(tr.amplitude_deg, abs=0.5)
        # Min-jerk peak speed is 1.875 x amplitude / duration.
        peak = 1.875 * tr.amplitude_deg / ((tr.t1_ns - tr.t0_ns) / 1e9)
        assert 0.75 * peak < s.peak_velocity_deg_s < 1.25 * peak
    # The same from I-VT fixations.
    ivt = detect_fixations_ivt(g.t, g.d, g.c)
    amplitudes = [s.dispersion_deg for s in detect_saccades(g.t, g.d, g.c, ivt)]
    assert amplitudes == pytest.approx([s.amplitude_deg for s in truth], abs=0.5)


def test_no_saccade_across_a_blink_or_a_long_gap() -> None:
    plan = [("fix", 200, 0.0, 0.0), ("blink", 150), ("fix", 200, 5.0, 0.0), ("fix", 200, 12.0, 3.0)]
    g = synth(plan, seed=9)
    fixations = detect_fixations_idt(g.t, g.d, g.c)
    assert len(fixations) == 3
    saccades = detect_saccades(g.t, g.d, g.c, fixations)
    assert len(saccades) == 1
    assert saccades[0].start_index > g.of("blink")[0].stop
    assert saccades[0].dispersion_deg == pytest.approx(g.of("sac")[0].amplitude_deg, abs=0.5)
    assert detect_saccades(g.t, g.d, g.c, fixations, max_saccade_ns=10 * MS) == []


# ----------------------------------------------------------------------------- blinks


def test_blinks_from_confidence_drops() -> None:
    plan = [
        ("fix", 400, 0.0, 0.0),
        ("blink", 100),
        ("fix", 500, 5.0, 0.0),
        ("blink", 200),
        ("fix", 500, 0.0, 5.0),
        ("blink", 300),
        ("fix", 400, 0.0, 0.0),
    ]
    g = synth(plan, seed=10)
    blinks = detect_blinks(g.t, g.c)
    truth = g.of("blink")
    assert len(blinks) == 3
    check_tiling(blinks, g.t)
    for b, tr in zip(blinks, truth, strict=True):
        assert b.kind is GazeEventKind.BLINK
        assert abs(b.start_ns - (EPOCH_NS + tr.t0_ns)) <= 30 * MS
        assert abs(b.stop_ns - (EPOCH_NS + tr.t1_ns)) <= 30 * MS
        # Pupil's blink confidence: the mean |response| over the blink, so a blink longer than
        # the filter, with a flat response in its middle, scores lower.
        assert 0.35 < b.confidence <= 1.0
        assert all(math.isnan(x) for x in (*b.direction, b.dispersion_deg, b.peak_velocity_deg_s))
    # Fixations and blinks together: blinks passed last win where they overlap.
    events = detect_fixations_idt(g.t, g.d, g.c) + blinks
    idx = event_index(len(g.t), events)
    for k, b in enumerate(blinks):
        assert (idx[b.start_index : b.stop_index] == len(events) - 3 + k).all()


def test_blinks_ignore_short_dips_and_clean_data() -> None:
    rng = np.random.default_rng(11)
    n = 2000
    t = EPOCH_NS + np.arange(n, dtype=np.int64) * 5 * MS
    c = rng.uniform(0.85, 1.0, n)
    assert detect_blinks(t, c) == []
    c[rng.choice(n, 40, replace=False)] = 0.0  # isolated single-sample dropouts
    assert detect_blinks(t, c) == []
    c[1000:1030] = 0.0  # 150 ms
    (b,) = detect_blinks(t, c)
    assert (b.start_index, b.stop_index) == (1000, 1030)
    # A higher onset threshold than the response can reach finds nothing.
    assert detect_blinks(t, c, BlinkParams(onset_threshold=1.2)) == []


def test_two_blinks_in_quick_succession_are_two_blinks() -> None:
    rng = np.random.default_rng(12)
    n = 600
    t = EPOCH_NS + np.arange(n, dtype=np.int64) * 5 * MS
    c = rng.uniform(0.85, 1.0, n)
    c[200:240] = 0.02  # 200 ms, eyes open 100 ms, then 150 ms
    c[260:290] = 0.02
    blinks = detect_blinks(t, c)
    assert [(b.start_index, b.stop_index) for b in blinks] == [(200, 240), (260, 290)]


# ----------------------------------------------------------------------------- velocity, dispatch, index


def test_angular_velocity_of_a_constant_rotation() -> None:
    t = EPOCH_NS + np.cumsum(np.array([0, 5, 4, 6, 5, 5, 7, 3, 5, 5], dtype=np.int64) * MS)
    yaw = 30.0 * (t - t[0]) / 1e9  # 30 deg/s
    d = unit(yaw, np.zeros_like(yaw))
    v = angular_velocity_deg_s(t, d)
    assert np.isnan(v[-1])
    assert v[:-1] == pytest.approx(30.0, rel=1e-9)
    d[4] = np.nan
    v = angular_velocity_deg_s(t, d)
    assert np.isnan(v[[3, 4, 9]]).all()
    assert v[[0, 1, 2, 5, 6, 7, 8]] == pytest.approx(30.0, rel=1e-9)
    # Smoothing keeps a uniform rotation's speed: each average sits at its window's mean time.
    vs = angular_velocity_deg_s(t, unit(yaw, np.zeros_like(yaw)), smoothing_ns=12 * MS)
    assert vs[:-1] == pytest.approx(30.0, rel=1e-6)
    vs = angular_velocity_deg_s(t, d, smoothing_ns=12 * MS)  # and next to the missing sample
    assert np.isnan(vs[[3, 4, 9]]).all()
    assert vs[[0, 1, 2, 5, 6, 7, 8]] == pytest.approx(30.0, rel=1e-6)
    assert angular_velocity_deg_s(t[:1], d[:1]).shape == (1,)


def test_detect_fixations_dispatches_on_the_method() -> None:
    g = synth(SCENE[:3], seed=13)
    assert detect_fixations("idt", g.t, g.d, g.c) == detect_fixations_idt(g.t, g.d, g.c)
    assert detect_fixations(FixationMethod.IVT, g.t, g.d, g.c) == detect_fixations_ivt(g.t, g.d, g.c)
    p = IVTParams(min_duration_ns=50 * MS)
    assert detect_fixations(FixationMethod.IVT, g.t, g.d, g.c, p) == detect_fixations_ivt(g.t, g.d, g.c, p)
    with pytest.raises(InvalidDataError) as err:
        detect_fixations(FixationMethod.IDT, g.t, g.d, g.c, p)
    assert err.value.where == "params"
    assert err.value.found == "IVTParams"
    with pytest.raises(InvalidDataError) as err:
        detect_fixations("hmm", g.t, g.d, g.c)
    assert err.value.where == "method"


def test_event_index_maps_samples_and_later_events_win() -> None:
    def ev(a: int, b: int) -> GazeEvent:
        return GazeEvent(GazeEventKind.FIXATION, a, b, a, b, (0.0, 0.0, 1.0), 0.0, 0.0, 1.0)

    assert event_index(8, [ev(1, 3), ev(5, 8)]).tolist() == [-1, 0, 0, -1, -1, 1, 1, 1]
    assert event_index(6, [ev(0, 4), ev(2, 3)]).tolist() == [0, 0, 1, 0, -1, -1]
    assert event_index(0, []).tolist() == []
    with pytest.raises(InvalidDataError) as err:
        event_index(4, [ev(1, 3), ev(3, 5)])
    assert err.value.where == "events[1]"
    assert err.value.expected == "0 <= start_index <= stop_index <= 4"


def test_empty_and_tiny_inputs() -> None:
    t = np.zeros(0, dtype=np.int64)
    d = np.zeros((0, 3))
    c = np.zeros(0)
    assert detect_fixations_idt(t, d, c) == []
    assert detect_fixations_ivt(t, d, c) == []
    assert detect_saccades(t, d, c, []) == []
    assert detect_blinks(t, c) == []
    assert angular_velocity_deg_s(t, d).shape == (0,)
    assert event_index(0, []).shape == (0,)
    one_t, one_d, one_c = np.array([EPOCH_NS]), np.array([[0.0, 0.0, 1.0]]), np.array([1.0])
    assert detect_fixations_idt(one_t, one_d, one_c) == []  # a window needs two samples
    assert detect_fixations_ivt(one_t, one_d, one_c, IVTParams(min_duration_ns=0)) == []  # no interval
    assert detect_blinks(one_t, one_c) == []


# ----------------------------------------------------------------------------- bad input

GOOD_T = EPOCH_NS + np.arange(5, dtype=np.int64) * 5 * MS
GOOD_D = unit(np.arange(5.0), np.zeros(5))
GOOD_C = np.full(5, 0.9)


@pytest.mark.parametrize(
    ("t", "d", "c", "where", "expected"),
    [
        (GOOD_T.astype(float), GOOD_D, GOOD_C, "t_ns", "int64 nanoseconds"),
        (GOOD_T[::-1].copy(), GOOD_D, GOOD_C, "t_ns[1]", "strictly increasing times"),
        (GOOD_T, GOOD_D[:, :2], GOOD_C, "direction", "shape (5, 3), as t_ns"),
        (GOOD_T, GOOD_D * 2.0, GOOD_C, "direction[0]", "a unit vector (norm 1 +- 1e-05)"),
        (
            GOOD_T,
            np.where(np.arange(5)[:, None] == 3, np.inf, GOOD_D),
            GOOD_C,
            "direction[3]",
            "a finite unit vector or NaN",
        ),
        (GOOD_T, GOOD_D, GOOD_C[:4], "confidence", "shape (5,), as t_ns"),
        (GOOD_T, GOOD_D, np.array([0.9, 0.9, 1.5, 0.9, 0.9]), "confidence[2]", "a confidence in [0, 1]"),
        (GOOD_T, GOOD_D, np.array([0.9, np.nan, 0.9, 0.9, 0.9]), "confidence[1]", "a confidence in [0, 1]"),
    ],
)
def test_bad_inputs_name_the_argument(
    t: npt.NDArray[Any], d: npt.NDArray[Any], c: npt.NDArray[Any], where: str, expected: str
) -> None:
    for detect in (detect_fixations_idt, detect_fixations_ivt):
        with pytest.raises(InvalidDataError) as err:
            detect(t, d, c)
        assert err.value.where == where
        assert err.value.expected == expected
        assert str(err.value.found)


def test_bad_found_values_are_reported() -> None:
    with pytest.raises(InvalidDataError) as err:
        detect_fixations_idt(GOOD_T, GOOD_D * 2.0, GOOD_C)
    assert err.value.found == "norm 2"
    with pytest.raises(InvalidDataError) as err:
        detect_blinks(GOOD_T, np.array([0.9, 0.9, -0.1, 0.9, 0.9]))
    assert (err.value.where, err.value.found) == ("confidence[2]", -0.1)
    with pytest.raises(InvalidDataError) as err:
        angular_velocity_deg_s(GOOD_T, GOOD_D[:3])
    assert (err.value.where, err.value.found) == ("direction", "shape (3, 3)")


@pytest.mark.parametrize(
    ("make", "where"),
    [
        (lambda: IDTParams(max_dispersion_deg=0.0), "IDTParams.max_dispersion_deg"),
        (lambda: IDTParams(min_duration_ns=-1), "IDTParams.min_duration_ns"),
        (lambda: IDTParams(max_duration_ns=50 * MS), "IDTParams.max_duration_ns"),
        (lambda: IDTParams(min_confidence=1.1), "IDTParams.min_confidence"),
        (lambda: IVTParams(velocity_threshold_deg_s=-5.0), "IVTParams.velocity_threshold_deg_s"),
        (lambda: IVTParams(min_duration_ns=0.1), "IVTParams.min_duration_ns"),  # type: ignore[arg-type]
        (lambda: IVTParams(smoothing_ns=-1), "IVTParams.smoothing_ns"),
        (lambda: BlinkParams(filter_length_ns=0), "BlinkParams.filter_length_ns"),
        (lambda: BlinkParams(onset_threshold=math.nan), "BlinkParams.onset_threshold"),
    ],
)
def test_bad_parameters_raise(make: Callable[[], object], where: str) -> None:
    with pytest.raises(InvalidDataError) as err:
        make()
    assert err.value.where == where


def test_saccades_need_ordered_fixations() -> None:
    g = synth(SCENE[:3], seed=14)
    fixations = detect_fixations_idt(g.t, g.d, g.c)
    with pytest.raises(InvalidDataError) as err:
        detect_saccades(g.t, g.d, g.c, fixations[::-1])
    assert err.value.where == "fixations[1]"
    assert err.value.expected == "fixations in time order, not overlapping"
    blinkish = fixations[0]._replace(kind=GazeEventKind.BLINK)
    with pytest.raises(InvalidDataError) as err:
        detect_saccades(g.t, g.d, g.c, [blinkish])
    assert err.value.where == "fixations[0]"


# ----------------------------------------------------------------------------- properties


@FAST
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 400),
    rate_hz=st.sampled_from([60.0, 120.0, 200.0]),
    jump_p=st.floats(0.0, 0.15),
    bad_p=st.floats(0.0, 0.3),
)
def test_events_lie_within_the_input_and_never_overlap(
    seed: int, n: int, rate_hz: float, jump_p: float, bad_p: float
) -> None:
    g = random_gaze(seed, n, rate_hz, jump_p, bad_p)
    idt = detect_fixations_idt(g.t, g.d, g.c)
    ivt = detect_fixations_ivt(g.t, g.d, g.c)
    blinks = detect_blinks(g.t, g.c)
    for fixations in (idt, ivt):
        saccades = detect_saccades(g.t, g.d, g.c, fixations)
        check_tiling(fixations, g.t)
        check_tiling(sorted(fixations + saccades, key=lambda e: e.start_index), g.t)
        for s in saccades:
            assert s.duration_ns <= 150 * MS
            assert (g.c[s.start_index : s.stop_index] >= 0.6).all()
        idx = event_index(n, fixations)
        for k, ev in enumerate(fixations):
            assert (idx[ev.start_index : ev.stop_index] == k).all()
        assert (idx >= 0).sum() == sum(ev.stop_index - ev.start_index for ev in fixations)
    check_tiling(blinks, g.t)
    for ev in idt:
        assert g.t[ev.stop_index - 1] - g.t[ev.start_index] <= 220 * MS
        assert ev.dispersion_deg <= 1.5 + 1e-9
        assert np.isfinite(g.d[ev.start_index]).all()
        assert g.c[ev.start_index] >= 0.6
        assert g.c[ev.stop_index - 1] >= 0.6
    for ev in ivt:
        assert g.t[ev.stop_index - 1] - g.t[ev.start_index] >= 100 * MS
        assert (g.c[ev.start_index : ev.stop_index] >= 0.6).all()
        assert np.isfinite(g.d[ev.start_index : ev.stop_index]).all()


def test_a_gap_in_the_samples_does_not_stretch_a_blink() -> None:
    """A blink whose recovery falls in a 330 ms gap of the samples (the head was not tracked, so
    no gaze ray): Pupil's state machine waits for the next offset and makes one blink of 15 s."""
    rng = np.random.default_rng(0)
    t = np.arange(0, 30, 1 / 60)
    c = rng.uniform(0.85, 0.99, len(t))
    first = (t >= 5.0) & (t < 5.15)
    c[first] = rng.uniform(0.05, 0.3, int(first.sum()))
    c[(t >= 20.0) & (t < 20.2)] = 0.1
    keep = ~((t >= 5.15) & (t < 5.48))
    t_ns = 10**18 + np.rint(t[keep] * 1e9).astype(np.int64)
    blinks = detect_blinks(t_ns, c[keep])
    starts = [(b.start_ns - 10**18) / 1e9 for b in blinks]
    assert starts == pytest.approx([5.0, 20.0], abs=0.02)
    assert [b.stop_index - b.start_index for b in blinks] == [int(first.sum()), 12]

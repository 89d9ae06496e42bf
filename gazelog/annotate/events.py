"""Gaze events (fixations, saccades, blinks) from 3-D gaze directions, with their time conventions.

Every detector takes ``t_ns`` (``(n,)`` int64, strictly increasing), ``direction`` (``(n, 3)``
float64 unit gaze directions in any fixed frame: the world, the head or the scene camera) and
``confidence`` (``(n,)`` in [0, 1]). A sample is *valid* when its direction is finite (a row with
any NaN is a missing sample) and its confidence is at least the detector's ``min_confidence``.
Angles are great-circle angles between unit vectors, computed as ``atan2(|a x b|, a . b)``.

Detectors (``docs/gaze-events.md`` compares them with Pupil Player and pymovements):

* :func:`detect_fixations_idt`: Pupil Player's offline dispersion-duration detector. The
  invalid samples are dropped; a window starting at a valid sample grows to ``min_duration_ns``
  (and at least two samples); if its dispersion (the largest angle between any two of its
  directions) exceeds ``max_dispersion_deg`` the start moves one sample on, otherwise the
  fixation is the longest window from that start whose dispersion stays within the maximum and
  whose span (last sample time - first) stays within ``max_duration_ns``. The next window starts
  at the sample after it. Durations here are spans of sample times, as in Pupil.
* :func:`detect_fixations_ivt`: velocity threshold. Invalid directions become NaN, directions
  are optionally smoothed (a centred moving average of the unit vectors over ``smoothing_ns``,
  re-normalised), and each sample gets the angular velocity of the interval it opens
  (:func:`angular_velocity_deg_s`). A sample is a fixation sample when that velocity is below
  the threshold, or when it is the last valid sample before a gap or the end and the interval
  arriving at it is below the threshold. Runs of fixation samples whose span reaches
  ``min_duration_ns`` are fixations; an invalid sample always ends a run.
* :func:`detect_saccades`: the stretch between two consecutive fixations when it holds at least
  one sample, no invalid one, and lasts at most ``max_saccade_ns``.
* :func:`detect_blinks`: Pupil Player's confidence step filter with an onset/offset state
  machine, the filter taken over time windows, the boundaries refined to where the confidence
  crosses halfway between its high and low level.

Time and index convention: an event covers the samples ``start_index <= i < stop_index`` and
the time ``start_ns <= t < stop_ns`` where ``start_ns = t_ns[start_index]`` and ``stop_ns =
t_ns[stop_index]`` if ``stop_index < n``, else ``t_ns[-1] + 1``. A sample thus owns the time
from itself to the next sample, and the events of one detector never overlap.
"""

from __future__ import annotations

import enum
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull, QhullError

from gazelog.errors import InvalidDataError
from gazelog.timebase import IntArray, check_times

__all__ = [
    "BlinkParams",
    "FixationMethod",
    "GazeEvent",
    "GazeEventKind",
    "IDTParams",
    "IVTParams",
    "angular_velocity_deg_s",
    "detect_blinks",
    "detect_fixations",
    "detect_fixations_idt",
    "detect_fixations_ivt",
    "detect_saccades",
    "event_index",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: How far a finite direction's norm may be from 1.
UNIT_TOLERANCE = 1e-5
#: Pupil divides its blink filter response by 0.45, "sufficient for a confidence of 1".
PUPIL_BLINK_RESPONSE_SCALE = 0.45
_NS_PER_S = 1e9
#: Windows longer than this get their dispersion from the convex hull of their directions.
_HULL_FROM = 256
_NAN3 = (math.nan, math.nan, math.nan)


class GazeEventKind(enum.Enum):
    FIXATION = "fixation"
    SACCADE = "saccade"
    BLINK = "blink"


class FixationMethod(enum.Enum):
    IDT = "idt"
    IVT = "ivt"


class GazeEvent(NamedTuple):
    """One event: samples ``[start_index, stop_index)``, time ``[start_ns, stop_ns)`` (module doc).

    ``direction`` is the normalised mean of the event's valid directions (NaN for blinks);
    ``dispersion_deg`` the largest angle between two of a fixation's valid directions, a
    saccade's amplitude (the angle between the mean directions of the fixations around it) and
    NaN for blinks; ``peak_velocity_deg_s`` the largest unsmoothed velocity between consecutive
    valid samples (NaN for blinks and one-sample events); ``confidence`` the mean confidence of
    the valid samples, or for a blink Pupil's blink confidence.
    """

    kind: GazeEventKind
    start_index: int
    stop_index: int
    start_ns: int
    stop_ns: int
    direction: tuple[float, float, float]
    dispersion_deg: float
    peak_velocity_deg_s: float
    confidence: float

    @property
    def duration_ns(self) -> int:
        return self.stop_ns - self.start_ns


def _check_number(where: str, value: float, *, low: float, high: float = math.inf, low_open: bool = False) -> None:
    ok = math.isfinite(value) and (value > low if low_open else value >= low) and value <= high
    if not ok:
        bound = f"{'>' if low_open else '>='} {low}" + ("" if high == math.inf else f" and <= {high}")
        raise InvalidDataError(where, found=value, expected=f"a finite number {bound}")


def _check_ns(where: str, value: int, *, low: int) -> None:
    if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < low:
        raise InvalidDataError(where, found=repr(value), expected=f"an integer number of ns >= {low}")


@dataclass(frozen=True)
class IDTParams:
    """Dispersion threshold; the defaults are Pupil Player's offline fixation detector's."""

    max_dispersion_deg: float = 1.5
    min_duration_ns: int = 80_000_000
    max_duration_ns: int = 220_000_000
    min_confidence: float = 0.6

    def __post_init__(self) -> None:
        _check_number("IDTParams.max_dispersion_deg", self.max_dispersion_deg, low=0.0, high=180.0, low_open=True)
        _check_ns("IDTParams.min_duration_ns", self.min_duration_ns, low=0)
        _check_ns("IDTParams.max_duration_ns", self.max_duration_ns, low=int(self.min_duration_ns))
        _check_number("IDTParams.min_confidence", self.min_confidence, low=0.0, high=1.0)


@dataclass(frozen=True)
class IVTParams:
    """Velocity threshold; threshold and minimum duration are pymovements' ``ivt`` defaults.

    ``smoothing_ns`` is the width of the centred moving average applied to the directions
    before differentiating (0: none). Velocity noise is about 1.4 x the per-axis direction
    noise / the window, so at 200 Hz 0.07 deg of noise per axis gives ~4 deg/s with 20 ms.
    """

    velocity_threshold_deg_s: float = 20.0
    min_duration_ns: int = 100_000_000
    min_confidence: float = 0.6
    smoothing_ns: int = 20_000_000

    def __post_init__(self) -> None:
        _check_number("IVTParams.velocity_threshold_deg_s", self.velocity_threshold_deg_s, low=0.0, low_open=True)
        _check_ns("IVTParams.min_duration_ns", self.min_duration_ns, low=0)
        _check_number("IVTParams.min_confidence", self.min_confidence, low=0.0, high=1.0)
        _check_ns("IVTParams.smoothing_ns", self.smoothing_ns, low=0)


@dataclass(frozen=True)
class BlinkParams:
    """Pupil Player's blink detector: filter length and the onset / offset thresholds."""

    filter_length_ns: int = 200_000_000
    onset_threshold: float = 0.5
    offset_threshold: float = 0.5

    def __post_init__(self) -> None:
        _check_ns("BlinkParams.filter_length_ns", self.filter_length_ns, low=2)
        _check_number("BlinkParams.onset_threshold", self.onset_threshold, low=0.0)
        _check_number("BlinkParams.offset_threshold", self.offset_threshold, low=0.0)


# ----------------------------------------------------------------------------- inputs


def _directions(direction: npt.ArrayLike, n: int) -> tuple[FloatArray, BoolArray]:
    """``direction`` as float64 ``(n, 3)``, re-normalised, and which rows are finite (NaN rows: missing)."""
    d = np.asarray(direction)
    if d.shape != (n, 3):
        raise InvalidDataError("direction", found=f"shape {d.shape}", expected=f"shape ({n}, 3), as t_ns")
    if d.dtype.kind not in "fiu":
        raise InvalidDataError("direction", found=f"dtype {d.dtype}", expected="float64 unit vectors")
    d = d.astype(np.float64, copy=False)
    nan_row = np.isnan(d).any(axis=1)
    inf = np.isinf(d).any(axis=1) & ~nan_row
    if inf.any():
        i = int(np.flatnonzero(inf)[0])
        raise InvalidDataError(f"direction[{i}]", found=d[i].tolist(), expected="a finite unit vector or NaN")
    finite = ~nan_row
    norm = np.linalg.norm(np.where(finite[:, None], d, 1.0), axis=1)
    bad = finite & (np.abs(norm - 1.0) > UNIT_TOLERANCE)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidDataError(
            f"direction[{i}]", found=f"norm {norm[i]:.6g}", expected=f"a unit vector (norm 1 +- {UNIT_TOLERANCE:g})"
        )
    return d / norm[:, None], finite  # exactly unit, as Pupil's cosine distance is


def _confidence(confidence: npt.ArrayLike, n: int) -> FloatArray:
    c = np.asarray(confidence)
    if c.shape != (n,):
        raise InvalidDataError("confidence", found=f"shape {c.shape}", expected=f"shape ({n},), as t_ns")
    if c.dtype.kind not in "fiu":
        raise InvalidDataError("confidence", found=f"dtype {c.dtype}", expected="float64 in [0, 1]")
    c = c.astype(np.float64, copy=False)
    bad = ~((c >= 0.0) & (c <= 1.0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidDataError(f"confidence[{i}]", found=float(c[i]), expected="a confidence in [0, 1]")
    return c


def _inputs(
    t_ns: npt.ArrayLike, direction: npt.ArrayLike, confidence: npt.ArrayLike
) -> tuple[IntArray, FloatArray, BoolArray, FloatArray]:
    t = check_times(t_ns, "t_ns")
    d, finite = _directions(direction, len(t))
    return t, d, finite, _confidence(confidence, len(t))


# ----------------------------------------------------------------------------- geometry


def _angle_deg(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise angle between two ``(k, 3)`` arrays of vectors (not necessarily unit), in degrees."""
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    bx, by, bz = b[:, 0], b[:, 1], b[:, 2]
    cross = np.sqrt((ay * bz - az * by) ** 2 + (az * bx - ax * bz) ** 2 + (ax * by - ay * bx) ** 2)
    out: FloatArray = np.degrees(np.arctan2(cross, ax * bx + ay * by + az * bz))
    return out


def _angle_pair_deg(a: Sequence[float], b: Sequence[float]) -> float:
    """Angle between two 3-vectors, in degrees."""
    ax, ay, az = float(a[0]), float(a[1]), float(a[2])
    bx, by, bz = float(b[0]), float(b[1]), float(b[2])
    cross = math.hypot(ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)
    return math.degrees(math.atan2(cross, ax * bx + ay * by + az * bz))


def _unit_mean(d: FloatArray) -> tuple[float, float, float]:
    s = d.sum(axis=0)
    norm = float(np.linalg.norm(s))
    if not norm > 0.0:
        return _NAN3
    return (float(s[0] / norm), float(s[1] / norm), float(s[2] / norm))


def _hull_subset(d: FloatArray) -> FloatArray | None:
    """The directions on the convex hull of their projection onto the plane normal to their mean.

    When every direction lies in the open hemisphere around the mean ``c``, the angle to a fixed
    direction ``p`` is largest at a hull vertex (``p . q`` is concave in the projected ``q``), so
    the largest pairwise angle is between two hull vertices. ``None`` when that does not apply.
    """
    s = d.sum(axis=0)
    c = s / np.linalg.norm(s)
    if not float((d @ c).min()) > 0.05:
        return None
    helper = np.array([1.0, 0.0, 0.0]) if abs(c[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(c, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(c, e1)
    xy = d @ np.column_stack([e1, e2])
    for options in (None, "QJ"):  # joggle degenerate (collinear) projections, e.g. a noise-free pursuit
        try:
            hull = ConvexHull(xy, qhull_options=options)
        except (QhullError, ValueError):
            continue
        out: FloatArray = d[np.asarray(hull.vertices, dtype=np.int64)]
        return out
    return None


def _dispersion_deg(d: FloatArray) -> float:
    """Largest angle between two of the (unit) directions ``d``; 0 for fewer than two."""
    if len(d) < 2:
        return 0.0
    if len(d) > _HULL_FROM:
        sub = _hull_subset(d)
        if sub is not None:
            d = sub
    best, pair = math.inf, (0, 0)
    for i0 in range(0, len(d), 1024):
        g = d[i0 : i0 + 1024] @ d.T
        k = int(np.argmin(g))
        if g.flat[k] < best:
            best, pair = float(g.flat[k]), (i0 + k // len(d), k % len(d))
    return _angle_pair_deg(d[pair[0]], d[pair[1]])


def _segment_bounds(finite: BoolArray) -> tuple[IntArray, IntArray]:
    """For each row, the first and one-past-last row of its run of finite rows."""
    n = len(finite)
    idx = np.arange(n, dtype=np.int64)
    prev_gap = np.maximum.accumulate(np.where(~finite, idx, -1)) if n else idx
    next_gap = np.minimum.accumulate(np.where(~finite, idx, n)[::-1])[::-1] if n else idx
    return prev_gap + 1, next_gap


def _smooth(t: IntArray, d: FloatArray, finite: BoolArray, window_ns: int) -> tuple[FloatArray, FloatArray]:
    """Centred moving average of the unit vectors over ``|t_j - t_i| <= window_ns / 2``, re-normalised.

    The average never reaches across a missing (NaN) row; missing rows stay NaN. Also returns,
    per row, the mean time of its window minus its own time (ns): the time the average belongs
    to, which differs from ``t_i`` near gaps and with irregular sampling.
    """
    n = len(t)
    half = window_ns // 2
    seg_lo, seg_hi = _segment_bounds(finite)
    lo = np.maximum(np.searchsorted(t, t - half, side="left"), seg_lo)
    hi = np.minimum(np.searchsorted(t, t + half, side="right"), seg_hi)
    ar = np.arange(n)
    total = np.where(finite[:, None], d, 0.0)
    offset = np.zeros(n)
    count = finite.astype(np.float64)
    reach = int(max((ar - lo).max(initial=0), (hi - 1 - ar).max(initial=0)))
    for lag in range(1, reach + 1):  # exact sums over short windows; no cumulative-sum rounding
        fwd = (ar[:-lag] + lag < hi[:-lag]) & finite[:-lag]
        bwd = (ar[lag:] - lag >= lo[lag:]) & finite[lag:]
        total[:-lag] += np.where(fwd[:, None], d[lag:], 0.0)
        total[lag:] += np.where(bwd[:, None], d[:-lag], 0.0)
        step = (t[lag:] - t[:-lag]).astype(np.float64)
        offset[:-lag] += np.where(fwd, step, 0.0)
        offset[lag:] -= np.where(bwd, step, 0.0)
        count[:-lag] += fwd
        count[lag:] += bwd
    with np.errstate(invalid="ignore", divide="ignore"):
        out: FloatArray = total / np.linalg.norm(total, axis=1, keepdims=True)
        offset /= count
    out[~finite] = np.nan
    offset[~finite] = 0.0
    return out, offset


def _velocity(t: IntArray, d: FloatArray, offset_ns: FloatArray | None = None) -> FloatArray:
    """Velocity of the interval each sample opens, deg/s; NaN for the last sample and NaN rows.

    ``offset_ns`` shifts each sample's time (a smoothed direction belongs to its window's mean
    time); where the shifted interval is not positive the two windows are the same and the
    velocity is 0.
    """
    v = np.full(len(t), np.nan)
    if len(t) > 1:
        dt_ns = np.diff(t).astype(np.float64)
        if offset_ns is not None:
            shifted = dt_ns + np.diff(offset_ns)
            dt_ns = np.where(shifted > 0.0, shifted, dt_ns)
        v[:-1] = _angle_deg(d[:-1], d[1:]) / (dt_ns / _NS_PER_S)
    return v


def angular_velocity_deg_s(t_ns: npt.ArrayLike, direction: npt.ArrayLike, *, smoothing_ns: int = 0) -> FloatArray:
    """Angular speed of the gaze, ``(n,)`` deg/s: element ``i`` is the interval from sample ``i`` to ``i + 1``.

    ``angle(d[i], d[i + 1]) / (t[i + 1] - t[i])``; the last element and every interval touching a
    NaN direction are NaN. With ``smoothing_ns > 0`` the directions are first replaced by their
    centred moving average over ``|t_j - t_i| <= smoothing_ns / 2`` (not across NaN rows),
    re-normalised, and each average is placed at its window's mean time (so a uniform rotation
    keeps its speed near gaps and with irregular sampling).
    """
    t = check_times(t_ns, "t_ns")
    d, finite = _directions(direction, len(t))
    _check_ns("smoothing_ns", smoothing_ns, low=0)
    if smoothing_ns > 0:
        return _velocity(t, *_smooth(t, d, finite, int(smoothing_ns)))
    return _velocity(t, d)


# ----------------------------------------------------------------------------- events


def _stop_ns(t: IntArray, stop_index: int) -> int:
    return int(t[stop_index]) if stop_index < len(t) else int(t[-1]) + 1


def _fixations_from_ranges(
    t: IntArray,
    *,
    vidx: IntArray,
    dv: FloatArray,
    cv: FloatArray,
    first: IntArray,
    last: IntArray,
) -> list[GazeEvent]:
    """Fixations from inclusive ranges ``[first, last]`` of the valid samples ``vidx``."""
    if len(first) == 0:
        return []
    rv = np.append(_velocity(t[vidx], dv)[:-1], [np.nan, np.nan])  # between consecutive valid samples
    ccs = np.concatenate([[0.0], np.cumsum(cv)])
    conf = (ccs[last + 1] - ccs[first]) / (last - first + 1)
    bounds = np.column_stack([first, np.maximum(last, first + 1)]).ravel()
    peak = np.fmax.reduceat(rv, bounds)[::2]
    peak = np.where(last > first, peak, np.nan)
    out = []
    for k in range(len(first)):
        s, e = int(first[k]), int(last[k])
        w = dv[s : e + 1]
        stop = int(vidx[e]) + 1
        out.append(
            GazeEvent(
                GazeEventKind.FIXATION,
                int(vidx[s]),
                stop,
                int(t[vidx[s]]),
                _stop_ns(t, stop),
                _unit_mean(w),
                _dispersion_deg(w),
                float(peak[k]),
                float(conf[k]),
            )
        )
    return out


def detect_fixations_idt(
    t_ns: npt.ArrayLike,
    direction: npt.ArrayLike,
    confidence: npt.ArrayLike,
    params: IDTParams = IDTParams(),
) -> list[GazeEvent]:
    """Fixations by dispersion and duration, as Pupil Player's offline fixation detector (module doc).

    Runs in O(n x L) vectorised steps, L the number of valid samples in ``max_duration_ns``: for
    each sample ``a`` the first later sample more than ``max_dispersion_deg`` away is found lag by
    lag, and a window ``[i, k]`` is within the dispersion iff no sample in it has that partner
    inside it, i.e. ``k`` < the suffix minimum of those partners from ``i``.
    """
    t, d, finite, c = _inputs(t_ns, direction, confidence)
    vidx = np.flatnonzero(finite & (c >= params.min_confidence)).astype(np.int64)
    m = len(vidx)
    if m < 2:
        return []
    tv, dv, cv = t[vidx], d[vidx], c[vidx]
    ar = np.arange(m, dtype=np.int64)
    k_max = np.searchsorted(tv, tv + params.max_duration_ns, side="right").astype(np.int64) - 1
    j_min = np.maximum(np.searchsorted(tv, tv + params.min_duration_ns, side="left").astype(np.int64), ar + 1)
    cos_max = math.cos(math.radians(params.max_dispersion_deg))
    x, y, z = (np.ascontiguousarray(dv[:, i]) for i in range(3))
    partner = k_max + 1  # first sample too far from a, capped past a's longest window
    for lag in range(1, int((k_max - ar).max()) + 1):
        dot = x[:-lag] * x[lag:] + y[:-lag] * y[lag:] + z[:-lag] * z[lag:]
        head = partner[: m - lag]
        np.minimum(head, np.where(dot < cos_max, ar[: m - lag] + lag, m + 1), out=head)
    last_within = np.minimum.accumulate(partner[::-1])[::-1] - 1  # longest window within the dispersion
    ok = (j_min < m) & (j_min <= k_max) & (last_within >= j_min)
    ok_idx = np.flatnonzero(ok)
    ends = np.minimum(last_within, k_max)
    first: list[int] = []
    last: list[int] = []
    i = 0
    while True:
        p = int(np.searchsorted(ok_idx, i))
        if p == len(ok_idx):
            break
        s = int(ok_idx[p])
        first.append(s)
        last.append(int(ends[s]))
        i = last[-1] + 1
    return _fixations_from_ranges(
        t, vidx=vidx, dv=dv, cv=cv, first=np.array(first, dtype=np.int64), last=np.array(last, dtype=np.int64)
    )


def detect_fixations_ivt(
    t_ns: npt.ArrayLike,
    direction: npt.ArrayLike,
    confidence: npt.ArrayLike,
    params: IVTParams = IVTParams(),
) -> list[GazeEvent]:
    """Fixations by velocity threshold (module doc); velocities as :func:`angular_velocity_deg_s`."""
    t, d, finite, c = _inputs(t_ns, direction, confidence)
    valid = finite & (c >= params.min_confidence)
    if valid.sum() < 1:
        return []
    dm = np.where(valid[:, None], d, np.nan)
    v = _velocity(t, *_smooth(t, dm, valid, params.smoothing_ns)) if params.smoothing_ns > 0 else _velocity(t, dm)
    slow = v < params.velocity_threshold_deg_s
    arriving_slow = np.concatenate([[False], slow[:-1]])
    fix = slow | (valid & np.isnan(v) & arriving_slow)
    edges = np.diff(np.concatenate([[0], fix.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1).astype(np.int64)
    stops = np.flatnonzero(edges == -1).astype(np.int64)  # exclusive
    keep = (t[stops - 1] - t[starts]) >= params.min_duration_ns
    starts, stops = starts[keep], stops[keep]
    vidx = np.flatnonzero(valid).astype(np.int64)
    first = np.searchsorted(vidx, starts).astype(np.int64)
    last = np.searchsorted(vidx, stops - 1).astype(np.int64)
    return _fixations_from_ranges(t, vidx=vidx, dv=d[vidx], cv=c[vidx], first=first, last=last)


def detect_fixations(
    method: FixationMethod | str,
    t_ns: npt.ArrayLike,
    direction: npt.ArrayLike,
    confidence: npt.ArrayLike,
    params: IDTParams | IVTParams | None = None,
) -> list[GazeEvent]:
    """:func:`detect_fixations_idt` or :func:`detect_fixations_ivt`; ``params=None`` takes the defaults."""
    try:
        m = FixationMethod(method)
    except ValueError:
        raise InvalidDataError(
            "method", found=repr(method), expected=f"one of {[x.value for x in FixationMethod]}"
        ) from None
    if m is FixationMethod.IDT:
        if params is not None and not isinstance(params, IDTParams):
            raise InvalidDataError("params", found=type(params).__name__, expected="IDTParams for FixationMethod.IDT")
        return detect_fixations_idt(t_ns, direction, confidence, params or IDTParams())
    if params is not None and not isinstance(params, IVTParams):
        raise InvalidDataError("params", found=type(params).__name__, expected="IVTParams for FixationMethod.IVT")
    return detect_fixations_ivt(t_ns, direction, confidence, params or IVTParams())


def _check_events(where: str, events: Sequence[GazeEvent], n: int) -> None:
    for k, ev in enumerate(events):
        if not isinstance(ev, GazeEvent):
            raise InvalidDataError(f"{where}[{k}]", found=type(ev).__name__, expected="a GazeEvent")
        if not 0 <= ev.start_index <= ev.stop_index <= n:
            raise InvalidDataError(
                f"{where}[{k}]",
                found=f"samples [{ev.start_index}, {ev.stop_index})",
                expected=f"0 <= start_index <= stop_index <= {n}",
            )


def detect_saccades(
    t_ns: npt.ArrayLike,
    direction: npt.ArrayLike,
    confidence: npt.ArrayLike,
    fixations: Sequence[GazeEvent],
    *,
    max_saccade_ns: int = 150_000_000,
    min_confidence: float = 0.6,
) -> list[GazeEvent]:
    """Saccades: the samples ``[f1.stop_index, f2.start_index)`` between consecutive fixations.

    Kept when that range holds at least one sample, none of them invalid, and ``t_ns[f2.start]
    - t_ns[f1.stop] <= max_saccade_ns``. The amplitude (``dispersion_deg``) is the angle between
    the fixations' mean directions; the peak velocity is taken over the intervals from the last
    valid sample of ``f1`` to the first of ``f2``.
    """
    t, d, finite, c = _inputs(t_ns, direction, confidence)
    _check_ns("max_saccade_ns", max_saccade_ns, low=0)
    _check_number("min_confidence", min_confidence, low=0.0, high=1.0)
    n = len(t)
    _check_events("fixations", fixations, n)
    for k, ev in enumerate(fixations):
        if ev.kind is not GazeEventKind.FIXATION or ev.start_index == ev.stop_index:
            raise InvalidDataError(
                f"fixations[{k}]",
                found=f"{ev.kind.value} of {ev.stop_index - ev.start_index} samples",
                expected="a fixation of at least one sample",
            )
        if k and ev.start_index < fixations[k - 1].stop_index:
            raise InvalidDataError(
                f"fixations[{k}]",
                found=f"start_index {ev.start_index} before the previous stop_index {fixations[k - 1].stop_index}",
                expected="fixations in time order, not overlapping",
            )
    valid = finite & (c >= min_confidence)
    if len(fixations) < 2:
        return []
    stop1 = np.array([f.stop_index for f in fixations[:-1]], dtype=np.int64)
    start2 = np.array([f.start_index for f in fixations[1:]], dtype=np.int64)
    bad_cs = np.concatenate([[0], np.cumsum(~valid)])
    keep = start2 > stop1
    keep[keep] = (bad_cs[start2[keep]] == bad_cs[stop1[keep]]) & (t[start2[keep]] - t[stop1[keep]] <= max_saccade_ns)
    pairs = np.flatnonzero(keep)
    if not len(pairs):
        return []
    a, b = stop1[pairs], start2[pairs]
    dirs = np.array([f.direction for f in fixations], dtype=np.float64)
    amplitude = _angle_deg(dirs[pairs], dirs[pairs + 1])
    # Peak speed over the intervals from the last valid sample before a to b (valid space).
    vidx = np.flatnonzero(valid).astype(np.int64)
    rv = np.append(_velocity(t[vidx], d[vidx])[:-1], [np.nan, np.nan])
    va = np.maximum(np.searchsorted(vidx, a) - 1, 0)  # the last valid sample before a
    vb = np.searchsorted(vidx, b)  # b, or the first valid sample after it
    peak = np.fmax.reduceat(rv, np.column_stack([va, np.maximum(vb, va + 1)]).ravel())[::2]
    dcs = np.zeros((len(t) + 1, 3))
    np.cumsum(np.where(valid[:, None], d, 0.0), axis=0, out=dcs[1:])
    ccs = np.concatenate([[0.0], np.cumsum(c)])
    mean_d = dcs[b] - dcs[a]
    mean_d /= np.linalg.norm(mean_d, axis=1, keepdims=True)
    conf = (ccs[b] - ccs[a]) / (b - a)
    return [
        GazeEvent(
            GazeEventKind.SACCADE,
            int(a[k]),
            int(b[k]),
            int(t[a[k]]),
            int(t[b[k]]),
            (float(mean_d[k, 0]), float(mean_d[k, 1]), float(mean_d[k, 2])),
            float(amplitude[k]),
            float(peak[k]),
            float(conf[k]),
        )
        for k in range(len(pairs))
    ]


def _blink_response(t: IntArray, c: FloatArray, half_ns: int) -> FloatArray:
    """Pupil's step filter over time: (mean of ``[t - h, t)`` - mean of ``[t, t + h)``) / (2 x 0.45).

    0 where the past window is empty (the first sample).
    """
    cs = np.concatenate([[0.0], np.cumsum(c)])
    i = np.arange(len(t))
    lo = np.searchsorted(t, t - half_ns, side="left")
    hi = np.searchsorted(t, t + half_ns, side="left")
    n_past = i - lo
    past = (cs[i] - cs[lo]) / np.maximum(n_past, 1)
    future = (cs[hi] - cs[i]) / (hi - i)
    out: FloatArray = np.where(n_past > 0, (past - future) / (2.0 * PUPIL_BLINK_RESPONSE_SCALE), 0.0)
    return out


def detect_blinks(
    t_ns: npt.ArrayLike, confidence: npt.ArrayLike, params: BlinkParams = BlinkParams()
) -> list[GazeEvent]:
    """Blinks from drops in confidence, as Pupil Player's offline blink detector (module doc).

    The filter response rises above ``onset_threshold`` where the confidence drops and falls
    below ``-offset_threshold`` where it recovers. Pupil's state machine: an onset starts a
    blink, the first offset after it starts its end, and the blink is complete at the last
    sample of that offset run; further onsets before the offset are ignored. The blink's
    samples are then the first run of samples in that stretch whose confidence is below the
    midpoint of the stretch's highest and lowest confidence (Pupil takes everything from the
    first to the last such sample, which turns a missed offset into a blink of many seconds). Its confidence is
    Pupil's: the mean absolute response over the stretch, at most 1.
    """
    t = check_times(t_ns, "t_ns")
    c = _confidence(confidence, len(t))
    if len(t) < 2:
        return []
    # A gap in the samples (no data, not low confidence) longer than half the filter leaves the
    # filter blind to a recovery inside it: detect on each stretch between such gaps on its own.
    cuts = np.flatnonzero(np.diff(t) > params.filter_length_ns // 2) + 1
    bounds = [0, *cuts.tolist(), len(t)]
    out: list[GazeEvent] = []
    for a, b in itertools.pairwise(bounds):
        for ev in _blinks_in(t[a:b], c[a:b], params):
            s, e = ev.start_index + a, ev.stop_index + a
            out.append(ev._replace(start_index=s, stop_index=e, start_ns=int(t[s]), stop_ns=_stop_ns(t, e)))
    return out


def _blinks_in(t: IntArray, c: FloatArray, params: BlinkParams) -> list[GazeEvent]:
    """:func:`detect_blinks` on a stretch of samples without gaps."""
    n = len(t)
    if n < 2:
        return []
    resp = _blink_response(t, c, params.filter_length_ns // 2)
    cls = np.where(resp > params.onset_threshold, 1, np.where(resp < -params.offset_threshold, -1, 0)).astype(np.int8)
    run_starts = np.concatenate([[0], np.flatnonzero(np.diff(cls)) + 1])
    run_values = cls[run_starts]
    candidates: list[tuple[int, int]] = []
    state, start = "none", 0
    for rs, val in zip(run_starts.tolist(), run_values.tolist(), strict=True):
        if state == "none" and val > 0:
            state, start = "started", rs
        elif state == "started" and val < 0:
            state = "ending"
        elif state == "ending":  # the run after an offset run: the blink ended at its last sample
            candidates.append((start, rs - 1))
            state, start = ("started", rs) if val > 0 else ("none", 0)
    if state != "none":
        # The stretch ends with the eye closing (or reopening): the low samples so far are a blink.
        candidates.append((start, n - 1))
    out = []
    for a, b in candidates:
        seg = c[a : b + 1]
        mid = 0.5 * (float(seg.max()) + float(seg.min()))
        below = seg < mid
        if below.any():
            # The eye closes once: the first run of low confidence. An offset the filter missed (a
            # gap in the samples) must not stretch a blink over every later drop up to the next one.
            first = int(np.argmax(below))
            run = int(np.argmin(below[first:])) if not below[first:].all() else len(seg) - first
            s, e = a + first, a + first + run
        else:
            s, e = a, b + 1
        conf = min(float(np.abs(resp[a : max(b, a + 1)]).mean()), 1.0)
        out.append(GazeEvent(GazeEventKind.BLINK, s, e, int(t[s]), _stop_ns(t, e), _NAN3, math.nan, math.nan, conf))
    return out


def event_index(n: int, events: Sequence[GazeEvent]) -> IntArray:
    """For each of ``n`` samples the position in ``events`` of the event holding it, -1 if none.

    Where events overlap (an I-DT fixation may bridge a short blink), the later one in
    ``events`` wins: pass blinks last to let them take precedence.
    """
    _check_ns("n", n, low=0)
    _check_events("events", events, int(n))
    out = np.full(int(n), -1, dtype=np.int64)
    for k, ev in enumerate(events):
        out[ev.start_index : ev.stop_index] = k
    return out

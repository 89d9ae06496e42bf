"""Resampling streams onto a common clock, with a validity mask per destination time.

:func:`resample` maps samples ``values`` taken at ``t_src_ns`` onto the times ``t_dst_ns``
and returns ``Resampled(values, valid)``. The rules, in order:

1. ``t_src_ns`` must be strictly increasing int64 ns and ``t_dst_ns`` non-decreasing int64
   ns (both ``>= 0``); ``values`` is ``(n_src,)`` or ``(n_src, k)``; ``max_gap_ns`` is an
   integer ``>= 0``.
2. Gaps: a source row is dropped when any of its values is NaN (float arrays, and float
   NaN elements of object arrays; ``None`` is a value, not a gap). Below, ``s_0 < ... <
   s_{m-1}`` are the source times that remain. With no source rows left, every
   destination row is invalid.
3. Validity of a destination time ``t`` by method:

   - ``LINEAR`` and ``SLERP``: valid iff ``s_0 <= t <= s_{m-1}`` and either ``t`` equals
     some ``s_i`` or the bracketing samples ``s_i < t < s_{i+1}`` satisfy
     ``s_{i+1} - s_i <= max_gap_ns``. No extrapolation.
   - ``NEAREST``: the nearest sample ``s_i`` minimises ``|t - s_i|`` (a tie goes to the
     earlier sample); valid iff ``|t - s_i| <= max_gap_ns``. This holds on both sides of
     the data, so rows up to ``max_gap_ns`` before ``s_0`` and after ``s_{m-1}`` are
     valid, and inside a longer gap the rows within ``max_gap_ns`` of either edge are
     valid.
   - ``PREVIOUS`` (sample-and-hold, for labels and states): ``s_i`` is the last sample with
     ``s_i <= t``; valid iff it exists and ``t - s_i <= max_gap_ns``.

4. Values: ``LINEAR`` interpolates each column with :func:`numpy.interp` on float64 ns
   offsets from ``s_0`` (exact integers up to ~104 days, so ns precision survives) and
   returns float64. ``SLERP`` needs ``(n_src, 4)`` xyzw quaternions (finite, non-zero
   norm, normalised on the way) and uses :func:`gazelog.frames.slerp`; the output is float64
   in the continuous hemisphere. ``NEAREST`` and ``PREVIOUS`` copy the chosen source row
   and keep the input dtype.
5. Invalid rows: float output holds NaN. Non-float values (bool, int, str, bytes,
   datetime, object) are allowed only with ``NEAREST`` and ``PREVIOUS``; their invalid rows
   hold ``fill``, which defaults to ``0`` for integers, ``False`` for bools, ``""`` /
   ``b""`` for strings, NaT for datetimes and ``None`` for objects. ``fill`` must be
   storable exactly in the output dtype (a string column widens to fit it), and passing
   ``fill`` with float values is a usage error. A pandas ``Categorical`` arrives as an
   object array; resample its ``codes`` with ``fill=-1`` to keep it categorical.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from gazelog.errors import InvalidDataError, UsageError
from gazelog.frames import slerp
from gazelog.timebase import IntArray, TimeWindow, check_times, clock_ticks

__all__ = ["Interp", "Resampled", "common_clock", "overlap_window", "resample"]

_NON_FLOAT_KINDS = "biuUSOMm"


class Interp(enum.Enum):
    """How values between source samples are obtained."""

    LINEAR = "linear"
    SLERP = "slerp"
    NEAREST = "nearest"
    PREVIOUS = "previous"


class Resampled(NamedTuple):
    """Resampled values, ``(n_dst,)`` or ``(n_dst, k)``, and which rows are valid."""

    values: npt.NDArray[Any]
    valid: npt.NDArray[np.bool_]


def _gap_rows(vals: npt.NDArray[Any]) -> npt.NDArray[np.bool_]:
    """Rows holding a NaN anywhere."""
    if vals.dtype.kind == "f":
        nan = np.isnan(vals)
    elif vals.dtype.kind == "O":
        # Object arrays (e.g. from pandas) mark missing entries with float NaN; an
        # elementwise test is the only way to see them.
        nan = np.frompyfunc(lambda x: isinstance(x, float) and math.isnan(x), 1, 1)(vals).astype(bool)
    else:
        return np.zeros(len(vals), dtype=bool)
    return np.asarray(nan if nan.ndim == 1 else nan.any(axis=1), dtype=bool)


def _check_gap(max_gap_ns: Any) -> int:
    if isinstance(max_gap_ns, bool) or not isinstance(max_gap_ns, int | np.integer) or max_gap_ns < 0:
        raise InvalidDataError("max_gap_ns", found=repr(max_gap_ns), expected="an integer number of ns >= 0")
    return int(max_gap_ns)


def _default_fill(dtype: np.dtype[Any]) -> Any:
    kind = dtype.kind
    if kind == "b":
        return False
    if kind in "iu":
        return 0
    if kind == "U":
        return ""
    if kind == "S":
        return b""
    if kind == "M":
        return np.datetime64("NaT")
    if kind == "m":
        return np.timedelta64("NaT")
    return None


def _fill_dtype(dtype: np.dtype[Any], fill: Any) -> np.dtype[Any]:
    """Output dtype for non-float values: widen string columns so ``fill`` is not truncated."""
    if dtype.kind == "U" and isinstance(fill, str):
        return np.promote_types(dtype, np.asarray(fill).dtype)
    if dtype.kind == "S" and isinstance(fill, bytes):
        return np.promote_types(dtype, np.asarray(fill).dtype)
    return dtype


def _check_fill(dtype: np.dtype[Any], fill: Any) -> None:
    """Reject fills that numpy would silently convert (1.5 into ints, None into str)."""
    if dtype.kind == "O":
        return
    expected = f"a fill value storable exactly as {dtype}"
    try:
        stored = np.array(fill, dtype=dtype)
    except (TypeError, ValueError, OverflowError):
        raise InvalidDataError("fill", found=repr(fill), expected=expected) from None
    if (dtype.kind == "U" and not isinstance(fill, str)) or (dtype.kind == "S" and not isinstance(fill, bytes)):
        raise InvalidDataError("fill", found=repr(fill), expected=expected)
    if dtype.kind in "biu" and stored.item() != fill:
        raise InvalidDataError("fill", found=repr(fill), expected=expected)


def _interval_valid(t: IntArray, t_dst: IntArray, hi: IntArray, max_gap_ns: int) -> npt.NDArray[np.bool_]:
    """LINEAR/SLERP rule: inside the data and either on a sample or bracketed by a short gap."""
    m = len(t)
    hi_c = np.minimum(hi, m - 1)
    lo_c = np.maximum(hi - 1, 0)
    exact = t[hi_c] == t_dst
    inside = (t_dst >= t[0]) & (t_dst <= t[-1])
    return np.asarray(inside & (exact | (t[hi_c] - t[lo_c] <= max_gap_ns)), dtype=bool)


def _linear(t: IntArray, v: npt.NDArray[Any], t_dst: IntArray, valid: npt.NDArray[np.bool_]) -> Any:
    cols = v.reshape(len(v), -1).astype(np.float64, copy=False)
    out = np.full((len(t_dst), cols.shape[1]), np.nan)
    # Integer ns offsets are exact in float64 below 2**53 ns; absolute epoch ns are not.
    x = (t - t[0]).astype(np.float64)
    xd = (t_dst[valid] - t[0]).astype(np.float64)
    for c in range(cols.shape[1]):
        out[valid, c] = np.interp(xd, x, cols[:, c])
    return out.reshape((len(t_dst), *v.shape[1:]))


def resample(
    t_src_ns: npt.ArrayLike,
    values: npt.ArrayLike,
    t_dst_ns: npt.ArrayLike,
    method: Interp,
    *,
    max_gap_ns: int,
    fill: Any = None,
) -> Resampled:
    """Resample ``values`` from ``t_src_ns`` onto ``t_dst_ns``; the rules are in the module doc."""
    if not isinstance(method, Interp):
        raise UsageError(f"method must be an Interp member, not {method!r}")
    gap = _check_gap(max_gap_ns)
    t_src = check_times(t_src_ns, "t_src_ns")
    t_dst = check_times(t_dst_ns, "t_dst_ns", strict=False)
    vals = np.asarray(values)
    if vals.ndim not in (1, 2) or len(vals) != len(t_src):
        raise InvalidDataError(
            "values", found=f"shape {vals.shape}", expected=f"shape ({len(t_src)},) or ({len(t_src)}, k)"
        )
    kind = vals.dtype.kind
    if kind != "f" and kind not in _NON_FLOAT_KINDS:
        raise InvalidDataError("values", found=f"dtype {vals.dtype}", expected="float, int, bool, str or object")
    is_float = kind == "f"
    if method in (Interp.LINEAR, Interp.SLERP) and not is_float:
        raise InvalidDataError(
            "values",
            found=f"dtype {vals.dtype}",
            expected=f"floating-point values for {method.name} (NEAREST or PREVIOUS take other dtypes)",
        )
    if is_float and fill is not None:
        raise UsageError("fill applies to non-float values only; invalid float rows are always NaN")
    if method is Interp.SLERP and (vals.ndim != 2 or vals.shape[1] != 4):
        raise InvalidDataError("values", found=f"shape {vals.shape}", expected="(n, 4) xyzw quaternions for SLERP")

    keep = np.flatnonzero(~_gap_rows(vals))
    t, v = t_src[keep], vals[keep]
    if method is Interp.SLERP:
        norm = np.linalg.norm(v, axis=1)
        bad = ~(np.isfinite(v).all(axis=1) & (norm > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InvalidDataError(
                f"values[{keep[i]}]",
                found=f"norm {norm[i]:.9g}",
                expected="a finite quaternion with non-zero norm",
            )

    n_dst, m = len(t_dst), len(t)
    out_shape = (n_dst, *vals.shape[1:])
    if method in (Interp.LINEAR, Interp.SLERP):
        if m == 0:
            return Resampled(np.full(out_shape, np.nan), np.zeros(n_dst, dtype=bool))
        valid = _interval_valid(t, t_dst, np.searchsorted(t, t_dst, side="left"), gap)
        if method is Interp.LINEAR:
            return Resampled(_linear(t, v, t_dst, valid), valid)
        q_out = np.full(out_shape, np.nan)
        q_out[valid] = slerp(t, v, t_dst[valid])
        return Resampled(q_out, valid)

    if m == 0:
        idx = np.zeros(n_dst, dtype=np.intp)
        valid = np.zeros(n_dst, dtype=bool)
    elif method is Interp.PREVIOUS:
        idx = np.searchsorted(t, t_dst, side="right") - 1
        valid = (idx >= 0) & (t_dst - t[np.maximum(idx, 0)] <= gap)
    else:
        hi = np.searchsorted(t, t_dst, side="left")
        left, right = np.maximum(hi - 1, 0), np.minimum(hi, m - 1)
        d_left, d_right = np.abs(t_dst - t[left]), np.abs(t[right] - t_dst)
        idx = np.where(d_right < d_left, right, left)
        valid = np.minimum(d_left, d_right) <= gap

    if is_float:
        fill_value: Any = np.nan
        dtype = vals.dtype
    else:
        fill_value = _default_fill(vals.dtype) if fill is None else fill
        dtype = _fill_dtype(vals.dtype, fill_value)
        _check_fill(dtype, fill_value)
    out = np.empty(out_shape, dtype=dtype)
    if m:
        out[...] = v[np.maximum(idx, 0)]
    out[~valid] = fill_value
    return Resampled(out, valid)


def common_clock(window: TimeWindow, rate_hz: float) -> IntArray:
    """The ticks ``start + k / rate_hz`` inside ``window`` (see :func:`timebase.clock_ticks`)."""
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise InvalidDataError("rate_hz", found=rate_hz, expected="a positive finite rate")
    if window.stop_ns < window.start_ns:
        raise InvalidDataError("window", found=tuple(window), expected="start_ns <= stop_ns")
    return clock_ticks(window, rate_hz)


def overlap_window(spans: Iterable[tuple[int, int]]) -> TimeWindow:
    """The time all streams cover: ``[max(first), min(last) + 1)`` over ``(t_first_ns, t_last_ns)``.

    The stop is one past the earliest last sample, so that sample is inside the half-open
    window.
    """
    pairs = [(int(first), int(last)) for first, last in spans]
    if not pairs:
        raise InvalidDataError("overlap_window", found="no spans", expected="at least one (t_first_ns, t_last_ns)")
    for i, (first, last) in enumerate(pairs):
        if first > last:
            raise InvalidDataError(f"spans[{i}]", found=(first, last), expected="t_first_ns <= t_last_ns")
    start = max(first for first, _ in pairs)
    last = min(last for _, last in pairs)
    if start > last:
        raise InvalidDataError(
            "overlap_window",
            found=f"latest start {start} after earliest end {last}",
            expected="overlapping spans",
        )
    return TimeWindow(start, last + 1)

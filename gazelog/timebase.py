"""Integer-nanosecond time.

gazelog keeps every time as ``int64`` nanoseconds; device clocks in float seconds are
converted once, at the edge, with :func:`seconds_to_ns`. Windows of time are half-open
``[start_ns, stop_ns)`` ranges, as in rosbags and the MCAP readers.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import NamedTuple
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import numpy as np
import numpy.typing as npt

from gazelog.errors import InvalidDataError

NS_PER_S = 1_000_000_000
NS_PER_MS = 1_000_000

IntArray = npt.NDArray[np.int64]


class TimeWindow(NamedTuple):
    """A half-open window ``[start_ns, stop_ns)``."""

    start_ns: int
    stop_ns: int

    @property
    def duration_ns(self) -> int:
        return self.stop_ns - self.start_ns

    def contains(self, t_ns: int) -> bool:
        return self.start_ns <= t_ns < self.stop_ns

    def mask(self, t_ns: IntArray) -> npt.NDArray[np.bool_]:
        """Boolean mask of the times inside the window."""
        return (t_ns >= self.start_ns) & (t_ns < self.stop_ns)


def seconds_to_ns(seconds: npt.ArrayLike) -> IntArray:
    """Float seconds to int64 nanoseconds: the float's exact binary value rounded to the nearest ns.

    The whole and the fractional seconds are scaled apart: ``s * 1e9`` in one step loses up
    to a few hundred ns on Unix-scale values (a float64 second count today has about 0.2 µs
    resolution, and the product rounds again).
    """
    arr = np.asarray(seconds, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise InvalidDataError("time in seconds", found="NaN or infinite values", expected="finite")
    whole = np.floor(arr)
    frac = arr - whole  # exact (Sterbenz) for every |s| >= 1, and well below 1 ns otherwise
    out: IntArray = whole.astype(np.int64) * NS_PER_S + np.rint(frac * NS_PER_S).astype(np.int64)
    return out


def ns_to_seconds(t_ns: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """int64 nanoseconds to float64 seconds (for display and fitting, never for storage)."""
    return np.asarray(t_ns, dtype=np.int64).astype(np.float64) / NS_PER_S


def period_ns(rate_hz: float) -> int:
    """The sampling period of ``rate_hz`` in whole nanoseconds."""
    if not rate_hz > 0:
        raise InvalidDataError("rate_hz", found=rate_hz, expected="a positive rate")
    return round(NS_PER_S / rate_hz)


def clock_ticks(window: TimeWindow, rate_hz: float) -> IntArray:
    """Times ``start + k * period`` inside the window, computed without float drift."""
    k = np.arange((window.duration_ns * rate_hz) // NS_PER_S + 1, dtype=np.int64)
    ticks = window.start_ns + (k * NS_PER_S / rate_hz).round().astype(np.int64)
    return ticks[ticks < window.stop_ns]


def check_times(t_ns: npt.ArrayLike, where: str, *, strict: bool = True) -> IntArray:
    """Return ``t_ns`` as an int64 array after checking it is 1-D and monotonic.

    ``strict`` requires strictly increasing times (the rule for sample streams); otherwise
    equal neighbours are allowed (events that share a timestamp).
    """
    arr = np.asarray(t_ns)
    if arr.ndim != 1:
        raise InvalidDataError(where, found=f"shape {arr.shape}", expected="a 1-D array of times")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)):
            bad = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise InvalidDataError(f"{where}[{bad}]", found=arr[bad], expected="a finite time")
        raise InvalidDataError(where, found=f"dtype {arr.dtype}", expected="int64 nanoseconds")
    if arr.dtype.kind not in "iu":
        raise InvalidDataError(where, found=f"dtype {arr.dtype}", expected="int64 nanoseconds")
    arr = arr.astype(np.int64, copy=False)
    if arr.size > 1:
        step = np.diff(arr)
        bad_mask = step <= 0 if strict else step < 0
        if bad_mask.any():
            i = int(np.flatnonzero(bad_mask)[0])
            rule = "strictly increasing" if strict else "non-decreasing"
            raise InvalidDataError(
                f"{where}[{i + 1}]",
                found=f"{arr[i + 1]} after {arr[i]}",
                expected=f"{rule} times",
            )
    if arr.size and arr[0] < 0:
        raise InvalidDataError(f"{where}[0]", found=int(arr[0]), expected="ns since the Unix epoch (>= 0)")
    return arr


def nearest_index(sorted_t_ns: IntArray, t_ns: IntArray) -> IntArray:
    """For each of ``t_ns`` the index of the nearest time in ``sorted_t_ns`` (non-empty, sorted;
    the earlier one on a tie)."""
    j = np.clip(np.searchsorted(sorted_t_ns, t_ns), 0, len(sorted_t_ns) - 1)
    before = np.clip(j - 1, 0, None)
    out: IntArray = np.where(np.abs(sorted_t_ns[before] - t_ns) <= np.abs(sorted_t_ns[j] - t_ns), before, j)
    return out


def frame_samples(frame_t_ns: IntArray, sample_t_ns: IntArray) -> IntArray:
    """For each video frame the nearest sample, if it is within one frame period (the frames'
    median interval), else -1: the sample gazelog's video overlay draws on the frame."""
    if len(sample_t_ns) == 0:
        return np.full(len(frame_t_ns), -1, dtype=np.int64)
    j = nearest_index(sample_t_ns, frame_t_ns)
    period = int(np.median(np.diff(frame_t_ns))) if len(frame_t_ns) > 1 else 1 << 62
    out: IntArray = np.where(np.abs(sample_t_ns[j] - frame_t_ns) <= period, j, -1).astype(np.int64)
    return out


def values_at(
    sample_t_ns: IntArray, values: npt.NDArray[np.float64], t_ns: IntArray, *, periods: float = 1.0
) -> npt.NDArray[np.float64]:
    """Rows of ``values`` (one per sorted sample time) at the times ``t_ns``: the nearest
    sample's, NaN where it is more than ``periods`` median sample periods away (a gap)."""
    out = np.full((len(t_ns), values.shape[1]), np.nan)
    if len(sample_t_ns) == 0 or len(t_ns) == 0:
        return out
    j = nearest_index(sample_t_ns, t_ns)
    period = int(np.median(np.diff(sample_t_ns))) if len(sample_t_ns) > 1 else 0
    near = np.abs(sample_t_ns[j] - t_ns) <= periods * period
    out[near] = values[j[near]]
    return out


def ns_to_iso(t_ns: int) -> str:
    """ISO-8601 UTC text of a Unix-epoch nanosecond time, with nanosecond digits."""
    sec, ns = divmod(int(t_ns), NS_PER_S)
    stamp = datetime.fromtimestamp(sec, tz=UTC).strftime("%Y-%m-%dT%H:%M:%S")
    return f"{stamp}.{ns:09d}Z"


def time_zone(name: str) -> ZoneInfo:
    """The IANA time zone ``name`` (of a device's local times); a clear error for an unknown one."""
    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError):
        from gazelog.errors import UsageError

        raise UsageError(f"unknown time zone {name!r}; expected an IANA name such as 'Europe/Lisbon'") from None

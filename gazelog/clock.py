"""Clock models: how a device's own timestamps map to the session's synchronised time.

A model is piecewise linear: a list of segments, each valid over a half-open range of the
synchronised time (so that the mapping stays one-to-one even when the device clock was reset
mid-recording and its timestamps jumped back). Within a segment::

    t_sync = t_device + offset_ns + round((t_device - device_pivot_ns) * drift_ppm / 1e6)

A model with no segments is the identity: the device clock *is* the reference clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.errors import InvalidDataError

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class ClockSegment:
    """One linear piece of a clock model, valid for ``sync_start_ns <= t_sync < sync_stop_ns``."""

    sync_start_ns: int
    sync_stop_ns: int
    offset_ns: int
    drift_ppm: float = 0.0
    device_pivot_ns: int = 0

    def to_sync(self, t_device_ns: IntArray) -> IntArray:
        d = t_device_ns - self.device_pivot_ns
        drift = np.rint(d.astype(np.float64) * (self.drift_ppm * 1e-6)).astype(np.int64)
        out: IntArray = t_device_ns + self.offset_ns + drift
        return out

    def to_device(self, t_sync_ns: IntArray) -> IntArray:
        # Invert t_s = t_d + o + k (t_d - p), with k = drift_ppm / 1e6.
        k = self.drift_ppm * 1e-6
        # rel / (1 + k) = rel - rel * k / (1 + k): keep rel in int64 (epoch-scale ns do not fit
        # a float64 mantissa) and only the small drift correction in float64.
        rel = t_sync_ns - self.offset_ns - self.device_pivot_ns
        corr = np.rint(rel.astype(np.float64) * (k / (1.0 + k))).astype(np.int64)
        out: IntArray = self.device_pivot_ns + rel - corr
        return out


@dataclass(frozen=True)
class ClockModel:
    """The mapping of one source clock (e.g. ``p1/pupil``, ``motive``) to the session clock."""

    clock_id: str
    segments: tuple[ClockSegment, ...] = ()
    #: How the model was obtained: ``identity``, ``unanchored`` (a lone clock without anchor, not Unix
    #: time), ``anchor`` (recorded start times), ``signal``
    #: (refined from the signals), ``truth`` (a simulator's ground truth) or ``manual``.
    method: str = "identity"
    #: Quality figures of the fit (e.g. ``residual_rms_ms``, ``confidence``, ``correlation_peak``).
    quality: dict[str, float] = field(default_factory=dict)
    description: str = ""

    def _segment_index(self, t_sync_ns: IntArray) -> npt.NDArray[np.intp]:
        starts = np.array([s.sync_start_ns for s in self.segments], dtype=np.int64)
        stops = np.array([s.sync_stop_ns for s in self.segments], dtype=np.int64)
        idx = np.searchsorted(starts, t_sync_ns, side="right") - 1
        inside = (idx >= 0) & (t_sync_ns < stops[np.clip(idx, 0, None)])
        if not inside.all():
            bad = int(np.asarray(t_sync_ns)[~inside][0])
            raise InvalidDataError(
                f"clock {self.clock_id!r}",
                found=f"time {bad} ns outside every segment",
                expected="a synchronised time covered by the clock model",
            )
        return idx

    def to_device(self, t_sync_ns: npt.ArrayLike) -> IntArray:
        """Device timestamps of synchronised times (exact inverse up to 1 ns rounding)."""
        t = np.asarray(t_sync_ns, dtype=np.int64)
        if not self.segments:
            return t.copy()
        idx = self._segment_index(t)
        out = np.empty_like(t)
        for i, seg in enumerate(self.segments):
            m = idx == i
            if m.any():
                out[m] = seg.to_device(t[m])
        return out

    def to_sync(self, t_device_ns: npt.ArrayLike, segment: int | None = None) -> IntArray:
        """Synchronised times of device timestamps.

        With several segments, a device timestamp alone can be ambiguous (after a reset the
        same value occurs twice), so the caller names the segment, or the samples are taken
        in recording order and assigned to segments where the device time jumps back.
        """
        t = np.asarray(t_device_ns, dtype=np.int64)
        if not self.segments:
            return t.copy()
        if segment is not None:
            return self.segments[segment].to_sync(t)
        if len(self.segments) == 1:
            return self.segments[0].to_sync(t)
        resets = np.flatnonzero(np.diff(t) < 0) + 1
        if len(resets) != len(self.segments) - 1:
            raise InvalidDataError(
                f"clock {self.clock_id!r}",
                found=f"{len(resets)} clock resets in the timestamps",
                expected=f"{len(self.segments) - 1} (one per segment boundary)",
            )
        parts = np.split(t, resets)
        return np.concatenate([seg.to_sync(p) for seg, p in zip(self.segments, parts, strict=True)])

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.clock_id,
            "method": self.method,
            "description": self.description,
            "quality": dict(self.quality),
            "segments": [
                {
                    "sync_start_ns": s.sync_start_ns,
                    "sync_stop_ns": s.sync_stop_ns,
                    "offset_ns": s.offset_ns,
                    "drift_ppm": s.drift_ppm,
                    "device_pivot_ns": s.device_pivot_ns,
                }
                for s in self.segments
            ],
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ClockModel:
        return cls(
            clock_id=data["id"],
            method=data.get("method", "identity"),
            description=data.get("description", ""),
            quality={k: float(v) for k, v in data.get("quality", {}).items()},
            segments=tuple(
                ClockSegment(
                    sync_start_ns=int(s["sync_start_ns"]),
                    sync_stop_ns=int(s["sync_stop_ns"]),
                    offset_ns=int(s["offset_ns"]),
                    drift_ppm=float(s.get("drift_ppm", 0.0)),
                    device_pivot_ns=int(s.get("device_pivot_ns", 0)),
                )
                for s in data.get("segments", [])
            ),
        )


def identity_clock(clock_id: str, description: str = "") -> ClockModel:
    """The reference clock itself."""
    return ClockModel(clock_id=clock_id, description=description)

"""Linear clock maps and the first estimate of a clock from its recorded anchors.

A map sends a time ``x`` on one clock to ``x + offset_ns + drift_ppm·1e-6·(x − pivot_ns)`` on
another: the same arithmetic as a :class:`gazelog.clock.ClockSegment`, so that a map to the
reference clock *is* a clock segment. Offsets and pivots stay int64 nanoseconds (epoch-scale
times do not fit a float mantissa); only the small drift term is computed in float64.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gazelog.clock import ClockSegment
from gazelog.converters.source import ClockAnchor

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class LinearMap:
    """``y = x + offset_ns + drift_ppm·1e-6·(x − pivot_ns)``."""

    pivot_ns: int
    offset_ns: int
    drift_ppm: float = 0.0

    @property
    def k(self) -> float:
        return self.drift_ppm * 1e-6

    def __call__(self, x: int) -> int:
        return int(x + self.offset_ns + round((x - self.pivot_ns) * self.k))

    def apply(self, x: npt.ArrayLike) -> IntArray:
        t = np.asarray(x, dtype=np.int64)
        drift = np.rint((t - self.pivot_ns).astype(np.float64) * self.k).astype(np.int64)
        out: IntArray = t + self.offset_ns + drift
        return out

    def then(self, outer: LinearMap) -> LinearMap:
        """The map ``outer(self(x))``, pivoted at this map's pivot."""
        y_at_pivot = self(self.pivot_ns)
        k = self.k + outer.k + self.k * outer.k
        return LinearMap(self.pivot_ns, outer(y_at_pivot) - self.pivot_ns, k * 1e6)

    def inverse(self) -> LinearMap:
        """``x`` from ``y``: pivoted at the image of this map's pivot."""
        y0 = self.pivot_ns + self.offset_ns
        return LinearMap(y0, -self.offset_ns, (-self.k / (1.0 + self.k)) * 1e6)

    def segment(self, sync_start_ns: int, sync_stop_ns: int) -> ClockSegment:
        """This map (device → reference) as a clock segment valid over ``[start, stop)``."""
        return ClockSegment(sync_start_ns, sync_stop_ns, self.offset_ns, self.drift_ppm, self.pivot_ns)


@dataclass(frozen=True)
class AnchorEstimate:
    """A device clock's map to Unix time from its anchors, and how uncertain it is."""

    map: LinearMap
    uncertainty_ns: int
    anchors: tuple[ClockAnchor, ...]

    @property
    def sources(self) -> str:
        return ", ".join(sorted({a.source for a in self.anchors}))


def from_anchors(anchors: Sequence[ClockAnchor]) -> AnchorEstimate | None:
    """The weighted estimate of one clock segment from its anchors (offset; drift too when they span time).

    With one anchor, or anchors too close together to tell a drift from their own noise, the
    clock is taken to run at the reference rate. A drift is fitted only when the anchors span
    enough time that their uncertainty gives a drift better than 50 ppm.
    """
    if not anchors:
        return None
    d = np.array([a.device_ns for a in anchors], dtype=np.int64)
    u = np.array([a.unix_ns for a in anchors], dtype=np.int64)
    sd = np.array([max(a.uncertainty_ns, 1) for a in anchors], dtype=np.float64)
    w = 1.0 / sd**2
    pivot = int(d[np.argmax(w)])
    resid = (u - d).astype(np.float64) - float(u[np.argmax(w)] - d[np.argmax(w)])
    x = (d - pivot).astype(np.float64)
    drift = 0.0
    span = float(x.max() - x.min())
    if len(anchors) >= 2 and span > 0 and float(np.sqrt(1.0 / w.sum())) * 2 / span < 50e-6:
        xm = float(np.sum(w * x) / w.sum())
        slope = float(np.sum(w * (x - xm) * resid) / np.sum(w * (x - xm) ** 2))
        drift = slope * 1e6
    offset0 = int(u[np.argmax(w)] - d[np.argmax(w)])
    shift = float(np.sum(w * (resid - drift * 1e-6 * x)) / w.sum())
    uncertainty = round(float(np.sqrt(1.0 / w.sum())))
    return AnchorEstimate(LinearMap(pivot, offset0 + round(shift), drift), uncertainty, tuple(anchors))

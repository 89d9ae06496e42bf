"""The devices' true clocks: how each device's own time relates to the reference (Unix) time.

A device clock runs at ``1 + drift_ppm / 1e6`` times the reference rate and reads
``device_epoch_ns`` at the reference instant ``ref_epoch_ns``::

    t_device = device_epoch_ns + (t_ref - ref_epoch_ns) * (1 + drift_ppm / 1e6)

The truth is stored as a :class:`gazelog.clock.ClockModel` (method ``truth``), the same model
the converters estimate, so an estimate can be compared with it directly.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from gazelog.clock import ClockModel, ClockSegment

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class TrueClock:
    clock_id: str
    ref_epoch_ns: int
    device_epoch_ns: int
    drift_ppm: float
    description: str = ""

    @cached_property
    def _model(self) -> ClockModel:
        return self.clock_model(np.iinfo(np.int64).min // 2, np.iinfo(np.int64).max // 2)

    def to_device(self, t_ref_ns: npt.ArrayLike) -> IntArray:
        return self._model.to_device(t_ref_ns)

    def to_reference(self, t_device_ns: npt.ArrayLike) -> IntArray:
        return self._model.to_sync(t_device_ns)

    def to_device_s(self, t_ref_ns: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Device time in float seconds (Pupil's timestamps)."""
        return ns_to_seconds_exact(self.to_device(t_ref_ns))

    def clock_model(self, start_ns: int, stop_ns: int) -> ClockModel:
        """The device-to-reference mapping as a one-segment clock model valid over ``[start_ns, stop_ns)``."""
        k = self.drift_ppm * 1e-6
        return ClockModel(
            self.clock_id,
            (
                ClockSegment(
                    sync_start_ns=start_ns,
                    sync_stop_ns=stop_ns,
                    offset_ns=self.ref_epoch_ns - self.device_epoch_ns,
                    # The model's drift is per device second: t_ref - e = (t_dev - e') / (1 + k).
                    drift_ppm=(-k / (1.0 + k)) * 1e6,
                    device_pivot_ns=self.device_epoch_ns,
                ),
            ),
            method="truth",
            description=self.description,
        )


def ns_to_seconds_exact(t_ns: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """int64 ns to float64 seconds, whole seconds and the ns remainder converted apart.

    A device file stores float seconds; splitting keeps the sub-microsecond part that a
    plain division of a large ns count would round away.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    out: npt.NDArray[np.float64] = (t // 1_000_000_000).astype(np.float64) + (t % 1_000_000_000) / 1e9
    return out

"""Smooth human-like motion: minimum-jerk profiles, curved reaches and sampled rigid-body tracks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.signal import lfilter

from gazelog.frames import canonical_hemisphere, slerp
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def min_jerk(s: npt.ArrayLike) -> FloatArray:
    """The minimum-jerk position profile ``10 s^3 - 15 s^4 + 6 s^5`` (Flash & Hogan 1985), clipped to [0, 1]."""
    x = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    out: FloatArray = x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
    return out


def reach(p0: npt.ArrayLike, p1: npt.ArrayLike, s: npt.ArrayLike, bow: npt.ArrayLike | None = None) -> FloatArray:
    """Points of a minimum-jerk reach from ``p0`` to ``p1`` at normalised times ``s`` (n,).

    ``bow`` (3,) bends the path: the point at mid-movement is displaced by ``bow`` and the
    displacement fades to zero at both ends with zero velocity, as in a via-point
    minimum-jerk movement, so hand paths can curve past obstacles or near other targets.
    """
    a, b = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    sigma = min_jerk(s)[:, None]
    out: FloatArray = a + (b - a) * sigma
    if bow is not None:
        out = out + 4.0 * sigma * (1.0 - sigma) * np.asarray(bow, dtype=np.float64)
    return out


@dataclass(frozen=True)
class Track:
    """A rigid body's true trajectory on the reference clock, sampled on a uniform grid.

    ``p_m`` (n, 3) in the canonical world frame, ``q_xyzw`` (n, 4) unit quaternions in one
    continuous hemisphere. :meth:`at` interpolates (linear for positions, slerp for rotations),
    so any device can sample it at its own instants.
    """

    t_ns: IntArray
    p_m: FloatArray
    q_xyzw: FloatArray

    def at(self, t_ns: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        t = np.clip(np.asarray(t_ns, dtype=np.int64), self.t_ns[0], self.t_ns[-1])
        x = (t - self.t_ns[0]).astype(np.float64)
        xs = (self.t_ns - self.t_ns[0]).astype(np.float64)
        p = np.stack([np.interp(x, xs, self.p_m[:, k]) for k in range(3)], axis=1)
        order = np.argsort(t, kind="stable")
        q = np.empty((len(t), 4), dtype=np.float64)
        q[order] = slerp(self.t_ns, self.q_xyzw, t[order])
        return p, canonical_hemisphere(q)


def grid_ns(start_ns: int, stop_ns: int, rate_hz: float) -> IntArray:
    """Uniform instants ``start_ns + k / rate_hz`` in the half-open window ``[start_ns, stop_ns)``."""
    n = int(np.ceil((stop_ns - start_ns) * rate_hz / NS_PER_S))
    t = start_ns + np.rint(np.arange(n) * (NS_PER_S / rate_hz)).astype(np.int64)
    out: IntArray = t[t < stop_ns]
    return out


def smooth_noise(rng: np.random.Generator, n: int, dims: int, sd: float, width: int) -> FloatArray:
    """Gaussian noise (n, dims) smoothed by a Hann window of ``width`` samples; each column has deviation ``sd``."""
    kernel = np.hanning(width)
    kernel /= np.sqrt((kernel**2).sum())
    raw = rng.normal(size=(n + width, dims))
    out = np.stack([np.convolve(raw[:, d], kernel, mode="valid")[:n] for d in range(dims)], axis=1)
    return np.asarray(out * sd, dtype=np.float64)


def first_order_lag(x: FloatArray, dt_s: float, tau_s: float, delay_s: float = 0.0) -> FloatArray:
    """``x`` (n, k) delayed by ``delay_s`` and low-passed with time constant ``tau_s`` (exact discretisation)."""
    n = len(x)
    shift = round(delay_s / dt_s)
    delayed = np.concatenate([np.repeat(x[:1], shift, axis=0), x[: n - shift]]) if shift else x
    a = 1.0 - np.exp(-dt_s / tau_s)
    zi = ((1.0 - a) * delayed[0])[None, :]
    out, _ = lfilter([a], [1.0, -(1.0 - a)], delayed, axis=0, zi=zi)
    return np.asarray(out, dtype=np.float64)

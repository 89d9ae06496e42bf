"""Lag between two irregularly sampled signals, and a robust straight-line fit of lags over time.

:func:`estimate_lag` puts both signals on one uniform grid (linear interpolation; grid points
inside a gap of either signal are masked out, never zero-filled) and computes the normalised
cross-correlation over a range of lags with FFTs. Because of the masks, each lag is normalised
by the samples that actually overlap at that lag (masked NCC, Padfield 2012): a lag where one
signal runs into a gap or off its end is not penalised for it, and one where too few samples
overlap is not considered at all. The peak is located to a fraction of a grid step by a
parabola through the three best lags.

:func:`huber_line` fits ``y = intercept + slope * x`` by iteratively reweighted least squares
with the Huber loss, started from the Theil-Sen line so that gross outliers cannot drag the
start; this is how pyxdf fits LSL clock offsets.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from scipy import fft as sfft

from gazelog.errors import InvalidDataError, SyncError

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = ["LagEstimate", "LineFit", "estimate_lag", "huber_line"]

#: A lag is only scored where at least this share of the shorter signal's valid samples overlap.
MIN_OVERLAP_SHARE = 0.5
#: Sample spacing beyond this many median spacings is a gap (when the caller names none).
GAP_FACTOR = 3.0


class LagEstimate(NamedTuple):
    """Where ``a(t) ≈ b(t - lag_ns)`` fits best.

    ``center_ns`` is the middle of ``b``'s samples (on ``b``'s time axis); ``peak`` is the
    normalised correlation at the best lag (1 = identical up to scale and offset);
    ``sharpness`` is ``peak`` minus the highest correlation outside the main lobe (the lags
    beyond where the correlation first falls below half the peak on either side): 0 when the
    peak is at the edge of the searched range or its lobe fills the whole range (unresolved).
    """

    center_ns: int
    lag_ns: int
    peak: float
    sharpness: float


class LineFit(NamedTuple):
    """``y ≈ intercept + slope * x``; ``inliers``: points on the quadratic part of the loss (``|r| <= delta``);
    ``residual_rms`` over the inliers."""

    intercept: float
    slope: float
    residual_rms: float
    inliers: BoolArray


def _as_signal(t_ns: npt.ArrayLike, x: npt.ArrayLike, name: str) -> tuple[IntArray, FloatArray]:
    t = np.asarray(t_ns)
    v = np.asarray(x, dtype=np.float64)
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
        raise InvalidDataError(f"t_{name}_ns", found=f"{t.dtype} shape {t.shape}", expected="1-D int64 nanoseconds")
    if v.ndim == 1:
        v = v[:, None]
    if v.ndim != 2 or len(v) != len(t):
        raise InvalidDataError(f"x_{name}", found=f"shape {np.shape(x)}", expected=f"({len(t)},) or ({len(t)}, k)")
    t = t.astype(np.int64)
    if np.any(np.diff(t) <= 0):
        raise InvalidDataError(f"t_{name}_ns", found="times not strictly increasing", expected="increasing times")
    ok = np.isfinite(v).all(axis=1)
    return t[ok], v[ok]


def _on_grid(
    t: IntArray, v: FloatArray, *, origin_ns: int, step_ns: float, first: int, last: int, max_gap_ns: float
) -> tuple[int, FloatArray, FloatArray]:
    """``v`` (two samples or more) at grid points ``first..last``, clipped to its span: (first index, values, mask).

    Grid point ``n`` is the time ``origin_ns + n * step_ns``; points between samples further
    apart than ``max_gap_ns`` are masked out (and zero), not interpolated across the gap.
    """
    rel = (t - origin_ns).astype(np.float64)
    lo = max(first, math.ceil(rel[0] / step_ns))
    hi = min(last, math.floor(rel[-1] / step_ns))
    if hi < lo:
        return lo, np.zeros((0, v.shape[1])), np.zeros(0)
    g = np.arange(lo, hi + 1, dtype=np.float64) * step_ns
    k = np.clip(np.searchsorted(rel, g, side="right") - 1, 0, len(rel) - 2)
    span = rel[k + 1] - rel[k]
    frac = np.clip((g - rel[k]) / span, 0.0, 1.0)
    vals = v[k] + (v[k + 1] - v[k]) * frac[:, None]
    mask = (span <= max_gap_ns).astype(np.float64)
    return lo, vals * mask[:, None], mask


def _default_gap(t: IntArray) -> float:
    return GAP_FACTOR * float(np.median(np.diff(t))) if len(t) > 1 else 0.0


def estimate_lag(
    t_a_ns: npt.ArrayLike,
    x_a: npt.ArrayLike,
    t_b_ns: npt.ArrayLike,
    x_b: npt.ArrayLike,
    *,
    max_lag_ns: int,
    rate_hz: float = 240.0,
    center_lag_ns: int = 0,
    max_gap_ns: tuple[float, float] | None = None,
) -> LagEstimate:
    """The lag of ``a`` behind ``b``: ``a(t) ≈ b(t - lag)``, searched in ``center_lag_ns ± max_lag_ns``.

    ``x_a`` and ``x_b`` are ``(n,)`` or ``(n, k)`` (vectors: the correlation sums the
    components' products, so it compares directions as well as magnitudes). Samples with NaN
    are dropped; spacings over ``max_gap_ns`` (per signal; default 3 median spacings) are gaps.
    Raises :class:`SyncError` when no lag in the range has enough overlap or variance.
    """
    ta, va = _as_signal(t_a_ns, x_a, "a")
    tb, vb = _as_signal(t_b_ns, x_b, "b")
    if va.shape[1] != vb.shape[1]:
        raise InvalidDataError("x_a, x_b", found=f"{va.shape[1]} and {vb.shape[1]} components", expected="equal")
    if not rate_hz > 0 or max_lag_ns < 0:
        raise InvalidDataError("rate_hz, max_lag_ns", found=(rate_hz, max_lag_ns), expected="positive values")
    if len(ta) < 3 or len(tb) < 3:
        raise SyncError(f"too few samples to correlate ({len(ta)} and {len(tb)} valid)")
    gap_a, gap_b = max_gap_ns if max_gap_ns is not None else (_default_gap(ta), _default_gap(tb))
    step = 1e9 / rate_hz
    origin = int(tb[0])
    k_lo = math.floor((center_lag_ns - max_lag_ns) / step)
    k_hi = math.ceil((center_lag_ns + max_lag_ns) / step)
    nb0, b_vals, b_mask = _on_grid(
        tb, vb, origin_ns=origin, step_ns=step, first=-(1 << 62), last=1 << 62, max_gap_ns=gap_b
    )
    nb1 = nb0 + len(b_mask) - 1
    # Only the part of a that some lag in range can pair with b.
    na0, a_vals, a_mask = _on_grid(
        ta, va, origin_ns=origin, step_ns=step, first=nb0 + k_lo, last=nb1 + k_hi, max_gap_ns=gap_a
    )
    count_a, count_b = float(a_mask.sum()), float(b_mask.sum())
    if count_a < 3 or count_b < 3:
        raise SyncError(
            f"the signals do not overlap within lags {center_lag_ns / 1e9:+.3f} ± {max_lag_ns / 1e9:.3f} s "
            f"(a spans {(ta[-1] - ta[0]) / 1e9:.1f} s, b spans {(tb[-1] - tb[0]) / 1e9:.1f} s, "
            f"{(ta[0] - tb[0]) / 1e9:+.1f} s apart at their starts)"
        )
    # Remove the means first: the masked sums below then cancel far less.
    a_vals = (a_vals - (a_vals.sum(axis=0) / count_a)) * a_mask[:, None]
    b_vals = (b_vals - (b_vals.sum(axis=0) / count_b)) * b_mask[:, None]
    corr = _masked_ncc(a_vals, a_mask, b_vals, b_mask, shift=na0 - nb0, lags=(k_lo, k_hi), count=min(count_a, count_b))
    lags = np.arange(k_lo, k_hi + 1)
    finite = np.isfinite(corr)
    if not finite.any():
        raise SyncError(
            f"no lag within {center_lag_ns / 1e9:+.3f} ± {max_lag_ns / 1e9:.3f} s has enough overlapping samples "
            f"with variance ({int(count_a)} and {int(count_b)} valid grid samples)"
        )
    i = int(np.nanargmax(corr))
    peak = float(corr[i])
    frac = 0.0
    if 0 < i < len(corr) - 1 and finite[i - 1] and finite[i + 1]:
        c0, cm, cp = corr[i], corr[i - 1], corr[i + 1]
        den = cm - 2.0 * c0 + cp
        if den < 0:
            frac = float(np.clip(0.5 * (cm - cp) / den, -0.5, 0.5))
            peak = float(c0 - 0.25 * (cm - cp) * frac)
    lag_ns = round((lags[i] + frac) * step)
    sharp = _sharpness(corr, i, peak)
    center = int(tb[0] + (tb[-1] - tb[0]) // 2)
    return LagEstimate(center, lag_ns, peak, sharp)


def _masked_ncc(
    a: FloatArray,
    ma: FloatArray,
    b: FloatArray,
    mb: FloatArray,
    *,
    shift: int,
    lags: tuple[int, int],
    count: float,
) -> FloatArray:
    """Pearson correlation of ``a(n)`` and ``b(n - k)`` over the overlapping valid samples, for each k in ``lags``.

    ``a[i]`` is grid point ``shift + i`` when ``b[j]`` is grid point ``j``; lags where fewer than
    ``MIN_OVERLAP_SHARE * count`` samples overlap, or one side has no variance, are NaN.
    """
    k_lo, k_hi = lags
    la, lb = len(ma), len(mb)
    nfft = sfft.next_fast_len(la + lb - 1, real=True)

    def f(x: FloatArray) -> npt.NDArray[np.complex128]:
        out: npt.NDArray[np.complex128] = sfft.rfft(x, nfft, axis=0)
        return out

    fa, fma, fa2 = f(a), f(ma), f(np.sum(a * a, axis=1))
    br = b[::-1]
    fb, fmb, fb2 = f(br), f(mb[::-1]), f(np.sum(br * br, axis=1))

    def back(x: npt.NDArray[np.complex128]) -> FloatArray:
        out: FloatArray = sfft.irfft(x, nfft, axis=0)[: la + lb - 1]
        return out

    n = np.rint(back(fma * fmb))
    sa = back(fa * fmb[:, None])
    sb = back(fma[:, None] * fb)
    saa = back(fa2 * fmb)
    sbb = back(fma * fb2)
    sab = back(np.sum(fa * fb, axis=1))
    # full[d + lb - 1] = sum_i a[i] b[i - d]; lag k pairs grid n with n - k, i.e. d = k - shift.
    idx = np.arange(k_lo, k_hi + 1) - shift + lb - 1
    inside = (idx >= 0) & (idx < la + lb - 1)
    out = np.full(len(idx), np.nan)
    j = idx[inside]
    nn = n[j]
    with np.errstate(invalid="ignore", divide="ignore"):
        num = sab[j] - np.sum(sa[j] * sb[j], axis=1) / nn
        var_a = saa[j] - np.sum(sa[j] ** 2, axis=1) / nn
        var_b = sbb[j] - np.sum(sb[j] ** 2, axis=1) / nn
        r = num / np.sqrt(var_a * var_b)
    tiny = 1e-12 * max(float(saa.max(initial=0.0)), float(sbb.max(initial=0.0)), 1e-300)
    good = (nn >= MIN_OVERLAP_SHARE * count) & (var_a > tiny) & (var_b > tiny)
    out[inside] = np.where(good, np.clip(r, -1.0, 1.0), np.nan)
    return out


def _sharpness(corr: FloatArray, i: int, peak: float) -> float:
    if peak <= 0 or i == 0 or i == len(corr) - 1:
        return 0.0
    half = 0.5 * peak
    below = ~(corr > half)  # NaN counts as below: no evidence of the lobe going on
    left = np.flatnonzero(below[:i])
    right = np.flatnonzero(below[i + 1 :])
    if len(left) == 0 and len(right) == 0:
        return 0.0
    outside = []
    if len(left):
        outside.append(corr[: left[-1] + 1])
    if len(right):
        outside.append(corr[i + 1 + right[0] :])
    rest = np.concatenate(outside)
    rest = rest[np.isfinite(rest)]
    return float(peak - rest.max()) if len(rest) else float(peak)


# --- robust line -----------------------------------------------------------------------------


def _theil_sen(x: FloatArray, y: FloatArray) -> tuple[float, float]:
    n = len(x)
    if n > 300:
        # Pairs half the sample apart: O(n) pairs that still span the x range.
        i = np.arange(n // 2)
        j = i + n // 2
    else:
        i, j = np.triu_indices(n, 1)
    dx = x[j] - x[i]
    ok = dx != 0
    slope = float(np.median((y[j] - y[i])[ok] / dx[ok])) if ok.any() else 0.0
    return float(np.median(y - slope * x)), slope


def huber_line(
    x: npt.ArrayLike, y: npt.ArrayLike, *, delta: float, weights: npt.ArrayLike | None = None, max_iter: int = 100
) -> LineFit:
    """Huber-loss fit of ``y = intercept + slope * x`` (IRLS from the Theil-Sen line).

    ``delta`` (in units of ``y``) is where the loss turns from quadratic to linear; optional
    ``weights`` (>= 0) scale each point's loss. With one distinct ``x`` the slope is 0.
    """
    xa = np.asarray(x, dtype=np.float64).ravel()
    ya = np.asarray(y, dtype=np.float64).ravel()
    wa = np.ones_like(xa) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    if not (len(xa) == len(ya) == len(wa)) or len(xa) == 0:
        raise InvalidDataError("huber_line", found=f"lengths {len(xa)}, {len(ya)}, {len(wa)}", expected="equal, > 0")
    if not (np.isfinite(xa).all() and np.isfinite(ya).all() and np.isfinite(wa).all() and (wa >= 0).all()):
        raise InvalidDataError("huber_line", found="non-finite values or negative weights", expected="finite data")
    if not delta > 0:
        raise InvalidDataError("delta", found=delta, expected="a positive threshold")
    use = wa > 0
    if not use.any():
        raise InvalidDataError("weights", found="all zero", expected="at least one positive weight")
    fit_slope = np.ptp(xa[use]) > 0
    a, b = _theil_sen(xa[use], ya[use]) if fit_slope else (float(np.median(ya[use])), 0.0)
    for _ in range(max_iter):
        r = ya - (a + b * xa)
        ar = np.abs(r)
        w = wa * np.where(ar <= delta, 1.0, delta / np.maximum(ar, 1e-300))
        sw = w.sum()
        xm, ym = (w * xa).sum() / sw, (w * ya).sum() / sw
        if fit_slope:
            sxx = (w * (xa - xm) ** 2).sum()
            nb = float((w * (xa - xm) * (ya - ym)).sum() / sxx) if sxx > 0 else 0.0
        else:
            nb = 0.0
        na = float(ym - nb * xm)
        done = abs(na - a) <= 1e-12 * (1.0 + abs(a)) + 1e-9 * delta and abs(nb - b) * (np.ptp(xa) + 1.0) <= 1e-9 * delta
        a, b = na, nb
        if done:
            break
    r = ya - (a + b * xa)
    inl = (np.abs(r) <= delta) & use
    rms = float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else float("nan")
    return LineFit(a, b, rms, inl)

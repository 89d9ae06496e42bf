"""Cues and head rotation over normalised handover time (paper 000, Figs. 3 and 4).

Each handover is sampled at ``bins`` points of its normalised time (bin centres, 0–100 %),
each point taking the cue of the nearest labelled frame. A cue's share at a point is the
fraction of the condition's handovers showing it there, among those with a fixation there
(Outlier and No Gaze left out, as in Fig. 2; Own Hand counted as Cup). The head rotation is
the absolute rotation since the segment's start (Fig. 4), mean and std over the handovers.

The eyes-lead-the-head check compares, per handover, the first gaze shift away from the cup
with the time the head made half of its turn around that shift (:func:`eye_head_lead`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from gazelog.analysis.cue_shares import CONDITIONS, FIG2_CUES, IGNORED
from gazelog.analysis.handover_data import SegmentCues, rotation_since_deg
from gazelog.analysis.segments import CUP_CUES, Action
from gazelog.cues import GazeCue
from gazelog.timebase import nearest_index

FloatArray = npt.NDArray[np.float64]

DEFAULT_BINS = 100
#: A head turn smaller than this around a gaze shift is no turn (tracking noise is ~0.5°).
HEAD_MOVED_DEG = 3.0
#: The window around the first gaze shift off the cup in which the head's turn is measured.
LEAD_BEFORE_NS = 500_000_000
LEAD_AFTER_NS = 1_000_000_000


def bin_samples(sc: SegmentCues, bins: int) -> npt.NDArray[np.int64] | None:
    """Indices into the segment's frames at the bin centres, or None for a segment without frames."""
    if len(sc.t_ns) == 0:
        return None
    s = sc.segment
    centres = s.start_ns + ((np.arange(bins) + 0.5) / bins * s.duration_ns).astype(np.int64)
    out: npt.NDArray[np.int64] = nearest_index(sc.t_ns, centres)
    return out


def _merged(cue: npt.NDArray[np.str_]) -> npt.NDArray[np.str_]:
    out = cue.copy()
    out[out == GazeCue.OWN_HAND.value] = GazeCue.CUP.value
    return out


def _grid(
    segments: Sequence[SegmentCues], condition: str, bins: int, values: Callable[[SegmentCues], npt.NDArray[Any]]
) -> npt.NDArray[Any] | None:
    """``values`` of each of the condition's handovers at the bin centres (handovers x bins)."""
    picked = []
    for sc in segments:
        if sc.segment.action is Action.HANDOVER and sc.segment.condition == condition:
            idx = bin_samples(sc, bins)
            if idx is not None:
                picked.append(values(sc)[idx])
    return np.stack(picked) if picked else None


def cue_evolution(segments: Sequence[SegmentCues], bins: int = DEFAULT_BINS) -> pd.DataFrame:
    """Columns ``condition, bin, t_pct, cue, share, handovers`` (share in 0-1)."""
    rows = []
    t_pct = (np.arange(bins) + 0.5) / bins * 100.0
    for cond in CONDITIONS:
        grid = _grid(segments, cond, bins, lambda sc: _merged(sc.cue))
        if grid is None:
            continue
        fixated = ~np.isin(grid, list(IGNORED))
        n = fixated.sum(axis=0)
        for c in FIG2_CUES:
            share = np.where(n > 0, (grid == c.value).sum(axis=0) / np.maximum(n, 1), np.nan)
            for b in range(bins):
                rows.append(
                    {
                        "condition": cond,
                        "bin": b,
                        "t_pct": t_pct[b],
                        "cue": c.value,
                        "share": share[b],
                        "handovers": n[b],
                    }
                )
    return pd.DataFrame(rows, columns=["condition", "bin", "t_pct", "cue", "share", "handovers"])


def head_evolution(segments: Sequence[SegmentCues], bins: int = DEFAULT_BINS) -> pd.DataFrame:
    """Columns ``condition, bin, t_pct, mean_deg, std_deg, handovers``."""
    rows = []
    t_pct = (np.arange(bins) + 0.5) / bins * 100.0
    for cond in CONDITIONS:
        grid = _grid(segments, cond, bins, lambda sc: sc.head_deg)
        if grid is None:
            continue
        ok = np.isfinite(grid)
        n = ok.sum(axis=0)
        filled = np.where(ok, grid, 0.0)
        mean = np.where(n > 0, filled.sum(axis=0) / np.maximum(n, 1), np.nan)
        var = np.where(n > 1, ((filled - mean) ** 2 * ok).sum(axis=0) / np.maximum(n - 1, 1), np.nan)
        for b in range(bins):
            rows.append(
                {
                    "condition": cond,
                    "bin": b,
                    "t_pct": t_pct[b],
                    "mean_deg": mean[b],
                    "std_deg": float(np.sqrt(var[b])),
                    "handovers": int(n[b]),
                }
            )
    return pd.DataFrame(rows, columns=["condition", "bin", "t_pct", "mean_deg", "std_deg", "handovers"])


def eye_head_lead(segments: Sequence[SegmentCues]) -> pd.DataFrame:
    """Per handover, at its first gaze shift off the cup (the first fixated frame of another
    cue): when the head made half of the turn it makes around that shift (relative to its
    pose :data:`LEAD_BEFORE_NS` before, over the next :data:`LEAD_AFTER_NS`), and the lead of
    the eyes (head's half-turn time minus the shift; negative: the head moved first)."""
    rows = []
    cups = CUP_CUES[Action.HANDOVER]
    for sc in segments:
        s = sc.segment
        if s.action is not Action.HANDOVER or len(sc.t_ns) == 0:
            continue
        away = np.flatnonzero(~np.isin(sc.cue, list(cups | IGNORED)))
        if not len(away):
            continue
        t_eye = int(sc.t_ns[away[0]])
        lo, hi = np.searchsorted(sc.t_ns, [t_eye - LEAD_BEFORE_NS, t_eye + LEAD_AFTER_NS])
        turn = rotation_since_deg(sc.head_q[lo:hi], sc.head_q[lo])
        half = np.nan
        if len(turn) and np.isfinite(turn).any() and np.nanmax(turn) >= HEAD_MOVED_DEG:
            k = int(np.flatnonzero(np.nan_to_num(turn, nan=-1.0) >= np.nanmax(turn) / 2)[0])
            half = float((sc.t_ns[lo + k] - t_eye) / 1e6)
        rows.append(
            {
                "session": s.session,
                "participant": s.participant,
                "trial_id": s.trial_id,
                "condition": s.condition,
                "eye_shift_ms": float((t_eye - s.start_ns) / 1e6),
                "head_turn_deg": float(np.nanmax(turn)) if len(turn) and np.isfinite(turn).any() else np.nan,
                "eye_lead_ms": half,
            }
        )
    return pd.DataFrame(
        rows,
        columns=["session", "participant", "trial_id", "condition", "eye_shift_ms", "head_turn_deg", "eye_lead_ms"],
    )


def window_share(evolution: pd.DataFrame, condition: str | None, cue: str, lo_pct: float, hi_pct: float) -> float:
    """Mean share of ``cue`` over the bins with centres in ``[lo_pct, hi_pct)``, handovers weighted."""
    e = evolution[(evolution["cue"] == cue) & (evolution["t_pct"] >= lo_pct) & (evolution["t_pct"] < hi_pct)]
    if condition is not None:
        e = e[e["condition"] == condition]
    w = e["handovers"].to_numpy(np.float64)
    v = e["share"].to_numpy(np.float64)
    ok = np.isfinite(v) & (w > 0)
    return float((v[ok] * w[ok]).sum() / w[ok].sum()) if ok.any() else float("nan")


def bell(evolution: pd.DataFrame, condition: str, cue: str = GazeCue.FACE.value) -> tuple[float, float, float]:
    """The cue's curve as a bell: (peak share, peak time %, width % at half the peak)."""
    e = evolution[(evolution["condition"] == condition) & (evolution["cue"] == cue)].sort_values("t_pct")
    if e.empty or not np.isfinite(e["share"]).any():
        return (float("nan"), float("nan"), float("nan"))
    # A 5-bin moving average: single bins of a few handovers are noisy.
    v = pd.Series(e["share"].to_numpy()).rolling(5, center=True, min_periods=1).mean().to_numpy()
    t = e["t_pct"].to_numpy()
    k = int(np.nanargmax(v))
    above = v >= v[k] / 2
    lo = k
    while lo > 0 and above[lo - 1]:
        lo -= 1
    hi = k
    while hi < len(v) - 1 and above[hi + 1]:
        hi += 1
    step = float(t[1] - t[0]) if len(t) > 1 else 100.0
    return (float(v[k]), float(t[k]), float(t[hi] - t[lo] + step))

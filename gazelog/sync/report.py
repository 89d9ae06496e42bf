"""The sync report of a dataset: per session and clock how it was placed and how well, with a figure.

The numbers come from the manifest (each clock's ``method`` and ``quality``) and from the
session MCAP's sync attachment (the window-by-window lags of each signal fit), so the report
needs nothing but the dataset.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from gazelog.atomic import save_figure
from gazelog.converters.session import SYNC_REPORT_ATTACHMENT
from gazelog.formats.reader import DatasetReader
from gazelog.sync.solve import CONFIDENCE_WARNING


def sync_report(dataset: str | Path) -> dict[str, Any]:
    """Per session: the reference clock, each clock's method and quality, the fits and warnings."""
    out: dict[str, Any] = {"sessions": {}}
    with DatasetReader(dataset) as ds:
        for info in ds.sessions:
            raw = ds.attachments(info.id).get(SYNC_REPORT_ATTACHMENT)
            detail = json.loads(raw) if raw else {}
            clocks = {}
            for c in info.clocks:
                if not c.segments and c.method == "identity":
                    continue
                q = dict(c.quality)
                seg = c.segments[0]
                clocks[c.clock_id] = {
                    "method": c.method,
                    "segments": len(c.segments),
                    "offset_s": seg.offset_ns / 1e9,
                    "drift_ppm": seg.drift_ppm,
                    **q,
                    "streams": [s.id for s in info.streams if s.clock == c.clock_id],
                    "warning": q.get("confidence", 1.0) < CONFIDENCE_WARNING,
                }
            out["sessions"][info.id] = {
                "reference": info.metadata.get("sync_reference_clock"),
                "clocks": clocks,
                "links": detail.get("links", []),
                "warnings": detail.get("warnings", []),
            }
    return out


def plot_sync_report(report: dict[str, Any], path: str | Path) -> Path:
    """One panel per signal fit: the window lags about the fitted offset + drift line (ms)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    links = [(sid, lk) for sid, s in report["sessions"].items() for lk in s["links"] if lk.get("windows")]
    n = max(len(links), 1)
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.2 * n + 0.6), squeeze=False)
    for ax, (sid, lk) in zip(axes[:, 0], links, strict=False):
        w = lk["windows"]
        c = np.array([x["center_ns"] for x in w], dtype=np.int64)
        lag = np.array([x["lag_ns"] for x in w], dtype=np.int64)
        fit = lk["offset_ns"] + lk["drift_ppm"] * 1e-6 * (c - lk["pivot_ns"]).astype(np.float64)
        t_s = (c - c.min()).astype(np.float64) / 1e9
        resid = (lag.astype(np.float64) - fit) / 1e6
        ok = np.array([x["inlier"] for x in w], dtype=bool)
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.plot(t_s[ok], resid[ok], "o", ms=4, label="window lag − fit (kept)")
        if (~ok).any():
            ax.plot(t_s[~ok], resid[~ok], "x", ms=5, color="tab:red", label="rejected")
        ax.set_title(
            f"{sid}: {lk['camera_clock']} → {lk['head_clock']} (drift {lk['drift_ppm']:+.1f} ppm, "
            f"rms {lk['residual_rms_ms']:.2f} ms, confidence {lk['confidence']:.2f})",
            fontsize=9,
        )
        ax.set_ylabel("ms")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("camera time since first window (s)")
    if not links:
        axes[0, 0].text(0.5, 0.5, "no signal fits in this dataset", ha="center", va="center")
        axes[0, 0].set_axis_off()
    fig.tight_layout()
    out = save_figure(fig, path, dpi=110)
    plt.close(fig)
    return out

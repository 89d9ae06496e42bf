"""Figures of the strategy replay (paper 001, Figs. 10-15), each as PNG and SVG.

Colours are fixed per strategy and per measure across figures. Matplotlib runs on its
non-interactive backend: the analysis runs headless. The paper's means are drawn beside ours.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from gazelog.analysis import paper001 as P
from gazelog.analysis.replay_stats import table_2, table_3, table_4
from gazelog.atomic import save_png_svg
from gazelog.errors import InvalidDataError

STRATEGY_COLOURS: Mapping[str, str] = {
    "nearest_neighbour": "#1f77b4",
    "hand_threshold": "#ff7f0e",
    "gaze_cone": "#2ca02c",
}
OTHER_COLOUR = "#7f7f7f"
MEASURE_COLOURS: Mapping[str, str] = {"q1_s": "#9467bd", "q3_s": "#8c564b", "q2": "#e377c2", "q4": "#17becf"}
MEASURE_LABELS: Mapping[str, str] = {
    "q1_s": "Q1 detection time",
    "q3_s": "Q3 robot time",
    "q2": "Q2 intermediate points",
    "q4": "Q4 robot stops",
}
#: Within this distance (m) of its closest approach the hand is taken to be still at the start.
AT_START_M = 0.01


def save(fig: Figure, out: Path, name: str) -> tuple[Path, Path]:
    """``name.png`` and ``name.svg`` in ``out``, each written whole or not at all; closes the figure."""
    paths = save_png_svg(fig, out, name)
    plt.close(fig)
    return paths


def _colour(strategy: str) -> str:
    return STRATEGY_COLOURS.get(strategy, OTHER_COLOUR)


def _ordered(names: Sequence[str]) -> list[str]:
    return [*(s for s in P.STRATEGIES if s in names), *sorted(set(names) - set(P.STRATEGIES))]


def fig_timeline(  # noqa: PLR0917 - positional in the order the replay hands them over
    t_s: npt.ArrayLike,
    hand_distance_m: npt.ArrayLike,
    target_ids: Sequence[str],
    detections: Mapping[str, Sequence[tuple[float, str]]],
    segments: Mapping[str, Sequence[tuple[float, float, str | None, str]]],
    start: str,
    desired: str,
    out: Path,
    name: str = "fig10_timeline",
) -> tuple[Path, Path]:
    """One trajectory as in Figs. 10-12: the hand's distance to the points over time (top), then one
    panel per strategy with its detected target (step plot) and the robot's segments (bars from
    start to stop, the stop marked). ``segments`` rows are ``(t_start, t_stop, from, to)``."""
    t = np.asarray(t_s, dtype=np.float64)
    d = np.asarray(hand_distance_m, dtype=np.float64)
    ids = [str(x) for x in target_ids]
    if t.ndim != 1 or len(t) < 2:
        raise InvalidDataError("fig_timeline t_s", found=f"shape {t.shape}", expected="a vector of 2 or more times")
    if d.shape != (len(t), len(ids)):
        raise InvalidDataError(
            "fig_timeline hand_distance_m", found=f"shape {d.shape}", expected=f"{(len(t), len(ids))}"
        )
    strategies = _ordered([*detections, *segments])
    fig, axes = plt.subplots(
        1 + len(strategies), 1, figsize=(9, 2.8 + 1.8 * len(strategies)), sharex=True, squeeze=False
    )
    top = axes[0, 0]
    for j, target in enumerate(ids):
        style: dict[str, Any] = {"color": "#bbbbbb", "lw": 0.8}
        if target == start:
            style = {"color": "#555555", "lw": 2, "ls": "--", "label": f"start {start}"}
        elif target == desired:
            style = {"color": "black", "lw": 2, "label": f"desired {desired}"}
        top.plot(t, d[:, j], **style)
    marks: list[float] = []
    if desired in ids:
        dd = d[:, ids.index(desired)]
        k_desired = int(np.nanargmin(dd)) if np.isfinite(dd).any() else len(t) - 1
        if start in ids:
            ds = d[: k_desired + 1, ids.index(start)]
            if np.isfinite(ds).any():
                marks.append(float(t[np.flatnonzero(ds <= np.nanmin(ds) + AT_START_M)[-1]]))
        marks.append(float(t[k_desired]))
    top.plot([], [], color="#bbbbbb", lw=0.8, label="intermediate points")
    top.set_ylabel("hand distance (m)")
    top.set_title(f"Trajectory {start} → {desired}")
    top.legend(frameon=False, fontsize="small", loc="upper right")
    t_end = float(t[-1])
    for ax, s in zip(axes[1:, 0], strategies, strict=True):
        det, seg = list(detections.get(s, ())), list(segments.get(s, ()))
        named = [x for _, x in det] + [x for row in seg for x in (row[2], row[3]) if x is not None]
        lanes = list(dict.fromkeys([start, *(x for x in named if x not in (start, desired)), desired]))
        y = {p: i for i, p in enumerate(lanes)}
        c = _colour(s)
        if det:
            ts = [float(a) for a, _ in det] + [t_end]
            ys = [y[x] for _, x in det]
            ax.step(ts, [*ys, ys[-1]], where="post", color=c, lw=2, label="detected target")
            ax.plot(ts[:-1], ys, "o", color=c, ms=4)
        for t0, t1, _, to in seg:
            ax.barh(y[to] - 0.22, t1 - t0, left=t0, height=0.25, color=c, alpha=0.4, edgecolor=c)
            ax.plot(t1, y[to] - 0.22, "v", color="black", ms=5)
            ax.annotate(f"{t1:.2f} s", (t1, y[to] - 0.22), xytext=(3, -9), textcoords="offset points", fontsize=7)
        ax.set_yticks(range(len(lanes)), lanes)
        ax.set_ylim(-0.7, len(lanes) - 0.4)
        ax.set_ylabel(P.STRATEGY_NAMES.get(s, s), fontsize="small")
        ax.legend(
            [Line2D([], [], color=c, lw=2), Patch(color=c, alpha=0.4), Line2D([], [], ls="", marker="v", color="k")],
            ["detected target", "robot segment", "robot stop"],
            frameon=False,
            fontsize="x-small",
            loc="upper left",
        )
    for row in axes[:, 0]:
        for m in marks:
            row.axvline(m, color="black", ls=":", lw=1)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return save(fig, out, name)


def _main_values(results: pd.DataFrame, strategy: str, measure: str) -> npt.NDArray[np.float64]:
    rows = results[(results["sweep"] == "main") & (results["strategy"] == strategy)]
    v: npt.NDArray[np.float64] = pd.to_numeric(rows[measure], errors="coerce").to_numpy(np.float64, na_value=np.nan)
    return v[np.isfinite(v)]


def fig_strategies(results: pd.DataFrame, out: Path, name: str = "fig13_strategies") -> tuple[Path, Path]:
    """Fig. 13: box plots per strategy of (a) Q1 and Q3, (b) Q2 and Q4; the paper's means as crosses."""
    summary = table_2(results).set_index("strategy")
    strategies = _ordered([str(s) for s in summary.index])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = len(strategies) + 1
    for ax, measures, unit in ((axes[0], ("q1_s", "q3_s"), "time (s)"), (axes[1], ("q2", "q4"), "count")):
        for g, m in enumerate(measures):
            pos = [g * width + k for k in range(len(strategies))]
            data = [_main_values(results, s, m) for s in strategies]
            box = ax.boxplot(data, positions=pos, widths=0.7, patch_artist=True, medianprops={"color": "black"})
            for patch, s in zip(box["boxes"], strategies, strict=True):
                patch.set(facecolor=_colour(s), alpha=0.6)
            ax.plot(pos, summary.loc[strategies, f"paper_{m}_mean"], "kx", ms=8)
        ax.set_xticks(
            [g * width + (len(strategies) - 1) / 2 for g in range(len(measures))], [MEASURE_LABELS[m] for m in measures]
        )
        ax.set_ylabel(unit)
    axes[0].set_title("(a) detection and robot time")
    axes[1].set_title("(b) intermediate points and robot stops")
    handles = [Patch(color=_colour(s), alpha=0.6) for s in strategies] + [Line2D([], [], ls="", marker="x", color="k")]
    labels = [*(P.STRATEGY_NAMES.get(s, s) for s in strategies), "paper mean"]
    fig.legend(handles, labels, frameon=False, loc="lower center", ncol=len(labels), bbox_to_anchor=(0.5, -0.06))
    fig.tight_layout()
    return save(fig, out, name)


def _sweep_figure(table: pd.DataFrame, labels: Sequence[str], xlabel: str, title: str) -> Figure:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    x = np.arange(len(table))
    for ax, measures, unit in ((axes[0], ("q1_s", "q3_s"), "time (s)"), (axes[1], ("q2", "q4"), "count")):
        for m in measures:
            c = MEASURE_COLOURS[m]
            mean, std = table[f"{m}_mean"].to_numpy(np.float64), table[f"{m}_std"].to_numpy(np.float64)
            ax.errorbar(x, mean, yerr=np.nan_to_num(std), color=c, marker="o", capsize=3, label=f"{MEASURE_LABELS[m]}")
            ax.plot(
                x,
                table[f"paper_{m}_mean"],
                color=c,
                ls="--",
                marker="s",
                mfc="none",
                label=f"{MEASURE_LABELS[m].split()[0]} paper",
            )
        ax.set_xticks(x, list(labels))
        ax.set_xlabel(xlabel)
        ax.set_ylabel(unit)
        ax.legend(frameon=False, fontsize="small")
    axes[0].set_title(f"(a) {title}: Q1, Q3 (mean ± std)")
    axes[1].set_title(f"(b) {title}: Q2, Q4 (mean ± std)")
    fig.tight_layout()
    return fig


def fig_lambda(results: pd.DataFrame, out: Path, name: str = "fig14_lambda_d") -> tuple[Path, Path]:
    """Fig. 14: strategy 3's four measures over the hand threshold λd (the "lambda_d" sweep)."""
    table = table_3(results)
    labels = [f"{100 * float(v):g}" for v in table["lambda_d_m"]]
    return save(_sweep_figure(table, labels, "λd (cm)", "hand threshold"), out, name)


def fig_alpha(results: pd.DataFrame, out: Path, name: str = "fig15_alpha") -> tuple[Path, Path]:
    """Fig. 15: strategy 3's four measures over the gaze-cone half-angle α (the "alpha" sweep)."""
    table = table_4(results)
    labels = [f"{float(v):g}" for v in table["alpha_deg"]]
    return save(_sweep_figure(table, labels, "α (°)", "eye-gaze window"), out, name)

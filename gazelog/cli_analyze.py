"""The ``gazelog analyze …`` commands (a thin layer over :mod:`gazelog.analysis`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.console import Console

if TYPE_CHECKING:
    from gazelog.analysis.finding import Finding


def add_parsers(sub: Any) -> None:
    an = sub.add_parser("analyze", help="the offline analyses of the two studies")
    asub = an.add_subparsers(dest="analysis", required=True, metavar="ANALYSIS")
    h = asub.add_parser("handover", help="paper 000: gaze cues during handovers (Table I, Figs. 2-4, statistics)")
    h.add_argument("dataset", type=Path)
    h.add_argument("--out", type=Path, required=True, help="output folder (absent or empty)")
    h.add_argument(
        "--labels",
        default="auto",
        help="label source: auto, truth, an annotator's name, or 'effective' (manual > imported > auto)",
    )
    h.add_argument("--truth", type=Path, help="a simulated study's truth folder: also score the segmentation")
    h.add_argument("--session", action="append", default=[], help="only this session (repeatable)")
    h.add_argument("--overwrite", action="store_true", help="replace a non-empty output folder")
    r = asub.add_parser("replay", help="paper 001: intention strategies and a simulated UR5 (Tables 1-4, Q1-Q4)")
    r.add_argument("dataset", type=Path)
    r.add_argument("--out", type=Path, required=True, help="output folder (absent or empty)")
    r.add_argument(
        "--robot",
        choices=("kinematic", "sim"),
        default="kinematic",
        help="kinematic: the planned trajectories only; sim: also executed in MuJoCo (tracking, contacts)",
    )
    r.add_argument("--preemptive", action="store_true", help="a new goal interrupts the current trajectory")
    r.add_argument("--render", action="store_true", help="draw the setup to setup.png (offscreen, MUJOCO_GL=egl)")
    r.add_argument("--session", action="append", default=[], help="only this session (repeatable)")
    r.add_argument("--overwrite", action="store_true", help="replace a non-empty output folder")
    e = asub.add_parser("esn", help="paper 000: an Echo State Network classifies the cup's fill level from gaze cues")
    e.add_argument("dataset", type=Path)
    e.add_argument("--out", type=Path, required=True, help="output folder (absent or empty)")
    e.add_argument(
        "--grid", choices=("small", "paper"), default="small", help="search space (paper: 576 configurations)"
    )
    e.add_argument(
        "--labels",
        default="auto",
        help="label source: auto, truth, an annotator's name, or 'effective' (manual > imported > auto)",
    )
    e.add_argument("--seed", type=int, default=0, help="seed of the reservoirs and the fold splits")
    e.add_argument("--session", action="append", default=[], help="only this session (repeatable)")
    e.add_argument("--overwrite", action="store_true", help="replace a non-empty output folder")


def decided_findings(findings: Sequence[Finding], paper: str) -> str:
    """``"7 of 9 decided findings of paper 000 hold"``: the findings the data could decide."""
    decided = [f for f in findings if f.holds is not None]
    return f"{sum(1 for f in decided if f.holds)} of {len(decided)} decided findings of paper {paper} hold"


def findings_line(result: Any) -> str:
    """The handover analysis's :func:`decided_findings`, saying how many the data could not decide."""
    undecided = sum(1 for f in result.findings if f.holds is None)
    text = decided_findings(result.findings, "000")
    return text + (f" ({undecided} undecided: too few handovers)" if undecided else "")


def run_analyze(args: argparse.Namespace, out: Console, bar: Any) -> int:
    if args.analysis == "replay":
        return _replay(args, out, bar)
    if args.analysis == "esn":
        return _esn(args, out, bar)
    from gazelog.analysis.handover import analyze_handover

    with bar.bar:
        result = analyze_handover(
            args.dataset,
            args.out,
            labels=args.labels,
            truth=args.truth,
            sessions=args.session or None,
            overwrite=args.overwrite,
            progress=bar,
        )
    seg = result.segments
    n = int((seg["action"] == "handover").sum()) if len(seg) else 0
    out.print(
        f"{n} handovers, {len(seg)} segments analysed with the {args.labels!r} labels; {findings_line(result)}",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    for f in result.findings:
        mark = {True: "holds", False: "does not hold", None: "n/a"}[f.holds]
        out.print(f"  {mark}: {f.statement} ({f.detail})", markup=False, highlight=False, soft_wrap=True)
    out.print(f"summary, tables and figures in {result.out}", markup=False, highlight=False, soft_wrap=True)
    return 0


def _replay(args: argparse.Namespace, out: Console, bar: Any) -> int:
    from gazelog.analysis.replay_analysis import analyze_replay

    with bar.bar:
        a = analyze_replay(
            args.dataset,
            args.out,
            robot=args.robot,
            preemptive=args.preemptive,
            sessions=args.session or None,
            overwrite=args.overwrite,
            render=args.render,
            progress=bar,
        )
    for r in a.table_2.to_dict("records"):
        out.print(
            f"{r['strategy']}: Q1 {float(r['q1_s_mean']):.2f} s, Q2 {float(r['q2_mean']):.2f}, "
            f"Q3 {float(r['q3_s_mean']):.2f} s, Q4 {float(r['q4_mean']):.2f} (mean over {int(r['n'])})",
            markup=False,
            highlight=False,
        )
    if a.sim is not None:
        out.print(
            f"MuJoCo: {a.sim.runs} runs at {a.sim.real_time_factor:.0f}x real time, largest ball deviation "
            f"{a.sim.max_ball_error_mm:.2f} mm, contacts: {', '.join(a.sim.contacts) or 'none'}",
            markup=False,
            highlight=False,
        )
    out.print(
        f"{decided_findings(a.findings, '001')}; tables, figures and summary in {a.out}",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    return 0


def esn_line(a: Any) -> str:
    """One line on the ESN experiment: its test accuracy per input, or why it did not run."""
    if a.experiment is None:
        return f"ESN not run: {a.why}"
    acc = {r["input"]: r for r in a.accuracy.to_dict("records")}
    parts = [f"{k} {100 * r['test_mean']:.1f} ± {100 * r['test_std']:.1f} %" for k, r in acc.items()]
    return "ESN test accuracy (paper 72 ± 8.5 %): " + ", ".join(parts)


def _esn(args: argparse.Namespace, out: Console, bar: Any) -> int:
    from gazelog.analysis.esn_analysis import analyze_esn

    with bar.bar:
        a = analyze_esn(
            args.dataset,
            args.out,
            labels=args.labels,
            grid=args.grid,
            sessions=args.session or None,
            seed=args.seed,
            overwrite=args.overwrite,
            progress=bar,
        )
    for line in (esn_line(a), f"{decided_findings(a.findings, '000')} (ESN); tables, figures and model in {a.out}"):
        out.print(line, markup=False, highlight=False, soft_wrap=True)
    return 0

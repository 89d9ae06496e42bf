"""The strategy replay (paper 001) as a section of the demo's ``report.html``."""

from __future__ import annotations

from gazelog.analysis.replay_analysis import ReplayAnalysis
from gazelog.report import Check, Figure, KeyValues, Paragraph, Section, Table

_MEASURES = ("q1_s", "q2", "q3_s", "q4")


def _with_paper(frame_cols: list[str]) -> dict[str, str]:
    return {c: "{:.2f}" for c in frame_cols}


def replay_section(a: ReplayAnalysis) -> Section:
    f = a.figures
    blocks: list[Paragraph | Figure | Table | KeyValues | Check] = []
    n = a.results[a.results["sweep"] == "main"]["trial_id"].nunique()
    items = [
        ("dataset", str(a.dataset)),
        ("trials", str(n)),
        ("robot", a.robot_mode + (", preemptive" if a.preemptive else ", a new goal once a trajectory has finished")),
    ]
    items += [
        (str(r.quantity), f"{r.value:.3g}" if isinstance(r.value, float) else str(r.value))
        for r in a.robot.itertuples()
    ]
    if a.sim is not None:
        s = a.sim
        items += [
            ("MuJoCo runs", f"{s.runs} ({s.simulated_s:.0f} s simulated, {s.real_time_factor:.0f}× real time)"),
            (
                "largest deviation from the plan",
                f"{s.max_joint_error_deg:.3f}° (joints), {s.max_ball_error_mm:.2f} mm (ball)",
            ),
            (
                "ball to target at the end",
                f"{s.median_final_error_mm:.3f} mm median, {s.max_final_error_mm:.3f} mm max",
            ),
            ("contacts", ", ".join(s.contacts) or "none"),
        ]
    blocks.append(KeyValues("What was replayed", items))
    cols = [*_MEASURES, *(f"paper_{m}" for m in _MEASURES)]
    if a.table_1 is not None:
        t1 = a.table_1[["name", *[c for c in cols if c in a.table_1.columns]]]
        fmt1 = _with_paper(list(t1.columns[1:]))
        blocks.append(Table("Table 1: the P1 → P16 trajectory", t1, formats=fmt1, csv=a.files.get("table_1")))
    for key, title, factor in (
        ("table_2", "Table 2: all trajectories, per strategy", "name"),
        ("table_3", "Table 3: strategy 3 per hand threshold λd (m)", "lambda_d_m"),
        ("table_4", "Table 4: strategy 3 per gaze-cone angle α (°)", "alpha_deg"),
    ):
        frame = getattr(a, key)
        picked = [factor] + [c for m in _MEASURES for c in (f"{m}_mean", f"{m}_std", f"paper_{m}_mean")]
        sub = frame[[c for c in picked if c in frame.columns]]
        blocks.append(Table(title, sub, formats={c: "{:.2f}" for c in sub.columns[1:]}, csv=a.files.get(key)))
    anova = a.anova[["factor", "measure", "F", "df_between", "df_within", "p", "paper_F", "paper_p"]]
    fmt = {"F": "{:.3g}", "p": "{:.3g}", "paper_F": "{:.4g}", "paper_p": "{:.3g}"}
    blocks.append(Table("One-way ANOVA (Tukey HSD pairs in tukey.csv)", anova, formats=fmt, csv=a.files.get("anova")))
    for key, title in (
        ("timeline", "One trajectory: the hand, each strategy's detections and the robot (Figs. 10-12)"),
        ("strategies", "Q1-Q4 per strategy (Fig. 13)"),
        ("lambda_d", "Q1-Q4 per λd (Fig. 14)"),
        ("alpha", "Q1-Q4 per α (Fig. 15)"),
    ):
        if key in f:
            blocks.append(Figure(title, f[key][0], f[key][1]))
    blocks += [Check(x.statement, x.holds, x.detail) for x in a.findings]
    return Section(
        "replay",
        "Strategy replay against a simulated UR5 (paper 001)",
        tuple(blocks),
        intro="Every recorded reach replayed through the three intention strategies; the UR5 carries the prop to "
        "each detection along pre-computed trajectories, accepting a new goal once the current one has finished.",
    )

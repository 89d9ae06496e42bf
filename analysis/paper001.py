"""The numbers paper 001 reports for its strategy comparison (Section 4), to print beside ours.

Values are copied as printed (``0.000`` stays ``0.0``; Table 1's ``2.0`` stays a float). Q1 and
Q3 are seconds, Q2 and Q4 counts (their means are fractional). Tables 3 and 4 print λd in cm and
α in degrees; the keys here are λd in metres and α in degrees, as in the results table.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

MEASURES: tuple[str, ...] = ("q1_s", "q2", "q3_s", "q4")
STRATEGIES: tuple[str, ...] = ("nearest_neighbour", "hand_threshold", "gaze_cone")
STRATEGY_NAMES: Mapping[str, str] = {
    "nearest_neighbour": "1 nearest neighbour",
    "hand_threshold": "2 hand threshold",
    "gaze_cone": "3 eye gaze",
}
#: Section 4: the settings of the main comparison (λd in m, α in degrees).
MAIN_LAMBDA_D_M = 0.15
MAIN_ALPHA_DEG = 60.0
#: Trajectories analysed: Section 4 (38 of 39 recorded), 4.4 (λd: 34), 4.5 (α: 37).
N_TRAJECTORIES = {"strategy": 38, "lambda_d_m": 34, "alpha_deg": 37}


@dataclass(frozen=True)
class MeanSd:
    mean: float
    sd: float


def _row(*v: float) -> dict[str, MeanSd]:
    return {m: MeanSd(v[2 * i], v[2 * i + 1]) for i, m in enumerate(MEASURES)}


#: Table 1: the P1 -> P16 trajectory, one value per strategy and measure.
TABLE_1_START, TABLE_1_DESIRED = "P1", "P16"
TABLE_1: Mapping[str, Mapping[str, float]] = {
    "nearest_neighbour": {"q1_s": 4.86, "q2": 2.0, "q3_s": 6.08, "q4": 2.0},
    "hand_threshold": {"q1_s": 5.34, "q2": 0.0, "q3_s": 7.87, "q4": 0.0},
    "gaze_cone": {"q1_s": 4.12, "q2": 1.0, "q3_s": 5.35, "q4": 1.0},
}
#: Table 2: mean and SD over 38 trajectories (λd = 0.15 m, α = 60°).
TABLE_2: Mapping[str, Mapping[str, MeanSd]] = {
    "nearest_neighbour": _row(2.47, 1.34, 2.63, 1.62, 4.18, 1.36, 1.84, 1.13),
    "hand_threshold": _row(2.82, 1.36, 0.50, 0.86, 4.89, 2.06, 0.42, 0.68),
    "gaze_cone": _row(1.54, 0.99, 2.32, 2.12, 3.23, 1.14, 0.58, 0.72),
}
#: Table 3: strategy 3 per λd (printed as 5 cm ... 30 cm), M and SD, 34 trajectories.
TABLE_3: Mapping[float, Mapping[str, MeanSd]] = {
    0.05: _row(1.12, 0.88, 2.47, 2.69, 2.74, 1.04, 0.53, 0.71),
    0.10: _row(1.22, 0.79, 2.06, 2.33, 2.98, 1.06, 0.53, 0.66),
    0.15: _row(1.48, 0.77, 2.38, 2.09, 3.09, 0.96, 0.53, 0.61),
    0.20: _row(1.86, 1.00, 2.65, 2.17, 3.58, 0.92, 1.24, 0.78),
    0.25: _row(2.23, 1.36, 2.59, 2.11, 3.85, 1.20, 1.38, 0.85),
    0.30: _row(2.31, 1.32, 2.47, 1.93, 3.97, 1.21, 1.59, 0.99),
}
#: Table 4: strategy 3 per α (degrees), M and SD, 37 trajectories. Rows 20°-60° are printed
#: (near) identical; 15° differs from them in Q2 SD (1.96), Q3 (3.19 / 1.06) and Q4 (0.57).
TABLE_4: Mapping[float, Mapping[str, MeanSd]] = {
    1.0: _row(2.19, 1.07, 0.65, 1.01, 4.23, 1.69, 0.41, 0.69),
    5.0: _row(1.55, 0.76, 1.14, 1.29, 3.55, 1.26, 0.54, 0.69),
    10.0: _row(1.53, 1.01, 1.92, 1.67, 3.25, 1.09, 0.54, 0.65),
    15.0: _row(1.51, 0.98, 2.22, 1.96, 3.19, 1.06, 0.57, 0.69),
    20.0: _row(1.51, 0.98, 2.22, 2.06, 3.18, 1.10, 0.54, 0.69),
    25.0: _row(1.51, 0.98, 2.22, 2.06, 3.17, 1.10, 0.54, 0.69),
    30.0: _row(1.51, 0.98, 2.22, 2.06, 3.17, 1.10, 0.54, 0.69),
    60.0: _row(1.51, 0.98, 2.22, 2.06, 3.17, 1.10, 0.54, 0.69),
}


@dataclass(frozen=True)
class Anova:
    """A one-way ANOVA as quoted in the text; ``F``/``p`` None where the paper gives none."""

    factor: str
    measure: str
    F: float | None
    df_between: int | None
    df_within: int | None
    p: float | None
    source: str
    note: str = ""


_Q4_LAMBDA_NOTE = "printed 'F(5, 198 = 7.486), p = 0.0': the same F as Q3, maybe a copy slip in the paper"
#: Section 4.2 (strategy), 4.4 (λd) and 4.5 (α). p as printed ("0.000", "0.0" -> 0.0).
ANOVA: tuple[Anova, ...] = (
    Anova("strategy", "q1_s", 10.66, 2, 111, 0.0, "4.2"),
    Anova("strategy", "q2", 19.21, 2, 111, 0.0, "4.2"),
    Anova("strategy", "q3_s", 10.77, 2, 111, 0.0, "4.2", "p printed as 0.0"),
    Anova("strategy", "q4", 30.62, 2, 111, 0.0, "4.2"),
    Anova("lambda_d_m", "q1_s", 8.099, 5, 198, 0.0, "4.4"),
    Anova("lambda_d_m", "q2", 0.294, 5, 198, 0.916, "4.4", "not significant"),
    Anova("lambda_d_m", "q3_s", 7.486, 5, 198, 0.0, "4.4"),
    Anova("lambda_d_m", "q4", 7.486, 5, 198, 0.0, "4.4", _Q4_LAMBDA_NOTE),
    Anova("alpha_deg", "q1_s", 2.230, 7, 288, 0.032, "4.5"),
    Anova("alpha_deg", "q2", 4.237, 7, 288, 0.0, "4.5"),
    Anova("alpha_deg", "q3_s", 5.451, 7, 288, 0.001, "4.5"),
    Anova("alpha_deg", "q4", None, 7, 288, None, "4.5", "only 'no significant effect'; F and p not given"),
)


@dataclass(frozen=True)
class Tukey:
    """A post hoc pair quoted in the text: ``a`` vs ``b``; ``p`` None where not printed."""

    factor: str
    measure: str
    a: str | float
    b: str | float
    significant: bool
    p: float | None
    note: str = ""


_S1, _S2, _S3 = STRATEGIES
TUKEY: tuple[Tukey, ...] = (
    Tukey("strategy", "q1_s", _S3, _S1, True, 0.004, "3 lower; 0.92 s, 37 %"),
    Tukey("strategy", "q1_s", _S3, _S2, True, 0.0, "3 lower"),
    Tukey("strategy", "q1_s", _S1, _S2, False, None, "'no significant differences between the other strategies'"),
    Tukey("strategy", "q2", _S2, _S1, True, 0.0, "2 fewer"),
    Tukey("strategy", "q2", _S3, _S1, False, None, "'lower by 20 %' (Table 2 gives 11.8 %)"),
    Tukey("strategy", "q3_s", _S3, _S1, True, 0.025, "3 lower by 23 %"),
    Tukey("strategy", "q3_s", _S3, _S2, True, 0.0, "3 lower"),
    Tukey("strategy", "q4", _S1, _S3, True, 0.0, "1 higher by 69 %"),
    Tukey("strategy", "q4", _S1, _S2, True, 0.05, "1 higher by 77 %; p = 0.05 printed as significant"),
    Tukey("lambda_d_m", "q1_s", 0.05, 0.25, True, 0.0, "5 cm lower by 1.11 s"),
    Tukey("lambda_d_m", "q1_s", 0.05, 0.30, True, 0.0, "5 cm lower by 1.19 s"),
    *(
        Tukey("lambda_d_m", "q3_s", a, b, True, None, "5/10/15 cm vs 25/30 cm")
        for a in (0.05, 0.10, 0.15)
        for b in (0.25, 0.30)
    ),
    Tukey("lambda_d_m", "q4", 0.05, 0.25, True, None),
    Tukey("lambda_d_m", "q4", 0.05, 0.30, True, None),
    Tukey("lambda_d_m", "q4", 0.05, 0.10, False, None),
    Tukey("lambda_d_m", "q4", 0.05, 0.15, False, None),
    *(
        Tukey("alpha_deg", "q1_s", 1.0, b, True, 0.054, "1° longer by 0.68 s; p = 0.054 printed as significant")
        for b in (20.0, 25.0, 30.0, 60.0)
    ),
    # Q2: "(p = 0.003)" follows 10°, "(p = 0.000)" follows the list 15°-60°; read as applying to each.
    Tukey("alpha_deg", "q2", 1.0, 10.0, True, 0.003, "1° fewer"),
    *(Tukey("alpha_deg", "q2", 1.0, b, True, 0.0, "1° fewer") for b in (15.0, 20.0, 25.0, 30.0, 60.0)),
    *(
        Tukey("alpha_deg", "q3_s", 1.0, b, True, 0.0, "1° longer than the rest")
        for b in (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 60.0)
    ),
)

#: Reductions of strategy 3 vs strategy 1, in percent. Q3: the abstract says 27 %, Section 4.2
#: says 23 % (Table 2 gives (4.18 - 3.23) / 4.18 = 22.7 %); both are kept.
Q1_REDUCTION_PCT = 37.0  # abstract and Section 4.2 ("0.92 s, representing a 37% reduction")
Q1_DIFFERENCE_S = 0.92
Q3_REDUCTION_PCT_ABSTRACT = 27.0
Q3_REDUCTION_PCT_SECTION_4_2 = 23.0
Q4_S1_OVER_S3_PCT, Q4_S1_OVER_S2_PCT = 69.0, 77.0
#: Section 4.4: "no significant difference between λd = 5 cm, 10 cm, and 15 cm for all of the objectives".
LAMBDA_D_NO_DIFFERENCE_M = (0.05, 0.10, 0.15)

#: The findings the analysis checks, by key (Sections 4.2, 4.4, 4.5).
FINDINGS: Mapping[str, str] = {
    "s3_lowest_q1": "strategy 3 has the lowest mean Q1 (Table 2)",
    "s3_lowest_q3": "strategy 3 has the lowest mean Q3 (Table 2)",
    "s2_lowest_q2": "strategy 2 has the lowest mean Q2 (Table 2)",
    "s1_most_q4": "strategy 1 has the most robot stops (Q4) (Table 2)",
    "s3_q1_below_s1_tukey": "Q1 of strategy 3 is significantly lower than strategy 1 (Tukey p = 0.004)",
    "lambda_raises_q1": "a larger λd increases Q1 (λd 0.05 vs 0.30 m, Tukey p = 0.000)",
    "small_alpha_q1_q2": "α ≤ 10° increases Q1 and lowers Q2 vs α = 60° (Table 4)",
    "q1_reduction": "strategy 3 reduces Q1 against strategy 1 (the paper: by 37 %, abstract and 4.2)",
    "q3_reduction": "strategy 3 reduces Q3 against strategy 1 (the paper: by 27 % in the abstract, 23 % in 4.2)",
}

"""Tables, ANOVA, Tukey, findings and figures of paper 001's replay on hand-built results tables.

The results are synthetic (seeded), built so that each finding holds, then flipped so that it
fails; the expected statistics are worked out here (pandas, the one-way ANOVA formula), not
read back from the code.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from gazelog.analysis import paper001 as P
from gazelog.analysis import replay_figures as F
from gazelog.analysis import replay_stats as R
from gazelog.errors import InvalidDataError

S1, S2, S3 = P.STRATEGIES
LAMBDAS = (0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
ALPHAS = (1.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 60.0)
PAIRS = (("P1", "P16", "long"), ("P6", "P14", "short"), ("P1", "P13", "medium"))
#: (q1_s, q2, q3_s, q4) means per strategy: strategy 3 clearly fastest, 2 fewest points, 1 most stops.
MEANS = {S1: (2.5, 2.6, 4.2, 1.8), S2: (2.8, 0.5, 4.9, 0.4), S3: (1.2, 2.2, 3.0, 0.6)}


def _row(trial: int, strategy: str, sweep: str, lam: float, alpha: float, *, q: tuple[float, int, float, int]) -> dict:
    start, desired, cond = PAIRS[trial % len(PAIRS)]
    return {
        **{"session": "s01", "participant": f"p{trial % 2}", "trial_id": trial, "condition": cond},
        **{"start": start, "desired": desired, "strategy": strategy, "lambda_d_m": lam},
        **{"alpha_deg": alpha if strategy == S3 else np.nan, "sweep": sweep},
        **dict(zip(R.MEASURES, q, strict=True)),
    }


def make_results(n_trials: int = 12, flip: bool = False) -> pd.DataFrame:
    """Main sweep with :data:`MEANS` (strategies 1 and 3 swapped when ``flip``); λd raises Q1
    (lowers it when ``flip``); α <= 10° raises Q1 and lowers Q2 (the reverse when ``flip``)."""
    rng = np.random.default_rng(0)
    means = {**MEANS, S1: MEANS[S3], S3: MEANS[S1]} if flip else MEANS
    rows = []
    for i in range(n_trials):
        for s, (q1, q2, q3, q4) in means.items():
            q = (q1 + rng.normal(0, 0.2), int(rng.poisson(q2)), q3 + rng.normal(0, 0.2), int(rng.poisson(q4)))
            rows.append(_row(i, s, "main", 0.15, 60.0, q=q))
        for lam in LAMBDAS:
            q1 = 1.0 + (-1 if flip else 1) * 5 * (lam - 0.05) + rng.normal(0, 0.1)
            rows.append(_row(i, S3, "lambda_d", lam, 60.0, q=(q1, int(rng.poisson(2)), q1 + 1.5, int(rng.poisson(1)))))
        for a in ALPHAS:
            small = (a <= 10) != flip
            q1 = 1.5 + (0.7 if small else 0.0) + rng.normal(0, 0.1)
            q2 = 1 if small else 3
            rows.append(_row(i, S3, "alpha", 0.15, a, q=(q1, q2, q1 + 1.6, int(rng.poisson(0.5)))))
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def results() -> pd.DataFrame:
    return make_results()


def _by_key(found: list[R.Finding]) -> dict[str, R.Finding]:
    return {f.key: f for f in found}


def test_table_2_matches_pandas(results: pd.DataFrame) -> None:
    t2 = R.table_2(results).set_index("strategy")
    main = results[results["sweep"] == "main"].groupby("strategy")
    assert list(t2.index) == list(P.STRATEGIES)
    assert list(t2["name"]) == ["1 nearest neighbour", "2 hand threshold", "3 eye gaze"]
    for m in R.MEASURES:
        expected = main[m].agg(["mean", "std", "count"])
        for s in P.STRATEGIES:
            assert t2.loc[s, f"{m}_mean"] == pytest.approx(expected.loc[s, "mean"], rel=1e-12)
            assert t2.loc[s, f"{m}_std"] == pytest.approx(expected.loc[s, "std"], rel=1e-12)
            assert t2.loc[s, f"{m}_n"] == expected.loc[s, "count"] == 12
            assert t2.loc[s, f"paper_{m}_mean"] == P.TABLE_2[s][m].mean
            assert t2.loc[s, f"paper_{m}_std"] == P.TABLE_2[s][m].sd
    assert (t2["n"] == 12).all()


def test_table_1_first_trial_and_paper_beside(results: pd.DataFrame) -> None:
    t1 = R.table_1(results).set_index("strategy")
    first = results[(results["sweep"] == "main") & (results["trial_id"] == 0)].set_index("strategy")
    for s in P.STRATEGIES:
        for m in R.MEASURES:
            assert t1.loc[s, m] == pytest.approx(float(first.loc[s, m]))
            assert t1.loc[s, f"paper_{m}"] == P.TABLE_1[s][m]
    assert (t1["trial_id"] == 0).all()
    t1p = R.table_1(results, participant="p1")  # trial 3 is p1's first P1 -> P16
    assert (t1p["trial_id"] == 3).all()
    other = R.table_1(results, "P6", "P14")
    assert other["paper_q1_s"].isna().all()
    with pytest.raises(InvalidDataError):
        R.table_1(results, "P2", "P9")


def test_tables_3_and_4_per_parameter(results: pd.DataFrame) -> None:
    t3, t4 = R.table_3(results), R.table_4(results)
    assert list(t3["lambda_d_m"]) == pytest.approx(list(LAMBDAS))
    assert list(t4["alpha_deg"]) == list(ALPHAS)
    sweep = results[results["sweep"] == "lambda_d"]
    expected = sweep.groupby("lambda_d_m")["q1_s"].agg(["mean", "std"])
    assert t3["q1_s_mean"].to_numpy() == pytest.approx(expected["mean"].to_numpy())
    assert t3["q1_s_std"].to_numpy() == pytest.approx(expected["std"].to_numpy())
    assert t3["paper_q3_s_mean"].iloc[0] == 2.74
    assert t4["paper_q2_mean"].iloc[0] == 0.65
    assert (t4["n"] == 12).all()


def _tiny() -> pd.DataFrame:
    groups = {S1: [1.0, 2.0, 3.0], S2: [2.0, 3.0, 4.0], S3: [5.0, 6.0, 9.0]}
    rows = [_row(i, s, "main", 0.15, 60.0, q=(v, 0, v, 0)) for s, g in groups.items() for i, v in enumerate(g)]
    return pd.DataFrame(rows)


def test_anova_against_the_formula() -> None:
    groups = [np.array([1.0, 2.0, 3.0]), np.array([2.0, 3.0, 4.0]), np.array([5.0, 6.0, 9.0])]
    grand = np.concatenate(groups).mean()
    ss_between = sum(len(g) * (g.mean() - grand) ** 2 for g in groups)
    ss_within = sum(((g - g.mean()) ** 2).sum() for g in groups)
    df_b, df_w = 3 - 1, 9 - 3
    f_hand = (ss_between / df_b) / (ss_within / df_w)
    a = R.anova(_tiny(), "strategy", "q1_s")
    assert (a.df_between, a.df_within, a.dropped) == (2, 6, 0)
    assert pytest.approx(f_hand, rel=1e-12) == a.F
    assert a.p == pytest.approx(sps.f.sf(f_hand, df_b, df_w), rel=1e-9)
    assert dict(a.n_per_group) == {S1: 3, S2: 3, S3: 3}
    assert all(p is not None and 0 < p <= 1 for p in a.shapiro_p.values())
    # Tukey: 3 vs 1 differs by 4.67 (q = 5.6 > q_crit 4.34), 1 vs 2 by 1 only.
    t31, t12 = a.pair(S3, S1), a.pair(S1, S2)
    assert t31 is not None
    assert t12 is not None
    assert t31.mean_diff == pytest.approx(14 / 3)
    assert t31.significant
    assert t12.mean_diff == pytest.approx(-1.0)
    assert not t12.significant


def test_anova_drops_nan_rows_and_counts_them(results: pd.DataFrame) -> None:
    r = results.copy()
    hit = r.index[(r["sweep"] == "main") & (r["strategy"] == S2)][:3]
    r.loc[hit, "q1_s"] = np.nan
    a = R.anova(r, "strategy", "q1_s")
    assert a.dropped == 3
    assert a.n_per_group[S2] == 9
    kept = r[(r["sweep"] == "main") & r["q1_s"].notna()]
    expected = sps.f_oneway(*(kept[kept["strategy"] == s]["q1_s"] for s in P.STRATEGIES))
    assert pytest.approx(expected.statistic) == a.F
    assert (a.df_between, a.df_within) == (2, 36 - 3 - 3)
    assert R.table_2(r).set_index("strategy").loc[S2, "q1_s_n"] == 9


def test_shapiro_none_under_three() -> None:
    small = _tiny().drop(index=[0])  # strategy 1 keeps 2 values
    a = R.anova(small, "strategy", "q1_s")
    assert a.shapiro_p[S1] is None
    assert a.shapiro_p[S3] is not None


def test_tukey_finds_the_constructed_pairs(results: pd.DataFrame) -> None:
    a = R.anova(results, "strategy", "q1_s")
    pair = a.pair(S3, S1)
    assert pair is not None
    assert pair.significant
    assert pair.mean_diff < 0
    assert a.p < 1e-6
    lam = R.anova(results, "lambda_d_m", "q1_s")
    assert lam.df_between == 5
    assert lam.df_within == 6 * 12 - 6
    tt = R.tukey_table(results, factors=["strategy"], measures=["q1_s"])
    row = tt[(tt["a"] == S1) & (tt["b"] == S3)].iloc[0]
    assert bool(row["significant"])
    assert bool(row["paper_significant"])
    assert row["paper_p"] == 0.004


def test_anova_table_has_the_paper_beside(results: pd.DataFrame) -> None:
    at = R.anova_table(results).set_index(["factor", "measure"])
    assert len(at) == 12
    assert at.loc[("strategy", "q1_s"), "paper_F"] == 10.66
    assert at.loc[("lambda_d_m", "q2"), "paper_p"] == 0.916
    assert math.isnan(at.loc[("alpha_deg", "q4"), "paper_F"])
    assert at.loc[("alpha_deg", "q1_s"), "df_between"] == 7


def test_findings_hold_as_constructed(results: pd.DataFrame) -> None:
    found = _by_key(R.findings(results))
    assert set(found) == set(P.FINDINGS)
    assert all(f.holds is True for f in found.values()), [f for f in found.values() if f.holds is not True]
    red = R.reductions(results).set_index("measure")
    means = results[results["sweep"] == "main"].groupby("strategy")["q1_s"].mean()
    assert red.loc["q1_s", "reduction_pct"] == pytest.approx(100 * (means[S1] - means[S3]) / means[S1])
    assert red.loc["q3_s", "paper_pct"] == 27.0
    assert red.loc["q3_s", "paper_pct_4_2"] == 23.0


def test_findings_fail_when_flipped() -> None:
    found = _by_key(R.findings(make_results(flip=True)))
    for key in ("s3_lowest_q1", "s3_lowest_q3", "s1_most_q4", "s3_q1_below_s1_tukey", "lambda_raises_q1"):
        assert found[key].holds is False, key
    assert found["small_alpha_q1_q2"].holds is False
    assert found["q1_reduction"].holds is False
    assert found["q3_reduction"].holds is False
    assert found["s2_lowest_q2"].holds is True  # strategy 2 is not flipped


def test_findings_none_when_a_group_is_empty(results: pd.DataFrame) -> None:
    r = results[(results["strategy"] != S2) & (results["sweep"] != "alpha")]
    found = _by_key(R.findings(r))
    assert found["s3_lowest_q1"].holds is None
    assert found["s2_lowest_q2"].holds is None
    assert found["small_alpha_q1_q2"].holds is None
    assert found["s3_q1_below_s1_tukey"].holds is True  # strategies 1 and 3 are there


def test_errors_are_invalid_data(results: pd.DataFrame) -> None:
    with pytest.raises(InvalidDataError, match="q3_s"):
        R.table_2(results.drop(columns=["q3_s"]))
    with pytest.raises(InvalidDataError, match="empty"):
        R.anova(results.iloc[:0], "strategy", "q1_s")
    with pytest.raises(InvalidDataError):
        R.anova(results, "speed", "q1_s")  # type: ignore[arg-type]


def test_paper001_values() -> None:
    assert set(P.TABLE_2) == set(P.STRATEGIES)
    assert all(set(v) == set(P.MEASURES) for v in P.TABLE_2.values())
    assert all(isinstance(x.mean, float) and isinstance(x.sd, float) for v in P.TABLE_2.values() for x in v.values())
    assert P.TABLE_2[S3]["q1_s"] == P.MeanSd(1.54, 0.99)
    assert P.TABLE_1[S2] == {"q1_s": 5.34, "q2": 0.0, "q3_s": 7.87, "q4": 0.0}
    assert list(P.TABLE_3) == list(LAMBDAS)
    assert list(P.TABLE_4) == list(ALPHAS)
    assert len(P.ANOVA) == 12
    assert {(a.df_between, a.df_within) for a in P.ANOVA} == {(2, 111), (5, 198), (7, 288)}
    assert (P.Q1_REDUCTION_PCT, P.Q3_REDUCTION_PCT_ABSTRACT, P.Q3_REDUCTION_PCT_SECTION_4_2) == (37.0, 27.0, 23.0)
    assert set(P.STRATEGY_NAMES.values()) == {"1 nearest neighbour", "2 hand threshold", "3 eye gaze"}


def _written(paths: tuple[Path, Path]) -> None:
    png, svg = paths
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert svg.read_text(encoding="utf-8").startswith("<?xml")


def test_summary_figures_written(results: pd.DataFrame, tmp_path: Path) -> None:
    _written(F.fig_strategies(results, tmp_path))
    _written(F.fig_lambda(results, tmp_path))
    _written(F.fig_alpha(results, tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"{n}.{e}" for n in ("fig13_strategies", "fig14_lambda_d", "fig15_alpha") for e in ("png", "svg")
    )


def test_timeline_figure(tmp_path: Path) -> None:
    t = np.linspace(0.0, 6.0, 61)
    ids = ["P1", "P8", "P13", "P16"]
    centres = np.array([0.0, 0.3, 0.5, 0.7])
    x = np.clip((t - 0.6) / 4.5, 0, 1) * 0.7  # the hand leaves P1 at 0.6 s and reaches P16 at 5.1 s
    dist = np.abs(x[:, None] - centres[None, :])
    detections = {
        S1: [(0.0, "P1"), (2.0, "P8"), (3.2, "P13"), (4.86, "P16")],
        S3: [(0.0, "P1"), (1.5, "P13"), (4.12, "P16")],
    }
    segments = {
        S1: [(2.0, 3.0, "P1", "P8"), (3.0, 4.0, "P8", "P13"), (4.86, 6.08, "P13", "P16")],
        S3: [(1.5, 3.0, None, "P13"), (4.12, 5.35, "P13", "P16")],
    }
    _written(F.fig_timeline(t, dist, ids, detections, segments, "P1", "P16", tmp_path))
    assert (tmp_path / "fig10_timeline.png").exists()
    with pytest.raises(InvalidDataError):
        F.fig_timeline(t, dist[:, :3], ids, detections, segments, "P1", "P16", tmp_path)

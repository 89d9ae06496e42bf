"""Tables 1-4, the one-way ANOVAs, the Tukey HSD tests and the findings of paper 001 on the replay.

The input is the replay's results table, one row per trial x strategy x parameter setting (see
:data:`COLUMNS`). The "main" sweep compares the strategies (λd = 0.15 m, α = 60°); the "lambda_d"
and "alpha" sweeps run strategy 3 over its parameter. A NaN measure (the strategy never ended on
the desired point, the robot never reached it) is left out of the means and the tests and counted.
Every table carries the paper's value beside ours (:mod:`gazelog.analysis.paper001`).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy import stats

from gazelog.analysis import paper001 as P
from gazelog.analysis.finding import Finding
from gazelog.errors import InvalidDataError

Factor = Literal["strategy", "lambda_d_m", "alpha_deg"]
Measure = Literal["q1_s", "q2", "q3_s", "q4"]
Level = str | float
FACTORS: tuple[Factor, ...] = ("strategy", "lambda_d_m", "alpha_deg")
MEASURES: tuple[Measure, ...] = ("q1_s", "q2", "q3_s", "q4")
SWEEP_OF: Mapping[str, str] = {"strategy": "main", "lambda_d_m": "lambda_d", "alpha_deg": "alpha"}
GAZE = "gaze_cone"
COLUMNS: tuple[str, ...] = (
    *("session", "participant", "trial_id", "condition", "start", "desired", "strategy"),
    *("lambda_d_m", "alpha_deg", "sweep", *MEASURES),
)
#: Significance level of the tests (the paper's p < 0.05).
ALPHA = 0.05
_PAPER: Mapping[str, Mapping[Any, Mapping[str, P.MeanSd]]] = {
    "strategy": P.TABLE_2,
    "lambda_d_m": P.TABLE_3,
    "alpha_deg": P.TABLE_4,
}


class TukeyPair(NamedTuple):
    """Tukey HSD of level ``a`` against ``b``; ``mean_diff`` = mean(a) - mean(b)."""

    a: Level
    b: Level
    mean_diff: float
    p: float
    significant: bool


@dataclass(frozen=True)
class AnovaResult:
    """One-way ANOVA of ``measure`` over the levels of ``factor`` (``F``, ``p`` NaN if not computable)."""

    measure: str
    factor: str
    sweep: str
    F: float
    df_between: int
    df_within: int
    p: float
    n_per_group: Mapping[Level, int]
    shapiro_p: Mapping[Level, float | None]
    tukey: list[TukeyPair]
    dropped: int

    def pair(self, a: Level, b: Level) -> TukeyPair | None:
        """The Tukey pair ``a`` vs ``b`` (either order stored; ``mean_diff`` is mean(a) - mean(b))."""
        for t in self.tukey:
            if (_key(t.a), _key(t.b)) == (_key(a), _key(b)):
                return t
            if (_key(t.a), _key(t.b)) == (_key(b), _key(a)):
                return TukeyPair(a, b, -t.mean_diff, t.p, t.significant)
        return None


def _key(level: Level) -> str:
    """A level as text, for matching (``0.30000000000000004`` and ``0.3`` are both ``"0.3"``)."""
    return level if isinstance(level, str) else f"{level:g}"


def _num(x: float | None) -> float:
    return np.nan if x is None else x


def _paper_tukey(factor: str, measure: str, a: Level, b: Level) -> P.Tukey | None:
    pair = {_key(a), _key(b)}
    return next(
        (x for x in P.TUKEY if (x.factor, x.measure) == (factor, measure) and {_key(x.a), _key(x.b)} == pair), None
    )


def _checked(results: pd.DataFrame, where: str) -> pd.DataFrame:
    missing = [c for c in COLUMNS if c not in results.columns]
    if missing:
        raise InvalidDataError(where, found=f"no column(s) {missing}", expected=f"the columns {list(COLUMNS)}")
    if results.empty:
        raise InvalidDataError(where, found="an empty results table", expected="at least one result row")
    return results


def _selection(results: pd.DataFrame, factor: str, sweep: str | None = None) -> pd.DataFrame:
    """The rows of ``factor``'s sweep; strategy 3 only when the factor is one of its parameters."""
    if factor not in SWEEP_OF:
        raise InvalidDataError("factor", found=repr(factor), expected=f"one of {list(SWEEP_OF)}")
    rows = results[results["sweep"] == (sweep or SWEEP_OF[factor])]
    return rows if factor == "strategy" else rows[rows["strategy"] == GAZE]


def _keys(rows: pd.DataFrame, factor: str) -> pd.Series:
    if factor == "strategy":
        return rows["strategy"].astype(str)
    return pd.to_numeric(rows[factor], errors="coerce").astype(float).round(6)


def _levels(keys: Iterable[object], factor: str) -> list[Level]:
    """Distinct levels in order: the paper's strategy order first, parameters ascending."""
    if factor == "strategy":
        found = {str(k) for k in keys}
        return [*(s for s in P.STRATEGIES if s in found), *sorted(found - set(P.STRATEGIES))]
    return sorted({float(k) for k in keys if isinstance(k, int | float) and np.isfinite(k)})


def _values(rows: pd.DataFrame, measure: str) -> npt.NDArray[np.float64]:
    if measure not in MEASURES:
        raise InvalidDataError("measure", found=repr(measure), expected=f"one of {list(MEASURES)}")
    return pd.to_numeric(rows[measure], errors="coerce").to_numpy(np.float64, na_value=np.nan)


def _summary(rows: pd.DataFrame, factor: str) -> pd.DataFrame:
    paper = {_key(k): v for k, v in _PAPER[factor].items()}
    keys = _keys(rows, factor)
    out: list[dict[str, object]] = []
    for level in _levels([*keys, *_PAPER[factor]], factor):
        mask = (keys == level).to_numpy(bool)
        rec: dict[str, object] = {factor: level}
        if factor == "strategy":
            rec["name"] = P.STRATEGY_NAMES.get(str(level), str(level))
        rec["n"] = int(mask.sum())
        ref = paper.get(_key(level))
        for m in MEASURES:
            v = _values(rows, m)[mask]
            v = v[np.isfinite(v)]
            rec[f"{m}_n"] = len(v)
            rec[f"{m}_mean"] = float(v.mean()) if len(v) else np.nan
            rec[f"{m}_std"] = float(v.std(ddof=1)) if len(v) > 1 else np.nan
            rec[f"paper_{m}_mean"] = ref[m].mean if ref else np.nan
            rec[f"paper_{m}_std"] = ref[m].sd if ref else np.nan
        out.append(rec)
    return pd.DataFrame(out)


def table_1(
    results: pd.DataFrame, start: str = "P1", desired: str = "P16", participant: object | None = None
) -> pd.DataFrame:
    """Q1-Q4 per strategy of the first main-sweep trial from ``start`` to ``desired``, paper beside."""
    r = _checked(results, "table_1")
    rows = r[(r["sweep"] == "main") & (r["start"] == start) & (r["desired"] == desired)]
    if participant is not None:
        rows = rows[rows["participant"] == participant]
    if rows.empty:
        who = "" if participant is None else f" of participant {participant!r}"
        raise InvalidDataError("table_1", found=f"no main-sweep trial {start} -> {desired}{who}", expected="one")
    ids = ["session", "participant", "trial_id"]
    first = rows.sort_values(ids, kind="stable").iloc[0]
    trial = rows[(rows[ids] == first[ids]).all(axis=1)]
    paper = P.TABLE_1 if (start, desired) == (P.TABLE_1_START, P.TABLE_1_DESIRED) else {}
    out: list[dict[str, object]] = []
    for s in _levels([*trial["strategy"], *P.STRATEGIES], "strategy"):
        got = trial[trial["strategy"] == s]
        rec: dict[str, object] = {"strategy": s, "name": P.STRATEGY_NAMES.get(str(s), str(s))}
        rec.update({k: first[k] for k in ids})
        for m in MEASURES:
            rec[m] = float(_values(got, m)[0]) if len(got) else np.nan
            rec[f"paper_{m}"] = paper[str(s)][m] if str(s) in paper else np.nan
        out.append(rec)
    return pd.DataFrame(out)


def table_2(results: pd.DataFrame) -> pd.DataFrame:
    """Per strategy (main sweep): n, and mean, std (ddof=1) and n of each measure, paper beside."""
    return _summary(_selection(_checked(results, "table_2"), "strategy"), "strategy")


def table_3(results: pd.DataFrame) -> pd.DataFrame:
    """Strategy 3 per λd (the "lambda_d" sweep), as :func:`table_2`, paper's Table 3 beside."""
    return _summary(_selection(_checked(results, "table_3"), "lambda_d_m"), "lambda_d_m")


def table_4(results: pd.DataFrame) -> pd.DataFrame:
    """Strategy 3 per α (the "alpha" sweep), as :func:`table_2`, paper's Table 4 beside."""
    return _summary(_selection(_checked(results, "table_4"), "alpha_deg"), "alpha_deg")


def anova(results: pd.DataFrame, factor: Factor, measure: Measure, sweep: str | None = None) -> AnovaResult:
    """One-way ANOVA (``scipy.stats.f_oneway``), Shapiro-Wilk per group and Tukey HSD pairs.

    ``sweep`` defaults to the factor's own ("main", "lambda_d", "alpha"). Rows with a NaN measure
    are dropped and counted; Tukey runs on the groups of two or more values.
    """
    rows = _selection(_checked(results, "anova"), factor, sweep)
    values = _values(rows, measure)
    ok = np.isfinite(values)
    keys = _keys(rows, factor)[ok]
    values = values[ok]
    groups = {lv: values[(keys == lv).to_numpy(bool)] for lv in _levels(keys, factor)}
    n_total = sum(len(g) for g in groups.values())
    df_b, df_w = len(groups) - 1, n_total - len(groups)
    f_value = p_value = float("nan")
    tukey: list[TukeyPair] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if df_b >= 1 and df_w >= 1:
            res = stats.f_oneway(*groups.values())
            f_value, p_value = float(res.statistic), float(res.pvalue)
        shapiro = {lv: float(stats.shapiro(g).pvalue) if len(g) >= 3 else None for lv, g in groups.items()}
        big = [(lv, g) for lv, g in groups.items() if len(g) >= 2]
        if len(big) >= 2:
            hsd = stats.tukey_hsd(*(g for _, g in big))
            for i in range(len(big)):
                for j in range(i + 1, len(big)):
                    p = float(hsd.pvalue[i, j])
                    diff = float(big[i][1].mean() - big[j][1].mean())
                    tukey.append(TukeyPair(big[i][0], big[j][0], diff, p, bool(p < ALPHA)))
    n = {lv: len(g) for lv, g in groups.items()}
    sw, dropped = sweep or SWEEP_OF[factor], int((~ok).sum())
    return AnovaResult(measure, factor, sw, f_value, df_b, df_w, p_value, n, shapiro, tukey, dropped)


def anova_table(results: pd.DataFrame) -> pd.DataFrame:
    """All measures x the three factors, each in its own sweep; the paper's F, dfs and p beside."""
    out: list[dict[str, object]] = []
    for factor in FACTORS:
        for m in MEASURES:
            a = anova(results, factor, m)
            ref = next((x for x in P.ANOVA if x.factor == factor and x.measure == m), None)
            rec: dict[str, object] = {"factor": factor, "measure": m, "sweep": a.sweep, "F": a.F}
            rec |= {"df_between": a.df_between, "df_within": a.df_within, "p": a.p, "significant": bool(a.p < ALPHA)}
            rec |= {"dropped": a.dropped, "n": sum(a.n_per_group.values()), "paper_F": _num(ref.F if ref else None)}
            rec |= {"paper_df_between": ref and ref.df_between, "paper_df_within": ref and ref.df_within}
            out.append(rec | {"paper_p": _num(ref.p if ref else None), "paper_note": ref.note if ref else ""})
    return pd.DataFrame(out)


def tukey_table(
    results: pd.DataFrame, factors: Sequence[Factor] = FACTORS, measures: Sequence[Measure] = MEASURES
) -> pd.DataFrame:
    """Every Tukey pair of each factor x measure; the paper's verdict beside where it quotes the pair."""
    out: list[dict[str, object]] = []
    for factor in factors:
        for m in measures:
            for t in anova(results, factor, m).tukey:
                ref = _paper_tukey(factor, m, t.a, t.b)
                rec: dict[str, object] = {"factor": factor, "measure": m, **t._asdict()}
                rec |= {"paper_significant": ref.significant if ref else None, "paper_p": _num(ref.p if ref else None)}
                out.append(rec | {"paper_note": ref.note if ref else ""})
    cols = ["factor", "measure", *TukeyPair._fields, "paper_significant", "paper_p", "paper_note"]
    return pd.DataFrame(out, columns=cols)


def _means(results: pd.DataFrame, factor: str, measure: str) -> dict[Level, float]:
    """Mean of ``measure`` per level of ``factor`` (NaN left out); levels without a value absent."""
    t = _summary(_selection(results, factor), factor)
    return {lv: float(v) for lv, v in zip(t[factor], t[f"{measure}_mean"], strict=True) if np.isfinite(v)}


def reductions(results: pd.DataFrame) -> pd.DataFrame:
    """Reduction (%) of strategy 3's mean Q1 and Q3 against strategy 1's, the paper's beside."""
    r = _checked(results, "reductions")
    paper = {
        "q1_s": (P.Q1_REDUCTION_PCT, P.Q1_REDUCTION_PCT),
        "q3_s": (P.Q3_REDUCTION_PCT_ABSTRACT, P.Q3_REDUCTION_PCT_SECTION_4_2),
    }
    out: list[dict[str, object]] = []
    for m, (abstract, section) in paper.items():
        means = _means(r, "strategy", m)
        s1, s3 = means.get(P.STRATEGIES[0], np.nan), means.get(GAZE, np.nan)
        pct = 100 * (s1 - s3) / s1 if np.isfinite(s1) and s1 != 0 else np.nan
        out.append(
            {"measure": m, "s1_mean": s1, "s3_mean": s3, "reduction_pct": pct}
            | {"paper_pct": abstract, "paper_pct_4_2": section}
        )
    return pd.DataFrame(out)


def _fmt(means: Mapping[Level, float]) -> str:
    return ", ".join(f"{P.STRATEGY_NAMES.get(str(k), k)}: {v:.3g}" for k, v in means.items())


def _extreme(means: Mapping[Level, float], who: str, highest: bool) -> bool | None:
    if any(s not in means for s in P.STRATEGIES):
        return None
    others = [means[s] for s in P.STRATEGIES if s != who]
    return bool(means[who] > max(others)) if highest else bool(means[who] < min(others))


def findings(results: pd.DataFrame) -> list[Finding]:
    """The paper's findings decided on our numbers; ``holds`` None when a group has no value."""
    r = _checked(results, "findings")
    out: list[Finding] = []
    s1, s2, _ = P.STRATEGIES
    for key, who, m, highest in (
        ("s3_lowest_q1", GAZE, "q1_s", False),
        ("s3_lowest_q3", GAZE, "q3_s", False),
        ("s2_lowest_q2", s2, "q2", False),
        ("s1_most_q4", s1, "q4", True),
    ):
        means = _means(r, "strategy", m)
        out.append(Finding(key, P.FINDINGS[key], _extreme(means, who, highest), f"mean {m}: {_fmt(means)}"))
    tests: tuple[tuple[str, Factor, Level, Level, int], ...] = (
        ("s3_q1_below_s1_tukey", "strategy", GAZE, s1, -1),
        ("lambda_raises_q1", "lambda_d_m", 0.30, 0.05, 1),
    )
    for key, factor, a, b, sign in tests:
        t = anova(r, factor, "q1_s").pair(a, b)
        holds = None if t is None else bool(t.significant and sign * t.mean_diff > 0)
        detail = f"{_key(a)} - {_key(b)} = {t.mean_diff:.3g} s, Tukey p = {t.p:.3g}" if t else "too few values"
        out.append(Finding(key, P.FINDINGS[key], holds, detail))
    q1, q2 = _means(r, "alpha_deg", "q1_s"), _means(r, "alpha_deg", "q2")
    small = [a for a in q1 if isinstance(a, float) and a <= 10.0 and a in q2]
    ref = 60.0
    holds_a = (
        None if not small or ref not in q1 or ref not in q2 else all(q1[a] > q1[ref] and q2[a] < q2[ref] for a in small)
    )
    detail_a = "; ".join(f"α {a:g}°: Q1 {q1[a]:.3g}, Q2 {q2[a]:.3g}" for a in [*small, ref] if a in q1 and a in q2)
    out.append(Finding("small_alpha_q1_q2", P.FINDINGS["small_alpha_q1_q2"], holds_a, detail_a or "no α groups"))
    for _, row in reductions(r).iterrows():
        key, pct = f"{str(row['measure'])[:2]}_reduction", float(row["reduction_pct"])
        detail_r = f"ours {pct:.1f} %; paper {row['paper_pct']:g} % (abstract), {row['paper_pct_4_2']:g} % (4.2)"
        out.append(Finding(key, P.FINDINGS[key], bool(pct > 0) if np.isfinite(pct) else None, detail_r))
    return out

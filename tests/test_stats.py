"""Tests of gazelog.analysis.stats against values worked out here by hand, independently of scipy."""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest

from gazelog.analysis import stats
from gazelog.errors import InvalidDataError

# --- Wilcoxon signed-rank -------------------------------------------------------------------------

# Differences d = a - b, their |d| ranks (|d| sorted: 0.5, 1.5, 2.0, 2.5, 3.0, 4.5, 6.0 → ranks 1..7):
#   d:     1.5  -0.5  2.0  3.0  -4.5  6.0  2.5
#   rank:  2     1    3    5     6    7    4
# W+ = 2 + 3 + 5 + 7 + 4 = 21, W- = 1 + 6 = 7, T = min = 7, r = (21 - 7) / 28 = 0.5.
# Subsets of {1..7} with rank sum <= 7: 1+1+1+2+2+3+4+5 = 19, so p = 2 * 19 / 128 = 0.296875.
D_EXACT = [1.5, -0.5, 2.0, 3.0, -4.5, 6.0, 2.5]
RANKS_EXACT = [2, 1, 3, 5, 6, 7, 4]


def _exact_two_sided_p(ranks: list[float], w_plus: float) -> float:
    """Share of the 2^n sign assignments whose W+ is at least as far from its mean as observed."""
    mean = sum(ranks) / 2
    extreme = 0
    for signs in itertools.product((1, -1), repeat=len(ranks)):
        w = sum(r for r, s in zip(ranks, signs, strict=True) if s > 0)
        if abs(w - mean) >= abs(w_plus - mean):
            extreme += 1
    return extreme / 2 ** len(ranks)


def test_wilcoxon_exact_hand_worked() -> None:
    b = np.array([10.0, 12.0, 9.0, 11.0, 14.0, 8.0, 13.0])
    a = b + np.array(D_EXACT)
    res = stats.wilcoxon_signed_rank(a, b)

    w_plus = sum(r for r, d in zip(RANKS_EXACT, D_EXACT, strict=True) if d > 0)
    w_minus = sum(r for r, d in zip(RANKS_EXACT, D_EXACT, strict=True) if d < 0)
    assert (w_plus, w_minus) == (21, 7)
    p = _exact_two_sided_p([float(r) for r in RANKS_EXACT], w_plus)
    assert p == pytest.approx(38 / 128, rel=1e-12)

    assert res.test == "wilcoxon"
    assert res.method == "exact"
    assert res.n == 7
    assert res.statistic == 7.0
    assert res.p_value == pytest.approx(p, rel=1e-12)
    assert res.effect_name == "r_rank_biserial"
    assert res.effect_size == pytest.approx((w_plus - w_minus) / (w_plus + w_minus), rel=1e-12)
    assert res.effect_size == pytest.approx(0.5, rel=1e-12)
    assert res.z is None


# One zero and tie groups among the remaining nine |d|:
#   d:     1    -1    2    2    2    3.5  -4    5    5      (the 0 is dropped)
#   rank:  1.5  1.5   4    4    4    6     7    8.5  8.5
# W+ = 1.5 + 12 + 6 + 17 = 36.5, W- = 1.5 + 7 = 8.5; tie groups of sizes 2, 3, 2.
D_TIES = [0.0, 1.0, -1.0, 2.0, 2.0, 2.0, 3.5, -4.0, 5.0, 5.0]
SIGNED_RANKS_TIES = [1.5, -1.5, 4.0, 4.0, 4.0, 6.0, -7.0, 8.5, 8.5]
TIE_SIZES = [2, 3, 2]


def test_wilcoxon_ties_and_zero_use_normal_approximation() -> None:
    b = np.arange(10.0, 20.0)
    a = b + np.array(D_TIES)
    res = stats.wilcoxon_signed_rank(a, b)

    n = 9
    w_plus = sum(r for r in SIGNED_RANKS_TIES if r > 0)
    w_minus = -sum(r for r in SIGNED_RANKS_TIES if r < 0)
    assert (w_plus, w_minus) == (36.5, 8.5)
    mean = n * (n + 1) / 4
    var = n * (n + 1) * (2 * n + 1) / 24 - sum(t**3 - t for t in TIE_SIZES) / 48
    assert var == 70.5
    z = (w_plus - mean) / math.sqrt(var)
    p = math.erfc(abs(z) / math.sqrt(2))  # two-sided, no continuity correction

    assert res.n == n
    assert res.method.startswith("normal approximation with tie correction")
    assert "1 zero difference dropped" in res.method
    assert res.statistic == 8.5
    assert res.p_value == pytest.approx(p, rel=1e-12)
    assert res.z == pytest.approx(z, rel=1e-12)
    assert res.effect_size == pytest.approx((36.5 - 8.5) / 45, rel=1e-12)


def test_wilcoxon_effect_sign_follows_a_minus_b() -> None:
    b = np.arange(10.0, 20.0)
    a = b + np.array(D_TIES)
    forward = stats.wilcoxon_signed_rank(a, b)
    backward = stats.wilcoxon_signed_rank(b, a)
    assert forward.effect_size is not None
    assert forward.effect_size > 0
    assert backward.effect_size == pytest.approx(-forward.effect_size, rel=1e-12)
    assert forward.z is not None
    assert forward.z > 0
    assert backward.z == pytest.approx(-forward.z, rel=1e-12)
    assert backward.p_value == pytest.approx(forward.p_value, rel=1e-12)
    assert backward.statistic == forward.statistic


def test_wilcoxon_exact_only_up_to_50_pairs() -> None:
    # Distinct |d| with alternating signs: no ties, no zeros, so only n decides.
    d50 = np.arange(1.0, 51.0) * np.tile([1.0, -1.0], 25)
    assert stats.wilcoxon_signed_rank(d50, np.zeros(50)).method == "exact"
    d51 = np.arange(1.0, 52.0) * np.append(np.tile([1.0, -1.0], 25), 1.0)
    res = stats.wilcoxon_signed_rank(d51, np.zeros(51))
    assert res.method == "normal approximation with tie correction"
    n = 51
    w_plus = float(sum(range(1, 52, 2)))  # the odd ranks are the positive ones
    z = (w_plus - n * (n + 1) / 4) / math.sqrt(n * (n + 1) * (2 * n + 1) / 24)
    assert res.p_value == pytest.approx(math.erfc(abs(z) / math.sqrt(2)), rel=1e-12)


# --- Friedman -------------------------------------------------------------------------------------


def test_friedman_hand_worked() -> None:
    table = [
        [0.20, 0.50, 0.30],  # ranks 1 3 2
        [0.10, 0.60, 0.40],  # ranks 1 3 2
        [0.30, 0.40, 0.20],  # ranks 2 3 1
        [0.15, 0.70, 0.25],  # ranks 1 3 2
    ]
    # Rank sums R = (5, 12, 7); sum of R^2 = 25 + 144 + 49 = 218.
    n, k = 4, 3
    rank_sums = [5, 12, 7]
    chi2 = 12 / (n * k * (k + 1)) * sum(r * r for r in rank_sums) - 3 * n * (k + 1)
    assert chi2 == pytest.approx(6.5, rel=1e-12)
    p = math.exp(-chi2 / 2)  # chi-square survival function with 2 degrees of freedom

    res = stats.friedman(table)
    assert res.test == "friedman"
    assert res.n == n
    assert res.statistic == pytest.approx(chi2, rel=1e-12)
    assert res.p_value == pytest.approx(p, rel=1e-12)
    assert res.effect_name == "kendall_w"
    assert res.effect_size == pytest.approx(chi2 / (n * (k - 1)), rel=1e-12)
    assert res.effect_size == pytest.approx(0.8125, rel=1e-12)
    assert res.method == "chi-square approximation with tie correction"


def test_friedman_ties_within_blocks() -> None:
    table = [
        [1.0, 2.0, 3.0],  # ranks 1   2   3
        [2.0, 2.0, 5.0],  # ranks 1.5 1.5 3   (one tie of size 2)
        [4.0, 1.0, 3.0],  # ranks 3   1   2
        [1.0, 3.0, 2.0],  # ranks 1   3   2
        [2.0, 3.0, 3.0],  # ranks 1   2.5 2.5 (one tie of size 2)
    ]
    # Rank sums R = (7.5, 10, 12.5); sum of R^2 = 312.5; ties: sum(t^3 - t) = 6 + 6 = 12.
    n, k = 5, 3
    sum_r2 = 7.5**2 + 10**2 + 12.5**2
    ties = (2**3 - 2) + (2**3 - 2)
    # Tie-corrected Friedman statistic in its textbook form (Conover, Practical Nonparametric Statistics).
    chi2 = (12 * sum_r2 - 3 * n**2 * k * (k + 1) ** 2) / (n * k * (k + 1) - ties / (k - 1))
    assert chi2 == pytest.approx(150 / 54, rel=1e-12)

    res = stats.friedman(np.array(table))
    assert res.statistic == pytest.approx(chi2, rel=1e-12)
    assert res.p_value == pytest.approx(math.exp(-chi2 / 2), rel=1e-12)
    assert res.effect_size == pytest.approx(chi2 / (n * (k - 1)), rel=1e-12)


# --- Kruskal-Wallis -------------------------------------------------------------------------------


def test_kruskal_wallis_hand_worked() -> None:
    g1 = [2.9, 3.0, 2.5, 2.6, 3.2]  # ranks 8 9 4 5 10  → R1 = 36
    g2 = [3.8, 2.7, 4.0, 2.4]  # ranks 13 6 14 3   → R2 = 36
    g3 = [2.8, 3.4, 3.7, 2.2, 2.0]  # ranks 7 11 12 2 1 → R3 = 33
    n = 14
    h = 12 / (n * (n + 1)) * (36**2 / 5 + 36**2 / 4 + 33**2 / 5) - 3 * (n + 1)
    assert h == pytest.approx(12 * 801 / 210 - 45, rel=1e-12)

    res = stats.kruskal_wallis(g1, g2, g3)
    assert res.test == "kruskal_wallis"
    assert res.n == n
    assert res.statistic == pytest.approx(h, rel=1e-12)
    assert res.p_value == pytest.approx(math.exp(-h / 2), rel=1e-12)
    assert res.effect_name == "epsilon_squared"
    assert res.effect_size == pytest.approx(h / ((n**2 - 1) / (n + 1)), rel=1e-12)


# --- Shapiro-Wilk ---------------------------------------------------------------------------------


def test_shapiro_wilk_published_example() -> None:
    # Shapiro & Wilk (1965), Biometrika 52, section 7: weights of 11 men in lb; W = 0.79 there,
    # below the 1% point of W for n = 11 (0.792).
    weights = [148, 154, 158, 160, 161, 162, 166, 170, 182, 195, 236]
    res = stats.shapiro_wilk(weights)
    assert res.test == "shapiro_wilk"
    assert res.n == 11
    assert round(res.statistic, 2) == 0.79
    assert res.p_value < 0.01
    assert res.effect_size is None
    assert res.effect_name is None


def test_shapiro_wilk_normal_and_skewed_samples() -> None:
    rng = np.random.default_rng(0)
    assert stats.shapiro_wilk(rng.normal(10.0, 2.0, size=1000)).p_value > 0.05
    assert stats.shapiro_wilk(np.random.default_rng(0).exponential(size=200)).p_value < 1e-3


# --- Input checks ---------------------------------------------------------------------------------


def test_nan_and_inf_name_the_index() -> None:
    with pytest.raises(InvalidDataError, match=r"shapiro_wilk: x: found nan at index 2"):
        stats.shapiro_wilk([1.0, 2.0, math.nan, 4.0])
    with pytest.raises(InvalidDataError, match=r"wilcoxon: b: found inf at index 1"):
        stats.wilcoxon_signed_rank([1.0, 2.0, 3.0], [1.0, math.inf, 2.0])
    with pytest.raises(InvalidDataError, match=r"kruskal_wallis: group 1: found nan at index 0"):
        stats.kruskal_wallis([1.0, 2.0], [math.nan, 3.0])


def test_wilcoxon_mismatched_lengths() -> None:
    with pytest.raises(InvalidDataError, match=r"wilcoxon: a and b: found lengths 3 and 2"):
        stats.wilcoxon_signed_rank([1.0, 2.0, 3.0], [1.0, 2.0])


def test_wilcoxon_all_differences_zero() -> None:
    with pytest.raises(InvalidDataError, match=r"all 3 differences zero"):
        stats.wilcoxon_signed_rank([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])


def test_shapiro_wilk_too_few_or_constant() -> None:
    with pytest.raises(InvalidDataError, match=r"found 2 values, expected at least 3"):
        stats.shapiro_wilk([1.0, 2.0])
    with pytest.raises(InvalidDataError, match=r"all 4 values equal to 5.0"):
        stats.shapiro_wilk([5.0, 5.0, 5.0, 5.0])


def test_friedman_needs_three_treatments() -> None:
    with pytest.raises(InvalidDataError, match=r"found 2 treatments"):
        stats.friedman([[1.0, 2.0], [2.0, 1.0], [3.0, 4.0]])


def test_friedman_nan_row_is_named() -> None:
    table = [[1.0, 2.0, 3.0], [3.0, 2.0, 1.0], [1.0, math.nan, 2.0], [2.0, 1.0, 3.0]]
    with pytest.raises(InvalidDataError, match=re.escape("row 2 = [1.0, nan, 2.0]")):
        stats.friedman(table)


def test_friedman_blocks_and_ties() -> None:
    with pytest.raises(InvalidDataError, match=r"found 1 blocks"):
        stats.friedman([[1.0, 2.0, 3.0]])
    with pytest.raises(InvalidDataError, match=r"every block with all treatments tied"):
        stats.friedman([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])


def test_kruskal_wallis_group_checks() -> None:
    with pytest.raises(InvalidDataError, match=r"found 1 group"):
        stats.kruskal_wallis([1.0, 2.0, 3.0])
    with pytest.raises(InvalidDataError, match=r"kruskal_wallis: group 1: found 0 values"):
        stats.kruskal_wallis([1.0, 2.0], [])
    with pytest.raises(InvalidDataError, match=r"all 4 values equal to 3.0"):
        stats.kruskal_wallis([3.0, 3.0], [3.0, 3.0])


# --- Reporting ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("p", "text"), [(5.643e-05, "5.6430e-05"), (6.4767e-04, "6.4767e-04"), (0.00589, "0.0059"), (0.5, "0.5000")]
)
def test_format_p(p: float, text: str) -> None:
    assert stats.format_p(p) == text


def test_format_p_rejects_non_probabilities() -> None:
    with pytest.raises(InvalidDataError, match=r"format_p"):
        stats.format_p(math.nan)
    with pytest.raises(InvalidDataError, match=r"format_p"):
        stats.format_p(1.5)


def test_to_row() -> None:
    res = stats.wilcoxon_signed_rank(np.array(D_EXACT), np.zeros(7))
    row = res.to_row()
    assert list(row) == ["test", "statistic", "p_value", "n", "effect_size", "effect_name", "method", "z"]
    assert row["test"] == "wilcoxon"
    assert row["n"] == 7
    assert row["p_value"] == res.p_value
    assert row["z"] is None


# --- Optional cross-check -------------------------------------------------------------------------


def test_against_pingouin() -> None:
    pg = pytest.importorskip("pingouin")
    import pandas as pd

    table = np.array([[0.2, 0.5, 0.3], [0.1, 0.6, 0.4], [0.3, 0.4, 0.2], [0.15, 0.7, 0.25], [0.2, 0.35, 0.3]])
    long = pd.DataFrame(
        [(i, j, table[i, j]) for i in range(table.shape[0]) for j in range(table.shape[1])],
        columns=["subject", "condition", "share"],
    )
    ours = stats.friedman(table)
    theirs = pg.friedman(data=long, dv="share", within="condition", subject="subject")
    assert ours.statistic == pytest.approx(float(theirs["Q"].iloc[0]), rel=1e-9)
    assert ours.effect_size == pytest.approx(float(theirs["W"].iloc[0]), rel=1e-9)
    ours_k = stats.kruskal_wallis(*table.T)
    theirs_k = pg.kruskal(data=long, dv="share", between="condition")
    assert ours_k.statistic == pytest.approx(float(theirs_k["H"].iloc[0]), rel=1e-9)
    assert ours_k.p_value == pytest.approx(float(theirs_k["p-unc"].iloc[0]), rel=1e-9)

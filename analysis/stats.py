"""Non-parametric tests with effect sizes for the handover gaze analysis, as thin wrappers around scipy.

Fixation shares (per participant and condition, in [0, 1]) are bounded and skewed, and in the
handover study a Shapiro–Wilk test rejects normality, so the comparisons are rank based as in the
paper: Wilcoxon signed-rank for two paired conditions, Friedman for k ≥ 3 repeated conditions and
Kruskal–Wallis for independent groups. Every test is two-sided. For Wilcoxon, zero differences are
dropped before ranking (Wilcoxon's own ``"wilcox"`` convention) and ``n`` counts the pairs left;
the p-value is exact when n ≤ 50 with neither ties among the |differences| nor dropped zeros, and
otherwise comes from the normal approximation with tie correction and without continuity
correction. Friedman and Kruskal–Wallis use scipy's tie-corrected statistics with the chi-square
approximation. Effect sizes: the matched-pairs rank-biserial correlation r = (W+ − W−)/(W+ + W−)
for Wilcoxon (Kerby 2014, Compr. Psychol. 3:11.IT.3.1), Kendall's W = χ²/(n(k − 1)) for Friedman
and ε² = H/(n − 1) for Kruskal–Wallis (Tomczak & Tomczak 2014, Trends Sport Sci. 1(21):19–25).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt
from scipy import stats as sps

from gazelog.errors import InvalidDataError

FloatArray = npt.NDArray[np.float64]

_MIN_SHAPIRO = 3
# Beyond 50 pairs the normal approximation is accurate and the exact distribution grows costly;
# scipy's own "auto" rule uses the same cut-off.
_MAX_EXACT_WILCOXON = 50
_MIN_FRIEDMAN_K = 3
_MIN_FRIEDMAN_N = 2
_MIN_KRUSKAL_GROUPS = 2
_SCIENTIFIC_BELOW = 1e-3

_FINITE = "finite values (no NaN or inf)"


@dataclass(frozen=True)
class TestResult:
    """The outcome of one test, flat enough to be one CSV row (:meth:`to_row`)."""

    # The name starts with "Test", so pytest would try to collect it from test modules.
    __test__: ClassVar[bool] = False

    #: ``"shapiro_wilk"``, ``"wilcoxon"``, ``"friedman"`` or ``"kruskal_wallis"``.
    test: str
    #: Shapiro's W; Wilcoxon's T = min(W+, W−) (scipy's two-sided statistic); Friedman's χ²; Kruskal's H.
    statistic: float
    p_value: float
    #: Values (Shapiro), pairs left after dropping zero differences (Wilcoxon), blocks (Friedman),
    #: values over all groups (Kruskal–Wallis).
    n: int
    effect_size: float | None
    #: ``"r_rank_biserial"``, ``"kendall_w"``, ``"epsilon_squared"``, or None (Shapiro–Wilk).
    effect_name: str | None
    #: How the p-value was obtained, e.g. ``"exact"`` or ``"normal approximation with tie correction"``.
    method: str
    #: Wilcoxon's normal deviate (W+ − mean)/sd, positive when a > b; None unless the normal
    #: approximation was used.
    z: float | None = None

    def to_row(self) -> dict[str, object]:
        return {
            "test": self.test,
            "statistic": self.statistic,
            "p_value": self.p_value,
            "n": self.n,
            "effect_size": self.effect_size,
            "effect_name": self.effect_name,
            "method": self.method,
            "z": self.z,
        }


def _first_bad(x: FloatArray) -> int | None:
    bad = np.flatnonzero(~np.isfinite(x))
    return int(bad[0]) if bad.size else None


def _as_vector(values: npt.ArrayLike, where: str) -> FloatArray:
    try:
        x = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidDataError(where, found=f"non-numeric values ({exc})", expected="real numbers") from exc
    if x.ndim != 1:
        raise InvalidDataError(where, found=f"an array of shape {x.shape}", expected="a 1-D sequence of values")
    i = _first_bad(x)
    if i is not None:
        raise InvalidDataError(where, found=f"{x[i]} at index {i}", expected=_FINITE)
    return x


def shapiro_wilk(x: npt.ArrayLike) -> TestResult:
    """Shapiro–Wilk test of normality (scipy's AS R94 algorithm, Royston 1995)."""
    where = "shapiro_wilk: x"
    v = _as_vector(x, where)
    if v.size < _MIN_SHAPIRO:
        raise InvalidDataError(where, found=f"{v.size} values", expected=f"at least {_MIN_SHAPIRO}")
    if np.all(v == v[0]):
        # W is 0/0 for a constant sample; scipy would return a meaningless W = 1.
        raise InvalidDataError(where, found=f"all {v.size} values equal to {v[0]}", expected="some spread")
    res = sps.shapiro(v)
    return TestResult(
        test="shapiro_wilk",
        statistic=float(res.statistic),
        p_value=float(res.pvalue),
        n=int(v.size),
        effect_size=None,
        effect_name=None,
        method="Royston (1995) approximation",
    )


def wilcoxon_signed_rank(a: npt.ArrayLike, b: npt.ArrayLike) -> TestResult:
    """Two-sided Wilcoxon signed-rank test of the paired differences ``a − b``.

    Zero differences are dropped and ``n`` is the number of pairs left. The effect size is the
    matched-pairs rank-biserial correlation, positive when ``a`` tends to exceed ``b``.
    """
    x = _as_vector(a, "wilcoxon: a")
    y = _as_vector(b, "wilcoxon: b")
    if x.size != y.size:
        raise InvalidDataError(
            "wilcoxon: a and b", found=f"lengths {x.size} and {y.size}", expected="paired samples of equal length"
        )
    if x.size == 0:
        raise InvalidDataError("wilcoxon: a and b", found="0 pairs", expected="at least 1 pair")
    d = x - y
    i = _first_bad(d)
    if i is not None:
        # Finite inputs can still overflow when subtracted (1e308 − −1e308).
        raise InvalidDataError("wilcoxon: a - b", found=f"{d[i]} at index {i}", expected=_FINITE)
    nonzero = d[d != 0]
    n_zero = d.size - nonzero.size
    if nonzero.size == 0:
        raise InvalidDataError(
            "wilcoxon: a - b", found=f"all {d.size} differences zero", expected="at least one non-zero difference"
        )
    magnitude = np.abs(nonzero)
    ranks = sps.rankdata(magnitude)
    w_plus = float(ranks[nonzero > 0].sum())
    w_minus = float(ranks[nonzero < 0].sum())
    has_ties = np.unique(magnitude).size < magnitude.size
    # The exact null distribution assumes distinct integer ranks, which ties break; dropped zeros
    # also send the test to the normal approximation, as in scipy's "auto" rule. The choice is made
    # here because "auto" would switch to a permutation test for small samples with ties.
    exact = nonzero.size <= _MAX_EXACT_WILCOXON and not has_ties and n_zero == 0
    # "approx" rather than its newer alias "asymptotic": scipy 1.11 (the oldest supported) knows only "approx".
    res = sps.wilcoxon(
        nonzero, zero_method="wilcox", correction=False, alternative="two-sided", method="exact" if exact else "approx"
    )
    z: float | None = None
    if exact:
        method = "exact"
    else:
        method = "normal approximation with tie correction"
        # scipy reports −|z| for a two-sided test; restore the direction of the effect.
        z = math.copysign(abs(float(res.zstatistic)), w_plus - w_minus)
    if n_zero:
        method += f"; {n_zero} zero difference{'s' if n_zero > 1 else ''} dropped"
    return TestResult(
        test="wilcoxon",
        statistic=float(res.statistic),
        p_value=float(res.pvalue),
        n=int(nonzero.size),
        effect_size=(w_plus - w_minus) / (w_plus + w_minus),
        effect_name="r_rank_biserial",
        method=method,
        z=z,
    )


def friedman(table: npt.ArrayLike) -> TestResult:
    """Friedman test of k ≥ 3 repeated treatments: rows are blocks (participants), columns treatments.

    Rows must be complete; the caller decides how to handle incomplete blocks.
    """
    where = "friedman: table"
    try:
        t = np.asarray(table, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidDataError(where, found=f"non-numeric values ({exc})", expected="real numbers") from exc
    if t.ndim != 2:
        raise InvalidDataError(
            where, found=f"an array of shape {t.shape}", expected="a 2-D table (blocks × treatments)"
        )
    n, k = t.shape
    if k < _MIN_FRIEDMAN_K:
        raise InvalidDataError(
            where,
            found=f"{k} treatments (columns)",
            expected=f"at least {_MIN_FRIEDMAN_K} (use wilcoxon_signed_rank for two)",
        )
    if n < _MIN_FRIEDMAN_N:
        raise InvalidDataError(where, found=f"{n} blocks (rows)", expected=f"at least {_MIN_FRIEDMAN_N}")
    bad_rows = np.flatnonzero(~np.isfinite(t).all(axis=1))
    if bad_rows.size:
        r = int(bad_rows[0])
        raise InvalidDataError(
            where, found=f"row {r} = {t[r].tolist()}", expected=f"{_FINITE}; drop incomplete blocks before the test"
        )
    if np.all(t == t[:, :1]):
        # The tie correction divides by zero when no block ranks its treatments at all.
        raise InvalidDataError(
            where, found="every block with all treatments tied", expected="at least one block with differing values"
        )
    res = sps.friedmanchisquare(*t.T)
    chi2 = float(res.statistic)
    return TestResult(
        test="friedman",
        statistic=chi2,
        p_value=float(res.pvalue),
        n=int(n),
        effect_size=chi2 / (n * (k - 1)),
        effect_name="kendall_w",
        method="chi-square approximation with tie correction",
    )


def kruskal_wallis(*groups: npt.ArrayLike) -> TestResult:
    """Kruskal–Wallis test of two or more independent groups; ``n`` is the total number of values."""
    if len(groups) < _MIN_KRUSKAL_GROUPS:
        raise InvalidDataError(
            "kruskal_wallis: groups", found=f"{len(groups)} group(s)", expected=f"at least {_MIN_KRUSKAL_GROUPS}"
        )
    samples = [_as_vector(g, f"kruskal_wallis: group {i}") for i, g in enumerate(groups)]
    for i, s in enumerate(samples):
        if s.size == 0:
            raise InvalidDataError(f"kruskal_wallis: group {i}", found="0 values", expected="at least 1 value")
    pooled = np.concatenate(samples)
    if np.all(pooled == pooled[0]):
        # H is 0/0 when every value is tied.
        raise InvalidDataError(
            "kruskal_wallis: groups",
            found=f"all {pooled.size} values equal to {pooled[0]}",
            expected="at least two distinct values",
        )
    res = sps.kruskal(*samples)
    h = float(res.statistic)
    n = int(pooled.size)
    return TestResult(
        test="kruskal_wallis",
        statistic=h,
        p_value=float(res.pvalue),
        n=n,
        effect_size=h / (n - 1),
        effect_name="epsilon_squared",
        method="chi-square approximation with tie correction",
    )


def format_p(p: float) -> str:
    """A p-value in the paper's style: ``5.6430e-05`` below 1e-3, else four decimals (``0.0059``)."""
    if not 0.0 <= p <= 1.0:
        raise InvalidDataError("format_p", found=p, expected="a p-value in [0, 1]")
    return f"{p:.4e}" if p < _SCIENTIFIC_BELOW else f"{p:.4f}"

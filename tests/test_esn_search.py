"""Tests of the ESN grid search (gazelog.analysis.esn_search): folds, and scores equal to explicit fits."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from gazelog.analysis.esn import ESNClassifier, GridResult, GridRow, grid_search, stratified_folds
from gazelog.errors import InvalidDataError, UsageError

FloatArray = npt.NDArray[np.float64]


def _cues(n_per_class: tuple[int, ...], steps: int, rng: np.random.Generator) -> tuple[list[FloatArray], Any]:
    """Noisy one-hot cue sequences whose class shifts the share of each cue (not separable)."""
    X, y = [], []
    for k, n in enumerate(n_per_class):
        for _ in range(n):
            p = np.full(3, 0.25)
            p[k] = 0.5
            X.append(np.eye(3)[rng.choice(3, size=int(rng.integers(steps - 3, steps + 1)), p=p)])
            y.append(["empty", "half", "full"][k])
    return X, np.array(y)


@pytest.fixture(scope="module")
def data() -> tuple[list[FloatArray], Any]:
    return _cues((7, 6, 6), 20, np.random.default_rng(0))


# -- folds ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(("counts", "k"), [((7, 6, 6), 3), ((10, 4), 4), ((5, 5, 5, 5), 5)])
def test_stratified_folds(counts: tuple[int, ...], k: int) -> None:
    y = np.repeat([f"c{i}" for i in range(len(counts))], counts)
    np.random.default_rng(1).shuffle(y)
    folds = stratified_folds(y, k, np.random.default_rng(2))
    assert len(folds) == k
    tests = np.concatenate([te for _, te in folds])
    assert sorted(tests.tolist()) == list(range(len(y)))  # every sample tested exactly once
    for train, test in folds:
        assert sorted([*train.tolist(), *test.tolist()]) == list(range(len(y)))
        assert np.all(np.diff(test) > 0)
        assert np.all(np.diff(train) > 0)
        for c, n in enumerate(counts):
            assert (y[test] == f"c{c}").sum() in (n // k, -(-n // k))
    sizes = [len(te) for _, te in folds]
    assert max(sizes) - min(sizes) <= 1
    again = stratified_folds(y, k, np.random.default_rng(2))
    other = stratified_folds(y, k, np.random.default_rng(3))
    assert all(np.array_equal(a[1], b[1]) for a, b in zip(folds, again, strict=True))
    assert not all(np.array_equal(a[1], b[1]) for a, b in zip(folds, other, strict=True))


# -- equivalence with explicit fits ------------------------------------------------------------------
GRID: dict[str, tuple[Any, ...]] = {
    "n_units": (20, 35),
    "spectral_radius": (0.5, 1.1),
    "n_components": (3, 8, None),
    "ridge": (1e-3, 1.0),
}


def test_grid_scores_equal_explicit_fits(data: tuple[list[FloatArray], Any]) -> None:
    X, y = data
    base = {"representation": "last", "leak": 0.5, "standardize": True}
    calls: list[tuple[int, int]] = []
    result = grid_search(
        X, y, GRID, base=base, n_splits=3, n_repeats=2, seed=5, progress=lambda d, t: calls.append((d, t))
    )
    assert isinstance(result, GridResult)
    assert len(result.rows) == 24
    assert calls[-1] == (24 * 6, 24 * 6)
    assert all(a[0] < b[0] for a, b in itertools.pairwise(calls))
    # Grid order: the last key varies fastest.
    assert [r.params["ridge"] for r in result.rows[:2]] == [1e-3, 1.0]
    assert result.rows[0].params == {**base, "n_units": 20, "spectral_radius": 0.5, "n_components": 3, "ridge": 1e-3}
    checked = [result.rows[i] for i in (0, 5, 11, 18, 23)]
    for row in checked:
        assert len(row.test_scores) == 6
        for r in range(2):
            folds = stratified_folds(y, 3, np.random.default_rng([5, r]))
            for f, (train, test) in enumerate(folds):
                clf = ESNClassifier(**row.params, seed=5 + r).fit([X[i] for i in train], y[train])
                assert clf.score([X[i] for i in test], y[test]) == row.test_scores[r * 3 + f]
                assert clf.score([X[i] for i in train], y[train]) == row.train_scores[r * 3 + f]
        assert row.test_mean == pytest.approx(np.mean(row.test_scores))
        assert row.test_std == pytest.approx(np.std(row.test_scores))  # ddof=0
        assert row.train_mean == pytest.approx(np.mean(row.train_scores))
    # The scores are not all alike (the test can tell configurations apart).
    assert len({r.test_scores for r in result.rows}) > 3


def test_mean_representation_equivalence_and_noise(data: tuple[list[FloatArray], Any]) -> None:
    X, y = data
    grid = {"washout": (0, 4), "n_components": (5,), "noise": (0.0, 0.05)}
    result = grid_search(X, y, grid, base={"n_units": 25}, n_splits=3, n_repeats=1, seed=0)
    for row in result.rows:
        if row.params["noise"] > 0:
            assert all(0 <= s <= 1 for s in row.test_scores)
            continue
        for f, (train, test) in enumerate(stratified_folds(y, 3, np.random.default_rng([0, 0]))):
            clf = ESNClassifier(**row.params, seed=0).fit([X[i] for i in train], y[train])
            assert clf.score([X[i] for i in test], y[test]) == row.test_scores[f]
    noisy = [r for r in result.rows if r.params["noise"] > 0]
    quiet = [r for r in result.rows if r.params["noise"] == 0]
    assert any(a.train_scores != b.train_scores for a, b in zip(noisy, quiet, strict=True))


def test_best_and_records() -> None:
    def row(test: float, n: int) -> GridRow:
        return GridRow({"n_units": n}, 0.9, 0.0, test, 0.1, (test,), (0.9,))

    result = GridResult((row(0.5, 1), row(0.7, 2), row(0.7, 3), row(0.6, 4)), 3, 1, 0)
    assert result.best.params == {"n_units": 2}  # ties: the first in grid order
    assert result.best_params == {"n_units": 2}
    recs = result.to_records()
    assert recs[1] == {
        "n_units": 2,
        "train_mean": 0.9,
        "train_std": 0.0,
        "test_mean": 0.7,
        "test_std": 0.1,
        "n_scores": 1,
    }


@pytest.mark.parametrize(
    ("kwargs", "exc", "pattern"),
    [
        ({"grid": {"units": (1,)}}, UsageError, "grid_search grid: found 'units', expected ESNClassifier parameters"),
        ({"grid": {"seed": (1, 2)}}, UsageError, "found 'seed', expected no seed"),
        ({"grid": {"ridge": ()}}, UsageError, r"grid\['ridge'\]: found \(\), expected a non-empty list"),
        ({"grid": {"ridge": 0.1}}, UsageError, r"grid\['ridge'\]: found 0.1"),
        ({"grid": {"leak": (0.5, 2.0)}}, UsageError, "leak: found 2.0"),
        ({"base": {"bogus": 1}}, UsageError, "grid_search base: found 'bogus'"),
        ({"n_splits": 1}, UsageError, "n_splits: found 1, expected an integer ≥ 2"),
        ({"n_repeats": 0}, UsageError, "n_repeats: found 0"),
        ({"n_splits": 7}, InvalidDataError, "y, class 'full': found 6 sequences, expected at least n_splits=7"),
    ],
)
def test_grid_search_errors(
    data: tuple[list[FloatArray], Any], kwargs: dict[str, Any], exc: type, pattern: str
) -> None:
    X, y = data
    args: dict[str, Any] = {"grid": {"ridge": (1.0,)}, **kwargs}
    with pytest.raises(exc, match=pattern):
        grid_search(X, y, **args)


def test_grid_search_input_errors(data: tuple[list[FloatArray], Any]) -> None:
    X, y = data
    with pytest.raises(InvalidDataError, match="y: found 1 class"):
        grid_search(X, np.zeros(len(X)), {"ridge": (1.0,)})
    with pytest.raises(InvalidDataError, match=r"y: found 3 labels, expected one per sequence \(19\)"):
        grid_search(X, y[:3], {"ridge": (1.0,)})

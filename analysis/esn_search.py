"""The ESN's trained part and its grid search: a PCA + ridge readout that serves many (D, λ)
from one decomposition, stratified folds, and :func:`grid_search` over the hyperparameters.

The search is cheap because the expensive part, the reservoir features, depends on neither D
nor λ: per repeat, the features of every sequence are computed once per reservoir setting,
and per fold one SVD of the training features gives the readout for every D and λ.
"""

from __future__ import annotations

import itertools
import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.analysis.esn_params import PARAM_DEFAULTS, Params
from gazelog.analysis.esn_reservoir import (
    FloatArray,
    IntArray,
    as_sequences,
    dot,
    noise_generator,
    sequence_features,
)
from gazelog.errors import InvalidDataError, UsageError

#: Parameters the readout alone depends on: a grid over them reuses the reservoir features.
READOUT_PARAMS = ("n_components", "ridge")


# -- readout -------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Readout:
    """``((f − mean) / scale) @ components @ coef + intercept``; no ``components`` without PCA."""

    mean: FloatArray
    scale: FloatArray
    components: FloatArray | None
    coef: FloatArray
    intercept: FloatArray

    def outputs(self, features: FloatArray) -> FloatArray:
        z = (features - self.mean) / self.scale
        if self.components is not None:
            z = dot(z, self.components)
        return dot(z, self.coef) + self.intercept


@dataclass(frozen=True, eq=False)
class ReadoutBasis:
    """The SVD ``U·diag(S)·Vt`` of the (standardised) centred training features, from which the
    readout for any D and λ follows without another decomposition.

    The first D PCA scores of the training rows are ``U[:, :D]·diag(S[:D])``, orthogonal
    columns, so ridge regression on them (intercept unpenalised, ``‖Z·W + b − Y‖² + λ‖W‖²``) is
    diagonal: ``W = diag(S/(S² + λ))·U[:, :D]ᵀ·(Y − Ȳ)``, ``b = Ȳ``. Without PCA the same SVD
    gives ridge on all features. The targets are one-hot rows, whose sum is the constant 1,
    which the intercept fits exactly: every readout's outputs sum to 1.

    The SVD comes from the eigenvectors of the smaller Gram matrix (rows × rows when there are
    fewer rows than features), one small decomposition instead of LAPACK's on the whole matrix;
    directions with S below ``sqrt(ε·max(n, m))·S_max``, numerical noise of the Gram matrix (a
    centred matrix has at least one), are dropped.
    """

    mean: FloatArray
    scale: FloatArray
    u: FloatArray
    s: FloatArray
    vt: FloatArray
    uty: FloatArray
    y_mean: FloatArray

    @classmethod
    def fit(cls, features: FloatArray, targets: FloatArray, *, standardize: bool) -> ReadoutBasis:
        mean = features.mean(axis=0)
        scale = np.ones(features.shape[1])
        if standardize:
            sd = features.std(axis=0)
            # A constant feature (a unit no input moves) stays 0 instead of becoming 0/0.
            scale = np.where(sd > 1e-12 * np.maximum(1.0, np.abs(mean)), sd, 1.0)
        fs = (features - mean) / scale
        n, m = fs.shape
        wide = n <= m
        gram = dot(fs, fs.T) if wide else dot(fs.T, fs)
        vecs, s2, _ = np.linalg.svd(gram)  # symmetric and positive semi-definite: its eigenvectors
        s = np.sqrt(s2)
        floor = s[0] * np.sqrt(np.finfo(np.float64).eps * max(n, m)) if len(s) else 0.0
        keep = (s > floor) & (s > 0)
        vecs, s = vecs[:, keep], s[keep]
        if wide:
            u, vt = vecs, dot(vecs.T, fs) / s[:, None]
        else:
            u, vt = dot(fs, vecs) / s, np.ascontiguousarray(vecs.T)
        y_mean = targets.mean(axis=0)
        return cls(mean, scale, u, s, vt, dot(u.T, targets - y_mean), y_mean)

    def n_components(self, requested: int | None) -> int:
        """D clipped to what the training rows hold: n_samples − 1 (they are centred), n_features
        and the rank; ``None`` (no PCA) is every direction of the SVD."""
        if requested is None:
            return len(self.s)
        return min(requested, int(self.u.shape[0]) - 1, len(self.s))

    def coef(self, d: int, ridge: float) -> FloatArray:
        """The ridge weights (d, M) on the first ``d`` PCA scores (λ = 0: least squares)."""
        s = self.s[:d]
        return (s / (s * s + ridge))[:, None] * self.uty[:d]

    def project(self, features: FloatArray, d: int) -> FloatArray:
        """The first ``d`` PCA scores of ``features``."""
        return dot((features - self.mean) / self.scale, np.ascontiguousarray(self.vt[:d].T))

    def readout(self, n_components: int | None, ridge: float) -> Readout:
        d = self.n_components(n_components)
        coef = self.coef(d, ridge)
        components = np.ascontiguousarray(self.vt[:d].T)
        if n_components is None:
            return Readout(self.mean, self.scale, None, dot(components, coef), self.y_mean)
        return Readout(self.mean, self.scale, components, coef, self.y_mean)


def one_hot(index: IntArray, n_classes: int) -> FloatArray:
    out = np.zeros((len(index), n_classes))
    out[np.arange(len(index)), index] = 1.0
    return out


def labels_of(y: Any, n: int) -> npt.NDArray[Any]:
    """``y`` as a 1-D array of ``n`` labels that sort (``np.unique``)."""
    arr = np.asarray(y)
    if arr.ndim != 1:
        raise InvalidDataError("y", found=f"an array of shape {arr.shape}", expected="one label per sequence (1-D)")
    if len(arr) != n:
        raise InvalidDataError("y", found=f"{len(arr)} labels", expected=f"one per sequence ({n})")
    try:
        np.unique(arr)
    except TypeError as exc:
        raise InvalidDataError("y", found=f"labels that do not sort ({exc})", expected="labels of one type") from None
    return arr


# -- folds ---------------------------------------------------------------------------------------
def stratified_folds(y: Any, n_splits: int, rng: np.random.Generator) -> tuple[tuple[IntArray, IntArray], ...]:
    """``n_splits`` folds as (train indices, test indices), both sorted.

    Each class's members are shuffled with ``rng`` and dealt to the folds in turn, the deal
    running on from one class (in sorted order) to the next, so every fold's test part holds
    ⌊n_c/k⌋ or ⌈n_c/k⌉ of class c, the test parts differ in size by at most one, and every
    index is in exactly one test part.
    """
    _, index = np.unique(np.asarray(y), return_inverse=True)
    fold = np.empty(len(index), dtype=np.int64)
    dealt = 0
    for k in range(int(index.max()) + 1 if len(index) else 0):
        members = rng.permutation(np.flatnonzero(index == k))
        fold[members] = (dealt + np.arange(len(members))) % n_splits
        dealt += len(members)
    return tuple(
        (np.flatnonzero(fold != f).astype(np.int64), np.flatnonzero(fold == f).astype(np.int64))
        for f in range(n_splits)
    )


# -- the search ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class GridRow:
    """One configuration: its parameters (``base`` updated by the grid point; ``seed`` is the
    search's) and its accuracies over every fold of every repeat (std with ddof=0)."""

    params: dict[str, Any]
    train_mean: float
    train_std: float
    test_mean: float
    test_std: float
    test_scores: tuple[float, ...]
    train_scores: tuple[float, ...]


@dataclass(frozen=True)
class GridResult:
    """Every configuration in grid order (the last grid key varying fastest)."""

    rows: tuple[GridRow, ...]
    n_splits: int
    n_repeats: int
    seed: int

    @property
    def best(self) -> GridRow:
        """The highest mean test accuracy; on a tie the first in grid order."""
        scores = [r.test_mean for r in self.rows]
        return self.rows[int(np.argmax(scores))]

    @property
    def best_params(self) -> dict[str, Any]:
        return dict(self.best.params)

    def to_records(self) -> list[dict[str, Any]]:
        """One flat dict per configuration (for a CSV): the parameters, then the accuracies."""
        return [
            {
                **row.params,
                "train_mean": row.train_mean,
                "train_std": row.train_std,
                "test_mean": row.test_mean,
                "test_std": row.test_std,
                "n_scores": len(row.test_scores),
            }
            for row in self.rows
        ]


def _count(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < low:
        raise UsageError(f"grid_search {name}: found {value!r}, expected an integer ≥ {low}")
    return int(value)


def _points(grid: Mapping[str, Sequence[Any]], base: Mapping[str, Any]) -> list[dict[str, Any]]:
    for where, keys in (("grid", grid), ("base", base)):
        for key in keys:
            if key == "seed":
                raise UsageError(f"grid_search {where}: found 'seed', expected no seed (repeat r uses seed + r)")
            if key not in PARAM_DEFAULTS:
                raise UsageError(
                    f"grid_search {where}: found {key!r}, expected ESNClassifier parameters "
                    f"({', '.join(k for k in PARAM_DEFAULTS if k != 'seed')})"
                )
    values = []
    for key, options in grid.items():
        if isinstance(options, (str, bytes)) or not isinstance(options, Sequence) or len(options) == 0:
            raise UsageError(f"grid_search grid[{key!r}]: found {options!r}, expected a non-empty list of values")
        values.append(list(options))
    return [{**base, **dict(zip(grid, combo, strict=True))} for combo in itertools.product(*values)]


def grid_search(
    X: Any,
    y: Any,
    grid: Mapping[str, Sequence[Any]],
    *,
    base: Mapping[str, Any] | None = None,
    n_splits: int = 3,
    n_repeats: int = 3,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> GridResult:
    """Stratified k-fold cross-validation of every configuration of ``grid`` (a product of the
    listed values of ESNClassifier parameters, over ``base``), ``n_repeats`` times.

    Repeat r draws its folds from ``numpy.random.default_rng([seed, r])`` and its reservoirs
    with seed ``seed + r``; every configuration sees the same folds and, where they share N, β
    and d, the same random draws (ρ and ω only scale them). A fold's score is what fitting
    ``ESNClassifier(**row.params, seed=seed + r)`` on its training sequences and scoring its test
    sequences gives (with noise > 0 the training noise is drawn once for all sequences, so its
    values differ from such a fit's). ``progress(done, total)`` is called after each fold of
    each reservoir setting, counting configuration × repeat × fold evaluations.
    """
    base = dict(base or {})
    n_splits = _count("n_splits", n_splits, 2)
    n_repeats = _count("n_repeats", n_repeats, 1)
    seed = _count("seed", seed, 0)
    configs = _points(grid, base)
    checked = [Params.check({**c, "seed": seed}) for c in configs]
    seqs = as_sequences(X)
    classes, index = np.unique(labels_of(y, seqs.n), return_inverse=True)
    if len(classes) < 2:
        raise InvalidDataError("y", found=f"1 class ({classes.tolist()[0]!r})", expected="at least 2 classes")
    counts = np.bincount(index)
    if counts.min() < n_splits:
        k = int(np.argmin(counts))
        raise InvalidDataError(
            f"y, class {classes.tolist()[k]!r}",
            found=f"{counts[k]} sequences",
            expected=f"at least n_splits={n_splits}",
        )
    targets = one_hot(index, len(classes))

    # Configurations that differ only in the readout share their features.
    groups: dict[Params, list[int]] = {}
    for i, p in enumerate(checked):
        key = Params.check({**_fields(p), "n_components": None, "ridge": 0.0})
        groups.setdefault(key, []).append(i)

    n_cols = n_splits * n_repeats
    train = np.zeros((len(configs), n_cols))
    test = np.zeros((len(configs), n_cols))
    total, done = len(configs) * n_cols, 0
    cache: dict[tuple[Any, ...], tuple[FloatArray, FloatArray]] = {}
    for r in range(n_repeats):
        folds = stratified_folds(index, n_splits, np.random.default_rng([seed, r]))
        for key, members in groups.items():
            p = Params.check({**_fields(key), "seed": seed + r})
            reservoirs = p.reservoirs(seqs.n_features, cache)
            clean = sequence_features(reservoirs, seqs, p.representation, p.washout)
            noisy = clean
            if p.noise > 0:
                noisy = sequence_features(reservoirs, seqs, p.representation, p.washout, noise_generator(p.seed))
            for f, (train_rows, test_rows) in enumerate(folds):
                basis = ReadoutBasis.fit(noisy[train_rows], targets[train_rows], standardize=p.standardize)
                dims = [basis.n_components(checked[c].n_components) for c in members]
                scores = basis.project(clean, max(dims))
                col = r * n_splits + f
                for c, d in zip(members, dims, strict=True):
                    outputs = dot(scores[:, :d], basis.coef(d, checked[c].ridge)) + basis.y_mean
                    right = np.argmax(outputs, axis=1) == index
                    train[c, col] = right[train_rows].mean()
                    test[c, col] = right[test_rows].mean()
                done += len(members)
                if progress is not None:
                    progress(done, total)
    rows = tuple(
        GridRow(
            params=dict(configs[c]),
            train_mean=float(train[c].mean()),
            train_std=float(train[c].std()),
            test_mean=float(test[c].mean()),
            test_std=float(test[c].std()),
            test_scores=tuple(float(v) for v in test[c]),
            train_scores=tuple(float(v) for v in train[c]),
        )
        for c in range(len(configs))
    )
    return GridResult(rows, n_splits, n_repeats, seed)


def _fields(p: Params) -> dict[str, Any]:
    return {name: getattr(p, name) for name in PARAM_DEFAULTS}

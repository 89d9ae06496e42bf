"""Tests of the ESN estimator (gazelog.analysis.esn) against plain step-by-step reference code."""

from __future__ import annotations

import inspect
import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from gazelog.analysis.esn import ESNClassifier, ESNStepper, Reservoir, reservoir_matrix
from gazelog.analysis.esn_params import PARAM_DEFAULTS
from gazelog.analysis.esn_reservoir import (
    aligned_features,
    as_sequences,
    draw_reservoirs,
    sequence_features,
    spectral_radius,
)
from gazelog.analysis.esn_search import ReadoutBasis, one_hot
from gazelog.errors import CorruptFileError, InvalidDataError, MissingFileError, UnsupportedVersionError, UsageError

FloatArray = npt.NDArray[np.float64]
SMALL = {"n_units": 40, "n_components": 8}


def _toy(n_per_class: int, steps: int, rng: np.random.Generator, lengths: bool = False) -> tuple[list[FloatArray], Any]:
    """Class k: one-hot cues, feature k on throughout the second half, random cues in the first."""
    X, y = [], []
    for k in range(3):
        for _ in range(n_per_class):
            t = int(rng.integers(steps - 5, steps + 6)) if lengths else steps
            cues = rng.integers(0, 3, t)
            cues[t // 2 :] = k
            X.append(np.eye(3)[cues])
            y.append(k)
    return X, np.array(y)


def _reference_states(res: Reservoir, seq: FloatArray) -> FloatArray:
    """The reservoir equation, one step and one sequence at a time."""
    x = np.zeros(res.n_units)
    out = []
    for u in seq:
        act = np.tanh(res.w_in @ np.concatenate(([1.0], u)) + res.w @ x)
        x = (1 - res.leak) * x + res.leak * act
        out.append(x)
    return np.array(out)


@pytest.fixture(scope="module")
def toy() -> tuple[list[FloatArray], Any, list[FloatArray], Any]:
    rng = np.random.default_rng(7)
    X, y = _toy(8, 24, rng, lengths=True)
    Xt, yt = _toy(4, 24, rng, lengths=True)
    return X, y, Xt, yt


# -- reservoir -----------------------------------------------------------------------------------
@pytest.mark.parametrize("leak", [1.0, 0.3])
def test_states_match_reference_loop(leak: float) -> None:
    rng = np.random.default_rng(1)
    seqs_list = [rng.normal(size=(t, 2)) for t in (7, 1, 12, 5)]
    res = draw_reservoirs(
        n_units=25,
        spectral_radius=1.1,
        sparsity=0.2,
        input_scaling=0.7,
        leak=leak,
        noise=0.0,
        n_inputs=2,
        seed=3,
        bidirectional=True,
    )
    seqs = as_sequences(seqs_list)
    states = res[0].states(seqs.padded, seqs.lengths)
    assert states.shape == (4, 12, 25)
    for i, s in enumerate(seqs_list):
        ref = _reference_states(res[0], s)
        np.testing.assert_allclose(states[i, : len(s)], ref, rtol=0, atol=1e-12)
        assert np.all(states[i, len(s) :] == 0)
    for washout in (0, 3):
        last = sequence_features(res, seqs, "last", washout)
        mean = sequence_features(res, seqs, "mean", washout)
        for i, s in enumerate(seqs_list):
            fwd, bwd = _reference_states(res[0], s), _reference_states(res[1], s[::-1])
            np.testing.assert_allclose(last[i], np.concatenate([fwd[-1], bwd[-1]]), rtol=0, atol=1e-12)
            w = min(washout, len(s) - 1)
            ref_mean = np.concatenate([fwd[w:].mean(axis=0), bwd[w:].mean(axis=0)])
            np.testing.assert_allclose(mean[i], ref_mean, rtol=0, atol=1e-12)


def test_noise_only_when_asked() -> None:
    seqs = as_sequences([np.ones((6, 1))])
    kw: dict[str, Any] = {"n_units": 10, "spectral_radius": 0.9, "sparsity": 0.3, "input_scaling": 1.0, "leak": 1.0}
    res = draw_reservoirs(**kw, noise=0.1, n_inputs=1, seed=0, bidirectional=False)
    clean = res[0].states(seqs.padded, seqs.lengths)
    noisy = res[0].states(seqs.padded, seqs.lengths, np.random.default_rng(0))
    np.testing.assert_allclose(clean[0], _reference_states(res[0], np.ones((6, 1))), atol=1e-12)
    assert 0.01 < np.std(noisy - clean) < 0.5


@pytest.mark.parametrize(("n", "rho", "beta"), [(50, 0.9, 0.1), (200, 1.3, 0.05), (120, 0.4, 1.0)])
def test_spectral_radius_and_sparsity(n: int, rho: float, beta: float) -> None:
    w = reservoir_matrix(n, rho, beta, np.random.default_rng(0))
    assert abs(np.max(np.abs(np.linalg.eigvals(w))) - rho) < 1e-9
    assert np.count_nonzero(w) == round(beta * n * n)
    assert abs(np.count_nonzero(w) / n**2 - beta) < 1e-3


@pytest.mark.parametrize(("n", "beta"), [(200, 0.1), (250, 0.02), (160, 0.5)])
def test_arpack_spectral_radius_matches_dense(n: int, beta: float) -> None:
    w = reservoir_matrix(n, 1.0, beta, np.random.default_rng(n)) * 2.5  # ARPACK (n > 150)
    dense = float(np.max(np.abs(np.linalg.eigvals(w))))
    assert abs(dense - 2.5) < 1e-9
    assert abs(spectral_radius(w) - dense) < 1e-9
    small = reservoir_matrix(40, 0.7, 0.2, np.random.default_rng(0))  # LAPACK (n ≤ 150)
    assert abs(np.max(np.abs(np.linalg.eigvals(small))) - 0.7) < 1e-12


def test_nilpotent_reservoir_is_refused() -> None:
    # One nonzero in a 2×2 matrix: off the diagonal both eigenvalues are 0, on it one is not.
    refusals = []
    for seed in range(12):
        try:
            w = reservoir_matrix(2, 0.9, 0.25, np.random.default_rng(seed))
        except UsageError as exc:
            refusals.append(str(exc))
            continue
        assert np.count_nonzero(np.diag(w)) == 1
        assert abs(np.abs(w).max() - 0.9) < 1e-15
    assert 0 < len(refusals) < 12
    assert all("nilpotent (spectral radius 0)" in m for m in refusals)


def test_zero_input_scaling_gives_zero_states(toy: Any) -> None:
    X, y, Xt, _ = toy
    res = draw_reservoirs(
        n_units=30,
        spectral_radius=0.9,
        sparsity=0.1,
        input_scaling=0.0,
        leak=0.5,
        noise=0.0,
        n_inputs=3,
        seed=0,
        bidirectional=True,
    )
    seqs = as_sequences(X)
    assert np.all(res[0].states(seqs.padded, seqs.lengths) == 0)
    assert np.all(sequence_features(res, seqs, "last", 0) == 0)
    clf = ESNClassifier(**SMALL, input_scaling=0.0).fit(X, y)
    # No signal: every sequence gets the training class shares.
    np.testing.assert_allclose(clf.predict_proba(Xt), np.tile(np.bincount(y) / len(y), (len(Xt), 1)), atol=1e-12)


def test_backward_reservoir_is_independent_and_forward_shared() -> None:
    kw: dict[str, Any] = {"n_units": 20, "spectral_radius": 0.9, "sparsity": 0.2, "input_scaling": 1.0, "leak": 1.0}
    bi = draw_reservoirs(**kw, noise=0.0, n_inputs=2, seed=4, bidirectional=True)
    uni = draw_reservoirs(**kw, noise=0.0, n_inputs=2, seed=4, bidirectional=False)
    other = draw_reservoirs(**kw, noise=0.0, n_inputs=2, seed=5, bidirectional=False)
    assert len(bi) == 2
    assert len(uni) == 1
    assert np.array_equal(bi[0].w, uni[0].w)
    assert np.array_equal(bi[0].w_in, uni[0].w_in)
    assert not np.array_equal(bi[0].w, bi[1].w)
    assert not np.array_equal(uni[0].w, other[0].w)
    scaled = draw_reservoirs(**{**kw, "spectral_radius": 0.45}, noise=0.0, n_inputs=2, seed=4, bidirectional=False)
    np.testing.assert_allclose(scaled[0].w, uni[0].w / 2, rtol=1e-15)


# -- the estimator -------------------------------------------------------------------------------
@pytest.mark.parametrize("representation", ["mean", "last"])
def test_learns_separable_toy(representation: str) -> None:
    rng = np.random.default_rng(11)
    X, y = _toy(10, 30, rng)
    Xt, yt = _toy(6, 30, rng)
    leak = 1.0 if representation == "mean" else 0.3
    clf = ESNClassifier(n_units=60, representation=representation, leak=leak).fit(X, y)
    assert clf.score(Xt, yt) == 1.0
    assert clf.classes_.tolist() == [0, 1, 2]
    assert clf.n_features_in_ == 3
    assert clf.n_components_ == 20


def test_proba_rows_and_predict(toy: Any) -> None:
    X, y, Xt, _ = toy
    clf = ESNClassifier(**SMALL).fit(X, y)
    out = clf.decision_function(Xt)
    proba = clf.predict_proba(Xt)
    np.testing.assert_allclose(out.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, atol=1e-12)
    assert proba.min() >= 0
    assert np.array_equal(clf.predict(Xt), clf.classes_[np.argmax(proba, axis=1)])


def test_readout_matches_explicit_pca_and_ridge() -> None:
    rng = np.random.default_rng(2)
    F = rng.normal(size=(15, 9)) * rng.uniform(0.1, 3, 9) + rng.normal(size=9)
    idx = np.arange(15) % 3
    Y = one_hot(idx, 3)
    for standardize, d, lam in [(False, 4, 0.5), (True, 6, 1e-2), (True, None, 2.0), (False, 30, 0.0)]:
        r = ReadoutBasis.fit(F, Y, standardize=standardize).readout(d, lam)
        mu, sd = F.mean(0), (F.std(0) if standardize else np.ones(9))
        Fs = (F - mu) / sd
        if d is None:
            Z = Fs
        else:
            _vals, vecs = np.linalg.eigh(Fs.T @ Fs)
            keep = min(d, 14, 9)
            Z = Fs @ vecs[:, ::-1][:, :keep]
        # Ridge with an unpenalised intercept, solved on the augmented system.
        A = np.hstack([Z, np.ones((15, 1))])
        pen = lam * np.eye(A.shape[1])
        pen[-1, -1] = 0
        coef = np.linalg.lstsq(A.T @ A + pen, A.T @ Y, rcond=None)[0]
        np.testing.assert_allclose(r.outputs(F), A @ coef, atol=1e-9)
        np.testing.assert_allclose(r.outputs(F).sum(axis=1), 1.0, atol=1e-12)


def test_same_seed_same_model_other_seed_other_reservoir(toy: Any) -> None:
    X, y, Xt, _ = toy
    a = ESNClassifier(**SMALL, seed=3).fit(X, y)
    b = ESNClassifier(**SMALL, seed=3).fit(X, y)
    c = ESNClassifier(**SMALL, seed=4).fit(X, y)
    assert np.array_equal(a.predict_proba(Xt), b.predict_proba(Xt))
    assert not np.array_equal(a.reservoirs_[0].w, c.reservoirs_[0].w)
    assert not np.array_equal(a.predict_proba(Xt), c.predict_proba(Xt))


def test_noise_changes_fit_not_prediction_path(toy: Any) -> None:
    X, y, Xt, _ = toy
    quiet = ESNClassifier(**SMALL).fit(X, y)
    noisy = ESNClassifier(**SMALL, noise=0.05).fit(X, y)
    again = ESNClassifier(**SMALL, noise=0.05).fit(X, y)
    assert np.array_equal(noisy.reservoirs_[0].w, quiet.reservoirs_[0].w)
    assert not np.allclose(noisy.predict_proba(Xt), quiet.predict_proba(Xt))
    assert np.array_equal(noisy.predict_proba(Xt), again.predict_proba(Xt))
    # Prediction is noise-free: the same input twice gives the same output.
    assert np.array_equal(noisy.predict_proba(Xt[:2]), noisy.predict_proba(Xt)[:2])


CONFIGS = [
    {"representation": "mean", "washout": 0},
    {"representation": "mean", "washout": 5, "bidirectional": False, "leak": 0.4},
    {"representation": "last", "washout": 0},
    {"representation": "last", "bidirectional": False, "n_components": None},
]


@pytest.mark.parametrize("cfg", CONFIGS)
def test_causal_per_step_ends_with_predict_proba(toy: Any, cfg: dict[str, Any]) -> None:
    X, y, Xt, _ = toy
    clf = ESNClassifier(**{**SMALL, **cfg}).fit(X, y)
    per_step = clf.predict_proba_per_step(Xt)
    whole = clf.predict_proba(Xt)
    assert [p.shape for p in per_step] == [(len(s), 3) for s in Xt]
    for i, p in enumerate(per_step):
        np.testing.assert_allclose(p[-1], whole[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)
    # A prefix is a sequence of its own: step t of the whole is the last step of the prefix.
    t = 9
    np.testing.assert_allclose(per_step[0][t], clf.predict_proba([Xt[0][: t + 1]])[0], atol=1e-12)
    labels = clf.predict_per_step(Xt)
    assert all(np.array_equal(lab, clf.classes_[p.argmax(1)]) for lab, p in zip(labels, per_step, strict=True))


@pytest.mark.parametrize("cfg", CONFIGS)
def test_stepper_equals_causal_per_step(toy: Any, cfg: dict[str, Any]) -> None:
    X, y, Xt, _ = toy
    clf = ESNClassifier(**{**SMALL, **cfg}).fit(X, y)
    per_step = clf.predict_proba_per_step(Xt[:2])
    st = clf.stepper()
    assert isinstance(st, ESNStepper)
    assert st.t == 0
    assert np.array_equal(st.classes_, clf.classes_)
    for i in range(2):
        st.reset()
        rows = np.array([st.step(u) for u in Xt[i]])
        assert st.t == len(Xt[i])
        np.testing.assert_allclose(rows, per_step[i], rtol=0, atol=1e-10)


def test_stepper_long_sequence_and_reset(toy: Any) -> None:
    X, y, _, _ = toy
    clf = ESNClassifier(n_units=20, n_components=5, washout=3).fit(X, y)
    long = np.eye(3)[np.random.default_rng(4).integers(0, 3, 150)]
    st = clf.stepper()
    first = st.step(long[0])
    rows = np.array([first, *(st.step(u) for u in long[1:])])
    np.testing.assert_allclose(rows, clf.predict_proba_per_step([long])[0], rtol=0, atol=1e-10)
    st.reset()
    assert st.t == 0
    np.testing.assert_array_equal(st.step(long[0]), first)


def test_stepper_input_errors(toy: Any) -> None:
    X, y, _, _ = toy
    st = ESNClassifier(**SMALL).fit(X, y).stepper()
    st.step([1, 0, 0])
    with pytest.raises(InvalidDataError, match=r"cue at step 1: found shape \(2,\), expected \(3,\) as in fit"):
        st.step([1, 0])
    with pytest.raises(InvalidDataError, match=r"cue at step 1: found .*nan"):
        st.step([np.nan, 0, 0])
    assert st.t == 1


def test_aligned_per_step(toy: Any) -> None:
    X, y, Xt, _ = toy
    clf = ESNClassifier(**SMALL).fit(X, y)
    aligned = clf.predict_proba_per_step(Xt, mode="aligned")
    assert [p.shape for p in aligned] == [(len(s), 3) for s in Xt]
    # The readout is affine: the mean of the aligned outputs is the sequence's output.
    feats = aligned_features(clf.reservoirs_, as_sequences(Xt))
    outputs = np.split(clf.readout_.outputs(feats), np.cumsum([len(s) for s in Xt])[:-1])
    np.testing.assert_allclose([o.mean(axis=0) for o in outputs], clf.decision_function(Xt), atol=1e-12)
    # At t = 0 the forward pass has seen one step and the backward pass the whole sequence.
    f0 = feats[0]
    seq = Xt[0]
    fwd = _reference_states(clf.reservoirs_[0], seq)
    bwd = _reference_states(clf.reservoirs_[1], seq[::-1])
    np.testing.assert_allclose(f0, np.concatenate([fwd[0], bwd[-1]]), atol=1e-12)
    last = ESNClassifier(**SMALL, representation="last").fit(X, y)
    with pytest.raises(UsageError, match="mode='aligned'"):
        last.predict_proba_per_step(Xt, mode="aligned")
    with pytest.raises(UsageError, match="mode: found 'future'"):
        clf.predict_per_step(Xt, mode="future")


def test_set_params_after_fit_changes_the_next_fit_only(toy: Any) -> None:
    X, y, Xt, _ = toy
    clf = ESNClassifier(**SMALL).fit(X, y)
    before = clf.predict_proba(Xt)
    clf.set_params(representation="last", n_units=25, bidirectional=False)
    np.testing.assert_array_equal(clf.predict_proba(Xt), before)
    assert clf.stepper().step(Xt[0][0]).shape == (3,)
    clf.fit(X, y)
    assert clf.reservoirs_[0].n_units == 25
    assert len(clf.reservoirs_) == 1


def test_array_input_equals_list_input(toy: Any) -> None:
    rng = np.random.default_rng(0)
    X, y = _toy(5, 20, rng)
    a = ESNClassifier(**SMALL).fit(np.array(X), y)
    b = ESNClassifier(**SMALL).fit(X, list(y))
    assert np.array_equal(a.predict_proba(np.array(X)), b.predict_proba(X))


# -- parameters ----------------------------------------------------------------------------------
def test_params_conventions() -> None:
    sig = inspect.signature(ESNClassifier.__init__).parameters
    assert {k: p.default for k, p in sig.items() if k != "self"} == PARAM_DEFAULTS
    clf = ESNClassifier(n_units=50, ridge=0.5)
    params = clf.get_params()
    assert params == {**PARAM_DEFAULTS, "n_units": 50, "ridge": 0.5}
    # What scikit-learn's clone does: rebuild from get_params and find the same objects.
    twin = type(clf)(**clf.get_params(deep=False))
    assert all(twin.get_params()[k] is v for k, v in params.items())
    assert clf.set_params(n_units=70, leak=0.5) is clf
    assert clf.get_params()["n_units"] == 70
    assert clf.leak == 0.5
    assert repr(clf) == "ESNClassifier(n_units=70, leak=0.5, ridge=0.5)"
    with pytest.raises(UsageError, match="no parameter 'units'"):
        clf.set_params(units=3)
    assert not hasattr(ESNClassifier(), "classes_")


@pytest.mark.parametrize(
    ("param", "value", "message"),
    [
        ("n_units", 0, "n_units: found 0, expected an integer ≥ 1"),
        ("n_units", 2.5, "n_units: found 2.5"),
        ("sparsity", 0.0, r"sparsity: found 0.0, expected a finite number in \(0, 1\]"),
        ("leak", 1.5, "leak: found 1.5"),
        ("spectral_radius", float("nan"), "spectral_radius: found nan"),
        ("ridge", -1.0, "ridge: found -1.0, expected a finite number ≥ 0"),
        ("representation", "first", "representation: found 'first', expected 'last' or 'mean'"),
        ("bidirectional", 1, "bidirectional: found 1, expected True or False"),
        ("n_components", 0, "n_components: found 0"),
        ("seed", -1, "seed: found -1"),
    ],
)
def test_bad_parameters(toy: Any, param: str, value: Any, message: str) -> None:
    X, y, _, _ = toy
    clf = ESNClassifier(**{param: value})  # the constructor only stores
    with pytest.raises(UsageError, match=message):
        clf.fit(X, y)


def test_n_components_clipped_without_error() -> None:
    rng = np.random.default_rng(3)
    X, y = _toy(2, 15, rng)
    clf = ESNClassifier(n_units=30, n_components=50).fit(X, y)
    assert clf.n_components_ == len(X) - 1
    assert clf.readout_.components is not None
    assert clf.readout_.components.shape == (60, len(X) - 1)


# -- bad inputs ----------------------------------------------------------------------------------
def _err(exc: type[Exception], pattern: str, fn: Any, *args: Any) -> None:
    with pytest.raises(exc, match=pattern):
        fn(*args)


def test_bad_inputs(toy: Any) -> None:
    X, y, Xt, _ = toy
    fit = ESNClassifier(**SMALL).fit
    _err(InvalidDataError, "X: found no sequences", fit, [], [])
    _err(InvalidDataError, "sequence 1: found 0 steps, expected at least 1 step", fit, [X[0], X[1][:0]], [0, 1])
    bad = [x.copy() for x in X[:3]]
    bad[2][4, 1] = np.nan
    _err(InvalidDataError, r"sequence 2, step 4: found nan, expected finite values", fit, bad, y[:3])
    bad[2][4, 1] = np.inf
    _err(InvalidDataError, r"sequence 2, step 4: found inf", fit, bad, y[:3])
    mixed = [X[0], X[1], X[2][:, :2]]
    _err(InvalidDataError, r"sequence 2: found 2 features, expected 3 \(as in sequence 0\)", fit, mixed, y[:3])
    _err(InvalidDataError, r"y: found 1 class \(0\), expected at least 2 classes", fit, X[:3], [0, 0, 0])
    _err(InvalidDataError, r"y: found 5 labels, expected one per sequence \(24\)", fit, X, y[:5])
    _err(InvalidDataError, r"y: found an array of shape \(24, 1\)", fit, X, y[:, None])
    _err(InvalidDataError, "sequence 0: found non-numeric values", fit, [np.array([["a", "b"]])] * 2, [0, 1])
    _err(InvalidDataError, r"sequence 0: found shape \(5,\), expected a \(T, d\) array", fit, [np.zeros(5)], [0])
    _err(InvalidDataError, r"X: found a 2-D array of shape \(3, 4\)", fit, np.zeros((3, 4)), [0, 1, 2])
    _err(InvalidDataError, "X: found str", fit, "abc", [0])
    _err(InvalidDataError, "y: found labels that do not sort", fit, X[:2], np.array([1, "a"], dtype=object))
    clf = ESNClassifier(**SMALL)
    _err(UsageError, "not fitted yet", clf.predict, Xt)
    _err(UsageError, "not fitted yet", clf.stepper)
    clf.fit(X, y)
    _err(
        InvalidDataError,
        r"sequence 1: found 4 features, expected 3 \(as in fit\)",
        clf.predict,
        [Xt[0], np.ones((5, 4))],
    )
    _err(InvalidDataError, "X: found no sequences", clf.predict_proba_per_step, [])


# -- files ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("labels", [["empty", "full", "half"], [3, -1, 7]])
def test_save_load_round_trip(toy: Any, tmp_path: Path, labels: list[Any]) -> None:
    X, y, Xt, _ = toy
    y_named = np.array(labels)[y]
    for cfg in ({}, {"representation": "last", "bidirectional": False, "n_components": None}):
        clf = ESNClassifier(**{**SMALL, **cfg, "leak": 0.7}).fit(X, y_named)
        path = clf.save(tmp_path / f"model{len(cfg)}.npz")
        loaded = ESNClassifier.load(path)
        assert loaded.get_params() == clf.get_params()
        assert loaded.classes_.tolist() == sorted(labels)
        assert loaded.classes_.dtype == clf.classes_.dtype
        assert type(loaded.classes_.tolist()[0]) is type(labels[0])
        assert np.array_equal(loaded.predict(Xt), clf.predict(Xt))
        assert np.array_equal(loaded.predict_proba(Xt), clf.predict_proba(Xt))
        a, b = loaded.stepper(), clf.stepper()
        assert all(np.array_equal(a.step(u), b.step(u)) for u in Xt[0])
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"][()]))
    assert meta["format"] == "gazelog-esn"
    assert meta["version"] == 1
    assert meta["classes"] == sorted(labels)


def test_save_refuses_overwrite_and_is_atomic(toy: Any, tmp_path: Path) -> None:
    X, y, _, _ = toy
    clf = ESNClassifier(**SMALL).fit(X, y)
    path = tmp_path / "m.npz"
    clf.save(path)
    before = path.read_bytes()
    with pytest.raises(UsageError, match="file exists"):
        clf.save(path)
    assert path.read_bytes() == before
    clf.set_params(ridge=5.0).fit(X, y).save(path, overwrite=True)
    assert ESNClassifier.load(path).ridge == 5.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]
    with pytest.raises(UsageError, match="not fitted"):
        ESNClassifier().save(tmp_path / "x.npz")
    with pytest.raises(MissingFileError, match="no such folder"):
        clf.save(tmp_path / "nope" / "m.npz")
    # Labels held as Python objects (e.g. from a pandas column) come back as a typed array.
    obj = ESNClassifier(**SMALL).fit(X, np.array([f"c{k}" for k in y], dtype=object))
    back = ESNClassifier.load(obj.save(tmp_path / "o.npz"))
    assert back.classes_.tolist() == ["c0", "c1", "c2"]
    assert back.classes_.dtype.kind == "U"


def _rewrite(src: Path, dst: Path, change: Any) -> Path:
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    change(arrays)
    with open(dst, "wb") as fh:
        np.savez(fh, **arrays)
    return dst


def _meta(change: Any) -> Any:
    def apply(arrays: dict[str, Any]) -> None:
        meta = json.loads(str(arrays["meta"][()]))
        change(meta)
        arrays["meta"] = np.array(json.dumps(meta))

    return apply


def test_load_errors_name_the_file(toy: Any, tmp_path: Path) -> None:
    X, y, _, _ = toy
    good = ESNClassifier(**SMALL).fit(X, y).save(tmp_path / "good.npz")
    cases: list[tuple[Any, type[Exception], str]] = [
        (lambda a: a.pop("w_1"), CorruptFileError, "missing array 'w_1'"),
        (lambda a: a.pop("meta"), CorruptFileError, "malformed 'meta'"),
        (
            lambda a: a.update(w_0=a["w_0"][:5]),
            CorruptFileError,
            r"array 'w_0' is float64 \(5, 40\), expected float64 \(40, 40\)",
        ),
        (lambda a: a.update(readout_coef=a["readout_coef"].astype(np.float32)), CorruptFileError, "readout_coef"),
        (_meta(lambda m: m.update(version=2)), UnsupportedVersionError, "format version 2 is newer"),
        (_meta(lambda m: m.update(version="1")), CorruptFileError, "format version '1', expected 1"),
        (_meta(lambda m: m.update(format="other")), CorruptFileError, "format 'other', expected 'gazelog-esn'"),
        (_meta(lambda m: m["params"].update(n_units=0)), CorruptFileError, "n_units: found 0"),
        (_meta(lambda m: m.update(classes=[1])), CorruptFileError, "expected at least 2 distinct labels"),
        (_meta(lambda m: m.pop("label_dtype")), CorruptFileError, "does not describe a model"),
    ]
    for k, (change, exc, pattern) in enumerate(cases):
        bad = _rewrite(good, tmp_path / f"bad{k}.npz", change)
        with pytest.raises(exc, match=pattern) as info:
            ESNClassifier.load(bad)
        assert str(bad) in str(info.value)
    text = tmp_path / "text.npz"
    text.write_text("not a zip")
    with pytest.raises(CorruptFileError, match=re.escape(str(text))):
        ESNClassifier.load(text)
    truncated = tmp_path / "trunc.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(CorruptFileError, match=r"not a readable \.npz"):
        ESNClassifier.load(truncated)
    npy = tmp_path / "one.npz"
    with open(npy, "wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(CorruptFileError, match=r"single \.npy"):
        ESNClassifier.load(npy)
    with pytest.raises(MissingFileError, match="no such ESN model file"):
        ESNClassifier.load(tmp_path / "absent.npz")
    assert zipfile.is_zipfile(good)

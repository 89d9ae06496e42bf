"""Echo State Network classifier of handover cue sequences (paper 000, Section III).

A sequence of cues goes through a random reservoir (forward, and for a bidirectional model a
second, independent reservoir over the reversed sequence, :mod:`gazelog.analysis.esn_reservoir`);
its states become one feature vector (``representation``), which is (optionally standardised
and) projected on its first D principal components (fitted on the training features) and mapped to the
classes by ridge regression to one-hot targets. Only the readout is trained.

:class:`ESNClassifier` follows scikit-learn's estimator conventions (the constructor only
stores its arguments, ``get_params``/``set_params``, fitted attributes end in ``_``) without
depending on it. :class:`ESNStepper` is the online form: one cue at a time. ``save``/``load``
use one ``.npz`` file (no pickle). Grid search: :mod:`gazelog.analysis.esn_search`.
"""

from __future__ import annotations

import inspect
import json
import os
import zipfile
from pathlib import Path
from typing import Any, Self, TypeVar

import numpy as np
import numpy.typing as npt

from gazelog.analysis.esn_params import PARAM_DEFAULTS, Params
from gazelog.analysis.esn_reservoir import (
    FloatArray,
    Reservoir,
    Sequences,
    aligned_features,
    as_sequences,
    causal_features,
    noise_generator,
    reservoir_matrix,
    sequence_features,
)
from gazelog.analysis.esn_search import (
    GridResult,
    GridRow,
    Readout,
    ReadoutBasis,
    grid_search,
    labels_of,
    one_hot,
    stratified_folds,
)
from gazelog.errors import CorruptFileError, InvalidDataError, MissingFileError, UnsupportedVersionError, UsageError

__all__ = [
    "ESNClassifier",
    "ESNStepper",
    "GridResult",
    "GridRow",
    "Readout",
    "ReadoutBasis",
    "Reservoir",
    "grid_search",
    "reservoir_matrix",
    "stratified_folds",
]

FORMAT = "gazelog-esn"
FORMAT_VERSION = 1
MODES = ("causal", "aligned")
_M = TypeVar("_M", bound="ESNClassifier")


def probabilities(outputs: FloatArray) -> FloatArray:
    """Ridge outputs clipped at 0 and normalised per row. The outputs sum to 1, so the largest is
    at least 1/M and the row sum is positive; the arg max is the arg max of the outputs."""
    p = np.maximum(outputs, 0.0)
    return np.asarray(p / p.sum(axis=-1, keepdims=True), dtype=np.float64)


# -- the estimator -------------------------------------------------------------------------------
class ESNClassifier:
    """Bidirectional Echo State Network with a PCA + ridge readout; see ``docs/esn.md``.

    ``X`` is a list of (T_i, d) arrays (lengths may differ) or an (n, T, d) array; labels are
    any sortable hashables (``classes_`` is ``np.unique(y)``).
    """

    _estimator_type = "classifier"

    classes_: npt.NDArray[Any]
    n_features_in_: int
    n_components_: int | None
    reservoirs_: tuple[Reservoir, ...]
    readout_: Readout
    params_: Params

    def __init__(
        self,
        *,
        n_units: int = 300,
        spectral_radius: float = 0.9,
        sparsity: float = 0.1,
        input_scaling: float = 1.0,
        leak: float = 1.0,
        noise: float = 0.0,
        n_components: int | None = 20,
        ridge: float = 1e-2,
        bidirectional: bool = True,
        representation: str = "mean",
        washout: int = 0,
        standardize: bool = False,
        seed: int = 0,
    ) -> None:
        self.n_units = n_units
        self.spectral_radius = spectral_radius
        self.sparsity = sparsity
        self.input_scaling = input_scaling
        self.leak = leak
        self.noise = noise
        self.n_components = n_components
        self.ridge = ridge
        self.bidirectional = bidirectional
        self.representation = representation
        self.washout = washout
        self.standardize = standardize
        self.seed = seed

    # scikit-learn conventions
    @classmethod
    def _param_names(cls) -> list[str]:
        return [p for p in inspect.signature(cls.__init__).parameters if p != "self"]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params: Any) -> Self:
        valid = self._param_names()
        for name, value in params.items():
            if name not in valid:
                raise UsageError(f"ESNClassifier has no parameter {name!r}; expected one of {', '.join(valid)}")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = {k: p.default for k, p in inspect.signature(type(self).__init__).parameters.items()}
        changed = [f"{k}={v!r}" for k, v in self.get_params().items() if v is not defaults[k] and v != defaults[k]]
        return f"{type(self).__name__}({', '.join(changed)})"

    # fitting and prediction
    def fit(self, X: Any, y: Any) -> Self:
        p = Params.check(self.get_params())
        seqs = as_sequences(X)
        labels = labels_of(y, seqs.n)
        classes, index = np.unique(labels, return_inverse=True)
        if len(classes) < 2:
            raise InvalidDataError("y", found=f"1 class ({classes.tolist()[0]!r})", expected="at least 2 classes")
        reservoirs = p.reservoirs(seqs.n_features)
        features = sequence_features(reservoirs, seqs, p.representation, p.washout, noise_generator(p.seed))
        basis = ReadoutBasis.fit(features, one_hot(index, len(classes)), standardize=p.standardize)
        self.classes_ = classes
        self.n_features_in_ = seqs.n_features
        self.n_components_ = None if p.n_components is None else basis.n_components(p.n_components)
        self.reservoirs_ = reservoirs
        self.readout_ = basis.readout(p.n_components, p.ridge)
        self.params_ = p
        return self

    def _fitted(self) -> Params:
        """The parameters of the last fit (``set_params`` since then changes the next fit only)."""
        if not hasattr(self, "params_"):
            raise UsageError("this ESNClassifier is not fitted yet; call fit(X, y) first")
        return self.params_

    def _sequences(self, X: Any) -> Sequences:
        return as_sequences(X, n_features=self.n_features_in_)

    def decision_function(self, X: Any) -> FloatArray:
        """The ridge outputs (n, n_classes); each row sums to 1."""
        p = self._fitted()
        features = sequence_features(self.reservoirs_, self._sequences(X), p.representation, p.washout)
        return self.readout_.outputs(features)

    def predict_proba(self, X: Any) -> FloatArray:
        """(n, n_classes): the ridge outputs clipped at 0 and normalised to sum to 1."""
        return probabilities(self.decision_function(X))

    def predict(self, X: Any) -> npt.NDArray[Any]:
        outputs = self.decision_function(X)
        return np.asarray(self.classes_[np.argmax(outputs, axis=1)])

    def score(self, X: Any, y: Any) -> float:
        """Accuracy on ``(X, y)``."""
        pred = self.predict(X)
        return float(np.mean(pred == labels_of(y, len(pred))))

    # per step
    def predict_proba_per_step(self, X: Any, mode: str = "causal") -> list[FloatArray]:
        """One (T_i, n_classes) array per sequence: the class probabilities at every step.

        ``"causal"``: at step t the model has seen u(0..t) only, and its features are exactly the
        sequence features of that prefix (the backward pass rerun over u(t..0)), so the last row
        is ``predict_proba`` of the whole sequence. ``"aligned"`` (``representation="mean"``
        only): the index-aligned states at t (the backward pass having consumed u(T−1..t), the
        future) through the same readout; the mean of those outputs over the steps is the
        sequence's output when ``washout`` is 0.
        """
        p = self._fitted()
        if mode not in MODES:
            raise UsageError(f"mode: found {mode!r}, expected 'causal' or 'aligned'")
        if mode == "aligned" and p.representation == "last":
            raise UsageError(
                "mode='aligned' reads per-step states with the readout trained on sequence features, "
                "which for representation='last' are not per-step states; expected mode='causal', "
                "or a model with representation='mean'"
            )
        seqs = self._sequences(X)
        if mode == "causal":
            features = causal_features(self.reservoirs_, seqs, p.representation, p.washout)
        else:
            features = aligned_features(self.reservoirs_, seqs)
        proba = probabilities(self.readout_.outputs(features))
        return list(np.split(proba, np.cumsum(seqs.lengths)[:-1]))

    def predict_per_step(self, X: Any, mode: str = "causal") -> list[npt.NDArray[Any]]:
        """One label array (T_i,) per sequence: the most probable class at every step."""
        proba = self.predict_proba_per_step(X, mode)
        return [np.asarray(self.classes_[np.argmax(p, axis=1)]) for p in proba]

    def stepper(self) -> ESNStepper:
        """An online classifier fed one cue vector at a time (causal, like ``mode="causal"``)."""
        self._fitted()
        return ESNStepper(self)

    # files
    def save(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write the fitted model to ``path``, exactly that name (one ``.npz`` archive, written
        atomically); an existing file is refused unless ``overwrite``. Returns the path."""
        self._fitted()
        return _save(self, Path(path), overwrite=overwrite)

    @classmethod
    def load(cls, path: str | Path) -> Self:
        """A model written by :meth:`save`; it predicts exactly as the saved one did."""
        return _load(cls, Path(path))


class ESNStepper:
    """A fitted model fed one cue vector at a time: ``step(u)`` returns the class probabilities
    after that cue, equal to ``predict_proba_per_step(mode="causal")`` of the sequence so far.

    The forward state advances one step per cue; the backward pass of a bidirectional model is
    rerun over the reversed prefix at every step (t matrix–vector products at step t, so a
    100-step handover costs about 5,000 in all).
    """

    def __init__(self, model: ESNClassifier) -> None:
        p = model._fitted()
        self.classes_ = model.classes_
        self.n_features_in_ = model.n_features_in_
        self._reservoirs = model.reservoirs_
        self._readout = model.readout_
        self._representation = p.representation
        self._washout = p.washout
        self.reset()

    def reset(self) -> None:
        """Forget every cue (a new handover starts)."""
        self.t = 0
        n = self._reservoirs[0].n_units
        self._x = np.zeros(n)
        self._sum = np.zeros(n)
        self._cues = np.zeros((1, 64, self.n_features_in_))

    def step(self, u: npt.ArrayLike) -> FloatArray:
        """The class probabilities (n_classes,) after the cue vector ``u`` (d,)."""
        arr = np.asarray(u)
        if arr.shape != (self.n_features_in_,):
            raise InvalidDataError(
                f"cue at step {self.t}", found=f"shape {arr.shape}", expected=f"({self.n_features_in_},) as in fit"
            )
        if arr.dtype.kind not in "biuf":
            raise InvalidDataError(f"cue at step {self.t}", found=f"dtype {arr.dtype}", expected="numbers")
        cue = np.asarray(arr, dtype=np.float64)
        if not np.all(np.isfinite(cue)):
            raise InvalidDataError(f"cue at step {self.t}", found=f"{arr}", expected="finite values (no NaN or inf)")
        self._x = self._reservoirs[0].step(self._x, cue)
        if self.t >= self._washout:
            self._sum += self._x
        if self.t == self._cues.shape[1]:
            self._cues = np.concatenate([self._cues, np.zeros_like(self._cues)], axis=1)
        self._cues[0, self.t] = cue
        self.t += 1
        parts = [self._x]
        if self._representation == "mean" and self.t > self._washout:
            parts = [self._sum / (self.t - self._washout)]
        if len(self._reservoirs) > 1:
            parts.append(self._backward())
        outputs = self._readout.outputs(np.concatenate(parts)[None, :])
        return np.asarray(probabilities(outputs)[0], dtype=np.float64)

    def _backward(self) -> FloatArray:
        """The backward pass over the reversed prefix u(t−1..0), rerun from x = 0."""
        one = np.zeros(1, np.int64)
        run = self._reservoirs[1].run(
            self._cues,
            one,
            one + self.t - 1,
            one + self.t,
            backward=True,
            washout=self._washout if self._representation == "mean" else None,
        )
        out = run.final if self._representation == "last" else run.mean
        assert out is not None
        return np.asarray(out[0], dtype=np.float64)


# -- files ---------------------------------------------------------------------------------------
def _label_dtype(classes: npt.NDArray[Any]) -> np.dtype[Any]:
    if classes.dtype.kind in "iubfU":
        return classes.dtype
    values = classes.tolist()
    if all(isinstance(v, str) for v in values):
        return np.array(values).dtype
    if all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in values):
        return np.dtype(np.int64)
    raise UsageError(
        f"labels of dtype {classes.dtype} ({type(values[0]).__name__}) cannot be saved; "
        f"expected str, int, float or bool labels"
    )


def _save(model: ESNClassifier, path: Path, *, overwrite: bool) -> Path:
    if path.exists() and not overwrite:
        raise UsageError("file exists; expected a new path (pass overwrite=True to replace it)", path=path)
    if not path.parent.is_dir():
        raise MissingFileError("no such folder to save the model in", path=path.parent)
    p = model.params_
    dtype = _label_dtype(model.classes_)
    meta = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "params": {name: getattr(p, name) for name in PARAM_DEFAULTS},
        "classes": model.classes_.astype(dtype).tolist(),
        "label_dtype": dtype.str,
        "n_features_in": model.n_features_in_,
        "n_components": model.n_components_,
    }
    arrays: dict[str, npt.NDArray[Any]] = {"meta": np.array(json.dumps(meta))}
    for k, res in enumerate(model.reservoirs_):
        arrays[f"w_in_{k}"] = res.w_in
        arrays[f"w_{k}"] = res.w
    r = model.readout_
    arrays |= {
        "readout_mean": r.mean,
        "readout_scale": r.scale,
        "readout_coef": r.coef,
        "readout_intercept": r.intercept,
    }
    if r.components is not None:
        arrays["readout_components"] = r.components
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _load(cls: type[_M], path: Path) -> _M:
    if not path.is_file():
        raise MissingFileError("no such ESN model file", path=path)

    def corrupt(detail: str) -> CorruptFileError:
        return CorruptFileError(path, detail=detail)

    try:
        archive = np.load(path, allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):
            raise corrupt("a single .npy array, expected an .npz archive written by ESNClassifier.save")
        with archive:
            arrays = {name: archive[name] for name in archive.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise corrupt(f"not a readable .npz archive ({exc})") from None

    def array(name: str, shape: tuple[int, ...]) -> FloatArray:
        if name not in arrays:
            raise corrupt(f"missing array {name!r}, expected in a model written by ESNClassifier.save")
        a = arrays[name]
        if a.shape != shape or a.dtype != np.float64:
            raise corrupt(f"array {name!r} is {a.dtype} {a.shape}, expected float64 {shape}")
        if not np.all(np.isfinite(a)):
            raise corrupt(f"array {name!r} holds NaN or inf, expected finite weights")
        return np.asarray(a, dtype=np.float64)

    raw = arrays.get("meta")
    if raw is None or raw.shape != () or raw.dtype.kind != "U":
        raise corrupt("missing or malformed 'meta' (the JSON of the parameters and classes)")
    try:
        meta = json.loads(str(raw[()]))
    except json.JSONDecodeError as exc:
        raise corrupt(f"'meta' is not JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise corrupt(f"format {found!r}, expected {FORMAT!r}")
    version = meta.get("version")
    if isinstance(version, int) and not isinstance(version, bool) and version > FORMAT_VERSION:
        raise UnsupportedVersionError(path, found=str(version), supported=str(FORMAT_VERSION))
    if version != FORMAT_VERSION:
        raise corrupt(f"format version {version!r}, expected {FORMAT_VERSION}")
    try:
        p = Params.check(meta["params"])
        dtype = np.dtype(meta["label_dtype"])
        if dtype.kind not in "iubfU":
            raise ValueError(f"label dtype {dtype}")
        classes = np.array(meta["classes"], dtype=dtype)
        d = int(meta["n_features_in"])
        n_comp = meta["n_components"]
    except (UsageError, KeyError, TypeError, ValueError) as exc:
        raise corrupt(f"'meta' does not describe a model ({exc})") from None
    if classes.ndim != 1 or len(classes) < 2 or not np.array_equal(classes, np.unique(classes)):
        raise corrupt(f"classes {meta['classes']!r}, expected at least 2 distinct labels in sorted order")
    if d < 1 or (n_comp is None) != (p.n_components is None) or (n_comp is not None and n_comp < 0):
        raise corrupt(f"n_features_in={d}, n_components={n_comp!r} do not fit the parameters")

    n, m = p.n_units, p.n_units * (2 if p.bidirectional else 1)
    reservoirs = tuple(
        Reservoir(array(f"w_in_{k}", (n, 1 + d)), array(f"w_{k}", (n, n)), p.leak, p.noise)
        for k in range(2 if p.bidirectional else 1)
    )
    n_classes = len(classes)
    readout = Readout(
        array("readout_mean", (m,)),
        array("readout_scale", (m,)),
        None if n_comp is None else array("readout_components", (m, n_comp)),
        array("readout_coef", (m if n_comp is None else n_comp, n_classes)),
        array("readout_intercept", (n_classes,)),
    )
    model = cls(**{name: getattr(p, name) for name in PARAM_DEFAULTS})
    model.classes_ = classes
    model.n_features_in_ = d
    model.n_components_ = n_comp
    model.reservoirs_ = reservoirs
    model.readout_ = readout
    model.params_ = p
    return model

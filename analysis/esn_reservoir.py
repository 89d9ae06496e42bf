"""The untrained half of the Echo State Network: random reservoirs and their states, batched.

A reservoir is ``x(t) = (1 − a)·x(t−1) + a·tanh(W_in·[1; u(t)] + W·x(t−1))`` with ``x(−1) = 0``
(paper 000, Eq. 1, with a leak rate ``a``; ``a = 1`` is the paper's form), plus
``ε·N(0, 1)`` added to the state after each update when a noise generator is given (training
only). ``W_in`` is dense, uniform in [−ω, ω], its first column the bias; ``W`` has exactly
``round(β·N²)`` nonzero entries, standard normal, rescaled so that its largest |eigenvalue| is ρ.

Every sequence of a batch advances at once: inputs are zero-padded to the longest sequence,
rows are ordered by length so that the rows still running at step ``s`` are a leading block,
and a row's state stops changing after its last step. The same loop runs a pass forward, a
pass over each reversed sequence, and the reversed pass over every prefix of every sequence
(the causal per-step features of a bidirectional model).

The estimator's hyperparameters, checked, are :class:`gazelog.analysis.esn_params.Params`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import sparse

from gazelog.errors import InvalidDataError, UsageError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Up to this many units the spectral radius comes from LAPACK on the dense matrix; above, from
#: ARPACK on the sparse one. ARPACK asked for one eigenvalue was seen to return the wrong one for
#: random matrices (their eigenvalues crowd the edge of a disc), so it is asked for six, to a
#: relative tolerance of 1e-10: that matched LAPACK to 5e-12 on 282 random reservoirs (N 65-800,
#: 1-30 % nonzero; at full tolerance to 2e-13 on 330 of up to 1500 units). Above 150 units it is
#: 2-4x faster and, being mostly single-threaded, does not slow down when other processes load
#: the cores (LAPACK's multi-threaded eigensolver was seen to take 5x longer then).
DENSE_EIG_MAX = 150
_ARPACK_K = 6
_ARPACK_NCV = 40
_ARPACK_TOL = 1e-10
#: Up to this fraction of nonzero recurrent weights the state update uses a sparse product.
_SPARSE_MAX = 0.3
#: Matrix products between these many multiply-adds go through einsum's own loop, not BLAS.
#: OpenBLAS runs smaller products on one thread and splits bigger ones over all cores, and split
#: products of this middling size (the readout's: tens of rows by hundreds of features) were seen
#: to take 100x longer when other processes load the cores; einsum stays on one thread.
_ONE_THREAD_BLAS = 65536 * 4
_SMALL_PRODUCT = 4_000_000


# -- input sequences ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Sequences:
    """A batch of sequences: ``padded`` (n, T_max, d), zeros after each sequence's ``lengths``."""

    padded: FloatArray
    lengths: IntArray

    @property
    def n(self) -> int:
        return int(self.padded.shape[0])

    @property
    def n_features(self) -> int:
        return int(self.padded.shape[2])


def _numeric(a: npt.NDArray[Any], where: str) -> FloatArray:
    if a.dtype.kind not in "biuf":
        raise InvalidDataError(where, found=f"non-numeric values (dtype {a.dtype})", expected="numbers")
    return np.asarray(a, dtype=np.float64)


def _check_finite(padded: FloatArray) -> None:
    bad = np.argwhere(~np.isfinite(padded))
    if len(bad):
        i, t, j = (int(v) for v in bad[0])
        raise InvalidDataError(
            f"sequence {i}, step {t}", found=f"{padded[i, t, j]}", expected="finite values (no NaN or inf)"
        )


def as_sequences(X: Any, *, n_features: int | None = None) -> Sequences:
    """``X`` (a list of (T_i, d) arrays, or an (n, T, d) array) checked and padded.

    ``n_features`` is the count a fitted model expects; without it every sequence must have the
    first sequence's count.
    """
    against = "as in fit" if n_features is not None else "as in sequence 0"
    if isinstance(X, np.ndarray):
        if X.ndim != 3:
            raise InvalidDataError(
                "X",
                found=f"a {X.ndim}-D array of shape {X.shape}",
                expected="a list of (T, d) arrays or an (n, T, d) array",
            )
        arrays: list[FloatArray] = list(_numeric(X, "X"))
    elif isinstance(X, (str, bytes)) or not isinstance(X, Sequence):
        raise InvalidDataError("X", found=type(X).__name__, expected="a list of (T, d) arrays or an (n, T, d) array")
    else:
        arrays = []
        for i, seq in enumerate(X):
            try:
                a = np.asarray(seq)
            except ValueError:
                raise InvalidDataError(
                    f"sequence {i}", found="rows of different lengths", expected="a (T, d) array"
                ) from None
            if a.ndim != 2:
                raise InvalidDataError(f"sequence {i}", found=f"shape {a.shape}", expected="a (T, d) array")
            arrays.append(_numeric(a, f"sequence {i}"))
    if not arrays:
        raise InvalidDataError("X", found="no sequences", expected="at least one (T, d) sequence")
    d = arrays[0].shape[1] if n_features is None else n_features
    for i, a in enumerate(arrays):
        if a.shape[0] == 0:
            raise InvalidDataError(f"sequence {i}", found="0 steps", expected="at least 1 step")
        if a.shape[1] != d:
            raise InvalidDataError(f"sequence {i}", found=f"{a.shape[1]} features", expected=f"{d} ({against})")
    if d == 0:
        raise InvalidDataError("sequence 0", found="0 features", expected="at least 1 feature")
    lengths = np.array([a.shape[0] for a in arrays], dtype=np.int64)
    if isinstance(X, np.ndarray):
        padded = np.array(X, dtype=np.float64)
    else:
        padded = np.zeros((len(arrays), int(lengths.max()), d))
        for i, a in enumerate(arrays):
            padded[i, : a.shape[0]] = a
    _check_finite(padded)
    return Sequences(padded, lengths)


def dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a @ b`` for 2-D arrays, by einsum at middling sizes (see :data:`_SMALL_PRODUCT`)."""
    if _ONE_THREAD_BLAS < a.shape[0] * a.shape[1] * b.shape[1] <= _SMALL_PRODUCT:
        return np.asarray(np.einsum("ij,jk->ik", a, b), dtype=np.float64)
    return np.asarray(a @ b, dtype=np.float64)


# -- reservoir weights ---------------------------------------------------------------------------
def spectral_radius(w: FloatArray, *, dense_max: int = DENSE_EIG_MAX) -> float:
    """Largest |eigenvalue| of the square matrix ``w``."""
    n = w.shape[0]
    if n > dense_max:
        from scipy.sparse.linalg import ArpackNoConvergence, eigs

        try:
            # A fixed start vector: ARPACK's own random one comes from a generator that persists
            # between calls, which would make the radius (so the model) differ in the last bits.
            vals = eigs(
                sparse.csr_matrix(w),
                k=_ARPACK_K,
                ncv=min(n - 1, _ARPACK_NCV),
                which="LM",
                tol=_ARPACK_TOL,
                v0=np.ones(n),
                return_eigenvectors=False,
            )
            return float(np.max(np.abs(vals)))
        except ArpackNoConvergence:
            pass
    return float(np.max(np.abs(np.linalg.eigvals(w))))


def unit_reservoir(n_units: int, sparsity: float, rng: np.random.Generator) -> FloatArray:
    """A recurrent matrix with ``round(sparsity·N²)`` (at least 1) normal nonzeros and spectral radius 1."""
    size = n_units * n_units
    k = max(1, round(sparsity * size))
    flat = np.zeros(size)
    flat[rng.choice(size, size=k, replace=False)] = rng.standard_normal(k)
    w = flat.reshape(n_units, n_units)
    radius = spectral_radius(w)
    if not radius > 1e-12 * max(1.0, float(np.abs(w).max())):
        raise UsageError(
            f"the reservoir drawn for n_units={n_units}, sparsity={sparsity} is nilpotent (spectral radius 0), "
            f"so it cannot be rescaled; expected more nonzero weights (raise sparsity or n_units)"
        )
    return w / radius


def reservoir_matrix(n_units: int, spectral_radius: float, sparsity: float, rng: np.random.Generator) -> FloatArray:
    """A random sparse recurrent matrix (N, N): ``sparsity`` is the fraction of nonzero weights, and
    its largest |eigenvalue| is ``spectral_radius``."""
    return spectral_radius * unit_reservoir(n_units, sparsity, rng)


def unit_input_weights(n_units: int, n_inputs: int, rng: np.random.Generator) -> FloatArray:
    """(N, 1 + d) uniform in [−1, 1]; column 0 is the bias."""
    return rng.uniform(-1.0, 1.0, size=(n_units, 1 + n_inputs))


# -- states ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Run:
    """One batched pass: per row, the last state, the mean state after the washout, and (when
    asked) every state, (rows, steps, N), zero after the row's end."""

    final: FloatArray
    mean: FloatArray | None
    states: FloatArray | None


@dataclass(frozen=True, eq=False)
class Reservoir:
    """One reservoir: ``w_in`` (N, 1 + d) with the bias in column 0, ``w`` (N, N), the leak rate
    and the std of the training noise."""

    w_in: FloatArray
    w: FloatArray
    leak: float = 1.0
    noise: float = 0.0

    @property
    def n_units(self) -> int:
        return int(self.w.shape[0])

    @property
    def n_inputs(self) -> int:
        return int(self.w_in.shape[1]) - 1

    def drive(self, u: FloatArray) -> FloatArray:
        """``W_in·[1; u]`` of one input vector (d,): (N,)."""
        return np.asarray(self.w_in[:, 1:] @ u + self.w_in[:, 0], dtype=np.float64)

    def step(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """The state (N,) after input ``u`` (d,) from state ``x`` (N,), without noise."""
        act = np.tanh(self.drive(u) + self.w @ x)
        return act if self.leak == 1.0 else (1.0 - self.leak) * x + self.leak * act

    @functools.cached_property
    def recurrent(self) -> Any:
        """``W`` as the operand of the state update: CSR when sparse enough to beat a dense
        product (scipy's sparse product is also single-threaded, so it does not slow down when
        other processes load the cores), else the dense matrix."""
        if np.count_nonzero(self.w) <= _SPARSE_MAX * self.w.size:
            return sparse.csr_matrix(self.w)
        return self.w

    def run(
        self,
        inputs: FloatArray,
        seq: IntArray,
        start: IntArray,
        length: IntArray,
        *,
        backward: bool = False,
        washout: int | None = None,
        keep: bool = False,
        noise_rng: np.random.Generator | None = None,
    ) -> Run:
        """Run rows through the reservoir: row r reads ``inputs[seq[r], start[r] ± s]`` for
        ``s < length[r]`` (minus when ``backward``). ``washout`` asks for the mean of the states
        after the row's first ``washout`` steps (just the last state for a row no longer than
        that). Noise is added when ``noise_rng`` is given and the reservoir's ``noise`` > 0."""
        order = np.argsort(-length, kind="stable")
        r_seq, r_start, r_len = seq[order], start[order], length[order]
        rows, n = len(order), self.n_units
        steps = int(r_len[0]) if rows else 0
        # Rows still running at step s: those longer than s, a leading block once sorted.
        active = np.searchsorted(-r_len, -np.arange(steps), side="left")
        sign = -1 if backward else 1
        flat = np.ascontiguousarray(inputs).reshape(-1, inputs.shape[2])
        base = r_seq * inputs.shape[1] + r_start
        w, leak = self.recurrent, self.leak
        w_u, bias = np.ascontiguousarray(self.w_in[:, 1:]), self.w_in[:, :1]
        # The running states are held as (N, active rows), contiguous, so that W @ x is one
        # sparse (or dense) product with no copy; rows that end are moved out to `final`.
        x = np.zeros((n, rows))
        final = np.empty((rows, n))
        acc = np.zeros((n, rows)) if washout is not None else None
        kept = np.zeros((rows, steps, n)) if keep else None
        noisy = noise_rng is not None and self.noise > 0.0
        width = rows
        for s in range(steps):
            k = int(active[s])
            if k < width:
                final[k:width] = x[:, k:width].T
                x = np.ascontiguousarray(x[:, :k])
                width = k
            pre = np.asarray(w @ x)
            pre += dot(w_u, flat[base[:k] + sign * s].T)
            pre += bias
            np.tanh(pre, out=pre)
            if leak == 1.0:
                x = pre
            else:
                pre -= x
                pre *= leak
                x += pre
            if noisy:
                assert noise_rng is not None
                x += self.noise * noise_rng.standard_normal((k, n)).T
            if acc is not None and washout is not None and s >= washout:
                acc[:, :k] += x
            if kept is not None:
                kept[:k, s] = x.T
        final[:width] = x.T
        inverse = np.empty_like(order)
        inverse[order] = np.arange(rows)
        mean = None
        if acc is not None and washout is not None:
            past = (r_len > washout)[:, None]
            mean = np.where(past, acc.T / np.maximum(r_len - washout, 1)[:, None], final)[inverse]
        return Run(final[inverse], mean, None if kept is None else kept[inverse])

    def states(self, padded: FloatArray, lengths: IntArray, noise_rng: np.random.Generator | None = None) -> FloatArray:
        """Every forward state of every sequence, (n, T_max, N), zero after each sequence's end."""
        n = padded.shape[0]
        run = self.run(padded, np.arange(n), np.zeros(n, np.int64), lengths, keep=True, noise_rng=noise_rng)
        assert run.states is not None
        return run.states


def draw_reservoirs(
    *,
    n_units: int,
    spectral_radius: float,
    sparsity: float,
    input_scaling: float,
    leak: float,
    noise: float,
    n_inputs: int,
    seed: int,
    bidirectional: bool,
    cache: dict[tuple[Any, ...], tuple[FloatArray, FloatArray]] | None = None,
) -> tuple[Reservoir, ...]:
    """The forward (and backward) reservoir of a model with this ``seed``.

    Each direction draws from its own child of ``SeedSequence(seed)`` (forward: child 0,
    backward: child 1; child 2 is the training noise), so the backward weights are independent
    of the forward ones and a one-directional model has the same forward reservoir as the
    bidirectional one. ρ and ω only scale the draws, so models that differ in them share their
    random structure; ``cache`` keeps the unit-radius draws (the eigenvalue problem) between them.
    """
    children = np.random.SeedSequence(seed).spawn(3)
    out = []
    for direction in range(2 if bidirectional else 1):
        key = (n_units, sparsity, n_inputs, seed, direction)
        base = None if cache is None else cache.get(key)
        if base is None:
            rng = np.random.default_rng(children[direction])
            base = (unit_reservoir(n_units, sparsity, rng), unit_input_weights(n_units, n_inputs, rng))
            if cache is not None:
                cache[key] = base
        out.append(Reservoir(input_scaling * base[1], spectral_radius * base[0], leak, noise))
    return tuple(out)


def noise_generator(seed: int) -> np.random.Generator:
    """The generator of a model's training noise (child 2 of ``SeedSequence(seed)``)."""
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])


# -- features ------------------------------------------------------------------------------------
def _rows(seqs: Sequences) -> tuple[IntArray, IntArray]:
    """(sequence, prefix length) of every prefix, ordered by sequence then length."""
    seq = np.repeat(np.arange(seqs.n), seqs.lengths)
    ends = np.cumsum(seqs.lengths)
    prefix = np.arange(int(ends[-1])) - np.repeat(ends - seqs.lengths, seqs.lengths) + 1
    return seq.astype(np.int64), prefix.astype(np.int64)


def sequence_features(
    reservoirs: Sequence[Reservoir],
    seqs: Sequences,
    representation: str,
    washout: int,
    noise_rng: np.random.Generator | None = None,
) -> FloatArray:
    """One feature vector per sequence: per pass, the state after the whole (reversed) sequence
    (``"last"``) or the mean state after the washout (``"mean"``); passes concatenated."""
    idx = np.arange(seqs.n, dtype=np.int64)
    parts = []
    for k, res in enumerate(reservoirs):
        start = seqs.lengths - 1 if k else np.zeros(seqs.n, np.int64)
        run = res.run(
            seqs.padded,
            idx,
            start,
            seqs.lengths,
            backward=k == 1,
            washout=washout if representation == "mean" else None,
            noise_rng=noise_rng,
        )
        parts.append(run.final if representation == "last" else run.mean)
    return np.concatenate([p for p in parts if p is not None], axis=1)


def causal_features(reservoirs: Sequence[Reservoir], seqs: Sequences, representation: str, washout: int) -> FloatArray:
    """The sequence features of every prefix u(0..t) of every sequence, (Σ T_i, m), ordered by
    sequence then t. The backward pass is rerun over each reversed prefix u(t..0)."""
    seq, prefix = _rows(seqs)
    forward = reservoirs[0]
    idx = np.arange(seqs.n, dtype=np.int64)
    run = forward.run(seqs.padded, idx, np.zeros(seqs.n, np.int64), seqs.lengths, keep=True)
    assert run.states is not None
    states = run.states[seq, prefix - 1]
    if representation == "mean":
        csum = np.cumsum(run.states, axis=1)
        total = csum[seq, prefix - 1]
        if washout > 0:
            total = total - csum[seq, min(washout, csum.shape[1]) - 1]
        mean = total / np.maximum(prefix - washout, 1)[:, None]
        states = np.where((prefix > washout)[:, None], mean, states)
    parts = [states]
    if len(reservoirs) > 1:
        back = reservoirs[1]
        brun = back.run(
            seqs.padded,
            seq,
            prefix - 1,
            prefix,
            backward=True,
            washout=washout if representation == "mean" else None,
        )
        parts.append(brun.final if representation == "last" else brun.mean)  # type: ignore[arg-type]
    return np.concatenate(parts, axis=1)


def aligned_features(reservoirs: Sequence[Reservoir], seqs: Sequences) -> FloatArray:
    """The index-aligned states of every step, (Σ T_i, m): forward at t and the backward pass at
    t, having consumed u(T−1..t); ordered by sequence then t."""
    seq, prefix = _rows(seqs)
    t = prefix - 1
    idx = np.arange(seqs.n, dtype=np.int64)
    parts = []
    for k, res in enumerate(reservoirs):
        start = seqs.lengths - 1 if k else np.zeros(seqs.n, np.int64)
        run = res.run(seqs.padded, idx, start, seqs.lengths, backward=k == 1, keep=True)
        assert run.states is not None
        parts.append(run.states[seq, seqs.lengths[seq] - 1 - t] if k else run.states[seq, t])
    return np.concatenate(parts, axis=1)

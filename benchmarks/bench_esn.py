"""Paper 000's ESN classifier against reservoirpy, and the paper-size grid search (issue: ESN).

Targets on 2 cores: fit + predict ≥ 5× faster than reservoirpy at equal or better accuracy;
the paper-size grid (576 configurations × 3 folds, 52 sequences × 100 steps) ≤ 30 s.

* data: synthetic one-hot cue sequences (Cup, Other's Hand, Face) shaped like the handover
  cues: the cup first, then the other's hand, then the face, with the shares depending on
  the class (empty / half / full) and short glances at random cues; 52 sequences of 100
  steps from an explicit ``numpy.random.Generator``.
* ours: :class:`gazelog.analysis.esn.ESNClassifier` (bidirectional, ``representation="last"``,
  no PCA, no standardisation) and :func:`gazelog.analysis.esn.grid_search`.
* baseline, measured in the same run: reservoirpy 0.4 (the optional extra ``bench``), with the
  same settings, made bidirectional by hand: two ``Reservoir`` nodes (uniform dense input
  weights with a uniform bias in [−ω, ω], normal sparse recurrent weights at spectral radius
  ρ), the second fed the reversed sequences, their last states concatenated and read by a
  ``Ridge`` node. Both sides fit and predict each fold of a 3-fold split; the accuracy is
  the mean over the held-out folds.

A correctness check comes first: reservoirpy's states with our weights equal ours.

    /work/venv/bin/python benchmarks/bench_esn.py
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import _common as C
import numpy as np
import numpy.typing as npt

from gazelog.analysis.esn import ESNClassifier, grid_search, stratified_folds
from gazelog.analysis.esn_experiment import GRIDS
from gazelog.analysis.esn_params import Params
from gazelog.analysis.esn_reservoir import as_sequences, draw_reservoirs, sequence_features

FloatArray = npt.NDArray[np.float64]
CLASSES = ("empty", "half", "full")
STEPS = 100
PER_CLASS = (18, 17, 17)

#: The comparison's settings: last-state features need a long memory here (small leak).
CONFIGS: tuple[dict[str, Any], ...] = (
    {"n_units": 100, "spectral_radius": 0.9, "sparsity": 0.1, "input_scaling": 1.0, "leak": 0.2, "ridge": 1e-2},
    {"n_units": 300, "spectral_radius": 0.9, "sparsity": 0.1, "input_scaling": 0.3, "leak": 0.2, "ridge": 1e-1},
    {"n_units": 300, "spectral_radius": 1.2, "sparsity": 0.05, "input_scaling": 1.0, "leak": 0.1, "ridge": 1.0},
    {"n_units": 500, "spectral_radius": 0.5, "sparsity": 0.2, "input_scaling": 1.0, "leak": 0.3, "ridge": 1e-1},
)

#: The experiment's "paper" grid (gazelog analyze esn --grid paper).
PAPER_GRID = GRIDS["paper"]


def cue_sequences(rng: np.random.Generator) -> tuple[FloatArray, npt.NDArray[np.str_]]:
    """(52, 100, 3) one-hot cues and their classes: the cup's share grows and the face's shrinks
    from empty to full cups (paper 000, Figs. 3-4), with glances at random cues."""
    cup_mean, face_mean = (0.30, 0.40, 0.50), (0.35, 0.25, 0.15)
    X, y = [], []
    for k, n in enumerate(PER_CLASS):
        for _ in range(n):
            cup = float(np.clip(rng.normal(cup_mean[k], 0.1), 0.05, 0.9))
            face = float(np.clip(rng.normal(face_mean[k], 0.1), 0.0, 0.9 - cup))
            cues = np.ones(STEPS, dtype=np.int64)
            cues[: int(cup * STEPS)] = 0
            cues[int((1 - face) * STEPS) :] = 2
            for _ in range(rng.poisson(3)):
                t = int(rng.integers(0, STEPS))
                cues[t : t + int(rng.integers(1, 6))] = rng.integers(0, 3)
            X.append(np.eye(3)[cues])
            y.append(CLASSES[k])
    return np.array(X), np.array(y)


# -- reservoirpy ---------------------------------------------------------------------------------
class RpyBidirectional:
    """The bidirectional last-state ESN built from reservoirpy nodes."""

    def __init__(self, cfg: dict[str, Any], seed: int) -> None:
        from reservoirpy.mat_gen import normal, uniform
        from reservoirpy.nodes import Reservoir, Ridge

        w = cfg["input_scaling"]
        self.passes = [
            Reservoir(
                units=cfg["n_units"],
                lr=cfg["leak"],
                sr=cfg["spectral_radius"],
                input_scaling=w,
                input_connectivity=1.0,
                rc_connectivity=cfg["sparsity"],
                Win=uniform,
                W=normal,
                bias=uniform(low=-w, high=w),
                seed=seed + k,
            )
            for k in range(2)
        ]
        self.ridge = Ridge(ridge=cfg["ridge"])
        self.init_s = 0.0

    def features(self, X: FloatArray) -> FloatArray:
        parts = []
        for k, res in enumerate(self.passes):
            if getattr(res, "initialized", False):
                res.reset()  # every sequence starts from x = 0, as in ours
            else:
                t0 = time.perf_counter()
                res.initialize(X[0])  # the weights, with the spectral radius (ARPACK, k=1)
                self.init_s += time.perf_counter() - t0
            runs = res.run([x[::-1] if k else x for x in X])
            parts.append(np.array([r[-1] for r in runs]))
        return np.concatenate(parts, axis=1)

    def fit(self, X: FloatArray, y: npt.NDArray[np.str_]) -> RpyBidirectional:
        self.classes = np.unique(y)
        self.ridge.fit(self.features(X), (y[:, None] == self.classes[None, :]).astype(np.float64))
        return self

    def predict(self, X: FloatArray) -> npt.NDArray[np.str_]:
        out = np.asarray(self.ridge.run(self.features(X)))
        return np.asarray(self.classes[np.argmax(out, axis=1)])


def states_agree(X: FloatArray) -> float:
    """Largest |difference| between our last-state features and reservoirpy's with our weights."""
    from reservoirpy.nodes import Reservoir

    res = draw_reservoirs(
        n_units=200,
        spectral_radius=0.9,
        sparsity=0.1,
        input_scaling=1.0,
        leak=0.3,
        noise=0.0,
        n_inputs=3,
        seed=1,
        bidirectional=True,
    )
    ours = sequence_features(res, as_sequences(X), "last", 0)
    theirs = []
    for k, r in enumerate(res):
        node = Reservoir(W=r.w, Win=r.w_in[:, 1:], bias=r.w_in[:, 0], lr=r.leak)
        runs = node.run([x[::-1] if k else x for x in X])
        theirs.append(np.array([s[-1] for s in runs]))
    return float(np.max(np.abs(ours - np.concatenate(theirs, axis=1))))


# -- the runs ----------------------------------------------------------------------------------------
def compare(cfg: dict[str, Any], X: FloatArray, y: npt.NDArray[np.str_], seeds: range) -> dict[str, float]:
    """Fit + predict of both implementations on every fold of a 3-fold split per seed, one after
    the other (so both see the same load): total wall seconds, the part spent drawing the
    reservoirs (spectral radius included), and the mean held-out accuracy."""
    out = dict.fromkeys(("ours_s", "ours_init_s", "rpy_s", "rpy_init_s", "ours_acc", "rpy_acc", "folds"), 0.0)
    params = {**cfg, "representation": "last", "n_components": None, "standardize": False}
    for seed in seeds:
        for train, test in stratified_folds(y, 3, np.random.default_rng(seed)):
            t0 = time.perf_counter()
            clf = ESNClassifier(**params, seed=seed).fit(X[train], y[train])
            pred = clf.predict(X[test])
            out["ours_s"] += time.perf_counter() - t0
            out["ours_acc"] += float(np.mean(pred == y[test]))
            t0 = time.perf_counter()
            Params.check({**params, "seed": seed}).reservoirs(X.shape[2])
            out["ours_init_s"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            rpy = RpyBidirectional(cfg, 2 * seed).fit(X[train], y[train])
            pred = rpy.predict(X[test])
            out["rpy_s"] += time.perf_counter() - t0
            out["rpy_init_s"] += rpy.init_s
            out["rpy_acc"] += float(np.mean(pred == y[test]))
            out["folds"] += 1
    n = out["folds"]
    return {k: (v if k.endswith("_s") or k == "folds" else v / n) for k, v in out.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeat", type=int, default=3, help="seeds (3-fold splits) per configuration (default 3)")
    args = p.parse_args()
    X, y = cue_sequences(np.random.default_rng(args.seed))
    counts = ", ".join(f"{c} {n}" for c, n in zip(*np.unique(y, return_counts=True), strict=True))
    print(f"data: {len(X)} sequences × {STEPS} steps × 3 one-hot cues ({counts})")
    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, OPENBLAS_NUM_THREADS="
        f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}"
    )
    try:
        import reservoirpy

        rpy_version: str | None = reservoirpy.__version__
    except ImportError:
        rpy_version = None
        print("reservoirpy is not installed (pip install 'gazelog[bench]'): the comparison is skipped")

    rows = []
    if rpy_version is not None:
        diff = states_agree(X[:10])
        print(f"reservoirpy {rpy_version}: its states with our weights differ from ours by at most {diff:.1e}")
        seeds = range(args.seed, args.seed + args.repeat)
        for cfg in CONFIGS:
            r = compare(cfg, X, y, seeds)
            n = r["folds"]
            ratio = r["rpy_s"] / r["ours_s"]
            ours_rest = r["ours_s"] - r["ours_init_s"]
            rest = (r["rpy_s"] - r["rpy_init_s"]) / ours_rest if ours_rest > 0 else None
            ok = ratio >= 5.0 and r["ours_acc"] >= r["rpy_acc"] - 0.03
            rows.append(
                [
                    f"N={cfg['n_units']} ρ={cfg['spectral_radius']} β={cfg['sparsity']} ω={cfg['input_scaling']} "
                    f"a={cfg['leak']} λ={cfg['ridge']}",
                    f"{C.fmt_s(r['ours_s'] / n)} ({C.fmt_s(r['ours_init_s'] / n)})",
                    f"{C.fmt_s(r['rpy_s'] / n)} ({C.fmt_s(r['rpy_init_s'] / n)})",
                    C.fmt_ratio(ratio),
                    C.fmt_ratio(rest),
                    f"{r['ours_acc']:.3f}",
                    f"{r['rpy_acc']:.3f}",
                    C.verdict(bool(ok)),
                ]
            )
        C.print_table(
            f"fit + predict per fold (35 train / 17 test sequences), mean of {args.repeat} seeds × 3 folds; "
            "in brackets the part drawing the reservoirs",
            ["configuration", "ours", "reservoirpy", "speedup (≥ 5×)", "without drawing", "our acc", "rpy acc", ""],
            rows,
        )

    n_conf = int(np.prod([len(v) for v in PAPER_GRID.values()]))
    t0 = time.perf_counter()
    result = grid_search(X, y, PAPER_GRID, n_splits=3, n_repeats=1, seed=args.seed)
    grid_s = time.perf_counter() - t0
    big = {**PAPER_GRID, "n_units": (100, 300, 500)}
    n_big = int(np.prod([len(v) for v in big.values()]))
    t0 = time.perf_counter()
    grid_search(X, y, big, n_splits=3, n_repeats=1, seed=args.seed)
    big_s = time.perf_counter() - t0
    # Baseline: the same grid as one ESNClassifier fit + score per configuration and fold,
    # timed on a sample of the configurations and scaled up.
    sample = list(range(0, n_conf, n_conf // 24))[:24]
    t0 = time.perf_counter()
    for c in sample:
        params = result.rows[c].params
        for train, test in stratified_folds(y, 3, np.random.default_rng([args.seed, 0])):
            ESNClassifier(**params, seed=args.seed).fit(X[train], y[train]).score(X[test], y[test])
    naive_s = (time.perf_counter() - t0) * n_conf / len(sample)
    table = [
        [
            f"paper: {n_conf} configurations × 3 folds",
            C.fmt_s(grid_s),
            "≤ 30 s",
            f"{C.fmt_s(naive_s)} (an ESNClassifier fit per configuration and fold)",
            C.fmt_ratio(naive_s / grid_s),
            C.verdict(grid_s <= 30.0),
        ],
        [f"with N=500 too: {n_big} configurations × 3 folds", C.fmt_s(big_s), "-", "-", "-", C.verdict(None)],
    ]
    C.print_table(
        f"grid search, 3 folds, 1 repeat ({C.fmt_s(grid_s / (n_conf * 3))} per configuration and fold; "
        f"baseline: {len(sample)} configurations timed and scaled)",
        ["grid", "wall", "target", "baseline", "speedup", ""],
        table,
    )
    best = result.best
    print(
        f"best of the paper grid: test {best.test_mean:.3f} ± {best.test_std:.3f}, train {best.train_mean:.3f}; "
        f"{best.params}"
    )


if __name__ == "__main__":
    C.run(main)

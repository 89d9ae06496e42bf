"""The Echo State Network's hyperparameters: their defaults, and their checking.

:class:`Params` is :class:`gazelog.analysis.esn.ESNClassifier`'s arguments once checked (a bad
value is a :class:`UsageError` naming it, what was found and what was expected); it draws the
model's reservoirs (:func:`gazelog.analysis.esn_reservoir.draw_reservoirs`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gazelog.analysis.esn_reservoir import FloatArray, Reservoir, draw_reservoirs
from gazelog.errors import UsageError

#: The constructor arguments of :class:`gazelog.analysis.esn.ESNClassifier` and their defaults.
PARAM_DEFAULTS: dict[str, Any] = {
    "n_units": 300,
    "spectral_radius": 0.9,
    "sparsity": 0.1,
    "input_scaling": 1.0,
    "leak": 1.0,
    "noise": 0.0,
    "n_components": 20,
    "ridge": 1e-2,
    "bidirectional": True,
    "representation": "mean",
    "washout": 0,
    "standardize": False,
    "seed": 0,
}
REPRESENTATIONS = ("last", "mean")


def _int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < low:
        raise UsageError(f"ESNClassifier {name}: found {value!r}, expected an integer ≥ {low}")
    return int(value)


def _float(name: str, value: Any, low: float, high: float = math.inf, *, open_low: bool = False) -> float:
    ok = not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(float(value))
    v = float(value) if ok else math.nan
    if not (ok and (v > low if open_low else v >= low) and v <= high):
        lo = f"{'(' if open_low else '['}{low:g}"
        span = f"in {lo}, {high:g}]" if math.isfinite(high) else f"{'>' if open_low else '≥'} {low:g}"
        raise UsageError(f"ESNClassifier {name}: found {value!r}, expected a finite number {span}")
    return v


@dataclass(frozen=True)
class Params:
    """The estimator's hyperparameters, checked (:data:`PARAM_DEFAULTS` for their meaning)."""

    n_units: int
    spectral_radius: float
    sparsity: float
    input_scaling: float
    leak: float
    noise: float
    n_components: int | None
    ridge: float
    bidirectional: bool
    representation: str
    washout: int
    standardize: bool
    seed: int

    @classmethod
    def check(cls, given: Mapping[str, Any]) -> Params:
        """``given`` over the defaults, each value checked (:class:`UsageError` naming the first bad one)."""
        unknown = sorted(set(given) - set(PARAM_DEFAULTS))
        if unknown:
            raise UsageError(
                f"ESNClassifier has no parameter {unknown[0]!r}; expected one of {', '.join(PARAM_DEFAULTS)}"
            )
        p = {**PARAM_DEFAULTS, **given}
        for name in ("bidirectional", "standardize"):
            if not isinstance(p[name], (bool, np.bool_)):
                raise UsageError(f"ESNClassifier {name}: found {p[name]!r}, expected True or False")
        if not isinstance(p["representation"], str) or p["representation"] not in REPRESENTATIONS:
            raise UsageError(f"ESNClassifier representation: found {p['representation']!r}, expected 'last' or 'mean'")
        return cls(
            n_units=_int("n_units", p["n_units"], 1),
            spectral_radius=_float("spectral_radius", p["spectral_radius"], 0.0),
            sparsity=_float("sparsity", p["sparsity"], 0.0, 1.0, open_low=True),
            input_scaling=_float("input_scaling", p["input_scaling"], 0.0),
            leak=_float("leak", p["leak"], 0.0, 1.0, open_low=True),
            noise=_float("noise", p["noise"], 0.0),
            n_components=None if p["n_components"] is None else _int("n_components", p["n_components"], 1),
            ridge=_float("ridge", p["ridge"], 0.0),
            bidirectional=bool(p["bidirectional"]),
            representation=p["representation"],
            washout=_int("washout", p["washout"], 0),
            standardize=bool(p["standardize"]),
            seed=_int("seed", p["seed"], 0),
        )

    def reservoirs(
        self, n_inputs: int, cache: dict[tuple[Any, ...], tuple[FloatArray, FloatArray]] | None = None
    ) -> tuple[Reservoir, ...]:
        """The model's reservoirs for ``n_inputs`` input features (:func:`draw_reservoirs`)."""
        return draw_reservoirs(
            n_units=self.n_units,
            spectral_radius=self.spectral_radius,
            sparsity=self.sparsity,
            input_scaling=self.input_scaling,
            leak=self.leak,
            noise=self.noise,
            n_inputs=n_inputs,
            seed=self.seed,
            bidirectional=self.bidirectional,
            cache=cache,
        )

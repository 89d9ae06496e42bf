"""Agreement of two gaze-cue labellings of the same frames: Cohen's κ, confusion matrix, per-cue scores.

Two annotators (or an annotator and the automatic labeller) each give every world-video frame a
cue value (:class:`~gazelog.cues.GazeCue` ``.value``) or leave it unlabelled (``""``, ``None``
or a float NaN, as pandas reads an empty cell). Frames that either side left unlabelled are
left out and counted (``n_excluded``).

``b`` is the reference: a cue's recall is the share of the frames ``b`` gives that cue that
``a`` gives it too, its precision the share of the frames ``a`` gives the cue that ``b`` agrees
on. Results of several sessions are pooled by adding their confusion matrices and passing the
sum to :func:`agreement_from_confusion`::

    pooled = agreement_from_confusion(
        s1.confusion + s2.confusion, s1.cues, n_excluded=s1.n_excluded + s2.n_excluded
    )

κ is ``(p_o - p_e) / (1 - p_e)`` with ``p_o`` the observed and ``p_e`` the chance agreement
(the product of the two sides' cue shares, summed over the cues); it is computed from the
integer counts, so the degenerate case ``p_e == 1`` is detected exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.cues import GazeCue
from gazelog.errors import InvalidDataError

IntArray = npt.NDArray[np.int64]
#: One labelling: a cue value per frame (a GazeCue member is taken too), ``""``/``None``/NaN = unlabelled;
#: a list, or an array such as :func:`~gazelog.annotate.label_files.spans_to_frames` returns.
Labels = Sequence[str | GazeCue | float | None] | npt.NDArray[Any]

#: The default vocabulary: every cue, in Table I order.
ALL_CUES: tuple[GazeCue, ...] = tuple(GazeCue)


@dataclass(frozen=True)
class CueScore:
    """How well ``a`` matches the reference ``b`` on one cue.

    ``precision`` is NaN when ``a`` never gives the cue, ``recall`` when ``b`` never does, and
    ``f1`` (``2·both / (support_a + support_b)``, which equals the harmonic mean of the two
    whenever both are defined) only when neither does.
    """

    cue: GazeCue
    #: Frames (compared pairs) ``a`` gives this cue.
    support_a: int
    #: Frames ``b`` gives this cue.
    support_b: int
    precision: float
    recall: float
    f1: float

    def to_json(self) -> dict[str, Any]:
        """A JSON-safe dict (NaN becomes ``None``)."""
        return {
            "cue": self.cue.value,
            "display_name": self.cue.display_name,
            "support_a": self.support_a,
            "support_b": self.support_b,
            "precision": _json_float(self.precision),
            "recall": _json_float(self.recall),
            "f1": _json_float(self.f1),
        }


@dataclass(frozen=True, eq=False)
class Agreement:
    """Agreement of labelling ``a`` with the reference labelling ``b``.

    With no pair compared (``n == 0``) ``observed``, ``expected`` and ``kappa`` are NaN. When
    chance agreement is certain (``expected == 1``: both sides give every frame one and the
    same cue) κ is undefined (0/0); it is then taken as 1.0 if the observed agreement is
    perfect too and 0.0 otherwise. (Instances compare by identity: they hold an array.)
    """

    #: Pairs compared (both sides labelled).
    n: int
    #: Pairs left out because one side (or both) left the frame unlabelled.
    n_excluded: int
    #: Share of the compared pairs on which both sides agree.
    observed: float
    #: Agreement expected by chance from the two sides' cue shares.
    expected: float
    #: Cohen's κ.
    kappa: float
    #: The cues of the rows and columns of ``confusion`` and of ``per_cue``, in this order.
    cues: tuple[GazeCue, ...]
    #: ``confusion[i, j]``: pairs where ``a`` says ``cues[i]`` and ``b`` says ``cues[j]`` (read-only).
    confusion: IntArray
    per_cue: tuple[CueScore, ...]

    def to_json(self) -> dict[str, Any]:
        """A JSON-safe dict (plain ints, floats and lists; NaN becomes ``None``)."""
        return {
            "n": self.n,
            "n_excluded": self.n_excluded,
            "observed": _json_float(self.observed),
            "expected": _json_float(self.expected),
            "kappa": _json_float(self.kappa),
            "cues": [c.value for c in self.cues],
            "confusion": [[int(v) for v in row] for row in self.confusion.tolist()],
            "per_cue": [s.to_json() for s in self.per_cue],
        }


def agreement(
    a: Labels,
    b: Labels,
    *,
    cues: Sequence[GazeCue] = ALL_CUES,
) -> Agreement:
    """Agreement of the frame labels ``a`` with the reference labels ``b`` (equal lengths, frame by frame).

    Each entry is a cue's stored value (``"other_hand"``; a :class:`GazeCue` member is taken
    too) or ``""``/``None``/NaN for an unlabelled frame. A value that is not one of ``cues``
    raises :class:`~gazelog.errors.InvalidDataError` naming the side, the index and the value.
    """
    order = _check_cues(cues)
    a_list, b_list = list(a), list(b)
    if len(a_list) != len(b_list):
        raise InvalidDataError(
            "agreement(a, b)", found=f"{len(a_list)} and {len(b_list)} labels", expected="one label per frame in each"
        )
    code: dict[object, int] = {c.value: i for i, c in enumerate(order)}
    code.update({c: i for i, c in enumerate(order)})
    ia = _codes(a_list, code, "a", order)
    ib = _codes(b_list, code, "b", order)
    both = (ia >= 0) & (ib >= 0)
    k = len(order)
    flat = np.bincount(ia[both] * k + ib[both], minlength=k * k).astype(np.int64)
    return _from_counts(flat.reshape(k, k), order, int(len(a_list) - np.count_nonzero(both)))


def agreement_from_confusion(
    confusion: npt.ArrayLike,
    cues: Sequence[GazeCue] = ALL_CUES,
    *,
    n_excluded: int = 0,
) -> Agreement:
    """The :class:`Agreement` of a confusion matrix (rows ``a``, columns the reference ``b``, in ``cues`` order).

    Pool sessions by adding their ``confusion`` matrices (and their ``n_excluded``).
    """
    order = _check_cues(cues)
    arr = np.asarray(confusion)
    k = len(order)
    if arr.shape != (k, k):
        raise InvalidDataError(
            "confusion", found=f"shape {arr.shape}", expected=f"shape ({k}, {k}), one row and column per cue"
        )
    integral = arr.dtype.kind in "iu" or (
        arr.dtype.kind == "f" and bool(np.all(np.isfinite(arr))) and bool(np.all(arr == np.round(arr)))
    )
    if not integral:
        raise InvalidDataError("confusion", found=f"dtype {arr.dtype}", expected="integer counts")
    if np.any(arr < 0):
        i, j = (int(x) for x in np.argwhere(arr < 0)[0])
        raise InvalidDataError(f"confusion[{i}, {j}]", found=arr[i, j], expected="a count >= 0")
    if isinstance(n_excluded, bool) or not isinstance(n_excluded, int | np.integer) or n_excluded < 0:
        raise InvalidDataError("n_excluded", found=repr(n_excluded), expected="an int >= 0")
    return _from_counts(arr.astype(np.int64), order, int(n_excluded))


# -- helpers ------------------------------------------------------------------------------------------------
def _check_cues(cues: Sequence[GazeCue]) -> tuple[GazeCue, ...]:
    order = tuple(cues)
    if not order:
        raise InvalidDataError("cues", found="no cues", expected="at least one GazeCue")
    for i, c in enumerate(order):
        if not isinstance(c, GazeCue):
            raise InvalidDataError(f"cues[{i}]", found=repr(c), expected="a GazeCue member")
    if len(set(order)) != len(order):
        dupes = sorted({c.value for c in order if order.count(c) > 1})
        raise InvalidDataError("cues", found=f"repeated cues {dupes}", expected="each cue once")
    return order


def _codes(labels: list[Any], code: dict[object, int], side: str, order: tuple[GazeCue, ...]) -> IntArray:
    """Index into ``order`` of each label; -1 for an unlabelled frame."""
    out = np.empty(len(labels), dtype=np.int64)
    for i, v in enumerate(labels):
        if v is None or (isinstance(v, str) and v == "") or (isinstance(v, float) and math.isnan(v)):
            out[i] = -1
            continue
        try:
            out[i] = code[v]
        except (KeyError, TypeError):
            expected = "a cue value (" + ", ".join(c.value for c in order) + ") or '' / None for an unlabelled frame"
            raise InvalidDataError(f"{side}[{i}]", found=repr(v), expected=expected) from None
    return out


def _from_counts(confusion: IntArray, order: tuple[GazeCue, ...], n_excluded: int) -> Agreement:
    rows = [int(x) for x in confusion.sum(axis=1)]
    cols = [int(x) for x in confusion.sum(axis=0)]
    diag = [int(x) for x in np.diagonal(confusion)]
    n = sum(rows)
    agree = sum(diag)
    # Python ints: exact products however many frames.
    chance = sum(r * c for r, c in zip(rows, cols, strict=True))
    if n == 0:
        observed = expected = kappa = math.nan
    else:
        observed = agree / n
        expected = chance / (n * n)
        kappa = _kappa(agree, chance, n)
    scores = tuple(
        CueScore(
            cue=c,
            support_a=rows[i],
            support_b=cols[i],
            precision=diag[i] / rows[i] if rows[i] else math.nan,
            recall=diag[i] / cols[i] if cols[i] else math.nan,
            f1=2 * diag[i] / (rows[i] + cols[i]) if rows[i] + cols[i] else math.nan,
        )
        for i, c in enumerate(order)
    )
    frozen = confusion.copy()
    frozen.setflags(write=False)
    return Agreement(n, n_excluded, observed, expected, kappa, order, frozen, scores)


def _kappa(agree: int, chance: int, n: int) -> float:
    """κ = (p_o - p_e) / (1 - p_e) = (n·agree - chance) / (n² - chance), from counts (``chance`` = Σ rowᵢ·colᵢ)."""
    # p_e == 1 (κ = 0/0). From real counts that means both sides give every frame one and the same
    # cue, so p_o == 1 as well; the 0.0 is the rule for any other (inconsistent) input.
    if chance == n * n:
        return 1.0 if agree == n else 0.0
    return (agree * n - chance) / (n * n - chance)


def _json_float(v: float) -> float | None:
    return None if math.isnan(v) else float(v)

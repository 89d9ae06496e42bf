"""Inter-annotator agreement: Cohen's κ by hand, perfect and chance agreement, per-cue scores, pooling, bad input."""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gazelog.annotate.agreement import Agreement, CueScore, agreement, agreement_from_confusion
from gazelog.cues import GazeCue
from gazelog.errors import InvalidDataError

CUP, FACE, PUZZLE = GazeCue.CUP, GazeCue.FACE, GazeCue.PUZZLE


def pairs_from_matrix(matrix: list[list[int]], cues: tuple[GazeCue, ...]) -> tuple[list[str], list[str]]:
    """Label lists whose confusion matrix (rows a, columns b) is ``matrix``, in a shuffled order."""
    a: list[str] = []
    b: list[str] = []
    for i, row in enumerate(matrix):
        for j, count in enumerate(row):
            a += [cues[i].value] * count
            b += [cues[j].value] * count
    order = np.random.default_rng(3).permutation(len(a))
    return [a[k] for k in order], [b[k] for k in order]


def score(result: Agreement, cue: GazeCue) -> CueScore:
    return next(s for s in result.per_cue if s.cue is cue)


# -- hand-computed examples --------------------------------------------------------------------------------
def test_textbook_two_by_two() -> None:
    # The classic 50-item example (e.g. Wikipedia, "Cohen's kappa"): a and b agree "yes" on 20
    # and "no" on 15; a says yes / b no on 10, a no / b yes on 5. Here yes = cup, no = face:
    #   rows a, columns b:  [[20, 10], [5, 15]]
    #   p_o = (20 + 15) / 50 = 0.7
    #   a: cup 30, face 20; b: cup 25, face 25
    #   p_e = (30/50)(25/50) + (20/50)(25/50) = 0.3 + 0.2 = 0.5
    #   κ = (0.7 - 0.5) / (1 - 0.5) = 0.4
    a, b = pairs_from_matrix([[20, 10], [5, 15]], (CUP, FACE))
    r = agreement(a, b, cues=(CUP, FACE))
    assert (r.n, r.n_excluded) == (50, 0)
    assert r.observed == pytest.approx(0.7)
    assert r.expected == pytest.approx(0.5)
    assert r.kappa == pytest.approx(0.4)
    assert r.confusion.tolist() == [[20, 10], [5, 15]]
    assert r.confusion.dtype == np.int64
    # b is the reference. cup: a says cup 30 times, b agrees on 20 -> precision 20/30;
    # b says cup 25 times, a agrees on 20 -> recall 20/25; F1 = 2*20/(30+25) = 40/55.
    cup = score(r, CUP)
    assert (cup.support_a, cup.support_b) == (30, 25)
    assert cup.precision == pytest.approx(20 / 30)
    assert cup.recall == pytest.approx(20 / 25)
    assert cup.f1 == pytest.approx(40 / 55)
    face = score(r, FACE)
    assert (face.support_a, face.support_b) == (20, 25)
    assert face.precision == pytest.approx(15 / 20)
    assert face.recall == pytest.approx(15 / 25)
    assert face.f1 == pytest.approx(30 / 45)


def test_three_cues_with_unlabelled_frames() -> None:
    # rows a, columns b (cup, face, puzzle):
    #   cup    [10, 2,  3]   a: 15
    #   face   [ 1, 8,  0]   a:  9
    #   puzzle [ 4, 1, 11]   a: 16
    #   b:      15 11  14    n = 40, agreeing = 10 + 8 + 11 = 29
    #   p_o = 29/40 = 0.725
    #   p_e = (15*15 + 9*11 + 16*14) / 40² = (225 + 99 + 224) / 1600 = 548/1600 = 0.3425
    #   κ = (0.725 - 0.3425) / (1 - 0.3425) = 0.3825 / 0.6575 = 153/263 ≈ 0.581749
    matrix = [[10, 2, 3], [1, 8, 0], [4, 1, 11]]
    a, b = pairs_from_matrix(matrix, (CUP, FACE, PUZZLE))
    # Three more frames that one side (or both) left unlabelled: excluded and counted.
    r = agreement([*a, "", None, "face"], [*b, "cup", None, ""], cues=(CUP, FACE, PUZZLE))
    assert (r.n, r.n_excluded) == (40, 3)
    assert r.observed == pytest.approx(0.725)
    assert r.expected == pytest.approx(0.3425)
    assert r.kappa == pytest.approx(153 / 263)
    assert r.confusion.tolist() == matrix
    face = score(r, FACE)
    # a says face 9 times, b agrees on 8; b says face 11 times, a agrees on 8.
    assert (face.support_a, face.support_b) == (9, 11)
    assert face.precision == pytest.approx(8 / 9)
    assert face.recall == pytest.approx(8 / 11)
    assert face.f1 == pytest.approx(2 * (8 / 9) * (8 / 11) / (8 / 9 + 8 / 11))  # = 0.8
    puzzle = score(r, PUZZLE)
    assert puzzle.precision == pytest.approx(11 / 16)
    assert puzzle.recall == pytest.approx(11 / 14)


def test_rows_are_a_and_columns_are_b_in_cues_order() -> None:
    r = agreement(["cup", "cup", "face"], ["face", "face", "face"])
    cues = list(GazeCue)
    assert r.cues == tuple(GazeCue)
    assert r.confusion.shape == (9, 9)
    assert r.confusion[cues.index(CUP), cues.index(FACE)] == 2
    assert r.confusion[cues.index(FACE), cues.index(FACE)] == 1
    assert r.confusion.sum() == 3
    # With the order reversed the matrix follows it.
    r2 = agreement(["cup", "cup", "face"], ["face", "face", "face"], cues=(FACE, CUP))
    assert r2.confusion.tolist() == [[1, 0], [2, 0]]
    assert [s.cue for s in r2.per_cue] == [FACE, CUP]


def test_perfect_agreement() -> None:
    labels = ["cup", "face", "face", "no_gaze", "other_hand", "cup"]
    r = agreement(labels, list(labels))
    assert r.kappa == 1.0
    assert r.observed == 1.0
    assert r.expected == pytest.approx((2 * 2 + 2 * 2 + 1 + 1) / 36)
    for s in r.per_cue:
        if s.support_a:
            assert (s.precision, s.recall, s.f1) == (1.0, 1.0, 1.0)
        else:  # a cue nobody used: undefined, and null in JSON
            assert math.isnan(s.precision)
            assert math.isnan(s.recall)
            assert math.isnan(s.f1)
    absent = next(c for c in r.to_json()["per_cue"] if c["cue"] == "puzzle")
    assert absent == {
        "cue": "puzzle",
        "display_name": "Puzzle",
        "support_a": 0,
        "support_b": 0,
        "precision": None,
        "recall": None,
        "f1": None,
    }


def test_degenerate_chance_agreement_of_one() -> None:
    # Both give every frame the same single cue: p_e = 1, κ = 0/0, defined as 1.0 (p_o = 1).
    r = agreement(["cup"] * 5, ["cup"] * 5)
    assert (r.observed, r.expected, r.kappa) == (1.0, 1.0, 1.0)
    # Each side constant, but on different cues: p_e = 0 and κ = 0, no special case.
    r = agreement(["cup"] * 5, ["face"] * 5)
    assert (r.observed, r.expected, r.kappa) == (0.0, 0.0, 0.0)


def test_systematic_disagreement_is_negative() -> None:
    # p_o = 0, p_e = 0.5*0.5 + 0.5*0.5 = 0.5 -> κ = -0.5 / 0.5 = -1
    r = agreement(["cup", "face"] * 10, ["face", "cup"] * 10)
    assert r.kappa == pytest.approx(-1.0)


def test_nothing_compared() -> None:
    r = agreement(["", None, "cup"], [None, "face", ""])
    assert (r.n, r.n_excluded) == (0, 3)
    assert math.isnan(r.observed)
    assert math.isnan(r.expected)
    assert math.isnan(r.kappa)
    data = r.to_json()
    assert (data["observed"], data["expected"], data["kappa"]) == (None, None, None)
    r = agreement([], [])
    assert (r.n, r.n_excluded) == (0, 0)


@pytest.mark.parametrize("skew", [False, True])
def test_chance_level_agreement_is_near_zero(skew: bool) -> None:
    rng = np.random.default_rng(20240611)
    values = [c.value for c in GazeCue]
    p = np.array([0.4, 0.2, 0.1, 0.1, 0.05, 0.05, 0.04, 0.03, 0.03]) if skew else None
    a = rng.choice(values, size=20_000, p=p)
    b = rng.choice(values, size=20_000, p=p)
    r = agreement(a, b)  # numpy str arrays are taken as they are
    assert r.n == 20_000
    # Independent labels: p_o ≈ p_e, and κ's standard error here is about 0.004.
    assert abs(r.observed - r.expected) < 0.02
    assert abs(r.kappa) < 0.02


# -- inputs --------------------------------------------------------------------------------------------------
def test_members_numpy_strings_and_nan_are_accepted() -> None:
    a: list[str | GazeCue | float | None] = [GazeCue.CUP, np.str_("face"), float("nan"), "puzzle"]
    b: list[str | GazeCue | float | None] = ["cup", "face", "cup", np.float64("nan")]
    r = agreement(a, b)
    assert (r.n, r.n_excluded, r.kappa) == (2, 2, 1.0)


def test_unequal_lengths() -> None:
    with pytest.raises(InvalidDataError, match=r"found 2 and 3 labels, expected one label per frame"):
        agreement(["cup", "cup"], ["cup", "cup", "face"])


@pytest.mark.parametrize(
    ("a", "b", "where", "found"),
    [
        (["cup", "Cup"], ["cup", "cup"], "a[1]", "'Cup'"),  # display names are not stored values
        (["cup", "cup", "cup"], ["cup", "cup", "handover"], "b[2]", "'handover'"),
        (["cup", 4], ["cup", "cup"], "a[1]", "4"),
        (["cup", ["cup"]], ["cup", "cup"], "a[1]", "['cup']"),
    ],
)
def test_unknown_value_names_index_and_value(a: list[Any], b: list[Any], where: str, found: str) -> None:
    with pytest.raises(InvalidDataError) as exc:
        agreement(a, b)
    assert exc.value.where == where
    assert exc.value.found == found
    assert "a cue value (cup, own_hand" in exc.value.expected
    assert str(exc.value).startswith(f"{where}: found {found}, expected a cue value")


def test_value_outside_the_chosen_cues() -> None:
    with pytest.raises(InvalidDataError) as exc:
        agreement(["cup", "puzzle"], ["cup", "face"], cues=(CUP, FACE))
    assert (exc.value.where, exc.value.found) == ("a[1]", "'puzzle'")
    assert "a cue value (cup, face)" in exc.value.expected


@pytest.mark.parametrize(
    ("cues", "message"),
    [
        ((), "cues: found no cues, expected at least one GazeCue"),
        ((CUP, FACE, CUP), "cues: found repeated cues ['cup'], expected each cue once"),
        ((CUP, "face"), "cues[1]: found 'face', expected a GazeCue member"),
    ],
)
def test_bad_cues(cues: tuple[Any, ...], message: str) -> None:
    with pytest.raises(InvalidDataError) as exc:
        agreement(["cup"], ["cup"], cues=cues)
    assert str(exc.value) == message


# -- results -------------------------------------------------------------------------------------------------
def test_result_is_frozen_and_its_matrix_read_only() -> None:
    r = agreement(["cup"], ["cup"])
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.kappa = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        r.confusion[0, 0] = 5
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.per_cue[0].f1 = 0.0  # type: ignore[misc]


def test_to_json() -> None:
    a, b = pairs_from_matrix([[20, 10], [5, 15]], (CUP, FACE))
    data = agreement([*a, ""], [*b, "cup"], cues=(CUP, FACE)).to_json()
    assert json.loads(json.dumps(data, allow_nan=False)) == data
    assert list(data) == ["n", "n_excluded", "observed", "expected", "kappa", "cues", "confusion", "per_cue"]
    assert (data["n"], data["n_excluded"]) == (50, 1)
    assert data["kappa"] == pytest.approx(0.4)
    assert data["cues"] == ["cup", "face"]
    assert data["confusion"] == [[20, 10], [5, 15]]
    assert all(type(v) is int for row in data["confusion"] for v in row)
    assert data["per_cue"][0] == {
        "cue": "cup",
        "display_name": "Cup",
        "support_a": 30,
        "support_b": 25,
        "precision": pytest.approx(20 / 30),
        "recall": pytest.approx(0.8),
        "f1": pytest.approx(40 / 55),
    }
    other = agreement(["other_hand"], ["other_hand"]).to_json()
    assert next(c for c in other["per_cue"] if c["cue"] == "other_hand")["display_name"] == "Other's Hand"


def test_pooling_sessions_by_adding_confusion_matrices() -> None:
    rng = np.random.default_rng(5)
    values = [CUP.value, FACE.value, PUZZLE.value, ""]
    sessions = [(rng.choice(values, 300).tolist(), rng.choice(values, 300).tolist()) for _ in range(3)]
    cues = (CUP, FACE, PUZZLE)
    parts = [agreement(a, b, cues=cues) for a, b in sessions]
    pooled = agreement_from_confusion(
        sum(p.confusion for p in parts), cues, n_excluded=sum(p.n_excluded for p in parts)
    )
    whole = agreement([x for a, _ in sessions for x in a], [x for _, b in sessions for x in b], cues=cues)
    assert pooled.to_json() == whole.to_json()
    assert pooled.n == sum(p.n for p in parts)


def test_agreement_from_confusion_matches_textbook() -> None:
    r = agreement_from_confusion([[20, 10], [5, 15]], (CUP, FACE))
    assert r.kappa == pytest.approx(0.4)
    assert r.n_excluded == 0
    # Integral floats (a sum read back from JSON, say) are counts too.
    assert agreement_from_confusion(np.array([[20.0, 10.0], [5.0, 15.0]]), (CUP, FACE)).kappa == pytest.approx(0.4)


@pytest.mark.parametrize(
    ("matrix", "kwargs", "message"),
    [
        ([[1, 2], [3, 4]], {}, "confusion: found shape (2, 2), expected shape (9, 9)"),
        ([[1, -2], [3, 4]], {"cues": (CUP, FACE)}, "confusion[0, 1]: found -2, expected a count >= 0"),
        ([[1.5, 2], [3, 4]], {"cues": (CUP, FACE)}, "confusion: found dtype float64, expected integer counts"),
        ([["a", "b"], ["c", "d"]], {"cues": (CUP, FACE)}, "confusion: found dtype <U1, expected integer counts"),
        ([[1, 2], [3, 4]], {"cues": (CUP, FACE), "n_excluded": -1}, "n_excluded: found -1, expected an int >= 0"),
    ],
)
def test_bad_confusion(matrix: Any, kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(InvalidDataError) as exc:
        agreement_from_confusion(matrix, **kwargs)
    assert str(exc.value).startswith(message)


# -- properties and a cross-check -----------------------------------------------------------------------------
def reference_kappa(a: list[str], b: list[str]) -> float:
    """Cohen's κ straight from its definition, in floats."""
    cats = sorted(set(a) | set(b))
    n = len(a)
    po = sum(x == y for x, y in zip(a, b, strict=True)) / n
    pe = sum((a.count(c) / n) * (b.count(c) / n) for c in cats)
    return 1.0 if pe == 1 else (po - pe) / (1 - pe)


label_lists = st.integers(1, 60).flatmap(
    lambda n: st.tuples(
        st.lists(st.sampled_from(["cup", "face", "puzzle", "no_gaze"]), min_size=n, max_size=n),
        st.lists(st.sampled_from(["cup", "face", "puzzle", "no_gaze"]), min_size=n, max_size=n),
    )
)


@settings(max_examples=200, deadline=None)
@given(label_lists)
def test_properties(pair: tuple[list[str], list[str]]) -> None:
    a, b = pair
    ab, ba = agreement(a, b), agreement(b, a)
    assert ab.kappa == pytest.approx(reference_kappa(a, b), abs=1e-12)
    assert ab.kappa <= 1.0
    assert ab.kappa == pytest.approx(ba.kappa, abs=1e-12)  # κ is symmetric
    assert np.array_equal(ba.confusion, ab.confusion.T)
    for s, t in zip(ab.per_cue, ba.per_cue, strict=True):  # swapping the reference swaps P and R
        assert (s.support_a, s.support_b) == (t.support_b, t.support_a)
        assert s.precision == pytest.approx(t.recall, nan_ok=True)
        assert s.recall == pytest.approx(t.precision, nan_ok=True)


def test_matches_scikit_learn() -> None:
    metrics = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(11)
    values = [c.value for c in GazeCue]
    a = rng.choice(values, 2000).tolist()
    b = [x if rng.random() < 0.6 else str(rng.choice(values)) for x in a]
    r = agreement(a, b)
    assert r.kappa == pytest.approx(metrics.cohen_kappa_score(a, b))
    assert r.confusion.tolist() == metrics.confusion_matrix(a, b, labels=values).tolist()
    p, rec, f1, _ = metrics.precision_recall_fscore_support(b, a, labels=values, zero_division=np.nan)
    for s, pi, ri, fi in zip(r.per_cue, p, rec, f1, strict=True):
        assert s.precision == pytest.approx(pi, nan_ok=True)
        assert s.recall == pytest.approx(ri, nan_ok=True)
        assert s.f1 == pytest.approx(fi, nan_ok=True)

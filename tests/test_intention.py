"""Tests of gazelog.analysis.intention (paper 001, Algorithms 1-3, Eq. 1, Q1-Q2) on hand-built geometry."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from gazelog.analysis import intention as I
from gazelog.errors import InvalidDataError

T0 = 1_000_000_000
DT = 10_000_000  # 10 ms between samples: times below are k / 100 s
UP = (0.0, 0.0, 1.0)
FWD = (0.0, 1.0, 0.0)
# Three targets on the x axis, 0.3 m apart (midpoints at x = 0.15 and 0.45).
LINE = np.array([[0.0, 0, 0], [0.3, 0, 0], [0.6, 0, 0]])


def _t(k: int) -> int:
    return T0 + k * DT


def _trial(
    hand: npt.ArrayLike,
    origin: npt.ArrayLike = (0.0, -0.5, 0.3),
    gaze: npt.ArrayLike = (np.nan, np.nan, np.nan),
    fwd: npt.ArrayLike = FWD,
    up: npt.ArrayLike = UP,
) -> I.SampleArrays:
    """One trial with the given hand rows; the other vectors are constant rows unless given as (n, 3)."""
    h = np.asarray(hand, dtype=float)
    n = len(h)

    def rows(v: npt.ArrayLike) -> npt.NDArray[np.float64]:
        return np.broadcast_to(np.asarray(v, dtype=float), (n, 3)).copy()

    return I.SampleArrays(np.array([_t(k) for k in range(n)]), h, rows(origin), rows(gaze), rows(fwd), rows(up))


def _straight(x: npt.ArrayLike) -> npt.NDArray[np.float64]:
    x = np.asarray(x, dtype=float)
    return np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])


def _online(strategy: I.Strategy, arr: I.SampleArrays, start: int | None) -> list[int]:
    strategy.reset(start)
    return [I.NONE if (p := strategy.update(arr.sample(k))) is None else p for k in range(len(arr))]


# --- Algorithm 1 and 2 on a line -------------------------------------------------------------------------

# Hand x_k = 0.005 + 0.01 k, k = 0..59 (0.005 .. 0.595 m): never exactly on a midpoint.
#   nearest: x < 0.15 for k <= 14, 0.15 < x < 0.45 for k = 15..44, x > 0.45 for k >= 45.
STRAIGHT = _trial(_straight(0.005 + 0.01 * np.arange(60)))


def test_nearest_neighbour_switches_at_the_midpoints() -> None:
    det = I.run_strategy(I.NearestNeighbour(LINE), STRAIGHT, start=0)
    assert det.target.tolist() == [0] * 15 + [1] * 30 + [2] * 15
    assert det.changes() == [(_t(0), 0), (_t(15), 1), (_t(45), 2)]
    assert I.intermediate_points(det, 0, 2) == 1


def test_hand_threshold_switches_only_within_lambda_and_keeps_the_previous_in_between() -> None:
    # λd = 0.05: within of P0 for x < 0.05 (k <= 4), of P1 for 0.25 < x < 0.35 (k = 25..34),
    # of P2 for x > 0.55 (k >= 55). In between (k = 5..24 and 35..54) the previous point is kept.
    det = I.run_strategy(I.HandThreshold(LINE, lambda_d_m=0.05), STRAIGHT, start=0)
    assert det.target.tolist() == [0] * 25 + [1] * 30 + [2] * 5
    assert det.changes() == [(_t(0), 0), (_t(25), 1), (_t(55), 2)]


# A V-shaped path x_k = 0.01 k (k = 0..60), y = 0.1 - |x - 0.3| / 3, passing at best
# sqrt(0.03² + 0.09²) = 0.0949 m from P1 (minimum of a² + (0.1 - a/3)² at a = |x - 0.3| = 0.03).
# Distance to P2 on the last leg: (0.6 - x) sqrt(1 + 1/9) = 1.0541 (0.6 - x) < 0.05 <=> x > 0.5526: k >= 56.
_VX = 0.01 * np.arange(61)
V_PATH = _trial(np.column_stack([_VX, 0.1 - np.abs(_VX - 0.3) / 3, np.zeros_like(_VX)]))


def test_hand_threshold_has_no_intermediate_point_when_the_path_passes_further_than_lambda() -> None:
    det = I.run_strategy(I.HandThreshold(LINE, lambda_d_m=0.05), V_PATH, start=0)
    assert det.target.tolist() == [0] * 56 + [2] * 5
    assert I.intermediate_points(det, 0, 2) == 0
    assert I.detection_time_s(det, T0, 2) == pytest.approx(0.56)
    # The nearest neighbour on the same path does pass by P1 (0.1 m from the apex (0.3, 0.1), P0 0.32 m).
    nn = I.run_strategy(I.NearestNeighbour(LINE), V_PATH, start=0)
    assert [p for _, p in nn.changes()] == [0, 1, 2]
    assert I.intermediate_points(nn, 0, 2) == 1


# --- Algorithm 3 ----------------------------------------------------------------------------------------

# Targets 0.4 m apart (so λd = 0.15 circles do not touch); the eyes at E = (0.4, -0.6, 0.3) look at P2:
# g ∝ (0.4, 0.6, -0.3), |g| = sqrt(0.61). Angles: P2 0°; P1 - E = (0, 0.6, -0.3): cos = 0.45 / sqrt(0.61 * 0.45)
# = 0.859 -> 30.8°; P0 - E = (-0.4, 0.6, -0.3): cos = 0.29 / 0.61 = 0.475 -> 61.6°. In the frustum about +y:
# P2 at atan(0.4/0.6) = 33.7° horizontally and atan(0.3/0.6) = 26.6° vertically (< 54°).
WIDE = np.array([[0.0, 0, 0], [0.4, 0, 0], [0.8, 0, 0]])
EYE = np.array([0.4, -0.6, 0.3])


def test_gaze_cone_predicts_the_gazed_target_as_soon_as_the_hand_leaves_lambda() -> None:
    # Hand x_k = 0.005 + 0.01 k, k = 0..19: within 0.15 of P0 for k <= 14 (x = 0.145), out from k = 15 (0.155);
    # at k = 19 it is still 0.605 m from P2.
    arr = _trial(_straight(0.005 + 0.01 * np.arange(20)), origin=EYE, gaze=(WIDE[2] - EYE) / math.sqrt(0.61))
    det = I.run_strategy(I.GazeCone(WIDE), arr, start=0)
    assert det.target.tolist() == [0] * 15 + [2] * 5
    assert I.detection_time_s(det, T0, 2) == pytest.approx(0.15)
    assert np.degrees(math.acos(0.45 / math.sqrt(0.61 * 0.45))) == pytest.approx(30.8, abs=0.05)
    assert I.gaze_angles_deg(EYE, WIDE[2] - EYE, WIDE) == pytest.approx([61.6, 30.8, 0.0], abs=0.05)


def _dir(deg: float) -> tuple[float, float, float]:
    """Unit vector ``deg`` to the right of +y in the horizontal plane."""
    return (math.sin(math.radians(deg)), math.cos(math.radians(deg)), 0.0)


# Eyes at the origin looking along +y (up +z); the hand 1 m below, far from every target.
FAR_HAND = (0.0, 0.0, -1.0)
# A at 70° right (outside the 54° half-angle), B at 40° right, C behind the head.
SIDE = np.array([_dir(70), _dir(40), (0.0, -1.0, 0.0)])


def _one(gaze: tuple[float, float, float], hand: tuple[float, float, float] = FAR_HAND) -> I.Sample:
    return I.Sample(T0, np.array(hand), np.zeros(3), np.array(gaze), np.array(FWD), np.array(UP))


def test_targets_outside_the_frustum_are_never_chosen() -> None:
    assert I.in_view_frustum(_one(_dir(70)), SIDE).tolist() == [False, True, False]
    gc = I.GazeCone(SIDE)
    gc.reset(None)
    assert gc.update(_one((0.0, -1.0, 0.0))) is None  # gaze right at C, behind the head
    assert gc.update(_one(_dir(70))) == 1  # gaze right at A (0°), outside; B is 30° away, inside
    assert gc.update(_one((0.0, -1.0, 0.0))) == 1  # back to C: nothing to choose, B is kept
    # With a wider frustum (160° horizontally, half-angle 80°) A is chosen.
    wide = I.GazeCone(SIDE, fov_h_deg=160.0)
    wide.reset(None)
    assert wide.update(_one(_dir(70))) == 0


def test_alpha_limits_the_choice_and_keeps_the_previous_when_nothing_is_inside() -> None:
    # D at 20°, B at 40°; the gaze at 28°: D is 8° away, B 12°.
    pts = np.array([_dir(20), _dir(40), (0.0, 0.0, -1.5)])  # the third is 0.5 m below the hand
    picks = {}
    for alpha in (1.0, 5.0, 10.0, 15.0):
        gc = I.GazeCone(pts, alpha_deg=alpha)
        gc.reset(2)
        picks[alpha] = gc.update(_one(_dir(28)))
    assert picks == {1.0: 2, 5.0: 2, 10.0: 0, 15.0: 0}
    # The hand within λd of a point overrides the gaze (Case 1).
    gc = I.GazeCone(pts, alpha_deg=15.0)
    gc.reset(0)
    assert gc.update(_one(_dir(28), hand=(0.0, 0.0, -1.45))) == 2  # 0.05 m from the third point


def test_nan_gaze_keeps_the_previous_prediction() -> None:
    nan = (math.nan, math.nan, math.nan)
    gc = I.GazeCone(SIDE)
    gc.reset(1)
    assert gc.update(_one(nan)) == 1
    gc.reset(None)
    assert gc.update(_one(nan)) is None
    assert gc.update(_one(_dir(40))) == 1
    assert gc.update(_one(nan)) == 1


def test_eq1_angle_against_a_hand_computation() -> None:
    # Ray from the origin along +x: (1, 1, 0) has l = 1, L = 1 -> 45°; (√3, 1, 0): atan(1/√3) = 30°;
    # (0, 1, 0) has L = 0 and (-1, 1, 0) L < 0: behind the eyes, excluded (inf); (2, 0, 0) on the ray: 0°.
    pts = [(1, 1, 0), (math.sqrt(3), 1, 0), (0, 1, 0), (-1, 1, 0), (2, 0, 0)]
    expected = [45.0, 30.0, math.inf, math.inf, 0.0]
    assert I.gaze_angles_deg((0, 0, 0), (1, 0, 0), pts).tolist() == pytest.approx(expected)
    assert I.gaze_angles_deg((0, 0, 0), (2, 0, 0), pts).tolist() == pytest.approx(expected)  # not unit
    # From (1, 2, 3) along +z to (4, 6, 13): l = |(3, 4)| = 5, L = 10 -> atan(0.5) = 26.565°.
    assert I.gaze_angles_deg((1, 2, 3), (0, 0, 1), [(4, 6, 13)])[0] == pytest.approx(math.degrees(math.atan(0.5)))
    assert math.isinf(I.gaze_angles_deg((0, 0, 0), (math.nan,) * 3, [(1, 0, 0)])[0])


# --- Q1 and Q2 ------------------------------------------------------------------------------------------


def _det(targets: list[int]) -> I.Detections:
    return I.Detections(np.array([_t(k) for k in range(len(targets))]), np.array(targets))


def test_q1_q2_with_a_flip_back_and_a_final_run() -> None:
    det = _det([0, 0, 5, 5, 3, 5, 5])
    assert det.changes() == [(_t(0), 0), (_t(2), 5), (_t(4), 3), (_t(5), 5)]
    # The trial starts 2 samples before the first one; the final run of 5 starts at k = 5: 7 samples = 0.07 s.
    assert I.detection_time_s(det, T0 - 2 * DT, 5) == pytest.approx(0.07)
    assert I.intermediate_points(det, 0, 5) == 1  # only 3; 0 is the start, 5 the desired point


def test_q2_counts_each_visit() -> None:
    det = _det([0, 2, 0, 2, 0, 9, 9])
    assert I.intermediate_points(det, 0, 9) == 2
    assert I.detection_time_s(det, T0, 9) == pytest.approx(0.05)
    # Nothing predicted at first (NONE) is not a point; the whole trial on the desired point: Q1 at the first sample.
    assert I.intermediate_points(_det([-1, -1, 3, 7]), 0, 7) == 1
    assert I.detection_time_s(_det([7, 7]), T0 - DT, 7) == pytest.approx(0.01)


def test_q1_is_none_when_the_trial_does_not_end_on_the_desired_point() -> None:
    det = _det([0, 4, 9, 4])
    assert I.detection_time_s(det, T0, 9) is None
    assert I.intermediate_points(det, 0, 9) == 2  # no final detection: every change to 4 counts
    empty = _det([])
    assert empty.changes() == []
    assert I.detection_time_s(empty, T0, 9) is None
    assert I.intermediate_points(empty, 0, 9) == 0


# --- run_strategy equals the online interface -------------------------------------------------------------


def _random_trial(n: int, seed: int) -> tuple[npt.NDArray[np.float64], I.SampleArrays]:
    rng = np.random.default_rng(seed)
    # 16 balls on a 4 x 4 grid 0.2 m apart, 0.6 m in front of the eyes.
    gx, gz = np.meshgrid(np.arange(4) * 0.2 - 0.3, np.arange(4) * 0.2 - 0.3)
    targets = np.column_stack([gx.ravel(), np.full(16, 0.6), gz.ravel()])
    hand = np.cumsum(rng.normal(0, 0.02, (n, 3)), axis=0) + targets[0]
    gaze = targets[rng.integers(0, 16, n)] + rng.normal(0, 0.1, (n, 3))
    gaze[rng.random(n) < 0.1] = np.nan
    fwd = np.array(FWD) + rng.normal(0, 0.3, (n, 3))
    arr = _trial(hand, origin=(0.0, 0.0, 0.0), gaze=gaze, fwd=fwd / np.linalg.norm(fwd, axis=1, keepdims=True))
    return targets, arr


@pytest.mark.parametrize("chunk", [7, 1 << 15])
def test_run_strategy_equals_feeding_update(monkeypatch: pytest.MonkeyPatch, chunk: int) -> None:
    monkeypatch.setattr(I, "_CHUNK", chunk)
    targets, arr = _random_trial(300, seed=1)
    strategies: list[I.Strategy] = [
        I.NearestNeighbour(targets),
        I.HandThreshold(targets, 0.05),
        I.HandThreshold(targets, 0.3),
        I.GazeCone(targets),
        I.GazeCone(targets, lambda_d_m=0.05, alpha_deg=5.0, fov_h_deg=60.0, fov_v_deg=40.0),
    ]
    for s in strategies:
        det = I.run_strategy(s, arr, start=0)
        assert s.update(arr.sample(len(arr) - 1)) == det.target[-1]  # left where online feeding leaves it
        assert det.target.tolist() == _online(s, arr, 0), s.name
        seq = I.run_strategy(s, [arr.sample(k) for k in range(len(arr))], start=0)
        assert seq.target.tolist() == det.target.tolist()
        assert seq.t_ns.tolist() == arr.t_ns.tolist()
    assert len({p for _, p in I.run_strategy(strategies[3], arr, 0).changes()}) > 2  # the gaze did choose


class _Last:
    """A Strategy that is not one of the module's: run_strategy falls back to update()."""

    name = "last"

    def reset(self, current: int | None) -> None:
        self.current = current

    def update(self, s: I.Sample) -> int | None:
        self.current = None if s.t_ns < _t(2) else 7
        return self.current


def test_run_strategy_accepts_any_strategy() -> None:
    det = I.run_strategy(_Last(), STRAIGHT, start=0)
    assert det.changes() == [(_t(0), -1), (_t(2), 7)]
    assert I.run_strategy(I.GazeCone(LINE), [], start=1).changes() == []


@pytest.mark.parametrize("lam", [0.05, 0.10, 0.15, 0.20, 0.25, 0.30])
@pytest.mark.parametrize("alpha", [1, 5, 10, 15, 20, 25, 30, 60])
def test_the_paper_sweeps_are_constructor_arguments(lam: float, alpha: float) -> None:
    gc = I.GazeCone(LINE, lambda_d_m=lam, alpha_deg=alpha)
    assert (gc.lambda_d_m, gc.alpha_deg) == (lam, alpha)
    assert I.HandThreshold(LINE, lambda_d_m=lam).lambda_d_m == lam


def test_defaults_are_the_papers_section_4_values() -> None:
    gc = I.GazeCone(LINE)
    assert (gc.lambda_d_m, gc.alpha_deg, gc.fov_h_deg, gc.fov_v_deg) == (0.15, 60.0, 108.0, 108.0)
    assert I.HandThreshold(LINE).lambda_d_m == 0.15


def test_bad_shapes_and_values_raise_invalid_data() -> None:
    v = np.zeros(3)
    with pytest.raises(InvalidDataError, match=r"Sample\.hand_m"):
        I.Sample(0, np.zeros(2), v, v, v, v)
    with pytest.raises(InvalidDataError, match="targets"):
        I.NearestNeighbour(np.zeros(3))
    with pytest.raises(InvalidDataError, match="targets"):
        I.NearestNeighbour(np.zeros((0, 3)))
    with pytest.raises(InvalidDataError, match="gaze_dir"):
        I.SampleArrays(np.arange(2), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((2, 3)), v[None])
    with pytest.raises(InvalidDataError, match="Detections"):
        I.Detections(np.arange(3), np.arange(2))
    with pytest.raises(InvalidDataError, match="reset"):
        I.HandThreshold(LINE).reset(3)
    with pytest.raises(InvalidDataError, match="lambda_d_m"):
        I.HandThreshold(LINE, lambda_d_m=0.0)
    with pytest.raises(InvalidDataError, match="alpha_deg"):
        I.GazeCone(LINE, alpha_deg=200.0)
    with pytest.raises(InvalidDataError, match="points_m"):
        I.gaze_angles_deg(v, v, v)

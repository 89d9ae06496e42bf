"""Tests for gazelog.resample: validity rules, values, dtypes and errors."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gazelog.errors import InvalidDataError, UsageError
from gazelog.frames import rotation_angle_deg
from gazelog.resample import Interp, Resampled, common_clock, overlap_window, resample
from gazelog.timebase import NS_PER_S, TimeWindow

EPOCH_NS = 1_700_000_000_000_000_000
FAST = settings(max_examples=60, deadline=None)


def reference_valid(
    t_src: list[int], gap_rows: list[bool], t_dst: list[int], method: Interp, max_gap: int
) -> list[bool]:
    """The documented validity rules, written out sample by sample."""
    s = [t for t, g in zip(t_src, gap_rows, strict=True) if not g]
    out = []
    for t in t_dst:
        if not s:
            out.append(False)
        elif method in (Interp.LINEAR, Interp.SLERP):
            if t in s:
                out.append(True)
            elif s[0] < t < s[-1]:
                right = next(x for x in s if x > t)
                left = max(x for x in s if x < t)
                out.append(right - left <= max_gap)
            else:
                out.append(False)
        elif method is Interp.NEAREST:
            out.append(min(abs(t - x) for x in s) <= max_gap)
        else:
            before = [x for x in s if x <= t]
            out.append(bool(before) and t - before[-1] <= max_gap)
    return out


@FAST
@given(
    data=st.data(),
    method=st.sampled_from(list(Interp)),
    max_gap=st.integers(min_value=0, max_value=40),
)
def test_validity_matches_reference_rules(data: st.DataObject, method: Interp, max_gap: int) -> None:
    steps = data.draw(st.lists(st.integers(min_value=1, max_value=30), min_size=0, max_size=12))
    t_src = [100 + sum(steps[:i]) for i in range(len(steps))]
    gaps = data.draw(st.lists(st.booleans(), min_size=len(t_src), max_size=len(t_src)))
    t_dst = sorted(data.draw(st.lists(st.integers(min_value=50, max_value=500), max_size=25)))
    rng = np.random.default_rng(len(t_src))
    if method is Interp.SLERP:
        values = Rotation.random(len(t_src), rng=rng).as_quat().reshape(-1, 4)
    else:
        values = rng.normal(size=(len(t_src), 2))
    values[np.asarray(gaps, dtype=bool)] = np.nan
    res = resample(
        np.asarray(t_src, dtype=np.int64),
        values,
        np.asarray(t_dst, dtype=np.int64),
        method,
        max_gap_ns=max_gap,
    )
    expected = reference_valid(t_src, gaps, t_dst, method, max_gap)
    assert res.valid.tolist() == expected
    assert np.isnan(res.values[~res.valid]).all()
    assert np.isfinite(res.values[res.valid]).all()


@FAST
@given(
    slope=st.floats(min_value=-1e3, max_value=1e3, allow_nan=False),
    offset=st.floats(min_value=-1e3, max_value=1e3, allow_nan=False),
    seed=st.integers(min_value=0, max_value=2**32 - 1),
)
def test_linear_resample_of_linear_function_is_exact(slope: float, offset: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    t_src = EPOCH_NS + np.cumsum(rng.integers(1, 20_000_000, size=30))
    t_dst = np.sort(rng.integers(t_src[0], t_src[-1] + 1, size=50))

    def f(t: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        return offset + slope * (t - EPOCH_NS).astype(np.float64) / NS_PER_S

    values = np.column_stack([f(t_src), -2.0 * f(t_src)])
    res = resample(t_src, values, t_dst, Interp.LINEAR, max_gap_ns=20_000_000)
    assert res.valid.all()
    np.testing.assert_allclose(res.values[:, 0], f(t_dst), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(res.values[:, 1], -2.0 * f(t_dst), rtol=1e-12, atol=1e-9)


def test_linear_keeps_nanosecond_precision_near_epoch() -> None:
    res = resample([EPOCH_NS, EPOCH_NS + 2], [0.0, 2.0], [EPOCH_NS + 1], Interp.LINEAR, max_gap_ns=2)
    assert res.values.tolist() == [1.0]
    assert res.values.shape == (1,)


@pytest.mark.parametrize("method", [Interp.LINEAR, Interp.SLERP])
def test_interpolation_gap_of_exactly_max_gap_is_bridged(method: Interp) -> None:
    max_gap = 1000
    q = Rotation.from_rotvec([[0, 0, 0], [0, 0, 0.5], [0, 0, 1.0]]).as_quat()
    values = q if method is Interp.SLERP else np.array([0.0, 1.0, 2.0])
    # Gaps of exactly max_gap (bridged) and max_gap + 1 ns (not bridged).
    t_src = np.array([0, max_gap, 2 * max_gap + 1])
    t_dst = np.array([0, 500, 1000, 1001, 1500, 2000, 2001, 2002])
    res = resample(t_src, values, t_dst, method, max_gap_ns=max_gap)
    assert res.valid.tolist() == [True, True, True, False, False, False, True, False]
    if method is Interp.LINEAR:
        np.testing.assert_array_equal(res.values[:3], [0.0, 0.5, 1.0])
        assert res.values[6] == 2.0
    else:
        angles = rotation_angle_deg(np.tile([0, 0, 0, 1.0], (3, 1)), res.values[:3])
        np.testing.assert_allclose(angles, np.degrees([0, 0.25, 0.5]), atol=1e-9)


def test_nan_rows_are_gaps() -> None:
    t_src = np.array([0, 10, 20, 30])
    values = np.array([[0.0, 0.0], [1.0, np.nan], [2.0, 2.0], [3.0, 3.0]])
    res = resample(t_src, values, np.array([0, 5, 10, 20, 25]), Interp.LINEAR, max_gap_ns=15)
    # Dropping row 1 leaves a 20 ns gap between 0 and 20, longer than 15.
    assert res.valid.tolist() == [True, False, False, True, True]
    np.testing.assert_array_equal(res.values[[0, 3, 4]], [[0, 0], [2, 2], [2.5, 2.5]])
    assert np.isnan(res.values[1:3]).all()
    near = resample(t_src, values, np.array([10, 11]), Interp.NEAREST, max_gap_ns=15)
    # 10 is equidistant from 0 and 20: ties go to the earlier sample.
    np.testing.assert_array_equal(near.values, [[0, 0], [2, 2]])


def test_nearest_is_valid_on_both_sides_within_max_gap() -> None:
    t_src = np.array([100, 200])
    t_dst = np.array([89, 90, 110, 150, 189, 190, 210, 211])
    res = resample(t_src, np.array([1.0, 2.0]), t_dst, Interp.NEAREST, max_gap_ns=10)
    assert res.valid.tolist() == [False, True, True, False, False, True, True, False]
    np.testing.assert_array_equal(res.values[res.valid], [1.0, 1.0, 2.0, 2.0])


def test_previous_hold_expires_after_max_gap() -> None:
    t_src = np.array([0, 100])
    labels = np.array(["reach", "grasp"])
    t_dst = np.array([0, 30, 31, 99, 100, 130, 131])
    res = resample(t_src, labels, t_dst, Interp.PREVIOUS, max_gap_ns=30)
    assert res.valid.tolist() == [True, True, False, False, True, True, False]
    assert res.values.tolist() == ["reach", "reach", "", "", "grasp", "grasp", ""]
    res2 = resample(t_src, labels, t_dst, Interp.PREVIOUS, max_gap_ns=30, fill="no_label_at_all")
    # The string column widens so the fill is not truncated.
    assert res2.values[2] == "no_label_at_all"
    assert res2.values[0] == "reach"
    early = resample(t_src, labels, np.array([0, 1]), Interp.PREVIOUS, max_gap_ns=0)
    assert early.valid.tolist() == [True, False]


def test_non_float_fill_defaults_and_checks() -> None:
    t = np.array([0, 10])
    t_dst = np.array([0, 100])
    ints = resample(t, np.array([7, 8]), t_dst, Interp.NEAREST, max_gap_ns=5)
    assert ints.values.tolist() == [7, 0]
    assert ints.values.dtype == np.int64
    held = resample(t, np.array([7, 8]), t_dst, Interp.NEAREST, max_gap_ns=5, fill=-1)
    assert held.values.tolist() == [7, -1]
    flags = resample(t, np.array([True, True]), t_dst, Interp.NEAREST, max_gap_ns=5)
    assert flags.values.tolist() == [True, False]
    objs = resample(t, np.array([{"a": 1}, None], dtype=object), t_dst, Interp.PREVIOUS, max_gap_ns=5)
    assert objs.values.tolist() == [{"a": 1}, None]
    with pytest.raises(InvalidDataError, match="fill"):
        resample(t, np.array([7, 8]), t_dst, Interp.NEAREST, max_gap_ns=5, fill=1.5)
    with pytest.raises(InvalidDataError, match="fill"):
        resample(t, np.array([7, 8], dtype=np.uint8), t_dst, Interp.NEAREST, max_gap_ns=5, fill=-1)
    with pytest.raises(InvalidDataError, match="fill"):
        resample(t, np.array(["a", "b"]), t_dst, Interp.NEAREST, max_gap_ns=5, fill=3)
    with pytest.raises(UsageError, match="fill"):
        resample(t, np.array([1.0, 2.0]), t_dst, Interp.NEAREST, max_gap_ns=5, fill=0.0)


def test_object_nan_is_a_gap_but_none_is_a_value() -> None:
    t = np.array([0, 10, 20])
    labels = np.array(["a", float("nan"), None], dtype=object)
    res = resample(t, labels, np.array([0, 10, 20]), Interp.PREVIOUS, max_gap_ns=15)
    assert res.valid.tolist() == [True, True, True]
    assert res.values.tolist() == ["a", "a", None]


def test_float32_kept_by_nearest_and_widened_by_linear() -> None:
    v = np.array([1.0, 2.0], dtype=np.float32)
    assert resample([0, 10], v, [5], Interp.NEAREST, max_gap_ns=10).values.dtype == np.float32
    assert resample([0, 10], v, [5], Interp.LINEAR, max_gap_ns=10).values.dtype == np.float64


def test_slerp_resample_drops_nan_rows_and_names_bad_rows() -> None:
    q = Rotation.from_rotvec([[0, 0, 0], [0, 0, 3.0], [0, 0, 1.0]]).as_quat()
    q[1] = np.nan
    res = resample([0, 10, 20], q, [0, 10, 20], Interp.SLERP, max_gap_ns=20)
    assert res.valid.all()
    np.testing.assert_allclose(rotation_angle_deg(q[[0, 0, 0]], res.values), np.degrees([0, 0.5, 1.0]))
    q[1] = 0.0
    with pytest.raises(InvalidDataError, match=r"values\[1\]") as info:
        resample([0, 10, 20], q, [5], Interp.SLERP, max_gap_ns=20)
    assert "norm 0" in str(info.value)
    with pytest.raises(InvalidDataError, match="xyzw"):
        resample([0, 10], np.ones((2, 3)), [5], Interp.SLERP, max_gap_ns=20)


def test_no_source_samples_gives_all_invalid() -> None:
    for method in Interp:
        res = resample([0, 10], np.full((2, 4), np.nan), [0, 5], method, max_gap_ns=100)
        assert not res.valid.any()
        assert res.values.shape == (2, 4)
        assert np.isnan(res.values).all()
    empty = resample(
        np.array([], dtype=np.int64), np.array([], dtype="<U1"), [0], Interp.PREVIOUS, max_gap_ns=1
    )
    assert isinstance(empty, Resampled)
    assert empty.valid.tolist() == [False]
    assert empty.values.tolist() == [""]


def test_input_errors_name_the_offending_row() -> None:
    with pytest.raises(InvalidDataError, match=r"t_src_ns\[2\]"):
        resample([0, 10, 10], [1.0, 2.0, 3.0], [5], Interp.LINEAR, max_gap_ns=10)
    with pytest.raises(InvalidDataError, match=r"t_dst_ns\[1\]"):
        resample([0, 10], [1.0, 2.0], [5, 4], Interp.LINEAR, max_gap_ns=10)
    with pytest.raises(InvalidDataError, match="t_src_ns"):
        resample(np.array([0.0, 1.0]), [1.0, 2.0], [0], Interp.LINEAR, max_gap_ns=10)
    with pytest.raises(InvalidDataError, match="values"):
        resample([0, 10], [1.0, 2.0, 3.0], [5], Interp.LINEAR, max_gap_ns=10)
    with pytest.raises(InvalidDataError, match="LINEAR"):
        resample([0, 10], np.array([1, 2]), [5], Interp.LINEAR, max_gap_ns=10)
    with pytest.raises(InvalidDataError, match="max_gap_ns"):
        resample([0, 10], [1.0, 2.0], [5], Interp.LINEAR, max_gap_ns=-1)
    with pytest.raises(InvalidDataError, match="max_gap_ns"):
        resample([0, 10], [1.0, 2.0], [5], Interp.LINEAR, max_gap_ns=1.5)  # type: ignore[arg-type]
    with pytest.raises(UsageError):
        resample([0, 10], [1.0, 2.0], [5], "linear", max_gap_ns=10)  # type: ignore[arg-type]


def test_ten_minutes_at_120_hz_resample_with_gaps() -> None:
    rng = np.random.default_rng(3)
    n = 10 * 60 * 120
    t_src = EPOCH_NS + np.arange(n, dtype=np.int64) * (NS_PER_S // 120) + rng.integers(0, 1000, size=n)
    pos = rng.normal(size=(n, 3))
    pos[rng.random(n) < 0.01] = np.nan
    q = Rotation.random(n, rng=rng).as_quat()
    labels = rng.integers(0, 5, size=n)
    t_dst = common_clock(TimeWindow(int(t_src[0]), int(t_src[-1]) + 1), 100.0)
    lin = resample(t_src, pos, t_dst, Interp.LINEAR, max_gap_ns=20_000_000)
    sl = resample(t_src, q, t_dst, Interp.SLERP, max_gap_ns=20_000_000)
    prev = resample(t_src, labels, t_dst, Interp.PREVIOUS, max_gap_ns=20_000_000, fill=-1)
    assert lin.valid.mean() > 0.95
    assert sl.valid.all()
    assert (prev.values[prev.valid] >= 0).all()


def test_common_clock_and_overlap_window() -> None:
    ticks = common_clock(TimeWindow(EPOCH_NS, EPOCH_NS + NS_PER_S), 3.0)
    assert ticks.tolist() == [EPOCH_NS, EPOCH_NS + 333_333_333, EPOCH_NS + 666_666_667]
    assert ticks.dtype == np.int64
    with pytest.raises(InvalidDataError, match="rate_hz"):
        common_clock(TimeWindow(0, 10), 0.0)
    win = overlap_window([(10, 100), (50, 200), (0, 80)])
    assert win == TimeWindow(50, 81)
    assert win.contains(80)
    assert not win.contains(81)
    assert overlap_window([(5, 5)]) == TimeWindow(5, 6)
    with pytest.raises(InvalidDataError, match="overlap"):
        overlap_window([(0, 10), (11, 20)])
    with pytest.raises(InvalidDataError, match=r"spans\[1\]"):
        overlap_window([(0, 10), (20, 11)])
    with pytest.raises(InvalidDataError):
        overlap_window([])

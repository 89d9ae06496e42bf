"""Following an untracked cup: grasp, carry, hand over, put down (hand tracks built by hand)."""

from __future__ import annotations

import numpy as np
import pytest

from gazelog.annotate.carry import HandTrack, follow_object, rest_segments
from gazelog.annotate.scene_file import CarryParams, Surface
from gazelog.timebase import NS_PER_S

RATE_HZ = 120.0
T0 = 1_700_000_000 * NS_PER_S
TABLE = Surface("table", (0.0, 0.0, 0.75), (2.0, 2.0))
HALF_HEIGHT = 0.05
REST_CUP = (0.3, 0.0, 0.80)


def _grid(seconds: float) -> np.ndarray:
    return T0 + np.rint(np.arange(int(seconds * RATE_HZ)) * NS_PER_S / RATE_HZ).astype(np.int64)


def _path(t: np.ndarray, keys: list[tuple[float, tuple[float, float, float]]]) -> np.ndarray:
    """Piecewise minimum-jerk moves between key positions held between the key times."""
    s = (t - T0) / NS_PER_S
    out = np.empty((len(t), 3))
    times = [k[0] for k in keys]
    for i in range(len(t)):
        j = int(np.searchsorted(times, s[i], side="right")) - 1
        if j < 0:
            out[i] = keys[0][1]
        elif j >= len(keys) - 1:
            out[i] = keys[-1][1]
        else:
            (ta, pa), (tb, pb) = keys[j], keys[j + 1]
            u = (s[i] - ta) / (tb - ta)
            w = 10 * u**3 - 15 * u**4 + 6 * u**5
            out[i] = np.asarray(pa) + (np.asarray(pb) - np.asarray(pa)) * w
    return out


def _hold(p: tuple[float, float, float], a: float, b: float) -> list[tuple[float, tuple[float, float, float]]]:
    return [(a, p), (b, p)]


def test_rest_segments_ignore_millimetre_jitter() -> None:
    t = _grid(3.0)
    pos = _path(t, [*_hold((0, 0, 0.8), 0.0, 1.0), *_hold((0.4, 0, 0.8), 1.6, 3.0)])
    pos += np.random.default_rng(1).normal(scale=0.0005, size=pos.shape)
    segs = rest_segments(t, pos, CarryParams())
    assert len(segs) == 2
    (_, b0), (a1, _) = segs
    assert b0 / RATE_HZ == pytest.approx(1.0, abs=0.1)
    assert a1 / RATE_HZ == pytest.approx(1.6, abs=0.1)


def test_pick_carry_and_put_down() -> None:
    t = _grid(6.0)
    grasp = (0.25, 0.0, 0.80)  # 5 cm in front of the cup's centre
    place = (0.25, 0.40, 0.80)
    keys = [
        *_hold((0.0, 0.0, 0.8), 0.0, 1.0),
        *_hold(grasp, 1.6, 2.0),
        (2.5, (0.25, 0.2, 0.95)),
        *_hold(place, 3.0, 3.4),
        *_hold((0.0, 0.0, 0.8), 4.0, 6.0),
    ]
    hand = HandTrack("p1", _path(t, keys))
    track = follow_object(
        t,
        REST_CUP,
        base_below_centre_m=HALF_HEIGHT,
        hands=[hand],
        trials={"p1": [(t[0], t[-1])]},
        surfaces=[TABLE],
        params=CarryParams(),
    )
    assert len(track.stints) == 1
    st = track.stints[0]
    assert st.participant == "p1"
    assert st.released
    assert (st.start_ns - T0) / NS_PER_S == pytest.approx(2.0, abs=0.1)
    assert (st.stop_ns - T0) / NS_PER_S == pytest.approx(3.0, abs=0.1)
    assert st.release_m == pytest.approx((0.30, 0.40, 0.80), abs=0.005)
    # Before the grasp the cup stands still, while carried it keeps its 5 cm offset, after the release it stays.
    assert np.allclose(track.centre_m[: int(1.9 * RATE_HZ)], REST_CUP)
    mid = int(2.5 * RATE_HZ)
    assert track.centre_m[mid] == pytest.approx(hand.position_m[mid] + [0.05, 0.0, 0.0], abs=0.001)
    assert np.allclose(track.centre_m[int(3.5 * RATE_HZ) :], (0.30, 0.40, 0.80), atol=0.005)
    assert set(np.unique(track.carrier)) == {-1, 0}


def test_no_grasp_outside_the_trials_with_the_object() -> None:
    t = _grid(4.0)
    keys = [*_hold((0.0, 0.0, 0.8), 0.0, 1.0), *_hold((0.25, 0.0, 0.80), 1.6, 2.0), *_hold((0.25, 0.4, 0.8), 3.0, 4.0)]
    hand = HandTrack("p1", _path(t, keys))
    track = follow_object(
        t, REST_CUP, base_below_centre_m=HALF_HEIGHT, hands=[hand], trials={}, surfaces=[TABLE], params=CarryParams()
    )
    assert track.stints == ()
    assert np.allclose(track.centre_m, REST_CUP)


@pytest.mark.parametrize("giver_leaves_first", [True, False])
def test_handover_passes_the_cup_to_the_receiver(giver_leaves_first: bool) -> None:
    t = _grid(8.0)
    air_a = (0.45, 0.0, 1.00)  # giver holds the cup out in the air (its centre at x = 0.5)
    air_b = (0.55, 0.0, 1.00)  # receiver's hand on the far side
    end_a, end_b = (2.3, 2.4) if giver_leaves_first else (2.6, 2.3)
    giver = [
        *_hold((0.0, 0, 0.8), 0, 0.5),
        *_hold((0.25, 0, 0.80), 1.0, 1.3),
        *_hold(air_a, 1.9, end_a),
        *_hold((0.0, 0, 0.8), end_a + 0.6, 8),
    ]
    recv = [*_hold((1.0, 0, 0.8), 0, 1.4), *_hold(air_b, 2.0, end_b), *_hold((0.85, 0.3, 0.80), end_b + 0.8, 8)]
    hands = [HandTrack("p1", _path(t, giver)), HandTrack("p2", _path(t, recv))]
    whole = [(t[0], t[-1])]
    track = follow_object(
        t,
        REST_CUP,
        base_below_centre_m=HALF_HEIGHT,
        hands=hands,
        trials={"p1": whole, "p2": whole},
        surfaces=[TABLE],
        params=CarryParams(),
    )
    who = [(s.participant, s.released) for s in track.stints]
    assert who == [("p1", False), ("p2", True)]
    assert track.stints[1].release_m == pytest.approx((0.80, 0.30, 0.80), abs=0.005)
    # The giver's hand going home does not take the cup back.
    assert np.allclose(track.centre_m[-1], (0.80, 0.30, 0.80), atol=0.005)


def test_a_cup_put_down_is_not_picked_up_again_by_the_hand_still_on_it() -> None:
    t = _grid(6.0)
    place = (0.25, 0.40, 0.80)
    # After putting the cup down the hand rests on it twice (jitter splits the rest) before leaving.
    keys = [
        *_hold((0.0, 0, 0.8), 0, 1),
        *_hold((0.25, 0, 0.8), 1.6, 2.0),
        *_hold(place, 3.0, 3.3),
        (3.35, (0.25, 0.405, 0.8)),
        *_hold(place, 3.4, 3.7),
        *_hold((0, 0, 0.8), 4.3, 6),
    ]
    hand = HandTrack("p1", _path(t, keys))
    track = follow_object(
        t,
        REST_CUP,
        base_below_centre_m=HALF_HEIGHT,
        hands=[hand],
        trials={"p1": [(t[0], t[-1])]},
        surfaces=[TABLE],
        params=CarryParams(min_rest_s=0.05),
    )
    assert [s.released for s in track.stints] == [True]
    assert np.allclose(track.centre_m[-1], (0.30, 0.40, 0.80), atol=0.006)

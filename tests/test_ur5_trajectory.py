"""The synchronised trapezoid, the trajectory library and paper 001's goal-acceptance rule.

Every expected number is worked out by hand here from the closed forms (movej defaults:
v = 1.05 rad/s, a = 1.4 rad/s²). With the leading joint moving d rad, the move is triangular
when v²/a ≥ d (T = 2·sqrt(d/a)), else trapezoidal (T = d/v + v/a).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gazelog.analysis import ur5_params as P
from gazelog.analysis.ur5_trajectory import (
    MOVEJ_ACCELERATION_RAD_S2,
    MOVEJ_VELOCITY_RAD_S,
    READY,
    TrajectoryLibrary,
    simulate_goals,
    synchronised_trapezoid,
)
from gazelog.errors import InvalidDataError, NotFoundError

V, A = 1.05, 1.4
Q0 = np.zeros(6)
#: Leading joint 0 moves 1 rad: v²/a = 0.7875 < 1, trapezoidal.
Q_TRAP = np.array([1.0, -0.5, 0.25, 0.0, 0.1, -0.9])
T_TRAP = 1.0 / V + V / A  # 0.952381 + 0.75 = 1.702381 s
#: Leading joint 1 moves 0.5 rad: 0.7875 ≥ 0.5, triangular.
Q_TRI = np.array([0.2, 0.5, -0.3, 0.1, 0.0, 0.0])
T_TRI = 2.0 * math.sqrt(0.5 / A)  # 1.195229 s

#: Goals on joint 0 only: A = 0, B = 1, C = 2 rad.
GOALS = {name: np.array([x, 0.0, 0.0, 0.0, 0.0, 0.0]) for name, x in (("A", 0.0), ("B", 1.0), ("C", 2.0))}
T1 = 1.0 / V + V / A  # one radian: 1.702381 s
T2 = 2.0 / V + V / A  # two radians: 2.654762 s


@pytest.fixture(scope="module")
def library() -> TrajectoryLibrary:
    return TrajectoryLibrary.build(GOALS, ready=np.array([0.5, -1.0, 0.0, 0.0, 0.0, 0.0]))


# --- the trapezoid ---------------------------------------------------------------------------


def test_movej_defaults_within_joint_limits() -> None:
    assert MOVEJ_VELOCITY_RAD_S == (1.05,) * 6
    assert MOVEJ_ACCELERATION_RAD_S2 == (1.4,) * 6
    assert all(v <= lim for v, lim in zip(MOVEJ_VELOCITY_RAD_S, P.VELOCITY_LIMIT_RAD_S, strict=True))


@pytest.mark.parametrize(("q1", "duration"), [(Q_TRAP, T_TRAP), (Q_TRI, T_TRI)], ids=["trapezoid", "triangle"])
def test_duration_matches_closed_form(q1: np.ndarray, duration: float) -> None:
    assert synchronised_trapezoid(Q0, q1).duration_s == pytest.approx(duration, rel=1e-12)


def test_hand_values() -> None:
    assert abs(T_TRAP - 1.702381) < 1e-6
    assert abs(T_TRI - 1.195229) < 1e-6
    assert abs(T2 - 2.654762) < 1e-6


def test_per_joint_limits_pick_the_leading_axis() -> None:
    # Joint 1 moves 0.5 rad but may only do 0.1 rad/s: 0.5/0.1 = 5 s of cruise beats joint 0's 1 rad at 1.05.
    v = [1.05, 0.1, 1.05, 1.05, 1.05, 1.05]
    traj = synchronised_trapezoid(Q0, Q_TRAP * [1, 1, 0, 0, 0, 0], v_max=v, a_max=1.4)
    s_v, s_a = 0.1 / 0.5, 1.4 / 1.0  # per-joint ratios: velocity led by joint 1, acceleration by joint 0
    assert traj.duration_s == pytest.approx(1 / s_v + s_v / s_a)
    assert traj.peak_velocity()[1] == pytest.approx(0.1)


@pytest.mark.parametrize("q1", [Q_TRAP, Q_TRI], ids=["trapezoid", "triangle"])
def test_limits_respected_and_reached(q1: np.ndarray) -> None:
    traj = synchronised_trapezoid(Q0, q1)
    _, _, qd = traj.sample(1e-3)
    _, _, qdd = traj.at(np.linspace(0, traj.duration_s, 2001))
    assert np.all(np.abs(qd).max(axis=0) <= V + 1e-12)
    assert np.all(np.abs(qdd).max(axis=0) <= A + 1e-12)
    assert np.all(traj.peak_velocity() <= V + 1e-12)
    assert np.all(traj.peak_acceleration() <= A + 1e-12)
    lead = int(np.argmax(np.abs(q1)))
    assert traj.peak_acceleration()[lead] == pytest.approx(A)
    if q1 is Q_TRAP:
        assert traj.peak_velocity()[lead] == pytest.approx(V)
    else:  # triangular: the peak is a·T/2 = sqrt(a·d) < v
        assert traj.peak_velocity()[lead] == pytest.approx(math.sqrt(A * 0.5))
        assert math.sqrt(A * 0.5) < V


@pytest.mark.parametrize("q1", [Q_TRAP, Q_TRI], ids=["trapezoid", "triangle"])
def test_ends_at_rest_and_all_joints_arrive_together(q1: np.ndarray) -> None:
    traj = synchronised_trapezoid(Q0, q1)
    T = traj.duration_s
    q_end, qd_end, _ = traj.at(T)
    np.testing.assert_allclose(q_end, q1, atol=1e-12)
    np.testing.assert_allclose(traj.at(0.0)[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(qd_end, 0.0, atol=1e-12)
    # Just before T every moving joint still has the same fraction (1 − s) of its way to go.
    q_before = traj.at(T - 0.05)[0]
    moving = q1 != 0
    frac = (q1 - q_before)[moving] / q1[moving]
    np.testing.assert_allclose(frac, frac[0], rtol=1e-12)
    assert frac[0] > 0
    # Clamped outside [0, T].
    np.testing.assert_allclose(traj.at(-1.0)[0], Q0)
    q_after, qd_after, qdd_after = traj.at(T + 1.0)
    np.testing.assert_allclose(q_after, q1, atol=1e-12)
    assert not qd_after.any()
    assert not qdd_after.any()


@pytest.mark.parametrize("q1", [Q_TRAP, Q_TRI], ids=["trapezoid", "triangle"])
def test_continuous_and_straight_in_joint_space(q1: np.ndarray) -> None:
    traj = synchronised_trapezoid(Q0, q1)
    dt = 1e-4
    t, q, qd = traj.sample(dt)
    assert t[0] == 0.0
    assert t[-1] == traj.duration_s
    assert np.all(np.abs(np.diff(q, axis=0)) <= V * dt + 1e-12)  # position: no jumps
    assert np.all(np.abs(np.diff(qd, axis=0)) <= A * dt + 1e-9)  # velocity: no jumps
    u = q1 / np.linalg.norm(q1)
    off_line = q - np.outer(q @ u, u)
    assert np.abs(off_line).max() < 1e-12
    assert np.all(np.diff(q @ u) >= 0)  # never goes back


def test_zero_move() -> None:
    traj = synchronised_trapezoid(Q_TRAP, Q_TRAP)
    assert traj.duration_s == 0.0
    q, qd, qdd = traj.at(0.3)
    np.testing.assert_array_equal(q, Q_TRAP)
    assert not qd.any()
    assert not qdd.any()
    t, qs, _ = traj.sample(0.01)
    assert t.tolist() == [0.0]
    assert qs.shape == (1, 6)


def test_vectorised_at_shapes() -> None:
    traj = synchronised_trapezoid(Q0, Q_TRAP)
    assert traj.at(0.5)[0].shape == (6,)
    assert all(x.shape == (4, 6) for x in traj.at([0.0, 0.5, 1.0, 1.5]))


@pytest.mark.parametrize(
    ("q1", "kwargs"),
    [(np.zeros(5), {}), ([0, 0, 0, 0, 0, math.nan], {}), (Q_TRAP, {"v_max": -1.0}), (Q_TRAP, {"a_max": [1.0] * 5})],
    ids=["shape", "nan", "negative-v", "a-shape"],
)
def test_invalid_input(q1: object, kwargs: dict[str, object]) -> None:
    with pytest.raises(InvalidDataError):
        synchronised_trapezoid(Q0, q1, **kwargs)  # type: ignore[arg-type]


def test_braking_closed_form() -> None:
    # A → C: 2 rad, s_a = 0.7/s², s_v = 0.525/s, accelerating for 0.75 s.
    traj = synchronised_trapezoid(GOALS["A"], GOALS["C"])
    # Accelerating at τ = 0.4 s: speed a·τ = 0.56 rad/s; stop in 0.56/1.4 = 0.4 s after
    # 0.5·1.4·0.4² = 0.112 rad plus 0.56²/(2·1.4) = 0.112 rad of braking.
    t_b, q_stop = traj.braking(0.4)
    assert t_b == pytest.approx(0.4)
    assert q_stop[0] == pytest.approx(0.224)
    # Cruising at τ = 1.5 s: at 0.39375 + 1.05·0.75 = 1.18125 rad; stop in 0.75 s, 0.39375 rad later.
    t_b, q_stop = traj.braking(1.5)
    assert t_b == pytest.approx(0.75)
    assert q_stop[0] == pytest.approx(1.575)
    # Decelerating already: braking is the trajectory's own end.
    t_b, q_stop = traj.braking(traj.duration_s - 0.3)
    assert t_b == pytest.approx(0.3)
    np.testing.assert_allclose(q_stop, GOALS["C"], atol=1e-12)


# --- the library -----------------------------------------------------------------------------


def test_library_pairs(library: TrajectoryLibrary) -> None:
    pairs = set(library.trajectories)
    assert len(pairs) == 9
    assert pairs == {(o, g) for o in "ABC" for g in "ABC" if o != g} | {(READY, g) for g in "ABC"}
    assert library.duration("A", "B") == pytest.approx(T1)
    assert library.duration("C", "A") == pytest.approx(T2)
    assert library.duration("B", "B") == 0.0
    # ready = (0.5, −1, ...) → A: the leading joint 1 moves 1 rad.
    assert library.duration(READY, "A") == pytest.approx(T1)
    # A → C cruises at 1.05 rad/s: 1.05/π of the UR5's limit.
    assert library.max_joint_speed_ratio() == pytest.approx(1.05 / math.pi)
    assert library.collisions == {}


def test_library_records_collisions() -> None:
    seen: list[np.ndarray] = []

    def check(q: np.ndarray) -> list[str]:
        seen.append(q)
        return ["forearm", "table"] if q[0] > 1.5 else []

    lib = TrajectoryLibrary.build(GOALS, ready=np.zeros(6), check=check, check_dt_s=0.05)
    involving_c = {("A", "C"), ("C", "A"), ("B", "C"), ("C", "B"), (READY, "C")}
    assert set(lib.collisions) == involving_c
    assert all(parts == ("forearm", "table") for parts in lib.collisions.values())
    assert all(q.shape == (6,) for q in seen)
    # Each trajectory is sampled every 0.05 s, both ends included.
    assert len(seen) == sum(len(t.sample(0.05)[0]) for t in lib.trajectories.values())


def test_library_errors(library: TrajectoryLibrary) -> None:
    with pytest.raises(NotFoundError):
        library.duration("A", "Z")
    with pytest.raises(NotFoundError):
        library.trajectory("A", READY)  # nothing goes back to ready
    with pytest.raises(InvalidDataError):
        TrajectoryLibrary.build({"A": np.zeros(3)})
    with pytest.raises(InvalidDataError):
        TrajectoryLibrary.build(GOALS, a_max=-1.4)
    with pytest.raises(NotFoundError):
        simulate_goals(library, "Z", [])
    with pytest.raises(NotFoundError):
        simulate_goals(library, "A", [(0.5, "Z")])
    with pytest.raises(InvalidDataError):
        simulate_goals(library, "A", [(0.5, "B"), (0.2, "C")])


# --- the paper's rule (non-preemptive) --------------------------------------------------------


def test_single_detection(library: TrajectoryLibrary) -> None:
    tl = simulate_goals(library, "A", [(0.5, "C")])
    assert [(s.start_s, s.stop_s, s.origin, s.goal) for s in tl.segments] == [(0.5, pytest.approx(0.5 + T2), "A", "C")]
    assert tl.final == "C"
    assert tl.time_to_reach("C") == pytest.approx(3.154762, abs=1e-6)
    assert tl.intermediate_stops("C") == 0


def test_intermediate_detection_while_moving(library: TrajectoryLibrary) -> None:
    tl = simulate_goals(library, "A", [(0.2, "B"), (0.4, "C")])
    assert [(s.origin, s.goal) for s in tl.segments] == [("A", "B"), ("B", "C")]
    assert tl.segments[1].start_s == pytest.approx(0.2 + T1)  # C was waiting when B was reached
    assert [(a.place, a.time_s) for a in tl.arrivals] == [
        ("B", pytest.approx(0.2 + T1)),
        ("C", pytest.approx(0.2 + 2 * T1)),
    ]
    assert tl.time_to_reach("C") == pytest.approx(3.604762, abs=1e-6)
    assert tl.intermediate_stops("C") == 1


def test_waiting_counts_in_the_time(library: TrajectoryLibrary) -> None:
    # B reached at 1.902 s, C detected at 3.0 s: the robot waits 1.098 s there.
    tl = simulate_goals(library, "A", [(0.2, "B"), (3.0, "C")])
    assert tl.segments[1].start_s == 3.0
    assert tl.time_to_reach("C") == pytest.approx(3.0 + T1)
    assert tl.intermediate_stops("C") == 1


def test_flips_during_a_move_only_the_latest_counts(library: TrajectoryLibrary) -> None:
    # Moving A → B over 0.1…1.802 s while the output flips A, B, A: at the end it is A.
    tl = simulate_goals(library, "A", [(0.1, "B"), (0.5, "A"), (1.0, "B"), (1.5, "A")])
    assert [(s.origin, s.goal, s.start_s) for s in tl.segments] == [
        ("A", "B", 0.1),
        ("B", "A", pytest.approx(0.1 + T1)),
    ]
    assert tl.time_to_reach("A") == pytest.approx(0.1 + 2 * T1)
    assert tl.time_to_reach("B") is None
    # Flips that end on the goal being driven to: no further move.
    tl = simulate_goals(library, "A", [(0.1, "B"), (0.5, "A"), (1.0, "C"), (1.5, "B")])
    assert len(tl.segments) == 1
    assert tl.time_to_reach("B") == pytest.approx(0.1 + T1)


def test_detection_of_where_the_robot_is(library: TrajectoryLibrary) -> None:
    tl = simulate_goals(library, "A", [(0.3, "A")])
    assert tl.segments == ()
    assert tl.time_to_reach("A") == 0.0
    # At B after a move, the output drops and comes back to B: it stays.
    tl = simulate_goals(library, "A", [(0.1, "B"), (2.5, None), (3.0, "B")])
    assert len(tl.segments) == 1
    assert tl.time_to_reach("B") == pytest.approx(0.1 + T1)


def test_never_detected(library: TrajectoryLibrary) -> None:
    for detections in ([], [(0.3, None)], [(0.2, "B")]):
        tl = simulate_goals(library, "A", detections)
        assert tl.time_to_reach("C") is None
    assert tl.intermediate_stops("C") == 1  # it did stop at B


def test_horizon_ignores_later_detections(library: TrajectoryLibrary) -> None:
    tl = simulate_goals(library, "A", [(0.2, "B"), (3.0, "C")], horizon_s=2.5)
    assert tl.final == "B"
    assert tl.time_to_reach("C") is None


def test_position_at(library: TrajectoryLibrary) -> None:
    tl = simulate_goals(library, "A", [(0.5, "B"), (3.0, "C")])
    np.testing.assert_allclose(tl.position_at(0.2), GOALS["A"])
    np.testing.assert_allclose(tl.position_at(2.5), GOALS["B"])  # waiting at B
    np.testing.assert_allclose(tl.position_at(10.0), GOALS["C"])
    # Half-way in time through a symmetric profile is half-way in space.
    np.testing.assert_allclose(tl.position_at(0.5 + T1 / 2), [0.5, 0, 0, 0, 0, 0], atol=1e-12)


# --- preemptive ------------------------------------------------------------------------------


def test_preemptive_brakes_and_replans(library: TrajectoryLibrary) -> None:
    tl = simulate_goals(library, "A", [(0.2, "B"), (0.4, "C")], preemptive=True)
    # Braking 0.2 s into A → B (accelerating): stops 0.2 s later at 1.4·0.2² = 0.056 rad.
    braked, fresh = tl.segments
    assert (braked.origin, braked.goal, braked.brake_at_s) == ("A", "B", pytest.approx(0.2))
    assert braked.stop_s == pytest.approx(0.6)
    assert tl.arrivals[0].place is None
    assert tl.arrivals[0].q[0] == pytest.approx(0.056)
    # Then 1.944 rad to C (trapezoidal): 1.944/1.05 + 0.75 = 2.601429 s.
    assert (fresh.origin, fresh.goal, fresh.start_s) == (None, "C", pytest.approx(0.6))
    assert fresh.trajectory.duration_s == pytest.approx(1.944 / V + V / A)
    arrival = tl.time_to_reach("C")
    assert arrival == pytest.approx(3.201429, abs=1e-6)
    assert tl.intermediate_stops("C") == 1  # the braking stop
    non_preemptive = simulate_goals(library, "A", [(0.2, "B"), (0.4, "C")]).time_to_reach("C")
    assert arrival is not None
    assert non_preemptive is not None
    assert arrival < non_preemptive
    # The path is continuous through the brake and the stop.
    np.testing.assert_allclose(tl.position_at(0.6), tl.arrivals[0].q, atol=1e-12)
    np.testing.assert_allclose(braked.position_at(0.5)[0], 1.4 * 0.2**2 / 2 + 0.28 * 0.1 - 0.7 * 0.1**2)


def test_preemptive_cruise_braking(library: TrajectoryLibrary) -> None:
    # A → C from 0 s, B detected at 1.5 s while cruising: stop at 2.25 s, 1.575 rad; back to B.
    tl = simulate_goals(library, "A", [(0.0, "C"), (1.5, "B")], preemptive=True)
    assert tl.arrivals[0].time_s == pytest.approx(2.25)
    assert tl.arrivals[0].q[0] == pytest.approx(1.575)
    # 0.575 rad back: triangular (0.7875 ≥ 0.575), 2·sqrt(0.575/1.4) s.
    assert tl.time_to_reach("B") == pytest.approx(2.25 + 2 * math.sqrt(0.575 / 1.4))


def test_preemptive_ignores_none_same_goal_and_deceleration(library: TrajectoryLibrary) -> None:
    # A → B over 0.2…1.902 s decelerates from 1.152 s; C at 1.5 s: it finishes, then goes on.
    detections = [(0.2, "B"), (0.5, None), (0.7, "B"), (1.5, "C")]
    pre = simulate_goals(library, "A", detections, preemptive=True)
    plain = simulate_goals(library, "A", detections)
    assert [(s.origin, s.goal, s.brake_at_s) for s in pre.segments] == [("A", "B", None), ("B", "C", None)]
    assert pre.time_to_reach("C") == pytest.approx(plain.time_to_reach("C"))
    assert pre.time_to_reach("C") == pytest.approx(0.2 + 2 * T1)

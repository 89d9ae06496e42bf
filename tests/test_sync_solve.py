"""Clock maps, anchor estimates, the session clock graph and the truth evaluation, on known numbers."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from gazelog.clock import ClockModel
from gazelog.converters.source import ClockAnchor, ClockInfo, DeviceStream, DeviceVideo
from gazelog.errors import SyncError
from gazelog.formats.kinds import StreamKind
from gazelog.sync.align import CameraHeadAlignment
from gazelog.sync.anchors import LinearMap, from_anchors
from gazelog.sync.evaluate import evaluate_session
from gazelog.sync.solve import HeadCameraPair, solve_session
from gazelog.sync.xcorr import LagEstimate

S = 1_000_000_000
UNIX0 = 1_778_490_000 * S


def test_linear_map_matches_the_clock_segment_arithmetic() -> None:
    m = LinearMap(pivot_ns=5 * S, offset_ns=UNIX0, drift_ppm=40.0)
    x = np.array([5 * S, 65 * S, -3 * S], dtype=np.int64)
    assert m.apply(x).tolist() == [UNIX0 + 5 * S, UNIX0 + 65 * S + 2_400_000, UNIX0 - 3 * S - 320_000]
    seg = m.segment(0, 2**62)
    model = ClockModel("c", (seg,))
    assert model.to_sync(x).tolist() == m.apply(x).tolist()


def test_linear_map_inverse_and_composition_round_trip() -> None:
    a = LinearMap(pivot_ns=1000 * S, offset_ns=-7 * S + 123, drift_ppm=-85.0)
    b = LinearMap(pivot_ns=UNIX0, offset_ns=2 * S, drift_ppm=60.0)
    x = np.arange(900 * S, 1700 * S, 37 * S, dtype=np.int64)
    assert np.abs(a.inverse().apply(a.apply(x)) - x).max() <= 1
    ab = a.then(b)
    assert np.abs(ab.apply(x) - b.apply(a.apply(x))).max() <= 2


def _anchor(clock: str, d: int, u: int, sd: int) -> ClockAnchor:
    return ClockAnchor(clock, d, u, sd, "test")


def test_from_anchors_one_anchor_gives_an_offset_and_no_drift() -> None:
    est = from_anchors([_anchor("p1/pupil", 63_955 * S, UNIX0, 5_000_000)])
    assert est is not None
    assert est.map.drift_ppm == 0.0
    assert est.map(63_955 * S) == UNIX0
    assert est.uncertainty_ns == 5_000_000
    assert from_anchors([]) is None


def test_from_anchors_fits_a_drift_when_the_anchors_span_long_enough() -> None:
    # A PC clock read every 100 s over an hour, 1 ms noise, 30 ppm fast.
    rng = np.random.default_rng(1)
    d = np.arange(0, 3600, 100, dtype=np.int64) * S
    u = UNIX0 + d + np.rint(d * 30e-6).astype(np.int64) + rng.normal(0, 1e6, len(d)).astype(np.int64)
    est = from_anchors([_anchor("pc", int(a), int(b), 1_000_000) for a, b in zip(d, u, strict=True)])
    assert est is not None
    assert est.map.drift_ppm == pytest.approx(30.0, abs=1.0)
    assert abs(est.map(1800 * S) - (UNIX0 + 1800 * S + 54_000_000)) < 2_000_000


def _pose_stream(clock: str, participant: str) -> DeviceStream:
    t = np.arange(0, 10 * S, S // 120, dtype=np.int64)
    n = len(t)
    cols = {
        "x_m": np.zeros(n),
        "y_m": np.zeros(n),
        "z_m": np.zeros(n),
        "qx": np.zeros(n),
        "qy": np.zeros(n),
        "qz": np.zeros(n),
        "qw": np.ones(n),
    }
    return DeviceStream(StreamKind.POSE, f"{participant}/head", clock, t, cols, "test mocap", participant=participant)


def _video(clock: str, participant: str, t0: int) -> DeviceVideo:
    t = t0 + np.arange(0, 10 * S, S // 30, dtype=np.int64)
    from pathlib import Path

    from gazelog.formats.mcap_io import CameraIntrinsics

    intr = CameraIntrinsics(640, 480, ((500.0, 0.0, 320.0), (0.0, 500.0, 240.0), (0.0, 0.0, 1.0)), (0.0,) * 5)
    return DeviceVideo(
        f"{participant}/world",
        clock,
        Path("world.mp4"),
        t,
        np.arange(len(t)),
        640,
        480,
        "test camera",
        f"{participant}/world_camera_optical",
        participant,
        30.0,
        intr,
    )


def _known_aligner(offsets: dict[int, tuple[int, float]]) -> Any:
    """The signal fit as a function of the camera recording's first time (offset, drift known)."""

    def align(
        head_t: Any,
        head_q: Any,
        *,
        video: Any,
        video_t_ns: Any,
        frame_index: Any,
        intrinsics: Any,
        initial_offset_ns: int,
        max_lag_ns: int,
        head_p_m: Any,
    ) -> CameraHeadAlignment:
        off, drift = offsets[int(video_t_ns[0])]
        assert abs(initial_offset_ns - off) <= max_lag_ns
        win = (LagEstimate(int(video_t_ns[0]), off, 0.9, 5.0),)
        return CameraHeadAlignment(
            int(video_t_ns[0]), off, drift, 0.4, 0.9, 0.95, win, (True,), (0.0, 0.0, 0.0, 1.0), 0.1
        )

    return align


def test_solve_joins_clocks_through_the_signal_fits_and_places_them_by_all_anchors() -> None:
    # True clocks: p1 camera time c1 = unix - UNIX0 + 1000 s (exact); motive m = unix - UNIX0 (exact);
    # p2 camera time c2 = unix - UNIX0 + 5000 s. Motive's anchor is 1.7 s off, the Pupil anchors 2 ms and -2 ms.
    c1_0, c2_0 = 1000 * S, 5000 * S
    anchors = [
        _anchor("p1/pupil", c1_0, UNIX0 + 2_000_000, 5_000_000),
        _anchor("p2/pupil", c2_0, UNIX0 - 2_000_000, 5_000_000),
        _anchor("motive", 0, UNIX0 + 1_700_000_000, 1_000_000_000),
    ]
    clocks = [ClockInfo("p1/pupil", "pupil"), ClockInfo("p2/pupil", "pupil"), ClockInfo("motive", "mocap")]
    pairs = [
        HeadCameraPair("p1", _video("p1/pupil", "p1", c1_0), _pose_stream("motive", "p1")),
        HeadCameraPair("p2", _video("p2/pupil", "p2", c2_0), _pose_stream("motive", "p1")),
    ]
    spans = {("p1/pupil", 0): (c1_0, c1_0 + 10 * S), ("p2/pupil", 0): (c2_0, c2_0 + 10 * S), ("motive", 0): (0, 10 * S)}
    sol = solve_session(clocks, anchors, pairs, spans, align=_known_aligner({c1_0: (-c1_0, 0.0), c2_0: (-c2_0, 0.0)}))
    assert sol.reference in ("p1/pupil", "p2/pupil")
    assert {c.method for c in sol.clocks.values()} == {"signal"}
    # The two Pupil anchors' errors cancel; Motive's 1.7 s anchor error has almost no weight.
    for cid, d0 in (("p1/pupil", c1_0), ("p2/pupil", c2_0), ("motive", 0)):
        got = int(sol.clocks[cid].to_sync(np.array([d0 + 5 * S]))[0])
        # Motive pulls by its weight: 1.7 s x (5 ms / 1 s)^2 / 2 = 21 us.
        assert abs(got - (UNIX0 + 5 * S)) < 25_000, cid
    assert sol.clocks["motive"].quality["confidence"] == pytest.approx(0.95)


def test_solve_keeps_an_unlinked_clock_on_its_anchor_with_a_warning() -> None:
    anchors = [_anchor("p1/pupil", 0, UNIX0, 5_000_000), _anchor("motive", 0, UNIX0 + S, 1_000_000_000)]
    clocks = [ClockInfo("p1/pupil", "pupil"), ClockInfo("motive", "mocap")]
    spans = {("p1/pupil", 0): (0, 10 * S), ("motive", 0): (0, 10 * S)}
    sol = solve_session(clocks, anchors, [], spans)
    assert sol.clocks["motive"].method == "anchor"
    assert int(sol.clocks["motive"].to_sync(np.array([0]))[0]) == UNIX0 + S
    assert any("anchors only" in w and "motive" in w for w in sol.warnings)


def test_solve_refuses_a_clock_with_neither_anchor_nor_fit() -> None:
    clocks = [ClockInfo("a", "a"), ClockInfo("b", "b")]
    spans = {("a", 0): (0, S), ("b", 0): (0, S)}
    with pytest.raises(SyncError, match="no anchor and no signal fit"):
        solve_session(clocks, [_anchor("a", 0, UNIX0, 1000)], [], spans)


def test_a_single_clock_without_anchor_is_used_as_is() -> None:
    sol = solve_session([ClockInfo("p1/unity", "unity")], [], [], {("p1/unity", 0): (0, 60 * S)})
    assert sol.clocks["p1/unity"].method == "unanchored"
    assert sol.warnings
    assert "no anchor" in sol.warnings[0]


def test_solve_maps_a_ros_clock_as_the_identity_reference() -> None:
    clocks = [ClockInfo("ros", "ros", is_unix=True), ClockInfo("motive", "mocap")]
    spans = {("ros", 0): (UNIX0, UNIX0 + S), ("motive", 0): (0, S)}
    sol = solve_session(clocks, [_anchor("motive", 0, UNIX0 + 3 * S, 1_000_000_000)], [], spans)
    assert sol.reference == "ros"
    assert int(sol.clocks["ros"].to_sync(np.array([UNIX0]))[0]) == UNIX0


def test_evaluate_session_measures_against_the_reference_clock() -> None:
    true_ref = ClockModel("r", (LinearMap(0, UNIX0, 0.0).segment(UNIX0 - S, UNIX0 + 100 * S),), "truth")
    true_c = ClockModel("c", (LinearMap(0, UNIX0 + 7 * S, 50.0).segment(UNIX0 - S, UNIX0 + 100 * S),), "truth")
    # The estimate of the reference is 3 ms off Unix; the estimate of c is right relative to it
    # at the start and 1 ms further off after 50 s.
    est_ref = ClockModel("r", (LinearMap(0, UNIX0 + 3_000_000, 0.0).segment(UNIX0 - S, UNIX0 + 100 * S),), "anchor")
    est_c = ClockModel("c", (LinearMap(0, UNIX0 + 7 * S + 3_000_000, 30.0).segment(UNIX0, UNIX0 + 51 * S),), "signal")
    res = evaluate_session({"r": est_ref, "c": est_c}, {"r": true_ref, "c": true_c}, "r")
    assert res["clocks"]["r"]["error_ms"] == pytest.approx(0.0, abs=1e-6)
    # 20 ppm difference; the grid (the segment less 1 s margins) reaches device time 43 s from the pivot.
    assert res["clocks"]["c"]["error_ms"] == pytest.approx(20e-6 * 43.0 * 1e3, rel=0.01)
    assert res["unix_offset_ms"] == pytest.approx(3.0)

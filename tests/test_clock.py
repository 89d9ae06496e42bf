"""Clock models: device time ↔ synchronised time, segments, identity, JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest
from jsonschema import Draft202012Validator

from gazelog.clock import ClockModel, ClockSegment, identity_clock
from gazelog.errors import InvalidDataError
from gazelog.formats.manifest import manifest_schema
from gazelog.timebase import NS_PER_S

EPOCH = 1_772_445_600 * NS_PER_S
HOUR = 3600 * NS_PER_S


def device_times(seed: int, start: int, n: int = 5000) -> np.ndarray:
    """``n`` increasing device times over an hour, irregularly spaced."""
    rng = np.random.default_rng(seed)
    return start + np.sort(rng.integers(0, HOUR, size=n)).astype(np.int64)


@pytest.mark.parametrize("drift_ppm", [-100.0, -12.345, 0.0, 37.5, 100.0])
@pytest.mark.parametrize("offset_ns", [-5 * NS_PER_S - 123, 0, 5 * NS_PER_S + 77])
@pytest.mark.parametrize("pivot", ["zero", "start"])
def test_round_trip_within_one_ns_over_an_hour(drift_ppm: float, offset_ns: int, pivot: str) -> None:
    d = device_times(int(abs(drift_ppm) * 1000) + offset_ns % 97, EPOCH)
    p = 0 if pivot == "zero" else int(d[0])
    model = ClockModel("dev", (ClockSegment(0, 1 << 62, offset_ns, drift_ppm, p),), method="manual")
    s = model.to_sync(d)
    assert s.dtype == np.int64
    assert np.abs(model.to_device(s) - d).max() <= 1
    # And the other way round, from synchronised times.
    assert np.abs(model.to_sync(model.to_device(d)) - d).max() <= 1
    # The drift is what the model says: over the hour the offset grows by drift_ppm * 1e-6 * span.
    span = int(d[-1] - d[0])
    grown = int(s[-1] - s[0]) - span
    assert abs(grown - drift_ppm * 1e-6 * span) <= 1


def test_to_sync_formula() -> None:
    seg = ClockSegment(0, 1 << 62, offset_ns=1000, drift_ppm=100.0, device_pivot_ns=2 * NS_PER_S)
    d = np.array([2 * NS_PER_S, 3 * NS_PER_S, NS_PER_S], dtype=np.int64)
    # s = d + offset + (d - pivot) * 1e-4
    assert seg.to_sync(d).tolist() == [2 * NS_PER_S + 1000, 3 * NS_PER_S + 1000 + 100_000, NS_PER_S + 1000 - 100_000]
    assert seg.to_device(seg.to_sync(d)).tolist() == d.tolist()


def test_constant_offset_is_exact_at_epoch_scale() -> None:
    # Offset-only models (the common "anchor" fit) must not lose nanoseconds to float64.
    model = ClockModel("anchor", (ClockSegment(0, 1 << 62, offset_ns=-4_999_999_999),))
    s = EPOCH + np.array([1, 3, 77, 129, 255], dtype=np.int64)
    assert (model.to_device(s) - (s + 4_999_999_999)).tolist() == [0] * 5
    assert model.to_sync(model.to_device(s)).tolist() == s.tolist()


def reset_model() -> tuple[ClockModel, np.ndarray, np.ndarray]:
    """A device clock reset 10 s into the session: its timestamps jump back to near zero."""
    seg_a = ClockSegment(EPOCH, EPOCH + 10 * NS_PER_S, offset_ns=EPOCH - 500 * NS_PER_S, drift_ppm=20.0,
                         device_pivot_ns=500 * NS_PER_S)
    seg_b = ClockSegment(EPOCH + 10 * NS_PER_S, EPOCH + 20 * NS_PER_S, offset_ns=EPOCH + 10 * NS_PER_S - 1_000,
                         drift_ppm=-15.0, device_pivot_ns=1_000)
    model = ClockModel("eye", (seg_a, seg_b), method="signal", quality={"residual_rms_ms": 0.3})
    d_a = 500 * NS_PER_S + np.arange(0, 9_990, 10, dtype=np.int64) * 1_000_000
    d_b = 1_000 + np.arange(0, 9_990, 10, dtype=np.int64) * 1_000_000
    return model, d_a, d_b


def test_multi_segment_model_with_a_reset() -> None:
    model, d_a, d_b = reset_model()
    d = np.concatenate([d_a, d_b])
    assert (np.diff(d) < 0).sum() == 1  # the reset
    s = model.to_sync(d)
    # Recording order is kept, and the synchronised times are increasing across the reset.
    assert np.all(np.diff(s) > 0)
    assert s[: len(d_a)].tolist() == model.segments[0].to_sync(d_a).tolist()
    assert s[len(d_a) :].tolist() == model.segments[1].to_sync(d_b).tolist()
    assert s[0] == EPOCH
    assert s[len(d_a)] == EPOCH + 10 * NS_PER_S
    assert np.all(s[: len(d_a)] < EPOCH + 10 * NS_PER_S)
    assert np.all(s[len(d_a) :] >= EPOCH + 10 * NS_PER_S)
    assert np.abs(model.to_device(s) - d).max() <= 1
    # Naming the segment gives the same answer as the reset detection.
    assert model.to_sync(d_b, segment=1).tolist() == s[len(d_a) :].tolist()


def test_multi_segment_model_needs_one_reset_per_boundary() -> None:
    model, d_a, _ = reset_model()
    with pytest.raises(InvalidDataError, match=r"0 clock resets.*expected 1"):
        model.to_sync(d_a)


def test_identity_model() -> None:
    clock = identity_clock("reference", "the session clock")
    t = EPOCH + np.array([0, 1, 999_999_999], dtype=np.int64)
    s = clock.to_sync(t)
    d = clock.to_device(t)
    assert s.tolist() == t.tolist()
    assert d.tolist() == t.tolist()
    s[0] = 0  # results are copies
    assert t[0] == EPOCH
    assert clock.method == "identity"
    assert clock.segments == ()
    # Any time is covered: an identity model has no segments to fall outside of.
    assert clock.to_device([0, 1 << 62]).tolist() == [0, 1 << 62]


def test_json_round_trip_and_schema() -> None:
    model, _, _ = reset_model()
    data = json.loads(json.dumps(model.to_json()))
    assert data["id"] == "eye"
    assert len(data["segments"]) == 2
    back = ClockModel.from_json(data)
    assert back == model
    schema = manifest_schema()
    validator = Draft202012Validator({**schema["$defs"]["clock"], "$defs": schema["$defs"]})
    assert list(validator.iter_errors(data)) == []
    ident = identity_clock("reference")
    assert ClockModel.from_json(json.loads(json.dumps(ident.to_json()))) == ident


def test_from_json_defaults() -> None:
    m = ClockModel.from_json({"id": "c", "segments": [{"sync_start_ns": 0, "sync_stop_ns": 10, "offset_ns": 5}]})
    assert m.method == "identity"
    assert m.segments == (ClockSegment(0, 10, 5, 0.0, 0),)
    assert m.to_sync([3]).tolist() == [8]


@pytest.mark.parametrize("t", [EPOCH - 1, EPOCH + 20 * NS_PER_S, EPOCH + 25 * NS_PER_S])
def test_times_outside_segments_raise(t: int) -> None:
    model, _, _ = reset_model()
    with pytest.raises(InvalidDataError, match=rf"time {t} ns outside every segment") as info:
        model.to_device([EPOCH + NS_PER_S, t])
    assert info.value.where == "clock 'eye'"


def test_time_in_a_hole_between_segments_raises() -> None:
    model = ClockModel("holey", (ClockSegment(0, 100, 1), ClockSegment(200, 300, 2)))
    assert model.to_device([0, 99, 200, 299]).tolist() == [-1, 98, 198, 297]
    with pytest.raises(InvalidDataError, match="time 150 ns outside"):
        model.to_device([150])

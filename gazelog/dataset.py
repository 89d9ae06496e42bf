"""The dataset API analyses use: the format's reader plus streams aligned on one clock."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa

from gazelog.errors import InvalidDataError, NotFoundError
from gazelog.formats.kinds import ColumnType, StreamKind, kind_spec
from gazelog.formats.manifest import StreamInfo
from gazelog.formats.reader import DatasetReader
from gazelog.resample import Interp, common_clock, resample
from gazelog.timebase import NS_PER_S, TimeWindow

#: Kinds whose records are intervals ``[t, t + duration_ns)``; aligned as "the interval active at t".
INTERVAL_KINDS = frozenset({StreamKind.EVENT, StreamKind.TRIAL, StreamKind.BLINK, StreamKind.FIXATION})
#: A gap longer than this many nominal periods of the source stream invalidates interpolation.
DEFAULT_GAP_PERIODS = 2.5


class Dataset(DatasetReader):
    """A gazelog dataset opened for reading (see :func:`gazelog.open_dataset`)."""

    def aligned(
        self,
        session: str,
        *,
        rate_hz: float,
        streams: Sequence[str] | None = None,
        start_ns: int | None = None,
        stop_ns: int | None = None,
        max_gap_ns: int | None = None,
    ) -> pd.DataFrame:
        """Streams of one session resampled onto one clock at ``rate_hz``.

        One row per tick ``start + k / rate_hz`` in ``[start_ns, stop_ns)`` (default: the
        session's span), indexed by ``t`` (UTC timestamps). ``streams`` defaults to every
        stream but the video frame indexes. Columns are ``<stream>.<column>`` plus
        ``<stream>.valid``. Positions, gaze and other floats are interpolated linearly,
        quaternions by slerp, integers and strings take the nearest sample; label streams hold
        the last label (sample-and-hold) in every column; interval kinds give the interval
        active at each tick. A tick is invalid (NaN) where the source has a gap longer than
        ``max_gap_ns`` (default 2.5 nominal periods of that stream).
        """
        info = self.session(session)
        chosen = list(info.streams) if streams is None else [info.stream(s) for s in streams]
        chosen = [s for s in chosen if s.kind != StreamKind.VIDEO_FRAME.value or streams is not None]
        if not chosen:
            raise NotFoundError(f"stream in session {session!r}", "(any)", available=[s.id for s in info.streams])
        window = TimeWindow(
            info.start_ns if start_ns is None else start_ns, info.stop_ns if stop_ns is None else stop_ns
        )
        if window.duration_ns <= 0:
            raise InvalidDataError(
                "aligned window", found=f"[{window.start_ns}, {window.stop_ns})", expected="a non-empty window"
            )
        ticks = common_clock(window, rate_hz)
        out: dict[str, Any] = {}
        for st in chosen:
            table = self.table(st.kind, sessions=[session], streams=[st.id], output="arrow")
            gap = max_gap_ns if max_gap_ns is not None else _default_gap(st)
            out.update(_align_stream(st, table, ticks, gap))
        index = pd.DatetimeIndex(pd.to_datetime(ticks, unit="ns", utc=True), name="t")
        return pd.DataFrame(out, index=index)


def _default_gap(st: StreamInfo) -> int:
    rate = st.rate_hz or st.measured_rate_hz
    if not rate:
        return NS_PER_S
    return int(DEFAULT_GAP_PERIODS * NS_PER_S / rate)


def _align_stream(st: StreamInfo, table: Any, ticks: np.ndarray[Any, Any], gap: int) -> dict[str, Any]:
    spec = kind_spec(st.kind)
    t = table.column("t").cast("int64").to_numpy()
    if spec.kind in INTERVAL_KINDS:
        return _align_intervals(st, table, t, ticks)
    prefix = st.id + "."
    if len(t) == 0:
        cols = {prefix + c.name: np.full(len(ticks), np.nan) for c in spec.columns}
        return {**cols, prefix + "valid": np.zeros(len(ticks), dtype=bool)}
    if not spec.sampled:
        # Records sharing a time (two labels of one frame): the last one written holds.
        last = np.r_[t[1:] != t[:-1], True]
        table, t = table.filter(pa.array(last)), t[last]
    # A stream's validity follows its sample times, not NaN payloads (2-D gaze has NaN 3-D fields).
    hold = Interp.PREVIOUS if spec.kind is StreamKind.LABEL else Interp.LINEAR
    out: dict[str, Any] = {}
    quat = ("qx", "qy", "qz", "qw")
    for col in spec.columns:
        if spec.kind is StreamKind.POSE and col.name in quat:
            continue
        values = _column_values(table, col)
        if col.type is ColumnType.FLOAT64_LIST:
            mat = np.array([v if len(v) else [np.nan] * len(st.joints) for v in values], dtype=np.float64)
            for j, joint in enumerate(st.joints):
                # Joint by joint: a NaN of one joint must not blank the others.
                out[f"{prefix}{col.name}[{joint}]"] = resample(t, mat[:, j], ticks, hold, max_gap_ns=gap).values
        elif col.type is ColumnType.FLOAT64:
            out[prefix + col.name] = resample(t, values, ticks, hold, max_gap_ns=gap).values
        else:
            method = hold if hold is Interp.PREVIOUS else Interp.NEAREST
            out[prefix + col.name] = resample(t, values, ticks, method, max_gap_ns=gap, fill=_fill(col)).values
    if spec.kind is StreamKind.POSE:
        q = np.column_stack([table.column(k).to_numpy() for k in quat])
        res = resample(t, q, ticks, Interp.SLERP, max_gap_ns=gap)
        for j, k in enumerate(quat):
            out[prefix + k] = res.values[:, j]
    out[prefix + "valid"] = resample(t, np.zeros(len(t)), ticks, hold, max_gap_ns=gap).valid
    return out


def _column_values(table: Any, col: Any) -> Any:
    arr = table.column(col.name)
    if col.type is ColumnType.STRING:
        return np.array(arr.cast("string").to_pylist(), dtype=object)
    if col.type is ColumnType.FLOAT64_LIST:
        return arr.to_pylist()
    return arr.to_numpy()


def _fill(col: Any) -> Any:
    if col.type is ColumnType.INT64:
        return -1
    return None


def _align_intervals(
    st: StreamInfo, table: Any, t: np.ndarray[Any, Any], ticks: np.ndarray[Any, Any]
) -> dict[str, Any]:
    spec = kind_spec(st.kind)
    prefix = st.id + "."
    dur = table.column("duration_ns").to_numpy() if len(t) else np.zeros(0, np.int64)
    # The interval active at a tick: the latest one that started at or before it and has not ended.
    idx = np.searchsorted(t, ticks, side="right") - 1
    active = idx >= 0
    safe = np.clip(idx, 0, None)
    if len(t):
        active &= ticks < (t[safe] + dur[safe])
    else:
        active[:] = False
    out: dict[str, Any] = {prefix + "valid": active}
    for col in spec.columns:
        if col.name == "duration_ns":
            continue
        values = _column_values(table, col)
        if col.type is ColumnType.FLOAT64:
            v = np.full(len(ticks), np.nan)
            if len(t):
                v[active] = np.asarray(values)[safe[active]]
        elif col.type is ColumnType.INT64:
            v = np.full(len(ticks), -1, dtype=np.int64)
            if len(t):
                v[active] = np.asarray(values)[safe[active]]
        else:
            v = np.full(len(ticks), None, dtype=object)
            if len(t):
                v[active] = np.asarray(values, dtype=object)[safe[active]]
        out[prefix + col.name] = v
    return out

"""How well a dataset's clocks and camera mounts match a simulator's ground truth.

The truth maps every device clock to true Unix time. A session's clocks are fitted to one
reference (:mod:`gazelog.sync.solve`), and what synchronisation promises is that two samples
taken at the same true instant get the same session time. So the error of a clock ``c`` at
device time ``d`` is measured against the reference clock ``r``:

    error_c(d) = E_c(d) − E_r(T_r⁻¹(T_c(d)))

(``E`` estimated, ``T`` true): the session time the estimate gives the sample, minus the
session time the reference clock gives the same true instant. The reference clock's own
distance from Unix time is reported apart (``unix_offset_ms``, ``unix_drift_ppm``): it is set
by the lab's wall clocks (NTP, a PC's clock), which no file can correct.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from gazelog.clock import ClockModel
from gazelog.converters.session import SYNC_REPORT_ATTACHMENT
from gazelog.errors import MissingFileError
from gazelog.formats.reader import DatasetReader
from gazelog.frames import rotation_angle_deg

#: Points per clock segment at which the error is evaluated.
GRID_POINTS = 2001


def _grid(model: ClockModel) -> np.ndarray[Any, np.dtype[np.int64]]:
    pts = []
    for s in model.segments:
        margin = 1_000_000_000 if s.sync_stop_ns - s.sync_start_ns > 4_000_000_000 else 0
        pts.append(np.linspace(s.sync_start_ns + margin, s.sync_stop_ns - margin - 1, GRID_POINTS).astype(np.int64))
    return np.concatenate(pts) if pts else np.empty(0, dtype=np.int64)


def _device_segments(model: ClockModel, grid: np.ndarray[Any, Any]) -> list[tuple[np.ndarray[Any, Any], int]]:
    out = []
    for i, s in enumerate(model.segments):
        m = (grid >= s.sync_start_ns) & (grid < s.sync_stop_ns)
        out.append((model.to_device(grid[m]), i))
    return out


def evaluate_session(est: dict[str, ClockModel], truth: dict[str, ClockModel], reference: str) -> dict[str, Any]:
    """Per-clock errors (ms) of the estimated clocks of one session."""
    out: dict[str, Any] = {"reference": reference, "clocks": {}}
    if reference not in truth or reference not in est:
        out["note"] = f"reference clock {reference!r} has no truth; errors not computed"
        return out
    e_ref, t_ref = est[reference], truth[reference]
    for cid, e in sorted(est.items()):
        if cid not in truth:
            out["clocks"][cid] = {"method": e.method, "note": "no truth for this clock"}
            continue
        errs = []
        for d, seg in _device_segments(e, _grid(e)):
            if not len(d):
                continue
            true_unix = truth[cid].to_sync(d)
            session_by_ref = e_ref.to_sync(t_ref.to_device(true_unix))
            errs.append((e.to_sync(d, segment=seg) - session_by_ref).astype(np.float64) / 1e6)
        err = np.abs(np.concatenate(errs)) if errs else np.zeros(1)
        out["clocks"][cid] = {
            "method": e.method,
            "error_ms": float(err.max()),
            "median_error_ms": float(np.median(err)),
        }
    d = np.concatenate([x for x, _ in _device_segments(e_ref, _grid(e_ref))])
    dev = (e_ref.to_sync(d) - t_ref.to_sync(d)).astype(np.float64)
    x = (t_ref.to_sync(d) - t_ref.to_sync(d[:1])).astype(np.float64)
    slope = float(np.polyfit(x, dev, 1)[0]) if len(d) > 2 and np.ptp(x) > 0 else 0.0
    out["unix_offset_ms"] = float(np.median(dev) / 1e6)
    out["unix_drift_ppm"] = slope * 1e6
    return out


def _truth_mounts(scene: Path) -> dict[str, list[float]]:
    if not scene.is_file():
        return {}
    data = json.loads(scene.read_text(encoding="utf-8"))
    return {
        p: v["camera_mount"]["q_xyzw"]
        for p, v in data.get("participants", {}).items()
        if isinstance(v, dict) and "camera_mount" in v
    }


def evaluate_dataset(dataset: str | Path, truth: str | Path) -> dict[str, Any]:
    """Errors of every session's clocks (ms) and camera mounts (degrees) against ``truth``."""
    truth_dir = Path(truth)
    if not truth_dir.is_dir():
        raise MissingFileError("the truth folder does not exist", path=truth_dir)
    sessions: dict[str, Any] = {}
    clock_errors: list[float] = []
    mount_errors: list[float] = []
    with DatasetReader(dataset) as ds:
        for info in ds.sessions:
            clocks_file = truth_dir / info.id / "clocks.json"
            if not clocks_file.is_file():
                sessions[info.id] = {"note": f"no truth at {clocks_file}"}
                continue
            tdata = json.loads(clocks_file.read_text(encoding="utf-8"))
            tclocks = {k: ClockModel.from_json(v) for k, v in tdata["clocks"].items()}
            est = {c.clock_id: c for c in info.clocks if c.segments}
            ref = str(info.metadata.get("sync_reference_clock", next(iter(est), "")))
            res = evaluate_session(est, tclocks, ref)
            for cid, r in res["clocks"].items():
                if "error_ms" in r and cid != ref:
                    clock_errors.append(r["error_ms"])
            report = json.loads(ds.attachments(info.id).get(SYNC_REPORT_ATTACHMENT, b"{}") or b"{}")
            true_mounts = _truth_mounts(truth_dir / info.id / "scene.json")
            mounts = {}
            for link in report.get("links", []):
                p = link["participant"]
                if "mount_q_xyzw" in link and p in true_mounts:
                    err = float(rotation_angle_deg(np.array(link["mount_q_xyzw"]), np.array(true_mounts[p])))
                    mounts[p] = {"mount_error_deg": err}
                    mount_errors.append(err)
            res["mounts"] = mounts
            sessions[info.id] = res
    ce = np.array(clock_errors) if clock_errors else np.zeros(0)
    me = np.array(mount_errors) if mount_errors else np.zeros(0)
    summary = {
        "clocks_evaluated": len(ce),
        "median_clock_error_ms": float(np.median(ce)) if len(ce) else None,
        "max_clock_error_ms": float(ce.max()) if len(ce) else None,
        "mounts_evaluated": len(me),
        "median_mount_error_deg": float(np.median(me)) if len(me) else None,
        "max_mount_error_deg": float(me.max()) if len(me) else None,
    }
    return {"summary": summary, "sessions": sessions}

"""A session's clock models: recorded anchors, joined by the head-vs-camera signal fits.

The clocks of a session form a graph. A node is one segment of one device clock (a reset
starts a new segment); an edge is a signal fit between a world camera's clock and the clock
of the head rigid body that carries it (:func:`gazelog.sync.align.align_camera_to_head`).
Anchors (Pupil's system start time, Motive's Capture Start Time, a VR PC's ticks) place a
node on Unix time, each with its own uncertainty.

The reference is the best-anchored node (a ROS clock, which already is Unix time, else the
Pupil recording with the most precise anchor). Every node joined to it by edges gets its map
through the chain of fits, which are precise to a millisecond, instead of through its own
anchor, which may be seconds off (Motive's PC clock). Then the joined group as a whole is
placed on Unix time by all its anchors together (weighted by their uncertainty), with its rate
chosen so that the anchored host clocks run at the Unix rate on average, since the files hold
no second anchor that could tell their drift. Nodes that no edge reaches keep their anchor map
(and a warning); a node with neither an edge nor an anchor is an error, unless it is the only
clock of the session (then its device time is taken as the session time, with a warning).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from gazelog.clock import ClockModel
from gazelog.converters.source import ClockAnchor, ClockInfo, DeviceStream, DeviceVideo
from gazelog.errors import SyncError
from gazelog.sync.align import CameraHeadAlignment, align_camera_to_head
from gazelog.sync.anchors import AnchorEstimate, LinearMap, from_anchors

Node = tuple[str, int]
#: Signal fits run this many at a time.
FIT_THREADS = 2
#: A fit below this confidence is kept but reported as a warning.
CONFIDENCE_WARNING = 0.5
#: Margin of a clock segment's validity beyond its first and last sample.
SEGMENT_MARGIN_NS = 1_000_000_000


@dataclass(frozen=True)
class HeadCameraPair:
    """A world camera and the head rigid body it is mounted on."""

    participant: str
    video: DeviceVideo
    head: DeviceStream


@dataclass(frozen=True)
class LinkFit:
    """One signal fit (camera clock segment → head clock) and its outcome."""

    participant: str
    camera: Node
    head: Node
    alignment: CameraHeadAlignment | None
    error: str = ""

    @property
    def camera_to_head(self) -> LinearMap:
        assert self.alignment is not None
        a = self.alignment
        return LinearMap(a.pivot_ns, a.offset_ns, a.drift_ppm)


@dataclass(frozen=True)
class SyncSolution:
    clocks: dict[str, ClockModel]
    reference: str
    links: tuple[LinkFit, ...]
    warnings: tuple[str, ...]
    #: Per clock id: how it was placed and the quality figures (also in ``ClockModel.quality``).
    report: dict[str, dict[str, Any]] = field(default_factory=dict)

    def mount(self, participant: str) -> CameraHeadAlignment | None:
        for link in self.links:
            if link.participant == participant and link.alignment is not None:
                return link.alignment
        return None


Aligner = Callable[..., CameraHeadAlignment]


def _mask(seg: np.ndarray[Any, Any] | None, n: int, s: int) -> np.ndarray[Any, np.dtype[np.bool_]]:
    return np.ones(n, dtype=bool) if seg is None else np.asarray(seg) == s


def _guess(est: dict[Node, AnchorEstimate], cam: Node, head: Node, t_cam: int, t_head: int) -> tuple[int, int]:
    """The anchors' guess of head time − camera time, and how far off it may be."""
    if cam in est and head in est:
        to_unix = est[cam].map(t_cam)
        head_time = est[head].map.inverse()(to_unix)
        err = 4 * (est[cam].uncertainty_ns + est[head].uncertainty_ns) + 2_000_000_000
        return head_time - t_cam, min(max(err, 3_000_000_000), 60_000_000_000)
    # No anchors to go by: assume the recordings started within half a minute of each other.
    return t_head - t_cam, 30_000_000_000


def _fit_one(pair: HeadCameraPair, s: int, est: dict[Node, AnchorEstimate], align: Aligner) -> LinkFit:
    v, h = pair.video, pair.head
    m = _mask(v.segment, len(v.t_device_ns), s)
    cam, head = (v.clock, s), (h.clock, 0)
    t_cam = int(v.t_device_ns[m][0]) if m.any() else 0
    offset, max_lag = _guess(est, cam, head, t_cam, int(h.t_device_ns[0]) if h.count else 0)
    q = np.column_stack([h.columns[c] for c in ("qx", "qy", "qz", "qw")])
    try:
        if v.intrinsics is None:
            raise SyncError(f"{v.stream_id}: no camera intrinsics, so no rotation speed from the video")
        a = align(
            h.t_device_ns,
            q,
            video=v.path,
            video_t_ns=v.t_device_ns[m],
            frame_index=v.frame_index[m],
            intrinsics=v.intrinsics,
            initial_offset_ns=offset,
            max_lag_ns=max_lag,
            head_p_m=np.column_stack([h.columns[c] for c in ("x_m", "y_m", "z_m")]),
        )
        return LinkFit(pair.participant, cam, head, a)
    except SyncError as exc:
        return LinkFit(pair.participant, cam, head, None, exc.message)
    except cv2.error as exc:
        # Video OpenCV cannot work on (odd sizes, a broken stream) spoils the fit, not the session.
        return LinkFit(pair.participant, cam, head, None, f"OpenCV failed on {v.path.name}: {exc.msg}")


def _fit_links(pairs: Sequence[HeadCameraPair], est: dict[Node, AnchorEstimate], align: Aligner) -> list[LinkFit]:
    jobs = [
        (pair, s)
        for pair in pairs
        for s in ([0] if pair.video.segment is None else sorted(set(np.asarray(pair.video.segment).tolist())))
    ]
    if len(jobs) <= 1:
        return [_fit_one(pair, s, est, align) for pair, s in jobs]
    # Threads, not processes: decoding, optical flow and the FFTs release the GIL, and the
    # arrays stay shared. Two fits at a time use the two cores a session's worker has.
    with ThreadPoolExecutor(max_workers=FIT_THREADS) as pool:
        return list(pool.map(lambda job: _fit_one(job[0], job[1], est, align), jobs))


def _reference(nodes: Sequence[Node], est: dict[Node, AnchorEstimate], unix: set[str]) -> Node | None:
    for n in nodes:
        if n[0] in unix:
            return n
    anchored = [n for n in nodes if n in est]
    return min(anchored, key=lambda n: est[n].uncertainty_ns) if anchored else None


def _propagate(start: Node, start_map: LinearMap, links: Sequence[LinkFit]) -> dict[Node, LinearMap]:
    maps = {start: start_map}
    changed = True
    while changed:
        changed = False
        for link in links:
            if link.alignment is None:
                continue
            g = link.camera_to_head
            if link.camera in maps and link.head not in maps:
                maps[link.head] = g.inverse().then(maps[link.camera])
                changed = True
            elif link.head in maps and link.camera not in maps:
                maps[link.camera] = g.then(maps[link.head])
                changed = True
    return maps


def _place_group(maps: dict[Node, LinearMap], est: dict[Node, AnchorEstimate]) -> dict[Node, LinearMap]:
    """Shift (and re-rate) a joined group so that all its anchors agree with it on average."""
    anchored = [n for n in maps if n in est]
    if not anchored:
        return maps
    w_all, r_all, u_all = [], [], []
    for n in anchored:
        for a in est[n].anchors:
            w_all.append(1.0 / max(a.uncertainty_ns, 1) ** 2)
            r_all.append(float(a.unix_ns - maps[n](a.device_ns)))
            u_all.append(a.unix_ns)
    w = np.array(w_all)
    shift = float(np.sum(w * np.array(r_all)) / w.sum())
    u0 = int(np.array(u_all, dtype=np.int64)[int(np.argmax(w))])
    wn = np.array([1.0 / max(est[n].uncertainty_ns, 1) ** 2 for n in anchored])
    drifts = np.array([maps[n].drift_ppm for n in anchored])
    delta_ppm = -float(np.sum(wn * drifts) / wn.sum())
    correction = LinearMap(u0, round(shift), delta_ppm)
    return {n: m.then(correction) for n, m in maps.items()}


def solve_session(
    clocks: Sequence[ClockInfo],
    anchors: Sequence[ClockAnchor],
    pairs: Sequence[HeadCameraPair],
    spans: Mapping[Node, tuple[int, int]],
    *,
    align: Aligner = align_camera_to_head,
) -> SyncSolution:
    """Clock models for every clock segment in ``spans`` (device-time first and last sample)."""
    unix = {c.clock_id for c in clocks if c.is_unix}
    by_node: dict[Node, list[ClockAnchor]] = {}
    for a in anchors:
        by_node.setdefault((a.clock, a.segment), []).append(a)
    est = {n: e for n, lst in by_node.items() if (e := from_anchors(lst)) is not None}
    links = _fit_links(pairs, est, align)
    warnings = [f"{lk.camera[0]} ↔ {lk.head[0]}: signal fit failed: {lk.error}" for lk in links if lk.error]
    nodes = sorted(spans)
    placed: dict[Node, tuple[LinearMap, str]] = {}
    ref = _reference(nodes, est, unix)
    while True:
        todo = [n for n in nodes if n not in placed]
        if not todo:
            break
        start = ref if ref is not None and ref not in placed else _reference(todo, est, unix)
        if start is None:
            if len(nodes) == 1:
                # Session times cannot be negative: a clock with a negative epoch starts at 1970 instead.
                shift = max(0, -spans[todo[0]][0])
                placed[todo[0]] = (LinearMap(0, shift), "unanchored")
                how = "its device time is the session time" if not shift else "its first sample is put at 1970-01-01"
                warnings.append(f"clock {todo[0][0]!r} has no anchor: {how}; its times are not Unix time")
                continue
            raise SyncError(
                f"clock {todo[0][0]!r} (segment {todo[0][1]}) has no anchor and no signal fit to another clock; "
                "it cannot be placed on the session clock"
            )
        start_map = LinearMap(0, 0) if start[0] in unix else est[start].map
        group = _propagate(start, start_map, links)
        if start[0] not in unix and not any(n[0] in unix for n in group):
            group = _place_group(group, est)
        for n, m in group.items():
            if n in placed or n not in spans:
                continue
            method = "identity" if n[0] in unix else ("signal" if len(group) > 1 else "anchor")
            placed[n] = (m, method)
            if method == "anchor" and len(nodes) > 1:
                warnings.append(
                    f"clock {n[0]!r} is placed by its anchors only ({est[n].sources}, "
                    f"±{est[n].uncertainty_ns / 1e6:.0f} ms): no signal fit joins it to the others"
                )
    models, report = _models(placed, spans, links, est, ref)
    for cid, r in report.items():
        if r.get("confidence", 1.0) < CONFIDENCE_WARNING:
            warnings.append(f"clock {cid!r}: low sync confidence {r['confidence']:.2f}")
    reference = ref[0] if ref else (nodes[0][0] if nodes else "")
    return SyncSolution(models, reference, tuple(links), tuple(warnings), report)


def _models(
    placed: dict[Node, tuple[LinearMap, str]],
    spans: Mapping[Node, tuple[int, int]],
    links: Sequence[LinkFit],
    est: dict[Node, AnchorEstimate],
    ref: Node | None,
) -> tuple[dict[str, ClockModel], dict[str, dict[str, Any]]]:
    models: dict[str, ClockModel] = {}
    report: dict[str, dict[str, Any]] = {}
    for cid in sorted({n[0] for n in placed}):
        nodes = sorted(n for n in placed if n[0] == cid)
        ranges = []
        for n in nodes:
            m = placed[n][0]
            lo, hi = spans[n]
            ranges.append([m(lo) - SEGMENT_MARGIN_NS, m(hi) + SEGMENT_MARGIN_NS + 1])
        for i in range(1, len(ranges)):
            if ranges[i][0] < ranges[i - 1][1]:
                # Margins of neighbouring segments meet half way; real overlap is an error.
                if placed[nodes[i]][0](spans[nodes[i]][0]) <= placed[nodes[i - 1]][0](spans[nodes[i - 1]][1]):
                    raise SyncError(
                        f"clock {cid!r}: segment {i} (after a clock reset) overlaps segment {i - 1} in session time"
                    )
                mid = (placed[nodes[i]][0](spans[nodes[i]][0]) + placed[nodes[i - 1]][0](spans[nodes[i - 1]][1])) // 2
                ranges[i - 1][1], ranges[i][0] = mid, mid
        segments = tuple(placed[n][0].segment(r[0], r[1]) for n, r in zip(nodes, ranges, strict=True))
        methods = {placed[n][1] for n in nodes}
        method = "signal" if "signal" in methods else methods.pop()
        quality: dict[str, float] = {}
        fits = [lk for lk in links if lk.alignment is not None and (lk.camera[0] == cid or lk.head[0] == cid)]
        if fits and method == "signal":
            quality["residual_rms_ms"] = max(lk.alignment.residual_rms_ms for lk in fits if lk.alignment)
            quality["correlation_peak"] = min(lk.alignment.correlation_peak for lk in fits if lk.alignment)
            quality["confidence"] = min(lk.alignment.confidence for lk in fits if lk.alignment)
            quality["windows"] = float(sum(sum(lk.alignment.inliers) for lk in fits if lk.alignment))
        anchored = [n for n in nodes if n in est]
        if anchored:
            quality["anchor_uncertainty_ms"] = min(est[n].uncertainty_ns for n in anchored) / 1e6
        first = placed[nodes[0]][0]
        desc = "reference clock of the session" if ref is not None and ref[0] == cid else ""
        models[cid] = ClockModel(cid, segments, method=method, quality=quality, description=desc)
        report[cid] = {
            "method": method,
            "segments": len(segments),
            "drift_ppm": first.drift_ppm,
            "offset_s": first.offset_ns / 1e9,
            **quality,
        }
    return models, report

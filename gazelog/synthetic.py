"""A small synthetic two-person session written straight into the format.

This is the demo's and the benchmarks' data source until the study simulator writes real
device files: two participants facing each other across a table, each with a head and a
right-wrist rigid body at 120 Hz, Pupil-like gaze at 60 Hz, two pupil streams at 120 Hz, a
30 Hz world video, trial segments and calibration notifications, on device clocks with
known offsets and drifts.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.clock import ClockModel, ClockSegment
from gazelog.formats.mcap_io import CameraIntrinsics
from gazelog.formats.writer import SessionWriter
from gazelog.timebase import NS_PER_S

#: 2026-03-02 10:00:00 UTC, the synthetic session's start.
START_NS = 1_772_445_600 * NS_PER_S
WORLD_SIZE = (320, 240)


@dataclass
class SyntheticStream:
    kind: str
    stream_id: str
    t_ns: npt.NDArray[np.int64]
    columns: dict[str, Any]
    info: dict[str, Any] = field(default_factory=dict)


def _ticks(
    duration_s: float, rate_hz: float, jitter_ns: int, rng: np.random.Generator, start_ns: int
) -> npt.NDArray[np.int64]:
    n = int(duration_s * rate_hz)
    base = start_ns + np.rint(np.arange(n) * (NS_PER_S / rate_hz)).astype(np.int64)
    if jitter_ns:
        base = base + rng.integers(-jitter_ns, jitter_ns + 1, size=n)
    return np.sort(base)


def _smooth(rng: np.random.Generator, n: int, scale: float, width: int) -> npt.NDArray[np.float64]:
    noise = rng.normal(size=n + width)
    kernel = np.hanning(width)
    kernel /= kernel.sum()
    out: npt.NDArray[np.float64] = np.convolve(noise, kernel, mode="valid")[:n] * scale * np.sqrt(width)
    return out


def participant_streams(
    pid: str, side: float, duration_s: float, rng: np.random.Generator, start_ns: int = START_NS
) -> list[SyntheticStream]:
    """One participant's poses, gaze and pupil streams (``side`` is +1 or -1: which side of the table)."""
    out: list[SyntheticStream] = []
    t_pose = _ticks(duration_s, 120.0, 0, rng, start_ns)
    n = len(t_pose)
    yaw = np.deg2rad(90.0 * -side) + np.deg2rad(_smooth(rng, n, 8.0, 121))
    pitch = np.deg2rad(-20.0 + _smooth(rng, n, 5.0, 121))
    q_head = Rotation.from_euler("ZY", np.column_stack([yaw, -pitch])).as_quat()
    head = np.column_stack(
        [
            0.02 * _smooth(rng, n, 1.0, 241),
            side * 0.7 + 0.02 * _smooth(rng, n, 1.0, 241),
            1.2 + 0.01 * _smooth(rng, n, 1.0, 241),
        ]
    )
    phase = 2 * np.pi * (t_pose - start_ns) / NS_PER_S / 6.0
    wrist = np.column_stack(
        [0.15 * np.sin(phase), side * (0.45 - 0.2 * (1 + np.cos(phase)) / 2), 0.85 + 0.05 * np.sin(2 * phase)]
    )
    q_wrist = Rotation.from_euler("Z", yaw[:, None] * 0.5).as_quat()
    for name, pos, q in (("head", head, q_head), ("wrist", wrist, q_wrist)):
        cols = {
            "x_m": pos[:, 0],
            "y_m": pos[:, 1],
            "z_m": pos[:, 2],
            "qx": q[:, 0],
            "qy": q[:, 1],
            "qz": q[:, 2],
            "qw": q[:, 3],
        }
        out.append(
            SyntheticStream(
                "pose",
                f"{pid}/{name}",
                t_pose,
                cols,
                {
                    "device": "OptiTrack Motive 3.1",
                    "clock": "motive",
                    "participant": pid,
                    "rate_hz": 120.0,
                    "frame_id": "world",
                    "child_frame_id": f"{pid}/{name}",
                },
            )
        )
    t_gaze = _ticks(duration_s, 60.0, 300_000, rng, start_ns)
    m = len(t_gaze)
    nx = np.clip(0.5 + _smooth(rng, m, 0.08, 31), 0.02, 0.98)
    ny = np.clip(0.45 + _smooth(rng, m, 0.06, 31), 0.02, 0.98)
    conf = np.clip(rng.normal(0.93, 0.03, m), 0.0, 1.0)
    blink = rng.random(m) < 0.01
    conf[blink] = rng.uniform(0.0, 0.3, blink.sum())
    depth = 0.8 + 0.2 * rng.random(m)
    px, py = (nx - 0.5) * depth * 1.2, (0.5 - ny) * depth * 0.9
    point = np.column_stack([px, py, depth])
    e0 = np.array([0.03, 0.02, -0.02])
    e1 = np.array([-0.03, 0.02, -0.02])
    n0 = (point - e0) / np.linalg.norm(point - e0, axis=1, keepdims=True)
    n1 = (point - e1) / np.linalg.norm(point - e1, axis=1, keepdims=True)
    gaze = {"confidence": conf, "norm_x": nx, "norm_y": ny, "point_x_m": px, "point_y_m": py, "point_z_m": depth}
    for k, (c, nn) in enumerate(((e0, n0), (e1, n1))):
        for a, axis in enumerate("xyz"):
            gaze[f"eye{k}_center_{axis}_m"] = np.full(m, c[a])
            gaze[f"eye{k}_normal_{axis}"] = nn[:, a]
    gaze["eyes"] = np.full(m, 3)
    clock = f"{pid}/pupil"
    out.append(
        SyntheticStream(
            "gaze",
            f"{pid}/gaze",
            t_gaze,
            gaze,
            {
                "device": "Pupil Labs Core (Pupil Capture 3.5)",
                "clock": clock,
                "participant": pid,
                "rate_hz": 60.0,
                "frame_id": f"{pid}/world_camera_optical",
            },
        )
    )
    for eye in (0, 1):
        t_p = _ticks(duration_s, 120.0, 400_000, rng, start_ns)
        k = len(t_p)
        theta = np.deg2rad(90 + _smooth(rng, k, 4.0, 31))
        phi = np.deg2rad(-90 + _smooth(rng, k, 4.0, 31))
        normal = np.column_stack([np.sin(theta) * np.cos(phi), np.cos(theta), np.sin(theta) * np.sin(phi)])
        pupil = {
            "eye_id": np.full(k, eye),
            "confidence": np.clip(rng.normal(0.9, 0.05, k), 0, 1),
            "norm_x": 0.5 + _smooth(rng, k, 0.03, 31),
            "norm_y": 0.5 + _smooth(rng, k, 0.03, 31),
            "diameter_px": 40 + _smooth(rng, k, 2.0, 61),
            "diameter_3d_mm": 3.5 + _smooth(rng, k, 0.2, 121),
            "model_confidence": np.full(k, 0.85),
            "theta_rad": theta,
            "phi_rad": phi,
            "circle_normal_x": normal[:, 0],
            "circle_normal_y": normal[:, 1],
            "circle_normal_z": normal[:, 2],
        }
        out.append(
            SyntheticStream(
                "pupil",
                f"{pid}/pupil{eye}",
                t_p,
                pupil,
                {
                    "device": "Pupil Labs Core (Pupil Capture 3.5)",
                    "clock": clock,
                    "participant": pid,
                    "rate_hz": 120.0,
                    "frame_id": f"{pid}/eye{eye}_camera",
                },
            )
        )
    return out


def trial_streams(
    pid: str, duration_s: float, rng: np.random.Generator, start_ns: int = START_NS
) -> list[SyntheticStream]:
    """Trial segments every few seconds, alternating actions and cup conditions."""
    starts = np.arange(2.0, duration_s - 4.0, 6.0)
    t = start_ns + np.rint(starts * NS_PER_S).astype(np.int64)
    k = len(t)
    actions = ["pick_and_place", "handover", "reception"]
    conditions = ["empty", "half", "full"]
    cols = {
        "duration_ns": np.rint(rng.uniform(2.5, 4.0, k) * NS_PER_S).astype(np.int64),
        "trial_id": [f"{pid}-t{i:03d}" for i in range(k)],
        "action": [actions[i % 3] for i in range(k)],
        "condition": [conditions[(i // 3) % 3] for i in range(k)],
        "object_name": [f"cup_{conditions[(i // 3) % 3]}" for i in range(k)],
    }
    return [
        SyntheticStream(
            "trial",
            f"{pid}/trials",
            t,
            cols,
            {"device": "Pupil Capture annotations", "clock": f"{pid}/pupil", "participant": pid},
        )
    ]


def _clock(clock_id: str, offset_s: float, drift_ppm: float, start_ns: int, stop_ns: int) -> ClockModel:
    # Device time d maps to sync time s = d + offset + drift (d - pivot), pivot at the session start.
    offset_ns = int(offset_s * NS_PER_S)
    pivot = start_ns - offset_ns
    return ClockModel(
        clock_id,
        (ClockSegment(start_ns - NS_PER_S, stop_ns + NS_PER_S, offset_ns, drift_ppm, pivot),),
        method="truth",
        description="synthetic device clock (known offset and drift)",
    )


def world_images(t_ns: npt.NDArray[np.int64], seed: int, quality: int = 80) -> Iterator[bytes]:
    """A textured scene that drifts with time, JPEG-encoded frame by frame (lazily)."""
    w, h = WORLD_SIZE
    rng = np.random.default_rng(seed)
    texture = cv2.GaussianBlur(rng.integers(0, 255, (h * 2, w * 2, 3), dtype=np.uint8), (0, 0), 3)
    for i, t in enumerate(t_ns.tolist()):
        s = (t - int(t_ns[0])) / NS_PER_S
        ox, oy = int(w / 2 + w / 3 * np.sin(s / 3)), int(h / 2 + h / 4 * np.cos(s / 4))
        frame = texture[oy : oy + h, ox : ox + w].copy()
        cv2.rectangle(frame, (0, int(h * 0.65)), (w, h), (90, 120, 160), -1)
        cx = int(w * (0.5 + 0.3 * np.sin(s)))
        cv2.circle(frame, (cx, int(h * 0.6)), 18, (240, 240, 250), -1)
        cv2.putText(frame, f"{i}", (5, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
        ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:  # pragma: no cover - OpenCV fails only on an invalid image
            raise RuntimeError("JPEG encoding failed")
        yield buf.tobytes()


def write_synthetic_session(
    sw: SessionWriter, *, duration_s: float, seed: int, video: bool = True, start_ns: int = START_NS
) -> None:
    """Fill a session writer with the synthetic two-person session (participants ``p1``, ``p2``)."""
    rng = np.random.default_rng(seed)
    stop_ns = start_ns + int(duration_s * NS_PER_S)
    streams: list[SyntheticStream] = []
    clocks = {"motive": _clock("motive", 0.0, 0.0, start_ns, stop_ns)}
    for pid, side in (("p1", -1.0), ("p2", 1.0)):
        streams += participant_streams(pid, side, duration_s, rng, start_ns)
        streams += trial_streams(pid, duration_s, rng, start_ns)
        # Pupil time has an arbitrary epoch (the host's uptime, typically): hours, not decades.
        uptime_s = float(rng.uniform(1e3, 1e5))
        clocks[f"{pid}/pupil"] = _clock(
            f"{pid}/pupil", start_ns / NS_PER_S - uptime_s, float(rng.uniform(-50, 50)), start_ns, stop_ns
        )
    for clock in clocks.values():
        sw.add_clock(clock)
    for s in streams:
        t_dev = clocks[s.info["clock"]].to_device(s.t_ns)
        sw.add_stream(s.kind, s.stream_id, s.t_ns, s.columns, t_device_ns=t_dev, **s.info)
    for pid in ("p1", "p2"):
        t_world = _ticks(duration_s, 30.0, 1_000_000, rng, start_ns)
        clock = clocks[f"{pid}/pupil"]
        w, h = WORLD_SIZE
        intr = CameraIntrinsics(
            w, h, ((w * 0.8, 0.0, w / 2), (0.0, w * 0.8, h / 2), (0.0, 0.0, 1.0)), (-0.3, 0.1, 0.0, 0.0, 0.0)
        )
        sw.add_video(
            f"{pid}/world",
            t_world,
            np.arange(len(t_world)),
            width_px=w,
            height_px=h,
            images=world_images(t_world, seed + (pid == "p2")) if video else None,
            intrinsics=intr,
            gaze_stream=f"{pid}/gaze",
            t_device_ns=clock.to_device(t_world),
            device="Pupil Labs Core world camera",
            clock=f"{pid}/pupil",
            participant=pid,
            rate_hz=30.0,
            frame_id=f"{pid}/world_camera_optical",
        )
        camera = {
            "resolution": [w, h],
            "camera_matrix": [list(r) for r in intr.camera_matrix],
            "dist_coefs": [list(intr.distortion)],
            "cam_type": "radial",
        }
        sw.add_attachment(f"{pid}/world.intrinsics.json", json.dumps(camera).encode(), "application/json")
        sw.add_static_transform(
            f"{pid}/head",
            f"{pid}/world_camera_optical",
            (0.08, 0.0, 0.02),
            tuple(Rotation.from_euler("ZX", [-90, -90], degrees=True).as_quat()),
        )
    sw.add_metadata("synthetic", {"seed": seed, "duration_s": duration_s})

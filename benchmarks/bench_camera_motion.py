"""World-camera motion for clock alignment: frame reading, angular velocity, the whole alignment.

Target (the issue): a 10-minute recording aligns in ≲ 5 s on one core, i.e. ``align_camera_to_head``
with its default ``max_frames = 3600`` (it analyses at most that many frames, in windows spread
over the recording) costs at most about 1.3 ms per analysed frame plus its fixed work.

* ours: :func:`gazelog.converters.video.gray_frames` (MJPEG packets decoded straight to 1/2-size
  grayscale, unneeded packets skipped undecoded), :func:`gazelog.converters.video.jpeg_frames`
  (packets passed through), :func:`gazelog.sync.camera_motion.camera_angular_velocity` (flow,
  bearings, RANSAC rotation per frame pair) and :func:`gazelog.sync.align.align_camera_to_head`
  for one participant of a simulated handover session (its world video, Motive CSV head poses).
* baseline, measured in the same run on the same file: ``cv2.VideoCapture.read()`` +
  ``cv2.cvtColor(BGR2GRAY)`` of every frame, i.e. what reading frames for optical flow costs
  without packet access. speedup = baseline time per frame / ours (> 1: faster than merely
  decoding the frames the usual way).

OpenCV and OpenBLAS run with one thread (one core). The alignment's figure for 10 minutes is
extrapolated from the measured run: its per-frame cost times 3600 frames plus what it spends
outside the tracking. ``--accuracy`` also simulates more sessions (normal clocks, and the stress
case: Motive PC clock ±5 s, drifts ±100 ppm) and prints the alignment errors against the truth.

    /work/venv/bin/python benchmarks/bench_camera_motion.py                    # simulates seed 0 (~1 min)
    /work/venv/bin/python benchmarks/bench_camera_motion.py --raw /tmp/raw/handover
    /work/venv/bin/python benchmarks/bench_camera_motion.py --raw /tmp/raw/handover --accuracy 1,2 --stress 1,2
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core; set before numpy loads OpenBLAS

import argparse
import dataclasses
import json
import statistics
import time
from pathlib import Path
from typing import Any

import _common as C
import cv2
import msgpack
import numpy as np
from scipy.spatial.transform import Rotation

from gazelog.clock import ClockModel
from gazelog.converters.motive import read_motive
from gazelog.converters.video import gray_frames, jpeg_frames
from gazelog.formats.mcap_io import CameraIntrinsics
from gazelog.simulate.handover import simulate_handover
from gazelog.simulate.params import DEFAULT_PARAMS, HandoverParams
from gazelog.sync.align import align_camera_to_head
from gazelog.sync.camera_motion import camera_angular_velocity

SESSION = "pair1_rep1"
TEN_MINUTES_FRAMES = 3600
TARGET_S = 5.0
STRESS = dataclasses.replace(
    DEFAULT_PARAMS,
    clocks=dataclasses.replace(
        DEFAULT_PARAMS.clocks,
        motive_pc_error_s=(-5.0, 5.0),
        motive_drift_ppm=(-100.0, 100.0),
        pupil_drift_ppm=(-100.0, 100.0),
    ),
)


def _recording(raw: Path, participant: str) -> tuple[Path, np.ndarray[Any, Any], CameraIntrinsics]:
    rec = raw / "sessions" / SESSION / "pupil" / participant / "000"
    entry = msgpack.unpackb((rec / "world.intrinsics").read_bytes())["(640, 480)"]
    intr = CameraIntrinsics(
        640, 480, tuple(tuple(float(v) for v in r) for r in entry["camera_matrix"]), tuple(entry["dist_coefs"][0])
    )
    t = np.rint(np.load(rec / "world_timestamps.npy") * 1e9).astype(np.int64)
    return rec / "world.mp4", t, intr


def _baseline(video: Path) -> tuple[int, float]:
    cap = cv2.VideoCapture(str(video), cv2.CAP_FFMPEG)
    n, c0 = 0, time.process_time()
    while True:
        ok, img = cap.read()
        if not ok:
            break
        cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        n += 1
    cap.release()
    return n, time.process_time() - c0


def _cpu(fn: Any) -> tuple[Any, float]:
    c0 = time.process_time()
    out = fn()
    return out, time.process_time() - c0


def _align(raw: Path, participant: str, guess_error_s: float | None) -> tuple[dict[str, Any], float, int]:
    """One alignment against the truth: errors, CPU seconds, frames analysed."""
    truth = raw / "truth" / SESSION
    clocks = json.loads((truth / "clocks.json").read_text())
    motive = ClockModel.from_json(clocks["clocks"]["motive"])
    pupil = ClockModel.from_json(clocks["clocks"][f"{participant}/pupil"])
    (csv,) = (raw / "sessions" / SESSION / "motive").glob("*.csv")
    head = read_motive(csv, rigid_bodies={f"{participant}_head": (participant, "head")}, markers=False)
    h = head.stream(f"{participant}/head")
    video, t, intr = _recording(raw, participant)
    true_off = motive.to_device(pupil.to_sync(t)) - t
    if guess_error_s is None:  # what the recorded anchors say (Pupil system start, Motive Capture Start Time)
        pa, ma = clocks["anchors"][f"{participant}/pupil"], clocks["anchors"]["motive"]
        guess = round(pa["start_time_system_s"] * 1e9) - round(pa["start_time_synced_s"] * 1e9)
        guess -= ma["take_start_ns"] + ma["pc_clock_error_ns"]
    else:
        guess = int(true_off[len(t) // 2] + guess_error_s * 1e9)
    al, cpu = _cpu(
        lambda: align_camera_to_head(
            h.t_device_ns,
            np.column_stack([h.columns[c] for c in ("qx", "qy", "qz", "qw")]),
            video,
            t,
            np.arange(len(t)),
            intr,
            initial_offset_ns=int(guess),
            head_p_m=np.column_stack([h.columns[c] for c in ("x_m", "y_m", "z_m")]),
        )
    )
    err_ms = np.abs(al.head_time(t) - t - true_off) / 1e6
    mount = json.loads((truth / "scene.json").read_text())["participants"][participant]["camera_mount"]
    mount_deg = np.degrees(
        (Rotation.from_quat(mount["q_xyzw"]).inv() * Rotation.from_quat(al.mount_q_xyzw)).magnitude()
    )
    res = {
        "guess_error_s": (guess - int(true_off[len(t) // 2])) / 1e9,
        "median_ms": float(np.median(err_ms)),
        "max_ms": float(err_ms.max()),
        "mount_deg": float(mount_deg),
        "drift_ppm": al.drift_ppm,
        "true_drift_ppm": float((true_off[-1] - true_off[0]) / (t[-1] - t[0]) * 1e6),
        "confidence": al.confidence,
    }
    return res, cpu, min(len(t), TEN_MINUTES_FRAMES)


def _speed_table(raw: Path) -> None:
    video, t, intr = _recording(raw, "p1")
    n, base_s = _baseline(video)
    per_base = base_s / n
    _, gray_s = _cpu(lambda: sum(1 for _ in gray_frames(video, range(n), reduce=2)))
    third = list(range(0, n, 3))
    _, third_s = _cpu(lambda: sum(1 for _ in gray_frames(video, third, reduce=2)))
    _, jpeg_s = _cpu(lambda: sum(1 for _ in jpeg_frames(video)))
    motion, flow_s = _cpu(lambda: camera_angular_velocity(video, t, np.arange(len(t)), intr))
    _, align_cpu, frames = _align(raw, "p1", 3.0)
    rest = max(align_cpu - flow_s * frames / n, 0.0)
    ten_min = flow_s / n * TEN_MINUTES_FRAMES + rest

    def row(label: str, n_frames: int, cpu_s: float, target_s: float | None = None) -> list[str]:
        per = cpu_s / n_frames
        target = "-" if target_s is None else f"≤ {C.fmt_s(target_s)}"
        ok = None if target_s is None else per <= target_s
        speed = C.fmt_ratio(per_base / per)
        return [label, f"{1 / per:.0f} frames/s", C.fmt_s(per), target, C.fmt_s(per_base), speed, C.verdict(ok)]

    rows = [
        ["baseline: VideoCapture.read + cvtColor", f"{n / base_s:.0f} frames/s", C.fmt_s(per_base), "-", "-", "-", "-"],
        row("gray_frames 1/2, every frame", n, gray_s),
        row("gray_frames 1/2, every 3rd frame", len(third), third_s),
        row("jpeg_frames (MJPEG passthrough)", n, jpeg_s),
        row("camera_angular_velocity", n, flow_s, TARGET_S / TEN_MINUTES_FRAMES),
        [f"align_camera_to_head ({frames} frames)", C.fmt_s(align_cpu), C.fmt_s(align_cpu), "-", "-", "-", "-"],
        [
            "align, 10 min (3600 frames, extrapolated)",
            C.fmt_s(ten_min),
            C.fmt_s(ten_min),
            f"≤ {TARGET_S:g} s",
            "-",
            "-",
            C.verdict(ten_min <= TARGET_S),
        ],
    ]
    C.print_table(
        f"{video.name}: {n} frames 640x480 MJPEG, {len(motion.t_device_ns)} rates measured; times are process CPU",
        C.RESULT_HEADER,
        rows,
    )


def _accuracy(tmp: Path, raw: Path, seeds: list[int], stress: list[int], jobs: int) -> None:
    studies: list[tuple[str, Path]] = [("seed 0 (given)", raw)]
    for label, params, ss in (("seed", DEFAULT_PARAMS, seeds), ("stress seed", STRESS, stress)):
        for s in ss:
            out = tmp / f"{label.replace(' ', '-')}-{s}"
            p: HandoverParams = params
            simulate_handover(out, scale="small", seed=s, jobs=jobs, params=p)
            studies.append((f"{label} {s}", out))
    rows, med, worst, mounts = [], [], [], []
    for label, root in studies:
        for participant in ("p1", "p2"):
            for guess in (None, 4.9, -4.9):
                r, cpu, _ = _align(root, participant, guess)
                med.append(r["median_ms"])
                worst.append(r["max_ms"])
                mounts.append(r["mount_deg"])
                rows.append(
                    [
                        f"{label} {participant}",
                        "anchors" if guess is None else f"{guess:+g} s",
                        f"{r['guess_error_s']:+.2f} s",
                        f"{r['median_ms']:.2f}",
                        f"{r['max_ms']:.2f}",
                        f"{r['mount_deg']:.2f}",
                        f"{r['drift_ppm']:+.0f} / {r['true_drift_ppm']:+.0f}",
                        f"{r['confidence']:.2f}",
                        C.fmt_s(cpu),
                    ]
                )
    C.print_table(
        "Alignment against the truth (mapping error over every frame; mount angle error)",
        ("study", "guess", "guess error", "median ms", "max ms", "mount °", "drift ppm est/true", "conf", "cpu"),
        rows,
    )
    print(
        f"median error: median {statistics.median(med):.2f} ms, worst {max(med):.2f} ms (target ≤ 2 typical, ≤ 5); "
        f"max error worst {max(worst):.2f} ms; mount: median {statistics.median(mounts):.2f}°, "
        f"worst {max(mounts):.2f}° (target ≤ 1 typical, ≤ 2)"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--raw", type=Path, default=None, help="a simulated handover study (default: simulate seed 0)")
    p.add_argument("--accuracy", default="", help="also simulate these seeds (comma-separated) and check the errors")
    p.add_argument("--stress", default="", help="seeds of the stress case (±5 s Motive PC clock, ±100 ppm drifts)")
    p.add_argument("--jobs", type=int, default=2, help="simulation workers (default 2)")
    p.add_argument("--tmp", type=Path, default=None)
    args = p.parse_args()
    cv2.setNumThreads(1)
    with C.scratch(args.tmp, "bench-camera-motion-") as tmp:
        raw = args.raw
        if raw is None:
            raw = tmp / "handover"
            t0 = time.perf_counter()
            simulate_handover(raw, scale="small", seed=0, jobs=args.jobs)
            print(f"simulated the small handover study in {C.fmt_s(time.perf_counter() - t0)}")
        _speed_table(raw)
        seeds = [int(s) for s in args.accuracy.split(",") if s]
        stress = [int(s) for s in args.stress.split(",") if s]
        if seeds or stress:
            _accuracy(tmp, raw, seeds, stress, args.jobs)


if __name__ == "__main__":
    C.run(main)

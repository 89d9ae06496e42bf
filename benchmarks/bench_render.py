"""World-camera rendering of the handover study: ``WorldRenderer.render`` per 640x480 frame.

Target (the simulator's budget): at most 5 ms per frame on one core (the study at paper scale
renders about 100k frames on 2 cores).

* ours: :class:`gazelog.simulate.render.WorldRenderer` rendering a moving head camera (yaw and
  pitch sweeps, a little sway) over a scene where the partner's head and both right hands move
  and one cup travels across the table, alternating between the two participants' cameras.
* baselines, measured in the same run on the same frames: real time at 30 Hz (33.3 ms per
  frame), and ``cv2.imencode('.jpg', frame)`` at quality 90 (what writing the frames as an
  MJPEG stream, as Pupil Capture does, costs per frame).

Reported: median and mean ms per frame (wall and process CPU), the 90th percentile and the
maximum, and speedup = baseline / ours (> 1: faster than the baseline). OpenCV runs with one
thread unless ``--threads`` says otherwise.

    /work/venv/bin/python benchmarks/bench_render.py
    /work/venv/bin/python benchmarks/bench_render.py --frames 300 --save /tmp/frames   # also writes PNGs
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import _common as C
import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from gazelog.simulate import scene as S
from gazelog.simulate.camera import BODY_TO_OPTICAL, WorldCamera
from gazelog.simulate.kinematics import reach
from gazelog.simulate.render import WorldRenderer

TARGET_MS = 5.0
RATE_HZ = 30.0


def head_track(n: int, viewer: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Head positions (n, 3) and orientations (n, 4): sweeps of yaw and pitch with a little sway."""
    rng = np.random.default_rng([seed, viewer])
    t = np.arange(n) / RATE_HZ
    ph = rng.uniform(0, 2 * np.pi, 4)
    yaw = np.radians(25 * np.sin(2 * np.pi * 0.23 * t + ph[0]) + 10 * np.sin(2 * np.pi * 0.61 * t + ph[1]))
    pitch = np.radians(22 + 12 * np.sin(2 * np.pi * 0.17 * t + ph[2]))
    roll = np.radians(3 * np.sin(2 * np.pi * 0.31 * t + ph[3]))
    side = S.SIDES[viewer]
    rot = Rotation.from_euler("ZYX", np.stack([side.yaw_rad + yaw, pitch, roll], axis=1))
    sway = 0.03 * np.stack([np.sin(2 * np.pi * 0.11 * t), np.sin(2 * np.pi * 0.07 * t + 1), 0.3 * np.sin(t)], axis=1)
    return side.eyes + sway, rot.as_quat()


def moving_scene(n: int, seed: int) -> S.SceneState:
    """Cups at their start places (p1's full cup handed over across the table), hands reaching, heads moving."""
    s = np.linspace(0.0, 1.0, n)
    cups = np.array([[S.SIDES[p].slot("start", k) for k in range(3)] for p in (0, 1)]).reshape(6, 3)
    cups = np.repeat(cups[None], n, axis=0)
    giver, receiver = S.SIDES[0], S.SIDES[1]
    cups[:, 2] = reach(giver.slot("start", 2), receiver.slot("received", 0), s, bow=[0.0, 0.0, 0.25])
    heads_p, heads_q = zip(*(head_track(n, p, seed) for p in (0, 1)), strict=True)
    palms = np.stack(
        [reach(S.SIDES[p].hand_rest, S.SIDES[p].handover_point, np.abs(np.sin(np.pi * s))) for p in (0, 1)], 1
    )
    wrist_q = np.stack(
        [
            Rotation.from_euler("ZY", np.stack([np.full(n, S.SIDES[p].yaw_rad), np.radians(15 + 10 * s)], 1)).as_quat()
            for p in (0, 1)
        ],
        axis=1,
    )
    return S.SceneState(cups, np.stack(heads_p, 1), np.stack(heads_q, 1), palms, wrist_q)


def optical_pose(p_m: np.ndarray, q_body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The camera's optical frame from the head body pose (the world camera sits at the head origin here)."""
    return p_m, (Rotation.from_quat(q_body) * Rotation.from_matrix(BODY_TO_OPTICAL.T)).as_quat()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=600, help="frames rendered and timed (default 600: 20 s at 30 Hz)")
    p.add_argument("--seed", type=int, default=0, help="room seed and motion seed (default 0)")
    p.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads (default 1: one core)")
    p.add_argument("--quality", type=int, default=90, help="JPEG quality of the baseline (default 90)")
    p.add_argument("--save", type=Path, default=None, help="also write every 25th frame as PNG here")
    p.add_argument("--profile", action="store_true", help="cProfile 100 more frames (top 20 by own time)")
    args = p.parse_args()
    cv2.setNumThreads(args.threads)
    cam = WorldCamera()
    n = max(1, args.frames)
    state = moving_scene(n, args.seed)
    t0 = time.perf_counter()
    renderers = [WorldRenderer(cam, v, room_seed=args.seed) for v in (0, 1)]
    init_s = (time.perf_counter() - t0) / 2
    print(f"World-camera rendering, {cam.width_px}x{cam.height_px}, {n} frames, cv2 threads {cv2.getNumThreads()}")
    print(f"renderer set-up (textures, lens maps): {C.fmt_s(init_s)} per participant")

    def frame(i: int) -> np.ndarray:
        v = i % 2
        pos, q = optical_pose(state.heads_p_m[i, v], state.heads_q_xyzw[i, v])
        return renderers[v].render(pos, q, state, i)

    for i in range(min(10, n)):  # warm-up
        frame(i)
    wall, cpu, jpeg, sizes = [], [], [], []
    for i in range(n):
        w0, c0 = time.perf_counter(), time.process_time()
        img = frame(i)
        w1, c1 = time.perf_counter(), time.process_time()
        wall.append(w1 - w0)
        cpu.append(c1 - c0)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, args.quality])
        jpeg.append(time.perf_counter() - w1)
        sizes.append(len(buf) if ok else 0)
        if args.save is not None and i % 25 == 0:
            args.save.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(args.save / f"frame_{i:05d}_p{i % 2 + 1}.png"), img)

    med, mean = statistics.median(wall), statistics.fmean(wall)
    jpeg_med = statistics.median(jpeg)
    real_s = 1.0 / RATE_HZ
    rows = [
        [
            "ours: render, median per frame",
            C.fmt_s(med),
            C.fmt_s(statistics.median(cpu)),
            f"≤ {TARGET_MS:g} ms",
            C.fmt_s(jpeg_med),
            C.fmt_ratio(C.speedup(jpeg_med, med)),
            C.verdict(med * 1e3 <= TARGET_MS),
        ],
        [
            "ours: render, mean per frame",
            C.fmt_s(mean),
            C.fmt_s(statistics.fmean(cpu)),
            f"≤ {TARGET_MS:g} ms",
            C.fmt_s(statistics.fmean(jpeg)),
            C.fmt_ratio(C.speedup(statistics.fmean(jpeg), mean)),
            C.verdict(mean * 1e3 <= TARGET_MS),
        ],
        [
            "ours vs real time (30 Hz)",
            C.fmt_s(med),
            "-",
            "-",
            C.fmt_s(real_s),
            C.fmt_ratio(C.speedup(real_s, med)),
            "-",
        ],
        ["baseline: JPEG encode q" + str(args.quality), C.fmt_s(jpeg_med), "-", "-", "-", "-", "-"],
    ]
    C.print_table(
        f"{n} frames; p90 {C.fmt_s(float(np.percentile(wall, 90)))}, max {C.fmt_s(max(wall))}, "
        f"min {C.fmt_s(min(wall))}",
        C.RESULT_HEADER,
        rows,
    )
    hours = 100_000 * med / 2 / 3600
    print(
        f"JPEG size {statistics.fmean(sizes) / 1024:.0f} KiB per frame; "
        f"100k frames on 2 cores: ~{hours:.2f} h of rendering"
    )
    if args.profile:
        print("\ncProfile of 100 more frames:")
        C.profile(lambda: [frame(i % n) for i in range(100)], top=20, sort="tottime")


if __name__ == "__main__":
    C.run(main)

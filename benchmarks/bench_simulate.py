"""``gazelog simulate``: whole studies, against the issue's budgets.

Targets: ``simulate handover --scale small`` ≤ 30 s, ``--scale paper`` ≤ 10 minutes on 2 cores
(sessions in parallel); the haptic study has no budget of its own (it writes no video).

* ours: :func:`gazelog.simulate.handover.simulate_handover` and
  :func:`gazelog.simulate.haptic.simulate_haptic` with ``--jobs`` workers (default 2).
* baseline, from the same run: the recorded time the study holds (the Pupil recordings'
  durations, over every participant), so speedup = recorded seconds / wall seconds, the factor by
  which simulating is faster than recording. Also the bytes written.

    /work/venv/bin/python benchmarks/bench_simulate.py            # small scale
    /work/venv/bin/python benchmarks/bench_simulate.py --paper    # also paper scale (minutes, GBs)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import _common as C

from gazelog.simulate.handover import simulate_handover
from gazelog.simulate.haptic import simulate_haptic

TARGET_S = {"small": 30.0, "paper": 600.0}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--paper", action="store_true", help="also run the paper scale")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tmp", type=Path, default=None)
    args = p.parse_args()
    rows = []
    with C.scratch(args.tmp, "bench-simulate-") as tmp:
        for scale in ("small", "paper") if args.paper else ("small",):
            out = tmp / f"handover-{scale}"
            t0 = time.perf_counter()
            h = simulate_handover(out, scale=scale, seed=args.seed, jobs=args.jobs)
            wall = time.perf_counter() - t0
            rec = C.recorded_s(out)
            rows.append(
                [
                    f"handover {scale}",
                    f"{len(h.sessions)} sessions, {h.world_frames} frames",
                    C.fmt_s(wall),
                    f"≤ {C.fmt_s(TARGET_S[scale])}",
                    f"{rec:.0f} s recorded",
                    C.fmt_ratio(rec / wall),
                    C.fmt_bytes(C.dir_size(out)),
                    C.verdict(wall <= TARGET_S[scale]),
                ]
            )
            out = tmp / f"haptic-{scale}"
            t0 = time.perf_counter()
            r = simulate_haptic(out, scale=scale, seed=args.seed, jobs=args.jobs)
            wall = time.perf_counter() - t0
            rec = r.frames / 90.0
            rows.append(
                [
                    f"haptic {scale}",
                    f"{r.trajectories} trajectories",
                    C.fmt_s(wall),
                    "-",
                    f"{rec:.0f} s recorded",
                    C.fmt_ratio(rec / wall),
                    C.fmt_bytes(C.dir_size(out)),
                    C.verdict(None),
                ]
            )
    C.print_table(
        f"gazelog simulate, {args.jobs} jobs",
        ["study", "size", "wall", "target", "baseline", "speedup", "written", ""],
        rows,
    )


if __name__ == "__main__":
    C.run(main)

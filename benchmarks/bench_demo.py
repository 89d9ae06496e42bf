"""``gazelog demo`` end to end, and the handover analysis on its own, against the issue's budgets.

Targets (issue 6): ``gazelog demo --scale small`` ≤ 2 minutes, ``--scale paper`` ≤ 15 minutes
on 2 cores.

* ours: :func:`gazelog.demo.run_demo` (every stage, its time per stage), and
  :func:`gazelog.analysis.handover.analyze_handover` on the demo's dataset.
* baselines, from the same run: for the demo, the recorded time the simulated studies hold
  (speedup = recorded seconds / wall seconds); for the analysis, the time to read its input
  (the label tables, trials, carries and poses: :func:`load_handover_data`), so the ratio says
  what the analysis adds on top of reading.

    /work/venv/bin/python benchmarks/bench_demo.py            # small scale (about 40 s)
    /work/venv/bin/python benchmarks/bench_demo.py --paper    # also paper scale (about 10 minutes)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import _common as C

from gazelog.analysis.handover import analyze_handover
from gazelog.analysis.handover_data import load_handover_data
from gazelog.demo import run_demo
from gazelog.formats.reader import DatasetReader

TARGET_S = {"small": 120.0, "paper": 900.0}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--paper", action="store_true", help="also run the paper scale")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tmp", type=Path, default=None)
    args = p.parse_args()
    rows, stages = [], []
    with C.scratch(args.tmp, "bench-demo-") as tmp:
        for scale in ("small", "paper") if args.paper else ("small",):
            out = tmp / f"demo-{scale}"
            t0 = time.perf_counter()
            r = run_demo(out, scale=scale, seed=args.seed)
            wall = time.perf_counter() - t0
            rec = C.recorded_s(out / "raw" / "handover")
            rows.append(
                [
                    f"demo {scale}",
                    C.fmt_s(wall),
                    f"≤ {C.fmt_s(TARGET_S[scale])}",
                    f"{rec:.0f} s recorded",
                    C.fmt_ratio(rec / wall),
                    C.verdict(wall <= TARGET_S[scale]),
                ]
            )
            stages += [[scale, name, C.fmt_s(s), f"{100 * s / wall:.0f} %"] for name, s in r.timings.items()]
            with DatasetReader(r.dataset) as ds:
                read = C.repeat(lambda ds=ds: load_handover_data(ds, labels="auto"), 3, warmup=0)
            t0 = time.perf_counter()
            analyze_handover(r.dataset, tmp / f"analysis-{scale}", labels="auto")
            ours = time.perf_counter() - t0
            rows.append(
                [
                    f"analyze handover {scale}",
                    C.fmt_s(ours),
                    "-",
                    f"read input {C.fmt_s(read.median)}",
                    C.fmt_ratio(read.median / ours),
                    C.verdict(None),
                ]
            )
    C.print_table("gazelog demo, 2 cores", ["run", "wall", "target", "baseline", "speedup", ""], rows)
    C.print_table("time per stage", ["scale", "stage", "wall", "share"], stages)


if __name__ == "__main__":
    C.run(main)

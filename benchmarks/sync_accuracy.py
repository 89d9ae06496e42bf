"""Synchronisation accuracy over many simulated sessions with wide clock errors (the issue's acceptance).

Each seed simulates a small handover study (one session, two Pupil recordings and a Motive
take) with every device clock widened: the Motive PC's wall clock off by up to ±5 s, every
clock drifting by up to ±100 ppm (Pupil and Motive alike). The study is converted (no video
images, so only the sync reads the world videos) and ``gazelog sync evaluate`` compares the
recovered clocks and camera mounts with the truth.

Targets: over ≥ 20 sessions, clock error median ≤ 5 ms and max ≤ 15 ms; mount error ≤ 2°.
The clock error of a session is the largest error over its recording of each non-reference
clock against the reference (see :mod:`gazelog.sync.evaluate`). Not a speed benchmark: it
prints the error distribution and writes it as CSV next to ``--out``.

    /work/venv/bin/python benchmarks/sync_accuracy.py --sessions 20 --jobs 2
"""

from __future__ import annotations

import argparse
import csv
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from gazelog.converters.study import convert_study
from gazelog.simulate.handover import simulate_handover
from gazelog.simulate.params import DEFAULT_PARAMS
from gazelog.sync.evaluate import evaluate_dataset

WIDE_CLOCKS = replace(
    DEFAULT_PARAMS.clocks,
    motive_pc_error_s=(-5.0, 5.0),
    motive_drift_ppm=(-100.0, 100.0),
    pupil_drift_ppm=(-100.0, 100.0),
)
WIDE = replace(DEFAULT_PARAMS, clocks=WIDE_CLOCKS)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sessions", type=int, default=20, help="simulated sessions (one per seed)")
    p.add_argument("--first-seed", type=int, default=100)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("sync_accuracy.csv"))
    p.add_argument("--tmp", type=Path, default=None)
    args = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="gazelog-sync-", dir=args.tmp))
    rows: list[dict[str, object]] = []
    t0 = time.perf_counter()
    try:
        for k in range(args.sessions):
            seed = args.first_seed + k
            raw = tmp / f"raw{seed}"
            simulate_handover(raw, scale="small", seed=seed, jobs=args.jobs, params=WIDE)
            ds = tmp / f"ds{seed}"
            outcomes = convert_study(raw / "study.toml", ds, jobs=1, video="none")
            failed = [o for o in outcomes if o.status == "failed"]
            if failed:
                rows.append({"seed": seed, "session": failed[0].session_id, "clock": "-", "error": failed[0].error})
                print(f"seed {seed}: FAILED {failed[0].error}")
                continue
            res = evaluate_dataset(ds, raw / "truth")
            for sid, s in res["sessions"].items():
                for cid, c in s["clocks"].items():
                    if cid == s["reference"] or "error_ms" not in c:
                        continue
                    rows.append({"seed": seed, "session": sid, "clock": cid, "error_ms": c["error_ms"],
                                 "median_error_ms": c["median_error_ms"], "unix_offset_ms": s["unix_offset_ms"]})
                for part, m in s["mounts"].items():
                    rows.append({"seed": seed, "session": sid, "clock": f"{part} mount",
                                 "mount_error_deg": m["mount_error_deg"]})
            print(f"seed {seed}: {res['summary']}")
            shutil.rmtree(raw)
            shutil.rmtree(ds)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    clock = np.array([float(r["error_ms"]) for r in rows if "error_ms" in r])  # type: ignore[arg-type]
    mount = np.array([float(r["mount_error_deg"]) for r in rows if "mount_error_deg" in r])  # type: ignore[arg-type]
    fails = sum(1 for r in rows if "error" in r)
    with open(args.out, "w", newline="") as f:
        keys = ["seed", "session", "clock", "error_ms", "median_error_ms", "unix_offset_ms", "mount_error_deg", "error"]
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    print(f"\n{args.sessions} sessions in {time.perf_counter() - t0:.0f} s; {fails} failed to convert")
    if len(clock):
        print(f"clock error ms: median {np.median(clock):.2f}  p90 {np.percentile(clock, 90):.2f}  "
              f"max {clock.max():.2f}  (targets: median <= 5, max <= 15) over {len(clock)} clocks")
    if len(mount):
        print(f"mount error deg: median {np.median(mount):.2f}  max {mount.max():.2f}  (target <= 2) "
              f"over {len(mount)} mounts")
    print(f"rows written to {args.out}")


if __name__ == "__main__":
    main()

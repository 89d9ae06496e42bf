"""Write and validate cost against session length: does a minute of recording cost the same at any length?

No target in the issue. A long recording must not cost more per minute than a short one: the
writer holds whole streams in memory and the validator reads one stream at a time, so time
and memory should both grow linearly with the session length.

For each length of ``--minutes-list`` (default 1, 10 and 60 minutes), a two-participant
session without video (4 rigid bodies at 120 Hz, 2 gaze at 60 Hz, 4 pupil at 120 Hz) is
written through the public writer (``_common.write_dataset``: ``DatasetWriter`` +
``SessionWriter.add_stream`` + ``commit``) in a child process of its own, then validated by
``validate_dataset`` in another child. Each child first does the same on a 2-second session
(untimed), so the one-time costs of a process (lazy imports, the typestore, schema texts) are
not charged to the first length. Each child repeats its step ``--repeat`` times (default 3)
and reports the median. Reported for each length:

* write time: ``add_stream`` of the 10 streams + ``commit`` (the synthetic arrays are made
  beforehand and not counted), wall and process CPU, and per minute of recording;
* peak RSS of the writing child (``VmHWM`` from ``/proc/self/status``; ``ru_maxrss`` where
  that is missing), which includes the input arrays (their size is shown) and the
  interpreter (the RSS right after the imports is shown);
* file sizes: the session MCAP, the Parquet tables, the whole dataset;
* validate time and per minute, and the validating child's peak RSS.

The baseline is the first length (1 minute by default): ratio = per-minute cost at this length
/ per-minute cost at the baseline length. Linear cost gives ≈ 1; the verdict is PASS when the
ratio is at most ``LINEAR_TOLERANCE``.

    /work/venv/bin/python benchmarks/bench_scaling.py                       # 1, 10, 60 minutes
    /work/venv/bin/python benchmarks/bench_scaling.py --minutes-list 1,5,20
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import _common as C

import gazelog

LINEAR_TOLERANCE = 1.25
WARMUP_S = 2.0


# -- in the child processes -------------------------------------------------------------------
def _peak_kib() -> int:
    hwm = C.status_kib("VmHWM")
    return hwm if hwm is not None else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def child_write(root: Path, duration_s: float, seed: int, repeat: int) -> dict[str, Any]:
    """``repeat`` writes (the last one into ``root``, the others removed); the median one's figures."""
    warm = root.with_name(root.name + "-warmup")
    C.write_dataset(warm, WARMUP_S, seed)
    shutil.rmtree(warm)
    base = C.status_kib("VmRSS") or 0
    runs = []
    for i in range(repeat):
        target = root if i == repeat - 1 else root.with_name(f"{root.name}-run{i}")
        runs.append(C.write_dataset(target, duration_s, seed))
        if target != root:
            shutil.rmtree(target)
    times = [r["add_s"] + r["commit_s"] for r in runs]
    median = sorted(runs, key=lambda r: r["add_s"] + r["commit_s"])[len(runs) // 2]
    return {**median, "runs_s": times, "rss_base_kib": base, "peak_kib": _peak_kib()}


def child_validate(root: Path, repeat: int) -> dict[str, Any]:
    """``repeat`` validations of ``root``; the median's wall and CPU time."""
    from gazelog.formats.validate import validate_dataset

    warm = root.with_name(root.name + "-warmup")
    C.write_dataset(warm, WARMUP_S)
    validate_dataset(warm)
    shutil.rmtree(warm)
    base = C.status_kib("VmRSS") or 0
    runs = []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        report = validate_dataset(root)
        runs.append((time.perf_counter() - w0, time.process_time() - c0, report))
    wall, cpu, report = sorted(runs, key=lambda r: r[0])[len(runs) // 2]
    return {
        "validate_s": wall,
        "validate_cpu_s": cpu,
        "runs_s": [r[0] for r in runs],
        "ok": report.ok,
        "errors": len(report.errors),
        "warnings": len(report.warnings),
        "rss_base_kib": base,
        "peak_kib": _peak_kib(),
    }


def _child(args: list[str]) -> dict[str, Any]:
    """Run this script's ``--child`` mode in a new interpreter; its JSON result and its wall time."""
    w0 = time.perf_counter()
    out = subprocess.run([sys.executable, __file__, "--child", *args], check=True, capture_output=True, text=True)
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    result["process_s"] = time.perf_counter() - w0
    return result


# -- the parent -------------------------------------------------------------------------------
def _minutes_list(text: str) -> list[float]:
    values = [float(v) for v in text.replace(" ", "").split(",") if v]
    if not values or any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected positive minutes separated by commas, got {text!r}")
    return values


def _mib(kib: float) -> str:
    return C.fmt_bytes(kib * 1024)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--minutes-list",
        type=_minutes_list,
        default=[1.0, 10.0, 60.0],
        help="session lengths in minutes, comma-separated; the first is the baseline (default 1,10,60)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic sessions (default 0)")
    p.add_argument("--tmp", type=Path, default=None, help="parent folder of the temporary files (default: system temp)")
    p.add_argument(
        "--repeat", type=int, default=3, help="writes and validations of each length (default 3); median reported"
    )
    p.add_argument("--no-validate", action="store_true", help="write only")
    args = p.parse_args()
    print(
        f"write + validate scaling, two-participant sessions of {', '.join(f'{m:g}' for m in args.minutes_list)} "
        f"minutes (seed {args.seed}, no video); each step in a child process of its own"
    )

    runs: list[dict[str, Any]] = []
    with C.scratch(args.tmp, "gazelog-bench-scaling-") as tmp:
        for minutes in args.minutes_list:
            root = tmp / f"ds-{minutes:g}min"
            n = str(max(1, args.repeat))
            w = _child(["write", str(root), repr(minutes * 60), str(args.seed), n])
            with gazelog.open_dataset(root) as ds:
                sess = ds.session(C.SESSION_ID)
                mcap_bytes = ds.path(sess.mcap).stat().st_size
                table_bytes = sum(ds.path(f["path"]).stat().st_size for f in sess.files if f["role"] == "table")
            total = C.dir_size(root)
            v = None if args.no_validate else _child(["validate", str(root), n])
            shutil.rmtree(root)
            run = {"minutes": minutes, "write": w, "validate": v, "mcap": mcap_bytes, "tables": table_bytes}
            run["total"] = total
            runs.append(run)
            write_s = w["add_s"] + w["commit_s"]
            print(
                f"  {minutes:g} min: {w['samples']:,} samples, write {C.fmt_s(write_s)} "
                f"(runs {', '.join(C.fmt_s(t) for t in w['runs_s'])}), peak RSS {_mib(w['peak_kib'])}"
                + (
                    ""
                    if v is None
                    else f", validate {C.fmt_s(v['validate_s'])} "
                    f"(runs {', '.join(C.fmt_s(t) for t in v['runs_s'])}; valid={v['ok']})"
                ),
                flush=True,
            )

    base = runs[0]

    def write_s(r: dict[str, Any]) -> float:
        return float(r["write"]["add_s"] + r["write"]["commit_s"])

    def per_min(seconds: float, r: dict[str, Any]) -> float:
        return seconds / r["minutes"]

    rows = []
    for r in runs:
        w = r["write"]
        ratio = per_min(write_s(r), r) / per_min(write_s(base), base)
        rows.append(
            [
                f"write, {r['minutes']:g} min ({w['samples'] + w['tf_messages']:,} msgs)",
                f"{C.fmt_s(write_s(r))} = {C.fmt_s(per_min(write_s(r), r))}/min",
                C.fmt_s(w["add_cpu_s"] + w["commit_cpu_s"]),
                f"≤ {LINEAR_TOLERANCE:g}×" if r is not base else "-",
                f"{C.fmt_s(per_min(write_s(base), base))}/min",
                C.fmt_ratio(ratio),
                C.verdict(ratio <= LINEAR_TOLERANCE) if r is not base else "(baseline)",
            ]
        )
    if not args.no_validate:
        for r in runs:
            v, vb = r["validate"], base["validate"]
            ratio = per_min(v["validate_s"], r) / per_min(vb["validate_s"], base)
            rows.append(
                [
                    f"validate, {r['minutes']:g} min",
                    f"{C.fmt_s(v['validate_s'])} = {C.fmt_s(per_min(v['validate_s'], r))}/min",
                    C.fmt_s(v["validate_cpu_s"]),
                    f"≤ {LINEAR_TOLERANCE:g}×" if r is not base else "-",
                    f"{C.fmt_s(per_min(vb['validate_s'], base))}/min",
                    C.fmt_ratio(ratio),
                    C.verdict(ratio <= LINEAR_TOLERANCE) if r is not base else "(baseline)",
                ]
            )
    C.print_table(
        f"cost per minute of recording (median of {max(1, args.repeat)}); baseline: the "
        f"{base['minutes']:g}-minute run; ratio = per-minute cost / baseline's (linear: ≈ 1)",
        ("metric", "measured", "cpu", "target", "baseline", "ratio", "verdict"),
        rows,
    )

    mem_rows = []
    for r in runs:
        w = r["write"]
        peak = w["peak_kib"] * 1024
        mem_rows.append(
            [
                f"{r['minutes']:g} min",
                C.fmt_s(w["synth_s"]),
                C.fmt_s(w["add_s"]),
                C.fmt_s(w["commit_s"]),
                C.fmt_s(w["process_s"]),
                C.fmt_bytes(w["input_bytes"]),
                _mib(w["rss_base_kib"]),
                C.fmt_bytes(peak),
                f"{peak / w['input_bytes']:.1f}×",
                "-" if r["validate"] is None else C.fmt_bytes(r["validate"]["peak_kib"] * 1024),
            ]
        )
    C.print_table(
        "write steps and memory (peak RSS = VmHWM of the child process)",
        [
            "session",
            "synthesis",
            "add_stream",
            "commit",
            "write child",
            "input arrays",
            "RSS after imports",
            "write peak RSS",
            "peak / input",
            "validate peak RSS",
        ],
        mem_rows,
    )
    size_rows = [
        [
            f"{r['minutes']:g} min",
            C.fmt_bytes(r["mcap"]),
            C.fmt_bytes(r["tables"]),
            C.fmt_bytes(r["total"]),
            C.fmt_bytes(r["total"] / r["minutes"]),
        ]
        for r in runs
    ]
    C.print_table("file sizes", ["session", "MCAP", "Parquet tables", "dataset", "dataset per minute"], size_rows)
    if not args.no_validate:
        bad = [f"{r['minutes']:g} min" for r in runs if not r["validate"]["ok"]]
        print(f"every dataset valid: {'yes' if not bad else 'NO: ' + ', '.join(bad)}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        # bench_scaling.py --child write ROOT SECONDS SEED REPEAT | --child validate ROOT REPEAT
        mode, root = sys.argv[2], Path(sys.argv[3])
        if mode == "write":
            result = child_write(root, float(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6]))
        else:
            result = child_validate(root, int(sys.argv[4]))
        print(json.dumps(result))
        sys.exit(0)
    C.run(main)

"""``validate_dataset`` on the two-participant session: seconds and messages per second.

No target in the issue (a useful extra). The dataset is written through the public writer
(``DatasetWriter`` + ``SessionWriter.add_stream``, default 10 minutes), then validated
``--repeat`` times. Throughput is the session's stream messages (the samples the MCAP check
decodes and compares) per second. ``validate_dataset`` reads the session MCAP one stream at a
time (``iter_messages(topics=[topic])``, CRCs checked); since each chunk holds one channel,
that decompresses only the stream's own chunks, and the /tf mirror is covered by the file's
sha256 only.

Baseline, reading everything once without checking it: one log-time-ordered pass of
``mcap``'s reader with CRC checks over the stream topics (no decoding), plus
``pyarrow.parquet.read_table`` of every table and a sha256 of every file. speedup =
baseline / ours (< 1: validation costs more than just reading the bytes). For reference, the
same read done the way the validator reads, one stream at a time (the floor of its access
pattern; the rest of its time is decoding and checking).

    /work/venv/bin/python benchmarks/bench_validate.py
    /work/venv/bin/python benchmarks/bench_validate.py --minutes 1
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import _common as C
import pyarrow.parquet as pq

import gazelog
from gazelog.formats.content import file_sha256
from gazelog.formats.validate import validate_dataset


def read_everything(root: Path, ds: Any, *, per_stream: bool = False) -> int:
    from mcap.reader import make_reader

    sess = ds.session(C.SESSION_ID)
    n = 0
    for f in sess.files:
        file_sha256(root / f["path"])
        if f["role"] == "table":
            pq.read_table(root / f["path"])
    topics = [s.topic for s in sess.streams]
    with open(root / sess.mcap, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        for group in [[t] for t in topics] if per_stream else [topics]:
            for _ in reader.iter_messages(topics=group):
                n += 1
    return n


def main() -> None:
    p = C.parser(__doc__.splitlines()[0], minutes=10)
    p.add_argument("--repeat", type=int, default=3, help="timed validations (default 3); median reported")
    p.add_argument("--profile", action="store_true", help="cProfile one validation")
    C.dataset_arg(p)
    args = p.parse_args()
    duration = args.minutes * 60
    print(f"validate_dataset, {args.minutes:g}-minute two-participant session (seed {args.seed})")

    with C.scratch(args.tmp, "gazelog-bench-validate-") as root:
        ds_root = C.dataset_for(args, root, duration)
        ds = gazelog.open_dataset(ds_root)
        sess = ds.session(C.SESSION_ID)
        messages = sum(s.sample_count for s in sess.streams)
        size = C.dir_size(ds_root)
        tf = sum(s.sample_count for s in sess.streams if s.kind == "pose")
        print(f"{messages:,} stream messages (+{tf:,} /tf), {len(sess.files)} files, {C.fmt_bytes(size)}")
        ours = C.repeat(lambda: validate_dataset(ds_root), args.repeat, warmup=0)
        report = ours.result
        base = C.repeat(lambda: read_everything(ds_root, ds), args.repeat, warmup=0)
        per = C.repeat(lambda: read_everything(ds_root, ds, per_stream=True), args.repeat, warmup=0)
        if args.profile:
            print("\ncProfile of validate_dataset (top 20 by own time):")
            C.profile(lambda: validate_dataset(ds_root), top=20, sort="tottime")

    rows = [
        [
            "ours: validate_dataset",
            C.fmt_s(ours.median),
            C.fmt_s(ours.cpu_median),
            "-",
            C.fmt_s(base.median),
            C.fmt_ratio(C.speedup(base.median, ours.median)),
            "-",
        ],
        [
            "  throughput",
            f"{messages / ours.median:,.0f} msg/s",
            "-",
            "-",
            f"{messages / base.median:,.0f} msg/s",
            "-",
            "-",
        ],
        [
            "baseline: read all (mcap CRC + parquet + sha256)",
            C.fmt_s(base.median),
            C.fmt_s(base.cpu_median),
            "-",
            "-",
            "-",
            "-",
        ],
        [
            "  (ref.: same, mcap read one stream at a time)",
            C.fmt_s(per.median),
            C.fmt_s(per.cpu_median),
            "-",
            "-",
            C.fmt_ratio(C.speedup(per.median, ours.median)),
            "-",
        ],
    ]
    C.print_table(
        f"median of {args.repeat} runs (ours min {C.fmt_s(ours.min)}, max {C.fmt_s(ours.max)})", C.RESULT_HEADER, rows
    )
    print(
        f"report: valid={report.ok}, {len(report.errors)} errors, {len(report.warnings)} warnings, "
        f"checked {dict(report.checked)}; baseline read {base.result:,} messages ({per.result:,} one stream at a time)"
    )


if __name__ == "__main__":
    C.run(main)

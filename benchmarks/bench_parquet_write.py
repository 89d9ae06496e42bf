"""Parquet write of a two-participant session: ``build_table`` + ``write_table``, every kind.

Target (the issue): writing the session's tables takes at most 1 s (default: 10 minutes).

* ours: ``gazelog.formats.parquet_io.build_table`` then ``write_table`` (zstd, dictionary
  stream ids, DELTA_BINARY_PACKED times, BYTE_STREAM_SPLIT floats, 64 Ki-row groups) for
  each kind of the session (pose, gaze, pupil), from ``StreamData``.
* baseline: ``pyarrow.parquet.write_table`` with pyarrow's defaults (snappy, dictionary
  everywhere, 1 Mi-row groups) on the same, already built, tables.

Reported: median seconds over ``--repeat`` runs (wall and process CPU), the split between
building and writing, file sizes, and speedup = baseline / ours (our writer does more work
per byte for smaller files, so expect < 1; the target is the absolute 1 s).

    /work/venv/bin/python benchmarks/bench_parquet_write.py
    /work/venv/bin/python benchmarks/bench_parquet_write.py --minutes 1 --repeat 3
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import _common as C
import pyarrow.parquet as pq

from gazelog.formats.inputs import StreamData
from gazelog.formats.kinds import KINDS, StreamKind
from gazelog.formats.parquet_io import TABLE_FILE, build_table, table_dir, write_table

TARGET_S = 1.0


def by_kind(streams: Sequence[StreamData]) -> dict[StreamKind, list[StreamData]]:
    out: dict[StreamKind, list[StreamData]] = {}
    for s in sorted(streams, key=lambda s: s.id):
        out.setdefault(s.spec.kind, []).append(s)
    return dict(sorted(out.items(), key=lambda kv: kv[0].value))


def write_ours(root: Path, groups: dict[StreamKind, list[StreamData]]) -> dict[str, tuple[float, float]]:
    """Build and write each kind's table as SessionWriter does; (build, write) seconds per kind."""
    out = {}
    for kind, group in groups.items():
        spec = KINDS[kind]
        path = root / table_dir(kind.value, C.SESSION_ID) / TABLE_FILE
        tb = C.timed(build_table, spec, C.SESSION_ID, group)
        tw = C.timed(write_table, tb.result, spec, path)
        out[kind.value] = (tb.wall_s, tw.wall_s)
    return out


def write_defaults(root: Path, tables: dict[str, Any]) -> None:
    root.mkdir(parents=True, exist_ok=True)
    for kind, table in tables.items():
        pq.write_table(table, root / f"{kind}.parquet")


def main() -> None:
    p = C.parser(__doc__.splitlines()[0], minutes=10)
    p.add_argument("--repeat", type=int, default=5, help="timed runs of each writer (default 5); median reported")
    args = p.parse_args()
    duration = args.minutes * 60
    arrays = C.session_arrays(duration, args.seed)
    streams = C.prepare_session(arrays, C.session_clocks(duration, args.seed))
    groups = by_kind(streams)
    tables = {k.value: build_table(KINDS[k], C.SESSION_ID, g) for k, g in groups.items()}
    rows_total = sum(t.num_rows for t in tables.values())
    print(f"Parquet write, {args.minutes:g}-minute two-participant session (seed {args.seed})")
    print(
        f"session: {C.describe_session(arrays)}; tables: "
        + ", ".join(f"{k} {t.num_rows:,} rows × {t.num_columns} cols" for k, t in tables.items())
    )

    with C.scratch(args.tmp, "gazelog-bench-parquet-") as tmp:
        counter = iter(range(10**6))
        splits: list[dict[str, tuple[float, float]]] = []

        def ours_once() -> None:
            splits.append(write_ours(tmp / f"ours-{next(counter)}", groups))

        def base_once() -> None:
            write_defaults(tmp / f"base-{next(counter)}", tables)

        ours = C.repeat(ours_once, args.repeat, warmup=1)
        base = C.repeat(base_once, args.repeat, warmup=1)
        size_ours = C.dir_size(next(tmp.glob("ours-*")))
        size_base = C.dir_size(next(tmp.glob("base-*")))
        # Our files read back equal to the tables they were written from.
        first = next(tmp.glob("ours-*"))
        same = all(pq.read_table(first / table_dir(k, C.SESSION_ID) / TABLE_FILE).equals(t) for k, t in tables.items())

    s = C.speedup(base.median, ours.median)
    timed_runs = splits[1:]  # the first call was the warm-up
    build_s = statistics.median(sum(b for b, _ in sp.values()) for sp in timed_runs)
    write_s = statistics.median(sum(w for _, w in sp.values()) for sp in timed_runs)
    rows = [
        [
            "ours: build_table + write_table",
            C.fmt_s(ours.median),
            C.fmt_s(ours.cpu_median),
            f"≤ {TARGET_S:g} s",
            C.fmt_s(base.median),
            C.fmt_ratio(s),
            C.verdict(ours.median <= TARGET_S),
        ],
        ["  of which build_table (3 kinds)", C.fmt_s(build_s), "-", "-", "-", "-", "-"],
        [
            "  of which write_table (3 kinds)",
            C.fmt_s(write_s),
            "-",
            "-",
            C.fmt_s(base.median),
            C.fmt_ratio(C.speedup(base.median, write_s)),
            "-",
        ],
        ["baseline: pq.write_table defaults", C.fmt_s(base.median), C.fmt_s(base.cpu_median), "-", "-", "-", "-"],
    ]
    C.print_table(
        f"{rows_total:,} rows in {len(tables)} tables; median of {args.repeat} runs "
        f"(ours min {C.fmt_s(ours.min)}, max {C.fmt_s(ours.max)})",
        C.RESULT_HEADER,
        rows,
    )
    per_kind = [
        [
            k,
            C.fmt_s(statistics.median(sp[k][0] for sp in timed_runs)),
            C.fmt_s(statistics.median(sp[k][1] for sp in timed_runs)),
        ]
        for k in tables
    ]
    C.print_table("per kind (median)", ["kind", "build_table", "write_table"], per_kind)
    print(
        f"sizes: ours {C.fmt_bytes(size_ours)}, pyarrow defaults {C.fmt_bytes(size_base)} "
        f"({size_ours / size_base:.2f}×); written tables read back equal: {'yes' if same else 'NO'}"
    )


if __name__ == "__main__":
    C.run(main)

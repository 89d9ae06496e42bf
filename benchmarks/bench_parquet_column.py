"""One Parquet column of a session, through ``Dataset.table``, against plain pyarrow.

Target (the issue): reading one column (``pose`` ``x_m``) of the 10-minute two-participant
dataset takes at most 20 ms.

The dataset is written through the public writer (``DatasetWriter`` + ``SessionWriter.add_stream``)
and opened once with ``gazelog.open_dataset``. Then, ``--repeat`` times each (warm page cache):

* ours: ``ds.table('pose', columns=['x_m'])`` (pandas, the default output) and with
  ``output='arrow'``;
* baseline: ``pyarrow.parquet.read_table(path, columns=['x_m'])`` on the session's pose file;
* the whole table both ways (``ds.table('pose')`` / ``pq.read_table(path)``).

Reported: median and max; speedup = baseline median / our median (< 1: we are slower).

    /work/venv/bin/python benchmarks/bench_parquet_column.py
    /work/venv/bin/python benchmarks/bench_parquet_column.py --minutes 1 --repeat 10
"""

from __future__ import annotations

import _common as C
import pyarrow.parquet as pq

import gazelog
from gazelog.formats.parquet_io import TABLE_FILE, table_dir

TARGET_S = 0.020
KIND = "pose"
COLUMN = "x_m"


def main() -> None:
    p = C.parser(__doc__.splitlines()[0], minutes=10)
    p.add_argument("--repeat", type=int, default=30, help="timed reads of each kind (default 30)")
    p.add_argument("--profile", action="store_true", help="cProfile one ds.table column read")
    C.dataset_arg(p)
    args = p.parse_args()
    duration = args.minutes * 60
    print(f"Parquet column read, {args.minutes:g}-minute two-participant session (seed {args.seed})")

    with C.scratch(args.tmp, "gazelog-bench-column-") as root:
        ds_root = C.dataset_for(args, root, duration)
        ds = gazelog.open_dataset(ds_root)
        path = ds_root / table_dir(KIND, C.SESSION_ID) / TABLE_FILE
        meta = pq.read_metadata(path)
        print(
            f"{KIND} table: {meta.num_rows:,} rows, "
            f"{meta.num_row_groups} row groups, {C.fmt_bytes(path.stat().st_size)}"
        )

        n = args.repeat
        col_pd = C.repeat(lambda: ds.table(KIND, columns=[COLUMN]), n)
        col_ar = C.repeat(lambda: ds.table(KIND, columns=[COLUMN], output="arrow"), n)
        col_pq = C.repeat(lambda: pq.read_table(path, columns=[COLUMN]), n)
        all_pd = C.repeat(lambda: ds.table(KIND), n)
        all_ar = C.repeat(lambda: ds.table(KIND, output="arrow"), n)
        all_pq = C.repeat(lambda: pq.read_table(path), n)
        same = col_ar.result.column(COLUMN).equals(col_pq.result.column(COLUMN))
        rows_read = len(col_pd.result)
        if args.profile:
            print("\ncProfile of ds.table(KIND, columns=[COLUMN]):")
            C.profile(lambda: [ds.table(KIND, columns=[COLUMN]) for _ in range(10)])

    def row(name: str, st: C.Stats, base: C.Stats | None, target: bool) -> list[str]:
        return [
            name,
            C.fmt_s(st.median),
            C.fmt_s(st.cpu_median),
            f"≤ {TARGET_S * 1e3:g} ms" if target else "-",
            C.fmt_s(base.median) if base else "-",
            C.fmt_ratio(C.speedup(base.median, st.median)) if base else "-",
            C.verdict(st.median <= TARGET_S) if target else "-",
        ]

    rows = [
        row(f"ours: ds.table('{KIND}', columns=['{COLUMN}'])", col_pd, col_pq, True),
        row("  same, output='arrow'", col_ar, col_pq, True),
        row(f"baseline: pq.read_table(columns=['{COLUMN}'])", col_pq, None, False),
        row(f"ours: ds.table('{KIND}') whole table", all_pd, all_pq, False),
        row("  same, output='arrow'", all_ar, all_pq, False),
        row("baseline: pq.read_table whole table", all_pq, None, False),
    ]
    C.print_table(
        f"median of {n} reads; {rows_read:,} rows; ours max {C.fmt_s(col_pd.max)} (pandas), "
        f"{C.fmt_s(col_ar.max)} (arrow)",
        C.RESULT_HEADER,
        rows,
    )
    print(f"column read by ds.table equals pyarrow's: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    C.run(main)

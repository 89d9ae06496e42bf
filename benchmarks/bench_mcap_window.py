"""A 10-second window of one topic from a long session MCAP, through ``Dataset.messages``.

Target (the issue): reading a 10 s window of one topic from a 60-minute session's MCAP takes at
most 100 ms.

The dataset is written through the public writer (``DatasetWriter`` + ``SessionWriter.add_stream``,
a two-participant session of ``--minutes`` minutes; 60 minutes takes about 15 s) in a child
process, so the measuring process starts with a clean heap; ``--dataset DIR`` reuses one
written before. Then, for ``--windows`` windows spread evenly across the session:

* ours, cached: ``list(ds.messages(session, streams=['p1/gaze'], start_ns=a, stop_ns=a + 10 s))``
  on a dataset opened once with ``gazelog.open_dataset``; the dataset keeps the MCAP reader
  open, so its summary is parsed once (by the untimed warm-up call), records decoded;
* ours, cold: the same window through a freshly opened dataset each time
  (``with gazelog.open_dataset(root) as d: list(d.messages(...))``): manifest load, file
  open and summary parse included, as in a process that reads one window and exits;
* raw mcap window (reference): ``mcap``'s ``make_reader(f).iter_messages(topics, starting_at,
  ending_before)`` on the same file, no decoding: what the library underneath costs; and the
  same on a reader kept open (summary parsed once): what is left without the summary;
* rosbags window (baseline): ``rosbags.rosbag2.Reader`` on the same .mcap, the same window,
  each message deserialised with ``deserialize_cdr``;
* full scan (baseline): one linear read of the whole topic with ``mcap``'s reader, no decoding.

Reported: mean and max over the windows (the target applies to both, for both paths);
speedup = baseline / our cached mean. The session MCAP's chunk count and the chunks a window
touches are read from its summary.

    /work/venv/bin/python benchmarks/bench_mcap_window.py              # 60 minutes
    /work/venv/bin/python benchmarks/bench_mcap_window.py --minutes 5  # quick
"""

from __future__ import annotations

import gc
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any

import _common as C

import gazelog
from gazelog.formats.typestore import typestore
from gazelog.timebase import NS_PER_S

TARGET_S = 0.100
STREAM = "p1/gaze"
TOPIC = "/" + STREAM


def raw_window(path: Path, start: int, stop: int) -> int:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages(topics=[TOPIC], starting_at=start, ending_before=stop))


def rosbags_window(path: Path, start: int, stop: int) -> int:
    from rosbags.rosbag2 import Reader

    ts = typestore()
    n = 0
    with Reader(path) as r:
        conns = [c for c in r.connections if c.topic == TOPIC]
        for conn, _, data in r.messages(connections=conns, start=start, stop=stop):
            ts.deserialize_cdr(data, conn.msgtype)
            n += 1
    return n


def full_scan(path: Path) -> int:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages(topics=[TOPIC]))


def chunk_stats(path: Path, windows: list[tuple[int, int]]) -> tuple[int, int, float]:
    """Chunks in the file, chunks holding TOPIC, and the mean number of those a window overlaps."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    ids = {cid for cid, ch in summary.channels.items() if ch.topic == TOPIC}
    mine = [c for c in summary.chunk_indexes if ids & set(c.message_index_offsets)]
    touched = [sum(1 for c in mine if c.message_start_time < b and c.message_end_time >= a) for a, b in windows]
    return len(summary.chunk_indexes), len(mine), statistics.fmean(touched)


def over_windows(fn: Callable[[int, int], Any], windows: list[tuple[int, int]]) -> C.Stats:
    fn(*windows[0])  # warm-up: imports, caches
    return C.Stats([C.timed(fn, a, b) for a, b in windows])


def main() -> None:
    p = C.parser(__doc__.splitlines()[0], minutes=60)
    p.add_argument("--windows", type=int, default=10, help="number of windows (default 10)")
    p.add_argument("--window-s", type=float, default=10.0, help="window length in seconds (default 10)")
    p.add_argument("--no-scan", action="store_true", help="skip the full-scan baseline")
    p.add_argument("--profile", action="store_true", help="cProfile one window read and print where time goes")
    C.dataset_arg(p)
    args = p.parse_args()
    duration = args.minutes * 60
    print(
        f"MCAP window read, {args.minutes:g}-minute two-participant session (seed {args.seed}), "
        f"{args.windows} windows of {args.window_s:g} s of {TOPIC}"
    )

    with C.scratch(args.tmp, "gazelog-bench-window-") as root:
        if args.dataset is not None:
            ds_root = args.dataset
            print(f"existing dataset {ds_root} (--minutes ignored)")
        else:
            ds_root = root / "dataset"
            w, info = C.build_dataset(ds_root, duration, args.seed)
            print(
                f"dataset written in {C.fmt_s(w.wall_s)} in a child process (cpu {C.fmt_s(w.cpu_s)}; "
                f"synthesis {C.fmt_s(info['synth_s'])}, add_stream {C.fmt_s(info['add_s'])}, "
                f"commit {C.fmt_s(info['commit_s'])}): "
                f"{info['samples']:,} samples + {info['tf_messages']:,} /tf"
            )
        opened = C.timed(lambda: gazelog.open_dataset(ds_root))
        ds = opened.result
        sess = ds.session(C.SESSION_ID)
        mcap_path = ds.path(sess.mcap)
        print(f"session MCAP: {C.fmt_bytes(mcap_path.stat().st_size)}; open_dataset {C.fmt_s(opened.wall_s)}")

        span = int(args.window_s * NS_PER_S)
        first, last = sess.start_ns, max(sess.start_ns, sess.stop_ns - span)
        n = max(1, args.windows)
        windows = [(first + (last - first) * k // max(1, n - 1), 0) for k in range(n)]
        windows = [(a, a + span) for a, _ in windows]

        counts: list[int] = []

        def ours(a: int, b: int) -> int:
            msgs = list(ds.messages(C.SESSION_ID, streams=[STREAM], start_ns=a, stop_ns=b))
            assert all(m.stream == STREAM and a <= m.log_time_ns < b for m in msgs)
            counts.append(len(msgs))
            return len(msgs)

        def cold(a: int, b: int) -> int:
            with gazelog.open_dataset(ds_root) as d:
                msgs = list(d.messages(C.SESSION_ID, streams=[STREAM], start_ns=a, stop_ns=b))
            assert all(m.stream == STREAM and a <= m.log_time_ns < b for m in msgs)
            return len(msgs)

        st_ours = over_windows(ours, windows)
        st_cold = over_windows(cold, windows)
        cold_counts = [cold(a, b) for a, b in windows]
        gc.disable()  # diagnostic: how much of the spread is the cyclic garbage collector
        try:
            st_nogc = over_windows(ours, windows)
        finally:
            gc.enable()
        st_raw = over_windows(lambda a, b: raw_window(mcap_path, a, b), windows)
        with open(mcap_path, "rb") as fh:
            from mcap.reader import make_reader

            kept = make_reader(fh)
            kept.get_summary()
            st_cached = over_windows(
                lambda a, b: sum(1 for _ in kept.iter_messages(topics=[TOPIC], starting_at=a, ending_before=b)), windows
            )
        st_ros = over_windows(lambda a, b: rosbags_window(mcap_path, a, b), windows)
        raw_counts = [raw_window(mcap_path, a, b) for a, b in windows]
        scan = None if args.no_scan else C.timed(lambda: full_scan(mcap_path))
        summary = C.repeat(lambda: _summary(mcap_path), 5)
        n_chunks, topic_chunks, touched = chunk_stats(mcap_path, windows)
        if args.profile:
            print("\ncProfile of one window read (ours, cached reader):")
            C.profile(lambda: ours(*windows[len(windows) // 2]))
            print("\ncProfile of one window read (ours, cold: fresh open_dataset):")
            C.profile(lambda: cold(*windows[len(windows) // 2]))
        ds.close()

    ok = st_ours.mean <= TARGET_S and st_ours.max <= TARGET_S
    ok_cold = st_cold.mean <= TARGET_S and st_cold.max <= TARGET_S
    target = f"≤ {TARGET_S * 1e3:g} ms"

    def target_rows(label: str, st: C.Stats) -> list[list[str]]:
        """The mean and the max of one path, each against the target."""
        return [
            [
                f"{label}, mean",
                C.fmt_s(st.mean),
                C.fmt_s(st.cpu_mean),
                target,
                "-",
                "-",
                C.verdict(st.mean <= TARGET_S),
            ],
            [f"{label}, max", C.fmt_s(st.max), "-", target, "-", "-", C.verdict(st.max <= TARGET_S)],
        ]

    rows = [
        *target_rows("ours: ds.messages (cached reader)", st_ours),
        *target_rows("ours cold: open_dataset + ds.messages", st_cold),
        [
            f"  (ours cached, gc disabled; max {C.fmt_s(st_nogc.max)})",
            C.fmt_s(st_nogc.mean),
            C.fmt_s(st_nogc.cpu_mean),
            "-",
            "-",
            "-",
            "-",
        ],
        C.baseline_row("raw mcap window, no decode (ref.)", st_raw, st_ours.mean),
        C.baseline_row("raw mcap window, summary cached (ref.)", st_cached, st_ours.mean),
        C.baseline_row("rosbags Reader window + deserialize", st_ros, st_ours.mean),
    ]
    if scan is not None:
        rows.append(
            [
                f"full scan of {TOPIC} (mcap)",
                C.fmt_s(scan.wall_s),
                C.fmt_s(scan.cpu_s),
                "-",
                C.fmt_s(scan.wall_s),
                C.fmt_ratio(C.speedup(scan.wall_s, st_ours.mean)),
                "-",
            ]
        )
    rows.append(
        ["  (mcap get_summary alone)", C.fmt_s(summary.median), C.fmt_s(summary.cpu_median), "-", "-", "-", "-"]
    )
    C.print_table(
        f"{TOPIC}: {statistics.fmean(counts):.0f} messages per window "
        f"(cold: {statistics.fmean(cold_counts):.0f}; raw mcap: {statistics.fmean(raw_counts):.0f}); "
        f"full topic {scan.result if scan else '?'} messages",
        C.RESULT_HEADER,
        rows,
    )
    print(
        f"MCAP: {n_chunks:,} chunks, {topic_chunks:,} of them hold {TOPIC}; "
        f"a window overlaps {touched:.1f} of those on average"
    )
    print(
        f"target met (mean and max ≤ {TARGET_S * 1e3:g} ms): cached {'yes' if ok else 'NO'}, "
        f"cold {'yes' if ok_cold else 'NO'}"
    )
    print(f"per-window ms, cached: {', '.join(f'{t * 1e3:.0f}' for t in st_ours.walls)}")
    print(f"per-window ms, cold:   {', '.join(f'{t * 1e3:.0f}' for t in st_cold.walls)}")


def _summary(path: Path) -> Any:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return make_reader(f).get_summary()


if __name__ == "__main__":
    C.run(main)

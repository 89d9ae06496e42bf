"""MCAP write of a two-participant session: gazelog's writer against the rosbags Writer.

Target (the issue): our MCAP write is at least 1.5× as fast as the rosbags Writer on the same
messages (default: a 10-minute session, 4 rigid bodies at 120 Hz, 2 gaze at 60 Hz, 4 pupil at
120 Hz, plus the /tf mirror of every pose sample).

* ours: ``write_session_mcap`` from ``StreamData`` (built beforehand by ``prepare_stream``;
  its time is reported on its own line and in the "incl. prepare_stream" row). It writes with
  gazelog's own ``McapStreamWriter``: one stream at a time, message records built in one numpy
  operation, each chunk (≤ 256 KiB uncompressed) holding one channel's messages.
* baseline A, the idiomatic rosbags path: ``rosbags.rosbag2.Writer`` (version 9, MCAP storage,
  zstd storage compression) writing every message built as a rosbags typestore object from
  the same arrays and serialised with ``serialize_cdr``, in the same time order, /tf included.
* baseline B, writer only: the same Writer given our pre-serialised payloads
  (``StreamCodec.encode`` / ``encode_tf``, not timed).

The rosbags Writer is given the messages in log-time order (as a recorder would write them);
ours is given whole streams. All outputs are read back with ``mcap``: the message count of
every topic must agree (summary statistics and a full scan), and (unless ``--no-check-bytes``)
the payloads of every topic, in log-time order, must be byte-identical. The chunk layout of
each file (chunks, channels per chunk, mean uncompressed size) is read from its summary.

    /work/venv/bin/python benchmarks/bench_mcap_write.py             # the issue's 10 minutes
    /work/venv/bin/python benchmarks/bench_mcap_write.py --minutes 1 # quick
"""

from __future__ import annotations

import hashlib
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import _common as C
import numpy as np

from gazelog.formats.codecs import StreamCodec, encode_tf
from gazelog.formats.inputs import StreamData
from gazelog.formats.kinds import StreamKind
from gazelog.formats.mcap_io import TF_TOPIC, write_session_mcap
from gazelog.formats.typestore import typestore

TARGET_SPEEDUP = 1.5
NS = 1_000_000_000
_POSE = ("x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")


# -- the message order both writers use --------------------------------------------------------
def merged_order(streams: Sequence[StreamData]) -> tuple[list[tuple[str, StreamData]], list[int], list[int], list[int]]:
    """(topic, stream) per batch and the (time, batch, row) of every message in log-time order.

    The batches are those of ``write_session_mcap`` (each stream, then the /tf mirror of each
    pose stream), merged by a stable sort on log time: the order the rosbags Writer gets. At
    equal times (the four pose streams share their 120 Hz ticks) /tf keeps the batch order,
    which is also the file order of our one-channel chunks, so a log-time-ordered read of
    either file yields /tf in the same order.
    """
    batches = [(s.topic, s) for s in streams] + [(TF_TOPIC, s) for s in streams if s.spec.kind is StreamKind.POSE]
    t_all = np.concatenate([s.t_ns for _, s in batches])
    which = np.concatenate([np.full(s.count, i, dtype=np.int32) for i, (_, s) in enumerate(batches)])
    row = np.concatenate([np.arange(s.count, dtype=np.int64) for _, s in batches])
    order = np.argsort(t_all, kind="stable")
    return batches, t_all[order].tolist(), which[order].tolist(), row[order].tolist()


def _qos() -> Any:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    inf = QosTime(2147483647, 4294967295)
    return Qos(
        QosHistory.KEEP_LAST,
        1,
        QosReliability.RELIABLE,
        QosDurability.VOLATILE,
        inf,
        inf,
        QosLiveliness.AUTOMATIC,
        inf,
        False,
    )


def _open_rosbags(path: Path) -> Any:
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    w.open()
    return w


def _connections(w: Any, batches: Sequence[tuple[str, StreamData]], ts: Any) -> list[Any]:
    qos = [_qos()]
    conns: dict[str, Any] = {}
    out = []
    for topic, s in batches:
        if topic not in conns:
            msgtype = "tf2_msgs/msg/TFMessage" if topic == TF_TOPIC else s.spec.msg_type
            conns[topic] = w.add_connection(topic, msgtype, typestore=ts, offered_qos_profiles=qos)
        out.append(conns[topic])
    return out


# -- baseline A: typestore objects + serialize_cdr -------------------------------------------
def _builders(batches: Sequence[tuple[str, StreamData]], ts: Any) -> list[tuple[str, Callable[[int], Any]]]:
    """Per batch: (msgtype, row -> rosbags message object) over plain Python lists of the arrays."""
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Point, Quat, Vec3 = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
    Pose, PoseStamped = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/PoseStamped"]
    Transform, TransformStamped = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/TransformStamped"]
    TFMessage = T["tf2_msgs/msg/TFMessage"]

    def stamps(s: StreamData) -> tuple[list[int], list[int], str]:
        sec_a, nsec_a = np.divmod(s.t_ns, NS)
        return sec_a.tolist(), nsec_a.tolist(), s.frame_id

    def tf(s: StreamData) -> Callable[[int], Any]:
        (sec, nsec, fid), child = stamps(s), s.child_frame_id or s.id
        x, y, z, qx, qy, qz, qw = (s.columns[k].tolist() for k in _POSE)
        return lambda r: TFMessage(
            transforms=[
                TransformStamped(
                    header=Header(stamp=Time(sec=sec[r], nanosec=nsec[r]), frame_id=fid),
                    child_frame_id=child,
                    transform=Transform(
                        translation=Vec3(x=x[r], y=y[r], z=z[r]), rotation=Quat(x=qx[r], y=qy[r], z=qz[r], w=qw[r])
                    ),
                )
            ]
        )

    def pose(s: StreamData) -> Callable[[int], Any]:
        sec, nsec, fid = stamps(s)
        x, y, z, qx, qy, qz, qw = (s.columns[k].tolist() for k in _POSE)
        return lambda r: PoseStamped(
            header=Header(stamp=Time(sec=sec[r], nanosec=nsec[r]), frame_id=fid),
            pose=Pose(position=Point(x=x[r], y=y[r], z=z[r]), orientation=Quat(x=qx[r], y=qy[r], z=qz[r], w=qw[r])),
        )

    def custom(s: StreamData) -> Callable[[int], Any]:
        (sec, nsec, fid), cls = stamps(s), T[s.spec.msg_type]
        # Fields after the header, in .msg order: t_device_ns, then the kind's columns.
        cols = (np.asarray(s.columns[c]).tolist() for c in s.spec.column_names)
        rows = list(zip(s.t_device_ns.tolist(), *cols, strict=True))
        return lambda r: cls(Header(stamp=Time(sec=sec[r], nanosec=nsec[r]), frame_id=fid), *rows[r])

    out: list[tuple[str, Callable[[int], Any]]] = []
    for topic, s in batches:
        if topic == TF_TOPIC:
            out.append(("tf2_msgs/msg/TFMessage", tf(s)))
        elif s.spec.kind is StreamKind.POSE:
            out.append((s.spec.msg_type, pose(s)))
        else:
            out.append((s.spec.msg_type, custom(s)))
    return out


def write_rosbags_typestore(path: Path, streams: Sequence[StreamData]) -> int:
    ts = typestore()
    batches, times, which, rows = merged_order(streams)
    w = _open_rosbags(path)
    conns = _connections(w, batches, ts)
    builders = _builders(batches, ts)
    ser = ts.serialize_cdr
    write = w.write
    for t, b, r in zip(times, which, rows, strict=True):
        msgtype, build = builders[b]
        write(conns[b], t, ser(build(r), msgtype))
    w.close()
    return len(times)


# -- baseline B: our payloads -------------------------------------------------------------------
def encode_payloads(streams: Sequence[StreamData]) -> list[Any]:
    out = [StreamCodec(s.spec, s.frame_id, s.joints).encode(s.t_ns, s.t_device_ns, s.columns) for s in streams]
    out += [
        encode_tf(s.frame_id, s.child_frame_id or s.id, s.t_ns, s.columns)
        for s in streams
        if s.spec.kind is StreamKind.POSE
    ]
    return out


def write_rosbags_payloads(
    path: Path,
    streams: Sequence[StreamData],
    payloads: Sequence[Any],
    order: tuple[Any, list[int], list[int], list[int]],
) -> int:
    batches, times, which, rows = order
    w = _open_rosbags(path)
    conns = _connections(w, batches, typestore())
    write = w.write
    for t, b, r in zip(times, which, rows, strict=True):
        write(conns[b], t, payloads[b][r])
    w.close()
    return len(times)


# -- ours ---------------------------------------------------------------------------------------
def write_ours(path: Path, streams: Sequence[StreamData]) -> None:
    start = min(int(s.t_ns[0]) for s in streams)
    with open(path, "wb") as f:
        write_session_mcap(
            f,
            library="gazelog bench",
            streams=streams,
            static_transforms=(),
            attachments=(),
            metadata={},
            start_ns=start,
        )


# -- reading back -------------------------------------------------------------------------------
def topic_counts(path: Path) -> dict[str, int]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert summary.statistics is not None
    counts = summary.statistics.channel_message_counts
    out: dict[str, int] = defaultdict(int)
    for cid, ch in summary.channels.items():
        out[ch.topic] += counts.get(cid, 0)
    return dict(out)


def chunk_layout(path: Path) -> dict[str, float]:
    """Chunks of the file, the most channels any chunk holds, and the mean uncompressed chunk size."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = summary.chunk_indexes
    return {
        "chunks": len(chunks),
        "max_channels": max((len(c.message_index_offsets) for c in chunks), default=0),
        "mean_bytes": sum(c.uncompressed_size for c in chunks) / max(1, len(chunks)),
    }


def topic_digests(path: Path) -> tuple[dict[str, str], dict[str, int]]:
    """sha256 of every topic's payloads in log-time order, and the counts found by a full scan."""
    from mcap.reader import make_reader

    h: dict[str, Any] = defaultdict(hashlib.sha256)
    n: dict[str, int] = defaultdict(int)
    with open(path, "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages(log_time_order=True):
            h[ch.topic].update(len(msg.data).to_bytes(4, "little"))
            h[ch.topic].update(msg.data)
            n[ch.topic] += 1
    return {k: v.hexdigest() for k, v in h.items()}, dict(n)


def rosbags_file(bag: Path) -> Path:
    files = sorted(bag.glob("*.mcap"))
    assert len(files) == 1, files
    return files[0]


def main() -> None:
    p = C.parser(__doc__.splitlines()[0], minutes=10)
    p.add_argument(
        "--no-check-bytes", action="store_true", help="skip the payload comparison (a full read of all files)"
    )
    p.add_argument("--skip-a", action="store_true", help="skip baseline A (the slow one)")
    p.add_argument("--repeat", type=int, default=1, help="timed runs of each writer, median reported (default 1)")
    p.add_argument("--profile", action="store_true", help="cProfile one more write of ours (top 15 by own time)")
    args = p.parse_args()
    duration = args.minutes * 60
    print(f"MCAP write, {args.minutes:g}-minute two-participant session (seed {args.seed})")
    arrays = C.session_arrays(duration, args.seed)
    clocks = C.session_clocks(duration, args.seed)
    print(f"session: {C.describe_session(arrays)}")
    prep = C.timed(lambda: C.prepare_session(arrays, clocks))
    streams: list[StreamData] = prep.result
    payloads = encode_payloads(streams)
    order = merged_order(streams)
    n_msgs = len(order[1])

    with C.scratch(args.tmp, "gazelog-bench-mcap-") as tmp:
        # Warm-up on a 2-second session: imports, the typestore, schema texts, code paths.
        small = C.prepare_session(C.session_arrays(2.0, args.seed), C.session_clocks(2.0, args.seed))
        write_ours(tmp / "warm.mcap", small)
        write_rosbags_payloads(tmp / "warm_b", small, encode_payloads(small), merged_order(small))
        write_rosbags_typestore(tmp / "warm_a", small)
        counter = iter(range(10**6))

        def fresh(name: str) -> Path:
            return tmp / f"{name}-{next(counter)}"

        def timed_runs(fn: Callable[[Path], Any], name: str) -> C.Timing:
            runs = []
            for _ in range(max(1, args.repeat)):
                path = fresh(name)
                runs.append(C.timed(fn, path))
                keep = path
            out = sorted(runs, key=lambda r: r.wall_s)[len(runs) // 2]  # the median run
            out.result = keep
            return out

        ours = timed_runs(lambda path: write_ours(path, streams), "ours.mcap")
        ours_path = ours.result
        enc = C.timed(lambda: encode_payloads(streams))
        b = timed_runs(lambda path: write_rosbags_payloads(path, streams, payloads, order), "bag_b")
        a = None if args.skip_a else timed_runs(lambda path: write_rosbags_typestore(path, streams), "bag_a")

        files = {"ours": ours_path, "B": rosbags_file(b.result)}
        if a is not None:
            files["A"] = rosbags_file(a.result)
        counts = {k: topic_counts(v) for k, v in files.items()}
        same_counts = all(c == counts["ours"] for c in counts.values())
        digests: dict[str, dict[str, str]] = {}
        if not args.no_check_bytes:
            for k, v in files.items():
                d, scanned = topic_digests(v)
                digests[k] = d
                same_counts = same_counts and scanned == counts[k]
        sizes = {k: v.stat().st_size for k, v in files.items()}
        layouts = {k: chunk_layout(v) for k, v in files.items()}
        if args.profile:
            print("\ncProfile of write_session_mcap (top 15 by own time):")
            C.profile(lambda: write_ours(fresh("profiled.mcap"), streams), sort="tottime")

    rate = n_msgs / ours.wall_s
    rows = [
        ["ours: write_session_mcap", C.fmt_s(ours.wall_s), C.fmt_s(ours.cpu_s), "-", "-", "-", "-"],
        ["  + prepare_stream (10 streams)", C.fmt_s(prep.wall_s), C.fmt_s(prep.cpu_s), "-", "-", "-", "-"],
        ["  (StreamCodec.encode + encode_tf alone)", C.fmt_s(enc.wall_s), C.fmt_s(enc.cpu_s), "-", "-", "-", "-"],
    ]
    if a is not None:
        sa = C.speedup(a.wall_s, ours.wall_s)
        rows.append(
            ["A: rosbags Writer + typestore/serialize_cdr", C.fmt_s(a.wall_s), C.fmt_s(a.cpu_s), "-", "-", "-", "-"]
        )
        rows.append(
            [
                "ours vs A",
                C.fmt_s(ours.wall_s),
                C.fmt_s(ours.cpu_s),
                f"≥ {TARGET_SPEEDUP}×",
                C.fmt_s(a.wall_s),
                C.fmt_ratio(sa),
                C.verdict(sa is not None and sa >= TARGET_SPEEDUP),
            ]
        )
        si = C.speedup(a.wall_s, ours.wall_s + prep.wall_s)
        rows.append(
            [
                "ours incl. prepare_stream vs A",
                C.fmt_s(ours.wall_s + prep.wall_s),
                C.fmt_s(ours.cpu_s + prep.cpu_s),
                f"≥ {TARGET_SPEEDUP}×",
                C.fmt_s(a.wall_s),
                C.fmt_ratio(si),
                C.verdict(si is not None and si >= TARGET_SPEEDUP),
            ]
        )
    sb = C.speedup(b.wall_s, ours.wall_s)
    rows.append(["B: rosbags Writer, our payloads", C.fmt_s(b.wall_s), C.fmt_s(b.cpu_s), "-", "-", "-", "-"])
    rows.append(
        [
            "ours vs B (writer only)",
            C.fmt_s(ours.wall_s),
            C.fmt_s(ours.cpu_s),
            f"≥ {TARGET_SPEEDUP}×",
            C.fmt_s(b.wall_s),
            C.fmt_ratio(sb),
            C.verdict(sb is not None and sb >= TARGET_SPEEDUP),
        ]
    )
    C.print_table(f"{n_msgs:,} messages; ours {rate:,.0f} msg/s", C.RESULT_HEADER, rows)

    topics = sorted(counts["ours"])
    C.print_table(
        "read back with mcap: messages per topic",
        ["topic", *files.keys()],
        [[t, *(f"{counts[k].get(t, 0):,}" for k in files)] for t in topics],
    )
    print(f"same message count per topic in every file: {'yes' if same_counts else 'NO'}")
    if digests:
        same = {k: [t for t in topics if digests[k].get(t) == digests["ours"].get(t)] for k in digests}
        for k in digests:
            if k != "ours":
                print(
                    f"payloads byte-identical to ours ({k}): {len(same[k])}/{len(topics)} topics"
                    + ("" if len(same[k]) == len(topics) else f"; differ: {sorted(set(topics) - set(same[k]))}")
                )
    C.print_table(
        "files (zstd chunks; ours writes chunk CRCs, rosbags does not)",
        ["file", "size", "chunks", "channels/chunk (max)", "mean chunk (uncompressed)"],
        [
            [
                k,
                C.fmt_bytes(sizes[k]),
                f"{layouts[k]['chunks']:,}",
                f"{layouts[k]['max_channels']}",
                C.fmt_bytes(layouts[k]["mean_bytes"]),
            ]
            for k in files
        ],
    )


if __name__ == "__main__":
    C.run(main)

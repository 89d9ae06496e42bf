"""Shared helpers of the benchmark scripts: the session's arrays, a timer, the report table.

The session is the issue's reference load: two participants, each with two rigid bodies (head,
right wrist) at 120 Hz, gaze at 60 Hz and two pupil streams at 120 Hz, from
:func:`gazelog.synthetic.participant_streams`; no video, no trials. Device clocks are modelled
like the synthetic demo session (Motive on the reference clock, each Pupil clock with an
uptime epoch and a drift), so ``t_device_ns`` differs from ``t_ns`` as in real recordings.

Every script prints a table with the measured value, the target, the baseline (measured in the
same run) and ``speedup = baseline time / our time`` (> 1: we are faster than the baseline),
and exits 0 whatever happens: the scripts report, they do not gate.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shutil
import statistics
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gazelog.clock import ClockModel, ClockSegment
from gazelog.formats.inputs import StreamData, prepare_stream
from gazelog.synthetic import START_NS, SyntheticStream, participant_streams
from gazelog.timebase import NS_PER_S

PARTICIPANTS = (("p1", -1.0), ("p2", 1.0))
SESSION_ID = "bench"
STUDY = {"id": "bench", "name": "gazelog benchmarks"}


# -- the session ---------------------------------------------------------------------------
def session_arrays(duration_s: float, seed: int = 0, start_ns: int = START_NS) -> list[SyntheticStream]:
    """Both participants' poses, gaze and pupil arrays (10 streams), nothing dropped."""
    rng = np.random.default_rng(seed)
    out: list[SyntheticStream] = []
    for pid, side in PARTICIPANTS:
        out += participant_streams(pid, side, duration_s, rng, start_ns)
    return out


def session_clocks(duration_s: float, seed: int = 0, start_ns: int = START_NS) -> dict[str, ClockModel]:
    """The clocks the streams name: ``motive`` (identity) and one drifting clock per Pupil host."""
    rng = np.random.default_rng(seed + 1)
    stop_ns = start_ns + int(duration_s * NS_PER_S)
    clocks = {"motive": ClockModel("motive", method="identity", description="OptiTrack Motive (reference)")}
    for pid, _ in PARTICIPANTS:
        uptime_s = float(rng.uniform(1e3, 1e5))
        offset_ns = int((start_ns / NS_PER_S - uptime_s) * NS_PER_S)
        seg = ClockSegment(
            start_ns - NS_PER_S, stop_ns + NS_PER_S, offset_ns, float(rng.uniform(-50, 50)), start_ns - offset_ns
        )
        clocks[f"{pid}/pupil"] = ClockModel(f"{pid}/pupil", (seg,), method="truth", description="synthetic Pupil clock")
    return clocks


def device_times(s: SyntheticStream, clocks: dict[str, ClockModel]) -> np.ndarray[Any, Any]:
    return clocks[s.info["clock"]].to_device(s.t_ns)


def prepare_session(arrays: Sequence[SyntheticStream], clocks: dict[str, ClockModel]) -> list[StreamData]:
    """The arrays checked and normalised by :func:`gazelog.formats.inputs.prepare_stream`."""
    return [
        prepare_stream(s.kind, s.stream_id, s.t_ns, s.columns, t_device_ns=device_times(s, clocks), **s.info)
        for s in arrays
    ]


def write_dataset(root: Path, duration_s: float, seed: int = 0, session_id: str = SESSION_ID) -> dict[str, Any]:
    """A one-session dataset through the public writer (DatasetWriter + SessionWriter.add_stream).

    Returns the timings of the steps (wall and process CPU seconds), the message counts and the
    bytes of the input arrays (times and columns).
    """
    from gazelog.formats.writer import DatasetWriter

    t0, c0 = time.perf_counter(), time.process_time()
    arrays = session_arrays(duration_s, seed)
    clocks = session_clocks(duration_s, seed)
    t1, c1 = time.perf_counter(), time.process_time()
    with DatasetWriter(root, study=STUDY, participants=[p for p, _ in PARTICIPANTS]) as dw:
        sw = dw.session(session_id, participants=[p for p, _ in PARTICIPANTS])
        for c in clocks.values():
            sw.add_clock(c)
        for s in arrays:
            sw.add_stream(s.kind, s.stream_id, s.t_ns, s.columns, t_device_ns=device_times(s, clocks), **s.info)
        t2, c2 = time.perf_counter(), time.process_time()
        sw.commit()
    t3, c3 = time.perf_counter(), time.process_time()
    samples = sum(len(s.t_ns) for s in arrays)
    tf = sum(len(s.t_ns) for s in arrays if s.kind == "pose")
    input_bytes = sum(s.t_ns.nbytes + sum(np.asarray(v).nbytes for v in s.columns.values()) for s in arrays)
    return {
        "synth_s": t1 - t0,
        "add_s": t2 - t1,
        "commit_s": t3 - t2,
        "synth_cpu_s": c1 - c0,
        "add_cpu_s": c2 - c1,
        "commit_cpu_s": c3 - c2,
        "samples": samples,
        "tf_messages": tf,
        "streams": len(arrays),
        "input_bytes": input_bytes,
    }


def dataset_for(args: argparse.Namespace, scratch_dir: Path, duration_s: float) -> Path:
    """The dataset a read benchmark measures: ``--dataset`` if given, else one written now."""
    if args.dataset is not None:
        return Path(args.dataset)
    root = scratch_dir / "dataset"
    w, _ = build_dataset(root, duration_s, args.seed)
    print(f"dataset written in {fmt_s(w.wall_s)} (child process)")
    return root


def build_dataset(root: Path, duration_s: float, seed: int = 0) -> tuple[Timing, dict[str, Any]]:
    """:func:`write_dataset` in a child process, so that the measuring process starts with a clean
    heap (as a user's analysis process would); returns the wall/CPU time and the step timings."""
    import json
    import resource
    import subprocess

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, __file__, "write-dataset", str(root), repr(duration_s), str(seed)],
        check=False,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - w0
    if out.returncode != 0:
        raise RuntimeError(f"writing the dataset failed (exit {out.returncode}):\n{out.stderr}")
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return Timing(wall, cpu), json.loads(out.stdout.strip().splitlines()[-1])


def dataset_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--dataset",
        type=Path,
        default=None,
        help=f"use this existing dataset (session {SESSION_ID!r}, e.g. from "
        f"'python benchmarks/_common.py write-dataset DIR SECONDS') instead of writing one",
    )


def describe_session(arrays: Sequence[SyntheticStream]) -> str:
    n = sum(len(s.t_ns) for s in arrays)
    tf = sum(len(s.t_ns) for s in arrays if s.kind == "pose")
    return f"{len(arrays)} streams, {n:,} samples (+{tf:,} /tf messages in the MCAP)"


# -- timing --------------------------------------------------------------------------------
@dataclass
class Timing:
    """Wall-clock (``time.perf_counter``) and process CPU (``time.process_time``) seconds."""

    wall_s: float = 0.0
    cpu_s: float = 0.0
    result: Any = None


@contextlib.contextmanager
def timer() -> Iterator[Timing]:
    t = Timing()
    w0, c0 = time.perf_counter(), time.process_time()
    try:
        yield t
    finally:
        t.wall_s = time.perf_counter() - w0
        t.cpu_s = time.process_time() - c0


def timed(fn: Callable[..., Any], *args: Any) -> Timing:
    """One call of ``fn(*args)``, timed; its return value in ``.result``."""
    with timer() as t:
        t.result = fn(*args)
    return t


@dataclass
class Stats:
    """Repeated timings of one operation."""

    runs: list[Timing] = field(default_factory=list)

    @property
    def walls(self) -> list[float]:
        return [r.wall_s for r in self.runs]

    @property
    def median(self) -> float:
        return statistics.median(self.walls)

    @property
    def mean(self) -> float:
        return statistics.fmean(self.walls)

    @property
    def min(self) -> float:
        return min(self.walls)

    @property
    def max(self) -> float:
        return max(self.walls)

    @property
    def cpu_median(self) -> float:
        return statistics.median(r.cpu_s for r in self.runs)

    @property
    def cpu_mean(self) -> float:
        return statistics.fmean(r.cpu_s for r in self.runs)

    @property
    def result(self) -> Any:
        return self.runs[-1].result


def repeat(fn: Callable[[], Any], n: int, warmup: int = 1) -> Stats:
    for _ in range(warmup):
        fn()
    return Stats([timed(fn) for _ in range(max(1, n))])


# -- formatting ----------------------------------------------------------------------------
def fmt_s(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    if seconds < 1e-3:
        return f"{seconds * 1e6:.0f} µs"
    if seconds < 1.0:
        return f"{seconds * 1e3:.1f} ms"
    return f"{seconds:.2f} s"


def fmt_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if abs(n) < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GiB"


def fmt_ratio(r: float | None) -> str:
    return "-" if r is None or not np.isfinite(r) else f"{r:.2f}×"


def speedup(baseline_s: float | None, ours_s: float | None) -> float | None:
    if baseline_s is None or ours_s is None or ours_s <= 0:
        return None
    return baseline_s / ours_s


def print_table(title: str, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    cells = [[str(c) for c in header]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    line = "  ".join("-" * w for w in widths)
    print(f"\n{title}")
    print(line)
    for k, r in enumerate(cells):
        print("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))))
        if k == 0:
            print(line)
    print(line)


def baseline_row(label: str, st: Stats, ours_s: float) -> list[str]:
    """A RESULT_HEADER row for a baseline: its mean time and how much faster ours (``ours_s``) is."""
    return [label, fmt_s(st.mean), fmt_s(st.cpu_mean), "-", fmt_s(st.mean), fmt_ratio(speedup(st.mean, ours_s)), "-"]


RESULT_HEADER = ("metric", "measured", "cpu", "target", "baseline", "speedup", "verdict")


def verdict(ok: bool | None) -> str:
    return "-" if ok is None else ("PASS" if ok else "MISS")


# -- running -------------------------------------------------------------------------------
def parser(description: str, *, minutes: float, seed: bool = True) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument(
        "--minutes",
        type=float,
        default=minutes,
        help=f"session length in minutes (default {minutes:g}, the issue's size)",
    )
    if seed:
        p.add_argument("--seed", type=int, default=0, help="seed of the synthetic session (default 0)")
    p.add_argument("--tmp", type=Path, default=None, help="parent folder of the temporary files (default: system temp)")
    return p


@contextlib.contextmanager
def scratch(parent: Path | None, prefix: str) -> Iterator[Path]:
    """A temporary folder, removed afterwards."""
    d = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


def status_kib(field: str) -> int | None:
    """A ``/proc/self/status`` memory field in KiB (``VmRSS``, ``VmHWM``), or None off Linux."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def recorded_s(raw: Path) -> float:
    """The recorded time a simulated handover study holds: its Pupil recordings' durations, summed."""
    return sum(json.loads(p.read_text())["duration_s"] for p in raw.glob("sessions/*/pupil/*/000/info.player.json"))


def dir_size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def run(main: Callable[[], None]) -> None:
    """Run a benchmark's ``main`` and exit 0, printing any error instead of failing."""
    try:
        main()
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
    except Exception:
        traceback.print_exc()
        print("\nBENCHMARK ERROR (reported above); exiting 0: benchmarks report, they do not gate.")
    sys.stdout.flush()
    sys.exit(0)


def profile(fn: Callable[[], Any], top: int = 15, sort: str = "cumulative") -> None:
    """Run ``fn`` under cProfile and print the ``top`` entries (for ``--profile``)."""
    import cProfile
    import io
    import pstats

    prof = cProfile.Profile()
    prof.runcall(fn)
    out = io.StringIO()
    pstats.Stats(prof, stream=out).strip_dirs().sort_stats(sort).print_stats(top)
    print(out.getvalue())


if __name__ == "__main__":
    # python benchmarks/_common.py write-dataset ROOT DURATION_S [SEED]
    import json

    if len(sys.argv) < 4 or sys.argv[1] != "write-dataset":
        sys.exit("usage: python benchmarks/_common.py write-dataset ROOT DURATION_S [SEED]")
    info = write_dataset(Path(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]) if len(sys.argv) > 4 else 0)
    print(json.dumps(info))

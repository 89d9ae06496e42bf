"""``convert_study`` of a simulated session, against the issue's budget, at 1, 10 and 60 minutes.

Targets (the issue): "a 10-minute simulated session (2 Pupil recordings + Motive) converts
without video in ≤ 20 s on 2 cores, with JPEG video faster than real time; cost linear in
recording length (1, 10, 60 minutes) with bounded memory."

The load: ``simulate_handover(scale="small")`` writes one 71-s session (two Pupil Capture 3.5.1
recordings with an MJPEG 640×480 world video at 30 Hz, a Motive CSV take at 120 Hz with 4 rigid
bodies and their markers). :mod:`_tiled_session` repeats it in time into a new study of exactly
``--minutes`` of Pupil recording (the Motive take has its ~5 s lead-in and ~2 s tail on top), with
every clock shifted consistently, the world video's JPEG packets copied and the trials repeated.

* ours: ``convert_study(study, out, jobs=2, video="none")`` and ``video="jpeg"`` (the study has
  one session, so it runs in the calling process), each in a child process of its own
  (``--repeat N``: N children, the median wall is shown): wall
  (``perf_counter`` around the call, imports inside the call included), CPU (user + system of
  the child and anything it waited for), peak RSS of the child (``VmHWM``), output size, and
  ``validate_dataset`` of the result (``--no-validate`` skips it).
* baselines, from the same run: the recorded length (real-time factor = recorded s / wall s);
  for linearity, the seconds per recorded minute at each length against the first (shortest)
  length's, and the marginal cost between consecutive lengths; for memory, the child's RSS right
  after importing everything the conversion uses (interpreter + libraries).
* where the time goes (``--phases-minutes``, default 10): one more conversion per video mode in a
  child whose library functions are wrapped by timers (no code changed: module attributes are
  replaced in that process only), with the peak RSS seen during each phase (a 20 ms sampler).
  ``--profile`` adds a cProfile of the no-video conversion (top functions by cumulative time).

Verdicts: wall ≤ 20 s for 10 minutes without video; real-time factor > 1 with JPEG at every
length; per-minute cost ≤ 1.25× the shortest length's (as ``bench_scaling.py``); memory bounded
= peak RSS at the longest length ≤ 1.25× the shortest length's.

    /work/venv/bin/python benchmarks/bench_convert.py                   # 1 and 10 minutes (~4 min)
    /work/venv/bin/python benchmarks/bench_convert.py --minutes 1 10 60 # + 60 minutes (~25 GB of disk)
    /work/venv/bin/python benchmarks/bench_convert.py --source DIR      # reuse a simulated study
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import resource
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import _common as C

TARGET_10MIN_NONE_S = 20.0
LINEAR_TOLERANCE = 1.25
MEMORY_TOLERANCE = 1.25
MODES = ("none", "jpeg")
MiB = 1024 * 1024


# -- in the child processes -------------------------------------------------------------------
def _peak_kib() -> int:
    own = C.status_kib("VmHWM") or resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return max(own, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)


def _cpu_s() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _import_everything() -> None:
    """What a conversion imports (for the memory baseline)."""
    import cv2  # noqa: F401
    import mcap  # noqa: F401
    import pyarrow.parquet  # noqa: F401
    import scipy.optimize  # noqa: F401

    import gazelog.converters.motive
    import gazelog.converters.pupil
    import gazelog.converters.study
    import gazelog.formats.validate
    import gazelog.formats.writer
    import gazelog.sync.solve  # noqa: F401


def child_baseline() -> dict[str, Any]:
    _import_everything()
    return {"rss_kib": C.status_kib("VmRSS"), "peak_kib": _peak_kib()}


def child_convert(study: Path, out: Path, video: str, jobs: int) -> dict[str, Any]:
    from gazelog.converters.study import convert_study

    c0, w0 = _cpu_s(), time.perf_counter()
    outcomes = convert_study(study, out, jobs=jobs, video=video)
    wall, cpu = time.perf_counter() - w0, _cpu_s() - c0
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "peak_kib": _peak_kib(),
        "outcomes": [[o.session_id, o.status, o.error, len(o.warnings)] for o in outcomes],
    }


def _rec(path: Any) -> str:
    """``p1/gaze.pldata`` of ``…/pupil/p1/000/gaze.pldata``."""
    p = Path(path)
    return f"{p.parent.parent.name}/{p.name}"


class _Phases:
    """Inclusive wall/CPU per label, and the peak RSS sampled while each label was innermost."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self.peak: dict[str, int] = {}
        self.rss_after: dict[str, int] = {}
        self.order: list[str] = []
        self.stack: list[str] = ["(outside the phases)"]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        while not self._stop.wait(0.02):
            rss = C.status_kib("VmRSS") or 0
            top = self.stack[-1]
            if rss > self.peak.get(top, 0):
                self.peak[top] = rss

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def _enter(self, label: str) -> tuple[float, float]:
        if label not in self.wall:
            self.order.append(label)
            self.wall[label] = self.cpu[label] = 0.0
            self.calls[label] = 0
        self.stack.append(label)
        return time.perf_counter(), time.thread_time()

    def _leave(self, label: str, t: tuple[float, float]) -> None:
        self.wall[label] += time.perf_counter() - t[0]
        self.cpu[label] += time.thread_time() - t[1]
        self.stack.pop()
        self.rss_after[label] = C.status_kib("VmRSS") or 0

    def wrap(self, owner: Any, name: str, label: str | Callable[..., str], *, generator: bool = False) -> None:
        fn = getattr(owner, name)

        def name_of(args: Any, kwargs: Any) -> str:
            return label(*args, **kwargs) if callable(label) else label

        if generator:

            @functools.wraps(fn)
            def gen_wrapper(*args: Any, **kwargs: Any) -> Iterator[Any]:
                lab = name_of(args, kwargs)
                it = fn(*args, **kwargs)
                while True:
                    t = self._enter(lab)
                    try:
                        item = next(it)
                    except StopIteration:
                        return
                    finally:
                        self._leave(lab, t)
                    self.calls[lab] += 1
                    yield item

            setattr(owner, name, gen_wrapper)
            return

        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            lab = name_of(args, kwargs)
            self.calls.setdefault(lab, 0)
            t = self._enter(lab)
            try:
                return fn(*args, **kwargs)
            finally:
                self._leave(lab, t)
                self.calls[lab] += 1

        setattr(owner, name, wrapper)


def _instrument(ph: _Phases) -> None:
    """Timers around the library's steps (in this process only; the library is not changed)."""
    import gazelog.formats.session_files as files
    from gazelog.converters import motive, motive_rows, pupil, session, study, video
    from gazelog.formats import writer
    from gazelog.sync import align, camera_motion

    ph.wrap(study, "read_source", lambda src, *a, **k: f"read {src.kind.value} {src.participant or ''}".rstrip())
    ph.wrap(pupil, "read_pldata", lambda path, *a, **k: f"  read_pldata {_rec(path)}")
    ph.wrap(pupil, "read_world_timestamps", lambda path, *a, **k: f"  read_world_timestamps {_rec(path)}")
    ph.wrap(pupil, "_gaze_stream", lambda rd, *a, **k: f"  gaze rows -> stream {rd.participant}")
    ph.wrap(pupil, "_pupil_streams", lambda rd, *a, **k: f"  pupil rows -> streams {rd.participant}")
    ph.wrap(motive, "read_header", "  motive header")
    ph.wrap(motive_rows, "_fast_rows", "  motive rows (pyarrow CSV)")
    ph.wrap(motive_rows, "_slow_rows", "  motive rows (slow path)")
    ph.wrap(motive, "_pose_stream", "  motive pose streams")
    ph.wrap(motive, "_point_stream", "  motive marker streams")
    ph.wrap(session, "solve_session", "sync: solve_session")
    ph.wrap(align, "track_camera", "  track_camera")
    ph.wrap(camera_motion, "gray_frames", "      gray_frames (read + decode)", generator=True)
    ph.wrap(session, "_sorted_stream", "streams to the session clock (_sorted_stream)")
    ph.wrap(writer.SessionWriter, "add_stream", "add_stream")
    ph.wrap(session, "trial_stream", "trial_stream")
    ph.wrap(session, "_add_videos", "_add_videos")
    ph.wrap(session, "_add_gaze_rays", "_add_gaze_rays")
    ph.wrap(writer.SessionWriter, "add_source", "add_source (sha256 of each input file)")
    ph.wrap(writer.SessionWriter, "commit", "commit")
    ph.wrap(files, "write_session_mcap", "  write_session_mcap")
    ph.wrap(files, "write_video_mcap", "  write_video_mcap")
    ph.wrap(video, "jpeg_frames", "    jpeg_frames (packets read)", generator=True)
    ph.wrap(files, "build_table", "  build_table")
    ph.wrap(files, "write_table", "  write_table")
    ph.wrap(files, "file_sha256", "  file_sha256")
    ph.wrap(writer, "commit_units", "  commit_units (move + manifest)")


def child_phases(study: Path, out: Path, video: str, jobs: int, profile: bool) -> dict[str, Any]:
    from gazelog.converters.study import convert_study

    ph = _Phases()
    _instrument(ph)
    ph.start()
    c0, w0 = _cpu_s(), time.perf_counter()
    if profile:
        import contextlib
        import io

        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            C.profile(lambda: convert_study(study, out, jobs=jobs, video=video), top=30)
        prof = buf.getvalue()
    else:
        convert_study(study, out, jobs=jobs, video=video)
        prof = ""
    wall, cpu = time.perf_counter() - w0, _cpu_s() - c0
    ph.stop()
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "peak_kib": _peak_kib(),
        "phases": [
            [lab, ph.wall[lab], ph.cpu[lab], ph.calls.get(lab, 0), ph.peak.get(lab, 0), ph.rss_after.get(lab, 0)]
            for lab in ph.order
        ],
        "outside_peak_kib": ph.peak.get("(outside the phases)", 0),
        "profile": prof,
    }


def child_validate(root: Path) -> dict[str, Any]:
    from gazelog.formats.validate import validate_dataset

    w0 = time.perf_counter()
    rep = validate_dataset(root)
    return {
        "wall_s": time.perf_counter() - w0,
        "ok": rep.ok,
        "errors": [str(e) for e in rep.errors[:5]],
        "n_errors": len(rep.errors),
        "n_warnings": len(rep.warnings),
        "peak_kib": _peak_kib(),
    }


def _child(*args: str) -> dict[str, Any]:
    out = subprocess.run([sys.executable, __file__, "--child", *args], check=False, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"child {args[0]} failed (exit {out.returncode}):\n{out.stderr[-4000:]}")
    res: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return res


# -- in the parent ----------------------------------------------------------------------------
def _source(args: argparse.Namespace, tmp: Path) -> Path:
    if args.source is not None:
        return Path(args.source)
    from gazelog.simulate.handover import simulate_handover

    out = tmp / "handover-small"
    t0 = time.perf_counter()
    simulate_handover(out, scale="small", seed=args.seed, jobs=args.jobs)
    print(f"simulated the source study (handover small, seed {args.seed}) in {C.fmt_s(time.perf_counter() - t0)}")
    return out


def _sizes(root: Path) -> dict[str, int]:
    out = {"total": 0, "video": 0, "mcap": 0, "parquet": 0}
    for p in root.rglob("*"):
        if not p.is_file():
            continue
        n = p.stat().st_size
        out["total"] += n
        if p.suffix == ".mcap":
            out["video" if "video" in p.as_posix() else "mcap"] += n
        elif p.suffix == ".parquet":
            out["parquet"] += n
    return out


def _load() -> str:
    try:
        return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return ""


def _mib(kib: int) -> str:
    return C.fmt_bytes(kib * 1024)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--minutes", type=float, nargs="+", default=[1.0, 10.0], help="session lengths (default 1 10)")
    p.add_argument("--video", nargs="+", choices=MODES, default=list(MODES), help="video modes (default both)")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--source", type=Path, default=None, help="a simulated handover study to tile (else simulated now)")
    p.add_argument("--tmp", type=Path, default=None)
    p.add_argument("--repeat", type=int, default=1, help="conversions per length and mode; the median is shown")
    p.add_argument("--no-validate", action="store_true", help="do not validate the converted datasets")
    p.add_argument(
        "--phases-minutes", type=float, default=10.0, help="length of the per-phase breakdown (0: none; default 10)"
    )
    p.add_argument("--profile", action="store_true", help="also cProfile the no-video conversion of that length")
    args = p.parse_args()
    minutes = sorted(set(args.minutes))
    print(f"{os.cpu_count()} CPUs, {_load()}")
    results: dict[tuple[float, str], dict[str, Any]] = {}
    tiles: dict[float, Any] = {}
    phases: dict[str, dict[str, Any]] = {}
    with C.scratch(args.tmp, "bench-convert-") as tmp:
        src = _source(args, tmp)
        import _tiled_session as T

        base = _child("baseline")
        print(f"child RSS after the imports: {_mib(base['rss_kib'])}")
        todo = list(minutes)
        if args.phases_minutes and args.phases_minutes not in todo:
            todo.append(args.phases_minutes)
        for m in todo:
            study_dir = tmp / f"tiled-{m:g}min"
            t0 = time.perf_counter()
            ts = T.tile_study(src, study_dir, m * 60.0)
            tiles[m] = ts
            print(
                f"\n{m:g} min: tiled study in {C.fmt_s(time.perf_counter() - t0)} ({ts.tiles} tiles of "
                f"{ts.period_s:.2f} s, {ts.motive_frames:,} Motive frames, world frames {ts.world_frames}, "
                f"{ts.trials} trials, {C.fmt_bytes(ts.bytes)} of which video {C.fmt_bytes(ts.video_bytes)})"
            )
            for mode in args.video:
                if m in minutes:
                    out = tmp / f"out-{m:g}-{mode}"
                    runs = []
                    for k in range(max(1, args.repeat)):
                        if k:
                            shutil.rmtree(out, ignore_errors=True)
                        runs.append(_child("convert", str(study_dir / "study.toml"), str(out), mode, str(args.jobs)))
                    walls = sorted(x["wall_s"] for x in runs)
                    r = next(x for x in runs if x["wall_s"] == walls[len(walls) // 2])
                    r["walls"] = walls
                    r["sizes"] = _sizes(out)
                    r["validate"] = None if args.no_validate else _child("validate", str(out))
                    results[(m, mode)] = r
                    v = r["validate"]
                    vtxt = (
                        "not validated"
                        if v is None
                        else (f"valid in {C.fmt_s(v['wall_s'])}" if v["ok"] else f"INVALID: {v['errors']}")
                    )
                    spread = (
                        "" if len(walls) < 2 else f" (median of {len(walls)}: {', '.join(C.fmt_s(w) for w in walls)})"
                    )
                    print(
                        f"  video={mode}: {C.fmt_s(r['wall_s'])} wall{spread}, {C.fmt_s(r['cpu_s'])} CPU, peak "
                        f"{_mib(r['peak_kib'])}, {C.fmt_bytes(r['sizes']['total'])}, {r['outcomes']}, {vtxt}; {_load()}"
                    )
                    shutil.rmtree(out, ignore_errors=True)
                if m == args.phases_minutes:
                    out = tmp / f"phases-{m:g}-{mode}"
                    prof = args.profile and mode == "none"
                    phases[mode] = _child(
                        "phases", str(study_dir / "study.toml"), str(out), mode, str(args.jobs), "1" if prof else "0"
                    )
                    shutil.rmtree(out, ignore_errors=True)
            shutil.rmtree(study_dir, ignore_errors=True)
    _report(minutes, modes=args.video, results=results, tiles=tiles, phases=phases, base=base, args=args)


def _report(
    minutes: list[float],
    *,
    modes: list[str],
    results: dict[tuple[float, str], dict[str, Any]],
    tiles: dict[float, Any],
    phases: dict[str, dict[str, Any]],
    base: dict[str, Any],
    args: argparse.Namespace,
) -> None:
    rows = []
    first = minutes[0]
    for mode in modes:
        prev: tuple[float, float] | None = None
        for m in minutes:
            r = results.get((m, mode))
            if r is None:
                continue
            rec_s = tiles[m].seconds
            wall = r["wall_s"]
            rtf = rec_s / wall
            per_min = wall / (rec_s / 60.0)
            b = results.get((first, mode))
            base_per_min = b["wall_s"] / (tiles[first].seconds / 60.0) if b else None
            ratio = per_min / base_per_min if base_per_min else None
            marginal = "-" if prev is None else C.fmt_s((wall - prev[1]) / ((rec_s - prev[0]) / 60.0))
            prev = (rec_s, wall)
            if mode == "none" and m == 10.0:
                target, ok = f"≤ {TARGET_10MIN_NONE_S:.0f} s", wall <= TARGET_10MIN_NONE_S
            elif mode == "jpeg":
                target, ok = "> 1× real time", rtf > 1.0
            else:
                target, ok = "-", None
            lin_ok = None if m == first or ratio is None else ratio <= LINEAR_TOLERANCE
            v = r["validate"]
            rows.append(
                [
                    f"{m:g} min, video={mode}",
                    C.fmt_s(wall),
                    C.fmt_s(r["cpu_s"]),
                    target,
                    f"{rec_s:.0f} s recorded",
                    f"{rtf:.1f}× real time",
                    f"{C.fmt_s(per_min)}/min",
                    "-" if m == first else C.fmt_ratio(ratio),
                    marginal,
                    _mib(r["peak_kib"]),
                    C.fmt_bytes(r["sizes"]["total"]),
                    "-" if v is None else ("valid" if v["ok"] else f"{v['n_errors']} errors"),
                    C.verdict(ok) + ("" if lin_ok is None else f" / linear {C.verdict(lin_ok)}"),
                ]
            )
    C.print_table(
        f"convert_study, {args.jobs} jobs (one session: runs in the child itself); ratio = per-minute cost / "
        f"the {first:g}-minute run's; marginal = extra seconds per extra minute since the previous length",
        [
            "run",
            "wall",
            "cpu",
            "target",
            "baseline",
            "speed",
            "per min",
            "ratio",
            "marginal/min",
            "peak RSS",
            "output",
            "validate",
            "verdict",
        ],
        rows,
    )
    mem_rows = []
    for mode in modes:
        got = [(m, results[(m, mode)]) for m in minutes if (m, mode) in results]
        if len(got) < 2:
            continue
        (m0, r0), (m1, r1) = got[0], got[-1]
        grow = (r1["peak_kib"] - r0["peak_kib"]) / (m1 - m0)
        ok = r1["peak_kib"] <= MEMORY_TOLERANCE * r0["peak_kib"]
        mem_rows.append(
            [
                f"video={mode}",
                " → ".join(f"{_mib(r['peak_kib'])} ({m:g} min)" for m, r in got),
                f"{_mib(base['rss_kib'])} after imports",
                f"{_mib(int(grow))}/min",
                f"{r1['peak_kib'] / r0['peak_kib']:.2f}×",
                C.verdict(ok),
            ]
        )
    if mem_rows:
        C.print_table(
            f"memory: peak RSS of the converting child (bounded = ≤ {MEMORY_TOLERANCE}× the shortest run's)",
            ["mode", "peak RSS", "baseline", "growth", "longest / shortest", "verdict"],
            mem_rows,
        )
    size_rows = []
    for (m, mode), r in sorted(results.items()):
        s = r["sizes"]
        size_rows.append(
            [
                f"{m:g} min, video={mode}",
                C.fmt_bytes(s["mcap"]),
                C.fmt_bytes(s["video"]),
                C.fmt_bytes(s["parquet"]),
                C.fmt_bytes(s["total"]),
                C.fmt_bytes(tiles[m].bytes),
                "-" if r["validate"] is None else C.fmt_s(r["validate"]["wall_s"]),
            ]
        )
    C.print_table(
        "output",
        ["run", "session MCAP", "video MCAPs", "Parquet", "dataset", "input study", "validate"],
        size_rows,
    )
    for mode, ph in phases.items():
        total = ph["wall_s"]
        prow = [
            [lab, C.fmt_s(w), C.fmt_s(c), str(n), f"{100 * w / total:.0f} %", _mib(pk) if pk else "-", _mib(ra)]
            for lab, w, c, n, pk, ra in ph["phases"]
        ]
        other = total - sum(w for lab, w, *_ in ph["phases"] if not lab.startswith(" "))
        prow.append(
            ["other (imports, study file, …)", C.fmt_s(other), "-", "-", f"{100 * other / total:.0f} %", "-", "-"]
        )
        prow.append(
            ["total convert_study", C.fmt_s(total), C.fmt_s(ph["cpu_s"]), "1", "100 %", _mib(ph["peak_kib"]), "-"]
        )
        C.print_table(
            f"where the time goes: {args.phases_minutes:g} min, video={mode} (inclusive wall and main-thread CPU; "
            "indented = inside the line above; peak RSS sampled while the phase was innermost; "
            "RSS after its last call)",
            ["phase", "wall", "cpu", "calls/items", "share", "peak RSS", "RSS after"],
            prow,
        )
        if ph.get("profile"):
            print(ph["profile"])


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        what = sys.argv[2]
        if what == "baseline":
            res = child_baseline()
        elif what == "convert":
            res = child_convert(Path(sys.argv[3]), Path(sys.argv[4]), sys.argv[5], int(sys.argv[6]))
        elif what == "phases":
            res = child_phases(Path(sys.argv[3]), Path(sys.argv[4]), sys.argv[5], int(sys.argv[6]), sys.argv[7] == "1")
        else:
            res = child_validate(Path(sys.argv[3]))
        print(json.dumps(res))
        sys.exit(0)
    C.run(main)

"""The ``gazelog`` command line: a thin typed layer over the library.

Every :class:`~gazelog.errors.GazelogError` becomes ``error: <message>`` on stderr and the
error's exit code; ``validate`` exits 0 for a valid dataset and 1 for an invalid one.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from gazelog import __version__
from gazelog.errors import GazelogError
from gazelog.formats.validate import ValidationReport
from gazelog.timebase import NS_PER_S, ns_to_iso


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gazelog", description="Synchronised eye-tracking + motion-capture datasets.")
    p.add_argument("--version", action="version", version=f"gazelog {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    v = sub.add_parser("validate", help="check a dataset against the format spec")
    v.add_argument("dataset", type=Path)
    v.add_argument("--json", action="store_true", help="print the report as JSON")

    i = sub.add_parser("info", help="sessions, streams, rates, durations and sync quality")
    i.add_argument("dataset", type=Path)
    i.add_argument("session", nargs="?")
    i.add_argument("--json", action="store_true")

    r = sub.add_parser("recover", help="finish or undo a commit that a crash interrupted")
    r.add_argument("dataset", type=Path)

    sim = sub.add_parser("simulate", help="generate a whole study in the devices' own file formats, with ground truth")
    ssub = sim.add_subparsers(dest="study", required=True, metavar="STUDY")
    for name, text in (
        ("handover", "paper 000: Pupil Core recordings, OptiTrack Motive CSV, rendered world video"),
        ("haptic", "paper 001: HTC Vive Pro Eye headset logs and the target scene"),
    ):
        sp = ssub.add_parser(name, help=text)
        sp.add_argument("--out", type=Path, required=True, help="output folder (absent or empty)")
        sp.add_argument("--scale", choices=("small", "paper"), default="small")
        sp.add_argument("--seed", type=_seed, default=0)
        sp.add_argument("--jobs", type=_jobs, default=None, help="worker processes (default: the CPUs available)")
        sp.add_argument("--overwrite", action="store_true", help="replace a non-empty output folder")
        if name == "handover":
            sp.add_argument(
                "--player-export", action="store_true", help="also write a Pupil Player export per recording"
            )

    from gazelog.cli_convert import add_parsers

    add_parsers(sub, _jobs)
    from gazelog.cli_label import add_parsers as add_label_parsers

    add_label_parsers(sub)
    from gazelog.cli_analyze import add_parsers as add_analyze_parsers

    add_analyze_parsers(sub)
    from gazelog.cli_annotate import add_parsers as add_annotate_parsers

    add_annotate_parsers(sub)

    d = sub.add_parser("demo", help="the main job: simulate, write, validate and summarise a study")
    d.add_argument("--out", type=Path, default=Path("gazelog-demo"), help="output folder (default: ./gazelog-demo)")
    d.add_argument("--sessions", type=int, default=2)
    d.add_argument("--duration", type=float, default=30.0, help="seconds per session")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--overwrite", action="store_true", help="replace a non-empty output folder")
    d.add_argument("--scale", choices=("small", "paper"), default="small", help="size of the simulated studies")
    d.add_argument("--no-simulate", dest="simulate", action="store_false", help="skip simulating the raw studies")
    return p


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


def _jobs(text: str) -> int:
    value = _seed(text)
    if value < 1:
        raise argparse.ArgumentTypeError("expected at least 1 job")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    out = Console()
    if not out.is_terminal:
        # Piped output (grep, files): wide enough that tables never truncate stream ids.
        out = Console(width=200)
    err = Console(stderr=True)
    try:
        if args.command == "validate":
            return _validate(args, out)
        if args.command == "info":
            return _info(args, out)
        if args.command == "demo":
            return _demo(args, out, err)
        if args.command == "recover":
            return _recover(args, out)
        if args.command == "simulate":
            return _simulate(args, out, err)
        if args.command == "convert":
            from gazelog.cli_convert import run_convert

            return run_convert(args, out, err, _Bar(err))
        if args.command == "sync":
            from gazelog.cli_convert import run_sync

            return run_sync(args, out)
        if args.command == "label":
            from gazelog.cli_label import run_label

            return run_label(args, out, _Bar(err))
        if args.command == "analyze":
            from gazelog.cli_analyze import run_analyze

            return run_analyze(args, out, _Bar(err))
        if args.command == "annotate":
            from gazelog.cli_annotate import run_annotate

            return run_annotate(args, out, err)
    except GazelogError as exc:
        # soft_wrap: one line per error, never a file path broken at the console width.
        err.print(f"error: {exc}", markup=False, highlight=False, soft_wrap=True)
        return exc.exit_code
    except KeyboardInterrupt:
        err.print("error: interrupted", markup=False)
        return 130
    raise AssertionError(args.command)  # pragma: no cover - argparse enforces the choices


def _print_report(report: ValidationReport, out: Console) -> None:
    for p in report.problems:
        out.print(f"{p.severity}: {p.file}: {p.where}: {p.message}", markup=False, highlight=False, soft_wrap=True)
    checked = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in report.checked.items())
    verdict = "valid" if report.ok else "INVALID"
    out.print(
        f"{report.dataset}: {verdict} ({len(report.errors)} errors, {len(report.warnings)} warnings; "
        f"checked {checked or 'nothing'})",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )


def _validate(args: argparse.Namespace, out: Console) -> int:
    from gazelog.formats.validate import validate_dataset

    report = validate_dataset(args.dataset)
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    else:
        _print_report(report, out)
    return 0 if report.ok else 1


def info_json(ds: Any, session: str | None) -> dict[str, Any]:
    sessions = [ds.session(session)] if session else list(ds.sessions)
    return {
        "dataset": str(ds.root),
        "study": ds.study,
        "format_version": ds.manifest.format_version,
        "sessions": [
            {
                "id": s.id,
                "participants": list(s.participants),
                "start_utc": ns_to_iso(s.start_ns),
                "duration_s": s.duration_ns / NS_PER_S,
                "clocks": [c.to_json() for c in s.clocks],
                "streams": [
                    {
                        "id": st.id,
                        "kind": st.kind,
                        "device": st.device,
                        "participant": st.participant,
                        "rate_hz": st.rate_hz,
                        "measured_rate_hz": st.measured_rate_hz,
                        "samples": st.sample_count,
                        "duration_s": (st.stop_ns - st.start_ns) / NS_PER_S,
                        "clock": st.clock,
                        "video": st.video,
                    }
                    for st in s.streams
                ],
            }
            for s in sessions
        ],
    }


def _info(args: argparse.Namespace, out: Console) -> int:
    from gazelog import open_dataset

    ds = open_dataset(args.dataset)
    data = info_json(ds, args.session)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    study = data["study"]
    out.print(
        f"[bold]{study.get('name', study['id'])}[/bold]  ({data['dataset']}, format {data['format_version']}, "
        f"{len(ds.sessions)} sessions)"
    )
    for s in data["sessions"]:
        t = Table(
            title=f"session {s['id']} · {', '.join(s['participants'])} · {s['start_utc']} · {s['duration_s']:.1f} s",
            title_justify="left",
        )
        for col in ("stream", "kind", "device", "rate Hz (nominal / measured)", "samples", "duration s", "clock"):
            t.add_column(col, justify="right" if col in ("samples", "duration s") else "left")
        for st in s["streams"]:
            rate = "-" if not st["rate_hz"] else f"{st['rate_hz']:g}"
            if st["measured_rate_hz"]:
                rate += f" / {st['measured_rate_hz']:.2f}"
            t.add_row(
                st["id"], st["kind"], st["device"], rate, str(st["samples"]), f"{st['duration_s']:.1f}", st["clock"]
            )
        out.print(t)
        c = Table(title="clocks", title_justify="left")
        for col in ("clock", "method", "segments", "offset s", "drift ppm", "quality"):
            c.add_column(col)
        for clock in s["clocks"]:
            seg = clock["segments"][0] if clock["segments"] else None
            quality = ", ".join(f"{k} {v:.3g}" for k, v in clock["quality"].items()) or "-"
            c.add_row(
                clock["id"],
                clock["method"],
                str(len(clock["segments"])),
                "-" if seg is None else f"{seg['offset_ns'] / NS_PER_S:.6f}",
                "-" if seg is None else f"{seg['drift_ppm']:.2f}",
                quality,
            )
        out.print(c)
    return 0


def _recover(args: argparse.Namespace, out: Console) -> int:
    from gazelog.formats.commit import dataset_lock, recover
    from gazelog.formats.manifest import load_manifest

    load_manifest(args.dataset)
    with dataset_lock(args.dataset):
        done = recover(args.dataset)
    for line in done or ["nothing to recover"]:
        out.print(f"{args.dataset}: {line}", markup=False, highlight=False, soft_wrap=True)
    return 0


class _Bar:
    """A rich progress display fed by the library's ``progress(stage, done, total)`` callbacks."""

    def __init__(self, console: Console) -> None:
        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
        self.bar = Progress(*columns, console=console, transient=False)
        self.tasks: dict[str, Any] = {}

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage not in self.tasks:
            self.tasks[stage] = self.bar.add_task(stage, total=total)
        self.bar.update(self.tasks[stage], completed=done, total=total)


def _count(n: int, one: str, many: str | None = None) -> str:
    return f"{n} {one if n == 1 else many or one + 's'}"


def _simulate(args: argparse.Namespace, out: Console, err: Console) -> int:
    bar = _Bar(err)
    with bar.bar:
        if args.study == "handover":
            from gazelog.simulate.handover import simulate_handover

            h = simulate_handover(
                args.out,
                scale=args.scale,
                seed=args.seed,
                player_export=args.player_export,
                overwrite=args.overwrite,
                jobs=args.jobs,
                progress=bar,
            )
            summary = (
                f"{_count(len(h.sessions), 'session')}, {_count(len(h.participants), 'participant')}, "
                f"{_count(h.trials, 'cup manipulation')}, {_count(h.world_frames, 'world-video frame')}"
            )
        else:
            from gazelog.simulate.haptic import simulate_haptic

            r = simulate_haptic(
                args.out, scale=args.scale, seed=args.seed, overwrite=args.overwrite, jobs=args.jobs, progress=bar
            )
            summary = f"{_count(len(r.sessions), 'session')}, {_count(r.trajectories, 'trajectory', 'trajectories')}"
    out.print(
        f"{args.out}: {args.study} study simulated ({summary}); see study.toml and truth/",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    return 0


def _demo(args: argparse.Namespace, out: Console, err: Console) -> int:
    from gazelog.demo import run_demo
    from gazelog.demo_report import KEY_CUES

    progress = _Bar(err)
    with progress.bar:
        result = run_demo(
            args.out,
            sessions=args.sessions,
            duration_s=args.duration,
            seed=args.seed,
            overwrite=args.overwrite,
            progress=progress,
            simulate=args.simulate,
            scale=args.scale,
        )
    if result.handover is not None:
        out.print(
            f"simulated handover study: {result.handover.out} ({_count(len(result.handover.sessions), 'session')})",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    if result.haptic is not None:
        out.print(f"simulated haptic study: {result.haptic.out}", markup=False, highlight=False, soft_wrap=True)
    _print_report(result.validation, out)
    if result.haptic_validation is not None:
        _print_report(result.haptic_validation, out)
    ns = argparse.Namespace(dataset=result.dataset, session=None, json=False)
    _info(ns, out)
    if result.labels is not None:
        for name, comp in result.labels.comparisons.items():
            pc = comp.pooled
            recall = ", ".join(
                f"{c.cue.display_name} {c.recall:.2f}" for c in pc.per_cue if c.support_b and c.cue.value in KEY_CUES
            )
            out.print(
                f"automatic labels vs truth ({name} frames): kappa {pc.kappa:.3f} over {pc.n} frames; recall {recall} "
                f"(tables and figure in {result.labels.files[0].parent})",
                markup=False,
                highlight=False,
                soft_wrap=True,
            )
    if result.sync_evaluation is not None:
        sm = result.sync_evaluation["summary"]
        out.print(
            f"sync against the truth: clock error median {sm['median_clock_error_ms']:.2f} ms, max "
            f"{sm['max_clock_error_ms']:.2f} ms over {sm['clocks_evaluated']} clocks; camera mount error max "
            f"{sm['max_mount_error_deg']:.2f}° over {sm['mounts_evaluated']} (report and figure in "
            f"{result.sync_figure.parent})"
            if sm["clocks_evaluated"] and sm["mounts_evaluated"] and result.sync_figure is not None
            else f"sync against the truth: {sm}",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    a = result.handover_analysis
    if a is not None:
        from gazelog.cli_analyze import findings_line

        out.print(
            f"handover analysis ({int((a.segments['action'] == 'handover').sum())} handovers): "
            f"{findings_line(a)} (summary, tables and figures in {a.out})",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    e = result.esn_analysis
    if e is not None:
        from gazelog.cli_analyze import esn_line

        out.print(
            f"{esn_line(e)} (tables, figures and model in {e.out})", markup=False, highlight=False, soft_wrap=True
        )
    r = result.replay_analysis
    if r is not None:
        from gazelog.cli_analyze import decided_findings

        sim = f"; MuJoCo at {r.sim.real_time_factor:.0f}x real time" if r.sim is not None else ""
        out.print(
            f"strategy replay ({r.results[r.results['sweep'] == 'main']['trial_id'].nunique()} reaches): "
            f"{decided_findings(r.findings, '001')}{sim} "
            f"(tables and figures in {r.out})",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    if result.report is not None:
        out.print(f"report: {result.report}", markup=False, highlight=False, soft_wrap=True)
    out.print(f"dataset written to {result.dataset}", markup=False, highlight=False)
    if result.haptic_dataset is not None:
        out.print(f"haptic dataset written to {result.haptic_dataset}", markup=False, highlight=False)
    ok = result.validation.ok and (result.haptic_validation is None or result.haptic_validation.ok)
    return 0 if ok else 1

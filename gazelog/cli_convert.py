"""The ``gazelog convert …`` and ``gazelog sync …`` commands (a thin layer over the converters and sync)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from gazelog.errors import UsageError

SOURCES = ("pupil", "motive", "vr", "rosbag")


def add_parsers(sub: Any, jobs_type: Any) -> None:
    c = sub.add_parser("convert", help="convert device recordings (or a whole study) into a synchronised dataset")
    csub = c.add_subparsers(dest="source", required=True, metavar="SOURCE")
    helps = {
        "pupil": "a Pupil Capture recording folder or a Pupil Player export folder",
        "motive": "an OptiTrack Motive CSV export (format 1.21-1.25)",
        "vr": "a VR headset log (HTC Vive Pro Eye / SRanipal, Unity, gazelog's haptic simulator)",
        "rosbag": "a ROS 1 .bag file or a ROS 2 bag folder (sqlite3 or MCAP)",
    }
    for name in SOURCES:
        sp = csub.add_parser(name, help=helps[name])
        sp.add_argument("path", type=Path)
        sp.add_argument("--out", type=Path, required=True, help="dataset folder (created, or a dataset to add to)")
        sp.add_argument("--session", required=True, help="session id")
        sp.add_argument("--participant", required=name in ("pupil", "vr"), help="whose recording it is")
        if name in ("motive", "vr"):
            sp.add_argument("--time-zone", help="IANA zone of the device's local times (e.g. Europe/Lisbon)")
        if name == "motive":
            sp.add_argument(
                "--rigid-body",
                action="append",
                default=[],
                metavar="NAME=PARTICIPANT:ROLE",
                help="name a rigid body's role (head, right_wrist, …); repeatable",
            )
        _common(sp)
    st = csub.add_parser("study", help="every session of a study file (study.toml), in parallel, resumably")
    st.add_argument("path", type=Path, help="the study file")
    st.add_argument("--out", type=Path, required=True, help="dataset folder")
    st.add_argument("--jobs", type=jobs_type, default=None, help="worker processes (default: the CPUs available)")
    st.add_argument("--session", action="append", default=[], help="convert only this session (repeatable)")
    _common(st)

    s = sub.add_parser("sync", help="clock synchronisation: report and evaluation")
    ssub = s.add_subparsers(dest="action", required=True, metavar="ACTION")
    r = ssub.add_parser("report", help="per session and clock: method, offset, drift, residual, confidence")
    r.add_argument("dataset", type=Path)
    r.add_argument("--json", action="store_true")
    r.add_argument("--figure", type=Path, help="write the window lags as a figure (PNG or SVG)")
    e = ssub.add_parser("evaluate", help="clock and camera-mount errors against a simulator's truth folder")
    e.add_argument("dataset", type=Path)
    e.add_argument("--truth", type=Path, required=True, help="the simulator's truth folder (RAW/truth)")
    e.add_argument("--json", action="store_true")


def _common(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--video", choices=("jpeg", "none"), default="jpeg", help="world video into the video MCAP")
    sp.add_argument(
        "--lenient", action="store_true", help="skip bad records (counted in the dataset) instead of failing"
    )
    sp.add_argument("--overwrite", action="store_true", help="replace sessions that are already in the dataset")


def _rigid_bodies(specs: list[str]) -> dict[str, tuple[str | None, str]]:
    out: dict[str, tuple[str | None, str]] = {}
    for spec in specs:
        name, sep, rest = spec.partition("=")
        participant, colon, role = rest.rpartition(":")
        if not sep or not name or not role:
            raise UsageError(f"--rigid-body {spec!r}: expected NAME=PARTICIPANT:ROLE or NAME=ROLE")
        out[name] = (participant or None, role) if colon else (None, role)
    return out


def _read_one(args: argparse.Namespace) -> Any:
    lenient = args.lenient
    if args.source == "pupil":
        from gazelog.converters.pupil_export import DATA_FILES, read_player_file, read_pupil_export

        if args.path.is_file():
            return read_player_file(args.path, participant=args.participant, lenient=lenient)
        export_files = (*DATA_FILES, "export_info.csv", "world_timestamps.csv")
        if any((args.path / n).is_file() for n in export_files):
            return read_pupil_export(args.path, participant=args.participant, lenient=lenient)
        from gazelog.converters.pupil import read_pupil_recording

        return read_pupil_recording(
            args.path, participant=args.participant, lenient=lenient, require_video=args.video != "none"
        )
    if args.source == "motive":
        from gazelog.converters.motive import read_motive

        return read_motive(
            args.path, rigid_bodies=_rigid_bodies(args.rigid_body), time_zone=args.time_zone, lenient=lenient
        )
    if args.source == "vr":
        from gazelog.converters.vr import read_vr_log

        return read_vr_log(args.path, participant=args.participant, time_zone=args.time_zone, lenient=lenient)
    from gazelog.converters.rosbag import read_rosbag

    return read_rosbag(args.path, participant=args.participant, lenient=lenient)


def run_convert(args: argparse.Namespace, out: Console, err: Console, bar: Any) -> int:
    if args.source == "study":
        return _convert_study(args, out, err, bar)
    from gazelog.converters.session import SessionInput, write_session
    from gazelog.formats.manifest import MANIFEST_NAME
    from gazelog.formats.writer import DatasetWriter

    rec = _read_one(args)
    participants = tuple(p for p in {args.participant} if p) if args.participant else ()
    extra = {s.participant for s in rec.streams if s.participant} - set(participants)
    participants += tuple(sorted(extra))
    study = None if (args.out / MANIFEST_NAME).exists() else {"id": args.out.name or "dataset", "name": args.out.name}
    with DatasetWriter(args.out, study=study) as ds:
        info, solution = write_session(
            ds,
            SessionInput(args.session, participants, (rec,)),
            video=args.video,
            overwrite=args.overwrite,
            options={"lenient": args.lenient, "source": args.source},
        )
    for w in (*rec.warnings, *solution.warnings):
        err.print(f"warning: {w}", markup=False, highlight=False, soft_wrap=True)
    skipped = f"; {rec.skipped} bad records skipped" if rec.skipped else ""
    out.print(
        f"{args.out}: session {info.id}: {len(info.streams)} streams from {args.path}{skipped}",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    return 0


def _convert_study(args: argparse.Namespace, out: Console, err: Console, bar: Any) -> int:
    from gazelog.converters.study import convert_study, summary

    with bar.bar:
        outcomes = convert_study(
            args.path,
            args.out,
            jobs=args.jobs,
            video=args.video,
            lenient=args.lenient,
            overwrite=args.overwrite,
            sessions=args.session or None,
            progress=bar,
        )
    for o in outcomes:
        if o.status == "failed":
            err.print(f"error: session {o.session_id}: {o.error}", markup=False, highlight=False, soft_wrap=True)
        for w in o.warnings:
            err.print(f"warning: session {o.session_id}: {w}", markup=False, highlight=False, soft_wrap=True)
        if o.skipped_records:
            err.print(
                f"warning: session {o.session_id}: {o.skipped_records} bad records skipped (--lenient; see the "
                "session's skipped_records and skipped_record_examples)",
                markup=False,
                highlight=False,
                soft_wrap=True,
            )
    counts = summary(outcomes)
    out.print(
        f"{args.out}: {counts['converted']} sessions converted, {counts['skipped']} already there, "
        f"{counts['failed']} failed",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    return 1 if counts["failed"] else 0


def run_sync(args: argparse.Namespace, out: Console) -> int:
    if args.action == "report":
        from gazelog.sync.report import plot_sync_report, sync_report

        report = sync_report(args.dataset)
        if args.figure:
            plot_sync_report(report, args.figure)
        if args.json:
            print(json.dumps(report, indent=2))
            return 0
        _print_sync(report, out)
        if args.figure:
            out.print(f"figure written to {args.figure}", markup=False, highlight=False)
        return 0
    from gazelog.sync.evaluate import evaluate_dataset

    result = evaluate_dataset(args.dataset, args.truth)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    t = Table(title="sync errors against the truth", title_justify="left")
    for col in ("session", "clock", "method", "max error ms", "median error ms"):
        t.add_column(col)
    for sid, s in result["sessions"].items():
        for cid, c in s.get("clocks", {}).items():
            ref = " (reference)" if cid == s.get("reference") else ""
            t.add_row(sid, cid + ref, c.get("method", "-"), _ms(c.get("error_ms")), _ms(c.get("median_error_ms")))
        for p, m in s.get("mounts", {}).items():
            t.add_row(sid, f"{p} camera mount", "signal", f"{m['mount_error_deg']:.2f}°", "")
    out.print(t)
    sm = result["summary"]
    out.print(
        f"clocks: median {_ms(sm['median_clock_error_ms'])} ms, max {_ms(sm['max_clock_error_ms'])} ms over "
        f"{sm['clocks_evaluated']}; mounts: max {_ms(sm['max_mount_error_deg'])}° over {sm['mounts_evaluated']}",
        markup=False,
        highlight=False,
    )
    return 0


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def _print_sync(report: dict[str, Any], out: Console) -> None:
    for sid, s in report["sessions"].items():
        t = Table(title=f"session {sid} · reference clock {s['reference']}", title_justify="left")
        for col in ("clock", "method", "offset s", "drift ppm", "residual ms", "peak", "confidence", "streams"):
            t.add_column(col)
        for cid, c in s["clocks"].items():
            t.add_row(
                cid,
                c["method"] + (" ⚠" if c["warning"] else ""),
                f"{c['offset_s']:.6f}",
                f"{c['drift_ppm']:+.2f}",
                _ms(c.get("residual_rms_ms")),
                _ms(c.get("correlation_peak")),
                _ms(c.get("confidence")),
                str(len(c["streams"])),
            )
        out.print(t)
        for w in s["warnings"]:
            out.print(f"warning: {w}", markup=False, highlight=False, soft_wrap=True)

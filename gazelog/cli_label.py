"""The ``gazelog label …`` commands (a thin layer over :mod:`gazelog.annotate`)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from gazelog.cues import GazeCue


def add_parsers(sub: Any) -> None:
    lab = sub.add_parser("label", help="gaze-cue labels of world-video frames: automatic, imported, agreement")
    lsub = lab.add_subparsers(dest="label_command", required=True, metavar="ACTION")
    a = lsub.add_parser("auto", help="label every frame from the gaze rays and the study's scene model")
    a.add_argument("dataset", type=Path)
    a.add_argument("--session", action="append", default=[], help="label only this session (repeatable)")
    a.add_argument("--scene", type=Path, help="a scene file to use instead of the one stored with the sessions")
    a.add_argument("--fixations", choices=("idt", "ivt"), default="idt", help="fixation detector (default: idt)")
    i = lsub.add_parser("import", help="store labels from a file as a label source")
    i.add_argument("dataset", type=Path)
    i.add_argument(
        "file", type=Path, help="a label CSV, Pupil Player annotations.csv, a Capture recording or RAW/truth"
    )
    i.add_argument("--source", required=True, help="name of the label source (lower case, e.g. alice, pupil, truth)")
    i.add_argument("--kind", choices=("imported", "manual"), default="imported", help="how the labels rank")
    i.add_argument("--session", help="the session (when the file does not say and there is a choice)")
    i.add_argument("--participant", help="whose labels they are (when the file does not say)")
    g = lsub.add_parser("agreement", help="Cohen's kappa, confusion and per-cue precision/recall of two sources")
    g.add_argument("dataset", type=Path)
    g.add_argument("--a", required=True, help="the source to score (e.g. auto)")
    g.add_argument("--b", required=True, help="the reference source (e.g. truth)")
    g.add_argument("--truth", type=Path, help="read the source 'truth' from a simulated study's truth folder")
    g.add_argument("--session", action="append", default=[], help="only this session (repeatable)")
    g.add_argument("--participant", action="append", default=[], help="only this participant (repeatable)")
    g.add_argument(
        "--action",
        action="append",
        default=[],
        help="only frames in the participant's trials of this action (handover)",
    )
    g.add_argument("--json", action="store_true")
    s = lsub.add_parser("sources", help="the label sources of a dataset and their frame counts")
    s.add_argument("dataset", type=Path)
    c = lsub.add_parser("commit", help="write the annotation tool's journalled edits as manual label sources")
    c.add_argument("dataset", type=Path)
    c.add_argument("--annotator", action="append", default=[], help="only this annotator's layers (repeatable)")
    c.add_argument("--session", action="append", default=[], help="only this session (repeatable)")


def run_label(args: argparse.Namespace, out: Console, bar: Any) -> int:
    if args.label_command == "auto":
        return _auto(args, out, bar)
    if args.label_command == "import":
        return _import(args, out)
    if args.label_command == "agreement":
        return _agreement(args, out)
    if args.label_command == "commit":
        return _commit(args, out)
    return _sources(args, out)


def _commit(args: argparse.Namespace, out: Console) -> int:
    from gazelog.annotation_tool.commit import commit_dataset
    from gazelog.cli_annotate import print_commits

    results = commit_dataset(args.dataset, annotators=args.annotator or None, sessions=args.session or None)
    print_commits(results, out)
    return 0


def _auto(args: argparse.Namespace, out: Console, bar: Any) -> int:
    from gazelog.annotate.auto import auto_label_dataset
    from gazelog.annotate.events import FixationMethod
    from gazelog.annotate.labeller import LabelParams
    from gazelog.annotate.scene_file import read_scene_file

    scene = read_scene_file(args.scene) if args.scene is not None else None
    params = LabelParams(fixation_method=FixationMethod(args.fixations))
    with bar.bar:
        results = auto_label_dataset(
            args.dataset, sessions=args.session or None, scene=scene, params=params, progress=bar
        )
    t = Table(title=f"{args.dataset}: automatic labels")
    for col in (
        "session",
        "participant",
        "frames",
        "labelled",
        "fixations",
        "offset °",
        *(c.display_name for c in GazeCue),
    ):
        t.add_column(col, justify="left" if col in ("session", "participant") else "right")
    for r in results:
        t.add_row(
            r.session,
            r.participant,
            str(r.frames),
            str(r.frames_labelled),
            str(r.fixations),
            "-" if r.gaze_offset_deg is None else f"{r.gaze_offset_deg:.2f}",
            *(str(r.cue_frames[c.value]) for c in GazeCue),
        )
    out.print(t)
    for r in results:
        for note in r.notes:
            out.print(f"note: {r.session}: {note}", markup=False, highlight=False, soft_wrap=True)
    return 0


def _import(args: argparse.Namespace, out: Console) -> int:
    from gazelog.annotate.importing import import_labels
    from gazelog.annotate.store import LabelKind

    results = import_labels(
        args.dataset,
        args.file,
        source=args.source,
        kind=LabelKind(args.kind),
        session=args.session,
        participant=args.participant,
    )
    for r in results:
        skipped = f" ({r.skipped} entries that are no cue skipped)" if r.skipped else ""
        out.print(
            f"{r.session}/{r.participant}: {r.frames_labelled} frames labelled by {args.source!r}{skipped}",
            markup=False,
            highlight=False,
        )
    return 0


def _agreement(args: argparse.Namespace, out: Console) -> int:
    from gazelog.annotate.compare import compare_sources
    from gazelog.formats.reader import DatasetReader

    with DatasetReader(args.dataset) as ds:
        result = compare_sources(
            ds,
            args.a,
            args.b,
            truth_root=args.truth,
            sessions=args.session or None,
            participants=args.participant or None,
            actions=args.action,
        )
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
        return 0
    p = result.pooled
    scope = f" on {'/'.join(result.actions)} frames" if result.actions else ""
    out.print(
        f"{args.a} vs {args.b}{scope}: kappa {p.kappa:.3f}, agreement {p.observed:.3f} over {p.n} frames "
        f"({p.n_excluded} left out: unlabelled by one side)",
        markup=False,
        highlight=False,
    )
    t = Table(title=f"per cue ({args.b} is the reference)")
    for col in ("cue", f"frames {args.a}", f"frames {args.b}", "precision", "recall", "F1"):
        t.add_column(col, justify="left" if col == "cue" else "right")
    for c in p.per_cue:
        if c.support_a or c.support_b:
            t.add_row(c.cue.display_name, str(c.support_a), str(c.support_b), _f(c.precision), _f(c.recall), _f(c.f1))
    out.print(t)
    t2 = Table(title="per participant")
    for col in ("session", "participant", "frames", "kappa"):
        t2.add_column(col)
    for s in result.per_participant:
        t2.add_row(s.session, s.participant, str(s.agreement.n), _f(s.agreement.kappa))
    out.print(t2)
    return 0


def _sources(args: argparse.Namespace, out: Console) -> int:
    from gazelog.annotate.store import label_sources, read_labels
    from gazelog.formats.reader import DatasetReader

    with DatasetReader(args.dataset) as ds:
        kinds = label_sources(ds)
        labels = read_labels(ds)
    t = Table(title=f"{args.dataset}: label sources")
    for col in ("source", "kind", "frames", "sessions", "annotators"):
        t.add_column(col)
    for name, kind in kinds.items():
        rows = labels[labels["source"] == name]
        t.add_row(
            name, kind.value, str(len(rows)), str(rows["session"].nunique()), ", ".join(sorted(set(rows["annotator"])))
        )
    out.print(t)
    return 0


def _f(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.3f}"

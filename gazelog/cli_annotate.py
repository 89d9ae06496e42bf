"""``gazelog annotate``: the local annotation web app (a thin layer over :mod:`gazelog.annotation_tool`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import Console


def add_parsers(sub: Any) -> None:
    a = sub.add_parser(
        "annotate",
        help="review and label world-video frames in the browser (a local web app)",
        description="Serve the annotation tool for a dataset on this machine. Every edit is journalled "
        "in DS/annotations/journal.sqlite3 before it is acknowledged; at exit (Ctrl+C or SIGTERM) the "
        "edits are committed as manual label sources, one per annotator.",
    )
    a.add_argument("dataset", type=Path)
    a.add_argument("--session", action="append", default=[], help="serve only this session (repeatable)")
    a.add_argument("--annotator", help="the default annotator name (lower case, e.g. alice)")
    a.add_argument("--host", default="127.0.0.1", help="address to listen on (default: 127.0.0.1, this machine only)")
    a.add_argument("--port", type=_port, default=8765, help="port (default: 8765; 0: any free port)")
    a.add_argument("--no-commit", dest="commit", action="store_false", help="keep the edits in the journal at exit")
    a.add_argument("--no-browser-hint", dest="hint", action="store_false", help="print only the URL")


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"port {v} is not in 0-65535")
    return v


def print_commits(results: Sequence[Any], out: Console) -> None:
    if not results:
        out.print("nothing to commit", markup=False, highlight=False)
    for r in results:
        what = (
            f"{r.frames_labelled} frames labelled, written as revision {r.source_revision}"
            if r.written
            else f"{r.frames_labelled} frames labelled, unchanged in the dataset"
        )
        out.print(
            f"committed {r.session}/{r.participant} {r.annotator} (journal revision {r.through_revision}): {what}",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )


def run_annotate(args: argparse.Namespace, out: Console, err: Console) -> int:
    from gazelog.annotation_tool.serve import serve

    def ready(url: str) -> None:
        # The first line of stdout, flushed at once: scripts and tests read the port from it.
        sys.stdout.write(url + "\n")
        sys.stdout.flush()
        if args.hint:
            err.print(
                f"annotation tool for {args.dataset}: open {url} in a browser; Ctrl+C stops"
                + (" and commits the edits" if args.commit else " (edits stay in the journal: --no-commit)"),
                markup=False,
                highlight=False,
                soft_wrap=True,
            )

    result = serve(
        args.dataset,
        sessions=args.session or None,
        annotator=args.annotator,
        host=args.host,
        port=args.port,
        commit=args.commit,
        on_ready=ready,
    )
    if args.commit:
        print_commits(result.committed, out)
    return 0

"""Running a simulation: sessions in parallel processes, progress reports, and an output folder
that appears complete or not at all."""

from __future__ import annotations

import enum
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from gazelog.errors import UsageError
from gazelog.parallel import Progress, default_jobs, no_progress, run_parallel

__all__ = ["Progress", "Scale", "default_jobs", "no_progress", "output_folder", "run_parallel"]


class Scale(enum.Enum):
    """How big a simulated study is: ``small`` (a quick look) or ``paper`` (the paper's design)."""

    SMALL = "small"
    PAPER = "paper"

    @classmethod
    def parse(cls, value: str) -> Scale:
        try:
            return cls(value)
        except ValueError:
            raise UsageError(f"unknown scale {value!r}: expected one of {', '.join(s.value for s in cls)}") from None


@contextmanager
def output_folder(out: Path, *, overwrite: bool) -> Iterator[Path]:
    """A staging folder next to ``out`` that replaces ``out`` when the block succeeds.

    ``out`` may be absent or an empty folder; a non-empty one is replaced only with
    ``overwrite``, and only once everything was written. On failure the staging folder is
    removed and ``out`` is left as it was.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError("output path exists and is not a folder", path=out)
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise UsageError("output folder exists and is not empty (pass --overwrite to replace it)", path=out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    old: Path | None = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    os.replace(staging, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)

"""Running a simulation: sessions in parallel processes, progress reports, and an output folder
that appears complete or not at all."""

from __future__ import annotations

import enum
import multiprocessing
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from gazelog.errors import UsageError

T = TypeVar("T")
R = TypeVar("R")

#: ``progress(stage, done, total)``: called with ``done == 0`` first and ``done == total`` last.
Progress = Callable[[str, int, int], None]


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


def no_progress(stage: str, done: int, total: int) -> None:
    return None


def default_jobs() -> int:
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1, 8))


def run_parallel(
    fn: Callable[[T], R],
    items: Sequence[T],
    *,
    jobs: int | None = None,
    progress: Progress = no_progress,
    stage: str = "simulate",
) -> list[R]:
    """``[fn(item) for item in items]``, in up to ``jobs`` worker processes, results in input order.

    ``fn`` and the items must be picklable (a module-level function and plain data). With one
    job, or one item, everything runs in this process. The first failure cancels the rest and
    is raised.
    """
    n = len(items)
    jobs = default_jobs() if jobs is None else jobs
    if jobs < 1:
        raise UsageError(f"jobs must be at least 1, got {jobs}")
    progress(stage, 0, n)
    if jobs == 1 or n <= 1:
        out: list[R] = []
        for i, item in enumerate(items):
            out.append(fn(item))
            progress(stage, i + 1, n)
        return out
    results: dict[int, R] = {}
    # Spawned, not forked, workers: a fork copies locks that the parent's threads (OpenCV's,
    # Arrow's pools, a test runner's) may hold at that instant, and the child then hangs.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, n), mp_context=context) as pool:
        pending: dict[Future[R], int] = {pool.submit(fn, item): i for i, item in enumerate(items)}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = pending.pop(fut)
                    results[i] = fut.result()
                    progress(stage, len(results), n)
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise
    return [results[i] for i in range(n)]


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

"""Work spread over worker processes, with progress reports: the simulator's sessions, the converters' sessions."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import TypeVar

from gazelog.errors import UsageError

T = TypeVar("T")
R = TypeVar("R")

#: ``progress(stage, done, total)``: called with ``done == 0`` first and ``done == total`` last.
Progress = Callable[[str, int, int], None]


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

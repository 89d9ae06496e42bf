"""Writing a file (or a folder) so that it is either the old one or the whole new one.

The content goes to a temporary file next to the target (same folder, so the same file
system) and is renamed over it; a failure removes the temporary file and leaves the target
as it was. :func:`staged_folder` does the same for a whole output folder.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

from gazelog.errors import UsageError

T = TypeVar("T")


def _tmp(path: Path) -> Path:
    # Keeps the suffix: matplotlib picks the image format from it.
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically; returns the path."""
    path = Path(path)
    tmp = _tmp(path)
    try:
        tmp.write_text(text, encoding="utf-8", newline="\n")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_csv(frame: Any, path: str | Path) -> Path:
    """A pandas table as CSV (no index, floats to 6 significant digits), atomically."""
    return write_text(path, frame.to_csv(index=False, float_format="%.6g"))


def save_figure(fig: Any, path: str | Path, **savefig: Any) -> Path:
    """``fig.savefig(path, **savefig)`` atomically (the format from the suffix); returns the path."""
    path = Path(path)
    tmp = _tmp(path)
    try:
        fig.savefig(tmp, **savefig)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def save_png_svg(fig: Any, folder: str | Path, name: str, *, dpi: int = 150) -> tuple[Path, Path]:
    """A matplotlib figure as ``name.png`` and ``name.svg`` in ``folder``, each whole or not at all."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    png = save_figure(fig, folder / f"{name}.png", dpi=dpi, bbox_inches="tight")
    svg = save_figure(fig, folder / f"{name}.svg", bbox_inches="tight")
    return png, svg


@contextmanager
def staged_folder(out: str | Path, *, overwrite: bool = False) -> Iterator[Path]:
    """A temporary folder next to ``out`` to build it in; renamed to ``out`` when the block
    ends normally (replacing it), removed when it raises. ``out`` must be absent or empty
    unless ``overwrite``: the refusal comes before anything is written."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not overwrite:
        raise UsageError("output folder exists and is not empty (pass --overwrite to replace it)", path=out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield staging
        if out.is_dir():
            shutil.rmtree(out)
        elif out.exists():
            out.unlink()
        staging.replace(out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def moved_outputs(result: T, old: Path, new: Path) -> T:
    """An analysis result (a dataclass with ``out``, ``figures`` {name: (png, svg)} and
    ``files`` {name: path}) built in the staged folder ``old``, with its paths under ``new``."""

    def move(p: Path) -> Path:
        return new / p.relative_to(old)

    figures = {k: (move(a), move(b)) for k, (a, b) in getattr(result, "figures").items()}  # noqa: B009
    files = {k: move(p) for k, p in getattr(result, "files").items()}  # noqa: B009
    return dataclasses.replace(result, out=new, figures=figures, files=files)  # type: ignore[type-var]

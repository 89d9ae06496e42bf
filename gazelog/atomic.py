"""Writing a file so that it is either the old one or the whole new one, never half of either.

The content goes to a temporary file next to the target (same folder, so the same file
system) and is renamed over it; a failure removes the temporary file and leaves the target
as it was.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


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

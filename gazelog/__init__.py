"""gazelog: synchronised eye-tracking, motion-capture and robot recordings as one dataset."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from gazelog.errors import GazelogError

__version__ = "0.1.0"

_here = Path(__file__).parent
if not (_here / "formats").is_dir() and (_here.parent / "formats" / "__init__.py").is_file():
    # Imported straight from a source checkout (its root is on sys.path, as with `python -m
    # gazelog` run there): the sibling folders formats/, converters/ and analysis/ are this
    # package's subpackages, as the installed package maps them.
    __path__.append(str(_here.parent))

if TYPE_CHECKING:
    from gazelog.dataset import Dataset

__all__ = ["Dataset", "GazelogError", "__version__", "open_dataset"]


def open_dataset(path: str | os.PathLike[str]) -> Dataset:
    """Open a gazelog dataset folder for reading (checks the manifest on open)."""
    from gazelog.dataset import Dataset

    return Dataset(path)

"""gazelog: synchronised eye-tracking, motion-capture and robot recordings as one dataset."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from gazelog.errors import GazelogError

__version__ = "0.1.0"

if TYPE_CHECKING:
    from gazelog.dataset import Dataset

__all__ = ["Dataset", "GazelogError", "__version__", "open_dataset"]


def open_dataset(path: str | os.PathLike[str]) -> Dataset:
    """Open a gazelog dataset folder for reading (checks the manifest on open)."""
    from gazelog.dataset import Dataset

    return Dataset(path)

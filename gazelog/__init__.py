"""gazelog: synchronised eye-tracking, motion-capture and robot recordings as one dataset."""

from __future__ import annotations

from typing import TYPE_CHECKING

from gazelog.errors import GazelogError

__version__ = "0.1.0"

if TYPE_CHECKING:
    from gazelog.dataset import Dataset

__all__ = ["Dataset", "GazelogError", "__version__", "open_dataset"]


def open_dataset(path: str | object) -> Dataset:
    """Open a gazelog dataset folder for reading (validates the manifest on open)."""
    from gazelog.dataset import Dataset

    return Dataset(path)  # type: ignore[arg-type]

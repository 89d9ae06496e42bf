"""Writing the ground truth: Parquet tables and JSON documents under ``RAW/truth/``.

Tables have int64 ``*_ns`` times on the reference clock (Unix ns, the true time), units in
column names, and the table's meaning in the Parquet key-value metadata (``gazelog.truth``).
The layout is documented in ``docs/simulation.md``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

TRUTH_VERSION = 1


def write_table(path: Path, columns: Mapping[str, Any], *, description: str) -> None:
    """One Parquet file from equal-length columns (numpy arrays or lists)."""
    arrays = {}
    for name, col in columns.items():
        arr = np.asarray(col) if not isinstance(col, list) else col
        arrays[name] = pa.array(arr)
    table = pa.table(arrays)
    meta = {b"gazelog.truth": json.dumps({"version": TRUTH_VERSION, "description": description}).encode()}
    table = table.replace_schema_metadata(meta)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="zstd")


def vector_columns(prefix: str, values: npt.ArrayLike, axes: str = "xyz", unit: str = "_m") -> dict[str, Any]:
    """``{prefix_x_m: ..., prefix_y_m: ..., ...}`` from an (n, len(axes)) array."""
    a = np.asarray(values, dtype=np.float64)
    return {f"{prefix}_{ax}{unit}": a[:, i] for i, ax in enumerate(axes)}


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"truth_version": TRUTH_VERSION, **data}, indent=2, sort_keys=False) + "\n")

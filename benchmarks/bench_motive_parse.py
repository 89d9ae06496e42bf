"""Motive CSV parsing: ``read_motive`` against a plain pandas parser and ``pyarrow.csv`` alone.

Targets (the issue): ``read_motive`` is at least 3× faster than a straightforward pandas-based
parser, and within 2× of ``pyarrow.csv.read_csv`` reading the same data rows.

The take is written with the simulator's writer (:func:`gazelog.simulate.motive_csv.write_motive_csv`,
format 1.23, CRLF, 6 decimals): ``--minutes`` at 120 Hz, 4 rigid bodies with 5 markers each
(Rigid Body + Rigid Body Marker + Marker blocks, 164 columns), with lost frames and occluded
markers. Then, ``--repeat`` times each, taking turns so that all three see the same machine load
(warm page cache):

* ours: ``read_motive(path)`` (poses and markers, canonical frame, metadata);
* baseline A, naive pandas: ``pd.read_csv`` of the file with the five label rows as a column
  MultiIndex, then per block in pandas: ``dropna``, axis relabelling and unit scaling;
* baseline B: ``pyarrow.csv.read_csv`` of the data rows alone (``skip_rows=7``, type inference,
  multithreaded), no conversion at all.

Reported: median time; speedup = baseline / ours (A: ≥ 3× wanted; B: ≥ 0.5× wanted).

    /work/venv/bin/python benchmarks/bench_motive_parse.py
    /work/venv/bin/python benchmarks/bench_motive_parse.py --minutes 1 --repeat 3
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

import _common as C
import numpy as np
import pandas as pd
import pyarrow.csv as pacsv
from scipy.spatial.transform import Rotation

from gazelog.converters.motive import read_motive
from gazelog.simulate.motive_csv import MotiveRigidBody, write_motive_csv

RATE_HZ = 120.0
BODIES = ("p1_head", "p1_wrist", "p2_head", "p2_wrist")
MARKERS = 5
TARGET_VS_PANDAS = 3.0
TARGET_VS_ARROW = 0.5


def write_take(path: Path, minutes: float, seed: int) -> int:
    """A ``minutes``-long take of four bodies at 120 Hz; returns the frame count."""
    rng = np.random.default_rng(seed)
    n = int(minutes * 60 * RATE_HZ)
    t = np.arange(n) / RATE_HZ
    bodies = []
    for k, name in enumerate(BODIES):
        p = np.stack([0.4 * np.sin(0.3 * t + k), 0.3 * np.cos(0.2 * t + k), 1.0 + 0.1 * np.sin(t + k)], axis=1)
        q = Rotation.from_rotvec(np.stack([0.2 * np.sin(t), 0.1 * t + k, 0.3 * np.cos(0.5 * t)], axis=1)).as_quat()
        lost = rng.random(n) < 0.002
        p[lost] = np.nan
        q[lost] = np.nan
        bodies.append(
            MotiveRigidBody(
                name=name,
                asset_id=rng.bytes(16).hex().upper(),
                p_m=p,
                q_xyzw=q,
                markers_body_m=rng.normal(scale=0.05, size=(MARKERS, 3)),
                marker_visible=rng.random((n, MARKERS)) > 0.05,
                mean_marker_error_m=rng.uniform(8e-5, 3e-4, n),
            )
        )
    write_motive_csv(
        path,
        take_name="Take bench",
        capture_start_local=datetime(2026, 5, 11, 9, 59, 55, 533000),
        frame_rate_hz=RATE_HZ,
        first_frame=0,
        total_frames_in_take=n,
        bodies=bodies,
        rng=rng,
    )
    return n


def naive_pandas(path: Path) -> dict[str, pd.DataFrame]:
    """A straightforward pandas parser: MultiIndex header, then one DataFrame per block."""
    with path.open(newline="", encoding="utf-8") as f:
        info = next(csv.reader(f))
    meta = dict(zip(info[::2], info[1::2], strict=False))
    rate = float(meta["Export Frame Rate"])
    scale = {"Meters": 1.0, "Centimeters": 0.01, "Millimeters": 0.001}[meta["Length Units"]]
    df = pd.read_csv(path, skiprows=2, header=[0, 1, 2, 3, 4])
    t_ns = (df.iloc[:, 0].astype("int64") * 1e9 / rate).round().astype("int64")
    out: dict[str, pd.DataFrame] = {}
    blocks: dict[tuple[str, str], list[int]] = {}
    for i, (typ, name, *_rest) in enumerate(df.columns[2:], start=2):
        blocks.setdefault((typ, name), []).append(i)
    for (typ, name), idx in blocks.items():
        sub = df.iloc[:, idx].copy()
        sub.columns = [f"{c[3]} {c[4]}".split(".")[0] for c in sub.columns]
        sub.insert(0, "t_device_ns", t_ns)
        if typ == "Rigid Body":
            sub = sub.dropna(subset=[c for c in sub.columns if c.startswith(("Rotation", "Position"))])
            res = pd.DataFrame(
                {
                    "t_device_ns": sub["t_device_ns"],
                    "x_m": sub["Position Z"] * scale,
                    "y_m": sub["Position X"] * scale,
                    "z_m": sub["Position Y"] * scale,
                    "qx": sub["Rotation Z"],
                    "qy": sub["Rotation X"],
                    "qz": sub["Rotation Y"],
                    "qw": sub["Rotation W"],
                }
            )
        else:
            sub = sub.dropna(subset=["Position X", "Position Y", "Position Z"])
            res = pd.DataFrame(
                {
                    "t_device_ns": sub["t_device_ns"],
                    "x_m": sub["Position Z"] * scale,
                    "y_m": sub["Position X"] * scale,
                    "z_m": sub["Position Y"] * scale,
                }
            )
        out[f"{typ}/{name}"] = res
    return out


def arrow_only(path: Path) -> Any:
    return pacsv.read_csv(path, read_options=pacsv.ReadOptions(skip_rows=7, autogenerate_column_names=True))


def interleaved(fns: list[Callable[[], Any]], n: int) -> list[C.Stats]:
    """Time each of ``fns`` ``n`` times, taking turns (in a rotating order) so that all see the same load."""
    for fn in fns:
        fn()
    stats = [C.Stats() for _ in fns]
    for r in range(max(1, n)):
        for k in range(len(fns)):
            i = (k + r) % len(fns)
            stats[i].runs.append(C.timed(fns[i]))
    return stats


def main() -> None:
    p = C.parser(__doc__.splitlines()[0], minutes=10)
    p.add_argument("--repeat", type=int, default=5, help="timed runs of each parser (default 5)")
    p.add_argument("--profile", action="store_true", help="cProfile one read_motive call")
    args = p.parse_args()
    print(f"Motive CSV parse, {args.minutes:g}-minute take at {RATE_HZ:g} Hz, {len(BODIES)} rigid bodies")
    with C.scratch(args.tmp, "gazelog-bench-motive-") as root:
        path = root / "Take bench.csv"
        w = C.timed(write_take, path, args.minutes, args.seed)
        print(f"take written in {C.fmt_s(w.wall_s)}: {w.result:,} frames, {C.fmt_bytes(path.stat().st_size)}")
        ours, naive, arrow = interleaved(
            [lambda: read_motive(path), lambda: naive_pandas(path), lambda: arrow_only(path)], args.repeat
        )
        if args.profile:
            C.profile(lambda: read_motive(path))
        rec = ours.result
        head = rec.stream("motive/p1_head")
        base_head = naive.result["Rigid Body/p1_head"]
        same = bool(
            np.array_equal(head.t_device_ns, base_head["t_device_ns"].to_numpy())
            and np.allclose(head.columns["x_m"], base_head["x_m"].to_numpy())
        )
        rows_ok = arrow.result.num_rows == rec.metadata["rows_read"]

    vs_pandas = C.speedup(naive.median, ours.median)
    vs_arrow = C.speedup(arrow.median, ours.median)
    rows = [
        [
            "ours: read_motive (vs naive pandas)",
            C.fmt_s(ours.median),
            C.fmt_s(ours.cpu_median),
            f"≥ {TARGET_VS_PANDAS:g}× pandas",
            C.fmt_s(naive.median),
            C.fmt_ratio(vs_pandas),
            C.verdict(vs_pandas is not None and vs_pandas >= TARGET_VS_PANDAS),
        ],
        [
            "ours: read_motive (vs pyarrow.csv)",
            C.fmt_s(ours.median),
            C.fmt_s(ours.cpu_median),
            "within 2× of pyarrow",
            C.fmt_s(arrow.median),
            C.fmt_ratio(vs_arrow),
            C.verdict(vs_arrow is not None and vs_arrow >= TARGET_VS_ARROW),
        ],
        ["baseline A: naive pandas", C.fmt_s(naive.median), C.fmt_s(naive.cpu_median), "-", "-", "-", "-"],
        ["baseline B: pyarrow.csv.read_csv", C.fmt_s(arrow.median), C.fmt_s(arrow.cpu_median), "-", "-", "-", "-"],
    ]
    C.print_table(
        f"median of {args.repeat} runs; {len(rec.streams)} streams, {rec.metadata['rows_read']:,} rows",
        C.RESULT_HEADER,
        rows,
    )
    print(f"p1_head equals the pandas baseline's: {'yes' if same else 'NO'}")
    print(f"row counts agree with pyarrow's: {'yes' if rows_ok else 'NO'}")


if __name__ == "__main__":
    C.run(main)

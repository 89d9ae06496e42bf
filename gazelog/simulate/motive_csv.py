"""OptiTrack Motive CSV exports (format version 1.23, as written by Motive 2.x), from canonical poses.

The simulator must hand the converters the file a lab would get out of Motive, so the layout
follows real 1.23 exports (``shared/samples/motive``): a row of ``key,value`` pairs in Motive's
order, an empty row, the ``Type``/``Name``/``ID`` rows, the ``Rotation``/``Position`` row and the
``Frame,Time (Seconds),X,Y,...`` axis row, then one row per frame with CRLF line endings.

Per rigid body, in the order given: the *Rigid Body* block (``Rotation X,Y,Z,W``, ``Position
X,Y,Z``, ``Mean Marker Error``) and its *Rigid Body Marker* block (the solved marker positions,
each ``Position X,Y,Z`` + ``Marker Quality``). After all bodies come the *Marker* blocks (the
measured, labelled markers ``<body>:Marker<j>``, ``Position X,Y,Z``), ordered by body name as in
the Rofunc sample. Missing data are empty cells: a lost body blanks all of its cells (pose, error,
solved markers and measured markers, since nothing can be solved or labelled without a pose); an
occluded marker blanks its measured position and its quality, while its solved position stays.

Poses come in the canonical gazelog frame and are written in Motive's Y-up frame with the inverse
of :data:`gazelog.frames.MOTIVE_Y_UP`, the mapping the converter applies on the way back.

Numbers are printed with 6 decimals like Motive, ``Time (Seconds)`` is rounded to whole
milliseconds like Motive 2/3. The rows are formatted with vectorised byte arithmetic (fixed-point
digits written into a ``uint8`` grid whose padding is then dropped), because ``%``-formatting ten
million cells takes seconds.
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np
import numpy.typing as npt

from gazelog.errors import InvalidDataError, UsageError
from gazelog.frames import MOTIVE_Y_UP

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
ByteArray = npt.NDArray[np.uint8]

__all__ = ["FORMAT_VERSION", "MotiveRigidBody", "capture_start_time_text", "write_motive_csv"]

FORMAT_VERSION = "1.23"

#: Motive's rigid-body IDs in 1.23 exports: 32 upper-case hex digits (printed in double quotes).
_ASSET_ID = re.compile(r"^[0-9A-F]{32}$")
#: Characters that would break the unquoted header cells (Motive does not quote names).
_BAD_NAME_CHARS = re.compile(r'[,"\r\n:]')
#: Per-axis standard deviation of 3-D Gaussian noise whose mean length is 1: E|N(0, s^2 I)| = s sqrt(8/pi).
_MEAN_TO_SIGMA = 1.0 / np.sqrt(8.0 / np.pi)
#: Marker Quality (0 = unstable, 1 = accurate ray convergence) of a seen marker: 1 - |N(0, s)|.
_QUALITY_SPREAD = 0.003

_DIGIT = np.frombuffer(b"0123456789", dtype=np.uint8)
_COMMA = ord(",")
_MINUS = ord("-")
_DOT = ord(".")


@dataclass(frozen=True)
class MotiveRigidBody:
    """One Motive rigid-body asset and what the cameras saw of it, frame by frame.

    ``p_m`` (n, 3) and ``q_xyzw`` (n, 4) are the true poses in the canonical gazelog world frame
    (right-handed, Z up, metres); a row that is all NaN in both means Motive lost the body in
    that frame. ``markers_body_m`` (k, 3) are the marker positions in the body frame,
    ``marker_visible`` (n, k) says which physical markers the cameras reconstructed, and
    ``mean_marker_error_m`` (n,) is Motive's per-frame mean marker residual (it also sets the
    size of the measurement noise on the Marker columns).
    """

    name: str
    asset_id: str
    p_m: FloatArray
    q_xyzw: FloatArray
    markers_body_m: FloatArray
    marker_visible: BoolArray
    mean_marker_error_m: FloatArray

    def __post_init__(self) -> None:
        where = f"MotiveRigidBody {self.name!r}"
        if not self.name or _BAD_NAME_CHARS.search(self.name) or self.name != self.name.strip():
            raise InvalidDataError(
                f"{where} name",
                found=repr(self.name),
                expected="a non-empty name without commas, quotes, colons, line breaks or outer spaces",
            )
        if not _ASSET_ID.match(self.asset_id):
            raise InvalidDataError(f"{where} asset_id", found=repr(self.asset_id), expected="32 upper-case hex digits")
        p = _floats(self.p_m, f"{where} p_m", (None, 3))
        n = p.shape[0]
        q = _floats(self.q_xyzw, f"{where} q_xyzw", (n, 4))
        b = _floats(self.markers_body_m, f"{where} markers_body_m", (None, 3))
        k = b.shape[0]
        vis = np.asarray(self.marker_visible)
        if vis.dtype != np.bool_ or vis.shape != (n, k):
            raise InvalidDataError(
                f"{where} marker_visible", found=f"{vis.dtype} {vis.shape}", expected=f"bool of shape ({n}, {k})"
            )
        err = _floats(self.mean_marker_error_m, f"{where} mean_marker_error_m", (n,))
        if not np.isfinite(b).all():
            raise InvalidDataError(f"{where} markers_body_m", found="non-finite values", expected="finite positions")
        lost_p = _gap_rows(p, f"{where} p_m")
        lost_q = _gap_rows(q, f"{where} q_xyzw")
        if not np.array_equal(lost_p, lost_q):
            i = int(np.flatnonzero(lost_p != lost_q)[0])
            raise InvalidDataError(
                f"{where} row {i}", found="a NaN position or orientation but not both", expected="both NaN or neither"
            )
        norm = np.linalg.norm(q[~lost_q], axis=1)
        if norm.size and float(np.abs(norm - 1.0).max()) > 1e-6:
            raise InvalidDataError(f"{where} q_xyzw", found="non-unit quaternions", expected="unit quaternions")
        bad_err = ~lost_p & ~(np.isfinite(err) & (err >= 0))
        if bad_err.any():
            i = int(np.flatnonzero(bad_err)[0])
            raise InvalidDataError(
                f"{where} mean_marker_error_m[{i}]", found=err[i], expected="a finite value >= 0 in tracked frames"
            )

    @property
    def n_frames(self) -> int:
        return int(np.shape(self.p_m)[0])

    @property
    def n_markers(self) -> int:
        return int(np.shape(self.markers_body_m)[0])

    @property
    def lost(self) -> BoolArray:
        """Frames in which Motive lost the body (all pose cells blank)."""
        return np.asarray(np.isnan(np.asarray(self.p_m, dtype=np.float64)).all(axis=1), dtype=np.bool_)


def _floats(a: npt.ArrayLike, where: str, shape: tuple[int | None, ...]) -> FloatArray:
    arr = np.asarray(a)
    ok_shape = arr.ndim == len(shape) and all(s is None or s == d for s, d in zip(shape, arr.shape, strict=False))
    if arr.dtype.kind not in "iuf" or not ok_shape:
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise InvalidDataError(where, found=f"{arr.dtype} {arr.shape}", expected=f"real numbers of shape {want}")
    return arr.astype(np.float64, copy=False)


def _gap_rows(a: FloatArray, where: str) -> BoolArray:
    """Rows that are all NaN; any other non-finite value is an error naming its row."""
    gap = np.asarray(np.isnan(a).all(axis=1), dtype=np.bool_)
    bad = ~gap & ~np.isfinite(a).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidDataError(f"{where}[{i}]", found=a[i].tolist(), expected="all finite, or all NaN for a lost frame")
    return gap


def capture_start_time_text(local: datetime) -> str:
    """Motive's ``Capture Start Time``: ``YYYY-MM-DD hh.mm.ss.fff AM|PM``, local time truncated to ms.

    English (``AM``/``PM``) Windows locale; the 12-hour clock shows midnight and noon as 12.
    """
    if local.tzinfo is not None:
        raise UsageError(f"capture_start_local must be a naive local datetime, got tzinfo {local.tzinfo}")
    hour12 = local.hour % 12 or 12
    ampm = "AM" if local.hour < 12 else "PM"
    return f"{local:%Y-%m-%d} {hour12:02d}.{local:%M.%S}.{local.microsecond // 1000:03d} {ampm}"


# --- vectorised fixed-point formatting ---------------------------------------------------
#
# A cell is written into a fixed-width byte slot: a leading comma, zero bytes as padding, then
# the right-aligned text. Zero bytes are dropped from the whole row block at the end, so the
# padding can sit anywhere in the slot and costs nothing in the file.

#: Cells per formatting block: large enough for numpy, small enough to stay in the CPU caches.
_CHUNK_CELLS = 1 << 17


def _digit_grid(v: npt.NDArray[np.int64], width: int, *, strip: bool) -> ByteArray:
    """ASCII digits of ``v`` right-aligned in ``width`` bytes; with ``strip`` leading zeros are 0 bytes."""
    out = np.zeros((len(v), width), dtype=np.uint8)
    for k in range(width):
        digit = (v // 10**k) % 10
        shown = (v >= 10**k) | (k == 0) if strip else np.ones(len(v), dtype=bool)
        out[:, width - 1 - k] = np.where(shown, _DIGIT[digit], 0)
    return out


@functools.cache
def _tables() -> tuple[npt.NDArray[np.uint64], npt.NDArray[np.uint32]]:
    """The two words of a 12-byte ``,%.6f`` slot for ``|x| < 100``, built once (200 kB).

    With ``r = round(|x| * 10**6) = 10**4 t + u``, the head word of index ``t`` (``t < 10**4``,
    plus ``10**4`` for negatives) is ``,`` + ``-``? + the integer digits + ``.`` + the first two
    decimals, zero-padded to 8 bytes; the tail word of index ``u`` is the last four decimals.
    The last index of each table is the empty cell: a bare comma and nothing.
    """
    t = np.arange(10**4, dtype=np.int64)
    heads = np.zeros((2 * 10**4 + 1, 8), dtype=np.uint8)
    heads[:, 0] = _COMMA
    for half in (0, 1):
        rows = heads[half * 10**4 : (half + 1) * 10**4]
        rows[:, 2:4] = _digit_grid(t // 100, 2, strip=True)
        rows[:, 4] = _DOT
        rows[:, 5:7] = _digit_grid(t % 100, 2, strip=False)
    heads[10**4 + t, np.where(t >= 1000, 1, 2)] = _MINUS
    tails = np.zeros((10**4 + 1, 4), dtype=np.uint8)
    tails[: 10**4] = _digit_grid(t, 4, strip=False)
    return heads.view(np.uint64).ravel(), tails.view(np.uint32).ravel()


def _rounded(x: FloatArray, decimals: int) -> FloatArray:
    """``|x| * 10**decimals`` rounded as printf rounds it (the exact binary value, ties to even); NaN → 0.

    ``rint`` of the product is right except within the product's own rounding error of a tie;
    those rare cells are rounded by Python's formatter, which is printf's algorithm.
    """
    scaled = np.abs(x)
    scaled *= 10.0**decimals
    r = np.rint(scaled)
    nan = np.isnan(x)
    np.copyto(r, 0.0, where=nan)
    top = float(r.max()) if r.size else 0.0
    if top >= 1e15:  # beyond this the scaled value no longer holds every integer exactly in float64
        raise InvalidDataError("motive csv value", found=float(np.nanmax(np.abs(x))), expected="|value| < 1e9")
    dist = scaled - r
    np.abs(dist, out=dist)
    near = dist > 0.5 - 1e-9 - top * 2e-16
    if near.any():
        for i in np.flatnonzero(near):
            r[i] = float(f"{abs(float(x[i])):.{decimals}f}".replace(".", ""))
    return r


def _format_fast6(x: FloatArray) -> ByteArray | None:
    """Cells ``x`` (N,) as ``,%.6f`` in 12-byte slots ``(N, 12)``; None when some ``|x|`` reaches 100."""
    r = _rounded(x, 6)
    t = np.floor(r / 1e4)  # exact: a correctly rounded quotient of integers does not cross an integer
    if t.size and float(t.max()) >= 10**4:
        return None
    u = r - t * 1e4
    head_idx = t.astype(np.intp)
    head_idx[np.signbit(x)] += 10**4
    tail_idx = u.astype(np.intp)
    nan = np.isnan(x)
    head_idx[nan] = 2 * 10**4
    tail_idx[nan] = 10**4
    heads, tails = _tables()
    out = np.empty((x.size, 12), dtype=np.uint8)
    out[:, :8].view(np.uint64)[:, 0] = heads[head_idx]
    out[:, 8:].view(np.uint32)[:, 0] = tails[tail_idx]
    return out


def _format_general(x: FloatArray, decimals: int, *, sep: bool) -> ByteArray:
    """Cells ``x`` (N,) as ``%.{decimals}f`` (with a leading comma if ``sep``) in ``(N, width)`` slots.

    The digit-by-digit path for any magnitude: frame numbers, times, and values too large for
    the tables. ``-`` is printed for negative values as printf does (``-0.000000`` too).
    """
    nan = np.isnan(x)
    v = _rounded(x, decimals).astype(np.int64)
    ip, fp = np.divmod(v, 10**decimals)
    n_int = len(str(int(ip.max()) if ip.size else 0))
    lead = 1 if sep else 0
    width = lead + 1 + n_int + (1 + decimals if decimals else 0)
    out = np.zeros((x.size, width), dtype=np.uint8)
    if sep:
        out[:, 0] = _COMMA
    units_col = lead + n_int  # the sign slot for the longest number is column ``lead``
    out[:, units_col - n_int + 1 : units_col + 1] = _digit_grid(ip, n_int, strip=True)
    if decimals:
        out[:, units_col + 1] = _DOT
        out[:, units_col + 2 :] = _digit_grid(fp, decimals, strip=False)
    neg = np.signbit(x) & ~nan
    if neg.any():
        rows = np.flatnonzero(neg)
        shown = np.ones(rows.size, dtype=np.int64)
        for k in range(1, n_int):
            shown += ip[rows] >= 10**k
        out[rows, units_col - shown] = _MINUS
    out[nan, lead:] = 0
    return out


def _format_block(values: FloatArray, decimals: int, *, sep: bool) -> ByteArray:
    """A ``(n, m)`` block of cells as ``(n, m * width)`` bytes."""
    n, m = values.shape
    if m == 0:
        return np.zeros((n, 0), dtype=np.uint8)
    flat = np.ascontiguousarray(values).reshape(-1)
    fast = _format_fast6(flat) if decimals == 6 and sep else None
    cells = fast if fast is not None else _format_general(flat, decimals, sep=sep)
    return cells.reshape(n, -1)


# --- columns -------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Column:
    type: str
    name: str
    id: str
    kind: str  # row 6
    axis: str  # row 7


def _marker_id(asset_id: str, j: int) -> str:
    """A stable GUID for the ``j``-th physical marker of a body.

    Motive's labelled-marker GUIDs are time based and share the tail of their asset's GUID
    (Rofunc sample: asset ``6375CFCE…`` and markers ``C5B98015…``, ``C5B9801D…`` with the same
    ``CE1B11ED…`` tail), so the first 32 bits are shifted and the tail is kept.
    """
    head = (int(asset_id[:8], 16) + 0x00A00000 + j + 1) % (1 << 32)
    return f"{head:08X}{asset_id[8:]}"


def _columns(bodies: Sequence[MotiveRigidBody]) -> list[_Column]:
    cols: list[_Column] = []
    for b in bodies:
        gid = f'"{b.asset_id}"'
        cols += [_Column("Rigid Body", b.name, gid, "Rotation", a) for a in "XYZW"]
        cols += [_Column("Rigid Body", b.name, gid, "Position", a) for a in "XYZ"]
        cols.append(_Column("Rigid Body", b.name, gid, "Mean Marker Error", ""))
        for j in range(b.n_markers):
            name = f"{b.name}:Marker{j + 1}"
            cols += [_Column("Rigid Body Marker", name, gid, "Position", a) for a in "XYZ"]
            cols.append(_Column("Rigid Body Marker", name, gid, "Marker Quality", ""))
    for b in sorted(bodies, key=lambda body: body.name):
        for j in range(b.n_markers):
            mid = f'"{_marker_id(b.asset_id, j)}"'
            cols += [_Column("Marker", f"{b.name}:Marker{j + 1}", mid, "Position", a) for a in "XYZ"]
    return cols


def _header(
    *,
    take_name: str,
    capture_start_local: datetime,
    frame_rate_hz: float,
    total_frames_in_take: int,
    exported_frames: int,
    columns: Sequence[_Column],
) -> str:
    info = [
        ("Format Version", FORMAT_VERSION),
        ("Take Name", take_name),
        ("Take Notes", ""),
        ("Capture Frame Rate", f"{frame_rate_hz:.6f}"),
        ("Export Frame Rate", f"{frame_rate_hz:.6f}"),
        ("Capture Start Time", capture_start_time_text(capture_start_local)),
        ("Total Frames in Take", str(total_frames_in_take)),
        ("Total Exported Frames", str(exported_frames)),
        ("Rotation Type", "Quaternion"),
        ("Length Units", "Meters"),
        ("Coordinate Space", "Global"),
    ]
    rows = [
        ",".join(f"{k},{v}" for k, v in info),
        "",
        ",".join([",Type", *(c.type for c in columns)]),
        ",".join([",Name", *(c.name for c in columns)]),
        ",".join([",ID", *(c.id for c in columns)]),
        ",".join([",", *(c.kind for c in columns)]),
        ",".join(["Frame,Time (Seconds)", *(c.axis for c in columns)]),
    ]
    return "".join(r + "\r\n" for r in rows)


# --- data ------------------------------------------------------------------------------------


def _rotation_matrices(q: FloatArray) -> FloatArray:
    """Rotation matrices ``(n, 3, 3)`` of unit quaternions ``(n, 4)`` xyzw; NaN rows give NaN matrices."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=1,
    )


def _body_values(body: MotiveRigidBody, rng: np.random.Generator) -> tuple[list[FloatArray], FloatArray]:
    """The body's own column blocks (8 + 4k columns in all) and its Marker columns (n, 3k), in Motive's frame.

    Everything is mapped into Motive's frame first (pose and body-frame markers alike: the
    mapping is a proper rotation, so ``positions(R b) == R' positions(b)``) and the markers are
    solved there. Noise, then quality, are drawn from ``rng`` in this fixed order, so one seed
    gives one file.
    """
    inv = MOTIVE_Y_UP.inverse()
    n, k = body.n_frames, body.n_markers
    lost = body.lost
    q = inv.quaternions(np.asarray(body.q_xyzw, dtype=np.float64))
    p = inv.positions(np.asarray(body.p_m, dtype=np.float64))
    b = inv.positions(np.asarray(body.markers_body_m, dtype=np.float64).reshape(k, 3))
    err = np.where(lost, np.nan, np.asarray(body.mean_marker_error_m, dtype=np.float64))
    solved = p[:, None, :] + np.matmul(_rotation_matrices(q), b.T).transpose(0, 2, 1)  # NaN where lost
    noise = rng.standard_normal((n, k, 3))
    quality = np.clip(1.0 - np.abs(rng.standard_normal((n, k))) * _QUALITY_SPREAD, 0.0, 1.0)
    visible = np.asarray(body.marker_visible, dtype=np.bool_) & ~lost[:, None]
    solved_cells = np.empty((n, k, 4), dtype=np.float64)
    solved_cells[:, :, :3] = solved
    solved_cells[:, :, 3] = np.where(visible, quality, np.nan)
    sigma = np.nan_to_num(err) * _MEAN_TO_SIGMA
    measured = np.where(visible[:, :, None], solved + noise * sigma[:, None, None], np.nan)
    # Joined a few rows at a time while formatting: one (n, 8 + 4k) copy would cost more than its use.
    return [q, p, err[:, None], solved_cells.reshape(n, 4 * k)], measured.reshape(n, 3 * k)


def _data_chunks(
    frames: npt.NDArray[np.int64], time_ms: npt.NDArray[np.int64], blocks: Sequence[FloatArray]
) -> Iterator[bytes]:
    """The data rows as bytes, a block of rows at a time; ``blocks`` are the column blocks in file order."""
    crlf = np.frombuffer(b"\r\n", dtype=np.uint8)
    # Whole milliseconds divided by 1000 print exactly (0.025 s is 0.025000).
    times = time_ms / 1000.0
    n_cols = sum(b.shape[1] for b in blocks)
    rows_per_chunk = max(1, _CHUNK_CELLS // max(1, n_cols))
    for s in range(0, len(frames), rows_per_chunk):
        sl = slice(s, s + rows_per_chunk)
        n = len(frames[sl])
        grid = np.concatenate(
            [
                _format_block(frames[sl, None].astype(np.float64), 0, sep=False),
                _format_block(times[sl, None], 6, sep=True),
                _format_block(np.concatenate([b[sl] for b in blocks], axis=1), 6, sep=True),
                np.broadcast_to(crlf, (n, 2)),
            ],
            axis=1,
        )
        yield grid.tobytes().translate(None, b"\0")


def write_motive_csv(
    path: Path,
    *,
    take_name: str,
    capture_start_local: datetime,
    frame_rate_hz: float,
    first_frame: int,
    total_frames_in_take: int,
    bodies: Sequence[MotiveRigidBody],
    rng: np.random.Generator,
    overwrite: bool = False,
) -> None:
    """Write ``bodies`` as a Motive 2.x CSV export (format 1.23, quaternions, metres, CRLF).

    Row ``i`` is Motive frame ``first_frame + i`` of a take of ``total_frames_in_take`` frames
    captured from ``capture_start_local`` (naive local time, written to the ms) at
    ``frame_rate_hz``; its time is that frame's offset from the take start, rounded to the ms.
    The file is written next to ``path`` and renamed into place, so it appears complete or not
    at all; an existing file is replaced only with ``overwrite`` (else :class:`UsageError`).
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise UsageError("file exists (pass overwrite=True to replace it)", path=path)
    if not take_name or re.search(r'[,"\r\n]', take_name):
        raise InvalidDataError(
            "take_name", found=repr(take_name), expected="non-empty text without commas, quotes or line breaks"
        )
    if not (np.isfinite(frame_rate_hz) and frame_rate_hz > 0):
        raise InvalidDataError("frame_rate_hz", found=frame_rate_hz, expected="a positive number")
    lengths = {b.n_frames for b in bodies}
    if len(lengths) > 1:
        raise InvalidDataError("bodies", found=f"frame counts {sorted(lengths)}", expected="the same for every body")
    n = lengths.pop() if lengths else 0
    if first_frame < 0 or first_frame + n > total_frames_in_take:
        raise InvalidDataError(
            "first_frame/total_frames_in_take",
            found=f"frames {first_frame}..{first_frame + n - 1} of {total_frames_in_take}",
            expected="exported frames inside the take",
        )
    for attr in ("name", "asset_id"):
        seen = [getattr(b, attr) for b in bodies]
        dup = sorted({s for s in seen if seen.count(s) > 1})
        if dup:
            raise InvalidDataError(f"bodies {attr}", found=f"duplicates {dup}", expected="unique values")

    columns = _columns(bodies)
    header = _header(
        take_name=take_name,
        capture_start_local=capture_start_local,
        frame_rate_hz=frame_rate_hz,
        total_frames_in_take=total_frames_in_take,
        exported_frames=n,
        columns=columns,
    )
    blocks: list[FloatArray] = []
    markers: list[tuple[str, FloatArray]] = []
    for b in bodies:
        own, measured = _body_values(b, rng)
        blocks += own
        markers.append((b.name, measured))
    blocks += [m for _, m in sorted(markers, key=lambda item: item[0])]
    frames = first_frame + np.arange(n, dtype=np.int64)
    time_ms = np.rint(frames * (1000.0 / frame_rate_hz)).astype(np.int64)

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with tmp.open("wb") as f:
            f.write(header.encode("utf-8"))
            for chunk in _data_chunks(frames, time_ms, blocks or [np.zeros((n, 0))]):
                f.write(chunk)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise

"""Long recordings for the conversion benchmark, without rendering hours of video.

:func:`tile_study` takes a simulated study (``gazelog simulate handover``, one session: two Pupil
Capture recordings and a Motive take) and writes a new study folder whose session lasts
``seconds``: the first session's recordings repeated in time ("tiles"), every device clock
shifted by the same true period, then cut at exactly ``seconds`` of Pupil recording.

* The period is a whole number of Motive frames (``dk``), slightly longer than the Pupil
  recordings' span, and the Pupil shift of each participant is that period in the Pupil clock's
  own ticks (through the simulator's ground-truth drift, ``truth/<session>/clocks.json``), so the
  tiled session is still consistent with one linear map per clock: the clock solver sees a
  recording that could have been made, not a saw-tooth of drifts.
* ``*.pldata`` (gaze, pupil, annotation): the file's bytes are repeated with every msgpack
  ``timestamp`` float patched in place (``0xa9 "timestamp" 0xcb`` + 8 big-endian bytes: the datum's
  own and, in gaze, its ``base_data`` pupil datums'), so the ``[topic, payload]`` framing and the
  payload lengths stay as they are and each datum's ``timestamp`` equals its
  ``*_timestamps.npy`` entry bit for bit (both are the same float64 sum). ``notify.pldata`` (the
  calibration copied in at record start, ``recording.started``) is kept once.
* ``world.mp4``: the MJPEG samples are copied byte for byte into a new MP4 written here (the
  original ``stsd`` sample description, one sample per chunk, 64-bit chunk offsets and a 64-bit
  ``mdat``, so files over 4 GiB work), no decoding and no re-encoding; ``world_timestamps.npy``
  shifted like the pldata.
* The Motive CSV: tile 0 keeps the take's lead-in, the tiles then repeat the frames
  ``[f0, f0 + dk)`` and the last one keeps the take's tail; ``Frame`` and ``Time (Seconds)``
  (rounded to the ms as Motive does) are renumbered and ``Total Frames in Take`` / ``Total
  Exported Frames`` updated. Every other cell is copied.
* ``study.toml``: the trials are repeated per tile (index ``100 * k + i``) for the tiles whose
  annotations (the trials' labels) all fall before the cut; ``truth`` is dropped (the tiled
  study has no ground truth). ``info.player.json`` gets the new ``duration_s``.

It also works as a command:

    /work/venv/bin/python benchmarks/_tiled_session.py SRC_STUDY_DIR DST_DIR SECONDS
"""

from __future__ import annotations

import json
import math
import re
import shutil
import struct
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import numpy.typing as npt
import tomli_w

NS = 1_000_000_000
#: How much longer than the Pupil recordings' span one tile is (true seconds): one world frame
#: and a bit, so that the first samples of a tile follow the last ones of the previous tile.
TILE_MARGIN_S = 0.05
TS_PATTERN = b"\xa9timestamp\xcb"
PLDATA_TILED = ("gaze", "pupil", "annotation")
COPIED = ("notify.pldata", "notify_timestamps.npy", "user_info.csv", "world.intrinsics")
_TIME_RE = re.compile(rb"^(\d+),([^,]*),")


# -- clocks --------------------------------------------------------------------------------
@dataclass(frozen=True)
class TruthClock:
    """``sync = dev + offset + (dev - pivot) * drift_ppm / 1e6`` (ns), one segment."""

    offset_ns: int
    drift_ppm: float
    pivot_ns: int

    @property
    def rate(self) -> float:
        """True ns per device ns."""
        return 1.0 + self.drift_ppm * 1e-6

    def to_sync(self, dev_ns: int) -> int:
        return dev_ns + self.offset_ns + round((dev_ns - self.pivot_ns) * self.drift_ppm * 1e-6)

    def to_dev(self, sync_ns: int) -> int:
        rel = sync_ns - self.offset_ns - self.pivot_ns
        return self.pivot_ns + round(rel / self.rate)


def _truth_clocks(root: Path, session_id: str) -> dict[str, TruthClock]:
    path = root / "truth" / session_id / "clocks.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the simulator's clock truth is needed to tile a session")
    out = {}
    for cid, c in json.loads(path.read_text())["clocks"].items():
        (s,) = c["segments"]
        out[cid] = TruthClock(int(s["offset_ns"]), float(s["drift_ppm"]), int(s["device_pivot_ns"]))
    return out


def _s_to_ns(s: float) -> int:
    whole = math.floor(s)
    return whole * NS + round((s - whole) * NS)


# -- pldata ---------------------------------------------------------------------------------
@dataclass
class _Pldata:
    data: bytes
    starts: npt.NDArray[np.int64]  # record i spans data[starts[i]:starts[i + 1]]
    t_s: npt.NDArray[np.float64]  # the *_timestamps.npy entries
    patch: npt.NDArray[np.int64]  # (m, 8) byte positions of every timestamp float64

    @classmethod
    def read(cls, folder: Path, name: str) -> _Pldata:
        data = (folder / f"{name}.pldata").read_bytes()
        t_s = np.load(folder / f"{name}_timestamps.npy", allow_pickle=False).astype(np.float64)
        unpacker = msgpack.Unpacker(use_list=False, raw=False)
        unpacker.feed(data)
        starts = [0]
        for rec in unpacker:
            if not (isinstance(rec, tuple) and len(rec) == 2 and isinstance(rec[1], bytes)):
                raise ValueError(f"{folder / name}.pldata: a record that is not [topic, payload-bytes]")
            starts.append(unpacker.tell())
        if starts[-1] != len(data) or len(starts) - 1 != len(t_s):
            raise ValueError(f"{folder / name}.pldata: {len(starts) - 1} records, {len(t_s)} timestamps")
        pos = np.fromiter((m.end() for m in re.finditer(re.escape(TS_PATTERN), data)), dtype=np.int64)
        return cls(data, np.asarray(starts, dtype=np.int64), t_s, pos[:, None] + np.arange(8, dtype=np.int64))

    def check(self, records: Any) -> None:
        """Each record's own ``timestamp`` is its npy entry (else tiling would break the pairing),
        and every patched float is a time near the file's."""
        for i in records:
            d = msgpack.unpackb(
                msgpack.unpackb(self.data[self.starts[i] : self.starts[i + 1]], use_list=False)[1],
                strict_map_key=False,
            )
            if float(d["timestamp"]) != float(self.t_s[i]):
                raise ValueError(f"record {i}: datum timestamp {d['timestamp']!r} != npy {self.t_s[i]!r}")
        buf = np.frombuffer(self.data, dtype=np.uint8)
        vals = np.ascontiguousarray(buf[self.patch]).view(">f8").ravel()
        if len(vals) < len(self.t_s) or not np.all(np.abs(vals - self.t_s.mean()) < 3600.0):
            raise ValueError("a 'timestamp' float that is not a time of this recording")

    def tile(self, shift_s: float) -> tuple[np.ndarray[Any, Any], npt.NDArray[np.float64]]:
        """The file's bytes with every timestamp + ``shift_s`` (uint8 array), and the npy entries."""
        buf = np.frombuffer(self.data, dtype=np.uint8).copy()
        if shift_s != 0.0 and len(self.patch):
            vals = np.ascontiguousarray(buf[self.patch]).view(">f8").ravel() + shift_s
            buf[self.patch] = vals.astype(">f8").view(np.uint8).reshape(-1, 8)
        return buf, self.t_s + shift_s


def _write_tiled_pldata(src: Path, dst: Path, name: str, shifts: list[float], cut_s: float) -> tuple[int, list[int]]:
    """Tiles of ``<name>.pldata`` with records at or after ``cut_s`` dropped; (records, kept per tile)."""
    pl = _Pldata.read(src, name)
    n = len(pl.t_s)
    pl.check(range(n) if n <= 2000 else [*range(50), *range(n - 50, n)])
    stamps: list[npt.NDArray[np.float64]] = []
    kept: list[int] = []
    with open(dst / f"{name}.pldata", "wb") as fh:
        for shift in shifts:
            buf, t = pl.tile(shift)
            keep = t < cut_s
            if keep.all():
                fh.write(buf.data)
            elif keep.any():
                for i in np.flatnonzero(keep).tolist():
                    fh.write(buf[pl.starts[i] : pl.starts[i + 1]].data)
            stamps.append(t[keep])
            kept.append(int(keep.sum()))
    all_t = np.concatenate(stamps) if stamps else np.zeros(0)
    np.save(dst / f"{name}_timestamps.npy", all_t.astype("<f8"))
    return len(all_t), kept


# -- MP4 (MJPEG samples copied) -----------------------------------------------------------------
_CONTAINERS = {b"moov", b"trak", b"mdia", b"minf", b"stbl", b"dinf", b"edts"}


def _boxes(data: bytes, off: int, end: int) -> dict[bytes, tuple[int, int, int]]:
    """Top-level boxes of ``data[off:end]``: type -> (box start, body start, box end); first of each."""
    out: dict[bytes, tuple[int, int, int]] = {}
    while off + 8 <= end:
        size, typ = struct.unpack(">I4s", data[off : off + 8])
        hdr = 8
        if size == 1:
            size = struct.unpack(">Q", data[off + 8 : off + 16])[0]
            hdr = 16
        elif size == 0:
            size = end - off
        out.setdefault(typ, (off, off + hdr, off + size))
        off += size
    return out


def _box(typ: bytes, body: bytes) -> bytes:
    return struct.pack(">I4s", 8 + len(body), typ) + body


@dataclass
class _Mp4:
    ftyp: bytes
    mvhd: bytes
    tkhd: bytes
    mdhd: bytes
    hdlr: bytes
    vmhd: bytes
    dinf: bytes
    stsd: bytes
    deltas: npt.NDArray[np.int64]
    sizes: npt.NDArray[np.int64]
    offsets: npt.NDArray[np.int64]
    data: bytes

    @classmethod
    def read(cls, path: Path) -> _Mp4:
        data = path.read_bytes()
        top = _boxes(data, 0, len(data))
        moov = _boxes(data, top[b"moov"][1], top[b"moov"][2])
        traks = [b for b in _iter_boxes(data, top[b"moov"][1], top[b"moov"][2]) if b[0] == b"trak"]
        if len(traks) != 1:
            raise ValueError(f"{path}: {len(traks)} tracks, expected one video track")
        trak = _boxes(data, traks[0][2], traks[0][3])
        mdia = _boxes(data, trak[b"mdia"][1], trak[b"mdia"][2])
        minf = _boxes(data, mdia[b"minf"][1], mdia[b"minf"][2])
        stbl = _boxes(data, minf[b"stbl"][1], minf[b"stbl"][2])

        def whole(tbl: dict[bytes, tuple[int, int, int]], t: bytes) -> bytes:
            a, _, c = tbl[t]
            return data[a:c]

        def body(t: bytes) -> bytes:
            _, b, c = stbl[t]
            return data[b:c]

        stts = body(b"stts")
        (n_stts,) = struct.unpack(">I", stts[4:8])
        runs = np.frombuffer(stts[8 : 8 + 8 * n_stts], dtype=">u4").reshape(-1, 2).astype(np.int64)
        deltas = np.repeat(runs[:, 1], runs[:, 0])
        stsz = body(b"stsz")
        fixed, n = struct.unpack(">II", stsz[4:12])
        sizes = np.full(n, fixed, np.int64) if fixed else np.frombuffer(stsz[12 : 12 + 4 * n], ">u4").astype(np.int64)
        if b"co64" in stbl:
            co = body(b"co64")
            (nc,) = struct.unpack(">I", co[4:8])
            chunks = np.frombuffer(co[8 : 8 + 8 * nc], ">u8").astype(np.int64)
        else:
            co = body(b"stco")
            (nc,) = struct.unpack(">I", co[4:8])
            chunks = np.frombuffer(co[8 : 8 + 4 * nc], ">u4").astype(np.int64)
        stsc = body(b"stsc")
        (ns,) = struct.unpack(">I", stsc[4:8])
        sc = np.frombuffer(stsc[8 : 8 + 12 * ns], ">u4").reshape(-1, 3).astype(np.int64)
        per_chunk = np.zeros(nc, np.int64)
        for j, (first, spc, _) in enumerate(sc.tolist()):
            last = sc[j + 1, 0] - 1 if j + 1 < len(sc) else nc
            per_chunk[first - 1 : last] = spc
        offsets = np.empty(n, np.int64)
        k = 0
        for c, cnt in zip(chunks.tolist(), per_chunk.tolist(), strict=True):
            offsets[k : k + cnt] = c + np.concatenate([[0], np.cumsum(sizes[k : k + cnt - 1])])
            k += cnt
        if k != n or len(deltas) != n:
            raise ValueError(f"{path}: sample tables disagree ({k} / {len(deltas)} / {n} samples)")
        return cls(
            ftyp=whole(top, b"ftyp"),
            mvhd=whole(moov, b"mvhd"),
            tkhd=whole(trak, b"tkhd"),
            mdhd=whole(mdia, b"mdhd"),
            hdlr=whole(mdia, b"hdlr"),
            vmhd=whole(minf, b"vmhd"),
            dinf=whole(minf, b"dinf"),
            stsd=whole(stbl, b"stsd"),
            deltas=deltas,
            sizes=sizes,
            offsets=offsets,
            data=data,
        )

    @property
    def contiguous(self) -> bool:
        return bool(np.all(self.offsets[1:] == self.offsets[:-1] + self.sizes[:-1]))


def _iter_boxes(data: bytes, off: int, end: int) -> list[tuple[bytes, int, int, int]]:
    out = []
    while off + 8 <= end:
        size, typ = struct.unpack(">I4s", data[off : off + 8])
        hdr = 8
        if size == 1:
            size = struct.unpack(">Q", data[off + 8 : off + 16])[0]
            hdr = 16
        out.append((typ, off, off + hdr, off + size))
        off += size
    return out


def _patch_duration(box: bytes, duration: int, *, field_at_v0: int, field_at_v1: int) -> bytes:
    """``box`` (whole, 8-byte header) with its duration field set (versions 0 and 1)."""
    b = bytearray(box)
    if b[8] == 0:
        if duration >= 1 << 32:
            raise ValueError("duration too long for a version-0 box")
        struct.pack_into(">I", b, 8 + field_at_v0, duration)
    else:
        struct.pack_into(">Q", b, 8 + field_at_v1, duration)
    return bytes(b)


def _write_tiled_mp4(src: Mp4Source, dst: Path, counts: list[int]) -> int:
    """Tile ``k`` copies the first ``counts[k]`` samples of the source; returns the bytes written."""
    mp4 = src.mp4
    if mp4.contiguous:
        first = int(mp4.offsets[0])
        ends = mp4.offsets - first + mp4.sizes  # end of sample i in the blob
        blob = memoryview(mp4.data)[first : first + int(ends[-1])]
        rel = mp4.offsets - first
    else:
        joined = b"".join(mp4.data[o : o + s] for o, s in zip(mp4.offsets.tolist(), mp4.sizes.tolist(), strict=True))
        blob = memoryview(joined)
        rel = np.concatenate([[0], np.cumsum(mp4.sizes[:-1])])
        ends = rel + mp4.sizes
    n_total = sum(counts)
    payload = sum(int(ends[c - 1]) for c in counts if c)
    mdat_start = len(mp4.ftyp) + 16
    offs = []
    sizes = []
    deltas = []
    base = mdat_start
    for c in counts:
        if not c:
            continue
        offs.append(rel[:c] + base)
        sizes.append(mp4.sizes[:c])
        deltas.append(mp4.deltas[:c])
        base += int(ends[c - 1])
    off_all = np.concatenate(offs)
    size_all = np.concatenate(sizes)
    delta_all = np.concatenate(deltas)
    # stts: run-length encoded per-sample durations
    change = np.flatnonzero(np.diff(delta_all)) + 1
    starts = np.concatenate([[0], change])
    lengths = np.diff(np.concatenate([starts, [len(delta_all)]]))
    stts = struct.pack(">II", 0, len(starts)) + np.stack([lengths, delta_all[starts]], 1).astype(">u4").tobytes()
    stsc = struct.pack(">IIIII", 0, 1, 1, 1, 1)
    stsz = struct.pack(">III", 0, 0, n_total) + size_all.astype(">u4").tobytes()
    co64 = struct.pack(">II", 0, n_total) + off_all.astype(">u8").tobytes()
    stbl = _box(
        b"stbl", mp4.stsd + _box(b"stts", stts) + _box(b"stsc", stsc) + _box(b"stsz", stsz) + _box(b"co64", co64)
    )
    media_dur = int(delta_all.sum())
    media_ts = struct.unpack(">I", mp4.mdhd[20:24] if mp4.mdhd[8] == 0 else mp4.mdhd[28:32])[0]
    movie_ts = struct.unpack(">I", mp4.mvhd[20:24] if mp4.mvhd[8] == 0 else mp4.mvhd[28:32])[0]
    movie_dur = round(media_dur * movie_ts / media_ts)
    mdhd = _patch_duration(mp4.mdhd, media_dur, field_at_v0=16, field_at_v1=24)
    mvhd = _patch_duration(mp4.mvhd, movie_dur, field_at_v0=16, field_at_v1=24)
    tkhd = _patch_duration(mp4.tkhd, movie_dur, field_at_v0=20, field_at_v1=28)
    minf = _box(b"minf", mp4.vmhd + mp4.dinf + stbl)
    mdia = _box(b"mdia", mdhd + mp4.hdlr + minf)
    moov = _box(b"moov", mvhd + _box(b"trak", tkhd + mdia))
    with open(dst, "wb") as fh:
        fh.write(mp4.ftyp)
        fh.write(struct.pack(">I4sQ", 1, b"mdat", 16 + payload))
        for c in counts:
            if c:
                fh.write(blob[: int(ends[c - 1])])
        fh.write(moov)
    return len(mp4.ftyp) + 16 + payload + len(moov)


@dataclass
class Mp4Source:
    path: Path
    mp4: _Mp4 = field(init=False)

    def __post_init__(self) -> None:
        self.mp4 = _Mp4.read(self.path)


# -- Motive CSV -----------------------------------------------------------------------------
def _motive_time(frame: int, rate_hz: int) -> bytes:
    ms = (frame * 1000 * 2 + rate_hz) // (2 * rate_hz)  # frame / rate in ms, rounded half up
    return f"{ms // 1000}.{ms % 1000:03d}000".encode()


def _write_tiled_motive(src: Path, dst: Path, orig_of: npt.NDArray[np.int64], rate_hz: int) -> None:
    raw = src.read_bytes()
    lines = raw.split(b"\r\n")
    axis = next(i for i, ln in enumerate(lines) if ln.startswith(b"Frame,"))
    header, rows = lines[: axis + 1], [ln for ln in lines[axis + 1 :] if ln]
    rests = []
    for j, ln in enumerate(rows):
        m = _TIME_RE.match(ln)
        if m is None or int(m.group(1)) != j:
            raise ValueError(f"{src}: data row {j} is not frame {j}")
        rests.append(ln[m.end() :])
    n = len(orig_of)
    info = header[0].split(b",")
    for key in (b"Total Frames in Take", b"Total Exported Frames"):
        i = info.index(key)
        info[i + 1] = str(n).encode()
    header[0] = b",".join(info)
    with open(dst, "wb") as fh:
        fh.write(b"".join(h + b"\r\n" for h in header))
        step = 20_000
        for a in range(0, n, step):
            fh.write(
                b"".join(
                    b"%d,%s,%s\r\n" % (f, _motive_time(f, rate_hz), rests[o])
                    for f, o in zip(range(a, min(n, a + step)), orig_of[a : a + step].tolist(), strict=True)
                )
            )


# -- the study ------------------------------------------------------------------------------
@dataclass(frozen=True)
class TiledStudy:
    path: Path
    session_id: str
    seconds: float
    tiles: int
    period_s: float
    motive_frames: int
    world_frames: dict[str, int]
    records: dict[str, int]
    trials: int
    bytes: int
    video_bytes: int


def tile_study(src_root: Path, dst_root: Path, seconds: float) -> TiledStudy:
    """Write ``dst_root`` (must not exist): the first session of ``src_root`` tiled to ``seconds``."""
    src_root, dst_root = Path(src_root), Path(dst_root)
    if dst_root.exists():
        raise FileExistsError(dst_root)
    study = tomllib.loads((src_root / "study.toml").read_text())
    session = study["sessions"][0]
    sid = session["id"]
    clocks = _truth_clocks(src_root, sid)
    pupils = [s for s in session["sources"] if s["kind"] == "pupil"]
    (motive_src,) = [s for s in session["sources"] if s["kind"] == "motive"]
    m_clock = clocks[motive_src["clock"]]

    # The Pupil recordings' true span (world, gaze and pupil samples).
    first: dict[str, float] = {}
    last: dict[str, float] = {}
    for s in pupils:
        folder = src_root / s["path"]
        ts = [np.load(folder / f"{n}_timestamps.npy") for n in ("world", "gaze", "pupil")]
        first[s["participant"]] = float(min(t.min() for t in ts))
        last[s["participant"]] = float(max(t.max() for t in ts))
    p_clock = {s["participant"]: clocks[s["clock"]] for s in pupils}
    t0 = min(p_clock[p].to_sync(_s_to_ns(first[p])) for p in first)
    t_end = max(p_clock[p].to_sync(_s_to_ns(last[p])) for p in last)
    span_ns = t_end - t0

    motive_csv = src_root / motive_src["path"]
    head = motive_csv.open("rb").readline().split(b",")
    rate_hz = round(float(head[head.index(b"Export Frame Rate") + 1]))
    n_m = int(head[head.index(b"Total Exported Frames") + 1])

    def m_frame(sync_ns: int) -> float:
        return m_clock.to_dev(sync_ns) * rate_hz / NS

    dk = math.ceil((span_ns + TILE_MARGIN_S * NS) / NS * rate_hz / m_clock.rate)
    period_ns = dk * NS / rate_hz * m_clock.rate  # true ns
    f0 = math.floor(m_frame(t0))
    if f0 < 0 or f0 + dk > n_m:
        raise ValueError(f"the Motive take ({n_m} frames) does not cover the Pupil span (+ margin) from frame {f0}")
    seconds_ns = round(seconds * NS)
    n_tiles = max(1, math.ceil(seconds_ns / period_ns))
    tail = n_m - math.ceil(m_frame(t_end))
    f_end = min(math.ceil(m_frame(t0 + seconds_ns)) + tail, (n_tiles - 1) * dk + n_m)
    frames = np.arange(f_end, dtype=np.int64)
    k = np.clip((frames - f0) // dk, 0, n_tiles - 1)
    orig_of = frames - k * dk

    dst_root.mkdir(parents=True)
    records: dict[str, int] = {}
    world_frames: dict[str, int] = {}
    complete: dict[str, list[bool]] = {}
    video_bytes = 0
    for s in pupils:
        p = s["participant"]
        src, dst = src_root / s["path"], dst_root / s["path"]
        dst.mkdir(parents=True)
        c = p_clock[p]
        shift_s = period_ns / c.rate / NS
        shifts = [j * shift_s for j in range(n_tiles)]
        # The cut: t0 + seconds (true) in this Pupil clock; relative, so float seconds are exact enough.
        cut_s = first[p] + (t0 + seconds_ns - c.to_sync(_s_to_ns(first[p]))) / c.rate / NS
        for name in PLDATA_TILED:
            n, kept = _write_tiled_pldata(src, dst, name, shifts, cut_s)
            records[f"{p}/{name}"] = n
            if name == "annotation":
                per_tile = len(np.load(src / "annotation_timestamps.npy"))
                complete[p] = [kk == per_tile for kk in kept]
        for name in COPIED:
            shutil.copyfile(src / name, dst / name)
        wt = np.load(src / "world_timestamps.npy").astype(np.float64)
        tiles_t = [wt + sh for sh in shifts]
        counts = [int((t < cut_s).sum()) for t in tiles_t]  # a prefix: world times increase
        np.save(dst / "world_timestamps.npy", np.concatenate([t[:n] for t, n in zip(tiles_t, counts, strict=True)]))
        world_frames[p] = sum(counts)
        video_bytes += _write_tiled_mp4(Mp4Source(src / "world.mp4"), dst / "world.mp4", counts)
        info = json.loads((src / "info.player.json").read_text())
        info["duration_s"] = float(seconds)
        with open(dst / "info.player.json", "w", encoding="utf-8") as fh:
            json.dump(info, fh, indent=4, sort_keys=True)
    (dst_root / motive_src["path"]).parent.mkdir(parents=True, exist_ok=True)
    _write_tiled_motive(motive_csv, dst_root / motive_src["path"], orig_of, rate_hz)

    trials = []
    for j in range(n_tiles):
        for tr in session.get("trials", []):
            if complete.get(tr["participant"], [False] * n_tiles)[j]:
                trials.append({**tr, "index": 100 * j + int(tr["index"])})
    new_session = {**session, "trials": trials}
    new_study = {**study, "sessions": [new_session]}
    new_study["study"] = {k2: v for k2, v in study["study"].items() if k2 != "truth"}
    new_study["study"]["id"] = f"{study['study']['id']}-tiled-{seconds:g}s"
    if "scene" in study["study"]:
        # The setup is the same in every tile: the scene file goes along.
        scene = dst_root / study["study"]["scene"]
        scene.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src_root / study["study"]["scene"], scene)
    (dst_root / "study.toml").write_text(tomli_w.dumps(new_study))
    total = sum(f.stat().st_size for f in dst_root.rglob("*") if f.is_file())
    return TiledStudy(
        dst_root,
        sid,
        float(seconds),
        n_tiles,
        period_ns / NS,
        int(f_end),
        world_frames,
        records,
        len(trials),
        total,
        video_bytes,
    )


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit("usage: python benchmarks/_tiled_session.py SRC_STUDY_DIR DST_DIR SECONDS")
    print(tile_study(Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3])))

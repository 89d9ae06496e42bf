"""World-video frames for the annotation tool: the frame table, the gaze and fixations per
frame, and the images (read by position through the video MCAP's chunk index, with a
byte-bounded cache and a read-ahead thread).

Frames are addressed by **position** (0-based row of the participant's ``video_frame``
stream), never by ``frame_index``: indices can have gaps (dropped frames), positions cannot.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import numpy.typing as npt

from gazelog.errors import CorruptFileError, InvalidDataError, NotFoundError
from gazelog.formats.cdr import CdrReader
from gazelog.formats.kinds import StreamKind
from gazelog.formats.manifest import SessionInfo
from gazelog.formats.mcap_io import image_topic
from gazelog.formats.reader import DatasetReader
from gazelog.formats.session_files import OVERLAY_MIN_CONFIDENCE
from gazelog.timebase import NS_PER_S, frame_samples

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

#: JPEG quality of re-encoded (scaled or converted) frames.
JPEG_QUALITY = 90
#: Bytes of encoded images the frame cache keeps (all videos together).
CACHE_BYTES = 256 * 1024 * 1024
#: Read-ahead after a request: this much video time of stored images ...
READ_AHEAD_S = 1.0
#: ... and this many frames scaled to the last requested width.
READ_AHEAD_SCALED = 12


@dataclass(frozen=True)
class FrameTable:
    """One participant's world-video frames (the ``video_frame`` stream ``<p>/world``)."""

    session: str
    participant: str
    stream: str
    topic: str
    clock: str
    device: str
    t_ns: IntArray
    t_device_ns: IntArray
    frame_index: IntArray
    width: int
    height: int
    rate_hz: float
    #: The stream's video MCAP, ``None`` when the dataset has no images for it.
    video: Path | None

    @property
    def n(self) -> int:
        return len(self.t_ns)

    def positions(self, frame_index: npt.ArrayLike) -> tuple[IntArray, npt.NDArray[np.bool_]]:
        """Positions of the frames with these indices, and which indices exist in the stream."""
        fi = np.asarray(frame_index, dtype=np.int64)
        pos = np.clip(np.searchsorted(self.frame_index, fi), 0, max(self.n - 1, 0)).astype(np.int64)
        ok = (self.n > 0) & (self.frame_index[pos] == fi) if self.n else np.zeros(len(fi), dtype=bool)
        return pos, np.asarray(ok, dtype=bool)


def world_stream(info: SessionInfo, participant: str) -> str | None:
    """The participant's world-video stream: ``<p>/world``, else their first ``video_frame`` stream."""
    frames = [s for s in info.streams if s.kind == StreamKind.VIDEO_FRAME.value and s.participant == participant]
    sid = f"{participant}/world"
    chosen = next((s for s in frames if s.id == sid), frames[0] if frames else None)
    return None if chosen is None else chosen.id


def read_frame_table(ds: DatasetReader, info: SessionInfo, participant: str) -> FrameTable:
    sid = world_stream(info, participant)
    if sid is None:
        raise NotFoundError(
            f"world video of participant {participant!r} in session {info.id!r}", sid or "", available=[]
        )
    st = info.stream(sid)
    table = ds.table(
        StreamKind.VIDEO_FRAME,
        sessions=[info.id],
        streams=[sid],
        columns=["t", "t_device_ns", "frame_index", "width_px", "height_px"],
        output="arrow",
    )
    t = table.column("t").cast("int64").to_numpy().astype(np.int64)
    width = table.column("width_px").to_numpy()
    height = table.column("height_px").to_numpy()
    # The nominal rate if the manifest has one, else the frames' own (a 1-frame video: 30 Hz).
    measured = float(NS_PER_S / np.median(np.diff(t))) if len(t) > 1 else (st.measured_rate_hz or 30.0)
    rate = float(st.rate_hz or measured)
    return FrameTable(
        session=info.id,
        participant=participant,
        stream=sid,
        topic=st.topic,
        clock=st.clock,
        device=st.device,
        t_ns=t,
        t_device_ns=table.column("t_device_ns").to_numpy().astype(np.int64),
        frame_index=table.column("frame_index").to_numpy().astype(np.int64),
        width=int(width[0]) if len(width) else 0,
        height=int(height[0]) if len(height) else 0,
        rate_hz=rate,
        video=None if st.video is None else ds.root / st.video,
    )


@dataclass(frozen=True)
class FrameGaze:
    """Per frame: the normalised gaze (origin bottom left) the video overlay draws, NaN where
    it draws none (SPEC §7.8), and the confidence of the nearest sample within a frame period."""

    x: FloatArray
    y: FloatArray
    confidence: FloatArray


def frame_gaze(ds: DatasetReader, info: SessionInfo, frames: FrameTable) -> FrameGaze:
    """The overlay rule of SPEC §7.8 on ``<p>/gaze``: the nearest sample within one frame period,
    with finite coordinates and a confidence of at least 0.6."""
    nan = np.full(frames.n, np.nan)
    gid = f"{frames.participant}/gaze"
    if frames.n == 0 or not any(s.id == gid and s.kind == StreamKind.GAZE.value for s in info.streams):
        return FrameGaze(nan, nan.copy(), nan.copy())
    table = ds.table(
        StreamKind.GAZE, sessions=[info.id], streams=[gid], columns=["t", "norm_x", "norm_y", "confidence"]
    )
    gt = table["t"].astype("int64").to_numpy().astype(np.int64)
    near = frame_samples(frames.t_ns, gt)
    j = np.maximum(near, 0)
    if len(gt) == 0:
        return FrameGaze(nan, nan.copy(), nan.copy())
    nx = table["norm_x"].to_numpy(np.float64)[j]
    ny = table["norm_y"].to_numpy(np.float64)[j]
    conf = table["confidence"].to_numpy(np.float64)[j]
    ok = (near >= 0) & np.isfinite(nx) & np.isfinite(ny) & (conf >= OVERLAY_MIN_CONFIDENCE)
    return FrameGaze(np.where(ok, nx, np.nan), np.where(ok, ny, np.nan), np.where(near >= 0, conf, np.nan))


def fixation_ranges(ds: DatasetReader, info: SessionInfo, frames: FrameTable) -> list[tuple[int, int]]:
    """The fixations of ``<p>/gaze_events`` as half-open position ranges: the frames whose time
    falls in ``[t, t + duration_ns)``; fixations that hold no frame are left out."""
    eid = f"{frames.participant}/gaze_events"
    if frames.n == 0 or not any(s.id == eid for s in info.streams):
        return []
    table = ds.table(
        StreamKind.EVENT,
        sessions=[info.id],
        streams=[eid],
        columns=["t", "duration_ns", "category"],
        filters=[("category", "==", "fixation")],
    )
    start = table["t"].astype("int64").to_numpy().astype(np.int64)
    stop = start + table["duration_ns"].to_numpy(np.int64)
    a = np.searchsorted(frames.t_ns, start, side="left")
    b = np.searchsorted(frames.t_ns, stop, side="left")
    order = np.argsort(a, kind="stable")
    out: list[tuple[int, int]] = []
    for i in order:
        lo, hi = int(a[i]), int(b[i])
        if out:
            # A detector's fixations never overlap in time, so neither do their frames; clip anyway.
            lo = max(lo, out[-1][1])
        if hi > lo:
            out.append((lo, hi))
    return out


# -- images ---------------------------------------------------------------------------------
CacheKey = tuple[str, int, int]


class FrameCache:
    """An LRU of encoded images bounded in bytes, shared by every video (thread safe)."""

    def __init__(self, max_bytes: int = CACHE_BYTES) -> None:
        self.max_bytes = max_bytes
        self._items: OrderedDict[CacheKey, tuple[str, bytes]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: CacheKey) -> tuple[str, bytes] | None:
        with self._lock:
            item = self._items.get(key)
            if item is not None:
                self._items.move_to_end(key)
            return item

    def __contains__(self, key: CacheKey) -> bool:
        with self._lock:
            return key in self._items

    def put(self, key: CacheKey, fmt: str, data: bytes) -> None:
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self._bytes -= len(old[1])
            self._items[key] = (fmt, data)
            self._bytes += len(data)
            while self._bytes > self.max_bytes and self._items:
                _, (_, gone) = self._items.popitem(last=False)
                self._bytes -= len(gone)

    @property
    def size_bytes(self) -> int:
        with self._lock:
            return self._bytes


def encode_jpeg(data: bytes, size: tuple[int, int], target_width: int | None) -> bytes:
    """``data`` (any image OpenCV decodes; stored ``size`` = width, height) as a JPEG, scaled
    down to ``target_width`` if smaller, keeping the stored aspect ratio.

    A frame scaled to half its width or less is decoded at a reduced size first (libjpeg's DCT
    scaling): several times faster than a full decode; INTER_AREA does the rest."""
    import cv2

    width, height = size
    buf = np.frombuffer(data, dtype=np.uint8)
    flag = cv2.IMREAD_COLOR
    if target_width is not None and width > 0:
        for factor, reduced in (
            (8, cv2.IMREAD_REDUCED_COLOR_8),
            (4, cv2.IMREAD_REDUCED_COLOR_4),
            (2, cv2.IMREAD_REDUCED_COLOR_2),
        ):
            if target_width * factor <= width:
                flag = reduced
                break
    img = cv2.imdecode(buf, flag)
    if img is None:
        raise InvalidDataError("video frame image", found="bytes OpenCV cannot decode", expected="an encoded image")
    if target_width is not None and target_width < width:
        h = max(1, round(height * target_width / width))
        if (img.shape[1], img.shape[0]) != (target_width, h):
            img = cv2.resize(img, (target_width, h), interpolation=cv2.INTER_AREA)
    ok, out = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:  # pragma: no cover - OpenCV encodes any decoded image
        raise InvalidDataError("video frame image", found="an image OpenCV cannot encode", expected="a JPEG")
    return bytes(out.tobytes())


class VideoSource:
    """The images of one video MCAP, by position.

    A request reads the whole MCAP chunk that holds the frame (the chunk index gives each
    chunk's time range; reading one frame costs the same as reading its chunk) and caches
    every image in it. A daemon thread then reads ahead ``READ_AHEAD_S`` of video (and scales
    ``READ_AHEAD_SCALED`` frames when a width was asked), so that playback is served from
    the cache. The mcap reader seeks a shared file object, so one lock serialises its use.
    """

    def __init__(self, frames: FrameTable, cache: FrameCache) -> None:
        if frames.video is None:
            raise NotFoundError("video file of stream", frames.stream, available=[])
        from mcap.reader import make_reader

        self.frames = frames
        self._cache = cache
        self._lock = threading.Lock()
        self._path = frames.video
        self._topic = image_topic(frames.topic)
        if not self._path.is_file():
            from gazelog.errors import MissingFileError

            raise MissingFileError("missing: the manifest lists this MCAP file", path=self._path)
        self._stat = _file_stat(self._path)
        #: Cache keys name the file's identity: a replaced file never serves a stale image.
        self.key = f"{frames.session}/{frames.stream}@{self._stat[0]}:{self._stat[2]}"
        self._file: BinaryIO = open(self._path, "rb")  # noqa: SIM115 - closed by close()
        try:
            self._reader: Any = make_reader(self._file)
            summary = self._reader.get_summary()
        except Exception as exc:
            self._file.close()
            raise CorruptFileError(self._path, detail=f"cannot read the MCAP summary ({exc})") from None
        # Without a summary (a file cut short and not recovered) every read scans the file: slow, still right.
        channels = summary.channels.values() if summary is not None else ()
        cid = next((c.id for c in channels if c.topic == self._topic), None)
        spans = sorted(
            (ci.message_start_time, ci.message_end_time)
            for ci in (summary.chunk_indexes if summary is not None else ())
            if cid is not None and cid in ci.message_index_offsets
        )
        t = frames.t_ns
        #: Position range [lo, hi) of the frames each chunk holds, by the chunk's time range.
        self._chunk_lo = np.array([np.searchsorted(t, a, side="left") for a, _ in spans], dtype=np.int64)
        self._chunk_hi = np.array([np.searchsorted(t, b, side="right") for _, b in spans], dtype=np.int64)
        self._spans = spans
        self._ahead = max(1, round(frames.rate_hz * READ_AHEAD_S))
        self._want: tuple[int, int] | None = None
        self._wake = threading.Condition()
        self._closed = False
        self._thread: threading.Thread | None = None

    def serves(self, frames: FrameTable) -> bool:
        """Whether this source reads the video of ``frames`` (same file, same frame times)."""
        if frames.video != self._path or self._stat != _file_stat(self._path):
            return False
        return frames is self.frames or np.array_equal(frames.t_ns, self.frames.t_ns)

    # -- reading ---------------------------------------------------------------------------
    def _read(self, start_ns: int, stop_ns: int) -> None:
        """Cache every image logged in ``[start_ns, stop_ns)`` (under the reader lock)."""
        t = self.frames.t_ns
        with self._lock:
            try:
                for _, _, msg in self._reader.iter_messages(
                    topics=[self._topic], starting_at=start_ns, ending_before=stop_ns
                ):
                    pos = int(np.searchsorted(t, msg.log_time))
                    if pos >= len(t) or t[pos] != msg.log_time:
                        continue
                    r = CdrReader(msg.data)
                    r.header()
                    fmt = r.string()
                    n = r.u32()
                    self._cache.put((self.key, pos, 0), fmt, bytes(r.data[r.pos : r.pos + n]))
            except Exception as exc:
                raise CorruptFileError(self._path, detail=f"{type(exc).__name__}: {exc}") from None

    def _chunk_of(self, pos: int) -> int:
        c = int(np.searchsorted(self._chunk_lo, pos, side="right")) - 1
        return c if 0 <= c < len(self._spans) and self._chunk_hi[c] > pos else -1

    def _load(self, pos: int) -> None:
        c = self._chunk_of(pos)
        if c >= 0:
            a, b = self._spans[c]
            self._read(a, b + 1)
        else:
            # Not in any image chunk (a file written without a chunk index): ask for the frame's time.
            t = int(self.frames.t_ns[pos])
            self._read(t, t + 1)

    def stored(self, pos: int) -> tuple[str, bytes]:
        """The image at ``pos`` as stored: ``(format, bytes)``."""
        if not 0 <= pos < self.frames.n:
            raise NotFoundError(
                f"frame position of {self.frames.stream!r}", str(pos), available=[f"0-{self.frames.n - 1}"]
            )
        key = (self.key, pos, 0)
        item = self._cache.get(key)
        if item is None:
            self._load(pos)
            item = self._cache.get(key)
        if item is None:
            raise CorruptFileError(self._path, detail=f"no image at position {pos} (time {self.frames.t_ns[pos]})")
        return item

    def jpeg(self, pos: int, width: int | None = None) -> bytes:
        """The frame at ``pos`` as JPEG bytes, scaled down to ``width`` pixels if given and smaller."""
        if width is not None and width >= self.frames.width:
            width = None
        if width is None:
            fmt, data = self.stored(pos)
            if fmt.lower() in ("jpeg", "jpg"):
                return data
            key = (self.key, pos, -1)
        else:
            key = (self.key, pos, width)
        hit = self._cache.get(key)
        if hit is not None:
            return hit[1]
        fmt, data = self.stored(pos)
        out = encode_jpeg(data, (self.frames.width, self.frames.height), width)
        self._cache.put(key, "jpeg", out)
        return out

    # -- read-ahead ------------------------------------------------------------------------
    def read_ahead(self, pos: int, width: int | None) -> None:
        """Ask the read-ahead thread to fill the cache after ``pos`` (the latest ask wins)."""
        with self._wake:
            if self._closed:
                return
            self._want = (pos + 1, width or 0)
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=f"read-ahead {self.frames.stream}", daemon=True)
                self._thread.start()
            self._wake.notify()

    def _next(self) -> tuple[int, int] | None:
        with self._wake:
            while self._want is None and not self._closed:
                self._wake.wait()
            want, self._want = self._want, None
            return None if self._closed else want

    def _superseded(self) -> bool:
        with self._wake:
            return self._want is not None or self._closed

    def _run(self) -> None:
        while (want := self._next()) is not None:
            start, width = want
            stop = min(self.frames.n, start + self._ahead)
            try:
                p = start
                while p < stop and not self._superseded():
                    if (self.key, p, 0) not in self._cache:
                        self._load(p)
                    c = self._chunk_of(p)
                    p = int(self._chunk_hi[c]) if c >= 0 else p + 1
                if width:
                    for q in range(start, min(self.frames.n, start + READ_AHEAD_SCALED)):
                        if self._superseded():
                            break
                        self.jpeg(q, width)
            except Exception:
                continue

    def close(self) -> None:
        with self._wake:
            self._closed = True
            self._wake.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self._lock:
            self._file.close()


def _file_stat(path: Path) -> tuple[int, int, int]:
    try:
        st = path.stat()
    except OSError:
        return (0, 0, 0)
    return (st.st_ino, st.st_size, st.st_mtime_ns)


class FrameImages:
    """The open :class:`VideoSource` of every world video asked for, sharing one cache."""

    def __init__(self, cache: FrameCache | None = None) -> None:
        self.cache = cache or FrameCache()
        self._sources: dict[tuple[str, str], VideoSource] = {}
        self._lock = threading.Lock()

    def source(self, frames: FrameTable) -> VideoSource:
        key = (frames.session, frames.stream)
        with self._lock:
            src = self._sources.get(key)
            if src is None or not src.serves(frames):
                # The dataset changed the video (a rewritten session): open the new file. The old
                # source stays open for requests still using it; the cache keys stay valid only
                # when the frames are the same, so the old entries are left to age out.
                src = self._sources[key] = VideoSource(frames, self.cache)
            return src

    def close(self) -> None:
        with self._lock:
            for src in self._sources.values():
                src.close()
            self._sources.clear()

"""Reading world-camera videos fast: JPEG packets passed through, grayscale frames decoded small.

Pupil Capture records the world camera as MJPEG in an MP4 container: every packet is a
complete JPEG image. With ``cv2.CAP_PROP_FORMAT = -1`` OpenCV's FFmpeg backend hands out the
demuxed packets undecoded (about 10 µs a packet), so

* :func:`jpeg_frames` passes MJPEG packets through byte for byte (no decode, no re-encode loss);
* :func:`gray_frames` decodes only the frames asked for, straight to a reduced grayscale image
  (libjpeg's DCT scaling: ``IMREAD_REDUCED_GRAYSCALE_2`` costs about 0.6 ms at 640x480), and
  skips the other packets without touching them.

Other codecs (H.264 from Neon or a transcoded file) are decoded frame by frame; skipped
frames are still decoded (``grab``), as inter-frame codecs need them.

A reduced image's pixel ``i`` covers full-resolution pixels ``r*i .. r*i + r-1``, so with pixel
centres at integer coordinates ``x_reduced = (x + 0.5) / r - 0.5`` (the same for
``cv2.resize`` with ``INTER_AREA``); :mod:`gazelog.sync.camera_motion` scales the camera
matrix accordingly.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from gazelog.errors import MissingFileError, SourceFormatError, UsageError

__all__ = ["MJPEG_FOURCCS", "gray_frames", "jpeg_frames", "video_codec"]

#: FourCCs whose packets are self-contained JPEG images (compared upper-case).
MJPEG_FOURCCS = frozenset({"MJPG", "MJPA", "MJPB", "JPEG", "AVRN", "DMB1", "AVDJ"})
_JPEG_SOI = b"\xff\xd8"
_REDUCED_FLAGS = {
    1: cv2.IMREAD_GRAYSCALE,
    2: cv2.IMREAD_REDUCED_GRAYSCALE_2,
    4: cv2.IMREAD_REDUCED_GRAYSCALE_4,
    8: cv2.IMREAD_REDUCED_GRAYSCALE_8,
}


@contextmanager
def _open(path: Path, *, raw: bool = False) -> Iterator[Any]:
    path = Path(path)
    if not path.is_file():
        raise MissingFileError("video file not found", path=path)
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    try:
        if not cap.isOpened():
            raise SourceFormatError(
                path, location="file", found="a file FFmpeg cannot open", expected="a readable video (MP4, AVI, MKV)"
            )
        if raw and not cap.set(cv2.CAP_PROP_FORMAT, -1):
            raise SourceFormatError(path, location="file", found="no raw packet access", expected="an FFmpeg stream")
        yield cap
    finally:
        cap.release()


def _fourcc(cap: Any) -> str:
    code = int(cap.get(cv2.CAP_PROP_FOURCC)) & 0xFFFFFFFF
    return code.to_bytes(4, "little").decode("latin-1").rstrip("\x00 ")


def video_codec(path: Path) -> str:
    """The video stream's FourCC as FFmpeg reports it, e.g. ``"MJPG"`` or ``"avc1"``."""
    with _open(path) as cap:
        return _fourcc(cap)


def _is_mjpeg(path: Path) -> bool:
    """Whether every packet is a JPEG image: by FourCC, else by the first packet's JPEG start marker.

    MJPEG in MP4 may be tagged ``mp4v`` (the MPEG-4 object type says JPEG); no MPEG-4, H.264 or
    HEVC packet starts with ``FF D8``.
    """
    with _open(path) as cap:
        if _fourcc(cap).upper() in MJPEG_FOURCCS:
            return True
    with _open(path, raw=True) as cap:
        ok, buf = cap.read()
    return bool(ok) and bytes(buf.reshape(-1)[:2].tobytes()) == _JPEG_SOI


def _packet(path: Path, buf: npt.NDArray[np.uint8], i: int) -> npt.NDArray[np.uint8]:
    pkt = buf.reshape(-1)
    if len(pkt) < 4 or pkt[0] != 0xFF or pkt[1] != 0xD8:
        raise SourceFormatError(
            path, location=f"frame {i}", found=f"a packet of {len(pkt)} bytes without a JPEG header", expected="JPEG"
        )
    return pkt


def jpeg_frames(path: Path, *, quality: int = 90) -> Iterator[bytes]:
    """Every frame as JPEG bytes, in file order.

    MJPEG packets are yielded untouched; frames of other codecs are decoded and encoded with
    ``cv2.imencode`` at ``quality``. Raises :class:`MissingFileError` for a missing file and
    :class:`SourceFormatError` for an unreadable video or a packet that is not a JPEG image.
    """
    path = Path(path)
    if _is_mjpeg(path):
        with _open(path, raw=True) as cap:
            i = 0
            while True:
                ok, buf = cap.read()
                if not ok:
                    return
                yield _packet(path, buf, i).tobytes()
                i += 1
    with _open(path) as cap:
        i = 0
        params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
        while True:
            ok, img = cap.read()
            if not ok:
                return
            enc_ok, enc = cv2.imencode(".jpg", img, params)
            if not enc_ok:
                raise SourceFormatError(path, location=f"frame {i}", found="a frame JPEG cannot encode", expected="BGR")
            yield enc.tobytes()
            i += 1


def _check_indices(indices: Sequence[int]) -> list[int]:
    idx = [int(i) for i in indices]
    if any(b <= a for a, b in itertools.pairwise(idx)) or (idx and idx[0] < 0):
        raise UsageError(f"frame indices must be non-negative and strictly increasing, got {idx[:6]}...")
    return idx


def gray_frames(path: Path, indices: Sequence[int], *, reduce: int = 2) -> Iterator[tuple[int, npt.NDArray[np.uint8]]]:
    """``(index, image)`` for the frames at ``indices`` (strictly increasing), grayscale, 1/``reduce`` size.

    ``reduce`` is 1, 2, 4 or 8. A frame that does not decode, or an index past the end of the
    video, raises :class:`SourceFormatError` naming the frame.
    """
    path = Path(path)
    if reduce not in _REDUCED_FLAGS:
        raise UsageError(f"reduce must be one of {sorted(_REDUCED_FLAGS)}, got {reduce}")
    idx = _check_indices(indices)
    if not idx:
        return
    if _is_mjpeg(path):
        yield from _gray_mjpeg(path, idx, reduce)
    else:
        yield from _gray_decoded(path, idx, reduce)


def _past_end(path: Path, i: int, n: int) -> SourceFormatError:
    return SourceFormatError(
        path, location=f"frame {i}", found=f"the end of the video after {n} frames", expected="a frame"
    )


#: Skip ahead by seeking rather than reading packets when the next wanted frame is this far on.
SEEK_FRAMES = 60


def _gray_mjpeg(path: Path, idx: list[int], reduce: int) -> Iterator[tuple[int, npt.NDArray[np.uint8]]]:
    flag = _REDUCED_FLAGS[reduce]
    with _open(path, raw=True) as cap:
        pos = 0
        for want in idx:
            if want - pos > SEEK_FRAMES and cap.set(cv2.CAP_PROP_POS_FRAMES, want):
                # Every MJPEG frame is a key frame, so a seek lands exactly; trust it only if it says so.
                landed = int(cap.get(cv2.CAP_PROP_POS_FRAMES))
                if landed == want:
                    pos = want
                else:
                    cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                    pos = 0
            while pos < want:
                if not cap.grab():
                    raise _past_end(path, want, pos)
                pos += 1
            ok, buf = cap.read()
            if not ok:
                raise _past_end(path, want, pos)
            pos += 1
            img = cv2.imdecode(_packet(path, buf, want), flag)
            if img is None:
                raise SourceFormatError(
                    path, location=f"frame {want}", found=f"{buf.size} bytes that do not decode", expected="a JPEG"
                )
            gray: npt.NDArray[np.uint8] = np.asarray(img, dtype=np.uint8)
            yield want, gray


def _gray_decoded(path: Path, idx: list[int], reduce: int) -> Iterator[tuple[int, npt.NDArray[np.uint8]]]:
    with _open(path) as cap:
        pos = 0
        for want in idx:
            while pos < want:
                if not cap.grab():
                    raise _past_end(path, want, pos)
                pos += 1
            ok, img = cap.read()
            if not ok or img is None:
                raise _past_end(path, want, pos)
            pos += 1
            gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
            if reduce > 1:
                h, w = gray.shape
                gray = cv2.resize(gray, (-(-w // reduce), -(-h // reduce)), interpolation=cv2.INTER_AREA)
            yield want, np.ascontiguousarray(gray, dtype=np.uint8)

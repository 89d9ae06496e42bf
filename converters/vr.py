"""VR headset per-frame logs → :class:`SourceRecording`.

Three layouts, told apart by the header: the HTC Vive Pro Eye log of SRanipal data written from
Unity (``;``-separated, ``time(100ns)``; optionally with the combined-gaze, ``tracker_*`` and
trial columns of gazelog's haptic simulator), and the Pico Neo 3 Pro Eye Unity log
(tab-separated, ``Timeline``). See ``reference/source-formats.md`` §4.

Frames. Unity is left-handed (X right, Y up, Z forward, metres); its Euler angles are degrees
applied about Z, then X, then Y about the fixed axes (``Quaternion.Euler``: ``R = Ry Rx Rz``).
Poses go to the canonical world with :data:`gazelog.frames.UNITY_LEFT_HANDED`, so a body's
axes become canonical body axes (X forward, Y left, Z up). SRanipal's eye data is in the
headset's frame, right-handed with X to the user's *left* (Unity's headset frame with X
negated, as the SRanipal Unity SDK does). Pico's ``Combine Eye Gaze Point/Vector`` are taken in
Unity's headset frame (the Pico SDK sample maps them through the head pose matrix). Gaze rays
are rotated into the world by the logged head pose. ``pupil0`` is the right eye and ``pupil1``
the left (Pupil's eye0/eye1 convention); their ``confidence`` is the eye's openness.

Clocks. A Vive log's ``time(100ns)`` is the PC's ``DateTime.Now.Ticks``: local wall-clock time.
The device time of clock ``<participant>/vive`` is that reading converted to UTC ns with the
study's time zone (as the simulator's truth models it); anchors at the first and last rows say
it is Unix time to within 1 s, the PC clock not being known to be synchronised. SRanipal's own
``time_stamp(ms)`` and ``frame`` only feed checks in the metadata. A Pico log's ``Timeline`` is
clock ``<participant>/unity``, seconds since the log started, with no anchor.

Here: the entry point and the layout detection. The layouts and their readers are in
:mod:`gazelog.converters.vr_vive` and :mod:`gazelog.converters.vr_pico`; what they share (the
table of typed cells, the stream builders) in :mod:`gazelog.converters.vr_table`.
"""

from __future__ import annotations

import re
from pathlib import Path
from zoneinfo import ZoneInfo

from gazelog.converters.source import Problems, SourceRecording
from gazelog.converters.vr_pico import PICO, read_pico
from gazelog.converters.vr_table import DELIMITERS, Table, split_rows, unity_euler_to_quat
from gazelog.converters.vr_vive import (
    DOTNET_UNIX_EPOCH_TICKS,
    VIVE,
    local_to_utc_ns,
    read_vive,
    unwrap_int32_ms,
)
from gazelog.errors import MissingFileError, SourceFormatError, UnsupportedFormatError, UsageError
from gazelog.timebase import time_zone as zone_of

SUPPORTED = (
    "HTC Vive Pro Eye SRanipal logs (';'-separated, 'time(100ns)' ... 'helmet_rot_z', optionally with "
    "gazelog's combined-gaze/tracker/trial columns) and Pico Neo 3 Pro Eye Unity logs (tab-separated, 'Timeline', "
    "'Head Position. x' ...)"
)
#: Participant ids as the study file allows them; stream ids use them lower-cased (converters/session.py).
_PARTICIPANT = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


# --- layout detection --------------------------------------------------------------------


def _read_table(path: Path) -> Table:
    try:
        raw = path.read_bytes()
    except (FileNotFoundError, IsADirectoryError):
        raise MissingFileError(f"no VR log file at {path}", path=path) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("cp1252", errors="replace")  # Windows Unity logs of object names
    lines = [ln.removesuffix("\r") for ln in text.split("\n")]
    head = lines[0]
    for layout in (VIVE, PICO):
        for delim, delim_name in DELIMITERS.items():
            names = [c.strip() for c in head.split(delim)]
            if not set(layout.keys) <= set(names):
                continue
            if delim != layout.delimiter:
                raise SourceFormatError(
                    path,
                    location="line 1",
                    found=f"a {delim_name}-separated header",
                    expected=f"{DELIMITERS[layout.delimiter]}-separated columns ({layout.title})",
                )
            missing = [c for c in layout.required if c not in names]
            if missing:
                raise SourceFormatError(
                    path, location="line 1", found=f"no column(s) {missing}", expected=f"the columns of {layout.title}"
                )
            return split_rows(layout, names, lines)
    shown = head[:80] if head.strip() else "an empty first line"
    raise UnsupportedFormatError(path, found=f"a text file whose header is {shown!r}", supported=SUPPORTED)


# --- entry point -------------------------------------------------------------------------


def _zone(name: str | None) -> ZoneInfo | None:
    return None if name is None else zone_of(name)


def read_vr_log(
    path: str | Path, *, participant: str, time_zone: str | None = None, lenient: bool = False
) -> SourceRecording:
    """Read a headset log (layout from its header) into the participant's streams in device time.

    ``time_zone`` (IANA) is the zone of the PC's wall clock in Vive logs. Bad rows raise
    :class:`SourceFormatError`, or with ``lenient`` are skipped and counted.
    """
    path = Path(path)
    if not _PARTICIPANT.match(participant):
        raise UsageError(f"participant {participant!r} must match {_PARTICIPANT.pattern} (it prefixes stream ids)")
    zone = _zone(time_zone)
    problems = Problems(path, lenient=lenient)
    table = _read_table(path)
    if table.layout is VIVE:
        clock, streams, anchors, meta, warnings = read_vive(path, table, participant, zone, problems)
    else:
        clock, streams, anchors, meta, warnings = read_pico(path, table, participant, problems)
    return SourceRecording(
        path=path,
        kind="vr",
        clocks=(clock,),
        streams=tuple(streams),
        anchors=anchors,
        files=((path, "vr_log"),),
        metadata=meta,
        skipped=problems.skipped,
        problems=tuple(problems.listed),
        warnings=tuple(warnings),
    )


__all__ = [
    "DOTNET_UNIX_EPOCH_TICKS",
    "PICO",
    "SUPPORTED",
    "VIVE",
    "local_to_utc_ns",
    "read_vr_log",
    "unity_euler_to_quat",
    "unwrap_int32_ms",
]

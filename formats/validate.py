"""``gazelog validate``: check a dataset against the spec, file by file, and report every problem."""

from __future__ import annotations

import hashlib
import json
import struct
import zlib
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from gazelog.errors import GazelogError
from gazelog.formats.codecs import StreamCodec
from gazelog.formats.commit import STAGING, pending_journals, shared_lock
from gazelog.formats.content import content_digest
from gazelog.formats.inputs import RATE_TOLERANCE
from gazelog.formats.kinds import STREAM_COLUMN, kind_spec
from gazelog.formats.manifest import MANIFEST_NAME, Manifest, SessionInfo, StreamInfo, load_manifest
from gazelog.formats.mcap_io import image_topic
from gazelog.formats.parquet_io import table_columns

#: Clock fits whose ``confidence`` is below this get a warning.
SYNC_CONFIDENCE_WARNING = 0.5


@dataclass(frozen=True)
class Problem:
    severity: str  # "error" or "warning"
    file: str
    where: str
    message: str


@dataclass
class ValidationReport:
    dataset: str
    problems: list[Problem] = field(default_factory=list)
    checked: dict[str, int] = field(default_factory=lambda: defaultdict(int))

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "error"]

    @property
    def warnings(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "warning"]

    @property
    def ok(self) -> bool:
        return not self.errors

    def error(self, file: str, where: str, message: str) -> None:
        self.problems.append(Problem("error", file, where, message))

    def warn(self, file: str, where: str, message: str) -> None:
        self.problems.append(Problem("warning", file, where, message))

    def to_json(self) -> dict[str, Any]:
        return {
            "dataset": self.dataset,
            "valid": self.ok,
            "errors": len(self.errors),
            "warnings": len(self.warnings),
            "checked": dict(self.checked),
            "problems": [asdict(p) for p in self.problems],
        }


def validate_dataset(path: str | Path) -> ValidationReport:
    """Run every check; never raises for a problem in the dataset, reports it instead."""
    root = Path(path)
    report = ValidationReport(str(root))
    if not root.is_dir():
        report.error(str(root), "dataset", "not a folder")
        return report
    # Under a shared lock: a commit in progress finishes first and none starts meanwhile.
    with shared_lock(root):
        try:
            manifest = load_manifest(root)
        except GazelogError as exc:
            report.error(MANIFEST_NAME, "manifest", str(exc))
            return report
        report.checked["manifest"] = 1
        for session in manifest.sessions:
            _check_session(root, manifest, session, report)
        _check_strays(root, manifest, report)
    return report


def _check_session(root: Path, manifest: Manifest, s: SessionInfo, report: ValidationReport) -> None:
    intact = set()
    data_crcs: dict[str, int] = {}
    for f in s.files:
        p = root / f["path"]
        if not p.is_file():
            report.error(f["path"], f"session {s.id}", "missing: listed in the manifest but not on disk")
            continue
        size = p.stat().st_size
        # One pass over each file: its sha256 and, for MCAP files, the data-section CRC.
        data_length = _mcap_data_length(p) if f["role"] in ("mcap", "video_mcap") else None
        digest, data_crc = _read_digests(p, data_length)
        if data_crc is not None:
            data_crcs[f["path"]] = data_crc
        report.checked["files"] += 1
        if size != f["size_bytes"] or digest != f["sha256"]:
            report.error(
                f["path"],
                f"session {s.id}",
                f"checksum mismatch: manifest sha256 {f['sha256'][:16]}… ({f['size_bytes']} B), "
                f"file {digest[:16]}… ({size} B)",
            )
        intact.add(f["path"])
    for c in s.clocks:
        conf = c.quality.get("confidence")
        if conf is not None and conf < SYNC_CONFIDENCE_WARNING:
            report.warn(
                MANIFEST_NAME,
                f"session {s.id} clock {c.clock_id}",
                f"low synchronisation confidence {conf:.2f} (below {SYNC_CONFIDENCE_WARNING})",
            )
    for st in s.streams:
        _check_stream_rules(s, st, report)
    if s.mcap in intact:
        _check_mcap_crcs(root, s.mcap, data_crcs.get(s.mcap), report)
        _check_mcap(root, s, report)
    for f in s.files:
        if f["role"] == "table" and f["path"] in intact:
            _check_table(root, s, f, report)
        if f["role"] == "video_mcap" and f["path"] in intact:
            _check_mcap_crcs(root, f["path"], data_crcs.get(f["path"]), report)
            _check_video(root, s, f, report)


def _check_stream_rules(s: SessionInfo, st: StreamInfo, report: ValidationReport) -> None:
    where = f"session {s.id} stream {st.id}"
    if st.topic != "/" + st.id:
        report.error(MANIFEST_NAME, where, f"topic {st.topic!r}, expected {'/' + st.id!r}")
    if st.rate_hz and st.measured_rate_hz and abs(st.measured_rate_hz - st.rate_hz) > RATE_TOLERANCE * st.rate_hz:
        report.error(
            MANIFEST_NAME,
            where,
            f"measured rate {st.measured_rate_hz:.3f} Hz is more than {RATE_TOLERANCE:.0%} "
            f"off the nominal {st.rate_hz:g} Hz",
        )


def _expected(st: StreamInfo) -> str:
    return f"{st.sample_count} samples in [{st.start_ns}, {st.stop_ns})"


def _compare(report: ValidationReport, file: str, st: StreamInfo, t: Any, digest: str, *, what: str) -> None:
    where = f"stream {st.id}"
    n = len(t)
    if n != st.sample_count:
        report.error(file, where, f"{what} has {n} samples, manifest says {st.sample_count}")
        return
    if n and (int(t[0]) != st.start_ns or int(t[-1]) + 1 != st.stop_ns):
        report.error(file, where, f"{what} spans [{int(t[0])}, {int(t[-1]) + 1}), expected {_expected(st)}")
    if n > 1:
        step = np.diff(np.asarray(t, dtype=np.int64))
        strict = kind_spec(st.kind).sampled
        bad = np.flatnonzero(step <= 0 if strict else step < 0)
        if bad.size:
            report.error(
                file, where, f"{what} times not {'strictly increasing' if strict else 'sorted'} at sample {bad[0] + 1}"
            )
    if digest != st.content_sha256:
        report.error(
            file, where, f"{what} content digest {digest[:16]}… differs from the manifest's {st.content_sha256[:16]}…"
        )


def _check_mcap(root: Path, s: SessionInfo, report: ValidationReport) -> None:
    """Read the session MCAP one stream at a time (memory bounded by the largest stream), CRCs checked."""
    from mcap.reader import make_reader

    path = root / s.mcap
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            if reader.get_summary() is None:
                report.error(s.mcap, "summary", "the MCAP file has no summary section")
                return
            header = reader.get_header()
            if header.profile != "ros2":
                report.error(s.mcap, "header", f"profile {header.profile!r}, expected 'ros2'")
            for st in s.streams:
                _check_mcap_stream(reader, s, st, report)
    except Exception as exc:
        report.error(s.mcap, "mcap", f"corrupt or truncated MCAP ({type(exc).__name__}: {exc})")
        return
    report.checked["mcap_files"] += 1


def _check_mcap_stream(reader: Any, s: SessionInfo, st: StreamInfo, report: ValidationReport) -> None:
    codec = StreamCodec(kind_spec(st.kind), st.frame_id, st.joints)
    where = f"channel {st.topic}"
    payloads: list[bytes] = []
    times: list[int] = []
    first = True
    late_publish = False
    # File order, then a stable sort by log time: the same order as log_time_order=True (ties
    # keep file order) without the reader's ordering heap, which dominated the cost. All of one
    # stream is held anyway, so reading its chunks eagerly costs no extra memory.
    for schema, channel, msg in reader.iter_messages(topics=[st.topic], log_time_order=False):
        if first:
            first = False
            if channel.message_encoding != "cdr" or (schema is not None and schema.encoding != "ros2msg"):
                report.error(s.mcap, where, "expected cdr messages with ros2msg schemas")
            if schema is None or schema.name != codec.spec.msg_type:
                found = None if schema is None else schema.name
                report.error(s.mcap, where, f"schema {found!r}, expected {codec.spec.msg_type!r}")
        if msg.publish_time != msg.log_time and not late_publish:
            late_publish = True
            report.error(s.mcap, where, "publish time differs from log time")
        payloads.append(msg.data)
        times.append(msg.log_time)
    order = np.argsort(np.array(times, dtype=np.int64), kind="stable")
    payloads = [payloads[i] for i in order]
    times = [times[i] for i in order]
    try:
        cols = codec.decode_columns(payloads)
    except (ValueError, IndexError) as exc:
        report.error(s.mcap, f"stream {st.id}", f"messages do not decode as {codec.spec.msg_type}: {exc}")
        return
    if not np.array_equal(np.array(times, dtype=np.int64), cols["t_ns"]):
        report.error(s.mcap, f"stream {st.id}", "header stamps differ from log times")
    bad = codec.frame_mismatch(payloads)
    if bad >= 0:
        report.error(
            s.mcap,
            f"stream {st.id}",
            f"message {bad}: header frame id (or constant fields) differ from the stream's frame {st.frame_id!r}",
        )
    _compare(report, s.mcap, st, cols["t_ns"], content_digest(codec.spec, cols["t_ns"], cols), what="MCAP")
    report.checked["mcap_streams"] += 1


def _check_table(root: Path, s: SessionInfo, f: dict[str, Any], report: ValidationReport) -> None:
    path = root / f["path"]
    spec = kind_spec(f["kind"])
    try:
        table = pq.read_table(path, page_checksum_verification=True)
    except (pa.ArrowInvalid, OSError) as exc:
        report.error(f["path"], "parquet", f"corrupt or truncated Parquet file ({exc})")
        return
    mismatch = _schema_mismatch(table.schema, spec.arrow_schema())
    if mismatch:
        report.error(f["path"], "schema", f"{mismatch} (the {spec.kind.value!r} table schema of the spec)")
        return
    meta = table.schema.metadata or {}
    session_key = meta.get(b"gazelog.session", s.id.encode()).decode()
    if session_key != s.id:
        report.error(f["path"], "schema metadata", f"gazelog.session {session_key!r}, expected {s.id!r}")
    for key in (b"gazelog.format_version", b"gazelog.kind", b"gazelog.session", b"gazelog.units", b"gazelog.streams"):
        if key not in meta:
            report.error(f["path"], "schema metadata", f"missing key {key.decode()!r}")
    if meta.get(b"gazelog.kind", spec.kind.value.encode()) != spec.kind.value.encode():
        report.error(
            f["path"],
            "schema metadata",
            f"gazelog.kind {meta[b'gazelog.kind'].decode()!r}, expected {spec.kind.value!r}",
        )
    units = json.loads(meta.get(b"gazelog.units", b"{}"))
    for col in spec.columns:
        if col.unit and units.get(col.name) != col.unit:
            report.error(f["path"], f"column {col.name}", f"unit {units.get(col.name)!r}, expected {col.unit!r}")
    streams = [st for st in s.streams if st.kind == spec.kind.value]
    present = set(table.column(STREAM_COLUMN).cast(pa.string()).unique().to_pylist())
    for extra in sorted(present - {st.id for st in streams}):
        report.error(f["path"], f"stream {extra}", "rows for a stream the manifest does not list")
    for st in streams:
        sub = table.filter(pc.equal(table.column(STREAM_COLUMN).cast(pa.string()), st.id))
        cols = table_columns(sub, spec)
        _compare(report, f["path"], st, cols["t_ns"], content_digest(spec, cols["t_ns"], cols), what="Parquet")
        report.checked["table_streams"] += 1


def _check_video(root: Path, s: SessionInfo, f: dict[str, Any], report: ValidationReport) -> None:
    from mcap.reader import make_reader

    frames = [st for st in s.streams if st.video == f["path"]]
    if len(frames) != 1:
        names = [st.id for st in frames]
        report.error(f["path"], "video", f"expected exactly one stream referring to this file, found {names}")
        return
    st = frames[0]
    if st.kind != "video_frame":
        report.error(f["path"], f"stream {st.id}", f"kind {st.kind!r} refers to a video file, expected 'video_frame'")
        return
    try:
        with open(root / f["path"], "rb") as fh:
            reader = make_reader(fh, validate_crcs=True)
            t = [m.log_time for _, _, m in reader.iter_messages(topics=[image_topic(st.topic)])]
    except Exception as exc:
        report.error(f["path"], "mcap", f"corrupt or truncated video MCAP ({type(exc).__name__}: {exc})")
        return
    if len(t) != st.sample_count or (t and (t[0] != st.start_ns or t[-1] + 1 != st.stop_ns)):
        report.error(f["path"], f"stream {st.id}", f"{len(t)} images, expected one per frame: {_expected(st)}")
    report.checked["video_files"] += 1


def _check_strays(root: Path, manifest: Manifest, report: ValidationReport) -> None:
    for journal in pending_journals(root):
        report.error(
            journal.relative_to(root).as_posix(),
            "dataset",
            f"a crash interrupted a commit; run 'gazelog recover {root}' to finish or undo it",
        )
    staging = root / STAGING
    if staging.is_dir() and not pending_journals(root) and any(staging.iterdir()):
        report.warn(STAGING, "dataset", "staging folders left by an interrupted write (a writer removes them)")
    listed = {f["path"] for s in manifest.sessions for f in s.files}
    for top in ("sessions", "tables"):
        base = root / top
        if not base.is_dir():
            continue
        for p in sorted(base.rglob("*")):
            rel = p.relative_to(root).as_posix()
            if p.is_file() and rel not in listed:
                report.warn(rel, "dataset", "file not listed in the manifest (left over from an interrupted write?)")


def _plain(t: pa.DataType) -> pa.DataType:
    """A dictionary-encoded column is its value type, as a non-Arrow writer would store it."""
    return t.value_type if pa.types.is_dictionary(t) else t


def _schema_mismatch(actual: pa.Schema, expected: pa.Schema) -> str:
    """What differs between a file's schema and the spec's, ignoring dictionary encoding ("" if nothing)."""
    if actual.names != expected.names:
        return f"columns {actual.names}, expected {expected.names}"
    for a, e in zip(actual, expected, strict=True):
        if not _plain(a.type).equals(_plain(e.type)) and not (
            pa.types.is_large_string(_plain(a.type)) and pa.types.is_string(_plain(e.type))
        ):
            return f"column {a.name!r} has type {a.type}, expected {e.type}"
    return ""


def _read_digests(path: Path, crc_bytes: int | None) -> tuple[str, int | None]:
    """The file's sha256 and the CRC-32 of its first ``crc_bytes`` bytes, in one read."""
    h = hashlib.sha256()
    crc, pos = 0, 0
    with open(path, "rb") as f:
        while block := f.read(1 << 20):
            h.update(block)
            if crc_bytes is not None and pos < crc_bytes:
                crc = zlib.crc32(block[: crc_bytes - pos], crc)
            pos += len(block)
    return h.hexdigest(), crc if crc_bytes is not None else None


_FOOTER_LEN = 29  # opcode 1 + length 8 + summary start 8 + summary-offset start 8 + CRC 4
_MIN_MCAP = 8 + 37 + 8  # magic, an empty header, footer, magic


def _mcap_footer(path: Path) -> tuple[int, int] | tuple[str, str]:
    """``(summary_start, summary_crc)`` from the footer, or ``(where, what is wrong)``."""
    size = path.stat().st_size
    if size < _MIN_MCAP:
        return "mcap", f"{size} bytes is too short for an MCAP file"
    with open(path, "rb") as f:
        f.seek(size - 8 - _FOOTER_LEN)
        opcode, length, summary_start, _, summary_crc = struct.unpack("<BQQQI", f.read(_FOOTER_LEN))
    if opcode != 0x02 or length != 20 or summary_start > size:
        return "footer", "no MCAP footer before the end magic (truncated file?)"
    if summary_start < 8 + 13:
        return "summary", "the MCAP file has no summary section (its footer says so)"
    return int(summary_start), int(summary_crc)


def _mcap_data_length(path: Path) -> int | None:
    """Bytes before the DataEnd record (which sits just before the summary), if the footer says."""
    footer = _mcap_footer(path)
    return footer[0] - 13 if isinstance(footer[0], int) else None


def _check_mcap_crcs(root: Path, rel: str, data_crc_found: int | None, report: ValidationReport) -> None:
    """The data-section and summary CRCs (chunk CRCs are checked as the chunks are read);
    ``data_crc_found`` is the CRC of the data section computed while hashing the file."""
    path = root / rel
    summary_start, summary_crc = _mcap_footer(path)
    if isinstance(summary_start, str):
        report.error(rel, summary_start, str(summary_crc))
        return
    size = path.stat().st_size
    with open(path, "rb") as f:
        if summary_crc:
            f.seek(summary_start)
            summary = f.read(size - 8 - 4 - summary_start)
            if zlib.crc32(summary) != summary_crc:
                report.error(rel, "summary", "summary CRC does not match the footer's")
        # The data section ends with a DataEnd record (13 bytes) just before the summary.
        f.seek(summary_start - 13)
        data_end = f.read(13)
        op, n, data_crc = struct.unpack("<BQI", data_end)
        if op != 0x0F or n != 4:
            report.error(rel, "data end", "no DataEnd record before the summary")
            return
        if data_crc and data_crc_found != data_crc:
            report.error(rel, "data section", "data-section CRC does not match the DataEnd record's")

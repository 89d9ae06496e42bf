"""The dataset manifest ``gazelog.json``: typed views, loading with checks, atomic saving."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from gazelog.clock import ClockModel
from gazelog.errors import ManifestError, NotADatasetError, UnsupportedVersionError

FORMAT_NAME = "gazelog"
FORMAT_VERSION = "1.1"
FORMAT_MAJOR = 1
FORMAT_MINOR = 1
MANIFEST_NAME = "gazelog.json"


@dataclass(frozen=True)
class StreamInfo:
    """One stream of a session, as the manifest describes it."""

    id: str
    kind: str
    topic: str
    device: str
    frame_id: str
    clock: str
    units: dict[str, str]
    sample_count: int
    start_ns: int
    stop_ns: int
    content_sha256: str
    participant: str | None = None
    rate_hz: float | None = None
    measured_rate_hz: float | None = None
    child_frame_id: str | None = None
    video: str | None = None
    joints: tuple[str, ...] = ()
    derived_from: tuple[str, ...] = ()
    metadata: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "id": self.id,
            "kind": self.kind,
            "topic": self.topic,
            "device": self.device,
            "participant": self.participant,
            "rate_hz": self.rate_hz,
            "measured_rate_hz": self.measured_rate_hz,
            "units": dict(self.units),
            "frame_id": self.frame_id,
            "child_frame_id": self.child_frame_id,
            "clock": self.clock,
            "sample_count": self.sample_count,
            "start_ns": self.start_ns,
            "stop_ns": self.stop_ns,
            "content_sha256": self.content_sha256,
            "video": self.video,
            "metadata": dict(self.metadata),
        }
        if self.joints:
            out["joints"] = list(self.joints)
        if self.derived_from:
            out["derived_from"] = list(self.derived_from)
        return out

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> StreamInfo:
        return cls(
            id=d["id"],
            kind=d["kind"],
            topic=d["topic"],
            device=d["device"],
            frame_id=d["frame_id"],
            clock=d["clock"],
            units=dict(d["units"]),
            sample_count=d["sample_count"],
            start_ns=d["start_ns"],
            stop_ns=d["stop_ns"],
            content_sha256=d["content_sha256"],
            participant=d.get("participant"),
            rate_hz=d.get("rate_hz"),
            measured_rate_hz=d.get("measured_rate_hz"),
            child_frame_id=d.get("child_frame_id"),
            video=d.get("video"),
            joints=tuple(d.get("joints", ())),
            derived_from=tuple(d.get("derived_from", ())),
            metadata=dict(d.get("metadata", {})),
        )


@dataclass(frozen=True)
class SessionInfo:
    """One session (one recording of one or more participants), as the manifest describes it."""

    id: str
    participants: tuple[str, ...]
    start_ns: int
    stop_ns: int
    mcap: str
    streams: tuple[StreamInfo, ...]
    clocks: tuple[ClockModel, ...]
    provenance: dict[str, Any]
    files: tuple[dict[str, Any], ...]
    metadata: dict[str, Any] = field(default_factory=dict)

    def stream(self, stream_id: str) -> StreamInfo:
        from gazelog.errors import NotFoundError

        for s in self.streams:
            if s.id == stream_id:
                return s
        raise NotFoundError(f"stream in session {self.id!r}", stream_id, available=[s.id for s in self.streams])

    def clock(self, clock_id: str) -> ClockModel:
        for c in self.clocks:
            if c.clock_id == clock_id:
                return c
        from gazelog.errors import NotFoundError

        raise NotFoundError(f"clock in session {self.id!r}", clock_id, available=[c.clock_id for c in self.clocks])

    @property
    def duration_ns(self) -> int:
        return self.stop_ns - self.start_ns

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "participants": list(self.participants),
            "start_ns": self.start_ns,
            "stop_ns": self.stop_ns,
            "mcap": self.mcap,
            "metadata": dict(self.metadata),
            "streams": [s.to_json() for s in self.streams],
            "clocks": [c.to_json() for c in self.clocks],
            "provenance": self.provenance,
            "files": [dict(f) for f in self.files],
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SessionInfo:
        return cls(
            id=d["id"],
            participants=tuple(d["participants"]),
            start_ns=d["start_ns"],
            stop_ns=d["stop_ns"],
            mcap=d["mcap"],
            streams=tuple(StreamInfo.from_json(s) for s in d["streams"]),
            clocks=tuple(ClockModel.from_json(c) for c in d["clocks"]),
            provenance=d["provenance"],
            files=tuple(d["files"]),
            metadata=dict(d.get("metadata", {})),
        )


@dataclass(frozen=True)
class Manifest:
    study: dict[str, Any]
    participants: tuple[dict[str, Any], ...]
    sessions: tuple[SessionInfo, ...]
    format_version: str = FORMAT_VERSION
    created_by: str = ""

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT_NAME,
            "format_version": self.format_version,
            "created_by": self.created_by,
            "study": self.study,
            "participants": list(self.participants),
            "sessions": [s.to_json() for s in sorted(self.sessions, key=lambda s: s.id)],
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Manifest:
        return cls(
            study=d["study"],
            participants=tuple(d["participants"]),
            sessions=tuple(SessionInfo.from_json(s) for s in d["sessions"]),
            format_version=d["format_version"],
            created_by=d["created_by"],
        )


@cache
def manifest_schema() -> dict[str, Any]:
    """The JSON Schema of the manifest (``formats/manifest.schema.json``)."""
    text = (resources.files("gazelog.formats") / "manifest.schema.json").read_text(encoding="utf-8")
    schema: dict[str, Any] = json.loads(text)
    return schema


def _open_schema(node: Any) -> Any:
    """The schema with every ``additionalProperties: false`` lifted (for newer minor versions)."""
    if isinstance(node, dict):
        return {k: _open_schema(v) for k, v in node.items() if not (k == "additionalProperties" and v is False)}
    if isinstance(node, list):
        return [_open_schema(v) for v in node]
    return node


@cache
def _validator(strict: bool) -> Any:
    from jsonschema import Draft202012Validator

    return Draft202012Validator(manifest_schema() if strict else _open_schema(manifest_schema()))


def schema_problems(data: Any, *, allow_unknown_fields: bool = False) -> list[tuple[str, Any, str]]:
    """Every schema violation as (JSON pointer, value found, what was expected).

    A manifest of a newer minor version may carry optional fields this version does not
    know: with ``allow_unknown_fields`` they are ignored instead of reported.
    """
    validator = _validator(not allow_unknown_fields)
    out = []
    for err in sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path)):
        pointer = "/" + "/".join(str(p) for p in err.absolute_path)
        found = err.instance if not isinstance(err.instance, dict | list) else type(err.instance).__name__
        out.append((pointer, found, err.message))
    return out


#: Digests of manifests found valid in this process (a commit checks the manifest it writes,
#: then every reader opened after it loads that same manifest again; a schema pass over a
#: study's manifest takes about a second).
_VALID: OrderedDict[tuple[bytes, bool], None] = OrderedDict()
_VALID_MAX = 64


def manifest_problems(data: dict[str, Any], *, allow_unknown_fields: bool = False) -> list[tuple[str, Any, str]]:
    """:func:`schema_problems`, then :func:`consistency_problems`; remembered for valid manifests."""
    key = (hashlib.sha256(json.dumps(data, sort_keys=True).encode()).digest(), allow_unknown_fields)
    if key in _VALID:
        _VALID.move_to_end(key)
        return []
    problems = schema_problems(data, allow_unknown_fields=allow_unknown_fields) or consistency_problems(data)
    if not problems:
        _VALID[key] = None
        while len(_VALID) > _VALID_MAX:
            _VALID.popitem(last=False)
    return problems


def consistency_problems(data: dict[str, Any]) -> list[tuple[str, Any, str]]:
    """Rules a JSON Schema cannot state: unique ids, references that resolve, ordered ranges."""
    out: list[tuple[str, Any, str]] = []
    known = {p["id"] for p in data["participants"]}
    seen_sessions: set[str] = set()
    for i, s in enumerate(data["sessions"]):
        at = f"/sessions/{i}"
        if s["id"] in seen_sessions:
            out.append((f"{at}/id", s["id"], "a session id used once"))
        seen_sessions.add(s["id"])
        if s["start_ns"] > s["stop_ns"]:
            out.append((f"{at}/stop_ns", s["stop_ns"], f">= start_ns {s['start_ns']}"))
        for p in s["participants"]:
            if p not in known:
                out.append((f"{at}/participants", p, f"one of the study's participants {sorted(known)}"))
        clocks = {c["id"] for c in s["clocks"]}
        if len(clocks) != len(s["clocks"]):
            out.append((f"{at}/clocks", [c["id"] for c in s["clocks"]], "clock ids used once per session"))
        for k, c in enumerate(s["clocks"]):
            segs = c["segments"]
            for m, seg in enumerate(segs):
                if seg["sync_start_ns"] >= seg["sync_stop_ns"]:
                    out.append((f"{at}/clocks/{k}/segments/{m}", seg["sync_stop_ns"], "sync_stop_ns > sync_start_ns"))
                if m and seg["sync_start_ns"] < segs[m - 1]["sync_stop_ns"]:
                    out.append(
                        (
                            f"{at}/clocks/{k}/segments/{m}",
                            seg["sync_start_ns"],
                            "segments sorted by time and not overlapping",
                        )
                    )
        listed = {f["path"]: f for f in s["files"]}
        if listed.get(s["mcap"], {}).get("role") != "mcap":
            out.append((f"{at}/mcap", s["mcap"], "a file listed in the session's files with role 'mcap'"))
        table_kinds = {f.get("kind") for f in s["files"] if f["role"] == "table"}
        stream_ids = {st["id"] for st in s["streams"]}
        ids: set[str] = set()
        topics: set[str] = set()
        for j, st in enumerate(s["streams"]):
            sat = f"{at}/streams/{j}"
            if st["id"] in ids:
                out.append((f"{sat}/id", st["id"], "a stream id used once per session"))
            if st["topic"] in topics:
                out.append((f"{sat}/topic", st["topic"], "a topic used once per session"))
            ids.add(st["id"])
            topics.add(st["topic"])
            if st["clock"] not in clocks:
                out.append((f"{sat}/clock", st["clock"], f"one of the session's clocks {sorted(clocks)}"))
            if st.get("participant") is not None and st["participant"] not in s["participants"]:
                out.append((f"{sat}/participant", st["participant"], "a participant of the session"))
            if st["sample_count"] and not st["start_ns"] < st["stop_ns"]:
                out.append((f"{sat}/stop_ns", st["stop_ns"], f"> start_ns {st['start_ns']}"))
            if st["kind"] not in table_kinds:
                out.append((f"{sat}/kind", st["kind"], "a table file of that kind in the session's files"))
            if st.get("video") is not None and listed.get(st["video"], {}).get("role") != "video_mcap":
                out.append((f"{sat}/video", st["video"], "a file listed with role 'video_mcap'"))
            if st["kind"] == "joint_state" and not st.get("joints"):
                out.append((f"{sat}/joints", st.get("joints"), "the joint names of a joint_state stream"))
            for ref in st.get("derived_from", []):
                if ref not in stream_ids:
                    out.append((f"{sat}/derived_from", ref, "a stream of the same session"))
    return out


def _reject_constant(name: str) -> Any:
    raise ValueError(name)


def load_manifest(root: Path) -> Manifest:
    """Read and check ``root/gazelog.json``; raise the matching error for each way it can be wrong."""
    path = root / MANIFEST_NAME
    if not root.is_dir():
        raise NotADatasetError("not a folder", path=root)
    if not path.is_file():
        raise NotADatasetError(f"not a gazelog dataset: no {MANIFEST_NAME} in the folder", path=root)
    try:
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise NotADatasetError(f"{MANIFEST_NAME} is not valid JSON ({exc})", path=path) from None
    except ValueError as exc:
        raise ManifestError(path, pointer="/", found=str(exc), expected="finite numbers (JSON has no NaN)") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise NotADatasetError(f'expected "format": "{FORMAT_NAME}", found {found!r}', path=path)
    version = str(data.get("format_version", ""))
    major = version.split(".", 1)[0]
    if not major.isdigit():
        raise ManifestError(path, pointer="/format_version", found=version, expected="a MAJOR.MINOR version")
    if int(major) > FORMAT_MAJOR:
        raise UnsupportedVersionError(path, found=version, supported=str(FORMAT_MAJOR))
    minor = version.split(".", 1)[1] if "." in version else "0"
    newer_minor = int(major) == FORMAT_MAJOR and minor.isdigit() and int(minor) > FORMAT_MINOR
    problems = manifest_problems(data, allow_unknown_fields=newer_minor)
    if problems:
        pointer, found, expected = problems[0]
        raise ManifestError(path, pointer=pointer, found=found, expected=expected)
    return Manifest.from_json(data)


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON next to ``path`` and rename it into place, so readers never see half a file."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    # mkstemp creates the file 0600; a manifest must be as readable as the data files it lists.
    os.fchmod(fd, 0o666 & ~umask)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=2, sort_keys=False, allow_nan=False)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_manifest(root: Path, manifest: Manifest) -> None:
    write_json_atomic(root / MANIFEST_NAME, manifest.to_json())

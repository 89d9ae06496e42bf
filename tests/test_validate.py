"""``validate_dataset``: every corruption is reported against the right file; nothing raises."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import (
    FixtureDataset,
    manifest_stream,
    read_manifest,
    refresh_file_entry,
    write_manifest,
)
from mcap.reader import make_reader
from mcap.writer import Writer

from gazelog.formats.validate import ValidationReport, validate_dataset

SESSION_MCAP = "sessions/h01/session.mcap"
GAZE_TABLE = "tables/gaze/session=h01/part-0.parquet"
VIDEO = "sessions/s01/video/p1/world.mcap"


def errors_by_file(report: ValidationReport) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for p in report.errors:
        out.setdefault(p.file, []).append(p.message)
    return out


def test_fixture_dataset_is_valid(fixture_dataset: FixtureDataset) -> None:
    report = validate_dataset(fixture_dataset.root)
    assert report.ok
    assert report.problems == []
    data = read_manifest(fixture_dataset.root)
    n_files = sum(len(s["files"]) for s in data["sessions"])
    n_streams = sum(len(s["streams"]) for s in data["sessions"])
    assert dict(report.checked) == {"manifest": 1, "files": n_files, "mcap_files": 2, "mcap_streams": n_streams,
                                    "table_streams": n_streams, "video_files": 2}


def _first_chunk_middle(path: Path) -> int:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunk = min(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    return chunk.chunk_start_offset + chunk.chunk_length // 2


def test_flipped_byte_in_session_mcap(dataset_copy: Path) -> None:
    path = dataset_copy / SESSION_MCAP
    data = bytearray(path.read_bytes())
    data[_first_chunk_middle(path)] ^= 0x01
    path.write_bytes(bytes(data))
    report = validate_dataset(dataset_copy)
    assert not report.ok
    errors = errors_by_file(report)
    assert list(errors) == [SESSION_MCAP]
    assert any(m.startswith("checksum mismatch") for m in errors[SESSION_MCAP])
    # With the manifest's checksum made to match, the file's own CRCs (or decoding) catch it.
    refresh_file_entry(dataset_copy, SESSION_MCAP)
    report = validate_dataset(dataset_copy)
    errors = errors_by_file(report)
    assert list(errors) == [SESSION_MCAP]
    messages = errors[SESSION_MCAP]
    assert any("data-section CRC does not match" in m for m in messages), messages
    (message,) = [m for m in messages if m.startswith("corrupt or truncated MCAP")]
    assert re.search(r"crc validation failed|decompress|zstd", message, re.IGNORECASE), message


def test_truncated_session_mcap(dataset_copy: Path) -> None:
    path = dataset_copy / SESSION_MCAP
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    report = validate_dataset(dataset_copy)
    errors = errors_by_file(report)
    assert list(errors) == [SESSION_MCAP]
    assert "checksum mismatch" in errors[SESSION_MCAP][0]
    assert f"({len(data) * 2 // 3} B)" in errors[SESSION_MCAP][0]
    refresh_file_entry(dataset_copy, SESSION_MCAP)
    errors = errors_by_file(validate_dataset(dataset_copy))
    assert list(errors) == [SESSION_MCAP]
    assert any(m.startswith("no MCAP footer") for m in errors[SESSION_MCAP]), errors
    assert any(m.startswith("corrupt or truncated MCAP") for m in errors[SESSION_MCAP]), errors


def _rewrite_table(root: Path, rel: str, change: Any) -> None:
    path = root / rel
    table = pq.read_table(path)
    new = change(table)
    assert new.schema.metadata == table.schema.metadata
    pq.write_table(new, path)
    refresh_file_entry(root, rel)


def test_parquet_with_a_row_removed(dataset_copy: Path) -> None:
    def drop_row(table: pa.Table) -> pa.Table:
        keep = np.ones(len(table), dtype=bool)
        keep[10] = False
        return table.filter(pa.array(keep))

    _rewrite_table(dataset_copy, GAZE_TABLE, drop_row)
    report = validate_dataset(dataset_copy)
    errors = errors_by_file(report)
    assert list(errors) == [GAZE_TABLE]  # the MCAP still agrees with the manifest
    assert errors[GAZE_TABLE] == ["Parquet has 199 samples, manifest says 200"]
    (problem,) = report.errors
    assert problem.where == "stream p1/gaze"


def test_parquet_with_a_changed_value(dataset_copy: Path) -> None:
    def change(table: pa.Table) -> pa.Table:
        x = table.column("norm_x").to_numpy().copy()
        x[3] += 1e-9
        i = table.schema.get_field_index("norm_x")
        return table.set_column(i, table.schema.field(i), pa.array(x))

    _rewrite_table(dataset_copy, GAZE_TABLE, change)
    errors = errors_by_file(validate_dataset(dataset_copy))
    assert list(errors) == [GAZE_TABLE]
    (message,) = errors[GAZE_TABLE]
    assert message.startswith("Parquet content digest")
    assert "differs from the manifest's" in message


def test_parquet_with_wrong_units(dataset_copy: Path) -> None:
    def change(table: pa.Table) -> pa.Table:
        meta = dict(table.schema.metadata)
        units = json.loads(meta[b"gazelog.units"])
        units["point_x_m"] = "mm"
        meta[b"gazelog.units"] = json.dumps(units).encode()
        return table.replace_schema_metadata(meta)

    path = dataset_copy / GAZE_TABLE
    table = pq.read_table(path)
    pq.write_table(change(table), path)
    refresh_file_entry(dataset_copy, GAZE_TABLE)
    errors = errors_by_file(validate_dataset(dataset_copy))
    assert errors == {GAZE_TABLE: ["unit 'mm', expected 'm'"]}


def test_tampered_sample_count(dataset_copy: Path) -> None:
    data = read_manifest(dataset_copy)
    manifest_stream(data, "h01", "p1/gaze")["sample_count"] = 201
    write_manifest(dataset_copy, data)
    report = validate_dataset(dataset_copy)
    errors = errors_by_file(report)
    assert errors == {SESSION_MCAP: ["MCAP has 200 samples, manifest says 201"],
                      GAZE_TABLE: ["Parquet has 200 samples, manifest says 201"]}


def test_tampered_video_sample_count(dataset_copy: Path) -> None:
    data = read_manifest(dataset_copy)
    st = manifest_stream(data, "s01", "p1/world")
    st["sample_count"] -= 1
    write_manifest(dataset_copy, data)
    errors = errors_by_file(validate_dataset(dataset_copy))
    assert VIDEO in errors
    assert errors[VIDEO][0].startswith(f"{st['sample_count'] + 1} images, expected one per frame")
    assert set(errors) == {VIDEO, "sessions/s01/session.mcap", "tables/video_frame/session=s01/part-0.parquet"}


def test_missing_video_file(dataset_copy: Path) -> None:
    (dataset_copy / VIDEO).unlink()
    report = validate_dataset(dataset_copy)
    assert errors_by_file(report) == {VIDEO: ["missing: listed in the manifest but not on disk"]}


def test_flipped_byte_in_video_mcap(dataset_copy: Path) -> None:
    path = dataset_copy / VIDEO
    data = bytearray(path.read_bytes())
    data[_first_chunk_middle(path)] ^= 0x10
    path.write_bytes(bytes(data))
    refresh_file_entry(dataset_copy, VIDEO)
    errors = errors_by_file(validate_dataset(dataset_copy))
    assert list(errors) == [VIDEO]
    assert any("data-section CRC does not match" in m for m in errors[VIDEO]), errors
    (message,) = [m for m in errors[VIDEO] if m.startswith("corrupt or truncated video MCAP")]
    assert "crc validation failed" in message.lower()


def test_stray_file_is_only_a_warning(dataset_copy: Path) -> None:
    stray = dataset_copy / "tables/pose/session=h01/part-1.parquet"
    stray.write_bytes(b"left over")
    (dataset_copy / "sessions/s01/notes.txt").write_text("x", encoding="utf-8")
    report = validate_dataset(dataset_copy)
    assert report.ok
    assert report.errors == []
    assert [(w.file, w.severity) for w in report.warnings] == [
        ("sessions/s01/notes.txt", "warning"), ("tables/pose/session=h01/part-1.parquet", "warning")]
    assert "not listed in the manifest" in report.warnings[0].message


@pytest.mark.parametrize(("rate", "ok"), [(64.0, False), (56.0, False), (62.5, True), (57.5, True)])
def test_rate_tolerance(dataset_copy: Path, rate: float, ok: bool) -> None:
    data = read_manifest(dataset_copy)
    st = manifest_stream(data, "h01", "p1/gaze")
    assert st["measured_rate_hz"] == pytest.approx(60.0, rel=1e-6)
    st["rate_hz"] = rate
    write_manifest(dataset_copy, data)
    report = validate_dataset(dataset_copy)
    assert report.ok is ok
    if not ok:
        (p,) = report.errors
        assert (p.file, p.where) == ("gazelog.json", "session h01 stream p1/gaze")
        assert "more than 5% off the nominal" in p.message


def test_low_sync_confidence_is_a_warning(dataset_copy: Path) -> None:
    data = read_manifest(dataset_copy)
    sess = next(s for s in data["sessions"] if s["id"] == "h01")
    clock = next(c for c in sess["clocks"] if c["id"] == "p1/pupil")
    clock["quality"] = {"confidence": 0.2}
    write_manifest(dataset_copy, data)
    report = validate_dataset(dataset_copy)
    assert report.ok
    (w,) = report.warnings
    assert (w.file, w.where) == ("gazelog.json", "session h01 clock p1/pupil")
    assert "0.20" in w.message


def test_undecodable_message_is_reported_not_raised(dataset_copy: Path) -> None:
    """A pose payload cut short (file CRCs intact) is a decoding error of that stream."""
    path = dataset_copy / SESSION_MCAP
    src = path.read_bytes()
    with open(path, "wb") as out:
        reader = make_reader(io.BytesIO(src))
        w = Writer(out)
        w.start(profile="ros2", library="test")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        cut = False
        for schema, ch, msg in reader.iter_messages(log_time_order=False):
            assert schema is not None
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if ch.id not in channels:
                channels[ch.id] = w.register_channel(ch.topic, ch.message_encoding, schemas[schema.id], ch.metadata)
            data = msg.data
            if ch.topic == "/p1/head" and not cut:
                data, cut = data[:-8], True
            w.add_message(channels[ch.id], msg.log_time, data, msg.publish_time, msg.sequence)
        w.finish()
    refresh_file_entry(dataset_copy, SESSION_MCAP)
    report = validate_dataset(dataset_copy)
    errors = errors_by_file(report)
    assert list(errors) == [SESSION_MCAP]
    (message,) = errors[SESSION_MCAP]
    assert message.startswith("messages do not decode as geometry_msgs/msg/PoseStamped")
    assert report.errors[0].where == "stream p1/head"


def test_not_a_dataset_is_reported(tmp_path: Path) -> None:
    report = validate_dataset(tmp_path)
    assert not report.ok
    (p,) = report.errors
    assert p.file == "gazelog.json"
    assert "no gazelog.json" in p.message
    assert dict(report.checked) == {}


def test_report_to_json(dataset_copy: Path) -> None:
    (dataset_copy / VIDEO).unlink()
    (dataset_copy / "tables/stray.txt").write_text("x", encoding="utf-8")
    report = validate_dataset(dataset_copy)
    data = json.loads(json.dumps(report.to_json()))
    assert set(data) == {"dataset", "valid", "errors", "warnings", "checked", "problems"}
    assert (data["dataset"], data["valid"], data["errors"], data["warnings"]) == (str(dataset_copy), False, 1, 1)
    assert data["checked"]["video_files"] == 1
    assert [set(p) for p in data["problems"]] == [{"severity", "file", "where", "message"}] * 2
    assert [p["severity"] for p in data["problems"]] == ["error", "warning"]

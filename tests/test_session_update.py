"""Updating a committed session: streams are added, replaced or removed and everything else is kept."""

from __future__ import annotations

import errno
import hashlib
import math
import os
import shutil
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
from conftest import (
    HAND_START_NS,
    PUPIL_CLOCK,
    STUDY,
    FixtureDataset,
    build_stream,
    read_manifest,
    snapshot,
)
from mcap.reader import make_reader

from gazelog.cues import CUE_VALUES, GazeCue
from gazelog.errors import InvalidDataError, NotFoundError, UsageError
from gazelog.formats import commit as commit_module
from gazelog.formats import session_update as session_update_module
from gazelog.formats.cdr import CdrWriter
from gazelog.formats.content import content_digest
from gazelog.formats.kinds import STREAM_COLUMN, ColumnType, StreamKind, kind_spec
from gazelog.formats.mcap_io import CameraIntrinsics
from gazelog.formats.reader import DatasetReader
from gazelog.formats.validate import validate_dataset
from gazelog.formats.writer import STAGING, DatasetWriter
from gazelog.timebase import NS_PER_S

SESSION = "a"
OTHER = "b"
N_FRAMES = 24
VIDEO = f"sessions/{SESSION}/video/p1/world.mcap"
ROSOUT_SCHEMA = "string data\n"
ATTACHMENT = ("notes/calibration.json", "application/json", b'{"rms_px": 0.37}')
RIG = {"room": "lab 3", "operator": "ada"}


def _string_cdr(text: str) -> bytes:
    w = CdrWriter()
    w.string(text)
    return w.getvalue()


def _frames_t() -> np.ndarray[Any, np.dtype[np.int64]]:
    return HAND_START_NS + np.arange(N_FRAMES, dtype=np.int64) * 33_333_333


def _write_template(root: Path) -> None:
    """Session ``a`` has every part an update must keep; ``b`` is a bystander."""
    with DatasetWriter(root, study=STUDY) as w:
        with w.session(SESSION, participants=["p1"], metadata={"repetition": 2}, options={"video": "copy"}) as sw:
            sw.add_clock(PUPIL_CLOCK)
            build_stream(StreamKind.POSE, 50, 1, stream_id="p1/head", participant="p1").add_to(sw)
            gaze = build_stream(
                StreamKind.GAZE,
                60,
                2,
                stream_id="p1/gaze",
                participant="p1",
                clock="p1/pupil",
                frame_id="p1/world_camera_optical",
                metadata={"model": "3d"},
            )
            gaze.t_device_ns = PUPIL_CLOCK.to_device(gaze.t_ns)
            gaze.add_to(sw)
            fix = build_stream(
                StreamKind.FIXATION,
                6,
                3,
                stream_id="p1/fixations",
                participant="p1",
                clock="p1/pupil",
                derived_from=["p1/gaze"],
            )
            fix.t_device_ns = PUPIL_CLOCK.to_device(fix.t_ns)
            fix.add_to(sw)
            build_stream(StreamKind.LABEL, 10, 4, stream_id="p1/labels", participant="p1").add_to(sw)
            build_stream(StreamKind.JOINT_STATE, 30, 5, stream_id="robot/joints", frame_id="base_link").add_to(sw)
            sw.add_stream(
                StreamKind.EVENT,
                "p1/notes",
                np.zeros(0, np.int64),
                {"duration_ns": np.zeros(0, np.int64), "category": [], "label": [], "payload_json": []},
                device="notebook",
                clock="reference",
            )
            t = _frames_t()
            intr = CameraIntrinsics(
                320, 240, ((256.0, 0.0, 160.0), (0.0, 256.0, 120.0), (0.0, 0.0, 1.0)), (-0.3, 0.1, 0.0, 0.0, 0.0)
            )
            sw.add_video(
                "p1/world",
                t,
                np.arange(N_FRAMES),
                width_px=320,
                height_px=240,
                images=(b"\xff\xd8fake jpeg %d\xff\xd9" % i for i in range(N_FRAMES)),
                intrinsics=intr,
                gaze_stream="p1/gaze",
                t_device_ns=PUPIL_CLOCK.to_device(t),
                device="world camera",
                clock="p1/pupil",
                participant="p1",
                rate_hz=30.0,
                frame_id="p1/world_camera_optical",
            )
            sw.add_static_transform("p1/head", "p1/world_camera_optical", (0.08, 0.0, 0.02), (-0.5, 0.5, -0.5, 0.5))
            sw.add_attachment(ATTACHMENT[0], ATTACHMENT[2], ATTACHMENT[1])
            sw.add_metadata("rig", RIG)
            # Two messages share a time: their stored order must survive the update.
            t_log = HAND_START_NS + np.array([5, 5, 1, 900_000_000], dtype=np.int64)
            sw.add_passthrough(
                "/rosout",
                "std_msgs/msg/String",
                ROSOUT_SCHEMA,
                t_log,
                [_string_cdr(s) for s in ("second", "third", "first", "last")],
            )
            sw.add_passthrough("/quiet", "std_msgs/msg/String", ROSOUT_SCHEMA, np.zeros(0, np.int64), [])
            sw.add_source(Path(__file__), role="test")
        with w.session(OTHER, participants=["p1"]) as sw:
            build_stream(StreamKind.POSE, 40, 9, stream_id="p1/head").add_to(sw)
            build_stream(StreamKind.LABEL, 8, 10, stream_id="p1/labels").add_to(sw)


@pytest.fixture(scope="module")
def template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("update") / "dataset"
    _write_template(root)
    return root


@pytest.fixture
def root(template: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "ds"
    shutil.copytree(template, dst)
    return dst


# -- what an update must keep --------------------------------------------------------------
def _canon(v: Any) -> Any:
    if isinstance(v, float) and math.isnan(v):
        return "NaN"
    if isinstance(v, list):
        return [_canon(x) for x in v]
    return v


def stream_rows(root: Path, session: str) -> dict[str, dict[str, list[Any]]]:
    """Every stream's table rows, as plain values (NaN made comparable)."""
    out: dict[str, dict[str, list[Any]]] = {}
    with DatasetReader(root) as ds:
        for st in ds.session(session).streams:
            table = ds.table(st.kind, sessions=[session], streams=[st.id], output="arrow").drop_columns(["session"])
            cols = {name: table.column(name) for name in table.column_names}
            cols["t"] = cols["t"].cast(pa.int64())
            cols[STREAM_COLUMN] = cols[STREAM_COLUMN].cast(pa.string())
            for c in kind_spec(st.kind).columns:
                if c.type is ColumnType.STRING:
                    cols[c.name] = cols[c.name].cast(pa.string())
            out[st.id] = {name: _canon(col.to_pylist()) for name, col in cols.items()}
    return out


def mcap_state(path: Path) -> dict[str, Any]:
    """Channels (schema name and text, metadata), raw messages by topic, attachments and metadata records."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        channels = {
            c.topic: (summary.schemas[c.schema_id].name, bytes(summary.schemas[c.schema_id].data), dict(c.metadata))
            for c in summary.channels.values()
        }
        messages: dict[str, list[tuple[int, int, int, bytes]]] = defaultdict(list)
        for _, channel, m in reader.iter_messages(log_time_order=False):
            messages[channel.topic].append((m.log_time, m.publish_time, m.sequence, bytes(m.data)))
        attachments = [(a.name, a.media_type, bytes(a.data), a.log_time) for a in reader.iter_attachments()]
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    return {"channels": channels, "messages": dict(messages), "attachments": attachments, "metadata": metadata}


def session_json(root: Path, session: str) -> dict[str, Any]:
    data = read_manifest(root)
    entry: dict[str, Any] = next(s for s in data["sessions"] if s["id"] == session)
    return entry


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def label_arrays(n: int, seed: int, *, revision: int, start_ns: int = HAND_START_NS) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    cues = [c.value for c in GazeCue]
    return {
        "t_ns": start_ns + np.sort(rng.integers(0, N_FRAMES * 33_333_333, n)).astype(np.int64),
        "columns": {
            "frame_index": np.sort(rng.integers(0, N_FRAMES, n)),
            "cue": [cues[int(i)] for i in rng.integers(0, len(cues), n)],
            "source": ["auto-labeller v2"] * n,
            "annotator": ["model"] * n,
            "revision": np.full(n, revision),
            "score": rng.uniform(0, 1, n),
            "angle_deg": np.where(np.arange(n) % 4 == 0, np.nan, rng.uniform(0, 20, n)),
        },
    }


def add_cues(update: Any, labels: dict[str, Any], stream_id: str = "p1/cues") -> None:
    update.add_stream(
        StreamKind.LABEL,
        stream_id,
        labels["t_ns"],
        labels["columns"],
        device="auto-labeller",
        clock="p1/pupil",
        participant="p1",
        frame_id="p1/world_camera_optical",
        derived_from=["p1/world", "p1/gaze"],
        metadata={"model": "cue-net"},
    )


def span(rows: dict[str, dict[str, list[Any]]]) -> tuple[int, int]:
    """A session's half-open span from its rows: first sample to the end of the last sample or interval."""
    starts = [min(r["t"]) for r in rows.values() if r["t"]]
    stops = [
        max(t + max(1, d) for t, d in zip(r["t"], r.get("duration_ns", [1] * len(r["t"])), strict=True))
        for r in rows.values()
        if r["t"]
    ]
    return min(starts), max(stops)


def assert_kept(before: dict[str, Any], after: dict[str, Any], *, changed: set[str], same_span: bool = True) -> None:
    """Every stream not in ``changed``, and every other part of the session, is as it was; the
    session's span is recomputed from its streams (the same, unless ``same_span`` is false)."""
    b_sess, a_sess = before["session"], after["session"]
    for key in ("participants", "mcap", "metadata", "clocks", "provenance"):
        assert a_sess[key] == b_sess[key], key
    assert (a_sess["start_ns"], a_sess["stop_ns"]) == span(after["rows"])
    if same_span:
        assert (a_sess["start_ns"], a_sess["stop_ns"]) == (b_sess["start_ns"], b_sess["stop_ns"])
    b_streams = {s["id"]: s for s in b_sess["streams"] if s["id"] not in changed}
    a_streams = {s["id"]: s for s in a_sess["streams"] if s["id"] in b_streams}
    assert a_streams == b_streams
    assert {k: v for k, v in after["rows"].items() if k in b_streams} == {
        k: v for k, v in before["rows"].items() if k in b_streams
    }
    video_entry = [f for f in b_sess["files"] if f["role"] == "video_mcap"]
    assert [f for f in a_sess["files"] if f["role"] == "video_mcap"] == video_entry
    b_mcap, a_mcap = before["mcap"], after["mcap"]
    topics = set(b_mcap["channels"]) - {"/" + s for s in changed}
    assert {t: a_mcap["channels"][t] for t in topics} == {t: b_mcap["channels"][t] for t in topics}
    kept_messages = {t: m for t, m in b_mcap["messages"].items() if t in topics}
    assert {t: a_mcap["messages"].get(t) for t in kept_messages} == kept_messages
    assert a_mcap["attachments"] == b_mcap["attachments"]
    assert a_mcap["metadata"] == b_mcap["metadata"]
    assert after["video"] == before["video"]


def state(root: Path, session: str = SESSION) -> dict[str, Any]:
    video = root / VIDEO
    return {
        "session": session_json(root, session),
        "rows": stream_rows(root, session),
        "mcap": mcap_state(root / f"sessions/{session}/session.mcap"),
        "video": (file_sha256(video), os.stat(video).st_ino, os.stat(video).st_size) if session == SESSION else None,
    }


def assert_untouched(root: Path, before: dict[str, str], manifest: bytes) -> None:
    assert snapshot(root) == before
    assert (root / "gazelog.json").read_bytes() == manifest
    assert not (root / STAGING).exists()
    assert os.stat(root / VIDEO).st_nlink == 1


# -- adding, replacing, removing -------------------------------------------------------------
def test_add_label_stream_keeps_the_rest_of_the_session(root: Path) -> None:
    before = state(root)
    other_files = {k: v for k, v in snapshot(root).items() if f"/{OTHER}/" in k or f"session={OTHER}" in k}
    other_entry = session_json(root, OTHER)
    labels = label_arrays(15, 0, revision=0)
    with DatasetWriter(root) as w, w.update_session(SESSION) as up:
        add_cues(up, labels)
        assert up.stream_ids == (
            "p1/cues",
            "p1/fixations",
            "p1/gaze",
            "p1/head",
            "p1/labels",
            "p1/notes",
            "p1/world",
            "robot/joints",
        )
    assert up.committed is not None
    report = validate_dataset(root)
    assert report.errors == []
    after = state(root)
    assert_kept(before, after, changed={"p1/cues"})
    # The video MCAP is the same file (a hard link moved in), not a rewritten copy.
    assert after["video"][1] == before["video"][1]
    assert os.stat(root / VIDEO).st_nlink == 1
    # The other session is untouched.
    assert session_json(root, OTHER) == other_entry
    assert {k: v for k, v in snapshot(root).items() if f"/{OTHER}/" in k or f"session={OTHER}" in k} == other_files

    cues = next(s for s in after["session"]["streams"] if s["id"] == "p1/cues")
    spec = kind_spec(StreamKind.LABEL)
    assert cues["content_sha256"] == content_digest(spec, labels["t_ns"], labels["columns"])
    assert cues["sample_count"] == 15
    assert cues["derived_from"] == ["p1/world", "p1/gaze"]
    assert cues["metadata"] == {"model": "cue-net"}
    assert cues["units"] == {"angle_deg": "deg"}
    rows = after["rows"]["p1/cues"]
    assert rows["t"] == labels["t_ns"].tolist()
    # Device times default to the clock's inverse model.
    assert rows["t_device_ns"] == PUPIL_CLOCK.to_device(labels["t_ns"]).tolist()
    assert rows["cue"] == labels["columns"]["cue"]
    assert set(rows["cue"]) <= CUE_VALUES
    assert rows["revision"] == [0] * 15
    assert rows["angle_deg"] == _canon(labels["columns"]["angle_deg"].tolist())
    with DatasetReader(root) as ds:
        msgs = list(ds.messages(SESSION, streams=["p1/cues"]))
    assert [m.log_time_ns for m in msgs] == labels["t_ns"].tolist()
    assert [m.record.cue for m in msgs] == labels["columns"]["cue"]
    assert [m.record.frame_index for m in msgs] == labels["columns"]["frame_index"].tolist()
    assert [m.record.score for m in msgs] == labels["columns"]["score"].tolist()


def test_pass_through_static_transform_and_records_are_kept(root: Path) -> None:
    with DatasetWriter(root) as w, w.update_session(SESSION) as up:
        add_cues(up, label_arrays(5, 1, revision=0))
    mcap = mcap_state(root / f"sessions/{SESSION}/session.mcap")
    rosout_channel = ("std_msgs/msg/String", ROSOUT_SCHEMA.encode(), {"gazelog.passthrough": "true"})
    assert mcap["channels"]["/rosout"] == rosout_channel
    assert mcap["channels"]["/quiet"][0] == "std_msgs/msg/String"
    assert "/quiet" not in mcap["messages"]
    rosout = mcap["messages"]["/rosout"]
    assert [m[3] for m in rosout] == [_string_cdr(s) for s in ("first", "second", "third", "last")]
    assert [m[0] - HAND_START_NS for m in rosout] == [1, 5, 5, 900_000_000]
    assert mcap["attachments"] == [(*ATTACHMENT, HAND_START_NS)]
    records = dict(mcap["metadata"])
    assert records["rig"] == RIG
    assert records["gazelog.session"]["metadata.repetition"] == "2"
    assert sorted(records) == ["gazelog.clock.p1/pupil", "gazelog.clock.reference", "gazelog.session", "rig"]
    with DatasetReader(root) as ds:
        (tf,) = list(ds.messages(SESSION, topics=["/tf_static"]))
    (transform,) = tf.record.transforms
    assert (transform.header.frame_id, transform.child_frame_id) == ("p1/head", "p1/world_camera_optical")
    r = transform.transform.rotation
    assert (r.x, r.y, r.z, r.w) == (-0.5, 0.5, -0.5, 0.5)
    assert transform.transform.translation.x == 0.08


def test_second_update_replaces_the_label_stream(root: Path) -> None:
    with DatasetWriter(root) as w:
        with w.update_session(SESSION) as up:
            add_cues(up, label_arrays(12, 2, revision=0))
        before = state(root)
        revised = label_arrays(9, 3, revision=1)
        with w.update_session(SESSION) as up:
            with pytest.raises(InvalidDataError, match="remove_stream it first"):
                add_cues(up, revised)
            up.remove_stream("p1/cues")
            assert "p1/cues" not in up.stream_ids
            add_cues(up, revised)
            info = up.commit()
    assert validate_dataset(root).errors == []
    after = state(root)
    assert_kept(before, after, changed={"p1/cues"})
    cues = info.stream("p1/cues")
    assert cues.sample_count == 9
    assert cues.content_sha256 == content_digest(kind_spec("label"), revised["t_ns"], revised["columns"])
    assert after["rows"]["p1/cues"]["revision"] == [1] * 9
    assert after["rows"]["p1/cues"]["cue"] == revised["columns"]["cue"]
    assert [s["id"] for s in after["session"]["streams"]] == sorted(s["id"] for s in after["session"]["streams"])


def test_removing_the_only_stream_of_a_kind_removes_its_table(root: Path) -> None:
    before = state(root)
    with DatasetWriter(root) as w, w.update_session(SESSION) as up:
        up.remove_stream("p1/labels")
        up.remove_stream("robot/joints")
    assert validate_dataset(root).errors == []
    after = state(root)
    # The joint states ran to the end of the session: it now ends with the last gaze sample.
    assert_kept(before, after, changed={"p1/labels", "robot/joints"}, same_span=False)
    assert after["session"]["stop_ns"] < before["session"]["stop_ns"]
    ids = [s["id"] for s in after["session"]["streams"]]
    assert "p1/labels" not in ids
    assert "robot/joints" not in ids
    kinds = {f.get("kind") for f in after["session"]["files"] if f["role"] == "table"}
    assert kinds == {"pose", "gaze", "fixation", "event", "video_frame"}
    assert not (root / f"tables/label/session={SESSION}").exists()
    assert not (root / f"tables/joint_state/session={SESSION}").exists()
    assert "/p1/labels" not in after["mcap"]["channels"]
    # The other session's label table stays.
    assert (root / f"tables/label/session={OTHER}/part-0.parquet").is_file()


def test_removal_refusals(root: Path) -> None:
    with DatasetWriter(root) as w:
        up = w.update_session(SESSION)
        with pytest.raises(UsageError, match="video MCAP"):
            up.remove_stream("p1/world")
        with pytest.raises(UsageError, match=r"\['p1/fixations'\] name it in derived_from"):
            up.remove_stream("p1/gaze")
        with pytest.raises(NotFoundError) as exc:
            up.remove_stream("p1/nope")
        assert exc.value.name == "p1/nope"
        assert "p1/gaze" in exc.value.available
        add_cues(up, label_arrays(4, 4, revision=0))
        # A stream added in this update counts as remaining too.
        up.remove_stream("p1/fixations")
        with pytest.raises(UsageError, match=r"\['p1/cues'\]"):
            up.remove_stream("p1/gaze")
        up.remove_stream("p1/cues")
        up.remove_stream("p1/gaze")
        assert "p1/gaze" not in up.stream_ids


def test_add_stream_errors(root: Path) -> None:
    labels = label_arrays(4, 5, revision=0)
    with DatasetWriter(root) as w:
        with pytest.raises(NotFoundError) as exc:
            w.update_session("zz")
        assert exc.value.available == (SESSION, OTHER)
        up = w.update_session(SESSION)
        args = (StreamKind.LABEL, "p1/cues", labels["t_ns"], labels["columns"])
        with pytest.raises(InvalidDataError, match="not in the session") as dup:
            up.add_stream(StreamKind.LABEL, "p1/labels", *args[2:], device="x", clock="reference")
        assert dup.value.where == "stream id"
        with pytest.raises(InvalidDataError, match="clock") as clock:
            up.add_stream(*args, device="x", clock="motive")
        assert clock.value.found == "'motive'"
        with pytest.raises(InvalidDataError, match="participant"):
            up.add_stream(*args, device="x", clock="reference", participant="p2")
        with pytest.raises(InvalidDataError, match="derived_from"):
            up.add_stream(*args, device="x", clock="reference", derived_from=["p1/missing"])
        bad = {**labels["columns"], "cue": ["cup", "mug", "face", "cup"]}
        with pytest.raises(InvalidDataError, match="cue"):
            up.add_stream(StreamKind.LABEL, "p1/cues", labels["t_ns"], bad, device="x", clock="reference")
        with pytest.raises(InvalidDataError, match="/tf"):
            up.add_stream(StreamKind.LABEL, "tf", labels["t_ns"], labels["columns"], device="x", clock="reference")
        assert "p1/cues" not in up.stream_ids
    with pytest.raises(UsageError, match="closed"):
        w.update_session(SESSION)


def test_passthrough_topic_clash_fails_before_anything_changes(root: Path) -> None:
    before, manifest = snapshot(root), (root / "gazelog.json").read_bytes()
    labels = label_arrays(4, 6, revision=0)
    with DatasetWriter(root) as w:
        up = w.update_session(SESSION)
        up.add_stream(StreamKind.LABEL, "rosout", labels["t_ns"], labels["columns"], device="x", clock="reference")
        with pytest.raises(InvalidDataError, match="pass-through"):
            up.commit()
    assert_untouched(root, before, manifest)


def test_reference_clock_is_listed_while_a_stream_uses_it(root: Path) -> None:
    assert [c["id"] for c in session_json(root, SESSION)["clocks"]] == ["p1/pupil", "reference"]
    with DatasetWriter(root) as w, w.update_session(SESSION) as up:
        for sid in ("p1/head", "p1/labels", "p1/notes", "robot/joints"):
            up.remove_stream(sid)
    clocks = [c["id"] for c in session_json(root, SESSION)["clocks"]]
    assert clocks == ["p1/pupil"]
    assert validate_dataset(root).errors == []
    labels = label_arrays(3, 7, revision=0)
    with DatasetWriter(root) as w, w.update_session(SESSION) as up:
        up.add_stream(StreamKind.LABEL, "p1/ref", labels["t_ns"], labels["columns"], device="x", clock="reference")
    assert [c["id"] for c in session_json(root, SESSION)["clocks"]] == ["p1/pupil", "reference"]
    rows = stream_rows(root, SESSION)["p1/ref"]
    assert rows["t_device_ns"] == rows["t"]


def test_video_is_copied_where_hard_links_fail(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sha, inode, size = state(root)["video"]

    def no_links(src: Any, dst: Any) -> None:
        raise OSError(errno.EPERM, "hard links not supported", str(dst))

    monkeypatch.setattr(os, "link", no_links)
    with DatasetWriter(root) as w, w.update_session(SESSION) as up:
        add_cues(up, label_arrays(5, 15, revision=0))
    video = root / VIDEO
    assert (file_sha256(video), video.stat().st_size) == (sha, size)
    assert video.stat().st_ino != inode
    assert validate_dataset(root).errors == []


# -- failures leave the dataset as it was --------------------------------------------------------
def test_failure_while_staging_leaves_the_dataset_unchanged(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    before, manifest = snapshot(root), (root / "gazelog.json").read_bytes()
    real = session_update_module.write_session_files

    def write_then_fail(*args: Any, **kwargs: Any) -> Any:
        real(*args, **kwargs)
        raise RuntimeError("injected failure after staging")

    monkeypatch.setattr(session_update_module, "write_session_files", write_then_fail)
    with DatasetWriter(root) as w:
        up = w.update_session(SESSION)
        add_cues(up, label_arrays(5, 8, revision=0))
        with pytest.raises(RuntimeError, match="injected failure"):
            up.commit()
    assert_untouched(root, before, manifest)


def test_failure_while_committing_leaves_the_dataset_unchanged(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    before, manifest = snapshot(root), (root / "gazelog.json").read_bytes()

    def boom(*args: Any, **kwargs: Any) -> None:
        raise OSError("disk full while saving the manifest")

    monkeypatch.setattr(commit_module, "save_manifest", boom)
    with DatasetWriter(root) as w:
        up = w.update_session(SESSION)
        up.remove_stream("p1/labels")
        add_cues(up, label_arrays(5, 9, revision=0))
        with pytest.raises(OSError, match="disk full"):
            up.commit()
        assert up.committed is None
    assert_untouched(root, before, manifest)
    monkeypatch.undo()
    assert validate_dataset(root).errors == []


def test_exception_in_the_block_discards_the_update(root: Path) -> None:
    before, manifest = snapshot(root), (root / "gazelog.json").read_bytes()
    updates: list[Any] = []

    def labeller_crashes(w: DatasetWriter) -> None:
        with w.update_session(SESSION) as up:
            updates.append(up)
            add_cues(up, label_arrays(5, 10, revision=0))
            raise KeyError("labeller crashed")

    with DatasetWriter(root) as w:
        with pytest.raises(KeyError, match="labeller crashed"):
            labeller_crashes(w)
        with pytest.raises(UsageError, match="discarded"):
            updates[0].commit()
    assert_untouched(root, before, manifest)


def test_concurrent_change_is_refused(root: Path) -> None:
    before_update = session_json(root, SESSION)
    with DatasetWriter(root) as w:
        slow = w.update_session(SESSION)
        add_cues(slow, label_arrays(5, 11, revision=0))
        with w.update_session(SESSION) as fast:
            fast.remove_stream("p1/labels")
        after_fast, manifest = snapshot(root), (root / "gazelog.json").read_bytes()
        with pytest.raises(UsageError, match="changed by another writer"):
            slow.commit()
    assert snapshot(root) == after_fast
    assert (root / "gazelog.json").read_bytes() == manifest
    assert session_json(root, SESSION) != before_update


def test_update_without_changes_writes_nothing(root: Path) -> None:
    before, manifest = snapshot(root), (root / "gazelog.json").read_bytes()
    with DatasetWriter(root) as w, w.update_session(SESSION) as up:
        add_cues(up, label_arrays(5, 12, revision=0))
        up.remove_stream("p1/cues")
    assert up.committed is not None
    assert up.committed.stream("p1/labels").sample_count == 10
    assert_untouched(root, before, manifest)
    with pytest.raises(UsageError, match="already committed"):
        up.remove_stream("p1/labels")


def test_update_of_a_session_with_every_kind(dataset_copy: Path, fixture_dataset: FixtureDataset) -> None:
    """The fixture's h01 has a stream of every kind (joint lists, unicode strings, NaN, a pose on a
    drifting clock), and s01 two videos with gaze overlays: all survive an update."""
    root = dataset_copy
    before = {
        sid: (session_json(root, sid), stream_rows(root, sid), mcap_state(root / f"sessions/{sid}/session.mcap"))
        for sid in ("h01", "s01")
    }
    videos = {
        f["path"]: (file_sha256(root / f["path"]), os.stat(root / f["path"]).st_ino)
        for f in before["s01"][0]["files"]
        if f["role"] == "video_mcap"
    }
    assert len(videos) == 2
    # Labels well inside each session's span, so that its start and stop stay.
    hand_labels = label_arrays(6, 13, revision=0, start_ns=HAND_START_NS + NS_PER_S // 10)
    s01_labels = label_arrays(6, 14, revision=0, start_ns=before["s01"][0]["start_ns"] + NS_PER_S // 10)
    with DatasetWriter(root) as w:
        with w.update_session("h01") as up:
            # Replacing a stream by the same samples gives the same manifest entry.
            s = fixture_dataset.hand["p1/labels"]
            up.remove_stream(s.stream_id)
            up.add_stream(s.kind, s.stream_id, s.t_ns, s.columns, t_device_ns=s.t_device_ns, **s.info)
            up.add_stream(
                StreamKind.LABEL,
                "p1/extra",
                hand_labels["t_ns"],
                hand_labels["columns"],
                device="auto-labeller",
                clock="p1/pupil",
                participant="p1",
            )
        with w.update_session("s01") as up:
            up.add_stream(
                StreamKind.LABEL,
                "p1/cues",
                s01_labels["t_ns"],
                s01_labels["columns"],
                device="auto-labeller",
                clock="p1/pupil",
                participant="p1",
                derived_from=["p1/world"],
            )
    assert validate_dataset(root).errors == []
    for sid, changed in (("h01", {"p1/extra"}), ("s01", {"p1/cues"})):
        b_sess, b_rows, b_mcap = before[sid]
        a_sess, a_rows = session_json(root, sid), stream_rows(root, sid)
        a_mcap = mcap_state(root / f"sessions/{sid}/session.mcap")
        for key in ("participants", "start_ns", "stop_ns", "metadata", "clocks", "provenance"):
            assert a_sess[key] == b_sess[key], (sid, key)
        a_streams = [s for s in a_sess["streams"] if s["id"] not in changed]
        assert a_streams == b_sess["streams"]
        assert {k: v for k, v in a_rows.items() if k not in changed} == b_rows
        assert {t: v for t, v in a_mcap["messages"].items() if t[1:] not in changed} == b_mcap["messages"]
        assert a_mcap["attachments"] == b_mcap["attachments"]
        assert a_mcap["metadata"] == b_mcap["metadata"]
    assert {p: (file_sha256(root / p), os.stat(root / p).st_ino) for p in videos} == videos

"""Automatic labels, imported labels and their agreement on a simulated handover study."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from gazelog.annotate.auto import auto_label_dataset
from gazelog.annotate.compare import compare_sources
from gazelog.annotate.importing import import_labels
from gazelog.annotate.scene_file import SCENE_ATTACHMENT
from gazelog.annotate.store import LabelKind, effective_labels, label_sources, read_labels
from gazelog.cli import main
from gazelog.cues import CUE_VALUES
from gazelog.errors import InvalidDataError
from gazelog.formats.reader import DatasetReader
from gazelog.formats.validate import validate_dataset


@pytest.fixture(scope="module")
def labelled(sim_handover_dataset: Path, sim_handover: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the converted study with automatic labels and the truth imported (read-only)."""
    out = tmp_path_factory.mktemp("labelled") / "dataset"
    shutil.copytree(sim_handover_dataset, out)
    assert main(["label", "auto", str(out)]) == 0
    assert main(["label", "import", str(out), str(sim_handover / "truth"), "--source", "truth"]) == 0
    return out


def test_every_frame_gets_a_label_and_the_dataset_stays_valid(labelled: Path, sim_handover_dataset: Path) -> None:
    assert validate_dataset(labelled).ok
    with DatasetReader(sim_handover_dataset) as before, DatasetReader(labelled) as after:
        old = {s.id: s.content_sha256 for s in before.sessions[0].streams}
        info = after.sessions[0]
        new = {s.id: s.content_sha256 for s in info.streams}
        assert {k: new[k] for k in old} == old
        added = sorted(set(new) - set(old))
        per_participant = ("gaze_events", "gaze_labels/auto", "labels/auto", "labels/truth")
        assert added == sorted([*(f"{p}/{s}" for p in ("p1", "p2") for s in per_participant), "scene/carries"])
        assert label_sources(after) == {"auto": LabelKind.AUTO, "truth": LabelKind.TRUTH}
        labels = read_labels(after, sources=["auto"])
        frames = after.table("video_frame", sessions=[info.id])
    assert set(labels["cue"]) <= CUE_VALUES
    for p in ("p1", "p2"):
        n_frames = int((frames["stream"] == f"{p}/world").sum())
        mine = labels[labels["participant"] == p]
        # The head is tracked all along: only a frame or two at the ends, before the first or after
        # the last gaze sample, has no gaze within a frame period and stays unlabelled.
        assert n_frames - 3 <= len(mine) <= n_frames
        assert mine["frame_index"].is_unique
        assert mine["revision"].eq(1).all()
        assert mine["score"].between(0.0, 1.0).all()
        # Angles exist for target labels only.
        target = mine["cue"].isin(["cup", "face", "other_hand", "puzzle"])
        assert mine.loc[target, "angle_deg"].between(0.0, 2.5).all()
        assert mine.loc[mine["cue"].isin(["outlier", "no_gaze"]), "angle_deg"].isna().all()


def test_auto_labels_agree_with_the_truth_on_handover_frames(labelled: Path, sim_handover: Path) -> None:
    with DatasetReader(labelled) as ds:
        ho = compare_sources(ds, "auto", "truth", truth_root=sim_handover / "truth", actions=("handover",))
        everything = compare_sources(ds, "auto", "truth")
    assert ho.pooled.n > 250
    assert ho.pooled.kappa >= 0.85
    recall = {c.cue.value: c.recall for c in ho.pooled.per_cue}
    assert recall["cup"] >= 0.8
    assert recall["face"] >= 0.8
    assert recall["other_hand"] >= 0.8
    assert everything.pooled.kappa >= 0.8
    # Stored truth and the truth folder are the same labels.
    with DatasetReader(labelled) as ds:
        direct = compare_sources(ds, "auto", "truth", truth_root=sim_handover / "truth")
    assert np.array_equal(direct.pooled.confusion, everything.pooled.confusion)


def test_agreement_cli_json_has_kappa(labelled: Path, sim_handover: Path, capsys: pytest.CaptureFixture[str]) -> None:
    truth = str(sim_handover / "truth")
    args = ["label", "agreement", str(labelled), "--a", "auto", "--b", "truth", "--truth", truth, "--json"]
    assert main([*args, "--action", "handover"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["kappa"] >= 0.85
    assert data["actions"] == ["handover"]
    assert {p["participant"] for p in data["per_participant"]} == {"p1", "p2"}
    assert main(["label", "agreement", str(labelled), "--a", "auto", "--b", "nobody"]) != 0
    assert "label source 'nobody'" in capsys.readouterr().err


def test_rerun_replaces_the_automatic_labels_and_counts_revisions(labelled: Path, tmp_path: Path) -> None:
    ds_path = tmp_path / "dataset"
    shutil.copytree(labelled, ds_path)
    results = auto_label_dataset(ds_path)
    assert {r.participant for r in results} == {"p1", "p2"}
    with DatasetReader(ds_path) as ds:
        labels = read_labels(ds, sources=["auto"])
        assert validate_dataset(ds_path).ok
    assert labels["revision"].eq(2).all()
    assert not labels.duplicated(["participant", "frame_index"]).any()


def test_csv_import_and_precedence(labelled: Path, tmp_path: Path) -> None:
    ds_path = tmp_path / "dataset"
    shutil.copytree(labelled, ds_path)
    csv = tmp_path / "alice.csv"
    csv.write_text(
        "participant,start_frame,stop_frame,cue\np1,100,110,Face\np1,110,120,4\np2,0,5,cup\n", encoding="utf-8"
    )
    assert main(["label", "import", str(ds_path), str(csv), "--source", "alice", "--kind", "manual"]) == 0
    with DatasetReader(ds_path) as ds:
        labels = read_labels(ds)
    alice = labels[labels["source"] == "alice"]
    assert len(alice) == 25
    assert alice[(alice["participant"] == "p1") & (alice["frame_index"] < 110)]["cue"].eq("face").all()
    assert alice[(alice["participant"] == "p1") & (alice["frame_index"] >= 110)]["cue"].eq("other_hand").all()
    assert alice["annotator"].eq("alice").all()
    eff = effective_labels(labels)
    assert not eff.duplicated(["session", "participant", "frame_index"]).any()
    p1 = eff[eff["participant"] == "p1"].set_index("frame_index")
    # Manual wins where it exists, the automatic label elsewhere; the truth never counts.
    assert p1.loc[105, "source"] == "alice"
    assert p1.loc[105, "cue"] == "face"
    assert p1.loc[300, "source"] == "auto"
    assert "truth" not in set(eff["source"])


def test_player_annotations_of_trial_markers_only_are_skipped(
    labelled: Path, sim_handover: Path, tmp_path: Path
) -> None:
    ds_path = tmp_path / "dataset"
    shutil.copytree(labelled, ds_path)
    player = next((sim_handover / "sessions").glob("*/pupil/p1/000/exports/000/annotations.csv"))
    results = import_labels(ds_path, player, source="pupil", participant="p1")
    assert results[0].frames_labelled == 0
    assert results[0].skipped > 0


def test_dataset_without_scene_model_is_refused(dataset_copy: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with DatasetReader(dataset_copy) as ds:
        assert all(SCENE_ATTACHMENT not in ds.attachments(s.id) for s in ds.sessions)
    assert main(["label", "auto", str(dataset_copy), "--session", "s01"]) != 0
    err = capsys.readouterr().err
    assert "error: session 's01': found no scene model" in err
    assert "[study] scene" in err


def test_gaze_without_head_tracking_is_refused(dataset_copy: Path, sim_handover: Path) -> None:
    """Gaze and world video but no head pose, so no gaze ray: a scene model does not help."""
    from gazelog.annotate.scene_file import read_scene_file
    from gazelog.formats.writer import DatasetWriter

    with DatasetWriter(dataset_copy) as w, w.update_session("s01") as up:
        assert "p1/gaze" in up.stream_ids
        assert "p1/gaze_ray" not in up.stream_ids
        up.remove_stream("p1/head")
    with pytest.raises(InvalidDataError) as exc:
        auto_label_dataset(dataset_copy, sessions=["s01"], scene=read_scene_file(sim_handover / "scene.toml"))
    msg = str(exc.value)
    assert "stream 'p1/gaze': found gaze without a world-frame gaze ray" in msg
    assert "the head is not tracked" in msg
    with DatasetReader(dataset_copy) as ds:
        assert not [s for s in ds.session("s01").streams if s.kind == "label"]


def test_capture_annotations_import_maps_pupil_time_to_frames(labelled: Path, tmp_path: Path) -> None:
    """An annotator's hotkeys in Pupil Capture: cue labels held until the next one, trial marks skipped."""
    from gazelog.annotate.streams import read_world_frames
    from gazelog.simulate.pupil_files import pack_record

    ds_path = tmp_path / "dataset"
    shutil.copytree(labelled, ds_path)
    with DatasetReader(ds_path) as ds:
        info = ds.sessions[0]
        frames = read_world_frames(ds, info, "p2")
    t_s = frames.t_device_ns / 1e9
    notes = [("face", 200), ("handover", 250), ("Other's Hand", 300), ("outlier", 400)]
    folder = tmp_path / "capture"
    folder.mkdir()
    data = [
        {"topic": "annotation", "label": lab, "timestamp": float(t_s[f]) + 0.001, "duration": 0.0} for lab, f in notes
    ]
    (folder / "annotation.pldata").write_bytes(b"".join(pack_record("annotation", d) for d in data))
    np.save(folder / "annotation_timestamps.npy", np.array([d["timestamp"] for d in data]))
    results = import_labels(ds_path, folder, source="bob", participant="p2")
    assert results[0].skipped == 1
    with DatasetReader(ds_path) as ds:
        bob = read_labels(ds, sources=["bob"]).set_index("frame_index")
    assert bob.index.min() == 200
    assert bob.loc[299, "cue"] == "face"
    assert bob.loc[300, "cue"] == "other_hand"
    assert bob.loc[399, "cue"] == "other_hand"
    assert bob.loc[400, "cue"] == "outlier"
    assert bob.index.max() == int(frames.frame_index[-1])
    assert (bob["kind"] == "imported").all()


def test_import_errors_name_the_file(labelled: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ds_path = tmp_path / "dataset"
    shutil.copytree(labelled, ds_path)
    bad = tmp_path / "labels.csv"
    bad.write_text("start_frame,stop_frame,cue\n0,10,cupp\n", encoding="utf-8")
    assert main(["label", "import", str(ds_path), str(bad), "--source", "x", "--participant", "p1"]) != 0
    err = capsys.readouterr().err
    assert str(bad) in err
    assert "line 2" in err
    assert "'cupp'" in err
    assert main(["label", "import", str(ds_path), str(bad), "--source", "Bad Name"]) != 0
    assert "label source name" in capsys.readouterr().err
    with DatasetReader(ds_path) as ds:
        assert set(label_sources(ds)) == {"auto", "truth"}


def test_carries_match_the_true_grasps_and_releases(labelled: Path, sim_handover: Path) -> None:
    """The carried cups' stints (stored as scene/carries) against the simulator's release times."""
    import pyarrow.parquet as pq

    with DatasetReader(labelled) as ds:
        info = ds.sessions[0]
        carries = ds.table("event", sessions=[info.id], streams=["scene/carries"])
    truth = pq.read_table(sim_handover / "truth" / info.id / "trials.parquet").to_pandas()
    payload = [json.loads(p) for p in carries["payload_json"]]
    ends = carries["t"].astype("int64").to_numpy() + carries["duration_ns"].to_numpy()
    # Every manipulation of the study: pick-and-place one stint, a handover two (giver, then receiver).
    assert len(carries) == (truth["action"] == "pick_and_place").sum() + 2 * (truth["action"] == "handover").sum()
    for _, tr in truth.iterrows():
        mine = [
            (end, p)
            for end, p, cup in zip(ends, payload, carries["label"], strict=True)
            if cup == tr["cup"] and p["participant"] == tr["participant"]
        ]
        # The stint of this participant with this cup that ends nearest the true release.
        end, p = min(mine, key=lambda ep: abs(ep[0] - tr["release_ns"]))
        assert p["put_down"] is (tr["action"] != "handover")
        if tr["action"] == "handover":
            # Both hold the cup from the receiver's grasp to the giver's release: the cup changes
            # hands somewhere in there.
            rx = truth[
                (truth["action"] == "reception") & (truth["cup"] == tr["cup"]) & (truth["start_ns"] > tr["start_ns"])
            ]
            meet = int(rx["grasp_ns"].iloc[0])
            assert meet - 100_000_000 <= end <= tr["release_ns"] + 200_000_000, tr.to_dict()
        else:
            # Put down when the hand comes to rest (below 6 cm/s: a little before it stops for good).
            assert -200_000_000 < end - tr["release_ns"] < 50_000_000, tr.to_dict()


def test_the_gaze_offset_found_is_the_trackers_calibration_error(labelled: Path, sim_handover: Path) -> None:
    """The labeller's constant gaze offset against the simulated calibration error of each recording."""
    with DatasetReader(labelled) as ds:
        info = ds.sessions[0]
        meta = {s.participant: s.metadata for s in info.streams if s.id.endswith("/labels/auto")}
    scene = json.loads((sim_handover / "truth" / info.id / "scene.json").read_text())
    for p in ("p1", "p2"):
        assert meta[p]["gaze_offset_applied"] is True
        assert meta[p]["gaze_offset_fixations"] >= 20
        q = json.loads(meta[p]["gaze_offset_xyzw"])
        assert np.linalg.norm(q) == pytest.approx(1.0)
        # The fit also takes in the sync's mount error and where on the targets people look.
        true_deg = scene["participants"][p]["calibration_error_deg"]
        assert meta[p]["gaze_offset_deg"] == pytest.approx(true_deg, abs=0.5)


def test_read_labels_of_chosen_sessions_only(dataset_copy: Path, tmp_path: Path) -> None:
    """Two sessions with the same label stream ids: the sessions filter keeps them apart."""
    csv = tmp_path / "carol.csv"
    csv.write_text(
        "session,participant,start_frame,stop_frame,cue\ns01,p1,0,4,face\nh01,p1,1,3,cup\n", encoding="utf-8"
    )
    assert main(["label", "import", str(dataset_copy), str(csv), "--source", "carol"]) == 0
    with DatasetReader(dataset_copy) as ds:
        both = read_labels(ds, sources=["carol"])
        s01 = read_labels(ds, sources=["carol"], sessions=["s01"])
    assert sorted(both.groupby("session").size().items()) == [("h01", 2), ("s01", 4)]
    assert set(s01["session"]) == {"s01"}
    assert s01["cue"].eq("face").all()

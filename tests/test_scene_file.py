"""The scene file: the simulator's scene reads back as written, and every mistake names its key."""

from __future__ import annotations

from pathlib import Path

import pytest

from gazelog.annotate.scene_file import (
    SCENE_ATTACHMENT,
    SceneModel,
    ShapeKind,
    TargetRole,
    read_scene_file,
    write_scene_file,
)
from gazelog.errors import InvalidDataError, UsageError
from gazelog.simulate.handover_scene_file import handover_scene

GOOD = """
format = "gazelog-scene"
version = 1
seats = ["A", "B"]

[[participant_targets]]
name = "face"
role = "face"
body = "head"
shape = "sphere"
radius_m = 0.08
offset_m = [0.03, 0.0, -0.035]

[[participant_targets]]
name = "hand"
role = "hand"
body = "right_wrist"
shape = "sphere"
radius_m = 0.05

[[targets]]
name = "cup"
role = "cup"
seat = "A"
shape = "box"
size_m = [0.08, 0.08, 0.1]
position_m = [-0.3, -0.2, 0.8]
carried = true
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scene.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_simulated_scene_round_trips(tmp_path: Path) -> None:
    scene = handover_scene()
    write_scene_file(tmp_path / "scene.toml", scene)
    back = read_scene_file(tmp_path / "scene.toml")
    assert back == scene
    assert SceneModel.from_json(scene.to_json(), where="x") == scene
    cups = [t for t in scene.targets if t.role is TargetRole.CUP]
    assert len(cups) == 6
    assert all(t.carried and t.shape.kind is ShapeKind.BOX for t in cups)
    # Each cup says which condition it stands for, so the carries alone give the condition.
    assert sorted({t.condition for t in cups}) == ["empty", "full", "half"]
    assert all(t.condition is None for t in scene.targets if t.role is not TargetRole.CUP)
    # A cup stands on the table: its centre half its height above the table top.
    assert cups[0].position_m[2] == pytest.approx(0.75 + 0.05)
    with pytest.raises(UsageError, match="exists"):
        write_scene_file(tmp_path / "scene.toml", scene)


def test_defaults(tmp_path: Path) -> None:
    s = read_scene_file(_write(tmp_path, GOOD))
    assert s.tolerance_deg == 2.5
    assert s.carry.hand == "hand"
    assert s.participant_targets[1].offset_m == (0.0, 0.0, 0.0)
    assert s.targets[0].rotation_xyzw == (0.0, 0.0, 0.0, 1.0)


@pytest.mark.parametrize(
    ("edit", "key", "found"),
    [
        (('seat = "A"', 'seat = "C"'), "targets[0].seat", "'C'"),
        (("radius_m = 0.08", "radius_m = -0.08"), "participant_targets[0].radius_m", "-0.08"),
        (("radius_m = 0.08", "size_m = [0.1, 0.1, 0.1]"), "participant_targets[0].size_m", "a size"),
        (('shape = "box"', 'shape = "cylinder"'), "targets[0].shape", "'cylinder'"),
        (("size_m = [0.08, 0.08, 0.1]", "size_m = [0.08, 0.08]"), "targets[0].size_m", "[0.08, 0.08]"),
        (('role = "cup"', 'role = "face"'), "targets[0].role", "'face'"),
        (('body = "head"', 'body = "object"'), "participant_targets[0].body", "'object'"),
        (("carried = true", 'carried = true\nstream = "motive/cup"'), "targets[0].carried", "true together"),
        (("carried = true", "carried = true\ncondition = 3"), "targets[0].condition", "a string"),
        (('name = "hand"', 'name = "palm"'), "carry.hand", "'hand'"),
        (("version = 1", "version = 2"), "version", "2"),
        (("position_m = [-0.3, -0.2, 0.8]", "positon_m = [-0.3, -0.2, 0.8]"), "targets[0].positon_m", "unknown key"),
    ],
)
def test_mistakes_name_the_key(tmp_path: Path, edit: tuple[str, str], key: str, found: str) -> None:
    path = _write(tmp_path, GOOD.replace(*edit, 1))
    with pytest.raises(InvalidDataError) as info:
        read_scene_file(path)
    msg = str(info.value)
    assert f"{path}: {key}" in msg
    assert found in msg


def test_not_toml_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InvalidDataError, match="invalid TOML"):
        read_scene_file(_write(tmp_path, "seats = [\n"))
    with pytest.raises(InvalidDataError, match="no such file"):
        read_scene_file(tmp_path / "absent.toml")


def test_simulated_study_names_its_scene_and_the_converter_stores_it(
    sim_handover: Path, sim_handover_dataset: Path
) -> None:
    from gazelog.formats.reader import DatasetReader
    from gazelog.studyfile import read_study_file

    study = read_study_file(sim_handover / "study.toml")
    assert study.study.scene == "scene.toml"
    with DatasetReader(sim_handover_dataset) as ds:
        stored = ds.attachments(ds.sessions[0].id)[SCENE_ATTACHMENT]
    assert SceneModel.from_json(stored, where="attachment") == read_scene_file(sim_handover / "scene.toml")

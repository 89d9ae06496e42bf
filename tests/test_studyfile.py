"""The study file: round trips, one error per broken rule naming its key path, and the documented examples."""

from __future__ import annotations

import copy
import datetime as dt
import re
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from gazelog.errors import InvalidDataError, NotFoundError, UsageError
from gazelog.studyfile import (
    Action,
    BodyRole,
    GeneratorInfo,
    Handedness,
    Participant,
    RigidBody,
    Session,
    Source,
    SourceKind,
    StudyFile,
    StudyInfo,
    StudyKind,
    Trial,
    read_study_file,
    write_study_file,
)

DOCS = Path(__file__).resolve().parents[1] / "docs" / "study-file.md"

BASE_TOML = """
format = "gazelog-study"
version = 1

[study]
id = "handover-test"
kind = "handover"
name = "test study"
time_zone = "Europe/Lisbon"
scene = "scene/targets.json"

[study.generator]
name = "gazelog simulate handover"
version = "0.1.0"
seed = 0
scale = "small"

[[participants]]
id = "p1"
handedness = "right"

[[participants]]
id = "p2"

[[participants]]
id = "p3"

[[sessions]]
id = "pair1_rep1"
participants = ["p1", "p2"]
metadata = { repetition = 1, date = "2026-05-12" }

  [[sessions.sources]]
  kind = "pupil"
  path = "sessions/pair1_rep1/pupil/p1/000"
  participant = "p1"
  clock = "p1/pupil"

  [[sessions.sources]]
  kind = "pupil_export"
  path = "sessions/pair1_rep1/pupil/p1/000/exports/000"
  participant = "p1"
  clock = "p1/pupil"

  [[sessions.sources]]
  kind = "pupil"
  path = "sessions/pair1_rep1/pupil/p2/000"
  participant = "p2"
  clock = "p2/pupil"

  [[sessions.sources]]
  kind = "motive"
  path = "sessions/pair1_rep1/motive/take.csv"
  clock = "motive"

    [[sessions.sources.rigid_bodies]]
    name = "p1_head"
    participant = "p1"
    role = "head"

    [[sessions.sources.rigid_bodies]]
    name = "p1_cup_full"
    role = "object"

  [[sessions.trials]]
  index = 1
  action = "pick_and_place"
  participant = "p1"
  condition = "full"

  [[sessions.trials]]
  index = 2
  action = "handover"
  participant = "p1"
  partner = "p2"
  condition = "half"

[[sessions]]
id = "pair1_rep2"
participants = ["p1", "p2"]

  [[sessions.sources]]
  kind = "motive"
  path = "sessions/pair1_rep2/motive/take.csv"
  clock = "motive"

[[sessions]]
id = "pair2_rep1"
participants = ["p3"]

  [[sessions.sources]]
  kind = "pupil"
  path = "sessions/pair2_rep1/pupil/p3/000"
  participant = "p3"
  clock = "p3/pupil"
"""


def _base() -> dict[str, Any]:
    return tomllib.loads(BASE_TOML)


def _make_files(root: Path, study: StudyFile) -> None:
    """Create every path the study names: folders for Pupil sources, files for the rest."""
    if study.study.scene:
        (root / study.study.scene).parent.mkdir(parents=True, exist_ok=True)
        (root / study.study.scene).write_text("{}")
    if study.study.truth:
        (root / study.study.truth).mkdir(parents=True, exist_ok=True)
    for s in study.sessions:
        for src in s.sources:
            p = src.resolved(root)
            if src.kind in (SourceKind.PUPIL, SourceKind.PUPIL_EXPORT) or (
                src.kind == SourceKind.ROSBAG and not p.suffix
            ):
                p.mkdir(parents=True, exist_ok=True)
            else:
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_text("")


def _hand_built() -> StudyFile:
    return StudyFile(
        study=StudyInfo(
            id="handover-sim",
            kind=StudyKind.HANDOVER,
            name="Simulated handover study",
            time_zone="Europe/Lisbon",
            description='Two people hand cups to each other; "quoted" and ünïcode text.',
            paper="Paper 000",
            truth="truth",
            generator=GeneratorInfo(name="gazelog simulate handover", version="0.1.0", seed=0, scale="small"),
        ),
        participants=(
            Participant("p1", Handedness.RIGHT, "pair1"),
            Participant("p2", Handedness.LEFT, "pair1"),
        ),
        sessions=(
            Session(
                id="pair1_rep1",
                participants=("p1", "p2"),
                metadata={"repetition": 1, "date": "2026-05-12", "noise_scale": 0.5, "pilot": False},
                sources=(
                    Source(SourceKind.PUPIL, "sessions/pair1_rep1/pupil/p1/000", "p1/pupil", "p1"),
                    Source(SourceKind.PUPIL_EXPORT, "sessions/pair1_rep1/pupil/p1/000/exports/000", "p1/pupil", "p1"),
                    Source(SourceKind.PUPIL, "sessions/pair1_rep1/pupil/p2/000", "p2/pupil", "p2"),
                    Source(
                        SourceKind.MOTIVE,
                        "sessions/pair1_rep1/motive/Take 2026-05-12 02.15.07 PM.csv",
                        "motive",
                        rigid_bodies=(
                            RigidBody("p1_head", BodyRole.HEAD, "p1"),
                            RigidBody("p1_wrist", BodyRole.RIGHT_WRIST, "p1"),
                            RigidBody("p2_head", BodyRole.HEAD, "p2"),
                            RigidBody("p2_wrist", BodyRole.LEFT_WRIST, "p2"),
                            RigidBody("p1_cup_full", BodyRole.OBJECT),
                        ),
                    ),
                ),
                trials=(
                    Trial(1, Action.PICK_AND_PLACE, "p1", condition="empty", object="p1_cup_empty"),
                    Trial(
                        2,
                        Action.HANDOVER,
                        "p1",
                        partner="p2",
                        condition="full",
                        object="p1_cup_full",
                        start_label="trial 2 start",
                        stop_label="trial 2 end",
                    ),
                    Trial(3, Action.RECEPTION, "p2", partner="p1", condition="full"),
                ),
            ),
            Session(
                id="pair1_rep2",
                participants=("p1",),
                sources=(Source(SourceKind.VR, "sessions/pair1_rep2/vive.csv", "p1/vive", "p1"),),
                trials=(Trial(1, Action.REACH, "p1", condition="long", start_target="P1", target="P16"),),
            ),
        ),
    )


# --- round trips ---------------------------------------------------------------------------------


def test_write_then_read_gives_the_same_study(tmp_path: Path) -> None:
    study = _hand_built()
    path = tmp_path / "RAW" / "study.toml"
    write_study_file(path, study)
    assert read_study_file(path, check_files=False) == study
    _make_files(path.parent, study)
    assert read_study_file(path) == study
    text = path.read_text(encoding="utf-8")
    assert text.startswith("# gazelog study file")
    assert tomllib.loads(text) == study.to_dict()
    assert sorted(p.name for p in path.parent.iterdir()) == ["sessions", "study.toml", "truth"]  # no temp file


def test_dict_round_trip_and_key_order() -> None:
    study = _hand_built()
    data = study.to_dict()
    assert list(data) == ["format", "version", "study", "participants", "sessions"]
    assert (data["format"], data["version"]) == ("gazelog-study", 1)
    assert StudyFile.from_dict(data) == study
    assert StudyFile.from_dict(copy.deepcopy(data)).to_dict() == data
    assert "partner" not in data["sessions"][0]["trials"][0]  # absent values are left out
    assert "rigid_bodies" not in data["sessions"][0]["sources"][0]


def test_read_base_example() -> None:
    study = StudyFile.from_dict(_base())
    assert study.study.kind is StudyKind.HANDOVER
    assert study.study.zone.key == "Europe/Lisbon"
    s = study.session("pair1_rep1")
    assert s.metadata == {"repetition": 1, "date": "2026-05-12"}
    assert [src.kind for src in s.sources] == [
        SourceKind.PUPIL,
        SourceKind.PUPIL_EXPORT,
        SourceKind.PUPIL,
        SourceKind.MOTIVE,
    ]
    assert s.sources[3].rigid_bodies[0] == RigidBody("p1_head", BodyRole.HEAD, "p1")
    assert s.sources_of(SourceKind.MOTIVE) == (s.sources[3],)
    assert s.trials[1].partner == "p2"
    assert study.participant("p1").handedness is Handedness.RIGHT
    with pytest.raises(NotFoundError):
        study.session("nope")


def test_source_resolved_uses_posix_parts(tmp_path: Path) -> None:
    src = Source(SourceKind.PUPIL, "sessions/a b/pupil/000", "p1/pupil", "p1")
    assert src.resolved(tmp_path) == tmp_path / "sessions" / "a b" / "pupil" / "000"


def test_dataclasses_normalise_lists_and_strings() -> None:
    by_hand = Session(
        id="s",
        participants=["p1"],  # type: ignore[arg-type]
        sources=[Source("motive", "m.csv", "motive", rigid_bodies=[RigidBody("b", "object")])],  # type: ignore[arg-type]
        trials=[Trial(1, "reach", "p1")],  # type: ignore[arg-type]
    )
    assert by_hand.participants == ("p1",)
    assert by_hand.sources[0].kind is SourceKind.MOTIVE
    assert by_hand.sources[0].rigid_bodies == (RigidBody("b", BodyRole.OBJECT),)
    assert by_hand.trials[0].action is Action.REACH
    with pytest.raises(InvalidDataError, match=r"Trial\.action"):
        Trial(1, "give", "p1")  # type: ignore[arg-type]


# --- writing -------------------------------------------------------------------------------------


def test_write_refuses_to_overwrite(tmp_path: Path) -> None:
    path = tmp_path / "study.toml"
    write_study_file(path, _hand_built())
    before = path.read_bytes()
    with pytest.raises(UsageError) as info:
        write_study_file(path, StudyFile.from_dict(_base()))
    assert info.value.path == path
    assert path.read_bytes() == before
    write_study_file(path, StudyFile.from_dict(_base()), overwrite=True)
    assert read_study_file(path, check_files=False) == StudyFile.from_dict(_base())


def test_write_validates_before_writing(tmp_path: Path) -> None:
    study = _hand_built()
    bad = StudyFile(study.study, study.participants[:1], study.sessions)  # p2 is no longer declared
    path = tmp_path / "study.toml"
    with pytest.raises(InvalidDataError) as info:
        write_study_file(path, bad)
    assert info.value.where == f"{path}: sessions[0].participants[1]"
    assert list(tmp_path.iterdir()) == []


# --- validation: one broken rule at a time -----------------------------------------------------------

Mutation = Callable[[dict[str, Any]], None]


def _set(path: str, value: Any) -> Mutation:
    """Set the value at a dotted key path (``sessions.0.sources.1.kind``)."""

    def apply(d: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node: Any = d
        for p in parents:
            node = node[int(p)] if isinstance(node, list) else node[p]
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value

    return apply


def _drop(path: str) -> Mutation:
    def apply(d: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node: Any = d
        for p in parents:
            node = node[int(p)] if isinstance(node, list) else node[p]
        del node[last]

    return apply


def _append(path: str, value: Any) -> Mutation:
    def apply(d: dict[str, Any]) -> None:
        node: Any = d
        for p in path.split("."):
            node = node[int(p)] if isinstance(node, list) else node[p]
        node.append(copy.deepcopy(value))

    return apply


S0 = "sessions.0"
SRC = f"{S0}.sources"
BODIES = f"{SRC}.3.rigid_bodies"
TRIALS = f"{S0}.trials"

BROKEN: list[tuple[str, Mutation, str]] = [
    # top level
    ("missing format", _drop("format"), "format"),
    ("wrong format", _set("format", "gazelog-dataset"), "format"),
    ("newer version", _set("version", 2), "version"),
    ("version as string", _set("version", "1"), "version"),
    ("version as boolean", _set("version", True), "version"),
    ("unknown top-level key", _set("sesions", []), "sesions"),
    ("missing sessions", _drop("sessions"), "sessions"),
    ("sessions not an array", _set("sessions", {"id": "x"}), "sessions"),
    ("no sessions", _set("sessions", []), "sessions"),
    ("study not a table", _set("study", "handover"), "study"),
    # [study]
    ("missing study id", _drop("study.id"), "study.id"),
    ("bad study id", _set("study.id", "has space"), "study.id"),
    ("study id starting with a dot", _set("study.id", ".hidden"), "study.id"),
    ("bad study kind", _set("study.kind", "handovers"), "study.kind"),
    ("missing study name", _drop("study.name"), "study.name"),
    ("study name not a string", _set("study.name", 5), "study.name"),
    ("empty study name", _set("study.name", "  "), "study.name"),
    ("unknown study key", _set("study.timezone", "UTC"), "study.timezone"),
    ("missing time zone", _drop("study.time_zone"), "study.time_zone"),
    ("unknown time zone", _set("study.time_zone", "Europe/Lisbonn"), "study.time_zone"),
    ("offset is not a zone", _set("study.time_zone", "+01:00"), "study.time_zone"),
    ("localtime is not a zone", _set("study.time_zone", "localtime"), "study.time_zone"),
    ("scene escaping", _set("study.scene", "../scene.json"), "study.scene"),
    ("truth absolute", _set("study.truth", "/tmp/truth"), "study.truth"),
    ("generator without version", _drop("study.generator.version"), "study.generator.version"),
    ("generator seed as string", _set("study.generator.seed", "0"), "study.generator.seed"),
    ("unknown generator key", _set("study.generator.sed", 0), "study.generator.sed"),
    # [[participants]]
    ("no participants", _set("participants", []), "participants"),
    ("duplicate participant", _set("participants.1.id", "p1"), "participants[1].id"),
    ("bad handedness", _set("participants.0.handedness", "ambidextrous"), "participants[0].handedness"),
    ("unknown participant key", _set("participants.0.age", 31), "participants[0].age"),
    ("participant id not a string", _set("participants.2.id", 3), "participants[2].id"),
    # [[sessions]]
    ("duplicate session id", _set("sessions.1.id", "pair1_rep1"), "sessions[1].id"),
    ("bad session id", _set("sessions.1.id", "pair/1"), "sessions[1].id"),
    ("undeclared session participant", _set(f"{S0}.participants.1", "p9"), "sessions[0].participants[1]"),
    ("participant listed twice", _set(f"{S0}.participants.1", "p1"), "sessions[0].participants[1]"),
    ("session participants not an array", _set(f"{S0}.participants", "p1"), "sessions[0].participants"),
    ("session participant not a string", _set(f"{S0}.participants.0", 1), "sessions[0].participants[0]"),
    ("unquoted date in metadata", _set(f"{S0}.metadata.date", dt.date(2026, 5, 12)), "sessions[0].metadata.date"),
    ("array in metadata", _set(f"{S0}.metadata.reps", [1, 2]), "sessions[0].metadata.reps"),
    ("nan in metadata", _set(f"{S0}.metadata.noise", float("nan")), "sessions[0].metadata.noise"),
    ("metadata not a table", _set(f"{S0}.metadata", "rep 1"), "sessions[0].metadata"),
    ("missing sources", _drop("sessions.1.sources"), "sessions[1].sources"),
    ("unknown session key", _set("sessions.1.notes", "x"), "sessions[1].notes"),
    # [[sessions.sources]]
    ("bad source kind", _set(f"{SRC}.0.kind", "pupils"), "sessions[0].sources[0].kind"),
    ("source kind not a string", _set(f"{SRC}.0.kind", 1), "sessions[0].sources[0].kind"),
    ("missing source path", _drop(f"{SRC}.0.path"), "sessions[0].sources[0].path"),
    ("path escaping with ..", _set(f"{SRC}.0.path", "sessions/../../outside"), "sessions[0].sources[0].path"),
    ("absolute path", _set(f"{SRC}.0.path", "/data/pupil/000"), "sessions[0].sources[0].path"),
    ("windows drive path", _set(f"{SRC}.0.path", "C:/data/pupil/000"), "sessions[0].sources[0].path"),
    ("backslash path", _set(f"{SRC}.0.path", "sessions\\pair1\\000"), "sessions[0].sources[0].path"),
    ("empty path", _set(f"{SRC}.0.path", ""), "sessions[0].sources[0].path"),
    ("pupil without participant", _drop(f"{SRC}.0.participant"), "sessions[0].sources[0].participant"),
    ("vr without participant", _set("sessions.1.sources.0.kind", "vr"), "sessions[1].sources[0].participant"),
    ("source of an outsider", _set("sessions.2.sources.0.participant", "p1"), "sessions[2].sources[0].participant"),
    ("missing clock", _drop(f"{SRC}.2.clock"), "sessions[0].sources[2].clock"),
    ("upper-case clock", _set(f"{SRC}.2.clock", "P2/Pupil"), "sessions[0].sources[2].clock"),
    ("clock with empty part", _set(f"{SRC}.2.clock", "p2//pupil"), "sessions[0].sources[2].clock"),
    ("shared clock", _set(f"{SRC}.3.clock", "p1/pupil"), "sessions[0].sources[3].clock"),
    ("two recordings on one clock", _set(f"{SRC}.2.clock", "p1/pupil"), "sessions[0].sources[2].clock"),
    ("export on another's clock", _set(f"{SRC}.1.clock", "p2/pupil"), "sessions[0].sources[2].clock"),
    ("unknown source key", _set(f"{SRC}.0.participnt", "p1"), "sessions[0].sources[0].participnt"),
    # [[sessions.sources.rigid_bodies]]
    (
        "rigid bodies on a pupil source",
        _set(f"{SRC}.0.rigid_bodies", [{"name": "h", "role": "head"}]),
        "sessions[0].sources[0].rigid_bodies",
    ),
    ("bad role", _set(f"{BODIES}.0.role", "torso"), "sessions[0].sources[3].rigid_bodies[0].role"),
    ("missing role", _drop(f"{BODIES}.1.role"), "sessions[0].sources[3].rigid_bodies[1].role"),
    ("head of nobody", _drop(f"{BODIES}.0.participant"), "sessions[0].sources[3].rigid_bodies[0].participant"),
    (
        "body of an outsider",
        _set(f"{BODIES}.0.participant", "p3"),
        "sessions[0].sources[3].rigid_bodies[0].participant",
    ),
    ("duplicate body name", _set(f"{BODIES}.1.name", "p1_head"), "sessions[0].sources[3].rigid_bodies[1].name"),
    (
        "two heads",
        _append(BODIES, {"name": "p1_head2", "participant": "p1", "role": "head"}),
        "sessions[0].sources[3].rigid_bodies[2].role",
    ),
    ("unknown body key", _set(f"{BODIES}.1.owner", "p1"), "sessions[0].sources[3].rigid_bodies[1].owner"),
    ("empty rigid_bodies", _set(f"{BODIES}", []), "sessions[0].sources[3].rigid_bodies"),
    # [[sessions.trials]]
    ("handover without partner", _drop(f"{TRIALS}.1.partner"), "sessions[0].trials[1].partner"),
    ("reception without partner", _set(f"{TRIALS}.0.action", "reception"), "sessions[0].trials[0].partner"),
    ("partner on pick and place", _set(f"{TRIALS}.0.partner", "p2"), "sessions[0].trials[0].partner"),
    ("partner is the actor", _set(f"{TRIALS}.1.partner", "p1"), "sessions[0].trials[1].partner"),
    ("partner from outside", _set(f"{TRIALS}.1.partner", "p3"), "sessions[0].trials[1].partner"),
    ("bad action", _set(f"{TRIALS}.0.action", "give"), "sessions[0].trials[0].action"),
    ("missing trial participant", _drop(f"{TRIALS}.0.participant"), "sessions[0].trials[0].participant"),
    ("trial actor from outside", _set(f"{TRIALS}.0.participant", "p3"), "sessions[0].trials[0].participant"),
    ("index zero", _set(f"{TRIALS}.0.index", 0), "sessions[0].trials[0].index"),
    ("index as string", _set(f"{TRIALS}.0.index", "1"), "sessions[0].trials[0].index"),
    ("index as float", _set(f"{TRIALS}.0.index", 1.0), "sessions[0].trials[0].index"),
    ("index as boolean", _set(f"{TRIALS}.0.index", True), "sessions[0].trials[0].index"),
    ("duplicate index", _set(f"{TRIALS}.1.index", 1), "sessions[0].trials[1].index"),
    ("bad cup condition", _set(f"{TRIALS}.0.condition", "overfull"), "sessions[0].trials[0].condition"),
    ("condition not a string", _set(f"{TRIALS}.0.condition", 90), "sessions[0].trials[0].condition"),
    ("unknown trial key", _set(f"{TRIALS}.1.partnr", "p2"), "sessions[0].trials[1].partnr"),
    ("trials not an array", _set(TRIALS, {"index": 1}), "sessions[0].trials"),
]


@pytest.mark.parametrize(("mutate", "key"), [pytest.param(m, k, id=name) for name, m, k in BROKEN])
def test_each_broken_rule_names_its_key(mutate: Mutation, key: str) -> None:
    data = _base()
    StudyFile.from_dict(copy.deepcopy(data))  # the base is valid
    mutate(data)
    with pytest.raises(InvalidDataError) as info:
        StudyFile.from_dict(data)
    err = info.value
    assert err.where == f"study.toml: {key}"
    assert err.expected
    assert f"found {err.found}, expected {err.expected}" in str(err)


def test_reach_conditions_are_free() -> None:
    data = _base()
    _set(f"{TRIALS}.0.action", "reach")(data)
    _set(f"{TRIALS}.0.condition", "long")(data)
    assert StudyFile.from_dict(data).sessions[0].trials[0].condition == "long"


def test_pupil_exports_may_share_a_clock_with_each_other() -> None:
    data = _base()
    second = dict(data["sessions"][0]["sources"][1], path="sessions/pair1_rep1/pupil/p1/000/exports/001")
    data["sessions"][0]["sources"].append(second)
    assert len(StudyFile.from_dict(data).sessions[0].sources) == 5


def test_error_message_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "study.toml"
    text = BASE_TOML.replace('participant = "p3"\n  clock = "p3/pupil"', 'participant = "p1"\n  clock = "p3/pupil"')
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InvalidDataError) as info:
        read_study_file(path, check_files=False)
    assert info.value.where == f"{path}: sessions[2].sources[0].participant"
    assert "'p1'" in str(info.value)
    assert "['p3']" in str(info.value)


def test_invalid_toml_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "study.toml"
    path.write_text('format = "gazelog-study"\nversion = \n', encoding="utf-8")
    with pytest.raises(InvalidDataError, match="invalid TOML") as info:
        read_study_file(path)
    assert info.value.where == str(path)
    with pytest.raises(InvalidDataError, match="no such file"):
        read_study_file(tmp_path / "absent.toml")


# --- files on disk ---------------------------------------------------------------------------------


def test_check_files(tmp_path: Path) -> None:
    study = StudyFile.from_dict(_base())
    path = tmp_path / "study.toml"
    write_study_file(path, study)
    with pytest.raises(InvalidDataError) as info:
        read_study_file(path)
    assert info.value.where == f"{path}: study.scene"
    _make_files(tmp_path, study)
    assert read_study_file(path) == study
    # a missing recording
    missing = study.sessions[2].sources[0].resolved(tmp_path)
    missing.rmdir()
    with pytest.raises(InvalidDataError) as info:
        read_study_file(path)
    assert info.value.where == f"{path}: sessions[2].sources[0].path"
    assert "nothing at" in str(info.value)
    # a file where a Pupil recording folder should be
    missing.write_text("")
    with pytest.raises(InvalidDataError, match="not a folder") as info:
        read_study_file(path)
    assert info.value.where == f"{path}: sessions[2].sources[0].path"
    # a folder where the Motive CSV file should be
    missing.unlink()
    missing.mkdir()
    motive = study.sessions[1].sources[0].resolved(tmp_path)
    motive.unlink()
    motive.mkdir()
    with pytest.raises(InvalidDataError, match="not a file") as info:
        read_study_file(path)
    assert info.value.where == f"{path}: sessions[1].sources[0].path"
    assert read_study_file(path, check_files=False) == study


# --- the documented examples -----------------------------------------------------------------------


def _doc_examples() -> list[str]:
    text = DOCS.read_text(encoding="utf-8")
    blocks = re.findall(r"^```toml\n(.*?)^```", text, flags=re.DOTALL | re.MULTILINE)
    assert len(blocks) >= 3, "docs/study-file.md should hold a TOML example per study kind"
    return blocks


def test_docs_examples_parse_and_cover_every_study_kind(tmp_path: Path) -> None:
    kinds = set()
    for i, block in enumerate(_doc_examples()):
        root = tmp_path / f"example{i}"
        root.mkdir()
        (root / "study.toml").write_text(block, encoding="utf-8")
        study = read_study_file(root / "study.toml", check_files=False)
        _make_files(root, study)
        assert read_study_file(root / "study.toml") == study
        kinds.add(study.study.kind)
        write_study_file(root / "again.toml", study)
        assert read_study_file(root / "again.toml") == study
    assert kinds == set(StudyKind)


def test_docs_list_every_key_and_value() -> None:
    text = DOCS.read_text(encoding="utf-8")
    documented = set(re.findall(r"^\| `([a-z_]+)` \|", text, flags=re.MULTILINE))
    keys = {
        "format", "version", "study", "participants", "sessions",
        "id", "kind", "name", "description", "paper", "time_zone", "scene", "truth", "generator",
        "seed", "scale", "handedness", "group", "metadata", "sources", "trials",
        "path", "participant", "clock", "rigid_bodies", "role",
        "index", "action", "partner", "condition", "object", "start_target", "target", "start_label", "stop_label",
    }  # fmt: skip
    assert keys <= documented
    for enum in (StudyKind, SourceKind, BodyRole, Action, Handedness):
        for member in enum:
            assert f"`{member.value}`" in text, member

"""Label files: parse_cue, the label CSV, Pupil Player's annotations.csv, Capture's annotation.pldata, spans → frames.

Every error test writes a real bad file and checks that the error names the file, the line (or
record) and column, what was found and what was expected.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest

from gazelog.annotate.agreement import agreement
from gazelog.annotate.label_files import (
    LabelFile,
    LabelFileKind,
    LabelSpan,
    read_capture_annotations,
    read_label_csv,
    read_player_annotations,
    spans_to_frames,
)
from gazelog.cues import GazeCue, parse_cue
from gazelog.errors import InvalidDataError, MissingFileError, SourceFormatError
from gazelog.simulate.player_export import find_closest
from gazelog.simulate.pupil_files import pack_record

CUP, FACE, OTHER_HAND, NO_GAZE = GazeCue.CUP, GazeCue.FACE, GazeCue.OTHER_HAND, GazeCue.NO_GAZE
PLAYER_SAMPLE = "pupil_player_export/jimzhang_player3.3.0/annotations.csv"
#: 60 world frames at 30 Hz from Pupil time 100 s: frame k at 100 + k/30.
WORLD = 100.0 + np.arange(60) / 30.0


def assert_source_error(
    exc: pytest.ExceptionInfo[SourceFormatError], path: Path, location: str, found: str, expected: str
) -> None:
    """The error names the file, the place, what was found (a substring) and what was expected (a substring)."""
    e = exc.value
    assert e.path == path
    assert e.location == location
    assert found in str(e.found), e.found
    assert expected in e.expected, e.expected
    message = str(e)
    assert message.startswith(f"{path}: {location}: found ")
    assert found in message
    assert expected in message


# -- parse_cue -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cue", list(GazeCue))
def test_parse_cue_every_spelling(cue: GazeCue) -> None:
    spellings = [
        cue.value,
        cue.value.upper(),
        f"  {cue.value}\t",
        cue.value.replace("_", " "),
        cue.value.replace("_", "-"),
        cue.display_name,
        cue.display_name.lower(),
        cue.display_name.upper(),
        cue.display_name.replace(" ", "_"),
        cue.display_name.replace(" ", "  "),
        str(cue.hotkey),
        f" {cue.hotkey} ",
    ]
    for text in spellings:
        assert parse_cue(text) is cue, text


@pytest.mark.parametrize(
    "text",
    [
        "Other's Hand",
        "Other\u2019s Hand",
        "Other\u2018s hand",
        "Others Hand",
        "OTHERS-HAND",
        "other hand",
        "4",
        "other_hand",
        "  Other's   Hand  ",
    ],
)
def test_parse_cue_apostrophes(text: str) -> None:
    assert parse_cue(text) is OTHER_HAND


@pytest.mark.parametrize(
    "text",
    [
        "handover",
        "end",
        "pick_and_place",
        "reception",
        "",
        "   ",
        "0",
        "10",
        "cupboard",
        "other",
        "hand",
        "_cup_",
        "start experiment",
    ],
)
def test_parse_cue_non_cues(text: str) -> None:
    assert parse_cue(text) is None


def test_parse_cue_other_cup_and_hotkeys_in_order() -> None:
    assert parse_cue("Other\u2019s Cup") is GazeCue.OTHER_CUP
    assert [parse_cue(str(k)) for k in range(1, 10)] == list(GazeCue)


def test_parse_cue_needs_text() -> None:
    with pytest.raises(InvalidDataError, match="cue text: found int 4, expected a str"):
        parse_cue(4)  # type: ignore[arg-type]


# -- the label CSV -------------------------------------------------------------------------------------------
def write(path: Path, text: str, *, encoding: str = "utf-8") -> Path:
    path.write_bytes(text.encode(encoding))
    return path


def test_label_csv(tmp_path: Path) -> None:
    text = (
        "\ufeffCue,Stop_Frame,START_FRAME,participant,session,annotator\r\n"
        "cup,10,0,p1,s1,anna\r\n"
        "Other\u2019s Hand,25,10,p1,s1,\r\n"
        "\r\n"
        "9,5,0,p2,s1,ben\r\n"
        '"own hand",30,25,,"s,2",anna\r\n'
        "FACE,12,0,p1,s2,anna,,\r\n"  # padding cells beyond the header are dropped
    )
    lf = read_label_csv(write(tmp_path / "coder_b.csv", text))
    assert isinstance(lf, LabelFile)
    assert lf.kind == "csv"
    assert lf.kind is LabelFileKind.CSV
    assert lf.path == tmp_path / "coder_b.csv"
    assert lf.skipped == ()
    assert lf.spans == (
        LabelSpan(0, 10, CUP, "p1", "s1", "anna"),
        LabelSpan(10, 25, OTHER_HAND, "p1", "s1", "coder_b"),  # empty annotator: the file's stem
        LabelSpan(0, 5, NO_GAZE, "p2", "s1", "ben"),
        LabelSpan(25, 30, GazeCue.OWN_HAND, None, "s,2", "anna"),  # empty participant: None
        LabelSpan(0, 12, FACE, "p1", "s2", "anna"),
    )


def test_label_csv_minimal_columns_and_header_only(tmp_path: Path) -> None:
    lf = read_label_csv(write(tmp_path / "mini.csv", "start_frame,stop_frame,cue\n3,4,puzzle\n4,9,5\n"))
    assert lf.spans == (
        LabelSpan(3, 4, GazeCue.PUZZLE, None, None, "mini"),
        LabelSpan(4, 9, GazeCue.OTHER_CUP, None, None, "mini"),
    )
    assert read_label_csv(write(tmp_path / "empty.csv", "start_frame,stop_frame,cue\n")).spans == ()


def test_label_csv_spans_of_different_people_may_overlap(tmp_path: Path) -> None:
    text = (
        "start_frame,stop_frame,cue,participant,session\n"
        "0,10,cup,p1,s1\n0,10,face,p2,s1\n0,10,face,p1,s2\n0,10,face,,\n10,20,cup,p1,s1\n"
    )
    assert len(read_label_csv(write(tmp_path / "ok.csv", text)).spans) == 5


HEADER = "start_frame,stop_frame,cue\n"


@pytest.mark.parametrize(
    ("text", "location", "found", "expected"),
    [
        ("", "line 1", "an empty file", "a header row with start_frame, stop_frame, cue"),
        ("\n\n", "line 1", "an empty file", "a header row"),
        (
            "start_frame,cue\n1,cup\n",
            "line 1 (header)",
            "no column 'stop_frame' in 'start_frame,cue'",
            "the columns start_frame, stop_frame, cue",
        ),
        (
            "start_frame,stopframe,cue\n",
            "line 1 (header), column 2",
            "unknown column 'stopframe'",
            "only the columns start_frame, stop_frame, cue, session, participant, annotator",
        ),
        ("start_frame,stop_frame,cue,\n", "line 1 (header), column 4", "an empty column name", "only the columns"),
        (
            "start_frame,stop_frame,cue,CUE\n",
            "line 1 (header), column 4",
            "column 'CUE' again (first as column 3)",
            "each column once",
        ),
        (HEADER + "0,5,cup\n5,9\n", "line 3", "2 fields", "3 comma-separated fields, as in the header"),
        (HEADER + "0,5,cup,x\n", "line 2", "4 fields", "3 comma-separated fields"),
        (HEADER + "1.5,5,cup\n", "line 2, column 'start_frame'", "'1.5'", "an integer frame index >= 0"),
        (HEADER + "-1,5,cup\n", "line 2, column 'start_frame'", "'-1'", "an integer frame index >= 0"),
        (HEADER + ",5,cup\n", "line 2, column 'start_frame'", "an empty cell", "an integer frame index >= 0"),
        (HEADER + "0,ten,cup\n", "line 2, column 'stop_frame'", "'ten'", "an integer frame index > start_frame"),
        (
            HEADER + "0,5,cup\n7,7,face\n",
            "line 3, column 'stop_frame'",
            "7 (start_frame is 7)",
            "a stop frame > start_frame",
        ),
        (
            HEADER + "0,5,cup\n5,9,handover\n",
            "line 3, column 'cue'",
            "'handover'",
            "a gaze cue: a value (cup, own_hand, face, other_hand",
        ),
        (HEADER + "0,5,\n", "line 2, column 'cue'", "an empty cell", "a gaze cue"),
        (HEADER + '0,5,"cup\n', "line 2", "malformed CSV", "comma-separated values"),
        (HEADER + '0,5,"cup"x\n', "line 2", "malformed CSV", "comma-separated values"),
    ],
)
def test_label_csv_errors(tmp_path: Path, text: str, location: str, found: str, expected: str) -> None:
    path = write(tmp_path / "bad.csv", text)
    with pytest.raises(SourceFormatError) as exc:
        read_label_csv(path)
    assert_source_error(exc, path, location, found, expected)


def test_label_csv_error_uses_the_files_column_spelling(tmp_path: Path) -> None:
    path = write(tmp_path / "bad.csv", "Start_Frame,Stop_Frame,Cue\n0,5,cup\n5,x,face\n")
    with pytest.raises(SourceFormatError) as exc:
        read_label_csv(path)
    assert_source_error(exc, path, "line 3, column 'Stop_Frame'", "'x'", "an integer frame index")


def test_label_csv_overlap_names_both_lines(tmp_path: Path) -> None:
    text = (
        "start_frame,stop_frame,cue,participant,session\n"
        "0,100,cup,p1,s1\n"  # line 2: contains the span of line 4
        "0,10,face,p2,s1\n"
        "40,50,face,p1,s1\n"  # line 4
    )
    path = write(tmp_path / "overlap.csv", text)
    with pytest.raises(SourceFormatError) as exc:
        read_label_csv(path)
    assert_source_error(
        exc,
        path,
        "line 4, column 'start_frame'",
        "frames [40, 50) of session 's1', participant 'p1', which overlap frames [0, 100) on line 2",
        "spans of one session and participant that do not overlap",
    )


def test_label_csv_overlap_found_when_the_later_line_starts_first(tmp_path: Path) -> None:
    path = write(tmp_path / "overlap.csv", HEADER + "20,30,cup\n50,60,face\n0,25,face\n")
    with pytest.raises(SourceFormatError) as exc:
        read_label_csv(path)
    assert_source_error(
        exc,
        path,
        "line 4, column 'start_frame'",
        "frames [0, 25) of session None, participant None, which overlap frames [20, 30) on line 2",
        "do not overlap",
    )


def test_label_csv_invalid_utf8_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "latin1.csv"
    path.write_bytes(b"start_frame,stop_frame,cue,annotator\n0,5,cup,anna\n5,9,face,J\xf6rg\n")
    with pytest.raises(SourceFormatError) as exc:
        read_label_csv(path)
    assert_source_error(exc, path, "line 3", "invalid UTF-8 b'\\xf6'", "UTF-8 text")


def test_label_csv_missing_file(tmp_path: Path) -> None:
    with pytest.raises(MissingFileError, match="no such label file"):
        read_label_csv(tmp_path / "nope.csv")


# -- Pupil Player's annotations.csv --------------------------------------------------------------------------
def write_player_csv(
    path: Path, rows: list[list[Any]], header: tuple[str, ...] = ("index", "timestamp", "label", "duration")
) -> Path:
    """As Player writes it: the csv module with ``newline=""`` (CRLF rows), ``str(float)`` numbers."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def test_player_sample_has_only_trial_markers(samples: Path) -> None:
    path = samples / PLAYER_SAMPLE
    lf = read_player_annotations(path)
    assert lf.kind == "player_csv"
    assert lf.spans == ()
    assert len(lf.skipped) == 31
    assert lf.skipped[0] == (2, "start experiment")
    assert lf.skipped[1] == (3, "pressed space practice trial")
    assert [line for line, _ in lf.skipped] == list(range(2, 33))


def test_player_annotations_without_world_timestamps(tmp_path: Path) -> None:
    rows = [
        [15, repr(100.51), "Cup", 0.0, "t1"],
        [16, repr(100.53), "handover", 0.0, "t1"],
        [20, repr(100.66), "Other's Hand", 0.5, ""],  # a duration, but no frame times to map it with
        [30, repr(101.0), "3", "", "t2"],  # empty duration = 0
    ]
    path = write_player_csv(tmp_path / "annotations.csv", rows, ("index", "timestamp", "label", "duration", "trial"))
    lf = read_player_annotations(path)
    assert lf.spans == (
        LabelSpan(15, None, CUP, None, None, "pupil_player"),
        LabelSpan(20, None, OTHER_HAND, None, None, "pupil_player"),
        LabelSpan(30, None, FACE, None, None, "pupil_player"),
    )
    assert lf.skipped == ((3, "handover"),)


def test_player_annotations_with_world_timestamps(tmp_path: Path) -> None:
    # Frame k is at 100 + k/30: frame 15 at 100.5, 16 at 100.5333, 21 at 100.7, 22 at 100.7333.
    times = [100.51, 100.51, 100.51, 101.0, 101.3]
    durations = [0.0, 0.2, 0.01, 0.1, 0.0]
    labels = ["cup", "face", "puzzle", "no gaze", "end"]
    index = find_closest(WORLD, times).tolist()  # the simulator's copy of Player's rule
    assert index == [15, 15, 15, 30, 39]
    rows = [[i, repr(t), lab, d] for i, t, lab, d in zip(index, times, labels, durations, strict=True)]
    lf = read_player_annotations(write_player_csv(tmp_path / "annotations.csv", rows), WORLD)
    assert [(s.start_frame, s.stop_frame, s.cue) for s in lf.spans] == [
        (15, None, CUP),  # duration 0: hold from the annotation's frame
        (16, 22, FACE),  # frames with times in [100.51, 100.71]: 16 (100.533) ... 21 (100.7)
        (15, 16, GazeCue.PUZZLE),  # no frame in [100.51, 100.52]: the annotation's own frame
        (30, 34, NO_GAZE),  # [101.0, 101.1]: frames 30 ... 33 (101.1 itself is 33; float time rounding aside)
    ]
    assert lf.skipped == ((6, "end"),)


def test_player_annotations_index_off_by_one_is_accepted(tmp_path: Path) -> None:
    # 100.52 is nearer frame 16 (100.5333) than 15 (100.5); an index of 15 is one frame off.
    path = write_player_csv(tmp_path / "annotations.csv", [[15, "100.52", "cup", "0.0"]])
    assert read_player_annotations(path, WORLD).spans[0].start_frame == 15


@pytest.mark.parametrize(
    ("rows", "world", "location", "found", "expected"),
    [
        (
            [[15, "100.51", "cup", "0.0"], [40, "100.6", "face", "0.0"]],
            WORLD,
            "line 3, column 'index'",
            "frame 40, but the world frame closest to timestamp 100.600000000 s is 18",
            "not those of a trimmed export",
        ),
        (
            [[60, "102.0", "cup", "0.0"]],
            WORLD,
            "line 2, column 'index'",
            "60",
            "a frame index >= 0 < 60 (the world timestamps given)",
        ),
        ([[-1, "100.0", "cup", "0.0"]], None, "line 2, column 'index'", "-1", "a frame index >= 0"),
        ([[3, "100.1", "cup", "-0.5"]], None, "line 2, column 'duration'", "-0.500000000 s", "a duration >= 0 s"),
        ([[3, "soon", "cup", "0.0"]], None, "line 2, column 'timestamp'", "'soon'", "a time in seconds"),
        ([[3.5, "100.1", "cup", "0.0"]], None, "line 2, column 'index'", "'3.5'", "an integer"),
        ([[3, "100.1", "cup"]], None, "line 2", "3 fields", "4 comma-separated fields as in the header"),
    ],
)
def test_player_annotations_errors(
    tmp_path: Path, rows: list[list[Any]], world: Any, location: str, *, found: str, expected: str
) -> None:
    path = write_player_csv(tmp_path / "annotations.csv", rows)
    with pytest.raises(SourceFormatError) as exc:
        read_player_annotations(path, world)
    assert_source_error(exc, path, location, found, expected)


def test_player_annotations_bad_header(tmp_path: Path) -> None:
    path = write_player_csv(tmp_path / "annotations.csv", [[1, "100.0", "0.0"]], ("index", "timestamp", "duration"))
    with pytest.raises(SourceFormatError) as exc:
        read_player_annotations(path)
    assert_source_error(exc, path, "line 1 (header)", "no column 'label'", "header of annotations.csv")
    empty = write(tmp_path / "empty.csv", "")
    with pytest.raises(SourceFormatError) as exc:
        read_player_annotations(empty)
    assert_source_error(exc, empty, "line 1", "an empty file", "a CSV header row")
    with pytest.raises(MissingFileError, match="no such annotations file"):
        read_player_annotations(tmp_path / "nope.csv")


@pytest.mark.parametrize(
    ("world", "message"),
    [
        (np.array([1.0, 2.0, 2.0]), "world_timestamps_s[2]: found 2.0 s after 2.0 s, expected strictly increasing"),
        (np.array([5.0, 1.0]), "world_timestamps_s[1]: found 1.0 s after 5.0 s, expected strictly increasing"),
        (np.array([1.0, np.nan]), "world_timestamps_s[1]: found nan, expected a finite time in seconds"),
        (np.zeros((2, 2)), "world_timestamps_s: found shape (2, 2), expected a 1-D array"),
        (np.array([]), "world_timestamps_s: found shape (0,), expected a 1-D array of float seconds with at least one"),
        (["a", "b"], "world_timestamps_s: found list (could not convert"),
    ],
)
def test_player_annotations_bad_world_timestamps(tmp_path: Path, world: Any, message: str) -> None:
    path = write_player_csv(tmp_path / "annotations.csv", [[0, "1.0", "cup", "0.0"]])
    with pytest.raises(InvalidDataError) as exc:
        read_player_annotations(path, world)
    assert str(exc.value).startswith(message)


# -- Pupil Capture's annotation.pldata -----------------------------------------------------------------------
def annotation(t: float, label: Any, duration: Any = 0.0, **custom: Any) -> dict[str, Any]:
    return {"topic": "annotation", "label": label, "timestamp": t, "duration": duration, **custom}


def make_recording(
    folder: Path,
    notes: list[dict[str, Any]],
    *,
    world: np.ndarray | None = WORLD,
    timestamps: list[float] | None = None,
) -> Path:
    """A recording folder with ``annotation.pldata`` in Capture's framing (via the simulator's ``pack_record``)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "annotation.pldata").write_bytes(b"".join(pack_record("annotation", d) for d in notes))
    stamps = [d["timestamp"] for d in notes] if timestamps is None else timestamps
    np.save(folder / "annotation_timestamps.npy", np.asarray(stamps, dtype=np.float64))
    if world is not None:
        np.save(folder / "world_timestamps.npy", world)
    return folder


def test_capture_annotations(tmp_path: Path) -> None:
    notes = [
        annotation(99.0, "cup"),  # before the first frame: frame 0
        annotation(100.51, "4", trial=3),  # frame 15 (100.5) is the last at or before it; custom keys are fine
        annotation(100.51, "handover"),
        annotation(100.7, "Face", 0.2),  # frame 21 is at 100.7 exactly; 100.9 is frame 27 -> [21, 28)
        annotation(100.71, "puzzle", 0.01),  # [100.71, 100.72]: no frame starts inside -> just frame 21
        annotation(100.75, "no_gaze", None),  # no duration: hold
        annotation(150.0, "outlier"),  # after the last frame: frame 59
        annotation(101.0, "end"),
    ]
    folder = make_recording(tmp_path / "000", notes)
    lf = read_capture_annotations(folder)
    assert lf.kind == "capture_pldata"
    assert lf.path == folder / "annotation.pldata"
    assert [(s.start_frame, s.stop_frame, s.cue) for s in lf.spans] == [
        (0, None, CUP),
        (15, None, OTHER_HAND),
        (21, 28, FACE),
        (21, 22, GazeCue.PUZZLE),
        (22, None, NO_GAZE),
        (59, None, GazeCue.OUTLIER),
    ]
    assert {(s.participant, s.session, s.annotator) for s in lf.spans} == {(None, None, "pupil_capture")}
    assert lf.skipped == ((2, "handover"), (7, "end"))
    # The same with the world timestamps passed in (and no world_timestamps.npy needed).
    (folder / "world_timestamps.npy").unlink()
    assert read_capture_annotations(folder, WORLD.tolist()).spans == lf.spans


def test_capture_annotations_use_the_timestamps_file(tmp_path: Path) -> None:
    # annotation_timestamps.npy is the authority over each datum's own timestamp (as in the converter).
    folder = make_recording(tmp_path / "000", [annotation(100.0, "cup")], timestamps=[101.0])
    assert read_capture_annotations(folder).spans[0].start_frame == 30


def test_capture_annotations_no_annotations_yet(tmp_path: Path) -> None:
    folder = make_recording(tmp_path / "000", [])
    assert read_capture_annotations(folder) == LabelFile(
        folder / "annotation.pldata", (), (), LabelFileKind.CAPTURE_PLDATA
    )


@pytest.mark.parametrize(
    ("note", "location", "found", "expected"),
    [
        (annotation(100.2, None), "record 1, field 'label'", "None", "a text label"),
        ({"topic": "annotation", "timestamp": 100.2}, "record 1, field 'label'", "None", "a text label"),
        (annotation(100.2, b"cup"), "record 1, field 'label'", "b'cup'", "a text label"),
        (annotation(100.2, "cup", -1.0), "record 1, field 'duration'", "-1.0", "a duration >= 0 s"),
        (annotation(100.2, "cup", "2s"), "record 1, field 'duration'", "'2s'", "a duration >= 0 s"),
        (annotation(100.2, "cup", float("inf")), "record 1, field 'duration'", "inf", "a duration >= 0 s"),
        (annotation(100.2, "cup", True), "record 1, field 'duration'", "True", "a duration >= 0 s"),
        ({"topic": "annotation", "label": "cup"}, "record 1", "timestamp None", "a finite number (Pupil time, s)"),
    ],
)
def test_capture_annotations_bad_datum(
    tmp_path: Path, note: dict[str, Any], location: str, found: str, expected: str
) -> None:
    notes = [annotation(100.1, "cup"), note]
    folder = make_recording(tmp_path / "000", notes, timestamps=[100.1, 100.2])
    with pytest.raises(SourceFormatError) as exc:
        read_capture_annotations(folder)
    assert_source_error(exc, folder / "annotation.pldata", location, found, expected)


def test_capture_annotations_truncated_file(tmp_path: Path) -> None:
    folder = make_recording(tmp_path / "000", [annotation(100.1, "cup"), annotation(100.2, "face")])
    path = folder / "annotation.pldata"
    path.write_bytes(path.read_bytes()[:-5])
    with pytest.raises(SourceFormatError) as exc:
        read_capture_annotations(folder)
    e = exc.value
    assert e.path == path
    assert e.location.startswith("record 1 (byte ")
    assert "incomplete record (file truncated)" in str(e.found)
    assert e.expected == "a complete msgpack record"


def test_capture_annotations_timestamps_file_count(tmp_path: Path) -> None:
    folder = make_recording(tmp_path / "000", [annotation(100.1, "cup")], timestamps=[100.1, 100.2])
    with pytest.raises(SourceFormatError) as exc:
        read_capture_annotations(folder)
    assert_source_error(
        exc, folder / "annotation.pldata", "record count", "1 records", "2 (the entries of annotation_timestamps.npy)"
    )


def test_capture_annotations_bad_world_timestamps_file(tmp_path: Path) -> None:
    reset = np.concatenate([WORLD[:10], WORLD[:5] - 50.0])  # a clock reset after frame 9
    folder = make_recording(tmp_path / "000", [annotation(100.1, "cup")], world=reset)
    with pytest.raises(SourceFormatError) as exc:
        read_capture_annotations(folder)
    assert_source_error(
        exc,
        folder / "world_timestamps.npy",
        "index 10",
        "50.0 s after 100.3",
        "strictly increasing world frame times (no repeated frame, no clock reset)",
    )
    # A pickled (object) array is never unpickled.
    np.save(folder / "world_timestamps.npy", np.array([{"t": 1.0}], dtype=object), allow_pickle=True)
    with pytest.raises(SourceFormatError) as exc:
        read_capture_annotations(folder)
    assert_source_error(exc, folder / "world_timestamps.npy", "NPY header", "allow_pickle", "a NumPy .npy array")
    # A 2-D array of times.
    np.save(folder / "world_timestamps.npy", np.zeros((3, 2)))
    with pytest.raises(SourceFormatError) as exc:
        read_capture_annotations(folder)
    assert_source_error(exc, folder / "world_timestamps.npy", "NPY header", "shape (3, 2)", "a 1-D float64 array")


def test_capture_annotations_missing_files(tmp_path: Path) -> None:
    with pytest.raises(SourceFormatError) as exc:
        read_capture_annotations(tmp_path / "nope")
    assert_source_error(exc, tmp_path / "nope", "folder", "not a directory", "a Pupil Capture recording folder")
    (tmp_path / "empty").mkdir()
    with pytest.raises(MissingFileError, match=r"empty: no annotation.pldata in the recording folder"):
        read_capture_annotations(tmp_path / "empty")
    folder = make_recording(tmp_path / "000", [annotation(100.1, "cup")], world=None)
    with pytest.raises(MissingFileError, match=r"000: no world_timestamps.npy \(pass world_timestamps_s\)"):
        read_capture_annotations(folder)
    with pytest.raises(InvalidDataError, match=r"world_timestamps_s\[1\]: found 1.0 s after 2.0 s"):
        read_capture_annotations(folder, [2.0, 1.0])


def test_capture_undecodable_payload(tmp_path: Path) -> None:
    folder = make_recording(tmp_path / "000", [annotation(100.1, "cup")])
    path = folder / "annotation.pldata"
    path.write_bytes(path.read_bytes() + msgpack.packb(("annotation", b"\xc1"), use_bin_type=True))
    np.save(folder / "annotation_timestamps.npy", np.array([100.1, 100.2]))
    with pytest.raises(SourceFormatError) as exc:
        read_capture_annotations(folder)
    assert_source_error(exc, path, "record 1", "undecodable payload", "a msgpack-packed datum")


def test_simulated_recording_and_export_agree(sim_handover: Path) -> None:
    # The simulator writes trial markers (not cues) both in Capture's annotation.pldata and in
    # Player's annotations.csv, with Player's closest-frame index: all skipped, none rejected.
    folder = sim_handover / "sessions/pair1_rep1/pupil/p1/000"
    world = np.load(folder / "world_timestamps.npy")
    capture = read_capture_annotations(folder)
    player = read_player_annotations(folder / "exports/000/annotations.csv", world)
    assert capture.spans == player.spans == ()
    assert capture.skipped
    assert [label for _, label in player.skipped] == [label for _, label in capture.skipped]
    assert [line for line, _ in player.skipped] == list(range(2, 2 + len(player.skipped)))


# -- spans → frames ------------------------------------------------------------------------------------------
def span(start: int, stop: int | None, cue: GazeCue, participant: str | None = "p1") -> LabelSpan:
    return LabelSpan(start, stop, cue, participant, "s1", "test")


def test_spans_to_frames_hold_and_ranges() -> None:
    frames = spans_to_frames([span(0, None, CUP), span(10, 20, FACE), span(30, None, NO_GAZE)], 40)
    assert frames.dtype.kind == "U"
    assert frames.shape == (40,)
    assert frames[:10].tolist() == ["cup"] * 10  # held until the next span starts
    assert frames[10:20].tolist() == ["face"] * 10
    assert frames[20:30].tolist() == [""] * 10
    assert frames[30:].tolist() == ["no_gaze"] * 10  # held to the end


def test_spans_to_frames_hold_uses_frame_order_not_file_order() -> None:
    frames = spans_to_frames([span(20, None, FACE), span(0, None, CUP), span(5, None, CUP), span(5, 8, OTHER_HAND)], 30)
    assert frames[:5].tolist() == ["cup"] * 5
    assert frames[5:8].tolist() == ["other_hand"] * 3  # the later span (file order) overwrites
    assert frames[8:20].tolist() == ["cup"] * 12
    assert frames[20:].tolist() == ["face"] * 10


def test_spans_to_frames_takes_the_spans_as_one_video() -> None:
    # Grouping is the caller's: a span without a session is not told apart from one with it.
    spans = [span(0, None, CUP), LabelSpan(5, None, FACE, None, None, "other"), span(8, 9, CUP, "p2")]
    assert spans_to_frames(spans, 10).tolist() == ["cup"] * 5 + ["face"] * 3 + ["cup", ""]


def test_spans_to_frames_later_overwrites_earlier() -> None:
    a = spans_to_frames([span(0, 10, CUP), span(5, 8, FACE)], 10)
    assert a.tolist() == ["cup"] * 5 + ["face"] * 3 + ["cup"] * 2
    b = spans_to_frames([span(5, 8, FACE), span(0, 10, CUP)], 10)
    assert b.tolist() == ["cup"] * 10
    assert spans_to_frames([], 3).tolist() == ["", "", ""]
    assert spans_to_frames([span(0, 14, GazeCue.FINAL_POSITION)], 14).tolist() == ["final_position"] * 14


@pytest.mark.parametrize(
    ("spans", "n", "message"),
    [
        (
            [span(5, 11, CUP)],
            10,
            "spans[0] (frames [5, 11)): found frames beyond the video, expected frames within "
            "the video's 10 frames [0, 10)",
        ),
        ([span(0, 3, CUP), span(10, None, CUP)], 10, "spans[1] (frames [10, end)): found frames beyond the video"),
        ([span(-1, 3, CUP)], 10, "spans[0].start_frame: found -1, expected an int >= 0"),
        ([span(3, 3, CUP)], 10, "spans[0].stop_frame: found 3, expected None or an int > 3"),
        ([LabelSpan(0, 3, "cup", None, None, "x")], 10, "spans[0].cue: found 'cup', expected a GazeCue"),  # type: ignore[arg-type]
        ([], -1, "n_frames: found -1, expected an int >= 0"),
        ([], 2.0, "n_frames: found 2.0, expected an int >= 0"),
    ],
)
def test_spans_to_frames_errors(spans: list[LabelSpan], n: Any, message: str) -> None:
    with pytest.raises(InvalidDataError) as exc:
        spans_to_frames(spans, n)
    assert str(exc.value).startswith(message)


def test_two_annotators_end_to_end(tmp_path: Path) -> None:
    # Two coders label the same 50 frames; their frame labels give the textbook κ of 0.4.
    # anna: cup 0-29, face 30-49; ben: cup 0-19, face 20-29, cup 30-34, face 35-49.
    #   both cup: 20, anna cup / ben face: 10, anna face / ben cup: 5, both face: 15.
    anna = write(tmp_path / "anna.csv", "start_frame,stop_frame,cue\n0,30,Cup\n30,50,Face\n")
    ben = write(tmp_path / "ben.csv", "start_frame,stop_frame,cue\n0,20,1\n20,30,3\n30,35,1\n35,50,3\n60,70,3\n")
    a = spans_to_frames(read_label_csv(anna).spans, 80)
    b = spans_to_frames(read_label_csv(ben).spans, 80)
    r = agreement(a, b, cues=(CUP, FACE))
    assert (r.n, r.n_excluded) == (50, 30)
    assert r.confusion.tolist() == [[20, 10], [5, 15]]
    assert r.kappa == pytest.approx(0.4)

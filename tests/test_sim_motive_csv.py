"""The simulator's Motive CSV writer, read back with the stdlib ``csv`` module and set against real exports.

The real 1.23 samples (pathviewr: rigid bodies with ``Mean Marker Error``; Rofunc: rigid-body
markers and labelled markers; ha5dzs: an export with no assets) are read from the shared
samples folder; the tests that need them are skipped when it is absent.
"""

from __future__ import annotations

import csv
import os
import re
from datetime import UTC, datetime
from itertools import groupby
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from scipy.spatial.transform import Rotation

from gazelog.errors import InvalidDataError, UsageError
from gazelog.frames import MOTIVE_Y_UP, transform_points
from gazelog.simulate.motive_csv import (
    MotiveRigidBody,
    _format_block,
    capture_start_time_text,
    write_motive_csv,
)

FloatArray = npt.NDArray[np.float64]

SAMPLES = Path(os.environ.get("GAZELOG_SAMPLES", "/work/shared/samples")) / "motive"
PATHVIEWR = SAMPLES / "pathviewr_v1.23_rigidbodies_quaternion.csv"
ROFUNC = SAMPLES / "rofunc_v1.23_zh_locale_rigidbodies_rbmarkers_markers.csv"
NO_ASSETS = SAMPLES / "ha5dzs_v1.23_no_assets_frame_time_only.csv"

N = 240
RATE = 120.0
FIRST_FRAME = 72210
START = datetime(2026, 5, 12, 16, 30, 2, 695432)
#: Rows of the header (the 7th is the axis row); data starts after it.
HEADER_ROWS = 7
NUMBER = re.compile(r"^-?\d+\.\d{6}$")


def _sample(path: Path) -> list[list[str]]:
    if not path.exists():
        pytest.skip(f"real sample not available: {path}")
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.reader(f))


def _read(path: Path) -> list[list[str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.reader(f))


def _body(name: str, asset_id: str, seed: int, *, k: int = 4, lost: slice | None = None) -> MotiveRigidBody:
    rng = np.random.default_rng(seed)
    t = np.arange(N) / RATE
    p = np.stack([0.3 * np.sin(t + seed), 0.2 * np.cos(2 * t), 1.2 + 0.05 * t], axis=1)
    q = Rotation.from_rotvec(np.stack([0.3 * t, -0.2 * t + seed, 0.5 * np.sin(t)], axis=1)).as_quat()
    vis = rng.random((N, k)) > 0.1
    if lost is not None:
        p[lost] = np.nan
        q[lost] = np.nan
    return MotiveRigidBody(
        name=name,
        asset_id=asset_id,
        p_m=p,
        q_xyzw=q,
        markers_body_m=rng.normal(scale=0.05, size=(k, 3)),
        marker_visible=vis,
        mean_marker_error_m=np.abs(rng.normal(2e-4, 3e-5, size=N)),
    )


HEAD = _body("p1_head", "9E207518D8A311E969D7AB6B1FACE49B", 1, lost=slice(30, 45))
CUP = _body("cup_full", "B88E118DD8A411E969D7AB6B1FACE49B", 2, k=3, lost=slice(100, 101))
WRIST = _body("p1_right_wrist", "CDF1C735D8A411E969D7AB6B1FACE49B", 3, k=0)


def _write(path: Path, bodies: list[MotiveRigidBody], *, seed: int = 7, **kw: object) -> list[list[str]]:
    args: dict[str, object] = {
        "take_name": "Take 2026-05-12 04.30.02 PM",
        "capture_start_local": START,
        "frame_rate_hz": RATE,
        "first_frame": FIRST_FRAME,
        "total_frames_in_take": FIRST_FRAME + N + 100,
        "bodies": bodies,
        "rng": np.random.default_rng(seed),
    }
    args.update(kw)
    write_motive_csv(path, **args)  # type: ignore[arg-type]
    return _read(path)


def _columns(rows: list[list[str]], type_: str, name: str) -> list[int]:
    return [i for i, (t, n) in enumerate(zip(rows[2], rows[3], strict=True)) if t == type_ and n == name]


def _values(rows: list[list[str]], cols: list[int]) -> FloatArray:
    return np.array([[float(r[c]) if r[c] else np.nan for c in cols] for r in rows[HEADER_ROWS:]])


# --- header structure against the real exports ------------------------------------------------


def test_header_matches_pathviewr_structure(tmp_path: Path) -> None:
    real = _sample(PATHVIEWR)
    ours = _write(tmp_path / "take.csv", [HEAD, WRIST])
    assert ours[0][0::2] == real[0][0::2]  # the row-1 keys, in Motive's order
    info = dict(zip(ours[0][0::2], ours[0][1::2], strict=True))
    assert info["Format Version"] == real[0][1] == "1.23"
    assert info["Take Notes"] == ""
    assert info["Capture Frame Rate"] == info["Export Frame Rate"] == "120.000000"
    assert info["Total Frames in Take"] == str(FIRST_FRAME + N + 100)
    assert info["Total Exported Frames"] == str(N)
    assert (info["Rotation Type"], info["Length Units"], info["Coordinate Space"]) == ("Quaternion", "Meters", "Global")
    assert ours[1] == real[1] == []
    for r in range(2, HEADER_ROWS):
        assert ours[r][:2] == real[r][:2]
    # The 8-column rigid-body block, as pathviewr writes it for each body.
    assert _columns(ours, "Rigid Body", HEAD.name) == list(range(2, 10))
    for name in (HEAD.name, WRIST.name):
        cols = _columns(ours, "Rigid Body", name)
        assert [ours[2][c] for c in cols] == real[2][2:10] == ["Rigid Body"] * 8
        assert [ours[3][c] for c in cols] == [name] * 8
        assert [ours[5][c] for c in cols] == real[5][2:10]
        assert [ours[6][c] for c in cols] == real[6][2:10] == ["X", "Y", "Z", "W", "X", "Y", "Z", ""]
    raw = (tmp_path / "take.csv").read_text(encoding="utf-8").splitlines()
    assert raw[4].startswith(f',ID,"{HEAD.asset_id}","{HEAD.asset_id}"')  # quoted 32-hex IDs like pathviewr
    assert PATHVIEWR.read_text(encoding="utf-8").splitlines()[4].startswith(',ID,"')


def test_bodies_without_markers_give_exactly_pathviewrs_header_shape(tmp_path: Path) -> None:
    real = _sample(PATHVIEWR)
    bodies = [_body(n, f"{i:X}" * 32, i, k=0) for i, n in enumerate(("device02", "device03", "device05"), start=1)]
    ours = _write(tmp_path / "take.csv", bodies)
    for r in (2, 3, 5, 6):
        assert ours[r] == real[r]
    assert len(ours[HEADER_ROWS]) == len(real[HEADER_ROWS]) == 26


def test_marker_blocks_follow_the_rofunc_layout(tmp_path: Path) -> None:
    real = _sample(ROFUNC)
    ours = _write(tmp_path / "take.csv", [HEAD, CUP, WRIST])

    def runs(rows: list[list[str]]) -> list[str]:
        return [t for t, _ in groupby(rows[2][2:])]

    # Rigid Body, its Rigid Body Markers, next body ..., then all Markers.
    assert runs(real) == ["Rigid Body", "Rigid Body Marker"] * 3 + ["Marker"]
    assert runs(ours) == ["Rigid Body", "Rigid Body Marker", "Rigid Body", "Rigid Body Marker", "Rigid Body", "Marker"]
    # Marker blocks ordered by body name, markers in index order, 3 columns each.
    for rows in (real, ours):
        marker_cols = [i for i, t in enumerate(rows[2]) if t == "Marker"]
        names = [rows[3][i] for i in marker_cols]
        assert names == sorted(names, key=lambda s: (s.split(":")[0], int(s.rsplit("Marker", 1)[1])))
        assert [rows[6][i] for i in marker_cols] == ["X", "Y", "Z"] * (len(marker_cols) // 3)
        assert {rows[5][i] for i in marker_cols} == {"Position"}
    # Rigid Body Markers carry their body's ID; measured Markers have IDs of their own.
    for rows, body in ((real, "Left"), (ours, HEAD.name)):
        body_id = rows[4][_columns(rows, "Rigid Body", body)[0]]
        rbm = [
            c for c in range(len(rows[2])) if rows[2][c] == "Rigid Body Marker" and rows[3][c].startswith(body + ":")
        ]
        assert {rows[4][c] for c in rbm} == {body_id}
        marker_ids = {
            rows[4][c] for c in range(len(rows[2])) if rows[2][c] == "Marker" and rows[3][c] == f"{body}:Marker1"
        }
        assert len(marker_ids) == 1
        assert marker_ids != {body_id}
    # Ours adds the quality column Motive writes when quality statistics are on (as in the 1.21 export).
    cols = _columns(ours, "Rigid Body Marker", f"{HEAD.name}:Marker1")
    assert [ours[5][c] for c in cols] == ["Position", "Position", "Position", "Marker Quality"]
    assert [ours[6][c] for c in cols] == ["X", "Y", "Z", ""]
    all_ids = [ours[4][c] for c in range(2, len(ours[4])) if ours[2][c] == "Marker"]
    assert len(set(all_ids)) == len(all_ids) // 3
    assert all(re.fullmatch(r"[0-9A-F]{32}", i) for i in all_ids)  # csv removed the quotes


def test_no_bodies_gives_the_no_assets_header(tmp_path: Path) -> None:
    real = _sample(NO_ASSETS)
    ours = _write(tmp_path / "take.csv", [], total_frames_in_take=FIRST_FRAME + 5)
    assert (
        ours[2:HEADER_ROWS]
        == real[2:HEADER_ROWS]
        == [["", "Type"], ["", "Name"], ["", "ID"], ["", ""], ["Frame", "Time (Seconds)"]]
    )
    assert len(ours) == HEADER_ROWS  # no bodies: no frames to export


# --- bytes on disk -------------------------------------------------------------------------------


def test_crlf_line_endings_and_no_nan_text(tmp_path: Path) -> None:
    _write(tmp_path / "take.csv", [HEAD, CUP])
    data = (tmp_path / "take.csv").read_bytes()
    assert data.endswith(b"\r\n")
    assert data.count(b"\n") == data.count(b"\r\n") == HEADER_ROWS + N
    assert data.count(b"\r") == data.count(b"\r\n")
    assert b"nan" not in data.lower()
    assert b"\x00" not in data
    data.decode("ascii")


def test_every_number_has_six_decimals(tmp_path: Path) -> None:
    rows = _write(tmp_path / "take.csv", [HEAD, CUP])
    for r in rows[HEADER_ROWS:]:
        assert re.fullmatch(r"\d+", r[0])
        assert all(NUMBER.match(c) for c in r[1:] if c)


def test_same_seed_same_bytes_and_rng_matters(tmp_path: Path) -> None:
    _write(tmp_path / "a.csv", [HEAD, CUP], seed=3)
    _write(tmp_path / "b.csv", [HEAD, CUP], seed=3)
    _write(tmp_path / "c.csv", [HEAD, CUP], seed=4)
    a, b, c = ((tmp_path / f"{x}.csv").read_bytes() for x in "abc")
    assert a == b
    assert a != c


# --- values --------------------------------------------------------------------------------------


def test_frame_and_time_columns(tmp_path: Path) -> None:
    rows = _write(tmp_path / "take.csv", [HEAD])
    frames = [int(r[0]) for r in rows[HEADER_ROWS:]]
    assert frames == list(range(FIRST_FRAME, FIRST_FRAME + N))
    for r in rows[HEADER_ROWS:]:
        ms = round(int(r[0]) * 1000 / RATE)  # whole milliseconds since the take start
        assert r[1] == f"{ms // 1000}.{ms % 1000:03d}000"
    assert rows[HEADER_ROWS][1] == "601.750000"  # 72210 / 120 = 601.75


def test_time_is_rounded_to_ms_like_motive(tmp_path: Path) -> None:
    # The ha5dzs export (1353 rows at 360 Hz) is Motive's rounding to whole ms: 1/360 s -> 0.003.
    # (The rebuilt 4-row Rofunc sample shows 0.016 for 2/120 s; its text is not original bytes.)
    real = _sample(NO_ASSETS)[HEADER_ROWS:]
    ours = _write(tmp_path / "take.csv", [HEAD], frame_rate_hz=360.0, first_frame=0, total_frames_in_take=N)
    assert [r[:2] for r in ours[HEADER_ROWS:]] == [r[:2] for r in real[:N]]
    assert [r[1] for r in ours[HEADER_ROWS : HEADER_ROWS + 4]] == ["0.000000", "0.003000", "0.006000", "0.008000"]


def test_blank_cells_exactly_where_bodies_are_lost_or_markers_occluded(tmp_path: Path) -> None:
    rows = _write(tmp_path / "take.csv", [HEAD, CUP, WRIST])
    data = rows[HEADER_ROWS:]
    for body in (HEAD, CUP, WRIST):
        lost = np.isnan(body.p_m).all(axis=1)
        own = _columns(rows, "Rigid Body", body.name)
        assert len(own) == 8
        for i, r in enumerate(data):
            cells = [r[c] for c in own]
            assert all(c == "" for c in cells) if lost[i] else all(c != "" for c in cells)
        for j in range(body.n_markers):
            solved = _columns(rows, "Rigid Body Marker", f"{body.name}:Marker{j + 1}")
            measured = _columns(rows, "Marker", f"{body.name}:Marker{j + 1}")
            assert len(solved) == 4
            assert len(measured) == 3
            seen = body.marker_visible[:, j] & ~lost
            for i, r in enumerate(data):
                assert all((r[c] != "") == (not lost[i]) for c in solved[:3])  # solved: blank only when lost
                assert (r[solved[3]] != "") == seen[i]  # quality: only for a reconstructed marker
                assert all((r[c] != "") == seen[i] for c in measured)
    assert all(r[c] == "" for r in data[30:45] for c in _columns(rows, "Rigid Body", HEAD.name))


def test_poses_round_trip_through_motive_y_up(tmp_path: Path) -> None:
    rows = _write(tmp_path / "take.csv", [HEAD, CUP])
    for body in (HEAD, CUP):
        lost = np.isnan(body.p_m).all(axis=1)
        cells = _values(rows, _columns(rows, "Rigid Body", body.name))
        q_motive, p_motive = cells[:, 0:4], cells[:, 4:7]
        assert np.isnan(cells[lost]).all()
        p = MOTIVE_Y_UP.positions(p_motive)
        q = MOTIVE_Y_UP.quaternions(q_motive)
        np.testing.assert_allclose(p[~lost], body.p_m[~lost], atol=5e-7, rtol=0)
        np.testing.assert_allclose(q[~lost], body.q_xyzw[~lost], atol=2e-6, rtol=0)  # same sign, print precision
        np.testing.assert_allclose(cells[~lost, 7], body.mean_marker_error_m[~lost], atol=5e-7, rtol=0)
        # Motive's Y is up: the canonical height (z) is the file's Y column.
        np.testing.assert_allclose(p_motive[~lost, 1], body.p_m[~lost, 2], atol=5e-7, rtol=0)


def test_rigid_body_markers_are_the_solved_marker_positions(tmp_path: Path) -> None:
    rows = _write(tmp_path / "take.csv", [HEAD, CUP])
    for body in (HEAD, CUP):
        lost = np.isnan(body.p_m).all(axis=1)
        for j in range(body.n_markers):
            solved = _values(rows, _columns(rows, "Rigid Body Marker", f"{body.name}:Marker{j + 1}"))
            measured = _values(rows, _columns(rows, "Marker", f"{body.name}:Marker{j + 1}"))
            want = transform_points(body.p_m[~lost], body.q_xyzw[~lost], body.markers_body_m[j])
            np.testing.assert_allclose(MOTIVE_Y_UP.positions(solved[~lost, :3]), want, atol=5e-7, rtol=0)
            quality = solved[:, 3][~np.isnan(solved[:, 3])]
            assert ((quality > 0.9) & (quality <= 1.0)).all()
            seen = ~np.isnan(measured).any(axis=1)
            residual = np.linalg.norm(measured[seen] - solved[seen, :3], axis=1)
            assert 0 < residual.mean() < 3 * body.mean_marker_error_m.mean()
            assert residual.max() < 0.01


def test_cells_print_like_printf(tmp_path: Path) -> None:
    rows = _write(tmp_path / "take.csv", [HEAD])
    want = MOTIVE_Y_UP.inverse().positions(HEAD.p_m)
    cols = _columns(rows, "Rigid Body", HEAD.name)[4:7]
    for i, r in enumerate(rows[HEADER_ROWS:]):
        expect = ["" if np.isnan(v) else f"{v:.6f}" for v in want[i]]
        assert [r[c] for c in cols] == expect


@pytest.mark.parametrize("scale", [1e-7, 1e-3, 1.0, 50.0, 150.0, 3e4, 1e8])
def test_formatter_matches_python_percent_f(scale: float) -> None:
    rng = np.random.default_rng(int(scale * 10) % 1000)
    x = rng.normal(scale=scale, size=(400, 5))
    x[::17, 2] = np.nan
    x[0, :] = [0.0, -0.0, 5e-7, -1.5e-6, 0.0078125]  # zeros, near-ties, an exact binary tie
    x[1, :] = [99.9999995, 99.9999994, -0.0000004, 1 / 3, 9.9999999]
    grid = _format_block(x, 6, sep=True)
    text = grid.tobytes().translate(None, b"\0").decode("ascii")
    assert text.split(",")[1:] == ["" if np.isnan(v) else f"{v:.6f}" for v in x.ravel()]


# --- Capture Start Time --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("local", "text"),
    [
        (datetime(2026, 5, 12, 0, 5, 3, 123999), "2026-05-12 12.05.03.123 AM"),
        (datetime(2026, 5, 12, 11, 59, 59, 999999), "2026-05-12 11.59.59.999 AM"),
        (datetime(2026, 5, 12, 12, 0, 0), "2026-05-12 12.00.00.000 PM"),
        (datetime(2019, 9, 18, 16, 30, 2, 695000), "2019-09-18 04.30.02.695 PM"),  # pathviewr's value
        (datetime(2023, 3, 29, 18, 23, 40, 520400), "2023-03-29 06.23.40.520 PM"),  # Rofunc's, in English
        (datetime(2026, 1, 2, 23, 9, 8, 7000), "2026-01-02 11.09.08.007 PM"),
    ],
)
def test_capture_start_time_text(tmp_path: Path, local: datetime, text: str) -> None:
    assert capture_start_time_text(local) == text
    rows = _write(tmp_path / "take.csv", [WRIST], capture_start_local=local)
    info = dict(zip(rows[0][0::2], rows[0][1::2], strict=True))
    assert info["Capture Start Time"] == text


def test_capture_start_time_must_be_naive() -> None:
    with pytest.raises(UsageError, match="naive"):
        capture_start_time_text(datetime(2026, 5, 12, 0, 5, tzinfo=UTC))


# --- writing safely and refusing bad input -------------------------------------------------------


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    path = tmp_path / "take.csv"
    _write(path, [HEAD])
    before = path.read_bytes()
    with pytest.raises(UsageError) as info:
        _write(path, [CUP])
    assert info.value.path == path
    assert str(path) in str(info.value)
    assert path.read_bytes() == before
    _write(path, [CUP], overwrite=True)
    assert path.read_bytes() != before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["take.csv"]  # no temporary file left


def test_failed_write_leaves_nothing(tmp_path: Path) -> None:
    with pytest.raises(InvalidDataError):
        _write(tmp_path / "take.csv", [HEAD, HEAD])  # duplicate names
    assert list(tmp_path.iterdir()) == []


def _broken(**change: object) -> dict[str, object]:
    fields: dict[str, object] = {
        "name": "b",
        "asset_id": "A" * 32,
        "p_m": np.zeros((3, 3)),
        "q_xyzw": np.tile([0.0, 0.0, 0.0, 1.0], (3, 1)),
        "markers_body_m": np.zeros((1, 3)),
        "marker_visible": np.ones((3, 1), dtype=bool),
        "mean_marker_error_m": np.zeros(3),
    }
    fields.update(change)
    return fields


@pytest.mark.parametrize(
    ("change", "where"),
    [
        ({"name": "a,b"}, "name"),
        ({"name": "a:b"}, "name"),
        ({"asset_id": "9e207518d8a311e969d7ab6b1face49b"}, "asset_id"),
        ({"asset_id": "ABC"}, "asset_id"),
        ({"q_xyzw": np.zeros((2, 4))}, "q_xyzw"),
        ({"q_xyzw": np.tile([0.0, 0.0, 0.0, 2.0], (3, 1))}, "q_xyzw"),
        ({"p_m": np.array([[0.0, 0.0, np.nan], [0, 0, 0], [0, 0, 0]])}, "p_m[0]"),
        ({"p_m": np.array([[np.nan] * 3, [0, 0, 0], [0, 0, 0]])}, "row 0"),
        ({"marker_visible": np.ones((3, 2), dtype=bool)}, "marker_visible"),
        ({"mean_marker_error_m": np.array([np.nan, 0, 0])}, "mean_marker_error_m[0]"),
    ],
)
def test_bad_bodies_are_rejected(change: dict[str, object], where: str) -> None:
    with pytest.raises(InvalidDataError) as info:
        MotiveRigidBody(**_broken(**change))  # type: ignore[arg-type]
    assert where in info.value.where


def test_bad_write_arguments(tmp_path: Path) -> None:
    short = MotiveRigidBody(**_broken())  # type: ignore[arg-type]
    with pytest.raises(InvalidDataError, match="frame counts"):
        _write(tmp_path / "a.csv", [HEAD, short])
    with pytest.raises(InvalidDataError, match="take_name"):
        _write(tmp_path / "a.csv", [HEAD], take_name="a,b")
    with pytest.raises(InvalidDataError, match="first_frame"):
        _write(tmp_path / "a.csv", [HEAD], total_frames_in_take=FIRST_FRAME + N - 1)
    with pytest.raises(InvalidDataError, match="asset_id"):
        _write(tmp_path / "a.csv", [HEAD, _body("other", HEAD.asset_id, 5)])

"""Every real sample file converts through the CLI into one valid dataset, or fails with a clear error."""

from __future__ import annotations

from pathlib import Path

import pytest

import gazelog
from gazelog.cli import main
from gazelog.formats.validate import validate_dataset

#: (command, path under samples/, extra options): each must convert.
CONVERTS = [
    ("motive", "motive/cmu_hmv_v1.21_rigidbody_rbmarkers_markers.csv", ["--time-zone", "America/New_York"]),
    ("motive", "motive/ha5dzs_v1.23_hu_locale_360hz_unlabeled.csv", ["--time-zone", "Europe/Budapest"]),
    ("motive", "motive/pathviewr_v1.23_rigidbodies_quaternion.csv", ["--time-zone", "America/New_York"]),
    ("motive", "motive/pathviewr_v1.23_unlabeled_markers_euler_xyz.csv", ["--time-zone", "America/New_York"]),
    ("motive", "motive/rofunc_v1.23_zh_locale_rigidbodies_rbmarkers_markers.csv", ["--time-zone", "Asia/Shanghai"]),
    ("pupil", "pupil_recording/vedb_pupil_example_v2.0", ["--participant", "p1", "--video", "none"]),
    ("pupil", "pupil_player_export/seniorcapstone_player3.5.1", ["--participant", "p1"]),
    ("pupil", "pupil_player_export/jimzhang_player3.3.0", ["--participant", "p1"]),
    ("pupil", "pupil_player_export/cpietsch_legacy_player1.x", ["--participant", "p1"]),
    ("pupil", "pupil_player_export/bonnenlab_binocular3d/VOR_gaze_positions.csv", ["--participant", "p1"]),
    (
        "pupil",
        "pupil_player_export/bonnenlab_binocular3d/SmoothPursuit_gaze_positions_leading_blank_line.csv",
        ["--participant", "p1"],
    ),
    ("pupil", "pupil_player_export/laurabishop_pye3d_negative_ts/pupil_positions.csv", ["--participant", "p1"]),
    ("pupil", "pupil_player_export/jelleve_fixations_negative_ts/fixations.csv", ["--participant", "p1"]),
    (
        "vr",
        "vr_unity/eyedentify3d_htc_vive_pro_eye_sranipal_TESTNA01_2D_Fist3.csv",
        ["--participant", "p1", "--time-zone", "Europe/Paris"],
    ),
    ("vr", "vr_unity/eyedentify3d_pico_neo3_pro_unity_boxing_VR.tsv", ["--participant", "p1"]),
]

#: (command, path, options, what the error must say): each must fail cleanly, exit code 2.
FAILS = [
    ("motive", "motive/olin_legacy_format_v1.1.csv", [], "unsupported format: Motive CSV format 1.1"),
    ("motive", "motive/ha5dzs_v1.23_no_assets_frame_time_only.csv", [], "no streams"),
    ("pupil", "pupil_player_export/pratheepkumar_player3.5.7", ["--participant", "p1"], "expected a Pupil Player"),
    ("pupil", "pupil_recording/vedb_pupil_example_v2.0", ["--participant", "p1"], "--video none"),
]


def test_every_real_sample_converts_into_one_valid_dataset(
    samples: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ds"
    for i, (cmd, rel, opts) in enumerate(CONVERTS):
        code = main(["convert", cmd, str(samples / rel), "--out", str(out), "--session", f"s{i:02d}", *opts])
        assert code == 0, (rel, capsys.readouterr().err)
    report = validate_dataset(out)
    assert report.ok, report.to_json()
    ds = gazelog.open_dataset(out)
    assert len(ds.sessions) == len(CONVERTS)
    # The Chinese-locale take's start time, read in Asia/Shanghai, is the Unix time of its first frame.
    rofunc = ds.session("s04")
    assert rofunc.clock("motive").method == "anchor"
    assert rofunc.start_ns == 1_680_085_420_520_000_000


@pytest.mark.parametrize(("cmd", "rel", "opts", "message"), FAILS, ids=[f[1].split("/")[-1] for f in FAILS])
def test_unconvertible_samples_fail_with_a_clear_error(
    samples: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    *,
    cmd: str,
    rel: str,
    opts: list[str],
    message: str,
) -> None:
    out = tmp_path / "ds"
    assert main(["convert", cmd, str(samples / rel), "--out", str(out), "--session", "s", *opts]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error: ")]
    assert len(err) == 1, err
    assert message in err[0]
    assert rel.rsplit("/", maxsplit=1)[-1] in err[0]
    assert not out.exists()

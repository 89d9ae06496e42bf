"""The strategy replay end to end on a simulated haptic study: scene, robot, trials, Q1–Q4, MuJoCo."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gazelog.analysis import ur5
from gazelog.analysis import ur5_params as P
from gazelog.analysis.haptic_robot import HapticRobot, build_robot
from gazelog.analysis.replay import (
    STRATEGIES,
    ReplayTrial,
    read_replay_trials,
    run_replay,
    run_trial,
    session_scene,
)
from gazelog.analysis.replay_sim import reference, simulate_runs
from gazelog.cli import main
from gazelog.errors import InvalidDataError, SourceFormatError
from gazelog.formats.reader import DatasetReader
from gazelog.haptic_scene import HAPTIC_SCENE_ATTACHMENT, parse_haptic_scene, read_haptic_scene


@pytest.fixture(scope="module")
def haptic_dataset(sim_haptic: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("haptic-ds") / "dataset"
    assert main(["convert", "study", str(sim_haptic / "study.toml"), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def robot(sim_haptic: Path) -> HapticRobot:
    return build_robot(read_haptic_scene(sim_haptic / "scene" / "targets.json"))


@pytest.fixture(scope="module")
def trials(haptic_dataset: Path, robot: HapticRobot) -> list[ReplayTrial]:
    with DatasetReader(haptic_dataset) as ds:
        return read_replay_trials(ds, robot.scene)


def test_the_converter_stores_the_scene_and_the_trial_targets(haptic_dataset: Path, sim_haptic: Path) -> None:
    with DatasetReader(haptic_dataset) as ds:
        info = ds.sessions[0]
        raw = ds.attachments(info.id)[HAPTIC_SCENE_ATTACHMENT]
        assert raw == (sim_haptic / "scene" / "targets.json").read_bytes()
        scene = session_scene(ds, info.id)
        trials = ds.table("trial", sessions=[info.id])
    assert scene.target_ids == tuple(f"P{i}" for i in range(1, 17))
    # The small study's four reaches end on P16, P16, P13 and P16 (docs/haptic-simulation.md).
    assert sorted(trials["object_name"]) == ["P13", "P16", "P16", "P16"]


def test_a_bad_scene_names_the_key(sim_haptic: Path, tmp_path: Path) -> None:
    doc = json.loads((sim_haptic / "scene" / "targets.json").read_text())
    doc["targets"][3]["world"] = [0.1, "x", 0.2]
    with pytest.raises(SourceFormatError, match=r"targets\[3\]\.world"):
        parse_haptic_scene(json.dumps(doc).encode(), where="scene.json")
    doc = json.loads((sim_haptic / "scene" / "targets.json").read_text())
    doc["trajectories"][0]["target"] = "P99"
    with pytest.raises(SourceFormatError, match="P99"):
        parse_haptic_scene(json.dumps(doc).encode(), where="scene.json")
    bad = tmp_path / "study"
    shutil.copytree(sim_haptic, bad)
    (bad / "scene" / "targets.json").write_text("{not json")
    out = tmp_path / "ds"
    assert main(["convert", "study", str(bad / "study.toml"), "--out", str(out)]) != 0
    assert not (out / "sessions").exists() or not any((out / "sessions").iterdir())


def test_every_goal_puts_the_ball_on_its_target_free_of_the_table_and_the_plane(robot: HapticRobot) -> None:
    scene = robot.scene
    for tid, q in robot.goals.items():
        assert np.linalg.norm(robot.prop_world(q) - scene.targets_m[scene.index(tid)]) < 1e-6
        assert ur5.collisions(q, robot.obstacles) == []
        assert np.all(np.abs(q) <= np.asarray(P.POSITION_LIMIT_RAD))
    lib = robot.library
    assert len(lib.trajectories) == 16 * 15 + 16
    # No trajectory exceeds a joint's speed; all are movej trapezoids (1.05 rad/s, 1.4 rad/s² at most).
    assert lib.max_joint_speed_ratio() <= 1.0
    for tr in lib.trajectories.values():
        assert np.all(tr.peak_velocity() <= np.asarray(P.VELOCITY_LIMIT_RAD_S) + 1e-9)
        assert np.all(tr.peak_acceleration() <= np.asarray(P.ACCELERATION_LIMIT_RAD_S2) + 1e-9)
    # One arm configuration: the elbow up and the wrist the same way round at every goal.
    assert len({bool(np.sin(q[2]) > 0) for q in robot.goals.values()}) == 1


def test_trials_start_at_the_ball_in_hand_and_end_on_the_study_target(trials: list[ReplayTrial]) -> None:
    assert [(t.start, t.desired) for t in trials] == [
        (t.start, t.desired) for t in sorted(trials, key=lambda t: t.start_ns)
    ]
    pairs = sorted((t.start, t.desired) for t in trials)
    assert pairs == sorted([("P1", "P16"), ("P7", "P16"), ("P1", "P13"), ("P13", "P16")])
    for t in trials:
        assert len(t.samples) > 90  # over a second at 90 Hz
        assert np.isfinite(t.samples.head_forward).all()


def test_replay_gives_every_measure_and_the_robot_follows_its_detections(
    trials: list[ReplayTrial], robot: HapticRobot
) -> None:
    results, runs = run_replay(trials, robot)
    main_rows = results[results["sweep"] == "main"]
    assert len(main_rows) == len(trials) * 3
    assert set(main_rows["strategy"]) == set(STRATEGIES)
    assert len(results[results["sweep"] == "lambda_d"]) == len(trials) * 6
    assert len(results[results["sweep"] == "alpha"]) == len(trials) * 8
    for run in runs:
        # The robot ends where the strategy ends, and Q3 is at least one trajectory's duration.
        assert run.timeline.final == run.detections[-1][1]
        if run.q3_s is not None:
            assert run.q3_s >= robot.library.duration(run.trial.start, run.trial.desired) - 1e-9 or run.q4 > 0
            assert run.q1_s is not None
            assert run.q3_s >= run.q1_s
        # Q2 counts the detections that are neither the start nor the desired point.
        others = [d for _, d in run.detections if d not in (run.trial.start, run.trial.desired, None)]
        assert run.q2 == len(others) or run.q1_s is None


def test_hand_threshold_never_detects_more_points_than_nearest_neighbour(
    trials: list[ReplayTrial], robot: HapticRobot
) -> None:
    for t in trials:
        nn = run_trial(t, robot, "nearest_neighbour")
        ht = run_trial(t, robot, "hand_threshold")
        assert ht.q2 <= nn.q2


def test_preemptive_robot_arrives_no_later(trials: list[ReplayTrial], robot: HapticRobot) -> None:
    for t in trials:
        a = run_trial(t, robot, "nearest_neighbour")
        b = run_trial(t, robot, "nearest_neighbour", preemptive=True)
        if a.q3_s is not None and b.q3_s is not None and a.q4 == 0:
            assert b.q3_s == pytest.approx(a.q3_s)


def test_mujoco_follows_the_planned_timelines(trials: list[ReplayTrial], robot: HapticRobot) -> None:
    runs = [run_trial(t, robot, "gaze_cone") for t in trials[:2]]
    t, q, qd = reference(runs[0].timeline)
    assert t[0] == 0.0
    assert t[-1] >= runs[0].timeline.segments[-1].stop_s
    assert np.allclose(q[0], runs[0].timeline.start_q)
    assert np.allclose(qd[-1], 0.0)
    frame, summary = simulate_runs(robot, runs)
    assert summary.runs == 2
    assert summary.max_ball_error_mm < 5.0
    assert summary.max_final_error_mm < 1.0
    assert summary.contacts == ()
    assert summary.real_time_factor > 1.0
    assert list(frame["strategy"]) == ["gaze_cone", "gaze_cone"]


def test_a_session_without_a_scene_is_a_clear_error(sim_handover_dataset: Path) -> None:
    # The handover study's sessions carry no haptic scene.
    with DatasetReader(sim_handover_dataset) as ds, pytest.raises(InvalidDataError, match=HAPTIC_SCENE_ATTACHMENT):
        session_scene(ds, ds.sessions[0].id)


def test_analyze_replay_writes_tables_figures_and_refuses_a_full_folder(
    haptic_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "replay"
    assert main(["analyze", "replay", str(haptic_dataset), "--out", str(out), "--robot", "sim"]) == 0
    printed = capsys.readouterr().out
    assert "gaze_cone: Q1" in printed
    assert "MuJoCo: 12 runs" in printed
    for name in ("results", "table_1", "table_2", "table_3", "table_4", "anova", "tukey", "findings", "sim_tracking"):
        assert (out / f"{name}.csv").stat().st_size > 0
    for name in ("fig10_timeline", "fig13_strategies", "fig14_lambda_d", "fig15_alpha"):
        assert (out / f"{name}.png").read_bytes().startswith(b"\x89PNG")
    summary = (out / "summary.md").read_text()
    assert "## Table 1: the P1 → P16 trajectory" in summary
    assert "too few trials to tell (4" in summary
    table_2 = pd.read_csv(out / "table_2.csv").set_index("strategy")
    results = pd.read_csv(out / "results.csv")
    main_rows = results[results["sweep"] == "main"]
    assert table_2.loc["gaze_cone", "q1_s_mean"] == pytest.approx(
        main_rows.loc[main_rows["strategy"] == "gaze_cone", "q1_s"].mean(), rel=1e-5
    )
    assert table_2.loc["nearest_neighbour", "paper_q1_s_mean"] == pytest.approx(2.47)
    (out / "keep.txt").write_text("mine")
    assert main(["analyze", "replay", str(haptic_dataset), "--out", str(out)]) != 0
    assert "not empty" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine"

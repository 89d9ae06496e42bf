"""Paper 001's replay: recorded reaches through the three strategies and the robot, Q1–Q4 per trial.

Each reach trial of a haptic dataset (``<p>/trials``, action ``reach``) is read at the
headset's rate: the hand tracker (``<p>/right_hand``), the eye-gaze ray (``<p>/gaze_ray``) and
the headset's pose (``<p>/head``: its x axis is the view direction, z up), the other streams
taken at the hand's sample times. The trial's start point is the target nearest the hand at
its first sample (the user holds the start ball); the desired point is the trial's
``object_name`` (the study file's ``target``), else the target nearest the hand at the end.

Every strategy (:mod:`gazelog.analysis.intention`) is fed the trial sample by sample; its
detections drive the robot (:func:`gazelog.analysis.ur5_trajectory.simulate_goals`: a new
goal only once the current trajectory has finished, or preemptively), which starts at the
start point. Q1 and Q2 come from the detections, Q3 and Q4 from the robot's timeline (paper
001 Section 3.6). The λd and α sweeps run strategy 3 with each value (Tables 3 and 4).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy.spatial.transform import Rotation

from gazelog.analysis.haptic_robot import HapticRobot
from gazelog.analysis.intention import (
    GazeCone,
    HandThreshold,
    NearestNeighbour,
    SampleArrays,
    Strategy,
    detection_time_s,
    intermediate_points,
    run_strategy,
)
from gazelog.analysis.ur5_trajectory import RobotTimeline, simulate_goals
from gazelog.annotate.streams import read_session_streams
from gazelog.errors import InvalidDataError
from gazelog.formats.kinds import StreamKind
from gazelog.formats.reader import DatasetReader
from gazelog.haptic_scene import HAPTIC_SCENE_ATTACHMENT, HapticScene, parse_haptic_scene
from gazelog.timebase import values_at

FloatArray = npt.NDArray[np.float64]

#: Paper 001 Section 4: the values of the main comparison.
LAMBDA_D_M = 0.15
ALPHA_DEG = 60.0
LAMBDA_SWEEP_M = (0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
ALPHA_SWEEP_DEG = (1.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 60.0)
#: Eye openness below this is a closed eye: no gaze direction.
MIN_GAZE_CONFIDENCE = 0.5
STRATEGIES = ("nearest_neighbour", "hand_threshold", "gaze_cone")


@dataclass(frozen=True, eq=False)
class ReplayTrial:
    session: str
    participant: str
    trial_id: str
    condition: str
    start: str
    desired: str
    start_ns: int
    samples: SampleArrays


@dataclass(frozen=True, eq=False)
class TrialRun:
    trial: ReplayTrial
    strategy: str
    lambda_d_m: float
    alpha_deg: float
    #: The strategy's prediction changes: (seconds since the trial start, target id or None).
    detections: tuple[tuple[float, str | None], ...]
    timeline: RobotTimeline
    q1_s: float | None
    q2: int
    q3_s: float | None
    q4: int


def session_scene(ds: DatasetReader, session: str) -> HapticScene:
    data = ds.attachments(session).get(HAPTIC_SCENE_ATTACHMENT)
    if data is None:
        raise InvalidDataError(
            f"session {session!r}",
            found="no haptic scene (the targets)",
            expected=f"the {HAPTIC_SCENE_ATTACHMENT} attachment that 'gazelog convert study' stores for a haptic study",
        )
    return parse_haptic_scene(data, where=f"{ds.root}: session {session!r} attachment {HAPTIC_SCENE_ATTACHMENT}")


def read_replay_trials(
    ds: DatasetReader, scene: HapticScene, sessions: Sequence[str] | None = None
) -> list[ReplayTrial]:
    """Every reach trial of the chosen sessions with its samples (the hand's times)."""
    out: list[ReplayTrial] = []
    for info in ds.sessions:
        if sessions is not None and info.id not in sessions:
            continue
        streams = read_session_streams(ds, info)
        poses = streams.poses
        for p, trials in streams.trials.items():
            hand, head = poses.get(f"{p}/right_hand") or poses.get(f"{p}/left_hand"), poses.get(f"{p}/head")
            if hand is None or head is None or not any(s.id == f"{p}/gaze_ray" for s in info.streams):
                missing = [x for x, v in (("hand", hand), ("head", head)) if v is None] or ["gaze_ray"]
                raise InvalidDataError(
                    f"session {info.id!r} participant {p!r}",
                    found=f"no {', '.join(missing)} stream",
                    expected=f"{p}/right_hand, {p}/head and {p}/gaze_ray (a converted haptic VR log)",
                )
            gaze = ds.table(StreamKind.GAZE_RAY, sessions=[info.id], streams=[f"{p}/gaze_ray"], output="arrow")
            gt = gaze.column("t").cast("int64").to_numpy()
            cols = ("origin_x_m", "origin_y_m", "origin_z_m", "direction_x", "direction_y", "direction_z")
            g = np.column_stack([gaze.column(c).to_numpy() for c in cols]).astype(np.float64)
            g[gaze.column("confidence").to_numpy() < MIN_GAZE_CONFIDENCE, 3:] = np.nan
            rot = Rotation.from_quat(head.rotation_xyzw)
            axes = np.column_stack([rot.apply([1.0, 0.0, 0.0]), rot.apply([0.0, 0.0, 1.0])])
            for tr in trials:
                if tr.action != "reach":
                    continue
                m = (hand.t_ns >= tr.start_ns) & (hand.t_ns < tr.stop_ns)
                t = hand.t_ns[m]
                if len(t) < 2:
                    continue
                h = hand.position_m[m]
                gz = values_at(gt, g, t)
                ax = values_at(head.t_ns, axes, t)
                samples = SampleArrays(t, h, gz[:, :3], gz[:, 3:], ax[:, :3], ax[:, 3:])
                start = _nearest(scene, h[0])
                desired = tr.object_name if tr.object_name in scene.target_ids else _nearest(scene, h[-1])
                out.append(ReplayTrial(info.id, p, tr.trial_id, tr.condition, start, desired, tr.start_ns, samples))
    return out


def _nearest(scene: HapticScene, p: FloatArray) -> str:
    return scene.target_ids[int(np.argmin(np.linalg.norm(scene.targets_m - p, axis=1)))]


def make_strategy(name: str, targets: FloatArray, *, lambda_d_m: float, alpha_deg: float) -> Strategy:
    if name == "nearest_neighbour":
        return NearestNeighbour(targets)
    if name == "hand_threshold":
        return HandThreshold(targets, lambda_d_m=lambda_d_m)
    if name == "gaze_cone":
        return GazeCone(targets, lambda_d_m=lambda_d_m, alpha_deg=alpha_deg)
    raise InvalidDataError("strategy", found=repr(name), expected=f"one of {list(STRATEGIES)}")


def run_trial(
    trial: ReplayTrial,
    robot: HapticRobot,
    strategy: str,
    *,
    lambda_d_m: float = LAMBDA_D_M,
    alpha_deg: float = ALPHA_DEG,
    preemptive: bool = False,
) -> TrialRun:
    scene = robot.scene
    s = make_strategy(strategy, scene.targets_m, lambda_d_m=lambda_d_m, alpha_deg=alpha_deg)
    start, desired = scene.index(trial.start), scene.index(trial.desired)
    det = run_strategy(s, trial.samples, start)
    changes = tuple(((t - trial.start_ns) / 1e9, scene.target_ids[k] if k >= 0 else None) for t, k in det.changes())
    timeline = simulate_goals(robot.library, trial.start, changes, preemptive=preemptive)
    return TrialRun(
        trial,
        strategy,
        lambda_d_m,
        alpha_deg,
        changes,
        timeline,
        detection_time_s(det, trial.start_ns, desired),
        intermediate_points(det, start, desired),
        timeline.time_to_reach(trial.desired),
        timeline.intermediate_stops(trial.desired),
    )


def run_replay(
    trials: Sequence[ReplayTrial],
    robot: HapticRobot,
    *,
    preemptive: bool = False,
    sweeps: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[pd.DataFrame, list[TrialRun]]:
    """The results table (one row per trial × strategy × setting, ``sweep`` main / lambda_d /
    alpha) and the main runs (for the figures)."""
    settings: list[tuple[str, str, float, float]] = [(s, "main", LAMBDA_D_M, ALPHA_DEG) for s in STRATEGIES]
    if sweeps:
        settings += [("gaze_cone", "lambda_d", lam, ALPHA_DEG) for lam in LAMBDA_SWEEP_M]
        settings += [("gaze_cone", "alpha", LAMBDA_D_M, a) for a in ALPHA_SWEEP_DEG]
    rows, main = [], []
    for k, trial in enumerate(trials):
        if progress is not None:
            progress(k, len(trials))
        for strategy, sweep, lam, alpha in settings:
            run = run_trial(trial, robot, strategy, lambda_d_m=lam, alpha_deg=alpha, preemptive=preemptive)
            if sweep == "main":
                main.append(run)
            rows.append(
                {
                    "session": trial.session,
                    "participant": trial.participant,
                    "trial_id": trial.trial_id,
                    "condition": trial.condition,
                    "start": trial.start,
                    "desired": trial.desired,
                    "strategy": strategy,
                    "lambda_d_m": lam,
                    "alpha_deg": alpha if strategy == "gaze_cone" else np.nan,
                    "sweep": sweep,
                    "q1_s": np.nan if run.q1_s is None else run.q1_s,
                    "q2": run.q2,
                    "q3_s": np.nan if run.q3_s is None else run.q3_s,
                    "q4": run.q4,
                }
            )
    if progress is not None:
        progress(len(trials), len(trials))
    return pd.DataFrame(rows), main

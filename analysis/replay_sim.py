"""The robot's timelines of a replay executed in MuJoCo (``--robot sim``): tracking, contacts, speed.

The planned timeline (:class:`gazelog.analysis.ur5_trajectory.RobotTimeline`) gives the
joint reference at every instant: the trajectory being executed, or the pose the robot waits
at. :class:`gazelog.analysis.ur5_sim.Ur5Sim` follows it with its PD + velocity-feedforward
servos; the result per run is the largest joint and prop-ball deviation from the plan, the
ball's distance from the target at the planned arrival, the settling time after it, and any
contact. Q3 and Q4 stay the planned values (they are defined by the trajectories and the
waiting, paper 001 Section 3.6); the simulation says how faithfully a real arm would follow.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from gazelog.analysis.haptic_robot import HapticRobot
from gazelog.analysis.replay import TrialRun
from gazelog.analysis.ur5_sim import Ur5Sim
from gazelog.analysis.ur5_trajectory import RobotTimeline

FloatArray = npt.NDArray[np.float64]

#: The reference is sampled this finely (the simulation interpolates between samples).
REFERENCE_DT_S = 0.01
#: Simulated time after the last planned arrival, to see the arm come to rest.
TAIL_S = 0.3


@dataclass(frozen=True)
class SimSummary:
    runs: int
    simulated_s: float
    wall_s: float
    max_joint_error_deg: float
    max_ball_error_mm: float
    median_final_error_mm: float
    max_final_error_mm: float
    contacts: tuple[str, ...]

    @property
    def real_time_factor(self) -> float:
        return self.simulated_s / self.wall_s if self.wall_s > 0 else float("inf")


def reference(timeline: RobotTimeline, dt_s: float = REFERENCE_DT_S) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(t, q, qd)`` of the planned motion from 0 to the last arrival plus :data:`TAIL_S`."""
    end = (timeline.segments[-1].stop_s if timeline.segments else 0.0) + TAIL_S
    t = np.arange(0.0, end + dt_s / 2, dt_s)
    q = np.repeat(np.asarray(timeline.start_q, dtype=np.float64)[None, :], len(t), axis=0)
    qd = np.zeros_like(q)
    for seg, arrival in zip(timeline.segments, timeline.arrivals, strict=True):
        inside = (t >= seg.start_s) & (t <= seg.stop_s)
        if inside.any():
            qi, qdi, _ = seg.trajectory.at(t[inside] - seg.start_s)
            q[inside], qd[inside] = qi, qdi
        after = t > seg.stop_s
        q[after] = arrival.q
        qd[after] = 0.0
    return t, q, qd


def simulate_runs(
    robot: HapticRobot, runs: Sequence[TrialRun], *, progress: Callable[[int, int], None] | None = None
) -> tuple[pd.DataFrame, SimSummary]:
    """Every run's timeline in MuJoCo: one row per run, and the summary."""
    rows = []
    contacts: set[str] = set()
    wall0 = time.perf_counter()
    simulated = 0.0
    with Ur5Sim(robot.mujoco_setup()) as sim:
        for k, run in enumerate(runs):
            if progress is not None:
                progress(k, len(runs))
            t, q, qd = reference(run.timeline)
            tr = sim.track(t, q, qd)
            simulated += tr.duration_s
            contacts |= set(tr.contacts)
            target = robot.scene.targets_m[robot.scene.index(run.trial.desired)]
            final_mm = float(np.linalg.norm(sim.ball_centre() - target)) * 1e3 if run.timeline.final else np.nan
            rows.append(
                {
                    "trial_id": run.trial.trial_id,
                    "session": run.trial.session,
                    "strategy": run.strategy,
                    "simulated_s": tr.duration_s,
                    "max_joint_error_deg": float(np.degrees(tr.max_joint_error_rad)),
                    "max_ball_error_mm": tr.max_ball_error_m * 1e3,
                    "final_error_mm": final_mm,
                    "contacts": ";".join(tr.contacts),
                    "real_time_factor": tr.real_time_factor,
                }
            )
    if progress is not None:
        progress(len(runs), len(runs))
    frame = pd.DataFrame(rows)
    wall = time.perf_counter() - wall0
    summary = SimSummary(
        runs=len(rows),
        simulated_s=simulated,
        wall_s=wall,
        max_joint_error_deg=float(frame["max_joint_error_deg"].max()) if rows else float("nan"),
        max_ball_error_mm=float(frame["max_ball_error_mm"].max()) if rows else float("nan"),
        median_final_error_mm=float(frame["final_error_mm"].median()) if rows else float("nan"),
        max_final_error_mm=float(frame["final_error_mm"].max()) if rows else float("nan"),
        contacts=tuple(sorted(contacts)),
    )
    return frame, summary

"""Paper 001's strategy replay against its budgets (issue 8).

Targets on 2 cores: the kinematic replay of 38 trajectories × 3 strategies ≤ 2 s; the
MuJoCo-simulated replay ≥ 20× real time; the λd and α sweeps ≤ 30 s.

* ours: :func:`gazelog.analysis.replay.run_replay` on a paper-scale simulated haptic study
  (39 reaches, converted), without and with the sweeps; :func:`simulate_runs` for MuJoCo.
* baselines, from the same run: the recorded duration of the replayed reaches (speedup =
  recorded s / wall s, the factor by which the replay is faster than the user), and for
  MuJoCo the simulated robot time (real-time factor = simulated s / wall s).

    /work/venv/bin/python benchmarks/bench_replay.py
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import _common as C

from gazelog.analysis.haptic_robot import build_robot
from gazelog.analysis.replay import read_replay_trials, run_replay, session_scene
from gazelog.analysis.replay_sim import simulate_runs
from gazelog.converters.study import convert_study
from gazelog.formats.reader import DatasetReader
from gazelog.simulate.haptic import simulate_haptic


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tmp", type=Path, default=None)
    args = p.parse_args()
    with C.scratch(args.tmp, "bench-replay-") as tmp:
        raw = simulate_haptic(tmp / "raw", scale="paper", seed=args.seed).out
        convert_study(raw / "study.toml", tmp / "ds")
        with DatasetReader(tmp / "ds") as ds:
            scene = session_scene(ds, ds.sessions[0].id)
            trials = read_replay_trials(ds, scene)
        t0 = time.perf_counter()
        robot = build_robot(scene)
        build = time.perf_counter() - t0
        recorded = sum((t.samples.t_ns[-1] - t.samples.t_ns[0]) / 1e9 for t in trials)
        t0 = time.perf_counter()
        _, runs = run_replay(trials, robot, sweeps=False)
        kin = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_replay(trials, robot, sweeps=True)
        sweeps = time.perf_counter() - t0
        _, sim = simulate_runs(robot, runs)
    rows = [
        ["robot model (IK + 256 trajectories)", C.fmt_s(build), "-", "-", "-", C.verdict(None)],
        [
            f"kinematic replay, {len(trials)} reaches × 3",
            C.fmt_s(kin),
            "≤ 2 s",
            f"{recorded:.0f} s recorded",
            C.fmt_ratio(recorded / kin),
            C.verdict(kin <= 2.0),
        ],
        [
            "replay with the λd and α sweeps",
            C.fmt_s(sweeps),
            "≤ 30 s",
            f"{recorded:.0f} s recorded",
            C.fmt_ratio(recorded / sweeps),
            C.verdict(sweeps <= 30.0),
        ],
        [
            f"MuJoCo, {sim.runs} timelines",
            C.fmt_s(sim.wall_s),
            "≥ 20× real time",
            f"{sim.simulated_s:.0f} s simulated",
            C.fmt_ratio(sim.real_time_factor),
            C.verdict(sim.real_time_factor >= 20.0),
        ],
    ]
    C.print_table("strategy replay (paper 001), 2 cores", ["run", "wall", "target", "baseline", "speedup", ""], rows)


if __name__ == "__main__":
    C.run(main)

"""``gazelog analyze replay``: paper 001's strategy replay on a haptic dataset, into one folder.

Reads the scene and the reach trials (:mod:`gazelog.analysis.replay`), builds the UR5 and its
trajectory library (:mod:`gazelog.analysis.haptic_robot`), replays every trial through the
three strategies and the λd / α sweeps, optionally executes the main runs in MuJoCo
(``robot="sim"``, :mod:`gazelog.analysis.replay_sim`), and writes the paper's tables with
its numbers beside ours, the ANOVA and Tukey tests, the findings, the figures (PNG and SVG)
and ``summary.md``. The folder is built under a temporary name and renamed into place.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from gazelog.analysis import replay_figures as G
from gazelog.analysis import replay_stats as S
from gazelog.analysis.finding import Finding
from gazelog.analysis.haptic_robot import HapticRobot, build_robot
from gazelog.analysis.replay import TrialRun, read_replay_trials, run_replay, session_scene
from gazelog.analysis.replay_sim import SimSummary, simulate_runs
from gazelog.atomic import moved_outputs, staged_folder, write_csv
from gazelog.errors import InvalidDataError, UsageError
from gazelog.formats.reader import DatasetReader
from gazelog.parallel import Progress, no_progress
from gazelog.report import MARKS, markdown_table

ROBOT_MODES = ("kinematic", "sim")
#: Fewer trials than this decide none of the paper's findings (the paper has 38).
MIN_TRIALS = 10


@dataclass(frozen=True)
class ReplayAnalysis:
    out: Path
    dataset: Path
    robot_mode: str
    preemptive: bool
    results: pd.DataFrame
    robot: pd.DataFrame
    table_1: pd.DataFrame | None
    table_2: pd.DataFrame
    table_3: pd.DataFrame
    table_4: pd.DataFrame
    anova: pd.DataFrame
    tukey: pd.DataFrame
    reductions: pd.DataFrame
    findings: tuple[Finding, ...]
    sim: SimSummary | None
    figures: dict[str, tuple[Path, Path]] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)


def robot_table(robot: HapticRobot) -> pd.DataFrame:
    """The trajectory library: pairs, durations, the colliding pairs, the speed against the limits."""
    lib = robot.library
    d = np.array([t.duration_s for (a, _), t in lib.trajectories.items() if a != "ready"])
    rows = [
        ("goals", len(robot.goals)),
        ("trajectories (ordered pairs + from ready)", len(lib.trajectories)),
        ("duration min (s)", float(d.min())),
        ("duration median (s)", float(np.median(d))),
        ("duration max (s)", float(d.max())),
        ("peak joint speed / limit", lib.max_joint_speed_ratio()),
        ("pairs crossing the safety plane or the table", len(lib.collisions)),
    ]
    return pd.DataFrame(rows, columns=["quantity", "value"])


def _timeline_figure(runs: Sequence[TrialRun], robot: HapticRobot, out: Path) -> tuple[Path, Path] | None:
    """Figs. 10-12 for the first P1 -> P16 trial (the paper's example), else the first trial."""
    if not runs:
        return None
    pick = next((r.trial for r in runs if (r.trial.start, r.trial.desired) == ("P1", "P16")), runs[0].trial)
    mine = [r for r in runs if r.trial is pick]
    scene = robot.scene
    seen = {pick.start, pick.desired} | {d for r in mine for _, d in r.detections if d is not None}
    ids = [t for t in scene.target_ids if t in seen]
    pos = scene.targets_m[[scene.index(t) for t in ids]]
    t_s = (pick.samples.t_ns - pick.start_ns) / 1e9
    dist = np.linalg.norm(pick.samples.hand_m[:, None, :] - pos[None, :, :], axis=2)
    detections = {r.strategy: [(t, d) for t, d in r.detections if d is not None] for r in mine}
    segments = {r.strategy: [(s.start_s, s.stop_s, s.origin, s.goal) for s in r.timeline.segments] for r in mine}
    return G.fig_timeline(t_s, dist, ids, detections, segments, pick.start, pick.desired, out)


def _decided(found: list[Finding], results: pd.DataFrame) -> list[Finding]:
    """No finding is decided on fewer than :data:`MIN_TRIALS` trials (the small demo study has 4)."""
    n = results[results["sweep"] == "main"]["trial_id"].nunique()
    if n >= MIN_TRIALS:
        return found
    why = f"; too few trials to tell ({n}; at least {MIN_TRIALS} needed)"
    return [f.undecided(why) for f in found]



def render_setup(robot: HapticRobot, out: Path) -> Path | None:
    """A picture of the setup (the UR5 holding the prop at the last target), or None without OpenGL."""
    from gazelog.analysis.ur5_sim import Ur5Sim

    with Ur5Sim(robot.mujoco_setup()) as sim:
        return sim.render_png(out / "setup.png", robot.goals[robot.scene.target_ids[-1]], width=640, height=480)


def analyze(
    dataset: Path,
    out: Path,
    *,
    robot_mode: str,
    preemptive: bool,
    sessions: Sequence[str] | None,
    progress: Progress,
    render: bool = False,
) -> ReplayAnalysis:
    with DatasetReader(dataset) as ds:
        infos = [s for s in ds.sessions if sessions is None or s.id in sessions]
        if not infos:
            raise InvalidDataError(f"dataset {dataset}", found="no session", expected="a haptic session")
        scene = session_scene(ds, infos[0].id)
        trials = read_replay_trials(ds, scene, [s.id for s in infos])
    if not trials:
        raise InvalidDataError(f"dataset {dataset}", found="no reach trial", expected="reach trials (<p>/trials)")
    robot = build_robot(scene)
    results, runs = run_replay(
        trials, robot, preemptive=preemptive, progress=lambda k, n: progress("replay strategies", k, n)
    )
    sim = None
    files: dict[str, Path] = {}
    if robot_mode == "sim":
        frame, sim = simulate_runs(robot, runs, progress=lambda k, n: progress("simulate the UR5", k, n))
        files["sim"] = write_csv(frame, out / "sim_tracking.csv")
    has_example = bool(((results["start"] == "P1") & (results["desired"] == "P16")).any())
    t1 = S.table_1(results) if has_example else None
    tables = {
        "results": results,
        "robot": robot_table(robot),
        "table_2": S.table_2(results),
        "table_3": S.table_3(results),
        "table_4": S.table_4(results),
        "anova": S.anova_table(results),
        "tukey": S.tukey_table(results),
        "reductions": S.reductions(results),
    }
    if t1 is not None:
        tables["table_1"] = t1
    for name, frame in tables.items():
        files[name] = write_csv(frame, out / f"{name}.csv")
    found = _decided(S.findings(results), results)
    files["findings"] = write_csv(
        pd.DataFrame([{"key": f.key, "paper": f.statement, "holds": f.holds, "ours": f.detail} for f in found]),
        out / "findings.csv",
    )
    figures = {
        "strategies": G.fig_strategies(results, out),
        "lambda_d": G.fig_lambda(results, out),
        "alpha": G.fig_alpha(results, out),
    }
    timeline = _timeline_figure(runs, robot, out)
    if timeline is not None:
        figures["timeline"] = timeline
    if render and (picture := render_setup(robot, out)) is not None:
        files["setup"] = picture
    result = ReplayAnalysis(
        out=out,
        dataset=dataset,
        robot_mode=robot_mode,
        preemptive=preemptive,
        results=results,
        robot=tables["robot"],
        table_1=t1,
        table_2=tables["table_2"],
        table_3=tables["table_3"],
        table_4=tables["table_4"],
        anova=tables["anova"],
        tukey=tables["tukey"],
        reductions=tables["reductions"],
        findings=tuple(found),
        sim=sim,
        figures=figures,
        files=files,
    )
    (out / "summary.md").write_text(summary_markdown(result), encoding="utf-8")
    files["summary"] = out / "summary.md"
    return result


def analyze_replay(
    dataset: str | Path,
    out: str | Path,
    *,
    robot: str = "kinematic",
    preemptive: bool = False,
    sessions: Sequence[str] | None = None,
    overwrite: bool = False,
    render: bool = False,
    progress: Progress = no_progress,
) -> ReplayAnalysis:
    """Run the replay on ``dataset`` into the folder ``out`` (absent or empty unless ``overwrite``);
    ``render`` also draws the setup to ``setup.png`` (offscreen OpenGL: ``MUJOCO_GL=egl``)."""
    if robot not in ROBOT_MODES:
        raise UsageError(f"robot must be one of {list(ROBOT_MODES)}, got {robot!r}")
    out = Path(out)
    with staged_folder(out, overwrite=overwrite) as staging:
        result = analyze(
            Path(dataset),
            staging,
            robot_mode=robot,
            preemptive=preemptive,
            sessions=sessions,
            progress=progress,
            render=render,
        )

    return moved_outputs(result, staging, out)


def summary_markdown(a: ReplayAnalysis) -> str:
    parts = ["# Strategy replay against a simulated UR5 (paper 001)\n"]
    n = a.results[a.results["sweep"] == "main"]["trial_id"].nunique()
    rule = "preemptive" if a.preemptive else "a new goal only once a trajectory has finished"
    parts.append(f"- **dataset**: {a.dataset}\n- **trials**: {n}\n- **robot**: {a.robot_mode}, {rule}")
    if a.table_1 is not None:
        parts += ["\n## Table 1: the P1 → P16 trajectory\n", markdown_table(a.table_1, "{:.2f}")]
    parts += ["\n## Table 2: all trajectories (mean, std)\n", markdown_table(a.table_2, "{:.2f}")]
    parts += ["\n## Table 3: strategy 3 per λd\n", markdown_table(a.table_3, "{:.2f}")]
    parts += ["\n## Table 4: strategy 3 per α\n", markdown_table(a.table_4, "{:.2f}")]
    parts += ["\n## One-way ANOVA\n", markdown_table(a.anova, "{:.4g}")]
    parts += ["\n## Strategy 3 against strategy 1\n", markdown_table(a.reductions, "{:.1f}")]
    parts += ["\n## The robot\n", markdown_table(a.robot, "{:.3g}")]
    if a.sim is not None:
        s = a.sim
        parts.append(
            f"\n## MuJoCo\n\n{s.runs} runs, {s.simulated_s:.0f} s simulated in {s.wall_s:.1f} s "
            f"({s.real_time_factor:.0f}× real time); largest deviation from the plan {s.max_joint_error_deg:.3f}° "
            f"(joints), {s.max_ball_error_mm:.2f} mm (ball); ball to target at the end {s.median_final_error_mm:.3f} "
            f"mm median, {s.max_final_error_mm:.3f} mm max; contacts: {', '.join(s.contacts) or 'none'}\n"
        )
    parts.append("\n## The paper's findings on these data\n")
    parts += [f"- {MARKS[f.holds]} {f.statement}: {f.detail}" for f in a.findings]
    parts.append("\n## Figures\n")
    parts += [f"- [{k}]({png.name}) ([SVG]({svg.name}))" for k, (png, svg) in a.figures.items()]
    return "\n".join(parts) + "\n"

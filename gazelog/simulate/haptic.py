"""``gazelog simulate haptic``: the haptic study of paper 001 as the headset would have logged it.

Output (documented in ``docs/haptic-simulation.md``)::

    RAW/study.toml
    RAW/scene/targets.json                              the balls, the robot base, the safety plane
    RAW/sessions/<session>/vr/<participant>_vive_pro_eye.csv   the 90 Hz headset log
    RAW/truth/study.json, RAW/truth/<session>/...       ground truth

One session per participant; sessions run in parallel processes, each from its own seed
streams, so the output does not depend on the number of jobs.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog import __version__
from gazelog import studyfile as sf
from gazelog.errors import UsageError
from gazelog.simulate import haptic_layout as layout
from gazelog.simulate import vr_log as V
from gazelog.simulate.clocks import TrueClock
from gazelog.simulate.haptic_motion import SessionMotion, SessionPlan, draw_participant, plan_session, synthesize
from gazelog.simulate.runner import Progress, Scale, no_progress, output_folder, run_parallel
from gazelog.simulate.truth import vector_columns, write_json, write_table
from gazelog.timebase import NS_PER_MS, NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: The study ran at LS2N, Nantes.
TIME_ZONE = "Europe/Paris"
LOG_RATE_HZ = 90.0
#: Local start of the first session; later sessions follow every 45 minutes (plus up to 10).
STUDY_START_LOCAL = datetime(2021, 11, 16, 9, 30, tzinfo=ZoneInfo(TIME_ZONE))
#: The log starts this long after the session's simulated motion and ends as long before its end.
LOG_MARGIN_S = 0.5
#: ``small``: two long, one medium and one short trajectory.
SMALL_TRAJECTORIES = ("P1-P16", "P7-P16", "P1-P13", "P13-P16")
PAPER_PARTICIPANTS = 3
#: At ``paper`` scale one participant (drawn from the seed) skips one trajectory of each length: 14 + 14 + 11 = 39.
PAPER_SKIPPED_PER_CLASS = 1


@dataclass(frozen=True)
class SessionSpec:
    """One participant's session: picklable, everything a worker process needs."""

    session_id: str
    participant_index: int
    trajectories: tuple[str, ...]
    start_ns: int
    seed: int
    root: str = ""

    @property
    def participant(self) -> str:
        return f"p{self.participant_index + 1}"

    @property
    def log_path(self) -> str:
        return f"sessions/{self.session_id}/vr/{self.participant}_vive_pro_eye.csv"

    @property
    def clock_id(self) -> str:
        """The PC clock of the log's ``time(100ns)``, the source's clock."""
        return f"{self.participant}/vive"

    @property
    def device_clock_id(self) -> str:
        """SRanipal's device clock of ``time_stamp(ms)``."""
        return f"{self.participant}/vive/sranipal"


@dataclass(frozen=True)
class SessionSummary:
    session_id: str
    participant: str
    frames: int
    trials: int


@dataclass(frozen=True)
class HapticResult:
    out: Path
    sessions: tuple[str, ...]
    participants: tuple[str, ...]
    #: Trajectories run (one trial each), over all sessions.
    trajectories: int
    #: Headset log rows, over all sessions.
    frames: int

    @property
    def trials(self) -> int:
        return self.trajectories


def start_label(index: int) -> str:
    return f"T{index:02d}_start"


def stop_label(index: int) -> str:
    return f"T{index:02d}_stop"


def plan_study(scale: Scale, seed: int) -> tuple[SessionSpec, ...]:
    """The sessions: who does which trajectories, in which order, and when."""
    rng = np.random.default_rng([seed, 7])
    all_names = [t.name for t in layout.TRAJECTORIES]
    if scale is Scale.SMALL:
        per_participant = [list(SMALL_TRAJECTORIES)]
    else:
        short = int(rng.integers(PAPER_PARTICIPANTS))
        skipped: set[str] = set()
        for length in layout.LengthClass:
            pool = [t.name for t in layout.TRAJECTORIES if t.length is length and t.name != "P1-P16"]
            skipped |= {str(x) for x in rng.choice(pool, size=PAPER_SKIPPED_PER_CLASS, replace=False)}
        per_participant = [[n for n in all_names if i != short or n not in skipped] for i in range(PAPER_PARTICIPANTS)]
    base_ns = int(STUDY_START_LOCAL.timestamp()) * NS_PER_S
    specs = []
    for i, names in enumerate(per_participant):
        order = np.random.default_rng([seed, i, 4]).permutation(len(names))
        start = base_ns + i * 2700 * NS_PER_S + int(rng.integers(0, 600 * NS_PER_S))
        specs.append(SessionSpec(f"haptic_p{i + 1}", i, tuple(names[k] for k in order), start, seed))
    return tuple(specs)


def _clocks(spec: SessionSpec, rng: np.random.Generator, first_frame_ns: int) -> tuple[TrueClock, TrueClock, int]:
    """The PC clock (off by 20 ms - 3 s, 10-50 ppm) and SRanipal's (arbitrary epoch, 20-80 ppm)."""
    sign = 1 if rng.random() < 0.5 else -1
    error_ns = sign * int(rng.uniform(0.02, 3.0) * NS_PER_S)
    pc = TrueClock(
        spec.clock_id,
        ref_epoch_ns=spec.start_ns,
        device_epoch_ns=spec.start_ns + error_ns,
        drift_ppm=float(rng.choice([-1.0, 1.0]) * rng.uniform(10.0, 50.0)),
        description=f"the headset PC's clock: time(100ns) read as local time in {TIME_ZONE}, as UTC ns",
    )
    uptime_ms = int(rng.integers(43_200_000, 3_456_000_000))
    device_first = int(V.wrap_int32(uptime_ms)) * NS_PER_MS + int(rng.integers(0, NS_PER_MS))
    dev = TrueClock(
        spec.device_clock_id,
        ref_epoch_ns=first_frame_ns,
        device_epoch_ns=device_first,
        drift_ppm=float(rng.choice([-1.0, 1.0]) * rng.uniform(20.0, 80.0)),
        description="SRanipal's device clock: time_stamp(ms) * 1e6, unwrapped forward from the first row",
    )
    return pc, dev, uptime_ms


def _at(motion: SessionMotion, values: FloatArray, t_ns: IntArray) -> FloatArray:
    x = (t_ns - motion.t_ns[0]).astype(np.float64)
    xs = (motion.t_ns - motion.t_ns[0]).astype(np.float64)
    return np.stack([np.interp(x, xs, values[:, k]) for k in range(values.shape[1])], axis=1)


def _blink_phase(plan: SessionPlan, t_s: FloatArray) -> FloatArray:
    phase = np.full(len(t_s), np.nan)
    for a, b in plan.blinks:
        m = (t_s >= a) & (t_s < b)
        phase[m] = (t_s[m] - a) / (b - a)
    return phase


def _noisy_pose(
    rng: np.random.Generator, p: FloatArray, q: FloatArray, sigma_m: float, sigma_deg: float
) -> tuple[FloatArray, FloatArray]:
    n = len(p)
    noise = Rotation.from_rotvec(rng.normal(0.0, np.radians(sigma_deg), (n, 3)))
    q_out = np.asarray((noise * Rotation.from_quat(q)).as_quat(), dtype=np.float64)
    return p + rng.normal(0.0, sigma_m, (n, 3)), q_out


def _run_session(spec: SessionSpec) -> SessionSummary:
    root = Path(spec.root)
    who = draw_participant(spec.seed, spec.participant_index)
    plan = plan_session(who, tuple(layout.trajectory(n) for n in spec.trajectories), spec.seed)
    motion = synthesize(plan, spec.start_ns, spec.seed)
    rng = np.random.default_rng([spec.seed, spec.participant_index, 3])
    first_ref = spec.start_ns + int(LOG_MARGIN_S * NS_PER_S)
    pc, dev, uptime_ms = _clocks(spec, rng, first_ref)
    n = int((plan.duration_s - 2 * LOG_MARGIN_S) * LOG_RATE_HZ)
    dev_ns = dev.device_epoch_ns + np.rint(np.arange(n) * (NS_PER_S / LOG_RATE_HZ)).astype(np.int64)
    t_ref = dev.to_reference(dev_ns)
    t_s = (t_ref - spec.start_ns).astype(np.float64) / NS_PER_S
    latency_ns = (300_000 + np.minimum(rng.exponential(600_000.0, n), 3_700_000)).astype(np.int64)
    pc_ns = pc.to_device(t_ref + latency_ns)

    head_p, head_q = motion.head.at(t_ref)
    hand_p, hand_q = motion.hand.at(t_ref)
    gaze_pt = _at(motion, motion.gaze_point_m, t_ref)
    hmd = np.asarray(layout.HMD_IN_HEAD_M)  # the eyes sit at -HMD_IN_HEAD_M from the headset, +-IPD/2 sideways
    half = who.ipd_mm / 2000.0
    tracker = V.EyeTracker(
        bias_deg=who.calibration_bias_deg,
        noise_deg=who.gaze_noise_deg,
        origin_shift_mm=who.eye_offset_mm,
        pupil_mm=who.pupil_mm,
        eyes_in_hmd_m=((-hmd[0], half, -hmd[2]), (-hmd[0], -half, -hmd[2])),
    )
    eyes = V.eye_columns(
        tracker, head_p_m=head_p, head_q_xyzw=head_q, gaze_point_m=gaze_pt, blink_phase=_blink_phase(plan, t_s), rng=rng
    )
    cols: dict[str, npt.ArrayLike] = dict(eyes)
    cols["time(100ns)"] = V.dotnet_ticks(pc_ns, TIME_ZONE)
    cols["time_stamp(ms)"] = V.wrap_int32(dev_ns // NS_PER_MS)
    cols["time(UnityVideoPlayer)"] = np.zeros(n)
    frame0 = int(rng.integers(1_000, 500_000))
    cols["frame"] = frame0 + np.arange(n)
    for c in ("frown_L", "frown_R", "squeeze_L", "squeeze_R", "wide_L", "wide_R", "distance_C(mm)"):
        cols[c] = np.zeros(n)
    cols["gaze_sensitive"] = np.full(n, 0.007)
    cols["distance_valid_C"] = np.zeros(n, dtype=bool)
    cols["track_imp_cnt"] = np.zeros(n, dtype=np.int64)
    # Tracking noise: 0.2 mm / 0.03 deg for the headset, 0.4 mm / 0.1 deg for the hand tracker.
    bodies = (("helmet", head_p, head_q, 0.0002, 0.03), ("tracker", hand_p, hand_q, 0.0004, 0.1))
    for name, p, q, sig_m, sig_deg in bodies:
        pu, eu = V.canonical_to_unity_pose(*_noisy_pose(rng, p, q, sig_m, sig_deg))
        for k, ax in enumerate("xyz"):
            cols[f"{name}_pos_{ax}"] = pu[:, k]
            cols[f"{name}_rot_{ax}"] = np.round(eu[:, k], 4) % 360.0  # as logged: 359.99996 is 0.0000
    trial = np.zeros(n, dtype=np.int64)
    event = np.full(n, "", dtype=object)
    for tr in plan.trials:
        idx = np.flatnonzero((t_s >= tr.t_start_s) & (t_s < tr.t_stop_s))
        trial[idx] = tr.index
        event[idx[0]], event[idx[-1]] = start_label(tr.index), stop_label(tr.index)
    cols["trial"], cols["trial_event"] = trial, event
    V.write_vr_log(root / spec.log_path, cols)
    _write_truth(spec, plan, motion, root / "truth" / spec.session_id)
    frames = {
        "frame": cols["frame"],
        "t_ns": t_ref,
        "pc_ns": pc_ns,
        "sranipal_ns": dev_ns,
        "log_latency_ns": latency_ns,
    }
    write_table(
        root / "truth" / spec.session_id / "frames.parquet",
        {**frames, "trial": trial},
        description="one row per headset log row: the true instant of its data (t_ns), the PC clock's reading "
        "as UTC ns (pc_ns, t_ns + log_latency_ns on the PC clock) and SRanipal's device time (sranipal_ns)",
    )
    anchors = {
        spec.clock_id: {
            "time_zone": TIME_ZONE,
            "pc_clock_error_ns": pc.device_epoch_ns - pc.ref_epoch_ns,
            "session_start_ns": spec.start_ns,
        },
        spec.device_clock_id: {
            "uptime_ms_at_first_row": uptime_ms,
            "first_time_stamp_ms": int(V.wrap_int32(uptime_ms)),
        },
    }
    pad = 3600 * NS_PER_S
    lo, hi = int(motion.t_ns[0]) - pad, int(motion.t_ns[-1]) + pad
    write_json(
        root / "truth" / spec.session_id / "clocks.json",
        {
            "reference": "unix_ns",
            "clocks": {c.clock_id: c.clock_model(lo, hi).to_json() for c in (pc, dev)},
            "anchors": anchors,
        },
    )
    return SessionSummary(spec.session_id, spec.participant, n, len(plan.trials))


def _write_truth(spec: SessionSpec, plan: SessionPlan, motion: SessionMotion, truth: Path) -> None:
    ns = spec.start_ns

    def at(t_s: float) -> int:
        return ns + round(t_s * NS_PER_S)

    tr = plan.trials
    write_table(
        truth / "trials.parquet",
        {
            "trial": [t.index for t in tr],
            "trajectory": [t.trajectory.name for t in tr],
            "length": [t.trajectory.length.value for t in tr],
            "participant": [spec.participant] * len(tr),
            "start_target": [t.trajectory.start for t in tr],
            "target": [t.trajectory.target for t in tr],
            "start_ns": np.array([at(t.t_start_s) for t in tr], dtype=np.int64),
            "stop_ns": np.array([at(t.t_stop_s) for t in tr], dtype=np.int64),
            "gaze_arrival_ns": np.array([at(t.gaze_arrival_s) for t in tr], dtype=np.int64),
            "hand_onset_ns": np.array([at(t.hand_onset_s) for t in tr], dtype=np.int64),
            "hand_arrival_ns": np.array([at(t.hand_arrival_s) for t in tr], dtype=np.int64),
            "gaze_lead_s": np.array([t.lead_s for t in tr]),
            "distractors": [" ".join(t.distractors) for t in tr],
            "start_label": [start_label(t.index) for t in tr],
            "stop_label": [stop_label(t.index) for t in tr],
        },
        description="one row per trajectory (trial): the intended target, the start ball, and when the gaze "
        "reached the target, the hand started moving and the hand arrived; [start_ns, stop_ns) is the trial",
    )
    fx = plan.fixations
    write_table(
        truth / "fixations.parquet",
        {
            "start_ns": np.array([at(f.t_on_s) for f in fx], dtype=np.int64),
            "stop_ns": np.array([at(f.t_off_s) for f in fx], dtype=np.int64),
            "target": [f.target for f in fx],
            **vector_columns("point", np.array([f.point_m for f in fx])),
        },
        description="true fixations: the ball looked at and the spot on it (world frame); saccades fill the gaps",
    )
    m = motion
    write_table(
        truth / "motion.parquet",
        {
            "t_ns": m.t_ns,
            **vector_columns("hand", m.hand.p_m),
            **vector_columns("hand_q", m.hand.q_xyzw, "xyzw", ""),
            **vector_columns("head", m.head.p_m),
            **vector_columns("head_q", m.head.q_xyzw, "xyzw", ""),
            **vector_columns("eyes", m.eyes_m),
            **vector_columns("gaze_point", m.gaze_point_m),
            **vector_columns("gaze_dir", m.gaze_dir, "xyz", ""),
            "fixated": m.fixated,
            "blink": m.blink,
        },
        description="240 Hz true motion in the world frame: hand tracker and headset poses (body axes X forward, "
        "Y left, Z up), the eyes' midpoint, the point of regard, the unit gaze direction, the ball fixated "
        "(1-16, 0 in saccades) and blinks",
    )


def _study_file(specs: tuple[SessionSpec, ...], scale: Scale, seed: int) -> sf.StudyFile:
    sessions = []
    for spec in specs:
        trials = tuple(
            sf.Trial(
                index=i + 1,
                action=sf.Action.REACH,
                participant=spec.participant,
                condition=layout.trajectory(name).length.value,
                start_target=layout.trajectory(name).start,
                target=layout.trajectory(name).target,
                start_label=start_label(i + 1),
                stop_label=stop_label(i + 1),
            )
            for i, name in enumerate(spec.trajectories)
        )
        bodies = (
            sf.RigidBody("helmet", sf.BodyRole.HEAD, spec.participant),
            sf.RigidBody("tracker", sf.BodyRole.HAND, spec.participant),
        )
        source = sf.Source(sf.SourceKind.VR, spec.log_path, spec.clock_id, spec.participant, bodies)
        sessions.append(
            sf.Session(
                spec.session_id,
                (spec.participant,),
                (source,),
                trials,
                {"device": "HTC Vive Pro Eye (SRanipal) + Vive tracker", "log_rate_hz": LOG_RATE_HZ},
            )
        )
    return sf.StudyFile(
        study=sf.StudyInfo(
            id="haptic-sim",
            kind=sf.StudyKind.HAPTIC,
            name="Simulated haptic study (reach and grab with an encountered-type haptic UR5)",
            time_zone=TIME_ZONE,
            description="Seated reaches between 16 virtual balls with an HTC Vive Pro Eye and a hand tracker.",
            paper="Improving Haptic Response for Contextual Human Robot Interaction (paper 001)",
            scene="scene/targets.json",
            truth="truth",
            generator=sf.GeneratorInfo("gazelog simulate haptic", __version__, seed, scale.value),
        ),
        participants=tuple(sf.Participant(s.participant, sf.Handedness.RIGHT) for s in specs),
        sessions=tuple(sessions),
    )


def simulate_haptic(
    out: Path,
    *,
    scale: str = "small",
    seed: int = 0,
    overwrite: bool = False,
    jobs: int | None = None,
    progress: Progress = no_progress,
) -> HapticResult:
    """Simulate the haptic study into ``out`` (absent or empty, unless ``overwrite``)."""
    sc = Scale.parse(scale)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UsageError(f"seed must be a non-negative integer, got {seed!r}")
    if jobs is not None and jobs < 1:
        raise UsageError(f"jobs must be at least 1, got {jobs}")
    specs = plan_study(sc, seed)
    out = Path(out)
    with output_folder(out, overwrite=overwrite) as staging:
        work = [
            SessionSpec(s.session_id, s.participant_index, s.trajectories, s.start_ns, seed, str(staging))
            for s in specs
        ]
        summaries = run_parallel(_run_session, work, jobs=jobs, progress=progress, stage="simulate haptic sessions")
        layout.write_scene(staging / "scene" / "targets.json")
        write_json(
            staging / "truth" / "study.json",
            {
                "generator": {"name": "gazelog simulate haptic", "version": __version__},
                "seed": seed,
                "scale": sc.value,
                "time_zone": TIME_ZONE,
                "log_rate_hz": LOG_RATE_HZ,
                "participants": [draw_participant(seed, s.participant_index).to_json() for s in specs],
                "sessions": [
                    {
                        "id": s.session_id,
                        "participant": s.participant,
                        "start_ns": s.start_ns,
                        "trajectories": list(s.trajectories),
                        "log": s.log_path,
                    }
                    for s in specs
                ],
            },
        )
        sf.write_study_file(staging / "study.toml", _study_file(specs, sc, seed))
    return HapticResult(
        out=out,
        sessions=tuple(s.session_id for s in specs),
        participants=tuple(s.participant for s in specs),
        trajectories=sum(s.trials for s in summaries),
        frames=sum(s.frames for s in summaries),
    )

"""One handover session, simulated end to end in memory: motion, gaze, heads, cameras and clocks.

Everything is a deterministic function of the session plan (its seed) and the parameters, so
the processes that write a session's files (one per Pupil recording, one for the motion
capture and the truth) each recompute it and agree exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from zoneinfo import ZoneInfo

import numpy as np
import numpy.typing as npt

from gazelog.frames import canonical_hemisphere
from gazelog.simulate import head_eyes as H
from gazelog.simulate.clocks import TrueClock
from gazelog.simulate.gaze_model import GazeTruth, gaze_points, simulate_gaze
from gazelog.simulate.handover_motion import SessionMotion, build_motion
from gazelog.simulate.params import MOCAP_RATE_HZ, HandoverParams
from gazelog.simulate.plan import SessionPlan
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

TIME_ZONE = "Europe/Lisbon"
#: Pair k is recorded on day k from this date (a Monday in May: summer time, UTC+1 in Lisbon).
FIRST_DAY = (2026, 5, 11)
SESSION_SPACING_MIN = 15


@dataclass(frozen=True)
class PupilClockTruth:
    clock: TrueClock
    #: What info.player.json records: the system clock (true time + its error) and Pupil time at start.
    start_time_system_s: float
    start_time_synced_s: float
    system_error_ns: int


@dataclass(frozen=True)
class MotiveClockTruth:
    clock: TrueClock
    take_start_ns: int
    n_frames: int
    capture_start_local: datetime
    pc_error_ns: int


@dataclass(frozen=True)
class ParticipantSim:
    gaze: GazeTruth
    gaze_point_m: FloatArray
    heads_q_xyzw: FloatArray
    eyes_m: FloatArray
    eye_dir_head: FloatArray
    mount: H.CameraMount
    calibration_error_rotvec: FloatArray
    pupil: PupilClockTruth


@dataclass(frozen=True)
class SessionSim:
    plan: SessionPlan
    motion: SessionMotion
    participants: tuple[ParticipantSim, ParticipantSim]
    motive: MotiveClockTruth
    start_ns: int
    stop_ns: int


def session_start_ns(plan: SessionPlan) -> int:
    """The true start of a session's Pupil recordings (Unix ns)."""
    y, m, d = FIRST_DAY
    local = datetime(y, m, d, 10, 0, tzinfo=ZoneInfo(TIME_ZONE)) + timedelta(
        days=plan.pair - 1, minutes=SESSION_SPACING_MIN * (plan.repetition - 1)
    )
    return int(local.timestamp()) * NS_PER_S


def _rng(plan: SessionPlan, stream: int) -> np.random.Generator:
    return np.random.default_rng([plan.seed, stream])


def simulate_session(plan: SessionPlan, params: HandoverParams) -> SessionSim:
    start = session_start_ns(plan)
    cp = params.clocks
    crng = _rng(plan, 10)
    lead = int(crng.uniform(*cp.motive_lead_s) * NS_PER_S)
    tail = int(crng.uniform(*cp.motive_tail_s) * NS_PER_S)
    motion = build_motion(plan, params, _rng(plan, 1), start, pad_before_ns=lead, pad_after_ns=tail)
    rec_start, rec_stop = motion.recording_ns
    gazes = [simulate_gaze(w, motion, params, _rng(plan, 2 + w)) for w in (0, 1)]
    # First pass: faces placed with resting headings, to turn the heads; second pass: the
    # true points of regard with the heads' real orientations.
    rough = [gaze_points(gazes[w], w, motion, None) for w in (0, 1)]
    heads_q = np.stack(
        [H.head_orientation(w, motion.heads_base_m[:, w], rough[w], params.motion, _rng(plan, 4 + w)) for w in (0, 1)],
        axis=1,
    )
    heads_q = np.stack([canonical_hemisphere(heads_q[:, w]) for w in (0, 1)], axis=1)
    participants = []
    for w in (0, 1):
        prng = _rng(plan, 6 + w)
        g = gaze_points(gazes[w], w, motion, heads_q)
        eyes = H.eye_positions(motion.heads_base_m[:, w], heads_q[:, w])
        dirs = H.eye_directions_head(heads_q[:, w], eyes, g)
        mount = H.CameraMount.sample(params.mount, prng)
        err_deg = prng.uniform(*params.gaze.calibration_error_deg)
        axis = prng.normal(size=3)
        axis -= axis[2] * np.array([0.0, 0.0, 1.0])  # error lies in the image plane (about x and y of the camera)
        rotvec = np.radians(err_deg) * axis / np.linalg.norm(axis)
        clock = TrueClock(
            f"p{2 * plan.pair - 1 + w}/pupil",
            ref_epoch_ns=rec_start,
            device_epoch_ns=int(prng.uniform(*cp.pupil_epoch_s) * NS_PER_S),
            drift_ppm=float(prng.uniform(*cp.pupil_drift_ppm)),
            description="Pupil Capture time (the eye and world cameras' monotonic clock)",
        )
        sys_err = int(prng.normal(0.0, cp.pupil_system_error_ms_sd) * 1e6)
        synced = float(clock.to_device_s([rec_start])[0])
        pupil = PupilClockTruth(clock, (rec_start + sys_err) / NS_PER_S, synced, sys_err)
        participants.append(ParticipantSim(gazes[w], g, heads_q[:, w], eyes, dirs, mount, rotvec, pupil))
    take_start = rec_start - lead
    mclock = TrueClock(
        "motive",
        ref_epoch_ns=take_start,
        device_epoch_ns=0,
        drift_ppm=float(crng.uniform(*cp.motive_drift_ppm)),
        description="OptiTrack Motive frame clock: frame k at k / 120 s after the take start",
    )
    n_frames = int((rec_stop + tail - take_start) * MOCAP_RATE_HZ // NS_PER_S)
    pc_err = int(crng.uniform(*cp.motive_pc_error_s) * NS_PER_S)
    local = datetime.fromtimestamp((take_start + pc_err) / NS_PER_S, ZoneInfo(TIME_ZONE)).replace(tzinfo=None)
    local = local.replace(microsecond=local.microsecond // 1000 * 1000)
    motive = MotiveClockTruth(mclock, take_start, n_frames, local, pc_err)
    return SessionSim(plan, motion, (participants[0], participants[1]), motive, rec_start, rec_stop)


def interp_rows(grid: IntArray, values: npt.NDArray[np.float64], t_ns: npt.ArrayLike) -> FloatArray:
    """Linear interpolation of ``values`` (n, ...) sampled on ``grid`` at times ``t_ns`` (clamped)."""
    t = np.clip(np.asarray(t_ns, dtype=np.int64), grid[0], grid[-1])
    i = np.clip(np.searchsorted(grid, t, side="right") - 1, 0, len(grid) - 2)
    f = ((t - grid[i]) / (grid[i + 1] - grid[i])).astype(np.float64)
    f = f.reshape(f.shape + (1,) * (values.ndim - 1))
    out: FloatArray = values[i] * (1.0 - f) + values[i + 1] * f
    return out


def interp_quats(grid: IntArray, q: FloatArray, t_ns: npt.ArrayLike) -> FloatArray:
    """Normalised linear interpolation of continuous-hemisphere quaternions (accurate on a 240 Hz grid)."""
    out = interp_rows(grid, q, t_ns)
    unit: FloatArray = out / np.linalg.norm(out, axis=-1, keepdims=True)
    return unit


def nearest_index(grid: IntArray, t_ns: npt.ArrayLike) -> npt.NDArray[np.intp]:
    t = np.asarray(t_ns, dtype=np.int64)
    i = np.clip(np.searchsorted(grid, t), 1, len(grid) - 1)
    left_closer = (t - grid[i - 1]) <= (grid[i] - t)
    return np.asarray(np.where(left_closer, i - 1, i), dtype=np.intp)

"""What one participant's Pupil Core glasses record in a simulated handover session.

The cameras run on the Pupil clock: eye frames at 60 Hz (eye1 a few ms after eye0), world
frames at 30 Hz with jitter and the odd dropped frame. Gaze is mapped the way Capture does it:
a binocular datum when both eyes' pupils are confident (>= 0.6), else one monocular datum per
eye; its timestamp is the mean of its pupils'. The reported gaze carries the recording's
calibration error and measurement noise; the truth keeps what really happened.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.simulate import scene as S
from gazelog.simulate.camera import WorldCamera
from gazelog.simulate.clocks import TrueClock, ns_to_seconds_exact
from gazelog.simulate.gaze_model import CUES
from gazelog.simulate.handover_session import SessionSim, interp_quats, interp_rows, nearest_index
from gazelog.simulate.head_eyes import camera_poses
from gazelog.simulate.params import GAZE_RATE_HZ, WORLD_RATE_HZ, HandoverParams
from gazelog.simulate.pupil_files import PupilRecording
from gazelog.simulate.scene import SceneState
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

CAPTURE_VERSION = "3.5.1"
#: Experimenter hotkeys of Capture's annotation plugin: one per action, and one for its end.
ANNOTATION_LABELS = {"pick_and_place": "pick_and_place", "handover": "handover", "reception": "reception"}
END_LABEL = "end"


@dataclass(frozen=True)
class PupilSim:
    """A recording's device data plus, index for index, what really happened."""

    recording: PupilRecording
    world_t_ns: IntArray
    world_cue: npt.NDArray[np.int8]
    gaze_t_ns: IntArray
    gaze_cue: npt.NDArray[np.int8]
    gaze_fixation: npt.NDArray[np.int32]
    gaze_blink: npt.NDArray[np.bool_]
    gaze_point_m: FloatArray
    gaze_origin_m: FloatArray
    eye_t_ns: tuple[IntArray, IntArray]
    cam_p_m: FloatArray
    cam_q_xyzw: FloatArray
    annotations_ns: tuple[tuple[int, str], ...]


def _device_frames(
    rng: np.random.Generator, start_dev_ns: int, stop_dev_ns: int, rate_hz: float, jitter_s: float
) -> IntArray:
    n = int((stop_dev_ns - start_dev_ns) * rate_hz // NS_PER_S)
    t = start_dev_ns + np.rint(np.arange(n) * (NS_PER_S / rate_hz) + rng.normal(0.0, jitter_s * 1e9, n))
    return np.asarray(np.sort(t), dtype=np.int64)


def _small_rotations(rng: np.random.Generator, n: int, sd_deg: float) -> Rotation:
    v = rng.normal(0.0, np.radians(sd_deg) / np.sqrt(2.0), size=(n, 3))
    v[:, 2] = 0.0
    return Rotation.from_rotvec(v)


def simulate_pupil(sim: SessionSim, who: int, params: HandoverParams, camera: WorldCamera) -> PupilSim:
    m, ps = sim.motion, sim.participants[who]
    pid = sim.plan.participants[who]
    rng = np.random.default_rng([sim.plan.seed, 20 + who])
    clock = ps.pupil.clock
    cp, gp = params.clocks, params.gaze
    dev0, dev1 = (int(v) for v in clock.to_device([sim.start_ns, sim.stop_ns]))

    world_dev = _device_frames(rng, dev0, dev1, WORLD_RATE_HZ, cp.world_jitter_s)
    world_dev = world_dev[rng.random(len(world_dev)) >= cp.world_drop_probability]
    world_ref = clock.to_reference(world_dev)
    eye0_dev = _device_frames(rng, dev0 + 3_000_000, dev1, GAZE_RATE_HZ, 0.0003)
    eye1_dev = eye0_dev + int(rng.uniform(*cp.eye1_lag_s) * 1e9) + rng.integers(-300_000, 300_000, len(eye0_dev))
    eye_ref = (clock.to_reference(eye0_dev), clock.to_reference(eye1_dev))

    grid = m.t_ns
    blink_f = ps.gaze.blink.astype(np.float64)
    eye_dirs, diam, conf = [], [], []
    base_diam = rng.uniform(3.0, 4.2)
    for e in (0, 1):
        d = interp_rows(grid, ps.eye_dir_head[:, e], eye_ref[e])
        eye_dirs.append(d / np.linalg.norm(d, axis=1, keepdims=True))
        slow = np.convolve(rng.normal(size=len(d) + 120), np.hanning(120) / 12.0, mode="valid")[: len(d)]
        diam.append(base_diam + 0.25 * slow + rng.normal(0.0, 0.03, len(d)))
        in_blink = interp_rows(grid, blink_f, eye_ref[e]) > 0.5
        c = np.where(in_blink, rng.uniform(*gp.confidence_blink, len(d)), rng.uniform(*gp.confidence_open, len(d)))
        conf.append(c)

    # Capture's pairing: binocular when both pupils are confident, else one monocular datum each.
    len(eye0_dev)
    both = (conf[0] >= gp.binocular_confidence) & (conf[1] >= gp.binocular_confidence)
    base = [np.stack([np.flatnonzero(both), np.flatnonzero(both)], axis=1)]
    mono = np.flatnonzero(~both)
    base.append(np.stack([mono, np.full(len(mono), -1)], axis=1))
    base.append(np.stack([np.full(len(mono), -1), mono], axis=1))
    gaze_base = np.concatenate(base).astype(np.int64)
    t0 = np.where(gaze_base[:, 0] >= 0, eye0_dev[np.maximum(gaze_base[:, 0], 0)], 0)
    t1 = np.where(gaze_base[:, 1] >= 0, eye1_dev[np.maximum(gaze_base[:, 1], 0)], 0)
    has0, has1 = gaze_base[:, 0] >= 0, gaze_base[:, 1] >= 0
    gaze_dev = np.where(has0 & has1, (t0 + t1) // 2, np.where(has0, t0, t1))
    # Capture emits a datum when its last pupil arrives: that, not the timestamp, orders gaze.pldata.
    produced = np.maximum(t0, t1) + rng.integers(1_000_000, 6_000_000, len(gaze_dev))
    order = np.argsort(produced, kind="stable")
    gaze_base, gaze_dev = gaze_base[order], gaze_dev[order]
    gaze_ref = clock.to_reference(gaze_dev)

    # True geometry at the gaze instants.
    heads_p = interp_rows(grid, m.heads_base_m[:, who], gaze_ref)
    heads_q = interp_quats(grid, ps.heads_q_xyzw, gaze_ref)
    cam_p, cam_q = camera_poses(heads_p, heads_q, ps.mount)
    g_world = interp_rows(grid, ps.gaze_point_m, gaze_ref)
    r_cam = Rotation.from_quat(cam_q)
    g_cam = r_cam.inv().apply(g_world - cam_p)
    calib = Rotation.from_rotvec(ps.calibration_error_rotvec)
    noise = _small_rotations(rng, len(g_cam), gp.measurement_noise_deg)
    depth = np.clip(1.0 + rng.normal(0.0, gp.depth_error, len(g_cam)), 0.6, 1.6)
    reported = (noise * calib).apply(g_cam) * depth[:, None]
    norm_pos = camera.norm_pos(camera.project(reported))
    mount_r = Rotation.from_quat(ps.mount.q_xyzw)
    eye_head = np.array([[0.0, -S.EYE_HALF_IPD_M, 0.0], [0.0, S.EYE_HALF_IPD_M, 0.0]])
    eye_centres = mount_r.inv().apply(eye_head - ps.mount.p_m) * 1000.0
    normals = np.zeros((len(gaze_dev), 2, 3))
    for e in (0, 1):
        d = interp_rows(grid, ps.eye_dir_head[:, e], gaze_ref)
        normals[:, e] = (noise * calib).apply(mount_r.inv().apply(d / np.linalg.norm(d, axis=1, keepdims=True)))
    gconf = np.where(
        has0[order] & has1[order],
        (conf[0][np.maximum(gaze_base[:, 0], 0)] + conf[1][np.maximum(gaze_base[:, 1], 0)]) / 2,
        np.where(
            gaze_base[:, 0] >= 0, conf[0][np.maximum(gaze_base[:, 0], 0)], conf[1][np.maximum(gaze_base[:, 1], 0)]
        ),
    )

    gi = nearest_index(grid, gaze_ref)
    wi = nearest_index(grid, world_ref)
    annotations, ann_ns = _annotations(sim, who, rng, clock, gp.hotkey_delay_s)
    rec = PupilRecording(
        recording_name=f"{sim.plan.session_id}_{pid}",
        recording_uuid=str(uuid.UUID(bytes=rng.bytes(16), version=4)),
        start_time_system_s=ps.pupil.start_time_system_s,
        start_time_synced_s=ps.pupil.start_time_synced_s,
        duration_s=(dev1 - dev0) / NS_PER_S,
        software_version=CAPTURE_VERSION,
        system_info=f"User: lab, Platform: Linux, Machine: capture-{pid}, Release: 6.1.0-18-amd64, Version: #1 SMP",
        user_info={"name": pid, "session": sim.plan.session_id, "repetition": str(sim.plan.repetition)},
        camera=camera,
        world_t_s=ns_to_seconds_exact(world_dev),
        eye_t_s=(ns_to_seconds_exact(eye0_dev), ns_to_seconds_exact(eye1_dev)),
        eye_dir_head=(eye_dirs[0], eye_dirs[1]),
        pupil_diameter_mm=(diam[0], diam[1]),
        pupil_confidence=(conf[0], conf[1]),
        gaze_t_s=ns_to_seconds_exact(gaze_dev),
        gaze_base=gaze_base,
        gaze_norm_pos=norm_pos,
        gaze_point_3d_mm=reported * 1000.0,
        eye_centers_3d_mm=eye_centres,
        gaze_normals_3d=normals,
        gaze_confidence=gconf,
        notifications=(
            (ns_to_seconds_exact(np.array([dev0]))[0], "recording.started", {"session_name": sim.plan.session_id}),
        ),
        annotations=annotations,
    )
    w_heads_p = interp_rows(grid, m.heads_base_m[:, who], world_ref)
    w_heads_q = interp_quats(grid, ps.heads_q_xyzw, world_ref)
    w_cam_p, w_cam_q = camera_poses(w_heads_p, w_heads_q, ps.mount)
    return PupilSim(
        recording=rec,
        world_t_ns=world_ref,
        world_cue=ps.gaze.cue[wi],
        gaze_t_ns=gaze_ref,
        gaze_cue=ps.gaze.cue[gi],
        gaze_fixation=ps.gaze.fixation[gi],
        gaze_blink=ps.gaze.blink[gi],
        gaze_point_m=g_world,
        gaze_origin_m=heads_p,
        eye_t_ns=eye_ref,
        cam_p_m=w_cam_p,
        cam_q_xyzw=w_cam_q,
        annotations_ns=ann_ns,
    )


Annotations = tuple[tuple[float, str, float, dict[str, object]], ...]


def _annotations(
    sim: SessionSim, who: int, rng: np.random.Generator, clock: TrueClock, delay_s: tuple[float, float]
) -> tuple[Annotations, tuple[tuple[int, str], ...]]:
    """An experimenter presses a hotkey when an action starts and when it ends, a little late."""
    out: list[tuple[float, str, float, dict[str, object]]] = []
    truth: list[tuple[int, str]] = []
    for tr in sim.motion.trials:
        if tr.participant != who:
            continue
        for t, label in ((tr.start_ns, ANNOTATION_LABELS[tr.action]), (tr.stop_ns, END_LABEL)):
            pressed = t + int(rng.uniform(*delay_s) * NS_PER_S)
            truth.append((pressed, label))
            out.append((float(clock.to_device_s([pressed])[0]), label, 0.0, {}))
    return tuple(out), tuple(truth)


def scene_states(sim: SessionSim, t_ns: IntArray) -> SceneState:
    """The scene's moving parts at the given reference times (for rendering)."""
    m = sim.motion
    heads_q = np.stack([p.heads_q_xyzw for p in sim.participants], axis=1)
    return SceneState(
        cups_m=interp_rows(m.t_ns, m.cups_m, t_ns),
        heads_p_m=interp_rows(m.t_ns, m.heads_base_m, t_ns),
        heads_q_xyzw=interp_quats(m.t_ns, heads_q, t_ns),
        palms_m=interp_rows(m.t_ns, m.palms_m, t_ns),
        wrists_q_xyzw=interp_quats(m.t_ns, m.wrists_q_xyzw, t_ns),
    )


def cue_names(codes: npt.NDArray[np.int8]) -> list[str]:
    return [CUES[int(c)].value for c in codes]

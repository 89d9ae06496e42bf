"""Writing a simulated handover session: device files, the session's truth, and the study file."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog import __version__
from gazelog.annotate.scene_file import write_scene_file
from gazelog.simulate import scene as S
from gazelog.simulate.camera import WorldCamera
from gazelog.simulate.gaze_model import CUES
from gazelog.simulate.handover_pupil import PupilSim, cue_names, scene_states
from gazelog.simulate.handover_scene_file import SCENE_FILE_NAME, handover_scene
from gazelog.simulate.handover_session import TIME_ZONE, SessionSim, interp_quats, interp_rows
from gazelog.simulate.handover_study_file import study_file_for
from gazelog.simulate.motive_csv import MotiveRigidBody, write_motive_csv
from gazelog.simulate.params import MOCAP_RATE_HZ, HandoverParams
from gazelog.simulate.plan import SessionPlan
from gazelog.simulate.player_export import ExportBlink, ExportFixation, write_player_export
from gazelog.simulate.pupil_files import write_pupil_recording
from gazelog.simulate.render import WorldRenderer
from gazelog.simulate.runner import Scale
from gazelog.simulate.truth import vector_columns, write_json, write_table
from gazelog.studyfile import STUDY_FILE_NAME, write_study_file
from gazelog.timebase import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Marker positions on the rigid bodies, in the body frame (metres): five on the glasses'
#: frame, four on a wrist band.
HEAD_MARKERS_M = np.array(
    [[0.02, 0.075, 0.02], [0.02, -0.075, 0.02], [0.03, 0.0, 0.055], [0.0, 0.05, 0.045], [-0.01, -0.04, 0.05]]
)
WRIST_MARKERS_M = np.array([[0.0, 0.03, 0.02], [0.0, -0.03, 0.02], [0.03, 0.0, 0.03], [-0.03, 0.01, 0.028]])


def pupil_folder(root: Path, session: str, participant: str) -> Path:
    return root / "sessions" / session / "pupil" / participant / "000"


def take_name(sim: SessionSim) -> str:
    """Motive's default take name: ``Take 2026-05-11 09.59.52 AM``."""
    return "Take " + sim.motive.capture_start_local.strftime("%Y-%m-%d %I.%M.%S %p")


def motive_path(root: Path, sim: SessionSim) -> Path:
    return root / "sessions" / sim.plan.session_id / "motive" / f"{take_name(sim)}.csv"


def _frames(renderer: WorldRenderer, ps: PupilSim, sim: SessionSim) -> Iterator[npt.NDArray[np.uint8]]:
    states = scene_states(sim, ps.world_t_ns)
    for i in range(len(ps.world_t_ns)):
        yield renderer.render(ps.cam_p_m[i], ps.cam_q_xyzw[i], states, i)


def _export_fixations(sim: SessionSim, ps: PupilSim, who: int) -> list[ExportFixation]:
    """The fixations Pupil Player's detector would report: 80-220 ms pieces of the true fixations."""
    rec = ps.recording
    out = []
    fixations = sim.participants[who].gaze.fixations
    confident = rec.gaze_confidence >= 0.6
    order = np.argsort(rec.gaze_t_s, kind="stable")
    for k, _fx in enumerate(fixations):
        idx = order[(ps.gaze_fixation[order] == k) & confident[order]]
        if len(idx) < 2:
            continue
        t = rec.gaze_t_s[idx]
        for chunk in np.split(idx, np.flatnonzero(np.diff(np.floor((t - t[0]) / 0.22))) + 1):
            if len(chunk) < 2:
                continue
            dur_ms = (rec.gaze_t_s[chunk[-1]] - rec.gaze_t_s[chunk[0]]) * 1000.0
            if dur_ms < 80.0:
                continue
            v = rec.gaze_point_3d_mm[chunk]
            v = v / np.linalg.norm(v, axis=1, keepdims=True)
            disp = float(np.degrees(np.arccos(np.clip((v @ v.T).min(), -1.0, 1.0))))
            out.append(ExportFixation(float(rec.gaze_t_s[chunk[0]]), float(dur_ms), chunk.astype(np.int64), disp))
    return out


def _runs(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def write_pupil_and_truth(
    sim: SessionSim,
    ps: PupilSim,
    who: int,
    root: Path,
    camera: WorldCamera,
    *,
    room_seed: int,
    player_export: bool,
) -> dict[str, Any]:
    pid = sim.plan.participants[who]
    folder = pupil_folder(root, sim.plan.session_id, pid)
    folder.parent.mkdir(parents=True, exist_ok=True)
    renderer = WorldRenderer(camera, who, room_seed=room_seed)
    rng = np.random.default_rng([sim.plan.seed, 30 + who])
    write_pupil_recording(folder, ps.recording, _frames(renderer, ps, sim), rng=rng)
    clock = sim.participants[who].pupil.clock
    if player_export:
        blinks = []
        grid = sim.motion.t_ns
        brng = np.random.default_rng([sim.plan.seed, 40 + who])
        for a, b in _runs(sim.participants[who].gaze.blink):
            t = clock.to_device_s(grid[[a, min(b, len(grid) - 1)]])
            blinks.append(ExportBlink(float(t[0]), float(t[1]), float(brng.uniform(0.5, 0.95))))
        # Exported in Player three days later, on the lab's local clock (whatever the machine running this).
        local = datetime.fromtimestamp(sim.stop_ns / NS_PER_S, ZoneInfo(TIME_ZONE)).replace(tzinfo=None)
        export_time = local + timedelta(days=3, hours=2)
        write_player_export(
            folder / "exports" / "000",
            ps.recording,
            fixations=_export_fixations(sim, ps, who),
            blinks=blinks,
            export_datetime=export_time.replace(microsecond=0),
        )
    truth = root / "truth" / sim.plan.session_id
    rec = ps.recording
    direction = ps.gaze_point_m - ps.gaze_origin_m
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    write_table(
        truth / f"{pid}_gaze.parquet",
        {
            "record": np.arange(len(ps.gaze_t_ns)),
            "t_ns": ps.gaze_t_ns,
            "pupil_timestamp_s": rec.gaze_t_s,
            "cue": cue_names(ps.gaze_cue),
            "fixation": ps.gaze_fixation,
            "blink": ps.gaze_blink,
            **vector_columns("point", ps.gaze_point_m),
            **vector_columns("origin", ps.gaze_origin_m),
            **vector_columns("direction", direction, unit=""),
        },
        description="every gaze.pldata record (record = its index): the true cue, point of regard and gaze ray",
    )
    write_table(
        truth / f"{pid}_world.parquet",
        {
            "frame_index": np.arange(len(ps.world_t_ns)),
            "t_ns": ps.world_t_ns,
            "pupil_timestamp_s": rec.world_t_s,
            "cue": cue_names(ps.world_cue),
            **vector_columns("camera", ps.cam_p_m),
            **vector_columns("camera_q", ps.cam_q_xyzw, axes="xyzw", unit=""),
        },
        description="every world.mp4 frame: true time, true cue, camera optical-frame pose in the world",
    )
    fx = sim.participants[who].gaze.fixations
    write_table(
        truth / f"{pid}_fixations.parquet",
        {
            "fixation": np.arange(len(fx)),
            "start_ns": np.array([f.start_ns for f in fx], dtype=np.int64),
            "stop_ns": np.array([f.stop_ns for f in fx], dtype=np.int64),
            "cue": [f.cue.value for f in fx],
            "target": [f.target.name for f in fx],
        },
        description="the true fixations (half-open [start_ns, stop_ns)); saccades lie between them",
    )
    write_table(
        truth / f"{pid}_annotations.parquet",
        {
            "t_ns": np.array([a for a, _ in ps.annotations_ns], dtype=np.int64),
            "label": [b for _, b in ps.annotations_ns],
        },
        description="when the experimenter really pressed each annotation hotkey",
    )
    return {"world_frames": len(ps.world_t_ns)}


def _gaps(rng: np.random.Generator, n: int, rate_hz: float, gap_s: tuple[float, float]) -> npt.NDArray[np.bool_]:
    lost = np.zeros(n, dtype=bool)
    for start in np.flatnonzero(rng.random(n) < rate_hz / MOCAP_RATE_HZ):
        lost[start : start + int(rng.uniform(*gap_s) * MOCAP_RATE_HZ)] = True
    return lost


def motive_bodies(sim: SessionSim, params: HandoverParams) -> tuple[IntArray, list[MotiveRigidBody]]:
    """The four rigid bodies at Motive's frame instants (true reference times returned too)."""
    mc = sim.motive
    rng = np.random.default_rng([sim.plan.seed, 50])
    frame_ref = mc.clock.to_reference(np.rint(np.arange(mc.n_frames) * (NS_PER_S / MOCAP_RATE_HZ)).astype(np.int64))
    m, tp = sim.motion, params.tracking
    bodies = []
    for w in (0, 1):
        pid = sim.plan.participants[w]
        for role, p_src, q_src, markers in (
            ("head", m.heads_base_m[:, w], sim.participants[w].heads_q_xyzw, HEAD_MARKERS_M),
            ("right_wrist", m.wrists_p_m[:, w], m.wrists_q_xyzw[:, w], WRIST_MARKERS_M),
        ):
            p = interp_rows(m.t_ns, p_src, frame_ref) + rng.normal(0.0, tp.position_noise_m, (mc.n_frames, 3))
            noise = Rotation.from_rotvec(rng.normal(0.0, np.radians(tp.rotation_noise_deg), (mc.n_frames, 3)))
            q = (Rotation.from_quat(interp_quats(m.t_ns, q_src, frame_ref)) * noise).as_quat()
            lost = _gaps(rng, mc.n_frames, tp.gap_rate_hz[role], tp.gap_s)
            p[lost] = np.nan
            q[lost] = np.nan
            visible = np.ones((mc.n_frames, len(markers)), dtype=bool)
            for k in range(len(markers)):
                visible[:, k] = ~_gaps(rng, mc.n_frames, tp.marker_occlusion_rate_hz, (0.02, 0.25))
            visible[lost] = False
            err = rng.uniform(*tp.mean_marker_error_m, mc.n_frames)
            err[lost] = np.nan
            name = f"{pid}_head" if role == "head" else f"{pid}_wrist"
            bodies.append(MotiveRigidBody(name, rng.bytes(16).hex().upper(), p, q, markers, visible, err))
    return frame_ref, bodies


def write_mocap_and_truth(sim: SessionSim, root: Path, params: HandoverParams) -> dict[str, Any]:
    """Write the Motive CSV and the session's truth; returns what the study file needs."""
    frame_ref, bodies = motive_bodies(sim, params)
    path = motive_path(root, sim)
    path.parent.mkdir(parents=True, exist_ok=True)
    mc = sim.motive
    write_motive_csv(
        path,
        take_name=take_name(sim),
        capture_start_local=mc.capture_start_local,
        frame_rate_hz=MOCAP_RATE_HZ,
        first_frame=0,
        total_frames_in_take=mc.n_frames,
        bodies=bodies,
        rng=np.random.default_rng([sim.plan.seed, 51]),
    )
    truth = root / "truth" / sim.plan.session_id
    m = sim.motion
    pids = sim.plan.participants
    trials = m.trials
    write_table(
        truth / "trials.parquet",
        {
            "trial": [t.index for t in trials],
            "instruction": [t.instruction for t in trials],
            "action": [t.action for t in trials],
            "participant": [pids[t.participant] for t in trials],
            "partner": [pids[t.partner] if t.partner is not None else None for t in trials],
            "condition": [t.fill for t in trials],
            "cup": [t.cup for t in trials],
            "start_ns": np.array([t.start_ns for t in trials], dtype=np.int64),
            "stop_ns": np.array([t.stop_ns for t in trials], dtype=np.int64),
            "grasp_ns": np.array([t.grasp_ns for t in trials], dtype=np.int64),
            "release_ns": np.array([t.release_ns for t in trials], dtype=np.int64),
        },
        description="cup manipulations: segment [start_ns, stop_ns) from the cup fixation to the release (paper II-C)",
    )
    step = slice(None, None, 2)  # 120 Hz is enough to compare trajectories with
    cols: dict[str, object] = {"t_ns": m.t_ns[step]}
    for c, cid in enumerate(S.CUP_IDS):
        cols |= vector_columns(cid, m.cups_m[step, c])
    for w, pid in enumerate(pids):
        ps = sim.participants[w]
        cols |= vector_columns(f"{pid}_head", m.heads_base_m[step, w])
        cols |= vector_columns(f"{pid}_head_q", ps.heads_q_xyzw[step], axes="xyzw", unit="")
        cols |= vector_columns(f"{pid}_wrist", m.wrists_p_m[step, w])
        cols |= vector_columns(f"{pid}_wrist_q", m.wrists_q_xyzw[step, w], axes="xyzw", unit="")
        cols |= vector_columns(f"{pid}_palm", m.palms_m[step, w])
        cols |= vector_columns(f"{pid}_gaze_point", ps.gaze_point_m[step])
        cols[f"{pid}_cue"] = [CUES[int(c)].value for c in ps.gaze.cue[step]]
    write_table(truth / "motion.parquet", cols, description="true trajectories of bodies, cups and points of regard")
    _write_clocks(sim, truth, frame_ref)
    _write_scene(sim, truth)
    rows = [
        {
            "trial": t.index,
            "action": t.action,
            "participant": pids[t.participant],
            "partner": pids[t.partner] if t.partner is not None else None,
            "condition": t.fill,
            "cup": t.cup,
        }
        for t in trials
    ]
    date = datetime.fromtimestamp(sim.start_ns / NS_PER_S, ZoneInfo(TIME_ZONE)).date().isoformat()
    return {"trials": rows, "motive": path.relative_to(root).as_posix(), "date": date}


def _write_clocks(sim: SessionSim, truth: Path, frame_ref: IntArray) -> None:
    pad = 3600 * NS_PER_S
    lo, hi = int(sim.motion.t_ns[0]) - pad, int(sim.motion.t_ns[-1]) + pad
    clocks = {p.pupil.clock.clock_id: p.pupil.clock.clock_model(lo, hi).to_json() for p in sim.participants}
    clocks["motive"] = sim.motive.clock.clock_model(lo, hi).to_json()
    anchors: dict[str, dict[str, object]] = {
        p.pupil.clock.clock_id: {
            "start_time_system_s": p.pupil.start_time_system_s,
            "start_time_synced_s": p.pupil.start_time_synced_s,
            "system_clock_error_ns": p.pupil.system_error_ns,
            "recording_start_ns": sim.start_ns,
        }
        for p in sim.participants
    }
    anchors["motive"] = {
        "capture_start_local": sim.motive.capture_start_local.isoformat(timespec="milliseconds"),
        "time_zone": TIME_ZONE,
        "pc_clock_error_ns": sim.motive.pc_error_ns,
        "take_start_ns": sim.motive.take_start_ns,
        "frames": sim.motive.n_frames,
        "first_frame_ns": int(frame_ref[0]),
        "last_frame_ns": int(frame_ref[-1]),
    }
    write_json(truth / "clocks.json", {"reference": "unix_ns", "clocks": clocks, "anchors": anchors})


def _write_scene(sim: SessionSim, truth: Path) -> None:
    parts = {}
    for w, pid in enumerate(sim.plan.participants):
        ps, side = sim.participants[w], S.SIDES[w]
        parts[pid] = {
            "head_body": f"{pid}_head",
            "wrist_body": f"{pid}_wrist",
            "camera_mount": {"p_m": ps.mount.p_m.tolist(), "q_xyzw": ps.mount.q_xyzw.tolist()},
            "calibration_error_deg": float(np.degrees(np.linalg.norm(ps.calibration_error_rotvec))),
            "calibration_error_rotvec_rad": ps.calibration_error_rotvec.tolist(),
            "eyes_in_head_m": {"eye0": [0.0, -S.EYE_HALF_IPD_M, 0.0], "eye1": [0.0, S.EYE_HALF_IPD_M, 0.0]},
            "face_in_head_m": list(S.FACE_OFFSET_M),
            "palm_in_wrist_m": list(S.PALM_OFFSET_M),
            "puzzle_centre_m": side.puzzle_centre.tolist(),
            "puzzle_half_size_m": S.PUZZLE_HALF_SIZE_M,
            "lego_pieces_m": side.lego_pieces().tolist(),
            "start_slots_m": [side.slot("start", k).tolist() for k in range(3)],
            "final_slots_m": [side.slot("final", k).tolist() for k in range(3)],
            "received_slots_m": [side.slot("received", k).tolist() for k in range(3)],
            "cups": [S.cup_id(w, f) for f in S.CUP_FILLS],
        }
    write_json(
        truth / "scene.json",
        {
            "frame": "canonical: right-handed, Z up, metres, quaternions (x, y, z, w)",
            "table": {
                "top_z_m": S.TABLE_TOP_Z_M,
                "half_depth_m": S.TABLE_HALF_DEPTH_M,
                "half_width_m": S.TABLE_HALF_WIDTH_M,
            },
            "cup": {"radius_m": S.CUP_RADIUS_M, "height_m": S.CUP_HEIGHT_M, "fill_fraction": S.FILL_FRACTION},
            "participants": parts,
        },
    )


def write_study_toml(
    root: Path,
    plans: Sequence[SessionPlan],
    mocap: Mapping[str, Mapping[str, Any]],
    *,
    scale: Scale,
    seed: int,
    player_export: bool,
) -> None:
    study = study_file_for(plans, mocap, scale=scale, seed=seed, player_export=player_export, version=__version__)
    write_scene_file(root / SCENE_FILE_NAME, handover_scene())
    write_study_file(root / STUDY_FILE_NAME, study)

"""Replay UR5 joint trajectories in MuJoCo: tracking error, contacts, torques, and an offscreen frame.

The model is :func:`gazelog.analysis.ur5_mjcf.ur5_mjcf`; its servo is PD with velocity feed-forward,
so Python only writes ``ctrl[0:6] = q_ref`` and ``ctrl[6:12] = qd_ref`` before each ``mj_step``
(``/work/shared/reference/ur5-mujoco.md`` §3.3–3.5). ``mujoco`` is imported lazily (it takes about
a second), so importing this module is cheap.

Rendering: MuJoCo picks its OpenGL backend when ``mujoco`` is first imported, from ``MUJOCO_GL``.
This module sets ``MUJOCO_GL=egl`` (only if it is unset) just before its own first ``import
mujoco``; to be sure, set it in the environment before ``mujoco`` is imported anywhere in the
process. If ``mujoco`` was already imported without it, :meth:`Ur5Sim.render_png` tries anyway
and returns ``None`` when no GL context can be created.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType, TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.analysis.ur5_mjcf import DEFAULT_SETUP, Setup, ur5_mjcf
from gazelog.errors import InvalidDataError

F64 = npt.NDArray[np.float64]
NJ = 6
#: Metrics (errors, torques) are sampled every this many physics steps; contacts on every step.
METRIC_EVERY = 5


def _mujoco() -> ModuleType:
    """``import mujoco``, with ``MUJOCO_GL=egl`` set first if it is unset and mujoco not yet imported."""
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")
    return importlib.import_module("mujoco")


def _vector(where: str, x: npt.ArrayLike) -> F64:
    v = np.asarray(x, dtype=np.float64)
    if v.shape != (NJ,) or not np.all(np.isfinite(v)):
        raise InvalidDataError(where, found=f"shape {v.shape}", expected=f"{NJ} finite joint values")
    return v


@dataclass(frozen=True)
class Tracking:
    """How the simulated arm followed a reference (errors in rad and m, world frame)."""

    duration_s: float
    max_joint_error_rad: float
    #: Largest distance of the ball centre from where the reference joint path puts it.
    max_ball_error_m: float
    #: That distance at the end of the reference.
    final_ball_error_m: float
    #: Geom pairs that touched ("a/b", sorted), e.g. ``"forearm/table"``.
    contacts: tuple[str, ...]
    #: Largest |actuator torque| per joint (including gravity compensation).
    max_torque_nm: F64
    wall_s: float
    real_time_factor: float


class Ur5Sim:
    """A compiled UR5 model and its state; use as a context manager or just drop it."""

    def __init__(self, setup: Setup = DEFAULT_SETUP, timestep_s: float = 0.002) -> None:
        self._mj = _mujoco()
        self.setup = setup
        self.model: Any = self._mj.MjModel.from_xml_string(ur5_mjcf(setup, timestep_s=timestep_s))
        self.data: Any = self._mj.MjData(self.model)
        self._scratch: Any = self._mj.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self._ball = int(self.model.site("ball_center").id)
        self._flange = int(self.model.site("flange").id)
        self._base = int(self.model.body("base").id)
        self.reset(np.zeros(NJ))

    def __enter__(self) -> Ur5Sim:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Nothing to free but the references (MuJoCo frees its memory with the objects)."""

    def reset(self, q: npt.ArrayLike) -> None:
        """Put the arm at rest at ``q`` (rad), holding it there; time restarts at 0."""
        qv = _vector("Ur5Sim.reset q", q)
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[:NJ] = qv
        self.data.ctrl[:NJ] = qv
        self.data.ctrl[NJ:] = 0.0
        self._mj.mj_forward(self.model, self.data)

    @property
    def q(self) -> F64:
        return np.array(self.data.qpos[:NJ], dtype=np.float64)

    def ball_centre(self) -> F64:
        """The ball centre (site ``ball_center``) in the world, (3,) m."""
        return np.array(self.data.site_xpos[self._ball], dtype=np.float64)

    def ball_at(self, q: npt.ArrayLike) -> F64:
        """Where the ball centre is at joint values ``q`` (kinematics on a scratch state)."""
        self._scratch.qpos[:NJ] = _vector("Ur5Sim.ball_at q", q)
        self._mj.mj_kinematics(self.model, self._scratch)
        return np.array(self._scratch.site_xpos[self._ball], dtype=np.float64)

    def flange_pose(self) -> F64:
        """The flange (DH frame 6) as a 4×4 transform in the UR base frame (comparable with a DH chain)."""
        d = self.data
        rb = np.asarray(d.xmat[self._base], dtype=np.float64).reshape(3, 3)
        rf = np.asarray(d.site_xmat[self._flange], dtype=np.float64).reshape(3, 3)
        t = np.eye(4)
        t[:3, :3] = rb.T @ rf
        t[:3, 3] = rb.T @ (d.site_xpos[self._flange] - d.xpos[self._base])
        return t

    def step_to(self, q_ref: npt.ArrayLike, qd_ref: npt.ArrayLike) -> None:
        """One physics step towards the reference ``q_ref`` (rad) moving at ``qd_ref`` (rad/s)."""
        self.data.ctrl[:NJ] = _vector("Ur5Sim.step_to q_ref", q_ref)
        self.data.ctrl[NJ:] = _vector("Ur5Sim.step_to qd_ref", qd_ref)
        self._mj.mj_step(self.model, self.data)

    def _contact_names(self) -> set[str]:
        d, m = self.data, self.model
        names: set[str] = set()
        for g1, g2 in zip(d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon], strict=True):
            a, b = sorted((str(m.geom(int(g1)).name), str(m.geom(int(g2)).name)))
            names.add(f"{a}/{b}")
        return names

    def track(self, t_s: npt.ArrayLike, q_ref: npt.ArrayLike, qd_ref: npt.ArrayLike, *, reset: bool = True) -> Tracking:
        """Follow a sampled reference (linearly interpolated at each physics step) from ``t_s[0]`` to ``t_s[-1]``.

        With ``reset`` (the default) the arm starts at rest at ``q_ref[0]``; otherwise from its current state.
        Afterwards the servo holds ``q_ref[-1]`` (see :meth:`settle`).
        """
        t = np.asarray(t_s, dtype=np.float64)
        q = np.asarray(q_ref, dtype=np.float64)
        qd = np.asarray(qd_ref, dtype=np.float64)
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
            raise InvalidDataError("Ur5Sim.track t_s", found=f"shape {t.shape}", expected="(n ≥ 2,) increasing times")
        for name, a in (("q_ref", q), ("qd_ref", qd)):
            if a.shape != (t.size, NJ) or not np.all(np.isfinite(a)):
                raise InvalidDataError(f"Ur5Sim.track {name}", found=f"shape {a.shape}", expected=f"({t.size}, {NJ})")
        if reset:
            self.reset(q[0])
        m, d, mj = self.model, self.data, self._mj
        n = max(1, round((t[-1] - t[0]) / self.dt))
        ts = t[0] + self.dt * np.arange(n + 1)
        ref = np.empty((n + 1, 2 * NJ))
        for j in range(NJ):
            ref[:, j] = np.interp(ts, t, q[:, j])
            ref[:, NJ + j] = np.interp(ts, t, qd[:, j])
        ref[-1, :NJ], ref[-1, NJ:] = q[-1], qd[-1]
        qpos, ctrl, frc, site = d.qpos, d.ctrl, d.qfrc_actuator, d.site_xpos
        max_q = max_ball = 0.0
        tau = np.zeros(NJ)
        contacts: set[str] = set()
        wall0 = time.perf_counter()
        for k in range(n):
            ctrl[:] = ref[k]
            mj.mj_step(m, d)
            if d.ncon:
                contacts |= self._contact_names()
            if (k + 1) % METRIC_EVERY == 0 or k + 1 == n:
                r = ref[k + 1, :NJ]
                max_q = max(max_q, float(np.max(np.abs(qpos[:NJ] - r))))
                max_ball = max(max_ball, float(np.linalg.norm(site[self._ball] - self.ball_at(r))))
                np.maximum(tau, np.abs(frc[:NJ]), out=tau)
        wall = time.perf_counter() - wall0
        ctrl[:] = ref[-1]
        final = float(np.linalg.norm(self.ball_centre() - self.ball_at(q[-1])))
        duration = n * self.dt
        return Tracking(
            duration_s=duration,
            max_joint_error_rad=max_q,
            max_ball_error_m=max_ball,
            final_ball_error_m=final,
            contacts=tuple(sorted(contacts)),
            max_torque_nm=tau,
            wall_s=wall,
            real_time_factor=duration / wall if wall > 0 else math.inf,
        )

    def settle(self, tol_m: float = 1e-3, qd_tol: float = 0.01, max_s: float = 1.0) -> float:
        """Hold the current reference until the ball is within ``tol_m`` of where it puts it and every
        |qd| < ``qd_tol`` (rad/s); returns the extra seconds taken (0 if already settled, ``inf`` if not
        within ``max_s``). The velocity reference is zeroed."""
        self.data.ctrl[NJ:] = 0.0
        target = self.ball_at(self.data.ctrl[:NJ])
        steps = 0
        while True:
            qd = self.data.qvel[:NJ]
            if float(np.linalg.norm(self.ball_centre() - target)) < tol_m and float(np.max(np.abs(qd))) < qd_tol:
                return steps * self.dt
            if steps * self.dt >= max_s:
                return math.inf
            self._mj.mj_step(self.model, self.data)
            steps += 1

    def render_png(
        self,
        path: str | Path,
        q: npt.ArrayLike | None = None,
        *,
        width: int = 320,
        height: int = 240,
        camera: str = "side",
    ) -> Path | None:
        """Render the current state (or the arm at ``q``) from ``camera`` into a PNG at ``path``.

        Returns the path, or ``None`` (no exception) when no OpenGL context can be created.
        """
        import cv2

        data = self.data
        if q is not None:
            data = self._scratch
            data.qpos[:NJ] = _vector("Ur5Sim.render_png q", q)
            self._mj.mj_forward(self.model, data)
        try:
            renderer = self._mj.Renderer(self.model, height=height, width=width)
        except Exception:  # no GL backend / context: rendering is optional
            return None
        try:
            renderer.update_scene(data, camera=camera)
            rgb = np.asarray(renderer.render())
        finally:
            renderer.close()
        ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[:, :, ::-1]))
        if not ok:
            return None
        out = Path(path)
        tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
        tmp.write_bytes(buf.tobytes())
        os.replace(tmp, out)
        return out

"""The generated UR5 MJCF and its simulation: the chain equals the DH table, the prop sits where it
should, the servo holds and tracks (PD + velocity feed-forward), contacts with the table are
reported, the masses add up, and an offscreen frame renders (or the test skips without GL)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from gazelog.analysis import ur5_params as P
from gazelog.analysis.ur5_mjcf import DEFAULT_SETUP, ur5_mjcf
from gazelog.analysis.ur5_sim import Ur5Sim
from gazelog.errors import InvalidDataError

F64 = npt.NDArray[np.float64]
HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
#: Two free poses in front of the user (ball above the table, away from the safety plane).
POSE_A = np.array([math.pi, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
POSE_B = np.array([math.pi + 0.6, -1.2, 1.2, -1.6, -math.pi / 2, 0.3])


@pytest.fixture(scope="module")
def sim() -> Iterator[Ur5Sim]:
    with Ur5Sim() as s:
        yield s


def dh_flange(q: F64) -> F64:
    """Standard DH, ``T_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)``: the flange in the UR base frame."""
    t = np.eye(4)
    for th, a, d, al in zip(q, P.DH_A_M, P.DH_D_M, P.DH_ALPHA_RAD, strict=True):
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(al), math.sin(al)
        t = t @ np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
        )
    return t


def trapezoid(q0: F64, q1: F64, vmax: float = 1.05, amax: float = 1.4, dt: float = 0.01) -> tuple[F64, F64, F64]:
    """A synchronised trapezoid: the leading axis at (vmax, amax), the others scaled to arrive together."""
    dist = float(np.max(np.abs(q1 - q0)))
    if dist > vmax**2 / amax:
        ta, vp = vmax / amax, vmax
        total = dist / vmax + ta
    else:
        ta = math.sqrt(dist / amax)
        vp, total = amax * ta, 2 * ta
    t = np.append(np.arange(0.0, total, dt), total)
    s = np.where(
        t < ta,
        0.5 * amax * t**2,
        np.where(t > total - ta, dist - 0.5 * amax * (total - t) ** 2, 0.5 * amax * ta**2 + vp * (t - ta)),
    )
    sd = np.where(t < ta, amax * t, np.where(t > total - ta, amax * (total - t), vp))
    u = (q1 - q0) / dist
    return t, q0 + s[:, None] * u, sd[:, None] * u


def test_flange_equals_dh_chain(sim: Ur5Sim) -> None:
    import mujoco

    rng = np.random.default_rng(1)
    worst = 0.0
    for q in rng.uniform(-math.pi, math.pi, (200, 6)):
        sim.data.qpos[:6] = q
        mujoco.mj_kinematics(sim.model, sim.data)
        worst = max(worst, float(np.max(np.abs(sim.flange_pose() - dh_flange(q)))))
    assert worst < 1e-9


def test_ball_centre_on_tool_axis(sim: Ur5Sim) -> None:
    import mujoco

    for q in (HOME, POSE_B):
        sim.data.qpos[:6] = q
        mujoco.mj_kinematics(sim.model, sim.data)
        fid = sim.model.site("flange").id
        flange, rot = sim.data.site_xpos[fid], sim.data.site_xmat[fid].reshape(3, 3)
        np.testing.assert_allclose(sim.ball_centre(), flange + P.PROP_OFFSET_M * rot[:, 2], atol=1e-12)
        np.testing.assert_allclose(sim.ball_at(q), sim.ball_centre(), atol=1e-12)


def test_moving_mass_includes_prop(sim: Ur5Sim) -> None:
    m = sim.model
    moving = float(sum(m.body_mass[i] for i in range(m.nbody) if m.body_weldid[i] != 0))
    assert moving == pytest.approx(sum(P.MASS_KG) + P.PROP_MASS_KG, abs=1e-9)
    assert moving == pytest.approx(17.4, abs=0.01)


def test_static_hold(sim: Ur5Sim) -> None:
    sim.reset(HOME)
    ball0 = sim.ball_centre()
    worst = 0.0
    for _ in range(round(2.0 / sim.dt)):
        sim.step_to(HOME, np.zeros(6))
        worst = max(worst, float(np.max(np.abs(sim.q - HOME))))
    assert math.degrees(worst) < 0.01
    assert np.linalg.norm(sim.ball_centre() - ball0) < 1e-4


def test_tracks_trapezoid_without_contacts(sim: Ur5Sim) -> None:
    t, q, qd = trapezoid(POSE_A, POSE_B)
    res = sim.track(t, q, qd)
    extra = sim.settle()
    final = float(np.linalg.norm(sim.ball_centre() - sim.ball_at(POSE_B)))
    print(
        f"T {res.duration_s:.3f} s, max ball error {res.max_ball_error_m * 1e3:.2f} mm, max joint error "
        f"{math.degrees(res.max_joint_error_rad):.3f}°, final {res.final_ball_error_m * 1e3:.2f} mm, "
        f"settle +{extra:.3f} s "
        f"→ {final * 1e3:.3f} mm, torques {np.round(res.max_torque_nm, 1)}, RTF {res.real_time_factor:.0f}"
    )
    assert res.duration_s == pytest.approx(t[-1], abs=sim.dt)
    assert res.max_ball_error_m < 3e-3
    assert extra < 0.5
    assert final < 1e-3
    assert res.contacts == ()
    assert np.all(res.max_torque_nm <= np.array(P.TORQUE_LIMIT_NM) + 1e-9)
    assert np.all(res.max_torque_nm > 0)
    assert res.real_time_factor > 1


def test_forearm_into_table_is_a_contact(sim: Ur5Sim) -> None:
    above = np.array([0.0, -0.8, 1.2, 1.0, -math.pi / 2, 0.0])  # the wrist flexed up, the ball clear
    into = np.array([0.0, -0.8, 2.3, 1.0, -math.pi / 2, 0.0])  # the elbow bent down through the table top
    t, q, qd = trapezoid(above, into)
    res = sim.track(t, q, qd)
    assert "forearm/table" in res.contacts
    assert all("table" in c for c in res.contacts)
    assert res.max_ball_error_m > 0.01  # the table stops the arm


def test_no_prop_and_bad_shapes() -> None:
    import mujoco

    bare = mujoco.MjModel.from_xml_string(ur5_mjcf(replace(DEFAULT_SETUP, prop=False)))
    moving = float(sum(bare.body_mass[i] for i in range(bare.nbody) if bare.body_weldid[i] != 0))
    assert moving == pytest.approx(sum(P.MASS_KG))
    assert bare.site("ball_center").id >= 0
    with Ur5Sim() as s:
        with pytest.raises(InvalidDataError):
            s.reset(np.zeros(5))
        with pytest.raises(InvalidDataError):
            s.track(np.array([0.0, 1.0]), np.zeros((3, 6)), np.zeros((3, 6)))
        with pytest.raises(InvalidDataError):
            s.track(np.array([1.0, 0.0]), np.zeros((2, 6)), np.zeros((2, 6)))


_RENDER = """
import sys
from gazelog.analysis.ur5_sim import Ur5Sim
with Ur5Sim() as s:
    out = s.render_png(sys.argv[1], [3.14159, -1.2, 1.2, -1.6, -1.5708, 0.3])
print("NONE" if out is None else out)
"""


def test_render_png(tmp_path: Path) -> None:
    path = tmp_path / "frame.png"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    run = subprocess.run(
        [sys.executable, "-c", _RENDER, str(path)], env=env, capture_output=True, text=True, timeout=120, check=True
    )
    if run.stdout.strip().endswith("NONE"):
        pytest.skip("no EGL context")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert img is not None
    assert img.shape == (240, 320, 3)
    assert float(img.std()) > 5.0
    assert not list(tmp_path.glob(".*tmp"))

"""The handover simulation's model: the study plan, the motion and the gaze statistics against paper 000."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gazelog.cues import GazeCue
from gazelog.errors import UsageError
from gazelog.simulate import scene as S
from gazelog.simulate.clocks import TrueClock
from gazelog.simulate.gaze_model import CUES
from gazelog.simulate.handover_session import SessionSim, simulate_session
from gazelog.simulate.params import DEFAULT_PARAMS
from gazelog.simulate.plan import Action, plan_study
from gazelog.simulate.runner import Scale

NS = 1_000_000_000


@pytest.fixture(scope="module")
def paper_sims() -> list[SessionSim]:
    return [simulate_session(p, DEFAULT_PARAMS) for p in plan_study(Scale.PAPER, 7)]


def test_paper_plan_has_the_papers_counts() -> None:
    plans = plan_study(Scale.PAPER, 3)
    assert len(plans) == 15
    assert len({p for pl in plans for p in pl.participants}) == 6
    ins = [i for pl in plans for i in pl.instructions]
    assert sum(i.action is Action.PICK_AND_PLACE for i in ins) == 105
    handovers = [i for i in ins if i.action is Action.HANDOVER]
    assert len(handovers) == 52
    assert Counter(i.fill for i in handovers) == {"empty": 17, "half": 19, "full": 16}
    for pl in plans:
        # A giver hands each of their cups over at most once per session.
        for actor in (0, 1):
            fills = [i.fill for i in pl.instructions if i.action is Action.HANDOVER and i.actor == actor]
            assert len(fills) == len(set(fills))


def test_plans_are_seeded() -> None:
    assert plan_study(Scale.PAPER, 1) == plan_study(Scale.PAPER, 1)
    assert plan_study(Scale.PAPER, 1) != plan_study(Scale.PAPER, 2)
    with pytest.raises(UsageError, match="unknown scale 'huge'"):
        Scale.parse("huge")


def test_every_manipulation_is_segmented_as_in_the_paper(paper_sims: list[SessionSim]) -> None:
    trials = [t for s in paper_sims for t in s.motion.trials]
    assert Counter(t.action for t in trials) == {"pick_and_place": 105, "handover": 52, "reception": 52}
    # The segment starts with a fixation of the cup (or the partner's cup, for a reception).
    for sim in paper_sims:
        for t in sim.motion.trials:
            g = sim.participants[t.participant].gaze
            i = int(np.searchsorted(sim.motion.t_ns, t.start_ns))
            want = GazeCue.OTHER_CUP if t.action == "reception" else GazeCue.CUP
            assert CUES[g.cue[i]] in (want, GazeCue.NO_GAZE)


def test_fuller_cups_take_longer(paper_sims: list[SessionSim]) -> None:
    dur = {f: [] for f in S.CUP_FILLS}
    for sim in paper_sims:
        for t in sim.motion.trials:
            if t.action == "handover":
                dur[t.fill].append((t.stop_ns - t.start_ns) / NS)
    means = [np.mean(dur[f]) for f in S.CUP_FILLS]
    assert means[0] < means[1] < means[2]


def test_cups_move_with_the_hand_and_meet_the_receiver(paper_sims: list[SessionSim]) -> None:
    sim = paper_sims[0]
    m = sim.motion
    given = {t.instruction: t.release_ns for t in m.trials if t.action == "handover"}
    for t in m.trials:
        c = S.CUP_IDS.index(t.cup)
        # The receiver grasps the cup when the hands meet but carries it alone once the giver lets go.
        start = given[t.instruction] if t.action == "reception" else t.grasp_ns
        i0, i1 = np.searchsorted(m.t_ns, [start, t.release_ns])
        held = m.cups_m[i0:i1, c] - m.palms_m[i0:i1, t.participant]
        # Rigidly attached: the cup keeps its offset from the palm while held.
        assert np.ptp(held, axis=0).max() < 1e-9
        if t.action == "handover":
            # At the release both palms are at the cup, on its two sides.
            other = m.palms_m[i1 - 1, t.partner]
            assert np.linalg.norm(other - m.palms_m[i1 - 1, t.participant]) < 3 * S.CUP_RADIUS_M + 0.02
        # Cups stand on the table when let go.
        if t.action != "handover":
            assert m.cups_m[i1 + 5, c, 2] == pytest.approx(S.TABLE_TOP_Z_M, abs=0.01)


def _handover_shares(sims: list[SessionSim]) -> dict[str, np.ndarray]:
    out: dict[str, list[np.ndarray]] = {f: [] for f in S.CUP_FILLS}
    for sim in sims:
        for t in sim.motion.trials:
            if t.action != "handover":
                continue
            i0, i1 = np.searchsorted(sim.motion.t_ns, [t.start_ns, t.stop_ns])
            c = sim.participants[t.participant].gaze.cue[i0:i1]
            out[t.fill].append(np.bincount(c, minlength=len(CUES)) / len(c))
    return {f: np.array(v) for f, v in out.items()}


def test_handover_cues_fall_within_table_1(paper_sims: list[SessionSim]) -> None:
    shares = _handover_shares(paper_sims)
    mean = np.concatenate(list(shares.values())).mean(axis=0) * 100
    pct = dict(zip((c.value for c in CUES), mean, strict=True))
    # Table I of paper 000, % of frames over all handovers.
    assert 30 <= pct["cup"] <= 40
    assert pct["own_hand"] < 5
    assert 10 <= pct["face"] <= 30
    assert 30 <= pct["other_hand"] <= 40
    assert pct["other_cup"] < 1
    assert pct["outlier"] < 1
    assert pct["no_gaze"] < 1
    assert pct["puzzle"] < 0.5
    assert pct["final_position"] < 0.5


def test_fig2_trends_fuller_more_cup_less_face(paper_sims: list[SessionSim]) -> None:
    shares = _handover_shares(paper_sims)
    i = {c: k for k, c in enumerate(CUES)}

    def relevant(f: str, cue: str) -> float:
        s = shares[f]
        cup = s[:, i[GazeCue.CUP]] + s[:, i[GazeCue.OWN_HAND]]  # Own Hand counted as Cup (paper II-C)
        face, hand = s[:, i[GazeCue.FACE]], s[:, i[GazeCue.OTHER_HAND]]
        total = cup + face + hand
        return float(np.mean({"cup": cup, "face": face}[cue] / total))

    assert relevant("empty", "cup") < relevant("half", "cup") < relevant("full", "cup")
    assert relevant("empty", "face") > relevant("half", "face") > relevant("full", "face")


def test_fig3_cup_first_face_later_for_full_cups(paper_sims: list[SessionSim]) -> None:
    first20: Counter[str] = Counter()
    face_onset: dict[str, list[float]] = {f: [] for f in S.CUP_FILLS}
    for sim in paper_sims:
        for t in sim.motion.trials:
            if t.action != "handover":
                continue
            i0, i1 = np.searchsorted(sim.motion.t_ns, [t.start_ns, t.stop_ns])
            c = sim.participants[t.participant].gaze.cue[i0:i1]
            first20.update(CUES[k].value for k in c[: len(c) // 5])
            face = np.flatnonzero(c == CUES.index(GazeCue.FACE))
            if len(face):
                face_onset[t.fill].append(face[0] / len(c))
    others = first20["face"] + first20["other_hand"]
    assert first20["cup"] + first20["own_hand"] >= 3 * others  # "thrice as much as the other two"
    assert first20["face"] == 0  # no Face in the visuomotor part
    assert np.mean(face_onset["empty"]) < np.mean(face_onset["full"])


def test_eyes_lead_the_head(paper_sims: list[SessionSim]) -> None:
    sim = paper_sims[0]
    ps = sim.participants[0]
    d = ps.gaze_point_m - sim.motion.heads_base_m[:, 0]
    gaze_yaw = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    head_yaw = np.unwrap(Rotation.from_quat(ps.heads_q_xyzw).as_euler("ZYX")[:, 0])
    gv, hv = np.diff(gaze_yaw), np.diff(head_yaw)
    lags = np.arange(0, 120)
    corr = [np.corrcoef(gv[: len(gv) - k], hv[k:])[0, 1] for k in lags]
    lag_s = lags[int(np.argmax(corr))] / 240.0
    assert 0.05 < lag_s < 0.4
    # ... and with a smaller amplitude.
    assert np.std(head_yaw) < np.std(gaze_yaw)


def test_true_clock_round_trip() -> None:
    c = TrueClock("p1/pupil", ref_epoch_ns=1_778_490_000 * NS, device_epoch_ns=63_955 * NS, drift_ppm=-37.5)
    t = 1_778_490_000 * NS + np.arange(0, 3600 * NS, 7 * NS // 3)
    d = c.to_device(t)
    assert np.abs(c.to_reference(d) - t).max() <= 1
    # Over an hour a -37.5 ppm clock falls 135 ms behind.
    assert (d[-1] - d[0]) - (t[-1] - t[0]) == pytest.approx(-37.5e-6 * (t[-1] - t[0]), abs=2)
    model = c.clock_model(int(t[0]) - NS, int(t[-1]) + NS)
    assert np.abs(model.to_sync(d) - t).max() <= 1

"""Every number of the handover simulation, in one place, with where it comes from.

"Paper" means paper 000 (*Robot Learning Physical Object Properties from Human Visual Cues*,
``shared/papers/000_*.txt``); its Section II-A/B describes the setup and Section II-C, Table I
and Figs. 2-4 the gaze. Where the paper gives no number the value is the simulator's choice,
marked "choice", usually from the eye-movement literature named beside it. The gaze
parameters were tuned so that simulated studies fall inside Table I and show the trends of
Figs. 2 and 3; ``tests/test_sim_gaze.py`` checks that they still do.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import TypeVar

from gazelog.cues import GazeCue

C = GazeCue
K = TypeVar("K")
V = TypeVar("V")


class FrozenMap(Mapping[K, V]):
    """A read-only mapping that, unlike ``MappingProxyType``, pickles (worker processes get the parameters)."""

    def __init__(self, data: Mapping[K, V]) -> None:
        self._data = dict(data)

    def __getitem__(self, key: K) -> V:
        return self._data[key]

    def __iter__(self) -> Iterator[K]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"FrozenMap({self._data!r})"


# --- study design (paper Section II-A/B) ---------------------------------------------------

#: "A total of 6 participants", in pairs; "repeat the experiment a total of 5 consecutive times".
PAPER_PAIRS = 3
PAPER_REPETITIONS = 5
#: "209 cup manipulations: 105 ... right to the left ..., 52 ... handing over ..., 52 ... receiving".
PAPER_PICK_AND_PLACE = 105
PAPER_HANDOVERS = 52
#: "17, 19, and 16 handovers for empty, half, and full cups".
PAPER_HANDOVER_CONDITIONS = FrozenMap({"empty": 17, "half": 19, "full": 16})

#: Small scale (choice): one pair, one repetition, each action a few times, every condition once.
SMALL_PICK_AND_PLACE = 4
SMALL_HANDOVER_CONDITIONS = FrozenMap({"empty": 1, "half": 1, "full": 1})

# --- devices (paper Section II-B) ------------------------------------------------------------

#: "The MoCap system provides position and orientation data recorded at 120 Hz".
MOCAP_RATE_HZ = 120.0
#: "PupilLabs Capture system recorded at 60 Hz" (gaze); world camera 30 Hz (the issue).
GAZE_RATE_HZ = 60.0
WORLD_RATE_HZ = 30.0
#: Internal simulation grid (choice): fine enough for saccades (20-60 ms) and all device rates.
SIM_RATE_HZ = 240.0


@dataclass(frozen=True)
class MotionParams:
    """Arm and head kinematics (choice, from the reaching literature unless the paper is cited)."""

    #: Reaching for a cup: 0.7-1.0 s (typical prehension times, Jeannerod 1984).
    reach_s: tuple[float, float] = (0.70, 1.00)
    #: Grasp (closing the hand, lifting): longer for fuller cups (choice).
    grasp_s: tuple[float, float] = (0.25, 0.40)
    #: Transport: base duration times the fill factor. "the fuller the cup, the longer the
    #: handover" (paper II-C); fuller cups carried more slowly (Lastrico et al. [11]).
    transport_s: tuple[float, float] = (0.80, 1.05)
    fill_slowdown: Mapping[str, float] = field(
        default_factory=lambda: FrozenMap({"empty": 1.0, "half": 1.25, "full": 1.55})
    )
    #: How much a full cup lowers the transport arc (carefulness): arc height factor.
    fill_arc: Mapping[str, float] = field(default_factory=lambda: FrozenMap({"empty": 1.0, "half": 0.75, "full": 0.5}))
    transport_arc_m: float = 0.10
    #: The receiver starts reaching this long after the giver starts transporting (choice).
    receiver_reaction_s: tuple[float, float] = (0.15, 0.35)
    #: Both hands on the cup before the giver lets go (choice).
    joint_hold_s: tuple[float, float] = (0.20, 0.40)
    release_s: tuple[float, float] = (0.20, 0.30)
    return_s: tuple[float, float] = (0.70, 0.90)
    #: Reading the instruction under a LEGO piece before acting (choice).
    read_instruction_s: tuple[float, float] = (0.8, 1.5)
    #: Puzzle work between actions: a LEGO piece picked every few seconds (choice).
    puzzle_gap_s: tuple[float, float] = (2.0, 4.5)
    lego_reach_s: tuple[float, float] = (0.8, 1.2)
    #: Head follows the gaze with a delay and a first-order lag, with a smaller amplitude
    #: ("the eyes switch fixation sooner than the head moves", paper III-A, Fig. 4); gains
    #: of 0.4-0.6 for yaw are usual for gaze shifts under 40 degrees (Freedman 2008).
    head_delay_s: float = 0.06
    head_tau_s: float = 0.16
    head_yaw_gain: float = 0.55
    head_pitch_gain: float = 0.45
    #: The eyes rarely turn more than this in the head; beyond it the head makes up the rest (Freedman 2008).
    eye_in_head_max_yaw_deg: float = 30.0
    eye_in_head_max_pitch_deg: float = 25.0
    #: Heads rest bowed this much towards the table.
    head_rest_pitch_down_deg: float = 8.0
    #: The head leans towards the reaching hand by this fraction of the hand's displacement.
    head_lean: float = 0.12
    #: The hand starts this long after the eyes land on the cup ("eyes lead the hand", Land & Hayhoe 2001).
    eye_hand_lead_s: tuple[float, float] = (0.10, 0.30)
    #: The receiver's hand arrives this long after the giver's hand stops, and reaches for at least reach_min_s.
    receiver_arrival_s: tuple[float, float] = (0.05, 0.25)
    reach_min_s: float = 0.6
    #: The receiver starts carrying the cup away this long after the giver lets go.
    receiver_carry_delay_s: tuple[float, float] = (0.05, 0.15)
    #: Slow postural sway of the head (metres, radians), smoothed noise.
    head_sway_m: float = 0.006
    head_roll_sd_rad: float = 0.02


@dataclass(frozen=True)
class GazeParams:
    """The semi-Markov gaze process and the eye movements it drives."""

    #: Mean fixation dwell per cue in seconds (gamma distributed, shape ``dwell_shape``):
    #: 200-400 ms fixations are typical in natural manipulation (Land & Hayhoe 2001).
    dwell_mean_s: Mapping[GazeCue, float] = field(
        default_factory=lambda: FrozenMap(
            {
                C.CUP: 0.31,
                C.OWN_HAND: 0.22,
                C.FACE: 0.34,
                C.OTHER_HAND: 0.36,
                C.OTHER_CUP: 0.25,
                C.PUZZLE: 0.45,
                C.FINAL_POSITION: 0.38,
                C.OUTLIER: 0.18,
            }
        )
    )
    dwell_shape: float = 4.0
    #: Saccade duration by the main sequence: 21 ms + 2.2 ms per degree (Carpenter 1988).
    saccade_base_s: float = 0.021
    saccade_per_deg_s: float = 0.0022
    #: Fixational jitter (drift + tremor), standard deviation in degrees.
    jitter_deg: float = 0.12
    #: Blinks: about 15 per minute at rest (Bentivoglio 1997), 100-300 ms; people hold their
    #: blinks while guiding their hands (Table I: No Gaze < 1 % of handover frames).
    blink_rate_hz: float = 0.22
    blink_rate_active_hz: float = 0.015
    blink_s: tuple[float, float] = (0.10, 0.28)
    #: Calibration error of a Pupil Core 3-D calibration: 0.5-1.5 degrees (Pupil Labs' accuracy).
    calibration_error_deg: tuple[float, float] = (0.4, 1.4)
    #: Per-sample measurement noise of the reported gaze (degrees).
    measurement_noise_deg: float = 0.25
    #: Confidence: high when the pupil is seen, low in blinks (Capture keeps only >= 0.6 for
    #: binocular mapping).
    confidence_open: tuple[float, float] = (0.85, 0.99)
    confidence_blink: tuple[float, float] = (0.0, 0.35)
    #: How far the gaze lands from a target's centre, as a fraction of its size.
    target_spread: float = 0.45
    #: Outlier fixations: somewhere on the walls, this far to either side and up or down (degrees),
    #: well away from the table and the partner.
    outlier_yaw_deg: tuple[float, float] = (32.0, 60.0)
    outlier_pitch_deg: tuple[float, float] = (-12.0, 25.0)
    #: The shortest fixation (the dwell distribution's floor), seconds.
    min_fixation_s: float = 0.06
    #: Capture pairs two pupils into binocular gaze only when both are at least this confident.
    binocular_confidence: float = 0.6
    #: Relative error of the depth of Pupil's gaze_point_3d (vergence-based depth is poor).
    depth_error: float = 0.12
    #: The experimenter presses an annotation hotkey this long after an action starts or ends.
    hotkey_delay_s: tuple[float, float] = (0.15, 0.6)


@dataclass(frozen=True)
class HandoverGaze:
    """Cue preferences during a giver's handover, over normalised time tau in [0, 1].

    The weight of each cue at tau chooses the next fixation's target. From paper II-C:
    Table I (Cup 30-40 %, Own Hand < 5 %, Face 10-30 %, Other's Hand 30-40 %, Other's Cup,
    Outlier, No Gaze < 1 %, Puzzle and Final Position not present); Fig. 2 (the fuller the
    cup the more Cup and the less Face and Other's Hand); Fig. 3 (the first 20 % mostly Cup,
    "thrice as much as the other two"; no Face in the visuomotor part; the Face a bell curve
    whose amplitude grows and width shrinks with the water level, present until the end for
    not-full cups).
    """

    #: End of the visuomotor part (tau), before which there is no Face.
    visuomotor_end: Mapping[str, float] = field(
        default_factory=lambda: FrozenMap({"empty": 0.20, "half": 0.26, "full": 0.32})
    )
    #: Face bell: amplitude, centre and width (tau units).
    face_amplitude: Mapping[str, float] = field(
        default_factory=lambda: FrozenMap({"empty": 0.64, "half": 0.54, "full": 0.60})
    )
    face_centre: Mapping[str, float] = field(
        default_factory=lambda: FrozenMap({"empty": 0.58, "half": 0.62, "full": 0.72})
    )
    face_width: Mapping[str, float] = field(
        default_factory=lambda: FrozenMap({"empty": 0.32, "half": 0.20, "full": 0.09})
    )
    #: Other's Hand: rises over the handover as the hands meet.
    other_hand_start: Mapping[str, float] = field(
        default_factory=lambda: FrozenMap({"empty": 0.22, "half": 0.20, "full": 0.17})
    )
    other_hand_slope: Mapping[str, float] = field(
        default_factory=lambda: FrozenMap({"empty": 0.40, "half": 0.38, "full": 0.36})
    )
    own_hand: float = 0.09
    other_cup: float = 0.003
    outlier: float = 0.008


@dataclass(frozen=True)
class ActivityGaze:
    """Cue weights outside the giver's handover (choice; Table I lists them as not present in handovers)."""

    puzzle: Mapping[GazeCue, float] = field(
        default_factory=lambda: FrozenMap({C.PUZZLE: 0.86, C.FACE: 0.04, C.OTHER_CUP: 0.02, C.OUTLIER: 0.08})
    )
    #: While the partner manipulates a cup, people watch it now and then.
    watching_partner: Mapping[GazeCue, float] = field(
        default_factory=lambda: FrozenMap(
            {C.PUZZLE: 0.55, C.OTHER_CUP: 0.22, C.OTHER_HAND: 0.10, C.FACE: 0.06, C.OUTLIER: 0.07}
        )
    )
    #: Pick-and-place: cup first, then "looking ahead to where the cup will be placed".
    pnp_early: Mapping[GazeCue, float] = field(
        default_factory=lambda: FrozenMap({C.CUP: 0.86, C.OWN_HAND: 0.08, C.OUTLIER: 0.06})
    )
    pnp_transport: Mapping[GazeCue, float] = field(
        default_factory=lambda: FrozenMap({C.FINAL_POSITION: 0.62, C.CUP: 0.33, C.OUTLIER: 0.05})
    )
    pnp_place: Mapping[GazeCue, float] = field(
        default_factory=lambda: FrozenMap({C.CUP: 0.62, C.FINAL_POSITION: 0.33, C.OUTLIER: 0.05})
    )
    #: Reception: the partner's cup, hand and face until the grasp, then the cup in one's own hand.
    reception_before: Mapping[GazeCue, float] = field(
        default_factory=lambda: FrozenMap({C.OTHER_CUP: 0.42, C.OTHER_HAND: 0.30, C.FACE: 0.22, C.OUTLIER: 0.06})
    )
    reception_after: Mapping[GazeCue, float] = field(
        default_factory=lambda: FrozenMap({C.CUP: 0.70, C.FINAL_POSITION: 0.20, C.OUTLIER: 0.10})
    )


@dataclass(frozen=True)
class ClockParams:
    """Device clocks (choice, from what labs report; see shared/reference/source-formats.md section 5)."""

    #: Pupil time has an arbitrary epoch (the camera's monotonic clock): seconds since boot.
    pupil_epoch_s: tuple[float, float] = (500.0, 900_000.0)
    pupil_drift_ppm: tuple[float, float] = (-20.0, 20.0)
    #: The Capture laptop's system clock vs true time (NTP-synchronised): a few ms.
    pupil_system_error_ms_sd: float = 3.0
    #: Motive's clock drifts "tens of ppm"; the Motive PC's wall clock (Capture Start Time)
    #: is not synchronised and can be off by up to this many seconds.
    motive_drift_ppm: tuple[float, float] = (-60.0, 60.0)
    motive_pc_error_s: tuple[float, float] = (-2.0, 2.0)
    #: Motive is started before the glasses and stopped after them.
    motive_lead_s: tuple[float, float] = (4.0, 12.0)
    motive_tail_s: tuple[float, float] = (2.0, 6.0)
    #: World camera frame timestamps: jitter (s) and the chance that a frame is dropped.
    world_jitter_s: float = 0.0015
    world_drop_probability: float = 0.004
    #: Eye1's frames lag eye0's by a few ms (the two cameras are not triggered together).
    eye1_lag_s: tuple[float, float] = (0.002, 0.007)


@dataclass(frozen=True)
class TrackingParams:
    """Motion-capture occlusions (choice): wrists are lost more often than heads."""

    gap_rate_hz: Mapping[str, float] = field(default_factory=lambda: FrozenMap({"head": 0.02, "right_wrist": 0.12}))
    gap_s: tuple[float, float] = (0.03, 0.40)
    marker_occlusion_rate_hz: float = 0.5
    mean_marker_error_m: tuple[float, float] = (0.00008, 0.00030)
    position_noise_m: float = 0.0002
    rotation_noise_deg: float = 0.08


@dataclass(frozen=True)
class MountParams:
    """The world camera on the glasses, relative to the head rigid body (choice).

    Pupil Core's world camera sits above the right eye and is usually tilted down to see the
    hands; every participant's headset is adjusted a little differently.
    """

    offset_m: tuple[float, float, float] = (0.025, -0.035, 0.035)
    offset_jitter_m: float = 0.004
    pitch_down_deg: tuple[float, float] = (12.0, 22.0)
    yaw_roll_jitter_deg: float = 2.5


@dataclass(frozen=True)
class HandoverParams:
    motion: MotionParams = field(default_factory=MotionParams)
    gaze: GazeParams = field(default_factory=GazeParams)
    handover_gaze: HandoverGaze = field(default_factory=HandoverGaze)
    activity_gaze: ActivityGaze = field(default_factory=ActivityGaze)
    clocks: ClockParams = field(default_factory=ClockParams)
    tracking: TrackingParams = field(default_factory=TrackingParams)
    mount: MountParams = field(default_factory=MountParams)


DEFAULT_PARAMS = HandoverParams()

"""Pico Neo 3 Pro Eye logs written from Unity: the :data:`PICO` layout and its reader.

Tab-separated, one row per frame: ``Timeline`` (seconds since the log started: clock
``<participant>/unity``, with no anchor to Unix time), the poses of the head and both
controllers (a controller that never moves was not tracked and gives no stream), each eye's
blink flag, openness and pose status, the combined gaze point and vector in the head frame, and
optionally ``NameOfLookedObject`` (one event per run). See :mod:`gazelog.converters.vr`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gazelog.converters.source import ClockInfo, DeviceStream, Problems
from gazelog.converters.vr_table import (
    Ctx,
    Layout,
    Parts,
    Table,
    blink_stream,
    common_rate_hz,
    event_stream,
    gaze_ray_stream,
    increasing,
    pose_stream,
    pupil_stream,
    sliced,
    stack,
    typed,
    xyz_names,
)
from gazelog.formats.inputs import MAX_TIME_NS
from gazelog.frames import UNITY_LEFT_HANDED
from gazelog.timebase import NS_PER_S, seconds_to_ns

PICO_VALID_STATUS = 52
_PICO_POSES = {"head": "Head", "right_hand": "Controller Right", "left_hand": "Controller Left"}
PICO = Layout(
    "pico_neo3_pro_unity",
    "the Pico Neo 3 Pro Eye Unity log",
    "\t",
    ("Timeline", "Head Position. x"),
    (
        "Timeline",
        *(c for b in _PICO_POSES.values() for c in (*xyz_names(f"{b} Position. "), *xyz_names(f"{b} Rotation. "))),
        *(f"Eye {s} Blinking" for s in ("Left", "Right")),
        *(f"{s} Eye Gaze Openness" for s in ("Left", "Right")),
        *(f"{s} Eye Pose Status" for s in ("Left", "Right")),
        *xyz_names("Combine Eye Gaze Point. "),
        *xyz_names("Combine Eye Gaze Vector. "),
    ),
)


def _looked_objects(ctx: Ctx, names: list[str]) -> DeviceStream:
    """One interval event per run of the same ``NameOfLookedObject`` (empty: nothing looked at)."""
    t = ctx.t
    starts = np.flatnonzero([i == 0 or names[i] != names[i - 1] for i in range(len(names))])
    ends = t[np.r_[starts[1:], len(t) - 1]] if starts.size else t[:0]
    named = np.array([bool(names[i]) for i in starts], dtype=bool)
    ok = np.zeros(len(t), dtype=bool)
    ok[starts[named]] = True
    looked = [names[i] for i in starts[named]]
    duration = (ends - t[starts])[named]
    return event_stream(
        ctx,
        "looked_object",
        ok,
        duration=duration,
        category="looked_object",
        labels=looked,
        payloads=["{}"] * len(looked),
    )


def read_pico(path: Path, table: Table, participant: str, problems: Problems) -> Parts:
    """A :data:`PICO` table → clock ``<participant>/unity`` (no anchor), its streams and metadata."""
    bools = {c for c in PICO.required if c.endswith("Blinking")}
    kinds = {c: "bool" if c in bools else "float" for c in PICO.required}
    has_looked = "NameOfLookedObject" in table.index
    kinds |= {"NameOfLookedObject": "text"} if has_looked else {}
    lines, v = typed(table, kinds, problems)
    finite = np.isfinite(v["Timeline"]) & (v["Timeline"] >= 0) & (v["Timeline"] < MAX_TIME_NS / NS_PER_S)
    for i in np.flatnonzero(~finite):
        problems.bad(f"line {lines[i]}, column 'Timeline'", found=v["Timeline"][i], expected="seconds >= 0")
    lines, v = sliced(finite, lines, v)
    t = seconds_to_ns(v["Timeline"])
    keep = increasing(t, v["Timeline"], lines, "Timeline", problems)
    lines, v = sliced(keep, lines, v)
    t = t[keep]
    clock = f"{participant}/unity"
    ctx = Ctx(participant, clock, "Pico Neo 3 Pro Eye", t, common_rate_hz(t))
    streams, warnings = [], [f"{path.name}: the Unity Timeline has no link to Unix time: clock {clock!r} has no anchor"]
    for name, body in _PICO_POSES.items():
        p, e = stack(v, xyz_names(f"{body} Position. ")), stack(v, xyz_names(f"{body} Rotation. "))
        if name != "head" and len(t) > 1 and (np.ptp(p, axis=0).max() == 0 and np.ptp(e, axis=0).max() == 0):
            warnings.append(f"{path.name}: {body} never moves (not tracked): no {participant}/{name} stream")
            continue
        device = "Pico Neo 3 Pro Eye" if name == "head" else "Pico controller"
        streams.append(pose_stream(ctx, name, p, e, device=device))
    head = streams[0]  # the head comes first and is always kept
    blink = {s: v[f"Eye {s} Blinking"] for s in ("Left", "Right")}
    eye_ok = {s: (v[f"{s} Eye Pose Status"] == PICO_VALID_STATUS) & ~blink[s] for s in ("Left", "Right")}
    vec = stack(v, xyz_names("Combine Eye Gaze Vector. "))
    norm = np.linalg.norm(vec, axis=1)
    ok = (np.abs(norm - 1.0) < 0.05) & (eye_ok["Left"] | eye_ok["Right"])
    with np.errstate(invalid="ignore", divide="ignore"):
        d_head = UNITY_LEFT_HANDED.vectors(np.where(ok[:, None], vec / norm[:, None], 0.0))
    o_head = UNITY_LEFT_HANDED.positions(np.nan_to_num(stack(v, xyz_names("Combine Eye Gaze Point. "))))
    conf = (eye_ok["Left"].astype(np.float64) + eye_ok["Right"]) / 2.0
    src = "Pico Combine Eye Gaze Point/Vector in the head frame"
    streams.append(gaze_ray_stream(ctx, head, ok, o_head_m=o_head, d_head=d_head, conf=conf, meta=src))
    nan2 = np.full((len(t), 2), np.nan)
    for eye_id, side in ((0, "Right"), (1, "Left")):
        streams.append(pupil_stream(ctx, eye_id, v[f"{side} Eye Gaze Openness"], np.full(len(t), np.nan), nan2))
    streams.append(blink_stream(ctx, blink["Left"], blink["Right"], "Eye Left/Right Blinking flags"))
    if has_looked:
        streams.append(_looked_objects(ctx, [s.strip() for s in v["NameOfLookedObject"]]))
    meta: dict[str, Any] = {"layout": PICO.name, "rows": len(t)}
    for c in ("User Name", "Video Name", "Avatar Name"):
        if c in table.index and table.rows:
            meta[c.lower().replace(" ", "_")] = table.rows[0][table.index[c]]
    info = ClockInfo(clock, "Unity's Timeline: seconds since the log started, as ns")
    return info, streams, (), meta, warnings

"""The handover study's design: pairs, sessions (one repetition of a pair) and the instructions.

At ``paper`` scale the counts are the paper's (Section II-B): 3 pairs x 5 repetitions, 105
pick-and-place, 52 handovers and as many receptions, 17 / 19 / 16 handovers of the empty /
half / full cup. Within a session the instructions alternate between the two participants;
a participant hands over each of their cups at most once per session (it then stands on the
partner's side), and a pick-and-place moves one of their remaining cups to the other side of
the puzzle (right to left, or back if it was already moved).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from gazelog.simulate import params as P
from gazelog.simulate.runner import Scale
from gazelog.simulate.scene import CUP_FILLS


class Action(enum.Enum):
    PICK_AND_PLACE = "pick_and_place"
    HANDOVER = "handover"


@dataclass(frozen=True)
class Instruction:
    """One instruction of the puzzle: ``actor`` (0 or 1 within the pair) moves or hands over a cup."""

    index: int
    action: Action
    actor: int
    fill: str


@dataclass(frozen=True)
class SessionPlan:
    session_id: str
    pair: int
    repetition: int
    participants: tuple[str, str]
    instructions: tuple[Instruction, ...]
    seed: int


def _participants(pair: int) -> tuple[str, str]:
    return (f"p{2 * pair - 1}", f"p{2 * pair}")


def _split(total: int, parts: int, rng: np.random.Generator) -> list[int]:
    """``total`` spread over ``parts`` as evenly as possible, the larger shares at random places."""
    base, extra = divmod(total, parts)
    out = [base] * parts
    for i in rng.permutation(parts)[:extra]:
        out[int(i)] += 1
    return out


def _handover_fills(counts: list[int], conditions: dict[str, int], rng: np.random.Generator) -> list[list[str]]:
    """Fill levels per session, each giver using a fill at most once per session (givers alternate)."""
    for _ in range(1000):
        pool = [f for f, n in conditions.items() for _ in range(n)]
        order = [pool[int(i)] for i in rng.permutation(len(pool))]
        out: list[list[str]] = []
        ok = True
        for n in counts:
            fills: list[str] = []
            for k in range(n):
                used = fills[k % 2 :: 2]
                pick = next((i for i, f in enumerate(order) if f not in used), None)
                if pick is None:
                    ok = False
                    break
                fills.append(order.pop(pick))
            if not ok:
                break
            out.append(fills)
        if ok:
            return out
    raise AssertionError("no assignment of handover fills found")  # pragma: no cover - counts are feasible


def plan_study(scale: Scale, seed: int) -> tuple[SessionPlan, ...]:
    """Every session of the study, deterministic in ``seed``."""
    rng = np.random.default_rng([seed, 0])
    if scale is Scale.PAPER:
        pairs, reps = P.PAPER_PAIRS, P.PAPER_REPETITIONS
        n_sessions = pairs * reps
        pnp = _split(P.PAPER_PICK_AND_PLACE, n_sessions, rng)
        handovers = _split(P.PAPER_HANDOVERS, n_sessions, rng)
        conditions = dict(P.PAPER_HANDOVER_CONDITIONS)
    else:
        pairs, reps = 1, 1
        pnp = [P.SMALL_PICK_AND_PLACE]
        conditions = dict(P.SMALL_HANDOVER_CONDITIONS)
        handovers = [sum(conditions.values())]
    fills = _handover_fills(handovers, conditions, rng)
    plans = []
    for s in range(pairs * reps):
        pair, rep = s // reps + 1, s % reps + 1
        first = int(rng.integers(2))
        # Handovers alternate givers, starting with a random one.
        items = [(Action.HANDOVER, (first + k) % 2, f) for k, f in enumerate(fills[s])]
        remaining = {a: [f for f in CUP_FILLS if f not in fills[s][a::2]] for a in (0, 1)}
        # Pick-and-place alternates too, each with one of the actor's cups still on their side
        # when the action comes (handovers remove cups; the order is shuffled below, so a cup
        # is chosen among those the actor never hands over in this session).
        for k in range(pnp[s]):
            actor = (first + 1 + k) % 2
            items.append((Action.PICK_AND_PLACE, actor, str(rng.choice(remaining[actor]))))
        order = rng.permutation(len(items))
        instructions = tuple(
            Instruction(index=i + 1, action=items[int(j)][0], actor=items[int(j)][1], fill=items[int(j)][2])
            for i, j in enumerate(order)
        )
        plans.append(
            SessionPlan(
                session_id=f"pair{pair}_rep{rep}",
                pair=pair,
                repetition=rep,
                participants=_participants(pair),
                instructions=instructions,
                seed=int(rng.integers(2**31)),
            )
        )
    return tuple(plans)

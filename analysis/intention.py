"""Paper 001's three target-intention strategies (Section 3.2) and its measures Q1-Q2 (Section 3.6).

Online objects fed one :class:`Sample` at a time (a robot controller calls ``update`` at 90 Hz):

* :class:`NearestNeighbour` - Algorithm 1: the point nearest to the hand (a k-d tree query).
* :class:`HandThreshold` - Algorithm 2: the nearest point once the hand is within λd of it,
  otherwise the previous prediction.
* :class:`GazeCone` - Algorithm 3: the point within λd of the hand; otherwise, among the points in
  the HMD's view frustum whose Eq. 1 angle to the gaze ray is below α, the one with the smallest
  angle; otherwise the previous prediction.

Every strategy proposes at most one point per sample and otherwise keeps its previous one, so
:func:`run_strategy` computes all proposals of a trial at once and carries the last one forward;
it gives exactly what feeding ``update`` sample by sample gives. Defaults are Section 4's
λd = 0.15 m and α = 60°.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from gazelog.errors import InvalidDataError

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
B = npt.NDArray[np.bool_]

#: ``Detections.target`` value for "nothing predicted yet".
NONE = -1
#: Full horizontal and vertical angles of the view frustum. The Vive Pro Eye's datasheet gives 110°
#: without saying per axis; 108° × 108° (half-angles 54°) reads it per axis. A strictly diagonal
#: 110° would be 90.6° × 90.6° - the wider reading is kept because the paper's frustum only limits
#: the search space ("to limit the search space and improve the detection speed").
FOV_H_DEG = 108.0
FOV_V_DEG = 108.0
_CHUNK = 1 << 15  # samples per vectorised block: bounds the (n, targets, 3) temporaries
_VECS = ("hand_m", "gaze_origin_m", "gaze_dir", "head_forward", "head_up")


def _array(where: str, value: npt.ArrayLike, shape: tuple[int | None, ...]) -> F64:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim != len(shape) or any(w is not None and w != s for w, s in zip(shape, a.shape, strict=True)):
        expected = "shape (" + ", ".join("n" if w is None else str(w) for w in shape) + ")"
        raise InvalidDataError(where, found=f"shape {a.shape}", expected=expected)
    return a


@dataclass(frozen=True, eq=False)  # eq=False: a generated __eq__ cannot compare array fields
class Sample:
    """One 90 Hz sample in the world frame (metres). ``gaze_dir`` is NaN when the eyes are not tracked."""

    t_ns: int
    hand_m: F64
    gaze_origin_m: F64  # midpoint of the eyes
    gaze_dir: F64
    head_forward: F64
    head_up: F64

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_ns", int(self.t_ns))
        for name in _VECS:
            object.__setattr__(self, name, _array(f"Sample.{name}", getattr(self, name), (3,)))


@dataclass(frozen=True, eq=False)
class SampleArrays:
    """A whole trial as arrays: ``t_ns`` (n,) and the :class:`Sample` vectors as (n, 3) rows."""

    t_ns: I64
    hand_m: F64
    gaze_origin_m: F64
    gaze_dir: F64
    head_forward: F64
    head_up: F64

    def __post_init__(self) -> None:
        t = np.asarray(self.t_ns, dtype=np.int64)
        if t.ndim != 1:
            raise InvalidDataError("SampleArrays.t_ns", found=f"shape {t.shape}", expected="shape (n,)")
        object.__setattr__(self, "t_ns", t)
        for name in _VECS:
            object.__setattr__(self, name, _array(f"SampleArrays.{name}", getattr(self, name), (len(t), 3)))

    @classmethod
    def from_samples(cls, samples: Sequence[Sample]) -> SampleArrays:
        t = np.array([s.t_ns for s in samples], dtype=np.int64)
        return cls(t, *(np.array([getattr(s, v) for s in samples], dtype=np.float64).reshape(-1, 3) for v in _VECS))

    def __len__(self) -> int:
        return len(self.t_ns)

    def sample(self, i: int) -> Sample:
        return Sample(int(self.t_ns[i]), *(getattr(self, v)[i] for v in _VECS))

    def rows(self, a: int, b: int) -> SampleArrays:
        return SampleArrays(self.t_ns[a:b], *(getattr(self, v)[a:b] for v in _VECS))


def _unit(v: F64) -> F64:
    with np.errstate(invalid="ignore", divide="ignore"):
        u: F64 = v / np.linalg.norm(v, axis=-1, keepdims=True)
    u[~np.isfinite(u).all(axis=-1)] = np.nan  # a zero or NaN vector has no direction
    return u


def _angles(origin: F64, direction: F64, points: F64) -> F64:
    """(n, m) Eq. 1 angles α_i = atan(l_i / L_i), radians; inf when L_i <= 0 or without gaze."""
    v = points[None, :, :] - origin[:, None, :]
    g = _unit(direction)[:, None, :]
    big_l = np.sum(v * g, axis=2)  # L_i: eyes to the projection of P_i on the ray
    small_l = np.linalg.norm(v - big_l[..., None] * g, axis=2)  # l_i: P_i to its projection
    # atan(l/L) only measures points ahead of the eyes (L_i > 0); those behind are excluded whatever α.
    alpha: F64 = np.where(big_l > 0, np.arctan2(small_l, big_l), np.inf)
    return alpha


def _frustum(origin: F64, forward: F64, up: F64, points: F64, fov_deg: tuple[float, float]) -> B:
    """(n, m) whether each point is in the symmetric frustum about ``forward`` (apex: the eyes, no near/far plane)."""
    f = _unit(forward)
    u = _unit(up - np.sum(up * f, axis=1, keepdims=True) * f)  # re-orthogonalise: tracker noise
    r = np.cross(f, u)
    v = points[None, :, :] - origin[:, None, :]
    depth = np.einsum("nmk,nk->nm", v, f)
    side = np.abs(np.einsum("nmk,nk->nm", v, r))
    height = np.abs(np.einsum("nmk,nk->nm", v, u))
    tan_h, tan_v = (math.tan(math.radians(a / 2)) for a in fov_deg)
    inside: B = (depth > 0) & (side <= depth * tan_h) & (height <= depth * tan_v)  # NaN pose -> False
    return inside


def gaze_angles_deg(gaze_origin_m: npt.ArrayLike, gaze_dir: npt.ArrayLike, points_m: npt.ArrayLike) -> F64:
    """Eq. 1 angle of each point (m, 3) to one gaze ray, degrees; inf behind the eyes or without gaze."""
    o = _array("gaze_angles_deg.gaze_origin_m", gaze_origin_m, (3,))
    d = _array("gaze_angles_deg.gaze_dir", gaze_dir, (3,))
    p = _array("gaze_angles_deg.points_m", points_m, (None, 3))
    deg: F64 = np.degrees(_angles(o[None], d[None], p)[0])
    return deg


def in_view_frustum(
    s: Sample, points_m: npt.ArrayLike, fov_h_deg: float = FOV_H_DEG, fov_v_deg: float = FOV_V_DEG
) -> B:
    """Whether each point (m, 3) is inside the HMD's view frustum at sample ``s``."""
    p = _array("in_view_frustum.points_m", points_m, (None, 3))
    inside: B = _frustum(s.gaze_origin_m[None], s.head_forward[None], s.head_up[None], p, (fov_h_deg, fov_v_deg))[0]
    return inside


class Strategy(Protocol):
    """An online predictor: ``reset`` at a trial's start point, then ``update`` once per sample."""

    name: str

    def reset(self, current: int | None) -> None: ...

    def update(self, s: Sample) -> int | None: ...


def _hold(proposed: I64, prev: int) -> I64:
    """Carry the last proposal (NONE = keep) forward, starting from ``prev``."""
    idx = np.where(proposed != NONE, np.arange(len(proposed)), -1)
    last = np.maximum.accumulate(idx) if len(idx) else idx  # most recent sample that proposed a point
    return np.where(last >= 0, proposed[np.maximum(last, 0)], prev).astype(np.int64)


def _positive(where: str, value: float, upper: float = math.inf) -> float:
    if not (math.isfinite(value) and 0 < value <= upper):
        raise InvalidDataError(where, found=value, expected=f"a number in (0, {upper}]")
    return float(value)


class _Held:
    """Shared state: the targets, their k-d tree (Algorithms 1-3, line 1) and P_prev."""

    name: str

    def __init__(self, targets: npt.ArrayLike) -> None:
        self.targets = _array(f"{type(self).__name__}.targets", targets, (None, 3))
        if len(self.targets) == 0 or not np.isfinite(self.targets).all():
            raise InvalidDataError(f"{self.name}.targets", found=self.targets.tolist(), expected="finite (n>=1, 3)")
        self._tree = cKDTree(self.targets)
        self._prev = NONE

    def reset(self, current: int | None) -> None:
        """Start a trial with ``current`` (the start point, or None) as P_prev."""
        if current is not None and not 0 <= current < len(self.targets):
            raise InvalidDataError(f"{self.name}.reset", found=current, expected=f"None or 0..{len(self.targets) - 1}")
        self._prev = NONE if current is None else int(current)

    def update(self, s: Sample) -> int | None:
        # The same vectorised code as run_strategy on a one-row block, so both give identical answers.
        self._prev = int(_hold(self._proposals(SampleArrays.from_samples([s])), self._prev)[0])
        return None if self._prev == NONE else self._prev

    def _nearest(self, hand: F64) -> tuple[F64, I64]:
        dist = np.full(len(hand), np.inf)
        near = np.full(len(hand), NONE, dtype=np.int64)
        ok = np.isfinite(hand).all(axis=1)  # a lost hand tracker proposes nothing
        if ok.any():
            dist[ok], near[ok] = self._tree.query(hand[ok])
        return dist, near

    def _proposals(self, s: SampleArrays) -> I64:
        raise NotImplementedError


class NearestNeighbour(_Held):
    """Algorithm 1 (strategy 1): the point nearest to the hand, every sample (P_prev while the hand is lost)."""

    name = "nearest_neighbour"

    def _proposals(self, s: SampleArrays) -> I64:
        return self._nearest(s.hand_m)[1]


class HandThreshold(_Held):
    """Algorithm 2 (strategy 2): the nearest point when ``||P_next, P_h|| < λd`` (strictly), else P_prev."""

    name = "hand_threshold"

    def __init__(self, targets: npt.ArrayLike, lambda_d_m: float = 0.15) -> None:
        super().__init__(targets)
        self.lambda_d_m = _positive("HandThreshold.lambda_d_m", lambda_d_m)

    def _proposals(self, s: SampleArrays) -> I64:
        dist, near = self._nearest(s.hand_m)
        return np.where(dist < self.lambda_d_m, near, NONE)


class GazeCone(_Held):
    """Algorithm 3 (strategy 3): hand within λd, else the smallest Eq. 1 angle < α in the frustum, else P_prev.

    Missing gaze (NaN) or head pose gives no gaze candidate, so P_prev is kept unless the hand is within λd;
    a lost hand (NaN) is not within λd, so the gaze decides. ``fov_*_deg`` are full angles of the frustum.
    """

    name = "gaze_cone"

    def __init__(
        self,
        targets: npt.ArrayLike,
        lambda_d_m: float = 0.15,
        alpha_deg: float = 60.0,
        fov_h_deg: float = FOV_H_DEG,
        fov_v_deg: float = FOV_V_DEG,
    ) -> None:
        super().__init__(targets)
        self.lambda_d_m = _positive("GazeCone.lambda_d_m", lambda_d_m)
        self.alpha_deg = _positive("GazeCone.alpha_deg", alpha_deg, 180.0)
        self.fov_h_deg = _positive("GazeCone.fov_h_deg", fov_h_deg, 179.0)
        self.fov_v_deg = _positive("GazeCone.fov_v_deg", fov_v_deg, 179.0)
        self._fov = (self.fov_h_deg, self.fov_v_deg)

    def _proposals(self, s: SampleArrays) -> I64:
        dist, near = self._nearest(s.hand_m)
        alpha = _angles(s.gaze_origin_m, s.gaze_dir, self.targets)
        seen = _frustum(s.gaze_origin_m, s.head_forward, s.head_up, self.targets, self._fov)
        ok = seen & (alpha < math.radians(self.alpha_deg))  # Algorithm 3, line 6: frustum and α_i < α
        gaze = np.where(ok.any(axis=1), np.argmin(np.where(ok, alpha, np.inf), axis=1), NONE)
        return np.where(dist < self.lambda_d_m, near, gaze)  # Case 1 (hand) overrides Case 2 (gaze)


@dataclass(frozen=True, eq=False)
class Detections:
    """The prediction after each sample: ``target`` (n,) with -1 (NONE) before anything is predicted."""

    t_ns: I64
    target: I64

    def __post_init__(self) -> None:
        t, g = np.asarray(self.t_ns, dtype=np.int64), np.asarray(self.target, dtype=np.int64)
        if t.ndim != 1 or g.shape != t.shape:
            raise InvalidDataError("Detections", found=f"t_ns {t.shape}, target {g.shape}", expected="two (n,) arrays")
        object.__setattr__(self, "t_ns", t)
        object.__setattr__(self, "target", g)

    def _change_idx(self) -> I64:
        g = self.target
        return np.flatnonzero(np.r_[len(g) > 0, g[1:] != g[:-1]]).astype(np.int64)

    def changes(self) -> list[tuple[int, int]]:
        """(t_ns, target) at every change of the prediction; the first entry is the initial one."""
        return [(int(self.t_ns[i]), int(self.target[i])) for i in self._change_idx()]


def run_strategy(strategy: Strategy, samples: Sequence[Sample] | SampleArrays, start: int) -> Detections:
    """Run a whole trial from start point ``start``; the strategy is left where online feeding would leave it."""
    arr = samples if isinstance(samples, SampleArrays) else SampleArrays.from_samples(samples)
    strategy.reset(start)
    if isinstance(strategy, _Held):
        proposed = [strategy._proposals(arr.rows(a, a + _CHUNK)) for a in range(0, len(arr), _CHUNK)]
        target = _hold(np.concatenate([np.zeros(0, np.int64), *proposed]), strategy._prev)
        if len(target):
            strategy._prev = int(target[-1])
    else:  # any other Strategy: the online interface, one sample at a time
        out = (strategy.update(arr.sample(i)) for i in range(len(arr)))
        target = np.array([NONE if p is None else p for p in out], dtype=np.int64)
    return Detections(arr.t_ns.copy(), target)


def _final_run(det: Detections, desired: int) -> int | None:
    """Index where the final run of ``desired`` (lasting to the end of the trial) starts."""
    g = det.target
    if len(g) == 0 or g[-1] != desired:
        return None
    other = np.flatnonzero(g != desired)
    return int(other[-1]) + 1 if len(other) else 0


def detection_time_s(det: Detections, start_ns: int, desired: int) -> float | None:
    """Q1: seconds from the trial start to the last detection of ``desired`` (the start of its final run).

    None when the trial does not end on ``desired``: the strategy never detected it for good.
    """
    k = _final_run(det, desired)
    return None if k is None else (int(det.t_ns[k]) - int(start_ns)) / 1e9


def intermediate_points(det: Detections, start: int, desired: int) -> int:
    """Q2: changes to points other than ``start`` and ``desired`` before the final detection of ``desired``.

    Each change counts (A→B→A→B counts B twice). If the trial never ends on ``desired``, all changes count.
    """
    k = _final_run(det, desired)
    end = len(det.target) if k is None else k
    return sum(1 for i in det._change_idx() if i < end and int(det.target[i]) not in (start, desired, NONE))

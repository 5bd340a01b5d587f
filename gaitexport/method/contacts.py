"""The feet planted at their contact points, the pelvis's path that follows, and the stride.

Each foot is a rigid sole from the heel to the ball, below the ankle, and the toes beyond the ball
(:class:`gaitexport.model.foot.Foot`). Its orientation in the world is planned: along the walking
direction, without roll, pitched as the step's donors' feet were (:class:`Pitch`). In stance, from
its strike to its foot off, it rolls over the ground as Perry's rockers describe:

* heel rocker: while the foot is toe up (pitch > 0) it turns about its heel, which stays where it
  struck;
* ankle rocker: with the sole flat (pitch 0) the heel and the ball stay, and the shank turns over the
  ankle;
* forefoot rocker: once the heel rises (pitch < 0) the foot turns about its ball, which stays, the
  toes flat on the ground.

The ankle's world path follows from the contact point and the pitch (turned about the heel, or the ball). The pelvis is
where the stance foot's ankle and the poulaine put it: ``P = A - a`` (``A`` the ankle in the world,
``a`` the ankle relative to the pelvis, the retargeted poulaine); in double support, the trailing
foot's and the leading foot's weighed by a smoothstep over the double support (zero slope at its
ends), so that the pelvis moves on without a jump. Each stance foot's ankle target for the inverse
kinematics is then ``A - P``: the poulaine, corrected in double support by what the two feet
disagree. In swing, the target is the poulaine plus a correction that leaves, as a cubic Hermite in
time with value and slope matched, the one of the foot off over the swing's first :data:`RELEASE`,
and comes, in the same way, over its last, to the one the foot needs at its next strike
(horizontally none: the heel lands where the poulaine brings it; vertically the heel on the ground,
reached at :data:`LANDING_SPEED`); where the sole would come within the swing's margin of the ground
(:data:`SWING_CLEARANCE` x sin^2 of the swing's progress), the foot is lifted by a bump of that shape.
Every joint's target is continuous in value and speed across the foot offs, and across the strikes
but for the heel's landing speed.

The stride: each landing is where the poulaine brings the heel, so that the pelvis travels per cycle
what the feet's rolling and the poulaine give (:attr:`ContactPlan.stride`). Every position is a
function of the fraction of the cycle, whatever its duration: the duration is the stride over the
speed (:func:`timed_by_stride`).

Many walks are planned at once (:func:`plan_many`, :func:`settled_events_many`, :func:`placements`, which
the sweep's chunks and the validation use): their numbers stacked a row per walk, every instant of every
walk evaluated in one pass of each array operation, each walk's own tables read through
:mod:`gaitexport.model.interpolation`. No operation mixes two walks' instants, so that each walk's plan is
the same to the bit, planned alone or with others (tested); one walk is planned as a batch of one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import HypothesisError
from ..model.interpolation import interp_rows
from ..model.poulaine import MIRROR_Y, evaluate_loops
from ..model.rotations import axis_rotation
from .retarget import phases_of
from .stance import events_of, events_of_many, smoothstep

if TYPE_CHECKING:
    from ..model.chain import Skeleton
    from ..model.foot import Foot
    from .retarget import Retargeted

__all__ = ["Pitch", "ContactPlan", "Placement", "plan_contacts", "plan_many", "placements", "has_double_support", "settled_events",
           "settled_events_many", "stride_of", "strides_of", "timed_by_stride", "pitches_at", "pitch_rotation", "planned_leg_angles",
           "planned_leg_angles_many", "SWING_CLEARANCE", "PITCH_AXIS", "BATCH_INSTANTS"]

SWING_CLEARANCE = 0.015
"""The clearance the swing foot keeps from the ground at mid-swing (x sin^2 of its progress through the
swing), metres: the toe's minimum clearance in walking, 1.3-1.6 cm (Winter 1992; Begg et al. 2007)."""
PITCH_AXIS = np.array([0.0, -1.0, 0.0])
"""The foot pitches about the world's -y axis: a positive pitch lifts the toe (OpenSim's ankle sign)."""
SIDES = ("left", "right")
_SLOPE_STEP = 1e-4
"""Fraction of the cycle over which the corrections' slopes at the strikes and the foot offs are
taken (one-sided differences: the stance side of each)."""
EVENT_SEARCH = 0.06
"""How far from the donors' recorded events a strike (later) or a foot off (earlier) may be moved, fraction
of the cycle (:func:`settled_events`)."""
MIN_DOUBLE_SUPPORT = 0.02
"""The least double support, fraction of the cycle, that settling the events leaves where the donors
had more (:func:`settled_events`): each foot's load passes to the other over a double support, and
over a vanishing one the pelvis would jump (a person's lasts about 0.10 of the cycle; 0.02 is 20 ms
of a one-second cycle, two frames at 120 fps)."""
_EVENT_CANDIDATES = 31
PELVIS_DAMPING = 0.85
"""The share of the pelvis's forward surge, over a cycle, that the plan keeps: where the rigid feet's
rolling and the poulaines put the pelvis, its forward speed ranges over about 0.4 of its mean (a
person's trunk: about +/-10 %); the rest is damped toward its mean speed, the stance legs taking up
the difference (a few millimetres of their ankles' targets)."""
REACH_CLEARANCE = 0.02
"""The fraction of the leg's length within which an ankle target is held no farther from its hip than
the poulaine (:func:`_no_farther`)."""
LANDING_SPEED = 0.2
"""The heel's downward speed as it reaches the ground, m/s (its horizontal speed is 0 there: the heel
does not skid): a person's heel lands at 0.1-0.3 m/s; at 120 frames per second it comes down its
last 3 mm within two frames."""
RELEASE = 0.2
"""The part of the swing, after its foot off and before its strike, over which a swing foot's target
goes from the stance's correction to none and back to the landing's (cubic Hermites, value and slope
matched): where the two feet's rolling and the poulaines disagree, the correction goes as soon as the
foot is free, so that it never drags the foot through the swing."""
BATCH_INSTANTS = 8_000
"""The most instants of one foot at which walks planned together are evaluated in one go (about 1 kB
each while they are): more walks are planned in groups of at most that many (a walk with more frames
alone); each walk's plan is the same to the bit, alone or with others."""
_SWING_SAMPLES = 64
"""Instants of each swing at which the sole's height is checked for the lift."""
_LIFT_FROM = 0.05
"""The lift bump is fitted where it is at least this fraction of its height (near the swing's ends the
foot is meant to be at the ground)."""


@dataclass(frozen=True)
class Pitch:
    """The feet's pitch over the cycle, radians, toe up positive, by phase of the left loop (the right
    foot's at its own phase, half a cycle later): the step's donors' in swing; in stance the same
    but exactly 0 from the first instant the foot comes flat after its strike to the last before its
    heel rises (the sole flat on the ground: the ankle rocker).

    Attributes
    ----------
    samples : (m,) float array, radians
        The pitch at m phases evenly spaced over [0, 1], periodic (the last equals the first).
    flat : (float, float) or None
        Loop phases from which and to which the stance foot is flat (None: it never is).
    """

    samples: np.ndarray
    flat: tuple[float, float] | None

    @classmethod
    def of(cls, samples: np.ndarray, strike: float, off: float) -> Pitch:
        """The pitch of the donors' ``samples`` (see the class), the stance from loop phase ``strike``
        to ``off``: flat from the first phase after the strike at which the pitch is no longer toe
        up to the last before the foot off at which it is not yet toe down (linear between samples)."""
        grid = np.linspace(0.0, 1.0, len(samples))
        stance = np.mod(np.linspace(strike, strike + (off - strike) % 1.0, 4 * len(samples) + 1), 1.0)
        values = np.interp(stance, grid, samples)
        down = np.flatnonzero(values <= 0.0)
        up = np.flatnonzero(values >= 0.0)
        if not len(down) or not len(up) or up[-1] < down[0]:
            return cls(samples, None)
        first, last = down[0], up[-1]
        start = stance[first] if first == 0 else _crossing(stance[first - 1:first + 1], values[first - 1:first + 1])
        end = stance[last] if last == len(stance) - 1 else _crossing(stance[last:last + 2], values[last:last + 2])
        return cls(samples, (float(start), float(end)))

    def at(self, phase: np.ndarray) -> np.ndarray:
        """(n,) pitch, radians, at (n,) loop phases (any real: the cycle repeats)."""
        phase = np.asarray(phase, float)
        return pitches_at((self,), np.zeros(phase.shape, dtype=np.intp), phase)


def pitches_at(pitches: Sequence[Pitch], rows: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """(n,) the pitch of ``pitches[rows]`` ((n,) ints) at (n,) loop phases, radians: each one's
    :meth:`Pitch.at`, for many at once (the same values)."""
    phase = np.mod(phase, 1.0)
    samples = np.stack([pitch.samples for pitch in pitches])
    grid = np.broadcast_to(np.linspace(0.0, 1.0, samples.shape[1]), samples.shape)
    pitch = interp_rows(phase, rows, grid, samples)
    flat = np.array([pitch.flat if pitch.flat is not None else (np.nan, np.nan) for pitch in pitches])[rows]
    start, end = flat[:, 0], flat[:, 1]
    pitch[np.mod(phase - start, 1.0) <= np.mod(end - start, 1.0)] = 0.0  # never where NaN: no flat part
    return pitch


def pitch_rotation(angles: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations about :data:`PITCH_AXIS` (a foot's pitch, the ankle's dorsiflexion, the toes'
    extension at the ball), positive lifting the toe (OpenSim's sign), for (n,) angles in radians."""
    return axis_rotation(PITCH_AXIS, angles)


def _crossing(phases: np.ndarray, values: np.ndarray) -> float:
    """The phase between two samples at which a linear interpolant of ``values`` reaches 0 (phases
    may wrap past 1)."""
    span = (phases[1] - phases[0]) % 1.0
    fraction = values[0] / (values[0] - values[1]) if values[0] != values[1] else 0.0
    return float((phases[0] + fraction * span) % 1.0)


class Placement(NamedTuple):
    """The planned walk at some instants.

    Attributes
    ----------
    root : (n, 3) float array, metres
        The pelvis centre in the world (x forward, y left, z up; ground at z = 0).
    left, right : (n, 3) float arrays, metres
        The ankles' targets relative to the pelvis centre (the pelvis-centred frame).
    pitch : (n, 2) float array, radians
        The feet's pitch, columns left and right.
    stance : (n, 2) bool array
        Whether each foot is on the ground, columns left and right.
    ball_height : (n, 2) float array, metres
        The balls' heights above the ground, columns left and right.
    margin : (n, 2) float array, metres
        The clearance each foot keeps in swing at that instant (0 in stance).
    swing : (n, 2) float array
        How far each foot is through its swing (0 at its foot off, 1 at its strike; NaN in stance).
    """

    root: np.ndarray
    left: np.ndarray
    right: np.ndarray
    pitch: np.ndarray
    stance: np.ndarray
    ball_height: np.ndarray
    margin: np.ndarray
    swing: np.ndarray


@dataclass(frozen=True)
class ContactPlan:
    """Where a walk's feet land and how its pelvis travels (see the module docstring).

    Attributes
    ----------
    walk : Retargeted
        The retargeted walk it was planned for (its duration may be set afterwards: the plan is a
        function of the fraction of the cycle).
    feet : dict of str to Foot
    pitch : Pitch
    landings : dict of str to (3,) float array, metres
        The heel's contact point at the first strike of each foot from the left's first strike on
        (the left's at x = 0), in the world before the walk's start is put at x = 0.
    stride : float
        The pelvis's travel over a cycle, metres.
    swing : dict of str to (4, 3) float array
        Each foot's swing correction: its value and slope (per cycle) at the foot off, then at the strike.
    lift : dict of str to float
        Each foot's lift at mid-swing, metres.
    offset : float or None
        The pelvis's mean forward place less the stride's steady advance, metres (None: not yet known,
        the pelvis undamped).
    """

    walk: Retargeted
    feet: dict[str, Foot]
    pitch: Pitch
    landings: dict[str, np.ndarray]
    stride: float
    swing: dict[str, np.ndarray]
    lift: dict[str, float]
    offset: float | None = None

    @property
    def swing_duration(self) -> float:
        """Seconds from a foot's foot off to its strike."""
        return (1.0 - _stance_fraction(self.walk)) * self.walk.duration

    def at(self, time: np.ndarray) -> Placement:
        """The planned walk at (n,) times, seconds from the cycle's start (any: the cycles repeat, the
        pelvis travelling a stride each)."""
        return placements((self,), (np.asarray(time, float),))[0]


def _first_strike(plan_walk: Retargeted, side: str) -> float:
    """Fraction of the cycle of a foot's first strike from the left's first (the right's half a cycle
    after it)."""
    strike = events_of(plan_walk).strike_time / plan_walk.duration
    return strike + (0.0 if side == "left" else 0.5)


def _stance_fraction(walk: Retargeted) -> float:
    return events_of(walk).stance / walk.duration


@dataclass(frozen=True)
class _Batch:
    """Walks planned together, one row each: what their plans read, stacked. The plan's own parts
    (landings and on) are NaN until known.

    Attributes
    ----------
    walks : sequence of Retargeted
    feet : sequence of dict of str to Foot
    pitches : sequence of Pitch
    duration, strike, stance : (h,) float arrays
        The cycle, seconds; the left's first strike and the stance, fractions of the cycle.
    points : dict of str to dict of str to (h, 3) float array
        Per side, its feet's ``heel``, ``ball`` and ``sole_ball`` in the foot's frame, metres.
    hip, leg : dict of str to (h,) float array
        Per side, the hip's y (metres, the pelvis centred) and the leg's length (metres).
    landings : dict of str to (h, 3) float array
        :attr:`ContactPlan.landings`.
    stride, offset : (h,) float arrays
        :attr:`ContactPlan.stride`, :attr:`ContactPlan.offset` (NaN: the pelvis undamped).
    swing : dict of str to (h, 4, 3) float array
        :attr:`ContactPlan.swing`.
    lift : dict of str to (h,) float array
        :attr:`ContactPlan.lift`.
    """

    walks: Sequence[Retargeted]
    feet: Sequence[dict[str, Foot]]
    pitches: Sequence[Pitch]
    duration: np.ndarray
    strike: np.ndarray
    stance: np.ndarray
    points: dict[str, dict[str, np.ndarray]]
    hip: dict[str, np.ndarray]
    leg: dict[str, np.ndarray]
    landings: dict[str, np.ndarray]
    stride: np.ndarray
    offset: np.ndarray
    swing: dict[str, np.ndarray]
    lift: dict[str, np.ndarray]

    @classmethod
    def of(cls, walks: Sequence[Retargeted], feet: Sequence[dict[str, Foot]], pitches: Sequence[Pitch]) -> _Batch:
        """The walks with their feet and pitch, nothing planned yet."""
        h = len(walks)
        events_of_many(walks)  # found at once, before each walk's are read
        unknown = np.full(h, np.nan)
        skeletons = [walk.skeleton for walk in walks]
        spacing = np.array([skeleton.hip_spacing for skeleton in skeletons])
        return cls(walks, feet, pitches, np.array([walk.duration for walk in walks]),
                   np.array([_first_strike(walk, "left") for walk in walks]), np.array([_stance_fraction(walk) for walk in walks]),
                   {side: {name: np.array([getattr(foot[side], name) for foot in feet]) for name in ("heel", "ball", "sole_ball")}
                    for side in SIDES},
                   {"left": 0.5 * spacing, "right": -0.5 * spacing},
                   {"left": np.array([skeleton.leg_left for skeleton in skeletons]),
                    "right": np.array([skeleton.leg_right for skeleton in skeletons])},
                   {side: np.full((h, 3), np.nan) for side in SIDES}, unknown, unknown,
                   {side: np.full((h, 4, 3), np.nan) for side in SIDES}, {side: unknown for side in SIDES})

    @classmethod
    def of_plans(cls, plans: Sequence[ContactPlan]) -> _Batch:
        """The plans' walks with all their plans hold."""
        batch = cls.of([plan.walk for plan in plans], [plan.feet for plan in plans], [plan.pitch for plan in plans])
        return replace(batch, landings={side: np.array([plan.landings[side] for plan in plans]) for side in SIDES},
                       stride=np.array([plan.stride for plan in plans]),
                       offset=np.array([np.nan if plan.offset is None else plan.offset for plan in plans]),
                       swing={side: np.array([plan.swing[side] for plan in plans]) for side in SIDES},
                       lift={side: np.array([plan.lift[side] for plan in plans]) for side in SIDES})

    def plan(self, k: int) -> ContactPlan:
        """Row ``k``'s plan."""
        return ContactPlan(self.walks[k], self.feet[k], self.pitches[k], {side: self.landings[side][k] for side in SIDES},
                           float(self.stride[k]), {side: self.swing[side][k] for side in SIDES},
                           {side: float(self.lift[side][k]) for side in SIDES}, float(self.offset[k]))


class _SideState(NamedTuple):
    """One foot of walks of a :class:`_Batch` at (n,) instants (:func:`_states`): its loop phase, pitch
    (radians), whether it is on the ground, the fraction of the cycle since its last strike, the strikes
    before it (since the first), its ankle relative to the pelvis (the poulaine, (n, 3) metres), its
    ankle from its heel's contact point as it rolls ((n, 3) metres: about the heel while the foot is toe
    up, about the ball once it is toe down), its load (its share of the pelvis's support), and its
    pitch's (n, 3, 3) :func:`pitch_rotation`."""

    phase: np.ndarray
    pitch: np.ndarray
    stance: np.ndarray
    since: np.ndarray
    count: np.ndarray
    relative: np.ndarray
    rolled: np.ndarray
    load: np.ndarray
    turned: np.ndarray

    def ankle_world(self, heel: np.ndarray, stride: np.ndarray) -> np.ndarray:
        """(n, 3) the ankle in the world while the foot is on the ground, metres, its first landing's
        heel at ``heel`` ((n, 3) metres) and each later one a ``stride`` ((n,) metres) on."""
        advance = np.zeros_like(heel)
        advance[:, 0] = self.count * stride
        return heel + advance + self.rolled

    def rows(self, rows: np.ndarray) -> _SideState:
        """The state at some of its instants."""
        return _SideState(*(part[rows] for part in self))


def _columns(sides: dict[str, _SideState], name: str) -> np.ndarray:
    return np.stack([getattr(sides[side], name) for side in SIDES], axis=1)


def _turn(turned: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(n, 3) per instant, its (3,) point of a foot ((n, 3) metres) turned by its (n, 3, 3) rotation."""
    return np.einsum("nij,nj->ni", turned, point)


def _states(batch: _Batch, rows: np.ndarray, fraction: np.ndarray) -> dict[str, _SideState]:
    """Both feet of walks ``rows`` ((n,) ints) of the batch at (n,) fractions of their cycles
    (:class:`_SideState`), all their phases found together (the right's half a cycle after the left's)."""
    duration = batch.duration[rows]
    times = np.concatenate([fraction * duration + (0.0 if side == "left" else 0.5 * duration) for side in SIDES])
    both = np.concatenate([rows, rows])
    phases = np.mod(phases_of(batch.walks, both, times), 1.0)
    pitches = pitches_at(batch.pitches, both, phases)
    relatives = evaluate_loops([walk.loop_left for walk in batch.walks], both, phases)
    turned = pitch_rotation(pitches)
    stance_fraction, n = batch.stance[rows], len(fraction)
    states = {}
    for k, side in enumerate(SIDES):
        part = slice(k * n, (k + 1) * n)
        strike = batch.strike[rows] + (0.0 if side == "left" else 0.5)
        count = np.floor(fraction - strike)
        since = fraction - strike - count
        stance = since <= stance_fraction
        relative = relatives[part] * (1.0 if side == "left" else MIRROR_Y)
        points = {name: value[rows] for name, value in batch.points[side].items()}
        on_heel = _turn(turned[part], -points["heel"])
        on_ball = (points["ball"] - points["heel"]) + _turn(turned[part], -points["ball"])
        rolled = np.where((pitches[part] >= 0.0)[:, None], on_heel, on_ball)
        states[side] = _SideState(phases[part], pitches[part], stance, since, count, relative, rolled,
                                  _load(stance_fraction, since, stance), turned[part])
    return states


def _load(stance_fraction: np.ndarray, since: np.ndarray, stance: np.ndarray) -> np.ndarray:
    """(n,) a foot's share of the pelvis's support: rising by a smoothstep over the double support
    after its strike, 1 in single support, falling over the double support before its foot off, 0 in
    swing."""
    double = stance_fraction - 0.5
    rising = smoothstep(since / double)
    falling = smoothstep((stance_fraction - since) / double)
    return np.where(stance, np.minimum(rising, falling), 0.0)


def _pelvis(batch: _Batch, sides: dict[str, _SideState], rows: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """(n, 3) the pelvis centre at (n,) fractions of the cycles of walks ``rows`` where the feet on the
    ground put it, each by its load; forward, damped toward its mean speed by :data:`PELVIS_DAMPING`
    once the plan knows its stride and mean offset."""
    pelvis = sum(state.load[:, None] * (state.ankle_world(batch.landings[side][rows], batch.stride[rows]) - state.relative)
                 for side, state in sides.items())
    offset = batch.offset[rows]
    steady = batch.stride[rows] * fraction + offset
    pelvis[:, 0] = np.where(np.isnan(offset), pelvis[:, 0], PELVIS_DAMPING * pelvis[:, 0] + (1.0 - PELVIS_DAMPING) * steady)
    return pelvis


def _no_farther(batch: _Batch, side: str, rows: np.ndarray, target: np.ndarray, relative: np.ndarray) -> np.ndarray:
    """(n, 3) ankle targets (metres, pelvis-centred) of walks ``rows`` pulled back along their hip's line
    (the pelvis level) to no farther from it than the poulaine ``relative``, where that is within
    :data:`REACH_CLEARANCE` of the leg's length: the retargeting holds the poulaine within the leg's
    reach, the pelvis turning and tilting where it must, and the plan's corrections (a few millimetres
    as the leg straightens for a strike) must not ask the leg for more."""
    hip = np.zeros_like(target)
    hip[:, 1] = batch.hip[side][rows]
    distance = np.linalg.norm(target - hip, axis=1)
    allowed = np.maximum(np.linalg.norm(relative - hip, axis=1), (1.0 - REACH_CLEARANCE) * batch.leg[side][rows])
    return hip + (target - hip) * np.minimum(1.0, allowed / distance)[:, None]


def _hermite(start: np.ndarray, end: np.ndarray, length: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(n, 3) the cubic Hermites from ``start`` to ``end`` ((n, 2, 3): value and slope per cycle) over
    (n,) ``length`` (fractions of the cycle), at (n,) fractions s of them in [0, 1]."""
    s, length = s[:, None], length[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * start[:, 0] + h10 * length * start[:, 1] + h01 * end[:, 0] + h11 * length * end[:, 1]


def _swing_progress(stance: np.ndarray, since: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n,) how far through its swing a foot is at (n,) fractions of the cycle since its strike (0 at its
    foot off, 1 at its next strike; 0 in stance), its walk's stance ``stance`` ((n,) fractions of the
    cycle), and (n,) the swing's length (fraction of the cycle)."""
    length = 1.0 - stance
    return np.clip((since - stance) / length, 0.0, 1.0), length


def _swing_correction(batch: _Batch, side: str, rows: np.ndarray, since: np.ndarray) -> np.ndarray:
    """(n, 3) a swing foot's correction of its poulaine, walks ``rows``, at (n,) fractions of the cycle
    since its strike: from the foot off's (value and slope, :attr:`ContactPlan.swing`) to none over the
    first :data:`RELEASE` of the swing, none, then to the strike's over the last :data:`RELEASE`; and the
    lift."""
    s, length = _swing_progress(batch.stance[rows], since)
    ends, zero = batch.swing[side][rows], np.zeros((len(s), 2, 3))
    correction = np.where((s < RELEASE)[:, None], _hermite(ends[:, :2], zero, RELEASE * length, s / RELEASE), 0.0)
    landing = s > 1.0 - RELEASE
    correction[landing] = _hermite(zero[landing], ends[landing, 2:], RELEASE * length[landing],
                                   (s[landing] - 1.0 + RELEASE) / RELEASE)
    correction[:, 2] += batch.lift[side][rows] * np.sin(np.pi * s) ** 2
    return correction


def _swing_margin(s: np.ndarray) -> np.ndarray:
    """(n,) the clearance a swing foot keeps from the ground, metres, (n,) of the way through its swing."""
    return SWING_CLEARANCE * np.sin(np.pi * s) ** 2


def placements(plans: Sequence[ContactPlan], times: Sequence[np.ndarray]) -> list[Placement]:
    """Per plan, the planned walk at its (n_k,) times, seconds from the cycle's start (any: the cycles
    repeat, the pelvis travelling a stride each): each one's :meth:`ContactPlan.at`, all at once (in
    groups of at most :data:`BATCH_INSTANTS`)."""
    return [placement for group in _groups([len(time) for time in times])
            for placement in _placements(plans[group], times[group])]


def _groups(sizes: Sequence[int]) -> list[slice]:
    """Consecutive runs of items whose sizes (instants) sum to at most :data:`BATCH_INSTANTS` (one item
    at least each)."""
    groups, start, total = [], 0, 0
    for k, size in enumerate(sizes):
        if k > start and total + size > BATCH_INSTANTS:
            groups.append(slice(start, k))
            start, total = k, 0
        total += size
    return [*groups, slice(start, len(sizes))] if len(sizes) else groups


def _placements(plans: Sequence[ContactPlan], times: Sequence[np.ndarray]) -> list[Placement]:
    """:func:`placements`, all in one go."""
    batch = _Batch.of_plans(plans)
    rows = np.concatenate([np.full(len(time), k, dtype=np.intp) for k, time in enumerate(times)])
    fraction = np.concatenate(times) / batch.duration[rows]
    sides = _states(batch, rows, fraction)
    root = _pelvis(batch, sides, rows, fraction)
    targets, ball, margin, swing = {}, {}, {}, {}
    for side, state in sides.items():
        swinging = ~state.stance
        target = state.ankle_world(batch.landings[side][rows], batch.stride[rows]) - root
        correction = _swing_correction(batch, side, rows, state.since)
        target[swinging] = state.relative[swinging] + correction[swinging]
        ankle = root + target
        ball[side] = ankle[:, 2] + _turn(state.turned, batch.points[side]["ball"][rows])[:, 2]
        progress, _ = _swing_progress(batch.stance[rows], state.since)
        margin[side] = np.where(swinging, _swing_margin(progress), 0.0)
        swing[side] = np.where(swinging, progress, np.nan)
        targets[side] = _no_farther(batch, side, rows, target, state.relative)
    whole = Placement(root, targets["left"], targets["right"], _columns(sides, "pitch"), _columns(sides, "stance"),
                      *(np.stack([part["left"], part["right"]], axis=1) for part in (ball, margin, swing)))
    ends = np.cumsum([0, *(len(time) for time in times)])
    return [Placement(*(part[start:stop] for part in whole)) for start, stop in zip(ends[:-1], ends[1:])]


def settled_events(walk: Retargeted, feet: dict[str, Foot], pitch: Pitch) -> Retargeted:
    """The walk with its feet's strike and foot off moved to where its feet can take them: within
    :data:`EVENT_SEARCH` of the cycle after the donors' strike and before their foot off, the instant at
    which the two feet's rolling and poulaines put the pelvis at the same forward speed (the landing
    heel then comes to rest without skidding, the leaving toe starts without a jerk). Each foot's
    (:func:`_implied_speeds`) is found at :data:`_EVENT_CANDIDATES` instants of each window. Where the two
    would leave less than :data:`MIN_DOUBLE_SUPPORT` of double support (and the donors had more), the pair
    of candidates that leaves it with the least sum of the two gaps is taken instead."""
    return settled_events_many((walk,), (feet,), (pitch,))[0]


def settled_events_many(walks: Sequence[Retargeted], feet: Sequence[dict[str, Foot]],
                        pitches: Sequence[Pitch]) -> list[Retargeted]:
    """:func:`settled_events` of each walk (with its feet and pitch), all at once (in groups of at most
    :data:`BATCH_INSTANTS`)."""
    return [walk for group in _groups([4 * _EVENT_CANDIDATES] * len(walks))
            for walk in _settled(walks[group], feet[group], pitches[group])]


def _settled(walks: Sequence[Retargeted], feet: Sequence[dict[str, Foot]], pitches: Sequence[Pitch]) -> list[Retargeted]:
    """:func:`settled_events_many`, all in one go."""
    batch = _Batch.of(walks, feet, pitches)
    search = np.linspace(0.0, EVENT_SEARCH, _EVENT_CANDIDATES)
    strike, off = batch.strike[:, None], batch.strike[:, None] + batch.stance[:, None]
    windows = np.stack([strike + search, off - search], axis=1)  # (h, 2, candidates)
    speeds = _implied_speeds(batch, windows.reshape(len(walks), -1))
    gaps = np.abs(speeds["left"] - speeds["right"]).reshape(windows.shape)
    found = np.array([windows[k, [0, 1], _chosen(windows[k], gaps[k], batch.stance[k])] for k in range(len(walks))])
    found *= batch.duration[:, None]
    phases = np.mod(phases_of(walks, np.repeat(np.arange(len(walks)), 2), found.ravel()), 1.0).reshape(-1, 2)
    settled = [walk.with_events(float(strike), float(off)) for walk, (strike, off) in zip(walks, phases)]
    events_of_many(settled, near=found)
    return settled


def _chosen(window: np.ndarray, gap: np.ndarray, stance: float) -> np.ndarray:
    """(2,) the candidates of a walk's (2, candidates) strike and foot-off windows (fractions of the cycle)
    taken by :func:`settled_events`, from their (2, candidates) speed gaps."""
    chosen = np.argmin(gap, axis=1)
    least = min(stance - 0.5, MIN_DOUBLE_SUPPORT)
    if window[1, chosen[1]] - window[0, chosen[0]] - 0.5 < least:
        allowed = window[1][None, :] - window[0][:, None] - 0.5 >= least - 1e-12
        total = np.where(allowed, gap[0][:, None] + gap[1][None, :], np.inf)
        chosen = np.array(np.unravel_index(np.argmin(total), total.shape))
    return chosen


def _implied_speeds(batch: _Batch, fraction: np.ndarray) -> dict[str, np.ndarray]:
    """Per side, (h, n) the pelvis's forward speed, metres per cycle, at (h, n) fractions of each walk's
    cycle, were that foot planted (rolling at its pitch) and its ankle on its poulaine: d/dt of the
    rolled ankle less the poulaine."""
    h, n = fraction.shape
    both = np.concatenate([fraction + _SLOPE_STEP, fraction - _SLOPE_STEP], axis=1)
    states = _states(batch, np.repeat(np.arange(h), 2 * n), both.ravel())
    speeds = {}
    for side, state in states.items():
        pelvis = (state.rolled[:, 0] - state.relative[:, 0]).reshape(h, 2, n)
        speeds[side] = (pelvis[:, 0] - pelvis[:, 1]) / (2.0 * _SLOPE_STEP)
    return speeds


def has_double_support(walk: Retargeted) -> bool:
    """Whether each foot is on the ground more than half the cycle, so that both are at times (a walk,
    not a run): what :func:`plan_contacts` asks of a walk."""
    return _stance_fraction(walk) > 0.5


def plan_contacts(walk: Retargeted, feet: dict[str, Foot], pitch: Pitch) -> ContactPlan:
    """The contact plan of a retargeted walk (see the module docstring).

    Raises
    ------
    HypothesisError
        A walk without double support (a foot leaves before the other strikes: a run).
    """
    plan = plan_many((walk,), (feet,), (pitch,))[0]
    if isinstance(plan, HypothesisError):
        raise plan
    return plan


def plan_many(walks: Sequence[Retargeted], feet: Sequence[dict[str, Foot]],
              pitches: Sequence[Pitch]) -> list[ContactPlan | HypothesisError]:
    """:func:`plan_contacts` of each walk (with its feet and pitch), all at once: its plan, or the error
    it raises."""
    made: list[ContactPlan | HypothesisError] = [
        HypothesisError("-", "step", f"each foot is on the ground {_stance_fraction(walk):.0%} of the cycle, "
                        "so that neither is at times: the walks chosen run", "give a shorter step or a bent stance")
        for walk in walks]
    ready = [k for k, walk in enumerate(walks) if has_double_support(walk)]
    for group in _groups([_PLAN_INSTANTS] * len(ready)):
        batch = _planned(_Batch.of([walks[k] for k in ready[group]], [feet[k] for k in ready[group]],
                                   [pitches[k] for k in ready[group]]))
        for row, k in enumerate(ready[group]):
            made[k] = batch.plan(row)
    return made


def _planned(batch: _Batch) -> _Batch:
    """The batch with its walks' plans: where the feet land and the stride, the pelvis's mean offset,
    the swing's corrections and lift, from both feet at all the instants they need, found at once."""
    walks = batch.walks
    parts = [np.array([_landing_moments(walk) for walk in walks]), np.broadcast_to(_CYCLE, (len(walks), len(_CYCLE))),
             np.array([_end_instants(walk) for walk in walks]), np.array([_swing_instants(walk) for walk in walks])]
    fraction = np.concatenate(parts, axis=1)
    states = _states(batch, np.repeat(np.arange(len(walks)), fraction.shape[1]), fraction.ravel())
    columns = np.cumsum([0, *(part.shape[1] for part in parts)])
    at_landings, over_cycle, at_ends, over_swings = (
        _part(states, fraction, start, stop) for start, stop in zip(columns[:-1], columns[1:]))
    landings, stride = _landings(at_landings[2])
    batch = replace(batch, landings=landings, stride=stride)
    batch = replace(batch, offset=_mean_offset(batch, *over_cycle))
    batch = replace(batch, swing=_swing_ends(batch, *at_ends), lift={side: np.zeros(len(walks)) for side in SIDES})
    return replace(batch, lift=_lift(batch, *over_swings))


def _part(states: dict[str, _SideState], fraction: np.ndarray,
          start: int, stop: int) -> tuple[np.ndarray, np.ndarray, dict[str, _SideState]]:
    """Columns ``start`` to ``stop`` of the (h, m) instants at which ``states`` are (flattened row by row):
    their walks ((h x k,) ints), their fractions of the cycle and both feet there, walk by walk."""
    h, m = fraction.shape
    index = (np.arange(h)[:, None] * m + np.arange(start, stop)).ravel()
    return (np.repeat(np.arange(h), stop - start), fraction[:, start:stop].ravel(),
            {side: state.rows(index) for side, state in states.items()})


def _landing_moments(walk: Retargeted) -> np.ndarray:
    """(2,) fractions of the cycle: the right's first strike (the left supporting), then the left's next."""
    return np.array([_first_strike(walk, "right"), _first_strike(walk, "left") + 1.0])


def _landings(states: dict[str, _SideState]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Per side, (h, 3) each foot's first heel contact, and (h,) the stride, from both feet of h walks
    at their :func:`_landing_moments`: each heel lands where the poulaine brings it, the pelvis placed by
    the other foot alone (single support ends at a strike), laterally centred."""
    h = len(states["left"].phase) // 2

    def landed(side: str, other: str, at: int) -> np.ndarray:
        """(h, 3) where ``side``'s heel lands at moment ``at`` from ``other``'s heel at the origin (stride 0)."""
        support, coming = states[other].rows(np.arange(h) * 2 + at), states[side].rows(np.arange(h) * 2 + at)
        heel = support.ankle_world(np.zeros((h, 3)), np.zeros(h)) - support.relative + coming.relative - coming.rolled
        heel[:, 2] = 0.0
        return heel

    right = landed("right", "left", 0)
    again = right + landed("left", "right", 1)  # the left's next strike, a stride on
    half = 0.5 * right[:, 1]  # the heels either side of the line between them
    left = np.zeros((h, 3))
    left[:, 1] = -half
    right[:, 1] = half
    return {"left": left, "right": right}, again[:, 0]


def stride_of(walk: Retargeted, feet: dict[str, Foot], pitch: Pitch) -> float:
    """The stride of :func:`plan_contacts` ``(walk, feet, pitch)`` (:attr:`ContactPlan.stride`, metres)
    without the rest of its plan: where the feet land alone (the validation's duration at a walk's
    measured speed). ``walk`` as the main command plans it: its events settled (:func:`settled_events`),
    ``pitch`` its feet's."""
    return float(strides_of([walk], [feet], [pitch])[0])


def strides_of(walks: Sequence[Retargeted], feet: Sequence[dict[str, Foot]], pitches: Sequence[Pitch]) -> np.ndarray:
    """(h,) :func:`stride_of` of each walk with its feet and pitch, metres, all at once (in groups of at
    most :data:`BATCH_INSTANTS`)."""
    strides = []
    for group in _groups([2] * len(walks)):
        moments = np.array([_landing_moments(walk) for walk in walks[group]])
        batch = _Batch.of(walks[group], feet[group], pitches[group])
        strides.append(_landings(_states(batch, np.repeat(np.arange(len(moments)), 2), moments.ravel()))[1])
    return np.concatenate(strides) if strides else np.zeros(0)


_CYCLE = np.arange(_SWING_SAMPLES * 4) / (_SWING_SAMPLES * 4)
"""The fractions of the cycle over which the pelvis's mean place is taken (:func:`_mean_offset`)."""
_PLAN_INSTANTS = 2 + len(_CYCLE) + 8 + 2 * _SWING_SAMPLES
"""The instants at which :func:`_planned` evaluates a walk's feet."""


def _mean_offset(batch: _Batch, rows: np.ndarray, fraction: np.ndarray, sides: dict[str, _SideState]) -> np.ndarray:
    """(h,) the undamped pelvis's mean forward place over a cycle less the stride's steady advance, metres,
    from both feet at :data:`_CYCLE`."""
    ahead = _pelvis(batch, sides, rows, fraction)[:, 0] - batch.stride[rows] * fraction
    return np.mean(ahead.reshape(len(batch.walks), -1), axis=1)


def _end_instants(walk: Retargeted) -> np.ndarray:
    """(8,) fractions of the cycle, per side: just before and at its foot off, at and just after its
    next strike, on the stance's side of each."""
    inside = 1e-9  # on the stance's side of the instant, whatever the rounding of the fractions of the cycle
    instants = []
    for side in SIDES:
        strike = _first_strike(walk, side)
        off = strike + _stance_fraction(walk)
        instants.append([off - _SLOPE_STEP, off - inside, strike + 1.0 + inside, strike + 1.0 + _SLOPE_STEP])
    return np.concatenate(instants)


def _swing_ends(batch: _Batch, rows: np.ndarray, fraction: np.ndarray, sides: dict[str, _SideState]) -> dict[str, np.ndarray]:
    """Per side, (h, 4, 3) its swing correction at its foot off and at its strike: value and slope per
    cycle of the stance correction on each side of the swing, from both feet at the :func:`_end_instants`."""
    h = len(batch.walks)
    pelvis = _pelvis(batch, sides, rows, fraction)
    ends = {}
    for k, side in enumerate(SIDES):
        state = sides[side]
        correction = (state.ankle_world(batch.landings[side][rows], batch.stride[rows]) - pelvis - state.relative).reshape(h, 8, 3)
        at_off_before, at_off, at_strike, after = (correction[:, 4 * k + j] for j in range(4))
        landing = (after - at_strike) / _SLOPE_STEP
        landing[:, 2] -= LANDING_SPEED * batch.duration
        ends[side] = np.stack([at_off, (at_off - at_off_before) / _SLOPE_STEP, at_strike, landing], axis=1)
    return ends


_SWING = (np.arange(_SWING_SAMPLES) + 0.5) / _SWING_SAMPLES
"""How far through its swing a foot is at the instants at which its sole's height is checked (:func:`_lift`)."""


def _swing_instants(walk: Retargeted) -> np.ndarray:
    """(2 x :data:`_SWING_SAMPLES`,) fractions of the cycle: the left's swing at :data:`_SWING`, then the right's."""
    stance = _stance_fraction(walk)
    return np.concatenate([_first_strike(walk, side) + stance + _SWING * (1.0 - stance) for side in SIDES])


def _lift(batch: _Batch, rows: np.ndarray, fraction: np.ndarray, sides: dict[str, _SideState]) -> dict[str, np.ndarray]:
    """Per side, (h,) how much a swing foot's sole (heel and ball) must be lifted at mid-swing, by a sin^2
    bump, to keep its margin (:func:`_swing_margin`) over the swing, metres (0 when it does), from both
    feet at the :func:`_swing_instants`."""
    h = len(batch.walks)
    pelvis = _pelvis(batch, sides, rows, fraction)
    bump = np.sin(np.pi * _SWING) ** 2
    fitted = bump >= _LIFT_FROM
    lift = {}
    for k, side in enumerate(SIDES):
        mine = (np.arange(h)[:, None] * 2 * _SWING_SAMPLES + k * _SWING_SAMPLES + np.arange(_SWING_SAMPLES)).ravel()
        state, walk = sides[side].rows(mine), rows[mine]
        ankle = pelvis[mine] + state.relative + _swing_correction(batch, side, walk, state.since)
        points = batch.points[side]
        sole = ankle[:, 2] + np.minimum(_turn(state.turned, points["heel"][walk])[:, 2],
                                        _turn(state.turned, points["sole_ball"][walk])[:, 2])
        progress, _ = _swing_progress(batch.stance[walk], state.since)
        short = (_swing_margin(progress) - sole).reshape(h, _SWING_SAMPLES)
        lift[side] = np.maximum(0.0, np.max(short[:, fitted] / bump[fitted], axis=1))
    return lift


def timed_by_stride(plan: ContactPlan) -> ContactPlan:
    """The plan with its walk's duration (or, for a cadence hypothesis, its speed) set by its stride,
    so that duration x speed = :attr:`ContactPlan.stride`."""
    walk = plan.walk
    if walk.timing == "cadence hypothesis":
        speed = plan.stride / walk.duration
        timed = walk.retimed(speed=speed, hypotheses=replace(walk.hypotheses, speed=speed))
    else:
        timed = walk.retimed(duration=plan.stride / walk.speed,
                             timing=f"{walk.timing}; duration from the stride of the planted feet")
    return replace(plan, walk=timed)


def planned_leg_angles(plan: ContactPlan, side: str, samples: int) -> np.ndarray:
    """(3, samples) a side's sagittal hip flexion, knee flexion and ankle dorsiflexion, radians (clinical
    signs: flexion and dorsiflexion positive), over ``samples`` points of the cycle from that side's foot
    strike to the next, of a contact plan: the two-link leg's angles that put its ankle on the plan's
    target with the pelvis level (the knee from the hip-ankle distance, the hip from that line's pitch
    and the thigh's angle to it), the ankle the planned foot's pitch against the shank's.

    This is what the inverse kinematics solves up to the pelvis's tilt, list and rotation and the hip's
    adduction and rotation, which its secondary tasks hold near the rest posture (a cheaper exact path
    than the solve: no joint's angle depends on the frames before it)."""
    return planned_leg_angles_many([plan], [side], samples)[0]


def planned_leg_angles_many(plans: Sequence[ContactPlan], sides: Sequence[str], samples: int) -> list[np.ndarray]:
    """:func:`planned_leg_angles` of each plan and its side, the plans evaluated at once."""
    times = [events_of(plan.walk).times(side)[0] + np.linspace(0.0, 1.0, samples) * plan.walk.duration
             for plan, side in zip(plans, sides)]
    return [_leg_angles(plan.walk.skeleton, side, placement)
            for plan, side, placement in zip(plans, sides, placements(plans, times))]


def _leg_angles(skeleton: Skeleton, side: str, placement: Placement) -> np.ndarray:
    """(3, n) :func:`planned_leg_angles` of a side of a skeleton from its plan at n instants."""
    k = SIDES.index(side)
    femur, tibia = (skeleton.femur_left, skeleton.tibia_left) if side == "left" else (skeleton.femur_right, skeleton.tibia_right)
    hip = np.array([0.0, (0.5 if side == "left" else -0.5) * skeleton.hip_spacing, 0.0])
    line = (placement.left if side == "left" else placement.right) - hip
    reach = np.minimum(np.linalg.norm(line, axis=1), femur + tibia)
    knee = np.pi - np.arccos(np.clip((femur**2 + tibia**2 - reach**2) / (2.0 * femur * tibia), -1.0, 1.0))
    thigh_to_line = np.arccos(np.clip((femur**2 + reach**2 - tibia**2) / (2.0 * femur * reach), -1.0, 1.0))
    hip_flexion = np.arctan2(line[:, 0], -line[:, 2]) + thigh_to_line
    ankle = placement.pitch[:, k] + knee - hip_flexion  # the shank leans forward by knee - hip
    return np.stack([hip_flexion, knee, ankle])

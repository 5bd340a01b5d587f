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

The ankle's world path follows from the contact point and the pitch (:func:`roll`). The pelvis is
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
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import HypothesisError
from ..model.poulaine import MIRROR_Y
from ..model.rotations import axis_rotation
from .stance import events_of, smoothstep

if TYPE_CHECKING:
    from ..model.chain import Skeleton
    from ..model.foot import Foot
    from .retarget import Retargeted

__all__ = ["Pitch", "ContactPlan", "Placement", "plan_contacts", "has_double_support", "settled_events", "stride_of", "timed_by_stride",
           "roll", "pitch_rotation", "planned_leg_angles", "SWING_CLEARANCE", "PITCH_AXIS"]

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
        phase = np.mod(phase, 1.0)
        pitch = np.interp(phase, np.linspace(0.0, 1.0, len(self.samples)), self.samples)
        if self.flat is not None:
            start, end = self.flat
            pitch[np.mod(phase - start, 1.0) <= (end - start) % 1.0] = 0.0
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


def roll(foot: Foot, pitch: np.ndarray) -> np.ndarray:
    """(n, 3) the ankle's place in the world from the heel's contact point, metres, at (n,) pitches
    (radians) of a foot in stance: about the heel while it is toe up, about the ball once it is toe
    down (the ball ``ball - heel`` ahead of the heel, as it lay when the sole was flat); the same at
    pitch 0."""
    turned = pitch_rotation(pitch)
    on_heel = turned @ -foot.heel
    on_ball = (foot.ball - foot.heel) + turned @ -foot.ball
    return np.where((pitch >= 0.0)[:, None], on_heel, on_ball)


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
        fraction = np.asarray(time, float) / self.walk.duration
        sides = {side: _side_state(self, side, fraction) for side in SIDES}
        root = _pelvis(self, sides, fraction)
        targets, ball, margin, swing = {}, {}, {}, {}
        for side, state in sides.items():
            swinging = ~state.stance
            target = state.ankle_world - root
            correction = _swing_correction(self, side, state.since)
            target[swinging] = state.relative[swinging] + correction[swinging]
            ankle = root + target
            ball[side] = ankle[:, 2] + (pitch_rotation(state.pitch) @ self.feet[side].ball)[:, 2]
            margin[side] = np.where(swinging, _swing_margin(self, side, state.since), 0.0)
            swing[side] = np.where(swinging, _swing_progress(self, state.since)[0], np.nan)
            targets[side] = _no_farther(self.walk.skeleton, side, target, state.relative)
        return Placement(root, targets["left"], targets["right"], _columns(sides, "pitch"), _columns(sides, "stance"),
                         *(np.stack([part["left"], part["right"]], axis=1) for part in (ball, margin, swing)))


def _no_farther(skeleton: Skeleton, side: str, target: np.ndarray, relative: np.ndarray) -> np.ndarray:
    """(n, 3) ankle targets (metres, pelvis-centred) pulled back along their hip's line (the pelvis
    level) to no farther from it than the poulaine ``relative``, where that is within
    :data:`REACH_CLEARANCE` of the leg's length: the retargeting holds the poulaine within the leg's
    reach, the pelvis turning and tilting where it must, and the plan's corrections (a few millimetres
    as the leg straightens for a strike) must not ask the leg for more."""
    sign = 1.0 if side == "left" else -1.0
    hip = np.array([0.0, sign * 0.5 * skeleton.hip_spacing, 0.0])
    leg = skeleton.leg_left if side == "left" else skeleton.leg_right
    distance = np.linalg.norm(target - hip, axis=1)
    allowed = np.maximum(np.linalg.norm(relative - hip, axis=1), (1.0 - REACH_CLEARANCE) * leg)
    return hip + (target - hip) * np.minimum(1.0, allowed / distance)[:, None]


class _SideState(NamedTuple):
    """One foot at some instants (:func:`_side_state`)."""

    phase: np.ndarray
    pitch: np.ndarray
    stance: np.ndarray
    since: np.ndarray
    relative: np.ndarray
    ankle_world: np.ndarray
    load: np.ndarray


def _columns(sides: dict[str, _SideState], name: str) -> np.ndarray:
    return np.stack([getattr(sides[side], name) for side in SIDES], axis=1)


def _first_strike(plan_walk: Retargeted, side: str) -> float:
    """Fraction of the cycle of a foot's first strike from the left's first (the right's half a cycle
    after it)."""
    strike = events_of(plan_walk).strike_time / plan_walk.duration
    return strike + (0.0 if side == "left" else 0.5)


def _stance_fraction(walk: Retargeted) -> float:
    return events_of(walk).stance / walk.duration


def _side_state(plan: ContactPlan, side: str, fraction: np.ndarray, landing: np.ndarray | None = None) -> _SideState:
    """A foot at (n,) fractions of the cycle: its loop phase, pitch, whether it is on the ground, the
    fraction of the cycle since its last strike, its ankle relative to the pelvis (the poulaine), its
    ankle in the world while on the ground (from its landing, ``landing`` or the plan's, and its
    stride), and its load (its share of the pelvis's support)."""
    walk = plan.walk
    strike = _first_strike(walk, side)
    count = np.floor(fraction - strike)
    since = fraction - strike - count
    stance = since <= _stance_fraction(walk)
    phase = np.mod(walk.phases_at(fraction * walk.duration + (0.0 if side == "left" else 0.5 * walk.duration)), 1.0)
    pitch = plan.pitch.at(phase)
    relative = walk.loop_left.evaluate(phase) * (1.0 if side == "left" else MIRROR_Y)
    heel = plan.landings[side] if landing is None else landing
    ankle = heel + np.outer(count, [plan.stride, 0.0, 0.0]) + roll(plan.feet[side], pitch)
    return _SideState(phase, pitch, stance, since, relative, ankle, _load(walk, since, stance))


def _load(walk: Retargeted, since: np.ndarray, stance: np.ndarray) -> np.ndarray:
    """(n,) a foot's share of the pelvis's support: rising by a smoothstep over the double support
    after its strike, 1 in single support, falling over the double support before its foot off, 0 in
    swing."""
    double = _stance_fraction(walk) - 0.5
    rising = smoothstep(since / double)
    falling = smoothstep((_stance_fraction(walk) - since) / double)
    return np.where(stance, np.minimum(rising, falling), 0.0)


def _pelvis(plan: ContactPlan, sides: dict[str, _SideState], fraction: np.ndarray) -> np.ndarray:
    """(n, 3) the pelvis centre at (n,) fractions of the cycle where the feet on the ground put it, each
    by its load; forward, damped toward its mean speed by :data:`PELVIS_DAMPING` once the plan knows
    its stride and mean offset."""
    pelvis = sum(state.load[:, None] * (state.ankle_world - state.relative) for state in sides.values())
    if plan.offset is not None:
        steady = plan.stride * fraction + plan.offset
        pelvis[:, 0] = PELVIS_DAMPING * pelvis[:, 0] + (1.0 - PELVIS_DAMPING) * steady
    return pelvis


def _hermite(start: np.ndarray, end: np.ndarray, length: float, s: np.ndarray) -> np.ndarray:
    """(n, 3) the cubic Hermite from ``start`` to ``end`` ((value, slope per cycle) pairs, (2, 3)) over
    ``length`` (a fraction of the cycle), at (n,) fractions s of it in [0, 1]."""
    s = s[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * start[0] + h10 * length * start[1] + h01 * end[0] + h11 * length * end[1]


def _swing_progress(plan: ContactPlan, since: np.ndarray) -> tuple[np.ndarray, float]:
    """(n,) how far through its swing a foot is at (n,) fractions of the cycle since its strike (0 at its
    foot off, 1 at its next strike; 0 in stance), and the swing's length (fraction of the cycle)."""
    stance = _stance_fraction(plan.walk)
    length = 1.0 - stance
    return np.clip((since - stance) / length, 0.0, 1.0), length


def _swing_correction(plan: ContactPlan, side: str, since: np.ndarray) -> np.ndarray:
    """(n, 3) a swing foot's correction of its poulaine at (n,) fractions of the cycle since its strike:
    from the foot off's (value and slope, :attr:`ContactPlan.swing`) to none over the first
    :data:`RELEASE` of the swing, none, then to the strike's over the last :data:`RELEASE`; and the lift."""
    s, length = _swing_progress(plan, since)
    ends, zero = plan.swing[side], np.zeros((2, 3))
    correction = np.where((s < RELEASE)[:, None], _hermite(ends[:2], zero, RELEASE * length, s / RELEASE), 0.0)
    landing = s > 1.0 - RELEASE
    correction[landing] = _hermite(zero, ends[2:], RELEASE * length, (s[landing] - 1.0 + RELEASE) / RELEASE)
    correction[:, 2] += plan.lift[side] * np.sin(np.pi * s) ** 2
    return correction


def _swing_margin(plan: ContactPlan, side: str, since: np.ndarray) -> np.ndarray:
    """(n,) the clearance a swing foot keeps from the ground, metres."""
    s, _ = _swing_progress(plan, since)
    return SWING_CLEARANCE * np.sin(np.pi * s) ** 2


def settled_events(walk: Retargeted, feet: dict[str, Foot], pitch: Pitch) -> Retargeted:
    """The walk with its feet's strike and foot off moved to where its feet can take them: within
    :data:`EVENT_SEARCH` of the cycle after the donors' strike and before their foot off, the instant at
    which the two feet's rolling and poulaines put the pelvis at the same forward speed (the landing
    heel then comes to rest without skidding, the leaving toe starts without a jerk). Each foot's
    (:func:`_implied_speed`) is found at :data:`_EVENT_CANDIDATES` instants of each window. Where the two
    would leave less than :data:`MIN_DOUBLE_SUPPORT` of double support (and the donors had more), the pair
    of candidates that leaves it with the least sum of the two gaps is taken instead."""
    provisional = ContactPlan(walk, feet, pitch, {side: np.zeros(3) for side in SIDES}, 0.0, {}, {})
    stance = _stance_fraction(walk)
    strike, off = _first_strike(walk, "left"), _first_strike(walk, "left") + stance
    windows = np.stack([strike + np.linspace(0.0, EVENT_SEARCH, _EVENT_CANDIDATES),
                        off - np.linspace(0.0, EVENT_SEARCH, _EVENT_CANDIDATES)])
    speeds = {side: _implied_speed(provisional, side, windows.ravel()).reshape(windows.shape) for side in SIDES}
    gap = np.abs(speeds["left"] - speeds["right"])
    chosen = np.argmin(gap, axis=1)
    least = min(stance - 0.5, MIN_DOUBLE_SUPPORT)
    if windows[1, chosen[1]] - windows[0, chosen[0]] - 0.5 < least:
        allowed = windows[1][None, :] - windows[0][:, None] - 0.5 >= least - 1e-12
        total = np.where(allowed, gap[0][:, None] + gap[1][None, :], np.inf)
        chosen = np.array(np.unravel_index(np.argmin(total), total.shape))
    found = windows[[0, 1], chosen]
    phases = np.mod(walk.phases_at(found * walk.duration), 1.0)
    return replace(walk, strike_phase=float(phases[0]), off_phase=float(phases[1]))


def _implied_speed(plan: ContactPlan, side: str, fraction: np.ndarray) -> np.ndarray:
    """(n,) the pelvis's forward speed, metres per cycle, at (n,) fractions of the cycle, were a foot
    planted (rolling at its pitch) and its ankle on its poulaine: d/dt of ``roll - a``."""
    state = _side_state(plan, side, np.concatenate([fraction + _SLOPE_STEP, fraction - _SLOPE_STEP]))
    pelvis = (roll(plan.feet[side], state.pitch)[:, 0] - state.relative[:, 0]).reshape(2, -1)
    return (pelvis[0] - pelvis[1]) / (2.0 * _SLOPE_STEP)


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
    if not has_double_support(walk):
        raise HypothesisError("-", "step", f"each foot is on the ground {_stance_fraction(walk):.0%} of the cycle, "
                              "so that neither is at times: the walks chosen run", "give a shorter step or a bent stance")
    landings, stride = _landings(walk, feet, pitch)
    plan = ContactPlan(walk, feet, pitch, landings, stride, {}, {side: 0.0 for side in SIDES})
    plan = replace(plan, offset=_mean_offset(plan))
    plan = replace(plan, swing=_swing_ends(plan))
    return replace(plan, lift=_lift(plan))


def _landings(walk: Retargeted, feet: dict[str, Foot], pitch: Pitch) -> tuple[dict[str, np.ndarray], float]:
    """Each foot's first heel contact and the stride: each heel lands where the poulaine brings it,
    the pelvis placed by the other foot alone (single support ends at a strike), laterally centred."""
    right_strike, left_again = _first_strike(walk, "right"), _first_strike(walk, "left") + 1.0
    provisional = ContactPlan(walk, feet, pitch, {side: np.zeros(3) for side in SIDES}, 0.0, {}, {})

    moments = np.array([right_strike, left_again])  # the right lands (the left supporting), then the left
    states = {side: _side_state(provisional, side, moments) for side in SIDES}

    def landed(side: str, other: str, at: int) -> np.ndarray:
        """Where ``side``'s heel lands at moment ``at`` from ``other``'s heel at the origin (stride 0)."""
        support, coming = states[other], states[side]
        heel = support.ankle_world[at] - support.relative[at] + coming.relative[at] - roll(feet[side], coming.pitch[at:at + 1])[0]
        return np.array([heel[0], heel[1], 0.0])

    right = landed("right", "left", 0)
    again = right + landed("left", "right", 1)  # the left's next strike, a stride on
    half = 0.5 * right[1]  # the heels either side of the line between them
    return {"left": np.array([0.0, -half, 0.0]), "right": np.array([right[0], half, 0.0])}, float(again[0])


def stride_of(walk: Retargeted, feet: dict[str, Foot], pitch: Pitch) -> float:
    """The stride of :func:`plan_contacts` ``(walk, feet, pitch)`` (:attr:`ContactPlan.stride`, metres)
    without the rest of its plan: where the feet land alone (the validation's duration at a walk's
    measured speed). ``walk`` as the main command plans it: its events settled (:func:`settled_events`),
    ``pitch`` its feet's."""
    return _landings(walk, feet, pitch)[1]


def _mean_offset(plan: ContactPlan) -> float:
    """The undamped pelvis's mean forward place over a cycle less the stride's steady advance, metres."""
    fraction = np.arange(_SWING_SAMPLES * 4) / (_SWING_SAMPLES * 4)
    sides = {side: _side_state(plan, side, fraction) for side in SIDES}
    return float(np.mean(_pelvis(plan, sides, fraction)[:, 0] - plan.stride * fraction))


def _swing_ends(plan: ContactPlan) -> dict[str, np.ndarray]:
    """Per side, (4, 3) its swing correction at its foot off and at its strike: value and slope per cycle
    of the stance correction on each side of the swing (:func:`_correction`), both sides' at once."""
    inside = 1e-9  # on the stance's side of the instant, whatever the rounding of the fractions of the cycle
    instants = {}
    for side in SIDES:
        strike = _first_strike(plan.walk, side)
        off = strike + _stance_fraction(plan.walk)
        instants[side] = np.array([off - _SLOPE_STEP, off - inside, strike + 1.0 + inside, strike + 1.0 + _SLOPE_STEP])
    fraction = np.concatenate(list(instants.values()))
    sides = {side: _side_state(plan, side, fraction) for side in SIDES}
    pelvis = _pelvis(plan, sides, fraction)
    ends = {}
    for k, side in enumerate(SIDES):
        rows = slice(4 * k, 4 * k + 4)
        at_off_before, at_off, at_strike, after = sides[side].ankle_world[rows] - pelvis[rows] - sides[side].relative[rows]
        landing = (after - at_strike) / _SLOPE_STEP - np.array([0.0, 0.0, LANDING_SPEED * plan.walk.duration])
        ends[side] = np.array([at_off, (at_off - at_off_before) / _SLOPE_STEP, at_strike, landing])
    return ends


def _lift(plan: ContactPlan) -> dict[str, float]:
    """Per side, how much a swing foot's sole (heel and ball) must be lifted at mid-swing, by a sin^2
    bump, to keep its margin (:func:`_swing_margin`) over the swing, metres (0 when it does)."""
    stance = _stance_fraction(plan.walk)
    s = (np.arange(_SWING_SAMPLES) + 0.5) / _SWING_SAMPLES
    fraction = np.concatenate([_first_strike(plan.walk, side) + stance + s * (1.0 - stance) for side in SIDES])
    sides = {other: _side_state(plan, other, fraction) for other in SIDES}
    pelvis = _pelvis(plan, sides, fraction)
    bump = np.sin(np.pi * s) ** 2
    fitted = bump >= _LIFT_FROM
    lift = {}
    for k, side in enumerate(SIDES):
        rows = slice(k * _SWING_SAMPLES, (k + 1) * _SWING_SAMPLES)
        state = sides[side]
        ankle = pelvis[rows] + state.relative[rows] + _swing_correction(plan, side, state.since[rows])
        turned = pitch_rotation(state.pitch[rows])
        sole = ankle[:, 2] + np.minimum((turned @ plan.feet[side].heel)[:, 2], (turned @ plan.feet[side].sole_ball)[:, 2])
        short = _swing_margin(plan, side, state.since[rows]) - sole
        lift[side] = float(max(0.0, np.max(short[fitted] / bump[fitted])))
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
    walk = plan.walk
    strike, _ = events_of(walk).times(side)
    placement = plan.at(strike + np.linspace(0.0, 1.0, samples) * walk.duration)
    skeleton = walk.skeleton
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

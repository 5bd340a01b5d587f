"""When each foot is on the ground, and where its ankle is planted: the stance events of a
retargeted walk, the ankle targets of the inverse kinematics with both feet planted in double
support, and the cycle's timing that follows from them.

Events: a foot strikes the ground at the poulaine's characteristic point 2 (the foremost) and
leaves it at point 4 (the hindmost): in the default database, point 2 falls within 0.03 of the
cycle of the walks' recorded foot strikes and point 4 within 0.02 of their toe offs. A foot is in
stance while its ankle is between the two along its loop.

Double support: the two ankles' poulaines, replayed as they are, move apart by 3 cm (Lucy) to
4 cm (an adult) during double support (the captured trailing ankle rolls forward over its toes),
so that both cannot stay planted. The trailing ankle's target is therefore carried with the
leading one from the leading foot's strike to its own toe off (their horizontal offset held), and
the difference fades out over :data:`SWING_BLEND` of the cycle of the swing that follows (the swing
foot is free); the heights are the poulaine's.

Timing: with the ankles planted, the pelvis travels in a cycle twice what the ankle travels back
along its loop from its strike to the other foot's (:func:`planted_stride`), 0.89 (the adult and
child descriptors) to 1.07 (Lucy) of the stride the retargeting's timing gives (the captured ankle
rolls over the heel and the toes: docs/conventions.md, "Timing"). The cycle's duration is that
stride over the hypothesis's speed, so that the mean speed is the hypothesis's
(:func:`planted_timing`); a cadence hypothesis keeps its duration and the speed follows.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .retarget import Retargeted

__all__ = ["Events", "events_of", "in_stance", "stance_of", "phases_of", "planted_targets", "planted_stride",
           "planted_timing", "smoothstep", "SWING_BLEND"]


SWING_BLEND = 0.15
"""Fraction of the cycle, after a toe off, over which the trailing ankle returns to its poulaine."""
_EVENT_GRID = 4000
"""Samples of one cycle between which the event times are interpolated (linearly: the left
ankle's phase has kinks at the characteristic points, so that this places an event up to 2e-5 of
the cycle from where the phase reaches it exactly)."""
_EVENT_BLOCK = 50
"""Cells of that grid in each block of the coarse search (:func:`_times_at`); divides :data:`_EVENT_GRID`."""
_GUESSED_CELLS = 3
"""Cells of that grid tried first around each phase's own fraction of the cycle (:func:`_times_at`)."""


@dataclass(frozen=True)
class Events:
    """The left foot's events in one cycle (the right's are half a cycle earlier).

    Attributes
    ----------
    strike, off : float
        Loop phases of the foot strike (point 2) and the toe off (point 4).
    strike_time, off_time : float
        Seconds from the cycle's start (point 1) at which the left ankle reaches them.
    duration : float
        The cycle, seconds.
    """

    strike: float
    off: float
    strike_time: float
    off_time: float
    duration: float

    def times(self, side: str) -> tuple[float, float]:
        """Strike and off times of a side ("left" or "right") within one cycle, seconds in [0, duration)."""
        shift = 0.0 if side == "left" else 0.5 * self.duration
        return (self.strike_time - shift) % self.duration, (self.off_time - shift) % self.duration


def events_of(walk: Retargeted) -> Events:
    """The stance events of a retargeted walk, from its poulaine's characteristic points (found once
    per walk, kept in ``walk.derived``; a retimed copy's are its original's, scaled to its duration:
    the instants are the same fractions of the cycle)."""
    if "events" not in walk.derived:
        strike, off = float(walk.loop_left.phases[1]), float(walk.loop_left.phases[3])
        timed = walk.derived.get("event_times")
        if timed is None:
            timed = walk.derived["event_times"] = (walk.duration, *_times_at(walk, np.array([strike, off])).tolist())
        duration, strike_time, off_time = timed
        if duration != walk.duration:
            strike_time, off_time = strike_time / duration * walk.duration, off_time / duration * walk.duration
        walk.derived["events"] = Events(strike, off, strike_time, off_time, walk.duration)
    return walk.derived["events"]


def _times_at(walk: Retargeted, phases: np.ndarray) -> np.ndarray:
    """(k,) seconds within the cycle at which the left ankle reaches (k,) loop phases in [0, 1)
    (its phase rises from 0 to 1 over the cycle): the phases interpolated linearly between the
    samples of :data:`_EVENT_GRID` cells that bracket them, the same as over all the samples. The
    samples around the fraction of the cycle equal to each phase are tried first (where placement
    "segments" puts the characteristic points: the events); else a phase's own block of
    :data:`_EVENT_BLOCK` cells is found on every block's first sample, and only its samples are
    computed."""
    grid = np.linspace(0.0, walk.duration, _EVENT_GRID + 1)
    cells = np.minimum(np.maximum((phases * _EVENT_GRID).astype(int) - 1, 0), _EVENT_GRID - _GUESSED_CELLS)
    sample = grid[(cells[:, None] + np.arange(_GUESSED_CELLS + 1)).ravel()]
    reached = walk.phases_at(sample).reshape(len(phases), -1)
    if not np.all((reached[:, 0] <= phases) & (phases < reached[:, -1])):
        starts = walk.phases_at(grid[::_EVENT_BLOCK])
        blocks = np.minimum(np.maximum(np.searchsorted(starts, phases, side="right") - 1, 0), len(starts) - 2)
        sample = grid[(blocks[:, None] * _EVENT_BLOCK + np.arange(_EVENT_BLOCK + 1)).ravel()]
        reached = walk.phases_at(sample).reshape(len(phases), -1)
    sample = sample.reshape(len(phases), -1)
    return np.array([np.interp(phase, r, t) for phase, r, t in zip(phases, reached, sample)])


def in_stance(walk: Retargeted, time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whether each foot is in stance at the given times: left and right (n,) bool arrays."""
    (left, _), (right, _) = (stance_of(walk, time, side) for side in ("left", "right"))
    return left, right


def stance_of(walk: Retargeted, time: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
    """(n,) bool arrays: a side's foot in stance at the given times, and in its first half (heel down)."""
    events = events_of(walk)
    strike, off = events.times(side)
    since = np.mod(np.asarray(time, float) - strike, walk.duration)
    length = (off - strike) % walk.duration
    return since <= length, since < 0.5 * length


def smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.minimum(np.maximum(x, 0.0), 1.0)  # np.clip's values at half its cost
    return x * x * (3.0 - 2.0 * x)


def _carry_times(walk: Retargeted, events: Events, time: np.ndarray,
                 trailing: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """When the ``trailing`` side's target is carried with the other ankle (see :func:`_carried`): per
    time, the instant whose ankles give the shift, the leading foot's last strike, and the weight of
    the shift (1 in double support, fading out after the toe off); None without double support."""
    leading = "right" if trailing == "left" else "left"
    strike = events.times(leading)[0]
    off = events.times(trailing)[1]
    overlap = (off - strike) % walk.duration
    if overlap >= 0.5 * walk.duration:  # no double support: the trailing foot leaves before the other strikes
        return None
    since = np.mod(time - strike, walk.duration)
    start = time - since
    fading = np.maximum(since - overlap, 0.0) / (SWING_BLEND * walk.duration)
    return np.where(since <= overlap, time, start + overlap), start, 1.0 - smoothstep(fading)


def _carried(now: tuple[np.ndarray, np.ndarray], then: tuple[np.ndarray, np.ndarray], weight: np.ndarray,
             trailing: str) -> np.ndarray:
    """(n, 3) shift of the ``trailing`` side's target that carries it with the other ankle in double
    support, fading out after its toe off (metres; z is 0), from both ankles (left, right) at the
    instants and strikes of :func:`_carry_times` and its weight."""
    leading = "right" if trailing == "left" else "left"
    shift = (_side(now, leading) - _side(then, leading)) - (_side(now, trailing) - _side(then, trailing))
    result = shift * weight[:, None]
    result[:, 2] = 0.0
    return result


def _side(pair: tuple[np.ndarray, np.ndarray], side: str) -> np.ndarray:
    return pair[0] if side == "left" else pair[1]


def planted_targets(walk: Retargeted, time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ankle targets of the inverse kinematics: the poulaines at the given times, the trailing
    ankle carried with the leading one in double support (see the module docstring).

    Parameters
    ----------
    walk : Retargeted
    time : (n,) float array, seconds

    Returns
    -------
    left, right : (n, 3) float arrays, metres, pelvis-centred frame
    """
    time = np.asarray(time, float)
    events = events_of(walk)
    carries = {side: _carry_times(walk, events, time, side) for side in ("left", "right")}
    blocks = [time] + [t for carry in carries.values() if carry is not None for t in carry[:2]]
    instants = np.concatenate(blocks)
    both = walk.phases_at(np.concatenate([instants, instants + 0.5 * walk.duration]))  # every instant at once
    phases = both[:len(instants)], both[len(instants):]  # the left ankle's, the right's
    walk.derived["target_phases"] = (time.copy(), phases[0][:len(time)], phases[1][:len(time)])  # for _wanted
    ankles = walk.ankles_of(*phases)  # (left, right) per block of n
    blocks = [tuple(a[k * len(time):(k + 1) * len(time)] for a in ankles) for k in range(len(blocks))]
    targets, used = list(blocks[0]), 1
    for column, (side, carry) in enumerate(carries.items()):
        if carry is not None:
            targets[column] = targets[column] + _carried(blocks[used], blocks[used + 1], carry[2], side)
            used += 2
    return targets[0], targets[1]


def phases_of(walk: Retargeted, time: np.ndarray, side: str) -> np.ndarray:
    """(n,) phases of the left loop at a side's (n,) instants (the right's half a cycle later): those
    :func:`planted_targets` found when ``time`` ends the times it was given (a walk's frames, after a
    loop's warm-up), else found again."""
    kept = walk.derived.get("target_phases")
    if kept is not None and len(kept[0]) >= len(time) and np.array_equal(kept[0][len(kept[0]) - len(time):], time):
        return kept[1 if side == "left" else 2][len(kept[0]) - len(time):]
    return walk.phases_at(time + (0.0 if side == "left" else 0.5 * walk.duration))


def planted_stride(walk: Retargeted) -> float:
    """The pelvis's travel over one cycle with the ankles planted, metres: twice the x travel of
    the left target from its strike to the right foot's strike (the right side is the left's
    mirror, half a cycle later)."""
    events = events_of(walk)
    start = np.array([events.strike_time, events.strike_time + 0.5 * walk.duration])
    left, _ = planted_targets(walk, start)
    return float(2.0 * (left[0, 0] - left[1, 0]))


def planted_timing(walk: Retargeted) -> Retargeted:
    """The walk with its duration (or, for a cadence hypothesis, its speed) set by its planted
    stride, so that duration x speed = :func:`planted_stride` (see the module docstring)."""
    stride = planted_stride(walk)
    if walk.timing == "cadence hypothesis":
        speed = stride / walk.duration
        return walk.retimed(speed=speed, hypotheses=replace(walk.hypotheses, speed=speed))
    return walk.retimed(duration=stride / walk.speed, timing=f"{walk.timing}; duration from the planted stride")

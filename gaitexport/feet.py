"""Feet on the ground: the stance phases of a generated walk, its ankle targets with both feet
planted in double support, and (:func:`plan_feet`) the foot segments and their ankle angles.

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
along its loop from its strike to the other foot's (:func:`planted_stride`), 0.82-0.88 of the
captured stride (the captured ankle rolls over the heel and the toes: DESIGN.md, "Timing"). The
cycle's duration is that stride over the hypothesis's speed, so that the mean speed is the
hypothesis's (:func:`planted_timing`); a cadence hypothesis keeps its duration and the speed follows.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .retarget import Retargeted

__all__ = ["Events", "events_of", "in_stance", "planted_targets", "planted_stride", "planted_timing", "SWING_BLEND"]

SWING_BLEND = 0.15
"""Fraction of the cycle, after a toe off, over which the trailing ankle returns to its poulaine."""
_EVENT_GRID = 4000
"""Samples of one cycle on which the event times are found."""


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
    """The stance events of a retargeted walk, from its poulaine's characteristic points."""
    strike, off = float(walk.loop_left.phases[1]), float(walk.loop_left.phases[3])
    grid = np.linspace(0.0, walk.duration, _EVENT_GRID + 1)
    phase = walk.phases_at(grid)
    return Events(strike, off, float(np.interp(strike, phase, grid)), float(np.interp(off, phase, grid)), walk.duration)


def in_stance(walk: Retargeted, time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whether each foot is in stance at the given times: left and right (n,) bool arrays."""
    events = events_of(walk)
    masks = []
    for side in ("left", "right"):
        strike, off = events.times(side)
        since = np.mod(np.asarray(time, float) - strike, walk.duration)
        masks.append(since <= (off - strike) % walk.duration)
    return masks[0], masks[1]


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _carried(walk: Retargeted, events: Events, time: np.ndarray, trailing: str) -> np.ndarray:
    """(n, 3) shift of the ``trailing`` side's target that carries it with the other ankle in double
    support, fading out after its toe off (metres; z is 0)."""
    leading = "right" if trailing == "left" else "left"
    strike = events.times(leading)[0]
    off = events.times(trailing)[1]
    overlap = (off - strike) % walk.duration
    if overlap >= 0.5 * walk.duration:  # no double support: the trailing foot leaves before the other strikes
        return np.zeros((len(time), 3))
    since = np.mod(time - strike, walk.duration)
    start = time - since

    def shift(at: np.ndarray) -> np.ndarray:
        lead_now, trail_now = (_side(walk.ankles_at(at), s) for s in (leading, trailing))
        lead_start, trail_start = (_side(walk.ankles_at(start), s) for s in (leading, trailing))
        return (lead_now - lead_start) - (trail_now - trail_start)

    within = since <= overlap
    fading = np.clip(since - overlap, 0.0, None) / (SWING_BLEND * walk.duration)
    result = shift(np.where(within, time, start + overlap)) * (1.0 - _smoothstep(fading))[:, None]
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
    left, right = walk.ankles_at(time)
    return left + _carried(walk, events, time, "left"), right + _carried(walk, events, time, "right")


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
        return replace(walk, speed=speed, hypotheses=replace(walk.hypotheses, speed=speed))
    return replace(walk, duration=stride / walk.speed, timing=f"{walk.timing}; duration from the planted stride")

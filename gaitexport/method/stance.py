"""When each foot is on the ground: the stance events of a retargeted walk, as phases of its loops
and as times of its cycle.

A foot strikes the ground and leaves it at the phases the retargeting gives
(``strike_phase`` and ``off_phase`` of :class:`gaitexport.method.retarget.Retargeted`: the step's donors' recorded
events, from their poulaines' points 2 and 4). The left foot's are found on the cycle's times once
per walk; the right's are the left's half a cycle later. What the feet do in between is
:mod:`gaitexport.method.contacts`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .retarget import Retargeted

__all__ = ["Events", "events_of", "times_at", "smoothstep"]

_EVENT_GRID = 4000
"""Samples of one cycle between which the event times are interpolated (linearly: the left
ankle's phase has kinks at the characteristic points, so that this places an event up to 2e-5 of
the cycle from where the phase reaches it exactly)."""
_EVENT_BLOCK = 50
"""Cells of that grid in each block of the coarse search (:func:`times_at`); divides :data:`_EVENT_GRID`."""
_GUESSED_CELLS = 3
"""Cells of that grid tried first around each phase's own fraction of the cycle (:func:`times_at`)."""


@dataclass(frozen=True)
class Events:
    """The left foot's events in one cycle (the right's are half a cycle earlier).

    Attributes
    ----------
    strike, off : float
        Loop phases of the foot strike and the foot off.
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

    @property
    def stance(self) -> float:
        """Seconds from a foot's strike to its foot off."""
        return (self.off_time - self.strike_time) % self.duration


def events_of(walk: Retargeted) -> Events:
    """The stance events of a retargeted walk (found once per walk, kept in ``walk.derived``; a retimed
    copy's are its original's, scaled to its duration: the instants are the same fractions of the
    cycle)."""
    if "events" not in walk.derived:
        strike, off = walk.strike_phase, walk.off_phase
        timed = walk.derived.get("event_times")
        if timed is None:
            timed = walk.derived["event_times"] = (walk.duration, *times_at(walk, np.array([strike, off])).tolist())
        duration, strike_time, off_time = timed
        if duration != walk.duration:
            strike_time, off_time = strike_time / duration * walk.duration, off_time / duration * walk.duration
        walk.derived["events"] = Events(strike, off, strike_time, off_time, walk.duration)
    return walk.derived["events"]


def times_at(walk: Retargeted, phases: np.ndarray) -> np.ndarray:
    """(k,) seconds within the cycle at which the left ankle reaches (k,) loop phases in [0, 1)
    (its phase rises from 0 to 1 over the cycle): the phases interpolated linearly between the
    samples of :data:`_EVENT_GRID` cells that bracket them, the same as over all the samples. The
    samples around the fraction of the cycle equal to each phase are tried first (where placement
    "segments" puts the characteristic points); else a phase's own block of :data:`_EVENT_BLOCK`
    cells is found on every block's first sample, and only its samples are computed."""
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


def smoothstep(x: np.ndarray) -> np.ndarray:
    """``3 x^2 - 2 x^3`` of x clipped to [0, 1]: from 0 to 1 with zero slope at both ends."""
    x = np.minimum(np.maximum(x, 0.0), 1.0)  # np.clip's values at half its cost
    return x * x * (3.0 - 2.0 * x)

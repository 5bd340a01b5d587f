"""When each foot is on the ground: the stance events of a retargeted walk, as phases of its loops
and as times of its cycle.

A foot strikes the ground and leaves it at the phases the retargeting gives
(``strike_phase`` and ``off_phase`` of :class:`gaitexport.method.retarget.Retargeted`: the step's donors' recorded
events, from their poulaines' points 2 and 4). The left foot's are found on the cycle's times once
per walk; the right's are the left's half a cycle later. What the feet do in between is
:mod:`gaitexport.method.contacts`'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.interpolation import count_at_most, interp_rows
from .retarget import phases_of

if TYPE_CHECKING:
    from .retarget import Retargeted

__all__ = ["Events", "events_of", "events_of_many", "times_at", "smoothstep"]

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


def events_of(walk: Retargeted, near: np.ndarray | None = None) -> Events:
    """The stance events of a retargeted walk (found once per walk, kept in ``walk.derived``; a retimed
    copy's are its original's, scaled to its duration: the instants are the same fractions of the
    cycle). ``near``: (2,) seconds near which the strike and the foot off are sought first
    (:func:`times_at`)."""
    return events_of_many([walk], None if near is None else np.asarray(near, float)[None])[0]


def events_of_many(walks: Sequence[Retargeted], near: np.ndarray | None = None) -> list[Events]:
    """:func:`events_of` of each walk, the times of those not yet known found at once; ``near``: (h, 2)
    seconds, per walk, near which its strike and foot off are sought first."""
    unknown = [k for k, walk in enumerate(walks) if "events" not in walk.derived and "event_times" not in walk.derived]
    if unknown:
        phases = np.array([[walks[k].strike_phase, walks[k].off_phase] for k in unknown])
        found = times_at([walks[k] for k in unknown], phases, None if near is None else near[unknown])
        for k, (strike_time, off_time) in zip(unknown, found.tolist()):
            walks[k].derived["event_times"] = (walks[k].duration, strike_time, off_time)
    for walk in walks:
        if "events" not in walk.derived:
            duration, strike_time, off_time = walk.derived["event_times"]
            if duration != walk.duration:
                strike_time, off_time = strike_time / duration * walk.duration, off_time / duration * walk.duration
            walk.derived["events"] = Events(walk.strike_phase, walk.off_phase, strike_time, off_time, walk.duration)
    return [walk.derived["events"] for walk in walks]


def times_at(walks: Sequence[Retargeted], phases: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
    """(h, k) seconds within the cycle at which the left ankle of each of h walks reaches its (h, k)
    loop phases in [0, 1) (its phase rises from 0 to 1 over the cycle): the phases interpolated linearly
    between the samples of :data:`_EVENT_GRID` cells that bracket them, the same as over all the samples.
    The samples around ``near`` ((h, k) seconds, any real: the cycle repeats) are tried first, else
    around the fraction of the cycle equal to each phase (where placement "segments" puts the
    characteristic points); then, for a walk where they do not bracket all its phases, a phase's own block
    of :data:`_EVENT_BLOCK` cells is found on every block's first sample, and only its samples are computed."""
    h, k = phases.shape
    duration = np.array([walk.duration for walk in walks])
    rows, wanted = np.repeat(np.arange(h), k), phases.ravel()
    guess = wanted if near is None else np.mod(near.ravel() / duration[rows], 1.0)
    cells = np.minimum(np.maximum((guess * _EVENT_GRID).astype(int) - 1, 0), _EVENT_GRID - _GUESSED_CELLS)
    sample = _grid(duration[rows], cells[:, None] + np.arange(_GUESSED_CELLS + 1))
    reached = phases_of(walks, np.repeat(rows, _GUESSED_CELLS + 1), sample.ravel()).reshape(sample.shape)
    bracketed = np.all(((reached[:, 0] <= wanted) & (wanted < reached[:, -1])).reshape(h, k), axis=1)[rows]
    times = np.empty(h * k)
    times[bracketed] = interp_rows(wanted[bracketed], np.arange(bracketed.sum()), reached[bracketed], sample[bracketed])
    if not bracketed.all():
        lost = ~bracketed
        times[lost] = _times_by_block(walks, rows[lost], wanted[lost], duration)
    return times.reshape(h, k)


def _times_by_block(walks: Sequence[Retargeted], rows: np.ndarray, phases: np.ndarray, duration: np.ndarray) -> np.ndarray:
    """(n,) :func:`times_at` of (n,) phases of walks ``rows``, each interpolated within its own block of
    the grid, found on every block's first sample."""
    walk_of = np.flatnonzero(np.bincount(rows))  # the walks, once each (np.unique would import numpy.ma)
    first = np.arange(0, _EVENT_GRID + 1, _EVENT_BLOCK)
    starts = phases_of(walks, np.repeat(walk_of, len(first)),
                       _grid(np.repeat(duration[walk_of], len(first)), np.tile(first, len(walk_of)))).reshape(len(walk_of), -1)
    blocks = np.minimum(np.maximum(count_at_most(phases, np.searchsorted(walk_of, rows), starts) - 1, 0), len(first) - 2)
    sample = _grid(duration[rows], blocks[:, None] * _EVENT_BLOCK + np.arange(_EVENT_BLOCK + 1))
    reached = phases_of(walks, np.repeat(rows, _EVENT_BLOCK + 1), sample.ravel()).reshape(sample.shape)
    return interp_rows(phases, np.arange(len(phases)), reached, sample)


def _grid(duration: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Samples ``index`` (ints) of the grids ``np.linspace(0, duration, _EVENT_GRID + 1)`` of walks of
    (n,) ``duration`` (seconds; ``index`` (n,) or (n, m)): the same values, without the whole grids."""
    duration = duration.reshape(-1, *([1] * (index.ndim - 1)))
    return np.where(index == _EVENT_GRID, duration, index * (duration / _EVENT_GRID) + 0.0)


def smoothstep(x: np.ndarray) -> np.ndarray:
    """``3 x^2 - 2 x^3`` of x clipped to [0, 1]: from 0 to 1 with zero slope at both ends."""
    x = np.minimum(np.maximum(x, 0.0), 1.0)  # np.clip's values at half its cost
    return x * x * (3.0 - 2.0 * x)
